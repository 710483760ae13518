//! Headless ECS tests: `MinimalPlugins` + `TubePlugin`, one fixed step per
//! `app.update()`.

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::{Field, Newmark, PaperTube, TubeConfig, TubeError, TubeModel};
use nalgebra::Vector3;

fn app() -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, TubePlugin::default()))
        .insert_resource(TimeUpdateStrategy::FixedTimesteps(1));
    app
}

fn body(app: &mut App, e: Entity) -> &TubeBody {
    app.world().get::<TubeBody>(e).expect("a body")
}

fn stiff() -> TubeParams {
    TubeParams {
        length: 2.0,
        stiffness: 1000.0,
        twist_stiffness: 50.0,
        damping: 16.0,
        ..TubeParams::paper_benchmark()
    }
}

#[test]
fn a_tube_stepped_through_the_ecs_equals_the_core_bit_for_bit() {
    let mut app = app();
    app.insert_resource(TubeGravity(Vec3::ZERO));
    let params = TubeParams::paper_benchmark();
    let force = Vec3::new(0.0, 0.2, 0.1);
    let e = app
        .world_mut()
        .spawn((
            Tube::paper(params, 16),
            TubeLoads {
                forces: vec![(12.0, force)],
                ..default()
            },
        ))
        .id();
    for _ in 0..200 {
        app.update();
    }
    let b = body(&mut app, e);
    let steps = b.model().steps();
    assert!(steps >= 190, "stepped {steps} times");
    // The core alone, same dt, same loads in the same order.
    let dt = app
        .world()
        .resource::<Time<Fixed>>()
        .timestep()
        .as_secs_f64();
    let mut core = PaperTube::new(TubeConfig {
        params,
        newmark: Newmark::average_acceleration(dt),
        ..TubeConfig::paper_benchmark(16)
    })
    .unwrap();
    core.clear_loads();
    core.add_point_force(
        12.0,
        Vector3::new(force.x as f64, force.y as f64, force.z as f64),
    )
    .unwrap();
    core.set_force_density(Vector3::zeros()).unwrap();
    for _ in 0..steps {
        core.step().unwrap();
    }
    let (a, b) = (core.state(), body(&mut app, e).paper().unwrap().state());
    assert!(a == b, "ECS and core states differ");
    assert!(a.0.position.iter().any(|r| r[1] != 0.0));
}

#[test]
fn a_tube_under_gravity_settles_on_the_exact_static_sag_and_sleeps() {
    // k̂ u'' = -q, u(0) = 0, u'(L) = 0: u = q (L s - s²/2) / k̂, q = μ̂ A g.
    let mut app = app();
    let p = stiff();
    let e = app
        .world_mut()
        .spawn((
            Tube::paper(p, 8).with_samples(17),
            Transform::from_xyz(0.0, 1.0, 0.0),
        ))
        .id();
    let mut slept_at = None;
    for i in 0..2000 {
        app.update();
        if app.world().get::<TubeSleep>(e).unwrap().sleeping {
            slept_at = Some(i);
            break;
        }
    }
    let slept_at = slept_at.expect("the tube fell asleep");
    let q = p.mass_per_length() * 9.81;
    let samples = app.world().get::<TubeSamples>(e).unwrap();
    assert_eq!(samples.current.len(), 17);
    let sag = q * p.length * p.length / (2.0 * p.stiffness);
    for f in &samples.current {
        let s = f.s as f64;
        let exact = q * (p.length * s - 0.5 * s * s) / p.stiffness;
        assert!((f.position.x as f64 - s).abs() < 1e-6, "x at s = {s}");
        assert!(
            ((1.0 - f.position.y as f64) - exact).abs() < 1e-3 * sag + 1e-6,
            "sag at s = {s}: {} vs {exact}",
            1.0 - f.position.y
        );
    }
    // Asleep: no more steps.
    let steps = body(&mut app, e).model().steps();
    for _ in 0..20 {
        app.update();
    }
    assert_eq!(
        body(&mut app, e).model().steps(),
        steps,
        "slept at update {slept_at} but kept stepping"
    );
    // A load wakes it, and it moves.
    app.world_mut()
        .get_mut::<TubeLoads>(e)
        .unwrap()
        .forces
        .push((2.0, Vec3::new(0.0, 0.0, 1.0)));
    for _ in 0..5 {
        app.update();
    }
    assert!(body(&mut app, e).model().steps() > steps);
    assert!(
        app.world()
            .get::<TubeSamples>(e)
            .unwrap()
            .current
            .last()
            .unwrap()
            .position
            .z
            > 0.0
    );
}

