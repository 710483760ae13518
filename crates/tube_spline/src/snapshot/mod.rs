//! A running tube saved and restored, stepping on bit for bit.
//!
//! [`TubeModel::snapshot`] takes a [`TubeSnapshot`]: the [`TubeSpec`] the
//! model runs (kept current by its setters) and its [`ModelState`], all it
//! carries from one step to the next. [`TubeSnapshot::restore`] builds the
//! spec again, replays the lumped bodies and writes the state; the restored
//! model then steps, under the same load calls, to the same bits as the
//! model that was never saved. A snapshot serialises both ways (RON, as
//! specs and tube files do); RON writes every `f64` as its shortest
//! round-trip decimal, so a snapshot read back is the same bits.
//!
//! ```
//! use tube_spline::{TubeModel, TubeSnapshot, TubeSpec};
//! use nalgebra::Vector3;
//!
//! let mut tube = TubeSpec::paper_benchmark(8).build()?;
//! tube.set_gravity(Vector3::new(0.0, -9.81, 0.0))?;
//! for _ in 0..10 {
//!     tube.step()?;
//! }
//! let text = ron::to_string(&tube.snapshot()?).unwrap();
//! let mut back = ron::from_str::<TubeSnapshot>(&text).unwrap().restore()?;
//! for m in [&mut tube, &mut back] {
//!     m.clear_loads();
//!     m.set_gravity(Vector3::new(0.0, -9.81, 0.0))?;
//!     m.step()?;
//! }
//! assert_eq!(tube.position_at(12.0)?, back.position_at(12.0)?);
//! # Ok::<(), tube_spline::TubeError>(())
//! ```
//!
//! ## What is saved
//!
//! Per system of the model (the paper model's position and rotation blocks;
//! the beam's bending pairs, axial and torsion systems; the curved model's
//! one system; the rod's twist), in the model's own scaled rows and lanes
//! ([`SystemState`]): the displacement \[m, rad\], velocity \[m/s, rad/s\]
//! and acceleration \[m/s², rad/s²\] (the acceleration form's state; the
//! increment form's scratch, saved so that nothing read by a step is left
//! out), the held rows' targets \[m, rad\], and the load at the start of the
//! next step \[N, N·m\]: the trapezoidal rule integrates the mean of the
//! loads at both ends of a step, so the old end is state though the loads
//! are not. The rod ([`RodState`]) adds its axis and director rows (total
//! positions \[m\], dimensionless directors), their velocities and the last
//! step's mean velocity (its predictor), the base frame its twist is
//! measured from, each support's targets, clamp frame and director targets,
//! the strains and energy densities at the Gauss points (a step leaves
//! them as its iterations computed them, which a recomputation may round
//! differently), and the last residual (its reactions). Every model: time
//! \[s\], step count, and every accepted `add_node_inertia` call in order
//! (replayed, as the matrices took them as increments). The paper model
//! adds its step kernel and which blocks a step computes.
//!
//! ## What is not
//!
//! - **Loads** (point forces and torques, densities, gravity): the app
//!   sets them again. A restored model starts unloaded, remembering the
//!   load its last step ended with; the next step integrates from it to
//!   whatever is set then. The match is bit for bit when the same load
//!   calls follow on both models (an app that sets its loads every step,
//!   `clear_loads` first, as the plugin does).
//! - **What the spec determines** (matrices, factorisations, quadrature),
//!   rebuilt by [`TubeSpec::build`]; [`TubeModel::factorisation_epoch`]
//!   restarts. A rod's tangent is the last step's: until the restored rod
//!   steps, `solve_tangent` solves its twist only and `apply_tangent` sees
//!   the rest tangent. A rod built with options or rigidities its spec does
//!   not name ([`crate::RodTube::with_options`], `with_rigidities`) has no
//!   snapshot ([`TubeError::Unsupported`]): its spec would build another rod.
//! - Work counters ([`crate::RodTube::stats`]) and caches.
//!
//! ## Checks
//!
//! A snapshot may come from any file: [`TubeSnapshot::restore`] validates
//! the spec (as `build` does), that the state is the spec's model's
//! ([`TubeError::SnapshotMismatch`]), every vector's length
//! ([`TubeError::LengthMismatch`] naming it, e.g. `state.position.x`), and
//! every value: displacements, velocities and targets within
//! [`crate::limits::STATE`] (the rod's total positions twice that: an
//! origin and a displacement), accelerations, loads, strains and residuals
//! within [`crate::limits::VECTOR`], time finite, frames proper rotations
//! (to 1e-6: a frame carried over many steps drifts by round-off); then
//! that the restored model's state and energies are finite
//! ([`TubeError::Overflow`] `state`). An error returns no model; nothing
//! panics.

