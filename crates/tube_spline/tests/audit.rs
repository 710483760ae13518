//! Issue 25's audit, as regression tests: NaN from ordinary input, unchecked
//! rows, panics, failed calls that change state, finite inputs that become
//! NaN. Each test names the class it comes from; every model is built from
//! the same file text so that all six (and the curved form) are covered.

use nalgebra::Vector3;
use tube_spline::file::{TubeFile, build};
use tube_spline::testing::SplitMix64;
use tube_spline::testing::fuzz::{all_finite, snapshot};
use tube_spline::{DofVector, Field, Newmark, NodeDofs, Support, TubeConfig, TubeModel};

const MODELS: [&str; 6] = [
    "Paper",
    "Timoshenko",
    "EulerBernoulli",
    "Rod",
    "KirchhoffRod",
    "Cable",
];

/// The model's parameters in the file's words.
fn model_text(model: &str) -> String {
    if model == "Paper" {
        "Paper((length: 1.0, inner_radius: 0.0, outer_radius: 0.01, stiffness: 50.0, \
         twist_stiffness: 0.5, density: 1000.0, damping: 0.0))"
            .to_string()
    } else {
        format!(
            "{model}((length: 1.0, inner_radius: 0.0, outer_radius: 0.01, \
             youngs_modulus: 1e6, poisson: 0.5, density: 1000.0, mass_damping: 0.0))"
        )
    }
}

struct Scene<'a> {
    model: &'a str,
    elements: usize,
    rest: String,
    supports: &'a str,
    loads: &'a str,
    dt: f64,
}

impl<'a> Scene<'a> {
    fn new(model: &'a str) -> Self {
        Self {
            model,
            elements: 8,
            rest: "Straight(origin: (0.0, 0.0, 0.0), tangent: (1.0, 0.0, 0.0))".into(),
            supports: "[(node: 0, kind: PaperClamp)]",
            loads: "(gravity: Some((0.0, -9.81, 0.0)))",
            dt: 0.01,
        }
    }

    fn text(&self) -> String {
        format!(
            "(model: {}, elements: {}, rest: {}, supports: {}, loads: {}, \
             integrator: (dt: {:e}), output: (steps: 0))",
            model_text(self.model),
            self.elements,
            self.rest,
            self.supports,
            self.loads,
            self.dt
        )
    }

    fn build(&self) -> Result<Box<dyn TubeModel>, String> {
        let text = self.text();
        let file = TubeFile::parse(&text, "audit.ron").map_err(|e| e.to_string())?;
        build(&file, &text, "audit.ron")
            .map(|b| b.model)
            .map_err(|e| e.to_string())
    }
}

/// The first place two snapshots differ (to keep failure messages short).
fn first_difference(a: &[u64], b: &[u64]) -> Option<usize> {
    (0..a.len().max(b.len())).find(|&i| a.get(i) != b.get(i))
}

macro_rules! assert_unchanged {
    ($after:expr, $before:expr, $($msg:tt)+) => {{
        let (after, before) = ($after, $before);
        if let Some(i) = first_difference(&after, &before) {
            panic!("{}: changed at snapshot entry {i} of {}", format!($($msg)+), before.len());
        }
    }};
}

/// The state rows as a `DofVector` pair (for `set_state`).
fn state_of(m: &dyn TubeModel) -> (DofVector, DofVector) {
    let n = m.spec().elements;
    let h = m.spec().element_length();
    let mut x = DofVector::zeros(n);
    let mut v = DofVector::zeros(n);
    for field in [Field::Position, Field::Rotation] {
        for j in 0..=n {
            let d = m.node_dofs(field, j).unwrap();
            let w = m.node_velocity(field, j).unwrap();
            for (k, s) in [1.0, h, h * h].into_iter().enumerate() {
                let (dk, wk) = match k {
                    0 => (d.value, w.value),
                    1 => (d.d1, w.d1),
                    _ => (d.d2, w.d2),
                };
                x.field_mut(field)[3 * j + k] = (dk * s).into();
                v.field_mut(field)[3 * j + k] = (wk * s).into();
            }
        }
    }
    (x, v)
}

