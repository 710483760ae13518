use super::*;
use crate::spec::{Elastic, Material, Model};
use crate::{DofVector, Field, Newmark, NodeDofs, RestShape, TubeError};
use nalgebra::Vector3;

fn elastic() -> Elastic {
    Elastic::new(1.2, 0.004, Material::POLYURETHANE.with_damping(0.5, 0.0))
}

fn arc() -> RestShape {
    RestShape::arc(Vector3::zeros(), crate::geometry::along_x_frame(), 2.0)
}

/// Every model the factory builds, each clamped (`Fixed`) at node 0.
fn every_model() -> Vec<TubeSpec> {
    let e = elastic();
    let skew = Newmark {
        dt: 0.005,
        beta1: 0.6,
        beta2: 0.7,
    };
    vec![
        TubeSpec::paper_benchmark(8),
        TubeSpec::paper_benchmark(8).with_integrator(skew),
        TubeSpec::paper_benchmark(8).with_rest(arc()),
        TubeSpec::new(Model::Timoshenko(e), 8),
        TubeSpec::new(Model::Timoshenko(e), 8).with_integrator(Newmark { dt: 0.01, ..skew }),
        TubeSpec::new(Model::EulerBernoulli(e), 8),
        TubeSpec::new(Model::Timoshenko(e), 8).with_rest(arc()),
        TubeSpec::new(Model::Rod(e), 8).with_dt(0.005),
        TubeSpec::new(Model::KirchhoffRod(e), 8),
        TubeSpec::new(Model::Cable(e), 8),
    ]
}

fn label(spec: &TubeSpec) -> String {
    format!(
        "{} (curved {}, β {} {})",
        spec.model.name(),
        !spec.rest.is_straight(),
        spec.integrator.beta1,
        spec.integrator.beta2
    )
}

/// The loads and prescribed motion of step `k`, set as an app sets them
/// every step.
fn load(m: &mut dyn TubeModel, k: usize) {
    let l = m.spec().length();
    let t = k as f64 * m.spec().integrator.dt;
    m.clear_loads();
    m.set_gravity(Vector3::new(0.0, -9.81, -1.0)).unwrap();
    let f = 0.02 * m.spec().mass_per_length() * l * 9.81;
    m.add_point_force(0.7 * l, Vector3::new(f, 0.3 * f * (3.0 * t).cos(), -f))
        .unwrap();
    let lift = 0.02 * l * (4.0 * t).sin();
    m.prescribe(
        0,
        Field::Position,
        NodeDofs {
            value: Vector3::new(0.0, lift, 0.5 * lift),
            ..NodeDofs::default()
        },
    )
    .unwrap();
}

/// A body at the tip, lumped in two calls (the second replayed on the first).
fn lump(m: &mut dyn TubeModel) {
    let n = m.spec().elements;
    let mass = 0.3 * m.spec().mass_per_length() * m.spec().length();
    let transverse = if matches!(m.spec().model, Model::EulerBernoulli(_)) {
        0.0
    } else {
        mass * 1e-4
    };
    m.add_node_inertia(n, 0.6 * mass, transverse, mass * 2e-5)
        .unwrap();
    m.add_node_inertia(n, 0.4 * mass, 0.5 * transverse, mass * 1e-5)
        .unwrap();
}

/// The bits of everything a model shows.
fn bits(m: &dyn TubeModel) -> Vec<u64> {
    let mut out = Vec::new();
    for field in [Field::Position, Field::Rotation] {
        for j in 0..=m.spec().elements {
            for d in [
                m.node_dofs(field, j).unwrap(),
                m.node_velocity(field, j).unwrap(),
            ] {
                out.extend(
                    d.value
                        .iter()
                        .chain(&d.d1)
                        .chain(&d.d2)
                        .map(|v| v.to_bits()),
                );
            }
        }
    }
    let e = m.energies();
    out.extend(
        [
            e.kinetic_position,
            e.kinetic_rotation,
            e.elastic_position,
            e.elastic_rotation,
            m.total_energy(),
            m.load_work(),
            m.time(),
        ]
        .map(f64::to_bits),
    );
    out.push(m.steps());
    let mut r = DofVector::zeros(m.spec().elements);
    m.residual(&mut r);
    out.extend(r.bits());
    out
}

