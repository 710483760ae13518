//! `tube-bench`: reproduce the paper's Table 1, run the release scenario,
//! measure convergence orders and condition numbers.

use clap::{Parser, Subcommand, ValueEnum};
use nalgebra::Vector3;
use std::io::Write;
use std::process::ExitCode;
use tube_bench::alloc::CountingAllocator;
use tube_bench::{cond, orders, release, report, table};
use tube_spline::file::{MAX_FILE_ELEMENTS, MAX_FILE_STEPS, MAX_FILE_WORK, check_time_step};
use tube_spline::scenario::{Release, ReleaseBc};
use tube_spline::{MAX_ELEMENTS, Newmark, TubeParams};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

#[derive(Parser)]
#[command(
    name = "tube-bench",
    version,
    about = "Benchmarks and scenarios of the tube_spline core"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Bc {
    /// `Fixed`: values of position and rotation held (the physical clamp).
    Pinned,
    /// `PaperClamp`: all DOFs of the node held (the paper's Table 1).
    Clamped,
}

#[derive(Subcommand)]
enum Command {
    /// The paper's Table 1 reproduced (release scenario, PaperClamp, 1000 steps).
    Table {
        #[arg(long)]
        json: bool,
    },
    /// Run the release scenario of model.md and print its final state.
    Release {
        #[arg(long)]
        elements: usize,
        #[arg(long)]
        steps: usize,
        #[arg(long, value_enum, default_value = "pinned")]
        bc: Bc,
        #[arg(long, default_value_t = 0.005)]
        dt: f64,
        #[arg(long, default_value_t = 0.5)]
        beta1: f64,
        #[arg(long, default_value_t = 0.5)]
        beta2: f64,
        /// Tip force of the initial static state, "fx,fy,fz" [N].
        #[arg(long, default_value = "0,0.2,0", value_parser = parse_vec3, allow_hyphen_values = true)]
        force: Vector3<f64>,
        /// Tip torque of the initial static state, "tx,ty,tz" [N·m].
        #[arg(long, default_value = "0,0,0.05", value_parser = parse_vec3, allow_hyphen_values = true)]
        torque: Vector3<f64>,
        /// Inner radius [m].
        #[arg(long, default_value_t = 0.32, allow_hyphen_values = true)]
        a: f64,
        /// Outer radius [m].
        #[arg(long, default_value_t = 0.4, allow_hyphen_values = true)]
        b: f64,
        /// Length [m].
        #[arg(long, default_value_t = 12.0, allow_hyphen_values = true)]
        length: f64,
        /// k̂ [N].
        #[arg(long, default_value_t = 1.2, allow_hyphen_values = true)]
        k: f64,
        /// μ̂ [kg/m³].
        #[arg(long, default_value_t = 0.8, allow_hyphen_values = true)]
        mu: f64,
        /// ℓ̂ [N·m²].
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
        ell: f64,
        /// m̂ [N·s/m⁴].
        #[arg(long, default_value_t = 0.5, allow_hyphen_values = true)]
        m: f64,
        /// Print JSON (the only output format).
        #[arg(long)]
        json: bool,
        /// Add value, d1, d2 per component per node.
        #[arg(long)]
        dofs: bool,
        /// Add a hash of the bits of the final state.
        #[arg(long)]
        hash: bool,
    },
    /// The accuracy and speed report: writes DIR/benchmarks.md and SVG charts, prints the tables.
    Report {
        /// Print the figures as one JSON object instead of the tables.
        #[arg(long)]
        json: bool,
        /// Only what runs in under a minute (smaller sweeps).
        #[arg(long)]
        quick: bool,
        /// Where to write benchmarks.md and the charts.
        #[arg(long, default_value = "docs")]
        out: std::path::PathBuf,
    },
    /// Run a tube description file (RON, see `tube_spline::file`): the final
    /// node states as JSON, or the file's CSV time series.
    Run {
        /// The `.tube.ron` file.
        file: std::path::PathBuf,
        /// Print the final state as one JSON object (the default).
        #[arg(long)]
        json: bool,
        /// Print the time series of the file's `output.csv` quantities instead.
        #[arg(long, conflicts_with = "json")]
        csv: bool,
    },
    /// The robustness soak (128 elements, random loads every 100 steps) on one
    /// thread and on THREADS at once: JSON with every run's state hash.
    Soak {
        #[arg(long, default_value_t = 1_000_000)]
        steps: usize,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Print JSON (the only output format).
        #[arg(long)]
        json: bool,
        /// Hashes are always printed (kept for symmetry with `release`).
        #[arg(long)]
        hash: bool,
    },
    /// Large deformation (report section 7): the soft cantilever through
    /// the rod model, statics against the elastica, the release from
    /// horizontal per solver, Nelt and dt.
    Large {
        /// Fewer resolutions, 2 s runs.
        #[arg(long)]
        quick: bool,
        #[arg(long)]
        json: bool,
    },
    /// The real-time rod (`RodOptions::real_time`) released from horizontal,
    /// 20 s at DT, RUNS times in this process: JSON with the median, least
    /// and largest wall time a step \[µs\] (for `baselines/cable_vs_mujoco.py`,
    /// which alternates it with MuJoCo in the same minutes).
    Cable {
        #[arg(long, default_value_t = 5)]
        elements: usize,
        #[arg(long, default_value_t = 0.05)]
        dt: f64,
        #[arg(long, default_value_t = 20)]
        runs: usize,
    },
    /// Measured convergence orders in space and time against exact modes.
    Orders {
        #[arg(long)]
        json: bool,
    },
    /// Condition numbers of F and G, scaled against physical derivative DOFs.
    Cond {
        #[arg(long, value_delimiter = ',', default_value = "16,128,1024")]
        elements: Vec<usize>,
        #[arg(long, default_value_t = 3000)]
        iterations: usize,
        #[arg(long)]
        json: bool,
    },
}

