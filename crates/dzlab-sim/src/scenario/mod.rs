//! # Scenario files (TOML)
//!
//! A scenario states everything of a run: plant and its parameters, friction, disturbance,
//! reference, initial state, actuator (dead zone and saturation) per joint, controller kind, gains,
//! the nominal model the controller believes and its estimator settings, timing, metric settings
//! and divergence limits. Unknown keys are errors. A few optional keys have a default, documented on
//! its field (and stated in the built-in files where it matters to a result): the free-text
//! `description`; `[output]` (every sample, CSV); `[controller] precision` (`"f64"`); a chain's
//! `[plant] tip` (the end of the unique longest chain; an error when that is ambiguous), `base`
//! (absent: the whole tree; given: only the path from it to `tip`, whose default is then the one
//! chain end under `base`), `locked` (the joints off that
//! path at 0), `mimic` (`"coupled"`) and `inertia` (`"warn"`); `[metrics] bands` (`[0.05, 0.02]`);
//! `[limits] joints` (`"warn"`, [`crate::joint_limits`]); and tables that only some choices
//! need (a boundary layer only for `switching = "boundary_layer"`, …).
//!
//! The arm is `[plant] kind = "two_link"` (the closed form of seed 000 eq. 49) or a chain read from a
//! file, its joint count `N` taken from the file and dispatched onto a monomorphised
//! `ChainModel<N>` ([`Scenario::build_arm`], `N = 1 …` [`MAX_CHAIN_JOINTS`]); every per-joint
//! vector must then have `N` entries:
//!
//! ```toml
//! [plant]
//! kind = "urdf"                          # or "dh" (a DH table in TOML), or "two_link"
//! file = "../models/mh24_class.urdf"     # relative to this scenario file
//! inertia = "warn"                       # or "reject": a body whose inertia is not physical
//! armature = [2.0, 2.0, 1.0, 0.3, 0.3, 0.1]
//! gravity = [0.0, 0.0, -9.81]
//!
//! [controller.nominal]
//! plant = { kind = "same_as_plant" }     # or a model of the same kind and joint count
//! friction = { coulomb = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], viscous = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0] }
//!
//! [reference]                            # or [[reference]] sums of sines, one per joint
//! kind = "table"                         # or "cartesian_line" (see ReferenceKindSpec)
//! file = "pass.csv"
//! time = "t"
//! columns = ["q1", "q2", "q3", "q4", "q5", "q6"]
//! ```
//!
//! Loading is `parse → override (--set) → deserialize → validate → build`. Every failure is a
//! [`ScenarioError`] whose `Display` is one line naming the file, the field and the allowed range.

mod build;
pub mod controllers;
pub mod overrides;
mod parse;
mod schema;
mod tagged;
mod validate;

pub use build::*;
pub use controllers::{ActorCriticController, DiscretePdController, PdController, RasmcController};
pub use controllers::{AnyController, AnyState, ControllerKind, ControllerKindSpec, ControllerSpec};
pub use controllers::{GoalController, RobustSatController, SaturatedPController, SmcController};
pub use overrides::*;
pub use parse::*;
pub use schema::*;
pub use validate::{MASS_MATRIX_CONDITION_WARNING, Validator, mass_matrix_warning, spd_condition_number};

use std::path::{Path, PathBuf};

/// Number of joints of the built-in plants (2-link arm).
pub const JOINTS: usize = 2;

/// Largest joint count of a fixed-size chain: chains are monomorphised for `N = 1 …` this
/// (stack storage, every controller); a file with more joints runs on the heap-sized path
/// ([`HeapBuilt`]).
pub const MAX_CHAIN_JOINTS: usize = 7;

/// Largest joint count of a heap-sized chain: loading validates the mass matrix by a dense
/// Cholesky factorisation, `O(n³)` (≈ 3·10⁹ operations, a few seconds, at this size); a file
/// with more joints is rejected with an error naming it, counted right after parsing (before any
/// `O(n²)` storage or `O(n³)` work).
pub const MAX_HEAP_JOINTS: usize = 2048;

/// Resolves a path written in a scenario file: relative paths are taken from the scenario file's
/// folder, absolute ones as they are. The one place where scenario-relative files are found.
pub fn resolve_relative(scenario_file: &Path, rel: &str) -> PathBuf {
    let r = Path::new(rel);
    if r.is_absolute() {
        return r.to_path_buf();
    }
    scenario_file.parent().unwrap_or(Path::new("")).join(r)
}

