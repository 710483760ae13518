//! The paper's model: position and rotation fields on quintic Hermite
//! splines, each a linear string-like system `μ̂ Ã Ẍ + m̂ Ã Ẋ + K X = S`
//! stepped by Newmark with its matrix factored once.
//!
//! [`PaperTube`] implements [`TubeModel`]. Internally the six scalar systems
//! of a straight tube are two blocks of four SIMD lanes (see `block`),
//! stepped by the fused kernel of `kernel`.

mod block;
mod kernel;
mod lanes;
mod snapshot;
mod stencil;

use crate::Field;
use crate::basis;
use crate::element::ReferenceElement;
use crate::error::{Result, TubeError, check_finite};
use crate::geometry::{FrameSample, rodrigues};
use crate::model::{DofVector, Energies, FieldSample, NodeDofs, TubeConfig, TubeModel};
use crate::params::{Newmark, Support, SupportKind, TubeParams};
use crate::spec::TubeSpec;
use block::{Block, Coefficients, StepConstants, Unit};
use nalgebra::{Matrix3, Vector3};
use stencil::NodeStencil;

pub use kernel::Kernel;

/// The paper's oriented-spline tube (see the module docs).
#[derive(Clone, Debug)]
pub struct PaperTube {
    config: TubeConfig,
    /// `config` as a [`TubeSpec`] (what [`TubeModel::spec`] answers).
    spec: TubeSpec,
    h: f64,
    unit: Unit,
    /// Assembled `∫φ ds` (unit density), per scalar row.
    dens: Vec<f64>,
    /// Rest frame `R0` (columns: local axes in global coordinates).
    frame: Matrix3<f64>,
    consts: StepConstants,
    /// Lanes: global x, y, z, unused.
    pos: Block<4>,
    /// Lanes: rest-frame x, z (axial: twice the inertia), y, unused: the
    /// factors repeat with period two, so they are stored as pairs.
    rot: Block<4>,
    time: f64,
    steps: u64,
    epoch: u64,
    kernel: Kernel,
    stepped_last: usize,
}

fn held_rows(supports: &[Support], field: Field) -> Vec<usize> {
    let mut rows = Vec::new();
    for s in supports {
        if s.holds.holds(field) {
            match s.kind {
                SupportKind::Fixed => rows.push(3 * s.node),
                SupportKind::PaperClamp => {
                    rows.extend([3 * s.node, 3 * s.node + 1, 3 * s.node + 2])
                }
            }
        }
    }
    rows.sort_unstable();
    rows
}

/// Per-lane coefficients of the position and rotation blocks. The unused
/// fourth lane copies a used one (its state stays zero; its matrix must be SPD).
fn coefficients(p: &TubeParams) -> ([Coefficients; 4], [Coefficients; 4]) {
    let (area, inertia) = (p.area(), p.second_moment());
    let pos = Coefficients {
        mass: p.density * area,
        damping: p.damping * area,
        stiffness: p.stiffness,
    };
    let rot = |j: f64| Coefficients {
        mass: p.density * inertia * j,
        damping: p.damping * inertia * j,
        stiffness: p.twist_stiffness,
    };
    ([pos; 4], [rot(1.0), rot(2.0), rot(1.0), rot(2.0)])
}

/// A rest-frame rotation vector as the rotation block's lanes `[x, z, y, 0]`.
fn rot_lanes(v: Vector3<f64>) -> [f64; 4] {
    [v.x, v.z, v.y, 0.0]
}

/// The inverse of [`rot_lanes`].
fn from_rot_lanes(r: &[f64; 4]) -> Vector3<f64> {
    Vector3::new(r[0], r[2], r[1])
}

impl PaperTube {
    /// Build, assemble and factor. All of the set-up cost is here.
    pub fn new(config: TubeConfig) -> Result<Self> {
        config.validate()?;
        let nelt = config.elements;
        let h = config.element_length();
        let element = ReferenceElement::new();
        let unit = Unit {
            mass: NodeStencil::from_element(&element.mass, h),
            stiffness: NodeStencil::from_element(&element.stiffness, 1.0 / h),
        };
        let dens = element.assembled_load(nelt, h);
        let consts = StepConstants::new(&config.newmark);
        let (cp, cr) = coefficients(&config.params);
        let hp = held_rows(&config.supports, Field::Position);
        let hr = held_rows(&config.supports, Field::Rotation);
        let frame = config
            .rest
            .straight_frame()
            .ok_or(TubeError::UnsupportedRestShape {
                model: "PaperTube",
                use_instead: "CurvedTube::paper",
            })?
            .into_inner();
        Ok(Self {
            pos: Block::new("F", nelt, &hp, cp, &unit, &consts)?,
            rot: Block::new("G", nelt, &hr, cr, &unit, &consts)?,
            spec: config.clone().into(),
            config,
            h,
            unit,
            dens,
            frame,
            consts,
            time: 0.0,
            steps: 0,
            epoch: 0,
            kernel: Kernel::best_available(),
            stepped_last: 0,
        })
    }

