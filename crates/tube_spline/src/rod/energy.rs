//! The rod's stored energy per unit rest length and its derivatives.
//!
//! At a section, with `a = p'` (the axis' derivative in the rest arc
//! length), the director `n` (the section's normal, unnormalised: `d = n/|n|`)
//! and `m = n'`, written through the invariants `A = a·a`, `N = n·n`,
//! `P = a·n`, `M = m·m`, `Q = n·m`:
//!
//! `ψ = ½ EA (a·d - 1)² + ½ κGA |a - (a·d) d|² + ½ EI |d'|² + ½ k_g (|n|² - 1)²`
//! `  = ½ EA (P/√N - 1)² + ½ κGA (A - P²/N) + ½ EI (M/N - Q²/N²) + ½ k_g (N - 1)²`.
//!
//! Stretch and shear are Reissner's strains against the director, bending
//! is the director's curvature `|d'|` (the isotropic annulus: no preferred
//! bending axis). The physical terms depend on `n` only through `d`, so
//! `|n|` is a gauge; the last term fixes it at 1 and does no physics. All
//! of it is frame-indifferent: a rigid motion of any size stores nothing.
//!
//! The shear-rigid (Kirchhoff) rod has no director of its own: `d = a/|a|`,
//! so shear vanishes and no gauge is needed. With `A = a·a`, `B = m·m`,
//! `C = a·m` and `m = p''` (the strain's slot `n` is left zero):
//!
//! `ψ = ½ EA (|a| - 1)² + ½ EI |d'|² = ½ EA (√A - 1)² + ½ EI (A B - C²)/A²`,
//!
//! `|d'|² = |a × m|²/|a|⁴` the curvature per unit rest length squared.
//!
//! The time stepper needs `ψ`, its gradient, its Hessian and a *discrete
//! gradient* ([`Density::discrete_terms`]): `ḡ(y₀, y₁)` with
//! `ḡ · (y₁ - y₀) = ψ(y₁) - ψ(y₀)` exactly, which makes the midpoint step
//! conserve energy (Gonzalez 1996).

use nalgebra::{Matrix3, Vector3};

/// `y = (a, n, m) = (p', n, n')` at one section: `a`, `n` dimensionless, `m`
/// \[1/m\]. The Kirchhoff rod's is `(p', 0, p'')`.
pub(crate) type Strain = [Vector3<f64>; 3];

/// Stiffnesses: `EA`, `κGA`, gauge `k_g` \[N\], `EI` [N·m²] (the rod takes
/// `k_g = √(κGA EI) / h`); `kirchhoff`: the shear-rigid density (`κGA`
/// and `k_g` unused); `isotropic`: with `kirchhoff`, bending `½ EI |m|²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Density {
    pub ea: f64,
    pub kga: f64,
    pub ei: f64,
    pub gauge: f64,
    pub kirchhoff: bool,
    pub isotropic: bool,
}

/// `∂²ψ/∂y²` as 3×3 blocks, `blocks[i][j] = ∂²ψ/∂y_i∂y_j` (slots a, n, m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Hessian {
    pub blocks: [[Matrix3<f64>; 3]; 3],
}

/// The invariants as pairs of slots: `A = a·a`, `N = n·n`, `P = a·n`, `M = m·m`, `Q = n·m`.
const PAIRS: [(usize, usize); 5] = [(0, 0), (1, 1), (0, 1), (2, 2), (1, 2)];

/// The Kirchhoff density's: `A = a·a`, `B = m·m`, `C = a·m`.
const KIRCHHOFF_PAIRS: [(usize, usize); 3] = [(0, 0), (2, 2), (0, 2)];

/// `ψ`, `∂ψ/∂I_i` and `∂²ψ/∂I_i∂I_j` in the order of [`PAIRS`].
struct Derivatives {
    psi: f64,
    d1: [f64; 5],
    d2: [[f64; 5]; 5],
}

