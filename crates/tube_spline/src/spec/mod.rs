//! One description of a tube, and the one factory that builds any model
//! from it.
//!
//! A [`TubeSpec`] says everything a tube is before it moves: the model and
//! its parameters ([`Model`]: the paper's coefficients, or the geometry
//! and [`Material`] of a real tube for the beams, rods and the real-time
//! cable), the element count, the rest shape, the supports and the
//! integrator. [`TubeSpec::build`] makes the model; every model answers
//! [`crate::TubeModel::spec`] with the spec it runs. The Bevy plugin's
//! component, tube files ([`crate::file`]), assets and the CLI all go
//! through it. It is serialisable both ways (RON, as tube files are), and
//! a spec written and read back is equal bit for bit.
//!
//! ```
//! use tube_spline::spec::{Material, TubeSpec};
//! // A 2 m silicone hose, 8 mm outer and 5 mm inner radius, clamped at s = 0.
//! let spec = TubeSpec::cable(2.0, 0.008, Material::SILICONE_RUBBER, 32).with_inner_radius(0.005);
//! let model = spec.build()?;
//! assert_eq!(model.spec(), &spec);
//! # Ok::<(), tube_spline::TubeError>(())
//! ```

pub mod material;
pub mod rest;
mod section;

pub use material::Material;
pub use rest::{RestError, RestKey, RestSpec};
pub use section::Section;

use crate::beam::{BeamConfig, BeamTheory, BeamTube};
use crate::error::Result;
use crate::geometry::RestShape;
use crate::model::{NodeDofs, TubeConfig, TubeModel};
use crate::params::{Newmark, Support, TubeParams};
use crate::{CurvedTube, Field, PaperTube, RodOptions, RodTube};
use serde::{Deserialize, Serialize};

/// A tube of a real material: its geometry and material (SI), flat as a
/// tube file writes it (`length`, radii, then [`Material`]'s fields).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Elastic {
    /// Length `L` \[m\] (a fitted rest shape replaces it by its arc length).
    pub length: f64,
    /// Inner radius `a` \[m\], `0 ≤ a < b` (0: a solid rod).
    pub inner_radius: f64,
    /// Outer radius `b` \[m\].
    pub outer_radius: f64,
    /// Young's modulus `E` \[Pa\].
    pub youngs_modulus: f64,
    /// Poisson's ratio `ν`.
    pub poisson: f64,
    /// Density `ρ` \[kg/m³\].
    pub density: f64,
    #[serde(default)]
    /// Mass-proportional damping `α` \[1/s\] (default 0).
    pub mass_damping: f64,
    #[serde(default)]
    /// Stiffness-proportional damping `β` \[s\] (default 0).
    pub stiffness_damping: f64,
}

impl Elastic {
    /// A solid tube of `length` and `outer_radius` \[m\] of `material`.
    pub fn new(length: f64, outer_radius: f64, material: Material) -> Self {
        Self {
            length,
            inner_radius: 0.0,
            outer_radius,
            youngs_modulus: material.youngs_modulus,
            poisson: material.poisson,
            density: material.density,
            mass_damping: material.mass_damping,
            stiffness_damping: material.stiffness_damping,
        }
    }

    /// The material.
    pub fn material(&self) -> Material {
        Material {
            youngs_modulus: self.youngs_modulus,
            poisson: self.poisson,
            density: self.density,
            mass_damping: self.mass_damping,
            stiffness_damping: self.stiffness_damping,
        }
    }

    /// Replace the material, keeping the geometry.
    pub fn set_material(&mut self, m: Material) {
        *self = Self {
            inner_radius: self.inner_radius,
            ..Self::new(self.length, self.outer_radius, m)
        };
    }
}

