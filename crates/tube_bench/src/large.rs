//! Large deformation: the soft cantilever of the peer benchmark (L = 1 m,
//! solid r = 1 cm, E = 1e6 Pa, ν = 0.5, ρ = 1000 kg/m³, clamped horizontal,
//! g = 9.81) through [`tube_spline::RodTube`], against independent truths:
//! the planar elastica by shooting ([`tube_spline::exact::elastica`]) for
//! the static tip, the circle of a tip moment `2π EI/L`, and, for the motion
//! released from horizontal, the finest run (Nelt 16, dt = 2.5e-4 s) as the
//! reference trajectory. Cost is wall time per simulated second on one core,
//! per solver option (how much of the constant factorisation survives), for
//! three rods: the Cosserat (shearable, axis and director), the Kirchhoff
//! (shear-rigid, axis only) one, and the Kirchhoff rod with the isotropic
//! bending `½ EI |p''|²` (one constant bending matrix).

use crate::timing::median;
use serde::Serialize;
use std::time::Instant;
use tube_spline::beam::BeamTheory;
use tube_spline::exact::elastica::Elastica;
use tube_spline::testing::peer_cantilever;
use tube_spline::{
    Newmark, RestShape, RodBending, RodOptions, RodRigidities, RodSolver, RodTube, TubeModel,
};

const G: f64 = 9.81;

/// The three rods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Rod {
    /// Shearable: axis and director (`BeamTheory::Timoshenko`).
    Cosserat,
    /// Shear-rigid: the axis alone (`BeamTheory::EulerBernoulli`).
    Kirchhoff,
    /// Shear-rigid with the isotropic bending `½ EI |p''|²`
    /// (`RodBending::Isotropic`).
    Isotropic,
}

impl Rod {
    fn theory(self) -> BeamTheory {
        match self {
            Rod::Cosserat => BeamTheory::Timoshenko,
            Rod::Kirchhoff | Rod::Isotropic => BeamTheory::EulerBernoulli,
        }
    }

    /// The rod's options for `solver` and dissipation `chi`.
    fn options(self, solver: RodSolver, chi: f64) -> RodOptions {
        RodOptions {
            solver,
            dissipation: chi,
            bending: match self {
                Rod::Isotropic => RodBending::Isotropic,
                _ => RodBending::Curvature,
            },
            ..RodOptions::default()
        }
    }
}

/// MuJoCo 4.0.1's flex rod measured here at dt = 0.05 s on 2026-12-14
/// (`docs/peers.md`, stiffest edges): simulated seconds per wall second and
/// trajectory error (× L). Its speed moves with this VM's (220–231 µs a
/// step on 12-20 against 119): the ratio in the same minutes is
/// `baselines/cable_vs_mujoco.py`'s.
const MUJOCO_HERE: (f64, f64) = (420.0, 0.135);
/// MuJoCo 4 as the issue quotes it: simulated seconds per wall second, and
/// its static tip errors in x and z.
const MUJOCO_ISSUE: (f64, f64, f64) = (177.0, 0.040, 0.0031);

/// One static resolution.
#[derive(Debug, Serialize)]
pub struct StaticRow {
    pub rod: Rod,
    pub elements: usize,
    /// Relative tip errors against the rod's own continuum limit: the
    /// extensible elastica, shearable for the Cosserat rod, without shear
    /// for the Kirchhoff rod.
    pub error_x: f64,
    pub error_z: f64,
    /// Against the extensible, shearable elastica (the same for both rods:
    /// for the Kirchhoff rod, its discretisation and its missing shear).
    pub full_error_x: f64,
    pub full_error_z: f64,
    /// With `EA`, `κGA` ×10, against the inextensible elastica.
    pub stiff_error_x: f64,
    pub stiff_error_z: f64,
    /// Tip moment `2π EI/L`: relative error of the circle's radius.
    pub circle_radius_error: f64,
    /// Wall time of the static solve \[ms\].
    pub solve_ms: f64,
}

