//! The twist–bending coupling: the twist moment `GJ φ'` pulling on the
//! director's curve through the transported frame's holonomy, which makes
//! a twisted rod buckle (Greenhill) and a slack twisted cable loop.

use super::RodTube;
use crate::Field;
use crate::error::{Result, TubeError};
use nalgebra::{Matrix3, Vector3};

impl RodTube {
    /// Whether the twist can carry a moment: two supports holding the
    /// section's turn, or a twisting load (one holder alone leaves the
    /// static twist uniform, `φ' = 0`).
    pub(super) fn twist_couples(&self) -> bool {
        let holders = self
            .supports
            .iter()
            .filter(|s| s.holds.holds(Field::Rotation))
            .count();
        self.rigidities.gj > 0.0
            && (holders >= 2 || !self.torques.is_empty() || self.torque_density != Vector3::zeros())
    }

    /// The nodes `(a, b)`, `a < b`, of exactly two holders of the section's
    /// turn with no twisting load: the twist between them is linear in
    /// their targets. (No allocation: a step asks at every iteration.)
    fn twisted_span(&self) -> Option<(usize, usize)> {
        if !self.torques.is_empty() || self.torque_density != Vector3::zeros() {
            return None;
        }
        let mut holders = self
            .supports
            .iter()
            .filter(|s| s.holds.holds(Field::Rotation))
            .map(|s| s.node);
        let (a, b) = (holders.next()?, holders.next()?);
        if holders.next().is_some() {
            return None;
        }
        (a != b).then_some((a.min(b), a.max(b)))
    }

    /// `GJ φ'` at every quadrature point from the twist's rows \[N·m\].
    pub(super) fn refresh_twist_moment(&mut self) {
        let (gj, nq) = (self.rigidities.gj, self.quad.len());
        if !self.twist_couples() {
            self.twist_moment.iter_mut().for_each(|m| *m = 0.0);
            return;
        }
        for e in 0..self.beam.elements {
            for (q, qp) in self.quad.iter().enumerate() {
                let dphi: f64 = (0..6).map(|k| qp.d1[k] * self.twist.x[3 * e + k][0]).sum();
                self.twist_moment[e * nq + q] = gj * dphi;
            }
        }
    }

    /// `GJ φ'` at every quadrature point of the mean of the twist's rows
    /// and `end` \[N·m\] (the step's middle).
    fn mean_twist_moment(&mut self, end: &[[f64; 1]]) {
        let (gj, nq) = (self.rigidities.gj, self.quad.len());
        for e in 0..self.beam.elements {
            for (q, qp) in self.quad.iter().enumerate() {
                let dphi: f64 = (0..6)
                    .map(|k| qp.d1[k] * 0.5 * (self.twist.x[3 * e + k][0] + end[3 * e + k][0]))
                    .sum();
                self.twist_moment[e * nq + q] = gj * dphi;
            }
        }
    }

    /// In a step: the twist the step would end at with the iterate's axis
    /// (its holders' targets from the iterate's transported frame, its
    /// twisting loads at the iterate's directors), and the moment at the
    /// step's middle from it and the start's. The coupling is implicit, as
    /// the midpoint rule is: taken from the step's start alone, a twisted
    /// rod welded tip to tip to another grew an oscillation.
    pub(super) fn couple_step_twist(&mut self) -> Result<()> {
        self.twist_gradient_weight = 0.0;
        if !self.twist_couples() {
            return Ok(());
        }
        if let Some((a, b)) = self.twisted_span() {
            self.twist_span = (a, b);
            self.twist_gradient_weight = 0.5 * self.rigidities.gj / ((b - a) as f64 * self.h);
            self.twist_gradient.fill(0.0);
        }
        let base = self.base;
        self.normals.invalidate();
        self.transport_base();
        self.update_twist_loads();
        self.update_twist_targets();
        let mut end = std::mem::take(&mut self.twist_trial);
        end.resize(self.twist.x.len(), [0.0]);
        let finite = self.twist.trial_end(&mut end);
        self.base = base;
        self.normals.invalidate();
        if !finite {
            self.twist_trial = end;
            return Err(TubeError::Diverged { step: self.steps });
        }
        self.mean_twist_moment(&end);
        self.twist_trial = end;
        Ok(())
    }

