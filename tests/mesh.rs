//! The tube mesh through the ECS (CPU-side `Mesh` assets, no GPU).

#![cfg(feature = "render")]

use bevy::mesh::VertexAttributeValues;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_tube::geometry::TubeSurface;
use bevy_tube::prelude::*;
use bevy_tube::render::TubeMeshState;

/// No camera runs here, so stand in for the visibility system (which sets
/// `ViewVisibility` in `PostUpdate`): every tube is seen unless the test hides it.
#[derive(Resource)]
struct Seen(bool);

fn app() -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        TransformPlugin,
        AssetPlugin::default(),
        bevy::mesh::MeshPlugin,
    ))
    .add_plugins(TubePlugin::default())
    .insert_resource(TimeUpdateStrategy::FixedTimesteps(1))
    .insert_resource(Seen(true))
    .add_systems(
        PreUpdate,
        |seen: Res<Seen>, mut q: Query<&mut ViewVisibility>| {
            for mut v in &mut q {
                *v = if seen.0 {
                    ViewVisibility::VISIBLE
                } else {
                    ViewVisibility::HIDDEN
                };
            }
        },
    );
    app
}

fn tube() -> Tube {
    Tube::paper(
        TubeParams {
            length: 1.0,
            inner_radius: 0.01,
            outer_radius: 0.02,
            stiffness: 50.0,
            twist_stiffness: 0.05,
            density: 1000.0,
            damping: 800.0,
        },
        8,
    )
    .with_samples(11)
}

fn positions(app: &mut App, e: Entity) -> Vec<[f32; 3]> {
    let h = app.world().get::<Mesh3d>(e).expect("a Mesh3d").0.clone();
    let meshes = app.world().resource::<Assets<Mesh>>();
    match meshes.get(&h).unwrap().attribute(Mesh::ATTRIBUTE_POSITION) {
        Some(VertexAttributeValues::Float32x3(p)) => p.clone(),
        _ => panic!("positions"),
    }
}

#[test]
fn the_mesh_follows_the_samples_and_stops_updating_when_asleep() {
    let mut app = app();
    let e = app
        .world_mut()
        .spawn((
            tube(),
            TubeMesh { segments: 10 },
            Transform::from_xyz(1.0, 2.0, 3.0).with_rotation(Quat::from_rotation_y(0.7)),
        ))
        .id();
    for _ in 0..30 {
        app.update();
    }
    let p = positions(&mut app, e);
    assert_eq!(p.len(), TubeSurface::vertex_count(11, 10, true));
    // Ring i's centre, mapped to world by the entity's transform, is sample
    // i (the mesh is drawn in the entity's frame). Interpolation renders
    // `previous → current` by the overstep, which is zero at exactly one
    // fixed step per update: the mesh shows the previous samples.
    let global = *app.world().get::<GlobalTransform>(e).unwrap();
    let samples = app.world().get::<TubeSamples>(e).unwrap().previous.clone();
    for (i, f) in samples.iter().enumerate() {
        let ring = &p[i * 11..i * 11 + 10];
        let centre = ring.iter().map(|v| Vec3::from_array(*v)).sum::<Vec3>() / 10.0;
        assert!(
            (global.transform_point(centre) - f.position).length() < 1e-5,
            "ring {i}"
        );
    }
    assert!(
        samples.last().unwrap().position.y < 2.0,
        "it sags under gravity"
    );
    // Hidden: no mesh work although the tube moves.
    app.world_mut().resource_mut::<Seen>().0 = false;
    app.update();
    let hidden_from = app.world().get::<TubeMeshState>(e).unwrap().updates;
    for _ in 0..5 {
        app.update();
    }
    assert_eq!(
        app.world().get::<TubeMeshState>(e).unwrap().updates,
        hidden_from
    );
    app.world_mut().resource_mut::<Seen>().0 = true;
    // Updates while moving; none once asleep and drawn at rest.
    let mut asleep = false;
    // Unresolved high modes barely decay under the trapezoidal rule (its
    // amplification tends to 1 as ω dt grows): sleep at 1 mm/s here.
    app.world_mut()
        .get_mut::<TubeSleep>(e)
        .unwrap()
        .linear_threshold = 1e-3;
    for _ in 0..3000 {
        app.update();
        if app.world().get::<TubeSleep>(e).unwrap().sleeping {
            asleep = true;
            break;
        }
    }
    assert!(asleep, "the damped tube fell asleep");
    app.update();
    let n = app.world().get::<TubeMeshState>(e).unwrap().updates;
    for _ in 0..10 {
        app.update();
    }
    assert_eq!(app.world().get::<TubeMeshState>(e).unwrap().updates, n);
    assert!(n > 30);
}

