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
    // χ = 0: conserved to the Newton tolerance over the fall, and by the
    // default solver to the bound it stops at (its iterations on the
    // step's first tangent converge linearly; the energy's error is the
    // residual's work over the step).
    for solver in [RodSolver::Newton, RodSolver::Linearised] {
        let options = RodOptions {
            dissipation: 0.0,
            solver,
            ..RodOptions::default()
        };
        let bound = if solver == RodSolver::Newton {
            1e-8
        } else {
            1e-7
        };
        super::tests::assert_conserved_over_the_fall(kirchhoff(8), options, bound);
    }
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

/// `(energy [J], linear momentum [kg·m/s], angular momentum about the
/// origin [kg·m²/s])` of a rod: `½ vᵀ M v + U` and, with the consistent
/// mass `Mᵢⱼ = ρ ∫ Nᵢ Nⱼ` of each field (the axis' `ρA`, the shearable
/// rod's director's `ρI`), `∫ ρA ṗ` and the Noether momentum of turning
/// every vector row together, `Σᵢⱼ Mᵢⱼ xᵢ × vⱼ` (`∫ ρA p × ṗ + ρI n × ṅ`).
pub(super) fn invariants_of(rod: &RodTube) -> (f64, Vector3<f64>, Vector3<f64>) {
    let band = &rod.unit_mass;
    let lay = rod.lay;
    let fields = lay.per_node() / 3;
    let (mut p, mut l) = (Vector3::zeros(), Vector3::zeros());
    for i in 0..band.order() {
        for j in 0..band.order() {
            if i.abs_diff(j) > band.half_bandwidth() {
                continue;
            }
            for f in 0..fields {
                let row = |k: usize| lay.per_node() * (k / 3) + 3 * f + k % 3;
                let m = rod.inertias[f] * band.get(i, j);
                let (xi, vj) = (Vector3::from(rod.x[row(i)]), Vector3::from(rod.v[row(j)]));
                // `1 = Σ Nᵢ uᵢ` with `u` one on the value rows, zero on the
                // derivative rows: `∫ ṗ = Σ uᵢ Mᵢⱼ vⱼ / ρA`.
                if f == 0 && i % 3 == 0 {
                    p += vj * m;
                }
                l += xi.cross(&vj) * m;
            }
        }
    }
    (rod.kinetic_axis() + rod.elastic_axis(), p, l)
}

/// A free steel rod (1 m, r = 1 cm, 8 elements) of `theory` and `bending`
/// turning rigidly at 3 rad/s about z through its centre (`ω × x` on every
/// vector row: the axis `p`, its slopes `h p'`, the director `n` and
/// `h n'`); `bent`: a transverse wave along z on top (the director turning
/// with the axis' slope).
pub(super) fn spinning_rod(
    theory: BeamTheory,
    bending: RodBending,
    solver: RodSolver,
    dissipation: f64,
    bent: bool,
) -> RodTube {
    let (l, omega) = (1.0, 3.0);
    let mut beam = kirchhoff(8);
    beam.theory = theory;
    beam.material = crate::beam::BeamMaterial::from_poisson(2e11, 0.3, 7800.0).unwrap();
    beam.supports.clear();
    beam.newmark = Newmark::average_acceleration(1.0 / 60.0);
    let options = RodOptions {
        solver,
        dissipation,
        bending,
        ..RodOptions::default()
    };
    let mut rod = RodTube::with_options(beam, options).unwrap();
    let h = rod.h;
    let (lay, nodes) = (rod.lay, rod.beam.elements + 1);
    let w = Vector3::new(0.0, 0.0, omega);
    let k = std::f64::consts::PI / l;
    for j in 0..nodes {
        let s = j as f64 * h;
        rod.x[lay.axis(j, 0)][0] -= 0.5 * l;
        for r in (0..lay.per_node()).map(|c| lay.per_node() * j + c) {
            rod.v[r] = w.cross(&Vector3::from(rod.x[r])).into();
        }
        if bent {
            rod.v[lay.axis(j, 0)][2] += 0.2 * (k * s).sin();
            rod.v[lay.axis(j, 1)][2] += 0.2 * k * h * (k * s).cos();
            if !lay.kirchhoff {
                rod.v[lay.director(j, 0)][2] += 0.2 * k * (k * s).cos();
                rod.v[lay.director(j, 1)][2] -= 0.2 * k * k * h * (k * s).sin();
            }
        }
    }
    rod.recompute_acceleration().unwrap();
    rod
}

