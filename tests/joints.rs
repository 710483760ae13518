//! Attachments at any arc length and from tube to tube (held by joints), as
//! a user meets them: a prop under a beam between its nodes, a rope tied
//! to a rope, a guidewire locked in its catheter's hub, a clip dragged
//! along, and what is refused.

mod support;

use bevy::prelude::*;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::TubeSpec;

use support::app;

const G: f64 = 9.81;

/// The world position of tube `e`'s point at `s` \[m\].
fn point(app: &App, e: Entity, s: f32) -> Vec3 {
    let body = app.world().get::<TubeBody>(e).unwrap();
    body.position_at(s, app.world().get::<GlobalTransform>(e).unwrap())
        .unwrap()
}

/// What tube `e` does to its supports, summed (force \[N\], world = model
/// frame here: the tubes are not turned).
fn on_supports(app: &App, e: Entity) -> f64 {
    let m = app.world().get::<TubeBody>(e).unwrap().model();
    m.spec()
        .supports
        .iter()
        .map(|s| m.node_load_on_support(s.node).unwrap().0.y)
        .sum()
}

fn run(app: &mut App, steps: usize) {
    for _ in 0..steps {
        app.update();
    }
}

#[test]
fn a_prop_between_nodes_carries_the_propped_cantilevers_reaction() {
    // A nylon cantilever (EB, 1 m, r = 1 cm, clamped at s = 0), propped at
    // a = 0.7 m, between nodes 4 and 5 of 7 elements: the prop's reaction
    // is w (6L² − 4La + a²)/(8a) by superposition of the cantilever's
    // deflections. Damped (α = 20 /s) and numerically damped Newmark to
    // settle the stiff modes.
    let mut app = app(1e-3);
    let (l, a) = (1.0, 0.7);
    let material = TubeMaterial::NYLON_12.with_damping(20.0, 0.0);
    let spec = TubeSpec::euler_bernoulli(l, 0.01, material, 7);
    let w = G * spec.mass_per_length();
    let prop = app
        .world_mut()
        .spawn(Transform::from_xyz(a as f32, 0.0, 0.0))
        .id();
    let beam = app
        .world_mut()
        .spawn((
            Tube::from_spec(spec).with_betas(0.6, 0.605),
            TubeAttachments(vec![TubeAttachment::ball(
                prop,
                TubePoint::ArcLength(a as f32),
                Transform::IDENTITY,
            )]),
        ))
        .id();
    run(&mut app, 3000);
    let seen = app.world().resource::<support::Seen>();
    assert!(seen.rejected.is_empty(), "{:?}", seen.rejected);
    let exact = w * (6.0 * l * l - 4.0 * l * a + a * a) / (8.0 * a);
    // The tube pushes the prop down with the reaction.
    let r = app.world().get::<TubeReactions>(beam).unwrap().0[0];
    let got = -r.force.y as f64;
    // The quintic elements cannot kink at the prop inside an element: a
    // 1e-3 discretisation error at 7 elements (the core's test), and f32.
    assert!(
        (got - exact).abs() < 2e-3 * exact,
        "prop {got} N, exact {exact} N"
    );
    let held = point(&app, beam, a as f32);
    assert!(
        (held - Vec3::new(a as f32, 0.0, 0.0)).length() < 1e-6,
        "{held}"
    );
    // The clamp takes the rest of the weight.
    let clamp = -on_supports(&app, beam);
    assert!(
        (clamp + got - w * l).abs() < 1e-4 * w * l,
        "clamp {clamp} N"
    );
}

#[test]
fn two_wires_tied_between_nodes_close_the_gap_and_the_pair_balances_its_weight() {
    // Two 1 m steel wires (Timoshenko, r = 1.5 mm, clamped at s = 0), one
    // along +x, one along +z from (0.85, 0.12, -0.85): their points at
    // 0.85 m (between nodes) cross 12 cm apart, more than an element. Tied
    // there (a ball between the two tubes), the gap closes at
    // APPROACH_SPEED, and at rest the clamps carry both wires' weight.
    let mut app = app(1e-3);
    let material = TubeMaterial::STAINLESS_STEEL.with_damping(20.0, 0.0);
    let spec = TubeSpec::beam(1.0, 0.0015, material, 9);
    let w = G * spec.mass_per_length() * 1.0;
    let a = app
        .world_mut()
        .spawn(Tube::from_spec(spec.clone()).with_betas(0.6, 0.605))
        .id();
    let turn = Quat::from_rotation_y(-std::f32::consts::FRAC_PI_2);
    let b = app
        .world_mut()
        .spawn((
            Tube::from_spec(spec).with_betas(0.6, 0.605),
            Transform::from_xyz(0.85, 0.12, -0.85).with_rotation(turn),
            TubeAttachments(vec![TubeAttachment::ball_to_tube(
                a,
                TubePoint::ArcLength(0.85),
                TubePoint::ArcLength(0.85),
            )]),
        ))
        .id();
    run(&mut app, 2);
    let gap0 = (point(&app, a, 0.85) - point(&app, b, 0.85)).length();
    assert!(gap0 > 0.11, "the wires start {gap0} m apart");
    run(&mut app, 3000);
    let seen = app.world().resource::<support::Seen>();
    assert!(seen.rejected.is_empty(), "{:?}", seen.rejected);
    assert_eq!(seen.resets, 0);
    let gap = (point(&app, a, 0.85) - point(&app, b, 0.85)).length();
    assert!(gap < 1e-6, "tied {gap} m apart");
    // Statics of the pair: the clamps carry both weights (to the damping's
    // decay over the run); the tie's loads are equal and opposite.
    let clamps = -(on_supports(&app, a) + on_supports(&app, b));
    assert!(
        (clamps - 2.0 * w).abs() < 1e-4 * 2.0 * w,
        "clamps {clamps} N, weight {} N",
        2.0 * w
    );
    // The tie pulls b down and a up: what b does to a is upward.
    let r = app.world().get::<TubeReactions>(b).unwrap().0[0];
    assert!(r.force.y > 0.0 && r.force.is_finite(), "{r:?}");
}

