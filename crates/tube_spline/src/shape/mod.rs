//! A tube's pose, independent of any model and of its rest shape.
//!
//! A [`TubeShape`] is what a tube looks like (and how it moves) at one
//! instant, as functions of the arc length `s ∈ [0, L]` of the tube's rest
//! shape (its material coordinate, \[m\]):
//!
//! - the axis `p(s)` \[m\], with `p'(s)` (dimensionless; its length is the
//!   stretch) and `p''(s)` \[1/m\];
//! - the section normal, the *director* `n(s)` (dimensionless): the axis'
//!   unit tangent unless the shape carries one of its own (a shearable model's);
//! - the sections' frames: the Bishop (parallel-transported) frame of the
//!   unit director, carried along `s` from the base frame at `s = 0`, turned
//!   about the director by the twist `φ(s)` \[rad\] (`φ'` \[rad/m\], `φ''`
//!   \[rad/m²\]). Parallel transport has no singular bend, and `φ` counts any
//!   number of turns, so the frames are well defined for any pose (a coil, a
//!   knot of loops, a tube turned end over end);
//! - optionally its velocity: the axis velocity `v(s)` \[m/s\] and the
//!   sections' angular velocity `ω(s)` \[rad/s\] (global), with their
//!   `s`-derivatives. A shape without one is at rest.
//!
//! Each field is a quintic Hermite spline in `s` through *knots* holding its
//! value, first and second derivative (the splines of [`crate::basis`], C²),
//! so a shape evaluates at any `s`: a model with another element count samples
//! it at its own nodes and gets it to the interpolation error (`O(Δs⁶)` for
//! knot spacing `Δs`). A shape read from a model has the model's nodes as
//! knots and its nodal values exactly, so setting it back changes nothing.
//!
//! Build one through points ([`TubeShape::through`]), from any rest shape
//! ([`TubeShape::from_rest`]), or read it from a running model
//! ([`crate::TubeModel::shape`]); give it a velocity with
//! [`TubeShape::with_rigid_velocity`]; pay out or reel in a cable with
//! [`TubeShape::resized`]; put a model in it with
//! [`crate::TubeModel::set_shape`].

pub(crate) mod linear;
#[cfg(test)]
mod tests;

use crate::basis;
use crate::error::{Result, TubeError};
use crate::geometry::{FittedCurve, RestShape, carry, frame_with_twist, smallest_turn};
use crate::limits::{LENGTH, STATE, check_magnitude, check_range};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// Most knots a shape holds: one more than a model's most elements.
pub const MAX_KNOTS: usize = crate::MAX_ELEMENTS + 1;

/// Transport steps per knot interval (as the rod's own frames: each the
/// smallest rotation between successive directors).
const TRANSPORT_STEPS: usize = 16;

/// A 3-vector field's knot data: value and first and second `s`-derivatives.
pub type Knot3 = [Vector3<f64>; 3];

/// Every field's data at one knot: axis, director, twist, velocity and spin.
type KnotData = (Knot3, Option<Knot3>, [f64; 3], Option<(Knot3, Knot3)>);

/// Which end of a shape [`TubeShape::resized`] works on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeEnd {
    /// `s = 0`: the arc lengths of the rest move by the change.
    Start,
    /// `s = L`.
    End,
}

/// The velocity of a shape at its knots (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeVelocity {
    /// Axis velocity `v` \[m/s\], `v'` \[1/s\], `v''` \[1/(m·s)\].
    pub axis: Vec<Knot3>,
    /// Angular velocity of the sections `ω` \[rad/s\], `ω'` \[rad/(m·s)\],
    /// `ω''` \[rad/(m²·s)\], global.
    pub spin: Vec<Knot3>,
}

