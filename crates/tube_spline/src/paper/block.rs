//! One block of the paper model: `W` scalar systems stepped together.
//!
//! Position and rotation are independent, every matrix is a scalar band times
//! the 3 components, and for a straight rest shape the components decouple
//! (rotation in the rest frame, where the axial component has twice the
//! inertia). So a straight tube is two blocks of four interleaved lanes
//! (`[f64; 4]` per row, one SIMD register), stepped in one sweep each:
//!
//! | block | lanes | factorisation |
//! |---|---|---|
//! | position | x, y, z, (unused) | one `F`, shared by all lanes |
//! | rotation | local x, local z (axial), local y, (unused) | `G` with `J = 1, 2, 1, 2`: two, paired |
//!
//! A shared factorisation is stored once and broadcast; a paired one (lane
//! `l` uses factor `l mod 2`) is stored as `[f64; 2]` per entry and
//! duplicated into the register by one 128-bit broadcast load. A block whose state, loads and targets are all
//! exactly zero is skipped.

use super::stencil::NodeStencil;
use crate::banded::{BandedLdlt, SymBand};
use crate::error::{Result, TubeError};

/// The largest forward error of the set-up's test solve that still counts as
/// a sound factorisation (six correct digits).
pub(crate) const MAX_FORWARD_ERROR: f64 = 1e-6;

/// A held DOF row and the displacement it must reach at the end of the step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Held<const W: usize> {
    pub row: usize,
    pub target: [f64; W],
    /// Acceleration that reaches `target` (computed at the start of a step).
    pub accel: [f64; W],
}

/// A free row coupled to a held one through `F`: the held DOF's prescribed
/// acceleration moves to the right-hand side as `-coef * accel`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Correction<const W: usize> {
    pub row: usize,
    pub held: usize,
    pub coef: [f64; W],
}

/// Physical coefficients of one lane's scalar system, per unit length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Coefficients {
    /// `μ̂ ρ` with `ρ = π(b²-a²)` or `(π/4)(b⁴-a⁴) J` [kg/m or kg·m].
    pub mass: f64,
    /// `m̂ ρ` [N·s/m² or N·s].
    pub damping: f64,
    /// `k̂` \[N\] or `ℓ̂` [N·m²].
    pub stiffness: f64,
}

/// Constants of one Newmark step, in the form the kernel runs it.
///
/// Both forms are one sweep with the same factorisation
/// `F = M + β1 dt C + β2 dt²/2 K`, differing only in these coefficients
/// (`u` is the unknown the solve returns):
///
/// | | acceleration form (any β) | increment form (β1 = β2 = ½) |
/// |---|---|---|
/// | predictor | `X += dt V + dt²/2 (1-β2) A`, `V += dt (1-β1) A` | none |
/// | right-hand side | `S - C V* - K X*` | `dt²/2 S̄ + dt M V - dt²/2 K X` |
/// | unknown `u` | `A_{n+1}` | `X_{n+1} - X_n` |
/// | corrector | `X += β2 dt²/2 u`, `V += β1 dt u` | `X += u`, `V = 2u/dt - V` |
///
/// The increment form is the trapezoidal rule without the acceleration.
/// When `ω dt ≫ 1` the acceleration form adds and subtracts terms `(ω dt)²`
/// times the displacement and loses `(ω dt)² ε` of it a step (so the energy
/// of a very stiff tube drifts); the increment form's round-off stays `ε`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StepConstants {
    /// `β1 = β2 = ½`: the increment form.
    pub trapezoidal: bool,
    pub dt: f64,
    /// Predictor: `X += pred_xv V + pred_xa A`, `V += pred_va A`.
    pub pred_xv: f64,
    pub pred_xa: f64,
    pub pred_va: f64,
    /// A held row's unknown: `u = (target - X - held_xv V - held_xa A) held_scale`.
    pub held_xv: f64,
    pub held_xa: f64,
    pub held_scale: f64,
    /// Corrector: `X += corr_xu u`, `V = corr_vv V + corr_vu u`.
    pub corr_xu: f64,
    pub corr_vv: f64,
    pub corr_vu: f64,
    /// `β2 dt²/2` and `β1 dt`: `F = M + cv C + cx K`.
    pub cx: f64,
    pub cv: f64,
}

