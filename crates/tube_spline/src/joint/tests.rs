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
        solver
            .resolve(&mut tubes, joints)
            .unwrap_or_else(|e| panic!("{name}: {e:?}"));
    }
}

/// One step of joined tubes (their loads already set): the joints' loads,
/// each tube's step, the joints' projection; panics naming `what`.
fn step_joined(
    tubes: &mut [JointTube],
    joints: &mut [Joint],
    solver: &mut JointSolver,
    what: &str,
) -> JointReport {
    JointSolver::apply_loads(tubes, joints).unwrap();
    for t in tubes.iter_mut() {
        t.model
            .step()
            .unwrap_or_else(|e| panic!("{what}: step: {e:?}"));
    }
    solver
        .resolve(tubes, joints)
        .unwrap_or_else(|e| panic!("{what}: resolve: {e:?}"))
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
/// where held. The rods also hang from a ball (they swing down about it).
#[test]
fn a_joint_between_nodes_holds_every_model_and_balances_its_weight() {
    let specs = [
        TubeSpec::euler_bernoulli(0.5, 0.004, damped(Material::NYLON_12, 20.0), 6),
        TubeSpec::beam(0.5, 0.004, damped(Material::NYLON_12, 20.0), 6),
        TubeSpec::cable(0.5, 0.004, damped(Material::NYLON_12, 20.0), 6),
        TubeSpec::kirchhoff_rod(0.5, 0.004, damped(Material::NYLON_12, 20.0), 6),
        TubeSpec::rod(0.5, 0.004, damped(Material::NYLON_12, 20.0), 6),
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
        let mut joints = [Joint::weld(0, s, p0, f0)];
        run(&mut *tube, &mut joints, 1500);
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
        if !rod {
            continue;
        }
        // From a ball the rod swings down about it and hangs: the ball
        // takes the weight and no moment.
        let mut tube = spec.build().unwrap();
        let mut joints = [Joint::ball(0, s, p0)];
        run(&mut *tube, &mut joints, 6000);
        let load = joints[0].load;
        assert!(
            (load.force - Vector3::new(0.0, weight, 0.0)).norm() < 1e-4 * weight,
            "{name} on a ball: force {:?}, weight {weight}",
            load.force
        );
        assert_eq!(load.torque, Vector3::zeros());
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
    ];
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
        // The rods' step ends with the stiff modes' velocity filter
        // (`rod::settle`), which the claim (and a correction through
        // `correct_state`) leaves out: their velocity answers within
        // the filter's share (docs/benchmarks.md, section 7).
        let filtered = matches!(
            spec.model,
            crate::spec::Model::Cable(_)
                | crate::spec::Model::Rod(_)
                | crate::spec::Model::KirchhoffRod(_)
        );
        assert!(
            rel(dv.y, response.position_rate * moved.y) < if filtered { 0.1 } else { 1e-5 },
            "{name}: velocity {:e}, claimed {:e}",
            dv.y,
            response.position_rate * moved.y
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
            assert!(
                rel(turn.dot(&dir), want) < 1e-5,
                "{name}: {what} turned {:e}, claimed {want:e}",
                turn.dot(&dir)
            );
        }
    }
}

