//! Tube description files as Bevy assets (feature `asset`).
//!
//! A `.tube.ron` file (the schema is in [`tube_spline::file`]) loads as a
//! [`TubeAsset`]: the [`Tube`] and [`TubeLoads`] it describes, checked by
//! building the model once in the loader, so a bad file is a load error
//! (with its line and column) and never reaches the simulation. Put a
//! [`TubeSource`] on an entity: [`TubeAssetPlugin`] inserts the `Tube` and
//! `TubeLoads` when the asset loads, and again when the file changes (hot
//! reload rebuilds the tube, keeping its pose and velocity). The file's
//! `output` section, and an `initial` of `Static` or `Given`, are for
//! `tube-bench run`; in an app the tube starts at rest, or where an
//! `initial: Shape(..)` puts it (a [`TubeStart`](crate::TubeStart)). Its `gravity`,
//! when given, replaces the world's [`TubeGravity`](crate::TubeGravity) for
//! this tube (as a force density, `gravity_scale = 0`).

use bevy::asset::{AssetLoader, LoadContext, io::Reader};
use bevy::prelude::*;
use thiserror::Error;
use tube_spline::file::{FileError, TubeFile, build};

use crate::{Tube, TubeLoads};

/// A loaded `.tube.ron` file.
#[derive(Asset, TypePath, Clone, Debug)]
pub struct TubeAsset {
    /// The tube the file describes.
    pub tube: Tube,
    /// Its loads (world space, as `TubeLoads` takes them).
    pub loads: TubeLoads,
    /// Where the tube starts, from the file's `initial: Shape(..)` (with
    /// `settle`), as the [`TubeStart`](crate::TubeStart) the plugin inserts.
    pub start: Option<crate::TubeStart>,
    /// The parsed file (for its `initial` and `output` sections).
    pub file: TubeFile,
}

/// Spawn-time link from an entity to the file that defines its tube.
#[derive(Component, Clone, Debug)]
pub struct TubeSource(pub Handle<TubeAsset>);

/// Why a `.tube.ron` file did not load.
#[derive(Debug, Error)]
pub enum TubeAssetError {
    /// Reading the file failed.
    #[error("could not read the file: {0}")]
    Io(#[from] std::io::Error),
    /// The file is not UTF-8 text.
    #[error("not UTF-8: {0}")]
    Utf8(#[from] std::str::Utf8Error),
    /// The file's contents are invalid (the line, column and field say where).
    #[error(transparent)]
    File(#[from] FileError),
}

/// Loads `.tube.ron` files.
#[derive(Default, TypePath)]
pub struct TubeAssetLoader;

impl AssetLoader for TubeAssetLoader {
    type Asset = TubeAsset;
    type Settings = ();
    type Error = TubeAssetError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        _settings: &(),
        load_context: &mut LoadContext<'_>,
    ) -> Result<TubeAsset, TubeAssetError> {
        let mut bytes = Vec::new();
        reader.read_to_end(&mut bytes).await?;
        let text = std::str::from_utf8(&bytes)?;
        let path = load_context.path().to_string();
        Ok(TubeAsset::from_text(text, &path)?)
    }

    fn extensions(&self) -> &[&str] {
        &["tube.ron"]
    }
}

fn v3(t: (f64, f64, f64)) -> Vec3 {
    Vec3::new(t.0 as f32, t.1 as f32, t.2 as f32)
}

impl TubeAsset {
    /// Parse, check by building the model once, and convert.
    pub fn from_text(text: &str, path: &str) -> Result<Self, FileError> {
        let file = TubeFile::parse(text, path)?;
        let built = build(&file, text, path)?;
        // The built model's spec: the file's, with a fitted rest shape's length.
        let cfg = built.model.spec();
        let tube = Tube::from_spec(cfg.clone());
        // The pose the build put the tube in (checked there).
        let start = match &file.initial {
            tube_spline::file::InitialSpec::Shape(s) => {
                built.model.shape().ok().map(|shape| crate::TubeStart {
                    shape,
                    settle: s.settle,
                })
            }
            _ => None,
        };
        let l = &file.loads;
        let mut force_density = l.force_density.map_or(Vec3::ZERO, v3);
        if let Some(g) = l.gravity {
            force_density += v3(g) * cfg.mass_per_length() as f32;
        }
        let loads = TubeLoads {
            forces: l.forces.iter().map(|p| (p.s as f32, v3(p.value))).collect(),
            torques: l
                .torques
                .iter()
                .map(|p| (p.s as f32, v3(p.value)))
                .collect(),
            force_density,
            gravity_scale: if l.gravity.is_some() { 0.0 } else { 1.0 },
        };
        Ok(Self {
            tube,
            loads,
            start,
            file,
        })
    }
}

/// Registers the asset and its loader, and keeps `TubeSource` entities' tubes
/// in step with their files.
pub struct TubeAssetPlugin;

impl Plugin for TubeAssetPlugin {
    fn build(&self, app: &mut App) {
        app.init_asset::<TubeAsset>()
            .init_asset_loader::<TubeAssetLoader>()
            .add_systems(PreUpdate, apply_tube_assets);
    }
}

fn apply_tube_assets(
    mut commands: Commands,
    mut events: MessageReader<AssetEvent<TubeAsset>>,
    assets: Res<Assets<TubeAsset>>,
    sources: Query<(Entity, &TubeSource)>,
) {
    for event in events.read() {
        let (AssetEvent::LoadedWithDependencies { id } | AssetEvent::Modified { id }) = event
        else {
            continue;
        };
        let Some(asset) = assets.get(*id) else {
            continue;
        };
        for (entity, source) in &sources {
            if source.0.id() == *id {
                let mut e = commands.entity(entity);
                e.insert((asset.tube.clone(), asset.loads.clone()));
                if let Some(start) = &asset.start {
                    e.insert(start.clone());
                }
            }
        }
    }
}
