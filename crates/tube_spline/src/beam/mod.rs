//! A linear Timoshenko beam on the same oriented spline (issue 5, first
//! part: straight rest shapes).
//!
//! Energy, with `t` the rest tangent and `⊥` the transverse part:
//! `U = ½ ∫ [EA (X'·t)² + κGA |X'⊥ - Θ×t|² + EI |Θ'⊥|² + GJ (Θ'·t)²] ds`,
//! kinetic `T = ½ ∫ [ρA |Ẋ|² + ρI |Θ̇⊥|² + ρJ (Θ̇·t)²] ds`. In the rest
//! frame (`t = e_z`) the shear strains are `X_x' - Θ_y` and `X_y' + Θ_x`, so
//! the unknowns split into two identical bending pairs `(X_x, Θ_y)` and
//! `(X_y, -Θ_x)` (one coupled band of 6 DOFs per node, half-bandwidth 11,
//! factored once for both), the axial `X_z` and the torsion `Θ_z` (scalar
//! bands of half-bandwidth 5). Constant matrices: factored once, stepped by
//! Newmark like the paper's model.

mod snapshot;
pub(crate) mod system;

use crate::Field;
use crate::banded::SymBand;
use crate::basis;
use crate::element::ReferenceElement;
use crate::error::{Result, TubeError, check_finite};
use crate::geometry::RestShape;
use crate::model::{Densities, DofVector, Energies, FieldSample, NodeDofs, TubeModel};
use crate::params::{Newmark, Support, SupportKind};
use crate::spec::{Model, TubeSpec};
use nalgebra::{Matrix3, Vector3};
use system::LaneSystem;

pub use crate::spec::{Material, Section};

/// The material of a beam or rod: [`Material`], by its former name.
pub type BeamMaterial = Material;

/// Which beam theory.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BeamTheory {
    /// Shear-flexible: `X` and `Θ` independent fields, coupled by `κGA`.
    #[default]
    Timoshenko,
    /// Shear-rigid: the bending rotation is the axis' slope (`Θ⊥ = t × X'`),
    /// energy `EI ∫ |X''⊥|²` directly on the C² spline (no penalty, so no
    /// ill-conditioning as `κGA → ∞`); no rotary inertia. The clamp
    /// (`Support::fixed`) holds the value and the slope of the axis.
    EulerBernoulli,
}

/// Everything that defines a beam tube.
#[derive(Clone, Debug, PartialEq)]
pub struct BeamConfig {
    /// Rest length `L` \[m\].
    pub length: f64,
    /// Radii `a < b` \[m\].
    pub inner_radius: f64,
    /// (see `inner_radius`)
    pub outer_radius: f64,
    /// The material.
    pub material: Material,
    /// Number of elements `Nelt`.
    pub elements: usize,
    /// Straight rest shapes only in this version.
    pub rest: RestShape,
    /// `Fixed`: the clamp (Timoshenko: values of `X` and `Θ`;
    /// Euler-Bernoulli: value and slope of the axis, and the twist).
    pub supports: Vec<Support>,
    /// Time step and Newmark parameters.
    pub newmark: Newmark,
    /// Timoshenko (shear-flexible) or Euler-Bernoulli.
    pub theory: BeamTheory,
}

/// The Timoshenko beam tube (see the module docs).
#[derive(Clone, Debug)]
pub struct BeamTube {
    beam: BeamConfig,
    /// What [`TubeModel::spec`] answers (kept with `beam`).
    spec: TubeSpec,
    section: Section,
    h: f64,
    frame: Matrix3<f64>,
    /// Bending pairs: lane 0 `(X_x, Θ_y)`, lane 1 `(X_y, -Θ_x)` (rest frame);
    /// Euler-Bernoulli: lane 0 `X_x`, lane 1 `X_y` only (3 DOFs per node).
    pairs: LaneSystem<2>,
    eb: bool,
    axial: LaneSystem<1>,
    torsion: LaneSystem<1>,
    dens_scalar: Vec<f64>,
    /// The uniform densities in the loads now (global): setting one adds the
    /// difference, clearing the loads zeroes them.
    densities: Densities,
    time: f64,
    steps: u64,
    epoch: u64,
    /// What the bodies lumped into each node hold (`add_node_inertia`).
    bodies: crate::model::LumpedBodies,
}

/// Section rigidities \[N, N·m²\] and inertias per length \[kg/m, kg·m\].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Rigidities {
    pub ea: f64,
    pub kga: f64,
    pub ei: f64,
    pub gj: f64,
    pub rho_a: f64,
    pub rho_i: f64,
    pub rho_j: f64,
}

