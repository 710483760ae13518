//! Symmetric banded matrices and their `L D Lᵀ` factorisation.
//!
//! Every matrix of the oriented-spline model is a scalar band of half-bandwidth
//! 5 (three DOFs per node, two nodes per element). Storage is by rows of the
//! lower band, nearest-diagonal first: entry `m` of row `i` is `A[i][i - m]`.
//! That order is what the substitution sweeps read, so they stream through
//! memory.
//!
//! - [`SymBand`]: the matrix (assembly target, matrix-vector products);
//! - [`ldlt::BandedLdlt`]: factor once, then solve many right-hand sides,
//!   several at a time when they are interleaved (`[f64; W]` per row);
//! - [`block::BlockLdlt`]: the same factors of a block-tridiagonal band
//!   (the rods': one block per node), refactored every step, by fixed-size
//!   blocks.

pub mod block;
pub mod full;
pub mod ldlt;

pub use block::BlockLdlt;
pub use full::FullBand;
pub use ldlt::{BandedLdlt, SweepRows};

/// A symmetric matrix of order `n` and half-bandwidth `kd`, lower band by rows.
#[derive(Clone, Debug, PartialEq)]
pub struct SymBand {
    n: usize,
    kd: usize,
    /// `data[i * (kd + 1) + m] = A[i][i - m]`; entries with `i < m` are zero.
    data: Vec<f64>,
}

impl SymBand {
    /// The zero matrix.
    pub fn zeros(n: usize, kd: usize) -> Self {
        Self {
            n,
            kd,
            data: vec![0.0; n * (kd + 1)],
        }
    }

    /// Order of the matrix.
    pub fn order(&self) -> usize {
        self.n
    }

    /// Half-bandwidth.
    pub fn half_bandwidth(&self) -> usize {
        self.kd
    }