impl Density {
    /// `second`: also `∂²ψ/∂I²` (the tangent); `ψ` and the gradient need
    /// only the first derivatives.
    fn derivatives(&self, y: &Strain, second: bool) -> Option<Derivatives> {
        let [a, n, m] = y;
        if !a
            .iter()
            .chain(n.iter())
            .chain(m.iter())
            .all(|v| v.is_finite())
        {
            return None;
        }
        let (d1, d2) = self.invariant_derivatives(&invariants(y), second, false)?;
        let nn = n.dot(n);
        let u = a.dot(n) / nn.sqrt();
        let (ea, kga, ei, gauge) = (self.ea, self.kga, self.ei, self.gauge);
        // `A - P²/N = |a × n|²/N` and `M/N - Q²/N² = |n × m|²/N²` (Lagrange's
        // identity): no cancellation of two numbers near 1, so `ψ` keeps its
        // relative precision near rest, which the discrete gradient's
        // energy difference needs.
        let psi = 0.5 * ea * (u - 1.0) * (u - 1.0)
            + 0.5 * kga * a.cross(n).norm_squared() / nn
            + 0.5 * ei * n.cross(m).norm_squared() / (nn * nn)
            + 0.5 * gauge * (nn - 1.0) * (nn - 1.0);
        Some(Derivatives { psi, d1, d2 })
    }

    /// `∂ψ/∂I_i` and, if `second`, `∂²ψ/∂I_i∂I_j` at the invariants `inv`
    /// ([`PAIRS`]' order), which need not be a strain's (the discrete
    /// gradient takes them between two strains'). `tension_only`: the
    /// stretch's force taken as no less than zero (a step's tangent: in
    /// compression the stretch's transverse stiffness makes the shear
    /// block indefinite).
    #[allow(clippy::type_complexity)]
    fn invariant_derivatives(
        &self,
        inv: &[f64; 5],
        second: bool,
        tension_only: bool,
    ) -> Option<([f64; 5], [[f64; 5]; 5])> {
        let [_, nn, p, mm, q] = *inv;
        if !(nn > 1e-24 && inv.iter().all(|v| v.is_finite())) {
            return None;
        }
        let Density {
            ea, kga, ei, gauge, ..
        } = *self;
        let (i1, rs) = (1.0 / nn, 1.0 / nn.sqrt());
        let (i2, i3) = (i1 * i1, i1 * i1 * i1);
        // Indices: A 0, N 1, P 2, M 3, Q 4.
        let mut d1 = [0.0; 5];
        let mut d2 = [[0.0; 5]; 5];
        // Stretch ½ EA (u - 1)², u = P N^{-1/2}.
        let u = p * rs;
        let (u_p, u_n) = (rs, -0.5 * p * rs * i1);
        let s = if tension_only {
            ea * (u - 1.0).max(0.0)
        } else {
            ea * (u - 1.0)
        };
        d1[2] += s * u_p;
        d1[1] += s * u_n;
        // Shear ½ κGA (A - P²/N).
        d1[0] += 0.5 * kga;
        d1[2] += -kga * p * i1;
        d1[1] += 0.5 * kga * p * p * i2;
        // Bending ½ EI (M/N - Q²/N²).
        d1[3] += 0.5 * ei * i1;
        d1[4] += -ei * q * i2;
        d1[1] += 0.5 * ei * (-mm * i2 + 2.0 * q * q * i3);
        // Gauge ½ k_g (N - 1)².
        d1[1] += gauge * (nn - 1.0);
        if second {
            let (u_pn, u_nn) = (-0.5 * rs * i1, 0.75 * p * rs * i2);
            d2[2][2] += ea * u_p * u_p;
            d2[2][1] += ea * u_p * u_n + s * u_pn;
            d2[1][1] += ea * u_n * u_n + s * u_nn;
            d2[2][2] += -kga * i1;
            d2[2][1] += kga * p * i2;
            d2[1][1] += -kga * p * p * i3;
            d2[3][1] += -0.5 * ei * i2;
            d2[4][4] += -ei * i2;
            d2[4][1] += 2.0 * ei * q * i3;
            d2[1][1] += 0.5 * ei * (2.0 * mm * i3 - 6.0 * q * q * i2 * i2);
            d2[1][1] += gauge;
            for i in 0..5 {
                for j in 0..i {
                    d2[j][i] = d2[i][j];
                }
            }
        }
        Some((d1, d2))
    }

