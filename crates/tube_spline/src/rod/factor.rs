//! The rod's step factorisation: block-tridiagonal `L D Lᵀ` with one block
//! per node (its 9 or 18 scalar rows), the shape each rod's tangent has.

use crate::banded::{BlockLdlt, SymBand};
use crate::error::Result;

/// [`BlockLdlt`] of the node size of the rod's layout.
#[derive(Clone, Debug)]
pub(super) enum RodFactor {
    /// Shear-rigid rod: `p`, `h p'`, `h² p''` a node.
    Kirchhoff(BlockLdlt<9>),
    /// Cosserat rod: the axis' rows and the director's.
    Cosserat(BlockLdlt<18>),
}

impl RodFactor {
    /// Empty factors for the layout (`kirchhoff`: 9 rows a node, else 18).
    pub fn new(kirchhoff: bool) -> Self {
        if kirchhoff {
            Self::Kirchhoff(BlockLdlt::default())
        } else {
            Self::Cosserat(BlockLdlt::default())
        }
    }

    /// Factor `a` in the storage held; see [`BlockLdlt::refactor`].
    pub fn refactor(&mut self, a: &SymBand, name: &'static str, indefinite: bool) -> Result<()> {
        match self {
            Self::Kirchhoff(f) => f.refactor(a, name, indefinite),
            Self::Cosserat(f) => f.refactor(a, name, indefinite),
        }
    }

    /// `b ← A⁻¹ b`.
    pub fn solve_in_place(&self, b: &mut [f64]) {
        match self {
            Self::Kirchhoff(f) => f.solve_in_place(b),
            Self::Cosserat(f) => f.solve_in_place(b),
        }
    }
}