/// Validate a beam and derive its section and rigidities.
pub(crate) fn prepare(beam: &BeamConfig) -> Result<(Section, Rigidities)> {
    let m = beam.material;
    crate::params::check_geometry(beam.length, beam.inner_radius, beam.outer_radius)?;
    m.validate()?;
    beam.newmark.validate()?;
    crate::model::check_layout(beam.length, beam.elements, &beam.rest, &beam.supports)?;
    let section = Section::annulus(beam.inner_radius, beam.outer_radius, m.poisson);
    let g = m.shear_modulus();
    let r = Rigidities {
        ea: m.youngs_modulus * section.area,
        kga: section.shear_factor * g * section.area,
        ei: m.youngs_modulus * section.second_moment,
        gj: g * section.polar_moment,
        rho_a: m.density * section.area,
        rho_i: m.density * section.second_moment,
        rho_j: m.density * section.polar_moment,
    };
    for (field, v) in [("EA", r.ea), ("EI", r.ei), ("GJ", r.gj), ("rho_a", r.rho_a)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(TubeError::Overflow { field });
        }
    }
    Ok((section, r))
}

impl BeamConfig {
    /// The spec of this beam as `kind` (a [`Model`] variant).
    pub(crate) fn spec(&self, kind: fn(crate::spec::Elastic) -> Model) -> TubeSpec {
        TubeSpec::from_beam(self, kind)
    }

    /// The linear beam's kind of spec.
    fn linear_kind(&self) -> fn(crate::spec::Elastic) -> Model {
        match self.theory {
            BeamTheory::Timoshenko => Model::Timoshenko,
            BeamTheory::EulerBernoulli => Model::EulerBernoulli,
        }
    }
}

/// Rows held by the supports in the bending system (Timoshenko: 6 DOFs per
/// node, u then φ; Euler-Bernoulli: 3, u only, the slope standing for the
/// rotation) and in a scalar system (3 DOFs per node).
fn held_rows(supports: &[Support], eb: bool) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let (mut pair, mut axial, mut torsion) = (Vec::new(), Vec::new(), Vec::new());
    for s in supports {
        let ks: &[usize] = match s.kind {
            SupportKind::Fixed => &[0],
            SupportKind::PaperClamp => &[0, 1, 2],
        };
        for &k in ks {
            if s.holds.holds(Field::Position) {
                pair.push(if eb { 3 * s.node + k } else { 6 * s.node + k });
                axial.push(3 * s.node + k);
            }
            if s.holds.holds(Field::Rotation) {
                if eb {
                    // The rotation is the slope: hold it (the paper's clamp
                    // holds everything already).
                    if k == 0 {
                        pair.push(3 * s.node + 1);
                    }
                } else {
                    pair.push(6 * s.node + 3 + k);
                }
                torsion.push(3 * s.node + k);
            }
        }
    }
    pair.sort_unstable();
    pair.dedup();
    (pair, axial, torsion)
}

