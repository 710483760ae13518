//! Joints: a tube's point at any arc length held at a moving pose, or to a
//! point of another tube (a clip along a cable, a rope tied to a rope, a
//! guidewire locked in its catheter's hub), as a ball (position) or a weld
//! (position and section frame).
//!
//! A support holds a node; a joint holds any `s`, between nodes too, by
//! two means that each fix what the other cannot (every model takes balls
//! and welds, to a pose or to another tube of any model):
//!
//! 1. **A load carried from step to step.** Before a step the joint's last
//!    force and torque act on the tube at `s` as point loads (and, opposite,
//!    on the other tube): at rest, or moving steadily, they are the joint's
//!    reaction and the free step already keeps the point where it is held.
//! 2. **A projection after the step.** What the step still left between
//!    the point and its target is taken out along the rows `J` of the
//!    point's position (and rotation) through the tubes' own compliance,
//!    `W = J A⁻¹ Jᵀ` (the step matrices' current factorisations, as for
//!    contacts, [`crate::contact`]), scaled by how the step answers a load
//!    ([`crate::model::LoadResponse`]): the multipliers are the change of
//!    the joint's force at the step's end that makes the step end on
//!    target, and the state is moved to that step's end, its velocity and
//!    acceleration with it. The tube's loads and the carried load gain
//!    that force's carried share (`LoadResponse`): in the trapezoidal and
//!    midpoint rules ½, the step's mean, the force it moved under, so a
//!    held point's load cannot alternate about its reaction in those
//!    rules' neutral period-two mode. For the linear models this is the exact constrained
//!    step, for the rods its linearisation at the step's end. Then the
//!    held rows' velocities are set to their targets' through the same `W`
//!    (the velocity constraint: without it the trapezoidal and midpoint
//!    rules ring a held point between twice its target's speed and none,
//!    and its load grows step to step). So the carried load
//!    converges to the reaction and the projections to nothing: the
//!    reported load is the force the joint exerts, what a haptic handle
//!    reads.
//!
//! Rows a support holds take no correction (a joint on a held node is
//! the support's: its rows drop out of `W`, and so does any row `W` cannot
//! move). Where a section's bending follows its axis (the Euler-Bernoulli
//! beam, the Kirchhoff rod and the cable,
//! [`crate::Model::sections_follow_axis`]) the rotation rows turn it
//! through the axis' tangent and its twist; in the paper's model and
//! Timoshenko's they act on the rotation field `Θ`, in the shearable rod
//! on its director and twist (a turn about the director as it is now). A rod's
//! section is compared with its target frame to frame; a linear model's
//! by its rotation vector `Θ`, the coordinate its equations are linear in,
//! so a joint holds it as those equations do at any amplitude. A rod
//! takes a force as the step's mean and a torque at its end, which makes
//! its `W` unsymmetric (solved by LU). Two tubes joined carry one load,
//! equal and opposite on each, at the smaller of their shares: carried
//! at each tube's own, the two loads would drift apart by their shares'
//! ratio wherever the joint alone does not fix them (a wire hanging from
//! a catheter put twice its weight on the catheter).
//!
//! After [`JointSolver::resolve`] a tube's loads include its joints' (the
//! state is the step's end under them): clear them before the next step's
//! loads, as [`JointSolver::apply_loads`] expects.
//!
//! Trade-off: the rods' correction is linear, so a large gap (a target
//! jumping) is closed to the tangent's accuracy in one step and exactly in
//! the next few; contacts solved after the joints may move a
//! held point (a clip pushed by an obstacle), which the next step's
//! projection puts back.
//!
//! ```
//! use nalgebra::{Rotation3, Vector3};
//! use tube_spline::joint::{Joint, JointSolver, JointTube};
//! use tube_spline::{Holds, Model, Material, Support, SupportKind, TubeModel, TubeSpec};
//!
//! // A 1 m cable clamped at s = 0, its point at s = 0.7 (between nodes)
//! // held where it starts.
//! let mut spec = TubeSpec::cable(1.0, 0.005, Material::NYLON_12, 5);
//! spec.supports = vec![Support { node: 0, kind: SupportKind::Fixed, holds: Holds::Both }];
//! let mut tube = spec.build().unwrap();
//! let mut joints = [Joint::ball(0, 0.7, tube.position_at(0.7).unwrap())];
//! let mut solver = JointSolver::default();
//! let g = Vector3::new(0.0, -9.81, 0.0) * tube.spec().mass_per_length();
//! for _ in 0..200 {
//!     tube.clear_loads();
//!     tube.set_force_density(g).unwrap();
//!     let mut tubes = [JointTube::new(&mut *tube)];
//!     JointSolver::apply_loads(&mut tubes, &joints).unwrap();
//!     tubes[0].model.step().unwrap();
//!     solver.resolve(&mut tubes, &mut joints).unwrap();
//! }
//! let held = tube.position_at(0.7).unwrap();
//! assert!((held - Vector3::new(0.7, 0.0, 0.0)).norm() < 1e-9);
//! // It carries a share of the weight: upward, below the whole weight.
//! let up = joints[0].load.force.y;
//! assert!(up > 0.0 && up < 9.81 * tube.spec().mass_per_length());
//! ```

