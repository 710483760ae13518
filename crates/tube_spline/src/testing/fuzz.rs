//! The fuzz targets' bodies, shared by `cargo fuzz` (`fuzz/`, nightly,
//! coverage-guided) and the stable property run
//! (`tests/fuzz_properties.rs`, seeded bytes and the committed corpus):
//! each takes raw bytes and panics exactly where a promise of
//! `docs/checks.md` breaks — a panic in the library, an `Ok` that leaves a
//! non-finite value anywhere (state, queries, energies, reactions), or an
//! `Err` that changed the model.

use crate::beam::{BeamConfig, BeamMaterial, BeamTheory, BeamTube};
use crate::file::{TubeFile, build};
use crate::{
    CurvedTube, DofVector, Field, Holds, Newmark, NodeDofs, PaperTube, RestShape, RodOptions,
    RodTube, Support, SupportKind, TubeConfig, TubeModel, TubeParams,
};
use nalgebra::{Rotation3, Vector3};

/// Reads the fuzzer's bytes as numbers; past the end, zeros.
pub struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

/// Values at the edges of f64 and of the checks.
const SPECIAL: [f64; 16] = [
    0.0,
    -0.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e308,
    -1e308,
    5e-324,
    f64::MAX,
    f64::MIN_POSITIVE,
    1.0,
    -1.0,
    0.5,
    1e-300,
    1e300,
    1e200,
];

impl<'a> Bytes<'a> {
    /// Read `data` from its start.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data, pos: 0 }
    }

    /// One byte.
    pub fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }

    /// Whether bytes are left.
    pub fn more(&self) -> bool {
        self.pos < self.data.len()
    }

    /// A number: mostly (15 in 16) `typical` times a power of ten in
    /// `[1e-3, 1e3]`, its sign flipped one time in 32; else raw bits or an
    /// edge value of f64.
    pub fn near(&mut self, typical: f64) -> f64 {
        let tag = self.u8();
        match tag {
            0..=7 => {
                let mut b = [0u8; 8];
                b.iter_mut().for_each(|x| *x = self.u8());
                f64::from_le_bytes(b)
            }
            8..=15 => SPECIAL[(tag as usize - 8) * 2 % SPECIAL.len() + (tag as usize % 2)],
            _ => {
                let m = self.u8();
                let exp = (tag as f64 - 16.0) / 239.0 * 6.0 - 3.0;
                let v = typical * 10f64.powf(exp) * (1.0 + m as f64 / 512.0);
                if m.is_multiple_of(32) { -v } else { v }
            }
        }
    }

    /// A 3-vector of [`Bytes::near`] values.
    pub fn vector(&mut self, typical: f64) -> Vector3<f64> {
        Vector3::new(self.near(typical), self.near(typical), self.near(typical))
    }
}

/// Every observable of a model, as bits: state and velocity DOFs of every
/// node, energies, load work, time, steps and the configuration.
pub fn snapshot(m: &dyn TubeModel) -> Vec<u64> {
    let mut out = state_bits(m);
    out.push(m.load_work().to_bits());
    out
}

/// [`snapshot`] but the loads' work: what a saved state must reproduce
/// (the loads are the app's to set again).
pub fn state_bits(m: &dyn TubeModel) -> Vec<u64> {
    let mut out = Vec::new();
    let n = m.spec().elements;
    for field in [Field::Position, Field::Rotation] {
        for j in 0..=n {
            for d in [m.node_dofs(field, j), m.node_velocity(field, j)] {
                match d {
                    Ok(d) => {
                        for v in [d.value, d.d1, d.d2] {
                            out.extend(v.iter().map(|x| x.to_bits()));
                        }
                    }
                    Err(_) => out.push(u64::MAX),
                }
            }
        }
    }
    let e = m.energies();
    out.extend(
        [
            e.kinetic_position,
            e.kinetic_rotation,
            e.elastic_position,
            e.elastic_rotation,
            m.time(),
            m.total_energy(),
        ]
        .map(f64::to_bits),
    );
    out.push(m.steps());
    out.extend(format!("{:?}", m.spec()).bytes().map(u64::from));
    out
}

