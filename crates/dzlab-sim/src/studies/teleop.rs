//! # Study B: master–slave arms with dead zones (seed 001, Section V)
//!
//! 1. **Stage 1** (`teleop_stage1.toml`): identification of the eight dead zones (the file's
//!    truth) under the PD excitation (16), and the file's variants of it (encoder, window, gate,
//!    initial guess: `[[reproduce.variant]]`).
//! 2. **Stage 2** (`teleop_stage2.toml`, with stage 1's estimates substituted into
//!    `[controller.estimates]`): sync error with IDZ off and on at the file's delays for each of its
//!    operator cases; a Fig. 11-like run (IDZ switched on mid-run); contact with the file's object
//!    on the slave (torque-sync error, Fig. 13); a sensitivity section.
//!
//! Metrics are pure functions over the finished traces ([`sync_metrics`], [`torque_sync`]).
//!
//! Nothing of the study lives here: the stage-1 variants come from the `[reproduce]` table of
//! `teleop_stage1.toml` ([`Stage1Study`]); the delays, operator cases, contact object, Fig. 11
//! timing, traced cases and sensitivity rows from the `[reproduce]` table of `teleop_stage2.toml`
//! ([`Stage2Study`]); the printed labels are built from the resolved scenarios (after the user's
//! `--set`), and the sensitivity rows vary the scenarios' own values (their truth, their gains).

use super::{Claim, ScenarioText, StudyInputs};
use crate::scenario::ScenarioError;
use crate::simulator::Termination;
use crate::teleop::identify::{confidence_to_linear, to_linear};
use crate::teleop::params::DeadZoneParams;
use crate::teleop::run::{Identification, TeleopRun};
use crate::teleop::{
    EnvironmentSpec, GateSpec, LinearDeadZone, OperatorSpec, ReceivedTorqueSpec, RigControllerKind, TeleopScenario,
};
use crate::trace::Trace;
use rayon::prelude::*;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;

/// Sync error of both joints over a window, in degrees.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct SyncMetrics {
    /// `max |q_m,j − q_s,j|` \[deg\].
    pub max_deg: [f64; 2],
    /// RMS of `q_m,j − q_s,j` \[deg\].
    pub rms_deg: [f64; 2],
}

/// Sync error between `from` and `to` \[s\] (true angles).
pub fn sync_metrics(tr: &Trace, from: f64, to: f64) -> SyncMetrics {
    let t = tr.column("t");
    let mut out = SyncMetrics { max_deg: [0.0; 2], rms_deg: [0.0; 2] };
    for j in 0..2 {
        let (m, s) = (tr.column(&format!("m_q_{}", j + 1)), tr.column(&format!("s_q_{}", j + 1)));
        let e: Vec<f64> =
            (0..t.len()).filter(|&k| t[k] >= from - 1e-9 && t[k] <= to + 1e-9).map(|k| m[k] - s[k]).collect();
        out.max_deg[j] = e.iter().map(|x| x.abs()).fold(0.0, f64::max).to_degrees();
        out.rms_deg[j] = (e.iter().map(|x| x * x).sum::<f64>() / e.len().max(1) as f64).sqrt().to_degrees();
    }
    out
}

/// Command total variation per second `Σ |u_k − u_{k−1}| / duration` \[%/s\] of
/// `[m_u_1, m_u_2, s_u_1, s_u_2]` over rows with `t ∈ [from, to]` (the IDZ's jumps across the band
/// show here).
pub fn command_variation(tr: &Trace, from: f64, to: f64) -> [f64; 4] {
    let t = tr.column("t");
    let rows: Vec<usize> = (0..t.len()).filter(|&k| t[k] >= from - 1e-9 && t[k] <= to + 1e-9).collect();
    let span = (to - from).max(1e-12);
    core::array::from_fn(|i| {
        let u = tr.column(["m_u_1", "m_u_2", "s_u_1", "s_u_2"][i]);
        rows.windows(2).map(|w| (u[w[1]] - u[w[0]]).abs()).sum::<f64>() / span
    })
}

/// Torque synchronisation on the contact joint.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct TorqueSync {
    /// `max |T̂_h + T̂_E|` (sensor-less, eqs. 50–51) \[N·m\]. In steady contact the operator and
    /// the wall push against each other through the pair, so perfect torque sync is `T_h = −T_E`.
    pub max_abs: f64,
    /// RMS of `T̂_h + T̂_E` \[N·m\].
    pub rms: f64,
    /// RMS of `T_h + T_E` from the true torques \[N·m\].
    pub true_rms: f64,
    /// RMS of the estimation error `T̂_h − T_h` (lag of the centred window removed) \[N·m\].
    pub th_estimation_rms: f64,
    /// RMS of the true operator torque over the window \[N·m\] (for scale).
    pub th_rms: f64,
}

/// Torque sync on `joint` (1-based, the contact object's) over rows with `t ∈ [from, to]`;
/// `lag` = identification window.
pub fn torque_sync(tr: &Trace, from: f64, to: f64, lag: usize, joint: usize) -> TorqueSync {
    let t = tr.column("t");
    let c = |n: &str| tr.column(&format!("{n}_{joint}"));
    let (th, te, thh, teh) = (c("m_th"), c("s_te"), c("m_th_hat"), c("s_te_hat"));
    let rows: Vec<usize> = (lag..t.len()).filter(|&k| t[k] >= from - 1e-9 && t[k] <= to + 1e-9).collect();
    let n = rows.len().max(1) as f64;
    let rms = |f: &dyn Fn(usize) -> f64| (rows.iter().map(|&k| f(k).powi(2)).sum::<f64>() / n).sqrt();
    TorqueSync {
        max_abs: rows.iter().map(|&k| (thh[k] + teh[k]).abs()).fold(0.0, f64::max),
        rms: rms(&|k| thh[k] + teh[k]),
        true_rms: rms(&|k| th[k] + te[k]),
        th_estimation_rms: rms(&|k| thh[k] - th[k - lag]),
        th_rms: rms(&|k| th[k]),
    }
}

/// Stage-1 table row.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EstimateRow {
    /// `master` / `slave`.
    pub arm: String,
    /// Joint (1-based).
    pub joint: usize,
    /// `slope_plus`, `offset_plus`, `slope_minus`, `offset_minus`.
    pub parameter: String,
    /// True value (the scenario's).
    pub truth: f64,
    /// Estimate.
    pub estimate: f64,
    /// `(estimate − truth) / truth` \[%\].
    pub error_percent: f64,
    /// 95 % half-width from the covariance.
    pub confidence_95: Option<f64>,
    /// Time this direction's `‖P‖_F` first fell below the stop threshold \[s\].
    pub direction_converged_at_s: Option<f64>,
    /// Time the actuator's stop rule (both directions) first held \[s\].
    pub converged_at_s: Option<f64>,
    /// Whether this parameter's direction is identified (its 95 % interval within
    /// `estimator.identified_within`; see [`VerdictRow`]).
    pub identified: bool,
}

/// The verdict on one direction of one drive (issue 25): identified only when the 95 %
/// half-widths from the RLS covariance are within the bound.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct VerdictRow {
    /// `master` / `slave`.
    pub arm: String,
    /// Joint (1-based).
    pub joint: usize,
    /// `positive` / `negative`.
    pub direction: String,
    /// `identified`, `not excited`, `drive saturated`, `interval too wide`.
    pub status: String,
    /// `status == "identified"`.
    pub identified: bool,
    /// The verdict on one line, with the figures it rests on.
    pub reason: String,
    /// The larger of the slope's and the offset's 95 % half-width relative to its estimate \[%\].
    pub half_width_percent: Option<f64>,
    /// The bound \[%\] (`estimator.identified_within`).
    pub bound_percent: f64,
    /// Windows learnt from.
    pub samples: u64,
    /// Windows beyond the band with the drive at its limit.
    pub saturated: u64,
    /// Their share of the direction's windows beyond the band \[%\].
    pub saturated_percent: f64,
}

