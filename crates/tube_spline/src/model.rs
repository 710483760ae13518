//! The stepping interface every tube model implements.
//!
//! A tube model owns its state (displacements, velocities, accelerations of
//! both fields), its loads and the factorisation of its step matrix. Users,
//! the Bevy plugin and the coupling and contact solvers talk to it only
//! through [`TubeModel`]: loads and prescribed motion in, a step, state and
//! geometry out, and for coupling the residual of the equations of motion,
//! the step's tangent matrix and a solve with its *current* factorisation
//! (never an assumed one: [`TubeModel::factorisation_epoch`] tells when it
//! changed).
//!
//! Vectors over all DOFs ([`DofVector`]) use the scaled DOFs of
//! [`crate::basis`] (value, `h f'`, `h² f''` per node, so every entry has the
//! units of the field), in global coordinates.

use crate::Field;
use crate::error::{Result, TubeError};
use crate::geometry::{FrameSample, RestShape, rodrigues};
use crate::params::{MAX_ELEMENTS, Newmark, Support, TubeParams};
use nalgebra::{Rotation3, Vector3};

/// How far beyond `[0, L]` an arc length may lie and still mean an end
/// (relative to `L`): rounding, not a position off the tube.
pub const ARC_LENGTH_ROUNDING: f64 = 1e-12;

/// Everything that defines a tube before it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct TubeConfig {
    /// Material and geometry.
    pub params: TubeParams,
    /// Number of elements `Nelt`, `1..=MAX_ELEMENTS`.
    pub elements: usize,
    /// The rest shape.
    pub rest: RestShape,
    /// Supports (at most one per node).
    pub supports: Vec<Support>,
    /// Time stepping.
    pub newmark: Newmark,
}

impl TubeConfig {
    /// The paper's benchmark tube along +x, `Nelt` elements, `Fixed` at node 0,
    /// `dt = 0.005` with average acceleration.
    pub fn paper_benchmark(elements: usize) -> Self {
        Self {
            params: TubeParams::paper_benchmark(),
            elements,
            rest: RestShape::along_x(),
            supports: vec![Support::fixed(0)],
            newmark: Newmark::average_acceleration(0.005),
        }
    }

    /// This configuration with other supports, checked.
    pub fn with_supports(&self, supports: Vec<Support>) -> Result<Self> {
        let cfg = Self {
            supports,
            ..self.clone()
        };
        cfg.validate()?;
        Ok(cfg)
    }

    /// Check every field.
    pub fn validate(&self) -> Result<()> {
        self.params.validate()?;
        self.newmark.validate()?;
        check_layout(
            self.params.length,
            self.elements,
            &self.rest,
            &self.supports,
        )
    }

    /// Element index and local coordinate `ξ ∈ [0, 1]` of arc length `s`
    /// \[m\], in `[0, L]` or within rounding of it ([`ARC_LENGTH_ROUNDING`]
    /// `× L`: an `s` computed as `L i / n`, or from f32, lands a few ulps out).
    pub fn locate(&self, s: f64) -> Result<(usize, f64)> {
        locate(self.params.length, self.elements, s)
    }

    /// A node index within `0..=Nelt`.
    pub fn check_node(&self, node: usize) -> Result<()> {
        check_node(self.elements, node)
    }

    /// Check a prescribed motion (see [`TubeModel::prescribe`]): a node in
    /// range, finite values, a support holding `field` there, derivatives
    /// only where the support holds them.
    pub fn check_prescription(&self, node: usize, field: Field, dofs: &NodeDofs) -> Result<()> {
        check_prescription(
            self.element_length(),
            self.elements,
            &self.supports,
            node,
            field,
            dofs,
        )
    }

    /// Element length `h = L / Nelt` \[m\].
    pub fn element_length(&self) -> f64 {
        self.params.length / self.elements as f64
    }

    /// `Ndof = 18 (Nelt + 1)`, the paper's count (held nodes included).
    pub fn ndof(&self) -> usize {
        18 * (self.elements + 1)
    }
}

