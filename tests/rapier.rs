//! Rapier coupling through the ECS (feature `rapier`): dynamic bodies
//! carried by tube nodes, kinematic bodies driving them, rapier's forces
//! reaching the tube.
#![cfg(feature = "rapier")]

mod common;

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::beam::BeamMaterial;
use bevy_tube::tube_spline::testing::end_mass_beta;
use bevy_tube::tube_spline::{DofVector, Field};

fn app(dt: f64, g: Vec3) -> App {
    common::rapier_app(dt, g)
}

/// The rest frame of a tube along +x: section axes y, z; tangent x.
fn along_x() -> Transform {
    Transform::from_rotation(Quat::from_mat3(&Mat3::from_cols(Vec3::Y, Vec3::Z, Vec3::X)))
}

fn cantilever() -> TubeParams {
    TubeParams {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        ..TubeParams::paper_benchmark()
    }
}

/// A dynamic ball of `mass` [kg] and radius 1 cm centred at `at`.
fn ball(app: &mut App, mass: f32, at: Vec3) -> Entity {
    app.world_mut()
        .spawn((
            RigidBody::Dynamic,
            Collider::ball(0.01),
            ColliderMassProperties::Mass(mass),
            Transform::from_translation(at),
        ))
        .id()
}

#[test]
fn a_dynamic_body_carried_by_the_free_end_sets_the_first_axial_frequency() {
    // A Fixed Timoshenko beam along x (axially a string, c = √(E/ρ)) carries a
    // rapier ball, centre on the free end, mass ratio r = m_body/m_tube: the
    // first mode is sin(β s/L), β tan β = 1/r, ω = β c/L; the same for the
    // paper's model, whose axis is a string under tension k̂. Released from it
    // (no gravity), the ball's own rapier Transform crosses the rest point
    // at (k + ½) π/ω. One dt (1 ms) for r = 1e-3, 1, 1e3. Tolerances: the
    // trapezoidal rule's period error (ω dt)²/12 against ω (1e-3 at the
    // stiffest); the lumped point mass is the exact end body (coupling
    // error 0 in the model), and reading the ball's f32 pose (a 1e-3 m swing
    // about x = 1 m, 6e-8 m resolution) costs 1e-4 of a half period at
    // most, so against the trapezoidal rule's own frequency
    // (2/dt) atan(ω dt/2): 2e-4. Undamped, no energy growth over 10⁴ steps.
    let dt = 1e-3;
    let area = std::f64::consts::PI * 0.01 * 0.01;
    let paper = cantilever();
    // (name, the tube, its density [kg/m³], its wave speed c [m/s])
    let models = [
        (
            "Timoshenko beam",
            Tube::paper(cantilever(), 8)
                .with_beam(BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap()),
            1000.0,
            (1e6_f64 / 1000.0).sqrt(),
        ),
        (
            "paper",
            // The paper's string: its axis under tension k̂, fixed (not clamped) at 0.
            Tube::paper(
                TubeParams {
                    damping: 0.0,
                    ..paper
                },
                8,
            )
            .with_supports(vec![Support::fixed(0)]),
            paper.density,
            (paper.stiffness / (paper.density * area)).sqrt(),
        ),
    ];
    for ((name, model, density, c), ratio) in models
        .iter()
        .flat_map(|m| [1e-3_f64, 1.0, 1e3].map(|r| (m, r)))
    {
        let (density, c) = (*density, *c);
        let mut app = app(dt, Vec3::ZERO);
        let tube_mass = density * area;
        let body = ball(&mut app, (ratio * tube_mass) as f32, Vec3::X);
        let tube = app
            .world_mut()
            .spawn((
                model.clone(),
                TubeAttachments(vec![TubeAttachment::weld(body, TubePoint::Last, along_x())]),
                TubeSleep {
                    enabled: false,
                    ..default()
                },
            ))
            .id();
        app.update(); // builds the body, lumps the ball
        let beta = end_mass_beta(1.0 / ratio);
        let omega = beta * c;
        let amp = 1e-3 / beta.sin(); // the tip swings by 1e-3 m
        let mut x = DofVector::zeros(8);
        let h = 1.0 / 8.0;
        for j in 0..=8 {
            let s = j as f64 * h;
            x.position[3 * j] = [amp * (beta * s).sin(), 0.0, 0.0];
            x.position[3 * j + 1] = [amp * beta * (beta * s).cos() * h, 0.0, 0.0];
            x.position[3 * j + 2] = [-amp * beta * beta * (beta * s).sin() * h * h, 0.0, 0.0];
        }
        {
            let mut b = app.world_mut().get_mut::<TubeBody>(tube).unwrap();
            b.model_mut().set_state(&x, &DofVector::zeros(8)).unwrap();
        }
        let energy = |app: &App| {
            app.world()
                .get::<TubeBody>(tube)
                .unwrap()
                .model()
                .total_energy()
        };
        let e0 = energy(&app);
        let tip =
            |app: &App| app.world().get::<Transform>(body).unwrap().translation.x as f64 - 1.0;
        let mut crossings = Vec::new();
        let (mut prev, mut t) = (1e-3_f64, 0.0);
        let mut steps = 0;
        while crossings.len() < 4 && steps < 40_000 {
            app.update();
            steps += 1;
            t += dt;
            // The ball is written after the step: its pose is the node's now.
            let now = tip(&app);
            if prev.signum() != now.signum() && now != 0.0 {
                crossings.push(t - dt + dt * prev / (prev - now));
            }
            if steps <= 10_000 {
                assert!(
                    energy(&app) <= e0 * (1.0 + 1e-9),
                    "ratio {ratio}: energy grew at step {steps}"
                );
            }
            prev = now;
        }
        assert_eq!(crossings.len(), 4, "ratio {ratio}: the ball did not swing");
        let half: Vec<f64> = crossings.windows(2).map(|w| w[1] - w[0]).collect();
        let measured = std::f64::consts::PI / (half.iter().sum::<f64>() / half.len() as f64);
        let discrete = 2.0 / dt * (omega * dt / 2.0).atan();
        eprintln!(
            "{name}, ball/tube {ratio}: ω {omega:.5} rad/s, measured {:+.1e} from ω, {:+.1e} from the trapezoidal ω",
            (measured - omega) / omega,
            (measured - discrete) / discrete
        );
        assert!(
            ((measured - omega) / omega).abs() < (omega * dt).powi(2) / 12.0 + 2e-4,
            "{name}, ratio {ratio}: ω {measured} vs {omega}"
        );
        assert!(
            ((measured - discrete) / discrete).abs() < 2e-4,
            "{name}, ratio {ratio}: ω {measured} vs the trapezoidal {discrete}"
        );
    }
}

