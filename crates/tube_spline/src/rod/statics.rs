//! Statics: load increments, a softer rod stiffened back, the damped
//! continuation, and leaving an unstable equilibrium for a stable one.

use super::step::Mode;
use super::{RodSolver, RodTube};
use crate::Field;
use crate::error::{Result, TubeError};
use crate::model::TubeModel;
use nalgebra::Vector3;

impl RodTube {
    /// Static equilibrium: Newton with load increments (halved on failure
    /// down to 1/64 of the load), and where that fails, pseudo-transient
    /// continuation from the last good state.
    pub(super) fn solve_static_rod(&mut self) -> Result<()> {
        if self.supports.is_empty() {
            return Err(TubeError::Unconstrained {
                field: Field::Position,
            });
        }
        let saved = self.x.clone();
        self.apply_targets();
        let start = self.x.clone();
        let solved = self.load_path(false).or_else(|_| {
            // A rod stiff in stretch and shear: its Newton steps in the
            // axis' coordinates turn it mostly by stretching it, and stall.
            // Solve a softer rod first and stiffen it back.
            self.x.copy_from_slice(&start);
            self.stiffness_path().or_else(|_| {
                self.x.copy_from_slice(&start);
                self.load_path(true)
            })
        });
        let solved = solved.and_then(|()| self.leave_unstable_equilibria());
        if let Err(e) = solved {
            self.x = saved;
            self.refresh_strain();
            self.factor_valid = false;
            return Err(e);
        }
        std::mem::swap(&mut self.strain, &mut self.trial_strain);
        std::mem::swap(&mut self.psi, &mut self.trial_psi);
        std::mem::swap(&mut self.stretch, &mut self.trial_stretch);
        self.store_residual();
        self.v.iter_mut().for_each(|r| *r = [0.0; 3]);
        self.v_mid.iter_mut().for_each(|r| *r = [0.0; 3]);
        self.load_prev.copy_from_slice(&self.load);
        self.load_changed = false;
        self.transport_base();
        self.update_twist_loads();
        self.update_twist_targets();
        self.solve_static_twist()?;
        self.factor_valid = false;
        Ok(())
    }

    /// Newton's method converges to any equilibrium, a saddle of the
    /// energy too (a straight column loaded past its buckling load stays
    /// straight under load increments). The tangent's inertia at the
    /// equilibrium found tells: a negative pivot of its `L D Lᵀ` is a
    /// direction of negative curvature (`Lᵀ v = e_k`). Pushed along it
    /// (its largest row 1e-3 L), the continuation's damped flow descends
    /// to a stable branch; up to four times, then the count of unstable
    /// directions is kept for [`RodTube::unstable_directions`] (and the
    /// equilibrium found, where the descent fails). Not under torque
    /// loads, which have no potential.
    pub(super) fn leave_unstable_equilibria(&mut self) -> Result<()> {
        let mode = Mode::Static { lambda: 1.0 };
        let mut v = vec![0.0; 3 * self.x.len()];
        for attempt in 0..=4 {
            self.evaluate(mode, true)?;
            let mut work =
                std::mem::replace(&mut self.scratch.work, crate::banded::SymBand::zeros(0, 0));
            work.copy_from(&self.tangent);
            self.for_held(|i| work.hold(i));
            self.scratch.work = work;
            self.factor_valid = false;
            self.factor.refactor(&self.scratch.work, "F_rod", true)?;
            self.unstable = self.factor.negative_pivots();
            // A twisted rod's `(GJ/ℓ) c cᵀ` (`twist_stiffening`), a rank-one
            // update: it removes one negative eigenvalue where
            // `1/s + cᵀ K⁻¹ c < 0` (the determinant lemma; the inertia
            // changes by at most one).
            if self.unstable > 0
                && let Some((c, stiffness)) = self.twist_stiffening()?
            {
                let mut w = c.clone();
                self.solve_constrained(&mut w, true);
                let t = 1.0 / stiffness + c.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>();
                if t < 0.0 {
                    self.unstable -= 1;
                }
            }
            // Torque loads have no potential (a dead torque's work depends
            // on the path of the turn): no energy to descend, and the
            // equilibrium asked for may well be a saddle (the arc a dead
            // tip moment rolls past a quarter turn).
            let conservative = self.torques.is_empty() && self.torque_density == Vector3::zeros();
            if self.unstable == 0
                || attempt == 4
                || !conservative
                || !self.factor.negative_direction(&mut v)
            {
                // The factorisation is of the static tangent, not a step's.
                self.factor_valid = false;
                return Ok(());
            }
            let (per, reach) = (self.lay.per_node(), 1e-3 * self.beam.length);
            let big = v
                .iter()
                .enumerate()
                .filter(|(i, _)| (i / 3) % per == 0)
                .fold(0.0_f64, |m, (_, d)| m.max(d.abs()));
            if !(big > 0.0 && big.is_finite()) {
                return Ok(());
            }
            let found = self.x.clone();
            for (xi, d) in self.x.as_flattened_mut().iter_mut().zip(&v) {
                *xi += d * (reach / big);
            }
            if self.descend().is_err() {
                // Keep the equilibrium found, and say it is unstable.
                self.x = found;
                self.evaluate(mode, false)?;
                return Ok(());
            }
        }
        Ok(())
    }

