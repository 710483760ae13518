//! The curved tube against independent truths: the straight models on a
//! straight rest shape, a curved cantilever's closed-form compliance
//! (Castigliano), rigid motion without strain, energy conservation.

use super::*;
use crate::beam::{BeamMaterial, BeamTube};
use crate::geometry::along_x_frame;
use crate::{PaperTube, RestShape, Support};
use nalgebra::Rotation3;
use std::f64::consts::{FRAC_PI_2, PI};

fn beam_config(elements: usize, rest: RestShape, length: f64, radius: f64) -> BeamConfig {
    BeamConfig {
        length,
        inner_radius: 0.0,
        outer_radius: radius,
        material: BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap(),
        elements,
        rest,
        supports: vec![Support::fixed(0)],
        newmark: Newmark::average_acceleration(1e-3),
        theory: BeamTheory::Timoshenko,
    }
}

fn max_diff(a: &dyn TubeModel, b: &dyn TubeModel, field: Field) -> (f64, f64) {
    let (mut diff, mut size) = (0.0_f64, 0.0_f64);
    for j in 0..=a.spec().elements {
        let (x, y) = (
            a.node_dofs(field, j).unwrap(),
            b.node_dofs(field, j).unwrap(),
        );
        diff = diff
            .max((x.value - y.value).norm())
            .max((x.d1 - y.d1).norm());
        size = size.max(y.value.norm());
    }
    (diff, size)
}

#[test]
fn straight_rest_shape_reproduces_the_paper_model() {
    // Released from a stressed static state: 300 steps, both fields.
    let mut cfg = TubeConfig::paper_benchmark(12);
    cfg.supports = vec![Support::paper_clamp(0)];
    let mut a = CurvedTube::paper(cfg.clone()).unwrap();
    let mut b = PaperTube::new(cfg).unwrap();
    for t in [&mut a as &mut dyn TubeModel, &mut b] {
        t.add_point_force(12.0, Vector3::new(0.0, 0.2, -0.1))
            .unwrap();
        t.add_point_torque(7.0, Vector3::new(0.3, 0.1, 0.2))
            .unwrap();
    }
    a.solve_static().unwrap();
    b.solve_static().unwrap();
    for t in [&mut a as &mut dyn TubeModel, &mut b] {
        t.clear_loads();
    }
    a.recompute_acceleration().unwrap();
    b.recompute_acceleration().unwrap();
    for _ in 0..300 {
        a.step().unwrap();
        b.step().unwrap();
    }
    for field in [Field::Position, Field::Rotation] {
        let (d, size) = max_diff(&a, &b, field);
        assert!(size > 1e-3, "{field}: nothing moved");
        assert!(d < 1e-9 * size, "{field}: {d:e} of {size:e}");
    }
    let (ea, eb) = (a.energies().total(), b.energies().total());
    assert!((ea - eb).abs() < 1e-9 * eb);
}

#[test]
fn straight_rest_shape_reproduces_the_straight_beam() {
    let cfg = beam_config(10, RestShape::along_x(), 1.0, 0.01);
    let mut a = CurvedTube::beam(cfg.clone()).unwrap();
    let mut b = BeamTube::new(cfg).unwrap();
    for t in [&mut a as &mut dyn TubeModel, &mut b] {
        t.add_point_force(1.0, Vector3::new(0.0, 1e-4, 2e-4))
            .unwrap();
        t.add_point_torque(0.6, Vector3::new(1e-5, 0.0, 3e-5))
            .unwrap();
    }
    a.solve_static().unwrap();
    b.solve_static().unwrap();
    for field in [Field::Position, Field::Rotation] {
        let (d, size) = max_diff(&a, &b, field);
        assert!(d < 1e-10 * size, "static {field}: {d:e} of {size:e}");
    }
    for t in [&mut a as &mut dyn TubeModel, &mut b] {
        t.clear_loads();
    }
    a.recompute_acceleration().unwrap();
    b.recompute_acceleration().unwrap();
    for _ in 0..500 {
        a.step().unwrap();
        b.step().unwrap();
    }
    for field in [Field::Position, Field::Rotation] {
        let (d, size) = max_diff(&a, &b, field);
        assert!(d < 1e-8 * size, "dynamic {field}: {d:e} of {size:e}");
    }
}