/// Build, lump, step `before` steps: the model to snapshot.
fn run(spec: &TubeSpec, before: usize) -> Box<dyn TubeModel> {
    let mut m = spec.build().unwrap();
    lump(m.as_mut());
    for k in 0..before {
        load(m.as_mut(), k);
        m.step().unwrap();
    }
    m
}

fn through_ron(s: &TubeSnapshot) -> TubeSnapshot {
    let text = ron::to_string(s).unwrap();
    let back: TubeSnapshot = ron::from_str(&text).unwrap();
    assert_eq!(&back, s);
    back
}

/// Steps both models on with the same loads; the first step whose bits differ.
/// (The restored model has no loads until they are set: compared after.)
fn first_difference(a: &mut dyn TubeModel, b: &mut dyn TubeModel, from: usize) -> Option<usize> {
    for k in from..from + 50 {
        load(a, k);
        load(b, k);
        if bits(a) != bits(b) {
            return Some(k);
        }
        a.step().unwrap();
        b.step().unwrap();
        if bits(a) != bits(b) {
            return Some(k + 1);
        }
    }
    None
}

#[test]
fn every_model_resumes_bit_for_bit_from_a_snapshot_read_back_from_ron() {
    for spec in every_model() {
        let mut original = run(&spec, 30);
        let snap = through_ron(&original.snapshot().unwrap());
        assert_eq!(snap.state.steps, 30);
        // The paper model keeps totals (one call a node), the others every call.
        let paper = matches!(spec.model, Model::Paper(_)) && spec.rest.is_straight();
        assert_eq!(snap.state.bodies.len(), if paper { 1 } else { 2 });
        let mut restored = snap.restore().unwrap();
        assert!(
            original.position_at(spec.length()).unwrap().y.abs() > 1e-6,
            "{}: the tube moved",
            label(&spec)
        );
        assert_eq!(
            first_difference(original.as_mut(), restored.as_mut(), 30),
            None,
            "{}",
            label(&spec)
        );
        // ... and a snapshot of the restored model is the original's.
        assert_eq!(restored.snapshot().unwrap(), original.snapshot().unwrap());
    }
}

#[test]
fn the_comparison_sees_one_ulp_and_a_forgotten_start_load() {
    for spec in [
        TubeSpec::paper_benchmark(8),
        TubeSpec::new(Model::Timoshenko(elastic()), 8),
        TubeSpec::new(Model::Cable(elastic()), 8),
    ] {
        let original = run(&spec, 30);
        let snap = original.snapshot().unwrap();
        // One ulp of one velocity.
        let mut nudged = snap.clone();
        let v = match &mut nudged.state.systems {
            Systems::Paper(p) => &mut p.position.system.v[4 * 3 * 5 + 1],
            Systems::Beam(b) => &mut b.bending.v[2 * 6 * 5],
            Systems::Rod(r) => &mut r.v[3 * 5][1],
            Systems::Curved(s) => &mut s.v[18 * 5 + 1],
        };
        *v = f64::from_bits(v.to_bits() + 1);
        // The load the last step ended with, forgotten.
        let mut unloaded = snap.clone();
        let start = match &mut unloaded.state.systems {
            Systems::Paper(p) => {
                p.position.start_density = [0.0; 4];
                &mut p.position.system.start_load
            }
            Systems::Beam(b) => &mut b.bending.start_load,
            Systems::Rod(r) => {
                r.start_load.iter_mut().for_each(|l| *l = [0.0; 3]);
                &mut r.twist.start_load
            }
            Systems::Curved(s) => &mut s.start_load,
        };
        start.iter_mut().for_each(|l| *l = 0.0);
        for (what, bad) in [("one ulp", nudged), ("start load", unloaded)] {
            let mut a = run(&spec, 30);
            let mut b = bad.restore().unwrap();
            assert!(
                first_difference(a.as_mut(), b.as_mut(), 30).is_some(),
                "{}: {what}",
                label(&spec)
            );
        }
    }
}

