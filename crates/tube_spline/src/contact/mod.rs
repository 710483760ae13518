//! Contacts: keeping the tube's sampled cross-sections out of obstacles,
//! by projection through the tube's own compliance.
//!
//! After a step, each cross-section that ends up overlapping something is
//! a [`Contact`]: where along the tube (`s`), the direction the section must
//! move (`normal`, out of the other side), how deep its ball (radius `b`)
//! went, how far it slid over the step, and what is on the other side
//! ([`Obstacle`]): something that does not feel the tube (a fixed or
//! kinematic collider, moving at a given velocity), a rigid body that takes
//! the reaction ([`ContactBody`]: a ball dropped on the tube bounces off it),
//! or a cross-section of another tube or of the same one ([`ContactTube`]:
//! tube-tube contact, self-contact, a guidewire inside a catheter's lumen).
//! Collision detection (which sections touch what) is the caller's; this
//! module answers *how everything moves out*:
//!
//! 1. **Compliance.** A contact row is `J = φ(s) ⊗ n` on the tube's position
//!    DOFs (`φ` the element's quintic Hermite basis at `s`), minus the same
//!    for the other side when it is a tube, minus `[n, r × n]` on the
//!    velocity of a rigid body touched at lever arm `r`. A friction row
//!    (direction `t`) acts at the section's surface, `r = −b n` from its
//!    axis, so it also has `φ(s) ⊗ (r × t)` on the rotation DOFs (the F and G
//!    blocks both): friction turns the section, and a tube lying across a
//!    slope rolls (in the models whose rotation field the correction turns,
//!    [`TubeModel::corrects_rotation`]; the rod's contacts push and rub). Its compliance is
//!    `W = J A⁻¹ Jᵀ`: for each tube the columns `A⁻¹ Jᵀ` come from the
//!    model's *current* factorisation ([`TubeModel::solve_tangent`], the step
//!    matrix `A` it already has: no refactorisation, any model), for a body
//!    from its inverse mass and inertia. `A` has units of mass, so a
//!    multiplier is an impulse (velocity pass, N·s) or an impulse times the
//!    step (position pass, kg·m), the same for tubes and bodies.
//! 2. **Positions.** Find `λ ≥ 0` with `W λ ≥ depth` and complementarity,
//!    and move each tube by `A⁻¹ Jᵀ λ` and each body by `M⁻¹ Jᵀ λ`: the
//!    smallest correction in the step's own metric that takes every section
//!    out. With friction `μ`, two tangent rows per contact cancel the
//!    section's slip over the step while `|λ_t| ≤ μ λ_n` (static friction at
//!    the position level, so a resting tube does not creep).
//! 3. **Velocities.** The same `W` takes out the relative velocity into the
//!    contact (or reverses `e` of it above
//!    [`ContactSolver::restitution_threshold`], with restitution `e`) and,
//!    within the friction cone, the sliding velocity.
//!
//! The rows are solved as a linear complementarity problem: the normal rows'
//! active set first (many sections on few elements make `W` nearly
//! singular, where Gauss-Seidel crawls), then, when every pushing contact
//! sticks, the exact sticking solution, else projected Gauss-Seidel.
//! Contacts that share no tube or body are solved apart (islands), so the
//! cost follows each island's contacts. Both passes are projections along
//! the momentum-conserving rows `Jᵀ λ` (what one side gains the other loses),
//! so they remove energy (add none, with `e ≤ 1`) and conserve momentum
//! between tubes and bodies; a stiff contact is a hard constraint, not a
//! spring: no explosion at any stiffness or `dt`. What the caller must
//! guarantee is that the contacts it finds cover the step's motion (a swept
//! test for fast sections).
//!
//! ```
//! use nalgebra::Vector3;
//! use tube_spline::contact::{Contact, ContactSolver};
//! use tube_spline::{PaperTube, TubeConfig, TubeModel};
//!
//! let mut tube = PaperTube::new(TubeConfig::paper_benchmark(8)).unwrap();
//! tube.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
//! let mut contacts = ContactSolver::default();
//! for _ in 0..100 {
//!     tube.step().unwrap();
//!     // A floor at y = -0.5 under the tip (ball radius b = 0.4).
//!     let tip = tube.position_at(12.0).unwrap();
//!     let depth = 0.4 - (tip.y + 0.5);
//!     let found = [Contact::new(12.0, Vector3::y(), depth)];
//!     contacts.resolve(&mut tube, &found).unwrap();
//! }
//! assert!(tube.position_at(12.0).unwrap().y > -0.1 - 1e-9);
//! ```

use crate::Field;
use crate::basis;
use crate::error::{Result, TubeError, check_finite};
use crate::model::{DofVector, TubeModel};
use crate::params::SupportKind;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::collections::HashMap;

mod solve;