/// One stage-1 run.
#[derive(Debug, Clone, Serialize)]
pub struct Stage1 {
    /// What it is: the variant's `label` from `[reproduce]`, then its resolved settings
    /// ([`describe_stage1`]).
    pub label: String,
    /// The variant's `id` in `[[reproduce.variant]]`.
    pub id: String,
    /// `--set` overrides on `teleop_stage1.toml`.
    pub overrides: Vec<String>,
    /// Termination.
    pub termination: String,
    /// Table.
    pub rows: Vec<EstimateRow>,
    /// Largest |error| \[%\].
    pub max_abs_error_percent: f64,
    /// Samples learnt `[arm][joint] = (plus, minus)`.
    pub samples: [[(u64, u64); 2]; 2],
    /// The verdict on every direction (master joint 1 positive, negative, joint 2 …, slave …).
    pub verdicts: Vec<VerdictRow>,
    /// The directions not identified, one line each (the parameters file's `unidentified`);
    /// empty when every direction is identified.
    pub unidentified: Vec<String>,
    /// The estimates as a parameters file.
    #[serde(skip)]
    pub params: DeadZoneParams,
    /// Trace (for plots).
    #[serde(skip)]
    pub trace: Trace,
}

/// One stage-2 case.
#[derive(Debug, Clone, Serialize)]
pub struct Case {
    /// Short name (also the output folder of traced cases).
    pub name: String,
    /// One-way delay \[ms\].
    pub delay_ms: u32,
    /// Name of the operator case (`[[reproduce.operator]]`).
    pub operator: String,
    /// `off`, `on` or `switch`.
    pub idz: String,
    /// Wall on the slave.
    pub contact: bool,
    /// Termination.
    pub termination: String,
    /// Sync error over the metric window.
    pub sync: SyncMetrics,
    /// Torque sync (contact cases).
    pub torque: Option<TorqueSync>,
    /// Command total variation per second `[m_u_1, m_u_2, s_u_1, s_u_2]` \[%/s\].
    pub command_variation_per_s: [f64; 4],
    /// Trace.
    #[serde(skip)]
    pub trace: Trace,
}

/// Delay table row: IDZ off vs on.
#[derive(Debug, Clone, Serialize)]
pub struct DelayRow {
    /// Operator case.
    pub operator: String,
    /// Delay \[ms\].
    pub delay_ms: u32,
    /// IDZ off.
    pub off: SyncMetrics,
    /// IDZ on.
    pub on: SyncMetrics,
    /// `1 − on/off` of the max error per joint \[%\].
    pub reduction_max_percent: [f64; 2],
    /// `1 − on/off` of the RMS per joint \[%\].
    pub reduction_rms_percent: [f64; 2],
}

/// Fig. 11-like run.
#[derive(Debug, Clone, Serialize)]
pub struct Fig11 {
    /// Switch time \[s\].
    pub switch_time: f64,
    /// Settling time skipped after the start and after the switch \[s\].
    pub settle: f64,
    /// Sync error from `settle` to the switch.
    pub before: SyncMetrics,
    /// Sync error from switch + `settle` to the end.
    pub after: SyncMetrics,
    /// `1 − after/before` of the max \[%\].
    pub reduction_max_percent: [f64; 2],
}

/// Sensitivity row (the base operator case at the claim delay, IDZ off and on).
#[derive(Debug, Clone, Serialize)]
pub struct Variant {
    /// What changed.
    pub label: String,
    /// Overrides on stage 2 (and stage 1 where the truth changes).
    pub overrides: Vec<String>,
    /// IDZ off.
    pub off: SyncMetrics,
    /// IDZ on.
    pub on: SyncMetrics,
    /// Reduction of the max \[%\].
    pub reduction_max_percent: [f64; 2],
    /// Terminations `(off, on)`.
    pub termination: (String, String),
    /// Is the default.
    pub is_default: bool,
    /// The directions its stage-1 estimates leave unidentified (rows whose estimates come from
    /// another stage-1 run: the literal split, a rescaled truth): the study runs such a row with
    /// `controller.allow_unidentified = true` and says so here; empty otherwise.
    pub estimates_unidentified: Vec<String>,
}

/// The whole study.
#[derive(Debug, Clone)]
pub struct Study {
    /// Default stage 1 and its variants (first = default).
    pub stage1: Vec<Stage1>,
    /// All stage-2 cases.
    pub cases: Vec<Case>,
    /// Delay table.
    pub delays: Vec<DelayRow>,
    /// Fig. 11-like run summary.
    pub fig11: Fig11,
    /// The Fig. 11 case (trace inside).
    pub fig11_case: Case,
    /// Sensitivity.
    pub sensitivity: Vec<Variant>,
    /// Claims.
    pub claims: Vec<Claim>,
    /// Identification window (lag of the torque estimates).
    pub lag: usize,
    /// The stage-2 `[reproduce]` table the study ran (delays, cases, timing).
    pub spec: Stage2Study,
    /// Labels built from the resolved scenarios (for the printed tables).
    pub labels: Labels,
}

/// Printed headings built from the resolved scenarios: each follows the files and the `--set`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Labels {
    /// Where stage 1's truth comes from: the file's `[reproduce] truth_source`, or that it was
    /// changed by `--set`.
    pub truth: String,
    /// Window of the sync-error metrics, e.g. `from 2 s to the end`.
    pub window: String,
    /// The base case of the sensitivity section, e.g. `operator on joint 2 (eq. 1), 5 ms`.
    pub sensitivity_base: String,
    /// The contact object, e.g. `wall on slave joint 2 at 1 rad`.
    pub contact: String,
}

/// `[[reproduce.variant]]` of `teleop_stage1.toml`: one stage-1 run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Stage1Variant {
    /// Identifier; the claims use `exact`, `x1`, `literal` and `literal_exact`.
    pub id: String,
    /// What the variant is (its settings are appended from the resolved scenario).
    pub label: String,
    /// `--set` overrides of the variant, after the user's.
    #[serde(default)]
    pub set: Vec<String>,
}

/// `[reproduce]` of `teleop_stage1.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Stage1Study {
    /// Where the file's true dead zones come from (printed while no `--set` changes them).
    #[serde(default)]
    pub truth_source: String,
    /// The stage-1 runs; the first one's estimates go to stage 2.
    pub variant: Vec<Stage1Variant>,
    /// The stage-1 claims' tolerances (absent: the defaults, which the shipped file states).
    #[serde(default)]
    pub tolerances: Stage1Tolerances,
}

/// `[reproduce.tolerances]` of `teleop_stage1.toml`: how close the stage-1 claims want the
/// estimates to Table 1 (the largest relative error over every slope and offset of both arms).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Stage1Tolerances {
    /// `estimates_converge`: the first variant's (the study's encoders) largest error \[%\],
    /// `0 < x ≤ 100`. Default 5.
    pub estimate_percent: f64,
    /// `estimates_converge`: the `exact` variant's largest error \[%\], `0 < x ≤ 100`. Default 1.
    pub exact_percent: f64,
    /// `literal_split_recovers_table1`: the `literal` variant's largest error \[%\],
    /// `0 < x ≤ 100`. Default 5.
    pub literal_percent: f64,
}

impl Default for Stage1Tolerances {
    fn default() -> Self {
        Self { estimate_percent: 5.0, exact_percent: 1.0, literal_percent: 5.0 }
    }
}

/// `[reproduce.tolerances]` of `teleop_stage2.toml`: the stage-2 claims' criteria.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Stage2Tolerances {
    /// `sync_error_with_idz_*`: our max sync error with IDZ may be the paper's bound times this
    /// factor, `≥ 1`. Default 1.25.
    pub sync_bound_factor: f64,
    /// `sync_error_without_idz_*`, `worst_case_15ms_*`: ours within this factor of the paper's
    /// value either way (`p / f ≤ ours ≤ p f`), `≥ 1`. Default 1.5.
    pub magnitude_factor: f64,
    /// `idz_reduction_*`, `fig11_switch_reduction`: the least reduction of the max sync error
    /// \[%\] on both joints (the paper's 85-92 % range's low end), `0 < x ≤ 100`. Default 85.
    pub reduction_percent: f64,
    /// `torque_sync_halved`: the largest ratio RMS(T̂_h + T̂_E) with IDZ / without (the paper's
    /// "about half", 0.5, with a margin), `> 0`. Default 0.6.
    pub torque_ratio: f64,
}

impl Default for Stage2Tolerances {
    fn default() -> Self {
        Self { sync_bound_factor: 1.25, magnitude_factor: 1.5, reduction_percent: 85.0, torque_ratio: 0.6 }
    }
}

/// Checks `(field, value, allowed)` triples of tolerances: the first outside its range is the
/// error (`percent`: `0 < x ≤ 100`; `factor`: `x ≥ 1`; `positive`: `x > 0`; all finite).
fn check_tolerances(file: &str, checks: &[(&str, f64, &str)]) -> Result<(), ScenarioError> {
    for &(field, x, kind) in checks {
        let (ok, allowed) = match kind {
            "percent" => (x > 0.0 && x <= 100.0, "0 < x <= 100 (%)"),
            "factor" => (x >= 1.0 && x.is_finite(), ">= 1, finite"),
            _ => (x > 0.0 && x.is_finite(), "> 0, finite"),
        };
        if !ok {
            return Err(invalid(file, &format!("reproduce.tolerances.{field}"), x, allowed));
        }
    }
    Ok(())
}

