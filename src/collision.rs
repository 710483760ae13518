//! Collision (feature `collision`): the tube's cross-sections against the
//! rapier world, resolved through the tube's own factorisation.
//!
//! A [`TubeCollision`] on a tube entity makes it touch rapier colliders.
//! After each fixed step, in [`TubeSet::Step`], it:
//!
//! 1. samples `sections` cross-sections along the tube (a knob independent
//!    of `Nelt`), each a ball of the tube's outer radius `b`;
//! 2. asks rapier's broad phase which colliders the tube's bounding box
//!    (swept over the step) touches: none, and it stops there (a scene with
//!    no colliders near the tube costs one BVH query);
//! 3. for each section and nearby collider: when the section moved more
//!    than `b / 2` over the step, sweeps its ball over the motion (parry's
//!    shape cast), so a wall it passed through or went deep into is met on
//!    the side it came from; otherwise (or if the sweep hit nothing) takes
//!    the overlap at the end of the step (parry's contact query: normal and
//!    depth);
//! 4. hands the contacts to [`tube_spline::contact::ContactSolver`], which
//!    moves the tube out through its step matrix's factorisation and takes
//!    out the velocity into the obstacles, with Coulomb friction (the tube's
//!    `friction` and the collider's rapier `Friction`, averaged);
//! 5. samples the tube again ([`TubeSamples`]) and lists the contacts in
//!    [`TubeContacts`].
//!
//! What it guarantees: a section whose swept ball hits a collider during
//! the step ends the step on the near side of it (to the solver's
//! residual), whatever the collider's thickness and the section's speed.
//! Between sections the tube is not tested: choose `sections` so that the
//! spacing `L / (sections - 1)` is below `b` or the obstacles' features.
//!
//! Not yet: the reaction on dynamic rapier bodies (they are obstacles that
//! do not feel the tube), tube-tube and self contact, the inner wall of a
//! lumen.

use bevy::prelude::*;
use bevy_rapier3d::parry::query::{ShapeCastOptions, cast_shapes, contact};
use bevy_rapier3d::parry::shape::Ball;
use bevy_rapier3d::prelude::{Collider, CollisionGroups, Friction, QueryFilter, ReadRapierContext};
use tube_spline::contact::{Contact, ContactSolver};

use crate::body::{TubeBody, to_vec3, to_vector3};
use crate::messages::TubeRejected;
use crate::{TubeSamples, TubeSet, TubeSettings};

/// Make a tube collide with rapier colliders (see the module docs).
#[derive(Component, Clone, Debug, PartialEq)]
#[require(TubeContacts)]
pub struct TubeCollision {
    /// Cross-sections tested along the tube (≥ 2; default 64).
    pub sections: usize,
    /// The tube's Coulomb friction coefficient (≥ 0; default 0.5), averaged
    /// with the collider's.
    pub friction: f32,
    /// Which colliders it touches (rapier's groups; default all).
    pub groups: CollisionGroups,
}

impl Default for TubeCollision {
    fn default() -> Self {
        Self {
            sections: 64,
            friction: 0.5,
            groups: CollisionGroups::default(),
        }
    }
}

/// One contact of the last fixed step (world space).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TubeContactPoint {
    /// The collider touched.
    pub collider: Entity,
    /// Arc length of the section \[m\].
    pub s: f32,
    /// The section's centre before the correction \[m\].
    pub position: Vec3,
    /// The collider's outward normal.
    pub normal: Vec3,
    /// How far the section's ball overlapped \[m\].
    pub depth: f32,
}

/// The contacts of the last fixed step, and the solver's scratch.
#[derive(Component, Debug, Default)]
pub struct TubeContacts {
    /// The contacts found (before the correction).
    pub points: Vec<TubeContactPoint>,
    /// Contacts that pushed.
    pub active: usize,
    solver: Option<ContactSolver>,
    previous: Vec<Vec3>,
    now: Vec<Vec3>,
    found: Vec<Contact>,
}

/// Resolves [`TubeCollision`] tubes against rapier (added by `TubePlugin`
/// with the `collision` feature).
pub struct TubeCollisionPlugin;

impl Plugin for TubeCollisionPlugin {
    fn build(&self, app: &mut App) {
        let schedule = app.world().resource::<TubeSettings>().schedule;
        app.add_systems(
            schedule,
            collide
                .in_set(TubeSet::Step)
                .after(crate::plugin::step_bodies),
        );
    }
}