// Class 1: a rod at rest reports a zero, finite rotation in any rest orientation.
#[test]
fn rods_at_rest_report_finite_zero_rotations_in_any_rest_orientation() {
    // The audit's reproducer, then random directions.
    let mut rng = SplitMix64::new(251);
    for model in ["Rod", "KirchhoffRod", "Cable"] {
        for case in 0..120 {
            let t = if case == 0 {
                Vector3::new(-1.0, -0.9, -0.7)
            } else {
                Vector3::new(
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                )
            };
            let mut scene = Scene::new(model);
            scene.rest = format!(
                "Straight(origin: (0.0, 0.0, 0.0), tangent: ({:e}, {:e}, {:e}))",
                t.x, t.y, t.z
            );
            let m = scene.build().expect("a valid rod");
            for j in 0..=m.spec().elements {
                let r = m.node_dofs(Field::Rotation, j).unwrap().value;
                assert!(
                    r.iter().all(|x| x.is_finite()) && r.norm() < 1e-9,
                    "{model}, tangent {t:?}, node {j}: rotation {r:?}"
                );
            }
            assert!(all_finite(&*m), "{model}, tangent {t:?}");
        }
    }
}

// Class 3: wrong-length buffers are typed errors, not panics.
#[test]
fn wrong_length_buffers_are_typed_errors() {
    for model in MODELS {
        let m = Scene::new(model).build().unwrap();
        let n = m.spec().elements;
        let mut empty = DofVector::default();
        assert!(
            m.solve_tangent(&mut empty).is_err(),
            "{model}: solve_tangent"
        );
        let mut out = DofVector::default();
        assert!(
            m.apply_tangent(&DofVector::zeros(n + 3), &mut out).is_err(),
            "{model}: apply_tangent"
        );
        assert!(
            m.apply_tangent(&DofVector::default(), &mut out).is_err(),
            "{model}: apply_tangent"
        );
        let mut good = DofVector::zeros(n);
        good.position[3 * n] = [0.0, 1.0, 0.0];
        let mut out = DofVector::zeros(n);
        m.apply_tangent(&good, &mut out).unwrap();
        m.solve_tangent(&mut out).unwrap();
    }
}

// Class 3 and 4: a rejected `set_supports` leaves the tube as it was.
#[test]
fn a_rejected_set_supports_changes_nothing_and_the_tube_steps_on() {
    let mut cfg = TubeConfig::paper_benchmark(32);
    cfg.params.stiffness = 1e9;
    cfg.params.twist_stiffness = 1e9;
    cfg.newmark = Newmark::average_acceleration(0.5);
    let mut tube = tube_spline::PaperTube::new(cfg).unwrap();
    tube.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let mut twin = tube.clone();
    let before = snapshot(&tube);
    assert!(TubeModel::set_supports(&mut tube, vec![]).is_err());
    assert_unchanged!(snapshot(&tube), before.clone(), "paper");
    tube.step().unwrap();
    twin.step().unwrap();
    assert_unchanged!(snapshot(&tube), snapshot(&twin), "paper");
}

// Class 4: every mutator that returns Err leaves the model bit for bit as before.
#[test]
fn failed_mutators_change_nothing() {
    let mut rng = SplitMix64::new(2504);
    for model in MODELS {
        let mut m = Scene::new(model).build().unwrap();
        for _ in 0..3 {
            m.step().unwrap();
        }
        let n = m.spec().elements;
        let check =
            |m: &mut Box<dyn TubeModel>, what: &str, f: &dyn Fn(&mut dyn TubeModel) -> bool| {
                let before = snapshot(&**m);
                let failed = f(&mut **m);
                if failed {
                    assert_unchanged!(
                        snapshot(&**m),
                        before,
                        "{model}: failed {what} changed the model"
                    );
                } else {
                    assert!(
                        all_finite(&**m),
                        "{model}: {what} returned Ok with a non-finite value"
                    );
                }
            };
        check(&mut m, "set_newmark(1e200)", &|m| {
            m.set_newmark(Newmark::average_acceleration(1e200)).is_err()
        });
        check(&mut m, "set_newmark(5e-324)", &|m| {
            m.set_newmark(Newmark::average_acceleration(5e-324))
                .is_err()
        });
        check(&mut m, "set_supports(out of range)", &|m| {
            m.set_supports(vec![Support::fixed(0), Support::fixed(n + 1)])
                .is_err()
        });
        check(&mut m, "prescribe(1e200)", &|m| {
            m.prescribe(
                0,
                Field::Rotation,
                NodeDofs {
                    value: Vector3::repeat(1e200),
                    ..Default::default()
                },
            )
            .is_err()
        });
        let (x, v) = state_of(&*m);
        for bad in [1.7e308, f64::NAN, 1e200] {
            let mut xb = x.clone();
            let row = 3 * (n / 2);
            xb.position[row][1] = bad;
            check(&mut m, "set_state(huge)", &|m| {
                m.set_state(&xb, &v).is_err()
            });
            let mut dx = DofVector::zeros(n);
            dx.position[row][1] = bad;
            check(&mut m, "correct_state(huge)", &|m| {
                m.correct_state(&dx, &DofVector::zeros(n)).is_err()
            });
        }
        let short = DofVector::zeros(n + 1);
        check(&mut m, "set_state(wrong length)", &|m| {
            m.set_state(&short, &v).is_err()
        });
        // A static solve with too few supports for its rigid modes, and one
        // under a huge load.
        check(&mut m, "solve_static(one ball)", &|m| {
            m.set_supports(vec![Support::fixed(0)]).is_ok() && m.solve_static().is_err()
        });
        check(&mut m, "add_point_force(1e200)", &|m| {
            m.add_point_force(1.0, Vector3::new(0.0, 1e200, 0.0))
                .is_err()
        });
        check(&mut m, "add_node_inertia(-1)", &|m| {
            m.add_node_inertia(2, -1.0, 0.0, 0.0).is_err()
        });
        // Random small steps of everything else stay finite.
        for _ in 0..5 {
            let s = rng.uniform(0.0, 1.0);
            let _ = m.add_point_force(s, Vector3::new(0.0, rng.uniform(-1.0, 1.0), 0.0));
            if m.step().is_ok() {
                assert!(
                    all_finite(&*m),
                    "{model}: an Ok step left a non-finite value"
                );
            }
        }
    }
}

