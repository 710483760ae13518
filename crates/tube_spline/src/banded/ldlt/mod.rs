//! `A = L D Lᵀ` of a symmetric banded matrix: factor once ([`BandedLdlt::factor`]),
//! solve many times ([`BandedLdlt::solve_lanes`]). `L` is unit lower triangular with the band of
//! `A`; no pivoting, so `A` must be SPD, and a pivot that is not positive is
//! reported as [`TubeError::NotPositiveDefinite`](crate::TubeError).

mod factor;
mod rows;
mod solve;

pub use rows::SweepRows;

/// The factors of `A = L D Lᵀ`, band storage nearest-diagonal first.
#[derive(Clone, Debug, PartialEq)]
pub struct BandedLdlt {
    n: usize,
    kd: usize,
    /// `l[i * kd + (m - 1)] = L[i][i - m]` for `m = 1..=kd` (zero where `i < m`).
    l: Vec<f64>,
    /// The pivots `D[i]`.
    d: Vec<f64>,
    /// `1 / D[i]`, so the back substitution multiplies.
    dinv: Vec<f64>,
    /// One row of `L D` under construction (refactorisation scratch).
    scratch: Vec<f64>,
}

impl BandedLdlt {
    /// Order of the factored matrix.
    pub fn order(&self) -> usize {
        self.n
    }

    /// Half-bandwidth of `L`.
    pub fn half_bandwidth(&self) -> usize {
        self.kd
    }

    /// `L[i][j]` (1 on the diagonal, 0 outside the band or above it).
    pub fn l(&self, i: usize, j: usize) -> f64 {
        if i == j {
            1.0
        } else if j > i || i - j > self.kd {
            0.0
        } else {
            self.l[i * self.kd + (i - j - 1)]
        }
    }

    /// The pivots `D`.
    pub fn pivots(&self) -> &[f64] {
        &self.d
    }

    /// `L`'s sub-diagonals by rows (`kd` per row, nearest first).
    pub fn sub_diagonals(&self) -> &[f64] {
        &self.l
    }

    /// `1 / D` per row.
    pub fn inverse_pivots(&self) -> &[f64] {
        &self.dinv
    }

    /// Bytes held by the factors.
    pub fn heap_bytes(&self) -> usize {
        (self.l.capacity() + self.d.capacity() + self.dinv.capacity()) * std::mem::size_of::<f64>()
    }
}

#[cfg(test)]
mod tests;