#[test]
fn linear_models_whose_loads_were_set_once_resume_bit_for_bit_when_set_again() {
    let e = elastic();
    for spec in [
        TubeSpec::paper_benchmark(8),
        TubeSpec::new(Model::Timoshenko(e), 8),
        TubeSpec::new(Model::EulerBernoulli(e), 8),
        TubeSpec::new(Model::Timoshenko(e), 8).with_rest(arc()),
    ] {
        let once = |m: &mut dyn TubeModel| {
            m.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
            m.add_point_force(0.5 * m.spec().length(), Vector3::new(0.0, 0.0, 0.01))
                .unwrap();
        };
        let mut original = spec.build().unwrap();
        once(original.as_mut());
        for _ in 0..20 {
            original.step().unwrap();
        }
        let mut restored = through_ron(&original.snapshot().unwrap())
            .restore()
            .unwrap();
        once(restored.as_mut());
        for k in 0..40 {
            original.step().unwrap();
            restored.step().unwrap();
            assert_eq!(
                bits(original.as_ref()),
                bits(restored.as_ref()),
                "{} step {k}",
                label(&spec)
            );
        }
    }
}

fn paper_state(s: &mut TubeSnapshot) -> &mut PaperState {
    match &mut s.state.systems {
        Systems::Paper(p) => p,
        _ => unreachable!(),
    }
}

fn rod_state(s: &mut TubeSnapshot) -> &mut RodState {
    match &mut s.state.systems {
        Systems::Rod(r) => r,
        _ => unreachable!(),
    }
}

/// The error of restoring `s`, which must fail.
fn refused(s: &TubeSnapshot) -> TubeError {
    s.restore().err().expect("must be refused")
}

#[test]
fn bad_snapshots_are_typed_errors_naming_the_field() {
    let paper = run(&TubeSpec::paper_benchmark(8), 5).snapshot().unwrap();
    let rod = run(&TubeSpec::new(Model::Cable(elastic()), 8), 5)
        .snapshot()
        .unwrap();
    // Truncated vectors.
    let mut s = paper.clone();
    paper_state(&mut s).position.system.x.pop();
    assert!(matches!(
        refused(&s),
        TubeError::LengthMismatch { name: "state.position.x", got, expected } if got + 1 == expected
    ));
    let mut s = paper.clone();
    paper_state(&mut s).rotation.system.targets.truncate(2);
    assert!(matches!(
        refused(&s),
        TubeError::LengthMismatch {
            name: "state.rotation.targets",
            ..
        }
    ));
    let mut s = rod.clone();
    rod_state(&mut s).supports.clear();
    assert!(matches!(
        refused(&s),
        TubeError::LengthMismatch {
            name: "state.rod.supports",
            ..
        }
    ));
    let mut s = rod.clone();
    rod_state(&mut s).strain.pop();
    assert!(matches!(
        refused(&s),
        TubeError::LengthMismatch {
            name: "state.rod.strain",
            ..
        }
    ));
    // NaN, as RON writes it, read back.
    let mut s = paper.clone();
    paper_state(&mut s).position.system.v[5] = f64::NAN;
    let text = ron::to_string(&s).unwrap();
    assert!(text.contains("NaN"), "{text}");
    let back: TubeSnapshot = ron::from_str(&text).unwrap();
    assert_eq!(
        refused(&back),
        TubeError::NonFinite {
            field: "state.position.v"
        }
    );
    let mut s = rod.clone();
    rod_state(&mut s).v_mid[3][2] = f64::INFINITY;
    assert_eq!(
        refused(&s),
        TubeError::NonFinite {
            field: "state.rod.v_mid"
        }
    );
    let mut s = rod.clone();
    s.state.time = f64::NAN;
    assert_eq!(
        refused(&s),
        TubeError::NonFinite {
            field: "state.time"
        }
    );
    // Out of range.
    let mut s = paper.clone();
    paper_state(&mut s).rotation.system.x[0] = 2e9;
    assert!(matches!(
        refused(&s),
        TubeError::OutOfRange {
            field: "state.rotation.x",
            ..
        }
    ));
    let mut s = rod.clone();
    rod_state(&mut s).twist.targets[0] = -1e10;
    assert!(matches!(
        refused(&s),
        TubeError::OutOfRange {
            field: "state.twist.targets",
            ..
        }
    ));
    // Frames that are no rotations.
    let mut s = rod.clone();
    rod_state(&mut s).base[0][0] = 1.1;
    assert!(matches!(
        refused(&s),
        TubeError::InvalidParameter {
            field: "state.rod.base",
            ..
        }
    ));
    let mut s = rod.clone();
    rod_state(&mut s).supports[0].frame = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
    assert!(matches!(
        refused(&s),
        TubeError::InvalidParameter {
            field: "state.rod.supports.frame",
            ..
        }
    ));
    // Another model's state.
    let mut s = paper.clone();
    s.spec = rod.spec.clone();
    assert_eq!(
        refused(&s),
        TubeError::SnapshotMismatch {
            spec: "RodTube",
            state: "PaperTube"
        }
    );
    let mut s = rod.clone();
    s.spec = TubeSpec::paper_benchmark(8).with_rest(arc());
    assert_eq!(
        refused(&s),
        TubeError::SnapshotMismatch {
            spec: "CurvedTube",
            state: "RodTube"
        }
    );
    // A body on a node the tube does not have, and a bad spec.
    let mut s = paper.clone();
    s.state.bodies[0].node = 99;
    assert!(matches!(
        refused(&s),
        TubeError::NodeOutOfRange { node: 99, .. }
    ));
    let mut s = paper.clone();
    s.spec.elements = 0;
    assert!(matches!(refused(&s), TubeError::InvalidElementCount { .. }));
    // A rod collapsed to a point: finite rows, no frame.
    let mut s = rod.clone();
    rod_state(&mut s).x.iter_mut().for_each(|r| *r = [0.0; 3]);
    assert_eq!(refused(&s), TubeError::Overflow { field: "state" });
}