// Class 4: a rod's static solve that cannot converge, and a beam held at one
// ball under a tip force, leave the state as it was.
#[test]
fn failed_static_solves_change_nothing() {
    for (model, supports) in [
        (
            "Rod",
            "[(node: 0, holds: Position), (node: 4, holds: Position), (node: 6, holds: Position)]",
        ),
        ("Timoshenko", "[(node: 0, holds: Position)]"),
        ("Paper", "[(node: 0, holds: Position)]"),
    ] {
        let mut scene = Scene::new(model);
        scene.supports = supports;
        let mut m = scene.build().unwrap();
        m.add_point_force(1.0, Vector3::new(0.0, -1.0, 0.0))
            .unwrap();
        let before = snapshot(&*m);
        match m.solve_static() {
            Err(_) => assert_unchanged!(snapshot(&*m), before, "{model}"),
            Ok(()) => assert!(all_finite(&*m), "{model}"),
        }
    }
}

// Class 2: a step that returns Ok has a finite state, all of it; one that
// fails leaves the state as it was.
/// One step, checked: `Ok` with every value finite, or `Err` with the tube
/// bit for bit as before. Whether it succeeded.
fn checked_step(m: &mut dyn TubeModel, what: &str) -> bool {
    let before = snapshot(m);
    match m.step() {
        Ok(()) => {
            assert!(all_finite(m), "{what}: an Ok step left a non-finite value");
            true
        }
        Err(_) => {
            assert_unchanged!(
                snapshot(m),
                before,
                "{what}: a failed step changed the tube"
            );
            false
        }
    }
}

#[test]
fn steps_under_huge_loads_are_finite_or_refused_and_change_nothing() {
    for model in MODELS {
        let mut m = Scene::new(model).build().unwrap();
        if m.add_point_torque(1.0, Vector3::new(1e305, 0.0, 0.0))
            .is_ok()
        {
            for _ in 0..20 {
                if !checked_step(&mut *m, &format!("{model}: torque 1e305")) {
                    break;
                }
            }
        }
        // A tip force doubling every step until it is refused or the step
        // fails (for the rods, Newton's failure at a game time step).
        let mut scene = Scene::new(model);
        scene.dt = 1.0 / 60.0;
        let mut m = scene.build().unwrap();
        let mut f = 1.0;
        for _ in 0..1100 {
            m.clear_loads();
            if m.add_point_force(1.0, Vector3::new(0.0, f, f)).is_err()
                || !checked_step(&mut *m, &format!("{model}: tip force {f:e}"))
            {
                break;
            }
            f *= 2.0;
        }
    }
}

/// One change to a scene.
type Case = Box<dyn Fn(&mut Scene)>;