#[test]
fn a_ball_hanging_from_a_cantilever_bends_it_by_its_rapier_weight() {
    // Rapier's gravity acts on the ball only (the tube's is off): the tube
    // learns the ball's weight M g from the velocity rapier gave it, so the
    // settled Timoshenko cantilever's tip sags by M g (L³/3EI + L/κGA)
    // (exact for quintic elements under an end load), and the tube holds the
    // ball up with M g.
    let g = Vec3::new(0.0, -9.81, 0.0);
    let mut app = app(1e-3, g);
    let m = 0.05_f32;
    let body = ball(&mut app, m, Vec3::X);
    let mut material = BeamMaterial::from_poisson(1e8, 0.3, 1000.0).unwrap();
    // About critical for the first mode (ω₁ ≈ 4.4 rad/s), carried ball
    // included: stiffness damping (the tube's mass damping does not act on
    // the ball it carries).
    material.stiffness_damping = 0.45;
    let tube = app
        .world_mut()
        .spawn((
            Tube::paper(cantilever(), 8).with_beam(material),
            TubeAttachments(vec![TubeAttachment::weld(body, TubePoint::Last, along_x())]),
            // The tube's own weight off: the ball's alone bends it.
            TubeLoads {
                gravity_scale: 0.0,
                ..default()
            },
        ))
        .id();
    for _ in 0..3000 {
        app.update();
    }
    let (e, nu, r) = (1e8_f64, 0.3, 0.01_f64);
    let ei = e * std::f64::consts::PI * r.powi(4) / 4.0;
    let area = std::f64::consts::PI * r * r;
    let kappa = 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu); // solid circle
    let kga = kappa * e / (2.0 * (1.0 + nu)) * area;
    let w = m as f64 * 9.81;
    let exact = w * (1.0 / (3.0 * ei) + 1.0 / kga);
    let body_y = app.world().get::<Transform>(body).unwrap().translation.y as f64;
    let tube_tip = app
        .world()
        .get::<TubeBody>(tube)
        .unwrap()
        .node_dofs(Field::Position, 8)
        .unwrap()
        .value
        .y;
    eprintln!(
        "ball y {body_y:e}, tube tip {tube_tip:e}, exact {:e}",
        -exact
    );
    assert!(
        ((-body_y - exact) / exact).abs() < 1e-4,
        "ball at {body_y} vs {}",
        -exact
    );
    assert!(
        ((-tube_tip - exact) / exact).abs() < 1e-4,
        "tip at {tube_tip} vs {}",
        -exact
    );
    let held = app.world().get::<TubeReactions>(tube).unwrap().0[0];
    assert!(
        (held.force - Vec3::new(0.0, w as f32, 0.0)).length() < 2e-3 * w as f32,
        "the tube holds the ball with {:?}",
        held.force
    );
}