impl BeamTube {
    /// Build, assemble and factor (straight rest shapes; [`crate::CurvedTube::beam`] takes any).
    pub fn new(beam: BeamConfig) -> Result<Self> {
        let (section, r) = prepare(&beam)?;
        let spec = beam.spec(beam.linear_kind());
        let m = beam.material;
        let nelt = beam.elements;
        let h = spec.element_length();
        let e = ReferenceElement::new();
        let Rigidities {
            ea,
            kga,
            ei,
            gj,
            rho_a,
            rho_i,
            rho_j,
        } = r;
        // Scalar bands: (mass coefficient) h M̂ and (stiffness) Ŝ / h.
        let scalar = |mass: f64, stiff: f64| {
            let n = 3 * (nelt + 1);
            let (mut mb, mut kb) = (SymBand::zeros(n, 5), SymBand::zeros(n, 5));
            for el in 0..nelt {
                for a in 0..6 {
                    for b in 0..=a {
                        mb.add(3 * el + a, 3 * el + b, mass * h * e.mass[a][b]);
                        kb.add(3 * el + a, 3 * el + b, stiff / h * e.stiffness[a][b]);
                    }
                }
            }
            (mb, kb)
        };
        // The bending pair: 6 DOFs per node, u at 6j + k, φ at 6j + 3 + k.
        let n2 = 6 * (nelt + 1);
        let (mut mp, mut kp) = (SymBand::zeros(n2, 11), SymBand::zeros(n2, 11));
        let idx = |el: usize, f: usize, a: usize| 6 * (el + a / 3) + 3 * f + a % 3;
        for el in 0..nelt {
            for a in 0..6 {
                for b in 0..6 {
                    let (ua, ub, pa, pb) =
                        (idx(el, 0, a), idx(el, 0, b), idx(el, 1, a), idx(el, 1, b));
                    if ua >= ub {
                        mp.add(ua, ub, rho_a * h * e.mass[a][b]);
                        kp.add(ua, ub, kga / h * e.stiffness[a][b]);
                    }
                    if pa >= pb {
                        mp.add(pa, pb, rho_i * h * e.mass[a][b]);
                        kp.add(pa, pb, kga * h * e.mass[a][b] + ei / h * e.stiffness[a][b]);
                    }
                    // -κGA ∫ u_a' φ_b: row u_a, column φ_b (and its transpose).
                    let c = -kga * e.coupling[a][b];
                    if ua >= pb {
                        kp.add(ua, pb, c);
                    } else {
                        kp.add(pb, ua, c);
                    }
                }
            }
        }
        let eb = beam.theory == BeamTheory::EulerBernoulli;
        if eb {
            // u only: ρA h M̂ and EI B̂ / h³ (3 DOFs per node, half-bandwidth 5).
            let n = 3 * (nelt + 1);
            let (mut mb, mut kb) = (SymBand::zeros(n, 5), SymBand::zeros(n, 5));
            for el in 0..nelt {
                for a in 0..6 {
                    for b in 0..=a {
                        mb.add(3 * el + a, 3 * el + b, rho_a * h * e.mass[a][b]);
                        kb.add(3 * el + a, 3 * el + b, ei / h.powi(3) * e.bending[a][b]);
                    }
                }
            }
            mp = mb;
            kp = kb;
        }
        let (hp, ha, ht) = held_rows(&beam.supports, eb);
        let (alpha, beta) = (m.mass_damping, m.stiffness_damping);
        let (ma, ka) = scalar(rho_a, ea);
        let (mt, kt) = scalar(rho_j, gj);
        let dens_scalar = e.assembled_load(nelt, h);
        let frame = beam
            .rest
            .straight_frame()
            .ok_or(TubeError::UnsupportedRestShape {
                model: "BeamTube",
                use_instead: "CurvedTube::beam (Timoshenko)",
            })?
            .into_inner();
        Ok(Self {
            pairs: LaneSystem::new(mp, kp, alpha, beta, &hp, beam.newmark, "G_bending")?,
            eb,
            axial: LaneSystem::new(ma, ka, alpha, beta, &ha, beam.newmark, "F_axial")?,
            torsion: LaneSystem::new(mt, kt, alpha, beta, &ht, beam.newmark, "G_torsion")?,
            beam,
            spec,
            section,
            h,
            frame,
            dens_scalar,
            densities: Densities::default(),
            time: 0.0,
            steps: 0,
            epoch: 0,
            bodies: crate::model::LumpedBodies::default(),
        })
    }

    /// Replace the supports, keeping the state (see `TubeModel::set_supports`).
    pub fn set_supports(&mut self, supports: Vec<Support>) -> Result<()> {
        crate::model::all_or_nothing(self, "supports", |this| {
            let cfg = this.spec.clone().with_supports(supports.clone());
            cfg.validate()?;
            let (hp, ha, ht) = held_rows(&supports, this.eb);
            this.pairs.set_held(&hp, "G_bending")?;
            this.axial.set_held(&ha, "F_axial")?;
            this.torsion.set_held(&ht, "G_torsion")?;
            this.spec = cfg;
            this.beam.supports = supports;
            this.epoch += 1;
            Ok(())
        })
    }

    /// The beam's own configuration.
    pub fn beam(&self) -> &BeamConfig {
        &self.beam
    }

    /// The section constants in use.
    pub fn section(&self) -> &Section {
        &self.section
    }

