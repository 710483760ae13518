//! The factors of a [`BandedLdlt`] re-laid for streaming substitutions:
//! each row's `L` entries in the order of the unknowns they multiply, for the
//! forward sweep (`L[i][i-kd..i]`) and, separately, the backward sweep
//! (`Lᵀ[i][i+1..=i+kd]`, a column of `L`). Both sweeps are then dot
//! products over contiguous memory with four independent accumulators,
//! which the compiler vectorises; the plain layout's backward sweep strides
//! through `L` by columns. Twice the memory of the factors: worth it for the
//! wide bands (half-bandwidth 11 … 35) of the beam and curved models.

use super::BandedLdlt;
use crate::banded::dot_lanes;

/// Streaming copy of a factorisation (see the module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SweepRows {
    n: usize,
    kd: usize,
    /// `fwd[i kd + q] = L[i][i - kd + q]` (zero where `i - kd + q < 0`).
    fwd: Vec<f64>,
    /// `bwd[i kd + q] = L[i + 1 + q][i]` (zero beyond the last row).
    bwd: Vec<f64>,
    dinv: Vec<f64>,
}

impl SweepRows {
    /// Re-lay `f` into the storage already held (no allocation at the same size).
    pub fn assign(&mut self, f: &BandedLdlt) {
        let (n, kd) = (f.order(), f.half_bandwidth());
        self.n = n;
        self.kd = kd;
        self.fwd.clear();
        self.fwd.resize(n * kd, 0.0);
        self.bwd.clear();
        self.bwd.resize(n * kd, 0.0);
        self.dinv.clear();
        self.dinv.extend_from_slice(f.inverse_pivots());
        for i in 0..n {
            for q in 0..kd {
                if i + q >= kd {
                    self.fwd[i * kd + q] = f.l(i, i + q - kd);
                }
                if i + 1 + q < n {
                    self.bwd[i * kd + q] = f.l(i + 1 + q, i);
                }
            }
        }
    }

    /// From a factorisation.
    pub fn new(f: &BandedLdlt) -> Self {
        let mut s = Self::default();
        s.assign(f);
        s
    }

    /// Solve `A x_l = b_l` in place for `W` interleaved right-hand sides.
    #[inline(always)]
    pub fn solve_lanes<const W: usize>(&self, b: &mut [[f64; W]]) {
        // Only the nearest unknown is on the loop-carried chain: the rest of
        // each row's dot product does not wait for the previous row, and the
        // previous result stays in a register (not a store and a reload).
        let (n, kd) = (self.n, self.kd);
        debug_assert_eq!(b.len(), n);
        if n == 0 {
            return;
        }
        let mut prev = b[0];
        for i in 1..n {
            let q0 = kd.saturating_sub(i);
            let row = &self.fwd[i * kd + q0..(i + 1) * kd];
            let (far, near) = row.split_at(row.len() - 1);
            let s = dot_lanes(far, &b[i + q0 - kd..]);
            let mut cur = b[i];
            for l in 0..W {
                cur[l] = (cur[l] - s[l]) - near[0] * prev[l];
            }
            b[i] = cur;
            prev = cur;
        }
        let mut next = [0.0; W];
        for i in (0..n).rev() {
            let q1 = kd.min(n - 1 - i);
            let mut cur = b[i];
            let dinv = self.dinv[i];
            if q1 == 0 {
                for l in 0..W {
                    cur[l] *= dinv;
                }
            } else {
                let row = &self.bwd[i * kd..i * kd + q1];
                let s = dot_lanes(&row[1..], &b[i + 2..]);
                for l in 0..W {
                    cur[l] = (cur[l] * dinv - s[l]) - row[0] * next[l];
                }
            }
            b[i] = cur;
            next = cur;
        }
    }
}
