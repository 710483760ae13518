//! The heavy elastica pinned at both ends: a rope or cable of length `L`
//! hanging between two supports at the same height a span `D < L` apart,
//! under its weight `w` \[N/m\] per rest length, with bending stiffness `EI`
//! (and, optionally, axial stiffness `EA`). The independent truth for the
//! rope between posts; `EI → 0`, `EA → ∞` is the catenary
//! ([`catenary`]).
//!
//! Planar, in the x–z plane, gravity along −z. With `σ = s - L/2` the arc
//! length from the lowest point (the solution is symmetric) and `θ` the
//! section's angle from +x, the internal force is known up to the constant
//! horizontal tension `H`: `n(σ) = (H, w σ)`; Reissner's equations are
//! `θ' = m/EI`, `m' = -(p' × n)`, `p' = (1 + N/EA) t`, `N = n · t`,
//! `t = (cos θ, sin θ)` (shear-rigid). Boundary values: `θ = 0`, `x = z = 0`
//! at `σ = 0`; at the pinned end `σ = L/2`, `m = 0` and `x = D/2`; the
//! unknowns `H` and `m(0)`. The sag is `z(L/2)`; each support takes
//! `(∓H, w L/2)`.
//!
//! Solved by multiple shooting: near each end a bending boundary layer of
//! width `√(EI/H)` makes single shooting lose about `L/(2√(EI/H))/ln 10`
//! digits (ten for a soft rope), so the half span is cut into segments a few
//! layer widths long, each integrated by classic RK4 from its own unknown
//! start, and Newton's method (a finite-difference Jacobian, one segment's
//! columns at a time) closes the gaps between them, starting from the catenary.

use crate::error::{Result, TubeError, check_positive};
use nalgebra::{DMatrix, DVector};

/// The problem (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeavyElastica {
    /// Length `L` \[m\].
    pub length: f64,
    /// Distance between the supports `D` \[m\], `0 < D < L`.
    pub span: f64,
    /// Bending stiffness `EI` \[N·m²\].
    pub ei: f64,
    /// Axial stiffness `EA` \[N\]; `None`: inextensible.
    pub ea: Option<f64>,
    /// Weight per rest length `w` \[N/m\].
    pub load: f64,
}

/// The solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hanging {
    /// Depth of the lowest point below the supports \[m\].
    pub sag: f64,
    /// Horizontal tension `H` \[N\] (each support's horizontal reaction).
    pub horizontal_force: f64,
    /// Each support's vertical reaction `w L/2` \[N\].
    pub vertical_force: f64,
    /// Angle of the section at the supports \[rad\].
    pub end_angle: f64,
    /// Bending moment at the lowest point \[N·m\].
    pub mid_moment: f64,
}

