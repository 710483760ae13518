//! # bevy_tube
//!
//! Real-time flexible tubes (catheters, guidewires, hoses, cables) for
//! [Bevy](https://bevy.org): the oriented-spline model of
//! [`tube_spline`] as ECS components stepped in Bevy's fixed schedule.
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_tube::prelude::*;
//!
//! fn main() {
//!     App::new()
//!         .add_plugins((MinimalPlugins, TubePlugin::default()))
//!         .add_systems(Startup, |mut commands: Commands| {
//!             // A 1 m silicone hose (8 mm outer, 5 mm inner radius) clamped
//!             // at its entity's origin, along local +X: a large-deformation
//!             // cable of a real material.
//!             commands.spawn((
//!                 Tube::cable(1.0, 0.008, TubeMaterial::SILICONE_RUBBER, 32).with_inner_radius(0.005),
//!                 Transform::from_xyz(0.0, 2.0, 0.0),
//!             ));
//!         })
//!         .run();
//! }
//! ```
//!
//! ## Contents
//!
//! | where | what |
//! |---|---|
//! | [`Tube`] (a [`TubeSpec`](tube_spline::TubeSpec)), [`TubePlugin`], [`TubeSet`] | the component and its description (model, material, shape, supports), the plugin and its phases (below) |
//! | [`TubeLoads`], [`TubeGravity`], [`TubeSamples`], [`TubeSleep`] | loads in, world-space cross-sections out, sleeping |
//! | [`attach`], [`insertion`], [`floating`] | nodes driven by entities, feeding a tube through an entry, the moving frame's inertial forces |
//! | `rapier`, `collision` (features) | rapier bodies as attachment targets both ways; contacts with colliders, bodies and tubes |
//! | `render`, `debug`, `asset` (features) | the tube's mesh, gizmos, `.tube.ron` files |
//! | [`diagnostics`] | step time, awake and sleeping tubes, contacts in Bevy's diagnostics |
//! | [`tube_spline`] | the numerical core: the models, the solvers, the exact solutions they are tested against |
//!
//! ## The model
//!
//! A tube is a rigid annulus (inner radius `a`, outer `b` \[m\]) swept along
//! an *oriented spline*: the axis `p(s) = p_ref(s) + X(s)` and a rotation
//! vector field `Θ(s)` turning the rest frame of each cross-section, both
//! quintic Hermite splines in the rest arc length `s` (C², three DOFs per
//! node and component: value, first and second derivative). Lagrange's
//! equations with
//!
//! `T = ½ μ̂ ∫ (π(b² - a²) |Ẋ|² + Θ̇ᵀ J Θ̇) ds`,  `U = ½ ∫ (k̂ |X'|² + ℓ̂ |Θ'|²) ds`
//!
//! (`μ̂` density \[kg/m³\], `k̂` tension stiffness \[N\], `ℓ̂` twist
//! stiffness [N·m²], `J` the annulus' inertia per unit density) give two
//! decoupled linear systems, `M_p Ẍ + C_p Ẋ + K_p X = S_p` and the same for
//! `Θ`. Newmark's average acceleration turns each step into one solve with
//! the constant matrix `F = M + dt/2 C + dt²/4 K`, factored once
//! (banded `L D Lᵀ`, half-bandwidth 5 per component): a step is a few
//! matrix-vector products and substitutions, 7 µs at 128 elements.
//! [`tube_spline`]'s docs give the details; the same interface (residual,
//! tangent, current factorisation) also runs a linear Timoshenko beam,
//! curved rest shapes and a geometrically exact rod for large deformation
//! (FAQ below).
//!
//! ## How it runs
//!
//! A [`Tube`] describes the tube (material, elements, supports, rest shape
//! in the entity's local frame). [`TubePlugin`] builds its simulation
//! ([`TubeBody`]: the factored model) the first time it sees it, and then,
//! in the fixed schedule, runs three system sets in order:
//!
//! | set | what happens |
//! |---|---|
//! | [`TubeSet::Prepare`] | build or rebuild bodies whose `Tube` changed (one factorisation), follow a change of `Time<Fixed>`'s timestep (one refactorisation), move changed [`TubeLoads`] and [`TubeGravity`] into the model, feed [`TubeInsertion`]s, drive attachments (and, feature `rapier`, lump carried bodies and take rapier's effect on them), wake touched tubes |
//! | [`TubeSet::Step`] | step every awake tube, `substeps` times per fixed step, sample its cross-sections into [`TubeSamples`] (world space; or once per frame after the fixed steps, `TubePlugin::sample_per_frame`): in parallel over tubes on Bevy's compute task pool; then (feature `collision`) resolve every tube's contacts with rapier's colliders, dynamic bodies and the other tubes in one solve (a sleeping tube pushed by something moving wakes) |
//! | [`TubeSet::Writeback`] | put tubes that stayed still to sleep (their speeds after the contacts); reset diverged or reset-requested tubes and write [`TubeDiverged`] / [`TubeReset`]; reactions on attachment targets; (feature `rapier`) carried bodies get their node's pose and velocity |
//!
//! Order your systems against these sets: set loads before `Prepare`, read
//! samples after `Writeback`.
//!
//! ## Frames and units
//!
//! SI units (m, kg, s, N). Loads and gravity are given in **world** space;
//! samples are in world space; the tube's rest shape is in the entity's
//! local frame (its `GlobalTransform` places the tube). The model is linear
//! about its rest shape: moving the entity moves the tube rigidly, without
//! inertial forces (add a [`TubeFloatingFrame`] for them).
//!
//! ## Features
//!
//! | feature | default | what it adds | cost from clean (debug, here) |
//! |---|---|---|---|
//! | (none) | | stepping, loads, sampling, sleeping, messages: headless, no renderer, window or audio | ~50 s |
//! | `asset` | yes (via `render`) | `TubeAssetPlugin`: `.tube.ron` description files as hot-reloadable Bevy assets | + bevy_asset (seconds) |
//! | `render` | yes | [`TubeMesh`]: the tube's surface through Bevy's mesh and PBR pipeline (implies `asset`) | ~12 min |
//! | `debug` | | `TubeDebugPlugin`: gizmos of nodes, frames and the rest shape | + gizmo crates |
//! | `window` | | winit and X11, for the examples only | + winit |
//! | `collision` | | the `collision` module: cross-sections against rapier colliders (dynamic bodies take the reaction), other tubes, a tube's own turns and a catheter's lumen (implies `rapier`) | nothing beyond `rapier` |
//! | `rapier` | | the `rapier` module: rapier bodies as attachment targets, both ways (kinematic ones drive nodes, dynamic ones are carried by them) | + ~50 s (bevy_rapier3d) |
//!
//! ## FAQ
//!
//! **Which model?** [`Tube::cable`] first: the large-deformation cable
//! ([`tube_spline::Model::Cable`]) of a real material
//! ([`tube_spline::Material`], in the prelude as `TubeMaterial`, with
//! presets from silicone hoses to nitinol guidewires and wire ropes): it
//! hangs, coils and swings through any rotation, one solve a step.
//! [`Tube::rod`] is the shearable Cosserat rod, [`Tube::kirchhoff_rod`]
//! the shear-rigid one with Newton's full convergence. For small
//! deflections about a rest shape, [`Tube::beam`] runs a linear Timoshenko
//! beam ([`tube_spline::Model::EulerBernoulli`]: its shear-rigid limit); a
//! curved rest shape ([`Tube::with_rest`]: arc, helix, fitted points) runs
//! [`tube_spline::CurvedTube`]. [`Tube::paper`] is the paper's model: the
//! axis behaves like a string under tension `k̂` (not a bending stiffness)
//! and the frames twist independently; the fastest model (its cost is in
//! `docs/benchmarks.md`) and the reference of the paper's Table 1.
//!
//! **Which `Nelt` and `dt`?** The step is implicit and unconditionally
//! stable, so `dt` is chosen for accuracy, not stability: the fixed rate you
//! need anyway (60 Hz for a scene, 1 kHz for haptics) is fine. Each element
//! is a quintic: the spatial error falls as h⁶, a beam's static deflection
//! under end and distributed loads is exact at any `Nelt`, and 8–16
//! elements per bend you want to see resolved are plenty for the eye. The
//! report (`docs/benchmarks.md`, `tube-bench report`) has error against cost
//! for every (Nelt, dt) and the cheapest configuration per target error.
//!
//! **Units?** SI everywhere: lengths in m, forces in N, torques in N·m,
//! densities in kg/m³, moduli in Pa, time in s. Every physical field's doc
//! states its unit.
//!
//! **Large motion?** The paper's model and the beams are linear about the
//! rest shape: deflections up to roughly a tenth of the length look right; a
//! soft tube hanging far under its own weight stretches instead of swinging.
//! [`Tube::with_rod`] runs [`tube_spline::RodTube`], a geometrically exact
//! (Simo-Reissner) rod: any rotation, hanging, coiling, full turns of twist;
//! its static tip is within 1e-5 of the elastica at 16 elements.
//! [`Tube::with_kirchhoff_rod`] runs its shear-rigid form (the director is
//! the axis' tangent: half the DOFs, about a third of the cost a step; for a
//! slender tube the same shape to its shear strain). They cost Newton
//! iterations with a refactored band (150 and 53 µs a step at 4 elements
//! and 1/60 s while the soft cantilever whips, see section 7 of
//! `docs/benchmarks.md`), straight rest shapes only, 2 elements or more.
//! [`Tube::with_cable`] is the shear-rigid rod built for frame and haptic
//! rates ([`tube_spline::RodOptions::real_time`]): bending `½ EI |p''|²`
//! (the curvature's where the rod does not stretch; one constant matrix),
//! one solve a step with an energy check, controlled dissipation 2. Its
//! step is several times cheaper than the Kirchhoff rod's at large steps;
//! its hang is the elastica's to its stretch (0.2 % for the soft cable).
//!
//! **Rigid bodies, catheters, contacts?** With the `rapier` feature an
//! attachment may target a rapier body: kinematic or fixed ones drive the
//! node, dynamic ones are carried by it (their mass inside the tube's step).
//! [`TubeInsertion`] feeds a tube through an entry point. With `collision`,
//! `TubeCollision` (the `collision` module) makes its cross-sections touch rapier's
//! colliders (a dynamic body hit by the tube is pushed back), other tubes, its
//! own turns (`self_collision`) or the lumen of the tube it runs `inside` (a
//! guidewire in a catheter). Each is tested against an independent truth (README).
//!
//! **Haptic rates, many tubes?** Run several fixed steps per frame (Bevy does
//! when `Time<Fixed>` is faster than the frame rate) and put the fixed
//! schedules on the single-threaded executor: the multi-threaded one costs
//! 130–310 µs of dispatch per fixed step here whatever runs, while the tubes
//! still step in parallel inside [`TubeSet::Step`]; sample once per frame
//! ([`TubePlugin::sample_per_frame`]). Measured with `examples/stress.rs`
//! (README): 100 tubes × 128 elements at 1 kHz in real time on 2 threads,
//! the ECS adding 6–15 % to the core step, a sleeping tube 16 ns.
//!
//! ```no_run
//! use bevy::app::{FixedFirst, FixedLast, FixedMain, FixedPostUpdate, FixedPreUpdate, RunFixedMainLoop};
//! use bevy::ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};
//! use bevy::prelude::*;
//!
//! let mut app = App::new();
//! app.add_plugins((MinimalPlugins, bevy_tube::TubePlugin::default().sample_per_frame()))
//!     .insert_resource(Time::<Fixed>::from_hz(1000.0));
//! for label in [
//!     RunFixedMainLoop.intern(),
//!     FixedMain.intern(),
//!     FixedFirst.intern(),
//!     FixedPreUpdate.intern(),
//!     FixedUpdate.intern(),
//!     FixedPostUpdate.intern(),
//!     FixedLast.intern(),
//! ] {
//!     app.edit_schedule(label, |s| {
//!         s.set_executor(SingleThreadedExecutor::new());
//!     });
//! }
//! app.run();
//! ```
//!
//! **Bad input?** Nothing panics on it: every check is in `docs/checks.md`;
//! a rejected tube, load, feed, attachment, collision setting or transform
//! writes [`TubeRejected`] and logs, once per cause (not every fixed step
//! while it stays); a diverged tube (non-finite state, or energy appearing
//! from nowhere) resets to rest and writes [`TubeDiverged`]. A tube whose
//! `GlobalTransform` is not finite or not invertible pauses: nothing NaN
//! reaches its samples, its mesh or the bodies it carries.

