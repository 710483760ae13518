//! A symmetric band stored as full rows (`A[i][i-kd..=i+kd]`), for
//! matrix-vector products that are one contiguous dot product per row
//! instead of the lower band's scatter into earlier rows.

use super::{SymBand, dot_lanes};

/// `c A` of a [`SymBand`] by full rows (see the module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FullBand {
    n: usize,
    kd: usize,
    /// `data[i (2kd+1) + (j - i + kd)] = c A[i][j]`, zero outside the matrix.
    data: Vec<f64>,
}

impl FullBand {
    /// `scale · a`, into the storage already held.
    pub fn assign(&mut self, a: &SymBand, scale: f64) {
        let (n, kd) = (a.order(), a.half_bandwidth());
        let w = 2 * kd + 1;
        self.n = n;
        self.kd = kd;
        self.data.clear();
        self.data.resize(n * w, 0.0);
        for i in 0..n {
            for q in 0..w {
                if i + q >= kd && i + q - kd < n {
                    self.data[i * w + q] = scale * a.get(i, i + q - kd);
                }
            }
        }
    }

    /// `scale · a`.
    pub fn new(a: &SymBand, scale: f64) -> Self {
        let mut f = Self::default();
        f.assign(a, scale);
        f
    }

    /// Row `i` of `c A` applied to `x`: `Σ_j c A[i][j] x[j]`.
    #[inline(always)]
    pub fn row_times<const W: usize>(&self, i: usize, x: &[[f64; W]]) -> [f64; W] {
        let (n, kd) = (self.n, self.kd);
        let w = 2 * kd + 1;
        let q0 = kd.saturating_sub(i);
        let q1 = w.min(n + kd - i);
        dot_lanes(&self.data[i * w + q0..i * w + q1], &x[i + q0 - kd..])
    }

    /// `y = c A x`.
    pub fn mul_lanes<const W: usize>(&self, x: &[[f64; W]], y: &mut [[f64; W]]) {
        for i in 0..self.n {
            y[i] = self.row_times(i, x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::banded::BandedLdlt;
    use crate::banded::ldlt::SweepRows;
    use crate::testing::SplitMix64;

    fn random_spd(n: usize, kd: usize, rng: &mut SplitMix64) -> SymBand {
        let mut a = SymBand::zeros(n, kd);
        for i in 0..n {
            for j in i.saturating_sub(kd)..i {
                a.set(i, j, rng.uniform(-1.0, 1.0));
            }
            a.set(i, i, 2.0 * kd as f64 + 1.0 + rng.uniform(0.0, 1.0));
        }
        a
    }

    #[test]
    fn full_rows_and_sweep_rows_agree_with_the_lower_band() {
        let mut rng = SplitMix64::new(7);
        for (n, kd) in [(1, 3), (5, 11), (40, 5), (200, 35), (37, 1)] {
            let a = random_spd(n, kd, &mut rng);
            let x: Vec<[f64; 2]> = (0..n)
                .map(|_| [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)])
                .collect();
            let (mut y0, mut y1) = (vec![[0.0; 2]; n], vec![[0.0; 2]; n]);
            a.mul_lanes(&x, &mut y0);
            FullBand::new(&a, 2.0).mul_lanes(&x, &mut y1);
            for i in 0..n {
                for l in 0..2 {
                    assert!((2.0 * y0[i][l] - y1[i][l]).abs() < 1e-12 * (1.0 + y0[i][l].abs()));
                }
            }
            let f = BandedLdlt::factor(&a, "A").unwrap();
            let (mut b0, mut b1) = (y0.clone(), y0);
            f.solve_lanes(&mut b0);
            SweepRows::new(&f).solve_lanes(&mut b1);
            for i in 0..n {
                for l in 0..2 {
                    assert!((b0[i][l] - b1[i][l]).abs() < 1e-12, "n {n} kd {kd} row {i}");
                    assert!((b1[i][l] - x[i][l]).abs() < 1e-10);
                }
            }
        }
    }
}
