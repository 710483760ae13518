//! # tube_spline
//!
//! The numerical core of bevy_tube: the model of "Modelling 3D
//! semi-deformable tubes in real time" (2006), exact and fast, with no Bevy
//! dependency.
//!
//! ## The method
//!
//! A tube is a rigid annulus (radii `a < b`) swept along an *oriented
//! spline*: the axis `p(s)` and a rotation vector field `θ(s)`, both
//! quintic Hermite splines in the arc length `s` of the rest shape
//! ([`basis`]), C² across nodes, three DOFs per node and component (value,
//! first and second derivative; stored scaled as `f, h f', h² f''`). The
//! frame of the cross-section at `s` is `R(Θ(s)) B_ref(s)` (Rodrigues,
//! [`geometry::rodrigues`]).
//!
//! Lagrange's equations with the energies
//! `T = ½ μ̂ ∫ (|Ẋ|² area + Θ̇ᵀ J Θ̇ inertia)` and `U = ½ ∫ (k̂ |X'|² + ℓ̂ |Θ'|²)`
//! give two decoupled linear systems, `μ̂ Ã Ẍ + m̂ Ã Ẋ + K_p X = S` and the
//! same for `Θ` with `B̃` and `K_θ` ([`element`] has the integrals). Newmark
//! stepping turns each step into one solve with a constant matrix
//! `F = (μ̂ + β1 dt m̂) Ã + β2 dt²/2 K_p` (and `G` for rotation): factored once
//! as a banded `L D Lᵀ` ([`banded`]), then every step is matrix-vector
//! products and substitutions, fused into two sweeps ([`paper`]).
//!
//! Every matrix is one scalar band of half-bandwidth 5 times the three
//! components, so a straight tube has just three distinct scalar systems
//! (position; transverse rotation; axial rotation with twice the inertia),
//! each stepped for all its components at once, one SIMD register per row.
//!
//! ## The API
//!
//! - [`TubeConfig`] (parameters, elements, rest shape, supports, Newmark)
//!   builds a model; [`PaperTube`] is the paper's, [`beam::BeamTube`] the
//!   linear Timoshenko (or Euler-Bernoulli) beam, both on straight rest
//!   shapes; [`CurvedTube`] runs either energy on any [`RestShape`] (arc,
//!   helix, or a curve fitted through points, [`geometry`]); [`RodTube`] is
//!   the geometrically exact rod for large deformation ([`rod`]: axis and
//!   director splines, or the axis alone for the shear-rigid Kirchhoff rod;
//!   Newton iterations on an energy-consistent step).
//! - [`TubeModel`] is the stepping interface all models share: loads and
//!   prescribed motion in, [`TubeModel::step`], state and geometry out, and
//!   the residual, tangent and current factorisation for coupling and contacts.
//! - Bad input returns a [`TubeError`] naming the field; nothing panics on it.
//!
//! ```
//! use tube_spline::{PaperTube, TubeConfig, TubeModel};
//! use nalgebra::Vector3;
//!
//! let mut tube = PaperTube::new(TubeConfig::paper_benchmark(32))?;
//! tube.add_point_force(12.0, Vector3::new(0.0, 0.2, 0.0))?;
//! tube.solve_static()?;              // a stressed initial state
//! tube.clear_loads();
//! tube.recompute_acceleration()?;    // released: consistent acceleration
//! for _ in 0..100 {
//!     tube.step()?;
//! }
//! let tip = tube.position_at(12.0)?;
//! assert!(tip.y.abs() < 2.0);
//! # Ok::<(), tube_spline::TubeError>(())
//! ```
//!
//! ## Contents
//!
//! | module | what |
//! |---|---|
//! | [`basis`], [`element`], [`quadrature`] | quintic Hermite shape functions, the element integrals, Gauss rules |
//! | [`banded`] | the banded `L D Lᵀ` factorisation (factor, solve, rank updates) |
//! | [`paper`] | [`PaperTube`]: the paper's model, its fused SIMD step kernels |
//! | [`beam`], [`curved`] | the linear Timoshenko / Euler-Bernoulli beam; any model on a curved rest shape |
//! | [`rod`] | [`RodTube`]: the geometrically exact rod (large deformation) |
//! | [`model`] | [`TubeModel`], the stepping interface every model implements |
//! | [`contact`] | contacts as constraints on a model's current factorisation, with friction, rigid bodies and other tubes |
//! | [`insertion`], [`guard`] | feeding a tube through an entry; the energy guard that catches a diverging step |
//! | [`exact`], [`scenario`] | the analytic and independently computed solutions the tests compare against; the paper's test cases |
//! | [`file`](mod@file), [`geometry`] | `.tube.ron` descriptions; rest shapes, frames and rotations |
//! | [`snapshot`] | [`TubeSnapshot`]: a running tube saved and restored, stepping on bit for bit |
//!
//! ## Features
//!
//! None: the crate always builds everything above, on `nalgebra`,
//! `thiserror`, `serde` and `ron` only (seconds from clean). The SIMD step
//! kernels are chosen at run time from what the CPU has ([`Kernel`]).
//!
//! ## FAQ
//!
//! **Which `Nelt` and `dt`?** The step is implicit and unconditionally
//! stable: choose `dt` for accuracy or for the rate you need anyway. The
//! spatial error falls as h⁶ and the temporal as dt²; `docs/benchmarks.md`
//! (`tube-bench report`) has error against cost for every pair and the
//! cheapest configuration per target error.
//!
//! **Paper model or beam?** [`PaperTube`] is the paper's model: its axis is
//! a string under tension `k̂`, its frames twist on their own; fastest, and
//! the reference of the paper's Table 1. [`beam::BeamTube`] is a beam from
//! material constants (E, ν, ρ), with bending stiffness `EI`: what a real
//! catheter or cable does for small deflections. For deflections beyond a
//! tenth of the length or so, [`RodTube`]: the Cosserat rod, or with
//! [`beam::BeamTheory::EulerBernoulli`] the shear-rigid Kirchhoff rod (about
//! a third of the cost a step; for a slender tube the same shape to its shear
//! strain), and with [`RodOptions::real_time`] the shear-rigid rod for real
//! time (isotropic bending on one constant matrix, one solve a step).
//!
//! **Units?** SI, below; every physical field's doc states its unit.
//!
//! ## Units
//!
//! SI throughout: lengths \[m\], `k̂` \[N\], `ℓ̂` [N·m²], `μ̂` \[kg/m³\], `m̂`
//! [N·s/m⁴], forces \[N\], torques \[N·m\], time \[s\]. All numbers are `f64`.