    /// The Kirchhoff density's `ψ`, `(ψ_A, ψ_B, ψ_C)` and, if `second`,
    /// `(ψ_AA, ψ_AB, ψ_AC, ψ_CC)` (`ψ_BB = ψ_BC = 0`).
    fn kirchhoff_derivatives(&self, y: &Strain, second: bool) -> Option<(f64, [f64; 3], [f64; 4])> {
        let (a, m) = (&y[0], &y[2]);
        if !a.iter().chain(m.iter()).all(|v| v.is_finite()) {
            return None;
        }
        let inv = kirchhoff_invariants(y);
        let (d1, d2) = self.kirchhoff_invariant_derivatives(&inv, second)?;
        let aa = inv[0];
        // `|a| - 1` without cancellation near rest.
        let stretch = (aa - 1.0) / (aa.sqrt() + 1.0);
        let bending = if self.isotropic {
            inv[1]
        } else {
            a.cross(m).norm_squared() / (aa * aa)
        };
        Some((
            0.5 * self.ea * stretch * stretch + 0.5 * self.ei * bending,
            d1,
            d2,
        ))
    }

    /// The Kirchhoff density's `(ψ_A, ψ_B, ψ_C)` and, if `second`,
    /// `(ψ_AA, ψ_AB, ψ_AC, ψ_CC)` at the invariants `(A, B, C)`.
    fn kirchhoff_invariant_derivatives(
        &self,
        inv: &[f64; 3],
        second: bool,
    ) -> Option<([f64; 3], [f64; 4])> {
        let [aa, bb, c] = *inv;
        if !(aa > 1e-24 && inv.iter().all(|v| v.is_finite())) {
            return None;
        }
        let (ea, ei) = (self.ea, self.ei);
        let s = aa.sqrt();
        let (i1, i2) = (1.0 / aa, 1.0 / (aa * aa));
        let i3 = i2 * i1;
        let stretch = (aa - 1.0) / (s + 1.0);
        if self.isotropic {
            let d2 = [if second { 0.25 * ea * i1 / s } else { 0.0 }, 0.0, 0.0, 0.0];
            return Some(([0.5 * ea * stretch / s, 0.5 * ei, 0.0], d2));
        }
        let d1 = [
            0.5 * ea * stretch / s + 0.5 * ei * (-bb * i2 + 2.0 * c * c * i3),
            0.5 * ei * i1,
            -ei * c * i2,
        ];
        let d2 = if second {
            [
                0.25 * ea * i1 / s + 0.5 * ei * (2.0 * bb * i3 - 6.0 * c * c * i2 * i2),
                -0.5 * ei * i2,
                2.0 * ei * c * i3,
                -ei * i2,
            ]
        } else {
            [0.0; 4]
        };
        Some((d1, d2))
    }

    /// The same density with `EA` and `κGA` times `scale` (the gauge kept).
    pub fn with_axial_scale(&self, scale: f64) -> Self {
        Self {
            ea: self.ea * scale,
            kga: self.kga * scale,
            ..*self
        }
    }

    /// `ψ(y)` \[J/m\]; `None` when `n` is zero or an entry is not finite.
    pub fn value(&self, y: &Strain) -> Option<f64> {
        if self.kirchhoff {
            return self.kirchhoff_derivatives(y, false).map(|d| d.0);
        }
        self.derivatives(y, false).map(|d| d.psi)
    }

    /// `∇I_i` restricted to slot `slot`.
    fn invariant_gradient(y: &Strain, i: usize, slot: usize) -> Vector3<f64> {
        let (al, be) = PAIRS[i];
        let mut g = Vector3::zeros();
        if slot == al {
            g += y[be];
        }
        if slot == be {
            g += y[al];
        }
        g
    }

    /// The Kirchhoff density's `∂ψ/∂y` from `(ψ_A, ψ_B, ψ_C)`:
    /// `(2 ψ_A a + ψ_C m, 0, 2 ψ_B m + ψ_C a)`.
    fn kirchhoff_gradient(y: &Strain, [pa, pb, pc]: [f64; 3]) -> Strain {
        let (a, m) = (y[0], y[2]);
        [
            a * (2.0 * pa) + m * pc,
            Vector3::zeros(),
            m * (2.0 * pb) + a * pc,
        ]
    }

