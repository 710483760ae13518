//! Materials: the elastic constants, density and damping of what a tube is
//! made of (SI units), with presets for the tubes people simulate.

use crate::error::{Result, TubeError, check_finite};
use serde::{Deserialize, Serialize};

/// An isotropic elastic material: Young's modulus `E` \[Pa\], Poisson's
/// ratio `ν`, density `ρ` \[kg/m³\], and Rayleigh damping `C = α M + β K`
/// with `α` \[1/s\] (mass-proportional: it acts on the tube's own mass, and
/// also resists rigid motion, like air drag) and `β` \[s\]
/// (stiffness-proportional: it leaves rigid motion alone). The shear
/// modulus is `G = E / (2 (1 + ν))`.
///
/// The presets' values are typical, not guaranteed: a part's data sheet
/// wins. Each names its source; rubbers' moduli come from their Shore A
/// hardness by Gent's relation (A. N. Gent, *Trans. Inst. Rubber Ind.* 34,
/// 46-57, 1958), `E = 0.0981 (56 + 7.62336 S) / (0.137505 (254 - 2.54 S))`
/// MPa. Presets are undamped: add the damping of your scene with
/// [`Material::with_damping`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Young's modulus `E` \[Pa\].
    pub youngs_modulus: f64,
    /// Poisson's ratio `ν`, `-1 < ν ≤ ½`.
    pub poisson: f64,
    /// Density `ρ` \[kg/m³\].
    pub density: f64,
    /// Mass-proportional damping `α` \[1/s\] (default 0).
    #[serde(default)]
    pub mass_damping: f64,
    /// Stiffness-proportional damping `β` \[s\] (default 0; the
    /// large-deformation rods take it on their rest stiffness turned with
    /// each section, so rigid motion of any size is not damped).
    #[serde(default)]
    pub stiffness_damping: f64,
}

impl Material {
    /// Silicone rubber tubing, Shore 50A: `E` 2.46 MPa (Gent), `ν` 0.49
    /// (nearly incompressible), `ρ` 1120 kg/m³ (data sheets of medical
    /// silicone tubing give 1.10-1.20 g/cm³).
    pub const SILICONE_RUBBER: Self = Self::new(2.46e6, 0.49, 1120.0);
    /// Natural rubber hose, Shore 60A: `E` 3.61 MPa (Gent), `ν` 0.49,
    /// `ρ` 1100 kg/m³ (filled natural rubber, 1.0-1.2 g/cm³).
    pub const NATURAL_RUBBER: Self = Self::new(3.61e6, 0.49, 1100.0);
    /// Flexible (plasticised) PVC tubing, Shore 80A: `E` 9.35 MPa (Gent),
    /// `ν` 0.45, `ρ` 1250 kg/m³ (flexible PVC compounds, 1.2-1.35 g/cm³).
    pub const FLEXIBLE_PVC: Self = Self::new(9.35e6, 0.45, 1250.0);
    /// Thermoplastic polyurethane catheter shaft, Shore 80A: `E` 25 MPa
    /// (flexural modulus of 80A medical TPU grades, e.g. Lubrizol's
    /// Pellethane 2363-80AE data sheet), `ν` 0.48, `ρ` 1130 kg/m³.
    pub const POLYURETHANE: Self = Self::new(25e6, 0.48, 1130.0);
    /// Nylon 12 (PA12) catheter shaft: `E` 1.3 GPa (tensile modulus of
    /// PA12 grades by ISO 527, 1.1-1.6 GPa), `ν` 0.4, `ρ` 1010 kg/m³.
    pub const NYLON_12: Self = Self::new(1.3e9, 0.4, 1010.0);
    /// Nitinol guidewire core, austenitic (superelastic at body
    /// temperature): `E` 75 GPa (austenite 70-80 GPa), `ν` 0.33, `ρ` 6450
    /// kg/m³ (Duerig, Pelton and Stöckel, *Mater. Sci. Eng. A* 273-275,
    /// 149-160, 1999). Linear: the superelastic plateau beyond about 1 %
    /// strain is not modelled.
    pub const NITINOL: Self = Self::new(75e9, 0.33, 6450.0);
    /// Stainless steel 304 guidewire: `E` 193 GPa, `ν` 0.29, `ρ` 8000 kg/m³
    /// (AISI 304 annealed, ASM Handbook vol. 1).
    pub const STAINLESS_STEEL: Self = Self::new(193e9, 0.29, 8000.0);
    /// Steel wire rope (6×36, steel core) as a solid rod of the rope's
    /// diameter: `E` 60 GPa on the full circle (a rope modulus of about
    /// 100 GPa on the metallic area, which fills some 60 % of the circle),
    /// `ν` 0.3, `ρ` 5100 kg/m³ (0.40 kg/m at 10 mm, from EN 12385-4 mass
    /// tables). The axial stiffness is the rope's; its bending stiffness
    /// is a solid rod's, an upper bound (a rope's wires slide as it bends).
    pub const STEEL_WIRE_ROPE: Self = Self::new(60e9, 0.3, 5100.0);
    /// Dynamic climbing rope (kernmantle nylon, 10 mm), as a solid rod of
    /// the rope's diameter: `E` 127 MPa from an elongation of 8 % under
    /// 80 kg (EN 892 allows up to 10 %), `ν` 0.3, `ρ` 830 kg/m³ (65 g/m).
    /// Its bending stiffness is an upper bound, as for a wire rope.
    pub const CLIMBING_ROPE: Self = Self::new(127e6, 0.3, 830.0);

