//! Property tests (proptest): random valid tubes, loads and supports, for
//! every model. Each case either is refused with a typed error or runs and
//! satisfies the physics: a finite state, and the discrete energy balance of
//! the trapezoidal rule from rest under constant loads,
//! `H = T + U - f·X(s_f) - τ·Θ(s_τ) ≤ 0` (exactly conserved without
//! damping, decreasing with it; other Newmark β conserve a modified energy,
//! not this one, so they are left to the stress tests). Also: the banded
//! solve's residual on random SPD bands.

use nalgebra::Vector3;
use proptest::prelude::*;
use tube_spline::banded::{BandedLdlt, SymBand};
use tube_spline::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube};
use tube_spline::geometry::along_x_frame;
use tube_spline::{
    CurvedTube, Field, Newmark, PaperTube, RestShape, Support, TubeConfig, TubeModel, TubeParams,
};

fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo.ln()..hi.ln()).prop_map(f64::exp)
}

fn vec3(m: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-m..m, -m..m, -m..m).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

#[derive(Clone, Debug)]
struct Case {
    model: u8,
    elements: usize,
    length: f64,
    outer: f64,
    inner_fraction: f64,
    stiffness: f64,
    twist: f64,
    density: f64,
    damping: f64,
    dt: f64,
    extra_support: Option<usize>,
    force: (f64, Vector3<f64>),
    torque: (f64, Vector3<f64>),
}

fn case() -> impl Strategy<Value = Case> {
    (
        (
            0u8..4,
            1usize..48,
            log_uniform(0.1, 50.0),
            log_uniform(0.005, 0.5),
            0.0..0.9,
        ),
        (
            log_uniform(1e-2, 1e3),
            log_uniform(1e-2, 1e3),
            log_uniform(0.1, 1e3),
            prop_oneof![Just(0.0), 0.0..5.0],
        ),
        (log_uniform(1e-4, 0.05), proptest::option::of(1usize..48)),
        (0.0..1.0, vec3(1.0), 0.0..1.0, vec3(0.1)),
    )
        .prop_map(
            |(
                (model, elements, length, outer, inner_fraction),
                (stiffness, twist, density, damping),
                (dt, extra),
                (fs, f, ts, t),
            )| Case {
                model,
                elements,
                length,
                outer,
                inner_fraction,
                stiffness,
                twist,
                density,
                damping,
                dt,
                extra_support: extra.filter(|&n| n <= elements),
                force: (fs * length, f),
                torque: (ts * length, t),
            },
        )
}

fn build(c: &Case) -> tube_spline::Result<Box<dyn TubeModel>> {
    let mut supports = vec![Support::fixed(0)];
    if let Some(n) = c.extra_support.filter(|&n| n > 0) {
        supports.push(Support::ball(n));
    }
    let newmark = Newmark::average_acceleration(c.dt);
    let params = TubeParams {
        length: c.length,
        inner_radius: c.inner_fraction * c.outer,
        outer_radius: c.outer,
        stiffness: c.stiffness,
        twist_stiffness: c.twist,
        density: c.density,
        damping: c.damping,
    };
    let arc = RestShape::arc(Vector3::zeros(), along_x_frame(), c.length);
    Ok(match c.model {
        0 => Box::new(PaperTube::new(TubeConfig {
            params,
            elements: c.elements,
            rest: RestShape::along_x(),
            supports,
            newmark,
        })?),
        1 => Box::new(CurvedTube::paper(TubeConfig {
            params,
            elements: c.elements,
            rest: arc,
            supports,
            newmark,
        })?),
        m => {
            // A beam: E from k̂ as a modulus [Pa], ν = 0.3, mass damping from m̂.
            let mut material = BeamMaterial::from_poisson(c.stiffness * 1e3, 0.3, c.density)?;
            material.mass_damping = c.damping;
            let beam = BeamConfig {
                length: c.length,
                inner_radius: params.inner_radius,
                outer_radius: c.outer,
                material,
                elements: c.elements,
                rest: if m == 2 { RestShape::along_x() } else { arc },
                supports,
                newmark,
                theory: BeamTheory::Timoshenko,
            };
            if m == 2 {
                Box::new(BeamTube::new(beam)?)
            } else {
                Box::new(CurvedTube::beam(beam)?)
            }
        }
    })
}

/// `T + U - f·X(s_f) - τ·Θ(s_τ)`.
fn balance(t: &dyn TubeModel, c: &Case) -> f64 {
    let x = t.field_at(Field::Position, c.force.0).unwrap().value;
    let th = t.field_at(Field::Rotation, c.torque.0).unwrap().value;
    t.energies().total() - c.force.1.dot(&x) - c.torque.1.dot(&th)
}

proptest! {
    // A fixed seed: the same 96 cases every run (CI must not depend on the
    // draw); change the seed to explore others. No failure persistence file.
    #![proptest_config(ProptestConfig {
        cases: 96,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x7b5eed),
        failure_persistence: None,
        .. ProptestConfig::default()
    })]

    #[test]
    fn random_tubes_run_finite_and_never_gain_energy(c in case()) {
        let mut t = match build(&c) {
            Ok(t) => t,
            // A typed refusal (e.g. too ill-conditioned for f64) is a valid outcome.
            Err(_) => return Ok(()),
        };
        t.add_point_force(c.force.0, c.force.1).unwrap();
        t.add_point_torque(c.torque.0, c.torque.1).unwrap();
        t.recompute_acceleration().unwrap();
        let mut scale = 0.0_f64;
        for _ in 0..60 {
            t.step().unwrap();
            let e = t.energies();
            prop_assert!(e.total().is_finite());
            scale = scale.max(e.total().abs());
            // Round-off only: the trapezoidal rule keeps H constant, and the
            // solves' relative error, ε κ(A) with κ up to ~1e7 for these random
            // tubes, leaves 1e-9 of the scale (a random draw found 1.1e-9).
            prop_assert!(balance(t.as_ref(), &c) <= 1e-8 * scale + 1e-300, "H = {} (scale {scale})", balance(t.as_ref(), &c));
        }
        let l = c.length;
        prop_assert!(t.position_at(l).unwrap().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn banded_solves_have_small_residuals(n in 1usize..300, kd in 1usize..40, seed in any::<u64>()) {
        let mut rng = tube_spline::testing::SplitMix64::new(seed);
        let mut a = SymBand::zeros(n, kd);
        for i in 0..n {
            for j in i.saturating_sub(kd)..i {
                a.set(i, j, rng.uniform(-1.0, 1.0));
            }
            a.set(i, i, 2.0 * kd as f64 + rng.uniform(0.1, 1.0));
        }
        let f = BandedLdlt::factor(&a, "A").unwrap();
        let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let mut x = b.clone();
        f.solve_in_place(&mut x);
        let mut r = vec![0.0; n];
        a.mul_vec(&x, &mut r);
        let res = r.iter().zip(&b).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
        prop_assert!(res < 1e-12 * (2.0 * kd as f64 + 1.0), "residual {res:e}");
    }
}
