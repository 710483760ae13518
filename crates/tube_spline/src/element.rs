//! Reference element integrals of the quintic Hermite basis.
//!
//! With scaled DOFs (see [`crate::basis`]) an element of length `h` has
//! `M_e = h M̂`, `S_e = S_φ,e = Ŝ / h` and a uniform load vector `h ℓ̂`, where
//! `M̂ = ∫₀¹ H Hᵀ dξ`, `Ŝ = ∫₀¹ H' H'ᵀ dξ` and `ℓ̂ = ∫₀¹ H dξ` do not depend on
//! the element. They are computed once by Gauss-Legendre quadrature with
//! enough points to be exact (6 for degree 10, 5 for degree 8, 3 for degree 5).

use crate::basis;
use crate::quadrature::gauss_legendre;

/// The reference integrals of one element, in the scaled-DOF basis.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceElement {
    /// `M̂_ab = ∫₀¹ H_a H_b dξ` (dimensionless).
    pub mass: [[f64; 6]; 6],
    /// `Ŝ_ab = ∫₀¹ H_a' H_b' dξ` (dimensionless).
    pub stiffness: [[f64; 6]; 6],
    /// `ℓ̂_a = ∫₀¹ H_a dξ` (dimensionless).
    pub load: [f64; 6],
    /// `Ĉ_ab = ∫₀¹ H_a' H_b dξ` (dimensionless): couples a field's slope to
    /// another field's value (the shear strain `u' - φ` of a beam).
    pub coupling: [[f64; 6]; 6],
    /// `B̂_ab = ∫₀¹ H_a'' H_b'' dξ` (dimensionless): Euler-Bernoulli bending.
    pub bending: [[f64; 6]; 6],
}

impl ReferenceElement {
    /// `∫ φ_r ds` per scalar row `r = 3j + k` of a uniform tube of `elements`
    /// elements of length `h` \[m\]: the load vector of a unit density.
    pub fn assembled_load(&self, elements: usize, h: f64) -> Vec<f64> {
        let mut out = vec![0.0; 3 * (elements + 1)];
        for e in 0..elements {
            for (a, w) in self.load.iter().enumerate() {
                out[3 * e + a] += h * w;
            }
        }
        out
    }

    /// Integrate by Gauss-Legendre, exact for these polynomial degrees.
    pub fn new() -> Self {
        let mut mass = [[0.0; 6]; 6];
        let mut stiffness = [[0.0; 6]; 6];
        let mut load = [0.0; 6];
        for (x, w) in gauss_legendre(6) {
            let h = basis::values(x);
            for a in 0..6 {
                for b in 0..6 {
                    mass[a][b] += w * h[a] * h[b];
                }
            }
        }
        for (x, w) in gauss_legendre(5) {
            let d = basis::first_derivatives(x);
            for a in 0..6 {
                for b in 0..6 {
                    stiffness[a][b] += w * d[a] * d[b];
                }
            }
        }
        for (x, w) in gauss_legendre(3) {
            let h = basis::values(x);
            for a in 0..6 {
                load[a] += w * h[a];
            }
        }
        // Degree 4 + 5 = 9: five points are exact.
        let mut coupling = [[0.0; 6]; 6];
        for (x, w) in gauss_legendre(5) {
            let (h, d) = (basis::values(x), basis::first_derivatives(x));
            for a in 0..6 {
                for b in 0..6 {
                    coupling[a][b] += w * d[a] * h[b];
                }
            }
        }
        // Degree 3 + 3 = 6: four points are exact.
        let mut bending = [[0.0; 6]; 6];
        for (x, w) in gauss_legendre(4) {
            let d = basis::second_derivatives(x);
            for a in 0..6 {
                for b in 0..6 {
                    bending[a][b] += w * d[a] * d[b];
                }
            }
        }
        Self {
            mass,
            stiffness,
            load,
            coupling,
            bending,
        }
    }
}

impl Default for ReferenceElement {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::testing::HERMITE_POWER_COEFFS as COEFFS;

    fn deriv(c: &[f64; 6]) -> [f64; 6] {
        let mut d = [0.0; 6];
        for p in 1..6 {
            d[p - 1] = c[p] * p as f64;
        }
        d
    }

    /// `∫₀¹ f g` of two power-basis polynomials, term by term (exact in rationals, here f64).
    fn integral(f: &[f64; 6], g: &[f64; 6]) -> f64 {
        let mut sum = 0.0;
        for (i, fi) in f.iter().enumerate() {
            for (j, gj) in g.iter().enumerate() {
                sum += fi * gj / (i + j + 1) as f64;
            }
        }
        sum
    }

    #[test]
    fn quadrature_matches_exact_polynomial_integrals() {
        let e = ReferenceElement::new();
        let one = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        for a in 0..6 {
            assert!((e.load[a] - integral(&COEFFS[a], &one)).abs() < 1e-15);
            for b in 0..6 {
                let m = integral(&COEFFS[a], &COEFFS[b]);
                let s = integral(&deriv(&COEFFS[a]), &deriv(&COEFFS[b]));
                assert!(
                    (e.mass[a][b] - m).abs() < 1e-14,
                    "M[{a}][{b}]: {} vs {m}",
                    e.mass[a][b]
                );
                assert!((e.stiffness[a][b] - s).abs() < 1e-13, "S[{a}][{b}]");
                let c = integral(&deriv(&COEFFS[a]), &COEFFS[b]);
                assert!((e.coupling[a][b] - c).abs() < 1e-13, "C[{a}][{b}]");
                let bb = integral(&deriv(&deriv(&COEFFS[a])), &deriv(&deriv(&COEFFS[b])));
                assert!((e.bending[a][b] - bb).abs() < 1e-11, "B[{a}][{b}]");
            }
        }
        // Known closed forms: ∫H0 = 1/2, ∫H1 = 1/10, ∫H2 = 1/120; M̂_00 = 181/462.
        assert!((e.load[0] - 0.5).abs() < 1e-15);
        assert!((e.load[1] - 0.1).abs() < 1e-15);
        assert!((e.load[2] - 1.0 / 120.0).abs() < 1e-15);
        assert!((e.mass[0][0] - 181.0 / 462.0).abs() < 1e-15);
    }

    #[test]
    fn stiffness_annihilates_constants_and_mass_sums_to_length() {
        // A constant field (q = 1 at both values, 0 derivatives) has no strain,
        // and its "mass" ∫ 1·1 dξ is 1.
        let e = ReferenceElement::new();
        let q = [1.0, 0.0, 0.0, 1.0, 0.0, 0.0];
        let mut total = 0.0;
        for a in 0..6 {
            let ks: f64 = (0..6).map(|b| e.stiffness[a][b] * q[b]).sum();
            assert!(ks.abs() < 1e-13);
            total += q[a] * (0..6).map(|b| e.mass[a][b] * q[b]).sum::<f64>();
        }
        assert!((total - 1.0).abs() < 1e-14);
    }
}
