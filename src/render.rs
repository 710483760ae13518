//! The tube mesh through Bevy's mesh pipeline (feature `render`).
//!
//! Add [`TubeMesh`] (and a material, e.g. `MeshMaterial3d<StandardMaterial>`)
//! to an entity with a [`Tube`]: [`TubeMeshPlugin`] creates its `Mesh3d`
//! and, every frame in `PostUpdate`, rewrites the vertex buffers in place
//! from the samples interpolated between the last two fixed steps
//! (`Time<Fixed>::overstep_fraction`), so motion is smooth at any frame
//! rate. It skips tubes that are not visible and tubes asleep whose mesh
//! already shows their rest.

use bevy::asset::RenderAssetUsages;
use bevy::camera::visibility::{ViewVisibility, VisibilitySystems};
use bevy::mesh::{Indices, PrimitiveTopology, VertexAttributeValues};
use bevy::prelude::*;
use bevy::transform::TransformSystems;

use crate::geometry::TubeSurface;
use crate::{Tube, TubeFrame, TubeSamples, TubeSleep};

/// Most sides around a tube mesh.
pub const MAX_SEGMENTS: usize = 1024;

/// Render this tube. The axial resolution is the tube's samples
/// ([`Tube::samples`]); `segments` sets the resolution around.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
#[require(Visibility, TubeMeshState)]
pub struct TubeMesh {
    /// Vertices around each ring, `3..=`[`MAX_SEGMENTS`] (outside it the
    /// mesh is not built and a `TubeRejected` is written once).
    pub segments: usize,
}

impl Default for TubeMesh {
    fn default() -> Self {
        Self { segments: 16 }
    }
}

/// The mesh's buffers and scratch, kept between frames (no reallocation).
#[derive(Component, Clone, Debug, Default)]
pub struct TubeMeshState {
    surface: TubeSurface,
    frames: Vec<TubeFrame>,
    drawn_asleep: bool,
    /// `ViewVisibility` as the last frame ended (Bevy resets it early in
    /// `PostUpdate`, so it is read in `PreUpdate`). Visible until known.
    hidden_last_frame: bool,
    /// Mesh rebuilds (buffers written) so far: for tests and profiling.
    pub updates: u64,
    /// A bad `segments` was reported (once, until it changes to a valid one).
    rejected: bool,
}

/// Builds and updates tube meshes.
pub struct TubeMeshPlugin;

impl Plugin for TubeMeshPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(PreUpdate, remember_visibility).add_systems(
            PostUpdate,
            update_tube_meshes
                .after(TransformSystems::Propagate)
                .before(VisibilitySystems::CalculateBounds),
        );
    }
}

fn remember_visibility(mut tubes: Query<(&ViewVisibility, &mut TubeMeshState), With<Mesh3d>>) {
    for (v, mut state) in &mut tubes {
        state.hidden_last_frame = !v.get();
    }
}

#[allow(clippy::type_complexity)]
fn update_tube_meshes(
    mut commands: Commands,
    mut tubes: Query<(
        Entity,
        &Tube,
        &TubeMesh,
        &TubeSamples,
        &TubeSleep,
        &GlobalTransform,
        Option<&Mesh3d>,
        &mut TubeMeshState,
    )>,
    mut meshes: ResMut<Assets<Mesh>>,
    time: Res<Time<Fixed>>,
    mut rejected: MessageWriter<crate::TubeRejected>,
) {
    let alpha = time.overstep_fraction().clamp(0.0, 1.0);
    for (entity, tube, spec, samples, sleep, global, mesh3d, mut state) in &mut tubes {
        // 3 sides make a closed wall; more than MAX_SEGMENTS is no mesh a
        // screen shows, and a hostile value must not allocate.
        if !(3..=MAX_SEGMENTS).contains(&spec.segments) {
            if !state.rejected {
                let error = tube_spline::TubeError::InvalidParameter {
                    field: "segments",
                    value: spec.segments as f64,
                    reason: "must be in 3..=1024",
                };
                tracing::error!(%entity, %error, "bevy_tube: rejected");
                rejected.write(crate::TubeRejected {
                    entity,
                    target: None,
                    error,
                });
                state.rejected = true;
            }
            continue;
        }
        state.rejected = false;
        let rings = samples.current.len();
        // (A transform that cannot place the tube is refused by the plugin:
        // no NaN reaches the mesh.)
        if rings < 2 || !crate::body::placed(global) {
            continue;
        }
        if mesh3d.is_some() && state.hidden_last_frame {
            continue;
        }
        if mesh3d.is_some() && sleep.sleeping && state.drawn_asleep {
            continue;
        }
        let state = &mut *state;
        // Samples are world space; the mesh is drawn with the entity's transform.
        let to_local = global.affine().inverse();
        let local_rot = global.rotation().inverse();
        state.frames.resize(rings, TubeFrame::default());
        for (i, out) in state.frames.iter_mut().enumerate() {
            if let Some(f) = samples.interpolated(i, alpha) {
                *out = TubeFrame {
                    s: f.s,
                    position: to_local.transform_point3(f.position),
                    rotation: local_rot * f.rotation,
                };
            }
        }
        let (a, b) = (
            tube.spec.inner_radius() as f32,
            tube.spec.outer_radius() as f32,
        );
        let segments = spec.segments;
        let relayout = !state.surface.fits(rings, segments, a > 0.0);
        state.surface.build(&state.frames, a, b, segments);
        if state.surface.positions.is_empty() {
            continue;
        }
        state.drawn_asleep = sleep.sleeping;
        state.updates += 1;
        if let Some(mut mesh) = mesh3d.and_then(|m| meshes.get_mut(&m.0)) {
            if relayout {
                *mesh = new_mesh(&state.surface);
            } else {
                write_in_place(&mut mesh, &state.surface);
            }
        } else {
            let handle = meshes.add(new_mesh(&state.surface));
            commands.entity(entity).insert(Mesh3d(handle));
        }
    }
}

fn new_mesh(s: &TubeSurface) -> Mesh {
    Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, s.positions.clone())
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, s.normals.clone())
    .with_inserted_attribute(Mesh::ATTRIBUTE_UV_0, s.uvs.clone())
    .with_inserted_indices(Indices::U32(s.indices.clone()))
}

/// Overwrite positions and normals in the mesh's own buffers.
fn write_in_place(mesh: &mut Mesh, s: &TubeSurface) {
    for (id, src) in [
        (Mesh::ATTRIBUTE_POSITION, &s.positions),
        (Mesh::ATTRIBUTE_NORMAL, &s.normals),
    ] {
        match mesh.try_attribute_mut(id) {
            Ok(VertexAttributeValues::Float32x3(dst)) if dst.len() == src.len() => {
                dst.copy_from_slice(src)
            }
            _ => mesh.insert_attribute(id, src.clone()),
        }
    }
}
