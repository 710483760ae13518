//! Contacts between a tube and a rigid body, between two tubes and within
//! one tube: momentum conserved, nothing passes, no energy gained.

use super::*;
use crate::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube};
use crate::quadrature::gauss_legendre;
use crate::{Newmark, RestShape};
use nalgebra::Rotation3;

const B: f64 = 0.01;
const SECTIONS: usize = 41;

/// A free, undamped steel tube (1 m, r = 1 cm) along x through `origin`.
fn steel(origin: Vector3<f64>) -> BeamTube {
    BeamTube::new(BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: B,
        material: BeamMaterial::from_poisson(2e11, 0.3, 7800.0).unwrap(),
        elements: 8,
        rest: RestShape::straight(origin, crate::geometry::along_x_frame()),
        supports: Vec::new(),
        newmark: Newmark::average_acceleration(1e-3),
        theory: BeamTheory::Timoshenko,
    })
    .unwrap()
}

fn s_of(i: usize, n: usize, length: f64) -> f64 {
    i as f64 * length / (n - 1) as f64
}

/// `∫ ρA Ẋ ds` \[kg·m/s\] by 3-point Gauss per element (exact: Ẋ is
/// quintic).
fn momentum(t: &dyn TubeModel) -> Vector3<f64> {
    let cfg = t.spec();
    let (h, rho_a) = (cfg.element_length(), 7800.0 * std::f64::consts::PI * B * B);
    let mut p = Vector3::zeros();
    for e in 0..cfg.elements {
        for (xi, w) in gauss_legendre(3) {
            let s = (e as f64 + xi) * h;
            p += w * h * rho_a * t.field_at(Field::Position, s).unwrap().velocity;
        }
    }
    p
}

/// Ball-tube contacts (tube 0's sections against body 0, radius `r`).
fn ball_contacts(
    t: &dyn TubeModel,
    ball: &ContactBody,
    r: f64,
    before: &[Vector3<f64>],
    e: f64,
    out: &mut Vec<Contact>,
) {
    for (i, q) in before.iter().enumerate() {
        let s = s_of(i, SECTIONS, 1.0);
        let p = t.position_at(s).unwrap();
        let d = p - ball.center;
        let depth = r + B - d.norm();
        if depth > 0.0 {
            let n = d.normalize();
            let point = ball.center + r * n;
            let slip = (p - q) - ball.velocity_at(point) * 1e-3;
            out.push(
                Contact::new(s, n, depth)
                    .with_friction(0.3, slip)
                    .with_restitution(e)
                    .against(Obstacle::Body { index: 0, point }),
            );
        }
    }
}

fn sections(t: &dyn TubeModel) -> Vec<Vector3<f64>> {
    (0..SECTIONS)
        .map(|i| t.position_at(s_of(i, SECTIONS, 1.0)).unwrap())
        .collect()
}

