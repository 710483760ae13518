//! Large deformation: a geometrically exact rod on the same quintic splines.
//!
//! The linear models are linear about the rest shape; a soft tube hanging
//! under its own weight, coiled by an end torque or dragged around a corner
//! is far outside them. [`RodTube`] is the Simo-Reissner (Cosserat) rod with
//! an isotropic section: two quintic Hermite splines in the rest arc length
//! `s` (C², the scaled DOFs of [`crate::basis`], global coordinates): the
//! axis `p(s)` and the *director* `n(s)`, the section's normal (`d = n/|n|`),
//! plus a scalar twist `φ(s)`. Stored energy:
//!
//! `U = ∫ [½ EA (p'·d - 1)² + ½ κGA |p' - (p'·d) d|² + ½ EI |d'|² + ½ GJ φ'²] ds`,
//!
//! kinetic energy `T = ½ ∫ [ρA |ṗ|² + ρI |ṅ|² + ρJ φ̇²] ds`.
//!
//! ## Why this form
//!
//! - **No rotation parameters for bending.** The section's bending
//!   rotation is the director's direction, a vector field, so no rotation
//!   vector can reach the `|Θ| = 2π` singularity: a tube rolled into a full
//!   circle, or several, is as regular as a straight one.
//! - **Twist is a scalar.** The section turns by `φ(s)` about `d` relative
//!   to the director's parallel-transported (Bishop) frame, carried along
//!   `s` from the base frame at `s = 0` and in time from step to step
//!   ([`RodTube::base_frame`]); any number of full turns is a number like
//!   any other. For the annulus (isotropic bending) the material frame does
//!   not enter the bending energy, so `φ` has a linear system of its own
//!   (half-bandwidth 5, factored once).
//! - **Frame-indifferent**: a rigid motion of any size stores no energy;
//!   small deformations of a straight rod give the linear Timoshenko beam
//!   ([`crate::beam::BeamTube`]) with the same `EA`, `κGA`, `EI`, `GJ`.
//!   (The paper's model is not the small-deformation limit of any rod: its
//!   `k̂ |X'|²` is a string's energy, not a beam's.)
//! - **Stretch and shear** are Reissner's, so the soft rod of the peer
//!   benchmark (whose shear strain near the clamp is 3 %) matches the
//!   extensible, shearable elastica, and `EA`, `κGA → ∞` the inextensible one.
//!
//! ## The shear-rigid (Kirchhoff) rod
//!
//! With [`BeamTheory::EulerBernoulli`] in its [`BeamConfig`] the rod has
//! no director of its own: the section's normal is the axis' tangent,
//! `d = p'/|p'|`, shear vanishes, and the energy is
//!
//! `U = ∫ [½ EA (|p'| - 1)² + ½ EI |p' × p''|²/|p'|⁴ + ½ GJ φ'²] ds`,
//!
//! `T = ½ ∫ [ρA |ṗ|² + ρJ φ̇²] ds` (no rotary inertia, as the
//! Euler-Bernoulli beam, its small-deformation limit). One spline instead
//! of two: 9 DOFs a node and a band of half-bandwidth 17 instead of 35, no
//! gauge, and no nearly massless director modes. Its continuum limit is
//! the extensible elastica without shear, which for a slender tube is the
//! shearable one to its shear strain (the soft cantilever's tip: 0.73 % in
//! x, 0.11 % in z); `tube-bench large` has both rods' errors and costs. A
//! clamp holds `h p'` (direction and unit stretch, as the Euler-Bernoulli
//! beam's clamp holds the slope). Everything else (supports, loads, twist,
//! frames, the solvers) is the same.
//!
//! ## The real-time (isotropic-bending) rod
//!
//! [`RodBending::Isotropic`] gives the shear-rigid rod the paper's
//! isotropic bending stiffness on `p''`:
//!
//! `U = ∫ [½ EA (|p'| - 1)² + ½ EI |p''|² + ½ GJ φ'²] ds`.
//!
//! Where the rod does not stretch (`|p'| = 1`, so `p'' ⊥ p'`) `|p''|` is
//! the curvature: the inextensible elastica is its limit as for the
//! Kirchhoff rod. Where it stretches by `λ`, `|p''|² = λ'² + λ² θ'²`: its
//! bending is `O(λ - 1)` stiffer (the soft cantilever's 1 % at the clamp:
//! its tip within 0.2 % of the shearable elastica at 16 elements; a tip
//! moment's circle `λ³ L/2π`, 0.3 % small, from `EA (λ - 1) = -EI λ κ²`).
//! The gain: the bending is quadratic, so its force and tangent in a step
//! are one constant matrix (built once, the `isotropic` module), and only the
//! stretch, a 3-vector with a 3×3 Hessian, is evaluated per point.
//!
//! [`RodSolver::SingleSolve`] takes one Newton step a step (with the
//! energy check of the linearised solver), which with a controlled
//! dissipation of 2 is stable on the soft cantilever at every rate
//! measured. [`RodOptions::real_time`] is the two together, the cheapest
//! large-deformation step here (`tube-bench large`).
//!
//! ## Twist and bending
//!
//! Where the section's turn is held further along (two clamps, a twisting
//! load), bending the director's curve turns its transported frame there
//! (the holonomy), which the twist must take up: the twist moment
//! `M = GJ φ'` pulls on the director's curve with `M (d × d')·δd`
//! (`twist_bending`). A rod twisted between clamps buckles at Greenhill's
//! moment (8.99 EI/L clamped, tested within 1 %), and a slack twisted
//! cable forms a loop. In a step the twist the step would end at is taken
//! with each iterate (the coupling implicit, as the midpoint rule is,
//! and, between two holders, the twist's stiffening `(GJ/2ℓ) c cᵀ` added
//! to the step's Jacobian by Sherman–Morrison); in
//! statics the twist is solved again at each iterate, and the tangent's
//! inertia counts the twist's stiffening `(GJ/ℓ) c cᵀ` as a rank-one
//! update. The cable keeps it at the cost of a transport of the frame and
//! a twist solve per iteration, only where the twist can carry a moment.
//!
//! Left out, and its size: `ρI |ṅ|²` is the rotary inertia exactly while
//! `|n| = 1` (the gauge term `½ k_g (|n|² - 1)²` keeps it there; the radial
//! part of `ṅ` is the gauge's own, decoupled motion); the twist's inertia
//! turns with `φ̇` alone (not the transported frame's own spin). The
//! cheaper solvers' energy check lets the axis gain what the twist
//! moment's pull did on it over the step.
//!
//! ## The step
//!
//! The midpoint rule with a discrete gradient (Gonzalez 1996):
//! `M (v₁ - v₀)/dt = f̄ - ∇̄U(x₀, x₁) - α M v̄`, `x₁ - x₀ = dt v̄`,
//! `v̄ = (v₀ + v₁)/2`, where `∇̄U` closes the energy difference exactly at each
//! quadrature point. Without damping `T + U - fᵀx` is then conserved up to
//! the Newton tolerance for any `dt` and any deformation (the trapezoidal
//! rule is not energy-stable for nonlinear rods); with `α > 0` it
//! decreases.
//!
//! The discrete gradient takes strain-invariant form (Simo and Tarnow's
//! idea): the density's derivatives averaged between the *invariants* of
//! the step's two strains, times the invariants' gradients at the mean
//! strain. A section turning rigidly keeps its invariants and feels no
//! force, and angular momentum is kept. Averaged along the straight chord
//! between the two strains instead, a turning chord passes through shorter
//! strains (by `Δθ²/8` for a turn `Δθ` a step), which a stiff stretch
//! answers with a push that slows a stiff rod's swing at game steps
//! (docs/benchmarks.md, section 7). Its tangent (gradients at the mean
//! strain on both sides, where the exact one takes one at the step's end)
//! is off by `O(|Δy|)`, which the iterations converge through linearly; a
//! failed step's halves take the Hessian at the mean strain instead
//! (`energy::StepTangent`), which converges through a whip.
//!
//! Each step solves for `x₁` by Newton iterations on the
//! residual `r(x₁)` with the tangent `F = (2/dt² + α/dt) M + ½ K(x̄)`,
//! block-tridiagonal with one block a node (18 DOFs; the Kirchhoff rod's 9),
//! stored as a band of half-bandwidth 35 (17) and refactored as
//! [`RodSolver`] says, by blocks ([`crate::banded::BlockLdlt`]: 2–3×
//! faster than the band factorisation at 9 rows a block, 1.3–1.6× at 18).
//! The linear models are the same interface with one exact Newton step and
//! a constant `F`.
//!
//! Supports: holding position fixes `p` at the node (`PaperClamp`: also
//! `p'`, `p''`); holding rotation fixes the director there (the clamp's
//! third axis) and the twist `φ` (`PaperClamp`: also `n'`, `n''`, `φ'`,
//! `φ''`: every DOF of the node, as in the paper's clamp).
//!
//! With controlled dissipation every eighth step ends by filtering the
//! stiff modes' velocity, which the midpoint rule leaves flipping sign
//! (`settle`).
//!
//! The code, stage by stage: `build` (layout, quadrature, mass, rest state)
//! → `step` (what the residual balances, the held rows) → `assemble`
//! (residual and tangent, point by point; `isotropic` the real-time cable's
//! fast path, `energy` the densities and discrete gradients) → `solve`
//! (factorisation and Newton; `factor`, `anderson`) → `integrate` (the
//! midpoint step, its halving and energy checks) → `settle` → the twist
//! (`frames`, `free_twist`, `twist_bending`); `statics` beside the step.
//! The state is [`RodTube`]'s; the buffers the stages overwrite are apart
//! in `scratch`.
//!
//! ## Example
//!
//! The soft cantilever (1 m, r = 1 cm, E = 1e6 Pa) clamped horizontally
//! hangs under its own weight as the elastica says:
//!
//! ```
//! use nalgebra::Vector3;
//! use tube_spline::beam::{BeamConfig, BeamMaterial, BeamTheory};
//! use tube_spline::exact::elastica::Elastica;
//! use tube_spline::{Newmark, RestShape, RodTube, Support, TubeModel};
//!
//! let mut rod = RodTube::new(BeamConfig {
//!     length: 1.0,                                   // [m]
//!     inner_radius: 0.0,
//!     outer_radius: 0.01,                            // [m]
//!     material: BeamMaterial::from_poisson(1e6, 0.5, 1000.0)?, // E [Pa], ν, ρ [kg/m³]
//!     elements: 8,
//!     rest: RestShape::along_x(),
//!     supports: vec![Support::fixed(0)],             // clamped at s = 0
//!     newmark: Newmark::average_acceleration(1e-3),  // dt [s]
//!     theory: BeamTheory::Timoshenko,                // the Cosserat rod (EulerBernoulli: Kirchhoff)
//! })?;
//! rod.set_gravity(Vector3::new(0.0, 0.0, -9.81))?;
//! rod.solve_static()?;
//! let tip = rod.position_at(1.0)?;
//!
//! let r = rod.rigidities();
//! let weight = 1000.0 * rod.section().area * 9.81; // ρ A g [N/m]
//! let exact = Elastica { length: 1.0, ei: r.ei, ea: Some(r.ea), kga: Some(r.kga),
//!     load: weight, tip_force: [0.0, 0.0], tip_moment: 0.0 }.solve(2000, 40)?;
//! assert!((tip.x - exact.position[0]).abs() < 1e-3 * exact.position[0].abs());
//! assert!((tip.z - exact.position[1]).abs() < 1e-3 * exact.position[1].abs());
//! # Ok::<(), tube_spline::TubeError>(())
//! ```