use crate::basis;
use crate::contact::{TubeEnd as RowEnd, add_scaled, shared_compliance, zero_for};
use crate::error::{Result, TubeError, check_finite};
use crate::model::{DofVector, TubeModel};
use nalgebra::{Isometry3, Rotation3, Vector3};

#[cfg(test)]
mod tests;

/// A tube taking part in a joint solve: its model and its placement (the
/// model's frame in the common frame the joints are given in).
pub struct JointTube<'a> {
    /// The model (just stepped, for [`JointSolver::resolve`]).
    pub model: &'a mut dyn TubeModel,
    /// Model frame → common frame.
    pub placement: Isometry3<f64>,
}

impl<'a> JointTube<'a> {
    /// A tube whose frame is the common frame.
    pub fn new(model: &'a mut dyn TubeModel) -> Self {
        Self {
            model,
            placement: Isometry3::identity(),
        }
    }

    /// Placed by `placement` (model frame → common frame).
    pub fn with_placement(mut self, placement: Isometry3<f64>) -> Self {
        self.placement = placement;
        self
    }
}

/// The tubes a joint solve reaches, by index: a slice (or array) of
/// [`JointTube`], or a caller's own store (a plugin's query), so that
/// nothing is gathered per step.
pub trait JointTubes {
    /// How many tubes there are.
    fn count(&self) -> usize;
    /// Tube `index`'s model.
    fn model(&self, index: usize) -> &dyn TubeModel;
    /// Tube `index`'s model, to load and correct.
    fn model_mut(&mut self, index: usize) -> &mut dyn TubeModel;
    /// Tube `index`'s placement: model frame → common frame.
    fn placement(&self, index: usize) -> Isometry3<f64>;
}

impl JointTubes for [JointTube<'_>] {
    fn count(&self) -> usize {
        self.len()
    }
    fn model(&self, index: usize) -> &dyn TubeModel {
        &*self[index].model
    }
    fn model_mut(&mut self, index: usize) -> &mut dyn TubeModel {
        &mut *self[index].model
    }
    fn placement(&self, index: usize) -> Isometry3<f64> {
        self[index].placement
    }
}

impl<const N: usize> JointTubes for [JointTube<'_>; N] {
    fn count(&self) -> usize {
        N
    }
    fn model(&self, index: usize) -> &dyn TubeModel {
        self.as_slice().model(index)
    }
    fn model_mut(&mut self, index: usize) -> &mut dyn TubeModel {
        self.as_mut_slice().model_mut(index)
    }
    fn placement(&self, index: usize) -> Isometry3<f64> {
        self.as_slice().placement(index)
    }
}

/// Where a [`Joint`] holds its point (common frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointTarget {
    /// A pose (an instrument's, moved by the caller step by step): the
    /// point's position \[m\] and its section frame (third axis the tube's
    /// tangent; used by welds), and how fast they move.
    Pose {
        /// Where the point is held \[m\].
        position: Vector3<f64>,
        /// The section frame it is held at (welds only).
        frame: Rotation3<f64>,
        /// The target's velocity \[m/s\].
        velocity: Vector3<f64>,
        /// The target's angular velocity \[rad/s\] (welds only).
        angular_velocity: Vector3<f64>,
    },
    /// The point at arc length `s` \[m\] of tube `index`: the two points
    /// kept `offset` apart (other minus this, \[m\]; zero to join them), a
    /// weld also keeping the other section's frame at `relative` in this
    /// one's (`R_other = R_this · relative`).
    Tube {
        /// Index into the tubes passed to [`JointSolver::resolve`].
        index: usize,
        /// Arc length on that tube \[m\].
        s: f64,
        /// The other point minus this one \[m\] (common frame).
        offset: Vector3<f64>,
        /// The other section's frame in this one's (welds only).
        relative: Rotation3<f64>,
        /// How fast `offset` changes \[m/s\] (a gap closing).
        offset_velocity: Vector3<f64>,
    },
}

/// The load a joint carries: on its own tube at its `s` (common frame);
/// the other side of a tube-tube joint feels the opposite.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointLoad {
    /// Force on the tube \[N\].
    pub force: Vector3<f64>,
    /// Torque on the tube about the point \[N·m\] (zero for a ball).
    pub torque: Vector3<f64>,
}