/// A stiff, damped Timoshenko tube along +x from the origin (E = 1e9 Pa,
/// ρ = 1000 kg/m³, r = 1 cm, L = 1 m), held at node 0 by a rapier body at
/// the origin (`RigidBody::Fixed`: driven), carrying the dynamic 50 g ball
/// `ball` at node 8.
fn propped(app: &mut App, ball: Entity) -> (Entity, Entity) {
    let anchor = app
        .world_mut()
        .spawn((RigidBody::Fixed, Transform::default()))
        .id();
    let mut material = BeamMaterial::from_poisson(1e9, 0.3, 1000.0).unwrap();
    material.mass_damping = 20.0;
    let tube = app
        .world_mut()
        .spawn((
            Tube::paper(cantilever(), 8).with_beam(material),
            TubeAttachments(vec![
                TubeAttachment::weld(anchor, TubePoint::First, along_x()),
                TubeAttachment::weld(ball, TubePoint::Last, along_x()),
            ]),
        ))
        .id();
    (tube, anchor)
}

/// The settled propped cantilever under its weight `q L` [N]: with the prop
/// at tip deflection `d` (down, m) the prop pushes up by
/// `R = 3qL/8 - 3EI d/L³` (Euler-Bernoulli; shear adds ~1e-4 at this
/// slenderness). Checks what the tube exerts on the clamp (`qL - R` down)
/// and on the propping ball (`R` down), within 1 % of `qL`.
fn check_propped(app: &App, tube: Entity, ball: Entity) -> f32 {
    let q = 1000.0 * std::f32::consts::PI * 1e-4 * 9.81;
    let ei = 1e9 * std::f32::consts::FRAC_PI_4 * 1e-8;
    let d = -app.world().get::<Transform>(ball).unwrap().translation.y;
    let r = 3.0 * q / 8.0 - 3.0 * ei * d;
    let reactions = &app.world().get::<TubeReactions>(tube).unwrap().0;
    eprintln!(
        "tip deflection {d:e} m, prop {r} N; on the clamp {:?}, on the ball {:?}",
        reactions[0].force, reactions[1].force
    );
    let on_clamp = Vec3::new(0.0, -(q - r), 0.0);
    let on_ball = Vec3::new(0.0, -r, 0.0);
    assert!(
        (reactions[0].force - on_clamp).length() < 1e-2 * q,
        "clamp: {:?} vs {on_clamp:?}",
        reactions[0].force
    );
    assert!(
        (reactions[1].force - on_ball).length() < 1e-2 * q,
        "ball: {:?} vs {on_ball:?}",
        reactions[1].force
    );
    d
}