mod anderson;
mod assemble;
mod build;
mod energy;
mod factor;
mod frames;
mod free_twist;
mod integrate;
mod isotropic;
mod scratch;
mod settle;
mod shape;
mod snapshot;
mod solve;
mod statics;
mod twist_bending;

pub(crate) mod step;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_isotropic;
#[cfg(test)]
mod tests_kirchhoff;

use crate::Field;
use crate::Support;
use crate::banded::SymBand;
use crate::beam::system::LaneSystem;
use crate::beam::{BeamConfig, BeamTheory};
use crate::element::ReferenceElement;
use crate::error::{Result, TubeError, check_finite, check_positive};
use crate::model::{Densities, DofVector, Energies, FieldSample, NodeDofs, TubeModel};
use crate::params::{Holds, Newmark, SupportKind};
use crate::spec::Section;
use crate::spec::{Model, TubeSpec};
use build::{density_of, rod_kind, twist_held_rows};
use energy::{Density, StepTangent, Strain};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// When the rod refactors its tangent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RodSolver {
    /// Full Newton: a fresh tangent and factorisation at every iteration.
    Newton,
    /// Keep the factorisation across iterations and steps while it
    /// converges (Anderson-accelerated): refactor when a step needs more
    /// than `refactor_after` iterations or an increment fails to halve.
    /// Most steps of a smooth motion then cost gradient evaluations and
    /// solves only. At large steps of a violent motion (the soft
    /// cantilever's whip at 1/60 s and 0.05 s) iterations from an earlier
    /// step's tangent can settle on another solution of the step's
    /// equations: 2–5× Newton's trajectory error in `tube-bench large`.
    Lazy {
        /// Iterations of one step after which it refactors.
        refactor_after: usize,
    },
    /// A fresh tangent at the start of each step, and solves with it
    /// (Anderson-accelerated) only until the increment is below 1e-7 L
    /// (not the tolerance) and its energy `δᵀ F δ` below what moving the
    /// rod's mass by 1e-7 L costs (a stiff stretch's unconverged
    /// micrometre is a large force): energy conserved to that bound
    /// instead of round-off (tested to 1e-7 of the work of the soft
    /// Kirchhoff rod's fall). It refactors within the step only where the iterations
    /// need it (when one fails to halve the increment, or while the
    /// tangent is not positive definite). A step that raised the energy
    /// anyway (constant loads, nothing driven) is taken again with Newton
    /// iterations to the tolerance ([`RodStats::linearised_retries`]), so
    /// the bound never shows as energy from nowhere.
    Linearised,
    /// One Newton step a step: a fresh tangent, one factorisation and one
    /// solve from the predictor (the linearised midpoint step), then the
    /// energy check of [`RodSolver::Linearised`] and a balance: a step
    /// that raised `T + U - fᵀx`, or whose fall in it differs from what
    /// the dissipation took by more than 1e-3 of the stored energy, is
    /// taken again as `Linearised` (one factorisation, a few solves),
    /// checked the same way, so the energy never grows and a stiff rod's
    /// one solve cannot hide an unconverged stretch in the dissipation
    /// (its swing would run fast). A step that cannot be checked
    /// (a support driven, loads changing) iterates as `Linearised`.
    ///
    /// Pair it with a controlled dissipation of 1 or more
    /// ([`RodOptions::dissipation`], [`RodOptions::real_time`]): the
    /// dissipation removes what the one solve leaves in the stiff stretch
    /// modes. On the soft cantilever released from horizontal at 0.05 s
    /// (`tube-bench large`), χ = 0.1 retook about half the steps, χ = 2
    /// about 2 %, with a trajectory error as Newton's.
    SingleSolve,
}

/// [`RodSolver::Linearised`]: the cheapest of the three on the soft
/// cantilever at every `Nelt` and `dt` measured (`tube-bench large`), with
/// Newton's trajectory.
impl Default for RodSolver {
    fn default() -> Self {
        RodSolver::Linearised
    }
}

/// The shear-rigid rod's bending energy.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RodBending {
    /// `½ EI |p' × p''|²/|p'|⁴`: the curvature, exact for any stretch.
    #[default]
    Curvature,
    /// `½ EI |p''|²`: the paper's isotropic stiffness `EI ⊗ I₃`. Exactly
    /// the curvature where the rod does not stretch (the elastica is its
    /// inextensible limit), and `O(λ - 1)` stiffer in bending where it
    /// stretches by `λ` (the soft cantilever: under 1 %). Quadratic, so its
    /// force and tangent in a step are one constant matrix, built once:
    /// only the stretch is evaluated per quadrature point, which makes the
    /// step several times cheaper (`tube-bench large`). The Kirchhoff rod
    /// (`BeamTheory::EulerBernoulli`) only.
    Isotropic,
}

/// Newton settings of a [`RodTube`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RodOptions {
    /// How each step's Newton iterations factor the tangent.
    pub solver: RodSolver,
    /// Converged when the largest increment is below `tolerance × L`
    /// (dimensionless; default 1e-10), each derivative row's increment
    /// weighed by how far it can move its field (the largest value of its
    /// basis function: 16/81 for `h f'`, 0.01728 for `h² f''`).
    pub tolerance: f64,
    /// Iterations before a step fails with [`TubeError::NotConverged`].
    pub max_iterations: usize,
    /// Controlled numerical dissipation `χ ≥ 0` (dimensionless): each step
    /// adds the force `χ/2 H_R Δy` per quadrature point (`H_R = R H₀ Rᵀ`: the
    /// energy's Hessian at rest turned by the section's rotation `R` over
    /// the step, taken from the current iterate for the stiff stretch,
    /// shear and gauge blocks and held for the bending block once the
    /// iterates are near the step's solution, so rigid motion dissipates
    /// nothing; `Δy` the step's strain change),
    /// which removes `χ/2 Δyᵀ H_R Δy ≥ 0` of energy. A mode of frequency `ω` gets the damping
    /// ratio `χ ω dt / 4`: the stiff, nearly massless modes of the director
    /// (`ω dt ≫ 1`), which the midpoint rule would leave flipping sign
    /// every step, are removed in a few steps, while the first bending mode
    /// of the soft rod at `dt = 1/60` s keeps 99.8 % of its amplitude a
    /// period. `χ = 0` conserves energy exactly, but then nothing removes
    /// those modes and a violent motion (the soft rod whipping after its
    /// fall) can stall Newton's method. Default 0.1. (The material's
    /// stiffness-proportional damping `β` \[s\] acts through the same
    /// metric, `β H_R Δy / dt`: `χ` is `β = χ dt / 2`, in steps.)
    pub dissipation: f64,
    /// The shear-rigid rod's bending energy (default: the curvature).
    pub bending: RodBending,
}

impl Default for RodOptions {
    fn default() -> Self {
        Self {
            solver: RodSolver::default(),
            tolerance: 1e-10,
            max_iterations: 30,
            dissipation: 0.1,
            bending: RodBending::Curvature,
        }
    }
}