/// A cable's end pulled along its axis in one game step (60 Hz) and held
/// there: the held point's load must settle to the static reaction of
/// that stretch, not alternate about it (the trapezoidal and midpoint
/// rules' period-two mode), and the step must then end on target by
/// itself (the projection closing nothing). The truth is the model's own
/// static solve under the reported force: its end lands on the target.
#[test]
fn a_pulled_end_carries_its_static_reaction_at_game_time_steps() {
    for spec in [
        TubeSpec::cable(1.0, 0.004, Material::NYLON_12, 6),
        TubeSpec::kirchhoff_rod(1.0, 0.004, Material::NYLON_12, 6),
        TubeSpec::rod(1.0, 0.004, Material::NYLON_12, 6),
    ] {
        let name = spec.model.name();
        for dt in [1.0 / 60.0, 1e-3] {
            let mut tube = spec.clone().with_dt(dt).build().unwrap();
            let start = tube.position_at(1.0).unwrap();
            let pull = Vector3::new(2e-3, 0.0, 0.0);
            let target = start + pull;
            let mut joints = [Joint::ball(0, 1.0, start)];
            let mut solver = JointSolver::default();
            let steps = (2.0 / dt) as usize;
            let mut worst_late_gap = 0.0_f64;
            let mut last = Vector3::zeros();
            let mut worst_late_change = 0.0_f64;
            for k in 0..steps {
                // The whole pull in the first step, at its mean speed.
                let velocity = if k == 0 { pull / dt } else { Vector3::zeros() };
                joints[0].target = JointTarget::Pose {
                    position: target,
                    frame: Rotation3::identity(),
                    velocity,
                    angular_velocity: Vector3::zeros(),
                };
                tube.clear_loads();
                let mut tubes = [JointTube::new(&mut *tube)];
                JointSolver::apply_loads(&mut tubes, &joints).unwrap();
                tubes[0]
                    .model
                    .step()
                    .unwrap_or_else(|e| panic!("{name} dt {dt}: step {k}: {e:?}"));
                let report = solver.resolve(&mut tubes, &mut joints).unwrap();
                let force = joints[0].load.force;
                if k >= steps / 2 {
                    worst_late_gap = worst_late_gap.max(report.gap);
                    worst_late_change = worst_late_change.max((force - last).norm());
                }
                last = force;
            }
            let force = joints[0].load.force;
            // What is left is the undamped tube's ringing after a sudden
            // pull, far below the pull: a period-two mode in the load keeps
            // a gap of the pull's order at every step, and the load
            // alternating by as much.
            assert!(
                worst_late_gap < 1e-3 * pull.norm(),
                "{name} dt {dt}: gap {worst_late_gap:e} m"
            );
            assert!(
                worst_late_change < 1e-3 * force.norm(),
                "{name} dt {dt}: load changes by {worst_late_change:e} N a step"
            );
            // The static solve under that force puts the end on target.
            let mut statics = spec.clone().with_dt(dt).build().unwrap();
            statics.clear_loads();
            statics.add_point_force(1.0, force).unwrap();
            statics.solve_static().unwrap();
            let end = statics.position_at(1.0).unwrap();
            assert!(
                (end - target).norm() < 1e-4 * pull.norm(),
                "{name} dt {dt}: static end {end:?}, held at {target:?} under {force:?} N"
            );
        }
    }
}

