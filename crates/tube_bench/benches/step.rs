//! Criterion benches: one Newmark step and the set-up, Nelt = 16 … 4096.
//! `cargo bench -p tube_bench --bench step`

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use std::hint::black_box;
use std::time::Duration;
use tube_spline::scenario::{Release, ReleaseBc};
use tube_spline::{Kernel, PaperTube, TubeModel};

const ELEMENTS: [usize; 7] = [16, 64, 128, 256, 512, 1024, 4096];

fn release(n: usize, full3d: bool) -> Release {
    let mut r = Release::new(n, ReleaseBc::Pinned);
    if full3d {
        r.tip_force = Vector3::new(0.1, 0.2, 0.3);
        r.tip_torque = Vector3::new(0.05, 0.02, 0.05);
    }
    r
}

fn step(c: &mut Criterion) {
    for (name, full3d) in [("step/planar", false), ("step/full3d", true)] {
        let mut g = c.benchmark_group(name);
        g.warm_up_time(Duration::from_millis(300))
            .measurement_time(Duration::from_secs(1));
        for n in ELEMENTS {
            let mut tube = release(n, full3d).build().unwrap();
            g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
                b.iter(|| tube.step().unwrap())
            });
            black_box(&tube);
        }
        g.finish();
    }
}

/// The same step with each kernel build this CPU runs: the portable one is
/// the in-run baseline for the SIMD builds.
fn kernels(c: &mut Criterion) {
    let mut g = c.benchmark_group("step/kernel");
    g.warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    for n in [128, 1024] {
        for kernel in [Kernel::Portable, Kernel::Avx2Fma, Kernel::Avx512Vl] {
            if !kernel.is_available() {
                continue;
            }
            let mut tube = release(n, true).build().unwrap();
            tube.set_kernel(kernel).unwrap();
            g.bench_with_input(BenchmarkId::new(format!("{kernel:?}"), n), &n, |b, _| {
                b.iter(|| tube.step().unwrap())
            });
        }
    }
    g.finish();
}

fn setup(c: &mut Criterion) {
    let mut g = c.benchmark_group("setup");
    g.warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    for n in ELEMENTS {
        let cfg = release(n, false).config();
        g.bench_with_input(BenchmarkId::from_parameter(n), &cfg, |b, cfg| {
            b.iter(|| PaperTube::new(black_box(cfg.clone())).unwrap())
        });
    }
    g.finish();
}

/// One step of each model at the same size and load, in the same run: the
/// paper's, the straight Timoshenko beam, and the six-field curved tube on a
/// straight and on an arc rest shape.
fn models(c: &mut Criterion) {
    use tube_spline::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube};
    use tube_spline::geometry::along_x_frame;
    use tube_spline::{CurvedTube, Newmark, RestShape, Support};
    let mut g = c.benchmark_group("step/models");
    g.warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    let n = 128;
    let beam = |rest: RestShape| BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material: BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap(),
        elements: n,
        rest,
        supports: vec![Support::fixed(0)],
        newmark: Newmark::average_acceleration(1e-3),
        theory: BeamTheory::Timoshenko,
    };
    let arc = RestShape::arc(Vector3::zeros(), along_x_frame(), 1.0);
    let mut tubes: Vec<(&str, Box<dyn TubeModel>)> = vec![
        ("paper", Box::new(release(n, true).build().unwrap())),
        (
            "timoshenko",
            Box::new(BeamTube::new(beam(RestShape::along_x())).unwrap()),
        ),
        (
            "curved_paper_straight",
            Box::new(CurvedTube::paper(release(n, true).config()).unwrap()),
        ),
        (
            "curved_timoshenko_arc",
            Box::new(CurvedTube::beam(beam(arc)).unwrap()),
        ),
    ];
    for (name, tube) in &mut tubes {
        let l = tube.spec().length();
        tube.add_point_force(l, Vector3::new(1e-4, 2e-4, 3e-4))
            .unwrap();
        g.bench_function(BenchmarkId::new(*name, n), |b| {
            b.iter(|| tube.step().unwrap())
        });
    }
    g.finish();
}

/// The haptic loop of issue 7: a 128-element tube at dt = 1 ms whose node 0
/// is held by an instrument that moves every step, then the force and
/// torque it exerts on the instrument — the whole coupling step, per model.
fn coupling(c: &mut Criterion) {
    use tube_spline::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube};
    use tube_spline::{Field, Newmark, NodeDofs, RestShape, Support};
    let mut g = c.benchmark_group("step/coupling");
    g.warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    let n = 128;
    let mut paper = release(n, true);
    paper.newmark = Newmark::average_acceleration(1e-3);
    let beam = BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material: BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap(),
        elements: n,
        rest: RestShape::along_x(),
        supports: vec![Support::fixed(0)],
        newmark: Newmark::average_acceleration(1e-3),
        theory: BeamTheory::Timoshenko,
    };
    let mut tubes: Vec<(&str, Box<dyn TubeModel>)> = vec![
        ("paper", Box::new(paper.build().unwrap())),
        ("timoshenko", Box::new(BeamTube::new(beam).unwrap())),
    ];
    for (name, tube) in &mut tubes {
        let mut k = 0u64;
        g.bench_function(BenchmarkId::new(*name, n), |b| {
            b.iter(|| {
                k += 1;
                let t = k as f64 * 1e-3;
                let value = Vector3::new(0.0, 1e-3 * t.sin(), 0.0);
                tube.prescribe(
                    0,
                    Field::Position,
                    NodeDofs {
                        value,
                        ..Default::default()
                    },
                )
                .unwrap();
                tube.prescribe(
                    0,
                    Field::Rotation,
                    NodeDofs {
                        value: Vector3::new(0.0, 0.0, 1e-3 * t.cos()),
                        ..Default::default()
                    },
                )
                .unwrap();
                tube.step().unwrap();
                tube.node_load_on_support(0).unwrap()
            })
        });
        // Two-way: the free end also carries a rigid body (lumped into node
        // Nelt, twice the tube's mass) whose contacts come in as a force that
        // changes every step, and whose pose and velocity go out — what the
        // `rapier` feature does per carried body.
        let mass = 2.0 * tube.spec().mass_per_length() * tube.spec().length();
        tube.add_node_inertia(n, mass, 0.0, 0.0).unwrap();
        let length = tube.spec().length();
        let g_density = Vector3::new(0.0, -9.81, 0.0) * tube.spec().mass_per_length();
        g.bench_function(BenchmarkId::new(format!("{name}+body"), n), |b| {
            b.iter(|| {
                k += 1;
                let t = k as f64 * 1e-3;
                tube.prescribe(
                    0,
                    Field::Position,
                    NodeDofs {
                        value: Vector3::new(0.0, 1e-3 * t.sin(), 0.0),
                        ..Default::default()
                    },
                )
                .unwrap();
                tube.clear_loads();
                tube.set_force_density(g_density).unwrap();
                tube.add_point_force(
                    length,
                    Vector3::new(0.0, -9.81 * mass * (1.0 + 0.1 * t.cos()), 0.0),
                )
                .unwrap();
                tube.step().unwrap();
                (
                    tube.node_load_on_support(0).unwrap(),
                    tube.node_velocity(Field::Position, n).unwrap(),
                    tube.position_at(length).unwrap(),
                    tube.frame_at(length).unwrap(),
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, step, kernels, setup, models, coupling);
criterion_main!(benches);
