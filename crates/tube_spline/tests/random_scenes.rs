//! 1000 seeded random scenes (issue 9's "random scenes"): parameters over
//! many decades, some of them invalid on purpose. Every one must either be
//! refused with a typed error or run finite; none may panic; an undamped,
//! unloaded one must conserve its energy.

use nalgebra::Vector3;
use std::collections::BTreeMap;
use tube_spline::testing::SplitMix64;
use tube_spline::{
    Newmark, PaperTube, RestShape, Support, SupportKind, TubeConfig, TubeError, TubeModel,
    TubeParams,
};

fn log_uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
    (rng.uniform(lo.ln(), hi.ln())).exp()
}

/// The error's variant name, for the tally.
fn kind(e: &TubeError) -> String {
    let s = format!("{e:?}");
    s.split([' ', '{', '(']).next().unwrap_or("?").to_string()
}

#[test]
fn a_thousand_random_scenes_are_refused_or_run_finite() {
    let mut rng = SplitMix64::new(2026);
    let mut tally: BTreeMap<String, usize> = BTreeMap::new();
    let (mut ran, mut conserved_checks) = (0, 0);
    for case in 0..1000 {
        let elements = log_uniform(&mut rng, 1.0, 400.0) as usize;
        let outer = log_uniform(&mut rng, 1e-4, 1.0);
        // One case in ten has a ≥ b, one in twenty a negative length, ...
        let inner = if rng.uniform(0.0, 1.0) < 0.1 {
            outer * rng.uniform(1.0, 2.0)
        } else {
            outer * rng.uniform(0.0, 0.95)
        };
        let length = if rng.uniform(0.0, 1.0) < 0.05 {
            -1.0
        } else {
            log_uniform(&mut rng, 1e-3, 1e3)
        };
        let params = TubeParams {
            length,
            inner_radius: inner,
            outer_radius: outer,
            stiffness: log_uniform(&mut rng, 1e-6, 1e9),
            twist_stiffness: log_uniform(&mut rng, 1e-6, 1e9),
            density: log_uniform(&mut rng, 1e-6, 1e9),
            damping: if rng.uniform(0.0, 1.0) < 0.3 {
                0.0
            } else {
                log_uniform(&mut rng, 1e-3, 1e6)
            },
        };
        let beta1 = if rng.uniform(0.0, 1.0) < 0.7 {
            0.5
        } else {
            rng.uniform(0.3, 1.0)
        };
        let beta2 = if beta1 == 0.5 && rng.uniform(0.0, 1.0) < 0.6 {
            0.5
        } else {
            rng.uniform(0.2, 1.2)
        };
        let newmark = Newmark {
            dt: log_uniform(&mut rng, 1e-6, 1.0),
            beta1,
            beta2,
        };
        let mut supports = Vec::new();
        for _ in 0..(rng.next_u64() % 3) {
            let node = (rng.next_u64() % (elements as u64 + 3)) as usize; // sometimes out of range
            let kind = if rng.uniform(0.0, 1.0) < 0.3 {
                SupportKind::PaperClamp
            } else {
                SupportKind::Fixed
            };
            supports.push(Support {
                node,
                kind,
                holds: tube_spline::Holds::Both,
            });
        }
        let cfg = TubeConfig {
            params,
            elements,
            rest: RestShape::along_x(),
            supports,
            newmark,
        };
        let mut tube = match PaperTube::new(cfg) {
            Ok(t) => t,
            Err(e) => {
                *tally.entry(kind(&e)).or_default() += 1;
                continue;
            }
        };
        // Loads: mostly valid, sometimes out of range or not finite.
        let l = params.length;
        let s = if rng.uniform(0.0, 1.0) < 0.1 {
            l * 1.5
        } else {
            l * rng.uniform(0.0, 1.0)
        };
        let f = if rng.uniform(0.0, 1.0) < 0.05 {
            Vector3::new(f64::NAN, 0.0, 0.0)
        } else {
            Vector3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            )
        };
        let loaded = rng.uniform(0.0, 1.0) < 0.7;
        if loaded && let Err(e) = tube.add_point_force(s, f) {
            *tally.entry(format!("load {}", kind(&e))).or_default() += 1;
        }
        // Start from a small displacement so unloaded tubes move too.
        tube.interpolate_state(
            tube_spline::Field::Position,
            |s| tube_spline::NodeDofs {
                value: Vector3::new(0.0, 1e-3 * s / l, 0.0),
                d1: Vector3::new(0.0, 1e-3 / l, 0.0),
                d2: Vector3::zeros(),
            },
            |_| tube_spline::NodeDofs::default(),
        )
        .unwrap();
        // Hold the supports where the state put them: a support that moves
        // would do work, and this test is about the scheme, not the input.
        for sup in tube.spec().supports.clone() {
            let d = tube
                .node_dofs(tube_spline::Field::Position, sup.node)
                .unwrap();
            let held = match sup.kind {
                SupportKind::Fixed => tube_spline::NodeDofs {
                    value: d.value,
                    ..Default::default()
                },
                SupportKind::PaperClamp => d,
            };
            tube.prescribe(sup.node, tube_spline::Field::Position, held)
                .unwrap();
        }
        let e0 = tube.energies().total();
        for _ in 0..40 {
            tube.step().unwrap_or_else(|e| panic!("case {case}: {e}"));
        }
        let (x, v, _) = tube.state();
        assert!(
            x.position
                .iter()
                .chain(&v.position)
                .all(|r| r.iter().all(|c| c.is_finite())),
            "case {case}: non-finite state"
        );
        let unloaded = tube.blocks_stepped() > 0
            && !loaded
            && params.damping == 0.0
            && beta1 == 0.5
            && beta2 == 0.5;
        if unloaded && e0 > 0.0 {
            let drift = (tube.energies().total() - e0).abs() / e0;
            assert!(
                drift < 1e-6 + 1e4 * tube.solve_accuracy(),
                "case {case}: undamped drift {drift:e}"
            );
            conserved_checks += 1;
        }
        ran += 1;
    }
    let refused: usize = tally
        .iter()
        .filter(|(k, _)| !k.starts_with("load"))
        .map(|(_, n)| n)
        .sum();
    eprintln!(
        "random scenes: {ran} ran, {refused} refused at construction; by error: {tally:?}; {conserved_checks} energy checks"
    );
    assert_eq!(ran + refused, 1000);
    assert!(
        ran > 300 && refused > 100,
        "the sweep should exercise both paths: {ran} ran, {refused} refused"
    );
}
