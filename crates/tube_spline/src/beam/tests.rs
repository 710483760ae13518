//! The Timoshenko cantilever against its closed-form statics (polynomials
//! the quintic spline contains, so exact at any Nelt).

use super::*;
use crate::Field;

/// The peer benchmark's cantilever: L = 1 m, solid r = 1 cm, E = 1e6 Pa,
/// ν = 0.5, ρ = 1000 kg/m³, along +x, clamped at s = 0 (Timoshenko: values
/// held; Euler-Bernoulli: value and slope).
fn cantilever_with(elements: usize, theory: BeamTheory) -> BeamTube {
    BeamTube::new(BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material: BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap(),
        elements,
        rest: RestShape::along_x(),
        supports: vec![Support::fixed(0)],
        newmark: Newmark::average_acceleration(1e-3),
        theory,
    })
    .unwrap()
}

fn cantilever(elements: usize) -> BeamTube {
    cantilever_with(elements, BeamTheory::Timoshenko)
}

fn constants(t: &BeamTube) -> (f64, f64, f64, f64) {
    let (m, s) = (t.beam().material, t.section());
    (
        m.youngs_modulus * s.second_moment,
        s.shear_factor * m.shear_modulus() * s.area,
        m.youngs_modulus * s.area,
        m.shear_modulus() * s.polar_moment,
    )
}

#[test]
fn tip_force_gives_bending_plus_shear_deflection_exactly() {
    // δ(s) = P/EI (L s²/2 - s³/6) + P s/κGA, φ(s) = P/EI (L s - s²/2).
    for nelt in [1, 2, 5, 16] {
        let mut t = cantilever(nelt);
        let p = 1e-4; // N: tip deflection ~1.7 mm, the linear regime
        t.add_point_force(1.0, Vector3::new(0.0, p, 0.0)).unwrap();
        t.solve_static().unwrap();
        let (ei, kga, _, _) = constants(&t);
        for i in 0..=10 {
            let s = i as f64 / 10.0;
            let exact = p / ei * (s * s / 2.0 - s.powi(3) / 6.0) + p * s / kga;
            let got = t.field_at(Field::Position, s).unwrap().value;
            assert!(
                (got.y - exact).abs() <= 1e-9 * (p / (3.0 * ei)),
                "nelt {nelt} s {s}: {} vs {exact}",
                got.y
            );
            assert!(got.x.abs() < 1e-15 && got.z.abs() < 1e-15);
            // Rotation about t × y = x × y = z, of angle φ(s).
            let phi = p / ei * (s - s * s / 2.0);
            let rot = t.field_at(Field::Rotation, s).unwrap().value;
            assert!(
                (rot.z - phi).abs() <= 1e-9 * (p / (2.0 * ei)),
                "nelt {nelt} s {s}: φ {} vs {phi}",
                rot.z
            );
        }
        // The shear term is really there: κGA's share of the tip deflection.
        let tip = t.node_dofs(Field::Position, nelt).unwrap().value.y;
        assert!(((tip - p / (3.0 * ei)) / (p / kga) - 1.0).abs() < 1e-6);
    }
}

#[test]
fn distributed_load_gives_the_closed_form_deflection() {
    // δ(L) = q L⁴/(8 EI) + q L²/(2 κGA) under a uniform transverse q (gravity
    // scaled down to 1e-3 g to stay linear).
    for nelt in [1, 3, 8] {
        let mut t = cantilever(nelt);
        t.set_gravity(Vector3::new(0.0, 0.0, -9.81e-3)).unwrap();
        t.solve_static().unwrap();
        let (ei, kga, _, _) = constants(&t);
        let q = -9.81e-3 * 1000.0 * t.section().area;
        let exact = q / (8.0 * ei) + q / (2.0 * kga);
        let tip = t.node_dofs(Field::Position, nelt).unwrap().value.z;
        assert!(
            (tip - exact).abs() <= 1e-9 * exact.abs(),
            "nelt {nelt}: {tip} vs {exact}"
        );
    }
}

