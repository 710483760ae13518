//! The isotropic-bending rod ([`RodBending::Isotropic`]) and one solve a
//! step ([`RodSolver::SingleSolve`]) against independent truths: the
//! general path's step for the same density, central differences of the
//! step residual, the inextensible elastica (its continuum limit), the
//! closed-form circle of its own energy, the linear Euler-Bernoulli beam,
//! and the energy over the release.

use super::tests::{G, relative_errors, release_with, soft};
use super::tests_kirchhoff::elastica_without_shear;
use super::*;
use crate::TubeModel;

fn isotropic(elements: usize) -> BeamConfig {
    let mut beam = soft(elements);
    beam.theory = BeamTheory::EulerBernoulli;
    beam
}

fn options(solver: RodSolver, dissipation: f64) -> RodOptions {
    RodOptions {
        solver,
        dissipation,
        bending: RodBending::Isotropic,
        ..RodOptions::default()
    }
}

fn tip(rod: &RodTube) -> Vector3<f64> {
    rod.position_at(rod.beam().length).unwrap() - rod.position_at(0.0).unwrap()
}

/// [`super::tests::moving_rod`], isotropic, Newton's iterations, χ `chi`.
fn moving_rod(chi: f64, amplitude: f64) -> RodTube {
    super::tests::moving_rod(isotropic(3), options(RodSolver::Newton, chi), amplitude)
}

#[test]
fn the_isotropic_step_is_the_general_one_for_the_same_density() {
    // The constant bending matrix and the stretch-only points against the
    // general path (six slots, the density's Hessians) on the same state:
    // residual and tangent. They differ only in where Gonzalez's
    // correction goes (the stretch's slot alone, or spread over the
    // bending's too): O(|Δy|⁵) of the energy, 1e-7 N here; and in the
    // derivative of the stretch's mean slope `φ̄`, exact difference
    // quotient or two-point Gauss along the invariant, O(|ΔA|²) apart.
    for chi in [0.0, 2.0] {
        let mut rod = moving_rod(chi, 1e-3);
        let mode = step::Mode::Dynamic {
            cm: 800.0,
            cl: 700.0,
        };
        rod.evaluate_public(mode, true).unwrap();
        let (res, tangent) = (rod.scratch.res.clone(), rod.tangent.clone());
        rod.evaluate_general_public(mode, true).unwrap();
        let scale = res.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let worst = res
            .iter()
            .zip(&rod.scratch.res)
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            worst < 1e-8 * scale,
            "χ {chi}: residual {worst:e} of {scale:e}"
        );
        let (lean, general) = (tangent.to_dense(), rod.tangent.to_dense());
        let gap = (&lean - &general).abs().max() / general.abs().max();
        assert!(gap < 1e-7, "χ {chi}: tangent {gap:e}");
    }
}

#[test]
fn the_isotropic_step_tangent_is_the_derivative_of_its_residual_in_tension() {
    // Where every section is in tension the clipped transverse stiffness
    // is the exact one. The stretch's discrete gradient in invariant form
    // turns with the mean chord, where the exact Jacobian takes one side
    // at the step's end, and the dissipation's metric follows the iterate
    // (its turning left out): the tangent is off by O(|Δy|) from the
    // step's start, first order against central differences.
    let mode = step::Mode::Dynamic {
        cm: 800.0,
        cl: 700.0,
    };
    for chi in [0.0, 2.0] {
        let [start, coarse, fine] = [0.0, 1e-4, 1e-5].map(|amplitude| {
            let mut rod = moving_rod(chi, amplitude);
            super::tests::tangent_mismatch(&mut rod, mode, |_| true)
        });
        assert!(
            start < 1e-6,
            "χ {chi}: mismatch {start:e} at the step's start"
        );
        assert!(
            (5.0..20.0).contains(&(coarse / fine)),
            "χ {chi}: mismatch {coarse:e} at 1e-4 m, {fine:e} at 1e-5 m: not first order"
        );
    }
}

