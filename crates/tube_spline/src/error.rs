//! Typed errors: every bad input names the field it came from.

use thiserror::Error;

/// Which of the two fields of the oriented spline a call talks about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Field {
    /// The axis position `p(s)`, displacement `X = p - p_ref` \[m\].
    Position,
    /// The rotation vector `θ(s)`, displacement `Θ = θ - θ_ref` \[rad\].
    Rotation,
}

impl std::fmt::Display for Field {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Field::Position => "position",
            Field::Rotation => "rotation",
        })
    }
}

/// Everything that can go wrong in `tube_spline`. Nothing in the library panics
/// on user input; it returns one of these instead.
// The variants' fields are the values their messages name (units in the
// messages: m, s, J), so they carry no docs of their own.
#[allow(missing_docs)]
#[derive(Clone, Debug, PartialEq, Error)]
pub enum TubeError {
    /// A parameter is outside its valid range (`field` names it, `value` is what was given).
    #[error("invalid parameter `{field}` = {value}: {reason}")]
    InvalidParameter {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// A finite value outside the range [`crate::limits`] accepts for its
    /// field (beyond it a derived quantity would leave f64's range).
    #[error("`{field}` = {value:e} is out of range: must be in [{min:e}, {max:e}]")]
    OutOfRange {
        field: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    /// A call whose inputs were each in range would have left a non-finite
    /// state or energy (`field` names the input); the model is as before.
    #[error("`{field}` would drive the tube beyond f64's range (a non-finite state or energy)")]
    Overflow { field: &'static str },
    /// A value that must be finite (a load, a state, a target) is NaN or infinite.
    #[error("`{field}` must be finite")]
    NonFinite { field: &'static str },
    /// The element count is zero or above [`crate::MAX_ELEMENTS`].
    #[error("invalid element count {elements}: must be in {min}..={max}")]
    InvalidElementCount {
        elements: usize,
        min: usize,
        max: usize,
    },
    /// A node index beyond the last node.
    #[error("node {node} out of range: the tube has nodes 0..={last}")]
    NodeOutOfRange { node: usize, last: usize },
    /// An arc length outside `[0, L]`.
    #[error("arc length {s} m out of range [0, {length}] m")]
    ArcLengthOutOfRange { s: f64, length: f64 },
    /// Two supports name the same node.
    #[error("node {node} has more than one support")]
    DuplicateSupport { node: usize },
    /// A derivative DOF was prescribed on a node that does not hold it
    /// (`Fixed` holds values only; `PaperClamp` holds value, d1 and d2).
    #[error("node {node} does not hold the {field} derivative DOFs (only `PaperClamp` does)")]
    DofNotHeld { node: usize, field: Field },
    /// A motion was prescribed on a node with no support for that field.
    #[error("node {node} has no support holding its {field}")]
    NodeNotHeld { node: usize, field: Field },
    /// A static solve was asked for a field that no support holds: the
    /// stiffness matrix is singular (rigid-body motion is free).
    #[error("static solve of the {field} field needs at least one support holding it")]
    Unconstrained { field: Field },
    /// The factorisation met a pivot that is not positive (or lost all accuracy):
    /// the matrix is not numerically SPD.
    #[error("matrix `{matrix}` is not positive definite: pivot {pivot:e} at row {row}")]
    NotPositiveDefinite {
        matrix: &'static str,
        row: usize,
        pivot: f64,
    },
    /// The factorisation succeeded but a solve with a known answer came back
    /// with fewer than six correct digits: the matrix is too ill-conditioned
    /// for these parameters (e.g. extreme `k̂ dt² / μ̂` on an unsupported tube).
    #[error(
        "matrix `{matrix}` is too ill-conditioned: a test solve has forward error {forward_error:e}"
    )]
    IllConditioned {
        matrix: &'static str,
        forward_error: f64,
    },
    /// A buffer given by the caller has the wrong length.
    #[error("buffer `{name}` has length {got}, expected {expected}")]
    LengthMismatch {
        name: &'static str,
        got: usize,
        expected: usize,
    },
    /// The requested step kernel needs CPU features this machine lacks.
    #[error("kernel {kernel} is not available on this CPU")]
    KernelUnavailable { kernel: String },
    /// This model takes straight rest shapes only; `use_instead` names the one that takes curves.
    #[error("{model} takes straight rest shapes only: use {use_instead} for a curved one")]
    UnsupportedRestShape {
        model: &'static str,
        use_instead: &'static str,
    },
    /// This model does not offer the operation; `use_instead` names one that does.
    #[error("{what} is not offered by this model: use {use_instead}")]
    Unsupported {
        what: &'static str,
        use_instead: &'static str,
    },
    /// The energy guard saw `T + U - Sᵀ X` rise above what the inputs allow
    /// (see [`crate::guard`]).
    #[error("energy grew at step {step}: T + U - S·X = {energy:e} J above the bound {bound:e} J")]
    EnergyGrew { step: u64, energy: f64, bound: f64 },
    /// A nonlinear solve (the large-deformation rod's Newton iterations)
    /// did not reach its tolerance; the state is left as before the call.
    #[error(
        "{solve} did not converge in {iterations} iterations (last increment {increment:e} m, tolerance {tolerance:e} m)"
    )]
    NotConverged {
        solve: &'static str,
        iterations: usize,
        increment: f64,
        tolerance: f64,
    },
    /// A [`crate::snapshot::TubeSnapshot`] whose state is another model's
    /// than the one its spec builds.
    #[error("the snapshot's state is a {state}'s, but its spec builds a {spec}")]
    SnapshotMismatch {
        spec: &'static str,
        state: &'static str,
    },
    /// The state became non-finite during a step (cannot happen for finite
    /// input in the linear model; kept for the models that can diverge).
    #[error("the state became non-finite at step {step}")]
    Diverged { step: u64 },
}

/// Shorthand for results of this crate.
pub type Result<T, E = TubeError> = std::result::Result<T, E>;

pub(crate) fn check_finite(field: &'static str, values: &[f64]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(TubeError::NonFinite { field })
    }
}

pub(crate) fn check_positive(field: &'static str, value: f64) -> Result<()> {
    if !value.is_finite() {
        return Err(TubeError::NonFinite { field });
    }
    if value <= 0.0 {
        return Err(TubeError::InvalidParameter {
            field,
            value,
            reason: "must be > 0",
        });
    }
    Ok(())
}

/// A lumped body's `(mass, transverse, axial)` inertias: each within
/// [`crate::limits::INERTIA`], and what the node's bodies hold now plus
/// them (`after`) never negative (the field named is the one that would be).
pub(crate) fn check_node_inertia(values: [f64; 3], after: [f64; 3]) -> Result<()> {
    let fields = ["mass", "transverse", "axial"];
    for (field, v) in fields.into_iter().zip(values) {
        crate::limits::check_magnitude(field, &[v], crate::limits::INERTIA)?;
    }
    for ((field, v), a) in fields.into_iter().zip(values).zip(after) {
        if a < 0.0 {
            return Err(TubeError::InvalidParameter {
                field,
                value: v,
                reason: "would leave the node's bodies with a negative mass or inertia",
            });
        }
        crate::limits::check_magnitude(field, &[a], crate::limits::INERTIA)?;
    }
    Ok(())
}
