//! Tubes on any rest shape (arcs, helices, fitted curves): all six fields in
//! one band.
//!
//! Along a curved rest shape the rest tangent `t(s)` turns, so the
//! section's stiffness and inertia, isotropic about `t` but different along
//! it, no longer act on fixed Cartesian components: the straight models'
//! split into independent scalar (or paired) systems is gone. With the
//! displacement `X(s)` and the rotation vector `Θ(s)` both in global
//! coordinates, the strains of the linearised Simo-Reissner rod about the
//! rest shape are
//!
//! `γ = X' - Θ × t` (stretch and shear) and `κ = Θ'` (bending and twist),
//!
//! and `U = ½ ∫ (γᵀ D_γ γ + κᵀ D_κ κ) ds` with `D_γ = κGA (I - t tᵀ) + EA t tᵀ`,
//! `D_κ = EI (I - t tᵀ) + GJ t tᵀ`; the rest frame's own orientation about
//! `t` drops out (the annulus is isotropic). Kinetic energy
//! `T = ½ ∫ (ρA |Ẋ|² + Θ̇ᵀ (ρI (I - t tᵀ) + ρJ t tᵀ) Θ̇) ds`, the rotational
//! inertia following the rest tangent (model.md's decision on axial inertia).
//! The paper's model is the same form with `D_γ = k̂ I`, `D_κ = ℓ̂ I`, no
//! `Θ × t` term and its `J = diag(1,1,2)` along `t`.
//!
//! Unknowns per node: the scaled DOFs `(f, h f', h² f'')` of `(X, Θ)`, 18 rows
//! ordered `18 j + 6 k + c` (`c` = X x, y, z, Θ x, y, z), so one element's
//! 36 DOFs span a half-bandwidth of 35. The matrices are integrated with
//! 8-point Gauss-Legendre per element (the coefficients vary with `t(s)`),
//! still constant in time: factored once, stepped by Newmark like the
//! straight models. A step costs about `4 · 18 (Nelt+1) · 35` flops, some 6×
//! the straight beam's: straight rest shapes keep [`crate::PaperTube`] and
//! [`crate::beam::BeamTube`].

use crate::Field;
use crate::banded::SymBand;
use crate::basis;
use crate::beam::system::LaneSystem;
use crate::beam::{BeamConfig, BeamTheory, prepare};
use crate::element::ReferenceElement;
use crate::error::{Result, TubeError};
use crate::model::{Densities, DofVector, Energies, FieldSample, NodeDofs, TubeConfig, TubeModel};
use crate::params::{Newmark, Support, SupportKind};
use crate::quadrature::gauss_legendre;
use crate::spec::TubeSpec;
use nalgebra::{Matrix3, SMatrix, Vector3};

mod snapshot;

/// Gauss-Legendre points per element for the varying coefficients.
const QUADRATURE_POINTS: usize = 8;

/// Rows per node: 3 derivative orders × 6 components.
const NODE_ROWS: usize = 18;

/// Which energy the tube has.
#[derive(Clone, Debug, PartialEq)]
pub enum CurvedModel {
    /// The paper's (`k̂`, `ℓ̂`, `μ̂`, `m̂`), position and rotation uncoupled.
    Paper,
    /// The linear Timoshenko beam of this material.
    Beam(Box<BeamConfig>),
}

/// Coefficients of the section, per unit length.
#[derive(Clone, Copy, Debug)]
struct Coefficients {
    /// `D_γ`: transverse (κGA or k̂) and along t (EA or k̂) \[N\].
    shear: f64,
    axial: f64,
    /// `D_κ`: transverse (EI or ℓ̂) and along t (GJ or ℓ̂) \[N·m²\].
    bend: f64,
    twist: f64,
    /// Whether the strain has the `-Θ × t` term (beam) or not (paper).
    coupled: bool,
    /// Inertia per length: translation \[kg/m\], rotation transverse and axial \[kg·m\].
    lin: f64,
    rot: f64,
    rot_axial: f64,
}