/// Two cantilevers side by side, 12 cm apart, their tips drawn together
/// at 0.1 m/s by a ball or a weld and then held, for every model (the
/// linear beams sagging 24 cm, far past where their rotations are small:
/// the joint must hold them as their linear equations do): nothing blows
/// up once the gap has closed, the tips stay together, and once settled each cable is in
/// static equilibrium under its weight and the joint's force (its own
/// static solve under them puts its tip where the joint holds it; by
/// symmetry, half way).
#[test]
fn two_tubes_drawn_together_tip_to_tip_hold_in_equilibrium() {
    let nylon = damped(Material::NYLON_12, 4.0);
    for spec in [
        TubeSpec::beam(1.0, 0.004, nylon, 8),
        TubeSpec::euler_bernoulli(1.0, 0.004, nylon, 8),
        TubeSpec::cable(1.0, 0.004, nylon, 8),
        TubeSpec::kirchhoff_rod(1.0, 0.004, nylon, 8),
        TubeSpec::rod(1.0, 0.004, nylon, 8),
    ] {
        let name = spec.model.name();
        for (dt, weld) in [
            (1.0 / 60.0, false),
            (1e-3, false),
            (1.0 / 60.0, true),
            (1e-3, true),
        ] {
            // The linear beams' stiff modes settle only where the rule
            // damps them.
            let spec = if spec.model.is_rod() {
                spec.clone().with_dt(dt)
            } else {
                spec.clone().with_integrator(settling(dt))
            };
            let mut a = spec.build().unwrap();
            let mut b = spec.build().unwrap();
            let apart = Vector3::new(0.0, 0.0, 0.12);
            let place_b = Isometry3::translation(apart.x, apart.y, apart.z);
            let close = 1.2;
            let mut joints = [if weld {
                Joint::weld_to_tube(0, 1.0, 1, 1.0, Rotation3::identity())
            } else {
                Joint::ball_to_tube(0, 1.0, 1, 1.0)
            }];
            let mut solver = JointSolver::default();
            let q = Vector3::new(0.0, -G, 0.0) * spec.mass_per_length();
            let steps = (10.0 / dt) as usize;
            let mut worst_held_gap = 0.0_f64;
            for k in 0..steps {
                let t = (k + 1) as f64 * dt;
                let left = (1.0 - t / close).max(0.0);
                if let JointTarget::Tube {
                    offset,
                    offset_velocity,
                    ..
                } = &mut joints[0].target
                {
                    *offset = apart * left;
                    *offset_velocity = if left > 0.0 {
                        -apart / close
                    } else {
                        Vector3::zeros()
                    };
                }
                for t in [&mut a, &mut b] {
                    t.clear_loads();
                    t.set_force_density(q).unwrap();
                }
                let mut tubes = [
                    JointTube::new(&mut *a),
                    JointTube::new(&mut *b).with_placement(place_b),
                ];
                let report = step_joined(
                    &mut tubes,
                    &mut joints,
                    &mut solver,
                    &format!("{name} dt {dt} weld {weld}, step {k}"),
                );
                if t > close + 1.0 {
                    worst_held_gap = worst_held_gap.max(report.gap);
                }
            }
            // Held: what a step leaves is the settling motion's, well
            // below a millimetre (the rods' linearised projection closes
            // the rest).
            assert!(
                worst_held_gap < 1e-4,
                "{name} dt {dt} weld {weld}: gap {worst_held_gap:e} m while held"
            );
            let tip_a = a.position_at(1.0).unwrap();
            let tip_b = place_b * nalgebra::Point3::from(b.position_at(1.0).unwrap());
            assert!(
                (tip_a - tip_b.coords).norm() < 1e-9,
                "{name} dt {dt} weld {weld}: apart"
            );
            assert!(
                (tip_a.z - apart.z / 2.0).abs() < 1e-6,
                "{name} dt {dt} weld {weld}: met at z {}",
                tip_a.z
            );
            let mut statics = spec.build().unwrap();
            statics.clear_loads();
            statics.set_force_density(q).unwrap();
            statics.add_point_force(1.0, joints[0].load.force).unwrap();
            statics
                .add_point_torque(1.0, joints[0].load.torque)
                .unwrap();
            statics.solve_static().unwrap();
            let end = statics.position_at(1.0).unwrap();
            // Settled to e^(−α t / 2) ≈ 2e-9 of the motion at the start.
            assert!(
                (end - tip_a).norm() < 1e-5,
                "{name} dt {dt} weld {weld}: static tip {end:?}, held at {tip_a:?}"
            );
        }
    }
}

