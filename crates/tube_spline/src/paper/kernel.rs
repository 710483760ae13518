//! The fused Newmark step of one block.
//!
//! Two sweeps over the rows, each touching every row once:
//!
//! 1. forward, node by node: predictor of node `j+1`, right-hand side of
//!    node `j` from the node stencils (held rows replaced by the unknown
//!    that lands them on their targets), forward substitution with `L` of
//!    node `j`'s rows;
//! 2. backward: `D⁻¹` and back substitution with `Lᵀ`, which yields the
//!    unknown, and the corrector of that row.
//!
//! The trapezoidal rule (β1 = β2 = ½, the default) runs in its increment
//! form, the others in the acceleration form; the coefficients of both are
//! in [`StepConstants`]. The `W` interleaved lanes of a row are one SIMD
//! register ([`Lane`]); on x86-64 the sweep is compiled for AVX2+FMA (and
//! AVX-512VL) and picked at run time, elsewhere it runs the portable lanes.

use super::block::{Block, Correction, Held, LaneFactor, StepConstants, Unit};
use super::lanes::{Lane, Portable};

/// Which build of the step kernel runs. All give the same results to
/// round-off; the fused multiply-add ones differ from `Portable` in the last
/// bits, so for bit-identical runs across machines pick `Portable`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// Plain `f64` arithmetic, any CPU.
    Portable,
    /// x86-64 AVX2 + FMA: one 256-bit register per row.
    Avx2Fma,
    /// x86-64 AVX-512VL on 256-bit registers: the same code with the factor
    /// and stencil coefficients broadcast inside the FMAs (fewer uops).
    Avx512Vl,
}

impl Kernel {
    /// The fastest kernel this CPU runs.
    pub fn best_available() -> Self {
        [Kernel::Avx512Vl, Kernel::Avx2Fma]
            .into_iter()
            .find(|k| k.is_available())
            .unwrap_or(Kernel::Portable)
    }

    /// Whether this CPU can run it.
    pub fn is_available(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            match self {
                Kernel::Portable => true,
                Kernel::Avx2Fma => has!("avx2") && has!("fma"),
                Kernel::Avx512Vl => {
                    has!("avx2") && has!("fma") && has!("avx512f") && has!("avx512vl")
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == Kernel::Portable
        }
    }
}

/// The first half of a step of `blk` with `kernel`, which must be
/// available (checked when it was chosen); `dens` is the assembled `∫φ` of
/// a unit density. Returns whether the new state is finite, all of it; the
/// state is not yet changed (see [`commit_block`], [`abandon_block`]).
///
/// The increment form (trapezoidal rule) solves into `a`, its scratch, and
/// writes the state only in [`commit_block`]: one streaming pass
/// `X += c A`, `V = c' A + c'' V`. Its acceleration is derived (recomputed
/// from the state and loads when asked), so a failed step drops it. The
/// acceleration form's predictor writes the state before the solve, so it
/// saves the state in `blk.saved` first (a copy, and memory that only that
/// form, not the default, holds: see `Block::size_saved`).
pub(crate) fn prepare_block(
    blk: &mut Block<4>,
    k: &StepConstants,
    dens: &[f64],
    kernel: Kernel,
) -> bool {
    if !k.trapezoidal {
        blk.saved.x.copy_from_slice(&blk.x);
        blk.saved.v.copy_from_slice(&blk.v);
        blk.saved.a.copy_from_slice(&blk.a);
    }
    sweep_block(blk, k, dens, kernel, Pass::Solve)
}

/// Make the prepared step the state.
pub(crate) fn commit_block(blk: &mut Block<4>, k: &StepConstants, dens: &[f64], kernel: Kernel) {
    if k.trapezoidal {
        sweep_block(blk, k, dens, kernel, Pass::Update);
        // The increment form used `a` as scratch.
        blk.accel_valid = false;
    }
    blk.load_changed = false;
}

/// Drop the prepared step: the state as before it.
pub(crate) fn abandon_block(blk: &mut Block<4>, k: &StepConstants) {
    if !k.trapezoidal {
        blk.x.copy_from_slice(&blk.saved.x);
        blk.v.copy_from_slice(&blk.saved.v);
        blk.a.copy_from_slice(&blk.saved.a);
    } else {
        // The solve used `a` as scratch: the acceleration is recomputed
        // when asked, and the leftover cleared (the next step reads it as
        // `0 · A` at held rows, which a non-finite one would make NaN).
        blk.a.iter_mut().for_each(|r| *r = [0.0; 4]);
        blk.accel_valid = false;
    }
}

/// Which half of a step a sweep does.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Pass {
    /// Solve (and, in acceleration form, update), returning finiteness.
    Solve,
    /// The increment form's state update from the solved `A`.
    Update,
}

