//! Solving the contact rows: an active-set solution of the normal rows,
//! an exact sticking solve, and projected Gauss-Seidel for the rest.

use super::Contact;
use super::ContactSolver;
use crate::error::{Result, TubeError};

impl ContactSolver {
    /// Projected Gauss-Seidel on `W λ = target` (normal rows `λ ≥ 0` and
    /// `≥` the target; tangent rows within `±μ λ_n`) into `self.lambda`.
    pub(super) fn project(&mut self, contacts: &[Contact]) -> Result<()> {
        let m = self.rows.len();
        self.lambda.clear();
        self.lambda.resize(m, 0.0);
        // Many sections on few elements make W's normal block nearly
        // singular, where Gauss-Seidel crawls and overshoots: start from the
        // normal rows' active-set solution (least-norm through a slightly
        // regularised Cholesky, the rows that pull dropped until none does).
        self.solve_normals();
        let frictionless = self
            .rows
            .iter()
            .all(|row| row.is_normal || self.lambda[row.normal] == 0.0);
        // An exact active-set answer needs no Gauss-Seidel: every pushing
        // contact sticks (or there is no friction), and the rows left out
        // are satisfied.
        if (frictionless || self.try_sticking(contacts)) && self.satisfied(contacts) {
            return self.check_finite();
        }
        for _ in 0..self.iterations {
            // Stop once a sweep changes no multiplier by more than 1e-10 of
            // the largest (Gauss-Seidel from the normals' solution mostly
            // settles the friction rows in a few sweeps).
            let mut change = 0.0_f64;
            for r in 0..m {
                let wrr = self.w[r * m + r];
                if wrr.is_nan() || wrr <= 0.0 {
                    continue; // a contact on held DOFs only: nothing to move
                }
                let target = self.target[r];
                if target == f64::NEG_INFINITY {
                    continue;
                }
                let reached: f64 = (0..m).map(|b| self.w[r * m + b] * self.lambda[b]).sum();
                let mut next = self.lambda[r] + (target - reached) / wrr;
                let row = self.rows[r];
                if row.is_normal {
                    next = next.max(0.0);
                } else {
                    let bound = contacts[row.contact].friction * self.lambda[row.normal];
                    next = next.clamp(-bound, bound);
                }
                change = change.max((next - self.lambda[r]).abs());
                self.lambda[r] = next;
            }
            let largest = self.lambda.iter().fold(0.0_f64, |a, l| a.max(l.abs()));
            if change <= 1e-10 * largest {
                break;
            }
        }
        self.check_finite()
    }

    fn check_finite(&self) -> Result<()> {
        if self.lambda.iter().any(|l| !l.is_finite()) {
            return Err(TubeError::NonFinite {
                field: "contact multipliers",
            });
        }
        Ok(())
    }

    /// Every row's condition holds for the current multipliers (to 1e-9 of
    /// the targets' scale): normals reach their targets, tangents lie in
    /// their cones and reach their targets unless on the cone's edge.
    fn satisfied(&self, contacts: &[Contact]) -> bool {
        let m = self.rows.len();
        let scale = self
            .target
            .iter()
            .filter(|t| t.is_finite())
            .fold(0.0_f64, |a, t| a.max(t.abs()))
            .max(f64::MIN_POSITIVE);
        let tol = 1e-9 * scale;
        (0..m).all(|r| {
            let target = self.target[r];
            if !target.is_finite() {
                return true;
            }
            let reached: f64 = (0..m).map(|b| self.w[r * m + b] * self.lambda[b]).sum();
            let row = self.rows[r];
            if row.is_normal {
                self.lambda[r] >= 0.0 && reached >= target - tol
            } else {
                let bound = contacts[row.contact].friction * self.lambda[row.normal];
                let inside = self.lambda[r].abs() <= bound * (1.0 + 1e-12);
                let on_edge = self.lambda[r].abs() >= bound * (1.0 - 1e-9);
                inside && (on_edge || (reached - target).abs() <= tol)
            }
        })
    }

    /// The normal rows' active set `A`: equalities `W_AA λ_A = target_A`
    /// by Cholesky with `1e-9 × mean diagonal` added, starting from the
    /// rows whose target is above what zero multipliers give; rows with a
    /// negative multiplier leave the set, rows the solution leaves violated
    /// (near contacts that other contacts' corrections push in) join it,
    /// until neither happens (at most `2m` rounds; what is left over is
    /// Gauss-Seidel's).
    fn solve_normals(&mut self) {
        let mut scratch = std::mem::take(&mut self.row_scratch);
        self.solve_normals_in(&mut scratch);
        self.row_scratch = scratch;
    }

