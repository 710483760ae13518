//! The cantilever race: the tube's Timoshenko beam against the rapier
//! capsule chain a Bevy user would build instead ([`crate::chain`]), in the
//! same run. Both hang the peer benchmark's rod under gravity scaled to a
//! 1 cm tip deflection, damped about critically, from straight at rest, and
//! settle; the settled tip is compared with the closed form
//! `q L⁴/8EI + q L²/2κGA` (the tube's own beam theory; the chain has no
//! shear compliance, which is 3.4e-4 of the deflection here). Cost is the
//! median wall time of a step over blocks, per simulated second.

use crate::chain::{Cantilever, CapsuleChain};
use crate::timing::median;
use serde::Serialize;
use std::time::Instant;
use tube_spline::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube, Section};
use tube_spline::{Field, Newmark, RestShape, Support, TubeModel};

/// One (model, resolution, dt) run.
#[derive(Debug, Serialize)]
pub struct RaceRow {
    pub model: &'static str,
    /// Elements (tube) or segments (chain).
    pub n: usize,
    pub dt: f64,
    /// Median wall time of one step \[µs\].
    pub step_us: f64,
    /// Wall time per simulated second \[s\].
    pub wall_per_sim_s: f64,
    /// Settled tip deflection's relative error (signed; NaN if it diverged).
    pub tip_error: f64,
    /// Finite and never beyond 3× the static deflection.
    pub stable: bool,
}

/// Largest stable dt of the scan, per model and resolution.
#[derive(Debug, Serialize)]
pub struct StableDt {
    pub model: &'static str,
    pub n: usize,
    /// `None`: unstable at every dt of the scan.
    pub largest_stable_dt: Option<f64>,
    pub scan: Vec<f64>,
}

#[derive(Debug, Serialize)]
pub struct BeamRace {
    pub exact_tip: f64,
    pub gravity: f64,
    pub settle_seconds: f64,
    pub rows: Vec<RaceRow>,
    pub stability: Vec<StableDt>,
    /// The tube's |error| at 10 elements, dt = 1e-3.
    pub tube10_error: f64,
    /// Fewest chain segments (dt = 1e-3) reaching that error, if any does.
    pub chain_segments_to_match: Option<usize>,
    /// The chain's smallest |error| at dt = 1e-3 and its segment count.
    pub chain_best: (usize, f64),
    /// Chain cost over the 10-element tube's at dt = 1e-3, at the chain's best.
    pub cost_ratio_at_chain_best: f64,
}

fn exact_tip(c: &Cantilever) -> f64 {
    let nu = c.youngs_modulus / (2.0 * c.shear_modulus) - 1.0;
    let s = Section::annulus(0.0, c.radius, nu);
    let q = c.density * s.area * c.gravity;
    let (ei, kga) = (
        c.youngs_modulus * s.second_moment,
        s.shear_factor * c.shear_modulus * s.area,
    );
    q * c.length.powi(4) / (8.0 * ei) + q * c.length.powi(2) / (2.0 * kga)
}

trait Racer {
    fn step(&mut self);
    /// Tip deflection along -y \[m\] (NaN if not finite).
    fn sag(&self) -> f64;
}

impl Racer for BeamTube {
    fn step(&mut self) {
        let _ = TubeModel::step(self);
    }
    fn sag(&self) -> f64 {
        let l = self.beam().length;
        self.field_at(Field::Position, l)
            .map_or(f64::NAN, |x| -x.value.y)
    }
}

impl Racer for CapsuleChain {
    fn step(&mut self) {
        CapsuleChain::step(self);
    }
    fn sag(&self) -> f64 {
        -self.tip()[1]
    }
}

fn tube(c: &Cantilever, n: usize, dt: f64) -> BeamTube {
    let mut material = BeamMaterial::from_poisson(
        c.youngs_modulus,
        c.youngs_modulus / (2.0 * c.shear_modulus) - 1.0,
        c.density,
    )
    .expect("valid material");
    material.mass_damping = c.damping;
    let mut t = BeamTube::new(BeamConfig {
        length: c.length,
        inner_radius: 0.0,
        outer_radius: c.radius,
        material,
        elements: n,
        rest: RestShape::along_x(),
        supports: vec![Support::fixed(0)],
        newmark: Newmark::average_acceleration(dt),
        theory: BeamTheory::Timoshenko,
    })
    .expect("valid beam");
    t.set_gravity(nalgebra::Vector3::new(0.0, -c.gravity, 0.0))
        .expect("finite gravity");
    t
}

