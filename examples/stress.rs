//! Many tubes in one app: how much of the core's per-step cost survives in
//! the ECS. Headless, it steps as fast as it can and prints one JSON line:
//!
//! `cargo run --release --example stress -- --headless --tubes 100 --elements 128 --hz 1000 --seconds 5`
//!
//! (the fixed-step rate it achieves, the time per tube-step inside the ECS,
//! what an awake tube adds over an app whose tubes all sleep,
//! the ECS overhead over the bare core step (measured in the same process,
//! in alternating blocks, medians), on 1 and 2 threads, and the
//! step with every tube asleep). `--per-update 16` runs 16 fixed steps per
//! app update (a 60 Hz frame of 1 kHz physics; default 1: the whole app
//! schedule per fixed step); `--sample-per-frame` samples the tubes once
//! per update instead of after each fixed step; `--single-executor` runs the fixed schedules on
//! Bevy's single-threaded executor. Bevy's
//! task pools are global to a process, so each thread count runs in a child
//! process of this one (`--ecs-threads K`). Windowed (`--features window`,
//! without `--headless`) it renders the tubes.

use bevy::app::{TaskPoolOptions, TaskPoolPlugin, TaskPoolThreadAssignmentPolicy};
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::{Newmark, PaperTube, TubeConfig, TubeModel};
use std::time::Instant;

struct Args {
    headless: bool,
    tubes: usize,
    elements: usize,
    hz: f64,
    seconds: f64,
    /// Child mode: measure the ECS only, on this many threads.
    ecs_threads: Option<usize>,
    /// Child mode: the tubes unloaded, weightless and allowed to sleep.
    asleep: bool,
    /// Fixed steps per app update (a frame): 1 (default) runs the whole app
    /// schedule per fixed step; 16 is a 60 Hz frame of 1 kHz physics.
    per_update: u32,
    /// Run the fixed schedules on the single-threaded executor (the tubes
    /// still step in parallel inside theirs): it saves the multi-threaded
    /// executor's per-system dispatch, which dominates when little is awake.
    single_executor: bool,
    /// Sample the tubes once per update (`TubePlugin::sample_per_frame`)
    /// instead of after every fixed step.
    sample_per_frame: bool,
}

fn args() -> Args {
    let mut a = Args {
        headless: false,
        tubes: 100,
        elements: 128,
        hz: 1000.0,
        seconds: 5.0,
        ecs_threads: None,
        asleep: false,
        per_update: 1,
        single_executor: false,
        sample_per_frame: false,
    };
    let v: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < v.len() {
        let next = |i: usize| v.get(i + 1).and_then(|x| x.parse::<f64>().ok());
        match v[i].as_str() {
            "--headless" => a.headless = true,
            "--asleep" => a.asleep = true,
            "--single-executor" => a.single_executor = true,
            "--sample-per-frame" => a.sample_per_frame = true,
            "--tubes" => a.tubes = next(i).map_or(a.tubes, |x| x as usize),
            "--elements" => a.elements = next(i).map_or(a.elements, |x| x as usize),
            "--hz" => a.hz = next(i).unwrap_or(a.hz),
            "--seconds" => a.seconds = next(i).unwrap_or(a.seconds),
            "--ecs-threads" => a.ecs_threads = next(i).map(|x| x as usize),
            "--per-update" => a.per_update = next(i).map_or(1, |x| (x as u32).max(1)),
            other => {
                eprintln!("unknown argument {other:?}");
                std::process::exit(2);
            }
        }
        let flag = matches!(
            v[i].as_str(),
            "--headless" | "--asleep" | "--single-executor" | "--sample-per-frame"
        );
        i += if flag { 1 } else { 2 };
    }
    a
}

fn params() -> TubeParams {
    TubeParams {
        length: 2.0,
        stiffness: 400.0,
        twist_stiffness: 10.0,
        damping: 2.0,
        ..TubeParams::paper_benchmark()
    }
}

/// Spawn the tubes, each pushed by a force so every block steps.
fn spawn(app: &mut App, a: &Args) {
    for i in 0..a.tubes {
        app.world_mut().spawn((
            Tube::paper(params(), a.elements).with_samples(a.elements + 1),
            Transform::from_xyz((i % 10) as f32 * 0.3, 0.0, (i / 10) as f32 * 0.3),
            TubeSleep {
                enabled: false,
                ..default()
            },
            TubeLoads {
                forces: vec![(2.0, Vec3::new(0.1, 0.0, 0.2))],
                torques: vec![(2.0, Vec3::new(0.01, 0.0, 0.0))],
                ..default()
            },
        ));
    }
}