/// What is on the other side of a [`Contact`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Obstacle {
    /// Something that does not feel the tube (a fixed or kinematic
    /// collider), moving at `velocity` \[m/s\] where it touches.
    Fixed {
        /// Its velocity at the contact \[m/s\] (common frame).
        velocity: Vector3<f64>,
    },
    /// The rigid body `bodies[index]`, touched at `point` \[m\] (common
    /// frame): it takes the reaction.
    Body {
        /// Index into the bodies passed to [`ContactSolver::resolve_many`].
        index: usize,
        /// Where the contact acts on it \[m\] (common frame).
        point: Vector3<f64>,
    },
    /// The cross-section at arc length `s` \[m\] of the tube `tubes[index]`
    /// (another tube, or the same one for self-contact): it takes the
    /// reaction.
    Tube {
        /// Index into the tubes passed to [`ContactSolver::resolve_many`].
        index: usize,
        /// Arc length of its section \[m\].
        s: f64,
        /// Where on its cross-section the contact is: `radius` \[m\] from
        /// its axis along the contact's normal (its outer radius `b` for its
        /// outer wall, minus its inner radius `a` for its lumen's wall), the
        /// lever arm of friction's torque on it.
        radius: f64,
    },
}

impl Obstacle {
    /// A fixed obstacle at rest.
    pub const FIXED: Self = Self::Fixed {
        velocity: Vector3::new(0.0, 0.0, 0.0),
    };
}

/// One cross-section in contact after a step (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Which tube the section belongs to (index into the tubes passed to
    /// [`ContactSolver::resolve_many`]; 0 for [`ContactSolver::resolve`]).
    pub tube: usize,
    /// Arc length of the section \[m\].
    pub s: f64,
    /// The unit direction the section must move relative to the other side
    /// (the obstacle's outward normal), in the common frame.
    pub normal: Vector3<f64>,
    /// How far the section's ball overlaps the other side along `normal`
    /// \[m\] (> 0 overlapping; ≤ 0: touching or near, velocity pass only).
    pub depth: f64,
    /// Coulomb friction coefficient `μ ≥ 0`.
    pub friction: f64,
    /// The displacement over the step of the section's contact point (on
    /// its surface, `b` from the axis against `normal`: the axis' motion
    /// plus the section's turn `ΔΘ × (−b n)` for models whose contacts turn
    /// it) relative to the other side's \[m\]: the slip, cancelled while
    /// it sticks.
    pub motion: Vector3<f64>,
    /// Coefficient of restitution `e ∈ [0, 1]` (0: the approach velocity is
    /// taken out; `e`: reversed by `e` above the solver's threshold).
    pub restitution: f64,
    /// What is on the other side.
    pub other: Obstacle,
}

impl Contact {
    /// A frictionless, inelastic contact of tube 0 with a fixed obstacle.
    pub fn new(s: f64, normal: Vector3<f64>, depth: f64) -> Self {
        Self {
            tube: 0,
            s,
            normal,
            depth,
            friction: 0.0,
            motion: Vector3::zeros(),
            restitution: 0.0,
            other: Obstacle::FIXED,
        }
    }

    /// With friction `μ` and the section's motion over the step relative to
    /// the other side \[m\].
    pub fn with_friction(mut self, friction: f64, motion: Vector3<f64>) -> Self {
        self.friction = friction;
        self.motion = motion;
        self
    }

    /// Of tube `tube` (index into the tubes of
    /// [`ContactSolver::resolve_many`]).
    pub fn on_tube(mut self, tube: usize) -> Self {
        self.tube = tube;
        self
    }

    /// Against `other`.
    pub fn against(mut self, other: Obstacle) -> Self {
        self.other = other;
        self
    }

    /// With restitution `e`.
    pub fn with_restitution(mut self, restitution: f64) -> Self {
        self.restitution = restitution;
        self
    }
}

/// A tube taking part in a contact solve: its model and the rotation from
/// the model's frame to the common frame the contacts are given in.
pub struct ContactTube<'a> {
    /// The model, just stepped.
    pub model: &'a mut dyn TubeModel,
    /// Common frame from the model's frame.
    pub rotation: UnitQuaternion<f64>,
    /// A stable identity across calls (an entity's bits, say): the solver
    /// keeps each tube's compliance columns `A⁻¹ (φ(s) ⊗ e_d)` per section
    /// `s` while the model's factorisation stays the same
    /// ([`TubeModel::factorisation_epoch`]), so a resting tube's contacts
    /// cost no solves after the first steps. Give every model instance its
    /// own key (default 0; a model rebuilt in place restarts its epochs, so
    /// it needs a new key).
    pub key: u64,
}

impl<'a> ContactTube<'a> {
    /// A tube whose frame is the common frame, key 0.
    pub fn new(model: &'a mut dyn TubeModel) -> Self {
        Self {
            model,
            rotation: UnitQuaternion::identity(),
            key: 0,
        }
    }

    /// With a stable identity for the column cache (see
    /// [`ContactTube::key`]).
    pub fn with_key(mut self, key: u64) -> Self {
        self.key = key;
        self
    }

    /// With the rotation from the model's frame to the common frame.
    pub fn with_rotation(mut self, rotation: UnitQuaternion<f64>) -> Self {
        self.rotation = rotation;
        self
    }
}

