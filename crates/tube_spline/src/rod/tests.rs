//! The rod against independent truths: the elastica (shooting, see
//! [`crate::exact::elastica`]), the circle of a tip moment, the linear
//! Timoshenko beam in the small-deformation limit, energy conservation.

use super::*;
use crate::exact::elastica::Elastica;
use crate::geometry::along_x_frame;
use crate::testing::peer_cantilever;
use crate::{RestShape, TubeModel};

pub(super) const G: f64 = 9.81;

pub(super) fn soft(elements: usize) -> BeamConfig {
    peer_cantilever(elements, RestShape::along_x())
}

/// Both rods: Timoshenko the Cosserat one, Euler-Bernoulli the Kirchhoff one.
const BOTH: [BeamTheory; 2] = [BeamTheory::Timoshenko, BeamTheory::EulerBernoulli];

/// The soft cantilever as the rod of `theory`.
fn soft_rod(theory: BeamTheory, elements: usize) -> BeamConfig {
    let mut beam = soft(elements);
    beam.theory = theory;
    beam
}

fn tip(rod: &RodTube) -> Vector3<f64> {
    rod.position_at(rod.beam().length).unwrap() - rod.position_at(0.0).unwrap()
}

/// The rod of `beam` with `EA` and `κGA` times `ea` and `kga`, under gravity.
fn stiffer(beam: BeamConfig, ea: f64, kga: f64) -> RodTube {
    let r = RodTube::new(beam.clone()).unwrap().rigidities();
    let stiff = RodRigidities {
        ea: r.ea * ea,
        kga: r.kga * kga,
        ..r
    };
    let mut rod = RodTube::with_rigidities(beam, RodOptions::default(), stiff).unwrap();
    rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
    rod
}

/// The elastica of `rod`'s weight, the rod's own continuum limit
/// (extensible; shearable for the Cosserat rod), or inextensible (`rigid`).
fn elastica_of(rod: &RodTube, rigid: bool) -> Elastica {
    let r = rod.rigidities();
    let shearable = rod.beam().theory == BeamTheory::Timoshenko;
    Elastica {
        length: rod.beam().length,
        ei: r.ei,
        ea: (!rigid).then_some(r.ea),
        kga: (!rigid && shearable).then_some(r.kga),
        load: rod.beam().material.density * rod.section().area * G,
        tip_force: [0.0, 0.0],
        tip_moment: 0.0,
    }
}

pub(super) fn relative_errors(got: Vector3<f64>, want: [f64; 2]) -> (f64, f64) {
    (
        (got.x - want[0]).abs() / want[0].abs(),
        (got.z - want[1]).abs() / want[1].abs(),
    )
}

#[test]
fn soft_cantilever_matches_its_extensible_elastica() {
    // The Cosserat rod against the shearable elastica, the Kirchhoff rod
    // against the one without shear (its clamp holding `|p'| = 1`, a
    // stretch the continuum does not hold, leaves no visible error at 16).
    for theory in BOTH {
        let mut errors = Vec::new();
        for n in [4, 8, 16] {
            let mut rod = RodTube::new(soft_rod(theory, n)).unwrap();
            rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
            rod.solve_static().unwrap();
            let want = elastica_of(&rod, false).solve(4000, 40).unwrap();
            errors.push(relative_errors(tip(&rod), want.position));
        }
        // The bound (0.1 %) at Nelt ≤ 16, and convergence with Nelt.
        let (ex, ez) = errors[2];
        assert!(ex < 1e-3 && ez < 1e-3, "{theory:?}: {errors:?}");
        assert!(
            errors[1].0 < errors[0].0 && errors[2].0 < errors[1].0,
            "{theory:?}: {errors:?}"
        );
    }
}

#[test]
fn stiff_stretch_and_shear_approach_the_inextensible_elastica() {
    // EA and κGA ten times the material's: strains ~1e-3, whose effect on
    // the tip is a tenth of the soft rod's (0.2 % in x, 0.5 % in z): within
    // 0.1 % of the inextensible elastica, and to the elastica with these
    // stiffnesses as closely as the soft rod. Both rods.
    for theory in BOTH {
        let beam = soft_rod(theory, 16);
        let mut rod = stiffer(beam, 10.0, 10.0);
        rod.solve_static().unwrap();
        let inextensible = elastica_of(&rod, true).solve(4000, 40).unwrap();
        let (ex, ez) = relative_errors(tip(&rod), inextensible.position);
        assert!(
            ex < 1e-3 && ez < 1e-3,
            "{theory:?} inextensible: {ex:e} {ez:e}"
        );
        let same = elastica_of(&rod, false).solve(4000, 40).unwrap();
        let (ex, ez) = relative_errors(tip(&rod), same.position);
        assert!(
            ex < 1e-3 && ez < 1e-3,
            "{theory:?} same stiffness: {ex:e} {ez:e}"
        );
    }
}

#[test]
fn a_tip_moment_of_two_pi_ei_over_l_rolls_a_full_circle_from_four_elements() {
    // Past a quarter turn the planar arc is a saddle of the (p, n) system
    // (turning it about the clamp's axis releases the dead moment's work):
    // the static solve must converge there on the indefinite tangent (it
    // used to stall under a Levenberg-Marquardt shift at Nelt < 16). Both
    // rods (the Kirchhoff rod's director is its tangent).
    for (theory, n) in BOTH.into_iter().flat_map(|t| [4, 8, 16].map(|n| (t, n))) {
        let mut rod = RodTube::new(soft_rod(theory, n)).unwrap();
        let (l, ei) = (rod.beam().length, rod.rigidities().ei);
        // Turning +x toward +z is about -y.
        rod.add_point_torque(l, Vector3::new(0.0, -std::f64::consts::TAU * ei / l, 0.0))
            .unwrap();
        rod.solve_static().unwrap();
        let radius = l / std::f64::consts::TAU;
        let across = (rod.position_at(0.5 * l).unwrap() - rod.position_at(0.0).unwrap()).norm();
        assert!(
            (0.5 * across - radius).abs() < 1e-3 * radius,
            "{theory:?} {n}: {} vs {radius}",
            0.5 * across
        );
        assert!(
            tip(&rod).norm() < 1e-3 * radius,
            "{theory:?} {n}: tip {:?}",
            tip(&rod)
        );
        // The tip's director is back along +x, after a full turn.
        let d = rod.director_at(l).unwrap();
        assert!((d - Vector3::x()).norm() < 1e-3, "{theory:?} {n}: {d:?}");
    }
}