/// The knot data of a shape, to build one directly ([`TubeShape::from_knots`]).
/// Every vector has one entry per knot.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeKnots {
    /// Arc lengths \[m\]: `0` first, strictly increasing, the last the length `L`.
    pub s: Vec<f64>,
    /// Axis `p` \[m\], `p'`, `p''` \[1/m\].
    pub axis: Vec<Knot3>,
    /// Director `n`, `n'` \[1/m\], `n''` \[1/m²\] (not necessarily of unit
    /// length); `None`: the axis' unit tangent.
    pub director: Option<Vec<Knot3>>,
    /// The frame at `s = 0` the twist is measured from; its third column is
    /// turned onto the unit director there (the smallest turn).
    pub base: Rotation3<f64>,
    /// Twist `φ` \[rad\], `φ'` \[rad/m\], `φ''` \[rad/m²\] about the director,
    /// relative to the transported frame.
    pub twist: Vec<[f64; 3]>,
    /// The velocity; `None`: at rest.
    pub velocity: Option<ShapeVelocity>,
}

/// A tube's pose and velocity (see the module docs). Every constructor
/// checks its input; an accepted shape evaluates to finite values everywhere.
#[derive(Clone, Debug, PartialEq)]
pub struct TubeShape {
    k: ShapeKnots,
    /// The transported normal (first column of the Bishop frame) at each knot.
    normals: Vec<Vector3<f64>>,
}

/// Where `s` falls: knot interval `k`, local coordinate, its length.
#[derive(Clone, Copy, Debug)]
struct Spot {
    k: usize,
    xi: f64,
    ds: f64,
}

/// The Hermite weights at a spot: value and three derivatives in `s`.
struct Weights([[f64; 6]; 4]);

impl Weights {
    fn at(spot: Spot) -> Self {
        let b = basis::evaluate(spot.xi);
        let d3 = basis::third_derivatives(spot.xi);
        let ds = spot.ds;
        Self([
            b.value,
            b.d1.map(|w| w / ds),
            b.d2.map(|w| w / (ds * ds)),
            d3.map(|w| w / (ds * ds * ds)),
        ])
    }
}

/// Value and three derivatives of a knotted field (3-vectors or scalars)
/// at a spot.
fn hermite<T>(knots: &[[T; 3]], spot: Spot, w: &Weights) -> [T; 4]
where
    T: Copy + std::ops::Mul<f64, Output = T> + std::iter::Sum,
{
    let (a, b, ds) = (&knots[spot.k], &knots[spot.k + 1], spot.ds);
    let q = [
        a[0],
        a[1] * ds,
        a[2] * (ds * ds),
        b[0],
        b[1] * ds,
        b[2] * (ds * ds),
    ];
    w.0.map(|wk| q.iter().zip(wk).map(|(&q, w)| q * w).sum())
}

/// The unit vector `d = n/|n|` and its first two derivatives, from `n`, `n'`, `n''`.
pub(crate) fn unit_derivatives(n: &Knot3) -> Knot3 {
    let l = n[0].norm();
    let d = n[0] / l;
    let l1 = d.dot(&n[1]);
    let d1 = (n[1] - d * l1) / l;
    let l2 = d1.dot(&n[1]) + d.dot(&n[2]);
    let d2 = (n[2] - d1 * (2.0 * l1) - d * l2) / l;
    [d, d1, d2]
}

/// The angle \[rad\] turning `from` onto `to` about the unit `d` (both
/// projected normal to `d`), in `(-π, π]`.
pub(crate) fn angle_about(d: Vector3<f64>, from: Vector3<f64>, to: Vector3<f64>) -> f64 {
    let (a, b) = (from - d * d.dot(&from), to - d * d.dot(&to));
    d.dot(&a.cross(&b)).atan2(a.dot(&b))
}

fn bad(field: &'static str, value: f64, reason: &'static str) -> TubeError {
    TubeError::InvalidParameter {
        field,
        value,
        reason,
    }
}