impl StepConstants {
    pub fn new(n: &crate::Newmark) -> Self {
        let dt = n.dt;
        let cx = 0.5 * n.beta2 * dt * dt;
        let cv = n.beta1 * dt;
        if n.beta1 == 0.5 && n.beta2 == 0.5 {
            Self {
                trapezoidal: true,
                dt,
                pred_xv: 0.0,
                pred_xa: 0.0,
                pred_va: 0.0,
                held_xv: 0.0,
                held_xa: 0.0,
                held_scale: 1.0,
                corr_xu: 1.0,
                corr_vv: -1.0,
                corr_vu: 2.0 / dt,
                cx,
                cv,
            }
        } else {
            let pred_xa = 0.5 * dt * dt * (1.0 - n.beta2);
            Self {
                trapezoidal: false,
                dt,
                pred_xv: dt,
                pred_xa,
                pred_va: dt * (1.0 - n.beta1),
                held_xv: dt,
                held_xa: pred_xa,
                held_scale: 1.0 / cx,
                corr_xu: cx,
                corr_vv: 1.0,
                corr_vu: cv,
                cx,
                cv,
            }
        }
    }
}

/// The unit (coefficient-free) assembled mass and stiffness stencils:
/// `h M̂` and `Ŝ / h`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Unit {
    pub mass: NodeStencil,
    pub stiffness: NodeStencil,
}

/// Interleaved factors: `(l5, dinv)`.
type Interleaved<const P: usize> = (Vec<[f64; P]>, Vec<[f64; P]>);

/// `L D Lᵀ` of the step matrix of every lane.
#[derive(Clone, Debug)]
pub(crate) enum LaneFactor<const W: usize> {
    /// All lanes have the same matrix: one scalar factorisation.
    Shared(BandedLdlt),
    /// Lane `l` uses factorisation `l mod 2` (`W = 4`): `l5[5 i + m - 1][l % 2]`.
    Paired {
        l5: Vec<[f64; 2]>,
        dinv: Vec<[f64; 2]>,
    },
    /// Lane `l`'s factors at `[l]`: `l5[5 i + m - 1] = L[i][i-m]`, `dinv[i] = 1/D[i]`.
    PerLane {
        l5: Vec<[f64; W]>,
        dinv: Vec<[f64; W]>,
    },
}

impl<const W: usize> LaneFactor<W> {
    /// Solve in place for all lanes.
    pub fn solve(&self, b: &mut [[f64; W]]) {
        match self {
            LaneFactor::Shared(f) => f.solve_lanes(b),
            LaneFactor::Paired { l5, dinv } => {
                let n = b.len();
                for i in 0..n {
                    for m in 1..=5.min(i) {
                        let (c, y) = (l5[5 * i + m - 1], b[i - m]);
                        for l in 0..W {
                            b[i][l] -= c[l % 2] * y[l];
                        }
                    }
                }
                for i in (0..n).rev() {
                    for l in 0..W {
                        b[i][l] *= dinv[i][l % 2];
                    }
                    for m in 1..=5.min(n - 1 - i) {
                        let (c, y) = (l5[5 * (i + m) + m - 1], b[i + m]);
                        for l in 0..W {
                            b[i][l] -= c[l % 2] * y[l];
                        }
                    }
                }
            }
            LaneFactor::PerLane { l5, dinv } => {
                let n = b.len();
                for i in 0..n {
                    for m in 1..=5.min(i) {
                        let (c, y) = (l5[5 * i + m - 1], b[i - m]);
                        for l in 0..W {
                            b[i][l] -= c[l] * y[l];
                        }
                    }
                }
                for i in (0..n).rev() {
                    for l in 0..W {
                        b[i][l] *= dinv[i][l];
                    }
                    for m in 1..=5.min(n - 1 - i) {
                        let (c, y) = (l5[5 * (i + m) + m - 1], b[i + m]);
                        for l in 0..W {
                            b[i][l] -= c[l] * y[l];
                        }
                    }
                }
            }
        }
    }

    fn heap_bytes(&self) -> usize {
        match self {
            LaneFactor::Shared(f) => f.heap_bytes(),
            LaneFactor::Paired { l5, dinv } => (l5.capacity() + dinv.capacity()) * 16,
            LaneFactor::PerLane { l5, dinv } => {
                (l5.capacity() + dinv.capacity()) * std::mem::size_of::<[f64; W]>()
            }
        }
    }
}

