//! The planar elastica: large static deflection of a cantilever, the
//! independent truth for [`crate::RodTube`].
//!
//! A rod clamped at `s = 0` along +x bends in the x–z plane under a
//! uniform load `w` \[N/m\] along −z (per rest length: gravity `ρ A g`), a tip
//! force `F` \[N\] and a tip moment `M` [N·m] (positive turning +x toward +z).
//! With `θ(s)` the angle of the section from +x, the internal force is known
//! in closed form, `n(s) = F + (0, -w (L - s))`, and Reissner's equations are
//! `θ' = m / EI`, `m' = -(p' × n)`, `p' = (1 + N/EA) t + (V/κGA) ν` with
//! `t = (cos θ, sin θ)`, `ν = (-sin θ, cos θ)`, `N = n·t`, `V = n·ν`
//! (`EA`, `κGA` → ∞: the inextensible, shear-rigid elastica).
//!
//! Solved by shooting *from the tip* (`m(L) = M`, unknown `θ(L)`, target
//! `θ(0) = 0`): the bending boundary layer at the clamp grows in that
//! direction, so the integration is stable where shooting from the clamp
//! loses ~13 digits on the soft rod. Classic RK4 in `s`, secant iterations on
//! `θ(L)`, and continuation in the load from the straight rod (the rod has
//! other, looped equilibria; continuation stays on the one a loaded rod
//! reaches).

use crate::error::{Result, TubeError, check_positive};

/// A planar cantilever problem (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Elastica {
    /// Length `L` \[m\].
    pub length: f64,
    /// Bending stiffness `EI` [N·m²].
    pub ei: f64,
    /// Axial stiffness `EA` \[N\]; `None`: inextensible.
    pub ea: Option<f64>,
    /// Shear stiffness `κGA` \[N\]; `None`: shear-rigid.
    pub kga: Option<f64>,
    /// Load per rest length along −z \[N/m\].
    pub load: f64,
    /// Tip force `(F_x, F_z)` \[N\].
    pub tip_force: [f64; 2],
    /// Tip moment \[N·m\], positive turning +x toward +z.
    pub tip_moment: f64,
}

/// The solution at the tip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElasticaTip {
    /// Tip position `(x, z)` relative to the clamp \[m\].
    pub position: [f64; 2],
    /// Section angle at the tip \[rad\].
    pub angle: f64,
    /// Bending moment at the clamp [N·m].
    pub clamp_moment: f64,
}

impl Elastica {
    fn rhs(&self, lambda: f64, s: f64, y: [f64; 4]) -> [f64; 4] {
        let [th, m, _, _] = y;
        let nx = lambda * self.tip_force[0];
        let nz = lambda * (self.tip_force[1] - self.load * (self.length - s));
        let (si, c) = th.sin_cos();
        let (n_t, n_nu) = (nx * c + nz * si, -nx * si + nz * c);
        let e = self.ea.map_or(0.0, |ea| n_t / ea);
        let g = self.kga.map_or(0.0, |k| n_nu / k);
        let (px, pz) = ((1.0 + e) * c - g * si, (1.0 + e) * si + g * c);
        [m / self.ei, -(px * nz - pz * nx), px, pz]
    }