/// The inextensible catenary of length `length` \[m\] over `span` \[m\]:
/// `(sag [m], a [m])`, `a = H/w` from `2 a sinh(D/2a) = L` (bisection).
pub fn catenary(length: f64, span: f64) -> Result<(f64, f64)> {
    check_positive("length", length)?;
    check_positive("span", span)?;
    if span >= length {
        return Err(TubeError::InvalidParameter {
            field: "span",
            value: span,
            reason: "must be shorter than the length (a hanging rope)",
        });
    }
    let f = |a: f64| 2.0 * a * (span / (2.0 * a)).sinh() - length;
    // f decreases from +∞ (a → 0) to D - L < 0 (a → ∞).
    let (mut lo, mut hi) = (span * 1e-3, span);
    while f(hi) > 0.0 {
        hi *= 2.0;
    }
    while f(lo) < 0.0 {
        lo *= 0.5;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let a = 0.5 * (lo + hi);
    Ok((a * ((span / (2.0 * a)).cosh() - 1.0), a))
}

type State = [f64; 4];

impl HeavyElastica {
    fn rhs(&self, h: f64, sigma: f64, y: State) -> State {
        let [th, m, _, _] = y;
        let (nx, nz) = (h, self.load * sigma);
        let (si, c) = th.sin_cos();
        let e = self.ea.map_or(0.0, |ea| (nx * c + nz * si) / ea);
        let (px, pz) = ((1.0 + e) * c, (1.0 + e) * si);
        [m / self.ei, -(px * nz - pz * nx), px, pz]
    }

    /// RK4 from `y` at `σ0` to `σ1` in `steps` steps.
    fn integrate(&self, h: f64, s0: f64, s1: f64, mut y: State, steps: usize) -> State {
        let dh = (s1 - s0) / steps as f64;
        let add = |y: State, k: State, f: f64| [0, 1, 2, 3].map(|i| y[i] + f * k[i]);
        let mut s = s0;
        for _ in 0..steps {
            let k1 = self.rhs(h, s, y);
            let k2 = self.rhs(h, s + 0.5 * dh, add(y, k1, 0.5 * dh));
            let k3 = self.rhs(h, s + 0.5 * dh, add(y, k2, 0.5 * dh));
            let k4 = self.rhs(h, s + dh, add(y, k3, dh));
            y = [0, 1, 2, 3].map(|i| y[i] + dh / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
            s += dh;
        }
        y
    }

    /// Solve with the half span cut into `segments` segments of `steps` RK4
    /// steps each (each segment at most a few `√(EI/H)` long).
    pub fn solve(&self, segments: usize, steps: usize) -> Result<Hanging> {
        check_positive("ei", self.ei)?;
        check_positive("load", self.load)?;
        if let Some(ea) = self.ea {
            check_positive("ea", ea)?;
        }
        if segments == 0 || steps == 0 {
            return Err(TubeError::InvalidParameter {
                field: "steps",
                value: 0.0,
                reason: "segments and steps must be >= 1",
            });
        }
        let (_, a) = catenary(self.length, self.span)?;
        let half = 0.5 * self.length;
        let cut: Vec<f64> = (0..=segments)
            .map(|i| half * i as f64 / segments as f64)
            .collect();
        // Unknowns: H, m(0), then (θ, m, x, z) at each inner cut.
        let nu = 2 + 4 * (segments - 1);
        let mut u = DVector::zeros(nu);
        let m_scale = self.ei / a;
        let typical = |i: usize| match i {
            0 => self.load * a,
            1 => m_scale,
            _ => [1.0, m_scale, a, a][(i - 2) % 4],
        };
        u[0] = self.load * a;
        u[1] = self.ei / a;
        for (i, &s) in cut.iter().enumerate().take(segments).skip(1) {
            let q = s / a;
            let base = 2 + 4 * (i - 1);
            u[base] = q.atan();
            u[base + 1] = self.ei / (a * (1.0 + q * q));
            u[base + 2] = a * q.asinh();
            u[base + 3] = a * ((1.0 + q * q).sqrt() - 1.0);
        }
        let start = |u: &DVector<f64>, i: usize| -> State {
            if i == 0 {
                [0.0, u[1], 0.0, 0.0]
            } else {
                let b = 2 + 4 * (i - 1);
                [u[b], u[b + 1], u[b + 2], u[b + 3]]
            }
        };
        let end_of = |u: &DVector<f64>, i: usize| {
            self.integrate(u[0], cut[i], cut[i + 1], start(u, i), steps)
        };
        // Residual rows of segment `i`'s end: the gap to the next start, or the end conditions.
        let rows_of = |u: &DVector<f64>, i: usize, y: State, r: &mut DVector<f64>| {
            if i + 1 < segments {
                let next = start(u, i + 1);
                for c in 0..4 {
                    r[4 * i + c] = y[c] - next[c];
                }
            } else {
                r[4 * i] = y[1];
                r[4 * i + 1] = y[2] - 0.5 * self.span;
            }
        };
        let residual = |u: &DVector<f64>| {
            let mut r = DVector::zeros(nu);
            for i in 0..segments {
                rows_of(u, i, end_of(u, i), &mut r);
            }
            r
        };
        let mut last = f64::INFINITY;
        for _ in 0..50 {
            let r = residual(&u);
            let mut jac = DMatrix::zeros(nu, nu);
            for j in 0..nu {
                let dj = 1e-7 * (u[j].abs() + typical(j));
                let mut up = u.clone();
                up[j] += dj;
                // Only H moves every segment; a start moves its own segment and the gap before it.
                let touched: Vec<usize> = match j {
                    0 => (0..segments).collect(),
                    1 => vec![0],
                    _ => vec![(j - 2) / 4 + 1],
                };
                let mut rp = r.clone();
                for &i in &touched {
                    rows_of(&up, i, end_of(&up, i), &mut rp);
                }
                if j >= 2 {
                    let i = (j - 2) / 4 + 1;
                    rows_of(&up, i - 1, end_of(&up, i - 1), &mut rp);
                }
                for row in 0..nu {
                    jac[(row, j)] = (rp[row] - r[row]) / dj;
                }
            }
            let du = jac.lu().solve(&(-r)).ok_or(TubeError::NotConverged {
                solve: "the heavy elastica's shooting (singular Jacobian)",
                iterations: 0,
                increment: f64::NAN,
                tolerance: 1e-12,
            })?;
            u += &du;
            last = (0..nu)
                .map(|j| du[j].abs() / typical(j))
                .fold(0.0, f64::max);
            if !last.is_finite() {
                break;
            }
            if last < 1e-12 {
                let y = end_of(&u, segments - 1);
                return Ok(Hanging {
                    sag: y[3],
                    horizontal_force: u[0],
                    vertical_force: 0.5 * self.load * self.length,
                    end_angle: y[0],
                    mid_moment: u[1],
                });
            }
        }
        Err(TubeError::NotConverged {
            solve: "the heavy elastica's shooting",
            iterations: 50,
            increment: last,
            tolerance: 1e-12,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_catenary_of_three_metres_over_two_sags_1_0053_m() {
        let (sag, a) = catenary(3.0, 2.0).unwrap();
        // Closed form at the computed a: the length and the sag.
        assert!((2.0 * a * (1.0 / a).sinh() - 3.0).abs() < 1e-12);
        assert!((sag - 1.005_266_5).abs() < 1e-6, "{sag}");
    }

    #[test]
    fn a_vanishing_bending_stiffness_gives_the_catenary() {
        // Pinned ends hold no moment: the catenary's end curvature κ is
        // relaxed over the boundary layer's width ℓ = √(EI/H), turning the
        // section by O(κ ℓ) and moving the axis by O(κ ℓ²) = O(EI): the gap
        // to the catenary is first order in EI (a tenth of EI, a tenth of the gap).
        let (cat, a) = catenary(3.0, 2.0).unwrap();
        let w = 3.0;
        let gap = |ei: f64, segments: usize| {
            let p = HeavyElastica {
                length: 3.0,
                span: 2.0,
                ei,
                ea: None,
                load: w,
            };
            let s = p.solve(segments, 40).unwrap();
            assert!((s.horizontal_force / (w * a) - 1.0).abs() < 0.1, "{s:?}");
            s.sag - cat
        };
        let (g1, g2) = (gap(1e-3, 64), gap(1e-4, 160));
        assert!(g1.abs() < 0.02 && g2.abs() < g1.abs(), "{g1} {g2}");
        let ratio = g1 / g2;
        assert!((ratio - 10.0).abs() < 0.5, "{ratio} ({g1} {g2})");
    }

    #[test]
    fn converges_in_the_step_and_stretch_adds_sag() {
        let p = HeavyElastica {
            length: 3.0,
            span: 2.0,
            ei: 7.85e-3,
            ea: None,
            load: 3.08,
        };
        let a = p.solve(48, 40).unwrap();
        let b = p.solve(96, 40).unwrap();
        assert!((a.sag - b.sag).abs() < 1e-10, "{a:?} {b:?}");
        let soft = HeavyElastica {
            ea: Some(314.0),
            ..p
        }
        .solve(48, 40)
        .unwrap();
        // An extensible rope is longer under its tension: it sags more.
        assert!(soft.sag > a.sag + 1e-3, "{soft:?} {a:?}");
        assert!(a.mid_moment > 0.0 && a.end_angle > 0.5, "{a:?}");
    }
}
