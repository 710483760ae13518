//! The step of the isotropic-bending rod ([`super::RodBending::Isotropic`]):
//! the bending is a constant matrix, the stretch the only term per point.
//!
//! Its bending energy `½ EI |p''|²` is quadratic, so the midpoint step's
//! discrete gradient of it is exactly `EI m̄` (`m̄` the step's mean `p''`),
//! and with the controlled dissipation's `χ/2 EI Δm` (the rest Hessian
//! `EI I₃` turned by any rotation is itself) the whole bending force is
//! `K_b (x̄ + χ/2 Δx)`: one banded product with `K_b = EI ∫ N''ᵀ N'' ⊗ I₃`,
//! built once. Its tangent `(½ + χ/2) K_b` joins the mass in a constant
//! part. What is left per quadrature point is the stretch `½ EA (|a| - 1)²`
//! of `a = p'`: a 3-vector, its average-vector-field gradient (two points)
//! with Gonzalez's correction, and one 3×3 block of the tangent, against
//! the general rod's six strain slots and 9×9 Hessians.
//!
//! The residual is the general path's for the same density (test:
//! `the_isotropic_step_is_the_general_one_for_the_same_density`), up to
//! where Gonzalez's correction is put (the stretch's slot alone). The
//! tangent keeps only tension's transverse stiffness, `(1 - 1/|a|)⁺`: a
//! chord between two turned tangents passes through `|a| < 1`, where the
//! exact one is indefinite and the factorisation would need a shift; in
//! tension it is the general path's exactly. On the soft cantilever at
//! 0.05 s (Nelt 6, linearised solver) it took the factorisations from 2.9
//! to 2.65 a step, and with the turning predictor from 3.6 to 2.4.

use super::RodTube;
use super::energy::Strain;
use crate::banded::SymBand;
use crate::element::ReferenceElement;
use crate::error::{Result, TubeError};
use nalgebra::{Matrix3, Vector3};

/// The constant bending matrices of an isotropic-bending rod, and the
/// step's constant parts built from them.
#[derive(Clone, Debug)]
pub(super) struct Bending {
    /// `K_b = EI/h³ B̂` per scalar row of the axis (half-bandwidth 5),
    /// applied to the three components at once.
    unit: SymBand,
    /// The same on the rod's flat rows (the tangent's layout).
    flat: SymBand,
    /// `(c_m, c_b)` the step matrices below were built for (`None`: stale).
    key: Option<(f64, f64)>,
    /// `c_m ρA h M̂ + c_b K_b` per scalar row (the lumped bodies apart).
    step_unit: SymBand,
    /// `c_m M + c_b K_b` on the flat rows (the tangent's constant part).
    step_flat: SymBand,
    /// `K_b x₀` of the step's start, and whether it is current.
    start_force: Vec<[f64; 3]>,
    start_valid: bool,
}

impl Bending {
    /// `K_b` of `elements` elements of length `h` \[m\], `EI` \[N·m²\],
    /// in the Kirchhoff layout (three vector rows a node) with half-bandwidth `kd`.
    pub fn new(elements: usize, h: f64, ei: f64, kd: usize) -> Self {
        let e = ReferenceElement::new();
        let rows = 3 * (elements + 1);
        let mut unit = SymBand::zeros(rows, 5);
        let mut flat = SymBand::zeros(3 * rows, kd);
        let scale = ei / (h * h * h);
        for el in 0..elements {
            for a in 0..6 {
                for b in 0..=a {
                    let v = scale * e.bending[a][b];
                    unit.add(3 * el + a, 3 * el + b, v);
                    for c in 0..3 {
                        flat.add(3 * (3 * el + a) + c, 3 * (3 * el + b) + c, v);
                    }
                }
            }
        }
        Self {
            step_unit: unit.clone(),
            step_flat: flat.clone(),
            unit,
            flat,
            key: None,
            start_force: vec![[0.0; 3]; rows],
            start_valid: false,
        }
    }