#[test]
fn a_two_element_soft_cantilever_finds_its_static_hang() {
    // It used to end in "did not converge" (the step limit of 0.1 rad
    // also throttled the director's derivative rows, which are no angles).
    let mut rod = RodTube::new(soft(2)).unwrap();
    rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
    rod.solve_static().unwrap();
    let exact = elastica_of(&rod, false).solve(2000, 40).unwrap();
    let (ex, ez) = relative_errors(tip(&rod), exact.position);
    // Two quintic elements on a boundary layer of radius 5 mm at the clamp.
    assert!(ex < 0.15 && ez < 0.02, "{ex:e} {ez:e}");
}

#[test]
fn small_deformations_give_the_linear_beam_of_the_same_theory() {
    // The Cosserat rod and the Timoshenko beam, the Kirchhoff rod and the
    // Euler-Bernoulli beam.
    for theory in BOTH {
        small_deformations_give_the_linear_beam(soft_rod(theory, 8), RodOptions::default());
    }
}

/// Gravity scaled to a 1e-6 L tip deflection (the nonlinear terms are
/// 1e-6 of the linear ones): the rod's statics and released motion are the
/// linear beam's of the same configuration.
pub(super) fn small_deformations_give_the_linear_beam(beam: BeamConfig, options: RodOptions) {
    let mut lin = crate::beam::BeamTube::new(beam.clone()).unwrap();
    let mut rod = RodTube::with_options(beam, options).unwrap();
    let g = Vector3::new(0.0, -1e-7 * G, -2e-7 * G);
    lin.set_gravity(g).unwrap();
    rod.set_gravity(g).unwrap();
    lin.solve_static().unwrap();
    rod.solve_static().unwrap();
    let (a, b) = (lin.position_at(1.0).unwrap(), rod.position_at(1.0).unwrap());
    let defl = (a - Vector3::x()).norm();
    assert!((a - b).norm() < 1e-4 * defl, "{a:?} vs {b:?}");
    // Released: the same motion (midpoint = trapezoidal rule for constant loads).
    lin.clear_loads();
    rod.clear_loads();
    lin.recompute_acceleration().unwrap();
    rod.recompute_acceleration().unwrap();
    let mut worst: f64 = 0.0;
    for _ in 0..300 {
        lin.step().unwrap();
        rod.step().unwrap();
        let d = (lin.position_at(1.0).unwrap() - rod.position_at(1.0).unwrap()).norm();
        worst = worst.max(d);
    }
    assert!(worst < 1e-4 * defl, "{worst:e} vs {defl:e}");
}

/// The soft cantilever released from horizontal under gravity; returns
/// `(largest rise, final change)` of `H = T + U - fᵀx` over `seconds` and the
/// lowest tip height.
fn release(n: usize, dt: f64, dissipation: f64, seconds: f64) -> (f64, f64, f64, f64) {
    release_of(soft(n), dt, dissipation, seconds)
}

/// [`release`] of the rod `beam` configures.
pub(super) fn release_of(
    beam: BeamConfig,
    dt: f64,
    dissipation: f64,
    seconds: f64,
) -> (f64, f64, f64, f64) {
    let options = RodOptions {
        dissipation,
        ..RodOptions::default()
    };
    release_with(beam, dt, options, seconds)
}

/// [`release_of`] with the rod's options.
pub(super) fn release_with(
    mut beam: BeamConfig,
    dt: f64,
    options: RodOptions,
    seconds: f64,
) -> (f64, f64, f64, f64) {
    let n = beam.elements;
    beam.newmark = Newmark::average_acceleration(dt);
    let mut rod = RodTube::with_options(beam, options).unwrap();
    rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
    rod.recompute_acceleration().unwrap();
    let h0 = rod.total_energy() - rod.load_work();
    let (mut rise, mut z_min) = (f64::NEG_INFINITY, 0.0_f64);
    for _ in 0..(seconds / dt).round() as usize {
        rod.step()
            .unwrap_or_else(|e| panic!("Nelt {n}, dt {dt}: {e}"));
        rise = rise.max(rod.total_energy() - rod.load_work() - h0);
        z_min = z_min.min(tip(&rod).z);
    }
    let scale = rod.load_work().abs();
    (
        rise,
        rod.total_energy() - rod.load_work() - h0,
        z_min,
        scale,
    )
}

#[test]
fn undamped_energy_consistent_release_conserves_energy() {
    // χ = 0: the discrete gradient makes the step conserve H exactly, up to
    // the Newton tolerance (1e-10 L per step), over the fall (the first
    // second; the whip that follows drives the director's nearly massless
    // modes hard enough to stall Newton at this χ, see `RodOptions`).
    let options = RodOptions {
        dissipation: 0.0,
        ..RodOptions::default()
    };
    assert_conserved_over_the_fall(soft(8), options, 1e-8);
}

/// The rod of `beam` with `options` (χ = 0) released at 1e-3 s for 1 s:
/// it falls, and `H` is conserved to `bound` of the fall's work (1e-8:
/// the Newton tolerance's share).
pub(super) fn assert_conserved_over_the_fall(beam: BeamConfig, options: RodOptions, bound: f64) {
    let (rise, change, z_min, scale) = release_with(beam, 1e-3, options, 1.0);
    assert!(z_min < -0.5, "it fell: {z_min}");
    assert!(
        rise < bound * scale && change.abs() < bound * scale,
        "rise {rise:e}, change {change:e} of {scale:e} J"
    );
}

