//! A tube started in any shape, and edits that keep its state, as a user
//! meets them: through `Tube`, `TubeStart` and the plugin.

mod support;

use bevy::prelude::*;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::Field;
use bevy_tube::tube_spline::exact::heavy_elastica::HeavyElastica;
use nalgebra::Vector3;

fn app(dt: f64) -> App {
    let mut app = support::app(dt);
    app.init_resource::<Prepared>().add_systems(
        FixedUpdate,
        record.after(TubeSet::Prepare).before(TubeSet::Step),
    );
    app
}

/// Each tube's axis at nine points, as Prepare left it (after a rebuild,
/// before the step).
#[derive(Resource, Default)]
struct Prepared(Vec<Vector3<f64>>, Vec<Vec<Vector3<f64>>>);

fn record(bodies: Query<&TubeBody>, mut out: ResMut<Prepared>) {
    out.0.clear();
    for b in &bodies {
        out.0.extend(axis(b));
        // The force on each support, as Prepare left it.
        let m = b.model();
        let ends = [0, m.spec().elements].map(|j| m.node_load_on_support(j).unwrap().0);
        out.1.push(ends.to_vec());
    }
}

fn axis(b: &TubeBody) -> Vec<Vector3<f64>> {
    let m = b.model();
    (0..=8)
        .map(|k| m.position_at(k as f64 / 8.0 * m.spec().length()).unwrap())
        .collect()
}

