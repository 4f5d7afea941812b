//! # Study B: master–slave arms with dead zones (seed 001, Section V)
//!
//! 1. **Stage 1** (`teleop_stage1.toml`): identification of the eight dead zones (Table 1 as the
//!    truth) under the PD excitation (16) with 5000-ppr quadrature encoders; plus the same with
//!    exact angles (window 1), with ×1 decoding (window 10) and with the paper's literal sign split
//!    (to show its bias).
//! 2. **Stage 2** (`teleop_stage2.toml`, with stage 1's estimates substituted into
//!    `[mode.estimates]`): sync error with IDZ off and on at 0/5/10/15 ms for the operator on joint
//!    2 (eq. 1) and on both joints (Fig. 9); a Fig. 11-like run (IDZ switched on mid-run); contact
//!    with a wall on the slave (torque-sync error, Fig. 13); a sensitivity section.
//!
//! Metrics are pure functions over the finished traces ([`sync_metrics`], [`torque_sync`]).

use super::{Claim, ScenarioText, StudyInputs};
use crate::scenario::ScenarioError;
use crate::simulator::Termination;
use crate::teleop::identify::{confidence_to_linear, to_linear};
use crate::teleop::params::DeadZoneParams;
use crate::teleop::run::{Identification, TeleopRun};
use crate::teleop::{LinearDeadZone, ModeSpec, TeleopScenario};
use crate::trace::Trace;
use rayon::prelude::*;
use serde::Serialize;
use serde_json::json;
use std::path::Path;

/// Delays of the study \[ms\].
pub const DELAYS_MS: [u32; 4] = [0, 5, 10, 15];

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

/// Torque synchronisation on joint 2 in contact.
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

/// Torque sync on joint 2 over rows with `t ∈ [from, to]`; `lag` = identification window.
pub fn torque_sync(tr: &Trace, from: f64, to: f64, lag: usize) -> TorqueSync {
    let t = tr.column("t");
    let (th, te, thh, teh) =
        (tr.column("m_th_2"), tr.column("s_te_2"), tr.column("m_th_hat_2"), tr.column("s_te_hat_2"));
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
    /// True value (Table 1).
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
}

/// One stage-1 run.
#[derive(Debug, Clone, Serialize)]
pub struct Stage1 {
    /// What it is.
    pub label: String,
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
    /// `joint2` or `both`.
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
    /// Sync error from 2 s to the switch.
    pub before: SyncMetrics,
    /// Sync error from switch + 2 s to the end.
    pub after: SyncMetrics,
    /// `1 − after/before` of the max \[%\].
    pub reduction_max_percent: [f64; 2],
}

/// Sensitivity row (operator on joint 2, 5 ms, IDZ off and on).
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
}

fn err(e: String) -> ScenarioError {
    ScenarioError::Invalid { file: "teleop study".into(), field: "-".into(), value: "-".into(), allowed: e }
}

fn stage1_run(
    inputs: &StudyInputs,
    file: &ScenarioText,
    label: &str,
    overrides: &[String],
) -> Result<Stage1, ScenarioError> {
    let path = Path::new(&file.file);
    let sc = TeleopScenario::from_toml_str(&file.text, &file.file, &inputs.overrides(file, overrides))?;
    let b = sc.build(path)?;
    let r = b.run();
    let id =
        r.identification.clone().ok_or_else(|| err(format!("{}: not an identification scenario", path.display())))?;
    Ok(stage1_table(label, overrides, &b.truth, &r, &id))
}

