//! The twist's statics when no support holds it (a rope between ball
//! joints, a cable hanging from a hook): its stiffness is singular on the
//! rigid spin of the whole rod, so the static twist is determined up to a
//! constant, and exists only if the twisting loads balance.

use super::RodTube;
use crate::Field;
use crate::error::{Result, TubeError};

impl RodTube {
    /// Static equilibrium of the twist (after the axis'): held rows at
    /// their targets; with none held, the rigid spin is fixed by keeping the
    /// twist at `s = 0` where it is (the one solution of the family that
    /// leaves the base section as it was), provided the twisting loads sum
    /// to zero (else no equilibrium: [`TubeError::Unconstrained`]).
    pub(super) fn solve_static_twist(&mut self) -> Result<()> {
        if !self.twist.held.is_empty() {
            return self.twist.solve_static("K_twist");
        }
        // The rigid spin is 1 on every value row and 0 on the derivative rows.
        let values = self.twist.load.iter().step_by(3).map(|r| r[0]);
        let (total, size) = values.fold((0.0, 0.0), |(t, a), v: f64| (t + v, a + v.abs()));
        if total.abs() > 1e-9 * size {
            return Err(TubeError::Unconstrained {
                field: Field::Rotation,
            });
        }
        self.twist.held = vec![(0, self.twist.x[0])];
        let solved = self.twist.solve_static("K_twist");
        self.twist.held.clear();
        solved
    }
}