/// Which model a tube runs, with its parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Model {
    /// The paper's oriented-spline string ([`PaperTube`]; [`CurvedTube`] on a
    /// curved rest shape): its own `k̂` (a tension \[N\], not a bending
    /// stiffness), `ℓ̂`, `μ̂`, `m̂`. Table 1 and `tube-bench` run it.
    Paper(TubeParams),
    /// The linear Timoshenko beam ([`BeamTube`]; [`CurvedTube`] when curved).
    Timoshenko(Elastic),
    /// The linear shear-rigid beam (straight rest shapes).
    EulerBernoulli(Elastic),
    /// Large deformation: the geometrically exact (Cosserat) rod
    /// ([`RodTube`], straight rest shapes, 2 elements or more).
    Rod(Elastic),
    /// Large deformation, shear-rigid: the Kirchhoff rod (`RodTube` with
    /// [`BeamTheory::EulerBernoulli`]).
    KirchhoffRod(Elastic),
    /// Large deformation in real time: the Kirchhoff rod with
    /// [`RodOptions::real_time`] (isotropic bending, one solve a step,
    /// controlled dissipation 2). The one to reach for first: hangs, coils
    /// and swings through any rotation at frame or haptic rate.
    Cable(Elastic),
}

impl Model {
    /// The name as a description writes it (`Cable`, `Paper`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            Model::Paper(_) => "Paper",
            Model::Timoshenko(_) => "Timoshenko",
            Model::EulerBernoulli(_) => "EulerBernoulli",
            Model::Rod(_) => "Rod",
            Model::KirchhoffRod(_) => "KirchhoffRod",
            Model::Cable(_) => "Cable",
        }
    }

    /// The geometry and material of a physical model (all but the paper's).
    pub fn elastic(&self) -> Option<&Elastic> {
        match self {
            Model::Paper(_) => None,
            Model::Timoshenko(e)
            | Model::EulerBernoulli(e)
            | Model::Rod(e)
            | Model::KirchhoffRod(e)
            | Model::Cable(e) => Some(e),
        }
    }

    fn elastic_mut(&mut self) -> Option<&mut Elastic> {
        match self {
            Model::Paper(_) => None,
            Model::Timoshenko(e)
            | Model::EulerBernoulli(e)
            | Model::Rod(e)
            | Model::KirchhoffRod(e)
            | Model::Cable(e) => Some(e),
        }
    }

    /// The material (`None` for the paper's model, which has coefficients).
    pub fn material(&self) -> Option<Material> {
        self.elastic().map(Elastic::material)
    }

    /// `(length, inner radius, outer radius)` \[m\].
    pub fn geometry(&self) -> (f64, f64, f64) {
        match self {
            Model::Paper(p) => (p.length, p.inner_radius, p.outer_radius),
            Model::Timoshenko(e)
            | Model::EulerBernoulli(e)
            | Model::Rod(e)
            | Model::KirchhoffRod(e)
            | Model::Cable(e) => (e.length, e.inner_radius, e.outer_radius),
        }
    }

    /// Set the length \[m\].
    pub fn set_length(&mut self, length: f64) {
        match self {
            Model::Paper(p) => p.length = length,
            _ => self.elastic_mut().expect("physical").length = length,
        }
    }

    /// Set the radii \[m\].
    pub fn set_radii(&mut self, inner_radius: f64, outer_radius: f64) {
        match self {
            Model::Paper(p) => {
                p.inner_radius = inner_radius;
                p.outer_radius = outer_radius;
            }
            _ => {
                let e = self.elastic_mut().expect("physical");
                e.inner_radius = inner_radius;
                e.outer_radius = outer_radius;
            }
        }
    }

    /// This model with `material`: a physical model keeps its kind and
    /// geometry; the paper's becomes the real-time cable of that geometry
    /// (the paper's coefficients are not a material).
    pub fn with_material(mut self, material: Material) -> Self {
        if let Some(e) = self.elastic_mut() {
            e.set_material(material);
            return self;
        }
        let (l, a, b) = self.geometry();
        let mut e = Elastic::new(l, b, material);
        e.inner_radius = a;
        Model::Cable(e)
    }

    /// Replace the material in place (see [`Model::with_material`]).
    pub fn set_material(&mut self, material: Material) {
        *self = self.with_material(material);
    }

    /// The same kind of model with another geometry and material record
    /// (`Paper` becomes the Timoshenko beam: the paper's model has no
    /// material).
    pub fn with_elastic(self, e: Elastic) -> Self {
        match self {
            Model::Paper(_) | Model::Timoshenko(_) => Model::Timoshenko(e),
            Model::EulerBernoulli(_) => Model::EulerBernoulli(e),
            Model::Rod(_) => Model::Rod(e),
            Model::KirchhoffRod(_) => Model::KirchhoffRod(e),
            Model::Cable(_) => Model::Cable(e),
        }
    }

    /// Mass per unit length \[kg/m\]: `μ̂ A` or `ρ A`.
    pub fn mass_per_length(&self) -> f64 {
        let (_, a, b) = self.geometry();
        let area = std::f64::consts::PI * (b * b - a * a);
        match self {
            Model::Paper(p) => p.density * area,
            _ => self.elastic().expect("physical").density * area,
        }
    }

    /// Whether this is one of the large-deformation rods.
    pub fn is_rod(&self) -> bool {
        matches!(
            self,
            Model::Rod(_) | Model::KirchhoffRod(_) | Model::Cable(_)
        )
    }

    /// Whether a section's bending rotation is its axis' slope (the
    /// Euler-Bernoulli beam, the Kirchhoff rod and the cable, unshearable)
    /// rather than a rotation field of its own (the paper's model,
    /// Timoshenko, the shearable rod's director): what turns a section,
    /// for [`crate::joint`].
    pub fn sections_follow_axis(&self) -> bool {
        matches!(
            self,
            Model::KirchhoffRod(_) | Model::Cable(_) | Model::EulerBernoulli(_)
        )
    }

    fn validate(&self) -> Result<()> {
        match self {
            Model::Paper(p) => p.validate(),
            _ => {
                let e = self.elastic().expect("physical");
                crate::params::check_geometry(e.length, e.inner_radius, e.outer_radius)?;
                e.material().validate()
            }
        }
    }
}