/// `[[reproduce.operator]]`: one operator case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OperatorCase {
    /// Short name (in case names and claim ids).
    pub name: String,
    /// In words (claims, headings).
    pub label: String,
    /// `operator.active` of the case.
    pub active: Vec<bool>,
}

/// `[reproduce.fig11]`: the run with the IDZ switched on mid-run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Fig11Spec {
    /// Duration \[s\].
    pub duration: f64,
    /// IDZ on from \[s\].
    pub switch_time: f64,
    /// Settling skipped after the start and after the switch \[s\].
    pub settle: f64,
}

/// `[reproduce.poses]`: times of `poses.svg`, `start + i step` for `i < count` \[s\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PosesSpec {
    /// \[s\]
    pub start: f64,
    /// \[s\]
    pub step: f64,
    /// Number of poses.
    pub count: usize,
}

/// `[[reproduce.sensitivity]]`: one row or a family of rows. Exactly one of `sweep`,
/// `scale_offsets` or `label` (with `set` and/or `stage1`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SensitivitySpec {
    /// A row with this label …
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// … running stage 2 with these overrides …
    #[serde(default)]
    pub set: Vec<String>,
    /// … and the estimates of stage 1 run with these overrides (absent: the study's estimates).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage1: Option<Vec<String>>,
    /// Or: one row per value of this per-joint key of stage 2 (both joints set to the value), and
    /// one for the scenario's own value (the default row).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<String>,
    /// Values of `sweep`.
    #[serde(default)]
    pub values: Vec<f64>,
    /// Unit of `sweep` (label only).
    #[serde(default)]
    pub unit: String,
    /// Or: one row per factor: every dead-band offset of both files' truth scaled by it (slopes
    /// unchanged), stage 1 re-run on the scaled truth.
    #[serde(default)]
    pub scale_offsets: Vec<f64>,
}

/// `[reproduce]` of `teleop_stage2.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Stage2Study {
    /// One-way delays of the grid \[s\], whole milliseconds.
    pub delays: Vec<f64>,
    /// Delay of the paper's main claims (Figs. 9 and 11), of the Fig. 11 run and of the
    /// sensitivity rows \[s\]; one of `delays`.
    pub claim_delay: f64,
    /// Delay of the worst case (Fig. 14) \[s\]; one of `delays`.
    pub worst_delay: f64,
    /// Delay of the torque-sync claim in contact (Fig. 13) \[s\]; one of `delays`.
    pub contact_delay: f64,
    /// Operator cases; the first is the base of the Fig. 11 run, the contact cases and the
    /// sensitivity rows.
    pub operator: Vec<OperatorCase>,
    /// Name of the operator case whose IDZ-on run at `claim_delay` is traced (Fig. 9, poses).
    pub traced_operator: String,
    /// The object the slave touches in the contact cases (`[environment]` form).
    pub contact: EnvironmentSpec,
    /// `[reproduce.contact_operator]`: the operator of the contact cases, a whole `[operator]`
    /// table (active joints, stiffness, damping, limit, intended motion — the hand target —,
    /// ramp, damping form), as `dzlab run` takes it with a wall; the cases are then named
    /// `op_contact`. Absent (default): the first operator case's `active` on the file's own
    /// `[operator]`, i.e. the free-motion operator pressing into the object (what the study ran
    /// before this key existed, so the report holds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_operator: Option<OperatorSpec>,
    /// The Fig. 11 run.
    pub fig11: Fig11Spec,
    /// `poses.svg`.
    pub poses: PosesSpec,
    /// Sensitivity rows, in order.
    pub sensitivity: Vec<SensitivitySpec>,
    /// The stage-2 claims' tolerances (absent: the defaults, which the shipped file states).
    #[serde(default)]
    pub tolerances: Stage2Tolerances,
}

/// `[reproduce]` of a study-B file: stage 1's ([`Stage1Study`], with `controller.kind =
/// "excitation_pd"`) or stage 2's ([`Stage2Study`], with `"teleop_passivity"`). The loader
/// ([`TeleopScenario::from_document`]) reads the table as the one the file's stage names, so its
/// errors are that table's (an unknown key is named with the allowed ones and its line); the JSON
/// Schema picks the same by `controller.kind` (`if`/`then`/`else`).
#[allow(clippy::large_enum_variant)] // one value per scenario file, so not boxed
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum ReproduceSpec {
    /// `teleop_stage1.toml`'s: the stage-1 variants.
    Stage1(Stage1Study),
    /// `teleop_stage2.toml`'s: delays, operator cases, contact, Fig. 11, poses, sensitivity rows.
    Stage2(Stage2Study),
}

impl ReproduceSpec {
    /// Checks the table's ranges (tolerances; stage 2's delays, operator cases, contact object
    /// and operator, Fig. 11 timing, sensitivity rows), naming the `reproduce.…` field.
    pub fn check(&self, file: &str) -> Result<(), ScenarioError> {
        match self {
            Self::Stage1(s1) => {
                let t1 = s1.tolerances;
                check_tolerances(
                    file,
                    &[
                        ("estimate_percent", t1.estimate_percent, "percent"),
                        ("exact_percent", t1.exact_percent, "percent"),
                        ("literal_percent", t1.literal_percent, "percent"),
                    ],
                )
            }
            Self::Stage2(s2) => {
                check_stage2(s2, file)?;
                let t2 = s2.tolerances;
                check_tolerances(
                    file,
                    &[
                        ("sync_bound_factor", t2.sync_bound_factor, "factor"),
                        ("magnitude_factor", t2.magnitude_factor, "factor"),
                        ("reduction_percent", t2.reduction_percent, "percent"),
                        ("torque_ratio", t2.torque_ratio, "positive"),
                    ],
                )
            }
        }
    }
}

fn err(e: String) -> ScenarioError {
    ScenarioError::Invalid { file: "teleop study".into(), field: "-".into(), value: "-".into(), allowed: e }
}

fn invalid(file: &str, field: &str, value: impl ToString, allowed: &str) -> ScenarioError {
    ScenarioError::Invalid { file: file.into(), field: field.into(), value: value.to_string(), allowed: allowed.into() }
}

/// The stage-1 `[reproduce]` table of a resolved scenario (read and checked at load).
fn stage1_spec(sc: &TeleopScenario, file: &str) -> Result<Stage1Study, ScenarioError> {
    match &sc.reproduce {
        Some(ReproduceSpec::Stage1(s)) => Ok(s.clone()),
        Some(ReproduceSpec::Stage2(_)) => Err(wrong_stage(file, RigControllerKind::ExcitationPd)),
        None => Err(no_table(file)),
    }
}

/// The stage-2 `[reproduce]` table of a resolved scenario (read and checked at load).
fn stage2_spec(sc: &TeleopScenario, file: &str) -> Result<Stage2Study, ScenarioError> {
    match &sc.reproduce {
        Some(ReproduceSpec::Stage2(s)) => Ok(s.clone()),
        Some(ReproduceSpec::Stage1(_)) => Err(wrong_stage(file, RigControllerKind::TeleopPassivity)),
        None => Err(no_table(file)),
    }
}

fn no_table(file: &str) -> ScenarioError {
    invalid(file, "reproduce", "missing", "a [reproduce] table: what `dzlab reproduce teleop` runs on this file")
}

fn wrong_stage(file: &str, want: RigControllerKind) -> ScenarioError {
    let other = RigControllerKind::ALL.into_iter().find(|k| *k != want).unwrap_or(want);
    invalid(
        file,
        "controller.kind",
        format!("\"{}\"", other.as_str()),
        &format!(
            "\"{}\" (this file is the study's stage {})",
            want.as_str(),
            if want == RigControllerKind::ExcitationPd { 1 } else { 2 }
        ),
    )
}

/// A number as its shortest exact text (`2`, `0.05`, `1e-6`).
fn num(x: f64) -> String {
    format!("{x}")
}

fn encoder_words(sc: &TeleopScenario) -> String {
    let s = &sc.sensor;
    if s.ppr == 0 {
        "exact angles".into()
    } else {
        format!("{} ppr {}", s.ppr, if s.quadrature { "quadrature (x4)" } else { "without quadrature (x1)" })
    }
}

