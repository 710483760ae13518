//! The rod's step, stage by stage (see the module docs of [`super`]):
//! what the residual balances ([`Mode`]) and the supports' held rows here;
//! `assemble` (residual and tangent), `solve` (factorisation and Newton),
//! `integrate` (the dynamic step) and `statics` beside it.

use super::RodTube;
use crate::Field;
use crate::params::SupportKind;
use nalgebra::Vector3;

/// What the residual balances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Mode {
    /// The midpoint step, `c_m = 2/dt² + α/dt`.
    Dynamic {
        /// `2/dt² + α/dt`: the tube's own mass, inertia and damping.
        cm: f64,
        /// `2/dt²`: the lumped bodies' mass, inertia only (the tube's
        /// material does not damp what it carries).
        cl: f64,
    },
    /// Statics under `lambda ×` the loads.
    Static { lambda: f64 },
}

/// Flat index of scalar DOF: vector row `r`, component `c`.
#[inline]
pub(super) fn flat(row: usize, c: usize) -> usize {
    3 * row + c
}

/// How many axis rows (value, `h p'`, `h² p''`) a support holding position holds.
pub(super) fn held_orders(kind: SupportKind) -> usize {
    match kind {
        SupportKind::PaperClamp => 3,
        SupportKind::Fixed => 1,
    }
}

impl RodTube {
    /// Visit the held scalar rows (flat indices).
    ///
    /// The Kirchhoff rod's director is its axis' tangent: holding rotation
    /// holds `h p'` (and for a `PaperClamp` `h² p''`), the rows a held
    /// position already holds for a `PaperClamp` (never visited twice).
    pub(super) fn for_held(&self, mut held: impl FnMut(usize)) {
        let lay = self.lay;
        for s in &self.supports {
            let j = s.node;
            let position = s.holds.holds(Field::Position);
            let orders = held_orders(s.kind);
            if position {
                for k in 0..orders {
                    (0..3).for_each(|c| held(flat(lay.axis(j, k), c)));
                }
            }
            if s.holds.holds(Field::Rotation) {
                if lay.kirchhoff {
                    let first = if position { orders.max(1) } else { 1 };
                    for k in first..orders.max(2) {
                        (0..3).for_each(|c| held(flat(lay.axis(j, k), c)));
                    }
                } else {
                    for k in 0..orders {
                        (0..3).for_each(|c| held(flat(lay.director(j, k), c)));
                    }
                }
            }
        }
    }

    /// Put the held rows of `x` at their targets (the clamp's director is
    /// its frame's third axis, of unit length).
    pub(super) fn apply_targets(&mut self) {
        let lay = self.lay;
        for s in &self.supports {
            let j = s.node;
            if s.holds.holds(Field::Position) {
                let orders = held_orders(s.kind);
                for k in 0..orders {
                    self.x[lay.axis(j, k)] = s.target[k].into();
                }
            }
            if s.holds.holds(Field::Rotation) {
                let d = s.frame * Vector3::z();
                if lay.kirchhoff {
                    // `h p'` along the clamp's axis, unstretched (as the
                    // Euler-Bernoulli beam's clamp holds the slope);
                    // `h² p'' = h (h n')`.
                    self.x[lay.axis(j, 1)] = (d * self.h).into();
                    if held_orders(s.kind) == 3 {
                        self.x[lay.axis(j, 2)] = (s.director[0] * self.h).into();
                    }
                    continue;
                }
                self.x[lay.director(j, 0)] = d.into();
                if held_orders(s.kind) == 3 {
                    self.x[lay.director(j, 1)] = s.director[0].into();
                    self.x[lay.director(j, 2)] = s.director[1].into();
                }
            }
        }
    }
}