/// Everything a tube is before it moves (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TubeSpec {
    /// The model and its parameters.
    pub model: Model,
    /// Number of elements `Nelt`, `1..=MAX_ELEMENTS` (the rods: 2 or more).
    pub elements: usize,
    /// The rest shape (default: from the origin along +x).
    #[serde(with = "rest::serde_rest", default = "rest::along_x")]
    pub rest: RestShape,
    /// Supports, at most one per node (default none).
    #[serde(default)]
    pub supports: Vec<Support>,
    /// Time step and Newmark parameters.
    pub integrator: Newmark,
}

/// The time step of a spec built without one \[s\]: a 60 Hz frame.
pub const DEFAULT_DT: f64 = 1.0 / 60.0;

impl TubeSpec {
    /// A tube of `model` with `elements` elements along +x from the origin,
    /// clamped (`Fixed`) at node 0, stepped at [`DEFAULT_DT`] by the
    /// trapezoidal rule.
    pub fn new(model: Model, elements: usize) -> Self {
        Self {
            model,
            elements,
            rest: RestShape::along_x(),
            supports: vec![Support::fixed(0)],
            integrator: Newmark::average_acceleration(DEFAULT_DT),
        }
    }

    /// The real-time large-deformation cable ([`Model::Cable`]): a solid
    /// section of `outer_radius` \[m\], `length` \[m\], of `material`.
    pub fn cable(length: f64, outer_radius: f64, material: Material, elements: usize) -> Self {
        Self::physical(Model::Cable, length, outer_radius, material, elements)
    }

    /// The geometrically exact (shearable) rod ([`Model::Rod`]).
    pub fn rod(length: f64, outer_radius: f64, material: Material, elements: usize) -> Self {
        Self::physical(Model::Rod, length, outer_radius, material, elements)
    }

