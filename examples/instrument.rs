//! An instrument drags a tube: a handle you move with the keys (arrows:
//! move in the horizontal plane, W/S: up and down, A/D: turn about the
//! vertical) carries a soft catheter-like rod welded to its tip, a rapier
//! ball weighs down its free end and bounces off the floor, and the handle
//! shows the force the tube pulls with (the arrow, 10 cm per newton).
//!
//! `cargo run --release --example instrument --features window,debug,rapier`
//!
//! The handle is a kinematic rapier body: it drives the rod's first node
//! through a `TubeAttachments` weld (exact at any rotation with the rod).
//! The ball is a dynamic rapier body: the rod's last node carries it (its
//! mass in the rod's implicit step; the floor's contact reaches the rod).
//! `TubeReactions` is what a haptic device would render.

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;
use bevy_tube::prelude::*;

#[allow(dead_code)]
fn main() {
    let mut app = App::new();
    app.add_plugins((
        DefaultPlugins,
        RapierPhysicsPlugin::<NoUserData>::default().in_fixed_schedule(),
        TubePlugin::default(),
    ));
    scene(&mut app);
    app.add_systems(Update, drive_with_keys);
    #[cfg(feature = "debug")]
    app.add_systems(Update, draw_pull);
    app.run();
}

/// Everything but the plugins and input (shared with the headless test).
pub fn scene(app: &mut App) {
    app.insert_resource(ClearColor(Color::srgb(0.08, 0.09, 0.11)))
        .add_systems(Startup, setup);
}

/// The handle the keys move.
#[derive(Component)]
pub struct Handle;

/// The dragged tube.
#[derive(Component)]
pub struct Dragged;

/// The ball on the tube's free end.
#[derive(Component)]
pub struct Weight;

/// The ball's mass [kg] and radius [m].
pub const BALL: (f32, f32) = (0.05, 0.03);

/// Where the handle starts [m].
pub const START: Vec3 = Vec3::new(-0.6, 1.5, 0.0);

/// The rest frame of a tube along +x: section axes y, z, tangent x.
fn along_x() -> Transform {
    Transform::from_rotation(Quat::from_mat3(&Mat3::from_cols(Vec3::Y, Vec3::Z, Vec3::X)))
}

fn setup(
    mut commands: Commands,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut meshes: ResMut<Assets<Mesh>>,
) {
    let handle = commands
        .spawn((
            Handle,
            RigidBody::KinematicPositionBased,
            Mesh3d(meshes.add(Cuboid::new(0.3, 0.05, 0.05))),
            MeshMaterial3d(materials.add(Color::srgb(0.75, 0.75, 0.8))),
            Transform::from_translation(START),
        ))
        .id();
    let material = TubeMaterial::new(5e6, 0.45, 1100.0).with_damping(2.0, 0.0);
    let length = 1.2;
    // The ball, centred on the tube's free end (rest: along +x from the tip).
    let end = START + Vec3::new(0.15 + length as f32, 0.0, 0.0);
    let ball = commands
        .spawn((
            Weight,
            RigidBody::Dynamic,
            Collider::ball(BALL.1),
            ColliderMassProperties::Mass(BALL.0),
            Restitution::coefficient(0.6),
            Mesh3d(meshes.add(Sphere::new(BALL.1))),
            MeshMaterial3d(materials.add(Color::srgb(0.8, 0.3, 0.25))),
            Transform::from_translation(end),
        ))
        .id();
    commands.spawn((
        Dragged,
        Tube::rod(length, 0.006, material, 12)
            .with_inner_radius(0.003)
            .with_samples(97),
        TubeMesh { segments: 12 },
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::srgb(0.9, 0.8, 0.3),
            perceptual_roughness: 0.4,
            ..default()
        })),
        // At the handle's right end, along +x; the tube starts where the
        // weld holds it (its entity at the handle's tip).
        TubeAttachments(vec![
            TubeAttachment::weld(
                handle,
                TubePoint::First,
                along_x().with_translation(Vec3::new(0.15, 0.0, 0.0)),
            ),
            TubeAttachment::weld(ball, TubePoint::Last, along_x()),
        ]),
        Transform::from_translation(START + Vec3::new(0.15, 0.0, 0.0)),
    ));
    commands.spawn((
        RigidBody::Fixed,
        Collider::cuboid(2.0, 0.05, 2.0),
        Transform::from_xyz(0.0, -0.05, 0.0),
    ));
    commands.spawn((
        Mesh3d(meshes.add(Plane3d::default().mesh().size(4.0, 4.0))),
        MeshMaterial3d(materials.add(Color::srgb(0.25, 0.27, 0.3))),
    ));
    commands.spawn((
        DirectionalLight {
            illuminance: 8000.0,
            shadow_maps_enabled: true,
            ..default()
        },
        Transform::from_xyz(2.0, 4.0, 3.0).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(0.0, 1.4, 3.2).looking_at(Vec3::new(0.0, 0.8, 0.0), Vec3::Y),
    ));
}

#[allow(dead_code)]
fn drive_with_keys(
    keys: Res<ButtonInput<KeyCode>>,
    time: Res<Time>,
    mut handle: Query<&mut Transform, With<Handle>>,
) {
    let Ok(mut t) = handle.single_mut() else {
        return;
    };
    let dt = time.delta_secs();
    let mut v = Vec3::ZERO;
    for (key, dir) in [
        (KeyCode::ArrowLeft, -Vec3::X),
        (KeyCode::ArrowRight, Vec3::X),
        (KeyCode::ArrowUp, -Vec3::Z),
        (KeyCode::ArrowDown, Vec3::Z),
        (KeyCode::KeyW, Vec3::Y),
        (KeyCode::KeyS, -Vec3::Y),
    ] {
        if keys.pressed(key) {
            v += dir;
        }
    }
    t.translation += v * 0.6 * dt;
    let turn = keys.pressed(KeyCode::KeyA) as i32 - keys.pressed(KeyCode::KeyD) as i32;
    t.rotate_y(turn as f32 * 1.5 * dt);
}

#[cfg(feature = "debug")]
fn draw_pull(
    mut gizmos: Gizmos,
    tubes: Query<&TubeReactions, With<Dragged>>,
    handle: Query<&GlobalTransform, With<Handle>>,
) {
    let (Ok(r), Ok(h)) = (tubes.single(), handle.single()) else {
        return;
    };
    if let Some(pull) = r.0.first() {
        let at = h.transform_point(Vec3::new(0.15, 0.0, 0.0));
        gizmos.arrow(at, at + pull.force * 0.1, Color::srgb(0.9, 0.2, 0.2));
    }
}
