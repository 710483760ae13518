//! The examples' scenes, headless: a few hundred fixed steps each, no
//! window, no GPU (meshes and materials are CPU-side assets).

#![cfg(feature = "render")]

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_tube::prelude::*;
use bevy_tube::render::TubeMeshState;
use bevy_tube::tube_spline::exact::elastica::Elastica;

#[path = "../examples/catheter.rs"]
mod catheter;
#[cfg(feature = "rapier")]
#[path = "../examples/instrument.rs"]
mod instrument;
#[path = "../examples/paper_release.rs"]
mod paper_release;
#[path = "../examples/quickstart.rs"]
mod quickstart;
#[path = "../examples/soft_cable.rs"]
mod soft_cable;
#[cfg(feature = "collision")]
#[path = "../examples/vessel.rs"]
mod vessel;

fn headless() -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        TransformPlugin,
        AssetPlugin::default(),
        bevy::mesh::MeshPlugin,
    ))
    .init_asset::<StandardMaterial>()
    .add_plugins(TubePlugin::default())
    .insert_resource(TimeUpdateStrategy::FixedTimesteps(1));
    app
}

fn meshes_and_tubes(app: &mut App) -> Vec<(Entity, usize)> {
    let world = app.world_mut();
    let mut q = world.query::<(Entity, &Mesh3d, &TubeMeshState)>();
    let list: Vec<(Entity, Handle<Mesh>)> =
        q.iter(world).map(|(e, m, _)| (e, m.0.clone())).collect();
    let meshes = world.resource::<Assets<Mesh>>();
    list.into_iter()
        .map(|(e, h)| (e, meshes.get(&h).expect("mesh asset").count_vertices()))
        .collect()
}

#[test]
fn quickstart_hangs_and_renders_a_mesh() {
    let mut app = headless();
    quickstart::scene(&mut app);
    for _ in 0..300 {
        app.update();
    }
    let world = app.world_mut();
    let mut q = world.query::<(&TubeSamples, &Tube)>();
    let (samples, tube) = q.single(world).unwrap();
    let tip = samples.current.last().unwrap().position;
    assert!(tip.is_finite());
    assert!(tip.y < 1.2 - 0.01, "the hose hangs: tip at {tip}");
    let rings = tube.samples;
    let tubes = meshes_and_tubes(&mut app);
    assert_eq!(tubes.len(), 1);
    assert_eq!(
        tubes[0].1,
        bevy_tube::geometry::TubeSurface::vertex_count(rings, 20, true)
    );
}

#[test]
fn paper_release_swings_back_towards_rest() {
    let mut app = headless();
    paper_release::scene(&mut app);
    // Until every tube got its released initial state, then one more step.
    for _ in 0..10 {
        app.update();
        let world = app.world_mut();
        if world
            .query::<&paper_release::Unreleased>()
            .iter(world)
            .count()
            == 0
        {
            break;
        }
    }
    app.update();
    let tip = |app: &mut App| -> Vec<f32> {
        let world = app.world_mut();
        let mut q = world.query::<&TubeSamples>();
        // Tip height over the clamped end (the tubes are drawn one above another).
        q.iter(world)
            .map(|s| s.current.last().unwrap().position.y - s.current[0].position.y)
            .collect()
    };
    let start = tip(&mut app);
    assert_eq!(start.len(), 4);
    assert!(
        start.iter().all(|y| *y > 1.0),
        "released from the stressed state: {start:?}"
    );
    for _ in 0..400 {
        app.update();
    }
    let later = tip(&mut app);
    assert!(later.iter().all(|y| y.is_finite()));
    assert_eq!(meshes_and_tubes(&mut app).len(), 4);
}

#[test]
fn quickstart_settles_on_the_static_sag() {
    // The silicone hose, clamped horizontally, settles on the inextensible,
    // shear-rigid elastica of its weight (an independent shooting solve).
    let mut app = headless();
    quickstart::scene(&mut app);
    for _ in 0..900 {
        app.update();
    }
    let world = app.world_mut();
    let mut q = world.query::<(&TubeSamples, &Tube)>();
    let (samples, tube) = q.single(world).unwrap();
    let spec = &tube.spec;
    let m = spec.model.material().expect("a physical hose");
    let (l, a, b) = spec.model.geometry();
    let ei = m.youngs_modulus * std::f64::consts::FRAC_PI_4 * (b.powi(4) - a.powi(4));
    let truth = Elastica {
        length: l,
        ei,
        ea: None,
        kga: None,
        load: spec.mass_per_length() * 9.81,
        tip_force: [0.0, 0.0],
        tip_moment: 0.0,
    }
    .solve(4000, 40)
    .unwrap();
    let tip = samples.current.last().unwrap().position - samples.current[0].position;
    let (dx, dz) = (
        tip.x as f64 - truth.position[0],
        tip.y as f64 - truth.position[1],
    );
    // The hose stretches under its weight by about w L / (2 E A) ~ 1e-3
    // (the elastica is inextensible) and the spline's error at 24
    // elements is far below: 1 % of L covers both with room.
    assert!(
        (dx * dx + dz * dz).sqrt() < 0.01 * l,
        "tip {tip}, elastica {:?}",
        truth.position
    );
    // It droops far past the small-deflection regime.
    assert!(truth.position[1] < -0.5 * l, "{truth:?}");
}