#[test]
fn a_rod_its_spec_does_not_describe_has_no_snapshot() {
    let beam = TubeSpec::new(Model::KirchhoffRod(elastic()), 8)
        .beam_config()
        .unwrap();
    let lazy = crate::RodOptions {
        solver: crate::RodSolver::Lazy { refactor_after: 4 },
        ..crate::RodOptions::default()
    };
    let rod = crate::RodTube::with_options(beam, lazy).unwrap();
    assert!(matches!(rod.snapshot(), Err(TubeError::Unsupported { .. })));
}

#[test]
fn mangled_snapshot_files_are_refused_or_restore_finite_never_panic() {
    let snaps = [
        run(&TubeSpec::paper_benchmark(4), 3).snapshot().unwrap(),
        run(&TubeSpec::new(Model::Timoshenko(elastic()), 4), 3)
            .snapshot()
            .unwrap(),
        run(&TubeSpec::new(Model::Cable(elastic()), 4), 3)
            .snapshot()
            .unwrap(),
    ];
    let (mut parsed, mut restored) = (0, 0);
    let mut seed: u64 = 0x5eed;
    for snap in &snaps {
        let text = ron::to_string(snap).unwrap();
        let bytes = text.as_bytes();
        for _ in 0..150 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let at = (seed >> 33) as usize % bytes.len();
            let mut mangled = bytes.to_vec();
            mangled[at] = b"0123456789-e.,()[]N"[(seed >> 20) as usize % 19];
            let Ok(text) = std::str::from_utf8(&mangled) else {
                continue;
            };
            let Ok(s) = ron::from_str::<TubeSnapshot>(text) else {
                continue;
            };
            parsed += 1;
            if let Ok(m) = s.restore() {
                restored += 1;
                assert!(crate::model::state_is_finite(m.as_ref()));
            }
        }
    }
    // Both outcomes occur, so the loop checks something.
    assert!(parsed > restored && restored > 0, "{parsed} {restored}");
}
