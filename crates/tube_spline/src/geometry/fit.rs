//! A rest shape fitted through points (a polyline or a sampled curve).
//!
//! 1. A C² cubic spline through the points in the chord-length parameter,
//!    with not-a-knot ends (no artificial straightening at the ends, exact for
//!    cubics; two points give the segment, three a parabola).
//! 2. Re-parametrised by arc length: each span is cut into [`SUBDIVISIONS`]
//!    pieces whose lengths are integrated by 10-point Gauss-Legendre; at every
//!    cut (a *knot*) the position, unit tangent and curvature vector
//!    `d²p/ds²` are stored.
//! 3. Between knots the curve is the quintic Hermite spline of those knot
//!    data, in the arc length: C² like the tube's own splines, and within
//!    `O(Δs⁶)` of the cubic fit.
//! 4. Rest frames by parallel transport (rotation-minimising, the double
//!    reflection method of Wang, Jüttler, Zheng and Liu 2008) from knot to
//!    knot; between knots the left knot's frame is turned by the smallest
//!    rotation onto the tangent.

use crate::basis;
use crate::error::{Result, TubeError};
use crate::quadrature::gauss_legendre;
use nalgebra::{Rotation3, Vector3};

/// Cuts per span of the fitted cubic.
pub const SUBDIVISIONS: usize = 8;

/// Most points a fitted rest shape takes (a hostile input cannot exhaust memory).
pub const MAX_REST_POINTS: usize = 1 << 16;

/// The fitted curve (see the module docs). Build with [`FittedCurve::through`].
#[derive(Clone, Debug, PartialEq)]
pub struct FittedCurve {
    s: Vec<f64>,
    p: Vec<Vector3<f64>>,
    d1: Vec<Vector3<f64>>,
    d2: Vec<Vector3<f64>>,
    frames: Vec<Rotation3<f64>>,
    /// The points and normal it was fitted through (a description writes
    /// these; fitting again gives this curve bit for bit).
    points: Vec<Vector3<f64>>,
    normal: Option<Vector3<f64>>,
}

impl FittedCurve {
    /// Fit through `points` \[m\] (at least two, consecutive points distinct,
    /// at most [`MAX_REST_POINTS`]). `normal` picks the first rest frame's x
    /// axis (projected normal to the first tangent); `None` takes the
    /// coordinate axis least aligned with that tangent.
    pub fn through(points: &[Vector3<f64>], normal: Option<Vector3<f64>>) -> Result<Self> {
        if points.len() < 2 || points.len() > MAX_REST_POINTS {
            return Err(TubeError::InvalidParameter {
                field: "rest.points",
                value: points.len() as f64,
                reason: "a fitted rest shape needs 2..=65536 points",
            });
        }
        for p in points {
            crate::error::check_finite("rest.points", p.as_slice())?;
        }
        if let Some(n) = normal {
            crate::error::check_finite("rest.normal", n.as_slice())?;
        }
        let mut u = vec![0.0];
        for w in points.windows(2) {
            let d = (w[1] - w[0]).norm();
            if d <= 1e-12 * (1.0 + w[0].norm()) {
                return Err(TubeError::InvalidParameter {
                    field: "rest.points",
                    value: d,
                    reason: "consecutive points must be distinct",
                });
            }
            u.push(u.last().unwrap() + d);
        }
        let spline = Cubic::not_a_knot(&u, points);
        let gl = gauss_legendre(10);
        let (mut s, mut p, mut d1, mut d2) = (vec![0.0], vec![], vec![], vec![]);
        let knot =
            |i: usize, t: f64, p: &mut Vec<_>, d1: &mut Vec<_>, d2: &mut Vec<Vector3<f64>>| {
                let (c, c1, c2) = spline.eval(i, t);
                let speed = c1.norm();
                let tangent = c1 / speed;
                p.push(c);
                d1.push(tangent);
                d2.push((c2 - tangent * c2.dot(&tangent)) / (speed * speed));
            };
        knot(0, 0.0, &mut p, &mut d1, &mut d2);
        for i in 0..points.len() - 1 {
            let hs = (u[i + 1] - u[i]) / SUBDIVISIONS as f64;
            for j in 0..SUBDIVISIONS {
                let t0 = j as f64 * hs;
                let len: f64 = gl
                    .iter()
                    .map(|&(x, w)| w * hs * spline.eval(i, t0 + x * hs).1.norm())
                    .sum();
                s.push(s.last().unwrap() + len);
                knot(i, t0 + hs, &mut p, &mut d1, &mut d2);
            }
        }
        let frames = transport(&p, &d1, normal);
        if frames
            .iter()
            .any(|f| !f.matrix().iter().all(|v| v.is_finite()))
        {
            return Err(TubeError::NonFinite {
                field: "rest.points",
            });
        }
        Ok(Self {
            s,
            p,
            d1,
            d2,
            frames,
            points: points.to_vec(),
            normal,
        })
    }