    /// Lump a rigid body into node `node`: its mass `mass` \[kg\] on the
    /// node's displacement, its moments of inertia `transverse`, `axial`
    /// \[kg·m²\] on its rotation (Euler-Bernoulli: no rotational DOF carries
    /// the transverse one, which must then be 0). Adds to what is there (a
    /// negative value takes it off again, down to none); refactors once.
    /// Gravity on the body is the caller's point force. This is how a body
    /// hanging from a tube stays stable at any mass ratio: it is part of the
    /// implicit system rather than a force lagging a step behind.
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
            if this.eb && transverse != 0.0 {
                return Err(TubeError::InvalidParameter {
                    field: "transverse",
                    value: transverse,
                    reason: "an Euler-Bernoulli beam has no rotational DOF for it: must be 0",
                });
            }
            let (pair_u, pair_phi) = if this.eb {
                (3 * node, None)
            } else {
                (6 * node, Some(6 * node + 3))
            };
            let newmark = this.beam.newmark;
            this.pairs.add_body(pair_u, pair_u, mass);
            if let Some(r) = pair_phi {
                this.pairs.add_body(r, r, transverse);
            }
            this.axial.add_body(3 * node, 3 * node, mass);
            this.torsion.add_body(3 * node, 3 * node, axial);
            this.pairs.refactor(newmark, "G_bending")?;
            this.axial.refactor(newmark, "F_axial")?;
            this.torsion.refactor(newmark, "G_torsion")?;
            this.epoch += 1;
            Ok(())
        })
    }

    /// Static equilibrium under the current loads, at rest.
    pub fn solve_static(&mut self) -> Result<()> {
        crate::model::all_or_nothing(self, "loads", |this| {
            if this.beam.supports.is_empty() {
                return Err(TubeError::Unconstrained {
                    field: Field::Position,
                });
            }
            this.pairs.solve_static("K_bending")?;
            this.axial.solve_static("K_axial")?;
            this.torsion.solve_static("K_torsion")
        })
    }

    /// Value, d/ds and d²/ds² (physical) of one slot at a node, global.
    fn node_slot(&self, field: Field, slot: Slot, node: usize) -> Result<NodeDofs> {
        self.spec.check_node(node)?;
        let h = self.h;
        Ok(NodeDofs {
            value: self.read(field, slot, 3 * node),
            d1: self.read(field, slot, 3 * node + 1) / h,
            d2: self.read(field, slot, 3 * node + 2) / (h * h),
        })
    }

    /// Make the acceleration consistent with the state and current loads,
    /// which become the loads at the start of the next step (call after
    /// setting a state and its loads, e.g. to release a static state).
    pub fn recompute_acceleration(&mut self) -> Result<()> {
        crate::model::all_or_nothing(self, "loads", |this| {
            this.pairs.recompute_acceleration("M_bending")?;
            this.axial.recompute_acceleration("M_axial")?;
            this.torsion.recompute_acceleration("M_torsion")
        })
    }

    /// Local `(X, Θ)` of one scaled-DOF row `3j + k`.
    fn local_row(&self, slot: Slot, row: usize) -> (Vector3<f64>, Vector3<f64>) {
        let (node, k) = (row / 3, row % 3);
        if self.eb {
            // Scaled row k of Θ⊥ is h^k u^(k+1) = (scaled row k+1 of u) / h;
            // row 2 needs the third derivative, taken on the element that
            // starts at the node (or ends there, for the last node).
            let v = slot.of2(&self.pairs);
            let ax = slot.of1(&self.axial)[row][0];
            let tw = slot.of1(&self.torsion)[row][0];
            let slope = if k < 2 {
                let r = v[3 * node + k + 1];
                [r[0] / self.h, r[1] / self.h]
            } else {
                self.third_derivative(slot, node)
            };
            let u = v[3 * node + k];
            return (
                Vector3::new(u[0], u[1], ax),
                Vector3::new(-slope[1], slope[0], tw),
            );
        }
        let pick = |sys: &LaneSystem<2>| -> ([f64; 2], [f64; 2]) {
            let v = slot.of2(sys);
            (v[6 * node + k], v[6 * node + 3 + k])
        };
        let (u, p) = pick(&self.pairs);
        let ax = slot.of1(&self.axial)[row][0];
        let tw = slot.of1(&self.torsion)[row][0];
        (Vector3::new(u[0], u[1], ax), Vector3::new(-p[1], p[0], tw))
    }

    /// The third derivative of u at a node times h² (row 2 of Θ⊥ in scaled units).
    fn third_derivative(&self, slot: Slot, node: usize) -> [f64; 2] {
        let v = slot.of2(&self.pairs);
        let (e, xi) = if node < self.beam.elements {
            (node, 0.0)
        } else {
            (node - 1, 1.0)
        };
        let d3 = basis::third_derivatives(xi);
        let mut out = [0.0; 2];
        for (k, w) in d3.iter().enumerate() {
            let r = v[3 * e + k];
            out[0] += w * r[0] / self.h;
            out[1] += w * r[1] / self.h;
        }
        out
    }

    fn read(&self, field: Field, slot: Slot, row: usize) -> Vector3<f64> {
        let (x, t) = self.local_row(slot, row);
        self.frame * if field == Field::Position { x } else { t }
    }

    /// Add `value` (global) times `w` to the load rows `3e + k` of `field`.
    fn add_load(&mut self, field: Field, row: usize, value: Vector3<f64>) {
        let v = self.frame.transpose() * value;
        let (node, k) = (row / 3, row % 3);
        let urow = if self.eb { row } else { 6 * node + k };
        match field {
            Field::Position => {
                self.pairs.load[urow][0] += v.x;
                self.pairs.load[urow][1] += v.y;
                self.axial.load[row][0] += v.z;
            }
            Field::Rotation if self.eb => {
                // Only the twist here; transverse torques act on the slope
                // (see `add_slope_load`).
                self.torsion.load[row][0] += v.z;
            }
            Field::Rotation => {
                // Work τ·Θ = τ_y Θ_y + τ_x Θ_x with lane 1's φ = -Θ_x.
                self.pairs.load[6 * node + 3 + k][0] += v.y;
                self.pairs.load[6 * node + 3 + k][1] -= v.x;
                self.torsion.load[row][0] += v.z;
            }
        }
    }

    /// Euler-Bernoulli: a transverse torque `τ` (global) already times the
    /// weight of row `row`'s basis slope: work `τ_y u_x' - τ_x u_y'`.
    fn add_slope_load(&mut self, row: usize, value: Vector3<f64>) {
        let v = self.frame.transpose() * value;
        self.pairs.load[row][0] += v.y;
        self.pairs.load[row][1] -= v.x;
    }

    fn before_load_change(&mut self) {
        self.pairs.before_load_change();
        self.axial.before_load_change();
        self.torsion.before_load_change();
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
        self.before_load_change();
        for (k, w) in basis::values(xi).iter().enumerate() {
            if *w != 0.0 {
                self.add_load(field, 3 * e + k, value * *w);
            }
        }
        if self.eb && field == Field::Rotation {
            let h = self.h;
            for (k, w) in basis::first_derivatives(xi).iter().enumerate() {
                if *w != 0.0 {
                    self.add_slope_load(3 * e + k, value * (*w / h));
                }
            }
        }
        Ok(())
    }

    fn density_load(&mut self, field: Field, q: Vector3<f64>, name: &'static str) -> Result<()> {
        check_finite(name, q.as_slice())?;
        self.before_load_change();
        for row in 0..self.dens_scalar.len() {
            let w = self.dens_scalar[row];
            self.add_load(field, row, q * w);
        }
        if self.eb && field == Field::Rotation {
            // The integral of φ_a' is φ_a(L) - φ_a(0): only the end values' rows.
            let last = 3 * self.beam.elements;
            self.add_slope_load(last, q);
            self.add_slope_load(0, -q);
        }
        Ok(())
    }

    /// Set the uniform density of `field` to `q` (replacing the previous one).
    fn set_density(&mut self, field: Field, q: Vector3<f64>, name: &'static str) -> Result<()> {
        crate::limits::check_magnitude(name, q.as_slice(), crate::limits::LOAD)?;
        let change = self.densities.replace(field, q);
        self.density_load(field, change, name)
    }
}

