//! # The engine: one sampled-data loop for every study
//!
//! ```text
//!  reference ─┐
//!             ▼
//!  sensors → controller → actuator chain ─(zero-order hold)→ plant ─ RK4 sub-steps ─┐
//!     ▲                                                                              │
//!     └──────────────────────────────── state x(t) ◀─────────────────────────────────┘
//!                      every sample: one row → observers (trace recorder, metrics, …)
//! ```
//!
//! A [`System`] is the immutable configuration of a closed loop (plant, actuators, sensors,
//! controller, reference; a whole master–slave rig with its delayed channel is one system) and
//! its [`System::Context`] the state of one run (plant state, controller state, filters, delay
//! lines), in the spirit of Drake's `System`/`Context`. [`run`] owns everything that is the same
//! for every system (argmin's `Executor` is the model):
//!
//! - **time**: sample `k` at `t_k = k T`, `k = 0 … n` for `n` periods;
//! - **the t = 0 convention** (as Drake's `ZeroOrderHold` with zero offset): the first sample is
//!   taken at `t = 0` from the initial state, so the command computed from `x(0)` acts from the
//!   very start; the last row is the sample at `t = n T`, whose command is never applied (a trace
//!   of `n` periods has `n + 1` rows);
//! - **zero-order hold and sub-steps**: after sample `k` the system's held command drives the
//!   plant through `substeps` steps of `h = T / substeps` ([`System::advance`], which integrates
//!   with the one [`rk4`](rk4::rk4) or a discrete plant map);
//! - **termination**, checked on every recorded row (a NaN/∞ in the command, actuator output or a
//!   diagnostic stops the run as [`Termination::NonFinite`] at `t_k`) and after **every plant
//!   sub-step** (NaN/∞ in the state: `NonFinite` "plant state"; a finite state outside the
//!   system's limits: [`Termination::Diverged`]), with the time of the sub-step and the state;
//!   and, on every recorded row (the last included), a joint beyond its position limits under
//!   `[limits] joints = "stop"` ([`Observer::limit_stop`], the watch of
//!   [`crate::joint_limits`]) stops the run as [`Termination::JointLimit`] at `t_k`, the trace
//!   ending with that sample;
//! - **recording through observers** ([`Observer`]): the [`TraceRecorder`] is one; each sees the
//!   column names, every row, and the termination. Metrics are pure functions over the trace;
//! - **interruption**: an observer's [`Observer::stop`] after any sample, or the process-wide
//!   [`interrupt`] flag, read every [`interrupt::EVERY`] samples (not by a replay,
//!   [`Observer::replays`]), stops the run as [`Termination::Interrupted`].
//!
//! The loop allocates once (the row buffer) before the first sample; a system's `sample` and
//! `advance` allocate nothing.

pub mod arm;
pub mod heap_arm;
pub mod interrupt;
pub mod rk4;

use crate::trace::Trace;

/// Why a run stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// Ran to the end.
    Completed,
    /// A non-finite value appeared in the state or in a recorded sample.
    NonFinite {
        /// Time of detection \[s\].
        t: f64,
        /// What was non-finite.
        what: &'static str,
        /// State `q` at detection (for a rig of several arms, all arms' joints in order).
        q: Vec<f64>,
        /// State `q̇` at detection.
        dq: Vec<f64>,
    },
    /// The state left the allowed box.
    Diverged {
        /// Time of detection \[s\].
        t: f64,
        /// State `q` at detection.
        q: Vec<f64>,
        /// State `q̇` at detection.
        dq: Vec<f64>,
    },
    /// A joint's position was beyond its limits at a recorded sample (`[limits] joints = "stop"`,
    /// [`Observer::limit_stop`]); the trace ends with that sample.
    JointLimit {
        /// Time of the sample \[s\].
        t: f64,
        /// The joint's name (the model's).
        joint: String,
        /// Its position there \[rad\] or \[m\].
        value: f64,
        /// Its lower position limit.
        lower: f64,
        /// Its upper position limit.
        upper: f64,
        /// State `q` at the sample.
        q: Vec<f64>,
        /// State `q̇` at the sample.
        dq: Vec<f64>,
    },
    /// An observer asked the run to stop ([`Observer::stop`]: a SIGINT/SIGTERM, an output that
    /// could not be written); the trace ends with the sample at `t`.
    Interrupted {
        /// Time of the last recorded sample \[s\].
        t: f64,
    },
}