/// A rod welded between nodes to a handle swung ±0.6 rad at 0.5 Hz (in
/// its plane of sag) and bobbed ±5 cm follows it at every step, then, the handle still and
/// the swing damped out, carries the statics of a free body: its weight
/// and the weight's moment about the weld.
#[test]
fn a_rods_weld_follows_a_swung_handle_and_settles_to_its_statics() {
    for spec in [
        TubeSpec::cable(0.5, 0.004, damped(Material::NYLON_12, 2.0), 6),
        TubeSpec::kirchhoff_rod(0.5, 0.004, damped(Material::NYLON_12, 2.0), 6),
        TubeSpec::rod(0.5, 0.004, damped(Material::NYLON_12, 2.0), 6),
    ] {
        let name = spec.model.name();
        for dt in [1.0 / 60.0, 1e-3] {
            let mut tube = spec
                .clone()
                .with_supports(vec![])
                .with_dt(dt)
                .build()
                .unwrap();
            let s = 0.3; // between nodes
            let (p0, f0) = (tube.position_at(s).unwrap(), tube.frame_at(s).unwrap());
            let mut joints = [Joint::weld(0, s, p0, f0)];
            let mut solver = JointSolver::default();
            let (mu, l) = (tube.spec().mass_per_length(), tube.spec().length());
            let q = Vector3::new(0.0, -G, 0.0) * mu;
            let (amplitude, omega, swing) = (0.6, std::f64::consts::PI, 4.0);
            let bob = 0.05;
            let steps = (14.0 / dt) as usize;
            let (mut worst_position, mut worst_turn) = (0.0_f64, 0.0_f64);
            let mut last = JointLoad::default();
            let mut mean = JointLoad::default();
            for k in 0..steps {
                let t = (k + 1) as f64 * dt;
                let (angle, rate, lift, speed) = if t < swing {
                    let (sin, cos) = (omega * t).sin_cos();
                    (
                        amplitude * sin,
                        amplitude * omega * cos,
                        bob * sin,
                        bob * omega * cos,
                    )
                } else {
                    (0.0, 0.0, 0.0, 0.0)
                };
                let position = p0 + Vector3::y() * lift;
                let frame = Rotation3::from_axis_angle(&Vector3::z_axis(), angle) * f0;
                joints[0].target = JointTarget::Pose {
                    position,
                    frame,
                    velocity: Vector3::y() * speed,
                    angular_velocity: Vector3::z() * rate,
                };
                tube.clear_loads();
                tube.set_force_density(q).unwrap();
                let mut tubes = [JointTube::new(&mut *tube)];
                JointSolver::apply_loads(&mut tubes, &joints).unwrap();
                tubes[0]
                    .model
                    .step()
                    .unwrap_or_else(|e| panic!("{name} dt {dt}: step {k}: {e:?}"));
                solver
                    .resolve(&mut tubes, &mut joints)
                    .unwrap_or_else(|e| panic!("{name} dt {dt}: resolve {k}: {e:?}"));
                mean = JointLoad {
                    force: 0.5 * (last.force + joints[0].load.force),
                    torque: 0.5 * (last.torque + joints[0].load.torque),
                };
                last = joints[0].load;
                if t > 0.5 && t < swing {
                    let turn = (tube.frame_at(s).unwrap().transpose() * frame).angle();
                    let moved = (tube.position_at(s).unwrap() - position).norm();
                    worst_position = worst_position.max(moved);
                    worst_turn = worst_turn.max(turn);
                }
            }
            // Held to round-off; turned to the linearised correction's
            // second order in the step's turn, (ω dt)² ≈ 1e-3 rad at 60 Hz.
            assert!(
                worst_position < 1e-12,
                "{name} dt {dt}: moved {worst_position:e} m"
            );
            let step_turn = amplitude * omega * dt;
            assert!(
                worst_turn < 2.0 * step_turn * step_turn,
                "{name} dt {dt}: turned {worst_turn:e} rad off the handle"
            );
            // At 60 Hz the midpoint rule's period-two mode of the stiff
            // axial motion, which mass damping hardly reaches (issue 22's),
            // is left over from the swing: the load alternates about its
            // statics by a few per cent of the weight, and their mean is
            // what is checked there. At 1 kHz the load itself.
            let (settled, load) = if dt > 1e-2 {
                (1e-2, mean)
            } else {
                (1e-4, joints[0].load)
            };
            let weight = G * mu * l;
            assert!(
                (load.force - Vector3::new(0.0, weight, 0.0)).norm() < settled * weight,
                "{name} dt {dt}: force {:?}, weight {weight}",
                load.force
            );
            let n = 2000;
            let mut moment = Vector3::zeros();
            for i in 0..n {
                let si = (i as f64 + 0.5) * l / n as f64;
                let arm = tube.position_at(si).unwrap() - p0;
                moment += arm.cross(&Vector3::new(0.0, -G * mu * l / n as f64, 0.0));
            }
            assert!(
                (load.torque + moment).norm() < settled * moment.norm(),
                "{name} dt {dt}: torque {:?}, moment of the weight {:?}",
                load.torque,
                moment
            );
        }
    }
}