    /// The paper's configuration (its coefficients in `params`).
    pub fn config(&self) -> &TubeConfig {
        &self.config
    }

    /// Change material or geometry (not the length: that changes the mesh;
    /// build a new tube). Refactors once.
    pub fn set_params(&mut self, params: TubeParams) -> Result<()> {
        crate::model::all_or_nothing(self, "params", |this| {
            params.validate()?;
            if params.length != this.config.params.length {
                return Err(TubeError::InvalidParameter {
                    field: "length",
                    value: params.length,
                    reason: "cannot change on a built tube (it changes the mesh)",
                });
            }
            this.config.params = params;
            this.spec.model = crate::spec::Model::Paper(params);
            this.refactor()
        })
    }

    /// Change `dt` or the Newmark parameters. Refactors once.
    pub fn set_newmark(&mut self, newmark: Newmark) -> Result<()> {
        crate::model::all_or_nothing(self, "dt", |this| {
            newmark.validate()?;
            this.config.newmark = newmark;
            this.spec.integrator = newmark;
            this.consts = StepConstants::new(&newmark);
            this.refactor()?;
            // The acceleration form needs the acceleration the velocity form did not keep.
            let accel_kept = this.pos.accel_valid && this.rot.accel_valid;
            if !this.consts.trapezoidal && !accel_kept {
                this.recompute_acceleration()?;
            }
            Ok(())
        })
    }

    /// Replace the supports, keeping the state: a row held before keeps its
    /// target, a newly held one holds where it is. Refactors once.
    pub fn set_supports(&mut self, supports: Vec<Support>) -> Result<()> {
        crate::model::all_or_nothing(self, "supports", |this| {
            this.config = this.config.with_supports(supports)?;
            this.spec.supports.clone_from(&this.config.supports);
            let nelt = this.config.elements;
            let consts = this.consts;
            let hp = held_rows(&this.config.supports, Field::Position);
            let hr = held_rows(&this.config.supports, Field::Rotation);
            let (cp, cr) = coefficients(&this.config.params);
            let unit = this.unit;
            // Keep the state and loads; rebuild held rows, factors and couplings.
            let keep = |b: &mut Block<4>| {
                (
                    std::mem::take(&mut b.x),
                    std::mem::take(&mut b.v),
                    std::mem::take(&mut b.a),
                    std::mem::take(&mut b.load),
                    b.density,
                )
            };
            let targets =
                |b: &Block<4>| b.held.iter().map(|h| (h.row, h.target)).collect::<Vec<_>>();
            let (pt, rt) = (targets(&this.pos), targets(&this.rot));
            let (pk, rk) = (keep(&mut this.pos), keep(&mut this.rot));
            let lumped = (
                std::mem::take(&mut this.pos.lumped),
                std::mem::take(&mut this.rot.lumped),
            );
            this.pos = Block::new("F", nelt, &hp, cp, &unit, &consts)?;
            this.rot = Block::new("G", nelt, &hr, cr, &unit, &consts)?;
            if !lumped.0.is_empty() || !lumped.1.is_empty() {
                (this.pos.lumped, this.rot.lumped) = lumped;
                this.pos.refactor(nelt, cp, &consts)?;
                this.rot.refactor(nelt, cr, &consts)?;
            }
            (
                this.pos.x,
                this.pos.v,
                this.pos.a,
                this.pos.load,
                this.pos.density,
            ) = pk;
            (
                this.rot.x,
                this.rot.v,
                this.rot.a,
                this.rot.load,
                this.rot.density,
            ) = rk;
            for (b, old) in [(&mut this.pos, pt), (&mut this.rot, rt)] {
                for h in b.held.iter_mut() {
                    h.target = old
                        .iter()
                        .find(|(r, _)| *r == h.row)
                        .map_or(b.x[h.row], |(_, t)| *t);
                }
            }
            this.epoch += 1;
            this.recompute_active();
            Ok(())
        })
    }

    fn refactor(&mut self) -> Result<()> {
        let nelt = self.config.elements;
        let (cp, cr) = coefficients(&self.config.params);
        self.pos.refactor(nelt, cp, &self.consts)?;
        self.rot.refactor(nelt, cr, &self.consts)?;
        self.epoch += 1;
        Ok(())
    }