#[test]
fn a_guidewire_welded_in_its_catheters_hub_is_carried_as_one() {
    // A stiff catheter shaft (Timoshenko, steel, 0.3 m, r = 1 mm, clamped
    // at its hub s = 0) and a nitinol guidewire (Timoshenko, 0.3 m,
    // r = 0.4 mm, no support) whose point at 0.05 m (between nodes) starts
    // at the hub and is welded there: the guidewire hangs from the
    // catheter, the hub's clamp carries both weights, and the weld keeps
    // the sections' relative turn. (Both deflect a few millimetres: the
    // linear beams are in their range.) The guidewire as a Timoshenko beam
    // and as the shearable rod (its sections a director of their own).
    let damped = |m: TubeMaterial| m.with_damping(20.0, 0.0);
    let wires = [
        Tube::from_spec(
            TubeSpec::beam(0.3, 0.0004, damped(TubeMaterial::NITINOL), 6).with_supports(vec![]),
        )
        .with_betas(0.6, 0.605),
        Tube::from_spec(
            TubeSpec::rod(0.3, 0.0004, damped(TubeMaterial::NITINOL), 6).with_supports(vec![]),
        ),
    ];
    for wire_tube in wires {
        let name = wire_tube.spec.model.name();
        let wire_spec = wire_tube.spec.clone();
        let mut app = app(1e-3);
        let catheter_spec = TubeSpec::beam(0.3, 0.001, damped(TubeMaterial::STAINLESS_STEEL), 6);
        let w = G * (catheter_spec.mass_per_length() + wire_spec.mass_per_length()) * 0.3;
        let catheter = app
            .world_mut()
            .spawn(Tube::from_spec(catheter_spec).with_betas(0.6, 0.605))
            .id();
        let wire = app
            .world_mut()
            .spawn((
                wire_tube,
                Transform::from_xyz(-0.05, 0.0, 0.0),
                TubeAttachments(vec![TubeAttachment::weld_to_tube(
                    catheter,
                    TubePoint::First,
                    TubePoint::ArcLength(0.05),
                )]),
            ))
            .id();
        run(&mut app, 3000);
        let seen = app.world().resource::<support::Seen>();
        assert!(seen.rejected.is_empty(), "{name}: {:?}", seen.rejected);
        let gap = (point(&app, catheter, 0.0) - point(&app, wire, 0.05)).length();
        assert!(gap < 1e-6, "{name}: {gap} m from the hub");
        // The clamp holds the catheter's node 0 straight: the wire's section
        // there keeps the catheter's frame (both along +x at the start).
        let frame = |e: Entity, s: f64| {
            let m = app.world().get::<TubeBody>(e).unwrap().model();
            m.frame_at(s).unwrap()
        };
        let relative = frame(wire, 0.05) * frame(catheter, 0.0).inverse();
        let turn = bevy_tube::tube_spline::geometry::rotation_vector(&relative);
        assert!(
            turn.norm() < 1e-6,
            "{name}: the wire turned {} rad at the hub",
            turn.norm()
        );
        let clamp = -on_supports(&app, catheter);
        assert!(
            (clamp - w).abs() < 1e-4 * w,
            "{name}: clamp {clamp} N, weights {w} N"
        );
        // The wire's weight reaches the catheter through the weld.
        let r = app.world().get::<TubeReactions>(wire).unwrap().0[0];
        let wire_weight = w - G
            * app
                .world()
                .get::<TubeBody>(catheter)
                .unwrap()
                .model()
                .spec()
                .mass_per_length()
            * 0.3;
        assert!(
            (-r.force.y as f64 - wire_weight).abs() < 1e-4 * wire_weight,
            "{name}: {r:?}"
        );
    }
}