/// A copy of the state.
#[derive(Clone, Debug)]
pub(crate) struct SavedState<const W: usize> {
    pub x: Vec<[f64; W]>,
    pub v: Vec<[f64; W]>,
    pub a: Vec<[f64; W]>,
}

#[derive(Clone, Debug)]
pub(crate) struct Block<const W: usize> {
    pub name: &'static str,
    pub x: Vec<[f64; W]>,
    pub v: Vec<[f64; W]>,
    /// The acceleration; in the increment form the step uses this array as
    /// scratch and `accel_valid` turns false until it is recomputed.
    pub a: Vec<[f64; W]>,
    pub accel_valid: bool,
    /// The state before a step in acceleration form (whose predictor writes
    /// the state before the solve), put back if the step fails (see
    /// `kernel::prepare_block`).
    pub saved: SavedState<W>,
    /// Point loads assembled per row: the load at the end of the coming step.
    pub load: Vec<[f64; W]>,
    /// The load of the last step, kept (copy on first change) when the load
    /// changes, because the increment form integrates the mean of the two.
    pub load_prev: Vec<[f64; W]>,
    pub density_prev: [f64; W],
    /// Loads changed since the last step.
    pub load_changed: bool,
    /// Uniform load density per lane (multiplies the shared `∫φ` vector).
    pub density: [f64; W],
    pub held: Vec<Held<W>>,
    /// Rigid bodies lumped into rows: `(row, mass per lane)` \[kg or kg·m²\],
    /// added to `M` (not to the damping).
    pub lumped: Vec<(usize, [f64; W])>,
    /// With lumped bodies, `M` per lane (held rows identity), factored at
    /// the refactorisation: the consistent acceleration without one.
    lumped_mass: Vec<BandedLdlt>,
    /// The unit mass `h M̂` with the held rows as identity, factored: the
    /// consistent acceleration of any lane is `(1/c_mass) M⁻¹ r` without a
    /// refactorisation (reactions after increment-form steps).
    pub unit_mass_factor: BandedLdlt,
    pub corrections: Vec<Correction<W>>,
    /// Node `j` has a held row within nodes `j-1..=j+1`.
    pub touched: Vec<bool>,
    pub coef: [Coefficients; W],
    /// `-m̂ρ` and `-k̂` per lane: the right-hand side is
    /// `S + scale_v (M_unit V*) + scale_x (S_unit X*)`.
    pub scale_v: [f64; W],
    pub scale_x: [f64; W],
    /// The same for the increment form: `r = dt²/2 S̄ + trap_v (M_unit V) + trap_x (S_unit X)`
    /// with `trap_v = dt μ̂ρ`, `trap_x = -dt²/2 k̂`.
    pub trap_v: [f64; W],
    pub trap_x: [f64; W],
    pub unit: Unit,
    /// `F` (or `G`) with held rows and columns replaced by identity.
    pub factor: LaneFactor<W>,
    /// Whether the block has anything to do.
    pub active: bool,
    /// Worst forward error of the set-up's test solves (see `checked_factor`).
    pub forward_error: f64,
}

impl<const W: usize> Block<W> {
    pub fn new(
        name: &'static str,
        nelt: usize,
        held_rows: &[usize],
        coef: [Coefficients; W],
        unit: &Unit,
        k: &StepConstants,
    ) -> Result<Self> {
        let n = 3 * (nelt + 1);
        let mut b = Self {
            name,
            x: vec![[0.0; W]; n],
            v: vec![[0.0; W]; n],
            a: vec![[0.0; W]; n],
            accel_valid: true,
            saved: SavedState {
                x: Vec::new(),
                v: Vec::new(),
                a: Vec::new(),
            },
            load: vec![[0.0; W]; n],
            load_prev: vec![[0.0; W]; n],
            density_prev: [0.0; W],
            load_changed: false,
            density: [0.0; W],
            held: held_rows
                .iter()
                .map(|&row| Held {
                    row,
                    target: [0.0; W],
                    accel: [0.0; W],
                })
                .collect(),
            lumped: Vec::new(),
            lumped_mass: Vec::new(),
            unit_mass_factor: BandedLdlt::factor(&SymBand::zeros(0, 5), name)?,
            corrections: Vec::new(),
            touched: vec![false; nelt + 1],
            coef,
            scale_v: [0.0; W],
            scale_x: [0.0; W],
            trap_v: [0.0; W],
            trap_x: [0.0; W],
            unit: *unit,
            factor: LaneFactor::Shared(BandedLdlt::factor(&SymBand::zeros(0, 5), name)?),
            active: false,
            forward_error: 0.0,
        };
        b.refactor(nelt, coef, k)?;
        b.unit_mass_factor = BandedLdlt::factor(&b.held_band(nelt, 1.0, 0.0), "M")?;
        Ok(b)
    }