    /// Lump a rigid body into node `node`: its mass `mass` \[kg\] on the
    /// node's position (all three directions), its moments of inertia
    /// `transverse`, `axial` \[kg·m²\] about axes across and along the rest
    /// tangent on its rotation. Adds to what is there (a negative value
    /// takes it off again, down to none); refactors once. Gravity on the body
    /// is the caller's point force. The position block keeps one
    /// factorisation for its three lanes (the mass is the same in each) and
    /// the rotation block its two (the transverse and the axial lanes).
    pub fn add_node_inertia(
        &mut self,
        node: usize,
        mass: f64,
        transverse: f64,
        axial: f64,
    ) -> Result<()> {
        crate::model::all_or_nothing(self, "mass", |this| {
            this.config.check_node(node)?;
            let row = 3 * node;
            let at = |b: &Block<4>| {
                b.lumped
                    .iter()
                    .find(|(r, _)| *r == row)
                    .map_or([0.0; 4], |(_, m)| *m)
            };
            let (p, r) = (at(&this.pos), at(&this.rot));
            let after = [p[0] + mass, r[0] + transverse, r[1] + axial];
            crate::error::check_node_inertia([mass, transverse, axial], after)?;
            let set = |b: &mut Block<4>, m: [f64; 4]| {
                b.lumped.retain(|(r, _)| *r != row);
                if m.iter().any(|&x| x != 0.0) {
                    b.lumped.push((row, m));
                }
            };
            set(&mut this.pos, [after[0]; 4]);
            set(&mut this.rot, [after[1], after[2], after[1], after[2]]);
            this.refactor()
        })
    }

    /// Element length `h` \[m\].
    pub fn element_length(&self) -> f64 {
        self.h
    }

    /// Number of blocks the last step actually computed (0 to 2: position,
    /// rotation): a block whose state, loads and targets were all zero was skipped.
    pub fn blocks_stepped(&self) -> usize {
        self.stepped_last
    }

    /// Forward error of the set-up's test solves with the current
    /// factorisations (`max |y - x|` for `F y = F x`, `x ~ 1`): about
    /// `κ(F) ε`. Construction fails with [`TubeError::IllConditioned`] above
    /// 1e-6; below it, this says how many digits a step keeps.
    pub fn solve_accuracy(&self) -> f64 {
        self.pos.forward_error.max(self.rot.forward_error)
    }

    /// Fill `out` with `out.len()` cross-sections equally spaced from `s = 0`
    /// to `s = L` (one sample gives `s = 0`), like
    /// [`TubeModel::sample_frames`] but reading the state directly: one basis
    /// evaluation and twelve row reads per sample, no allocation.
    pub fn sample_into(&self, out: &mut [FrameSample]) {
        let m = out.len();
        let l = self.config.params.length;
        for (i, sample) in out.iter_mut().enumerate() {
            let s = if m > 1 {
                l * i as f64 / (m - 1) as f64
            } else {
                0.0
            };
            let (e, xi) = self.locate(s);
            let phi = basis::values(xi);
            let (mut x, mut t) = (Vector3::zeros(), Vector3::zeros());
            for (k, w) in phi.iter().enumerate() {
                let row = 3 * e + k;
                let (p, r) = (&self.pos.x[row], &self.rot.x[row]);
                x += Vector3::new(p[0], p[1], p[2]) * *w;
                t += from_rot_lanes(r) * *w;
            }
            *sample = FrameSample {
                s,
                position: self.config.rest.position(s) + x,
                frame: rodrigues(self.frame * t) * self.config.rest.frame(s),
            };
        }
    }

    /// Element and local coordinate of an arc length already known to be in `[0, L]`.
    fn locate(&self, s: f64) -> (usize, f64) {
        let nelt = self.config.elements;
        let e = ((s / self.h) as usize).min(nelt - 1);
        (e, ((s - e as f64 * self.h) / self.h).clamp(0.0, 1.0))
    }

