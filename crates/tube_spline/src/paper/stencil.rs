//! Assembled matrices of a uniform mesh as node stencils.
//!
//! On a uniform mesh every interior node's three rows of an assembled scalar
//! matrix are the same 3×9 stencil (nodes `j-1, j, j+1`); the first and last
//! node have their own 3×6. Storing the stencil instead of the band keeps
//! the coefficients in L1 for the whole sweep and costs no memory per node.

use crate::banded::SymBand;

/// Rows of an assembled matrix around one node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct NodeStencil {
    /// The element matrix it was assembled from (scaled).
    pub element: [[f64; 6]; 6],
    /// Node 0: columns of nodes 0, 1.
    pub first: [[f64; 6]; 3],
    /// Interior nodes: columns of nodes `j-1, j, j+1`.
    pub interior: [[f64; 9]; 3],
    /// Node `Nelt`: columns of nodes `Nelt-1, Nelt`.
    pub last: [[f64; 6]; 3],
}

impl NodeStencil {
    /// Assemble from an element matrix times `scale`.
    pub fn from_element(e: &[[f64; 6]; 6], scale: f64) -> Self {
        let mut element = [[0.0; 6]; 6];
        for a in 0..6 {
            for b in 0..6 {
                element[a][b] = e[a][b] * scale;
            }
        }
        let e = &element;
        let mut first = [[0.0; 6]; 3];
        let mut interior = [[0.0; 9]; 3];
        let mut last = [[0.0; 6]; 3];
        for k in 0..3 {
            for c in 0..6 {
                first[k][c] = e[k][c];
                last[k][c] = e[3 + k][c];
            }
            for c in 0..3 {
                interior[k][c] = e[3 + k][c];
                interior[k][3 + c] = e[3 + k][3 + c] + e[k][c];
                interior[k][6 + c] = e[k][3 + c];
            }
        }
        Self {
            element,
            first,
            interior,
            last,
        }
    }

    /// Entry `(i, j)` of the matrix assembled over `nelt` elements.
    pub fn entry(&self, nelt: usize, i: usize, j: usize) -> f64 {
        let (ni, nj) = (i / 3, j / 3);
        if ni.abs_diff(nj) > 1 {
            return 0.0;
        }
        let mut sum = 0.0;
        for e in [ni.wrapping_sub(1), ni] {
            if e >= nelt || nj < e || nj > e + 1 {
                continue;
            }
            sum += self.element[(ni - e) * 3 + i % 3][(nj - e) * 3 + j % 3];
        }
        sum
    }

    /// Add `scale` times the assembled matrix to `band` (half-bandwidth ≥ 5).
    pub fn add_to(&self, nelt: usize, scale: f64, band: &mut SymBand) {
        let n = 3 * (nelt + 1);
        for i in 0..n {
            for j in i.saturating_sub(5)..=i {
                let v = self.entry(nelt, i, j);
                if v != 0.0 {
                    band.add(i, j, scale * v);
                }
            }
        }
    }

    /// Row `3j + k` of `A x` for `W` interleaved vectors of `nodes` nodes.
    #[inline]
    fn row_times<const W: usize>(
        &self,
        x: &[[f64; W]],
        nodes: usize,
        j: usize,
        k: usize,
    ) -> [f64; W] {
        let mut acc = [0.0; W];
        let (cols, lo): (&[f64], usize) = if j == 0 {
            (&self.first[k], 0)
        } else if j == nodes - 1 {
            (&self.last[k], 3 * (j - 1))
        } else {
            (&self.interior[k], 3 * (j - 1))
        };
        for (c, a) in cols.iter().enumerate() {
            for l in 0..W {
                acc[l] += a * x[lo + c][l];
            }
        }
        acc
    }

    /// `y = A x` for `W` interleaved vectors (not the hot path: energies,
    /// residuals, initial accelerations).
    pub fn apply<const W: usize>(&self, x: &[[f64; W]], y: &mut [[f64; W]]) {
        let nodes = x.len() / 3;
        for j in 0..nodes {
            for k in 0..3 {
                y[3 * j + k] = self.row_times(x, nodes, j, k);
            }
        }
    }