/// A circular arc of arc length `length` [m] from (0,0,0) to (`span`,0,0),
/// sagging in −y: a slack start, not the equilibrium.
fn slack_arc(length: f64, span: f64) -> Vec<Vector3<f64>> {
    // Half-angle θ of the arc: sin θ / θ = span / length (bisection).
    let (mut lo, mut hi) = (1e-6, std::f64::consts::PI - 1e-6);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid.sin() / mid > span / length {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let theta = 0.5 * (lo + hi);
    let r = length / (2.0 * theta);
    (0..=64)
        .map(|i| {
            let a = -theta + 2.0 * theta * i as f64 / 64.0;
            Vector3::new(
                span / 2.0 + r * a.sin(),
                -(r * a.cos() - r * theta.cos()),
                0.0,
            )
        })
        .collect()
}

#[test]
fn a_rope_released_slack_between_posts_comes_to_rest_and_sleeps() {
    // The rope above released from its slack arc (not settled), mass
    // damping 1 /s, 60 Hz: within 20 s its nodes move less than
    // `TubeSleep`'s 1e-4 m/s from step to step and it falls asleep (it
    // never did: the midpoint rule's end velocity kept a period-two part of
    // millimetres a second while the rope hung still).
    for cable in [true, false] {
        let (length, span, radius, n) = (3.0, 2.0, 0.005, 24);
        let rope = TubeMaterial::CLIMBING_ROPE.with_damping(1.0, 0.0);
        let shape = TubeShape::through(&slack_arc(length, span), None)
            .and_then(|s| s.resized(length, bevy_tube::tube_spline::shape::ShapeEnd::End))
            .unwrap();
        let tube = if cable {
            Tube::cable(length, radius, rope, n)
        } else {
            Tube::kirchhoff_rod(length, radius, rope, n)
        };
        let mut app = app(1.0 / 60.0);
        let e = app
            .world_mut()
            .spawn((
                tube.with_supports(vec![Support::ball(0), Support::ball(n)]),
                TubeStart {
                    shape,
                    settle: false,
                },
            ))
            .id();
        let nodes = |app: &App| {
            let m = app.world().get::<TubeBody>(e).unwrap().model();
            (0..=n)
                .map(|j| m.position_at(j as f64 * length / n as f64).unwrap())
                .collect::<Vec<_>>()
        };
        let mut asleep = None;
        let mut last = Vec::new();
        for k in 0..1200 {
            app.update();
            if app.world().get::<TubeBody>(e).is_none() {
                continue;
            }
            let now = nodes(&app);
            if asleep.is_none() && app.world().get::<TubeSleep>(e).unwrap().sleeping {
                // Still, by its positions: under 1e-4 m/s over the step.
                let moved = now
                    .iter()
                    .zip(&last)
                    .map(|(a, b): (&Vector3<f64>, &Vector3<f64>)| (a - b).norm() * 60.0)
                    .fold(0.0, f64::max);
                assert!(moved < 1e-4, "cable {cable}: asleep moving {moved} m/s");
                asleep = Some(k);
            }
            last = now;
        }
        let seen = app.world().resource::<support::Seen>();
        assert_eq!(seen.resets, 0);
        assert!(asleep.is_some(), "cable {cable}: never slept in 20 s");
    }
}

#[test]
fn a_rope_started_slack_between_posts_hangs_on_the_heavy_elastica() {
    let (length, span, radius, n) = (3.0, 2.0, 0.005, 24);
    let rope = TubeMaterial::CLIMBING_ROPE.with_damping(1.0, 0.0);
    let shape = TubeShape::through(&slack_arc(length, span), None)
        .and_then(|s| s.resized(length, bevy_tube::tube_spline::shape::ShapeEnd::End))
        .unwrap();
    let mut app = app(1.0 / 60.0);
    let e = app
        .world_mut()
        .spawn((
            Tube::cable(length, radius, rope, n)
                .with_supports(vec![Support::ball(0), Support::ball(n)]),
            TubeStart {
                shape,
                settle: true,
            },
        ))
        .id();
    for _ in 0..600 {
        app.update();
    }
    let seen = app.world().resource::<support::Seen>();
    assert_eq!(seen.resets, 0, "no reset");
    assert!(seen.rejected.is_empty(), "{:?}", seen.rejected);
    let body = app.world().get::<TubeBody>(e).unwrap();
    let model = body.model();
    // The truth: the planar heavy elastica pinned at both ends, of the
    // cable's EA and EI (an independent shooting solve).
    let m = rope;
    let area = std::f64::consts::PI * radius * radius;
    let i = std::f64::consts::FRAC_PI_4 * radius.powi(4);
    let w = model.spec().mass_per_length() * 9.81;
    let truth = HeavyElastica {
        length,
        span,
        ei: m.youngs_modulus * i,
        ea: Some(m.youngs_modulus * area),
        load: w,
    }
    .solve(16, 400)
    .unwrap();
    let sag = -model.position_at(length / 2.0).unwrap().y;
    assert!(
        (sag - truth.sag).abs() < 0.005 * truth.sag,
        "sag {sag}, truth {}",
        truth.sag
    );
    // Settled (the first Prepare): each post takes exactly half the weight
    // and the horizontal pulls balance, to the static solve's tolerance
    // (Newton stops at a residual of some 1e-8 of the weight).
    let settled = &app.world().resource::<Prepared>().1[0];
    let (f0, f1) = (settled[0], settled[1]);
    for f in [f0, f1] {
        assert!(
            (f.y.abs() - w * length / 2.0).abs() < 1e-6 * w * length,
            "{f0} {f1}"
        );
    }
    assert!((f0.x + f1.x).abs() < 1e-6 * w * length, "{f0} {f1}");
    assert!((f0.x.abs() - truth.horizontal_force).abs() < 0.005 * truth.horizontal_force);
    // After 10 s: the rope still holds still; its reactions differ from the
    // static ones only by the forces of the round-off motion left (speeds
    // below 1e-4 m/s on 0.2 kg of rope: well under 1e-4 wL).
    let (g0, _) = model.node_load_on_support(0).unwrap();
    let (g1, _) = model.node_load_on_support(n).unwrap();
    for (g, f) in [(g0, f0), (g1, f1)] {
        assert!((g - f).norm() < 1e-4 * w * length, "{g} vs {f}");
    }
    // At rest: 10 s of stepping from the settled state did not stir it.
    let (speed, _) = model.max_speeds();
    assert!(speed < 1e-4, "speed {speed} m/s");
}

#[test]
fn edits_mid_swing_keep_the_pose() {
    let mut app = app(1.0 / 120.0);
    let e = app
        .world_mut()
        .spawn(Tube::cable(1.0, 0.004, TubeMaterial::POLYURETHANE, 12).with_samples(33))
        .id();
    for _ in 0..40 {
        app.update();
    }
    type Edit = fn(&mut Tube);
    let edits: [(&str, Edit); 4] = [
        ("material", |t| {
            t.spec.model = t.spec.model.with_material(TubeMaterial::NYLON_12)
        }),
        ("damping", |t| {
            let m = t.spec.model.material().unwrap().with_damping(3.0, 0.0);
            t.spec.model = t.spec.model.with_material(m);
        }),
        ("model", |t| {
            let e = *t.spec.model.elastic().unwrap();
            t.spec.model = Model::KirchhoffRod(e);
        }),
        // 12 → 24 nests the old nodes: a quintic re-sampled exactly.
        ("elements", |t| *t = t.clone().with_elements(24)),
    ];
    for (what, edit) in edits {
        let moving = app
            .world()
            .get::<TubeBody>(e)
            .unwrap()
            .model()
            .max_speeds()
            .0;
        assert!(moving > 1e-3, "{what}: still swinging ({moving} m/s)");
        let was = axis(app.world().get::<TubeBody>(e).unwrap());
        edit(&mut app.world_mut().get_mut::<Tube>(e).unwrap());
        // Prepare rebuilds the body from the edited Tube: the pose it left
        // before the step must be the pose before the edit.
        app.update();
        let now = &app.world().resource::<Prepared>().0;
        assert_eq!(now.len(), was.len());
        for (p, q) in was.iter().zip(now) {
            assert!((p - q).norm() < 1e-9, "{what}: {p} -> {q}");
        }
        for _ in 0..10 {
            app.update();
        }
    }
    // Off the old nodes the re-sampling is quintic interpolation: its error
    // is h⁶ |p⁽⁶⁾| / 46080 a node interval, some 1e-9 L here.
    let was = axis(app.world().get::<TubeBody>(e).unwrap());
    *app.world_mut().get_mut::<Tube>(e).unwrap() = app
        .world()
        .get::<Tube>(e)
        .unwrap()
        .clone()
        .with_elements(17);
    app.update();
    let now = &app.world().resource::<Prepared>().0;
    for (p, q) in was.iter().zip(now) {
        assert!((p - q).norm() < 1e-8, "24 -> 17 elements: {p} -> {q}");
    }
    assert_eq!(app.world().resource::<support::Seen>().resets, 0);
    assert!(app.world().resource::<support::Seen>().rejected.is_empty());
}

#[test]
fn a_saved_tube_resumes_bit_for_bit() {
    let mut app = app(1.0 / 60.0);
    let spawn = |app: &mut App| {
        app.world_mut()
            .spawn(Tube::cable(
                1.5,
                0.01,
                TubeMaterial::SILICONE_RUBBER.with_damping(0.5, 0.0),
                16,
            ))
            .id()
    };
    let a = spawn(&mut app);
    for _ in 0..30 {
        app.update();
    }
    // Saved mid-swing, through RON as a file would hold it.
    let text =
        ron::to_string(&app.world().get::<TubeBody>(a).unwrap().snapshot().unwrap()).unwrap();
    let snapshot: TubeSnapshot = ron::from_str(&text).unwrap();
    let b = app.world_mut().spawn(Tube::resume(snapshot)).id();
    let bits = |app: &App, e: Entity| {
        let m = app.world().get::<TubeBody>(e).unwrap().model();
        let mut out = vec![m.steps()];
        for j in 0..=16 {
            for f in [Field::Position, Field::Rotation] {
                out.extend(m.node_dofs(f, j).unwrap().value.iter().map(|v| v.to_bits()));
                out.extend(
                    m.node_velocity(f, j)
                        .unwrap()
                        .value
                        .iter()
                        .map(|v| v.to_bits()),
                );
            }
        }
        out
    };
    // Built in the same Prepare as a's next step: both step from here.
    for _ in 0..50 {
        app.update();
        assert_eq!(bits(&app, a), bits(&app, b));
    }
    assert!(
        app.world()
            .get::<TubeBody>(a)
            .unwrap()
            .model()
            .max_speeds()
            .0
            > 1e-3
    );
}

#[test]
fn a_cable_paid_out_and_reeled_back_rests_where_one_built_at_each_length_does() {
    // A cable clamped horizontally at s = 0 hangs on its elastica; its
    // length changed at run time (the far end paid out 1 m in 10 cm
    // steps, then reeled back) must settle where a cable built at that
    // length settles (its static solve).
    let material = TubeMaterial::POLYURETHANE.with_damping(3.0, 0.0);
    let (r, n) = (0.004, 20);
    let settled_tip = |length: f64| {
        let mut m = TubeSpec::cable(length, r, material, n).build().unwrap();
        m.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
        m.solve_static().unwrap();
        m.position_at(length).unwrap()
    };
    let mut app = app(1.0 / 60.0);
    let e = app.world_mut().spawn(Tube::cable(1.0, r, material, n)).id();
    let tip = |app: &App| {
        let m = app.world().get::<TubeBody>(e).unwrap().model();
        m.position_at(m.spec().length()).unwrap()
    };
    let set_length = |app: &mut App, l: f64| {
        app.world_mut()
            .get_mut::<Tube>(e)
            .unwrap()
            .spec
            .model
            .set_length(l);
    };
    for (from, to) in [(1.0, 2.0), (2.0, 1.0)] {
        for k in 1..=10 {
            set_length(&mut app, from + (to - from) * k as f64 / 10.0);
            for _ in 0..30 {
                app.update();
            }
        }
        for _ in 0..900 {
            app.update();
        }
        let (got, want) = (tip(&app), settled_tip(to));
        // Settled to well under a millimetre (α = 3/s over 15 s).
        assert!(
            (got - want).norm() < 1e-3,
            "{from} -> {to} m: tip {got} vs {want}"
        );
        assert!(want.y < -0.1 * to, "it hangs: {want}");
    }
    let seen = app.world().resource::<support::Seen>();
    assert_eq!(seen.resets, 0);
    assert!(seen.rejected.is_empty(), "{:?}", seen.rejected);
}

#[test]
fn a_start_shape_of_another_length_is_refused_and_edits_keep_the_clock() {
    let mut app = app(1.0 / 60.0);
    let line = |l: f64| {
        TubeShape::through(&[Vector3::zeros(), Vector3::new(l, 0.0, -0.1 * l)], None).unwrap()
    };
    // 2.5 m of pose for a 3 m tube: refused, naming the field, no body.
    let short = line(2.5);
    let e = app
        .world_mut()
        .spawn((
            Tube::cable(3.0, 0.005, TubeMaterial::NYLON_12, 12),
            TubeStart {
                shape: short,
                settle: false,
            },
        ))
        .id();
    app.update();
    app.update();
    let seen = app.world().resource::<support::Seen>();
    assert!(
        seen.rejected.iter().any(|r| r.contains("shape.length")),
        "{:?}",
        seen.rejected
    );
    assert!(app.world().get::<TubeBody>(e).is_none());
    // A tube that runs keeps its clock across an edit, and a `Tube` only
    // borrowed mutably rebuilds nothing.
    let t = app
        .world_mut()
        .spawn(Tube::cable(1.0, 0.004, TubeMaterial::POLYURETHANE, 8))
        .id();
    for _ in 0..20 {
        app.update();
    }
    // (A rebuilt body holds a new model: another allocation.)
    let model_at = |app: &App| {
        let m: &dyn bevy_tube::tube_spline::TubeModel =
            app.world().get::<TubeBody>(t).unwrap().model();
        m as *const dyn bevy_tube::tube_spline::TubeModel as *const u8
    };
    let (steps, before) = (
        app.world().get::<TubeBody>(t).unwrap().model().steps(),
        model_at(&app),
    );
    let _ = app.world_mut().get_mut::<Tube>(t).unwrap().into_inner();
    app.update();
    assert_eq!(model_at(&app), before, "not rebuilt");
    let body = app.world().get::<TubeBody>(t).unwrap();
    assert_eq!(body.model().steps(), steps + 1);
    let time = body.model().time();
    app.world_mut()
        .get_mut::<Tube>(t)
        .unwrap()
        .spec
        .model
        .set_material(TubeMaterial::NYLON_12);
    app.update();
    let body = app.world().get::<TubeBody>(t).unwrap();
    assert_eq!(
        body.model().steps(),
        steps + 2,
        "the clock runs on across the edit"
    );
    let now = body.model().time();
    // (The fixed timestep is 1/60 s to the nanosecond.)
    assert!((now - time - 1.0 / 60.0).abs() < 1e-8, "{time} -> {now}");
}
