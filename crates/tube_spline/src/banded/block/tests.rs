use super::BlockLdlt;
use crate::banded::{BandedLdlt, SymBand};
use crate::error::TubeError;
use crate::testing::SplitMix64;
use nalgebra::{DMatrix, DVector};

/// A random block-tridiagonal symmetric matrix with blocks of `b` rows,
/// entries in [-1, 1], made diagonally dominant by a random margin when
/// `spd`.
fn random_block_band(rng: &mut SplitMix64, blocks: usize, b: usize, spd: bool) -> SymBand {
    let n = blocks * b;
    let mut a = SymBand::zeros(n, 2 * b - 1);
    for i in 0..n {
        for j in (i / b).saturating_sub(1) * b..i {
            a.set(i, j, rng.uniform(-1.0, 1.0));
        }
    }
    for i in 0..n {
        let off: f64 = (0..n).filter(|&j| j != i).map(|j| a.get(i, j).abs()).sum();
        let diag = if spd {
            off + rng.uniform(0.1, 2.0)
        } else {
            rng.uniform(-1.0, 1.0)
        };
        a.set(i, i, diag);
    }
    a
}

fn rebuilt<const B: usize>(f: &BlockLdlt<B>) -> DMatrix<f64> {
    let n = f.order();
    let l = DMatrix::from_fn(n, n, |i, j| f.l(i, j));
    let d = DMatrix::from_diagonal(&DVector::from_iterator(n, f.pivots()));
    &l * d * l.transpose()
}

fn rebuilds<const B: usize>(rng: &mut SplitMix64) {
    for blocks in [1, 2, 7, 17] {
        let a = random_block_band(rng, blocks, B, true);
        let mut f = BlockLdlt::<B>::default();
        f.refactor(&a, "A", false).unwrap();
        let err = (rebuilt(&f) - a.to_dense()).abs().max();
        assert!(err < 1e-13, "B={B} blocks={blocks}: |LDLᵀ - A| = {err}");
    }
}

#[test]
fn block_ldlt_rebuilds_a() {
    let mut rng = SplitMix64::new(3);
    rebuilds::<1>(&mut rng);
    rebuilds::<3>(&mut rng);
    rebuilds::<9>(&mut rng);
    rebuilds::<18>(&mut rng);
}

#[test]
fn block_ldlt_has_the_band_factors() {
    // No pivoting: L and D are unique, so both factorisations give them.
    let mut rng = SplitMix64::new(5);
    let a = random_block_band(&mut rng, 7, 9, true);
    let mut f = BlockLdlt::<9>::default();
    f.refactor(&a, "A", false).unwrap();
    let band = BandedLdlt::factor(&a, "A").unwrap();
    for (p, q) in f.pivots().zip(band.pivots()) {
        assert!((p - q).abs() < 1e-12 * q.abs(), "{p} vs {q}");
    }
    for i in 0..63 {
        for j in 0..63 {
            assert!((f.l(i, j) - band.l(i, j)).abs() < 1e-12, "L[{i}][{j}]");
        }
    }
}

#[test]
fn block_solve_matches_dense_lu() {
    let mut rng = SplitMix64::new(11);
    // Symmetric indefinite too (no pivoting: this seed's matrix has no
    // pivot near zero).
    for spd in [true, false] {
        let a = random_block_band(&mut rng, 6, 9, spd);
        let mut f = BlockLdlt::<9>::default();
        f.refactor(&a, "A", !spd).unwrap();
        if !spd {
            assert!(f.pivots().any(|p| p < 0.0), "an indefinite case");
        }
        let b: Vec<f64> = (0..54).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let dense = a
            .to_dense()
            .lu()
            .solve(&DVector::from_column_slice(&b))
            .unwrap();
        let mut x = b.clone();
        f.solve_in_place(&mut x);
        let scale = dense.amax();
        for i in 0..54 {
            assert!((x[i] - dense[i]).abs() < 1e-11 * scale, "spd={spd} row {i}");
        }
    }
}

#[test]
fn block_ldlt_refuses_a_matrix_that_is_not_positive_definite() {
    let mut rng = SplitMix64::new(13);
    let mut a = random_block_band(&mut rng, 4, 9, true);
    // Row 20 (block 2, row 2) loses its diagonal: its pivot goes negative.
    a.set(20, 20, -1.0);
    let mut f = BlockLdlt::<9>::default();
    match f.refactor(&a, "A", false) {
        Err(TubeError::NotPositiveDefinite {
            matrix: "A",
            row: 20,
            pivot,
        }) => assert!(pivot < 0.0),
        other => panic!("{other:?}"),
    }
    // Accepted as indefinite, and then it solves the system.
    f.refactor(&a, "A", true).unwrap();
    let err = (rebuilt(&f) - a.to_dense()).abs().max();
    assert!(err < 1e-12, "{err}");
}

#[test]
fn block_ldlt_refuses_an_order_that_is_not_whole_blocks() {
    let a = SymBand::zeros(20, 17);
    let err = BlockLdlt::<9>::default()
        .refactor(&a, "A", false)
        .unwrap_err();
    assert!(
        matches!(
            err,
            TubeError::LengthMismatch {
                got: 20,
                expected: 27,
                ..
            }
        ),
        "{err}"
    );
    let narrow = SymBand::zeros(27, 8);
    assert!(
        BlockLdlt::<9>::default()
            .refactor(&narrow, "A", false)
            .is_err()
    );
}