impl Termination {
    /// Short name for reports: `completed`, `non_finite`, `diverged`, `joint_limit`,
    /// `interrupted`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::NonFinite { .. } => "non_finite",
            Self::Diverged { .. } => "diverged",
            Self::JointLimit { .. } => "joint_limit",
            Self::Interrupted { .. } => "interrupted",
        }
    }

    /// Time at which the run stopped early (`None` for a completed run) \[s\].
    pub fn time(&self) -> Option<f64> {
        match self {
            Self::Completed => None,
            Self::NonFinite { t, .. }
            | Self::Diverged { t, .. }
            | Self::JointLimit { t, .. }
            | Self::Interrupted { t } => Some(*t),
        }
    }

    /// One-line description.
    pub fn describe(&self) -> String {
        match self {
            Self::Completed => "completed".into(),
            Self::NonFinite { t, what, q, dq } => {
                format!("stopped at t = {t:.6} s: non-finite {what}; q = {q:?}, dq = {dq:?}")
            }
            Self::Diverged { t, q, dq } => format!("stopped at t = {t:.6} s: state diverged; q = {q:?}, dq = {dq:?}"),
            Self::JointLimit { t, joint, value, lower, upper, q, dq } => format!(
                "stopped at t = {t:.6} s: joint `{joint}` at {value} is outside its position limits [{lower}, {upper}] \
                 (the model's <limit>; [limits] joints = \"stop\"); q = {q:?}, dq = {dq:?}"
            ),
            Self::Interrupted { t } => format!("interrupted at t = {t:.6} s"),
        }
    }
}

/// Timing of a run (validated by the scenario layer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Controller sample period `T` \[s\].
    pub control_period: f64,
    /// Plant steps per control period (`T / h`), ≥ 1.
    pub substeps: usize,
    /// Number of control periods in the run.
    pub periods: usize,
}

/// Where the state stands after a plant sub-step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Check {
    /// Finite and inside the limits.
    Inside,
    /// Finite, outside the limits.
    Diverged,
    /// NaN or ±∞ somewhere.
    NonFinite,
}

/// A joint beyond its position limits at a recorded sample, as an observer that watches them
/// reports it ([`Observer::limit_stop`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitStop<'a> {
    /// The joint's name.
    pub joint: &'a str,
    /// Its position \[rad\] or \[m\].
    pub value: f64,
    /// Its lower position limit.
    pub lower: f64,
    /// Its upper position limit.
    pub upper: f64,
}

/// The termination rules of the module docs, written once: [`run_in`] and the four-lane batch
/// loop (`batch::run`, which steps four runs at once and must stop each exactly where [`run_in`]
/// would) both decide with these. Each takes the state as a closure, called only when the run
/// stops (nothing is allocated on the common path).
pub mod rules {
    use super::{Check, LimitStop, Termination};

    /// After sample `k` at `t`: a non-finite value in the recorded row (`row_finite` false)
    /// stops the run at `t`.
    #[inline(always)]
    pub fn after_sample(row_finite: bool, t: f64, state: impl FnOnce() -> (Vec<f64>, Vec<f64>)) -> Option<Termination> {
        (!row_finite).then(|| {
            let (q, dq) = state();
            Termination::NonFinite { t, what: "sample (command, actuator output or diagnostic)", q, dq }
        })
    }

    /// After sample `k` at `t`, once its row is recorded (the last sample included): a joint
    /// beyond its position limits that an observer stops at (`stop`) ends the run at `t`.
    #[inline(always)]
    pub fn joint_limit(
        stop: Option<LimitStop<'_>>,
        t: f64,
        state: impl FnOnce() -> (Vec<f64>, Vec<f64>),
    ) -> Option<Termination> {
        stop.map(|s| {
            let (q, dq) = state();
            Termination::JointLimit {
                t,
                joint: s.joint.to_string(),
                value: s.value,
                lower: s.lower,
                upper: s.upper,
                q,
                dq,
            }
        })
    }

