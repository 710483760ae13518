//! Tube description files: a tube, its loads, its initial state, its
//! stepping and what to output, in RON (as Bevy assets use).
//!
//! ```ron
//! // The paper's release scenario (model.md), pinned at s = 0.
//! (
//!     model: Paper((length: 12.0, inner_radius: 0.2, outer_radius: 0.5,
//!                   stiffness: 1.0, twist_stiffness: 1.0, density: 1.0, damping: 0.5)),
//!     elements: 32,
//!     rest: Straight(origin: (0.0, 0.0, 0.0), tangent: (1.0, 0.0, 0.0)),
//!     supports: [(node: 0, kind: Fixed, holds: Both)],
//!     initial: Static((forces: [(s: 12.0, value: (0.0, 0.2, 0.0))])),
//!     loads: (),
//!     integrator: (dt: 0.005),
//!     output: (steps: 1000, every: 10, csv: ["time", "tip_y"]),
//! )
//! ```
//!
//! # Schema
//!
//! | field | type | meaning |
//! |---|---|---|
//! | `model` | `Paper((length, inner_radius, outer_radius, stiffness, twist_stiffness, density, damping))` \| `Timoshenko(beam)` \| `EulerBernoulli(beam)` \| `Rod(beam)` \| `KirchhoffRod(beam)` \| `Cable(beam)` | the energy (`Rod`: large deformation; `KirchhoffRod`: large deformation, shear-rigid; `Cable`: the shear-rigid rod in real time, `RodOptions::real_time`); `beam` = `(length, inner_radius, outer_radius, youngs_modulus, poisson, density, mass_damping: 0, stiffness_damping: 0)` (SI: m, Pa, kg/m³, 1/s, s) |
//! | `elements` | integer, `1..=`[`MAX_FILE_ELEMENTS`] | `Nelt` |
//! | `rest` | `Straight(origin, tangent, normal?)` \| `Arc(origin, tangent, normal?, radius)` \| `Helix(origin, tangent, normal?, radius, pitch)` \| `Points(points: [..], normal?)` | rest shape (m); `normal` picks the rest frame's x axis; a curved shape takes the curved model; `Points` fixes the length |
//! | `supports` | `[(node, kind: Fixed \| PaperClamp, holds: Both \| Position \| Rotation)]` | default `[]` |
//! | `loads` | `(gravity?, forces: [(s, value)], torques: [(s, value)], force_density?, torque_density?)` | during the run (N, N·m, N/m, m/s²); default none |
//! | `initial` | `Rest` \| `Static(loads)` \| `Given((position, rotation, velocity?, angular_velocity?))` \| `Shape((points, normal?, settle: false))` | at rest in the rest shape; the static state under `loads` released at t = 0; a given state, one `(value, d/ds, d²/ds²)` per node and field; or at rest in a pose through `points` (m; its length the tube's within 1 %), any rest shape, `settle` solving for equilibrium under the run's loads from there |
//! | `integrator` | `(dt, beta1: 0.5, beta2: 0.5)` | Newmark (s) |
//! | `output` | `(steps, every: 1, csv: [names])` | steps to run ≤ [`MAX_FILE_STEPS`], CSV row period, CSV columns from [`CSV_QUANTITIES`] |
//!
//! # Caps
//!
//! A file cannot ask for more than [`MAX_FILE_ELEMENTS`] elements
//! ([`MAX_FILE_ROD_ELEMENTS`] for the large-deformation rods),
//! [`MAX_FILE_STEPS`] steps, [`MAX_FILE_WORK`] element-steps in all, each
//! weighed by its model's cost ([`TubeFile::work_weight`]),
//! [`MAX_FILE_LOADS`] point loads or [`crate::geometry::MAX_REST_POINTS`]
//! points, nor be longer than [`MAX_FILE_BYTES`]: a hostile file is an error,
//! not an exhausted machine.
//!
//! # Errors
//!
//! [`FileError`] names the file, the line and column, the field and the
//! accepted range: syntax errors from the RON parser's position, invalid
//! values at the key the user wrote (or the list element: the third
//! force, the node of a given state). Keys are found by their path in the
//! file's structure (`loads.forces[2].value`), so a word in a comment or
//! a string, or a key of the same name elsewhere, is never blamed. The
//! core's errors name their field as the core knows it (`damping`,
//! `stiffness`, `rest.frame`); a table maps each to the file's key (a
//! beam's `damping` is its `mass_damping`). A failure derived from several
//! inputs (a matrix that is not positive definite, a static solve that
//! diverges, a beam's rigidity that underflows) is blamed on the first
//! suspect key whose typical value lets the file build (dt, the model's
//! parameters from the most extreme, the loads). A UTF-8 byte-order mark
//! at the start is skipped.
//!
//! # Reading
//!
//! [`TubeFile::read_source`] reads at most [`MAX_FILE_BYTES`] bytes
//! whatever the file claims, once: `-` (or `/dev/stdin`) is the standard
//! input, `/dev/fd/N` (a shell's `<(generate)`) is read as it is, and any
//! other path must be a regular file: a named FIFO (whose open would block
//! until a writer comes), a device or a directory is refused up front.