#[test]
fn twist_and_stretch_follow_gj_and_ea() {
    let mut t = cantilever(4);
    let (_, _, ea, gj) = constants(&t);
    t.add_point_torque(1.0, Vector3::new(1e-5, 0.0, 0.0))
        .unwrap();
    t.add_point_force(1.0, Vector3::new(1e-3, 0.0, 0.0))
        .unwrap();
    t.solve_static().unwrap();
    let twist = t.node_dofs(Field::Rotation, 4).unwrap().value.x;
    let stretch = t.node_dofs(Field::Position, 4).unwrap().value.x;
    assert!((twist - 1e-5 / gj).abs() < 1e-12 * (1e-5 / gj));
    assert!((stretch - 1e-3 / ea).abs() < 1e-12 * (1e-3 / ea));
    // Pure twist and stretch: nothing bends.
    assert!(t.node_dofs(Field::Position, 4).unwrap().value.yz().norm() < 1e-18);
}

#[test]
fn a_released_beam_conserves_energy_without_damping() {
    let mut t = cantilever(8);
    t.add_point_force(1.0, Vector3::new(0.0, 1e-4, 1e-4))
        .unwrap();
    t.add_point_torque(1.0, Vector3::new(1e-6, 0.0, 0.0))
        .unwrap();
    t.solve_static().unwrap();
    t.clear_loads();
    t.recompute_acceleration().unwrap();
    let e0 = t.energies().total();
    for _ in 0..2000 {
        t.step().unwrap();
    }
    let e = t.energies().total();
    assert!(((e - e0) / e0).abs() < 1e-9, "{e0:e} -> {e:e}");
    // It moved: the tip is not where it started.
    assert!(t.node_velocity(Field::Position, 8).unwrap().value.norm() > 0.0);
}

#[test]
fn bad_material_is_a_typed_error() {
    assert!(matches!(
        BeamMaterial::from_poisson(1e6, 0.7, 1000.0),
        Err(TubeError::InvalidParameter {
            field: "poisson",
            ..
        })
    ));
    let mut m = BeamMaterial::from_poisson(1e6, 0.3, 1000.0).unwrap();
    m.youngs_modulus = -1.0;
    let cfg = BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material: m,
        elements: 4,
        rest: RestShape::along_x(),
        supports: vec![Support::fixed(0)],
        newmark: Newmark::average_acceleration(1e-3),
        theory: BeamTheory::Timoshenko,
    };
    assert!(matches!(
        BeamTube::new(cfg),
        Err(TubeError::InvalidParameter {
            field: "youngs_modulus",
            ..
        })
    ));
}

/// Frequencies of a system: the generalised eigenproblem `K φ = ω² M φ`
/// on its free DOFs, dense (nalgebra), ascending \[rad/s\].
fn frequencies<const W: usize>(sys: &LaneSystem<W>) -> Vec<f64> {
    let held: Vec<usize> = sys.held.iter().map(|h| h.0).collect();
    let free: Vec<usize> = (0..sys.mass.order())
        .filter(|i| !held.contains(i))
        .collect();
    let n = free.len();
    let m = nalgebra::DMatrix::from_fn(n, n, |i, j| sys.mass.get(free[i], free[j]));
    let k = nalgebra::DMatrix::from_fn(n, n, |i, j| sys.stiffness.get(free[i], free[j]));
    let li = m.cholesky().unwrap().l().try_inverse().unwrap();
    let c = &li * k * li.transpose();
    let mut w: Vec<f64> = ((&c + c.transpose()) * 0.5)
        .symmetric_eigen()
        .eigenvalues
        .iter()
        .map(|x| x.sqrt())
        .collect();
    w.sort_by(f64::total_cmp);
    w
}

