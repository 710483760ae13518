//! The rod's Newton iterations: residual, tangent, constraints, the
//! dynamic step and the static solve (see the module docs of [`super`]).

use super::{Layout, RodSolver, RodSupport, RodTube, energy, strain_of};
use crate::Field;
use crate::error::{Result, TubeError};
use crate::model::TubeModel;
use crate::params::SupportKind;
use nalgebra::{Matrix3, Vector3};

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
const LINEARISED_BOUND: f64 = 1e-6;

/// How far from the energy's balance (× the stored energy) a step of
/// [`RodSolver::SingleSolve`] may end before it is taken again.
const SINGLE_SOLVE_BALANCE: f64 = 1e-3;

/// How many times a failed step is halved (down to `dt / 64`): a rod
/// 10⁴× stiffer in stretch than the soft cantilever (a guidewire's ratio)
/// needs sub-steps of 1/64 of 1/60 s through its whip; 16 were not enough.
const MAX_HALVINGS: u32 = 6;

/// Increment (× L) below which a step's Newton iterations hold the
/// dissipation's rotation fixed.
const METRIC_FREEZE: f64 = 1e-4;

/// A residual-and-tangent evaluation at `(x, mode, with_tangent, n, h)`.
type EvaluationPath = fn(&mut RodTube, &[[f64; 3]], Mode, bool, usize, f64) -> Result<()>;

/// What the residual balances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Mode {
    /// The midpoint step, `c_m = 2/dt² + α/dt`.
    Dynamic {
        /// `2/dt² + α/dt`: the tube's own mass, inertia and damping.
        cm: f64,
        /// `2/dt²`: the lumped bodies' mass, inertia only (the tube's
        /// material does not damp what it carries).
        cl: f64,
    },
    /// Statics under `lambda ×` the loads.
    Static { lambda: f64 },
}

/// Flat index of scalar DOF: vector row `r`, component `c`.
#[inline]
fn flat(row: usize, c: usize) -> usize {
    3 * row + c
}

/// How many axis rows (value, `h p'`, `h² p''`) a support holding position holds.
pub(super) fn held_orders(kind: SupportKind) -> usize {
    match kind {
        SupportKind::PaperClamp => 3,
        SupportKind::Fixed => 1,
    }
}

impl RodTube {
    /// Visit the held scalar rows (flat indices).
    ///
    /// The Kirchhoff rod's director is its axis' tangent: holding rotation
    /// holds `h p'` (and for a `PaperClamp` `h² p''`), the rows a held
    /// position already holds for a `PaperClamp` (never visited twice).
    pub(super) fn for_held(&self, mut held: impl FnMut(usize)) {
        let lay = self.lay;
        for s in &self.supports {
            let j = s.node;
            let position = s.holds.holds(Field::Position);
            let orders = held_orders(s.kind);
            if position {
                for k in 0..orders {
                    (0..3).for_each(|c| held(flat(lay.axis(j, k), c)));
                }
            }
            if s.holds.holds(Field::Rotation) {
                if lay.kirchhoff {
                    let first = if position { orders.max(1) } else { 1 };
                    for k in first..orders.max(2) {
                        (0..3).for_each(|c| held(flat(lay.axis(j, k), c)));
                    }
                } else {
                    for k in 0..orders {
                        (0..3).for_each(|c| held(flat(lay.director(j, k), c)));
                    }
                }
            }
        }
    }

    /// Put the held rows of `x` at their targets (the clamp's director is
    /// its frame's third axis, of unit length).
    fn apply_targets(&mut self) {
        let lay = self.lay;
        for s in &self.supports {
            let j = s.node;
            if s.holds.holds(Field::Position) {
                let orders = held_orders(s.kind);
                for k in 0..orders {
                    self.x[lay.axis(j, k)] = s.target[k].into();
                }
            }
            if s.holds.holds(Field::Rotation) {
                let d = s.frame * Vector3::z();
                if lay.kirchhoff {
                    // `h p'` along the clamp's axis, unstretched (as the
                    // Euler-Bernoulli beam's clamp holds the slope);
                    // `h² p'' = h (h n')`.
                    self.x[lay.axis(j, 1)] = (d * self.h).into();
                    if held_orders(s.kind) == 3 {
                        self.x[lay.axis(j, 2)] = (s.director[0] * self.h).into();
                    }
                    continue;
                }
                self.x[lay.director(j, 0)] = d.into();
                if held_orders(s.kind) == 3 {
                    self.x[lay.director(j, 1)] = s.director[0].into();
                    self.x[lay.director(j, 2)] = s.director[1].into();
                }
            }
        }
    }

    /// Residual (into `res`, global, held rows included) and, if asked, the
    /// tangent (into `tangent`) at the iterate `x`; strains into `trial_*`.
    #[cfg(test)]
    pub(super) fn evaluate_public(&mut self, mode: Mode, with_tangent: bool) -> Result<()> {
        self.evaluate(mode, with_tangent)
    }

    fn evaluate(&mut self, mode: Mode, with_tangent: bool) -> Result<()> {
        self.evaluate_through(mode, with_tangent, Self::evaluate_at)
    }

    /// [`RodTube::evaluate`] through the general path for any density (the
    /// isotropic one's dynamic step too), for the tests.
    #[cfg(test)]
    pub(super) fn evaluate_general_public(&mut self, mode: Mode, with_tangent: bool) -> Result<()> {
        self.evaluate_through(mode, with_tangent, Self::evaluate_general)
    }

    /// `path` at the current iterate (taken out of `self` for the call).
    fn evaluate_through(
        &mut self,
        mode: Mode,
        with_tangent: bool,
        path: EvaluationPath,
    ) -> Result<()> {
        let (h, n) = (self.h, self.res.len());
        let x = std::mem::take(&mut self.x);
        let out = path(self, &x, mode, with_tangent, n, h);
        self.x = x;
        out
    }