/// One tube point held (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    /// The tube whose point is held (index into the tubes).
    pub tube: usize,
    /// Its arc length \[m\], `0 ≤ s ≤ L`.
    pub s: f64,
    /// Where it is held.
    pub target: JointTarget,
    /// Hold the section's frame too (a weld), else the position only.
    pub weld: bool,
    /// The joint's force on the tube over the last step (its mean, what
    /// the step's impulse is over `dt`), carried into the next step;
    /// updated by [`JointSolver::resolve`].
    /// Between two tubes, the other feels `−load` at its point.
    pub load: JointLoad,
}

impl Joint {
    /// Hold tube `tube`'s point at `s` at `position` \[m\] (a ball joint).
    pub fn ball(tube: usize, s: f64, position: Vector3<f64>) -> Self {
        Self {
            tube,
            s,
            target: JointTarget::Pose {
                position,
                frame: Rotation3::identity(),
                velocity: Vector3::zeros(),
                angular_velocity: Vector3::zeros(),
            },
            weld: false,
            load: JointLoad::default(),
        }
    }

    /// Hold tube `tube`'s point at `s` at `position` \[m\], its section at
    /// `frame` (a weld).
    pub fn weld(tube: usize, s: f64, position: Vector3<f64>, frame: Rotation3<f64>) -> Self {
        Self {
            target: JointTarget::Pose {
                position,
                frame,
                velocity: Vector3::zeros(),
                angular_velocity: Vector3::zeros(),
            },
            weld: true,
            ..Self::ball(tube, s, position)
        }
    }

    /// Join tube `tube`'s point at `s` to tube `other`'s at `s_other`
    /// (positions only).
    pub fn ball_to_tube(tube: usize, s: f64, other: usize, s_other: f64) -> Self {
        Self {
            target: JointTarget::Tube {
                index: other,
                s: s_other,
                offset: Vector3::zeros(),
                relative: Rotation3::identity(),
                offset_velocity: Vector3::zeros(),
            },
            ..Self::ball(tube, s, Vector3::zeros())
        }
    }

    /// Weld tube `tube`'s point at `s` to tube `other`'s at `s_other`, the
    /// other section's frame kept at `relative` in this one's.
    pub fn weld_to_tube(
        tube: usize,
        s: f64,
        other: usize,
        s_other: f64,
        relative: Rotation3<f64>,
    ) -> Self {
        Self {
            target: JointTarget::Tube {
                index: other,
                s: s_other,
                offset: Vector3::zeros(),
                relative,
                offset_velocity: Vector3::zeros(),
            },
            weld: true,
            ..Self::ball(tube, s, Vector3::zeros())
        }
    }
}

impl Joint {
    /// With its pose target moving at `velocity` \[m/s\] and
    /// `angular_velocity` \[rad/s\] (ignored for a tube target).
    pub fn moving(mut self, velocity: Vector3<f64>, angular_velocity: Vector3<f64>) -> Self {
        if let JointTarget::Pose {
            velocity: v,
            angular_velocity: w,
            ..
        } = &mut self.target
        {
            (*v, *w) = (velocity, angular_velocity);
        }
        self
    }

    /// Check this joint against the tubes it names, as
    /// [`JointSolver::resolve`] does before anything changes: the tubes
    /// exist, `s` is on them, the values are finite, the models take it.
    pub fn check<T: JointTubes + ?Sized>(&self, tubes: &T) -> Result<()> {
        check_joint(self, tubes)
    }
}

/// What one [`JointSolver::resolve`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointReport {
    /// Rows solved (3 per ball, 6 per weld).
    pub rows: usize,
    /// Rows that dropped out: held by a support, or that no correction moves.
    pub dropped: usize,
    /// The largest position gap before the projection \[m\].
    pub gap: f64,
}

/// One constraint row: a direction (common frame) of a joint's position or
/// rotation.
#[derive(Clone, Copy, Debug)]
struct Row {
    joint: usize,
    dir: Vector3<f64>,
    rotation: bool,
}

/// Joint solves, with their scratch kept between calls (no allocation once
/// the joints' count and the tubes' sizes settle).
#[derive(Default)]
pub struct JointSolver {
    rows: Vec<Row>,
    ends: Vec<[Option<RowEnd>; 2]>,
    jac: Vec<DofVector>,
    cols: Vec<DofVector>,
    held: Vec<Vec<bool>>,
    w: Vec<f64>,
    factor: Vec<f64>,
    kept: Vec<bool>,
    target: Vec<f64>,
    lambda: Vec<f64>,
    correction: Vec<DofVector>,
    zero: Vec<DofVector>,
    touched: Vec<bool>,
    added: Vec<JointLoad>,
}

fn invalid(field: &'static str, value: f64, reason: &'static str) -> TubeError {
    TubeError::InvalidParameter {
        field,
        value,
        reason,
    }
}