/// Check the element count, the rest shape against `length` and the
/// supports (nodes in range, at most one per node).
pub(crate) fn check_layout(
    length: f64,
    elements: usize,
    rest: &RestShape,
    supports: &[Support],
) -> Result<()> {
    if elements == 0 || elements > MAX_ELEMENTS {
        return Err(TubeError::InvalidElementCount {
            elements,
            min: 1,
            max: MAX_ELEMENTS,
        });
    }
    rest.validate(length)?;
    let mut seen = std::collections::HashSet::new();
    for s in supports {
        if s.node > elements {
            return Err(TubeError::NodeOutOfRange {
                node: s.node,
                last: elements,
            });
        }
        if !seen.insert(s.node) {
            return Err(TubeError::DuplicateSupport { node: s.node });
        }
    }
    Ok(())
}

/// Element and local coordinate of `s` on a tube of `length` \[m\] in
/// `elements` equal elements (see [`TubeConfig::locate`]).
pub(crate) fn locate(length: f64, elements: usize, s: f64) -> Result<(usize, f64)> {
    let l = length;
    if !s.is_finite() {
        return Err(TubeError::NonFinite { field: "s" });
    }
    let slack = ARC_LENGTH_ROUNDING * l;
    if !(-slack..=l + slack).contains(&s) {
        return Err(TubeError::ArcLengthOutOfRange { s, length: l });
    }
    let s = s.clamp(0.0, l);
    let h = l / elements as f64;
    let e = ((s / h) as usize).min(elements - 1);
    Ok((e, ((s - e as f64 * h) / h).clamp(0.0, 1.0)))
}

/// A node index within `0..=elements`.
pub(crate) fn check_node(elements: usize, node: usize) -> Result<()> {
    if node > elements {
        return Err(TubeError::NodeOutOfRange {
            node,
            last: elements,
        });
    }
    Ok(())
}

/// Check a prescribed motion (see [`TubeModel::prescribe`]) on a tube of
/// element length `h` \[m\].
pub(crate) fn check_prescription(
    h: f64,
    elements: usize,
    supports: &[Support],
    node: usize,
    field: Field,
    dofs: &NodeDofs,
) -> Result<()> {
    check_node(elements, node)?;
    for v in [dofs.value, dofs.d1 * h, dofs.d2 * (h * h)] {
        crate::limits::check_magnitude("prescribed", v.as_slice(), crate::limits::STATE)?;
    }
    let support = supports
        .iter()
        .find(|s| s.node == node && s.holds.holds(field))
        .ok_or(TubeError::NodeNotHeld { node, field })?;
    if support.kind == crate::SupportKind::Fixed
        && (dofs.d1 != Vector3::zeros() || dofs.d2 != Vector3::zeros())
    {
        return Err(TubeError::DofNotHeld { node, field });
    }
    Ok(())
}

/// Value and physical derivatives of one field at a node, in global
/// coordinates: `value` [m or rad], `d1 = d/ds` [1 or rad/m], `d2 = d²/ds²` [1/m or rad/m²].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NodeDofs {
    /// The value \[m or rad\].
    pub value: Vector3<f64>,
    /// `d/ds` \[1 or rad/m\].
    pub d1: Vector3<f64>,
    /// `d²/ds²` \[1/m or rad/m²\].
    pub d2: Vector3<f64>,
}

/// A field evaluated at one arc length (global coordinates).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FieldSample {
    /// Displacement `X(s)` \[m\] or `Θ(s)` \[rad\].
    pub value: Vector3<f64>,
    /// `d/ds` of the displacement.
    pub d1: Vector3<f64>,
    /// Time derivative [m/s or rad/s].
    pub velocity: Vector3<f64>,
}

/// Kinetic and elastic energies \[J\] of both fields.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// `½ μ̂ Ẋᵀ Ã Ẋ`.
    pub kinetic_position: f64,
    /// `½ μ̂ Θ̇ᵀ B̃ Θ̇`.
    pub kinetic_rotation: f64,
    /// `½ Xᵀ K_p X`.
    pub elastic_position: f64,
    /// `½ Θᵀ K_θ Θ`.
    pub elastic_rotation: f64,
}