impl RodOptions {
    /// The cheapest step this crate has for a large-deformation rod, for
    /// real-time scenes: one solve a step ([`RodSolver::SingleSolve`]),
    /// controlled dissipation χ = 2, and the isotropic bending
    /// ([`RodBending::Isotropic`]: one constant bending matrix). For the
    /// shear-rigid rod (`BeamTheory::EulerBernoulli`); its costs and errors
    /// against the other options are in `tube-bench large`.
    pub fn real_time() -> Self {
        Self {
            solver: RodSolver::SingleSolve,
            dissipation: 2.0,
            bending: RodBending::Isotropic,
            ..Self::default()
        }
    }

    /// The isotropic bending is the shear-rigid rod's only.
    fn fits(&self, lay: Layout) -> Result<()> {
        if self.bending == RodBending::Isotropic && !lay.kirchhoff {
            return Err(TubeError::InvalidParameter {
                field: "bending",
                value: 0.0,
                reason: "isotropic bending is the shear-rigid rod's (BeamTheory::EulerBernoulli)",
            });
        }
        Ok(())
    }

    fn validate(&self) -> Result<()> {
        check_positive("tolerance", self.tolerance)?;
        check_finite("dissipation", &[self.dissipation])?;
        if self.dissipation < 0.0 {
            return Err(TubeError::InvalidParameter {
                field: "dissipation",
                value: self.dissipation,
                reason: "must be >= 0",
            });
        }
        if self.max_iterations == 0 {
            return Err(TubeError::InvalidParameter {
                field: "max_iterations",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        if let RodSolver::Lazy { refactor_after: 0 } = self.solver {
            return Err(TubeError::InvalidParameter {
                field: "refactor_after",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        Ok(())
    }
}

/// Work counters since construction (for benchmarks and the report).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RodStats {
    /// Newton solves (one per increment).
    pub iterations: u64,
    /// Tangent assemblies and factorisations.
    pub refactors: u64,
    /// Iterations of the last step.
    pub last_iterations: usize,
    /// [`RodSolver::Linearised`] and [`RodSolver::SingleSolve`] steps that
    /// raised the energy and were taken again with iterations (a one-solve
    /// step counts again if its linearised retake raised it too).
    pub linearised_retries: u64,
}

/// One Gauss point of the reference element: weight and the basis'
/// values and first and second derivatives in `s` for the scaled DOFs
/// (`N'/h` \[1/m\], `N''/h²` \[1/m²\]).
#[derive(Clone, Copy, Debug)]
struct QuadPoint {
    weight: f64,
    value: [f64; 6],
    d1: [f64; 6],
    d2: [f64; 6],
}

/// A point torque \[N·m\] at local coordinate `xi` of element `element`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PointTorque {
    element: usize,
    xi: f64,
    torque: Vector3<f64>,
}

/// A support as the rod holds it.
#[derive(Clone, Copy, Debug)]
struct RodSupport {
    node: usize,
    kind: SupportKind,
    holds: Holds,
    /// Targets of the node's scaled axis rows (`p`, `h p'`, `h² p''`), total \[m\].
    target: [Vector3<f64>; 3],
    /// The clamp frame; its third column is the director held.
    frame: Rotation3<f64>,
    /// `PaperClamp` holding rotation: the targets of the director's scaled
    /// derivative rows (`h n'`, `h² n''`).
    director: [Vector3<f64>; 2],
}

/// Section rigidities of a rod, to give them directly (a cable with
/// measured stiffnesses, or the inextensible limit): `EA`, `κGA` \[N\],
/// `EI`, `GJ` [N·m²].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RodRigidities {
    /// Axial `EA` \[N\].
    pub ea: f64,
    /// Shear `κGA` \[N\].
    pub kga: f64,
    /// Bending `EI` \[N·m²\].
    pub ei: f64,
    /// Torsion `GJ` \[N·m²\].
    pub gj: f64,
}

impl RodRigidities {
    fn validate(&self) -> Result<()> {
        check_positive("ea", self.ea)?;
        check_positive("kga", self.kga)?;
        check_positive("ei", self.ei)?;
        check_positive("gj", self.gj)
    }
}

/// Which rod, from [`BeamConfig::theory`]: its vector rows per node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Layout {
    /// Shear-rigid (Kirchhoff): the director is the axis' tangent, no rows of its own.
    pub kirchhoff: bool,
}

impl Layout {
    /// Vector rows per node: axis `p`, `h p'`, `h² p''`, and for the
    /// Cosserat rod the director `n`, `h n'`, `h² n''`.
    #[inline]
    pub fn per_node(self) -> usize {
        if self.kirchhoff { 3 } else { 6 }
    }

    /// Vector row of axis DOF `k` (0 value, 1 `h p'`, 2 `h² p''`) of node `j`.
    #[inline]
    pub fn axis(self, j: usize, k: usize) -> usize {
        self.per_node() * j + k
    }

    /// Vector row of director DOF `k` of node `j` (Cosserat only).
    #[inline]
    pub fn director(self, j: usize, k: usize) -> usize {
        debug_assert!(!self.kirchhoff, "the Kirchhoff rod has no director rows");
        6 * j + 3 + k
    }

    /// The strain's director (unnormalised): `n`, or the Kirchhoff rod's `p'`.
    #[inline]
    pub fn director_of(self, y: &energy::Strain) -> Vector3<f64> {
        if self.kirchhoff { y[0] } else { y[1] }
    }

    /// The strain slots `(a, n, m)` the energy uses.
    #[inline]
    pub fn slots(self) -> &'static [usize] {
        if self.kirchhoff { &[0, 2] } else { &[0, 1, 2] }
    }

    /// Gauss points per element: exact for the linear limit (the Cosserat
    /// director's values squared are degree 10), with room for the rational
    /// energy of large bending. The Kirchhoff rod's linear limit needs 5
    /// (`(p'·t)²` is degree 8), but 5 doubled its static error of the soft
    /// cantilever at Nelt 4–6 for 15 % less time a step: it keeps 6.
    #[inline]
    pub fn quadrature_points(self) -> usize {
        6
    }

    /// Half-bandwidth of the axis-and-director band (two nodes' rows, less one).
    pub fn half_bandwidth(self) -> usize {
        6 * self.per_node() - 1
    }
}

/// The large-deformation rod (see the module docs).
#[derive(Clone, Debug)]
pub struct RodTube {
    beam: BeamConfig,
    lay: Layout,
    /// What [`TubeModel::spec`] answers (kept with `beam` and `options`).
    spec: TubeSpec,
    section: Section,
    rigidities: RodRigidities,
    density: Density,
    options: RodOptions,
    h: f64,
    rest_frame: Rotation3<f64>,
    origin: Vector3<f64>,
    quad: Vec<QuadPoint>,
    /// Vector rows: per node `p`, `h p'`, `h² p''`, `n`, `h n'`, `h² n''`
    /// (total, \[m\] and dimensionless), and their rates.
    x: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
    /// `x` at the start of the (sub-)step being solved.
    x_start: Vec<[f64; 3]>,
    /// `x`, `v` before the step (restored if it fails).
    x_saved: Vec<[f64; 3]>,
    /// The frames' transported normals at the nodes (see [`frames::NodeNormals`]).
    normals: frames::NodeNormals,
    v_saved: Vec<[f64; 3]>,
    /// Mean velocity over the last (sub-)step, `(x₁ - x₀)/dt`: the
    /// predictor, and the velocity reported for the director.
    v_mid: Vec<[f64; 3]>,
    v_mid_saved: Vec<[f64; 3]>,
    /// `∂²ψ/∂y²` at rest (positive semi-definite): the metric of the
    /// controlled dissipation.
    rest_hessian: energy::Hessian,
    /// The rest tangent (unit).
    rest_tangent: Vector3<f64>,
    /// The dissipation's metric `H_R` per Gauss point, and whether the
    /// step's Newton iterations hold it fixed (see `RodOptions::dissipation`).
    metric: Vec<[[Matrix3<f64>; 3]; 3]>,
    metric_frozen: bool,
    /// The step's tangent (a failed step's halves take it at the mean strain).
    step_tangent: StepTangent,
    /// The blocks `(a, c)` of the rest Hessian that are not zero (the
    /// metric's only ones: the Kirchhoff rod's are `(a, a)` and `(m, m)`).
    metric_blocks: Vec<(usize, usize)>,
    /// Round-off level of the internal forces on one row \[N\].
    residual_floor: f64,
    /// The static tangent's negative eigenvalues at the last static solve.
    unstable: usize,
    /// `(p', n, n')` and `ψ` at each Gauss point of `x`, and of the Newton iterate.
    strain: Vec<Strain>,
    psi: Vec<f64>,
    trial_strain: Vec<Strain>,
    trial_psi: Vec<f64>,
    /// `½ (|p'| - 1)²` at each Gauss point of `x` and of the iterate (the
    /// isotropic-bending rod's discrete gradient).
    stretch: Vec<f64>,
    trial_stretch: Vec<f64>,
    /// `strain`, `psi`, `stretch` before a step, put back if it fails (a
    /// recomputation may differ from them in the last bit).
    strains_saved: (Vec<Strain>, Vec<f64>, Vec<f64>),
    mass: SymBand,
    /// `h M̂` per scalar row of one field (half-bandwidth 5): the mass is
    /// `ρA` times it on the axis and `ρI` on the director, each component
    /// apart ([`RodTube::mass_apply`] uses it instead of `mass`).
    unit_mass: SymBand,
    /// `ρA`, `ρI` \[kg/m, kg·m\].
    inertias: [f64; 2],
    /// Lumped bodies: `(flat row, mass or inertia)` added on the diagonal.
    lumped: Vec<(usize, f64)>,
    /// The tangent last assembled (held rows included).
    tangent: SymBand,
    factor: factor::RodFactor,
    factor_valid: bool,
    /// Generalised forces \[N\] (point forces, force density) on the rows,
    /// now and at the start of the step.
    load: Vec<[f64; 3]>,
    load_prev: Vec<[f64; 3]>,
    load_changed: bool,
    torques: Vec<PointTorque>,
    torque_density: Vector3<f64>,
    /// The twist moment `GJ φ'` per quadrature point \[N·m\], on the
    /// director's curve (`twist_bending`): the step's start's in a step,
    /// the iterate's in statics.
    twist_moment: Vec<f64>,
    /// The twist rows a step would end at (`couple_step_twist`).
    twist_trial: Vec<[f64; 1]>,
    /// In a step of a rod twisted between two holders: `c = ∂Δψ/∂x` (flat
    /// rows, the transported frame's turn between them) and the weight
    /// `GJ/(2ℓ)` of the twist's stiffening `c cᵀ` in the step's Jacobian
    /// (0: none), which the solves add by Sherman–Morrison.
    twist_gradient: Vec<f64>,
    twist_gradient_weight: f64,
    /// The elements between the two holders.
    twist_span: (usize, usize),
    /// `∫ φ_r ds` per scalar row of one field (the load vector of a unit density).
    dens_scalar: Vec<f64>,
    densities: Densities,
    supports: Vec<RodSupport>,
    /// Twist `φ` \[rad\] per scaled row (`φ`, `h φ'`, `h² φ''`).
    twist: LaneSystem<1>,
    /// The twist's `x`, `v`, `a` before the step (restored if it fails).
    twist_saved: [Vec<[f64; 1]>; 3],
    /// The Bishop frame at `s = 0` (third column the unit director there).
    base: Rotation3<f64>,
    /// The isotropic-bending rod's constant bending matrices.
    bending: Option<isotropic::Bending>,
    /// Residual at the end of the last step or static solve \[N\].
    last_residual: Vec<[f64; 3]>,
    /// The step's buffers, apart from the state (`scratch`).
    scratch: scratch::Scratch,
    stats: RodStats,
    time: f64,
    steps: u64,
    epoch: u64,
    /// What the bodies lumped into each node hold (`add_node_inertia`).
    bodies: crate::model::LumpedBodies,
}

/// `½ Σ_c v_cᵀ B v_c` of a scalar band `B` over the three lanes of the
/// rows `v(i)`, three lanes at once.
pub(super) fn lanes_half_quadratic(band: &SymBand, v: impl Fn(usize) -> [f64; 3]) -> f64 {
    let kd = band.half_bandwidth();
    let mut sum = 0.0;
    for i in 0..band.order() {
        let row = band.row(i);
        let vi = v(i);
        let mut acc = [0.0; 3];
        for c in 0..3 {
            acc[c] = 0.5 * row[0] * vi[c];
        }
        for m in 1..=kd.min(i) {
            let vm = v(i - m);
            for c in 0..3 {
                acc[c] += row[m] * vm[c];
            }
        }
        sum += (0..3).map(|c| acc[c] * vi[c]).sum::<f64>();
    }
    sum
}

impl RodTube {
    /// The beam configuration the rod was built with.
    pub fn beam(&self) -> &BeamConfig {
        &self.beam
    }

