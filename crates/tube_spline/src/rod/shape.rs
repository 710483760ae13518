//! The rod's pose as a [`TubeShape`] and back.
//!
//! The rod's state is absolute: the axis rows `p`, `h p'`, `h² p''` per node
//! (and the Cosserat rod's director rows `n`, `h n'`, `h² n''`), the twist
//! `φ` relative to the Bishop frame carried from its base frame, and their
//! rates. A shape holds the same quantities as functions of `s`, so reading
//! one is copying rows, and setting one samples them at the nodes. Two
//! things are converted: the twist, measured from each side's own transport
//! of its own director (they differ by the interpolation error when the
//! knots are not the nodes, and by the shear when one director is the
//! axis' tangent and the other is not), and the sections' spin, which the
//! shape holds as the angular velocity `ω = d × ṅ/|n| + φ̇ d`.

use super::RodTube;
use crate::error::{Result, TubeError};
use crate::limits::{STATE, check_magnitude};
use crate::model::TubeModel;
use crate::shape::linear::check_length;
use crate::shape::{Knot3, ShapeKnots, ShapeVelocity, TubeShape, angle_about, unit_derivatives};
use nalgebra::Vector3;

impl RodTube {
    /// Arc length of node `j` \[m\].
    fn node_s(&self, j: usize) -> f64 {
        if j == self.beam.elements {
            self.beam.length
        } else {
            j as f64 * self.h
        }
    }

    /// The unscaled director rows of node `j` of `x`: `n`, `n'`, `n''`
    /// (the Kirchhoff rod's `p'`, `p''`, `p'''`).
    fn director_knot(&self, x: &[[f64; 3]], j: usize) -> Knot3 {
        let [n0, n1, n2] = self.director_rows_at(x, j);
        [n0, n1 / self.h, n2 / (self.h * self.h)]
    }

    /// See [`TubeModel::set_shape`]; all or nothing.
    pub(super) fn set_shape_rod(&mut self, shape: &TubeShape) -> Result<()> {
        self.normals.invalidate();
        let set = crate::model::all_or_nothing(self, "shape", |this| this.put_shape(shape));
        self.normals.invalidate();
        set
    }

    fn put_shape(&mut self, shape: &TubeShape) -> Result<()> {
        check_length(shape, self.beam.length)?;
        let (n, h, lay) = (self.beam.elements, self.h, self.lay);
        let scale = [1.0, h, h * h];
        let (nelt, len, sl) = (self.beam.elements, self.beam.length, shape.length());
        let at = |j: usize| if j == nelt { len } else { j as f64 * h }.min(sl);
        for j in 0..=n {
            let p = shape.axis_at(at(j))?;
            for k in 0..3 {
                self.x[lay.axis(j, k)] = (p[k] * scale[k]).into();
            }
            if !lay.kirchhoff {
                let d = shape.director_at(at(j))?;
                for k in 0..3 {
                    self.x[lay.director(j, k)] = (d[k] * scale[k]).into();
                }
            }
        }
        check_magnitude("shape", self.x.as_flattened(), STATE)?;
        self.refresh_strain();
        if self.psi.iter().any(|p| !p.is_finite()) {
            return Err(TubeError::InvalidParameter {
                field: "shape",
                value: 0.0,
                reason: "gives a zero director somewhere",
            });
        }
        // The shape's frame at s = 0, turned onto this rod's director there.
        let d0 = self.director_rows_at(&self.x, 0)[0].normalize();
        let b = shape.base_frame();
        self.base = crate::geometry::smallest_turn(&(b * Vector3::z()), &d0) * b;
        self.normals.invalidate();
        for j in 0..=n {
            let s = at(j);
            let (_, e_rod, r_rod) = self.bishop_at(self.node_s(j));
            let (r_shape, _) = shape.bishop_at(s)?;
            let [phi, phi1, phi2] = shape.twist_at(s)?;
            let [d, d1, d2] = unit_derivatives(&shape.director_at(s)?);
            // The sections' curvature `Ω = d × d' + φ' d`, and `Ω'`, about this rod's director.
            let om = d.cross(&d1) + d * phi1;
            let om1 = d.cross(&d2) + d * phi2 + d1 * phi1;
            let [e, e1, e2] = unit_derivatives(&self.director_knot(&self.x, j));
            debug_assert!((e - e_rod).norm() < 1e-9);
            let rows = [
                phi + angle_about(e, r_rod, r_shape),
                om.dot(&e) * h,
                (om1.dot(&e) + om.dot(&e1)) * (h * h),
            ];
            for k in 0..3 {
                self.twist.x[3 * j + k] = [rows[k]];
            }
            let v = shape.velocity_at(s)?;
            for k in 0..3 {
                self.v[lay.axis(j, k)] = (v[k] * scale[k]).into();
            }
            let [w0, w1, w2] = shape.spin_at(s)?;
            if !lay.kirchhoff {
                // `ṅ = |n| ω × d`: the director turns with the section, keeping its length.
                let nk = self.director_knot(&self.x, j);
                let (l0, l1) = (nk[0].norm(), e.dot(&nk[1]));
                let l2 = e1.dot(&nk[1]) + e.dot(&nk[2]);
                let a0 = w0.cross(&e);
                let a1 = w1.cross(&e) + w0.cross(&e1);
                let a2 = w2.cross(&e) + w1.cross(&e1) * 2.0 + w0.cross(&e2);
                let nd = [
                    a0 * l0,
                    a0 * l1 + a1 * l0,
                    a0 * l2 + a1 * (2.0 * l1) + a2 * l0,
                ];
                for k in 0..3 {
                    self.v[lay.director(j, k)] = (nd[k] * scale[k]).into();
                }
            }
            let spin = [
                w0.dot(&e),
                (w1.dot(&e) + w0.dot(&e1)) * h,
                (w2.dot(&e) + 2.0 * w1.dot(&e1) + w0.dot(&e2)) * (h * h),
            ];
            for k in 0..3 {
                self.twist.v[3 * j + k] = [spin[k]];
            }
        }
        check_magnitude("shape.twist", self.twist.x.as_flattened(), STATE)?;
        check_magnitude("shape.velocity", self.v.as_flattened(), STATE)?;
        check_magnitude("shape.spin", self.twist.v.as_flattened(), STATE)?;
        self.v_mid.copy_from_slice(&self.v);
        // Every support holds its node where the shape put it.
        for i in 0..self.supports.len() {
            let j = self.supports[i].node;
            let [_, n1, n2] = self.director_rows_at(&self.x, j);
            let frame = self.material_frame_at(self.node_s(j));
            let sup = &mut self.supports[i];
            sup.target = [0, 1, 2].map(|k| Vector3::from(self.x[lay.axis(j, k)]));
            sup.frame = frame;
            sup.director = [n1, n2];
        }
        for hd in self.twist.held.iter_mut() {
            hd.1 = self.twist.x[hd.0];
        }
        self.time = 0.0;
        self.steps = 0;
        self.factor_valid = false;
        self.recompute_acceleration()
    }

