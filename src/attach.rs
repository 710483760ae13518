//! Attachments: tube nodes held at other entities' poses (instruments), and
//! the force and torque the tube exerts on them.
//!
//! A [`TubeAttachments`] on a tube entity lists the nodes it holds at the
//! pose of another entity (any entity with a `GlobalTransform`: a handle the
//! user moves, a rapier kinematic body) times a local offset. Each fixed
//! step, in [`TubeSet::Prepare`], the node's held DOFs are prescribed to that
//! pose (through the support the attachment adds to its node); the model
//! reaches it at the end of the step. After the step, in
//! [`TubeSet::Writeback`], [`TubeReactions`] holds what the tube does to each
//! target: the support's reaction turned around, in world space, the torque
//! about the attachment point. A haptic loop reads it after every fixed step.
//!
//! ```
//! use bevy::prelude::*;
//! use bevy_tube::prelude::*;
//!
//! fn setup(mut commands: Commands) {
//!     let handle = commands.spawn(Transform::from_xyz(0.0, 1.0, 0.0)).id();
//!     // The tube's rest frame at node 0: section axes y, z; tangent +x.
//!     let along_x = Transform::from_rotation(Quat::from_mat3(&Mat3::from_cols(Vec3::Y, Vec3::Z, Vec3::X)));
//!     commands.spawn((
//!         Tube::paper(TubeParams::paper_benchmark(), 16),
//!         TubeAttachments(vec![TubeAttachment::weld(handle, TubePoint::First, along_x)]),
//!         Transform::from_xyz(0.0, 1.0, 0.0), // where the weld holds it
//!     ));
//! }
//!
//! fn haptics(tubes: Query<&TubeReactions>) {
//!     for r in &tubes {
//!         let _pull: Vec3 = r.0[0].force; // [N], world space
//!     }
//! }
//! # App::new().add_systems(Startup, setup).add_systems(Update, haptics);
//! ```
//!
//! A point between nodes ([`TubePoint::ArcLength`]) and a point tied to
//! another tube's ([`TubeAttachment::ball_to_tube`],
//! [`TubeAttachment::weld_to_tube`]) are held by joints instead of
//! supports (`tube_spline::joint`; the tubes they reach step together in
//! [`TubeSet::Step`], each step followed by the joint solve); their
//! reactions come the same way. A dynamic rapier body is carried at a node
//! only (between nodes: a `TubeRejected`).
//!
//! Start a tube where its attachments hold it (its rest pose there): a held
//! node prescribed far from where it is jumps in one step, which the rod
//! cannot follow (its step fails and the tube is reset) and the linear
//! models follow with a jolt.
//!
//! Ordering: a target's pose is its parent's `GlobalTransform` times its own
//! `Transform`, read in `Prepare` (so a target moved earlier in the same
//! fixed schedule, or by rapier's step, counts at once; one moved in
//! `Update` drives the tube from the next frame's fixed steps on). With the
//! `rapier` feature, a dynamic rapier body as target is carried by the node
//! instead of driving it (see `bevy_tube::rapier`). Large rotations of the held node are exact with the rod model
//! ([`tube_spline::Model::Rod`], [`tube_spline::Model::KirchhoffRod`]);
//! the paper's model and the linear beams
//! take the prescribed rotation as their rotation field's value, right for
//! small rotations only: for an instrument that turns them far, make the
//! tube a child of the instrument with a [`crate::TubeFloatingFrame`]
//! instead (its own support is then the clamp, and the frame's inertia is a
//! load).

use bevy::prelude::*;
use nalgebra::{Rotation3, Vector3};
use tube_spline::{Field, NodeDofs, TubeError};

use crate::body::{TubeBody, placed, placement_error, to_vec3, to_vector3};
use crate::messages::{Check, TubeRejected, TubeReports};
use crate::{TubeSet, TubeSettings, TubeSleep};

