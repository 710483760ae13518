//! The Timoshenko cantilever against its closed-form statics (polynomials
//! the quintic spline contains, so exact at any Nelt).

use super::*;
use crate::Field;

/// The peer benchmark's cantilever: L = 1 m, solid r = 1 cm, E = 1e6 Pa,
/// ν = 0.5, ρ = 1000 kg/m³, along +x, clamped (Timoshenko: values held) at s = 0.
fn cantilever(elements: usize) -> BeamTube {
    BeamTube::new(BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material: BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap(),
        elements,
        rest: RestShape::along_x(),
        supports: vec![Support::fixed(0)],
        newmark: Newmark::average_acceleration(1e-3),
    })
    .unwrap()
}

fn constants(t: &BeamTube) -> (f64, f64, f64, f64) {
    let (m, s) = (t.beam().material, t.section());
    (
        m.youngs_modulus * s.second_moment,
        s.shear_factor * m.shear_modulus * s.area,
        m.youngs_modulus * s.area,
        m.shear_modulus * s.polar_moment,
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
        t.add_gravity(Vector3::new(0.0, 0.0, -9.81e-3)).unwrap();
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
    };
    assert!(matches!(
        BeamTube::new(cfg),
        Err(TubeError::InvalidParameter {
            field: "youngs_modulus",
            ..
        })
    ));
}