/// Peak quantisation noise of the centred second difference, `2 D / (w T)²` \[rad/s²\] (`D` rad
/// per count, `w` the identification window); 0 for exact angles.
pub fn accel_noise(sc: &TeleopScenario) -> f64 {
    let s = &sc.sensor;
    if s.ppr == 0 {
        return 0.0;
    }
    let counts = s.ppr as f64 * if s.quadrature { 4.0 } else { 1.0 };
    let wt = s.identification_window as f64 * sc.timing.control_period;
    2.0 * core::f64::consts::TAU / counts / (wt * wt)
}

/// The settings of a resolved stage-1 scenario that its variants change, in words: gate, initial
/// guess, received-torque form, forgetting, encoder, window, `min_accel` against the quantisation
/// noise.
pub fn describe_stage1(sc: &TeleopScenario) -> String {
    let Some(r) = &sc.estimator else { return String::new() };
    let gate = match r.gate {
        GateSpec::Evidence => "evidence gate",
        GateSpec::Gated => "estimate-capped gate",
        GateSpec::Literal => "literal sign split",
    };
    let torque = match r.received_torque {
        ReceivedTorqueSpec::Momentum => "momentum-form torque",
        ReceivedTorqueSpec::Centred => "centred torque",
    };
    let mut d = format!(
        "{gate}, {torque}, lambda {}, h0 = {}, {}, window {}",
        num(r.lambda),
        num(r.offset0),
        encoder_words(sc),
        sc.sensor.identification_window
    );
    if sc.sensor.noise_std > 0.0 {
        d += &format!(", noise {} rad", num(sc.sensor.noise_std));
    }
    if let (GateSpec::Evidence, Some(a)) = (r.gate, r.min_accel) {
        d += &format!(", min_accel {}", num(a));
        if sc.sensor.ppr > 0 {
            d += &format!(" (q'' noise {:.2} rad/s^2)", accel_noise(sc));
        }
    }
    d
}

fn stage1_run(
    inputs: &StudyInputs,
    file: &ScenarioText,
    label: &str,
    id: &str,
    overrides: &[String],
) -> Result<Stage1, ScenarioError> {
    super::not_interrupted()?;
    let path = Path::new(&file.file);
    let sc = TeleopScenario::from_toml_str(&file.text, &file.file, &inputs.overrides(file, overrides))?;
    let b = sc.build(path)?;
    let r = b.run();
    super::not_interrupted()?;
    let id_res =
        r.identification.clone().ok_or_else(|| err(format!("{}: not an identification scenario", path.display())))?;
    let label = format!("{label}: {}", describe_stage1(&sc));
    Ok(stage1_table(&label, id, overrides, &b.truth, &r, &id_res))
}

fn stage1_table(
    label: &str,
    variant_id: &str,
    overrides: &[String],
    truth: &[[dzlab_core::actuator::DeadZone; 2]; 2],
    r: &TeleopRun,
    id: &Identification,
) -> Stage1 {
    let mut rows = Vec::new();
    let names = ["slope_plus", "offset_plus", "slope_minus", "offset_minus"];
    for (a, arm) in ["master", "slave"].iter().enumerate() {
        for j in 0..2 {
            let t = truth[a][j];
            let tv = [t.slope_plus, t.d_plus, t.slope_minus, -t.d_minus];
            let e = id.estimates[a][j];
            let ev = [e.slope_plus, e.offset_plus, e.slope_minus, e.offset_minus];
            for i in 0..4 {
                rows.push(EstimateRow {
                    arm: arm.to_string(),
                    joint: j + 1,
                    parameter: names[i].into(),
                    truth: tv[i],
                    estimate: ev[i],
                    error_percent: 100.0 * (ev[i] - tv[i]) / tv[i],
                    confidence_95: id.confidence[a][j][i],
                    direction_converged_at_s: id.direction_converged_at[a][j][i / 2],
                    converged_at_s: id.converged_at[a][j],
                    identified: id.verdicts[a][j][i / 2].status.identified(),
                });
            }
        }
    }
    let max_abs_error_percent = rows.iter().map(|r| r.error_percent.abs()).fold(0.0, f64::max);
    let mut verdicts = Vec::new();
    for (a, arm) in ["master", "slave"].iter().enumerate() {
        for j in 0..2 {
            for (k, dir) in ["positive", "negative"].into_iter().enumerate() {
                let v = id.verdicts[a][j][k];
                verdicts.push(VerdictRow {
                    arm: arm.to_string(),
                    joint: j + 1,
                    direction: dir.into(),
                    status: v.status.label().into(),
                    identified: v.status.identified(),
                    reason: crate::teleop::params::reason(&v),
                    half_width_percent: v.half_width_percent,
                    bound_percent: v.bound_percent,
                    samples: v.samples,
                    saturated: v.saturated,
                    saturated_percent: v.saturated_percent,
                });
            }
        }
    }
    let lin = |a: usize| id.estimates[a].iter().map(to_linear).collect::<Vec<LinearDeadZone>>();
    let conf = |a: usize| id.confidence[a].iter().map(confidence_to_linear).collect::<Vec<LinearDeadZone>>();
    Stage1 {
        label: label.into(),
        id: variant_id.into(),
        overrides: overrides.to_vec(),
        termination: r.termination.kind().into(),
        rows,
        max_abs_error_percent,
        samples: id.samples,
        verdicts,
        unidentified: id.unidentified(),
        params: DeadZoneParams {
            source: format!("dzlab stage 1 ({label})"),
            master: lin(0),
            slave: lin(1),
            master_confidence: conf(0),
            slave_confidence: conf(1),
            unidentified: id.unidentified(),
        },
        trace: r.trace.clone(),
    }
}

/// `delay` \[s\] in whole milliseconds.
fn ms(delay: f64) -> u32 {
    (delay * 1000.0).round() as u32
}

/// The `environment` override of a contact object.
pub fn environment_override(env: &EnvironmentSpec) -> String {
    match *env {
        EnvironmentSpec::None => "environment={ kind = \"none\" }".into(),
        EnvironmentSpec::Wall { joint, position, stiffness, damping } => format!(
            "environment={{ kind = \"wall\", joint = {joint}, position = {position:?}, stiffness = {stiffness:?}, damping = {damping:?} }}"
        ),
    }
}

/// Overrides of one stage-2 case: delay \[ms\], operator's active joints, IDZ mode and (when
/// given) the contact object.
pub fn case_overrides(delay_ms: u32, active: &[bool], idz: &str, contact: Option<&EnvironmentSpec>) -> Vec<String> {
    let mut o = vec![format!("channel.delay={}", delay_ms as f64 / 1000.0), format!("controller.idz.mode=\"{idz}\"")];
    let a: Vec<String> = active.iter().map(|x| x.to_string()).collect();
    o.push(format!("operator.active=[{}]", a.join(", ")));
    if let Some(env) = contact {
        o.push(environment_override(env));
    }
    o
}

/// The stage-2 scenario of a run: the file with the user's and the run's overrides, and `est` as
/// its estimates.
fn stage2_scenario(
    inputs: &StudyInputs,
    file: &ScenarioText,
    est: &DeadZoneParams,
    o: &[String],
) -> Result<TeleopScenario, ScenarioError> {
    let mut sc = TeleopScenario::from_toml_str(&file.text, &file.file, &inputs.overrides(file, o))?;
    if sc.controller.kind == RigControllerKind::TeleopPassivity {
        sc.controller.estimates = Some(est.clone());
        sc.controller.estimates_file = None;
    }
    Ok(sc)
}

fn stage2_run(
    inputs: &StudyInputs,
    file: &ScenarioText,
    est: &DeadZoneParams,
    o: &[String],
) -> Result<(TeleopScenario, TeleopRun), ScenarioError> {
    super::not_interrupted()?;
    let sc = stage2_scenario(inputs, file, est, o)?;
    run_scenario(file, sc)
}

fn run_scenario(file: &ScenarioText, sc: TeleopScenario) -> Result<(TeleopScenario, TeleopRun), ScenarioError> {
    let b = sc.build(Path::new(&file.file))?;
    let r = b.run();
    super::not_interrupted()?;
    Ok((sc, r))
}