#[cfg(test)]
mod tests;

use crate::beam::system::LaneSystem;
use crate::error::{Result, TubeError};
use crate::limits;
use crate::model::TubeModel;
use crate::spec::TubeSpec;
use serde::{Deserialize, Serialize};

/// A running tube: its spec and its state (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TubeSnapshot {
    /// What builds the model again.
    pub spec: TubeSpec,
    /// What the model carries from step to step.
    pub state: ModelState,
}

/// The state every model has, and its own ([`Systems`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelState {
    /// Simulated time \[s\].
    pub time: f64,
    /// Steps taken since construction or the last state reset.
    pub steps: u64,
    /// Every accepted [`TubeModel::add_node_inertia`] call, in order.
    #[serde(default)]
    pub bodies: Vec<LumpedBody>,
    /// The model's systems.
    pub systems: Systems,
}

/// One [`TubeModel::add_node_inertia`] call.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LumpedBody {
    /// The node.
    pub node: usize,
    /// Mass \[kg\].
    pub mass: f64,
    /// Moment of inertia about axes across the tube \[kg·m²\].
    pub transverse: f64,
    /// Moment of inertia about the tube's axis \[kg·m²\].
    pub axial: f64,
}

/// Each model family's systems (which family the spec builds: a straight
/// paper spec `Paper`, a straight beam `Beam`, any curved one `Curved`,
/// the rods `Rod`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Systems {
    /// [`crate::PaperTube`]: its two blocks of four lanes (position: global
    /// x, y, z, unused; rotation: rest-frame x, z, y, unused).
    Paper(Box<PaperState>),
    /// [`crate::beam::BeamTube`]: bending pairs (two lanes), axial and
    /// torsion (one each), in the rest frame.
    Beam(Box<BeamState>),
    /// [`crate::CurvedTube`]: one system, 18 rows a node, global.
    Curved(SystemState),
    /// [`crate::RodTube`].
    Rod(Box<RodState>),
}

impl Systems {
    fn name(&self) -> &'static str {
        match self {
            Systems::Paper(_) => "PaperTube",
            Systems::Beam(_) => "BeamTube",
            Systems::Curved(_) => "CurvedTube",
            Systems::Rod(_) => "RodTube",
        }
    }
}

/// The beam's three systems.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeamState {
    /// Lane 0 `(X_x, Θ_y)`, lane 1 `(X_y, -Θ_x)` (Euler-Bernoulli: `X_x`, `X_y`).
    pub bending: SystemState,
    /// `X_z`.
    pub axial: SystemState,
    /// `Θ_z`.
    pub torsion: SystemState,
}

/// One linear system's state: rows of `lanes` values each, row-major.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemState {
    /// Displacement \[m, rad\].
    pub x: Vec<f64>,
    /// Velocity \[m/s, rad/s\].
    pub v: Vec<f64>,
    /// Acceleration \[m/s², rad/s²\].
    pub a: Vec<f64>,
    /// The load at the start of the next step \[N, N·m\].
    pub start_load: Vec<f64>,
    /// The held rows' targets, in the model's order of its held rows \[m, rad\].
    pub targets: Vec<f64>,
}

/// The paper model's state beyond its two systems.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperState {
    /// The position block.
    pub position: PaperBlock,
    /// The rotation block.
    pub rotation: PaperBlock,
    /// The step kernel (they differ in the last bits).
    pub kernel: PaperKernel,
}

/// One block of the paper model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperBlock {
    /// Rows of four lanes.
    pub system: SystemState,
    /// The uniform load density at the start of the next step, per lane \[N/m, N·m/m\].
    pub start_density: [f64; 4],
    /// Whether the acceleration is the state's (else it is recomputed when asked).
    pub accel_valid: bool,
    /// Whether a step computes the block.
    pub active: bool,
}

/// [`crate::Kernel`], as a snapshot writes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum PaperKernel {
    /// [`crate::Kernel::Portable`].
    Portable,
    /// [`crate::Kernel::Avx2Fma`].
    Avx2Fma,
    /// [`crate::Kernel::Avx512Vl`].
    Avx512Vl,
}

impl From<crate::Kernel> for PaperKernel {
    fn from(k: crate::Kernel) -> Self {
        match k {
            crate::Kernel::Portable => PaperKernel::Portable,
            crate::Kernel::Avx2Fma => PaperKernel::Avx2Fma,
            crate::Kernel::Avx512Vl => PaperKernel::Avx512Vl,
        }
    }
}