// Every public item says what it is, with its units.
#![warn(missing_docs)]

#[cfg(feature = "asset")]
pub mod asset;
pub mod attach;
mod body;
#[cfg(feature = "collision")]
pub mod collision;
#[cfg(feature = "debug")]
pub mod debug;
pub mod diagnostics;
pub mod floating;
pub mod geometry;
pub mod insertion;
mod joint;
mod loads;
mod messages;
mod plugin;
#[cfg(feature = "rapier")]
pub mod rapier;
#[cfg(feature = "render")]
pub mod render;
mod samples;
mod sleep;
mod tube;

#[cfg(feature = "asset")]
pub use asset::{TubeAsset, TubeAssetPlugin, TubeSource};
#[allow(deprecated)]
pub use attach::TubeNode;
pub use attach::{TubeAttachment, TubeAttachments, TubePoint, TubeReaction, TubeReactions};
pub use body::TubeBody;
#[cfg(feature = "collision")]
pub use collision::{TubeCollision, TubeCollisionPlugin, TubeContactPoint, TubeContacts};
pub use diagnostics::TubeDiagnosticsPlugin;
pub use floating::TubeFloatingFrame;
pub use insertion::{InsertionState, TubeInsertion};
pub use loads::{TubeGravity, TubeLoads};
pub use messages::{TubeDiverged, TubeRejected, TubeReset};
pub use plugin::{TubePlugin, TubeSet, TubeSettings};
#[cfg(feature = "rapier")]
pub use rapier::TubeRapierPlugin;
#[cfg(feature = "render")]
pub use render::{TubeMesh, TubeMeshPlugin};
pub use samples::{TubeFrame, TubeSamples};
pub use sleep::TubeSleep;
pub use tube::{MAX_SAMPLES, Tube, TubeResume, TubeStart};
pub use tube_spline;

/// Everything a user needs, in one `use`.
pub mod prelude {
    #[allow(deprecated)]
    pub use crate::TubeNode;
    #[cfg(feature = "debug")]
    pub use crate::debug::{TubeDebug, TubeDebugPlugin};
    pub use crate::{
        InsertionState, Tube, TubeAttachment, TubeAttachments, TubeBody, TubeDiagnosticsPlugin,
        TubeDiverged, TubeFloatingFrame, TubeFrame, TubeGravity, TubeInsertion, TubeLoads,
        TubePlugin, TubePoint, TubeReaction, TubeReactions, TubeRejected, TubeReset, TubeResume,
        TubeSamples, TubeSet, TubeSleep, TubeStart,
    };
    #[cfg(feature = "collision")]
    pub use crate::{TubeCollision, TubeContacts};
    #[cfg(feature = "render")]
    pub use crate::{TubeMesh, TubeMeshPlugin};
    // (As `TubeMaterial`: Bevy's prelude has a `Material` of its own.)
    pub use tube_spline::Material as TubeMaterial;
    pub use tube_spline::{
        Elastic, Holds, Model, RestShape, Support, SupportKind, TubeParams, TubeShape,
        TubeSnapshot, TubeSpec,
    };
}