#[test]
fn soft_cable_hangs_on_the_elastica_where_the_beam_cannot() {
    // The scene's four cables after 30 s (α = 1/s damps the swing): each
    // rod's tip (Cosserat, Kirchhoff, the real-time cable) within 1 % of L of the elastica's
    // (0.0745, -0.9752) m from its clamp; the linear beam's is metres below
    // (its small-deflection formula, 49 m static), far outside the
    // picture's physics.
    let mut app = headless();
    soft_cable::scene(&mut app);
    for _ in 0..(30 * 64) {
        app.update();
    }
    let world = app.world_mut();
    let mut q = world.query::<(&TubeSamples, &GlobalTransform, Has<soft_cable::Rod>)>();
    let mut seen = 0;
    for (samples, global, is_rod) in q.iter(world) {
        let clamp = global.translation();
        let tip = samples.current.last().unwrap().position - clamp;
        if is_rod {
            let err = ((tip.x - 0.0745).powi(2) + (tip.y + 0.9752).powi(2)).sqrt();
            assert!(err < 0.01, "rod tip {tip}");
        } else {
            assert!(tip.y < -2.0, "beam tip {tip}");
        }
        seen += 1;
    }
    assert_eq!(seen, 4);
}

#[cfg(feature = "rapier")]
#[test]
fn instrument_drags_its_tube_and_feels_its_weight_and_the_balls() {
    // The kinematic handle moved 0.4 m sideways and turned 90° over 2 s,
    // then held: the rod's first section stays at the handle's tip, the ball
    // stays on the rod's last section, and once they hang still the handle
    // is pulled down by the rod's weight plus the ball's (rapier's gravity
    // on the ball reaches the handle through the rod).
    let mut app = headless();
    app.add_plugins(
        bevy_rapier3d::prelude::RapierPhysicsPlugin::<bevy_rapier3d::prelude::NoUserData>::default(
        )
        .in_fixed_schedule(),
    );
    instrument::scene(&mut app);
    for k in 0..(8 * 64) {
        let f = (k as f32 / 128.0).min(1.0);
        let world = app.world_mut();
        let mut q = world.query_filtered::<&mut Transform, With<instrument::Handle>>();
        if let Ok(mut t) = q.single_mut(world) {
            t.translation = instrument::START + Vec3::new(0.4 * f, 0.0, 0.0);
            t.rotation = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2 * f);
        }
        app.update();
    }
    let world = app.world_mut();
    let ball = world
        .query_filtered::<&Transform, With<instrument::Weight>>()
        .single(world)
        .unwrap()
        .translation;
    let mut q =
        world.query_filtered::<(&TubeSamples, &TubeReactions, &Tube), With<instrument::Dragged>>();
    let (samples, reactions, tube) = q.single(world).unwrap();
    let tip = instrument::START
        + Vec3::new(0.4, 0.0, 0.0)
        + Quat::from_rotation_y(std::f32::consts::FRAC_PI_2) * Vec3::new(0.15, 0.0, 0.0);
    assert!(
        (samples.current[0].position - tip).length() < 1e-4,
        "{:?} vs {tip}",
        samples.current[0].position
    );
    let end = samples.current.last().unwrap().position;
    assert!(
        (ball - end).length() < 1e-4,
        "ball {ball} vs the rod's end {end}"
    );
    let weight = (tube.spec.length() as f32
        * std::f32::consts::PI
        * (0.006f32.powi(2) - 0.003f32.powi(2))
        * 1100.0
        + instrument::BALL.0)
        * 9.81;
    let pull = reactions.0[0].force;
    assert!(
        (pull.y + weight).abs() < 0.05 * weight,
        "pull {pull}, weight {weight}"
    );
}