    /// A material of your own: `E` \[Pa\], `ν`, `ρ` \[kg/m³\], undamped
    /// (checked when a tube is built from it).
    pub const fn new(youngs_modulus: f64, poisson: f64, density: f64) -> Self {
        Self {
            youngs_modulus,
            poisson,
            density,
            mass_damping: 0.0,
            stiffness_damping: 0.0,
        }
    }

    /// From `E`, `ν` and `ρ`, checked at once (`-1 < ν ≤ ½`).
    pub fn from_poisson(youngs_modulus: f64, poisson: f64, density: f64) -> Result<Self> {
        let m = Self::new(youngs_modulus, poisson, density);
        m.check_poisson()?;
        Ok(m)
    }

    /// This material with mass damping `α` \[1/s\] and stiffness damping
    /// `β` \[s\].
    pub const fn with_damping(mut self, mass_damping: f64, stiffness_damping: f64) -> Self {
        self.mass_damping = mass_damping;
        self.stiffness_damping = stiffness_damping;
        self
    }

    /// Shear modulus `G = E / (2 (1 + ν))` \[Pa\].
    pub fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson))
    }

    fn check_poisson(&self) -> Result<()> {
        check_finite("poisson", &[self.poisson])?;
        if !(self.poisson > -1.0 && self.poisson <= 0.5) {
            return Err(TubeError::InvalidParameter {
                field: "poisson",
                value: self.poisson,
                reason: "must be in (-1, 0.5]",
            });
        }
        Ok(())
    }

    /// Check every field; the error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        use crate::limits::{DAMPING, DENSITY, STIFFNESS, check_range};
        check_range("youngs_modulus", self.youngs_modulus, STIFFNESS)?;
        self.check_poisson()?;
        check_range("shear_modulus", self.shear_modulus(), STIFFNESS)?;
        check_range("density", self.density, DENSITY)?;
        for (field, v) in [
            ("mass_damping", self.mass_damping),
            ("stiffness_damping", self.stiffness_damping),
        ] {
            check_finite(field, &[v])?;
            if v > DAMPING {
                check_range(field, v, (0.0, DAMPING))?;
            }
            if v < 0.0 {
                return Err(TubeError::InvalidParameter {
                    field,
                    value: v,
                    reason: "must be >= 0",
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gent's relation, evaluated independently of the constants above.
    fn gent(shore_a: f64) -> f64 {
        0.0981e6 * (56.0 + 7.62336 * shore_a) / (0.137505 * (254.0 - 2.54 * shore_a))
    }

    #[test]
    fn rubber_presets_follow_gents_relation() {
        for (m, shore) in [
            (Material::SILICONE_RUBBER, 50.0),
            (Material::NATURAL_RUBBER, 60.0),
            (Material::FLEXIBLE_PVC, 80.0),
        ] {
            let e = gent(shore);
            assert!((m.youngs_modulus - e).abs() < 0.005 * e, "{m:?} vs {e}");
        }
    }

    #[test]
    fn presets_are_valid_and_shear_modulus_follows_poisson() {
        for m in [
            Material::SILICONE_RUBBER,
            Material::NATURAL_RUBBER,
            Material::FLEXIBLE_PVC,
            Material::POLYURETHANE,
            Material::NYLON_12,
            Material::NITINOL,
            Material::STAINLESS_STEEL,
            Material::STEEL_WIRE_ROPE,
            Material::CLIMBING_ROPE,
        ] {
            m.validate().unwrap();
            let g = m.shear_modulus();
            assert!((m.youngs_modulus / (2.0 * g) - 1.0 - m.poisson).abs() < 1e-12);
        }
        // The climbing rope's modulus is its 8 % elongation under 80 kg.
        let r = Material::CLIMBING_ROPE;
        let area = std::f64::consts::PI * 0.005f64.powi(2);
        let strain = 80.0 * 9.81 / (r.youngs_modulus * area);
        assert!((strain - 0.08).abs() < 0.002, "{strain}");
        assert!((r.density * area - 0.065).abs() < 0.001);
    }

    #[test]
    fn bad_values_name_their_field() {
        let bad = |m: Material| match m.validate() {
            Err(TubeError::InvalidParameter { field, .. })
            | Err(TubeError::OutOfRange { field, .. })
            | Err(TubeError::NonFinite { field }) => field,
            other => panic!("{other:?}"),
        };
        assert_eq!(bad(Material::new(-1.0, 0.3, 1000.0)), "youngs_modulus");
        assert_eq!(bad(Material::new(1e6, 0.7, 1000.0)), "poisson");
        assert_eq!(bad(Material::new(1e6, f64::NAN, 1000.0)), "poisson");
        assert_eq!(bad(Material::new(1e6, 0.3, 0.0)), "density");
        assert_eq!(
            bad(Material::new(1e6, 0.3, 1.0).with_damping(-1.0, 0.0)),
            "mass_damping"
        );
    }
}
