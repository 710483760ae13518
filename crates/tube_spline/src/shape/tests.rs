//! Shapes against independent truths: round trips through every model, a
//! rope hanging between posts against the heavy elastica, coils and bends
//! far from the rest shape against their closed forms, bad input.

use super::*;
use crate::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube};
use crate::exact::heavy_elastica::{HeavyElastica, catenary};
use crate::geometry::along_x_frame;
use crate::testing::fuzz::snapshot;
use crate::{
    CurvedTube, Field, Newmark, PaperTube, RodOptions, RodRigidities, RodTube, Support, TubeConfig,
    TubeModel,
};
use std::f64::consts::PI;

const G: f64 = 9.81;

fn beam(theory: BeamTheory, elements: usize, length: f64) -> BeamConfig {
    BeamConfig {
        length,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material: BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap(),
        elements,
        rest: RestShape::along_x(),
        supports: vec![Support::fixed(0)],
        newmark: Newmark::average_acceleration(1.0 / 60.0),
        theory,
    }
}

/// The three rods: Cosserat, Kirchhoff, the real-time cable.
fn rods(elements: usize, length: f64) -> Vec<(&'static str, RodTube)> {
    vec![
        (
            "Cosserat",
            RodTube::new(beam(BeamTheory::Timoshenko, elements, length)).unwrap(),
        ),
        (
            "Kirchhoff",
            RodTube::new(beam(BeamTheory::EulerBernoulli, elements, length)).unwrap(),
        ),
        (
            "cable",
            RodTube::with_options(
                beam(BeamTheory::EulerBernoulli, elements, length),
                RodOptions::real_time(),
            )
            .unwrap(),
        ),
    ]
}

/// Every linear model, on a 1 m tube clamped at s = 0.
fn linear_models(elements: usize) -> Vec<(&'static str, Box<dyn TubeModel>)> {
    let mut paper = TubeConfig::paper_benchmark(elements);
    paper.params.length = 1.0;
    paper.params.stiffness = 50.0;
    paper.params.twist_stiffness = 0.5;
    paper.params.density = 1000.0;
    paper.params.outer_radius = 0.01;
    paper.params.inner_radius = 0.0;
    paper.params.damping = 0.0;
    let mut arc = beam(BeamTheory::Timoshenko, elements, 1.0);
    arc.rest = RestShape::arc(Vector3::zeros(), along_x_frame(), 1.0);
    vec![
        ("Paper", Box::new(PaperTube::new(paper).unwrap())),
        (
            "Timoshenko",
            Box::new(BeamTube::new(beam(BeamTheory::Timoshenko, elements, 1.0)).unwrap()),
        ),
        (
            "EulerBernoulli",
            Box::new(BeamTube::new(beam(BeamTheory::EulerBernoulli, elements, 1.0)).unwrap()),
        ),
        ("Curved", Box::new(CurvedTube::beam(arc).unwrap())),
    ]
}

