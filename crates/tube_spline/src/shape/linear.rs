//! Shapes to and from the linear models' state: displacement from the rest
//! shape, `X = p - p_ref`, and the rotation vector `Θ` taking the rest frame
//! to the section's, `B = R(Θ) B_ref`, each with its first two
//! `s`-derivatives (the scaled rows of [`DofVector`]).
//!
//! The frames' rates: with `T(Θ)` the left Jacobian of the rotation vector
//! (`Ṙ Rᵀ = [T(Θ) Θ̇]×`) and `Ω_ref` the rest frames' curvature (`t × t'`:
//! they are parallel-transport frames), the sections' curvature is
//! `Ω = T Θ' + R Ω_ref` and their angular velocity `ω = T Θ̇`. The
//! `s`-derivatives of `T` along the spline are central differences of
//! `T` itself (the same ones in both directions, so a read and a set invert
//! each other to round-off).

use super::{ShapeKnots, ShapeVelocity, TubeShape, angle_about, unit_derivatives};
use crate::error::{Result, TubeError};
use crate::geometry::{RestShape, rodrigues, rotation_vector};
use crate::model::{DofVector, NodeDofs, TubeModel};
use crate::{Field, SupportKind};
use nalgebra::{Matrix3, Rotation3, Vector3};
use std::f64::consts::TAU;

/// `[p_ref'' [1/m], Ω_ref [1/m], Ω_ref' [1/m²], unused]` of a rest shape at `s` \[m\].
pub(crate) fn rest_rates(rest: &RestShape, length: f64, s: f64) -> [Vector3<f64>; 4] {
    let _ = length;
    let z = Vector3::zeros();
    match rest {
        RestShape::Straight { .. } => [z; 4],
        RestShape::Helix {
            frame,
            curvature,
            torsion,
            ..
        } => {
            // The Frenet frame turns about the fixed Darboux vector
            // `τ t + κ b`, which at `s = 0` is `(0, κ, τ)` in the rest frame
            // (the arc starts along z and bends toward x).
            let (k, t) = (*curvature, *torsion);
            let q = frame * rodrigues(Vector3::new(0.0, k, t) * s);
            let (n, b) = (q * Vector3::x(), q * Vector3::y());
            [n * k, b * k, -n * (k * t), z]
        }
        RestShape::Curve(c) => {
            let [p2, p3] = c.higher_derivatives(s);
            let t = c.tangent(s);
            [p2, t.cross(&p2), t.cross(&p3), z]
        }
    }
}

/// The left Jacobian `T(Θ) = I + (1 - cos θ)/θ² [Θ]× + (θ - sin θ)/θ³ [Θ]×²`.
pub(crate) fn jacobian(theta: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = theta.norm_squared();
    let t = t2.sqrt();
    let a = if t < 1e-4 {
        0.5 - t2 / 24.0
    } else {
        let h = (0.5 * t).sin();
        2.0 * h * h / t2
    };
    let b = if t < 0.1 {
        1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2 * t2 * t2 / 362880.0
    } else {
        (t - t.sin()) / (t2 * t)
    };
    let k = theta.cross_matrix();
    Matrix3::identity() + k * a + k * k * b
}

/// `dT/ds` along `Θ(s)` with slope `Θ'`.
fn jacobian_rate(theta: &Vector3<f64>, d1: &Vector3<f64>) -> Matrix3<f64> {
    let n = d1.norm();
    if n == 0.0 {
        return Matrix3::zeros();
    }
    let e = 1e-4 / n;
    (jacobian(&(theta + d1 * e)) - jacobian(&(theta - d1 * e))) / (2.0 * e)
}

/// `d²T/ds²` along `Θ(s)` with slope `Θ'` and curvature `Θ''`.
fn jacobian_rate2(theta: &Vector3<f64>, d1: &Vector3<f64>, d2: &Vector3<f64>) -> Matrix3<f64> {
    let n = d1.norm().max(d2.norm().sqrt());
    if n == 0.0 {
        return Matrix3::zeros();
    }
    let e = 1e-3 / n;
    let g = |e: f64| jacobian(&(theta + d1 * e + d2 * (0.5 * e * e)));
    (g(e) - g(0.0) * 2.0 + g(-e)) / (e * e)
}

/// The rotation vector of `r` nearest `near` (the same rotation: `Θ`
/// plus whole turns about its axis), so `Θ` is continuous node to node.
fn unwrap_rotation(r: &Rotation3<f64>, near: &Vector3<f64>) -> Vector3<f64> {
    let v = rotation_vector(r);
    let a = v.norm();
    let axis = if a > 0.0 {
        v / a
    } else if near.norm() > 0.0 {
        near.normalize()
    } else {
        return v;
    };
    (-2..=2)
        .map(|k| axis * (a + TAU * k as f64))
        .min_by(|x, y| (x - near).norm().total_cmp(&(y - near).norm()))
        .unwrap_or(v)
}