    /// The work the twist moment did on the axis and director over the
    /// step just taken \[J\], `-Σ w h g(ȳ)·Δn` (`g` the coupling's force at
    /// the mean strain; the strains at the step's end in `strain`, at its
    /// start in `trial_strain`, as `midpoint_with` leaves them): what the
    /// step's energy checks let the axis gain from the twist.
    pub(super) fn coupling_work(&self) -> f64 {
        let (nq, h) = (self.quad.len(), self.h);
        let slot = if self.lay.kirchhoff { 0 } else { 1 };
        let mut work = 0.0;
        for e in 0..self.beam.elements {
            for (q, qp) in self.quad.iter().enumerate() {
                let idx = e * nq + q;
                let moment = self.twist_moment[idx];
                if moment == 0.0 {
                    continue;
                }
                let (y1, y0) = (&self.strain[idx], &self.trial_strain[idx]);
                let mid: [Vector3<f64>; 3] = [0, 1, 2].map(|i| (y0[i] + y1[i]) * 0.5);
                let (g, _) = twist_coupling(moment, &self.lay.director_of(&mid), &mid[2]);
                work -= qp.weight * h * g.dot(&(y1[slot] - y0[slot]));
            }
        }
        work
    }

    /// Statics, two holders of the section's turn and no twisting load:
    /// the twist energy at its equilibrium is `GJ/(2ℓ) (Δψ - Θ)²` (`ℓ` the
    /// arc length between the holders, `Δψ` the transported frame's turn
    /// between them, `Θ` the holders'), whose Hessian in the axis and
    /// director rows is the coupling's `M ∂²Δψ` (in the tangent) plus
    /// `(GJ/ℓ) c cᵀ` with `c = ∂Δψ/∂x`, which no band holds. Returns `c`
    /// (held rows zero) and `GJ/ℓ`, for the static tangent's inertia
    /// (`leave_unstable_equilibria`); at the evaluated iterate, which it
    /// evaluates again.
    pub(super) fn twist_stiffening(&mut self) -> Result<Option<(Vec<f64>, f64)>> {
        let Some((a, b)) = self.twisted_span().filter(|_| self.twist_couples()) else {
            return Ok(None);
        };
        // `c` assembled with the coupling (`twist_gradient`), one evaluation.
        let mode = super::step::Mode::Static { lambda: 1.0 };
        let arc = (b - a) as f64 * self.h;
        self.twist_span = (a, b);
        self.twist_gradient_weight = 0.5 * self.rigidities.gj / arc;
        self.twist_gradient.fill(0.0);
        let evaluated = self.evaluate_through(mode, false, RodTube::evaluate_at);
        self.twist_gradient_weight = 0.0;
        evaluated?;
        let mut c = self.twist_gradient.clone();
        self.for_held(|i| c[i] = 0.0);
        Ok(Some((c, self.rigidities.gj / arc)))
    }

    /// Statics: the twist solved again at the iterate (its holders'
    /// targets from the iterate's transported frame) and its moment taken
    /// from it, so that the axis' residual is the gradient of the energy
    /// with the twist at its own equilibrium (`static_energy`, which a
    /// descent from an unstable equilibrium must lower: the twisted rod's
    /// buckling releases twist energy). The twist is linear and its
    /// factorisation kept: a band solve and a transport of the frame.
    pub(super) fn couple_static_twist(&mut self) -> Result<()> {
        self.twist_gradient_weight = 0.0;
        if !self.twist_couples() {
            return Ok(());
        }
        self.normals.invalidate();
        self.update_twist_loads();
        self.update_twist_targets();
        self.solve_static_twist()?;
        self.refresh_twist_moment();
        Ok(())
    }
}

