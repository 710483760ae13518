//! Two-way contacts through the ECS (feature `collision`): a dynamic
//! rapier body hit by a tube takes the reaction, tubes touch each other,
//! a guidewire stays in a catheter's lumen.
#![cfg(feature = "collision")]

mod common;

use common::sections;

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::beam::{BeamMaterial, Section};
use bevy_tube::{TubeCollision, TubeContacts};

/// A free (unsupported) solid Timoshenko tube of `length` [m], radius `b`
/// [m], Young's modulus `e` [Pa], density 1100 kg/m³, along +x from its
/// entity's origin; mass-proportional damping `alpha` [1/s].
fn tube(length: f64, b: f64, e: f64, alpha: f64, elements: usize) -> Tube {
    let mut material = BeamMaterial::from_poisson(e, 0.3, 1100.0).unwrap();
    material.stiffness_damping = 1e-4;
    material.mass_damping = alpha;
    Tube::paper(
        TubeParams {
            length,
            inner_radius: 0.0,
            outer_radius: b,
            ..TubeParams::paper_benchmark()
        },
        elements,
    )
    .with_beam(material)
    .with_supports(Vec::new())
}

#[test]
fn a_rapier_ball_dropped_on_a_tube_bridge_deflects_it_and_bounces_off() {
    // A 1.1 m tube (b = 1 cm) lies across two fixed rapier boxes 1 m apart;
    // a dynamic rapier ball (r = 2 cm, 50 g, restitution 0.5, the tube's
    // too) falls 10 cm onto its middle. The ball takes the tube's reaction:
    // it goes back up (its velocity turns positive), never climbs higher
    // than it fell from (no energy gained), and never sinks into the tube
    // by more than 1 % of b; the tube's middle is pushed down by the impact
    // below where it rested.
    let mut app = common::rapier_app(1e-3, Vec3::new(0.0, -9.81, 0.0));
    for x in [0.0, 1.0] {
        app.world_mut().spawn((
            RigidBody::Fixed,
            Collider::cuboid(0.05, 0.1, 0.1),
            Transform::from_xyz(x, -0.1, 0.0),
        ));
    }
    let b = 0.01_f32;
    let bridge = app
        .world_mut()
        .spawn((
            tube(1.1, b as f64, 1e9, 0.0, 12),
            TubeCollision {
                sections: 111,
                restitution: 0.5,
                ..default()
            },
            Transform::from_xyz(-0.05, b, 0.0),
        ))
        .id();
    // Let the bridge settle on its supports.
    for _ in 0..500 {
        app.update();
    }
    let rest = sections(&app, bridge, 111)[55].y;
    let r = 0.02_f32;
    let drop_from = rest + b + r + 0.1;
    let ball = app
        .world_mut()
        .spawn((
            RigidBody::Dynamic,
            Collider::ball(r),
            ColliderMassProperties::Mass(0.05),
            Restitution::coefficient(0.5),
            Velocity::zero(),
            Transform::from_xyz(0.5, drop_from, 0.0),
        ))
        .id();
    let (mut lowest_middle, mut deepest, mut top_after, mut went_up) =
        (f32::MAX, 0.0_f32, f32::MIN, false);
    let mut hit = false;
    for _ in 0..600 {
        app.update();
        let c = app.world().get::<Transform>(ball).unwrap().translation;
        let v = app.world().get::<Velocity>(ball).unwrap().linear;
        let now = sections(&app, bridge, 111);
        lowest_middle = lowest_middle.min(now[55].y);
        for p in &now {
            deepest = deepest.max(r + b - (*p - c).length());
        }
        let touching = app
            .world()
            .get::<TubeContacts>(bridge)
            .unwrap()
            .points
            .iter()
            .any(|p| p.other == ball);
        hit |= touching;
        if hit && v.y > 0.0 {
            went_up = true;
        }
        if went_up {
            top_after = top_after.max(c.y);
        }
    }
    eprintln!(
        "middle rested at {rest} m, pushed to {lowest_middle} m; ball sank at most {deepest:e} m; \
         went up: {went_up}, climbed to {top_after} m (dropped from {drop_from} m)"
    );
    assert!(hit, "the ball hit the tube");
    assert!(went_up, "the ball bounced off");
    assert!(
        top_after < drop_from,
        "no energy gained: {top_after} vs {drop_from}"
    );
    assert!(
        top_after > rest + b + r + 0.005,
        "it bounced up: {top_after}"
    );
    assert!(deepest < 0.01 * b, "into the tube: {deepest:e}");
    assert!(
        lowest_middle < rest - 1e-4,
        "the impact deflected the tube: {lowest_middle} vs {rest}"
    );
}

