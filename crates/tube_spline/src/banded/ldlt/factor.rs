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
}