    fn evaluate_at(
        &mut self,
        x: &[[f64; 3]],
        mode: Mode,
        with_tangent: bool,
        n: usize,
        h: f64,
    ) -> Result<()> {
        if let (Mode::Dynamic { cm, cl }, true) = (mode, self.density.isotropic) {
            return self.evaluate_isotropic(x, cm, cl, with_tangent, n, h);
        }
        self.evaluate_general(x, mode, with_tangent, n, h)
    }

    /// Residual and tangent per quadrature point through the density's
    /// strain slots, its discrete gradient and Hessians.
    fn evaluate_general(
        &mut self,
        x: &[[f64; 3]],
        mode: Mode,
        with_tangent: bool,
        n: usize,
        h: f64,
    ) -> Result<()> {
        if with_tangent {
            self.tangent.fill_zero();
        }
        // Loads and inertia.
        let (lambda, half) = match mode {
            Mode::Dynamic { cm, cl } => {
                // Inertia in increment form: `M (x₁ - x₀)` is small, so
                // no cancellation between two large terms.
                for ((d, a), b) in self
                    .moved
                    .iter_mut()
                    .zip(x.as_flattened())
                    .zip(self.x_start.as_flattened())
                {
                    *d = a - b;
                }
                let mut tmp = std::mem::take(&mut self.tmp);
                self.mass_apply(&self.moved, &mut tmp);
                self.tmp = tmp;
                let blend = if self.load_changed { 0.5 } else { 0.0 };
                let (l, lp) = (self.load.as_flattened(), self.load_prev.as_flattened());
                for i in 0..n {
                    let f = (1.0 - blend) * l[i] + blend * lp[i];
                    self.res[i] = f + self.rhs[i] - cm * self.tmp[i];
                }
                for &(i, m) in &self.lumped {
                    self.res[i] += (cm - cl) * m * self.moved[i];
                }
                if with_tangent {
                    self.tangent.add_scaled(&self.mass, cm);
                    for &(i, m) in &self.lumped {
                        self.tangent.add(i, i, (cl - cm) * m);
                    }
                }
                (1.0, 0.5)
            }
            Mode::Static { lambda } => {
                let l = self.load.as_flattened();
                for i in 0..n {
                    self.res[i] = lambda * l[i];
                }
                (lambda, 1.0)
            }
        };
        let nelt = self.beam.elements;
        let density = self.density;
        let tq = self.torque_density * lambda;
        // The step's `dt` from `cl = 2/dt²` (a halved step has its own).
        let damp = match mode {
            Mode::Dynamic { cl, .. } => self.dissipation_factor((2.0 / cl).sqrt()),
            Mode::Static { .. } => 0.0,
        };
        let mut local = [[0.0_f64; 36]; 36];
        let mut hs = energy::Hessian {
            blocks: [[Matrix3::zeros(); 3]; 3],
        };
        // The strain slots in use (the Kirchhoff rod's `n` slot stays zero)
        // and the element matrix' size.
        let slots = self.lay.slots();
        let size = 6 * self.lay.per_node();
        for e in 0..nelt {
            if with_tangent {
                local
                    .iter_mut()
                    .take(size)
                    .for_each(|r| r[..size].fill(0.0));
            }
            for q in 0..self.quad.len() {
                let qp = self.quad[q];
                let idx = e * self.quad.len() + q;
                let y1 = strain_of(self.lay, x, e, &qp);
                let collapsed = || TubeError::Diverged { step: self.steps };
                let psi1 = density.value(&y1).ok_or_else(collapsed)?;
                // The Hessian goes into `hs` (kept across points: no copies
                // of its 81 entries).
                let (mut g, n_load) = match mode {
                    Mode::Dynamic { .. } => {
                        let (y0, psi0) = (&self.strain[idx], self.psi[idx]);
                        let g = density
                            .discrete_terms(y0, psi0, &y1, psi1, h, with_tangent.then_some(&mut hs))
                            .ok_or_else(collapsed)?;
                        let mid = [0, 1, 2].map(|i| (y0[i] + y1[i]) * 0.5);
                        (g, self.lay.director_of(&mid))
                    }
                    Mode::Static { .. } if with_tangent => {
                        hs.blocks = [[Matrix3::zeros(); 3]; 3];
                        let g = density
                            .gradient_adding_hessian(&y1, 1.0, &mut hs)
                            .ok_or_else(collapsed)?;
                        (g, self.lay.director_of(&y1))
                    }
                    Mode::Static { .. } => {
                        let (_, g) = density.gradient(&y1).ok_or_else(collapsed)?;
                        (g, self.lay.director_of(&y1))
                    }
                };
                // Controlled dissipation `χ/2 H_R Δy` (see `RodOptions::dissipation`):
                // the rest Hessian turned with the section, `H_R = R H₀ Rᵀ`, so
                // a rigid rotation of any section dissipates nothing.
                let dissipates = matches!(mode, Mode::Dynamic { .. }) && damp > 0.0;
                if dissipates {
                    let y0 = &self.strain[idx];
                    // The shear-rigid rod's stretch block `EA t tᵀ` always
                    // follows the iterate: turned by a frozen rotation, a
                    // chord turning rigidly would feel `EA` times the
                    // rotation's error (a steel rod's swing at 60 Hz lost a
                    // third of its period so).
                    if !self.metric_frozen || self.lay.kirchhoff {
                        let d = self.lay.director_of(y0) + self.lay.director_of(&y1);
                        let r = crate::geometry::smallest_turn(&self.rest_tangent, &d).into_inner();
                        let rest = &self.rest_hessian.blocks;
                        let turned = &mut self.metric[idx];
                        for &(a, c) in &self.metric_blocks {
                            if !self.metric_frozen || (a, c) == (0, 0) {
                                turned[a][c] = r * rest[a][c] * r.transpose();
                            }
                        }
                    }
                    let hr = &self.metric[idx];
                    let dy = [0, 1, 2].map(|i| y1[i] - y0[i]);
                    for &(a, c) in &self.metric_blocks {
                        g[a] += hr[a][c] * dy[c] * damp;
                    }
                }
                self.trial_strain[idx] = y1;
                self.trial_psi[idx] = psi1;
                if density.isotropic {
                    self.trial_stretch[idx] = super::isotropic::stretch_energy(&y1[0]);
                }
                let wh = qp.weight * h;
                // A distributed torque turns the director (the Kirchhoff
                // rod's is its tangent, in the slot `a`).
                let (tg, tk) = torque_force(tq, &n_load);
                let dslot = if self.lay.kirchhoff { 0 } else { 1 };
                g[dslot] -= tg;
                let shape = ElementShape::at(self.lay, &qp.value, &qp.d1, &qp.d2);
                let per = self.lay.per_node();
                for l in 0..shape.rows() {
                    let f = shape.combine(l, &g) * wh;
                    let row = per * e + l;
                    for c in 0..3 {
                        self.res[flat(row, c)] -= f[c];
                    }
                }
                if with_tangent {
                    hs.blocks[dslot][dslot] += tk * half;
                    if dissipates {
                        let hr = &self.metric[idx];
                        for &(a, c) in &self.metric_blocks {
                            hs.blocks[a][c] += hr[a][c] * damp;
                        }
                    }
                    for &a in slots {
                        for &c in slots {
                            hs.blocks[a][c] *= wh;
                        }
                    }
                    shape.accumulate(&mut local, &hs.blocks);
                }
            }
            if with_tangent {
                scatter(&mut self.tangent, self.lay, e, &local);
            }
        }
        self.point_torques(x, mode, with_tangent, h, lambda, half);
        Ok(())
    }