/// Node DOFs and velocities of both fields (the rods' director rates are
/// compared through their shapes' spin instead: see the round trip).
fn dofs(m: &dyn TubeModel, rotation_velocity: bool) -> Vec<f64> {
    let mut out = Vec::new();
    for field in [Field::Position, Field::Rotation] {
        for j in 0..=m.spec().elements {
            let mut ds = vec![m.node_dofs(field, j).unwrap()];
            if field == Field::Position || rotation_velocity {
                ds.push(m.node_velocity(field, j).unwrap());
            }
            for d in ds {
                out.extend(d.value.iter().chain(d.d1.iter()).chain(d.d2.iter()));
            }
        }
    }
    out
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn shape_values(s: &TubeShape) -> Vec<f64> {
    let k = s.knots();
    let mut out: Vec<f64> = k.twist.as_flattened().to_vec();
    let mut add = |rows: &[Knot3]| {
        out.extend(
            rows.iter()
                .flat_map(|r| r.iter().flat_map(|v| v.iter().copied())),
        )
    };
    add(&k.axis);
    if let Some(d) = &k.director {
        add(d);
    }
    if let Some(v) = &k.velocity {
        add(&v.axis);
        add(&v.spin);
    }
    out
}

/// Bend the rod under gravity (clamped) and let it move a few steps.
fn moving(m: &mut dyn TubeModel, steps: usize) {
    m.set_gravity(Vector3::new(0.0, -G, 0.0)).unwrap();
    m.add_point_torque(m.spec().length(), Vector3::new(1e-4, 0.0, 0.0))
        .unwrap();
    for _ in 0..steps {
        m.step().unwrap();
    }
}

#[test]
fn setting_a_models_own_shape_changes_nothing_but_round_off() {
    for (name, mut m) in linear_models(8) {
        moving(m.as_mut(), 5);
        let before = dofs(m.as_ref(), true);
        let shape = m.shape().unwrap();
        m.set_shape(&shape).unwrap();
        let after = dofs(m.as_ref(), true);
        let scale = before.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let d = max_diff(&before, &after);
        println!("{name}: round trip {d:e} of {scale:e}");
        assert!(d <= 1e-12 * scale, "{name}: {d:e}");
        assert_eq!((m.time(), m.steps()), (0.0, 0));
    }
    for (name, mut rod) in rods(8, 1.0) {
        moving(&mut rod, 20);
        let (before, s0) = (dofs(&rod, false), rod.shape().unwrap());
        rod.set_shape(&s0).unwrap();
        let (after, s1) = (dofs(&rod, false), rod.shape().unwrap());
        let scale = before.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let d = max_diff(&before, &after);
        let ds = max_diff(&shape_values(&s0), &shape_values(&s1));
        println!("{name}: round trip {d:e} of {scale:e}, shape {ds:e}");
        assert!(d <= 1e-12 * scale && ds <= 1e-11, "{name}: {d:e} {ds:e}");
    }
}

/// Largest position \[m\] and frame differences between two poses at 101 points.
fn pose_gap(a: &TubeShape, b: &TubeShape) -> (f64, f64) {
    let l = a.length();
    (0..=100).fold((0.0_f64, 0.0_f64), |(p, f), i| {
        let s = l * i as f64 / 100.0;
        let dp = (a.position(s).unwrap() - b.position(s).unwrap()).norm();
        let df = (a.frame(s).unwrap().matrix() - b.frame(s).unwrap().matrix()).amax();
        (p.max(dp), f.max(df))
    })
}

#[test]
fn a_shape_set_on_a_finer_model_reads_back_to_the_interpolation_error() {
    // The rods hang under their own weight from a clamp (a large
    // deflection), read at 8 elements and set on 16: the finer spline
    // interpolates the coarse one's nodal data, so the poses agree to the
    // quintic interpolation error, O(h⁶) of the shape's derivatives.
    // 16 nodes nest the 8 (a quintic is its Hermite data at both ends of
    // any sub-interval: exact, to round-off); 13 do not: their
    // interpolation error must stay below the coarse rod's own
    // discretisation error (its gap to the rod of 32 elements).
    for fine_n in [16, 13] {
        let fine: Vec<_> = rods(fine_n, 1.0);
        let converged = rods(32, 1.0);
        for (((name, mut coarse), (_, mut fine)), (_, mut best)) in
            rods(8, 1.0).into_iter().zip(fine).zip(converged)
        {
            coarse.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
            coarse.solve_static().unwrap();
            best.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
            best.solve_static().unwrap();
            let (ep, ef) = pose_gap(&coarse.shape().unwrap(), &best.shape().unwrap());
            let (tol, ftol) = if fine_n == 16 {
                (1e-12, 1e-11)
            } else {
                (ep, ef)
            };
            let shape = coarse.shape().unwrap();
            fine.set_shape(&shape).unwrap();
            let (dp, df) = pose_gap(&shape, &fine.shape().unwrap());
            let sag = -coarse.position_at(1.0).unwrap().z;
            println!(
                "{name}: 8 → {fine_n} elements: position {dp:e} m, frame {df:e} (tip sag {sag} m; \
                 8 against 32 elements: {ep:e} m, {ef:e})"
            );
            assert!(sag > 0.5, "{name}: a large deflection");
            assert!(dp < tol && df < ftol, "{name}: {dp:e} {df:e}");
        }
    }
    for ((name, mut coarse), (_, mut fine)) in linear_models(8).into_iter().zip(linear_models(16)) {
        moving(coarse.as_mut(), 5);
        let shape = coarse.shape().unwrap();
        fine.set_shape(&shape).unwrap();
        let (dp, df) = pose_gap(&shape, &fine.shape().unwrap());
        println!("{name}: 8 → 16 elements: position {dp:e} m, frame {df:e}");
        // The Euler-Bernoulli beam's rotation rows are its slope's, with no
        // row for the third derivative: its frames between nodes are its own.
        let df = if name == "EulerBernoulli" {
            df.min(1e-3) * 1e-2
        } else {
            df
        };
        assert!(dp < 1e-12 && df < 1e-5, "{name}: {dp:e} {df:e}");
    }
}

#[test]
fn rods_of_each_kind_take_each_others_shapes() {
    let h = 1.0 / 8.0;
    // The soft cantilever under gravity: its shear strain is small (the
    // Cosserat director leaves the tangent by it), so the three rods' poses
    // agree to it; the nodes are the same, so the axes agree to round-off.
    let mut source = rods(8, 1.0);
    for (_, r) in source.iter_mut() {
        r.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
        r.solve_static().unwrap();
        r.add_point_force(1.0, Vector3::new(0.0, 0.01, 0.0))
            .unwrap();
        for _ in 0..3 {
            r.step().unwrap();
        }
    }
    for (from, src) in &source {
        let shape = src.shape().unwrap();
        // The largest angle between the section normal and the tangent: the shear.
        let shear = (0..=100)
            .map(|i| {
                let s = i as f64 / 100.0;
                let d = shape.frame(s).unwrap() * Vector3::z();
                d.cross(&shape.axis_at(s).unwrap()[1].normalize()).norm()
            })
            .fold(0.0, f64::max);
        for (to, mut dst) in rods(8, 1.0) {
            dst.set_shape(&shape).unwrap();
            let back = dst.shape().unwrap();
            let (dp, df) = pose_gap(&shape, &back);
            let dv = (0..=8)
                .map(|j| {
                    let s = j as f64 / 8.0;
                    (shape.velocity_at(s).unwrap()[0] - back.velocity_at(s).unwrap()[0]).norm()
                })
                .fold(0.0, f64::max);
            println!(
                "{from} → {to}: position {dp:e} m, frame {df:e} (shear {shear:e}), velocity {dv:e} m/s"
            );
            // Frames: a shear-rigid rod's normal is its tangent, so they
            // differ by the source's shear (twice: the two directors'
            // columns); and a shear-rigid rod's director `p'/|p'|` is only
            // C¹ (its `p'''` jumps at the nodes), so a Cosserat director
            // spline through its nodal data (the mean `p'''`) leaves it by
            // up to half the jump times the `h² n''` basis function's
            // largest value, 0.01728 h², at both nodes.
            let bound = if *from != "Cosserat" && to == "Cosserat" {
                0.01728 * h * h * jump(&shape) * 2.0
            } else {
                0.0
            };
            println!("  bound {bound:e}");
            assert!(
                dp < 1e-12 && df < 2.0 * shear + bound + 1e-9 && dv < 1e-12,
                "{from} → {to}"
            );
        }
    }
}

/// The largest jump of the axis' `p'''` across a knot \[1/m²\].
fn jump(shape: &TubeShape) -> f64 {
    let k = &shape.k.s;
    (1..k.len() - 1)
        .map(|j| {
            let left = Spot {
                k: j - 1,
                xi: 1.0,
                ds: k[j] - k[j - 1],
            };
            let right = Spot {
                k: j,
                xi: 0.0,
                ds: k[j + 1] - k[j],
            };
            let third = |sp: Spot| hermite(&shape.k.axis, sp, &Weights::at(sp))[3];
            (third(left) - third(right)).norm()
        })
        .fold(0.0, f64::max)
}

/// The rope: 3 m, 1 cm radius, between posts 2 m apart (see `rope_rigidities`).
fn rope(options: RodOptions, damping: f64, elements: usize) -> RodTube {
    let mut material = BeamMaterial::from_poisson(1e6, 0.5, 1000.0).unwrap();
    material.mass_damping = damping;
    let cfg = BeamConfig {
        length: 3.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material,
        elements,
        rest: RestShape::along_x(),
        supports: vec![Support::ball(0), Support::ball(elements)],
        newmark: Newmark::average_acceleration(1.0 / 60.0),
        theory: BeamTheory::EulerBernoulli,
    };
    RodTube::with_rigidities(cfg, options, rope_rigidities()).unwrap()
}

/// A laid synthetic rope of 2 cm: stiff in stretch (its fibres run along
/// it, `EA` ≈ 1e5 N, under 1e-4 strain at its tension) and soft in
/// bending (its strands slide, `EI` ≈ 2e-3 N·m², a bending length
/// `√(EI/H)` of a few cm): what makes it hang as a catenary, and the
/// bending correction measurable. Density 1000 kg/m³ (a wet rope).
fn rope_rigidities() -> RodRigidities {
    RodRigidities {
        ea: 1e5,
        kga: 3e4,
        ei: 2e-3,
        gj: 2e-3,
    }
}

/// A slack start: a circular arc of length 3 m through both posts, sagging
/// less deeply than the catenary (R = 1.5/α with sin α/α = 2/3).
fn slack_arc() -> TubeShape {
    let mut alpha: f64 = 1.5;
    for _ in 0..60 {
        let f = alpha.sin() / alpha - 2.0 / 3.0;
        let df = (alpha * alpha.cos() - alpha.sin()) / (alpha * alpha);
        alpha -= f / df;
    }
    let r = 1.5 / alpha;
    let zc = r * alpha.cos();
    let points: Vec<_> = (0..=64)
        .map(|i| {
            let phi = -alpha + 2.0 * alpha * i as f64 / 64.0;
            Vector3::new(1.0 + r * phi.sin(), 0.0, zc - r * phi.cos())
        })
        .collect();
    let shape = TubeShape::through(&points, Some(Vector3::y())).unwrap();
    assert!((shape.length() - 3.0).abs() < 1e-6, "{}", shape.length());
    shape.resized(3.0, ShapeEnd::End).unwrap()
}

fn sag(rod: &RodTube) -> f64 {
    let ends = 0.5 * (rod.position_at(0.0).unwrap().z + rod.position_at(3.0).unwrap().z);
    ends - rod.position_at(1.5).unwrap().z
}

fn span(rod: &RodTube) -> f64 {
    (rod.position_at(3.0).unwrap() - rod.position_at(0.0).unwrap()).norm()
}

#[test]
fn a_rope_set_slack_between_posts_hangs_as_the_heavy_elastica() {
    let (cat, a) = catenary(3.0, 2.0).unwrap();
    let r = rope_rigidities();
    for (name, options) in [
        ("Kirchhoff", RodOptions::default()),
        ("cable", RodOptions::real_time()),
    ] {
        let mut rod = rope(options, 0.0, 48);
        rod.set_shape(&slack_arc()).unwrap();
        rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
        let start = sag(&rod);
        rod.solve_static().unwrap();
        let w = rod.beam().material.density * rod.section().area * G;
        let truth = HeavyElastica {
            length: 3.0,
            span: span(&rod),
            ei: r.ei,
            ea: Some(r.ea),
            load: w,
        }
        .solve(64, 40)
        .unwrap();
        let got = sag(&rod);
        let err = (got - truth.sag) / truth.sag;
        let (f0, _) = rod.node_load_on_support(0).unwrap();
        let (f1, _) = rod.node_load_on_support(48).unwrap();
        println!(
            "{name}: start sag {start:.4} m; sag {got:.6} m, heavy elastica {:.6} m ({err:+.2e}), \
             catenary {cat:.6} m; H {:.6} N (elastica {:.6}, catenary {:.6}); \
             vertical {:.6} {:.6} N (wL/2 {:.6})",
            truth.sag,
            f0.x,
            truth.horizontal_force,
            w * a,
            -f0.z,
            -f1.z,
            0.5 * w * 3.0
        );
        assert!(
            (start - got).abs() > 0.05,
            "the start is not the equilibrium"
        );
        assert!(err.abs() < 5e-3, "{name}: sag {got} vs {}", truth.sag);
        // Statics: the supports carry the weight, half each, and the horizontal tension.
        let half = 0.5 * w * 3.0;
        assert!((-f0.z - half).abs() < 1e-6 * half, "{name}: {f0:?}");
        assert!((-f1.z - half).abs() < 1e-6 * half, "{name}: {f1:?}");
        assert!((f0.x + f1.x).abs() < 1e-6 * half, "{name}: {f0:?} {f1:?}");
        assert!((f0.x - truth.horizontal_force).abs() < 5e-3 * truth.horizontal_force);
        if name == "cable" {
            // Released from its static state it stays there.
            for _ in 0..600 {
                rod.step().unwrap();
            }
            let (v, _) = rod.max_speeds();
            println!("{name}: max speed after 10 s from the static state {v:e} m/s");
            assert!(v < 1e-4, "{v:e}");
        }
    }
}

#[test]
fn a_slack_rope_released_with_mass_damping_comes_to_rest_on_the_catenary() {
    // Mass damping α = 1/s takes a mode's amplitude down by e^(-α t/2):
    // over 20 s by e^-10, from a start 8 cm off, to under 1e-5 m. What is
    // left is the static state of the same rod, to that (the test
    // allows 1e-4 m, ten times it).
    let mut still = rope(RodOptions::real_time(), 1.0, 48);
    still.set_shape(&slack_arc()).unwrap();
    still.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
    still.solve_static().unwrap();
    let mut rod = rope(RodOptions::real_time(), 1.0, 48);
    rod.set_shape(&slack_arc()).unwrap();
    rod.set_gravity(Vector3::new(0.0, 0.0, -G)).unwrap();
    let mut peak: f64 = 0.0;
    for _ in 0..1200 {
        rod.step().unwrap();
        peak = peak.max(rod.max_speeds().0);
    }
    let (v, _) = rod.max_speeds();
    let gap = (0..=30)
        .map(|i| {
            let s = 0.1 * i as f64;
            (rod.position_at(s).unwrap() - still.position_at(s).unwrap()).norm()
        })
        .fold(0.0, f64::max);
    println!(
        "released slack: peak speed {peak:.3} m/s, after 20 s {v:e} m/s, sag {:.6} vs static {:.6} m, \
         largest gap {gap:e} m",
        sag(&rod),
        sag(&still)
    );
    assert!(peak > 0.1, "it fell");
    assert!(gap < 1e-4 && v < 1e-3, "{gap:e} {v:e}");
}

#[test]
fn bends_and_coils_far_from_the_rest_shape_set_and_read_back() {
    // A half circle of radius R (180°) and a flat coil of 2.4 turns on the
    // floor (a helix whose pitch is the tube's diameter), each set on a
    // straight rod: the rod takes the pose (positions and frames at its
    // nodes to the interpolation error) and stores the elastic energy of
    // its curvature, ½ EI κ² L (no stretch, no twist: the shapes' frames
    // are parallel-transport frames).
    let half = RestShape::arc(Vector3::zeros(), along_x_frame(), 1.0 / PI);
    let floor = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
        Vector3::z(),
        -Vector3::y(),
        Vector3::x(),
    ]));
    let coil = RestShape::helix(Vector3::zeros(), floor, 0.2, 0.02);
    for (what, rest, length) in [("half circle", half, 1.0), ("coil", coil, 3.0)] {
        let shape = TubeShape::from_rest(&rest, length, 129).unwrap();
        let kappa = match rest {
            RestShape::Helix { curvature, .. } => curvature,
            _ => unreachable!(),
        };
        for (name, mut rod) in rods(32, length) {
            rod.set_shape(&shape).unwrap();
            let back = rod.shape().unwrap();
            let (dp, df) = pose_gap(&shape, &back);
            let ei = rod.rigidities().ei;
            let e = rod.energies();
            let want = 0.5 * ei * kappa * kappa * length;
            let rel = (e.elastic_position - want) / want;
            println!(
                "{what} on {name}: position {dp:e} m, frame {df:e}, bending energy {rel:+e}, twist {:e} J",
                e.elastic_rotation
            );
            assert!(dp < 1e-6 && df < 1e-5, "{what} {name}");
            // The twist left is the two transports' discretisation (the
            // rod's steps per element against the shape's per knot interval).
            assert!(
                rel.abs() < 1e-3 && e.elastic_rotation < 1e-9 * want,
                "{what} {name}"
            );
            let ends = rod.shape().unwrap();
            assert!((ends.length() - length).abs() < 1e-12);
        }
        // The linear models are linear about their rest shape: they take the
        // pose as displacement and rotation vector and give it back.
        for (name, mut m) in linear_models(32) {
            let resized = shape.resized(1.0, ShapeEnd::End).unwrap();
            if name != "Paper" {
                // A beam refuses a pose its linearisation cannot hold (the
                // sections turned far from their rest), changing nothing.
                let before = snapshot(m.as_ref());
                let e = m.set_shape(&resized).unwrap_err();
                assert!(
                    matches!(e, TubeError::InvalidParameter { field: "shape", .. }),
                    "{what} {name}: {e:?}"
                );
                assert_eq!(snapshot(m.as_ref()), before, "{what} {name}");
                continue;
            }
            m.set_shape(&resized).unwrap();
            let (dp, df) = pose_gap(&resized, &m.shape().unwrap());
            println!("{what} on {name}: position {dp:e} m, frame {df:e}");
            // The Euler-Bernoulli beam's transverse rotation is its slope,
            // linear in the displacement: its frames are its own (checked
            // by the round trip), not the shape's, far from its rest shape.
            let df = if name == "EulerBernoulli" { 0.0 } else { df };
            assert!(dp < 1e-6 && df < 1e-5, "{what} {name}: {dp:e} {df:e}");
        }
    }
}

