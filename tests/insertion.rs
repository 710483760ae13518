//! Insertion through the ECS: `TubeInsertion` feeds the core's
//! `tube_spline::insertion` bit for bit, keeps the entry at the entity, and
//! rejects bad targets.

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::insertion::Insertion;
use bevy_tube::tube_spline::{Newmark, PaperTube, TubeConfig, TubeModel};
use nalgebra::Vector3;

/// Update until the tube has its body.
fn built(app: &mut App, e: Entity) {
    for _ in 0..10 {
        if app.world().get::<TubeBody>(e).is_some() {
            return;
        }
        app.update();
    }
    panic!("no body after 10 updates");
}

fn app() -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, TubePlugin::default()))
        .insert_resource(TimeUpdateStrategy::FixedTimesteps(1))
        .insert_resource(TubeGravity(Vec3::ZERO));
    app
}

#[test]
fn a_tube_fed_through_the_ecs_equals_the_core_bit_for_bit() {
    // The paper's tube under a load density, fed from 6 m to 12 m past the
    // entry at 1 m/s: the ECS runs exactly the core's feed, step for step.
    let mut app = app();
    let params = TubeParams::paper_benchmark();
    let q = Vec3::new(0.0, 0.0625, 0.0);
    let e = app
        .world_mut()
        .spawn((
            Tube::paper(params, 16),
            TubeInsertion::new(6.0).with_speed(1.0),
            TubeLoads {
                force_density: q,
                ..default()
            },
            TubeSleep {
                enabled: false,
                ..default()
            },
        ))
        .id();
    built(&mut app, e);
    // One fixed step at 6 m (its loads go in after the feed, as the core's
    // below go in before the feeding starts).
    app.update();
    let at_six = app.world().get::<TubeBody>(e).unwrap().model().steps();
    assert_eq!(at_six, 1);
    app.world_mut().get_mut::<TubeInsertion>(e).unwrap().target = 12.0;
    for _ in 0..400 {
        app.update();
    }
    let dt = app
        .world()
        .resource::<Time<Fixed>>()
        .timestep()
        .as_secs_f64();
    let mut core = PaperTube::new(TubeConfig {
        params,
        newmark: Newmark::average_acceleration(dt),
        ..TubeConfig::paper_benchmark(16)
    })
    .unwrap();
    let mut feed = Insertion::new(&mut core, 6.0, 0.0).unwrap();
    core.clear_loads();
    core.set_force_density(Vector3::new(0.0, 0.0625, 0.0))
        .unwrap();
    let steps = app.world().get::<TubeBody>(e).unwrap().model().steps();
    for k in 0..steps {
        if k >= at_six {
            let next = (feed.inserted() + dt).min(12.0);
            if next != feed.inserted() {
                feed.set(&mut core, next, 0.0).unwrap();
            }
        }
        core.step().unwrap();
    }
    let state = app.world().get::<InsertionState>(e).unwrap();
    assert_eq!(state.inserted(), Some(feed.inserted()));
    assert_eq!(feed.inserted(), 12.0, "fed all the way in ({steps} steps)");
    let ecs = app
        .world()
        .get::<TubeBody>(e)
        .unwrap()
        .paper()
        .unwrap()
        .state();
    assert!(ecs == core.state(), "ECS and core states differ");
}

#[test]
fn the_entry_is_the_entitys_origin_and_the_outside_runs_straight_behind_it() {
    // A tube whose entity is moved and turned: every node behind the entry
    // lies on the entity's local -x axis, at its arc-length distance from the
    // entry, in world space.
    let mut app = app();
    app.insert_resource(TubeGravity(Vec3::new(0.0, -9.81, 0.0)));
    let pose = Transform::from_xyz(1.0, 2.0, -0.5).with_rotation(Quat::from_rotation_y(0.7));
    let e = app
        .world_mut()
        .spawn((
            Tube::paper(
                TubeParams {
                    length: 1.0,
                    ..TubeParams::paper_benchmark()
                },
                16,
            ),
            TubeInsertion::new(0.4),
            pose,
        ))
        .id();
    for _ in 0..100 {
        app.update();
    }
    let world = app.world();
    let state = world.get::<InsertionState>(e).unwrap();
    let (inserted, outside) = (state.inserted().unwrap(), state.outside_nodes().unwrap());
    assert_eq!(outside, 10); // s_j ≤ 0.6 m: nodes 0..=9
    let body = world.get::<TubeBody>(e).unwrap();
    let global = world.get::<GlobalTransform>(e).unwrap();
    for j in 0..outside {
        let s = j as f32 / 16.0;
        let p = body.position_at(s, global).unwrap();
        let want = pose.transform_point(Vec3::new(s - (1.0 - inserted as f32), 0.0, 0.0));
        assert!((p - want).length() < 1e-6, "node {j}: {p} vs {want}");
    }
    // The part inside hangs under gravity.
    let tip = body.position_at(1.0, global).unwrap();
    assert!(tip.y < 2.0 - 1e-3, "{tip}");
}