/// One (rod, Nelt, dt, solver, dissipation) release run.
#[derive(Debug, Serialize)]
pub struct DynamicRow {
    pub rod: Rod,
    pub elements: usize,
    pub dt: f64,
    pub solver: &'static str,
    pub dissipation: f64,
    /// Median over repeats of the mean wall time of a step \[µs\].
    pub step_us: f64,
    pub iterations_per_step: f64,
    pub refactors_per_step: f64,
    /// Simulated seconds per wall second.
    pub sim_per_wall: f64,
    /// RMS distance of the tip from the reference over the first second,
    /// sampled every 0.1 s, relative to L.
    pub trajectory_error: f64,
    /// `H = T + U - fᵀx` after the run minus before, relative to the work of gravity.
    pub energy_change: f64,
    /// Largest rise of `H` over the run, relative (0 or round-off: never grows).
    pub energy_rise: f64,
    /// `None`, or the error of the step that failed.
    pub failure: Option<String>,
}

#[derive(Debug, Serialize)]
pub struct Large {
    pub exact_tip: [f64; 2],
    pub exact_tip_inextensible: [f64; 2],
    /// The extensible elastica without shear (the Kirchhoff rod's limit).
    pub exact_tip_shear_rigid: [f64; 2],
    /// The reference run's tip `(x, z)` relative to the clamp at 0.1 s,
    /// 0.2 s, … 1 s \[m\] (for peers' trajectory errors, e.g.
    /// `baselines/mujoco_rod.py`).
    pub reference_tip: Vec<[f64; 2]>,
    pub statics: Vec<StaticRow>,
    /// Simulated seconds per run at dt = 1e-3 and at 1/60 s.
    pub seconds: [f64; 2],
    pub dynamics: Vec<DynamicRow>,
}

fn soft(rod: Rod, elements: usize, dt: f64) -> tube_spline::beam::BeamConfig {
    let mut b = peer_cantilever(elements, RestShape::along_x());
    b.newmark = Newmark::average_acceleration(dt);
    b.theory = rod.theory();
    b
}

fn tip(rod: &RodTube) -> nalgebra::Vector3<f64> {
    let l = rod.beam().length;
    rod.position_at(l).unwrap() - rod.position_at(0.0).unwrap()
}

/// The elastica of `rod`'s weight: inextensible (`rigid`), or extensible
/// and, with `shear`, shearable.
fn elastica(rod: &RodTube, rigid: bool, shear: bool) -> Elastica {
    let r = rod.rigidities();
    Elastica {
        length: rod.beam().length,
        ei: r.ei,
        ea: (!rigid).then_some(r.ea),
        kga: (!rigid && shear).then_some(r.kga),
        load: rod.beam().material.density * rod.section().area * G,
        tip_force: [0.0, 0.0],
        tip_moment: 0.0,
    }
}

fn rel(got: f64, want: f64) -> f64 {
    (got - want).abs() / want.abs()
}

/// The exact tips: extensible and shearable, inextensible, extensible without shear.
struct Exact {
    full: [f64; 2],
    inextensible: [f64; 2],
    shear_rigid: [f64; 2],
}