/// A free steel rod (1 m, r = 1 cm, 8 elements), each of the three rods,
/// spinning at 3 rad/s about its centre, with no dissipation, over 2000
/// steps at 1/60 s: the
/// strain-invariant discrete gradient keeps energy and linear and
/// angular momentum (each `∇I` turns with the mean strain, so the forces
/// of a point sum to no torque), to 2e-8 of their scale with Newton's
/// iterations and to the bound each cheaper solver stops at; a straight
/// rod stays straight (1e-6 L). (The chord's average did not: a turning
/// chord's shorter midpoint strain stretched it artificially and the rod
/// lost angular momentum.) Measured drifts: docs/benchmarks.md.
#[test]
fn a_free_spinning_rod_keeps_its_energy_and_momenta() {
    let (l, omega) = (1.0, 3.0);
    let rods = [
        (BeamTheory::Timoshenko, RodBending::Curvature),
        (BeamTheory::EulerBernoulli, RodBending::Curvature),
        (BeamTheory::EulerBernoulli, RodBending::Isotropic),
    ];
    for (theory, bending) in rods {
        // Newton's iterations to their tolerance; the linearised solver's
        // bound and the one solve lose energy and angular momentum (their
        // energy check is one-sided), the bent rod's most, the shearable
        // rod's one solve most of all.
        let single = match theory {
            BeamTheory::Timoshenko => 5e-2,
            _ => 1e-2,
        };
        for (solver, bound) in [
            (RodSolver::Newton, 2e-8),
            (RodSolver::Linearised, 1e-4),
            (RodSolver::SingleSolve, single),
        ] {
            for bent in [false, true] {
                let mut rod = spinning_rod(theory, bending, solver, 0.0, bent);
                let (lay, nodes) = (rod.lay, rod.beam.elements + 1);
                let name = format!("{theory:?} {bending:?} {solver:?} bent {bent}");
                let (e0, p0, l0) = invariants_of(&rod);
                // Scales: the energy, `m |v|max`, `|L₀|`.
                let m = rod.tube_mass();
                let p_scale = m * (0.5 * omega * l + 0.2);
                let mut worst: f64 = 0.0;
                for _ in 0..2000 {
                    rod.step().unwrap_or_else(|e| panic!("{name}: {e}"));
                    let (e1, p1, l1) = invariants_of(&rod);
                    worst = worst
                        .max((e1 - e0).abs() / e0)
                        .max((p1 - p0).norm() / p_scale)
                        .max((l1 - l0).norm() / l0.norm());
                }
                println!("{name}: worst relative drift {worst:e}");
                assert!(worst < bound, "{name}: drifted {worst:e} (bound {bound:e})");
                if !bent {
                    // Straight: every node on the line through the centre
                    // and the tip.
                    let tip = Vector3::from(rod.x[lay.axis(nodes - 1, 0)]);
                    let centre = rod.position_at(0.5 * l).unwrap();
                    let dir = (tip - centre).normalize();
                    for j in 0..nodes {
                        let d = Vector3::from(rod.x[lay.axis(j, 0)]) - centre;
                        let off = (d - dir * d.dot(&dir)).norm();
                        assert!(off < 1e-6 * l, "{name}: node {j} {off:e} m off the line");
                    }
                }
            }
        }
    }
}
