//! World-space samples of the tube's cross-sections, for gameplay code and
//! rendering.

use bevy::prelude::*;

/// One cross-section: position of the axis and orientation of the section
/// (its local z is the section normal, along the axis), world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TubeFrame {
    /// Arc length of the rest shape \[m\].
    pub s: f32,
    /// The axis point \[m\], world space.
    pub position: Vec3,
    /// The section's orientation (local z along the axis), world space.
    pub rotation: Quat,
}

impl Default for TubeFrame {
    fn default() -> Self {
        Self {
            s: 0.0,
            position: Vec3::ZERO,
            rotation: Quat::IDENTITY,
        }
    }
}

/// The sampled cross-sections after the last fixed step (`current`) and
/// the one before (`previous`), equally spaced in `s` from 0 to `L`, world
/// space. Interpolate between them with `Time<Fixed>::overstep_fraction()`
/// for motion that is smooth at any frame rate. With
/// [`TubePlugin::sample_per_frame`](crate::TubePlugin::sample_per_frame)
/// they are taken once per frame after its fixed steps, `previous` =
/// `current`.
#[derive(Component, Clone, Debug, Default, PartialEq)]
pub struct TubeSamples {
    /// After the last fixed step.
    pub current: Vec<TubeFrame>,
    /// After the one before.
    pub previous: Vec<TubeFrame>,
}

impl TubeSamples {
    /// Sample `i` between the last two fixed steps (`alpha` in `[0, 1]`).
    pub fn interpolated(&self, i: usize, alpha: f32) -> Option<TubeFrame> {
        let (c, p) = (
            self.current.get(i)?,
            self.previous.get(i).or(self.current.get(i))?,
        );
        Some(TubeFrame {
            s: c.s,
            position: p.position.lerp(c.position, alpha),
            rotation: p.rotation.slerp(c.rotation, alpha),
        })
    }
}