    /// Rebuild everything that depends on parameters, `dt` or held rows.
    /// The copy of the state the acceleration form needs to undo a failed
    /// step (see `kernel::prepare_block`); none for the increment form.
    fn size_saved(&mut self, k: &StepConstants) {
        let n = if k.trapezoidal { 0 } else { self.x.len() };
        for v in [&mut self.saved.x, &mut self.saved.v, &mut self.saved.a] {
            v.resize(n, [0.0; W]);
            v.shrink_to_fit();
        }
    }

    pub fn refactor(
        &mut self,
        nelt: usize,
        coef: [Coefficients; W],
        k: &StepConstants,
    ) -> Result<()> {
        self.size_saved(k);
        self.coef = coef;
        self.scale_v = coef.map(|c| -c.damping);
        self.scale_x = coef.map(|c| -c.stiffness);
        self.trap_v = coef.map(|c| k.dt * c.mass);
        self.trap_x = coef.map(|c| -0.5 * k.dt * k.dt * c.stiffness);
        let scales = self.tangent_scales(k);
        self.forward_error = 0.0;
        self.factor = self.lane_factor(nelt, scales)?;
        self.lumped_mass.clear();
        if !self.lumped.is_empty() {
            for l in 0..W {
                let band = self.lane_band(nelt, self.coef[l].mass, 0.0, Some(l));
                self.lumped_mass.push(BandedLdlt::factor(&band, "M")?);
            }
        }
        self.corrections.clear();
        self.touched.iter_mut().for_each(|t| *t = false);
        let unit = self.unit;
        // The increment form's right-hand side has the lumped masses' `dt m V`.
        for &(row, _) in &self.lumped {
            self.touched[row / 3] = true;
        }
        for (h, held) in self.held.iter().enumerate() {
            let g = held.row;
            let node = g / 3;
            for j in node.saturating_sub(1)..=(node + 1).min(nelt) {
                self.touched[j] = true;
            }
            for i in (3 * node).saturating_sub(3)..(3 * node + 6).min(3 * (nelt + 1)) {
                if self.is_held(i) {
                    continue;
                }
                let (m, s) = (
                    unit.mass.entry(nelt, i, g),
                    unit.stiffness.entry(nelt, i, g),
                );
                let coef = scales.map(|(fm, fk)| fm * m + fk * s);
                if coef.iter().any(|&c| c != 0.0) {
                    self.corrections.push(Correction {
                        row: i,
                        held: h,
                        coef,
                    });
                }
            }
        }
        Ok(())
    }

    /// Factor `fm M_unit + fk S_unit` (held rows identity) of every lane,
    /// once per distinct lane.
    fn lane_factor(&mut self, nelt: usize, scales: [(f64, f64); W]) -> Result<LaneFactor<W>> {
        let same = |a: usize, b: usize| {
            scales[a] == scales[b] && self.lumped.iter().all(|(_, m)| m[a] == m[b])
        };
        if (0..W).all(|l| same(l, 0)) {
            let (fm, fk) = scales[0];
            return Ok(LaneFactor::Shared(self.checked_factor(nelt, fm, fk, 0)?));
        }
        if W == 4 && (0..W).all(|l| same(l, l % 2)) {
            let (l5, dinv) = self.interleaved::<2>(nelt, &scales[..2])?;
            return Ok(LaneFactor::Paired { l5, dinv });
        }
        let (l5, dinv) = self.interleaved::<W>(nelt, &scales)?;
        Ok(LaneFactor::PerLane { l5, dinv })
    }