impl TubeShape {
    /// Build from knot data, checked: at least two knots and at most
    /// [`MAX_KNOTS`], every vector of one entry per knot, `s` from 0
    /// strictly increasing to a length within [`crate::limits::LENGTH`],
    /// every value finite and within [`crate::limits::STATE`], a non-zero
    /// tangent (or director) at every knot, `base` a proper rotation.
    pub fn from_knots(knots: ShapeKnots) -> Result<Self> {
        let n = knots.s.len();
        if !(2..=MAX_KNOTS).contains(&n) {
            return Err(bad(
                "shape.knots",
                n as f64,
                "a shape needs 2..=MAX_KNOTS knots",
            ));
        }
        let lengths = [
            knots.axis.len(),
            knots.twist.len(),
            knots.director.as_ref().map_or(n, Vec::len),
            knots.velocity.as_ref().map_or(n, |v| v.axis.len()),
            knots.velocity.as_ref().map_or(n, |v| v.spin.len()),
        ];
        if let Some(&got) = lengths.iter().find(|&&l| l != n) {
            return Err(TubeError::LengthMismatch {
                name: "shape.knots",
                got,
                expected: n,
            });
        }
        check_magnitude("shape.s", &knots.s, STATE)?;
        if knots.s[0] != 0.0 {
            return Err(bad(
                "shape.s",
                knots.s[0],
                "the first knot must be at s = 0",
            ));
        }
        if let Some(w) = knots.s.windows(2).find(|w| w[1] <= w[0]) {
            return Err(bad("shape.s", w[1], "knots must be strictly increasing"));
        }
        check_range("shape.length", knots.s[n - 1], LENGTH)?;
        let vec_rows = |k: &[Knot3]| -> Vec<f64> {
            k.iter()
                .flat_map(|r| r.iter().flat_map(|v| v.iter().copied()))
                .collect()
        };
        check_magnitude("shape.axis", &vec_rows(&knots.axis), STATE)?;
        check_magnitude("shape.twist", knots.twist.as_flattened(), STATE)?;
        if let Some(d) = &knots.director {
            check_magnitude("shape.director", &vec_rows(d), STATE)?;
        }
        if let Some(v) = &knots.velocity {
            check_magnitude("shape.velocity", &vec_rows(&v.axis), STATE)?;
            check_magnitude("shape.spin", &vec_rows(&v.spin), STATE)?;
        }
        crate::error::check_finite("shape.base", knots.base.matrix().as_slice())?;
        let m = knots.base.matrix();
        if (m * m.transpose() - Matrix3::identity()).abs().max() > 1e-9 || m.determinant() < 0.0 {
            return Err(bad(
                "shape.base",
                m.determinant(),
                "must be a proper rotation (orthonormal, det = +1)",
            ));
        }
        let mut shape = Self {
            k: knots,
            normals: Vec::new(),
        };
        // A zero tangent (or director) has no direction to carry a frame along.
        let tiny = |v: &Vector3<f64>| v.norm() <= 1e-12 * (1.0 + v.amax());
        let zero_at = match &shape.k.director {
            Some(d) => d.iter().position(|r| tiny(&r[0])),
            None => shape.k.axis.iter().position(|r| tiny(&r[1])),
        };
        if let Some(i) = zero_at {
            return Err(bad(
                "shape.axis",
                shape.k.s[i],
                "the tangent (or director) is zero at this arc length",
            ));
        }
        let d0 = shape.unit_director_at(Spot {
            k: 0,
            xi: 0.0,
            ds: shape.k.s[1],
        });
        shape.k.base = smallest_turn(&(shape.k.base * Vector3::z()), &d0) * shape.k.base;
        shape.normals = shape.transport();
        let finite = shape
            .normals
            .iter()
            .all(|r| r.iter().all(|v| v.is_finite()));
        if !finite {
            return Err(TubeError::NonFinite { field: "shape" });
        }
        Ok(shape)
    }

    /// Through `points` \[m\] (2 ..= [`crate::geometry::MAX_REST_POINTS`],
    /// finite, consecutive ones distinct), as [`FittedCurve::through`] fits a
    /// rest shape: the knots are the fitted curve's, its length the curve's.
    /// The sections are the curve's Bishop frames (no twist), the first
    /// one's x axis along `normal` (projected normal to the first tangent;
    /// `None`: the coordinate axis least aligned with it). At rest. To give
    /// it the length of a tube, [`TubeShape::resized`].
    pub fn through(points: &[Vector3<f64>], normal: Option<Vector3<f64>>) -> Result<Self> {
        let rename = |e: TubeError| match e {
            TubeError::InvalidParameter { value, reason, .. } => bad("shape.points", value, reason),
            TubeError::NonFinite { .. } => TubeError::NonFinite {
                field: "shape.points",
            },
            other => other,
        };
        let curve = FittedCurve::through(points, normal).map_err(rename)?;
        Self::from_curve(&curve)
    }