/// A tube on any rest shape (see the module docs).
#[derive(Clone, Debug)]
pub struct CurvedTube {
    spec: TubeSpec,
    model: CurvedModel,
    coefficients: Coefficients,
    h: f64,
    system: LaneSystem<1>,
    /// `∫ H_a ds` per scalar row `3 j + k`.
    dens: Vec<f64>,
    densities: Densities,
    time: f64,
    steps: u64,
    epoch: u64,
    /// What the bodies lumped into each node hold (`add_node_inertia`).
    bodies: crate::model::LumpedBodies,
}

fn row(node: usize, k: usize, c: usize) -> usize {
    NODE_ROWS * node + 6 * k + c
}

/// Rows the supports hold: `Fixed` the values, `PaperClamp` all three orders.
fn held_rows(supports: &[Support]) -> Vec<usize> {
    let mut out = Vec::new();
    for s in supports {
        let orders = match s.kind {
            SupportKind::Fixed => 1,
            SupportKind::PaperClamp => 3,
        };
        for k in 0..orders {
            for (field, off) in [(Field::Position, 0), (Field::Rotation, 3)] {
                if s.holds.holds(field) {
                    out.extend((0..3).map(|i| row(s.node, k, off + i)));
                }
            }
        }
    }
    out.sort_unstable();
    out
}

impl CurvedTube {
    /// The paper's model on `config.rest` (any shape).
    pub fn paper(config: TubeConfig) -> Result<Self> {
        config.validate()?;
        let p = config.params;
        let spec = TubeSpec::from(config);
        let (lin, rot) = (p.density * p.area(), p.density * p.second_moment());
        let c = Coefficients {
            shear: p.stiffness,
            axial: p.stiffness,
            bend: p.twist_stiffness,
            twist: p.twist_stiffness,
            coupled: false,
            lin,
            rot,
            rot_axial: 2.0 * rot,
        };
        let alpha = p.damping / p.density;
        Self::build(spec, CurvedModel::Paper, c, alpha, 0.0)
    }

    /// The linear Timoshenko beam on `beam.rest` (any shape). The
    /// Euler-Bernoulli option takes straight rest shapes only
    /// ([`crate::beam::BeamTube`]).
    pub fn beam(beam: BeamConfig) -> Result<Self> {
        if beam.theory == BeamTheory::EulerBernoulli {
            return Err(TubeError::UnsupportedRestShape {
                model: "the Euler-Bernoulli beam",
                use_instead: "BeamTheory::Timoshenko",
            });
        }
        let (_, r) = prepare(&beam)?;
        let spec = beam.spec(crate::spec::Model::Timoshenko);
        let c = Coefficients {
            shear: r.kga,
            axial: r.ea,
            bend: r.ei,
            twist: r.gj,
            coupled: true,
            lin: r.rho_a,
            rot: r.rho_i,
            rot_axial: r.rho_j,
        };
        let (alpha, beta) = (beam.material.mass_damping, beam.material.stiffness_damping);
        Self::build(spec, CurvedModel::Beam(Box::new(beam)), c, alpha, beta)
    }

