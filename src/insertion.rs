//! Insertion and retraction through an entry point: a catheter fed through
//! an introducer sheath, a cable paid out of a reel.
//!
//! A [`TubeInsertion`] on a tube entity puts the entry at the entity's
//! origin, facing along the tube's rest tangent (local +x for
//! `RestShape::along_x`): the part of the tube past the entry is simulated
//! freely, the part behind it runs straight through the sheath. Set
//! [`TubeInsertion::target`] (and [`TubeInsertion::twist`]) and the tube feeds
//! towards it at up to [`TubeInsertion::speed`], every fixed step, in
//! [`TubeSet::Prepare`]. A new (or rebuilt) tube is placed at rest at the
//! target it has when its `TubeBody` is built (in `PreUpdate`), and feeds
//! from there. The mesh, the samples and
//! `position_at` cover the whole tube, the outside part included.
//!
//! The model keeps its length and its factorisation; the nodes behind the
//! entry are held on the entry line and the supports change (one
//! refactorisation) only when a node crosses the entry
//! ([`tube_spline::insertion`] has the method and its tests: fed and
//! pulled back, a tube rests like one built at the final length). The
//! insertion owns the tube's supports: `Tube::supports` and attachments
//! that need supports do not combine with it.
//!
//! ```
//! use bevy::prelude::*;
//! use bevy_tube::prelude::*;
//!
//! fn setup(mut commands: Commands) {
//!     commands.spawn((
//!         Tube::paper(TubeParams { length: 1.2, ..TubeParams::paper_benchmark() }, 24),
//!         // 0.3 m past the entry to start with, fed at up to 5 cm/s.
//!         TubeInsertion::new(0.3).with_speed(0.05),
//!         Transform::from_xyz(-0.5, 1.0, 0.0), // the entry
//!     ));
//! }
//!
//! fn push(mut feeds: Query<&mut TubeInsertion>) {
//!     for mut f in &mut feeds {
//!         f.target = 1.0; // feed to 1 m past the entry
//!     }
//! }
//! # App::new().add_systems(Startup, setup).add_systems(Update, push);
//! ```

use bevy::prelude::*;
use tube_spline::TubeError;
use tube_spline::insertion::Insertion;

use crate::body::{TubeBody, snap_to_length};
use crate::messages::{Check, TubeRejected, TubeReports, TubeReset};
use crate::{TubeSet, TubeSettings, TubeSleep};

/// Feed a tube through an entry point at its entity's origin (see the
/// module docs).
#[derive(Component, Clone, Debug, PartialEq)]
#[require(InsertionState)]
pub struct TubeInsertion {
    /// Length past the entry to feed to \[m\], in `(0, L]` (`L` written as
    /// an f32, which may round above the tube's f64 length, is `L`: up to
    /// one f32 step above it is taken as the whole tube).
    pub target: f32,
    /// Feed speed limit \[m/s\], > 0.
    pub speed: f32,
    /// Rotation about the entry axis to turn to \[rad\] (any number of turns).
    pub twist: f32,
    /// Twist rate limit \[rad/s\], > 0.
    pub twist_speed: f32,
}

impl TubeInsertion {
    /// Start `inserted` \[m\] past the entry, untwisted, with speed limits of
    /// 5 cm/s and 1 rad/s.
    pub fn new(inserted: f32) -> Self {
        Self {
            target: inserted,
            speed: 0.05,
            twist: 0.0,
            twist_speed: 1.0,
        }
    }

    /// With a feed speed limit \[m/s\].
    pub fn with_speed(mut self, speed: f32) -> Self {
        self.speed = speed;
        self
    }
}

/// Where the feed is now (kept beside the [`TubeInsertion`]).
#[derive(Component, Default, Debug)]
pub struct InsertionState {
    feed: Option<Insertion>,
    /// The build of the `TubeBody` the feed was placed on (`TubeBody::id`).
    placed_on: Option<u64>,
}

impl InsertionState {
    /// Length past the entry now \[m\] (`None` before the tube is built).
    pub fn inserted(&self) -> Option<f64> {
        self.feed.as_ref().map(|f| f.inserted())
    }

    /// Rotation about the entry axis now \[rad\].
    pub fn twist(&self) -> Option<f64> {
        self.feed.as_ref().map(|f| f.twist())
    }

    /// Nodes behind the entry (held on its line): nodes `0..n`.
    pub fn outside_nodes(&self) -> Option<usize> {
        self.feed.as_ref().map(|f| f.outside_nodes())
    }
}

/// Feeds tubes with a [`TubeInsertion`] (added by `TubePlugin`).
pub struct TubeInsertionPlugin;

