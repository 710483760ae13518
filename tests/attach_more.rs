//! Attachments that declare their own supports, welds without hand-built
//! frames, and targets away from their node, as a user meets them.

mod support;

use bevy::prelude::*;
use bevy_tube::prelude::*;
use bevy_tube::tube_spline::Field;

use support::app;

fn tip(app: &App, e: Entity) -> Vec3 {
    let body = app.world().get::<TubeBody>(e).unwrap();
    let l = body.model().spec().length() as f32;
    body.position_at(l, app.world().get::<GlobalTransform>(e).unwrap())
        .unwrap()
}

#[test]
fn a_far_target_is_approached_without_resets_and_a_ball_needs_no_declared_support() {
    // A 3 m rope along +x, clamped at s = 0, its far end attached (a ball,
    // with no support declared for it) to a post 2 m from the clamp: the
    // end is 1 m from its target when the attachment starts. (The real-time
    // cable: the Kirchhoff rod with Newton's full convergence fails its
    // steps on this rope at 60 Hz even with the target at its end, a rod
    // dynamics matter of its own.)
    for (name, tube) in [(
        "Cable",
        Tube::cable(
            3.0,
            0.005,
            TubeMaterial::CLIMBING_ROPE.with_damping(1.0, 0.0),
            24,
        ),
    )] {
        let mut app = app(1.0 / 60.0);
        let post = app
            .world_mut()
            .spawn(Transform::from_xyz(2.0, 0.0, 0.0))
            .id();
        let rope = app
            .world_mut()
            .spawn((
                tube,
                TubeAttachments(vec![TubeAttachment::ball(
                    post,
                    TubePoint::Last,
                    Transform::IDENTITY,
                )]),
            ))
            .id();
        for _ in 0..15 * 60 {
            app.update();
        }
        let seen = app.world().resource::<support::Seen>();
        assert_eq!(seen.resets, 0, "{name}: reset");
        assert!(seen.rejected.is_empty(), "{name}: {:?}", seen.rejected);
        let end = tip(&app, rope);
        assert!(
            (end - Vec3::new(2.0, 0.0, 0.0)).length() < 1e-3,
            "{name}: the end at {end}"
        );
        // Come to rest: over the last second no node moves 1 mm. (The
        // midpoint rule's end-of-step velocity can still alternate from
        // step to step on rows of next to no inertia while the positions
        // stand still, so the positions are what is checked.)
        let nodes = |app: &App| {
            let m = app.world().get::<TubeBody>(rope).unwrap().model();
            (0..=24)
                .map(|j| m.node_dofs(Field::Position, j).unwrap().value)
                .collect::<Vec<_>>()
        };
        let before = nodes(&app);
        for _ in 0..60 {
            app.update();
        }
        let moved = before
            .iter()
            .zip(nodes(&app))
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(
            moved < 1e-3,
            "{name}: a node moved {moved} m in the last second"
        );
    }
}

#[test]
fn a_weld_taken_where_it_is_carries_the_node_with_its_target() {
    let mut app = app(1.0 / 120.0);
    let handle = app
        .world_mut()
        .spawn(Transform::from_xyz(0.3, 0.2, -0.1))
        .id();
    // A stiff steel rod, clamped at s = 0 by default; its far end welded
    // to a handle as they are (no offset to build).
    let rod = app
        .world_mut()
        .spawn((
            Tube::cable(
                0.5,
                0.004,
                TubeMaterial::STAINLESS_STEEL.with_damping(5.0, 0.0),
                8,
            ),
            TubeAttachments(vec![TubeAttachment::weld_here(handle, TubePoint::Last)]),
        ))
        .id();
    app.update();
    app.update();
    let start = tip(&app, rod);
    // The handle moves 2 cm along +y: the welded end goes with it.
    for _ in 0..240 {
        app.world_mut()
            .get_mut::<Transform>(handle)
            .unwrap()
            .translation
            .y += 0.02 / 240.0;
        app.update();
    }
    for _ in 0..240 {
        app.update();
    }
    let end = tip(&app, rod);
    assert!(
        (end - (start + Vec3::new(0.0, 0.02, 0.0))).length() < 1e-4,
        "{start} -> {end}"
    );
    let seen = app.world().resource::<support::Seen>();
    assert!(seen.rejected.is_empty(), "{:?}", seen.rejected);
    // The weld holds the end's orientation: a torque reaches the handle.
    let r = app.world().get::<TubeReactions>(rod).unwrap().0[0];
    assert!(r.torque.length() > 0.0 && r.force.length() > 0.0, "{r:?}");
}

#[test]
fn a_weld_along_a_direction_builds_its_own_frame() {
    let a = TubeAttachment::weld_along(
        Entity::PLACEHOLDER,
        TubePoint::First,
        Vec3::X,
        Vec3::new(0.0, 2.0, 0.0),
    );
    // The section frame's third axis is the tangent asked for, unit.
    let z = a.offset.rotation * Vec3::Z;
    assert!((z - Vec3::Y).length() < 1e-6, "{z}");
    assert_eq!(a.offset.translation, Vec3::X);
    assert!(a.orientation);
}
