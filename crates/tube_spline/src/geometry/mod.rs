//! Rest shapes and the Rodrigues frame of a rotation vector (Eq. 9-10).
//!
//! A rest shape gives the axis `p_ref(s)` and the rest frames `B_ref(s)`
//! (local z the unit tangent) at every arc length `s`: straight, an arc or a
//! helix of constant curvature and torsion in closed form (module `helix`), or a
//! curve fitted through points ([`fit`]). Curved rest frames are
//! parallel-transport frames: they do not twist about the tangent.

pub mod fit;
mod helix;

use crate::error::{Result, TubeError, check_finite};
use crate::limits::{CURVATURE, STATE, check_magnitude};
pub use fit::{FittedCurve, MAX_REST_POINTS};
use nalgebra::{Matrix3, Rotation3, Vector3};
use std::sync::Arc;

/// The rest shape: axis `p_ref(s)` and rest frames `B_ref(s)` whose local z
/// axis is the rest tangent.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum RestShape {
    /// A straight tube: `p_ref(s) = origin + s B_ref e_z`, `B_ref = frame` constant.
    Straight {
        /// Position of `s = 0` \[m\].
        origin: Vector3<f64>,
        /// Rest frame; its third column is the rest tangent.
        frame: Rotation3<f64>,
    },
    /// Constant curvature and torsion: a circular arc (`torsion = 0`) or a
    /// helix. Starts at `origin` along `frame`'s z axis and bends toward its
    /// x axis; a helix winds about the fixed axis `frame · (0, κ, τ)/|(0, κ, τ)|`.
    Helix {
        /// Position of `s = 0` \[m\].
        origin: Vector3<f64>,
        /// Rest frame at `s = 0`.
        frame: Rotation3<f64>,
        /// Curvature `κ ≥ 0` \[1/m\] (radius of the arc `1/κ`).
        curvature: f64,
        /// Torsion `τ` \[1/m\] (right-handed for `τ > 0`).
        torsion: f64,
    },
    /// A curve fitted through points ([`FittedCurve`]); its arc length must be the tube's length.
    Curve(Arc<FittedCurve>),
}

impl RestShape {
    /// Straight from `origin` with the given frame.
    pub fn straight(origin: Vector3<f64>, frame: Rotation3<f64>) -> Self {
        Self::Straight { origin, frame }
    }

    /// The release scenario's rest shape: from the origin along +x, with the
    /// rest frame taking local (x, y, z) to global (y, z, x).
    pub fn along_x() -> Self {
        Self::straight(Vector3::zeros(), along_x_frame())
    }

    /// A circular arc of `radius` \[m\] from `origin`, starting along
    /// `frame`'s z axis and bending toward its x axis.
    pub fn arc(origin: Vector3<f64>, frame: Rotation3<f64>, radius: f64) -> Self {
        Self::Helix {
            origin,
            frame,
            curvature: 1.0 / radius,
            torsion: 0.0,
        }
    }

    /// A helix of `radius` \[m\] and `pitch` \[m\] (rise per turn, right-handed
    /// for a positive pitch): `κ = r/(r² + c²)`, `τ = c/(r² + c²)`, `c = pitch/2π`.
    pub fn helix(origin: Vector3<f64>, frame: Rotation3<f64>, radius: f64, pitch: f64) -> Self {
        let c = pitch / std::f64::consts::TAU;
        let d = radius * radius + c * c;
        Self::Helix {
            origin,
            frame,
            curvature: radius / d,
            torsion: c / d,
        }
    }

    /// A curve fitted through `points` \[m\] (see [`FittedCurve::through`]).
    pub fn fit(points: &[Vector3<f64>], normal: Option<Vector3<f64>>) -> Result<Self> {
        Ok(Self::Curve(Arc::new(FittedCurve::through(points, normal)?)))
    }

    /// Whether the rest shape is a straight line.
    pub fn is_straight(&self) -> bool {
        self.straight_frame().is_some()
    }

    /// The constant frame of a straight shape, `None` for a curved one.
    pub fn straight_frame(&self) -> Option<Rotation3<f64>> {
        match self {
            RestShape::Straight { frame, .. } => Some(*frame),
            RestShape::Helix {
                frame, curvature, ..
            } if *curvature == 0.0 => Some(*frame),
            _ => None,
        }
    }

    /// The arc length the shape fixes (a fitted curve), or `None` (any length).
    pub fn fixed_length(&self) -> Option<f64> {
        match self {
            RestShape::Curve(c) => Some(c.length()),
            _ => None,
        }
    }

    /// `p_ref(s)` \[m\].
    pub fn position(&self, s: f64) -> Vector3<f64> {
        match self {
            RestShape::Straight { origin, frame } => origin + frame.matrix().column(2) * s,
            RestShape::Helix {
                origin,
                frame,
                curvature,
                torsion,
            } => origin + frame * helix::local(*curvature, *torsion, s).0,
            RestShape::Curve(c) => c.position(s),
        }
    }

