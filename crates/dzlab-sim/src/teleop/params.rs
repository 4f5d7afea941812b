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
use dzlab_core::estimator::{DirectionStatus, Verdict};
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
    /// Directions the identification did not identify, one line each with the reason (`master
    /// joint 2 negative: not excited`, `… drive saturated 92 % of the window (…)`, `… interval
    /// too wide (95 % ±3.1 %, bound ±2.0 %)`): their 95 % interval is not within
    /// `estimator.identified_within` of the estimates (or there is none). Stage 2 refuses a file
    /// with any unless `controller.allow_unidentified = true`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unidentified: Vec<String>,
}

/// The `unidentified` lines of one arm's directions (`verdicts[joint] = [positive, negative]`):
/// `master joint 1 positive: drive saturated 92 % of the window (…)`, one per direction not
/// identified ([`reason`]).
pub fn unidentified_lines(arm: &str, verdicts: &[[Verdict; 2]]) -> Vec<String> {
    let mut out = Vec::new();
    for (j, s) in verdicts.iter().enumerate() {
        for (v, dir) in s.iter().zip(["positive", "negative"]) {
            if !v.status.identified() {
                out.push(format!("{arm} joint {} {dir}: {}", j + 1, reason(v)));
            }
        }
    }
    out
}

/// A verdict on one line: `identified (95 % ±0.31 % within the bound ±2.0 %)`, `not excited`,
/// `drive saturated 92 % of the window (5400 of 5870 windows beyond the band at the drive's
/// limit; 95 % ±14 %, bound ±2.0 %)`, `interval too wide (95 % ±3.1 %, bound ±2.0 %)`,
/// `learnt inside its band (…)`.
pub fn reason(v: &Verdict) -> String {
    let hw = match v.half_width_percent {
        Some(h) => format!("95 % ±{}", pct(h)),
        None => "no interval: fewer than 3 windows learnt from".into(),
    };
    let b = pct(v.bound_percent);
    match v.status {
        DirectionStatus::Identified => format!("identified ({hw} within the bound ±{b})"),
        DirectionStatus::NotExcited => "not excited".into(),
        DirectionStatus::Saturated => format!(
            "drive saturated {} of the window ({} of {} windows beyond the band at the drive's limit; {hw}, bound ±{b})",
            pct(v.saturated_percent),
            v.saturated,
            v.saturated + v.samples,
        ),
        DirectionStatus::IntervalTooWide => format!("interval too wide ({hw}, bound ±{b})"),
        DirectionStatus::InsideBand => format!(
            "learnt inside its band (estimated offset {:.3} beyond the innermost window learnt from, {:.3}: in-band windows bias the fit; {hw})",
            v.offset_and_edge[0], v.offset_and_edge[1]
        ),
    }
}

/// `x %` with 2 decimals below 1, 1 below 10, none above (`0.31 %`, `3.1 %`, `92 %`).
pub fn pct(x: f64) -> String {
    if !x.is_finite() {
        return "inf %".into();
    }
    let d = if x.abs() >= 10.0 {
        0
    } else if x.abs() >= 1.0 {
        1
    } else {
        2
    };
    format!("{x:.d$} %")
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