    /// After sample `k` of `periods` at `t`, once its row is recorded: a requested stop (the
    /// interrupt flag, an observer's `stop`) ends the run at `t`, except after the last sample,
    /// where the run is complete (and `requested` is not asked).
    #[inline(always)]
    pub fn interrupted(k: usize, periods: usize, t: f64, requested: impl FnOnce() -> bool) -> Option<Termination> {
        (k < periods && requested()).then_some(Termination::Interrupted { t })
    }

    /// The time at the end of sub-step `i` (from 0) of the period starting at `t`, `h` long.
    #[inline(always)]
    pub fn substep_end(t: f64, i: usize, h: f64) -> f64 {
        t + (i + 1) as f64 * h
    }

    /// After a plant sub-step ending at `ts` whose state checked `check`: a finite state outside
    /// the limits has diverged, a NaN/∞ is a non-finite plant state.
    #[inline(always)]
    pub fn after_substep(check: Check, ts: f64, state: impl FnOnce() -> (Vec<f64>, Vec<f64>)) -> Option<Termination> {
        match check {
            Check::Inside => None,
            c => {
                let (q, dq) = state();
                Some(match c {
                    Check::Diverged => Termination::Diverged { t: ts, q, dq },
                    _ => Termination::NonFinite { t: ts, what: "plant state", q, dq },
                })
            }
        }
    }
}

/// A closed loop, as immutable configuration; its run state is [`System::Context`].
pub trait System {
    /// Everything one run changes: plant state, controller state, filters, delay lines, noise.
    type Context;

    /// Trace column names (the row width is their count).
    fn columns(&self) -> Vec<String>;

    /// Timing of the run.
    fn timing(&self) -> Timing;

    /// The context at `t = 0`.
    fn context(&self) -> Self::Context;

    /// Sample `k` at `t = t_k`: read the sensors, run the controller(s), pass the commands
    /// through the actuator chain, hold the result in `ctx`, and write the trace row into `row`.
    fn sample(&self, ctx: &mut Self::Context, k: usize, t: f64, row: &mut [f64]);

    /// One plant sub-step `[t, t + h]` under the held command.
    fn advance(&self, ctx: &mut Self::Context, t: f64, h: f64);

    /// Whether the recorded sample is finite (default: every value of the row). A system whose
    /// row holds values that are finite by construction (the state, checked after every
    /// sub-step; a validated reference) may check only the others.
    #[inline(always)]
    fn sample_is_finite(&self, row: &[f64]) -> bool {
        all_finite(row)
    }

    /// Finite and inside the limits? Called after every sub-step.
    fn check(&self, ctx: &Self::Context) -> Check;

    /// `(q, q̇)` of the plant(s), for termination reports.
    fn state(&self, ctx: &Self::Context) -> (Vec<f64>, Vec<f64>);
}

/// Watches a run: sees the columns once, then every row, then the termination.
pub trait Observer {
    /// Called once before the first row.
    fn start(&mut self, columns: &[String], rows: usize) {
        let _ = (columns, rows);
    }
    /// One recorded sample.
    fn row(&mut self, row: &[f64]);
    /// Called once at the end.
    fn finish(&mut self, termination: &Termination) {
        let _ = termination;
    }
    /// Asked after every recorded sample (but the last): `true` stops the run there as
    /// [`Termination::Interrupted`] (a signal, an output that failed). Must not allocate.
    #[inline]
    fn stop(&self) -> bool {
        false
    }
    /// Asked after every recorded sample (the last included): a joint beyond its position limits
    /// that stops the run there as [`Termination::JointLimit`] (the watch of
    /// [`crate::joint_limits`] under `[limits] joints = "stop"`). Must not allocate.
    #[inline]
    fn limit_stop(&self) -> Option<LimitStop<'_>> {
        None
    }
    /// `true` for an observer that replays a run up to a known sample ([`StopAfter`]): such a run
    /// does not read the process-wide [`interrupt`] flag (it replays a run that flag stopped).
    fn replays(&self) -> bool {
        false
    }
}

