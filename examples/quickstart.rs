//! The smallest tube app: a soft hose hanging under gravity from a fixed
//! point, with an orbit camera (drag with the left mouse button, scroll to zoom).
//!
//! `cargo run --release --example quickstart --features window`

use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::prelude::*;
use bevy_tube::prelude::*;

#[allow(dead_code)]
fn main() {
    let mut app = App::new();
    app.add_plugins((DefaultPlugins, TubePlugin::default().with_substeps(4)));
    scene(&mut app);
    app.run();
}

/// Everything but the plugins (shared with the headless smoke test).
pub fn scene(app: &mut App) {
    app.insert_resource(ClearColor(Color::srgb(0.08, 0.09, 0.11)))
        .add_systems(Startup, setup)
        .add_systems(Update, orbit_camera);
}

/// A 1.5 m silicone hose (Shore 50A), 20 mm outer and 16 mm inner radius,
/// clamped horizontally at its left end: a large-deformation cable, so it
/// droops on the elastica (its weight is some 90 times what its bending
/// stiffness could hold straight). Mass damping `α = 2/s` settles it in a
/// few seconds.
pub fn hose() -> Tube {
    Tube::cable(
        1.5,
        0.02,
        TubeMaterial::SILICONE_RUBBER.with_damping(2.0, 0.0),
        24,
    )
    .with_inner_radius(0.016)
    .with_samples(97)
}

fn setup(
    mut commands: Commands,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut meshes: ResMut<Assets<Mesh>>,
) {
    commands.spawn((
        hose(),
        TubeMesh { segments: 20 },
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::srgb(0.9, 0.45, 0.1),
            perceptual_roughness: 0.45,
            ..default()
        })),
        Transform::from_xyz(-0.75, 1.2, 0.0),
    ));
    // The post the hose hangs from.
    commands.spawn((
        Mesh3d(meshes.add(Cuboid::new(0.06, 1.3, 0.06))),
        MeshMaterial3d(materials.add(Color::srgb(0.5, 0.5, 0.55))),
        Transform::from_xyz(-0.78, 0.6, 0.0),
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
        Transform::from_xyz(0.0, 1.0, 2.4).looking_at(Vec3::new(0.0, 0.8, 0.0), Vec3::Y),
        Orbit {
            target: Vec3::new(0.0, 0.8, 0.0),
            yaw: 0.35,
            pitch: 0.25,
            distance: 2.4,
        },
    ));
}

/// A minimal orbit camera.
#[derive(Component)]
pub struct Orbit {
    pub target: Vec3,
    pub yaw: f32,
    pub pitch: f32,
    pub distance: f32,
}

fn orbit_camera(
    mut cams: Query<(&mut Orbit, &mut Transform)>,
    buttons: Option<Res<ButtonInput<MouseButton>>>,
    motion: Option<Res<AccumulatedMouseMotion>>,
    scroll: Option<Res<AccumulatedMouseScroll>>,
) {
    for (mut o, mut t) in &mut cams {
        if let (Some(b), Some(m)) = (&buttons, &motion)
            && b.pressed(MouseButton::Left)
        {
            o.yaw -= m.delta.x * 0.005;
            o.pitch = (o.pitch + m.delta.y * 0.005).clamp(-1.4, 1.4);
        }
        if let Some(s) = &scroll {
            o.distance = (o.distance * (1.0 - 0.1 * s.delta.y)).clamp(0.3, 20.0);
        }
        let dir = Vec3::new(
            o.yaw.sin() * o.pitch.cos(),
            o.pitch.sin(),
            o.yaw.cos() * o.pitch.cos(),
        );
        *t = Transform::from_translation(o.target + dir * o.distance).looking_at(o.target, Vec3::Y);
    }
}
