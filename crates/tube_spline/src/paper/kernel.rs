//! The fused Newmark step of one block.
//!
//! Two sweeps over the rows, each touching every row once:
//!
//! 1. forward, node by node: predictor of node `j+1`
//!    (`X* = X + dt V + dt²/2 (1-β2) A`, `V* = V + dt (1-β1) A`), right-hand
//!    side of node `j` (`S - C V* - K X*` from the node stencils, held rows
//!    replaced by their prescribed accelerations), forward substitution with
//!    `L` of node `j`'s rows;
//! 2. backward: `D⁻¹` and back substitution with `Lᵀ`, which yields `A_{i+1}`,
//!    and the corrector `X = X* + β2 dt²/2 A`, `V = V* + β1 dt A` of that row.
//!
//! The `W` interleaved lanes of a row are one SIMD register ([`Lane`]); on
//! x86-64 with AVX2 and FMA the sweep is compiled for them and picked at run
//! time, elsewhere it runs the portable lanes.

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

/// Step `blk` by one `dt` with `kernel`, which must be available (checked
/// when it was chosen). `dens` is the assembled `∫φ` of a unit density.
pub(crate) fn step_block(blk: &mut Block<4>, k: &StepConstants, dens: &[f64], kernel: Kernel) {
    #[cfg(target_arch = "x86_64")]
    {
        use super::lanes::x86::F64x4;
        #[target_feature(enable = "avx2,fma")]
        fn avx2_fma(blk: &mut Block<4>, k: &StepConstants, dens: &[f64]) {
            dispatch::<4, F64x4>(blk, k, dens);
        }
        #[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
        fn avx512vl(blk: &mut Block<4>, k: &StepConstants, dens: &[f64]) {
            dispatch::<4, F64x4>(blk, k, dens);
        }
        match kernel {
            // SAFETY: a kernel is only ever chosen after `is_available()`.
            Kernel::Avx512Vl => return unsafe { avx512vl(blk, k, dens) },
            Kernel::Avx2Fma => return unsafe { avx2_fma(blk, k, dens) },
            Kernel::Portable => {}
        }
    }
    let _ = kernel;
    dispatch::<4, Portable<4>>(blk, k, dens);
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
    density: [f64; W],
    held: &'a mut [Held<W>],
    corrections: &'a [Correction<W>],
    touched: &'a [bool],
    unit: &'a Unit,
    scale_v: [f64; W],
    scale_x: [f64; W],
}

#[inline(always)]
fn dispatch<const W: usize, L: Lane<W>>(blk: &mut Block<W>, k: &StepConstants, dens: &[f64]) {
    let n = blk.x.len();
    let Block {
        x,
        v,
        a,
        load,
        density,
        held,
        corrections,
        touched,
        unit,
        scale_v,
        scale_x,
        factor,
        ..
    } = blk;
    let parts = Parts {
        x: &mut x[..n],
        v: &mut v[..n],
        a: &mut a[..n],
        load: &load[..n],
        density: *density,
        held,
        corrections,
        touched,
        unit,
        scale_v: *scale_v,
        scale_x: *scale_x,
    };
    match factor {
        LaneFactor::Shared(f) => {
            let rows = SharedRows {
                l5: &f.sub_diagonals()[..5 * n],
                dinv: &f.inverse_pivots()[..n],
            };
            sweep::<W, L, _>(parts, &rows, k, &dens[..n]);
        }
        LaneFactor::Paired { l5, dinv } => {
            let rows = PairedRows {
                l5: &l5[..5 * n],
                dinv: &dinv[..n],
            };
            sweep::<W, L, _>(parts, &rows, k, &dens[..n]);
        }
        LaneFactor::PerLane { l5, dinv } => {
            let rows = LaneRows {
                l5: &l5[..5 * n],
                dinv: &dinv[..n],
            };
            sweep::<W, L, _>(parts, &rows, k, &dens[..n]);
        }
    }
}

#[inline(always)]
fn sweep<const W: usize, L: Lane<W>, F: FactorRows<W, L>>(
    p: Parts<'_, W>,
    f: &F,
    k: &StepConstants,
    dens: &[f64],
) {
    let Parts {
        x,
        v,
        a,
        load,
        density,
        held,
        corrections,
        touched,
        unit,
        scale_v,
        scale_x,
    } = p;
    let n = x.len();
    let nodes = n / 3;
    let inv_cx = 1.0 / k.cx;

    // Prescribed accelerations of held rows, from the predictor of their row.
    for h in held.iter_mut() {
        let g = h.row;
        for l in 0..W {
            let xs = x[g][l] + k.dt * v[g][l] + k.pred_xa * a[g][l];
            h.accel[l] = (h.target[l] - xs) * inv_cx;
        }
    }

    let q = L::load(&density);
    let (sv, sx) = (L::load(&scale_v), L::load(&scale_x));
    let c = Coeffs::<W, L> {
        dt: L::splat(k.dt),
        pred_xa: L::splat(k.pred_xa),
        pred_va: L::splat(k.pred_va),
    };
    let (mst, sst) = (&unit.mass, &unit.stiffness);

    let mut y = [L::zero(); 5];
    predict(&c, x, v, a, 0);
    for j in 0..nodes {
        if j + 1 < nodes {
            predict(&c, x, v, a, j + 1);
        }
        // Right-hand side of node j's rows into `a` (node j's old `a` is dead:
        // its predictor ran one iteration ago).
        let rhs = Rhs {
            sv,
            sx,
            q,
            load,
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
    let cx = L::splat(k.cx);
    let cv = L::splat(k.cv);
    let mut z = [L::zero(); 5];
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
        L::madd(cx, acc, L::load(&x[i])).store(&mut x[i]);
        L::madd(cv, acc, L::load(&v[i])).store(&mut v[i]);
    }
}

/// Predictor constants as registers.
struct Coeffs<const W: usize, L: Lane<W>> {
    dt: L,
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
        L::madd(c.pred_xa, ar, L::madd(c.dt, vr, xr)).store(&mut x[r]);
        L::madd(c.pred_va, ar, vr).store(&mut v[r]);
    }
}

/// What every node's right-hand side needs besides its stencil windows.
struct Rhs<'a, const W: usize, L> {
    sv: L,
    sx: L,
    q: L,
    load: &'a [[f64; W]],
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
            let s = L::madd(L::splat(self.dens[row]), self.q, L::load(&self.load[row]));
            L::madd(self.sv, mv[kk], L::madd(self.sx, kx[kk], s)).store(&mut a[row]);
        }
    }
}