#[allow(clippy::type_complexity)]
fn collide(
    mut tubes: Query<(
        Entity,
        &TubeCollision,
        &mut TubeContacts,
        &mut TubeBody,
        &GlobalTransform,
        &mut TubeSamples,
        Option<&crate::TubeAttachments>,
    )>,
    colliders: Query<(&Collider, &GlobalTransform, Option<&Friction>)>,
    rapier: ReadRapierContext,
    mut rejected: MessageWriter<TubeRejected>,
) {
    let Ok(ctx) = rapier.single() else {
        return;
    };
    for (entity, settings, contacts, mut body, global, mut samples, attachments) in &mut tubes {
        let contacts = contacts.into_inner();
        contacts.points.clear();
        contacts.active = 0;
        if body.diverged.is_some() || settings.sections < 2 {
            continue;
        }
        let cfg = body.model().config();
        let (length, b) = (cfg.params.length, cfg.params.outer_radius as f32);
        let n = settings.sections;
        let s_of = |i: usize| (i as f64 * length / (n - 1) as f64).min(length);
        // Sections now (world).
        contacts.now.clear();
        for i in 0..n {
            match body.model().position_at(s_of(i)) {
                Ok(p) => contacts.now.push(global.transform_point(to_vec3(p))),
                Err(_) => break,
            }
        }
        if contacts.now.len() != n {
            continue;
        }
        if contacts.previous.len() != n {
            contacts.previous.clone_from(&contacts.now);
        }
        // The tube's box over the step.
        let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for p in contacts.now.iter().chain(&contacts.previous) {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let aabb = bevy::math::bounding::Aabb3d {
            min: (lo - Vec3::splat(b)).into(),
            max: (hi + Vec3::splat(b)).into(),
        };
        // Bodies the tube carries or is held by are not obstacles.
        let own: Vec<Entity> =
            attachments.map_or(Vec::new(), |a| a.0.iter().map(|a| a.target).collect());
        let skip = |e: Entity| !own.contains(&e);
        let filter = QueryFilter::new().groups(settings.groups).predicate(&skip);
        let near: Vec<Entity> =
            ctx.with_query_pipeline(filter, |qp| qp.intersect_aabb_conservative(aabb).collect());
        if near.is_empty() {
            std::mem::swap(&mut contacts.previous, &mut contacts.now);
            continue;
        }
        let ball = Ball::new(b);
        let to_local = global.rotation().inverse();
        contacts.found.clear();
        for i in 0..n {
            let (p0, p1) = (contacts.previous[i], contacts.now[i]);
            let end = bevy_rapier3d::parry::math::Pose::from_translation(p1);
            for &c in &near {
                let Ok((collider, pose, friction)) = colliders.get(c) else {
                    continue;
                };
                let (_, rot, pos) = pose.to_scale_rotation_translation();
                let cpose = bevy_rapier3d::parry::math::Pose::from_parts(pos, rot);
                let mu = 0.5 * (settings.friction + friction.map_or(0.5, |f| f.coefficient));
                // Fast: sweep the ball over its motion first, so what it
                // passed (or went deep into) is met on the side it came from.
                let mut found = None;
                if (p1 - p0).length() > 0.5 * b {
                    let start = bevy_rapier3d::parry::math::Pose::from_translation(p0);
                    let options = ShapeCastOptions {
                        max_time_of_impact: 1.0,
                        stop_at_penetration: true,
                        compute_impact_geometry_on_penetration: true,
                        ..ShapeCastOptions::default()
                    };
                    if let Ok(Some(hit)) = cast_shapes(
                        &start,
                        p1 - p0,
                        &ball,
                        &cpose,
                        Vec3::ZERO,
                        collider.raw.as_ref(),
                        options,
                    ) {
                        // The collider's surface point and outward normal at impact.
                        let w = cpose.transform_point(hit.witness2);
                        let nrm = cpose.rotation * hit.normal2;
                        let depth = b - (p1 - w).dot(nrm);
                        if depth > 0.0 {
                            found = Some((nrm, depth));
                        }
                    }
                }
                // Overlap at the end of the step.
                if found.is_none() {
                    found = match contact(&end, &ball, &cpose, collider.raw.as_ref(), 0.0) {
                        Ok(Some(k)) if k.dist < 0.0 => Some((-k.normal1, -k.dist)),
                        _ => None,
                    };
                }
                if let Some((normal, depth)) = found {
                    contacts.points.push(TubeContactPoint {
                        collider: c,
                        s: s_of(i) as f32,
                        position: p1,
                        normal,
                        depth,
                    });
                    let n_local = to_vector3(to_local * normal).normalize();
                    contacts.found.push(
                        Contact::new(s_of(i), n_local, depth as f64)
                            .with_friction(mu.max(0.0) as f64, to_vector3(to_local * (p1 - p0))),
                    );
                }
            }
        }
        if !contacts.found.is_empty() {
            let solver = contacts.solver.get_or_insert_with(ContactSolver::default);
            // Contacts do work on the tube the energy guard cannot count:
            // its reference restarts from the corrected state.
            body.guard.inputs_changed();
            match solver.resolve(body.model_mut(), &contacts.found) {
                Ok(report) => contacts.active = report.active,
                Err(error) => {
                    tracing::error!(?entity, %error, "bevy_tube: contacts rejected");
                    rejected.write(TubeRejected { entity, error });
                }
            }
            // The corrected tube: sections and samples again.
            for (i, p) in contacts.now.iter_mut().enumerate() {
                if let Ok(q) = body.model().position_at(s_of(i)) {
                    *p = global.transform_point(to_vec3(q));
                }
            }
            let body = &mut *body;
            let mut scratch = std::mem::take(&mut body.scratch);
            body.model().sample_into(&mut scratch);
            let samples = &mut *samples;
            for (out, f) in samples.current.iter_mut().zip(&scratch) {
                out.position = global.transform_point(to_vec3(f.position));
                out.rotation = global.rotation() * crate::body::to_quat(f.frame);
            }
            body.scratch = scratch;
        }
        std::mem::swap(&mut contacts.previous, &mut contacts.now);
    }
}