#[derive(Clone, Copy)]
enum Slot {
    X,
    V,
}

impl Slot {
    fn of2(self, s: &LaneSystem<2>) -> &[[f64; 2]] {
        match self {
            Slot::X => &s.x,
            Slot::V => &s.v,
        }
    }
    fn of1(self, s: &LaneSystem<1>) -> &[[f64; 1]] {
        match self {
            Slot::X => &s.x,
            Slot::V => &s.v,
        }
    }
}

impl TubeModel for BeamTube {
    fn snapshot(&self) -> Result<crate::snapshot::TubeSnapshot> {
        self.snapshot_model()
    }

    fn correct_state(&mut self, dx: &DofVector, dv: &DofVector) -> Result<()> {
        let n = self.beam.elements;
        dx.check_state(n, "correction")?;
        dv.check_state(n, "correction")?;
        let ((px, ax, tx), (pv, av, tv)) = (self.split(dx), self.split(dv));
        self.pairs.add_free(&px, &pv);
        self.axial.add_free(&ax, &av);
        self.torsion.add_free(&tx, &tv);
        if self.pairs.trapezoidal() {
            Ok(())
        } else {
            BeamTube::recompute_acceleration(self)
        }
    }

    fn set_supports(&mut self, supports: Vec<Support>) -> Result<()> {
        BeamTube::set_supports(self, supports)
    }

    fn add_node_inertia(
        &mut self,
        node: usize,
        mass: f64,
        transverse: f64,
        axial: f64,
    ) -> Result<()> {
        BeamTube::add_node_inertia(self, node, mass, transverse, axial)
    }