fn static_row(kind: Rod, n: usize, exact: &Exact) -> StaticRow {
    let gravity = nalgebra::Vector3::new(0.0, 0.0, -G);
    let options = kind.options(RodSolver::default(), RodOptions::default().dissipation);
    let mut rod = RodTube::with_options(soft(kind, n, 1e-3), options).expect("valid rod");
    rod.set_gravity(gravity).expect("finite");
    let t0 = Instant::now();
    let ok = rod.solve_static().is_ok();
    let solve_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t = tip(&rod);
    let own = match kind {
        Rod::Cosserat => exact.full,
        Rod::Kirchhoff | Rod::Isotropic => exact.shear_rigid,
    };
    let errors = |want: [f64; 2]| {
        if ok {
            (rel(t.x, want[0]), rel(t.z, want[1]))
        } else {
            (f64::NAN, f64::NAN)
        }
    };
    let ((error_x, error_z), (full_error_x, full_error_z)) = (errors(own), errors(exact.full));
    let inextensible = exact.inextensible;
    let r = rod.rigidities();
    let stiff = RodRigidities {
        ea: 10.0 * r.ea,
        kga: 10.0 * r.kga,
        ..r
    };
    let mut s = RodTube::with_rigidities(soft(kind, n, 1e-3), options, stiff).expect("valid rod");
    s.set_gravity(gravity).expect("finite");
    let (stiff_error_x, stiff_error_z) = match s.solve_static() {
        Ok(()) => {
            let t = tip(&s);
            (rel(t.x, inextensible[0]), rel(t.z, inextensible[1]))
        }
        Err(_) => (f64::NAN, f64::NAN),
    };
    let mut c = RodTube::with_options(soft(kind, n, 1e-3), options).expect("valid rod");
    let (l, ei) = (c.beam().length, r.ei);
    c.add_point_torque(
        l,
        nalgebra::Vector3::new(0.0, -std::f64::consts::TAU * ei / l, 0.0),
    )
    .expect("finite");
    let circle_radius_error = match c.solve_static() {
        Ok(()) => {
            let across = (c.position_at(0.5 * l).unwrap() - c.position_at(0.0).unwrap()).norm();
            rel(0.5 * across, l / std::f64::consts::TAU)
        }
        Err(_) => f64::NAN,
    };
    StaticRow {
        rod: kind,
        elements: n,
        error_x,
        error_z,
        full_error_x,
        full_error_z,
        stiff_error_x,
        stiff_error_z,
        circle_radius_error,
        solve_ms,
    }
}

/// Tip samples every 0.1 s over the first second, the wall time, counters,
/// energy change and rise, or the failure.
struct Run {
    samples: Vec<nalgebra::Vector3<f64>>,
    wall: f64,
    steps: u64,
    iterations: u64,
    refactors: u64,
    change: f64,
    rise: f64,
    failure: Option<String>,
}

fn release(kind: Rod, n: usize, dt: f64, solver: RodSolver, dissipation: f64, seconds: f64) -> Run {
    try_release(kind, n, dt, solver, dissipation, seconds).expect("a valid rod")
}

/// [`release`], its set-up's errors returned (the CLI's `cable` passes
/// the user's Nelt and dt).
fn try_release(
    kind: Rod,
    n: usize,
    dt: f64,
    solver: RodSolver,
    dissipation: f64,
    seconds: f64,
) -> tube_spline::Result<Run> {
    let options = kind.options(solver, dissipation);
    let mut rod = RodTube::with_options(soft(kind, n, dt), options)?;
    rod.set_gravity(nalgebra::Vector3::new(0.0, 0.0, -G))?;
    rod.recompute_acceleration()?;
    let h0 = rod.total_energy() - rod.load_work();
    let steps = (seconds / dt).round() as usize;
    // A sample every 0.1 s (every step when dt is longer).
    let every = ((0.1 / dt).round() as usize).max(1);
    let (mut samples, mut rise, mut failure) = (Vec::new(), f64::NEG_INFINITY, None);
    let mut wall = 0.0;
    for k in 1..=steps {
        let t0 = Instant::now();
        let r = rod.step();
        wall += t0.elapsed().as_secs_f64();
        if let Err(e) = r {
            failure = Some(e.to_string());
            break;
        }
        rise = rise.max(rod.total_energy() - rod.load_work() - h0);
        if k % every == 0 && samples.len() < 10 {
            samples.push(tip(&rod));
        }
    }
    let st = rod.stats();
    Ok(Run {
        samples,
        wall,
        steps: rod.steps(),
        iterations: st.iterations,
        refactors: st.refactors,
        change: rod.total_energy() - rod.load_work() - h0,
        rise,
        failure,
    })
}