/// A point of a tube: a node, or any arc length.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum TubePoint {
    /// Node 0 (`s = 0`, the default clamp).
    #[default]
    First,
    /// Node `Nelt` (`s = L`).
    Last,
    /// Node `j`, `0..=Nelt`.
    Index(usize),
    /// The point at arc length `s` \[m\] of the rest shape, `0..=L`: between
    /// nodes it is held by a joint ([`tube_spline::joint`]), at a node
    /// (within a hundred-thousandth of an element) like that node.
    ArcLength(f32),
}

/// The old name of [`TubePoint`], from when attachments held nodes only.
#[deprecated(
    since = "0.1.0",
    note = "renamed TubePoint: it names any arc length now"
)]
pub type TubeNode = TubePoint;

impl TubePoint {
    /// Its arc length \[m\] and its node, if it is one, on a tube of
    /// `elements` elements of length `h` \[m\] (`TubeError` if off the tube).
    pub(crate) fn locate(
        self,
        spec: &tube_spline::TubeSpec,
    ) -> Result<(f64, Option<usize>), TubeError> {
        let (n, h, l) = (spec.elements, spec.element_length(), spec.length());
        let node = |j: usize| -> Result<(f64, Option<usize>), TubeError> {
            spec.check_node(j)?;
            Ok(((j as f64 * h).min(l), Some(j)))
        };
        match self {
            TubePoint::First => node(0),
            TubePoint::Last => node(n),
            TubePoint::Index(j) => node(j),
            TubePoint::ArcLength(s) => {
                let s = crate::body::snap_to_length(s as f64, l);
                spec.locate(s)?;
                let j = (s / h).round();
                if (s / h - j).abs() < 1e-5 {
                    node(j as usize)
                } else {
                    Ok((s, None))
                }
            }
        }
    }
}

/// One held node (see the module docs). The node needs no support of its
/// own: the attachment holds what it needs (the position for a ball, both
/// fields for a weld), adding the support to the running model.
#[derive(Clone, Debug, PartialEq)]
pub struct TubeAttachment {
    /// The entity whose pose holds the node.
    pub target: Entity,
    /// The held node.
    pub node: TubePoint,
    /// The node's pose in the target's frame (translation \[m\]): the node's
    /// section frame (its third axis the tube's tangent) is
    /// `target · offset`. Ignored when `where_it_is`.
    pub offset: Transform,
    /// Hold the orientation too (a weld) or the position only (a ball joint).
    pub orientation: bool,
    /// Take the offset from where the node and the target are when the
    /// attachment first holds (no frame to build by hand).
    pub where_it_is: bool,
    /// The target is another tube and this its point: the two points are
    /// joined (a rope tied to a rope, a clip between two cables), equal and
    /// opposite loads on both ([`TubeAttachment::ball_to_tube`]).
    pub target_point: Option<TubePoint>,
}

impl TubeAttachment {
    /// Weld `node` to `target` at `offset`.
    pub fn weld(target: Entity, node: TubePoint, offset: Transform) -> Self {
        Self {
            target,
            node,
            offset,
            orientation: true,
            where_it_is: false,
            target_point: None,
        }
    }

    /// Hold `node`'s position only at `target · offset`.
    pub fn ball(target: Entity, node: TubePoint, offset: Transform) -> Self {
        Self {
            target,
            node,
            offset,
            orientation: false,
            where_it_is: false,
            target_point: None,
        }
    }

    /// Weld `node` to `target` as they are when it first holds: the node
    /// then keeps its pose in the target's frame.
    pub fn weld_here(target: Entity, node: TubePoint) -> Self {
        Self {
            where_it_is: true,
            ..Self::weld(target, node, Transform::IDENTITY)
        }
    }

    /// Hold `node`'s position at `target` where they are when it first holds.
    pub fn ball_here(target: Entity, node: TubePoint) -> Self {
        Self {
            where_it_is: true,
            ..Self::ball(target, node, Transform::IDENTITY)
        }
    }