#[test]
fn a_closed_loop_through_a_rapier_joint_props_the_tube() {
    // Clamp → tube → carried ball → spherical joint → fixed anchor → clamp:
    // a closed loop through rapier. Rapier's joint holds the ball at the
    // tube's rest tip, so the tube settles as a propped cantilever; the
    // joint's corrections reach the tube as the ball's velocity changes (an
    // explicit spring on the node, at most the ball's m/dt² against a node
    // at least as heavy: stable).
    let g = Vec3::new(0.0, -9.81, 0.0);
    let mut app = app(1e-3, g);
    let pin = app
        .world_mut()
        .spawn((RigidBody::Fixed, Transform::from_translation(Vec3::X)))
        .id();
    let ball = ball(&mut app, 0.05, Vec3::X);
    app.world_mut()
        .entity_mut(ball)
        .insert(ImpulseJoint::new(pin, SphericalJointBuilder::new()));
    let (tube, _) = propped(&mut app, ball);
    let mut energy = Vec::new();
    for k in 0..3000 {
        app.update();
        if k % 100 == 99 {
            energy.push(
                app.world()
                    .get::<TubeBody>(tube)
                    .unwrap()
                    .model()
                    .total_energy(),
            );
        }
    }
    let d = check_propped(&app, tube, ball);
    // The joint's corrections reach the node at a quarter of rapier's rate
    // (`CORRECTION_SHARE`): a stiffness of m/(4 dt²) = 1.25e4 N/m, so the prop
    // R ≈ 1.15 N leaves the tip 9e-5 m low.
    assert!(d.abs() < 2e-4, "the joint let the tip sag by {d} m");
    // Settled: over the last second the energy stays within 1e-3 of its
    // value (what is left is rapier's f32 pose noise, 5e-5 here).
    let last = &energy[energy.len() - 10..];
    let spread = last.iter().cloned().fold(f64::MIN, f64::max)
        - last.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread < 1e-3 * last[0], "energy still moving: {last:?}");
}

#[test]
fn a_carried_ball_resting_on_a_rapier_box_props_the_tube() {
    // The same cantilever, its tip ball on a fixed rapier cuboid whose top
    // is 2.5 cm below the ball (half the free sag): rapier's contact stops
    // the tip there and the tube is propped by the contact force, which
    // reaches it as the ball's velocity change. At rest: no jitter.
    let g = Vec3::new(0.0, -9.81, 0.0);
    let mut app = app(1e-3, g);
    let top = -0.01 - 0.025;
    app.world_mut().spawn((
        RigidBody::Fixed,
        Collider::cuboid(0.1, 0.05, 0.1),
        // Frictionless: the ball turns with the tube's slope as it settles,
        // and friction against that is the collision issue's business.
        Friction {
            coefficient: 0.0,
            combine_rule: CoefficientCombineRule::Min,
        },
        Transform::from_xyz(1.0, top - 0.05, 0.0),
    ));
    let ball = ball(&mut app, 0.05, Vec3::X);
    let (tube, _) = propped(&mut app, ball);
    let mut last = Vec3::ZERO;
    let mut moved = 0.0_f32;
    for k in 0..3000 {
        app.update();
        let p = app.world().get::<Transform>(ball).unwrap().translation;
        if k >= 2900 {
            moved = moved.max((p - last).length());
        }
        last = p;
    }
    eprintln!("largest step of the ball over the last 0.1 s: {moved:e} m");
    let d = check_propped(&app, tube, ball);
    // On the box: the ball's bottom at its top, within rapier's allowed
    // penetration (its `allowed_linear_error`, 5 mm at the default length
    // unit of 1 m).
    let allowed = app
        .world_mut()
        .query::<&RapierContextSimulation>()
        .single(app.world())
        .unwrap()
        .integration_parameters
        .allowed_linear_error();
    assert!(
        d > 0.025 - 1e-4 && d < 0.025 + allowed,
        "tip deflection {d} m (allowed {allowed} m)"
    );
    assert!(
        moved < 1e-6,
        "the resting ball still moves {moved} m a step"
    );
}

