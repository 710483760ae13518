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
    assert_eq!(built.model.spec(), &crate::TubeSpec::from(cfg));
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
        let l = built.model.spec().length();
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
    assert_eq!(b.model.spec().elements, 4);
    assert_eq!(b.model.spec().rest.tangent(0.0), nalgebra::Vector3::z());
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
    let mut api = crate::PaperTube::new(built.model.spec().paper_config().unwrap()).unwrap();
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

/// A Timoshenko cable, one key a line (line numbers in the comments).
const BEAM: &str = "(
    model: Timoshenko((
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        youngs_modulus: 1e6,
        poisson: 0.5,
        density: 1000.0,
        mass_damping: 1.0,
    )),
    elements: 10,
    rest: Straight(
        origin: (0.0, 0.0, 0.0),
        tangent: (1.0, 0.0, 0.0),
    ),
    supports: [(node: 0)],
    loads: (gravity: Some((0.0, -0.00981, 0.0))),
    integrator: (dt: 0.001),
    output: (steps: 10),
)";
// Lines of BEAM: 3 length, 4 inner_radius, 5 outer_radius, 6
// youngs_modulus, 7 poisson, 8 density, 9 mass_damping, 11 elements, 12
// rest, 13 origin, 14 tangent, 16 supports, 17 loads, 18 integrator.

/// `text`'s error is an invalid value of `field` at exactly `line:column`,
/// and the text there starts with `there` (the key the user wrote, or the
/// list element).
fn assert_at(text: &str, field: &str, line: usize, column: usize, there: &str) -> String {
    match error_of(text) {
        FileError::Invalid {
            field: f,
            line: l,
            column: c,
            message,
            ..
        } => {
            assert_eq!(
                (f.as_str(), l, c),
                (field, line, column),
                "{message}\n{text}"
            );
            let at: String = text
                .trim_start_matches('\u{feff}')
                .lines()
                .nth(l - 1)
                .unwrap()
                .chars()
                .skip(c - 1)
                .collect();
            assert!(at.starts_with(there), "{l}:{c} is {at:?}\n{text}");
            message
        }
        e => panic!("{e}\n{text}"),
    }
}

/// `base` with each `(from, to)` replaced (each must be there).
fn with(base: &str, edits: &[(&str, &str)]) -> String {
    let mut t = base.to_string();
    for (from, to) in edits {
        assert!(t.contains(from), "{from}");
        t = t.replacen(from, to, 1);
    }
    t
}

#[test]
fn the_beam_base_builds() {
    let f = TubeFile::parse(BEAM, "b.ron").unwrap();
    build(&f, BEAM, "b.ron").unwrap();
}

#[test]
fn parameters_that_overflow_inside_the_core_are_blamed_on_their_key() {
    // The audit's 0:0 cases and their neighbours: each at the user's key,
    // named as the file names it (not `damping`, `stiffness`, `rest.torsion`).
    let rod = ("Timoshenko((", "Rod((");
    for (edits, field, line, column) in [
        (
            vec![("mass_damping: 1.0", "mass_damping: 1e307")],
            "mass_damping",
            9,
            9,
        ),
        (
            vec![rod, ("mass_damping: 1.0", "mass_damping: 1e307")],
            "mass_damping",
            9,
            9,
        ),
        (
            vec![
                ("outer_radius: 0.01", "outer_radius: 1.0"),
                ("youngs_modulus: 1e6", "youngs_modulus: 1e308"),
            ],
            "youngs_modulus",
            6,
            9,
        ),
        (
            vec![("outer_radius: 0.01", "outer_radius: 1e-100")],
            "outer_radius",
            5,
            9,
        ),
        (
            vec![("outer_radius: 0.01", "outer_radius: 1e100")],
            "outer_radius",
            5,
            9,
        ),
        (
            vec![rod, ("density: 1000.0", "density: 1e-300")],
            "density",
            8,
            9,
        ),
        (vec![rod, ("length: 1.0", "length: 1e-300")], "length", 3, 9),
        (vec![("dt: 0.001", "dt: 1e200")], "dt", 18, 18),
        (vec![rod, ("dt: 0.001", "dt: 1e200")], "dt", 18, 18),
        (vec![("dt: 0.001", "dt: 1e-120")], "dt", 18, 18),
        // Diagnosed at a few elements (supports at the same places).
        (
            vec![
                ("elements: 10", "elements: 1000"),
                ("[(node: 0)]", "[(node: 0), (node: 1000, holds: Position)]"),
                ("outer_radius: 0.01", "outer_radius: 1e-100"),
            ],
            "outer_radius",
            5,
            9,
        ),
    ] {
        let text = with(BEAM, &edits);
        let there = field;
        assert_at(&text, field, line, column, there);
    }
}