    /// Weld `node` at `translation` \[m\] in the target's frame, the tube
    /// leaving along `tangent` (target frame; the section's first axis is
    /// any normal to it): a weld without a hand-built quaternion.
    pub fn weld_along(target: Entity, node: TubePoint, translation: Vec3, tangent: Vec3) -> Self {
        let t = tangent.normalize_or(Vec3::X);
        let x = t.any_orthonormal_vector();
        let offset = Transform::from_translation(translation)
            .with_rotation(Quat::from_mat3(&Mat3::from_cols(x, t.cross(x), t)));
        Self::weld(target, node, offset)
    }

    /// Join `point` of this tube to `other_point` of tube `other`: the two
    /// points are brought together (a gap between them closes at
    /// [`APPROACH_SPEED`]) and kept there, positions only.
    pub fn ball_to_tube(other: Entity, other_point: TubePoint, point: TubePoint) -> Self {
        Self {
            target_point: Some(other_point),
            ..Self::ball(other, point, Transform::IDENTITY)
        }
    }

    /// Weld `point` of this tube to `other_point` of tube `other`: joined as
    /// [`TubeAttachment::ball_to_tube`], and the two sections keep the turn
    /// between them they had when it first held.
    pub fn weld_to_tube(other: Entity, other_point: TubePoint, point: TubePoint) -> Self {
        Self {
            orientation: true,
            ..Self::ball_to_tube(other, other_point, point)
        }
    }

    /// Keep the points as far apart as they are when it first holds
    /// (a tube-to-tube attachment: [`TubeAttachment::where_it_is`]).
    pub fn here(mut self) -> Self {
        self.where_it_is = true;
        self
    }
}

/// A held node's target more than this many element lengths (or
/// [`APPROACH_GAP_ANGLE`]) from the node in one fixed step is not jumped
/// to: the node approaches it at [`APPROACH_SPEED`] (an attachment made
/// away from its node, a teleported target), so the rods' Newton solves
/// keep up instead of failing and resetting the tube, and the tube is not
/// whipped. A target moving less than that a step is followed at once.
pub const APPROACH_GAP_ELEMENTS: f64 = 1.0;
/// See [`APPROACH_GAP_ELEMENTS`] \[rad\].
pub const APPROACH_GAP_ANGLE: f64 = 0.5;
/// How fast a node approaches a far target \[m/s\].
pub const APPROACH_SPEED: f64 = 1.0;
/// How fast a node turns towards a far target's orientation \[rad/s\].
pub const APPROACH_ANGULAR_SPEED: f64 = 2.0;

/// The nodes a tube holds at other entities' poses.
#[derive(Component, Clone, Debug, Default, PartialEq)]
#[require(TubeReactions, AttachmentState)]
pub struct TubeAttachments(pub Vec<TubeAttachment>);

/// What the tube does to one attachment's target after the last fixed step
/// (world space).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TubeReaction {
    /// The attachment's target (`None` before the first step).
    pub target: Option<Entity>,
    /// Force on the target \[N\].
    pub force: Vec3,
    /// Torque on the target about the attachment point [N·m] (zero for a ball).
    pub torque: Vec3,
}

/// One [`TubeReaction`] per attachment, in the order of [`TubeAttachments`].
#[derive(Component, Clone, Debug, Default, PartialEq)]
pub struct TubeReactions(pub Vec<TubeReaction>);

/// Drives attachments and reads reactions (added by `TubePlugin`).
pub struct TubeAttachmentPlugin;

impl Plugin for TubeAttachmentPlugin {
    fn build(&self, app: &mut App) {
        let schedule = app.world().resource::<TubeSettings>().schedule;
        app.add_systems(
            schedule,
            drive_attachments
                .in_set(TubeSet::Prepare)
                .after(crate::plugin::apply_loads),
        )
        .add_systems(schedule, read_reactions.in_set(TubeSet::Writeback));
    }
}

/// Per attachment, kept beside the attachments and updated in place.
#[derive(Component, Default)]
pub(crate) struct AttachmentState(pub(crate) Vec<AttachmentSlot>);

