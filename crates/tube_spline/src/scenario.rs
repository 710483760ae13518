//! The paper's "release" scenario as model.md defines it: a straight tube
//! along +x, node 0 held, starting from the static equilibrium under a tip
//! force and a tip torque, released (loads removed) at `t = 0` at rest.

use crate::error::Result;
use crate::{Newmark, PaperTube, RestShape, Support, TubeConfig, TubeModel, TubeParams};
use nalgebra::Vector3;

/// How node 0 is held.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReleaseBc {
    /// `Fixed`: values held (the physical clamp of this model).
    Pinned,
    /// `PaperClamp`: all DOFs held (the paper's Table 1).
    Clamped,
}

/// The release scenario's inputs (defaults: the paper's benchmark).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Release {
    /// Number of elements `Nelt`.
    pub elements: usize,
    /// Supports: pinned or clamped.
    pub bc: ReleaseBc,
    /// The tube.
    pub params: TubeParams,
    /// Time step and Newmark parameters.
    pub newmark: Newmark,
    /// Tip force \[N\] of the initial static state.
    pub tip_force: Vector3<f64>,
    /// Tip torque \[N·m\] of the initial static state.
    pub tip_torque: Vector3<f64>,
}

impl Release {
    /// The benchmark's defaults with `elements` elements and the given support.
    pub fn new(elements: usize, bc: ReleaseBc) -> Self {
        Self {
            elements,
            bc,
            params: TubeParams::paper_benchmark(),
            newmark: Newmark::average_acceleration(0.005),
            tip_force: Vector3::new(0.0, 0.2, 0.0),
            tip_torque: Vector3::new(0.0, 0.0, 0.05),
        }
    }

    /// The tube's configuration.
    pub fn config(&self) -> TubeConfig {
        TubeConfig {
            params: self.params,
            elements: self.elements,
            rest: RestShape::along_x(),
            supports: vec![match self.bc {
                ReleaseBc::Pinned => Support::fixed(0),
                ReleaseBc::Clamped => Support::paper_clamp(0),
            }],
            newmark: self.newmark,
        }
    }

    /// Build the tube in its released initial state.
    pub fn build(&self) -> Result<PaperTube> {
        let mut tube = PaperTube::new(self.config())?;
        self.initialise(&mut tube)?;
        Ok(tube)
    }

    /// Put an already built tube into the released initial state.
    pub fn initialise(&self, tube: &mut PaperTube) -> Result<()> {
        let l = self.params.length;
        tube.clear_loads();
        tube.add_point_force(l, self.tip_force)?;
        tube.add_point_torque(l, self.tip_torque)?;
        tube.solve_static()?;
        tube.clear_loads();
        tube.recompute_acceleration()
    }
}

/// Errors of one exact-mode run, relative to the amplitude, as the max over
/// 8 samples per element (ends included).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeError {
    /// Against `T_newmark(t) sin(κ s)`, the Newmark-exact modal solution:
    /// the spatial error alone.
    pub space: f64,
    /// Against the continuum solution `T(t) sin(κ s)`.
    pub full: f64,
}

/// A single exact mode of model.md (`Fixed` at node 0, free tip), on the
/// transverse y component of one field of the benchmark tube along +x.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeRun {
    /// The tube.
    pub params: TubeParams,
    /// The field whose mode runs.
    pub field: crate::Field,
    /// Mode number `n ≥ 1`.
    pub mode: usize,
    /// Number of elements `Nelt`.
    pub elements: usize,
    /// Time step \[s\].
    pub dt: f64,
    /// Steps to run.
    pub steps: usize,
}