#[test]
fn a_ball_thrown_at_a_free_tube_conserves_momentum_and_gains_no_energy() {
    // No gravity, no damping: a 0.2 kg ball (r = 2 cm) at 1 m/s hits the
    // middle of a free 2.45 kg steel tube with friction. Total momentum
    // `m v + ∫ ρA Ẋ ds` is conserved to round-off through the impact (the
    // velocity pass moves both by the same impulse), total energy never
    // rises, the ball never sinks in by more than 1 % of b, and the tube
    // carries the momentum the ball lost.
    let mut t = steel(Vector3::zeros());
    let (m, r) = (0.2, 0.02);
    let inertia = Matrix3::identity() * (0.4 * m * r * r);
    let mut ball = ContactBody::new(
        m,
        inertia,
        Vector3::new(0.45, 0.0, r + B + 0.01),
        Vector3::new(0.0, 0.0, -1.0),
        Vector3::zeros(),
    );
    let energy = |t: &BeamTube, b: &ContactBody| {
        t.total_energy()
            + 0.5 * m * b.velocity.norm_squared()
            + 0.5 * b.angular_velocity.dot(&(inertia * b.angular_velocity))
    };
    let p0 = m * ball.velocity;
    let e0 = energy(&t, &ball);
    let mut solver = ContactSolver::default();
    let mut found = Vec::new();
    let (mut worst_p, mut worst_rise, mut deepest, mut hits) = (0.0_f64, 0.0_f64, 0.0_f64, 0);
    for _ in 0..100 {
        let before = sections(&t);
        t.step().unwrap();
        ball.center += ball.velocity * 1e-3;
        found.clear();
        ball_contacts(&t, &ball, r, &before, 0.0, &mut found);
        let mut tubes = [ContactTube::new(&mut t)];
        let report = solver
            .resolve_many(&mut tubes, std::slice::from_mut(&mut ball), &found)
            .unwrap();
        hits += report.active;
        let c = ball.correction;
        ball.center += c.translation;
        ball.velocity += c.velocity;
        ball.angular_velocity += c.angular_velocity;
        let p = m * ball.velocity + momentum(&t);
        worst_p = worst_p.max((p - p0).norm());
        worst_rise = worst_rise.max(energy(&t, &ball) - e0);
        for p in sections(&t) {
            deepest = deepest.max(r + B - (p - ball.center).norm());
        }
    }
    eprintln!(
        "momentum error {worst_p:e} kg·m/s of {:e}, energy rise {worst_rise:e} J of {e0:e}, \
         deepest {deepest:e} m, ball now {:?} m/s, {hits} contact-steps",
        p0.norm(),
        ball.velocity.as_slice()
    );
    assert!(hits > 0, "the ball hit the tube");
    assert!(worst_p < 1e-9 * p0.norm(), "momentum: {worst_p:e}");
    assert!(worst_rise <= 1e-9 * e0, "energy rose by {worst_rise:e} J");
    assert!(deepest < 0.01 * B, "{deepest:e}");
    let tube_p = momentum(&t);
    assert!(tube_p.z < -0.05, "the tube was pushed: {tube_p:?}");
}

#[test]
fn a_ball_dropped_on_a_tube_lying_on_the_ground_bounces_off_with_its_restitution() {
    // A 50 g ball falls 5 cm onto a steel tube resting on the ground
    // (z = 0), restitution 0.6: the ball and the tube's ground contacts are
    // one island, solved together, so the tube, pressed on the ground,
    // sends the ball back up at e times its impact speed (within 2 %), and
    // it climbs to e² of the drop height (energy: within 5 %, never above).
    let g = Vector3::new(0.0, 0.0, -9.81);
    let mut t = steel(Vector3::new(0.0, 0.0, B));
    t.set_gravity(g).unwrap();
    let (m, r, e) = (0.05, 0.02, 0.6);
    let mut ball = ContactBody::new(
        m,
        Matrix3::identity() * (0.4 * m * r * r),
        Vector3::new(0.5, 0.0, 2.0 * B + r + 0.05),
        Vector3::zeros(),
        Vector3::zeros(),
    );
    let mut solver = ContactSolver::default();
    let mut found = Vec::new();
    let rest = 2.0 * B + r;
    let (mut impact, mut rebound, mut top) = (0.0_f64, None, 0.0_f64);
    for _ in 0..400 {
        let before = sections(&t);
        t.step().unwrap();
        ball.velocity += g * 1e-3;
        ball.center += ball.velocity * 1e-3;
        found.clear();
        for (i, (p, q)) in sections(&t).iter().zip(&before).enumerate() {
            if p.z < B {
                found.push(
                    Contact::new(s_of(i, SECTIONS, 1.0), Vector3::z(), B - p.z)
                        .with_friction(0.3, p - q),
                );
            }
        }
        let hit_before = found.len();
        ball_contacts(&t, &ball, r, &before, e, &mut found);
        let vz = ball.velocity.z;
        let mut tubes = [ContactTube::new(&mut t)];
        solver
            .resolve_many(&mut tubes, std::slice::from_mut(&mut ball), &found)
            .unwrap();
        ball.center += ball.correction.translation;
        ball.velocity += ball.correction.velocity;
        if found.len() > hit_before && rebound.is_none() {
            impact = vz;
            rebound = Some(ball.velocity.z);
        }
        if rebound.is_some() {
            top = top.max(ball.center.z - rest);
        }
    }
    let rebound = rebound.expect("the ball hit the tube");
    let drop = 0.05 + 0.5 * 9.81 * 1e-6;
    eprintln!(
        "impact {impact} m/s, rebound {rebound} m/s (e × impact {}), climbed {top} m (e² × drop {})",
        -e * impact,
        e * e * drop
    );
    assert!(impact < -0.9, "it fell: {impact}");
    assert!(
        (rebound + e * impact).abs() < 0.02 * e * impact.abs(),
        "{rebound}"
    );
    assert!(top <= e * e * drop && top > 0.95 * e * e * drop, "{top}");
}

