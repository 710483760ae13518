//! The step allocates nothing: counted by a global allocator around
//! thousands of steps (loads changed between steps included).

use nalgebra::Vector3;
use tube_bench::alloc::{CountingAllocator, thread_allocations};
use tube_spline::scenario::{Release, ReleaseBc};
use tube_spline::{Field, NodeDofs, TubeModel};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

#[test]
fn stepping_and_updating_loads_allocates_nothing() {
    for bc in [ReleaseBc::Pinned, ReleaseBc::Clamped] {
        let mut r = Release::new(64, bc);
        r.tip_force = Vector3::new(0.1, 0.2, 0.3);
        let mut tube = r.build().unwrap();
        let before = thread_allocations();
        for i in 0..2000 {
            tube.clear_loads();
            tube.add_point_force(3.3, Vector3::new(0.0, 0.01 * (i as f64).sin(), 0.0))
                .unwrap();
            tube.add_point_torque(12.0, Vector3::new(0.001, 0.0, 0.0))
                .unwrap();
            tube.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
            if bc == ReleaseBc::Pinned {
                let target = NodeDofs {
                    value: Vector3::new(0.0, 0.0, 1e-3 * (i as f64 * 0.01).sin()),
                    ..Default::default()
                };
                tube.prescribe(0, Field::Position, target).unwrap();
            }
            tube.step().unwrap();
            let _ = tube.position_at(7.0).unwrap();
            let _ = tube.frame_at(7.0).unwrap();
        }
        assert_eq!(
            thread_allocations() - before,
            0,
            "{bc:?}: the step path allocated"
        );
    }
    // The counter counts: building a tube allocates.
    let before = thread_allocations();
    let _t = Release::new(8, ReleaseBc::Pinned).build().unwrap();
    assert!(thread_allocations() > before);
}
