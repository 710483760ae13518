//! Forward substitution with `L`, scaling by `D⁻¹`, back substitution with
//! `Lᵀ`, block by block.

use super::BlockLdlt;
use super::factor::{axpy, dot};

impl<const B: usize> BlockLdlt<B> {
    /// Solve `A x = b` in place (`b` of the factored order).
    pub fn solve_in_place(&self, b: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            #[target_feature(enable = "avx2,fma")]
            fn avx2_fma<const B: usize>(f: &BlockLdlt<B>, b: &mut [f64]) {
                f.substitute(b);
            }
            // SAFETY: the features were detected just above.
            return unsafe { avx2_fma(self, b) };
        }
        self.substitute(b);
    }

    #[inline(always)]
    fn substitute(&self, b: &mut [f64]) {
        assert_eq!(b.len(), self.order(), "right-hand side of the wrong length");
        let (rows, _) = b.as_chunks_mut::<B>();
        for k in 0..rows.len() {
            let (done, rest) = rows.split_at_mut(k);
            let y = &mut rest[0];
            if let Some(prev) = done.last() {
                // y -= L(k, k−1) prev, by columns.
                for (lc, p) in self.sub_t[k].iter().zip(prev) {
                    axpy(y, -p, lc);
                }
            }
            let l = &self.diag[k];
            for r in 1..B {
                let v = y[r] - dot::<B>(&l[r], y, r);
                y[r] = v;
            }
        }
        for (y, dinv) in rows.iter_mut().zip(&self.dinv) {
            for (v, s) in y.iter_mut().zip(dinv) {
                *v *= s;
            }
        }
        for k in (0..rows.len()).rev() {
            let (head, tail) = rows.split_at_mut(k + 1);
            let z = &mut head[k];
            if let Some(next) = tail.first() {
                // z(c) -= Σ_r L(k+1, k)(r, c) next(r).
                for (zc, lc) in z.iter_mut().zip(&self.sub_t[k + 1]) {
                    *zc -= dot::<B>(lc, next, B);
                }
            }
            let l = &self.diag[k];
            for r in (1..B).rev() {
                let zr = z[r];
                for c in 0..r {
                    z[c] -= l[r][c] * zr;
                }
            }
        }
    }
}