#[test]
fn a_kinematic_rapier_instrument_and_its_node_agree_after_every_fixed_step() {
    // A kinematic position-based rapier body moved in FixedUpdate before
    // rapier's sync (0.3 m along x while turning 90° about z): at the end of
    // every fixed step the rod's node 0 is where the body is (the ordering
    // of the module docs: no step of lag). Settled, the rod is its rest
    // shape in the body's frame and stores no elastic energy.
    let mut app = app(1e-3, Vec3::ZERO);
    let handle = app
        .world_mut()
        .spawn((RigidBody::KinematicPositionBased, Transform::default()))
        .id();
    let mut material = BeamMaterial::from_poisson(1e8, 0.5, 1000.0).unwrap();
    material.mass_damping = 8.0;
    let tube = app
        .world_mut()
        .spawn((
            Tube::paper(cantilever(), 8).with_rod(material),
            TubeAttachments(vec![TubeAttachment::weld(
                handle,
                TubePoint::First,
                along_x(),
            )]),
        ))
        .id();
    let move_steps = 1000;
    let pose = move |k: usize| {
        let f = (k.min(move_steps) as f32 / move_steps as f32).min(1.0);
        let w = f * f * (3.0 - 2.0 * f);
        Transform::from_xyz(0.3 * w, 0.0, 0.0)
            .with_rotation(Quat::from_rotation_z(std::f32::consts::FRAC_PI_2 * w))
    };
    let mut step = 0_usize;
    app.add_systems(
        FixedUpdate,
        (move |mut t: Query<&mut Transform, With<RigidBody>>| {
            step += 1;
            for mut t in &mut t {
                if t.translation.y == 0.0 && t.translation.z == 0.0 {
                    *t = pose(step);
                }
            }
        })
        .before(PhysicsSet::SyncBackend),
    );
    let mut worst = 0.0_f32;
    for _ in 0..move_steps + 3000 {
        app.update();
        let held = *app.world().get::<Transform>(handle).unwrap();
        let body = app.world().get::<TubeBody>(tube).unwrap();
        let node = body.position_at(0.0, &GlobalTransform::IDENTITY).unwrap();
        worst = worst.max((node - held.translation).length());
    }
    assert!(worst < 1e-6, "node 0 was {worst} m from the instrument");
    let held = *app.world().get::<Transform>(handle).unwrap();
    assert!(
        (held.translation - Vec3::new(0.3, 0.0, 0.0)).length() < 1e-6,
        "{held:?}"
    );
    let body = app.world().get::<TubeBody>(tube).unwrap();
    let e = body.model().energies();
    assert!(e.elastic_position < 1e-9, "{e:?}");
    for j in 0..=8 {
        let p = body
            .position_at(j as f32 / 8.0, &GlobalTransform::IDENTITY)
            .unwrap();
        let want = Vec3::new(0.3, j as f32 / 8.0, 0.0);
        assert!((p - want).length() < 1e-5, "node {j}: {p:?} vs {want:?}");
    }
}

#[test]
fn a_carried_body_despawned_or_let_go_leaves_neither_its_mass_nor_its_weight() {
    // Three paper cantilevers under gravity: A carries a welded ball that is
    // then despawned, C one whose attachment is removed, B never carries
    // one. Reset to rest together, A and C then move exactly as B (the
    // ball's inertia is off the node, its last load gone), and A's missing
    // target is told once, not every step.
    let mut app = app(1e-3, Vec3::new(0.0, -9.81, 0.0));
    let spawn = |app: &mut App, z: f32, attachments: Option<Entity>| {
        let mut e = app.world_mut().spawn((
            Tube::paper(cantilever(), 8),
            Transform::from_xyz(0.0, 0.0, z),
            TubeSleep {
                enabled: false,
                ..default()
            },
        ));
        if let Some(body) = attachments {
            e.insert(TubeAttachments(vec![TubeAttachment::weld(
                body,
                TubePoint::Last,
                along_x(),
            )]));
        }
        e.id()
    };
    let ball_a = ball(&mut app, 0.05, Vec3::X);
    let ball_c = ball(&mut app, 0.05, Vec3::new(1.0, 0.0, 1.0));
    let a = spawn(&mut app, 0.0, Some(ball_a));
    let b = spawn(&mut app, -1.0, None);
    let c = spawn(&mut app, 1.0, Some(ball_c));
    let mut told = Vec::new();
    let run = |app: &mut App, told: &mut Vec<TubeRejected>, steps: usize| {
        for _ in 0..steps {
            app.update();
            told.extend(
                app.world_mut()
                    .resource_mut::<Messages<TubeRejected>>()
                    .drain(),
            );
        }
    };
    run(&mut app, &mut told, 20);
    let tip = |app: &App, e: Entity| {
        let body = app.world().get::<TubeBody>(e).unwrap();
        body.node_dofs(Field::Position, 8).unwrap().value
    };
    assert!(
        (tip(&app, a) - tip(&app, b)).norm() > 1e-6,
        "the ball weighs on A"
    );
    app.world_mut().despawn(ball_a);
    app.world_mut().entity_mut(c).remove::<TubeAttachments>();
    run(&mut app, &mut told, 1);
    for e in [a, b, c] {
        app.world_mut()
            .get_mut::<TubeBody>(e)
            .unwrap()
            .request_reset();
    }
    run(&mut app, &mut told, 30);
    let world = app.world();
    let body = |e: Entity| world.get::<TubeBody>(e).unwrap();
    assert!(body(b).node_dofs(Field::Position, 8).unwrap().value.y < -1e-6);
    for e in [a, c] {
        for field in [Field::Position, Field::Rotation] {
            for j in 0..=8 {
                let (got, want) = (
                    body(e).node_dofs(field, j).unwrap(),
                    body(b).node_dofs(field, j).unwrap(),
                );
                assert!(
                    (got.value - want.value).norm() < 1e-12,
                    "{field:?} of node {j}: {:?} vs {:?}",
                    got.value,
                    want.value
                );
            }
        }
    }
    assert_eq!(told.len(), 1, "{told:?}");
    assert_eq!((told[0].entity, told[0].target), (a, Some(ball_a)));
}