fn sweep_block(
    blk: &mut Block<4>,
    k: &StepConstants,
    dens: &[f64],
    kernel: Kernel,
    pass: Pass,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use super::lanes::x86::F64x4;
        #[target_feature(enable = "avx2,fma")]
        fn avx2_fma(blk: &mut Block<4>, k: &StepConstants, dens: &[f64], pass: Pass) -> bool {
            dispatch::<4, F64x4>(blk, k, dens, pass)
        }
        #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
        fn avx512vl(blk: &mut Block<4>, k: &StepConstants, dens: &[f64], pass: Pass) -> bool {
            dispatch::<4, F64x4>(blk, k, dens, pass)
        }
        match kernel {
            // SAFETY: a kernel is only ever chosen after `is_available()`.
            Kernel::Avx512Vl => return unsafe { avx512vl(blk, k, dens, pass) },
            Kernel::Avx2Fma => return unsafe { avx2_fma(blk, k, dens, pass) },
            Kernel::Portable => {}
        }
    }
    let _ = kernel;
    dispatch::<4, Portable<4>>(blk, k, dens, pass)
}

/// Where the factor entries of a row come from: one scalar factorisation
/// broadcast to every lane, or one per lane stored interleaved.
trait FactorRows<const W: usize, L: Lane<W>> {
    /// Entry `idx` of the `[n][5]` sub-diagonal array.
    fn l(&self, idx: usize) -> L;
    fn dinv(&self, i: usize) -> L;
}

struct SharedRows<'a> {
    l5: &'a [f64],
    dinv: &'a [f64],
}

impl<const W: usize, L: Lane<W>> FactorRows<W, L> for SharedRows<'_> {
    #[inline(always)]
    fn l(&self, idx: usize) -> L {
        L::splat(self.l5[idx])
    }
    #[inline(always)]
    fn dinv(&self, i: usize) -> L {
        L::splat(self.dinv[i])
    }
}

struct PairedRows<'a> {
    l5: &'a [[f64; 2]],
    dinv: &'a [[f64; 2]],
}

impl<const W: usize, L: Lane<W>> FactorRows<W, L> for PairedRows<'_> {
    #[inline(always)]
    fn l(&self, idx: usize) -> L {
        L::load_pair(&self.l5[idx])
    }
    #[inline(always)]
    fn dinv(&self, i: usize) -> L {
        L::load_pair(&self.dinv[i])
    }
}

struct LaneRows<'a, const W: usize> {
    l5: &'a [[f64; W]],
    dinv: &'a [[f64; W]],
}

impl<const W: usize, L: Lane<W>> FactorRows<W, L> for LaneRows<'_, W> {
    #[inline(always)]
    fn l(&self, idx: usize) -> L {
        L::load(&self.l5[idx])
    }
    #[inline(always)]
    fn dinv(&self, i: usize) -> L {
        L::load(&self.dinv[i])
    }
}

/// The parts of a block one sweep reads and writes.
struct Parts<'a, const W: usize> {
    x: &'a mut [[f64; W]],
    v: &'a mut [[f64; W]],
    a: &'a mut [[f64; W]],
    load: &'a [[f64; W]],
    load_prev: &'a [[f64; W]],
    /// Right-hand side weights of `load` and `load_prev`, density per lane,
    /// and the scales of the two stencil products.
    w_load: f64,
    w_prev: f64,
    density: [f64; W],
    held: &'a mut [Held<W>],
    corrections: &'a [Correction<W>],
    /// Lumped bodies `(row, mass per lane)`: `dt m V` in the increment form.
    lumped: &'a [(usize, [f64; W])],
    touched: &'a [bool],
    unit: &'a Unit,
    scale_v: [f64; W],
    scale_x: [f64; W],
}

