//! The baselines are independent implementations of the same equations
//! (generic banded products, the paper's 9-DOF-per-node layout, dense
//! Cholesky): stepped from the same state they must agree with the core.

use nalgebra::Vector3;
use tube_bench::baseline::{BandedBaseline, DenseBaseline, Layout, core_node_value};
use tube_spline::scenario::{Release, ReleaseBc};
use tube_spline::{Field, TubeModel};

#[test]
fn baselines_agree_with_the_core_after_500_steps() {
    let mut r = Release::new(12, ReleaseBc::Pinned);
    r.tip_force = Vector3::new(0.1, 0.2, -0.3);
    r.tip_torque = Vector3::new(0.04, -0.02, 0.05);
    let mut core = r.build().unwrap();
    let mut scalar = BandedBaseline::new(Layout::Scalar, &core).unwrap();
    let mut paper = BandedBaseline::new(Layout::PaperLayout, &core).unwrap();
    let mut dense = DenseBaseline::new(&core).unwrap();
    for _ in 0..500 {
        core.step().unwrap();
        scalar.step();
        paper.step();
        dense.step();
    }
    let mut scale: f64 = 0.0;
    for field in [Field::Position, Field::Rotation] {
        for node in 0..=12 {
            let c = core_node_value(&core, field, node).unwrap();
            scale = scale.max(c.iter().fold(0.0, |m, v| m.max(v.abs())));
            for other in [
                scalar.node_value(field, node),
                paper.node_value(field, node),
                dense.node_value(field, node),
            ] {
                for k in 0..3 {
                    assert!(
                        (c[k] - other[k]).abs() < 1e-11,
                        "{field} node {node} comp {k}: {} vs {}",
                        c[k],
                        other[k]
                    );
                }
            }
        }
    }
    assert!(scale > 0.01, "the state moved");
}