    /// Largest nodal speeds: `(|Ẋ| \[m/s\], |Θ̇| \[rad/s\])` over the nodes'
    /// value DOFs. Allocation-free, one read of the velocity rows: cheap
    /// enough to decide every step whether a tube may sleep.
    pub fn max_speeds(&self) -> (f64, f64) {
        let max = |b: &Block<4>| {
            b.v.iter()
                .step_by(3)
                .map(|r| r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
                .fold(0.0, f64::max)
                .sqrt()
        };
        (max(&self.pos), max(&self.rot))
    }

    /// Whether every node's value DOFs move slower than `linear` \[m/s\]
    /// and turn slower than `angular` \[rad/s\]: stops at the first faster
    /// node, so a moving tube's sleep test reads a few rows, not all.
    pub fn is_slower_than(&self, linear: f64, angular: f64) -> bool {
        let below = |b: &Block<4>, limit: f64| {
            let l2 = limit * limit;
            // `<` is false for NaN: a NaN speed is not still.
            b.v.iter()
                .step_by(3)
                .all(|r| r[0] * r[0] + r[1] * r[1] + r[2] * r[2] < l2)
        };
        linear > 0.0 && angular > 0.0 && below(&self.pos, linear) && below(&self.rot, angular)
    }

    /// Put the tube back at rest in its rest shape: state, prescribed targets
    /// and time zero, acceleration consistent with the current loads (kept,
    /// as are the factorisations).
    pub fn reset(&mut self) -> Result<()> {
        crate::model::all_or_nothing(self, "loads", |this| {
            for b in [&mut this.pos, &mut this.rot] {
                for v in [&mut b.x, &mut b.v, &mut b.a] {
                    v.iter_mut().for_each(|r| *r = [0.0; 4]);
                }
                b.held.iter_mut().for_each(|h| h.target = [0.0; 4]);
            }
            this.time = 0.0;
            this.steps = 0;
            this.recompute_acceleration()
        })
    }

    /// The step kernel in use (the fastest available by default).
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Choose the step kernel (e.g. `Portable` for bit-identical results
    /// across CPUs, or to compare builds).
    pub fn set_kernel(&mut self, kernel: Kernel) -> Result<()> {
        if !kernel.is_available() {
            return Err(TubeError::KernelUnavailable {
                kernel: format!("{kernel:?}"),
            });
        }
        self.kernel = kernel;
        Ok(())
    }

    /// Bytes of heap memory the tube holds.
    pub fn heap_bytes(&self) -> usize {
        self.pos.heap_bytes()
            + self.rot.heap_bytes()
            + self.dens.capacity() * 8
            + self.config.supports.capacity() * std::mem::size_of::<Support>()
    }

    /// Static equilibrium under the current loads (held DOFs at their
    /// targets), zero velocity, consistent acceleration. Both fields.
    pub fn solve_static(&mut self) -> Result<()> {
        crate::model::all_or_nothing(self, "loads", |this| {
            let nelt = this.config.elements;
            this.pos.solve_static(nelt, &this.dens, Field::Position)?;
            this.rot.solve_static(nelt, &this.dens, Field::Rotation)?;
            this.recompute_acceleration()
        })
    }

    /// Make the acceleration consistent with the current state and loads:
    /// `μ̂ Ã A = S - m̂ Ã V - K X` (free rows; held rows get `A = 0`).
    pub fn recompute_acceleration(&mut self) -> Result<()> {
        crate::model::all_or_nothing(self, "loads", |this| {
            this.pos.recompute_acceleration(&this.dens)?;
            this.rot.recompute_acceleration(&this.dens)?;
            this.recompute_active();
            Ok(())
        })
    }

    /// Set the state of `field` by Hermite interpolation: `displacement(s)`
    /// and `velocity(s)` give value, d/ds and d²/ds² at each node; the
    /// acceleration is made consistent with it and the current loads
    /// ([`PaperTube::recompute_acceleration`]). Time and step count restart at 0.
    pub fn interpolate_state(
        &mut self,
        field: Field,
        displacement: impl Fn(f64) -> NodeDofs,
        velocity: impl Fn(f64) -> NodeDofs,
    ) -> Result<()> {
        crate::model::all_or_nothing(self, "state", |this| {
            let h = this.h;
            for j in 0..=this.config.elements {
                let s = j as f64 * h;
                let d = displacement(s);
                let v = velocity(s);
                for (k, (dv, vv)) in [
                    (d.value, v.value),
                    (d.d1 * h, v.d1 * h),
                    (d.d2 * h * h, v.d2 * h * h),
                ]
                .into_iter()
                .enumerate()
                {
                    crate::limits::check_magnitude("state", dv.as_slice(), crate::limits::STATE)?;
                    crate::limits::check_magnitude(
                        "velocity",
                        vv.as_slice(),
                        crate::limits::STATE,
                    )?;
                    let row = 3 * j + k;
                    this.write_row(field, Slot::X, row, dv);
                    this.write_row(field, Slot::V, row, vv);
                }
            }
            this.steps = 0;
            this.time = 0.0;
            this.recompute_acceleration()
        })
    }

    /// Set the simulated time \[s\] (e.g. to resume a scenario).
    pub fn set_time(&mut self, t: f64) -> Result<()> {
        check_finite("time", &[t])?;
        self.time = t;
        Ok(())
    }

    fn recompute_active(&mut self) {
        self.pos.recompute_active();
        self.rot.recompute_active();
    }

    fn check_s(&self, s: f64) -> Result<(usize, f64)> {
        self.config.locate(s)
    }

    fn check_node(&self, node: usize) -> Result<()> {
        if node > self.config.elements {
            Err(TubeError::NodeOutOfRange {
                node,
                last: self.config.elements,
            })
        } else {
            Ok(())
        }
    }

    /// Global vector → the lanes of a field's blocks (rotation in the rest frame).
    fn to_local(&self, field: Field, v: Vector3<f64>) -> Vector3<f64> {
        match field {
            Field::Position => v,
            Field::Rotation => self.frame.transpose() * v,
        }
    }

    fn to_global(&self, field: Field, v: Vector3<f64>) -> Vector3<f64> {
        match field {
            Field::Position => v,
            Field::Rotation => self.frame * v,
        }
    }

    fn read_row(&self, field: Field, slot: Slot, row: usize) -> Vector3<f64> {
        let local = match field {
            Field::Position => {
                let r = slot.of(&self.pos)[row];
                Vector3::new(r[0], r[1], r[2])
            }
            Field::Rotation => from_rot_lanes(&slot.of(&self.rot)[row]),
        };
        self.to_global(field, local)
    }

    fn write_row(&mut self, field: Field, slot: Slot, row: usize, value: Vector3<f64>) {
        let v = self.to_local(field, value);
        match field {
            Field::Position => slot.of_mut(&mut self.pos)[row] = [v.x, v.y, v.z, 0.0],
            Field::Rotation => slot.of_mut(&mut self.rot)[row] = rot_lanes(v),
        }
    }

    fn add_load_rows(&mut self, field: Field, s: f64, value: Vector3<f64>) -> Result<()> {
        crate::limits::check_magnitude(
            match field {
                Field::Position => "force",
                Field::Rotation => "torque",
            },
            value.as_slice(),
            crate::limits::LOAD,
        )?;
        let (e, xi) = self.check_s(s)?;
        let phi = basis::values(xi);
        match field {
            Field::Position => self.pos.before_load_change(),
            Field::Rotation => self.rot.before_load_change(),
        }
        for (k, w) in phi.iter().enumerate() {
            if *w != 0.0 {
                let row = 3 * e + k;
                let add = self.read_row(field, Slot::Load, row) + value * *w;
                self.write_row(field, Slot::Load, row, add);
            }
        }
        if value != Vector3::zeros() {
            self.mark_active(field);
        }
        Ok(())
    }

    fn mark_active(&mut self, field: Field) {
        match field {
            Field::Position => self.pos.active = true,
            Field::Rotation => self.rot.active = true,
        }
    }

    fn set_density(&mut self, field: Field, q: Vector3<f64>) -> Result<()> {
        crate::limits::check_magnitude(
            match field {
                Field::Position => "force_density",
                Field::Rotation => "torque_density",
            },
            q.as_slice(),
            crate::limits::LOAD,
        )?;
        let v = self.to_local(field, q);
        match field {
            Field::Position => self.pos.before_load_change(),
            Field::Rotation => self.rot.before_load_change(),
        }
        match field {
            Field::Position => {
                self.pos.density = [v.x, v.y, v.z, 0.0];
                if q != Vector3::zeros() {
                    self.pos.active = true;
                }
            }
            Field::Rotation => {
                self.rot.density = rot_lanes(v);
                if q != Vector3::zeros() {
                    self.rot.active = true;
                }
            }
        }
        Ok(())
    }

    /// Gravity `g` \[m/s²\] as the force density `μ̂ π (b² - a²) g`.
    pub fn set_gravity(&mut self, g: Vector3<f64>) -> Result<()> {
        let q = g * self.config.params.mass_per_length();
        check_finite("gravity", g.as_slice())?;
        crate::limits::check_magnitude("gravity", q.as_slice(), crate::limits::LOAD)?;
        self.set_density(Field::Position, q)
    }

    fn node_slot(&self, field: Field, slot: Slot, node: usize) -> Result<NodeDofs> {
        self.check_node(node)?;
        let h = self.h;
        Ok(NodeDofs {
            value: self.read_row(field, slot, 3 * node),
            d1: self.read_row(field, slot, 3 * node + 1) / h,
            d2: self.read_row(field, slot, 3 * node + 2) / (h * h),
        })
    }

    /// The whole state as `(X, V, A)`, scaled DOFs in global coordinates
    /// (the layout of [`DofVector`]): for checkpoints, baselines, coupling.
    pub fn state(&self) -> (DofVector, DofVector, DofVector) {
        let n = self.config.elements;
        let mut out = [
            DofVector::zeros(n),
            DofVector::zeros(n),
            DofVector::zeros(n),
        ];
        lanes_to_global(&self.frame, &self.pos.x, &self.rot.x, &mut out[0]);
        lanes_to_global(&self.frame, &self.pos.v, &self.rot.v, &mut out[1]);
        // Both blocks are SPD by construction, so the mass solve cannot fail here.
        if let (Ok(pa), Ok(ra)) = (
            self.pos.acceleration(&self.dens),
            self.rot.acceleration(&self.dens),
        ) {
            lanes_to_global(&self.frame, &pa, &ra, &mut out[2]);
        }
        let [x, v, a] = out;
        (x, v, a)
    }

    /// Acceleration DOFs of `field` at `node`.
    pub fn node_acceleration(&self, field: Field, node: usize) -> Result<NodeDofs> {
        self.check_node(node)?;
        let (pa, ra) = (
            self.pos.acceleration(&self.dens)?,
            self.rot.acceleration(&self.dens)?,
        );
        let row = |k: usize| {
            let r = 3 * node + k;
            match field {
                Field::Position => Vector3::new(pa[r][0], pa[r][1], pa[r][2]),
                Field::Rotation => self.frame * from_rot_lanes(&ra[r]),
            }
        };
        let h = self.h;
        Ok(NodeDofs {
            value: row(0),
            d1: row(1) / h,
            d2: row(2) / (h * h),
        })
    }

    fn support_at(&self, node: usize) -> Option<&Support> {
        self.config.supports.iter().find(|s| s.node == node)
    }

    fn has_layout(&self, v: &DofVector) -> bool {
        let n = 3 * (self.config.elements + 1);
        v.position.len() == n && v.rotation.len() == n
    }
}

/// Which per-row array of a block.
#[derive(Clone, Copy)]
enum Slot {
    X,
    V,
    Load,
}

impl Slot {
    fn of<const W: usize>(self, b: &Block<W>) -> &[[f64; W]] {
        match self {
            Slot::X => &b.x,
            Slot::V => &b.v,
            Slot::Load => &b.load,
        }
    }
    fn of_mut<const W: usize>(self, b: &mut Block<W>) -> &mut [[f64; W]] {
        match self {
            Slot::X => &mut b.x,
            Slot::V => &mut b.v,
            Slot::Load => &mut b.load,
        }
    }
}

/// Block vectors (position; rotation in the rest frame) → a global `DofVector`.
fn lanes_to_global(frame: &Matrix3<f64>, p: &[[f64; 4]], r: &[[f64; 4]], out: &mut DofVector) {
    for (o, v) in out.position.iter_mut().zip(p) {
        *o = [v[0], v[1], v[2]];
    }
    for (o, v) in out.rotation.iter_mut().zip(r) {
        let g = frame * from_rot_lanes(v);
        *o = [g.x, g.y, g.z];
    }
}

/// A global `DofVector` → block vectors.
fn global_to_lanes(frame: &Matrix3<f64>, v: &DofVector) -> (Vec<[f64; 4]>, Vec<[f64; 4]>) {
    let p = v.position.iter().map(|r| [r[0], r[1], r[2], 0.0]).collect();
    let r = v
        .rotation
        .iter()
        .map(|r| rot_lanes(frame.transpose() * Vector3::new(r[0], r[1], r[2])))
        .collect();
    (p, r)
}

impl TubeModel for PaperTube {
    fn snapshot(&self) -> Result<crate::snapshot::TubeSnapshot> {
        self.snapshot_model()
    }

    fn correct_state(&mut self, dx: &DofVector, dv: &DofVector) -> Result<()> {
        let n = self.config.elements;
        dx.check_state(n, "correction")?;
        dv.check_state(n, "correction")?;
        for (slot, d) in [(Slot::X, dx), (Slot::V, dv)] {
            for field in [Field::Position, Field::Rotation] {
                for (row, r) in d.field(field).iter().enumerate() {
                    let r = Vector3::from(*r);
                    let held = match field {
                        Field::Position => self.pos.is_held(row),
                        Field::Rotation => self.rot.is_held(row),
                    };
                    if r == Vector3::zeros() || held {
                        continue;
                    }
                    let now = self.read_row(field, slot, row);
                    self.write_row(field, slot, row, now + r);
                }
            }
        }
        if self.consts.trapezoidal {
            // The increment form steps from X and V alone.
            self.pos.accel_valid = false;
            self.rot.accel_valid = false;
            self.recompute_active();
            Ok(())
        } else {
            PaperTube::recompute_acceleration(self)
        }
    }

    fn set_supports(&mut self, supports: Vec<Support>) -> Result<()> {
        PaperTube::set_supports(self, supports)
    }

    fn add_node_inertia(
        &mut self,
        node: usize,
        mass: f64,
        transverse: f64,
        axial: f64,
    ) -> Result<()> {
        PaperTube::add_node_inertia(self, node, mass, transverse, axial)
    }

    fn solve_static(&mut self) -> Result<()> {
        PaperTube::solve_static(self)
    }

    fn recompute_acceleration(&mut self) -> Result<()> {
        PaperTube::recompute_acceleration(self)
    }

    fn total_energy(&self) -> f64 {
        self.pos.total_energy() + self.rot.total_energy()
    }

    fn load_work(&self) -> f64 {
        self.pos.load_work(&self.dens) + self.rot.load_work(&self.dens)
    }

    fn is_driven(&self) -> bool {
        self.pos.driven() || self.rot.driven()
    }

    fn set_state(&mut self, x: &DofVector, v: &DofVector) -> Result<()> {
        crate::model::all_or_nothing(self, "state", |this| {
            let n = this.config.elements;
            x.check_state(n, "state")?;
            v.check_state(n, "velocity")?;
            for (slot, d) in [(Slot::X, x), (Slot::V, v)] {
                for field in [Field::Position, Field::Rotation] {
                    for (row, r) in d.field(field).iter().enumerate() {
                        this.write_row(field, slot, row, Vector3::from(*r));
                    }
                }
            }
            this.steps = 0;
            this.time = 0.0;
            PaperTube::recompute_acceleration(this)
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
        // Both blocks or neither: each is solved first, and its new state
        // written only when both are finite.
        let (pos, rot) = (self.pos.active, self.rot.active);
        let mut prepared = [false; 2];
        let mut finite = true;
        for (i, (active, b)) in [(pos, &mut self.pos), (rot, &mut self.rot)]
            .into_iter()
            .enumerate()
        {
            if active && finite {
                prepared[i] = true;
                finite = kernel::prepare_block(b, &self.consts, &self.dens, self.kernel);
            }
        }
        let blocks = [(prepared[0], &mut self.pos), (prepared[1], &mut self.rot)];
        if !finite {
            for (b, block) in blocks {
                if b {
                    kernel::abandon_block(block, &self.consts);
                }
            }
            return Err(TubeError::Diverged {
                step: self.steps + 1,
            });
        }
        for (b, block) in blocks {
            if b {
                kernel::commit_block(block, &self.consts, &self.dens, self.kernel);
            }
        }
        self.stepped_last = usize::from(pos) + usize::from(rot);
        self.steps += 1;
        self.time += self.consts.dt;
        Ok(())
    }

    fn clear_loads(&mut self) {
        self.pos.before_load_change();
        self.rot.before_load_change();
        self.pos.load.iter_mut().for_each(|r| *r = [0.0; 4]);
        self.rot.load.iter_mut().for_each(|r| *r = [0.0; 4]);
        self.pos.density = [0.0; 4];
        self.rot.density = [0.0; 4];
    }

    fn add_point_force(&mut self, s: f64, f: Vector3<f64>) -> Result<()> {
        self.add_load_rows(Field::Position, s, f)
    }

    fn add_point_torque(&mut self, s: f64, torque: Vector3<f64>) -> Result<()> {
        self.add_load_rows(Field::Rotation, s, torque)
    }

    fn set_force_density(&mut self, q: Vector3<f64>) -> Result<()> {
        self.set_density(Field::Position, q)
    }

    fn set_torque_density(&mut self, q: Vector3<f64>) -> Result<()> {
        self.set_density(Field::Rotation, q)
    }

    fn prescribe(&mut self, node: usize, field: Field, dofs: NodeDofs) -> Result<()> {
        self.check_node(node)?;
        for v in [dofs.value, dofs.d1 * self.h, dofs.d2 * (self.h * self.h)] {
            crate::limits::check_magnitude("prescribed", v.as_slice(), crate::limits::STATE)?;
        }
        let support = *self
            .support_at(node)
            .filter(|s| s.holds.holds(field))
            .ok_or(TubeError::NodeNotHeld { node, field })?;
        let h = self.h;
        // (row, value) of each held DOF: the value, and for PaperClamp the
        // scaled derivatives too. A fixed array: prescribing is per step.
        let mut rows = [
            (3 * node, dofs.value),
            (usize::MAX, dofs.d1),
            (usize::MAX, dofs.d2),
        ];
        match support.kind {
            SupportKind::Fixed => {
                if dofs.d1 != Vector3::zeros() || dofs.d2 != Vector3::zeros() {
                    return Err(TubeError::DofNotHeld { node, field });
                }
            }
            SupportKind::PaperClamp => {
                rows[1] = (3 * node + 1, dofs.d1 * h);
                rows[2] = (3 * node + 2, dofs.d2 * (h * h));
            }
        }
        for (row, value) in rows.into_iter().filter(|r| r.0 != usize::MAX) {
            let v = self.to_local(field, value);
            match field {
                Field::Position => {
                    if let Some(hd) = self.pos.held.iter_mut().find(|hd| hd.row == row) {
                        hd.target = [v.x, v.y, v.z, 0.0];
                    }
                }
                Field::Rotation => {
                    if let Some(hd) = self.rot.held.iter_mut().find(|hd| hd.row == row) {
                        hd.target = rot_lanes(v);
                    }
                }
            }
        }
        match field {
            Field::Position => self.pos.recompute_active(),
            Field::Rotation => self.rot.recompute_active(),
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
        let (e, xi) = self.check_s(s)?;
        let b = basis::evaluate(xi);
        let mut out = FieldSample::default();
        for k in 0..6 {
            let row = 3 * e + k;
            let x = self.read_row(field, Slot::X, row);
            let v = self.read_row(field, Slot::V, row);
            out.value += x * b.value[k];
            out.d1 += x * (b.d1[k] / self.h);
            out.velocity += v * b.value[k];
        }
        Ok(out)
    }

    fn energies(&self) -> Energies {
        let (kp, ep) = self.pos.energies();
        let (kr, er) = self.rot.energies();
        Energies {
            kinetic_position: kp,
            kinetic_rotation: kr,
            elastic_position: ep,
            elastic_rotation: er,
        }
    }

    fn residual(&self, out: &mut DofVector) {
        if !self.has_layout(out) {
            *out = DofVector::zeros(self.config.elements);
        }
        let (pa, ra) = match (
            self.pos.acceleration(&self.dens),
            self.rot.acceleration(&self.dens),
        ) {
            (Ok(pa), Ok(ra)) => (pa, ra),
            _ => return,
        };
        let p = self.pos.dynamic_residual(&self.dens, Some(&pa));
        let r = self.rot.dynamic_residual(&self.dens, Some(&ra));
        lanes_to_global(&self.frame, &p, &r, out);
    }

    fn apply_tangent(&self, v: &DofVector, out: &mut DofVector) -> Result<()> {
        v.check(self.config.elements, "apply_tangent.v")?;
        if !self.has_layout(out) {
            *out = DofVector::zeros(self.config.elements);
        }
        let (p, r) = global_to_lanes(&self.frame, v);
        let (mut op, mut or) = (p.clone(), r.clone());
        self.pos.apply_tangent(&self.consts, &p, &mut op);
        self.rot.apply_tangent(&self.consts, &r, &mut or);
        crate::model::finite_result("apply_tangent.v", &[op.as_flattened(), or.as_flattened()])?;
        lanes_to_global(&self.frame, &op, &or, out);
        Ok(())
    }

    fn solve_tangent(&self, b: &mut DofVector) -> Result<()> {
        b.check(self.config.elements, "solve_tangent.b")?;
        let (mut p, mut r) = global_to_lanes(&self.frame, b);
        self.pos.factor.solve(&mut p);
        self.rot.factor.solve(&mut r);
        crate::model::finite_result("solve_tangent.b", &[p.as_flattened(), r.as_flattened()])?;
        lanes_to_global(&self.frame, &p, &r, b);
        Ok(())
    }

    fn factorisation_epoch(&self) -> u64 {
        self.epoch
    }

    fn set_newmark(&mut self, newmark: Newmark) -> Result<()> {
        PaperTube::set_newmark(self, newmark)
    }

    fn reset(&mut self) -> Result<()> {
        PaperTube::reset(self)
    }

    fn max_speeds(&self) -> (f64, f64) {
        PaperTube::max_speeds(self)
    }

    fn is_slower_than(&self, linear: f64, angular: f64) -> bool {
        PaperTube::is_slower_than(self, linear, angular)
    }

    fn sample_into(&self, out: &mut [FrameSample]) {
        PaperTube::sample_into(self, out)
    }
}

#[cfg(test)]
mod tests;
