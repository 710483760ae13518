//! Exact solutions of the continuum problem, the independent truth of the
//! tests and the report.
//!
//! With `Fixed` at `s = 0` and a free end at `s = L`, each scalar component
//! solves `ü + γ u̇ = c² u''`, `u(0) = 0`, `u'(L) = 0` (`γ = m̂/μ̂`). Mode `n`
//! has `κ_n = (2n - 1) π / (2L)` and `ω_n = c κ_n`; from `A sin(κ_n s)` at
//! rest it evolves as `A T_n(t) sin(κ_n s)` with the damped time factor
//! `T_n` below (under-, critically or over-damped).

use crate::Newmark;
use crate::params::TubeParams;

/// Wave speed `c = √(k̂ / (μ̂ π (b² - a²)))` \[m/s\] of the position field.
pub fn position_wave_speed(p: &TubeParams) -> f64 {
    (p.stiffness / (p.density * p.area())).sqrt()
}

/// Wave speed of a rotation component \[m/s\]: `√(ℓ̂ / (μ̂ (π/4)(b⁴-a⁴) w))`,
/// `w = 2` for the axial component, 1 otherwise.
pub fn rotation_wave_speed(p: &TubeParams, axial: bool) -> f64 {
    let w = if axial { 2.0 } else { 1.0 };
    (p.twist_stiffness / (p.density * p.second_moment() * w)).sqrt()
}

/// `γ = m̂ / μ̂` \[1/s\].
pub fn damping_rate(p: &TubeParams) -> f64 {
    p.damping / p.density
}

/// `κ_n = (2n - 1) π / (2L)` [1/m], `n ≥ 1`.
pub fn wavenumber(n: usize, length: f64) -> f64 {
    (2 * n - 1) as f64 * std::f64::consts::PI / (2.0 * length)
}

/// `(T(t), T'(t))` of a damped oscillator `T'' + γ T' + ω² T = 0`, `T(0) = 1`, `T'(0) = 0`.
pub fn damped_time_factor(omega: f64, gamma: f64, t: f64) -> (f64, f64) {
    let g2 = 0.5 * gamma;
    let disc = omega * omega - g2 * g2;
    let env = (-g2 * t).exp();
    if disc > 0.0 {
        let wd = disc.sqrt();
        let (s, c) = (wd * t).sin_cos();
        let value = env * (c + g2 / wd * s);
        // T' = -ω²/ω_d e^{-γt/2} sin(ω_d t)
        let rate = -env * omega * omega / wd * s;
        (value, rate)
    } else if disc < 0.0 {
        let wo = (-disc).sqrt();
        let (s, c) = ((wo * t).sinh(), (wo * t).cosh());
        (env * (c + g2 / wo * s), -env * omega * omega / wo * s)
    } else {
        (env * (1.0 + g2 * t), -env * g2 * g2 * t)
    }
}

/// One exact mode of the fixed-free string.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StringMode {
    /// Mode number `n ≥ 1`.
    pub n: usize,
    /// Length `L` \[m\].
    pub length: f64,
    /// Wave speed `c` \[m/s\].
    pub wave_speed: f64,
    /// `γ = m̂/μ̂` \[1/s\].
    pub gamma: f64,
    /// Initial amplitude (units of the field).
    pub amplitude: f64,
}

impl StringMode {
    /// `κ_n` [1/m].
    pub fn wavenumber(&self) -> f64 {
        wavenumber(self.n, self.length)
    }

    /// `ω_n = c κ_n` \[rad/s\].
    pub fn omega(&self) -> f64 {
        self.wave_speed * self.wavenumber()
    }

    /// `(u, ∂u/∂s, ∂²u/∂s²)` of the initial shape.
    pub fn shape(&self, s: f64) -> (f64, f64, f64) {
        let k = self.wavenumber();
        let (sn, cs) = (k * s).sin_cos();
        (
            self.amplitude * sn,
            self.amplitude * k * cs,
            -self.amplitude * k * k * sn,
        )
    }

    /// `u(s, t)`.
    pub fn displacement(&self, s: f64, t: f64) -> f64 {
        damped_time_factor(self.omega(), self.gamma, t).0 * self.shape(s).0
    }