#[test]
fn loads_and_samples_are_in_world_space() {
    // The same tube turned a quarter turn about z (its axis now along world
    // +y), pushed by the same force turned with it: the samples turn too.
    let mut app = app();
    app.insert_resource(TubeGravity(Vec3::ZERO));
    let turn = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
    let f = Vec3::new(0.0, 0.0, 2.0);
    let plain = app
        .world_mut()
        .spawn((
            Tube::paper(stiff(), 6),
            TubeLoads {
                forces: vec![(2.0, f)],
                ..default()
            },
        ))
        .id();
    let turned = app
        .world_mut()
        .spawn((
            Tube::paper(stiff(), 6),
            Transform::from_rotation(turn),
            TubeLoads {
                forces: vec![(2.0, turn * f)],
                ..default()
            },
        ))
        .id();
    for _ in 0..40 {
        app.update();
    }
    let a = app
        .world()
        .get::<TubeSamples>(plain)
        .unwrap()
        .current
        .clone();
    let b = app
        .world()
        .get::<TubeSamples>(turned)
        .unwrap()
        .current
        .clone();
    assert!(a.last().unwrap().position.z > 1e-3);
    for (pa, pb) in a.iter().zip(&b) {
        assert!((turn * pa.position - pb.position).length() < 1e-5);
        for axis in [Vec3::X, Vec3::Z] {
            assert!(((turn * pa.rotation) * axis - pb.rotation * axis).length() < 1e-5);
        }
    }
    let tip = body(&mut app, turned)
        .position_at(2.0, &GlobalTransform::from(Transform::from_rotation(turn)))
        .unwrap();
    assert!((tip - b.last().unwrap().position).length() < 1e-5);
}

#[test]
fn parameters_and_timestep_changes_rebuild_or_refactor_once() {
    let mut app = app();
    let e = app.world_mut().spawn(Tube::paper(stiff(), 8)).id();
    for _ in 0..10 {
        app.update();
    }
    let epoch = body(&mut app, e).model().factorisation_epoch();
    // A new timestep: one refactorisation, dt follows.
    app.world_mut()
        .resource_mut::<Time<Fixed>>()
        .set_timestep_hz(128.0);
    for _ in 0..3 {
        app.update();
    }
    let b = body(&mut app, e);
    assert_eq!(b.model().factorisation_epoch(), epoch + 1);
    assert!((b.dt() - 1.0 / 128.0).abs() < 1e-12);
    // A changed Tube: rebuilt with the new stiffness, its run going on
    // (its clock kept, see tests/start_and_edit.rs for the state).
    let steps = body(&mut app, e).model().steps();
    if let Model::Paper(p) = &mut app.world_mut().get_mut::<Tube>(e).unwrap().spec.model {
        p.stiffness = 2000.0;
    }
    app.update();
    let b = body(&mut app, e);
    assert_eq!(b.paper().unwrap().config().params.stiffness, 2000.0);
    assert_eq!(b.model().steps(), steps + 1);
}