/// A rigid body touched by tubes (a dynamic rapier body): its inverse mass
/// and inertia, its state at the end of the step (after its own solver
/// moved it), and, after [`ContactSolver::resolve_many`], the correction the
/// contacts make to it. An inverse mass and inertia of zero make it a
/// kinematic body (moved, not pushed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactBody {
    /// `1 / mass` \[1/kg\] (≥ 0).
    pub inverse_mass: f64,
    /// Inverse inertia tensor about the centre of mass \[1/(kg·m²)\],
    /// common frame.
    pub inverse_inertia: Matrix3<f64>,
    /// Centre of mass \[m\].
    pub center: Vector3<f64>,
    /// Velocity of the centre of mass \[m/s\].
    pub velocity: Vector3<f64>,
    /// Angular velocity \[rad/s\].
    pub angular_velocity: Vector3<f64>,
    /// Written by the solve: what the contacts do to the body.
    pub correction: BodyCorrection,
}

impl ContactBody {
    /// A body of `mass` \[kg\] and inertia tensor `inertia` \[kg·m²\] (about
    /// its centre of mass, common frame) at `center` \[m\], moving at
    /// `velocity` \[m/s\] and `angular_velocity` \[rad/s\]. An inertia that
    /// does not invert (a point mass) takes no angular correction.
    pub fn new(
        mass: f64,
        inertia: Matrix3<f64>,
        center: Vector3<f64>,
        velocity: Vector3<f64>,
        angular_velocity: Vector3<f64>,
    ) -> Self {
        Self {
            inverse_mass: if mass > 0.0 { 1.0 / mass } else { 0.0 },
            inverse_inertia: inertia.try_inverse().unwrap_or_else(Matrix3::zeros),
            center,
            velocity,
            angular_velocity,
            correction: BodyCorrection::default(),
        }
    }

    /// The velocity of the body's material point at `point` \[m/s\].
    pub fn velocity_at(&self, point: Vector3<f64>) -> Vector3<f64> {
        self.velocity + self.angular_velocity.cross(&(point - self.center))
    }
}

/// What a contact solve does to a [`ContactBody`] (common frame).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyCorrection {
    /// Move the centre of mass by this \[m\].
    pub translation: Vector3<f64>,
    /// Turn about the centre of mass by this rotation vector \[rad\].
    pub rotation: Vector3<f64>,
    /// Add this to the velocity \[m/s\].
    pub velocity: Vector3<f64>,
    /// Add this to the angular velocity \[rad/s\].
    pub angular_velocity: Vector3<f64>,
    /// The tubes' impulse on the body over the velocity pass \[N·s\].
    pub impulse: Vector3<f64>,
}

/// What a [`ContactSolver::resolve`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactReport {
    /// Contacts that pushed (positive normal multiplier in either pass).
    pub active: usize,
    /// Largest overlap left after the position pass \[m\] (its
    /// Gauss-Seidel residual).
    pub residual_depth: f64,
}

/// One constraint row: which contact, its direction, what it asks for.
#[derive(Clone, Copy, Debug)]
struct Row {
    contact: usize,
    dir: Vector3<f64>,
    /// Normal row (`true`) or tangent row of the contact's normal row `normal`.
    is_normal: bool,
    normal: usize,
}

/// One side of a row on a tube: its Jacobian `jac[slot]` and column
/// `cols[slot]`, nonzero on the position rows of `element` only.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TubeEnd {
    pub(crate) tube: usize,
    pub(crate) element: usize,
    pub(crate) slot: usize,
}

/// `Σ J_a · A⁻¹ J_bᵀ` over the tubes two rows share: their ends' Jacobians
/// and compliance columns (slots into `jac` and `cols`).
pub(crate) fn shared_compliance(
    a: &[Option<TubeEnd>; 2],
    b: &[Option<TubeEnd>; 2],
    jac: &[DofVector],
    cols: &[DofVector],
) -> f64 {
    let mut w = 0.0;
    for ea in a.iter().flatten() {
        for eb in b.iter().flatten() {
            if ea.tube == eb.tube {
                w += dot_element(&jac[ea.slot], &cols[eb.slot], ea.element);
            }
        }
    }
    w
}

/// The side of a row on a rigid body: `[linear; angular]` Jacobian.
#[derive(Clone, Copy, Debug)]
struct BodyEnd {
    body: usize,
    jac: [Vector3<f64>; 2],
}

/// One tube's cached compliance columns (see [`ContactTube::key`]).
#[derive(Clone, Debug, Default)]
struct ColumnCache {
    key: u64,
    epoch: u64,
    elements: usize,
    /// The epoch was the same at the last call: columns are worth keeping.
    stable: bool,
    /// Last call that used this tube.
    used: u64,
    /// Per section (`s` bits): the call that last used it and
    /// `A⁻¹ (φ(s) ⊗ e_d)` for `d = x, y, z` (model frame) on the position
    /// field, and on the rotation field once a friction row needed them.
    columns: HashMap<u64, CachedColumns>,
}

/// A section's cached columns: last call used, position field's, rotation
/// field's.
type CachedColumns = (u64, [DofVector; 3], Option<[DofVector; 3]>);

