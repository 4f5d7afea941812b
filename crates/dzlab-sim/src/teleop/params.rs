//! The dead-zone parameters file: what stage 1 and `dzlab identify` write and what stage 2 (or any
//! teleoperation scenario, through `controller.estimates_file`) loads.
//!
//! ```toml
//! source = "stage 1 of teleop_stage1.toml"
//! [[master]]            # one per joint, seed 001 eq. (4) notation (band [-h-, h+], in %)
//! slope_plus = 0.841
//! offset_plus = 13.8
//! slope_minus = 0.842
//! offset_minus = 15.25
//! [[master_confidence]] # optional: 95 % half-widths from the RLS covariance (nan = unknown)
//! slope_plus = 0.002
//! ...
//! ```

use super::LinearDeadZone;
use crate::scenario::{ScenarioError, parse_toml};
use dzlab_core::estimator::DirectionStatus;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Estimated (or true) dead zones of both arms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DeadZoneParams {
    /// Where the values come from.
    #[serde(default)]
    pub source: String,
    /// Master, one per joint.
    #[serde(default)]
    pub master: Vec<LinearDeadZone>,
    /// Slave, one per joint.
    #[serde(default)]
    pub slave: Vec<LinearDeadZone>,
    /// 95 % half-widths of the master's estimates (same field names), if known.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub master_confidence: Vec<LinearDeadZone>,
    /// 95 % half-widths of the slave's estimates, if known.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub slave_confidence: Vec<LinearDeadZone>,
    /// Directions the identification did not identify, one line each (`master joint 2 negative:
    /// not excited`): their values are the initial guess or an unconverged estimate. Stage 2
    /// refuses a file with any unless `controller.allow_unidentified = true`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unidentified: Vec<String>,
}

/// The `unidentified` lines of one arm's directions (`status[joint] = [positive, negative]`).
pub fn unidentified_lines(arm: &str, status: &[[DirectionStatus; 2]]) -> Vec<String> {
    let mut out = Vec::new();
    for (j, s) in status.iter().enumerate() {
        for (d, dir) in s.iter().zip(["positive", "negative"]) {
            if !d.identified() {
                out.push(format!("{arm} joint {} {dir}: {}", j + 1, d.label()));
            }
        }
    }
    out
}

impl DeadZoneParams {
    /// Reads a parameters file; the error is one line naming the file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = match crate::file::overlaid(path) {
            Some(t) => t,
            None => std::fs::read_to_string(path)
                .map_err(|e| ScenarioError::Io { file: file.clone(), message: e.to_string() })?,
        };
        crate::file::note(path, &text);
        parse_toml(&text, &file, &[])
    }

    /// TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("params serialize")
    }

    /// Writes the file.
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, self.to_toml())
    }
}