#[test]
fn two_crossing_tubes_collide_conserving_momentum_and_neither_passes() {
    // Tube 1 (its own frame along x, turned 90° about z into the common
    // frame, so it runs along y) moves down at 1 m/s onto tube 0 lying
    // along x; no gravity. They meet and bounce apart inelastically:
    // total momentum conserved to round-off, no energy gained, the two
    // never overlap by more than 1 % of b, and tube 0 moves down after.
    let mut lower = steel(Vector3::new(0.0, 0.0, 0.0));
    let mut upper = steel(Vector3::new(-0.5, 0.0, 3.0 * B));
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
    // In the common frame the upper tube crosses the lower one at x = 0.5.
    let place = |p: Vector3<f64>| turn * p + Vector3::new(0.5, 0.0, 0.0);
    let n = upper.spec().elements;
    let mut v = DofVector::zeros(n);
    let down = turn.inverse_transform_vector(&Vector3::new(0.0, 0.0, -1.0));
    for node in 0..=n {
        v.position[3 * node] = [down.x, down.y, down.z];
    }
    upper.set_state(&DofVector::zeros(n), &v).unwrap();
    let total = |a: &BeamTube, b: &BeamTube| momentum(a) + turn * momentum(b);
    let p0 = total(&lower, &upper);
    let e0 = lower.total_energy() + upper.total_energy();
    let mut solver = ContactSolver::default();
    let (mut worst_p, mut worst_rise, mut deepest, mut hits) = (0.0_f64, 0.0_f64, 0.0_f64, 0);
    for _ in 0..60 {
        let (a0, b0) = (sections(&lower), sections(&upper));
        lower.step().unwrap();
        upper.step().unwrap();
        let (a1, b1) = (sections(&lower), sections(&upper));
        let mut found = Vec::new();
        for i in 0..SECTIONS {
            for j in 0..SECTIONS {
                let d = a1[i] - place(b1[j]);
                let depth = 2.0 * B - d.norm();
                if depth > 0.0 {
                    let slip = (a1[i] - a0[i]) - turn * (b1[j] - b0[j]);
                    found.push(
                        Contact::new(s_of(i, SECTIONS, 1.0), d.normalize(), depth)
                            .with_friction(0.2, slip)
                            .against(Obstacle::Tube {
                                index: 1,
                                s: s_of(j, SECTIONS, 1.0),
                                radius: B,
                            }),
                    );
                }
            }
        }
        let mut tubes = [
            ContactTube::new(&mut lower),
            ContactTube::new(&mut upper).with_rotation(turn),
        ];
        hits += solver
            .resolve_many(&mut tubes, &mut [], &found)
            .unwrap()
            .active;
        worst_p = worst_p.max((total(&lower, &upper) - p0).norm());
        worst_rise = worst_rise.max(lower.total_energy() + upper.total_energy() - e0);
        let (a, b) = (sections(&lower), sections(&upper));
        for p in &a {
            for q in &b {
                deepest = deepest.max(2.0 * B - (p - place(*q)).norm());
            }
        }
    }
    eprintln!(
        "momentum error {worst_p:e} of {:e} kg·m/s, energy rise {worst_rise:e} J of {e0:e}, \
         deepest {deepest:e} m, {hits} contact-steps",
        p0.norm()
    );
    assert!(hits > 0, "they met");
    assert!(worst_p < 1e-9 * p0.norm(), "momentum: {worst_p:e}");
    assert!(worst_rise <= 1e-9 * e0, "energy rose by {worst_rise:e}");
    assert!(deepest < 0.01 * B, "{deepest:e}");
    assert!(momentum(&lower).z < -0.5, "the lower tube was pushed down");
}

