//! The core contact solve's cost (`tube_spline::contact`): a 16-element
//! Timoshenko tube resting on the ground plane, `n` sections tested, with
//! and without friction, stepped at 1 kHz; against the same step without
//! contacts in the same run. `cargo bench -p tube_bench --bench contact`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use std::time::Duration;
use tube_spline::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube};
use tube_spline::contact::{Contact, ContactSolver};
use tube_spline::{Newmark, RestShape, TubeModel};

const B: f64 = 0.01;

fn tube() -> BeamTube {
    let mut material = BeamMaterial::from_poisson(1e9, 0.3, 1000.0).unwrap();
    material.stiffness_damping = 1e-4;
    let mut t = BeamTube::new(BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: B,
        material,
        elements: 16,
        rest: RestShape::straight(
            Vector3::new(0.0, 0.0, B),
            tube_spline::geometry::along_x_frame(),
        ),
        supports: Vec::new(),
        newmark: Newmark::average_acceleration(1e-3),
        theory: BeamTheory::Timoshenko,
    })
    .unwrap();
    t.set_gravity(Vector3::new(0.0, 0.0, -9.81)).unwrap();
    t
}

/// One step on the ground: step, sections below `b` become contacts,
/// resolve.
struct Resting {
    tube: BeamTube,
    solver: ContactSolver,
    before: Vec<Vector3<f64>>,
    found: Vec<Contact>,
    sections: usize,
    friction: f64,
}

impl Resting {
    fn new(sections: usize, friction: f64) -> Self {
        let mut r = Self {
            tube: tube(),
            solver: ContactSolver::default(),
            before: Vec::new(),
            found: Vec::new(),
            sections,
            friction,
        };
        for _ in 0..500 {
            r.step();
        }
        r
    }

    fn s(&self, i: usize) -> f64 {
        i as f64 / (self.sections - 1) as f64
    }

    fn step(&mut self) -> usize {
        self.before.clear();
        for i in 0..self.sections {
            self.before.push(self.tube.position_at(self.s(i)).unwrap());
        }
        self.tube.step().unwrap();
        self.found.clear();
        for i in 0..self.sections {
            let p = self.tube.position_at(self.s(i)).unwrap();
            if p.z < B {
                self.found.push(
                    Contact::new(self.s(i), Vector3::z(), B - p.z)
                        .with_friction(self.friction, p - self.before[i]),
                );
            }
        }
        self.solver
            .resolve(&mut self.tube, &self.found)
            .unwrap()
            .active
    }
}

fn contact(c: &mut Criterion) {
    let mut g = c.benchmark_group("contact/resting");
    g.warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    let mut free = tube();
    g.bench_function("step_without_contacts", |b| b.iter(|| free.step().unwrap()));
    for sections in [17, 33, 65] {
        for (name, mu) in [("frictionless", 0.0), ("friction", 0.3)] {
            let mut r = Resting::new(sections, mu);
            g.bench_function(BenchmarkId::new(name, sections), |b| b.iter(|| r.step()));
        }
    }
    g.finish();
}

criterion_group!(benches, contact);
criterion_main!(benches);
