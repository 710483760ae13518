//! Contacts against the ground plane `z = 0`: resting, energy, jitter,
//! Coulomb friction on a slope.

use super::*;
use crate::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube};
use crate::{Newmark, RestShape};

const RADIUS: f64 = 0.01;
const SECTIONS: usize = 33;

/// A free steel tube (1 m, r = 1 cm), lightly stiffness-damped, lying along
/// x at height `z0` [m] (its axis), under gravity `g`.
fn free_tube(z0: f64, g: Vector3<f64>) -> BeamTube {
    let mut material = BeamMaterial::from_poisson(2e11, 0.3, 7800.0).unwrap();
    material.stiffness_damping = 1e-4;
    let mut t = BeamTube::new(BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: RADIUS,
        material,
        elements: 8,
        rest: RestShape::straight(Vector3::new(0.0, 0.0, z0), crate::geometry::along_x_frame()),
        supports: Vec::new(),
        newmark: Newmark::average_acceleration(1e-3),
        theory: BeamTheory::Timoshenko,
    })
    .unwrap();
    t.set_gravity(g).unwrap();
    t
}

fn sections(t: &dyn TubeModel) -> Vec<Vector3<f64>> {
    (0..SECTIONS)
        .map(|i| t.position_at(i as f64 / (SECTIONS - 1) as f64).unwrap())
        .collect()
}

/// Step once and resolve the sections that overlap the ground.
fn step_on_ground(t: &mut dyn TubeModel, solver: &mut ContactSolver, mu: f64) -> ContactReport {
    let before = sections(t);
    t.step().unwrap();
    let after = sections(t);
    let contacts: Vec<Contact> = after
        .iter()
        .zip(&before)
        .enumerate()
        .filter(|(_, (p, _))| p.z < RADIUS)
        .map(|(i, (p, q))| {
            Contact::new(i as f64 / (SECTIONS - 1) as f64, Vector3::z(), RADIUS - p.z)
                .with_friction(mu, p - q)
        })
        .collect();
    solver.resolve(t, &contacts).unwrap()
}

#[test]
fn a_tube_dropped_on_the_ground_comes_to_rest_on_it_without_gaining_energy_or_jitter() {
    // Dropped from 2 cm above the ground: it lands, stays out (penetration at
    // the sections below 1 % of b), its energy T + U - SᵀX (gravity's
    // potential included) never rises above where it started, and at rest
    // no section moves by more than 1e-9 m a step.
    let g = Vector3::new(0.0, 0.0, -9.81);
    let mut t = free_tube(RADIUS + 0.02, g);
    let mut solver = ContactSolver::default();
    let e0 = t.total_energy() - t.load_work();
    let (mut worst_depth, mut worst_rise, mut jitter) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut active = 0;
    for k in 0..2000 {
        let before = sections(&t);
        let report = step_on_ground(&mut t, &mut solver, 0.3);
        let after = sections(&t);
        worst_depth = worst_depth.max(after.iter().map(|p| RADIUS - p.z).fold(0.0, f64::max));
        worst_rise = worst_rise.max(t.total_energy() - t.load_work() - e0);
        if k >= 1900 {
            jitter = jitter.max(
                after
                    .iter()
                    .zip(&before)
                    .map(|(a, b)| (a - b).norm())
                    .fold(0.0, f64::max),
            );
        }
        active = report.active;
    }
    eprintln!(
        "deepest {worst_depth:e} m, energy rise {worst_rise:e} J, jitter {jitter:e} m, {active} sections in contact"
    );
    assert!(worst_depth < 0.01 * RADIUS, "{worst_depth:e}");
    assert!(
        worst_rise <= 1e-9 * e0.abs(),
        "energy rose by {worst_rise:e} J"
    );
    assert!(jitter < 1e-9, "{jitter:e}");
    assert!(active >= 2, "it rests on the ground: {active}");
    let z = t.position_at(0.5).unwrap().z;
    assert!((z - RADIUS).abs() < 1e-4, "resting on the ground: {z}");
}

#[test]
fn coulomb_friction_holds_a_tube_on_a_slope_above_tan_theta_and_lets_it_slide_below() {
    // The ground tilted by θ = 0.3 rad (gravity turned instead): resting on
    // it, a tube with μ = 0.4 > tan θ = 0.309 stays put; with μ = 0.2 it
    // slides down as a block, x(t) = ½ g (sin θ - μ cos θ) t² (to 2 %).
    let theta: f64 = 0.3;
    let g = 9.81 * Vector3::new(theta.sin(), 0.0, -theta.cos());
    for (mu, slides) in [(0.4, false), (0.2, true)] {
        let mut t = free_tube(RADIUS, g);
        let mut solver = ContactSolver::default();
        let x0 = t.position_at(0.5).unwrap().x;
        let time = 0.5;
        for _ in 0..500 {
            step_on_ground(&mut t, &mut solver, mu);
        }
        let moved = t.position_at(0.5).unwrap().x - x0;
        let expected = 0.5 * 9.81 * (theta.sin() - mu * theta.cos()) * time * time;
        eprintln!(
            "μ {mu}: moved {moved:e} m (Coulomb: {})",
            if slides { expected } else { 0.0 }
        );
        if slides {
            assert!(
                (moved - expected).abs() < 0.02 * expected,
                "{moved} vs {expected}"
            );
        } else {
            assert!(moved.abs() < 1e-6, "stuck: {moved:e}");
        }
    }
}

