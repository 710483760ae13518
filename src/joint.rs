//! Attachments held by joints: a tube's point between nodes held at an
//! entity's pose, and a tube's point joined to another tube's
//! ([`TubeAttachment::ball_to_tube`](crate::TubeAttachment::ball_to_tube)),
//! through [`tube_spline::joint`].
//!
//! An attachment at a node holds it by a support, prescribed in
//! [`TubeSet::Prepare`] (`crate::attach`). Any other is a joint: the tubes
//! it reaches step together here, in [`TubeSet::Step`] before the other
//! tubes (and before contacts), each step followed by the joint solve, so
//! that the held points are on their targets at the end of every step and
//! [`TubeReactions`](crate::TubeReactions) reads the joints' loads. A
//! target away from its point is approached at
//! [`APPROACH_SPEED`] (a tube-to-tube gap closes at it).
//!
//! Trade-off: the joined tubes step one after another on this system's
//! thread (the others in parallel), and a jointed tube stays awake.

use bevy::prelude::*;
use nalgebra::{Isometry3, Rotation3, Translation3, Vector3};
use tube_spline::TubeError;
use tube_spline::joint::{Joint, JointLoad, JointSolver, JointTarget, JointTubes};

use crate::attach::{
    APPROACH_ANGULAR_SPEED, APPROACH_GAP_ANGLE, APPROACH_GAP_ELEMENTS, APPROACH_SPEED,
    AttachmentState, TargetPose, TubeAttachments, current_pose, missing_target,
};
use crate::body::{TubeBody, placed, to_unit_quaternion, to_vector3};
use crate::messages::{Check, TubeRejected, TubeReports};
use crate::{TubeSamples, TubeSettings, TubeSleep};

/// What a joint attachment keeps from step to step.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct JointSlot {
    /// Its load on the tube (world space) \[N, N·m\].
    pub(crate) load: JointLoad,
    /// A pose target: the position held now (approaching the target's)
    /// \[m\]. A tube target: the other point minus this one \[m\].
    held: Vector3<f64>,
    /// A pose target: the section frame held now. A tube weld: the other
    /// section's frame in this one's.
    frame: Rotation3<f64>,
    /// A pose target: the held pose has reached the target's once (until
    /// then the gap the attachment was made with closes at the approach
    /// speeds, however small: a rod's point jumped even a few centimetres
    /// in one step leaves it with the step's whole velocity and diverged).
    caught: bool,
}

/// The joint solve's lists and scratch, kept between steps.
#[derive(Resource, Default)]
pub(crate) struct JointScratch {
    entities: Vec<Entity>,
    placements: Vec<Isometry3<f64>>,
    joints: Vec<Joint>,
    /// Per joint: the tube whose attachment it is, and its index there.
    owners: Vec<(Entity, usize)>,
    /// Per joint: first held this step (a tube target takes its gap then).
    fresh: Vec<bool>,
    failures: Vec<(Entity, Entity, TubeError)>,
    /// Old entity index → kept index (compacting the list).
    remap: Vec<usize>,
    kept: Vec<Entity>,
    solver: JointSolver,
}

type JoinedItem = (
    Entity,
    &'static mut TubeBody,
    &'static GlobalTransform,
    Option<&'static TubeAttachments>,
    Option<&'static mut AttachmentState>,
    &'static mut TubeSamples,
    &'static mut TubeSleep,
    &'static mut TubeReports,
);

/// The joined tubes, by their index in `entities`, straight from the query.
struct Joined<'a, 'w, 's> {
    bodies: &'a mut Query<'w, 's, JoinedItem>,
    entities: &'a [Entity],
    placements: &'a [Isometry3<f64>],
}

impl JointTubes for Joined<'_, '_, '_> {
    fn count(&self) -> usize {
        self.entities.len()
    }
    fn model(&self, index: usize) -> &dyn tube_spline::TubeModel {
        let item = self
            .bodies
            .get(self.entities[index])
            .expect("listed from the query");
        item.1.model()
    }
    fn model_mut(&mut self, index: usize) -> &mut dyn tube_spline::TubeModel {
        let item = self
            .bodies
            .get_mut(self.entities[index])
            .expect("listed from the query");
        // (Renews the energy guard's reference: a joint does work.)
        item.1.into_inner().model_mut()
    }
    fn placement(&self, index: usize) -> Isometry3<f64> {
        self.placements[index]
    }
}

/// A `GlobalTransform` as an isometry (its scale is refused elsewhere).
fn isometry(g: &GlobalTransform) -> Isometry3<f64> {
    let (_, r, t) = g.to_scale_rotation_translation();
    Isometry3::from_parts(Translation3::from(to_vector3(t)), to_unit_quaternion(r))
}

