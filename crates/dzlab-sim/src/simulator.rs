//! # Sampled-data simulator
//!
//! A discrete controller drives a continuous plant through a zero-order hold. Per control tick
//! `k` (period `T`, `t_k = k T`):
//!
//! 1. sample the plant state `x(t_k)` and the reference `q_d(t_k)` (with derivatives);
//! 2. `u_k = controller.update(sample)`; the actuator output `τ_k = sat(D(u_k))`;
//! 3. record the row `t_k, q, q̇, q_d, u_k, τ_k, diagnostics`;
//! 4. hold `τ_k` over `[t_k, t_{k+1})` while the plant takes `T / h` RK4 steps of length `h`.
//!
//! **The t = 0 convention** (like Drake's `ZeroOrderHold` with zero offset): the first sample is
//! taken at `t = 0` from the initial state, so the command computed from `x(0)` acts from the very
//! start; there is no initial held value. The last row is the sample at `t = duration`, so a
//! trace of a run of `n` periods has `n + 1` rows and its last command is never applied.
//!
//! The reference (at the samples) and the disturbance (at the RK4 stage times) are evaluated along
//! their uniform grids by [`crate::signal::Oscillators`] (exact rotation recurrence, as accurate as
//! direct evaluation).
//!
//! Termination ([`Termination`]): `Completed`, `NonFinite` (a NaN/∞ in the state or in a command)
//! or `Diverged` (|q| or |q̇| above the scenario's limits). The trace keeps every row recorded
//! before the stop.

use crate::plant::{Plant, State};
use crate::signal::{JointSignals, Oscillators};
use crate::trace::Trace;
use dzlab_core::Vector;
use dzlab_core::actuator::Actuator;
use dzlab_core::control::{Controller, Sample};
use dzlab_core::dynamics::Manipulator;

/// Timing and stopping rules of a run (validated by the scenario layer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Controller sample period `T` \[s\].
    pub control_period: f64,
    /// Number of RK4 plant steps per control period (`T / h`), ≥ 1.
    pub substeps: usize,
    /// Number of control periods in the run.
    pub periods: usize,
    /// `|q_j|` above this stops the run as diverged \[rad\].
    pub max_abs_q: f64,
    /// `|q̇_j|` above this stops the run as diverged \[rad/s\].
    pub max_abs_dq: f64,
}

/// Why a run stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// Ran to the end.
    Completed,
    /// A non-finite value appeared in the state or the command.
    NonFinite {
        /// Time of detection \[s\].
        t: f64,
        /// What was non-finite.
        what: &'static str,
        /// Last state `q` (as recorded).
        q: Vec<f64>,
        /// Last state `q̇`.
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
}

impl Termination {
    /// Short name for reports: `completed`, `non_finite`, `diverged`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::NonFinite { .. } => "non_finite",
            Self::Diverged { .. } => "diverged",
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
        }
    }
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Recorded rows.
    pub trace: Trace,
    /// Why it stopped.
    pub termination: Termination,
}

/// Trace column names for `N` joints and the controller's diagnostic channels.
pub fn column_names<const N: usize>(diagnostics: &[&str]) -> Vec<String> {
    let mut names = vec!["t".to_string()];
    for j in 1..=N {
        for base in ["q", "dq", "qref", "u", "tau"] {
            names.push(format!("{base}_{j}"));
        }
    }
    for j in 1..=N {
        for d in diagnostics {
            names.push(format!("{d}_{j}"));
        }
    }
    names
}

/// Runs the closed loop. Deterministic: the same inputs give a bit-identical trace.
pub fn simulate<const N: usize, M: Manipulator<N>, C: Controller<N>>(
    cfg: &SimConfig,
    plant: &Plant<N, M>,
    actuators: &[Actuator; N],
    controller: &C,
    reference: &JointSignals<N>,
    x0: State<N>,
) -> RunOutput {
    let diag_names = controller.diagnostic_names();
    let mut trace = Trace::with_capacity(column_names::<N>(diag_names), cfg.periods + 1);
    let mut state = controller.initial_state();
    let h = cfg.control_period / cfg.substeps as f64;
    let mut x = x0;
    let mut refs = Oscillators::new(reference, cfg.control_period);
    let mut dist = Oscillators::new(&plant.disturbance, 0.5 * h);
    let to_vec = |v: &Vector<N>| v.iter().copied().collect::<Vec<_>>();
    for k in 0..=cfg.periods {
        let t = k as f64 * cfg.control_period;
        let (q_ref, dq_ref, ddq_ref) = refs.eval();
        refs.advance();
        let y = Sample { t, q: x.q, dq: x.dq, q_ref, dq_ref, ddq_ref };
        let u = controller.update(&mut state, &y);
        let tau = Vector::<N>::from_fn(|j, _| actuators[j].output(u[j]));
        let row = trace.push_zeroed();
        let (head, diag) = row.split_at_mut(1 + 5 * N);
        head[0] = t;
        for (j, r) in head[1..].chunks_exact_mut(5).enumerate() {
            r.copy_from_slice(&[x.q[j], x.dq[j], q_ref[j], u[j], tau[j]]);
        }
        controller.diagnostics(&state, diag);
        if !(all_finite(u.as_slice()) && all_finite(diag)) {
            let termination =
                Termination::NonFinite { t, what: "controller output", q: to_vec(&x.q), dq: to_vec(&x.dq) };
            return RunOutput { trace, termination };
        }
        if k == cfg.periods {
            break;
        }
        for i in 0..cfg.substeps {
            let d0 = dist.value();
            dist.advance();
            let d_mid = dist.value();
            dist.advance();
            x = plant.rk4_step_with(&x, &tau, h, &[d0, d_mid, dist.value()]);
            // One test on the common path: false for NaN, ±∞ and values beyond the limits alike.
            let inside = x.q.iter().all(|v| v.abs() <= cfg.max_abs_q) & x.dq.iter().all(|v| v.abs() <= cfg.max_abs_dq);
            if !inside {
                let ts = t + (i + 1) as f64 * h;
                let termination = if all_finite(x.q.as_slice()) && all_finite(x.dq.as_slice()) {
                    Termination::Diverged { t: ts, q: to_vec(&x.q), dq: to_vec(&x.dq) }
                } else {
                    Termination::NonFinite { t: ts, what: "plant state", q: to_vec(&x.q), dq: to_vec(&x.dq) }
                };
                return RunOutput { trace, termination };
            }
        }
    }
    RunOutput { trace, termination: Termination::Completed }
}

/// Whether every value is finite, without a branch per value: `0 · v` is `±0` for finite `v` and
/// NaN for NaN or ±∞, and a sum of zeros is zero.
#[inline(always)]
fn all_finite(v: &[f64]) -> bool {
    v.iter().fold(0.0, |acc, &x| acc + 0.0 * x) == 0.0
}
