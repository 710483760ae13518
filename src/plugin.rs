//! `TubePlugin`: build, load, step and sample tubes in the fixed schedule.

use bevy::ecs::intern::Interned;
use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;
use tube_spline::{Newmark, TubeError};

use crate::body::{
    TubeBody, placed, placement_error, snap_to_length, to_quat, to_vec3, to_vector3,
};
use crate::messages::{Check, TubeDiverged, TubeRejected, TubeReports, TubeReset};
use crate::{Tube, TubeFrame, TubeGravity, TubeLoads, TubeSamples, TubeSleep};

/// The phases of a tube step, in order, in the plugin's schedule.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TubeSet {
    /// Build and rebuild bodies, follow the timestep, move loads into the models.
    Prepare,
    /// Step every awake tube (in parallel) and sample it.
    Step,
    /// Resets and messages.
    Writeback,
}

/// Adds tube simulation to an app.
#[derive(Clone, Debug)]
pub struct TubePlugin {
    /// The schedule the tubes step in (default `FixedUpdate`; `Time<Fixed>`'s
    /// timestep is the step).
    pub schedule: Interned<dyn ScheduleLabel>,
    /// Model steps per fixed step (default 1): `dt = timestep / substeps`.
    pub substeps: u32,
    /// Sample [`TubeSamples`] after every fixed step (default), or once per
    /// frame after the fixed steps ([`TubePlugin::sample_per_frame`]).
    pub sample_every_step: bool,
    /// With the `rapier` feature, [`TubeGravity`] follows rapier's gravity
    /// (default); `true` keeps the tubes' own ([`TubePlugin::with_own_gravity`]).
    pub own_gravity: bool,
}

impl Default for TubePlugin {
    fn default() -> Self {
        Self {
            schedule: FixedUpdate.intern(),
            substeps: 1,
            sample_every_step: true,
            own_gravity: false,
        }
    }
}

impl TubePlugin {
    /// Step in another fixed-rate schedule (e.g. `FixedPostUpdate`).
    pub fn new(schedule: impl ScheduleLabel) -> Self {
        Self {
            schedule: schedule.intern(),
            ..Default::default()
        }
    }

    /// `n ≥ 1` model steps per fixed step.
    pub fn with_substeps(mut self, n: u32) -> Self {
        self.substeps = n.max(1);
        self
    }

    /// Sample [`TubeSamples`] once per frame, after the frame's fixed steps,
    /// instead of after each: for fixed rates far above the frame rate (a
    /// 1 kHz haptic loop under a 60 Hz frame) this saves the sampling of
    /// every fixed step but one. `previous` is then `current` (no
    /// interpolation between fixed steps: at 1 kHz a step is 1 ms of
    /// motion), and `TubeSamples` read inside the fixed schedule are the
    /// last frame's.
    pub fn sample_per_frame(mut self) -> Self {
        self.sample_every_step = false;
        self
    }

    /// Keep [`TubeGravity`] as set, instead of following rapier's gravity
    /// (feature `rapier`): for tubes in another field than the bodies'.
    pub fn with_own_gravity(mut self) -> Self {
        self.own_gravity = true;
        self
    }
}

/// The plugin's settings, as a resource.
#[derive(Resource, Clone, Copy, Debug)]
pub struct TubeSettings {
    /// Model steps per fixed step (`dt = timestep / substeps`).
    pub substeps: u32,
    /// The schedule the tubes step in.
    pub schedule: Interned<dyn ScheduleLabel>,
    /// Samples after every fixed step (else once per frame).
    pub sample_every_step: bool,
    /// [`TubeGravity`] is the app's to set (else it follows rapier's).
    pub own_gravity: bool,
}