impl From<PaperKernel> for crate::Kernel {
    fn from(k: PaperKernel) -> Self {
        match k {
            PaperKernel::Portable => crate::Kernel::Portable,
            PaperKernel::Avx2Fma => crate::Kernel::Avx2Fma,
            PaperKernel::Avx512Vl => crate::Kernel::Avx512Vl,
        }
    }
}

/// The large-deformation rod's state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RodState {
    /// Vector rows (per node `p`, `h p'`, `h² p''`, and for the Cosserat
    /// rod `n`, `h n'`, `h² n''`), total \[m, dimensionless\].
    pub x: Vec<[f64; 3]>,
    /// Their rates.
    pub v: Vec<[f64; 3]>,
    /// The last step's mean rates (the predictor).
    pub v_mid: Vec<[f64; 3]>,
    /// The axis load at the start of the next step \[N\].
    pub start_load: Vec<[f64; 3]>,
    /// The twist system (one lane).
    pub twist: SystemState,
    /// The Bishop frame at `s = 0`, by columns.
    pub base: [[f64; 3]; 3],
    /// Each support's held values, in the spec's order.
    pub supports: Vec<RodSupportState>,
    /// `(p', n, n')` (the Kirchhoff rod: `(p', 0, p'')`) at each Gauss point.
    pub strain: Vec<[[f64; 3]; 3]>,
    /// The energy density at each Gauss point \[J/m\].
    pub psi: Vec<f64>,
    /// `½ (|p'| - 1)²` at each Gauss point.
    pub stretch: Vec<f64>,
    /// The residual at the end of the last step \[N\].
    pub residual: Vec<[f64; 3]>,
}

/// What a rod's support holds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RodSupportState {
    /// Targets of the node's axis rows `p`, `h p'`, `h² p''` (total) \[m\].
    pub target: [[f64; 3]; 3],
    /// The clamp frame, by columns (its third column the director held).
    pub frame: [[f64; 3]; 3],
    /// The director's derivative targets `h n'`, `h² n''`.
    pub director: [[f64; 3]; 2],
}

impl TubeSnapshot {
    /// Build the spec's model, replay its lumped bodies and write the state
    /// (see the module docs for the checks). The spec's model must be the
    /// state's ([`TubeError::SnapshotMismatch`]).
    pub fn restore(&self) -> Result<Box<dyn TubeModel>> {
        let mut model = self.spec.build()?;
        for b in &self.state.bodies {
            model.add_node_inertia(b.node, b.mass, b.transverse, b.axial)?;
        }
        let spec_model = model_name(model.as_ref());
        let mismatch = TubeError::SnapshotMismatch {
            spec: spec_model,
            state: self.state.systems.name(),
        };
        let any: &mut dyn std::any::Any = model.as_mut();
        match &self.state.systems {
            Systems::Paper(p) => any
                .downcast_mut::<crate::PaperTube>()
                .ok_or(mismatch)?
                .restore_model(&self.state, p)?,
            Systems::Beam(b) => any
                .downcast_mut::<crate::beam::BeamTube>()
                .ok_or(mismatch)?
                .restore_model(&self.state, b)?,
            Systems::Curved(s) => any
                .downcast_mut::<crate::CurvedTube>()
                .ok_or(mismatch)?
                .restore_model(&self.state, s)?,
            Systems::Rod(r) => any
                .downcast_mut::<crate::RodTube>()
                .ok_or(mismatch)?
                .restore_model(&self.state, r)?,
        }
        if !crate::model::state_is_finite(model.as_ref()) {
            return Err(TubeError::Overflow { field: "state" });
        }
        Ok(model)
    }
}

/// The concrete model behind `model`.
fn model_name(model: &dyn TubeModel) -> &'static str {
    let any: &dyn std::any::Any = model;
    if any.is::<crate::PaperTube>() {
        "PaperTube"
    } else if any.is::<crate::beam::BeamTube>() {
        "BeamTube"
    } else if any.is::<crate::CurvedTube>() {
        "CurvedTube"
    } else {
        "RodTube"
    }
}

/// The field names of one system's vectors in errors.
pub(crate) struct Names {
    pub x: &'static str,
    pub v: &'static str,
    pub a: &'static str,
    pub start_load: &'static str,
    pub targets: &'static str,
}

