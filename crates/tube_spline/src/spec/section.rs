//! Cross-section constants of a tube's annulus.

/// Cross-section constants of the annulus `a ≤ r ≤ b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Section {
    /// `A = π (b² - a²)` \[m²\].
    pub area: f64,
    /// `I = (π/4)(b⁴ - a⁴)` \[m⁴\], about a transverse axis.
    pub second_moment: f64,
    /// `J = 2 I` \[m⁴\], polar.
    pub polar_moment: f64,
    /// Shear correction factor `κ` (Cowper's for a hollow circle:
    /// `6 (1+ν)(1+m²)² / ((7+6ν)(1+m²)² + (20+12ν) m²)`, `m = a/b`).
    pub shear_factor: f64,
}

impl Section {
    /// The annulus with Poisson's ratio `ν`.
    pub fn annulus(inner_radius: f64, outer_radius: f64, poisson: f64) -> Self {
        let (a, b) = (inner_radius, outer_radius);
        let m2 = (a / b).powi(2);
        let q = (1.0 + m2).powi(2);
        let i = std::f64::consts::FRAC_PI_4 * (b.powi(4) - a.powi(4));
        Self {
            area: std::f64::consts::PI * (b * b - a * a),
            second_moment: i,
            polar_moment: 2.0 * i,
            shear_factor: 6.0 * (1.0 + poisson) * q
                / ((7.0 + 6.0 * poisson) * q + (20.0 + 12.0 * poisson) * m2),
        }
    }
}