#[test]
fn a_hundred_tubes_step_and_despawn_cleanly() {
    let mut app = app();
    let ids: Vec<Entity> = (0..100)
        .map(|i| {
            let mut t = Tube::paper(stiff(), 1 + i % 17);
            t.samples = 3;
            app.world_mut()
                .spawn((t, Transform::from_xyz(i as f32, 0.0, 0.0)))
                .id()
        })
        .collect();
    for _ in 0..10 {
        app.update();
    }
    for &e in &ids {
        assert!(body(&mut app, e).model().steps() >= 9);
        assert!(
            app.world()
                .get::<TubeSamples>(e)
                .unwrap()
                .current
                .iter()
                .all(|f| f.position.is_finite())
        );
    }
    for &e in ids.iter().step_by(2) {
        app.world_mut().despawn(e);
    }
    for _ in 0..5 {
        app.update();
    }
    assert_eq!(
        app.world_mut()
            .query::<&TubeBody>()
            .iter(app.world())
            .count(),
        50
    );
}

/// A tube spawned before the app's first update has its `TubeBody` after
/// that update, though no fixed step ran yet; it steps from the next one.
/// A bad tube spawned with it is rejected once, not once per schedule that
/// builds.
#[test]
fn a_tube_has_its_body_after_the_first_update() {
    let mut app = app();
    let e = app
        .world_mut()
        .spawn(Tube::cable(1.0, 0.004, TubeMaterial::NYLON_12, 8))
        .id();
    let mut bad = stiff();
    bad.inner_radius = 1.0;
    let rejected = app.world_mut().spawn(Tube::paper(bad, 4)).id();
    app.update();
    let steps = app
        .world()
        .get::<TubeBody>(e)
        .expect("a body after the first update")
        .model()
        .steps();
    assert_eq!(steps, 0, "the first update runs no fixed step");
    let mut msgs = drain_rejected(&mut app);
    for _ in 0..3 {
        app.update();
        msgs.extend(drain_rejected(&mut app));
    }
    assert!(body(&mut app, e).model().steps() > 0);
    assert_eq!(
        msgs.iter().filter(|m| m.entity == rejected).count(),
        1,
        "{msgs:?}"
    );
    assert!(app.world().get::<TubeBody>(rejected).is_none());
}

#[test]
fn bad_tubes_and_bad_loads_are_rejected_with_the_typed_error() {
    let mut app = app();
    let mut bad = stiff();
    bad.inner_radius = 1.0;
    let e1 = app.world_mut().spawn(Tube::paper(bad, 4)).id();
    let e2 = app
        .world_mut()
        .spawn((
            Tube::paper(stiff(), 4),
            TubeLoads {
                forces: vec![(5.0, Vec3::X)],
                ..default()
            },
        ))
        .id();
    app.update();
    app.update();
    let msgs: Vec<TubeRejected> = app
        .world_mut()
        .resource_mut::<Messages<TubeRejected>>()
        .drain()
        .collect();
    assert!(msgs.iter().any(|m| m.entity == e1
        && matches!(
            m.error,
            TubeError::InvalidParameter {
                field: "inner_radius",
                ..
            }
        )));
    assert!(
        msgs.iter()
            .any(|m| m.entity == e2 && matches!(m.error, TubeError::ArcLengthOutOfRange { .. }))
    );
    assert!(app.world().get::<TubeBody>(e1).is_none());
    // A hostile sample count is refused, not allocated.
    let e3 = app
        .world_mut()
        .spawn(Tube::paper(stiff(), 4).with_samples(usize::MAX))
        .id();
    app.update();
    let msgs: Vec<TubeRejected> = app
        .world_mut()
        .resource_mut::<Messages<TubeRejected>>()
        .drain()
        .collect();
    assert!(msgs.iter().any(|m| m.entity == e3
        && matches!(
            m.error,
            TubeError::InvalidParameter {
                field: "samples",
                ..
            }
        )));
    assert!(app.world().get::<TubeBody>(e3).is_none());
    // The rejected loads were dropped, the tube still steps at rest.
    assert_eq!(
        body(&mut app, e2)
            .node_dofs(Field::Position, 4)
            .unwrap()
            .value
            .x,
        0.0
    );
}