/// The operator case of the contact cases and the `[operator]` table they run with:
/// `[reproduce.contact_operator]` (case `contact`), or the first operator case on the file's own
/// `[operator]` (`None`).
pub fn contact_operator(spec: &Stage2Study) -> (OperatorCase, Option<&OperatorSpec>) {
    match &spec.contact_operator {
        Some(op) => (
            OperatorCase {
                name: "contact".into(),
                label: "the contact operator ([reproduce.contact_operator])".into(),
                active: op.active.clone(),
            },
            Some(op),
        ),
        None => (spec.operator[0].clone(), None),
    }
}

/// One stage-2 case of the grid: delay × operator case × IDZ mode, free or in contact.
#[derive(Debug, Clone, Copy)]
pub struct CaseSpec<'a> {
    /// The channel's delay (ms).
    pub delay_ms: u32,
    /// The operator case (its active joints).
    pub operator: &'a OperatorCase,
    /// The IDZ mode (`"off"`, `"on"`).
    pub idz: &'a str,
    /// The object in contact (`None`: free motion).
    pub contact: Option<&'a EnvironmentSpec>,
    /// The contact operator (`[reproduce.contact_operator]`), when set: the `[operator]` of a
    /// contact case.
    pub hand: Option<&'a OperatorSpec>,
}

/// The scenario of one stage-2 case: the file with the user's overrides, then the case's (delay,
/// the operator case's active joints, IDZ mode and, in contact, the object), `est` as its
/// estimates, and in contact the case's `hand` (the contact operator, when set) as its
/// `[operator]`.
pub fn case_scenario(
    inputs: &StudyInputs,
    file: &ScenarioText,
    est: &DeadZoneParams,
    case: &CaseSpec,
) -> Result<TeleopScenario, ScenarioError> {
    let o = case_overrides(case.delay_ms, &case.operator.active, case.idz, case.contact);
    let mut sc = stage2_scenario(inputs, file, est, &o)?;
    if let (Some(_), Some(h)) = (case.contact, case.hand) {
        sc.operator = Some(h.clone());
    }
    Ok(sc)
}

fn window(sc: &TeleopScenario) -> (f64, f64) {
    let start = sc.metrics.map_or(0.0, |m| m.sync_start);
    (start * sc.duration, sc.duration)
}

fn case(
    inputs: &StudyInputs,
    file: &ScenarioText,
    est: &DeadZoneParams,
    spec: &CaseSpec,
    lag: usize,
) -> Result<Case, ScenarioError> {
    super::not_interrupted()?;
    let &CaseSpec { delay_ms, operator, idz, contact, .. } = spec;
    let sc = case_scenario(inputs, file, est, spec)?;
    let (sc, r) = run_scenario(file, sc)?;
    let (from, to) = window(&sc);
    let c = contact.is_some();
    let name = format!("{}_{}ms_op_{}_idz_{}", if c { "contact" } else { "free" }, delay_ms, operator.name, idz);
    Ok(Case {
        name,
        delay_ms,
        operator: operator.name.clone(),
        idz: idz.into(),
        contact: c,
        termination: r.termination.kind().into(),
        sync: sync_metrics(&r.trace, from, to),
        torque: contact.and_then(|e| e.joint()).map(|j| torque_sync(&r.trace, from, to, lag, j)),
        command_variation_per_s: command_variation(&r.trace, from, to),
        trace: r.trace,
    })
}

fn reduction(off: &[f64; 2], on: &[f64; 2]) -> [f64; 2] {
    [100.0 * (1.0 - on[0] / off[0]), 100.0 * (1.0 - on[1] / off[1])]
}

/// The first variant of `[reproduce]` in `teleop_stage1.toml` (or, without a `[reproduce]` table, the
/// file as it is).
fn default_variant(inputs: &StudyInputs, p1: &ScenarioText) -> Result<Stage1Variant, ScenarioError> {
    let sc = TeleopScenario::from_toml_str(&p1.text, &p1.file, &inputs.overrides(p1, &[]))?;
    if sc.reproduce.is_none() {
        return Ok(Stage1Variant { id: "default".into(), label: "the file as it is".into(), set: vec![] });
    }
    let s = stage1_spec(&sc, &p1.file)?;
    s.variant.into_iter().next().ok_or_else(|| invalid(&p1.file, "reproduce.variant", "0 entries", "at least 1"))
}

/// Only the default stage 1 of `dir/teleop_stage1.toml` (its first `[[reproduce.variant]]`): its
/// estimates as a parameters file.
pub fn run_stage1_only(dir: &Path) -> Result<DeadZoneParams, ScenarioError> {
    let inputs = StudyInputs::from_dir(dir);
    let p1 = inputs.read("teleop_stage1.toml")?;
    let v = default_variant(&inputs, &p1)?;
    Ok(stage1_run(&inputs, &p1, &v.label, &v.id, &v.set)?.params)
}

/// Runs the study from the scenario files in `dir`.
pub fn run(dir: &Path) -> Result<Study, ScenarioError> {
    run_with(&StudyInputs::from_dir(dir))
}

/// Checks a stage-2 `[reproduce]` table against its file.
fn check_stage2(s: &Stage2Study, file: &str) -> Result<(), ScenarioError> {
    if s.delays.is_empty() {
        return Err(invalid(file, "reproduce.delays", "0 entries", "at least 1 delay (s)"));
    }
    for (i, &d) in s.delays.iter().enumerate() {
        if !(d.is_finite() && d >= 0.0 && ((d * 1000.0) - (d * 1000.0).round()).abs() < 1e-9) {
            return Err(invalid(
                file,
                &format!("reproduce.delays[{i}]"),
                d,
                ">= 0, a whole number of milliseconds (s)",
            ));
        }
    }
    for (f, d) in [("claim_delay", s.claim_delay), ("worst_delay", s.worst_delay), ("contact_delay", s.contact_delay)] {
        if !s.delays.iter().any(|&x| ms(x) == ms(d)) {
            return Err(invalid(file, &format!("reproduce.{f}"), d, "one of reproduce.delays (s)"));
        }
    }
    if s.operator.is_empty() {
        return Err(invalid(file, "reproduce.operator", "0 entries", "at least 1 operator case"));
    }
    for (i, o) in s.operator.iter().enumerate() {
        if o.active.len() != 2 {
            return Err(invalid(
                file,
                &format!("reproduce.operator[{i}].active"),
                o.active.len(),
                "exactly 2 (one per joint)",
            ));
        }
        if o.name.is_empty() || !o.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(invalid(
                file,
                &format!("reproduce.operator[{i}].name"),
                &o.name,
                "letters, digits and _ (a folder name)",
            ));
        }
    }
    if !s.operator.iter().any(|o| o.name == s.traced_operator) {
        return Err(invalid(
            file,
            "reproduce.traced_operator",
            &s.traced_operator,
            "the name of one reproduce.operator",
        ));
    }
    if let Some(op) = &s.contact_operator {
        crate::teleop::check_operator(file, "reproduce.contact_operator", op)?;
    }
    if matches!(s.contact, EnvironmentSpec::None) {
        return Err(invalid(file, "reproduce.contact.kind", "\"none\"", "\"wall\" (the contact cases need an object)"));
    }
    let f = &s.fig11;
    if !(f.duration.is_finite() && f.switch_time > 0.0 && f.settle >= 0.0 && f.switch_time + f.settle < f.duration) {
        return Err(invalid(
            file,
            "reproduce.fig11",
            format!("duration {}, switch_time {}, settle {}", f.duration, f.switch_time, f.settle),
            "0 < settle + switch_time < duration, settle >= 0 (s)",
        ));
    }
    for (i, r) in s.sensitivity.iter().enumerate() {
        let kinds = r.sweep.is_some() as u8 + !r.scale_offsets.is_empty() as u8 + r.label.is_some() as u8;
        if kinds != 1 {
            return Err(invalid(
                file,
                &format!("reproduce.sensitivity[{i}]"),
                format!("{kinds} of sweep / scale_offsets / label"),
                "exactly one of them",
            ));
        }
        if r.sweep.is_some() && r.values.is_empty() {
            return Err(invalid(
                file,
                &format!("reproduce.sensitivity[{i}].values"),
                "0 entries",
                "at least 1 with sweep",
            ));
        }
    }
    Ok(())
}

/// The dotted `key` of a resolved scenario, as TOML.
fn value_at(sc: &TeleopScenario, key: &str) -> Option<toml::Value> {
    let mut v = toml::Value::try_from(sc).ok()?;
    for seg in key.split('.') {
        v = v.get(seg)?.clone();
    }
    Some(v)
}

