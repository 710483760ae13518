//! `.tube.ron` files through Bevy's asset server: a file loads into a
//! running tube, a bad file is a load error and spawns nothing.
#![cfg(feature = "asset")]

use bevy::asset::{AssetPlugin, LoadState};
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_tube::prelude::*;
use bevy_tube::{TubeAsset, TubeAssetPlugin, TubeSource};

fn app() -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        TransformPlugin,
        AssetPlugin::default(),
        TubePlugin::default(),
        TubeAssetPlugin,
    ))
    .insert_resource(TimeUpdateStrategy::FixedTimesteps(1));
    app
}

fn load_until_done(app: &mut App, handle: &Handle<TubeAsset>) -> LoadState {
    for _ in 0..2000 {
        app.update();
        let state = app.world().resource::<AssetServer>().load_state(handle);
        if matches!(state, LoadState::Loaded | LoadState::Failed(_)) {
            app.update();
            return state;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    panic!("the asset did not load");
}

#[test]
fn a_tube_file_loads_into_a_stepping_tube() {
    let mut app = app();
    let handle: Handle<TubeAsset> = app
        .world()
        .resource::<AssetServer>()
        .load("hanging_cable.tube.ron");
    let e = app.world_mut().spawn(TubeSource(handle.clone())).id();
    assert!(matches!(
        load_until_done(&mut app, &handle),
        LoadState::Loaded
    ));
    for _ in 0..20 {
        app.update();
    }
    let tube = app.world().get::<Tube>(e).expect("the file's tube");
    assert_eq!(tube.spec.elements, 10);
    assert!(matches!(tube.spec.model, Model::Timoshenko(_)));
    let loads = app.world().get::<TubeLoads>(e).unwrap();
    assert_eq!(loads.gravity_scale, 0.0, "the file's own gravity");
    assert!(loads.force_density.y < 0.0);
    let body = app.world().get::<TubeBody>(e).expect("built");
    assert!(body.model().steps() > 0);
    let tip = body.local_position_at(1.0).unwrap();
    assert!(tip.y < 0.0 && tip.is_finite(), "sags: {tip}");
}

#[test]
fn a_bad_tube_file_fails_to_load_and_spawns_no_tube() {
    let dir = std::env::temp_dir().join(format!("bevy-tube-asset-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/hanging_cable.tube.ron"
    ))
    .unwrap();
    std::fs::write(
        dir.join("bad.tube.ron"),
        text.replace("elements: 10", "elements: 0"),
    )
    .unwrap();
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        TransformPlugin,
        AssetPlugin {
            file_path: dir.to_string_lossy().into_owned(),
            ..default()
        },
        TubePlugin::default(),
        TubeAssetPlugin,
    ));
    let handle: Handle<TubeAsset> = app.world().resource::<AssetServer>().load("bad.tube.ron");
    let e = app.world_mut().spawn(TubeSource(handle.clone())).id();
    match load_until_done(&mut app, &handle) {
        LoadState::Failed(err) => {
            let msg = err.to_string();
            assert!(msg.contains("elements"), "{msg}");
        }
        s => panic!("{s:?}"),
    }
    assert!(app.world().get::<Tube>(e).is_none());
    let _ = std::fs::remove_dir_all(&dir);
}
