//! `A = L D Lᵀ` of a symmetric *block-tridiagonal* matrix with square
//! blocks of a size `B` known at compile time.
//!
//! The rods' matrices couple each node's rows (`B` of them: 9 for the
//! shear-rigid rod, 18 for the Cosserat rod) to the neighbouring nodes'
//! only. Stored as a band of half-bandwidth `2B − 1`, the band factorisation
//! also sweeps the triangle of each row that reaches two nodes back, which
//! stays zero, in loops of 1 to `2B − 1` entries. By blocks, row `k` of
//! blocks needs only its neighbour's factors:
//!
//! - `X = A(k, k−1) L(k−1)⁻ᵀ` (so `L(k, k−1) = X D(k−1)⁻¹`), a triangular
//!   solve with the previous diagonal block;
//! - `S = A(k, k) − X L(k, k−1)ᵀ`, the Schur complement's block;
//! - `S = L(k) D(k) L(k)ᵀ`, a dense factorisation of `B × B`.
//!
//! `L` and `D` are those of the banded factorisation ([`super::BandedLdlt`],
//! no pivoting, so they are unique): the same factors up to rounding, in
//! fixed-size loops the compiler unrolls (`B` known), as `B`-wide
//! multiply-adds along rows (the Schur update and the dense block work on
//! both triangles: more flops than the band's, but independent ones that
//! vectorise). `cargo bench -p tube_bench --bench factor`: 2.1–3.5× the
//! band factorisation's speed at `B = 9`, 1.8–2.3× at 18.
//!
//! - [`BlockLdlt::refactor`]: factor a [`SymBand`](super::SymBand) in the
//!   storage held (no allocation when its order is unchanged);
//! - [`BlockLdlt::solve_in_place`]: one right-hand side.

mod factor;
mod solve;

/// The factors of a block-tridiagonal `A = L D Lᵀ` with blocks of `B` rows.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockLdlt<const B: usize> {
    /// `L(k, k−1)ᵀ` for each row of blocks `k ≥ 1` (entry 0 unused, zero):
    /// `sub_t[k][c][r] = L(k, k−1)(r, c)`, so the factorisation's updates
    /// run along contiguous rows.
    sub_t: Vec<[[f64; B]; B]>,
    /// The unit lower triangle of `L(k, k)` (entries on and above the
    /// diagonal are not read).
    diag: Vec<[[f64; B]; B]>,
    /// The pivots `D` of each block.
    d: Vec<[f64; B]>,
    /// `1 / D`, so the substitutions multiply.
    dinv: Vec<[f64; B]>,
}

impl<const B: usize> Default for BlockLdlt<B> {
    fn default() -> Self {
        Self {
            sub_t: Vec::new(),
            diag: Vec::new(),
            d: Vec::new(),
            dinv: Vec::new(),
        }
    }
}

impl<const B: usize> BlockLdlt<B> {
    /// Order of the factored matrix (`B` times its blocks).
    pub fn order(&self) -> usize {
        B * self.d.len()
    }

    /// `L[i][j]` (1 on the diagonal, 0 above it and outside the blocks).
    pub fn l(&self, i: usize, j: usize) -> f64 {
        let ((bi, ri), (bj, rj)) = ((i / B, i % B), (j / B, j % B));
        if i == j {
            1.0
        } else if j > i || bi > bj + 1 {
            0.0
        } else if bi == bj {
            self.diag[bi][ri][rj]
        } else {
            self.sub_t[bi][rj][ri]
        }
    }

    /// The pivots `D`, row by row.
    pub fn pivots(&self) -> impl Iterator<Item = f64> + '_ {
        self.d.iter().flatten().copied()
    }
}

#[cfg(test)]
mod tests;