    /// Factor `P` scalar systems and interleave them: `(l5, dinv)` with
    /// entry `[p]` from system `p`.
    fn interleaved<const P: usize>(
        &mut self,
        nelt: usize,
        scales: &[(f64, f64)],
    ) -> Result<Interleaved<P>> {
        let n = 3 * (nelt + 1);
        let mut l5 = vec![[0.0; P]; 5 * n];
        let mut dinv = vec![[0.0; P]; n];
        for (p, &(fm, fk)) in scales.iter().enumerate().take(P) {
            let f = self.checked_factor(nelt, fm, fk, p)?;
            for (dst, src) in l5.iter_mut().zip(f.sub_diagonals()) {
                dst[p] = *src;
            }
            for (dst, src) in dinv.iter_mut().zip(f.inverse_pivots()) {
                dst[p] = *src;
            }
        }
        Ok((l5, dinv))
    }

    /// Factor lane `lane`'s step matrix `fm M_unit + fk S_unit + M_lumped`
    /// (held rows identity) and check that it still solves: a test solve
    /// must keep six digits.
    fn checked_factor(&mut self, nelt: usize, fm: f64, fk: f64, lane: usize) -> Result<BandedLdlt> {
        let band = self.lane_band(nelt, fm, fk, Some(lane));
        let f = BandedLdlt::factor(&band, self.name)?;
        let forward_error = f.forward_error(&band);
        if forward_error > MAX_FORWARD_ERROR {
            return Err(TubeError::IllConditioned {
                matrix: self.name,
                forward_error,
            });
        }
        self.forward_error = self.forward_error.max(forward_error);
        Ok(f)
    }

    /// Per lane, `F = fm M_unit + fk S_unit`.
    pub fn tangent_scales(&self, k: &StepConstants) -> [(f64, f64); W] {
        self.coef
            .map(|c| (c.mass + k.cv * c.damping, k.cx * c.stiffness))
    }

    /// `fm M_unit + fk S_unit` with held rows replaced by identity.
    pub fn held_band(&self, nelt: usize, fm: f64, fk: f64) -> SymBand {
        self.lane_band(nelt, fm, fk, None)
    }

    /// The same plus lane `lane`'s lumped masses, if given.
    fn lane_band(&self, nelt: usize, fm: f64, fk: f64, lane: Option<usize>) -> SymBand {
        let mut f = SymBand::zeros(3 * (nelt + 1), 5);
        self.unit.mass.add_to(nelt, fm, &mut f);
        self.unit.stiffness.add_to(nelt, fk, &mut f);
        if let Some(l) = lane {
            for &(row, m) in &self.lumped {
                f.add(row, row, m[l]);
            }
        }
        for h in &self.held {
            f.hold(h.row);
        }
        f
    }

    /// Call before changing `load` or `density`: keeps the last step's load.
    pub fn before_load_change(&mut self) {
        if !self.load_changed {
            self.load_prev.copy_from_slice(&self.load);
            self.density_prev = self.density;
            self.load_changed = true;
        }
    }

