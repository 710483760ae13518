//! Attachments through the ECS: a tube held by an instrument entity, the
//! reaction it exerts on it, and large rigid motion of the instrument.

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::Field;
use bevy_tube::tube_spline::beam::BeamMaterial;

fn app() -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, TubePlugin::default()))
        .insert_resource(TimeUpdateStrategy::FixedTimesteps(1));
    app
}

/// The rest frame of a tube along +x (`RestShape::along_x`): section axes
/// global y and z, tangent global x.
fn along_x() -> Transform {
    Transform::from_rotation(Quat::from_mat3(&Mat3::from_cols(Vec3::Y, Vec3::Z, Vec3::X)))
}

fn geometry() -> TubeParams {
    TubeParams {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        ..TubeParams::paper_benchmark()
    }
}

#[test]
fn a_beam_held_by_an_instrument_weighs_on_it() {
    // A stiff, damped Timoshenko beam welded at node 0 to an instrument at
    // the origin, under gravity: once settled, the tube pulls the instrument
    // down by its weight m g and twists it by the weight's moment m g L/2
    // about the attachment (equilibrium of the tube; the sag is 1e-4 L, so the
    // lever arm is L/2 to that order).
    let mut app = app();
    let mut material = BeamMaterial::from_poisson(1e9, 0.3, 1000.0).unwrap();
    material.mass_damping = 40.0;
    let instrument = app.world_mut().spawn(Transform::default()).id();
    let tube = app
        .world_mut()
        .spawn((
            Tube::paper(geometry(), 8).with_beam(material),
            TubeAttachments(vec![TubeAttachment::weld(
                instrument,
                TubePoint::First,
                along_x(),
            )]),
            TubeSleep {
                enabled: false,
                ..default()
            },
        ))
        .id();
    for _ in 0..600 {
        app.update();
    }
    let g = app.world().resource::<TubeGravity>().0;
    let area = std::f32::consts::PI * 0.01 * 0.01;
    let weight = g * (1000.0 * area * 1.0);
    let r = app.world().get::<TubeReactions>(tube).unwrap().0[0];
    assert_eq!(r.target, Some(instrument));
    assert!(
        (r.force - weight).length() < 1e-3 * weight.length(),
        "{:?} vs {weight:?}",
        r.force
    );
    let moment = Vec3::new(0.5, 0.0, 0.0).cross(weight);
    assert!(
        (r.torque - moment).length() < 2e-3 * moment.length(),
        "{:?} vs {moment:?}",
        r.torque
    );
}

#[test]
fn a_rod_follows_its_instrument_through_half_a_turn_and_stores_no_energy() {
    rod_follows_its_instrument(Tube::with_rod, 1e-4);
}

#[test]
fn a_kirchhoff_rod_follows_its_instrument_through_half_a_turn_and_stores_no_energy() {
    rod_follows_its_instrument(Tube::with_kirchhoff_rod, 1e-4);
}

#[test]
fn a_real_time_cable_follows_its_instrument_through_half_a_turn_and_stores_no_energy() {
    // The midpoint rule's velocity keeps a period-two mode of the stiff
    // axial modes (2e-10 m a step here, decaying by 0.2 % a step), which
    // the controlled dissipation's force shows in proportion to χ: the
    // cable's χ = 2 puts ±1.2e-4 N on the clamp where it fell asleep
    // (χ = 0.1: 2e-8 N).
    rod_follows_its_instrument(Tube::with_cable, 1e-3);
}

