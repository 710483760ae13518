//! Baselines stepped side by side with the core, all from the same initial
//! state and the same element integrals:
//!
//! - [`Layout::PaperLayout`]: the system solved the way the paper did, one
//!   banded system of 9 DOFs per node for position and one for rotation
//!   (half-bandwidth 17);
//! - [`Layout::Scalar`]: a plain scalar version of the core, the six scalar
//!   systems (3 DOFs per node, half-bandwidth 5) one after the other;
//! - [`DenseBaseline`]: the position and rotation systems as dense matrices,
//!   Cholesky-factored once (small Nelt only).
//!
//! Both banded layouts run the same generic banded kernel ([`BandedNewmark`]:
//! `SymBand` products, `BandedLdlt` substitutions, scalar loops), so their
//! ratio measures the layout, not a slow baseline.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};
use tube_spline::banded::{BandedLdlt, SymBand};
use tube_spline::element::ReferenceElement;
use tube_spline::{Field, Newmark, PaperTube, Result as TubeResult, TubeModel, TubeParams};

/// The Newmark constants, as in the core.
#[derive(Clone, Copy, Debug)]
struct Consts {
    dt: f64,
    pred_xa: f64,
    pred_va: f64,
    cx: f64,
    cv: f64,
}

impl Consts {
    fn new(n: &Newmark) -> Self {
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

/// One banded system `M A + γ M V + K X = 0` (no load: the release scenario)
/// stepped by Newmark with the generic scalar banded kernel.
#[derive(Clone, Debug)]
pub struct BandedNewmark {
    mass: SymBand,
    stiffness: SymBand,
    /// `m̂ / μ̂`: the damping matrix is `gamma * mass`.
    gamma: f64,
    factor: BandedLdlt,
    held: Vec<usize>,
    pub x: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    tmp: Vec<f64>,
    rhs: Vec<f64>,
    k: Consts,
}

impl BandedNewmark {
    fn new(
        mass: SymBand,
        stiffness: SymBand,
        gamma: f64,
        held: Vec<usize>,
        newmark: &Newmark,
    ) -> TubeResult<Self> {
        let n = mass.order();
        let k = Consts::new(newmark);
        let mut f = SymBand::zeros(n, mass.half_bandwidth());
        for i in 0..n {
            for j in i.saturating_sub(mass.half_bandwidth())..=i {
                let v = (1.0 + k.cv * gamma) * mass.get(i, j) + k.cx * stiffness.get(i, j);
                if v != 0.0 {
                    f.set(i, j, v);
                }
            }
        }
        for &g in &held {
            f.hold(g);
        }
        Ok(Self {
            factor: BandedLdlt::factor(&f, "F")?,
            mass,
            stiffness,
            gamma,
            held,
            x: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            tmp: vec![0.0; n],
            rhs: vec![0.0; n],
            k,
        })
    }

    /// One step: predictor, `r = -γ M V* - K X*`, solve, corrector.
    pub fn step(&mut self) {
        let k = self.k;
        for i in 0..self.x.len() {
            self.x[i] += k.dt * self.v[i] + k.pred_xa * self.a[i];
            self.v[i] += k.pred_va * self.a[i];
        }
        self.mass.mul_vec(&self.v, &mut self.tmp);
        self.stiffness.mul_vec(&self.x, &mut self.rhs);
        for (r, t) in self.rhs.iter_mut().zip(&self.tmp) {
            *r = -*r - self.gamma * t;
        }
        for &g in &self.held {
            self.rhs[g] = 0.0;
        }
        self.factor.solve_in_place(&mut self.rhs);
        std::mem::swap(&mut self.a, &mut self.rhs);
        for i in 0..self.x.len() {
            self.x[i] += k.cx * self.a[i];
            self.v[i] += k.cv * self.a[i];
        }
    }

    /// The highest frequency `ω_max = √λ_max(M⁻¹ K)` of the free DOFs
    /// \[rad/s\], by power iteration.
    pub fn highest_frequency(&self, iterations: usize) -> f64 {
        let n = self.x.len();
        let mut m = self.mass.clone();
        for &g in &self.held {
            m.hold(g);
        }
        let Ok(mf) = BandedLdlt::factor(&m, "M") else {
            return f64::NAN;
        };
        let mut x: Vec<f64> = (0..n)
            .map(|i| 1.0 + 0.5 * (0.37 * i as f64).sin())
            .collect();
        let (mut kx, mut mx) = (vec![0.0; n], vec![0.0; n]);
        let mut lambda = 0.0;
        for _ in 0..iterations {
            for &g in &self.held {
                x[g] = 0.0;
            }
            self.stiffness.mul_vec(&x, &mut kx);
            self.mass.mul_vec(&x, &mut mx);
            let (num, den): (f64, f64) = (
                x.iter().zip(&kx).map(|(a, b)| a * b).sum(),
                x.iter().zip(&mx).map(|(a, b)| a * b).sum(),
            );
            lambda = num / den;
            for &g in &self.held {
                kx[g] = 0.0;
            }
            mf.solve_in_place(&mut kx);
            let norm = kx.iter().map(|v| v * v).sum::<f64>().sqrt();
            x = kx.iter().map(|v| v / norm).collect();
        }
        lambda.sqrt()
    }

    /// Bytes held.
    pub fn heap_bytes(&self) -> usize {
        let n = self.x.len();
        8 * (5 * n + (self.mass.half_bandwidth() + 1) * n * 3) + self.factor.heap_bytes()
    }
}

/// How the DOFs of a tube are arranged into banded systems.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// Six scalar systems of `3 (Nelt + 1)` DOFs, half-bandwidth 5.
    Scalar,
    /// Two systems (position, rotation) of `9 (Nelt + 1)` DOFs, half-bandwidth 17.
    PaperLayout,
}

/// A tube along +x (`Fixed` at node 0) as banded systems in one [`Layout`].
#[derive(Clone, Debug)]
pub struct BandedBaseline {
    pub layout: Layout,
    pub systems: Vec<BandedNewmark>,
    elements: usize,
}

/// `(field, component)` → (mass coefficient `μ̂ ρ J`, stiffness) for a tube along +x.
fn coefficients(p: &TubeParams, field: Field, comp: usize) -> (f64, f64) {
    match field {
        Field::Position => (p.density * p.area(), p.stiffness),
        Field::Rotation => {
            let j = if comp == 0 { 2.0 } else { 1.0 };
            (p.density * p.second_moment() * j, p.twist_stiffness)
        }
    }
}

impl BandedBaseline {
    /// Assemble, hold node 0's values, factor, and copy the core's state.
    pub fn new(layout: Layout, tube: &PaperTube) -> TubeResult<Self> {
        let cfg = tube.config();
        let p = cfg.params;
        let nelt = cfg.elements;
        let h = cfg.element_length();
        let e = ReferenceElement::new();
        let gamma = p.damping / p.density;
        let (x, v, a) = tube.state();
        let mut systems = Vec::new();
        for field in [Field::Position, Field::Rotation] {
            // (component, system, index map) per layout.
            let comps: Vec<Vec<usize>> = match layout {
                Layout::Scalar => vec![vec![0], vec![1], vec![2]],
                Layout::PaperLayout => vec![vec![0, 1, 2]],
            };
            for group in comps {
                let per_node = 3 * group.len();
                let n = per_node * (nelt + 1);
                let kd = per_node * 2 - 1;
                let idx = |node: usize, slot: usize, k: usize| per_node * node + 3 * slot + k;
                let mut mass = SymBand::zeros(n, kd);
                let mut stiff = SymBand::zeros(n, kd);
                for (slot, &c) in group.iter().enumerate() {
                    let (mc, kc) = coefficients(&p, field, c);
                    for el in 0..nelt {
                        for ia in 0..6 {
                            for ib in 0..6 {
                                let (i, j) = (
                                    idx(el + ia / 3, slot, ia % 3),
                                    idx(el + ib / 3, slot, ib % 3),
                                );
                                if i >= j {
                                    mass.add(i, j, mc * h * e.mass[ia][ib]);
                                    stiff.add(i, j, kc / h * e.stiffness[ia][ib]);
                                }
                            }
                        }
                    }
                }
                let held: Vec<usize> = (0..group.len()).map(|slot| idx(0, slot, 0)).collect();
                let mut sys = BandedNewmark::new(mass, stiff, gamma, held, &cfg.newmark)?;
                for (slot, &c) in group.iter().enumerate() {
                    for node in 0..=nelt {
                        for k in 0..3 {
                            let row = 3 * node + k;
                            let i = idx(node, slot, k);
                            sys.x[i] = x.field(field)[row][c];
                            sys.v[i] = v.field(field)[row][c];
                            sys.a[i] = a.field(field)[row][c];
                        }
                    }
                }
                systems.push(sys);
            }
        }
        Ok(Self {
            layout,
            systems,
            elements: nelt,
        })
    }

