use super::*;
use crate::TubeError;
use crate::{DofVector, Holds, SupportKind};
use nalgebra::Vector3;

fn every_model() -> Vec<TubeSpec> {
    let m = Material::POLYURETHANE.with_damping(0.5, 0.0);
    let e = Elastic::new(1.2, 0.004, m);
    vec![
        TubeSpec::paper_benchmark(8),
        TubeSpec::new(Model::Timoshenko(e), 8),
        TubeSpec::new(Model::EulerBernoulli(e), 8),
        TubeSpec::new(Model::Rod(e), 8),
        TubeSpec::new(Model::KirchhoffRod(e), 8),
        TubeSpec::new(Model::Cable(e), 8),
    ]
}

use crate::testing::fuzz::state_bits;

#[test]
fn every_model_answers_the_spec_it_was_built_from() {
    for spec in every_model() {
        let model = spec.build().unwrap();
        assert_eq!(model.spec(), &spec, "{}", spec.model.name());
        // ... and that spec builds the same model again.
        let again = model.spec().build().unwrap();
        assert_eq!(state_bits(model.as_ref()), state_bits(again.as_ref()));
    }
}

#[test]
fn the_factory_builds_the_model_it_names() {
    use std::any::Any;
    let kinds: Vec<bool> = every_model()
        .iter()
        .map(|s| {
            let m = s.build().unwrap();
            let any: &dyn Any = m.as_ref();
            match s.model {
                Model::Paper(_) => any.is::<PaperTube>(),
                Model::Timoshenko(_) | Model::EulerBernoulli(_) => any.is::<BeamTube>(),
                _ => any.downcast_ref::<RodTube>().is_some_and(|r| {
                    (r.options() == RodOptions::real_time()) == matches!(s.model, Model::Cable(_))
                }),
            }
        })
        .collect();
    assert!(kinds.iter().all(|&k| k), "{kinds:?}");
    // A curved rest shape takes the curved model.
    let arc = RestShape::arc(Vector3::zeros(), crate::geometry::along_x_frame(), 2.0);
    let m = TubeSpec::paper_benchmark(8).with_rest(arc).build().unwrap();
    assert!((m.as_ref() as &dyn std::any::Any).is::<CurvedTube>());
}

#[test]
fn a_spec_written_and_read_back_is_equal_bit_for_bit() {
    let curve = RestShape::fit(
        &[
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.3, 0.1, 0.0),
            Vector3::new(0.6, 0.0, 0.2),
        ],
        Some(Vector3::new(0.0, 0.0, 1.0)),
    )
    .unwrap();
    let odd_frame = crate::geometry::frame_from_tangent(
        Vector3::new(0.3, -0.7, 0.2).normalize(),
        Some(Vector3::new(0.1, 0.2, 0.9)),
    );
    let mut specs = every_model();
    specs.push(TubeSpec::paper_benchmark(4).with_rest(RestShape::helix(
        Vector3::new(0.1, 0.2, 0.3),
        odd_frame,
        0.7,
        0.3,
    )));
    specs.push(TubeSpec::cable(1.0, 0.01, Material::NYLON_12, 6).with_rest(curve));
    specs.push(
        TubeSpec::rod(1.0, 0.01, Material::NITINOL, 6)
            .with_rest(RestShape::straight(Vector3::new(1.0, 2.0, 3.0), odd_frame))
            .with_supports(vec![Support {
                node: 6,
                kind: SupportKind::PaperClamp,
                holds: Holds::Rotation,
            }])
            .with_dt(1.0 / 1000.0),
    );
    for spec in specs {
        let text = ron::to_string(&spec).unwrap();
        let back: TubeSpec = ron::from_str(&text).unwrap();
        assert_eq!(back, spec, "{text}");
        // The rest shape is the same bits, not merely equal.
        for s in [0.0, 0.37, spec.length()] {
            let (p, q) = (spec.rest.position(s), back.rest.position(s));
            assert_eq!(p.map(f64::to_bits), q.map(f64::to_bits));
        }
    }
}

