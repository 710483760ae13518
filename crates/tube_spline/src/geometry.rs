//! Rest shapes and the Rodrigues frame of a rotation vector (Eq. 9-10).

use nalgebra::{Matrix3, Rotation3, Vector3};

/// The rest shape: axis `p_ref(s)` and rest frames `B_ref(s)` whose local z
/// axis is the rest tangent.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum RestShape {
    /// A straight tube: `p_ref(s) = origin + s B_ref e_z`, `B_ref = frame` constant.
    Straight {
        /// Position of `s = 0` \[m\].
        origin: Vector3<f64>,
        /// Rest frame; its third column is the rest tangent.
        frame: Rotation3<f64>,
    },
}

impl RestShape {
    /// Straight from `origin` with the given frame.
    pub fn straight(origin: Vector3<f64>, frame: Rotation3<f64>) -> Self {
        Self::Straight { origin, frame }
    }

    /// The release scenario's rest shape: from the origin along +x, with the
    /// rest frame taking local (x, y, z) to global (y, z, x).
    pub fn along_x() -> Self {
        let frame = Rotation3::from_matrix_unchecked(Matrix3::new(
            0.0, 0.0, 1.0, //
            1.0, 0.0, 0.0, //
            0.0, 1.0, 0.0,
        ));
        Self::straight(Vector3::zeros(), frame)
    }

    /// `p_ref(s)` \[m\].
    pub fn position(&self, s: f64) -> Vector3<f64> {
        match self {
            RestShape::Straight { origin, frame } => origin + frame.matrix().column(2) * s,
        }
    }

    /// Unit rest tangent `p_ref'(s)`.
    pub fn tangent(&self, _s: f64) -> Vector3<f64> {
        match self {
            RestShape::Straight { frame, .. } => frame.matrix().column(2).into_owned(),
        }
    }

    /// `B_ref(s)`.
    pub fn frame(&self, _s: f64) -> Rotation3<f64> {
        match self {
            RestShape::Straight { frame, .. } => *frame,
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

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