#[test]
fn every_model_rests_on_the_ground_through_its_own_factorisation() {
    // The same drop for the paper's model, the curved tube (on a straight
    // rest shape) and the rod: each resolves its contacts through its own
    // step matrix, and each ends up resting on the ground, out of it.
    let g = Vector3::new(0.0, 0.0, -9.81);
    let beam = |supports| BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: RADIUS,
        material: {
            let mut m = BeamMaterial::from_poisson(1e9, 0.3, 1000.0).unwrap();
            m.mass_damping = 20.0;
            m
        },
        elements: 8,
        rest: RestShape::straight(
            Vector3::new(0.0, 0.0, RADIUS + 0.01),
            crate::geometry::along_x_frame(),
        ),
        supports,
        newmark: Newmark::average_acceleration(1e-3),
        theory: BeamTheory::Timoshenko,
    };
    let paper = crate::TubeConfig {
        params: crate::TubeParams {
            length: 1.0,
            inner_radius: 0.0,
            outer_radius: RADIUS,
            stiffness: 100.0,
            twist_stiffness: 1.0,
            density: 1000.0,
            damping: 20_000.0,
        },
        elements: 8,
        rest: RestShape::straight(
            Vector3::new(0.0, 0.0, RADIUS + 0.01),
            crate::geometry::along_x_frame(),
        ),
        supports: Vec::new(),
        newmark: Newmark::average_acceleration(1e-3),
    };
    let models: Vec<(&str, Box<dyn TubeModel>)> = vec![
        ("paper", Box::new(crate::PaperTube::new(paper).unwrap())),
        (
            "curved",
            Box::new(crate::CurvedTube::beam(beam(Vec::new())).unwrap()),
        ),
        (
            "rod",
            Box::new(crate::RodTube::new(beam(Vec::new())).unwrap()),
        ),
    ];
    for (name, mut t) in models {
        t.set_gravity(g).unwrap();
        let mut solver = ContactSolver::default();
        let mut deepest = 0.0_f64;
        for _ in 0..1500 {
            step_on_ground(t.as_mut(), &mut solver, 0.3);
            deepest = deepest.max(
                sections(t.as_ref())
                    .iter()
                    .map(|p| RADIUS - p.z)
                    .fold(0.0, f64::max),
            );
        }
        let z = t.position_at(0.5).unwrap().z;
        eprintln!("{name}: deepest {deepest:e} m, middle at z = {z:e} m");
        assert!(deepest < 0.01 * RADIUS, "{name}: {deepest:e}");
        assert!((z - RADIUS).abs() < 1e-3 * RADIUS, "{name}: resting at {z}");
    }
}

/// A contact solve refused with one of the typed input errors.
pub(super) fn rejected(r: &Result<ContactReport>) -> bool {
    matches!(
        r,
        Err(TubeError::InvalidParameter { .. }
            | TubeError::NonFinite { .. }
            | TubeError::ArcLengthOutOfRange { .. })
    )
}

#[test]
fn bad_contacts_are_typed_errors_and_change_nothing() {
    let mut t = free_tube(RADIUS, Vector3::zeros());
    let mut solver = ContactSolver::default();
    t.step().unwrap();
    let before = sections(&t);
    let good = Contact::new(0.5, Vector3::z(), 1e-3);
    for (bad, what) in [
        (Contact { s: 1.5, ..good }, "s past L"),
        (
            Contact {
                s: f64::NAN,
                ..good
            },
            "s NaN",
        ),
        (
            Contact {
                depth: f64::INFINITY,
                ..good
            },
            "depth infinite",
        ),
        (
            Contact {
                normal: Vector3::new(0.0, 0.0, 2.0),
                ..good
            },
            "normal not unit",
        ),
        (
            Contact {
                friction: -0.1,
                ..good
            },
            "friction negative",
        ),
        (
            Contact {
                motion: Vector3::new(f64::NAN, 0.0, 0.0),
                ..good
            },
            "motion NaN",
        ),
    ] {
        let r = solver.resolve(&mut t, &[good, bad]);
        assert!(rejected(&r), "{what}: {r:?}");
        assert_eq!(
            sections(&t),
            before,
            "{what}: a rejected contact moved the tube"
        );
    }
    assert_eq!(
        solver.resolve(&mut t, &[]).unwrap(),
        ContactReport::default()
    );
}

