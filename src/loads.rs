//! Loads users set per frame, and gravity.

use bevy::prelude::*;

/// Loads on one tube, in **world** space. They persist until changed; a
/// change (or a change of the entity's rotation) reaches the model in the
/// next [`TubeSet::Prepare`](crate::TubeSet::Prepare), and wakes the tube.
#[derive(Component, Clone, Debug, PartialEq)]
pub struct TubeLoads {
    /// Point forces `(s \[m\], f \[N\])` at arc lengths of the rest shape.
    pub forces: Vec<(f32, Vec3)>,
    /// Point torques `(s \[m\], τ \[N·m\])`.
    pub torques: Vec<(f32, Vec3)>,
    /// A uniform force density \[N/m\] on top of gravity.
    pub force_density: Vec3,
    /// Scale of [`TubeGravity`] for this tube (0 disables it).
    pub gravity_scale: f32,
}

impl Default for TubeLoads {
    /// No loads, gravity on.
    fn default() -> Self {
        Self {
            forces: Vec::new(),
            torques: Vec::new(),
            force_density: Vec3::ZERO,
            gravity_scale: 1.0,
        }
    }
}

impl TubeLoads {
    /// No loads, gravity on.
    pub fn new() -> Self {
        Self::default()
    }

    /// Remove point loads and the extra density (gravity stays).
    pub fn clear(&mut self) {
        self.forces.clear();
        self.torques.clear();
        self.force_density = Vec3::ZERO;
    }
}

/// Gravitational acceleration for every tube \[m/s²\], world space
/// (default `(0, -9.81, 0)`). Each tube feels it as its mass per length
/// times `g` times its `gravity_scale`. With the `rapier` feature it
/// follows the gravity of rapier's default context (one gravity for bodies
/// and tubes), unless [`TubePlugin::with_own_gravity`](crate::TubePlugin::with_own_gravity).
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct TubeGravity(pub Vec3);

impl Default for TubeGravity {
    fn default() -> Self {
        Self(Vec3::new(0.0, -9.81, 0.0))
    }
}
