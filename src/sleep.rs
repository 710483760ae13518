//! Sleeping: a tube that stays still costs nothing until something touches it.

use bevy::prelude::*;

/// When a tube sleeps. It falls asleep once its largest nodal speed stays
/// below `linear_threshold` \[m/s\] and its largest angular speed below
/// `angular_threshold` \[rad/s\] for `time_to_sleep` \[s\] of simulated time
/// (its speeds at the step's end, after its contacts), and wakes when its
/// `Tube` or `TubeLoads` change, gravity changes, its entity turns,
/// something moving pushes it (feature `collision`: a dynamic body, a
/// moving collider or another tube), or `sleeping` is set to false.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct TubeSleep {
    /// Largest nodal speed still counted as still \[m/s\] (default 1e-4).
    pub linear_threshold: f32,
    /// Largest angular speed still counted as still \[rad/s\] (default 1e-3).
    pub angular_threshold: f32,
    /// Simulated time below both before it sleeps \[s\] (default 0.5).
    pub time_to_sleep: f32,
    /// Whether the tube is asleep now (write `false` to wake it).
    pub sleeping: bool,
    /// Simulated time spent below the thresholds \[s\].
    pub still_for: f32,
    /// Set `false` to keep this tube awake for ever.
    pub enabled: bool,
}

impl Default for TubeSleep {
    fn default() -> Self {
        Self {
            linear_threshold: 1e-4,
            angular_threshold: 1e-3,
            time_to_sleep: 0.5,
            sleeping: false,
            still_for: 0.0,
            enabled: true,
        }
    }
}
