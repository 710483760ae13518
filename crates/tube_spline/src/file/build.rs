//! From a parsed [`TubeFile`] to a stepped-ready model: rest shape, model
//! choice (straight shapes take the straight models, curved ones
//! [`CurvedTube`]), loads, initial state. Every physics error becomes a
//! [`FileError::Invalid`] at the offending field.

use super::{
    FileError, GivenSpec, HoldsSpec, InitialSpec, KindSpec, LoadSpec, ModelSpec, NodeSpec,
    RestSpec, TubeFile, V3, invalid,
};
use crate::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube};
use crate::{
    CurvedTube, DofVector, Holds, Newmark, PaperTube, RestShape, RodOptions, RodTube, Support,
    SupportKind, TubeConfig, TubeError, TubeModel, TubeParams,
};
use nalgebra::{Rotation3, Vector3};

/// A model built from a file, initial state and run loads applied.
pub struct BuiltTube {
    /// The factored model, at its initial state with the file's loads.
    pub model: Box<dyn TubeModel>,
    /// The parsed file.
    pub file: TubeFile,
}

fn v(t: V3) -> Vector3<f64> {
    Vector3::new(t.0, t.1, t.2)
}

/// The field a core error is about, as the file names it.
fn field_of(e: &TubeError) -> &'static str {
    match e {
        TubeError::InvalidParameter { field, .. } | TubeError::NonFinite { field } => {
            match *field {
                "shear_modulus" => "poisson",
                "force" | "torque" => "value",
                "rest.frame" | "rest.origin" => "origin",
                "rest.curvature" => "radius",
                "rest.points" => "points",
                "rest.normal" => "normal",
                f => f,
            }
        }
        TubeError::InvalidElementCount { .. } => "elements",
        TubeError::NodeOutOfRange { .. } | TubeError::DuplicateSupport { .. } => "node",
        TubeError::ArcLengthOutOfRange { .. } => "s",
        TubeError::DofNotHeld { .. }
        | TubeError::NodeNotHeld { .. }
        | TubeError::Unconstrained { .. } => "supports",
        TubeError::UnsupportedRestShape { .. } => "rest",
        TubeError::NotPositiveDefinite { .. } | TubeError::IllConditioned { .. } => "model",
        _ => "model",
    }
}

/// The rest frame from a tangent and an optional normal (its x axis).
fn frame(tangent: V3, normal: Option<V3>) -> Result<Rotation3<f64>, (&'static str, String)> {
    let t = v(tangent);
    if !(t.iter().all(|x| x.is_finite()) && t.norm() > 1e-12) {
        return Err(("tangent", "must be finite and non-zero".into()));
    }
    let t = t.normalize();
    if let Some(n) = normal {
        let n = v(n);
        if !n.iter().all(|x| x.is_finite()) {
            return Err(("normal", "must be finite".into()));
        }
        if n.norm() == 0.0 || (n - t * n.dot(&t)).norm() < 1e-9 * n.norm() {
            return Err(("normal", "must not be parallel to the tangent".into()));
        }
    }
    Ok(crate::geometry::frame_from_tangent(t, normal.map(v)))
}

fn rest(spec: &RestSpec) -> Result<RestShape, (&'static str, String)> {
    Ok(match spec {
        RestSpec::Straight {
            origin,
            tangent,
            normal,
        } => RestShape::straight(v(*origin), frame(*tangent, *normal)?),
        RestSpec::Arc {
            origin,
            tangent,
            normal,
            radius,
        } => {
            if !(radius.is_finite() && *radius > 0.0) {
                return Err(("radius", format!("{radius}: must be > 0")));
            }
            RestShape::arc(v(*origin), frame(*tangent, *normal)?, *radius)
        }
        RestSpec::Helix {
            origin,
            tangent,
            normal,
            radius,
            pitch,
        } => {
            if !(radius.is_finite() && *radius > 0.0) {
                return Err(("radius", format!("{radius}: must be > 0")));
            }
            if !pitch.is_finite() {
                return Err(("pitch", "must be finite".into()));
            }
            RestShape::helix(v(*origin), frame(*tangent, *normal)?, *radius, *pitch)
        }
        RestSpec::Points { points, normal } => {
            let pts: Vec<_> = points.iter().map(|p| v(*p)).collect();
            RestShape::fit(&pts, normal.map(v)).map_err(|e| ("points", e.to_string()))?
        }
    })
}

fn apply(model: &mut dyn TubeModel, l: &LoadSpec) -> Result<(), TubeError> {
    model.clear_loads();
    let mut q = Vector3::zeros();
    if let Some(g) = l.gravity {
        crate::error::check_finite("gravity", v(g).as_slice())?;
        q += v(g) * model.config().params.mass_per_length();
    }
    if let Some(d) = l.force_density {
        q += v(d);
    }
    model.set_force_density(q)?;
    model.set_torque_density(l.torque_density.map_or(Vector3::zeros(), v))?;
    for f in &l.forces {
        model.add_point_force(f.s, v(f.value))?;
    }
    for t in &l.torques {
        model.add_point_torque(t.s, v(t.value))?;
    }
    Ok(())
}

