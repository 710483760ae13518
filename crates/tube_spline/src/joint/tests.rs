use super::*;
use crate::contact::dot_element;
use crate::spec::{Material, TubeSpec};
use crate::{Holds, Support, SupportKind};

const G: f64 = 9.81;

/// A material with mass damping `alpha` \[1/s\] (to settle).
fn damped(m: Material, alpha: f64) -> Material {
    Material {
        mass_damping: alpha,
        ..m
    }
}

/// A numerically damped Newmark (`β1 = 0.6`, `β2 = (β1 + ½)²/2`): the
/// trapezoidal rule carries the stiff modes a suddenly applied weight
/// excites undamped (`ω dt ≫ 1`), so a linear tube would never settle.
fn settling(dt: f64) -> crate::Newmark {
    crate::Newmark {
        dt,
        beta1: 0.6,
        beta2: 0.605,
    }
}

/// Step `tube` `steps` times under gravity (−y) with `joints` held.
fn run(tube: &mut dyn TubeModel, joints: &mut [Joint], steps: usize) {
    let mut solver = JointSolver::default();
    let q = Vector3::new(0.0, -G, 0.0) * tube.spec().mass_per_length();
    for _ in 0..steps {
        tube.clear_loads();
        tube.set_force_density(q).unwrap();
        let mut tubes = [JointTube::new(tube)];
        JointSolver::apply_loads(&mut tubes, joints).unwrap();
        let name = tubes[0].model.spec().model.name();
        tubes[0]
            .model
            .step()
            .unwrap_or_else(|e| panic!("{name}: {e:?}"));
        solver.resolve(&mut tubes, joints).unwrap();
    }
}

/// A propped cantilever, propped between nodes: the prop's reaction is
/// `w (6L² − 4La + a²) / (8a)` (superposition of the cantilever's
/// deflections under `w` and under the prop's force), and the joint reads
/// it.
#[test]
fn a_prop_between_nodes_carries_the_propped_cantilevers_reaction() {
    let (l, a) = (1.0, 0.7);
    // 7 elements: 0.7 m is in the middle of the fifth.
    let spec = TubeSpec::euler_bernoulli(l, 0.01, damped(Material::NYLON_12, 20.0), 7)
        .with_integrator(settling(1e-3));
    let mut tube = spec.build().unwrap();
    let p0 = tube.position_at(a).unwrap();
    let mut joints = [Joint::ball(0, a, p0)];
    run(&mut *tube, &mut joints, 3000);
    let w = G * tube.spec().mass_per_length();
    let exact = w * (6.0 * l * l - 4.0 * l * a + a * a) / (8.0 * a);
    let got = joints[0].load.force.y;
    // The quintic element cannot bend sharply inside an element at the
    // prop (the exact shear jumps there): a 1e-3 discretisation error at
    // 7 elements, and settling below that by the damping.
    assert!(
        (got - exact).abs() < 2e-3 * exact,
        "prop {got} N, exact {exact} N"
    );
    assert!((tube.position_at(a).unwrap() - p0).norm() < 1e-9);
    // Statics of the whole tube: the clamp takes the rest of the weight.
    let (clamp, _) = tube.node_load_on_support(0).unwrap();
    // (The support's reaction is the tube's load on it turned around.)
    assert!(
        (got - clamp.y - w * l).abs() < 1e-6 * w * l,
        "clamp {clamp:?}"
    );
}

