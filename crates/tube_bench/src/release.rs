//! `tube-bench release`: run the release scenario of model.md and report the
//! final state, timings and memory.

use crate::alloc::measure_held;
use crate::timing::{median, time_us};
use nalgebra::Vector3;
use serde::Serialize;
use tube_spline::scenario::{Release, ReleaseBc};
use tube_spline::{Field, PaperTube, Result as TubeResult, TubeModel};

/// The JSON object `tube-bench release --json` prints.
#[derive(Debug, Serialize)]
pub struct ReleaseReport {
    pub elements: usize,
    pub ndof: usize,
    pub steps: usize,
    /// Simulated time `steps · dt` \[s\].
    pub time: f64,
    pub bc: &'static str,
    #[serde(flatten)]
    pub state: NodeStates,
    /// Median wall time of one step \[µs\] (null for zero steps).
    pub step_us: Option<f64>,
    /// Wall time of construction: allocation, assembly, supports, factorisations \[µs\].
    pub setup_us: f64,
    /// Heap bytes the tube holds, counted by the allocator.
    pub memory_bytes: usize,
    /// `[node][component] = [value, d/ds, d²/ds²]` of `X`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position_dofs: Option<Vec<[[f64; 3]; 3]>>,
    /// Same for `Θ`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotation_dofs: Option<Vec<[[f64; 3]; 3]>>,
    /// FNV-1a of the bits of the final state (hex), for determinism checks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub state_hash: Option<String>,
}

fn arr(v: Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Build the scenario's tube and measure its set-up.
pub fn build_measured(r: &Release) -> TubeResult<(PaperTube, f64, usize)> {
    let cfg = r.config();
    let (memory, built) = measure_held(|| time_us(|| PaperTube::new(cfg.clone())));
    let (setup_us, tube) = built;
    let mut tube = tube?;
    r.initialise(&mut tube)?;
    Ok((tube, setup_us, memory))
}

/// Most step times kept for the median (the first ones): memory bounded
/// whatever `steps` is.
pub const MAX_TIMED: usize = 1 << 20;

/// Step `steps` times, each timed; the median \[µs\] of the first
/// [`MAX_TIMED`].
pub fn run_timed(tube: &mut PaperTube, steps: usize) -> TubeResult<Option<f64>> {
    let mut times = Vec::with_capacity(steps.min(MAX_TIMED));
    for _ in 0..steps {
        let (t, r) = time_us(|| tube.step());
        r?;
        if times.len() < MAX_TIMED {
            times.push(t);
        }
    }
    Ok(if steps == 0 {
        None
    } else {
        Some(median(times))
    })
}

/// FNV-1a over the bits of every DOF of X, V and A of both fields.
pub fn state_hash(tube: &PaperTube) -> TubeResult<u64> {
    let mut dofs = Vec::new();
    for node in 0..=tube.spec().elements {
        for field in [Field::Position, Field::Rotation] {
            dofs.push(tube.node_dofs(field, node)?);
            dofs.push(tube.node_velocity(field, node)?);
            dofs.push(tube.node_acceleration(field, node)?);
        }
    }
    Ok(crate::hash::hash_dofs(dofs))
}

/// Node arc lengths and displacements, and the tip's, of any model: the
/// fields `release --json` and `run --json` share.
#[derive(Debug, Serialize)]
pub struct NodeStates {
    /// Node arc lengths \[m\].
    pub s: Vec<f64>,
    /// Displacement `X` at each node \[m\].
    pub position: Vec<[f64; 3]>,
    /// Rotation displacement `Θ` at each node \[rad\].
    pub rotation: Vec<[f64; 3]>,
    /// `X(L)` \[m\].
    pub tip_position: [f64; 3],
    /// `Θ(L)` \[rad\].
    pub tip_rotation: [f64; 3],
}

impl NodeStates {
    pub fn of(m: &dyn TubeModel) -> TubeResult<Self> {
        let cfg = m.spec();
        let (n, l, h) = (cfg.elements, cfg.length(), cfg.element_length());
        let mut position = Vec::with_capacity(n + 1);
        let mut rotation = Vec::with_capacity(n + 1);
        for j in 0..=n {
            position.push(arr(m.node_dofs(Field::Position, j)?.value));
            rotation.push(arr(m.node_dofs(Field::Rotation, j)?.value));
        }
        Ok(Self {
            s: (0..=n).map(|j| (j as f64 * h).min(l)).collect(),
            position,
            rotation,
            tip_position: arr(m.field_at(Field::Position, l)?.value),
            tip_rotation: arr(m.field_at(Field::Rotation, l)?.value),
        })
    }
}

/// Run the scenario.
pub fn run(r: &Release, steps: usize, dofs: bool, hash: bool) -> TubeResult<ReleaseReport> {
    let (mut tube, setup_us, memory_bytes) = build_measured(r)?;
    let step_us = run_timed(&mut tube, steps)?;
    let n = r.elements;
    let per = |d: tube_spline::NodeDofs| [0, 1, 2].map(|c| [d.value[c], d.d1[c], d.d2[c]]);
    let (mut pd, mut rd) = (Vec::new(), Vec::new());
    if dofs {
        for j in 0..=n {
            pd.push(per(tube.node_dofs(Field::Position, j)?));
            rd.push(per(tube.node_dofs(Field::Rotation, j)?));
        }
    }
    Ok(ReleaseReport {
        elements: n,
        ndof: 18 * (n + 1),
        steps,
        time: steps as f64 * r.newmark.dt,
        bc: match r.bc {
            ReleaseBc::Pinned => "pinned",
            ReleaseBc::Clamped => "clamped",
        },
        state: NodeStates::of(&tube)?,
        step_us,
        setup_us,
        memory_bytes,
        position_dofs: dofs.then_some(pd),
        rotation_dofs: dofs.then_some(rd),
        state_hash: if hash {
            Some(format!("{:016x}", state_hash(&tube)?))
        } else {
            None
        },
    })
}