impl Energies {
    /// Sum of all four \[J\].
    pub fn total(&self) -> f64 {
        self.kinetic_position
            + self.kinetic_rotation
            + self.elastic_position
            + self.elastic_rotation
    }
}

/// The uniform force and torque densities a model's loads hold now
/// (global): setting one adds the difference to the loads, clearing the
/// loads zeroes both.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Densities {
    force: Vector3<f64>,
    torque: Vector3<f64>,
}

impl Densities {
    /// Make `field`'s density `q`; returns the change to add to the loads.
    pub fn replace(&mut self, field: Field, q: Vector3<f64>) -> Vector3<f64> {
        let slot = match field {
            Field::Position => &mut self.force,
            Field::Rotation => &mut self.torque,
        };
        let change = q - *slot;
        *slot = q;
        change
    }
}

/// One 3-vector per scaled DOF row of each field, global coordinates.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DofVector {
    /// `3 (Nelt + 1)` rows: node `j`, derivative order `k` at row `3j + k`.
    pub position: Vec<[f64; 3]>,
    /// Same layout for the rotation field.
    pub rotation: Vec<[f64; 3]>,
}

impl DofVector {
    /// Check the layout (`3 (Nelt + 1)` rows per field) and finiteness (and
    /// magnitudes at most [`crate::limits::VECTOR`]).
    pub fn check(&self, elements: usize, name: &'static str) -> Result<()> {
        let n = 3 * (elements + 1);
        for rows in [&self.position, &self.rotation] {
            if rows.len() != n {
                return Err(TubeError::LengthMismatch {
                    name,
                    got: rows.len(),
                    expected: n,
                });
            }
            crate::limits::check_magnitude(name, rows.as_flattened(), crate::limits::VECTOR)?;
        }
        Ok(())
    }

    /// [`DofVector::check`], and every entry within [`crate::limits::STATE`]
    /// (for a state, a velocity or a correction of one).
    pub fn check_state(&self, elements: usize, name: &'static str) -> Result<()> {
        self.check(elements, name)?;
        for rows in [&self.position, &self.rotation] {
            crate::limits::check_magnitude(name, rows.as_flattened(), crate::limits::STATE)?;
        }
        Ok(())
    }

    /// Zeros for a tube of `elements` elements.
    pub fn zeros(elements: usize) -> Self {
        let n = 3 * (elements + 1);
        Self {
            position: vec![[0.0; 3]; n],
            rotation: vec![[0.0; 3]; n],
        }
    }

    /// The bits of every entry, position rows then rotation rows (for
    /// bit-for-bit determinism checks).
    pub fn bits(&self) -> impl Iterator<Item = u64> + '_ {
        self.position
            .iter()
            .chain(&self.rotation)
            .flat_map(|r| r.map(f64::to_bits))
    }

    /// The rows of one field.
    pub fn field(&self, field: Field) -> &[[f64; 3]] {
        match field {
            Field::Position => &self.position,
            Field::Rotation => &self.rotation,
        }
    }

    /// The rows of one field, mutable.
    pub fn field_mut(&mut self, field: Field) -> &mut [[f64; 3]] {
        match field {
            Field::Position => &mut self.position,
            Field::Rotation => &mut self.rotation,
        }
    }
}

/// Whether every displacement and velocity DOF, every node's frame, the
/// energies and the load work of `model` are finite.
pub fn state_is_finite(model: &dyn TubeModel) -> bool {
    let finite = |d: &NodeDofs| {
        [d.value, d.d1, d.d2]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()))
    };
    let nodes = model.spec().elements + 1;
    let fields_finite = [Field::Position, Field::Rotation].into_iter().all(|field| {
        (0..nodes).all(|j| {
            model.node_dofs(field, j).is_ok_and(|d| finite(&d))
                && model.node_velocity(field, j).is_ok_and(|d| finite(&d))
        })
    });
    fields_finite && model.total_energy().is_finite() && model.load_work().is_finite()
}