fn inverse(t: &Matrix3<f64>) -> Result<Matrix3<f64>> {
    t.try_inverse()
        .filter(|i| i.iter().all(|v| v.is_finite()))
        .ok_or(TubeError::InvalidParameter {
            field: "shape",
            value: TAU,
            reason: "turns a section a whole turn from its rest frame, where the linear models' rotation vector is singular",
        })
}

/// The shape's length must be the tube's (`1e-9` relative, as a fitted rest shape's).
pub(crate) fn check_length(shape: &TubeShape, length: f64) -> Result<()> {
    if (shape.length() - length).abs() > 1e-9 * length {
        return Err(TubeError::InvalidParameter {
            field: "shape.length",
            value: shape.length(),
            reason: "must equal the tube's length",
        });
    }
    Ok(())
}

/// The linear model's state and velocity for `shape` (see the module docs).
pub(crate) fn state_of<M: TubeModel + ?Sized>(
    m: &M,
    shape: &TubeShape,
) -> Result<(DofVector, DofVector)> {
    let cfg = m.spec();
    let (n, h, l) = (cfg.elements, cfg.element_length(), cfg.length());
    check_length(shape, l)?;
    let rest = &cfg.rest;
    let (mut x, mut v) = (DofVector::zeros(n), DofVector::zeros(n));
    let mut prev = Vector3::zeros();
    for j in 0..=n {
        let s = if j == n { l } else { j as f64 * h };
        let ss = s.min(shape.length());
        let [p2r, omr, omr1, _] = rest_rates(rest, l, s);
        let b_ref = rest.frame(s);
        let p = shape.axis_at(ss)?;
        let xs = [
            p[0] - rest.position(s),
            (p[1] - rest.tangent(s)) * h,
            (p[2] - p2r) * (h * h),
        ];
        let f = shape.frame(ss)?;
        let theta = unwrap_rotation(&(f * b_ref.inverse()), &prev);
        prev = theta;
        let [d, d1, d2] = unit_derivatives(&shape.director_at(ss)?);
        let [_, phi1, phi2] = shape.twist_at(ss)?;
        let om = d.cross(&d1) + d * phi1;
        let om1 = d.cross(&d2) + d * phi2 + d1 * phi1;
        let r = rodrigues(theta);
        let t = jacobian(&theta);
        let ti = inverse(&t)?;
        let ro = r * omr;
        let th1 = ti * (om - ro);
        let ts = jacobian_rate(&theta, &th1);
        let ws = t * th1;
        let th2 = ti * (om1 - ts * th1 - ws.cross(&ro) - r * omr1);
        let vel = shape.velocity_at(ss)?;
        let [w0, w1, w2] = shape.spin_at(ss)?;
        let tss = jacobian_rate2(&theta, &th1, &th2);
        let td0 = ti * w0;
        let td1 = ti * (w1 - ts * td0);
        let td2 = ti * (w2 - ts * td1 * 2.0 - tss * td0);
        let rows = [
            (xs, [vel[0], vel[1] * h, vel[2] * (h * h)]),
            (
                [theta, th1 * h, th2 * (h * h)],
                [td0, td1 * h, td2 * (h * h)],
            ),
        ];
        for (field, (xr, vr)) in [Field::Position, Field::Rotation].into_iter().zip(rows) {
            for k in 0..3 {
                x.field_mut(field)[3 * j + k] = xr[k].into();
                v.field_mut(field)[3 * j + k] = vr[k].into();
            }
        }
    }
    x.check_state(n, "shape")?;
    v.check_state(n, "shape.velocity")?;
    Ok((x, v))
}

/// The default [`TubeModel::set_shape`]: the state of [`state_of`], and
/// every support's targets where the shape puts its node. The targets are
/// checked before the state is set (`set_state` is all or nothing, and a
/// checked prescription cannot fail), so an `Err` changes nothing.
pub(crate) fn set_shape<M: TubeModel + ?Sized>(m: &mut M, shape: &TubeShape) -> Result<()> {
    let (x, v) = state_of(m, shape)?;
    let cfg = m.spec();
    let h = cfg.element_length();
    if matches!(
        cfg.model,
        crate::Model::Timoshenko(_) | crate::Model::EulerBernoulli(_)
    ) {
        check_small_rotations(m, &x)?;
    }
    let mut targets = Vec::new();
    for sup in &cfg.supports {
        for field in [Field::Position, Field::Rotation] {
            if !sup.holds.holds(field) {
                continue;
            }
            let rows = x.field(field);
            let j = sup.node;
            let row = |k: usize| Vector3::from(rows[3 * j + k]);
            let dofs = if sup.kind == SupportKind::Fixed {
                NodeDofs {
                    value: row(0),
                    ..NodeDofs::default()
                }
            } else {
                NodeDofs {
                    value: row(0),
                    d1: row(1) / h,
                    d2: row(2) / (h * h),
                }
            };
            cfg.check_prescription(j, field, &dofs)?;
            targets.push((j, field, dofs));
        }
    }
    m.set_state(&x, &v)?;
    for (j, field, dofs) in targets {
        m.prescribe(j, field, dofs)?;
    }
    Ok(())
}