/// Seconds per fixed step of the whole app on `threads` workers, and
/// seconds per tube-step of the bare core measured alongside.
fn ecs_step_seconds(a: &Args, threads: usize, steps: usize) -> (f64, f64) {
    // `threads` workers in the compute pool (where the tubes step), none in
    // the other pools.
    let none = || TaskPoolThreadAssignmentPolicy {
        min_threads: 0,
        max_threads: 0,
        percent: 0.0,
        on_thread_spawn: None,
        on_thread_destroy: None,
    };
    let options = TaskPoolOptions {
        min_total_threads: threads,
        max_total_threads: threads,
        io: none(),
        async_compute: none(),
        compute: TaskPoolThreadAssignmentPolicy {
            min_threads: threads,
            max_threads: threads,
            percent: 1.0,
            on_thread_spawn: None,
            on_thread_destroy: None,
        },
    };
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins.set(TaskPoolPlugin {
            task_pool_options: options,
        }),
        TransformPlugin,
        if a.sample_per_frame {
            TubePlugin::default().sample_per_frame()
        } else {
            TubePlugin::default()
        },
    ))
    .insert_resource(Time::<Fixed>::from_hz(a.hz))
    .insert_resource(TimeUpdateStrategy::FixedTimesteps(a.per_update));
    if a.single_executor {
        use bevy::app::{
            FixedFirst, FixedLast, FixedMain, FixedPostUpdate, FixedPreUpdate, RunFixedMainLoop,
        };
        use bevy::ecs::schedule::ScheduleLabel;
        let labels: [bevy::ecs::intern::Interned<dyn bevy::ecs::schedule::ScheduleLabel>; 7] = [
            RunFixedMainLoop.intern(),
            FixedMain.intern(),
            FixedFirst.intern(),
            FixedPreUpdate.intern(),
            FixedUpdate.intern(),
            FixedPostUpdate.intern(),
            FixedLast.intern(),
        ];
        for label in labels {
            app.edit_schedule(label, |s| {
                s.set_executor(bevy::ecs::schedule::SingleThreadedExecutor::new());
            });
        }
    }
    spawn(&mut app, a);
    if a.asleep {
        // Weightless, unloaded and allowed to sleep: they fall asleep after
        // `time_to_sleep` and should then cost nothing.
        app.insert_resource(TubeGravity(Vec3::ZERO));
        let world = app.world_mut();
        let mut q = world.query::<(&mut TubeSleep, &mut TubeLoads)>();
        for (mut sleep, mut loads) in q.iter_mut(world) {
            sleep.enabled = true;
            *loads = TubeLoads::default();
        }
        for _ in 0..(2.0 * a.hz / a.per_update as f64) as usize + 1 {
            app.update();
        }
        let world = app.world_mut();
        let mut q = world.query::<&TubeSleep>();
        let asleep = q.iter(world).filter(|s| s.sleeping).count();
        assert_eq!(asleep, a.tubes, "every tube fell asleep");
    }
    for _ in 0..20 {
        app.update();
    }
    // The ECS and the bare core alternate in blocks, in this process, so
    // both see the same clock speed and cache state; the medians of the
    // blocks are compared (a baseline in the same run).
    let mut core = CoreTubes::new(a);
    let blocks = 5;
    let updates = steps.div_ceil(a.per_update as usize * blocks).max(1);
    let (mut ecs_t, mut core_t) = (Vec::new(), Vec::new());
    for _ in 0..blocks {
        let t0 = Instant::now();
        for _ in 0..updates {
            app.update();
        }
        ecs_t.push(t0.elapsed().as_secs_f64() / (updates * a.per_update as usize) as f64);
        core_t.push(core.seconds_per_tube_step(updates * a.per_update as usize));
    }
    (median(ecs_t), median(core_t))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `a.tubes` bare core tubes (no ECS): the same tube, dt, loads and
/// sampling, stepped round-robin on one thread (the same memory traffic as
/// the ECS).
struct CoreTubes {
    tubes: Vec<PaperTube>,
    frames: Vec<bevy_tube::tube_spline::FrameSample>,
    /// Sample every `every` rounds: every step, or (with
    /// `--sample-per-frame`) once every `per_update` steps, as the app does.
    every: usize,
}

impl CoreTubes {
    fn new(a: &Args) -> Self {
        let tubes = (0..a.tubes)
            .map(|_| {
                let mut tube = PaperTube::new(TubeConfig {
                    params: params(),
                    newmark: Newmark::average_acceleration(1.0 / a.hz),
                    ..TubeConfig::paper_benchmark(a.elements)
                })
                .expect("valid tube");
                tube.add_point_force(2.0, nalgebra::Vector3::new(0.1, 0.0, 0.2))
                    .expect("valid load");
                tube.add_point_torque(2.0, nalgebra::Vector3::new(0.01, 0.0, 0.0))
                    .expect("valid load");
                tube.step().expect("finite");
                tube
            })
            .collect();
        Self {
            tubes,
            frames: vec![bevy_tube::tube_spline::FrameSample::default(); a.elements + 1],
            every: if a.sample_per_frame {
                a.per_update as usize
            } else {
                1
            },
        }
    }

