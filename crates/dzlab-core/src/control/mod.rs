//! # Controllers
//!
//! Every controller maps one [`Sample`] (measured state and reference at a sampling instant) to a
//! command `u` that enters the actuator. Its gains are immutable; everything it adapts or
//! remembers lives in [`Controller::State`], owned by the caller (simulator or firmware), so one
//! configuration can drive many runs.
//!
//! - [`pd::Pd`]: PD, optionally with nominal gravity compensation (baseline of seed 000);
//! - [`sliding_mode::Smc`]: sliding-mode control, seed 000 eq. (31) without the networks;
//! - [`rasmc::Rasmc`]: robust adaptive SMC = eq. (31) + the RBF dead-zone estimator/compensator
//!   (and `alloc`'s [`rasmc::RasmcDyn`], the same for a heap-sized chain);
//!   [`rasmc_batch::RasmcBatch`] advances 4 of them (Monte Carlo draws of the 2-link arm) together;
//! - [`teleop`]: seed 001's PD excitation (16), passivity-based SMC in locked/shape coordinates
//!   (17–46), the drive with its inverse dead zone (47–49) and the interaction torques (50–51).
//! - [`discrete_pd::DiscretePd`], [`robust_sat::RobustSat`] and (`alloc`) [`actor_critic::ActorCritic`]:
//!   study C (seed 002), with [`sampled_loop`] for the stability of the sampled PD loop.
//! - [`servo_drive::FirmwareLoop`] and [`servo_drive::VoltageDrive`]: a servo in PWM mode, its own
//!   firmware loop or a torque law behind the nominal motor inverse (issue 24).
use crate::Real;

#[cfg(feature = "alloc")]
pub mod actor_critic;
pub mod discrete_pd;
pub mod pd;
pub mod rasmc;
pub mod rasmc_batch;
pub mod robust_sat;
pub mod sampled_loop;
pub mod servo_drive;
pub mod sliding_mode;
pub mod teleop;

#[cfg(feature = "alloc")]
pub use actor_critic::{ActorCritic, ActorCriticState};
pub use discrete_pd::{DiscretePd, Padding};
#[cfg(feature = "alloc")]
pub use pd::PdDyn;
pub use pd::{Pd, pd_joint};
pub use rasmc::{Rasmc, RasmcState};
#[cfg(feature = "alloc")]
pub use rasmc::{RasmcDyn, RasmcDynState};
pub use rasmc_batch::{BATCH, RasmcBatch, RasmcBatchState, SampleBatch};
pub use robust_sat::{RobustSat, RobustSatState};
pub use servo_drive::{FirmwareLoop, VoltageDrive, motor_inverse};
pub use sliding_mode::{NominalModel, SlidingModeLaw, SlidingSurface, Smc, SmcState, Switching, SwitchingSign};
#[cfg(feature = "alloc")]
pub use sliding_mode::{SmcDyn, SmcDynWork};

use crate::Vector;

/// What a controller sees at one sampling instant `t`: the measured joint state and the
/// reference with its first two derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<const N: usize> {
    /// Sampling instant \[s\].
    pub t: Real,
    /// Joint angles `q` \[rad\].
    pub q: Vector<N>,
    /// Joint velocities `q̇` \[rad/s\].
    pub dq: Vector<N>,
    /// Reference `q_d` \[rad\].
    pub q_ref: Vector<N>,
    /// Reference velocity `q̇_d` \[rad/s\].
    pub dq_ref: Vector<N>,
    /// Reference acceleration `q̈_d` \[rad/s²\].
    pub ddq_ref: Vector<N>,
    /// Preview: `q_d` at `t + n T` \[rad\] for a controller that asks for `n =`
    /// [`Controller::preview_samples`] `> 0` samples ahead (seed 002's `p_dᵏ⁺²`); `None` when the
    /// caller has no preview (the controller then falls back on its own rule).
    pub q_ref_ahead: Option<Vector<N>>,
}