#[test]
fn tubes_fall_in_rapiers_gravity_unless_told_otherwise() {
    // One gravity: rapier's, set after the app started.
    let mut app = app(1.0 / 60.0, Vec3::new(0.0, -9.81, 0.0));
    for mut c in app
        .world_mut()
        .query::<&mut RapierConfiguration>()
        .iter_mut(app.world_mut())
    {
        c.gravity = Vec3::new(0.0, 0.0, -3.0);
    }
    app.update();
    assert_eq!(
        app.world().resource::<TubeGravity>().0,
        Vec3::new(0.0, 0.0, -3.0)
    );
    // Told otherwise, the tubes keep theirs.
    let mut own = App::new();
    own.add_plugins((
        MinimalPlugins,
        TransformPlugin,
        RapierPhysicsPlugin::<NoUserData>::default().in_fixed_schedule(),
        TubePlugin::default().with_own_gravity(),
    ))
    .insert_resource(bevy::time::TimeUpdateStrategy::FixedTimesteps(1))
    .insert_resource(TubeGravity(Vec3::new(0.0, -1.0, 0.0)));
    for _ in 0..3 {
        own.update();
    }
    assert_eq!(
        own.world().resource::<TubeGravity>().0,
        Vec3::new(0.0, -1.0, 0.0)
    );
}

#[test]
fn a_box_on_a_damped_cable_swings_on_as_the_cables_own_damping_allows() {
    // A 1 kg rapier ball carried at the end of a 1 m climbing rope pinned
    // above it, released 0.4 rad from the vertical: a pendulum. The rope's
    // mass damping α = 0.05/s acts on the rope's 65 g only, so over 10 s
    // the swing keeps nearly all of what it keeps undamped (its share of
    // the kinetic energy, about a fiftieth, decays at α); were α applied to
    // the ball too, e^(-α t/2) = 0.78 of it would be left.
    let swing = |alpha: f64| {
        let mut app = app(1.0 / 60.0, Vec3::new(0.0, -9.81, 0.0));
        let angle = 0.4_f32;
        let down = Vec3::new(angle.sin(), -angle.cos(), 0.0);
        let end = down * 1.0;
        let body = ball(&mut app, 1.0, end);
        // The rope's local +x along `down`.
        let frame = Quat::from_rotation_arc(Vec3::X, down);
        app.world_mut().spawn((
            Tube::cable(
                1.0,
                0.005,
                TubeMaterial::CLIMBING_ROPE.with_damping(alpha, 0.0),
                12,
            )
            .with_supports(vec![Support::ball(0)]),
            Transform::from_rotation(frame),
            TubeAttachments(vec![TubeAttachment::ball(
                body,
                TubePoint::Last,
                Transform::IDENTITY,
            )]),
        ));
        let mut amp: f32 = 0.0;
        for k in 0..600 {
            app.update();
            if k >= 480 {
                amp = amp.max(
                    app.world()
                        .get::<Transform>(body)
                        .unwrap()
                        .translation
                        .x
                        .abs(),
                );
            }
        }
        amp
    };
    let (damped, undamped) = (swing(0.05), swing(0.0));
    assert!(undamped > 0.2, "it swings: {undamped} m");
    assert!(damped / undamped > 0.98, "{damped} / {undamped}");
}