mod build;
mod locate;

pub use build::{BuiltTube, build, check_time_step};

use locate::Seg;
use serde::Deserialize;
use thiserror::Error;

/// Most elements a file may ask for.
pub const MAX_FILE_ELEMENTS: usize = 1 << 16;
/// Most steps a file may ask for.
pub const MAX_FILE_STEPS: u64 = 10_000_000;
/// Most `elements × steps × weight` a file may ask for (a few minutes of
/// work), the weight an element-step's cost against the straight paper
/// model's ([`TubeFile::work_weight`]).
pub const MAX_FILE_WORK: u64 = 2_000_000_000;
/// Most elements a file may ask of a large-deformation rod (its set-up's
/// memory and its step's cost an element are far above the linear models').
pub const MAX_FILE_ROD_ELEMENTS: usize = 1 << 12;
/// Most point forces plus point torques.
pub const MAX_FILE_LOADS: usize = 4096;
/// Largest file accepted \[bytes\].
pub const MAX_FILE_BYTES: usize = 8 << 20;
/// The CSV columns a file may ask for.
pub const CSV_QUANTITIES: [&str; 11] = [
    "time", "tip_x", "tip_y", "tip_z", "tip_rx", "tip_ry", "tip_rz", "kinetic", "elastic",
    "energy", "steps",
];

pub use crate::spec::rest::V3;

/// The whole file (see the module docs for the schema).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TubeFile {
    /// The energy and its parameters.
    pub model: ModelSpec,
    /// `Nelt`.
    pub elements: usize,
    /// The rest shape \[m\] (default: straight from the origin along +x).
    #[serde(default)]
    pub rest: RestSpec,
    #[serde(default)]
    /// The supports (default none).
    pub supports: Vec<crate::Support>,
    #[serde(default)]
    /// Loads during the run (default none).
    pub loads: LoadSpec,
    #[serde(default)]
    /// The initial state (default at rest).
    pub initial: InitialSpec,
    /// Time step and Newmark parameters.
    pub integrator: crate::Newmark,
    /// How long to run and what to write.
    pub output: OutputSpec,
}

/// A physical model's record in a file: [`crate::spec::Elastic`].
pub type BeamSpec = crate::spec::Elastic;
/// The `model` of a file: [`crate::spec::Model`].
pub type ModelSpec = crate::spec::Model;
pub use crate::spec::RestSpec;

/// A point load at arc length `s` \[m\].
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    /// Arc length \[m\].
    pub s: f64,
    /// The load \[N or N·m\], global.
    pub value: V3,
}

/// Loads: gravity, point loads, densities (global).
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    /// \[m/s²\], acting on the tube's mass.
    #[serde(default)]
    pub gravity: Option<V3>,
    /// Point forces \[N\].
    #[serde(default)]
    pub forces: Vec<PointSpec>,
    /// Point torques \[N·m\].
    #[serde(default)]
    pub torques: Vec<PointSpec>,
    /// Uniform force density \[N/m\] (on top of gravity).
    #[serde(default)]
    pub force_density: Option<V3>,
    /// Uniform torque density \[N·m/m\].
    #[serde(default)]
    pub torque_density: Option<V3>,
}

/// The state at `t = 0`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
pub enum InitialSpec {
    #[default]
    /// At rest in the rest shape.
    Rest,
    /// The static state under these loads, released at `t = 0`.
    Static(LoadSpec),
    /// A given state.
    Given(GivenSpec),
    /// At rest in a pose through points, whatever the rest shape (see
    /// [`ShapeSpec`]).
    Shape(ShapeSpec),
}

