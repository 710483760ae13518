//! Collision (feature `collision`): the tube's cross-sections against the
//! rapier world and against each other, resolved through the tubes' own
//! factorisations.
//!
//! A [`TubeCollision`] on a tube entity makes it touch rapier colliders and
//! the other colliding tubes. After each fixed step, in [`TubeSet::Step`],
//! it:
//!
//! 1. samples `sections` cross-sections along each tube (a knob independent
//!    of `Nelt`), each a ball of the tube's outer radius `b`;
//! 2. asks rapier's broad phase which colliders each tube's bounding box
//!    (swept over the step) touches, and which other tubes' boxes overlap
//!    it: none, and that tube stops there (a scene with no colliders near
//!    the tube costs one BVH query);
//! 3. for each section and nearby collider: when the section moved more
//!    than `b / 2` relative to it over the step, sweeps its ball over the
//!    motion (parry's shape cast), so a wall it passed through or went deep
//!    into is met on the side it came from; otherwise (or if the sweep hit
//!    nothing) takes the overlap at the end of the step (parry's contact
//!    query: normal and depth). Between tubes: pairs of sections closer
//!    than the sum of their radii; with `self_collision`, sections of one
//!    tube further apart along it than `π b`; a tube whose `inside` names
//!    another stays within that tube's lumen (inner radius `a`: a guidewire
//!    in a catheter) instead of touching its outside;
//! 4. hands every contact to one [`tube_spline::contact::ContactSolver`]
//!    solve: the tubes move out through their step matrices'
//!    factorisations, a dynamic rapier body through its inverse mass and
//!    inertia (it takes the reaction: its `Transform` and `Velocity` are
//!    corrected, and it wakes up), fixed and kinematic bodies do not feel
//!    the tube; velocities into contacts are taken out (reversed by the
//!    restitution above 0.1 m/s), with Coulomb friction. Friction and
//!    restitution are the tube's and the collider's (rapier's `Friction`,
//!    `Restitution`; 0.5 and 0 without them), averaged;
//! 5. samples the corrected tubes again ([`TubeSamples`]) and lists the
//!    contacts in [`TubeContacts`].
//!
//! What it guarantees: a section whose swept ball hits a collider during
//! the step ends the step on the near side of it (to the solver's
//! residual), whatever the collider's thickness and the section's speed.
//! Between sections the tube is not tested: choose `sections` so that the
//! spacing `L / (sections - 1)` is below `b` or the obstacles' features.
//! Tube-tube contacts are tested at the end of the step only: two tubes
//! closing faster than about their radii per step can pass each other.
//! A dynamic body's corrected pose is written to its `Transform` as a
//! top-level entity's.

mod tubes;

use bevy::prelude::*;
use bevy_rapier3d::parry::math::Pose;
use bevy_rapier3d::parry::query::{ShapeCastOptions, cast_shapes, contact};
use bevy_rapier3d::parry::shape::{Ball, Shape};
use bevy_rapier3d::prelude::{
    CollisionGroups, QueryFilter, ReadRapierContext, RigidBody, Sleeping, Velocity,
};
use tube_spline::TubeError;
use tube_spline::contact::{Contact, ContactBody, ContactSolver, ContactTube, Obstacle};

use crate::body::{TubeBody, placed, to_unit_quaternion, to_vec3, to_vector3};
use crate::messages::{Check, TubeRejected, TubeReports};
use crate::{TubeSamples, TubeSet, TubeSettings};
use tubes::Sections;

/// Make a tube collide with rapier colliders and other colliding tubes
/// (see the module docs).
#[derive(Component, Clone, Debug, PartialEq)]
#[require(TubeContacts)]
pub struct TubeCollision {
    /// Cross-sections tested along the tube (`2..=`[`MAX_SECTIONS`];
    /// default 64), the first at `s = 0`, the last at `s = L`.
    pub sections: usize,
    /// The tube's Coulomb friction coefficient (finite, ≥ 0; default 0.5),
    /// averaged with the collider's or the other tube's.
    pub friction: f32,
    /// The tube's coefficient of restitution (`0..=1`; default 0),
    /// averaged with the collider's or the other tube's.
    pub restitution: f32,
    /// Which colliders and tubes it touches (rapier's groups; default all).
    /// Two tubes touch when each one's memberships meet the other's filters.
    pub groups: CollisionGroups,
    /// Whether the tube touches itself (sections more than `π b` apart
    /// along it; default off: it costs `sections²/2` distance tests a step).
    pub self_collision: bool,
    /// The tube this one runs inside (a guidewire in a catheter): kept
    /// within that tube's lumen (its inner radius `a`, which must exceed
    /// this tube's outer radius `b`) where it lies along it, and never
    /// pushed by that tube's outside.
    pub inside: Option<Entity>,
}