    /// See [`TubeModel::shape`].
    pub(super) fn shape_rod(&self) -> Result<TubeShape> {
        let (n, h, lay) = (self.beam.elements, self.h, self.lay);
        let scale = [1.0, 1.0 / h, 1.0 / (h * h)];
        let rows = |x: &[[f64; 3]], r: [usize; 3]| -> Knot3 {
            [0, 1, 2].map(|k| Vector3::from(x[r[k]]) * scale[k])
        };
        let mut k = ShapeKnots {
            s: Vec::with_capacity(n + 1),
            axis: Vec::with_capacity(n + 1),
            director: (!lay.kirchhoff).then(|| Vec::with_capacity(n + 1)),
            base: self.base,
            twist: Vec::with_capacity(n + 1),
            velocity: Some(ShapeVelocity {
                axis: Vec::with_capacity(n + 1),
                spin: Vec::with_capacity(n + 1),
            }),
        };
        for j in 0..=n {
            k.s.push(self.node_s(j));
            k.axis
                .push(rows(&self.x, [0, 1, 2].map(|i| lay.axis(j, i))));
            if let Some(d) = k.director.as_mut() {
                d.push(rows(&self.x, [0, 1, 2].map(|i| lay.director(j, i))));
            }
            let tw = [0, 1, 2].map(|i| self.twist.x[3 * j + i][0] * scale[i]);
            k.twist.push(tw);
            // `ω = d × u + φ̇ d`, `u = ṅ/|n|`, and its derivatives.
            let nk = self.director_knot(&self.x, j);
            let [e, e1, e2] = unit_derivatives(&nk);
            let (l0, l1) = (nk[0].norm(), e.dot(&nk[1]));
            let l2 = e1.dot(&nk[1]) + e.dot(&nk[2]);
            let nd = self.director_knot(&self.v, j);
            let u0 = nd[0] / l0;
            let u1 = (nd[1] - u0 * l1) / l0;
            let u2 = (nd[2] - u1 * (2.0 * l1) - u0 * l2) / l0;
            let f = [0, 1, 2].map(|i| self.twist.v[3 * j + i][0] * scale[i]);
            let w0 = e.cross(&u0) + e * f[0];
            let w1 = e1.cross(&u0) + e.cross(&u1) + e * f[1] + e1 * f[0];
            let w2 = e2.cross(&u0)
                + e1.cross(&u1) * 2.0
                + e.cross(&u2)
                + e * f[2]
                + e1 * (2.0 * f[1])
                + e2 * f[0];
            if let Some(v) = k.velocity.as_mut() {
                v.axis
                    .push(rows(&self.v, [0, 1, 2].map(|i| lay.axis(j, i))));
                v.spin.push([w0, w1, w2]);
            }
        }
        TubeShape::from_knots(k)
    }
}