/// Stops a run after a given number of recorded rows (as [`Termination::Interrupted`]): replays
/// a run that was interrupted, up to the same sample (the [`interrupt`] flag, still set then,
/// does not stop the replay: [`Observer::replays`]).
#[derive(Debug, Clone, Copy)]
pub struct StopAfter {
    /// Rows to record before stopping.
    pub rows: usize,
    seen: usize,
}

impl StopAfter {
    /// Stops once `rows` rows were recorded.
    pub fn new(rows: usize) -> Self {
        Self { rows, seen: 0 }
    }
}

impl Observer for StopAfter {
    #[inline]
    fn row(&mut self, _row: &[f64]) {
        self.seen += 1;
    }
    #[inline]
    fn stop(&self) -> bool {
        self.seen >= self.rows
    }
    fn replays(&self) -> bool {
        true
    }
}

/// Most rows a [`TraceRecorder`] preallocates (beyond, the trace grows as a `Vec` does): a run too
/// long to hold is refused by the commands before it starts, never by a failed allocation.
pub const MAX_PREALLOCATED_ROWS: usize = 1 << 20;

/// Records every row into a [`Trace`] in memory (preallocated for the whole run up to
/// [`MAX_PREALLOCATED_ROWS`] rows). The `dzlab` commands stream long runs to disk instead.
#[derive(Debug, Clone, Default)]
pub struct TraceRecorder {
    trace: Option<Trace>,
}

impl TraceRecorder {
    /// The recorded trace (empty before a run).
    pub fn into_trace(self) -> Trace {
        self.trace.unwrap_or_else(|| Trace::with_capacity(Vec::new(), 0))
    }
}

impl Observer for TraceRecorder {
    fn start(&mut self, columns: &[String], rows: usize) {
        self.trace = Some(Trace::with_capacity(columns.to_vec(), rows.min(MAX_PREALLOCATED_ROWS)));
    }
    #[inline]
    fn row(&mut self, row: &[f64]) {
        if let Some(t) = &mut self.trace {
            t.push(row);
        }
    }
}

/// A finished run: its trace and why it stopped.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Recorded rows.
    pub trace: Trace,
    /// Why it stopped.
    pub termination: Termination,
}

/// Runs `system` to the end or to its termination, feeding every row to `observers`.
/// Deterministic: the same system gives bit-identical rows.
pub fn run<S: System>(system: &S, observers: &mut [&mut dyn Observer]) -> Termination {
    let mut ctx = system.context();
    run_in(system, &mut ctx, observers)
}

/// [`run`] from a given context, left at its final value (for systems whose result is more
/// than the trace, e.g. the identification rig's estimates).
pub fn run_in<S: System>(system: &S, ctx: &mut S::Context, observers: &mut [&mut dyn Observer]) -> Termination {
    let timing = system.timing();
    let columns = system.columns();
    for o in observers.iter_mut() {
        o.start(&columns, timing.periods + 1);
    }
    let mut row = vec![0.0; columns.len()];
    let h = timing.control_period / timing.substeps as f64;
    let poll = !observers.iter().any(|o| o.replays());
    let termination = 'run: {
        for k in 0..=timing.periods {
            let t = k as f64 * timing.control_period;
            system.sample(ctx, k, t, &mut row);
            for o in observers.iter_mut() {
                o.row(&row);
            }
            if let Some(stop) = rules::after_sample(system.sample_is_finite(&row), t, || system.state(ctx)) {
                break 'run stop;
            }
            let limit = observers.iter().find_map(|o| o.limit_stop());
            if let Some(stop) = rules::joint_limit(limit, t, || system.state(ctx)) {
                break 'run stop;
            }
            if k == timing.periods {
                break;
            }
            let requested = || (poll && interrupt::due(k)) || observers.iter().any(|o| o.stop());
            if let Some(stop) = rules::interrupted(k, timing.periods, t, requested) {
                break 'run stop;
            }
            for i in 0..timing.substeps {
                system.advance(ctx, t + i as f64 * h, h);
                let check = system.check(ctx);
                if let Some(stop) = rules::after_substep(check, rules::substep_end(t, i, h), || system.state(ctx)) {
                    break 'run stop;
                }
            }
        }
        Termination::Completed
    };
    for o in observers.iter_mut() {
        o.finish(&termination);
    }
    termination
}