/// Check a joint against the tubes it names (before anything changes).
fn check_joint<T: JointTubes + ?Sized>(j: &Joint, tubes: &T) -> Result<()> {
    if j.tube >= tubes.count() {
        return Err(invalid(
            "joint.tube",
            j.tube as f64,
            "no tube at this index",
        ));
    }
    let tube = tubes.model(j.tube);
    tube.spec().locate(j.s)?;
    check_finite("joint.load", j.load.force.as_slice())?;
    check_finite("joint.load", j.load.torque.as_slice())?;
    match j.target {
        JointTarget::Pose {
            position,
            velocity,
            angular_velocity,
            ..
        } => {
            check_finite("joint.target.position", position.as_slice())?;
            check_finite("joint.target.velocity", velocity.as_slice())?;
            check_finite("joint.target.angular_velocity", angular_velocity.as_slice())?;
        }
        JointTarget::Tube {
            index, s, offset, ..
        } => {
            if index >= tubes.count() {
                return Err(invalid(
                    "joint.target.index",
                    index as f64,
                    "no tube at this index",
                ));
            }
            let other = tubes.model(index);
            other.spec().locate(s)?;
            check_finite("joint.target.offset", offset.as_slice())?;
            if let JointTarget::Tube {
                offset_velocity, ..
            } = j.target
            {
                check_finite("joint.target.offset_velocity", offset_velocity.as_slice())?;
            }
        }
    }
    Ok(())
}

/// `change` scaled by the shares of a force and a torque change tube
/// `index` carries into its next step ([`crate::model::LoadResponse`]).
fn share_of<T: JointTubes + ?Sized>(tubes: &T, index: usize, change: &JointLoad) -> JointLoad {
    let r = tubes.model(index).load_response();
    JointLoad {
        force: change.force * r.force_carried_share,
        torque: change.torque * r.torque_carried_share,
    }
}

/// The share of `change` joint `j` carries into the next step: its
/// tube's, or between two tubes the smaller of theirs (one load, equal and
/// opposite on both).
fn carried<T: JointTubes + ?Sized>(tubes: &T, j: &Joint, change: &JointLoad) -> JointLoad {
    let mut r = tubes.model(j.tube).load_response();
    if let JointTarget::Tube { index, .. } = j.target {
        let o = tubes.model(index).load_response();
        r.force_carried_share = r.force_carried_share.min(o.force_carried_share);
        r.torque_carried_share = r.torque_carried_share.min(o.torque_carried_share);
    }
    JointLoad {
        force: change.force * r.force_carried_share,
        torque: change.torque * r.torque_carried_share,
    }
}

fn opposite(load: &JointLoad) -> JointLoad {
    JointLoad {
        force: -load.force,
        torque: -load.torque,
    }
}

/// Add `load` to joint `j`'s tube at its point and `on_other` to the
/// other tube's (common frame → each model's).
fn add_load<T: JointTubes + ?Sized>(
    tubes: &mut T,
    j: &Joint,
    load: &JointLoad,
    on_other: &JointLoad,
) -> Result<()> {
    let mut push = |index: usize, s: f64, load: &JointLoad| -> Result<()> {
        let to_local = tubes.placement(index).rotation.inverse();
        let model = tubes.model_mut(index);
        if load.force != Vector3::zeros() {
            model.add_point_force(s, to_local * load.force)?;
        }
        if load.torque != Vector3::zeros() {
            model.add_point_torque(s, to_local * load.torque)?;
        }
        Ok(())
    };
    push(j.tube, j.s, load)?;
    if let JointTarget::Tube { index, s, .. } = j.target {
        push(index, s, on_other)?;
    }
    Ok(())
}

/// The point's position, section frame, velocity and angular velocity in
/// the common frame.
struct PointState {
    position: Vector3<f64>,
    frame: Rotation3<f64>,
    velocity: Vector3<f64>,
    angular_velocity: Vector3<f64>,
    /// The section's turn as its model measures it (see [`Rotations`]).
    rotations: Rotations,
}

/// How a joint measures a section's turn. The rods turn their sections
/// by finite rotations, which a joint compares frame to frame. A linear
/// model's rotation is a vector `Θ` its equations are linear in (its frame,
/// `R(Θ) B_ref`, is only drawn that way): a joint compares `Θ`s, so its
/// rows are the model's own and the held sections' turn obeys the linear
/// equations at any amplitude (compared frame to frame, a linear tube
/// turned a few tenths of a radian is held by rows off its own by as much,
/// and two such tubes welded together ring up).
#[derive(Clone, Copy)]
enum Rotations {
    Finite,
    Linear {
        /// `Θ` \[rad\].
        turn: Vector3<f64>,
        /// The rest frame `B_ref`.
        rest: Rotation3<f64>,
    },
}