/// Tip compliance of a quarter-circle cantilever of radius `R`, clamped at
/// `φ = 0`, in its plane, by Castigliano's theorem on
/// `U = ∫ (M²/2EI + N²/2EA + V²/2κGA) R dφ`. In the arc's start frame (it
/// starts along z and bends toward x; `p(φ) = R (1 - cos φ, 0, sin φ)`) a tip
/// force `(P_x, 0, P_z)` gives at the section `φ` the moment
/// `M_y = R (1 - sin φ) P_x - R cos φ P_z`, the normal force
/// `N = sin φ P_x + cos φ P_z` and the shear `V = cos φ P_x - sin φ P_z`, so
/// with `∫(1 - sin φ)² = 3π/4 - 2`, `∫cos² = ∫sin² = π/4`,
/// `∫(1 - sin φ) cos φ = ∫ sin φ cos φ = 1/2` over `[0, π/2]`:
///
/// `C_xx = (3π/4 - 2) R³/EI + (π/4)(R/EA + R/κGA)`,
/// `C_zz = (π/4)(R³/EI + R/EA + R/κGA)`,
/// `C_xz = -R³/2EI + R/2EA - R/2κGA`,
///
/// and the tip rotation `Θ_y = ∫ M_y/EI R dφ = R²/EI ((π/2 - 1) P_x - P_z)`.
fn castigliano(r: f64, c: &Coefficients, p: Vector3<f64>) -> (Vector3<f64>, f64) {
    let (ei, ea, kga) = (c.bend, c.axial, c.shear);
    let cxx = (0.75 * PI - 2.0) * r.powi(3) / ei + 0.25 * PI * (r / ea + r / kga);
    let czz = 0.25 * PI * (r.powi(3) / ei + r / ea + r / kga);
    let cxz = -r.powi(3) / (2.0 * ei) + r / (2.0 * ea) - r / (2.0 * kga);
    (
        Vector3::new(cxx * p.x + cxz * p.z, 0.0, cxz * p.x + czz * p.z),
        r * r / ei * ((FRAC_PI_2 - 1.0) * p.x - p.z),
    )
}

fn quarter_circle_tip(
    rest: RestShape,
    r: f64,
    radius: f64,
    nelt: usize,
    p: Vector3<f64>,
) -> (Vector3<f64>, f64, Vector3<f64>, f64) {
    let l = FRAC_PI_2 * r;
    let mut t = CurvedTube::beam(beam_config(nelt, rest, l, radius)).unwrap();
    t.add_point_force(l, p).unwrap();
    t.solve_static().unwrap();
    let (d, th) = castigliano(r, &t.coefficients, p);
    let tip = t.field_at(Field::Position, l).unwrap().value;
    let rot = t.field_at(Field::Rotation, l).unwrap().value;
    assert!(
        rot.x.abs() + rot.z.abs() < 1e-12 * th.abs(),
        "out of plane: {rot}"
    );
    (tip, rot.y, d, th)
}

#[test]
fn quarter_circle_cantilever_matches_castigliano() {
    // A stubby arc (section radius R/8) so the axial and shear terms are
    // 1 % of the bending one and the test sees them.
    let r = 2.0 / PI; // L = 1 m
    let radius = r / 8.0;
    let rest = RestShape::arc(Vector3::zeros(), Rotation3::identity(), r);
    for p in [
        Vector3::new(1e-3, 0.0, 0.0),
        Vector3::new(0.0, 0.0, 1e-3),
        Vector3::new(-2e-3, 0.0, 1e-3),
    ] {
        let mut last = f64::INFINITY;
        for nelt in [2, 4, 8, 16] {
            let (tip, rot, d, th) = quarter_circle_tip(rest.clone(), r, radius, nelt, p);
            let err = (tip - d).norm() / d.norm();
            let err_rot = (rot - th).abs() / th.abs().max(1e-300);
            if nelt >= 8 {
                assert!(err < 1e-7, "nelt {nelt} P {p}: tip {tip} vs {d}, {err:e}");
                assert!(
                    th == 0.0 || err_rot < 1e-7,
                    "nelt {nelt}: rotation {rot} vs {th}"
                );
            }
            assert!(
                err < last,
                "no convergence at nelt {nelt}: {err:e} after {last:e}"
            );
            last = err;
        }
    }
    // The same load without the axial and shear terms misses by far more
    // than the tolerance: the test sees them.
    let p = Vector3::new(0.0, 0.0, 1e-3);
    let (tip, _, d, _) = quarter_circle_tip(rest, r, radius, 16, p);
    let bending_only = 0.25 * PI * r.powi(3) * p.z / (1e6 * PI * radius.powi(4) / 4.0);
    assert!((tip.z - d.z).abs() < 1e-7 * d.z);
    assert!((bending_only - d.z).abs() > 1e-3 * d.z);
}

