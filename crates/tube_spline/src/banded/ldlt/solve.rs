//! Forward substitution with `L`, scaling by `D⁻¹`, back substitution with
//! `Lᵀ`, for one right-hand side or `W` interleaved ones in the same sweep
//! (each row's factor entries are loaded once for all `W`).

use super::BandedLdlt;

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