    /// The section constants of the annulus.
    pub fn section(&self) -> &Section {
        &self.section
    }

    /// The tube's own mass, `ρ A L` \[kg\].
    pub(super) fn tube_mass(&self) -> f64 {
        self.beam.material.density * self.section.area * self.beam.length
    }

    /// How many directions the equilibrium of the last static solve is
    /// unstable in: the static tangent's negative eigenvalues there, held
    /// rows apart (Sylvester's inertia of its `L D Lᵀ`). 0: a stable
    /// equilibrium, a minimum of the energy. A solve that lands on an
    /// unstable one (a column past its buckling load, loaded straight)
    /// leaves it along its direction of negative curvature for a stable
    /// branch; this stays above 0 only where that failed, or under torque
    /// loads (point or distributed), which have no potential to descend:
    /// there it counts the symmetric tangent's, and the equilibrium found
    /// (the arc a dead tip moment rolls past a quarter turn is a saddle)
    /// is kept.
    pub fn unstable_directions(&self) -> usize {
        self.unstable
    }

    /// The rigidities in use.
    pub fn rigidities(&self) -> RodRigidities {
        self.rigidities
    }

    /// Newton settings.
    pub fn options(&self) -> RodOptions {
        self.options
    }

    /// Change the Newton settings (the next step refactors). A change of
    /// [`RodOptions::bending`] changes the energy (the state is kept).
    pub fn set_options(&mut self, options: RodOptions) -> Result<()> {
        self.normals.invalidate();
        options.validate()?;
        options.fits(self.lay)?;
        let changed = options.bending != self.options.bending;
        self.options = options;
        let elastic = *self.spec.model.elastic().expect("a rod is physical");
        self.spec.model = rod_kind(self.lay, options)(elastic);
        if changed {
            self.density = density_of(self.lay, &self.rigidities, self.h, options.bending);
            self.refresh_density();
            self.refresh_strain();
        }
        self.factor_valid = false;
        Ok(())
    }

    /// The coefficient of `H_R Δy` in a step of `dt` \[s\]: the controlled
    /// dissipation's `χ/2` and the material's stiffness-proportional damping
    /// `β/dt` (Rayleigh's `β K v` with `v = Δx/dt` and `K` the rest
    /// stiffness turned with the section, so rigid motion is not damped).
    pub(super) fn dissipation_factor(&self, dt: f64) -> f64 {
        0.5 * self.options.dissipation + self.beam.material.stiffness_damping / dt
    }

    /// What follows from the density: the rest Hessian (the dissipation's
    /// metric), its non-zero blocks, and the isotropic bending's matrices.
    fn refresh_density(&mut self) {
        let t = self.rest_tangent;
        let director = if self.lay.kirchhoff {
            Vector3::zeros()
        } else {
            t
        };
        self.rest_hessian = self
            .density
            .hessian(&[t, director, Vector3::zeros()])
            .expect("the rest state has a unit director");
        self.metric_blocks = (0..3)
            .flat_map(|a| (0..3).map(move |c| (a, c)))
            .filter(|&(a, c)| self.rest_hessian.blocks[a][c] != Matrix3::zeros())
            .collect();
        self.bending = self.density.isotropic.then(|| {
            isotropic::Bending::new(
                self.beam.elements,
                self.h,
                self.density.ei,
                self.lay.half_bandwidth(),
            )
        });
    }

    /// Work counters (iterations, refactorisations).
    pub fn stats(&self) -> RodStats {
        self.stats
    }

    /// The Bishop frame at `s = 0`: the frame `φ` is measured from (third
    /// column the unit director).
    pub fn base_frame(&self) -> Rotation3<f64> {
        self.base
    }

    /// Twist angle `φ(s)` \[rad\] of the section about the director,
    /// relative to the parallel-transported frame.
    pub fn twist_at(&self, s: f64) -> Result<f64> {
        let (e, xi) = self.spec.locate(s)?;
        let nb = crate::basis::values(xi);
        Ok((0..6).map(|k| nb[k] * self.twist.x[3 * e + k][0]).sum())
    }

    /// Unit director `d(s)` (the section normal).
    pub fn director_at(&self, s: f64) -> Result<Vector3<f64>> {
        let (e, xi) = self.spec.locate(s)?;
        Ok(self.field_rows(&self.x, 1, e, xi)[0].normalize())
    }

    /// Field `f` (0 axis, 1 director) of element `e` at `xi`: value, d/ds,
    /// d²/ds². The Kirchhoff rod's director is the axis' tangent `p'`
    /// (unnormalised, as the Cosserat director `n`), and its derivatives.
    fn field_rows(&self, x: &[[f64; 3]], f: usize, e: usize, xi: f64) -> [Vector3<f64>; 3] {
        let b = crate::basis::evaluate(xi);
        let h = self.h;
        let mut out = [Vector3::zeros(); 3];
        if f == 1 && self.lay.kirchhoff {
            let d3 = crate::basis::third_derivatives(xi);
            for k in 0..6 {
                let q = Vector3::from(x[self.lay.axis(e + k / 3, k % 3)]);
                out[0] += q * (b.d1[k] / h);
                out[1] += q * (b.d2[k] / (h * h));
                out[2] += q * (d3[k] / (h * h * h));
            }
            return out;
        }
        for k in 0..6 {
            let (j, kk) = (e + k / 3, k % 3);
            let row = if f == 0 {
                self.lay.axis(j, kk)
            } else {
                self.lay.director(j, kk)
            };
            let q = Vector3::from(x[row]);
            out[0] += q * b.value[k];
            out[1] += q * (b.d1[k] / h);
            out[2] += q * (b.d2[k] / (h * h));
        }
        out
    }

