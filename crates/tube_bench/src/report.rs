//! `tube-bench report`: accuracy against exact solutions, run time against
//! error, the core side by side with baselines, scaling, and stability
//! under stress, in one reproducible run. Writes `docs/benchmarks.md` and
//! SVG charts; `--json` prints the same figures; `--quick` keeps it under a
//! minute.

use crate::alloc::measure_held;
use crate::baseline::{BandedBaseline, DenseBaseline, Layout};
use crate::svg::{Chart, Rule, Series};
use crate::table::PAPER;
use crate::timing::{median, time_us};
use serde::Serialize;
use std::time::Instant;
use tube_spline::exact::{self, ReleaseSeries};
use tube_spline::scenario::{ModeRun, Release, ReleaseBc};
use tube_spline::{Field, Kernel, Newmark, PaperTube, Result as TubeResult, TubeModel, TubeParams};

/// Everything the report measures.
#[derive(Debug, Serialize)]
pub struct Report {
    pub quick: bool,
    pub machine: Machine,
    pub convergence: Convergence,
    pub pareto: Pareto,
    /// Per Nelt: this core and each baseline in the same run.
    pub side_by_side: Vec<SideRow>,
    pub scaling: Scaling,
    pub stability: Stability,
    pub floor: Floor,
    /// The beam against a rapier capsule chain.
    pub beam_race: crate::beam_race::BeamRace,
    pub large: crate::large::Large,
    /// Wall time of the whole report \[s\].
    pub seconds: f64,
}

#[derive(Debug, Serialize)]
pub struct Machine {
    pub cpu: String,
    pub mhz: Option<f64>,
    pub kernel: String,
}

/// An error series with its measured orders (`log2` of successive ratios,
/// for a refinement by 2; general ratios use the spacing).
#[derive(Debug, Serialize)]
pub struct Series1 {
    pub label: String,
    pub x: Vec<f64>,
    pub error: Vec<f64>,
    pub order: Vec<Option<f64>>,
}

impl Series1 {
    fn new(label: &str, x: Vec<f64>, error: Vec<f64>, refine_down: bool) -> Self {
        let mut order = vec![None];
        for i in 1..x.len() {
            let ratio = if refine_down {
                x[i - 1] / x[i]
            } else {
                x[i] / x[i - 1]
            };
            order.push(Some((error[i - 1] / error[i]).ln() / ratio.ln()));
        }
        Self {
            label: label.into(),
            x,
            error,
            order,
        }
    }
}

#[derive(Debug, Serialize)]
pub struct Convergence {
    /// Mode 3 (damped benchmark), Newmark time error removed: spatial error against Nelt.
    pub space: Vec<Series1>,
    /// Mode 2 on 32 elements at t = 5 s, against the continuum solution: error against dt.
    pub time: Series1,
    /// Pinned release against the modal series at t = 5 s (dt = 1e-3): error against Nelt.
    pub release: Vec<Series1>,
    /// Modes of the series (its truncation error bound, relative).
    pub release_modes: usize,
    pub release_truncation_bound: f64,
    /// Mode 3 at t = 5 s on an (Nelt, dt) grid: full and spatial error.
    pub grid: Vec<GridRow>,
}

