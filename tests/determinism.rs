//! The same scene gives bit-identical tubes whatever the number of worker
//! threads stepping them, and when run twice (issue 9's determinism).

use bevy::app::{TaskPoolOptions, TaskPoolPlugin};
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_tube::prelude::*;

fn run(threads: usize) -> Vec<u64> {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins.set(TaskPoolPlugin {
            task_pool_options: TaskPoolOptions::with_num_threads(threads),
        }),
        TransformPlugin,
        TubePlugin::default(),
    ))
    .insert_resource(TimeUpdateStrategy::FixedTimesteps(1));
    let params = TubeParams {
        length: 2.0,
        stiffness: 800.0,
        twist_stiffness: 30.0,
        damping: 4.0,
        ..TubeParams::paper_benchmark()
    };
    let ids: Vec<Entity> = (0..24)
        .map(|i| {
            let sleep = TubeSleep {
                enabled: false,
                ..default()
            };
            app.world_mut()
                .spawn((
                    Tube::paper(params, 4 + i % 9).with_samples(5),
                    Transform::from_xyz(i as f32, 0.0, 0.0)
                        .with_rotation(Quat::from_rotation_y(0.1 * i as f32)),
                    sleep,
                    TubeLoads {
                        forces: vec![(2.0, Vec3::new(0.0, 0.0, 0.5 + 0.01 * i as f32))],
                        ..default()
                    },
                ))
                .id()
        })
        .collect();
    for frame in 0..200 {
        // Change some loads every 20 frames.
        if frame % 20 == 0 {
            for (k, &e) in ids.iter().enumerate() {
                if (k + frame / 20) % 3 == 0 {
                    app.world_mut().get_mut::<TubeLoads>(e).unwrap().forces[0]
                        .1
                        .x = (frame as f32 * 0.01).sin();
                }
            }
        }
        app.update();
    }
    let mut bits = Vec::new();
    for e in ids {
        let samples = app.world().get::<TubeSamples>(e).unwrap();
        for f in &samples.current {
            bits.extend(f.position.to_array().map(f32::to_bits).map(u64::from));
        }
        let b = app.world().get::<TubeBody>(e).unwrap();
        bits.push(b.model().steps());
        let n = b.model().spec().elements;
        bits.extend(
            b.node_dofs(bevy_tube::tube_spline::Field::Position, n)
                .unwrap()
                .value
                .iter()
                .map(|v| v.to_bits()),
        );
    }
    bits
}

#[test]
fn tubes_are_bit_identical_across_thread_counts_and_runs() {
    let one = run(1);
    let two = run(2);
    let again = run(2);
    assert!(one.len() > 24 * 5 * 3);
    assert!(one == two, "1 thread and 2 threads differ");
    assert!(two == again, "two runs differ");
}
