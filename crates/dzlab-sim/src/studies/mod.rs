//! Built-in studies: each runs its scenarios, compares them with the paper's claims and returns a
//! report (serialised to `report.json` by the CLI).

pub mod actor_critic;
pub mod ffsgr;
pub mod ffsgr_6dof;
pub mod servo_compensation;
pub mod teleop;

use crate::scenario::{ScenarioError, has_key};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One paper claim checked against our run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Claim {
    /// Stable identifier.
    pub id: String,
    /// The claim in words, with where the paper makes it.
    pub claim: String,
    /// The paper's value (number or text).
    pub paper: serde_json::Value,
    /// Our value.
    pub ours: serde_json::Value,
    /// The rule used to decide `holds`.
    pub criterion: String,
    /// Whether the claim holds in this implementation.
    pub holds: bool,
}

/// `Err(ScenarioError::Interrupted)` once the process-wide interrupt was requested
/// ([`crate::engine::interrupt`]): each study asks before and after every run, so an interrupted
/// study stops within one run's check interval and never reports runs the flag cut short.
pub fn not_interrupted() -> Result<(), ScenarioError> {
    if crate::engine::interrupt::requested() { Err(ScenarioError::Interrupted) } else { Ok(()) }
}

/// Relative closeness used by "≈" claims: `|ours − paper| ≤ tol · |paper|`.
pub fn close(ours: Option<f64>, paper: f64, tol: f64) -> bool {
    ours.is_some_and(|o| (o - paper).abs() <= tol * paper.abs())
}

/// Where a built-in study reads its scenario files, and the user's `--set` overrides
/// (`dzlab reproduce STUDY [--scenarios DIR] [--set KEY=VALUE ...]`).
///
/// An override applies to a run when its key path names a value present in that run's scenario
/// file ([`has_key`]), e.g. `controller.estimator.k2` applies to every RASMC run of study A and not
/// to its PD and SMC runs. The study's own variations of a run (sensitivity and ablation rows,
/// operator cases, ...) are applied after the user's overrides, so where both set the same key the
/// study's row wins: the rows stay the variations they are labelled as, around the modified base.
/// A key present in none of the study's files is an error ([`StudyInputs::check_set`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StudyInputs {
    /// Folder of the scenario files; `None`: the built-in copies ([`crate::builtin`]).
    pub dir: Option<PathBuf>,
    /// The user's `--set` assignments (`key.path=value`, TOML values), in order.
    pub set: Vec<String>,
}

/// A scenario file's text and the name errors give it.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioText {
    /// The file's text.
    pub text: String,
    /// How errors name it: `DIR/NAME`, or `scenarios/NAME (built in)`.
    pub file: String,
    /// The parsed table (to decide which overrides apply).
    table: Option<toml::Table>,
}

impl StudyInputs {
    /// The built-in scenario files, no overrides.
    pub fn builtin() -> Self {
        Self::default()
    }

    /// The scenario files of `dir`, no overrides.
    pub fn from_dir(dir: &Path) -> Self {
        Self { dir: Some(dir.to_path_buf()), set: Vec::new() }
    }

    /// Reads the scenario file `name` (e.g. `ffsgr_pd.toml`) from the folder or the built-in
    /// copies.
    pub fn read(&self, name: &str) -> Result<ScenarioText, ScenarioError> {
        let (text, file) = match &self.dir {
            Some(d) => {
                let p = d.join(name);
                let file = p.display().to_string();
                let text = crate::file::read_scenario(&p)
                    .map_err(|e| ScenarioError::Io { file: file.clone(), message: e.to_string() })?;
                (text, file)
            }
            None => {
                let rel = format!("scenarios/{name}");
                let text = crate::builtin::get(&rel).ok_or_else(|| ScenarioError::Io {
                    file: crate::builtin::label(&rel),
                    message: format!("no such built-in file (built in: {})", crate::builtin::list("scenarios")),
                })?;
                (text.to_string(), crate::builtin::label(&rel))
            }
        };
        let table = toml::from_str(&text).ok();
        Ok(ScenarioText { text, file, table })
    }

    /// The overrides of one run of `file`: the user's that apply to it (in order), then the
    /// study's own `row`.
    pub fn overrides(&self, file: &ScenarioText, row: &[String]) -> Vec<String> {
        let mut o: Vec<String> = self.set.iter().filter(|a| file.has(a)).cloned().collect();
        o.extend(row.iter().cloned());
        o
    }