#[test]
fn a_tube_carrying_a_rapier_body_resumes_bit_for_bit_in_a_new_app() {
    // A pendulum saved mid-swing with the 1 kg body it carries, then resumed
    // in a second app (the body spawned at its saved pose and velocity, the
    // tube from its RON snapshot), goes on exactly as the original does:
    // the body is the scene's, not in the snapshot (lumped from both, the
    // tip had twice its inertia under one weight and swung 0.37 m off in
    // 1 s), and what the coupling writes to the body depends only on the
    // tube's state (a welded body's angular velocity once came from the
    // turn since the previous write, which a resumed tube has not seen).
    // A ball on a rope and a weld on a beam, 1 s at 60 Hz.
    let angle = 0.4_f32;
    let down = Vec3::new(angle.sin(), -angle.cos(), 0.0);
    let frame = Transform::from_rotation(Quat::from_rotation_arc(Vec3::X, down));
    let spawn_box = |app: &mut App, at: Transform, velocity: Velocity| {
        app.world_mut()
            .spawn((
                RigidBody::Dynamic,
                Collider::cuboid(0.02, 0.01, 0.01),
                ColliderMassProperties::Mass(1.0),
                at,
                velocity,
            ))
            .id()
    };
    let cases = [
        (
            "a ball on a rope",
            Tube::cable(
                1.0,
                0.005,
                TubeMaterial::CLIMBING_ROPE.with_damping(0.05, 0.0),
                12,
            ),
            false,
        ),
        (
            "a weld on a beam",
            Tube::beam(1.0, 0.005, TubeMaterial::NYLON_12, 12),
            true,
        ),
    ];
    for (name, tube, weld) in cases {
        let tube = tube.with_supports(vec![Support::ball(0)]);
        let holds = |body| {
            TubeAttachments(vec![if weld {
                TubeAttachment::weld(body, TubePoint::Last, Transform::IDENTITY)
            } else {
                TubeAttachment::ball(body, TubePoint::Last, Transform::IDENTITY)
            }])
        };
        let mut original = app(1.0 / 60.0, Vec3::new(0.0, -9.81, 0.0));
        let first = spawn_box(
            &mut original,
            Transform::from_translation(down),
            Velocity::zero(),
        );
        let rope = original.world_mut().spawn((tube, frame, holds(first))).id();
        for _ in 0..40 {
            original.update();
        }
        let saved = |app: &App, e: Entity| app.world().get::<TubeBody>(e).unwrap().snapshot();
        let text = ron::to_string(&saved(&original, rope).unwrap()).unwrap();
        let snapshot: TubeSnapshot = ron::from_str(&text).unwrap();
        assert!(
            snapshot.state.bodies.is_empty(),
            "{name}: {:?}",
            snapshot.state.bodies
        );
        let (at, velocity) = (
            *original.world().get::<Transform>(first).unwrap(),
            *original.world().get::<Velocity>(first).unwrap(),
        );
        assert!(
            velocity.linear.length() > 0.3,
            "{name}: mid-swing: {velocity:?}"
        );
        let mut resumed = app(1.0 / 60.0, Vec3::new(0.0, -9.81, 0.0));
        let second = spawn_box(&mut resumed, at, velocity);
        let copy = resumed
            .world_mut()
            .spawn((Tube::resume(snapshot), frame, holds(second)))
            .id();
        for step in 0..60 {
            original.update();
            resumed.update();
            let body = |app: &App, e| {
                let w = app.world();
                (
                    *w.get::<Transform>(e).unwrap(),
                    *w.get::<Velocity>(e).unwrap(),
                )
            };
            assert_eq!(
                body(&original, first),
                body(&resumed, second),
                "{name}, step {step}"
            );
            assert_eq!(
                saved(&original, rope).unwrap(),
                saved(&resumed, copy).unwrap(),
                "{name}, step {step}"
            );
        }
        let lumped = |app: &App, e: Entity| {
            let body = app.world().get::<TubeBody>(e).unwrap();
            body.model().snapshot().unwrap().state.bodies
        };
        let carried = lumped(&resumed, copy);
        assert_eq!(carried.len(), 1, "{name}: lumped once: {carried:?}");
        assert_eq!(carried, lumped(&original, rope), "{name}");
    }
}