#[test]
fn a_requested_reset_puts_the_tube_at_rest_and_says_so() {
    let mut app = app();
    let e = app.world_mut().spawn(Tube::paper(stiff(), 4)).id();
    for _ in 0..20 {
        app.update();
    }
    assert!(
        body(&mut app, e)
            .node_dofs(Field::Position, 4)
            .unwrap()
            .value
            .norm()
            > 0.0
    );
    app.world_mut()
        .get_mut::<TubeBody>(e)
        .unwrap()
        .request_reset();
    app.update();
    let resets: Vec<TubeReset> = app
        .world_mut()
        .resource_mut::<Messages<TubeReset>>()
        .drain()
        .collect();
    assert_eq!(resets, vec![TubeReset { entity: e }]);
    // At rest after the reset (gravity acts again from the next step on).
    assert!(body(&mut app, e).model().steps() <= 1);
}

#[test]
fn a_timoshenko_tube_sags_by_the_beam_formula() {
    // δ(L) = q L⁴/(8 EI) + q L²/(2 κGA), q = ρ A g: the ECS running the beam
    // model, damped so it settles (Rayleigh α), gravity scaled to 1e-3 g.
    use bevy_tube::tube_spline::beam::{BeamMaterial, Section};
    let mut app = app();
    app.insert_resource(TubeGravity(Vec3::new(0.0, -9.81e-3, 0.0)));
    let mut material = BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap();
    material.mass_damping = 1.0; // about critical for the first mode (ω₁ ≈ 0.56 rad/s)
    let geometry = TubeParams {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        ..TubeParams::paper_benchmark()
    };
    let e = app
        .world_mut()
        .spawn(Tube::paper(geometry, 8).with_beam(material).with_samples(9))
        .id();
    for _ in 0..1500 {
        app.update();
    }
    let s = Section::annulus(0.0, 0.01, 0.5);
    let (ei, kga) = (
        1e6 * s.second_moment,
        s.shear_factor * material.shear_modulus() * s.area,
    );
    let q = 1000.0 * s.area * 9.81e-3;
    let exact = q / (8.0 * ei) + q / (2.0 * kga);
    let tip = app
        .world()
        .get::<TubeSamples>(e)
        .unwrap()
        .current
        .last()
        .unwrap()
        .position;
    assert!(
        ((-tip.y) as f64 - exact).abs() < 1e-3 * exact,
        "tip {tip}, exact {exact}"
    );
    assert!(body(&mut app, e).paper().is_none());

    // The same as Euler-Bernoulli: no shear term, q L⁴/(8 EI).
    let eb = app
        .world_mut()
        .spawn(
            Tube::paper(geometry, 8)
                .with_euler_bernoulli(material)
                .with_samples(9),
        )
        .id();
    for _ in 0..1500 {
        app.update();
    }
    let tip = app
        .world()
        .get::<TubeSamples>(eb)
        .unwrap()
        .current
        .last()
        .unwrap()
        .position;
    let exact = q / (8.0 * ei);
    assert!(
        ((-tip.y) as f64 - exact).abs() < 1e-3 * exact,
        "EB tip {tip}, exact {exact}"
    );
}

