//! The stiff modes' velocity at the end of a step.
//!
//! The midpoint rule is not L-stable: a mode with `ω dt ≫ 1` that the
//! controlled dissipation damps stops moving (its position decays by
//! `(χ - 1)/(χ + 1)` a step), but its end-of-step velocity
//! `v₁ = 2 (x₁ - x₀)/dt - v₀` only changes sign, `v₁ ≈ -v₀`, and goes on
//! doing so. A cable at rest between posts then reports speeds of
//! millimetres a second long after it stopped, and its ends' forces ring
//! by the force `~ m v/dt` this velocity's momentum exerts each step. An
//! overdamped stiff mode has no velocity.
//!
//! So a step with controlled dissipation (`χ > 0`) ends with a high-pass
//! filter of the velocity through the dissipation's metric at the step's
//! end sections, `D = Σ Bᵀ H_R B` (`RodOptions::dissipation`; with the
//! isotropic bending's strain slots): `A = (M + κ D)⁻¹ κ D`,
//! `κ = dt²/4`, and `v ← v - min(1, χ/2) A² v`. A mode of `D` with
//! frequency `ω` loses `(κω²/(1 + κω²))²` of its velocity a run: 85 % at
//! `ω dt` = 6.8, 4 % at 1, 5e-4 at 0.3, so what the step resolves keeps
//! its motion. `D` is zero on a translation and on the turn of a
//! straight, unsheared section (and nearly so on a bent one: `H_R` is the
//! rest Hessian turned, not the Hessian there), so rigid motion keeps its
//! velocity and `rᵀ M A w = κ (D r)ᵀ w` leaves the momenta alone; `A` is
//! self-adjoint in `M` with its eigenvalues in
//! `[0, 1)`, so the kinetic energy only falls. It runs every
//! `FILTER_EVERY` steps (an assembly and factorisation of `M + κ D` and
//! two solves each time, where `χ > 0`).

use super::RodTube;
use crate::banded::SymBand;
use crate::error::Result;
use crate::geometry::smallest_turn;
use nalgebra::Matrix3;

/// Every how many steps the filter runs: each run takes 85 % of a stiff
/// mode's ringing velocity (and of what the steps since added), at an
/// eighth of the cost of running it every step.
pub(super) const FILTER_EVERY: u64 = 8;

/// `local += d1 d1ᵀ ⊗ hr` over the six axis rows of a Kirchhoff element
/// (the lower triangle and diagonal blocks, as `scatter` reads them).
fn add_slope_block(local: &mut [[f64; 36]; 36], d1: &[f64; 6], hr: &Matrix3<f64>) {
    for l in 0..6 {
        for k in 0..=l {
            let b = hr * (d1[l] * d1[k]);
            for c in 0..3 {
                for d in 0..3 {
                    local[3 * l + c][3 * k + d] += b[(c, d)];
                }
            }
        }
    }
}

impl RodTube {
    /// The filter of the module docs after a step of `dt` \[s\] (the state
    /// at the step's end).
    pub(super) fn settle_stiff_velocity(&mut self, dt: f64) {
        let share = (0.5 * self.options.dissipation).min(1.0);
        if share <= 0.0 {
            return;
        }
        let kappa = 0.25 * dt * dt;
        if self.factor_filter(kappa).is_err() {
            // Not positive definite (no mass on some rows): nothing to filter by.
            return;
        }
        let mut w = std::mem::take(&mut self.scratch.tmp);
        let mut force = std::mem::take(&mut self.scratch.dx);
        w.copy_from_slice(self.v.as_flattened());
        for _ in 0..2 {
            self.scratch.filter_metric.mul_vec(&w, &mut force);
            self.for_held(|i| force[i] = 0.0);
            self.scratch.filter_factor.solve_in_place(&mut force);
            w.iter_mut().zip(&force).for_each(|(w, f)| *w = kappa * f);
        }
        // A filter that went wrong (a nearly singular factor) leaves the
        // velocity as the step made it.
        if w.iter().all(|g| g.is_finite()) {
            let v = self.v.as_flattened_mut();
            v.iter_mut().zip(&w).for_each(|(v, g)| *v -= share * g);
        }
        self.scratch.tmp = w;
        self.scratch.dx = force;
    }