#[derive(Default)]
pub(crate) struct AttachmentSlot {
    /// The previous prescribed rotation vector, to keep it continuous past π.
    unwrapped: Vector3<f64>,
    /// The offset taken where the node was (`TubeAttachment::where_it_is`).
    pub(crate) taken: Option<Transform>,
    /// Approaching a far target (said once per approach).
    pub(crate) approaching: bool,
    /// Held by a joint (between nodes, or to another tube): what it carries.
    pub(crate) joint: Option<crate::joint::JointSlot>,
    /// The target is a dynamic rigid body the tube carries (feature
    /// `rapier`): not prescribed here.
    #[cfg(feature = "rapier")]
    pub(crate) carried: Option<crate::rapier::Carried>,
}

impl AttachmentSlot {
    fn is_carried(&self) -> bool {
        #[cfg(feature = "rapier")]
        return self.carried.is_some();
        #[cfg(not(feature = "rapier"))]
        false
    }
}

/// A target's pose now: its parent's `GlobalTransform` times its
/// `Transform` (a rapier body's `Transform` is written after rapier's step,
/// its `GlobalTransform` only at the next propagation).
pub(crate) fn current_pose(targets: &Query<TargetPose>, e: Entity) -> Option<GlobalTransform> {
    let (transform, global, parent) = targets.get(e).ok()?;
    let Some(transform) = transform else {
        return Some(*global);
    };
    Some(match parent.and_then(|p| targets.get(p.parent()).ok()) {
        Some((_, parent_global, _)) => parent_global.mul_transform(*transform),
        None => GlobalTransform::from(*transform),
    })
}

/// What [`current_pose`] reads.
pub(crate) type TargetPose = (
    Option<&'static Transform>,
    &'static GlobalTransform,
    Option<&'static ChildOf>,
);

/// The node `point` is on a tube of `spec`, if it is one (`None` between
/// nodes, and off the tube: the attachment's checks say which).
pub(crate) fn node_index(point: TubePoint, spec: &tube_spline::TubeSpec) -> Option<usize> {
    point.locate(spec).ok().and_then(|(_, node)| node)
}

/// The rotation vector of `r` nearest to `previous` (adding whole turns
/// about its axis), so a target turning past half a turn keeps a continuous
/// rotation field value.
fn unwrap_near(r: Rotation3<f64>, previous: Vector3<f64>) -> Vector3<f64> {
    // Without `acos`: nalgebra's `scaled_axis` is NaN near the identity.
    let theta = tube_spline::geometry::rotation_vector(&r);
    let angle = theta.norm();
    if angle == 0.0 {
        return theta;
    }
    let axis = theta / angle;
    let tau = std::f64::consts::TAU;
    // Same rotation: (angle + 2πk) axis, or (2πk - angle)(-axis).
    let mut best = theta;
    for k in -2..=2 {
        for cand in [
            axis * (angle + tau * k as f64),
            -axis * (tau * k as f64 - angle),
        ] {
            if (cand - previous).norm() < (best - previous).norm() {
                best = cand;
            }
        }
    }
    best
}