    /// `∇I_i` in every slot, for the invariants of [`PAIRS`].
    fn invariant_gradients(y: &Strain) -> [[Vector3<f64>; 3]; 5] {
        std::array::from_fn(|i| std::array::from_fn(|slot| Self::invariant_gradient(y, i, slot)))
    }

    /// The Cosserat density's `∂ψ/∂y = Σ ψ_i ∇I_i` from `ψ_i`.
    fn invariant_sum(grads: &[[Vector3<f64>; 3]; 5], d1: &[f64; 5]) -> Strain {
        std::array::from_fn(|slot| (0..5).map(|i| grads[i][slot] * d1[i]).sum())
    }

    /// `ψ` and `∂ψ/∂y`.
    pub fn gradient(&self, y: &Strain) -> Option<(f64, Strain)> {
        if self.kirchhoff {
            let (psi, d1, _) = self.kirchhoff_derivatives(y, false)?;
            return Some((psi, Self::kirchhoff_gradient(y, d1)));
        }
        let d = self.derivatives(y, false)?;
        Some((
            d.psi,
            Self::invariant_sum(&Self::invariant_gradients(y), &d.d1),
        ))
    }

    /// `∂²ψ/∂y² = Σ ψ_ij ∇I_i ∇I_jᵀ + Σ ψ_i ∇²I_i`.
    pub fn hessian(&self, y: &Strain) -> Option<Hessian> {
        self.gradient_and_hessian(y).map(|(_, h)| h)
    }

    /// `∂ψ/∂y` and `∂²ψ/∂y²` from one evaluation of the invariants' derivatives.
    pub fn gradient_and_hessian(&self, y: &Strain) -> Option<(Strain, Hessian)> {
        let mut h = Hessian {
            blocks: [[Matrix3::zeros(); 3]; 3],
        };
        let g = self.gradient_adding_hessian(y, 1.0, &mut h)?;
        Some((g, h))
    }

    /// `∂ψ/∂y`, and `weight × ∂²ψ/∂y²` added to `out` (the blocks the
    /// density has: the Kirchhoff one's `a`, `m` slots only), from one
    /// evaluation of the invariants' derivatives.
    pub fn gradient_adding_hessian(
        &self,
        y: &Strain,
        weight: f64,
        out: &mut Hessian,
    ) -> Option<Strain> {
        if self.kirchhoff {
            let (_, d1, d2) = self.kirchhoff_derivatives(y, true)?;
            Self::add_kirchhoff_hessian(y, d1, d2, weight, out);
            return Some(Self::kirchhoff_gradient(y, d1));
        }
        let d = self.derivatives(y, true)?;
        let grads = Self::invariant_gradients(y);
        Self::add_invariant_hessian(&grads, &d.d1, &d.d2, weight, out);
        Some(Self::invariant_sum(&grads, &d.d1))
    }

    /// `weight × (Σ ψ_ij ∇I_i ∇I_jᵀ + Σ ψ_i ∇²I_i)` of the Kirchhoff
    /// density into `out`, its invariants' gradients taken at `y`.
    fn add_kirchhoff_hessian(
        y: &Strain,
        [pa, pb, pc]: [f64; 3],
        [paa, pab, pac, pcc]: [f64; 4],
        weight: f64,
        out: &mut Hessian,
    ) {
        {
            let (a, m) = (y[0], y[2]);
            let (aat, amt, mmt) = (a * a.transpose(), a * m.transpose(), m * m.transpose());
            let id = Matrix3::identity();
            let h_aa = aat * (4.0 * paa)
                + (amt + amt.transpose()) * (2.0 * pac)
                + mmt * pcc
                + id * (2.0 * pa);
            let h_am = amt * (4.0 * pab) + aat * (2.0 * pac) + amt.transpose() * pcc + id * pc;
            let h_mm = aat * pcc + id * (2.0 * pb);
            out.blocks[0][0] += h_aa * weight;
            out.blocks[0][2] += h_am * weight;
            out.blocks[2][0] += h_am.transpose() * weight;
            out.blocks[2][2] += h_mm * weight;
        }
    }