/// The twist moment `M = GJ φ'` \[N·m\] acting on the curve of the
/// director `n` (unnormalised; the Kirchhoff rod's `p'`) with `m = n'`:
/// the generalised force `M (n × m)/|n|³` on `n` (none on `m`), and the
/// symmetric part of its derivative as `[nn, nm]` blocks (the `mn` one
/// the transpose of `nm`). The sign is the twist's convention, `φ` turning
/// the section about `d` right-handedly.
///
/// The section's frame is the director's parallel transport turned by
/// `φ`; where a support or a load holds the section's turn further along,
/// a change `δd` of the director's curve turns the transported frame
/// there by `∫ (d × d')·δd ds` (the holonomy's variation, with `d` unit:
/// `(d × d')·δd = (n × m)·δn/|n|³`), which the twist `φ` must take up:
/// the twist energy's `δ(½ GJ ∫ φ'²)` is `M` times that. This is the
/// coupling that makes a twisted rod buckle (Greenhill) and a slack
/// twisted cable loop. The derivative's antisymmetric part integrates to
/// boundary terms (zero where the director is held); its symmetric part
/// gives the straight twisted rod's tangent `M δn·(d × δm)` and so its
/// inertia at the critical moment.
pub(super) fn twist_coupling(
    moment: f64,
    n: &Vector3<f64>,
    m: &Vector3<f64>,
) -> (Vector3<f64>, [Matrix3<f64>; 2]) {
    let l2 = n.norm_squared();
    let l = l2.sqrt();
    let (i3, i5) = (1.0 / (l2 * l), 1.0 / (l2 * l2 * l));
    let nxm = n.cross(m);
    let g = nxm * (moment * i3);
    let outer = nxm * n.transpose();
    let knn = (outer + outer.transpose()) * (-1.5 * moment * i5);
    let knm = n.cross_matrix() * (0.5 * moment * i3);
    (g, [knn, knm])
}

#[cfg(test)]
mod tests {
    use super::super::step::Mode;
    use super::super::tests::{perturb, soft};
    use super::*;
    use crate::beam::BeamTheory;
    use crate::geometry::along_x_frame;
    use crate::model::{NodeDofs, TubeModel};
    use crate::{RodOptions, Support};

    /// The soft rod clamped at both ends (16 elements), of `theory`.
    fn clamped_clamped(theory: BeamTheory, options: RodOptions) -> RodTube {
        let mut beam = soft(16);
        beam.theory = theory;
        beam.supports = vec![Support::fixed(0), Support::fixed(16)];
        RodTube::with_options(beam, options).unwrap()
    }

    /// Turn the far clamp to `angle` \[rad\] about the axis in static solves
    /// a radian at most apart (a holder's twist target is unwrapped to the
    /// nearest turn of the twist it has).
    fn twist_statically(rod: &mut RodTube, from: f64, angle: f64) {
        let axis = along_x_frame() * Vector3::z();
        let steps = ((angle - from).abs().ceil() as usize).max(1);
        for k in 1..=steps {
            let a = from + (angle - from) * k as f64 / steps as f64;
            let dofs = NodeDofs {
                value: axis * a,
                ..Default::default()
            };
            rod.prescribe(16, Field::Rotation, dofs).unwrap();
            rod.solve_static().unwrap();
        }
    }

    const RODS: [(BeamTheory, bool); 3] = [
        (BeamTheory::Timoshenko, false),
        (BeamTheory::EulerBernoulli, false),
        (BeamTheory::EulerBernoulli, true),
    ];

    fn options(cable: bool) -> RodOptions {
        if cable {
            RodOptions::real_time()
        } else {
            RodOptions::default()
        }
    }