/// Two cantilevers of `spec` (clamped at s = 0, along x) welded tip to
/// tip, the second's clamp at x = 2 pointing back, stepped `seconds` under
/// their weight: the tubes, the second's placement and the weld.
fn welded_tip_to_tip(spec: &TubeSpec, seconds: f64) -> Welded {
    welded_tip_to_tip_of(spec, spec, G, seconds)
}

/// The clamped–clamped beam [`welded_tip_to_tip`] makes of two 1 m nylon
/// tubes (r = 4 mm) under `w` \[N/m\]: its midspan sag wL⁴/384EI \[m\] and
/// midspan moment wL²/24 \[N·m\] (L = 2 m).
fn clamped_nylon_beam(w: f64) -> (f64, f64) {
    let (span, r) = (2.0_f64, 0.004_f64);
    let ei = Material::NYLON_12.youngs_modulus * std::f64::consts::PI * r.powi(4) / 4.0;
    (w * span.powi(4) / (384.0 * ei), w * span * span / 24.0)
}

/// Two welded tubes, the second's placement and the weld.
type Welded = (
    Box<dyn TubeModel>,
    Box<dyn TubeModel>,
    Isometry3<f64>,
    Joint,
);

/// [`welded_tip_to_tip`] of two specs (the same length and dt) under
/// gravity `g` \[m/s²\].
fn welded_tip_to_tip_of(spec: &TubeSpec, other: &TubeSpec, g: f64, seconds: f64) -> Welded {
    let name = format!("{} + {}", spec.model.name(), other.model.name());
    let dt = spec.integrator.dt;
    let mut a = spec.build().unwrap();
    let mut b = other.build().unwrap();
    let place_b = Isometry3::new(
        Vector3::new(2.0, 0.0, 0.0),
        Vector3::y() * std::f64::consts::PI,
    );
    let fa = a.frame_at(1.0).unwrap();
    let fb = place_b.rotation.to_rotation_matrix() * b.frame_at(1.0).unwrap();
    let mut joints = [Joint::weld_to_tube(0, 1.0, 1, 1.0, fa.inverse() * fb)];
    let mut solver = JointSolver::default();
    let q = Vector3::new(0.0, -g * spec.mass_per_length(), 0.0);
    let q_other = Vector3::new(0.0, -g * other.mass_per_length(), 0.0);
    let q_other = place_b.rotation.inverse() * q_other;
    for k in 0..(seconds / dt).round() as usize {
        a.clear_loads();
        b.clear_loads();
        a.set_force_density(q).unwrap();
        b.set_force_density(q_other).unwrap();
        let mut tubes = [
            JointTube::new(&mut *a),
            JointTube::new(&mut *b).with_placement(place_b),
        ];
        step_joined(
            &mut tubes,
            &mut joints,
            &mut solver,
            &format!("{name} dt {dt}, step {k}"),
        );
    }
    (a, b, place_b, joints[0])
}

