//! The `Tube` component: what a tube is, before it moves.

use bevy::prelude::*;
use tube_spline::spec::{Material, Model, TubeSpec};
use tube_spline::{RestShape, Support, TubeParams};

use crate::{TubeLoads, TubeSamples, TubeSleep};

/// Where a tube starts: put on an entity with its [`Tube`], read once when
/// the tube is first built. The shape is in the entity's local frame,
/// independent of the rest shape (a rope hanging between posts, a coil on
/// the floor, a catheter inside a bent vessel); its length must be the
/// tube's. Supports hold their nodes where the shape puts them.
#[derive(Component, Clone, Debug, PartialEq)]
pub struct TubeStart {
    /// The pose (and velocity, if it has one; else at rest).
    pub shape: tube_spline::TubeShape,
    /// Solve for static equilibrium under the tube's loads and gravity from
    /// this shape before the first step (Newton from the shape: the
    /// equilibrium it reaches is the one nearest), at rest there.
    pub settle: bool,
}

/// Resume a saved tube: put on an entity with its [`Tube`] (the snapshot's
/// spec, see [`Tube::resume`]); read once when the tube is first built,
/// which then continues bit for bit where the saved one was (under the
/// same loads and fixed timestep). Save with [`TubeBody::snapshot`](crate::TubeBody::snapshot).
/// The rapier bodies a tube's attachments carry are not part of its
/// snapshot: spawn them again with the scene (their `Transform` and
/// `Velocity` as saved) and the resumed tube's attachments carry them; the
/// scene then goes on bit for bit as well.
#[derive(Component, Clone, Debug, PartialEq)]
pub struct TubeResume(pub tube_spline::TubeSnapshot);

/// Most cross-sections a tube may sample (a larger request is rejected, not
/// allocated).
pub const MAX_SAMPLES: usize = 1 << 20;

/// A simulated tube: its description ([`TubeSpec`], the core's one type for
/// it) and how densely to sample it. Spawn it with a `Transform`: the
/// tube's rest shape is given in that entity's local frame (by default from
/// the origin along local +X).
///
/// The first choice is [`Tube::cable`]: a large-deformation cable of a real
/// material ([`Material`]'s presets or your own values), which hangs, coils
/// and swings at frame rate. [`Tube::paper`] is the paper's model (a string
/// under tension `k̂`, not a bending stiffness), for its benchmark.
///
/// The plugin steps at the fixed timestep: `spec.integrator.dt` is the
/// plugin's (the fixed timestep over the substeps), set when the tube is
/// built; the `β`s are yours.
///
/// Changing any field rebuilds the simulation (one factorisation) and keeps
/// the tube's current pose and velocity: the new model (another material,
/// damping, model, element count) takes the old one's shape, re-sampled; a
/// new length keeps the tube from `s = 0` and trims or extends it straight
/// at the far end. Supports hold their nodes where they are. A tube starts
/// on its rest shape, or where its [`TubeStart`] puts it.
#[derive(Component, Clone, Debug, PartialEq)]
#[require(
    Transform,
    TubeLoads,
    TubeSleep,
    TubeSamples,
    crate::messages::TubeReports
)]
pub struct Tube {
    /// The model, its parameters (SI units), elements, rest shape (local
    /// frame), supports (default: `Fixed` at node 0, the entity's origin)
    /// and Newmark's `β`s.
    pub spec: TubeSpec,
    /// Cross-sections sampled into [`TubeSamples`] after each fixed step
    /// (`2..=`[`MAX_SAMPLES`]; default four per element).
    pub samples: usize,
}

impl Tube {
    /// A saved tube to spawn again: its `Tube` and the [`TubeResume`] that
    /// restores its state.
    pub fn resume(snapshot: tube_spline::TubeSnapshot) -> (Self, TubeResume) {
        (Self::from_spec(snapshot.spec.clone()), TubeResume(snapshot))
    }

    /// A tube of this description, four samples per element.
    pub fn from_spec(spec: TubeSpec) -> Self {
        Self {
            samples: 4 * spec.elements + 1,
            spec,
        }
    }

    /// The real-time large-deformation cable ([`Model::Cable`]): `length`
    /// and `outer_radius` \[m\] (a solid section; see
    /// [`Tube::with_inner_radius`]) of `material`, straight along local +X,
    /// clamped at node 0. The one to reach for first.
    pub fn cable(length: f64, outer_radius: f64, material: Material, elements: usize) -> Self {
        Self::from_spec(TubeSpec::cable(length, outer_radius, material, elements))
    }

