//! Large deformation, side by side: four soft 1 m cables (r = 1 cm,
//! E = 1e6 Pa, ρ = 1000 kg/m³: the peer benchmark's rod) clamped
//! horizontally and released under full gravity. Left, blue: the linear
//! Timoshenko beam, which can only stretch its straight line downwards (the
//! tip drops by the linear formula, 49 m, through the floor). Middle,
//! orange: the geometrically exact (Cosserat) rod, which swings down, whips
//! past the vertical and hangs with its tip 7.4 cm beyond the clamp and
//! 97.5 cm below it, as the elastica says. Green: the shear-rigid
//! (Kirchhoff) rod, the same hang to its missing shear (1 mm here) at a
//! third of the cost a step. Right, purple: the real-time cable
//! (`Tube::with_cable`: the Kirchhoff rod with isotropic bending and one
//! solve a step), the same hang at a fraction of that again.
//!
//! `cargo run --release --example soft_cable --features window`

use bevy::prelude::*;
use bevy_tube::prelude::*;

#[allow(dead_code)]
fn main() {
    let mut app = App::new();
    app.add_plugins((DefaultPlugins, TubePlugin::default()));
    scene(&mut app);
    app.run();
}

/// Everything but the plugins (shared with the headless test and the snapshot).
pub fn scene(app: &mut App) {
    app.insert_resource(ClearColor(Color::srgb(0.08, 0.09, 0.11)))
        .add_systems(Startup, setup);
}

/// The soft cable's material (E = 1 MPa, ν = 0.5, ρ = 1000 kg/m³), lightly
/// damped (α = 1/s).
pub fn material() -> TubeMaterial {
    TubeMaterial::new(1e6, 0.5, 1000.0).with_damping(1.0, 0.0)
}

/// Length and outer radius \[m\] of every cable in the scene.
pub const GEOMETRY: (f64, f64) = (1.0, 0.01);

/// Marks the rods of the scene (the Cosserat, the Kirchhoff one, the cable).
#[derive(Component)]
pub struct Rod;

fn setup(
    mut commands: Commands,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut meshes: ResMut<Assets<Mesh>>,
) {
    let clamp_height = 1.3;
    let mut cable = |tube: Tube, rgb: [f32; 3], x: f32| {
        commands
            .spawn((
                tube.with_samples(97),
                TubeMesh { segments: 16 },
                MeshMaterial3d(materials.add(StandardMaterial {
                    base_color: Color::srgb(rgb[0], rgb[1], rgb[2]),
                    perceptual_roughness: 0.45,
                    ..default()
                })),
                Transform::from_xyz(x, clamp_height, 0.0),
            ))
            .id()
    };
    let rods = [
        cable(
            Tube::rod(GEOMETRY.0, GEOMETRY.1, material(), 12),
            [0.9, 0.45, 0.1],
            -0.5,
        ),
        cable(
            Tube::kirchhoff_rod(GEOMETRY.0, GEOMETRY.1, material(), 12),
            [0.3, 0.75, 0.35],
            0.3,
        ),
        cable(
            Tube::cable(GEOMETRY.0, GEOMETRY.1, material(), 12),
            [0.65, 0.35, 0.85],
            1.1,
        ),
    ];
    cable(
        Tube::beam(GEOMETRY.0, GEOMETRY.1, material(), 12),
        [0.2, 0.45, 0.9],
        -1.3,
    );
    for rod in rods {
        commands.entity(rod).insert(Rod);
    }
    // The posts they hang from, and the floor.
    let post = meshes.add(Cuboid::new(0.06, clamp_height + 0.05, 0.06));
    let grey = materials.add(Color::srgb(0.5, 0.5, 0.55));
    for x in [-1.3, -0.5, 0.3, 1.1] {
        commands.spawn((
            Mesh3d(post.clone()),
            MeshMaterial3d(grey.clone()),
            Transform::from_xyz(x - 0.03, 0.5 * (clamp_height + 0.05), -0.04),
        ));
    }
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
        Transform::from_xyz(-0.05, 0.9, 3.0).looking_at(Vec3::new(-0.05, 0.72, 0.0), Vec3::Y),
    ));
}