    fn solve_normals_in(&mut self, scratch: &mut RowScratch) {
        let m = self.rows.len();
        let usable = |s: &Self, r: usize| {
            s.rows[r].is_normal && s.target[r].is_finite() && s.w[r * m + r] > 0.0
        };
        let scale = self
            .target
            .iter()
            .filter(|t| t.is_finite())
            .fold(0.0_f64, |a, t| a.max(t.abs()));
        let tol = 1e-9 * scale;
        let RowScratch { active, x, .. } = scratch;
        active.clear();
        active.extend((0..m).filter(|&r| usable(self, r) && self.target[r] > 0.0));
        for _ in 0..2 * m {
            for r in 0..m {
                if self.rows[r].is_normal {
                    self.lambda[r] = 0.0;
                }
            }
            if !active.is_empty() {
                x.clear();
                x.extend(active.iter().map(|&r| self.target[r]));
                if !self.solve_rows(active, x) {
                    return; // leave it to Gauss-Seidel
                }
                if x.iter().any(|&v| v < 0.0) {
                    let mut k = 0;
                    active.retain(|_| {
                        k += 1;
                        x[k - 1] >= 0.0
                    });
                    continue;
                }
                for (&r, &v) in active.iter().zip(x.iter()) {
                    self.lambda[r] = v;
                }
            }
            let before = active.len();
            for r in 0..m {
                if usable(self, r) && !active.contains(&r) {
                    let reached: f64 = (0..m).map(|b| self.w[r * m + b] * self.lambda[b]).sum();
                    if reached < self.target[r] - tol {
                        active.push(r);
                    }
                }
            }
            if active.len() == before {
                return;
            }
        }
    }

    /// `W_RR x = b` on the rows `R` as equalities, `b` in `x` on entry
    /// and the solution on return, by Cholesky with `1e-9 ×` their mean
    /// diagonal added (`W` is nearly singular when many sections share few
    /// elements); `false` if not positive definite.
    fn solve_rows(&mut self, rows: &[usize], x: &mut [f64]) -> bool {
        let (m, k) = (self.rows.len(), rows.len());
        // The velocity pass mostly solves on the row sets the position pass
        // just factored (same W, same normal set, same sticking set): keep
        // the last two factors.
        let version = self.w_version;
        let slot = match self
            .factors
            .iter()
            .position(|f| f.version == version && f.rows == rows)
        {
            Some(slot) => slot,
            None => {
                let slot = usize::from(self.factors[0].used > self.factors[1].used);
                let f = &mut self.factors[slot];
                let mean = rows.iter().map(|&r| self.w[r * m + r]).sum::<f64>() / k as f64;
                f.l.clear();
                f.l.resize(k * k, 0.0);
                for (i, &r) in rows.iter().enumerate() {
                    for (j, &c) in rows.iter().enumerate() {
                        f.l[i * k + j] = self.w[r * m + c];
                    }
                    f.l[i * k + i] += 1e-9 * mean;
                }
                f.version = version;
                f.rows.clear();
                f.rows.extend_from_slice(rows);
                f.ok = cholesky(&mut f.l, k);
                slot
            }
        };
        self.factor_uses += 1;
        let f = &mut self.factors[slot];
        f.used = self.factor_uses;
        if !f.ok {
            return false;
        }
        cholesky_substitute(&f.l, x, k);
        true
    }

    /// With friction: the pushing contacts' normal and tangent rows solved
    /// together as equalities (static friction, the resting case), where a
    /// tangent row that needs more than its cone allows is held on the
    /// cone's edge instead (`±μ λ_n`, moved to the right-hand side; a few
    /// fixed-point rounds as `λ_n` changes) and released when the slip it
    /// fights turns: a box-friction active set. Taken when its normals push
    /// and every tangent lies in its cone; otherwise Gauss-Seidel starts
    /// from the normals' solution.
    fn try_sticking(&mut self, contacts: &[Contact]) -> bool {
        let mut scratch = std::mem::take(&mut self.row_scratch);
        let stuck = self.try_sticking_in(contacts, &mut scratch);
        self.row_scratch = scratch;
        stuck
    }