/// `Ok` if every value of `parts` is finite, with room left for the turn
/// to global coordinates (a sum of three), else [`TubeError::Overflow`]
/// naming `field` (an input so large its product or solve overflows).
pub(crate) fn finite_result(field: &'static str, parts: &[&[f64]]) -> Result<()> {
    if parts.iter().all(|p| p.iter().all(|v| v.abs() <= 1e300)) {
        Ok(())
    } else {
        Err(TubeError::Overflow { field })
    }
}

/// Run `change` on `model` and keep what it did only if it succeeded and
/// left a finite state ([`state_is_finite`]; else [`TubeError::Overflow`]
/// naming `field`): a call that returns `Err` changes nothing, bit for bit.
/// The copy taken first costs what the model's memory does, so this guards
/// the calls that refactor or re-solve anyway, never the per-step ones.
pub(crate) fn all_or_nothing<M: TubeModel + Clone>(
    model: &mut M,
    field: &'static str,
    change: impl FnOnce(&mut M) -> Result<()>,
) -> Result<()> {
    let before = model.clone();
    let result = change(model).and_then(|()| {
        if state_is_finite(model) {
            Ok(())
        } else {
            Err(TubeError::Overflow { field })
        }
    });
    if result.is_err() {
        *model = before;
    }
    result
}

/// What the bodies lumped into each node hold, `(mass [kg], transverse,
/// axial [kg·m²])`, for the models whose matrices do not keep them apart
/// from the tube's own: a removal is checked against these, not against the
/// tube's mass.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct LumpedBodies(Vec<(usize, [f64; 3])>, Vec<(usize, [f64; 3])>);

impl LumpedBodies {
    /// What `node`'s bodies hold after adding `add`, checked (a sum within
    /// rounding of zero is zero: taking off what was put on).
    pub fn after(&self, node: usize, add: [f64; 3]) -> Result<[f64; 3]> {
        let had = self
            .0
            .iter()
            .find(|(n, _)| *n == node)
            .map_or([0.0; 3], |(_, m)| *m);
        let after: [f64; 3] = std::array::from_fn(|k| {
            let a = had[k] + add[k];
            if a < 0.0 && -a <= 1e-12 * had[k].abs().max(add[k].abs()) {
                0.0
            } else {
                a
            }
        });
        crate::error::check_node_inertia(add, after)?;
        Ok(after)
    }

    /// Note an accepted call `add_node_inertia(node, add)`: the matrices
    /// took it as an increment, so replaying the calls in order (a
    /// snapshot's restore) rebuilds them bit for bit where one call with
    /// the totals would round differently.
    pub fn record(&mut self, node: usize, add: [f64; 3]) {
        self.1.push((node, add));
    }

    /// The accepted calls in order (see [`LumpedBodies::record`]).
    pub fn calls(&self) -> &[(usize, [f64; 3])] {
        &self.1
    }

    /// Record what `node`'s bodies hold.
    pub fn set(&mut self, node: usize, m: [f64; 3]) {
        self.0.retain(|(n, _)| *n != node);
        if m != [0.0; 3] {
            self.0.push((node, m));
        }
    }
}

/// The stepping interface of a tube model (see the module docs).
pub trait TubeModel: std::any::Any + Send + Sync {
    /// The description the model runs (updated by setters): what
    /// [`crate::spec::TubeSpec::build`] builds this model again from.
    fn spec(&self) -> &crate::spec::TubeSpec;

    /// Simulated time \[s\].
    fn time(&self) -> f64;

    /// Steps taken since construction or the last state reset.
    fn steps(&self) -> u64;

    /// Set the simulated time \[s\] and step count (a rebuilt tube that
    /// continues an old one's run; the state is untouched). `time` finite.
    fn set_clock(&mut self, time: f64, steps: u64) -> Result<()>;

    /// Advance one step of `dt` with the current loads and prescribed motion.
    fn step(&mut self) -> Result<()>;

    /// Remove every load (point forces, torques and densities).
    fn clear_loads(&mut self);

    /// Add a point force `f` \[N\] at arc length `s` \[m\] (global coordinates).
    fn add_point_force(&mut self, s: f64, f: Vector3<f64>) -> Result<()>;