// Class 5: finite inputs that would give a non-finite state are refused.
#[test]
fn finite_inputs_that_overflow_are_refused_at_build() {
    for model in MODELS {
        let cases: Vec<Case> = vec![
            Box::new(|s| s.dt = 5e-324),
            Box::new(|s| s.dt = 1e18),
            Box::new(|s| s.dt = 1e200),
            Box::new(|s| {
                s.rest = "Straight(origin: (1e308, 0.0, 0.0), tangent: (1.0, 0.0, 0.0))".into()
            }),
            Box::new(|s| {
                s.rest = "Straight(origin: (0.0, 0.0, 0.0), tangent: (1e308, 1e308, 0.0))".into()
            }),
            Box::new(|s| s.loads = "(gravity: Some((0.0, -1e308, 0.0)))"),
            Box::new(|s| s.loads = "(forces: [(s: 1.0, value: (0.0, 1e300, 0.0))])"),
        ];
        for (i, case) in cases.iter().enumerate() {
            let mut scene = Scene::new(model);
            case(&mut scene);
            if let Ok(mut m) = scene.build() {
                assert!(
                    all_finite(&*m),
                    "{model}, case {i}: built with a non-finite value"
                );
                for _ in 0..3 {
                    let before = snapshot(&*m);
                    match m.step() {
                        Ok(()) => assert!(all_finite(&*m), "{model}, case {i}"),
                        Err(_) => {
                            assert_unchanged!(snapshot(&*m), before, "{model}, case {i}");
                            break;
                        }
                    }
                }
                let before = snapshot(&*m);
                match m.solve_static() {
                    Ok(()) => assert!(all_finite(&*m), "{model}, case {i}: static"),
                    Err(_) => assert_unchanged!(snapshot(&*m), before, "{model}, case {i}: static"),
                }
            }
        }
        // Extreme lengths, each side.
        for length in [1e-300, 1e-30, 1e30, 1e300] {
            let text = Scene::new(model)
                .text()
                .replace("length: 1.0", &format!("length: {length:e}"));
            let Ok(file) = TubeFile::parse(&text, "audit.ron") else {
                continue;
            };
            if let Ok(b) = build(&file, &text, "audit.ron") {
                assert!(all_finite(&*b.model), "{model}, length {length:e}");
            }
        }
    }
}

// Class 5: a rotation prescribed far beyond any physical value is refused,
// or stays finite.
#[test]
fn huge_prescriptions_are_refused_or_stay_finite() {
    for model in MODELS {
        let mut m = Scene::new(model).build().unwrap();
        let dofs = NodeDofs {
            value: Vector3::repeat(1e200),
            ..Default::default()
        };
        for field in [Field::Rotation, Field::Position] {
            if m.prescribe(0, field, dofs).is_ok() {
                let before = snapshot(&*m);
                match m.step() {
                    Ok(()) => assert!(all_finite(&*m), "{model} {field:?}"),
                    Err(_) => assert_unchanged!(snapshot(&*m), before, "{model} {field:?}"),
                }
            }
        }
    }
}

// Class 6: a rod's frame queries read per-node frames cached after each
// change; queried every step or only at the end, the frames are the same
// bits (a stale cache would show here), and the node frames agree with
// the frames at the nodes' arc lengths.
#[test]
fn rod_frames_are_the_same_queried_every_step_or_once() {
    for model in ["Rod", "KirchhoffRod", "Cable"] {
        let mut scene = Scene::new(model);
        scene.elements = 6;
        let mut watched = scene.build().unwrap();
        let mut quiet = scene.build().unwrap();
        let n = watched.spec().elements;
        let mut frames = vec![tube_spline::FrameSample::default(); n + 1];
        for step in 0..12 {
            watched.node_frames(&mut frames).unwrap();
            let _ = watched.frame_at(0.37).unwrap();
            watched.step().unwrap();
            quiet.step().unwrap();
            if step == 5 {
                // A failed call in between: its clone and restore.
                assert!(
                    watched
                        .set_newmark(Newmark::average_acceleration(1e200))
                        .is_err()
                );
                let _ = watched.frame_at(0.8).unwrap();
            }
        }
        for s in [0.0, 0.1, 0.37, 0.5, 0.99, 1.0] {
            let (a, b) = (watched.frame_at(s).unwrap(), quiet.frame_at(s).unwrap());
            assert_eq!(a, b, "{model}: s = {s}");
        }
        watched.node_frames(&mut frames).unwrap();
        for (j, f) in frames.iter().enumerate() {
            let at = quiet.frame_at(f.s).unwrap();
            assert!(
                (f.frame.matrix() - at.matrix()).abs().max() < 1e-12,
                "{model}: node {j}"
            );
        }
    }
}