fn parse_vec3(s: &str) -> Result<Vector3<f64>, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected three comma-separated numbers, got {s:?}"));
    }
    let mut v = [0.0; 3];
    for (slot, p) in v.iter_mut().zip(parts) {
        *slot = p.parse::<f64>().map_err(|e| format!("{p:?}: {e}"))?;
        if !slot.is_finite() {
            return Err(format!("{p:?} is not finite"));
        }
    }
    Ok(Vector3::from(v))
}

/// Why the CLI stops before the end.
enum Failure {
    /// A message for stderr; exit code 1.
    Message(String),
    /// stdout's reader has gone (EPIPE, e.g. `tube-bench … | head -c 10`).
    BrokenPipe,
}

impl From<String> for Failure {
    fn from(m: String) -> Self {
        Failure::Message(m)
    }
}

/// Write `text` to stdout, flushed: every io error (a full disk, a closed
/// pipe) becomes a [`Failure`], never a panic (`print!` panics on them).
fn out(text: &str) -> Result<(), Failure> {
    let mut o = std::io::stdout().lock();
    o.write_all(text.as_bytes())
        .and_then(|()| o.flush())
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::BrokenPipe => Failure::BrokenPipe,
            _ => Failure::Message(format!("writing to stdout: {e}")),
        })
}

/// A line on stderr; if stderr itself fails there is nobody to tell.
fn note(text: &str) {
    let _ = writeln!(std::io::stderr(), "{text}");
}

fn print_json<T: serde::Serialize>(v: &T) -> Result<(), Failure> {
    out(&(serde_json::to_string(v).map_err(|e| e.to_string())? + "\n"))
}

/// Most threads `soak` runs at once.
const MAX_THREADS: usize = 64;
/// Most runs `cable` times.
const MAX_RUNS: usize = 1000;
/// `cable`'s time step range \[s\] (a 20 s release in 20 to 2·10⁶ steps).
const CABLE_DT: (f64, f64) = (1e-5, 1.0);
/// Most power iterations `cond` runs per matrix.
const MAX_ITERATIONS: usize = 1_000_000;

/// `value` within `lo..=hi`, else a message naming `flag`.
fn within<T: PartialOrd + std::fmt::Display>(
    flag: &str,
    value: T,
    lo: T,
    hi: T,
) -> Result<(), String> {
    if lo <= value && value <= hi {
        Ok(())
    } else {
        Err(format!("--{flag} {value}: must be in {lo}..={hi}"))
    }
}

