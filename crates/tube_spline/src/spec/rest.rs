//! A rest shape as a description writes it ([`RestSpec`]), and its
//! conversion both ways: how tube files and a saved [`super::TubeSpec`]
//! spell a [`RestShape`].

use crate::geometry::RestShape;
use crate::{Result, TubeError};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// A 3-vector in a description.
pub type V3 = (f64, f64, f64);

/// The rest shape, in the tube's frame \[m\].
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum RestSpec {
    /// A straight line.
    Straight {
        /// Where `s = 0` is \[m\].
        origin: V3,
        /// The direction at `s = 0`.
        tangent: V3,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        /// The rest frame's x axis at `s = 0` (default: any normal).
        normal: Option<V3>,
    },
    /// A circular arc of `radius` \[m\].
    Arc {
        /// Where `s = 0` is \[m\].
        origin: V3,
        /// The direction at `s = 0`.
        tangent: V3,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        /// The rest frame's x axis at `s = 0` (default: any normal).
        normal: Option<V3>,
        /// Radius \[m\].
        radius: f64,
    },
    /// A helix of `radius` and `pitch` (rise per turn) \[m\].
    Helix {
        /// Where `s = 0` is \[m\].
        origin: V3,
        /// The direction at `s = 0`.
        tangent: V3,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        /// The rest frame's x axis at `s = 0` (default: any normal).
        normal: Option<V3>,
        /// Radius \[m\].
        radius: f64,
        /// Rise per turn \[m\].
        pitch: f64,
    },
    /// A curve fitted through `points` \[m\] (it fixes the length).
    Points {
        /// The points, in order \[m\].
        points: Vec<V3>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        /// The rest frame's x axis at `s = 0` (default: any normal).
        normal: Option<V3>,
    },
    /// A straight line with its frame given exactly, columns `(x, y, z)`,
    /// `z` the tangent: what a saved spec writes, so that it reads back bit
    /// for bit.
    Framed {
        /// Where `s = 0` is \[m\].
        origin: V3,
        /// The rest frame, by columns (orthonormal, right-handed).
        frame: (V3, V3, V3),
    },
    /// An arc or a helix by its frame at `s = 0` (as `Framed`), curvature
    /// and torsion: what a saved spec writes.
    FramedHelix {
        /// Where `s = 0` is \[m\].
        origin: V3,
        /// The rest frame at `s = 0`, by columns.
        frame: (V3, V3, V3),
        /// Curvature `κ ≥ 0` \[1/m\].
        curvature: f64,
        /// Torsion `τ` \[1/m\].
        torsion: f64,
    },
}

impl Default for RestSpec {
    /// Straight from the origin along +x.
    fn default() -> Self {
        RestSpec::Straight {
            origin: (0.0, 0.0, 0.0),
            tangent: (1.0, 0.0, 0.0),
            normal: None,
        }
    }
}

/// Which key of a [`RestSpec`] a conversion error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RestKey {
    /// `origin`.
    Origin,
    /// `tangent`.
    Tangent,
    /// `normal`.
    Normal,
    /// `radius`.
    Radius,
    /// `pitch`.
    Pitch,
    /// `points` (a whole list).
    Points,
    /// The point at this index.
    Point(usize),
    /// `frame`.
    Frame,
    /// `curvature` or `torsion`.
    Curvature,
}

impl RestKey {
    /// The key's name as written.
    pub fn name(self) -> &'static str {
        match self {
            RestKey::Origin => "origin",
            RestKey::Tangent => "tangent",
            RestKey::Normal => "normal",
            RestKey::Radius => "radius",
            RestKey::Pitch => "pitch",
            RestKey::Points | RestKey::Point(_) => "points",
            RestKey::Frame => "frame",
            RestKey::Curvature => "curvature",
        }
    }
}

/// Why a [`RestSpec`] is not a rest shape: the key and the message.
#[derive(Clone, Debug, PartialEq)]
pub struct RestError {
    /// The key at fault.
    pub key: RestKey,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for RestError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.key {
            RestKey::Point(j) => write!(f, "rest.points[{j}]: {}", self.message),
            k => write!(f, "rest.{}: {}", k.name(), self.message),
        }
    }
}

