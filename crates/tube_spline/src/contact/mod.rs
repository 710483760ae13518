//! Contacts: keeping the tube's sampled cross-sections out of obstacles,
//! by projection through the tube's own compliance.
//!
//! After a step, each cross-section that ends up overlapping an obstacle is
//! a [`Contact`]: where along the tube (`s`), the obstacle's outward normal
//! `n`, how deep the section's ball (radius `b`) went, and how far the
//! section moved over the step. Collision detection (which sections touch
//! what) is the caller's; this module answers *how the tube moves out*:
//!
//! 1. **Compliance.** A contact row is `J = φ(s) ⊗ n` on the position DOFs
//!    (`φ` the element's quintic Hermite basis at `s`): the section's
//!    normal motion. Its column `A⁻¹ Jᵀ` comes from the model's *current*
//!    factorisation ([`TubeModel::solve_tangent`], the step matrix `A` it
//!    already has), and `W = J A⁻¹ Jᵀ` couples the contacts (a few entries,
//!    one solve per contact row): no refactorisation, any model.
//! 2. **Positions.** Find `λ ≥ 0` with `W λ ≥ depth` and complementarity
//!    (projected Gauss-Seidel), and move the tube by `Δx = A⁻¹ Jᵀ λ`: the
//!    smallest correction in the step's own metric that takes every section
//!    out. With friction `μ`, two tangent rows per contact cancel the
//!    section's slip over the step while `|λ_t| ≤ μ λ_n` (static friction at
//!    the position level, so a resting tube does not creep).
//! 3. **Velocities.** The same `W` takes out the velocity into the obstacle
//!    (`v_n ≥ 0`, inelastic) and, within the friction cone, the sliding
//!    velocity.
//!
//! Both passes are projections, so they remove energy and never add it; a
//! stiff contact is a hard constraint, not a spring: no explosion at any
//! stiffness or `dt`. What the caller must guarantee is that the contacts
//! it finds cover the step's motion (a swept test for fast sections).
//!
//! ```
//! use nalgebra::Vector3;
//! use tube_spline::contact::{Contact, ContactSolver};
//! use tube_spline::{PaperTube, TubeConfig, TubeModel};
//!
//! let mut tube = PaperTube::new(TubeConfig::paper_benchmark(8)).unwrap();
//! tube.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
//! let mut contacts = ContactSolver::default();
//! for _ in 0..100 {
//!     tube.step().unwrap();
//!     // A floor at y = -0.5 under the tip (ball radius b = 0.4).
//!     let tip = tube.position_at(12.0).unwrap();
//!     let depth = 0.4 - (tip.y + 0.5);
//!     let found = [Contact::new(12.0, Vector3::y(), depth)];
//!     contacts.resolve(&mut tube, &found).unwrap();
//! }
//! assert!(tube.position_at(12.0).unwrap().y > -0.1 - 1e-9);
//! ```

use crate::Field;
use crate::basis;
use crate::error::{Result, TubeError, check_finite};
use crate::model::{DofVector, TubeModel};
use crate::params::SupportKind;
use nalgebra::Vector3;

/// One cross-section in contact after a step (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Arc length of the section \[m\].
    pub s: f64,
    /// The obstacle's outward unit normal at the contact (the model's
    /// global frame).
    pub normal: Vector3<f64>,
    /// How far the section's ball overlaps the obstacle along `normal` \[m\]
    /// (> 0 overlapping; ≤ 0: touching or near, velocity pass only).
    pub depth: f64,
    /// Coulomb friction coefficient `μ ≥ 0`.
    pub friction: f64,
    /// The section's displacement over the step \[m\] (its slip, cancelled
    /// while it sticks).
    pub motion: Vector3<f64>,
}

impl Contact {
    /// A frictionless contact.
    pub fn new(s: f64, normal: Vector3<f64>, depth: f64) -> Self {
        Self {
            s,
            normal,
            depth,
            friction: 0.0,
            motion: Vector3::zeros(),
        }
    }

    /// With friction `μ` and the section's motion over the step \[m\].
    pub fn with_friction(mut self, friction: f64, motion: Vector3<f64>) -> Self {
        self.friction = friction;
        self.motion = motion;
        self
    }
}

/// What a [`ContactSolver::resolve`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactReport {
    /// Contacts that pushed (positive normal multiplier in either pass).
    pub active: usize,
    /// Largest overlap left after the position pass \[m\] (its
    /// Gauss-Seidel residual).
    pub residual_depth: f64,
}