    /// The coupling force is the derivative of the twist energy through
    /// the transported frame: on a bent, twisted rod, the residual's change
    /// by the coupling (with and without the twist moment) against central
    /// differences of the twist energy at its equilibrium with the axis
    /// (`couple_static_twist`), per row, relative to the largest.
    #[test]
    fn the_coupling_is_the_derivative_of_the_twist_energy() {
        for (theory, cable) in RODS {
            let mut rod = clamped_clamped(theory, options(cable));
            twist_statically(&mut rod, 0.0, 3.0);
            // Directors tilted by up to 0.02 rad from node to node (the
            // Kirchhoff rod's are its slopes, `h p'` rows: 1/h times less).
            let tilt = if rod.lay.kirchhoff {
                0.02 * rod.h
            } else {
                0.02
            };
            perturb(&mut rod, 21, tilt, &[1, 2]);
            let mode = Mode::Static { lambda: 1.0 };
            rod.evaluate(mode, false).unwrap();
            let coupled = rod.scratch.res.clone();
            rod.twist_moment.fill(0.0);
            rod.evaluate_through(mode, false, RodTube::evaluate_at)
                .unwrap();
            let force: Vec<f64> = coupled
                .iter()
                .zip(&rod.scratch.res)
                .map(|(a, b)| a - b)
                .collect();
            let scale = force.iter().fold(0.0_f64, |m, r| m.max(r.abs()));
            let mut held = vec![false; force.len()];
            rod.for_held(|i| held[i] = true);
            let mut worst: f64 = 0.0;
            for i in (0..force.len()).filter(|&i| !held[i]) {
                let e = 1e-6;
                let mut energy = |d: f64| {
                    rod.x.as_flattened_mut()[i] += d;
                    rod.couple_static_twist().unwrap();
                    let en = rod.twist.total_energy() - rod.twist.load_work();
                    rod.x.as_flattened_mut()[i] -= d;
                    en
                };
                let fd = -(energy(e) - energy(-e)) / (2.0 * e);
                worst = worst.max((fd - force[i]).abs() / scale);
            }
            // What is left is the transported frame's own error, second
            // order in its sub-steps (16 an element: 4e-3 and 7e-3; 64:
            // 2.5e-4 and 4e-4).
            assert!(worst < 1e-2, "{theory:?} cable {cable}: worst {worst:e}");
        }
    }

    /// Greenhill: a rod clamped at both ends, twisted by turning one clamp
    /// about the axis, buckles when the twist moment `M = GJ Θ/L` reaches
    /// `μ EI/L` with `μ` the first root of `tan(μ/2) = μ/2`. (Linearised,
    /// `EI w'''' - i M w''' = 0` for `w = u + i v`, so `w = c₀ + c₁ s +
    /// c₂ s² + c₃ e^{iμs/L}`, and the four clamped conditions have a
    /// solution where `(1 - e^{iμ}) + (iμ/2)(1 + e^{iμ}) = 0`, i.e.
    /// `tan(μ/2) = μ/2`: `μ = 8.9868`, 2.86π.) Every rod, 16 elements: at
    /// 0.99 of it the rod stays straight and its tangent has no negative
    /// pivot; at 1.01 it has left the straight state for a stable buckled
    /// one.
    #[test]
    fn a_rod_twisted_past_greenhills_moment_buckles() {
        // The first root of tan(x) = x past π, by bisection.
        let (mut lo, mut hi) = (
            std::f64::consts::PI + 1e-9,
            1.5 * std::f64::consts::PI - 1e-9,
        );
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if mid.tan() < mid {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let mu = lo + hi;
        assert!((mu - 8.9868).abs() < 1e-4, "{mu}");
        for (theory, cable) in RODS {
            let probe = clamped_clamped(theory, options(cable));
            let r = probe.rigidities();
            let critical = mu * r.ei / r.gj; // Θ at the critical moment [rad]
            for ratio in [0.99, 1.01] {
                let mut rod = clamped_clamped(theory, options(cable));
                twist_statically(&mut rod, 0.0, ratio * critical);
                let mut lateral: f64 = 0.0;
                for k in 0..=32 {
                    let p = rod.position_at(k as f64 / 32.0).unwrap();
                    lateral = lateral.max((p.y * p.y + p.z * p.z).sqrt());
                }
                let name = format!("{theory:?} cable {cable} ×{ratio}");
                assert_eq!(rod.unstable_directions(), 0, "{name}");
                if ratio < 1.0 {
                    assert!(lateral < 1e-9, "{name}: {lateral:e} m off the axis");
                } else {
                    assert!(lateral > 1e-4, "{name}: {lateral:e} m off the axis");
                }
            }
        }
    }
}

#[cfg(test)]
mod tests_loop {
    use super::super::tests::{G, soft};
    use super::*;
    use crate::beam::BeamTheory;
    use crate::geometry::along_x_frame;
    use crate::model::{NodeDofs, TubeModel};
    use crate::{Newmark, RodOptions, Support};