#[test]
fn a_soft_tube_dropped_across_another_drapes_over_it_and_rests() {
    // Tube-tube contact at Bevy's default 64 Hz: a tube lying on a rapier
    // box along x, a second, softer one along z dropped across its middle
    // from 1 cm above it (both damped). The second drapes over the first
    // and its ends come down to the box: their axes 2b apart where they
    // cross (to 1 % of b), no section of one inside the other, the upper
    // tube's ends on the box (to 1 % of b), and no section moving more than
    // 5e-5 m a step at the end. (That is loose: friction turns the sections,
    // and on these 360 nearly dependent rows the sticking solve fails and
    // projected Gauss-Seidel stops short, so the draped parts chatter by
    // ~1e-5 m a step; without the friction torque they settled to 4e-7.)
    let mut app = common::rapier_app(1.0 / 64.0, Vec3::new(0.0, -9.81, 0.0));
    app.world_mut().spawn((
        RigidBody::Fixed,
        Collider::cuboid(1.0, 0.1, 1.0),
        Transform::from_xyz(0.5, -0.1, 0.0),
    ));
    let b = 0.01_f32;
    let collide = TubeCollision {
        sections: 101,
        ..default()
    };
    let lower = app
        .world_mut()
        .spawn((
            tube(1.0, b as f64, 1e9, 10.0, 8),
            collide.clone(),
            Transform::from_xyz(0.0, b, 0.0),
        ))
        .id();
    let upper = app
        .world_mut()
        .spawn((
            tube(1.0, b as f64, 1e8, 10.0, 8),
            collide,
            // Its local +x turned to world +z, crossing the lower at x = 0.5.
            Transform::from_xyz(0.5, 3.0 * b + 0.01, -0.5)
                .with_rotation(Quat::from_rotation_y(-std::f32::consts::FRAC_PI_2)),
        ))
        .id();
    let (mut deepest, mut jitter) = (0.0_f32, 0.0_f32);
    let mut last = Vec::new();
    for k in 0..384 {
        app.update();
        let (lo, up) = (sections(&app, lower, 101), sections(&app, upper, 101));
        let mut d = 0.0_f32;
        for p in &lo {
            for q in &up {
                d = d.max(2.0 * b - (*p - *q).length());
            }
        }
        deepest = deepest.max(d);
        if k >= 372 && !last.is_empty() {
            jitter = up
                .iter()
                .chain(&lo)
                .zip(&last)
                .map(|(a, b): (&Vec3, &Vec3)| (*a - *b).length())
                .fold(jitter, f32::max);
        }
        last = up.iter().chain(&lo).copied().collect();
    }
    let (lo, up) = (sections(&app, lower, 101), sections(&app, upper, 101));
    let gap = up[50].y - lo[50].y;
    eprintln!(
        "crossing: axes {gap} m apart (2b = {}), deepest overlap {deepest:e} m, jitter {jitter:e} m; \
         upper middle at {}, its ends at {} and {}",
        2.0 * b,
        up[50],
        up[0],
        up[100]
    );
    assert!((gap - 2.0 * b).abs() < 0.01 * b, "resting on it: {gap}");
    for end in [up[0], up[100]] {
        assert!((end.y - b).abs() < 0.01 * b, "its ends on the box: {end}");
    }
    assert!(deepest < 0.01 * b, "{deepest:e}");
    assert!(jitter < 5e-5, "{jitter:e}");
    assert!(
        (up[50].x - 0.5).abs() < 1e-3 && up[50].z.abs() < 1e-3,
        "stayed across: {}",
        up[50]
    );
}