/// A starting pose through points (global \[m\]): the fitted curve's
/// length must be the tube's within 1 % (it is then trimmed or extended
/// straight at the far end to the exact length); supports hold their nodes
/// where the pose puts them.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShapeSpec {
    /// The points, in order \[m\].
    pub points: Vec<V3>,
    #[serde(default)]
    /// The sections' first axis at `s = 0` (default: any normal).
    pub normal: Option<V3>,
    #[serde(default)]
    /// Solve for static equilibrium under the run's loads from this pose
    /// first (default: start at rest in it).
    pub settle: bool,
}

/// A node's value, `d/ds` and `d²/ds²` (global; m, 1, 1/m or rad, rad/m, rad/m²).
pub type NodeSpec = (V3, V3, V3);

/// An explicit initial state: one entry per node (`Nelt + 1`) for each
/// field; velocities default to zero.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GivenSpec {
    /// Displacement per node.
    pub position: Vec<NodeSpec>,
    /// Rotation per node.
    pub rotation: Vec<NodeSpec>,
    #[serde(default)]
    /// Velocity per node (default zero).
    pub velocity: Option<Vec<NodeSpec>>,
    #[serde(default)]
    /// Angular velocity per node (default zero).
    pub angular_velocity: Option<Vec<NodeSpec>>,
}

fn one() -> u64 {
    1
}

/// Run length and CSV output.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Steps to run.
    pub steps: u64,
    #[serde(default = "one")]
    /// Write a CSV row every this many steps (default 1).
    pub every: u64,
    #[serde(default)]
    /// CSV columns, from `CSV_QUANTITIES`.
    pub csv: Vec<String>,
}

