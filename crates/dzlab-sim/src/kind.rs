//! # Which kind of scenario a file holds: the front door of every command
//!
//! Every command (`run`, `compare`, `sweep`) first asks [`ScenarioKind::detect`]; the rule is
//! explicit and its failures are one line naming the file, the field and the allowed values:
//!
//! - a top-level `[mode]` table marks a teleoperation scenario (study B, [`crate::teleop`]);
//! - otherwise the file is an arm scenario ([`crate::scenario`]): study A, the chains and
//!   study C (`[plant] kind = "two_link_inertial"`, `[controller] kind = "actor_critic"`, …);
//! - a top-level `study` key (study C's files before they joined the arm schema) is an error
//!   that says how to write the file now.

use crate::scenario::{ScenarioError, parse_toml};
use std::path::Path;

/// The kinds of scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioKind {
    /// One arm, its actuators and a controller (studies A and C, URDF/DH chains).
    Arm,
    /// Study B (seed 001): a master–slave rig or its identification stage (`[mode]`).
    Teleop,
}

impl ScenarioKind {
    /// Name in messages.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Arm => "arm",
            Self::Teleop => "teleop",
        }
    }

    /// The kind of a scenario text (`file` names it in errors). A TOML syntax error is reported
    /// here, with its position.
    pub fn detect(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let table: toml::Table = parse_toml(text, file, &[])?;
        if let Some(v) = table.get("study") {
            return Err(ScenarioError::Invalid {
                file: file.into(),
                field: "study".into(),
                value: v.to_string(),
                allowed: "no `study` key: study C's files are arm scenarios now ([plant] kind = \"two_link_inertial\", \
                          [timing] integration, [disturbance] kind = \"state_cos\", [controller] kind = \"actor_critic\" | \
                          \"discrete_pd\" | \"robust_sat\"; see scenarios/ac_*.toml)"
                    .into(),
            });
        }
        if table.get("mode").is_some_and(|m| m.is_table()) {
            return Ok(Self::Teleop);
        }
        Ok(Self::Arm)
    }

    /// The kind of the file at `path`.
    pub fn of_file(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = crate::file::read_text(path)
            .map_err(|e| ScenarioError::Io { file: file.clone(), message: e.to_string() })?;
        Self::detect(&text, &file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_are_told_apart_and_a_study_key_is_named() {
        assert_eq!(ScenarioKind::detect("name = \"a\"\n", "f").unwrap(), ScenarioKind::Arm);
        assert_eq!(ScenarioKind::detect("[mode]\nkind = \"x\"\n", "f").unwrap(), ScenarioKind::Teleop);
        let e = ScenarioKind::detect("study = \"actor_critic\"\n", "f.toml").unwrap_err().to_string();
        assert!(e.starts_with("f.toml: `study` = \"actor_critic\": allowed no `study` key"), "{e}");
        assert!(e.contains("[controller] kind = \"actor_critic\""), "{e}");
        assert!(!e.contains('\n'));
        let e = ScenarioKind::detect("name = \n", "f.toml").unwrap_err().to_string();
        assert!(e.starts_with("f.toml:1:"), "{e}");
    }
}
