//! Gauss-Legendre quadrature on `[0, 1]`.
//!
//! An `n`-point rule integrates polynomials up to degree `2n - 1` exactly. The
//! element matrices need degree 10 (mass, 6 points) and 8 (stiffness, 5 points).

/// Points and weights of the `n`-point Gauss-Legendre rule on `[0, 1]`.
///
/// Computed by Newton's method on the Legendre polynomial `P_n` (to round-off),
/// so any order is available for the curved rest shapes of later models.
pub fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        // Chebyshev-like initial guess for the i-th root on [-1, 1].
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (p, d) = legendre(n, x);
            dp = d;
            let dx = p / d;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let (_, d) = legendre(n, x);
        if d != 0.0 {
            dp = d;
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out.push((0.5 * (1.0 - x), 0.5 * w));
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// `(P_n(x), P_n'(x))` by the three-term recurrence.
fn legendre(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    if n == 0 {
        return (1.0, 0.0);
    }
    for k in 2..=n {
        let k = k as f64;
        let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
    }
    let d = n as f64 * (x * p1 - p0) / (x * x - 1.0);
    (p1, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn n_point_rule_is_exact_to_degree_2n_minus_1() {
        for n in 1..=8 {
            let rule = gauss_legendre(n);
            assert_eq!(rule.len(), n);
            for deg in 0..2 * n {
                let q: f64 = rule.iter().map(|(x, w)| w * x.powi(deg as i32)).sum();
                let exact = 1.0 / (deg as f64 + 1.0);
                assert!((q - exact).abs() < 1e-14, "n={n} deg={deg}: {q} vs {exact}");
            }
            // and not beyond: degree 2n is integrated with an error.
            let q: f64 = rule.iter().map(|(x, w)| w * x.powi(2 * n as i32)).sum();
            assert!((q - 1.0 / (2.0 * n as f64 + 1.0)).abs() > 1e-12);
        }
    }
}