/// `[[actuator.master]]`/`[[actuator.slave]]` offsets of a resolved scenario's truth scaled by `factor` (slopes
/// unchanged), as overrides.
fn scaled_truth(sc: &TeleopScenario, factor: f64) -> Vec<String> {
    let mut o = Vec::new();
    for (arm, dz) in [("master", &sc.actuator.master), ("slave", &sc.actuator.slave)] {
        for (j, z) in dz.iter().enumerate() {
            o.push(format!("actuator.{arm}[{j}].offset_plus={}", z.offset_plus * factor));
            o.push(format!("actuator.{arm}[{j}].offset_minus={}", z.offset_minus * factor));
        }
    }
    o
}

/// Whether any of `set` changes the true dead zones.
fn changes_truth(set: &[String]) -> bool {
    set.iter().any(|a| {
        let k = a.split('=').next().unwrap_or("").trim();
        k == "actuator" || k.starts_with("actuator.master") || k.starts_with("actuator.slave")
    })
}

/// Runs the study from `inputs` (a folder or the built-in files, and the user's `--set`: see
/// [`StudyInputs`]; a key applies to the stage whose file has it, and the study's own overrides of
/// each run — stage-1 variants, delay, operator, IDZ, contact, sensitivity — come after the
/// user's). What it runs comes from the files' `[reproduce]` tables ([`Stage1Study`],
/// [`Stage2Study`]).
pub fn run_with(inputs: &StudyInputs) -> Result<Study, ScenarioError> {
    let p1 = inputs.read("teleop_stage1.toml")?;
    let p2 = inputs.read("teleop_stage2.toml")?;
    inputs.check_set("teleop", &[&p1, &p2])?;
    let base1 = TeleopScenario::from_toml_str(&p1.text, &p1.file, &inputs.overrides(&p1, &[]))?;
    base1.build(Path::new(&p1.file))?;
    let s1 = stage1_spec(&base1, &p1.file)?;
    let t1 = s1.tolerances;
    if s1.variant.is_empty() {
        return Err(invalid(&p1.file, "reproduce.variant", "0 entries", "at least 1 (the first one feeds stage 2)"));
    }
    for need in ["exact", "x1", "literal", "literal_exact"] {
        if !s1.variant.iter().any(|v| v.id == need) {
            return Err(invalid(
                &p1.file,
                "reproduce.variant",
                format!("no id = \"{need}\""),
                "variants with ids exact, x1, literal and literal_exact (the claims compare them)",
            ));
        }
    }
    let stage1: Vec<Stage1> =
        s1.variant.par_iter().map(|v| stage1_run(inputs, &p1, &v.label, &v.id, &v.set)).collect::<Result<_, _>>()?;
    let est = stage1[0].params.clone();
    let base2 = TeleopScenario::from_toml_str(&p2.text, &p2.file, &inputs.overrides(&p2, &[]))?;
    base2.build(Path::new(&p2.file))?;
    let spec = stage2_spec(&base2, &p2.file)?;
    let lag = base2.sensor.identification_window;
    let delays_ms: Vec<u32> = spec.delays.iter().map(|&d| ms(d)).collect();
    let base_op = &spec.operator[0];
    let claim_ms = ms(spec.claim_delay);

    // The grid: delays × operator × IDZ, free motion; contact with the contact operator (by
    // default the base operator case).
    let (contact_op, hand) = contact_operator(&spec);
    let mut grid: Vec<CaseSpec> = Vec::new();
    for &delay_ms in &delays_ms {
        for operator in &spec.operator {
            for idz in ["off", "on"] {
                grid.push(CaseSpec { delay_ms, operator, idz, contact: None, hand: None });
            }
        }
        for idz in ["off", "on"] {
            grid.push(CaseSpec { delay_ms, operator: &contact_op, idz, contact: Some(&spec.contact), hand });
        }
    }
    let cases: Vec<Case> = grid.par_iter().map(|c| case(inputs, &p2, &est, c, lag)).collect::<Result<_, _>>()?;
    let find = |d: u32, op: &str, idz: &str, c: bool| {
        cases.iter().find(|x| x.delay_ms == d && x.operator == op && x.idz == idz && x.contact == c).expect("case")
    };
    let mut delays = Vec::new();
    for op in &spec.operator {
        for &d in &delays_ms {
            let (off, on) = (find(d, &op.name, "off", false).sync, find(d, &op.name, "on", false).sync);
            delays.push(DelayRow {
                operator: op.name.clone(),
                delay_ms: d,
                off,
                on,
                reduction_max_percent: reduction(&off.max_deg, &on.max_deg),
                reduction_rms_percent: reduction(&off.rms_deg, &on.rms_deg),
            });
        }
    }

    // Fig. 11: the base operator at the claim delay, IDZ switched on mid-run.
    let f = spec.fig11;
    let mut o = case_overrides(claim_ms, &base_op.active, "switch", None);
    o.extend([format!("duration={:?}", f.duration), format!("controller.idz.switch_time={:?}", f.switch_time)]);
    let (sc11, r11) = stage2_run(inputs, &p2, &est, &o)?;
    let before = sync_metrics(&r11.trace, f.settle, f.switch_time - sc11.timing.control_period);
    let after = sync_metrics(&r11.trace, f.switch_time + f.settle, f.duration);
    let fig11 = Fig11 {
        switch_time: f.switch_time,
        settle: f.settle,
        before,
        after,
        reduction_max_percent: reduction(&before.max_deg, &after.max_deg),
    };
    let (f0, f1) = window(&sc11);
    let fig11_case = Case {
        name: format!("fig11_{claim_ms}ms_op_{}_idz_switch", base_op.name),
        delay_ms: claim_ms,
        operator: base_op.name.clone(),
        idz: "switch".into(),
        contact: false,
        termination: r11.termination.kind().into(),
        sync: sync_metrics(&r11.trace, f0, f1),
        torque: None,
        command_variation_per_s: command_variation(&r11.trace, f0, f1),
        trace: r11.trace,
    };

    let sens = sensitivity(inputs, &p1, &p2, &base1, &est, &stage1, &spec)?;
    let claims = claims(&stage1, &t1, &delays, &fig11, &cases, &spec);
    let (w0, _) = window(&base2);
    let truth = if changes_truth(&inputs.overrides(&p1, &[])) {
        format!("the dead zones of {} as changed by --set", p1.file)
    } else if s1.truth_source.is_empty() {
        format!("the dead zones of {}", p1.file)
    } else {
        s1.truth_source.clone()
    };
    let labels = Labels {
        truth,
        window: format!("from {} s to the end", num(w0)),
        sensitivity_base: format!("{}, {claim_ms} ms", base_op.label),
        contact: contact_text(&spec),
    };
    Ok(Study { stage1, cases, delays, fig11, fig11_case, sensitivity: sens, claims, lag, spec, labels })
}

/// The contact object in words, and the contact operator when `[reproduce.contact_operator]` sets
/// one.
fn contact_text(spec: &Stage2Study) -> String {
    let w = contact_words(&spec.contact);
    match spec.contact_operator {
        Some(_) => format!("{w}; the contact operator of [reproduce.contact_operator]"),
        None => w,
    }
}

fn contact_words(env: &EnvironmentSpec) -> String {
    match *env {
        EnvironmentSpec::None => "none".into(),
        EnvironmentSpec::Wall { joint, position, stiffness, damping } => format!(
            "wall on slave joint {joint} at {} rad, {} N m/rad, {} N m s/rad",
            num(position),
            num(stiffness),
            num(damping)
        ),
    }
}

/// `v` as a sweep value's text: `15.0`, or `[15.0, 12.0]` when the joints differ.
fn sweep_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Array(a) => {
            let xs: Vec<String> = a.iter().map(|x| x.as_float().map_or(x.to_string(), |f| format!("{f:?}"))).collect();
            if xs.windows(2).all(|w| w[0] == w[1]) && !xs.is_empty() {
                xs[0].clone()
            } else {
                format!("[{}]", xs.join(", "))
            }
        }
        toml::Value::Float(f) => format!("{f:?}"),
        other => other.to_string(),
    }
}