    /// Unit rest tangent `p_ref'(s)`.
    pub fn tangent(&self, s: f64) -> Vector3<f64> {
        match self {
            RestShape::Straight { frame, .. } => frame.matrix().column(2).into_owned(),
            RestShape::Curve(c) => c.tangent(s),
            RestShape::Helix { .. } => self.frame(s).matrix().column(2).into_owned(),
        }
    }

    /// `B_ref(s)`.
    pub fn frame(&self, s: f64) -> Rotation3<f64> {
        match self {
            RestShape::Straight { frame, .. } => *frame,
            RestShape::Helix {
                frame,
                curvature,
                torsion,
                ..
            } => frame * helix::local(*curvature, *torsion, s).1,
            RestShape::Curve(c) => c.frame(s),
        }
    }

    /// Check the shape for a tube of `length` \[m\].
    pub fn validate(&self, length: f64) -> Result<()> {
        let frame = match self {
            RestShape::Straight { origin, frame } => {
                check_magnitude("rest.origin", origin.as_slice(), STATE)?;
                frame
            }
            RestShape::Helix {
                origin,
                frame,
                curvature,
                torsion,
            } => {
                check_magnitude("rest.origin", origin.as_slice(), STATE)?;
                // Beyond a turn per nanometre the frames lose their digits.
                check_magnitude("rest.torsion", &[*torsion], CURVATURE)?;
                if *curvature > CURVATURE {
                    check_magnitude("rest.curvature", &[*curvature], CURVATURE)?;
                }
                if !(curvature.is_finite() && *curvature >= 0.0) {
                    return Err(TubeError::InvalidParameter {
                        field: "rest.curvature",
                        value: *curvature,
                        reason: "must be finite and >= 0 (the arc bends toward the frame's x axis)",
                    });
                }
                frame
            }
            RestShape::Curve(c) => {
                if (c.length() - length).abs() > 1e-9 * length {
                    return Err(TubeError::InvalidParameter {
                        field: "rest",
                        value: c.length(),
                        reason: "the fitted curve's arc length must equal the tube's length",
                    });
                }
                return Ok(());
            }
        };
        check_finite("rest.frame", frame.matrix().as_slice())?;
        let m = frame.matrix();
        if (m * m.transpose() - Matrix3::identity()).abs().max() > 1e-9 || m.determinant() < 0.0 {
            return Err(TubeError::InvalidParameter {
                field: "rest.frame",
                value: m.determinant(),
                reason: "must be a proper rotation (orthonormal, det = +1)",
            });
        }
        Ok(())
    }
}

/// A unit normal to the unit vector `t`: the coordinate axis least aligned
/// with it, made normal (global y for a tangent along x, matching
/// [`RestShape::along_x`]).
pub fn default_normal(t: Vector3<f64>) -> Vector3<f64> {
    let a = t.abs();
    let e = if a.x <= a.y && a.x <= a.z {
        Vector3::x()
    } else if a.y <= a.z {
        Vector3::y()
    } else {
        Vector3::z()
    };
    (e - t * e.dot(&t)).normalize()
}

/// The frame with z axis the unit tangent `t` and x axis `normal` made
/// normal to it (`None`, or a normal parallel to `t`: [`default_normal`]).
pub fn frame_from_tangent(t: Vector3<f64>, normal: Option<Vector3<f64>>) -> Rotation3<f64> {
    let x = normal
        .map(|n| n - t * n.dot(&t))
        .filter(|n| n.norm() > 1e-9)
        .map_or_else(|| default_normal(t), |n| n.normalize());
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, t.cross(&x), t]))
}

/// One double-reflection step of parallel transport (Wang, Jüttler, Zheng
/// and Liu 2008): the normal `r` at `(p0, t0)` carried to `(p1, t1)`
/// (unit tangents), fourth-order accurate in the spacing.
pub fn double_reflection(
    r: Vector3<f64>,
    p0: Vector3<f64>,
    t0: Vector3<f64>,
    p1: Vector3<f64>,
    t1: Vector3<f64>,
) -> Vector3<f64> {
    let v1 = p1 - p0;
    let c1 = v1.dot(&v1);
    if c1 == 0.0 {
        return r;
    }
    let rl = r - v1 * (2.0 / c1 * v1.dot(&r));
    let tl = t0 - v1 * (2.0 / c1 * v1.dot(&t0));
    let v2 = t1 - tl;
    let c2 = v2.dot(&v2);
    if c2 > 0.0 {
        rl - v2 * (2.0 / c2 * v2.dot(&rl))
    } else {
        rl
    }
}