    /// Add a point torque `τ` \[N·m\] at arc length `s` \[m\].
    fn add_point_torque(&mut self, s: f64, torque: Vector3<f64>) -> Result<()>;

    /// Set the uniform force density `q` \[N/m\] (gravity: `μ̂ π (b² - a²) g`).
    fn set_force_density(&mut self, q: Vector3<f64>) -> Result<()>;

    /// Set the uniform torque density [N·m/m].
    fn set_torque_density(&mut self, q: Vector3<f64>) -> Result<()>;

    /// Prescribe the held DOFs of `field` at a supported node: the
    /// displacement they reach at the end of the next step (and keep until
    /// changed). `Fixed` holds the value only: `d1`, `d2` must then be zero.
    fn prescribe(&mut self, node: usize, field: Field, dofs: NodeDofs) -> Result<()>;

    /// Displacement DOFs of `field` at `node`.
    fn node_dofs(&self, field: Field, node: usize) -> Result<NodeDofs>;

    /// Velocity DOFs of `field` at `node`.
    fn node_velocity(&self, field: Field, node: usize) -> Result<NodeDofs>;

    /// Displacement, its `s`-derivative and its velocity at arc length `s`.
    fn field_at(&self, field: Field, s: f64) -> Result<FieldSample>;

    /// Energies of the current state.
    fn energies(&self) -> Energies;

    /// Residual of the equations of motion at the current state,
    /// `S - M A - C V - K X`, per scaled DOF row. Zero on free rows after a
    /// step; on held rows it is minus the support's reaction.
    fn residual(&self, out: &mut DofVector);

    /// `out = F v` with `F` the step's tangent matrix (the matrix each step
    /// solves with: `M + β1 dt C + β2 dt²/2 K` for a linear model). `v`
    /// must have this tube's layout and finite entries
    /// ([`TubeError::LengthMismatch`], [`TubeError::NonFinite`]); `out` is
    /// resized to it.
    fn apply_tangent(&self, v: &DofVector, out: &mut DofVector) -> Result<()>;

    /// Solve with the current factorisation of the step matrix restricted to
    /// the free DOFs (held rows are identity rows): `b ← F_ff⁻¹ b`. `b` must
    /// have this tube's layout and finite entries; on an error it is unchanged.
    fn solve_tangent(&self, b: &mut DofVector) -> Result<()>;

    /// Changes whenever the factorisation changes (parameters, supports,
    /// `dt`), so caches built on [`TubeModel::solve_tangent`] know to rebuild.
    fn factorisation_epoch(&self) -> u64;

    /// Change `dt` or the Newmark parameters (one refactorisation).
    fn set_newmark(&mut self, newmark: Newmark) -> Result<()>;

    /// Back to rest in the rest shape (loads kept), acceleration consistent.
    fn reset(&mut self) -> Result<()>;

    /// Static equilibrium under the current loads (held DOFs at their
    /// targets), at rest. Needs a support ([`TubeError::Unconstrained`]).
    fn solve_static(&mut self) -> Result<()>;

    /// Make the acceleration consistent with the state and the current
    /// loads, which become the loads at the start of the next step (after
    /// setting a state and its loads, e.g. releasing a static state).
    fn recompute_acceleration(&mut self) -> Result<()>;

    /// Set the displacement `x` and velocity `v` (scaled DOF rows, global;
    /// see [`DofVector`]), then make the acceleration consistent with them and
    /// the current loads. Time and step count restart at 0. Rows a model
    /// does not carry (the Euler-Bernoulli beam's transverse rotation, which
    /// is the axis' slope) are ignored.
    fn set_state(&mut self, x: &DofVector, v: &DofVector) -> Result<()>;

