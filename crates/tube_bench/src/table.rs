//! `tube-bench table`: the paper's Table 1 reproduced (release scenario,
//! `PaperClamp`, errors after 1000 steps against the 128-element run at the
//! nodes the meshes share).

use crate::release::{build_measured, run_timed};
use serde::Serialize;
use tube_spline::scenario::{Release, ReleaseBc};
use tube_spline::{Field, PaperTube, Result as TubeResult, TubeModel};

/// The paper's figures (C++, Pentium 4 1.8 GHz): Nelt, T \[ms\], eps, eor.
pub const PAPER: [(usize, f64, Option<f64>, Option<f64>); 5] = [
    (16, 1.497, Some(0.3487), Some(0.1418)),
    (32, 3.055, Some(0.1493), Some(0.1248)),
    (64, 6.640, Some(0.0498), Some(0.0693)),
    (96, 9.444, Some(0.0166), Some(0.0448)),
    (128, 13.124, None, None),
];

/// Steps before the errors are taken (the paper's 1000).
pub const STEPS: usize = 1000;

/// One row of the table.
#[derive(Debug, Serialize)]
pub struct Row {
    pub elements: usize,
    pub ndof: usize,
    /// Median wall time of one Newmark step over 1000 steps (after 300 of warm-up) \[µs\].
    pub step_us: f64,
    /// Median wall time of construction (allocation, assembly, supports, factorisations) \[µs\].
    pub setup_us: f64,
    /// Heap the tube holds, counted by the allocator [kB = 1000 bytes].
    pub memory_kb: f64,
    /// `max ‖Δp‖ / L` at the shared nodes against the 128-element run.
    pub eps: Option<f64>,
    /// `max ‖ΔΘ‖ / 2π`.
    pub eor: Option<f64>,
    pub paper_step_ms: f64,
    pub paper_eps: Option<f64>,
    pub paper_eor: Option<f64>,
    /// `paper_step_ms / step_us` (the hardware differs: a 2006 Pentium 4 against this machine).
    pub speedup: f64,
}

/// The whole table.
#[derive(Debug, Serialize)]
pub struct Table {
    pub rows: Vec<Row>,
}

/// Build, time and compare all five rows.
pub fn run() -> TubeResult<Table> {
    let mut runs: Vec<(PaperTube, f64, f64, usize)> = Vec::new();
    for &(n, ..) in &PAPER {
        let r = Release::new(n, ReleaseBc::Clamped);
        // Set-up: median of 11 constructions (the first pays page faults).
        let mut setups = Vec::new();
        let mut held = None;
        for _ in 0..11 {
            let (tube, setup, memory) = build_measured(&r)?;
            setups.push(setup);
            held = Some((tube, memory));
        }
        let (mut tube, memory) = held.expect("11 builds");
        // Time an identical copy after a warm-up (caches, clock), so the
        // first row is not charged for it; the errors come from the original.
        let mut timed = tube.clone();
        run_timed(&mut timed, 300)?;
        let step_us = run_timed(&mut timed, STEPS)?.unwrap_or(f64::NAN);
        for _ in 0..STEPS {
            tube.step()?;
        }
        runs.push((tube, step_us, crate::timing::median(setups), memory));
    }
    let reference = &runs.last().expect("five runs").0;
    let l = reference.spec().length();
    let mut rows = Vec::new();
    for ((tube, step_us, setup_us, memory), &(n, paper_ms, paper_eps, paper_eor)) in
        runs.iter().zip(&PAPER)
    {
        let (eps, eor) = if n == 128 {
            (None, None)
        } else {
            let (mut ep, mut er): (f64, f64) = (0.0, 0.0);
            for j in 0..=n {
                if (j * 128) % n != 0 {
                    continue;
                }
                let i = j * 128 / n;
                let dp = tube.node_dofs(Field::Position, j)?.value
                    - reference.node_dofs(Field::Position, i)?.value;
                let dr = tube.node_dofs(Field::Rotation, j)?.value
                    - reference.node_dofs(Field::Rotation, i)?.value;
                ep = ep.max(dp.norm());
                er = er.max(dr.norm());
            }
            (Some(ep / l), Some(er / (2.0 * std::f64::consts::PI)))
        };
        rows.push(Row {
            elements: n,
            ndof: 18 * (n + 1),
            step_us: *step_us,
            setup_us: *setup_us,
            memory_kb: *memory as f64 / 1000.0,
            eps,
            eor,
            paper_step_ms: paper_ms,
            paper_eps,
            paper_eor,
            speedup: paper_ms * 1000.0 / step_us,
        });
    }
    Ok(Table { rows })
}

fn opt(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.4}"))
}

fn opt_e(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.3e}"))
}

/// The table as Markdown.
pub fn markdown(t: &Table) -> String {
    let mut s = String::from(
        "| Nelt | Ndof | step (µs) | set-up (µs) | memory (kB) | eps | eor | paper T (ms) | paper eps | paper eor | speed-up |\n\
         |---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in &t.rows {
        s += &format!(
            "| {} | {} | {:.2} | {:.1} | {:.1} | {} | {} | {:.3} | {} | {} | {:.0}× |\n",
            r.elements,
            r.ndof,
            r.step_us,
            r.setup_us,
            r.memory_kb,
            opt_e(r.eps),
            opt_e(r.eor),
            r.paper_step_ms,
            opt(r.paper_eps),
            opt(r.paper_eor),
            r.speedup
        );
    }
    s
}
