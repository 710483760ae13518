//! The solve: the tangent's factorisation with the supports held, and the
//! Newton iterations of a step or a static load (as `RodSolver` says).

use super::step::Mode;
use super::{RodSolver, RodTube};
use crate::error::{Result, TubeError};

/// How far a unit change of each row moves the field it belongs to, at
/// most: the largest values of the quintic basis functions of a node's
/// value, `h f'` and `h² f''` (1, 16/81 at ξ = 1/3, 0.01728 at ξ = 0.4).
/// The convergence test weighs each row's increment by it, so the
/// derivative rows nearest to free (a free end's `h² n''`) are converged
/// as far as they move the rod, not to the last digit of their own value.
const ROW_REACH: [f64; 3] = [1.0, 16.0 / 81.0, 0.01728];

/// How far from the converged step [`RodSolver::Linearised`] may stop
/// (× L): its iterations on the step's one factorisation end when the
/// increment is below this.
const LINEARISED_BOUND: f64 = 1e-7;

/// Increment (× L) below which a step's Newton iterations hold the
/// dissipation's rotation fixed.
const METRIC_FREEZE: f64 = 1e-4;

impl RodTube {
    /// Factor the current tangent (plus `shift × M`) with the held rows
    /// made identity; `indefinite` accepts negative pivots (not near zero).
    pub(super) fn factor_work(&mut self, shift: f64, indefinite: bool) -> Result<()> {
        let mut work =
            std::mem::replace(&mut self.scratch.work, crate::banded::SymBand::zeros(0, 0));
        work.copy_from(&self.tangent);
        if shift != 0.0 {
            work.add_scaled(&self.mass, shift);
        }
        self.for_held(|i| work.hold(i));
        self.scratch.work = work;
        self.factor_valid = false;
        self.factor
            .refactor(&self.scratch.work, "F_rod", indefinite)?;
        self.factor_valid = true;
        self.stats.refactors += 1;
        self.epoch += 1;
        Ok(())
    }

    /// `b ← F̃⁻¹ b` with the current factorisation; `zero_held` puts the
    /// held rows of `b` to zero first (a Newton increment keeps the targets).
    pub(super) fn solve_constrained(&self, b: &mut [f64], zero_held: bool) {
        if zero_held {
            self.for_held(|i| b[i] = 0.0);
        }
        self.factor.solve_in_place(b);
    }

    /// `b ← F⁻¹ b` for [`crate::TubeModel::solve_tangent`].
    pub(super) fn solve_work(&self, b: &mut [f64]) {
        self.solve_constrained(b, false);
    }

    /// Newton on `mode` from the current `x` (targets applied). Returns the
    /// iterations; on error `x` is not restored (the callers do).
    ///
    /// Converged when the largest increment (rows weighed by `ROW_REACH`)
    /// is below `tolerance × L` (or
    /// below 1000 times that and no longer shrinking), or when the
    /// residual is down to the round-off of the internal forces
    /// (`residual_floor`: the softest DOFs of a stiff rod, the director's
    /// second derivatives, then have increments far above the tolerance
    /// that are noise). A tangent that is not positive definite (far from
    /// equilibrium; in a step, the director's nearly massless modes at a
    /// violent moment) is shifted by `μ M`, Levenberg-Marquardt style, a
    /// quarter of `μ` tried at each next factorisation: the converged step
    /// is the same. In statics a tangent that is not positive definite is
    /// first factored as it is (a saddle of the (p, n) system).
    pub(super) fn newton(
        &mut self,
        mode: Mode,
        solver: RodSolver,
        max_iterations: usize,
    ) -> Result<usize> {
        let out = self.newton_iterations(mode, solver, max_iterations);
        // Other evaluations (residuals asked from outside) take the metric fresh.
        self.metric_frozen = false;
        out
    }

