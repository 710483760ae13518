//! A catheter fed through an introducer sheath: Up/Down (or W/S) feed it
//! in and pull it back (up to 30 cm/s), Left/Right twist it. The catheter is
//! the large-deformation rod, so what is past the sheath droops and swings
//! under its weight however far it is fed; what is behind the sheath runs
//! straight through it.
//!
//! `cargo run --release --example catheter --features window`
//!
//! (Here it feeds into open space; the vessel it follows comes with
//! collision.)

use bevy::prelude::*;
use bevy_tube::prelude::*;

#[allow(dead_code)]
fn main() {
    let mut app = App::new();
    app.add_plugins((DefaultPlugins, TubePlugin::default()));
    scene(&mut app);
    app.add_systems(Update, feed_with_keys);
    app.run();
}

/// The entry point (the sheath's mouth) [m]; the catheter feeds along +x.
pub const ENTRY: Vec3 = Vec3::new(-0.7, 1.2, 0.0);

/// Length past the entry at the start [m].
pub const START: f32 = 0.15;

/// Everything but the plugins and input (shared with the headless test).
pub fn scene(app: &mut App) {
    app.insert_resource(ClearColor(Color::srgb(0.08, 0.09, 0.11)))
        .add_systems(Startup, setup);
}

/// The catheter.
#[derive(Component)]
pub struct Catheter;

/// A 1.6 m catheter, 3 mm across with a 2 mm lumen, of a soft polymer.
pub fn catheter() -> Tube {
    let material = TubeMaterial::new(3e7, 0.45, 1100.0).with_damping(1.5, 0.0);
    Tube::rod(1.6, 0.0015, material, 24)
        .with_inner_radius(0.001)
        .with_samples(129)
}

fn setup(
    mut commands: Commands,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut meshes: ResMut<Assets<Mesh>>,
) {
    commands.spawn((
        Catheter,
        catheter(),
        TubeInsertion {
            speed: 0.3,
            twist_speed: 3.0,
            ..TubeInsertion::new(START)
        },
        TubeMesh { segments: 10 },
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::srgb(0.35, 0.65, 0.95),
            perceptual_roughness: 0.35,
            ..default()
        })),
        Transform::from_translation(ENTRY),
    ));
    // The sheath: a short grey sleeve ending at the entry.
    commands.spawn((
        Mesh3d(meshes.add(Cylinder::new(0.006, 0.25))),
        MeshMaterial3d(materials.add(Color::srgba(0.7, 0.7, 0.75, 0.6))),
        Transform::from_translation(ENTRY - Vec3::new(0.125, 0.0, 0.0))
            .with_rotation(Quat::from_rotation_z(std::f32::consts::FRAC_PI_2)),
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
        Transform::from_xyz(0.1, 1.3, 2.4).looking_at(Vec3::new(0.0, 0.8, 0.0), Vec3::Y),
    ));
}

#[allow(dead_code)]
fn feed_with_keys(
    keys: Res<ButtonInput<KeyCode>>,
    time: Res<Time>,
    mut feeds: Query<&mut TubeInsertion, With<Catheter>>,
) {
    let Ok(mut f) = feeds.single_mut() else {
        return;
    };
    let dt = time.delta_secs();
    let pressed = |a: KeyCode, b: KeyCode| keys.pressed(a) || keys.pressed(b);
    let feed = pressed(KeyCode::ArrowUp, KeyCode::KeyW) as i32
        - pressed(KeyCode::ArrowDown, KeyCode::KeyS) as i32;
    // Keep the target where the tube can follow: (0, L].
    f.target = (f.target + feed as f32 * f.speed * dt).clamp(0.05, catheter().spec.length() as f32);
    let turn = keys.pressed(KeyCode::ArrowLeft) as i32 - keys.pressed(KeyCode::ArrowRight) as i32;
    f.twist += turn as f32 * f.twist_speed * dt;
}
