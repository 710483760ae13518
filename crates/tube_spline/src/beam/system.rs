//! A generic banded Newmark system with `W` interleaved right-hand sides:
//! `M A + C V + K X = S`, `C = α M + β K` (Rayleigh), held rows replaced by
//! identity in the factorisation. The beam's blocks are all of this kind.
//!
//! The trapezoidal rule runs in increment form (as the paper model's
//! kernel, see `crate::paper`): `F ΔX = dt²/2 S̄ + dt M V - dt²/2 K X`,
//! `F = M + dt/2 C + dt²/4 K`; other β in acceleration form.

use crate::Newmark;
use crate::banded::{BandedLdlt, FullBand, SweepRows, SymBand};
use crate::error::Result;

#[derive(Clone, Debug)]
pub(crate) struct LaneSystem<const W: usize> {
    pub mass: SymBand,
    pub stiffness: SymBand,
    /// Rayleigh damping `C = alpha M_tube + beta K`, `M_tube` the mass
    /// without the lumped bodies' (a carried body is not damped by the
    /// tube's material).
    pub alpha: f64,
    /// The lumped bodies' entries of `mass`, `(row, col, m)`, `row ≥ col`.
    bodies: Vec<(usize, usize, f64)>,
    pub beta: f64,
    /// `F` unmodified (couplings of held rows) and factored with held rows as identity.
    pub tangent: SymBand,
    pub factor: BandedLdlt,
    /// The factor re-laid for streaming sweeps, and `dt M`, `-dt²/2 K` by
    /// full rows: the trapezoidal step's products and solve (see `crate::banded`).
    pub sweeps: SweepRows,
    mass_dt: FullBand,
    stiffness_dt: FullBand,
    pub held: Vec<(usize, [f64; W])>,
    pub x: Vec<[f64; W]>,
    pub v: Vec<[f64; W]>,
    pub a: Vec<[f64; W]>,
    pub load: Vec<[f64; W]>,
    pub load_prev: Vec<[f64; W]>,
    pub load_changed: bool,
    newmark: Newmark,
    tmp: Vec<[f64; W]>,
    rhs: Vec<[f64; W]>,
    held_u: Vec<[f64; W]>,
    /// `x`, `v`, `a` before a step in acceleration form (whose predictor
    /// writes the state before the solve), to put back if it fails; empty
    /// for the trapezoidal rule, which writes the state only at the end.
    saved: Vec<[[f64; W]; 3]>,
    pending: Pending,
}

/// Where a two-phase step stands (see [`LaneSystem::prepare_step`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Pending {
    None,
    /// At rest and unloaded: the step's solution is zero.
    Skip,
    /// Solved, the increments in `rhs`, the new state finite.
    Solved,
}

impl<const W: usize> LaneSystem<W> {
    pub fn new(
        mass: SymBand,
        stiffness: SymBand,
        alpha: f64,
        beta: f64,
        held: &[usize],
        newmark: Newmark,
        name: &'static str,
    ) -> Result<Self> {
        let n = mass.order();
        let mut s = Self {
            tangent: SymBand::zeros(n, mass.half_bandwidth()),
            factor: BandedLdlt::factor(&SymBand::zeros(0, 1), name)?,
            sweeps: SweepRows::default(),
            mass_dt: FullBand::default(),
            stiffness_dt: FullBand::default(),
            mass,
            stiffness,
            alpha,
            beta,
            bodies: Vec::new(),
            held: held.iter().map(|&r| (r, [0.0; W])).collect(),
            x: vec![[0.0; W]; n],
            v: vec![[0.0; W]; n],
            a: vec![[0.0; W]; n],
            load: vec![[0.0; W]; n],
            load_prev: vec![[0.0; W]; n],
            load_changed: false,
            newmark,
            tmp: vec![[0.0; W]; n],
            rhs: vec![[0.0; W]; n],
            held_u: vec![[0.0; W]; n],
            saved: Vec::new(),
            pending: Pending::None,
        };
        s.refactor(newmark, name)?;
        Ok(s)
    }

    /// Lump a body's `m` into `mass` at `(i, j)` (`i ≥ j`): inertia, not
    /// damped (see `alpha`). The caller refactors.
    pub fn add_body(&mut self, i: usize, j: usize, m: f64) {
        self.mass.add(i, j, m);
        match self.bodies.iter_mut().find(|b| (b.0, b.1) == (i, j)) {
            Some(b) => b.2 += m,
            None => self.bodies.push((i, j, m)),
        }
    }