    /// The points and normal this curve was fitted through.
    pub fn source(&self) -> (&[Vector3<f64>], Option<Vector3<f64>>) {
        (&self.points, self.normal)
    }

    /// Arc length of the fitted curve \[m\].
    pub fn length(&self) -> f64 {
        *self.s.last().unwrap()
    }

    fn locate(&self, s: f64) -> (usize, f64, f64) {
        let s = s.clamp(0.0, self.length());
        let k = match self.s.binary_search_by(|v| v.total_cmp(&s)) {
            Ok(k) => k.min(self.s.len() - 2),
            Err(k) => k.saturating_sub(1).min(self.s.len() - 2),
        };
        let ds = self.s[k + 1] - self.s[k];
        (k, ((s - self.s[k]) / ds).clamp(0.0, 1.0), ds)
    }

    fn hermite(&self, k: usize, ds: f64, w: [f64; 6], scale: f64) -> Vector3<f64> {
        let q = [
            self.p[k],
            self.d1[k] * ds,
            self.d2[k] * (ds * ds),
            self.p[k + 1],
            self.d1[k + 1] * ds,
            self.d2[k + 1] * (ds * ds),
        ];
        q.iter().zip(w).map(|(q, w)| q * w).sum::<Vector3<f64>>() * scale
    }

    /// `p_ref(s)` \[m\] (`s` clamped to `[0, L]`).
    pub fn position(&self, s: f64) -> Vector3<f64> {
        let (k, xi, ds) = self.locate(s);
        self.hermite(k, ds, basis::values(xi), 1.0)
    }

    /// Unit rest tangent.
    pub fn tangent(&self, s: f64) -> Vector3<f64> {
        let (k, xi, ds) = self.locate(s);
        self.hermite(k, ds, basis::first_derivatives(xi), 1.0 / ds)
            .normalize()
    }

    /// The knots: arc length \[m\] and position \[m\], unit tangent and
    /// curvature vector `d²p/ds²` \[1/m\] (the data the curve interpolates).
    pub fn knot_data(&self) -> impl Iterator<Item = (f64, [Vector3<f64>; 3])> + '_ {
        (0..self.s.len()).map(|k| (self.s[k], [self.p[k], self.d1[k], self.d2[k]]))
    }

    /// The spline's `p''(s)` \[1/m\] and `p'''(s)` \[1/m²\].
    pub fn higher_derivatives(&self, s: f64) -> [Vector3<f64>; 2] {
        let (k, xi, ds) = self.locate(s);
        [
            self.hermite(k, ds, basis::second_derivatives(xi), 1.0 / (ds * ds)),
            self.hermite(k, ds, basis::third_derivatives(xi), 1.0 / (ds * ds * ds)),
        ]
    }

    /// Parallel-transport rest frame; its third column is the tangent.
    pub fn frame(&self, s: f64) -> Rotation3<f64> {
        let (k, _, _) = self.locate(s);
        let t = self.tangent(s);
        let tk = self.frames[k] * Vector3::z();
        let turn = super::smallest_turn(&tk, &t);
        turn * self.frames[k]
    }
}