    fn from_curve(curve: &FittedCurve) -> Result<Self> {
        let (s, axis): (Vec<f64>, Vec<Knot3>) = curve.knot_data().unzip();
        let n = s.len();
        Self::from_knots(ShapeKnots {
            s,
            axis,
            director: None,
            base: curve.frame(0.0),
            twist: vec![[0.0; 3]; n],
            velocity: None,
        })
    }

    /// The rest shape `rest` of a tube of `length` \[m\] as a shape, at
    /// rest, with `knots` knots (2 ..= [`MAX_KNOTS`]; a fitted curve keeps
    /// its own). Its frames are the rest frames (parallel-transport frames,
    /// so no twist).
    pub fn from_rest(rest: &RestShape, length: f64, knots: usize) -> Result<Self> {
        rest.validate(length)?;
        check_range("length", length, LENGTH)?;
        if let RestShape::Curve(c) = rest {
            return Self::from_curve(c);
        }
        if !(2..=MAX_KNOTS).contains(&knots) {
            return Err(bad(
                "shape.knots",
                knots as f64,
                "a shape needs 2..=MAX_KNOTS knots",
            ));
        }
        let s: Vec<f64> = (0..knots)
            .map(|i| (length * i as f64 / (knots - 1) as f64).min(length))
            .collect();
        let axis = s
            .iter()
            .map(|&s| {
                let [p2, _, _, _] = linear::rest_rates(rest, length, s);
                [rest.position(s), rest.tangent(s), p2]
            })
            .collect();
        Self::from_knots(ShapeKnots {
            s,
            axis,
            director: None,
            base: rest.frame(0.0),
            twist: vec![[0.0; 3]; knots],
            velocity: None,
        })
    }

    /// This shape moving as a rigid body: translating at `linear` \[m/s\]
    /// and turning at `angular` \[rad/s\] about `centre` \[m\]
    /// (`v(s) = linear + angular × (p(s) - centre)`, `ω(s) = angular`).
    /// Each input finite and within [`crate::limits::STATE`].
    pub fn with_rigid_velocity(
        mut self,
        linear: Vector3<f64>,
        angular: Vector3<f64>,
        centre: Vector3<f64>,
    ) -> Result<Self> {
        check_magnitude("shape.velocity", linear.as_slice(), STATE)?;
        check_magnitude("shape.spin", angular.as_slice(), STATE)?;
        check_magnitude("shape.centre", centre.as_slice(), STATE)?;
        let axis: Vec<Knot3> = self
            .k
            .axis
            .iter()
            .map(|p| {
                [
                    linear + angular.cross(&(p[0] - centre)),
                    angular.cross(&p[1]),
                    angular.cross(&p[2]),
                ]
            })
            .collect();
        let rows: Vec<f64> = axis
            .iter()
            .flat_map(|r| r.iter().flat_map(|v| v.iter().copied()))
            .collect();
        check_magnitude("shape.velocity", &rows, STATE)?;
        let spin = vec![[angular, Vector3::zeros(), Vector3::zeros()]; axis.len()];
        self.k.velocity = Some(ShapeVelocity { axis, spin });
        Ok(self)
    }

    /// This shape at rest (no velocity).
    pub fn at_rest(mut self) -> Self {
        self.k.velocity = None;
        self
    }

    /// The knot data.
    pub fn knots(&self) -> &ShapeKnots {
        &self.k
    }

    /// Length `L` \[m\] (of the rest arc length `s` the shape spans).
    pub fn length(&self) -> f64 {
        *self.k.s.last().unwrap()
    }

    /// Whether the shape carries a velocity.
    pub fn has_velocity(&self) -> bool {
        self.k.velocity.is_some()
    }