/// The tip of the 16-element isotropic rod hanging under gravity, with
/// `EA` times `stiffen`, against the elastica without shear of that `EA`
/// (`inextensible`: of none): relative errors in x and z.
fn hang_errors(stiffen: f64, inextensible: bool) -> (f64, f64) {
    let beam = isotropic(16);
    let r = RodTube::new(beam.clone()).unwrap().rigidities();
    let rig = RodRigidities {
        ea: stiffen * r.ea,
        ..r
    };
    let mut rod = RodTube::with_rigidities(beam, options(RodSolver::default(), 0.1), rig).unwrap();
    rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
    rod.solve_static().unwrap();
    let ea = (!inextensible).then_some(rig.ea);
    let want = elastica_without_shear(&rod, ea).solve(4000, 40).unwrap();
    relative_errors(tip(&rod), want.position)
}

#[test]
fn a_stiff_isotropic_rod_hangs_as_the_inextensible_elastica() {
    // Its continuum limit: the bending `|p''|²` is the curvature's where
    // `|p'| = 1`. EA ×100 leaves strains of 1e-4.
    let (ex, ez) = hang_errors(100.0, true);
    // Measured 3.1e-4 and 4.7e-4 (the Kirchhoff rod's at ×10).
    assert!(ex < 1e-3 && ez < 1e-3, "{ex:e} {ez:e}");
}

#[test]
fn the_soft_isotropic_rod_hangs_within_its_stretch_of_the_extensible_elastica() {
    // The soft cantilever stretches by up to 1 % at the clamp, where its
    // bending is that much stiffer than the curvature's: its tip stays
    // within 1 % of the extensible elastica without shear.
    let (ex, ez) = hang_errors(1.0, false);
    assert!(ex < 1e-2 && ez < 1e-2, "{ex:e} {ez:e}");
}

#[test]
fn a_tip_moment_rolls_the_isotropic_rod_into_the_circle_of_its_own_energy() {
    // Under a tip moment M alone the rod is a uniform arc of stretch λ and
    // curvature κ (per rest length), with `ψ = ½ EA (λ - 1)² + ½ EI λ² κ²`:
    // `EA (λ - 1) + EI λ κ² = 0` and `EI λ² κ = M`. Its spatial radius is
    // `λ/κ`, 0.3 % under L/2π for the soft rod at M = 2π EI/L (the curvature
    // energy's circle has λ = 1 and radius L/2π exactly).
    let mut rod = RodTube::with_options(isotropic(16), options(RodSolver::default(), 0.1)).unwrap();
    let (l, r) = (rod.beam().length, rod.rigidities());
    let m = std::f64::consts::TAU * r.ei / l;
    rod.add_point_torque(l, Vector3::new(0.0, -m, 0.0)).unwrap();
    rod.solve_static().unwrap();
    let (mut lambda, mut kappa) = (1.0, m / r.ei);
    for _ in 0..50 {
        kappa = m / (r.ei * lambda * lambda);
        lambda = r.ea / (r.ea + r.ei * kappa * kappa);
    }
    let radius = lambda / kappa;
    // The arc's turn `κ L` passes 2π: half the rest length is past half a
    // turn. Its radius from three points (centre: the normal at the clamp).
    let p = |s: f64| rod.position_at(s).unwrap();
    let (a, b) = (p(0.0), p(0.25 * l));
    // Centre on the clamp's normal (−z or +z): |b - c| = |a - c| = R.
    let c_up = a + Vector3::new(0.0, 0.0, radius);
    let c_down = a - Vector3::new(0.0, 0.0, radius);
    let fit = ((b - c_up).norm() - radius)
        .abs()
        .min(((b - c_down).norm() - radius).abs());
    assert!(fit < 1e-4 * radius, "{fit:e} of {radius}");
    assert!(
        (radius - l / std::f64::consts::TAU).abs() > 1e-3 * radius,
        "it is not the curvature's circle"
    );
}

#[test]
fn small_deformations_of_the_isotropic_rod_give_the_linear_euler_bernoulli_beam() {
    super::tests::small_deformations_give_the_linear_beam(
        isotropic(8),
        options(RodSolver::default(), 0.1),
    );
}

