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

/// Run the soak on one thread, then on `threads` at once. A thread the
/// system cannot start, or one that panics, is an error, not a panic.
pub fn run(steps: usize, threads: usize) -> Result<SoakReport, String> {
    let soak = Soak::default();
    let single = soak.run(steps).map_err(|e| e.to_string())?;
    let parallel: Result<Vec<_>, String> = std::thread::scope(|s| {
        let mut handles = Vec::new();
        for k in 0..threads {
            let h = std::thread::Builder::new()
                .spawn_scoped(s, || soak.run(steps))
                .map_err(|e| format!("cannot start soak thread {k} of {threads}: {e}"))?;
            handles.push(h);
        }
        handles
            .into_iter()
            .map(|h| h.join().map_err(|_| "a soak thread panicked".to_string()))
            .collect()
    });
    let mut hashes = vec![fnv(&single.bits)];
    let mut largest = single.largest_tip;
    for p in parallel? {
        let p = p.map_err(|e| e.to_string())?;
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