    fn build(
        config: TubeSpec,
        model: CurvedModel,
        c: Coefficients,
        alpha: f64,
        beta: f64,
    ) -> Result<Self> {
        let nelt = config.elements;
        let h = config.element_length();
        let n = NODE_ROWS * (nelt + 1);
        let (mut mass, mut stiff) = (SymBand::zeros(n, 35), SymBand::zeros(n, 35));
        let gl = gauss_legendre(QUADRATURE_POINTS);
        // Strain (6 × 36) and value (6 × 36) operators at one point.
        type Op = SMatrix<f64, 6, 36>;
        for el in 0..nelt {
            let mut ke = SMatrix::<f64, 36, 36>::zeros();
            let mut me = SMatrix::<f64, 36, 36>::zeros();
            for &(xi, w) in &gl {
                let s = (el as f64 + xi) * h;
                let t = config.rest.tangent(s);
                let b = basis::evaluate(xi);
                let tt = t * t.transpose();
                let perp = Matrix3::identity() - tt;
                let mut d = SMatrix::<f64, 6, 6>::zeros();
                d.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&(perp * c.shear + tt * c.axial));
                d.fixed_view_mut::<3, 3>(3, 3)
                    .copy_from(&(perp * c.bend + tt * c.twist));
                let mut inertia = SMatrix::<f64, 6, 6>::zeros();
                inertia
                    .fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&(Matrix3::identity() * c.lin));
                inertia
                    .fixed_view_mut::<3, 3>(3, 3)
                    .copy_from(&(perp * c.rot + tt * c.rot_axial));
                let (mut strain, mut value) = (Op::zeros(), Op::zeros());
                // -Θ × t = t × Θ = [t]× Θ.
                let tx = Matrix3::new(0.0, -t.z, t.y, t.z, 0.0, -t.x, -t.y, t.x, 0.0);
                for a in 0..6 {
                    let (hv, hd) = (b.value[a], b.d1[a] / h);
                    for comp in 0..6 {
                        let col = 6 * a + comp;
                        value[(comp, col)] = hv;
                        // γ rows 0..3, κ rows 3..6.
                        if comp < 3 {
                            strain[(comp, col)] = hd;
                        } else {
                            strain[(comp, col)] = hd;
                            if c.coupled {
                                for i in 0..3 {
                                    strain[(i, col)] += tx[(i, comp - 3)] * hv;
                                }
                            }
                        }
                    }
                }
                ke += strain.transpose() * d * strain * (w * h);
                me += value.transpose() * inertia * value * (w * h);
            }
            // Local column 6a + comp is global row 18 el + 6a + comp (a = node·3 + k).
            let base = NODE_ROWS * el;
            for i in 0..36 {
                for j in 0..=i {
                    stiff.add(base + i, base + j, ke[(i, j)]);
                    mass.add(base + i, base + j, me[(i, j)]);
                }
            }
        }
        let held = held_rows(&config.supports);
        let system = LaneSystem::new(
            mass,
            stiff,
            alpha,
            beta,
            &held,
            config.integrator,
            "F_curved",
        )?;
        let e = ReferenceElement::new();
        let dens = e.assembled_load(nelt, h);
        Ok(Self {
            spec: config,
            model,
            coefficients: c,
            h,
            system,
            dens,
            densities: Densities::default(),
            time: 0.0,
            steps: 0,
            epoch: 0,
            bodies: crate::model::LumpedBodies::default(),
        })
    }

    /// Which energy the tube has.
    pub fn model(&self) -> &CurvedModel {
        &self.model
    }

    /// Translational inertia per length \[kg/m\] (gravity acts on it).
    pub fn mass_per_length(&self) -> f64 {
        self.coefficients.lin
    }

    /// Static equilibrium under the current loads, at rest.
    /// Replace the supports, keeping the state (see `TubeModel::set_supports`).
    pub fn set_supports(&mut self, supports: Vec<Support>) -> Result<()> {
        crate::model::all_or_nothing(self, "supports", |this| {
            let cfg = this.spec.clone().with_supports(supports.clone());
            cfg.validate()?;
            this.system.set_held(&held_rows(&supports), "F_curved")?;
            this.spec = cfg;
            this.epoch += 1;
            Ok(())
        })
    }

    /// Lump a rigid body into node `node`: its mass `mass` \[kg\] on the
    /// node's position, its moments of inertia about axes across the rest
    /// tangent (`transverse`) and along it (`axial`) \[kg·m²\] on its
    /// rotation (the tensor `transverse (I - t tᵀ) + axial t tᵀ` with the
    /// rest tangent `t` at the node). Adds to what is there; refactors once.
    /// Like the tube's own mass, the body takes the mass-proportional
    /// damping. Gravity on the body is the caller's point force.
    pub fn add_node_inertia(
        &mut self,
        node: usize,
        mass: f64,
        transverse: f64,
        axial: f64,
    ) -> Result<()> {
        crate::model::all_or_nothing(self, "mass", |this| {
            this.spec.check_node(node)?;
            // Checked against what the node's bodies hold, not the tube's own mass.
            let bodies = this.bodies.after(node, [mass, transverse, axial])?;
            this.bodies.set(node, bodies);
            this.bodies.record(node, [mass, transverse, axial]);
            let s = (node as f64 * this.h).min(this.spec.length());
            let t = this.spec.rest.tangent(s);
            let tensor =
                Matrix3::identity() * transverse + t * t.transpose() * (axial - transverse);
            for i in 0..3 {
                this.system.add_body(row(node, 0, i), row(node, 0, i), mass);
                for j in 0..3 {
                    let (a, b) = (row(node, 0, 3 + i), row(node, 0, 3 + j));
                    if a <= b {
                        this.system.add_body(a, b, tensor[(i, j)]);
                    }
                }
            }
            this.system.refactor(this.spec.integrator, "F_curved")?;
            this.epoch += 1;
            Ok(())
        })
    }

    /// Static equilibrium `K X = S` under the current loads and supports.
    pub fn solve_static(&mut self) -> Result<()> {
        crate::model::all_or_nothing(self, "loads", |this| {
            if this.spec.supports.is_empty() {
                return Err(TubeError::Unconstrained {
                    field: Field::Position,
                });
            }
            this.system.solve_static("K_curved")
        })
    }

    /// Make the acceleration consistent with the state and current loads.
    pub fn recompute_acceleration(&mut self) -> Result<()> {
        crate::model::all_or_nothing(self, "loads", |this| {
            this.system.recompute_acceleration("M_curved")
        })
    }

    fn offset(field: Field) -> usize {
        match field {
            Field::Position => 0,
            Field::Rotation => 3,
        }
    }

    /// The 3-vector of `field` in scalar row `3 j + k` of a state vector.
    fn get(v: &[[f64; 1]], field: Field, scalar_row: usize) -> Vector3<f64> {
        let r = row(scalar_row / 3, scalar_row % 3, Self::offset(field));
        Vector3::new(v[r][0], v[r + 1][0], v[r + 2][0])
    }

    fn add_to_load(&mut self, field: Field, scalar_row: usize, value: Vector3<f64>) {
        let r = row(scalar_row / 3, scalar_row % 3, Self::offset(field));
        for i in 0..3 {
            self.system.load[r + i][0] += value[i];
        }
    }

    fn point_load(
        &mut self,
        field: Field,
        s: f64,
        value: Vector3<f64>,
        name: &'static str,
    ) -> Result<()> {
        crate::limits::check_magnitude(name, value.as_slice(), crate::limits::LOAD)?;
        let (e, xi) = self.spec.locate(s)?;
        self.system.before_load_change();
        for (k, w) in basis::values(xi).iter().enumerate() {
            if *w != 0.0 {
                self.add_to_load(field, 3 * e + k, value * *w);
            }
        }
        Ok(())
    }

    fn set_density(&mut self, field: Field, q: Vector3<f64>, name: &'static str) -> Result<()> {
        crate::limits::check_magnitude(name, q.as_slice(), crate::limits::LOAD)?;
        let change = self.densities.replace(field, q);
        self.system.before_load_change();
        for r in 0..self.dens.len() {
            let w = self.dens[r];
            self.add_to_load(field, r, change * w);
        }
        Ok(())
    }

    fn node_slot(&self, v: &[[f64; 1]], field: Field, node: usize) -> Result<NodeDofs> {
        self.spec.check_node(node)?;
        let h = self.h;
        Ok(NodeDofs {
            value: Self::get(v, field, 3 * node),
            d1: Self::get(v, field, 3 * node + 1) / h,
            d2: Self::get(v, field, 3 * node + 2) / (h * h),
        })
    }

    fn to_lanes(&self, v: &DofVector) -> Vec<[f64; 1]> {
        let mut out = vec![[0.0; 1]; self.system.x.len()];
        for (sr, (p, t)) in v.position.iter().zip(&v.rotation).enumerate() {
            let r = row(sr / 3, sr % 3, 0);
            for i in 0..3 {
                out[r + i] = [p[i]];
                out[r + 3 + i] = [t[i]];
            }
        }
        out
    }

    fn write_lanes(&self, v: &[[f64; 1]], out: &mut DofVector) {
        *out = DofVector::zeros(self.spec.elements);
        for sr in 0..out.position.len() {
            let (p, t) = (
                Self::get(v, Field::Position, sr),
                Self::get(v, Field::Rotation, sr),
            );
            out.position[sr] = [p.x, p.y, p.z];
            out.rotation[sr] = [t.x, t.y, t.z];
        }
    }

    /// `½ vᵀ A v` over the rows of one field only (`A` mass or stiffness).
    fn field_quadratic(a: &SymBand, v: &[[f64; 1]], field: Field) -> f64 {
        let off = Self::offset(field);
        let only: Vec<[f64; 1]> = v
            .iter()
            .enumerate()
            .map(|(i, r)| if (i % 6) / 3 == off / 3 { *r } else { [0.0] })
            .collect();
        let mut t = vec![[0.0; 1]; v.len()];
        a.mul_lanes(&only, &mut t);
        0.5 * only.iter().zip(&t).map(|(a, b)| a[0] * b[0]).sum::<f64>()
    }
}