    /// Put the tube in `shape`'s pose, moving at its velocity (at rest if
    /// it has none), the acceleration consistent with it and the current
    /// loads; time and step count restart at 0 (as [`TubeModel::set_state`]).
    /// Every support's targets become where the shape puts its node (to
    /// hold it there). The shape's length must be the tube's
    /// ([`TubeError::InvalidParameter`] `shape.length`, `1e-9` relative).
    /// The model samples the shape at its own nodes (any knots). Linear
    /// models take the displacement `X = p - p_ref` and the rotation vector
    /// from the rest frame to the shape's (see [`crate::shape`]). An `Err`
    /// changes nothing.
    fn set_shape(&mut self, shape: &crate::shape::TubeShape) -> Result<()> {
        crate::shape::linear::set_shape(self, shape)
    }

    /// The current pose and velocity, the model's nodes as knots: setting it
    /// back ([`TubeModel::set_shape`]) changes the state by round-off only.
    fn shape(&self) -> Result<crate::shape::TubeShape> {
        crate::shape::linear::shape_of(self)
    }

    /// What the tube does to the support holding `node` after the last step
    /// or static solve: `(force [N], torque [N·m])`, global coordinates, the
    /// support's reaction turned around (the held rows of
    /// [`TubeModel::residual`]). Allocates (the residual); models may do better.
    fn node_load_on_support(&self, node: usize) -> Result<(Vector3<f64>, Vector3<f64>)> {
        self.spec().check_node(node)?;
        let mut r = DofVector::zeros(self.spec().elements);
        self.residual(&mut r);
        Ok((
            Vector3::from(r.position[3 * node]),
            Vector3::from(r.rotation[3 * node]),
        ))
    }

    /// Add `dx` to the displacement and `dv` to the velocity (scaled DOF
    /// rows, global; see [`DofVector`]) after a step, keeping time, loads
    /// and supports: how a contact projection (`crate::contact`) moves the
    /// tube out of an obstacle. Held rows are left as they are. The linear
    /// models take both fields; the rod takes the axis rows (its directors
    /// follow in the next step) and the rotation rows' twist (their
    /// component along the rest tangent). With a Newmark form that keeps the
    /// acceleration as state (β ≠ ½), the acceleration is made consistent
    /// again (a mass solve).
    fn correct_state(&mut self, dx: &DofVector, dv: &DofVector) -> Result<()>;

    /// How the step's end answers a change of the loads at its end, for
    /// solvers that correct a step through [`TubeModel::solve_tangent`]
    /// (the joints, [`crate::joint`]). The default is Newmark's. (The
    /// rods end a step by filtering their stiff modes' velocity, which a
    /// correction does not: their velocity answers a load within that
    /// filter's share; the next step filters what a correction added.)
    fn load_response(&self) -> LoadResponse {
        LoadResponse::newmark(self.spec().integrator)
    }

    /// Whether [`TubeModel::correct_state`] applies the rotation rows
    /// as a rotation (the linear models: friction at a contact turns the
    /// section, so a tube rolls) or not for contacts (the rods: their
    /// contacts push and rub, never turn them; [`crate::joint`] turns their
    /// sections, through the axis where they follow it).
    fn corrects_rotation(&self) -> bool {
        true
    }

    /// Replace the supports, keeping the state: a node held before keeps its
    /// targets, a newly held one holds where it is (its targets are its
    /// current DOFs; prescribe to move it). Refactors once. This is how an
    /// entry point feeds a catheter (`crate::insertion`).
    fn set_supports(&mut self, supports: Vec<Support>) -> Result<()>;

    /// Lump a rigid body into `node`: its mass \[kg\] on the node's
    /// position, its moments of inertia \[kg·m²\] about axes across the tube
    /// (`transverse`) and along it (`axial`) on the node's rotation. Adds to
    /// what is there (a negative value takes it off again, down to none) and
    /// refactors once; gravity on the body is the caller's point force. A
    /// body hanging from a tube this way is part of the implicit system, so
    /// it is stable at any mass ratio (a force lagging a step behind is not).
    /// Models without a rotational DOF for the transverse inertia (the
    /// Euler-Bernoulli beam) take `transverse = 0` only. Every model here
    /// lumps; the default, for models that cannot, is [`TubeError::Unsupported`].
    fn add_node_inertia(
        &mut self,
        node: usize,
        mass: f64,
        transverse: f64,
        axial: f64,
    ) -> Result<()> {
        let _ = (node, mass, transverse, axial);
        Err(TubeError::Unsupported {
            what: "lumped node inertia",
            use_instead: "PaperTube, BeamTube, CurvedTube or RodTube",
        })
    }

