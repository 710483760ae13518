//! The quintic Hermite basis of the paper (Eq. 31-32).
//!
//! On an element of length `h` with local coordinate `ξ = (s - s_e)/h ∈ [0, 1]`
//! a scalar field is `f = Σ_k H_k(ξ) q_k`, where the six DOFs are the *scaled*
//! nodal values `q = (f_e, h f'_e, h² f''_e, f_{e+1}, h f'_{e+1}, h² f''_{e+1})`.
//! Scaling the derivative DOFs by `h` and `h²` keeps every DOF in the units of
//! `f`, which removes most of the ill-conditioning that physical derivative
//! DOFs give the Newmark matrices (see the crate docs for measured numbers).
//! Derivatives in `s` are `d/ds = (1/h) d/dξ`.
//!
//! Each polynomial is evaluated in Horner form.

/// Values, first and second `ξ`-derivatives of the six basis functions at one `ξ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BasisValues {
    /// `H_k(ξ)`.
    pub value: [f64; 6],
    /// `dH_k/dξ`.
    pub d1: [f64; 6],
    /// `d²H_k/dξ²`.
    pub d2: [f64; 6],
}

/// `H_k(ξ)` for k = 0..6.
#[inline]
pub fn values(x: f64) -> [f64; 6] {
    let x2 = x * x;
    let x3 = x2 * x;
    [
        1.0 + x3 * (-10.0 + x * (15.0 - 6.0 * x)),
        x + x3 * (-6.0 + x * (8.0 - 3.0 * x)),
        0.5 * x2 + x3 * (-1.5 + x * (1.5 - 0.5 * x)),
        x3 * (10.0 + x * (-15.0 + 6.0 * x)),
        x3 * (-4.0 + x * (7.0 - 3.0 * x)),
        x3 * (0.5 + x * (-1.0 + 0.5 * x)),
    ]
}

/// `dH_k/dξ` for k = 0..6.
#[inline]
pub fn first_derivatives(x: f64) -> [f64; 6] {
    let x2 = x * x;
    [
        x2 * (-30.0 + x * (60.0 - 30.0 * x)),
        1.0 + x2 * (-18.0 + x * (32.0 - 15.0 * x)),
        x + x2 * (-4.5 + x * (6.0 - 2.5 * x)),
        x2 * (30.0 + x * (-60.0 + 30.0 * x)),
        x2 * (-12.0 + x * (28.0 - 15.0 * x)),
        x2 * (1.5 + x * (-4.0 + 2.5 * x)),
    ]
}

/// `d²H_k/dξ²` for k = 0..6.
#[inline]
pub fn second_derivatives(x: f64) -> [f64; 6] {
    [
        x * (-60.0 + x * (180.0 - 120.0 * x)),
        x * (-36.0 + x * (96.0 - 60.0 * x)),
        1.0 + x * (-9.0 + x * (18.0 - 10.0 * x)),
        x * (60.0 + x * (-180.0 + 120.0 * x)),
        x * (-24.0 + x * (84.0 - 60.0 * x)),
        x * (3.0 + x * (-12.0 + 10.0 * x)),
    ]
}

/// `d³H_k/dξ³` for k = 0..6 (quadratics).
#[inline]
pub fn third_derivatives(x: f64) -> [f64; 6] {
    [
        -60.0 + x * (360.0 - 360.0 * x),
        -36.0 + x * (192.0 - 180.0 * x),
        -9.0 + x * (36.0 - 30.0 * x),
        60.0 + x * (-360.0 + 360.0 * x),
        -24.0 + x * (168.0 - 180.0 * x),
        3.0 + x * (-24.0 + 30.0 * x),
    ]
}

