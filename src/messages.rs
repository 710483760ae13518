//! Messages the plugin writes.

use bevy::prelude::*;

/// A tube's step failed: its state became non-finite, its energy grew past
/// the guard's bound, or its nonlinear solve (the rod's Newton iterations,
/// after halving the step) did not converge. It has been reset (a
/// [`TubeReset`] follows).
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct TubeDiverged {
    /// The tube.
    pub entity: Entity,
    /// The step (since the last reset) at which it happened.
    pub step: u64,
}

/// A tube was put back at rest in its rest shape (after a divergence or a
/// call to [`TubeBody::request_reset`](crate::TubeBody::request_reset)).
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct TubeReset {
    /// The tube.
    pub entity: Entity,
}

/// A `Tube` or its `TubeLoads` could not be used (a bad parameter, a load
/// out of range or not finite): the typed error says which field. The tube
/// keeps its previous body (or gets none) and its loads are cleared.
#[derive(Message, Clone, Debug, PartialEq)]
pub struct TubeRejected {
    /// The tube.
    pub entity: Entity,
    /// What was wrong, naming the field.
    pub error: tube_spline::TubeError,
}
