//! Collision through the ECS (feature `collision`): tubes against rapier
//! colliders, resolved through the tube's factorisation.
#![cfg(feature = "collision")]

mod common;

use common::sections;

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::DofVector;
use bevy_tube::tube_spline::beam::BeamMaterial;
use bevy_tube::{TubeCollision, TubeContacts};

fn app(dt: f64, g: Vec3) -> App {
    common::rapier_app(dt, g)
}

/// A free (unsupported) Timoshenko tube of `length` [m], radii `a < b` [m],
/// along +x from its entity's origin.
fn free_tube(length: f64, a: f64, b: f64, e: f64) -> Tube {
    let mut material = BeamMaterial::from_poisson(e, 0.4, 1100.0).unwrap();
    material.stiffness_damping = 1e-4;
    Tube::paper(
        TubeParams {
            length,
            inner_radius: a,
            outer_radius: b,
            ..TubeParams::paper_benchmark()
        },
        8,
    )
    .with_beam(material)
    .with_supports(Vec::new())
}

#[test]
fn a_tube_dropped_on_a_rapier_box_comes_to_rest_on_it() {
    // A 1 m tube (b = 1 cm) dropped from 2 cm above a fixed rapier cuboid
    // (top at y = 0): after 2 s every section is out of the box to 1 % of b,
    // it rests on it, and no section moves by more than 1e-6 m a step.
    let mut app = app(1.0 / 64.0, Vec3::new(0.0, -9.81, 0.0));
    app.add_plugins(bevy_tube::TubeDiagnosticsPlugin);
    app.world_mut().spawn((
        RigidBody::Fixed,
        Collider::cuboid(1.0, 0.1, 1.0),
        Transform::from_xyz(0.5, -0.1, 0.0),
    ));
    let b = 0.01;
    let tube = app
        .world_mut()
        .spawn((
            free_tube(1.0, 0.0, b, 1e9),
            TubeCollision {
                sections: 33,
                ..default()
            },
            Transform::from_xyz(0.0, b as f32 + 0.02, 0.0),
        ))
        .id();
    let mut last: Vec<Vec3> = Vec::new();
    let mut jitter = 0.0_f32;
    for k in 0..128 {
        app.update();
        let now = sections(&app, tube, 33);
        if k >= 120 && !last.is_empty() {
            jitter = now
                .iter()
                .zip(&last)
                .map(|(a, b)| (*a - *b).length())
                .fold(jitter, f32::max);
        }
        last = now;
    }
    let lowest = last.iter().map(|p| p.y).fold(f32::MAX, f32::min);
    let contacts = app.world().get::<TubeContacts>(tube).unwrap();
    eprintln!(
        "lowest section at {lowest:e} m (b = {b}), jitter {jitter:e} m, {} contacts",
        contacts.points.len()
    );
    assert!(lowest > (b * 0.99) as f32, "into the box: {lowest}");
    assert!(lowest < (b * 1.01) as f32 + 1e-4, "resting on it: {lowest}");
    assert!(jitter < 1e-6, "{jitter:e}");
    assert!(!contacts.points.is_empty());
    // The diagnostic counts the contacts that push.
    let store = app.world().resource::<bevy::diagnostic::DiagnosticsStore>();
    let counted = store
        .get(&bevy_tube::diagnostics::TUBE_CONTACTS)
        .and_then(|d| d.value())
        .unwrap_or(0.0);
    assert_eq!(counted as usize, contacts.active);
    assert!(counted >= 2.0, "{counted}");
}