    /// Everything of the running model that its future steps depend on,
    /// with the spec that builds it again: [`crate::snapshot::TubeSnapshot::restore`]
    /// gives a model that steps on bit for bit (see [`crate::snapshot`]).
    /// The default, for models that cannot, is [`TubeError::Unsupported`].
    fn snapshot(&self) -> Result<crate::snapshot::TubeSnapshot> {
        Err(TubeError::Unsupported {
            what: "snapshots",
            use_instead: "PaperTube, BeamTube, CurvedTube or RodTube",
        })
    }

    /// Kinetic plus elastic energy \[J\] (`energies().total()`, allocation-free).
    fn total_energy(&self) -> f64;

    /// `Sᵀ X`: the current generalised loads times the current displacement
    /// \[J\], allocation-free. Under constant loads and no prescribed motion
    /// the trapezoidal rule keeps `total_energy() - load_work()` constant
    /// (decreasing with damping): the energy guard's invariant.
    fn load_work(&self) -> f64;

    /// Whether a support has a non-zero prescribed target (motion that does
    /// work the loads do not account for).
    fn is_driven(&self) -> bool;

    /// Gravity `g` \[m/s²\] as the force density `ρ A g` (mass per length
    /// from the configuration), replacing the previous density.
    fn set_gravity(&mut self, g: Vector3<f64>) -> Result<()> {
        crate::error::check_finite("gravity", g.as_slice())?;
        let q = g * self.spec().mass_per_length();
        crate::limits::check_magnitude("gravity", q.as_slice(), crate::limits::LOAD)?;
        self.set_force_density(q)
    }

    /// Largest nodal speeds `(|Ẋ| \[m/s\], |Θ̇| \[rad/s\])` (for sleeping).
    fn max_speeds(&self) -> (f64, f64) {
        let (mut lin, mut ang): (f64, f64) = (0.0, 0.0);
        for j in 0..=self.spec().elements {
            if let (Ok(x), Ok(t)) = (
                self.node_velocity(Field::Position, j),
                self.node_velocity(Field::Rotation, j),
            ) {
                lin = lin.max(x.value.norm());
                ang = ang.max(t.value.norm());
            }
        }
        (lin, ang)
    }

    /// Whether every node moves slower than `linear` \[m/s\] and turns
    /// slower than `angular` \[rad/s\] (the sleep test; models may stop at
    /// the first node that is faster).
    fn is_slower_than(&self, linear: f64, angular: f64) -> bool {
        let (lin, ang) = self.max_speeds();
        lin < linear && ang < angular
    }

    /// Fill `out` with equally spaced cross-sections, allocation-free (see
    /// [`TubeModel::sample_frames`]; models may provide a faster one).
    fn sample_into(&self, out: &mut [FrameSample]) {
        let _ = self.sample_frames(out);
    }

    /// Axis position `p(s) = p_ref(s) + X(s)` \[m\].
    fn position_at(&self, s: f64) -> Result<Vector3<f64>> {
        Ok(self.spec().rest.position(s) + self.field_at(Field::Position, s)?.value)
    }

    /// Axis tangent `p'(s) = p_ref'(s) + X'(s)` (not normalised: its length is the stretch).
    fn tangent_at(&self, s: f64) -> Result<Vector3<f64>> {
        Ok(self.spec().rest.tangent(s) + self.field_at(Field::Position, s)?.d1)
    }

    /// Rotation vector `Θ(s)` \[rad\] of the displacement.
    fn rotation_at(&self, s: f64) -> Result<Vector3<f64>> {
        Ok(self.field_at(Field::Rotation, s)?.value)
    }

    /// Frame `B(s) = R(Θ(s)) B_ref(s)`.
    fn frame_at(&self, s: f64) -> Result<Rotation3<f64>> {
        Ok(rodrigues(self.rotation_at(s)?) * self.spec().rest.frame(s))
    }