#[test]
fn a_curved_tube_runs_the_curved_model_bit_for_bit_with_the_core() {
    // A pre-curved catheter tip: a fitted quarter circle of radius 0.3 m,
    // Timoshenko, a point force at the tip. The ECS picks `CurvedTube` and
    // steps it exactly as the core does; the samples follow the curve.
    use bevy_tube::tube_spline::beam::{BeamConfig, BeamMaterial, BeamTheory};
    use bevy_tube::tube_spline::{CurvedTube, RestShape};
    let mut app = app();
    app.insert_resource(TubeGravity(Vec3::ZERO));
    let points: Vec<_> = (0..=16)
        .map(|i| {
            let phi = std::f64::consts::FRAC_PI_2 * i as f64 / 16.0;
            Vector3::new(0.3 * phi.sin(), 0.3 * (1.0 - phi.cos()), 0.0)
        })
        .collect();
    let rest = RestShape::fit(&points, None).unwrap();
    let material = BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap();
    let geometry = TubeParams {
        inner_radius: 0.0,
        outer_radius: 0.01,
        ..TubeParams::paper_benchmark()
    };
    let tube = Tube::paper(geometry, 8)
        .with_beam(material)
        .with_rest(rest.clone())
        .with_samples(9);
    let l = tube.spec.length();
    assert!((l - 0.15 * std::f64::consts::PI).abs() < 1e-6);
    let force = Vec3::new(0.0, 0.0, 1e-4);
    let e = app
        .world_mut()
        .spawn((
            tube,
            TubeLoads {
                forces: vec![(l as f32, force)],
                ..default()
            },
        ))
        .id();
    for _ in 0..100 {
        app.update();
    }
    let steps = body(&mut app, e).model().steps();
    assert!(steps >= 90);
    let dt = app
        .world()
        .resource::<Time<Fixed>>()
        .timestep()
        .as_secs_f64();
    let mut core = CurvedTube::beam(BeamConfig {
        length: l,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material,
        elements: 8,
        rest: rest.clone(),
        supports: vec![Support::fixed(0)],
        newmark: Newmark::average_acceleration(dt),
        theory: BeamTheory::Timoshenko,
    })
    .unwrap();
    core.clear_loads();
    // The ECS takes arc lengths as f32.
    core.add_point_force(l as f32 as f64, Vector3::new(0.0, 0.0, force.z as f64))
        .unwrap();
    core.set_force_density(Vector3::zeros()).unwrap();
    for _ in 0..steps {
        core.step().unwrap();
    }
    let b = body(&mut app, e);
    for j in 0..=8 {
        for field in [Field::Position, Field::Rotation] {
            assert_eq!(
                b.model().node_dofs(field, j).unwrap(),
                core.node_dofs(field, j).unwrap(),
                "node {j} {field}"
            );
        }
    }
    let tip_dz = core.node_dofs(Field::Position, 8).unwrap().value.z;
    assert!(tip_dz > 0.0, "pushed out of plane");
    // Samples: the clamped end at the curve's start, the tip at p_ref(L) + X(L).
    let samples = &app.world().get::<TubeSamples>(e).unwrap().current;
    let tip = rest.position(l) + core.field_at(Field::Position, l).unwrap().value;
    assert!(samples[0].position.length() < 1e-6);
    let got = samples.last().unwrap().position;
    assert!((got - Vec3::new(tip.x as f32, tip.y as f32, tip.z as f32)).length() < 1e-5);
}

#[test]
fn a_soft_rod_falls_through_the_ecs_as_the_core_rod_does() {
    soft_rod_falls_as_the_core_rod(bevy_tube::tube_spline::beam::BeamTheory::Timoshenko);
}

#[test]
fn a_soft_kirchhoff_rod_falls_through_the_ecs_as_the_core_rod_does() {
    soft_rod_falls_as_the_core_rod(bevy_tube::tube_spline::beam::BeamTheory::EulerBernoulli);
}

#[test]
fn a_soft_cable_falls_through_the_ecs_as_the_core_real_time_rod_does() {
    soft_rod_falls_as_the_core_rod_with(
        bevy_tube::tube_spline::beam::BeamTheory::EulerBernoulli,
        true,
    );
}

/// The peer benchmark's soft rod as the large-deformation model of
/// `theory` (Timoshenko: the Cosserat rod; Euler-Bernoulli: the Kirchhoff
/// rod) under the default gravity: the ECS steps the core `RodTube` bit for
/// bit, and within 1 s the tip swings down to nearly a length below the clamp.
fn soft_rod_falls_as_the_core_rod(theory: bevy_tube::tube_spline::beam::BeamTheory) {
    soft_rod_falls_as_the_core_rod_with(theory, false);
}