#[test]
fn a_soft_real_time_cable_dropped_over_a_rapier_box_edge_drapes_over_it() {
    // The soft cable of the peer benchmark (1 m, b = 1 cm, E = 1e6 Pa) as
    // the real-time rod, dropped from 2 cm above a fixed cuboid (top at
    // y = 0, edge at x = 0.6) with 0.4 m overhanging: after 3 s the part
    // over the box rests on it (out of it to 1 % of b) without sliding off,
    // and the overhang hangs far down (large deformation: its tip below
    // the top by more than half the overhang).
    let mut app = app(1.0 / 64.0, Vec3::new(0.0, -9.81, 0.0));
    app.world_mut().spawn((
        RigidBody::Fixed,
        Collider::cuboid(0.6, 0.1, 0.5),
        Transform::from_xyz(0.0, -0.1, 0.0),
    ));
    let b = 0.01;
    let mut material = BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap();
    material.mass_damping = 2.0;
    let cable = Tube::paper(
        TubeParams {
            length: 1.0,
            inner_radius: 0.0,
            outer_radius: b,
            ..TubeParams::paper_benchmark()
        },
        8,
    )
    .with_cable(material)
    .with_supports(Vec::new());
    let tube = app
        .world_mut()
        .spawn((
            cable,
            TubeCollision {
                sections: 33,
                ..default()
            },
            Transform::from_xyz(0.0, b as f32 + 0.02, 0.0),
        ))
        .id();
    for _ in 0..192 {
        app.update();
    }
    let now = sections(&app, tube, 33);
    let on_box: Vec<&Vec3> = now.iter().filter(|p| p.x < 0.55).collect();
    let lowest = on_box.iter().map(|p| p.y).fold(f32::MAX, f32::min);
    let tip = *now.last().unwrap();
    eprintln!(
        "cable: lowest section on the box {lowest:e} m, start {:?}, tip {tip:?}",
        now[0]
    );
    assert!(on_box.len() > 10, "it slid off: {now:?}");
    assert!(lowest > (b * 0.99) as f32, "into the box: {lowest}");
    assert!(lowest < (b * 1.01) as f32 + 1e-3, "resting on it: {lowest}");
    assert!(now[0].x.abs() < 0.05, "it slid: {:?}", now[0]);
    assert!(tip.y < -0.2, "the overhang should hang far down: {tip:?}");
}

#[test]
fn a_fast_catheter_does_not_pass_a_wall_thinner_than_a_tenth_of_its_radius() {
    // A catheter (b = 1 mm, a = 0.7 mm) flying at 1 m/s across its axis
    // into a rapier wall 0.25 mm thick: 15.6 mm a step at 64 Hz, 62 wall
    // thicknesses. At 64 Hz and at 1 kHz no section ever reaches the far
    // side: the sections' balls are swept over each step.
    for dt in [1.0 / 64.0, 1e-3] {
        let mut app = app(dt, Vec3::ZERO);
        let wall_y = -0.05_f32;
        app.world_mut().spawn((
            RigidBody::Fixed,
            Collider::cuboid(0.3, 0.000125, 0.3),
            Transform::from_xyz(0.05, wall_y, 0.0),
        ));
        let tube = app
            .world_mut()
            .spawn((
                free_tube(0.1, 0.0007, 0.001, 1e8),
                TubeCollision {
                    sections: 101,
                    ..default()
                },
                Transform::default(),
            ))
            .id();
        for _ in 0..3 {
            app.update();
        }
        // Moving at 1 m/s towards the wall (-y).
        {
            let mut body = app.world_mut().get_mut::<TubeBody>(tube).unwrap();
            let model = body.model_mut();
            let n = model.spec().elements;
            let mut v = DofVector::zeros(n);
            for j in 0..=n {
                v.position[3 * j] = [0.0, -1.0, 0.0];
            }
            model.set_state(&DofVector::zeros(n), &v).unwrap();
        }
        let mut far = 0;
        let steps = (0.3 / dt) as usize;
        for k in 0..steps {
            app.update();
            let diverged = common::diverged(&mut app);
            assert_eq!(diverged, 0, "dt {dt}: reset at step {k}");
            far += sections(&app, tube, 101)
                .iter()
                .filter(|p| p.y < wall_y)
                .count();
        }
        let lowest = sections(&app, tube, 101)
            .iter()
            .map(|p| p.y)
            .fold(f32::MAX, f32::min);
        eprintln!(
            "dt {dt}: {far} sections ever past the wall; lowest {lowest:e} m (wall top {:e})",
            wall_y + 0.000125
        );
        assert_eq!(far, 0, "dt {dt}: passed the wall");
        // It stops at the wall: touching is the wall's top plus b, to a
        // quarter of b (the Gauss-Seidel residual of 101 redundant contacts
        // on 8 elements).
        let touching = wall_y + 0.000125 + 0.001;
        assert!(
            (lowest - touching).abs() < 0.00025,
            "dt {dt}: stopped at {lowest}, touching at {touching}"
        );
    }
}

#[test]
fn a_tube_far_from_every_collider_finds_no_contacts() {
    let mut app = app(1.0 / 64.0, Vec3::new(0.0, -9.81, 0.0));
    app.world_mut().spawn((
        RigidBody::Fixed,
        Collider::cuboid(1.0, 0.1, 1.0),
        Transform::from_xyz(0.0, -10.0, 0.0),
    ));
    let tube = app
        .world_mut()
        .spawn((
            Tube::paper(
                TubeParams {
                    length: 1.0,
                    ..TubeParams::paper_benchmark()
                },
                8,
            ),
            TubeCollision::default(),
        ))
        .id();
    for _ in 0..20 {
        app.update();
        let c = app.world().get::<TubeContacts>(tube).unwrap();
        assert!(c.points.is_empty() && c.active == 0);
    }
}