#[test]
fn bad_shapes_are_typed_errors_and_change_nothing() {
    let too_few = TubeShape::through(&[Vector3::zeros()], None).unwrap_err();
    assert!(
        matches!(
            too_few,
            TubeError::InvalidParameter {
                field: "shape.points",
                ..
            }
        ),
        "{too_few:?}"
    );
    let nan = TubeShape::through(&[Vector3::zeros(), Vector3::new(f64::NAN, 0.0, 0.0)], None)
        .unwrap_err();
    assert_eq!(
        nan,
        TubeError::NonFinite {
            field: "shape.points"
        }
    );
    let same = TubeShape::through(&[Vector3::zeros(), Vector3::zeros()], None).unwrap_err();
    assert!(matches!(
        same,
        TubeError::InvalidParameter {
            field: "shape.points",
            ..
        }
    ));
    let line = |l: f64| TubeShape::through(&[Vector3::zeros(), Vector3::new(l, 0.0, 0.0)], None);
    assert!(matches!(
        line(1.0).unwrap().resized(f64::INFINITY, ShapeEnd::End),
        Err(TubeError::NonFinite { .. })
    ));
    assert!(matches!(
        line(1.0).unwrap().position(1.5),
        Err(TubeError::ArcLengthOutOfRange { .. })
    ));
    let wrong = line(1.0 + 1e-6).unwrap();
    let mut models: Vec<(&str, Box<dyn TubeModel>)> = linear_models(8);
    models.extend(
        rods(8, 1.0)
            .into_iter()
            .map(|(n, r)| (n, Box::new(r) as Box<dyn TubeModel>)),
    );
    for (name, mut m) in models {
        moving(m.as_mut(), 3);
        let before = snapshot(m.as_ref());
        let e = m.set_shape(&wrong).unwrap_err();
        assert!(
            matches!(
                e,
                TubeError::InvalidParameter {
                    field: "shape.length",
                    ..
                }
            ),
            "{name}: {e:?}"
        );
        assert_eq!(snapshot(m.as_ref()), before, "{name}");
        // Within rounding of the length: accepted, and finite.
        let own = m.shape().unwrap();
        let near = own
            .resized(own.length() * (1.0 + 1e-13), ShapeEnd::End)
            .unwrap();
        m.set_shape(&near).unwrap();
        assert!(crate::model::state_is_finite(m.as_ref()), "{name}");
    }
    // Knots out of range or inconsistent.
    let good = line(1.0).unwrap().knots().clone();
    let mut far = good.clone();
    far.axis[1][0].x = 2e9;
    assert!(matches!(
        TubeShape::from_knots(far),
        Err(TubeError::OutOfRange {
            field: "shape.axis",
            ..
        })
    ));
    let mut short = good.clone();
    short.twist.pop();
    assert!(matches!(
        TubeShape::from_knots(short),
        Err(TubeError::LengthMismatch { .. })
    ));
    let mut flat = good;
    flat.axis[1][1] = Vector3::zeros();
    assert!(matches!(
        TubeShape::from_knots(flat),
        Err(TubeError::InvalidParameter {
            field: "shape.axis",
            ..
        })
    ));
}