// Class 9: values within rounding of a bound are accepted: an arc length a
// few ulps past L (a section at L i / n), a contact normal from f32.
#[test]
fn values_within_rounding_of_their_bounds_are_accepted() {
    use tube_spline::contact::{Contact, ContactSolver, ContactTube};
    for model in MODELS {
        let mut m = Scene::new(model).build().unwrap();
        let l = m.spec().length();
        let past = l * (1.0 + 2e-16) + 2e-16;
        assert!(past > l);
        m.add_point_force(past, Vector3::new(0.0, 1.0, 0.0))
            .unwrap();
        assert!(m.position_at(past).is_ok());
        assert!(
            m.add_point_force(l * (1.0 + 1e-9), Vector3::zeros())
                .is_err()
        );
        m.step().unwrap();
        let contact = Contact::new(past, Vector3::new(0.0, 0.9999986, 0.0), 1e-4);
        let mut solver = ContactSolver::default();
        let mut tubes = [ContactTube::new(&mut *m)];
        solver
            .resolve_many(&mut tubes, &mut [], &[contact])
            .unwrap_or_else(|e| panic!("{model}: {e}"));
        let far = Contact::new(0.5, Vector3::new(0.0, 0.275, 0.0), 1e-4);
        assert!(solver.resolve_many(&mut tubes, &mut [], &[far]).is_err());
    }
}

// Class 4: lumped bodies are checked against what the node's bodies hold
// (a body cannot take off the tube's own mass), within range, naming the
// field that would go negative; a failed lump changes nothing.
#[test]
fn lumped_bodies_are_checked_against_what_was_lumped() {
    use tube_spline::TubeError;
    for model in MODELS {
        let mut m = Scene::new(model).build().unwrap();
        m.step().unwrap();
        let transverse = if model == "EulerBernoulli" { 0.0 } else { 1e-4 };
        for (what, args, field) in [
            (
                "a negative mass on an empty node",
                (-1e-3, 0.0, 0.0),
                "mass",
            ),
            ("a negative axial inertia", (0.0, 0.0, -1e-6), "axial"),
            ("a mass beyond range", (1e300, 0.0, 0.0), "mass"),
        ] {
            let before = snapshot(&*m);
            let e = m.add_node_inertia(4, args.0, args.1, args.2).unwrap_err();
            let named = match e {
                TubeError::InvalidParameter { field, .. } | TubeError::OutOfRange { field, .. } => {
                    field
                }
                other => panic!("{model}, {what}: {other:?}"),
            };
            assert_eq!(named, field, "{model}, {what}");
            assert_unchanged!(snapshot(&*m), before, "{model}, {what}");
        }
        // On and off again, then nothing more to take off.
        let alone = snapshot(&*m);
        m.add_node_inertia(4, 0.1, transverse, 1e-4).unwrap();
        assert_ne!(snapshot(&*m), alone);
        m.add_node_inertia(4, -0.1, -transverse, -1e-4).unwrap();
        assert!(m.add_node_inertia(4, -1e-9, 0.0, 0.0).is_err(), "{model}");
    }
}

// Class 4: an interpolated state that fails midway writes nothing.
#[test]
fn a_failed_interpolate_state_writes_nothing() {
    let mut tube = tube_spline::PaperTube::new(TubeConfig::paper_benchmark(12)).unwrap();
    tube.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
    tube.step().unwrap();
    let before = snapshot(&tube);
    let bad = |s: f64| NodeDofs {
        value: Vector3::new(0.0, if s > 6.0 { f64::NAN } else { 0.01 * s }, 0.0),
        ..Default::default()
    };
    assert!(
        tube.interpolate_state(Field::Position, bad, |_| NodeDofs::default())
            .is_err()
    );
    assert_unchanged!(snapshot(&tube), before, "interpolate_state");
}

// Class 4: a rod's state that collapses a section (a zero tangent) is
// refused and leaves the rod as it was, not reset to rest (or, where the
// rod can carry it, accepted finite).
#[test]
fn a_rods_refused_set_state_leaves_it_as_it_was() {
    for model in ["Rod", "KirchhoffRod", "Cable"] {
        let mut m = Scene::new(model).build().unwrap();
        for _ in 0..3 {
            m.step().unwrap();
        }
        let n = m.spec().elements;
        let h = m.spec().element_length();
        let before = snapshot(&*m);
        let mut x = DofVector::zeros(n);
        // The rest tangent is +x: X' = -x at node 4 makes p' = 0 there.
        x.position[3 * 4 + 1] = [-h, 0.0, 0.0];
        // The Kirchhoff rods' director is p' itself: a zero one is refused.
        // The Cosserat rod carries its own director: a sheared but finite state.
        match m.set_state(&x, &DofVector::zeros(n)) {
            Err(_) => assert_unchanged!(snapshot(&*m), before, "{model}: refused set_state"),
            Ok(()) => {
                assert_eq!(model, "Rod", "a zero director was accepted");
                assert!(all_finite(&*m), "{model}");
            }
        }
    }
}