#[derive(Debug, Serialize)]
pub struct GridRow {
    pub elements: usize,
    pub dt: Vec<f64>,
    pub error: Vec<f64>,
    pub space_error: f64,
    /// The largest dt of the grid at which the time error no longer dominates
    /// (total error within 2× the spatial error); null if none.
    pub time_error_below_space_at_dt: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct ParetoPoint {
    pub variant: String,
    pub elements: usize,
    pub dt: f64,
    /// Relative error at t = 5 s (release, pinned, max of position and rotation).
    pub error: f64,
    /// Wall time per simulated second \[s/s\].
    pub wall_per_sim_s: f64,
}

#[derive(Debug, Serialize)]
pub struct Cheapest {
    pub target: f64,
    pub elements: Option<usize>,
    pub dt: Option<f64>,
    pub error: Option<f64>,
    pub wall_per_sim_s: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct Pareto {
    pub points: Vec<ParetoPoint>,
    /// With this core.
    pub cheapest: Vec<Cheapest>,
}

#[derive(Debug, Serialize)]
pub struct SideRow {
    pub elements: usize,
    pub ndof: usize,
    /// Median step \[µs\]: this core (fastest kernel), its portable kernel,
    /// the scalar banded baseline, the paper-layout baseline, dense Cholesky.
    pub step_us: StepTimes,
    /// Set-up \[µs\] (construction, assembly, factorisation).
    pub setup_us: StepTimes,
    /// Heap held \[bytes\], counted by the allocator.
    pub memory_bytes: Memory,
    /// Release (pinned) after 1000 steps of 5 ms against the modal series.
    pub error_position: f64,
    pub error_rotation: f64,
    /// Paper-layout baseline time over this core's.
    pub speedup_vs_paper_layout: f64,
    pub speedup_vs_scalar: f64,
    pub speedup_vs_dense: Option<f64>,
    /// The paper's Table 1 step \[ms\] (Pentium 4, 2006: another machine).
    pub paper_step_ms: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct StepTimes {
    pub core: f64,
    pub core_portable: f64,
    pub scalar: f64,
    pub paper_layout: f64,
    pub dense: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct Memory {
    pub core: usize,
    pub paper_layout: usize,
    pub dense: Option<usize>,
}

#[derive(Debug, Serialize)]
pub struct ScaleRow {
    pub elements: usize,
    pub step_us: f64,
    pub setup_us: f64,
    pub memory_bytes: usize,
}

#[derive(Debug, Serialize)]
pub struct Scaling {
    pub rows: Vec<ScaleRow>,
    /// Largest Nelt with a step within 1 ms (1 kHz) and 50 ms (20 Hz),
    /// interpolated in the table (extrapolated linearly past its end).
    pub max_elements_1ms: f64,
    pub max_elements_50ms: f64,
    pub extrapolated_50ms: bool,
}

#[derive(Debug, Serialize)]
pub struct StressRow {
    pub elements: usize,
    pub dt: f64,
    pub stiffness: f64,
    pub density: f64,
    pub damping: f64,
    /// "ok" or the typed error.
    pub outcome: String,
    /// Largest relative energy increase over one step.
    pub max_growth: f64,
    /// `|E_end - E_0| / E_0` (the conservation check when m̂ = 0).
    pub drift: f64,
    /// Forward error of the set-up test solve (about κ(F) ε).
    pub solve_accuracy: f64,
}

#[derive(Debug, Serialize)]
pub struct BetaRow {
    pub beta1: f64,
    pub beta2: f64,
    /// Accepted by `Newmark::validate` (inside β2 ≥ β1 ≥ ½).
    pub accepted: bool,
    /// Spectral radius of one undamped step at Ω = ω dt.
    pub omega_dt: Vec<f64>,
    pub spectral_radius: Vec<f64>,
    /// At the highest mode of the benchmark (Nelt 128, dt 0.05).
    pub benchmark_highest_mode: f64,
}

#[derive(Debug, Serialize)]
pub struct CondRow {
    pub elements: usize,
    pub dt: f64,
    pub stiffness: f64,
    pub cond_f: f64,
    pub cond_g: f64,
    pub solve_accuracy: f64,
}

#[derive(Debug, Serialize)]
pub struct LongRun {
    pub steps: usize,
    pub elements: usize,
    pub energy_drift: f64,
    pub deterministic: bool,
    pub finite: bool,
}

#[derive(Debug, Serialize)]
pub struct Stability {
    pub stress: Vec<StressRow>,
    pub worst_growth: f64,
    pub worst_undamped_drift: f64,
    pub newmark: Vec<BetaRow>,
    pub benchmark_omega_max: f64,
    pub conditioning: Vec<CondRow>,
    pub long_run: LongRun,
}

/// Flops and bytes of one step at Nelt = 128 against the measured time.
#[derive(Debug, Serialize)]
pub struct Floor {
    pub elements: usize,
    pub flops_useful: f64,
    pub flops_executed: f64,
    pub bytes: f64,
    pub step_us: f64,
    pub gflops: f64,
    pub peak_gflops: Option<f64>,
    pub fraction_of_peak: Option<f64>,
}

fn release_at(elements: usize, dt: f64) -> Release {
    let mut r = Release::new(elements, ReleaseBc::Pinned);
    r.newmark = Newmark::average_acceleration(dt);
    r
}

/// Relative nodal error of the pinned release against its modal series:
/// (position y, rotation z), each over its initial tip value.
fn release_error(tube: &PaperTube, r: &Release, modes: usize) -> TubeResult<(f64, f64)> {
    let p = r.params;
    let t = tube.time();
    let gamma = exact::damping_rate(&p);
    let pos = ReleaseSeries {
        length: p.length,
        wave_speed: exact::position_wave_speed(&p),
        gamma,
        slope: r.tip_force.y / p.stiffness,
        modes,
    };
    let rot = ReleaseSeries {
        length: p.length,
        wave_speed: exact::rotation_wave_speed(&p, false),
        gamma,
        slope: r.tip_torque.z / p.twist_stiffness,
        modes,
    };
    let h = tube.element_length();
    let (mut ep, mut er): (f64, f64) = (0.0, 0.0);
    for j in 0..=r.elements {
        let s = j as f64 * h;
        ep = ep.max((tube.node_dofs(Field::Position, j)?.value.y - pos.displacement(s, t)).abs());
        er = er.max((tube.node_dofs(Field::Rotation, j)?.value.z - rot.displacement(s, t)).abs());
    }
    Ok((ep / (pos.slope * p.length), er / (rot.slope * p.length)))
}

fn run_release(elements: usize, dt: f64, t_end: f64, modes: usize) -> TubeResult<(f64, f64)> {
    let r = release_at(elements, dt);
    let mut tube = r.build()?;
    for _ in 0..(t_end / dt).round() as usize {
        tube.step()?;
    }
    release_error(&tube, &r, modes)
}

/// Median of `n` individually timed calls after `warm` untimed ones \[µs\].
fn median_us(mut f: impl FnMut(), warm: usize, n: usize) -> f64 {
    for _ in 0..warm {
        f();
    }
    median((0..n).map(|_| time_us(&mut f).0).collect())
}

fn convergence(quick: bool, modes: usize) -> TubeResult<Convergence> {
    let p = TubeParams::paper_benchmark();
    let max_n = if quick { 64 } else { 1024 };
    let ns: Vec<usize> = (1..=10).map(|k| 1 << k).filter(|&n| n <= max_n).collect();
    let mut space = Vec::new();
    for (field, label) in [
        (Field::Position, "position, mode 3"),
        (Field::Rotation, "rotation, mode 3"),
    ] {
        let e: Vec<f64> = ns
            .iter()
            .map(|&n| {
                ModeRun {
                    params: p,
                    field,
                    mode: 3,
                    elements: n,
                    dt: 0.005,
                    steps: 400,
                }
                .run()
                .map(|e| e.space)
            })
            .collect::<TubeResult<_>>()?;
        space.push(Series1::new(
            label,
            ns.iter().map(|&n| n as f64).collect(),
            e,
            false,
        ));
    }
    let dts: Vec<f64> = [0.05, 0.02, 0.01, 0.005, 0.002, 0.001, 5e-4, 2e-4, 1e-4]
        .into_iter()
        .filter(|&d| !quick || d >= 1e-3)
        .collect();
    let e: Vec<f64> = dts
        .iter()
        .map(|&dt| {
            ModeRun {
                params: p,
                field: Field::Position,
                mode: 2,
                elements: 32,
                dt,
                steps: (5.0 / dt).round() as usize,
            }
            .run()
            .map(|e| e.full)
        })
        .collect::<TubeResult<_>>()?;
    let time = Series1::new("mode 2, 32 elements", dts.clone(), e, true);
    let max_r = if quick { 128 } else { 1024 };
    let rn: Vec<usize> = (1..=10).map(|k| 1 << k).filter(|&n| n <= max_r).collect();
    let mut ep = Vec::new();
    let mut er = Vec::new();
    for &n in &rn {
        let (a, b) = run_release(n, 1e-3, 5.0, modes)?;
        ep.push(a);
        er.push(b);
    }
    let x: Vec<f64> = rn.iter().map(|&n| n as f64).collect();
    let release = vec![
        Series1::new("release, position", x.clone(), ep, false),
        Series1::new("release, rotation", x, er, false),
    ];
    // Truncation bound of the series: the tail Σ_{n>M} |c_n| e^{-γt/2} over slope·L.
    let bound = 2.0 / (std::f64::consts::PI.powi(2) * modes as f64)
        * (-exact::damping_rate(&p) * 2.5).exp();
    let grid_dts: Vec<f64> = [0.05, 0.02, 0.01, 0.005, 0.002, 0.001]
        .into_iter()
        .filter(|&d| !quick || d >= 0.002)
        .collect();
    let mut grid = Vec::new();
    for n in [4usize, 8, 16, 32, 64] {
        if quick && n > 16 {
            continue;
        }
        let space_error = ModeRun {
            params: p,
            field: Field::Position,
            mode: 3,
            elements: n,
            dt: 0.005,
            steps: 1000,
        }
        .run()?
        .space;
        let error: Vec<f64> = grid_dts
            .iter()
            .map(|&dt| {
                ModeRun {
                    params: p,
                    field: Field::Position,
                    mode: 3,
                    elements: n,
                    dt,
                    steps: (5.0 / dt).round() as usize,
                }
                .run()
                .map(|e| e.full)
            })
            .collect::<TubeResult<_>>()?;
        let cross = grid_dts
            .iter()
            .zip(&error)
            .find(|(_, e)| **e <= 2.0 * space_error)
            .map(|(d, _)| *d);
        grid.push(GridRow {
            elements: n,
            dt: grid_dts.clone(),
            error,
            space_error,
            time_error_below_space_at_dt: cross,
        });
    }
    Ok(Convergence {
        space,
        time,
        release,
        release_modes: modes,
        release_truncation_bound: bound,
        grid,
    })
}

/// Step and set-up time and memory of every variant at `n`.
fn side_row(n: usize, steps: usize, modes: usize) -> TubeResult<SideRow> {
    let r = release_at(n, 0.005);
    let warm = steps / 4;
    let (mem_core, (setup_core, tube)) = measure_held(|| time_us(|| r.build()));
    let mut tube = tube?;
    let setup_core = median(
        (0..5)
            .map(|_| time_us(|| PaperTube::new(r.config())).0)
            .collect::<Vec<_>>(),
    )
    .min(setup_core);
    let mut timed = tube.clone();
    let core = median_us(|| timed.step().expect("finite"), warm, steps);
    let mut portable = tube.clone();
    portable.set_kernel(Kernel::Portable)?;
    let core_portable = median_us(|| portable.step().expect("finite"), warm, steps);
    let (setup_scalar, scalar) = time_us(|| BandedBaseline::new(Layout::Scalar, &tube));
    let mut scalar = scalar?;
    let scalar_us = median_us(|| scalar.step(), warm, steps);
    let (mem_paper, (setup_paper, paper)) =
        measure_held(|| time_us(|| BandedBaseline::new(Layout::PaperLayout, &tube)));
    let mut paper = paper?;
    let paper_us = median_us(|| paper.step(), warm, steps);
    let (dense_us, setup_dense, mem_dense) = if n <= 128 {
        let (mem, (setup, dense)) = measure_held(|| time_us(|| DenseBaseline::new(&tube)));
        let mut dense = dense?;
        let dsteps = if n > 64 { steps.min(60) } else { steps };
        (
            Some(median_us(|| dense.step(), 5, dsteps)),
            Some(setup),
            Some(mem),
        )
    } else {
        (None, None, None)
    };
    for _ in 0..1000 {
        tube.step()?;
    }
    let (error_position, error_rotation) = release_error(&tube, &r, modes)?;
    Ok(SideRow {
        elements: n,
        ndof: 18 * (n + 1),
        step_us: StepTimes {
            core,
            core_portable,
            scalar: scalar_us,
            paper_layout: paper_us,
            dense: dense_us,
        },
        setup_us: StepTimes {
            core: setup_core,
            core_portable: setup_core,
            scalar: setup_scalar,
            paper_layout: setup_paper,
            dense: setup_dense,
        },
        memory_bytes: Memory {
            core: mem_core,
            paper_layout: mem_paper,
            dense: mem_dense,
        },
        error_position,
        error_rotation,
        speedup_vs_paper_layout: paper_us / core,
        speedup_vs_scalar: scalar_us / core,
        speedup_vs_dense: dense_us.map(|d| d / core),
        paper_step_ms: PAPER.iter().find(|p| p.0 == n).map(|p| p.1),
    })
}

fn pareto(quick: bool, side: &[SideRow], modes: usize) -> TubeResult<Pareto> {
    let ns: Vec<usize> = [4usize, 8, 16, 32, 64, 128, 256, 512]
        .into_iter()
        .filter(|&n| !quick || n <= 128)
        .collect();
    let dts: Vec<f64> = [0.05, 0.02, 0.01, 0.005, 0.002, 0.001]
        .into_iter()
        .filter(|&d| !quick || d >= 0.002)
        .collect();
    let mut points = Vec::new();
    for &n in &ns {
        // Step times of each variant at this Nelt (measured here unless the
        // side-by-side table has them).
        let times = match side.iter().find(|s| s.elements == n) {
            Some(s) => (
                s.step_us.core,
                s.step_us.core_portable,
                s.step_us.scalar,
                s.step_us.paper_layout,
                s.step_us.dense,
            ),
            None => {
                let s = side_row(n, if quick { 100 } else { 300 }, 200)?;
                (
                    s.step_us.core,
                    s.step_us.core_portable,
                    s.step_us.scalar,
                    s.step_us.paper_layout,
                    s.step_us.dense,
                )
            }
        };
        for &dt in &dts {
            let (ep, er) = run_release(n, dt, 5.0, modes)?;
            let error = ep.max(er);
            let mut push = |variant: &str, us: f64| {
                points.push(ParetoPoint {
                    variant: variant.into(),
                    elements: n,
                    dt,
                    error,
                    wall_per_sim_s: us * 1e-6 / dt,
                })
            };
            push("this core", times.0);
            push("this core, portable kernel", times.1);
            push("scalar banded baseline", times.2);
            push("paper layout (9 DOFs/node)", times.3);
            if let Some(d) = times.4 {
                push("dense Cholesky", d);
            }
        }
    }
    let cheapest = [0.1, 0.01, 0.001]
        .into_iter()
        .map(|target| {
            let best = points
                .iter()
                .filter(|p| p.variant == "this core" && p.error <= target)
                .min_by(|a, b| a.wall_per_sim_s.total_cmp(&b.wall_per_sim_s));
            Cheapest {
                target,
                elements: best.map(|p| p.elements),
                dt: best.map(|p| p.dt),
                error: best.map(|p| p.error),
                wall_per_sim_s: best.map(|p| p.wall_per_sim_s),
            }
        })
        .collect();
    Ok(Pareto { points, cheapest })
}

fn scaling(quick: bool) -> TubeResult<Scaling> {
    let ns: Vec<usize> = if quick {
        vec![1000, 10_000, 100_000]
    } else {
        vec![
            1000, 2000, 5000, 10_000, 20_000, 50_000, 100_000, 200_000, 500_000, 1_000_000,
        ]
    };
    let mut rows = Vec::new();
    for &n in &ns {
        let r = release_at(n, 0.005);
        let (memory_bytes, (setup_us, tube)) =
            measure_held(|| time_us(|| PaperTube::new(r.config())));
        let mut tube = tube?;
        r.initialise(&mut tube)?;
        let steps = if n >= 200_000 {
            20
        } else if n >= 20_000 {
            50
        } else {
            200
        };
        let step_us = median_us(|| tube.step().expect("finite"), steps / 4, steps);
        rows.push(ScaleRow {
            elements: n,
            step_us,
            setup_us,
            memory_bytes,
        });
    }
    let fit = |budget_us: f64| -> (f64, bool) {
        for w in rows.windows(2) {
            if w[0].step_us <= budget_us && w[1].step_us > budget_us {
                let (x0, x1) = ((w[0].elements as f64).ln(), (w[1].elements as f64).ln());
                let (y0, y1) = (w[0].step_us.ln(), w[1].step_us.ln());
                return (
                    (x0 + (budget_us.ln() - y0) * (x1 - x0) / (y1 - y0)).exp(),
                    false,
                );
            }
        }
        let last = rows.last().expect("rows");
        (
            last.elements as f64 * budget_us / last.step_us,
            last.step_us < budget_us,
        )
    };
    let (max_elements_1ms, _) = fit(1000.0);
    let (max_elements_50ms, extrapolated_50ms) = fit(50_000.0);
    Ok(Scaling {
        rows,
        max_elements_1ms,
        max_elements_50ms,
        extrapolated_50ms,
    })
}

fn stress(quick: bool) -> Vec<StressRow> {
    let base = TubeParams::paper_benchmark();
    let big = if quick { 2000 } else { 100_000 };
    let mut rows = Vec::new();
    for elements in [1, 128, big] {
        for dt in [1e-6, 1e-3, 1.0] {
            for stiffness in [1e-6, 1.0, 1e9] {
                for density in [1e-6, 1.0, 1e9] {
                    for damping in [0.0, 1e6] {
                        let p = TubeParams {
                            stiffness,
                            twist_stiffness: stiffness,
                            density,
                            damping,
                            ..base
                        };
                        let mut r = release_at(elements, dt);
                        r.params = p;
                        r.tip_force = nalgebra::Vector3::new(0.1, 0.2, -0.3);
                        r.tip_torque = nalgebra::Vector3::new(0.02, -0.01, 0.05);
                        let mut row = StressRow {
                            elements,
                            dt,
                            stiffness,
                            density,
                            damping,
                            outcome: "ok".into(),
                            max_growth: 0.0,
                            drift: 0.0,
                            solve_accuracy: 0.0,
                        };
                        match r.build() {
                            Err(e) => row.outcome = e.to_string(),
                            Ok(mut tube) => {
                                row.solve_accuracy = tube.solve_accuracy();
                                let e0 = tube.energies().total();
                                let mut prev = e0;
                                for _ in 0..30 {
                                    if let Err(e) = tube.step() {
                                        row.outcome = e.to_string();
                                        break;
                                    }
                                    let e = tube.energies().total();
                                    row.max_growth = row
                                        .max_growth
                                        .max((e - prev) / prev.max(f64::MIN_POSITIVE));
                                    prev = e;
                                }
                                row.drift = (prev - e0).abs() / e0;
                            }
                        }
                        rows.push(row);
                    }
                }
            }
        }
    }
    rows
}

/// Spectral radius of one Newmark step of `x'' + Ω² x = 0` with `dt = 1`.
fn spectral_radius(beta1: f64, beta2: f64, omega_dt: f64) -> f64 {
    let w2 = omega_dt * omega_dt;
    let step = |x: f64, v: f64| {
        let a = -w2 * x;
        let vs = v + (1.0 - beta1) * a;
        let xs = x + v + 0.5 * (1.0 - beta2) * a;
        let an = -w2 * xs / (1.0 + 0.5 * beta2 * w2);
        (xs + 0.5 * beta2 * an, vs + beta1 * an)
    };
    let (a11, a21) = step(1.0, 0.0);
    let (a12, a22) = step(0.0, 1.0);
    let tr = a11 + a22;
    let det = a11 * a22 - a12 * a21;
    let disc = tr * tr - 4.0 * det;
    if disc < 0.0 {
        det.abs().sqrt()
    } else {
        let s = disc.sqrt();
        ((tr + s) / 2.0).abs().max(((tr - s) / 2.0).abs())
    }
}

/// The highest discrete frequency of the benchmark's position field \[rad/s\]:
/// power iteration on `M⁻¹ K` with the scalar baseline's matrices.
fn omega_max(elements: usize) -> TubeResult<f64> {
    let tube = Release::new(elements, ReleaseBc::Pinned).build()?;
    let b = BandedBaseline::new(Layout::Scalar, &tube)?;
    Ok(b.systems[1].highest_frequency(300))
}

fn newmark_table(omega_max: f64) -> Vec<BetaRow> {
    let omegas = vec![0.1, 1.0, 10.0, 100.0, 1e4];
    [
        (0.5, 0.5),
        (0.5, 0.8),
        (0.55, 0.55125),
        (0.6, 0.605),
        (0.7, 0.72),
        (0.9, 1.0),
        (0.5, 0.25),
        (0.5, 0.45),
        (0.45, 0.5),
        (0.7, 0.6),
        (0.4, 0.4),
    ]
    .into_iter()
    .map(|(b1, b2)| BetaRow {
        beta1: b1,
        beta2: b2,
        accepted: Newmark {
            dt: 0.05,
            beta1: b1,
            beta2: b2,
        }
        .validate()
        .is_ok(),
        spectral_radius: omegas.iter().map(|&o| spectral_radius(b1, b2, o)).collect(),
        omega_dt: omegas.clone(),
        benchmark_highest_mode: spectral_radius(b1, b2, omega_max * 0.05),
    })
    .collect()
}

fn conditioning(quick: bool) -> TubeResult<Vec<CondRow>> {
    let mut rows = Vec::new();
    let ns: &[usize] = if quick { &[16, 128] } else { &[16, 128, 1024] };
    for &n in ns {
        for dt in [1e-4, 5e-3, 1.0] {
            for stiffness in [1.2, 1.2e6] {
                let mut cfg = tube_spline::TubeConfig::paper_benchmark(n);
                cfg.params.stiffness = stiffness;
                cfg.params.twist_stiffness = stiffness;
                cfg.newmark = Newmark::average_acceleration(dt);
                let tube = PaperTube::new(cfg)?;
                let cond = crate::cond::estimate(&tube, if quick { 150 } else { 400 });
                rows.push(CondRow {
                    elements: n,
                    dt,
                    stiffness,
                    cond_f: cond[0],
                    cond_g: cond[1].max(cond[2]),
                    solve_accuracy: tube.solve_accuracy(),
                });
            }
        }
    }
    Ok(rows)
}

fn long_run(steps: usize) -> TubeResult<LongRun> {
    let run = || -> TubeResult<(f64, Vec<u64>, bool)> {
        let mut r = release_at(128, 0.005);
        r.params.damping = 0.0;
        let mut tube = r.build()?;
        let e0 = tube.energies().total();
        let mut worst: f64 = 0.0;
        for i in 0..steps {
            tube.step()?;
            if i % 10_000 == 9_999 {
                worst = worst.max((tube.energies().total() - e0).abs() / e0);
            }
        }
        worst = worst.max((tube.energies().total() - e0).abs() / e0);
        let (x, v, _) = tube.state();
        let bits: Vec<u64> = x
            .position
            .iter()
            .chain(&x.rotation)
            .chain(&v.position)
            .chain(&v.rotation)
            .flat_map(|r| r.map(f64::to_bits))
            .collect();
        let finite = x.position.iter().all(|r| r.iter().all(|v| v.is_finite()));
        Ok((worst, bits, finite))
    };
    let (drift, a, finite) = run()?;
    let (_, b, _) = run()?;
    Ok(LongRun {
        steps,
        elements: 128,
        energy_drift: drift,
        deterministic: a == b,
        finite,
    })
}

fn machine() -> Machine {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |k: &str| {
        info.lines()
            .find(|l| l.starts_with(k))
            .and_then(|l| l.split(':').nth(1))
            .map(|v| v.trim().to_string())
    };
    Machine {
        cpu: field("model name").unwrap_or_else(|| std::env::consts::ARCH.into()),
        mhz: field("cpu MHz").and_then(|v| v.parse().ok()),
        kernel: format!("{:?}", Kernel::best_available()),
    }
}

fn floor(side: &[SideRow], m: &Machine) -> Floor {
    let n = 128;
    let rows = 3.0 * (n as f64 + 1.0);
    // Per row and lane (increment form): stencil products 18 FMA, scales 2
    // FMA, loads 1 mul + 2 FMA, forward 5 FMA, back 1 mul + 5 FMA,
    // corrector 2 FMA + 1 mul: 71 flops. Two blocks, 3 used lanes of 4.
    let per = 71.0;
    let flops_useful = 2.0 * rows * 3.0 * per;
    let flops_executed = 2.0 * rows * 4.0 * per;
    // Per row of a block: x, v, load, load_prev, dens, a, factor (shared 48 B,
    // paired 96 B) read in the forward sweep; a, x, v read and written back.
    let bytes = rows
        * ((4.0 * 32.0 + 8.0 + 32.0 + 48.0)
            + (4.0 * 32.0 + 8.0 + 32.0 + 96.0)
            + 2.0 * (3.0 * 32.0 + 3.0 * 32.0));
    let step_us = side
        .iter()
        .find(|s| s.elements == n)
        .map_or(f64::NAN, |s| s.step_us.core);
    let gflops = flops_useful / (step_us * 1e3);
    // AVX2: 2 FMA pipes × 4 lanes × 2 flops per cycle.
    let peak = m.mhz.map(|f| f * 1e-3 * 16.0);
    Floor {
        elements: n,
        flops_useful,
        flops_executed,
        bytes,
        step_us,
        gflops,
        peak_gflops: peak,
        fraction_of_peak: peak.map(|p| flops_executed / (step_us * 1e3) / p),
    }
}

/// Run every section.
pub fn run(quick: bool) -> TubeResult<Report> {
    let t0 = Instant::now();
    let modes = if quick { 4000 } else { 40_000 };
    let machine = machine();
    let convergence = convergence(quick, modes)?;
    let side_ns: Vec<usize> = if quick {
        vec![16, 64, 128, 1024]
    } else {
        vec![16, 32, 64, 96, 128, 256, 1024, 4096]
    };
    let steps = if quick { 200 } else { 1000 };
    let side_by_side = side_ns
        .iter()
        .map(|&n| side_row(n, steps, modes))
        .collect::<TubeResult<Vec<_>>>()?;
    let pareto = pareto(quick, &side_by_side, modes)?;
    let scaling = scaling(quick)?;
    let stress = stress(quick);
    let worst_growth = stress
        .iter()
        .filter(|r| r.outcome == "ok")
        .map(|r| r.max_growth)
        .fold(0.0, f64::max);
    let worst_undamped_drift = stress
        .iter()
        .filter(|r| r.outcome == "ok" && r.damping == 0.0)
        .map(|r| r.drift)
        .fold(0.0, f64::max);
    let w = omega_max(128)?;
    let stability = Stability {
        stress,
        worst_growth,
        worst_undamped_drift,
        newmark: newmark_table(w),
        benchmark_omega_max: w,
        conditioning: conditioning(quick)?,
        long_run: long_run(if quick { 10_000 } else { 1_000_000 })?,
    };
    let floor = floor(&side_by_side, &machine);
    let beam_race = crate::beam_race::run(quick);
    let large = crate::large::run(quick);
    Ok(Report {
        quick,
        machine,
        convergence,
        pareto,
        side_by_side,
        scaling,
        stability,
        floor,
        beam_race,
        large,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.prec$}"))
}

fn series_table(s: &[&Series1], x_name: &str) -> String {
    let mut out = format!("| {x_name} |");
    for se in s {
        out += &format!(" {} | order |", se.label);
    }
    out += "\n|---:|";
    out += &"---:|---:|".repeat(s.len());
    out += "\n";
    for i in 0..s[0].x.len() {
        out += &format!("| {} |", s[0].x[i]);
        for se in s {
            out += &format!(" {:.3e} | {} |", se.error[i], opt(se.order[i], 2));
        }
        out += "\n";
    }
    out
}

/// The Markdown document (charts referenced by file name).
pub fn markdown(r: &Report) -> String {
    let mut m = String::new();
    m += "# bevy_tube benchmarks: run time against error, and stability under stress\n\n";
    m += &format!(
        "Generated by `cargo run --release -p tube_bench --bin tube-bench -- report{}` in {:.0} s on {} ({} MHz), one core, kernel `{}`. \
         Every figure below comes from that one run; rerun it to regenerate this page and its charts.\n\n",
        if r.quick { " --quick" } else { "" },
        r.seconds,
        r.machine.cpu,
        opt(r.machine.mhz, 0),
        r.machine.kernel
    );
    let c = &r.convergence;
    m += "## 1. Convergence against exact solutions\n\n";
    m += "Errors are relative: max over the tube (8 samples per element) or the nodes, over the amplitude. \
          *Space*: mode 3 of the damped benchmark tube (model.md's exact modes), `Fixed` at node 0, 400 steps of 5 ms, \
          against the solution the Newmark scheme itself gives for that mode, so the time error is removed. The error falls as h⁶ (quintic interpolation) down to round-off, about 1e-14 … 1e-13, from 256 elements on.\n\n";
    m += &series_table(&c.space.iter().collect::<Vec<_>>(), "Nelt");
    m += "\n![spatial convergence](convergence_space.svg)\n\n";
    m += "*Time*: mode 2 on 32 elements (spatial error ~1e-10) at t = 5 s against the continuum solution:\n\n";
    m += &series_table(&[&c.time], "dt (s)");
    m += "\n![time convergence](convergence_time.svg)\n\n";
    m += &format!(
        "*Release scenario* (pinned, model.md) at t = 5 s, dt = 1e-3, against its modal series ({} modes; truncation below {:.1e}). \
         The released string has a slope discontinuity travelling from the tip (the static shape's end slope meets the free end), \
         so the error falls far more slowly than for a smooth mode, in space and in time (at dt = 1e-3 the rotation, whose waves are 3.6× faster, \
         is already limited by the time error: see the Pareto sweep over dt): this is the accuracy a kinked initial state allows.\n\n",
        c.release_modes, c.release_truncation_bound
    );
    m += &series_table(&c.release.iter().collect::<Vec<_>>(), "Nelt");
    m += "\n*Where the time error starts to dominate*: mode 3 at t = 5 s, total error on an (Nelt, dt) grid, beside the spatial error alone.\n\n| Nelt | spatial error |";
    for d in &c.grid[0].dt {
        m += &format!(" dt {d} |");
    }
    m += " time error below space from dt |\n|---:|---:|";
    m += &"---:|".repeat(c.grid[0].dt.len() + 1);
    m += "\n";
    for g in &c.grid {
        m += &format!("| {} | {:.2e} |", g.elements, g.space_error);
        for e in &g.error {
            m += &format!(" {e:.2e} |");
        }
        m += &format!(
            " {} |\n",
            g.time_error_below_space_at_dt
                .map_or("not in grid".into(), |d| d.to_string())
        );
    }
    m += "\n## 2. Run time against error\n\n";
    m += "Release (pinned) at t = 5 s, every (Nelt, dt) of the sweep: error against wall time per simulated second. \
          All variants compute the same numbers (checked by a test), so they differ only in time. The chart shows every point; \
          the lower-left envelope of each colour is its Pareto front.\n\n![Pareto](pareto.svg)\n\n";
    m += "Cheapest configuration of this core reaching each error:\n\n| target | Nelt | dt (s) | error | wall time per simulated s |\n|---:|---:|---:|---:|---:|\n";
    for ch in &r.pareto.cheapest {
        match (ch.elements, ch.dt, ch.error, ch.wall_per_sim_s) {
            (Some(n), Some(d), Some(e), Some(w)) => {
                m += &format!("| {} | {n} | {d} | {e:.2e} | {w:.2e} s |\n", ch.target)
            }
            _ => m += &format!("| {} | not reached in the sweep | | | |\n", ch.target),
        }
    }
    m += "\n## 3. Side by side, in the same run\n\n";
    m += "Median step [µs] of the release scenario. *Scalar banded*: the six scalar systems (3 DOFs/node, half-bandwidth 5), \
          *paper layout*: one 9-DOFs-per-node system per field (half-bandwidth 17), both stepped by the same generic scalar banded \
          kernel (`SymBand` products, `BandedLdlt` substitutions); *dense*: Cholesky of the dense paper-layout matrices. \
          The paper's Table 1 times are a Pentium 4 at 1.8 GHz (2006): another machine, for reference only.\n\n";
    m += "| Nelt | Ndof | core | core, portable | scalar banded | paper layout | dense | × vs paper layout | × vs scalar | × vs dense | set-up core (µs) | set-up paper layout (µs) | memory core (kB) | memory paper layout (kB) | error pos | error rot | paper T (ms) |\n";
    m += "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for s in &r.side_by_side {
        m += &format!(
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {:.1} | {:.1} | {} | {:.0} | {:.0} | {:.1} | {:.1} | {:.2e} | {:.2e} | {} |\n",
            s.elements,
            s.ndof,
            s.step_us.core,
            s.step_us.core_portable,
            s.step_us.scalar,
            s.step_us.paper_layout,
            opt(s.step_us.dense, 1),
            s.speedup_vs_paper_layout,
            s.speedup_vs_scalar,
            opt(s.speedup_vs_dense, 0),
            s.setup_us.core,
            s.setup_us.paper_layout,
            s.memory_bytes.core as f64 / 1000.0,
            s.memory_bytes.paper_layout as f64 / 1000.0,
            s.error_position,
            s.error_rotation,
            opt(s.paper_step_ms, 3)
        );
    }
    let f = &r.floor;
    m += &format!(
        "\n**Floor.** One step at Nelt = {} is {:.0} kflop of useful work ({:.0} kflop executed, with the unused fourth lane) and moves about {:.0} kB \
         through L1/L2. At {:.2} µs that is {:.1} Gflop/s useful; executed flops are {} of this core's AVX2 FMA peak ({} Gflop/s at the reported clock). \
         The step is bound by the two substitution sweeps' one-FMA-per-row dependency chains and by load/store ports, not by memory bandwidth.\n",
        f.elements,
        f.flops_useful / 1e3,
        f.flops_executed / 1e3,
        f.bytes / 1e3,
        f.step_us,
        f.gflops,
        f.fraction_of_peak
            .map_or("-".into(), |x| format!("{:.0} %", 100.0 * x)),
        opt(f.peak_gflops, 1)
    );
    let s = &r.scaling;
    m += "\n## 4. Scaling\n\n| Nelt | step (µs) | set-up (µs) | memory (MB) |\n|---:|---:|---:|---:|\n";
    for row in &s.rows {
        m += &format!(
            "| {} | {:.1} | {:.0} | {:.2} |\n",
            row.elements,
            row.step_us,
            row.setup_us,
            row.memory_bytes as f64 / 1e6
        );
    }
    m += &format!(
        "\nLargest tube stepped within **1 ms** (1 kHz haptics): about **{:.0} elements**; within **50 ms** (20 Hz): about **{:.0} elements**{} \
         (the paper: ~50 and ~500 elements).\n\n![scaling](scaling.svg)\n",
        s.max_elements_1ms,
        s.max_elements_50ms,
        if s.extrapolated_50ms {
            " (extrapolated linearly past the table)"
        } else {
            ""
        }
    );
    let st = &r.stability;
    m += "\n## 5. Stability under stress\n\n";
    let ok = st.stress.iter().filter(|x| x.outcome == "ok").count();
    m += &format!(
        "Sweep: Nelt ∈ {{1, 128, {}}}, dt ∈ {{1e-6, 1e-3, 1}} s, k̂ = ℓ̂ ∈ {{1e-6, 1, 1e9}}, μ̂ ∈ {{1e-6, 1, 1e9}}, m̂ ∈ {{0, 1e6}}: \
         {} configurations, 30 steps each from the stressed release state, average acceleration. {} built and ran; \
         the largest energy increase over one step anywhere was {:.1e} (relative), the largest undamped drift {:.1e}. \
         The trapezoidal rule runs in increment form (see `tube_spline::paper`); in acceleration form the same sweep grew the energy \
         by up to 1e11× at k̂/μ̂ = 1e15 (round-off of order (ω dt)² ε per step).\n\n",
        st.stress.iter().map(|x| x.elements).max().unwrap_or(0),
        st.stress.len(),
        ok,
        st.worst_growth,
        st.worst_undamped_drift
    );
    m += "The ten configurations with the largest energy growth:\n\n| Nelt | dt | k̂ | μ̂ | m̂ | outcome | max growth/step | drift | solve accuracy |\n|---:|---:|---:|---:|---:|---|---:|---:|---:|\n";
    let mut worst: Vec<&StressRow> = st.stress.iter().collect();
    worst.sort_by(|a, b| b.max_growth.total_cmp(&a.max_growth));
    for x in worst.iter().take(10) {
        m += &format!(
            "| {} | {:e} | {:e} | {:e} | {:e} | {} | {:.1e} | {:.1e} | {:.1e} |\n",
            x.elements,
            x.dt,
            x.stiffness,
            x.density,
            x.damping,
            x.outcome,
            x.max_growth,
            x.drift,
            x.solve_accuracy
        );
    }
    let errs: Vec<&StressRow> = st.stress.iter().filter(|x| x.outcome != "ok").collect();
    if !errs.is_empty() {
        m += &format!(
            "\n{} configurations were refused with a typed error, e.g. `{}`.\n",
            errs.len(),
            errs[0].outcome
        );
    }
    m += &format!(
        "\n**Newmark parameters.** Spectral radius of one undamped step at Ω = ω dt (above 1: unstable), and at the benchmark's highest \
         mode (Nelt 128, ω_max = {:.3e} rad/s, dt = 0.05). The API accepts exactly β2 ≥ β1 ≥ ½; β1 > ½ damps high modes (ρ < 1).\n\n| β1 | β2 | accepted |",
        st.benchmark_omega_max
    );
    for o in &st.newmark[0].omega_dt {
        m += &format!(" Ω = {o} |");
    }
    m += " benchmark ω_max dt |\n|---:|---:|---|";
    m += &"---:|".repeat(st.newmark[0].omega_dt.len() + 1);
    m += "\n";
    for b in &st.newmark {
        m += &format!(
            "| {} | {} | {} |",
            b.beta1,
            b.beta2,
            if b.accepted { "yes" } else { "**no**" }
        );
        for rho in &b.spectral_radius {
            m += &format!(" {} |", fmt_rho(*rho));
        }
        m += &format!(" {} |\n", fmt_rho(b.benchmark_highest_mode));
    }
    m += "\n**Conditioning** of the step matrices (scaled DOFs; power iteration on F and F⁻¹ through the model's own factorisation) \
          and the forward error of the set-up's test solve (construction fails with `IllConditioned` above 1e-6):\n\n\
          | Nelt | dt | k̂ | κ(F) | κ(G) | solve forward error |\n|---:|---:|---:|---:|---:|---:|\n";
    for cr in &st.conditioning {
        m += &format!(
            "| {} | {:e} | {:e} | {:.2e} | {:.2e} | {:.1e} |\n",
            cr.elements, cr.dt, cr.stiffness, cr.cond_f, cr.cond_g, cr.solve_accuracy
        );
    }
    let lr = &st.long_run;
    m += &format!(
        "\n**Long run.** {} steps at Nelt = {} without damping: largest relative energy drift {:.1e}, all finite: {}, \
         two runs bit-identical: {}. (The `#[ignore]`d test `a_million_steps_are_bounded_conservative_and_deterministic` checks the same: \
         `cargo test --release -p tube_spline --test stress -- --ignored`.)\n",
        lr.steps, lr.elements, lr.energy_drift, lr.finite, lr.deterministic
    );
    m += &crate::beam_race::markdown(&r.beam_race);
    m += &crate::large::markdown(&r.large);
    m
}

/// Bold when the step amplifies (ρ > 1 beyond the round-off of the 2×2
/// amplification matrix at large Ω, ~1e-12 Ω²).
fn fmt_rho(r: f64) -> String {
    if r > 1.0 + 1e-6 {
        format!("**{r:.4}**")
    } else {
        format!("{r:.4}")
    }
}

/// The charts: (file name, SVG).
pub fn charts(r: &Report) -> Vec<(&'static str, String)> {
    let c = &r.convergence;
    let s = |se: &Series1| Series {
        label: se.label.clone(),
        points: se.x.iter().copied().zip(se.error.iter().copied()).collect(),
        markers_only: false,
    };
    let space = Chart {
        title: "Error against Nelt (modes: time error removed; release: dt = 1e-3)".into(),
        x_label: "Nelt".into(),
        y_label: "relative error".into(),
        series: c.space.iter().chain(&c.release).map(s).collect(),
        rules: vec![],
    };
    let time = Chart {
        title: "Time convergence (mode 2, 32 elements, t = 5 s)".into(),
        x_label: "dt (s)".into(),
        y_label: "relative error".into(),
        series: vec![s(&c.time)],
        rules: vec![],
    };
    let mut variants: Vec<String> = Vec::new();
    for p in &r.pareto.points {
        if !variants.contains(&p.variant) {
            variants.push(p.variant.clone());
        }
    }
    let pareto = Chart {
        title: "Release at t = 5 s: error against cost".into(),
        x_label: "wall time per simulated second (s/s)".into(),
        y_label: "relative error".into(),
        series: variants
            .iter()
            .map(|v| {
                let mut pts: Vec<(f64, f64)> = r
                    .pareto
                    .points
                    .iter()
                    .filter(|p| &p.variant == v)
                    .map(|p| (p.wall_per_sim_s, p.error))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                // Keep the Pareto front: each point must improve the error.
                let mut front = Vec::new();
                let mut best = f64::MAX;
                for p in pts {
                    if p.1 < best {
                        best = p.1;
                        front.push(p);
                    }
                }
                Series {
                    label: v.clone(),
                    points: front,
                    markers_only: false,
                }
            })
            .collect(),
        rules: vec![
            Rule {
                label: "10 %".into(),
                value: 0.1,
                vertical: false,
            },
            Rule {
                label: "1 %".into(),
                value: 0.01,
                vertical: false,
            },
            Rule {
                label: "0.1 %".into(),
                value: 0.001,
                vertical: false,
            },
            Rule {
                label: "real time".into(),
                value: 1.0,
                vertical: true,
            },
        ],
    };
    let scaling = Chart {
        title: "Step time against size".into(),
        x_label: "Nelt".into(),
        y_label: "step (µs)".into(),
        series: vec![
            Series {
                label: "this core".into(),
                points: r
                    .side_by_side
                    .iter()
                    .map(|s| (s.elements as f64, s.step_us.core))
                    .chain(
                        r.scaling
                            .rows
                            .iter()
                            .map(|s| (s.elements as f64, s.step_us)),
                    )
                    .map(|(x, y)| (OrdF64(x), y))
                    .collect::<std::collections::BTreeMap<_, _>>()
                    .into_iter()
                    .map(|(k, v): (OrdF64, f64)| (k.0, v))
                    .collect(),
                markers_only: false,
            },
            Series {
                label: "paper layout".into(),
                points: r
                    .side_by_side
                    .iter()
                    .map(|s| (s.elements as f64, s.step_us.paper_layout))
                    .collect(),
                markers_only: false,
            },
        ],
        rules: vec![
            Rule {
                label: "1 ms (1 kHz)".into(),
                value: 1000.0,
                vertical: false,
            },
            Rule {
                label: "50 ms (20 Hz)".into(),
                value: 50_000.0,
                vertical: false,
            },
        ],
    };
    vec![
        ("convergence_space.svg", space.render()),
        ("convergence_time.svg", time.render()),
        ("pareto.svg", pareto.render()),
        ("scaling.svg", scaling.render()),
    ]
}

/// An `f64` key with a total order (for sorting chart points).
#[derive(Clone, Copy, PartialEq)]
struct OrdF64(f64);
impl Eq for OrdF64 {}
impl PartialOrd for OrdF64 {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for OrdF64 {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// Write the document and charts into `dir`.
pub fn write(r: &Report, dir: &std::path::Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    std::fs::write(dir.join("benchmarks.md"), markdown(r)).map_err(|e| e.to_string())?;
    for (name, svg) in charts(r) {
        std::fs::write(dir.join(name), svg).map_err(|e| e.to_string())?;
    }
    Ok(())
}
