//! The floating frame: tubes carried by a moving entity feel its inertia.

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::Field;

fn app() -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, TubePlugin::default()))
        .insert_resource(TimeUpdateStrategy::FixedTimesteps(1))
        .insert_resource(TubeGravity(Vec3::ZERO));
    app
}

/// A 1 m string (the paper's model): `k̂ = 200 N`, `ρA = 0.942 kg/m`,
/// damped near critically for its first mode (23 rad/s).
fn string() -> TubeParams {
    TubeParams {
        length: 1.0,
        inner_radius: 0.01,
        outer_radius: 0.02,
        stiffness: 200.0,
        twist_stiffness: 1.0,
        density: 1000.0,
        damping: 4.6e4,
    }
}

fn spawn(app: &mut App) -> Entity {
    app.world_mut()
        .spawn((
            Tube::paper(string(), 16),
            TubeFloatingFrame::default(),
            TubeSleep {
                enabled: false,
                ..default()
            },
            Transform::default(),
        ))
        .id()
}

#[test]
fn a_spinning_string_stretches_by_the_centrifugal_solution() {
    // Spun about the vertical at ω = 1 rad/s (ramped up over 2 s), settled:
    // in the spinning frame the string carries the centrifugal density
    // ρA ω² s, so k̂ X'' = -ρA ω² s with X(0) = 0, X'(L) = 0:
    // X(s) = ρA ω²/k̂ (L² s/2 - s³/6) (using the rest radius s; the stretch
    // itself adds 0.5 % of that here).
    let mut app = app();
    let e = spawn(&mut app);
    let dt = 1.0 / 64.0_f32;
    let mut angle = 0.0_f32;
    for k in 0..(8.0 / dt) as usize {
        let t = k as f32 * dt;
        let omega = (t / 2.0).min(1.0);
        angle += omega * dt;
        app.world_mut().get_mut::<Transform>(e).unwrap().rotation = Quat::from_rotation_y(angle);
        app.update();
    }
    let body = app.world().get::<TubeBody>(e).unwrap();
    let p = string();
    let eps = p.mass_per_length() / p.stiffness;
    for j in 1..=16 {
        let s = j as f64 / 16.0;
        let want = eps * (0.5 * s - s * s * s / 6.0);
        let got = body.model().node_dofs(Field::Position, j).unwrap().value;
        assert!(
            (got.x - want).abs() < 0.01 * want,
            "node {j}: {} vs {want}",
            got.x
        );
        assert!(
            got.y.abs() < 1e-3 * want && got.z.abs() < 0.02 * want,
            "node {j}: {got:?}"
        );
    }
}

#[test]
fn a_string_turned_half_a_turn_swings_then_rests_in_the_turned_frame() {
    // Turned by 180° about the vertical over 2 s, then held: while it turns
    // the string bends (its inertia resists), afterwards it returns to its
    // rest shape in the entity's frame, i.e. the turned rest shape in the
    // world, with its energy gone.
    let mut app = app();
    let e = spawn(&mut app);
    let dt = 1.0 / 64.0_f32;
    let turn = (2.0 / dt) as usize;
    let mut most = 0.0_f64;
    for k in 0..turn + (6.0 / dt) as usize {
        let f = (k.min(turn) as f32 / turn as f32).min(1.0);
        let w = f * f * (3.0 - 2.0 * f);
        app.world_mut().get_mut::<Transform>(e).unwrap().rotation =
            Quat::from_rotation_y(std::f32::consts::PI * w);
        app.update();
        if let Some(b) = app.world().get::<TubeBody>(e) {
            most = most.max(b.model().total_energy());
        }
    }
    let body = app.world().get::<TubeBody>(e).unwrap();
    let left = body.model().total_energy();
    assert!(most > 1e-4, "the turn loaded the string: {most:e} J");
    assert!(left < 1e-3 * most, "{left:e} J left of {most:e} J");
    let global = app.world().get::<GlobalTransform>(e).unwrap();
    let tip = body.position_at(1.0, global).unwrap();
    assert!(
        (tip - Vec3::new(-1.0, 0.0, 0.0)).length() < 1e-3,
        "tip {tip}"
    );
}