/// Most cross-sections a [`TubeCollision`] may test (a larger request is
/// refused, not allocated).
pub const MAX_SECTIONS: usize = crate::MAX_SAMPLES;

impl TubeCollision {
    /// What is wrong with these settings, naming the field (a tube with
    /// bad settings touches nothing and is told once).
    fn check(&self) -> Result<(), TubeError> {
        if !(2..=MAX_SECTIONS).contains(&self.sections) {
            return Err(TubeError::InvalidParameter {
                field: "TubeCollision::sections",
                value: self.sections as f64,
                reason: "must be in 2..=1048576: a section at each end of the tube at least",
            });
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(TubeError::InvalidParameter {
                field: "TubeCollision::friction",
                value: self.friction as f64,
                reason: "must be finite and >= 0",
            });
        }
        if !(0.0..=1.0).contains(&self.restitution) {
            return Err(TubeError::InvalidParameter {
                field: "TubeCollision::restitution",
                value: self.restitution as f64,
                reason: "must be in 0..=1",
            });
        }
        Ok(())
    }
}

impl Default for TubeCollision {
    fn default() -> Self {
        Self {
            sections: 64,
            friction: 0.5,
            restitution: 0.0,
            groups: CollisionGroups::default(),
            self_collision: false,
            inside: None,
        }
    }
}

/// One contact of the last fixed step (world space).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TubeContactPoint {
    /// What was touched: the collider's entity or the other tube's.
    pub other: Entity,
    /// Arc length of the section \[m\].
    pub s: f32,
    /// The section's centre before the correction \[m\].
    pub position: Vec3,
    /// The direction the section was pushed (the collider's outward
    /// normal).
    pub normal: Vec3,
    /// How far the section's ball overlapped \[m\].
    pub depth: f32,
}

/// The contacts of the last fixed step.
#[derive(Component, Debug, Default)]
pub struct TubeContacts {
    /// The contacts found on this tube (before the correction).
    pub points: Vec<TubeContactPoint>,
    /// Contacts of this tube that pushed.
    pub active: usize,
    previous: Vec<Vec3>,
    previous_local: Vec<nalgebra::Vector3<f64>>,
    previous_turn: Vec<nalgebra::Vector3<f64>>,
}

/// Resolves [`TubeCollision`] tubes against rapier and each other (added
/// by `TubePlugin` with the `collision` feature).
pub struct TubeCollisionPlugin;

impl Plugin for TubeCollisionPlugin {
    fn build(&self, app: &mut App) {
        let schedule = app.world().resource::<TubeSettings>().schedule;
        app.init_resource::<CollisionScratch>().add_systems(
            schedule,
            collide
                .in_set(TubeSet::Step)
                .after(crate::plugin::step_bodies),
        );
    }
}

/// A contact's record on its tube (slot) and, between tubes, on the other.
type ContactRecord = ((usize, TubeContactPoint), Option<(usize, TubeContactPoint)>);

/// Everything the collision step reuses from one fixed step to the next.
#[derive(Resource, Default)]
struct CollisionScratch {
    solver: ContactSolver,
    tubes: Vec<Sections>,
    found: Vec<Contact>,
    /// For each contact: the tube it is on and its record, and the same
    /// for the other tube of a tube-tube contact.
    points: Vec<ContactRecord>,
    between: Vec<tubes::Found>,
    bodies: Vec<ContactBody>,
    body_entities: Vec<Entity>,
    /// Tube slots whose lumen was checked this step, and whether they fit it.
    lumens: Vec<(usize, bool)>,
    /// Colliders near the tube being tested.
    near: Vec<Entity>,
    /// For each tube slot: its index in the solve (`usize::MAX`: not in it).
    remap: Vec<usize>,
    /// The tube slots in the solve, in its order.
    slots: Vec<usize>,
}

