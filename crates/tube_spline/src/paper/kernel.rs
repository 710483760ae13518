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

use super::block::{Block, StepConstants};
use super::lanes::{Lane, Portable};

/// The register type of a `W`-lane block on this CPU's fast path.
pub(crate) trait FastLanes<const W: usize> {
    fn step_fast(blk: &mut Block<W>, k: &StepConstants, dens: &[f64]);
}

macro_rules! fast_lanes {
    ($w:literal, $ty:ident) => {
        impl FastLanes<$w> for Block<$w> {
            fn step_fast(blk: &mut Block<$w>, k: &StepConstants, dens: &[f64]) {
                #[cfg(target_arch = "x86_64")]
                {
                    #[target_feature(enable = "avx2,fma")]
                    fn avx2_fma(blk: &mut Block<$w>, k: &StepConstants, dens: &[f64]) {
                        sweep::<$w, super::lanes::x86::$ty>(blk, k, dens);
                    }
                    // SAFETY: only called when `simd_available()` said yes.
                    unsafe { avx2_fma(blk, k, dens) }
                }
                #[cfg(not(target_arch = "x86_64"))]
                sweep::<$w, Portable<$w>>(blk, k, dens);
            }
        }
    };
}
fast_lanes!(4, F64x4);
fast_lanes!(2, F64x2);
fast_lanes!(1, F64x1);

/// Step `blk` by one `dt`. `dens` is the assembled `∫φ` of a unit density.
/// `simd` must only be true when [`simd_available`] is.
pub(crate) fn step_block<const W: usize>(
    blk: &mut Block<W>,
    k: &StepConstants,
    dens: &[f64],
    simd: bool,
) where
    Block<W>: FastLanes<W>,
{
    if simd {
        <Block<W> as FastLanes<W>>::step_fast(blk, k, dens);
    } else {
        sweep::<W, Portable<W>>(blk, k, dens);
    }
}

