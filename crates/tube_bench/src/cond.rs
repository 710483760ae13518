//! `tube-bench cond`: condition numbers of the step matrices `F` and `G`,
//! with the scaled DOFs the core uses (`f, h f', h² f''`) and with physical
//! derivative DOFs (`f, f', f''`, i.e. `T F T` with `T = diag(1, h, h²)`).
//!
//! Estimated by power iteration on `F` (largest eigenvalue) and on `F⁻¹`
//! through the model's own factorisation (smallest), on the free DOFs.

use serde::Serialize;
use tube_spline::{DofVector, Field, PaperTube, Result as TubeResult, TubeConfig, TubeModel};

/// Which scalar matrix: `F` (position), `G` transverse, `G` axial.
#[derive(Clone, Copy, Debug, Serialize)]
pub enum Matrix {
    F,
    GTransverse,
    GAxial,
}

impl Matrix {
    /// (field, global component) selecting the matrix for a tube along +x.
    fn selector(self) -> (Field, usize) {
        match self {
            Matrix::F => (Field::Position, 1),
            Matrix::GTransverse => (Field::Rotation, 1),
            Matrix::GAxial => (Field::Rotation, 0),
        }
    }
}

fn apply(tube: &PaperTube, m: Matrix, physical: bool, x: &[f64], y: &mut [f64], inverse: bool) {
    let (field, c) = m.selector();
    let h = tube.element_length();
    let t = |i: usize| {
        if physical {
            h.powi((i % 3) as i32)
        } else {
            1.0
        }
    };
    let mut v = DofVector::zeros(tube.spec().elements);
    for (i, (row, xi)) in v.field_mut(field).iter_mut().zip(x).enumerate() {
        row[c] = if inverse { xi / t(i) } else { xi * t(i) };
    }
    if inverse {
        // The vector has the tube's layout and finite entries by construction.
        tube.solve_tangent(&mut v)
            .expect("a finite vector of the tube's layout");
    } else {
        let mut out = DofVector::zeros(tube.spec().elements);
        tube.apply_tangent(&v, &mut out)
            .expect("a finite vector of the tube's layout");
        v = out;
    }
    for (i, (yi, row)) in y.iter_mut().zip(v.field(field)).enumerate() {
        *yi = if inverse {
            row[c] / t(i)
        } else {
            row[c] * t(i)
        };
    }
    // The held row (node 0 value) is not part of the free system.
    y[0] = 0.0;
}

fn power(tube: &PaperTube, m: Matrix, physical: bool, inverse: bool, iters: usize) -> f64 {
    let n = 3 * (tube.spec().elements + 1);
    let mut x: Vec<f64> = (0..n)
        .map(|i| {
            if i == 0 {
                0.0
            } else {
                1.0 + (i as f64 * 0.7).sin() * 0.5
            }
        })
        .collect();
    let mut y = vec![0.0; n];
    let mut lambda = 0.0;
    for _ in 0..iters {
        let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        x.iter_mut().for_each(|v| *v /= norm);
        apply(tube, m, physical, &x, &mut y, inverse);
        lambda = x.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>();
        std::mem::swap(&mut x, &mut y);
    }
    if inverse { 1.0 / lambda } else { lambda }
}

/// `[κ(F), κ(G transverse), κ(G axial)]` of a tube along +x.
pub fn estimate(tube: &PaperTube, iters: usize) -> [f64; 3] {
    [Matrix::F, Matrix::GTransverse, Matrix::GAxial]
        .map(|m| power(tube, m, false, false, iters) / power(tube, m, false, true, iters))
}

/// Condition numbers at one Nelt.
#[derive(Debug, Serialize)]
pub struct CondRow {
    pub elements: usize,
    pub matrix: Matrix,
    pub scaled: f64,
    pub physical: f64,
}

/// `κ = λ_max / λ_min` of each matrix for the benchmark tube (`Fixed` at
/// node 0, dt = 0.005) at the given Nelt.
pub fn run(elements: &[usize], iters: usize) -> TubeResult<Vec<CondRow>> {
    let mut rows = Vec::new();
    for &n in elements {
        let tube = PaperTube::new(TubeConfig::paper_benchmark(n))?;
        for m in [Matrix::F, Matrix::GTransverse, Matrix::GAxial] {
            let k = |phys| power(&tube, m, phys, false, iters) / power(&tube, m, phys, true, iters);
            rows.push(CondRow {
                elements: n,
                matrix: m,
                scaled: k(false),
                physical: k(true),
            });
        }
    }
    Ok(rows)
}

/// Markdown table.
pub fn markdown(rows: &[CondRow]) -> String {
    let mut s = String::from(
        "| Nelt | matrix | κ, scaled DOFs | κ, physical DOFs |\n|---:|---|---:|---:|\n",
    );
    for r in rows {
        s += &format!(
            "| {} | {:?} | {:.3e} | {:.3e} |\n",
            r.elements, r.matrix, r.scaled, r.physical
        );
    }
    s
}