// Every public item says what it is, with its units.
#![warn(missing_docs)]
// Numerical kernels index several arrays with one row index, as the formulas do.
#![allow(clippy::needless_range_loop)]

pub mod banded;
pub mod basis;
pub mod beam;
pub mod contact;
pub mod curved;
pub mod element;
mod error;
pub mod exact;
pub mod file;
pub mod geometry;
pub mod guard;
pub mod insertion;
pub mod joint;
pub mod limits;
pub mod model;
pub mod paper;
mod params;
pub mod quadrature;
pub mod rod;
pub mod scenario;
pub mod shape;
pub mod snapshot;
pub mod spec;
#[doc(hidden)]
pub mod testing;

pub use curved::CurvedTube;
pub use error::{Field, Result, TubeError};
pub use geometry::{FrameSample, RestShape};
pub use model::{DofVector, Energies, FieldSample, LoadResponse, NodeDofs, TubeConfig, TubeModel};
pub use paper::{Kernel, PaperTube};
pub use params::{Holds, MAX_ELEMENTS, Newmark, Support, SupportKind, TubeParams};
pub use rod::{RodBending, RodOptions, RodRigidities, RodSolver, RodStats, RodTube};
pub use shape::TubeShape;
pub use snapshot::TubeSnapshot;
pub use spec::{Elastic, Material, Model, TubeSpec};

/// The crate README's example, compiled and run as a doctest.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