fn point_state<T: JointTubes + ?Sized>(tubes: &T, index: usize, s: f64) -> Result<PointState> {
    let m = tubes.model(index);
    let placement = tubes.placement(index);
    let r = placement.rotation;
    let rotation = m.field_at(crate::Field::Rotation, s)?;
    let rotations = if m.spec().model.is_rod() {
        Rotations::Finite
    } else {
        Rotations::Linear {
            turn: r * rotation.value,
            rest: r.to_rotation_matrix() * m.spec().rest.frame(s),
        }
    };
    Ok(PointState {
        position: (placement * nalgebra::Point3::from(m.position_at(s)?)).coords,
        frame: r.to_rotation_matrix() * m.frame_at(s)?,
        velocity: r * m.field_at(crate::Field::Position, s)?.velocity,
        angular_velocity: r * rotation.velocity,
        rotations,
    })
}

impl JointSolver {
    /// Add each joint's carried load to its tubes as point loads (after the
    /// tubes' `clear_loads` and own loads, before their step).
    pub fn apply_loads<T: JointTubes + ?Sized>(tubes: &mut T, joints: &[Joint]) -> Result<()> {
        for j in joints {
            check_joint(j, tubes)?;
        }
        for j in joints {
            add_load(tubes, j, &j.load, &opposite(&j.load))?;
        }
        Ok(())
    }

    /// After the tubes' step: move every held point to its target through
    /// the tubes' compliance (the step's end under the joints' changed
    /// force, velocity and acceleration with it), and add that change to
    /// each joint's carried [`Joint::load`] and to the tubes' loads. An
    /// empty list costs nothing. On `Err` nothing has changed.
    pub fn resolve<T: JointTubes + ?Sized>(
        &mut self,
        tubes: &mut T,
        joints: &mut [Joint],
    ) -> Result<JointReport> {
        if joints.is_empty() {
            return Ok(JointReport::default());
        }
        for j in joints.iter() {
            check_joint(j, tubes)?;
        }
        self.held.resize_with(tubes.count(), Vec::new);
        for (index, held) in self.held.iter_mut().enumerate().take(tubes.count()) {
            let spec = tubes.model(index).spec();
            crate::contact::held_rows(spec, held);
            // These models turn a section through its axis' tangent rows:
            // where a support holds the rotation, those rows are held too.
            if spec.model.sections_follow_axis() {
                let rows = 3 * (spec.elements + 1);
                for node in 0..=spec.elements {
                    if held[rows + 3 * node] {
                        held[3 * node + 1] = true;
                        held[3 * node + 2] = true;
                    }
                }
            }
        }
        let mut gap = 0.0_f64;
        self.build_rows(tubes, joints)?;
        let m = self.rows.len();
        // Position pass: the gap to each target.
        self.target.clear();
        for r in 0..m {
            let row = self.rows[r];
            let (this, other) = self.states(tubes, &joints[row.joint])?;
            let g = row_gap(&joints[row.joint], row, &this, other.as_ref());
            if !row.rotation {
                gap = gap.max(g.abs());
            }
            self.target.push(g);
        }
        self.solve_w();
        let dropped = self.kept.iter().filter(|k| !**k).count();
        // The multipliers are forces [N] and torques [N·m]: checked (with
        // the loads they make) before anything changes.
        self.added.clear();
        self.added.resize(joints.len(), JointLoad::default());
        for r in 0..m {
            let row = self.rows[r];
            let add = row.dir * self.lambda[r];
            let a = &mut self.added[row.joint];
            if row.rotation {
                a.torque += add;
            } else {
                a.force += add;
            }
        }
        for (j, a) in joints.iter().zip(&self.added) {
            for v in [
                a.force,
                a.torque,
                j.load.force + a.force,
                j.load.torque + a.torque,
            ] {
                crate::limits::check_magnitude("joint.load", v.as_slice(), crate::limits::LOAD)?;
            }
        }
        // The step's end load is `load + λ`. Each tube's state is that
        // step's end, its loads the share its rule moved under
        // (`LoadResponse`: the step's mean in the trapezoidal and midpoint
        // rules, which keeps their neutral period-two mode out of the
        // load; a dissipative Newmark's end load, its acceleration's); the
        // joint carries one load on (`carried`).
        self.combine(tubes);
        self.apply(tubes, joints)?;
        for (j, a) in joints.iter_mut().zip(&self.added) {
            let c = carried(tubes, j, a);
            j.load.force += c.force;
            j.load.torque += c.torque;
        }
        // Velocity pass: each row's rate to its target's (the velocity
        // constraint), through the same `W`: without it the trapezoidal and
        // midpoint rules ring a held point between twice the target's speed
        // and none, and its load grows step to step.
        self.target.clear();
        for r in 0..m {
            let row = self.rows[r];
            let (this, other) = self.states(tubes, &joints[row.joint])?;
            self.target.push(row_velocity_gap(
                &joints[row.joint],
                row,
                &this,
                other.as_ref(),
            ));
        }
        // (Finite targets through the factor the position pass just used:
        // this cannot fail once that pass has.)
        self.solve_factored();
        self.combine(tubes);
        self.apply_velocities(tubes)?;
        Ok(JointReport {
            rows: m,
            dropped,
            gap,
        })
    }