    /// `U - fᵀx` of the axis and director at the evaluated iterate \[J\].
    pub(super) fn static_energy(&self) -> f64 {
        let nq = self.quad.len();
        let mut u = 0.0;
        for e in 0..self.beam.elements {
            for (q, qp) in self.quad.iter().enumerate() {
                u += qp.weight * self.h * self.trial_psi[e * nq + q];
            }
        }
        // The twist at its equilibrium with the iterate (`couple_static_twist`).
        let twist = if self.twist_couples() {
            self.twist.total_energy() - self.twist.load_work()
        } else {
            0.0
        };
        u - (self.load_work() - self.twist.load_work()) + twist
    }

    /// Damped Newton steps `(K + μ M) Δx = r` that the energy must accept,
    /// `μ` quartered after each accepted step and quadrupled after a
    /// rejected one (at least what makes `K + μ M` positive definite): from
    /// beside a saddle down to the minimum past it, Newton's method near
    /// it. (The continuation's `μ` follows the residual, which grows while
    /// the iterate leaves a saddle: it crept.)
    pub(super) fn descend(&mut self) -> Result<()> {
        let tol = self.options.tolerance * self.beam.length;
        let mode = Mode::Static { lambda: 1.0 };
        self.evaluate(mode, true)?;
        let mut energy = self.static_energy();
        let shift = self.mass_shift();
        let mut mu = shift;
        let mut saved = self.x.clone();
        let mut last = f64::INFINITY;
        for _ in 0..2000 {
            if mu < 1e-12 * shift {
                mu = 0.0;
            }
            match self.factor_work(mu, false) {
                Ok(()) => {}
                Err(TubeError::NotPositiveDefinite { .. }) => {
                    mu = if mu == 0.0 { 1e-6 * shift } else { 4.0 * mu };
                    continue;
                }
                Err(e) => return Err(e),
            }
            let mut dx = std::mem::take(&mut self.scratch.dx);
            dx.copy_from_slice(&self.scratch.res);
            self.solve_constrained(&mut dx, true);
            saved.copy_from_slice(&self.x);
            let mut inc: f64 = 0.0;
            for (xi, d) in self.x.as_flattened_mut().iter_mut().zip(&dx) {
                *xi += d;
                inc = inc.max(d.abs());
            }
            self.scratch.dx = dx;
            self.stats.iterations += 1;
            let trial = self.evaluate(mode, true).map(|()| self.static_energy());
            match trial {
                Ok(e) if e.is_finite() && e <= energy + 1e-12 * energy.abs() => {
                    energy = e;
                    last = inc;
                    // (A damping this small barely moves the step from
                    // Newton's: a twisted rod's tangent lacks the twist's
                    // stiffening and stays shifted at its minimum.)
                    if mu <= 1e-6 * shift && inc <= tol {
                        return Ok(());
                    }
                    mu *= 0.25;
                }
                _ => {
                    self.x.copy_from_slice(&saved);
                    self.evaluate(mode, true)?;
                    // Near the minimum a Newton step's energy change is
                    // round-off: converged.
                    if mu == 0.0 && inc <= 1e3 * tol {
                        return Ok(());
                    }
                    mu = (4.0 * mu).max(1e-6 * shift);
                }
            }
        }
        Err(TubeError::NotConverged {
            solve: "the rod's static solve (descent from an unstable equilibrium)",
            iterations: 2000,
            increment: last,
            tolerance: tol,
        })
    }