impl Plugin for TubeInsertionPlugin {
    fn build(&self, app: &mut App) {
        let schedule = app.world().resource::<TubeSettings>().schedule;
        // A new body is placed at its feed as soon as it is built, so a
        // `TubeBody` is always where its insertion says.
        app.add_systems(
            PreUpdate,
            place_new_feeds.after(crate::plugin::build_bodies),
        )
        .add_systems(
            schedule,
            feed_tubes
                .in_set(TubeSet::Prepare)
                .after(crate::plugin::build_bodies)
                .before(crate::plugin::apply_loads),
        );
    }
}

/// Check `f` against a tube of `length` \[m\]; its target \[m\] in f64
/// (within f32 rounding of `length`, `length` itself).
fn check(f: &TubeInsertion, length: f64) -> Result<f64, TubeError> {
    for (field, v) in [("speed", f.speed), ("twist_speed", f.twist_speed)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(TubeError::InvalidParameter {
                field,
                value: v as f64,
                reason: "must be finite and > 0",
            });
        }
    }
    if !f.twist.is_finite() {
        return Err(TubeError::NonFinite { field: "twist" });
    }
    let target = snap_to_length(f.target as f64, length);
    if !(target > 0.0 && target <= length) {
        return Err(TubeError::InvalidParameter {
            field: "target",
            value: f.target as f64,
            reason: "must be in (0, L]: some of the tube past the entry, no more than all of it",
        });
    }
    Ok(target)
}

/// Move `now` towards `target` by at most `step`.
fn towards(now: f64, target: f64, step: f64) -> f64 {
    now + (target - now).clamp(-step, step)
}

/// The tubes an insertion feeds.
type Feeds<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static TubeInsertion,
        &'static mut InsertionState,
        &'static mut TubeBody,
        &'static mut TubeSleep,
        &'static mut TubeReports,
    ),
>;

/// Place each newly built body at its feed (what `feed_tubes` does first
/// for a body it has not placed), before the frame's fixed steps.
fn place_new_feeds(tubes: Feeds, time: Res<Time<Fixed>>, rejected: MessageWriter<TubeRejected>) {
    feed(tubes, time, &[], rejected, false);
}

fn feed_tubes(
    tubes: Feeds,
    time: Res<Time<Fixed>>,
    mut resets: MessageReader<TubeReset>,
    rejected: MessageWriter<TubeRejected>,
) {
    // A reset tube is back at its rest shape: place it at its feed again.
    let reset: Vec<Entity> = resets.read().map(|r| r.entity).collect();
    feed(tubes, time, &reset, rejected, true);
}

/// Place new bodies at their feed and, with `advance`, move the others
/// towards their targets by a fixed step.
fn feed(
    mut tubes: Feeds,
    time: Res<Time<Fixed>>,
    reset: &[Entity],
    mut rejected: MessageWriter<TubeRejected>,
    advance: bool,
) {
    let dt = time.timestep().as_secs_f64();
    for (entity, wanted, mut state, mut body, mut sleep, mut reports) in &mut tubes {
        let rebuilt = state.placed_on != Some(body.id) || reset.contains(&entity);
        let length = body.model().spec().length();
        let id = body.id;
        let result = check(wanted, length).and_then(|target| {
            let model = body.model_mut();
            match state.feed.as_mut() {
                Some(_) if !rebuilt && !advance => Ok(false),
                Some(feed) if !rebuilt => {
                    let inserted = towards(feed.inserted(), target, wanted.speed as f64 * dt);
                    let twist = towards(
                        feed.twist(),
                        wanted.twist as f64,
                        wanted.twist_speed as f64 * dt,
                    );
                    if inserted == feed.inserted() && twist == feed.twist() {
                        return Ok(false);
                    }
                    feed.set(model, inserted, twist).map(|()| true)
                }
                // A new model (first build, or rebuilt): placed where the
                // feed was, at rest.
                _ => {
                    let (inserted, twist) = state
                        .feed
                        .as_ref()
                        .map_or((target, wanted.twist as f64), |f| (f.inserted(), f.twist()));
                    state.feed = Some(Insertion::new(model, inserted, twist)?);
                    state.placed_on = Some(id);
                    Ok(true)
                }
            }
        });
        match result {
            Ok(moved) => {
                reports.clear(Check::Insertion);
                if moved {
                    sleep.sleeping = false;
                    sleep.still_for = 0.0;
                }
            }
            Err(error) => {
                reports.reject(&mut rejected, entity, Check::Insertion, None, error);
            }
        }
    }
}