    /// `Σ_l w_l x_lᵀ A x_l`, allocation-free (the energy guard's check).
    ///
    /// By symmetry, node by node: `x_jᵀ D_j x_j + 2 x_jᵀ U x_{j+1}` with
    /// `D_j` the node's diagonal 3×3 block and `U` the coupling to the next
    /// node: 15 products per lane and node instead of the 27 of `xᵀ (A x)`.
    pub fn quadratic<const W: usize>(&self, x: &[[f64; W]], w: [f64; W]) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            #[target_feature(enable = "avx2,fma")]
            fn avx2_fma<const W: usize>(s: &NodeStencil, x: &[[f64; W]], w: [f64; W]) -> f64 {
                s.quadratic_lanes(x, w)
            }
            // SAFETY: the features were detected just above.
            return unsafe { avx2_fma(self, x, w) };
        }
        self.quadratic_lanes(x, w)
    }

    #[inline(always)]
    fn quadratic_lanes<const W: usize>(&self, x: &[[f64; W]], w: [f64; W]) -> f64 {
        let nodes = x.len() / 3;
        if nodes < 2 {
            return 0.0;
        }
        let mut acc = [0.0; W];
        let mut node = |j: usize, diag: [[f64; 3]; 3], up: Option<[[f64; 3]; 3]>| {
            let xj = &x[3 * j..3 * j + 3];
            for k in 0..3 {
                // Diagonal block: the lower triangle twice, the diagonal once.
                let mut row = [0.0; W];
                for c in 0..k {
                    for l in 0..W {
                        row[l] += 2.0 * diag[k][c] * xj[c][l];
                    }
                }
                for l in 0..W {
                    row[l] += diag[k][k] * xj[k][l];
                }
                if let Some(up) = up {
                    let xn = &x[3 * j + 3..3 * j + 6];
                    for c in 0..3 {
                        for l in 0..W {
                            row[l] += 2.0 * up[k][c] * xn[c][l];
                        }
                    }
                }
                for l in 0..W {
                    acc[l] += xj[k][l] * row[l];
                }
            }
        };
        let block = |rows: &[[f64; 9]; 3], at: usize| {
            let mut b = [[0.0; 3]; 3];
            for k in 0..3 {
                b[k].copy_from_slice(&rows[k][at..at + 3]);
            }
            b
        };
        let pad = |r: &[[f64; 6]; 3]| {
            r.map(|row| std::array::from_fn(|c| row.get(c).copied().unwrap_or(0.0)))
        };
        let (first, last) = (pad(&self.first), pad(&self.last));
        node(0, block(&first, 0), Some(block(&first, 3)));
        let (diag, up) = (block(&self.interior, 3), block(&self.interior, 6));
        for j in 1..nodes - 1 {
            node(j, diag, Some(up));
        }
        node(nodes - 1, block(&last, 3), None);
        (0..W).map(|l| w[l] * acc[l]).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::element::ReferenceElement;
    use crate::testing::SplitMix64;

    #[test]
    fn stencil_product_matches_the_assembled_band() {
        let e = ReferenceElement::new();
        for nelt in [1, 2, 5] {
            let st = NodeStencil::from_element(&e.stiffness, 0.7);
            let n = 3 * (nelt + 1);
            // Assemble element by element, independently of the stencil.
            let mut band = SymBand::zeros(n, 5);
            for el in 0..nelt {
                for a in 0..6 {
                    for b in 0..=a {
                        band.add(3 * el + a, 3 * el + b, 0.7 * e.stiffness[a][b]);
                    }
                }
            }
            let mut rng = SplitMix64::new(nelt as u64);
            let x: Vec<[f64; 2]> = (0..n)
                .map(|_| [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)])
                .collect();
            let mut y = vec![[0.0; 2]; n];
            let mut yb = vec![[0.0; 2]; n];
            st.apply(&x, &mut y);
            band.mul_lanes(&x, &mut yb);
            // The symmetric quadratic form against `xᵀ (A x)` from the band.
            let w = [0.3, 1.7];
            let dense: f64 = (0..n)
                .map(|i| (0..2).map(|l| w[l] * x[i][l] * yb[i][l]).sum::<f64>())
                .sum();
            let q = st.quadratic(&x, w);
            assert!(
                (q - dense).abs() < 1e-13 * (1.0 + dense.abs()),
                "{q} vs {dense}"
            );
            for i in 0..n {
                for l in 0..2 {
                    assert!((y[i][l] - yb[i][l]).abs() < 1e-13);
                }
                for j in 0..n {
                    assert!((st.entry(nelt, i, j) - band.get(i, j)).abs() < 1e-14);
                }
            }
        }
    }
}
