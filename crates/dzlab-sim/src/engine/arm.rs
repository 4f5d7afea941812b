//! # One arm in the loop: plant, actuator chain, controller, reference
//!
//! Per sample `k` ([`super::run`] owns the loop):
//!
//! 1. the reference gives `(q_d, q̇_d, q̈_d)(t_k)` and, for a controller that looks ahead
//!    ([`Controller::preview_samples`] `= n > 0`), `q_d(t_k + n T)`;
//! 2. the sensor stage ([`JointSensors`]: encoder, velocity, delay) gives what the controller
//!    sees of the state, and the controller maps the sample `(t_k, q, q̇, q_d, …)` to the command
//!    `u_k` ([`Controller::command`], then [`Controller::adapt`]);
//! 3. each joint's actuator chain gives the output `τ_k = sat(D(u_k))`, held over the period;
//! 4. the row `t_k, (q_j, q̇_j, q_d,j, u_j, τ_j)_j, diagnostics` is recorded (`q`, `q̇`: the
//!    plant's state, not the measurement);
//! 5. the plant ([`ContinuousPlant`]) takes the period's sub-steps.

use super::{Check, System, Timing, all_finite, check_box};
use crate::plant::{ContinuousPlant, State};
use crate::reference::{Reference, ReferenceCursor};
use dzlab_core::Vector;
use dzlab_core::actuator::Actuator;
use dzlab_core::control::{Controller, Sample};
use dzlab_core::sensor::{JointSensors, JointSensorsState};

/// Divergence limits of an arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// `|q_j|` above this stops the run as diverged \[rad\].
    pub max_abs_q: f64,
    /// `|q̇_j|` above this stops the run as diverged \[rad/s\].
    pub max_abs_dq: f64,
}

/// Trace column names for `N` joints and the controller's diagnostic channels: `t`, then per
/// joint `q_j, dq_j, qref_j, u_j, tau_j`, then per joint every channel `name_j`.
pub fn column_names<const N: usize>(diagnostics: &[&str]) -> Vec<String> {
    column_names_n(N, diagnostics)
}

/// [`column_names`] for a joint count known at run time.
pub fn column_names_n(n: usize, diagnostics: &[&str]) -> Vec<String> {
    let mut names = vec!["t".to_string()];
    for j in 1..=n {
        for base in ["q", "dq", "qref", "u", "tau"] {
            names.push(format!("{base}_{j}"));
        }
    }
    for j in 1..=n {
        for d in diagnostics {
            names.push(format!("{d}_{j}"));
        }
    }
    names
}

/// Whether an arm row of `n` joints is finite where it can fail: the commands `u_j`, the
/// actuator outputs `τ_j` and the diagnostics (the state is checked after every sub-step and the
/// reference is finite by validation).
#[inline(always)]
pub fn arm_row_is_finite(row: &[f64], n: usize) -> bool {
    let (head, diag) = row.split_at(1 + 5 * n);
    let acc = head[1..].chunks_exact(5).fold(0.0, |acc, r| acc + 0.0 * r[3] + 0.0 * r[4]);
    acc == 0.0 && all_finite(diag)
}

/// One arm with its actuators and controller (borrowed configuration).
#[derive(Debug)]
pub struct ArmSystem<'a, const N: usize, P, C> {
    /// The plant.
    pub plant: &'a P,
    /// Actuator chain per joint.
    pub actuators: &'a [Actuator; N],
    /// The measurement stage ([`JointSensors::IDEAL`]: the controller sees the plant's state).
    pub sensors: &'a JointSensors,
    /// The controller.
    pub controller: &'a C,
    /// The reference.
    pub reference: &'a Reference<N>,
    /// Initial state.
    pub x0: State<N>,
    /// Timing.
    pub timing: Timing,
    /// Divergence limits.
    pub limits: Limits,
}

/// Run state of an [`ArmSystem`].
#[derive(Debug)]
pub struct ArmContext<'a, const N: usize, P: ContinuousPlant<N>, C: Controller<N>> {
    /// Plant state.
    pub x: State<N>,
    /// Controller state.
    pub controller: C::State,
    /// The plant's evaluation state (e.g. its disturbance on the sub-step grid).
    pub plant: P::Cursor,
    /// The reference along the control grid.
    pub reference: ReferenceCursor<'a, N>,
    /// The held actuator output.
    pub tau: Vector<N>,
    /// The sensor stage's state.
    pub sensors: JointSensorsState<N>,
}

impl<'a, const N: usize, P: ContinuousPlant<N>, C: Controller<N>> System for ArmSystem<'a, N, P, C> {
    type Context = ArmContext<'a, N, P, C>;

    fn columns(&self) -> Vec<String> {
        column_names::<N>(self.controller.diagnostic_names())
    }

    fn timing(&self) -> Timing {
        self.timing
    }

    fn context(&self) -> Self::Context {
        let h = self.timing.control_period / self.timing.substeps as f64;
        ArmContext {
            x: self.x0,
            controller: self.controller.initial_state(),
            plant: self.plant.cursor(h),
            reference: ReferenceCursor::new(self.reference, self.timing.control_period),
            tau: Vector::zeros(),
            sensors: self.sensors.initial_state(self.timing.control_period, &self.x0.q, &self.x0.dq),
        }
    }

    #[inline]
    fn sample(&self, ctx: &mut Self::Context, _k: usize, t: f64, row: &mut [f64]) {
        let (q_ref, dq_ref, ddq_ref) = ctx.reference.next_sample();
        let n = self.controller.preview_samples();
        let q_ref_ahead = if n > 0 { Some(ctx.reference.ahead(n)) } else { None };
        let x = ctx.x;
        let (q, dq) =
            if self.sensors.is_ideal() { (x.q, x.dq) } else { self.sensors.measure(&mut ctx.sensors, &x.q, &x.dq) };
        let y = Sample { t, q, dq, q_ref, dq_ref, ddq_ref, q_ref_ahead };
        let u = self.controller.command(&mut ctx.controller, &y);
        ctx.tau = Vector::<N>::from_fn(|j, _| self.actuators[j].output(u[j]));
        self.controller.adapt(&mut ctx.controller, &y);
        let (head, diag) = row.split_at_mut(1 + 5 * N);
        head[0] = t;
        for (j, r) in head[1..].chunks_exact_mut(5).enumerate() {
            r.copy_from_slice(&[x.q[j], x.dq[j], q_ref[j], u[j], ctx.tau[j]]);
        }
        self.controller.diagnostics(&ctx.controller, diag);
    }

    /// The command `u_j`, the actuator output `τ_j` and the diagnostics (the state is checked
    /// after every sub-step and the reference is finite by validation).
    #[inline(always)]
    fn sample_is_finite(&self, row: &[f64]) -> bool {
        arm_row_is_finite(row, N)
    }

    #[inline]
    fn advance(&self, ctx: &mut Self::Context, t: f64, h: f64) {
        ctx.x = self.plant.step(&mut ctx.plant, t, &ctx.x, &ctx.tau, h);
    }

    #[inline]
    fn check(&self, ctx: &Self::Context) -> Check {
        check_box(ctx.x.q.as_slice(), ctx.x.dq.as_slice(), self.limits.max_abs_q, self.limits.max_abs_dq)
    }

    fn state(&self, ctx: &Self::Context) -> (Vec<f64>, Vec<f64>) {
        (ctx.x.q.iter().copied().collect(), ctx.x.dq.iter().copied().collect())
    }
}