    /// The frame at `s = 0` the twist is measured from.
    pub fn base_frame(&self) -> Rotation3<f64> {
        self.k.base
    }

    /// Where `s` \[m\] falls: finite, in `[0, L]` within rounding
    /// ([`crate::model::ARC_LENGTH_ROUNDING`] `× L`).
    fn spot(&self, s: f64) -> Result<Spot> {
        let l = self.length();
        if !s.is_finite() {
            return Err(TubeError::NonFinite { field: "s" });
        }
        let slack = crate::model::ARC_LENGTH_ROUNDING * l;
        if !(-slack..=l + slack).contains(&s) {
            return Err(TubeError::ArcLengthOutOfRange { s, length: l });
        }
        let s = s.clamp(0.0, l);
        let knots = &self.k.s;
        let k = match knots.binary_search_by(|v| v.total_cmp(&s)) {
            Ok(k) => k.min(knots.len() - 2),
            Err(k) => k.saturating_sub(1).min(knots.len() - 2),
        };
        let ds = knots[k + 1] - knots[k];
        Ok(Spot {
            k,
            xi: ((s - knots[k]) / ds).clamp(0.0, 1.0),
            ds,
        })
    }

    /// Axis `p` \[m\], `p'`, `p''` \[1/m\] at `s` \[m\].
    pub fn axis_at(&self, s: f64) -> Result<Knot3> {
        let spot = self.spot(s)?;
        let [p, p1, p2, _] = hermite(&self.k.axis, spot, &Weights::at(spot));
        Ok([p, p1, p2])
    }

    /// Axis position `p(s)` \[m\].
    pub fn position(&self, s: f64) -> Result<Vector3<f64>> {
        Ok(self.axis_at(s)?[0])
    }

    /// The director `n`, `n'` \[1/m\], `n''` \[1/m²\] at `s` (not
    /// necessarily of unit length; the axis' unit tangent `p'/|p'|` where
    /// the shape has no director of its own, `n''` from the spline's
    /// `p'''`, averaged across a knot).
    pub fn director_at(&self, s: f64) -> Result<Knot3> {
        let spot = self.spot(s)?;
        Ok(self.director_spot(spot))
    }

    fn director_spot(&self, spot: Spot) -> Knot3 {
        let w = Weights::at(spot);
        if let Some(d) = &self.k.director {
            let [n, n1, n2, _] = hermite(d, spot, &w);
            return [n, n1, n2];
        }
        let [_, p1, p2, mut p3] = hermite(&self.k.axis, spot, &w);
        // `p'''` jumps across a knot (the spline is C²): take the mean of both sides.
        let knots = self.k.s.len();
        let other = if spot.xi == 0.0 && spot.k > 0 {
            Some(Spot {
                k: spot.k - 1,
                xi: 1.0,
                ds: self.k.s[spot.k] - self.k.s[spot.k - 1],
            })
        } else if spot.xi == 1.0 && spot.k + 2 < knots {
            Some(Spot {
                k: spot.k + 1,
                xi: 0.0,
                ds: self.k.s[spot.k + 2] - self.k.s[spot.k + 1],
            })
        } else {
            None
        };
        if let Some(o) = other {
            p3 = (p3 + hermite(&self.k.axis, o, &Weights::at(o))[3]) * 0.5;
        }
        unit_derivatives(&[p1, p2, p3])
    }

    fn unit_director_at(&self, spot: Spot) -> Vector3<f64> {
        let w = Weights::at(spot);
        match &self.k.director {
            Some(d) => hermite(d, spot, &w)[0].normalize(),
            None => hermite(&self.k.axis, spot, &w)[1].normalize(),
        }
    }

    /// Twist `φ` \[rad\], `φ'` \[rad/m\], `φ''` \[rad/m²\] at `s`.
    pub fn twist_at(&self, s: f64) -> Result<[f64; 3]> {
        let spot = self.spot(s)?;
        let [t, t1, t2, _] = hermite(&self.k.twist, spot, &Weights::at(spot));
        Ok([t, t1, t2])
    }