#[allow(clippy::type_complexity)]
pub(crate) fn drive_attachments(
    mut tubes: Query<(
        Entity,
        &TubeAttachments,
        &mut TubeBody,
        &GlobalTransform,
        &mut TubeSleep,
        &mut AttachmentState,
        &mut TubeReports,
    )>,
    targets: Query<TargetPose>,
    time: Res<Time<Fixed>>,
    mut rejected: MessageWriter<TubeRejected>,
) {
    let fixed_dt = time.timestep().as_secs_f64();
    for (entity, attachments, mut body, tube_global, mut sleep, state, mut reports) in &mut tubes {
        if !placed(tube_global) {
            continue; // (refused by the plugin's placement check)
        }
        let slots = &mut state.into_inner().0;
        slots.resize_with(attachments.0.len(), AttachmentSlot::default);
        let to_local = tube_global.affine().inverse();
        let mut failed = None;
        for (index, (a, slot)) in attachments.0.iter().zip(slots.iter_mut()).enumerate() {
            if slot.is_carried() {
                continue;
            }
            // (The target is named by `TubeRejected::target`, as Bevy prints
            // entities; the error's value is the attachment's index.)
            let Some(target) = current_pose(&targets, a.target) else {
                failed = Some((Some(a.target), missing_target(index)));
                break;
            };
            if !placed(&target) {
                failed = Some((
                    Some(a.target),
                    placement_error(&target, "attachment.target"),
                ));
                break;
            }
            let cfg = body.model().spec();
            let j = match a.node.locate(cfg) {
                // Between nodes, or to another tube: a joint (`crate::joint`).
                Ok((_, None)) => continue,
                _ if a.target_point.is_some() => continue,
                Ok((_, Some(j))) => j,
                Err(e) => {
                    failed = Some((Some(a.target), e));
                    break;
                }
            };
            // The support the attachment needs, added once (state kept).
            // (Read first: `model_mut` renews the energy guard's reference.)
            if let Some(next) = supports_holding(body.model(), j, a.orientation)
                && let Err(e) = body.model_mut().set_supports(next)
            {
                failed = Some((Some(a.target), e));
                break;
            }
            if a.where_it_is && slot.taken.is_none() {
                let model = body.model();
                let s = (j as f64 * model.spec().element_length()).min(model.spec().length());
                let (Ok(p), Ok(f)) = (model.position_at(s), model.frame_at(s)) else {
                    continue;
                };
                let node = tube_global.mul_transform(
                    Transform::from_translation(to_vec3(p)).with_rotation(crate::body::to_quat(f)),
                );
                slot.taken = Some(node.reparented_to(&target));
            }
            let offset = slot.taken.unwrap_or(a.offset);
            let world = target.mul_transform(offset);
            if !placed(&world) {
                failed = Some((Some(a.target), placement_error(&world, "attachment.offset")));
                break;
            }
            let local = to_local * world.affine();
            let (_, rot, pos) = local.to_scale_rotation_translation();
            let cfg = body.model().spec();
            let h = cfg.element_length();
            let s = (j as f64 * h).min(cfg.length());
            let mut displacement = to_vector3(pos) - cfg.rest.position(s);
            let q = crate::body::to_unit_quaternion(rot);
            let turn = q.to_rotation_matrix() * cfg.rest.frame(s).inverse();
            let last = slot.unwrapped;
            let mut theta = unwrap_near(turn, last);
            // A far target is approached (see APPROACH_GAP_ELEMENTS).
            let now = body.node_dofs(Field::Position, j).map(|d| d.value);
            let gap_x = now.map_or(0.0, |x| (displacement - x).norm());
            let gap_r = if a.orientation {
                (theta - last).norm()
            } else {
                0.0
            };
            let far = gap_x > APPROACH_GAP_ELEMENTS * h || gap_r > APPROACH_GAP_ANGLE;
            if let Some(x) = now
                && (far || slot.approaching)
                && (gap_x > APPROACH_SPEED * fixed_dt || gap_r > APPROACH_ANGULAR_SPEED * fixed_dt)
            {
                let (max_x, max_r) = (APPROACH_SPEED * fixed_dt, APPROACH_ANGULAR_SPEED * fixed_dt);
                if !slot.approaching {
                    tracing::warn!(
                        ?entity,
                        index,
                        gap_m = gap_x,
                        gap_rad = gap_r,
                        "bevy_tube: an attachment's target is away from its node; approaching it at APPROACH_SPEED (1 m/s, 2 rad/s)"
                    );
                    slot.approaching = true;
                }
                let fx = (max_x / gap_x).min(1.0);
                let fr = if gap_r > 0.0 {
                    (max_r / gap_r).min(1.0)
                } else {
                    1.0
                };
                let f = fx.min(fr);
                displacement = x + (displacement - x) * f;
                theta = last + (theta - last) * f;
            } else {
                slot.approaching = false;
            }
            let prev = &mut slot.unwrapped;
            let moved = body
                .node_dofs(Field::Position, j)
                .is_none_or(|d| (d.value - displacement).norm() > 1e-9)
                || (a.orientation && (theta - *prev).norm() > 1e-9);
            *prev = theta;
            let model = body.model_mut();
            let r = model
                .prescribe(
                    j,
                    Field::Position,
                    NodeDofs {
                        value: displacement,
                        ..default()
                    },
                )
                .and_then(|()| {
                    if a.orientation {
                        model.prescribe(
                            j,
                            Field::Rotation,
                            NodeDofs {
                                value: theta,
                                ..default()
                            },
                        )
                    } else {
                        Ok(())
                    }
                });
            if let Err(e) = r {
                failed = Some((Some(a.target), e));
                break;
            }
            if moved {
                sleep.sleeping = false;
                sleep.still_for = 0.0;
            }
        }
        match failed {
            Some((target, error)) => {
                reports.reject(&mut rejected, entity, Check::Attachments, target, error);
            }
            None => reports.clear(Check::Attachments),
        }
    }
}