    /// The shear-rigid large-deformation rod ([`Model::KirchhoffRod`]).
    pub fn kirchhoff_rod(
        length: f64,
        outer_radius: f64,
        material: Material,
        elements: usize,
    ) -> Self {
        Self::physical(
            Model::KirchhoffRod,
            length,
            outer_radius,
            material,
            elements,
        )
    }

    /// The linear Timoshenko beam ([`Model::Timoshenko`]).
    pub fn beam(length: f64, outer_radius: f64, material: Material, elements: usize) -> Self {
        Self::physical(Model::Timoshenko, length, outer_radius, material, elements)
    }

    /// The linear shear-rigid beam ([`Model::EulerBernoulli`]).
    pub fn euler_bernoulli(
        length: f64,
        outer_radius: f64,
        material: Material,
        elements: usize,
    ) -> Self {
        Self::physical(
            Model::EulerBernoulli,
            length,
            outer_radius,
            material,
            elements,
        )
    }

    /// A physical model `kind` of a solid section.
    fn physical(
        kind: fn(Elastic) -> Model,
        length: f64,
        outer_radius: f64,
        material: Material,
        elements: usize,
    ) -> Self {
        Self::new(kind(Elastic::new(length, outer_radius, material)), elements)
    }

    /// The paper's model with its coefficients ([`Model::Paper`]).
    pub fn paper(params: TubeParams, elements: usize) -> Self {
        Self::new(Model::Paper(params), elements)
    }

    /// The paper's benchmark (its Section 4): [`TubeConfig::paper_benchmark`].
    pub fn paper_benchmark(elements: usize) -> Self {
        TubeConfig::paper_benchmark(elements).into()
    }

    /// With inner radius `a` \[m\] (a hollow tube).
    pub fn with_inner_radius(mut self, inner_radius: f64) -> Self {
        let (_, _, b) = self.model.geometry();
        self.model.set_radii(inner_radius, b);
        self
    }

    /// With another rest shape; a fitted curve sets the length to its arc
    /// length.
    pub fn with_rest(mut self, rest: RestShape) -> Self {
        if let Some(l) = rest.fixed_length() {
            self.model.set_length(l);
        }
        self.rest = rest;
        self
    }

    /// With other supports.
    pub fn with_supports(mut self, supports: Vec<Support>) -> Self {
        self.supports = supports;
        self
    }

    /// With time step `dt` \[s\] (keeping Newmark's `β`s).
    pub fn with_dt(mut self, dt: f64) -> Self {
        self.integrator.dt = dt;
        self
    }

    /// With another integrator.
    pub fn with_integrator(mut self, integrator: Newmark) -> Self {
        self.integrator = integrator;
        self
    }

    /// With another model (and its parameters).
    pub fn with_model(mut self, model: Model) -> Self {
        self.model = model;
        self
    }

    /// Length `L` \[m\].
    pub fn length(&self) -> f64 {
        self.model.geometry().0
    }

    /// Inner radius `a` \[m\].
    pub fn inner_radius(&self) -> f64 {
        self.model.geometry().1
    }

    /// Outer radius `b` \[m\].
    pub fn outer_radius(&self) -> f64 {
        self.model.geometry().2
    }

    /// Mass per unit length \[kg/m\].
    pub fn mass_per_length(&self) -> f64 {
        self.model.mass_per_length()
    }

    /// Element length `h = L / Nelt` \[m\].
    pub fn element_length(&self) -> f64 {
        self.length() / self.elements as f64
    }

    /// `Ndof = 18 (Nelt + 1)`, the paper's count.
    pub fn ndof(&self) -> usize {
        18 * (self.elements + 1)
    }

    /// Element and local coordinate of arc length `s` (see [`TubeConfig::locate`]).
    pub fn locate(&self, s: f64) -> Result<(usize, f64)> {
        crate::model::locate(self.length(), self.elements, s)
    }

