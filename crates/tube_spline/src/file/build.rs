//! From a parsed [`TubeFile`] to a stepped-ready model: rest shape, model
//! choice (straight shapes take the straight models, curved ones
//! [`CurvedTube`]), loads, initial state. Every physics error becomes a
//! [`FileError::Invalid`] at the offending field.

use super::{
    FileError, GivenSpec, InitialSpec, LoadSpec, ModelSpec, NodeSpec, RestSpec, Seg, TubeFile, V3,
    invalid,
};
use crate::spec::{RestKey, TubeSpec};
use crate::{DofVector, RestShape, TubeError, TubeModel, TubeParams};
use nalgebra::Vector3;

/// A model built from a file, initial state and run loads applied.
pub struct BuiltTube {
    /// The factored model, at its initial state with the file's loads.
    pub model: Box<dyn TubeModel>,
    /// The parsed file.
    pub file: TubeFile,
}

fn v(t: V3) -> Vector3<f64> {
    Vector3::new(t.0, t.1, t.2)
}

/// Where an error is in the file and what it says.
#[derive(Debug)]
struct Blame {
    at: Vec<Seg>,
    message: String,
}

fn blame(at: &[Seg], message: impl Into<String>) -> Blame {
    Blame {
        at: at.to_vec(),
        message: message.into(),
    }
}

/// The two kinds of parameter set (they name their fields differently).
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Family {
    Paper,
    Beam,
}

/// Field names of the core's errors ([`TubeError::InvalidParameter`],
/// [`TubeError::NonFinite`]) and the file key each comes from, for every
/// model. A new core name slots in as a row; a name in no table is blamed
/// on the key of the step that failed (the model, the loads, the initial
/// state).
pub(crate) const KEYS: &[(&str, &[&str])] = &[
    ("elements", &["elements"]),
    ("length", &["model", "length"]),
    ("inner_radius", &["model", "inner_radius"]),
    ("outer_radius", &["model", "outer_radius"]),
    ("density", &["model", "density"]),
    ("dt", &["integrator", "dt"]),
    ("beta1", &["integrator", "beta1"]),
    ("beta2", &["integrator", "beta2"]),
    ("origin", &["rest", "origin"]),
    ("rest.origin", &["rest", "origin"]),
    ("tangent", &["rest", "tangent"]),
    ("rest.frame", &["rest", "tangent"]),
    ("normal", &["rest", "normal"]),
    ("rest.normal", &["rest", "normal"]),
    ("radius", &["rest", "radius"]),
    ("rest.curvature", &["rest", "radius"]),
    ("pitch", &["rest", "pitch"]),
    ("rest.torsion", &["rest", "pitch"]),
    ("points", &["rest", "points"]),
    ("rest.points", &["rest", "points"]),
    ("rest", &["rest"]),
    ("supports", &["supports"]),
    ("prescribed", &["supports"]),
    ("state", &["initial"]),
];

/// The paper's parameters: their own names.
pub(crate) const PAPER_KEYS: &[(&str, &[&str])] = &[
    ("stiffness", &["model", "stiffness"]),
    ("twist_stiffness", &["model", "twist_stiffness"]),
    ("damping", &["model", "damping"]),
];

/// A beam's material: the core derives the paper's parameters and the
/// rigidities from it, and names those.
pub(crate) const BEAM_KEYS: &[(&str, &[&str])] = &[
    ("youngs_modulus", &["model", "youngs_modulus"]),
    ("poisson", &["model", "poisson"]),
    ("shear_modulus", &["model", "poisson"]),
    ("stiffness", &["model", "youngs_modulus"]),
    ("twist_stiffness", &["model", "youngs_modulus"]),
    ("ea", &["model", "youngs_modulus"]),
    ("ei", &["model", "youngs_modulus"]),
    ("gj", &["model", "youngs_modulus"]),
    ("kga", &["model", "youngs_modulus"]),
    ("damping", &["model", "mass_damping"]),
    ("mass_damping", &["model", "mass_damping"]),
    ("stiffness_damping", &["model", "stiffness_damping"]),
];