/// A rod welded tip to tip to a linear beam (the rod takes a force as the
/// step's mean and a torque at its end, the beam both alike: an
/// unsymmetric `W`, and the two carry one load at the smaller share)
/// under a light load, deflecting a fiftieth of its radius, where
/// both are linear: the clamped–clamped beam, wL⁴/384EI and the moment
/// wL²/24 at the weld.
#[test]
fn a_rod_welded_to_a_linear_beam_is_a_clamped_beam_under_a_light_load() {
    let nylon = damped(Material::NYLON_12, 4.0);
    for (rod, beam) in [
        (
            TubeSpec::kirchhoff_rod(1.0, 0.004, nylon, 8),
            TubeSpec::euler_bernoulli(1.0, 0.004, nylon, 8),
        ),
        (
            TubeSpec::cable(1.0, 0.004, nylon, 8),
            TubeSpec::beam(1.0, 0.004, nylon, 8),
        ),
        (
            TubeSpec::rod(1.0, 0.004, nylon, 8),
            TubeSpec::beam(1.0, 0.004, nylon, 8),
        ),
    ] {
        let name = format!("{} + {}", rod.model.name(), beam.model.name());
        for dt in [1e-3, 1.0 / 60.0] {
            let g = G * 1e-3;
            let (a, b, place_b, joint) = welded_tip_to_tip_of(
                &rod.clone().with_dt(dt),
                &beam.clone().with_integrator(settling(dt)),
                g,
                8.0,
            );
            let (expected, moment) = clamped_nylon_beam(g * rod.mass_per_length());
            let tip_b = place_b * nalgebra::Point3::from(b.position_at(1.0).unwrap());
            for sag in [-a.position_at(1.0).unwrap().y, -tip_b.y] {
                // The models' own departures from the linear beam: the
                // rod's stretch under the sag, about (δ/r)² ≈ 4e-4.
                assert!(
                    (sag / expected - 1.0).abs() < 2e-3,
                    "{name} dt {dt}: sag at the weld {sag} m, wL⁴/384EI = {expected} m"
                );
            }
            assert!(
                (joint.load.torque.norm() / moment - 1.0).abs() < 2e-3,
                "{name} dt {dt}: weld moment {:?}, wL²/24 = {moment} N·m",
                joint.load.torque
            );
        }
    }
}

/// Two rods welded tip to tip are one rod clamped at both ends: their
/// shape, settled under their weight, is that rod's static solution (the
/// same nodes; the clamps' pull as the sag stretches it included).
#[test]
fn two_rods_welded_tip_to_tip_are_one_rod_clamped_at_both_ends() {
    let nylon = damped(Material::NYLON_12, 4.0);
    for (spec, whole) in [
        (
            TubeSpec::cable(1.0, 0.004, nylon, 8),
            TubeSpec::cable(2.0, 0.004, nylon, 16),
        ),
        (
            TubeSpec::kirchhoff_rod(1.0, 0.004, nylon, 8),
            TubeSpec::kirchhoff_rod(2.0, 0.004, nylon, 16),
        ),
        (
            TubeSpec::rod(1.0, 0.004, nylon, 8),
            TubeSpec::rod(2.0, 0.004, nylon, 16),
        ),
    ] {
        let name = spec.model.name();
        for dt in [1.0 / 60.0, 1e-3] {
            let q = Vector3::new(0.0, -G * spec.mass_per_length(), 0.0);
            let (a, b, place_b, _) = welded_tip_to_tip(&spec.clone().with_dt(dt), 8.0);
            let mut one = whole
                .clone()
                .with_supports(vec![Support::fixed(0), Support::fixed(16)])
                .build()
                .unwrap();
            one.set_force_density(q).unwrap();
            one.solve_static().unwrap();
            let sag = -one.position_at(1.0).unwrap().y;
            for i in 0..=8 {
                let si = i as f64 * 0.125;
                let (got, want) = (a.position_at(si).unwrap(), one.position_at(si).unwrap());
                let mirrored = place_b * nalgebra::Point3::from(b.position_at(si).unwrap());
                let want_b = one.position_at(2.0 - si).unwrap();
                // Settled to e^(−α t / 2) ≈ 1e-7 of the first motion.
                for (got, want) in [(got, want), (mirrored.coords, want_b)] {
                    assert!(
                        (got - want).norm() < 1e-5 * sag,
                        "{name} dt {dt}, s {si}: {got:?}, one rod's statics {want:?} (sag {sag})"
                    );
                }
            }
        }
    }
}