    /// Checks that every `--set` is `key=value` and that its key names a value of at least one of
    /// the study's `files`; the error names the key and the files.
    pub fn check_set(&self, study: &str, files: &[&ScenarioText]) -> Result<(), ScenarioError> {
        for a in &self.set {
            let bad = |message: String| ScenarioError::Override {
                file: format!("reproduce {study}"),
                assignment: a.clone(),
                message,
            };
            let Some((key, _)) = a.split_once('=') else {
                return Err(bad("expected key=value".into()));
            };
            if !files.iter().any(|f| f.has(a)) {
                let names: Vec<&str> = files.iter().map(|f| f.file.as_str()).collect();
                return Err(bad(format!(
                    "`{}` names no field of any scenario file of the study ({})",
                    key.trim(),
                    names.join(", ")
                )));
            }
        }
        // A study holds its runs' traces in memory: refuse overrides that make a run too long
        // before anything runs (`dzlab run` streams a long run to disk instead).
        'files: for f in files {
            let Some(mut t) = f.table.clone() else { continue };
            for a in self.set.iter().filter(|a| f.has(a)) {
                if crate::scenario::apply_override(&mut t, a).is_err() {
                    continue 'files; // the scenario loader reports it, with the file and field
                }
            }
            let num = |k: &str| match crate::scenario::get_key(&t, k) {
                Some(toml::Value::Float(x)) => Some(*x),
                Some(toml::Value::Integer(i)) => Some(*i as f64),
                _ => None,
            };
            if let (Some(d), Some(p)) = (num("duration"), num("timing.control_period"))
                && p > 0.0
                && d / p > MAX_STUDY_SAMPLES
            {
                return Err(ScenarioError::Override {
                    file: format!("reproduce {study}"),
                    assignment: self.set.join(" --set "),
                    message: format!(
                        "{}: {} control samples per run (duration {d} s, period {p} s); a study holds its runs in memory, at most {MAX_STUDY_SAMPLES:e} samples (run one long scenario with `dzlab run`, which streams it to disk)",
                        f.file,
                        (d / p).round()
                    ),
                });
            }
        }
        Ok(())
    }
}

/// Most control samples of one run of a built-in study (its traces are held in memory): 10⁷, a
/// 10⁴-s run at 1 kHz.
pub const MAX_STUDY_SAMPLES: f64 = 1e7;

impl ScenarioText {
    /// Whether the key of `assignment` names a value of this file.
    pub fn has(&self, assignment: &str) -> bool {
        self.table.as_ref().is_some_and(|t| has_key(t, assignment))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(set: &[&str]) -> StudyInputs {
        StudyInputs { dir: None, set: set.iter().map(|s| s.to_string()).collect() }
    }

    #[test]
    fn overrides_apply_where_the_key_exists_and_rows_come_last() {
        let i = inputs(&["controller.estimator.k2=1e-6", "actuator[1].saturation=50.0", "duration=2.0"]);
        let pd = i.read("ffsgr_pd.toml").unwrap();
        let ras = i.read("ffsgr_rasmc.toml").unwrap();
        assert_eq!(ras.file, "scenarios/ffsgr_rasmc.toml (built in)");
        assert_eq!(i.overrides(&pd, &[]), ["actuator[1].saturation=50.0", "duration=2.0"]);
        let row = vec!["controller.estimator.k2=0.0".to_string()];
        assert_eq!(
            i.overrides(&ras, &row),
            [
                "controller.estimator.k2=1e-6",
                "actuator[1].saturation=50.0",
                "duration=2.0",
                "controller.estimator.k2=0.0"
            ]
        );
        i.check_set("ffsgr", &[&pd, &ras]).unwrap();
        // Out-of-range index, missing table, empty segment: present in no file.
        for bad in ["actuator[2].saturation=1.0", "controller.estimatorr.k2=1", "controller..k2=1", "nokey"] {
            let e = inputs(&[bad]).check_set("ffsgr", &[&pd, &ras]).unwrap_err().to_string();
            assert!(e.starts_with(&format!("reproduce ffsgr: --set {bad}: ")), "{e}");
            assert!(!e.contains('\n'), "{e}");
        }
        let e = inputs(&["controller.estimator.k3=1"]).check_set("ffsgr", &[&pd]).unwrap_err().to_string();
        assert!(e.contains("`controller.estimator.k3`") && e.contains("scenarios/ffsgr_pd.toml (built in)"), "{e}");
        assert!(
            inputs(&[]).read("nothing.toml").unwrap_err().to_string().contains("scenarios/nothing.toml (built in)")
        );
        // A run too long to hold in memory is refused before the study runs, with one line.
        let e = inputs(&["duration=1e9"]).check_set("ffsgr", &[&pd, &ras]).unwrap_err().to_string();
        assert!(e.contains("1000000000000 control samples per run") && e.contains("at most 1e7"), "{e}");
        assert!(!e.contains('\n'), "{e}");
        inputs(&["duration=100.0"]).check_set("ffsgr", &[&pd, &ras]).unwrap();
    }
}