    /// One step of every system.
    pub fn step(&mut self) {
        for s in &mut self.systems {
            s.step();
        }
    }

    /// The displacement `X` (or `Θ`) at `node`, global components.
    pub fn node_value(&self, field: Field, node: usize) -> [f64; 3] {
        let base = if field == Field::Position {
            0
        } else {
            self.systems.len() / 2
        };
        let mut out = [0.0; 3];
        for (c, o) in out.iter_mut().enumerate() {
            *o = match self.layout {
                Layout::Scalar => self.systems[base + c].x[3 * node],
                Layout::PaperLayout => self.systems[base].x[9 * node + 3 * c],
            };
        }
        out
    }

    /// Bytes held by all systems.
    pub fn heap_bytes(&self) -> usize {
        self.systems.iter().map(BandedNewmark::heap_bytes).sum()
    }

    pub fn elements(&self) -> usize {
        self.elements
    }
}

/// Dense Cholesky baseline: each field's paper-layout system as dense
/// matrices, factored once; a step is dense products and triangular solves.
pub struct DenseBaseline {
    fields: Vec<DenseSystem>,
}

struct DenseSystem {
    mass: DMatrix<f64>,
    stiffness: DMatrix<f64>,
    gamma: f64,
    factor: Cholesky<f64, Dyn>,
    held: Vec<usize>,
    x: DVector<f64>,
    v: DVector<f64>,
    a: DVector<f64>,
    rhs: DVector<f64>,
    k: Consts,
}

impl DenseBaseline {
    /// Built from the paper-layout banded baseline's matrices and state.
    pub fn new(tube: &PaperTube) -> TubeResult<Self> {
        let banded = BandedBaseline::new(Layout::PaperLayout, tube)?;
        let mut fields = Vec::new();
        for s in banded.systems {
            let n = s.x.len();
            let mass = s.mass.to_dense();
            let stiffness = s.stiffness.to_dense();
            let k = s.k;
            let mut f = &mass * (1.0 + k.cv * s.gamma) + &stiffness * k.cx;
            for &g in &s.held {
                f.row_mut(g).fill(0.0);
                f.column_mut(g).fill(0.0);
                f[(g, g)] = 1.0;
            }
            let factor = Cholesky::new(f).ok_or(tube_spline::TubeError::NotPositiveDefinite {
                matrix: "F (dense)",
                row: 0,
                pivot: f64::NAN,
            })?;
            fields.push(DenseSystem {
                mass,
                stiffness,
                gamma: s.gamma,
                factor,
                held: s.held,
                x: DVector::from_vec(s.x),
                v: DVector::from_vec(s.v),
                a: DVector::from_vec(s.a),
                rhs: DVector::zeros(n),
                k,
            });
        }
        Ok(Self { fields })
    }