/// One constraint row: which contact, its direction, what it asks for.
#[derive(Clone, Copy, Debug)]
struct Row {
    contact: usize,
    dir: Vector3<f64>,
    /// Normal row (`true`) or tangent row of the contact's normal row `normal`.
    is_normal: bool,
    normal: usize,
}

/// Resolves contacts after each step; keeps its scratch between calls.
#[derive(Clone, Debug)]
pub struct ContactSolver {
    /// Projected Gauss-Seidel sweeps per pass (default 100; many contacts
    /// on few elements are redundant and converge slowly).
    pub iterations: usize,
    rows: Vec<Row>,
    jac: Vec<DofVector>,
    cols: Vec<DofVector>,
    w: Vec<f64>,
    lambda: Vec<f64>,
    target: Vec<f64>,
    dx: Option<DofVector>,
    dv: Option<DofVector>,
    held: Vec<bool>,
    active: Vec<bool>,
}

impl Default for ContactSolver {
    fn default() -> Self {
        Self {
            iterations: 100,
            rows: Vec::new(),
            jac: Vec::new(),
            cols: Vec::new(),
            w: Vec::new(),
            lambda: Vec::new(),
            target: Vec::new(),
            dx: None,
            dv: None,
            held: Vec::new(),
            active: Vec::new(),
        }
    }
}

/// Two unit vectors spanning the plane across `n`.
fn tangents(n: Vector3<f64>) -> [Vector3<f64>; 2] {
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = n.cross(&a).normalize();
    [t1, n.cross(&t1)]
}

impl ContactSolver {
    /// Move `model` (just stepped) out of `contacts` and take out the
    /// velocities into them. An empty list costs nothing.
    pub fn resolve(
        &mut self,
        model: &mut dyn TubeModel,
        contacts: &[Contact],
    ) -> Result<ContactReport> {
        if contacts.is_empty() {
            return Ok(ContactReport::default());
        }
        let cfg = model.config();
        let (n_el, h) = (cfg.elements, cfg.element_length());
        for c in contacts {
            check_finite("contact", &[c.s, c.depth, c.friction])?;
            check_finite("contact", c.normal.as_slice())?;
            check_finite("contact", c.motion.as_slice())?;
            cfg.locate(c.s)?;
            if c.friction < 0.0 || (c.normal.norm() - 1.0).abs() > 1e-6 {
                return Err(TubeError::InvalidParameter {
                    field: "contact",
                    value: if c.friction < 0.0 {
                        c.friction
                    } else {
                        c.normal.norm()
                    },
                    reason: "needs a unit normal and a friction coefficient >= 0",
                });
            }
        }
        // Rows: a normal row per contact, two tangent rows with friction.
        self.rows.clear();
        for (i, c) in contacts.iter().enumerate() {
            let normal = self.rows.len();
            self.rows.push(Row {
                contact: i,
                dir: c.normal,
                is_normal: true,
                normal,
            });
            if c.friction > 0.0 {
                for t in tangents(c.normal) {
                    self.rows.push(Row {
                        contact: i,
                        dir: t,
                        is_normal: false,
                        normal,
                    });
                }
            }
        }
        let m = self.rows.len();
        // Held position rows take no correction.
        let mut held = std::mem::take(&mut self.held);
        held.clear();
        held.resize(3 * (n_el + 1), false);
        for s in &cfg.supports {
            if s.holds.holds(Field::Position) {
                let orders = if s.kind == SupportKind::PaperClamp {
                    3
                } else {
                    1
                };
                for k in 0..orders {
                    held[3 * s.node + k] = true;
                }
            }
        }
        while self.jac.len() < m {
            self.jac.push(DofVector::zeros(n_el));
            self.cols.push(DofVector::zeros(n_el));
        }
        for (r, row) in self.rows.iter().enumerate() {
            let c = &contacts[row.contact];
            let jac = &mut self.jac[r];
            if jac.position.len() != 3 * (n_el + 1) {
                *jac = DofVector::zeros(n_el);
                self.cols[r] = DofVector::zeros(n_el);
            }
            jac.position.iter_mut().for_each(|v| *v = [0.0; 3]);
            jac.rotation.iter_mut().for_each(|v| *v = [0.0; 3]);
            let (e, xi) = cfg.locate(c.s)?;
            for (k, phi) in basis::values(xi).into_iter().enumerate() {
                let dof = 3 * e + k;
                if !held[dof] {
                    let d = row.dir * phi;
                    jac.position[dof] = [d.x, d.y, d.z];
                }
            }
            self.cols[r].clone_from(jac);
            model.solve_tangent(&mut self.cols[r]);
        }
        self.held = held;
        // W = J A⁻¹ Jᵀ: row `a` of J has the 6 position rows of one element.
        self.w.clear();
        self.w.resize(m * m, 0.0);
        for a in 0..m {
            let (e, _) = cfg.locate(contacts[self.rows[a].contact].s)?;
            let rows = 3 * e..3 * e + 6;
            for b in 0..m {
                let col = &self.cols[b].position[rows.clone()];
                self.w[a * m + b] = self.jac[a].position[rows.clone()]
                    .iter()
                    .zip(col)
                    .map(|(x, y)| x[0] * y[0] + x[1] * y[1] + x[2] * y[2])
                    .sum();
            }
        }

        // Position pass: overlap out, slip cancelled within the cone.
        self.target.clear();
        for row in &self.rows {
            let c = &contacts[row.contact];
            self.target.push(if row.is_normal {
                c.depth
            } else {
                -c.motion.dot(&row.dir)
            });
        }
        let mut active = std::mem::take(&mut self.active);
        active.clear();
        active.resize(contacts.len(), false);
        self.project(contacts)?;
        for (r, row) in self.rows.iter().enumerate() {
            if row.is_normal && self.lambda[r] > 0.0 {
                active[row.contact] = true;
            }
        }
        let residual_depth = (0..m)
            .filter(|&r| self.rows[r].is_normal)
            .map(|r| {
                self.target[r]
                    - (0..m)
                        .map(|b| self.w[r * m + b] * self.lambda[b])
                        .sum::<f64>()
            })
            .fold(0.0_f64, f64::max);
        let dx = self.combine(n_el, false);
        // Velocity pass on the contacts that push or overlap: no approach,
        // no sliding within the cone.
        self.target.clear();
        for (r, row) in self.rows.iter().enumerate() {
            let c = &contacts[row.contact];
            let touching = active[row.contact] || c.depth > 0.0;
            let v = velocity_along(model, &self.jac[r], h)?;
            self.target
                .push(if touching { -v } else { f64::NEG_INFINITY });
        }
        self.project(contacts)?;
        for (r, row) in self.rows.iter().enumerate() {
            if row.is_normal && self.lambda[r] > 0.0 {
                active[row.contact] = true;
            }
        }
        let dv = self.combine(n_el, true);
        let result = model.correct_state(&dx, &dv);
        self.dx = Some(dx);
        self.dv = Some(dv);
        let count = active.iter().filter(|&&a| a).count();
        self.active = active;
        result.map(|()| ContactReport {
            active: count,
            residual_depth,
        })
    }