    /// The acceleration: the stored one, or (after increment-form steps) the
    /// consistent one computed now. Not for the step.
    pub fn acceleration(&self, dens: &[f64]) -> Result<std::borrow::Cow<'_, [[f64; W]]>> {
        if self.accel_valid {
            return Ok(std::borrow::Cow::Borrowed(&self.a));
        }
        let mut r = self.dynamic_residual(dens, None);
        for h in &self.held {
            r[h.row] = [0.0; W];
        }
        if !self.lumped_mass.is_empty() {
            // `M` is no longer a multiple of the unit mass: its lanes' own factors.
            let mut col = vec![0.0; r.len()];
            for (l, f) in self.lumped_mass.iter().enumerate() {
                for (c, row) in col.iter_mut().zip(r.iter()) {
                    *c = row[l];
                }
                f.solve_in_place(&mut col);
                for (row, c) in r.iter_mut().zip(&col) {
                    row[l] = *c;
                }
            }
            return Ok(std::borrow::Cow::Owned(r));
        }
        self.unit_mass_factor.solve_lanes(&mut r);
        let inv = self.coef.map(|c| 1.0 / c.mass);
        for row in r.iter_mut() {
            for l in 0..W {
                row[l] *= inv[l];
            }
        }
        Ok(std::borrow::Cow::Owned(r))
    }

    pub fn is_held(&self, row: usize) -> bool {
        self.held.iter().any(|h| h.row == row)
    }

    /// Whether anything in the block is non-zero.
    pub fn recompute_active(&mut self) {
        let nz = |v: &[[f64; W]]| v.iter().any(|r| r.iter().any(|&x| x != 0.0));
        self.active = nz(&self.x)
            || nz(&self.v)
            || nz(&self.a)
            || nz(&self.load)
            || self.density.iter().any(|&d| d != 0.0)
            || self.held.iter().any(|h| h.target.iter().any(|&t| t != 0.0));
    }

    /// Solve `(fm_l M + fk_l K) y_l = b_l` (held rows identity) lane by lane:
    /// set-up and initial-state solves, not the step.
    fn solve_per_lane(
        &self,
        scales: [(f64, f64); W],
        b: &mut [[f64; W]],
        name: &'static str,
        lumped: bool,
    ) -> Result<()> {
        let nelt = b.len() / 3 - 1;
        let mut col = vec![0.0; b.len()];
        for l in 0..W {
            let (fm, fk) = scales[l];
            let band = self.lane_band(nelt, fm, fk, lumped.then_some(l));
            let f = BandedLdlt::factor(&band, name)?;
            for (c, r) in col.iter_mut().zip(b.iter()) {
                *c = r[l];
            }
            f.solve_in_place(&mut col);
            for (r, c) in b.iter_mut().zip(&col) {
                r[l] = *c;
            }
        }
        Ok(())
    }

    /// Static equilibrium `K X = S` with held rows at their targets; `V = 0`.
    pub fn solve_static(&mut self, nelt: usize, dens: &[f64], field: crate::Field) -> Result<()> {
        if self.held.is_empty() {
            return Err(TubeError::Unconstrained { field });
        }
        let mut rhs = self.total_load(dens);
        for h in &self.held {
            for i in (3 * (h.row / 3)).saturating_sub(3)..(3 * (h.row / 3) + 6).min(rhs.len()) {
                if !self.is_held(i) {
                    let kig = self.unit.stiffness.entry(nelt, i, h.row);
                    for l in 0..W {
                        rhs[i][l] -= self.coef[l].stiffness * kig * h.target[l];
                    }
                }
            }
        }
        for h in &self.held {
            rhs[h.row] = h.target;
        }
        let scales = self.coef.map(|c| (0.0, c.stiffness));
        self.solve_per_lane(scales, &mut rhs, "K", false)?;
        self.x = rhs;
        self.v.iter_mut().for_each(|r| *r = [0.0; W]);
        Ok(())
    }

    /// Make `A` consistent: `M A = S - C V - K X` on free rows, `A = 0` on held rows.
    pub fn recompute_acceleration(&mut self, dens: &[f64]) -> Result<()> {
        let mut r = self.dynamic_residual(dens, None);
        for h in &self.held {
            r[h.row] = [0.0; W];
        }
        let scales = self.coef.map(|c| (c.mass, 0.0));
        self.solve_per_lane(scales, &mut r, "M", true)?;
        self.a = r;
        self.accel_valid = true;
        // The state is now consistent with the current load: it is the load
        // at the start of the next step.
        self.load_prev.copy_from_slice(&self.load);
        self.density_prev = self.density;
        self.load_changed = false;
        Ok(())
    }

    /// `S` including the density part.
    pub fn total_load(&self, dens: &[f64]) -> Vec<[f64; W]> {
        let mut s = self.load.clone();
        for (row, d) in s.iter_mut().zip(dens) {
            for l in 0..W {
                row[l] += d * self.density[l];
            }
        }
        s
    }

    /// `S - C V - K X` (and `- M a` if `with_inertia`, with `a` the given acceleration).
    pub fn dynamic_residual(&self, dens: &[f64], inertia: Option<&[[f64; W]]>) -> Vec<[f64; W]> {
        let n = self.x.len();
        let mut r = self.total_load(dens);
        let mut tmp = vec![[0.0; W]; n];
        self.unit.mass.apply(&self.v, &mut tmp);
        add_scaled(&mut r, &tmp, self.coef.map(|c| -c.damping));
        self.unit.stiffness.apply(&self.x, &mut tmp);
        add_scaled(&mut r, &tmp, self.coef.map(|c| -c.stiffness));
        if let Some(a) = inertia {
            self.unit.mass.apply(a, &mut tmp);
            add_scaled(&mut r, &tmp, self.coef.map(|c| -c.mass));
            for &(row, m) in &self.lumped {
                for l in 0..W {
                    r[row][l] -= m[l] * a[row][l];
                }
            }
        }
        r
    }

    /// `(kinetic, elastic)` energy of the block \[J\].
    pub fn energies(&self) -> (f64, f64) {
        let n = self.x.len();
        let mut tmp = vec![[0.0; W]; n];
        self.unit.mass.apply(&self.v, &mut tmp);
        let kin =
            0.5 * weighted_dot(&self.v, &tmp, self.coef.map(|c| c.mass)) + self.lumped_kinetic();
        self.unit.stiffness.apply(&self.x, &mut tmp);
        let ela = 0.5 * weighted_dot(&self.x, &tmp, self.coef.map(|c| c.stiffness));
        (kin, ela)
    }

    /// Kinetic plus elastic energy \[J\], allocation-free.
    pub fn total_energy(&self) -> f64 {
        0.5 * (self.unit.mass.quadratic(&self.v, self.coef.map(|c| c.mass))
            + self
                .unit
                .stiffness
                .quadratic(&self.x, self.coef.map(|c| c.stiffness)))
            + self.lumped_kinetic()
    }

    /// `½ Σ m v²` of the lumped bodies \[J\].
    fn lumped_kinetic(&self) -> f64 {
        self.lumped
            .iter()
            .map(|&(row, m)| {
                (0..W)
                    .map(|l| 0.5 * m[l] * self.v[row][l].powi(2))
                    .sum::<f64>()
            })
            .sum()
    }

    /// `Sᵀ X` of this block (point loads and the uniform density) \[J\].
    pub fn load_work(&self, dens: &[f64]) -> f64 {
        // One accumulator per lane: independent chains the compiler can
        // keep in one vector register.
        let mut w = [0.0; W];
        for ((x, s), d) in self.x.iter().zip(&self.load).zip(dens) {
            for l in 0..W {
                w[l] += x[l] * (s[l] + d * self.density[l]);
            }
        }
        w.iter().sum()
    }

    /// Whether a held row has a non-zero target (prescribed motion).
    pub fn driven(&self) -> bool {
        self.held.iter().any(|h| h.target.iter().any(|&t| t != 0.0))
    }

    /// `out = F v` (unmodified tangent).
    pub fn apply_tangent(&self, k: &StepConstants, v: &[[f64; W]], out: &mut [[f64; W]]) {
        let scales = self.tangent_scales(k);
        let mut tmp = vec![[0.0; W]; v.len()];
        out.iter_mut().for_each(|r| *r = [0.0; W]);
        self.unit.mass.apply(v, &mut tmp);
        add_scaled(out, &tmp, scales.map(|s| s.0));
        self.unit.stiffness.apply(v, &mut tmp);
        add_scaled(out, &tmp, scales.map(|s| s.1));
        for &(row, m) in &self.lumped {
            for l in 0..W {
                out[row][l] += m[l] * v[row][l];
            }
        }
    }

    pub fn heap_bytes(&self) -> usize {
        let row = std::mem::size_of::<[f64; W]>();
        (self.x.capacity()
            + self.v.capacity()
            + self.a.capacity()
            + self.saved.x.capacity()
            + self.saved.v.capacity()
            + self.saved.a.capacity()
            + self.load.capacity()
            + self.load_prev.capacity())
            * row
            + self.held.capacity() * std::mem::size_of::<Held<W>>()
            + self.lumped.capacity() * std::mem::size_of::<(usize, [f64; W])>()
            + self
                .lumped_mass
                .iter()
                .map(BandedLdlt::heap_bytes)
                .sum::<usize>()
            + self.corrections.capacity() * std::mem::size_of::<Correction<W>>()
            + self.touched.capacity()
            + self.factor.heap_bytes()
    }
}

fn add_scaled<const W: usize>(r: &mut [[f64; W]], t: &[[f64; W]], s: [f64; W]) {
    for (a, b) in r.iter_mut().zip(t) {
        for l in 0..W {
            a[l] += s[l] * b[l];
        }
    }
}

fn weighted_dot<const W: usize>(a: &[[f64; W]], b: &[[f64; W]], w: [f64; W]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (0..W).map(|l| w[l] * x[l] * y[l]).sum::<f64>())
        .sum()
}