/// The index of `e` in `list`, added if new.
fn index_of(list: &mut Vec<Entity>, e: Entity) -> usize {
    list.iter().position(|x| *x == e).unwrap_or_else(|| {
        list.push(e);
        list.len() - 1
    })
}

/// `from` moved towards `to`: at once if within `near`, else by `step`.
fn approach(from: Vector3<f64>, to: Vector3<f64>, near: f64, step: f64) -> Vector3<f64> {
    let gap = to - from;
    let d = gap.norm();
    if d <= near.max(step) {
        to
    } else {
        from + gap * (step / d)
    }
}

/// The frame `from` turned towards `to`, as [`approach`] (angles \[rad\]).
fn turn_towards(from: Rotation3<f64>, to: Rotation3<f64>, near: f64, step: f64) -> Rotation3<f64> {
    let turn = tube_spline::geometry::rotation_vector(&(to * from.inverse()));
    let angle = turn.norm();
    if angle <= near.max(step) {
        to
    } else {
        Rotation3::from_scaled_axis(turn * (step / angle)) * from
    }
}

/// Step the tubes that joints reach, each step followed by the joint solve
/// (see the module docs).
#[allow(clippy::too_many_arguments)]
pub(crate) fn step_joined(
    mut bodies: Query<JoinedItem>,
    targets: Query<TargetPose>,
    mut scratch: ResMut<JointScratch>,
    time: Res<Time<Fixed>>,
    settings: Res<TubeSettings>,
    mut rejected: MessageWriter<TubeRejected>,
) {
    let dt = time.timestep().as_secs_f64();
    let scratch = &mut *scratch;
    scratch.entities.clear();
    scratch.joints.clear();
    scratch.owners.clear();
    scratch.fresh.clear();
    scratch.failures.clear();
    // The joints, from the attachments that are not at a node.
    for (entity, body, global, attachments, state, ..) in &mut bodies {
        let (Some(attachments), Some(mut state)) = (attachments, state) else {
            continue;
        };
        let slots = &mut state.0;
        slots.resize_with(attachments.0.len(), Default::default);
        let spec = body.model().spec();
        for (index, (a, slot)) in attachments.0.iter().zip(slots.iter_mut()).enumerate() {
            let s = match a.node.locate(spec) {
                Ok((_, Some(_))) if a.target_point.is_none() => {
                    slot.joint = None; // a node: held by its support
                    continue;
                }
                Ok((s, _)) => s,
                Err(_) => continue, // (said by `drive_attachments`)
            };
            if !placed(global) {
                continue;
            }
            let this = isometry(global);
            let model = body.model();
            let (Ok(p), Ok(f)) = (model.position_at(s), model.frame_at(s)) else {
                continue;
            };
            let (point, frame) = (
                (this * nalgebra::Point3::from(p)).coords,
                this.rotation.to_rotation_matrix() * f,
            );
            let h = spec.element_length();
            let started = slot.joint.is_some();
            let kept = slot.joint.get_or_insert_default();
            let target = match a.target_point {
                None => {
                    let Some(pose) = current_pose(&targets, a.target) else {
                        scratch
                            .failures
                            .push((entity, a.target, missing_target(index)));
                        continue;
                    };
                    let offset = *slot.taken.get_or_insert_with(|| {
                        if a.where_it_is {
                            let here = Transform::from_translation(crate::body::to_vec3(point))
                                .with_rotation(crate::body::to_quat(frame));
                            GlobalTransform::from(here).reparented_to(&pose)
                        } else {
                            a.offset
                        }
                    });
                    let world = isometry(&pose.mul_transform(offset));
                    let want = (
                        world.translation.vector,
                        world.rotation.to_rotation_matrix(),
                    );
                    if !started {
                        (kept.held, kept.frame) = (point, frame);
                    }
                    let before = (kept.held, kept.frame);
                    // Once caught up, a target moving less than an element
                    // (or APPROACH_GAP_ANGLE) a step is followed at once.
                    let (near, near_angle) = if kept.caught {
                        (APPROACH_GAP_ELEMENTS * h, APPROACH_GAP_ANGLE)
                    } else {
                        (0.0, 0.0)
                    };
                    kept.held = approach(kept.held, want.0, near, APPROACH_SPEED * dt);
                    kept.frame =
                        turn_towards(kept.frame, want.1, near_angle, APPROACH_ANGULAR_SPEED * dt);
                    kept.caught |= kept.held == want.0 && kept.frame == want.1;
                    // (How fast the held pose moves: the joint's velocity target.)
                    let turned = kept.frame * before.1.inverse();
                    JointTarget::Pose {
                        position: kept.held,
                        frame: kept.frame,
                        velocity: (kept.held - before.0) / dt,
                        angular_velocity: tube_spline::geometry::rotation_vector(&turned) / dt,
                    }
                }
                // (Its arc length, and on the first hold its gap, are read
                // from the other tube once it is known to be one.)
                Some(_) => JointTarget::Tube {
                    index: index_of(&mut scratch.entities, a.target),
                    s: 0.0,
                    offset: kept.held,
                    relative: kept.frame,
                    offset_velocity: Vector3::zeros(),
                },
            };
            let tube = index_of(&mut scratch.entities, entity);
            scratch.joints.push(Joint {
                tube,
                s,
                target,
                weld: a.orientation,
                load: kept.load,
            });
            scratch.owners.push((entity, index));
            scratch.fresh.push(!started);
        }
    }
    if scratch.joints.is_empty() {
        for (_, mut body, ..) in &mut bodies {
            // (Written only when it changes: no change detection for nothing.)
            if body.joined {
                body.joined = false;
            }
        }
        return;
    }
    // Placements, and the tube targets' points (their `s` and first offset).
    placements(&bodies, scratch);
    let mut k = 0;
    while k < scratch.joints.len() {
        let (owner, index) = scratch.owners[k];
        let result = resolve_tube_target(&mut bodies, scratch, k);
        let checked = result.and_then(|()| {
            let joined = Joined {
                bodies: &mut bodies,
                entities: &scratch.entities,
                placements: &scratch.placements,
            };
            scratch.joints[k].check(&joined)
        });
        match checked {
            Ok(()) => k += 1,
            Err(error) => {
                let target = bodies
                    .get(owner)
                    .ok()
                    .and_then(|b| b.3.map(|a| a.0[index].target))
                    .unwrap_or(owner);
                scratch.failures.push((owner, target, error));
                scratch.joints.swap_remove(k);
                scratch.owners.swap_remove(k);
                scratch.fresh.swap_remove(k);
            }
        }
    }
    compact(scratch);
    placements(&bodies, scratch);
    // Which tubes this system steps (the rest: `step_bodies`).
    for (e, mut body, _, _, _, _, mut sleep, _) in &mut bodies {
        let joined = scratch.joints.iter().any(|j| {
            scratch.entities[j.tube] == e
                || matches!(j.target, JointTarget::Tube { index, .. } if scratch.entities[index] == e)
        });
        if body.joined != joined {
            body.joined = joined; // (as above)
        }
        if joined {
            sleep.sleeping = false;
            sleep.still_for = 0.0;
        }
    }
    let stepped = step_and_solve(&mut bodies, scratch, settings.substeps.max(1));
    if let Err((owner, error)) = stepped {
        scratch.failures.push((owner, owner, error));
    }
    // The loads back to the attachments; each joined tube's loads rebuilt
    // next step (they hold the joints' now).
    for (k, &(owner, index)) in scratch.owners.iter().enumerate() {
        if let Ok((_, _, _, _, Some(mut state), ..)) = bodies.get_mut(owner)
            && let Some(joint) = state.0.get_mut(index).and_then(|s| s.joint.as_mut())
        {
            joint.load = scratch.joints[k].load;
        }
    }
    let every_step = settings.sample_every_step;
    for (_, mut body, global, _, _, mut samples, ..) in &mut bodies {
        if !body.joined {
            continue;
        }
        body.loads_dirty = true;
        if every_step {
            crate::plugin::sample(&mut body, global, &mut samples);
        } else {
            body.unsampled = true;
        }
    }
    report(&mut bodies, scratch, &mut rejected);
}

