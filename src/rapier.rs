//! Rapier rigid bodies as attachment targets, both ways (feature `rapier`).
//!
//! A [`TubeAttachment`](crate::TubeAttachment) may name a bevy_rapier3d
//! rigid body as its target. What happens depends on the body's type:
//!
//! | target | coupling |
//! |---|---|
//! | `RigidBody::Fixed`, `KinematicPositionBased`, `KinematicVelocityBased`, or no rapier body | the node is **driven**: prescribed to the body's pose every fixed step (through the support the attachment adds); the tube's pull is in [`TubeReactions`] for a haptic device |
//! | `RigidBody::Dynamic` | the node **carries** the body: the body's mass and moments of inertia are lumped into the node (part of the tube's implicit system, so any mass ratio is stable), what rapier does to the body (gravity, contacts, joints, forces) is handed to the node as a load, and the tube's node motion is written back to the body |
//!
//! ## Why carry instead of a joint force
//!
//! Coupling a light body to a stiff tube through forces exchanged once a step
//! (the tube's reaction applied to the body in rapier, the body's pose
//! prescribed to the tube) is the classic staggered scheme that explodes
//! when the body's mass is small against the tube's stiffness times `dt²`.
//! Lumping the body into the node puts it inside the tube's implicit
//! Newmark step instead: the end-mass frequency of a bar carrying a body
//! comes out of the tube's own solve (test: `tests/rapier.rs`, mass ratios
//! 1e-3 to 1e3 at one `dt`). Rapier still owns the body's contacts: each
//! step the velocity change rapier gave the body, `Δv`, becomes the force
//! `m Δv / dt` (and torque `I Δω / dt`) on the node, one step late. That
//! force is bounded by the impulses rapier computed for the body's own
//! mass, and the node is at least as heavy, so the lag under-relaxes; it
//! never amplifies.
//!
//! What lumping leaves out: the coupling between the node's translation and
//! rotation when the body's centre of mass is off the node (the moments of
//! inertia are taken about the node, parallel-axis theorem, and split into
//! the part about the tube's axis and the mean of the two across it). Put
//! the attachment at the centre of mass for an exact end mass. A ball
//! attachment lumps the mass only and leaves the body's rotation to rapier.
//! A carried body keeps its tube awake, and rapier's sleeping is turned off
//! for it (a sleeping body would stop reporting its weight).
//!
//! ## Ordering, in the tube's schedule (`FixedUpdate` by default)
//!
//! Add rapier in the same schedule:
//! `RapierPhysicsPlugin::<NoUserData>::default().in_fixed_schedule()`.
//! One fixed step then runs:
//!
//! 1. rapier `PhysicsSet::SyncBackend`: takes the bodies' `Transform`s and
//!    `Velocity`s, the ones written by the tube at the end of the previous
//!    step among them; [`TubeRapierPlugin`] has set rapier's timestep to
//!    `Time<Fixed>`'s just before.
//! 2. rapier `StepSimulation`, `Writeback`: bodies move; `Transform` and
//!    `Velocity` hold the result.
//! 3. [`TubeSet::Prepare`]: driven nodes are prescribed to their targets'
//!    new poses (read from `Transform`, current after rapier's writeback);
//!    carried bodies' velocity changes become node loads.
//! 4. [`TubeSet::Step`]: the tube steps with the carried masses in it.
//! 5. [`TubeSet::Writeback`]: reactions, then carried bodies get the node's
//!    pose and velocity (`Transform`, `Velocity`), for rapier's next step.
//!
//! So a kinematic instrument and the tube end it holds agree at the end of
//! every fixed step, and a haptic loop reads [`TubeReactions`]
//! after step 5.

use bevy::ecs::lifecycle::Insert;
use bevy::prelude::*;
use bevy_rapier3d::plugin::context::{RapierContextEntityLink, RapierContextSimulation};
use bevy_rapier3d::plugin::{PhysicsSet, TimestepMode};
use bevy_rapier3d::prelude::{
    DefaultRapierContext, RapierConfiguration, ReadMassProperties, RigidBody, Sleeping, Velocity,
};
use nalgebra::Matrix3;
use tube_spline::{Field, TubeError};