    /// The director's scaled rows at node `j` (`n`, `h n'`, `h² n''`; the
    /// Kirchhoff rod's from its axis, `n = p'`).
    fn director_rows_at(&self, x: &[[f64; 3]], j: usize) -> [Vector3<f64>; 3] {
        if !self.lay.kirchhoff {
            return [0, 1, 2].map(|k| Vector3::from(x[self.lay.director(j, k)]));
        }
        let (e, xi) = if j == 0 { (0, 0.0) } else { (j - 1, 1.0) };
        let r = self.field_rows(x, 1, e, xi);
        [r[0], r[1] * self.h, r[2] * (self.h * self.h)]
    }

    /// Rest rows (scaled, total) of node `j`: axis then director.
    fn rest_rows(&self, j: usize) -> [Vector3<f64>; 6] {
        let t = self.rest_frame * Vector3::z();
        let z = Vector3::zeros();
        [
            self.origin + t * (j as f64 * self.h),
            t * self.h,
            z,
            t,
            z,
            z,
        ]
    }

    /// Rest state, zero velocity, base frame the rest frame.
    fn reset_state(&mut self) {
        let per = self.lay.per_node();
        for j in 0..=self.beam.elements {
            let r = self.rest_rows(j);
            for (k, rk) in r.iter().enumerate().take(per) {
                self.x[per * j + k] = (*rk).into();
            }
        }
        self.v.iter_mut().for_each(|r| *r = [0.0; 3]);
        self.v_mid.iter_mut().for_each(|r| *r = [0.0; 3]);
        self.base = self.rest_frame;
        self.twist.x.iter_mut().for_each(|r| *r = [0.0]);
        self.twist.v.iter_mut().for_each(|r| *r = [0.0]);
        self.twist.a.iter_mut().for_each(|r| *r = [0.0]);
        self.refresh_strain();
        self.time = 0.0;
        self.steps = 0;
        self.factor_valid = false;
    }

    /// Strains and energy densities of the current state.
    fn refresh_strain(&mut self) {
        let x = std::mem::take(&mut self.x);
        self.trial_strains(&x);
        self.x = x;
        std::mem::swap(&mut self.strain, &mut self.trial_strain);
        std::mem::swap(&mut self.psi, &mut self.trial_psi);
        std::mem::swap(&mut self.stretch, &mut self.trial_stretch);
    }

    /// Strains, stretch energies and energy densities of `x` into the
    /// `trial_*` slots; `false` if a section collapsed (its density is
    /// then infinite).
    pub(super) fn trial_strains(&mut self, x: &[[f64; 3]]) -> bool {
        let mut whole = true;
        let nq = self.quad.len();
        for e in 0..self.beam.elements {
            for (q, qp) in self.quad.iter().enumerate() {
                let y = strain_of(self.lay, x, e, qp);
                let idx = e * nq + q;
                self.trial_strain[idx] = y;
                self.trial_stretch[idx] = isotropic::stretch_energy(&y[0]);
                let psi = self.density.value(&y);
                whole &= psi.is_some();
                self.trial_psi[idx] = psi.unwrap_or(f64::INFINITY);
            }
        }
        whole
    }

    fn before_load_change(&mut self) {
        if !self.load_changed {
            self.load_prev.copy_from_slice(&self.load);
            self.load_changed = true;
        }
        self.twist.before_load_change();
    }

    /// Elastic energy of bending, stretch and shear \[J\].
    fn elastic_axis(&self) -> f64 {
        let mut u = 0.0;
        for e in 0..self.beam.elements {
            for (q, qp) in self.quad.iter().enumerate() {
                u += qp.weight * self.h * self.psi[e * self.quad.len() + q];
            }
        }
        u
    }

    /// `out = M v` (flat rows) through the per-field scalar band: 12 flops
    /// per entry instead of the 71 of the coupled band.
    pub(crate) fn mass_apply(&self, v: &[f64], out: &mut [f64]) {
        if self.lay.kirchhoff {
            // One field, its rows the scalar band's: three lanes at once.
            let rho = self.inertias[0];
            self.unit_mass
                .mul_lanes::<3>(v.as_chunks::<3>().0, out.as_chunks_mut::<3>().0);
            out.iter_mut().for_each(|o| *o *= rho);
            for &(i, m) in &self.lumped {
                out[i] += m * v[i];
            }
            return;
        }
        out.iter_mut().for_each(|o| *o = 0.0);
        let per = self.lay.per_node();
        let flat_of = |r: usize, f: usize, c: usize| 3 * (per * (r / 3) + 3 * f + r % 3) + c;
        for i in 0..self.unit_mass.order() {
            let row = self.unit_mass.row(i);
            for (f, rho) in self.inertias.iter().enumerate().take(per / 3) {
                for c in 0..3 {
                    let fi = flat_of(i, f, c);
                    let mut acc = row[0] * v[fi];
                    for m in 1..=5.min(i) {
                        let fj = flat_of(i - m, f, c);
                        acc += row[m] * v[fj];
                        out[fj] += rho * row[m] * v[fi];
                    }
                    out[fi] += rho * acc;
                }
            }
        }
        for &(i, m) in &self.lumped {
            out[i] += m * v[i];
        }
    }

    /// Replace the supports, keeping the state (see `TubeModel::set_supports`):
    /// a newly held node holds its current axis rows and section frame.
    pub fn set_supports(&mut self, supports: Vec<Support>) -> Result<()> {
        self.normals.invalidate();
        crate::model::all_or_nothing(self, "supports", |this| {
            let cfg = this.spec.clone().with_supports(supports.clone());
            cfg.validate()?;
            let mut held = Vec::with_capacity(supports.len());
            for s in &supports {
                let kept = this
                    .supports
                    .iter()
                    .find(|o| o.node == s.node && o.kind == s.kind && o.holds == s.holds);
                let support = match kept {
                    Some(o) => *o,
                    None => {
                        let j = s.node;
                        let row = |k: usize| Vector3::from(this.x[this.lay.axis(j, k)]);
                        let sj = (j as f64 * this.h).min(this.beam.length);
                        let [_, n1, n2] = this.director_rows_at(&this.x, j);
                        RodSupport {
                            node: j,
                            kind: s.kind,
                            holds: s.holds,
                            target: [row(0), row(1), row(2)],
                            frame: TubeModel::frame_at(this, sj)?,
                            director: [n1, n2],
                        }
                    }
                };
                held.push(support);
            }
            let twist_held = twist_held_rows(&supports);
            this.twist.set_held(&twist_held, "G_twist")?;
            this.supports = held;
            this.spec = cfg;
            this.beam.supports = supports;
            this.factor_valid = false;
            this.epoch += 1;
            Ok(())
        })
    }

    /// Lump a rigid body into node `node`: mass `mass` \[kg\] on the node's
    /// position, `transverse` \[kg·m²\] on its director (the body's moment of
    /// inertia about axes across the tube), `axial` \[kg·m²\] on its twist.
    /// Adds to what is there; the next step refactors. Gravity on the body is
    /// the caller's point force. See `BeamTube::add_node_inertia`.
    pub fn add_node_inertia(
        &mut self,
        node: usize,
        mass: f64,
        transverse: f64,
        axial: f64,
    ) -> Result<()> {
        crate::model::all_or_nothing(self, "mass", |this| {
            this.normals.invalidate();
            this.spec.check_node(node)?;
            // Checked against what the node's bodies hold, not the tube's own mass.
            let bodies = this.bodies.after(node, [mass, transverse, axial])?;
            this.bodies.set(node, bodies);
            this.bodies.record(node, [mass, transverse, axial]);
            let rows = |k: usize| (0..3).map(move |c| 3 * k + c);
            // The Kirchhoff rod turns its node by `h p'` (`n = p'`): `½ I |ṅ|²`
            // is `½ (I/h²) |d(h p')/dt|²`.
            let (pa, pd, transverse) = if this.lay.kirchhoff {
                let h2 = this.h * this.h;
                (
                    this.lay.axis(node, 0),
                    this.lay.axis(node, 1),
                    transverse / h2,
                )
            } else {
                (
                    this.lay.axis(node, 0),
                    this.lay.director(node, 0),
                    transverse,
                )
            };
            for (k, m) in [(pa, mass), (pd, transverse)] {
                if m != 0.0 {
                    for i in rows(k) {
                        this.mass.add(i, i, m);
                        this.lumped.push((i, m));
                        if let Some(b) = this.bending.as_mut() {
                            b.invalidate(true);
                        }
                    }
                }
            }
            if axial != 0.0 {
                this.twist.add_body(3 * node, 3 * node, axial);
                this.twist.refactor(this.beam.newmark, "G_twist")?;
            }
            this.factor_valid = false;
            this.epoch += 1;
            Ok(())
        })
    }

    /// Row `i` of the twist system's residual `S - M A - C V - K X` \[N·m\],
    /// allocation-free.
    fn twist_residual_at(&self, i: usize) -> f64 {
        self.twist.residual_row(i)[0]
    }

    fn kinetic_axis(&self) -> f64 {
        self.kinetic_of(&self.v)
    }

