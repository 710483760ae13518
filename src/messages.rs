//! Messages the plugin writes, and the memory that writes each rejection
//! once per cause.

use bevy::prelude::*;
use tube_spline::TubeError;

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

/// A `Tube` or something on its entity (its loads, insertion, attachments,
/// collision settings, its `GlobalTransform`) could not be used: the typed
/// error says which field. The tube keeps its previous body (or gets none)
/// and what was refused does not act (loads are cleared, a feed or an
/// attachment holds where it was, a tube with no usable placement pauses).
///
/// Written (and logged) once per cause: a cause that stays (a despawned
/// attachment target) is not told again every fixed step; it is told again
/// once it has cleared and comes back, or when another one replaces it.
#[derive(Message, Clone, Debug, PartialEq)]
pub struct TubeRejected {
    /// The tube.
    pub entity: Entity,
    /// The other entity the rejection is about, if any: an attachment's
    /// target.
    pub target: Option<Entity>,
    /// What was wrong, naming the field.
    pub error: TubeError,
}

impl std::fmt::Display for TubeRejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "tube {}: {}", self.entity, self.error)?;
        if let Some(target) = self.target {
            write!(f, " (target {target})")?;
        }
        Ok(())
    }
}

/// Which check refused something: each remembers its last reported cause.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Check {
    /// Building the body from the `Tube`.
    Build,
    /// Following `Time<Fixed>`'s timestep.
    Timestep,
    /// The entity's `GlobalTransform`.
    Placement,
    /// `TubeLoads` and gravity.
    Loads,
    /// `TubeInsertion`.
    Insertion,
    /// `TubeAttachments` (driven nodes).
    Attachments,
    /// `TubeAttachments` held by joints (between nodes, tube to tube).
    Joints,
    /// Carried rapier bodies: lumping.
    #[cfg(feature = "rapier")]
    Carried,
    /// Carried rapier bodies: their loads.
    #[cfg(feature = "rapier")]
    CarriedLoads,
    /// `TubeFloatingFrame`'s inertial loads.
    Inertial,
    /// `TubeCollision`'s settings.
    #[cfg(feature = "collision")]
    Collision,
    /// `TubeCollision::inside`.
    #[cfg(feature = "collision")]
    Lumen,
    /// The contact solve.
    #[cfg(feature = "collision")]
    Contacts,
}

impl Check {
    /// The check refuses values the plugin derived (from rapier, the
    /// frame's motion, the contacts found), which change every step even
    /// when their cause does not; the others refuse what the user wrote.
    fn derived(self) -> bool {
        match self {
            #[cfg(feature = "rapier")]
            Check::Carried | Check::CarriedLoads => true,
            #[cfg(feature = "collision")]
            Check::Contacts => true,
            Check::Inertial => true,
            _ => false,
        }
    }
}

/// What makes two rejections "the same cause": the error's kind, the field
/// (or matrix, or buffer) it names, the node and the other entity; for what
/// the user wrote, also the value (a new bad value is told). Not the values
/// the plugin derived: a contact solve refused step after step for the
/// same reason names a new depth each time.
#[derive(Clone, Debug, PartialEq)]
struct Cause {
    kind: std::mem::Discriminant<TubeError>,
    name: Option<&'static str>,
    node: Option<usize>,
    target: Option<Entity>,
    /// The whole message (compared as text: a NaN value is the same NaN).
    detail: Option<String>,
}

impl Cause {
    fn of(check: Check, error: &TubeError, target: Option<Entity>) -> Self {
        use TubeError as E;
        let (name, node) = match error {
            E::InvalidParameter { field, .. } | E::NonFinite { field } => (Some(*field), None),
            E::NotPositiveDefinite { matrix, .. } | E::IllConditioned { matrix, .. } => {
                (Some(*matrix), None)
            }
            E::LengthMismatch { name, .. } => (Some(*name), None),
            E::Unsupported { what, .. } => (Some(*what), None),
            E::UnsupportedRestShape { model, .. } => (Some(*model), None),
            E::NotConverged { solve, .. } => (Some(*solve), None),
            E::NodeOutOfRange { node, .. }
            | E::DuplicateSupport { node }
            | E::DofNotHeld { node, .. }
            | E::NodeNotHeld { node, .. } => (None, Some(*node)),
            _ => (None, None),
        };
        Self {
            kind: std::mem::discriminant(error),
            name,
            node,
            target,
            detail: (!check.derived()).then(|| error.to_string()),
        }
    }
}

/// Per tube: the cause each check last reported (required by
/// [`Tube`](crate::Tube)).
#[derive(Component, Default, Debug)]
pub(crate) struct TubeReports {
    last: Vec<(Check, Cause)>,
}

impl TubeReports {
    /// Report `error` found by `check` (log it and write a [`TubeRejected`])
    /// unless it is the cause `check` reported last. Returns whether it was
    /// reported.
    pub(crate) fn reject(
        &mut self,
        writer: &mut MessageWriter<TubeRejected>,
        entity: Entity,
        check: Check,
        target: Option<Entity>,
        error: TubeError,
    ) -> bool {
        let cause = Cause::of(check, &error, target);
        match self.last.iter_mut().find(|(c, _)| *c == check) {
            Some((_, last)) if *last == cause => return false,
            Some((_, last)) => *last = cause,
            None => self.last.push((check, cause)),
        }
        match target {
            Some(target) => {
                tracing::error!(%entity, %target, %error, check = ?check, "bevy_tube: rejected")
            }
            None => tracing::error!(%entity, %error, check = ?check, "bevy_tube: rejected"),
        }
        writer.write(TubeRejected {
            entity,
            target,
            error,
        });
        true
    }

    /// `check` passed: its next failure is reported, whatever it is.
    pub(crate) fn clear(&mut self, check: Check) {
        if !self.last.is_empty() {
            self.last.retain(|(c, _)| *c != check);
        }
    }
}
