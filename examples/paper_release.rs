//! The paper's Fig. 2: the release scenario (model.md) with Nelt = 1, 2, 4
//! (bright to dark, top to bottom) above a 128-element reference (blue),
//! swinging back to rest in the plane; dt = 5 ms as in the paper,
//! `PaperClamp` at the left end. Each tube is drawn 3 m below the previous.
//!
//! `cargo run --release --example paper_release --features window`

use bevy::prelude::*;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::scenario::{Release, ReleaseBc};

#[allow(dead_code)]
fn main() {
    let mut app = App::new();
    app.add_plugins((DefaultPlugins, TubePlugin::default()));
    scene(&mut app);
    app.run();
}

/// The tubes' element counts and colours (the reference last).
pub const RUNS: [(usize, [f32; 3]); 4] = [
    (1, [1.0, 0.85, 0.35]),
    (2, [0.95, 0.55, 0.2]),
    (4, [0.7, 0.25, 0.1]),
    (128, [0.3, 0.6, 0.95]),
];

/// Everything but the plugins (shared with the headless smoke test).
pub fn scene(app: &mut App) {
    app.insert_resource(Time::<Fixed>::from_seconds(0.005))
        .insert_resource(TubeGravity(Vec3::ZERO))
        .insert_resource(ClearColor(Color::srgb(0.97, 0.97, 0.95)))
        .add_systems(Startup, setup)
        .add_systems(Update, release_new_tubes);
}

/// Marks a tube that still has to be put into the released initial state.
#[derive(Component)]
pub struct Unreleased(pub usize);

fn setup(mut commands: Commands, mut materials: ResMut<Assets<StandardMaterial>>) {
    for (k, (n, c)) in RUNS.into_iter().enumerate() {
        let r = Release::new(n, ReleaseBc::Clamped);
        let mut tube = Tube::paper(r.params, n)
            .with_supports(r.config().supports)
            .with_samples(129);
        tube.spec.rest = r.config().rest;
        commands.spawn((
            tube,
            Unreleased(n),
            TubeLoads {
                gravity_scale: 0.0,
                ..default()
            },
            TubeSleep {
                enabled: false,
                ..default()
            },
            TubeMesh { segments: 24 },
            Transform::from_xyz(0.0, -3.0 * k as f32, 0.0),
            MeshMaterial3d(materials.add(StandardMaterial {
                base_color: Color::srgb(c[0], c[1], c[2]),
                perceptual_roughness: 0.6,
                ..default()
            })),
        ));
    }
    commands.spawn((
        DirectionalLight {
            illuminance: 9000.0,
            ..default()
        },
        Transform::from_xyz(3.0, 5.0, 12.0).looking_at(Vec3::new(6.0, 0.0, 0.0), Vec3::Y),
    ));
    // Framing the planar motion: the tubes along +x, swinging in y.
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(6.0, -3.5, 21.0).looking_at(Vec3::new(6.0, -3.5, 0.0), Vec3::Y),
    ));
}

/// Once a tube's body exists, give it the release scenario's initial state
/// (static under the tip force and torque, then released).
fn release_new_tubes(
    mut commands: Commands,
    mut tubes: Query<(Entity, &Unreleased, &mut TubeBody)>,
) {
    for (e, u, mut body) in &mut tubes {
        let r = Release::new(u.0, ReleaseBc::Clamped);
        if let Some(paper) = body.paper_mut()
            && r.initialise(paper).is_ok()
        {
            commands.entity(e).remove::<Unreleased>();
        }
    }
}
