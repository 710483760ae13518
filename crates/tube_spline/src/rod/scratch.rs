//! The step's scratch space, apart from the rod's state: buffers each stage
//! overwrites before it reads them, sized once when the rod is built (no
//! allocation in a step). Nothing here outlives the call that fills it,
//! except the Anderson history of the lazy solver, which lives across the
//! iterations of one solve.

use super::{RodSupport, anderson, factor};
use crate::banded::SymBand;

#[derive(Clone, Debug)]
pub(super) struct Scratch {
    /// The residual at the iterate \[N per flat row\].
    pub res: Vec<f64>,
    /// A Newton increment (flat rows).
    pub dx: Vec<f64>,
    /// The step's inertia term `2/dt M v₀` (flat rows).
    pub rhs: Vec<f64>,
    /// A product or solve of the moment (flat rows).
    pub tmp: Vec<f64>,
    /// `x - x_start` (flat rows).
    pub moved: Vec<f64>,
    /// One 3-vector a row (the isotropic bending's products).
    pub lanes: Vec<[f64; 3]>,
    pub lanes_out: Vec<[f64; 3]>,
    /// `v`, `v_mid` at the start of a checked midpoint step (to take it again).
    pub v_start: Vec<[f64; 3]>,
    pub v_mid_start: Vec<[f64; 3]>,
    /// Flat indices of the held rows.
    pub held: Vec<usize>,
    /// A correction's twist rows and their velocities (`correct_state`).
    pub twist: [Vec<[f64; 1]>; 2],
    /// The prescribed supports while a halved step interpolates them.
    pub supports: Vec<RodSupport>,
    /// The tangent with the held rows made identity: what the step's
    /// factorisation factors.
    pub work: SymBand,
    /// The stiff modes' velocity filter (`settle`): `D`, `M + κ D` and its factors.
    pub filter_metric: SymBand,
    pub filter_band: SymBand,
    pub filter_factor: factor::RodFactor,
    /// Acceleration of the iterations on an older factorisation.
    pub anderson: anderson::Anderson,
}

impl Scratch {
    /// For `n` flat rows of half-bandwidth `kd`, `rows` vector rows.
    pub fn new(n: usize, kd: usize, rows: usize, kirchhoff: bool) -> Self {
        Self {
            res: vec![0.0; n],
            dx: vec![0.0; n],
            rhs: vec![0.0; n],
            tmp: vec![0.0; n],
            moved: vec![0.0; n],
            lanes: vec![[0.0; 3]; rows],
            lanes_out: vec![[0.0; 3]; rows],
            v_start: vec![[0.0; 3]; rows],
            v_mid_start: vec![[0.0; 3]; rows],
            held: Vec::with_capacity(n),
            twist: Default::default(),
            supports: Vec::new(),
            work: SymBand::zeros(n, kd),
            filter_metric: SymBand::zeros(n, kd),
            filter_band: SymBand::zeros(n, kd),
            filter_factor: factor::RodFactor::new(kirchhoff),
            anderson: anderson::Anderson::new(n),
        }
    }
}