/// Double-reflection parallel transport of the first frame along the knots.
fn transport(
    p: &[Vector3<f64>],
    t: &[Vector3<f64>],
    normal: Option<Vector3<f64>>,
) -> Vec<Rotation3<f64>> {
    let first = super::frame_from_tangent(t[0], normal);
    let mut r = first * Vector3::x();
    let mut out = vec![first];
    for k in 0..p.len() - 1 {
        r = super::double_reflection(r, p[k], t[k], p[k + 1], t[k + 1]);
        out.push(super::frame_from_tangent(t[k + 1], Some(r)));
    }
    out
}

/// A C² cubic spline in a parameter `u`, per span `c(t) = P + b t + M/2 t² + d t³`.
struct Cubic {
    u: Vec<f64>,
    p: Vec<Vector3<f64>>,
    m: Vec<Vector3<f64>>,
}

impl Cubic {
    fn not_a_knot(u: &[f64], p: &[Vector3<f64>]) -> Self {
        let n = p.len();
        let h: Vec<f64> = u.windows(2).map(|w| w[1] - w[0]).collect();
        let mut m = vec![Vector3::zeros(); n];
        if n == 3 {
            // One parabola: the second derivative is constant.
            let c = ((p[2] - p[1]) / h[1] - (p[1] - p[0]) / h[0]) * (2.0 / (h[0] + h[1]));
            m = vec![c; 3];
        } else if n > 3 {
            // Rows i = 1..n-2 of h_{i-1} M_{i-1} + 2(h_{i-1}+h_i) M_i + h_i M_{i+1} = r_i,
            // with M_0 and M_{n-1} eliminated by the not-a-knot conditions
            // h_1 M_0 - (h_0+h_1) M_1 + h_0 M_2 = 0 (and its mirror).
            let k = n - 2;
            let (mut lo, mut di, mut up) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
            let mut r = vec![Vector3::zeros(); k];
            for i in 1..n - 1 {
                let j = i - 1;
                lo[j] = h[i - 1];
                di[j] = 2.0 * (h[i - 1] + h[i]);
                up[j] = h[i];
                r[j] = ((p[i + 1] - p[i]) / h[i] - (p[i] - p[i - 1]) / h[i - 1]) * 6.0;
            }
            // M_0 = ((h0+h1) M_1 - h0 M_2)/h1.
            let (a0, b0) = ((h[0] + h[1]) / h[1], -h[0] / h[1]);
            di[0] += lo[0] * a0;
            up[0] += lo[0] * b0;
            // M_{n-1} = ((h_{n-2}+h_{n-3}) M_{n-2} - h_{n-2} M_{n-3}) / h_{n-3}.
            let (hl, hp) = (h[n - 2], h[n - 3]);
            let (a1, b1) = ((hl + hp) / hp, -hl / hp);
            di[k - 1] += up[k - 1] * a1;
            lo[k - 1] += up[k - 1] * b1;
            // Thomas algorithm (diagonally dominant, see the module docs).
            for j in 1..k {
                let f = lo[j] / di[j - 1];
                di[j] -= f * up[j - 1];
                let prev = r[j - 1];
                r[j] -= prev * f;
            }
            let mut x = vec![Vector3::zeros(); k];
            x[k - 1] = r[k - 1] / di[k - 1];
            for j in (0..k - 1).rev() {
                x[j] = (r[j] - x[j + 1] * up[j]) / di[j];
            }
            m[1..n - 1].copy_from_slice(&x);
            m[0] = x[0] * a0 + x[1] * b0;
            m[n - 1] = x[k - 1] * a1 + x[k - 2] * b1;
        }
        Self {
            u: u.to_vec(),
            p: p.to_vec(),
            m,
        }
    }

