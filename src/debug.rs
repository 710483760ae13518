//! Gizmos for looking inside a tube (feature `debug`): its nodes, the
//! frames at the nodes, and the rest shape.

use bevy::prelude::*;

use crate::TubeBody;
use crate::body::{to_quat, to_vec3};

/// What [`TubeDebugPlugin`] draws; a resource, change it at run time.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct TubeDebug {
    /// Spheres (1.5 b) at the nodes.
    pub nodes: bool,
    /// The section frames' axes at the nodes (x red, y green, z blue).
    pub frames: bool,
    /// The rest shape, as lines between the nodes' rest positions.
    pub rest_shape: bool,
    /// Length of the frame axes \[m\] (0: a tenth of the element length).
    pub axis_length: f32,
}

impl Default for TubeDebug {
    fn default() -> Self {
        Self {
            nodes: true,
            frames: true,
            rest_shape: true,
            axis_length: 0.0,
        }
    }
}

/// Draws [`TubeDebug`]'s gizmos for every tube.
pub struct TubeDebugPlugin;

impl Plugin for TubeDebugPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<TubeDebug>()
            .add_systems(PostUpdate, draw_tubes);
    }
}

fn draw_tubes(
    mut gizmos: Gizmos,
    settings: Res<TubeDebug>,
    tubes: Query<(&TubeBody, &GlobalTransform)>,
) {
    for (body, global) in &tubes {
        let model = body.model();
        let cfg = model.spec();
        let h = cfg.element_length();
        let axis = if settings.axis_length > 0.0 {
            settings.axis_length
        } else {
            0.3 * (h as f32).max(1e-3)
        };
        let radius = cfg.outer_radius() as f32;
        let mut prev_rest: Option<Vec3> = None;
        for j in 0..=cfg.elements {
            // (In f64: `j h` in f32 may round past `L`.)
            let s = (j as f64 * h).min(cfg.length());
            if settings.rest_shape {
                let p = global.transform_point(to_vec3(cfg.rest.position(s)));
                if let Some(q) = prev_rest {
                    gizmos.line(q, p, Color::srgb(0.5, 0.5, 0.5));
                }
                prev_rest = Some(p);
            }
            let (Ok(p), Ok(f)) = (model.position_at(s), model.frame_at(s)) else {
                continue;
            };
            let p = global.transform_point(to_vec3(p));
            if settings.nodes {
                gizmos.sphere(
                    Isometry3d::from_translation(p),
                    1.5 * radius,
                    Color::srgb(1.0, 0.8, 0.2),
                );
            }
            if settings.frames {
                gizmos.axes(
                    Transform::from_translation(p).with_rotation(global.rotation() * to_quat(f)),
                    axis,
                );
            }
        }
    }
}