/// [`soft_rod_falls_as_the_core_rod`], `cable`: as `Tube::with_cable`
/// against the core rod with `RodOptions::real_time`.
fn soft_rod_falls_as_the_core_rod_with(
    theory: bevy_tube::tube_spline::beam::BeamTheory,
    cable: bool,
) {
    use bevy_tube::tube_spline::beam::{BeamConfig, BeamMaterial, BeamTheory};
    use bevy_tube::tube_spline::{RestShape, RodOptions, RodTube};
    let mut app = app();
    let material = BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap();
    let geometry = TubeParams {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        ..TubeParams::paper_benchmark()
    };
    let tube = Tube::paper(geometry, 8).with_samples(17);
    let tube = match theory {
        BeamTheory::EulerBernoulli if cable => tube.with_cable(material),
        BeamTheory::EulerBernoulli => tube.with_kirchhoff_rod(material),
        BeamTheory::Timoshenko => tube.with_rod(material),
    };
    let e = app.world_mut().spawn(tube).id();
    let g = app.world().resource::<TubeGravity>().0;
    let mut lowest = f32::INFINITY;
    for _ in 0..64 {
        app.update();
        let samples = &app.world().get::<TubeSamples>(e).unwrap().current;
        if let Some(tip) = samples.last() {
            lowest = lowest.min(-tip.position.dot(g.normalize()));
        }
    }
    // It swung down through the vertical (then whips on).
    assert!(lowest < -0.8, "lowest tip height {lowest}");
    let steps = body(&mut app, e).model().steps();
    assert!(steps >= 60, "{steps}");
    let dt = app
        .world()
        .resource::<Time<Fixed>>()
        .timestep()
        .as_secs_f64();
    let options = if cable {
        RodOptions::real_time()
    } else {
        RodOptions::default()
    };
    let mut core = RodTube::with_options(
        BeamConfig {
            length: 1.0,
            inner_radius: 0.0,
            outer_radius: 0.01,
            material,
            elements: 8,
            rest: RestShape::along_x(),
            supports: vec![Support::fixed(0)],
            newmark: Newmark::average_acceleration(dt),
            theory,
        },
        options,
    )
    .unwrap();
    // As the ECS applies loads: cleared, then the density, its first step
    // blending no load into gravity.
    core.clear_loads();
    core.set_gravity(Vector3::new(g.x as f64, g.y as f64, g.z as f64))
        .unwrap();
    for _ in 0..steps {
        core.step().unwrap();
    }
    let b = body(&mut app, e);
    for j in 0..=8 {
        assert_eq!(
            b.model().node_dofs(Field::Position, j).unwrap(),
            core.node_dofs(Field::Position, j).unwrap(),
            "node {j}"
        );
    }
    let tip = core.position_at(1.0).unwrap();
    let samples = &app.world().get::<TubeSamples>(e).unwrap().current;
    assert_eq!(samples.len(), 17);
    assert!(
        samples
            .iter()
            .all(|s| s.position.is_finite() && s.rotation.is_finite())
    );
    let got = samples.last().unwrap().position;
    assert!((got - Vec3::new(tip.x as f32, tip.y as f32, tip.z as f32)).length() < 1e-5);
}

#[test]
fn diagnostics_count_awake_and_sleeping_tubes_and_time_the_step() {
    use bevy::diagnostic::DiagnosticsStore;
    use bevy_tube::diagnostics::{TUBE_STEP_TIME, TUBES_AWAKE, TUBES_SLEEPING};
    let mut app = app();
    app.add_plugins(TubeDiagnosticsPlugin)
        .insert_resource(TubeGravity(Vec3::ZERO));
    // Two tubes at rest with no load fall asleep; one pushed keeps moving.
    for _ in 0..2 {
        app.world_mut().spawn(Tube::paper(stiff(), 8));
    }
    app.world_mut().spawn((
        Tube::paper(stiff(), 8),
        TubeSleep {
            enabled: false,
            ..default()
        },
        TubeLoads {
            forces: vec![(2.0, Vec3::Y)],
            ..default()
        },
    ));
    for _ in 0..100 {
        app.update();
    }
    let store = app.world().resource::<DiagnosticsStore>();
    let value = |p: &bevy::diagnostic::DiagnosticPath| {
        store.get(p).and_then(|d| d.value()).expect("measured")
    };
    assert_eq!(value(&TUBES_AWAKE), 1.0);
    assert_eq!(value(&TUBES_SLEEPING), 2.0);
    let t = value(&TUBE_STEP_TIME);
    assert!(t > 0.0 && t.is_finite(), "step time {t} ms");
}