/// The continuum Timoshenko cantilever's bending frequencies, by shooting:
/// `κGA (u'' - φ') + ρA ω² u = 0`, `EI φ'' + κGA (u' - φ) + ρI ω² φ = 0`,
/// clamped `u = φ = 0` at 0, free `κGA (u' - φ) = EI φ' = 0` at L. RK4 from
/// the clamp with the two independent starts, the free-end determinant's
/// sign changes bracketed on a fine ω grid and bisected.
fn timoshenko_frequencies(
    ei: f64,
    kga: f64,
    rho_a: f64,
    rho_i: f64,
    l: f64,
    count: usize,
) -> Vec<f64> {
    let det = |w: f64| -> f64 {
        let rhs = |y: [f64; 4]| -> [f64; 4] {
            let (u, du, p, dp) = (y[0], y[1], y[2], y[3]);
            let ddu = dp - rho_a * w * w * u / kga;
            let ddp = -(kga * (du - p) + rho_i * w * w * p) / ei;
            [du, ddu, dp, ddp]
        };
        let shoot = |y0: [f64; 4]| -> [f64; 2] {
            let steps = 4000;
            let hs = l / steps as f64;
            let mut y = y0;
            let add = |a: [f64; 4], b: [f64; 4], c: f64| {
                [
                    a[0] + c * b[0],
                    a[1] + c * b[1],
                    a[2] + c * b[2],
                    a[3] + c * b[3],
                ]
            };
            for _ in 0..steps {
                let k1 = rhs(y);
                let k2 = rhs(add(y, k1, hs / 2.0));
                let k3 = rhs(add(y, k2, hs / 2.0));
                let k4 = rhs(add(y, k3, hs));
                for i in 0..4 {
                    y[i] += hs / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
            [kga * (y[1] - y[2]), ei * y[3]]
        };
        let a = shoot([0.0, 1.0, 0.0, 0.0]);
        let b = shoot([0.0, 0.0, 0.0, 1.0]);
        a[0] * b[1] - a[1] * b[0]
    };
    let mut roots = Vec::new();
    let (mut w, dw) = (1e-3, 0.05);
    let mut prev = det(w);
    while roots.len() < count {
        let next = det(w + dw);
        if prev.signum() != next.signum() {
            let (mut lo, mut hi) = (w, w + dw);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if det(mid).signum() == det(lo).signum() {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            roots.push(0.5 * (lo + hi));
        }
        prev = next;
        w += dw;
    }
    roots
}

#[test]
fn bending_frequencies_match_the_continuum_timoshenko_cantilever() {
    let t = cantilever(10);
    let (ei, kga, _, _) = constants(&t);
    let (rho_a, rho_i) = (
        1000.0 * t.section().area,
        1000.0 * t.section().second_moment,
    );
    let exact = timoshenko_frequencies(ei, kga, rho_a, rho_i, 1.0, 3);
    // Independent sanity: slender (L/r = 100), so close below Euler-Bernoulli's
    // β_n L, the gap (shear and rotary inertia) growing with the mode.
    let eb = |b: f64| b * b * (ei / rho_a).sqrt();
    for ((w, b), tol) in exact
        .iter()
        .zip([1.875_104_07, 4.694_091_13, 7.854_757_44])
        .zip([1e-3, 5e-3, 1.5e-2])
    {
        assert!(
            *w < eb(b) && (w / eb(b) - 1.0).abs() < tol,
            "{w} vs EB {}",
            eb(b)
        );
    }
    // One band serves both bending planes (two right-hand sides), so its
    // spectrum is each plane's.
    let discrete = frequencies(&t.pairs);
    for (i, w) in exact.iter().enumerate() {
        let d = discrete[i];
        assert!((d / w - 1.0).abs() < 1e-4, "mode {}: {d} vs {w}", i + 1);
    }
}

#[test]
fn higher_bending_modes_converge_at_a_high_order() {
    // Modes 4 … 6 against the continuum (shooting above) at Nelt 3, 6, 12:
    // measured orders of the relative frequency error under halving h. For
    // degree-5 elements on second-order operators the eigenvalue error goes
    // as h^10 asymptotically; measured here 7.3 … 9.9 (pre-asymptotic on the
    // coarse steps), so every step must beat h^6.
    let t = cantilever(3);
    let (ei, kga, _, _) = constants(&t);
    let (rho_a, rho_i) = (
        1000.0 * t.section().area,
        1000.0 * t.section().second_moment,
    );
    let exact = timoshenko_frequencies(ei, kga, rho_a, rho_i, 1.0, 6);
    let errors: Vec<Vec<f64>> = [3, 6, 12]
        .iter()
        .map(|&n| {
            let d = frequencies(&cantilever(n).pairs);
            (3..6).map(|i| (d[i] / exact[i] - 1.0).abs()).collect()
        })
        .collect();
    for mode in 0..3 {
        for step in 0..2 {
            let order = (errors[step][mode] / errors[step + 1][mode]).log2();
            println!(
                "mode {}: Nelt {} → {}: order {order:.2}",
                mode + 4,
                3 << step,
                6 << step
            );
            assert!(order > 6.0, "mode {}: errors {:?}", mode + 4, errors);
        }
        // Discrete frequencies lie above the continuum's (Rayleigh-Ritz).
        assert!(frequencies(&cantilever(12).pairs)[mode + 3] > exact[mode + 3]);
    }
}

#[test]
fn torsional_frequencies_are_the_strings() {
    // GJ θ'' + ρJ ω² θ = 0, fixed-free: ω_n = (2n-1) π/(2L) √(G/ρ).
    let t = cantilever(6);
    let w = frequencies(&t.torsion);
    let g = t.beam().material.shear_modulus();
    for n in 1..=3 {
        let exact = (2 * n - 1) as f64 * std::f64::consts::PI / 2.0 * (g / 1000.0).sqrt();
        assert!(
            (w[n - 1] / exact - 1.0).abs() < 1e-8,
            "mode {n}: {} vs {exact}",
            w[n - 1]
        );
    }
}

#[test]
fn reset_and_a_new_time_step_keep_the_physics() {
    let mut t = cantilever(6);
    t.add_point_force(1.0, Vector3::new(0.0, 1e-4, 0.0))
        .unwrap();
    for _ in 0..50 {
        t.step().unwrap();
    }
    assert!(t.max_speeds().0 > 0.0);
    TubeModel::reset(&mut t).unwrap();
    assert_eq!(t.max_speeds(), (0.0, 0.0));
    let e = t.factorisation_epoch();
    TubeModel::set_newmark(&mut t, Newmark::average_acceleration(5e-4)).unwrap();
    assert_eq!(t.factorisation_epoch(), e + 1);
    // Statics do not depend on dt: still the exact tip deflection.
    t.solve_static().unwrap();
    let (ei, kga, _, _) = constants(&t);
    let tip = t.node_dofs(Field::Position, 6).unwrap().value.y;
    assert!((tip - (1e-4 / (3.0 * ei) + 1e-4 / kga)).abs() < 1e-9 * tip);
}

#[test]
fn rayleigh_damping_decays_each_mode_at_its_own_rate() {
    // C = α M + β K keeps the discrete modes uncoupled: the torsion's mode 2,
    // started from rest at amplitude q₀, follows the damped oscillator
    // q'' + (α + β ω²) q' + ω² q = 0 exactly (up to the trapezoidal rule's
    // O((ω dt)²) phase error, ~1e-4 here).
    let mut material = BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap();
    material.mass_damping = 0.3;
    material.stiffness_damping = 2e-3;
    let mut t = BeamTube::new(BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material,
        elements: 6,
        rest: RestShape::along_x(),
        supports: vec![Support::fixed(0)],
        newmark: Newmark::average_acceleration(1e-4),
        theory: BeamTheory::Timoshenko,
    })
    .unwrap();
    // The discrete mode, M-normalised: φ = L⁻ᵀ e_j with M = L Lᵀ.
    let held: Vec<usize> = t.torsion.held.iter().map(|h| h.0).collect();
    let free: Vec<usize> = (0..t.torsion.mass.order())
        .filter(|i| !held.contains(i))
        .collect();
    let n = free.len();
    let m = nalgebra::DMatrix::from_fn(n, n, |i, j| t.torsion.mass.get(free[i], free[j]));
    let k = nalgebra::DMatrix::from_fn(n, n, |i, j| t.torsion.stiffness.get(free[i], free[j]));
    let li = m.clone().cholesky().unwrap().l().try_inverse().unwrap();
    let c = &li * &k * li.transpose();
    let eig = ((&c + c.transpose()) * 0.5).symmetric_eigen();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let j = order[1];
    let w = eig.eigenvalues[j].sqrt();
    let phi = li.transpose() * eig.eigenvectors.column(j);
    let q0 = 1e-3;
    for (r, &row) in free.iter().enumerate() {
        t.torsion.x[row] = [q0 * phi[r]];
    }
    t.recompute_acceleration().unwrap();
    let amplitude = |t: &BeamTube| {
        let x = nalgebra::DVector::from_fn(n, |r, _| t.torsion.x[free[r]][0]);
        (phi.transpose() * &m * x)[0]
    };
    let rate = material.mass_damping + material.stiffness_damping * w * w;
    let wd = (w * w - rate * rate / 4.0).sqrt();
    let mut worst: f64 = 0.0;
    for step in 1..=2000 {
        t.step().unwrap();
        if step % 100 == 0 {
            let time = step as f64 * 1e-4;
            let exact = q0
                * (-rate * time / 2.0).exp()
                * ((wd * time).cos() + rate / (2.0 * wd) * (wd * time).sin());
            worst = worst.max((amplitude(&t) - exact).abs() / q0);
        }
    }
    assert!(
        worst < 1e-3,
        "mode amplitude off by {worst:e} of q0 (rate {rate}, ω {w})"
    );
    assert!((-rate * 0.2 / 2.0).exp() < 0.3, "the test damps noticeably");
}

#[test]
fn setting_a_density_replaces_the_previous_one_in_both_models() {
    // The TubeModel contract: set_force_density sets, it does not add.
    let q1 = Vector3::new(0.0, 3e-4, 0.0);
    let q2 = Vector3::new(0.0, 0.0, -2e-4);
    let mut beam = cantilever(4);
    beam.set_force_density(q1).unwrap();
    beam.set_force_density(q2).unwrap();
    beam.solve_static().unwrap();
    let mut fresh = cantilever(4);
    fresh.set_force_density(q2).unwrap();
    fresh.solve_static().unwrap();
    let (a, b) = (
        beam.node_dofs(Field::Position, 4).unwrap().value,
        fresh.node_dofs(Field::Position, 4).unwrap().value,
    );
    assert!((a - b).norm() < 1e-12 * b.norm() && b.norm() > 0.0);
    let mut paper = crate::PaperTube::new(crate::TubeConfig::paper_benchmark(4)).unwrap();
    paper.set_force_density(q1).unwrap();
    paper.set_force_density(q2).unwrap();
    paper.solve_static().unwrap();
    let mut paper2 = crate::PaperTube::new(crate::TubeConfig::paper_benchmark(4)).unwrap();
    paper2.set_force_density(q2).unwrap();
    paper2.solve_static().unwrap();
    assert_eq!(
        paper.node_dofs(Field::Position, 4).unwrap(),
        paper2.node_dofs(Field::Position, 4).unwrap()
    );
}

fn euler_bernoulli(elements: usize) -> BeamTube {
    cantilever_with(elements, BeamTheory::EulerBernoulli)
}

#[test]
fn euler_bernoulli_tip_force_and_tip_moment_are_exact() {
    // Tip force: δ = P/EI (L s²/2 - s³/6), slope φ = P/EI (L s - s²/2), no
    // shear term. Tip moment M: pure bending, δ = M s²/(2 EI), φ = M s/EI.
    for nelt in [1, 3, 8] {
        let mut t = euler_bernoulli(nelt);
        let (ei, _, _, _) = constants(&t);
        let p = 1e-4;
        t.add_point_force(1.0, Vector3::new(0.0, p, 0.0)).unwrap();
        t.solve_static().unwrap();
        for i in 0..=8 {
            let s = i as f64 / 8.0;
            let d = t.field_at(Field::Position, s).unwrap().value.y;
            let phi = t.field_at(Field::Rotation, s).unwrap().value.z;
            let (de, pe) = (
                p / ei * (s * s / 2.0 - s.powi(3) / 6.0),
                p / ei * (s - s * s / 2.0),
            );
            assert!(
                (d - de).abs() <= 1e-9 * p / (3.0 * ei),
                "nelt {nelt} s {s}: {d} vs {de}"
            );
            assert!(
                (phi - pe).abs() <= 1e-9 * p / (2.0 * ei),
                "nelt {nelt} s {s}: φ {phi} vs {pe}"
            );
        }
        // The clamp holds value and slope.
        let n0 = t.node_dofs(Field::Position, 0).unwrap();
        assert_eq!((n0.value.y, n0.d1.y), (0.0, 0.0));
        assert_eq!(t.node_dofs(Field::Rotation, 0).unwrap().value.z, 0.0);
        // The nodal rotation is the nodal slope.
        let tip = t.node_dofs(Field::Rotation, nelt).unwrap().value.z;
        assert!((tip - p / (2.0 * ei)).abs() < 1e-9 * p / (2.0 * ei));

        let mut m = euler_bernoulli(nelt);
        let moment = 1e-5; // about global z: bends +x towards +y
        m.add_point_torque(1.0, Vector3::new(0.0, 0.0, moment))
            .unwrap();
        m.solve_static().unwrap();
        for i in 0..=8 {
            let s = i as f64 / 8.0;
            let d = m.field_at(Field::Position, s).unwrap().value.y;
            assert!(
                (d - moment * s * s / (2.0 * ei)).abs() <= 1e-9 * moment / (2.0 * ei),
                "moment, s {s}: {d}"
            );
        }
    }
}

#[test]
fn euler_bernoulli_frequencies_are_the_classic_beta_l() {
    // ω_n = (β_n L)² √(EI / (ρ A L⁴)), β_n L = 1.8751, 4.6941, 7.8548.
    let t = euler_bernoulli(10);
    let (ei, _, _, _) = constants(&t);
    let rho_a = 1000.0 * t.section().area;
    let w = frequencies(&t.pairs);
    for (n, b) in [1.875_104_068_7, 4.694_091_132_9, 7.854_757_438_2]
        .into_iter()
        .enumerate()
    {
        let exact = b * b * (ei / rho_a).sqrt();
        assert!(
            (w[n] / exact - 1.0).abs() < 1e-6,
            "mode {}: {} vs {exact}",
            n + 1,
            w[n]
        );
    }
}

#[test]
fn a_body_lumped_at_the_free_end_sets_the_first_axial_frequency() {
    // Axial motion of a Fixed beam is a string (c = √(E/ρ)); a rigid body of
    // mass m_b at its free end makes the first mode sin(β s/L) with
    // β tan β = m_tube/m_body, ω = β c/L. Released from that shape, the tip
    // crosses zero at (k + ½) π/ω: the measured ω matches within Newmark's
    // period error (ω dt)²/12 (3.3e-5 here) plus the spatial error, and the
    // trapezoidal rule's own frequency to 1e-6, for body-to-tube mass
    // ratios 1e-3, 1 and 1e3; undamped, the energy never grows over 10⁴ steps.
    use crate::DofVector;
    let c = (1e6_f64 / 1000.0).sqrt();
    for ratio in [1e-3, 1.0, 1e3] {
        let mut cfg = crate::testing::peer_cantilever(8, RestShape::along_x());
        let r = &cfg;
        let tube_mass = 1000.0 * std::f64::consts::PI * r.outer_radius * r.outer_radius * r.length;
        let beta = crate::testing::end_mass_beta(1.0 / ratio);
        let omega = beta * c / r.length;
        let dt = (0.02 / omega).min(1e-3);
        cfg.newmark = Newmark::average_acceleration(dt);
        let mut beam = BeamTube::new(cfg).unwrap();
        beam.add_node_inertia(8, ratio * tube_mass, 0.0, 0.0)
            .unwrap();
        // Axial displacement 1e-4 sin(β s/L) (rows: value, h d/ds, h² d²/ds²).
        let (h, amp) = (1.0 / 8.0, 1e-4);
        let mut x = DofVector::zeros(8);
        for j in 0..=8 {
            let s = j as f64 * h;
            let k = beta; // L = 1 m
            x.position[3 * j] = [amp * (k * s).sin(), 0.0, 0.0];
            x.position[3 * j + 1] = [amp * k * (k * s).cos() * h, 0.0, 0.0];
            x.position[3 * j + 2] = [-amp * k * k * (k * s).sin() * h * h, 0.0, 0.0];
        }
        beam.set_state(&x, &DofVector::zeros(8)).unwrap();
        let e0 = beam.total_energy();
        let (mut prev, mut t_prev) = (beam.node_dofs(Field::Position, 8).unwrap().value.x, 0.0);
        let mut crossings = Vec::new();
        let mut steps = 0;
        while crossings.len() < 4 && steps < 200_000 {
            beam.step().unwrap();
            steps += 1;
            let now = beam.node_dofs(Field::Position, 8).unwrap().value.x;
            let t = beam.time();
            if prev.signum() != now.signum() && now != 0.0 {
                crossings.push(t_prev + (t - t_prev) * prev / (prev - now));
            }
            if steps <= 10_000 {
                assert!(
                    beam.total_energy() <= e0 * (1.0 + 1e-9),
                    "ratio {ratio}: energy grew"
                );
            }
            (prev, t_prev) = (now, t);
        }
        let half_periods: Vec<f64> = crossings.windows(2).map(|w| w[1] - w[0]).collect();
        let measured =
            std::f64::consts::PI / (half_periods.iter().sum::<f64>() / half_periods.len() as f64);
        let tolerance = (omega * dt).powi(2) / 12.0 + 1e-6;
        assert!(
            ((measured - omega) / omega).abs() < tolerance,
            "ratio {ratio}: ω {measured} vs {omega} (β {beta})"
        );
        // Sharper: the trapezoidal rule's own frequency for ω, (2/dt) atan(ω dt/2),
        // leaves only the spatial and zero-crossing errors.
        let discrete = 2.0 / dt * (omega * dt / 2.0).atan();
        eprintln!(
            "body/tube {ratio}: β {beta:.6}, ω {omega:.6} rad/s, measured {:+.1e} from ω, {:+.1e} from the trapezoidal ω",
            (measured - omega) / omega,
            (measured - discrete) / discrete
        );
        assert!(
            ((measured - discrete) / discrete).abs() < 1e-6,
            "ratio {ratio}"
        );
    }
}

#[test]
fn bad_node_inertia_is_a_typed_error() {
    let mut beam = BeamTube::new(crate::testing::peer_cantilever(4, RestShape::along_x())).unwrap();
    assert!(matches!(
        beam.add_node_inertia(5, 1.0, 0.0, 0.0),
        Err(TubeError::NodeOutOfRange { .. })
    ));
    assert!(matches!(
        beam.add_node_inertia(4, f64::NAN, 0.0, 0.0),
        Err(TubeError::NonFinite { .. })
    ));
    assert!(matches!(
        beam.add_node_inertia(4, -1.0, 0.0, 0.0),
        Err(TubeError::InvalidParameter { .. })
    ));
    let epoch = beam.factorisation_epoch();
    beam.add_node_inertia(4, 0.5, 1e-4, 1e-4).unwrap();
    assert_eq!(beam.factorisation_epoch(), epoch + 1);
    let mut cfg = crate::testing::peer_cantilever(4, RestShape::along_x());
    cfg.theory = BeamTheory::EulerBernoulli;
    let mut eb = BeamTube::new(cfg).unwrap();
    assert!(matches!(
        eb.add_node_inertia(4, 1.0, 1e-4, 0.0),
        Err(TubeError::InvalidParameter {
            field: "transverse",
            ..
        })
    ));
    eb.add_node_inertia(4, 1.0, 0.0, 1e-4).unwrap();
}

#[test]
fn the_support_load_is_the_held_rows_of_the_residual() {
    // The allocation-free per-row version against the full residual.
    for theory in [BeamTheory::Timoshenko, BeamTheory::EulerBernoulli] {
        let mut cfg = crate::testing::peer_cantilever(6, RestShape::along_x());
        cfg.theory = theory;
        let mut beam = BeamTube::new(cfg).unwrap();
        beam.add_point_force(1.0, Vector3::new(1e-3, -2e-3, 3e-3))
            .unwrap();
        beam.add_point_torque(0.5, Vector3::new(1e-4, 2e-4, -1e-4))
            .unwrap();
        for _ in 0..20 {
            beam.step().unwrap();
        }
        let mut r = crate::DofVector::zeros(6);
        beam.residual(&mut r);
        let (f, t) = beam.node_load_on_support(0).unwrap();
        assert!(
            (f - Vector3::from(r.position[0])).norm() <= 1e-12 * (1.0 + f.norm()),
            "{theory:?}"
        );
        assert!(
            (t - Vector3::from(r.rotation[0])).norm() <= 1e-12 * (1.0 + t.norm()),
            "{theory:?}"
        );
    }
}

#[test]
fn a_step_that_would_leave_any_system_non_finite_fails_and_changes_nothing() {
    // An infinite load in the torsion system alone (which the last-row check
    // of the bending system never saw), in both Newmark forms: the step
    // fails as diverged and none of the three systems moved.
    for newmark in [
        Newmark::average_acceleration(1e-3),
        Newmark {
            dt: 1e-3,
            beta1: 0.6,
            beta2: 0.7,
        },
    ] {
        let mut beam = cantilever(8);
        TubeModel::set_newmark(&mut beam, newmark).unwrap();
        beam.set_gravity(Vector3::new(0.0, -9.81, 0.0)).unwrap();
        beam.step().unwrap();
        let bits = |b: &BeamTube| -> Vec<u64> {
            let mut out: Vec<u64> = Vec::new();
            out.extend(
                b.pairs
                    .x
                    .iter()
                    .chain(&b.pairs.v)
                    .flatten()
                    .map(|v| v.to_bits()),
            );
            out.extend(
                b.axial
                    .x
                    .iter()
                    .chain(&b.axial.v)
                    .flatten()
                    .map(|v| v.to_bits()),
            );
            out.extend(
                b.torsion
                    .x
                    .iter()
                    .chain(&b.torsion.v)
                    .flatten()
                    .map(|v| v.to_bits()),
            );
            out.push(b.steps);
            out
        };
        let before = bits(&beam);
        beam.torsion.load[10] = [f64::INFINITY];
        assert!(matches!(beam.step(), Err(TubeError::Diverged { .. })));
        assert_eq!(bits(&beam), before, "{newmark:?}");
    }
}
