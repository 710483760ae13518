//! The rod's frames: the Bishop (parallel-transported) frame of the
//! director field, carried from the base frame at `s = 0` along `s`, turned
//! by the twist `φ(s)` about the director.

use super::RodTube;
use crate::FrameSample;
use crate::geometry::{carry, frame_with_twist};
use nalgebra::{Rotation3, Vector3};
use std::sync::{Mutex, OnceLock};

/// The transported normal at each node, computed in one pass on the first
/// query after the state changed, so a query at any `s` carries the frame
/// from the node before it (at most one element), not from `s = 0`: a
/// node's query is O(1), all of them O(N). A mutex, because queries take
/// `&self` and a model is `Sync`; every call that can move the axis or the
/// base frame marks it stale ([`NodeNormals::invalidate`]). A copy starts stale.
#[derive(Default)]
pub(super) struct NodeNormals(Mutex<(bool, Vec<Vector3<f64>>)>);

impl Clone for NodeNormals {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl std::fmt::Debug for NodeNormals {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("NodeNormals")
    }
}

impl NodeNormals {
    /// The state changed: recompute on the next query.
    pub(super) fn invalidate(&mut self) {
        self.0.get_mut().unwrap_or_else(|e| e.into_inner()).0 = false;
    }
}

/// Transport steps per element (each the smallest rotation between
/// successive directors: parallel transport along the sphere's geodesic,
/// second order in the step).
const STEPS_PER_ELEMENT: usize = 16;

/// The basis' values and first derivatives (in `ξ`) at the sub-steps
/// `ξ = k / STEPS_PER_ELEMENT`, `k = 0 ..= STEPS_PER_ELEMENT`.
fn sub_step_basis() -> &'static [([f64; 6], [f64; 6]); STEPS_PER_ELEMENT + 1] {
    static TABLE: OnceLock<[([f64; 6], [f64; 6]); STEPS_PER_ELEMENT + 1]> = OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|k| {
            let b = crate::basis::evaluate(k as f64 / STEPS_PER_ELEMENT as f64);
            (b.value, b.d1)
        })
    })
}

impl RodTube {
    /// Axis point and unit director at arc length `s ∈ [0, L]`.
    fn point_director(&self, s: f64) -> (Vector3<f64>, Vector3<f64>) {
        let s = s.clamp(0.0, self.beam.length);
        let e = ((s / self.h) as usize).min(self.beam.elements - 1);
        let xi = ((s - e as f64 * self.h) / self.h).clamp(0.0, 1.0);
        let p = self.field_rows(&self.x, 0, e, xi)[0];
        let n = self.field_rows(&self.x, 1, e, xi)[0];
        (p, n.normalize())
    }

    /// Point, unit director and transported normal at `s`: carried from the
    /// node at or before `s` (allocation-free after the first query).
    pub(super) fn bishop_at(&self, s: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let s = s.clamp(0.0, self.beam.length);
        let j = ((s / self.h) as usize).min(self.beam.elements);
        let s0 = j as f64 * self.h;
        let mut r = {
            let mut cache = self.normals.0.lock().unwrap_or_else(|e| e.into_inner());
            let (valid, normals) = &mut *cache;
            if !*valid {
                self.transport_to_nodes(normals);
                *valid = true;
            }
            normals[j]
        };
        let (mut p, mut d) = self.point_director(s0);
        let steps = (((s - s0) / self.h) * STEPS_PER_ELEMENT as f64).ceil() as usize;
        for i in 1..=steps {
            let (p1, d1) = self.point_director(s0 + (s - s0) * i as f64 / steps as f64);
            r = carry(r, d, d1);
            (p, d) = (p1, d1);
        }
        (p, d, r)
    }

    /// The transported normal at every node, one pass from the base frame
    /// (the directors at the sub-steps from a table of the basis there: a
    /// twisted rod's steps transport it at every iteration).
    fn transport_to_nodes(&self, out: &mut Vec<Vector3<f64>>) {
        let nodes = self.beam.elements + 1;
        out.resize(nodes, Vector3::zeros());
        let table = sub_step_basis();
        let (_, mut d) = self.point_director(0.0);
        let mut r = self.base * Vector3::x();
        out[0] = r;
        let h = self.h;
        for (j, slot) in out.iter_mut().enumerate().skip(1) {
            let e = j - 1;
            let rows: [Vector3<f64>; 6] = std::array::from_fn(|k| {
                let (node, kk) = (e + k / 3, k % 3);
                let row = if self.lay.kirchhoff {
                    self.lay.axis(node, kk)
                } else {
                    self.lay.director(node, kk)
                };
                Vector3::from(self.x[row])
            });
            for (values, slopes) in &table[1..] {
                // The Kirchhoff rod's director is `p'`; the Cosserat rod's `n`.
                let weights = if self.lay.kirchhoff { slopes } else { values };
                let n: Vector3<f64> = (0..6).map(|k| rows[k] * weights[k]).sum();
                let d1 = if self.lay.kirchhoff { n / h } else { n }.normalize();
                r = carry(r, d, d1);
                d = d1;
            }
            *slot = r;
        }
    }

    /// The section's frame at `s`: Bishop frame turned by `φ(s)`.
    pub(super) fn material_frame_at(&self, s: f64) -> Rotation3<f64> {
        let (_, d, r) = self.bishop_at(s);
        frame_with_twist(d, r, self.twist_at(s).unwrap_or(0.0))
    }

    /// Equally spaced sections from `s = 0` to `L`, one transport pass
    /// (sub-stepped to the resolution of [`RodTube::bishop_at`]).
    pub(super) fn sample_frames_rod(&self, out: &mut [FrameSample]) {
        let m = out.len();
        let l = self.beam.length;
        let (mut p, mut d) = self.point_director(0.0);
        let mut r = self.base * Vector3::x();
        let mut s_prev = 0.0;
        for (i, sample) in out.iter_mut().enumerate() {
            let s = if m > 1 {
                l * i as f64 / (m - 1) as f64
            } else {
                0.0
            };
            let steps = (((s - s_prev) / self.h) * STEPS_PER_ELEMENT as f64).ceil() as usize;
            for k in 1..=steps {
                let (p1, d1) = self.point_director(s_prev + (s - s_prev) * k as f64 / steps as f64);
                r = carry(r, d, d1);
                (p, d) = (p1, d1);
            }
            s_prev = s;
            *sample = FrameSample {
                s,
                position: p,
                frame: frame_with_twist(d, r, self.twist_at(s).unwrap_or(0.0)),
            };
        }
    }
}