/// The reference trajectory: the Cosserat rod, Nelt 16, dt = 2.5e-4 s,
/// Newton, default dissipation, over the first second.
fn reference_run() -> Run {
    release(
        Rod::Cosserat,
        16,
        2.5e-4,
        RodSolver::Newton,
        RodOptions::default().dissipation,
        1.0,
    )
}

/// RMS distance of `run`'s tip samples from the reference's (`NaN`: none).
fn trajectory_error(run: &Run, reference: &Run) -> f64 {
    let m = run.samples.len().min(reference.samples.len());
    if m == 0 {
        return f64::NAN;
    }
    (run.samples[..m]
        .iter()
        .zip(&reference.samples)
        .map(|(a, b)| (a - b).norm_squared())
        .sum::<f64>()
        / m as f64)
        .sqrt()
}

/// Wall time a step of the real-time rod, over `runs` releases.
#[derive(Debug, Serialize)]
pub struct RealTimeRelease {
    pub elements: usize,
    pub dt: f64,
    pub runs: usize,
    /// Median, least and largest over the runs of the mean wall time a step \[µs\].
    pub median_us: f64,
    pub min_us: f64,
    pub max_us: f64,
    /// Simulated seconds per wall second at the median.
    pub sim_per_wall: f64,
    pub trajectory_error: f64,
}

/// The Isotropic rod with `RodOptions::real_time` released `runs` times
/// (20 s each) at `dt`: its step time against a peer measured in the same
/// minutes (`baselines/cable_vs_mujoco.py`).
pub fn real_time_release(elements: usize, dt: f64, runs: usize) -> Result<RealTimeRelease, String> {
    let chi = RodOptions::real_time().dissipation;
    let reference = reference_run();
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..runs {
        let run = try_release(
            Rod::Isotropic,
            elements,
            dt,
            RodSolver::SingleSolve,
            chi,
            20.0,
        )
        .map_err(|e| format!("the real-time rod at --elements {elements} --dt {dt}: {e}"))?;
        times.push(run.wall / run.steps.max(1) as f64 * 1e6);
        last = Some(run);
    }
    let run = last.ok_or("--runs 0: at least one run")?;
    let trajectory_error = trajectory_error(&run, &reference);
    let (min_us, max_us) = times.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), &t| {
        (lo.min(t), hi.max(t))
    });
    let median_us = median(times);
    Ok(RealTimeRelease {
        elements,
        dt,
        runs,
        median_us,
        min_us,
        max_us,
        sim_per_wall: dt / (median_us * 1e-6),
        trajectory_error,
    })
}

fn solver_name(s: RodSolver) -> &'static str {
    match s {
        RodSolver::Newton => "Newton",
        RodSolver::Lazy { .. } => "lazy",
        RodSolver::Linearised => "linearised",
        RodSolver::SingleSolve => "single solve",
    }
}