/// What can go wrong with a file.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum FileError {
    /// The file could not be read, is longer than [`MAX_FILE_BYTES`] or is
    /// not a regular file (see [`TubeFile::read_source`]).
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's message.
        message: String,
    },
    /// Not valid RON, or not this schema (unknown or missing field, wrong type).
    #[error("{path}:{line}:{column}: {message}")]
    Syntax {
        /// The file.
        path: String,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A value out of its range. `line`/`column` point at the field's key
    /// in the file (for a key left to its default, at the nearest enclosing
    /// key, the message says so; never 0).
    #[error("{path}:{line}:{column}: field `{field}`: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// The field.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// A file's text as read, with the name its errors give it.
#[derive(Clone, Debug, PartialEq)]
pub struct Source {
    /// The path as given, or `<stdin>` for `-`.
    pub name: String,
    /// The whole text (at most [`MAX_FILE_BYTES`] bytes).
    pub text: String,
}

/// Whether `path` names the process's standard input (`-`, `/dev/stdin`
/// or `/dev/fd/0`): read from it directly, once.
fn is_stdin(path: &std::path::Path) -> bool {
    ["-", "/dev/stdin", "/dev/fd/0", "/proc/self/fd/0"]
        .iter()
        .any(|s| path.as_os_str() == *s)
}

/// Whether `path` names a descriptor this process already holds open
/// (`/dev/fd/N`, as a shell's process substitution `<(generate)` passes):
/// its other end is already there, so it is read (capped) whatever it is.
fn is_descriptor(path: &std::path::Path) -> bool {
    path.starts_with("/dev/fd") || path.starts_with("/proc/self/fd")
}

impl TubeFile {
    /// Parse `text` (`path` names it in errors). Checks the syntax, the
    /// schema and the caps; [`build`] checks the physics. A UTF-8
    /// byte-order mark at the start is skipped (columns on line 1 count
    /// from the character after it, as editors show them).
    pub fn parse(text: &str, path: &str) -> Result<Self, FileError> {
        if text.len() > MAX_FILE_BYTES {
            return Err(FileError::Invalid {
                path: path.into(),
                line: 1,
                column: 1,
                field: "file".into(),
                message: format!("{} bytes: at most {MAX_FILE_BYTES}", text.len()),
            });
        }
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let file: TubeFile = ron::Options::default()
            .with_recursion_limit(64)
            .from_str(text)
            .map_err(|e| FileError::Syntax {
                path: path.into(),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })?;
        file.check_caps(text, path)?;
        Ok(file)
    }

    /// Read a file's text, once: at most [`MAX_FILE_BYTES`] bytes are read
    /// whatever the file claims (`/dev/zero` is an error, not an exhausted
    /// machine), and the text must be UTF-8 (else a syntax error at the
    /// first bad byte).
    ///
    /// `-` (and `/dev/stdin`, `/dev/fd/0`) is the standard input, read
    /// directly; `/dev/fd/N` (a shell's `<(generate)`) is read whatever it
    /// is, since this process holds it open already. Any other path must
    /// be a regular file: a named FIFO, a device, a socket or a directory
    /// is refused before it is opened, because opening a FIFO with no
    /// writer blocks forever and a device may never end. Such a stream can
    /// be piped in as `-` instead; what it sends is still capped.
    pub fn read_source(path: &std::path::Path) -> Result<Source, FileError> {
        use std::io::Read;
        let stdin = is_stdin(path);
        let name = if path.as_os_str() == "-" {
            "<stdin>".to_string()
        } else {
            path.display().to_string()
        };
        let io = |e: std::io::Error| FileError::Io {
            path: name.clone(),
            message: e.to_string(),
        };
        let too_long = |n: u64| FileError::Io {
            path: name.clone(),
            message: format!("{n} bytes or more: at most {MAX_FILE_BYTES}"),
        };
        let not_regular = || FileError::Io {
            path: name.clone(),
            message: "not a regular file (a FIFO, a device, a socket or a directory): \
                      pipe its content to `-` (stdin) instead"
                .into(),
        };
        let cap = MAX_FILE_BYTES as u64;
        let mut bytes = Vec::new();
        if stdin {
            std::io::stdin()
                .lock()
                .take(cap + 1)
                .read_to_end(&mut bytes)
                .map_err(io)?;
        } else if is_descriptor(path) {
            std::fs::File::open(path)
                .map_err(io)?
                .take(cap + 1)
                .read_to_end(&mut bytes)
                .map_err(io)?;
        } else {
            let meta = std::fs::metadata(path).map_err(io)?;
            if !meta.is_file() {
                return Err(not_regular());
            }
            if meta.len() > cap {
                return Err(too_long(meta.len()));
            }
            let file = std::fs::File::open(path).map_err(io)?;
            // Replaced by something else between the two looks: refuse it too.
            if !file.metadata().map_err(io)?.is_file() {
                return Err(not_regular());
            }
            file.take(cap + 1).read_to_end(&mut bytes).map_err(io)?;
        }
        if bytes.len() as u64 > cap {
            return Err(too_long(bytes.len() as u64));
        }
        let text = String::from_utf8(bytes).map_err(|e| {
            let good = &e.as_bytes()[..e.utf8_error().valid_up_to()];
            // Valid up to there: count lines and characters.
            let good = std::str::from_utf8(good).unwrap_or_default();
            let line = good.matches('\n').count() + 1;
            let column = good.rsplit('\n').next().unwrap_or("").chars().count() + 1;
            FileError::Syntax {
                path: name.clone(),
                line,
                column,
                message: "not UTF-8 text".into(),
            }
        })?;
        Ok(Source { name, text })
    }

    /// Read and parse a file (see [`TubeFile::read_source`]; to build it,
    /// pass the same [`Source`] text to [`build`], which locates its errors
    /// in it).
    pub fn read(path: &std::path::Path) -> Result<Self, FileError> {
        let src = Self::read_source(path)?;
        Self::parse(&src.text, &src.name)
    }

    /// The cost of one element-step of this file's model against the
    /// straight paper model's, rounded up from the step benchmarks
    /// (`cargo bench -p tube_bench --bench step`, `tube-bench cable`; the
    /// figures are in README and docs/benchmarks.md).
    pub fn work_weight(&self) -> u64 {
        let straight = matches!(self.rest, RestSpec::Straight { .. });
        match &self.model {
            ModelSpec::Paper(_) if straight => 1,
            ModelSpec::Timoshenko(_) | ModelSpec::EulerBernoulli(_) if straight => 8,
            ModelSpec::Paper(_) | ModelSpec::Timoshenko(_) | ModelSpec::EulerBernoulli(_) => 20,
            ModelSpec::Cable(_) => 60,
            ModelSpec::KirchhoffRod(_) => 200,
            ModelSpec::Rod(_) => 700,
        }
    }

    fn check_caps(&self, text: &str, path: &str) -> Result<(), FileError> {
        use Seg::{Index, Key};
        let fail = |at: &[Seg], msg: String| Err(invalid(text, path, at, msg));
        let rod = matches!(
            self.model,
            ModelSpec::Rod(_) | ModelSpec::KirchhoffRod(_) | ModelSpec::Cable(_)
        );
        let max_elements = if rod {
            MAX_FILE_ROD_ELEMENTS
        } else {
            MAX_FILE_ELEMENTS
        };
        if self.elements == 0 || self.elements > max_elements {
            return fail(
                &[Key("elements")],
                format!("{} not in 1..={max_elements}", self.elements),
            );
        }
        let steps = [Key("output"), Key("steps")];
        if self.output.steps > MAX_FILE_STEPS {
            return fail(
                &steps,
                format!("{} above the cap {MAX_FILE_STEPS}", self.output.steps),
            );
        }
        let weight = self.work_weight();
        let work = self.output.steps as u128 * self.elements as u128 * weight as u128;
        if work > MAX_FILE_WORK as u128 {
            return fail(
                &steps,
                format!(
                    "elements × steps × {weight} (this model's cost of an element-step against the straight paper model's) = {work} above the cap {MAX_FILE_WORK}"
                ),
            );
        }
        if self.output.every == 0 {
            return fail(&[Key("output"), Key("every")], "must be >= 1".into());
        }
        if let Some((i, q)) = self
            .output
            .csv
            .iter()
            .enumerate()
            .find(|(_, q)| !CSV_QUANTITIES.contains(&q.as_str()))
        {
            return fail(
                &[Key("output"), Key("csv"), Index(i)],
                format!("unknown quantity `{q}`: one of {CSV_QUANTITIES:?}"),
            );
        }
        let loads = |l: &LoadSpec| l.forces.len() + l.torques.len();
        let initial = match &self.initial {
            InitialSpec::Static(l) => loads(l),
            InitialSpec::Rest | InitialSpec::Given(_) | InitialSpec::Shape(_) => 0,
        };
        if let InitialSpec::Shape(s) = &self.initial
            && !(2..=crate::geometry::MAX_REST_POINTS).contains(&s.points.len())
        {
            return fail(
                &[Key("initial"), Key("points")],
                format!(
                    "{} points: a starting pose takes 2..={}",
                    s.points.len(),
                    crate::geometry::MAX_REST_POINTS
                ),
            );
        }
        if let InitialSpec::Given(g) = &self.initial {
            let n = self.elements + 1;
            for (field, rows) in [
                ("position", Some(&g.position)),
                ("rotation", Some(&g.rotation)),
                ("velocity", g.velocity.as_ref()),
                ("angular_velocity", g.angular_velocity.as_ref()),
            ] {
                if let Some(rows) = rows
                    && rows.len() != n
                {
                    return fail(
                        &[Key("initial"), Key(field)],
                        format!("{} nodes given, the tube has {n} (Nelt + 1)", rows.len()),
                    );
                }
            }
        }
        if loads(&self.loads) + initial > MAX_FILE_LOADS {
            let at = if loads(&self.loads) > 0 {
                [Key("loads"), Key("forces")]
            } else {
                [Key("initial"), Key("forces")]
            };
            return fail(&at, format!("more than {MAX_FILE_LOADS} point loads"));
        }
        Ok(())
    }
}

/// A [`FileError::Invalid`] at `at` in `text`: the place of the key (or
/// list element) `at` names, the field named by its last key. A key the
/// file leaves to its default is located at the nearest enclosing key the
/// file has (and the message says so); a file with none of them, at its
/// first value. Never `0:0`.
pub(crate) fn invalid(text: &str, path: &str, at: &[Seg], message: String) -> FileError {
    let field = at
        .iter()
        .rev()
        .find_map(|s| match s {
            Seg::Key(k) => Some(*k),
            Seg::Index(_) => None,
        })
        .unwrap_or("file");
    let (pos, message) = match locate::locate(text, at) {
        Some((pos, true)) => (pos, message),
        Some((pos, false)) => (
            pos,
            format!("{message} (`{field}` is not in the file: its default)"),
        ),
        None => (locate::start(text), message),
    };
    FileError::Invalid {
        path: path.into(),
        line: pos.line,
        column: pos.column,
        field: field.into(),
        message,
    }
}

#[cfg(test)]
mod tests;
