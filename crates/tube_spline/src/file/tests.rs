//! Files against the API they stand for, and every error with its position.

use super::*;
use crate::scenario::{Release, ReleaseBc};
use crate::{Field, TubeModel};

fn asset(name: &str) -> (String, String) {
    let path = format!("{}/../../assets/{name}", env!("CARGO_MANIFEST_DIR"));
    (std::fs::read_to_string(&path).expect("asset"), path)
}

#[test]
fn the_release_file_is_the_release_scenario() {
    let (text, path) = asset("paper_release.tube.ron");
    let file = TubeFile::parse(&text, &path).unwrap();
    let mut built = build(&file, &text, &path).unwrap();
    let r = Release::new(32, ReleaseBc::Pinned);
    let (cfg, mut core) = (r.config(), r.build().unwrap());
    assert_eq!(built.model.config(), &cfg);
    for _ in 0..200 {
        built.model.step().unwrap();
        core.step().unwrap();
    }
    for j in 0..=32 {
        for field in [Field::Position, Field::Rotation] {
            assert_eq!(
                built.model.node_dofs(field, j).unwrap(),
                core.node_dofs(field, j).unwrap()
            );
        }
    }
}

#[test]
fn every_asset_parses_builds_and_runs_finite() {
    let dir = format!("{}/../../assets", env!("CARGO_MANIFEST_DIR"));
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if !path.to_string_lossy().ends_with(".tube.ron") {
            continue;
        }
        let file = TubeFile::read(&path).unwrap_or_else(|e| panic!("{e}"));
        let text = std::fs::read_to_string(&path).unwrap();
        let mut built =
            build(&file, &text, &path.display().to_string()).unwrap_or_else(|e| panic!("{e}"));
        for _ in 0..100 {
            built.model.step().unwrap();
        }
        let l = built.model.config().params.length;
        assert!(
            built
                .model
                .position_at(l)
                .unwrap()
                .iter()
                .all(|x| x.is_finite())
        );
        seen += 1;
    }
    assert!(seen >= 3, "{seen} assets");
}

const GOOD: &str = "(
    model: Paper((length: 2.0, inner_radius: 0.1, outer_radius: 0.2,
                  stiffness: 1.0, twist_stiffness: 1.0, density: 1.0, damping: 0.0)),
    elements: 4,
    rest: Straight(origin: (0.0, 0.0, 0.0), tangent: (0.0, 0.0, 1.0)),
    supports: [(node: 0)],
    integrator: (dt: 0.01),
    output: (steps: 10),
)";

fn error_of(text: &str) -> FileError {
    match TubeFile::parse(text, "t.ron") {
        Err(e) => e,
        Ok(f) => match build(&f, text, "t.ron") {
            Err(e) => e,
            Ok(_) => panic!("accepted:\n{text}"),
        },
    }
}

#[test]
fn a_good_file_builds() {
    let f = TubeFile::parse(GOOD, "t.ron").unwrap();
    let b = build(&f, GOOD, "t.ron").unwrap();
    assert_eq!(b.model.config().elements, 4);
    assert_eq!(b.model.config().rest.tangent(0.0), nalgebra::Vector3::z());
}

#[test]
fn syntax_errors_name_line_and_column() {
    let text = GOOD.replace("elements: 4,", "elements: 4,,");
    let FileError::Syntax {
        line, column, path, ..
    } = error_of(&text)
    else {
        panic!("not a syntax error")
    };
    assert_eq!((path.as_str(), line), ("t.ron", 4));
    assert!(column >= 17, "column {column}");
    // An unknown field is a schema error at its place.
    let text = GOOD.replace("elements: 4,", "elements: 4,\n    colour: 3,");
    let FileError::Syntax { line, message, .. } = error_of(&text) else {
        panic!("not a schema error")
    };
    assert_eq!(line, 5, "{message}");
    assert!(message.contains("colour"), "{message}");
}

#[test]
fn invalid_values_name_the_field_its_line_and_the_range() {
    for (from, to, field, line, needle) in [
        ("length: 2.0", "length: -2.0", "length", 2, "> 0"),
        (
            "inner_radius: 0.1",
            "inner_radius: 0.3",
            "inner_radius",
            2,
            "outer",
        ),
        ("elements: 4", "elements: 0", "elements", 4, "1..="),
        ("elements: 4", "elements: 100000000", "elements", 4, "1..="),
        ("steps: 10", "steps: 100000000000", "steps", 8, "cap"),
        ("(node: 0)", "(node: 9)", "node", 6, "0..=4"),
        ("dt: 0.01", "dt: 0.0", "dt", 7, "> 0"),
        (
            "tangent: (0.0, 0.0, 1.0)",
            "tangent: (0.0, 0.0, 0.0)",
            "tangent",
            5,
            "non-zero",
        ),
        (
            "output: (steps: 10)",
            "output: (steps: 10, csv: [\"tip_q\"])",
            "csv",
            8,
            "unknown",
        ),
        (
            "supports: [(node: 0)],",
            "supports: [(node: 0)],\n    loads: (forces: [(s: 5.0, value: (1.0, 0.0, 0.0))]),",
            "s",
            7,
            "out of range",
        ),
    ] {
        let text = GOOD.replace(from, to);
        assert_ne!(text, GOOD, "{from}");
        match error_of(&text) {
            FileError::Invalid {
                field: f,
                line: l,
                message,
                ..
            } => {
                assert_eq!((f.as_str(), l), (field, line), "{to}: {message}");
                assert!(message.contains(needle), "{to}: {message}");
            }
            e => panic!("{to}: {e}"),
        }
    }
}

