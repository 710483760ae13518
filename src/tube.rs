//! The `Tube` component: what a tube is, before it moves.

use bevy::prelude::*;
use tube_spline::beam::BeamMaterial;
use tube_spline::{RestShape, Support, TubeParams};

/// Which model a tube runs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum TubeModelKind {
    /// The paper's oriented-spline string (the default): `params` carry its
    /// `k̂`, `ℓ̂`, `μ̂`, `m̂`.
    #[default]
    Paper,
    /// A linear Timoshenko beam of this material on the same spline: from
    /// `params` only the length and radii are used.
    Timoshenko(BeamMaterial),
    /// A linear Euler-Bernoulli beam (shear-rigid, no rotary inertia): the
    /// clamp holds the axis' value and slope.
    EulerBernoulli(BeamMaterial),
    /// Large deformation: the geometrically exact (Simo-Reissner) rod of
    /// this material ([`tube_spline::RodTube`]): hangs, coils and swings
    /// through any rotation. Straight rest shapes, 2 elements or more; some
    /// 10-100× the linear beam's step (Newton iterations).
    Rod(BeamMaterial),
    /// Large deformation, shear-rigid: the Kirchhoff rod of this material
    /// (`RodTube` with `BeamTheory::EulerBernoulli`: the director is the
    /// axis' tangent, 9 DOFs a node instead of 18). For slender tubes, where
    /// shear is negligible, about a third of [`TubeModelKind::Rod`]'s step;
    /// the clamp holds the axis' slope (as the Euler-Bernoulli beam's).
    KirchhoffRod(BeamMaterial),
    /// Large deformation in real time: the Kirchhoff rod with
    /// [`tube_spline::RodOptions::real_time`]: the isotropic bending
    /// `½ EI |p''|²` (one constant bending matrix; exactly the curvature's
    /// where the rod does not stretch), one solve a step with an energy
    /// check, controlled dissipation 2. Several times cheaper a step than
    /// [`TubeModelKind::KirchhoffRod`] at large steps (`tube-bench large`);
    /// the choice for cables, hoses and catheters that must run at frame
    /// rate or haptic rate.
    Cable(BeamMaterial),
}

use crate::{TubeLoads, TubeSamples, TubeSleep};

/// Most cross-sections a tube may sample (a larger request is rejected, not
/// allocated).
pub const MAX_SAMPLES: usize = 1 << 20;

/// A simulated tube. Spawn it with a `Transform`: the tube's rest shape is
/// given in that entity's local frame (by default from the origin along
/// local +X, like the paper's benchmark).
///
/// Changing any field rebuilds the simulation (one factorisation) and
/// restarts it at rest.
#[derive(Component, Clone, Debug, PartialEq)]
#[require(
    Transform,
    TubeLoads,
    TubeSleep,
    TubeSamples,
    crate::messages::TubeReports
)]
pub struct Tube {
    /// Material and geometry (SI units, see [`TubeParams`]).
    pub params: TubeParams,
    /// The model (default: the paper's).
    pub model: TubeModelKind,
    /// Number of elements `Nelt` (1 ..= `tube_spline::MAX_ELEMENTS`).
    pub elements: usize,
    /// Supports (default: `Fixed` at node 0, the entity's origin).
    pub supports: Vec<Support>,
    /// Rest shape in the entity's local frame (straight, arc, helix or
    /// fitted curve; curved ones run [`tube_spline::CurvedTube`], see
    /// [`Tube::with_rest`]).
    pub rest: RestShape,
    /// Newmark `(β1, β2)`, `β2 ≥ β1 ≥ ½` (default `(½, ½)`).
    pub betas: (f64, f64),
    /// Cross-sections sampled into [`TubeSamples`] after each fixed step
    /// (`2..=`[`MAX_SAMPLES`]).
    pub samples: usize,
}

impl Tube {
    /// A straight tube along local +X, clamped (`Fixed`) at node 0, with
    /// four samples per element.
    pub fn new(params: TubeParams, elements: usize) -> Self {
        Self {
            params,
            model: TubeModelKind::Paper,
            elements,
            supports: vec![Support::fixed(0)],
            rest: RestShape::along_x(),
            betas: (0.5, 0.5),
            samples: 4 * elements + 1,
        }
    }

    /// Run a Timoshenko beam of `material` instead of the paper's model.
    pub fn with_beam(mut self, material: BeamMaterial) -> Self {
        self.model = TubeModelKind::Timoshenko(material);
        self
    }

    /// Use the large-deformation rod of this material (see [`TubeModelKind::Rod`]).
    pub fn with_rod(mut self, material: BeamMaterial) -> Self {
        self.model = TubeModelKind::Rod(material);
        self
    }

    /// Use the shear-rigid large-deformation rod of this material (see
    /// [`TubeModelKind::KirchhoffRod`]).
    pub fn with_kirchhoff_rod(mut self, material: BeamMaterial) -> Self {
        self.model = TubeModelKind::KirchhoffRod(material);
        self
    }

    /// Use the real-time large-deformation rod of this material (see
    /// [`TubeModelKind::Cable`]).
    pub fn with_cable(mut self, material: BeamMaterial) -> Self {
        self.model = TubeModelKind::Cable(material);
        self
    }

    /// Use a rest shape (local frame). A fitted curve fixes the length:
    /// `params.length` becomes its arc length. A curved rest shape runs the
    /// six-field [`tube_spline::CurvedTube`] (the paper's energy or the
    /// Timoshenko beam; not Euler-Bernoulli), some 6× the straight step's cost.
    pub fn with_rest(mut self, rest: RestShape) -> Self {
        if let Some(l) = rest.fixed_length() {
            self.params.length = l;
        }
        self.rest = rest;
        self
    }

    /// Replace the supports.
    pub fn with_supports(mut self, supports: Vec<Support>) -> Self {
        self.supports = supports;
        self
    }

    /// Set the number of sampled cross-sections.
    pub fn with_samples(mut self, samples: usize) -> Self {
        self.samples = samples;
        self
    }

    /// Set Newmark's `(β1, β2)`.
    pub fn with_betas(mut self, beta1: f64, beta2: f64) -> Self {
        self.betas = (beta1, beta2);
        self
    }
}