#[test]
fn released_from_horizontal_never_gains_energy_at_any_nelt_and_dt() {
    // The default controlled dissipation: H only decreases, at dt = 1/60 s
    // and 1e-3 s, at every Nelt the rod takes (2 and up; no explosion: a
    // step that failed would panic).
    for (n, dt, seconds) in [
        (2, 1.0 / 60.0, 20.0),
        (4, 1.0 / 60.0, 20.0),
        (8, 1.0 / 60.0, 20.0),
        (16, 1.0 / 60.0, 20.0),
        (8, 1e-3, 5.0),
    ] {
        let (rise, change, z_min, scale) =
            release(n, dt, RodOptions::default().dissipation, seconds);
        assert!(
            rise <= 1e-9 * scale,
            "Nelt {n}, dt {dt}: rose by {rise:e} J"
        );
        assert!(
            change < 0.0 && z_min < -0.9,
            "Nelt {n}, dt {dt}: {change:e} J, tip down to {z_min}"
        );
    }
}

#[test]
fn rigid_turns_of_the_clamp_store_no_energy() {
    for theory in BOTH {
        rigid_turns_store_no_energy(soft_rod(theory, 8));
    }
}

/// The clamp turned in small static increments (a kinematic instrument)
/// by 90° about z, then 180° about y: no elastic energy, the tip where the
/// rigid turn puts it (to the static tolerance, 1e-10 L on the increments:
/// 1.3e-9 m for the Kirchhoff rod).
fn rigid_turns_store_no_energy(beam: BeamConfig) {
    let mut rod = RodTube::new(beam).unwrap();
    for (axis, angle) in [
        (Vector3::z(), std::f64::consts::FRAC_PI_2),
        (Vector3::y(), std::f64::consts::PI),
    ] {
        // Turned in small static increments (a kinematic instrument).
        for k in 1..=16 {
            let th = axis * (angle * k as f64 / 16.0);
            rod.prescribe(
                0,
                Field::Rotation,
                NodeDofs {
                    value: th,
                    ..Default::default()
                },
            )
            .unwrap();
            rod.solve_static().unwrap();
        }
        let e = rod.energies();
        assert!(e.elastic_position < 1e-12, "{e:?}");
        let want = crate::geometry::rodrigues(axis * angle) * Vector3::x();
        assert!(
            (tip(&rod) - want).norm() < 1e-8,
            "{:?} vs {want:?}",
            tip(&rod)
        );
        rod.reset().unwrap();
        rod.prescribe(0, Field::Rotation, NodeDofs::default())
            .unwrap();
    }
}

#[test]
fn three_full_turns_of_twist_wind_up_and_follow() {
    let mut beam = soft(8);
    beam.newmark = Newmark::average_acceleration(1e-3);
    beam.material.mass_damping = 20.0;
    let mut rod = RodTube::new(beam).unwrap();
    let axis = along_x_frame() * Vector3::z();
    let turns = 3.0 * std::f64::consts::TAU;
    for k in 1..=3000 {
        let th = axis * (turns * (k as f64 / 3000.0));
        rod.prescribe(
            0,
            Field::Rotation,
            NodeDofs {
                value: th,
                ..Default::default()
            },
        )
        .unwrap();
        rod.step().unwrap();
    }
    for _ in 0..2000 {
        rod.step().unwrap();
    }
    // Free tip, no twisting load: the whole rod turns with the clamp.
    let phi_tip = rod.twist_at(1.0).unwrap();
    assert!((phi_tip - turns).abs() < 1e-3, "{phi_tip}");
    let f = rod.frame_at(1.0).unwrap() * Vector3::x();
    let want = along_x_frame() * Vector3::x();
    assert!((f - want).norm() < 1e-3, "{f:?} vs {want:?}");
}

#[test]
fn the_solvers_agree_and_lazy_refactors_under_a_third_as_often() {
    let mut tips = Vec::new();
    let mut stats = Vec::new();
    for solver in [
        RodSolver::Newton,
        RodSolver::Lazy { refactor_after: 4 },
        RodSolver::Linearised,
    ] {
        let mut beam = soft(8);
        beam.newmark = Newmark::average_acceleration(1e-3);
        let options = RodOptions {
            solver,
            ..RodOptions::default()
        };
        let mut rod = RodTube::with_options(beam, options).unwrap();
        rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
        rod.recompute_acceleration().unwrap();
        for _ in 0..500 {
            rod.step().unwrap();
        }
        tips.push(tip(&rod));
        stats.push(rod.stats());
    }
    assert!((tips[0] - tips[1]).norm() < 1e-8, "{tips:?}");
    // Linearised stops within 1e-7 L of each step's solution.
    assert!((tips[0] - tips[2]).norm() < 1e-5, "{tips:?}");
    // (Newton converges in two iterations a step here: lazy needs 0.55 factorisations.)
    assert!(stats[1].refactors * 3 < stats[0].refactors, "{stats:?}");
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut beam = soft(4);
    beam.material.stiffness_damping = -0.1;
    assert!(matches!(
        RodTube::new(beam),
        Err(TubeError::InvalidParameter {
            field: "stiffness_damping",
            ..
        })
    ));
    let beam = peer_cantilever(4, RestShape::arc(Vector3::zeros(), along_x_frame(), 0.5));
    assert!(matches!(
        RodTube::new(beam),
        Err(TubeError::UnsupportedRestShape { .. })
    ));
    let r = RodRigidities {
        ea: 1.0,
        kga: 0.0,
        ei: 1.0,
        gj: 1.0,
    };
    assert!(matches!(
        RodTube::with_rigidities(soft(4), RodOptions::default(), r),
        Err(TubeError::InvalidParameter { field: "kga", .. })
    ));
    let o = RodOptions {
        tolerance: -1.0,
        ..RodOptions::default()
    };
    assert!(RodTube::with_options(soft(4), o).is_err());
    let mut rod = RodTube::new(soft(4)).unwrap();
    assert!(
        rod.add_point_torque(0.5, Vector3::new(f64::NAN, 0.0, 0.0))
            .is_err()
    );
    assert!(
        rod.prescribe(3, Field::Position, NodeDofs::default())
            .is_err()
    );
}