#[inline(always)]
fn dispatch<const W: usize, L: Lane<W>>(
    blk: &mut Block<W>,
    k: &StepConstants,
    dens: &[f64],
    pass: Pass,
) -> bool {
    let n = blk.x.len();
    if pass == Pass::Update {
        update::<W, L>(&mut blk.x[..n], &mut blk.v[..n], &blk.a[..n], k);
        return true;
    }
    let Block {
        x,
        v,
        a,
        load,
        load_prev,
        density,
        density_prev,
        load_changed,
        held,
        corrections,
        lumped,
        touched,
        unit,
        scale_v,
        scale_x,
        trap_v,
        trap_x,
        factor,
        ..
    } = blk;
    // The increment form integrates the mean load over the step: dt²/2 S̄.
    let (w_load, w_prev, density, scale_v, scale_x) = if k.trapezoidal {
        let w = 0.5 * k.dt * k.dt;
        if *load_changed {
            let d = std::array::from_fn(|l| 0.5 * w * (density[l] + density_prev[l]));
            (0.5 * w, 0.5 * w, d, *trap_v, *trap_x)
        } else {
            (w, 0.0, density.map(|d| w * d), *trap_v, *trap_x)
        }
    } else {
        (1.0, 0.0, *density, *scale_v, *scale_x)
    };
    let parts = Parts {
        x: &mut x[..n],
        v: &mut v[..n],
        a: &mut a[..n],
        load: &load[..n],
        load_prev: &load_prev[..n],
        w_load,
        w_prev,
        density,
        held,
        corrections,
        lumped,
        touched,
        unit,
        scale_v,
        scale_x,
    };
    match factor {
        LaneFactor::Shared(f) => {
            let rows = SharedRows {
                l5: &f.sub_diagonals()[..5 * n],
                dinv: &f.inverse_pivots()[..n],
            };
            run::<W, L, _>(parts, &rows, k, &dens[..n])
        }
        LaneFactor::Paired { l5, dinv } => {
            let rows = PairedRows {
                l5: &l5[..5 * n],
                dinv: &dinv[..n],
            };
            run::<W, L, _>(parts, &rows, k, &dens[..n])
        }
        LaneFactor::PerLane { l5, dinv } => {
            let rows = LaneRows {
                l5: &l5[..5 * n],
                dinv: &dinv[..n],
            };
            run::<W, L, _>(parts, &rows, k, &dens[..n])
        }
    }
}

/// The increment form has no predictor: compile it out.
#[inline(always)]
fn run<const W: usize, L: Lane<W>, F: FactorRows<W, L>>(
    p: Parts<'_, W>,
    f: &F,
    k: &StepConstants,
    dens: &[f64],
) -> bool {
    if k.trapezoidal {
        sweep::<W, L, F, false>(p, f, k, dens)
    } else {
        sweep::<W, L, F, true>(p, f, k, dens)
    }
}

