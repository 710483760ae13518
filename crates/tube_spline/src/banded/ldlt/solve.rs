//! Forward substitution with `L`, scaling by `D⁻¹`, back substitution with
//! `Lᵀ`, for one right-hand side or `W` interleaved ones in the same sweep
//! (each row's factor entries are loaded once for all `W`).

use super::BandedLdlt;
use crate::banded::SymBand;

impl BandedLdlt {
    /// Solve `A x = b` in place.
    pub fn solve_in_place(&self, b: &mut [f64]) {
        self.solve_lanes::<1>(crate::banded::as_lanes_mut(b));
    }

    /// [`BandedLdlt::solve_in_place`] for one right-hand side at wide
    /// bands: forward by rows of `L` as dot products with four partial
    /// sums (no chain of `kd` dependent subtractions a row), backward by
    /// the same rows as independent multiply-adds (the columns of `Lᵀ`),
    /// with AVX2/FMA where the CPU has them. The same solution to
    /// round-off, summed in another order (the rod's Newton iterations use
    /// it; the linear models keep [`BandedLdlt::solve_in_place`]).
    pub fn solve_one(&self, b: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            #[target_feature(enable = "avx2,fma")]
            fn avx2_fma(f: &BandedLdlt, b: &mut [f64]) {
                f.solve_one_rows(b);
            }
            // SAFETY: the features were detected just above.
            return unsafe { avx2_fma(self, b) };
        }
        self.solve_one_rows(b);
    }

    #[inline(always)]
    fn solve_one_rows(&self, b: &mut [f64]) {
        let (n, kd) = (self.n, self.kd);
        assert_eq!(b.len(), n, "right-hand side of the wrong length");
        for i in 0..n {
            let m = kd.min(i);
            let row = &self.l[i * kd..i * kd + m];
            let prev = &b[i - m..i];
            let mut acc = [0.0; 4];
            let (mut t, len) = (0, m);
            // `row[k]` multiplies `b[i - 1 - k]`, i.e. `prev[m - 1 - k]`.
            while t + 4 <= len {
                for (u, a) in acc.iter_mut().enumerate() {
                    *a += row[t + u] * prev[m - 1 - t - u];
                }
                t += 4;
            }
            for k in t..len {
                acc[0] += row[k] * prev[m - 1 - k];
            }
            b[i] -= (acc[0] + acc[1]) + (acc[2] + acc[3]);
        }
        for (x, d) in b.iter_mut().zip(&self.dinv) {
            *x *= d;
        }
        for i in (0..n).rev() {
            let m = kd.min(i);
            let xi = b[i];
            let row = &self.l[i * kd..i * kd + m];
            let prev = &mut b[i - m..i];
            // `row[k]` is `L[i][i - 1 - k]`, the entry of `prev[m - 1 - k]`.
            for (k, l) in row.iter().enumerate() {
                prev[m - 1 - k] -= l * xi;
            }
        }
    }

    /// Solve `A x_l = b_l` in place for the `W` right-hand sides interleaved in `b`.
    pub fn solve_lanes<const W: usize>(&self, b: &mut [[f64; W]]) {
        let (n, kd) = (self.n, self.kd);
        debug_assert_eq!(b.len(), n);
        for i in 0..n {
            let row = &self.l[i * kd..(i + 1) * kd];
            let mut acc = b[i];
            for m in (1..=kd.min(i)).rev() {
                let lij = row[m - 1];
                let y = b[i - m];
                for l in 0..W {
                    acc[l] -= lij * y[l];
                }
            }
            b[i] = acc;
        }
        for i in (0..n).rev() {
            let mut acc = b[i];
            let dinv = self.dinv[i];
            for l in 0..W {
                acc[l] *= dinv;
            }
            for m in (1..=kd.min(n - 1 - i)).rev() {
                let lji = self.l[(i + m) * kd + (m - 1)];
                let x = b[i + m];
                for l in 0..W {
                    acc[l] -= lji * x[l];
                }
            }
            b[i] = acc;
        }
    }
}

impl BandedLdlt {
    /// Forward error of a solve with a known answer: `max |y - x|` for
    /// `A y = A x`, with `x_i = 1 + ½ sin(1.3 i + 0.7)` (no special direction:
    /// not the rigid mode `1`). About `κ(A) ε` when the factorisation is
    /// sound; near or above 1 when it lost all accuracy. Allocates (a set-up
    /// check, not for the step).
    pub fn forward_error(&self, a: &SymBand) -> f64 {
        let n = self.n;
        let x: Vec<f64> = (0..n)
            .map(|i| 1.0 + 0.5 * (1.3 * i as f64 + 0.7).sin())
            .collect();
        let mut y = vec![0.0; n];
        a.mul_vec(&x, &mut y);
        self.solve_in_place(&mut y);
        y.iter()
            .zip(&x)
            .map(|(v, t)| (v - t).abs())
            .fold(
                0.0,
                |m, e| if e.is_nan() { f64::INFINITY } else { m.max(e) },
            )
    }
}