/// [`run`] with a [`TraceRecorder`]: the trace and the termination.
pub fn simulate<S: System>(system: &S) -> RunOutput {
    let mut rec = TraceRecorder::default();
    let termination = run(system, &mut [&mut rec]);
    RunOutput { trace: rec.into_trace(), termination }
}

/// Whether every value is finite, without a branch per value: `0 · v` is `±0` for finite `v` and
/// NaN for NaN or ±∞, and a sum of zeros is zero.
#[inline(always)]
pub fn all_finite(v: &[f64]) -> bool {
    v.iter().fold(0.0, |acc, &x| acc + 0.0 * x) == 0.0
}

/// The box check shared by the arm systems: one test on the common path (false for NaN, ±∞ and
/// values beyond the limits alike), then which of the two.
#[inline(always)]
pub fn check_box(q: &[f64], dq: &[f64], max_abs_q: f64, max_abs_dq: f64) -> Check {
    let inside = q.iter().all(|v| v.abs() <= max_abs_q) & dq.iter().all(|v| v.abs() <= max_abs_dq);
    if inside {
        Check::Inside
    } else if all_finite(q) && all_finite(dq) {
        Check::Diverged
    } else {
        Check::NonFinite
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rules_stop_where_the_module_docs_say() {
        let state = || (vec![1.0], vec![2.0]);
        assert_eq!(rules::after_sample(true, 0.5, || unreachable!("state asked on the common path")), None);
        assert_eq!(
            rules::after_sample(false, 0.5, state),
            Some(Termination::NonFinite {
                t: 0.5,
                what: "sample (command, actuator output or diagnostic)",
                q: vec![1.0],
                dq: vec![2.0]
            })
        );
        // A stop asked for before the last sample interrupts; after the last one it is not asked.
        assert_eq!(rules::interrupted(3, 10, 0.3, || true), Some(Termination::Interrupted { t: 0.3 }));
        assert_eq!(rules::interrupted(3, 10, 0.3, || false), None);
        assert_eq!(rules::interrupted(10, 10, 1.0, || unreachable!("asked after the last sample")), None);
        let ts = rules::substep_end(0.25, 1, 0.125);
        assert_eq!(ts, 0.5);
        assert_eq!(rules::after_substep(Check::Inside, ts, || unreachable!()), None);
        assert_eq!(
            rules::after_substep(Check::Diverged, ts, state),
            Some(Termination::Diverged { t: 0.5, q: vec![1.0], dq: vec![2.0] })
        );
        assert_eq!(
            rules::after_substep(Check::NonFinite, ts, state),
            Some(Termination::NonFinite { t: 0.5, what: "plant state", q: vec![1.0], dq: vec![2.0] })
        );
        assert_eq!(rules::joint_limit(None, 0.5, || unreachable!("state asked on the common path")), None);
        let at = LimitStop { joint: "j2", value: 2.5, lower: -2.0, upper: 2.0 };
        let stop = rules::joint_limit(Some(at), 0.5, state).expect("a stop");
        assert_eq!(
            stop,
            Termination::JointLimit {
                t: 0.5,
                joint: "j2".into(),
                value: 2.5,
                lower: -2.0,
                upper: 2.0,
                q: vec![1.0],
                dq: vec![2.0]
            }
        );
        assert_eq!(stop.kind(), "joint_limit");
        assert!(
            stop.describe().contains("joint `j2` at 2.5 is outside its position limits [-2, 2]"),
            "{}",
            stop.describe()
        );
        assert_eq!(check_box(&[0.5], &[f64::NAN], 1.0, 1.0), Check::NonFinite);
        assert_eq!(check_box(&[1.5], &[0.0], 1.0, 1.0), Check::Diverged);
    }
}