#[inline(always)]
fn sweep<const W: usize, L: Lane<W>, F: FactorRows<W, L>, const PREDICT: bool>(
    p: Parts<'_, W>,
    f: &F,
    k: &StepConstants,
    dens: &[f64],
) -> bool {
    let Parts {
        x,
        v,
        a,
        load,
        load_prev,
        w_load,
        w_prev,
        density,
        held,
        corrections,
        lumped,
        touched,
        unit,
        scale_v,
        scale_x,
    } = p;
    let n = x.len();
    let nodes = n / 3;

    // The unknown of each held row that lands it on its target.
    for h in held.iter_mut() {
        let g = h.row;
        for l in 0..W {
            let reach = x[g][l] + k.held_xv * v[g][l] + k.held_xa * a[g][l];
            h.accel[l] = (h.target[l] - reach) * k.held_scale;
        }
    }

    let q = L::load(&density);
    let (sv, sx) = (L::load(&scale_v), L::load(&scale_x));
    let c = Coeffs::<W, L> {
        pred_xv: L::splat(k.pred_xv),
        pred_xa: L::splat(k.pred_xa),
        pred_va: L::splat(k.pred_va),
    };
    let (mst, sst) = (&unit.mass, &unit.stiffness);

    let mut y = [L::zero(); 5];
    if PREDICT {
        predict(&c, x, v, a, 0);
    }
    for j in 0..nodes {
        if PREDICT && j + 1 < nodes {
            predict(&c, x, v, a, j + 1);
        }
        // Right-hand side of node j's rows into `a` (node j's old `a` is dead:
        // its predictor ran one iteration ago).
        let rhs = Rhs {
            sv,
            sx,
            q,
            w_load: L::splat(w_load),
            w_prev: L::splat(w_prev),
            load,
            load_prev,
            dens,
        };
        if j == 0 {
            rhs.rows::<6>(&mst.first, &sst.first, &x[0..6], &v[0..6], a, 0);
        } else if j == nodes - 1 {
            let lo = 3 * (j - 1);
            rhs.rows::<6>(
                &mst.last,
                &sst.last,
                &x[lo..lo + 6],
                &v[lo..lo + 6],
                a,
                3 * j,
            );
        } else {
            let lo = 3 * (j - 1);
            rhs.rows::<9>(
                &mst.interior,
                &sst.interior,
                &x[lo..lo + 9],
                &v[lo..lo + 9],
                a,
                3 * j,
            );
        }
        if touched[j] {
            let rows = 3 * j..3 * j + 3;
            for c in corrections.iter() {
                if rows.contains(&c.row) {
                    let acc = held[c.held].accel;
                    for l in 0..W {
                        a[c.row][l] -= c.coef[l] * acc[l];
                    }
                }
            }
            if !PREDICT {
                for &(row, m) in lumped.iter() {
                    if rows.contains(&row) {
                        for l in 0..W {
                            a[row][l] += k.dt * m[l] * v[row][l];
                        }
                    }
                }
            }
            for h in held.iter() {
                if rows.contains(&h.row) {
                    a[h.row] = h.accel;
                }
            }
        }
        // Forward substitution, y_i = r_i - Σ_m L[i][i-m] y_{i-m}. The last
        // five y stay in registers (`y[0]` the newest): reloading them would
        // put a store-to-load forwarding on the loop-carried chain. Rows
        // before 0 are zeros with zero factor entries, so no special case.
        for i in 3 * j..3 * j + 3 {
            let mut acc = L::load(&a[i]);
            acc = L::nmadd(f.l(5 * i + 4), y[4], acc);
            acc = L::nmadd(f.l(5 * i + 3), y[3], acc);
            acc = L::nmadd(f.l(5 * i + 2), y[2], acc);
            acc = L::nmadd(f.l(5 * i + 1), y[1], acc);
            acc = L::nmadd(f.l(5 * i), y[0], acc);
            acc.store(&mut a[i]);
            y = [acc, y[0], y[1], y[2], y[3]];
        }
    }

    // Back substitution with Lᵀ (`L[i+m][i]` sits at `5 (i+m) + m - 1`)
    // and the corrector. The five newest results in registers, `z[0] = A[i+1]`.
    let (corr_xu, corr_vv, corr_vu) = (
        L::splat(k.corr_xu),
        L::splat(k.corr_vv),
        L::splat(k.corr_vu),
    );
    let mut z = [L::zero(); 5];
    // Finiteness of the new state, free of branches: `0 · value` is NaN
    // exactly where a value is not finite, and NaN sticks in the sum.
    let zero = L::zero();
    let mut probe = L::zero();
    for i in (0..n).rev() {
        let mut acc = L::mul(L::load(&a[i]), f.dinv(i));
        if i + 5 < n {
            acc = L::nmadd(f.l(5 * (i + 5) + 4), z[4], acc);
            acc = L::nmadd(f.l(5 * (i + 4) + 3), z[3], acc);
            acc = L::nmadd(f.l(5 * (i + 3) + 2), z[2], acc);
            acc = L::nmadd(f.l(5 * (i + 2) + 1), z[1], acc);
            acc = L::nmadd(f.l(5 * (i + 1)), z[0], acc);
        } else {
            for m in (1..n - i).rev() {
                acc = L::nmadd(f.l(5 * (i + m) + (m - 1)), z[m - 1], acc);
            }
        }
        acc.store(&mut a[i]);
        z = [acc, z[0], z[1], z[2], z[3]];
        let x_new = L::madd(corr_xu, acc, L::load(&x[i]));
        let v_new = L::madd(corr_vu, acc, L::mul(corr_vv, L::load(&v[i])));
        if PREDICT {
            x_new.store(&mut x[i]);
            v_new.store(&mut v[i]);
        }
        probe = L::madd(L::madd(x_new, zero, v_new), zero, probe);
    }
    let mut lanes = [0.0; W];
    probe.store(&mut lanes);
    lanes == [0.0; W]
}