    /// A node index within `0..=Nelt`.
    pub fn check_node(&self, node: usize) -> Result<()> {
        crate::model::check_node(self.elements, node)
    }

    /// Check a prescribed motion (see [`TubeModel::prescribe`]).
    pub fn check_prescription(&self, node: usize, field: Field, dofs: &NodeDofs) -> Result<()> {
        crate::model::check_prescription(
            self.element_length(),
            self.elements,
            &self.supports,
            node,
            field,
            dofs,
        )
    }

    /// Check every field (the model's parameters, the element count, the
    /// rest shape against the length, the supports, the integrator).
    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        self.integrator.validate()?;
        crate::model::check_layout(self.length(), self.elements, &self.rest, &self.supports)
    }

    /// The paper model's configuration (`None` for the physical models).
    pub fn paper_config(&self) -> Option<TubeConfig> {
        match self.model {
            Model::Paper(params) => Some(TubeConfig {
                params,
                elements: self.elements,
                rest: self.rest.clone(),
                supports: self.supports.clone(),
                newmark: self.integrator,
            }),
            _ => None,
        }
    }

    /// A physical model's beam configuration (`None` for the paper's).
    pub fn beam_config(&self) -> Option<BeamConfig> {
        let e = self.model.elastic()?;
        Some(BeamConfig {
            length: e.length,
            inner_radius: e.inner_radius,
            outer_radius: e.outer_radius,
            material: e.material(),
            elements: self.elements,
            rest: self.rest.clone(),
            supports: self.supports.clone(),
            newmark: self.integrator,
            theory: match self.model {
                Model::Timoshenko(_) | Model::Rod(_) => BeamTheory::Timoshenko,
                _ => BeamTheory::EulerBernoulli,
            },
        })
    }

    /// Build the model this describes (one factorisation): the one factory
    /// of this crate. A fitted rest shape fixes the length first.
    pub fn build(&self) -> Result<Box<dyn TubeModel>> {
        let mut spec = self.clone();
        if let Some(l) = spec.rest.fixed_length() {
            spec.model.set_length(l);
        }
        let curved = !spec.rest.is_straight();
        Ok(match spec.model {
            Model::Paper(_) => {
                let cfg = spec.paper_config().expect("paper");
                if curved {
                    Box::new(CurvedTube::paper(cfg)?)
                } else {
                    Box::new(PaperTube::new(cfg)?)
                }
            }
            Model::Timoshenko(_) | Model::EulerBernoulli(_) => {
                let beam = spec.beam_config().expect("physical");
                if curved {
                    Box::new(CurvedTube::beam(beam)?)
                } else {
                    Box::new(BeamTube::new(beam)?)
                }
            }
            Model::Rod(_) | Model::KirchhoffRod(_) => {
                Box::new(RodTube::new(spec.beam_config().expect("physical"))?)
            }
            Model::Cable(_) => Box::new(RodTube::with_options(
                spec.beam_config().expect("physical"),
                RodOptions::real_time(),
            )?),
        })
    }

    /// The spec of a physical model built from `beam`: `kind` picks the
    /// variant (`Timoshenko`, `EulerBernoulli`, `Rod`, `KirchhoffRod`, `Cable`).
    pub(crate) fn from_beam(beam: &BeamConfig, kind: fn(Elastic) -> Model) -> Self {
        let m = beam.material;
        Self {
            model: kind(Elastic {
                inner_radius: beam.inner_radius,
                ..Elastic::new(beam.length, beam.outer_radius, m)
            }),
            elements: beam.elements,
            rest: beam.rest.clone(),
            supports: beam.supports.clone(),
            integrator: beam.newmark,
        }
    }
}

impl From<TubeConfig> for TubeSpec {
    fn from(c: TubeConfig) -> Self {
        Self {
            model: Model::Paper(c.params),
            elements: c.elements,
            rest: c.rest,
            supports: c.supports,
            integrator: c.newmark,
        }
    }
}

#[cfg(test)]
mod tests;
