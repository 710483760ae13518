//! One block of the paper model: `W` scalar systems that share a matrix.
//!
//! Position and rotation are independent, every matrix is a scalar band times
//! the 3 components, and for a straight rest shape the components decouple
//! (rotation in the rest frame: the axial component has twice the inertia).
//! So the model has three distinct scalar systems, each stepped for all its
//! components in one sweep with the components interleaved (`[f64; W]` per
//! row, one SIMD register):
//!
//! | block | lanes | matrix |
//! |---|---|---|
//! | position | x, y, z (+1 unused) | `F` |
//! | rotation, transverse | local x, y | `G` with `J = 1` |
//! | rotation, axial | local z | `G` with `J = 2` |
//!
//! A block whose state, loads and targets are all exactly zero is skipped.

use super::stencil::NodeStencil;
use crate::banded::{BandedLdlt, SymBand};
use crate::error::{Result, TubeError};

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
pub(crate) struct Correction {
    pub row: usize,
    pub held: usize,
    pub coef: f64,
}

/// Per-block physical coefficients: mass, damping and stiffness per unit
/// length of the block's scalar system.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Coefficients {
    /// `μ̂ ρ` with `ρ = π(b²-a²)` or `(π/4)(b⁴-a⁴) J` [kg/m or kg·m].
    pub mass: f64,
    /// `m̂ ρ` [N·s/m² or N·s].
    pub damping: f64,
    /// `k̂` [N] or `ℓ̂` [N·m²].
    pub stiffness: f64,
}

/// Constants of one Newmark step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StepConstants {
    pub dt: f64,
    /// `dt²/2 (1 - β2)`: predictor weight of the acceleration in `X*`.
    pub pred_xa: f64,
    /// `dt (1 - β1)`: predictor weight of the acceleration in `V*`.
    pub pred_va: f64,
    /// `β2 dt²/2`: corrector weight in `X`.
    pub cx: f64,
    /// `β1 dt`: corrector weight in `V`.
    pub cv: f64,
}

impl StepConstants {
    pub fn new(n: &crate::Newmark) -> Self {
        let dt = n.dt;
        Self {
            dt,
            pred_xa: 0.5 * dt * dt * (1.0 - n.beta2),
            pred_va: dt * (1.0 - n.beta1),
            cx: 0.5 * n.beta2 * dt * dt,
            cv: n.beta1 * dt,
        }
    }
}

#[derive(Clone, Debug)]
pub(crate) struct Block<const W: usize> {
    pub name: &'static str,
    pub x: Vec<[f64; W]>,
    pub v: Vec<[f64; W]>,
    pub a: Vec<[f64; W]>,
    /// Point loads assembled per row.
    pub load: Vec<[f64; W]>,
    /// Uniform load density per lane (multiplies the shared `∫φ` vector).
    pub density: [f64; W],
    pub held: Vec<Held<W>>,
    pub corrections: Vec<Correction>,
    /// Node `j` has a held row within nodes `j-1..=j+1`.
    pub touched: Vec<bool>,
    pub coef: Coefficients,
    /// `-C` and `-K` as stencils (right-hand side of the step).
    pub rhs_v: NodeStencil,
    pub rhs_x: NodeStencil,
    /// `F` (or `G`) with held rows and columns replaced by identity.
    pub factor: BandedLdlt,
    /// Whether the block has anything to do.
    pub active: bool,
}

impl<const W: usize> Block<W> {
    pub fn new(
        name: &'static str,
        nelt: usize,
        held_rows: &[usize],
        coef: Coefficients,
        unit: &Unit,
        k: &StepConstants,
    ) -> Result<Self> {
        let n = 3 * (nelt + 1);
        let mut b = Self {
            name,
            x: vec![[0.0; W]; n],
            v: vec![[0.0; W]; n],
            a: vec![[0.0; W]; n],
            load: vec![[0.0; W]; n],
            density: [0.0; W],
            held: held_rows
                .iter()
                .map(|&row| Held {
                    row,
                    target: [0.0; W],
                    accel: [0.0; W],
                })
                .collect(),
            corrections: Vec::new(),
            touched: vec![false; nelt + 1],
            coef,
            rhs_v: unit.mass,
            rhs_x: unit.stiffness,
            factor: BandedLdlt::factor(&SymBand::zeros(0, 5), name)?,
            active: false,
        };
        b.refactor(nelt, coef, unit, k)?;
        Ok(b)
    }