/// Rapier bodies: found from their colliders, written when pushed.
type Bodies<'w, 's> = Query<
    'w,
    's,
    (
        &'static RigidBody,
        Option<&'static mut Velocity>,
        Option<&'static mut Transform>,
        Option<&'static mut Sleeping>,
    ),
    Without<TubeBody>,
>;

/// The colliding tubes, as the collision step reads and corrects them.
type Colliding<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static TubeCollision,
        &'static mut TubeContacts,
        &'static mut TubeBody,
        &'static GlobalTransform,
        &'static mut TubeSamples,
        Option<&'static crate::TubeAttachments>,
        &'static mut TubeReports,
        &'static mut crate::TubeSleep,
    ),
>;

/// Two tubes' groups let them touch.
fn groups_meet(a: CollisionGroups, b: CollisionGroups) -> bool {
    a.memberships.intersects(b.filters) && b.memberships.intersects(a.filters)
}

#[allow(clippy::too_many_arguments)]
fn collide(
    mut tubes: Colliding,
    mut rigid: Bodies,
    mut commands: Commands,
    rapier: ReadRapierContext,
    time: Res<Time>,
    mut scratch: ResMut<CollisionScratch>,
    mut rejected: MessageWriter<TubeRejected>,
) {
    let Ok(ctx) = rapier.single() else {
        return;
    };
    let dt = time.delta_secs();
    let scratch = &mut *scratch;
    scratch.found.clear();
    scratch.points.clear();
    scratch.bodies.clear();
    scratch.body_entities.clear();
    // 1. Sections of every colliding tube (slot k: the k-th tube here).
    let mut count = 0;
    for (entity, settings, mut contacts, body, global, _, _, mut reports, _) in &mut tubes {
        contacts.points.clear();
        contacts.active = 0;
        if scratch.tubes.len() <= count {
            scratch.tubes.push(Sections::default());
        }
        let view = &mut scratch.tubes[count];
        count += 1;
        view.entity = None;
        view.now.clear();
        view.local.clear();
        view.turn.clear();
        match settings.check() {
            Ok(()) => reports.clear(Check::Collision),
            Err(error) => {
                reports.reject(&mut rejected, entity, Check::Collision, None, error);
                continue;
            }
        }
        // (A tube whose transform cannot place it is paused: refused by the
        // plugin's placement check.)
        if body.diverged.is_some() || !placed(global) {
            continue;
        }
        let cfg = body.model().spec();
        let n = settings.sections;
        let turns = body.model().corrects_rotation();
        view.length = cfg.length();
        view.spacing = cfg.length() / (n - 1) as f64;
        for i in 0..n {
            let s = tubes::section_s(i, n, view.length);
            match body.model().position_at(s) {
                Ok(p) => {
                    view.local.push(p);
                    view.now.push(global.transform_point(to_vec3(p)));
                }
                Err(_) => break,
            }
            if turns {
                view.turn
                    .push(body.model().rotation_at(s).unwrap_or_default());
            }
        }
        if view.now.len() != n {
            continue;
        }
        if contacts.previous.len() != n
            || contacts.previous_local.len() != n
            || contacts.previous_turn.len() != view.turn.len()
        {
            contacts.previous.clone_from(&view.now);
            contacts.previous_local.clone_from(&view.local);
            contacts.previous_turn.clone_from(&view.turn);
        }
        view.previous.clone_from(&contacts.previous);
        view.local_previous.clone_from(&contacts.previous_local);
        view.turn_previous.clone_from(&contacts.previous_turn);
        view.rotation = to_unit_quaternion(global.rotation());
        view.entity = Some(entity);
        view.outer = cfg.outer_radius() as f32;
        view.inner = cfg.inner_radius() as f32;
        view.friction = settings.friction;
        view.restitution = settings.restitution;
        (view.lo, view.hi) = bounds(view);
        view.groups = settings.groups;
        view.self_collision = settings.self_collision;
        view.inside = settings.inside;
    }
    scratch.tubes.truncate(count);
    // Rapier refits its BVH at the start of its step, so a moving
    // collider's box there may lag its pose by the step: widen the query
    // by the fastest awake body's step (nothing when all is still).
    let lag = ctx
        .simulation
        .islands
        .active_bodies()
        .filter_map(|h| ctx.rigidbody_set.bodies.get(h))
        .map(|rb| rb.linvel().length() * dt)
        .fold(0.0_f32, f32::max);
    // 2-3. Contacts with rapier's colliders, then between tubes.
    for (k, (_, settings, _, _, _, _, attachments, ..)) in tubes.iter().enumerate() {
        let view = &scratch.tubes[k];
        if view.entity.is_none() {
            continue;
        }
        let b = view.outer;
        let aabb = bevy::math::bounding::Aabb3d {
            min: (view.lo - Vec3::splat(b + lag)).into(),
            max: (view.hi + Vec3::splat(b + lag)).into(),
        };
        // Bodies the tube carries or is held by are not obstacles.
        let own = |e: Entity| attachments.is_some_and(|a| a.0.iter().any(|a| a.target == e));
        let skip = |e: Entity| !own(e);
        let filter = QueryFilter::new().groups(settings.groups).predicate(&skip);
        let mut near = std::mem::take(&mut scratch.near);
        near.clear();
        ctx.with_query_pipeline(filter, |qp| {
            near.extend(qp.intersect_aabb_conservative(aabb))
        });
        for &c in &near {
            // Rapier's own state: the pose its step just computed (the
            // entity's `GlobalTransform` is a step behind for moving bodies),
            // the shape, friction and restitution; dynamic bodies take the
            // reaction, every moving body's motion over the step counts.
            let Some(co) = ctx
                .colliders
                .entity2collider()
                .get(&c)
                .and_then(|h| ctx.colliders.colliders.get(*h))
            else {
                continue;
            };
            let (pos, rot) = (co.position().translation, co.position().rotation);
            let body = ctx.colliders.collider_parent(ctx.rigidbody_set, c);
            let state = body.and_then(|e| {
                let handle = ctx.rigidbody_set.entity2body().get(&e)?;
                ctx.rigidbody_set.bodies.get(*handle)
            });
            let dynamic = body.filter(|_| state.is_some_and(|rb| rb.is_dynamic()));
            let mu = 0.5 * (settings.friction + co.friction());
            let e = 0.5 * (settings.restitution + co.restitution());
            let (linvel, angvel, com) = state.map_or((Vec3::ZERO, Vec3::ZERO, pos), |rb| {
                (rb.linvel(), rb.angvel(), rb.center_of_mass())
            });
            let at = |p: Vec3| linvel + angvel.cross(p - com);
            for i in 0..view.now.len() {
                let Some((normal, depth)) =
                    section_contact(view, i, co.shape(), pos, rot, at(view.now[i]) * dt)
                else {
                    continue;
                };
                let p1 = view.now[i];
                let point = p1 - normal * b;
                let slip =
                    view.surface_motion(i, to_vector3(-normal * b)) - to_vector3(at(point) * dt);
                let other = match (dynamic, state) {
                    (Some(body), Some(rb)) => {
                        let index = match scratch.body_entities.iter().position(|&x| x == body) {
                            Some(index) => index,
                            None => {
                                scratch.body_entities.push(body);
                                scratch.bodies.push(contact_body(rb));
                                scratch.bodies.len() - 1
                            }
                        };
                        Obstacle::Body {
                            index,
                            point: to_vector3(point),
                        }
                    }
                    _ => Obstacle::Fixed {
                        velocity: to_vector3(at(point)),
                    },
                };
                scratch.found.push(
                    Contact::new(view_s(view, i), tubes::unit(normal), depth as f64)
                        .on_tube(k)
                        .with_friction(mu.max(0.0) as f64, slip)
                        .with_restitution(e.clamp(0.0, 1.0) as f64)
                        .against(other),
                );
                scratch.points.push((
                    (
                        k,
                        TubeContactPoint {
                            other: c,
                            s: view_s(view, i) as f32,
                            position: p1,
                            normal,
                            depth,
                        },
                    ),
                    None,
                ));
            }
        }
        scratch.near = near;
    }
    tube_pairs(scratch);
    // Lumens that do not fit: told once, no lumen contact.
    for &(k, fits) in &scratch.lumens {
        let Some((entity, settings, .., mut reports, _)) = tubes.iter_mut().nth(k) else {
            continue;
        };
        if fits {
            reports.clear(Check::Lumen);
        } else {
            let error = TubeError::InvalidParameter {
                field: "TubeCollision::inside",
                value: scratch.tubes[k].outer as f64,
                reason: "the inner tube's outer radius must be below the outer tube's inner radius",
            };
            reports.reject(&mut rejected, entity, Check::Lumen, settings.inside, error);
        }
    }
    if scratch.found.is_empty() {
        for (k, (_, _, mut contacts, ..)) in tubes.iter_mut().enumerate() {
            if scratch.tubes[k].entity.is_some() {
                std::mem::swap(&mut contacts.previous, &mut scratch.tubes[k].now);
                std::mem::swap(&mut contacts.previous_local, &mut scratch.tubes[k].local);
                std::mem::swap(&mut contacts.previous_turn, &mut scratch.tubes[k].turn);
            }
        }
        return;
    }
    // 4. One solve over every tube, body and obstacle (islands apart).
    // Contacts index tubes by slot; the solve takes only the involved ones.
    let remap = &mut scratch.remap;
    remap.clear();
    remap.resize(scratch.tubes.len(), usize::MAX);
    for c in &scratch.found {
        remap[c.tube] = 0;
        if let Obstacle::Tube { index, .. } = c.other {
            remap[index] = 0;
        }
    }
    // (These two hold borrows of this step's query items, so they cannot
    // be kept across steps: a vector of references a tube, on contact
    // steps only.)
    let mut rows: Vec<_> = tubes.iter_mut().collect();
    let mut models: Vec<ContactTube> = Vec::new();
    let slots = &mut scratch.slots;
    slots.clear();
    for (k, row) in rows.iter_mut().enumerate() {
        if remap[k] != usize::MAX {
            remap[k] = models.len();
            slots.push(k);
            row.3.guard.inputs_changed();
            let rotation = to_unit_quaternion(row.4.rotation());
            let key = row.3.id;
            models.push(
                ContactTube::new(row.3.model_mut())
                    .with_rotation(rotation)
                    .with_key(key),
            );
        }
    }
    for c in &mut scratch.found {
        c.tube = remap[c.tube];
        if let Obstacle::Tube { index, .. } = &mut c.other {
            *index = remap[*index];
        }
    }
    let (remap, slots) = (&scratch.remap, &scratch.slots);
    let result = scratch
        .solver
        .resolve_many(&mut models, &mut scratch.bodies, &scratch.found);
    drop(models);
    for &k in slots {
        let (entity, reports) = (rows[k].0, &mut rows[k].7);
        match &result {
            Ok(_) => reports.clear(Check::Contacts),
            Err(error) => {
                reports.reject(&mut rejected, entity, Check::Contacts, None, error.clone());
            }
        }
    }
    // The bodies pushed: pose about the centre of mass, velocity, awake.
    for (body, &entity) in scratch.bodies.iter().zip(&scratch.body_entities) {
        let Ok((_, velocity, transform, sleeping)) = rigid.get_mut(entity) else {
            continue;
        };
        let c = body.correction;
        let (dx, dtheta) = (to_vec3(c.translation), to_vec3(c.rotation));
        let (dv, dw) = (to_vec3(c.velocity), to_vec3(c.angular_velocity));
        if !(dx.is_finite() && dtheta.is_finite() && dv.is_finite() && dw.is_finite()) {
            continue;
        }
        let com = to_vec3(body.center);
        if let Some(mut transform) = transform {
            let turn = Quat::from_scaled_axis(dtheta);
            transform.translation = com + dx - turn * (com - transform.translation);
            transform.rotation = (turn * transform.rotation).normalize();
        }
        let (linear, angular) = (
            to_vec3(body.velocity) + dv,
            to_vec3(body.angular_velocity) + dw,
        );
        match velocity {
            Some(mut v) => *v = Velocity { linear, angular },
            None => {
                commands
                    .entity(entity)
                    .try_insert(Velocity { linear, angular });
            }
        }
        if let Some(mut s) = sleeping {
            s.sleeping = false;
        }
    }
    // 5. Contacts listed per tube; corrected tubes sampled again.
    // (Near pairs between tubes that did not push are not listed.) A
    // sleeping tube pushed by something that moves (a dynamic body, a
    // moving collider, another tube) wakes: it was corrected by the push
    // and must step (asleep, a box landing on it sank it step by step).
    for ((&(own, mirror), &pushed), found) in scratch
        .points
        .iter()
        .zip(scratch.solver.pushed())
        .zip(&scratch.found)
    {
        let moving = match found.other {
            Obstacle::Fixed { velocity } => velocity != nalgebra::Vector3::zeros(),
            _ => true,
        };
        for (k, point) in std::iter::once(own).chain(mirror) {
            if pushed || point.depth > 0.0 {
                rows[k].2.points.push(point);
            }
            rows[k].2.active += usize::from(pushed);
            if pushed && moving && rows[k].8.sleeping {
                rows[k].8.sleeping = false;
                rows[k].8.still_for = 0.0;
            }
        }
    }
    for (k, row) in rows.iter_mut().enumerate() {
        let view = &mut scratch.tubes[k];
        if view.entity.is_none() {
            continue;
        }
        if remap[k] != usize::MAX {
            let (body, global, samples) = (&mut *row.3, row.4, &mut *row.5);
            let n = view.now.len();
            for (i, (p, l)) in view.now.iter_mut().zip(&mut view.local).enumerate() {
                let s = tubes::section_s(i, n, view.length);
                if let Ok(q) = body.model().position_at(s) {
                    *p = global.transform_point(to_vec3(q));
                    *l = q;
                }
                // (Only models whose contacts turn sections keep turns: the
                // rod's `rotation_at` carries frames along the whole tube.)
                if let Some(t) = view.turn.get_mut(i)
                    && let Ok(r) = body.model().rotation_at(s)
                {
                    *t = r;
                }
            }
            // Per-frame sampling (`TubePlugin::sample_per_frame`) samples
            // the corrected state after the frame's fixed steps anyway.
            if !body.unsampled {
                let mut sample = std::mem::take(&mut body.scratch);
                body.model().sample_into(&mut sample);
                for (out, f) in samples.current.iter_mut().zip(&sample) {
                    out.position = global.transform_point(to_vec3(f.position));
                    out.rotation = global.rotation() * crate::body::to_quat(f.frame);
                }
                body.scratch = sample;
            }
        }
        std::mem::swap(&mut row.2.previous, &mut view.now);
        std::mem::swap(&mut row.2.previous_local, &mut view.local);
        std::mem::swap(&mut row.2.previous_turn, &mut view.turn);
    }
}

