//! Built-in studies: each runs its scenarios, compares them with the paper's claims and returns a
//! report (serialised to `report.json` by the CLI).

pub mod actor_critic;
pub mod ffsgr;
pub mod ffsgr_6dof;
pub mod teleop;

use serde::Serialize;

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

/// Relative closeness used by "≈" claims: `|ours − paper| ≤ tol · |paper|`.
pub fn close(ours: Option<f64>, paper: f64, tol: f64) -> bool {
    ours.is_some_and(|o| (o - paper).abs() <= tol * paper.abs())
}