/// The default [`TubeModel::shape`]: the linear model's pose and velocity,
/// its nodes as knots.
pub(crate) fn shape_of<M: TubeModel + ?Sized>(m: &M) -> Result<TubeShape> {
    let cfg = m.spec();
    let (n, h, l) = (cfg.elements, cfg.element_length(), cfg.length());
    let rest = &cfg.rest;
    let mut k = ShapeKnots {
        s: Vec::with_capacity(n + 1),
        axis: Vec::with_capacity(n + 1),
        director: Some(Vec::with_capacity(n + 1)),
        base: Rotation3::identity(),
        twist: Vec::with_capacity(n + 1),
        velocity: Some(ShapeVelocity {
            axis: Vec::with_capacity(n + 1),
            spin: Vec::with_capacity(n + 1),
        }),
    };
    let mut frames = Vec::with_capacity(n + 1);
    for j in 0..=n {
        let s = if j == n { l } else { j as f64 * h };
        let [p2r, omr, omr1, _] = rest_rates(rest, l, s);
        let x = m.node_dofs(Field::Position, j)?;
        let xd = m.node_velocity(Field::Position, j)?;
        let th = m.node_dofs(Field::Rotation, j)?;
        let thd = m.node_velocity(Field::Rotation, j)?;
        let r = rodrigues(th.value);
        let f = r * rest.frame(s);
        let d = f * Vector3::z();
        let t = jacobian(&th.value);
        let ts = jacobian_rate(&th.value, &th.d1);
        let tss = jacobian_rate2(&th.value, &th.d1, &th.d2);
        let ws = t * th.d1;
        let ro = r * omr;
        let om = ws + ro;
        let om1 = t * th.d2 + ts * th.d1 + ws.cross(&ro) + r * omr1;
        let n1 = om.cross(&d);
        let n2 = om1.cross(&d) + om.cross(&n1);
        k.s.push(s);
        k.axis.push([
            rest.position(s) + x.value,
            rest.tangent(s) + x.d1,
            p2r + x.d2,
        ]);
        if let Some(dir) = k.director.as_mut() {
            dir.push([d, n1, n2]);
        }
        k.twist.push([0.0, om.dot(&d), om1.dot(&d)]);
        let w0 = t * thd.value;
        let w1 = t * thd.d1 + ts * thd.value;
        let w2 = t * thd.d2 + ts * thd.d1 * 2.0 + tss * thd.value;
        if let Some(vel) = k.velocity.as_mut() {
            vel.axis.push([xd.value, xd.d1, xd.d2]);
            vel.spin.push([w0, w1, w2]);
        }
        frames.push(f);
    }
    k.base = frames[0];
    let mut shape = TubeShape::from_knots(k)?;
    set_twist_from_frames(&mut shape, &frames);
    Ok(shape)
}

/// Make the shape's twist values turn its transported frames onto
/// `frames` at its knots, continuous knot to knot (its rates stay).
pub(crate) fn set_twist_from_frames(shape: &mut TubeShape, frames: &[Rotation3<f64>]) {
    let mut prev: Option<(f64, f64, f64)> = None;
    for (i, f) in frames.iter().enumerate() {
        let d = f * Vector3::z();
        let psi = angle_about(d, shape.normals[i], f * Vector3::x());
        let rate = shape.k.twist[i][1];
        let phi = match prev {
            None => psi,
            Some((phi0, rate0, s0)) => {
                let guess = phi0 + 0.5 * (rate0 + rate) * (shape.k.s[i] - s0);
                psi + TAU * ((guess - psi) / TAU).round()
            }
        };
        shape.k.twist[i][0] = phi;
        prev = Some((phi, rate, shape.k.s[i]));
    }
}

/// Largest gap `|R(Θ) t - (t + Θ × t)|` between a section's turned tangent
/// and its linearisation that a linear beam takes from a shape: beyond it
/// the beam's shear strain would be the linearisation's error (some 10 %),
/// not the shape's, and it would spring apart.
pub const MAX_LINEAR_ROTATION_GAP: f64 = 0.1;

/// A linear beam takes shapes whose sections turn little from its rest
/// shape ([`MAX_LINEAR_ROTATION_GAP`]).
fn check_small_rotations<M: TubeModel + ?Sized>(m: &M, x: &DofVector) -> Result<()> {
    let cfg = m.spec();
    let h = cfg.element_length();
    let mut worst: f64 = 0.0;
    for j in 0..=cfg.elements {
        let s = (j as f64 * h).min(cfg.length());
        let t = cfg.rest.tangent(s);
        let theta = Vector3::from(x.rotation[3 * j]);
        let turned = crate::geometry::rodrigues(theta) * t;
        worst = worst.max((turned - t - theta.cross(&t)).norm());
    }
    if worst > MAX_LINEAR_ROTATION_GAP {
        return Err(TubeError::InvalidParameter {
            field: "shape",
            value: worst,
            reason: "turns the sections further from the rest shape than a linear beam takes \
                     (|R(Θ)t - t - Θ×t| above 0.1): start a rod or cable there instead",
        });
    }
    Ok(())
}
