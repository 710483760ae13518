//! The banded `L D Lᵀ` factorisation: `O(n kd²)` flops, no fill outside the band.

use super::BandedLdlt;
use crate::banded::SymBand;
use crate::error::{Result, TubeError};

/// A pivot below this fraction of its diagonal entry means the factorisation
/// has lost all accuracy (the matrix is singular to working precision).
const PIVOT_RELATIVE_FLOOR: f64 = 1e-14;

impl BandedLdlt {
    /// Factor `a`. `name` labels the matrix in the error if it is not SPD.
    pub fn factor(a: &SymBand, name: &'static str) -> Result<Self> {
        let (n, kd) = (a.order(), a.half_bandwidth());
        let mut f = Self {
            n,
            kd,
            l: vec![0.0; n * kd],
            d: vec![0.0; n],
            dinv: vec![0.0; n],
            scratch: Vec::new(),
        };
        f.refactor(a, name)?;
        Ok(f)
    }

    /// Factor `a` into the storage already held (no allocation when the order
    /// and bandwidth are unchanged).
    pub fn refactor(&mut self, a: &SymBand, name: &'static str) -> Result<()> {
        let (n, kd) = (a.order(), a.half_bandwidth());
        self.n = n;
        self.kd = kd;
        self.l.clear();
        self.l.resize(n * kd, 0.0);
        self.d.resize(n, 0.0);
        self.dinv.resize(n, 0.0);
        // u[j - lo] = L[i][j] D[j] for the row being built (kept storage:
        // a refactorisation of the same shape allocates nothing).
        let mut u = std::mem::take(&mut self.scratch);
        u.clear();
        u.resize(kd, 0.0);
        for i in 0..n {
            let lo = i.saturating_sub(kd);
            let row = a.row(i);
            for j in lo..i {
                let mut s = row[i - j];
                for k in lo..j {
                    s -= u[k - lo] * self.l[j * kd + (j - k - 1)];
                }
                u[j - lo] = s;
                self.l[i * kd + (i - j - 1)] = s * self.dinv[j];
            }
            let mut di = row[0];
            for j in lo..i {
                di -= u[j - lo] * self.l[i * kd + (i - j - 1)];
            }
            if !(di.is_finite() && di > PIVOT_RELATIVE_FLOOR * row[0].abs()) {
                self.scratch = u;
                return Err(TubeError::NotPositiveDefinite {
                    matrix: name,
                    row: i,
                    pivot: di,
                });
            }
            self.d[i] = di;
            self.dinv[i] = 1.0 / di;
        }
        self.scratch = u;
        Ok(())
    }

    /// [`BandedLdlt::refactor`] right-looking: for each column `j`, the
    /// pivot, the column of `L` and the rank-one update of the trailing
    /// `kd × kd` triangle, done row by row as contiguous, independent
    /// multiply-adds on a working copy of the band (kept storage: no
    /// allocation when the shape is unchanged). The same factors up to
    /// rounding, in another order of operations; 1.45× faster at
    /// half-bandwidth 35 (n = 162: 39 against 57 µs here), for the models
    /// that refactor every step.
    pub fn refactor_right_looking(&mut self, a: &SymBand, name: &'static str) -> Result<()> {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // The rank-one updates are contiguous multiply-adds: four lanes
            // and fused multiply-adds where the CPU has them.
            #[target_feature(enable = "avx2,fma")]
            fn avx2_fma(f: &mut BandedLdlt, a: &SymBand, name: &'static str) -> Result<()> {
                f.right_looking(a, name, false)
            }
            // SAFETY: the features were detected just above.
            return unsafe { avx2_fma(self, a, name) };
        }
        self.right_looking(a, name, false)
    }

    /// [`BandedLdlt::refactor_right_looking`] for a symmetric matrix that
    /// need not be positive definite: negative pivots are kept (no
    /// pivoting), only pivots within round-off of zero fail
    /// ([`TubeError::NotPositiveDefinite`], the error of a singular
    /// matrix). For Newton steps towards a saddle; not for the time step's
    /// matrices, which are positive definite.
    pub fn refactor_indefinite(&mut self, a: &SymBand, name: &'static str) -> Result<()> {
        self.right_looking(a, name, true)
    }

    #[inline(always)]
    fn right_looking(&mut self, a: &SymBand, name: &'static str, indefinite: bool) -> Result<()> {
        let (n, kd) = (a.order(), a.half_bandwidth());
        let w = kd + 1;
        self.n = n;
        self.kd = kd;
        self.l.clear();
        self.l.resize(n * kd, 0.0);
        self.d.resize(n, 0.0);
        self.dinv.resize(n, 0.0);
        // Working band (rows nearest-diagonal first, as `SymBand`), then
        // the current column `A[j+1..=j+kd][j]` reversed: `col[kd - 1 - t]`
        // is row `j + 1 + t`.
        let mut scratch = std::mem::take(&mut self.scratch);
        scratch.clear();
        scratch.resize(n * w + kd, 0.0);
        let (band, col) = scratch.split_at_mut(n * w);
        for i in 0..n {
            band[i * w..(i + 1) * w].copy_from_slice(a.row(i));
        }
        for j in 0..n {
            let dj = band[j * w];
            let size = if indefinite { dj.abs() } else { dj };
            if !(dj.is_finite() && size > PIVOT_RELATIVE_FLOOR * a.row(j)[0].abs()) {
                self.scratch = scratch;
                return Err(TubeError::NotPositiveDefinite {
                    matrix: name,
                    row: j,
                    pivot: dj,
                });
            }
            self.d[j] = dj;
            let inv = 1.0 / dj;
            self.dinv[j] = inv;
            let hi = (j + kd).min(n - 1);
            for i in j + 1..=hi {
                let aij = band[i * w + (i - j)];
                col[kd - (i - j)] = aij;
                self.l[i * kd + (i - j - 1)] = aij * inv;
            }
            // A[i][k] -= L[i][j] (L[k][j] D[j]) for j < k ≤ i ≤ j + kd: row
            // i's entries k = i, i-1, …, j+1 sit at m = 0, 1, …, i-j-1, and
            // `col[kd - (i - j) + m]` holds A[k][j] for k = i - m.
            for i in j + 1..=hi {
                let lij = self.l[i * kd + (i - j - 1)];
                let cnt = i - j;
                let off = kd - cnt;
                let row = &mut band[i * w..i * w + cnt];
                for (r, c) in row.iter_mut().zip(&col[off..off + cnt]) {
                    *r -= lij * c;
                }
            }
        }
        self.scratch = scratch;
        Ok(())
    }
}