/// Arc length of section `i` \[m\] (the last is exactly `L`).
fn view_s(view: &Sections, i: usize) -> f64 {
    tubes::section_s(i, view.now.len(), view.length)
}

/// The box around a tube's sections now and a step ago \[m\].
fn bounds(view: &Sections) -> (Vec3, Vec3) {
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for p in view.now.iter().chain(&view.previous) {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    (lo, hi)
}

/// Section `i`'s contact with a collider at `pos`, `rot` (end of the step)
/// that moved by `moved` over the step: `(normal, depth)`.
fn section_contact(
    view: &Sections,
    i: usize,
    shape: &dyn Shape,
    pos: Vec3,
    rot: Quat,
    moved: Vec3,
) -> Option<(Vec3, f32)> {
    let b = view.outer;
    let ball = Ball::new(b);
    let (p0, p1) = (view.previous[i], view.now[i]);
    // Fast relative to the collider: sweep the ball over its motion first,
    // so what it passed (or went deep into) is met on the side it came from.
    if (p1 - p0 - moved).length() > 0.5 * b {
        let start = Pose::from_translation(p0);
        let cstart = Pose::from_parts(pos - moved, rot);
        let options = ShapeCastOptions {
            max_time_of_impact: 1.0,
            stop_at_penetration: true,
            compute_impact_geometry_on_penetration: true,
            ..ShapeCastOptions::default()
        };
        if let Ok(Some(hit)) = cast_shapes(&start, p1 - p0, &ball, &cstart, moved, shape, options) {
            // The collider's surface point and outward normal at impact,
            // carried to the end of the step with the collider.
            let w = cstart.transform_point(hit.witness2) + moved;
            let normal = rot * hit.normal2;
            let depth = b - (p1 - w).dot(normal);
            if depth > 0.0 {
                return Some((normal, depth));
            }
        }
    }
    // Overlap at the end of the step.
    let end = Pose::from_translation(p1);
    match contact(&end, &ball, &Pose::from_parts(pos, rot), shape, 0.0) {
        Ok(Some(k)) if k.dist < 0.0 => Some((-k.normal1, -k.dist)),
        _ => None,
    }
}

/// A dynamic rapier body as the contact solve sees it (world frame):
/// rapier's own mass properties (locked axes included in its effective
/// inverse mass and inertia) and velocities.
fn contact_body(rb: &bevy_rapier3d::rapier::dynamics::RigidBody) -> ContactBody {
    let mp = rb.mass_properties();
    let i = mp.effective_world_inv_inertia;
    let inverse_inertia = nalgebra::Matrix3::new(
        i.m11, i.m12, i.m13, i.m12, i.m22, i.m23, i.m13, i.m23, i.m33,
    )
    .cast::<f64>();
    let inverse_mass = mp.effective_inv_mass.max_element() as f64;
    ContactBody {
        inverse_mass,
        inverse_inertia,
        center: to_vector3(mp.world_com),
        velocity: to_vector3(rb.linvel()),
        angular_velocity: to_vector3(rb.angvel()),
        correction: Default::default(),
    }
}

/// Contacts between tubes (outer walls, self-contact, lumens) into the
/// scratch's contacts and points.
fn tube_pairs(scratch: &mut CollisionScratch) {
    scratch.lumens.clear();
    let colliding = scratch.tubes.iter().filter(|v| v.entity.is_some());
    if colliding.clone().count() < 2 && !colliding.clone().any(|v| v.self_collision) {
        return;
    }
    for view in scratch.tubes.iter_mut().filter(|v| v.entity.is_some()) {
        view.index();
    }
    let views = &scratch.tubes;
    scratch.between.clear();
    for a in 0..views.len() {
        let Some(ea) = views[a].entity else { continue };
        let sa = &views[a];
        if sa.self_collision {
            tubes::within(a, &views[a], &mut scratch.between);
        }
        for b in 0..views.len() {
            let Some(eb) = views[b].entity else { continue };
            if a == b {
                continue;
            }
            let sb = &views[b];
            if sa.inside == Some(eb) {
                let fits = sa.outer < sb.inner;
                scratch.lumens.push((a, fits));
                if !fits {
                    continue;
                }
                tubes::inside(a, &views[a], b, &views[b], &mut scratch.between);
                continue;
            }
            if b < a || sb.inside == Some(ea) || !groups_meet(sa.groups, sb.groups) {
                continue;
            }
            let reach = Vec3::splat(2.0 * (sa.outer + sb.outer));
            if (sa.lo - reach).cmple(sb.hi).all() && (sb.lo - reach).cmple(sa.hi).all() {
                tubes::between(a, &views[a], b, &views[b], &mut scratch.between);
            }
        }
    }
    let entity = |k: usize| views[k].entity.unwrap_or(Entity::PLACEHOLDER);
    for f in scratch.between.drain(..) {
        let tube = f.contact.tube;
        let own = TubeContactPoint {
            other: entity(f.other),
            s: f.contact.s as f32,
            position: f.position,
            normal: f.normal,
            depth: f.depth,
        };
        let mirror = match f.contact.other {
            Obstacle::Tube { s, .. } if f.other != tube => Some((
                f.other,
                TubeContactPoint {
                    other: entity(tube),
                    s: s as f32,
                    position: f.other_position,
                    normal: -f.normal,
                    depth: f.depth,
                },
            )),
            _ => None,
        };
        scratch.found.push(f.contact);
        scratch.points.push(((tube, own), mirror));
    }
}
