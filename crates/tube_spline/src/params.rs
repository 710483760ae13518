//! Physical and numerical parameters, each validated into a typed error.

use crate::error::{Result, TubeError};

/// The most elements a tube may have. Memory grows by about 3 kB an element
/// (state, loads and three factorisations), so this cap keeps one tube under
/// about 3 GB; the step stays linear in `Nelt` up to it.
pub const MAX_ELEMENTS: usize = 1 << 20;

/// Material and geometry of the paper's tube (SI units throughout). Also
/// the `Paper(..)` model of a tube file ([`crate::file`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TubeParams {
    /// Rest length `L` \[m\], > 0.
    pub length: f64,
    /// Inner radius `a` of the annulus \[m\], `0 ≤ a < b` (`a = 0` is a solid rod).
    pub inner_radius: f64,
    /// Outer radius `b` \[m\], > a.
    pub outer_radius: f64,
    /// Axial stiffness `k̂` \[N\]: energy `½ k̂ ∫ |X'|² ds`, > 0.
    pub stiffness: f64,
    /// Rotational stiffness `ℓ̂` [N·m²]: energy `½ ℓ̂ ∫ |Θ'|² ds`, > 0.
    pub twist_stiffness: f64,
    /// Density `μ̂` \[kg/m³\]: mass per length `μ̂ π (b² - a²)`, > 0.
    pub density: f64,
    /// Viscous friction `m̂` [N·s/m⁴] (mass-proportional damping, rate `m̂/μ̂` \[1/s\]), ≥ 0.
    pub damping: f64,
}

impl TubeParams {
    /// The parameters of the paper's benchmark (Section 4).
    pub fn paper_benchmark() -> Self {
        Self {
            length: 12.0,
            inner_radius: 0.32,
            outer_radius: 0.4,
            stiffness: 1.2,
            twist_stiffness: 1.0,
            density: 0.8,
            damping: 0.5,
        }
    }

    /// Check every field; the error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        use crate::limits::{DAMPING, DENSITY, STIFFNESS, check_range};
        check_geometry(self.length, self.inner_radius, self.outer_radius)?;
        check_range("stiffness", self.stiffness, STIFFNESS)?;
        check_range("twist_stiffness", self.twist_stiffness, STIFFNESS)?;
        check_range("density", self.density, DENSITY)?;
        if !self.damping.is_finite() {
            return Err(TubeError::NonFinite { field: "damping" });
        }
        if self.damping > DAMPING {
            check_range("damping", self.damping, (0.0, DAMPING))?;
        }
        if self.damping < 0.0 {
            return Err(TubeError::InvalidParameter {
                field: "damping",
                value: self.damping,
                reason: "must be >= 0",
            });
        }
        Ok(())
    }

    /// Cross-section area `π (b² - a²)` \[m²\].
    pub fn area(&self) -> f64 {
        let (a, b) = (self.inner_radius, self.outer_radius);
        std::f64::consts::PI * (b * b - a * a)
    }

    /// Second moment `(π/4)(b⁴ - a⁴)` \[m⁴\] (the transverse factor of `B̃`).
    pub fn second_moment(&self) -> f64 {
        let (a, b) = (self.inner_radius, self.outer_radius);
        std::f64::consts::FRAC_PI_4 * (b.powi(4) - a.powi(4))
    }

    /// Mass per unit length `μ̂ π (b² - a²)` \[kg/m\].
    pub fn mass_per_length(&self) -> f64 {
        self.density * self.area()
    }
}