/// Move components `components` of every row of the rod's state by up to
/// `amplitude` (uniform, seeded).
pub(super) fn perturb(rod: &mut RodTube, seed: u64, amplitude: f64, components: &[usize]) {
    let mut rng = crate::testing::SplitMix64::new(seed);
    for row in rod.x.iter_mut() {
        for &c in components {
            row[c] += rng.uniform(-amplitude, amplitude);
        }
    }
}

/// Statics under the full load.
const STATIC: step::Mode = step::Mode::Static { lambda: 1.0 };

/// The tangent of `mode` is the derivative of its residual to 1e-5
/// relative, over the rows `rows` keeps ([`tangent_mismatch`]).
fn assert_tangent_is_exact(rod: &mut RodTube, mode: step::Mode, rows: impl Fn(usize) -> bool) {
    let worst = tangent_mismatch(rod, mode, rows);
    let theory = rod.beam().theory;
    assert!(
        worst < 1e-5,
        "{theory:?}: worst relative mismatch {worst:e}"
    );
}

/// The largest relative mismatch between the tangent of `mode` at the rod's
/// state and central differences of its residual, over the scalar rows
/// `rows` keeps (both as columns and as rows).
pub(super) fn tangent_mismatch(
    rod: &mut RodTube,
    mode: step::Mode,
    rows: impl Fn(usize) -> bool,
) -> f64 {
    rod.evaluate_public(mode, true).unwrap();
    let tangent = rod.tangent.clone();
    let n = rod.scratch.res.len();
    let mut worst: f64 = 0.0;
    for j in (0..n).filter(|&j| rows(j)) {
        let e = 1e-6;
        let x0 = rod.x.clone();
        rod.x[j / 3][j % 3] += e;
        rod.evaluate_public(mode, false).unwrap();
        let rp = rod.scratch.res.clone();
        rod.x[j / 3][j % 3] -= 2.0 * e;
        rod.evaluate_public(mode, false).unwrap();
        let rm = rod.scratch.res.clone();
        rod.x = x0;
        for i in (0..n).filter(|&i| rows(i)) {
            let fd = -(rp[i] - rm[i]) / (2.0 * e);
            let k = if i.abs_diff(j) <= tangent.half_bandwidth() {
                tangent.get(i, j)
            } else {
                0.0
            };
            worst = worst.max((k - fd).abs() / (1.0 + fd.abs()));
        }
    }
    worst
}

#[test]
fn the_tangent_is_the_derivative_of_the_residual() {
    // Statics: F = -∂r/∂x exactly (the analytic Hessian, checked by central
    // differences of the residual at a random bent state), for both rods.
    for theory in BOTH {
        let mut rod = RodTube::new(soft_rod(theory, 3)).unwrap();
        rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
        perturb(&mut rod, 5, 0.05, &[0, 1, 2]);
        assert_tangent_is_exact(&mut rod, STATIC, |_| true);
    }
}

#[test]
fn a_tip_torques_tangent_is_the_derivative_of_the_residual_in_its_plane() {
    // A point torque about y on a rod bent in the x–z plane (in-plane
    // perturbations only: there the torque is conservative, W = τ θ), for
    // both rods (the Kirchhoff rod's director is its tangent).
    for theory in BOTH {
        let mut rod = RodTube::new(soft_rod(theory, 3)).unwrap();
        rod.add_point_torque(1.0, Vector3::new(0.0, -0.02, 0.0))
            .unwrap();
        perturb(&mut rod, 7, 0.05, &[0, 2]);
        assert_tangent_is_exact(&mut rod, STATIC, |i| i % 3 != 1);
    }
}

/// Tip position at t = 0.5 s of the release from horizontal, with the
/// controlled dissipation `chi`.
fn tip_at_half_second(n: usize, dt: f64, chi: f64) -> Vector3<f64> {
    let mut beam = soft(n);
    beam.newmark = Newmark::average_acceleration(dt);
    let options = RodOptions {
        dissipation: chi,
        ..RodOptions::default()
    };
    let mut rod = RodTube::with_options(beam, options).unwrap();
    rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
    rod.recompute_acceleration().unwrap();
    for _ in 0..(0.5 / dt).round() as usize {
        rod.step().unwrap();
    }
    tip(&rod)
}

#[test]
fn the_released_trajectory_converges_in_nelt_and_dt() {
    // Against the finest run (Nelt 16, dt = 2.5e-4 s), the tip at 0.5 s (half
    // way down): the error falls with Nelt at dt = 1e-3 and with dt at Nelt
    // 16. Without dissipation the midpoint rule is of second order (each
    // halving of dt at least 2.5× smaller); the default controlled
    // dissipation (χ = 0.1, proportional to the step's strain change) is
    // of first order, and its error halves with dt once the second-order
    // part is below it (the last halving at least 1.8×).
    let chi = RodOptions::default().dissipation;
    let reference = tip_at_half_second(16, 2.5e-4, chi);
    let e = |n, dt| (tip_at_half_second(n, dt, chi) - reference).norm();
    let by_n = [e(4, 1e-3), e(8, 1e-3), e(16, 1e-3)];
    let by_dt = [e(16, 4e-3), e(16, 2e-3), e(16, 1e-3)];
    let conservative = tip_at_half_second(16, 2.5e-4, 0.0);
    let e0 = |dt| (tip_at_half_second(16, dt, 0.0) - conservative).norm();
    let by_dt0 = [e0(4e-3), e0(2e-3), e0(1e-3)];
    eprintln!(
        "tip error at 0.5 s: Nelt 4, 8, 16 {by_n:?} m; dt 4, 2, 1 ms {by_dt:?} m, χ = 0 {by_dt0:?} m"
    );
    assert!(
        by_n[0] > 2.0 * by_n[1] && by_n[1] > by_n[2],
        "in Nelt: {by_n:?}"
    );
    assert!(
        by_dt[0] > by_dt[1] && by_dt[1] > 1.8 * by_dt[2],
        "in dt: {by_dt:?}"
    );
    assert!(
        by_dt0[0] > 2.5 * by_dt0[1] && by_dt0[1] > 2.5 * by_dt0[2],
        "in dt, χ = 0: {by_dt0:?}"
    );
    assert!(by_n[2] < 1e-3, "{by_n:?}");
}