    pub(super) fn newton_iterations(
        &mut self,
        mode: Mode,
        solver: RodSolver,
        max_iterations: usize,
    ) -> Result<usize> {
        self.scratch.anderson.reset();
        let tol = match (solver, mode) {
            // Linearised: converged to the bound its one solve is allowed.
            (RodSolver::Linearised, Mode::Dynamic { .. }) => {
                self.options.tolerance.max(LINEARISED_BOUND) * self.beam.length
            }
            _ => self.options.tolerance * self.beam.length,
        };
        // Linearised: also converged in the tangent's energy norm, `δᵀ F δ`
        // below what moving the rod's mass by the bound costs: a stiff
        // stretch's unconverged micrometre is a large force, which the
        // bound alone lets through.
        let energy_bound = match (solver, mode) {
            (RodSolver::Linearised, Mode::Dynamic { cl, .. }) => {
                let reach = LINEARISED_BOUND * self.beam.length;
                cl * self.tube_mass() * reach * reach
            }
            _ => f64::INFINITY,
        };
        let round_off = self.options.tolerance * self.beam.length;
        let mut decrement = f64::INFINITY;
        let mut last = f64::INFINITY;
        let mut ratio = 0.0;
        let mut it = 0;
        let mut shift = 0.0;
        // Whether the last increment came from a factorisation of its own
        // iterate's tangent (only then is a stalled increment round-off).
        let mut fresh = false;
        let mut factored_here = false;
        // The last Newton step's increment, and its ratio to the one before.
        let (mut last_newton, mut newton_growth) = (f64::INFINITY, 0.0);
        loop {
            let refactor = match solver {
                RodSolver::Newton => true,
                RodSolver::Linearised | RodSolver::SingleSolve => {
                    it == 0 || shift > 0.0 || (it >= 2 && ratio > 0.5)
                }
                RodSolver::Lazy { refactor_after } => {
                    !self.factor_valid || it == refactor_after || (it >= 2 && ratio > 0.5)
                }
            };
            // One solve a step: done after the first increment (not after
            // a factorisation that failed, which solved nothing).
            if matches!(mode, Mode::Dynamic { .. })
                && solver == RodSolver::SingleSolve
                && last.is_finite()
            {
                self.close_single_solve()?;
                return Ok(it);
            }
            // Near the round-off floor increments stop shrinking: accept.
            let stalled = fresh && last <= 1e3 * round_off && ratio >= 0.5;
            let done = it > 0 && ((last <= tol && decrement <= energy_bound) || stalled);
            // The dissipation's rotation (but for its stiff stretch, shear
            // and gauge blocks, which always follow) follows the iterates
            // until they are near the step's solution (two Newton steps
            // from the predictor, or within 1e-4 L) and is then held: every
            // solver freezes the bending block at nearly the same rotation,
            // and `H_R` stays positive semi-definite, so the step still
            // only dissipates.
            if last <= METRIC_FREEZE * self.beam.length || (it >= 2 && fresh) {
                self.metric_frozen = true;
            }
            self.evaluate(mode, refactor && !done)?;
            if done || (it > 0 && self.free_residual() <= self.residual_floor) {
                return Ok(it);
            }
            // Diverging: a Newton step (fresh factorisation) four times the
            // last one. (Not a chord step's growth: the first step on a new
            // factorisation may well be larger than the accelerated one
            // before it, and stiff rods failed spuriously on that.)
            if it >= max_iterations || (it > 3 && newton_growth > 4.0 && last > 1e3 * tol) {
                return Err(TubeError::NotConverged {
                    solve: match mode {
                        Mode::Dynamic { .. } => "the rod's step",
                        Mode::Static { .. } => "the rod's static solve",
                    },
                    iterations: it,
                    increment: last,
                    tolerance: tol,
                });
            }
            if refactor {
                let mut factored = self.factor_work(shift, false);
                // Statics: an equilibrium may be a saddle of the (p, n)
                // system alone, e.g. the planar arc under a dead tip moment
                // past a quarter turn, where turning the whole arc about the
                // clamp's axis releases the moment's work. Newton converges
                // to it on the indefinite tangent (`L D Lᵀ` with negative
                // pivots); the shift would only slow it to a crawl.
                if matches!(factored, Err(TubeError::NotPositiveDefinite { .. }))
                    && matches!(mode, Mode::Static { .. })
                    && shift == 0.0
                {
                    factored = self.factor_work(0.0, true);
                }
                match (factored, mode) {
                    (Ok(()), _) => {
                        // Try a quarter of the shift at the next factorisation
                        // (back up by 4 if that is not positive definite):
                        // a shift kept while it slows the iteration would keep
                        // slowing it (Newton turned into a damped descent).
                        shift *= 0.25;
                        if shift < 1e-6 * self.mass_shift() {
                            shift = 0.0;
                        }
                    }
                    (Err(TubeError::NotPositiveDefinite { .. }), _)
                        if shift < 1e12 * self.mass_shift() =>
                    {
                        shift = if shift == 0.0 {
                            self.mass_shift()
                        } else {
                            4.0 * shift
                        };
                        it += 1;
                        ratio = 0.0;
                        continue;
                    }
                    (Err(e), _) => return Err(e),
                }
            }
            fresh = refactor;
            let mut dx = std::mem::take(&mut self.scratch.dx);
            dx.copy_from_slice(&self.scratch.res);
            self.solve_constrained(&mut dx, true);
            if matches!(mode, Mode::Dynamic { .. }) && self.twist_gradient_weight > 0.0 {
                self.add_twist_stiffening(&mut dx);
            }
            decrement = dx
                .iter()
                .zip(&self.scratch.res)
                .map(|(d, r)| d * r)
                .sum::<f64>()
                .abs();
            // Iterations on an older factorisation of this step's own
            // iterates: Anderson-accelerate the fixed point `x + F⁻¹ r(x)`
            // (a new factorisation is a new map). Not on a factorisation
            // from an earlier step: accelerated from a tangent that far
            // off, lazy iterations jumped to other solutions of the step's
            // equations at dt = 0.05 s.
            factored_here |= refactor;
            if matches!(mode, Mode::Dynamic { .. }) && factored_here {
                if refactor {
                    self.scratch.anderson.reset();
                }
                self.scratch
                    .anderson
                    .accelerate(self.x.as_flattened(), &mut dx, &ROW_REACH);
            }
            // Damped Newton in statics: no node's position moves more than a
            // tenth of the length, no director more than a tenth of a radian
            // in one iteration (the derivative rows are no angles: limiting
            // them throttled coarse rods), so a linearisation far from the
            // solution cannot throw the iterate into a loop of the rod.
            let (mut big_axis, mut big_dir): (f64, f64) = (0.0, 0.0);
            let (per, h) = (self.lay.per_node(), self.h);
            for (i, d) in dx.iter().enumerate() {
                match ((i / 3) % per, self.lay.kirchhoff) {
                    (0, _) => big_axis = big_axis.max(d.abs()),
                    // The Kirchhoff director is `h p' / h`.
                    (1, true) => big_dir = big_dir.max(d.abs() / h),
                    (3, false) => big_dir = big_dir.max(d.abs()),
                    _ => {}
                }
            }
            let limit = match mode {
                Mode::Static { .. } => (0.1 * self.beam.length / big_axis)
                    .min(0.1 / big_dir)
                    .min(1.0),
                Mode::Dynamic { .. } => 1.0,
            };
            let mut inc: f64 = 0.0;
            for (i, (xi, d)) in self
                .x
                .as_flattened_mut()
                .iter_mut()
                .zip(dx.iter_mut())
                .enumerate()
            {
                *d *= limit;
                *xi += *d;
                inc = inc.max(ROW_REACH[(i / 3) % 3] * d.abs());
            }
            self.scratch.dx = dx;
            if !inc.is_finite() {
                return Err(TubeError::Diverged { step: self.steps });
            }
            ratio = inc / last;
            last = inc;
            if fresh {
                newton_growth = inc / last_newton;
                last_newton = inc;
            }
            it += 1;
            self.stats.iterations += 1;
        }
    }

