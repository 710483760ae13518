//! Mass damping acts on the tube's own mass, never on the bodies it
//! carries: a 1 kg box at the tip of a damped but (nearly) massless tube
//! swings on undamped, whatever the model.

use nalgebra::Vector3;
use tube_spline::spec::{Elastic, Material, Model, TubeSpec};
use tube_spline::{Field, TubeModel};

const BOX: f64 = 1.0; // kg
const ALPHA: f64 = 0.05; // 1/s

/// A 1 m cantilever of radius 1 cm along +x, `density` kg/m³, carrying
/// the box at its tip; `E` puts the box's first mode near 1 Hz.
fn cantilever(kind: fn(Elastic) -> Model, density: f64, alpha: f64) -> Box<dyn TubeModel> {
    let material = Material::new(1.68e9, 0.3, density).with_damping(alpha, 0.0);
    let spec = TubeSpec::new(kind(Elastic::new(1.0, 0.01, material)), 4).with_dt(4e-3);
    let mut m = spec.build().unwrap();
    m.add_node_inertia(4, BOX, 0.0, 0.0).unwrap();
    // Held statically by a small tip force, then released.
    m.add_point_force(1.0, Vector3::new(0.0, -0.05, 0.0))
        .unwrap();
    m.solve_static().unwrap();
    m.clear_loads();
    m.recompute_acceleration().unwrap();
    m
}

/// The tip's swing amplitude \[m\] over the last 2 s of 8 s.
fn late_amplitude(m: &mut dyn TubeModel) -> f64 {
    let mut amp: f64 = 0.0;
    for k in 0..2_000 {
        m.step().unwrap();
        if k >= 1_500 {
            amp = amp.max(m.node_dofs(Field::Position, 4).unwrap().value.norm());
        }
    }
    amp
}

#[test]
fn a_damped_tube_does_not_damp_the_box_it_carries() {
    type Kind = fn(Elastic) -> Model;
    let kinds: [(&str, Kind); 5] = [
        ("Timoshenko", Model::Timoshenko),
        ("Rod", Model::Rod),
        ("EulerBernoulli", Model::EulerBernoulli),
        ("KirchhoffRod", Model::KirchhoffRod),
        ("Cable", Model::Cable),
    ];
    for (name, kind) in kinds {
        // Nearly massless (0.3 g against the 1 kg box): the material's
        // damping has next to nothing to act on, so the box swings as on
        // an undamped tube. Were `α` applied to the box, 7 s would take
        // e^(-α t / 2) = 0.84 of its swing.
        let light = 1.0;
        let damped = late_amplitude(cantilever(kind, light, ALPHA).as_mut());
        let undamped = late_amplitude(cantilever(kind, light, 0.0).as_mut());
        let ratio = damped / undamped;
        assert!(
            (ratio - 1.0).abs() < 1e-3,
            "{name}: {damped} / {undamped} = {ratio}"
        );
        // A tube as heavy as the box is damped: its share of the mode's
        // kinetic energy (a fifth: 0.24 of its mass moves with the tip)
        // decays at α, e^(-α t share / 2) = 0.97 over 7 s.
        let heavy = BOX / (std::f64::consts::PI * 1e-4);
        let damped = late_amplitude(cantilever(kind, heavy, ALPHA).as_mut());
        let undamped = late_amplitude(cantilever(kind, heavy, 0.0).as_mut());
        assert!(damped / undamped < 0.985, "{name}: {damped} / {undamped}");
    }
}
