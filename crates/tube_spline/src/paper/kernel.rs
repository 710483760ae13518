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
//! The `W` interleaved lanes of a row are one SIMD register; on x86-64 with
//! AVX2 and FMA the sweep is compiled for them and picked at run time.

use super::block::{Block, StepConstants};

#[inline(always)]
fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// Step `blk` by one `dt`. `dens` is the assembled `∫φ` of a unit density.
pub(crate) fn step_block<const W: usize>(
    blk: &mut Block<W>,
    k: &StepConstants,
    dens: &[f64],
    simd: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if simd {
        // SAFETY: `simd` is only true when AVX2 and FMA were detected at run time.
        unsafe { step_avx2_fma(blk, k, dens) };
        return;
    }
    let _ = simd;
    sweep::<W, false>(blk, k, dens);
}

/// Whether the CPU has what [`step_avx2_fma`] is compiled for.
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

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn step_avx2_fma<const W: usize>(blk: &mut Block<W>, k: &StepConstants, dens: &[f64]) {
    sweep::<W, true>(blk, k, dens);
}

#[inline(always)]
fn sweep<const W: usize, const FMA: bool>(blk: &mut Block<W>, k: &StepConstants, dens: &[f64]) {
    let n = blk.x.len();
    let nodes = n / 3;
    let inv_cx = 1.0 / k.cx;

    // Prescribed accelerations of held rows, from the predictor of their row.
    for h in blk.held.iter_mut() {
        let g = h.row;
        for l in 0..W {
            let xs = madd::<FMA>(
                k.pred_xa,
                blk.a[g][l],
                madd::<FMA>(k.dt, blk.v[g][l], blk.x[g][l]),
            );
            h.accel[l] = (h.target[l] - xs) * inv_cx;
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
    let q = *density;

    predict::<W, FMA>(k, x, v, a, 0);
    for j in 0..nodes {
        if j + 1 < nodes {
            predict::<W, FMA>(k, x, v, a, j + 1);
        }
        // Right-hand side of node j's rows into `a` (node j's old `a` is dead:
        // its predictor ran one iteration ago).
        if j == 0 {
            rhs_rows::<W, FMA, 6>(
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
            rhs_rows::<W, FMA, 6>(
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
            rhs_rows::<W, FMA, 9>(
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
                        a[c.row][l] = madd::<FMA>(-c.coef, acc[l], a[c.row][l]);
                    }
                }
            }
            for h in held.iter() {
                if rows.contains(&h.row) {
                    a[h.row] = h.accel;
                }
            }
        }
        // Forward substitution: y_i = r_i - Σ_m L[i][i-m] y_{i-m}; the nearest
        // term last, so the loop-carried chain is one FMA per row.
        for i in 3 * j..3 * j + 3 {
            let li = &l5[5 * i..5 * i + 5];
            let mut acc = a[i];
            if i >= 5 {
                let y = &a[i - 5..i];
                for m in (1..=5).rev() {
                    for l in 0..W {
                        acc[l] = madd::<FMA>(-li[m - 1], y[5 - m][l], acc[l]);
                    }
                }
            } else {
                for m in (1..=i).rev() {
                    for l in 0..W {
                        acc[l] = madd::<FMA>(-li[m - 1], a[i - m][l], acc[l]);
                    }
                }
            }
            a[i] = acc;
        }
    }

    // Back substitution with Lᵀ and the corrector.
    for i in (0..n).rev() {
        let mut acc = a[i];
        for l in 0..W {
            acc[l] *= dinv[i];
        }
        if i + 5 < n {
            let lt = &l5[5 * (i + 1)..5 * (i + 6)];
            let xs = &a[i + 1..i + 6];
            for m in (1..=5).rev() {
                let c = lt[5 * (m - 1) + (m - 1)];
                for l in 0..W {
                    acc[l] = madd::<FMA>(-c, xs[m - 1][l], acc[l]);
                }
            }
        } else {
            for m in (1..n - i).rev() {
                let c = l5[5 * (i + m) + (m - 1)];
                for l in 0..W {
                    acc[l] = madd::<FMA>(-c, a[i + m][l], acc[l]);
                }
            }
        }
        a[i] = acc;
        for l in 0..W {
            x[i][l] = madd::<FMA>(k.cx, acc[l], x[i][l]);
            v[i][l] = madd::<FMA>(k.cv, acc[l], v[i][l]);
        }
    }
}

/// Predictor of one node's rows, in place.
#[inline(always)]
fn predict<const W: usize, const FMA: bool>(
    k: &StepConstants,
    x: &mut [[f64; W]],
    v: &mut [[f64; W]],
    a: &[[f64; W]],
    node: usize,
) {
    for r in 3 * node..3 * node + 3 {
        for l in 0..W {
            x[r][l] = madd::<FMA>(k.pred_xa, a[r][l], madd::<FMA>(k.dt, v[r][l], x[r][l]));
            v[r][l] = madd::<FMA>(k.pred_va, a[r][l], v[r][l]);
        }
    }
}

/// `a[row0 + k] = S + q ∫φ - C V* - K X*` for the three rows of one node, from
/// stencils with `COLS` columns and the matching windows of `X*` and `V*`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn rhs_rows<const W: usize, const FMA: bool, const COLS: usize>(
    sv: &[[f64; COLS]; 3],
    sx: &[[f64; COLS]; 3],
    xw: &[[f64; W]],
    vw: &[[f64; W]],
    load: &[[f64; W]],
    dens: &[f64],
    q: [f64; W],
    a: &mut [[f64; W]],
    row0: usize,
) {
    let xw = &xw[..COLS];
    let vw = &vw[..COLS];
    for kk in 0..3 {
        let row = row0 + kk;
        // One accumulator per (matrix, column node): chains of three FMAs
        // instead of eighteen, so rows overlap in the pipeline.
        let mut acc = [[0.0; W]; 6];
        for l in 0..W {
            acc[0][l] = madd::<FMA>(dens[row], q[l], load[row][l]);
        }
        for c in 0..COLS {
            let g = c / 3;
            for l in 0..W {
                acc[g][l] = madd::<FMA>(sv[kk][c], vw[c][l], acc[g][l]);
                acc[3 + g][l] = madd::<FMA>(sx[kk][c], xw[c][l], acc[3 + g][l]);
            }
        }
        for l in 0..W {
            a[row][l] = (acc[0][l] + acc[3][l]) + (acc[1][l] + acc[4][l]) + (acc[2][l] + acc[5][l]);
        }
    }
}
