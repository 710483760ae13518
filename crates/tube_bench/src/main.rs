//! `tube-bench`: reproduce the paper's Table 1, run the release scenario,
//! measure convergence orders and condition numbers.

use clap::{Parser, Subcommand, ValueEnum};
use nalgebra::Vector3;
use std::process::ExitCode;
use tube_bench::alloc::CountingAllocator;
use tube_bench::{cond, orders, release, report, table};
use tube_spline::scenario::{Release, ReleaseBc};
use tube_spline::{Newmark, TubeParams};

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

fn print_json<T: serde::Serialize>(v: &T) -> Result<(), String> {
    println!("{}", serde_json::to_string(v).map_err(|e| e.to_string())?);
    Ok(())
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Table { json } => {
            let t = table::run().map_err(|e| e.to_string())?;
            if json {
                print_json(&t)?;
            } else {
                println!(
                    "Table 1 of the paper reproduced: release scenario, PaperClamp at node 0, dt = 0.005,"
                );
                println!(
                    "errors after {} steps against the 128-element run at shared nodes.",
                    table::STEPS
                );
                println!(
                    "The paper's times are a Pentium 4 at 1.8 GHz (2006); ours are this machine, one core.\n"
                );
                print!("{}", table::markdown(&t));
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
            let report = release::run(&r, steps, dofs, hash).map_err(|e| e.to_string())?;
            print_json(&report)?;
        }
        Command::Report { json, quick, out } => {
            let r = report::run(quick).map_err(|e| e.to_string())?;
            report::write(&r, &out)?;
            if json {
                print_json(&r)?;
            } else {
                print!("{}", report::markdown(&r));
                eprintln!(
                    "tube-bench: wrote {}/benchmarks.md and its charts",
                    out.display()
                );
            }
        }
        Command::Run { file, json: _, csv } => {
            let (report, table) = tube_bench::run_file::run(&file, csv)?;
            match table {
                Some(t) => print!("{t}"),
                None => print_json(&report)?,
            }
        }
        Command::Soak { steps, threads, .. } => {
            let r = tube_bench::soak::run(steps, threads.max(1)).map_err(|e| e.to_string())?;
            print_json(&r)?;
            if !(r.identical && r.finite) {
                return Err("the soak runs differ or diverged".into());
            }
        }
        Command::Large { quick, json } => {
            let r = tube_bench::large::run(quick);
            if json {
                print_json(&r)?;
            } else {
                print!("{}", tube_bench::large::markdown(&r));
            }
        }
        Command::Cable { elements, dt, runs } => {
            print_json(&tube_bench::large::real_time_release(
                elements,
                dt,
                runs.max(1),
            ))?;
        }
        Command::Orders { json } => {
            let o = orders::run().map_err(|e| e.to_string())?;
            if json {
                print_json(&o)?;
            } else {
                print!("{}", orders::markdown(&o));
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
                print!("{}", cond::markdown(&rows));
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tube-bench: error: {e}");
            ExitCode::FAILURE
        }
    }
}