    /// The same for the Cosserat density, from its invariants' gradients.
    fn add_invariant_hessian(
        grads: &[[Vector3<f64>; 3]; 5],
        d1: &[f64; 5],
        d2: &[[f64; 5]; 5],
        weight: f64,
        out: &mut Hessian,
    ) {
        for (r, row) in out.blocks.iter_mut().enumerate() {
            for (c, block) in row.iter_mut().enumerate() {
                // Σ_i (Σ_j ψ_ij ∇_c I_j) ∇_r I_i ᵀ-outer.
                for i in 0..5 {
                    let mut col = Vector3::zeros();
                    for j in 0..5 {
                        if d2[i][j] != 0.0 {
                            col += grads[j][c] * (d2[i][j] * weight);
                        }
                    }
                    *block += grads[i][r] * col.transpose();
                }
            }
        }
        // ∇²(u_α·u_β) = I at (α, β) and (β, α).
        for (i, &(al, be)) in PAIRS.iter().enumerate() {
            let id = Matrix3::identity() * (d1[i] * weight);
            out.blocks[al][be] += id;
            out.blocks[be][al] += id;
        }
    }

    /// The discrete gradient from `y0` (energy `psi0`) to `y1` (`psi1`), in
    /// strain-invariant form (Simo and Tarnow's idea, with Gonzalez's
    /// discrete gradient): `ḡ = Σ ψ̄_i ∇I_i(ȳ)`, `ȳ` the mean strain and
    /// `ψ̄_i` the derivatives averaged along the straight path between the
    /// *invariants* `I₀ → I₁` (two-point Gauss, leaving `O(|ΔI|⁵)`) plus
    /// Gonzalez's correction along `W ΔI` (metric `1` on the
    /// dimensionless invariants, `h²`, `h⁴` on those with one and two
    /// `m`'s, `h` the element length \[m\]). The invariants are quadratic
    /// in `y`, so `∇I_i(ȳ)·Δy = ΔI_i` and `ḡ·Δy = ψ₁ - ψ₀` exactly: the
    /// midpoint step conserves energy. It also keeps angular momentum
    /// (each `∇I_i(ȳ)` turns with `ȳ`), and a section turning rigidly, its
    /// invariants unchanged, feels no force: the average along the straight
    /// chord `y₀ → y₁` would pass through shorter strains (by `Δθ²/8`) and
    /// push a stiff rod's ends apart, slowing its swing.
    ///
    /// `ΔI` is taken from `Δy` and `ȳ` (`Δ(u·v) = Δu·v̄ + ū·Δv`, exact):
    /// as the difference of two invariants near 1 its round-off, times the
    /// shear's `κGA`, would be far above the correction's noise floor, and
    /// the correction would divide it by `|ΔI|²` (Newton's method stalled
    /// on the shearable rod).
    ///
    /// Into `hessian`, if given, the tangent `tangent` says (symmetric;
    /// the exact Jacobian in `y₁` takes one side at `y₁`, a difference of
    /// `O(|Δy|)` that Newton's method converges through). When the
    /// remaining difference is within round-off of its terms the
    /// correction is left out (it would be noise divided by `|ΔI|²`).
    pub fn discrete_terms(
        &self,
        y0: &Strain,
        psi0: f64,
        y1: &Strain,
        psi1: f64,
        h: f64,
        hessian: Option<(&mut Hessian, StepTangent)>,
    ) -> Option<Strain> {
        let mid: Strain = [0, 1, 2].map(|i| (y0[i] + y1[i]) * 0.5);
        if !mid.iter().all(|v| v.iter().all(|c| c.is_finite())) {
            return None;
        }
        let dy: Strain = [0, 1, 2].map(|i| y1[i] - y0[i]);
        let change = |(a, b): (usize, usize)| dy[a].dot(&mid[b]) + mid[a].dot(&dy[b]);
        let (h2, h4) = (h * h, h * h * h * h);
        let second = hessian.is_some();
        if self.kirchhoff {
            let i0 = kirchhoff_invariants(y0);
            let di = KIRCHHOFF_PAIRS.map(change);
            let (mut d1, mut d2) = ([0.0; 3], [0.0; 4]);
            for (tau, w) in AVERAGE_POINTS {
                let at: [f64; 3] = std::array::from_fn(|k| i0[k] + tau * di[k]);
                let (p1, p2) = self.kirchhoff_invariant_derivatives(&at, second)?;
                (0..3).for_each(|k| d1[k] += w * p1[k]);
                (0..4).for_each(|k| d2[k] += 2.0 * w * tau * p2[k]);
            }
            gonzalez(&mut d1, &di, &[1.0, h4, h2], (psi0, psi1));
            if let Some((hs, tangent)) = hessian {
                hs.blocks = [[Matrix3::zeros(); 3]; 3];
                let (t1, t2) = match tangent {
                    StepTangent::Averaged => (d1, d2),
                    StepTangent::AtMean => {
                        self.kirchhoff_invariant_derivatives(&kirchhoff_invariants(&mid), true)?
                    }
                };
                // Tension's transverse stiffness only: an iterate's chord
                // compressed (a turning chord between two predictions) would
                // make the tangent indefinite; the residual is exact.
                let tension = [t1[0].max(0.0), t1[1], t1[2]];
                Self::add_kirchhoff_hessian(&mid, tension, t2, 0.5, hs);
            }
            return Some(Self::kirchhoff_gradient(&mid, d1));
        }
        let i0 = invariants(y0);
        let di = PAIRS.map(change);
        let (mut d1, mut t1, mut d2) = ([0.0; 5], [0.0; 5], [[0.0; 5]; 5]);
        for (tau, w) in AVERAGE_POINTS {
            let at: [f64; 5] = std::array::from_fn(|k| i0[k] + tau * di[k]);
            let (p1, _) = self.invariant_derivatives(&at, false, false)?;
            (0..5).for_each(|k| d1[k] += w * p1[k]);
            if matches!(hessian, Some((_, StepTangent::Averaged))) {
                let (q1, q2) = self.invariant_derivatives(&at, true, true)?;
                for k in 0..5 {
                    t1[k] += w * q1[k];
                    for j in 0..5 {
                        d2[k][j] += 2.0 * w * tau * q2[k][j];
                    }
                }
            }
        }
        gonzalez(&mut d1, &di, &[1.0, 1.0, 1.0, h4, h2], (psi0, psi1));
        let grads = Self::invariant_gradients(&mid);
        if let Some((hs, tangent)) = hessian {
            hs.blocks = [[Matrix3::zeros(); 3]; 3];
            if tangent == StepTangent::AtMean {
                (t1, d2) = self.invariant_derivatives(&invariants(&mid), true, true)?;
            }
            Self::add_invariant_hessian(&grads, &t1, &d2, 0.5, hs);
        }
        Some(Self::invariant_sum(&grads, &d1))
    }
}