    /// One step of both fields.
    pub fn step(&mut self) {
        for s in &mut self.fields {
            let k = s.k;
            s.x.axpy(k.dt, &s.v, 1.0);
            s.x.axpy(k.pred_xa, &s.a, 1.0);
            s.v.axpy(k.pred_va, &s.a, 1.0);
            s.rhs.gemv(-1.0, &s.stiffness, &s.x, 0.0);
            s.rhs.gemv(-s.gamma, &s.mass, &s.v, 1.0);
            for &g in &s.held {
                s.rhs[g] = 0.0;
            }
            s.factor.solve_mut(&mut s.rhs);
            std::mem::swap(&mut s.a, &mut s.rhs);
            s.x.axpy(k.cx, &s.a, 1.0);
            s.v.axpy(k.cv, &s.a, 1.0);
        }
    }

    /// The displacement at `node` of `field`.
    pub fn node_value(&self, field: Field, node: usize) -> [f64; 3] {
        let s = &self.fields[if field == Field::Position { 0 } else { 1 }];
        [0, 1, 2].map(|c| s.x[9 * node + 3 * c])
    }

    /// Bytes held (matrices, factor, vectors).
    pub fn heap_bytes(&self) -> usize {
        self.fields
            .iter()
            .map(|s| 8 * (3 * s.x.len() * s.x.len() + 4 * s.x.len()))
            .sum()
    }
}

/// The core's nodal values as `[x, y, z]` of `field`.
pub fn core_node_value(tube: &PaperTube, field: Field, node: usize) -> TubeResult<[f64; 3]> {
    let v = tube.node_dofs(field, node)?.value;
    Ok([v.x, v.y, v.z])
}