    /// Projected Gauss-Seidel on `W λ = target` (normal rows `λ ≥ 0` and
    /// `≥` the target; tangent rows within `±μ λ_n`) into `self.lambda`.
    fn project(&mut self, contacts: &[Contact]) -> Result<()> {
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

    /// The normal rows' equalities `W_AA λ_A = target_A` on the active set
    /// `A` (rows whose target is above what zero multipliers give), by
    /// Cholesky with `1e-9 × mean diagonal` added; rows with a negative
    /// multiplier leave the set (at most `m` rounds).
    fn solve_normals(&mut self) {
        let m = self.rows.len();
        let mut active: Vec<usize> = (0..m)
            .filter(|&r| {
                self.rows[r].is_normal && self.target[r] > 0.0 && self.target[r].is_finite()
            })
            .filter(|&r| self.w[r * m + r] > 0.0)
            .collect();
        for _ in 0..m {
            if active.is_empty() {
                return;
            }
            let Some(x) = self.solve_rows(&active) else {
                return; // leave it to Gauss-Seidel
            };
            if x.iter().all(|&v| v >= 0.0) {
                for (&r, v) in active.iter().zip(x) {
                    self.lambda[r] = v;
                }
                return;
            }
            let keep: Vec<usize> = active
                .iter()
                .zip(&x)
                .filter(|(_, v)| **v >= 0.0)
                .map(|(r, _)| *r)
                .collect();
            active = keep;
        }
    }

    /// `W_RR λ_R = target_R` on the rows `R` as equalities, by Cholesky with
    /// `1e-9 ×` their mean diagonal added (`W` is nearly singular when many
    /// sections share few elements); `None` if not positive definite.
    fn solve_rows(&self, rows: &[usize]) -> Option<Vec<f64>> {
        let (m, k) = (self.rows.len(), rows.len());
        let mean = rows.iter().map(|&r| self.w[r * m + r]).sum::<f64>() / k as f64;
        let mut a = vec![0.0; k * k];
        for (i, &r) in rows.iter().enumerate() {
            for (j, &c) in rows.iter().enumerate() {
                a[i * k + j] = self.w[r * m + c];
            }
            a[i * k + i] += 1e-9 * mean;
        }
        let mut x: Vec<f64> = rows.iter().map(|&r| self.target[r]).collect();
        cholesky_solve(&mut a, &mut x, k).then_some(x)
    }

    /// With friction: if every pushing contact sticks, the normal and
    /// tangent rows of those contacts solved together as equalities are the
    /// answer (static friction, the resting case): take it when its normals
    /// push and its tangents lie in their cones; otherwise Gauss-Seidel
    /// starts from the normals' solution.
    fn try_sticking(&mut self, contacts: &[Contact]) -> bool {
        let m = self.rows.len();
        let rows: Vec<usize> = (0..m)
            .filter(|&r| {
                let row = self.rows[r];
                self.lambda[row.normal] > 0.0 && self.target[r].is_finite()
            })
            .collect();
        if rows.iter().all(|&r| self.rows[r].is_normal) {
            return true; // no friction rows among the pushing contacts
        }
        let Some(x) = self.solve_rows(&rows) else {
            return false;
        };
        let value = |r: usize| rows.iter().position(|&q| q == r).map(|i| x[i]);
        let fits = rows.iter().zip(&x).all(|(&r, &v)| {
            let row = self.rows[r];
            if row.is_normal {
                v >= 0.0
            } else {
                let n = value(row.normal).unwrap_or(0.0);
                v.abs() <= contacts[row.contact].friction * n
            }
        });
        if fits {
            for (&r, v) in rows.iter().zip(x) {
                self.lambda[r] = v;
            }
        }
        fits
    }

    /// `Σ λ_r A⁻¹ J_rᵀ`, into a reused vector.
    fn combine(&mut self, n_el: usize, velocity: bool) -> DofVector {
        let slot = if velocity { &mut self.dv } else { &mut self.dx };
        let mut out = slot
            .take()
            .filter(|d| d.position.len() == 3 * (n_el + 1))
            .unwrap_or_else(|| DofVector::zeros(n_el));
        out.position.iter_mut().for_each(|v| *v = [0.0; 3]);
        out.rotation.iter_mut().for_each(|v| *v = [0.0; 3]);
        for (r, col) in self.cols.iter().take(self.rows.len()).enumerate() {
            let l = self.lambda[r];
            if l == 0.0 {
                continue;
            }
            for (o, c) in out.position.iter_mut().zip(&col.position) {
                for k in 0..3 {
                    o[k] += l * c[k];
                }
            }
            for (o, c) in out.rotation.iter_mut().zip(&col.rotation) {
                for k in 0..3 {
                    o[k] += l * c[k];
                }
            }
        }
        out
    }
}

/// Solve `a x = b` in place (`a` symmetric positive definite, `k × k`,
/// row-major, overwritten by its Cholesky factor); `false` if not SPD.
fn cholesky_solve(a: &mut [f64], b: &mut [f64], k: usize) -> bool {
    for j in 0..k {
        let mut d = a[j * k + j];
        for p in 0..j {
            d -= a[j * k + p] * a[j * k + p];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        a[j * k + j] = d;
        for i in j + 1..k {
            let mut v = a[i * k + j];
            for p in 0..j {
                v -= a[i * k + p] * a[j * k + p];
            }
            a[i * k + j] = v / d;
        }
    }
    for i in 0..k {
        let mut v = b[i];
        for p in 0..i {
            v -= a[i * k + p] * b[p];
        }
        b[i] = v / a[i * k + i];
    }
    for i in (0..k).rev() {
        let mut v = b[i];
        for p in i + 1..k {
            v -= a[p * k + i] * b[p];
        }
        b[i] = v / a[i * k + i];
    }
    true
}

/// `J v`: the row's velocity from the model's nodal velocities (scaled rows:
/// value, `h d/ds`, `h² d²/ds²`).
fn velocity_along(model: &dyn TubeModel, jac: &DofVector, h: f64) -> Result<f64> {
    let mut v = 0.0;
    let nodes = jac.position.len() / 3;
    for node in 0..nodes {
        let rows = &jac.position[3 * node..3 * node + 3];
        if rows.iter().all(|r| *r == [0.0; 3]) {
            continue;
        }
        let d = model.node_velocity(Field::Position, node)?;
        for (k, (r, val)) in rows
            .iter()
            .zip([d.value, d.d1 * h, d.d2 * (h * h)])
            .enumerate()
        {
            let _ = k;
            v += r[0] * val.x + r[1] * val.y + r[2] * val.z;
        }
    }
    Ok(v)
}

#[cfg(test)]
mod tests;