#[test]
fn bad_insertions_are_rejected_with_typed_errors() {
    let mut app = app();
    let e = app
        .world_mut()
        .spawn((
            Tube::paper(TubeParams::paper_benchmark(), 8),
            TubeInsertion::new(6.0),
        ))
        .id();
    built(&mut app, e);
    for bad in [
        TubeInsertion {
            target: 13.0,
            ..TubeInsertion::new(6.0)
        },
        TubeInsertion {
            target: 0.0,
            ..TubeInsertion::new(6.0)
        },
        TubeInsertion {
            speed: 0.0,
            ..TubeInsertion::new(6.0)
        },
        TubeInsertion {
            twist: f32::NAN,
            ..TubeInsertion::new(6.0)
        },
    ] {
        *app.world_mut().get_mut::<TubeInsertion>(e).unwrap() = bad.clone();
        app.update();
        let rejected: Vec<TubeRejected> = app
            .world_mut()
            .resource_mut::<Messages<TubeRejected>>()
            .drain()
            .collect();
        assert!(
            rejected.iter().any(|r| r.entity == e),
            "{bad:?} was not rejected"
        );
        let state = app.world().get::<InsertionState>(e).unwrap();
        assert_eq!(
            state.inserted(),
            Some(6.0),
            "a rejected feed changes nothing"
        );
    }
}

#[test]
fn a_reset_tube_is_placed_at_its_feed_again() {
    // A reset puts a tube back at its rest shape (the whole length past the
    // entry); the insertion then places it where the feed was, so the far
    // end is behind the entry again, not at it.
    let mut app = app();
    let e = app
        .world_mut()
        .spawn((
            Tube::paper(
                TubeParams {
                    length: 1.0,
                    ..TubeParams::paper_benchmark()
                },
                8,
            ),
            TubeInsertion::new(0.5),
        ))
        .id();
    built(&mut app, e);
    for _ in 0..5 {
        app.update();
    }
    app.world_mut()
        .get_mut::<TubeBody>(e)
        .unwrap()
        .request_reset();
    app.update(); // reset in Writeback
    app.update(); // placed again in Prepare
    let resets = app
        .world_mut()
        .resource_mut::<Messages<TubeReset>>()
        .drain()
        .count();
    assert!(resets >= 1);
    let body = app.world().get::<TubeBody>(e).unwrap();
    let far_end = body.position_at(0.0, &GlobalTransform::IDENTITY).unwrap();
    assert!(
        (far_end - Vec3::new(-0.5, 0.0, 0.0)).length() < 1e-6,
        "{far_end}"
    );
}

#[test]
fn the_whole_length_written_in_f32_is_the_end_and_a_bad_target_is_told_once() {
    // A 1.2 m tube: `target = 1.2_f32` (1.2000000476837158 in f64) is the
    // whole tube, fed to its end with no rejection; so is a point force at
    // `s = 1.2_f32`. A target beyond the tube is told once in 20 steps, not
    // every step, and the feed holds where it was.
    let mut app = app();
    let length = 1.2;
    assert!(
        length as f32 as f64 > length,
        "the rounding this test is about"
    );
    let e = app
        .world_mut()
        .spawn((
            Tube::paper(
                TubeParams {
                    length,
                    ..TubeParams::paper_benchmark()
                },
                8,
            ),
            TubeInsertion::new(0.3).with_speed(10.0),
            TubeLoads {
                forces: vec![(length as f32, Vec3::new(0.0, 1e-3, 0.0))],
                ..default()
            },
        ))
        .id();
    built(&mut app, e);
    app.world_mut().get_mut::<TubeInsertion>(e).unwrap().target = length as f32;
    let run = |app: &mut App, steps: usize| -> Vec<TubeRejected> {
        let mut told = Vec::new();
        for _ in 0..steps {
            app.update();
            told.extend(
                app.world_mut()
                    .resource_mut::<Messages<TubeRejected>>()
                    .drain(),
            );
        }
        told
    };
    let told = run(&mut app, 20);
    assert!(told.is_empty(), "{told:?}");
    let state = app.world().get::<InsertionState>(e).unwrap();
    assert_eq!(state.inserted(), Some(length));
    app.world_mut().get_mut::<TubeInsertion>(e).unwrap().target = 1.3;
    let told = run(&mut app, 20);
    assert_eq!(told.len(), 1, "{told:?}");
    assert!(told[0].error.to_string().contains("target"), "{}", told[0]);
    let state = app.world().get::<InsertionState>(e).unwrap();
    assert_eq!(state.inserted(), Some(length));
}