/// The increment form's update from the solved `A` (the same operations
/// the acceleration form's back substitution does per row).
#[inline(always)]
fn update<const W: usize, L: Lane<W>>(
    x: &mut [[f64; W]],
    v: &mut [[f64; W]],
    a: &[[f64; W]],
    k: &StepConstants,
) {
    let (corr_xu, corr_vv, corr_vu) = (
        L::splat(k.corr_xu),
        L::splat(k.corr_vv),
        L::splat(k.corr_vu),
    );
    for ((x, v), a) in x.iter_mut().zip(v.iter_mut()).zip(a) {
        let acc = L::load(a);
        L::madd(corr_xu, acc, L::load(x)).store(x);
        L::madd(corr_vu, acc, L::mul(corr_vv, L::load(v))).store(v);
    }
}

/// Predictor constants as registers.
struct Coeffs<const W: usize, L: Lane<W>> {
    pred_xv: L,
    pred_xa: L,
    pred_va: L,
}

/// Predictor of one node's rows, in place.
#[inline(always)]
fn predict<const W: usize, L: Lane<W>>(
    c: &Coeffs<W, L>,
    x: &mut [[f64; W]],
    v: &mut [[f64; W]],
    a: &[[f64; W]],
    node: usize,
) {
    for r in 3 * node..3 * node + 3 {
        let (xr, vr, ar) = (L::load(&x[r]), L::load(&v[r]), L::load(&a[r]));
        L::madd(c.pred_xa, ar, L::madd(c.pred_xv, vr, xr)).store(&mut x[r]);
        L::madd(c.pred_va, ar, vr).store(&mut v[r]);
    }
}

/// What every node's right-hand side needs besides its stencil windows.
struct Rhs<'a, const W: usize, L> {
    sv: L,
    sx: L,
    /// Density term per lane (weighted).
    q: L,
    w_load: L,
    w_prev: L,
    load: &'a [[f64; W]],
    load_prev: &'a [[f64; W]],
    dens: &'a [f64],
}

impl<const W: usize, L: Lane<W>> Rhs<'_, W, L> {
    /// `a[row0 + k] = S + q ∫φ + scale_v (M_unit V*) + scale_x (S_unit X*)`
    /// for the three rows of one node, from unit stencils with `COLS`
    /// columns and the matching windows of `X*` and `V*`.
    #[inline(always)]
    fn rows<const COLS: usize>(
        &self,
        ms: &[[f64; COLS]; 3],
        ss: &[[f64; COLS]; 3],
        xw: &[[f64; W]],
        vw: &[[f64; W]],
        a: &mut [[f64; W]],
        row0: usize,
    ) {
        let xw = &xw[..COLS];
        let vw = &vw[..COLS];
        // Column by column: each window row is loaded once for the node's
        // three rows; two accumulators per (row, matrix) keep the chains short.
        let mut mv = [L::zero(); 3];
        let mut kx = [L::zero(); 3];
        for c in 0..COLS {
            let (vc, xc) = (L::load(&vw[c]), L::load(&xw[c]));
            for kk in 0..3 {
                mv[kk] = L::madd(L::splat(ms[kk][c]), vc, mv[kk]);
                kx[kk] = L::madd(L::splat(ss[kk][c]), xc, kx[kk]);
            }
        }
        for kk in 0..3 {
            let row = row0 + kk;
            let loads = L::madd(
                self.w_prev,
                L::load(&self.load_prev[row]),
                L::mul(self.w_load, L::load(&self.load[row])),
            );
            let s = L::madd(L::splat(self.dens[row]), self.q, loads);
            L::madd(self.sv, mv[kk], L::madd(self.sx, kx[kk], s)).store(&mut a[row]);
        }
    }
}