use crate::attach::{
    AttachmentSlot, AttachmentState, TargetPose, TubeAttachments, TubeReaction, TubeReactions,
    current_pose, node_index,
};
use crate::body::{TubeBody, placed, placement_error, to_quat, to_vec3, to_vector3};
use crate::messages::{Check, TubeRejected, TubeReports};
use crate::{TubeSet, TubeSettings};

/// Couples attachments to rapier bodies (added by `TubePlugin` with the
/// `rapier` feature; see the module docs).
pub struct TubeRapierPlugin;

impl Plugin for TubeRapierPlugin {
    fn build(&self, app: &mut App) {
        let schedule = app.world().resource::<TubeSettings>().schedule;
        app.configure_sets(schedule, PhysicsSet::Writeback.before(TubeSet::Prepare))
            .add_systems(
                schedule,
                follow_fixed_timestep.before(PhysicsSet::SyncBackend),
            )
            .add_systems(
                schedule,
                follow_rapier_gravity
                    .before(crate::plugin::apply_loads)
                    .in_set(TubeSet::Prepare)
                    .run_if(|s: Res<TubeSettings>| !s.own_gravity),
            )
            .add_systems(
                schedule,
                (
                    lump_carried_bodies
                        .after(crate::plugin::build_bodies)
                        .before(crate::plugin::apply_loads)
                        .before(crate::attach::drive_attachments),
                    carried_loads.after(crate::plugin::apply_loads),
                )
                    .in_set(TubeSet::Prepare),
            )
            .add_systems(
                schedule,
                write_carried_bodies
                    .in_set(TubeSet::Writeback)
                    .after(crate::plugin::write_back)
                    .after(crate::attach::read_reactions),
            )
            .add_observer(prepare_targets);
    }
}

/// [`TubeGravity`](crate::TubeGravity) takes the gravity of rapier's
/// default context (written only when it differs: a change reloads every
/// tube).
fn follow_rapier_gravity(
    config: Query<&RapierConfiguration, With<DefaultRapierContext>>,
    mut gravity: ResMut<crate::TubeGravity>,
) {
    if let Ok(c) = config.single()
        && gravity.0 != c.gravity
    {
        gravity.0 = c.gravity;
    }
}

/// One carried body, as the tube last saw it.
pub(crate) struct Carried {
    /// The body.
    target: Entity,
    /// The node it is lumped into.
    node: usize,
    /// `[mass, transverse, axial]` now lumped into the node.
    lumped: [f64; 3],
    /// What was last written to the body (`None` before the first write:
    /// the body starts at rest with its tube).
    written: Option<Written>,
    /// The velocities rapier gave the body over its step, position
    /// corrections included (for the reaction).
    seen: (Vec3, Vec3),
}

/// A carried body's state as written after a tube step (world space).
#[derive(Clone, Copy)]
struct Written {
    /// Velocity of the centre of mass [m/s] and angular velocity [rad/s].
    linear: Vec3,
    angular: Vec3,
    /// Centre of mass [m] and orientation.
    com: Vec3,
    rotation: Quat,
}

/// The share of rapier's position corrections handed to the node as a
/// velocity change. The correction reaches the node a step late, as a spring
/// of up to `m / dt²` (the body's mass) on a node at least as heavy; a
/// delayed spring on a mass `M` is stable for `k dt² / M` below about 1, so
/// half of it keeps a margin. Joints and contacts then hold to twice rapier's
/// own error.
const CORRECTION_SHARE: f32 = 0.25;

/// How rapier moves a body over one step of `substeps` substeps (its
/// `num_solver_iterations` times `TimestepMode`'s substeps): under a
/// constant force the centre of mass goes from `x` to
/// `x + dt (c1 v' + c0 v)`, `c1 = (n+1)/2n`, `c0 = (n-1)/2n`, with `v`, `v'`
/// the velocities before and after. What it moved beyond that is a position
/// correction (joints, contacts) that rapier keeps out of `Velocity`.
#[derive(Clone, Copy)]
struct RapierMotion {
    // (see CORRECTION_SHARE)
    c0: f32,
    c1: f32,
    dt: f32,
}