/// A 0.5 m tube (b = 1 cm) along its entity's x, on a rapier cuboid
/// turned by `tilt`, both with friction `mu`, at 1 kHz: the middle
/// section's position after 3 steps and 500 steps later \[m\].
fn half_second_on_a_slope(tilt: Quat, mu: f32) -> (Vec3, Vec3) {
    let mut app = app(1e-3, Vec3::new(0.0, -9.81, 0.0));
    let b = 0.01_f32;
    app.world_mut().spawn((
        RigidBody::Fixed,
        Collider::cuboid(2.0, 0.1, 2.0),
        Friction::coefficient(mu),
        Transform::from_translation(tilt * Vec3::new(0.0, -0.1, 0.0)).with_rotation(tilt),
    ));
    let tube = app
        .world_mut()
        .spawn((
            free_tube(0.5, 0.0, b as f64, 1e9),
            TubeCollision {
                sections: 17,
                friction: mu,
                ..default()
            },
            Transform::from_translation(tilt * Vec3::new(-0.25, b, 0.0)).with_rotation(tilt),
        ))
        .id();
    for _ in 0..3 {
        app.update();
    }
    let start = sections(&app, tube, 17)[8];
    for _ in 0..500 {
        app.update();
    }
    (start, sections(&app, tube, 17)[8])
}

#[test]
fn a_tube_on_a_rapier_slope_sticks_above_tan_theta_and_slides_below() {
    // A rapier cuboid tilted by θ = 0.3 rad (tan θ = 0.309), the tube lying
    // on it along the fall line; the tube's friction and the collider's
    // rapier `Friction` both μ (averaged: μ). μ = 0.4: it stays (below 1e-6 m
    // over 0.5 s: the slips it cancels are taken in f64, 1e-8 m a step being
    // below f32's resolution here); μ = 0.2: it slides as a block,
    // ½ g (sin θ - μ cos θ) t², to 3 %.
    let theta = 0.3_f32;
    for (mu, slides) in [(0.4_f32, false), (0.2, true)] {
        let tilt = Quat::from_rotation_z(-theta);
        let (start, end) = half_second_on_a_slope(tilt, mu);
        let along = (end - start).dot(tilt * Vec3::X);
        let t = 0.5_f32;
        let expected = 0.5 * 9.81 * (theta.sin() - mu * theta.cos()) * t * t;
        eprintln!(
            "μ {mu}: moved {along:e} m down the slope (Coulomb: {})",
            if slides { expected } else { 0.0 }
        );
        if slides {
            assert!(
                (along - expected).abs() < 0.03 * expected,
                "{along} vs {expected}"
            );
        } else {
            assert!(along.abs() < 1e-6, "stuck: {along:e}");
        }
    }
}

/// The centreline of a bent vessel in the x-y plane: 0.2 m along +x from
/// the origin, a quarter circle of radius 0.25 m turning to +y, then 0.6 m
/// along +y; `(point, tangent)` at arc length `u` [m].
fn vessel_axis(u: f32) -> (Vec3, Vec3) {
    let (l1, r) = (0.2_f32, 0.25_f32);
    let arc = r * std::f32::consts::FRAC_PI_2;
    if u <= l1 {
        (Vec3::new(u, 0.0, 0.0), Vec3::X)
    } else if u <= l1 + arc {
        let a = (u - l1) / r;
        (
            Vec3::new(l1 + r * a.sin(), r * (1.0 - a.cos()), 0.0),
            Vec3::new(a.cos(), a.sin(), 0.0),
        )
    } else {
        let d = u - l1 - arc;
        (Vec3::new(l1 + r, r + d, 0.0), Vec3::Y)
    }
}

/// Distance of `p` from the vessel's centreline (by sampling it every 1 mm).
fn off_axis(p: Vec3) -> f32 {
    (0..=1200)
        .map(|k| (p - vessel_axis(k as f32 * 1e-3).0).length())
        .fold(f32::MAX, f32::min)
}

#[test]
fn a_catheter_pushed_into_a_bent_trimesh_vessel_follows_it() {
    catheter_follows_the_bent_vessel(false);
}