/// Every model, held only by one joint between nodes and left to settle
/// under gravity: the joint carries the whole weight and (a weld) its
/// moment about the point (the statics of a free body), and the point stays
/// where held. The rods hang from a ball (their welds are refused).
#[test]
fn a_joint_between_nodes_holds_every_model_and_balances_its_weight() {
    let specs = [
        TubeSpec::euler_bernoulli(0.5, 0.004, damped(Material::NYLON_12, 20.0), 6),
        TubeSpec::beam(0.5, 0.004, damped(Material::NYLON_12, 20.0), 6),
        TubeSpec::cable(0.5, 0.004, damped(Material::NYLON_12, 20.0), 6),
        TubeSpec::kirchhoff_rod(0.5, 0.004, damped(Material::NYLON_12, 20.0), 6),
    ];
    for spec in specs {
        let name = spec.model.name();
        let rod = spec.model.is_rod();
        let spec = spec.with_supports(vec![]);
        let spec = if rod {
            spec.with_dt(2e-3)
        } else {
            spec.with_integrator(settling(2e-3))
        };
        let mut tube = spec.build().unwrap();
        let s = 0.3; // between nodes 3 and 4
        let (p0, f0) = (tube.position_at(s).unwrap(), tube.frame_at(s).unwrap());
        let mut joints = [if rod {
            Joint::ball(0, s, p0)
        } else {
            Joint::weld(0, s, p0, f0)
        }];
        // The rods swing down about the ball first.
        run(&mut *tube, &mut joints, if rod { 6000 } else { 1500 });
        let held = tube.position_at(s).unwrap();
        assert!(
            (held - p0).norm() < 1e-8,
            "{name}: moved {:e}",
            (held - p0).norm()
        );
        let (l, mu) = (tube.spec().length(), tube.spec().mass_per_length());
        let weight = G * mu * l;
        let load = joints[0].load;
        // Settled to 1e-4 of the weight (the damping's decay over the run).
        assert!(
            (load.force - Vector3::new(0.0, weight, 0.0)).norm() < 1e-4 * weight,
            "{name}: force {:?}, weight {weight}",
            load.force
        );
        if rod {
            assert_eq!(load.torque, Vector3::zeros());
            continue;
        }
        let turn = crate::geometry::rotation_vector(&(tube.frame_at(s).unwrap() * f0.inverse()));
        assert!(turn.norm() < 1e-6, "{name}: turned {:e}", turn.norm());
        // The moment of the weight about the point, by quadrature of the shape.
        let n = 2000;
        let mut moment = Vector3::zeros();
        for i in 0..n {
            let si = (i as f64 + 0.5) * l / n as f64;
            let arm = tube.position_at(si).unwrap() - p0;
            moment += arm.cross(&Vector3::new(0.0, -G * mu * l / n as f64, 0.0));
        }
        assert!(
            (load.torque + moment).norm() < 1e-3 * moment.norm(),
            "{name}: torque {:?}, moment of the weight {:?}",
            load.torque,
            moment
        );
    }
}