#[test]
fn a_coil_squeezed_shut_stops_on_its_own_turns() {
    // Self-contact: a soft coil (curved rest shape, helix of radius 5 cm,
    // pitch 3 cm, 1 m: 3.2 turns, 1 cm gaps between turns) is squeezed at
    // 0.5 m/s from both ends, no gravity. Its turns meet and push apart
    // through contacts between sections of the same tube: no two sections
    // more than 10 cm apart along it overlap by more than 1 % of b, no
    // energy is gained and the momentum (zero) stays zero.
    let (radius, pitch, n) = (0.05, 0.03, 101);
    let rest = RestShape::helix(Vector3::zeros(), Rotation3::identity(), radius, pitch);
    let mut material = BeamMaterial::from_poisson(1e7, 0.3, 1000.0).unwrap();
    material.stiffness_damping = 0.0;
    let mut t = crate::CurvedTube::beam(BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: B,
        material,
        elements: 16,
        rest,
        supports: Vec::new(),
        newmark: Newmark::average_acceleration(1e-3),
        theory: BeamTheory::Timoshenko,
    })
    .unwrap();
    let c = pitch / std::f64::consts::TAU;
    let axis = Vector3::new(0.0, radius, c).normalize();
    let mid = t.position_at(0.5).unwrap();
    let height = (t.position_at(1.0).unwrap() - t.position_at(0.0).unwrap()).dot(&axis);
    let elements = t.spec().elements;
    let mut v = DofVector::zeros(elements);
    let h = t.spec().element_length();
    for node in 0..=elements {
        let along = (t.position_at(node as f64 * h).unwrap() - mid).dot(&axis);
        let w = -0.5 * along / (0.5 * height) * axis;
        // d/ds of the velocity along the coil (scaled row: h d/ds).
        let tangent = t.tangent_at(node as f64 * h).unwrap();
        let dw = -0.5 * tangent.dot(&axis) / (0.5 * height) * axis * h;
        v.position[3 * node] = [w.x, w.y, w.z];
        v.position[3 * node + 1] = [dw.x, dw.y, dw.z];
    }
    t.set_state(&DofVector::zeros(elements), &v).unwrap();
    let mass = 1000.0 * std::f64::consts::PI * B * B;
    let coil_momentum = |t: &crate::CurvedTube| {
        let mut p = Vector3::zeros();
        for e in 0..elements {
            for (xi, w) in gauss_legendre(3) {
                let s = (e as f64 + xi) * h;
                p += w * h * mass * t.field_at(Field::Position, s).unwrap().velocity;
            }
        }
        p
    };
    let p_scale = mass * 0.5;
    let p0 = coil_momentum(&t);
    let e0 = t.total_energy();
    let s = |i: usize| s_of(i, n, 1.0);
    let far = |i: usize, j: usize| (s(i) - s(j)).abs() > 0.1;
    let mut solver = ContactSolver::default();
    let (mut worst_p, mut worst_rise, mut deepest, mut hits) = (0.0_f64, 0.0_f64, 0.0_f64, 0);
    for _ in 0..150 {
        let before: Vec<_> = (0..n).map(|i| t.position_at(s(i)).unwrap()).collect();
        t.step().unwrap();
        let now: Vec<_> = (0..n).map(|i| t.position_at(s(i)).unwrap()).collect();
        let mut found = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let d = now[i] - now[j];
                if far(i, j) && d.norm() < 2.0 * B {
                    let slip = (now[i] - before[i]) - (now[j] - before[j]);
                    found.push(
                        Contact::new(s(i), d.normalize(), 2.0 * B - d.norm())
                            .with_friction(0.2, slip)
                            .against(Obstacle::Tube {
                                index: 0,
                                s: s(j),
                                radius: B,
                            }),
                    );
                }
            }
        }
        let mut tubes = [ContactTube::new(&mut t)];
        hits += solver
            .resolve_many(&mut tubes, &mut [], &found)
            .unwrap()
            .active;
        worst_p = worst_p.max((coil_momentum(&t) - p0).norm());
        worst_rise = worst_rise.max(t.total_energy() - e0);
        let now: Vec<_> = (0..n).map(|i| t.position_at(s(i)).unwrap()).collect();
        for i in 0..n {
            for j in i + 1..n {
                if far(i, j) {
                    deepest = deepest.max(2.0 * B - (now[i] - now[j]).norm());
                }
            }
        }
    }
    eprintln!(
        "momentum {:e} → error {worst_p:e} kg·m/s (scale {p_scale:e}), energy rise {worst_rise:e} J \
         of {e0:e}, deepest {deepest:e} m, {hits} contact-steps",
        p0.norm()
    );
    assert!(hits > 0, "the turns met");
    assert!(worst_p < 1e-9 * p_scale, "momentum: {worst_p:e}");
    assert!(worst_rise <= 1e-9 * e0, "energy rose by {worst_rise:e}");
    assert!(deepest < 0.01 * B, "{deepest:e}");
}