#[test]
fn the_papers_parameters_are_blamed_on_their_key() {
    let (paper, _) = asset("paper_release.tube.ron");
    for (from, to, field, line, column) in [
        ("stiffness: 1.2,", "stiffness: 1e308,", "stiffness", 9, 9),
        ("density: 0.8,", "density: 1e-308,", "density", 11, 9),
        ("dt: 0.005", "dt: 1e200", "dt", 22, 18),
    ] {
        assert_at(&with(&paper, &[(from, to)]), field, line, column, field);
    }
    // GOOD's line 3: a twist stiffness whose static solve overflows.
    assert_at(
        &with(
            GOOD,
            &[
                ("twist_stiffness: 1.0", "twist_stiffness: 1e308"),
                (
                    "    integrator:",
                    "    initial: Static(()),\n    integrator:",
                ),
            ],
        ),
        "twist_stiffness",
        3,
        35,
        "twist_stiffness",
    );
}

#[test]
fn rest_shapes_are_blamed_on_their_key() {
    let curve = |tail: &str| {
        with(
            BEAM,
            &[(
                "    rest: Straight(\n        origin: (0.0, 0.0, 0.0),\n        tangent: (1.0, 0.0, 0.0),\n    ),",
                &format!(
                    "    rest: {}\n        origin: (0.0, 0.0, 0.0),\n        tangent: (1.0, 0.0, 0.0),\n        {tail}),",
                    if tail.contains("pitch") {
                        "Helix("
                    } else {
                        "Arc("
                    }
                ),
            )],
        )
    };
    // r² + c² underflows: κ and τ not finite (the core said `rest.torsion` at 0:0).
    assert_at(
        &curve("radius: 1e-170, pitch: 0.0"),
        "radius",
        15,
        9,
        "radius",
    );
    // 1/r overflows.
    assert_at(&curve("radius: 1e-320"), "radius", 15, 9, "radius");
    assert_at(
        &with(
            BEAM,
            &[("origin: (0.0, 0.0, 0.0)", "origin: (NaN, 0.0, 0.0)")],
        ),
        "origin",
        13,
        9,
        "origin",
    );
    // |t| overflows: the tangent's fault, not the origin's.
    assert_at(
        &with(
            BEAM,
            &[("tangent: (1.0, 0.0, 0.0)", "tangent: (1e308, 1e308, inf)")],
        ),
        "tangent",
        14,
        9,
        "tangent",
    );
    // ... and a huge but finite tangent is just a direction.
    let text = with(
        BEAM,
        &[("tangent: (1.0, 0.0, 0.0)", "tangent: (1e308, 1e308, 0.0)")],
    );
    let built = build(&TubeFile::parse(&text, "t").unwrap(), &text, "t").unwrap();
    let t = built.model.spec().rest.tangent(0.0);
    let h = std::f64::consts::FRAC_1_SQRT_2;
    assert!(
        (t - nalgebra::Vector3::new(h, h, 0.0)).norm() < 1e-15,
        "{t}"
    );
    // A point of a fitted curve.
    let points = with(
        BEAM,
        &[(
            "    rest: Straight(\n        origin: (0.0, 0.0, 0.0),\n        tangent: (1.0, 0.0, 0.0),\n    ),",
            "    rest: Points(points: [\n        (0.0, 0.0, 0.0),\n        (0.5, NaN, 0.0),\n        (1.0, 0.0, 0.0)]),",
        )],
    );
    assert_at(&points, "points", 14, 9, "(0.5");
}

#[test]
fn a_static_solve_without_support_is_blamed_on_initial() {
    let text = with(
        BEAM,
        &[
            ("Timoshenko((", "Rod(("),
            ("    supports: [(node: 0)],", "    initial: Static(()),"),
        ],
    );
    let m = assert_at(&text, "initial", 16, 5, "initial");
    assert!(m.contains("support"), "{m}");
}