/// Calls an unused section's columns (or an unused tube's cache) survive.
const CACHE_CALLS: u64 = 8;

/// Resolves contacts after each step; keeps its scratch between calls.
#[derive(Clone, Debug)]
pub struct ContactSolver {
    /// Projected Gauss-Seidel sweeps per pass (default 100; many contacts
    /// on few elements are redundant and converge slowly).
    pub iterations: usize,
    /// Approach speeds \[m/s\] below which a contact is inelastic whatever
    /// its restitution (default 0.1 m/s: a body resting on a tube gains
    /// `g dt` a step and must not bounce on it; raise it to a few `g dt`).
    pub restitution_threshold: f64,
    rows: Vec<Row>,
    ends: Vec<[Option<TubeEnd>; 2]>,
    body_ends: Vec<Option<BodyEnd>>,
    jac: Vec<DofVector>,
    cols: Vec<DofVector>,
    w: Vec<f64>,
    lambda: Vec<f64>,
    target: Vec<f64>,
    dx: Vec<DofVector>,
    dv: Vec<DofVector>,
    held: Vec<Vec<bool>>,
    active: Vec<bool>,
    island: Vec<usize>,
    order: Vec<usize>,
    applied: Vec<usize>,
    caches: Vec<ColumnCache>,
    /// For each tube of the current call, its cache's index.
    cache_of: Vec<usize>,
    call: u64,
    /// Bumped whenever `w` is rebuilt (the factor below belongs to one).
    w_version: u64,
    factors: [RowFactor; 2],
    factor_uses: u64,
    row_scratch: solve::RowScratch,
}

/// The last Cholesky factor of a set of `W`'s rows.
#[derive(Clone, Debug, Default)]
struct RowFactor {
    version: u64,
    rows: Vec<usize>,
    l: Vec<f64>,
    ok: bool,
    /// When it was last used (the older of the two is replaced).
    used: u64,
}

impl Default for ContactSolver {
    fn default() -> Self {
        Self {
            iterations: 100,
            restitution_threshold: 0.1,
            rows: Vec::new(),
            ends: Vec::new(),
            body_ends: Vec::new(),
            jac: Vec::new(),
            cols: Vec::new(),
            w: Vec::new(),
            lambda: Vec::new(),
            target: Vec::new(),
            dx: Vec::new(),
            dv: Vec::new(),
            held: Vec::new(),
            active: Vec::new(),
            island: Vec::new(),
            order: Vec::new(),
            applied: Vec::new(),
            caches: Vec::new(),
            cache_of: Vec::new(),
            call: 0,
            w_version: 0,
            factors: Default::default(),
            factor_uses: 0,
            row_scratch: Default::default(),
        }
    }
}

/// Two unit vectors spanning the plane across `n`.
fn tangents(n: Vector3<f64>) -> [Vector3<f64>; 2] {
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = n.cross(&a).normalize();
    [t1, n.cross(&t1)]
}

fn invalid(field: &'static str, value: f64, reason: &'static str) -> TubeError {
    TubeError::InvalidParameter {
        field,
        value,
        reason,
    }
}

/// How far a contact normal's norm may be from 1 (it is normalised).
const NORMAL_TOLERANCE: f64 = 1e-3;

