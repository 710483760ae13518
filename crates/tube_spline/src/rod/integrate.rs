//! The dynamic step: the midpoint rule, its predictor, halving on failure,
//! the energy checks of the cheaper solvers, then the twist and the frames.

use super::energy::StepTangent;
use super::step::Mode;
use super::{RodSolver, RodSupport, RodTube};
use crate::Field;
use crate::error::{Result, TubeError};
use crate::model::TubeModel;
use nalgebra::{Matrix3, Vector3};

/// How far from the energy's balance (× the stored energy) a step of
/// [`RodSolver::SingleSolve`] may end before it is taken again.
const SINGLE_SOLVE_BALANCE: f64 = 1e-3;

/// How many times a failed step is halved (down to `dt / 64`): a rod
/// 10⁴× stiffer in stretch than the soft cantilever (a guidewire's ratio)
/// needs sub-steps of 1/64 of 1/60 s through its whip; 16 were not enough.
const MAX_HALVINGS: u32 = 6;

impl RodTube {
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
            // After the step's energy checks (they balance the step alone).
            if (self.steps + 1).is_multiple_of(super::settle::FILTER_EVERY) {
                self.settle_stiff_velocity(dt);
            }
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
    pub(super) fn advance(&mut self, dt: f64, depth: u32, check: bool) -> Result<()> {
        let Err(e) = self.midpoint(dt, check) else {
            return Ok(());
        };
        if depth >= MAX_HALVINGS {
            return Err(e);
        }
        let end = std::mem::take(&mut self.scratch.supports);
        let mut end = end;
        end.clear();
        end.extend_from_slice(&self.supports);
        let start: Vec<RodSupport> = self.supports.iter().map(|s| self.support_now(s)).collect();
        // The halves take the tangent at the mean strain: slower, but it
        // converges through a whip (`StepTangent::AtMean`).
        let tangent = std::mem::replace(&mut self.step_tangent, StepTangent::AtMean);
        let r = (|| {
            self.interpolate_supports(&start, &end, 0.5);
            self.advance(0.5 * dt, depth + 1, check)?;
            self.supports.copy_from_slice(&end);
            self.advance(0.5 * dt, depth + 1, check)
        })();
        self.supports.copy_from_slice(&end);
        self.scratch.supports = end;
        self.step_tangent = tangent;
        r
    }

    /// A support holding node `s.node` where it is now.
    pub(super) fn support_now(&self, s: &RodSupport) -> RodSupport {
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
    pub(super) fn interpolate_supports(
        &mut self,
        start: &[RodSupport],
        end: &[RodSupport],
        f: f64,
    ) {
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
    pub(super) fn midpoint(&mut self, dt: f64, check: bool) -> Result<()> {
        let solver = match self.options.solver {
            RodSolver::SingleSolve if !check => RodSolver::Linearised,
            s => s,
        };
        let check = check && matches!(solver, RodSolver::Linearised | RodSolver::SingleSolve);
        if !check {
            return self.midpoint_with(dt, solver);
        }
        let (h0, _) = self.axis_energy();
        self.scratch.v_start.copy_from_slice(&self.v);
        self.scratch.v_mid_start.copy_from_slice(&self.v_mid);
        // A one-solve step that raised the energy is taken again with the
        // linearised solver (one factorisation, a few solves), checked the
        // same way, and only then with Newton.
        let mut solver = solver;
        loop {
            self.midpoint_with(dt, solver)?;
            let (h1, stored) = self.axis_energy();
            // What the twist gave the axis (`twist_bending`): the other side
            // of the twist's own energy.
            let h1 = h1 - self.coupling_work();
            let slack = 1e-9 * (h0.abs() + stored) + 1e-15;
            // One solve: the energy's balance too, `H₀ - H₁` against what
            // the dissipation took. A stiff rod's one solve can leave its
            // stretch off by several times the physical one, its energy
            // within the one-sided check (the dissipation hides it) and
            // its swing too fast (docs/benchmarks.md, section 7).
            let balanced = solver != RodSolver::SingleSolve
                || (h0 - h1 - self.dissipated(dt)).abs() <= SINGLE_SOLVE_BALANCE * stored + slack;
            if h1.is_finite() && h1 <= h0 + slack && balanced {
                return Ok(());
            }
            // Undo (the strains' swap too) and iterate.
            self.x.copy_from_slice(&self.x_start);
            self.v.copy_from_slice(&self.scratch.v_start);
            self.v_mid.copy_from_slice(&self.scratch.v_mid_start);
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
    pub(super) fn dissipated(&self, dt: f64) -> f64 {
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
    pub(super) fn axis_energy(&self) -> (f64, f64) {
        let stored = self.kinetic_axis() + self.elastic_axis();
        (stored - (self.load_work() - self.twist.load_work()), stored)
    }

    pub(super) fn midpoint_with(&mut self, dt: f64, solver: RodSolver) -> Result<()> {
        let alpha = self.beam.material.mass_damping;
        let cl = 2.0 / (dt * dt);
        let cm = cl + alpha / dt;
        self.x_start.copy_from_slice(&self.x);
        self.refresh_twist_moment();
        if let Some(b) = self.bending.as_mut() {
            b.invalidate(false);
        }
        let mut rhs = std::mem::take(&mut self.scratch.rhs);
        self.mass_apply(self.v.as_flattened(), &mut rhs);
        self.scratch.rhs = rhs;
        self.scratch.rhs.iter_mut().for_each(|r| *r *= 2.0 / dt);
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
        let mut held = std::mem::take(&mut self.scratch.held);
        held.clear();
        self.for_held(|i| held.push(i));
        for &i in &held {
            self.v[i / 3][i % 3] = self.v_mid[i / 3][i % 3];
        }
        self.scratch.held = held;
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
    pub(super) fn predict_turning(&mut self, dt: f64) {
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
            self.scratch.lanes[j] = turn_on(&q, c0, c1).into();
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
            p += Vector3::from(self.scratch.lanes[j - 1]);
            self.x[per * j] = p.into();
        }
    }

    pub(super) fn store_residual(&mut self) {
        for (row, r) in self
            .last_residual
            .iter_mut()
            .zip(self.scratch.res.chunks_exact(3))
        {
            row.copy_from_slice(r);
        }
    }

    /// Carry the base frame to the new tangent at `s = 0` by the smallest rotation.
    pub(super) fn transport_base(&mut self) {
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
    pub(super) fn update_twist_targets(&mut self) {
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
}