#[test]
fn a_kirchhoff_catheter_pushed_into_a_bent_trimesh_vessel_follows_it() {
    catheter_follows_the_bent_vessel(true);
}

/// The catheter as the Cosserat rod, or with `kirchhoff` the shear-rigid one.
fn catheter_follows_the_bent_vessel(kirchhoff: bool) {
    // A vessel of inner radius 6 mm, a rapier trimesh built in code (rings
    // every 5 mm, 24 sides), bent through 90°; a soft rod catheter
    // (b = 1 mm, a = 0.7 mm, 1.2 m long) pushed 1 m into it through its inlet at
    // 0.2 m/s, at 1 kHz. The catheter follows the bend by its contacts with
    // the wall: no section ever lies further from the centreline than the
    // wall allows (6 mm − b) plus a tenth of b, and its tip ends up in the
    // last straight. (At 240 Hz this soft rod, buckling against the wall,
    // fails a Newton step: the rod needs the smaller step here.)
    let hz = 1000.0;
    let mut app = app(1.0 / hz, Vec3::ZERO);
    let (radius, sides, length) = (0.006_f32, 24, 1.15_f32);
    let rings = (length / 0.005) as usize;
    let mut vertices = Vec::new();
    for i in 0..=rings {
        let (c, t) = vessel_axis(i as f32 * 0.005);
        let n1 = Vec3::Z;
        let n2 = t.cross(n1);
        for k in 0..sides {
            let a = k as f32 / sides as f32 * std::f32::consts::TAU;
            vertices.push(c + radius * (a.cos() * n1 + a.sin() * n2));
        }
    }
    let mut indices = Vec::new();
    for i in 0..rings as u32 {
        for k in 0..sides as u32 {
            let (a, b) = (
                i * sides as u32 + k,
                i * sides as u32 + (k + 1) % sides as u32,
            );
            let (c, d) = (a + sides as u32, b + sides as u32);
            indices.push([a, b, d]);
            indices.push([a, d, c]);
        }
    }
    app.world_mut().spawn((
        RigidBody::Fixed,
        Collider::trimesh(vertices, indices).unwrap(),
        Friction::coefficient(0.05),
        Transform::default(),
    ));
    let mut material = BeamMaterial::from_poisson(5e7, 0.4, 1100.0).unwrap();
    material.mass_damping = 5.0;
    let length = 1.2;
    let catheter = Tube::paper(
        TubeParams {
            length,
            inner_radius: 0.0007,
            outer_radius: 0.001,
            ..TubeParams::paper_benchmark()
        },
        24,
    );
    let catheter = if kirchhoff {
        catheter.with_kirchhoff_rod(material)
    } else {
        catheter.with_rod(material)
    };
    let tube = app
        .world_mut()
        .spawn((
            catheter,
            TubeInsertion {
                speed: 0.2,
                ..TubeInsertion::new(0.05)
            },
            // A section every 1 mm (= b): nothing slips between them.
            TubeCollision {
                sections: 1201,
                friction: 0.05,
                ..default()
            },
            Transform::from_xyz(0.0, 0.0, 0.0),
        ))
        .id();
    app.update();
    app.world_mut()
        .get_mut::<TubeInsertion>(tube)
        .unwrap()
        .target = 1.0;
    let mut worst = 0.0_f32;
    for k in 0..(6 * hz as usize) {
        app.update();
        let diverged = common::diverged(&mut app);
        assert_eq!(diverged, 0, "the catheter failed a step at {k}");
        let inside = app
            .world()
            .get::<InsertionState>(tube)
            .unwrap()
            .inserted()
            .unwrap() as f32;
        for (i, p) in sections(&app, tube, 121).iter().enumerate() {
            let s = i as f32 / 120.0 * length as f32;
            if s > length as f32 - inside + 0.01 {
                worst = worst.max(off_axis(*p));
            }
        }
    }
    let tip = sections(&app, tube, 121)[120];
    let inserted = app
        .world()
        .get::<InsertionState>(tube)
        .unwrap()
        .inserted()
        .unwrap();
    eprintln!(
        "furthest from the axis {worst:e} m (wall allows {:e}); tip at {tip}",
        radius - 0.001
    );
    assert!(
        worst < radius - 0.001 + 0.0001,
        "out of the vessel: {worst:e}"
    );
    assert!((inserted - 1.0).abs() < 1e-6, "pushed 1 m in: {inserted}");
    assert!(tip.y > 0.4, "the tip followed the bend: {tip}");
}