/// Each listed entity's placement (world; identity for one that is not a
/// placed tube, which no joint then reaches).
fn placements(bodies: &Query<JoinedItem>, scratch: &mut JointScratch) {
    scratch.placements.clear();
    for &e in &scratch.entities {
        let placement = bodies
            .get(e)
            .ok()
            .filter(|b| placed(b.2))
            .map(|b| isometry(b.2));
        scratch
            .placements
            .push(placement.unwrap_or_else(Isometry3::identity));
    }
}

/// Keep only the tubes the remaining joints reach, in order.
fn compact(scratch: &mut JointScratch) {
    let n = scratch.entities.len();
    scratch.remap.clear();
    scratch.remap.resize(n, usize::MAX);
    scratch.kept.clear();
    for j in &mut scratch.joints {
        let mut keep = |i: usize| -> usize {
            if scratch.remap[i] == usize::MAX {
                scratch.remap[i] = scratch.kept.len();
                scratch.kept.push(scratch.entities[i]);
            }
            scratch.remap[i]
        };
        j.tube = keep(j.tube);
        if let JointTarget::Tube { index, .. } = &mut j.target {
            *index = keep(*index);
        }
    }
    std::mem::swap(&mut scratch.entities, &mut scratch.kept);
}

/// Joint `k`'s tube target against its tube: the point's arc length, and
/// on the first hold the gap and the relative frame as they are; then the
/// gap closing (unless kept, `TubeAttachment::where_it_is`).
fn resolve_tube_target(
    bodies: &mut Query<JoinedItem>,
    scratch: &mut JointScratch,
    k: usize,
) -> Result<(), TubeError> {
    let j = scratch.joints[k];
    let JointTarget::Tube { index, .. } = j.target else {
        return Ok(());
    };
    let (owner, a_index) = scratch.owners[k];
    let other_e = scratch.entities[index];
    let not_a_tube = || TubeError::InvalidParameter {
        field: "attachment.target",
        value: a_index as f64,
        reason: "a tube-to-tube attachment's target must be another tube (an entity with a Tube)",
    };
    if owner == other_e {
        return Err(not_a_tube());
    }
    let world = |model: &dyn tube_spline::TubeModel, place: Isometry3<f64>, s: f64| {
        let (p, f) = (model.position_at(s)?, model.frame_at(s)?);
        Ok::<_, TubeError>((
            (place * nalgebra::Point3::from(p)).coords,
            place.rotation.to_rotation_matrix() * f,
        ))
    };
    let (s_other, gap, relative, keep_gap, dt) = {
        let this = bodies.get(owner).map_err(|_| not_a_tube())?;
        let other = bodies.get(other_e).map_err(|_| not_a_tube())?;
        let a = this.3.map(|a| &a.0[a_index]).ok_or_else(not_a_tube)?;
        let other_point = a.target_point.ok_or_else(not_a_tube)?;
        let (s_other, _) = other_point.locate(other.1.model().spec())?;
        let (po, fo) = world(other.1.model(), scratch.placements[index], s_other)?;
        let (pt, ft) = world(this.1.model(), scratch.placements[j.tube], j.s)?;
        (
            s_other,
            po - pt,
            ft.inverse() * fo,
            a.where_it_is,
            this.1.dt,
        )
    };
    let fresh = scratch.fresh[k];
    let JointTarget::Tube {
        s,
        offset,
        relative: r,
        offset_velocity,
        ..
    } = &mut scratch.joints[k].target
    else {
        unreachable!("a tube target, matched above");
    };
    *s = s_other;
    if fresh {
        (*offset, *r) = (gap, relative);
    }
    let before = *offset;
    if !keep_gap {
        // The gap closes at APPROACH_SPEED, however small (see
        // `JointSlot::caught`).
        *offset = approach(*offset, Vector3::zeros(), 0.0, APPROACH_SPEED * dt);
    }
    *offset_velocity = (*offset - before) / dt;
    let (offset, relative) = (*offset, *r);
    if let Ok((_, _, _, _, Some(mut state), ..)) = bodies.get_mut(owner)
        && let Some(joint) = state.0.get_mut(a_index).and_then(|s| s.joint.as_mut())
    {
        (joint.held, joint.frame) = (offset, relative);
    }
    Ok(())
}