    /// Axis velocity `v` \[m/s\], `v'`, `v''` at `s` (zero at rest).
    pub fn velocity_at(&self, s: f64) -> Result<Knot3> {
        let spot = self.spot(s)?;
        Ok(self.k.velocity.as_ref().map_or([Vector3::zeros(); 3], |v| {
            let [a, b, c, _] = hermite(&v.axis, spot, &Weights::at(spot));
            [a, b, c]
        }))
    }

    /// Angular velocity of the sections `ω` \[rad/s\], `ω'`, `ω''` at `s` (zero at rest).
    pub fn spin_at(&self, s: f64) -> Result<Knot3> {
        let spot = self.spot(s)?;
        Ok(self.k.velocity.as_ref().map_or([Vector3::zeros(); 3], |v| {
            let [a, b, c, _] = hermite(&v.spin, spot, &Weights::at(spot));
            [a, b, c]
        }))
    }

    /// The transported (Bishop) frame's first column at `s`, and the unit director.
    pub fn bishop_at(&self, s: f64) -> Result<(Vector3<f64>, Vector3<f64>)> {
        let spot = self.spot(s)?;
        Ok(self.bishop_spot(spot))
    }

    fn bishop_spot(&self, spot: Spot) -> (Vector3<f64>, Vector3<f64>) {
        let at = |xi: f64| {
            self.unit_director_at(Spot {
                xi: xi.clamp(0.0, 1.0),
                ..spot
            })
        };
        let (mut r, mut d) = (self.normals[spot.k], at(0.0));
        let steps = (spot.xi * TRANSPORT_STEPS as f64).ceil() as usize;
        for i in 1..=steps {
            let d1 = at(spot.xi * i as f64 / steps as f64);
            r = carry(r, d, d1);
            d = d1;
        }
        (r, d)
    }

    /// The section's frame at `s` (third column the unit director).
    pub fn frame(&self, s: f64) -> Result<Rotation3<f64>> {
        let spot = self.spot(s)?;
        let (r, d) = self.bishop_spot(spot);
        let phi = hermite(&self.k.twist, spot, &Weights::at(spot))[0];
        Ok(frame_with_twist(d, r, phi))
    }

    /// The transported normal at every knot, from the base frame.
    fn transport(&self) -> Vec<Vector3<f64>> {
        let n = self.k.s.len();
        let mut out = Vec::with_capacity(n);
        let mut r = self.k.base * Vector3::x();
        out.push(r);
        for k in 0..n - 1 {
            let ds = self.k.s[k + 1] - self.k.s[k];
            let mut d = self.unit_director_at(Spot { k, xi: 0.0, ds });
            for i in 1..=TRANSPORT_STEPS {
                let xi = i as f64 / TRANSPORT_STEPS as f64;
                let d1 = self.unit_director_at(Spot { k, xi, ds });
                r = carry(r, d, d1);
                d = d1;
            }
            out.push(r);
        }
        out
    }

    /// All the knot data at `s`, as the knot of a new shape.
    fn knot_at(&self, spot: Spot) -> KnotData {
        let w = Weights::at(spot);
        let cut = |k: &[Knot3]| {
            let [a, b, c, _] = hermite(k, spot, &w);
            [a, b, c]
        };
        let [t, t1, t2, _] = hermite(&self.k.twist, spot, &w);
        (
            cut(&self.k.axis),
            self.k.director.as_ref().map(|d| cut(d)),
            [t, t1, t2],
            self.k
                .velocity
                .as_ref()
                .map(|v| (cut(&v.axis), cut(&v.spin))),
        )
    }