/// Reads the file `rel` named by the scenario `scenario_file` (a model, a CSV table): relative to
/// the scenario's folder ([`resolve_relative`]), or, for a built-in scenario (named
/// `scenarios/NAME (built in)`, see [`crate::builtin`]), the built-in file it resolves to. Returns
/// the text and the name to use in messages.
pub fn read_relative(scenario_file: &str, rel: &str) -> Result<(String, String), FileReadError> {
    if let Some(base) = crate::builtin::unlabel(scenario_file) {
        let path = crate::builtin::resolve(base, rel);
        return match crate::builtin::get(&path) {
            Some(text) => Ok((text.to_string(), crate::builtin::label(&path))),
            None => Err(FileReadError { name: crate::builtin::label(&path), message: "no such built-in file".into() }),
        };
    }
    let path = resolve_relative(Path::new(scenario_file), rel);
    let name = path.display().to_string();
    match crate::file::read_text(&path) {
        Ok(t) => Ok((t, name)),
        Err(e) => Err(FileReadError { name, message: format!("cannot read: {e}") }),
    }
}

/// A file named by a scenario could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{name}: {message}")]
pub struct FileReadError {
    /// The file as named in messages.
    pub name: String,
    /// What went wrong.
    pub message: String,
}

/// A scenario error; `Display` is one line naming the file and the field.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{}: cannot read: {}", ol(.file), ol(.message))]
    Io {
        /// Path.
        file: String,
        /// OS message.
        message: String,
    },
    /// TOML syntax or schema error (unknown key, wrong type, missing field).
    #[error("{}{}: {}", ol(.file), ol(.location), ol(.message))]
    Parse {
        /// Path.
        file: String,
        /// `:line:col` where known.
        location: String,
        /// Message from the TOML parser, on one line.
        message: String,
    },
    /// A value outside its allowed range.
    #[error("{}: `{}` = {}: {}", ol(.file), ol(.field), ol(.value), ol(&dzlab_core::error::Allowed::of_text(.value, .allowed).to_string()))]
    Invalid {
        /// Path.
        file: String,
        /// Dotted field path.
        field: String,
        /// Rejected value.
        value: String,
        /// Allowed range.
        allowed: String,
    },
    /// A model or data file referenced by the scenario was rejected.
    #[error("{}: `{}`: {}", ol(.file), ol(.field), ol(.message))]
    File {
        /// The scenario.
        file: String,
        /// Field naming the file.
        field: String,
        /// What is wrong (names the referenced file).
        message: String,
    },
    /// A bad `--set` assignment.
    #[error("{}: --set {}: {}", ol(.file), ol(.assignment), ol(.message))]
    Override {
        /// Path.
        file: String,
        /// The assignment as given.
        assignment: String,
        /// What is wrong.
        message: String,
    },
    /// A run was stopped by the process-wide interrupt request ([`crate::engine::interrupt`]),
    /// so a study's results would be partial.
    #[error("interrupted")]
    Interrupted,
}

/// Prints a loader warning on stderr once per process (a command builds its scenario more than
/// once: checks, then the run).
fn warn_once(line: &str) {
    static SEEN: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
    let mut seen = SEEN.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    if !seen.iter().any(|s| s == line) {
        eprintln!("{line}");
        seen.push(line.to_string());
    }
}

/// `s` with its line breaks as spaces: a [`ScenarioError`] is one line whatever its parts hold
/// (a value written back from a multi-line TOML table, a file name with a newline). Text without
/// line breaks is unchanged.
fn ol(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains(['\n', '\r']) { s.replace(['\n', '\r'], " ").into() } else { s.into() }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Most samples of a Cartesian-line reference's IK table (`reference.kind = "cartesian_line"`).
pub const MAX_IK_SAMPLES: f64 = 1e7;

fn plant_kind(p: &PlantSpec) -> &'static str {
    match p {
        PlantSpec::TwoLink { .. } => "\"two_link\"",
        PlantSpec::TwoLinkInertial { .. } => "\"two_link_inertial\"",
        PlantSpec::Urdf { .. } => "\"urdf\"",
        PlantSpec::Dh { .. } => "\"dh\"",
        PlantSpec::SameAsPlant => "\"same_as_plant\"",
    }
}

fn plant_file(p: &PlantSpec) -> &str {
    match p {
        PlantSpec::Urdf { file, .. } | PlantSpec::Dh { file, .. } => file,
        _ => "",
    }
}