#[test]
fn a_hostile_segment_count_is_rejected_once_and_builds_no_mesh() {
    let mut app = app();
    let e = app
        .world_mut()
        .spawn((
            tube(),
            TubeMesh {
                segments: usize::MAX,
            },
        ))
        .id();
    let drain = |app: &mut App| -> Vec<TubeRejected> {
        app.world_mut()
            .resource_mut::<Messages<TubeRejected>>()
            .drain()
            .collect()
    };
    app.update();
    app.update();
    let first = drain(&mut app);
    assert_eq!(first.len(), 1, "{first:?}");
    // Once: not again on later frames.
    for _ in 0..4 {
        app.update();
    }
    assert!(drain(&mut app).is_empty());
    assert!(app.world().get::<Mesh3d>(e).is_none());
    // A valid count afterwards builds the mesh.
    app.world_mut().get_mut::<TubeMesh>(e).unwrap().segments = 8;
    app.update();
    app.update();
    assert!(app.world().get::<Mesh3d>(e).is_some());
}

#[test]
fn a_rod_renders_through_the_same_mesh_and_its_rings_stay_round() {
    // The large-deformation rod falls through a large rotation: each ring
    // of the mesh is centred on its sample and stays a circle of radius b
    // normal to the section frame (the rod's frames are orthonormal).
    let mut app = app();
    let material =
        bevy_tube::tube_spline::beam::BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap();
    let geometry = TubeParams {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        ..TubeParams::paper_benchmark()
    };
    let e = app
        .world_mut()
        .spawn((
            Tube::paper(geometry, 6).with_rod(material).with_samples(11),
            TubeMesh { segments: 10 },
        ))
        .id();
    for _ in 0..20 {
        app.update();
    }
    let p = positions(&mut app, e);
    let samples = app.world().get::<TubeSamples>(e).unwrap().previous.clone();
    assert!(samples.last().unwrap().position.y < -0.3, "it fell");
    for (i, f) in samples.iter().enumerate() {
        let ring = &p[i * 11..i * 11 + 10];
        let centre = ring.iter().map(|v| Vec3::from_array(*v)).sum::<Vec3>() / 10.0;
        assert!((centre - f.position).length() < 1e-5, "ring {i}");
        for v in ring {
            let r = Vec3::from_array(*v) - f.position;
            assert!(
                (r.length() - 0.01).abs() < 1e-5,
                "ring {i} radius {}",
                r.length()
            );
            assert!(
                r.dot(f.rotation * Vec3::Z).abs() < 1e-5,
                "ring {i} in the section plane"
            );
        }
    }
}

#[test]
fn a_tube_whose_transform_becomes_nan_keeps_a_finite_mesh() {
    // A drawn tube whose entity's `Transform` turns NaN: the tube is refused
    // once (`GlobalTransform`) and pauses; its mesh keeps its last finite
    // vertices instead of NaN ones.
    let mut app = app();
    let e = app
        .world_mut()
        .spawn((
            tube(),
            TubeMesh::default(),
            Transform::from_xyz(0.0, 1.0, 0.0),
        ))
        .id();
    for _ in 0..3 {
        app.update();
    }
    let before = positions(&mut app, e);
    app.world_mut()
        .get_mut::<Transform>(e)
        .unwrap()
        .translation
        .x = f32::NAN;
    let mut told = Vec::new();
    for _ in 0..5 {
        app.update();
        told.extend(
            app.world_mut()
                .resource_mut::<Messages<TubeRejected>>()
                .drain(),
        );
        let now = positions(&mut app, e);
        assert_eq!(now.len(), before.len());
        assert!(now.iter().flatten().all(|x| x.is_finite()));
    }
    assert_eq!(told.len(), 1, "{told:?}");
}