#[test]
fn bad_indices_bodies_and_restitutions_are_typed_errors_and_change_nothing() {
    let mut t = steel(Vector3::zeros());
    t.step().unwrap();
    let before = sections(&t);
    let body = ContactBody::new(
        1.0,
        Matrix3::identity(),
        Vector3::new(0.5, 0.0, 0.03),
        Vector3::zeros(),
        Vector3::zeros(),
    );
    let good = Contact::new(0.5, Vector3::z(), 1e-3).against(Obstacle::Body {
        index: 0,
        point: Vector3::new(0.5, 0.0, 0.01),
    });
    let mut solver = ContactSolver::default();
    let cases: Vec<(Contact, ContactBody, &str)> = vec![
        (good.on_tube(1), body, "tube index past the tubes"),
        (
            good.against(Obstacle::Body {
                index: 1,
                point: Vector3::zeros(),
            }),
            body,
            "body index past the bodies",
        ),
        (
            good.against(Obstacle::Tube {
                index: 3,
                s: 0.5,
                radius: B,
            }),
            body,
            "other tube past the tubes",
        ),
        (
            good.against(Obstacle::Tube {
                index: 0,
                s: 2.0,
                radius: B,
            }),
            body,
            "other tube's s past its L",
        ),
        (good.with_restitution(1.5), body, "restitution above 1"),
        (
            good.against(Obstacle::Fixed {
                velocity: Vector3::new(f64::NAN, 0.0, 0.0),
            }),
            body,
            "obstacle velocity NaN",
        ),
        (
            good,
            ContactBody {
                inverse_mass: -1.0,
                ..body
            },
            "negative inverse mass",
        ),
        (
            good,
            ContactBody {
                center: Vector3::new(f64::INFINITY, 0.0, 0.0),
                ..body
            },
            "body centre infinite",
        ),
    ];
    for (contact, bad_body, what) in cases {
        let mut bodies = [bad_body];
        let mut tubes = [ContactTube::new(&mut t)];
        let r = solver.resolve_many(&mut tubes, &mut bodies, &[contact]);
        assert!(super::tests::rejected(&r), "{what}: {r:?}");
        assert_eq!(
            sections(&t),
            before,
            "{what}: a rejected contact moved the tube"
        );
        assert_eq!(bodies[0].correction, BodyCorrection::default(), "{what}");
    }
}