#[allow(clippy::too_many_arguments)]
fn sensitivity(
    inputs: &StudyInputs,
    p1: &ScenarioText,
    p2: &ScenarioText,
    base1: &TeleopScenario,
    est: &DeadZoneParams,
    stage1: &[Stage1],
    spec: &Stage2Study,
) -> Result<Vec<Variant>, ScenarioError> {
    let base_op = &spec.operator[0];
    let claim_ms = ms(spec.claim_delay);
    let base = stage2_scenario(inputs, p2, est, &case_overrides(claim_ms, &base_op.active, "off", None))?;
    // (label, stage-2 overrides, estimates source: None = default stage 1, Some(stage-1 overrides))
    let mut v: Vec<(String, Vec<String>, Option<Vec<String>>)> = Vec::new();
    for (i, r) in spec.sensitivity.iter().enumerate() {
        if let Some(key) = &r.sweep {
            let own = value_at(&base, key).ok_or_else(|| {
                invalid(&p2.file, &format!("reproduce.sensitivity[{i}].sweep"), key, "a key of the stage-2 scenario")
            })?;
            let per_joint = matches!(own, toml::Value::Array(_));
            let name = key.rsplit('.').next().unwrap_or(key);
            let unit = if r.unit.is_empty() { String::new() } else { format!(" {}", r.unit) };
            // The file's values and the scenario's own (the default row), in ascending order.
            let own_text = sweep_text(&own);
            let mut rows: Vec<(f64, String, String)> = r
                .values
                .iter()
                .map(|&x| {
                    let val = if per_joint { format!("[{x:?}, {x:?}]") } else { format!("{x:?}") };
                    (x, format!("{x:?}"), val)
                })
                .collect();
            if !rows.iter().any(|(_, t, _)| *t == own_text) {
                let x = own_text.parse::<f64>().unwrap_or(f64::INFINITY);
                rows.push((x, own_text.clone(), own.to_string()));
            }
            rows.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (_, t, val) in rows {
                v.push((format!("{name} = {t}{unit}"), vec![format!("{key}={val}")], None));
            }
        } else if !r.scale_offsets.is_empty() {
            for &f in &r.scale_offsets {
                let o2 = scaled_truth(&base, f);
                let o1 = scaled_truth(base1, f);
                v.push((format!("dead-band offsets x{f} (stage 1 re-run on that truth)"), o2, Some(o1)));
            }
        } else if let Some(label) = &r.label {
            v.push((label.clone(), r.set.clone(), r.stage1.clone()));
        }
    }
    // The default row is the one whose run is the base case (after the user's --set, if any).
    v.into_par_iter()
        .map(|(label, o2, est_src)| {
            let e = match &est_src {
                None => est.clone(),
                Some(o1) => match stage1.iter().find(|x| &x.overrides == o1) {
                    Some(x) => x.params.clone(),
                    None => stage1_run(inputs, p1, &label, "sensitivity", o1)?.params,
                },
            };
            // A row whose estimates come from another stage 1 (the literal split, a rescaled
            // truth) shows what those estimates do, identified or not: allowed, and listed.
            let allow: Vec<String> = match (&est_src, e.unidentified.is_empty()) {
                (Some(_), false) => vec!["controller.allow_unidentified=true".into()],
                _ => vec![],
            };
            let mut off_o = case_overrides(claim_ms, &base_op.active, "off", None);
            off_o.extend(o2.iter().cloned());
            off_o.extend(allow.iter().cloned());
            let mut on_o = case_overrides(claim_ms, &base_op.active, "on", None);
            on_o.extend(o2.iter().cloned());
            on_o.extend(allow.iter().cloned());
            let (sc, roff) = stage2_run(inputs, p2, &e, &off_o)?;
            let (_, ron) = stage2_run(inputs, p2, &e, &on_o)?;
            let (from, to) = window(&sc);
            let (off, on) = (sync_metrics(&roff.trace, from, to), sync_metrics(&ron.trace, from, to));
            Ok(Variant {
                is_default: sc == base,
                label,
                overrides: o2,
                off,
                on,
                reduction_max_percent: reduction(&off.max_deg, &on.max_deg),
                termination: (roff.termination.kind().into(), ron.termination.kind().into()),
                estimates_unidentified: if est_src.is_some() { e.unidentified.clone() } else { vec![] },
            })
        })
        .collect()
}