#[test]
fn a_clip_between_nodes_follows_its_handle_at_every_step() {
    let mut app = app(1.0 / 500.0);
    let handle = app
        .world_mut()
        .spawn(Transform::from_xyz(0.45, 0.0, 0.0))
        .id();
    let cable = app
        .world_mut()
        .spawn((
            Tube::cable(0.6, 0.002, TubeMaterial::FLEXIBLE_PVC, 8),
            TubeAttachments(vec![TubeAttachment::ball(
                handle,
                TubePoint::ArcLength(0.45),
                Transform::IDENTITY,
            )]),
        ))
        .id();
    for k in 0..500 {
        // The handle moves at 0.2 m/s up and 0.1 m/s across.
        let at = Vec3::new(0.45, 0.0, 0.0) + Vec3::new(0.0, 0.2, 0.1) * (k as f32 / 500.0);
        app.world_mut()
            .get_mut::<Transform>(handle)
            .unwrap()
            .translation = at;
        app.update();
        if app.world().get::<TubeBody>(cable).is_none() {
            continue; // (built in the first fixed step)
        }
        let p = point(&app, cable, 0.45);
        assert!(
            (p - at).length() < 1e-5,
            "step {k}: clip at {p}, handle at {at}"
        );
    }
    let seen = app.world().resource::<support::Seen>();
    assert!(seen.rejected.is_empty(), "{:?}", seen.rejected);
    assert_eq!(seen.resets, 0);
}

#[test]
fn two_rods_side_by_side_are_drawn_together_and_welded_tip_to_tip() {
    // Two 1 m nylon tubes clamped side by side 10 cm apart (an element
    // length), their tips welded: the gap closes at APPROACH_SPEED (a
    // rod's point jumped 2 cm or more in one step diverged), and each
    // then ends as a guided cantilever deflected δ = 5 cm, its tip held
    // straight: the weld pulls with 12 EI δ / L³. No gravity; 1 % for the
    // rods' large deformation at δ/L = 0.05 (their foreshortening and the
    // pull's turn, (δ/L)²-sized, a few 1e-3) and the 6 s of settling.
    for model in ["the shearable rod", "the Kirchhoff rod", "the cable"] {
        let mut app = app(1.0 / 60.0);
        app.insert_resource(TubeGravity(Vec3::ZERO));
        let material = TubeMaterial::NYLON_12.with_damping(2.0, 0.0);
        let tube = || match model {
            "the shearable rod" => Tube::rod(1.0, 0.004, material, 10),
            "the Kirchhoff rod" => Tube::kirchhoff_rod(1.0, 0.004, material, 10),
            _ => Tube::cable(1.0, 0.004, material, 10),
        };
        let a = app.world_mut().spawn(tube()).id();
        let b = app
            .world_mut()
            .spawn((
                tube(),
                Transform::from_xyz(0.0, 0.0, 0.1),
                TubeAttachments(vec![TubeAttachment::weld_to_tube(
                    a,
                    TubePoint::Last,
                    TubePoint::Last,
                )]),
            ))
            .id();
        run(&mut app, 360);
        let seen = app.world().resource::<support::Seen>();
        assert!(seen.rejected.is_empty(), "{model}: {:?}", seen.rejected);
        assert_eq!(seen.resets, 0, "{model}");
        let gap = (point(&app, a, 1.0) - point(&app, b, 1.0)).length();
        assert!(gap < 1e-6, "{model}: tips {gap} m apart");
        let spec = app
            .world()
            .get::<TubeBody>(a)
            .unwrap()
            .model()
            .spec()
            .clone();
        let ei = spec.model.material().unwrap().youngs_modulus
            * std::f64::consts::PI
            * 0.004_f64.powi(4)
            / 4.0;
        let want = 12.0 * ei * 0.05;
        let pull = app.world().get::<TubeReactions>(b).unwrap().0[0].force.z as f64;
        assert!(
            (pull / want - 1.0).abs() < 1e-2,
            "{model}: the weld pulls {pull} N, 12 EI δ/L³ = {want} N"
        );
    }
}

#[test]
fn a_tube_to_tube_attachment_whose_target_is_not_a_tube_is_refused_once_and_named() {
    let mut app = app(1.0 / 240.0);
    let post = app.world_mut().spawn(Transform::IDENTITY).id();
    let to_a_post = app
        .world_mut()
        .spawn((
            Tube::beam(1.0, 0.003, TubeMaterial::NYLON_12, 6),
            TubeAttachments(vec![TubeAttachment::ball_to_tube(
                post,
                TubePoint::First,
                TubePoint::ArcLength(0.3),
            )]),
        ))
        .id();
    run(&mut app, 30);
    let seen = app.world().resource::<support::Seen>();
    // Once per cause, not every step.
    assert_eq!(seen.rejected.len(), 1, "{:#?}", seen.rejected);
    assert!(
        seen.rejected[0].contains("attachment.target"),
        "{:?}",
        seen.rejected
    );
    // Nothing holds it: its point fell under gravity.
    let p = point(&app, to_a_post, 0.3);
    assert!(p.y < -1e-4, "{p}");
}