/// A large-deformation rod (`model`: the Cosserat one, the shear-rigid one
/// or the real-time cable; E = 1e8 Pa: a softer one turned this fast winds
/// into a loop, which is physics, not the coupling) welded to a handle that
/// moves 0.3 m and turns 180° about the vertical over 2 s: settled, the
/// tube is its rest shape carried by the handle (no energy from rigid
/// motion), and the handle feels no load (below `reaction_bound` of the
/// bending force scale).
fn rod_follows_its_instrument(model: fn(Tube, BeamMaterial) -> Tube, reaction_bound: f32) {
    let mut app = app();
    app.insert_resource(TubeGravity(Vec3::ZERO));
    let mut material = BeamMaterial::from_poisson(1e8, 0.5, 1000.0).unwrap();
    material.mass_damping = 8.0;
    let handle = app.world_mut().spawn(Transform::default()).id();
    let offset = along_x();
    let tube = app
        .world_mut()
        .spawn((
            model(Tube::paper(geometry(), 8), material),
            TubeAttachments(vec![TubeAttachment::weld(handle, TubePoint::First, offset)]),
        ))
        .id();
    let dt = app
        .world()
        .resource::<Time<Fixed>>()
        .timestep()
        .as_secs_f32();
    let steps = (2.0 / dt) as usize;
    for k in 0..steps + (4.0 / dt) as usize {
        let f = (k.min(steps) as f32 / steps as f32).min(1.0);
        // Smooth in time: no jerk at the start or the end.
        let w = f * f * (3.0 - 2.0 * f);
        *app.world_mut().get_mut::<Transform>(handle).unwrap() =
            Transform::from_xyz(0.3 * w, 0.0, 0.0)
                .with_rotation(Quat::from_rotation_y(std::f32::consts::PI * w));
        app.update();
    }
    let body = app.world().get::<TubeBody>(tube).unwrap();
    let e = body.model().energies();
    assert!(e.elastic_position < 1e-9, "{e:?}");
    // Rest shape carried by the handle: along +x from the origin, turned by
    // 180° about y: along -x from (0.3, 0, 0).
    for j in 0..=8 {
        let p = body.model().position_at(j as f64 / 8.0).unwrap();
        let want = nalgebra::Vector3::new(0.3 - j as f64 / 8.0, 0.0, 0.0);
        assert!((p - want).norm() < 1e-5, "node {j}: {p:?} vs {want:?}");
    }
    let _ = body.model().node_dofs(Field::Position, 0).unwrap();
    // The handle feels under `reaction_bound` of the rod's bending force
    // scale EI/L² (0.79 N; what is left is the damped motion's inertia).
    let r = app.world().get::<TubeReactions>(tube).unwrap().0[0];
    let scale = 1e8 * std::f32::consts::FRAC_PI_4 * 1e-8;
    assert!(
        r.force.length() < reaction_bound * scale && r.torque.length() < reaction_bound * scale,
        "{r:?}"
    );
}

fn drain_rejected(app: &mut App) -> Vec<TubeRejected> {
    app.world_mut()
        .resource_mut::<Messages<TubeRejected>>()
        .drain()
        .collect()
}

#[test]
fn an_attachment_to_an_entity_without_a_transform_is_rejected() {
    let mut first = app();
    let nowhere = first.world_mut().spawn_empty().id();
    let tube = first
        .world_mut()
        .spawn((
            Tube::paper(geometry(), 4),
            TubeAttachments(vec![TubeAttachment::ball(
                nowhere,
                TubePoint::First,
                Transform::default(),
            )]),
        ))
        .id();
    first.update();
    first.update();
    let rejected = drain_rejected(&mut first);
    assert!(rejected.iter().any(|r| r.entity == tube), "{rejected:?}");
    // A node without a support: the attachment holds it, adding the
    // support itself (no refusal, the node held where the target is).
    let mut app2 = app();
    let handle = app2.world_mut().spawn(Transform::default()).id();
    let t2 = app2
        .world_mut()
        .spawn((
            Tube::paper(geometry(), 4),
            TubeAttachments(vec![TubeAttachment::weld(
                handle,
                TubePoint::Last,
                Transform::default(),
            )]),
        ))
        .id();
    app2.update();
    app2.update();
    let rejected = drain_rejected(&mut app2);
    assert!(rejected.is_empty(), "{rejected:?}");
    let held = &app2
        .world()
        .get::<TubeBody>(t2)
        .unwrap()
        .model()
        .spec()
        .supports;
    assert!(
        held.iter().any(|s| s.node == 4 && s.holds == Holds::Both),
        "{held:?}"
    );
}