/// A given state as scaled DOF rows (value, `h f'`, `h² f''` per node).
fn given_state(g: &GivenSpec, elements: usize, h: f64) -> (DofVector, DofVector) {
    let rows = |nodes: Option<&Vec<NodeSpec>>| -> Vec<[f64; 3]> {
        let mut out = vec![[0.0; 3]; 3 * (elements + 1)];
        if let Some(nodes) = nodes {
            for (j, (a, b, c)) in nodes.iter().enumerate() {
                out[3 * j] = [a.0, a.1, a.2];
                out[3 * j + 1] = [b.0 * h, b.1 * h, b.2 * h];
                out[3 * j + 2] = [c.0 * h * h, c.1 * h * h, c.2 * h * h];
            }
        }
        out
    };
    (
        DofVector {
            position: rows(Some(&g.position)),
            rotation: rows(Some(&g.rotation)),
        },
        DofVector {
            position: rows(g.velocity.as_ref()),
            rotation: rows(g.angular_velocity.as_ref()),
        },
    )
}

/// Build the file's model, initial state and loads (`text`, `path` locate errors).
pub fn build(file: &TubeFile, text: &str, path: &str) -> Result<BuiltTube, FileError> {
    let at = |e: TubeError| invalid(text, path, field_of(&e), e.to_string());
    let shape = rest(&file.rest).map_err(|(f, m)| invalid(text, path, f, m))?;
    let supports: Vec<Support> = file
        .supports
        .iter()
        .map(|s| Support {
            node: s.node,
            kind: match s.kind {
                KindSpec::Fixed => SupportKind::Fixed,
                KindSpec::PaperClamp => SupportKind::PaperClamp,
            },
            holds: match s.holds {
                HoldsSpec::Both => Holds::Both,
                HoldsSpec::Position => Holds::Position,
                HoldsSpec::Rotation => Holds::Rotation,
            },
        })
        .collect();
    let i = file.integrator;
    let newmark = Newmark {
        dt: i.dt,
        beta1: i.beta1,
        beta2: i.beta2,
    };
    let straight = shape.is_straight();
    let fixed_length = shape.fixed_length();
    let mut model: Box<dyn TubeModel> = match file.model {
        ModelSpec::Paper(p) => {
            let params = TubeParams {
                length: fixed_length.unwrap_or(p.length),
                ..p
            };
            let cfg = TubeConfig {
                params,
                elements: file.elements,
                rest: shape,
                supports,
                newmark,
            };
            if straight {
                Box::new(PaperTube::new(cfg).map_err(at)?)
            } else {
                Box::new(CurvedTube::paper(cfg).map_err(at)?)
            }
        }
        ModelSpec::Timoshenko(b)
        | ModelSpec::EulerBernoulli(b)
        | ModelSpec::Rod(b)
        | ModelSpec::KirchhoffRod(b)
        | ModelSpec::Cable(b) => {
            let mut material =
                BeamMaterial::from_poisson(b.youngs_modulus, b.poisson, b.density).map_err(at)?;
            material.mass_damping = b.mass_damping;
            material.stiffness_damping = b.stiffness_damping;
            let beam = BeamConfig {
                length: fixed_length.unwrap_or(b.length),
                inner_radius: b.inner_radius,
                outer_radius: b.outer_radius,
                material,
                elements: file.elements,
                rest: shape,
                supports,
                newmark,
                theory: if matches!(
                    file.model,
                    ModelSpec::EulerBernoulli(_) | ModelSpec::KirchhoffRod(_) | ModelSpec::Cable(_)
                ) {
                    BeamTheory::EulerBernoulli
                } else {
                    BeamTheory::Timoshenko
                },
            };
            if matches!(file.model, ModelSpec::Cable(_)) {
                Box::new(RodTube::with_options(beam, RodOptions::real_time()).map_err(at)?)
            } else if matches!(file.model, ModelSpec::Rod(_) | ModelSpec::KirchhoffRod(_)) {
                Box::new(RodTube::new(beam).map_err(at)?)
            } else if straight {
                Box::new(BeamTube::new(beam).map_err(at)?)
            } else {
                Box::new(CurvedTube::beam(beam).map_err(at)?)
            }
        }
    };
    if let InitialSpec::Static(l) = &file.initial {
        apply(model.as_mut(), l).map_err(at)?;
        model.solve_static().map_err(at)?;
    }
    apply(model.as_mut(), &file.loads).map_err(at)?;
    match &file.initial {
        // set_state makes the acceleration consistent with the run's loads.
        InitialSpec::Given(g) => {
            let (x, v) = given_state(g, file.elements, model.config().element_length());
            model.set_state(&x, &v).map_err(at)?;
        }
        InitialSpec::Static(_) | InitialSpec::Rest => model.recompute_acceleration().map_err(at)?,
    }
    Ok(BuiltTube {
        model,
        file: file.clone(),
    })
}