#[test]
fn hand_written_specs_read_with_defaults() {
    let text = "(model: Cable((length: 3.0, inner_radius: 0.0, outer_radius: 0.01, \
                youngs_modulus: 5e6, poisson: 0.49, density: 1100.0)), \
                elements: 24, integrator: (dt: 0.01))";
    let spec: TubeSpec = ron::from_str(text).unwrap();
    assert_eq!(spec.rest, RestShape::along_x());
    assert!(spec.supports.is_empty());
    assert_eq!((spec.integrator.beta1, spec.integrator.beta2), (0.5, 0.5));
    let expected = 1100.0 * std::f64::consts::PI * 1e-4;
    assert!((spec.mass_per_length() - expected).abs() < 1e-15 * expected);
    spec.build().unwrap();
    // An unknown key is refused, not ignored.
    assert!(ron::from_str::<TubeSpec>(&text.replace("elements", "element")).is_err());
    // A bad rest shape is refused at its key.
    let bad = text.replace(
        "integrator",
        "rest: Straight(origin: (0.0, 0.0, 0.0), tangent: (0.0, 0.0, 0.0)), integrator",
    );
    let e = ron::from_str::<TubeSpec>(&bad).unwrap_err().to_string();
    assert!(e.contains("rest.tangent"), "{e}");
}

#[test]
fn bad_specs_are_typed_errors_naming_the_field() {
    let name = |spec: TubeSpec| match spec.build().err().expect("must fail") {
        TubeError::InvalidParameter { field, .. }
        | TubeError::OutOfRange { field, .. }
        | TubeError::NonFinite { field } => field,
        TubeError::InvalidElementCount { .. } => "elements",
        other => panic!("{other:?}"),
    };
    let m = Material::SILICONE_RUBBER;
    assert_eq!(name(TubeSpec::cable(-1.0, 0.01, m, 8)), "length");
    assert_eq!(name(TubeSpec::cable(1.0, f64::NAN, m, 8)), "outer_radius");
    assert_eq!(
        name(TubeSpec::cable(
            1.0,
            0.01,
            Material::new(1e6, 0.6, 1000.0),
            8
        )),
        "poisson"
    );
    assert_eq!(name(TubeSpec::cable(1.0, 0.01, m, 0)), "elements");
    assert_eq!(name(TubeSpec::cable(1.0, 0.01, m, 8).with_dt(0.0)), "dt");
    assert_eq!(
        name(TubeSpec::cable(1.0, 0.01, m, 8).with_inner_radius(0.02)),
        "inner_radius"
    );
}

#[test]
fn materials_replace_without_touching_the_geometry() {
    let spec = TubeSpec::beam(2.0, 0.01, Material::NYLON_12, 4).with_inner_radius(0.004);
    let m = spec.model.with_material(Material::STAINLESS_STEEL);
    assert_eq!(m.geometry(), spec.model.geometry());
    assert_eq!(m.material(), Some(Material::STAINLESS_STEEL));
    assert!(matches!(m, Model::Timoshenko(_)));
    // The paper's coefficients are no material: with one it becomes a cable.
    let p = Model::Paper(TubeParams::paper_benchmark()).with_material(Material::NYLON_12);
    assert!(matches!(p, Model::Cable(_)));
    assert_eq!(
        p.geometry(),
        Model::Paper(TubeParams::paper_benchmark()).geometry()
    );
    let _ = DofVector::zeros(1);
}

#[test]
fn set_clock_refused_changes_nothing_and_accepted_sets_only_the_clock() {
    for spec in every_model() {
        let mut m = spec.build().unwrap();
        m.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
        for _ in 0..3 {
            m.step().unwrap();
        }
        let before = state_bits(m.as_ref());
        assert!(m.set_clock(f64::NAN, 7).is_err(), "{}", spec.model.name());
        assert_eq!(state_bits(m.as_ref()), before, "{}", spec.model.name());
        m.set_clock(2.5, 40).unwrap();
        assert_eq!((m.time(), m.steps()), (2.5, 40));
        // The state itself is untouched: only the clock moved.
        let mut twin = spec.build().unwrap();
        twin.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
        for _ in 0..3 {
            twin.step().unwrap();
        }
        twin.set_clock(2.5, 40).unwrap();
        assert_eq!(state_bits(m.as_ref()), state_bits(twin.as_ref()));
        m.step().unwrap();
        assert_eq!(m.steps(), 41);
    }
}
