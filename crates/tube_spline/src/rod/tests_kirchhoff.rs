//! The shear-rigid (Kirchhoff) rod's own tests: energy over the release at
//! every rate, the clamp's reaction against the elastica's, its layout.
//! (The tests both rods share, `super::tests`, run it too: the extensible
//! elastica without shear and the inextensible one, the circle of a tip
//! moment, the linear Euler-Bernoulli beam in the small-deformation limit,
//! rigid turns of the clamp, the tangents, stiff rods.)

use super::tests::{G, release_of, soft};
use super::*;
use crate::TubeModel;
use crate::exact::elastica::Elastica;

fn kirchhoff(elements: usize) -> BeamConfig {
    let mut beam = soft(elements);
    beam.theory = BeamTheory::EulerBernoulli;
    beam
}

/// The elastica of `rod`'s weight with its `EA` (`None`: inextensible), no shear.
pub(super) fn elastica_without_shear(rod: &RodTube, ea: Option<f64>) -> Elastica {
    Elastica {
        length: rod.beam().length,
        ei: rod.rigidities().ei,
        ea,
        kga: None,
        load: rod.beam().material.density * rod.section().area * G,
        tip_force: [0.0, 0.0],
        tip_moment: 0.0,
    }
}

#[test]
fn the_released_kirchhoff_rod_never_gains_energy_and_conserves_it_undamped() {
    let default = RodOptions::default().dissipation;
    for (n, dt, seconds) in [
        (2, 1.0 / 60.0, 20.0),
        (4, 1.0 / 60.0, 20.0),
        (16, 1.0 / 60.0, 20.0),
        (8, 1e-3, 3.0),
        (4, 0.05, 20.0),
    ] {
        let (rise, change, z_min, scale) = release_of(kirchhoff(n), dt, default, seconds);
        assert!(
            rise <= 1e-9 * scale,
            "Nelt {n}, dt {dt}: rose by {rise:e} J"
        );
        assert!(
            change < 0.0 && z_min < -0.9,
            "Nelt {n}, dt {dt}: {change:e} J, tip {z_min}"
        );
    }
    // χ = 0: conserved to the Newton tolerance over the fall.
    let options = RodOptions {
        dissipation: 0.0,
        ..RodOptions::default()
    };
    super::tests::assert_conserved_over_the_fall(kirchhoff(8), options);
}

#[test]
fn the_kirchhoff_clamp_carries_the_weight_and_the_elasticas_moment() {
    // The static hang: the rod loads its clamp with its weight (down) and
    // the elastica's bending moment at the clamp, about y.
    let mut rod = RodTube::new(kirchhoff(16)).unwrap();
    rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
    rod.solve_static().unwrap();
    let (force, torque) = rod.node_load_on_support(0).unwrap();
    let weight = rod.beam().material.density * rod.section().area * G * rod.beam().length;
    assert!(
        (force - Vector3::new(0.0, 0.0, -weight)).norm() < 1e-6 * weight,
        "{force:?}"
    );
    let ea = rod.rigidities().ea;
    let want = elastica_without_shear(&rod, Some(ea))
        .solve(4000, 40)
        .unwrap();
    let m = want.clamp_moment;
    assert!(
        (torque.y.abs() - m.abs()).abs() < 1e-3 * m.abs(),
        "{torque:?} vs {m}"
    );
    assert!(torque.x.abs() + torque.z.abs() < 1e-9, "{torque:?}");
}

#[test]
fn the_kirchhoff_rod_has_half_the_rows_and_band_of_the_cosserat_rod() {
    let k = RodTube::new(kirchhoff(4)).unwrap();
    let c = RodTube::new(soft(4)).unwrap();
    assert_eq!(k.x.len() * 2, c.x.len());
    assert_eq!(k.tangent.half_bandwidth(), 17);
    assert_eq!(c.tangent.half_bandwidth(), 35);
}

#[test]
fn a_rod_welded_to_a_jittering_frame_at_rest_keeps_a_finite_twist() {
    // A regression: the base frame was carried from step to step by
    // nalgebra's `rotation_between`, which is NaN for some nearly parallel
    // tangents; a rod turned half a turn by its weld and then held with
    // 1e-7 rad of jitter in the weld's frame (f32 poses from the ECS do
    // this) got a NaN twist and NaN reactions after 39 steps at rest.
    let mut material = crate::beam::BeamMaterial::from_poisson(1e8, 0.5, 1000.0).unwrap();
    material.mass_damping = 8.0;
    let mut cfg = kirchhoff(8);
    cfg.material = material;
    cfg.newmark = Newmark::average_acceleration(1.0 / 64.0);
    cfg.supports = vec![Support::fixed(0)];
    let mut rod = RodTube::new(cfg).unwrap();
    let turn = 128;
    for k in 0..turn + 128 {
        let f = (k.min(turn) as f64 / turn as f64).min(1.0);
        let w = f * f * (3.0 - 2.0 * f);
        let jitter = 1e-7 * (k as f64 * 0.37).sin();
        let theta = Vector3::new(jitter, std::f64::consts::PI * w, 0.0);
        rod.prescribe(
            0,
            Field::Rotation,
            NodeDofs {
                value: theta,
                ..Default::default()
            },
        )
        .unwrap();
        rod.step().unwrap();
        let (force, torque) = rod.node_load_on_support(0).unwrap();
        let e = rod.energies();
        assert!(
            force.iter().chain(torque.iter()).all(|v| v.is_finite())
                && e.kinetic_rotation.is_finite()
                && e.elastic_rotation.is_finite(),
            "step {k}: {force:?} {torque:?} {e:?}"
        );
        let frame = rod.frame_at(0.5).unwrap();
        assert!(frame.matrix().iter().all(|v| v.is_finite()), "step {k}");
    }
    // Turned: the rod lies along -x.
    let tip = rod.position_at(1.0).unwrap();
    assert!(
        (tip - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-3,
        "{tip:?}"
    );
}

#[test]
fn a_step_that_would_publish_a_nan_frame_fails_as_diverged_and_keeps_the_state() {
    // A corrupted base frame (what nalgebra's `rotation_between` once
    // produced): the step fails as diverged, nothing of it is kept, and
    // the frames stay as they were.
    let mut rod = RodTube::new(kirchhoff(4)).unwrap();
    rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
    rod.step().unwrap();
    let (x, twist) = (rod.x.clone(), rod.twist.x.clone());
    let frame = rod.frame_at(0.7).unwrap();
    let good = rod.base;
    rod.base = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::repeat(f64::NAN));
    let steps = rod.steps();
    assert!(matches!(rod.step(), Err(TubeError::Diverged { .. })));
    assert_eq!(
        (rod.x.clone(), rod.twist.x.clone(), rod.steps()),
        (x, twist, steps)
    );
    rod.base = good;
    assert_eq!(rod.frame_at(0.7).unwrap(), frame);
}