    fn states<T: JointTubes + ?Sized>(
        &self,
        tubes: &T,
        j: &Joint,
    ) -> Result<(PointState, Option<PointState>)> {
        let this = point_state(tubes, j.tube, j.s)?;
        let other = match j.target {
            JointTarget::Tube { index, s, .. } => Some(point_state(tubes, index, s)?),
            JointTarget::Pose { .. } => None,
        };
        Ok((this, other))
    }

    /// The rows of every joint, their Jacobians, columns and `W`.
    fn build_rows<T: JointTubes + ?Sized>(&mut self, tubes: &T, joints: &[Joint]) -> Result<()> {
        self.rows.clear();
        for (index, j) in joints.iter().enumerate() {
            for d in [Vector3::x(), Vector3::y(), Vector3::z()] {
                self.rows.push(Row {
                    joint: index,
                    dir: d,
                    rotation: false,
                });
            }
            if j.weld {
                // About the section's own axes: its tangent (twist) and two
                // across it (bending).
                let frame = point_state(tubes, j.tube, j.s)?.frame;
                for c in 0..3 {
                    self.rows.push(Row {
                        joint: index,
                        dir: frame * Vector3::ith(c, 1.0),
                        rotation: true,
                    });
                }
            }
        }
        let m = self.rows.len();
        while self.jac.len() < 2 * m {
            self.jac.push(DofVector::zeros(1));
            self.cols.push(DofVector::zeros(1));
        }
        self.ends.clear();
        for r in 0..m {
            let row = self.rows[r];
            let j = &joints[row.joint];
            let mut sides = [(j.tube, j.s, 1.0), (usize::MAX, 0.0, 0.0)];
            if let JointTarget::Tube { index, s, .. } = j.target {
                sides[1] = (index, s, -1.0);
            }
            let mut ends = [None; 2];
            for (side, (tube, s, sign)) in sides.into_iter().enumerate() {
                if tube == usize::MAX {
                    continue;
                }
                let slot = 2 * r + side;
                let placement = tubes.placement(tube);
                let t = tubes.model(tube);
                let element = fill_row(
                    t,
                    &placement,
                    s,
                    row,
                    sign,
                    &self.held[tube],
                    &mut self.jac[slot],
                )?;
                let col = &mut self.cols[slot];
                col.clone_from(&self.jac[slot]);
                t.solve_tangent(col)?;
                let response = t.load_response();
                // A force moves every row by its scale (the shearable rod's
                // director with its axis); a torque moves the rows its
                // section follows by `torque_scale`, a rotation field of
                // its own by `rotation_scale`.
                let (on_axis, on_rotation) = if row.rotation {
                    (response.torque_scale, response.rotation_scale)
                } else {
                    (response.force_scale, response.force_scale)
                };
                for (rows, scale) in [
                    (&mut col.position, on_axis),
                    (&mut col.rotation, on_rotation),
                ] {
                    rows.as_flattened_mut().iter_mut().for_each(|v| *v *= scale);
                }
                ends[side] = Some(RowEnd {
                    tube,
                    element,
                    slot,
                });
            }
            self.ends.push(ends);
        }
        self.w.clear();
        self.w.resize(m * m, 0.0);
        // Row `a`'s motion under row `b`'s load: both triangles, as a rod's
        // weld makes `W` unsymmetric.
        for a in 0..m {
            for b in 0..m {
                self.w[a * m + b] =
                    shared_compliance(&self.ends[a], &self.ends[b], &self.jac, &self.cols);
            }
        }
        Ok(())
    }

    /// `W λ = target` by LU without pivoting (`W`'s Schur complements keep
    /// positive pivots: it is a sum of compliances, each scaled by a
    /// positive diagonal), dropping rows whose pivot is negligible (held,
    /// or dependent on earlier rows): their `λ` is 0. Symmetric where the
    /// tubes take forces and torques alike, this is Cholesky's
    /// elimination; a rod's weld makes it unsymmetric.
    fn solve_w(&mut self) {
        let m = self.rows.len();
        self.factor.clone_from(&self.w);
        self.kept.clear();
        self.kept.resize(m, true);
        let scale = (0..m).map(|i| self.w[i * m + i]).fold(0.0_f64, f64::max);
        // In place: `U` on and above the diagonal, `L` (unit diagonal) below.
        let f = &mut self.factor;
        for k in 0..m {
            for j in k..m {
                let mut u = f[k * m + j];
                for p in 0..k {
                    u -= f[k * m + p] * f[p * m + j];
                }
                f[k * m + j] = u;
            }
            let d = f[k * m + k];
            // (NaN-safe: a NaN pivot drops the row too.)
            if d.is_nan() || d <= 1e-12 * scale {
                self.kept[k] = false;
                for j in k..m {
                    f[k * m + j] = 0.0;
                }
                for i in k + 1..m {
                    f[i * m + k] = 0.0;
                }
                continue;
            }
            for i in k + 1..m {
                let mut l = f[i * m + k];
                for p in 0..k {
                    l -= f[i * m + p] * f[p * m + k];
                }
                f[i * m + k] = l / d;
            }
        }
        self.solve_factored();
    }

