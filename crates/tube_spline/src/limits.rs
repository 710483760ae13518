//! The ranges every input is checked against, and the checks.
//!
//! Each range is many decades wider than any tube a simulator meets, and
//! narrow enough that no derived quantity — the step matrices' entries
//! (`dt² k / h³` at the finest mesh), the pivots, the energies (quadratic in
//! the state) — can leave f64's range: a value inside them gives a finite
//! state, a value outside is refused with an error naming its field, never
//! clamped.

use crate::error::{Result, TubeError};

/// Tube length `L` \[m\].
pub const LENGTH: (f64, f64) = (1e-6, 1e6);
/// Radii \[m\] (the outer radius; the inner one is below it).
pub const RADIUS: (f64, f64) = (1e-9, 1e3);
/// Stiffnesses and moduli: `k̂` \[N\], `ℓ̂` \[N·m²\], `E`, `G` \[Pa\], rigidities.
pub const STIFFNESS: (f64, f64) = (1e-12, 1e20);
/// Densities \[kg/m³\].
pub const DENSITY: (f64, f64) = (1e-12, 1e12);
/// Damping coefficients (`m̂` \[N·s/m⁴\], `α` \[1/s\], `β` \[s\], `χ`): `0` to this.
pub const DAMPING: f64 = 1e12;
/// Time step \[s\].
pub const DT: (f64, f64) = (1e-9, 1e3);
/// Positions, displacements \[m\], rotations \[rad\] and their rates
/// \[m/s, rad/s\], and their scaled derivatives: magnitude at most this.
pub const STATE: f64 = 1e9;
/// Rest curvature and torsion \[1/m\], magnitude at most this.
pub const CURVATURE: f64 = 1e9;
/// Lumped bodies' masses \[kg\] and moments of inertia \[kg·m²\]: magnitude at most this.
pub const INERTIA: f64 = 1e15;
/// Loads: forces \[N\], torques \[N·m\], densities \[N/m, N·m/m\].
pub const LOAD: f64 = 1e20;

/// Any vector given to a product or solve with a tube's matrices
/// (`apply_tangent`, `solve_tangent`): magnitude at most this, so that the
/// matrices' entries (within the ranges above) keep the result finite.
pub const VECTOR: f64 = 1e150;

/// `value` finite and within `[lo, hi]` (a positive range: `> 0` first).
pub(crate) fn check_range(field: &'static str, value: f64, (lo, hi): (f64, f64)) -> Result<()> {
    if !value.is_finite() {
        return Err(TubeError::NonFinite { field });
    }
    if value <= 0.0 && lo > 0.0 {
        return Err(TubeError::InvalidParameter {
            field,
            value,
            reason: "must be > 0",
        });
    }
    if value < lo || value > hi {
        return Err(TubeError::OutOfRange {
            field,
            value,
            min: lo,
            max: hi,
        });
    }
    Ok(())
}

/// Every entry of `values` finite and of magnitude at most `max`.
pub(crate) fn check_magnitude(field: &'static str, values: &[f64], max: f64) -> Result<()> {
    for &value in values {
        if !value.is_finite() {
            return Err(TubeError::NonFinite { field });
        }
        if value.abs() > max {
            return Err(TubeError::OutOfRange {
                field,
                value,
                min: -max,
                max,
            });
        }
    }
    Ok(())
}