    /// Newton under load increments from the current `x` (halved on failure
    /// down to 1/64 of the load); where that fails, `continue_at_end`:
    /// pseudo-transient continuation from the last good state, else the
    /// error (`x` at the last good state).
    pub(super) fn load_path(&mut self, continue_at_end: bool) -> Result<()> {
        let (mut lambda, mut inc) = (0.0_f64, 1.0_f64);
        let mut ok = self.x.clone();
        while lambda < 1.0 {
            let trial = (lambda + inc).min(1.0);
            match self.newton(Mode::Static { lambda: trial }, RodSolver::Newton, 40) {
                Ok(_) => {
                    lambda = trial;
                    ok.copy_from_slice(&self.x);
                    inc = (inc * 2.0).min(1.0);
                }
                Err(_) if inc > 1.0 / 64.0 => {
                    self.x.copy_from_slice(&ok);
                    inc *= 0.5;
                }
                Err(e) => {
                    self.x.copy_from_slice(&ok);
                    if !continue_at_end {
                        return Err(e);
                    }
                    self.continuation()?;
                    lambda = 1.0;
                }
            }
        }
        Ok(())
    }

    /// Statics of a rod stiff in stretch and shear: `EA` and `κGA` lowered
    /// by factors of 10 until the load path converges, then raised back to
    /// theirs a factor at a time (√10 where 10 fails), each stage a Newton
    /// solve from the last (the shape changes by the strains only).
    pub(super) fn stiffness_path(&mut self) -> Result<()> {
        let full = self.density;
        let start = self.x.clone();
        let out = (|| {
            let mut scale = 1.0;
            loop {
                scale *= 0.1;
                self.density = full.with_axial_scale(scale);
                self.x.copy_from_slice(&start);
                match self.load_path(false) {
                    Ok(()) => break,
                    Err(e) if scale <= 1e-4 => return Err(e),
                    Err(_) => {}
                }
            }
            let mut last = self.x.clone();
            while scale < 1.0 {
                let mut factor: f64 = 10.0;
                loop {
                    let next = (scale * factor).min(1.0);
                    self.density = full.with_axial_scale(next);
                    match self.newton(Mode::Static { lambda: 1.0 }, RodSolver::Newton, 40) {
                        Ok(_) => {
                            scale = next;
                            last.copy_from_slice(&self.x);
                            break;
                        }
                        Err(e) if factor < 1.2 => return Err(e),
                        Err(_) => {
                            self.x.copy_from_slice(&last);
                            factor = factor.sqrt();
                        }
                    }
                }
            }
            Ok(())
        })();
        self.density = full;
        out
    }

    /// Pseudo-transient continuation under the full load: `(K + μ M) Δx = r`
    /// with `μ` following the residual (switched evolution relaxation,
    /// `μ ← μ ‖r‖/‖r_prev‖`): a damped implicit flow to a stable equilibrium
    /// far from the start, Newton's method near it.
    pub(super) fn continuation(&mut self) -> Result<()> {
        let tol = self.options.tolerance * self.beam.length;
        let mode = Mode::Static { lambda: 1.0 };
        self.evaluate(mode, true)?;
        let mut mu = self.mass_shift();
        let mut r_prev = self.free_residual();
        let mut last = f64::INFINITY;
        for _ in 0..5000 {
            let r = self.free_residual();
            if r <= self.residual_floor || last <= tol {
                return Ok(());
            }
            mu *= (r / r_prev).clamp(0.1, 10.0);
            r_prev = r;
            if mu < 1e-12 * self.mass_shift() {
                mu = 0.0;
            }
            match self.factor_work(mu, false) {
                Ok(()) => {}
                Err(TubeError::NotPositiveDefinite { .. }) => {
                    mu = if mu == 0.0 {
                        self.mass_shift()
                    } else {
                        10.0 * mu
                    };
                    continue;
                }
                Err(e) => return Err(e),
            }
            let mut dx = std::mem::take(&mut self.scratch.dx);
            dx.copy_from_slice(&self.scratch.res);
            self.solve_constrained(&mut dx, true);
            last = 0.0;
            for (xi, d) in self.x.as_flattened_mut().iter_mut().zip(&dx) {
                *xi += d;
                last = last.max(d.abs());
            }
            self.scratch.dx = dx;
            if !last.is_finite() {
                return Err(TubeError::Diverged { step: self.steps });
            }
            self.stats.iterations += 1;
            self.evaluate(mode, true)?;
        }
        Err(TubeError::NotConverged {
            solve: "the rod's static solve (continuation)",
            iterations: 5000,
            increment: last,
            tolerance: tol,
        })
    }
}