fn err(key: RestKey, message: impl Into<String>) -> RestError {
    RestError {
        key,
        message: message.into(),
    }
}

fn v(t: V3) -> Vector3<f64> {
    Vector3::new(t.0, t.1, t.2)
}

fn t3(v: Vector3<f64>) -> V3 {
    (v.x, v.y, v.z)
}

fn finite(t: V3) -> bool {
    t.0.is_finite() && t.1.is_finite() && t.2.is_finite()
}

/// `t / |t|` without overflow or underflow (scaled by its largest
/// component first), or `None` for a zero or non-finite vector.
fn unit(t: V3) -> Option<Vector3<f64>> {
    let t = v(t);
    let big = t.amax();
    if !(big.is_finite() && big > 0.0) {
        return None;
    }
    let t = t / big;
    Some(t / t.norm())
}

/// The rest frame from a tangent and an optional normal (its x axis).
fn frame(tangent: V3, normal: Option<V3>) -> std::result::Result<Rotation3<f64>, RestError> {
    let t = unit(tangent).ok_or_else(|| err(RestKey::Tangent, "must be finite and non-zero"))?;
    let normal = match normal {
        None => None,
        Some(n) => {
            if !finite(n) {
                return Err(err(RestKey::Normal, "must be finite"));
            }
            let n = unit(n).ok_or_else(|| err(RestKey::Normal, "must be non-zero"))?;
            if (n - t * n.dot(&t)).norm() < 1e-9 {
                return Err(err(RestKey::Normal, "must not be parallel to the tangent"));
            }
            Some(n)
        }
    };
    Ok(crate::geometry::frame_from_tangent(t, normal))
}

fn origin(o: V3) -> std::result::Result<Vector3<f64>, RestError> {
    if finite(o) {
        Ok(v(o))
    } else {
        Err(err(RestKey::Origin, "must be finite"))
    }
}

fn positive(r: f64) -> std::result::Result<(), RestError> {
    if r.is_finite() && r > 0.0 {
        Ok(())
    } else {
        Err(err(RestKey::Radius, format!("{r:?}: must be > 0")))
    }
}

/// A frame given by its columns, exactly, if it is a proper rotation.
fn framed(&(x, y, z): &(V3, V3, V3)) -> std::result::Result<Rotation3<f64>, RestError> {
    let m = Matrix3::from_columns(&[v(x), v(y), v(z)]);
    let off = (m.transpose() * m - Matrix3::identity()).amax();
    if off <= 1e-12 && m.determinant() > 0.0 {
        Ok(Rotation3::from_matrix_unchecked(m))
    } else {
        Err(err(
            RestKey::Frame,
            "must be orthonormal and right-handed (columns x, y, z)",
        ))
    }
}