#[test]
fn fitted_quarter_circle_matches_castigliano() {
    // The same arc from 41 sampled points, turned and moved: the fit's
    // error, not the model's, sets the tolerance (1e-5).
    let r = 2.0 / PI;
    let turn = Rotation3::from_euler_angles(0.3, -0.5, 1.1);
    let origin = Vector3::new(0.2, -1.0, 0.5);
    let points: Vec<_> = (0..=40)
        .map(|i| {
            let phi = FRAC_PI_2 * i as f64 / 40.0;
            origin + turn * Vector3::new(r * (1.0 - phi.cos()), 0.0, r * phi.sin())
        })
        .collect();
    let rest = RestShape::fit(&points, None).unwrap();
    let l = rest.fixed_length().unwrap();
    assert!((l - 1.0).abs() < 1e-6, "{l}");
    let p_local = Vector3::new(-2e-3, 0.0, 1e-3);
    let mut t = CurvedTube::beam(beam_config(12, rest, l, r / 8.0)).unwrap();
    t.add_point_force(l, turn * p_local).unwrap();
    t.solve_static().unwrap();
    let (d, _) = castigliano(r, &t.coefficients, p_local);
    let tip = turn.inverse() * t.field_at(Field::Position, l).unwrap().value;
    assert!((tip - d).norm() < 1e-5 * d.norm(), "{tip} vs {d}");
}

#[test]
fn rigid_rotation_of_a_helix_stores_no_energy() {
    // X = ω × (p_ref - c), Θ = ω: γ = ω × t - ω × t = 0, κ = 0. The spline
    // interpolates X from its node values and derivatives, so the energy is
    // the interpolation error's (h⁶), against the O(1) of a wrong coupling
    // sign (checked with -ω).
    let rest = RestShape::helix(Vector3::new(0.1, 0.2, 0.3), along_x_frame(), 0.2, 0.15);
    let l = 3.0;
    let nelt = 48;
    let mut t = CurvedTube::beam(BeamConfig {
        supports: vec![],
        ..beam_config(nelt, rest.clone(), l, 0.01)
    })
    .unwrap();
    let (omega, c) = (
        Vector3::new(0.3, -0.2, 0.5) * 1e-3,
        Vector3::new(1.0, 0.5, -0.2),
    );
    let h = l / nelt as f64;
    let RestShape::Helix {
        curvature: kappa,
        torsion: tau,
        ..
    } = rest
    else {
        unreachable!()
    };
    let energy = |t: &mut CurvedTube, sign: f64| {
        for j in 0..=nelt {
            let s = j as f64 * h;
            let (p, tg) = (rest.position(s), rest.tangent(s));
            // t' = κ N, the principal normal at angle τ s from the
            // parallel-transport frame's x axis.
            let f = rest.frame(s);
            let d = (f * Vector3::new((tau * s).cos(), (tau * s).sin(), 0.0)) * kappa;
            let x = [
                omega.cross(&(p - c)),
                omega.cross(&tg) * h,
                omega.cross(&d) * (h * h),
            ];
            for k in 0..3 {
                for i in 0..3 {
                    t.system.x[row(j, k, i)] = [x[k][i]];
                    t.system.x[row(j, k, 3 + i)] = [if k == 0 { sign * omega[i] } else { 0.0 }];
                }
            }
        }
        t.energies().elastic_position + t.energies().elastic_rotation
    };
    let rigid = energy(&mut t, 1.0);
    let wrong = energy(&mut t, -1.0);
    assert!(wrong > 0.0);
    assert!(rigid < 1e-8 * wrong, "rigid {rigid:e} vs {wrong:e}");
}

