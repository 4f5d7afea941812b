//! # Untrusted input: the entry points the fuzz targets and property tests drive
//!
//! Each function takes what a user can hand dzlab — a scenario text, a `--set` assignment, a
//! URDF or DH model text, a CSV log — and goes through exactly what the commands do before they
//! run anything (parse, validate, build; for a log, parse and identify). The contract checked by
//! `crates/dzlab-sim/fuzz` (cargo-fuzz) and `tests/inputs_proptest.rs` (proptest): no input
//! panics, and every rejection is one line (its `Display` holds no line break).
//!
//! Scenario texts are named [`FUZZ_FILE`], a built-in name, so the model and table files they
//! refer to resolve among the built-in files ([`crate::builtin`]) rather than on the disk.

use crate::builtin;
use crate::kind::ScenarioKind;
use crate::scenario::{MAX_CHAIN_JOINTS, Scenario, ScenarioError};
use crate::teleop::TeleopScenario;
use crate::teleop::identify::{IdentifySettings, LogColumns, LogError, identify, read_log_delimited};
use crate::urdf::{ChainDescription, DhSpec, UrdfError};
use dzlab_core::Vector;
use dzlab_core::dynamics::Manipulator;
use std::path::Path;

/// Why an untrusted input was refused: the error of the reader that refused it (its `Display` is
/// that reader's one-line message).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// A scenario text or `--set` assignment.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A URDF or DH model.
    #[error(transparent)]
    Model(#[from] UrdfError),
    /// A `dzlab identify` log.
    #[error(transparent)]
    Log(#[from] LogError),
    /// [`builtin_with_set`] was given a name that is not a built-in scenario.
    #[error("{path}: no such built-in scenario")]
    NoBuiltin {
        /// `scenarios/NAME`.
        path: String,
    },
    /// A model with more movable joints than a fixed-size chain holds.
    #[error("model: {joints} movable joints; allowed 1 ..= {MAX_CHAIN_JOINTS}")]
    JointCount {
        /// Movable joints of the model.
        joints: usize,
    },
}

/// The name under which [`scenario_text`] loads a text: a built-in scenario's.
pub const FUZZ_FILE: &str = "scenarios/fuzz.toml (built in)";

/// Loads, validates and builds `text` as a scenario of any kind with `set` applied (`--set`
/// assignments), as `dzlab run` does before it runs.
pub fn scenario_text(text: &str, set: &[String]) -> Result<(), InputError> {
    load(text, FUZZ_FILE, set)
}

/// The built-in scenario `scenarios/NAME` with `assignment` applied as `--set` does.
pub fn builtin_with_set(name: &str, assignment: &str) -> Result<(), InputError> {
    let path = format!("scenarios/{name}");
    let text = builtin::get(&path).ok_or_else(|| InputError::NoBuiltin { path: path.clone() })?;
    load(text, &builtin::label(&path), &[assignment.to_string()])
}

/// Names of the built-in scenarios (`scenarios/NAME`).
pub fn builtin_scenarios() -> Vec<&'static str> {
    // The top-level files: the arm and rig scenarios this entry point reads. `scenarios/servo/`
    // (servo replay/fit files, fit.json, the compensation study) has schemas of its own.
    builtin::FILES.iter().filter_map(|(p, _)| p.strip_prefix("scenarios/")).filter(|p| !p.contains('/')).collect()
}

fn load(text: &str, file: &str, set: &[String]) -> Result<(), InputError> {
    match ScenarioKind::detect(text, file)? {
        ScenarioKind::Arm => {
            Scenario::from_toml_str(text, file, set)?;
        }
        ScenarioKind::Teleop => {
            TeleopScenario::from_toml_str(text, file, set)?.build(Path::new(file))?;
        }
    }
    Ok(())
}

/// Reads a chain model, URDF (`urdf = true`) or a DH table (TOML), builds the fixed-size model
/// for its joint count and evaluates its dynamics at rest, as a chain scenario does.
pub fn chain_text(text: &str, urdf: bool) -> Result<(), InputError> {
    let d = if urdf {
        ChainDescription::from_urdf_str(text, "model.urdf")
    } else {
        DhSpec::from_toml_str(text, "model.toml")
    }?;
    fn eval<const N: usize>(d: &ChainDescription) -> Result<(), InputError> {
        let m = d.model::<N>()?;
        std::hint::black_box(m.terms(&Vector::<N>::zeros(), &Vector::<N>::zeros()));
        Ok(())
    }
    match d.dof() {
        1 => eval::<1>(&d),
        2 => eval::<2>(&d),
        3 => eval::<3>(&d),
        4 => eval::<4>(&d),
        5 => eval::<5>(&d),
        6 => eval::<6>(&d),
        7 => eval::<7>(&d),
        joints => Err(InputError::JointCount { joints }),
    }
}

/// The identification settings of the built-in stage-1 scenario (the default of `dzlab identify`).
pub fn stage1_settings() -> IdentifySettings {
    let path = "scenarios/teleop_stage1.toml";
    let text = builtin::get(path).expect("built in");
    let label = builtin::label(path);
    let sc = TeleopScenario::from_toml_str(text, &label, &[]).expect("the built-in stage 1 loads");
    let b = sc.build(Path::new(&label)).expect("the built-in stage 1 builds");
    IdentifySettings::from_built(&b).expect("the built-in stage 1 is an identification")
}

/// Parses `text` as a `dzlab identify` log (columns `t`, `u1`, `u2`, `q1`, `q2`; `delimiter`
/// between fields) and runs the identification on it with `settings`.
pub fn log_text(text: &str, delimiter: u8, settings: &IdentifySettings) -> Result<(), InputError> {
    let cols =
        LogColumns { time: "t".into(), command: vec!["u1".into(), "u2".into()], angle: vec!["q1".into(), "q2".into()] };
    let log = read_log_delimited(text, "log.csv", &cols, delimiter)?;
    std::hint::black_box(identify(&log, settings));
    Ok(())
}
