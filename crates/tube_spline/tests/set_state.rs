//! `TubeModel::set_state` on every model: what is set reads back through
//! `node_dofs`/`node_velocity`, and bad states are typed errors.

use nalgebra::Vector3;
use tube_spline::beam::BeamTube;
use tube_spline::geometry::along_x_frame;
use tube_spline::{
    CurvedTube, DofVector, Field, PaperTube, RestShape, TubeConfig, TubeError, TubeModel,
};

fn models() -> Vec<Box<dyn TubeModel>> {
    let beam = |rest| tube_spline::testing::peer_cantilever(6, rest);
    vec![
        Box::new(PaperTube::new(TubeConfig::paper_benchmark(6)).unwrap()),
        Box::new(BeamTube::new(beam(RestShape::along_x())).unwrap()),
        Box::new(
            CurvedTube::beam(beam(RestShape::arc(Vector3::zeros(), along_x_frame(), 0.7))).unwrap(),
        ),
    ]
}

fn state(n: usize, scale: f64) -> DofVector {
    let mut d = DofVector::zeros(n);
    for (i, r) in d.position.iter_mut().enumerate() {
        *r = [
            0.1 * scale * i as f64,
            -0.2 * scale,
            0.05 * scale * (i as f64).sin(),
        ];
    }
    for (i, r) in d.rotation.iter_mut().enumerate() {
        *r = [
            0.01 * scale * (i as f64).cos(),
            0.02 * scale,
            -0.03 * scale * i as f64,
        ];
    }
    d
}

#[test]
fn a_set_state_reads_back_and_bad_states_are_typed() {
    for mut m in models() {
        let n = m.spec().elements;
        let h = m.spec().element_length();
        let (x, v) = (state(n, 1e-3), state(n, 2e-3));
        m.set_state(&x, &v).unwrap();
        assert_eq!(m.steps(), 0);
        for j in 0..=n {
            for (field, rows) in [
                (Field::Position, &x.position),
                (Field::Rotation, &x.rotation),
            ] {
                let d = m.node_dofs(field, j).unwrap();
                let want = [rows[3 * j], rows[3 * j + 1], rows[3 * j + 2]];
                let got = [d.value, d.d1 * h, d.d2 * h * h];
                for k in 0..3 {
                    assert!(
                        (got[k] - Vector3::from(want[k])).norm() < 1e-15,
                        "{field} node {j} row {k}"
                    );
                }
            }
            let dv = m.node_velocity(Field::Position, j).unwrap();
            assert!((dv.value - Vector3::from(v.position[3 * j])).norm() < 1e-15);
        }
        let mut short = x.clone();
        short.position.pop();
        assert!(matches!(
            m.set_state(&short, &v),
            Err(TubeError::LengthMismatch { .. })
        ));
        let mut nan = x.clone();
        nan.rotation[2][1] = f64::NAN;
        assert!(matches!(
            m.set_state(&nan, &v),
            Err(TubeError::NonFinite { .. })
        ));
    }
}