#[test]
fn undamped_arc_conserves_energy() {
    let r = 0.5;
    let rest = RestShape::arc(Vector3::zeros(), along_x_frame(), r);
    let l = PI * r; // a half circle
    let mut t = CurvedTube::beam(beam_config(16, rest, l, 0.01)).unwrap();
    t.add_point_force(l, Vector3::new(1e-4, 2e-4, -1e-4))
        .unwrap();
    t.solve_static().unwrap();
    t.clear_loads();
    t.recompute_acceleration().unwrap();
    let e0 = t.energies().total();
    assert!(e0 > 0.0);
    for _ in 0..2000 {
        t.step().unwrap();
    }
    let e = t.energies();
    assert!(e.kinetic_position > 1e-3 * e0, "it swings");
    assert!((e.total() - e0).abs() < 1e-9 * e0, "{} vs {e0}", e.total());
}

#[test]
fn curved_shapes_are_refused_where_unsupported() {
    let rest = RestShape::arc(Vector3::zeros(), Rotation3::identity(), 1.0);
    let mut cfg = TubeConfig::paper_benchmark(4);
    cfg.rest = rest.clone();
    assert!(matches!(
        PaperTube::new(cfg.clone()),
        Err(TubeError::UnsupportedRestShape { .. })
    ));
    assert!(CurvedTube::paper(cfg).is_ok());
    let beam = beam_config(4, rest.clone(), 1.0, 0.01);
    assert!(matches!(
        BeamTube::new(beam.clone()),
        Err(TubeError::UnsupportedRestShape { .. })
    ));
    let eb = BeamConfig {
        theory: BeamTheory::EulerBernoulli,
        ..beam
    };
    assert!(CurvedTube::beam(eb).is_err());
    // A fitted curve must have the tube's length.
    let fitted = RestShape::fit(&[Vector3::zeros(), Vector3::new(0.0, 0.0, 2.0)], None).unwrap();
    assert!(CurvedTube::beam(beam_config(4, fitted, 1.0, 0.01)).is_err());
    let bad = RestShape::Helix {
        origin: Vector3::zeros(),
        frame: Rotation3::identity(),
        curvature: -1.0,
        torsion: 0.0,
    };
    assert!(CurvedTube::beam(beam_config(4, bad, 1.0, 0.01)).is_err());
}

#[test]
fn a_lumped_body_moves_the_straight_curved_tube_like_the_straight_beam() {
    // The same body (mass, and different moments across and along the
    // tangent, so the tensor's orientation matters) lumped into node 6 of
    // both models on a straight rest shape: from the same kicked state they
    // step alike (the curved tube's tensor `transverse (I - ttᵀ) + axial ttᵀ`
    // is the beam's per-axis inertia).
    let cfg = beam_config(6, RestShape::along_x(), 1.0, 0.01);
    let mut a = CurvedTube::beam(cfg.clone()).unwrap();
    let mut b = BeamTube::new(cfg).unwrap();
    let mut v = crate::DofVector::zeros(6);
    v.position[18] = [1e-3, -2e-3, 3e-3];
    v.rotation[18] = [4e-3, 5e-3, -6e-3];
    v.position[9] = [0.0, 1e-3, 0.0];
    let x = crate::DofVector::zeros(6);
    for t in [&mut a as &mut dyn TubeModel, &mut b] {
        t.add_node_inertia(6, 0.02, 3e-6, 7e-6).unwrap();
        t.set_state(&x, &v).unwrap();
    }
    for _ in 0..300 {
        a.step().unwrap();
        b.step().unwrap();
    }
    for field in [Field::Position, Field::Rotation] {
        let (d, size) = max_diff(&a, &b, field);
        assert!(d < 1e-8 * size, "{field}: {d:e} of {size:e}");
    }
    assert!(matches!(
        a.add_node_inertia(7, 1.0, 0.0, 0.0),
        Err(TubeError::NodeOutOfRange { .. })
    ));
}