#[test]
fn a_huge_file_is_refused_before_parsing() {
    let text = format!("{GOOD}{}", " ".repeat(MAX_FILE_BYTES));
    assert!(matches!(error_of(&text), FileError::Invalid { .. }));
}

#[test]
fn a_given_state_starts_the_run_as_set_state_does() {
    // X(s) = (0, c s², 0), Θ = 0, V = 0 on the 4-element tube of GOOD (L = 2, along z).
    let c = 0.01;
    let nodes: Vec<String> = (0..=4)
        .map(|j| {
            let s = 0.5 * j as f64;
            format!(
                "((0.0, {:?}, 0.0), (0.0, {:?}, 0.0), (0.0, {:?}, 0.0))",
                c * s * s,
                2.0 * c * s,
                2.0 * c
            )
        })
        .collect();
    let zeros = ["((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))"; 5].join(", ");
    let text = GOOD.replace(
        "    integrator:",
        &format!(
            "    initial: Given((position: [{}], rotation: [{zeros}])),\n    integrator:",
            nodes.join(", ")
        ),
    );
    let file = TubeFile::parse(&text, "g.ron").unwrap();
    let mut built = build(&file, &text, "g.ron").unwrap();
    let mut api = crate::PaperTube::new(built.model.config().clone()).unwrap();
    let mut x = crate::DofVector::zeros(4);
    for j in 0..=4 {
        let s = 0.5 * j as f64;
        x.position[3 * j] = [0.0, c * s * s, 0.0];
        x.position[3 * j + 1] = [0.0, 2.0 * c * s * 0.5, 0.0];
        x.position[3 * j + 2] = [0.0, 2.0 * c * 0.25, 0.0];
    }
    api.set_state(&x, &crate::DofVector::zeros(4)).unwrap();
    let tip = |m: &dyn TubeModel| m.field_at(Field::Position, 2.0).unwrap().value;
    assert!((tip(built.model.as_ref()).y - 4.0 * c).abs() < 1e-15);
    for _ in 0..50 {
        built.model.step().unwrap();
        api.step().unwrap();
    }
    assert_eq!(tip(built.model.as_ref()), tip(&api));
    // One node short: refused at the field.
    let short = text.replacen(
        "((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), ",
        "",
        1,
    );
    match error_of(&short) {
        FileError::Invalid { field, message, .. } => {
            assert_eq!(field, "rotation", "{message}");
            assert!(message.contains("4 nodes given"), "{message}");
        }
        e => panic!("{e}"),
    }
}

#[test]
fn a_kirchhoff_rod_file_runs_the_shear_rigid_rod() {
    // The soft rod's file with `KirchhoffRod`: the core rod with
    // `BeamTheory::EulerBernoulli`, step for step.
    shear_rigid_file_runs_the_core_rod("KirchhoffRod", crate::RodOptions::default());
}

#[test]
fn a_cable_file_runs_the_real_time_rod() {
    // `Cable`: the same rod with `RodOptions::real_time`.
    shear_rigid_file_runs_the_core_rod("Cable", crate::RodOptions::real_time());
}

/// The soft rod's file with model `model` against the core shear-rigid
/// rod with `options`, step for step.
fn shear_rigid_file_runs_the_core_rod(model: &str, options: crate::RodOptions) {
    let (text, path) = asset("soft_rod.tube.ron");
    let text = text.replace("model: Rod((", &format!("model: {model}(("));
    let file = TubeFile::parse(&text, &path).unwrap();
    let mut built = build(&file, &text, &path).unwrap();
    let mut beam = crate::testing::peer_cantilever(8, crate::RestShape::along_x());
    beam.theory = crate::beam::BeamTheory::EulerBernoulli;
    beam.material.mass_damping = 0.5;
    beam.newmark = crate::Newmark::average_acceleration(0.0166666667);
    let mut core = crate::RodTube::with_options(beam, options).unwrap();
    core.set_gravity(nalgebra::Vector3::new(0.0, -9.81, 0.0))
        .unwrap();
    core.recompute_acceleration().unwrap();
    for _ in 0..30 {
        built.model.step().unwrap();
        core.step().unwrap();
    }
    for j in 0..=8 {
        assert_eq!(
            built.model.node_dofs(Field::Position, j).unwrap(),
            core.node_dofs(Field::Position, j).unwrap()
        );
    }
}