#[test]
fn a_guidewire_in_a_clamped_catheter_stays_in_its_lumen_and_loads_it_with_its_weight() {
    // Coaxial instruments: a steel catheter (L = 0.5 m, a = 0.7 mm,
    // b = 1 mm) clamped at x = 0; a free nitinol-like guidewire
    // (b = 0.3 mm, 0.48 m) inside its lumen, `TubeCollision::inside`.
    // Under gravity the guidewire drops onto the lumen's lower wall and
    // stays within it (its axis within a − b_g of the catheter's, plus 1 %
    // of b_g), and the catheter, settled, carries its weight: the tip
    // deflection is the Timoshenko cantilever's under its own weight plus
    // the guidewire's spread over [0.01, 0.49] m (computed here by
    // superposition), to 1 % (the guidewire's own bending stiffness, 0.3 %
    // of the catheter's, takes a little of it).
    let g = 9.81;
    let mut app = common::rapier_app(1e-3, Vec3::new(0.0, -g as f32, 0.0));
    let (length, a, b) = (0.5, 0.0007, 0.001);
    let mut steel = BeamMaterial::from_poisson(2e11, 0.3, 7800.0).unwrap();
    steel.stiffness_damping = 1e-4;
    steel.mass_damping = 30.0;
    let catheter = app
        .world_mut()
        .spawn((
            Tube::paper(
                TubeParams {
                    length,
                    inner_radius: a,
                    outer_radius: b,
                    ..TubeParams::paper_benchmark()
                },
                16,
            )
            .with_beam(steel),
            TubeCollision {
                sections: 101,
                ..default()
            },
            Transform::default(),
        ))
        .id();
    let (wire_length, bg, x0) = (0.48, 0.0003, 0.01);
    let mut nitinol = BeamMaterial::from_poisson(5e10, 0.3, 6500.0).unwrap();
    nitinol.stiffness_damping = 1e-4;
    nitinol.mass_damping = 30.0;
    let wire = app
        .world_mut()
        .spawn((
            Tube::paper(
                TubeParams {
                    length: wire_length,
                    inner_radius: 0.0,
                    outer_radius: bg,
                    ..TubeParams::paper_benchmark()
                },
                16,
            )
            .with_beam(nitinol)
            .with_supports(Vec::new()),
            TubeCollision {
                sections: 49,
                inside: Some(catheter),
                ..default()
            },
            Transform::from_xyz(x0 as f32, 0.0, 0.0),
        ))
        .id();
    let mut worst = 0.0_f64;
    for k in 0..800 {
        app.update();
        if k % 10 != 0 {
            continue;
        }
        // Distance to the catheter's axis: its polyline through 501 points
        // (1 mm apart; the chords' sagitta, h²κ/8, is below 1e-8 m here).
        let axis = sections(&app, catheter, 501);
        for p in sections(&app, wire, 49) {
            let d = axis
                .windows(2)
                .map(|w| {
                    let (q0, q1) = (w[0].as_dvec3(), w[1].as_dvec3());
                    let seg = q1 - q0;
                    let t = ((p.as_dvec3() - q0).dot(seg) / seg.length_squared()).clamp(0.0, 1.0);
                    (p.as_dvec3() - (q0 + t * seg)).length()
                })
                .fold(f64::MAX, f64::min);
            worst = worst.max(d);
        }
    }
    // Superposition: a load q over [x1, x2] on a cantilever of length L
    // moves its tip by ∫ q (x² (3L − x) / 6EI + 1/κGA) dx.
    let section = Section::annulus(a, b, 0.3);
    let (ei, kga) = (
        2e11 * section.second_moment,
        section.shear_factor * 2e11 / 2.6 * section.area,
    );
    let tip_under = |q: f64, x1: f64, x2: f64| {
        let n = 2000;
        let h = (x2 - x1) / n as f64;
        (0..n)
            .map(|i| {
                let x = x1 + (i as f64 + 0.5) * h;
                q * h * (x * x * (3.0 * length - x) / (6.0 * ei) + 1.0 / kga)
            })
            .sum::<f64>()
    };
    let q_catheter = 7800.0 * section.area * g;
    let q_wire = 6500.0 * std::f64::consts::PI * bg * bg * g;
    let expected = tip_under(q_catheter, 0.0, length) + tip_under(q_wire, x0, x0 + wire_length);
    let alone = tip_under(q_catheter, 0.0, length);
    let tip = -sections(&app, catheter, 2)[1].y as f64;
    let active = app.world().get::<TubeContacts>(wire).unwrap().active;
    eprintln!(
        "tip sags {tip:e} m (catheter and guidewire: {expected:e}, catheter alone {alone:e}); \
         guidewire at most {worst:e} m off the axis (room {:e}); {active} contacts push",
        a - bg
    );
    assert!(
        (tip - expected).abs() < 0.01 * expected,
        "{tip:e} vs {expected:e}"
    );
    assert!(worst < a - bg + 0.01 * bg, "out of the lumen: {worst:e}");
    assert!(active > 0);
}