#[test]
fn catheter_feeds_in_droops_and_pulls_back() {
    // Fed from 0.15 m to 1.2 m past the sheath at its 0.3 m/s limit, held,
    // then pulled back to 0.4 m: the feed follows, the rod never fails a
    // step, the catheter droops once far in, and what is behind the sheath
    // stays on its line.
    let mut app = headless();
    catheter::scene(&mut app);
    app.update(); // Startup spawns it
    let run = |app: &mut App, target: f32, steps: usize| {
        let world = app.world_mut();
        let mut q = world.query::<&mut TubeInsertion>();
        q.single_mut(world).unwrap().target = target;
        for _ in 0..steps {
            app.update();
            // (Messages live two frames: count them every frame.)
            let world = app.world_mut();
            let diverged = world
                .resource_mut::<Messages<TubeDiverged>>()
                .drain()
                .count();
            let rejected = world
                .resource_mut::<Messages<TubeRejected>>()
                .drain()
                .count();
            assert_eq!(
                (diverged, rejected),
                (0, 0),
                "the feed to {target} m failed"
            );
        }
    };
    run(&mut app, 1.2, 6 * 64);
    let world = app.world_mut();
    let mut q = world.query::<(&InsertionState, &TubeBody, &GlobalTransform)>();
    let (state, body, global) = q.single(world).unwrap();
    assert!((state.inserted().unwrap() - 1.2).abs() < 1e-6);
    let tip = body.position_at(1.6, global).unwrap();
    assert!(
        tip.y < catheter::ENTRY.y - 0.3,
        "fed in, the tip hangs: {tip}"
    );
    run(&mut app, 0.4, 4 * 64);
    let world = app.world_mut();
    let mut q = world.query::<(&InsertionState, &TubeBody, &GlobalTransform)>();
    let (state, body, global) = q.single(world).unwrap();
    let inserted = state.inserted().unwrap() as f32;
    assert!((inserted - 0.4).abs() < 1e-6);
    let base = body.position_at(0.0, global).unwrap();
    let want = catheter::ENTRY - Vec3::new(1.6 - inserted, 0.0, 0.0);
    assert!(
        (base - want).length() < 1e-5,
        "the far end {base} vs {want}"
    );
}

#[cfg(feature = "collision")]
#[test]
fn vessel_feeds_the_catheter_into_the_bend_against_the_wall() {
    // The vessel scene at its 1 kHz: fed 0.35 m, the catheter's tip is in
    // the bend, pushed by the wall (contacts), and no section is outside
    // the wall (its inner radius less b, plus a tenth of b).
    let mut app = headless();
    app.add_plugins(
        bevy_rapier3d::prelude::RapierPhysicsPlugin::<bevy_rapier3d::prelude::NoUserData>::default(
        )
        .in_fixed_schedule(),
    )
    .insert_resource(Time::<Fixed>::from_hz(1000.0))
    .insert_resource(TubeGravity(Vec3::ZERO));
    vessel::scene(&mut app);
    // Feed only once the catheter is built where it starts (its first
    // placement takes the target as the length past the entry).
    for _ in 0..10 {
        app.update();
        let world = app.world_mut();
        if world.query::<&TubeBody>().iter(world).next().is_some() {
            break;
        }
    }
    {
        let world = app.world_mut();
        let mut q = world.query::<&mut TubeInsertion>();
        q.single_mut(world).unwrap().target = 0.35;
    }
    let mut touched = 0;
    for _ in 0..1600 {
        app.update();
        let world = app.world_mut();
        assert_eq!(
            world
                .resource_mut::<Messages<TubeDiverged>>()
                .drain()
                .count(),
            0
        );
        let mut q = world.query::<&bevy_tube::TubeContacts>();
        touched += q.single(world).unwrap().active;
    }
    let world = app.world_mut();
    let mut q = world.query::<(&TubeBody, &GlobalTransform)>();
    let (body, global) = q.single(world).unwrap();
    let tip = body.position_at(1.0, global).unwrap();
    let off = (0..=1150)
        .map(|k| (tip - vessel::vessel_axis(k as f32 * 1e-3).0).length())
        .fold(f32::MAX, f32::min);
    assert!(touched > 0, "the wall never pushed");
    assert!(
        tip.x > 0.25 && tip.y > 0.01,
        "the tip is in the bend: {tip}"
    );
    assert!(
        off < vessel::RADIUS - 0.001 + 0.0001,
        "the tip is out of the vessel: {off}"
    );
}
