//! # Metrics: pure functions over a finished trace (SPEC contract)
//!
//! Per joint, with `e = q_ref − q` sampled at the control instants:
//! - `convergence_time_s`: the first sample time after which `|e|` stays within the band for the
//!   rest of the run (`null` if the last sample is outside the band);
//! - `steady_state_max_abs_error`: `max |e|` over the steady-state window (from
//!   `steady_state_start × duration` to the end);
//! - `rms_error`, `max_abs_error`: over the whole run;
//! - `control_energy`: `∫ u² dt`, exact for the held command (`Σ u_k² T` over applied commands);
//! - `chattering`: `Σ |u_k − u_{k−1}| / duration` (total variation of the command per second);
//! - `chattering_tau`: the same of the actuator output `τ` (seed 000's figures show torque: a dead
//!   zone hides command chatter inside the band, a saturation clips it);
//! - `convergence`: `convergence_time_s` for each band of `[metrics] bands` (`[{band_rad,
//!   time_s}]`, e.g. 0.05 and 0.02 rad).
//!
//! A run that stopped before its duration (termination other than `completed`: diverged,
//! non-finite, interrupted) has not converged, whatever its last samples say: each joint's
//! `convergence_time_s` is `null`, and two keys that a completed run does not carry say why,
//! `"complete": false` and `"stopped_at_s"` (the last recorded time). The other metrics are those
//! of the trace up to the stop.

use crate::trace::Trace;
use serde::Serialize;

/// Metric settings (scenario `[metrics]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricSettings {
    /// Convergence band on `|e|` \[rad\].
    pub band: f64,
    /// Start of the steady-state window as a fraction of the duration, in `[0, 1)`.
    pub steady_state_start: f64,
    /// Further convergence bands \[rad\] reported in `convergence` (at most
    /// [`MAX_BANDS`]; unused entries are `NaN`).
    pub bands: [f64; MAX_BANDS],
}

/// Most bands of `[metrics] bands`.
pub const MAX_BANDS: usize = 4;

impl MetricSettings {
    /// Settings with one band, the steady-state start and the further `bands` (≤ [`MAX_BANDS`]).
    pub fn new(band: f64, steady_state_start: f64, bands: &[f64]) -> Self {
        let mut b = [f64::NAN; MAX_BANDS];
        for (x, y) in b.iter_mut().zip(bands) {
            *x = *y;
        }
        Self { band, steady_state_start, bands: b }
    }
}

/// Convergence time within one band.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct BandConvergence {
    /// The band on `|e|` \[rad\].
    pub band_rad: f64,
    /// See `convergence_time_s`; `None` = never converged.
    pub time_s: Option<f64>,
}

/// Metrics of one joint.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct JointMetrics {
    /// Joint number (from 1).
    pub joint: usize,
    /// See module docs; `None` = never converged.
    pub convergence_time_s: Option<f64>,
    /// Max `|e|` in the steady-state window \[rad\].
    pub steady_state_max_abs_error: f64,
    /// RMS of `e` \[rad\].
    pub rms_error: f64,
    /// Max `|e|` \[rad\].
    pub max_abs_error: f64,
    /// `∫ u² dt` \[(command unit)²·s\].
    pub control_energy: f64,
    /// `Σ |Δu| / duration` \[command unit/s\].
    pub chattering: f64,
    /// `Σ |Δτ| / duration` of the actuator output \[N·m/s\].
    pub chattering_tau: f64,
    /// Convergence time in each of `[metrics] bands`.
    pub convergence: Vec<BandConvergence>,
    /// `false` when the run stopped before its duration (absent from a completed run's JSON).
    #[serde(skip_serializing_if = "is_true")]
    pub complete: bool,
    /// Last recorded time of a run that stopped early \[s\] (absent when complete).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped_at_s: Option<f64>,
}