impl RapierMotion {
    fn new(substeps: usize, dt: f32) -> Self {
        let n = substeps.max(1) as f32;
        Self {
            c0: (n - 1.0) / (2.0 * n),
            c1: (n + 1.0) / (2.0 * n),
            dt,
        }
    }

    /// The velocity [m/s] of the position correction that took the centre
    /// of mass from `from` (velocity `v0`) to `com` (velocity `v1`): none
    /// within the f32 resolution of the positions (a few ulps of 1 m would
    /// otherwise become a heavy body's `m ulp / dt²`).
    fn position_correction(&self, com: Vec3, from: Vec3, v0: Vec3, v1: Vec3) -> Vec3 {
        let e = com - (from + (v1 * self.c1 + v0 * self.c0) * self.dt);
        let resolution = 8.0 * f32::EPSILON * com.abs().max(from.abs()).max_element().max(1e-3);
        if e.abs().max_element() <= resolution {
            Vec3::ZERO
        } else {
            e * (CORRECTION_SHARE / self.dt)
        }
    }

    /// The same for orientations [rad/s].
    fn rotation_correction(&self, now: Quat, from: Quat, w0: Vec3, w1: Vec3) -> Vec3 {
        let predicted = Quat::from_scaled_axis((w1 * self.c1 + w0 * self.c0) * self.dt) * from;
        let e = rotation_vector(now * predicted.inverse());
        if e.abs().max_element() <= 8.0 * f32::EPSILON {
            Vec3::ZERO
        } else {
            e * (CORRECTION_SHARE / self.dt)
        }
    }
}

/// The rotation vector of `q` in `(-π, π]` [rad].
fn rotation_vector(q: Quat) -> Vec3 {
    let (axis, angle) = q.to_axis_angle();
    let angle = if angle > std::f32::consts::PI {
        angle - std::f32::consts::TAU
    } else {
        angle
    };
    axis * angle
}

/// Rapier's timestep is the fixed one, so a body and a tube step together.
fn follow_fixed_timestep(mode: Option<ResMut<TimestepMode>>, time: Res<Time<Fixed>>) {
    let Some(mut mode) = mode else { return };
    let dt = time.timestep().as_secs_f32();
    let substeps = match *mode {
        TimestepMode::Fixed { dt: d, .. } if d == dt => return,
        TimestepMode::Fixed { substeps, .. } => substeps,
        _ => 1,
    };
    *mode = TimestepMode::Fixed { dt, substeps };
}

/// Targets that are rapier bodies get what the coupling reads and writes:
/// `Velocity`, `ReadMassProperties`, and (dynamic ones) no sleeping.
fn prepare_targets(
    add: On<Insert, TubeAttachments>,
    tubes: Query<&TubeAttachments>,
    bodies: Query<&RigidBody>,
    mut commands: Commands,
) {
    let Ok(attachments) = tubes.get(add.entity) else {
        return;
    };
    for a in &attachments.0 {
        let Ok(kind) = bodies.get(a.target) else {
            continue;
        };
        let mut target = commands.entity(a.target);
        target.try_insert_if_new((Velocity::default(), ReadMassProperties::default()));
        if *kind == RigidBody::Dynamic {
            target.try_insert(Sleeping::disabled());
        }
    }
}

