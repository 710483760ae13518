//! Feeding and pulling back against tubes built at the final length.

use super::*;
use crate::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube};
use crate::{Newmark, PaperTube, RestShape, TubeConfig, TubeParams};

/// A steel wire (E = 2e11 Pa, ρ = 7800 kg/m³, r = 1 cm), `length` m in
/// `elements` elements, stiffness-damped near critically for its first mode
/// (ω₁ ≈ 89 rad/s at 1 m; stiffness damping leaves rigid motion undamped).
fn wire(length: f64, elements: usize, supports: Vec<Support>) -> BeamTube {
    let mut material = BeamMaterial::from_poisson(2e11, 0.3, 7800.0).unwrap();
    material.stiffness_damping = 0.02;
    let mut b = BeamTube::new(BeamConfig {
        length,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material,
        elements,
        rest: RestShape::along_x(),
        supports,
        newmark: Newmark::average_acceleration(1e-3),
        theory: BeamTheory::Timoshenko,
    })
    .unwrap();
    b.set_gravity(Vector3::new(0.0, 0.0, -9.81)).unwrap();
    b
}

/// The settled static shape of a tube clamped at the entry: positions of
/// the nodes at `s` (reference) and of the fed tube at `offset + s`.
fn max_position_gap(fed: &dyn TubeModel, offset: f64, reference: &dyn TubeModel) -> f64 {
    let n = reference.spec().elements;
    let h = reference.spec().element_length();
    (0..=n)
        .map(|k| {
            let s = k as f64 * h;
            (fed.position_at(offset + s).unwrap() - reference.position_at(s).unwrap()).norm()
        })
        .fold(0.0, f64::max)
}

/// Feed `tube` from its current length to `to` [m] at `speed` [m/s] (with a
/// twist going to `twist`), then let it settle for `settle` [s]; returns
/// the largest step of any node [m].
fn feed(
    tube: &mut dyn TubeModel,
    insertion: &mut Insertion,
    to: f64,
    speed: f64,
    twist: f64,
    settle: f64,
) -> f64 {
    let dt = tube.spec().integrator.dt;
    let n = tube.spec().elements;
    let h = tube.spec().element_length();
    let nodes = |t: &dyn TubeModel| -> Vec<Vector3<f64>> {
        (0..=n)
            .map(|j| t.position_at(j as f64 * h).unwrap())
            .collect()
    };
    let (from, twist0) = (insertion.inserted(), insertion.twist());
    let steps = ((to - from).abs() / (speed * dt)).round() as usize;
    let mut worst = 0.0_f64;
    let mut before = nodes(tube);
    for k in 1..=steps + (settle / dt) as usize {
        let f = (k as f64 / steps as f64).min(1.0);
        insertion
            .set(tube, from + (to - from) * f, twist0 + (twist - twist0) * f)
            .unwrap();
        tube.step().unwrap();
        let after = nodes(tube);
        for (a, b) in after.iter().zip(&before) {
            worst = worst.max((a - b).norm());
        }
        before = after;
    }
    worst
}