#[test]
fn a_body_lumped_at_the_free_end_sets_the_first_axial_frequency() {
    // As `beam::tests::a_body_lumped_at_the_free_end_sets_the_first_axial_frequency`:
    // the rod's axial motion is exactly linear (`|p'| - 1` is the strain), a
    // body of mass m_b at the free end gives β tan β = m_tube/m_body, and the
    // energy-consistent step (χ = 0) is the trapezoidal rule on it: its own
    // frequency (2/dt) atan(ω dt/2) to 1e-6, at body/tube ratios 1e-3, 1, 1e3.
    let c = (1e6_f64 / 1000.0).sqrt();
    for ratio in [1e-3, 1.0, 1e3] {
        let beta = crate::testing::end_mass_beta(1.0 / ratio);
        let omega = beta * c;
        let dt = (0.02 / omega).min(1e-3);
        let mut beam = soft(8);
        beam.newmark = Newmark::average_acceleration(dt);
        let options = RodOptions {
            dissipation: 0.0,
            ..RodOptions::default()
        };
        let mut rod = RodTube::with_options(beam, options).unwrap();
        let tube_mass = rod.beam().material.density * rod.section().area;
        rod.add_node_inertia(8, ratio * tube_mass, 0.0, 0.0)
            .unwrap();
        let (h, amp) = (1.0 / 8.0, 1e-4);
        let mut x = crate::DofVector::zeros(8);
        for j in 0..=8 {
            let s = j as f64 * h;
            x.position[3 * j] = [amp * (beta * s).sin(), 0.0, 0.0];
            x.position[3 * j + 1] = [amp * beta * (beta * s).cos() * h, 0.0, 0.0];
            x.position[3 * j + 2] = [-amp * beta * beta * (beta * s).sin() * h * h, 0.0, 0.0];
        }
        rod.set_state(&x, &crate::DofVector::zeros(8)).unwrap();
        let tip = |rod: &RodTube| rod.node_dofs(Field::Position, 8).unwrap().value.x;
        let (mut prev, mut t_prev) = (tip(&rod), 0.0);
        let mut crossings = Vec::new();
        while crossings.len() < 4 && rod.steps() < 100_000 {
            rod.step().unwrap();
            let (now, t) = (tip(&rod), rod.time());
            if prev.signum() != now.signum() && now != 0.0 {
                crossings.push(t_prev + (t - t_prev) * prev / (prev - now));
            }
            (prev, t_prev) = (now, t);
        }
        let half: Vec<f64> = crossings.windows(2).map(|w| w[1] - w[0]).collect();
        let measured = std::f64::consts::PI / (half.iter().sum::<f64>() / half.len() as f64);
        let discrete = 2.0 / dt * (omega * dt / 2.0).atan();
        eprintln!(
            "rod body/tube {ratio}: ω {omega:.6}, measured {:+.1e} from the trapezoidal ω",
            (measured - discrete) / discrete
        );
        assert!(
            ((measured - discrete) / discrete).abs() < 1e-6,
            "ratio {ratio}: {measured} vs {discrete}"
        );
    }
}

/// A rod of `cfg` (Nelt 3) a few steps into its fall at 0.05 s, pulled
/// along its axis at the tip (20 N: every section in tension, where the
/// tangent's transverse stiffness is not clipped), its step restarted
/// from there and perturbed by `amplitude` \[m\] per row.
pub(super) fn moving_rod(mut cfg: BeamConfig, options: RodOptions, amplitude: f64) -> RodTube {
    cfg.newmark = Newmark::average_acceleration(0.05);
    let mut rod = RodTube::with_options(cfg, options).unwrap();
    rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
    rod.add_point_force(1.0, Vector3::new(20.0, 0.0, 0.0))
        .unwrap();
    for _ in 0..4 {
        rod.step().unwrap();
    }
    rod.x_start.copy_from_slice(&rod.x);
    if let Some(b) = rod.bending.as_mut() {
        b.invalidate(false);
    }
    perturb(&mut rod, 9, amplitude, &[0, 1, 2]);
    rod
}

/// The step's tangent against central differences of its residual, on
/// [`moving_rod`] of `theory` (χ = 0).
fn step_tangent_mismatch(theory: BeamTheory, amplitude: f64) -> f64 {
    let options = RodOptions {
        dissipation: 0.0,
        ..RodOptions::default()
    };
    let mut rod = moving_rod(soft_rod(theory, 3), options, amplitude);
    let mode = step::Mode::Dynamic {
        cm: 800.0,
        cl: 700.0,
    };
    tangent_mismatch(&mut rod, mode, |_| true)
}

#[test]
fn the_step_tangent_is_the_derivative_of_the_step_residual() {
    // The midpoint step's residual (discrete gradient, inertia) against
    // its tangent, for both rods, after a few steps of the fall at 0.05 s.
    // The discrete gradient, in strain-invariant form, turns its
    // invariants' gradients with the mean strain, where the exact
    // Jacobian takes one side at the step's end: the symmetric tangent is
    // exact at the step's start and off by O(|Δy|) from it, which
    // Newton's method converges through linearly. (Nearer the start
    // than 1e-4 m, differences of 1e-6 m see Gonzalez's correction switch
    // on and off at round-off.)
    for theory in BOTH {
        let (coarse, fine) = (
            step_tangent_mismatch(theory, 1e-3),
            step_tangent_mismatch(theory, 1e-4),
        );
        assert!(
            (5.0..20.0).contains(&(coarse / fine)),
            "{theory:?}: mismatch {coarse:e} at 1e-3 m, {fine:e} at 1e-4 m: not first order"
        );
    }
}