#[test]
fn loads_are_blamed_on_their_own_entry() {
    // Gravity whose weight overflows (the core said `force_density`).
    let text = with(
        BEAM,
        &[
            ("outer_radius: 0.01", "outer_radius: 1.0"),
            ("(0.0, -0.00981, 0.0)", "(0.0, -1e308, 0.0)"),
        ],
    );
    assert_at(&text, "gravity", 17, 13, "gravity");
    // A static force that drives the rod's state to inf: its value.
    let text = with(
        BEAM,
        &[
            ("Timoshenko((", "Rod(("),
            (
                "    supports: [(node: 0)],",
                "    supports: [(node: 0)],\n    initial: Static((forces: [\n        (s: 0.5, value: (0.0, 0.0, 1.0)),\n        (s: 1.0, value: (0.0, 1e200, 0.0)),\n    ])),",
            ),
        ],
    );
    assert_at(&text, "value", 19, 18, "value");
    // The run's second load, not the initial state's first `s`, nor line 18.
    let (paper, _) = asset("paper_release.tube.ron");
    let run_loads = |second: &str| {
        with(
            &paper,
            &[(
                "    loads: (),",
                &format!(
                    "    loads: (\n        forces: [\n            (s: 1.0, value: (0.0, 1.0, 0.0)),\n            {second},\n        ],\n    ),"
                ),
            )],
        )
    };
    let m = assert_at(
        &run_loads("(s: 13.0, value: (0.0, 1.0, 0.0))"),
        "s",
        24,
        14,
        "s: 13.0",
    );
    assert!(m.contains("out of range"), "{m}");
    assert_at(
        &run_loads("(s: 2.0, value: (0.0, NaN, 0.0))"),
        "value",
        24,
        22,
        "value",
    );
    // A torque of the initial state.
    assert_at(
        &with(
            &paper,
            &[("value: (0.0, 0.0, 0.05)", "value: (0.0, 0.0, inf)")],
        ),
        "value",
        19,
        29,
        "value",
    );
}

#[test]
fn a_given_state_is_blamed_on_its_node() {
    let row = "            ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),\n";
    let rows = row.repeat(5);
    let given = |position: &str, velocity: &str| {
        with(
            GOOD,
            &[(
                "    integrator:",
                &format!(
                    "    initial: Given((\n        position: [\n{position}        ],\n        rotation: [\n{rows}        ],\n        velocity: Some([\n{velocity}        ]),\n    )),\n    integrator:"
                ),
            )],
        )
    };
    // Lines: 7 initial, 8 position, 9-13 its nodes, 16-20 rotation's, 23-27 velocity's.
    let bad = row.replace("(0.0, 0.0, 0.0)),", "(0.0, NaN, 0.0)),");
    let position = format!("{}{bad}{}", row.repeat(2), row.repeat(2));
    let m = assert_at(&given(&position, &rows), "position", 11, 13, "((0.0");
    assert!(m.contains("node 2"), "{m}");
    let velocity = format!(
        "{}{}",
        row.repeat(4),
        row.replace("(0.0, 0.0, 0.0),", "(inf, 0.0, 0.0),")
    );
    assert_at(&given(&rows, &velocity), "velocity", 27, 13, "((inf");
    assert!(TubeFile::parse(&given(&rows, &rows), "g").is_ok());
    build(
        &TubeFile::parse(&given(&rows, &rows), "g").unwrap(),
        &given(&rows, &rows),
        "g",
    )
    .unwrap();
}

#[test]
fn keys_in_comments_and_strings_do_not_move_the_error() {
    // A line comment and a block comment naming the key before it.
    let text = with(
        GOOD,
        &[(
            "    integrator: (dt: 0.01),",
            "    // dt: 1.0 was too long\n    /* integrator: (dt: 2.0), */ integrator: (dt: 0.0),",
        )],
    );
    assert_at(&text, "dt", 8, 47, "dt");
    let text = with(
        GOOD,
        &[
            ("elements: 4", "elements: 0"),
            (
                "outer_radius: 0.2,",
                "outer_radius: 0.2, /* elements: 4, */",
            ),
        ],
    );
    assert_at(&text, "elements", 4, 5, "elements");
    // A string holding a key, and the bad entry of a list.
    let text = with(
        GOOD,
        &[(
            "output: (steps: 10)",
            "output: (steps: 10, csv: [\"time\", \"every: 2\"])",
        )],
    );
    assert_at(&text, "csv", 8, 39, "\"every");
    // A support by its place in the list.
    let text = with(GOOD, &[("[(node: 0)]", "[(node: 0), (node: 9)]")]);
    assert_at(&text, "node", 6, 28, "node: 9");
}

