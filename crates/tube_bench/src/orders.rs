//! `tube-bench orders`: measured convergence orders against the exact modes
//! of model.md, in space (time error removed with the Newmark-exact modal
//! solution) and in time (against the continuum solution, fine mesh).

use serde::Serialize;
use tube_spline::scenario::ModeRun;
use tube_spline::{Field, Result as TubeResult, TubeParams};

pub use tube_spline::scenario::ModeError;

/// Run mode `mode` of the position field (y component) for `steps` steps.
pub fn mode_error(
    params: TubeParams,
    mode: usize,
    elements: usize,
    dt: f64,
    steps: usize,
) -> TubeResult<ModeError> {
    ModeRun {
        params,
        field: Field::Position,
        mode,
        elements,
        dt,
        steps,
    }
    .run()
}

/// One line of the spatial table: a mode, its errors per Nelt and the orders between them.
#[derive(Debug, Serialize)]
pub struct SpaceRow {
    pub mode: usize,
    pub elements: Vec<usize>,
    pub error: Vec<f64>,
    pub order: Vec<Option<f64>>,
}

/// The time table: dt, error, order.
#[derive(Debug, Serialize)]
pub struct TimeRow {
    pub dt: f64,
    pub error: f64,
    pub order: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct Orders {
    pub space: Vec<SpaceRow>,
    pub time: Vec<TimeRow>,
}

fn orders_of(e: &[f64]) -> Vec<Option<f64>> {
    let mut o = vec![None];
    for w in e.windows(2) {
        o.push(Some((w[0] / w[1]).log2()));
    }
    o
}

/// Spatial orders (modes 1..=8, Nelt 1..=32, undamped, 400 steps of 0.005 s)
/// and temporal orders (mode 2 on 32 elements to t = 5 s, dt halved from 0.04).
pub fn run() -> TubeResult<Orders> {
    let undamped = TubeParams {
        damping: 0.0,
        ..TubeParams::paper_benchmark()
    };
    let elements = vec![1, 2, 4, 8, 16, 32];
    let mut space = Vec::new();
    for mode in 1..=8 {
        let error: Vec<f64> = elements
            .iter()
            .map(|&n| mode_error(undamped, mode, n, 0.005, 400).map(|e| e.space))
            .collect::<TubeResult<_>>()?;
        space.push(SpaceRow {
            mode,
            elements: elements.clone(),
            order: orders_of(&error),
            error,
        });
    }
    let dts = [0.04, 0.02, 0.01, 0.005, 0.0025];
    let errs: Vec<f64> = dts
        .iter()
        .map(|&dt| {
            mode_error(
                TubeParams::paper_benchmark(),
                2,
                32,
                dt,
                (5.0 / dt).round() as usize,
            )
            .map(|e| e.full)
        })
        .collect::<TubeResult<_>>()?;
    let time = dts
        .iter()
        .zip(errs.iter().zip(orders_of(&errs)))
        .map(|(&dt, (&error, order))| TimeRow { dt, error, order })
        .collect();
    Ok(Orders { space, time })
}

/// Markdown tables.
pub fn markdown(o: &Orders) -> String {
    let mut s = String::from(
        "Spatial error (max over the tube / amplitude, Newmark time error removed), order in brackets:\n\n| mode |",
    );
    for n in &o.space[0].elements {
        s += &format!(" Nelt {n} |");
    }
    s += "\n|---:|";
    s += &"---:|".repeat(o.space[0].elements.len());
    s += "\n";
    for r in &o.space {
        s += &format!("| {} |", r.mode);
        for (e, ord) in r.error.iter().zip(&r.order) {
            match ord {
                Some(x) => s += &format!(" {e:.2e} ({x:.2}) |"),
                None => s += &format!(" {e:.2e} |"),
            }
        }
        s += "\n";
    }
    s += "\nTime error (mode 2, 32 elements, t = 5 s, against the continuum solution):\n\n| dt (s) | error | order |\n|---:|---:|---:|\n";
    for r in &o.time {
        s += &format!(
            "| {} | {:.3e} | {} |\n",
            r.dt,
            r.error,
            r.order.map_or("-".into(), |x| format!("{x:.3}"))
        );
    }
    s
}
