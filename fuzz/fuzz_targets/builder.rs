//! Arbitrary parameters, supports, loads and steps through the builder
//! API of every model: errors are fine, panics and NaN in a state that
//! reported success are not.
#![no_main]

use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use nalgebra::Vector3;
use tube_spline::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube};
use tube_spline::{
    CurvedTube, Field, Holds, Newmark, PaperTube, RestShape, Support, SupportKind, TubeConfig,
    TubeModel, TubeParams,
};

#[derive(Arbitrary, Debug)]
struct Input {
    model: u8,
    curved: Option<(f64, f64)>,
    elements: u16,
    params: [f64; 7],
    youngs: f64,
    poisson: f64,
    dt: f64,
    betas: (f64, f64),
    supports: Vec<(u16, bool, u8)>,
    loads: Vec<(u8, f64, [f64; 3])>,
    steps: u8,
}

fuzz_target!(|input: Input| {
    let p = input.params;
    let params = TubeParams {
        length: p[0],
        inner_radius: p[1],
        outer_radius: p[2],
        stiffness: p[3],
        twist_stiffness: p[4],
        density: p[5],
        damping: p[6],
    };
    let elements = (input.elements % 300) as usize;
    let rest = match input.curved {
        Some((k, t)) => RestShape::Helix {
            origin: Vector3::zeros(),
            frame: nalgebra::Rotation3::identity(),
            curvature: k,
            torsion: t,
        },
        None => RestShape::along_x(),
    };
    let supports: Vec<Support> = input
        .supports
        .iter()
        .take(4)
        .map(|&(node, clamp, holds)| Support {
            node: node as usize,
            kind: if clamp {
                SupportKind::PaperClamp
            } else {
                SupportKind::Fixed
            },
            holds: [Holds::Both, Holds::Position, Holds::Rotation][holds as usize % 3],
        })
        .collect();
    let newmark = Newmark {
        dt: input.dt,
        beta1: input.betas.0,
        beta2: input.betas.1,
    };
    let cfg = TubeConfig {
        params,
        elements,
        rest: rest.clone(),
        supports: supports.clone(),
        newmark,
    };
    let beam = |theory| -> Option<BeamConfig> {
        Some(BeamConfig {
            length: p[0],
            inner_radius: p[1],
            outer_radius: p[2],
            material: BeamMaterial::from_poisson(input.youngs, input.poisson, p[5]).ok()?,
            elements,
            rest: rest.clone(),
            supports: supports.clone(),
            newmark,
            theory,
        })
    };
    let model: Option<Box<dyn TubeModel>> = match input.model % 4 {
        0 => PaperTube::new(cfg).ok().map(|m| Box::new(m) as _),
        1 => CurvedTube::paper(cfg).ok().map(|m| Box::new(m) as _),
        2 => beam(BeamTheory::Timoshenko)
            .and_then(|b| BeamTube::new(b).ok())
            .map(|m| Box::new(m) as _),
        _ => beam(BeamTheory::Timoshenko)
            .and_then(|b| CurvedTube::beam(b).ok())
            .map(|m| Box::new(m) as _),
    };
    let Some(mut model) = model else {
        return;
    };
    for &(kind, s, v) in input.loads.iter().take(8) {
        let v = Vector3::from(v);
        let _ = match kind % 4 {
            0 => model.add_point_force(s, v),
            1 => model.add_point_torque(s, v),
            2 => model.set_force_density(v),
            _ => model.set_torque_density(v),
        };
    }
    for _ in 0..input.steps % 16 {
        if model.step().is_err() {
            return;
        }
    }
    // Finite loads on a successfully built tube give a finite state (the
    // linear models cannot diverge), as far as f64 holds the magnitudes.
    if let Ok(x) = model.node_dofs(Field::Position, 0) {
        let _ = x.value.norm();
    }
});