#[test]
fn a_byte_order_mark_is_skipped() {
    let text = format!("\u{feff}{GOOD}");
    let f = TubeFile::parse(&text, "bom.ron").unwrap();
    build(&f, &text, "bom.ron").unwrap();
    // Positions as an editor shows them (the mark is no column).
    let text = format!(
        "\u{feff}(elements: 0,{}",
        with(&GOOD[1..], &[("    elements: 4,\n", "")])
    );
    assert_at(&text, "elements", 1, 2, "elements");
}

/// A fresh directory for one test's files.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("tube-file-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn reading_refuses_what_is_not_a_regular_file_without_blocking() {
    for path in ["/dev/zero", "/dev/null", "/"] {
        match TubeFile::read_source(std::path::Path::new(path)) {
            Err(FileError::Io { message, .. }) => {
                assert!(message.contains("not a regular file"), "{path}: {message}")
            }
            r => panic!("{path}: {r:?}"),
        }
    }
    // A FIFO with no writer: opening it would block forever.
    let dir = scratch("fifo");
    let fifo = dir.join("f.tube.ron");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if made.is_ok_and(|s| s.success()) {
        assert!(matches!(
            TubeFile::read(&fifo),
            Err(FileError::Io { message, .. }) if message.contains("not a regular file")
        ));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn reading_caps_checks_utf8_and_keeps_the_text() {
    let dir = scratch("read");
    let big = dir.join("big.tube.ron");
    std::fs::write(&big, vec![b' '; MAX_FILE_BYTES + 1]).unwrap();
    assert!(matches!(
        TubeFile::read(&big),
        Err(FileError::Io { message, .. }) if message.contains("at most")
    ));
    let bad = dir.join("bad.tube.ron");
    std::fs::write(&bad, b"(\n  elements: 4,\n  x\xffy\n)").unwrap();
    assert_eq!(
        TubeFile::read(&bad),
        Err(FileError::Syntax {
            path: bad.display().to_string(),
            line: 3,
            column: 4,
            message: "not UTF-8 text".into()
        })
    );
    let good = dir.join("good.tube.ron");
    std::fs::write(&good, format!("\u{feff}{GOOD}")).unwrap();
    let src = TubeFile::read_source(&good).unwrap();
    assert_eq!(src.text, format!("\u{feff}{GOOD}"));
    assert_eq!(src.name, good.display().to_string());
    TubeFile::read(&good).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_field_name_the_core_gives_has_a_place_in_the_file() {
    // The names the core's errors give (`field: "x"`, `check_finite("x"`,
    // `check_positive("x"`), read from its source: each must be a row of
    // build.rs's tables (or be listed as no file key's), so a name the core
    // adds is placed at the user's key, not at the model's.
    use super::build::{BEAM_KEYS, KEYS, LOAD_KEYS, NOT_FROM_A_FILE, PAPER_KEYS};
    let placed = |name: &str| {
        KEYS.iter()
            .chain(PAPER_KEYS)
            .chain(BEAM_KEYS)
            .any(|(f, _)| *f == name)
            || LOAD_KEYS.iter().any(|(f, _)| *f == name)
            || NOT_FROM_A_FILE.contains(&name)
    };
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut dirs = vec![src.clone()];
    let (mut seen, mut unplaced) = (0, Vec::new());
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                if path != src.join("file") {
                    dirs.push(path);
                }
                continue;
            }
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if !name.ends_with(".rs") || name.starts_with("tests") || name == "testing.rs" {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            for pat in ["field: \"", "check_finite(\"", "check_positive(\""] {
                for (i, _) in text.match_indices(pat) {
                    let rest = &text[i + pat.len()..];
                    let field = &rest[..rest.find('"').unwrap()];
                    seen += 1;
                    if !placed(field) {
                        unplaced.push(format!("`{field}` ({})", path.display()));
                    }
                }
            }
        }
    }
    assert!(
        unplaced.is_empty(),
        "core field names with no place in a tube file: add a row to a table \
         of file/build.rs (or to NOT_FROM_A_FILE): {unplaced:#?}"
    );
    assert!(seen > 50, "{seen} names");
}