    fn solve_static(&mut self) -> Result<()> {
        BeamTube::solve_static(self)
    }

    fn recompute_acceleration(&mut self) -> Result<()> {
        BeamTube::recompute_acceleration(self)
    }

    fn total_energy(&self) -> f64 {
        self.pairs.total_energy() + self.axial.total_energy() + self.torsion.total_energy()
    }

    fn load_work(&self) -> f64 {
        self.pairs.load_work() + self.axial.load_work() + self.torsion.load_work()
    }

    fn is_driven(&self) -> bool {
        self.pairs.driven() || self.axial.driven() || self.torsion.driven()
    }

    fn set_state(&mut self, x: &DofVector, v: &DofVector) -> Result<()> {
        crate::model::all_or_nothing(self, "state", |this| {
            let n = this.beam.elements;
            x.check_state(n, "state")?;
            v.check_state(n, "velocity")?;
            let (p, a, t) = this.split(x);
            this.pairs.x = p;
            this.axial.x = a;
            this.torsion.x = t;
            let (p, a, t) = this.split(v);
            this.pairs.v = p;
            this.axial.v = a;
            this.torsion.v = t;
            this.steps = 0;
            this.time = 0.0;
            BeamTube::recompute_acceleration(this)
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
        // All three systems or none: each is solved first, and its new state
        // written only when every one of them is finite.
        let finite =
            self.pairs.prepare_step() & self.axial.prepare_step() & self.torsion.prepare_step();
        if !finite {
            self.pairs.abandon_step();
            self.axial.abandon_step();
            self.torsion.abandon_step();
            return Err(TubeError::Diverged {
                step: self.steps + 1,
            });
        }
        self.pairs.commit_step();
        self.axial.commit_step();
        self.torsion.commit_step();
        self.steps += 1;
        self.time += self.beam.newmark.dt;
        Ok(())
    }

    fn clear_loads(&mut self) {
        self.before_load_change();
        self.densities = Densities::default();
        self.pairs.load.iter_mut().for_each(|r| *r = [0.0; 2]);
        self.axial.load.iter_mut().for_each(|r| *r = [0.0; 1]);
        self.torsion.load.iter_mut().for_each(|r| *r = [0.0; 1]);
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
        let local = |v: Vector3<f64>| self.frame.transpose() * v;
        let vals = [
            local(dofs.value),
            local(dofs.d1) * h,
            local(dofs.d2) * (h * h),
        ];
        for (k, v) in vals.iter().enumerate() {
            let (pr, sr) = match field {
                Field::Position if self.eb => (3 * node + k, 3 * node + k),
                Field::Position => (6 * node + k, 3 * node + k),
                // The rotation is the slope: its row k is u's row k + 1 (times h).
                Field::Rotation if self.eb => (3 * node + k + 1, 3 * node + k),
                Field::Rotation => (6 * node + 3 + k, 3 * node + k),
            };
            if self.eb && field == Field::Rotation && k == 2 {
                continue; // would be the third derivative: not a DOF
            }
            let v = &if self.eb && field == Field::Rotation {
                *v * h
            } else {
                *v
            };
            let (pair_val, scalar_val) = match field {
                Field::Position => ([v.x, v.y], v.z),
                Field::Rotation => ([v.y, -v.x], v.z),
            };
            if let Some(hd) = self.pairs.held.iter_mut().find(|hd| hd.0 == pr) {
                hd.1 = pair_val;
            }
            let sys = if field == Field::Position {
                &mut self.axial
            } else {
                &mut self.torsion
            };
            if let Some(hd) = sys.held.iter_mut().find(|hd| hd.0 == sr) {
                hd.1 = [scalar_val];
            }
        }
        Ok(())
    }

    fn node_dofs(&self, field: Field, node: usize) -> Result<NodeDofs> {
        self.node_slot(field, Slot::X, node)
    }

    fn node_velocity(&self, field: Field, node: usize) -> Result<NodeDofs> {
        self.node_slot(field, Slot::V, node)
    }

    fn field_at(&self, field: Field, s: f64) -> Result<FieldSample> {
        let (e, xi) = self.spec.locate(s)?;
        let b = basis::evaluate(xi);
        let mut out = FieldSample::default();
        if self.eb && field == Field::Rotation {
            // Θ⊥ = t × X' from the axis' own derivatives, the twist from its field.
            let h = self.h;
            let (mut th, mut dth, mut vel) = (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
            for k in 0..6 {
                let row = 3 * e + k;
                let (u, uv) = (self.pairs.x[row], self.pairs.v[row]);
                let (tw, twv) = (self.torsion.x[row][0], self.torsion.v[row][0]);
                th += Vector3::new(-u[1] * b.d1[k] / h, u[0] * b.d1[k] / h, tw * b.value[k]);
                dth += Vector3::new(
                    -u[1] * b.d2[k] / (h * h),
                    u[0] * b.d2[k] / (h * h),
                    tw * b.d1[k] / h,
                );
                vel += Vector3::new(-uv[1] * b.d1[k] / h, uv[0] * b.d1[k] / h, twv * b.value[k]);
            }
            return Ok(FieldSample {
                value: self.frame * th,
                d1: self.frame * dth,
                velocity: self.frame * vel,
            });
        }
        for k in 0..6 {
            let row = 3 * e + k;
            let x = self.read(field, Slot::X, row);
            out.value += x * b.value[k];
            out.d1 += x * (b.d1[k] / self.h);
            out.velocity += self.read(field, Slot::V, row) * b.value[k];
        }
        Ok(out)
    }

    fn energies(&self) -> Energies {
        // The bending pair carries both fields; split its kinetic energy by
        // the u and φ rows, its elastic energy stays with position (shear
        // couples them: the split is by convention).
        let (kp, ep) = self.pairs.energies();
        let (ka, ea) = self.axial.energies();
        let (kt, et) = self.torsion.energies();
        if self.eb {
            // No rotary inertia: bending is all translation.
            return Energies {
                kinetic_position: kp + ka,
                kinetic_rotation: kt,
                elastic_position: ep + ea,
                elastic_rotation: et,
            };
        }
        let n = self.pairs.v.len();
        let mut t = vec![[0.0; 2]; n];
        let mut phi_only = self.pairs.v.clone();
        for (i, r) in phi_only.iter_mut().enumerate() {
            if i % 6 < 3 {
                *r = [0.0; 2];
            }
        }
        self.pairs.mass.mul_lanes(&phi_only, &mut t);
        let k_phi: f64 = 0.5
            * phi_only
                .iter()
                .zip(&t)
                .map(|(a, b)| a[0] * b[0] + a[1] * b[1])
                .sum::<f64>();
        Energies {
            kinetic_position: kp - k_phi + ka,
            kinetic_rotation: k_phi + kt,
            elastic_position: ep + ea,
            elastic_rotation: et,
        }
    }

    fn residual(&self, out: &mut DofVector) {
        let (rp, ra, rt) = (
            self.pairs.residual(),
            self.axial.residual(),
            self.torsion.residual(),
        );
        *out = DofVector::zeros(self.beam.elements);
        for row in 0..3 * (self.beam.elements + 1) {
            let (node, k) = (row / 3, row % 3);
            let (ur, pr) = self.pair_rows(node, k);
            let (u, p) = (rp[ur], pr.map_or([0.0; 2], |i| rp[i]));
            let x = self.frame * Vector3::new(u[0], u[1], ra[row][0]);
            let t = self.frame * Vector3::new(-p[1], p[0], rt[row][0]);
            out.position[row] = [x.x, x.y, x.z];
            out.rotation[row] = [t.x, t.y, t.z];
        }
    }

    /// The held rows of [`TubeModel::residual`] only, allocation-free.
    fn node_load_on_support(&self, node: usize) -> Result<(Vector3<f64>, Vector3<f64>)> {
        self.spec.check_node(node)?;
        let row = 3 * node;
        let (ur, pr) = self.pair_rows(node, 0);
        let u = self.pairs.residual_row(ur);
        let p = pr.map_or([0.0; 2], |i| self.pairs.residual_row(i));
        let x = self.frame * Vector3::new(u[0], u[1], self.axial.residual_row(row)[0]);
        let t = self.frame * Vector3::new(-p[1], p[0], self.torsion.residual_row(row)[0]);
        Ok((x, t))
    }

    fn apply_tangent(&self, v: &DofVector, out: &mut DofVector) -> Result<()> {
        v.check(self.spec.elements, "apply_tangent.v")?;
        let (mut p, mut a, mut t) = self.split(v);
        let (mut op, mut oa, mut ot) = (p.clone(), a.clone(), t.clone());
        self.pairs.tangent.mul_lanes(&p, &mut op);
        self.axial.tangent.mul_lanes(&a, &mut oa);
        self.torsion.tangent.mul_lanes(&t, &mut ot);
        std::mem::swap(&mut p, &mut op);
        std::mem::swap(&mut a, &mut oa);
        std::mem::swap(&mut t, &mut ot);
        crate::model::finite_result(
            "apply_tangent.v",
            &[p.as_flattened(), a.as_flattened(), t.as_flattened()],
        )?;
        self.join(&p, &a, &t, out);
        Ok(())
    }

    fn solve_tangent(&self, b: &mut DofVector) -> Result<()> {
        b.check(self.spec.elements, "solve_tangent.b")?;
        let (mut p, mut a, mut t) = self.split(b);
        self.pairs.factor.solve_lanes(&mut p);
        self.axial.factor.solve_lanes(&mut a);
        self.torsion.factor.solve_lanes(&mut t);
        crate::model::finite_result(
            "solve_tangent.b",
            &[p.as_flattened(), a.as_flattened(), t.as_flattened()],
        )?;
        self.join(&p, &a, &t, b);
        Ok(())
    }

    fn factorisation_epoch(&self) -> u64 {
        self.epoch
    }

    fn set_newmark(&mut self, newmark: Newmark) -> Result<()> {
        crate::model::all_or_nothing(self, "dt", |this| {
            newmark.validate()?;
            this.pairs.refactor(newmark, "G_bending")?;
            this.axial.refactor(newmark, "F_axial")?;
            this.torsion.refactor(newmark, "G_torsion")?;
            this.beam.newmark = newmark;
            this.spec.integrator = newmark;
            this.epoch += 1;
            Ok(())
        })
    }

    fn reset(&mut self) -> Result<()> {
        crate::model::all_or_nothing(self, "loads", |this| {
            for sys in [&mut this.axial, &mut this.torsion] {
                for v in [&mut sys.x, &mut sys.v, &mut sys.a] {
                    v.iter_mut().for_each(|r| *r = [0.0; 1]);
                }
                sys.held.iter_mut().for_each(|h| h.1 = [0.0; 1]);
            }
            for v in [&mut this.pairs.x, &mut this.pairs.v, &mut this.pairs.a] {
                v.iter_mut().for_each(|r| *r = [0.0; 2]);
            }
            this.pairs.held.iter_mut().for_each(|h| h.1 = [0.0; 2]);
            this.time = 0.0;
            this.steps = 0;
            this.recompute_acceleration()
        })
    }
}

/// Block vectors of the beam: bending pairs, axial, torsion.
type BeamVectors = (Vec<[f64; 2]>, Vec<[f64; 1]>, Vec<[f64; 1]>);

impl BeamTube {
    /// Rows of node `node`'s DOF `k` in the bending system: `u`, and `φ`
    /// (Timoshenko only: Euler-Bernoulli's rotation is not a DOF).
    fn pair_rows(&self, node: usize, k: usize) -> (usize, Option<usize>) {
        if self.eb {
            (3 * node + k, None)
        } else {
            (6 * node + k, Some(6 * node + 3 + k))
        }
    }

    /// Global `DofVector` → block vectors. Euler-Bernoulli ignores the
    /// transverse rotation rows (the slope carries them).
    fn split(&self, v: &DofVector) -> BeamVectors {
        let n = 3 * (self.beam.elements + 1);
        let (mut p, mut a, mut t) = (
            vec![[0.0; 2]; self.pairs.x.len()],
            vec![[0.0; 1]; n],
            vec![[0.0; 1]; n],
        );
        for row in 0..n {
            let (node, k) = (row / 3, row % 3);
            let x = self.frame.transpose() * Vector3::from(v.position[row]);
            let r = self.frame.transpose() * Vector3::from(v.rotation[row]);
            let (ur, pr) = self.pair_rows(node, k);
            p[ur] = [x.x, x.y];
            if let Some(pr) = pr {
                p[pr] = [r.y, -r.x];
            }
            a[row] = [x.z];
            t[row] = [r.z];
        }
        (p, a, t)
    }

    fn join(&self, p: &[[f64; 2]], a: &[[f64; 1]], t: &[[f64; 1]], out: &mut DofVector) {
        let n = 3 * (self.beam.elements + 1);
        *out = DofVector::zeros(self.beam.elements);
        for row in 0..n {
            let (node, k) = (row / 3, row % 3);
            let (ur, pr) = self.pair_rows(node, k);
            let (u, ph) = (p[ur], pr.map_or([0.0; 2], |i| p[i]));
            let x = self.frame * Vector3::new(u[0], u[1], a[row][0]);
            let r = self.frame * Vector3::new(-ph[1], ph[0], t[row][0]);
            out.position[row] = [x.x, x.y, x.z];
            out.rotation[row] = [r.x, r.y, r.z];
        }
    }
}

#[cfg(test)]
mod tests;