/// The supports that would make `model` hold `node`'s position (and
/// rotation, for a weld), or `None` if it does already. Setting them is one
/// refactorisation and keeps the state: the node holds where it is until
/// prescribed.
fn supports_holding(
    model: &dyn tube_spline::TubeModel,
    node: usize,
    weld: bool,
) -> Option<Vec<tube_spline::Support>> {
    use tube_spline::{Holds, Support, SupportKind};
    let supports = &model.spec().supports;
    let had = supports.iter().find(|s| s.node == node);
    let needs = |f: Field| weld || f == Field::Position;
    if had.is_some_and(|s| {
        [Field::Position, Field::Rotation]
            .iter()
            .all(|&f| !needs(f) || s.holds.holds(f))
    }) {
        return None;
    }
    let holds = match had {
        Some(s) if weld || s.holds != Holds::Position => Holds::Both,
        None if !weld => Holds::Position,
        _ => Holds::Both,
    };
    let mut next: Vec<Support> = supports
        .iter()
        .filter(|s| s.node != node)
        .copied()
        .collect();
    next.push(Support {
        node,
        kind: had.map_or(SupportKind::Fixed, |s| s.kind),
        holds,
    });
    Some(next)
}

/// The error for attachment `index` whose target has no `GlobalTransform`
/// (despawned, or never given one).
pub(crate) fn missing_target(index: usize) -> TubeError {
    TubeError::InvalidParameter {
        field: "attachment.target",
        value: index as f64,
        reason: "the attachment at this index in TubeAttachments names an entity with no \
                 GlobalTransform (despawned?); TubeRejected::target is that entity",
    }
}

pub(crate) fn read_reactions(
    mut tubes: Query<(
        &TubeAttachments,
        &TubeBody,
        &GlobalTransform,
        &AttachmentState,
        &mut TubeReactions,
    )>,
) {
    for (attachments, body, tube_global, state, mut reactions) in &mut tubes {
        if !placed(tube_global) {
            continue; // (paused: the last reactions stand)
        }
        let model = body.model();
        let (_, rot, _) = tube_global.to_scale_rotation_translation();
        reactions
            .0
            .resize(attachments.0.len(), TubeReaction::default());
        let slots = state.0.iter().map(Some).chain(std::iter::repeat(None));
        for ((a, out), slot) in attachments.0.iter().zip(reactions.0.iter_mut()).zip(slots) {
            if let Some(joint) = slot.and_then(|s| s.joint.as_ref()) {
                // A joint's load is on the tube, in world space already.
                *out = TubeReaction {
                    target: Some(a.target),
                    force: -to_vec3(joint.load.force),
                    torque: -to_vec3(joint.load.torque),
                };
                continue;
            }
            let Some(j) = node_index(a.node, model.spec()) else {
                *out = TubeReaction::default();
                continue;
            };
            let (force, torque) = model.node_load_on_support(j).unwrap_or_default();
            *out = TubeReaction {
                target: Some(a.target),
                force: rot * to_vec3(force),
                torque: if a.orientation {
                    rot * to_vec3(torque)
                } else {
                    Vec3::ZERO
                },
            };
        }
    }
}