    /// `½ vᵀ M v` of the axis and director at the velocities `v` \[J\].
    pub(super) fn kinetic_of(&self, v: &[[f64; 3]]) -> f64 {
        if !self.lay.kirchhoff {
            return 0.5 * self.mass.quadratic(v.as_flattened());
        }
        let sum = lanes_half_quadratic(&self.unit_mass, |i| v[i]);
        let vf = v.as_flattened();
        let lumped: f64 = self.lumped.iter().map(|&(i, m)| m * vf[i] * vf[i]).sum();
        self.inertias[0] * sum + 0.5 * lumped
    }

    /// Interface rows of increments (position: the axis rows; rotation:
    /// the small rotation `d × δn + δφ d` of the director and twist about
    /// each node's axis `d`, [`RodTube::turn_axis`]), or of the state's
    /// displacement from rest about the rest tangent (`displacement`).
    fn to_dofs(&self, x: &[[f64; 3]], twist: &[[f64; 1]], displacement: bool, out: &mut DofVector) {
        for j in 0..=self.beam.elements {
            let t = self.turn_axis(j, !displacement);
            let r = self.rest_rows(j);
            for k in 0..3 {
                let mut p = Vector3::from(x[self.lay.axis(j, k)]);
                // The Kirchhoff rod's director rows are its axis' next ones
                // (`h^k n^(k) = h^(k+1) p^(k+1) / h`; `h² n''` has no row).
                let mut nn = match (self.lay.kirchhoff, k) {
                    (false, _) => Vector3::from(x[self.lay.director(j, k)]),
                    (true, 2) => Vector3::zeros(),
                    (true, _) => Vector3::from(x[self.lay.axis(j, k + 1)]) / self.h,
                };
                if displacement {
                    p -= r[k];
                    if !(self.lay.kirchhoff && k == 2) {
                        nn -= r[3 + k];
                    }
                }
                out.position[3 * j + k] = p.into();
                out.rotation[3 * j + k] = (t.cross(&nn) + t * twist[3 * j + k][0]).into();
            }
        }
    }
}

/// `(p', n, n')` of element `e` at Gauss point `qp` of the rows `x`
/// (Kirchhoff: `(p', 0, p'')`, its director is `p'`).
fn strain_of(lay: Layout, x: &[[f64; 3]], e: usize, qp: &QuadPoint) -> Strain {
    let mut y = [Vector3::zeros(); 3];
    for k in 0..6 {
        let (j, kk) = (e + k / 3, k % 3);
        let p = Vector3::from(x[lay.axis(j, kk)]);
        y[0] += p * qp.d1[k];
        if lay.kirchhoff {
            y[2] += p * qp.d2[k];
        } else {
            let n = Vector3::from(x[lay.director(j, kk)]);
            y[1] += n * qp.value[k];
            y[2] += n * qp.d1[k];
        }
    }
    y
}

impl TubeModel for RodTube {
    fn snapshot(&self) -> Result<crate::snapshot::TubeSnapshot> {
        self.snapshot_model()
    }

    fn set_shape(&mut self, shape: &crate::shape::TubeShape) -> Result<()> {
        self.set_shape_rod(shape)
    }

    fn shape(&self) -> Result<crate::shape::TubeShape> {
        self.shape_rod()
    }

    fn corrects_rotation(&self) -> bool {
        false
    }

    /// The axis steps by the midpoint rule in force units: a point force
    /// acts as the mean of the step's two ends (a change at the end moves
    /// it by `A⁻¹ δf / 2`), a point torque at the step's middle (by
    /// `A⁻¹ δf`); velocities move by `2/dt` per metre. The twist is a
    /// Newmark lane system, its answer scaled to the same end-of-step
    /// torque (`RodTube::twist_scale`).
    fn load_response(&self) -> crate::model::LoadResponse {
        let twist = crate::model::LoadResponse::newmark(self.spec.integrator);
        crate::model::LoadResponse {
            force_scale: 0.5,
            torque_scale: 1.0,
            position_rate: 2.0 / self.spec.integrator.dt,
            // Forces act as the mean of a step's start and end (midpoint);
            // the axis takes a torque as it is at the step's end.
            force_carried_share: 0.5,
            torque_carried_share: 1.0,
            // `solve_tangent` scales the twist to a torque at the step's
            // end, as the director takes one.
            rotation_scale: 1.0,
            // The Cosserat rod's director moves by the midpoint rule too.
            rotation_rate: if self.lay.kirchhoff {
                twist.rotation_rate
            } else {
                2.0 / self.spec.integrator.dt
            },
        }
    }

    fn correct_state(&mut self, dx: &DofVector, dv: &DofVector) -> Result<()> {
        self.normals.invalidate();
        let n = self.beam.elements;
        dx.check_state(n, "correction")?;
        dv.check_state(n, "correction")?;
        // Held rows keep their values: note them (flat indices, no allocation).
        let mut held = std::mem::take(&mut self.scratch.held);
        held.clear();
        self.for_held(|i| held.push(i));
        // A rotation row turns the section by its twist along the node's
        // axis (`rows_of`), taken before the correction turns it.
        let turns = dx
            .rotation
            .iter()
            .chain(&dv.rotation)
            .any(|r| *r != [0.0; 3]);
        let [mut tx, mut tv] = std::mem::take(&mut self.scratch.twist);
        for (out, rows) in [(&mut tx, &dx.rotation), (&mut tv, &dv.rotation)] {
            out.clear();
            if turns {
                out.extend(
                    rows.iter()
                        .enumerate()
                        .map(|(i, r)| [Vector3::from(*r).dot(&self.turn_axis(i / 3, true))]),
                );
            }
        }
        // `v_mid` is the step's mean velocity `(x - x_start)/dt` (the next
        // step's predictor): it moves with the position, whatever `dv`.
        let dt = self.spec.integrator.dt;
        for j in 0..=n {
            for k in 0..3 {
                let r = self.lay.axis(j, k);
                let (ddx, ddv) = (dx.position[3 * j + k], dv.position[3 * j + k]);
                for c in 0..3 {
                    if held.contains(&(3 * r + c)) {
                        continue;
                    }
                    self.x[r][c] += ddx[c];
                    self.v[r][c] += ddv[c];
                    self.v_mid[r][c] += ddx[c] / dt;
                }
            }
            // The Cosserat rod's director rows take the rotation rows'
            // turn about the node's director (`to_dofs`' inverse: what
            // `solve_tangent` answered a load with, the shear it strains
            // included). The Kirchhoff rod's director is `p'`.
            if self.lay.kirchhoff {
                continue;
            }
            let d = self.turn_axis(j, true);
            for k in 0..3 {
                let r = self.lay.director(j, k);
                let turn = |rows: &[[f64; 3]]| Vector3::from(rows[3 * j + k]).cross(&d);
                let (ddx, ddv) = (turn(&dx.rotation), turn(&dv.rotation));
                for c in 0..3 {
                    if held.contains(&(3 * r + c)) {
                        continue;
                    }
                    self.x[r][c] += ddx[c];
                    self.v[r][c] += ddv[c];
                    self.v_mid[r][c] += ddx[c] / dt;
                }
            }
        }
        self.scratch.held = held;
        if turns {
            self.twist.add_free(&tx, &tv);
        }
        self.scratch.twist = [tx, tv];
        if turns && !self.twist.trapezoidal() {
            self.twist.recompute_acceleration("M_twist")?;
        }
        self.refresh_strain();
        Ok(())
    }

    fn set_supports(&mut self, supports: Vec<Support>) -> Result<()> {
        self.normals.invalidate();
        RodTube::set_supports(self, supports)
    }

    fn add_node_inertia(
        &mut self,
        node: usize,
        mass: f64,
        transverse: f64,
        axial: f64,
    ) -> Result<()> {
        RodTube::add_node_inertia(self, node, mass, transverse, axial)
    }