/// Two cantilevers welded tip to tip are one clamped–clamped beam of
/// twice the length: under its weight the midspan sags wL⁴/384EI and the
/// weld carries the midspan moment wL²/24 and, by symmetry, no force.
#[test]
fn two_cantilevers_welded_tip_to_tip_are_a_clamped_beam() {
    for spec in [
        TubeSpec::beam(1.0, 0.004, damped(Material::NYLON_12, 4.0), 8),
        TubeSpec::euler_bernoulli(1.0, 0.004, damped(Material::NYLON_12, 4.0), 8),
    ] {
        let name = spec.model.name();
        let w = G * spec.mass_per_length();
        // Damped for 6 s: e^(−α t / 2) ≈ 6e-6 of the first motion is left.
        let (a, _, _, joint) = welded_tip_to_tip(&spec.clone().with_dt(1e-3), 6.0);
        let sag = -a.position_at(1.0).unwrap().y;
        let (expected, moment) = clamped_nylon_beam(w);
        // Cubic elements are exact at the nodes for a uniform load; the
        // Timoshenko beam's shear adds (r/L)² ≈ 1e-5 of it.
        assert!(
            (sag / expected - 1.0).abs() < 1e-3,
            "{name}: midspan sag {sag} m, wL⁴/384EI = {expected} m"
        );
        let load = joint.load;
        assert!(
            (load.torque.norm() / moment - 1.0).abs() < 1e-3,
            "{name}: weld moment {:?}, wL²/24 = {moment} N·m",
            load.torque
        );
        assert!(
            load.force.norm() < 1e-3 * w * 2.0,
            "{name}: weld force {:?} (none by symmetry)",
            load.force
        );
    }
}

/// A wire hanging from a clamped shaft's tip by a weld, the two stepped by
/// rules that carry a step's change differently (a rod's midpoint rule
/// carries half, a damped Newmark all): the joint is one load, equal and
/// opposite, so the wire's weight reaches the clamp once (carried at each
/// tube's own share, the shaft's load drifted to twice the wire's weight;
/// the wire, free, followed wherever the shaft's point went).
#[test]
fn a_wire_hanging_from_a_shaft_puts_its_weight_on_the_shafts_clamp_once() {
    let damped = |m: Material| damped(m, 20.0);
    let shaft = TubeSpec::beam(0.3, 0.001, damped(Material::STAINLESS_STEEL), 6)
        .with_integrator(settling(1e-3));
    for wire in [
        TubeSpec::rod(0.3, 0.0004, damped(Material::NITINOL), 6),
        TubeSpec::cable(0.3, 0.0004, damped(Material::NITINOL), 6),
    ] {
        let wire = wire.with_supports(vec![]).with_dt(1e-3);
        let name = wire.model.name();
        let mut a = shaft.build().unwrap();
        let mut b = wire.build().unwrap();
        // The wire's point at 0.05 m starts on the shaft's free end.
        let place_b = Isometry3::translation(0.25, 0.0, 0.0);
        let mut joints = [Joint::weld_to_tube(0, 0.3, 1, 0.05, Rotation3::identity())];
        let mut solver = JointSolver::default();
        let weight = |t: &TubeSpec| G * t.mass_per_length() * t.length();
        for _ in 0..3000 {
            for (t, spec) in [(&mut a, &shaft), (&mut b, &wire)] {
                t.clear_loads();
                t.set_force_density(Vector3::new(0.0, -G * spec.mass_per_length(), 0.0))
                    .unwrap();
            }
            let mut tubes = [
                JointTube::new(&mut *a),
                JointTube::new(&mut *b).with_placement(place_b),
            ];
            step_joined(&mut tubes, &mut joints, &mut solver, name);
        }
        let clamp = -a.node_load_on_support(0).unwrap().0.y;
        let total = weight(&shaft) + weight(&wire);
        assert!(
            (clamp / total - 1.0).abs() < 1e-4,
            "{name}: clamp {clamp} N, weights {total} N"
        );
        // The joint holds the shaft up by the wire's weight (the load is on
        // the shaft, `joints[0].tube`).
        let on_shaft = joints[0].load.force.y;
        assert!(
            (on_shaft / weight(&wire) + 1.0).abs() < 1e-4,
            "{name}: the weld's load on the shaft {on_shaft} N, the wire's weight {} N",
            weight(&wire)
        );
    }
}