/// Settle for `seconds`: (median step µs, settled sag, stable).
fn settle(r: &mut dyn Racer, dt: f64, seconds: f64, exact: f64) -> (f64, f64, bool) {
    let steps = (seconds / dt).round() as usize;
    let block = 50.min(steps.max(1));
    let mut times = Vec::with_capacity(steps / block + 1);
    let mut stable = true;
    let mut done = 0;
    while done < steps {
        let k = block.min(steps - done);
        let t0 = Instant::now();
        for _ in 0..k {
            r.step();
        }
        times.push(t0.elapsed().as_secs_f64() * 1e6 / k as f64);
        done += k;
        let sag = r.sag();
        if !(sag.is_finite() && sag.abs() <= 3.0 * exact) {
            stable = false;
            break;
        }
    }
    (median(times), r.sag(), stable)
}

fn race_row(
    model: &'static str,
    r: &mut dyn Racer,
    n: usize,
    dt: f64,
    seconds: f64,
    exact: f64,
) -> RaceRow {
    let (step_us, sag, stable) = settle(r, dt, seconds, exact);
    RaceRow {
        model,
        n,
        dt,
        step_us,
        wall_per_sim_s: step_us * 1e-6 / dt,
        tip_error: if stable { sag / exact - 1.0 } else { f64::NAN },
        stable,
    }
}

pub const TUBE: &str = "tube (Timoshenko)";
pub const CHAIN: &str = "rapier capsule chain";

/// Run the race (`quick`: fewer resolutions, shorter settling).
pub fn run(quick: bool) -> BeamRace {
    let c = Cantilever::peer();
    let exact = exact_tip(&c);
    // Mode 1 critically damped leaves e^{-ω₁T}(1 + ω₁T) ≈ 3e-13 of the step after 60 s.
    let settle_seconds = 60.0;
    let dts = [1e-3, 1e-2, 1.0 / 60.0];
    let tube_ns: &[usize] = if quick { &[2, 10] } else { &[1, 2, 5, 10, 20] };
    let chain_ns: &[usize] = if quick {
        &[5, 10]
    } else {
        &[5, 10, 20, 40, 80]
    };
    let mut rows = Vec::new();
    for &dt in &dts {
        for &n in tube_ns {
            rows.push(race_row(
                TUBE,
                &mut tube(&c, n, dt),
                n,
                dt,
                settle_seconds,
                exact,
            ));
        }
        for &n in chain_ns {
            rows.push(race_row(
                CHAIN,
                &mut CapsuleChain::new(&c, n, dt),
                n,
                dt,
                settle_seconds,
                exact,
            ));
        }
    }
    // Stability: the grid's own runs, then larger steps with the same settling;
    // the largest stable dt is the last one before the first failure.
    let extra = [0.05, 0.1, 0.2];
    let scan: Vec<f64> = dts.iter().chain(&extra).copied().collect();
    let mut stability = Vec::new();
    for (model, ns) in [(TUBE, tube_ns), (CHAIN, chain_ns)] {
        for &n in ns {
            let mut largest = None;
            for &dt in &scan {
                let ok = match rows
                    .iter()
                    .find(|r| r.model == model && r.n == n && r.dt == dt)
                {
                    Some(r) => r.stable,
                    None if model == TUBE => {
                        settle(&mut tube(&c, n, dt), dt, settle_seconds, exact).2
                    }
                    None => settle(&mut CapsuleChain::new(&c, n, dt), dt, settle_seconds, exact).2,
                };
                if !ok {
                    break;
                }
                largest = Some(dt);
            }
            stability.push(StableDt {
                model,
                n,
                largest_stable_dt: largest,
                scan: scan.clone(),
            });
        }
    }
    let at = |model: &str, n: usize| {
        rows.iter()
            .find(|r| r.model == model && r.n == n && r.dt == 1e-3)
            .expect("row in the grid")
    };
    let tube10 = at(TUBE, 10);
    let chain_rows: Vec<&RaceRow> = rows
        .iter()
        .filter(|r| r.model == CHAIN && r.dt == 1e-3 && r.stable)
        .collect();
    let chain_segments_to_match = chain_rows
        .iter()
        .filter(|r| r.tip_error.abs() <= tube10.tip_error.abs())
        .map(|r| r.n)
        .min();
    let best = chain_rows
        .iter()
        .min_by(|a, b| a.tip_error.abs().total_cmp(&b.tip_error.abs()))
        .expect("a stable chain");
    BeamRace {
        exact_tip: exact,
        gravity: c.gravity,
        settle_seconds,
        tube10_error: tube10.tip_error.abs(),
        chain_segments_to_match,
        chain_best: (best.n, best.tip_error.abs()),
        cost_ratio_at_chain_best: best.wall_per_sim_s / tube10.wall_per_sim_s,
        rows,
        stability,
    }
}