/// The loads' fields: under `initial` for the static solve's loads,
/// under `loads` for the run's.
pub(crate) const LOAD_KEYS: &[(&str, &str)] = &[
    ("gravity", "gravity"),
    ("force_density", "force_density"),
    ("torque_density", "torque_density"),
    ("force", "forces"),
    ("torque", "torques"),
];

/// Core field names no file key stands for (the API's own inputs: lumped
/// bodies, contacts, insertion, the rod's solver options the file
/// leaves to their defaults, a time or step count set by a call), or
/// placed by their caller (a point load's `s`, by its index): blamed on
/// the step's key. Listed so that the test that every core name is placed
/// knows them.
#[cfg(test)]
pub(crate) const NOT_FROM_A_FILE: &[&str] = &[
    "mass",
    "state.time",
    "shape",
    "shape.length",
    "shape.points",
    "shape.base",
    "span",
    "load",
    "transverse",
    "axial",
    "contact",
    "contact body",
    "contact multipliers",
    "inserted",
    "bending",
    "tolerance",
    "dissipation",
    "max_iterations",
    "refactor_after",
    "time",
    "steps",
    "twist",
    "s",
    // Joints are set at run time (`crate::joint`).
    "joint",
    "joint.load",
    "joint.tube",
    "joint.target.position",
    "joint.target.index",
    "joint.target.offset",
    "joint.target.velocity",
    "joint.target.angular_velocity",
    "joint.target.offset_velocity",
];