/// The [`Names`] of the system called `$s`.
macro_rules! names {
    ($s:literal) => {
        $crate::snapshot::Names {
            x: concat!("state.", $s, ".x"),
            v: concat!("state.", $s, ".v"),
            a: concat!("state.", $s, ".a"),
            start_load: concat!("state.", $s, ".start_load"),
            targets: concat!("state.", $s, ".targets"),
        }
    };
}
pub(crate) use names;

/// The rows `rows` flattened.
pub(crate) fn flat<const W: usize>(rows: &[[f64; W]]) -> Vec<f64> {
    rows.as_flattened().to_vec()
}

/// Copy `src` into `dst` if it has `dst`'s length and every value is within
/// `max` (else the typed error naming `name`).
pub(crate) fn put<const W: usize>(
    name: &'static str,
    dst: &mut [[f64; W]],
    src: &[f64],
    max: f64,
) -> Result<()> {
    let expected = dst.len() * W;
    if src.len() != expected {
        return Err(TubeError::LengthMismatch {
            name,
            got: src.len(),
            expected,
        });
    }
    limits::check_magnitude(name, src, max)?;
    dst.as_flattened_mut().copy_from_slice(src);
    Ok(())
}

/// [`put`] for rows given as rows.
pub(crate) fn put_rows<const W: usize>(
    name: &'static str,
    dst: &mut [[f64; W]],
    src: &[[f64; W]],
    max: f64,
) -> Result<()> {
    put(name, dst, src.as_flattened(), max)
}

/// A frame given by columns, checked to be a proper rotation.
pub(crate) fn rotation(
    name: &'static str,
    columns: &[[f64; 3]; 3],
) -> Result<nalgebra::Rotation3<f64>> {
    crate::error::check_finite(name, columns.as_flattened())?;
    let m = nalgebra::Matrix3::from_columns(&columns.map(nalgebra::Vector3::from));
    let off = (m * m.transpose() - nalgebra::Matrix3::identity())
        .abs()
        .max();
    if off > 1e-6 || m.determinant() <= 0.0 {
        return Err(TubeError::InvalidParameter {
            field: name,
            value: m.determinant(),
            reason: "must be a proper rotation (orthonormal to 1e-6, det = +1)",
        });
    }
    Ok(nalgebra::Rotation3::from_matrix_unchecked(m))
}

/// A rotation's columns.
pub(crate) fn columns(r: &nalgebra::Rotation3<f64>) -> [[f64; 3]; 3] {
    let m = r.matrix();
    std::array::from_fn(|c| [m[(0, c)], m[(1, c)], m[(2, c)]])
}

/// Every body lumped into a model with [`crate::model::LumpedBodies`].
pub(crate) fn bodies_of(b: &crate::model::LumpedBodies) -> Vec<LumpedBody> {
    b.calls()
        .iter()
        .map(|&(node, [mass, transverse, axial])| LumpedBody {
            node,
            mass,
            transverse,
            axial,
        })
        .collect()
}

/// The state of one [`LaneSystem`].
pub(crate) fn lane_state<const W: usize>(s: &LaneSystem<W>) -> SystemState {
    SystemState {
        x: flat(&s.x),
        v: flat(&s.v),
        a: flat(&s.a),
        // Before the first load change after a step the start load is the
        // load itself (`load_prev` is stale until then).
        start_load: flat(if s.load_changed {
            &s.load_prev
        } else {
            &s.load
        }),
        targets: s.held.iter().flat_map(|(_, t)| *t).collect(),
    }
}

/// Write `st` into the freshly built, unloaded system `s`: its loads stay
/// zero, the start load is remembered as the load the last step ended with.
pub(crate) fn restore_lane<const W: usize>(
    s: &mut LaneSystem<W>,
    st: &SystemState,
    names: &Names,
) -> Result<()> {
    put(names.x, &mut s.x, &st.x, limits::STATE)?;
    put(names.v, &mut s.v, &st.v, limits::STATE)?;
    put(names.a, &mut s.a, &st.a, limits::VECTOR)?;
    put(
        names.start_load,
        &mut s.load_prev,
        &st.start_load,
        limits::VECTOR,
    )?;
    let mut targets: Vec<[f64; W]> = s.held.iter().map(|(_, t)| *t).collect();
    put(names.targets, &mut targets, &st.targets, limits::STATE)?;
    for ((_, t), new) in s.held.iter_mut().zip(targets) {
        *t = new;
    }
    s.load_changed = true;
    Ok(())
}

/// Time and step count, checked.
pub(crate) fn clock(state: &ModelState) -> Result<(f64, u64)> {
    crate::error::check_finite("state.time", &[state.time])?;
    Ok((state.time, state.steps))
}