#[test]
fn a_tube_rests_on_every_rapier_shape_kind_and_passes_a_filtered_one() {
    // At 64 Hz a tube (b = 1 cm) dropped from 1 cm onto a fixed ball, a
    // capsule across it, a convex hull, a flat heightfield and a cuboid,
    // each with its top at y = 0 under the tube's middle, comes to rest on
    // it: after 2 s no section is inside the shape by more than 1 % of b
    // (parry's distance from the section's centre ≥ 0.99 b) and one touches
    // it (≤ 1.02 b). A cuboid in a collision group the tube does not filter
    // for is not touched: the tube falls through it.
    use bevy_rapier3d::parry::math::Pose;
    let b = 0.01_f32;
    let hull: Vec<Vec3> = [-0.6_f32, 0.6]
        .iter()
        .flat_map(|&x| [-0.2_f32, 0.0].map(move |y| (x, y)))
        .flat_map(|(x, y)| [-0.2_f32, 0.2].map(move |z| Vec3::new(x, y, z)))
        .collect();
    let shapes: Vec<(&str, Collider, Vec3)> = vec![
        ("ball", Collider::ball(0.3), Vec3::new(0.5, -0.3, 0.0)),
        (
            "capsule",
            Collider::capsule_z(0.3, 0.1),
            Vec3::new(0.5, -0.1, 0.0),
        ),
        (
            "convex hull",
            Collider::convex_hull(&hull).unwrap(),
            Vec3::new(0.5, 0.0, 0.0),
        ),
        (
            "heightfield",
            Collider::heightfield(vec![0.0; 9], 3, 3, Vec3::new(2.0, 1.0, 2.0)),
            Vec3::new(0.5, 0.0, 0.0),
        ),
        (
            "cuboid",
            Collider::cuboid(1.0, 0.1, 1.0),
            Vec3::new(0.5, -0.1, 0.0),
        ),
    ];
    for (name, collider, at) in shapes {
        let mut app = app(1.0 / 64.0, Vec3::new(0.0, -9.81, 0.0));
        let shape = app
            .world_mut()
            .spawn((RigidBody::Fixed, collider, Transform::from_translation(at)))
            .id();
        let tube = app
            .world_mut()
            .spawn((
                free_tube(1.0, 0.0, b as f64, 1e9),
                TubeCollision {
                    sections: 65,
                    ..default()
                },
                Transform::from_xyz(0.0, b + 0.01, 0.0),
            ))
            .id();
        for _ in 0..128 {
            app.update();
        }
        let collider = app.world().get::<Collider>(shape).unwrap();
        let pose = Pose::from_parts(at, Quat::IDENTITY);
        let distances: Vec<f32> = sections(&app, tube, 65)
            .iter()
            .map(|p| collider.raw.distance_to_point(&pose, *p, true))
            .collect();
        let nearest = distances.iter().copied().fold(f32::MAX, f32::min);
        eprintln!("{name}: nearest section centre {nearest:e} m from it (b = {b})");
        assert!(nearest > 0.99 * b, "{name}: into it: {nearest:e}");
        assert!(nearest < 1.02 * b, "{name}: resting on it: {nearest:e}");
    }
    // Filtered out: the cuboid in group 2 only, the tube in group 1 only.
    let mut app = app(1.0 / 64.0, Vec3::new(0.0, -9.81, 0.0));
    app.world_mut().spawn((
        RigidBody::Fixed,
        Collider::cuboid(1.0, 0.1, 1.0),
        CollisionGroups::new(Group::GROUP_2, Group::GROUP_2),
        Transform::from_xyz(0.5, -0.1, 0.0),
    ));
    let tube = app
        .world_mut()
        .spawn((
            free_tube(1.0, 0.0, b as f64, 1e9),
            TubeCollision {
                sections: 65,
                groups: CollisionGroups::new(Group::GROUP_1, Group::GROUP_1),
                ..default()
            },
            Transform::from_xyz(0.0, b + 0.01, 0.0),
        ))
        .id();
    for _ in 0..64 {
        app.update();
        assert!(
            app.world()
                .get::<TubeContacts>(tube)
                .unwrap()
                .points
                .is_empty()
        );
    }
    let y = sections(&app, tube, 65)[32].y;
    eprintln!("filtered: the tube fell to y = {y} m");
    assert!(y < -1.0, "it fell through: {y}");
}