/// The tangent a step's discrete gradient hands Newton's iterations, both
/// with the stretch's force clipped at zero (in compression its
/// transverse stiffness makes the tangent indefinite).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum StepTangent {
    /// The second derivatives averaged along the invariants' path as the
    /// first are, with the gradients at the mean strain: near the exact
    /// Jacobian at moderate turns a step (quadratic-like convergence).
    Averaged,
    /// The Hessian at the mean strain, every term at one strain: the
    /// averaged one's first and second derivatives, taken at invariants
    /// that are not the mean strain's, leave the shearable rod's light
    /// radial director rows with stiffnesses of order `κGA |Δy|²`, which
    /// in a whip make its iterations wander. Converges linearly, but
    /// through a whip: a failed step's halves take it.
    AtMean,
}

/// The Cosserat density's invariants of `y` in [`PAIRS`]' order.
fn invariants(y: &Strain) -> [f64; 5] {
    PAIRS.map(|(a, b)| y[a].dot(&y[b]))
}

/// The Kirchhoff density's `(A, B, C) = (a·a, m·m, a·m)`.
fn kirchhoff_invariants(y: &Strain) -> [f64; 3] {
    KIRCHHOFF_PAIRS.map(|(a, b)| y[a].dot(&y[b]))
}

/// Gonzalez's correction: `d` plus `k W ΔI` with `k` closing
/// `d·ΔI = Δψ` exactly, unless the gap is within round-off of its terms.
fn gonzalez<const K: usize>(
    d: &mut [f64; K],
    di: &[f64; K],
    w: &[f64; K],
    (psi0, psi1): (f64, f64),
) {
    let n2: f64 = (0..K).map(|k| w[k] * di[k] * di[k]).sum();
    let work: f64 = (0..K).map(|k| d[k] * di[k]).sum();
    let terms: f64 = (0..K).map(|k| (d[k] * di[k]).abs()).sum();
    let delta = psi1 - psi0 - work;
    let noise = 64.0 * f64::EPSILON * (psi0.abs() + psi1.abs() + terms);
    if n2 == 0.0 || delta.abs() <= noise {
        return;
    }
    let k = delta / n2;
    for i in 0..K {
        d[i] += k * w[i] * di[i];
    }
}

