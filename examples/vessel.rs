//! A catheter in a bent vessel: Up/Down (or W/S) feed the catheter through
//! the sheath into a vessel that turns through 90°; its cross-sections
//! touch the vessel's wall (a rapier trimesh built in code) and the
//! catheter follows the bend. The gizmos show the contacts (red: the
//! sections pushed, with the wall's normal).
//!
//! `cargo run --release --example vessel --features window,debug,collision`

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;
use bevy_tube::TubeCollision;
#[cfg(feature = "debug")]
use bevy_tube::TubeContacts;
use bevy_tube::prelude::*;

#[allow(dead_code)]
fn main() {
    let mut app = App::new();
    app.add_plugins((
        DefaultPlugins,
        RapierPhysicsPlugin::<NoUserData>::default().in_fixed_schedule(),
        TubePlugin::default(),
    ))
    // The soft rod needs 1 ms steps against the wall.
    .insert_resource(Time::<Fixed>::from_hz(1000.0))
    .insert_resource(TubeGravity(Vec3::ZERO));
    scene(&mut app);
    app.add_systems(Update, (feed_with_keys, draw_contacts));
    app.run();
}

/// The vessel's inner radius [m].
pub const RADIUS: f32 = 0.006;

/// The centreline of the vessel in the x-y plane: 0.2 m along +x from the
/// origin, a quarter circle of radius 0.25 m turning to +y, then 0.6 m
/// along +y; `(point, tangent)` at arc length `u` [m].
pub fn vessel_axis(u: f32) -> (Vec3, Vec3) {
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

/// The vessel's wall as a triangle mesh: rings every 5 mm over 1.15 m, 24
/// sides, radius [`RADIUS`].
pub fn vessel_wall() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (sides, rings) = (24_u32, (1.15_f32 / 0.005) as u32);
    let mut vertices = Vec::new();
    for i in 0..=rings {
        let (c, t) = vessel_axis(i as f32 * 0.005);
        let n2 = t.cross(Vec3::Z);
        for k in 0..sides {
            let a = k as f32 / sides as f32 * std::f32::consts::TAU;
            vertices.push(c + RADIUS * (a.cos() * Vec3::Z + a.sin() * n2));
        }
    }
    let mut indices = Vec::new();
    for i in 0..rings {
        for k in 0..sides {
            let (a, b) = (i * sides + k, i * sides + (k + 1) % sides);
            indices.push([a, b, b + sides]);
            indices.push([a, b + sides, a + sides]);
        }
    }
    (vertices, indices)
}

/// The catheter: a soft rod, 1 m, 2 mm across with a 1.4 mm lumen.
pub fn catheter() -> Tube {
    let material = TubeMaterial::new(5e7, 0.4, 1100.0).with_damping(5.0, 0.0);
    Tube::rod(1.0, 0.001, material, 20)
        .with_inner_radius(0.0007)
        .with_samples(201)
}

/// Marks the catheter.
#[derive(Component)]
pub struct Catheter;

/// Everything but the plugins, the clock and input (shared with the
/// headless test).
pub fn scene(app: &mut App) {
    app.insert_resource(ClearColor(Color::srgb(0.08, 0.09, 0.11)))
        .add_systems(Startup, setup);
}

fn setup(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let (vertices, indices) = vessel_wall();
    let mut mesh = Mesh::new(
        bevy::mesh::PrimitiveTopology::TriangleList,
        bevy::asset::RenderAssetUsages::default(),
    );
    mesh.insert_attribute(Mesh::ATTRIBUTE_POSITION, vertices.clone());
    mesh.insert_indices(bevy::mesh::Indices::U32(
        indices.iter().flatten().copied().collect(),
    ));
    mesh.compute_normals();
    commands.spawn((
        RigidBody::Fixed,
        Collider::trimesh(vertices, indices).expect("a valid mesh"),
        Friction::coefficient(0.05),
        Mesh3d(meshes.add(mesh)),
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::srgba(0.9, 0.35, 0.35, 0.35),
            alpha_mode: AlphaMode::Blend,
            double_sided: true,
            cull_mode: None,
            ..default()
        })),
        Transform::default(),
    ));
    commands.spawn((
        Catheter,
        catheter(),
        TubeInsertion {
            speed: 0.2,
            ..TubeInsertion::new(0.05)
        },
        // A section every 1 mm (= b): nothing slips between them.
        TubeCollision {
            sections: 1001,
            friction: 0.05,
            ..default()
        },
        TubeMesh { segments: 8 },
        MeshMaterial3d(materials.add(Color::srgb(0.35, 0.65, 0.95))),
        Transform::default(),
    ));
    commands.spawn((
        DirectionalLight {
            illuminance: 6000.0,
            ..default()
        },
        Transform::from_xyz(1.0, 2.0, 3.0).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(0.3, 0.25, 0.9).looking_at(Vec3::new(0.3, 0.25, 0.0), Vec3::Y),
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
    let pressed = |a: KeyCode, b: KeyCode| keys.pressed(a) || keys.pressed(b);
    let feed = pressed(KeyCode::ArrowUp, KeyCode::KeyW) as i32
        - pressed(KeyCode::ArrowDown, KeyCode::KeyS) as i32;
    f.target = (f.target + feed as f32 * f.speed * time.delta_secs()).clamp(0.05, 1.0);
}

#[cfg(feature = "debug")]
fn draw_contacts(mut gizmos: Gizmos, contacts: Query<&TubeContacts>) {
    for c in &contacts {
        for p in &c.points {
            gizmos.arrow(
                p.position,
                p.position + p.normal * 0.01,
                Color::srgb(1.0, 0.2, 0.2),
            );
        }
    }
}

#[cfg(not(feature = "debug"))]
#[allow(dead_code)]
fn draw_contacts() {}