    /// A slack cable twisted between its clamps forms a loop: the soft rod
    /// (1 m, 8 elements) clamped at both ends, its far clamp brought to
    /// 0.3 m in 2 s (it buckles), then turned one and a half turns about
    /// the axis in 4 s and held 3 s, at 60 Hz. The clamps' turn `Θ` splits
    /// into the twist `Δφ` and the transported frame's turn between the
    /// clamps, `2π Wr` (Călugăreanu–White–Fuller): without the coupling
    /// the shape would not answer the twist and `Wr` would stay at the
    /// buckled arc's 0; a loop takes about a turn out of the twist
    /// (measured: 1.18 of the 1.5 turns), every rod, without passing
    /// through itself.
    #[test]
    fn a_slack_twisted_cable_forms_a_loop() {
        let rods = [
            (BeamTheory::Timoshenko, RodOptions::default()),
            (BeamTheory::EulerBernoulli, RodOptions::default()),
            (BeamTheory::EulerBernoulli, RodOptions::real_time()),
        ];
        for (theory, options) in rods {
            let mut beam = soft(8);
            beam.theory = theory;
            beam.supports = vec![Support::fixed(0), Support::fixed(8)];
            beam.newmark = Newmark::average_acceleration(1.0 / 60.0);
            beam.material.mass_damping = 2.0;
            let mut rod = RodTube::with_options(beam, options).unwrap();
            // A hundredth of gravity: it picks the side the compressed rod
            // buckles to, and leaves the sag's tension below the twist's.
            rod.set_gravity(Vector3::new(0.0, 0.0, -0.01 * G)).unwrap();
            let axis = along_x_frame() * Vector3::z();
            let turns = 1.5;
            let total = turns * std::f64::consts::TAU;
            let dt = 1.0 / 60.0;
            let mut closest = f64::INFINITY;
            for k in 1..=540 {
                let t = k as f64 * dt;
                let close = (t / 2.0).min(1.0);
                let turn = ((t - 2.0) / 4.0).clamp(0.0, 1.0) * total;
                let at = NodeDofs {
                    value: Vector3::new(-0.7 * close, 0.0, 0.0),
                    ..Default::default()
                };
                rod.prescribe(8, Field::Position, at).unwrap();
                let turned = NodeDofs {
                    value: axis * turn,
                    ..Default::default()
                };
                rod.prescribe(8, Field::Rotation, turned).unwrap();
                rod.step()
                    .unwrap_or_else(|e| panic!("{theory:?} {:?} step {k}: {e}", options.bending));
                // Not through itself: sections more than 0.2 m apart along
                // the rod stay apart (there is no self-contact: in the snap
                // into the loop their centres come within 1.05 cm, about a
                // diameter, then part to 8.5 cm).
                let points: Vec<Vector3<f64>> = (0..=40)
                    .map(|i| rod.position_at(i as f64 / 40.0).unwrap())
                    .collect();
                for i in 0..points.len() {
                    for j in i + 8..points.len() {
                        closest = closest.min((points[i] - points[j]).norm());
                    }
                }
            }
            let twist = rod.twist_at(1.0).unwrap() - rod.twist_at(0.0).unwrap();
            let writhe = (total - twist) / std::f64::consts::TAU;
            let name = format!("{theory:?} {:?}", options.bending);
            assert!((0.8..1.5).contains(&writhe), "{name}: writhe {writhe}");
            assert!(closest > 0.005, "{name}: through itself ({closest} m)");
        }
    }
}