#[test]
fn a_guidewire_too_thick_for_the_lumen_it_names_is_rejected_once() {
    // b_g = 0.8 mm against a lumen of a = 0.7 mm: a typed TubeRejected the
    // first step, not every step, and no contact between the two.
    let mut app = common::rapier_app(1e-3, Vec3::ZERO);
    let params = |a: f64, b: f64| TubeParams {
        length: 0.5,
        inner_radius: a,
        outer_radius: b,
        ..TubeParams::paper_benchmark()
    };
    let catheter = app
        .world_mut()
        .spawn((
            Tube::paper(params(0.0007, 0.001), 8),
            TubeCollision::default(),
            Transform::default(),
        ))
        .id();
    let wire = app
        .world_mut()
        .spawn((
            Tube::paper(params(0.0, 0.0008), 8).with_supports(Vec::new()),
            TubeCollision {
                inside: Some(catheter),
                ..default()
            },
            Transform::from_xyz(0.01, 0.0, 0.0),
        ))
        .id();
    let mut told = Vec::new();
    for _ in 0..10 {
        app.update();
        told.extend(
            app.world_mut()
                .resource_mut::<Messages<TubeRejected>>()
                .drain()
                .map(|m| (m.entity, m.error.to_string())),
        );
    }
    eprintln!("{told:?}");
    assert_eq!(told.len(), 1, "{told:?}");
    assert_eq!(told[0].0, wire);
    assert!(told[0].1.contains("inside"), "{}", told[0].1);
    assert!(
        app.world()
            .get::<TubeContacts>(wire)
            .unwrap()
            .points
            .is_empty()
    );
}

#[test]
fn a_coil_wound_tighter_than_its_diameter_opens_to_it_with_self_collision() {
    // A curved tube at rest in a helix (radius 3 cm, pitch 1.5 b: its turns
    // overlap by b/2), no gravity. With `self_collision` its turns push
    // apart to touching: after 0.3 s no two sections more than π b apart
    // along it are closer than 2b (to 1 % of b) and the turns touch (within
    // 2 % of b). Without it, they stay where they are, overlapping.
    let b = 0.005_f32;
    let n = 61;
    let run = |self_collision: bool| {
        let mut app = common::rapier_app(1e-3, Vec3::ZERO);
        let mut material = BeamMaterial::from_poisson(1e7, 0.3, 1100.0).unwrap();
        material.mass_damping = 20.0;
        let coil = Tube::paper(
            TubeParams {
                length: 0.6,
                inner_radius: 0.0,
                outer_radius: b as f64,
                ..TubeParams::paper_benchmark()
            },
            24,
        )
        .with_beam(material)
        .with_rest(bevy_tube::tube_spline::RestShape::helix(
            nalgebra::Vector3::zeros(),
            nalgebra::Rotation3::identity(),
            0.03,
            1.5 * b as f64,
        ))
        .with_supports(Vec::new());
        let tube = app
            .world_mut()
            .spawn((
                coil,
                TubeCollision {
                    sections: n,
                    self_collision,
                    ..default()
                },
                Transform::default(),
            ))
            .id();
        for _ in 0..300 {
            app.update();
        }
        let p = sections(&app, tube, n);
        let apart = (std::f32::consts::PI * b / (0.6 / (n - 1) as f32)).ceil() as usize + 1;
        let mut closest = f32::MAX;
        for i in 0..n {
            for j in i + apart..n {
                closest = closest.min((p[i] - p[j]).length());
            }
        }
        closest
    };
    let (with, without) = (run(true), run(false));
    eprintln!(
        "closest far-apart sections: {with:e} m with self-collision, {without:e} m without (2b = {:e})",
        2.0 * b
    );
    assert!(with > 2.0 * b - 0.01 * b, "{with:e}");
    assert!(with < 2.0 * b + 0.02 * b, "the turns touch: {with:e}");
    assert!(without < 1.6 * b, "{without:e}");
}