#[test]
fn a_key_left_to_its_default_is_blamed_at_its_section() {
    // beta1 0.7 against the default beta2 0.5: `beta2` is not in the file,
    // its section `integrator` is (GOOD's line 7, column 5).
    let text = with(GOOD, &[("(dt: 0.01)", "(dt: 0.01, beta1: 0.7)")]);
    let m = assert_at(&text, "beta2", 7, 5, "integrator");
    assert!(m.contains("its default"), "{m}");
}

#[test]
fn extreme_values_are_blamed_on_a_key_the_file_has() {
    // Every number of every asset and of BEAM (as each model, and with a
    // static initial state) set in turn to an extreme: whenever the file
    // is refused, it is at a key the file has, named as it is written (or
    // at the list element), never at `model` or the file.
    let dir = format!("{}/../../assets", env!("CARGO_MANIFEST_DIR"));
    let mut bases: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".tube.ron"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    for model in ["Timoshenko((", "Rod((", "Cable((", "EulerBernoulli(("] {
        let beam = BEAM
            .replace("Timoshenko((", model)
            .replace("elements: 10", "elements: 3");
        bases.push(with(
            &beam,
            &[(
                "    supports: [(node: 0)],",
                "    supports: [(node: 0)],\n    initial: Static((forces: [(s: 1.0, value: (0.0, 1.0, 0.0))])),",
            )],
        ));
        bases.push(beam);
    }
    bases.push(GOOD.to_string());
    let (mut refused, mut tried) = (0, 0);
    for base in &bases {
        let b = base.as_bytes();
        let mut i = 0;
        while i < b.len() {
            let starts = b[i].is_ascii_digit()
                && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b"_.".contains(&b[i - 1])));
            if !starts {
                i += 1;
                continue;
            }
            let s = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b".-".contains(&b[i])) {
                i += 1;
            }
            let line_start = base[..s].rfind('\n').map_or(0, |k| k + 1);
            if base[line_start..s].contains("//") {
                continue;
            }
            for val in [
                "1e308", "1e-308", "1e200", "1e-200", "1e100", "1e-100", "NaN", "inf", "0.0",
                "-1.0",
            ] {
                let text = format!("{}{val}{}", &base[..s], &base[i..]);
                let Ok(f) = TubeFile::parse(&text, "t") else {
                    continue;
                };
                tried += 1;
                let Err(FileError::Invalid {
                    field,
                    line,
                    column,
                    message,
                    ..
                }) = build(&f, &text, "t")
                else {
                    continue;
                };
                refused += 1;
                let at: String = text
                    .lines()
                    .nth(line - 1)
                    .unwrap()
                    .chars()
                    .skip(column - 1)
                    .collect();
                let was = &base[s..i];
                assert!(
                    field != "model"
                        && field != "file"
                        && (at.starts_with(&field) || at.starts_with('(')),
                    "{was} -> {val}: `{field}` at {line}:{column} ({at:.20}): {message}"
                );
            }
        }
    }
    assert!(
        tried > 500 && refused > 100,
        "{tried} tried, {refused} refused"
    );
}

#[test]
fn a_rods_work_is_capped_by_its_cost_not_the_paper_models() {
    // The outside audit's file: a rod of 65536 elements for 30517 steps was
    // inside the old cap (2e9 element-steps) and about 78 hours of work.
    let (text, path) = asset("soft_rod.tube.ron");
    for (from, to, field) in [
        ("elements: 8,", "elements: 65536,", "elements"),
        ("steps: 1200,", "steps: 1000000,", "steps"),
    ] {
        let bad = text.replace(from, to);
        assert_ne!(bad, text);
        match TubeFile::parse(&bad, &path) {
            Err(FileError::Invalid { field: f, .. }) => assert_eq!(f, field, "{to}"),
            other => panic!("{to}: {other:?}"),
        }
    }
    // The same counts stay allowed for the paper model's cheap steps.
    let file = TubeFile::parse(&text, &path).unwrap();
    assert_eq!(file.work_weight(), 700);
}