    /// Fill `out` with `out.len()` cross-sections equally spaced from `s = 0`
    /// to `s = L` (one sample gives `s = 0`). No allocation.
    fn sample_frames(&self, out: &mut [FrameSample]) -> Result<()> {
        let m = out.len();
        let l = self.spec().length();
        for (i, sample) in out.iter_mut().enumerate() {
            let s = if m > 1 {
                l * i as f64 / (m - 1) as f64
            } else {
                0.0
            };
            *sample = FrameSample {
                s,
                position: self.position_at(s)?,
                frame: self.frame_at(s)?,
            };
        }
        Ok(())
    }

    /// Position and frame at each node.
    fn node_frames(&self, out: &mut [FrameSample]) -> Result<()> {
        let cfg = self.spec();
        let last = cfg.elements;
        if out.len() != last + 1 {
            return Err(TubeError::LengthMismatch {
                name: "node_frames.out",
                got: out.len(),
                expected: last + 1,
            });
        }
        let h = cfg.element_length();
        for (j, sample) in out.iter_mut().enumerate() {
            let s = (j as f64 * h).min(cfg.length());
            let x = self.node_dofs(Field::Position, j)?.value;
            let t = self.node_dofs(Field::Rotation, j)?.value;
            *sample = FrameSample {
                s,
                position: cfg.rest.position(s) + x,
                frame: rodrigues(t) * cfg.rest.frame(s),
            };
        }
        Ok(())
    }
}

/// How a step's end moves when a load at its end changes by `δf`
/// (generalised, as [`TubeModel::solve_tangent`]'s right-hand side, the
/// tangent `A` that of the step just taken): by `δx = scale · A⁻¹ δf`, its
/// velocity by `rate · δx`. A solver that knows this can turn a correction
/// into the load that would have made it, and keep the state consistent
/// with it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoadResponse {
    /// `scale` of a point force (on the position rows).
    pub force_scale: f64,
    /// `scale` of a point torque on the position rows (where a section's
    /// bending is its axis' slope, [`crate::Model::sections_follow_axis`]).
    pub torque_scale: f64,
    /// `scale` on the rotation rows under a point torque (a point force
    /// moves them by `force_scale`).
    pub rotation_scale: f64,
    /// `rate` on the position rows \[1/s\].
    pub position_rate: f64,
    /// `rate` on the rotation rows \[1/s\].
    pub rotation_rate: f64,
    /// The share of a joint's change of force at a step's end that is
    /// carried into the next step as its load. ½ in the trapezoidal and
    /// midpoint rules: the step moved under the mean of its start and end
    /// loads, and carrying that mean keeps the rules' neutral period-two
    /// mode out of a held point's load (carrying the end load, the
    /// constraint fixes only `start + end` and the load alternates about
    /// the reaction). 1 in a dissipative Newmark (`β₂ > ½`): the exact
    /// constrained step, whose numerical damping damps that mode as it
    /// does the state's (a share below 1 there feeds the acceleration, a
    /// state of its own, a jump that can grow).
    pub force_carried_share: f64,
    /// The same for a torque.
    pub torque_carried_share: f64,
}

impl LoadResponse {
    /// Newmark's (`A` in mass units): `δx = β₂ dt²/2 · A⁻¹ δf`,
    /// `δv = 2β₁/(β₂ dt) · δx` (both from `δa = 2/(β₂ dt²) δx`).
    pub fn newmark(n: crate::Newmark) -> Self {
        let scale = 0.5 * n.beta2 * n.dt * n.dt;
        let rate = 2.0 * n.beta1 / (n.beta2 * n.dt);
        let share = if n.beta1 == 0.5 && n.beta2 == 0.5 {
            0.5
        } else {
            1.0
        };
        Self {
            force_scale: scale,
            torque_scale: scale,
            rotation_scale: scale,
            position_rate: rate,
            rotation_rate: rate,
            force_carried_share: share,
            torque_carried_share: share,
        }
    }
}
