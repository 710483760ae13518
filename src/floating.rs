//! The floating frame: a tube whose entity moves (parented to an
//! instrument, or moved by the user) feels the inertial forces of that
//! motion, so large rigid motion comes out right for every model, the linear
//! ones included, with their factorisation unchanged.
//!
//! The models live in the entity's frame. A [`TubeFloatingFrame`] makes the
//! plugin measure that frame's motion each fixed step (finite differences of
//! the `GlobalTransform` over the time since it last changed: origin
//! acceleration `a`, angular velocity `ω` and acceleration `α`, in the
//! entity's frame) and add the d'Alembert force density
//! `q(s) = -ρA [a + α × r + ω × (ω × r) + 2 ω × v]` at four Gauss points per
//! element (`r`, `v` the section's position and velocity in the frame from
//! the last step), on top of the tube's loads and gravity (which the plugin
//! already turns into the frame). A tube carried rigidly at constant
//! velocity feels nothing and stores nothing; a turn or an acceleration
//! swings it as it would in the world. Opt-in: a teleported entity would
//! feel a huge acceleration.

use bevy::prelude::*;
use nalgebra::Vector3;
use tube_spline::{Field, TubeError};

use crate::body::{TubeBody, placed, to_vector3};
use crate::messages::{Check, TubeRejected, TubeReports};
use crate::{TubeSet, TubeSettings};

/// Opt-in: add the inertial forces of the entity's motion (see the module docs).
#[derive(Component, Clone, Debug, Default, PartialEq)]
pub struct TubeFloatingFrame {
    state: Option<FrameState>,
}

/// The frame's last pose and rates (world space).
#[derive(Clone, Copy, Debug, PartialEq)]
struct FrameState {
    translation: Vec3,
    rotation: Quat,
    velocity: Vec3,
    angular_velocity: Vec3,
    acceleration: Vec3,
    angular_acceleration: Vec3,
    /// Fixed steps since the pose last changed.
    steps: u32,
}

impl TubeFloatingFrame {
    /// The frame's measured `(acceleration [m/s²], angular velocity [rad/s],
    /// angular acceleration [rad/s²])` in world space, once two poses were seen.
    pub fn rates(&self) -> Option<(Vec3, Vec3, Vec3)> {
        self.state
            .map(|s| (s.acceleration, s.angular_velocity, s.angular_acceleration))
    }
}

/// Measures floating frames and adds their inertial loads (added by `TubePlugin`).
pub struct TubeFloatingFramePlugin;

impl Plugin for TubeFloatingFramePlugin {
    fn build(&self, app: &mut App) {
        let schedule = app.world().resource::<TubeSettings>().schedule;
        app.add_systems(
            schedule,
            (
                reload_floating.before(crate::plugin::apply_loads),
                inertial_loads.after(crate::plugin::apply_loads),
            )
                .in_set(TubeSet::Prepare),
        );
    }
}

/// The inertial loads change every step: have the tube's own loads rebuilt
/// (cleared and set again) before they are added.
fn reload_floating(mut tubes: Query<&mut TubeBody, With<TubeFloatingFrame>>) {
    for mut body in &mut tubes {
        body.loads_dirty = true;
    }
}

/// Four-point Gauss-Legendre on `[0, 1]`: `(ξ, weight)` (exact for the
/// quintic basis times a linear density).
const GAUSS4: [(f64, f64); 4] = [
    (0.069_431_844_202_973_7, 0.173_927_422_568_726_9),
    (0.330_009_478_207_571_9, 0.326_072_577_431_273_1),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_1),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_9),
];

fn inertial_loads(
    mut tubes: Query<(
        Entity,
        &mut TubeFloatingFrame,
        &mut TubeBody,
        &GlobalTransform,
        &mut TubeReports,
    )>,
    time: Res<Time<Fixed>>,
    mut rejected: MessageWriter<TubeRejected>,
) {
    let dt = time.timestep().as_secs_f32();
    for (entity, mut frame, mut body, global, mut reports) in &mut tubes {
        if !placed(global) {
            // (Refused by the plugin's placement check.) Measured afresh
            // once placed again: a jump back is no acceleration.
            frame.state = None;
            continue;
        }
        let (_, rotation, translation) = global.to_scale_rotation_translation();
        let state = match frame.state {
            None => FrameState {
                translation,
                rotation,
                velocity: Vec3::ZERO,
                angular_velocity: Vec3::ZERO,
                acceleration: Vec3::ZERO,
                angular_acceleration: Vec3::ZERO,
                steps: 0,
            },
            Some(mut s) => {
                s.steps += 1;
                if translation != s.translation || rotation != s.rotation {
                    // The pose changed over `steps` fixed steps (transforms
                    // propagate once a frame).
                    let h = dt * s.steps as f32;
                    let velocity = (translation - s.translation) / h;
                    let turn = rotation * s.rotation.inverse();
                    let (axis, angle) = turn.to_axis_angle();
                    let angle = if angle > std::f32::consts::PI {
                        angle - std::f32::consts::TAU
                    } else {
                        angle
                    };
                    let angular_velocity = axis * (angle / h);
                    s.acceleration = (velocity - s.velocity) / h;
                    s.angular_acceleration = (angular_velocity - s.angular_velocity) / h;
                    s.velocity = velocity;
                    s.angular_velocity = angular_velocity;
                    s.translation = translation;
                    s.rotation = rotation;
                    s.steps = 0;
                } else if s.steps > 1 {
                    // Still: the frame has stopped.
                    s.acceleration = Vec3::ZERO;
                    s.angular_acceleration = Vec3::ZERO;
                    s.velocity = Vec3::ZERO;
                    s.angular_velocity = Vec3::ZERO;
                }
                s
            }
        };
        frame.state = Some(state);
        // In the entity's frame.
        let to_local = rotation.inverse();
        let a = to_vector3(to_local * state.acceleration);
        let w = to_vector3(to_local * state.angular_velocity);
        let al = to_vector3(to_local * state.angular_acceleration);
        if a == Vector3::zeros() && w == Vector3::zeros() && al == Vector3::zeros() {
            reports.clear(Check::Inertial);
            continue;
        }
        let model = body.model_mut();
        let cfg = model.spec();
        let (h, n, mass) = (cfg.element_length(), cfg.elements, cfg.mass_per_length());
        let mut add = || -> Result<(), TubeError> {
            for e in 0..n {
                for (xi, weight) in GAUSS4 {
                    let s = (e as f64 + xi) * h;
                    let r = model.position_at(s)?;
                    let v = model.field_at(Field::Position, s)?.velocity;
                    let acc = a + al.cross(&r) + w.cross(&w.cross(&r)) + w.cross(&v) * 2.0;
                    model.add_point_force(s, acc * (-mass * weight * h))?;
                }
            }
            Ok(())
        };
        match add() {
            Ok(()) => reports.clear(Check::Inertial),
            Err(error) => {
                reports.reject(&mut rejected, entity, Check::Inertial, None, error);
            }
        }
    }
}