    /// Step every tube `rounds` times: seconds per tube-step.
    fn seconds_per_tube_step(&mut self, rounds: usize) -> f64 {
        let t0 = Instant::now();
        for round in 0..rounds {
            for t in &mut self.tubes {
                t.step().expect("finite");
                if (round + 1) % self.every == 0 {
                    t.sample_into(&mut self.frames);
                }
            }
        }
        t0.elapsed().as_secs_f64() / (rounds * self.tubes.len()) as f64
    }
}

fn main() {
    let a = args();
    if !a.headless {
        windowed(&a);
        return;
    }
    let steps = ((a.hz * a.seconds) as usize).max(10);
    if let Some(threads) = a.ecs_threads {
        let (ecs, core) = ecs_step_seconds(&a, threads.max(1), steps);
        println!("{ecs} {core}");
        return;
    }
    let child = |extra: &[&str]| -> (f64, f64) {
        let out = std::process::Command::new(std::env::current_exe().expect("this program"))
            .args(std::env::args().skip(1))
            .args(extra)
            .output()
            .expect("the child measurement runs");
        let text = String::from_utf8_lossy(&out.stdout);
        let v: Vec<f64> = text
            .split_whitespace()
            .map(|x| x.parse().expect("the child prints seconds"))
            .collect();
        assert_eq!(v.len(), 2, "the child prints two numbers: {text:?}");
        (v[0], v[1])
    };
    let (one, core) = child(&["--ecs-threads", "1"]);
    let (two, _) = child(&["--ecs-threads", "2"]);
    let (asleep, _) = child(&["--ecs-threads", "1", "--asleep"]);
    let per_tube = |t: f64| t / a.tubes as f64;
    println!(
        "{{\"tubes\":{},\"elements\":{},\"hz\":{},\"steps\":{},\"core_tube_step_us\":{:.3},\
\"ecs_step_us_1_thread\":{:.1},\"ecs_step_us_2_threads\":{:.1},\
\"ecs_tube_step_us_1_thread\":{:.3},\"ecs_tube_step_us_2_threads\":{:.3},\
\"ecs_overhead_1_thread\":{:.3},\"achieved_hz_1_thread\":{:.0},\"achieved_hz_2_threads\":{:.0},\
\"real_time_2_threads\":{},\"asleep_step_us_1_thread\":{:.1},\"awake_tube_overhead_1_thread\":{:.3}}}",
        a.tubes,
        a.elements,
        a.hz,
        steps,
        core * 1e6,
        one * 1e6,
        two * 1e6,
        per_tube(one) * 1e6,
        per_tube(two) * 1e6,
        per_tube(one) / core - 1.0,
        1.0 / one,
        1.0 / two,
        1.0 / two >= a.hz,
        asleep * 1e6,
        // What an awake tube adds over the same app with every tube asleep
        // (Bevy's own per-step cost taken out), against the core step.
        per_tube(one - asleep) / core - 1.0
    );
}

#[cfg(feature = "window")]
fn windowed(a: &Args) {
    let mut app = App::new();
    app.add_plugins((DefaultPlugins, TubePlugin::default()))
        .insert_resource(Time::<Fixed>::from_hz(a.hz.min(240.0)));
    spawn(&mut app, a);
    app.add_systems(
        Startup,
        |mut commands: Commands,
         mut materials: ResMut<Assets<StandardMaterial>>,
         q: Query<Entity, With<Tube>>| {
            let m = materials.add(Color::srgb(0.3, 0.6, 0.9));
            for e in &q {
                commands
                    .entity(e)
                    .insert((TubeMesh { segments: 8 }, MeshMaterial3d(m.clone())));
            }
            commands.spawn((
                DirectionalLight::default(),
                Transform::from_xyz(3.0, 6.0, 4.0).looking_at(Vec3::ZERO, Vec3::Y),
            ));
            commands.spawn((
                Camera3d::default(),
                Transform::from_xyz(1.5, 4.0, 6.0).looking_at(Vec3::new(1.5, 0.0, 1.5), Vec3::Y),
            ));
        },
    );
    app.run();
}

#[cfg(not(feature = "window"))]
fn windowed(_: &Args) {
    eprintln!("windowed mode needs `--features window`; use --headless");
    std::process::exit(2);
}