    /// Assemble `D` at the end sections (`filter_metric`) and factor
    /// `M + κ D` with the held rows identity.
    fn factor_filter(&mut self, kappa: f64) -> Result<()> {
        let mut metric = std::mem::replace(&mut self.scratch.filter_metric, SymBand::zeros(0, 0));
        metric.fill_zero();
        let nq = self.quad.len();
        let mut local = [[0.0_f64; 36]; 36];
        let size = 6 * self.lay.per_node();
        let rest = &self.rest_hessian.blocks;
        // The isotropic bending's block is `EI` times the identity at every
        // section: its part of `D` is the constant `K_b`, and each point
        // adds only its stretch, a rank-one block on the axis' slopes.
        let isotropic = self.bending.as_ref().filter(|_| self.density.isotropic);
        if let Some(b) = isotropic {
            metric.copy_from(b.flat());
        }
        for e in 0..self.beam.elements {
            local
                .iter_mut()
                .take(size)
                .for_each(|r| r[..size].fill(0.0));
            for (q, qp) in self.quad.iter().enumerate() {
                let y1 = &self.strain[e * nq + q];
                let r = smallest_turn(&self.rest_tangent, &self.lay.director_of(y1)).into_inner();
                let wh = qp.weight * self.h;
                if isotropic.is_some() {
                    let hr = r * rest[0][0] * r.transpose() * wh;
                    add_slope_block(&mut local, &qp.d1, &hr);
                    continue;
                }
                let mut blocks = [[Matrix3::zeros(); 3]; 3];
                for &(a, b) in &self.metric_blocks {
                    blocks[a][b] = r * rest[a][b] * r.transpose() * wh;
                }
                let shape = super::assemble::ElementShape::at(self.lay, &qp.value, &qp.d1, &qp.d2);
                shape.accumulate(&mut local, &blocks);
            }
            super::assemble::scatter(&mut metric, self.lay, e, &local);
        }
        let mut band = std::mem::replace(&mut self.scratch.filter_band, SymBand::zeros(0, 0));
        band.copy_from(&self.mass);
        band.add_scaled(&metric, kappa);
        self.for_held(|i| band.hold(i));
        self.scratch.filter_metric = metric;
        self.scratch.filter_band = band;
        self.scratch
            .filter_factor
            .refactor(&self.scratch.filter_band, "M + κD", false)
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests_kirchhoff::{invariants_of, spinning_rod};
    use super::super::{RodBending, RodOptions, RodSolver, RodTube};
    use crate::Field;
    use crate::beam::BeamTheory;
    use crate::model::TubeModel;
    use crate::spec::{Material, TubeSpec};
    use nalgebra::Vector3;

    /// A circular arc of `length` \[m\] hanging between two points `span`
    /// apart on the x axis, sampled at 65 points.
    fn slack_arc(length: f64, span: f64) -> Vec<Vector3<f64>> {
        // The half angle θ of the arc, `sin θ / θ = span / length`.
        let (mut lo, mut hi) = (1e-6, std::f64::consts::PI - 1e-6);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid.sin() / mid > span / length {
                lo = mid
            } else {
                hi = mid
            }
        }
        let theta = 0.5 * (lo + hi);
        let r = length / (2.0 * theta);
        (0..=64)
            .map(|i| {
                let a = -theta + 2.0 * theta * i as f64 / 64.0;
                Vector3::new(0.5 * span + r * a.sin(), r * (theta.cos() - a.cos()), 0.0)
            })
            .collect()
    }

    /// A 3 m climbing rope (b = 5 mm, 24 elements, the real-time cable)
    /// between two ball posts 2 m apart, started on a circular arc, under
    /// gravity, with mass damping `α` \[1/s\].
    fn rope_between_posts(alpha: f64) -> RodTube {
        let (length, n) = (3.0, 24);
        let spec = TubeSpec::cable(
            length,
            0.005,
            Material::CLIMBING_ROPE.with_damping(alpha, 0.0),
            n,
        )
        .with_supports(vec![crate::Support::ball(0), crate::Support::ball(n)]);
        let mut rod =
            RodTube::with_options(spec.beam_config().unwrap(), RodOptions::real_time()).unwrap();
        let shape = crate::shape::TubeShape::through(&slack_arc(length, 2.0), None)
            .and_then(|s| s.resized(length, crate::shape::ShapeEnd::End))
            .unwrap();
        rod.set_shape(&shape).unwrap();
        rod.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
        rod
    }