/// All three at once.
#[inline]
pub fn evaluate(x: f64) -> BasisValues {
    BasisValues {
        value: values(x),
        d1: first_derivatives(x),
        d2: second_derivatives(x),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::testing::HERMITE_POWER_COEFFS as COEFFS;

    fn power(k: usize, d: usize, x: f64) -> f64 {
        let mut sum = 0.0;
        for (p, c) in COEFFS[k].iter().enumerate() {
            if p >= d {
                let fall: f64 = (0..d).map(|i| (p - i) as f64).product();
                sum += c * fall * x.powi((p - d) as i32);
            }
        }
        sum
    }

    #[test]
    fn horner_matches_power_basis() {
        for i in 0..=50 {
            let x = i as f64 / 50.0;
            let b = evaluate(x);
            let d3 = third_derivatives(x);
            for k in 0..6 {
                assert!((d3[k] - power(k, 3, x)).abs() < 1e-11);
                assert!((b.value[k] - power(k, 0, x)).abs() < 1e-14);
                assert!((b.d1[k] - power(k, 1, x)).abs() < 1e-13);
                assert!((b.d2[k] - power(k, 2, x)).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn interpolates_value_and_both_derivatives_at_both_ends() {
        // DOF k of the element is the (k % 3)-th derivative at end k / 3:
        // H_k^(d)(end) must be 1 for that pair and 0 otherwise.
        for (end, x) in [(0usize, 0.0), (1, 1.0)] {
            let b = evaluate(x);
            for k in 0..6 {
                for (d, row) in [b.value, b.d1, b.d2].iter().enumerate() {
                    let expected = if k / 3 == end && k % 3 == d { 1.0 } else { 0.0 };
                    assert_eq!(row[k], expected, "H{k}^({d})({x})");
                }
            }
        }
    }

    #[test]
    fn reproduces_quintic_polynomials_exactly() {
        // Hermite interpolation of degree 5 is exact for any quintic: take
        // f(s) = Σ c_p s^p on an element [s0, s0 + h] and compare.
        let c = [0.3, -1.2, 0.7, 2.1, -0.4, 0.25];
        let f = |s: f64, d: usize| -> f64 {
            (d..6)
                .map(|p| {
                    let fall: f64 = (0..d).map(|i| (p - i) as f64).product();
                    c[p] * fall * s.powi((p - d) as i32)
                })
                .sum()
        };
        let (s0, h) = (0.4, 0.7);
        let q = [
            f(s0, 0),
            h * f(s0, 1),
            h * h * f(s0, 2),
            f(s0 + h, 0),
            h * f(s0 + h, 1),
            h * h * f(s0 + h, 2),
        ];
        for i in 0..=20 {
            let x = i as f64 / 20.0;
            let b = evaluate(x);
            let v: f64 = (0..6).map(|k| b.value[k] * q[k]).sum();
            let d1: f64 = (0..6).map(|k| b.d1[k] * q[k]).sum::<f64>() / h;
            let d2: f64 = (0..6).map(|k| b.d2[k] * q[k]).sum::<f64>() / (h * h);
            let s = s0 + x * h;
            assert!((v - f(s, 0)).abs() < 1e-13);
            assert!((d1 - f(s, 1)).abs() < 1e-12);
            assert!((d2 - f(s, 2)).abs() < 1e-11);
        }
    }

    #[test]
    fn fields_are_c2_across_a_node() {
        // Two elements of different DOFs sharing the middle node's DOFs: the
        // value and both derivatives must agree from both sides.
        let h = 0.5;
        let left = [0.2, -0.1, 0.05, 1.3, 0.4, -0.2];
        let right = [1.3, 0.4, -0.2, -0.7, 0.3, 0.1];
        let at = |q: &[f64; 6], x: f64| {
            let b = evaluate(x);
            let dot = |r: &[f64; 6]| (0..6).map(|k| r[k] * q[k]).sum::<f64>();
            (dot(&b.value), dot(&b.d1) / h, dot(&b.d2) / (h * h))
        };
        let (v0, d10, d20) = at(&left, 1.0);
        let (v1, d11, d21) = at(&right, 0.0);
        assert!((v0 - v1).abs() < 1e-15);
        assert!((d10 - d11).abs() < 1e-14);
        assert!((d20 - d21).abs() < 1e-13);
    }
}