    /// `½ Δxᵀ K_b Δx` of the rows' change `dx(i)` \[J\].
    pub fn energy_of(&self, dx: impl Fn(usize) -> [f64; 3]) -> f64 {
        super::lanes_half_quadratic(&self.unit, dx)
    }

    /// `K_b` on the rod's flat rows.
    pub fn flat(&self) -> &SymBand {
        &self.flat
    }

    /// The step's start or the mass changed.
    pub fn invalidate(&mut self, mass_too: bool) {
        self.start_valid = false;
        if mass_too {
            self.key = None;
        }
    }
}

/// `½ (|a| - 1)²` without cancellation near `|a| = 1`.
#[inline]
pub(super) fn stretch_energy(a: &Vector3<f64>) -> f64 {
    let aa = a.norm_squared();
    let s = (aa - 1.0) / (aa.sqrt() + 1.0);
    0.5 * s * s
}

use super::step::Mode;

impl RodTube {
    /// The dynamic residual and, if asked, tangent of the isotropic-bending
    /// rod at `x` (see the module docs); strains into `trial_*`.
    pub(super) fn evaluate_isotropic(
        &mut self,
        x: &[[f64; 3]],
        cm: f64,
        cl: f64,
        with_tangent: bool,
        n: usize,
        h: f64,
    ) -> Result<()> {
        // `χ/2 + β/dt` (`dissipation_factor`), `dt` from `cl = 2/dt²`.
        let damp = self.dissipation_factor((2.0 / cl).sqrt());
        let cb = 0.5 + damp;
        let mut b = self
            .bending
            .take()
            .expect("an isotropic rod has its bending");
        if b.key != Some((cm, cb)) {
            b.step_unit.copy_from(&self.unit_mass);
            b.step_unit.scale(cm * self.inertias[0]);
            b.step_unit.add_scaled(&b.unit, cb);
            b.step_flat.copy_from(&self.mass);
            b.step_flat.scale(cm);
            b.step_flat.add_scaled(&b.flat, cb);
            // The lumped bodies: inertia only, not damped.
            for &(i, m) in &self.lumped {
                b.step_flat.add(i, i, (cl - cm) * m);
            }
            b.key = Some((cm, cb));
        }
        if !b.start_valid {
            b.unit.mul_lanes::<3>(&self.x_start, &mut b.start_force);
            b.start_valid = true;
        }
        // The residual's linear part, `(c_m M + c_b K_b)(x - x₀) + K_b x₀`,
        // `c_b = ½ + χ/2 + β/dt` (the midpoint and the dissipation).
        for ((d, a), s) in self.scratch.lanes.iter_mut().zip(x).zip(&self.x_start) {
            for c in 0..3 {
                d[c] = a[c] - s[c];
            }
        }
        b.step_unit
            .mul_lanes::<3>(&self.scratch.lanes, &mut self.scratch.lanes_out);
        let blend = if self.load_changed { 0.5 } else { 0.0 };
        let (l, lp) = (self.load.as_flattened(), self.load_prev.as_flattened());
        let (lin, start) = (
            self.scratch.lanes_out.as_flattened(),
            b.start_force.as_flattened(),
        );
        for i in 0..n {
            let f = (1.0 - blend) * l[i] + blend * lp[i];
            self.scratch.res[i] = f + self.scratch.rhs[i] - lin[i] - start[i];
        }
        let moved = self.scratch.lanes.as_flattened();
        for &(i, m) in &self.lumped {
            self.scratch.res[i] -= cl * m * moved[i];
        }
        if with_tangent {
            self.tangent.copy_from(&b.step_flat);
        }
        self.bending = Some(b);
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // The per-point sums and the element matrix' runs are
            // independent multiply-adds: four lanes and fused ones.
            #[target_feature(enable = "avx2,fma")]
            fn avx2_fma(
                rod: &mut RodTube,
                x: &[[f64; 3]],
                with_tangent: bool,
                h: f64,
                damp: f64,
            ) -> Result<()> {
                rod.isotropic_points(x, with_tangent, h, damp)
            }
            // SAFETY: the features were detected just above.
            unsafe { avx2_fma(self, x, with_tangent, h, damp) }?;
            self.point_torques(x, Mode::Dynamic { cm, cl }, with_tangent, h, 1.0, 0.5);
            return Ok(());
        }
        self.isotropic_points(x, with_tangent, h, damp)?;
        self.point_torques(x, Mode::Dynamic { cm, cl }, with_tangent, h, 1.0, 0.5);
        Ok(())
    }

    /// The stretch (and a distributed torque) at every quadrature point.
    #[inline(always)]
    fn isotropic_points(
        &mut self,
        x: &[[f64; 3]],
        with_tangent: bool,
        h: f64,
        damp: f64,
    ) -> Result<()> {
        let (ea, ei) = (self.density.ea, self.density.ei);
        let tq = self.torque_density;
        let nq = self.quad.len();
        let mut local = [[0.0_f64; 18]; 18];
        for e in 0..self.beam.elements {
            if with_tangent {
                local.iter_mut().for_each(|r| r.fill(0.0));
            }
            let rows: [Vector3<f64>; 6] = std::array::from_fn(|k| Vector3::from(x[3 * e + k]));
            for q in 0..nq {
                let qp = self.quad[q];
                let idx = e * nq + q;
                let (mut a1, mut m1) = (Vector3::zeros(), Vector3::zeros());
                for k in 0..6 {
                    a1 += rows[k] * qp.d1[k];
                    m1 += rows[k] * qp.d2[k];
                }
                let a0 = self.strain[idx][0];
                let s1 = stretch_energy(&a1);
                let psi1 = ea * s1 + 0.5 * ei * m1.norm_squared();
                if !(psi1.is_finite() && a1.norm_squared() > 1e-24) {
                    return Err(TubeError::Diverged { step: self.steps });
                }
                // The stretch's discrete gradient in strain-invariant form
                // (`Density::discrete_terms`): `ψ = EA φ(A)`, `A = a·a`,
                // `φ = ½ (√A - 1)²`, whose difference quotient is exactly
                // `(s₀ + s₁)/(2 (r₀ + r₁))` (`r = |a|`, `s = r - 1`), so
                // `g = 2 EA φ̄ ā` closes the energy difference with no
                // correction and a chord turning at constant length feels
                // no force. Its Jacobian in `a₁` is `φ̄ I + c ā a₁ᵀ`; taken
                // as `c ā āᵀ` (symmetric) and with tension's `φ̄⁺` only (a
                // compressed chord's is indefinite): the residual is
                // exact, so the converged step is the same.
                let (l0, l1) = (a0.norm_squared(), a1.norm_squared());
                let (r0, r1) = (l0.sqrt(), l1.sqrt());
                let (sr0, sr1) = ((l0 - 1.0) / (r0 + 1.0), (l1 - 1.0) / (r1 + 1.0));
                let (mean, da) = ((a0 + a1) * 0.5, a1 - a0);
                let quotient = 0.5 * ea * (sr0 + sr1) / (r0 + r1);
                let mut g = mean * (2.0 * quotient);
                let mut hs = Matrix3::zeros();
                if with_tangent {
                    let c = 2.0 * ea / (r1 * (r0 + r1) * (r0 + r1));
                    hs += Matrix3::identity() * quotient.max(0.0) + mean * mean.transpose() * c;
                }
                // The dissipation's metric: the rest Hessian `EA t tᵀ` turned
                // onto the mean tangent `ŝ` (the rod's `R H₀ Rᵀ`; its bending
                // part `EI I₃` is in the constant matrix), always the
                // iterate's: a frozen `ŝ` makes a rigidly turning chord
                // feel `EA` times its error.
                if damp > 0.0 {
                    {
                        let sum = a0 + a1;
                        let l = sum.norm();
                        let t = if l > 1e-12 {
                            sum / l
                        } else {
                            self.rest_tangent
                        };
                        self.metric[idx][0][0] = t * t.transpose() * ea;
                    }
                    let hr = self.metric[idx][0][0];
                    g += hr * da * damp;
                    if with_tangent {
                        hs += hr * damp;
                    }
                }
                if tq != Vector3::zeros() {
                    let (tg, tk) = super::assemble::torque_force(tq, &((a0 + a1) * 0.5));
                    g -= tg;
                    hs += tk * 0.5;
                }
                // The twist moment's pull (`twist_bending`), at the mean strain.
                let moment = self.twist_moment[idx];
                let (first, last) = self.twist_span;
                let along = self.twist_gradient_weight > 0.0 && (first..last).contains(&e);
                let unit = (moment != 0.0 || along).then(|| {
                    let mm = (self.strain[idx][2] + m1) * 0.5;
                    super::twist_bending::twist_coupling(1.0, &mean, &mm)
                });
                let coupling = unit
                    .filter(|_| moment != 0.0)
                    .map(|(gt, [knn, knm])| (gt * moment, [knn * moment, knm * moment]));
                if let Some((gt, _)) = &coupling {
                    g += gt;
                }
                self.trial_stretch[idx] = s1;
                self.trial_strain[idx] = [a1, Vector3::zeros(), m1] as Strain;
                self.trial_psi[idx] = psi1;
                let wh = qp.weight * h;
                g *= wh;
                for k in 0..6 {
                    let f = g * qp.d1[k];
                    for c in 0..3 {
                        self.scratch.res[3 * (3 * e + k) + c] -= f[c];
                    }
                }
                // `c = ∂Δψ/∂x` for the step's solves (`twist_gradient`).
                if let (Some((gt, _)), true) = (&unit, along) {
                    let direction = gt * wh;
                    for k in 0..6 {
                        let f = direction * qp.d1[k];
                        for c in 0..3 {
                            self.twist_gradient[3 * (3 * e + k) + c] += f[c];
                        }
                    }
                }
                if with_tangent {
                    // `local[3l + c][3k + d] += wh N'_l N'_k H(c, d)` for
                    // `k ≤ l`, as contiguous runs of a row.
                    if let Some((_, [knn, _])) = &coupling {
                        hs += knn * 0.5;
                    }
                    hs *= wh;
                    let mut spread = [[0.0; 18]; 3];
                    for (c, row) in spread.iter_mut().enumerate() {
                        for k in 0..6 {
                            for d in 0..3 {
                                row[3 * k + d] = qp.d1[k] * hs[(c, d)];
                            }
                        }
                    }
                    for l in 0..6 {
                        for (c, row) in spread.iter().enumerate() {
                            let scale = qp.d1[l];
                            let lower = 3 * (l + 1);
                            for (out, v) in local[3 * l + c][..lower].iter_mut().zip(&row[..lower])
                            {
                                *out += scale * v;
                            }
                        }
                    }
                    if let Some((_, [_, knm])) = &coupling {
                        // The `a`–`m` block through `N'` and `N''`, half for
                        // the mean strain; `knm` is antisymmetric, so the
                        // pair's block is `knm (N'_l N''_k - N''_l N'_k)`.
                        let knm = knm * (0.5 * wh);
                        for l in 0..6 {
                            for k in 0..l {
                                let w = qp.d1[l] * qp.d2[k] - qp.d2[l] * qp.d1[k];
                                for c in 0..3 {
                                    for d in 0..3 {
                                        local[3 * l + c][3 * k + d] += knm[(c, d)] * w;
                                    }
                                }
                            }
                        }
                    }
                }
            }
            if with_tangent {
                self.tangent.add_lower_square(9 * e, &local);
            }
        }
        Ok(())
    }
}