    /// `out += c B v` over the lumped bodies' entries `B` (symmetric;
    /// allocation-free, nothing without bodies).
    fn add_bodies_times(&self, c: f64, v: &[[f64; W]], out: &mut [[f64; W]]) {
        for &(i, j, m) in &self.bodies {
            for l in 0..W {
                out[i][l] += c * m * v[j][l];
                if i != j {
                    out[j][l] += c * m * v[i][l];
                }
            }
        }
    }

    /// `x += dx`, `v += dv` on the free rows (a contact correction).
    pub fn add_free(&mut self, dx: &[[f64; W]], dv: &[[f64; W]]) {
        for i in 0..self.x.len() {
            if self.held.iter().any(|(g, _)| *g == i) {
                continue;
            }
            for l in 0..W {
                self.x[i][l] += dx[i][l];
                self.v[i][l] += dv[i][l];
            }
        }
    }

    pub fn trapezoidal(&self) -> bool {
        self.newmark.beta1 == 0.5 && self.newmark.beta2 == 0.5
    }

    /// `F = (1 + cv α) M + (cv β + cx) K` and its factorisation.
    pub fn refactor(&mut self, newmark: Newmark, name: &'static str) -> Result<()> {
        self.newmark = newmark;
        let (cv, cx) = (
            newmark.beta1 * newmark.dt,
            0.5 * newmark.beta2 * newmark.dt * newmark.dt,
        );
        let (fm, fk) = (1.0 + cv * self.alpha, cv * self.beta + cx);
        let n = self.mass.order();
        let kd = self.mass.half_bandwidth();
        let mut f = SymBand::zeros(n, kd);
        for i in 0..n {
            for j in i.saturating_sub(kd)..=i {
                f.set(
                    i,
                    j,
                    fm * self.mass.get(i, j) + fk * self.stiffness.get(i, j),
                );
            }
        }
        for &(i, j, m) in &self.bodies {
            f.add(i, j, -cv * self.alpha * m);
        }
        self.tangent = f.clone();
        for &(g, _) in &self.held {
            f.hold(g);
        }
        self.factor = BandedLdlt::factor(&f, name)?;
        self.sweeps.assign(&self.factor);
        let dt = newmark.dt;
        self.mass_dt.assign(&self.mass, dt);
        self.stiffness_dt.assign(&self.stiffness, -0.5 * dt * dt);
        let saved = if self.trapezoidal() { 0 } else { n };
        self.saved.resize(saved, [[0.0; W]; 3]);
        Ok(())
    }

    /// Hold `rows` instead: a row held before keeps its target, a newly held
    /// one holds where it is; refactors once.
    pub fn set_held(&mut self, rows: &[usize], name: &'static str) -> Result<()> {
        let held = rows
            .iter()
            .map(|&r| {
                let kept = self.held.iter().find(|(g, _)| *g == r).map(|(_, t)| *t);
                (r, kept.unwrap_or(self.x[r]))
            })
            .collect();
        self.held = held;
        self.refactor(self.newmark, name)
    }

    pub fn before_load_change(&mut self) {
        if !self.load_changed {
            self.load_prev.copy_from_slice(&self.load);
            self.load_changed = true;
        }
    }

    /// One step, all or nothing: `true` with the new state, or `false`
    /// with the state as before (the step would have left a non-finite value).
    pub fn step(&mut self) -> bool {
        let finite = self.prepare_step();
        if finite {
            self.commit_step();
        } else {
            self.abandon_step();
        }
        finite
    }