fn keys(path: &[&'static str]) -> Vec<Seg> {
    path.iter().map(|k| Seg::Key(k)).collect()
}

/// The file key a core field name comes from, if a table has it (`step`:
/// the loads of the static solve are `initial`'s, the others `loads`').
pub(crate) fn key_of(field: &str, family: Family, step: Step, file: &TubeFile) -> Option<Vec<Seg>> {
    if let Some((_, key)) = LOAD_KEYS.iter().find(|(f, _)| *f == field) {
        let base = if step == Step::Static {
            "initial"
        } else {
            "loads"
        };
        return Some(vec![Seg::Key(base), Seg::Key(key)]);
    }
    // A fitted curve fixes the length: `model.length` is not used.
    if field == "length" && matches!(file.rest, RestSpec::Points { .. }) {
        return Some(keys(&["rest", "points"]));
    }
    let own = match family {
        Family::Paper => PAPER_KEYS,
        Family::Beam => BEAM_KEYS,
    };
    own.iter()
        .chain(KEYS)
        .find(|(f, _)| *f == field)
        .map(|(_, p)| keys(p))
}

/// Which step of the build failed: what an unnamed error is blamed on.
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Step {
    Model,
    Static,
    Acceleration,
    State,
}

impl Step {
    fn key(self) -> Vec<Seg> {
        match self {
            Step::Model | Step::Acceleration => keys(&["model"]),
            Step::Static | Step::State => keys(&["initial"]),
        }
    }
}

/// A core error of `step` as a place in the file.
fn blame_core(e: &TubeError, step: Step, family: Family, file: &TubeFile) -> Blame {
    let msg = e.to_string();
    let at = match e {
        TubeError::InvalidParameter { field, .. }
        | TubeError::NonFinite { field }
        | TubeError::OutOfRange { field, .. }
        | TubeError::Overflow { field } => {
            key_of(field, family, step, file).unwrap_or_else(|| step.key())
        }
        TubeError::InvalidElementCount { .. } => keys(&["elements"]),
        TubeError::NodeOutOfRange { node, .. } | TubeError::DuplicateSupport { node } => {
            // The last support naming the node (a duplicate is the second).
            match file.supports.iter().rposition(|s| s.node == *node) {
                Some(k) => vec![Seg::Key("supports"), Seg::Index(k), Seg::Key("node")],
                None => keys(&["supports"]),
            }
        }
        TubeError::DofNotHeld { node, .. } | TubeError::NodeNotHeld { node, .. } => {
            match file.supports.iter().position(|s| s.node == *node) {
                Some(k) => vec![Seg::Key("supports"), Seg::Index(k), Seg::Key("kind")],
                None => keys(&["supports"]),
            }
        }
        TubeError::Unconstrained { .. } => {
            if file.supports.is_empty() {
                // `initial: Static(..)` asked for a static solve of a free tube.
                return blame(
                    &step.key(),
                    format!("{msg}: a static initial state needs supports"),
                );
            }
            keys(&["supports"])
        }
        TubeError::UnsupportedRestShape { .. } => keys(&["rest"]),
        _ => step.key(),
    };
    Blame { at, message: msg }
}

fn finite(v: V3) -> bool {
    v.0.is_finite() && v.1.is_finite() && v.2.is_finite()
}

/// The starting pose of `initial: Shape(..)` for a tube of `length` \[m\].
fn start_shape(sh: &super::ShapeSpec, length: f64) -> Result<crate::TubeShape, Blame> {
    let at = keys(&["initial", "points"]);
    if let Some(j) = sh.points.iter().position(|p| !finite(*p)) {
        let mut at = at;
        at.push(Seg::Index(j));
        return Err(blame(&at, format!("point {j} must be finite")));
    }
    if let Some(n) = sh.normal
        && !finite(n)
    {
        return Err(blame(&keys(&["initial", "normal"]), "must be finite"));
    }
    let pts: Vec<Vector3<f64>> = sh.points.iter().map(|p| v(*p)).collect();
    let shape =
        crate::TubeShape::through(&pts, sh.normal.map(v)).map_err(|e| blame(&at, e.to_string()))?;
    let l = shape.length();
    if (l - length).abs() > 0.01 * length {
        return Err(blame(
            &at,
            format!("the curve through them is {l} m long; the tube is {length} m (1 % allowed)"),
        ));
    }
    shape
        .resized(length, crate::shape::ShapeEnd::End)
        .map_err(|e| blame(&at, e.to_string()))
}

fn rest(spec: &RestSpec) -> Result<RestShape, Blame> {
    spec.shape().map_err(|e| {
        let mut at = keys(&["rest", e.key.name()]);
        if let RestKey::Point(j) = e.key {
            at.push(Seg::Index(j));
        }
        Blame {
            at,
            message: e.message,
        }
    })
}

/// The file's tube as a [`TubeSpec`] (its rest shape converted, blamed at
/// its key).
fn spec_of(file: &TubeFile) -> Result<TubeSpec, Blame> {
    Ok(file.spec_with(rest(&file.rest)?))
}

impl TubeFile {
    /// The tube this file describes (its `initial`, `loads` and `output`
    /// are the run's, not the tube's). A bad rest shape is an error naming
    /// its key (`rest.tangent`); the other fields are checked when the spec
    /// is built.
    pub fn spec(&self) -> crate::Result<TubeSpec> {
        Ok(self.spec_with(crate::spec::rest::to_shape(&self.rest)?))
    }

    /// The spec with its rest shape already converted.
    fn spec_with(&self, rest: RestShape) -> TubeSpec {
        TubeSpec {
            model: self.model,
            elements: self.elements,
            rest,
            supports: self.supports.clone(),
            integrator: self.integrator,
        }
    }
}

/// Apply loads `l`, found under `base` in the file (`loads` or `initial`).
fn apply(model: &mut dyn TubeModel, l: &LoadSpec, base: &'static str) -> Result<(), Blame> {
    let at = |tail: &[Seg]| {
        let mut p = vec![Seg::Key(base)];
        p.extend_from_slice(tail);
        p
    };
    let key = |k: &'static str| at(&[Seg::Key(k)]);
    let err = |p: Vec<Seg>| {
        move |e: TubeError| Blame {
            at: p,
            message: e.to_string(),
        }
    };
    model.clear_loads();
    let mut q = Vector3::zeros();
    if let Some(g) = l.gravity {
        if !finite(g) {
            return Err(blame(&key("gravity"), "must be finite"));
        }
        let m = model.spec().mass_per_length();
        q = v(g) * m;
        if !q.iter().all(|x| x.is_finite()) {
            return Err(blame(
                &key("gravity"),
                format!("its weight, gravity × {m:e} kg/m (the tube's mass a metre), overflows"),
            ));
        }
    }
    if let Some(d) = l.force_density {
        if !finite(d) {
            return Err(blame(&key("force_density"), "must be finite"));
        }
        q += v(d);
        if !q.iter().all(|x| x.is_finite()) {
            return Err(blame(
                &key("force_density"),
                "with the gravity's weight it overflows",
            ));
        }
    }
    let q_key = if l.force_density.is_some() || l.gravity.is_none() {
        key("force_density")
    } else {
        key("gravity")
    };
    model.set_force_density(q).map_err(err(q_key))?;
    if let Some(d) = l.torque_density
        && !finite(d)
    {
        return Err(blame(&key("torque_density"), "must be finite"));
    }
    model
        .set_torque_density(l.torque_density.map_or(Vector3::zeros(), v))
        .map_err(err(key("torque_density")))?;
    for (list, loads) in [("forces", &l.forces), ("torques", &l.torques)] {
        for (i, p) in loads.iter().enumerate() {
            let item = |k| at(&[Seg::Key(list), Seg::Index(i), Seg::Key(k)]);
            let r = if list == "forces" {
                model.add_point_force(p.s, v(p.value))
            } else {
                model.add_point_torque(p.s, v(p.value))
            };
            r.map_err(|e| {
                let k = match &e {
                    TubeError::ArcLengthOutOfRange { .. } => "s",
                    TubeError::InvalidParameter { field: "s", .. }
                    | TubeError::NonFinite { field: "s" } => "s",
                    _ => "value",
                };
                err(item(k))(e)
            })?;
        }
    }
    Ok(())
}

/// A given state's rows, checked: every entry finite, also once scaled by
/// the element length (`h f'`, `h² f''`).
fn check_given(g: &GivenSpec, h: f64) -> Result<(), Blame> {
    for (field, rows) in [
        ("position", Some(&g.position)),
        ("rotation", Some(&g.rotation)),
        ("velocity", g.velocity.as_ref()),
        ("angular_velocity", g.angular_velocity.as_ref()),
    ] {
        for (j, (a, b, c)) in rows.into_iter().flatten().enumerate() {
            let scaled = [a.0, a.1, a.2, b.0 * h, b.1 * h, b.2 * h]
                .into_iter()
                .chain([c.0, c.1, c.2].map(|x| x * h * h));
            if !(finite(*a) && finite(*b) && finite(*c) && scaled.clone().all(f64::is_finite)) {
                return Err(blame(
                    &[Seg::Key("initial"), Seg::Key(field), Seg::Index(j)],
                    format!(
                        "node {j}: value, d/ds and d²/ds² must be finite (also times h = {h:e} m)"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// A given state as scaled DOF rows (value, `h f'`, `h² f''` per node).
fn given_state(g: &GivenSpec, elements: usize, h: f64) -> (DofVector, DofVector) {
    let rows = |nodes: Option<&Vec<NodeSpec>>| -> Vec<[f64; 3]> {
        let mut out = vec![[0.0; 3]; 3 * (elements + 1)];
        if let Some(nodes) = nodes {
            for (j, (a, b, c)) in nodes.iter().enumerate() {
                out[3 * j] = [a.0, a.1, a.2];
                out[3 * j + 1] = [b.0 * h, b.1 * h, b.2 * h];
                out[3 * j + 2] = [c.0 * h * h, c.1 * h * h, c.2 * h * h];
            }
        }
        out
    };
    (
        DofVector {
            position: rows(Some(&g.position)),
            rotation: rows(Some(&g.rotation)),
        },
        DofVector {
            position: rows(g.velocity.as_ref()),
            rotation: rows(g.angular_velocity.as_ref()),
        },
    )
}

/// A time step whose powers the step matrices use (`dt²`, `dt³` and their
/// inverses) are finite normal numbers: about `1e-102 < dt < 1e102` s.
/// (A dt that is not finite or not positive is the core's to refuse.)
pub fn check_time_step(dt: f64) -> Result<(), String> {
    if !dt.is_finite() || dt <= 0.0 || (dt.powi(3).is_normal() && dt.powi(-3).is_normal()) {
        Ok(())
    } else {
        Err("dt³ and 1/dt³ must be finite normal numbers".into())
    }
}

/// Build the file's model, initial state and loads (`text`, `path` locate
/// errors: pass the text the file was parsed from).
///
/// Every error is located at the key the user wrote: core errors name
/// their field as the core knows it, mapped to the file's key by a table
/// (`KEYS` and one per parameter family), and the loads and node rows by
/// their place in their list. A failure derived from several inputs (a
/// matrix that is not positive definite, a static solve that does not
/// converge) is blamed on the first of the suspects (dt, the model's
/// parameters, the loads) whose typical value lets the build through (see
/// `diagnose`); else on the step's key.
pub fn build(file: &TubeFile, text: &str, path: &str) -> Result<BuiltTube, FileError> {
    let family = match file.model {
        ModelSpec::Paper(_) => Family::Paper,
        _ => Family::Beam,
    };
    match try_build(file) {
        Ok(model) => Ok(BuiltTube {
            model,
            file: file.clone(),
        }),
        Err(Failure::Blamed(b)) => Err(invalid(text, path, &b.at, b.message)),
        Err(Failure::Core(e, step)) => {
            let b = diagnose(file, family, &e, step)
                .or_else(|| outlying_point(file, &e, family))
                .unwrap_or_else(|| blame_core(&e, step, family, file));
            Err(invalid(text, path, &b.at, b.message))
        }
    }
}

/// What went wrong: already placed, or a core error of a step.
enum Failure {
    Blamed(Blame),
    Core(TubeError, Step),
}

impl From<Blame> for Failure {
    fn from(b: Blame) -> Self {
        Failure::Blamed(b)
    }
}

/// Errors the core derives from several inputs, whose field says nothing
/// about which of them: a matrix, a solve, or a beam's quantity derived
/// from its material and section ([`BEAM_DERIVED`]).
fn derived(e: &TubeError, family: Family) -> bool {
    match e {
        TubeError::NotPositiveDefinite { .. }
        | TubeError::IllConditioned { .. }
        | TubeError::NotConverged { .. }
        | TubeError::Diverged { .. }
        | TubeError::EnergyGrew { .. }
        | TubeError::Overflow { .. } => true,
        TubeError::InvalidParameter { field, .. }
        | TubeError::NonFinite { field }
        | TubeError::OutOfRange { field, .. } => {
            family == Family::Beam && BEAM_DERIVED.contains(field)
        }
        _ => false,
    }
}

/// A beam's quantities the core derives from several of the file's keys
/// (E, ν, the radii): diagnosed first, the table's key otherwise.
const BEAM_DERIVED: &[&str] = &[
    "stiffness",
    "twist_stiffness",
    "ea",
    "ei",
    "gj",
    "kga",
    "damping",
];

/// For a derived failure: the first suspect whose tame value lets the
/// build through, as a [`Blame`]. The suspects, in order: a dt above the
/// time a wave takes to cross an element; the model's parameters, the
/// farthest from a reference tube's first (the paper's benchmark, or the
/// 1 m soft cantilever), each set to the reference's value; then each load.
///
/// Each suspect is a build, a static solve too: a file of more than
/// [`DIAGNOSE_AT_FULL`] elements is diagnosed as the same file at
/// [`DIAGNOSE_ELEMENTS`] (supports at the same place along it), if that
/// fails the same way; else not at all.
fn diagnose(file: &TubeFile, family: Family, e: &TubeError, step: Step) -> Option<Blame> {
    if !derived(e, family) {
        return None;
    }
    let small;
    let file = if file.elements <= DIAGNOSE_AT_FULL {
        file
    } else {
        small = reduced(file)?;
        match try_build(&small) {
            Err(Failure::Core(e2, _))
                if std::mem::discriminant(&e2) == std::mem::discriminant(e) =>
            {
                &small
            }
            _ => return None,
        }
    };
    let mut suspects: Vec<(Vec<Seg>, TubeFile)> = Vec::new();
    let tame_dt = tame_dt(file);
    if file.integrator.dt > tame_dt {
        let mut f = file.clone();
        f.integrator.dt = tame_dt;
        suspects.push((keys(&["integrator", "dt"]), f));
    }
    let mut params: Vec<(f64, &'static str, TubeFile)> = Vec::new();
    for (key, reference) in reference_params(&file.model) {
        let mut f = file.clone();
        let Some(slot) = param_mut(&mut f.model, key) else {
            continue;
        };
        let value = *slot;
        if value == reference {
            continue;
        }
        *slot = reference;
        let far = if reference == 0.0 || value == 0.0 {
            (1.0 + value.abs()).log10()
        } else {
            (value / reference).abs().log10().abs()
        };
        params.push((if far.is_nan() { f64::INFINITY } else { far }, key, f));
    }
    params.sort_by(|a, b| b.0.total_cmp(&a.0));
    suspects.extend(
        params
            .into_iter()
            .map(|(_, key, f)| (vec![Seg::Key("model"), Seg::Key(key)], f)),
    );
    let mut loads = |base: &'static str, l: &LoadSpec, put: &dyn Fn(&mut TubeFile, LoadSpec)| {
        // Each point load (the first four) on its own.
        for (list, items) in [("forces", &l.forces), ("torques", &l.torques)] {
            for i in 0..items.len().min(4) {
                let mut cleared = l.clone();
                let v = if list == "forces" {
                    &mut cleared.forces
                } else {
                    &mut cleared.torques
                };
                v.remove(i);
                let mut f = file.clone();
                put(&mut f, cleared);
                suspects.push((
                    vec![
                        Seg::Key(base),
                        Seg::Key(list),
                        Seg::Index(i),
                        Seg::Key("value"),
                    ],
                    f,
                ));
            }
        }
        // Then each kind of load (a single point load's place first: it is
        // more precise than its list's).
        for (key, clear) in load_suspects(l) {
            let mut cleared = l.clone();
            clear(&mut cleared);
            let mut f = file.clone();
            put(&mut f, cleared);
            suspects.push((vec![Seg::Key(base), Seg::Key(key)], f));
        }
    };
    if let InitialSpec::Static(l) = &file.initial {
        loads("initial", l, &|f, l| f.initial = InitialSpec::Static(l));
    }
    loads("loads", &file.loads, &|f, l| f.loads = l);
    // Each suspect is a build (a static solve too): a bounded number.
    suspects.into_iter().take(MAX_SUSPECTS).find_map(|(at, f)| {
        try_build(&f).ok().map(|_| Blame {
            at,
            message: format!(
                "{e} (at {}; the file builds with a typical value of this key)",
                step_name(step)
            ),
        })
    })
}

/// A reference tube's parameters, by the file's keys.
fn reference_params(m: &ModelSpec) -> Vec<(&'static str, f64)> {
    match m {
        ModelSpec::Paper(_) => {
            let p = TubeParams::paper_benchmark();
            vec![
                ("length", p.length),
                ("inner_radius", p.inner_radius),
                ("outer_radius", p.outer_radius),
                ("stiffness", p.stiffness),
                ("twist_stiffness", p.twist_stiffness),
                ("density", p.density),
                ("damping", p.damping),
            ]
        }
        // The peer benchmark's soft rod (assets/soft_rod.tube.ron).
        _ => vec![
            ("length", 1.0),
            ("inner_radius", 0.0),
            ("outer_radius", 0.01),
            ("youngs_modulus", 1e6),
            ("poisson", 0.3),
            ("density", 1000.0),
            ("mass_damping", 0.0),
            ("stiffness_damping", 0.0),
        ],
    }
}

/// The model parameter a file key names.
fn param_mut<'m>(m: &'m mut ModelSpec, key: &str) -> Option<&'m mut f64> {
    match m {
        ModelSpec::Paper(p) => match key {
            "length" => Some(&mut p.length),
            "inner_radius" => Some(&mut p.inner_radius),
            "outer_radius" => Some(&mut p.outer_radius),
            "stiffness" => Some(&mut p.stiffness),
            "twist_stiffness" => Some(&mut p.twist_stiffness),
            "density" => Some(&mut p.density),
            "damping" => Some(&mut p.damping),
            _ => None,
        },
        ModelSpec::Timoshenko(b)
        | ModelSpec::EulerBernoulli(b)
        | ModelSpec::Rod(b)
        | ModelSpec::KirchhoffRod(b)
        | ModelSpec::Cable(b) => match key {
            "length" => Some(&mut b.length),
            "inner_radius" => Some(&mut b.inner_radius),
            "outer_radius" => Some(&mut b.outer_radius),
            "youngs_modulus" => Some(&mut b.youngs_modulus),
            "poisson" => Some(&mut b.poisson),
            "density" => Some(&mut b.density),
            "mass_damping" => Some(&mut b.mass_damping),
            "stiffness_damping" => Some(&mut b.stiffness_damping),
            _ => None,
        },
    }
}

/// For a derived failure of a fitted curve that no key's typical value
/// cures: the point whose removal shortens the polyline the most (an
/// outlier makes the curve's scale extreme).
fn outlying_point(file: &TubeFile, e: &TubeError, family: Family) -> Option<Blame> {
    let RestSpec::Points { points, .. } = &file.rest else {
        return None;
    };
    if !derived(e, family) || points.len() < 2 {
        return None;
    }
    let d = |a: V3, b: V3| (v(a) - v(b)).norm();
    let n = points.len();
    let saving = |j: usize| -> f64 {
        let p = points;
        match j {
            0 => d(p[0], p[1]),
            j if j == n - 1 => d(p[n - 2], p[n - 1]),
            j => d(p[j - 1], p[j]) + d(p[j], p[j + 1]) - d(p[j - 1], p[j + 1]),
        }
    };
    let j = (0..n).max_by(|&a, &b| saving(a).total_cmp(&saving(b)))?;
    Some(blame(
        &[Seg::Key("rest"), Seg::Key("points"), Seg::Index(j)],
        format!("{e} (the curve fitted through point {j}, the farthest out)"),
    ))
}

/// Largest file diagnosed at its own element count.
const DIAGNOSE_AT_FULL: usize = 64;
/// The element count a larger file is diagnosed at.
const DIAGNOSE_ELEMENTS: usize = 8;

/// `file` at [`DIAGNOSE_ELEMENTS`] elements, its supports at the nodes
/// nearest their place (`None` for a given state, whose rows are per node,
/// or supports that would merge).
fn reduced(file: &TubeFile) -> Option<TubeFile> {
    if matches!(file.initial, InitialSpec::Given(_)) {
        return None;
    }
    let (n, m) = (file.elements, DIAGNOSE_ELEMENTS);
    let mut f = file.clone();
    f.elements = m;
    for s in &mut f.supports {
        s.node = ((s.node as f64 * m as f64 / n as f64).round() as usize).min(m);
    }
    let mut nodes: Vec<usize> = f.supports.iter().map(|s| s.node).collect();
    nodes.sort_unstable();
    nodes.dedup();
    (nodes.len() == f.supports.len()).then_some(f)
}

/// Most builds a diagnosis tries.
const MAX_SUSPECTS: usize = 24;

fn step_name(step: Step) -> &'static str {
    match step {
        Step::Model => "the model's construction",
        Step::Acceleration => "the initial acceleration",
        Step::Static => "the static initial state",
        Step::State => "the given initial state",
    }
}

type Clear = fn(&mut LoadSpec);

/// The loads of `l`, each with what removes it.
fn load_suspects(l: &LoadSpec) -> Vec<(&'static str, Clear)> {
    let mut out: Vec<(&'static str, Clear)> = Vec::new();
    if l.gravity.is_some() {
        out.push(("gravity", |l| l.gravity = None));
    }
    if l.force_density.is_some() {
        out.push(("force_density", |l| l.force_density = None));
    }
    if l.torque_density.is_some() {
        out.push(("torque_density", |l| l.torque_density = None));
    }
    if !l.forces.is_empty() {
        out.push(("forces", |l| l.forces.clear()));
    }
    if !l.torques.is_empty() {
        out.push(("torques", |l| l.torques.clear()));
    }
    out
}

/// The time an axial wave takes to cross an element, `h / c` (1 ms when
/// that is not a positive number).
fn tame_dt(file: &TubeFile) -> f64 {
    let (length, c) = match file.model {
        ModelSpec::Paper(p) => (p.length, (p.stiffness / (p.density * p.area())).sqrt()),
        ModelSpec::Timoshenko(b)
        | ModelSpec::EulerBernoulli(b)
        | ModelSpec::Rod(b)
        | ModelSpec::KirchhoffRod(b)
        | ModelSpec::Cable(b) => (b.length, (b.youngs_modulus / b.density).sqrt()),
    };
    let t = length / file.elements.max(1) as f64 / c;
    if t.is_finite() && t > 0.0 { t } else { 1e-3 }
}

fn try_build(file: &TubeFile) -> Result<Box<dyn TubeModel>, Failure> {
    let model_err = |e: TubeError| Failure::Core(e, Step::Model);
    let spec = spec_of(file)?;
    let i = file.integrator;
    if i.dt.is_finite() && i.dt > 0.0 {
        check_time_step(i.dt)
            .map_err(|m| blame(&keys(&["integrator", "dt"]), format!("{:e} s: {m}", i.dt)))?;
    }
    let mut model = spec.build().map_err(model_err)?;
    if let InitialSpec::Static(l) = &file.initial {
        apply(model.as_mut(), l, "initial")?;
        model
            .solve_static()
            .map_err(|e| Failure::Core(e, Step::Static))?;
    }
    apply(model.as_mut(), &file.loads, "loads")?;
    match &file.initial {
        // set_state makes the acceleration consistent with the run's loads.
        InitialSpec::Given(g) => {
            let h = model.spec().element_length();
            check_given(g, h)?;
            let (x, v) = given_state(g, file.elements, h);
            model
                .set_state(&x, &v)
                .map_err(|e| Failure::Core(e, Step::State))?;
        }
        InitialSpec::Shape(sh) => {
            let shape = start_shape(sh, model.spec().length())?;
            model
                .set_shape(&shape)
                .map_err(|e| Failure::Core(e, Step::State))?;
            if sh.settle {
                model
                    .solve_static()
                    .map_err(|e| Failure::Core(e, Step::Static))?;
                model
                    .recompute_acceleration()
                    .map_err(|e| Failure::Core(e, Step::Acceleration))?;
            }
        }
        InitialSpec::Static(_) | InitialSpec::Rest => model
            .recompute_acceleration()
            .map_err(|e| Failure::Core(e, Step::Acceleration))?,
    }
    Ok(model)
}