    /// `λ = W⁻¹ target` with the factor of [`JointSolver::solve_w`].
    fn solve_factored(&mut self) {
        let m = self.rows.len();
        let f = &self.factor;
        self.lambda.clear();
        self.lambda.extend_from_slice(&self.target);
        let x = &mut self.lambda;
        for k in 0..m {
            if !self.kept[k] {
                x[k] = 0.0;
                continue;
            }
            let mut v = x[k];
            for p in 0..k {
                v -= f[k * m + p] * x[p];
            }
            x[k] = v;
        }
        for k in (0..m).rev() {
            if !self.kept[k] {
                continue;
            }
            let mut v = x[k];
            for j in k + 1..m {
                v -= f[k * m + j] * x[j];
            }
            x[k] = v / f[k * m + k];
        }
    }

    /// `Σ λ_r A⁻¹ J_rᵀ` into each touched tube's correction.
    fn combine<T: JointTubes + ?Sized>(&mut self, tubes: &T) {
        self.correction
            .resize_with(tubes.count(), || DofVector::zeros(1));
        self.zero.resize_with(tubes.count(), || DofVector::zeros(1));
        self.touched.clear();
        self.touched.resize(tubes.count(), false);
        for ends in &self.ends {
            for e in ends.iter().flatten() {
                if !self.touched[e.tube] {
                    self.touched[e.tube] = true;
                    let n = tubes.model(e.tube).spec().elements;
                    zero_for(&mut self.correction[e.tube], n);
                    zero_for(&mut self.zero[e.tube], n);
                }
            }
        }
        for (r, ends) in self.ends.iter().enumerate() {
            let l = self.lambda[r];
            if l == 0.0 {
                continue;
            }
            for e in ends.iter().flatten() {
                add_scaled(&mut self.correction[e.tube], l, &self.cols[e.slot]);
            }
        }
    }

    /// Apply the corrections once each is known to be finite (so a failure
    /// changes no tube): the joints' added loads, then the state moved to
    /// the step's end under them (its velocity by the step's rate, its
    /// acceleration from the loads).
    fn apply<T: JointTubes + ?Sized>(&mut self, tubes: &mut T, joints: &[Joint]) -> Result<()> {
        self.check_corrections()?;
        for (j, a) in joints.iter().zip(&self.added) {
            let on_other = match j.target {
                JointTarget::Tube { index, .. } => share_of(tubes, index, &opposite(a)),
                JointTarget::Pose { .. } => JointLoad::default(),
            };
            add_load(tubes, j, &share_of(tubes, j.tube, a), &on_other)?;
        }
        for t in 0..tubes.count() {
            if self.touched.get(t) != Some(&true) {
                continue;
            }
            let tube = tubes.model_mut(t);
            let response = tube.load_response();
            let (dx, dv) = (&self.correction[t], &mut self.zero[t]);
            for (o, i, rate) in [
                (&mut dv.position, &dx.position, response.position_rate),
                (&mut dv.rotation, &dx.rotation, response.rotation_rate),
            ] {
                for (o, i) in o.iter_mut().zip(i) {
                    *o = i.map(|v| v * rate);
                }
            }
            tube.correct_state(dx, dv)?;
            tube.recompute_acceleration()?;
        }
        Ok(())
    }
}

impl JointSolver {
    /// Every touched tube's correction is finite (checked before any is
    /// applied, so a failure changes no tube).
    fn check_corrections(&self) -> Result<()> {
        for (t, c) in self.correction.iter().enumerate() {
            let rows = c
                .position
                .as_flattened()
                .iter()
                .chain(c.rotation.as_flattened());
            if self.touched.get(t) == Some(&true) && rows.clone().any(|v| !v.is_finite()) {
                return Err(TubeError::Overflow { field: "joint" });
            }
        }
        Ok(())
    }

    /// Add the velocity pass's `Σ μ A⁻¹ Jᵀ` to the touched tubes' velocities.
    fn apply_velocities<T: JointTubes + ?Sized>(&mut self, tubes: &mut T) -> Result<()> {
        self.check_corrections()?;
        for t in 0..tubes.count() {
            if self.touched.get(t) != Some(&true) {
                continue;
            }
            let n = tubes.model(t).spec().elements;
            zero_for(&mut self.zero[t], n);
            tubes
                .model_mut(t)
                .correct_state(&self.zero[t], &self.correction[t])?;
        }
        Ok(())
    }
}