#[test]
fn rods_a_hundred_and_ten_thousand_times_stiffer_in_stretch_find_their_static_hang() {
    // A catheter's EA/EI is ~100× the soft rod's, a guidewire's ~1e4×: the
    // load-stepped Newton used to stall on them at Nelt 16 (its steps turn
    // the rod mostly by stretching it); statics now stiffens a softer
    // solution back.
    for theory in BOTH {
        for (factor, bound) in [(100.0, 1e-3), (1e4, 1e-2)] {
            let beam = soft_rod(theory, 16);
            let mut rod = stiffer(beam, factor, factor);
            rod.solve_static()
                .unwrap_or_else(|e| panic!("{theory:?} ×{factor}: {e}"));
            // Strains of 1e-4 and below: the inextensible elastica, to the
            // 0.1 % the issue asks at ×100; ×1e4 with a displacement
            // formulation's membrane locking at Nelt 16 (0.5 % in x).
            let want = elastica_of(&rod, true).solve(4000, 40).unwrap();
            let (ex, ez) = relative_errors(tip(&rod), want.position);
            assert!(
                ex < bound && ez < bound,
                "{theory:?} ×{factor}: {ex:e} {ez:e}"
            );
        }
    }
}

#[test]
fn halved_steps_of_a_stiff_rod_keep_the_energy_check() {
    // A Kirchhoff rod 300× stiffer in stretch at 1/60 s halves many steps.
    // A halved step holds its supports where they are, which read as
    // driven, and the linearised solver's energy check was off for it: the
    // energy rose by 0.13 J in 5 s. The check is now the whole step's.
    let mut beam = soft_rod(BeamTheory::EulerBernoulli, 8);
    beam.newmark = Newmark::average_acceleration(1.0 / 60.0);
    let mut rod = stiffer(beam, 300.0, 1.0);
    rod.recompute_acceleration().unwrap();
    let mut h = rod.total_energy() - rod.load_work();
    let scale = 0.5 * rod.beam().material.density * rod.section().area * G;
    for k in 0..300 {
        rod.step().unwrap();
        let h1 = rod.total_energy() - rod.load_work();
        assert!(h1 <= h + 1e-9 * scale, "step {k}: rose by {:e} J", h1 - h);
        h = h1;
    }
}

#[test]
fn rods_up_to_ten_thousand_times_stiffer_in_stretch_fall_at_a_sixtieth_of_a_second() {
    // Both rods with EA and κGA ×300, ×1000 and ×1e4 released at 1/60 s:
    // the linearised solver's chord steps used to be taken for divergence
    // when the first step on a new factorisation outgrew the accelerated
    // one before it ("did not converge in 4 iterations"), and every halving
    // failed the same way. Divergence is now a Newton step's growth, and a
    // failed step is halved down to dt/64 (×1e4 needs it in the whip).
    for theory in BOTH {
        for factor in [300.0, 1000.0, 1e4] {
            let mut beam = soft_rod(theory, 8);
            beam.newmark = Newmark::average_acceleration(1.0 / 60.0);
            let mut rod = stiffer(beam, factor, factor);
            rod.recompute_acceleration().unwrap();
            let h0 = rod.total_energy() - rod.load_work();
            let scale = 0.5 * rod.beam().material.density * rod.section().area * G;
            let mut z_min: f64 = 0.0;
            for k in 0..120 {
                rod.step()
                    .unwrap_or_else(|e| panic!("{theory:?} ×{factor}, step {k}: {e}"));
                let rise = rod.total_energy() - rod.load_work() - h0;
                assert!(
                    rise <= 1e-9 * scale,
                    "{theory:?} ×{factor}: rose by {rise:e} J"
                );
                z_min = z_min.min(tip(&rod).z);
            }
            assert!(z_min < -0.9, "{theory:?} ×{factor}: tip down to {z_min}");
        }
    }
}