/// The joined tubes' steps, each followed by the joint solve. On a step
/// that fails, the tube is reset as by `step_bodies` and the solve waits.
fn step_and_solve(
    bodies: &mut Query<JoinedItem>,
    scratch: &mut JointScratch,
    substeps: u32,
) -> Result<(), (Entity, TubeError)> {
    let owner = scratch.owners.first().map_or(Entity::PLACEHOLDER, |o| o.0);
    for substep in 0..substeps {
        let mut joined = Joined {
            bodies,
            entities: &scratch.entities,
            placements: &scratch.placements,
        };
        if substep == 0 {
            // (Later substeps: `resolve` left the loads that carry on.)
            JointSolver::apply_loads(&mut joined, &scratch.joints).map_err(|e| (owner, e))?;
        }
        for &e in &scratch.entities {
            let Ok((_, mut body, ..)) = joined.bodies.get_mut(e) else {
                continue;
            };
            if !body.step_or_diverge() {
                return Ok(()); // (reset in `write_back`; the solve waits)
            }
        }
        scratch
            .solver
            .resolve(&mut joined, &mut scratch.joints)
            .map_err(|e| (owner, e))?;
    }
    Ok(())
}

/// Say each failure once per cause; clear the tubes that had none.
fn report(
    bodies: &mut Query<JoinedItem>,
    scratch: &mut JointScratch,
    rejected: &mut MessageWriter<TubeRejected>,
) {
    for (e, _, _, attachments, _, _, _, mut reports) in bodies.iter_mut() {
        if attachments.is_none() {
            continue;
        }
        match scratch.failures.iter().position(|f| f.0 == e) {
            Some(i) => {
                let (_, target, error) = scratch.failures.swap_remove(i);
                reports.reject(rejected, e, Check::Joints, Some(target), error);
            }
            None => reports.clear(Check::Joints),
        }
    }
}