fn stage1_table(
    label: &str,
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
                });
            }
        }
    }
    let max_abs_error_percent = rows.iter().map(|r| r.error_percent.abs()).fold(0.0, f64::max);
    let lin = |a: usize| id.estimates[a].iter().map(to_linear).collect::<Vec<LinearDeadZone>>();
    let conf = |a: usize| id.confidence[a].iter().map(confidence_to_linear).collect::<Vec<LinearDeadZone>>();
    Stage1 {
        label: label.into(),
        overrides: overrides.to_vec(),
        termination: r.termination.kind().into(),
        rows,
        max_abs_error_percent,
        samples: id.samples,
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

/// Overrides of one stage-2 case.
pub fn case_overrides(delay_ms: u32, operator: &str, idz: &str, contact: bool) -> Vec<String> {
    let mut o = vec![format!("mode.delay={}", delay_ms as f64 / 1000.0), format!("mode.idz.mode=\"{idz}\"")];
    o.push(format!("mode.operator.active=[{}, true]", operator == "both"));
    if contact {
        o.push(
            "mode.environment={ kind = \"wall\", joint = 2, position = 1.0, stiffness = 5.0, damping = 0.05 }".into(),
        );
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
    if let ModeSpec::Teleoperation(t) = &mut sc.mode {
        t.estimates = Some(est.clone());
        t.estimates_file = None;
    }
    Ok(sc)
}

fn stage2_run(
    inputs: &StudyInputs,
    file: &ScenarioText,
    est: &DeadZoneParams,
    o: &[String],
) -> Result<(TeleopScenario, TeleopRun), ScenarioError> {
    let sc = stage2_scenario(inputs, file, est, o)?;
    let b = sc.build(Path::new(&file.file))?;
    let r = b.run();
    Ok((sc, r))
}

fn window(sc: &TeleopScenario) -> (f64, f64) {
    let start = match &sc.mode {
        ModeSpec::Teleoperation(t) => t.metrics_start,
        _ => 0.0,
    };
    (start * sc.duration, sc.duration)
}

fn case(
    inputs: &StudyInputs,
    file: &ScenarioText,
    est: &DeadZoneParams,
    delay_ms: u32,
    operator: &str,
    idz: &str,
    contact: bool,
    lag: usize,
) -> Result<Case, ScenarioError> {
    let o = case_overrides(delay_ms, operator, idz, contact);
    let (sc, r) = stage2_run(inputs, file, est, &o)?;
    let (from, to) = window(&sc);
    let name = format!("{}_{}ms_op_{}_idz_{}", if contact { "contact" } else { "free" }, delay_ms, operator, idz);
    Ok(Case {
        name,
        delay_ms,
        operator: operator.into(),
        idz: idz.into(),
        contact,
        termination: r.termination.kind().into(),
        sync: sync_metrics(&r.trace, from, to),
        torque: contact.then(|| torque_sync(&r.trace, from, to, lag)),
        command_variation_per_s: command_variation(&r.trace, from, to),
        trace: r.trace,
    })
}

fn reduction(off: &[f64; 2], on: &[f64; 2]) -> [f64; 2] {
    [100.0 * (1.0 - on[0] / off[0]), 100.0 * (1.0 - on[1] / off[1])]
}

/// Only the default stage 1 of `dir/teleop_stage1.toml`: its estimates as a parameters file.
pub fn run_stage1_only(dir: &Path) -> Result<DeadZoneParams, ScenarioError> {
    let inputs = StudyInputs::from_dir(dir);
    Ok(stage1_run(&inputs, &inputs.read("teleop_stage1.toml")?, "default", &[])?.params)
}

/// Runs the study from the scenario files in `dir`.
pub fn run(dir: &Path) -> Result<Study, ScenarioError> {
    run_with(&StudyInputs::from_dir(dir))
}

/// Runs the study from `inputs` (a folder or the built-in files, and the user's `--set`: see
/// [`StudyInputs`]; a key applies to the stage whose file has it, and the study's own overrides of
/// each run — stage-1 options, delay, operator, IDZ, contact, sensitivity — come after the user's).
pub fn run_with(inputs: &StudyInputs) -> Result<Study, ScenarioError> {
    let p1 = inputs.read("teleop_stage1.toml")?;
    let p2 = inputs.read("teleop_stage2.toml")?;
    inputs.check_set("teleop", &[&p1, &p2])?;
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let stage1_variants: Vec<(String, Vec<String>)> = vec![
        ("default: evidence-gated RLS, 5000 ppr quadrature, window 6".into(), vec![]),
        ("exact sampled angles, window 1".into(), s(&["sensor.ppr=0", "sensor.identification_window=1"])),
        (
            "5000 ppr without quadrature (x1), window 10, min_accel 1.5".into(),
            s(&["sensor.quadrature=false", "sensor.identification_window=10", "mode.rls.min_accel=1.5"]),
        ),
        (
            "5000 ppr without quadrature (x1), window 6, min_accel 4".into(),
            s(&["sensor.quadrature=false", "mode.rls.min_accel=4.0"]),
        ),
        ("literal sign split (as printed), 5000 ppr quadrature".into(), s(&["mode.rls.gate=\"literal\""])),
        (
            "literal sign split, exact angles, window 1".into(),
            s(&["mode.rls.gate=\"literal\"", "sensor.ppr=0", "sensor.identification_window=1"]),
        ),
        ("evidence gate, initial guess h = 0".into(), s(&["mode.rls.offset0=0"])),
        ("evidence gate, initial guess h = 50".into(), s(&["mode.rls.offset0=50"])),
        (
            "estimate-capped gate (gated), initial guess h = 0".into(),
            s(&["mode.rls.gate=\"gated\"", "mode.rls.offset0=0"]),
        ),
        (
            "estimate-capped gate (gated), initial guess h = 50".into(),
            s(&["mode.rls.gate=\"gated\"", "mode.rls.offset0=50"]),
        ),
        ("x1, window 6, min_accel 1 (below the x1 noise of 2.8 rad/s^2)".into(), s(&["sensor.quadrature=false"])),
    ];
    let stage1: Vec<Stage1> =
        stage1_variants.par_iter().map(|(l, o)| stage1_run(inputs, &p1, l, o)).collect::<Result<_, _>>()?;
    let est = stage1[0].params.clone();
    let base2 = TeleopScenario::from_toml_str(&p2.text, &p2.file, &inputs.overrides(&p2, &[]))?;
    base2.build(Path::new(&p2.file))?;
    let lag = base2.sensor.identification_window;

    // The grid: delays × operator × IDZ, free motion and contact.
    let mut grid: Vec<(u32, &str, &str, bool)> = Vec::new();
    for &d in &DELAYS_MS {
        for op in ["joint2", "both"] {
            for idz in ["off", "on"] {
                grid.push((d, op, idz, false));
            }
        }
        for idz in ["off", "on"] {
            grid.push((d, "joint2", idz, true));
        }
    }
    let cases: Vec<Case> = grid
        .par_iter()
        .map(|&(d, op, idz, c)| case(inputs, &p2, &est, d, op, idz, c, lag))
        .collect::<Result<_, _>>()?;
    let find = |d: u32, op: &str, idz: &str, c: bool| {
        cases.iter().find(|x| x.delay_ms == d && x.operator == op && x.idz == idz && x.contact == c).expect("case")
    };
    let mut delays = Vec::new();
    for op in ["joint2", "both"] {
        for &d in &DELAYS_MS {
            let (off, on) = (find(d, op, "off", false).sync, find(d, op, "on", false).sync);
            delays.push(DelayRow {
                operator: op.into(),
                delay_ms: d,
                off,
                on,
                reduction_max_percent: reduction(&off.max_deg, &on.max_deg),
                reduction_rms_percent: reduction(&off.rms_deg, &on.rms_deg),
            });
        }
    }

    // Fig. 11: 5 ms, operator on joint 2, 40 s, IDZ on from 20 s.
    let switch_time = 20.0;
    let mut o = case_overrides(5, "joint2", "switch", false);
    o.extend(s(&["duration=40.0", "mode.idz.switch_time=20.0"]));
    let (sc11, r11) = stage2_run(inputs, &p2, &est, &o)?;
    let before = sync_metrics(&r11.trace, 2.0, switch_time - 0.005);
    let after = sync_metrics(&r11.trace, switch_time + 2.0, 40.0);
    let fig11 = Fig11 { switch_time, before, after, reduction_max_percent: reduction(&before.max_deg, &after.max_deg) };
    let (f0, f1) = window(&sc11);
    let fig11_case = Case {
        name: "fig11_5ms_op_joint2_idz_switch".into(),
        delay_ms: 5,
        operator: "joint2".into(),
        idz: "switch".into(),
        contact: false,
        termination: r11.termination.kind().into(),
        sync: sync_metrics(&r11.trace, f0, f1),
        torque: None,
        command_variation_per_s: command_variation(&r11.trace, f0, f1),
        trace: r11.trace,
    };

    // Sensitivity: shape gain, physical dead-band size (stage 1 re-run on the scaled truth), gate.
    let sens = sensitivity(inputs, &p1, &p2, &est, &stage1)?;
    let claims = claims(&stage1, &delays, &fig11, &cases);
    Ok(Study { stage1, cases, delays, fig11, fig11_case, sensitivity: sens, claims, lag })
}

fn scaled_truth(factor: f64) -> Vec<String> {
    // Table 1 offsets scaled (slopes unchanged), on both arms.
    let offs = [[13.8, 15.25, 13.1, 5.7], [14.1, 15.15, 13.4, 5.78]];
    let mut o = Vec::new();
    for (a, arm) in ["master", "slave"].iter().enumerate() {
        for j in 0..2 {
            o.push(format!("{arm}.dead_zone[{j}].offset_plus={}", offs[a][2 * j] * factor));
            o.push(format!("{arm}.dead_zone[{j}].offset_minus={}", offs[a][2 * j + 1] * factor));
        }
    }
    o
}

fn sensitivity(
    inputs: &StudyInputs,
    p1: &ScenarioText,
    p2: &ScenarioText,
    est: &DeadZoneParams,
    stage1: &[Stage1],
) -> Result<Vec<Variant>, ScenarioError> {
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    // (label, stage-2 overrides, estimates source: None = default stage 1, Some(stage-1 overrides))
    let mut v: Vec<(String, Vec<String>, Option<Vec<String>>)> = Vec::new();
    for a in ["5.0", "10.0", "15.0", "25.0"] {
        v.push((format!("alpha_shape = {a} 1/s"), vec![format!("mode.controller.alpha_shape=[{a}, {a}]")], None));
    }
    for f in [0.5, 1.5] {
        let o = scaled_truth(f);
        v.push((format!("dead-band offsets x{f} (stage 1 re-run on that truth)"), o.clone(), Some(o)));
    }
    v.push(("IDZ from the literal-split estimates (biased)".into(), vec![], Some(s(&["mode.rls.gate=\"literal\""]))));
    v.push(("acceleration feedback (19) off".into(), s(&["mode.controller.acceleration_feedback=false"]), None));
    v.push((
        "no boundary layers (eps = 1e-6: switching terms act as sign)".into(),
        s(&["mode.controller.eps_lock=1e-6", "mode.controller.eps_shape=1e-6"]),
        None,
    ));
    v.push(("exact angles (no quantisation) in stage 2".into(), s(&["sensor.ppr=0"]), None));
    // The default row is the one whose run is the base case (after the user's --set, if any).
    let base = stage2_scenario(inputs, p2, est, &case_overrides(5, "joint2", "off", false))?;
    v.into_par_iter()
        .map(|(label, o2, est_src)| {
            let e = match &est_src {
                None => est.clone(),
                Some(o1) => match stage1.iter().find(|x| &x.overrides == o1) {
                    Some(x) => x.params.clone(),
                    None => stage1_run(inputs, p1, &label, o1)?.params,
                },
            };
            let mut off_o = case_overrides(5, "joint2", "off", false);
            off_o.extend(o2.iter().cloned());
            let mut on_o = case_overrides(5, "joint2", "on", false);
            on_o.extend(o2.iter().cloned());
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
            })
        })
        .collect()
}

