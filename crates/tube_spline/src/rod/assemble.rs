//! Assembly: the rod's residual and tangent at an iterate, point by point
//! (the discrete gradient, inertia, the controlled dissipation, torques),
//! into the block band the solver factors.

use super::step::{Mode, flat};
use super::{Layout, RodTube, energy, strain_of};
use crate::error::{Result, TubeError};
use nalgebra::{Matrix3, Vector3};

/// A residual-and-tangent evaluation at `(x, mode, with_tangent, n, h)`.
type EvaluationPath = fn(&mut RodTube, &[[f64; 3]], Mode, bool, usize, f64) -> Result<()>;

impl RodTube {
    /// Residual (into `res`, global, held rows included) and, if asked, the
    /// tangent (into `tangent`) at the iterate `x`; strains into `trial_*`.
    #[cfg(test)]
    pub(super) fn evaluate_public(&mut self, mode: Mode, with_tangent: bool) -> Result<()> {
        self.evaluate(mode, with_tangent)
    }

    pub(super) fn evaluate(&mut self, mode: Mode, with_tangent: bool) -> Result<()> {
        match mode {
            Mode::Static { .. } => self.couple_static_twist()?,
            Mode::Dynamic { .. } => self.couple_step_twist()?,
        }
        self.evaluate_through(mode, with_tangent, Self::evaluate_at)
    }

    /// [`RodTube::evaluate`] through the general path for any density (the
    /// isotropic one's dynamic step too), for the tests.
    #[cfg(test)]
    pub(super) fn evaluate_general_public(&mut self, mode: Mode, with_tangent: bool) -> Result<()> {
        self.evaluate_through(mode, with_tangent, Self::evaluate_general)
    }

    /// `path` at the current iterate (taken out of `self` for the call).
    pub(super) fn evaluate_through(
        &mut self,
        mode: Mode,
        with_tangent: bool,
        path: EvaluationPath,
    ) -> Result<()> {
        let (h, n) = (self.h, self.scratch.res.len());
        let x = std::mem::take(&mut self.x);
        let out = path(self, &x, mode, with_tangent, n, h);
        self.x = x;
        out
    }

    pub(super) fn evaluate_at(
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
    pub(super) fn evaluate_general(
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
                    .scratch
                    .moved
                    .iter_mut()
                    .zip(x.as_flattened())
                    .zip(self.x_start.as_flattened())
                {
                    *d = a - b;
                }
                let mut tmp = std::mem::take(&mut self.scratch.tmp);
                self.mass_apply(&self.scratch.moved, &mut tmp);
                self.scratch.tmp = tmp;
                let blend = if self.load_changed { 0.5 } else { 0.0 };
                let (l, lp) = (self.load.as_flattened(), self.load_prev.as_flattened());
                for i in 0..n {
                    let f = (1.0 - blend) * l[i] + blend * lp[i];
                    self.scratch.res[i] = f + self.scratch.rhs[i] - cm * self.scratch.tmp[i];
                }
                for &(i, m) in &self.lumped {
                    self.scratch.res[i] += (cm - cl) * m * self.scratch.moved[i];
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
                    self.scratch.res[i] = lambda * l[i];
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
                            .discrete_terms(
                                y0,
                                psi0,
                                &y1,
                                psi1,
                                h,
                                with_tangent.then_some((&mut hs, self.step_tangent)),
                            )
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
                    // The stiff blocks (stretch, shear and the gauge: slots
                    // `a` and `n`) always follow the iterate: turned by a
                    // frozen rotation, a section turning rigidly would feel
                    // `EA` times the rotation's error, and a stiff rod's
                    // swing would slow (docs/benchmarks.md, section 7).
                    {
                        let d = self.lay.director_of(y0) + self.lay.director_of(&y1);
                        let r = crate::geometry::smallest_turn(&self.rest_tangent, &d).into_inner();
                        let rest = &self.rest_hessian.blocks;
                        let turned = &mut self.metric[idx];
                        for &(a, c) in &self.metric_blocks {
                            if !self.metric_frozen || (a < 2 && c < 2) {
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
                // The twist moment's pull on the director's curve (Greenhill),
                // from its direction at a unit moment, which is also `c =
                // ∂Δψ/∂x` between two holders (`twist_gradient`).
                let moment = self.twist_moment[idx];
                let (first, last) = self.twist_span;
                let along = self.twist_gradient_weight > 0.0 && (first..last).contains(&e);
                let unit = (moment != 0.0 || along).then(|| {
                    let y = match mode {
                        Mode::Dynamic { .. } => {
                            let y0 = &self.strain[idx];
                            [0, 1, 2].map(|i| (y0[i] + y1[i]) * 0.5)
                        }
                        Mode::Static { .. } => y1,
                    };
                    super::twist_bending::twist_coupling(1.0, &self.lay.director_of(&y), &y[2])
                });
                let coupling = unit
                    .filter(|_| moment != 0.0)
                    .map(|(gn, [knn, knm])| (gn * moment, [knn * moment, knm * moment]));
                if let Some((gn, _)) = &coupling {
                    g[dslot] += gn;
                }
                let shape = ElementShape::at(self.lay, &qp.value, &qp.d1, &qp.d2);
                let per = self.lay.per_node();
                for l in 0..shape.rows() {
                    let f = shape.combine(l, &g) * wh;
                    let row = per * e + l;
                    for c in 0..3 {
                        self.scratch.res[flat(row, c)] -= f[c];
                    }
                }
                if let (Some((gn, _)), true) = (&unit, along) {
                    let mut direction = [Vector3::zeros(); 3];
                    direction[dslot] = *gn;
                    for l in 0..shape.rows() {
                        let f = shape.combine(l, &direction) * wh;
                        let row = per * e + l;
                        for c in 0..3 {
                            self.twist_gradient[flat(row, c)] += f[c];
                        }
                    }
                }
                if with_tangent {
                    hs.blocks[dslot][dslot] += tk * half;
                    if let Some((_, [knn, knm])) = &coupling {
                        hs.blocks[dslot][dslot] += knn * half;
                        hs.blocks[dslot][2] += knm * half;
                        hs.blocks[2][dslot] += knm.transpose() * half;
                    }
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
                    self.scratch.res[flat(row, c)] += tg[c] * nb[k];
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
/// on the strain reduced to the slots `a` and `m`.
pub(super) struct ElementShape {
    kirchhoff: bool,
    value: [f64; 6],
    d1: [f64; 6],
    d2: [f64; 6],
}

impl ElementShape {
    pub(super) fn at(lay: Layout, value: &[f64; 6], d1: &[f64; 6], d2: &[f64; 6]) -> Self {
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
    pub(super) fn accumulate(&self, local: &mut [[f64; 36]; 36], h: &[[Matrix3<f64>; 3]; 3]) {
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
pub(super) fn scatter(
    band: &mut crate::banded::SymBand,
    lay: Layout,
    e: usize,
    local: &[[f64; 36]; 36],
) {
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
