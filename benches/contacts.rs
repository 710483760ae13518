//! The cost of contacts per fixed step, through the ECS: a tube resting on
//! a rapier box (its sections in contact), alone in the world and among
//! 10 000 colliders far from it, against the same tube with no collision at
//! all. `contacts/fixed_step` includes rapier's own step (the box, the
//! distant colliders: rapier's broad phase over 10 000 colliders is
//! rapier's cost); `contacts/tube_work` pauses rapier's pipeline once the
//! scene has settled (nothing in it moves but the tube, and rapier's BVH
//! stays as its last step left it), so what is timed is the tube's step,
//! its contacts and Bevy's schedule: what the tube adds, and whether
//! distant colliders change it; `contacts/step_phase` times only the
//! `TubeSet::Step` phase (the tube's step and its contacts, through
//! `TubeDiagnosticsPlugin`'s clock), rapier running: the contact work
//! itself, without rapier's or Bevy's own costs.

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_rapier3d::prelude::*;
use bevy_tube::TubeCollision;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::beam::BeamMaterial;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::time::Duration;

fn scene(distant: usize, collide: bool) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        TransformPlugin,
        RapierPhysicsPlugin::<NoUserData>::default().in_fixed_schedule(),
        TubePlugin::default(),
        bevy_tube::TubeDiagnosticsPlugin,
    ))
    .insert_resource(TimeUpdateStrategy::FixedTimesteps(1))
    .insert_resource(Time::<Fixed>::from_seconds(1e-3));
    app.update();
    app.world_mut().spawn((
        RigidBody::Fixed,
        Collider::cuboid(1.0, 0.1, 1.0),
        Transform::from_xyz(0.5, -0.1, 0.0),
    ));
    // A 100 × 100 grid of small fixed boxes 50 m away.
    let side = (distant as f32).sqrt().ceil() as usize;
    for k in 0..distant {
        let (i, j) = ((k % side) as f32, (k / side) as f32);
        app.world_mut().spawn((
            RigidBody::Fixed,
            Collider::cuboid(0.1, 0.1, 0.1),
            Transform::from_xyz(50.0 + i, 0.0, j),
        ));
    }
    let mut material = BeamMaterial::from_poisson(1e9, 0.3, 1000.0).unwrap();
    material.stiffness_damping = 1e-4;
    let tube = Tube::paper(
        TubeParams {
            length: 1.0,
            inner_radius: 0.0,
            outer_radius: 0.01,
            ..TubeParams::paper_benchmark()
        },
        16,
    )
    .with_beam(material)
    .with_supports(Vec::new());
    let mut e = app
        .world_mut()
        .spawn((tube, Transform::from_xyz(0.0, 0.01, 0.0)));
    if collide {
        e.insert(TubeCollision {
            sections: 33,
            ..default()
        });
    }
    // Settle onto the box.
    for _ in 0..300 {
        app.update();
    }
    app
}

/// `(name, distant colliders, the tube collides)`.
const SCENES: [(&str, usize, bool); 4] = [
    ("no_collision", 0, false),
    ("resting", 0, true),
    ("no_collision_10000_distant", 10_000, false),
    ("resting_10000_distant", 10_000, true),
];

fn contacts(c: &mut Criterion) {
    for (group, pause_rapier) in [("contacts/fixed_step", false), ("contacts/tube_work", true)] {
        let mut g = c.benchmark_group(group);
        g.warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(3));
        for (name, distant, collide) in SCENES {
            let mut app = scene(distant, collide);
            if pause_rapier {
                let mut q = app.world_mut().query::<&mut RapierConfiguration>();
                for mut config in q.iter_mut(app.world_mut()) {
                    config.physics_pipeline_active = false;
                }
            }
            g.bench_function(BenchmarkId::new(name, distant), |b| b.iter(|| app.update()));
        }
        g.finish();
    }
}

/// The `TubeSet::Step` phase of one fixed step, as the diagnostics clock
/// measured it.
fn step_phase(app: &App) -> Duration {
    let store = app.world().resource::<bevy::diagnostic::DiagnosticsStore>();
    let ms = store
        .get(&bevy_tube::diagnostics::TUBE_STEP_TIME)
        .and_then(|d| d.measurement())
        .map_or(0.0, |m| m.value);
    Duration::from_secs_f64(ms * 1e-3)
}

fn phase(c: &mut Criterion) {
    let mut g = c.benchmark_group("contacts/step_phase");
    g.warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for (name, distant, collide) in SCENES {
        let mut app = scene(distant, collide);
        g.bench_function(BenchmarkId::new(name, distant), |b| {
            b.iter_custom(|iters| {
                (0..iters)
                    .map(|_| {
                        app.update();
                        step_phase(&app)
                    })
                    .sum()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, contacts, phase);
criterion_main!(benches);
