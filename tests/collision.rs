//! Collision through the ECS (feature `collision`): tubes against rapier
//! colliders, resolved through the tube's factorisation.
#![cfg(feature = "collision")]

mod common;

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
    Tube::new(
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

fn sections(app: &App, tube: Entity, n: usize) -> Vec<Vec3> {
    let body = app.world().get::<TubeBody>(tube).unwrap();
    let global = app.world().get::<GlobalTransform>(tube).unwrap();
    let l = body.model().config().params.length;
    (0..n)
        .map(|i| {
            body.position_at((l * i as f64 / (n - 1) as f64) as f32, global)
                .unwrap()
        })
        .collect()
}

#[test]
fn a_tube_dropped_on_a_rapier_box_comes_to_rest_on_it() {
    // A 1 m tube (b = 1 cm) dropped from 2 cm above a fixed rapier cuboid
    // (top at y = 0): after 2 s every section is out of the box to 1 % of b,
    // it rests on it, and no section moves by more than 1e-6 m a step.
    let mut app = app(1.0 / 64.0, Vec3::new(0.0, -9.81, 0.0));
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
            let n = model.config().elements;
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
            let diverged = app
                .world_mut()
                .resource_mut::<Messages<TubeDiverged>>()
                .drain()
                .count();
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
            Tube::new(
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