#[test]
fn a_wire_fed_from_half_to_full_length_rests_like_one_built_at_full_length() {
    // Under gravity across the feed: fed from 0.5 m to 1 m past the entry at
    // 0.25 m/s while twisting by 1 rad, then settled, the wire's nodes are
    // where a 1 m wire clamped at the entry rests (static solve), to 1e-6 L:
    // what is left of the damped transient. Pulled back to 0.5 m, the part
    // inside rests like a 0.5 m wire. No node moves by more than the feed
    // per step plus 1e-6 L in any step (the sag changes by 2 mm over the
    // whole feed: that motion adds 1e-8 m a step).
    let (length, n, speed) = (1.0, 16, 0.25);
    let dt = 1e-3;
    let mut tube = wire(length, n, Vec::new());
    let mut insertion = Insertion::new(&mut tube, 0.5, 0.0).unwrap();
    assert_eq!(insertion.outside_nodes(), 9);
    // Settle at half length first.
    let settle_half = feed(&mut tube, &mut insertion, 0.5, speed, 0.0, 0.5);
    assert!(settle_half < 1e-3, "{settle_half}");
    let worst_in = feed(&mut tube, &mut insertion, 1.0, speed, 1.0, 1.0);
    assert_eq!(insertion.outside_nodes(), 1);
    let mut full = wire(length, n, vec![Support::paper_clamp(0)]);
    full.solve_static().unwrap();
    let gap = max_position_gap(&tube, 0.0, &full);
    let sag = full.position_at(length).unwrap().z;
    eprintln!("fed in: gap {gap:e} m (sag {sag:e} m), largest step {worst_in:e} m");
    assert!(gap < 1e-6 * length, "{gap:e}");
    // The twist is the entry's: the tip's rotation about the axis is 1 rad.
    let tip = tube.node_dofs(Field::Rotation, n).unwrap().value;
    assert!((tip.x - 1.0).abs() < 1e-6, "{tip:?}");
    let worst_out = feed(&mut tube, &mut insertion, 0.5, speed, 1.0, 1.0);
    let mut half = wire(0.5, n / 2, vec![Support::paper_clamp(0)]);
    half.solve_static().unwrap();
    let gap = max_position_gap(&tube, 0.5, &half);
    eprintln!("pulled back: gap {gap:e} m, largest step {worst_out:e} m");
    assert!(gap < 1e-6 * length, "{gap:e}");
    for worst in [worst_in, worst_out] {
        assert!(
            worst <= speed * dt + 1e-6 * length,
            "a node jumped {worst:e} m"
        );
    }
}

#[test]
fn the_papers_tube_fed_in_rests_like_one_built_at_full_length() {
    // The paper's model (its axis a string under tension k̂, damped by m̂),
    // the Table 1 tube under a transverse load density (it sags by 3 m: the
    // model is linear), fed from 6 m to
    // 12 m past the entry, settled, it rests where the 12 m tube clamped at
    // the entry does; pulled back to 6 m, like the 6 m one.
    // m̂ = 0.6: about critical for the first mode (ω₁ = (π/2) c/L = 0.38 rad/s).
    let params = TubeParams {
        damping: 0.6,
        ..TubeParams::paper_benchmark()
    };
    let make = |length: f64, elements: usize, supports: Vec<Support>| {
        let mut t = PaperTube::new(TubeConfig {
            params: TubeParams { length, ..params },
            elements,
            rest: RestShape::along_x(),
            supports,
            newmark: Newmark::average_acceleration(0.01),
        })
        .unwrap();
        t.set_force_density(Vector3::new(0.0, 0.05, 0.0)).unwrap();
        t
    };
    let mut tube = make(12.0, 16, Vec::new());
    let mut insertion = Insertion::new(&mut tube, 6.0, 0.0).unwrap();
    feed(&mut tube, &mut insertion, 12.0, 1.0, 0.0, 60.0);
    let mut full = make(12.0, 16, vec![Support::paper_clamp(0)]);
    full.solve_static().unwrap();
    let gap = max_position_gap(&tube, 0.0, &full);
    eprintln!(
        "paper, fed in: gap {gap:e} m (tip {:e} m)",
        full.position_at(12.0).unwrap().y
    );
    assert!(gap < 1e-6 * 12.0, "{gap:e}");
    feed(&mut tube, &mut insertion, 6.0, 1.0, 0.0, 60.0);
    let mut half = make(6.0, 8, vec![Support::paper_clamp(0)]);
    half.solve_static().unwrap();
    let gap = max_position_gap(&tube, 6.0, &half);
    eprintln!("paper, pulled back: gap {gap:e} m");
    assert!(gap < 1e-6 * 12.0, "{gap:e}");
}

#[test]
fn a_soft_rod_fed_in_and_pulled_back_rests_like_rods_built_at_those_lengths() {
    // The large-deformation rods, Cosserat, Kirchhoff and the real-time
    // cable (E = 1e8 Pa: the tip sags by 0.39 m, far outside the linear
    // models), under gravity: fed from 0.5 m to 1 m and settled, it rests
    // like a 1 m rod clamped at the entry (the rod's static solve); pulled
    // back to 0.5 m, like a 0.5 m one.
    for (theory, options) in [
        (BeamTheory::Timoshenko, crate::RodOptions::default()),
        (BeamTheory::EulerBernoulli, crate::RodOptions::default()),
        (BeamTheory::EulerBernoulli, crate::RodOptions::real_time()),
    ] {
        fed_rod_rests_like_built_ones(theory, options);
    }
}