/// Check one contact against the tubes and bodies it names.
fn check_contact(c: &Contact, tubes: &[ContactTube<'_>], bodies: usize) -> Result<()> {
    check_finite("contact", &[c.s, c.depth, c.friction, c.restitution])?;
    check_finite("contact", c.normal.as_slice())?;
    check_finite("contact", c.motion.as_slice())?;
    let Some(own) = tubes.get(c.tube) else {
        return Err(invalid(
            "contact tube",
            c.tube as f64,
            "names a tube that is not in the solve",
        ));
    };
    own.model.spec().locate(c.s)?;
    // A normal computed in f32 (a collision engine's) is unit to about
    // 1e-6; it is used normalised. Far from unit it is a wrong normal.
    if (c.normal.norm() - 1.0).abs() > NORMAL_TOLERANCE {
        return Err(invalid(
            "contact",
            c.normal.norm(),
            "needs a unit normal (norm within 1e-3 of 1)",
        ));
    }
    if c.friction < 0.0 {
        return Err(invalid(
            "contact",
            c.friction,
            "needs a friction coefficient >= 0",
        ));
    }
    if !(0.0..=1.0).contains(&c.restitution) {
        return Err(invalid(
            "contact",
            c.restitution,
            "needs a restitution in [0, 1]",
        ));
    }
    match c.other {
        Obstacle::Fixed { velocity } => check_finite("contact", velocity.as_slice()),
        Obstacle::Body { index, point } => {
            check_finite("contact", point.as_slice())?;
            if index >= bodies {
                return Err(invalid(
                    "contact body",
                    index as f64,
                    "names a body that is not in the solve",
                ));
            }
            Ok(())
        }
        Obstacle::Tube { index, s, radius } => {
            check_finite("contact", &[radius])?;
            let Some(other) = tubes.get(index) else {
                return Err(invalid(
                    "contact tube",
                    index as f64,
                    "names a tube that is not in the solve",
                ));
            };
            other.model.spec().locate(s).map(|_| ())
        }
    }
}

fn check_body(b: &ContactBody) -> Result<()> {
    check_finite("contact body", &[b.inverse_mass])?;
    check_finite("contact body", b.inverse_inertia.as_slice())?;
    check_finite("contact body", b.center.as_slice())?;
    check_finite("contact body", b.velocity.as_slice())?;
    check_finite("contact body", b.angular_velocity.as_slice())?;
    if b.inverse_mass < 0.0 {
        return Err(invalid(
            "contact body",
            b.inverse_mass,
            "needs an inverse mass >= 0",
        ));
    }
    Ok(())
}

/// The root of `i` in a union-find forest (path halving).
fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Reuse `v` as zeros for a tube of `elements` elements.
pub(crate) fn zero_for(v: &mut DofVector, elements: usize) {
    if v.position.len() != 3 * (elements + 1) {
        *v = DofVector::zeros(elements);
    } else {
        v.position.iter_mut().for_each(|r| *r = [0.0; 3]);
        v.rotation.iter_mut().for_each(|r| *r = [0.0; 3]);
    }
}

/// Which DOF rows the supports of `spec` hold: position rows, then
/// rotation rows (`3 (Nelt + 1)` each), `true` where held.
pub(crate) fn held_rows(spec: &crate::spec::TubeSpec, held: &mut Vec<bool>) {
    let rows = 3 * (spec.elements + 1);
    held.clear();
    held.resize(2 * rows, false);
    for s in &spec.supports {
        let orders = if s.kind == SupportKind::PaperClamp {
            3
        } else {
            1
        };
        for (f, field) in [Field::Position, Field::Rotation].into_iter().enumerate() {
            if s.holds.holds(field) {
                for k in 0..orders {
                    held[f * rows + 3 * s.node + k] = true;
                }
            }
        }
    }
}

/// `out += w col`, both fields.
pub(crate) fn add_scaled(out: &mut DofVector, w: f64, col: &DofVector) {
    let fields = [
        (&mut out.position, &col.position),
        (&mut out.rotation, &col.rotation),
    ];
    for (o, c) in fields {
        for (o, c) in o.iter_mut().zip(c) {
            for k in 0..3 {
                o[k] += w * c[k];
            }
        }
    }
}

/// `a · b` over the rows (both fields) of one element.
pub(crate) fn dot_element(a: &DofVector, b: &DofVector, element: usize) -> f64 {
    let rows = 3 * element..3 * element + 6;
    let dot = |x: &[[f64; 3]], y: &[[f64; 3]]| -> f64 {
        x.iter()
            .zip(y)
            .map(|(x, y)| x[0] * y[0] + x[1] * y[1] + x[2] * y[2])
            .sum()
    };
    dot(&a.position[rows.clone()], &b.position[rows.clone()])
        + dot(&a.rotation[rows.clone()], &b.rotation[rows])
}

impl ContactSolver {
    /// Move `model` (just stepped) out of `contacts` (all of tube 0, against
    /// fixed obstacles, in the model's frame) and take out the velocities
    /// into them. An empty list costs nothing. The solver keeps the model's
    /// compliance columns between calls (key 0, see [`ContactTube::key`]):
    /// use one solver per model.
    pub fn resolve(
        &mut self,
        model: &mut dyn TubeModel,
        contacts: &[Contact],
    ) -> Result<ContactReport> {
        let mut tubes = [ContactTube::new(model)];
        self.resolve_many(&mut tubes, &mut [], contacts)
    }

    /// Resolve contacts between several tubes, rigid bodies and fixed
    /// obstacles (every vector in the common frame; see the module docs).
    /// Every tube's model has just stepped; each body's correction is
    /// written (zero when it touches nothing). Contacts that share no tube
    /// or body are solved apart. Nothing moves when a contact or body is
    /// invalid (typed error).
    pub fn resolve_many(
        &mut self,
        tubes: &mut [ContactTube<'_>],
        bodies: &mut [ContactBody],
        contacts: &[Contact],
    ) -> Result<ContactReport> {
        for b in bodies.iter_mut() {
            check_body(b)?;
            b.correction = BodyCorrection::default();
        }
        self.active.clear();
        if contacts.is_empty() {
            return Ok(ContactReport::default());
        }
        for c in contacts {
            check_contact(c, tubes, bodies.len())?;
        }
        // Held rows take no correction: position rows, then rotation rows.
        self.held.resize_with(tubes.len(), Vec::new);
        for (held, tube) in self.held.iter_mut().zip(tubes.iter()) {
            held_rows(tube.model.spec(), held);
        }
        self.active.resize(contacts.len(), false);
        self.update_caches(tubes);
        // Islands: tubes then bodies, joined by the contacts between them.
        let (nt, nb) = (tubes.len(), bodies.len());
        let mut parent = std::mem::take(&mut self.island);
        parent.clear();
        parent.extend(0..nt + nb);
        for c in contacts {
            let other = match c.other {
                Obstacle::Fixed { .. } => continue,
                Obstacle::Body { index, .. } => nt + index,
                Obstacle::Tube { index, .. } => index,
            };
            let (a, b) = (root(&mut parent, c.tube), root(&mut parent, other));
            parent[a] = b;
        }
        let mut order = std::mem::take(&mut self.order);
        order.clear();
        order.extend(0..contacts.len());
        order.sort_by_key(|&i| root(&mut parent, contacts[i].tube));
        let mut report = ContactReport::default();
        let mut result = Ok(());
        let mut start = 0;
        while start < order.len() && result.is_ok() {
            let island = root(&mut parent, contacts[order[start]].tube);
            let mut end = start;
            while end < order.len() && root(&mut parent, contacts[order[end]].tube) == island {
                end += 1;
            }
            result = self
                .solve_island(tubes, bodies, contacts, &order[start..end])
                .map(|r| {
                    report.active += r.active;
                    report.residual_depth = report.residual_depth.max(r.residual_depth);
                });
            start = end;
        }
        self.island = parent;
        self.order = order;
        result.map(|()| report)
    }

    /// Find each tube's column cache by key; drop columns whose
    /// factorisation changed and caches or sections unused for a while.
    fn update_caches(&mut self, tubes: &[ContactTube<'_>]) {
        self.call += 1;
        let call = self.call;
        self.caches.retain(|c| c.used + CACHE_CALLS >= call);
        self.cache_of.clear();
        for tube in tubes {
            let (epoch, elements) = (tube.model.factorisation_epoch(), tube.model.spec().elements);
            let (index, new) = match self.caches.iter().position(|c| c.key == tube.key) {
                Some(i) => (i, false),
                None => {
                    self.caches.push(ColumnCache {
                        key: tube.key,
                        epoch,
                        elements,
                        ..ColumnCache::default()
                    });
                    (self.caches.len() - 1, true)
                }
            };
            let cache = &mut self.caches[index];
            if cache.used == call {
                // Two tubes of this call share a key: neither is cached.
                cache.stable = false;
                cache.columns.clear();
                self.cache_of.push(usize::MAX);
                continue;
            }
            if !new && cache.epoch == epoch && cache.elements == elements && cache.used + 1 >= call
            {
                cache.stable = true;
                cache
                    .columns
                    .retain(|_, (used, ..)| *used + CACHE_CALLS >= call);
            } else {
                // A new factorisation (or a first look): per-row solves
                // this call, columns kept from the next one on.
                cache.stable = false;
                cache.columns.clear();
                (cache.epoch, cache.elements) = (epoch, elements);
            }
            cache.used = call;
            self.cache_of.push(index);
        }
    }

    /// Whether each contact of the last solve pushed (positive normal
    /// multiplier in either pass), in the order given.
    pub fn pushed(&self) -> &[bool] {
        &self.active
    }

    /// Build the island's rows, Jacobians, columns and `W`.
    fn build_rows(
        &mut self,
        tubes: &[ContactTube<'_>],
        bodies: &[ContactBody],
        contacts: &[Contact],
        island: &[usize],
    ) -> Result<()> {
        self.rows.clear();
        for &i in island {
            let c = &contacts[i];
            let unit = c.normal.normalize();
            let normal = self.rows.len();
            self.rows.push(Row {
                contact: i,
                dir: unit,
                is_normal: true,
                normal,
            });
            if c.friction > 0.0 {
                for t in tangents(unit) {
                    self.rows.push(Row {
                        contact: i,
                        dir: t,
                        is_normal: false,
                        normal,
                    });
                }
            }
        }
        let m = self.rows.len();
        self.ends.clear();
        self.body_ends.clear();
        while self.jac.len() < 2 * m {
            self.jac.push(DofVector::zeros(1));
            self.cols.push(DofVector::zeros(1));
        }
        for r in 0..m {
            let row = self.rows[r];
            let c = &contacts[row.contact];
            let mut sides = [(c.tube, c.s, 1.0), (usize::MAX, 0.0, 0.0)];
            let mut body = None;
            match c.other {
                Obstacle::Fixed { .. } => {}
                Obstacle::Tube { index, s, .. } => sides[1] = (index, s, -1.0),
                Obstacle::Body { index, point } => {
                    let arm = point - bodies[index].center;
                    body = Some(BodyEnd {
                        body: index,
                        jac: [-row.dir, -arm.cross(&row.dir)],
                    });
                }
            }
            self.body_ends.push(body);
            let mut ends = [None; 2];
            for (side, (tube, s, sign)) in sides.into_iter().enumerate() {
                if tube == usize::MAX {
                    continue;
                }
                let slot = 2 * r + side;
                let model = &*tubes[tube].model;
                let cfg = model.spec();
                let (element, xi) = cfg.locate(s)?;
                let to_local = |v: Vector3<f64>| tubes[tube].rotation.inverse_transform_vector(&v);
                let dir = to_local(row.dir) * sign;
                // A friction row acts at the section's surface, `arm` from
                // its axis: its torque `arm × f` turns the section (rolling,
                // twist) in the models whose corrections turn it.
                let c = &contacts[row.contact];
                let arm = match (side, c.other) {
                    (1, Obstacle::Tube { radius, .. }) => c.normal.normalize() * radius,
                    _ => -c.normal.normalize() * model.spec().outer_radius(),
                };
                let turn = if row.is_normal || !model.corrects_rotation() {
                    Vector3::zeros()
                } else {
                    to_local(arm.cross(&row.dir)) * sign
                };
                let rows = 3 * (cfg.elements + 1);
                let held = &self.held[tube];
                let jac = &mut self.jac[slot];
                zero_for(jac, cfg.elements);
                for (k, phi) in basis::values(xi).into_iter().enumerate() {
                    let dof = 3 * element + k;
                    if !held[dof] {
                        jac.position[dof] = (dir * phi).into();
                    }
                    if !held[rows + dof] {
                        jac.rotation[dof] = (turn * phi).into();
                    }
                }
                let cached = self.cache_of[tube];
                if cached != usize::MAX && self.caches[cached].stable {
                    let cache = &mut self.caches[cached];
                    // Σ_d w_d A⁻¹ (φ(s) ⊗ e_d) from the cached columns (the
                    // rotation field's only for friction rows that turn).
                    let call = self.call;
                    let unit = |field: usize, d: usize| {
                        let mut v = DofVector::zeros(cfg.elements);
                        for (k, phi) in basis::values(xi).into_iter().enumerate() {
                            let dof = 3 * element + k;
                            if !held[field * rows + dof] {
                                let out = if field == 0 {
                                    &mut v.position
                                } else {
                                    &mut v.rotation
                                };
                                out[dof][d] = phi;
                            }
                        }
                        model.solve_tangent(&mut v).map(|()| v)
                    };
                    let entry = match cache.columns.entry(s.to_bits()) {
                        std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
                        std::collections::hash_map::Entry::Vacant(e) => {
                            e.insert((call, [unit(0, 0)?, unit(0, 1)?, unit(0, 2)?], None))
                        }
                    };
                    entry.0 = call;
                    if turn != Vector3::zeros() && entry.2.is_none() {
                        entry.2 = Some([unit(1, 0)?, unit(1, 1)?, unit(1, 2)?]);
                    }
                    let out = &mut self.cols[slot];
                    zero_for(out, cfg.elements);
                    let weighted = entry
                        .1
                        .iter()
                        .zip(dir.iter())
                        .chain(entry.2.iter().flatten().zip(turn.iter()));
                    for (col, &w) in weighted {
                        if w != 0.0 {
                            add_scaled(out, w, col);
                        }
                    }
                } else {
                    self.cols[slot].clone_from(jac);
                    model.solve_tangent(&mut self.cols[slot])?;
                }
                ends[side] = Some(TubeEnd {
                    tube,
                    element,
                    slot,
                });
            }
            self.ends.push(ends);
        }
        // W = J A⁻¹ Jᵀ + J_b M⁻¹ J_bᵀ over the shared tubes and bodies.
        self.w_version += 1;
        self.w.clear();
        self.w.resize(m * m, 0.0);
        // (Symmetric: each pair once. The cached columns make J A⁻¹ Jᵀ
        // symmetric only to round-off; mirroring keeps W exactly so.)
        for a in 0..m {
            for b in a..m {
                let mut w = shared_compliance(&self.ends[a], &self.ends[b], &self.jac, &self.cols);
                if let (Some(ba), Some(bb)) = (self.body_ends[a], self.body_ends[b])
                    && ba.body == bb.body
                {
                    let body = &bodies[ba.body];
                    w += body.inverse_mass * ba.jac[0].dot(&bb.jac[0])
                        + ba.jac[1].dot(&(body.inverse_inertia * bb.jac[1]));
                }
                self.w[a * m + b] = w;
                self.w[b * m + a] = w;
            }
        }
        Ok(())
    }

    /// The relative velocity along row `r` (the section's minus the other
    /// side's).
    fn row_velocity(
        &self,
        tubes: &[ContactTube<'_>],
        bodies: &[ContactBody],
        contacts: &[Contact],
        r: usize,
    ) -> Result<f64> {
        let row = self.rows[r];
        let mut v = 0.0;
        for e in self.ends[r].iter().flatten() {
            let model = &*tubes[e.tube].model;
            let h = model.spec().element_length();
            v += velocity_along(model, &self.jac[e.slot], e.element, h)?;
        }
        if let Some(b) = self.body_ends[r] {
            let body = &bodies[b.body];
            v += b.jac[0].dot(&body.velocity) + b.jac[1].dot(&body.angular_velocity);
        }
        if let Obstacle::Fixed { velocity } = contacts[row.contact].other {
            v -= row.dir.dot(&velocity);
        }
        Ok(v)
    }

    fn solve_island(
        &mut self,
        tubes: &mut [ContactTube<'_>],
        bodies: &mut [ContactBody],
        contacts: &[Contact],
        island: &[usize],
    ) -> Result<ContactReport> {
        self.build_rows(tubes, bodies, contacts, island)?;
        let m = self.rows.len();
        // Position pass: overlap out, slip cancelled within the cone.
        self.target.clear();
        for row in &self.rows {
            let c = &contacts[row.contact];
            self.target.push(if row.is_normal {
                c.depth
            } else {
                -c.motion.dot(&row.dir)
            });
        }
        let mut active = std::mem::take(&mut self.active);
        self.project(contacts)?;
        for (r, row) in self.rows.iter().enumerate() {
            if row.is_normal && self.lambda[r] > 0.0 {
                active[row.contact] = true;
            }
        }
        let residual_depth = (0..m)
            .filter(|&r| self.rows[r].is_normal)
            .map(|r| {
                self.target[r]
                    - (0..m)
                        .map(|b| self.w[r * m + b] * self.lambda[b])
                        .sum::<f64>()
            })
            .fold(0.0_f64, f64::max);
        self.combine(tubes, bodies, false);
        // Velocity pass on the contacts that push or overlap: no approach
        // (or `e` of it reversed), no sliding within the cone.
        self.target.clear();
        for r in 0..m {
            let row = self.rows[r];
            let c = &contacts[row.contact];
            let touching = active[row.contact] || c.depth > 0.0;
            let v = self.row_velocity(tubes, bodies, contacts, r)?;
            let bounce = if row.is_normal && v < -self.restitution_threshold {
                c.restitution
            } else {
                0.0
            };
            self.target.push(if touching {
                -(1.0 + bounce) * v
            } else {
                f64::NEG_INFINITY
            });
        }
        self.project(contacts)?;
        for (r, row) in self.rows.iter().enumerate() {
            if row.is_normal && self.lambda[r] > 0.0 {
                active[row.contact] = true;
            }
        }
        self.combine(tubes, bodies, true);
        let count = island.iter().filter(|&&i| active[i]).count();
        self.active = active;
        // Apply: every tube of the island, then its bodies (already written).
        self.applied.clear();
        for ends in &self.ends {
            for e in ends.iter().flatten() {
                if !self.applied.contains(&e.tube) {
                    self.applied.push(e.tube);
                    tubes[e.tube]
                        .model
                        .correct_state(&self.dx[e.tube], &self.dv[e.tube])?;
                }
            }
        }
        Ok(ContactReport {
            active: count,
            residual_depth,
        })
    }

    /// `Σ λ_r A⁻¹ J_rᵀ` into each tube's `dx` (or `dv`), `Σ λ_r M⁻¹ J_rᵀ`
    /// into each body's correction.
    fn combine(&mut self, tubes: &[ContactTube<'_>], bodies: &mut [ContactBody], velocity: bool) {
        let out = if velocity { &mut self.dv } else { &mut self.dx };
        out.resize_with(tubes.len(), || DofVector::zeros(1));
        for ends in &self.ends {
            for e in ends.iter().flatten() {
                zero_for(&mut out[e.tube], tubes[e.tube].model.spec().elements);
            }
        }
        for b in self.body_ends.iter().flatten() {
            let c = &mut bodies[b.body].correction;
            if velocity {
                (c.velocity, c.angular_velocity, c.impulse) = Default::default();
            } else {
                (c.translation, c.rotation) = Default::default();
            }
        }
        for (r, ends) in self.ends.iter().enumerate() {
            let l = self.lambda[r];
            if l == 0.0 {
                continue;
            }
            for e in ends.iter().flatten() {
                add_scaled(&mut out[e.tube], l, &self.cols[e.slot]);
            }
            if let Some(b) = self.body_ends[r] {
                let body = &mut bodies[b.body];
                let linear = body.inverse_mass * l * b.jac[0];
                let angular = body.inverse_inertia * (l * b.jac[1]);
                let c = &mut body.correction;
                if velocity {
                    c.velocity += linear;
                    c.angular_velocity += angular;
                    c.impulse += l * b.jac[0];
                } else {
                    c.translation += linear;
                    c.rotation += angular;
                }
            }
        }
    }
}

/// `J v` over one element's rows: the row's velocity from the model's
/// nodal velocities (scaled rows: value, `h d/ds`, `h² d²/ds²`; the
/// rotation rows' angular velocity, for friction rows that turn).
fn velocity_along(model: &dyn TubeModel, jac: &DofVector, element: usize, h: f64) -> Result<f64> {
    let mut v = 0.0;
    for (field, rows) in [
        (Field::Position, &jac.position),
        (Field::Rotation, &jac.rotation),
    ] {
        for node in element..element + 2 {
            let rows = &rows[3 * node..3 * node + 3];
            if rows.iter().all(|r| *r == [0.0; 3]) {
                continue;
            }
            let d = model.node_velocity(field, node)?;
            for (r, val) in rows.iter().zip([d.value, d.d1 * h, d.d2 * (h * h)]) {
                v += r[0] * val.x + r[1] * val.y + r[2] * val.z;
            }
        }
    }
    Ok(v)
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod coupled_tests;