/// Check a tube's length and annulus `0 ≤ a < b` \[m\]; the error names
/// the first bad field.
pub(crate) fn check_geometry(length: f64, inner_radius: f64, outer_radius: f64) -> Result<()> {
    use crate::limits::{LENGTH, RADIUS, check_range};
    check_range("length", length, LENGTH)?;
    if !inner_radius.is_finite() {
        return Err(TubeError::NonFinite {
            field: "inner_radius",
        });
    }
    if inner_radius < 0.0 {
        return Err(TubeError::InvalidParameter {
            field: "inner_radius",
            value: inner_radius,
            reason: "must be >= 0",
        });
    }
    check_range("outer_radius", outer_radius, RADIUS)?;
    if inner_radius >= outer_radius {
        return Err(TubeError::InvalidParameter {
            field: "inner_radius",
            value: inner_radius,
            reason: "must be < outer_radius",
        });
    }
    Ok(())
}

/// Newmark time stepping (Eq. 33-41): `β1` weights the velocity update
/// (`γ` in the usual notation), `β2` the position update (`2β`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Newmark {
    /// Time step \[s\], > 0.
    pub dt: f64,
    /// `β1` (velocity), `½ ≤ β1 ≤ β2` (default ½).
    #[serde(default = "half")]
    pub beta1: f64,
    /// `β2` (position), `β2 ≥ β1` (default ½).
    #[serde(default = "half")]
    pub beta2: f64,
}

fn half() -> f64 {
    0.5
}

impl Newmark {
    /// Average acceleration (trapezoidal rule), `β1 = β2 = ½`: second order,
    /// unconditionally stable, energy-conserving without damping.
    pub fn average_acceleration(dt: f64) -> Self {
        Self {
            dt,
            beta1: 0.5,
            beta2: 0.5,
        }
    }

    /// Check `dt > 0` and the unconditionally stable region `β2 ≥ β1 ≥ ½`.
    pub fn validate(&self) -> Result<()> {
        crate::limits::check_range("dt", self.dt, crate::limits::DT)?;
        for (field, v) in [("beta1", self.beta1), ("beta2", self.beta2)] {
            if !v.is_finite() {
                return Err(TubeError::NonFinite { field });
            }
        }
        if self.beta1 < 0.5 {
            return Err(TubeError::InvalidParameter {
                field: "beta1",
                value: self.beta1,
                reason: "must be >= 0.5 (unconditional stability needs beta2 >= beta1 >= 0.5)",
            });
        }
        if self.beta2 < self.beta1 {
            return Err(TubeError::InvalidParameter {
                field: "beta2",
                value: self.beta2,
                reason: "must be >= beta1 (unconditional stability needs beta2 >= beta1 >= 0.5)",
            });
        }
        Ok(())
    }
}

/// How a support holds its node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
pub enum SupportKind {
    /// The values of the held fields are held (the physical clamp of this
    /// model: position and orientation of the cross-section). Converges at the
    /// spline's full order. The default.
    #[default]
    Fixed,
    /// The paper's choice: value, first and second derivative of the held
    /// fields are held. Over-constrains the problem (first-order error); kept
    /// to reproduce the paper's Table 1.
    PaperClamp,
}

/// Which fields a support holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
pub enum Holds {
    /// Position and rotation (a weld).
    #[default]
    Both,
    /// Position only (a ball joint: the cross-section may turn).
    Position,
    /// Rotation only.
    Rotation,
}

impl Holds {
    /// Whether `field` is held.
    pub fn holds(self, field: crate::Field) -> bool {
        matches!(
            (self, field),
            (Holds::Both, _)
                | (Holds::Position, crate::Field::Position)
                | (Holds::Rotation, crate::Field::Rotation)
        )
    }
}

/// A support at one node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Support {
    /// Node index, `0..=Nelt`.
    pub node: usize,
    /// What is held of each held field (default `Fixed`).
    #[serde(default)]
    pub kind: SupportKind,
    /// Which fields are held (default `Both`).
    #[serde(default)]
    pub holds: Holds,
}

impl Support {
    /// `Fixed` of both fields at `node`.
    pub fn fixed(node: usize) -> Self {
        Self {
            node,
            kind: SupportKind::Fixed,
            holds: Holds::Both,
        }
    }