    /// The rope swings down from its arc and settles as its mass damping
    /// says, `e^(-α t/2)`: with `α` = 3/s every node's reported velocity
    /// is below 1e-4 m/s from 5 s on and the posts' force within 1e-3 of
    /// the static solve's (the rope's statics, an independent solve of the
    /// same equations without time). Without the filter the stiff modes'
    /// end velocity keeps flipping sign and this fails (docs/benchmarks.md,
    /// section 7).
    #[test]
    fn a_rope_between_posts_settles_to_its_static_hang() {
        let mut still = rope_between_posts(3.0);
        still.solve_static().unwrap();
        let (f_static, _) = still.node_load_on_support(0).unwrap();
        let mut rod = rope_between_posts(3.0);
        let dt = rod.beam.newmark.dt;
        let nodes = rod.beam.elements + 1;
        for k in 1..=(7.0 / dt) as usize {
            rod.step().unwrap();
            if k as f64 * dt < 5.0 {
                continue;
            }
            let speed = (0..nodes)
                .map(|j| rod.node_velocity(Field::Position, j).unwrap().value.norm())
                .fold(0.0, f64::max);
            let (f, _) = rod.node_load_on_support(0).unwrap();
            let off = (f - f_static).norm() / f_static.norm();
            let t = k as f64 * dt;
            assert!(speed < 1e-4, "t {t:.3} s: a node at {speed:e} m/s");
            assert!(
                off < 1e-3,
                "t {t:.3} s: post force {f:?}, static {f_static:?} ({off:e})"
            );
        }
    }

    /// The filter alone, on a free steel rod spinning at 3 rad/s with a
    /// bending wave, 30 steps in (χ = 2, each rod): linear and angular
    /// momentum to round-off, the kinetic energy down, and a rigid motion
    /// of the rod as it is (another spin and a drift) kept: `H_R`, turned
    /// from the rest state, annihilates the turn of a straight, unsheared
    /// section exactly and of a bent or sheared one nearly: less than 2e-6
    /// of it goes (docs/benchmarks.md, section 7).
    #[test]
    fn the_filter_keeps_momenta_and_rigid_motion() {
        for (theory, bending) in [
            (BeamTheory::Timoshenko, RodBending::Curvature),
            (BeamTheory::EulerBernoulli, RodBending::Curvature),
            (BeamTheory::EulerBernoulli, RodBending::Isotropic),
        ] {
            for bent in [false, true] {
                let name = format!("{theory:?} {bending:?} bent {bent}");
                let mut rod = spinning_rod(theory, bending, RodSolver::Newton, 2.0, bent);
                let dt = rod.beam.newmark.dt;
                for _ in 0..30 {
                    rod.step().unwrap();
                }
                let (_, p0, l0) = invariants_of(&rod);
                let kinetic = rod.kinetic_axis();
                rod.settle_stiff_velocity(dt);
                let (_, p1, l1) = invariants_of(&rod);
                let p_scale = rod.tube_mass() * 1.7;
                assert!((p1 - p0).norm() < 1e-13 * p_scale, "{name}: {p0} → {p1}");
                assert!((l1 - l0).norm() < 1e-13 * l0.norm(), "{name}: {l0} → {l1}");
                let rise = rod.kinetic_axis() / kinetic - 1.0;
                assert!(rise < 1e-14, "{name}: the kinetic energy rose by {rise:e}");
                // A rigid motion of the rod where it is.
                let (spin, drift) = (Vector3::new(0.3, -1.0, 2.0), Vector3::new(0.1, 0.2, -0.3));
                let per = rod.lay.per_node();
                for r in 0..rod.x.len() {
                    let along = if r % per == 0 {
                        drift
                    } else {
                        Vector3::zeros()
                    };
                    rod.v[r] = (spin.cross(&Vector3::from(rod.x[r])) + along).into();
                }
                let rigid = rod.v.clone();
                rod.settle_stiff_velocity(dt);
                let scale = rigid
                    .iter()
                    .map(|v| Vector3::from(*v).norm())
                    .fold(0.0, f64::max);
                let off = rod
                    .v
                    .iter()
                    .zip(&rigid)
                    .map(|(a, b)| (Vector3::from(*a) - Vector3::from(*b)).norm())
                    .fold(0.0, f64::max)
                    / scale;
                assert!(
                    off < 2e-6,
                    "{name}: the filter changed a rigid motion by {off:e}"
                );
            }
        }
    }
}