    /// The first half of a step: solve for the increments and tell whether
    /// the new state would be finite, leaving the state as it was (or, in
    /// acceleration form, saved). Then [`LaneSystem::commit_step`] or
    /// [`LaneSystem::abandon_step`]: a model with several systems commits
    /// only when all of them are finite. No allocation. Compiled twice: for
    /// the baseline x86-64 and with AVX2 (picked at run time). The
    /// operations and their order are the same (no FMA contraction), so both
    /// give the same bits.
    pub fn prepare_step(&mut self) -> bool {
        if self.at_rest_unloaded() {
            // Zero state, loads and targets: the step's solution is zero
            // exactly (e.g. the twist of a rod nothing twists).
            self.pending = Pending::Skip;
            return true;
        }
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { self.prepare_avx2() };
        }
        self.prepare_portable()
    }

    /// Apply the prepared step's increments.
    pub fn commit_step(&mut self) {
        let pending = std::mem::replace(&mut self.pending, Pending::None);
        self.load_changed = false;
        if pending != Pending::Solved {
            return;
        }
        let Newmark { dt, beta1, beta2 } = self.newmark;
        let n = self.x.len();
        if self.trapezoidal() {
            // The acceleration is output only (the increment form does not
            // use it): A_{n+1} = 2 (V_{n+1} - V_n)/dt - A_n. One division per step.
            let two_over_dt = 2.0 / dt;
            for i in 0..n {
                for l in 0..W {
                    let u = self.rhs[i][l];
                    let v_new = two_over_dt * u - self.v[i][l];
                    self.a[i][l] = two_over_dt * (v_new - self.v[i][l]) - self.a[i][l];
                    self.x[i][l] += u;
                    self.v[i][l] = v_new;
                }
            }
        } else {
            let (cx, cv) = (0.5 * beta2 * dt * dt, beta1 * dt);
            for i in 0..n {
                for l in 0..W {
                    let u = self.rhs[i][l];
                    self.a[i][l] = u;
                    self.x[i][l] += cx * u;
                    self.v[i][l] += cv * u;
                }
            }
        }
    }

    /// The state a step would end at (`x`, into `out`), the system left as
    /// it was: a model coupling this system to another reads it in its own
    /// iterations. `false` where the step's state would not be finite.
    pub fn trial_end(&mut self, out: &mut [[f64; W]]) -> bool {
        let finite = self.prepare_step();
        out.copy_from_slice(&self.x);
        if finite && self.pending == Pending::Solved {
            let Newmark { dt, beta2, .. } = self.newmark;
            let scale = if self.trapezoidal() {
                1.0
            } else {
                0.5 * beta2 * dt * dt
            };
            for (o, u) in out.iter_mut().zip(&self.rhs) {
                for l in 0..W {
                    o[l] += scale * u[l];
                }
            }
        }
        self.abandon_step();
        finite
    }

    /// Drop the prepared step: the state is as before it.
    pub fn abandon_step(&mut self) {
        if self.pending == Pending::Solved && !self.trapezoidal() {
            for (i, [x, v, a]) in self.saved.iter().enumerate() {
                (self.x[i], self.v[i], self.a[i]) = (*x, *v, *a);
            }
        }
        self.pending = Pending::None;
    }

    /// Whether the state, the loads (both ends of the step) and the held
    /// targets are all zero.
    fn at_rest_unloaded(&self) -> bool {
        let zero = |rows: &[[f64; W]]| rows.iter().flatten().all(|&v| v == 0.0);
        zero(&self.x)
            && zero(&self.v)
            && zero(&self.a)
            && zero(&self.load)
            && (!self.load_changed || zero(&self.load_prev))
            && self.held.iter().all(|(_, t)| t.iter().all(|&v| v == 0.0))
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn prepare_avx2(&mut self) -> bool {
        self.prepare_portable()
    }

    #[inline(always)]
    fn prepare_portable(&mut self) -> bool {
        let Newmark { dt, beta1, beta2 } = self.newmark;
        let n = self.x.len();
        // Prescribed unknowns of held rows, and F times them (moved to the rhs).
        let trap = self.trapezoidal();
        let (pxa, pva, cx, cv) = (
            0.5 * dt * dt * (1.0 - beta2),
            dt * (1.0 - beta1),
            0.5 * beta2 * dt * dt,
            beta1 * dt,
        );
        self.held_u.iter_mut().for_each(|r| *r = [0.0; W]);
        let mut any_held = false;
        for &(g, target) in &self.held {
            for l in 0..W {
                let u = if trap {
                    target[l] - self.x[g][l]
                } else {
                    let xs = self.x[g][l] + dt * self.v[g][l] + pxa * self.a[g][l];
                    (target[l] - xs) / cx
                };
                self.held_u[g][l] = u;
                any_held |= u != 0.0;
            }
        }
        if trap {
            let (wl, wp) = if self.load_changed {
                (0.25 * dt * dt, 0.25 * dt * dt)
            } else {
                (0.5 * dt * dt, 0.0)
            };
            // rhs = dt²/2 S̄ + dt M V - dt²/2 K X, one pass of two row products.
            for i in 0..n {
                let mv = self.mass_dt.row_times(i, &self.v);
                let kx = self.stiffness_dt.row_times(i, &self.x);
                for l in 0..W {
                    self.rhs[i][l] =
                        wl * self.load[i][l] + wp * self.load_prev[i][l] + mv[l] + kx[l];
                }
            }
        } else {
            for i in 0..n {
                self.saved[i] = [self.x[i], self.v[i], self.a[i]];
                for l in 0..W {
                    self.x[i][l] += dt * self.v[i][l] + pxa * self.a[i][l];
                    self.v[i][l] += pva * self.a[i][l];
                }
            }
            // rhs = S - (α M_tube + β K) V* - K X*
            self.mass.mul_lanes(&self.v, &mut self.tmp);
            let mut tmp = std::mem::take(&mut self.tmp);
            self.add_bodies_times(-1.0, &self.v, &mut tmp);
            self.tmp = tmp;
            self.stiffness.mul_lanes(&self.x, &mut self.rhs);
            for i in 0..n {
                for l in 0..W {
                    self.rhs[i][l] = self.load[i][l] - self.alpha * self.tmp[i][l] - self.rhs[i][l];
                }
            }
            self.stiffness.mul_lanes(&self.v, &mut self.tmp);
            for i in 0..n {
                for l in 0..W {
                    self.rhs[i][l] -= self.beta * self.tmp[i][l];
                }
            }
        }
        if any_held {
            self.tangent.mul_lanes(&self.held_u, &mut self.tmp);
            for i in 0..n {
                for l in 0..W {
                    self.rhs[i][l] -= self.tmp[i][l];
                }
            }
        }
        for &(g, _) in &self.held {
            self.rhs[g] = self.held_u[g];
        }
        self.sweeps.solve_lanes(&mut self.rhs);
        self.pending = Pending::Solved;
        // Whether every new value is finite, without writing one: a
        // non-finite one shows in `0 · value`, which is NaN exactly then.
        let mut probe = 0.0;
        if trap {
            let two_over_dt = 2.0 / dt;
            for i in 0..n {
                for l in 0..W {
                    let u = self.rhs[i][l];
                    let v_new = two_over_dt * u - self.v[i][l];
                    let a_new = two_over_dt * (v_new - self.v[i][l]) - self.a[i][l];
                    probe += 0.0 * (self.x[i][l] + u) + 0.0 * v_new + 0.0 * a_new;
                }
            }
        } else {
            for i in 0..n {
                for l in 0..W {
                    let u = self.rhs[i][l];
                    probe +=
                        0.0 * u + 0.0 * (self.x[i][l] + cx * u) + 0.0 * (self.v[i][l] + cv * u);
                }
            }
        }
        probe == 0.0
    }

    /// Static equilibrium `K X = S` (held rows at their targets), `V = 0`.
    pub fn solve_static(&mut self, name: &'static str) -> Result<()> {
        let mut k = self.stiffness.clone();
        let n = self.x.len();
        let mut rhs = self.load.clone();
        let mut t = vec![[0.0; W]; n];
        for &(g, target) in &self.held {
            t[g] = target;
        }
        let mut kt = vec![[0.0; W]; n];
        self.stiffness.mul_lanes(&t, &mut kt);
        for i in 0..n {
            for l in 0..W {
                rhs[i][l] -= kt[i][l];
            }
        }
        for &(g, target) in &self.held {
            k.hold(g);
            rhs[g] = target;
        }
        BandedLdlt::factor(&k, name)?.solve_lanes(&mut rhs);
        self.x = rhs;
        self.v.iter_mut().for_each(|r| *r = [0.0; W]);
        self.a.iter_mut().for_each(|r| *r = [0.0; W]);
        self.load_prev.copy_from_slice(&self.load);
        self.load_changed = false;
        Ok(())
    }

    /// Make `A` consistent with the state and the current load
    /// (`M A = S - C V - K X`, held rows 0); the current load becomes the
    /// load at the start of the next step.
    pub fn recompute_acceleration(&mut self, name: &'static str) -> Result<()> {
        let mut m = self.mass.clone();
        for &(g, _) in &self.held {
            m.hold(g);
        }
        let saved = std::mem::take(&mut self.a);
        self.a = vec![[0.0; W]; saved.len()];
        let mut r = self.residual();
        for &(g, _) in &self.held {
            r[g] = [0.0; W];
        }
        BandedLdlt::factor(&m, name)?.solve_lanes(&mut r);
        self.a = r;
        self.load_prev.copy_from_slice(&self.load);
        self.load_changed = false;
        Ok(())
    }

    /// `(kinetic, elastic)` energies \[J\].
    pub fn energies(&self) -> (f64, f64) {
        let n = self.x.len();
        let mut t = vec![[0.0; W]; n];
        self.mass.mul_lanes(&self.v, &mut t);
        let kin: f64 = self
            .v
            .iter()
            .zip(&t)
            .map(|(a, b)| (0..W).map(|l| a[l] * b[l]).sum::<f64>())
            .sum();
        self.stiffness.mul_lanes(&self.x, &mut t);
        let ela: f64 = self
            .x
            .iter()
            .zip(&t)
            .map(|(a, b)| (0..W).map(|l| a[l] * b[l]).sum::<f64>())
            .sum();
        (0.5 * kin, 0.5 * ela)
    }

    /// Kinetic plus elastic energy \[J\], allocation-free (from the full-row
    /// `dt M` and `-dt²/2 K` of the step).
    pub fn total_energy(&self) -> f64 {
        let dt = self.newmark.dt;
        let (mut kin, mut ela) = (0.0, 0.0);
        for i in 0..self.x.len() {
            let mv = self.mass_dt.row_times(i, &self.v);
            let kx = self.stiffness_dt.row_times(i, &self.x);
            for l in 0..W {
                kin += self.v[i][l] * mv[l];
                ela += self.x[i][l] * kx[l];
            }
        }
        0.5 * kin / dt - ela / (dt * dt)
    }

    /// `Sᵀ X` \[J\].
    pub fn load_work(&self) -> f64 {
        self.x
            .iter()
            .zip(&self.load)
            .map(|(x, s)| (0..W).map(|l| x[l] * s[l]).sum::<f64>())
            .sum()
    }

    /// Whether a held row has a non-zero target.
    pub fn driven(&self) -> bool {
        self.held.iter().any(|h| h.1.iter().any(|&t| t != 0.0))
    }

    /// Row `i` of [`LaneSystem::residual`], allocation-free.
    pub fn residual_row(&self, i: usize) -> [f64; W] {
        let n = self.x.len();
        let kd = self.mass.half_bandwidth();
        let mut r = self.load[i];
        for j in i.saturating_sub(kd)..(i + kd + 1).min(n) {
            let (m, k) = (self.mass.get(i, j), self.stiffness.get(i, j));
            for l in 0..W {
                r[l] -= m * (self.a[j][l] + self.alpha * self.v[j][l])
                    + k * (self.x[j][l] + self.beta * self.v[j][l]);
            }
        }
        // The bodies' mass is not damped: give back their `α B V`.
        for &(a, b, m) in &self.bodies {
            for (p, q) in [(a, b), (b, a)] {
                if p == i {
                    for l in 0..W {
                        r[l] += self.alpha * m * self.v[q][l];
                    }
                }
                if a == b {
                    break;
                }
            }
        }
        r
    }

    /// `S - M A - C V - K X`.
    pub fn residual(&self) -> Vec<[f64; W]> {
        let n = self.x.len();
        let (mut r, mut t) = (self.load.clone(), vec![[0.0; W]; n]);
        for (vec, cm, ck) in [
            (&self.a, 1.0, 0.0),
            (&self.v, self.alpha, self.beta),
            (&self.x, 0.0, 1.0),
        ] {
            if cm != 0.0 {
                self.mass.mul_lanes(vec, &mut t);
                for i in 0..n {
                    for l in 0..W {
                        r[i][l] -= cm * t[i][l];
                    }
                }
            }
            if std::ptr::eq(vec, &self.v) {
                // The bodies' mass is not damped: give back their `α B V`.
                self.add_bodies_times(self.alpha, vec, &mut r);
            }
            if ck != 0.0 {
                self.stiffness.mul_lanes(vec, &mut t);
                for i in 0..n {
                    for l in 0..W {
                        r[i][l] -= ck * t[i][l];
                    }
                }
            }
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::LaneSystem;
    use crate::Newmark;
    use crate::banded::SymBand;

    /// A chain of 4 unit masses on springs, row 0 held.
    fn chain() -> LaneSystem<1> {
        let (mut m, mut k) = (SymBand::zeros(4, 1), SymBand::zeros(4, 1));
        for i in 0..4 {
            m.set(i, i, 1.0);
            k.set(i, i, 2.0);
            if i > 0 {
                k.set(i, i - 1, -1.0);
            }
        }
        LaneSystem::new(
            m,
            k,
            0.1,
            0.0,
            &[0],
            Newmark::average_acceleration(0.01),
            "chain",
        )
        .unwrap()
    }

    #[test]
    fn a_system_at_rest_and_unloaded_skips_its_step_and_loses_nothing() {
        let mut skipping = chain();
        assert!(skipping.step());
        assert!(skipping.at_rest_unloaded(), "it stays at rest");
        // Loaded, both the step with the check and the full step move it
        // the same, bit for bit, and every step after.
        let mut full = chain();
        for s in [&mut skipping, &mut full] {
            s.load[3] = [1.0];
            s.load_changed = true;
        }
        for _ in 0..5 {
            assert!(skipping.step());
            assert!(full.prepare_portable());
            full.commit_step();
        }
        assert!(full.x[3][0] > 0.0);
        assert_eq!(skipping.x, full.x);
        assert_eq!(skipping.v, full.v);
        assert_eq!(skipping.a, full.a);
    }
}