/// Two free cables joined between nodes, no gravity, no damping: the joint
/// conserves their total linear momentum (its rows move each tube along
/// `Jᵀ λ`, equal and opposite, and a rigid translation sees `A = M`).
#[test]
fn a_joint_between_two_tubes_conserves_their_momentum() {
    let spec = TubeSpec::beam(1.0, 0.005, Material::NYLON_12, 5).with_supports(vec![]);
    let mut a = spec.build().unwrap();
    let mut b = spec.build().unwrap();
    // b lies across a, crossing at a's 0.55 m and b's 0.35 m, both moving.
    let place_b = Isometry3::new(
        Vector3::new(0.55, -0.35, 0.0) + Vector3::new(0.0, 0.0, 0.0),
        Vector3::z() * std::f64::consts::FRAC_PI_2,
    );
    // ∫ μ v ds by 4-point Gauss per element (exact: v is quintic in s).
    let momentum = |a: &dyn TubeModel, b: &dyn TubeModel| {
        let gauss = [
            (-0.861_136_311_594_052_6, 0.347_854_845_137_453_8),
            (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
            (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
            (0.861_136_311_594_052_6, 0.347_854_845_137_453_8),
        ];
        let mut p = Vector3::zeros();
        for (m, rot) in [
            (a, Rotation3::identity()),
            (b, place_b.rotation.to_rotation_matrix()),
        ] {
            let (mu, h, n) = (
                m.spec().mass_per_length(),
                m.spec().element_length(),
                m.spec().elements,
            );
            for e in 0..n {
                for (x, w) in gauss {
                    let s = (e as f64 + 0.5 * (x + 1.0)) * h;
                    p += rot
                        * m.field_at(crate::Field::Position, s).unwrap().velocity
                        * (mu * w * h / 2.0);
                }
            }
        }
        p
    };
    let mut x = DofVector::zeros(5);
    let mut v = DofVector::zeros(5);
    for j in 0..=5 {
        v.position[3 * j] = [0.3, -0.2, 0.1];
    }
    a.set_state(&x, &v).unwrap();
    for j in 0..=5 {
        v.position[3 * j] = [-0.1, 0.0, 0.4];
        x.position[3 * j] = [0.0, 0.0, 0.0];
    }
    b.set_state(&x, &v).unwrap();
    let before = momentum(&*a, &*b);
    let mut joints = [Joint::ball_to_tube(0, 0.55, 1, 0.35)];
    let mut solver = JointSolver::default();
    for _ in 0..300 {
        a.clear_loads();
        b.clear_loads();
        let mut tubes = [
            JointTube::new(&mut *a),
            JointTube::new(&mut *b).with_placement(place_b),
        ];
        JointSolver::apply_loads(&mut tubes, &joints).unwrap();
        for t in tubes.iter_mut() {
            t.model.step().unwrap();
        }
        solver.resolve(&mut tubes, &mut joints).unwrap();
    }
    let after = momentum(&*a, &*b);
    // Round-off of the corrections through A⁻¹ (cond(A) ε per step, A
    // stiff: dt² EA/h² ≫ μ) is all that may drift.
    assert!(
        (after - before).norm() < 1e-8 * before.norm(),
        "momentum {before:?} → {after:?}"
    );
    // And the points are joined.
    let pa = a.position_at(0.55).unwrap();
    let pb = place_b * nalgebra::Point3::from(b.position_at(0.35).unwrap());
    assert!(
        (pa - pb.coords).norm() < 1e-9,
        "gap {:e}",
        (pa - pb.coords).norm()
    );
}

/// A ball joint between nodes dragged at a steady speed, clamped at the
/// other end: the point is on its target at the end of every step, in the
/// large-deformation cable and the linear beam.
#[test]
fn a_moving_target_is_followed_at_every_step() {
    for spec in [
        TubeSpec::cable(1.0, 0.004, Material::NYLON_12, 6),
        TubeSpec::beam(1.0, 0.004, Material::NYLON_12, 6),
    ] {
        let name = spec.model.name();
        let mut tube = spec.with_dt(1e-3).build().unwrap();
        let s = 0.9;
        let start = tube.position_at(s).unwrap();
        let v = Vector3::new(0.0, 0.2, 0.1);
        let mut solver = JointSolver::default();
        let mut joints = [Joint::ball(0, s, start)];
        for k in 1..=500 {
            let target = start + v * (k as f64 * 1e-3);
            joints[0].target = JointTarget::Pose {
                position: target,
                frame: Rotation3::identity(),
                velocity: v,
                angular_velocity: Vector3::zeros(),
            };
            tube.clear_loads();
            let mut tubes = [JointTube::new(&mut *tube)];
            JointSolver::apply_loads(&mut tubes, &joints).unwrap();
            tubes[0].model.step().unwrap();
            solver.resolve(&mut tubes, &mut joints).unwrap();
            let off = (tube.position_at(s).unwrap() - target).norm();
            // The beam's correction is exact; the cable's is its tangent's,
            // closed to the next step's residual (the gap squared over the
            // bending length scale).
            assert!(off < 1e-9, "{name}, step {k}: {off:e} off");
        }
    }
}

/// A bad joint is refused before anything changes.
#[test]
fn a_refused_joint_changes_nothing() {
    let spec = TubeSpec::cable(1.0, 0.004, Material::NYLON_12, 4);
    let mut tube = spec.build().unwrap();
    tube.set_force_density(Vector3::new(0.0, -1.0, 0.0))
        .unwrap();
    tube.step().unwrap();
    let before = crate::testing::fuzz::state_bits(&*tube);
    let mut solver = JointSolver::default();
    let cases = [
        Joint::ball(0, 1.5, Vector3::zeros()),
        Joint::ball(1, 0.5, Vector3::zeros()),
        Joint::ball(0, 0.5, Vector3::new(f64::NAN, 0.0, 0.0)),
        Joint::ball_to_tube(0, 0.5, 3, 0.1),
        // A rod's weld.
        Joint::weld(0, 0.3, Vector3::zeros(), Rotation3::identity()),
    ];
    // A joint between two tubes where one is a rod.
    let mut beam = TubeSpec::beam(1.0, 0.004, Material::NYLON_12, 4)
        .build()
        .unwrap();
    let mut joints = [Joint::ball_to_tube(0, 0.5, 1, 0.5)];
    let mut tubes = [JointTube::new(&mut *beam), JointTube::new(&mut *tube)];
    assert!(matches!(
        solver.resolve(&mut tubes, &mut joints),
        Err(TubeError::Unsupported { .. })
    ));
    // Any joint on the shearable rod.
    let mut rod = TubeSpec::rod(1.0, 0.004, Material::NYLON_12, 4)
        .build()
        .unwrap();
    let mut joints = [Joint::ball(0, 0.5, Vector3::zeros())];
    let mut tubes = [JointTube::new(&mut *rod)];
    assert!(matches!(
        solver.resolve(&mut tubes, &mut joints),
        Err(TubeError::Unsupported { .. })
    ));
    for case in cases {
        let mut joints = [case];
        let mut tubes = [JointTube::new(&mut *tube)];
        assert!(solver.resolve(&mut tubes, &mut joints).is_err(), "{case:?}");
        assert!(JointSolver::apply_loads(&mut tubes, &joints).is_err());
        assert_eq!(format!("{:?}", joints[0]), format!("{case:?}"));
        assert_eq!(crate::testing::fuzz::state_bits(&*tube), before);
    }
}

/// On a supported node the support holds: the joint's rows drop out and
/// it carries nothing (no load winds up against the support).
#[test]
fn a_joint_on_a_held_node_leaves_it_to_the_support() {
    let spec = TubeSpec::cable(1.0, 0.004, Material::NYLON_12, 4).with_supports(vec![Support {
        node: 0,
        kind: SupportKind::Fixed,
        holds: Holds::Both,
    }]);
    let mut tube = spec.build().unwrap();
    let mut joints = [Joint::ball(0, 0.0, Vector3::new(0.0, 0.1, 0.0))];
    let mut solver = JointSolver::default();
    let mut tubes = [JointTube::new(&mut *tube)];
    tubes[0].model.step().unwrap();
    let report = solver.resolve(&mut tubes, &mut joints).unwrap();
    assert_eq!(report.dropped, report.rows, "{report:?}");
    assert_eq!(joints[0].load, JointLoad::default());
}

/// What [`TubeModel::load_response`] claims, against a step: the same
/// step taken with a point force, a twisting or a bending torque added at
/// its end moves the end by `scale · A⁻¹ δf` and its velocity by `rate`
/// times that.
#[test]
fn every_model_answers_a_load_as_its_load_response_says() {
    let arc = crate::RestShape::arc(Vector3::zeros(), Rotation3::identity(), 0.6);
    let specs = [
        TubeSpec::paper_benchmark(6),
        TubeSpec::euler_bernoulli(0.5, 0.004, Material::NYLON_12, 6),
        TubeSpec::beam(0.5, 0.004, Material::NYLON_12, 6).with_integrator(settling(2e-3)),
        TubeSpec::beam(0.5, 0.004, Material::NYLON_12, 6).with_rest(arc),
        TubeSpec::cable(0.5, 0.004, Material::NYLON_12, 6),
        TubeSpec::rod(0.5, 0.004, Material::NYLON_12, 6),
        TubeSpec::kirchhoff_rod(0.5, 0.004, Material::NYLON_12, 6),
    ];
    for spec in specs {
        let spec = spec.with_supports(vec![]).with_dt(2e-3);
        let name = spec.model.name();
        let s = 0.3 * spec.length();
        let g = Vector3::new(0.0, -G, 0.0) * spec.mass_per_length();
        // One step under gravity, then the next with and without the load.
        let start = || {
            let mut t = spec.build().unwrap();
            t.set_force_density(g).unwrap();
            t.step().unwrap();
            t.clear_loads();
            t.set_force_density(g).unwrap();
            t
        };
        let mut free = start();
        let frame = free.frame_at(s).unwrap();
        let (tangent, across) = (frame * Vector3::z(), frame * Vector3::x());
        free.step().unwrap();
        let response = free.load_response();
        let free = JointTube::new(&mut *free);
        let held = vec![false; 6 * (spec.elements + 1)];
        // `scale · J A⁻¹ Jᵀ` of one row, scaled as the joint solver does.
        let w = |rotation: bool, dir: Vector3<f64>| {
            let row = Row {
                joint: 0,
                dir,
                rotation,
            };
            let mut jac = DofVector::zeros(spec.elements);
            let e = fill_row(&*free.model, &free.placement, s, row, 1.0, &held, &mut jac).unwrap();
            let mut col = jac.clone();
            free.model.solve_tangent(&mut col).unwrap();
            let on_axis = if rotation {
                response.torque_scale
            } else {
                response.force_scale
            };
            col.position
                .as_flattened_mut()
                .iter_mut()
                .for_each(|v| *v *= on_axis);
            col.rotation
                .as_flattened_mut()
                .iter_mut()
                .for_each(|v| *v *= response.rotation_scale);
            dot_element(&jac, &col, e)
        };
        let rel = |got: f64, want: f64| (got - want).abs() / want.abs();
        // A force across the tube.
        let f = 1e-4;
        let mut pushed = start();
        pushed.add_point_force(s, Vector3::y() * f).unwrap();
        pushed.step().unwrap();
        let moved = pushed.position_at(s).unwrap() - free.model.position_at(s).unwrap();
        let want = w(false, Vector3::y()) * f;
        // The load's response is linear to the load over the stiffness (1e-6).
        assert!(
            rel(moved.y, want) < 1e-5,
            "{name}: moved {:e}, claimed {want:e}",
            moved.y
        );
        let dv = pushed.field_at(crate::Field::Position, s).unwrap().velocity
            - free
                .model
                .field_at(crate::Field::Position, s)
                .unwrap()
                .velocity;
        assert!(
            rel(dv.y, response.position_rate * moved.y) < 1e-5,
            "{name}: velocity {:e}",
            dv.y
        );
        // Torques, about the tangent (twist) and across it (bending).
        for (dir, what) in [(tangent, "twist"), (across, "bend")] {
            let torque = 1e-7;
            let mut turned = start();
            turned.add_point_torque(s, dir * torque).unwrap();
            turned.step().unwrap();
            let turn = crate::geometry::rotation_vector(
                &(turned.frame_at(s).unwrap() * free.model.frame_at(s).unwrap().inverse()),
            );
            let want = w(true, dir) * torque;
            // The shearable rod's torque turns its director, which drags
            // the axis the rows bend through its shear stiffness: close,
            // not equal (a joint converges through it all the same).
            let tolerance = if matches!(spec.model, crate::Model::Rod(_)) && what == "bend" {
                5e-2
            } else {
                1e-3
            };
            assert!(
                rel(turn.dot(&dir), want) < tolerance,
                "{name}: {what} turned {:e}, claimed {want:e}",
                turn.dot(&dir)
            );
        }
    }
}
