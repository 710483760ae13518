//! Shared set-up of the rapier tests.
#![allow(dead_code)]

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_rapier3d::prelude::*;
use bevy_tube::prelude::*;

/// Tube, rapier (in the fixed schedule) and the fixed clock at `dt` [s];
/// rapier's gravity and the tubes' both `g` [m/s²]. Updated once, so
/// rapier's context exists.
pub fn rapier_app(dt: f64, g: Vec3) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        TransformPlugin,
        RapierPhysicsPlugin::<NoUserData>::default().in_fixed_schedule(),
        TubePlugin::default(),
    ))
    .insert_resource(TimeUpdateStrategy::FixedTimesteps(1))
    .insert_resource(Time::<Fixed>::from_seconds(dt))
    .insert_resource(TubeGravity(g));
    app.add_systems(
        Startup,
        move |mut config: Query<&mut RapierConfiguration>| {
            for mut c in &mut config {
                c.gravity = g;
            }
        },
    );
    app.update();
    app
}

/// `n` cross-sections of `tube`, equally spaced from `s = 0` to `L`, world
/// space \[m\].
pub fn sections(app: &App, tube: Entity, n: usize) -> Vec<Vec3> {
    let body = app.world().get::<TubeBody>(tube).unwrap();
    let global = app.world().get::<GlobalTransform>(tube).unwrap();
    let l = body.model().spec().length();
    (0..n)
        .map(|i| {
            body.position_at((l * i as f64 / (n - 1) as f64) as f32, global)
                .unwrap()
        })
        .collect()
}

/// How many `TubeDiverged` messages are waiting (drained).
pub fn diverged(app: &mut App) -> usize {
    app.world_mut()
        .resource_mut::<Messages<TubeDiverged>>()
        .drain()
        .count()
}

/// The `TubeRejected` messages waiting (drained).
pub fn drain_rejected(app: &mut App) -> Vec<TubeRejected> {
    app.world_mut()
        .resource_mut::<Messages<TubeRejected>>()
        .drain()
        .collect()
}