    /// Point torques turn the director at their points (the Kirchhoff
    /// rod's director is `p'`: through the axis rows and `N'/h`), at the
    /// step's middle; `lambda` scales them (statics), `half` is the
    /// tangent's weight of the midpoint.
    pub(super) fn point_torques(
        &mut self,
        x: &[[f64; 3]],
        mode: Mode,
        with_tangent: bool,
        h: f64,
        lambda: f64,
        half: f64,
    ) {
        let lay = self.lay;
        for i in 0..self.torques.len() {
            let pt = self.torques[i];
            let nb = if lay.kirchhoff {
                crate::basis::first_derivatives(pt.xi).map(|v| v / h)
            } else {
                crate::basis::values(pt.xi)
            };
            let row_of = |k: usize| {
                let (j, kk) = (pt.element + k / 3, k % 3);
                if lay.kirchhoff {
                    lay.axis(j, kk)
                } else {
                    lay.director(j, kk)
                }
            };
            let mut n = Vector3::zeros();
            for k in 0..6 {
                let row = row_of(k);
                let q = Vector3::from(x[row]);
                n += match mode {
                    Mode::Dynamic { .. } => (q + Vector3::from(self.x_start[row])) * (0.5 * nb[k]),
                    Mode::Static { .. } => q * nb[k],
                };
            }
            let (tg, tk) = torque_force(pt.torque * lambda, &n);
            for k in 0..6 {
                let row = row_of(k);
                for c in 0..3 {
                    self.res[flat(row, c)] += tg[c] * nb[k];
                }
            }
            if with_tangent {
                // The director's slot: the Kirchhoff rod's `a = p'` (through
                // `N'/h`), the Cosserat rod's `n` (through `N`).
                let zero = [0.0; 6];
                let (slot, shape) = if lay.kirchhoff {
                    (0, ElementShape::at(lay, &zero, &nb, &zero))
                } else {
                    (1, ElementShape::at(lay, &nb, &zero, &zero))
                };
                let mut blocks = [[Matrix3::zeros(); 3]; 3];
                blocks[slot][slot] = tk * half;
                let mut local = [[0.0_f64; 36]; 36];
                shape.accumulate(&mut local, &blocks);
                scatter(&mut self.tangent, lay, pt.element, &local);
            }
        }
    }