#[test]
fn every_asset_round_trips_through_its_spec_bit_for_bit() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets");
    let mut seen = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if !path.to_string_lossy().ends_with(".tube.ron") {
            continue;
        }
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let (text, p) = asset(&name);
        let file = TubeFile::parse(&text, &p).unwrap();
        let built = build(&file, &text, &p).unwrap();
        let spec = built.model.spec().clone();
        let written = ron::to_string(&spec).unwrap();
        let back: crate::TubeSpec = ron::from_str(&written).unwrap();
        assert_eq!(back, spec, "{name}: {written}");
        // The file's own spec builds the same model.
        assert_eq!(
            file.spec().unwrap().build().unwrap().spec(),
            &spec,
            "{name}"
        );
        // Both models step the same bits.
        let (mut a, mut b) = (spec.build().unwrap(), back.build().unwrap());
        for _ in 0..20 {
            a.step().unwrap();
            b.step().unwrap();
        }
        for j in 0..=spec.elements {
            for field in [crate::Field::Position, crate::Field::Rotation] {
                let (x, y) = (
                    a.node_dofs(field, j).unwrap(),
                    b.node_dofs(field, j).unwrap(),
                );
                assert_eq!(
                    x.value.map(f64::to_bits),
                    y.value.map(f64::to_bits),
                    "{name}"
                );
            }
        }
        seen += 1;
    }
    assert!(seen >= 4, "{seen} assets");
}

#[test]
fn a_file_starts_a_rope_slack_between_posts_and_settles_it() {
    // 3 m of climbing rope, pinned at both ends 2 m apart, started through
    // a slack arc (fitted to within 1 % of 3 m) and settled under gravity:
    // the heavy elastica's sag, each post taking half the weight.
    let span = 2.0_f64;
    // The arc's half angle θ: sin θ / θ = span / length.
    let (mut lo, mut hi) = (1e-3_f64, 3.0_f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if mid.sin() / mid > span / 3.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let theta = 0.5 * (lo + hi);
    let r = 3.0 / (2.0 * theta);
    let pts: Vec<String> = (0..=32)
        .map(|i| {
            let a = -theta + 2.0 * theta * i as f64 / 32.0;
            format!(
                "({}, {}, 0.0)",
                span / 2.0 + r * a.sin(),
                -(r * a.cos() - r * theta.cos())
            )
        })
        .collect();
    let text = format!(
        "(model: Cable((length: 3.0, inner_radius: 0.0, outer_radius: 0.005, \
         youngs_modulus: 127e6, poisson: 0.3, density: 830.0, mass_damping: 1.0)), \
         elements: 24, supports: [(node: 0, holds: Position), (node: 24, holds: Position)], \
         loads: (gravity: Some((0.0, -9.81, 0.0))), \
         initial: Shape((points: [{}], settle: true)), \
         integrator: (dt: 0.016666666666666666), output: (steps: 600))",
        pts.join(", ")
    );
    let file = TubeFile::parse(&text, "rope.ron").unwrap();
    let mut built = build(&file, &text, "rope.ron").unwrap();
    let m = built.model.as_mut();
    let w = m.spec().mass_per_length() * 9.81;
    let truth = crate::exact::heavy_elastica::HeavyElastica {
        length: 3.0,
        span,
        ei: 127e6 * std::f64::consts::FRAC_PI_4 * 0.005f64.powi(4),
        ea: Some(127e6 * std::f64::consts::PI * 0.005f64.powi(2)),
        load: w,
    }
    .solve(16, 400)
    .unwrap();
    let sag = -m.position_at(1.5).unwrap().y;
    assert!(
        (sag - truth.sag).abs() < 1e-3 * truth.sag,
        "{sag} vs {}",
        truth.sag
    );
    for node in [0, 24] {
        let (f, _) = m.node_load_on_support(node).unwrap();
        assert!((f.y.abs() - 1.5 * w).abs() < 1e-6 * 3.0 * w, "{f}");
    }
    for _ in 0..600 {
        m.step().unwrap();
    }
    assert!(m.max_speeds().0 < 1e-4, "{:?}", m.max_speeds());
    // A pose of the wrong length is refused at its key.
    let short = text.replace("length: 3.0", "length: 2.5");
    let f = TubeFile::parse(&short, "rope.ron").unwrap();
    match build(&f, &short, "rope.ron") {
        Err(FileError::Invalid { field, message, .. }) => {
            assert_eq!(field, "points", "{message}");
            assert!(message.contains("1 %"), "{message}");
        }
        other => panic!("{:?}", other.err()),
    }
}
