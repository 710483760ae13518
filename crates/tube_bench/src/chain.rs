//! The baseline a Bevy user would build instead of a tube: a chain of rapier
//! rigid bodies (capsules) joined by spherical joints whose angular motors
//! are springs set from the beam's rigidities, stepped by rapier3d itself
//! (the version bevy_rapier3d 0.36 pins), f32 as rapier is.
//!
//! `N` capsules of length `ℓ = L/N` along +x, each of mass `ρ A ℓ` (the
//! collider's density is set so the capsule, caps included, has exactly the
//! beam's mass); joints at the segment ends with `ForceBased` angular motors
//! of stiffness `EI/ℓ` (bending, both axes) and `GJ/ℓ` (twist) between
//! segments, twice that at the clamp (its spring spans half a segment), and
//! no motor damping: the bodies carry the same mass-proportional damping as
//! the tube (`linear_damping = angular_damping = α`). Sleeping is off (the
//! load is tiny); rapier's defaults otherwise (4 solver iterations).

use rapier3d::prelude::*;

/// The cantilever both sides run: geometry, material and load \[SI\].
#[derive(Clone, Copy, Debug)]
pub struct Cantilever {
    pub length: f64,
    pub radius: f64,
    pub youngs_modulus: f64,
    pub shear_modulus: f64,
    pub density: f64,
    /// Gravity along -y \[m/s²\].
    pub gravity: f64,
    /// Mass-proportional damping `α` \[1/s\].
    pub damping: f64,
}

impl Cantilever {
    /// The peer benchmark's rod (L = 1 m, r = 1 cm, E = 1e6 Pa, ν = 0.5,
    /// ρ = 1000 kg/m³) with gravity scaled so the Euler-Bernoulli tip
    /// deflection is 1 cm (`q L⁴ / 8EI = 0.01`), damped about critically for
    /// its first mode (`α = 2 ω₁`).
    pub fn peer() -> Self {
        let (l, r, e, rho) = (1.0, 0.01, 1e6, 1000.0);
        let (a, i) = (
            std::f64::consts::PI * r * r,
            std::f64::consts::FRAC_PI_4 * r.powi(4),
        );
        let g = 0.01 * 8.0 * e * i / (rho * a * l.powi(4));
        let omega1 = 1.875_104_07_f64.powi(2) * (e * i / (rho * a * l.powi(4))).sqrt();
        Self {
            length: l,
            radius: r,
            youngs_modulus: e,
            shear_modulus: e / 3.0,
            density: rho,
            gravity: g,
            damping: 2.0 * omega1,
        }
    }

    pub fn area(&self) -> f64 {
        std::f64::consts::PI * self.radius * self.radius
    }

    pub fn second_moment(&self) -> f64 {
        std::f64::consts::FRAC_PI_4 * self.radius.powi(4)
    }
}

/// A capsule chain clamped at the origin (see the module docs).
pub struct CapsuleChain {
    segments: usize,
    segment: f32,
    gravity: Vector,
    params: IntegrationParameters,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    ccd: CCDSolver,
    handles: Vec<RigidBodyHandle>,
}

impl CapsuleChain {
    pub fn new(c: &Cantilever, segments: usize, dt: f64) -> Self {
        let l = c.length / segments as f64;
        let r = c.radius;
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut joints = ImpulseJointSet::new();
        let capsule_volume =
            std::f64::consts::PI * r * r * l + 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        let density = (c.density * c.area() * l / capsule_volume) as f32;
        let (ei, gj) = (
            c.youngs_modulus * c.second_moment(),
            c.shear_modulus * 2.0 * c.second_moment(),
        );
        let ground = bodies.insert(RigidBodyBuilder::fixed().build());
        let mut handles = Vec::with_capacity(segments);
        let mut prev = ground;
        for k in 0..segments {
            let body = RigidBodyBuilder::dynamic()
                .translation(Vector::new(((k as f64 + 0.5) * l) as f32, 0.0, 0.0))
                .linear_damping(c.damping as f32)
                .angular_damping(c.damping as f32)
                .can_sleep(false)
                .build();
            let h = bodies.insert(body);
            colliders.insert_with_parent(
                ColliderBuilder::capsule_x((0.5 * l) as f32, r as f32)
                    .density(density)
                    // Overlapping neighbours must not push apart: no self-contacts.
                    .collision_groups(InteractionGroups::none())
                    .build(),
                h,
                &mut bodies,
            );
            // The clamp's spring spans half a segment: twice the stiffness.
            let span = if k == 0 { 0.5 * l } else { l };
            let (kb, kt) = ((ei / span) as f32, (gj / span) as f32);
            let anchor1 = if k == 0 { 0.0 } else { (0.5 * l) as f32 };
            let mut joint = SphericalJointBuilder::new()
                .contacts_enabled(false)
                .local_anchor1(Vector::new(anchor1, 0.0, 0.0))
                .local_anchor2(Vector::new(-(0.5 * l) as f32, 0.0, 0.0));
            for (axis, stiffness) in [
                (JointAxis::AngX, kt),
                (JointAxis::AngY, kb),
                (JointAxis::AngZ, kb),
            ] {
                joint = joint
                    .motor_model(axis, MotorModel::ForceBased)
                    .motor_position(axis, 0.0, stiffness, 0.0);
            }
            joints.insert(prev, h, joint, true);
            handles.push(h);
            prev = h;
        }
        let params = IntegrationParameters {
            dt: dt as f32,
            ..IntegrationParameters::default()
        };
        Self {
            segments,
            segment: l as f32,
            gravity: Vector::new(0.0, -(c.gravity as f32), 0.0),
            params,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: DefaultBroadPhase::new(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            joints,
            multibody_joints: MultibodyJointSet::new(),
            ccd: CCDSolver::new(),
            handles,
        }
    }

    pub fn segments(&self) -> usize {
        self.segments
    }

    /// One rapier step.
    pub fn step(&mut self) {
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.joints,
            &mut self.multibody_joints,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    /// The free end's position \[m\]: the last capsule's far end.
    pub fn tip(&self) -> [f64; 3] {
        let b = &self.bodies[*self.handles.last().unwrap()];
        let p = b.translation() + b.rotation() * Vector::new(0.5 * self.segment, 0.0, 0.0);
        [p.x as f64, p.y as f64, p.z as f64]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fine_chain_sags_near_the_beam_formula() {
        // Independent truth: Euler-Bernoulli q L⁴/8EI = 1 cm by construction.
        // A 20-segment chain, damped, settles within 2 % of it (the chain's
        // discretisation error; the tube's is 1e-9).
        let c = Cantilever::peer();
        let mut chain = CapsuleChain::new(&c, 20, 1e-2);
        for _ in 0..3000 {
            chain.step();
        }
        let tip = chain.tip();
        assert!((-tip[1] - 0.01).abs() < 2e-4, "tip {tip:?}");
    }
}