#[test]
fn the_released_isotropic_rod_never_gains_energy_with_any_solver() {
    // Every solver at the rates and MuJoCo's 0.05 s, and one solve
    // a step at 1/30 s: H only falls (no explosion: a failed step panics).
    for (solver, chi) in [
        (RodSolver::Linearised, 0.1),
        (RodSolver::SingleSolve, 2.0),
        (RodSolver::SingleSolve, 0.1),
    ] {
        for (n, dt, seconds) in [
            (2, 1.0 / 60.0, 20.0),
            (5, 1.0 / 60.0, 20.0),
            (16, 1.0 / 60.0, 10.0),
            (5, 1.0 / 30.0, 20.0),
            (8, 1e-3, 2.0),
            (5, 0.05, 20.0),
        ] {
            let (rise, change, z_min, scale) =
                release_with(isotropic(n), dt, options(solver, chi), seconds);
            assert!(
                rise <= 1e-9 * scale,
                "{solver:?} χ {chi}, Nelt {n}, dt {dt}: rose by {rise:e} J"
            );
            assert!(
                change < 0.0 && z_min < -0.9,
                "{solver:?}, Nelt {n}, dt {dt}: {change:e} J, tip {z_min}"
            );
        }
    }
    // χ = 0 with Newton: conserved to the tolerance over the fall.
    super::tests::assert_conserved_over_the_fall(
        isotropic(8),
        options(RodSolver::Newton, 0.0),
        1e-8,
    );
}

#[test]
fn one_solve_a_step_follows_the_converged_step_and_its_clamp_force() {
    // The same rod and dissipation, one solve a step against iterations
    // to 1e-6 L, over the first second (the fall and the whip): the tip's
    // largest distance, and the largest difference of the force on the
    // clamp, which one solve takes from its linearised residual `r − K Δx`
    // and the converged step from the residual itself.
    let run = |solver: RodSolver, dt: f64| {
        let mut cfg = isotropic(5);
        cfg.newmark = Newmark::average_acceleration(dt);
        let mut rod = RodTube::with_options(cfg, options(solver, 2.0)).unwrap();
        rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
        let every = (0.1 / dt).round() as usize;
        (1..=10 * every)
            .filter_map(|k| {
                rod.step().unwrap();
                let force = rod.node_load_on_support(0).unwrap().0;
                (k % every == 0).then(|| [tip(&rod), force])
            })
            .collect::<Vec<_>>()
    };
    let weight = {
        let rod = RodTube::new(isotropic(5)).unwrap();
        rod.beam().material.density * rod.section().area * G * rod.beam().length
    };
    for (dt, bound, force_bound) in [(1e-3, 1e-4, 1e-3), (1.0 / 60.0, 2e-2, 1e-1)] {
        let (a, b) = (
            run(RodSolver::SingleSolve, dt),
            run(RodSolver::Linearised, dt),
        );
        let worst = |pick: usize| {
            a.iter()
                .zip(&b)
                .map(|(p, q)| (p[pick] - q[pick]).norm())
                .fold(0.0, f64::max)
        };
        let (tip_off, force_off) = (worst(0), worst(1) / weight);
        assert!(tip_off < bound, "dt {dt}: {tip_off:e}");
        assert!(
            force_off < force_bound,
            "dt {dt}: {force_off:e} of the weight"
        );
    }
}

#[test]
fn isotropic_bending_is_the_shear_rigid_rods_only() {
    let beam = soft(4);
    let refused = |r: Result<()>| {
        let err = r.unwrap_err();
        assert!(
            matches!(
                err,
                TubeError::InvalidParameter {
                    field: "bending",
                    ..
                }
            ),
            "{err}"
        );
    };
    let iso = options(RodSolver::default(), 0.1);
    refused(RodTube::with_options(beam.clone(), iso).map(|_| ()));
    refused(RodTube::new(beam).unwrap().set_options(iso));
}

#[test]
fn switching_the_bending_keeps_the_state_and_changes_the_energy() {
    // Set on a rod at rest under gravity: the same state, the energy of the
    // new density (its bending the curvature's plus `½ EI (p'·p'')²`).
    let mut rod = RodTube::new(isotropic(8)).unwrap();
    rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
    rod.solve_static().unwrap();
    let (before, u0) = (tip(&rod), rod.energies().elastic_position);
    rod.set_options(options(RodSolver::SingleSolve, 2.0))
        .unwrap();
    let u1 = rod.energies().elastic_position;
    assert_eq!(tip(&rod), before);
    assert!(u1 > u0 && u1 < 1.01 * u0, "{u0} → {u1}");
    rod.step().unwrap();
}
