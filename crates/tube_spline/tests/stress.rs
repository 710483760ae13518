//! Stability under stress: extreme time steps, sizes and material values,
//! long runs, determinism, and ill-conditioning reported as an error.
//!
//! The long run is `#[ignore]`d (10⁶ steps, ~20 s in release):
//! `cargo test --release -p tube_spline --test stress -- --ignored`.
//! CI runs the same checks over 10⁴ steps.

use nalgebra::Vector3;
use tube_spline::scenario::{Release, ReleaseBc};
use tube_spline::{Field, Newmark, PaperTube, TubeError, TubeModel, TubeParams};

/// With β1 = β2 = ½ the scheme's algorithmic energy is the plain energy.
fn energy(t: &PaperTube) -> f64 {
    t.energies().total()
}

fn release(elements: usize, params: TubeParams, dt: f64) -> Result<PaperTube, TubeError> {
    let mut r = Release::new(elements, ReleaseBc::Pinned);
    r.params = params;
    r.newmark = Newmark::average_acceleration(dt);
    r.tip_force = Vector3::new(0.1, 0.2, -0.3);
    r.tip_torque = Vector3::new(0.02, -0.01, 0.05);
    r.build()
}

#[test]
fn extreme_steps_sizes_and_materials_stay_bounded() {
    let base = TubeParams::paper_benchmark();
    let mut configs = 0;
    for elements in [1, 16, 2000] {
        for dt in [1e-6, 1e-2, 1.0] {
            for stiffness in [1e-6, 1e9] {
                for density in [1e-6, 1e9] {
                    for damping in [0.0, 1e6] {
                        let p = TubeParams {
                            stiffness,
                            twist_stiffness: stiffness,
                            density,
                            damping,
                            ..base
                        };
                        let mut tube = release(elements, p, dt)
                            .unwrap_or_else(|e| panic!("{elements} {dt} {p:?}: {e}"));
                        // The solve keeps all but κ(F) ε of each step; in this
                        // sweep κ(F) ε ≤ 1e-10 (checked), and the energy
                        // follows it within two orders of magnitude.
                        let accuracy = tube.solve_accuracy();
                        assert!(
                            accuracy < 1e-10,
                            "{elements} {dt} {p:?}: κ ε = {accuracy:e}"
                        );
                        let e0 = energy(&tube);
                        let mut prev = e0;
                        for _ in 0..50 {
                            tube.step().unwrap();
                            let e = energy(&tube);
                            assert!(e.is_finite());
                            // Never grows beyond round-off.
                            assert!(
                                e <= prev * (1.0 + 1e-8),
                                "{elements} {dt} {p:?}: {prev:e} -> {e:e}"
                            );
                            prev = e;
                        }
                        if damping == 0.0 {
                            let drift = (prev - e0).abs() / e0;
                            assert!(
                                drift < 1e-7,
                                "{elements} {dt} {p:?}: undamped drift {drift:e}"
                            );
                        }
                        configs += 1;
                    }
                }
            }
        }
    }
    assert_eq!(configs, 72);
}

#[test]
fn extreme_stiffness_over_mass_on_a_free_tube_is_an_error_not_garbage() {
    // No support: F = μ̂ M + β dt² K with K singular (rigid motion). With
    // k̂ dt² / μ̂ = 1e15 the factorisation keeps no correct digit.
    let mut cfg = Release::new(64, ReleaseBc::Pinned).config();
    cfg.supports.clear();
    cfg.params.stiffness = 1e9;
    cfg.params.twist_stiffness = 1e9;
    cfg.params.density = 1e-6;
    cfg.newmark = Newmark::average_acceleration(1.0);
    match PaperTube::new(cfg.clone()) {
        Err(TubeError::IllConditioned { forward_error, .. }) => assert!(forward_error > 1e-6),
        other => panic!("expected IllConditioned, got {other:?}"),
    }
    // The same tube held at one end is fine.
    cfg.supports = vec![tube_spline::Support::fixed(0)];
    assert!(PaperTube::new(cfg).is_ok());
}

/// Every bit of the given state vectors, for bit-identity checks.
fn state_bits(vectors: &[tube_spline::DofVector]) -> Vec<u64> {
    vectors.iter().flat_map(|d| d.bits()).collect()
}

fn long_run(steps: usize) -> (f64, f64, Vec<u64>) {
    let p = TubeParams {
        damping: 0.0,
        ..TubeParams::paper_benchmark()
    };
    let mut tube = release(128, p, 0.005).unwrap();
    let e0 = energy(&tube);
    let mut worst: f64 = 0.0;
    for i in 0..steps {
        tube.step().unwrap();
        if i % 1000 == 999 {
            worst = worst.max((energy(&tube) - e0).abs() / e0);
        }
    }
    let (x, v, a) = tube.state();
    let bits = state_bits(&[x, v, a]);
    let tip = tube.node_dofs(Field::Position, 128).unwrap().value.norm();
    assert!(tip.is_finite());
    (e0, worst, bits)
}

fn check_long_run(steps: usize) {
    let (e0, worst, bits) = long_run(steps);
    assert!(e0 > 0.0);
    // Round-off random walk: ~1e-16 per step, ~1e-13 after 10⁶ steps.
    assert!(worst < 1e-9, "energy drift {worst:e} over {steps} steps");
    let (_, _, again) = long_run(steps);
    assert!(bits == again, "two identical runs differ");
}

#[test]
fn ten_thousand_steps_are_bounded_conservative_and_deterministic() {
    check_long_run(10_000);
}

#[test]
#[ignore = "10⁶ steps: run in release with --ignored"]
fn a_million_steps_are_bounded_conservative_and_deterministic() {
    check_long_run(1_000_000);
}

/// The soak (`tube_spline::scenario::Soak`, shared with `tube-bench soak`).
fn soak(steps: usize) -> (Vec<u64>, f64) {
    let o = tube_spline::scenario::Soak::default().run(steps).unwrap();
    (o.bits, o.largest_tip)
}

fn check_soak(steps: usize) {
    let (a, largest) = soak(steps);
    // Bounded: damped, loads of at most ~0.35 N and 0.5 m/s² of gravity on a
    // tube whose static tip deflection under 0.35 N is 3.5 m and under the
    // gravity 0.5 q L²/(2 k̂) ≈ 2.2 m: the tip stays within a few times that.
    assert!(
        largest.is_finite() && largest < 30.0,
        "tip reached {largest}"
    );
    let (b, _) = soak(steps);
    assert!(a == b, "two soaks differ");
}

#[test]
fn a_soak_with_random_load_changes_is_bounded_and_repeatable() {
    check_soak(10_000);
}

#[test]
#[ignore = "10⁶ steps: run in release with --ignored"]
fn a_million_step_soak_with_random_load_changes_is_bounded_and_repeatable() {
    check_soak(1_000_000);
}