impl ModeRun {
    /// Start from `A sin(κ_n s)` at rest (Hermite-interpolated), step, and
    /// compare with the exact solutions.
    pub fn run(&self) -> Result<ModeError> {
        use crate::exact::{self, StringMode};
        use crate::{Field, NodeDofs};
        let newmark = Newmark::average_acceleration(self.dt);
        let p = self.params;
        let mut tube = PaperTube::new(TubeConfig {
            params: p,
            newmark,
            ..TubeConfig::paper_benchmark(self.elements)
        })?;
        let amp = 0.1;
        let wave_speed = match self.field {
            Field::Position => exact::position_wave_speed(&p),
            Field::Rotation => exact::rotation_wave_speed(&p, false),
        };
        let m = StringMode {
            n: self.mode,
            length: p.length,
            wave_speed,
            gamma: exact::damping_rate(&p),
            amplitude: amp,
        };
        let along_y = |(u, d1, d2): (f64, f64, f64)| NodeDofs {
            value: Vector3::new(0.0, u, 0.0),
            d1: Vector3::new(0.0, d1, 0.0),
            d2: Vector3::new(0.0, d2, 0.0),
        };
        tube.interpolate_state(self.field, |s| along_y(m.shape(s)), |_| NodeDofs::default())?;
        tube.recompute_acceleration()?;
        for _ in 0..self.steps {
            tube.step()?;
        }
        let t = self.steps as f64 * self.dt;
        let tn = exact::newmark_time_factor(m.omega(), m.gamma, &newmark, self.steps);
        let (mut space, mut full): (f64, f64) = (0.0, 0.0);
        let samples = 8 * self.elements;
        for i in 0..=samples {
            let s = p.length * i as f64 / samples as f64;
            let u = tube.field_at(self.field, s)?.value.y;
            space = space.max((u - tn * m.shape(s).0).abs());
            full = full.max((u - m.displacement(s, t)).abs());
        }
        Ok(ModeError {
            space: space / amp,
            full: full / amp,
        })
    }
}

/// The robustness soak: the 128-element release tube (pinned, released
/// from a 3-D static state) with seeded random loads changed every 100
/// steps: a point force of up to 0.2 N per component at a random `s`, a
/// torque a tenth of it elsewhere, gravity up to ±0.5 m/s².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Soak {
    /// Number of elements `Nelt`.
    pub elements: usize,
    /// Seed of the load sequence.
    pub seed: u64,
}

impl Default for Soak {
    fn default() -> Self {
        Self {
            elements: 128,
            seed: 99,
        }
    }
}

/// What a soak run saw.
#[derive(Clone, Debug, PartialEq)]
pub struct SoakOutcome {
    /// The bits of X and V of every DOF at the end.
    pub bits: Vec<u64>,
    /// Largest tip displacement seen (every 1000 steps) \[m\].
    pub largest_tip: f64,
}

impl Soak {
    /// Run `steps` steps.
    pub fn run(&self, steps: usize) -> Result<SoakOutcome> {
        let mut rng = crate::testing::SplitMix64::new(self.seed);
        let mut r = Release::new(self.elements, ReleaseBc::Pinned);
        r.tip_force = Vector3::new(0.1, 0.2, -0.3);
        r.tip_torque = Vector3::new(0.02, -0.01, 0.05);
        let mut tube = r.build()?;
        let l = r.params.length;
        let mut largest: f64 = 0.0;
        for i in 0..steps {
            if i % 100 == 0 {
                tube.clear_loads();
                let s = rng.uniform(0.0, l);
                let f = Vector3::new(
                    rng.uniform(-0.2, 0.2),
                    rng.uniform(-0.2, 0.2),
                    rng.uniform(-0.2, 0.2),
                );
                tube.add_point_force(s, f)?;
                tube.add_point_torque(rng.uniform(0.0, l), f * 0.1)?;
                tube.set_gravity(Vector3::new(0.0, rng.uniform(-0.5, 0.5), 0.0))?;
            }
            tube.step()?;
            if i % 1000 == 999 {
                largest = largest.max(
                    tube.node_dofs(crate::Field::Position, self.elements)?
                        .value
                        .norm(),
                );
            }
        }
        let (x, v, _) = tube.state();
        let bits = x.bits().chain(v.bits()).collect();
        Ok(SoakOutcome {
            bits,
            largest_tip: largest,
        })
    }
}