/// Local (x, y, z) → global (y, z, x): the tangent along +x.
pub fn along_x_frame() -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, 0.0, 1.0, //
        1.0, 0.0, 0.0, //
        0.0, 1.0, 0.0,
    ))
}

/// The smallest rotation taking the direction of `from` to that of `to`
/// (the identity where either is zero or not finite, or they are opposite).
///
/// Rodrigues' formula in `k = a × b` and `c = a · b` of the unit
/// directions, `R = c I + [k]× + k kᵀ/(1 + c)`, with no trigonometry:
/// nearly parallel directions give a rotation near the identity. (nalgebra's
/// `rotation_between` takes the angle as `acos(a · b)`, which is NaN where
/// rounding puts the dot product of two nearly parallel unit vectors above
/// 1: for 42 % of pairs 1e-15 apart in a scratch run. A resting rod's
/// tangent moves that little between steps.)
pub fn smallest_turn(from: &Vector3<f64>, to: &Vector3<f64>) -> Rotation3<f64> {
    let (lf, lt) = (from.norm(), to.norm());
    if !(lf.is_finite() && lt.is_finite() && lf > 0.0 && lt > 0.0) {
        return Rotation3::identity();
    }
    let (a, b) = (from / lf, to / lt);
    let (k, c) = (a.cross(&b), a.dot(&b));
    if c <= -1.0 + 1e-12 {
        return Rotation3::identity();
    }
    Rotation3::from_matrix_unchecked(
        Matrix3::identity() * c + k.cross_matrix() + k * k.transpose() / (1.0 + c),
    )
}

/// The rotation vector `Θ` (axis times angle in `[0, π]`, \[rad\]) of `r`:
/// the inverse of [`rodrigues`]. Finite for every rotation matrix.
///
/// Through the unit quaternion `(w, v)` (Shepperd's method) and
/// `ω = 2 atan2(|v|, w)`, never `acos`: nalgebra's `scaled_axis` takes the
/// angle from `acos((tr R - 1)/2)`, which is NaN where rounding puts the
/// trace of a rotation near the identity above 3 (a rod at rest in many
/// rest orientations).
pub fn rotation_vector(r: &Rotation3<f64>) -> Vector3<f64> {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(r);
    let (w, v) = (q.w, q.imag());
    // q and -q are the same rotation: take the one with w ≥ 0 (angle ≤ π).
    let (w, v) = if w < 0.0 { (-w, -v) } else { (w, v) };
    let n = v.norm();
    if n.is_nan() || n <= 0.0 {
        return Vector3::zeros();
    }
    v * (2.0 * n.atan2(w) / n)
}

/// Rodrigues: `R(Θ) = cos ω I + sin ω [u]× + (1 - cos ω) u uᵀ`, `ω = |Θ|`, `u = Θ/ω`.
pub fn rodrigues(theta: Vector3<f64>) -> Rotation3<f64> {
    let w = theta.norm();
    if w == 0.0 {
        return Rotation3::identity();
    }
    let u = theta / w;
    let (s, c) = w.sin_cos();
    let ux = Matrix3::new(0.0, -u.z, u.y, u.z, 0.0, -u.x, -u.y, u.x, 0.0);
    Rotation3::from_matrix_unchecked(
        Matrix3::identity() * c + ux * s + u * u.transpose() * (1.0 - c),
    )
}

/// Position and frame of one cross-section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameSample {
    /// Arc length of the rest shape \[m\].
    pub s: f64,
    /// Axis position `p(s)` \[m\].
    pub position: Vector3<f64>,
    /// Frame `B(s) = R(Θ(s)) B_ref(s)`; its third column is the section normal.
    pub frame: Rotation3<f64>,
}

impl Default for FrameSample {
    fn default() -> Self {
        Self {
            s: 0.0,
            position: Vector3::zeros(),
            frame: Rotation3::identity(),
        }
    }
}

/// The frame with third column `d` whose first column is `r` turned by `φ` about `d`.
pub(crate) fn frame_with_twist(d: Vector3<f64>, r: Vector3<f64>, phi: f64) -> Rotation3<f64> {
    let b = d.cross(&r);
    let (s, c) = phi.sin_cos();
    let x = r * c + b * s;
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, d.cross(&x), d]))
}