/// The change of `row`'s velocity (this side minus the other's) that
/// matches the target's \[m/s or rad/s\].
fn row_velocity_gap(j: &Joint, row: Row, this: &PointState, other: Option<&PointState>) -> f64 {
    let (v, w) = match (j.target, other) {
        (
            JointTarget::Pose {
                velocity,
                angular_velocity,
                ..
            },
            _,
        ) => (velocity, angular_velocity),
        (
            JointTarget::Tube {
                offset_velocity, ..
            },
            Some(o),
        ) => (o.velocity - offset_velocity, o.angular_velocity),
        (JointTarget::Tube { .. }, None) => (this.velocity, this.angular_velocity),
    };
    if row.rotation {
        row.dir.dot(&(w - this.angular_velocity))
    } else {
        row.dir.dot(&(v - this.velocity))
    }
}

/// The change of `row`'s quantity (this side minus the other's) that takes
/// the joint to its target: \[m\] for position rows, \[rad\] for rotation rows.
fn row_gap(j: &Joint, row: Row, this: &PointState, other: Option<&PointState>) -> f64 {
    match (j.target, other) {
        (
            JointTarget::Pose {
                position, frame, ..
            },
            _,
        ) => {
            if row.rotation {
                let turn = match this.rotations {
                    Rotations::Finite => {
                        crate::geometry::rotation_vector(&(frame * this.frame.inverse()))
                    }
                    Rotations::Linear { turn, rest } => {
                        crate::geometry::rotation_vector(&(frame * rest.inverse())) - turn
                    }
                };
                row.dir.dot(&turn)
            } else {
                row.dir.dot(&(position - this.position))
            }
        }
        (
            JointTarget::Tube {
                offset, relative, ..
            },
            Some(o),
        ) => {
            if row.rotation {
                // This section should be at `R_other · relativeᵀ`; the
                // other moves oppositely along the same rows. (Two linear
                // tubes: `Θ = Θ_other` plus their rests' mismatch.)
                let turn = match (this.rotations, o.rotations) {
                    (
                        Rotations::Linear { turn, rest },
                        Rotations::Linear {
                            turn: other_turn,
                            rest: other_rest,
                        },
                    ) => {
                        let mismatch = other_rest * relative.inverse() * rest.inverse();
                        other_turn + crate::geometry::rotation_vector(&mismatch) - turn
                    }
                    _ => crate::geometry::rotation_vector(
                        &(o.frame * relative.inverse() * this.frame.inverse()),
                    ),
                };
                row.dir.dot(&turn)
            } else {
                row.dir.dot(&(o.position - offset - this.position))
            }
        }
        (JointTarget::Tube { .. }, None) => 0.0,
    }
}

/// Row `row`'s Jacobian on tube `t` at `s` (times `sign`), held rows left
/// out; returns the element.
fn fill_row(
    model: &dyn TubeModel,
    placement: &Isometry3<f64>,
    s: f64,
    row: Row,
    sign: f64,
    held: &[bool],
    jac: &mut DofVector,
) -> Result<usize> {
    let spec = model.spec();
    let (element, xi) = spec.locate(s)?;
    let rows = 3 * (spec.elements + 1);
    zero_for(jac, spec.elements);
    let local = placement.rotation.inverse() * row.dir * sign;
    let values = basis::values(xi);
    if !row.rotation {
        for (k, phi) in values.into_iter().enumerate() {
            let dof = 3 * element + k;
            if !held[dof] {
                jac.position[dof] = (local * phi).into();
            }
        }
    } else if !spec.model.sections_follow_axis() {
        for (k, phi) in values.into_iter().enumerate() {
            let dof = 3 * element + k;
            if !held[rows + dof] {
                jac.rotation[dof] = (local * phi).into();
            }
        }
    } else {
        // The section turns with its axis' tangent `p'` and its twist `ψ`:
        // a turn `δ` about `d` is `(d × t)·Δp'/|p'|` plus `(d·t) Δψ` (the
        // Euler-Bernoulli beam's `Θ = t_ref × X' + ψ t_ref` is that at rest,
        // its linear rows).
        let rest_t = spec.rest.frame(s) * Vector3::z();
        let (t_now, stretch) = if spec.model.is_rod() {
            let dp = model.field_at(crate::Field::Position, s)?.d1 + rest_t;
            (dp.normalize(), dp.norm())
        } else {
            (rest_t, 1.0)
        };
        let h = spec.element_length();
        let bend = local.cross(&t_now) / stretch;
        let twist = local.dot(&t_now);
        for (k, (phi, dphi)) in values
            .into_iter()
            .zip(basis::first_derivatives(xi))
            .enumerate()
        {
            let dof = 3 * element + k;
            if !held[dof] {
                jac.position[dof] = (bend * (dphi / h)).into();
            }
            // A rotation row's twist is its part along the rest tangent.
            if !held[rows + dof] {
                jac.rotation[dof] = (rest_t * (twist * phi)).into();
            }
        }
    }
    Ok(element)
}