    fn spec(&self) -> &TubeSpec {
        &self.spec
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn set_clock(&mut self, time: f64, steps: u64) -> Result<()> {
        crate::error::check_finite("time", &[time])?;
        self.time = time;
        self.steps = steps;
        Ok(())
    }

    fn steps(&self) -> u64 {
        self.steps
    }

    fn step(&mut self) -> Result<()> {
        self.normals.invalidate();
        let stepped = self.step_dynamic();
        // Queries inside the step saw its trial states.
        self.normals.invalidate();
        stepped
    }

    fn clear_loads(&mut self) {
        self.before_load_change();
        self.load.iter_mut().for_each(|r| *r = [0.0; 3]);
        self.twist.load.iter_mut().for_each(|r| *r = [0.0]);
        self.torques.clear();
        self.torque_density = Vector3::zeros();
        self.densities = Densities::default();
        self.factor_valid = false;
    }

    fn add_point_force(&mut self, s: f64, f: Vector3<f64>) -> Result<()> {
        crate::limits::check_magnitude("force", f.as_slice(), crate::limits::LOAD)?;
        let (e, xi) = self.spec.locate(s)?;
        self.before_load_change();
        let nb = crate::basis::values(xi);
        for k in 0..6 {
            let row = self.lay.axis(e + k / 3, k % 3);
            for c in 0..3 {
                self.load[row][c] += nb[k] * f[c];
            }
        }
        Ok(())
    }

    fn add_point_torque(&mut self, s: f64, torque: Vector3<f64>) -> Result<()> {
        crate::limits::check_magnitude("torque", torque.as_slice(), crate::limits::LOAD)?;
        let (element, xi) = self.spec.locate(s)?;
        self.torques.push(PointTorque {
            element,
            xi,
            torque,
        });
        // Its direction follows the section: the tangent changes.
        self.factor_valid = false;
        Ok(())
    }

    fn set_force_density(&mut self, q: Vector3<f64>) -> Result<()> {
        crate::limits::check_magnitude("force_density", q.as_slice(), crate::limits::LOAD)?;
        self.before_load_change();
        let change = self.densities.replace(Field::Position, q);
        for (i, w) in self.dens_scalar.iter().enumerate() {
            let row = self.lay.axis(i / 3, i % 3);
            for c in 0..3 {
                self.load[row][c] += w * change[c];
            }
        }
        Ok(())
    }

    fn set_torque_density(&mut self, q: Vector3<f64>) -> Result<()> {
        crate::limits::check_magnitude("torque_density", q.as_slice(), crate::limits::LOAD)?;
        self.densities.replace(Field::Rotation, q);
        self.torque_density = q;
        self.factor_valid = false;
        Ok(())
    }

    fn prescribe(&mut self, node: usize, field: Field, dofs: NodeDofs) -> Result<()> {
        self.normals.invalidate();
        self.spec.check_prescription(node, field, &dofs)?;
        let rest = self.rest_rows(node);
        let h = self.h;
        let rest_frame = self.rest_frame;
        let sup = self
            .supports
            .iter_mut()
            .find(|s| s.node == node)
            .ok_or(TubeError::NodeNotHeld { node, field })?;
        match field {
            Field::Position => {
                sup.target = [
                    rest[0] + dofs.value,
                    rest[1] + dofs.d1 * h,
                    rest[2] + dofs.d2 * (h * h),
                ];
            }
            Field::Rotation => {
                sup.frame = crate::geometry::rodrigues(dofs.value) * rest_frame;
                // The director turns with the section: n' = Θ' × n, and
                // n'' = Θ'' × n + Θ' × n' (held by a `PaperClamp` only).
                let n = sup.frame * Vector3::z();
                let n1 = dofs.d1.cross(&n);
                sup.director = [n1 * h, (dofs.d2.cross(&n) + dofs.d1.cross(&n1)) * (h * h)];
            }
        }
        Ok(())
    }

    fn node_dofs(&self, field: Field, node: usize) -> Result<NodeDofs> {
        self.spec.check_node(node)?;
        let h = self.h;
        match field {
            Field::Position => {
                let r = self.rest_rows(node);
                let row = |k: usize| Vector3::from(self.x[self.lay.axis(node, k)]) - r[k];
                Ok(NodeDofs {
                    value: row(0),
                    d1: row(1) / h,
                    d2: row(2) / (h * h),
                })
            }
            Field::Rotation => {
                let s = (node as f64 * h).min(self.beam.length);
                let sample = self.field_at(Field::Rotation, s)?;
                // The derivatives as `prescribe` takes them (its inverse):
                // across the director, the director's turning rate `n × n'`
                // (the curvature, not the rotation vector's derivative, which
                // differs at large rotation) and `n × (n'' - Θ' × n')`;
                // along it, the twist rate.
                let [n, n1, n2] = self.director_rows_at(&self.x, node);
                let n = n.normalize();
                let (n1, n2) = (n1 / h, n2 / (h * h));
                let d1 = n.cross(&n1) + n * sample.d1.dot(&n);
                Ok(NodeDofs {
                    value: sample.value,
                    d1,
                    d2: n.cross(&(n2 - d1.cross(&n1))),
                })
            }
        }
    }

    /// The smaller of two readings of the rod's largest speeds: its end
    /// velocity `v` (the axis, and the sections' turn as
    /// [`TubeModel::node_velocity`] reads it) and its motion over the last
    /// step, `v̄ = (x - x₀)/dt` (the director's turn with it). Each
    /// over-reads at rest in its own way and neither under-reads smooth
    /// motion, where they agree: the midpoint rule's `v = 2 v̄ - v₀` keeps
    /// a period-two part that mass damping cannot reach (it acts on `v̄`: a
    /// rope hanging still between posts read millimetres a second and
    /// never slept), while a contact's projection leaves `v̄` a jitter of
    /// micrometres a step that `v`, its velocity into the contact taken
    /// out, does not show.
    fn max_speeds(&self) -> (f64, f64) {
        let (mut lin, mut ang): (f64, f64) = (0.0, 0.0);
        let (mut lin_mean, mut ang_mean): (f64, f64) = (0.0, 0.0);
        for j in 0..=self.beam.elements {
            lin = lin.max(Vector3::from(self.v[self.lay.axis(j, 0)]).norm());
            lin_mean = lin_mean.max(Vector3::from(self.v_mid[self.lay.axis(j, 0)]).norm());
            if let Ok(t) = self.node_velocity(Field::Rotation, j) {
                ang = ang.max(t.value.norm());
            }
            let n = self.director_rows_at(&self.x, j)[0];
            let turn = self.director_rows_at(&self.v_mid, j)[0];
            let len = n.norm();
            if len > 0.0 {
                let d = n / len;
                let spin = d.cross(&turn) / len + d * self.twist.v[3 * j][0];
                ang_mean = ang_mean.max(spin.norm());
            }
        }
        (lin.min(lin_mean), ang.min(ang_mean))
    }

    fn node_velocity(&self, field: Field, node: usize) -> Result<NodeDofs> {
        self.spec.check_node(node)?;
        let h = self.h;
        match field {
            Field::Position => {
                let row = |k: usize| Vector3::from(self.v[self.lay.axis(node, k)]);
                Ok(NodeDofs {
                    value: row(0),
                    d1: row(1) / h,
                    d2: row(2) / (h * h),
                })
            }
            Field::Rotation => {
                let s = (node as f64 * h).min(self.beam.length);
                Ok(NodeDofs {
                    value: self.field_at(Field::Rotation, s)?.velocity,
                    d1: Vector3::zeros(),
                    d2: Vector3::zeros(),
                })
            }
        }
    }

    fn field_at(&self, field: Field, s: f64) -> Result<FieldSample> {
        let (e, xi) = self.spec.locate(s)?;
        match field {
            Field::Position => {
                let p = self.field_rows(&self.x, 0, e, xi);
                let pv = self.field_rows(&self.v, 0, e, xi);
                let t = self.rest_frame * Vector3::z();
                Ok(FieldSample {
                    value: p[0] - (self.origin + t * s),
                    d1: p[1] - t,
                    velocity: pv[0],
                })
            }
            Field::Rotation => {
                let frame = self.material_frame_at(s);
                let rel = frame * self.rest_frame.inverse();
                let n = self.field_rows(&self.x, 1, e, xi);
                let nv = self.field_rows(&self.v, 1, e, xi);
                let len = n[0].norm();
                let d = n[0] / len;
                let nb = crate::basis::evaluate(xi);
                let (mut dphi, mut phidot) = (0.0, 0.0);
                for k in 0..6 {
                    dphi += nb.d1[k] / self.h * self.twist.x[3 * e + k][0];
                    phidot += nb.value[k] * self.twist.v[3 * e + k][0];
                }
                // Curvature d × d' and spin d × ḋ, plus the twist's rates.
                Ok(FieldSample {
                    value: crate::geometry::rotation_vector(&rel),
                    d1: d.cross(&n[1]) / len + d * dphi,
                    velocity: d.cross(&nv[0]) / len + d * phidot,
                })
            }
        }
    }

    fn energies(&self) -> Energies {
        let (kt, ut) = self.twist.energies();
        Energies {
            kinetic_position: self.kinetic_axis(),
            kinetic_rotation: kt,
            elastic_position: self.elastic_axis(),
            elastic_rotation: ut,
        }
    }

    fn residual(&self, out: &mut DofVector) {
        *out = DofVector::zeros(self.beam.elements);
        let tw = self.twist.residual();
        self.to_dofs(&self.last_residual, &tw, false, out);
    }

    fn apply_tangent(&self, v: &DofVector, out: &mut DofVector) -> Result<()> {
        v.check(self.spec.elements, "apply_tangent.v")?;
        let (mut rows, tw) = self.rows_of(v, true);
        let mut y = vec![0.0; rows.len() * 3];
        self.tangent.mul_vec(rows.as_flattened(), &mut y);
        rows.as_flattened_mut().copy_from_slice(&y);
        let mut o = vec![[0.0]; tw.len()];
        self.twist.tangent.mul_lanes(&tw, &mut o);
        let scale = self.twist_scale();
        o.iter_mut().for_each(|r| r[0] /= scale);
        crate::model::finite_result("apply_tangent.v", &[rows.as_flattened(), o.as_flattened()])?;
        *out = DofVector::zeros(self.beam.elements);
        self.to_dofs(&rows, &o, false, out);
        Ok(())
    }

    fn solve_tangent(&self, b: &mut DofVector) -> Result<()> {
        b.check(self.spec.elements, "solve_tangent.b")?;
        let (mut rows, mut tw) = self.rows_of(b, true);
        if self.factor_valid {
            self.solve_work(rows.as_flattened_mut());
        }
        self.twist.factor.solve_lanes(&mut tw);
        let scale = self.twist_scale();
        tw.iter_mut().for_each(|r| r[0] *= scale);
        crate::model::finite_result("solve_tangent.b", &[rows.as_flattened(), tw.as_flattened()])?;
        self.to_dofs(&rows, &tw, false, b);
        Ok(())
    }

    fn factorisation_epoch(&self) -> u64 {
        self.epoch
    }

    fn set_newmark(&mut self, newmark: Newmark) -> Result<()> {
        self.normals.invalidate();
        crate::model::all_or_nothing(self, "dt", |this| {
            newmark.validate()?;
            this.twist.refactor(newmark, "G_twist")?;
            this.beam.newmark = newmark;
            this.spec.integrator = newmark;
            this.factor_valid = false;
            this.epoch += 1;
            Ok(())
        })
    }

    fn reset(&mut self) -> Result<()> {
        self.normals.invalidate();
        crate::model::all_or_nothing(self, "loads", |this| {
            this.reset_state();
            this.load_prev.copy_from_slice(&this.load);
            this.load_changed = false;
            this.twist.recompute_acceleration("M_twist")
        })
    }

    fn solve_static(&mut self) -> Result<()> {
        self.normals.invalidate();
        let solved = crate::model::all_or_nothing(self, "loads", |this| this.solve_static_rod());
        // Queries inside the solve saw its trial states.
        self.normals.invalidate();
        solved
    }

    fn recompute_acceleration(&mut self) -> Result<()> {
        self.normals.invalidate();
        crate::model::all_or_nothing(self, "loads", |this| {
            this.load_prev.copy_from_slice(&this.load);
            this.load_changed = false;
            this.update_twist_loads();
            this.twist.recompute_acceleration("M_twist")
        })
    }

    /// The rotation rows are read as small rotations `Θ`: the director
    /// rows become `t + Θ × t` (value) and `Θ⁽ᵏ⁾ × t`, the twist `Θ · t`.
    /// The Kirchhoff rod's sections turn with its axis: of the rotation rows
    /// it reads the twist `Θ · t` only.
    fn set_state(&mut self, x: &DofVector, v: &DofVector) -> Result<()> {
        self.normals.invalidate();
        crate::model::all_or_nothing(self, "state", |this| {
            x.check_state(this.beam.elements, "state")?;
            v.check_state(this.beam.elements, "velocity")?;
            let (rows, tw) = this.rows_of(x, false);
            let (vrows, vtw) = this.rows_of(v, false);
            let per = this.lay.per_node();
            for j in 0..=this.beam.elements {
                let r = this.rest_rows(j);
                for k in 0..per {
                    let i = per * j + k;
                    this.x[i] = (r[k] + Vector3::from(rows[i])).into();
                }
            }
            this.v.copy_from_slice(&vrows);
            this.v_mid.copy_from_slice(&vrows);
            this.twist.x.copy_from_slice(&tw);
            this.twist.v.copy_from_slice(&vtw);
            this.refresh_strain();
            if this.psi.iter().any(|p| !p.is_finite()) {
                return Err(TubeError::InvalidParameter {
                    field: "state",
                    value: 0.0,
                    reason: "gives a zero director somewhere",
                });
            }
            let d0 = this.director_rows_at(&this.x, 0)[0].normalize();
            let turn = crate::geometry::smallest_turn(&(this.rest_frame * Vector3::z()), &d0);
            this.base = turn * this.rest_frame;
            this.time = 0.0;
            this.steps = 0;
            this.factor_valid = false;
            this.recompute_acceleration()
        })
    }

    /// The force on the held axis row and, from the director's row and the
    /// twist, the torque `d × r_n + r_φ d` (`δW = r_n · (δθ × d)`), at the
    /// current director `d` of the node: right at any rotation. Allocation-free.
    fn node_load_on_support(&self, node: usize) -> Result<(Vector3<f64>, Vector3<f64>)> {
        self.spec.check_node(node)?;
        let force = Vector3::from(self.last_residual[self.lay.axis(node, 0)]);
        // The Kirchhoff rod's director row is `h p'`: `δ(h p') = h δθ × d`.
        let rn = if self.lay.kirchhoff {
            Vector3::from(self.last_residual[self.lay.axis(node, 1)]) * self.h
        } else {
            Vector3::from(self.last_residual[self.lay.director(node, 0)])
        };
        let d = self.director_rows_at(&self.x, node)[0].normalize();
        let twist = self.twist_residual_at(3 * node);
        Ok((force, d.cross(&rn) + d * twist))
    }

    fn total_energy(&self) -> f64 {
        self.kinetic_axis() + self.elastic_axis() + self.twist.total_energy()
    }

    fn load_work(&self) -> f64 {
        let mut w = 0.0;
        for j in 0..=self.beam.elements {
            let r = self.rest_rows(j);
            for k in 0..3 {
                let i = self.lay.axis(j, k);
                w += (Vector3::from(self.x[i]) - r[k]).dot(&Vector3::from(self.load[i]));
            }
        }
        w + self.twist.load_work()
    }

    /// Prescribed motion away from rest, and torque loads (their work
    /// depends on the path in 3-D): both do work the guard cannot count.
    fn is_driven(&self) -> bool {
        let moved = self.supports.iter().any(|s| {
            let r = self.rest_rows(s.node);
            s.target[..] != r[..3]
                || s.frame != self.rest_frame
                || s.director != [Vector3::zeros(); 2]
        });
        moved
            || !self.torques.is_empty()
            || self.torque_density != Vector3::zeros()
            || self.twist.driven()
    }

    fn sample_into(&self, out: &mut [crate::FrameSample]) {
        self.sample_frames_rod(out);
    }

    fn sample_frames(&self, out: &mut [crate::FrameSample]) -> Result<()> {
        self.sample_frames_rod(out);
        Ok(())
    }

    fn position_at(&self, s: f64) -> Result<Vector3<f64>> {
        let (e, xi) = self.spec.locate(s)?;
        Ok(self.field_rows(&self.x, 0, e, xi)[0])
    }

    fn tangent_at(&self, s: f64) -> Result<Vector3<f64>> {
        let (e, xi) = self.spec.locate(s)?;
        Ok(self.field_rows(&self.x, 0, e, xi)[1])
    }

    fn rotation_at(&self, s: f64) -> Result<Vector3<f64>> {
        Ok(self.field_at(Field::Rotation, s)?.value)
    }

    fn frame_at(&self, s: f64) -> Result<Rotation3<f64>> {
        self.spec.locate(s)?;
        Ok(self.material_frame_at(s))
    }

    fn node_frames(&self, out: &mut [crate::FrameSample]) -> Result<()> {
        let last = self.beam.elements;
        if out.len() != last + 1 {
            return Err(TubeError::LengthMismatch {
                name: "node_frames.out",
                got: out.len(),
                expected: last + 1,
            });
        }
        for (j, sample) in out.iter_mut().enumerate() {
            let s = (j as f64 * self.h).min(self.beam.length);
            *sample = crate::FrameSample {
                s,
                position: Vector3::from(self.x[self.lay.axis(j, 0)]),
                frame: self.material_frame_at(s),
            };
        }
        Ok(())
    }
}

impl RodTube {
    /// Interface rows to internal rows (director `Θ × t`, twist `Θ · t`):
    /// the inverse of [`RodTube::to_dofs`], increments about each node's
    /// current axis `t`, or (`!increment`) a state about the rest tangent.
    fn rows_of(&self, v: &DofVector, increment: bool) -> (Vec<[f64; 3]>, Vec<[f64; 1]>) {
        let nodes = self.beam.elements + 1;
        let mut rows = vec![[0.0; 3]; self.lay.per_node() * nodes];
        let mut tw = vec![[0.0]; 3 * nodes];
        for j in 0..nodes {
            let t = self.turn_axis(j, increment);
            for k in 0..3 {
                let th = Vector3::from(v.rotation[3 * j + k]);
                rows[self.lay.axis(j, k)] = v.position[3 * j + k];
                // The Kirchhoff rod turns its sections with its axis: only
                // the twist is a rotation of its own.
                if !self.lay.kirchhoff {
                    rows[self.lay.director(j, k)] = th.cross(&t).into();
                }
                tw[3 * j + k] = [th.dot(&t)];
            }
        }
        (rows, tw)
    }

    /// The axis node `j`'s rotation rows turn its section about: for
    /// increments of the Cosserat rod its director now (a turn about the
    /// rest tangent would leave a director turned far from it half
    /// unmoved), else the rest tangent (the Kirchhoff rod's rotation rows
    /// are its twist only, which the rows of [`crate::joint`] take along it).
    fn turn_axis(&self, j: usize, increment: bool) -> Vector3<f64> {
        let rest = self.rest_frame * Vector3::z();
        if !increment || self.lay.kirchhoff {
            return rest;
        }
        let d = Vector3::from(self.x[self.lay.director(j, 0)]);
        d.try_normalize(f64::MIN_POSITIVE).unwrap_or(rest)
    }

    /// What the rotation rows' twist part is multiplied by in
    /// [`TubeModel::solve_tangent`]: the twist's Newmark system is in mass
    /// units, the axis' and director's in force units; scaled, a rotation
    /// row's response is to a torque at the step's end, as the director's is.
    fn twist_scale(&self) -> f64 {
        crate::model::LoadResponse::newmark(self.spec.integrator).rotation_scale
    }
}
