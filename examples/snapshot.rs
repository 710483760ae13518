//! Render an example's scene offscreen to a PNG: no window, and no GPU
//! needed (wgpu picks Mesa's lavapipe Vulkan driver from Debian's
//! `mesa-vulkan-drivers`).
//!
//! `cargo run --release --example snapshot -- quickstart docs/quickstart.png [frames] [width height]`
//!
//! It prints one JSON line: the scene, the image size and the wall time of
//! a frame (one `App::update`: the simulation, the tube's mesh and the
//! render through lavapipe) over the frames after the first ten, median
//! and 90th percentile.

use bevy::asset::RenderAssetUsages;
use bevy::camera::RenderTarget;
use bevy::image::Image;
use bevy::prelude::*;
use bevy::render::RenderPlugin;
use bevy::render::render_resource::TextureFormat;
use bevy::render::view::screenshot::{Screenshot, save_to_disk};
use bevy::time::TimeUpdateStrategy;
use bevy::window::ExitCondition;
use bevy_tube::prelude::*;
use std::time::Duration;

#[path = "paper_release.rs"]
mod paper_release;
#[path = "quickstart.rs"]
mod quickstart;
#[path = "soft_cable.rs"]
mod soft_cable;

#[derive(Resource)]
struct Target(Handle<Image>);

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(name), Some(out)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: snapshot <quickstart|paper_release|soft_cable> <out.png> [frames]");
        std::process::exit(2);
    };
    let frames: u32 = args.get(3).and_then(|f| f.parse().ok()).unwrap_or(120);
    let width: u32 = args.get(4).and_then(|f| f.parse().ok()).unwrap_or(960);
    let height: u32 = args.get(5).and_then(|f| f.parse().ok()).unwrap_or(540);
    let mut app = App::new();
    let plugins = DefaultPlugins
        .set(WindowPlugin {
            primary_window: None,
            exit_condition: ExitCondition::DontExit,
            ..default()
        })
        .set(RenderPlugin {
            synchronous_pipeline_compilation: true,
            ..default()
        });
    // Built with the `window` feature too: we own the loop, no winit.
    #[cfg(feature = "window")]
    let plugins = plugins.disable::<bevy::winit::WinitPlugin>();
    app.add_plugins((
        plugins,
        TubePlugin::default().with_substeps(if name == "quickstart" { 4 } else { 1 }),
    ))
    // Simulated time advances a 60 Hz frame per update, however fast we render.
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / 60.0,
    )));
    match name.as_str() {
        "quickstart" => quickstart::scene(&mut app),
        "paper_release" => paper_release::scene(&mut app),
        "soft_cable" => soft_cable::scene(&mut app),
        other => {
            eprintln!("unknown scene {other:?}");
            std::process::exit(2);
        }
    }
    let mut image = Image::new_target_texture(width, height, TextureFormat::Rgba8UnormSrgb, None);
    image.asset_usage = RenderAssetUsages::RENDER_WORLD;
    let handle = app.world_mut().resource_mut::<Assets<Image>>().add(image);
    app.insert_resource(Target(handle.clone()))
        .add_systems(PostStartup, render_to_target);
    app.finish();
    app.cleanup();
    let mut times = Vec::with_capacity(frames as usize);
    for _ in 0..frames {
        let start = std::time::Instant::now();
        app.update();
        times.push(start.elapsed().as_secs_f64() * 1e3);
    }
    // The first frames compile pipelines and upload meshes.
    let mut steady: Vec<f64> = times.iter().skip(10).copied().collect();
    steady.sort_by(f64::total_cmp);
    let at = |q: f64| {
        steady
            .get(((steady.len() as f64 - 1.0) * q).round() as usize)
            .copied()
    };
    println!(
        "{{\"scene\":\"{name}\",\"width\":{width},\"height\":{height},\"frames\":{},\"median_frame_ms\":{:.2},\"p90_frame_ms\":{:.2}}}",
        steady.len(),
        at(0.5).unwrap_or(f64::NAN),
        at(0.9).unwrap_or(f64::NAN)
    );
    app.world_mut()
        .spawn(Screenshot::image(handle))
        .observe(save_to_disk(out.clone()));
    // Give the read-back a few frames to reach the disk.
    for _ in 0..30 {
        app.update();
        std::thread::sleep(Duration::from_millis(30));
        if std::path::Path::new(out).exists() {
            break;
        }
    }
    for _ in 0..3 {
        app.update();
    }
}

/// Point every camera of the scene at the offscreen image.
fn render_to_target(
    mut commands: Commands,
    cameras: Query<Entity, With<Camera>>,
    target: Res<Target>,
) {
    for e in &cameras {
        commands
            .entity(e)
            .insert(RenderTarget::from(target.0.clone()));
    }
}