/// The body's `[mass, transverse, axial]` about the node, in the node's
/// frame (its third axis the tube's tangent). `orientation: false` lumps
/// the mass only.
fn lumped_inertia(props: &ReadMassProperties, offset: &Transform, orientation: bool) -> [f64; 3] {
    let m = props.mass as f64;
    if !orientation {
        return [m, 0.0, 0.0];
    }
    let principal = nalgebra::Matrix3::from_diagonal(&to_vector3(props.principal_inertia));
    let frame = mat(props.principal_inertia_local_frame);
    let r = to_vector3(props.local_center_of_mass - offset.translation);
    // About the node, in the body's frame (parallel axes), then in the node's.
    let about_node = frame * principal * frame.transpose()
        + (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * m;
    let to_node = mat(offset.rotation);
    let i = to_node.transpose() * about_node * to_node;
    [m, 0.5 * (i[(0, 0)] + i[(1, 1)]), i[(2, 2)]]
}

fn mat(q: Quat) -> Matrix3<f64> {
    let m = Mat3::from_quat(q);
    Matrix3::from_fn(|r, c| m.col(c)[r] as f64)
}

/// The body's world inertia tensor about its centre of mass.
fn world_inertia(props: &ReadMassProperties, body_rotation: Quat) -> Matrix3<f64> {
    let principal = Matrix3::from_diagonal(&to_vector3(props.principal_inertia));
    let r = mat(body_rotation * props.principal_inertia_local_frame);
    r * principal * r.transpose()
}

/// The force \[N\] and the torque about the node \[N·m\] that change a
/// body's velocities by `(Δv, Δω)` (centre of mass, world) over `dt`, its
/// centre of mass `lever` from the node; no torque for a ball attachment.
fn load_at_node(
    props: &ReadMassProperties,
    rotation: Quat,
    (dv, dw): (Vec3, Vec3),
    lever: Vec3,
    orientation: bool,
    dt: f32,
) -> (Vec3, Vec3) {
    let force = dv * (props.mass / dt);
    if !orientation {
        return (force, Vec3::ZERO);
    }
    let spin = to_vec3(world_inertia(props, rotation) * to_vector3(dw)) / dt;
    (force, spin + lever.cross(force))
}

/// Decide which attachments carry a dynamic body and keep their mass in the
/// node (a refactorisation when it changes, never otherwise). A body no
/// longer carried (despawned, no longer dynamic or massive, its attachment
/// removed or moved to another node or target, the tube's `TubeAttachments`
/// removed) is taken off its node again, and the tube's loads are rebuilt
/// without its last load.
#[allow(clippy::type_complexity)]
fn lump_carried_bodies(
    mut tubes: Query<(
        Entity,
        Option<&TubeAttachments>,
        &mut TubeBody,
        &mut AttachmentState,
        &mut TubeReports,
    )>,
    bodies: Query<(&RigidBody, &ReadMassProperties)>,
    mut rejected: MessageWriter<TubeRejected>,
) {
    for (entity, attachments, mut body, mut state, mut reports) in &mut tubes {
        let list = attachments.map_or(&[][..], |a| &a.0[..]);
        if list.is_empty() && state.0.is_empty() {
            continue;
        }
        let rebuilt = body.is_added();
        let slots = &mut state.0;
        let mut changed = false;
        let mut failed = None;
        // Attachments removed: their bodies are no longer carried.
        for slot in slots.drain(list.len().min(slots.len())..) {
            if let Some(c) = slot.carried {
                changed = true;
                if let Err(error) = take_off(&mut body, &c, rebuilt) {
                    failed = Some((Some(c.target), error));
                }
            }
        }
        slots.resize_with(list.len(), AttachmentSlot::default);
        let mut carries = false;
        for (a, slot) in list.iter().zip(slots.iter_mut()) {
            let dynamic = matches!(bodies.get(a.target), Ok((RigidBody::Dynamic, _)));
            let node = node_index(a.node, body.model().spec()).filter(|_| a.target_point.is_none());
            let Some(j) = node else {
                // A body is lumped into a node; between nodes (or on another
                // tube) there is none to carry it.
                if dynamic && a.target_point.is_none() {
                    failed = Some((
                        Some(a.target),
                        TubeError::Unsupported {
                            what: "a dynamic rapier body carried between nodes",
                            use_instead: "an attachment at a node (TubePoint::Index)",
                        },
                    ));
                }
                if let Some(c) = slot.carried.take() {
                    changed = true;
                    let _ = take_off(&mut body, &c, rebuilt);
                }
                continue;
            };
            if rebuilt && let Some(c) = slot.carried.as_mut() {
                // A new model starts with none (lumped again below).
                (c.lumped, c.node) = ([0.0; 3], j);
            }
            // Carried elsewhere (another node or target): off where it was first.
            if let Some(c) = slot
                .carried
                .take_if(|c| c.node != j || c.target != a.target)
            {
                changed = true;
                if let Err(error) = take_off(&mut body, &c, rebuilt) {
                    failed = Some((Some(c.target), error));
                }
            }
            let want = match bodies.get(a.target) {
                Ok((RigidBody::Dynamic, props)) if props.mass > 0.0 => {
                    Some(lumped_inertia(props, &a.offset, a.orientation))
                }
                _ => None,
            };
            let had = slot.carried.as_ref().map_or([0.0; 3], |c| c.lumped);
            let target = want.unwrap_or([0.0; 3]);
            if target != had {
                match lump(&mut body, j, had, target) {
                    Ok(lumped) => {
                        if want.is_some() {
                            slot.carried
                                .get_or_insert(Carried {
                                    target: a.target,
                                    node: j,
                                    lumped,
                                    written: None,
                                    seen: (Vec3::ZERO, Vec3::ZERO),
                                })
                                .lumped = lumped;
                        } else {
                            slot.carried = None;
                            changed = true;
                        }
                    }
                    Err(error) => {
                        failed = Some((Some(a.target), error));
                        // (The failed call left `had` on the node: off with it.)
                        if let Some(c) = slot.carried.take() {
                            changed = true;
                            let _ = take_off(&mut body, &c, rebuilt);
                        }
                        continue;
                    }
                }
            }
            carries |= slot.carried.is_some();
        }
        if carries || changed {
            // The carried loads change every step (and a body no longer
            // carried leaves none): rebuild the tube's loads.
            body.loads_dirty = true;
        }
        match failed {
            Some((target, error)) => {
                reports.reject(&mut rejected, entity, Check::Carried, target, error);
            }
            None => reports.clear(Check::Carried),
        }
    }
}

/// Take a carried body's inertia off its node (a new model, `rebuilt`, has
/// none on it).
fn take_off(body: &mut TubeBody, c: &Carried, rebuilt: bool) -> Result<(), TubeError> {
    if rebuilt || c.lumped == [0.0; 3] {
        return Ok(());
    }
    lump(body, c.node, c.lumped, [0.0; 3]).map(|_| ())
}

/// Move the node's lumped inertia from `had` to `target`; the
/// Euler-Bernoulli beam has no rotational DOF for the transverse part and
/// takes the rest.
fn lump(
    body: &mut TubeBody,
    node: usize,
    had: [f64; 3],
    target: [f64; 3],
) -> Result<[f64; 3], TubeError> {
    let delta = |t: [f64; 3]| [t[0] - had[0], t[1] - had[1], t[2] - had[2]];
    let d = delta(target);
    match add_carried(body, node, d) {
        Err(TubeError::InvalidParameter {
            field: "transverse",
            ..
        }) => {
            let without = [target[0], had[1], target[2]];
            add_carried(body, node, delta(without))?;
            Ok(without)
        }
        r => r.map(|()| target),
    }
}

/// `add_node_inertia` for a carried body, noted on the body (a snapshot
/// leaves it out).
fn add_carried(body: &mut TubeBody, node: usize, d: [f64; 3]) -> Result<(), TubeError> {
    body.model_mut().add_node_inertia(node, d[0], d[1], d[2])?;
    body.carried_lumps.push(tube_spline::snapshot::LumpedBody {
        node,
        mass: d[0],
        transverse: d[1],
        axial: d[2],
    });
    Ok(())
}

/// What rapier did to each carried body over its step, as loads on the node.
#[allow(clippy::type_complexity)]
fn carried_loads(
    mut tubes: Query<(
        Entity,
        &TubeAttachments,
        &mut TubeBody,
        &GlobalTransform,
        &mut AttachmentState,
        &mut TubeReports,
    )>,
    bodies: Query<(
        &Velocity,
        &ReadMassProperties,
        Option<&RapierContextEntityLink>,
    )>,
    contexts: Query<&RapierContextSimulation>,
    mode: Option<Res<TimestepMode>>,
    poses: Query<TargetPose>,
    time: Res<Time<Fixed>>,
    mut rejected: MessageWriter<TubeRejected>,
) {
    let dt = time.timestep().as_secs_f32();
    let outer = match mode.as_deref() {
        Some(TimestepMode::Fixed { substeps, .. }) => *substeps,
        _ => 1,
    };
    for (entity, attachments, mut body, tube_global, mut state, mut reports) in &mut tubes {
        if !placed(tube_global) {
            continue; // (refused by the plugin's placement check)
        }
        let to_local = tube_global.rotation().inverse();
        let mut failed = None;
        for (a, slot) in attachments.0.iter().zip(state.0.iter_mut()) {
            let Some(carried) = slot.carried.as_mut() else {
                continue;
            };
            let (Ok((velocity, props, link)), Some(pose)) =
                (bodies.get(a.target), current_pose(&poses, a.target))
            else {
                continue;
            };
            let finite = velocity.linear.is_finite() && velocity.angular.is_finite();
            if !(placed(&pose) && finite) {
                let error = if finite {
                    placement_error(&pose, "attachment.target")
                } else {
                    TubeError::NonFinite {
                        field: "attachment.target's Velocity",
                    }
                };
                failed = Some((Some(a.target), error));
                continue;
            }
            let inner = link
                .and_then(|l| contexts.get(l.0).ok())
                .map_or(1, |c| c.integration_parameters.num_solver_iterations);
            let Some(j) = node_index(a.node, body.model().spec()) else {
                continue;
            };
            let s =
                (j as f64 * body.model().spec().element_length()).min(body.model().spec().length());
            let motion = RapierMotion::new(inner * outer, dt);
            let (_, rotation, _) = pose.to_scale_rotation_translation();
            let com = pose.transform_point(props.local_center_of_mass);
            // What rapier did to the body: its velocities, from its motion
            // over the step where the last write is known. Rapier's joints and
            // contacts correct positions by a bias velocity it does not keep
            // in `Velocity`; the motion has it.
            let (lin, ang, seen) = match carried.written {
                Some(w) => (
                    w.linear,
                    w.angular,
                    (
                        velocity.linear
                            + motion.position_correction(com, w.com, w.linear, velocity.linear),
                        velocity.angular
                            + motion.rotation_correction(
                                rotation,
                                w.rotation,
                                w.angular,
                                velocity.angular,
                            ),
                    ),
                ),
                // Just carried: what it brings is its motion relative to
                // its node's, which its lumped mass already moves with (a
                // body caught on the fly; none where it was saved with its
                // tube). The node's motion as `write_carried_bodies` gives
                // it to the body.
                None => {
                    let model = body.model();
                    let node = model
                        .node_velocity(Field::Position, j)
                        .map(|v| tube_global.rotation() * to_vec3(v.value));
                    let turn = model
                        .field_at(Field::Rotation, s)
                        .map(|f| tube_global.rotation() * to_vec3(f.velocity));
                    match (node, turn) {
                        (Ok(v), Ok(w)) => {
                            let w = if a.orientation { w } else { velocity.angular };
                            let at = pose.mul_transform(a.offset).translation();
                            (
                                v + w.cross(com - at),
                                w,
                                (velocity.linear, velocity.angular),
                            )
                        }
                        (Err(error), _) | (_, Err(error)) => {
                            failed = Some((Some(a.target), error));
                            continue;
                        }
                    }
                }
            };
            carried.seen = seen;
            let node = pose.mul_transform(a.offset).translation();
            let (force, torque) = load_at_node(
                props,
                rotation,
                (seen.0 - lin, seen.1 - ang),
                com - node,
                a.orientation,
                dt,
            );
            let model = body.model_mut();
            let r = model
                .add_point_force(s, to_vector3(to_local * force))
                .and_then(|()| model.add_point_torque(s, to_vector3(to_local * torque)));
            if let Err(error) = r {
                failed = Some((Some(a.target), error));
            }
        }
        match failed {
            Some((target, error)) => {
                reports.reject(&mut rejected, entity, Check::CarriedLoads, target, error);
            }
            None => reports.clear(Check::CarriedLoads),
        }
    }
}

/// Give each carried body its node's pose and velocity, and report what the
/// tube did to it.
#[allow(clippy::type_complexity)]
fn write_carried_bodies(
    mut tubes: Query<(
        &TubeAttachments,
        &TubeBody,
        &GlobalTransform,
        &mut AttachmentState,
        &mut TubeReactions,
    )>,
    mut bodies: Query<
        (
            &mut Transform,
            &mut Velocity,
            &ReadMassProperties,
            Option<&ChildOf>,
        ),
        Without<TubeBody>,
    >,
    parents: Query<&GlobalTransform, Without<TubeBody>>,
    time: Res<Time<Fixed>>,
) {
    let dt = time.timestep().as_secs_f32();
    for (attachments, body, tube_global, mut state, mut reactions) in &mut tubes {
        if !placed(tube_global) {
            continue; // (paused: the bodies keep what rapier gives them)
        }
        let model = body.model();
        let cfg = model.spec();
        let (_, tube_rotation, _) = tube_global.to_scale_rotation_translation();
        for (k, (a, slot)) in attachments.0.iter().zip(state.0.iter_mut()).enumerate() {
            let Some(carried) = slot.carried.as_mut() else {
                continue;
            };
            let Ok((mut transform, mut velocity, props, parent)) = bodies.get_mut(a.target) else {
                continue;
            };
            let Some(j) = node_index(a.node, cfg) else {
                continue;
            };
            // (In f64: `j h` rounded to f32 may fall past `L`.)
            let s = (j as f64 * cfg.element_length()).min(cfg.length());
            let (Ok(p), Ok(q), Ok(v), Ok(turn)) = (
                model.position_at(s),
                model.frame_at(s),
                model.node_velocity(Field::Position, j),
                model.field_at(Field::Rotation, s),
            ) else {
                continue;
            };
            let p = tube_global.transform_point(to_vec3(p));
            let q = tube_rotation * to_quat(q);
            let v_node = tube_rotation * to_vec3(v.value);
            // The body's world pose from the node's: body · offset = node.
            let body_rotation = if a.orientation {
                q * a.offset.rotation.inverse()
            } else {
                let world = parent
                    .and_then(|c| parents.get(c.parent()).ok())
                    .map_or(*transform, |g| {
                        g.mul_transform(*transform).compute_transform()
                    });
                world.rotation
            };
            let body_translation = p - body_rotation * a.offset.translation;
            // The section's angular velocity at the step's end, as the
            // node's velocity is (a resumed tube has the same: its state).
            let omega = if a.orientation {
                tube_rotation * to_vec3(turn.velocity)
            } else {
                velocity.angular
            };
            let com = body_translation + body_rotation * props.local_center_of_mass;
            let v_com = v_node + omega.cross(com - p);
            let finite = [body_translation, v_com, omega]
                .iter()
                .all(|v| v.is_finite())
                && body_rotation.is_finite();
            if !finite {
                // A diverged tube never moves a body to NaN (it is reset next step).
                continue;
            }
            let world = Transform {
                translation: body_translation,
                rotation: body_rotation,
                scale: transform.scale,
            };
            let local = match parent.and_then(|c| parents.get(c.parent()).ok()) {
                Some(g) => {
                    let local = g.affine().inverse() * world.compute_affine();
                    Transform::from_matrix(local.into()).with_scale(transform.scale)
                }
                None => world,
            };
            if !local.is_finite() {
                // (A parent whose transform cannot place the body: the
                // body keeps its pose, never a NaN one.)
                continue;
            }
            *transform = local;
            velocity.linear = v_com;
            velocity.angular = omega;
            // What the tube did: the change from rapier's velocity to the node's.
            let (force, torque) = load_at_node(
                props,
                body_rotation,
                (v_com - carried.seen.0, omega - carried.seen.1),
                com - p,
                a.orientation,
                dt,
            );
            if let Some(out) = reactions.0.get_mut(k) {
                *out = TubeReaction {
                    target: Some(a.target),
                    force,
                    torque,
                };
            }
            carried.written = Some(Written {
                linear: v_com,
                angular: omega,
                com,
                rotation: body_rotation,
            });
        }
    }
}