fn fed_rod_rests_like_built_ones(theory: BeamTheory, options: crate::RodOptions) {
    let rod = |length: f64, elements: usize, supports: Vec<Support>| {
        let mut material = BeamMaterial::from_poisson(1e8, 0.3, 1000.0).unwrap();
        material.mass_damping = 10.0; // about critical (ω₁ ≈ 5.6 rad/s)
        let config = BeamConfig {
            length,
            inner_radius: 0.0,
            outer_radius: 0.01,
            material,
            elements,
            rest: RestShape::along_x(),
            supports,
            newmark: Newmark::average_acceleration(2e-3),
            theory,
        };
        let mut r = crate::RodTube::with_options(config, options).unwrap();
        r.set_gravity(Vector3::new(0.0, 0.0, -9.81)).unwrap();
        r
    };
    let n = 8;
    let mut tube = rod(1.0, n, Vec::new());
    let mut insertion = Insertion::new(&mut tube, 0.5, 0.0).unwrap();
    feed(&mut tube, &mut insertion, 1.0, 0.25, 0.0, 3.0);
    let mut full = rod(1.0, n, vec![Support::paper_clamp(0)]);
    full.solve_static().unwrap();
    let gap = max_position_gap(&tube, 0.0, &full);
    let sag = full.position_at(1.0).unwrap().z;
    eprintln!(
        "{theory:?} rod ({:?}), fed in: gap {gap:e} m (sag {sag:e} m)",
        options.bending
    );
    assert!(sag < -0.3, "the rod should sag far: {sag}");
    assert!(gap < 1e-6, "{gap:e}");
    feed(&mut tube, &mut insertion, 0.5, 0.25, 0.0, 8.0);
    let mut half = rod(0.5, n / 2, vec![Support::paper_clamp(0)]);
    half.solve_static().unwrap();
    let gap = max_position_gap(&tube, 0.5, &half);
    eprintln!(
        "{theory:?} rod ({:?}), pulled back: gap {gap:e} m",
        options.bending
    );
    assert!(gap < 1e-6, "{gap:e}");
}

#[test]
fn bad_insertions_are_typed_errors() {
    let mut tube = wire(1.0, 8, Vec::new());
    for bad in [0.0, -0.1, 1.01, f64::NAN] {
        assert!(matches!(
            Insertion::new(&mut tube, bad, 0.0),
            Err(TubeError::InvalidParameter {
                field: "inserted",
                ..
            })
        ));
    }
    assert!(matches!(
        Insertion::new(&mut tube, 0.5, f64::INFINITY),
        Err(TubeError::NonFinite { field: "twist" })
    ));
    let mut feed = Insertion::new(&mut tube, 0.5, 0.0).unwrap();
    assert!(feed.set(&mut tube, 2.0, 0.0).is_err());
    assert_eq!(feed.inserted(), 0.5, "a rejected feed changes nothing");
    let mut curved = crate::CurvedTube::paper(TubeConfig {
        rest: RestShape::arc(Vector3::zeros(), crate::geometry::along_x_frame(), 8.0),
        ..TubeConfig::paper_benchmark(8)
    })
    .unwrap();
    assert!(matches!(
        Insertion::new(&mut curved, 6.0, 0.0),
        Err(TubeError::UnsupportedRestShape { .. })
    ));
}

