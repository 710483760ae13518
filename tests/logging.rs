//! Rejections and divergences reach the log (through `tracing`, which
//! Bevy's `LogPlugin` forwards), once per cause, besides their messages.

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_tube::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use tracing::{Event, Metadata, Subscriber, span};

/// Counts error-level events whose message names bevy_tube.
struct Counter;

static ERRORS: AtomicUsize = AtomicUsize::new(0);

impl Subscriber for Counter {
    fn enabled(&self, _: &Metadata<'_>) -> bool {
        true
    }
    fn new_span(&self, _: &span::Attributes<'_>) -> span::Id {
        span::Id::from_u64(1)
    }
    fn record(&self, _: &span::Id, _: &span::Record<'_>) {}
    fn record_follows_from(&self, _: &span::Id, _: &span::Id) {}
    fn event(&self, event: &Event<'_>) {
        if *event.metadata().level() == tracing::Level::ERROR
            && event.metadata().target().starts_with("bevy_tube")
        {
            ERRORS.fetch_add(1, Ordering::SeqCst);
        }
    }
    fn enter(&self, _: &span::Id) {}
    fn exit(&self, _: &span::Id) {}
}

#[test]
fn a_bad_tube_is_logged_once() {
    tracing::subscriber::set_global_default(Counter).expect("the only subscriber");
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, TubePlugin::default()))
        .insert_resource(TimeUpdateStrategy::FixedTimesteps(1));
    let bad = TubeParams {
        inner_radius: 1.0,
        ..TubeParams::paper_benchmark()
    };
    app.world_mut().spawn(Tube::paper(bad, 4));
    app.world_mut()
        .spawn(Tube::paper(TubeParams::paper_benchmark(), 4));
    // An attachment whose target is gone: logged once, not every step.
    let gone = app.world_mut().spawn_empty().id();
    app.world_mut().despawn(gone);
    app.world_mut().spawn((
        Tube::paper(TubeParams::paper_benchmark(), 4),
        TubeAttachments(vec![TubeAttachment::ball(
            gone,
            TubePoint::First,
            Transform::default(),
        )]),
    ));
    for _ in 0..10 {
        app.update();
    }
    assert_eq!(ERRORS.load(Ordering::SeqCst), 2);
}