/// Whether every query of `m` gives finite values: the state, frames and
/// positions along it, energies, the residual and the support reactions.
pub fn all_finite(m: &dyn TubeModel) -> bool {
    let cfg = m.spec();
    let (n, l) = (cfg.elements, cfg.length());
    let mut ok = crate::model::state_is_finite(m) && m.energies().total().is_finite();
    let mut r = DofVector::default();
    m.residual(&mut r);
    ok &= r
        .position
        .iter()
        .chain(&r.rotation)
        .flatten()
        .all(|x| x.is_finite());
    for j in 0..=n {
        if let Ok((f, t)) = m.node_load_on_support(j) {
            ok &= f.iter().chain(t.iter()).all(|x| x.is_finite());
        }
    }
    for i in 0..=4 {
        let s = l * i as f64 / 4.0;
        ok &= m
            .frame_at(s)
            .is_ok_and(|f| f.matrix().iter().all(|x| x.is_finite()));
        ok &= m
            .position_at(s)
            .is_ok_and(|p| p.iter().all(|x| x.is_finite()));
    }
    ok
}

/// How far one input got (so the property run can tell it is not vacuous).
#[derive(Clone, Copy, Debug, Default)]
pub struct Reached {
    /// A model was built.
    pub built: bool,
    /// Calls that returned `Ok`.
    pub ok: usize,
    /// Calls that returned `Err`.
    pub err: usize,
}

/// Run one call: if it failed the model must be as before, if it succeeded
/// every value finite.
fn check_call(
    m: &mut dyn TubeModel,
    reached: &mut Reached,
    what: &str,
    call: impl FnOnce(&mut dyn TubeModel) -> bool,
) {
    let before = snapshot(m);
    if call(m) {
        reached.ok += 1;
        assert!(all_finite(m), "{what} returned Ok with a non-finite value");
    } else {
        reached.err += 1;
        assert!(
            snapshot(m) == before,
            "{what} returned Err and changed the model"
        );
    }
}

/// Supports from the bytes: up to four, nodes sometimes out of range.
fn supports(b: &mut Bytes, elements: usize) -> Vec<Support> {
    let count = b.u8() % 5;
    (0..count)
        .map(|_| {
            let code = b.u8();
            Support {
                node: (b.u8() as usize) % (elements + 3),
                kind: if code & 1 == 0 {
                    SupportKind::Fixed
                } else {
                    SupportKind::PaperClamp
                },
                holds: [Holds::Both, Holds::Position, Holds::Rotation][(code as usize >> 1) % 3],
            }
        })
        .collect()
}

/// A model of every kind from the bytes (most builds succeed: the numbers
/// are mostly near a physical tube's).
fn model(b: &mut Bytes) -> Option<Box<dyn TubeModel>> {
    let kind = b.u8() % 8;
    // Rods step by Newton: fewer elements keep an input cheap.
    let max_elements = if kind >= 5 { 12 } else { 40 };
    let elements = (b.u8() as usize) % (max_elements + 1);
    // The curved models (1, 4) mostly get curves, the others mostly lines
    // (a curve is refused there, with a typed error).
    let curved = (kind == 1 || kind == 4) != (b.u8() < 24);
    let rest = match (curved, b.u8() % 2) {
        (true, 0) => RestShape::arc(b.vector(1.0), Rotation3::identity(), b.near(2.0)),
        (true, _) => {
            let (radius, pitch) = (b.near(0.5), b.near(0.5));
            RestShape::helix(b.vector(1.0), Rotation3::identity(), radius, pitch)
        }
        _ => RestShape::straight(b.vector(0.1), Rotation3::identity()),
    };
    let supports = supports(b, elements);
    let newmark = Newmark {
        dt: b.near(0.005),
        beta1: if b.u8() < 200 { 0.5 } else { b.near(0.6) },
        beta2: if b.u8() < 200 { 0.5 } else { b.near(0.7) },
    };
    let (length, inner, outer) = (
        b.near(1.0),
        b.near(0.001) * f64::from(b.u8() % 2),
        b.near(0.01),
    );
    let built: Option<Box<dyn TubeModel>> = if kind < 2 {
        let cfg = TubeConfig {
            params: TubeParams {
                length,
                inner_radius: inner,
                outer_radius: outer,
                stiffness: b.near(50.0),
                twist_stiffness: b.near(0.5),
                density: b.near(1000.0),
                damping: b.near(1.0) * f64::from(b.u8() % 2),
            },
            elements,
            rest,
            supports,
            newmark,
        };
        if kind == 0 {
            PaperTube::new(cfg).ok().map(|m| Box::new(m) as _)
        } else {
            CurvedTube::paper(cfg).ok().map(|m| Box::new(m) as _)
        }
    } else {
        let mut material =
            BeamMaterial::from_poisson(b.near(1e6), b.near(1.0) * 0.1, b.near(1000.0)).ok()?;
        material.mass_damping = b.near(0.5) * f64::from(b.u8() % 2);
        let beam = BeamConfig {
            length,
            inner_radius: inner,
            outer_radius: outer,
            material,
            elements,
            rest,
            supports,
            newmark,
            theory: if kind == 3 || kind == 6 || kind == 7 {
                BeamTheory::EulerBernoulli
            } else {
                BeamTheory::Timoshenko
            },
        };
        match kind {
            2 | 3 => BeamTube::new(beam).ok().map(|m| Box::new(m) as _),
            4 => CurvedTube::beam(beam).ok().map(|m| Box::new(m) as _),
            7 => RodTube::with_options(beam, RodOptions::real_time())
                .ok()
                .map(|m| Box::new(m) as _),
            _ => RodTube::new(beam).ok().map(|m| Box::new(m) as _),
        }
    };
    let m = built?;
    assert!(all_finite(&*m), "a model built Ok with a non-finite value");
    Some(m)
}