impl<const N: usize> Sample<N> {
    /// Tracking error `e = q_d − q` (seed 000 eq. 27).
    #[inline]
    pub fn error(&self) -> Vector<N> {
        self.q_ref - self.q
    }

    /// Error rate `ė = q̇_d − q̇`.
    #[inline]
    pub fn error_rate(&self) -> Vector<N> {
        self.dq_ref - self.dq
    }
}

/// A discrete-time controller of an `N`-joint arm.
///
/// Only [`Controller::update`] and [`Controller::initial_state`] are required.
///
/// **Command first, adaptation after.** [`Controller::update`] is one whole sample. A controller
/// with online adaptation may also split it: [`Controller::command`] computes everything the
/// output needs and [`Controller::adapt`] then advances the estimates with the same sample;
/// `command` followed by `adapt` is exactly `update` (same state, same bits). A loop can then
/// issue the command before the adaptation: on a microcontroller the drives are written before
/// the learning step (a shorter sample-to-actuation delay); in the simulator the adaptation runs
/// after the plant step has been issued. The defaults (`command` = `update`, no `adapt`) suit
/// controllers without that split.
pub trait Controller<const N: usize> {
    /// Everything the controller adapts or remembers between samples.
    type State: Clone;

    /// State at `t = 0`.
    fn initial_state(&self) -> Self::State;

    /// The command `u` entering the actuator for sample `y` (advances `state` by one sample).
    fn update(&self, state: &mut Self::State, y: &Sample<N>) -> Vector<N>;

    /// The command for sample `y`, with the adaptation of this sample left to
    /// [`Controller::adapt`], which must follow before the next `command`. Default: `update`.
    #[inline]
    fn command(&self, state: &mut Self::State, y: &Sample<N>) -> Vector<N> {
        self.update(state, y)
    }

    /// Completes the sample begun by [`Controller::command`]. Default: nothing to do.
    #[inline]
    fn adapt(&self, state: &mut Self::State, y: &Sample<N>) {
        let _ = (state, y);
    }

    /// How many samples ahead the controller wants the reference (`Sample::q_ref_ahead`); 0 (the
    /// default) for none.
    fn preview_samples(&self) -> usize {
        0
    }

    /// Names of per-joint diagnostic channels (e.g. `"s"`), recorded as `name_j` trace columns.
    fn diagnostic_names(&self) -> &'static [&'static str] {
        &[]
    }

    /// Values of the diagnostic channels after the last `update` (or `command` + `adapt`), joint-major:
    /// `out[j * k + c]` is channel `c` of joint `j` (`k` channels).
    fn diagnostics(&self, state: &Self::State, out: &mut [Real]) {
        let _ = (state, out);
    }
}

/// A boxed controller is that controller (a large one, e.g. the actor–critic's networks, is kept
/// on the heap by the simulator's dispatch); every call forwards.
#[cfg(feature = "alloc")]
impl<const N: usize, C: Controller<N> + ?Sized> Controller<N> for alloc::boxed::Box<C> {
    type State = C::State;

    #[inline]
    fn initial_state(&self) -> C::State {
        (**self).initial_state()
    }

    #[inline]
    fn update(&self, state: &mut C::State, y: &Sample<N>) -> Vector<N> {
        (**self).update(state, y)
    }

    #[inline]
    fn command(&self, state: &mut C::State, y: &Sample<N>) -> Vector<N> {
        (**self).command(state, y)
    }

    #[inline]
    fn adapt(&self, state: &mut C::State, y: &Sample<N>) {
        (**self).adapt(state, y)
    }

    #[inline]
    fn preview_samples(&self) -> usize {
        (**self).preview_samples()
    }

    #[inline]
    fn diagnostic_names(&self) -> &'static [&'static str] {
        (**self).diagnostic_names()
    }

    #[inline]
    fn diagnostics(&self, state: &C::State, out: &mut [Real]) {
        (**self).diagnostics(state, out)
    }
}
