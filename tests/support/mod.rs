//! A headless app for the ECS tests that need no rapier: the plugin, the
//! fixed clock stepped once an update, and what the tubes said.
#![allow(dead_code)]

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_tube::prelude::*;

/// `MinimalPlugins`, transforms and the tubes, one fixed step of `dt` [s]
/// an update; [`Seen`] counts resets and collects rejections.
pub fn app(dt: f64) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, TubePlugin::default()))
        .insert_resource(TimeUpdateStrategy::FixedTimesteps(1))
        .insert_resource(Time::<Fixed>::from_seconds(dt))
        .init_resource::<Seen>()
        .add_systems(Last, count);
    app
}

/// What the tubes said so far.
#[derive(Resource, Default)]
pub struct Seen {
    /// `TubeReset`s.
    pub resets: usize,
    /// Every `TubeRejected`, as text.
    pub rejected: Vec<String>,
}

fn count(
    mut reset: MessageReader<TubeReset>,
    mut rejected: MessageReader<TubeRejected>,
    mut seen: ResMut<Seen>,
) {
    seen.resets += reset.read().count();
    seen.rejected.extend(rejected.read().map(|r| r.to_string()));
}