    /// `A[i][j]` (zero outside the band).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        let m = i - j;
        if m > self.kd || i >= self.n {
            0.0
        } else {
            self.data[i * (self.kd + 1) + m]
        }
    }

    /// Add `value` to `A[i][j]` (and so to `A[j][i]`). `|i - j|` must be within the band.
    pub fn add(&mut self, i: usize, j: usize, value: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        let m = i - j;
        debug_assert!(m <= self.kd && i < self.n);
        self.data[i * (self.kd + 1) + m] += value;
    }

    /// Overwrite `A[i][j]` (and `A[j][i]`).
    pub fn set(&mut self, i: usize, j: usize, value: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        let m = i - j;
        debug_assert!(m <= self.kd && i < self.n);
        self.data[i * (self.kd + 1) + m] = value;
    }

    /// Row `i` of the lower band, nearest-diagonal first.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * (self.kd + 1)..(i + 1) * (self.kd + 1)]
    }

    /// Copy `other` (same order and bandwidth) into `self`, allocation-free.
    pub fn copy_from(&mut self, other: &SymBand) {
        debug_assert_eq!((self.n, self.kd), (other.n, other.kd));
        self.data.copy_from_slice(&other.data);
    }

    /// `self += scale · other` (same order and bandwidth), allocation-free.
    pub fn add_scaled(&mut self, other: &SymBand, scale: f64) {
        debug_assert_eq!((self.n, self.kd), (other.n, other.kd));
        for (a, b) in self.data.iter_mut().zip(&other.data) {
            *a += scale * b;
        }
    }

    /// Add the lower triangle of the square block `local` at rows and
    /// columns `base..base + N` (`N ≤ kd + 1`).
    pub fn add_lower_square<const N: usize>(&mut self, base: usize, local: &[[f64; N]; N]) {
        debug_assert!(N <= self.kd + 1 && base + N <= self.n);
        let w = self.kd + 1;
        for (i, li) in local.iter().enumerate() {
            let row = &mut self.data[(base + i) * w..(base + i) * w + i + 1];
            for (j, v) in li.iter().enumerate().take(i + 1) {
                row[i - j] += v;
            }
        }
    }

    /// `self *= scale`.
    pub fn scale(&mut self, scale: f64) {
        self.data.iter_mut().for_each(|v| *v *= scale);
    }

    /// Set every entry to zero, keeping the storage.
    pub fn fill_zero(&mut self) {
        self.data.iter_mut().for_each(|v| *v = 0.0);
    }

    /// `xᵀ A x` without allocation.
    pub fn quadratic(&self, x: &[f64]) -> f64 {
        let mut sum = 0.0;
        for i in 0..self.n {
            let row = self.row(i);
            let mut acc = row[0] * x[i];
            for m in 1..=self.kd.min(i) {
                acc += 2.0 * row[m] * x[i - m];
            }
            sum += x[i] * acc;
        }
        sum
    }

    /// Replace row and column `i` by those of the identity: the way a held DOF
    /// leaves the system while keeping its band layout.
    pub fn hold(&mut self, i: usize) {
        for m in 0..=self.kd {
            if m <= i {
                self.data[i * (self.kd + 1) + m] = 0.0;
            }
            if i + m < self.n && m > 0 {
                self.data[(i + m) * (self.kd + 1) + m] = 0.0;
            }
        }
        self.data[i * (self.kd + 1)] = 1.0;
    }

    /// `(A x)[i]`, one row of the product.
    pub fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let (n, kd, w) = (self.n, self.kd, self.kd + 1);
        let mut sum = self.data[i * w] * x[i];
        for m in 1..=kd.min(i) {
            sum += self.data[i * w + m] * x[i - m];
        }
        for m in 1..=kd.min(n - 1 - i) {
            sum += self.data[(i + m) * w + m] * x[i + m];
        }
        sum
    }

    /// `y = A x` for one right-hand side.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        self.mul_lanes::<1>(as_lanes(x), as_lanes_mut(y));
    }

    /// `y = A x` for `W` interleaved right-hand sides.
    pub fn mul_lanes<const W: usize>(&self, x: &[[f64; W]], y: &mut [[f64; W]]) {
        let (n, kd) = (self.n, self.kd);
        for v in y.iter_mut() {
            *v = [0.0; W];
        }
        for i in 0..n {
            let row = self.row(i);
            for l in 0..W {
                y[i][l] += row[0] * x[i][l];
            }
            for m in 1..=kd.min(i) {
                let a = row[m];
                let j = i - m;
                for l in 0..W {
                    y[i][l] += a * x[j][l];
                    y[j][l] += a * x[i][l];
                }
            }
        }
    }

    /// The dense matrix (tests and small baselines).
    pub fn to_dense(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(self.n, self.n, |i, j| self.get(i, j))
    }
}

/// `Σ_k a[k] x[k]` per lane, with four independent accumulators (so the
/// sum vectorises; the order of the additions is fixed, so the result is
/// deterministic).
#[inline(always)]
pub(crate) fn dot_lanes<const W: usize>(a: &[f64], x: &[[f64; W]]) -> [f64; W] {
    debug_assert!(x.len() >= a.len());
    let mut acc = [[0.0; W]; 4];
    let (a4, ar) = a.as_chunks::<4>();
    let (x4, xr) = x[..a.len()].as_chunks::<4>();
    for (a, x) in a4.iter().zip(x4) {
        for u in 0..4 {
            for l in 0..W {
                acc[u][l] += a[u] * x[u][l];
            }
        }
    }
    for (a, x) in ar.iter().zip(xr) {
        for l in 0..W {
            acc[0][l] += a * x[l];
        }
    }
    let mut out = [0.0; W];
    for l in 0..W {
        out[l] = (acc[0][l] + acc[1][l]) + (acc[2][l] + acc[3][l]);
    }
    out
}

/// View a scalar slice as one-lane rows.
pub(crate) fn as_lanes(x: &[f64]) -> &[[f64; 1]] {
    x.as_chunks::<1>().0
}

/// View a mutable scalar slice as one-lane rows.
pub(crate) fn as_lanes_mut(x: &mut [f64]) -> &mut [[f64; 1]] {
    x.as_chunks_mut::<1>().0
}