/// Two-point Gauss-Legendre on `[0, 1]`: `(τ, weight)`.
pub(super) const AVERAGE_POINTS: [(f64, f64); 2] = [
    (0.5 - 0.288_675_134_594_812_9, 0.5),
    (0.5 + 0.288_675_134_594_812_9, 0.5),
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::SplitMix64;

    fn random_strain(rng: &mut SplitMix64) -> Strain {
        let mut v = || {
            Vector3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            )
        };
        let a = Vector3::z() + v() * 0.4;
        let n = Vector3::z() + v() * 0.4;
        [a, n, v() * 3.0]
    }

    const D: Density = Density {
        ea: 3.0,
        kga: 1.3,
        ei: 0.7,
        gauge: 2.1,
        kirchhoff: false,
        isotropic: false,
    };

    /// The shear-rigid density on strains `(a, 0, m)`.
    const K: Density = Density {
        kirchhoff: true,
        ..D
    };

    /// The isotropic-bending density on the same strains.
    const I: Density = Density {
        isotropic: true,
        ..K
    };

    /// The density of test case `k`: Cosserat, Kirchhoff, isotropic in turn.
    fn case(k: usize, rng: &mut SplitMix64) -> (Density, Strain) {
        match k % 3 {
            0 => (D, random_strain(rng)),
            1 => (K, kirchhoff_strain(rng)),
            _ => (I, kirchhoff_strain(rng)),
        }
    }

    fn kirchhoff_strain(rng: &mut SplitMix64) -> Strain {
        let [a, _, m] = random_strain(rng);
        [a, Vector3::zeros(), m]
    }

    /// The shear-rigid density is the Cosserat one with the director
    /// taken as the tangent (`n = a`), no shear and no gauge: the same
    /// value and, through the chain rule, the same gradient.
    #[test]
    fn kirchhoff_density_is_the_cosserat_one_with_the_director_on_the_tangent() {
        let mut rng = SplitMix64::new(14);
        let cosserat = Density {
            kga: 0.0,
            gauge: 0.0,
            ..D
        };
        for _ in 0..50 {
            let y = kirchhoff_strain(&mut rng);
            let full = [y[0], y[0], y[2]];
            let (pk, gk) = K.gradient(&y).unwrap();
            let (pc, gc) = cosserat.gradient(&full).unwrap();
            assert!((pk - pc).abs() < 1e-12 * (1.0 + pc.abs()));
            assert!((gk[0] - (gc[0] + gc[1])).norm() < 1e-11 * (1.0 + gc[0].norm()));
            assert!((gk[2] - gc[2]).norm() < 1e-11 * (1.0 + gc[2].norm()));
        }
    }

    fn perturb(y: &Strain, i: usize, e: f64) -> Strain {
        let mut z = *y;
        z[i / 3][i % 3] += e;
        z
    }

    #[test]
    fn gradient_matches_central_differences() {
        let mut rng = SplitMix64::new(11);
        for k in 0..150 {
            let (d, y) = case(k, &mut rng);
            let (_, g) = d.gradient(&y).unwrap();
            for i in 0..9 {
                let e = 1e-6;
                let fd = (d.value(&perturb(&y, i, e)).unwrap()
                    - d.value(&perturb(&y, i, -e)).unwrap())
                    / (2.0 * e);
                assert!(
                    (g[i / 3][i % 3] - fd).abs() < 1e-7 * (1.0 + fd.abs()),
                    "{i}: {} vs {fd}",
                    g[i / 3][i % 3]
                );
            }
        }
    }

    #[test]
    fn hessian_matches_differences_of_the_gradient() {
        let mut rng = SplitMix64::new(12);
        for k in 0..150 {
            let (d, y) = case(k, &mut rng);
            let h = d.hessian(&y).unwrap();
            for j in 0..9 {
                let e = 1e-6;
                let gp = d.gradient(&perturb(&y, j, e)).unwrap().1;
                let gm = d.gradient(&perturb(&y, j, -e)).unwrap().1;
                for i in 0..9 {
                    let fd = (gp[i / 3][i % 3] - gm[i / 3][i % 3]) / (2.0 * e);
                    let v = h.blocks[i / 3][j / 3][(i % 3, j % 3)];
                    assert!(
                        (v - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                        "({i},{j}): {v} vs {fd}"
                    );
                }
            }
        }
    }

    #[test]
    fn discrete_gradient_closes_the_energy_difference() {
        let mut rng = SplitMix64::new(13);
        let h = 0.1;
        for k in 0..300 {
            let (d, y0) = case(k, &mut rng);
            let y1 = if k % 3 == 0 {
                random_strain(&mut rng)
            } else {
                kirchhoff_strain(&mut rng)
            };
            let (p0, p1) = (d.value(&y0).unwrap(), d.value(&y1).unwrap());
            let g = d.discrete_terms(&y0, p0, &y1, p1, h, None).unwrap();
            let work: f64 = (0..3).map(|i| g[i].dot(&(y1[i] - y0[i]))).sum();
            assert!((work - (p1 - p0)).abs() < 1e-12 * (1.0 + p0.abs() + p1.abs()));
        }
    }

    /// The isotropic density is the curvature one where the rod does not
    /// stretch (`|a| = 1`, `m ⊥ a`: `|a × m|² = |m|²`), and differs by
    /// `½ EI (a·m)²` where it stretches along itself.
    #[test]
    fn isotropic_bending_is_the_curvature_on_unit_tangents() {
        let mut rng = SplitMix64::new(15);
        for _ in 0..50 {
            let [a, _, m] = kirchhoff_strain(&mut rng);
            let a = a.normalize();
            let m_perp = m - a * a.dot(&m);
            let y = [a, Vector3::zeros(), m_perp];
            let (vi, vk) = (I.value(&y).unwrap(), K.value(&y).unwrap());
            assert!((vi - vk).abs() < 1e-12 * (1.0 + vk), "{vi} vs {vk}");
            let y = [a, Vector3::zeros(), m];
            let extra = 0.5 * I.ei * a.dot(&m).powi(2);
            let (vi, vk) = (I.value(&y).unwrap(), K.value(&y).unwrap());
            assert!(
                (vi - vk - extra).abs() < 1e-12 * (1.0 + vk),
                "{vi} vs {vk} + {extra}"
            );
        }
    }

    #[test]
    fn rigid_rotation_stores_nothing_and_a_circle_stores_its_bending() {
        let r = crate::geometry::rodrigues(Vector3::new(0.3, -1.2, 2.0));
        let y = [r * Vector3::z(), r * Vector3::z(), Vector3::zeros()];
        assert!(D.value(&y).unwrap().abs() < 1e-15);
        // On a circle of radius R, d' = -p/R²-ish: |d'| = 1/R, ψ = ½ EI / R².
        let rr = 0.25;
        let y = [Vector3::x(), Vector3::x(), Vector3::y() / rr];
        assert!((D.value(&y).unwrap() - 0.5 * D.ei / (rr * rr)).abs() < 1e-12);
        // Pure shear γ: ψ = ½ κGA γ² (director along z, axis tilted).
        let g = 0.01;
        let y = [Vector3::new(g, 0.0, 1.0), Vector3::z(), Vector3::zeros()];
        assert!((D.value(&y).unwrap() - 0.5 * D.kga * g * g).abs() < 1e-15);
    }

    #[test]
    fn a_zero_director_is_refused() {
        assert!(
            D.value(&[Vector3::z(), Vector3::zeros(), Vector3::x()])
                .is_none()
        );
    }
}