impl RestSpec {
    /// The rest shape this describes, or the key at fault.
    pub fn shape(&self) -> std::result::Result<RestShape, RestError> {
        Ok(match self {
            RestSpec::Straight {
                origin: o,
                tangent,
                normal,
            } => RestShape::straight(origin(*o)?, frame(*tangent, *normal)?),
            RestSpec::Arc {
                origin: o,
                tangent,
                normal,
                radius,
            } => {
                positive(*radius)?;
                if !(1.0 / radius).is_finite() {
                    return Err(err(
                        RestKey::Radius,
                        format!("{radius:?}: its curvature 1/r overflows"),
                    ));
                }
                RestShape::arc(origin(*o)?, frame(*tangent, *normal)?, *radius)
            }
            RestSpec::Helix {
                origin: o,
                tangent,
                normal,
                radius,
                pitch,
            } => {
                positive(*radius)?;
                if !pitch.is_finite() {
                    return Err(err(RestKey::Pitch, "must be finite"));
                }
                let shape =
                    RestShape::helix(origin(*o)?, frame(*tangent, *normal)?, *radius, *pitch);
                if let RestShape::Helix {
                    curvature, torsion, ..
                } = shape
                    && !(curvature.is_finite() && torsion.is_finite())
                {
                    // r² + c² underflowed (both tiny) or overflowed.
                    return Err(err(
                        RestKey::Radius,
                        format!(
                            "{radius:?} with pitch {pitch:?}: the curvature and torsion \
                             r/(r² + c²), c/(r² + c²) are not finite"
                        ),
                    ));
                }
                shape
            }
            RestSpec::Points { points, normal } => {
                if let Some(j) = points.iter().position(|p| !finite(*p)) {
                    return Err(err(RestKey::Point(j), format!("point {j} must be finite")));
                }
                let pts: Vec<_> = points.iter().map(|p| v(*p)).collect();
                RestShape::fit(&pts, normal.map(v)).map_err(|e| {
                    let key = match &e {
                        TubeError::InvalidParameter { field, .. }
                        | TubeError::NonFinite { field }
                        | TubeError::OutOfRange { field, .. }
                            if field.contains("normal") =>
                        {
                            RestKey::Normal
                        }
                        _ => RestKey::Points,
                    };
                    err(key, e.to_string())
                })?
            }
            RestSpec::Framed { origin: o, frame } => {
                RestShape::straight(origin(*o)?, framed(frame)?)
            }
            RestSpec::FramedHelix {
                origin: o,
                frame,
                curvature,
                torsion,
            } => {
                let frame = framed(frame)?;
                if !(curvature.is_finite() && *curvature >= 0.0 && torsion.is_finite()) {
                    return Err(err(
                        RestKey::Curvature,
                        "curvature must be finite and >= 0, torsion finite",
                    ));
                }
                RestShape::Helix {
                    origin: origin(*o)?,
                    frame,
                    curvature: *curvature,
                    torsion: *torsion,
                }
            }
        })
    }
}

impl From<&RestShape> for RestSpec {
    /// The exact spelling: frames by their columns, a fitted curve by the
    /// points it was fitted through.
    fn from(shape: &RestShape) -> Self {
        let columns = |f: &Rotation3<f64>| {
            let m = f.matrix();
            (
                t3(m.column(0).into()),
                t3(m.column(1).into()),
                t3(m.column(2).into()),
            )
        };
        match shape {
            RestShape::Straight { origin, frame } => RestSpec::Framed {
                origin: t3(*origin),
                frame: columns(frame),
            },
            RestShape::Helix {
                origin,
                frame,
                curvature,
                torsion,
            } => RestSpec::FramedHelix {
                origin: t3(*origin),
                frame: columns(frame),
                curvature: *curvature,
                torsion: *torsion,
            },
            RestShape::Curve(c) => {
                let (points, normal) = c.source();
                RestSpec::Points {
                    points: points.iter().map(|p| t3(*p)).collect(),
                    normal: normal.map(t3),
                }
            }
        }
    }
}

/// `serde(with)` for a [`RestShape`] field, through [`RestSpec`].
pub mod serde_rest {
    use super::*;

    /// Write the exact spelling.
    pub fn serialize<S: serde::Serializer>(
        shape: &RestShape,
        s: S,
    ) -> std::result::Result<S::Ok, S::Error> {
        RestSpec::from(shape).serialize(s)
    }

    /// Read any spelling.
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(
        d: D,
    ) -> std::result::Result<RestShape, D::Error> {
        RestSpec::deserialize(d)?
            .shape()
            .map_err(serde::de::Error::custom)
    }
}

/// The default rest shape of a description: [`RestShape::along_x`].
pub fn along_x() -> RestShape {
    RestShape::along_x()
}

/// Check that a shape converts (for callers that hold a `Result`).
pub fn to_shape(spec: &RestSpec) -> Result<RestShape> {
    spec.shape().map_err(|e| TubeError::InvalidParameter {
        field: match e.key {
            RestKey::Origin => "rest.origin",
            RestKey::Tangent => "rest.tangent",
            RestKey::Normal => "rest.normal",
            RestKey::Radius => "rest.radius",
            RestKey::Pitch => "rest.pitch",
            RestKey::Points | RestKey::Point(_) => "rest.points",
            RestKey::Frame => "rest.frame",
            RestKey::Curvature => "rest.curvature",
        },
        value: 0.0,
        reason: "is not a valid rest shape (see the message of RestSpec::shape)",
    })
}