#[test]
fn a_distributed_moment_bends_both_rods_as_its_closed_form_says() {
    // A uniform moment density m about -y on the cantilever: no force, so
    // no tension and no shear; the bending moment is m (L - s), the angle
    // θ(s) = m (L s - s²/2)/EI, the tip ∫ (cos θ, sin θ) ds (Simpson,
    // 2000 intervals). m turns the tip by a quarter turn.
    for theory in BOTH {
        let mut rod = RodTube::new(soft_rod(theory, 8)).unwrap();
        let (l, ei) = (rod.beam().length, rod.rigidities().ei);
        let m = std::f64::consts::PI * ei / (l * l);
        rod.set_torque_density(Vector3::new(0.0, -m, 0.0)).unwrap();
        rod.solve_static().unwrap();
        let theta = |s: f64| m * (l * s - 0.5 * s * s) / ei;
        let k = 2000;
        let (mut x, mut z) = (0.0, 0.0);
        for i in 0..=k {
            let s = l * i as f64 / k as f64;
            let w = if i == 0 || i == k {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            x += w * theta(s).cos();
            z += w * theta(s).sin();
        }
        let (x, z) = (x * l / (3.0 * k as f64), z * l / (3.0 * k as f64));
        let t = tip(&rod);
        // Measured 1e-9 and 7e-9 of L at Nelt 8 (Simpson's error: 1e-13).
        assert!(
            (t.x - x).abs() < 1e-7 * l && (t.z - z).abs() < 1e-7 * l,
            "{theory:?}: tip {t:?} vs ({x}, {z})"
        );
    }
}

/// Stiffness-proportional damping `β` on a rod is Rayleigh's: a clamped
/// rod's first axial mode, `ω₁ = (π/2) √(E/ρ) / L`, decays with the damping
/// ratio `β ω₁ / 2` (a fixed–free bar's modes are not coupled by
/// `C = β K`). Released from a static end pull, the tip's peaks after four
/// periods (the higher modes, damped in proportion to their frequency,
/// gone by then to 1e-3 of the motion) give the logarithmic
/// decrement `2π ζ / √(1 - ζ²)`. The controlled dissipation `χ` adds its
/// `χ dt / 2` to `β` (`RodOptions::dissipation`), the cable's χ = 2 among
/// them. Every rod; 1 m nylon, r = 4 mm, `ω₁ dt` = 0.036 (the midpoint
/// rule's error in the decay, `O((ω dt)²)`, is 1e-4; what is left of the
/// higher modes after four periods moves the decrement by under 1 %):
/// within 2 %.
#[test]
fn a_rods_stiffness_damping_damps_its_first_axial_mode_as_rayleighs() {
    use crate::spec::{Material, TubeSpec};
    let (l, r, dt) = (1.0, 0.004, 2e-5);
    let nylon = Material::NYLON_12;
    let omega = 0.5 * std::f64::consts::PI * (nylon.youngs_modulus / nylon.density).sqrt() / l;
    let beta = 2.0 * 0.02 / omega;
    for (spec, chi) in [
        (
            TubeSpec::rod(l, r, nylon.with_damping(0.0, beta), 8),
            RodOptions::default().dissipation,
        ),
        (
            TubeSpec::kirchhoff_rod(l, r, nylon.with_damping(0.0, beta), 8),
            RodOptions::default().dissipation,
        ),
        (
            TubeSpec::cable(l, r, nylon.with_damping(0.0, beta), 8),
            RodOptions::real_time().dissipation,
        ),
    ] {
        let name = spec.model.name();
        let mut rod = spec.with_dt(dt).build().unwrap();
        let area = std::f64::consts::PI * r * r;
        rod.add_point_force(
            l,
            Vector3::new(nylon.youngs_modulus * area * 1e-5, 0.0, 0.0),
        )
        .unwrap();
        rod.solve_static().unwrap();
        rod.clear_loads();
        let period = 2.0 * std::f64::consts::PI / omega;
        let steps = (8.5 * period / dt) as usize;
        let u: Vec<f64> = (0..steps)
            .map(|_| {
                rod.step().unwrap();
                rod.position_at(l).unwrap().x - l
            })
            .collect();
        // Peaks, each refined by the parabola through its three samples.
        let from = (4.0 * period / dt) as usize;
        let peaks: Vec<f64> = (from..u.len() - 1)
            .filter(|&i| u[i] > u[i - 1] && u[i] >= u[i + 1] && u[i] > 0.0)
            .map(|i| {
                let (a, b, c) = (u[i - 1], u[i], u[i + 1]);
                b - 0.125 * (c - a) * (c - a) / (a - 2.0 * b + c)
            })
            .collect();
        assert!(peaks.len() >= 4, "{name}: {} peaks", peaks.len());
        let decrement = (peaks[0] / peaks[3]).ln() / 3.0;
        let zeta = decrement
            / (4.0 * std::f64::consts::PI * std::f64::consts::PI + decrement * decrement).sqrt();
        let want = 0.5 * (beta + 0.5 * chi * dt) * omega;
        assert!(
            (zeta / want - 1.0).abs() < 2e-2,
            "{name}: damping ratio {zeta}, Rayleigh's (β + χ dt/2) ω₁/2 = {want}"
        );
    }
}

/// The rigid pendulum's period for a 90° amplitude, `T = 4 √(2L/3g)
/// K(sin 45°)` (`K` the complete elliptic integral of the first kind, by
/// the arithmetic-geometric mean) \[s\].
fn rigid_pendulum_period(l: f64) -> f64 {
    let k = std::f64::consts::FRAC_1_SQRT_2;
    let (mut a, mut b) = (1.0_f64, (1.0 - k * k).sqrt());
    for _ in 0..8 {
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    4.0 * (2.0 * l / (3.0 * G)).sqrt() * std::f64::consts::FRAC_PI_2 / a
}

/// `rod` (1 m, on a ball support at `s = 0`, horizontal) released under
/// gravity: the time from its first to its third crossing of the vertical
/// (a period) and the largest change of its end-to-end distance \[m\].
fn swing(mut rod: RodTube, period: f64) -> Result<(f64, f64)> {
    let (l, dt) = (rod.beam.length, rod.beam.newmark.dt);
    let weight = rod.beam.material.density * rod.section().area * G;
    rod.set_force_density(Vector3::new(0.0, -weight, 0.0))?;
    let mut crossings = Vec::new();
    let mut last = rod.position_at(l)?.x;
    let (mut t, mut stretch) = (0.0, 0.0_f64);
    while crossings.len() < 3 && t < 2.0 * period {
        rod.step()?;
        t += dt;
        let x = rod.position_at(l)?.x;
        if (x > 0.0) != (last > 0.0) {
            crossings.push(t - dt * x / (x - last));
        }
        last = x;
        let chord = rod.position_at(l)? - rod.position_at(0.0)?;
        stretch = stretch.max((chord.norm() - l).abs());
    }
    assert_eq!(crossings.len(), 3, "{crossings:?}");
    Ok((crossings[2] - crossings[0], stretch))
}

/// A rod on a ball support released from horizontal swings with the
/// period it has at small steps, at a game's step too, where its chords
/// turn 0.06 rad a step. The straight path between a turning chord's ends
/// is shorter by `Δθ²/8`: a discrete gradient averaged along it hands the
/// stiff stretch a push that slows its swing; the strain-invariant one
/// does not. Every rod (the shearable and shear-rigid ones, the real-time
/// cable) with every solver, 8 elements (1 m, r = 1 cm, ρ = 1000 kg/m³),
/// 60 Hz and 1 kHz, `E` from 1e8 to 2e11 Pa, where the rod is a rigid
/// pendulum, `T = 4 √(2L/3g) K(sin 45°)`: within 0.5 % (the midpoint
/// rule's own error is `(ω dt)²/12` ≈ 3e-4 at 60 Hz), its chord stretched
/// at most 10× the physical stretch (Newton's at 1 kHz) plus a nanometre.
/// (Softer, this rod bends as it swings: at `E = 1e7` its third bending
/// mode has `ω dt` = 0.5 at 60 Hz, and the midpoint rule's `(ω dt)²/12`
/// moves its period from the 1 kHz one: docs/benchmarks.md.)
#[test]
fn a_stiff_rod_swings_with_the_rigid_pendulums_period_at_game_steps() {
    use crate::spec::{Material, TubeSpec};
    let l = 1.0;
    let rigid = rigid_pendulum_period(l);
    assert!((rigid - 1.9333).abs() < 1e-4, "{rigid}");
    for e in [1e8, 1e9, 1e10, 1e11, 2e11] {
        let material = Material::new(e, 0.3, 1000.0);
        let cases = [
            (TubeSpec::rod(l, 0.01, material, 8), RodOptions::default()),
            (
                TubeSpec::kirchhoff_rod(l, 0.01, material, 8),
                RodOptions::default(),
            ),
            (
                TubeSpec::cable(l, 0.01, material, 8),
                RodOptions::real_time(),
            ),
        ];
        for (spec, base) in cases {
            let beam = spec
                .with_supports(vec![crate::Support::ball(0)])
                .beam_config()
                .unwrap();
            let run = |dt: f64, solver: RodSolver| {
                let mut b = beam.clone();
                b.newmark.dt = dt;
                let name = format!(
                    "{:?} {:?} {solver:?} E {e:e} dt {dt:.4}",
                    b.theory, base.bending
                );
                let rod = RodTube::with_options(b, RodOptions { solver, ..base }).unwrap();
                let out = swing(rod, rigid).unwrap_or_else(|err| panic!("{name}: {err:?}"));
                (name, out)
            };
            let (_, (_, physical)) = run(1e-3, RodSolver::Newton);
            for solver in [
                RodSolver::Newton,
                RodSolver::Linearised,
                RodSolver::SingleSolve,
            ] {
                for dt in [1e-3, 1.0 / 60.0] {
                    let (name, (period, stretch)) = run(dt, solver);
                    let err = period / rigid - 1.0;
                    assert!(
                        err.abs() < 5e-3,
                        "{name}: period {period} s, the rigid pendulum's {rigid} s ({:+.2} %)",
                        100.0 * err
                    );
                    assert!(
                        stretch < 10.0 * physical + 1e-9,
                        "{name}: chord stretched {stretch:e} m, {physical:e} m physically"
                    );
                }
            }
        }
    }
}

/// The complete elliptic integrals `(K(k), E(k))` by the
/// arithmetic-geometric mean.
fn elliptic(k: f64) -> (f64, f64) {
    let (mut a, mut b, mut c) = (1.0_f64, (1.0 - k * k).sqrt(), k);
    let (mut sum, mut weight) = (0.5 * c * c, 0.5);
    for _ in 0..12 {
        c = 0.5 * (a - b);
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
        weight *= 2.0;
        sum += weight * c * c;
    }
    let big_k = std::f64::consts::FRAC_PI_2 / a;
    (big_k, big_k * (1.0 - sum))
}

/// A cantilever loaded along its axis past its buckling load stays
/// straight under Newton's load increments, an equilibrium unstable in
/// the two directions of its first mode; the static solve reads that in
/// its tangent's inertia and leaves it for the buckled branch, which
/// Euler's elastica gives in closed form: with `λ = √(P/EI)` and
/// `k = sin(α/2)` (`α` the tip's turn), `K(k) = λL`, the tip's deflection
/// `2k/λ` and its distance along the load `(2E(k) - K(k))/λ`. At 1.5× the
/// Euler load `π²EI/4L²`, 16 elements, every rod: within 1e-3 (the soft
/// rod stretches and shears by 1e-4 under the load). Below it (0.9×) the
/// straight rod is stable and stays straight.
#[test]
fn a_column_past_its_buckling_load_finds_the_buckled_elastica() {
    let cable = (BeamTheory::EulerBernoulli, RodOptions::real_time());
    for (theory, options) in BOTH
        .map(|t| (t, RodOptions::default()))
        .into_iter()
        .chain([cable])
    {
        let l = 1.0;
        let probe = RodTube::new(soft_rod(theory, 16)).unwrap();
        let ei = probe.rigidities().ei;
        let euler = std::f64::consts::PI.powi(2) * ei / (4.0 * l * l);
        for ratio in [0.9, 1.5] {
            let p = ratio * euler;
            let mut rod = RodTube::with_options(soft_rod(theory, 16), options).unwrap();
            rod.add_point_force(l, Vector3::new(-p, 0.0, 0.0)).unwrap();
            rod.solve_static().unwrap();
            let tip = rod.position_at(l).unwrap();
            let lateral = (tip.y * tip.y + tip.z * tip.z).sqrt();
            let name = format!("{theory:?} {:?} ×{ratio}", options.bending);
            assert_eq!(rod.unstable_directions(), 0, "{name}: unstable");
            if ratio < 1.0 {
                assert!(lateral < 1e-9, "{name}: deflected {lateral} m");
                continue;
            }
            let lambda = (p / ei).sqrt();
            let (mut lo, mut hi) = (0.0, 1.0 - 1e-12);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if elliptic(mid).0 < lambda * l {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let k = 0.5 * (lo + hi);
            let (big_k, big_e) = elliptic(k);
            let (deflection, along) = (2.0 * k / lambda, (2.0 * big_e - big_k) / lambda);
            assert!(
                (lateral - deflection).abs() < 1e-3 * l && (tip.x - along).abs() < 1e-3 * l,
                "{name}: tip at {:.5} along, {lateral:.5} across; the elastica's {along:.5}, {deflection:.5}",
                tip.x
            );
        }
    }
}