    /// Value, first and second derivative on span `i` at `t = u - u_i`.
    fn eval(&self, i: usize, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let h = self.u[i + 1] - self.u[i];
        let (p0, p1, m0, m1) = (self.p[i], self.p[i + 1], self.m[i], self.m[i + 1]);
        let b = (p1 - p0) / h - (m0 * 2.0 + m1) * (h / 6.0);
        let d = (m1 - m0) / (6.0 * h);
        (
            p0 + b * t + m0 * (0.5 * t * t) + d * (t * t * t),
            b + m0 * t + d * (3.0 * t * t),
            m0 + d * (6.0 * t),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arc_points(r: f64, n: usize) -> Vec<Vector3<f64>> {
        (0..=n)
            .map(|i| {
                let phi = std::f64::consts::FRAC_PI_2 * i as f64 / n as f64;
                Vector3::new(r * (1.0 - phi.cos()), 0.0, r * phi.sin())
            })
            .collect()
    }

    #[test]
    fn not_a_knot_reproduces_a_cubic() {
        let c = |u: f64| Vector3::new(u, u * u - 0.5 * u * u * u, 2.0 - u);
        let u: Vec<f64> = [0.0, 0.3, 0.7, 1.2, 1.5, 2.4].to_vec();
        let p: Vec<_> = u.iter().map(|&v| c(v)).collect();
        let spline = Cubic::not_a_knot(&u, &p);
        for i in 0..u.len() - 1 {
            for t in [0.1, 0.2] {
                let (v, _, _) = spline.eval(i, t);
                assert!((v - c(u[i] + t)).norm() < 1e-12, "span {i}");
            }
        }
    }

    /// Largest errors of position, tangent and frame x axis against the
    /// quarter circle of radius `r` fitted from `n + 1` points.
    fn arc_errors(r: f64, n: usize) -> (f64, f64, f64, f64) {
        let curve = FittedCurve::through(&arc_points(r, n), Some(Vector3::x())).unwrap();
        let l = std::f64::consts::FRAC_PI_2 * r;
        let (mut ep, mut et, mut ef) = (0.0_f64, 0.0_f64, 0.0_f64);
        for i in 0..=200 {
            let s = l * i as f64 / 200.0;
            let phi = s / r;
            let p = Vector3::new(r * (1.0 - phi.cos()), 0.0, r * phi.sin());
            let t = Vector3::new(phi.sin(), 0.0, phi.cos());
            // Planar: parallel transport keeps the x axis in the plane, turning with t.
            let x = Vector3::new(phi.cos(), 0.0, -phi.sin());
            ep = ep.max((curve.position(s) - p).norm() / r);
            et = et.max((curve.tangent(s) - t).norm());
            ef = ef.max((curve.frame(s) * Vector3::x() - x).norm());
        }
        ((curve.length() - l).abs() / l, ep, et, ef)
    }

    #[test]
    fn fitted_quarter_circle_matches_the_arc() {
        // A quarter circle of radius 0.5 in the x-z plane, starting along +z
        // and bending toward +x (as `RestShape::arc`). The cubic fit is
        // fourth order in position and third in the tangent (at the ends).
        let (l32, p32, t32, f32) = arc_errors(0.5, 32);
        let (l64, p64, t64, f64_) = arc_errors(0.5, 64);
        assert!(
            l32 < 1e-6 && p32 < 1e-6 && t32 < 1e-4 && f32 < 1e-4,
            "{l32:e} {p32:e} {t32:e} {f32:e}"
        );
        assert!(p32 / p64 > 12.0, "position order: {p32:e} → {p64:e}");
        assert!(t32 / t64 > 6.0, "tangent order: {t32:e} → {t64:e}");
        assert!(f32 / f64_ > 6.0, "frame order: {f32:e} → {f64_:e}");
        assert!(l32 / l64 > 6.0, "length order: {l32:e} → {l64:e}");
    }

    #[test]
    fn two_points_give_a_segment_and_bad_points_are_typed() {
        let c =
            FittedCurve::through(&[Vector3::zeros(), Vector3::new(0.0, 3.0, 4.0)], None).unwrap();
        assert!((c.length() - 5.0).abs() < 1e-14);
        assert!((c.position(2.5) - Vector3::new(0.0, 1.5, 2.0)).norm() < 1e-14);
        for bad in [
            vec![Vector3::zeros()],
            vec![Vector3::zeros(), Vector3::zeros()],
            vec![Vector3::zeros(), Vector3::new(f64::NAN, 0.0, 0.0)],
        ] {
            assert!(FittedCurve::through(&bad, None).is_err());
        }
    }
}