impl Plugin for TubePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<TubeGravity>()
            .insert_resource(TubeSettings {
                substeps: self.substeps.max(1),
                schedule: self.schedule,
                sample_every_step: self.sample_every_step,
                own_gravity: self.own_gravity,
            })
            .add_message::<TubeDiverged>()
            .add_message::<TubeReset>()
            .add_message::<TubeRejected>()
            .configure_sets(
                self.schedule,
                (TubeSet::Prepare, TubeSet::Step, TubeSet::Writeback).chain(),
            )
            // Also before each frame's fixed steps: a tube spawned before an
            // update has its `TubeBody` after it, fixed step or not (the
            // fixed pass then finds it built from the same `Tube`).
            .add_systems(PreUpdate, build_bodies)
            .add_systems(
                self.schedule,
                (build_bodies, check_placement, follow_timestep, apply_loads)
                    .chain()
                    .in_set(TubeSet::Prepare),
            )
            .init_resource::<crate::joint::JointScratch>()
            .add_systems(
                self.schedule,
                (crate::joint::step_joined, step_bodies)
                    .chain()
                    .in_set(TubeSet::Step),
            )
            .add_systems(
                self.schedule,
                (fall_asleep, write_back).chain().in_set(TubeSet::Writeback),
            )
            .add_systems(
                RunFixedMainLoop,
                sample_for_frame
                    .in_set(RunFixedMainLoopSystems::AfterFixedMainLoop)
                    .run_if(|s: Res<TubeSettings>| !s.sample_every_step),
            )
            .add_plugins((
                crate::attach::TubeAttachmentPlugin,
                crate::floating::TubeFloatingFramePlugin,
                crate::insertion::TubeInsertionPlugin,
            ));
        #[cfg(feature = "rapier")]
        app.add_plugins(crate::rapier::TubeRapierPlugin);
        #[cfg(feature = "collision")]
        app.add_plugins(crate::collision::TubeCollisionPlugin);
        // Meshes when the app has them (DefaultPlugins, or MeshPlugin added
        // before this one); an app with assets but no meshes (e.g. tube
        // files only) gets none.
        #[cfg(feature = "render")]
        if app.is_plugin_added::<bevy::mesh::MeshPlugin>()
            && !app.is_plugin_added::<crate::TubeMeshPlugin>()
        {
            app.add_plugins(crate::TubeMeshPlugin);
        }
    }
}

/// Build a body for every new or changed `Tube` (one factorisation each).
#[allow(clippy::type_complexity)]
pub(crate) fn build_bodies(
    mut commands: Commands,
    mut tubes: Query<
        (
            Entity,
            &Tube,
            Option<&mut TubeBody>,
            &mut TubeSleep,
            &mut TubeSamples,
            &mut TubeReports,
            Option<&crate::TubeStart>,
            Option<&crate::TubeResume>,
        ),
        Changed<Tube>,
    >,
    time: Res<Time<Fixed>>,
    settings: Res<TubeSettings>,
    mut rejected: MessageWriter<TubeRejected>,
) {
    let dt = time.timestep().as_secs_f64() / settings.substeps as f64;
    for (entity, tube, body, mut sleep, mut samples, mut reports, start, resume) in &mut tubes {
        // A `Tube` only borrowed mutably, or set to what it was: nothing to do.
        if body.as_ref().is_some_and(|b| b.built_from == *tube) {
            continue;
        }
        // The model's own checks first (elements among them: `Tube::paper(_, 0)`
        // asks for 1 sample, but what the user wrote is 0 elements).
        let built = {
            // The fixed timestep is the plugin's: the spec's dt follows it.
            let mut spec = tube.spec.clone();
            spec.integrator.dt = dt;
            match resume {
                // A saved tube continues where it was (its dt made the plugin's).
                Some(r) if body.is_none() => r.0.restore().and_then(|mut m| {
                    if m.spec().integrator != spec.integrator {
                        m.set_newmark(spec.integrator)?;
                    }
                    Ok(m)
                }),
                _ => spec.build(),
            }
        }
        .and_then(|model| {
            if (2..=crate::tube::MAX_SAMPLES).contains(&tube.samples) {
                Ok(model)
            } else {
                Err(TubeError::InvalidParameter {
                    field: "samples",
                    value: tube.samples as f64,
                    reason: "must be in 2..=1048576",
                })
            }
        });
        // An edit keeps the running tube's pose and velocity; a new tube
        // starts where its TubeStart puts it.
        let (shape, settle, clock) = match (&body, start) {
            (Some(b), _) => (
                b.model().shape().ok(),
                false,
                Some((b.model().time(), b.model().steps())),
            ),
            (None, _) if resume.is_some() => (None, false, None),
            (None, Some(s)) => (Some(s.shape.clone()), s.settle, None),
            (None, None) => (None, false, None),
        };
        let edit = clock.is_some();
        let built = built.and_then(|mut model| {
            if let Some(shape) = shape {
                let l = model.spec().length();
                // An edited length keeps the tube from s = 0 and trims or
                // extends it at the far end; a start shape must fit as given.
                let shape = if edit && (shape.length() - l).abs() > 1e-9 * l {
                    shape.resized(l, tube_spline::shape::ShapeEnd::End)?
                } else {
                    shape
                };
                model.set_shape(&shape)?;
            }
            if let Some((time, steps)) = clock {
                model.set_clock(time, steps)?;
            }
            Ok(model)
        });
        match built {
            Ok(model) => {
                reports.clear(Check::Build);
                let mut fresh = TubeBody::new(model, dt, settings.substeps, tube);
                fresh.settle = settle;
                match body {
                    Some(mut b) => *b = fresh,
                    None => {
                        commands.entity(entity).insert(fresh);
                    }
                }
                sleep.sleeping = false;
                sleep.still_for = 0.0;
                samples.current.clear();
                samples.previous.clear();
            }
            Err(error) => {
                reports.reject(&mut rejected, entity, Check::Build, None, error);
            }
        }
    }
}