    /// The geometrically exact (shearable) rod ([`Model::Rod`]).
    pub fn rod(length: f64, outer_radius: f64, material: Material, elements: usize) -> Self {
        Self::from_spec(TubeSpec::rod(length, outer_radius, material, elements))
    }

    /// The shear-rigid large-deformation rod ([`Model::KirchhoffRod`]).
    pub fn kirchhoff_rod(
        length: f64,
        outer_radius: f64,
        material: Material,
        elements: usize,
    ) -> Self {
        Self::from_spec(TubeSpec::kirchhoff_rod(
            length,
            outer_radius,
            material,
            elements,
        ))
    }

    /// The linear Timoshenko beam ([`Model::Timoshenko`]): small
    /// deflections about the rest shape only.
    pub fn beam(length: f64, outer_radius: f64, material: Material, elements: usize) -> Self {
        Self::from_spec(TubeSpec::beam(length, outer_radius, material, elements))
    }

    /// The paper's model ([`Model::Paper`]) with its coefficients: a tube
    /// straight along local +X, clamped (`Fixed`) at node 0.
    pub fn paper(params: TubeParams, elements: usize) -> Self {
        Self::from_spec(TubeSpec::paper(params, elements))
    }

    /// Run another model on the same geometry and material.
    pub fn with_model(mut self, model: Model) -> Self {
        self.spec.model = model;
        self
    }

    /// The linear Timoshenko beam of `material` on this tube's geometry.
    pub fn with_beam(self, material: Material) -> Self {
        self.with_kind(Model::Timoshenko, material)
    }

    /// The linear Euler-Bernoulli beam of `material` on this geometry.
    pub fn with_euler_bernoulli(self, material: Material) -> Self {
        self.with_kind(Model::EulerBernoulli, material)
    }

    /// The large-deformation rod of `material` on this geometry.
    pub fn with_rod(self, material: Material) -> Self {
        self.with_kind(Model::Rod, material)
    }

    /// The shear-rigid large-deformation rod of `material` on this geometry.
    pub fn with_kirchhoff_rod(self, material: Material) -> Self {
        self.with_kind(Model::KirchhoffRod, material)
    }

    /// The real-time cable of `material` on this geometry.
    pub fn with_cable(self, material: Material) -> Self {
        self.with_kind(Model::Cable, material)
    }

    fn with_kind(mut self, kind: fn(tube_spline::Elastic) -> Model, material: Material) -> Self {
        let (length, inner, outer) = self.spec.model.geometry();
        let mut e = tube_spline::Elastic::new(length, outer, material);
        e.inner_radius = inner;
        self.spec.model = kind(e);
        self
    }

    /// A hollow section of inner radius `a` \[m\].
    pub fn with_inner_radius(mut self, inner_radius: f64) -> Self {
        self.spec = self.spec.with_inner_radius(inner_radius);
        self
    }

    /// Use a rest shape (local frame). A fitted curve fixes the length (the
    /// model's length becomes its arc length). A curved rest shape runs the
    /// six-field [`tube_spline::CurvedTube`] for the linear models (the
    /// paper's energy or the Timoshenko beam), some 6× the straight step's
    /// cost; the rods take straight rest shapes.
    pub fn with_rest(mut self, rest: RestShape) -> Self {
        self.spec = self.spec.with_rest(rest);
        self
    }

    /// Replace the supports.
    pub fn with_supports(mut self, supports: Vec<Support>) -> Self {
        self.spec.supports = supports;
        self
    }

    /// Set the number of sampled cross-sections.
    pub fn with_samples(mut self, samples: usize) -> Self {
        self.samples = samples;
        self
    }

    /// Set Newmark's `(β1, β2)`.
    pub fn with_betas(mut self, beta1: f64, beta2: f64) -> Self {
        self.spec.integrator.beta1 = beta1;
        self.spec.integrator.beta2 = beta2;
        self
    }

    /// Set the number of elements (the samples follow, four per element).
    pub fn with_elements(mut self, elements: usize) -> Self {
        self.spec.elements = elements;
        self.samples = 4 * elements + 1;
        self
    }
}
