use super::BandedLdlt;
use crate::banded::SymBand;
use crate::testing::SplitMix64;
use nalgebra::{DMatrix, DVector};

/// A random SPD band: random entries in [-1, 1] inside the band, made
/// diagonally dominant by a margin that is itself random.
fn random_spd_band(rng: &mut SplitMix64, n: usize, kd: usize) -> SymBand {
    let mut a = SymBand::zeros(n, kd);
    for i in 0..n {
        for m in 1..=kd.min(i) {
            a.set(i, i - m, rng.uniform(-1.0, 1.0));
        }
    }
    for i in 0..n {
        let off: f64 = (0..n).filter(|&j| j != i).map(|j| a.get(i, j).abs()).sum();
        a.set(i, i, off + rng.uniform(0.1, 2.0));
    }
    a
}

#[test]
fn ldlt_rebuilds_a() {
    let mut rng = SplitMix64::new(7);
    for &(n, kd) in &[
        (1, 5),
        (6, 5),
        (40, 5),
        (37, 17),
        (25, 1),
        (30, 0),
        (5, 35),
        (162, 35),
        (40, 12),
    ] {
        let a = random_spd_band(&mut rng, n, kd);
        let f = BandedLdlt::factor(&a, "A").unwrap();
        let l = DMatrix::from_fn(n, n, |i, j| f.l(i, j));
        let d = DMatrix::from_diagonal(&DVector::from_column_slice(f.pivots()));
        let rebuilt = &l * d * l.transpose();
        let err = (&rebuilt - a.to_dense()).abs().max();
        assert!(err < 1e-13, "n={n} kd={kd}: |LDLᵀ - A| = {err}");
    }
}

#[test]
fn banded_solve_matches_dense_cholesky() {
    let mut rng = SplitMix64::new(11);
    for &(n, kd) in &[(3, 5), (50, 5), (200, 5), (90, 17), (120, 35)] {
        let a = random_spd_band(&mut rng, n, kd);
        let f = BandedLdlt::factor(&a, "A").unwrap();
        let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let dense = a
            .to_dense()
            .cholesky()
            .unwrap()
            .solve(&DVector::from_column_slice(&b));
        let mut x = b.clone();
        f.solve_in_place(&mut x);
        for i in 0..n {
            assert!((x[i] - dense[i]).abs() < 1e-12, "n={n} kd={kd} row {i}");
        }
    }
}

#[test]
fn interleaved_lanes_solve_each_system_independently() {
    let mut rng = SplitMix64::new(3);
    let (n, kd) = (60, 5);
    let a = random_spd_band(&mut rng, n, kd);
    let f = BandedLdlt::factor(&a, "A").unwrap();
    let mut lanes: Vec<[f64; 4]> = (0..n)
        .map(|_| {
            [
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                0.0,
                rng.uniform(-1.0, 1.0),
            ]
        })
        .collect();
    let columns: Vec<Vec<f64>> = (0..4)
        .map(|l| lanes.iter().map(|r| r[l]).collect())
        .collect();
    f.solve_lanes(&mut lanes);
    for (l, col) in columns.iter().enumerate() {
        let mut x = col.clone();
        f.solve_in_place(&mut x);
        for i in 0..n {
            assert_eq!(lanes[i][l], x[i], "lane {l} row {i}");
        }
    }
}

#[test]
fn band_matvec_matches_dense() {
    let mut rng = SplitMix64::new(5);
    let a = random_spd_band(&mut rng, 33, 5);
    let x: Vec<f64> = (0..33).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let mut y = vec![0.0; 33];
    a.mul_vec(&x, &mut y);
    let dense = a.to_dense() * DVector::from_column_slice(&x);
    for i in 0..33 {
        assert!((y[i] - dense[i]).abs() < 1e-13);
        assert!((a.row_dot(i, &x) - dense[i]).abs() < 1e-13, "row {i}");
    }
}

#[test]
fn indefinite_matrix_is_reported_not_factored() {
    let mut a = SymBand::zeros(4, 1);
    for i in 0..4 {
        a.set(i, i, 1.0);
    }
    a.set(2, 1, 2.0); // makes the 2×2 block [[1,2],[2,1]] indefinite
    let err = BandedLdlt::factor(&a, "F").unwrap_err();
    assert!(matches!(
        err,
        crate::TubeError::NotPositiveDefinite {
            matrix: "F",
            row: 2,
            ..
        }
    ));
}

#[test]
fn held_rows_become_identity_and_keep_the_rest_spd() {
    let mut rng = SplitMix64::new(9);
    let mut a = random_spd_band(&mut rng, 20, 5);
    a.hold(0);
    a.hold(7);
    let dense = a.to_dense();
    for j in 0..20 {
        assert_eq!(dense[(7, j)], if j == 7 { 1.0 } else { 0.0 });
        assert_eq!(dense[(j, 0)], if j == 0 { 1.0 } else { 0.0 });
    }
    assert!(BandedLdlt::factor(&a, "A").is_ok());
}

#[test]
fn forward_error_tracks_the_condition_number() {
    // diag(1, ε): κ = 1/ε. A well-conditioned matrix solves to ~1e-16; one
    // with κ = 1e15 loses most digits, and the check sees it.
    let mut rng = SplitMix64::new(2);
    let a = random_spd_band(&mut rng, 50, 5);
    let f = BandedLdlt::factor(&a, "A").unwrap();
    assert!(f.forward_error(&a) < 1e-13);
    // 2×2 blocks [[1, 1-δ], [1-δ, 1]]: eigenvalues δ and 2-δ, κ = 2/δ = 2e13.
    // The pivot 2δ - δ² is formed by cancellation and keeps ~3 digits.
    let n = 20;
    let delta = 1e-13;
    let mut b = SymBand::zeros(n, 1);
    for i in 0..n {
        b.set(i, i, 1.0);
        if i % 2 == 1 {
            b.set(i, i - 1, 1.0 - delta);
        }
    }
    let f = BandedLdlt::factor(&b, "B").unwrap();
    let e = f.forward_error(&b);
    assert!(e > 1e-6, "forward error {e:e} should expose κ = 2e13");
}
