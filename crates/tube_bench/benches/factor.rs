//! Criterion benches: the rods' step factorisation, by blocks
//! (`BlockLdlt`) against the band factorisation (`BandedLdlt`, the
//! in-run baseline) on the same block-tridiagonal matrices: 9 rows a node
//! (the shear-rigid rods) and 18 (the Cosserat rod), Nelt 5 and 16.
//! `cargo bench -p tube_bench --bench factor`

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::time::Duration;
use tube_spline::banded::{BandedLdlt, BlockLdlt, SymBand};
use tube_spline::testing::SplitMix64;

/// A symmetric positive definite block-tridiagonal band: `nodes` blocks of
/// `b` rows, entries in [-1, 1], diagonally dominant.
fn rod_shaped(nodes: usize, b: usize) -> SymBand {
    let mut rng = SplitMix64::new(17);
    let n = nodes * b;
    let mut a = SymBand::zeros(n, 2 * b - 1);
    for i in 0..n {
        for j in (i / b).saturating_sub(1) * b..i {
            a.set(i, j, rng.uniform(-1.0, 1.0));
        }
        a.set(i, i, 4.0 * b as f64);
    }
    a
}

fn factor(c: &mut Criterion) {
    let mut g = c.benchmark_group("rod_factor");
    g.warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    for nelt in [5, 16] {
        for b in [9, 18] {
            let a = rod_shaped(nelt + 1, b);
            let mut band = BandedLdlt::factor(&a, "A").unwrap();
            g.bench_function(BenchmarkId::new(format!("band/{b}"), nelt), |bench| {
                bench.iter(|| band.refactor(&a, "A").unwrap())
            });
            if b == 9 {
                let mut block = BlockLdlt::<9>::default();
                g.bench_function(BenchmarkId::new("block/9", nelt), |bench| {
                    bench.iter(|| block.refactor(&a, "A", false).unwrap())
                });
            } else {
                let mut block = BlockLdlt::<18>::default();
                g.bench_function(BenchmarkId::new("block/18", nelt), |bench| {
                    bench.iter(|| block.refactor(&a, "A", false).unwrap())
                });
            }
        }
    }
    g.finish();
}

criterion_group!(benches, factor);
criterion_main!(benches);