    /// Integrate from the tip (`θ(L) = theta_l`) to the clamp; returns `(θ, m, x, z)`
    /// at `s = 0`, positions relative to the tip.
    fn integrate_from_tip(&self, lambda: f64, theta_l: f64, steps: usize) -> [f64; 4] {
        let h = -self.length / steps as f64;
        let mut y = [theta_l, lambda * self.tip_moment, 0.0, 0.0];
        let mut s = self.length;
        let add = |y: [f64; 4], k: [f64; 4], f: f64| [0, 1, 2, 3].map(|i| y[i] + f * k[i]);
        for _ in 0..steps {
            let k1 = self.rhs(lambda, s, y);
            let k2 = self.rhs(lambda, s + 0.5 * h, add(y, k1, 0.5 * h));
            let k3 = self.rhs(lambda, s + 0.5 * h, add(y, k2, 0.5 * h));
            let k4 = self.rhs(lambda, s + h, add(y, k3, h));
            y = [0, 1, 2, 3].map(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
            s += h;
        }
        y
    }

    /// Solve with `steps` RK4 steps and `levels` load increments.
    pub fn solve(&self, steps: usize, levels: usize) -> Result<ElasticaTip> {
        check_positive("length", self.length)?;
        check_positive("ei", self.ei)?;
        for (f, v) in [("ea", self.ea), ("kga", self.kga)] {
            if let Some(v) = v {
                check_positive(f, v)?;
            }
        }
        if steps == 0 || levels == 0 {
            return Err(TubeError::InvalidParameter {
                field: "steps",
                value: 0.0,
                reason: "steps and levels must be >= 1",
            });
        }
        let mut theta = 0.0;
        for level in 1..=levels {
            let lambda = level as f64 / levels as f64;
            let f = |t: f64| self.integrate_from_tip(lambda, t, steps)[0];
            let (mut a, mut b) = (theta, theta - 1e-7);
            let (mut fa, mut fb) = (f(a), f(b));
            for _ in 0..100 {
                if fb == fa || fb.abs() < 1e-14 {
                    break;
                }
                let c = b - fb * (b - a) / (fb - fa);
                (a, fa) = (b, fb);
                b = c;
                fb = f(b);
            }
            if fb.is_nan() || fb.abs() >= 1e-9 {
                return Err(TubeError::NotConverged {
                    solve: "the elastica's shooting",
                    iterations: 100,
                    increment: fb.abs(),
                    tolerance: 1e-9,
                });
            }
            theta = b;
        }
        let y = self.integrate_from_tip(1.0, theta, steps);
        Ok(ElasticaTip {
            position: [-y[2], -y[3]],
            angle: theta,
            clamp_moment: y[1],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn soft(ea: Option<f64>, kga: Option<f64>) -> Elastica {
        let (r, e) = (0.01_f64, 1e6);
        let a = std::f64::consts::PI * r * r;
        Elastica {
            length: 1.0,
            ei: e * std::f64::consts::FRAC_PI_4 * r.powi(4),
            ea,
            kga,
            load: 1000.0 * a * 9.81,
            tip_force: [0.0, 0.0],
            tip_moment: 0.0,
        }
    }

    #[test]
    fn small_loads_give_the_linear_cantilever() {
        let mut p = soft(None, None);
        p.load = 1e-6;
        let tip = p.solve(2000, 1).unwrap();
        let linear = p.load * p.length.powi(4) / (8.0 * p.ei);
        assert!(
            (-tip.position[1] - linear).abs() < 1e-6 * linear,
            "{} vs {linear}",
            -tip.position[1]
        );
    }

    #[test]
    fn a_tip_moment_gives_the_circle() {
        let mut p = soft(None, None);
        p.load = 0.0;
        p.tip_moment = std::f64::consts::PI * p.ei / p.length; // a half circle
        let tip = p.solve(2000, 4).unwrap();
        let r = p.length / std::f64::consts::PI;
        assert!(
            tip.position[0].abs() < 1e-12 && (tip.position[1] - 2.0 * r).abs() < 1e-12,
            "{:?}",
            tip.position
        );
    }

    #[test]
    fn the_soft_cantilever_converges_in_the_step() {
        // RK4: halving the step changes the tip by (1/16) of the error.
        for (ea, kga) in [(None, None), (Some(314.159), Some(94.2))] {
            let p = soft(ea, kga);
            let a = p.solve(2000, 40).unwrap();
            let b = p.solve(4000, 40).unwrap();
            for i in 0..2 {
                assert!(
                    (a.position[i] - b.position[i]).abs() < 1e-10,
                    "{:?} vs {:?}",
                    a,
                    b
                );
            }
            // Hanging nearly straight down, tip slightly ahead of the clamp.
            assert!(
                b.position[1] < -0.95 && b.position[0] > 0.05 && b.position[0] < 0.1,
                "{b:?}"
            );
        }
    }
}
