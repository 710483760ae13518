//! Anderson acceleration of the rod's iterations on an older
//! factorisation (Walker & Ni 2011, "type II"): the chord method converges
//! linearly, at the rate by which the factored tangent misses the current
//! one; mixing the last few increments removes most of that error.

/// Increments mixed (depth `m`).
const DEPTH: usize = 3;

/// The last `DEPTH` differences of the iterates `Δx` and of the fixed-point
/// increments `Δf`, in storage sized once.
#[derive(Clone, Debug, Default)]
pub(super) struct Anderson {
    x_prev: Vec<f64>,
    f_prev: Vec<f64>,
    dx: [Vec<f64>; DEPTH],
    df: [Vec<f64>; DEPTH],
    /// Whether `x_prev`, `f_prev` hold an iterate of the current map.
    started: bool,
    /// Differences stored, and the slot the next one goes to.
    count: usize,
    head: usize,
}

impl Anderson {
    pub fn new(n: usize) -> Self {
        Self {
            x_prev: vec![0.0; n],
            f_prev: vec![0.0; n],
            dx: std::array::from_fn(|_| vec![0.0; n]),
            df: std::array::from_fn(|_| vec![0.0; n]),
            started: false,
            count: 0,
            head: 0,
        }
    }

    /// Forget the history (a new map: another factorisation, another step).
    pub fn reset(&mut self) {
        self.started = false;
        self.count = 0;
        self.head = 0;
    }

    /// `f` is the fixed-point increment `F⁻¹ r(x)` at `x`; replace it with
    /// the accelerated increment `f - Σ γ_j (Δx_j + Δf_j)`, `γ` the
    /// least-squares fit of `f` by the `Δf_j` in the inner product weighted
    /// by `reach` per row order (rows `3 k + c` of order `k % 3`), the
    /// weights of the convergence test.
    pub fn accelerate(&mut self, x: &[f64], f: &mut [f64], reach: &[f64; 3]) {
        let w = |i: usize| {
            let r = reach[(i / 3) % 3];
            r * r
        };
        if self.started {
            let slot = self.head;
            for i in 0..x.len() {
                self.dx[slot][i] = x[i] - self.x_prev[i];
                self.df[slot][i] = f[i] - self.f_prev[i];
            }
            self.head = (self.head + 1) % DEPTH;
            self.count = (self.count + 1).min(DEPTH);
        }
        self.x_prev.copy_from_slice(x);
        self.f_prev.copy_from_slice(f);
        self.started = true;
        let m = self.count;
        if m == 0 {
            return;
        }
        // Normal equations (Δfᵀ W Δf) γ = Δfᵀ W f, lightly regularised.
        let mut a = [[0.0; DEPTH]; DEPTH];
        let mut b = [0.0; DEPTH];
        for j in 0..m {
            for k in 0..=j {
                let v: f64 = (0..f.len())
                    .map(|i| w(i) * self.df[j][i] * self.df[k][i])
                    .sum();
                a[j][k] = v;
                a[k][j] = v;
            }
            b[j] = (0..f.len()).map(|i| w(i) * self.df[j][i] * f[i]).sum();
        }
        let trace: f64 = (0..m).map(|j| a[j][j]).sum();
        if !(trace > 0.0 && trace.is_finite()) {
            return;
        }
        for (j, row) in a.iter_mut().enumerate().take(m) {
            row[j] += 1e-12 * trace;
        }
        let Some(gamma) = solve_small(&a, &b, m) else {
            return;
        };
        for i in 0..f.len() {
            let mut c = 0.0;
            for j in 0..m {
                c += gamma[j] * (self.dx[j][i] + self.df[j][i]);
            }
            f[i] -= c;
        }
    }
}

/// Gaussian elimination with partial pivoting on the leading `m × m`
/// block; `None` when singular.
fn solve_small(a: &[[f64; DEPTH]; DEPTH], b: &[f64; DEPTH], m: usize) -> Option<[f64; DEPTH]> {
    let (mut a, mut b) = (*a, *b);
    for c in 0..m {
        let p = (c..m).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-300 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..m {
            let f = a[r][c] / a[c][c];
            for k in c..m {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; DEPTH];
    for c in (0..m).rev() {
        let mut s = b[c];
        for k in c + 1..m {
            s -= a[c][k] * x[k];
        }
        x[c] = s / a[c][c];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_linear_fixed_point_converges_faster_accelerated() {
        // x = x + P⁻¹ (b - A x) with P = 2 diag(A): the plain iteration
        // contracts at ~0.5 a step; accelerated, it reaches 1e-10 in far
        // fewer steps (the exact solution as the independent truth).
        let n: usize = 6;
        let a: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| match i.abs_diff(j) {
                        0 => 4.0 + i as f64,
                        1 => -1.0,
                        _ => 0.0,
                    })
                    .collect()
            })
            .collect();
        let exact: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
        let b: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| a[i][j] * exact[j]).sum())
            .collect();
        let run = |accelerated: bool| -> usize {
            let mut x = vec![0.0; n];
            let mut aa = Anderson::new(n);
            for it in 1..500 {
                let mut f: Vec<f64> = (0..n)
                    .map(|i| (b[i] - (0..n).map(|j| a[i][j] * x[j]).sum::<f64>()) / (2.0 * a[i][i]))
                    .collect();
                if accelerated {
                    aa.accelerate(&x, &mut f, &[1.0; 3]);
                }
                for i in 0..n {
                    x[i] += f[i];
                }
                let err = (0..n).map(|i| (x[i] - exact[i]).abs()).fold(0.0, f64::max);
                if err < 1e-10 {
                    return it;
                }
            }
            500
        };
        let (plain, fast) = (run(false), run(true));
        assert!(plain > 20, "{plain}");
        assert!(fast * 2 < plain, "{fast} vs {plain}");
    }
}