    fn try_sticking_in(&mut self, contacts: &[Contact], scratch: &mut RowScratch) -> bool {
        let m = self.rows.len();
        let pushing =
            |s: &Self, r: usize| s.lambda[s.rows[r].normal] > 0.0 && s.target[r].is_finite();
        if (0..m).all(|r| self.rows[r].is_normal || !pushing(self, r)) {
            return true; // no friction rows among the pushing contacts
        }
        let mu = |row: super::Row| contacts[row.contact].friction;
        // Rows on the cone's edge, with their sign; the trial multipliers.
        let RowScratch {
            x,
            rows,
            edge,
            fixed,
            lambda,
            ..
        } = scratch;
        edge.clear();
        lambda.clear();
        lambda.extend_from_slice(&self.lambda);
        for _ in 0..8 {
            rows.clear();
            rows.extend((0..m).filter(|&r| pushing(self, r) && !edge.iter().any(|&(e, _)| e == r)));
            for _ in 0..30 {
                fixed.clear();
                fixed.extend(edge.iter().map(|&(r, sign)| {
                    let row = self.rows[r];
                    (r, sign * mu(row) * lambda[row.normal].max(0.0))
                }));
                x.clear();
                x.extend(rows.iter().map(|&r| {
                    self.target[r]
                        - fixed
                            .iter()
                            .map(|&(c, f)| self.w[r * m + c] * f)
                            .sum::<f64>()
                }));
                if !self.solve_rows(rows, x) {
                    return false;
                }
                let mut change = 0.0_f64;
                for (&r, &v) in rows.iter().zip(x.iter()) {
                    change = change.max((lambda[r] - v).abs());
                    lambda[r] = v;
                }
                for &(r, f) in fixed.iter() {
                    lambda[r] = f;
                }
                let largest = lambda.iter().fold(0.0_f64, |a, l| a.max(l.abs()));
                if edge.is_empty() || change <= 1e-12 * largest {
                    break;
                }
            }
            if rows
                .iter()
                .zip(x.iter())
                .any(|(&r, &v)| self.rows[r].is_normal && v < 0.0)
            {
                return false;
            }
            // Rows past their cone go to its edge; edge rows whose remaining
            // slip turned against their sign come back.
            let mut changed = false;
            for &r in rows.iter() {
                let row = self.rows[r];
                let bound = mu(row) * lambda[row.normal];
                if !row.is_normal && lambda[r].abs() > bound * (1.0 + 1e-12) {
                    edge.push((r, lambda[r].signum()));
                    changed = true;
                }
            }
            edge.retain(|&(r, sign)| {
                let reached: f64 = (0..m).map(|b| self.w[r * m + b] * lambda[b]).sum();
                let keep = (self.target[r] - reached) * sign >= 0.0;
                changed |= !keep;
                keep
            });
            if !changed {
                std::mem::swap(&mut self.lambda, lambda);
                return true;
            }
        }
        false
    }
}

/// Row sets, right-hand sides and trial multipliers of the active-set
/// solves, kept across calls (no allocation once they have grown).
#[derive(Clone, Debug, Default)]
pub(super) struct RowScratch {
    active: Vec<usize>,
    x: Vec<f64>,
    rows: Vec<usize>,
    edge: Vec<(usize, f64)>,
    fixed: Vec<(usize, f64)>,
    lambda: Vec<f64>,
}

/// Factor `a` (symmetric positive definite, `k × k`, row-major) in place
/// into its lower Cholesky factor; `false` if not SPD. Row slices keep the
/// inner products contiguous (vectorised).
fn cholesky(a: &mut [f64], k: usize) -> bool {
    for j in 0..k {
        let (head, rest) = a.split_at_mut(j * k + k);
        let row_j = &mut head[j * k..];
        let d = row_j[j] - dot(&row_j[..j], &row_j[..j]);
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        row_j[j] = d;
        let row_j = &head[j * k..j * k + j];
        for i in j + 1..k {
            let row_i = &mut rest[(i - j - 1) * k..(i - j) * k];
            row_i[j] = (row_i[j] - dot(&row_i[..j], row_j)) / d;
        }
    }
    true
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solve `L Lᵀ x = b` in place with the factor from [`cholesky`].
fn cholesky_substitute(l: &[f64], b: &mut [f64], k: usize) {
    for i in 0..k {
        let v = b[i] - dot(&l[i * k..i * k + i], &b[..i]);
        b[i] = v / l[i * k + i];
    }
    for i in (0..k).rev() {
        let mut v = b[i];
        for p in i + 1..k {
            v -= l[p * k + i] * b[p];
        }
        b[i] = v / l[i * k + i];
    }
}
