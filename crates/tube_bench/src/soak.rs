//! `tube-bench soak`: the robustness soak (`tube_spline::scenario::Soak`)
//! run on 1 and on `threads` threads at once, each thread its own tube:
//! every run must end on the same bits (nothing global, thread-local or
//! scheduling-dependent reaches the arithmetic) and stay bounded.

use serde::Serialize;
use tube_spline::scenario::Soak;

#[derive(Debug, Serialize)]
pub struct SoakReport {
    pub elements: usize,
    pub steps: usize,
    pub threads: usize,
    /// FNV-1a of the final X and V bits: the single-threaded run first,
    /// then one per concurrent thread.
    pub hashes: Vec<String>,
    pub identical: bool,
    /// Largest tip displacement seen \[m\].
    pub largest_tip: f64,
    pub finite: bool,
}

fn fnv(bits: &[u64]) -> String {
    format!("{:016x}", crate::hash::fnv1a(bits.iter().copied()))
}

pub fn run(steps: usize, threads: usize) -> tube_spline::Result<SoakReport> {
    let soak = Soak::default();
    let single = soak.run(steps)?;
    let parallel: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads).map(|_| s.spawn(|| soak.run(steps))).collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a soak thread panicked"))
            .collect()
    });
    let mut hashes = vec![fnv(&single.bits)];
    let mut largest = single.largest_tip;
    for p in parallel {
        let p = p?;
        largest = largest.max(p.largest_tip);
        hashes.push(fnv(&p.bits));
    }
    Ok(SoakReport {
        elements: soak.elements,
        steps,
        threads,
        identical: hashes.iter().all(|h| *h == hashes[0]),
        hashes,
        largest_tip: largest,
        finite: largest.is_finite(),
    })
}