#[test]
fn the_papers_tube_follows_a_translated_instrument_rigidly() {
    // A linear model under a translation of its held end (no rotation): once
    // the handle stops, every node has moved by the translation and the
    // energy is gone (the paper's model is translation-invariant).
    let mut app = app();
    app.insert_resource(TubeGravity(Vec3::ZERO));
    let handle = app.world_mut().spawn(Transform::default()).id();
    let params = TubeParams {
        length: 1.0,
        stiffness: 200.0,
        twist_stiffness: 5.0,
        damping: 100.0,
        ..TubeParams::paper_benchmark()
    };
    let tube = app
        .world_mut()
        .spawn((
            Tube::paper(params, 8),
            TubeAttachments(vec![TubeAttachment::weld(
                handle,
                TubePoint::First,
                along_x(),
            )]),
            TubeSleep {
                enabled: false,
                ..default()
            },
        ))
        .id();
    let shift = Vec3::new(0.05, -0.1, 0.02);
    for k in 0..600 {
        let w = (k as f32 / 100.0).min(1.0);
        *app.world_mut().get_mut::<Transform>(handle).unwrap() =
            Transform::from_translation(shift * w);
        app.update();
    }
    // What is left is the unresolved high modes, which the trapezoidal rule
    // barely damps at ω dt ≫ 1 (~1e-6 m here): under 1 % of the elastic
    // energy the move stored (1.4e-3 J).
    let body = app.world().get::<TubeBody>(tube).unwrap();
    let e = body.model().energies();
    assert!(e.elastic_position + e.elastic_rotation < 1e-5, "{e:?}");
    for j in 0..=8 {
        let d = body.model().node_dofs(Field::Position, j).unwrap().value;
        let want = nalgebra::Vector3::new(shift.x as f64, shift.y as f64, shift.z as f64);
        assert!((d - want).norm() < 1e-5, "node {j}: {d:?}");
    }
}

#[test]
fn a_rod_whose_step_cannot_converge_is_reset_and_reported_not_frozen() {
    // A regression: the rod's Newton failure (after its step halving) left
    // the tube's state as it was, every step, silently: a frozen tube. The
    // rod here may take one Newton iteration a step to a tolerance no
    // iteration reaches, and its handle moves: the step fails, the tube
    // is reset to rest and `TubeDiverged` says so.
    let mut app = app();
    let material = BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap();
    let handle = app.world_mut().spawn(Transform::default()).id();
    let tube = app
        .world_mut()
        .spawn((
            Tube::paper(geometry(), 8).with_rod(material),
            TubeAttachments(vec![TubeAttachment::weld(
                handle,
                TubePoint::First,
                along_x(),
            )]),
        ))
        .id();
    for _ in 0..5 {
        app.update();
    }
    let steps_before = app.world().get::<TubeBody>(tube).unwrap().model().steps();
    assert!(steps_before > 0);
    let rod = app
        .world_mut()
        .get_mut::<TubeBody>(tube)
        .unwrap()
        .into_inner()
        .rod_mut()
        .unwrap();
    let options = bevy_tube::tube_spline::RodOptions {
        max_iterations: 1,
        tolerance: 1e-15,
        ..rod.options()
    };
    rod.set_options(options).unwrap();
    *app.world_mut().get_mut::<Transform>(handle).unwrap() =
        Transform::from_xyz(0.0, 0.05, 0.0).with_rotation(Quat::from_rotation_y(0.2));
    app.update();
    let diverged: Vec<TubeDiverged> = app
        .world_mut()
        .resource_mut::<Messages<TubeDiverged>>()
        .drain()
        .collect();
    assert_eq!(diverged.len(), 1, "{diverged:?}");
    assert_eq!(diverged[0].entity, tube);
    // Reset: back to rest, step count restarted.
    let body = app.world().get::<TubeBody>(tube).unwrap();
    assert_eq!(body.model().steps(), 0);
    let e = body.model().energies();
    assert!(e.total() < 1e-12, "{e:?}");
}