/// Run the section (`quick`: fewer resolutions, shorter runs).
pub fn run(quick: bool) -> Large {
    let probe = RodTube::new(soft(Rod::Cosserat, 4, 1e-3)).expect("valid rod");
    let tip_of = |rigid: bool, shear: bool| {
        elastica(&probe, rigid, shear)
            .solve(4000, 40)
            .expect("elastica")
            .position
    };
    let exact = Exact {
        full: tip_of(false, true),
        inextensible: tip_of(true, false),
        shear_rigid: tip_of(false, false),
    };
    let ns: &[usize] = if quick {
        &[4, 16]
    } else {
        &[2, 4, 5, 6, 8, 16, 32]
    };
    let statics = [Rod::Cosserat, Rod::Kirchhoff, Rod::Isotropic]
        .iter()
        .flat_map(|&kind| ns.iter().map(move |&n| (kind, n)))
        .map(|(kind, n)| static_row(kind, n, &exact))
        .collect();
    // Simulated time per run: 20 s at the frame rate, 2 s at 1 kHz (the
    // whip is over by then); --quick: 2 s and 1 s.
    let seconds = |dt: f64| match (quick, dt < 0.005) {
        (false, false) => 20.0,
        (false, true) | (true, false) => 2.0,
        (true, true) => 1.0,
    };
    let reference = reference_run();
    let work = probe.beam().material.density * probe.section().area * G * 0.5;
    let mut dynamics = Vec::new();
    // The shear-rigid rods at Nelt 5 and 6 too: the coarsest at MuJoCo's
    // static accuracy against the shearable elastica (Nelt 4 misses z).
    let runs: Vec<(Rod, usize)> = if quick {
        vec![(Rod::Cosserat, 8), (Rod::Kirchhoff, 8), (Rod::Isotropic, 8)]
    } else {
        [4, 8, 16]
            .map(|n| (Rod::Cosserat, n))
            .into_iter()
            .chain([4, 6, 8, 16].map(|n| (Rod::Kirchhoff, n)))
            .chain([4, 5, 6, 8, 16].map(|n| (Rod::Isotropic, n)))
            .collect()
    };
    // The grid, then up to three rounds over it: a configuration's repeats
    // are a round apart, so the median is robust to this VM's slow drifts
    // (±20…40 % over minutes), not only to a single slow run. A run longer
    // than 2 s (or any in --quick) is not repeated.
    let default_chi = RodOptions::default().dissipation;
    let mut grid = Vec::new();
    for (kind, n) in runs {
        for dt in [1e-3, 1.0 / 60.0, 1.0 / 30.0, 0.05] {
            for solver in [
                RodSolver::Newton,
                RodSolver::Lazy { refactor_after: 4 },
                RodSolver::Linearised,
                RodSolver::SingleSolve,
            ] {
                // Lazy for the Cosserat rod only; 1/30 s for one solve a step only.
                let lazy = matches!(solver, RodSolver::Lazy { .. });
                let single = solver == RodSolver::SingleSolve;
                if (lazy && kind != Rod::Cosserat) || (dt == 1.0 / 30.0 && !single) {
                    continue;
                }
                // One solve a step with the dissipation it is paired with.
                let chis: &[f64] = if single { &[2.0] } else { &[default_chi, 0.0] };
                for &chi in chis {
                    // χ = 0 is the energy-conserving step, shown with Newton
                    // at the two rates of the issue (at 0.05 s it cannot
                    // remove the whip's director modes).
                    if chi == 0.0 && (solver != RodSolver::Newton || dt > 0.02) {
                        continue;
                    }
                    grid.push((kind, n, dt, solver, chi));
                }
            }
        }
    }
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); grid.len()];
    let mut last: Vec<Option<Run>> = grid.iter().map(|_| None).collect();
    for round in 0..3 {
        for (i, &(kind, n, dt, solver, chi)) in grid.iter().enumerate() {
            let long = last[i].as_ref().is_some_and(|r| r.wall > 2.0) || quick;
            if round > 0 && long {
                continue;
            }
            let run = release(kind, n, dt, solver, chi, seconds(dt));
            times[i].push(run.wall / run.steps.max(1) as f64 * 1e6);
            last[i] = Some(run);
        }
    }
    for ((&(kind, n, dt, solver, chi), times), run) in grid.iter().zip(times).zip(last) {
        let run = run.expect("one round");
        let trajectory_error = trajectory_error(&run, &reference);
        let step_us = median(times);
        let steps = run.steps.max(1) as f64;
        dynamics.push(DynamicRow {
            rod: kind,
            elements: n,
            dt,
            solver: solver_name(solver),
            dissipation: chi,
            step_us,
            iterations_per_step: run.iterations as f64 / steps,
            refactors_per_step: run.refactors as f64 / steps,
            sim_per_wall: dt / (step_us * 1e-6),
            trajectory_error,
            energy_change: run.change / work,
            energy_rise: run.rise.max(0.0) / work,
            failure: run.failure,
        });
    }
    Large {
        exact_tip: exact.full,
        exact_tip_inextensible: exact.inextensible,
        exact_tip_shear_rigid: exact.shear_rigid,
        reference_tip: reference.samples.iter().map(|t| [t.x, t.z]).collect(),
        statics,
        seconds: [seconds(1e-3), seconds(1.0 / 60.0)],
        dynamics,
    }
}