#[test]
fn every_model_keeps_its_state_through_new_supports_and_holds_new_nodes_where_they_are() {
    // Swinging under gravity, each model gets a second clamp at node 4 in
    // mid-motion: nothing moves at the change, and node 4 then stays put
    // while the rest keeps moving; dropping the clamp again frees it.
    let beam_cfg = |supports| BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material: BeamMaterial::from_poisson(1e8, 0.3, 1000.0).unwrap(),
        elements: 8,
        rest: RestShape::along_x(),
        supports,
        newmark: Newmark::average_acceleration(1e-3),
        theory: BeamTheory::Timoshenko,
    };
    let clamp = vec![Support::fixed(0)];
    let mut models: Vec<Box<dyn TubeModel>> = vec![
        Box::new(PaperTube::new(TubeConfig::paper_benchmark(8)).unwrap()),
        Box::new(BeamTube::new(beam_cfg(clamp.clone())).unwrap()),
        Box::new(crate::CurvedTube::beam(beam_cfg(clamp.clone())).unwrap()),
        Box::new(crate::RodTube::new(beam_cfg(clamp.clone())).unwrap()),
    ];
    for m in models.iter_mut() {
        m.set_gravity(Vector3::new(0.0, 0.0, -9.81)).unwrap();
        for _ in 0..30 {
            m.step().unwrap();
        }
        let before: Vec<_> = (0..=8)
            .map(|j| m.node_dofs(Field::Position, j).unwrap())
            .collect();
        m.set_supports(vec![Support::fixed(0), Support::paper_clamp(4)])
            .unwrap();
        let after: Vec<_> = (0..=8)
            .map(|j| m.node_dofs(Field::Position, j).unwrap())
            .collect();
        assert_eq!(before, after, "the change moved something");
        for _ in 0..30 {
            m.step().unwrap();
        }
        let held = m.node_dofs(Field::Position, 4).unwrap().value;
        let tip = m.node_dofs(Field::Position, 8).unwrap().value;
        assert!(
            (held - before[4].value).norm() < 1e-12,
            "node 4 moved: {held:?}"
        );
        assert!(
            (tip - before[8].value).norm() > 1e-6,
            "the tip should keep moving"
        );
        m.set_supports(vec![Support::fixed(0)]).unwrap();
        for _ in 0..30 {
            m.step().unwrap();
        }
        let freed = m.node_dofs(Field::Position, 4).unwrap().value;
        assert!((freed - held).norm() > 1e-9, "node 4 should move again");
    }
}

#[test]
fn a_soft_catheter_fed_fast_at_64_hz_never_fails_a_step() {
    // A regression: the rod's Newton failed every step once the held part
    // moved 4.7 mm a step (0.3 m/s at 64 Hz) with two free elements past
    // the entry, and halving the step did not help, because each half
    // step jumped the held rows all the way. Now a halved step moves them
    // part of the way. A 1.6 m catheter (3 mm across, E = 3e7 Pa) fed from
    // 0.15 m to 1.2 m and pulled back to 0.4 m at 0.3 m/s, under gravity:
    // every step succeeds, and the feed ends where it was sent.
    let mut material = BeamMaterial::from_poisson(3e7, 0.45, 1100.0).unwrap();
    material.mass_damping = 1.5;
    let dt = 1.0 / 64.0;
    let mut rod = crate::RodTube::new(BeamConfig {
        length: 1.6,
        inner_radius: 0.001,
        outer_radius: 0.0015,
        material,
        elements: 24,
        rest: RestShape::along_x(),
        supports: vec![Support::fixed(0)],
        newmark: Newmark::average_acceleration(dt),
        theory: BeamTheory::Timoshenko,
    })
    .unwrap();
    rod.set_gravity(Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let mut insertion = Insertion::new(&mut rod, 0.15, 0.0).unwrap();
    let mut lowest = 0.0_f64;
    for (target, steps) in [(1.2, 4 * 64), (0.4, 3 * 64)] {
        for k in 0..steps {
            let now = insertion.inserted();
            let next = now + (target - now).clamp(-0.3 * dt, 0.3 * dt);
            insertion.set(&mut rod, next, 0.0).unwrap();
            rod.step()
                .unwrap_or_else(|e| panic!("feeding to {target} m, step {k}: {e}"));
            lowest = lowest.min(rod.position_at(1.6).unwrap().z);
        }
        assert!((insertion.inserted() - target).abs() < 1e-12);
    }
    assert!(lowest < -0.3, "fed in, the catheter droops: {lowest}");
}
