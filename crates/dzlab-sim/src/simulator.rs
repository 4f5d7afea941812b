//! # Sampled-data simulation of one arm (study A's entry point)
//!
//! [`simulate`] runs an arm, its actuator chain and a controller through the one loop of
//! [`crate::engine`] (zero-order hold, RK4 sub-steps, termination after every sub-step, the
//! t = 0 convention documented there) and records the trace. Per control tick `k` (period `T`,
//! `t_k = k T`):
//!
//! 1. sample the plant state `x(t_k)` and the reference `q_d(t_k)` (with derivatives);
//! 2. `u_k = controller.update(sample)`; the actuator output `τ_k = sat(D(u_k))`;
//! 3. record the row `t_k, q, q̇, q_d, u_k, τ_k, diagnostics`;
//! 4. hold `τ_k` over `[t_k, t_{k+1})` while the plant takes `T / h` RK4 steps of length `h`.
//!
//! The reference (at the samples) and the disturbance (at the RK4 stage times) are evaluated along
//! their uniform grids by [`crate::signal::Oscillators`] (exact rotation recurrence, as accurate as
//! direct evaluation).

use crate::engine::arm::{ArmSystem, Limits};
use crate::engine::{self, Timing};
use crate::plant::{ContinuousPlant, State};
use crate::reference::Reference;
use dzlab_core::actuator::Actuator;
use dzlab_core::control::Controller;
use dzlab_core::sensor::JointSensors;

pub use crate::engine::arm::column_names;
pub use crate::engine::{RunOutput, Termination};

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

impl SimConfig {
    /// The engine's timing.
    pub fn timing(&self) -> Timing {
        Timing { control_period: self.control_period, substeps: self.substeps, periods: self.periods }
    }

    /// The divergence limits.
    pub fn limits(&self) -> Limits {
        Limits { max_abs_q: self.max_abs_q, max_abs_dq: self.max_abs_dq }
    }
}

/// Runs the closed loop of one arm with ideal sensors. Deterministic: the same inputs give a bit-identical trace.
pub fn simulate<const N: usize, P: ContinuousPlant<N>, C: Controller<N>>(
    cfg: &SimConfig,
    plant: &P,
    actuators: &[Actuator; N],
    controller: &C,
    reference: &Reference<N>,
    x0: State<N>,
) -> RunOutput {
    let system = ArmSystem {
        plant,
        actuators,
        sensors: &JointSensors::IDEAL,
        controller,
        reference,
        x0,
        timing: cfg.timing(),
        limits: cfg.limits(),
    };
    engine::simulate(&system)
}