#[test]
fn a_cable_resting_on_the_ground_sleeps_and_a_box_dropped_on_it_wakes_it_and_is_stopped() {
    // A 1 m cable (b = 5 mm) laid on a fixed rapier box at 60 Hz: once its
    // contacts hold it its speeds are round-off, so it falls asleep after
    // `time_to_sleep` (it never did: its speed was read before its contacts
    // took the step's `g dt` out). A 0.2 kg box (4 cm cube) dropped on it
    // from 10 cm then wakes it and rests on it: the box's bottom never more
    // than 20 % of b into the cable's top, the cable awake while pushed.
    let mut app = common::rapier_app(1.0 / 60.0, Vec3::new(0.0, -9.81, 0.0));
    app.world_mut().spawn((
        RigidBody::Fixed,
        Collider::cuboid(2.0, 0.1, 2.0),
        Transform::from_xyz(0.5, -0.1, 0.0),
    ));
    let b = 0.005;
    let cable = app
        .world_mut()
        .spawn((
            Tube::cable(1.0, b, TubeMaterial::NYLON_12.with_damping(2.0, 0.0), 16)
                .with_supports(vec![]),
            TubeCollision {
                sections: 201,
                ..default()
            },
            Transform::from_xyz(0.0, b as f32 + 0.002, 0.0),
        ))
        .id();
    let mut slept_at = None;
    for k in 0..180 {
        app.update();
        if slept_at.is_none() && app.world().get::<TubeSleep>(cable).unwrap().sleeping {
            slept_at = Some(k);
        }
    }
    // Dropped 2 mm onto the box: settled within a second, asleep half a
    // second later.
    let slept_at = slept_at.expect("the cable at rest on the box sleeps");
    assert!(slept_at < 120, "asleep at step {slept_at}");
    let top = sections(&app, cable, 11)
        .iter()
        .map(|p| p.y)
        .fold(f32::MIN, f32::max)
        + b as f32;
    let drop = app
        .world_mut()
        .spawn((
            RigidBody::Dynamic,
            Collider::cuboid(0.02, 0.02, 0.02),
            ColliderMassProperties::Mass(0.2),
            Transform::from_xyz(0.5, top + 0.12, 0.0),
        ))
        .id();
    let mut woke = false;
    let mut bottoms = Vec::new();
    for _ in 0..60 {
        app.update();
        woke |= !app.world().get::<TubeSleep>(cable).unwrap().sleeping;
        let at = app.world().get::<Transform>(drop).unwrap();
        // (Its lowest corner: a box on a round cable later tips off it.)
        let lowest = [-1.0_f32, 1.0]
            .iter()
            .flat_map(|&x| [-1.0_f32, 1.0].map(move |y| Vec3::new(x, y, 0.0)))
            .flat_map(|c| [-1.0_f32, 1.0].map(move |z| Vec3::new(c.x, c.y, z) * 0.02))
            .map(|c| (at.translation + at.rotation * c).y)
            .fold(f32::MAX, f32::min);
        bottoms.push(lowest);
    }
    assert!(woke, "the box did not wake the cable");
    // From the step it reaches the cable, ten steps (a sixth of a second)
    // on top of it.
    let touch = bottoms
        .iter()
        .position(|&y| y < top + 1e-3)
        .expect("the box reaches the cable");
    let lowest = bottoms[touch..touch + 10]
        .iter()
        .copied()
        .fold(f32::MAX, f32::min);
    assert!(
        lowest > top - 0.2 * b as f32,
        "the box's bottom reached {lowest} m, the cable's top is at {top} m"
    );
}