fn claims(
    stage1: &[Stage1],
    t1: &Stage1Tolerances,
    delays: &[DelayRow],
    fig11: &Fig11,
    cases: &[Case],
    spec: &Stage2Study,
) -> Vec<Claim> {
    let t2 = &spec.tolerances;
    let mut c = Vec::new();
    let by_id = |id: &str| stage1.iter().find(|s| s.id == id).expect("checked in run_with");
    let (d, exact, x1, lit, lit_exact) =
        (&stage1[0], by_id("exact"), by_id("x1"), by_id("literal"), by_id("literal_exact"));
    let settings = |s: &Stage1| s.label.split_once(": ").map_or(s.label.clone(), |(_, b)| b.to_string());
    c.push(Claim {
        id: "estimates_converge".into(),
        claim: "the RLS estimates converge to the dead-zone parameters (Table 1, Figs. 7-8)".into(),
        paper: json!("Table 1: slopes 0.84 / 0.81, 0.60; offsets 13.8 / 15.25, 13.1 / 5.7 (master)"),
        ours: json!({
            // The error of the study's own settings (`settings.default` says what ran).
            "max_abs_error_percent_default": d.max_abs_error_percent,
            // Deprecated (issue 25): the same value under its first name, whose "window6" is stale
            // (the default window is 10). Kept for one release: report.json keys are a contract
            // (docs/guide/outputs.md, "Deprecated report keys"); remove in the next.
            "max_abs_error_percent_quadrature_window6": d.max_abs_error_percent,
            "max_abs_error_percent_exact_angles": exact.max_abs_error_percent,
            "max_abs_error_percent_x1_window10": x1.max_abs_error_percent,
            "settings": {"default": settings(d), "exact": settings(exact), "x1": settings(x1)},
            "converged_at_s": d.rows.iter().step_by(4).map(|r| r.converged_at_s).collect::<Vec<_>>(),
            // Issue 25: the verdicts (95 % interval within the bound), not the stop rule, decide.
            "unidentified_default": d.unidentified,
            "unidentified_exact": exact.unidentified,
        }),
        criterion: format!(
            "every estimate within {} % of the truth with the study's encoders ({}) and within {} % with the `exact` variant ({}), every direction of both identified (95 % interval within the bound)",
            num(t1.estimate_percent),
            settings(d),
            num(t1.exact_percent),
            settings(exact)
        ),
        holds: d.max_abs_error_percent <= t1.estimate_percent
            && exact.max_abs_error_percent <= t1.exact_percent
            && d.unidentified.is_empty()
            && exact.unidentified.is_empty(),
    });
    c.push(Claim {
        id: "literal_split_recovers_table1".into(),
        claim: "splitting the RLS samples by the sign of tau alone (eqs. 7-10 as printed) recovers the parameters"
            .into(),
        paper: json!("implied by Section III"),
        ours: json!({"max_abs_error_percent": lit.max_abs_error_percent,
                     "max_abs_error_percent_exact_angles": lit_exact.max_abs_error_percent,
                     "settings": {"literal": settings(lit), "literal_exact": settings(lit_exact)}}),
        criterion: format!("every literal-split estimate within {} % of the truth", num(t1.literal_percent)),
        holds: lit.max_abs_error_percent <= t1.literal_percent,
    });
    let (claim_ms, worst_ms, contact_ms) = (ms(spec.claim_delay), ms(spec.worst_delay), ms(spec.contact_delay));
    for op in &spec.operator {
        let row = |d: u32| delays.iter().find(|r| r.operator == op.name && r.delay_ms == d).expect("row");
        let r5 = row(claim_ms);
        let (opid, opname) = (&op.name, &op.label);
        c.push(Claim {
            id: format!("sync_error_with_idz_5ms_op_{opid}"),
            claim: format!(
                "with IDZ the sync error is below 0.6 deg (joint 1) and 0.65 deg (joint 2) at 5 ms (Fig. 9); ours at {claim_ms} ms, {opname}"
            ),
            paper: json!([0.6, 0.65]),
            ours: json!(r5.on.max_deg),
            criterion: format!("max |q_m - q_s| per joint <= the paper's value x {}", num(t2.sync_bound_factor)),
            holds: r5.on.max_deg[0] <= 0.6 * t2.sync_bound_factor && r5.on.max_deg[1] <= 0.65 * t2.sync_bound_factor,
        });
        c.push(Claim {
            id: format!("sync_error_without_idz_5ms_op_{opid}"),
            claim: format!(
                "without IDZ the max sync error is about 6 deg (joint 1) and 9 deg (joint 2) (Fig. 11); ours at {claim_ms} ms, {opname}"
            ),
            paper: json!([6.0, 9.0]),
            ours: json!(r5.off.max_deg),
            criterion: format!("within a factor {} of the paper's value on both joints", num(t2.magnitude_factor)),
            holds: (0..2).all(|j| {
                let (o, p, f) = (r5.off.max_deg[j], [6.0, 9.0][j], t2.magnitude_factor);
                o >= p / f && o <= p * f
            }),
        });
        c.push(Claim {
            id: format!("idz_reduction_5ms_op_{opid}"),
            claim: format!(
                "IDZ reduces the max sync error by 85-92 % (Section V-B, conclusion); ours at {claim_ms} ms, {opname}"
            ),
            paper: json!({"min_percent": 85.0, "max_percent": 92.0}),
            ours: json!(r5.reduction_max_percent),
            criterion: format!(
                "reduction of the max error >= {} % on both joints at {claim_ms} ms",
                num(t2.reduction_percent)
            ),
            holds: r5.reduction_max_percent.iter().all(|&x| x >= t2.reduction_percent),
        });
        let mut nonzero: Vec<u32> =
            delays.iter().filter(|r| r.operator == op.name && r.delay_ms > 0).map(|r| r.delay_ms).collect();
        nonzero.sort_unstable();
        let on: Vec<[f64; 2]> = nonzero.iter().map(|&d| row(d).on.max_deg).collect();
        c.push(Claim {
            id: format!("error_grows_with_delay_op_{opid}"),
            claim: format!(
                "the sync error grows with the delay 5 -> 10 -> 15 ms (Fig. 14); ours at {nonzero:?} ms, {opname}"
            ),
            paper: json!("increasing"),
            ours: json!({"max_deg_at_5_10_15_ms": on, "delays_ms": nonzero}),
            criterion: format!(
                "max error with IDZ non-decreasing over the delays {nonzero:?} ms on both joints (each value >= the one at the shorter delay, a difference of 0 deg allowed)"
            ),
            holds: (0..2).all(|j| on.windows(2).all(|w| w[0][j] <= w[1][j])),
        });
        let w = row(worst_ms).on.max_deg;
        c.push(Claim {
            id: format!("worst_case_15ms_op_{opid}"),
            claim: format!(
                "at 15 ms the max errors are 1.2 deg (joint 1) and 2.1 deg (joint 2) (Fig. 14); ours at {worst_ms} ms, {opname}"
            ),
            paper: json!([1.2, 2.1]),
            ours: json!(w),
            criterion: format!("within a factor {} of the paper's value on both joints", num(t2.magnitude_factor)),
            holds: (0..2).all(|j| {
                let (p, f) = ([1.2, 2.1][j], t2.magnitude_factor);
                w[j] >= p / f && w[j] <= p * f
            }),
        });
    }
    c.push(Claim {
        id: "fig11_switch_reduction".into(),
        claim: format!(
            "switching IDZ on mid-run reduces the max sync error by about 92 % (Fig. 11: 6/9 deg -> 0.5/0.6 deg); ours at {claim_ms} ms, IDZ on from {} s",
            num(fig11.switch_time)
        ),
        paper: json!({"before": [6.0, 9.0], "after": [0.5, 0.6], "reduction_percent": 92.0}),
        ours: json!({"before": fig11.before.max_deg, "after": fig11.after.max_deg, "reduction_percent": fig11.reduction_max_percent}),
        criterion: format!("reduction of the max error >= {} % on both joints", num(t2.reduction_percent)),
        holds: fig11.reduction_max_percent.iter().all(|&x| x >= t2.reduction_percent),
    });
    let tq = |d: u32, idz: &str| {
        cases
            .iter()
            .find(|x| x.contact && x.delay_ms == d && x.idz == idz)
            .and_then(|x| x.torque)
            .expect("contact case")
    };
    let mut contact_delays: Vec<u32> =
        cases.iter().filter(|x| x.contact && x.idz == "on").map(|x| x.delay_ms).collect();
    contact_delays.sort_unstable();
    let per_delay: Vec<serde_json::Value> = contact_delays
        .iter()
        .map(|&d| json!({"delay_ms": d, "rms_off": tq(d, "off").rms, "rms_on": tq(d, "on").rms, "ratio_on_over_off": tq(d, "on").rms / tq(d, "off").rms}))
        .collect();
    let r10 = tq(contact_ms, "on").rms / tq(contact_ms, "off").rms;
    c.push(Claim {
        id: "torque_sync_halved".into(),
        claim: format!(
            "in contact, IDZ about halves the torque-sync error T_h vs T_E (Fig. 13, 10 ms); ours at {contact_ms} ms, {}",
            contact_text(spec)
        ),
        paper: json!({"ratio_on_over_off": 0.5}),
        ours: json!({"ratio_on_over_off_at_10ms": r10, "delay_ms": contact_ms, "per_delay": per_delay}),
        criterion: format!("RMS(T^_h + T^_E) with IDZ <= {} x without, at {contact_ms} ms", num(t2.torque_ratio)),
        holds: r10 <= t2.torque_ratio,
    });
    c
}

/// Termination kind of a run, for reports.
pub fn termination_kind(t: &Termination) -> &'static str {
    t.kind()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::teleop::{BuiltMode, HandDamping};

    #[test]
    fn the_contact_cases_run_with_the_contact_operator_when_one_is_set() {
        let inputs = StudyInputs::builtin();
        let p2 = inputs.read("teleop_stage2.toml").unwrap();
        let extra = "\n[reproduce.contact_operator]\nactive = [false, true]\nstiffness = [0.6, 0.8]\ndamping = [0.03, 0.02]\nlimit = 0.6\nramp = 1.0\ndamping_form = \"absolute\"\nintent = [{ offset = 0.0, sines = [] }, { offset = 1.3, sines = [] }]\n";
        let file = ScenarioText { text: format!("{}{extra}", p2.text), file: p2.file.clone(), table: None };
        let base = TeleopScenario::from_toml_str(&file.text, &file.file, &[]).unwrap();
        let spec = stage2_spec(&base, &file.file).unwrap();
        let op = spec.contact_operator.clone().expect("read from the file");
        assert_eq!((op.stiffness.clone(), op.ramp, op.damping_form), (vec![0.6, 0.8], 1.0, HandDamping::Absolute));
        let est = base.controller.estimates.clone().unwrap();
        let (case_op, hand) = contact_operator(&spec);
        assert_eq!((case_op.name.as_str(), case_op.active.clone()), ("contact", vec![false, true]));
        // The contact case runs with it: its [operator] is the table, so is the built hand.
        let sc = case_scenario(
            &inputs,
            &file,
            &est,
            &CaseSpec { delay_ms: 10, operator: &case_op, idz: "on", contact: Some(&spec.contact), hand },
        )
        .unwrap();
        assert_eq!(sc.operator.as_ref(), Some(&op));
        assert_eq!(sc.environment, Some(spec.contact));
        let b = sc.build(Path::new(&file.file)).unwrap();
        let BuiltMode::Teleoperation(c) = &b.mode else { panic!("stage 2") };
        assert_eq!(c.intent.eval(5.0).0[1], 1.3, "the contact hand target");
        assert_eq!((c.ramp, c.damping_form, c.stiffness[1]), (1.0, HandDamping::Absolute, 0.8));
        // A free-motion case of the same study keeps the file's [operator].
        let free = case_scenario(
            &inputs,
            &file,
            &est,
            &CaseSpec { delay_ms: 10, operator: &spec.operator[0], idz: "on", contact: None, hand },
        )
        .unwrap();
        assert_eq!(free.operator, base.operator);
        // Without the table (the shipped file): the first operator case on the file's [operator].
        let base0 = TeleopScenario::from_toml_str(&p2.text, &p2.file, &[]).unwrap();
        let spec0 = stage2_spec(&base0, &p2.file).unwrap();
        let (op0, hand0) = contact_operator(&spec0);
        assert_eq!((&op0, hand0), (&spec0.operator[0], None));
        let sc0 = case_scenario(
            &inputs,
            &p2,
            &est,
            &CaseSpec { delay_ms: 10, operator: &op0, idz: "on", contact: Some(&spec0.contact), hand: hand0 },
        )
        .unwrap();
        let (o, file_op) = (sc0.operator.unwrap(), base0.operator.unwrap());
        assert_eq!(o.active, spec0.operator[0].active);
        assert_eq!((o.stiffness, o.intent), (file_op.stiffness, file_op.intent));
        // The report's label names a contact operator only when one is set.
        assert!(contact_text(&spec).ends_with("; the contact operator of [reproduce.contact_operator]"));
        assert_eq!(contact_text(&spec0), contact_words(&spec0.contact));
    }
}