impl TubeModel for CurvedTube {
    fn snapshot(&self) -> Result<crate::snapshot::TubeSnapshot> {
        self.snapshot_model()
    }

    fn correct_state(&mut self, dx: &DofVector, dv: &DofVector) -> Result<()> {
        let n = self.spec.elements;
        dx.check_state(n, "correction")?;
        dv.check_state(n, "correction")?;
        let (x, v) = (self.to_lanes(dx), self.to_lanes(dv));
        self.system.add_free(&x, &v);
        if self.system.trapezoidal() {
            Ok(())
        } else {
            CurvedTube::recompute_acceleration(self)
        }
    }

    fn set_supports(&mut self, supports: Vec<Support>) -> Result<()> {
        CurvedTube::set_supports(self, supports)
    }

    fn add_node_inertia(
        &mut self,
        node: usize,
        mass: f64,
        transverse: f64,
        axial: f64,
    ) -> Result<()> {
        CurvedTube::add_node_inertia(self, node, mass, transverse, axial)
    }

    fn solve_static(&mut self) -> Result<()> {
        CurvedTube::solve_static(self)
    }

    fn recompute_acceleration(&mut self) -> Result<()> {
        CurvedTube::recompute_acceleration(self)
    }

    fn total_energy(&self) -> f64 {
        self.system.total_energy()
    }

