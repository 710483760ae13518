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

    /// How many pivots are negative: the factored matrix' negative
    /// eigenvalues (Sylvester's law of inertia).
    pub fn negative_pivots(&self) -> usize {
        match self {
            Self::Kirchhoff(f) => f.pivots().filter(|d| *d < 0.0).count(),
            Self::Cosserat(f) => f.pivots().filter(|d| *d < 0.0).count(),
        }
    }

    /// Into `v`, a direction of negative curvature if a pivot is negative:
    /// `Lᵀ v = e_k` for the first negative pivot `d_k`, so that
    /// `vᵀ A v = d_k < 0`. `false` (and `v` untouched) if none is.
    pub fn negative_direction(&self, v: &mut [f64]) -> bool {
        match self {
            Self::Kirchhoff(f) => back_substitute(f, v),
            Self::Cosserat(f) => back_substitute(f, v),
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

/// [`RodFactor::negative_direction`] for blocks of `B` rows.
fn back_substitute<const B: usize>(f: &BlockLdlt<B>, v: &mut [f64]) -> bool {
    let Some(k) = f.pivots().position(|d| d < 0.0) else {
        return false;
    };
    let n = f.order();
    v.fill(0.0);
    v[k] = 1.0;
    // `L` is unit lower triangular with entries at most one block below
    // the diagonal's block: rows `i` above `k` take `v_i -= L(j, i) v_j`.
    for i in (0..k).rev() {
        let reach = (B * (i / B + 2)).min(n);
        let sum: f64 = (i + 1..reach).map(|j| f.l(j, i) * v[j]).sum();
        v[i] = -sum;
    }
    true
}