    /// Rebuild everything that depends on parameters, `dt` or held rows.
    pub fn refactor(
        &mut self,
        nelt: usize,
        coef: Coefficients,
        unit: &Unit,
        k: &StepConstants,
    ) -> Result<()> {
        self.coef = coef;
        self.rhs_v = NodeStencil::from_element(&unit.mass.element, -coef.damping);
        self.rhs_x = NodeStencil::from_element(&unit.stiffness.element, -coef.stiffness);
        let (fm, fk) = self.tangent_scales(k);
        let f = self.held_band(nelt, unit, fm, fk);
        self.factor.refactor(&f, self.name)?;
        self.corrections.clear();
        self.touched.iter_mut().for_each(|t| *t = false);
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
                let coef = fm * unit.mass.entry(nelt, i, g) + fk * unit.stiffness.entry(nelt, i, g);
                if coef != 0.0 {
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

    /// `F = fm M_unit + fk S_unit`.
    pub fn tangent_scales(&self, k: &StepConstants) -> (f64, f64) {
        (
            self.coef.mass + k.cv * self.coef.damping,
            k.cx * self.coef.stiffness,
        )
    }

    /// `fm M_unit + fk S_unit` with held rows replaced by identity.
    pub fn held_band(&self, nelt: usize, unit: &Unit, fm: f64, fk: f64) -> SymBand {
        let mut f = SymBand::zeros(3 * (nelt + 1), 5);
        unit.mass.add_to(nelt, fm, &mut f);
        unit.stiffness.add_to(nelt, fk, &mut f);
        for h in &self.held {
            f.hold(h.row);
        }
        f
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

    /// Static equilibrium `K X = S` with held rows at their targets; `V = 0`.
    pub fn solve_static(&mut self, nelt: usize, unit: &Unit, dens: &[f64]) -> Result<()> {
        if self.held.is_empty() {
            return Err(TubeError::Unconstrained {
                field: if self.name == "F" {
                    crate::Field::Position
                } else {
                    crate::Field::Rotation
                },
            });
        }
        let k = self.held_band(nelt, unit, 0.0, self.coef.stiffness);
        let factor = BandedLdlt::factor(&k, "K")?;
        let mut rhs = self.total_load(dens);
        for h in &self.held {
            for i in (3 * (h.row / 3)).saturating_sub(3)..(3 * (h.row / 3) + 6).min(rhs.len()) {
                if !self.is_held(i) {
                    let kig = self.coef.stiffness * unit.stiffness.entry(nelt, i, h.row);
                    for l in 0..W {
                        rhs[i][l] -= kig * h.target[l];
                    }
                }
            }
        }
        for h in &self.held {
            rhs[h.row] = h.target;
        }
        factor.solve_lanes(&mut rhs);
        self.x = rhs;
        self.v.iter_mut().for_each(|r| *r = [0.0; W]);
        Ok(())
    }

    /// Make `A` consistent: `M A = S - C V - K X` on free rows, `A = 0` on held rows.
    pub fn recompute_acceleration(&mut self, nelt: usize, unit: &Unit, dens: &[f64]) -> Result<()> {
        let m = self.held_band(nelt, unit, self.coef.mass, 0.0);
        let factor = BandedLdlt::factor(&m, "M")?;
        let mut r = self.dynamic_residual(unit, dens, false);
        for h in &self.held {
            r[h.row] = [0.0; W];
        }
        factor.solve_lanes(&mut r);
        self.a = r;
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

    /// `S - C V - K X` (and `- M A` if `with_inertia`).
    pub fn dynamic_residual(&self, unit: &Unit, dens: &[f64], with_inertia: bool) -> Vec<[f64; W]> {
        let n = self.x.len();
        let mut r = self.total_load(dens);
        let mut tmp = vec![[0.0; W]; n];
        unit.mass.apply(&self.v, &mut tmp);
        add_into(&mut r, &tmp, -self.coef.damping);
        unit.stiffness.apply(&self.x, &mut tmp);
        add_into(&mut r, &tmp, -self.coef.stiffness);
        if with_inertia {
            unit.mass.apply(&self.a, &mut tmp);
            add_into(&mut r, &tmp, -self.coef.mass);
        }
        r
    }

    /// `(kinetic, elastic)` energy of the block [J].
    pub fn energies(&self, unit: &Unit) -> (f64, f64) {
        let n = self.x.len();
        let mut tmp = vec![[0.0; W]; n];
        unit.mass.apply(&self.v, &mut tmp);
        let kin = 0.5 * self.coef.mass * dot(&self.v, &tmp);
        unit.stiffness.apply(&self.x, &mut tmp);
        let ela = 0.5 * self.coef.stiffness * dot(&self.x, &tmp);
        (kin, ela)
    }

    /// `out = F v` (unmodified tangent).
    pub fn apply_tangent(
        &self,
        unit: &Unit,
        k: &StepConstants,
        v: &[[f64; W]],
        out: &mut [[f64; W]],
    ) {
        let (fm, fk) = self.tangent_scales(k);
        let mut tmp = vec![[0.0; W]; v.len()];
        unit.mass.apply(v, out);
        for r in out.iter_mut() {
            for x in r.iter_mut() {
                *x *= fm;
            }
        }
        unit.stiffness.apply(v, &mut tmp);
        add_into(out, &tmp, fk);
    }

    pub fn heap_bytes(&self) -> usize {
        let row = std::mem::size_of::<[f64; W]>();
        (self.x.capacity() + self.v.capacity() + self.a.capacity() + self.load.capacity()) * row
            + self.held.capacity() * std::mem::size_of::<Held<W>>()
            + self.corrections.capacity() * std::mem::size_of::<Correction>()
            + self.touched.capacity()
            + self.factor.heap_bytes()
    }
}

/// The unit (coefficient-free) assembled mass and stiffness stencils:
/// `h M̂` and `Ŝ / h`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Unit {
    pub mass: NodeStencil,
    pub stiffness: NodeStencil,
}

fn add_into<const W: usize>(r: &mut [[f64; W]], t: &[[f64; W]], s: f64) {
    for (a, b) in r.iter_mut().zip(t) {
        for l in 0..W {
            a[l] += s * b[l];
        }
    }
}

fn dot<const W: usize>(a: &[[f64; W]], b: &[[f64; W]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (0..W).map(|l| x[l] * y[l]).sum::<f64>())
        .sum()
}