#[test]
fn the_energy_guard_watches_every_model_without_false_alarms() {
    // Every model under gravity and point loads that change every 100
    // steps, undamped and damped: the guard takes its reference after each
    // change and never fires (no TubeDiverged), over 1200 fixed steps.
    use bevy_tube::tube_spline::beam::BeamMaterial;
    let mut app = app();
    let material = BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap();
    let beam_geometry = TubeParams {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        ..TubeParams::paper_benchmark()
    };
    let undamped = TubeParams {
        damping: 0.0,
        ..stiff()
    };
    let tubes = [
        app.world_mut().spawn(Tube::paper(undamped, 16)).id(),
        app.world_mut().spawn(Tube::paper(stiff(), 16)).id(),
        app.world_mut()
            .spawn(Tube::paper(beam_geometry, 8).with_beam(material))
            .id(),
        app.world_mut()
            .spawn(
                Tube::paper(beam_geometry, 8)
                    .with_beam(material)
                    .with_rest(RestShape::arc(
                        Vector3::zeros(),
                        bevy_tube::tube_spline::geometry::along_x_frame(),
                        0.5,
                    )),
            )
            .id(),
        app.world_mut()
            .spawn(Tube::paper(beam_geometry, 8).with_rod(material))
            .id(),
    ];
    for &e in &tubes {
        app.world_mut().get_mut::<TubeSleep>(e).unwrap().enabled = false;
    }
    for k in 0..1200 {
        if k % 100 == 0 {
            for &e in &tubes {
                let l = app.world().get::<Tube>(e).unwrap().spec.length() as f32;
                let f = Vec3::new(0.0, 1e-3 * (k as f32 / 100.0).sin(), 1e-3);
                app.world_mut().get_mut::<TubeLoads>(e).unwrap().forces = vec![(l, f)];
            }
        }
        app.update();
    }
    let diverged: Vec<TubeDiverged> = app
        .world_mut()
        .resource_mut::<Messages<TubeDiverged>>()
        .drain()
        .collect();
    assert!(diverged.is_empty(), "{diverged:?}");
    for &e in &tubes {
        let b = body(&mut app, e);
        assert!(b.energy_reference().is_some(), "the guard watches {e}");
        // A divergence would have reset the model (steps back to 0).
        assert!(b.model().steps() >= 1100);
    }
}

#[test]
fn samples_taken_once_per_frame_are_the_state_after_the_frames_last_fixed_step() {
    // 1 kHz fixed steps under 16 ms frames (16 fixed steps an update): with
    // `sample_per_frame` the samples after each update are the model's
    // state after its last fixed step (to f32), with `previous` = `current`;
    // the same tube sampled every step ends up with the same `current`.
    let run = |per_frame: bool| {
        let mut app = App::new();
        let plugin = if per_frame {
            TubePlugin::default().sample_per_frame()
        } else {
            TubePlugin::default()
        };
        app.add_plugins((MinimalPlugins, TransformPlugin, plugin))
            .insert_resource(Time::<Fixed>::from_seconds(1e-3))
            .insert_resource(TimeUpdateStrategy::ManualDuration(
                std::time::Duration::from_millis(16),
            ))
            .insert_resource(TubeGravity(Vec3::new(0.0, -9.81, 0.0)));
        let e = app.world_mut().spawn(Tube::paper(stiff(), 8)).id();
        let mut out = Vec::new();
        for _ in 0..10 {
            app.update();
            let world = app.world();
            let (Some(samples), Some(body)) =
                (world.get::<TubeSamples>(e), world.get::<TubeBody>(e))
            else {
                continue;
            };
            if samples.current.is_empty() {
                continue;
            }
            let global = world.get::<GlobalTransform>(e).unwrap();
            let last = samples.current.last().unwrap();
            let tip = body.position_at(last.s, global).unwrap();
            out.push((
                (last.position - tip).length(),
                samples.previous == samples.current,
                last.position,
                body.model().steps(),
            ));
        }
        out
    };
    let (per_frame, every_step) = (run(true), run(false));
    assert!(per_frame.len() >= 5);
    for (((off, same, p, steps), (_, _, q, steps_q)), k) in
        per_frame.iter().zip(&every_step).zip(0..)
    {
        assert!(*off < 1e-6, "frame {k}: samples {off:e} m from the model");
        assert!(*same, "frame {k}: previous = current");
        assert_eq!(steps, steps_q);
        assert!((*p - *q).length() < 1e-6, "frame {k}: {p} vs {q}");
    }
    assert!(
        every_step.iter().skip(1).any(|(_, same, ..)| !same),
        "sampled every step, previous is the step before"
    );
    assert!(per_frame.last().unwrap().3 > 100, "16 steps a frame");
}

