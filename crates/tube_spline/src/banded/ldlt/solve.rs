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