/// `a × b` of two flags within the work cap (the tube files' cap, a few
/// minutes), else a message naming `flag`.
fn work(flag: &str, what: &str, a: u128, b: u128) -> Result<(), String> {
    let w = a.saturating_mul(b);
    if w <= MAX_FILE_WORK as u128 {
        Ok(())
    } else {
        Err(format!(
            "--{flag}: {what} = {w} above the cap {MAX_FILE_WORK}"
        ))
    }
}

/// The `release` flag each core field name comes from.
const RELEASE_FLAGS: &[(&str, &str)] = &[
    ("elements", "--elements"),
    ("length", "--length"),
    ("inner_radius", "--a"),
    ("outer_radius", "--b"),
    ("stiffness", "--k"),
    ("twist_stiffness", "--ell"),
    ("density", "--mu"),
    ("damping", "--m"),
    ("dt", "--dt"),
    ("beta1", "--beta1"),
    ("beta2", "--beta2"),
    ("force", "--force"),
    ("torque", "--torque"),
];

/// A core error of `release`, naming the flag the user wrote when the
/// error names a field.
fn release_error(e: tube_spline::TubeError) -> String {
    use tube_spline::TubeError::{InvalidElementCount, InvalidParameter, NonFinite};
    let field = match &e {
        InvalidParameter { field, .. } | NonFinite { field } => Some(*field),
        InvalidElementCount { .. } => Some("elements"),
        _ => None,
    };
    match field.and_then(|f| RELEASE_FLAGS.iter().find(|(c, _)| *c == f)) {
        Some((_, flag)) => format!("{flag}: {e}"),
        None => e.to_string(),
    }
}

/// Check every numeric flag up front, naming the flag: nothing later may
/// panic, abort or allocate by an unchecked number.
fn check(command: &Command) -> Result<(), String> {
    match command {
        Command::Release {
            elements,
            steps,
            dt,
            ..
        } => {
            within("elements", *elements, 1, MAX_ELEMENTS)?;
            check_time_step(*dt).map_err(|m| format!("--dt {dt:?}: {m}"))?;
            within("steps", *steps as u64, 0, MAX_FILE_STEPS)?;
            work(
                "steps",
                "elements × steps",
                *elements as u128,
                *steps as u128,
            )?;
        }
        Command::Soak { steps, threads, .. } => {
            within("steps", *steps as u64, 0, MAX_FILE_STEPS)?;
            within("threads", *threads, 1, MAX_THREADS)?;
        }
        Command::Cable { elements, dt, runs } => {
            within("elements", *elements, 2, MAX_FILE_ELEMENTS)?;
            if !(dt.is_finite() && CABLE_DT.0 <= *dt && *dt <= CABLE_DT.1) {
                return Err(format!(
                    "--dt {dt:?}: must be in [{:e}, {}] s",
                    CABLE_DT.0, CABLE_DT.1
                ));
            }
            within("runs", *runs, 1, MAX_RUNS)?;
            let steps = (20.0 / dt).round() as u128;
            work(
                "elements",
                "elements × 20 s / dt × runs",
                *elements as u128 * steps,
                *runs as u128,
            )?;
        }
        Command::Cond {
            elements,
            iterations,
            ..
        } => {
            if elements.is_empty() || elements.len() > 64 {
                return Err(format!(
                    "--elements: {} values, must be 1 to 64",
                    elements.len()
                ));
            }
            for &n in elements {
                within("elements", n, 1, MAX_FILE_ELEMENTS)?;
            }
            within("iterations", *iterations, 1, MAX_ITERATIONS)?;
            work(
                "iterations",
                "Σ elements × iterations",
                elements.iter().map(|&n| n as u128).sum(),
                *iterations as u128,
            )?;
        }
        Command::Table { .. }
        | Command::Report { .. }
        | Command::Run { .. }
        | Command::Large { .. }
        | Command::Orders { .. } => {}
    }
    Ok(())
}

