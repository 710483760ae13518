//! Building a rod: its layout, quadrature, mass and rest state from a
//! [`BeamConfig`] and [`RodOptions`] (the first stage; `assemble`, `solve`,
//! `integrate` and `statics` follow).

use super::*;

impl RodTube {
    /// Build a rod with default Newton settings and the rigidities of the
    /// beam's material and annulus. `beam.theory` picks the rod:
    /// `Timoshenko` the Cosserat (shearable) one, `EulerBernoulli` the
    /// Kirchhoff (shear-rigid) one (see the module docs). Straight rest shapes.
    pub fn new(beam: BeamConfig) -> Result<Self> {
        Self::with_options(beam, RodOptions::default())
    }

    /// Build a rod with the given Newton settings.
    pub fn with_options(beam: BeamConfig, options: RodOptions) -> Result<Self> {
        let (_, r) = crate::beam::prepare(&beam)?;
        let rig = RodRigidities {
            ea: r.ea,
            kga: r.kga,
            ei: r.ei,
            gj: r.gj,
        };
        Self::with_rigidities(beam, options, rig)
    }

    /// Build a rod with rigidities given directly (the beam's material then
    /// gives the density and damping only).
    pub fn with_rigidities(
        beam: BeamConfig,
        options: RodOptions,
        rigidities: RodRigidities,
    ) -> Result<Self> {
        options.validate()?;
        rigidities.validate()?;
        let (section, r) = crate::beam::prepare(&beam)?;
        let rest_frame = beam
            .rest
            .straight_frame()
            .ok_or(TubeError::UnsupportedRestShape {
                model: "RodTube",
                use_instead: "CurvedTube (linear)",
            })?;
        let m = beam.material;
        // One quintic element cannot keep its director's length through a
        // bend of 90° or more (it collapses mid-element): two and up can.
        if beam.elements < 2 {
            return Err(TubeError::InvalidElementCount {
                elements: beam.elements,
                min: 2,
                max: crate::MAX_ELEMENTS,
            });
        }
        let origin = beam.rest.position(0.0);
        let nelt = beam.elements;
        let e = ReferenceElement::new();
        let lay = Layout {
            kirchhoff: beam.theory == BeamTheory::EulerBernoulli,
        };
        let spec = beam.spec(rod_kind(lay, options));
        let h = spec.element_length();
        let rows = lay.per_node() * (nelt + 1);
        let n = 3 * rows;
        let kd = lay.half_bandwidth();
        // `ρA` on the axis, `ρI` on the Cosserat director; the Kirchhoff rod
        // has no rotary inertia (as the Euler-Bernoulli beam, its limit).
        let fields: &[(usize, f64)] = if lay.kirchhoff {
            &[(0, r.rho_a)]
        } else {
            &[(0, r.rho_a), (1, r.rho_i)]
        };
        let mut mass = SymBand::zeros(n, kd);
        for el in 0..nelt {
            for a in 0..6 {
                for b in 0..6 {
                    let (ja, ka, jb, kb) = (el + a / 3, a % 3, el + b / 3, b % 3);
                    for &(field, inertia) in fields {
                        let (ra, rb) = if field == 0 {
                            (lay.axis(ja, ka), lay.axis(jb, kb))
                        } else {
                            (lay.director(ja, ka), lay.director(jb, kb))
                        };
                        if ra >= rb {
                            for c in 0..3 {
                                mass.add(3 * ra + c, 3 * rb + c, inertia * h * e.mass[a][b]);
                            }
                        }
                    }
                }
            }
        }
        let mut unit_mass = SymBand::zeros(3 * (nelt + 1), 5);
        for el in 0..nelt {
            for a in 0..6 {
                for b in 0..=a {
                    unit_mass.add(3 * el + a, 3 * el + b, h * e.mass[a][b]);
                }
            }
        }
        // Twist: ρJ h M̂ and GJ Ŝ / h, held where a support holds rotation.
        let trows = 3 * (nelt + 1);
        let (mut mt, mut kt) = (SymBand::zeros(trows, 5), SymBand::zeros(trows, 5));
        for el in 0..nelt {
            for a in 0..6 {
                for b in 0..=a {
                    mt.add(3 * el + a, 3 * el + b, r.rho_j * h * e.mass[a][b]);
                    kt.add(
                        3 * el + a,
                        3 * el + b,
                        rigidities.gj / h * e.stiffness[a][b],
                    );
                }
            }
        }
        let twist_held = twist_held_rows(&beam.supports);
        let twist = LaneSystem::new(
            mt,
            kt,
            m.mass_damping,
            m.stiffness_damping,
            &twist_held,
            beam.newmark,
            "G_twist",
        )?;
        let quad = crate::quadrature::gauss_legendre(lay.quadrature_points())
            .into_iter()
            .map(|(xi, w)| {
                let d1 = crate::basis::first_derivatives(xi);
                let d2 = crate::basis::second_derivatives(xi);
                QuadPoint {
                    weight: w,
                    value: crate::basis::values(xi),
                    d1: d1.map(|v| v / h),
                    d2: d2.map(|v| v / (h * h)),
                }
            })
            .collect();
        let t = rest_frame * Vector3::z();
        let supports = beam
            .supports
            .iter()
            .map(|s| RodSupport {
                node: s.node,
                kind: s.kind,
                holds: s.holds,
                target: [origin + t * (s.node as f64 * h), t * h, Vector3::zeros()],
                frame: rest_frame,
                director: [Vector3::zeros(); 2],
            })
            .collect();
        let nq = nelt * lay.quadrature_points();
        options.fits(lay)?;
        let density = density_of(lay, &rigidities, h, options.bending);
        let mut rod = Self {
            lay,
            density,
            rigidities,
            options,
            h,
            rest_frame,
            origin,
            quad,
            x: vec![[0.0; 3]; rows],
            v: vec![[0.0; 3]; rows],
            x_start: vec![[0.0; 3]; rows],
            x_saved: vec![[0.0; 3]; rows],
            normals: frames::NodeNormals::default(),
            v_saved: vec![[0.0; 3]; rows],
            v_mid: vec![[0.0; 3]; rows],
            v_mid_saved: vec![[0.0; 3]; rows],
            // Set by `refresh_density` below.
            rest_hessian: energy::Hessian {
                blocks: [[Matrix3::zeros(); 3]; 3],
            },
            rest_tangent: t,
            metric: vec![[[Matrix3::zeros(); 3]; 3]; nq],
            metric_frozen: false,
            step_tangent: StepTangent::Averaged,
            metric_blocks: Vec::new(),
            unstable: 0,
            residual_floor: 1e3
                * f64::EPSILON
                * h
                * (rigidities.ea + 2.0 * rigidities.kga + rigidities.ei / (h * h)),
            strain: vec![[Vector3::zeros(); 3]; nq],
            psi: vec![0.0; nq],
            trial_strain: vec![[Vector3::zeros(); 3]; nq],
            trial_psi: vec![0.0; nq],
            stretch: vec![0.0; nq],
            trial_stretch: vec![0.0; nq],
            strains_saved: (
                vec![[Vector3::zeros(); 3]; nq],
                vec![0.0; nq],
                vec![0.0; nq],
            ),
            tangent: SymBand::zeros(n, kd),
            factor: factor::RodFactor::new(lay.kirchhoff),
            scratch: scratch::Scratch::new(n, kd, rows, lay.kirchhoff),
            factor_valid: false,
            mass,
            unit_mass,
            inertias: [r.rho_a, r.rho_i],
            lumped: Vec::new(),
            load: vec![[0.0; 3]; rows],
            load_prev: vec![[0.0; 3]; rows],
            load_changed: false,
            torques: Vec::new(),
            torque_density: Vector3::zeros(),
            twist_moment: vec![0.0; nq],
            twist_trial: vec![[0.0]; twist.x.len()],
            twist_gradient: vec![0.0; 3 * rows],
            twist_gradient_weight: 0.0,
            twist_span: (0, 0),
            dens_scalar: e.assembled_load(nelt, h),
            densities: Densities::default(),
            supports,
            twist_saved: std::array::from_fn(|_| vec![[0.0]; twist.x.len()]),
            twist,
            base: rest_frame,
            bending: None,
            last_residual: vec![[0.0; 3]; rows],
            stats: RodStats::default(),
            time: 0.0,
            steps: 0,
            epoch: 0,
            bodies: crate::model::LumpedBodies::default(),
            beam,
            spec,
            section,
        };
        rod.refresh_density();
        rod.reset_state();
        Ok(rod)
    }
}