/// The report's section.
pub fn markdown(r: &Large) -> String {
    let mut m = String::from("\n## 7. Large deformation: the soft cantilever\n\n");
    m += &format!(
        "`RodTube` on the peer benchmark's rod, L = 1 m, r = 1 cm, E = 1e6 Pa, ν = 0.5, ρ = 1000 kg/m³, clamped \
         horizontal under g = 9.81, as three rods on the same quintic splines (see `tube_spline::rod`): the Cosserat \
         (Simo-Reissner) rod, axis and director, shearable (`BeamTheory::Timoshenko`); the Kirchhoff rod, the \
         axis alone with the director its tangent, shear-rigid (`BeamTheory::EulerBernoulli`); and the Isotropic \
         rod, the Kirchhoff rod with the bending `½ EI |p''|²` (`RodBending::Isotropic`: the curvature's where the \
         rod does not stretch, one constant matrix a step). \
         `single solve` is one Newton step a step (`RodSolver::SingleSolve`, energy-checked), shown with the \
         dissipation it is paired with (χ = 2: `RodOptions::real_time` for the Isotropic rod). The tip of the \
         extensible, shearable elastica (shooting, RK4 with 4000 steps, converged to 1e-10) ends at ({:.6}, {:.6}) m; \
         without shear (the Kirchhoff rod's limit) at ({:.6}, {:.6}) m; inextensible at ({:.6}, {:.6}) m.\n\n",
        r.exact_tip[0],
        r.exact_tip[1],
        r.exact_tip_shear_rigid[0],
        r.exact_tip_shear_rigid[1],
        r.exact_tip_inextensible[0],
        r.exact_tip_inextensible[1]
    );
    m += "### Statics\n\nTip errors against the rod's own elastica (the Cosserat rod's: shearable; the Kirchhoff rod's: without shear; the Isotropic rod's: also the one without shear, which it meets where it does not stretch) and against the shearable one (for the shear-rigid rods, their discretisation and their missing shear together; for the Isotropic rod also its stretch-bending coupling).\n\n\
          | rod | Nelt | tip x error | tip z error | vs shearable: x | z | EA, κGA ×10 vs inextensible: x | z | circle radius (tip moment 2πEI/L) | solve (ms) |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for s in &r.statics {
        m += &format!(
            "| {:?} | {} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.1} |\n",
            s.rod,
            s.elements,
            s.error_x,
            s.error_z,
            s.full_error_x,
            s.full_error_z,
            s.stiff_error_x,
            s.stiff_error_z,
            s.circle_radius_error,
            s.solve_ms
        );
    }
    m += "\nThe issue's bound is 0.1 % in x and z at Nelt ≤ 16. Peers quoted by the issue (not measured here), at 40 \
          segments: MuJoCo 4 flexcomp −0.31 % in z, +4.0 % in x; PyElastica about +0.5 % in z, −0.6 % in x.\n\n";
    m += &format!(
        "### Released from horizontal\n\nThe same rod, straight and at rest, released under gravity, {:.0} s simulated at dt = 1e-3 s and {:.0} s at 1/60 s and at 0.05 s (MuJoCo's largest stable step), one core. \
         Trajectory error: RMS distance of the tip from the reference run (Cosserat, Nelt 16, dt = 2.5e-4 s, Newton, default \
         dissipation) at 0.1 s, 0.2 s, … 1 s, over L. Energy: `H = T + U − fᵀx` at the end minus at the start, and its \
         largest rise, over the work of gravity of the fall (ρAgL/2). χ is the controlled dissipation \
         (`RodOptions::dissipation`; χ = 0 is the energy-conserving step). Step time: the median of three runs, \
         each a round of the whole table apart (this VM's timings drift by ±20–40 % over minutes).\n\n",
        r.seconds[0], r.seconds[1]
    );
    m += "| rod | Nelt | dt (s) | solver | χ | step (µs) | Newton its/step | factorisations/step | sim s per wall s | trajectory error | ΔH | largest rise | failure |\n|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|\n";
    for d in &r.dynamics {
        m += &format!(
            "| {:?} | {} | {:.4} | {} | {} | {:.1} | {:.2} | {:.2} | {:.0} | {:.2e} | {:+.3} | {:.1e} | {} |\n",
            d.rod,
            d.elements,
            d.dt,
            d.solver,
            d.dissipation,
            d.step_us,
            d.iterations_per_step,
            d.refactors_per_step,
            d.sim_per_wall,
            d.trajectory_error,
            d.energy_change,
            d.energy_rise,
            d.failure.as_deref().unwrap_or("-")
        );
    }
    m += "\nPeers quoted by the issue for this release (not measured here; one core, 40 segments): MuJoCo 4 flexcomp \
          282 µs a step implicit, stable to dt = 0.05 (177 simulated seconds per wall second), 100 µs with Euler \
          (dt ≤ 1e-3: 10 per second); MuJoCo 3.17 cable 257 µs (dt ≤ 1e-3); PyElastica 79 µs (dt ≤ 2e-4: 2.5 per second). \
          MuJoCo 4.0.1 and 3.17 measured on this machine against the same reference (`baselines/mujoco_rod.py`): \
          `docs/peers.md`.\n";
    // The fastest run as accurate as MuJoCo or better: in statics as the
    // issue quotes it (|x| ≤ 4.0 %, |z| ≤ 0.31 %, against the shearable
    // elastica, the same truth for every rod), and in the trajectory as
    // measured here (≤ 0.135 L at its 0.05 s), that finished.
    let as_accurate = |rod: Rod, n: usize| {
        r.statics.iter().any(|s| {
            s.rod == rod
                && s.elements == n
                && s.full_error_x <= MUJOCO_ISSUE.1
                && s.full_error_z <= MUJOCO_ISSUE.2
        })
    };
    for rod in [Rod::Cosserat, Rod::Kirchhoff, Rod::Isotropic] {
        if let Some(best) = r
            .dynamics
            .iter()
            .filter(|d| {
                d.rod == rod
                    && d.failure.is_none()
                    && d.trajectory_error <= MUJOCO_HERE.1
                    && as_accurate(d.rod, d.elements)
            })
            .max_by(|a, b| a.sim_per_wall.total_cmp(&b.sim_per_wall))
        {
            m += &format!(
                "\nFastest {:?} rod here at MuJoCo's accuracy or better (static tip against the shearable elastica \
                 as the issue quotes MuJoCo 4, trajectory error ≤ {} L as measured here): {:.0} simulated seconds \
                 per wall second (Nelt {}, dt = {:.4} s, {}, χ = {}; trajectory error {:.1e}): {:.1}× the {:.0} the \
                 issue quotes for MuJoCo 4, {:.1}× the {:.0} of MuJoCo 4.0.1 measured here on 2026-12-14 (a faster day of this VM; \
                 the ratio in the same minutes: `baselines/cable_vs_mujoco.py`). The issue's goal is 10×.\n",
                rod,
                MUJOCO_HERE.1,
                best.sim_per_wall,
                best.elements,
                best.dt,
                best.solver,
                best.dissipation,
                best.trajectory_error,
                best.sim_per_wall / MUJOCO_ISSUE.0,
                MUJOCO_ISSUE.0,
                best.sim_per_wall / MUJOCO_HERE.0,
                MUJOCO_HERE.0,
            );
        }
    }
    m
}