#[test]
fn a_despawned_or_non_finite_target_is_refused_once_per_cause_naming_it() {
    // A tube held by a handle that is despawned: one TubeRejected in 20
    // steps (not one a step), naming the target as Bevy prints entities.
    // Held by a new handle, the cause clears; that handle's NaN pose is a
    // new cause, told once, and the tube writes no NaN; despawned, it is
    // told again.
    let mut app = app();
    let spawn_handle = |app: &mut App| app.world_mut().spawn(Transform::default()).id();
    let handle = spawn_handle(&mut app);
    let tube = app
        .world_mut()
        .spawn((
            Tube::paper(geometry(), 4),
            TubeAttachments(vec![TubeAttachment::ball(
                handle,
                TubePoint::First,
                Transform::default(),
            )]),
        ))
        .id();
    let run = |app: &mut App, told: &mut Vec<TubeRejected>, steps: usize| {
        for _ in 0..steps {
            app.update();
            told.extend(drain_rejected(app));
            let samples = app.world().get::<TubeSamples>(tube).unwrap();
            assert!(
                samples.current.iter().all(|f| f.position.is_finite()),
                "{samples:?}"
            );
        }
    };
    let mut told = Vec::new();
    run(&mut app, &mut told, 3);
    assert!(told.is_empty(), "{told:?}");
    app.world_mut().despawn(handle);
    run(&mut app, &mut told, 20);
    assert_eq!(told.len(), 1, "{told:?}");
    assert_eq!((told[0].entity, told[0].target), (tube, Some(handle)));
    let text = told[0].to_string();
    assert!(
        text.contains(&format!("target {handle}"))
            && text.contains(&format!("tube {tube}"))
            && !text.contains(&handle.to_bits().to_string()),
        "{text}"
    );
    let second = spawn_handle(&mut app);
    app.world_mut().get_mut::<TubeAttachments>(tube).unwrap().0[0].target = second;
    run(&mut app, &mut told, 5);
    assert_eq!(told.len(), 1, "{told:?}");
    app.world_mut()
        .get_mut::<Transform>(second)
        .unwrap()
        .translation
        .x = f32::NAN;
    run(&mut app, &mut told, 20);
    assert_eq!(told.len(), 2, "{told:?}");
    assert_eq!(told[1].target, Some(second));
    assert!(
        matches!(
            told[1].error,
            bevy_tube::tube_spline::TubeError::NonFinite {
                field: "attachment.target"
            }
        ),
        "{}",
        told[1]
    );
    app.world_mut().despawn(second);
    run(&mut app, &mut told, 5);
    assert_eq!(told.len(), 3, "{told:?}");
}

/// Twist changes bending through the ECS: a 1 m nylon tube (r = 1 cm, 8
/// elements) welded to two handles, the far one brought 0.7 m closer in 2 s
/// (the tube buckles) and turned one and a half turns about the axis in 4
/// s, at 60 Hz. Every rod leaves the plane it buckled in (the twist turns
/// into writhe; without the coupling it stays in it), and none diverges:
/// the shearable rod's steps did, the twist between the handles answering
/// the shape with a stiffness its Jacobian lacked.
#[test]
fn a_slack_tube_twisted_between_two_handles_leaves_its_plane_without_diverging() {
    for model in [Tube::rod, Tube::kirchhoff_rod, Tube::cable] {
        let mut app = app();
        app.insert_resource(Time::<Fixed>::from_seconds(1.0 / 60.0))
            .insert_resource(TubeGravity(Vec3::new(0.0, -0.0981, 0.0)));
        app.update();
        let material = TubeMaterial::NYLON_12.with_damping(2.0, 0.0);
        let a = app.world_mut().spawn(Transform::IDENTITY).id();
        let b = app
            .world_mut()
            .spawn(Transform::from_xyz(1.0, 0.0, 0.0))
            .id();
        let tube = app
            .world_mut()
            .spawn((
                model(1.0, 0.01, material, 8).with_supports(vec![]),
                TubeAttachments(vec![
                    TubeAttachment::weld_here(a, TubePoint::First),
                    TubeAttachment::weld_here(b, TubePoint::Last),
                ]),
            ))
            .id();
        let (mut out_of_plane, mut diverged): (f32, usize) = (0.0, 0);
        for k in 1..=600 {
            let t = k as f32 / 60.0;
            let close = (t / 2.0).min(1.0);
            let turn = ((t - 2.0) / 4.0).clamp(0.0, 1.0) * 1.5 * std::f32::consts::TAU;
            *app.world_mut().get_mut::<Transform>(b).unwrap() =
                Transform::from_xyz(1.0 - 0.7 * close, 0.0, 0.0)
                    .with_rotation(Quat::from_rotation_x(turn));
            app.update();
            diverged += app
                .world_mut()
                .resource_mut::<Messages<TubeDiverged>>()
                .drain()
                .count();
            if k == 120 || k == 600 {
                let body = app.world().get::<TubeBody>(tube).unwrap();
                let global = app.world().get::<GlobalTransform>(tube).unwrap();
                let z = (0..=20)
                    .map(|i| body.position_at(i as f32 / 20.0, global).unwrap().z.abs())
                    .fold(0.0, f32::max);
                if k == 120 {
                    assert!(z < 1e-6, "buckled out of its plane before the twist: {z} m");
                }
                out_of_plane = z;
            }
        }
        let name = format!("{:?}", app.world().get::<Tube>(tube).unwrap().spec.model);
        assert_eq!(diverged, 0, "{name}");
        assert!(
            out_of_plane > 0.05,
            "{name}: {out_of_plane} m out of its plane"
        );
    }
}
