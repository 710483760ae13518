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
    pub elements: usize,
    pub bc: ReleaseBc,
    pub params: TubeParams,
    pub newmark: Newmark,
    /// Tip force [N] of the initial static state.
    pub tip_force: Vector3<f64>,
    /// Tip torque [N·m] of the initial static state.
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