/// Whether the CPU has what the fast kernel is compiled for.
pub(crate) fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[inline(always)]
fn sweep<const W: usize, L: Lane<W>>(blk: &mut Block<W>, k: &StepConstants, dens: &[f64]) {
    let n = blk.x.len();
    let nodes = n / 3;
    let inv_cx = 1.0 / k.cx;

    // Prescribed accelerations of held rows, from the predictor of their row.
    for h in blk.held.iter_mut() {
        let g = h.row;
        let xs = L::madd(
            L::splat(k.pred_xa),
            L::load(&blk.a[g]),
            L::madd(L::splat(k.dt), L::load(&blk.v[g]), L::load(&blk.x[g])),
        );
        let mut xs_arr = [0.0; W];
        xs.store(&mut xs_arr);
        for l in 0..W {
            h.accel[l] = (h.target[l] - xs_arr[l]) * inv_cx;
        }
    }

    let Block {
        x,
        v,
        a,
        load,
        density,
        held,
        corrections,
        touched,
        rhs_v,
        rhs_x,
        factor,
        ..
    } = blk;
    let x = &mut x[..n];
    let v = &mut v[..n];
    let a = &mut a[..n];
    let load = &load[..n];
    let dens = &dens[..n];
    let l5 = &factor.sub_diagonals()[..5 * n];
    let dinv = &factor.inverse_pivots()[..n];
    let q = L::load(density);
    let c = Coeffs::<W, L> {
        dt: L::splat(k.dt),
        pred_xa: L::splat(k.pred_xa),
        pred_va: L::splat(k.pred_va),
    };

    let mut y = [L::zero(); 5];
    predict(&c, x, v, a, 0);
    for j in 0..nodes {
        if j + 1 < nodes {
            predict(&c, x, v, a, j + 1);
        }
        // Right-hand side of node j's rows into `a` (node j's old `a` is dead:
        // its predictor ran one iteration ago).
        if j == 0 {
            rhs_rows::<W, L, 6>(
                &rhs_v.first,
                &rhs_x.first,
                &x[0..6],
                &v[0..6],
                load,
                dens,
                q,
                a,
                0,
            );
        } else if j == nodes - 1 {
            let lo = 3 * (j - 1);
            rhs_rows::<W, L, 6>(
                &rhs_v.last,
                &rhs_x.last,
                &x[lo..lo + 6],
                &v[lo..lo + 6],
                load,
                dens,
                q,
                a,
                3 * j,
            );
        } else {
            let lo = 3 * (j - 1);
            rhs_rows::<W, L, 9>(
                &rhs_v.interior,
                &rhs_x.interior,
                &x[lo..lo + 9],
                &v[lo..lo + 9],
                load,
                dens,
                q,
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
                        a[c.row][l] -= c.coef * acc[l];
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
            let li: &[f64; 5] = l5[5 * i..5 * i + 5].try_into().expect("5 entries");
            let mut acc = L::load(&a[i]);
            acc = L::nmadd(L::splat(li[4]), y[4], acc);
            acc = L::nmadd(L::splat(li[3]), y[3], acc);
            acc = L::nmadd(L::splat(li[2]), y[2], acc);
            acc = L::nmadd(L::splat(li[1]), y[1], acc);
            acc = L::nmadd(L::splat(li[0]), y[0], acc);
            acc.store(&mut a[i]);
            y = [acc, y[0], y[1], y[2], y[3]];
        }
    }

    // Back substitution with Lᵀ (`L[i+m][i]` sits at `l5[5 (i+m) + m - 1]`)
    // and the corrector.
    let cx = L::splat(k.cx);
    let cv = L::splat(k.cv);
    // The five newest results in registers, `z[0] = A[i+1]`, as above.
    let mut z = [L::zero(); 5];
    for i in (0..n).rev() {
        let mut acc = L::mul(L::load(&a[i]), L::splat(dinv[i]));
        if i + 5 < n {
            acc = L::nmadd(L::splat(l5[5 * (i + 5) + 4]), z[4], acc);
            acc = L::nmadd(L::splat(l5[5 * (i + 4) + 3]), z[3], acc);
            acc = L::nmadd(L::splat(l5[5 * (i + 3) + 2]), z[2], acc);
            acc = L::nmadd(L::splat(l5[5 * (i + 2) + 1]), z[1], acc);
            acc = L::nmadd(L::splat(l5[5 * (i + 1)]), z[0], acc);
        } else {
            for m in (1..n - i).rev() {
                acc = L::nmadd(L::splat(l5[5 * (i + m) + (m - 1)]), z[m - 1], acc);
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

/// `a[row0 + k] = S + q ∫φ - C V* - K X*` for the three rows of one node, from
/// stencils with `COLS` columns (already negated) and the matching windows
/// of `X*` and `V*`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn rhs_rows<const W: usize, L: Lane<W>, const COLS: usize>(
    sv: &[[f64; COLS]; 3],
    sx: &[[f64; COLS]; 3],
    xw: &[[f64; W]],
    vw: &[[f64; W]],
    load: &[[f64; W]],
    dens: &[f64],
    q: L,
    a: &mut [[f64; W]],
    row0: usize,
) {
    let xw = &xw[..COLS];
    let vw = &vw[..COLS];
    for kk in 0..3 {
        let row = row0 + kk;
        // Separate accumulators for the two matrices and the column nodes:
        // short dependency chains, so rows overlap in the pipeline.
        let mut acc = [L::zero(); 6];
        acc[0] = L::madd(L::splat(dens[row]), q, L::load(&load[row]));
        for c in 0..COLS {
            let g = c / 3;
            acc[g] = L::madd(L::splat(sv[kk][c]), L::load(&vw[c]), acc[g]);
            acc[3 + g] = L::madd(L::splat(sx[kk][c]), L::load(&xw[c]), acc[3 + g]);
        }
        let s = L::add(
            L::add(L::add(acc[0], acc[3]), L::add(acc[1], acc[4])),
            L::add(acc[2], acc[5]),
        );
        s.store(&mut a[row]);
    }
}