#[test]
fn cached_compliance_columns_give_the_per_row_solves_answer() {
    // A tube rolling and settling on a plane whose normal is off every
    // axis (so the rows mix the cached x, y, z columns of both fields),
    // through a solver kept across steps (its columns cached while the
    // factorisation stays). At every step a copy of the tube is resolved
    // against the same contacts by a fresh solver (a solve per row): the
    // two corrections agree to round-off, 1e-13 m (measured 7e-15: the
    // nearly singular W of 33 sections on 8 elements amplifies ε; a column
    // dropped from the mix is 1e-6 off). Trajectories compared
    // over many steps would amplify the round-off through the contacts'
    // discrete choices, so each step is compared from the same state).
    let g = Vector3::new(0.0, 0.0, -9.81);
    let n = Vector3::new(0.1, 0.05, 1.0).normalize();
    let mut t = free_tube(RADIUS + 0.005, g);
    let mut kept = ContactSolver::default();
    let (mut worst, mut compared) = (0.0_f64, 0);
    for _ in 0..300 {
        let before = sections(&t);
        t.step().unwrap();
        let found: Vec<Contact> = sections(&t)
            .iter()
            .zip(&before)
            .enumerate()
            .filter(|(_, (p, _))| n.dot(p) < RADIUS)
            .map(|(i, (p, q))| {
                Contact::new(i as f64 / (SECTIONS - 1) as f64, n, RADIUS - n.dot(p))
                    .with_friction(0.3, p - q)
            })
            .collect();
        let mut copy = t.clone();
        kept.resolve(&mut t, &found).unwrap();
        ContactSolver::default().resolve(&mut copy, &found).unwrap();
        if kept
            .caches
            .iter()
            .any(|c| c.stable && !c.columns.is_empty())
        {
            compared += 1;
            for (a, b) in sections(&t).iter().zip(&sections(&copy)) {
                worst = worst.max((a - b).norm());
            }
        }
        t = copy; // go on from the per-row answer: both paths see the same states
    }
    eprintln!("cached against per-row columns: {worst:e} m apart over {compared} steps");
    assert!(compared > 100, "the cache was used: {compared}");
    assert!(worst < 1e-13, "{worst:e}");
}

#[test]
fn a_tube_lying_across_a_slope_rolls_down_it_as_a_cylinder_does() {
    // Friction acts at the section's surface, b from the axis: its torque
    // turns the section. A tube lying across a slope of θ = 0.2 rad with
    // μ = 1 (rolling needs μ ≥ tan θ / 3 for a solid section) rolls: its axis
    // goes down the slope by ½ g sin θ / (1 + (a² + b²)/2b²) t² (the rolling
    // annulus, I = ½ m (a² + b²)), to 1 % (measured 0.2 %), and it turns by
    // the distance over b about its axis (no slip, to 1e-6). The contacts'
    // slip is the contact point's: the axis' motion and the section's turn.
    // The models with rotation fields (paper, beam, curved) roll; a tube
    // along the slope's fall line slides or sticks instead (the slope test).
    let theta: f64 = 0.2;
    let g = 9.81 * Vector3::new(0.0, theta.sin(), -theta.cos());
    let (a, b) = (0.0, RADIUS);
    let mut t = free_tube(RADIUS, g);
    let mut solver = ContactSolver::default();
    let y0 = t.position_at(0.5).unwrap().y;
    let steps = 500;
    let s = |i: usize| i as f64 / (SECTIONS - 1) as f64;
    let turns = |t: &BeamTube| -> Vec<Vector3<f64>> {
        (0..SECTIONS)
            .map(|i| t.rotation_at(s(i)).unwrap())
            .collect()
    };
    for _ in 0..steps {
        // The slip of the contact point, `b` below the axis: the axis'
        // motion and the section's turn over the step.
        let (before, turned_before) = (sections(&t), turns(&t));
        t.step().unwrap();
        let (after, turned_after) = (sections(&t), turns(&t));
        let arm = -Vector3::z() * RADIUS;
        let found: Vec<Contact> = (0..SECTIONS)
            .filter(|&i| after[i].z < RADIUS)
            .map(|i| {
                let slip = after[i] - before[i] + (turned_after[i] - turned_before[i]).cross(&arm);
                Contact::new(s(i), Vector3::z(), RADIUS - after[i].z).with_friction(1.0, slip)
            })
            .collect();
        solver.resolve(&mut t, &found).unwrap();
    }
    let time = steps as f64 * 1e-3;
    let moved = t.position_at(0.5).unwrap().y - y0;
    let expected = 0.5 * 9.81 * theta.sin() / (1.0 + (a * a + b * b) / (2.0 * b * b)) * time * time;
    let turned = t.rotation_at(0.5).unwrap().x;
    eprintln!(
        "rolled {moved:e} m (a rolling cylinder: {expected:e}), turned {turned:e} rad (distance / b: {:e})",
        moved / b
    );
    assert!(
        (moved - expected).abs() < 0.01 * expected,
        "{moved} vs {expected}"
    );
    // No slip at the contact point b below the axis: Δy + (ΔΘ × (−b z))·y
    // = Δy + b ΔΘ_x = 0, so the section turns by −Δy / b about x.
    assert!((turned + moved / b).abs() < 1e-6 * moved / b, "{turned}");
}