    /// The state a single solve reached: its strains and energies (for the
    /// step's energy check and the next step's start), and for the
    /// reactions the linearised residual `r − K Δx` of the step's equations:
    /// zero on the free rows (the linear equations the solve satisfied), the
    /// holders' forces on the held ones. It is the residual a linear model's
    /// exact Newton step leaves, without a second evaluation of the rod's
    /// forces, and nearer the converged step's reactions than the residual
    /// of the unconverged state (tested).
    pub(super) fn close_single_solve(&mut self) -> Result<()> {
        let x = std::mem::take(&mut self.x);
        let whole = self.trial_strains(&x);
        self.x = x;
        if !whole {
            return Err(TubeError::Diverged { step: self.steps });
        }
        let mut closing = std::mem::take(&mut self.scratch.tmp);
        closing.fill(0.0);
        self.for_held(|i| {
            closing[i] = self.scratch.res[i] - self.tangent.row_dot(i, &self.scratch.dx)
        });
        std::mem::swap(&mut self.scratch.res, &mut closing);
        self.scratch.tmp = closing;
        Ok(())
    }

    /// `dx ← (F + w c cᵀ)⁻¹ r` from `dx = F⁻¹ r` (Sherman–Morrison), `w c cᵀ`
    /// the stiffening of a rod twisted between two holders
    /// (`twist_gradient`): the twist at the step's end answers the shape,
    /// and without it in the Jacobian a stiff twist's iterations diverged.
    pub(super) fn add_twist_stiffening(&mut self, dx: &mut [f64]) {
        let mut u = std::mem::take(&mut self.twist_gradient);
        self.for_held(|i| u[i] = 0.0);
        let c = u.clone();
        self.solve_constrained(&mut u, true);
        let w = self.twist_gradient_weight;
        let (cz, cu) = c
            .iter()
            .zip(dx.iter().zip(&u))
            .fold((0.0, 0.0), |(a, b), (ci, (zi, ui))| {
                (a + ci * zi, b + ci * ui)
            });
        let k = w * cz / (1.0 + w * cu);
        if k.is_finite() {
            dx.iter_mut().zip(&u).for_each(|(d, ui)| *d -= k * ui);
        }
        self.twist_gradient = c;
    }

    /// Largest residual entry on the free rows \[N\].
    pub(super) fn free_residual(&mut self) -> f64 {
        let mut r = std::mem::take(&mut self.scratch.dx);
        r.copy_from_slice(&self.scratch.res);
        self.for_held(|i| r[i] = 0.0);
        let m = r.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        self.scratch.dx = r;
        m
    }

    /// A first Levenberg-Marquardt shift: `μ M` with `μ` a thousandth of the
    /// ratio of the largest stiffness to the largest mass on the diagonal.
    pub(super) fn mass_shift(&self) -> f64 {
        let n = self.tangent.order();
        let (mut k, mut m): (f64, f64) = (0.0, 0.0);
        for i in 0..n {
            k = k.max(self.tangent.get(i, i).abs());
            m = m.max(self.mass.get(i, i));
        }
        1e-3 * k / m
    }
}