    /// This shape with length `length` \[m\] (within
    /// [`crate::limits::LENGTH`]), changed at `end`: trimmed there (the
    /// rest of the pose as it was), or extended there along the end's
    /// tangent. An extension leaves the end with its curvature and twist
    /// rate and is straight, untwisted, and at the end's velocity from one
    /// knot interval on (a C² blend: over that first interval its stretch
    /// departs from the end's by `O((κ Δs)²)` for end curvature `κ`). At
    /// [`ShapeEnd::Start`] the arc lengths move by the change, and the base
    /// frame is the transported frame at the new start. How a cable is paid
    /// out or reeled in: resize its shape, then set it on a model of the new length.
    pub fn resized(&self, length: f64, end: ShapeEnd) -> Result<Self> {
        check_range("length", length, LENGTH)?;
        let l = self.length();
        if length == l {
            return Ok(self.clone());
        }
        let n = self.k.s.len();
        let mut out = ShapeKnots {
            s: Vec::new(),
            axis: Vec::new(),
            director: self.k.director.as_ref().map(|_| Vec::new()),
            base: self.k.base,
            twist: Vec::new(),
            velocity: self.k.velocity.as_ref().map(|_| ShapeVelocity {
                axis: Vec::new(),
                spin: Vec::new(),
            }),
        };
        let push = |out: &mut ShapeKnots, s: f64, (a, d, t, v): KnotData| {
            out.s.push(s);
            out.axis.push(a);
            if let (Some(od), Some(d)) = (out.director.as_mut(), d) {
                od.push(d);
            }
            out.twist.push(t);
            if let (Some(ov), Some((va, vs))) = (out.velocity.as_mut(), v) {
                ov.axis.push(va);
                ov.spin.push(vs);
            }
        };
        let at_knot = |i: usize| {
            self.knot_at(if i + 1 < n {
                Spot {
                    k: i,
                    xi: 0.0,
                    ds: self.k.s[i + 1] - self.k.s[i],
                }
            } else {
                Spot {
                    k: n - 2,
                    xi: 1.0,
                    ds: self.k.s[n - 1] - self.k.s[n - 2],
                }
            })
        };
        // The straight continuation `e` beyond the knot data `k` along `dir` (±1).
        let straight = |k: &KnotData, e: f64, twisted: f64| {
            let (a, d, t, v) = k;
            let tangent = a[1];
            let z = Vector3::zeros();
            (
                [a[0] + tangent * e, tangent, z],
                d.map(|d| [d[0], z, z]),
                [t[0] + t[1] * twisted, 0.0, 0.0],
                v.map(|(va, vs)| ([va[0], z, z], [vs[0], z, z])),
            )
        };
        let blend = self.k.s[1..]
            .iter()
            .zip(&self.k.s)
            .map(|(a, b)| a - b)
            .fold(0.0, f64::max);
        match end {
            ShapeEnd::End if length < l => {
                let last = self.spot(length)?;
                for i in 0..=last.k {
                    push(&mut out, self.k.s[i], at_knot(i));
                }
                if length > self.k.s[last.k] {
                    push(&mut out, length, self.knot_at(last));
                }
            }
            ShapeEnd::End => {
                for i in 0..n {
                    push(&mut out, self.k.s[i], at_knot(i));
                }
                let tip = at_knot(n - 1);
                let e = length - l;
                let first = e.min(blend);
                push(&mut out, l + first, straight(&tip, first, first));
                if e > first {
                    push(&mut out, length, straight(&tip, e, first));
                }
            }
            ShapeEnd::Start if length < l => {
                let cut = l - length;
                let first = self.spot(cut)?;
                let (r, d) = self.bishop_spot(first);
                out.base = frame_with_twist(d, r, 0.0);
                push(&mut out, 0.0, self.knot_at(first));
                for i in first.k + 1..n {
                    if self.k.s[i] > cut {
                        push(&mut out, self.k.s[i] - cut, at_knot(i));
                    }
                }
            }
            ShapeEnd::Start => {
                let e = length - l;
                let first = e.min(blend);
                let head = at_knot(0);
                if e > first {
                    push(&mut out, 0.0, straight(&head, -e, -first));
                }
                push(&mut out, e - first, straight(&head, -first, -first));
                for i in 0..n {
                    push(&mut out, self.k.s[i] + e, at_knot(i));
                }
                // The straight piece does not turn the director: the base stays.
            }
        }
        // Rounding can leave the last knot a few ulps from `length`.
        let last = out.s.len() - 1;
        out.s[last] = length;
        Self::from_knots(out)
    }
}
