//! Physics tests of the paper model against independent truths: exact
//! polynomial statics, exact continuum modes, conservation laws.

use super::*;
use crate::FrameSample;
use crate::RestShape;
use crate::exact;
use crate::scenario::{ModeRun, Release, ReleaseBc};
use nalgebra::{Rotation3, Unit as NUnit};

fn benchmark(elements: usize) -> PaperTube {
    PaperTube::new(TubeConfig::paper_benchmark(elements)).unwrap()
}

fn undamped() -> TubeParams {
    TubeParams {
        damping: 0.0,
        ..TubeParams::paper_benchmark()
    }
}

/// Max over nodes of |computed - exact| for the y position component.
fn nodal_error(tube: &PaperTube, exact: impl Fn(f64) -> f64) -> f64 {
    let h = tube.element_length();
    (0..=tube.spec().elements)
        .map(|j| (tube.node_dofs(Field::Position, j).unwrap().value.y - exact(j as f64 * h)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn static_tip_force_gives_the_exact_linear_solution() {
    // k̂ u'' = 0, u(0) = 0, k̂ u'(L) = f  ⇒  u = f s / k̂, in the spline space.
    for nelt in [1, 3, 16, 100] {
        let mut tube = benchmark(nelt);
        let f = Vector3::new(0.3, -0.2, 0.7);
        let tau = Vector3::new(0.05, 0.1, -0.02);
        tube.add_point_force(12.0, f).unwrap();
        tube.add_point_torque(12.0, tau).unwrap();
        tube.solve_static().unwrap();
        let k = tube.config().params.stiffness;
        let l = tube.config().params.twist_stiffness;
        for j in 0..=nelt {
            let s = j as f64 * tube.element_length();
            let x = tube.node_dofs(Field::Position, j).unwrap();
            let t = tube.node_dofs(Field::Rotation, j).unwrap();
            assert!(
                (x.value - f * s / k).norm() < 1e-12 * (1.0 + s),
                "nelt {nelt} node {j}"
            );
            assert!((x.d1 - f / k).norm() < 1e-12);
            assert!(x.d2.norm() < 1e-10);
            assert!((t.value - tau * s / l).norm() < 1e-12 * (1.0 + s));
        }
        // and between nodes
        let mid = tube.field_at(Field::Position, 12.0 * 0.37).unwrap();
        assert!((mid.value - f * 12.0 * 0.37 / k).norm() < 1e-12);
    }
}

#[test]
fn static_gravity_gives_the_exact_quadratic_solution() {
    // k̂ u'' = -q, u(0) = 0, u'(L) = 0  ⇒  u = q (L s - s²/2) / k̂.
    let mut tube = benchmark(5);
    let g = Vector3::new(0.0, -9.81, 0.0);
    tube.set_gravity(g).unwrap();
    tube.solve_static().unwrap();
    let p = tube.config().params;
    let q = g * p.mass_per_length();
    for i in 0..=50 {
        let s = 12.0 * i as f64 / 50.0;
        let u = tube.field_at(Field::Position, s).unwrap().value;
        let exact = q * (12.0 * s - 0.5 * s * s) / p.stiffness;
        assert!(
            (u - exact).norm() < 1e-11 * exact.norm().max(1.0),
            "s = {s}"
        );
    }
}

#[test]
fn point_force_between_nodes_is_work_conjugate_and_converges() {
    // A force f at s0 inside an element: the exact u = f min(s, s0)/k̂ has a
    // kink the spline cannot follow. Galerkin still gives two exact facts:
    // the elastic energy equals half the work (½ Xᵀ K X = ½ f u_h(s0)), and
    // the discrete compliance is below the exact one (u_h(s0) ≤ f s0/k̂);
    // and the error at s0 falls with refinement.
    let s0 = 12.0 * 0.4321;
    let f = Vector3::new(0.0, 0.5, 0.0);
    let exact = f.y * s0 / 1.2;
    let mut errs = Vec::new();
    for nelt in [8, 16, 32, 64] {
        let mut tube = benchmark(nelt);
        tube.add_point_force(s0, f).unwrap();
        tube.solve_static().unwrap();
        let at_load = tube.field_at(Field::Position, s0).unwrap().value.y;
        let elastic = tube.energies().elastic_position;
        assert!(
            (2.0 * elastic - f.y * at_load).abs() < 1e-13 * elastic,
            "nelt {nelt}"
        );
        assert!(at_load <= exact + 1e-13);
        errs.push(exact - at_load);
    }
    for w in errs.windows(2) {
        assert!(w[1] < 0.6 * w[0], "{errs:?}");
    }
}

#[test]
fn undamped_energy_is_conserved_over_6000_steps() {
    let mut r = Release::new(16, ReleaseBc::Pinned);
    r.params = undamped();
    r.tip_force = Vector3::new(0.1, 0.2, -0.15);
    r.tip_torque = Vector3::new(0.03, -0.02, 0.05);
    let mut tube = r.build().unwrap();
    let e0 = tube.energies().total();
    let mut worst: f64 = 0.0;
    for _ in 0..6000 {
        tube.step().unwrap();
        worst = worst.max((tube.energies().total() - e0).abs() / e0);
    }
    assert_eq!(tube.blocks_stepped(), 2);
    assert!(worst < 1e-10, "relative energy drift {worst:e}");
}

#[test]
fn with_a_constant_load_energy_minus_load_work_is_conserved() {
    // E - Sᵀ X is the conserved quantity of the trapezoidal rule under a
    // constant load (model.md).
    let mut tube = PaperTube::new(TubeConfig {
        params: undamped(),
        ..TubeConfig::paper_benchmark(12)
    })
    .unwrap();
    let f = Vector3::new(0.0, 0.3, 0.1);
    tube.add_point_force(12.0, f).unwrap();
    tube.set_gravity(Vector3::new(0.0, 0.0, -0.5)).unwrap();
    tube.recompute_acceleration().unwrap();
    let q = Vector3::new(0.0, 0.0, -0.5) * tube.spec().mass_per_length();
    let work = |t: &PaperTube| -> f64 {
        // Sᵀ X = f · X(L) + ∫ q · X ds
        let xl = t.field_at(Field::Position, 12.0).unwrap().value;
        let (e, w) = (t.dens.clone(), &t.pos.x);
        let dq: f64 = e
            .iter()
            .zip(w)
            .map(|(d, r)| d * (q.x * r[0] + q.y * r[1] + q.z * r[2]))
            .sum();
        f.dot(&xl) + dq
    };
    let mut scale: f64 = 0.0;
    let c0 = tube.energies().total() - work(&tube);
    let mut worst: f64 = 0.0;
    for _ in 0..3000 {
        tube.step().unwrap();
        scale = scale.max(tube.energies().total());
        worst = worst.max((tube.energies().total() - work(&tube) - c0).abs());
    }
    assert!(worst < 1e-10 * scale, "drift {worst:e} of scale {scale:e}");
}

fn mode_run(
    field_rot: bool,
    mode: usize,
    nelt: usize,
    steps: usize,
    dt: f64,
    params: TubeParams,
) -> (f64, f64) {
    // (spatial error, full error), relative to the amplitude.
    let e = ModeRun {
        params,
        field: if field_rot {
            Field::Rotation
        } else {
            Field::Position
        },
        mode,
        elements: nelt,
        dt,
        steps,
    }
    .run()
    .unwrap();
    (e.space, e.full)
}

#[test]
fn mode_1_is_captured_to_round_off_in_space() {
    let p = TubeParams::paper_benchmark();
    for nelt in [8, 16] {
        let (space, _) = mode_run(false, 1, nelt, 1000, 0.005, p);
        assert!(space < 1e-9, "nelt {nelt}: spatial error {space:e}");
        let (space, _) = mode_run(true, 1, nelt, 1000, 0.005, p);
        assert!(
            space < 1e-9,
            "rotation nelt {nelt}: spatial error {space:e}"
        );
    }
}

#[test]
fn higher_modes_converge_at_high_spatial_order() {
    // Modes 3..8 on Nelt = 4..16: the error against the Newmark-exact modal
    // solution (time error removed), max over 8 samples per element, must
    // fall at least as fast as h^5 each time Nelt doubles. Measured: order
    // 5.4 to 6.5, i.e. the h^6 of quintic interpolation (`tube-bench orders`).
    let p = undamped();
    for mode in 3..=8 {
        let mut prev: Option<f64> = None;
        for nelt in [4, 8, 16] {
            let (e, _) = mode_run(false, mode, nelt, 400, 0.005, p);
            if let Some(pe) = prev.filter(|&pe| pe > 1e-8) {
                let order = (pe / e).log2();
                assert!(
                    order > 5.0,
                    "mode {mode} nelt {nelt}: order {order:.2} ({pe:e} -> {e:e})"
                );
            }
            prev = Some(e);
        }
        assert!(
            prev.unwrap() < 1e-3,
            "mode {mode} at 16 elements: {:e}",
            prev.unwrap()
        );
    }
}

#[test]
fn time_error_is_second_order() {
    // Fine space (mode 2 on 32 elements is exact in space to ~1e-12), dt
    // halved: the error against the continuum solution falls by 4.
    let p = TubeParams::paper_benchmark();
    let t_end = 5.0;
    let mut errs = Vec::new();
    for dt in [0.04, 0.02, 0.01] {
        let steps = (t_end / dt) as usize;
        errs.push(mode_run(false, 2, 32, steps, dt, p).1);
    }
    for w in errs.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((order - 2.0).abs() < 0.05, "order {order} from {errs:?}");
    }
}

#[test]
fn release_comes_to_rest_in_about_6000_steps() {
    // All modes share the envelope e^{-γt/2} (mass-proportional damping):
    // after 6000 steps (30 s) the amplitude must be below e^{-γ 30 / 2}
    // times the initial (with a modest factor for the cos + sin mix), and
    // clearly not yet below it at 1000 steps.
    let mut tube = Release::new(32, ReleaseBc::Pinned).build().unwrap();
    let gamma = exact::damping_rate(&tube.config().params);
    let tip0 = tube.node_dofs(Field::Position, 32).unwrap().value.norm();
    let e0 = tube.energies().total();
    let mut amp_late: f64 = 0.0;
    for i in 1..=6000 {
        tube.step().unwrap();
        if i > 5000 {
            amp_late = amp_late.max(tube.node_dofs(Field::Position, 32).unwrap().value.norm());
        }
    }
    let envelope = (-gamma * 0.5 * 25.0).exp(); // at t = 25 s, start of the window
    assert!(
        amp_late / tip0 < 1.5 * envelope,
        "{} vs {}",
        amp_late / tip0,
        envelope
    );
    assert!(amp_late / tip0 < 1e-3);
    assert!(tube.energies().total() / e0 < 1e-6);
}

#[test]
fn moving_base_matches_the_exact_steady_state() {
    // u(0, t) = A sin Ωt, free end, no damping: the steady state is
    // u = A sin Ωt cos(k (L - s)) / cos(k L), k = Ω / c. Start on it exactly.
    let p = undamped();
    let c = exact::position_wave_speed(&p);
    let (amp, big_omega) = (0.05, 0.9);
    let k = big_omega / c;
    let l = p.length;
    let shape = |s: f64| {
        (
            (k * (l - s)).cos() / (k * l).cos(),
            k * (k * (l - s)).sin() / (k * l).cos(),
            -k * k * (k * (l - s)).cos() / (k * l).cos(),
        )
    };
    let dt = 0.0025;
    let nelt = 24;
    let mut tube = PaperTube::new(TubeConfig {
        params: p,
        newmark: Newmark::average_acceleration(dt),
        ..TubeConfig::paper_benchmark(nelt)
    })
    .unwrap();
    tube.interpolate_state(
        Field::Position,
        |_| NodeDofs::default(),
        |s| {
            let (f, f1, f2) = shape(s);
            let w = amp * big_omega;
            NodeDofs {
                value: Vector3::new(0.0, 0.0, w * f),
                d1: Vector3::new(0.0, 0.0, w * f1),
                d2: Vector3::new(0.0, 0.0, w * f2),
            }
        },
    )
    .unwrap();
    tube.recompute_acceleration().unwrap();
    let steps = 2000;
    let mut worst: f64 = 0.0;
    for i in 1..=steps {
        let t = i as f64 * dt;
        tube.prescribe(
            0,
            Field::Position,
            NodeDofs {
                value: Vector3::new(0.0, 0.0, amp * (big_omega * t).sin()),
                ..Default::default()
            },
        )
        .unwrap();
        tube.step().unwrap();
        if i % 100 == 0 {
            for j in 0..=nelt {
                let s = j as f64 * tube.element_length();
                let u = tube.node_dofs(Field::Position, j).unwrap().value.z;
                worst = worst.max((u - amp * (big_omega * t).sin() * shape(s).0).abs());
            }
        }
    }
    // Time error of the trapezoidal rule over 5 s at Ω dt = 2.25e-3: phase
    // ~ Ω³ dt² t / 12 ≈ 2e-6 rad relative; allow 1e-4 of the amplitude.
    assert!(worst < 1e-4 * amp / (k * l).cos().abs(), "worst {worst:e}");
    // the held node follows its prescribed motion exactly
    let held = tube.node_dofs(Field::Position, 0).unwrap().value.z;
    assert!((held - amp * (big_omega * steps as f64 * dt).sin()).abs() < 1e-14);
}

#[test]
fn residual_vanishes_on_free_rows_after_each_step() {
    let mut tube = Release::new(10, ReleaseBc::Pinned).build().unwrap();
    tube.add_point_force(7.3, Vector3::new(0.1, 0.0, -0.2))
        .unwrap();
    tube.set_torque_density(Vector3::new(0.0, 0.01, 0.0))
        .unwrap();
    let mut r = DofVector::zeros(10);
    for _ in 0..20 {
        tube.step().unwrap();
        tube.residual(&mut r);
        for field in [Field::Position, Field::Rotation] {
            for (i, row) in r.field(field).iter().enumerate().skip(3) {
                let n = row.iter().map(|x| x.abs()).fold(0.0, f64::max);
                assert!(n < 1e-12, "{field} row {i}: {n:e}");
            }
        }
    }
}

#[test]
fn solve_tangent_inverts_apply_tangent_on_free_rows() {
    let tube = Release::new(9, ReleaseBc::Clamped).build().unwrap();
    let mut rng = crate::testing::SplitMix64::new(1);
    let mut v = DofVector::zeros(9);
    for field in [Field::Position, Field::Rotation] {
        for (i, row) in v.field_mut(field).iter_mut().enumerate() {
            if i >= 3 {
                *row = [
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                ];
            }
        }
    }
    let mut fv = DofVector::zeros(9);
    tube.apply_tangent(&v, &mut fv).unwrap();
    // held rows (node 0, PaperClamp: rows 0..3) of v are zero, so F v on the
    // free rows is F_ff v_f; put zeros on the held rows of the right-hand side.
    for field in [Field::Position, Field::Rotation] {
        for row in fv.field_mut(field).iter_mut().take(3) {
            *row = [0.0; 3];
        }
    }
    tube.solve_tangent(&mut fv).unwrap();
    for field in [Field::Position, Field::Rotation] {
        for (a, b) in fv.field(field).iter().zip(v.field(field)) {
            for l in 0..3 {
                assert!((a[l] - b[l]).abs() < 1e-11);
            }
        }
    }
}

#[test]
fn resting_blocks_are_skipped_and_unused_lanes_stay_exactly_zero() {
    // Release: force along y, torque about z. The x and z positions and the
    // x and y rotations never move: bit-exact zeros, whatever the lanes do.
    let mut tube = Release::new(16, ReleaseBc::Pinned).build().unwrap();
    for _ in 0..50 {
        tube.step().unwrap();
    }
    assert_eq!(tube.blocks_stepped(), 2);
    for j in 0..=16 {
        let x = tube.node_dofs(Field::Position, j).unwrap();
        let t = tube.node_dofs(Field::Rotation, j).unwrap();
        assert_eq!(
            (x.value.x, x.value.z, t.value.x, t.value.y),
            (0.0, 0.0, 0.0, 0.0)
        );
    }
    // A tube with nothing on it steps nothing at all ...
    let mut idle = benchmark(16);
    idle.step().unwrap();
    assert_eq!(idle.blocks_stepped(), 0);
    // ... wakes only the loaded field ...
    idle.add_point_torque(6.0, Vector3::new(0.1, 0.0, 0.0))
        .unwrap();
    idle.step().unwrap();
    assert_eq!(idle.blocks_stepped(), 1);
    assert!(idle.node_dofs(Field::Rotation, 8).unwrap().value.x > 0.0);
    assert_eq!(
        idle.node_dofs(Field::Position, 8).unwrap().value,
        Vector3::zeros()
    );
    // ... and a prescribed motion wakes its field too.
    idle.prescribe(
        0,
        Field::Position,
        NodeDofs {
            value: Vector3::new(0.0, 0.01, 0.0),
            ..Default::default()
        },
    )
    .unwrap();
    idle.step().unwrap();
    assert_eq!(idle.blocks_stepped(), 2);
    assert!((idle.node_dofs(Field::Position, 0).unwrap().value.y - 0.01).abs() < 1e-15);
}

#[test]
fn simd_and_portable_kernels_agree() {
    let mut a = Release::new(20, ReleaseBc::Clamped).build().unwrap();
    let mut b = a.clone();
    b.set_kernel(Kernel::Portable).unwrap();
    let mut c = a.clone();
    if Kernel::Avx2Fma.is_available() {
        c.set_kernel(Kernel::Avx2Fma).unwrap();
    }
    a.add_point_force(3.0, Vector3::new(0.1, 0.2, 0.3)).unwrap();
    b.add_point_force(3.0, Vector3::new(0.1, 0.2, 0.3)).unwrap();
    c.add_point_force(3.0, Vector3::new(0.1, 0.2, 0.3)).unwrap();
    for _ in 0..500 {
        a.step().unwrap();
        b.step().unwrap();
        c.step().unwrap();
    }
    for j in 0..=20 {
        for f in [Field::Position, Field::Rotation] {
            let va = a.node_dofs(f, j).unwrap().value;
            for other in [&b, &c] {
                let d = (va - other.node_dofs(f, j).unwrap().value).norm();
                assert!(d < 1e-12, "{f} node {j}: {d:e}");
            }
        }
    }
}

#[test]
fn a_rotated_tube_gives_the_rotated_motion() {
    // Physics is frame-independent: rotate the rest shape and the loads by R,
    // and every displacement and rotation vector comes out rotated by R.
    let r = Rotation3::from_axis_angle(&NUnit::new_normalize(Vector3::new(0.3, -1.0, 0.5)), 1.1);
    let base = Release::new(12, ReleaseBc::Pinned);
    let mut a = base.build().unwrap();
    let mut cfg = base.config();
    cfg.rest = RestShape::straight(
        Vector3::new(1.0, 2.0, 3.0),
        r * RestShape::along_x().frame(0.0),
    );
    let mut b = PaperTube::new(cfg).unwrap();
    b.add_point_force(12.0, r * base.tip_force).unwrap();
    b.add_point_torque(12.0, r * base.tip_torque).unwrap();
    b.solve_static().unwrap();
    b.clear_loads();
    b.recompute_acceleration().unwrap();
    for _ in 0..300 {
        a.step().unwrap();
        b.step().unwrap();
    }
    for j in 0..=12 {
        for f in [Field::Position, Field::Rotation] {
            let d =
                (r * a.node_dofs(f, j).unwrap().value - b.node_dofs(f, j).unwrap().value).norm();
            assert!(d < 1e-12, "{f} node {j}: {d:e}");
        }
    }
    let pa = r * (a.position_at(5.0).unwrap()) + Vector3::new(1.0, 2.0, 3.0);
    assert!((pa - b.position_at(5.0).unwrap()).norm() < 1e-12);
}

#[test]
fn frames_follow_the_rotation_field_by_rodrigues() {
    // A uniform twist rate about the tangent: Θ = (θ' s) t, so the frame at s
    // is the rest frame turned about the tangent by θ' s.
    let mut tube = benchmark(6);
    let rate = 0.2;
    tube.interpolate_state(
        Field::Rotation,
        |s| NodeDofs {
            value: Vector3::new(rate * s, 0.0, 0.0),
            d1: Vector3::new(rate, 0.0, 0.0),
            d2: Vector3::zeros(),
        },
        |_| NodeDofs::default(),
    )
    .unwrap();
    for s in [0.0, 2.5, 7.7, 12.0] {
        let f = tube.frame_at(s).unwrap();
        let expected = Rotation3::from_axis_angle(&Vector3::x_axis(), rate * s)
            * RestShape::along_x().frame(s);
        assert!((f.matrix() - expected.matrix()).abs().max() < 1e-12);
        // the section normal (local z) stays the tangent
        assert!((f * Vector3::z() - Vector3::x()).norm() < 1e-12);
    }
    let mut frames = vec![FrameSample::default(); 5];
    tube.sample_frames(&mut frames).unwrap();
    assert_eq!(frames[4].s, 12.0);
    assert!((frames[2].position - Vector3::new(6.0, 0.0, 0.0)).norm() < 1e-15);
    let mut nodes = vec![FrameSample::default(); 7];
    tube.node_frames(&mut nodes).unwrap();
    assert!(
        (nodes[3].frame.matrix() - tube.frame_at(6.0).unwrap().matrix())
            .abs()
            .max()
            < 1e-12
    );
    assert!(tube.node_frames(&mut frames).is_err());
}

#[test]
fn paper_clamp_holds_derivatives_and_is_first_order() {
    // PaperClamp forces u'(0) = u''(0) = 0, which the continuum (u = f s/k̂)
    // does not satisfy: the static tip error must fall like 1/Nelt.
    let mut errs = Vec::new();
    for nelt in [8, 16, 32, 64] {
        let mut cfg = TubeConfig::paper_benchmark(nelt);
        cfg.supports = vec![Support::paper_clamp(0)];
        let mut t = PaperTube::new(cfg).unwrap();
        t.add_point_force(12.0, Vector3::new(0.0, 0.2, 0.0))
            .unwrap();
        t.solve_static().unwrap();
        let n0 = t.node_dofs(Field::Position, 0).unwrap();
        assert_eq!((n0.value.y, n0.d1.y, n0.d2.y), (0.0, 0.0, 0.0));
        errs.push(nodal_error(&t, |s| 0.2 * s / 1.2));
    }
    for w in errs.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((order - 1.0).abs() < 0.15, "order {order} from {errs:?}");
    }
}

#[test]
fn changing_parameters_refactors_once_and_changes_the_physics() {
    let mut tube = benchmark(8);
    let e0 = tube.factorisation_epoch();
    let mut p = tube.config().params;
    p.stiffness *= 4.0;
    tube.set_params(p).unwrap();
    assert_eq!(tube.factorisation_epoch(), e0 + 1);
    tube.add_point_force(12.0, Vector3::new(0.0, 1.2, 0.0))
        .unwrap();
    tube.solve_static().unwrap();
    assert!((tube.node_dofs(Field::Position, 8).unwrap().value.y - 12.0 * 1.2 / 4.8).abs() < 1e-12);
    tube.set_newmark(Newmark::average_acceleration(0.001))
        .unwrap();
    assert_eq!(tube.factorisation_epoch(), e0 + 2);
    tube.set_supports(vec![Support::fixed(0), Support::ball(8)])
        .unwrap();
    assert_eq!(tube.factorisation_epoch(), e0 + 3);
    assert!(tube.set_params(TubeParams { length: 3.0, ..p }).is_err());
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut tube = benchmark(4);
    assert!(matches!(
        tube.add_point_force(12.5, Vector3::x()),
        Err(TubeError::ArcLengthOutOfRange { .. })
    ));
    assert!(matches!(
        tube.add_point_force(-0.1, Vector3::x()),
        Err(TubeError::ArcLengthOutOfRange { .. })
    ));
    assert!(matches!(
        tube.add_point_force(f64::NAN, Vector3::x()),
        Err(TubeError::NonFinite { field: "s" })
    ));
    assert!(matches!(
        tube.add_point_force(1.0, Vector3::new(f64::INFINITY, 0.0, 0.0)),
        Err(TubeError::NonFinite { field: "force" })
    ));
    assert!(matches!(
        tube.add_point_torque(1.0, Vector3::new(f64::NAN, 0.0, 0.0)),
        Err(TubeError::NonFinite { field: "torque" })
    ));
    assert!(matches!(
        tube.set_force_density(Vector3::new(0.0, f64::NAN, 0.0)),
        Err(TubeError::NonFinite {
            field: "force_density"
        })
    ));
    assert!(matches!(
        tube.node_dofs(Field::Position, 5),
        Err(TubeError::NodeOutOfRange { node: 5, last: 4 })
    ));
    assert!(matches!(
        tube.prescribe(2, Field::Position, NodeDofs::default()),
        Err(TubeError::NodeNotHeld { node: 2, .. })
    ));
    assert!(matches!(
        tube.prescribe(
            0,
            Field::Rotation,
            NodeDofs {
                d1: Vector3::x(),
                ..Default::default()
            }
        ),
        Err(TubeError::DofNotHeld { node: 0, .. })
    ));
    assert!(matches!(
        tube.prescribe(9, Field::Rotation, NodeDofs::default()),
        Err(TubeError::NodeOutOfRange { .. })
    ));
    let mut cfg = TubeConfig::paper_benchmark(0);
    assert!(matches!(
        PaperTube::new(cfg.clone()),
        Err(TubeError::InvalidElementCount { elements: 0, .. })
    ));
    cfg.elements = crate::MAX_ELEMENTS + 1;
    assert!(matches!(
        PaperTube::new(cfg.clone()),
        Err(TubeError::InvalidElementCount { .. })
    ));
    cfg.elements = 4;
    cfg.supports = vec![Support::fixed(5)];
    assert!(matches!(
        PaperTube::new(cfg.clone()),
        Err(TubeError::NodeOutOfRange { node: 5, .. })
    ));
    cfg.supports = vec![Support::fixed(1), Support::paper_clamp(1)];
    assert!(matches!(
        PaperTube::new(cfg.clone()),
        Err(TubeError::DuplicateSupport { node: 1 })
    ));
    cfg.supports = vec![Support::ball(0)];
    let mut t = PaperTube::new(cfg.clone()).unwrap();
    assert!(matches!(
        t.solve_static(),
        Err(TubeError::Unconstrained {
            field: Field::Rotation
        })
    ));
    cfg.supports = vec![];
    cfg.params.outer_radius = 0.1;
    assert!(matches!(
        PaperTube::new(cfg),
        Err(TubeError::InvalidParameter {
            field: "inner_radius",
            ..
        })
    ));
}

#[test]
fn a_free_floating_tube_steps_without_supports() {
    // No supports: the mass matrix is SPD, so F still factors; a uniform
    // force accelerates the whole tube as a rigid body: X = ½ (q/m) t².
    let mut cfg = TubeConfig::paper_benchmark(6);
    cfg.supports.clear();
    cfg.params.damping = 0.0;
    let mut tube = PaperTube::new(cfg).unwrap();
    let g = Vector3::new(0.0, -9.81, 0.0);
    tube.set_gravity(g).unwrap();
    tube.recompute_acceleration().unwrap();
    for _ in 0..200 {
        tube.step().unwrap();
    }
    let t = tube.time();
    for s in [0.0, 5.0, 12.0] {
        let x = tube.field_at(Field::Position, s).unwrap().value;
        assert!((x - 0.5 * g * t * t).norm() < 1e-10, "{x:?}");
    }
}

/// `½ Aᵀ M A` of both fields (the kinetic energy with V replaced by A).
fn acceleration_energy(t: &PaperTube) -> f64 {
    let mut p = t.pos.clone();
    let mut r = t.rot.clone();
    p.v = p.a.clone();
    r.v = r.a.clone();
    p.energies().0 + r.energies().0
}

#[test]
fn algorithmic_energy_never_grows_anywhere_in_the_stable_newmark_region() {
    // β2 ≥ β1 ≥ ½ is unconditionally stable. Without damping or load the
    // Newmark scheme's algorithmic energy (Hughes, The FEM, §9.3)
    // Ê = ½ VᵀMV + ½ XᵀKX + (β - γ/2) dt² ½ AᵀMA, with β = β2/2, γ = β1,
    // may only fall, and falls strictly for β1 > ½, even at a time step far
    // beyond the period of the highest mode.
    for (b1, b2) in [
        (0.5, 0.5),
        (0.5, 0.8),
        (0.6, 0.605),
        (0.7, 0.72),
        (0.9, 1.0),
    ] {
        for dt in [0.005, 0.5] {
            let mut r = Release::new(16, ReleaseBc::Pinned);
            r.params = undamped();
            r.newmark = Newmark {
                dt,
                beta1: b1,
                beta2: b2,
            };
            r.tip_force = Vector3::new(0.1, 0.2, -0.1);
            let mut tube = r.build().unwrap();
            let algorithmic = |t: &PaperTube| {
                t.energies().total() + (0.5 * b2 - 0.5 * b1) * dt * dt * acceleration_energy(t)
            };
            let e0 = algorithmic(&tube);
            let mut prev = e0;
            for _ in 0..1000 {
                tube.step().unwrap();
                let e = algorithmic(&tube);
                assert!(
                    e <= prev * (1.0 + 1e-12),
                    "β=({b1},{b2}) dt={dt}: {prev:e} -> {e:e}"
                );
                prev = e;
            }
            if b1 > 0.5 {
                assert!(
                    prev < e0 * (1.0 - 1e-6),
                    "β1 > ½ must dissipate: {e0:e} -> {prev:e}"
                );
            } else {
                assert!(
                    (prev - e0).abs() < 1e-10 * e0,
                    "β1 = ½ conserves Ê: {e0:e} -> {prev:e}"
                );
            }
        }
    }
}

#[test]
fn reset_returns_to_rest_and_max_speeds_measure_motion() {
    let mut tube = Release::new(16, ReleaseBc::Pinned).build().unwrap();
    assert_eq!(tube.max_speeds(), (0.0, 0.0));
    for _ in 0..40 {
        tube.step().unwrap();
    }
    let (lin, ang) = tube.max_speeds();
    // Independent: the largest nodal speed read through the public API.
    let mut expect: (f64, f64) = (0.0, 0.0);
    for j in 0..=16 {
        expect.0 = expect
            .0
            .max(tube.node_velocity(Field::Position, j).unwrap().value.norm());
        expect.1 = expect
            .1
            .max(tube.node_velocity(Field::Rotation, j).unwrap().value.norm());
    }
    assert!((lin - expect.0).abs() < 1e-15 && (ang - expect.1).abs() < 1e-15);
    assert!(lin > 0.0 && ang > 0.0);
    // The early-exit sleep test agrees with the largest speeds on both sides.
    assert!(tube.is_slower_than(expect.0 * 1.001, expect.1 * 1.001));
    assert!(!tube.is_slower_than(expect.0 * 0.999, 1e9));
    assert!(!tube.is_slower_than(1e9, expect.1 * 0.999));
    tube.reset().unwrap();
    assert_eq!(tube.max_speeds(), (0.0, 0.0));
    assert!(tube.is_slower_than(1e-12, 1e-12));
    assert_eq!(tube.time(), 0.0);
    assert_eq!(
        tube.node_dofs(Field::Position, 16).unwrap().value,
        Vector3::zeros()
    );
    tube.step().unwrap();
    assert_eq!(tube.blocks_stepped(), 0);
}

#[test]
fn fast_sampling_matches_the_generic_geometry() {
    let mut r = Release::new(9, ReleaseBc::Pinned);
    r.tip_force = Vector3::new(0.1, 0.2, -0.3);
    r.tip_torque = Vector3::new(0.3, -0.2, 0.5);
    let mut tube = r.build().unwrap();
    for _ in 0..30 {
        tube.step().unwrap();
    }
    let mut fast = vec![FrameSample::default(); 23];
    let mut slow = vec![FrameSample::default(); 23];
    tube.sample_into(&mut fast);
    tube.sample_frames(&mut slow).unwrap();
    for (a, b) in fast.iter().zip(&slow) {
        assert_eq!(a.s, b.s);
        assert!((a.position - b.position).norm() < 1e-14);
        assert!((a.frame.matrix() - b.frame.matrix()).abs().max() < 1e-14);
    }
}

#[test]
fn a_body_lumped_at_the_free_end_sets_the_first_string_frequencies() {
    // The paper's position field is a string under tension k̂ (c² = k̂/ρA),
    // its rotation field one under ℓ̂ (c² = ℓ̂/ρI across the tube). A rigid
    // body at the free end (mass m, moment of inertia I_b across the tube)
    // makes the first modes sin(β s/L) with β tan β = ρAL/m and ρIL/I_b, and
    // ω = β c/L. Released from those shapes together (no damping), the tip
    // crosses zero at (k + ½)π/ω: within Newmark's period error (ω dt)²/12,
    // and within 1e-6 of the trapezoidal rule's own (2/dt) atan(ω dt/2).
    // Both step forms (β = ½ exactly runs the increment form, β2 = ½ + 1e-12
    // the acceleration form), body/tube ratios 1e-3, 1 and 1e3 at one dt; the
    // energy never grows over 10⁴ steps.
    use crate::DofVector;
    let p = undamped();
    let (l, nelt) = (p.length, 16);
    let string = |stiffness: f64, inertia: f64| (stiffness / inertia).sqrt();
    let c_pos = string(p.stiffness, p.density * p.area());
    let c_rot = string(p.twist_stiffness, p.density * p.second_moment());
    let dt = 1e-2;
    for beta2 in [0.5, 0.5 + 1e-12] {
        for ratio in [1e-3, 1.0, 1e3] {
            let mut cfg = TubeConfig::paper_benchmark(nelt);
            cfg.params = p;
            cfg.newmark = Newmark {
                dt,
                beta1: 0.5,
                beta2,
            };
            let mut tube = PaperTube::new(cfg).unwrap();
            let (m_tube, i_tube) = (p.density * p.area() * l, p.density * p.second_moment() * l);
            tube.add_node_inertia(nelt, ratio * m_tube, ratio * i_tube, 0.0)
                .unwrap();
            let beta = crate::testing::end_mass_beta(1.0 / ratio);
            let (h, amp) = (l / nelt as f64, 1e-3);
            let k = beta / l;
            let mode = |s: f64| {
                [
                    amp * (k * s).sin(),
                    amp * k * (k * s).cos() * h,
                    -amp * k * k * (k * s).sin() * h * h,
                ]
            };
            let mut x = DofVector::zeros(nelt);
            for j in 0..=nelt {
                let m = mode(j as f64 * h);
                for r in 0..3 {
                    // Position along y, rotation about the rest frame's y (across).
                    x.position[3 * j + r] = [0.0, m[r], 0.0];
                    x.rotation[3 * j + r] = [0.0, m[r], 0.0];
                }
            }
            tube.set_state(&x, &DofVector::zeros(nelt)).unwrap();
            let e0 = tube.total_energy();
            for (field, c) in [(Field::Position, c_pos), (Field::Rotation, c_rot)] {
                let omega = beta * c / l;
                let mut run = tube.clone();
                let tip = |t: &PaperTube| t.node_dofs(field, nelt).unwrap().value.y;
                let (mut prev, mut t_prev) = (tip(&run), 0.0);
                let mut crossings = Vec::new();
                let mut steps = 0;
                while crossings.len() < 4 && steps < 200_000 {
                    run.step().unwrap();
                    steps += 1;
                    let (now, t) = (tip(&run), run.time());
                    if prev.signum() != now.signum() && now != 0.0 {
                        crossings.push(t_prev + (t - t_prev) * prev / (prev - now));
                    }
                    if steps <= 10_000 {
                        assert!(
                            run.total_energy() <= e0 * (1.0 + 1e-9),
                            "{field:?} ratio {ratio}: energy grew"
                        );
                    }
                    (prev, t_prev) = (now, t);
                }
                let half: Vec<f64> = crossings.windows(2).map(|w| w[1] - w[0]).collect();
                let measured =
                    std::f64::consts::PI / (half.iter().sum::<f64>() / half.len() as f64);
                let discrete = 2.0 / dt * (omega * dt / 2.0).atan();
                eprintln!(
                    "β2 {beta2}, {field:?}, body/tube {ratio}: ω {omega:.5} rad/s, measured {:+.1e} from ω, {:+.1e} from the trapezoidal ω",
                    (measured - omega) / omega,
                    (measured - discrete) / discrete
                );
                assert!(((measured - omega) / omega).abs() < (omega * dt).powi(2) / 12.0 + 1e-6);
                assert!(
                    ((measured - discrete) / discrete).abs() < 1e-6,
                    "{field:?} ratio {ratio}"
                );
            }
        }
    }
}

#[test]
fn lumped_inertia_is_rejected_when_bad_and_survives_new_supports() {
    let mut tube = benchmark(4);
    assert!(matches!(
        tube.add_node_inertia(5, 1.0, 0.0, 0.0),
        Err(TubeError::NodeOutOfRange { .. })
    ));
    assert!(tube.add_node_inertia(4, f64::NAN, 0.0, 0.0).is_err());
    assert!(tube.add_node_inertia(4, -1.0, 0.0, 0.0).is_err());
    tube.add_node_inertia(4, 2.0, 0.0, 0.0).unwrap();
    let with = tube.total_energy();
    assert_eq!(with, 0.0);
    // Kinetic energy counts the body: give node 4 a velocity and compare.
    let mut v = crate::DofVector::zeros(4);
    v.position[12] = [1.0, 0.0, 0.0];
    let x = crate::DofVector::zeros(4);
    tube.set_state(&x, &v).unwrap();
    let e_with = tube.energies().kinetic_position;
    tube.set_supports(vec![Support::paper_clamp(0)]).unwrap();
    tube.set_state(&x, &v).unwrap();
    assert_eq!(
        tube.energies().kinetic_position,
        e_with,
        "the body survives set_supports"
    );
    tube.add_node_inertia(4, -2.0, 0.0, 0.0).unwrap();
    tube.set_state(&x, &v).unwrap();
    let e_without = tube.energies().kinetic_position;
    assert!(
        (e_with - e_without - 0.5 * 2.0).abs() < 1e-12,
        "{e_with} {e_without}"
    );
}

/// Every state row and velocity as bits (for all-or-nothing checks).
fn state_bits(t: &PaperTube) -> Vec<u64> {
    [&t.pos, &t.rot]
        .iter()
        .flat_map(|b| [&b.x, &b.v])
        .flat_map(|rows| rows.iter().flatten().map(|v| v.to_bits()))
        .chain([t.time.to_bits(), t.steps])
        .collect()
}

#[test]
fn a_step_that_would_leave_any_row_non_finite_fails_and_changes_nothing() {
    // An infinite load in one middle row of either block (the public
    // setters refuse one; a corrupted row stands for any overflow), in both
    // Newmark forms: the step fails as diverged and the state is bit for
    // bit the state before it; a good step after that goes on as a twin's.
    for newmark in [
        Newmark::average_acceleration(0.005),
        Newmark {
            dt: 0.005,
            beta1: 0.6,
            beta2: 0.7,
        },
    ] {
        for rotation in [false, true] {
            let mut cfg = TubeConfig::paper_benchmark(16);
            cfg.newmark = newmark;
            let mut tube = PaperTube::new(cfg).unwrap();
            tube.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
            for _ in 0..3 {
                tube.step().unwrap();
            }
            let twin = tube.clone();
            let before = state_bits(&tube);
            let block = if rotation {
                &mut tube.rot
            } else {
                &mut tube.pos
            };
            let saved = block.load[20];
            block.load[20] = [f64::INFINITY, 0.0, 0.0, 0.0];
            block.active = true;
            assert!(matches!(tube.step(), Err(TubeError::Diverged { step: 4 })));
            assert_eq!(
                state_bits(&tube),
                before,
                "{newmark:?}, rotation {rotation}"
            );
            let block = if rotation {
                &mut tube.rot
            } else {
                &mut tube.pos
            };
            block.load[20] = saved;
            let mut twin = twin;
            tube.step().unwrap();
            twin.step().unwrap();
            assert_eq!(state_bits(&tube), state_bits(&twin));
        }
    }
}