    /// `PaperClamp` of both fields at `node`.
    pub fn paper_clamp(node: usize) -> Self {
        Self {
            node,
            kind: SupportKind::PaperClamp,
            holds: Holds::Both,
        }
    }

    /// `Fixed` of the position only (a ball joint).
    pub fn ball(node: usize) -> Self {
        Self {
            node,
            kind: SupportKind::Fixed,
            holds: Holds::Position,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(e: TubeError) -> &'static str {
        match e {
            TubeError::InvalidParameter { field, .. } | TubeError::NonFinite { field } => field,
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn every_bad_parameter_names_its_field() {
        let ok = TubeParams::paper_benchmark();
        assert!(ok.validate().is_ok());
        let cases: Vec<(TubeParams, &str)> = vec![
            (TubeParams { length: 0.0, ..ok }, "length"),
            (TubeParams { length: -1.0, ..ok }, "length"),
            (
                TubeParams {
                    length: f64::NAN,
                    ..ok
                },
                "length",
            ),
            (
                TubeParams {
                    inner_radius: -0.1,
                    ..ok
                },
                "inner_radius",
            ),
            (
                TubeParams {
                    inner_radius: 0.4,
                    ..ok
                },
                "inner_radius",
            ),
            (
                TubeParams {
                    inner_radius: 0.5,
                    ..ok
                },
                "inner_radius",
            ),
            (
                TubeParams {
                    inner_radius: f64::INFINITY,
                    ..ok
                },
                "inner_radius",
            ),
            (
                TubeParams {
                    outer_radius: 0.0,
                    inner_radius: 0.0,
                    ..ok
                },
                "outer_radius",
            ),
            (
                TubeParams {
                    stiffness: 0.0,
                    ..ok
                },
                "stiffness",
            ),
            (
                TubeParams {
                    stiffness: f64::NAN,
                    ..ok
                },
                "stiffness",
            ),
            (
                TubeParams {
                    twist_stiffness: -2.0,
                    ..ok
                },
                "twist_stiffness",
            ),
            (TubeParams { density: 0.0, ..ok }, "density"),
            (
                TubeParams {
                    damping: -0.1,
                    ..ok
                },
                "damping",
            ),
            (
                TubeParams {
                    damping: f64::NAN,
                    ..ok
                },
                "damping",
            ),
        ];
        for (p, field) in cases {
            assert_eq!(field_of(p.validate().unwrap_err()), field, "{p:?}");
        }
        assert!(
            TubeParams {
                inner_radius: 0.0,
                damping: 0.0,
                ..ok
            }
            .validate()
            .is_ok()
        );
    }

    #[test]
    fn newmark_outside_the_unconditionally_stable_region_is_rejected() {
        assert!(Newmark::average_acceleration(0.01).validate().is_ok());
        let ok = Newmark::average_acceleration(0.01);
        let cases = [
            (Newmark { dt: 0.0, ..ok }, "dt"),
            (Newmark { dt: -1e-3, ..ok }, "dt"),
            (
                Newmark {
                    dt: f64::INFINITY,
                    ..ok
                },
                "dt",
            ),
            (
                Newmark {
                    beta1: 0.4,
                    beta2: 0.5,
                    ..ok
                },
                "beta1",
            ),
            (
                Newmark {
                    beta1: 0.5,
                    beta2: 0.25,
                    ..ok
                },
                "beta2",
            ),
            (
                Newmark {
                    beta1: 0.6,
                    beta2: 0.55,
                    ..ok
                },
                "beta2",
            ),
            (
                Newmark {
                    beta2: f64::NAN,
                    ..ok
                },
                "beta2",
            ),
        ];
        for (n, field) in cases {
            assert_eq!(field_of(n.validate().unwrap_err()), field, "{n:?}");
        }
        assert!(
            Newmark {
                dt: 0.01,
                beta1: 0.6,
                beta2: 0.605
            }
            .validate()
            .is_ok()
        );
    }
}