fn run(cli: Cli) -> Result<(), Failure> {
    check(&cli.command)?;
    match cli.command {
        Command::Table { json } => {
            let t = table::run().map_err(|e| e.to_string())?;
            if json {
                print_json(&t)?;
            } else {
                out(&format!(
                    "Table 1 of the paper reproduced: release scenario, PaperClamp at node 0, dt = 0.005,\n\
                     errors after {} steps against the 128-element run at shared nodes.\n\
                     The paper's times are a Pentium 4 at 1.8 GHz (2006); ours are this machine, one core.\n\n{}",
                    table::STEPS,
                    table::markdown(&t)
                ))?;
            }
        }
        Command::Release {
            elements,
            steps,
            bc,
            dt,
            beta1,
            beta2,
            force,
            torque,
            a,
            b,
            length,
            k,
            mu,
            ell,
            m,
            json: _,
            dofs,
            hash,
        } => {
            let mut r = Release::new(
                elements,
                match bc {
                    Bc::Pinned => ReleaseBc::Pinned,
                    Bc::Clamped => ReleaseBc::Clamped,
                },
            );
            r.params = TubeParams {
                length,
                inner_radius: a,
                outer_radius: b,
                stiffness: k,
                twist_stiffness: ell,
                density: mu,
                damping: m,
            };
            r.newmark = Newmark { dt, beta1, beta2 };
            r.tip_force = force;
            r.tip_torque = torque;
            let report = release::run(&r, steps, dofs, hash).map_err(release_error)?;
            print_json(&report)?;
        }
        Command::Report { json, quick, out } => {
            // Before minutes of measuring: the directory must be there to write to.
            std::fs::create_dir_all(&out).map_err(|e| format!("--out {}: {e}", out.display()))?;
            let r = report::run(quick).map_err(|e| e.to_string())?;
            report::write(&r, &out)?;
            if json {
                print_json(&r)?;
            } else {
                self::out(&report::markdown(&r))?;
                note(&format!(
                    "tube-bench: wrote {}/benchmarks.md and its charts",
                    out.display()
                ));
            }
        }
        Command::Run { file, json: _, csv } => {
            let report = tube_bench::run_file::run(&file, csv, &mut |t: &str| out(t))?;
            if !csv {
                print_json(&report)?;
            }
        }
        Command::Soak { steps, threads, .. } => {
            let r = tube_bench::soak::run(steps, threads)?;
            print_json(&r)?;
            if !(r.identical && r.finite) {
                return Err(Failure::Message("the soak runs differ or diverged".into()));
            }
        }
        Command::Large { quick, json } => {
            let r = tube_bench::large::run(quick);
            if json {
                print_json(&r)?;
            } else {
                out(&tube_bench::large::markdown(&r))?;
            }
        }
        Command::Cable { elements, dt, runs } => {
            print_json(&tube_bench::large::real_time_release(elements, dt, runs)?)?;
        }
        Command::Orders { json } => {
            let o = orders::run().map_err(|e| e.to_string())?;
            if json {
                print_json(&o)?;
            } else {
                out(&orders::markdown(&o))?;
            }
        }
        Command::Cond {
            elements,
            iterations,
            json,
        } => {
            let rows = cond::run(&elements, iterations).map_err(|e| e.to_string())?;
            if json {
                print_json(&rows)?;
            } else {
                out(&cond::markdown(&rows))?;
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // `--help` and `--version` to stdout (exit 0), misuse to stderr
        // (exit 2), as clap does, but through `out`: a closed or full
        // stdout is reported, not ignored.
        Err(e) if !e.use_stderr() => {
            return match out(&e.render().to_string()) {
                Ok(()) => ExitCode::SUCCESS,
                Err(Failure::BrokenPipe) => ExitCode::from(141),
                Err(Failure::Message(m)) => {
                    note(&format!("tube-bench: error: {m}"));
                    ExitCode::FAILURE
                }
            };
        }
        Err(e) => {
            note(e.render().to_string().trim_end());
            return ExitCode::from(2);
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of our output has gone (`tube-bench … | head`): stop
        // quietly, as a Unix tool killed by SIGPIPE does (Rust ignores the
        // signal, so we see EPIPE instead), and with the status a shell
        // shows for that, 128 + SIGPIPE (13) = 141: non-zero, so
        // `set -o pipefail` still sees that the output was cut short.
        Err(Failure::BrokenPipe) => ExitCode::from(141),
        Err(Failure::Message(e)) => {
            note(&format!("tube-bench: error: {e}"));
            ExitCode::FAILURE
        }
    }
}