#[test]
fn a_tube_across_a_rapier_slope_rolls_down_it() {
    // Friction's torque at the section's surface through the ECS: a solid
    // tube (b = 1 cm) lying across a rapier cuboid tilted by θ = 0.2 rad
    // (μ = 1 on both: it cannot slip) rolls down at a rolling cylinder's
    // ½ g sin θ / (3/2) t², to 2 % over 0.5 s at 1 kHz.
    let theta = 0.2_f32;
    let tilt = Quat::from_rotation_x(theta);
    let (start, end) = half_second_on_a_slope(tilt, 1.0);
    let steps = 500;
    // Downhill: the surface normal tilt · y leans towards +z.
    let along = (end - start).dot(tilt * Vec3::Z);
    let t = steps as f32 * 1e-3;
    let expected = 0.5 * 9.81 * theta.sin() / 1.5 * t * t;
    eprintln!("rolled {along:e} m down the slope (a rolling cylinder: {expected:e})");
    assert!(
        (along - expected).abs() < 0.02 * expected,
        "{along} vs {expected}"
    );
}

#[test]
fn bad_collision_settings_are_refused_once_and_the_last_section_touches_at_l() {
    // Tube A asks for 0, then 1 section, then a NaN restitution: each is a
    // `TubeRejected` naming the field, once (not every step), and A touches
    // nothing. Tube B, 0.9 m with 8 sections (7 (0.9 / 7) rounds to 0.9 +
    // 1e-16), dropped on a box, rests on it with its last section's contact
    // at exactly s = L: the contact solve takes it, nothing is refused.
    let mut app = app(1.0 / 64.0, Vec3::new(0.0, -9.81, 0.0));
    let b = 0.01;
    for z in [0.0, 1.0] {
        app.world_mut().spawn((
            RigidBody::Fixed,
            Collider::cuboid(1.0, 0.1, 0.2),
            Transform::from_xyz(0.5, -0.1, z),
        ));
    }
    let spawn = |app: &mut App, length: f64, sections: usize, z: f32| {
        app.world_mut()
            .spawn((
                free_tube(length, 0.0, b, 1e9),
                TubeCollision {
                    sections,
                    ..default()
                },
                Transform::from_xyz(0.0, b as f32 + 0.005, z),
            ))
            .id()
    };
    let a = spawn(&mut app, 1.0, 0, 0.0);
    let (length, n) = (0.9_f64, 8);
    assert!(
        (n - 1) as f64 * (length / (n - 1) as f64) > length,
        "the rounding this test is about"
    );
    let tube_b = spawn(&mut app, length, n, 1.0);
    let mut told = Vec::new();
    let run = |app: &mut App, told: &mut Vec<TubeRejected>, steps: usize| {
        for _ in 0..steps {
            app.update();
            told.extend(common::drain_rejected(app));
        }
    };
    run(&mut app, &mut told, 20);
    let fields = |told: &[TubeRejected]| -> Vec<String> {
        told.iter()
            .map(|r| {
                assert_eq!(r.entity, a, "{r}");
                r.error.to_string()
            })
            .collect()
    };
    let got = fields(&told);
    assert_eq!(got.len(), 1, "{got:?}");
    assert!(got[0].contains("TubeCollision::sections") && got[0].contains("= 0"));
    assert!(
        app.world()
            .get::<TubeContacts>(a)
            .unwrap()
            .points
            .is_empty()
    );
    app.world_mut()
        .get_mut::<TubeCollision>(a)
        .unwrap()
        .sections = 1;
    run(&mut app, &mut told, 5);
    *app.world_mut().get_mut::<TubeCollision>(a).unwrap() = TubeCollision {
        sections: 8,
        restitution: f32::NAN,
        ..default()
    };
    run(&mut app, &mut told, 5);
    let got = fields(&told);
    assert_eq!(got.len(), 3, "{got:?}");
    assert!(got[1].contains("TubeCollision::sections") && got[1].contains("= 1"));
    assert!(got[2].contains("TubeCollision::restitution"), "{}", got[2]);
    // B rests on its box, touching it at its very end.
    let lowest = sections(&app, tube_b, 8)
        .iter()
        .map(|p| p.y)
        .fold(f32::MAX, f32::min);
    assert!(lowest > 0.9 * b as f32, "through the box: {lowest}");
    let contacts = app.world().get::<TubeContacts>(tube_b).unwrap();
    assert!(
        contacts.points.iter().any(|p| p.s == 0.9_f32),
        "{:?}",
        contacts.points
    );
}
