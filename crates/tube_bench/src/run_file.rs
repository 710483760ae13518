//! `tube-bench run FILE`: build the tube a description file defines
//! ([`tube_spline::file`]), step it `output.steps` times, and print the
//! final node states (`--json`, the fields of `tube-bench release --json`)
//! or a CSV time series of the file's `output.csv` quantities (`--csv`).

use crate::release::NodeStates;
use crate::timing::{median, time_us};
use serde::Serialize;
use tube_spline::file::{TubeFile, build};
use tube_spline::{Field, TubeModel};

/// The JSON `tube-bench run FILE --json` prints.
#[derive(Debug, Serialize)]
pub struct RunReport {
    pub file: String,
    pub elements: usize,
    pub ndof: usize,
    pub steps: u64,
    /// Simulated time \[s\].
    pub time: f64,
    #[serde(flatten)]
    pub state: NodeStates,
    /// Median wall time of one step \[µs\].
    pub step_us: Option<f64>,
    /// Build, assembly, factorisation and initial state \[µs\].
    pub setup_us: f64,
    /// FNV-1a of the bits of X and V of every DOF (hex).
    pub state_hash: String,
}

/// FNV-1a over the bits of X and V (value, d1, d2) of both fields at every node.
pub fn state_hash(m: &dyn TubeModel) -> tube_spline::Result<u64> {
    let mut dofs = Vec::new();
    for node in 0..=m.spec().elements {
        for field in [Field::Position, Field::Rotation] {
            dofs.push(m.node_dofs(field, node)?);
            dofs.push(m.node_velocity(field, node)?);
        }
    }
    Ok(crate::hash::hash_dofs(dofs))
}

fn quantity(m: &dyn TubeModel, name: &str) -> tube_spline::Result<f64> {
    let l = m.spec().length();
    Ok(match name {
        "time" => m.time(),
        "steps" => m.steps() as f64,
        "tip_x" | "tip_y" | "tip_z" => m.position_at(l)?[(name.as_bytes()[4] - b'x') as usize],
        "tip_rx" | "tip_ry" | "tip_rz" => m.rotation_at(l)?[(name.as_bytes()[5] - b'x') as usize],
        "kinetic" => {
            let e = m.energies();
            e.kinetic_position + e.kinetic_rotation
        }
        "elastic" => {
            let e = m.energies();
            e.elastic_position + e.elastic_rotation
        }
        "energy" => m.energies().total(),
        _ => f64::NAN, // refused by the parser
    })
}

/// CSV text held before it is handed to `emit` \[bytes\].
const CSV_CHUNK: usize = 1 << 16;

/// Run a file. With `csv`, its CSV text is handed to `emit` as it is made
/// (a chunk at a time: a run of millions of rows holds none of them, and
/// stops at the first write that fails).
pub fn run<E: From<String>>(
    path: &std::path::Path,
    csv: bool,
    emit: &mut dyn FnMut(&str) -> Result<(), E>,
) -> Result<RunReport, E> {
    // Read once (stdin cannot be read twice): the text parsed is the text
    // errors are located in.
    let src = TubeFile::read_source(path).map_err(|e| e.to_string())?;
    let (name, text) = (src.name, src.text);
    let file = TubeFile::parse(&text, &name).map_err(|e| e.to_string())?;
    let (setup_us, built) = time_us(|| build(&file, &text, &name));
    let mut model = built.map_err(|e| e.to_string())?.model;
    let out = &file.output;
    let mut table = String::new();
    if csv {
        table = out.csv.join(",") + "\n";
    }
    let mut row = |m: &dyn TubeModel, table: &mut String| -> Result<(), E> {
        if csv {
            let vals: Result<Vec<String>, _> = out
                .csv
                .iter()
                .map(|q| quantity(m, q).map(|v| format!("{v:e}")))
                .collect();
            *table += &vals.map_err(|e| e.to_string())?.join(",");
            *table += "\n";
            if table.len() >= CSV_CHUNK {
                emit(table)?;
                table.clear();
            }
        }
        Ok(())
    };
    row(model.as_ref(), &mut table)?;
    let mut times = Vec::with_capacity((out.steps as usize).min(crate::release::MAX_TIMED));
    for k in 1..=out.steps {
        let (t, r) = time_us(|| model.step());
        if let Err(e) = r {
            // The rows before the failure are out, then the error.
            if !table.is_empty() {
                emit(&table)?;
            }
            return Err(format!("{name}: step {k}: {e}").into());
        }
        if times.len() < crate::release::MAX_TIMED {
            times.push(t);
        }
        if k % out.every == 0 {
            row(model.as_ref(), &mut table)?;
        }
    }
    if !table.is_empty() {
        emit(&table)?;
    }
    let m = model.as_ref();
    let n = m.spec().elements;
    let e = |e: tube_spline::TubeError| e.to_string();
    let report = RunReport {
        file: name,
        elements: n,
        ndof: 18 * (n + 1),
        steps: out.steps,
        time: m.time(),
        state: NodeStates::of(m).map_err(e)?,
        step_us: (!times.is_empty()).then(|| median(times)),
        setup_us,
        state_hash: format!("{:016x}", state_hash(m).map_err(e)?),
    };
    Ok(report)
}
