//! # Which kind of scenario a file holds: the front door of every command
//!
//! Every command (`run`, `compare`, `sweep`) first asks [`ScenarioKind::detect`]; the rule is
//! explicit and its failures are one line naming the file, the field and the allowed values:
//!
//! - a top-level `study` key must be `"actor_critic"` (study C's files, [`crate::scenario_ac`]);
//!   any other value is an error (it is never guessed past);
//! - otherwise a top-level `[mode]` table marks a teleoperation scenario (study B,
//!   [`crate::teleop`]);
//! - otherwise the file is an arm scenario (study A and the chains, [`crate::scenario`]).

use crate::scenario::{ScenarioError, parse_toml};
use std::path::Path;

/// The kinds of scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioKind {
    /// One arm, its actuators and a controller (study A, URDF/DH chains).
    Arm,
    /// Study C (seed 002): `study = "actor_critic"`.
    ActorCritic,
    /// Study B (seed 001): a master–slave rig or its identification stage (`[mode]`).
    Teleop,
}

impl ScenarioKind {
    /// Name in messages.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Arm => "arm",
            Self::ActorCritic => "actor_critic",
            Self::Teleop => "teleop",
        }
    }

    /// The kind of a scenario text (`file` names it in errors). A TOML syntax error is reported
    /// here, with its position.
    pub fn detect(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let table: toml::Table = parse_toml(text, file, &[])?;
        if let Some(v) = table.get("study") {
            return match v.as_str() {
                Some(crate::scenario_ac::STUDY_KEY) => Ok(Self::ActorCritic),
                _ => Err(ScenarioError::Invalid {
                    file: file.into(),
                    field: "study".into(),
                    value: v.to_string(),
                    allowed: "\"actor_critic\" (study C); leave it out for arm scenarios (study A, chains) and \
                              teleoperation scenarios (study B, recognised by their [mode] table)"
                        .into(),
                }),
            };
        }
        if table.get("mode").is_some_and(|m| m.is_table()) {
            return Ok(Self::Teleop);
        }
        Ok(Self::Arm)
    }

    /// The kind of the file at `path`.
    pub fn of_file(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::Io { file: file.clone(), message: e.to_string() })?;
        Self::detect(&text, &file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_are_told_apart_and_a_bad_study_is_named() {
        assert_eq!(ScenarioKind::detect("name = \"a\"\n", "f").unwrap(), ScenarioKind::Arm);
        assert_eq!(ScenarioKind::detect("study = \"actor_critic\"\n", "f").unwrap(), ScenarioKind::ActorCritic);
        assert_eq!(ScenarioKind::detect("[mode]\nkind = \"x\"\n", "f").unwrap(), ScenarioKind::Teleop);
        let e = ScenarioKind::detect("study = \"actor_critik\"\n", "f.toml").unwrap_err().to_string();
        assert!(e.starts_with("f.toml: `study` = \"actor_critik\": allowed \"actor_critic\""), "{e}");
        assert!(!e.contains('\n'));
        let e = ScenarioKind::detect("name = \n", "f.toml").unwrap_err().to_string();
        assert!(e.starts_with("f.toml:1:"), "{e}");
    }
}