/// A tube whose `GlobalTransform` is not finite or not invertible is
/// refused (once) and pauses: it is not stepped, loaded, driven, sampled
/// or collided until its transform places it again, and nothing it would
/// compute from that transform (samples, meshes, reactions, bodies' poses)
/// is written. (Checked when the transform changes: a sleeping tube costs
/// nothing here.)
#[allow(clippy::type_complexity)]
fn check_placement(
    mut tubes: Query<
        (Entity, &GlobalTransform, &mut TubeReports),
        (With<Tube>, Changed<GlobalTransform>),
    >,
    mut rejected: MessageWriter<TubeRejected>,
) {
    for (entity, global, mut reports) in &mut tubes {
        if placed(global) {
            reports.clear(Check::Placement);
        } else {
            let error = placement_error(global, "GlobalTransform");
            reports.reject(&mut rejected, entity, Check::Placement, None, error);
        }
    }
}

/// A change of the fixed timestep (or substeps) refactors each body once.
fn follow_timestep(
    mut bodies: Query<(Entity, &mut TubeBody, &mut TubeReports)>,
    time: Res<Time<Fixed>>,
    settings: Res<TubeSettings>,
    mut rejected: MessageWriter<TubeRejected>,
) {
    let dt = time.timestep().as_secs_f64() / settings.substeps as f64;
    for (entity, mut body, mut reports) in &mut bodies {
        if body.dt != dt || body.substeps != settings.substeps {
            let newmark = Newmark {
                dt,
                ..body.model().spec().integrator
            };
            match body.model_mut().set_newmark(newmark) {
                Ok(()) => {
                    reports.clear(Check::Timestep);
                    body.guard.inputs_changed();
                    body.dt = dt;
                    body.substeps = settings.substeps;
                }
                Err(error) => {
                    reports.reject(&mut rejected, entity, Check::Timestep, None, error);
                }
            }
        }
    }
}

/// Move changed loads (and gravity) into the models, in the entity's frame.
#[allow(clippy::type_complexity)]
pub(crate) fn apply_loads(
    mut bodies: Query<(
        Entity,
        &mut TubeBody,
        Ref<TubeLoads>,
        Ref<GlobalTransform>,
        &mut TubeSleep,
        &mut TubeReports,
    )>,
    gravity: Res<TubeGravity>,
    mut rejected: MessageWriter<TubeRejected>,
) {
    for (entity, mut body, loads, global, mut sleep, mut reports) in &mut bodies {
        if !(body.loads_dirty || loads.is_changed() || global.is_changed() || gravity.is_changed())
        {
            continue;
        }
        if !placed(&global) {
            // (Refused by `check_placement`; loaded once it is placed again.)
            body.loads_dirty = true;
            continue;
        }
        body.loads_dirty = false;
        body.guard.inputs_changed();
        let to_local = global.rotation().inverse();
        let model = body.model_mut();
        model.clear_loads();
        let length = model.spec().length();
        let mut apply = || -> Result<(), TubeError> {
            // (An f32 `s` of `L` may round above it: it is the end.)
            for &(s, f) in &loads.forces {
                model
                    .add_point_force(snap_to_length(s as f64, length), to_vector3(to_local * f))?;
            }
            for &(s, t) in &loads.torques {
                model
                    .add_point_torque(snap_to_length(s as f64, length), to_vector3(to_local * t))?;
            }
            let mass = model.spec().mass_per_length();
            let q = to_vector3(to_local * loads.force_density)
                + to_vector3(to_local * gravity.0) * (mass * loads.gravity_scale as f64);
            model.set_force_density(q)
        };
        let mut applied = apply();
        if applied.is_ok() && std::mem::take(&mut body.settle) {
            let model = body.model_mut();
            applied = model
                .solve_static()
                .and_then(|()| model.recompute_acceleration());
        }
        let model = body.model_mut();
        match applied {
            Ok(()) => reports.clear(Check::Loads),
            Err(error) => {
                model.clear_loads();
                reports.reject(&mut rejected, entity, Check::Loads, None, error);
            }
        }
        sleep.sleeping = false;
        sleep.still_for = 0.0;
    }
}