    /// `∂u/∂t (s, t)`.
    pub fn velocity(&self, s: f64, t: f64) -> f64 {
        damped_time_factor(self.omega(), self.gamma, t).1 * self.shape(s).0
    }
}

/// The time factor the Newmark scheme itself produces for one mode
/// (`T'' + γ T' + ω² T = 0` stepped exactly by Newmark from `T = 1`, at
/// rest, consistent acceleration): comparing a discrete solution with
/// `T_newmark(t) sin(κ s)` isolates the *spatial* error.
pub fn newmark_time_factor(omega: f64, gamma: f64, newmark: &Newmark, steps: usize) -> f64 {
    let (dt, b1, b2) = (newmark.dt, newmark.beta1, newmark.beta2);
    let w2 = omega * omega;
    let (mut x, mut v) = (1.0f64, 0.0f64);
    let mut a = -w2 * x - gamma * v;
    let f = 1.0 + b1 * dt * gamma + 0.5 * b2 * dt * dt * w2;
    for _ in 0..steps {
        let vs = v + dt * (1.0 - b1) * a;
        let xs = x + dt * v + 0.5 * dt * dt * (1.0 - b2) * a;
        a = (-gamma * vs - w2 * xs) / f;
        v = vs + b1 * dt * a;
        x = xs + 0.5 * b2 * dt * dt * a;
    }
    x
}

/// The pinned release scenario as a modal series: the initial shape
/// `u0(s) = f s / k` (static under a tip load `f` with stiffness `k`)
/// is `Σ c_n sin(κ_n s)` with `c_n = 2 f (-1)^{n+1} / (k L κ_n²)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReleaseSeries {
    /// Length `L` \[m\].
    pub length: f64,
    /// Wave speed `c` \[m/s\].
    pub wave_speed: f64,
    /// `γ = m̂/μ̂` \[1/s\] (the damping term `γ T'`).
    pub gamma: f64,
    /// Tip load over stiffness, `f / k` (slope of the initial shape).
    pub slope: f64,
    /// Number of modes summed.
    pub modes: usize,
}

impl ReleaseSeries {
    /// `u(s, t)`, truncated to `modes` terms (tail below `~ 0.8 slope L / modes`).
    pub fn displacement(&self, s: f64, t: f64) -> f64 {
        let mut u = 0.0;
        for n in 1..=self.modes {
            let k = wavenumber(n, self.length);
            let sign = if n % 2 == 1 { 1.0 } else { -1.0 };
            let c = 2.0 * self.slope * sign / (self.length * k * k);
            u += c * damped_time_factor(self.wave_speed * k, self.gamma, t).0 * (k * s).sin();
        }
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_factor_solves_its_ode() {
        // Check T'' + γT' + ω²T = 0 by central differences, in all three regimes.
        for (w, g) in [(2.0, 0.5), (1.0, 2.0), (1.0, 3.0)] {
            let h = 1e-4;
            for t in [0.3, 1.1, 2.7] {
                let (tm, _) = damped_time_factor(w, g, t - h);
                let (t0, d0) = damped_time_factor(w, g, t);
                let (tp, _) = damped_time_factor(w, g, t + h);
                let dd = (tp - 2.0 * t0 + tm) / (h * h);
                let d = (tp - tm) / (2.0 * h);
                assert!((dd + g * d + w * w * t0).abs() < 1e-5, "w={w} g={g} t={t}");
                assert!((d - d0).abs() < 1e-7);
            }
            assert_eq!(damped_time_factor(w, g, 0.0), (1.0, 0.0));
        }
    }

    #[test]
    fn release_series_starts_from_the_linear_shape() {
        let r = ReleaseSeries {
            length: 12.0,
            wave_speed: 2.0,
            gamma: 0.5,
            slope: 0.1,
            modes: 20000,
        };
        for s in [1.0, 4.0, 9.0] {
            assert!((r.displacement(s, 0.0) - 0.1 * s).abs() < 1e-4);
        }
    }
}

pub mod elastica;
pub mod heavy_elastica;