    fn load_work(&self) -> f64 {
        self.system.load_work()
    }

    fn is_driven(&self) -> bool {
        self.system.driven()
    }

    fn set_state(&mut self, x: &DofVector, v: &DofVector) -> Result<()> {
        crate::model::all_or_nothing(self, "state", |this| {
            let n = this.spec.elements;
            x.check_state(n, "state")?;
            v.check_state(n, "velocity")?;
            this.system.x = this.to_lanes(x);
            this.system.v = this.to_lanes(v);
            this.steps = 0;
            this.time = 0.0;
            CurvedTube::recompute_acceleration(this)
        })
    }

    fn spec(&self) -> &TubeSpec {
        &self.spec
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn set_clock(&mut self, time: f64, steps: u64) -> Result<()> {
        crate::error::check_finite("time", &[time])?;
        self.time = time;
        self.steps = steps;
        Ok(())
    }

    fn steps(&self) -> u64 {
        self.steps
    }

    fn step(&mut self) -> Result<()> {
        if !self.system.step() {
            return Err(TubeError::Diverged {
                step: self.steps + 1,
            });
        }
        self.steps += 1;
        self.time += self.spec.integrator.dt;
        Ok(())
    }

    fn clear_loads(&mut self) {
        self.system.before_load_change();
        self.densities = Densities::default();
        self.system.load.iter_mut().for_each(|r| *r = [0.0]);
    }

    fn add_point_force(&mut self, s: f64, f: Vector3<f64>) -> Result<()> {
        self.point_load(Field::Position, s, f, "force")
    }

    fn add_point_torque(&mut self, s: f64, torque: Vector3<f64>) -> Result<()> {
        self.point_load(Field::Rotation, s, torque, "torque")
    }

    fn set_force_density(&mut self, q: Vector3<f64>) -> Result<()> {
        self.set_density(Field::Position, q, "force_density")
    }

    fn set_torque_density(&mut self, q: Vector3<f64>) -> Result<()> {
        self.set_density(Field::Rotation, q, "torque_density")
    }

    fn prescribe(&mut self, node: usize, field: Field, dofs: NodeDofs) -> Result<()> {
        self.spec.check_prescription(node, field, &dofs)?;
        let h = self.h;
        let vals = [dofs.value, dofs.d1 * h, dofs.d2 * (h * h)];
        for (k, v) in vals.iter().enumerate() {
            let r = row(node, k, Self::offset(field));
            for i in 0..3 {
                if let Some(hd) = self.system.held.iter_mut().find(|hd| hd.0 == r + i) {
                    hd.1 = [v[i]];
                }
            }
        }
        Ok(())
    }

    fn node_dofs(&self, field: Field, node: usize) -> Result<NodeDofs> {
        self.node_slot(&self.system.x, field, node)
    }

    fn node_velocity(&self, field: Field, node: usize) -> Result<NodeDofs> {
        self.node_slot(&self.system.v, field, node)
    }

    fn field_at(&self, field: Field, s: f64) -> Result<FieldSample> {
        let (e, xi) = self.spec.locate(s)?;
        let b = basis::evaluate(xi);
        let mut out = FieldSample::default();
        for a in 0..6 {
            let sr = 3 * e + a;
            let x = Self::get(&self.system.x, field, sr);
            out.value += x * b.value[a];
            out.d1 += x * (b.d1[a] / self.h);
            out.velocity += Self::get(&self.system.v, field, sr) * b.value[a];
        }
        Ok(out)
    }

    fn energies(&self) -> Energies {
        let (kinetic, elastic) = self.system.energies();
        let kp = Self::field_quadratic(&self.system.mass, &self.system.v, Field::Position);
        // The mass has no X-Θ coupling; the stiffness does (shear), so the
        // elastic split is by convention: X's own rows to position.
        let ep = Self::field_quadratic(&self.system.stiffness, &self.system.x, Field::Position);
        Energies {
            kinetic_position: kp,
            kinetic_rotation: kinetic - kp,
            elastic_position: ep,
            elastic_rotation: elastic - ep,
        }
    }

    fn residual(&self, out: &mut DofVector) {
        let r = self.system.residual();
        self.write_lanes(&r, out);
    }

    fn apply_tangent(&self, v: &DofVector, out: &mut DofVector) -> Result<()> {
        v.check(self.spec().elements, "apply_tangent.v")?;
        let x = self.to_lanes(v);
        let mut y = x.clone();
        self.system.tangent.mul_lanes(&x, &mut y);
        crate::model::finite_result("apply_tangent.v", &[y.as_flattened()])?;
        self.write_lanes(&y, out);
        Ok(())
    }

    fn solve_tangent(&self, b: &mut DofVector) -> Result<()> {
        b.check(self.spec().elements, "solve_tangent.b")?;
        let mut x = self.to_lanes(b);
        self.system.factor.solve_lanes(&mut x);
        crate::model::finite_result("solve_tangent.b", &[x.as_flattened()])?;
        self.write_lanes(&x, b);
        Ok(())
    }

    fn factorisation_epoch(&self) -> u64 {
        self.epoch
    }

    fn set_newmark(&mut self, newmark: Newmark) -> Result<()> {
        crate::model::all_or_nothing(self, "dt", |this| {
            newmark.validate()?;
            this.system.refactor(newmark, "F_curved")?;
            this.spec.integrator = newmark;
            if let CurvedModel::Beam(b) = &mut this.model {
                b.newmark = newmark;
            }
            this.epoch += 1;
            Ok(())
        })
    }

    fn reset(&mut self) -> Result<()> {
        crate::model::all_or_nothing(self, "loads", |this| {
            for v in [&mut this.system.x, &mut this.system.v, &mut this.system.a] {
                v.iter_mut().for_each(|r| *r = [0.0]);
            }
            this.system.held.iter_mut().for_each(|h| h.1 = [0.0]);
            this.time = 0.0;
            this.steps = 0;
            this.recompute_acceleration()
        })
    }
}

#[cfg(test)]
mod tests;