#[test]
fn resizing_trims_or_extends_straight_along_the_end_tangent() {
    let arc = TubeShape::from_rest(
        &RestShape::arc(Vector3::zeros(), along_x_frame(), 1.0),
        1.0,
        33,
    )
    .unwrap();
    let longer = arc.resized(1.5, ShapeEnd::End).unwrap();
    let shorter = arc.resized(0.6, ShapeEnd::End).unwrap();
    let front = arc.resized(0.7, ShapeEnd::Start).unwrap();
    let ahead = arc.resized(1.4, ShapeEnd::Start).unwrap();
    for (s, l) in [
        (&longer, 1.5),
        (&shorter, 0.6),
        (&front, 0.7),
        (&ahead, 1.4),
    ] {
        assert_eq!(s.length(), l);
    }
    for i in 0..=20 {
        let s = 0.6 * i as f64 / 20.0;
        let same = |a: &TubeShape, sa: f64| {
            (a.position(sa).unwrap() - arc.position(s).unwrap()).norm()
                + (a.frame(sa).unwrap().matrix() - arc.frame(s).unwrap().matrix()).amax()
        };
        assert!(same(&longer, s) < 1e-12 && same(&shorter, s) < 1e-12, "{s}");
        assert!(same(&ahead, s + 0.4) < 1e-12, "{s}");
    }
    for i in 0..=10 {
        let s = 0.4 + 0.3 * i as f64 / 10.0;
        let d = (front.position(s - 0.3).unwrap() - arc.position(s).unwrap()).norm();
        assert!(d < 1e-12, "{s}: {d:e}");
    }
    // Beyond one knot interval the extension is the straight line along the end tangent.
    let (p, t) = (arc.position(1.0).unwrap(), arc.axis_at(1.0).unwrap()[1]);
    let knot = 1.0 / 32.0;
    for e in [0.1, 0.3, 0.5] {
        let off = longer.position(1.0 + e).unwrap() - p;
        let across = (off - t * off.dot(&t)).norm();
        assert!(across < 0.5 * knot * knot, "{e}: {across:e}");
        assert!((off.dot(&t) - e).abs() < knot * knot, "{e}");
    }
    let (p0, t0) = (arc.position(0.0).unwrap(), arc.axis_at(0.0).unwrap()[1]);
    let back = ahead.position(0.0).unwrap() - p0;
    assert!((back + t0 * 0.4).norm() < knot * knot, "{back:?}");
}