/// A state-shaped vector from the bytes, sometimes of the wrong length.
fn dof_vector(b: &mut Bytes, elements: usize, typical: f64) -> DofVector {
    let n = if b.u8() == 0 { elements + 1 } else { elements };
    let mut v = DofVector::zeros(n);
    for _ in 0..(b.u8() % 4) {
        let row = (b.u8() as usize) % v.position.len();
        let field = if b.u8().is_multiple_of(2) {
            Field::Position
        } else {
            Field::Rotation
        };
        v.field_mut(field)[row] = b.vector(typical).into();
    }
    v
}

/// The `builder` target: any model, then up to 24 calls of any mutator
/// with numbers from the bytes.
pub fn builder(data: &[u8]) -> Reached {
    let mut b = Bytes::new(data);
    let mut reached = Reached::default();
    let Some(mut m) = model(&mut b) else {
        return reached;
    };
    reached.built = true;
    let n = m.spec().elements;
    for _ in 0..24 {
        if !b.more() {
            break;
        }
        let op = b.u8() % 20;
        let s = b.near(0.5);
        let node = (b.u8() as usize) % (n + 2);
        let m = &mut *m;
        match op {
            0 | 1 => check_call(m, &mut reached, "step", |m| m.step().is_ok()),
            2 => check_call(m, &mut reached, "add_point_force", |m| {
                m.add_point_force(s, b.vector(1.0)).is_ok()
            }),
            3 => check_call(m, &mut reached, "add_point_torque", |m| {
                m.add_point_torque(s, b.vector(0.01)).is_ok()
            }),
            4 => check_call(m, &mut reached, "set_force_density", |m| {
                m.set_force_density(b.vector(1.0)).is_ok()
            }),
            5 => check_call(m, &mut reached, "set_gravity", |m| {
                m.set_gravity(b.vector(10.0)).is_ok()
            }),
            6 => {
                let field = if b.u8().is_multiple_of(2) {
                    Field::Position
                } else {
                    Field::Rotation
                };
                let dofs = NodeDofs {
                    value: b.vector(0.01),
                    d1: if b.u8().is_multiple_of(2) {
                        Vector3::zeros()
                    } else {
                        b.vector(0.01)
                    },
                    d2: Vector3::zeros(),
                };
                check_call(m, &mut reached, "prescribe", |m| {
                    m.prescribe(node, field, dofs).is_ok()
                });
            }
            7 => {
                let sup = supports(&mut b, n);
                check_call(m, &mut reached, "set_supports", |m| {
                    m.set_supports(sup).is_ok()
                });
            }
            8 => {
                let newmark = Newmark {
                    dt: b.near(0.005),
                    beta1: 0.5,
                    beta2: if b.u8() < 200 { 0.5 } else { b.near(0.7) },
                };
                check_call(m, &mut reached, "set_newmark", |m| {
                    m.set_newmark(newmark).is_ok()
                });
            }
            9 => {
                let (x, v) = (dof_vector(&mut b, n, 0.01), dof_vector(&mut b, n, 0.1));
                check_call(m, &mut reached, "set_state", |m| {
                    m.set_state(&x, &v).is_ok()
                });
            }
            10 => {
                let (dx, dv) = (dof_vector(&mut b, n, 0.001), dof_vector(&mut b, n, 0.01));
                check_call(m, &mut reached, "correct_state", |m| {
                    m.correct_state(&dx, &dv).is_ok()
                });
            }
            11 => check_call(m, &mut reached, "solve_static", |m| {
                m.solve_static().is_ok()
            }),
            12 => {
                let mut v = dof_vector(&mut b, n, 1.0);
                let before = snapshot(m);
                if m.solve_tangent(&mut v).is_ok() {
                    assert!(
                        v.position
                            .iter()
                            .chain(&v.rotation)
                            .flatten()
                            .all(|x| x.is_finite()),
                        "solve_tangent returned Ok with a non-finite value"
                    );
                }
                assert!(snapshot(m) == before, "solve_tangent changed the model");
            }
            13 => {
                let v = dof_vector(&mut b, n, 1.0);
                let mut out = DofVector::default();
                if m.apply_tangent(&v, &mut out).is_ok() {
                    assert!(
                        out.position
                            .iter()
                            .chain(&out.rotation)
                            .flatten()
                            .all(|x| x.is_finite()),
                        "apply_tangent returned Ok with a non-finite value"
                    );
                }
            }
            14 => check_call(m, &mut reached, "reset", |m| m.reset().is_ok()),
            15 => check_call(m, &mut reached, "recompute_acceleration", |m| {
                m.recompute_acceleration().is_ok()
            }),
            16 => {
                let (mass, inertia) = (b.near(0.1), b.near(1e-4));
                check_call(m, &mut reached, "add_node_inertia", |m| {
                    m.add_node_inertia(node, mass, inertia, inertia).is_ok()
                });
            }
            18 => {
                // A pose through points near the tube's line, of its length.
                let l = m.spec().length();
                let pts: Vec<Vector3<f64>> = (0..=4)
                    .map(|i| Vector3::new(l * i as f64 / 4.0, 0.0, 0.0) + b.vector(0.05 * l))
                    .collect();
                let shape = crate::TubeShape::through(&pts, None)
                    .and_then(|s| s.resized(l, crate::shape::ShapeEnd::End));
                if let Ok(shape) = shape {
                    check_call(m, &mut reached, "set_shape", |m| {
                        m.set_shape(&shape).is_ok()
                    });
                }
            }
            19 => {
                // Saved, written, read and restored: the same state.
                if let Ok(snap) = m.snapshot() {
                    let text = ron::to_string(&snap).expect("a snapshot writes");
                    let back: crate::TubeSnapshot = ron::from_str(&text).expect("and reads back");
                    if back != snap {
                        let (a, c) = (format!("{snap:?}"), format!("{back:?}"));
                        let i = a
                            .bytes()
                            .zip(c.bytes())
                            .position(|(x, y)| x != y)
                            .unwrap_or(0);
                        panic!(
                            "a snapshot read back differs at {}: {} vs {}",
                            i,
                            &a[i.saturating_sub(200)..(i + 100).min(a.len())],
                            &c[i.saturating_sub(200)..(i + 100).min(c.len())]
                        );
                    }
                    if let Ok(r) = back.restore() {
                        let (x, y) = (state_bits(r.as_ref()), state_bits(m));
                        if x != y {
                            let i = x.iter().zip(&y).position(|(a, b)| a != b);
                            panic!(
                                "a restored tube differs at {i:?} of {}: {:?} vs {:?}, {}",
                                x.len(),
                                i.map(|i| f64::from_bits(x[i])),
                                i.map(|i| f64::from_bits(y[i])),
                                m.spec().model.name()
                            );
                        }
                    }
                }
            }
            _ => {
                m.clear_loads();
                assert!(all_finite(m), "clear_loads left a non-finite value");
            }
        }
    }
    reached
}

/// The `parse_file` target: any bytes as a `.tube.ron` file; parse, build,
/// step a little. A built tube is finite; a step is finite or changes nothing.
pub fn parse_file(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(file) = TubeFile::parse(text, "fuzz.ron") else {
        return;
    };
    // Keep each input cheap: the caps allow minutes of stepping.
    if file.elements > 64 {
        return;
    }
    let Ok(mut built) = build(&file, text, "fuzz.ron") else {
        return;
    };
    let m = &mut *built.model;
    assert!(all_finite(m), "a file built Ok with a non-finite value");
    for _ in 0..file.output.steps.min(20) {
        let before = snapshot(m);
        if m.step().is_err() {
            assert!(snapshot(m) == before, "a failed step changed the tube");
            return;
        }
        assert!(all_finite(m), "a step returned Ok with a non-finite value");
    }
}