/// First sample time after which `|e|` stays within `band` to the end (`None`: the last sample
/// is outside).
fn convergence_time(t: &[f64], e: &[f64], band: f64) -> Option<f64> {
    match e.iter().rposition(|v| v.abs() > band) {
        None => t.first().copied(),
        Some(k) if k + 1 < t.len() => Some(t[k + 1]),
        Some(_) => None,
    }
}

/// Total variation per second of a sampled signal.
fn variation_rate(x: &[f64], duration: f64) -> f64 {
    if duration > 0.0 { x.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() / duration } else { 0.0 }
}

fn is_true(b: &bool) -> bool {
    *b
}

impl JointMetrics {
    /// Marks the metrics of a run that stopped at `t` \[s\] before its duration: not converged,
    /// `complete = false`, `stopped_at_s = t`.
    pub fn mark_stopped(&mut self, t: f64) {
        self.convergence_time_s = None;
        for c in &mut self.convergence {
            c.time_s = None;
        }
        self.complete = false;
        self.stopped_at_s = Some(t);
    }
}

/// Computes the metrics of joint `j` (1-based) from a trace.
pub fn joint_metrics(trace: &Trace, j: usize, s: &MetricSettings) -> JointMetrics {
    let t = trace.column("t");
    let q = trace.column(&format!("q_{j}"));
    let r = trace.column(&format!("qref_{j}"));
    let u = trace.column(&format!("u_{j}"));
    let tau = trace.column(&format!("tau_{j}"));
    let n = t.len();
    let e: Vec<f64> = r.iter().zip(&q).map(|(a, b)| a - b).collect();
    let duration = if n > 1 { t[n - 1] - t[0] } else { 0.0 };
    let period = if n > 1 { t[1] - t[0] } else { 0.0 };
    let convergence_time_s = convergence_time(&t, &e, s.band);
    let ss_from = t.first().copied().unwrap_or(0.0) + s.steady_state_start * duration;
    let steady_state_max_abs_error =
        t.iter().zip(&e).filter(|(tk, _)| **tk >= ss_from - 1e-12).map(|(_, v)| v.abs()).fold(0.0, f64::max);
    let rms_error = if n > 0 { (e.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt() } else { 0.0 };
    let max_abs_error = e.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let applied = n.saturating_sub(1);
    // A left fold from +0 (`sum` starts from −0, which an empty run would print as "-0").
    let control_energy = u[..applied].iter().fold(0.0, |acc, v| acc + v * v * period);
    let chattering = variation_rate(&u, duration);
    let chattering_tau = variation_rate(&tau, duration);
    let convergence = s
        .bands
        .iter()
        .filter(|b| !b.is_nan())
        .map(|&band_rad| BandConvergence { band_rad, time_s: convergence_time(&t, &e, band_rad) })
        .collect();
    JointMetrics {
        joint: j,
        convergence_time_s,
        steady_state_max_abs_error,
        rms_error,
        max_abs_error,
        control_energy,
        chattering,
        chattering_tau,
        convergence,
        complete: true,
        stopped_at_s: None,
    }
}

/// RMS of `a − b` over the rows with `t ≥ from` (for estimation errors such as `D̂ − D`).
pub fn rms_difference(trace: &Trace, a: &str, b: &str, from: f64) -> Option<f64> {
    let (t, x, y) = (trace.column("t"), trace.column(a), trace.column(b));
    if x.is_empty() || y.is_empty() {
        return None;
    }
    let d: Vec<f64> =
        t.iter().zip(x.iter().zip(&y)).filter(|(tk, _)| **tk >= from - 1e-12).map(|(_, (p, q))| p - q).collect();
    if d.is_empty() {
        return None;
    }
    Some((d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(errs: &[f64], us: &[f64]) -> Trace {
        let names = ["t", "q_1", "qref_1", "u_1"].iter().map(|s| s.to_string()).collect();
        let mut tr = Trace::with_capacity(names, errs.len());
        for (k, (e, u)) in errs.iter().zip(us).enumerate() {
            tr.push(&[k as f64 * 0.5, 0.0, *e, *u]);
        }
        tr
    }

    #[test]
    fn hand_computed_metrics() {
        let tr = trace(&[1.0, 0.2, 0.01, -0.02, 0.03], &[2.0, -1.0, 0.0, 0.0, 5.0]);
        let m = joint_metrics(&tr, 1, &MetricSettings::new(0.05, 0.5, &[0.05, 0.02]));
        assert_eq!(m.convergence_time_s, Some(1.0));
        // window from t = 1.0: |0.01|, |−0.02|, |0.03|
        assert_eq!(m.steady_state_max_abs_error, 0.03);
        assert_eq!(m.max_abs_error, 1.0);
        let rms = ((1.0 + 0.04 + 0.0001 + 0.0004 + 0.0009) / 5.0f64).sqrt();
        assert!((m.rms_error - rms).abs() < 1e-15);
        // u applied on 4 intervals of 0.5 s: (4 + 1 + 0 + 0) * 0.5
        assert_eq!(m.control_energy, 2.5);
        // |−1−2| + |0+1| + 0 + |5| = 9 over 2 s
        assert_eq!(m.chattering, 4.5);
    }

    #[test]
    fn never_converged_is_none() {
        let tr = trace(&[0.0, 0.0, 1.0], &[0.0; 3]);
        let m = joint_metrics(&tr, 1, &MetricSettings::new(0.05, 0.5, &[0.05, 0.02]));
        assert_eq!(m.convergence_time_s, None);
        let tr = trace(&[0.0, 0.0, 0.0], &[0.0; 3]);
        assert_eq!(joint_metrics(&tr, 1, &MetricSettings::new(0.05, 0.5, &[0.05, 0.02])).convergence_time_s, Some(0.0));
    }

    #[test]
    fn a_run_that_stopped_early_has_not_converged() {
        // One sample at t = 0 inside the band: as a completed run it "converged at 0 s".
        let tr = trace(&[0.0], &[0.0]);
        let s = MetricSettings::new(0.05, 0.5, &[0.05, 0.02]);
        assert_eq!(RunMetrics::compute("x", "pd", "completed", &tr, 1, &s).joints[0].convergence_time_s, Some(0.0));
        let m = RunMetrics::compute("x", "pd", "diverged", &tr, 1, &s);
        let j = &m.joints[0];
        assert_eq!((j.convergence_time_s, j.complete, j.stopped_at_s), (None, false, Some(0.0)));
        let v = serde_json::to_value(&m).unwrap();
        assert_eq!(v["joints"][0]["convergence_time_s"], serde_json::Value::Null);
        assert_eq!(v["joints"][0]["complete"], false);
        assert_eq!(v["joints"][0]["stopped_at_s"], 0.0);
        assert!(j.control_energy.is_sign_positive(), "no command applied: +0, not -0");
        // A completed run's JSON has exactly the contract's keys.
        let v = serde_json::to_value(RunMetrics::compute("x", "pd", "completed", &tr, 1, &s)).unwrap();
        assert!(v["joints"][0].get("complete").is_none() && v["joints"][0].get("stopped_at_s").is_none());
    }
}

/// `metrics.json` of one run (SPEC contract).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RunMetrics {
    /// Scenario name.
    pub scenario: String,
    /// Controller kind.
    pub controller: String,
    /// Simulated duration covered by the trace \[s\].
    pub duration_s: f64,
    /// `completed`, `non_finite`, `diverged`, `joint_limit` or `interrupted`.
    pub termination: String,
    /// For an interrupted run: the time of its last sample \[s\] (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interrupted_at_s: Option<f64>,
    /// Per-joint metrics.
    pub joints: Vec<JointMetrics>,
    /// Study-specific metrics (e.g. `dead_zone_estimation`).
    #[serde(skip_serializing_if = "serde_json::Map::is_empty")]
    pub study: serde_json::Map<String, serde_json::Value>,
    /// The first sample at which each joint was outside its position limits, in time order
    /// (`[limits] joints = "warn"` or `"stop"`; absent when no joint left them).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub joint_limits: Vec<crate::joint_limits::JointLimitCrossing>,
}

impl RunMetrics {
    /// Metrics of a finished run with `joints` joints. A `termination` other than `completed`
    /// marks every joint as stopped ([`JointMetrics::mark_stopped`]).
    pub fn compute(
        scenario: &str,
        controller: &str,
        termination: &str,
        trace: &Trace,
        joints: usize,
        s: &MetricSettings,
    ) -> Self {
        let t = trace.column("t");
        let duration_s = t.last().copied().unwrap_or(0.0);
        let mut js: Vec<JointMetrics> = (1..=joints).map(|j| joint_metrics(trace, j, s)).collect();
        if termination != "completed" {
            js.iter_mut().for_each(|m| m.mark_stopped(duration_s));
        }
        let mut study = serde_json::Map::new();
        if trace.index("dz_hat_1").is_some() {
            // Fig. 8 as a number: RMS of D̂(u_C) − D(u_C); D(u_C) is the actuator output τ.
            let from = s.steady_state_start * duration_s;
            let per_joint: Vec<serde_json::Value> = (1..=joints)
                .map(|j| {
                    let a = format!("dz_hat_{j}");
                    let b = format!("tau_{j}");
                    serde_json::json!({
                        "joint": j,
                        "rms_error": rms_difference(trace, &a, &b, 0.0),
                        "steady_state_rms_error": rms_difference(trace, &a, &b, from),
                    })
                })
                .collect();
            study.insert("dead_zone_estimation".into(), serde_json::Value::Array(per_joint));
        }
        Self {
            scenario: scenario.into(),
            controller: controller.into(),
            duration_s,
            termination: termination.into(),
            interrupted_at_s: None,
            joint_limits: Vec::new(),
            joints: js,
            study,
        }
    }
}

/// One joint's running sums of [`OnlineMetrics`].
#[derive(Debug, Clone)]
struct JointAcc {
    q: usize,
    qref: usize,
    u: usize,
    tau: usize,
    last_bad: bool,
    ever_bad: bool,
    after_bad_t: Option<f64>,
    /// `(last_bad, ever_bad, after_bad_t)` for each of `settings.bands`.
    bands: [(bool, bool, Option<f64>); MAX_BANDS],
    chat_tau: f64,
    prev_tau: f64,
    sum_e2: f64,
    max_abs: f64,
    energy: f64,
    chat: f64,
    prev_u: f64,
    /// Sliding-window maximum of `|e|` over `[ss_from(t_k), t_k]`: `(t, |e|)`, `|e|` decreasing.
    window: std::collections::VecDeque<(f64, f64)>,
    dz: Option<(usize, usize)>,
    dz_sum: f64,
    dz_ss_sum: f64,
    dz_ss_n: usize,
}

/// One row of a convergence band's state: `last_bad` (the row is outside the band), `ever_bad`,
/// and `after_bad_t`, the time of the first row after the last one outside (the convergence time
/// once the run ends inside the band).
#[inline(always)]
pub(crate) fn band_row(
    last_bad: &mut bool,
    ever_bad: &mut bool,
    after_bad_t: &mut Option<f64>,
    abs: f64,
    band: f64,
    t: f64,
) {
    if *last_bad {
        *after_bad_t = Some(t);
    }
    *last_bad = abs > band;
    if *last_bad {
        *ever_bad = true;
        *after_bad_t = None;
    }
}

/// One joint's sums of a run that reached its planned end, accumulated outside [`OnlineMetrics`]
/// (the batched loop, [`crate::batch`], structure-of-arrays) with [`OnlineMetrics`]'s arithmetic
/// in its order; `ss_max` is the maximum of `|e|` over the rows at or after the final window start
/// (for a completed run the window's start is known from the first row on, so no deque is needed:
/// the maximum of a set is one of its elements, whatever order it is taken in).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct CompletedJoint {
    pub last_bad: bool,
    pub ever_bad: bool,
    pub after_bad_t: Option<f64>,
    pub bands: [(bool, bool, Option<f64>); MAX_BANDS],
    pub chat_tau: f64,
    pub sum_e2: f64,
    pub max_abs: f64,
    pub energy: f64,
    pub chat: f64,
    pub ss_max: f64,
    pub dz_sum: f64,
    pub dz_ss_sum: f64,
    pub dz_ss_n: usize,
}

impl OnlineMetrics {
    /// The metrics state of a run that reached its planned end `end` after `rows` rows, from its
    /// joints' sums ([`CompletedJoint`]); `dz`: the trace has RASMC's `dz_hat` channels.
    /// [`OnlineMetrics::finish_metrics`] then gives what the row-by-row observer gives.
    pub(crate) fn completed(
        settings: MetricSettings,
        end: f64,
        rows: usize,
        period: f64,
        joints: &[CompletedJoint],
        dz: bool,
    ) -> Self {
        let active_bands = settings.bands.iter().rposition(|b| !b.is_nan()).map_or(0, |i| i + 1);
        let acc = joints
            .iter()
            .map(|c| JointAcc {
                q: 0,
                qref: 0,
                u: 0,
                tau: 0,
                last_bad: c.last_bad,
                ever_bad: c.ever_bad,
                after_bad_t: c.after_bad_t,
                bands: c.bands,
                chat_tau: c.chat_tau,
                prev_tau: 0.0,
                sum_e2: c.sum_e2,
                max_abs: c.max_abs,
                energy: c.energy,
                chat: c.chat,
                prev_u: 0.0,
                // One record at the end, inside every window: `finish_metrics` folds it with 0.
                window: std::collections::VecDeque::from([(end, c.ss_max)]),
                dz: dz.then_some((0, 0)),
                dz_sum: c.dz_sum,
                dz_ss_sum: c.dz_ss_sum,
                dz_ss_n: c.dz_ss_n,
            })
            .collect();
        Self { settings, joints: joints.len(), end, rows, t_first: 0.0, t_last: end, period, acc, active_bands }
    }

    /// One past the last configured band (the bands a row updates).
    pub(crate) fn active_bands(settings: &MetricSettings) -> usize {
        settings.bands.iter().rposition(|b| !b.is_nan()).map_or(0, |i| i + 1)
    }
}

/// The SPEC metrics computed row by row ([`crate::engine::Observer`]), bit-identical to
/// [`RunMetrics::compute`] on the same rows, without keeping the trace: sums in the same order,
/// the convergence time from the last sample outside the band, and the steady-state maximum as a
/// sliding-window maximum (a deque of the decreasing `|e|` records since the window start; its
/// length is the number of such records, small for a tracking error that oscillates).
///
/// One value is not a prefix quantity: the steady-state RMS of `D̂ − D` (RASMC's
/// `dead_zone_estimation`) sums from `steady_state_start × duration`, and the duration is that
/// of the trace. It is summed from the planned window start (the run's full duration); for a run
/// that stops early, [`OnlineMetrics::window_known`] is false and the caller replays the run up
/// to the same sample with [`OnlineMetrics::with_end`] (the engine is deterministic).
#[derive(Debug, Clone)]
pub struct OnlineMetrics {
    settings: MetricSettings,
    joints: usize,
    end: f64,
    rows: usize,
    t_first: f64,
    t_last: f64,
    period: f64,
    acc: Vec<JointAcc>,
    /// One past the last band of `settings.bands` that is not `NaN` (unused).
    active_bands: usize,
}

impl OnlineMetrics {
    /// Metrics of `joints` joints for a run whose last sample is at `end` \[s\] (the planned
    /// duration, `periods · T`).
    pub fn with_end(joints: usize, settings: MetricSettings, end: f64) -> Self {
        let active_bands = settings.bands.iter().rposition(|b| !b.is_nan()).map_or(0, |i| i + 1);
        Self { settings, joints, end, rows: 0, t_first: 0.0, t_last: 0.0, period: 0.0, acc: Vec::new(), active_bands }
    }

    /// Rows seen.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Time of the last row seen \[s\].
    pub fn last_time(&self) -> f64 {
        self.t_last
    }

    /// Whether every metric is exact for the rows seen: true unless the trace has RASMC's
    /// `dz_hat` channels and ended before the planned end (see the type's docs).
    pub fn window_known(&self) -> bool {
        self.acc.iter().all(|a| a.dz.is_none()) || self.rows == 0 || self.t_last == self.end
    }

    /// The metrics (`scenario`, `controller` and `termination` as for [`RunMetrics::compute`]).
    pub fn finish_metrics(&self, scenario: &str, controller: &str, termination: &str) -> RunMetrics {
        let n = self.rows;
        let s = &self.settings;
        let duration = if n > 1 { self.t_last - self.t_first } else { 0.0 };
        let ss_from = if n > 0 { self.t_first } else { 0.0 } + s.steady_state_start * duration;
        let mut js = Vec::with_capacity(self.joints);
        for (j, a) in self.acc.iter().enumerate() {
            let convergence_time_s = if !a.ever_bad {
                (n > 0).then_some(self.t_first)
            } else if a.last_bad {
                None
            } else {
                a.after_bad_t
            };
            let steady_state_max_abs_error =
                a.window.iter().filter(|(tk, _)| *tk >= ss_from - 1e-12).map(|(_, v)| *v).fold(0.0, f64::max);
            let conv = |(_, ever_bad, after): (bool, bool, Option<f64>), last_bad: bool| {
                if !ever_bad {
                    (n > 0).then_some(self.t_first)
                } else if last_bad {
                    None
                } else {
                    after
                }
            };
            let convergence = s
                .bands
                .iter()
                .zip(a.bands)
                .filter(|(b, _)| !b.is_nan())
                .map(|(&band_rad, st)| BandConvergence { band_rad, time_s: conv(st, st.0) })
                .collect();
            js.push(JointMetrics {
                joint: j + 1,
                convergence_time_s,
                steady_state_max_abs_error,
                rms_error: if n > 0 { (a.sum_e2 / n as f64).sqrt() } else { 0.0 },
                max_abs_error: a.max_abs,
                control_energy: a.energy,
                chattering: if duration > 0.0 { a.chat / duration } else { 0.0 },
                chattering_tau: if duration > 0.0 { a.chat_tau / duration } else { 0.0 },
                convergence,
                complete: true,
                stopped_at_s: None,
            });
        }
        if termination != "completed" {
            let stopped = if n > 0 { self.t_last } else { 0.0 };
            js.iter_mut().for_each(|m| m.mark_stopped(stopped));
        }
        let mut study = serde_json::Map::new();
        if self.acc.first().is_some_and(|a| a.dz.is_some()) {
            let per_joint: Vec<serde_json::Value> = self
                .acc
                .iter()
                .enumerate()
                .map(|(j, a)| {
                    let rms = (n > 0).then(|| (a.dz_sum / n as f64).sqrt());
                    let ss = (a.dz_ss_n > 0).then(|| (a.dz_ss_sum / a.dz_ss_n as f64).sqrt());
                    serde_json::json!({ "joint": j + 1, "rms_error": rms, "steady_state_rms_error": ss })
                })
                .collect();
            study.insert("dead_zone_estimation".into(), serde_json::Value::Array(per_joint));
        }
        RunMetrics {
            scenario: scenario.into(),
            controller: controller.into(),
            duration_s: if n > 0 { self.t_last } else { 0.0 },
            termination: termination.into(),
            interrupted_at_s: None,
            joint_limits: Vec::new(),
            joints: js,
            study,
        }
    }
}

impl crate::engine::Observer for OnlineMetrics {
    fn start(&mut self, columns: &[String], _rows: usize) {
        let idx = |name: String| columns.iter().position(|c| *c == name);
        let has_dz = columns.iter().any(|c| c == "dz_hat_1");
        self.acc = (1..=self.joints)
            .map(|j| JointAcc {
                q: idx(format!("q_{j}")).expect("arm trace has q_j"),
                qref: idx(format!("qref_{j}")).expect("arm trace has qref_j"),
                u: idx(format!("u_{j}")).expect("arm trace has u_j"),
                tau: idx(format!("tau_{j}")).expect("arm trace has tau_j"),
                last_bad: false,
                ever_bad: false,
                after_bad_t: None,
                bands: [(false, false, None); MAX_BANDS],
                chat_tau: -0.0,
                prev_tau: 0.0,
                sum_e2: -0.0,
                max_abs: 0.0,
                // +0 as the batch fold (an empty run prints 0, not -0)
                energy: 0.0,
                chat: -0.0,
                prev_u: 0.0,
                window: std::collections::VecDeque::with_capacity(1024),
                dz: if has_dz {
                    Some((
                        idx(format!("dz_hat_{j}")).expect("dz_hat_j"),
                        idx(format!("tau_{j}")).expect("arm trace has tau_j"),
                    ))
                } else {
                    None
                },
                dz_sum: -0.0,
                dz_ss_sum: -0.0,
                dz_ss_n: 0,
            })
            .collect();
    }

    #[inline]
    fn row(&mut self, row: &[f64]) {
        let t = row[0];
        let k = self.rows;
        if k == 0 {
            self.t_first = t;
        } else if k == 1 {
            self.period = t - self.t_first;
        }
        let s = self.settings;
        // The window start if this row were the last (non-decreasing in t).
        let ss_from = self.t_first + s.steady_state_start * (t - self.t_first);
        let dz_from = s.steady_state_start * self.end;
        for a in &mut self.acc {
            let e = row[a.qref] - row[a.q];
            let abs = e.abs();
            band_row(&mut a.last_bad, &mut a.ever_bad, &mut a.after_bad_t, abs, s.band, t);
            // Only up to the last configured band: an unused (NaN) band never leaves its
            // initial `(false, false, None)`, so skipping the ones after the last is exact.
            for (b, band) in a.bands.iter_mut().zip(s.bands).take(self.active_bands) {
                band_row(&mut b.0, &mut b.1, &mut b.2, abs, band, t);
            }
            a.sum_e2 += e * e;
            a.max_abs = f64::max(a.max_abs, abs);
            let u = row[a.u];
            let tau = row[a.tau];
            if k > 0 {
                a.energy += a.prev_u * a.prev_u * self.period;
                a.chat += (u - a.prev_u).abs();
                a.chat_tau += (tau - a.prev_tau).abs();
            }
            a.prev_u = u;
            a.prev_tau = tau;
            while a.window.front().is_some_and(|(tk, _)| *tk < ss_from - 1e-12) {
                a.window.pop_front();
            }
            if !abs.is_nan() {
                while a.window.back().is_some_and(|(_, v)| *v <= abs) {
                    a.window.pop_back();
                }
                a.window.push_back((t, abs));
            }
            if let Some((dz, tau)) = a.dz {
                let d = row[dz] - row[tau];
                a.dz_sum += d * d;
                if t >= dz_from - 1e-12 {
                    a.dz_ss_sum += d * d;
                    a.dz_ss_n += 1;
                }
            }
        }
        self.t_last = t;
        self.rows += 1;
    }
}