fn drain_rejected(app: &mut App) -> Vec<TubeRejected> {
    app.world_mut()
        .resource_mut::<Messages<TubeRejected>>()
        .drain()
        .collect()
}

#[test]
fn a_tube_whose_transform_cannot_place_it_is_refused_once_and_writes_no_nan() {
    // A NaN `Transform`: one TubeRejected naming `GlobalTransform` in 20
    // steps, the tube pauses and its samples stay finite. Placed
    // again it steps and samples; a zero scale (no inverse) is told once
    // more. `Tube::paper(_, 0)` is refused for its elements (what the user
    // wrote), not for the one sample it implies.
    let mut app = app();
    let e = app
        .world_mut()
        .spawn((
            Tube::paper(stiff(), 4),
            Transform::from_xyz(f32::NAN, 1.0, 0.0),
            TubeSleep {
                enabled: false,
                ..default()
            },
        ))
        .id();
    let zero = app.world_mut().spawn(Tube::paper(stiff(), 0)).id();
    let run = |app: &mut App, told: &mut Vec<TubeRejected>, steps: usize| {
        for _ in 0..steps {
            app.update();
            told.extend(drain_rejected(app));
            let samples = app.world().get::<TubeSamples>(e).unwrap();
            assert!(
                samples
                    .current
                    .iter()
                    .chain(&samples.previous)
                    .all(|f| f.position.is_finite() && f.rotation.is_finite()),
                "{samples:?}"
            );
        }
    };
    let mut told = Vec::new();
    run(&mut app, &mut told, 20);
    let (placement, elements): (Vec<_>, Vec<_>) = told.drain(..).partition(|r| r.entity == e);
    assert_eq!(placement.len(), 1, "{placement:?}");
    assert!(matches!(
        placement[0].error,
        TubeError::NonFinite {
            field: "GlobalTransform"
        }
    ));
    assert_eq!(elements.len(), 1, "{elements:?}");
    assert!(
        matches!(
            elements[0].error,
            TubeError::InvalidElementCount { elements: 0, .. }
        ),
        "{}",
        elements[0]
    );
    assert_eq!(elements[0].entity, zero);
    *app.world_mut().get_mut::<Transform>(e).unwrap() = Transform::from_xyz(0.0, 1.0, 0.0);
    run(&mut app, &mut told, 5);
    assert!(told.is_empty(), "{told:?}");
    let samples = app.world().get::<TubeSamples>(e).unwrap();
    assert_eq!(samples.current.len(), 17);
    assert!(samples.current[16].position.y < 1.0, "it hangs");
    *app.world_mut().get_mut::<Transform>(e).unwrap() = Transform::from_scale(Vec3::ZERO);
    run(&mut app, &mut told, 10);
    assert_eq!(told.len(), 1, "{told:?}");
    assert!(matches!(
        told[0].error,
        TubeError::InvalidParameter {
            field: "GlobalTransform",
            ..
        }
    ));
}
