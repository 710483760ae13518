//! The block factorisation: per row of blocks a triangular solve, a Schur
//! update and a dense `B × B` factorisation, in fixed-size arrays and as
//! `B`-wide multiply-adds (rows of independent updates, not chains of
//! dependent sums), so they vectorise.

use super::BlockLdlt;
use crate::banded::SymBand;
use crate::error::{Result, TubeError};

/// A pivot below this fraction of its diagonal entry means the factorisation
/// has lost all accuracy (the banded factorisation's floor).
const PIVOT_RELATIVE_FLOOR: f64 = 1e-14;

impl<const B: usize> BlockLdlt<B> {
    /// Factor `a`, whose order must be a multiple of `B` and whose entries
    /// more than one block off the diagonal must be zero (they are not
    /// read: a band of half-bandwidth `2B − 1` holds them but the rods'
    /// matrices never fill them). `indefinite` keeps negative pivots (only
    /// pivots within round-off of zero fail), for Newton steps towards a
    /// saddle. `name` labels the matrix in the error. No allocation when
    /// the order is unchanged.
    ///
    /// Errors: [`TubeError::LengthMismatch`] when the order is not a
    /// multiple of `B` or the band is narrower than `2B − 1`;
    /// [`TubeError::NotPositiveDefinite`] at the first pivot that fails.
    pub fn refactor(&mut self, a: &SymBand, name: &'static str, indefinite: bool) -> Result<()> {
        let (n, kd) = (a.order(), a.half_bandwidth());
        if n % B != 0 || (n > B && kd < 2 * B - 1) {
            return Err(TubeError::LengthMismatch {
                name,
                got: n,
                expected: B * n.div_ceil(B).max(1),
            });
        }
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            #[target_feature(enable = "avx2,fma")]
            fn avx2_fma<const B: usize>(
                f: &mut BlockLdlt<B>,
                a: &SymBand,
                indefinite: bool,
            ) -> std::result::Result<(), (usize, f64)> {
                f.factor_blocks(a, indefinite)
            }
            // SAFETY: the features were detected just above.
            return unsafe { avx2_fma(self, a, indefinite) }.map_err(|(row, pivot)| {
                TubeError::NotPositiveDefinite {
                    matrix: name,
                    row,
                    pivot,
                }
            });
        }
        self.factor_blocks(a, indefinite)
            .map_err(|(row, pivot)| TubeError::NotPositiveDefinite {
                matrix: name,
                row,
                pivot,
            })
    }

    /// On failure the row and its pivot.
    #[inline(always)]
    fn factor_blocks(
        &mut self,
        a: &SymBand,
        indefinite: bool,
    ) -> std::result::Result<(), (usize, f64)> {
        let blocks = a.order() / B;
        self.sub_t.resize(blocks, [[0.0; B]; B]);
        self.diag.resize(blocks, [[0.0; B]; B]);
        self.d.resize(blocks, [0.0; B]);
        self.dinv.resize(blocks, [0.0; B]);
        for k in 0..blocks {
            let mut s = read_diagonal_block::<B>(a, k);
            let diagonal: [f64; B] = std::array::from_fn(|r| s[r][r]);
            if k > 0 {
                let x_t = self.couple(a, k);
                // S(r, ·) -= Σ_j X(r, j) L(k, k−1)(·, j).
                let l_t = &self.sub_t[k];
                for (r, sr) in s.iter_mut().enumerate() {
                    for (xj, lj) in x_t.iter().zip(l_t) {
                        axpy(sr, -xj[r], lj);
                    }
                }
            }
            self.factor_diagonal(k, s, &diagonal, indefinite)
                .map_err(|(row, pivot)| (B * k + row, pivot))?;
        }
        Ok(())
    }

    /// `L(k, k−1)` from `A(k, k−1)`; returns `Xᵀ`, `X = L(k, k−1) D(k−1)`.
    #[inline(always)]
    fn couple(&mut self, a: &SymBand, k: usize) -> [[f64; B]; B] {
        // Column j of X: A(·, j) − Σ_{t<j} L(k−1)(j, t) X(·, t).
        let mut x_t = read_sub_block_transposed::<B>(a, k);
        let lp = &self.diag[k - 1];
        let dinv = &self.dinv[k - 1];
        let out = &mut self.sub_t[k];
        for j in 0..B {
            let (done, rest) = x_t.split_at_mut(j);
            let xj = &mut rest[0];
            for (t, xt) in done.iter().enumerate() {
                axpy(xj, -lp[j][t], xt);
            }
            for (o, x) in out[j].iter_mut().zip(xj.iter()) {
                *o = x * dinv[j];
            }
        }
        x_t
    }

    /// Dense `S = L D Lᵀ` of block `k`, right-looking on the full symmetric
    /// block; on failure the block's row and its pivot.
    #[inline(always)]
    fn factor_diagonal(
        &mut self,
        k: usize,
        mut s: [[f64; B]; B],
        diagonal: &[f64; B],
        indefinite: bool,
    ) -> std::result::Result<(), (usize, f64)> {
        let l = &mut self.diag[k];
        let (d, dinv) = (&mut self.d[k], &mut self.dinv[k]);
        for c in 0..B {
            let dc = s[c][c];
            let size = if indefinite { dc.abs() } else { dc };
            // Against the entry before any update, as the band's floor.
            if !(dc.is_finite() && size > PIVOT_RELATIVE_FLOOR * diagonal[c].abs()) {
                return Err((c, dc));
            }
            d[c] = dc;
            let inv = 1.0 / dc;
            dinv[c] = inv;
            let (head, tail) = s.split_at_mut(c + 1);
            let col = &head[c];
            for (r, sr) in tail.iter_mut().enumerate() {
                let lrc = sr[c] * inv;
                l[c + 1 + r][c] = lrc;
                axpy(sr, -lrc, col);
            }
        }
        Ok(())
    }
}

/// `y += alpha x`, all `B` entries (independent multiply-adds).
#[inline(always)]
pub(super) fn axpy<const B: usize>(y: &mut [f64; B], alpha: f64, x: &[f64; B]) {
    for (a, b) in y.iter_mut().zip(x) {
        *a += alpha * b;
    }
}

/// `Σ_{t<len} a[t] b[t]`.
#[inline(always)]
pub(super) fn dot<const B: usize>(a: &[f64; B], b: &[f64; B], len: usize) -> f64 {
    let mut s = 0.0;
    for t in 0..len {
        s += a[t] * b[t];
    }
    s
}

/// `A(k, k)`, both triangles from the lower band.
#[inline(always)]
fn read_diagonal_block<const B: usize>(a: &SymBand, k: usize) -> [[f64; B]; B] {
    let mut s = [[0.0; B]; B];
    for r in 0..B {
        let row = a.row(B * k + r);
        for c in 0..=r {
            s[r][c] = row[r - c];
            s[c][r] = row[r - c];
        }
    }
    s
}

/// `A(k, k−1)ᵀ`: entry `(c, r)` is row `B k + r`, column `B (k−1) + c`, at
/// `B + r − c` from the diagonal.
#[inline(always)]
fn read_sub_block_transposed<const B: usize>(a: &SymBand, k: usize) -> [[f64; B]; B] {
    let mut s = [[0.0; B]; B];
    for r in 0..B {
        let row = a.row(B * k + r);
        for (c, sc) in s.iter_mut().enumerate() {
            sc[r] = row[B + r - c];
        }
    }
    s
}