/// Step every awake tube and sample it: in parallel over tubes on the
/// compute task pool.
pub(crate) fn step_bodies(
    mut bodies: Query<(
        &mut TubeBody,
        &GlobalTransform,
        &mut TubeSamples,
        &TubeSleep,
    )>,
    settings: Res<TubeSettings>,
) {
    let every_step = settings.sample_every_step;
    bodies
        .par_iter_mut()
        .for_each(|(mut body, global, mut samples, sleep)| {
            if !steps(sleep, global, &body) {
                return;
            }
            let body = &mut *body;
            for _ in 0..body.substeps {
                if !body.step_or_diverge() {
                    return;
                }
            }
            if every_step {
                sample(body, global, &mut samples);
            } else {
                body.unsampled = true;
            }
        });
}

/// Whether [`step_bodies`] steps this tube (a joined one steps with its
/// joints, `crate::joint`).
fn steps(sleep: &TubeSleep, global: &GlobalTransform, body: &TubeBody) -> bool {
    !((sleep.sleeping && sleep.enabled) || !placed(global) || body.joined)
}

/// Decide whether each tube [`step_bodies`] stepped falls asleep, from its
/// speeds at the step's very end: after contacts corrected it (a cable
/// resting on the ground moves at `g dt` before its contacts take that
/// out, and never slept).
pub(crate) fn fall_asleep(
    mut bodies: Query<(
        &TubeBody,
        &GlobalTransform,
        &mut TubeSamples,
        &mut TubeSleep,
    )>,
    time: Res<Time<Fixed>>,
) {
    let fixed_dt = time.timestep().as_secs_f32();
    bodies
        .par_iter_mut()
        .for_each(|(body, global, mut samples, mut sleep)| {
            if !steps(&sleep, global, body) || body.diverged.is_some() {
                return;
            }
            if sleep.enabled
                && body.model().is_slower_than(
                    sleep.linear_threshold as f64,
                    sleep.angular_threshold as f64,
                )
            {
                sleep.still_for += fixed_dt;
                if sleep.still_for >= sleep.time_to_sleep {
                    sleep.sleeping = true;
                    let samples = &mut *samples;
                    samples.previous.clone_from(&samples.current);
                }
            } else {
                sleep.still_for = 0.0;
            }
        });
}

/// Sample `body` into `samples` (world space): the last samples become
/// `previous`.
pub(crate) fn sample(body: &mut TubeBody, global: &GlobalTransform, samples: &mut TubeSamples) {
    let mut scratch = std::mem::take(&mut body.scratch);
    body.model().sample_into(&mut scratch);
    body.scratch = scratch;
    std::mem::swap(&mut samples.current, &mut samples.previous);
    samples
        .current
        .resize(body.scratch.len(), TubeFrame::default());
    // Decomposing the affine for its rotation costs a square root and
    // branches: once per tube, not per sample.
    let rotation = global.rotation();
    for (out, f) in samples.current.iter_mut().zip(&body.scratch) {
        *out = TubeFrame {
            s: f.s as f32,
            position: global.transform_point(to_vec3(f.position)),
            rotation: rotation * to_quat(f.frame),
        };
    }
    if samples.previous.len() != samples.current.len() {
        samples.previous.clone_from(&samples.current);
    }
    body.unsampled = false;
}

/// With [`TubePlugin::sample_per_frame`]: sample the tubes that stepped,
/// once per frame after the fixed steps (`previous` = `current`).
fn sample_for_frame(mut bodies: Query<(&mut TubeBody, &GlobalTransform, &mut TubeSamples)>) {
    bodies
        .par_iter_mut()
        .for_each(|(mut body, global, mut samples)| {
            if body.unsampled && placed(global) {
                sample(&mut body, global, &mut samples);
                let samples = &mut *samples;
                samples.previous.clone_from(&samples.current);
            }
        });
}

/// Reset diverged or reset-requested tubes and say so.
pub(crate) fn write_back(
    mut bodies: Query<(Entity, &mut TubeBody, &mut TubeSleep)>,
    mut diverged: MessageWriter<TubeDiverged>,
    mut reset: MessageWriter<TubeReset>,
) {
    for (entity, mut body, mut sleep) in &mut bodies {
        if !(body.diverged.is_some() || body.reset_requested) {
            continue;
        }
        if let Some(step) = body.diverged.take() {
            tracing::warn!(?entity, step, "bevy_tube: diverged, reset to rest");
            diverged.write(TubeDiverged { entity, step });
        }
        body.reset_requested = false;
        // A finite, valid model always resets; keep going if not.
        let _ = body.model_mut().reset(); // (model_mut renews the guard's reference)
        sleep.sleeping = false;
        sleep.still_for = 0.0;
        reset.write(TubeReset { entity });
    }
}