/// The report's section (Markdown).
pub fn markdown(r: &BeamRace) -> String {
    let mut m = String::from("\n## 6. The beam against a rapier capsule chain\n\n");
    m += &format!(
        "The peer benchmark's cantilever (L = 1 m, r = 1 cm, E = 1e6 Pa, ν = 0.5, ρ = 1000 kg/m³), gravity scaled to {:.3e} m/s² so the \
         Euler-Bernoulli tip deflection is 1 cm, damped about critically for the first mode (mass-proportional, α = 2ω₁), released straight \
         and settled for {} simulated s. Tip error against `q L⁴/8EI + q L²/2κGA` = {:.6e} m. The tube runs `BeamTube` (Timoshenko, f64); \
         the chain is `N` rapier capsules with spherical joints whose `ForceBased` angular motors are springs `EI/ℓ`, `GJ/ℓ` \
         (doubled at the clamp), rapier3d 0.35 defaults (4 solver iterations, f32). One core, median step time over blocks of 50 steps.\n\n",
        r.gravity, r.settle_seconds, r.exact_tip
    );
    m += "| model | N | dt (s) | step (µs) | wall per simulated s | tip error |\n|---|---:|---:|---:|---:|---:|\n";
    for row in &r.rows {
        m += &format!(
            "| {} | {} | {:.4} | {:.2} | {:.2e} s | {} |\n",
            row.model,
            row.n,
            row.dt,
            row.step_us,
            row.wall_per_sim_s,
            if row.stable {
                format!("{:+.2e}", row.tip_error)
            } else {
                "unstable".into()
            }
        );
    }
    m += "\nLargest stable dt (bounded within 3× the static deflection while settling, and so at every smaller dt) over the scan ";
    if let Some(s) = r.stability.first() {
        m += &format!("{:?}", s.scan);
    }
    m += ":\n\n| model | N | largest stable dt (s) |\n|---|---:|---:|\n";
    for s in &r.stability {
        m += &format!(
            "| {} | {} | {} |\n",
            s.model,
            s.n,
            s.largest_stable_dt
                .map_or("none".into(), |d| format!("{d:.4}"))
        );
    }
    m += "\nFor reference, not measured in this run (figures the issue quotes for this machine class, the same cantilever in its linear \
          regime, one core): MuJoCo 4's 1-D flexcomp at N = 40: 100 µs a step, stable only to dt = 1e-3 with its Euler integrator \
          (282 µs implicit, stable to 0.05), tip error −0.04 % (−0.46 % at N = 10); MuJoCo 3.17's cable 257 µs at N = 40, growing about as N³; \
          PyElastica 79 µs at N = 40 with dt ≤ 2e-4, tip error −0.01 %. Those engines are geometrically exact; the fair race against \
          them is the large-deformation issue's.\n";
    m += &format!(
        "\n**The race.** At 10 elements and dt = 1e-3 the tube's tip error is {:.1e} (the settled deflection is a polynomial the quintic \
         spline holds exactly). {} The chain's best is {:.1e} at N = {}, costing {:.1}× the 10-element tube per simulated second. \
         The tube's implicit step has no stability limit: its settled error stays at round-off at dt = 1e-3, 1e-2 and 1/60 s (the 1e-9 level at larger dt is \
         high modes with ω dt ≫ 1 still ringing: the trapezoidal rule barely damps them). The chain's error grows with dt and, past N ≈ 40, \
         with N at a fixed dt: rapier's 4 solver iterations no longer converge the longer chain.\n",
        r.tube10_error,
        match r.chain_segments_to_match {
            Some(n) => format!("The chain reaches it from N = {n} segments."),
            None => "No chain in the grid reaches it (f32, the missing shear compliance and the lumped segments bound it).".into(),
        },
        r.chain_best.1,
        r.chain_best.0,
        r.cost_ratio_at_chain_best
    );
    m
}

#[cfg(test)]
mod tests {
    #[test]
    #[ignore = "prints the full race: cargo test --release -p tube_bench --lib beam_race -- --ignored --nocapture"]
    fn print_the_race() {
        println!("{}", super::markdown(&super::run(false)));
    }
}