    /// Factor the current tangent (plus `shift × M`) with the held rows
    /// made identity; `indefinite` accepts negative pivots (not near zero).
    fn factor_work(&mut self, shift: f64, indefinite: bool) -> Result<()> {
        let mut work = std::mem::replace(&mut self.work, crate::banded::SymBand::zeros(0, 0));
        work.copy_from(&self.tangent);
        if shift != 0.0 {
            work.add_scaled(&self.mass, shift);
        }
        self.for_held(|i| work.hold(i));
        self.work = work;
        self.factor_valid = false;
        self.factor.refactor(&self.work, "F_rod", indefinite)?;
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
    fn newton(&mut self, mode: Mode, solver: RodSolver, max_iterations: usize) -> Result<usize> {
        let out = self.newton_iterations(mode, solver, max_iterations);
        // Other evaluations (residuals asked from outside) take the metric fresh.
        self.metric_frozen = false;
        out
    }

    fn newton_iterations(
        &mut self,
        mode: Mode,
        solver: RodSolver,
        max_iterations: usize,
    ) -> Result<usize> {
        self.anderson.reset();
        let tol = match (solver, mode) {
            // Linearised: converged to the bound its one solve is allowed.
            (RodSolver::Linearised, Mode::Dynamic { .. }) => {
                self.options.tolerance.max(LINEARISED_BOUND) * self.beam.length
            }
            _ => self.options.tolerance * self.beam.length,
        };
        // Linearised: also converged in the tangent's energy norm, `δᵀ F δ`
        // below what moving the rod's mass by the bound costs: a stiff
        // stretch's unconverged micrometre is a large force (the bound
        // alone left a steel rod's swing 18 % fast at 60 Hz).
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
            // The dissipation's rotation (but for the shear-rigid rod's
            // stretch block) follows the iterates until they
            // are near the step's solution (two Newton steps from the
            // predictor, or within 1e-4 L) and is then held: the remaining
            // iterations solve a problem whose tangent is exact (quadratic
            // convergence), every solver freezes it at nearly the same
            // rotation, and `H_R` stays positive semi-definite, so the step
            // still only dissipates.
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
            let mut dx = std::mem::take(&mut self.dx);
            dx.copy_from_slice(&self.res);
            self.solve_constrained(&mut dx, true);
            decrement = dx
                .iter()
                .zip(&self.res)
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
                    self.anderson.reset();
                }
                self.anderson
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
            self.dx = dx;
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
    fn close_single_solve(&mut self) -> Result<()> {
        let x = std::mem::take(&mut self.x);
        let whole = self.trial_strains(&x);
        self.x = x;
        if !whole {
            return Err(TubeError::Diverged { step: self.steps });
        }
        let mut closing = std::mem::take(&mut self.tmp);
        closing.fill(0.0);
        self.for_held(|i| closing[i] = self.res[i] - self.tangent.row_dot(i, &self.dx));
        std::mem::swap(&mut self.res, &mut closing);
        self.tmp = closing;
        Ok(())
    }

    /// Largest residual entry on the free rows \[N\].
    fn free_residual(&mut self) -> f64 {
        let mut r = std::mem::take(&mut self.dx);
        r.copy_from_slice(&self.res);
        self.for_held(|i| r[i] = 0.0);
        let m = r.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        self.dx = r;
        m
    }

    /// A first Levenberg-Marquardt shift: `μ M` with `μ` a thousandth of the
    /// ratio of the largest stiffness to the largest mass on the diagonal.
    fn mass_shift(&self) -> f64 {
        let n = self.tangent.order();
        let (mut k, mut m): (f64, f64) = (0.0, 0.0);
        for i in 0..n {
            k = k.max(self.tangent.get(i, i).abs());
            m = m.max(self.mass.get(i, i));
        }
        1e-3 * k / m
    }

    /// One step (see the module docs): the midpoint step of the axis and
    /// director, then the base frame, the twist's loads and targets and its
    /// linear step. A midpoint step whose Newton iterations fail is split in
    /// two halves (up to 64 sub-steps), each energy-consistent, before the
    /// step gives up with the state unchanged.
    pub(super) fn step_dynamic(&mut self) -> Result<()> {
        let dt = self.beam.newmark.dt;
        // Loads set again to what they were (loads re-applied unchanged, a
        // restored snapshot's) are no change: the energy check stays on.
        if self.load_changed && self.load == self.load_prev {
            self.load_changed = false;
        }
        self.x_saved.copy_from_slice(&self.x);
        self.v_saved.copy_from_slice(&self.v);
        self.v_mid_saved.copy_from_slice(&self.v_mid);
        self.strains_saved.0.copy_from_slice(&self.strain);
        self.strains_saved.1.copy_from_slice(&self.psi);
        self.strains_saved.2.copy_from_slice(&self.stretch);
        // Whether the step's energy may only fall, decided before any
        // halving (a halved step holds its supports where they are, which
        // reads as driven).
        let check = !self.load_changed && !self.is_driven();
        let base = self.base;
        for (saved, now) in
            self.twist_saved
                .iter_mut()
                .zip([&self.twist.x, &self.twist.v, &self.twist.a])
        {
            saved.copy_from_slice(now);
        }
        let stepped = self.advance(dt, 0, check).and_then(|()| {
            self.transport_base();
            self.update_twist_loads();
            self.update_twist_targets();
            // The frames and the twist from a finite axis are finite, unless
            // a frame went wrong (as nalgebra's `rotation_between` once made
            // them): a step that would publish a NaN frame fails as diverged.
            let finite = self.twist.step() && self.base.matrix().iter().all(|v| v.is_finite());
            if finite {
                Ok(())
            } else {
                Err(TubeError::Diverged {
                    step: self.steps + 1,
                })
            }
        });
        if let Err(e) = stepped {
            // The state as before the step.
            self.base = base;
            for (saved, now) in self.twist_saved.iter().zip([
                &mut self.twist.x,
                &mut self.twist.v,
                &mut self.twist.a,
            ]) {
                now.copy_from_slice(saved);
            }
            self.x.copy_from_slice(&self.x_saved);
            self.v.copy_from_slice(&self.v_saved);
            self.v_mid.copy_from_slice(&self.v_mid_saved);
            self.factor_valid = false;
            self.strain.copy_from_slice(&self.strains_saved.0);
            self.psi.copy_from_slice(&self.strains_saved.1);
            self.stretch.copy_from_slice(&self.strains_saved.2);
            return Err(e);
        }
        self.store_residual();
        if self.load_changed {
            self.load_prev.copy_from_slice(&self.load);
            self.load_changed = false;
        }
        self.time += dt;
        self.steps += 1;
        Ok(())
    }

    /// `dt` of midpoint steps, halved on failure down to `dt / 64`
    /// (`MAX_HALVINGS`). A
    /// halved step moves the held rows part of the way: their targets go
    /// from where they are to where they are prescribed linearly over the
    /// step (a target jumped to in the first half would strain the rod as
    /// much as in one step).
    fn advance(&mut self, dt: f64, depth: u32, check: bool) -> Result<()> {
        let Err(e) = self.midpoint(dt, check) else {
            return Ok(());
        };
        if depth >= MAX_HALVINGS {
            return Err(e);
        }
        let end = std::mem::take(&mut self.support_scratch);
        let mut end = end;
        end.clear();
        end.extend_from_slice(&self.supports);
        let start: Vec<RodSupport> = self.supports.iter().map(|s| self.support_now(s)).collect();
        let r = (|| {
            self.interpolate_supports(&start, &end, 0.5);
            self.advance(0.5 * dt, depth + 1, check)?;
            self.supports.copy_from_slice(&end);
            self.advance(0.5 * dt, depth + 1, check)
        })();
        self.supports.copy_from_slice(&end);
        self.support_scratch = end;
        r
    }

    /// A support holding node `s.node` where it is now.
    fn support_now(&self, s: &RodSupport) -> RodSupport {
        let j = s.node;
        let row = |r: usize| Vector3::from(self.x[r]);
        let [n, n1, n2] = self.director_rows_at(&self.x, j);
        let turn = crate::geometry::smallest_turn(&(s.frame * Vector3::z()), &n);
        RodSupport {
            target: [0, 1, 2].map(|k| row(self.lay.axis(j, k))),
            frame: turn * s.frame,
            director: [n1, n2],
            ..*s
        }
    }

    /// Supports `f` of the way from `start` to `end`.
    fn interpolate_supports(&mut self, start: &[RodSupport], end: &[RodSupport], f: f64) {
        let lerp = |a: Vector3<f64>, b: Vector3<f64>| a + (b - a) * f;
        for ((s, a), b) in self.supports.iter_mut().zip(start).zip(end) {
            for k in 0..3 {
                s.target[k] = lerp(a.target[k], b.target[k]);
            }
            for k in 0..2 {
                s.director[k] = lerp(a.director[k], b.director[k]);
            }
            s.frame = a.frame.slerp(&b.frame, f);
        }
    }

    /// One midpoint step of length `dt` of the axis and director; on
    /// failure the state is as before.
    ///
    /// [`RodSolver::Linearised`] iterates to `LINEARISED_BOUND` only, then
    /// checks the step's energy where it must not rise (`check`: constant
    /// loads, nothing driven, as the whole step decided before any halving:
    /// `T + U - fᵀx` of the axis and director may only fall, by the damping
    /// and the controlled dissipation). A linearised step that raised it is
    /// taken again with Newton iterations to the tolerance: the loosely
    /// converged step's error is bounded by the energy it may not create.
    ///
    /// [`RodSolver::SingleSolve`] stops after one solve, with the same
    /// check, and is taken again as `Linearised` (and that, if it fails the
    /// check too, with Newton); a step it cannot check (driven) iterates as
    /// `Linearised`.
    fn midpoint(&mut self, dt: f64, check: bool) -> Result<()> {
        let solver = match self.options.solver {
            RodSolver::SingleSolve if !check => RodSolver::Linearised,
            s => s,
        };
        let check = check && matches!(solver, RodSolver::Linearised | RodSolver::SingleSolve);
        if !check {
            return self.midpoint_with(dt, solver);
        }
        let (h0, _) = self.axis_energy();
        self.v_start.copy_from_slice(&self.v);
        self.v_mid_start.copy_from_slice(&self.v_mid);
        // A one-solve step that raised the energy is taken again with the
        // linearised solver (one factorisation, a few solves), checked the
        // same way, and only then with Newton.
        let mut solver = solver;
        loop {
            self.midpoint_with(dt, solver)?;
            let (h1, stored) = self.axis_energy();
            let slack = 1e-9 * (h0.abs() + stored) + 1e-15;
            // One solve: the energy's balance too, `H₀ - H₁` against what
            // the dissipation took. A stiff rod's one solve can leave its
            // stretch off by several times the physical one, its energy
            // within the one-sided check (the dissipation hides it) and
            // its swing's period 1 % short.
            let balanced = solver != RodSolver::SingleSolve
                || (h0 - h1 - self.dissipated(dt)).abs() <= SINGLE_SOLVE_BALANCE * stored + slack;
            if h1.is_finite() && h1 <= h0 + slack && balanced {
                return Ok(());
            }
            // Undo (the strains' swap too) and iterate.
            self.x.copy_from_slice(&self.x_start);
            self.v.copy_from_slice(&self.v_start);
            self.v_mid.copy_from_slice(&self.v_mid_start);
            std::mem::swap(&mut self.strain, &mut self.trial_strain);
            std::mem::swap(&mut self.psi, &mut self.trial_psi);
            std::mem::swap(&mut self.stretch, &mut self.trial_stretch);
            self.stats.linearised_retries += 1;
            if solver != RodSolver::SingleSolve {
                return self.midpoint_with(dt, RodSolver::Newton);
            }
            solver = RodSolver::Linearised;
        }
    }

    /// What the step's dissipation took \[J\]: the controlled dissipation's
    /// `damp Δyᵀ H_R Δy` over the points (the metric of the step's last
    /// evaluation, the strains' change since the step's start; the
    /// isotropic bending's `2 damp · ½ Δxᵀ K_b Δx`) and the mass damping's
    /// `α dt v̄ᵀ M v̄` on the tube's own mass.
    fn dissipated(&self, dt: f64) -> f64 {
        let damp = self.dissipation_factor(dt);
        let mut d = 0.0;
        if damp > 0.0 {
            let nq = self.quad.len();
            for e in 0..self.beam.elements {
                for (q, qp) in self.quad.iter().enumerate() {
                    let idx = e * nq + q;
                    let (y1, y0) = (&self.strain[idx], &self.trial_strain[idx]);
                    let dy = [0, 1, 2].map(|i| y1[i] - y0[i]);
                    let hr = &self.metric[idx];
                    let mut sum = 0.0;
                    if self.density.isotropic {
                        sum += dy[0].dot(&(hr[0][0] * dy[0]));
                    } else {
                        for &(a, c) in &self.metric_blocks {
                            sum += dy[a].dot(&(hr[a][c] * dy[c]));
                        }
                    }
                    d += qp.weight * self.h * damp * sum;
                }
            }
            // The isotropic bending's share is in its constant matrix.
            if let Some(b) = self
                .density
                .isotropic
                .then_some(())
                .and(self.bending.as_ref())
            {
                let (x, x0) = (&self.x, &self.x_start);
                let step = |i: usize| [0, 1, 2].map(|c| x[i][c] - x0[i][c]);
                d += 2.0 * damp * b.energy_of(step);
            }
        }
        // The mass damping acts on the tube's own mass, not on what it carries.
        let alpha = self.beam.material.mass_damping;
        if alpha > 0.0 {
            let v = self.v_mid.as_flattened();
            let carried: f64 = self.lumped.iter().map(|&(i, m)| m * v[i] * v[i]).sum();
            d += alpha * dt * (2.0 * self.kinetic_of(&self.v_mid) - carried);
        }
        d
    }

    /// `(T + U - fᵀx, T + U)` of the axis and director (the twist is a
    /// linear system of its own) \[J\].
    fn axis_energy(&self) -> (f64, f64) {
        let stored = self.kinetic_axis() + self.elastic_axis();
        (stored - (self.load_work() - self.twist.load_work()), stored)
    }

    fn midpoint_with(&mut self, dt: f64, solver: RodSolver) -> Result<()> {
        let alpha = self.beam.material.mass_damping;
        let cl = 2.0 / (dt * dt);
        let cm = cl + alpha / dt;
        self.x_start.copy_from_slice(&self.x);
        if let Some(b) = self.bending.as_mut() {
            b.invalidate(false);
        }
        let mut rhs = std::mem::take(&mut self.rhs);
        self.mass_apply(self.v.as_flattened(), &mut rhs);
        self.rhs = rhs;
        self.rhs.iter_mut().for_each(|r| *r *= 2.0 / dt);
        // Predict with the last step's mean velocity: the velocity of a
        // DOF with next to no inertia (the director's derivatives) flips
        // sign every step under the midpoint rule, its mean does not. The
        // shear-rigid rod's rows turn on with it (`predict_turning`): on
        // the soft cantilever at 0.05 s one solve a step then retakes 9
        // steps of 400 instead of 94 (linearised: 3–10 % fewer iterations;
        // the curvature rod's factorisations 2.9 → 3.5 a step at 0.05 s).
        if self.lay.kirchhoff {
            self.predict_turning(dt);
        } else {
            for (x, v) in self.x.iter_mut().zip(&self.v_mid) {
                for c in 0..3 {
                    x[c] += dt * v[c];
                }
            }
        }
        self.apply_targets();
        let max = self.options.max_iterations;
        match self.newton(Mode::Dynamic { cm, cl }, solver, max) {
            Ok(it) => self.stats.last_iterations = it,
            Err(e) => {
                self.x.copy_from_slice(&self.x_start);
                self.factor_valid = false;
                return Err(e);
            }
        }
        for i in 0..self.x.len() {
            for c in 0..3 {
                let mean = (self.x[i][c] - self.x_start[i][c]) / dt;
                self.v_mid[i][c] = mean;
                self.v[i][c] = 2.0 * mean - self.v[i][c];
            }
        }
        // A held row moves as prescribed: its velocity is the step's mean.
        // (The midpoint rule's `2 mean - v` would ring between 0 and twice
        // the speed of a target that starts moving, and the consistent mass
        // hands that to the free neighbours.)
        let mut held = std::mem::take(&mut self.held_scratch);
        held.clear();
        self.for_held(|i| held.push(i));
        for &i in &held {
            self.v[i / 3][i % 3] = self.v_mid[i / 3][i % 3];
        }
        self.held_scratch = held;
        std::mem::swap(&mut self.strain, &mut self.trial_strain);
        std::mem::swap(&mut self.psi, &mut self.trial_psi);
        std::mem::swap(&mut self.stretch, &mut self.trial_stretch);
        Ok(())
    }

    /// The shear-rigid rod's predictor: each node's derivative rows and
    /// each element's chord turned on by the rotation they made over the
    /// last step, and changed in that turning frame as they changed over
    /// it (`Q (2 y₁ - Q y₀)`, `Q` the smallest rotation from `y₀` to `y₁`
    /// of the tangent or chord), the positions summed from the first
    /// node's linear prediction along the chords. A steady rigid rotation
    /// is predicted exactly. Linear extrapolation of the rows instead
    /// stretches a turning rod by `θ²/2` for a turn `θ` a step, which the
    /// stiff stretch then answers with a large, strongly nonlinear force.
    fn predict_turning(&mut self, dt: f64) {
        let per = self.lay.per_node();
        let nodes = self.beam.elements + 1;
        let prev = |x: &[f64; 3], v: &[f64; 3]| {
            Vector3::new(x[0] - dt * v[0], x[1] - dt * v[1], x[2] - dt * v[2])
        };
        let turn_on =
            |q: &Matrix3<f64>, y0: Vector3<f64>, y1: Vector3<f64>| q * (y1 * 2.0 - q * y0);
        // Chords first (from the unchanged positions), into `lanes`.
        for j in 0..nodes - 1 {
            let (r0, r1) = (per * j, per * (j + 1));
            let c1 = Vector3::from(self.x[r1]) - Vector3::from(self.x[r0]);
            let c0 = prev(&self.x[r1], &self.v_mid[r1]) - prev(&self.x[r0], &self.v_mid[r0]);
            let q = crate::geometry::smallest_turn(&c0, &c1).into_inner();
            self.lanes[j] = turn_on(&q, c0, c1).into();
        }
        for j in 0..nodes {
            let r = per * j;
            let (a1, b1) = (Vector3::from(self.x[r + 1]), Vector3::from(self.x[r + 2]));
            let a0 = prev(&self.x[r + 1], &self.v_mid[r + 1]);
            let b0 = prev(&self.x[r + 2], &self.v_mid[r + 2]);
            let q = crate::geometry::smallest_turn(&a0, &a1).into_inner();
            self.x[r + 1] = turn_on(&q, a0, a1).into();
            self.x[r + 2] = turn_on(&q, b0, b1).into();
        }
        let mut p = Vector3::from(self.x[0]) + Vector3::from(self.v_mid[0]) * dt;
        self.x[0] = p.into();
        for j in 1..nodes {
            p += Vector3::from(self.lanes[j - 1]);
            self.x[per * j] = p.into();
        }
    }

    fn store_residual(&mut self) {
        for (row, r) in self.last_residual.iter_mut().zip(self.res.chunks_exact(3)) {
            row.copy_from_slice(r);
        }
    }

    /// Carry the base frame to the new tangent at `s = 0` by the smallest rotation.
    fn transport_base(&mut self) {
        let t_new = self.director_rows_at(&self.x, 0)[0].normalize();
        let t_old = self.base * Vector3::z();
        self.base = crate::geometry::smallest_turn(&t_old, &t_new) * self.base;
    }

    /// The twist parts `τ · t` of the torque loads at the current shape.
    pub(super) fn update_twist_loads(&mut self) {
        if self.torques.is_empty() && self.torque_density == Vector3::zeros() {
            return;
        }
        self.twist.before_load_change();
        self.twist.load.iter_mut().for_each(|r| *r = [0.0]);
        let h = self.h;
        for i in 0..self.torques.len() {
            let pt = self.torques[i];
            let d = self.field_rows(&self.x, 1, pt.element, pt.xi)[0].normalize();
            let nb = crate::basis::values(pt.xi);
            for k in 0..6 {
                self.twist.load[3 * pt.element + k][0] += nb[k] * pt.torque.dot(&d);
            }
        }
        if self.torque_density != Vector3::zeros() {
            for e in 0..self.beam.elements {
                for q in 0..self.quad.len() {
                    let (w, nb) = (self.quad[q].weight, self.quad[q].value);
                    let d = self
                        .lay
                        .director_of(&self.strain[e * self.quad.len() + q])
                        .normalize();
                    for k in 0..6 {
                        self.twist.load[3 * e + k][0] +=
                            w * h * nb[k] * self.torque_density.dot(&d);
                    }
                }
            }
        }
    }

    /// Twist targets of the clamps: the angle from the parallel-transported
    /// frame to the clamp frame about the axis, unwrapped to the nearest
    /// turn of the current twist (so a spinning instrument winds it up).
    fn update_twist_targets(&mut self) {
        for i in 0..self.supports.len() {
            let s = self.supports[i];
            if !s.holds.holds(Field::Rotation) {
                continue;
            }
            let sj = (s.node as f64 * self.h).min(self.beam.length);
            let (_, t, r) = self.bishop_at(sj);
            let cx = s.frame * Vector3::x();
            let cx = (cx - t * t.dot(&cx)).normalize();
            let psi = t.dot(&r.cross(&cx)).atan2(r.dot(&cx));
            let current = self.twist.x[3 * s.node][0];
            let tau = std::f64::consts::TAU;
            let target = current + (psi - current + std::f64::consts::PI).rem_euclid(tau)
                - std::f64::consts::PI;
            if let Some(hd) = self.twist.held.iter_mut().find(|hd| hd.0 == 3 * s.node) {
                hd.1 = [target];
            }
        }
    }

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
    fn leave_unstable_equilibria(&mut self) -> Result<()> {
        let mode = Mode::Static { lambda: 1.0 };
        let mut v = vec![0.0; 3 * self.x.len()];
        for attempt in 0..=4 {
            self.evaluate(mode, true)?;
            let mut work = std::mem::replace(&mut self.work, crate::banded::SymBand::zeros(0, 0));
            work.copy_from(&self.tangent);
            self.for_held(|i| work.hold(i));
            self.work = work;
            self.factor_valid = false;
            self.factor.refactor(&self.work, "F_rod", true)?;
            self.unstable = self.factor.negative_pivots();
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
    fn static_energy(&self) -> f64 {
        let nq = self.quad.len();
        let mut u = 0.0;
        for e in 0..self.beam.elements {
            for (q, qp) in self.quad.iter().enumerate() {
                u += qp.weight * self.h * self.trial_psi[e * nq + q];
            }
        }
        u - (self.load_work() - self.twist.load_work())
    }

    /// Damped Newton steps `(K + μ M) Δx = r` that the energy must accept,
    /// `μ` quartered after each accepted step and quadrupled after a
    /// rejected one (at least what makes `K + μ M` positive definite): from
    /// beside a saddle down to the minimum past it, Newton's method near
    /// it. (The continuation's `μ` follows the residual, which grows while
    /// the iterate leaves a saddle: it crept.)
    fn descend(&mut self) -> Result<()> {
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
            let mut dx = std::mem::take(&mut self.dx);
            dx.copy_from_slice(&self.res);
            self.solve_constrained(&mut dx, true);
            saved.copy_from_slice(&self.x);
            let mut inc: f64 = 0.0;
            for (xi, d) in self.x.as_flattened_mut().iter_mut().zip(&dx) {
                *xi += d;
                inc = inc.max(d.abs());
            }
            self.dx = dx;
            self.stats.iterations += 1;
            let trial = self.evaluate(mode, true).map(|()| self.static_energy());
            match trial {
                Ok(e) if e.is_finite() && e <= energy + 1e-12 * energy.abs() => {
                    energy = e;
                    last = inc;
                    if mu == 0.0 && inc <= tol {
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
    fn load_path(&mut self, continue_at_end: bool) -> Result<()> {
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
    fn stiffness_path(&mut self) -> Result<()> {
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
    fn continuation(&mut self) -> Result<()> {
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
            let mut dx = std::mem::take(&mut self.dx);
            dx.copy_from_slice(&self.res);
            self.solve_constrained(&mut dx, true);
            last = 0.0;
            for (xi, d) in self.x.as_flattened_mut().iter_mut().zip(&dx) {
                *xi += d;
                last = last.max(d.abs());
            }
            self.dx = dx;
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

/// Generalised force of a torque `τ` on the director `n` (`δW = τ · (d ×
/// δd)`: `g = (τ × d)/|n|` on `n`) and the symmetric part of its negative
/// derivative, `(u dᵀ + d uᵀ)/|n|²` with `u = τ × d` (exact in a plane,
/// where the derivative is symmetric).
pub(super) fn torque_force(tau: Vector3<f64>, a: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    if tau == Vector3::zeros() {
        return (Vector3::zeros(), Matrix3::zeros());
    }
    let l = a.norm();
    let t = a / l;
    let u = tau.cross(&t);
    let k = (u * t.transpose() + t * u.transpose()) / (l * l);
    (u / l, k)
}

/// How the vector rows of an element enter the strain `(a, n, m)` at one
/// point. Cosserat, 12 rows (per node: axis `p`, `h p'`, `h² p''`, director
/// `n`, `h n'`, `h² n''`): axis rows through `a = p'` with `N'/h`, director
/// rows through `n` with `N` and `m = n'` with `N'/h`. Kirchhoff, 6 rows
/// (the axis'): through `a = n = p'` with `N'/h` and `m = p''` with `N''/h²`,
/// on the strain reduced to the slots `a` and `m` ([`reduce_gradient`]).
struct ElementShape {
    kirchhoff: bool,
    value: [f64; 6],
    d1: [f64; 6],
    d2: [f64; 6],
}

impl ElementShape {
    fn at(lay: Layout, value: &[f64; 6], d1: &[f64; 6], d2: &[f64; 6]) -> Self {
        Self {
            kirchhoff: lay.kirchhoff,
            value: *value,
            d1: *d1,
            d2: *d2,
        }
    }

    /// Local vector rows.
    #[inline]
    fn rows(&self) -> usize {
        if self.kirchhoff { 6 } else { 12 }
    }

    /// `(field, basis index)` of local row `l`.
    #[inline]
    fn split(&self, l: usize) -> (usize, usize) {
        if self.kirchhoff {
            (0, l)
        } else {
            ((l % 6) / 3, 3 * (l / 6) + l % 3)
        }
    }

    /// `Σ_slot coef · g[slot]` for local row `l`.
    #[inline]
    fn combine(&self, l: usize, g: &[Vector3<f64>; 3]) -> Vector3<f64> {
        let [(sa, ca), (sb, cb)] = self.slots(l);
        g[sa] * ca + g[sb] * cb
    }

    /// The slots `(slot, coefficient)` of local row `l` (unused entries 0).
    #[inline]
    fn slots(&self, l: usize) -> [(usize, f64); 2] {
        match (self.kirchhoff, self.split(l)) {
            (true, (_, b)) => [(0, self.d1[b]), (2, self.d2[b])],
            (false, (0, b)) => [(0, self.d1[b]), (0, 0.0)],
            (false, (_, b)) => [(1, self.value[b]), (2, self.d1[b])],
        }
    }

    /// Add `Bᵀ H B` of this point to the element matrix `local` (lower
    /// triangle, flat element index `3 l + c`): first each row's
    /// `Σ_slot coef · H[slot][·]`, then each pair of rows from those (a
    /// third of the block products of summing over slot pairs).
    fn accumulate(&self, local: &mut [[f64; 36]; 36], h: &[[Matrix3<f64>; 3]; 3]) {
        let n = self.rows();
        let rows: [[Matrix3<f64>; 3]; 12] = std::array::from_fn(|l| {
            if l >= n {
                return [Matrix3::zeros(); 3];
            }
            if self.kirchhoff {
                // Slots `a` and `m` only (`n` is the tangent's own).
                let [(sa, ca), (sb, cb)] = self.slots(l);
                let z = Matrix3::zeros();
                return [
                    h[sa][0] * ca + h[sb][0] * cb,
                    z,
                    h[sa][2] * ca + h[sb][2] * cb,
                ];
            }
            let [(sa, ca), (sb, cb)] = self.slots(l);
            std::array::from_fn(|c| {
                if cb != 0.0 {
                    h[sa][c] * ca + h[sb][c] * cb
                } else {
                    h[sa][c] * ca
                }
            })
        });
        for l in 0..n {
            for k in 0..=l {
                let [(sa, ca), (sb, cb)] = self.slots(k);
                let b = if cb != 0.0 {
                    rows[l][sa] * ca + rows[l][sb] * cb
                } else {
                    rows[l][sa] * ca
                };
                // The whole block, also on the diagonal (only the lower
                // triangle is scattered): no branch in the inner loop.
                for c in 0..3 {
                    let out = &mut local[3 * l + c][3 * k..3 * k + 3];
                    for d in 0..3 {
                        out[d] += b[(c, d)];
                    }
                }
            }
        }
    }
}

/// Add an element matrix (lower triangle) to the band rows of element `e`.
fn scatter(band: &mut crate::banded::SymBand, lay: Layout, e: usize, local: &[[f64; 36]; 36]) {
    let base = 3 * lay.per_node() * e;
    let n = 6 * lay.per_node();
    for (i, row) in local.iter().enumerate().take(n) {
        for (j, v) in row.iter().enumerate().take(i + 1) {
            if *v != 0.0 {
                band.add(base + i, base + j, *v);
            }
        }
    }
}