fn claims(stage1: &[Stage1], delays: &[DelayRow], fig11: &Fig11, cases: &[Case]) -> Vec<Claim> {
    let mut c = Vec::new();
    let (d, exact, x1, lit) = (&stage1[0], &stage1[1], &stage1[2], &stage1[4]);
    c.push(Claim {
        id: "estimates_converge".into(),
        claim: "the RLS estimates converge to the dead-zone parameters (Table 1, Figs. 7-8)".into(),
        paper: json!("Table 1: slopes 0.84 / 0.81, 0.60; offsets 13.8 / 15.25, 13.1 / 5.7 (master)"),
        ours: json!({
            "max_abs_error_percent_quadrature_window6": d.max_abs_error_percent,
            "max_abs_error_percent_exact_angles": exact.max_abs_error_percent,
            "max_abs_error_percent_x1_window10": x1.max_abs_error_percent,
            "converged_at_s": d.rows.iter().step_by(4).map(|r| r.converged_at_s).collect::<Vec<_>>(),
        }),
        criterion: "every estimate within 5 % of the truth with 5000-ppr quantisation and within 1 % with exact angles, evidence-gated RLS, stop rule met".into(),
        holds: d.max_abs_error_percent <= 5.0
            && exact.max_abs_error_percent <= 1.0
            && d.rows.iter().all(|r| r.converged_at_s.is_some()),
    });
    c.push(Claim {
        id: "literal_split_recovers_table1".into(),
        claim: "splitting the RLS samples by the sign of tau alone (eqs. 7-10 as printed) recovers the parameters"
            .into(),
        paper: json!("implied by Section III"),
        ours: json!({"max_abs_error_percent": lit.max_abs_error_percent,
                     "max_abs_error_percent_exact_angles": stage1[5].max_abs_error_percent}),
        criterion: "every literal-split estimate within 5 % of the truth".into(),
        holds: lit.max_abs_error_percent <= 5.0,
    });
    for op in ["joint2", "both"] {
        let row = |ms: u32| delays.iter().find(|r| r.operator == op && r.delay_ms == ms).expect("row");
        let r5 = row(5);
        let opname = if op == "joint2" { "operator on joint 2 (eq. 1)" } else { "operator on both joints (Fig. 9)" };
        c.push(Claim {
            id: format!("sync_error_with_idz_5ms_op_{op}"),
            claim: format!(
                "with IDZ the sync error is below 0.6 deg (joint 1) and 0.65 deg (joint 2) at 5 ms (Fig. 9); {opname}"
            ),
            paper: json!([0.6, 0.65]),
            ours: json!(r5.on.max_deg),
            criterion: "max |q_m - q_s| per joint <= the paper's value x 1.25".into(),
            holds: r5.on.max_deg[0] <= 0.6 * 1.25 && r5.on.max_deg[1] <= 0.65 * 1.25,
        });
        c.push(Claim {
            id: format!("sync_error_without_idz_5ms_op_{op}"),
            claim: format!(
                "without IDZ the max sync error is about 6 deg (joint 1) and 9 deg (joint 2) (Fig. 11); {opname}"
            ),
            paper: json!([6.0, 9.0]),
            ours: json!(r5.off.max_deg),
            criterion: "within a factor 1.5 of the paper's value on both joints".into(),
            holds: (0..2).all(|j| {
                let (o, p) = (r5.off.max_deg[j], [6.0, 9.0][j]);
                o >= p / 1.5 && o <= p * 1.5
            }),
        });
        c.push(Claim {
            id: format!("idz_reduction_5ms_op_{op}"),
            claim: format!("IDZ reduces the max sync error by 85-92 % (Section V-B, conclusion); {opname}"),
            paper: json!({"min_percent": 85.0, "max_percent": 92.0}),
            ours: json!(r5.reduction_max_percent),
            criterion: "reduction of the max error >= 85 % on both joints at 5 ms".into(),
            holds: r5.reduction_max_percent.iter().all(|&x| x >= 85.0),
        });
        let on: Vec<[f64; 2]> = [5, 10, 15].iter().map(|&ms| row(ms).on.max_deg).collect();
        c.push(Claim {
            id: format!("error_grows_with_delay_op_{op}"),
            claim: format!("the sync error grows with the delay 5 -> 10 -> 15 ms (Fig. 14); {opname}"),
            paper: json!("increasing"),
            ours: json!({"max_deg_at_5_10_15_ms": on}),
            criterion: "max error with IDZ non-decreasing in the delay on both joints".into(),
            holds: (0..2).all(|j| on[0][j] <= on[1][j] && on[1][j] <= on[2][j]),
        });
        let w = row(15).on.max_deg;
        c.push(Claim {
            id: format!("worst_case_15ms_op_{op}"),
            claim: format!("at 15 ms the max errors are 1.2 deg (joint 1) and 2.1 deg (joint 2) (Fig. 14); {opname}"),
            paper: json!([1.2, 2.1]),
            ours: json!(w),
            criterion: "within a factor 1.5 of the paper's value on both joints".into(),
            holds: (0..2).all(|j| w[j] >= [1.2, 2.1][j] / 1.5 && w[j] <= [1.2, 2.1][j] * 1.5),
        });
    }
    c.push(Claim {
        id: "fig11_switch_reduction".into(),
        claim: "switching IDZ on mid-run reduces the max sync error by about 92 % (Fig. 11: 6/9 deg -> 0.5/0.6 deg)".into(),
        paper: json!({"before": [6.0, 9.0], "after": [0.5, 0.6], "reduction_percent": 92.0}),
        ours: json!({"before": fig11.before.max_deg, "after": fig11.after.max_deg, "reduction_percent": fig11.reduction_max_percent}),
        criterion: "reduction of the max error >= 85 % on both joints".into(),
        holds: fig11.reduction_max_percent.iter().all(|&x| x >= 85.0),
    });
    let tq = |d: u32, idz: &str| {
        cases
            .iter()
            .find(|x| x.contact && x.delay_ms == d && x.idz == idz)
            .and_then(|x| x.torque)
            .expect("contact case")
    };
    let per_delay: Vec<serde_json::Value> = DELAYS_MS
        .iter()
        .map(|&d| json!({"delay_ms": d, "rms_off": tq(d, "off").rms, "rms_on": tq(d, "on").rms, "ratio_on_over_off": tq(d, "on").rms / tq(d, "off").rms}))
        .collect();
    let r10 = tq(10, "on").rms / tq(10, "off").rms;
    c.push(Claim {
        id: "torque_sync_halved".into(),
        claim: "in contact, IDZ about halves the torque-sync error T_h vs T_E (Fig. 13, 10 ms)".into(),
        paper: json!({"ratio_on_over_off": 0.5}),
        ours: json!({"ratio_on_over_off_at_10ms": r10, "per_delay": per_delay}),
        criterion: "RMS(T^_h + T^_E) with IDZ <= 0.6 x without, at 10 ms".into(),
        holds: r10 <= 0.6,
    });
    c
}

/// Termination kind of a run, for reports.
pub fn termination_kind(t: &Termination) -> &'static str {
    t.kind()
}
