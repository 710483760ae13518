//! Curves of constant curvature `κ` and torsion `τ` in closed form: the
//! circular arc (`τ = 0`) and the helix.
//!
//! In the local basis of the start frame (x the principal normal, y the
//! binormal, z the tangent) the Frenet frame turns with the constant body
//! angular velocity (the Darboux vector) `Ω = (0, κ, τ)`, so
//! `F(s) = exp(s [Ω]×)` and the axis is `∫ F(u) e_z du`, a rotation about the
//! fixed axis `Ω/|Ω|` integrated in closed form. The rest frames are the
//! parallel-transport (twist-free) frames: the Frenet frame turned back about
//! the tangent by `τ s`.

use nalgebra::{Rotation3, Unit, Vector3};

/// `(position, frame)` at arc length `s` in the start frame's coordinates.
pub(super) fn local(curvature: f64, torsion: f64, s: f64) -> (Vector3<f64>, Rotation3<f64>) {
    let omega = Vector3::new(0.0, curvature, torsion);
    let w = omega.norm();
    if w == 0.0 {
        return (Vector3::new(0.0, 0.0, s), Rotation3::identity());
    }
    let axis = omega / w;
    let ez = Vector3::z();
    let along = axis * axis.dot(&ez);
    let perp = ez - along;
    // ∫₀ˢ R(u w) v du for v = along + perp, R the rotation about `axis`.
    let half = 0.5 * w * s;
    let position = along * s
        + perp * ((w * s).sin() / w)
        + axis.cross(&perp) * (2.0 * half.sin() * half.sin() / w);
    let frenet = Rotation3::from_axis_angle(&Unit::new_unchecked(axis), w * s);
    let untwist = Rotation3::from_axis_angle(&Vector3::z_axis(), -torsion * s);
    (position, frenet * untwist)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integrate the parallel-transport equations `p' = t`, `B' = [κ_vec]× B`
    /// with `κ_vec = t × t'` by RK4, independently of the closed form.
    fn integrate(
        curvature: f64,
        torsion: f64,
        s_end: f64,
        n: usize,
    ) -> (Vector3<f64>, [Vector3<f64>; 3]) {
        // State: position and the three frame columns; the Frenet data of the
        // curve give its angular velocity in the frame's own basis: with the
        // frame's normal at angle φ from x, κ_vec = κ (−sin φ, cos φ, 0)… in
        // world terms ω = κ b, b the binormal, which rotates about t at rate
        // τ relative to this twist-free frame: φ' = τ.
        type S = (Vector3<f64>, [Vector3<f64>; 3], f64);
        let f = |st: &S| -> S {
            let (_, c, phi) = st;
            let (sn, cs) = phi.sin_cos();
            // Binormal in the frame: b = -sin φ x + cos φ y (normal n = cos φ x + sin φ y).
            let b = c[0] * -sn + c[1] * cs;
            let omega = b * curvature;
            (
                c[2],
                [omega.cross(&c[0]), omega.cross(&c[1]), omega.cross(&c[2])],
                torsion,
            )
        };
        let mut st: S = (
            Vector3::zeros(),
            [Vector3::x(), Vector3::y(), Vector3::z()],
            0.0,
        );
        let h = s_end / n as f64;
        let add = |a: &S, k: &S, t: f64| -> S {
            (
                a.0 + k.0 * t,
                [
                    a.1[0] + k.1[0] * t,
                    a.1[1] + k.1[1] * t,
                    a.1[2] + k.1[2] * t,
                ],
                a.2 + k.2 * t,
            )
        };
        for _ in 0..n {
            let k1 = f(&st);
            let k2 = f(&add(&st, &k1, h / 2.0));
            let k3 = f(&add(&st, &k2, h / 2.0));
            let k4 = f(&add(&st, &k3, h));
            st.0 += (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) * (h / 6.0);
            for i in 0..3 {
                st.1[i] += (k1.1[i] + k2.1[i] * 2.0 + k3.1[i] * 2.0 + k4.1[i]) * (h / 6.0);
            }
            st.2 += h * torsion;
        }
        (st.0, st.1)
    }

    #[test]
    fn closed_form_matches_integrated_parallel_transport() {
        for (k, t, s) in [
            (2.0, 0.0, 1.3),
            (1.5, 0.7, 2.0),
            (0.3, -2.0, 3.0),
            (0.0, 0.0, 1.0),
        ] {
            let (p, f) = local(k, t, s);
            let (pi, ci) = integrate(k, t, s, 4000);
            assert!((p - pi).norm() < 1e-10, "position {p} vs {pi}");
            for i in 0..3 {
                assert!((f.matrix().column(i) - ci[i]).norm() < 1e-10, "column {i}");
            }
        }
    }

    #[test]
    fn arc_has_the_radius_and_the_chord() {
        // A quarter circle of radius R: ends at (R, 0, R) in the start frame.
        let r = 0.4;
        let (p, f) = local(1.0 / r, 0.0, std::f64::consts::FRAC_PI_2 * r);
        assert!((p - Vector3::new(r, 0.0, r)).norm() < 1e-15);
        assert!((f * Vector3::z() - Vector3::x()).norm() < 1e-15);
    }
}