/// The density of a rod of layout `lay` (element length `h` \[m\]).
pub(super) fn density_of(lay: Layout, r: &RodRigidities, h: f64, bending: RodBending) -> Density {
    if lay.kirchhoff {
        // The director is `p'` itself: no shear, no gauge.
        Density {
            ea: r.ea,
            kga: 0.0,
            ei: r.ei,
            gauge: 0.0,
            kirchhoff: true,
            isotropic: bending == RodBending::Isotropic,
        }
    } else {
        Density {
            ea: r.ea,
            kga: r.kga,
            ei: r.ei,
            // Between the bending scale `EI/h²` (the gauge's radial stiffness
            // must hold the director's length against the bending terms) and
            // `κGA` (its transverse curvature `2 k_g (|n|² - 1)`, negative
            // where `|n| < 1`, must stay below the physical stiffnesses).
            gauge: (r.kga * r.ei).sqrt() / h,
            kirchhoff: false,
            isotropic: false,
        }
    }
}

/// Which [`Model`] a rod of layout `lay` and `options` is: the real-time
/// cable is the Kirchhoff rod with [`RodOptions::real_time`].
pub(super) fn rod_kind(lay: Layout, options: RodOptions) -> fn(crate::spec::Elastic) -> Model {
    if !lay.kirchhoff {
        Model::Rod
    } else if options == RodOptions::real_time() {
        Model::Cable
    } else {
        Model::KirchhoffRod
    }
}

/// Rows of the twist system the supports hold (`Fixed`: the value;
/// `PaperClamp`: value and both derivatives).
pub(super) fn twist_held_rows(supports: &[Support]) -> Vec<usize> {
    let mut rows = Vec::new();
    for s in supports.iter().filter(|s| s.holds.holds(Field::Rotation)) {
        rows.extend((0..step::held_orders(s.kind)).map(|k| 3 * s.node + k));
    }
    rows
}