/// `r` turned by the smallest rotation taking the unit `d0` to the unit `d1`,
/// then made normal to `d1`.
pub(crate) fn carry(r: Vector3<f64>, d0: Vector3<f64>, d1: Vector3<f64>) -> Vector3<f64> {
    let k = d0.cross(&d1);
    let c = d0.dot(&d1);
    let r = if c > -1.0 + 1e-12 {
        r * c + k.cross(&r) + k * (k.dot(&r) / (1.0 + c))
    } else {
        r
    };
    (r - d1 * d1.dot(&r)).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_smallest_turn_between_nearly_parallel_directions_is_finite() {
        // Pairs 1e-15 apart for which nalgebra's `rotation_between` gave a
        // NaN matrix (a scratch search; the rod's base frame became NaN
        // through one of them), and generic, zero and opposite ones.
        let pairs = [
            (
                [
                    -0.9999999999999991,
                    4.499589654796086e-8,
                    -4.669250279865165e-15,
                ],
                [
                    -0.9999999999999991,
                    4.499589695234977e-8,
                    -4.406055646959347e-15,
                ],
            ),
            (
                [
                    -0.9999999999999996,
                    3.4129854472729003e-8,
                    -2.087435629485496e-15,
                ],
                [
                    -0.9999999999999994,
                    3.412985402831345e-8,
                    -1.7883754945278633e-15,
                ],
            ),
            ([0.3, -0.2, 0.9], [-0.5, 0.7, 0.1]),
        ];
        for (a, b) in pairs {
            let (a, b) = (Vector3::from(a), Vector3::from(b));
            let r = smallest_turn(&a, &b);
            let m = r.matrix();
            assert!(m.iter().all(|v| v.is_finite()), "{a:?} → {b:?}");
            assert!((m * m.transpose() - Matrix3::identity()).amax() < 1e-15);
            assert!((r * a.normalize() - b.normalize()).norm() < 1e-15);
            // The smallest: its axis (the skew part, `sin θ` times the
            // axis; nalgebra's `scaled_axis` is NaN here too) is normal to both.
            let axis = Vector3::new(
                m[(2, 1)] - m[(1, 2)],
                m[(0, 2)] - m[(2, 0)],
                m[(1, 0)] - m[(0, 1)],
            );
            assert!(axis.dot(&a).abs() + axis.dot(&b).abs() < 1e-14, "{axis:?}");
        }
        let x = Vector3::x();
        assert_eq!(smallest_turn(&x, &-x), Rotation3::identity());
        assert_eq!(smallest_turn(&Vector3::zeros(), &x), Rotation3::identity());
        assert_eq!(
            smallest_turn(&x, &Vector3::repeat(f64::NAN)),
            Rotation3::identity()
        );
    }

    #[test]
    fn the_rotation_vector_inverts_rodrigues_and_is_finite_near_the_identity() {
        let mut rng = crate::testing::SplitMix64::new(25);
        for _ in 0..2000 {
            let dir = Vector3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            );
            let angle = rng.uniform(0.0, 3.1);
            let theta = dir.normalize() * angle;
            let back = rotation_vector(&rodrigues(theta));
            assert!((back - theta).norm() < 1e-12, "{theta:?} -> {back:?}");
            // A frame times the inverse of a rounded copy of itself: the
            // identity up to rounding, whose trace may exceed 3.
            let f = rodrigues(theta);
            let g = Rotation3::from_matrix_unchecked(f.matrix().map(|x| x * (1.0 + 1e-16)));
            let rel = g * f.inverse();
            let v = rotation_vector(&rel);
            assert!(v.iter().all(|x| x.is_finite()) && v.norm() < 1e-14, "{v:?}");
        }
        assert_eq!(rotation_vector(&Rotation3::identity()), Vector3::zeros());
        let half = rotation_vector(&rodrigues(Vector3::new(0.0, std::f64::consts::PI, 0.0)));
        assert!((half.norm() - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn rodrigues_matches_the_exponential_map() {
        for theta in [
            Vector3::new(0.3, -0.2, 0.9),
            Vector3::new(0.0, 0.0, std::f64::consts::PI),
            Vector3::new(1e-9, 0.0, 0.0),
            Vector3::new(4.0, 5.0, -6.0),
        ] {
            let r = rodrigues(theta);
            let e = Rotation3::from_scaled_axis(theta);
            assert!((r.matrix() - e.matrix()).abs().max() < 1e-14);
            // R Θ = Θ (the axis is fixed) and R is orthonormal.
            assert!((r * theta - theta).norm() < 1e-13);
            assert!(
                (r.matrix() * r.matrix().transpose() - Matrix3::identity())
                    .abs()
                    .max()
                    < 1e-14
            );
        }
        assert_eq!(rodrigues(Vector3::zeros()), Rotation3::identity());
    }

    #[test]
    fn along_x_frame_is_a_rotation_with_tangent_x() {
        let r = RestShape::along_x();
        assert!((r.tangent(0.0) - Vector3::x()).norm() == 0.0);
        let m = r.frame(0.0).into_inner();
        assert!((m.determinant() - 1.0).abs() < 1e-15);
        assert!((r.position(2.5) - Vector3::new(2.5, 0.0, 0.0)).norm() == 0.0);
    }
}
