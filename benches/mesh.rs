//! The CPU cost of one tube's surface per frame: `TubeSurface::build` from
//! sampled frames (positions, normals, UVs rewritten in place), for a bent
//! hollow tube at several resolutions (rings × sides). The copy into Bevy's
//! `Mesh` is on top (`render` feature).

use bevy::math::{Quat, Vec3};
use bevy_tube::TubeFrame;
use bevy_tube::geometry::TubeSurface;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::time::Duration;

/// A quarter circle of radius 1 m sampled at `rings` sections.
fn frames(rings: usize) -> Vec<TubeFrame> {
    (0..rings)
        .map(|i| {
            let phi = std::f32::consts::FRAC_PI_2 * i as f32 / (rings - 1) as f32;
            TubeFrame {
                s: phi,
                position: Vec3::new(phi.sin(), 1.0 - phi.cos(), 0.0),
                rotation: Quat::from_rotation_z(phi)
                    * Quat::from_rotation_y(std::f32::consts::FRAC_PI_2),
            }
        })
        .collect()
}

fn mesh(c: &mut Criterion) {
    let mut g = c.benchmark_group("mesh/build");
    g.warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    for (rings, sides) in [(33, 12), (97, 16), (129, 24), (513, 32)] {
        let f = frames(rings);
        let mut surface = TubeSurface::default();
        surface.build(&f, 0.006, 0.008, sides);
        g.bench_function(
            BenchmarkId::new(format!("{rings}x{sides}"), rings * sides),
            |b| b.iter(|| surface.build(&f, 0.006, 0.008, sides)),
        );
    }
    g.finish();
}

criterion_group!(benches, mesh);
criterion_main!(benches);
