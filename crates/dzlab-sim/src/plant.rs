//! # Continuous plant and its integrator
//!
//! One plant for every arm: `M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) = u_D ± τ_d`, the actuator output
//! `u_D` held over a step (zero-order hold), integrated with the one fixed-step Runge–Kutta 4
//! ([`rk4`]) or advanced by seed 002's discrete map (eq. 10). Friction `F(q̇)` and the
//! disturbance are evaluated inside every RK4 stage, at the stage's own state and time.
//!
//! The papers disagree on where the disturbance enters, and the plant carries it as data
//! ([`DisturbanceSign`]): seed 000 eq. (1) writes `τ_d(t)` on the left side (`u_D − τ_d`,
//! [`DisturbanceSign::Minus`]); seed 002 eq. (1) adds its state-dependent `τ_d(t, q)` to the input
//! (`τ + τ_d`, [`DisturbanceSign::Plus`]). Negating a floating-point number is exact, so either sign
//! gives the bits of the form each paper prints.

use crate::engine::rk4::{STAGE_TIME, Stages, rk4};
use crate::signal::{JointSignals, Oscillators};
use dzlab_core::Vector;
use dzlab_core::actuator::Friction;
use dzlab_core::dynamics::{JointTrig, Manipulator, discrete};

pub use dzlab_core::dynamics::State;

/// Where a disturbance enters the joint equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DisturbanceSign {
    /// `u_D − τ_d`: on the left side of the equation of motion, with the load (seed 000 eq. 1).
    Minus,
    /// `τ + τ_d`: added to the input (seed 002 eq. 1).
    Plus,
}

impl DisturbanceSign {
    /// `τ_d` as it enters, `−τ_d` or `τ_d` (negation is exact): the one place the sign is
    /// applied, for a joint vector or one joint (the heap-sized chains).
    #[inline(always)]
    pub fn apply<T: core::ops::Neg<Output = T>>(self, d: T) -> T {
        match self {
            Self::Plus => d,
            Self::Minus => -d,
        }
    }
}

/// An external joint disturbance \[N·m\].
#[derive(Debug, Clone, PartialEq)]
pub enum Disturbance<const N: usize> {
    /// A sum of sines per joint, `τ_d(t)` (seed 000 eq. 48).
    Sines {
        /// The signals.
        signals: JointSignals<N>,
        /// Where it enters.
        sign: DisturbanceSign,
    },
    /// `τ_d,j = a cos(ω t) cos(q_j)` (seed 002 Section 5.1), state dependent.
    StateCos {
        /// Amplitude `a` \[N·m\].
        amplitude: f64,
        /// Frequency `ω` \[rad/s\].
        omega: f64,
        /// Where it enters.
        sign: DisturbanceSign,
    },
}

impl<const N: usize> Disturbance<N> {
    /// No disturbance.
    pub fn none() -> Self {
        Self::Sines { signals: JointSignals::zero(), sign: DisturbanceSign::Minus }
    }

    /// `τ_d(t, q)` as it enters (already signed: the plant adds it to `u_D`).
    #[inline]
    pub fn signed(&self, t: f64, q: &Vector<N>) -> Vector<N> {
        let (d, sign) = match self {
            Self::Sines { signals, sign } => (signals.value(t), *sign),
            Self::StateCos { amplitude, omega, sign } => {
                let c = amplitude * (omega * t).cos();
                (q.map(|x| c * x.cos()), *sign)
            }
        };
        sign.apply(d)
    }
}

/// How a [`Plant`] advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integration {
    /// The continuous arm, [`rk4`] sub-steps under the zero-order hold.
    Continuous,
    /// Seed 002's discrete model (eq. 10), one step per control period (the engine's sub-step is
    /// the control period).
    DiscreteEq10,
}

/// The true plant: rigid-body model, friction and external disturbance.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant<const N: usize, M> {
    /// Rigid-body model (the truth, not the controller's nominal model).
    pub model: M,
    /// Joint friction `F(q̇)`.
    pub friction: Friction<N>,
    /// Disturbance and where it enters.
    pub disturbance: Disturbance<N>,
    /// Continuous (RK4) or the discrete eq. (10) map.
    pub integration: Integration,
}

impl<const N: usize, M> Plant<N, M> {
    /// Seed 000's form: `τ_d(t)` sums of sines on the left side (`u_D − τ_d`), RK4.
    pub fn with_load_disturbance(model: M, friction: Friction<N>, disturbance: JointSignals<N>) -> Self {
        Self {
            model,
            friction,
            disturbance: Disturbance::Sines { signals: disturbance, sign: DisturbanceSign::Minus },
            integration: Integration::Continuous,
        }
    }

    /// The sines of a [`Disturbance::Sines`] (zero for the other kinds).
    fn sines(&self) -> Option<(&JointSignals<N>, DisturbanceSign)> {
        match &self.disturbance {
            Disturbance::Sines { signals, sign } => Some((signals, *sign)),
            Disturbance::StateCos { .. } => None,
        }
    }
}

impl<const N: usize, M: Manipulator<N>> Plant<N, M> {
    /// `q̈ = M⁻¹ (u_D ± τ_d − C q̇ − G − F(q̇))` at `(t, x)`.
    #[inline]
    pub fn acceleration(&self, t: f64, x: &State<N>, tau: &Vector<N>) -> Vector<N> {
        self.acceleration_with(x, &(tau + self.disturbance.signed(t, &x.q)))
    }

    /// `q̈` for a net input `u_D ± τ_d` already evaluated: the plant's right-hand side, eq. (1)
    /// `M q̈ + C q̇ + G = (u_D ± τ_d) − F(q̇)` solved for `q̈` — friction by the core's one
    /// [`Friction::input`], the rigid body by the model's one forward dynamics (for the 2-link
    /// arm [`dzlab_core::dynamics::TwoLinkCoefficients::forward_dynamics`], which the four-lane
    /// batch calls per lane; for a chain its ABA, which the heap-sized chain shares).
    #[inline(always)]
    fn acceleration_with(&self, x: &State<N>, net: &Vector<N>) -> Vector<N> {
        self.model.forward_dynamics(&x.q, &x.dq, &self.friction.input(net, &x.dq))
    }

    /// The same with the joint sines and cosines of `x.q` given.
    #[inline(always)]
    fn acceleration_trig(&self, trig: &JointTrig<N>, x: &State<N>, net: &Vector<N>) -> Vector<N> {
        self.model.forward_dynamics_trig(trig, &x.dq, &self.friction.input(net, &x.dq))
    }

    /// One step of length `h` \[s\] from `(t, x)` with the held input `tau` (an RK4 step, or
    /// the eq. 10 map), evaluating the disturbance directly (no oscillator bank).
    #[inline]
    pub fn step_at(&self, t: f64, x: &State<N>, tau: &Vector<N>, h: f64) -> State<N> {
        if let (Some(_), Integration::Continuous) = (self.sines(), self.integration) {
            let d = [t, t + 0.5 * h, t + h].map(|ts| self.disturbance.signed(ts, &x.q));
            return self.step_with(x, tau, h, &d);
        }
        self.step_state_dependent(t, x, tau, h)
    }

    /// An RK4 step with a time-only disturbance already evaluated, as it enters (signed), at `t`,
    /// `t + h/2` and `t + h` (the simulator supplies them from an [`crate::signal::Oscillators`]
    /// bank), by the one [`rk4`].
    ///
    /// For a model with [`Manipulator::USES_JOINT_TRIG`], the joint sines and cosines are
    /// evaluated once at the step's start and shifted to each stage's angles
    /// ([`JointTrig::at`], exact to a few ulp); the stages then wait on a short polynomial instead
    /// of a full `sin_cos`.
    #[inline(never)]
    pub fn step_with(&self, x: &State<N>, tau: &Vector<N>, h: f64, d: &[Vector<N>; 3]) -> State<N> {
        let net = [tau + d[0], tau + d[1], tau + d[2]];
        if M::USES_JOINT_TRIG {
            return rk4(x, h, TrigStages { plant: self, base: JointTrig::new(&x.q), net });
        }
        rk4(x, h, PlainStages { plant: self, net })
    }

    /// A step whose disturbance is evaluated at each stage's own state (seed 002's
    /// `τ_d(t, q)`), or the eq. (10) map. Friction that is exactly zero is not evaluated (seed 002's
    /// arm has none; the bits are those of the frictionless form the paper prints).
    #[inline]
    fn step_state_dependent(&self, t: f64, x: &State<N>, tau: &Vector<N>, h: f64) -> State<N> {
        let frictionless = self.friction == Friction::NONE;
        let input = |dq: &Vector<N>, net: Vector<N>| if frictionless { net } else { self.friction.input(&net, dq) };
        match self.integration {
            Integration::Continuous => rk4(x, h, |stage: usize, s: &State<N>| {
                let ts = t + STAGE_TIME[stage] * h;
                self.model.forward_dynamics(&s.q, &s.dq, &input(&s.dq, tau + self.disturbance.signed(ts, &s.q)))
            }),
            Integration::DiscreteEq10 => {
                // Seed 002 eq. (10): the disturbance at the sample, beside the held input.
                let u = input(&x.dq, *tau);
                let (q, dq) = discrete::step(&self.model, &x.q, &x.dq, &u, &self.disturbance.signed(t, &x.q), h);
                State { q, dq }
            }
        }
    }
}

/// The signed sum-of-sines disturbance at a step's start, middle and end (`t`, `t + h/2`, `t + h`)
/// from its oscillator bank on the half-step grid, which it advances to the next step's start.
#[inline(always)]
pub(crate) fn step_disturbance<const N: usize>(dist: &mut Oscillators<N>, sign: DisturbanceSign) -> [Vector<N>; 3] {
    let d0 = dist.value();
    dist.advance();
    let d_mid = dist.value();
    dist.advance();
    let d1 = dist.value();
    [d0, d_mid, d1].map(|d| sign.apply(d))
}

/// Which of the three net inputs (at `t`, `t + h/2`, `t + h`) RK4 stage `S` uses.
pub const NET_OF_STAGE: [usize; 4] = [0, 1, 1, 2];

/// The stages of [`Plant::step_with`] with the net inputs at `t`, `t + h/2`, `t + h`.
struct PlainStages<'a, const N: usize, M> {
    plant: &'a Plant<N, M>,
    net: [Vector<N>; 3],
}

impl<const N: usize, M: Manipulator<N>> Stages<N> for PlainStages<'_, N, M> {
    #[inline(always)]
    fn accel<const S: usize>(&mut self, x: &State<N>) -> Vector<N> {
        self.plant.acceleration_with(x, &self.net[NET_OF_STAGE[S]])
    }
}

/// As [`PlainStages`], with the joint sines and cosines of the step's start shifted to each
/// stage's angles.
struct TrigStages<'a, const N: usize, M> {
    plant: &'a Plant<N, M>,
    base: JointTrig<N>,
    net: [Vector<N>; 3],
}

impl<const N: usize, M: Manipulator<N>> Stages<N> for TrigStages<'_, N, M> {
    #[inline(always)]
    fn accel<const S: usize>(&mut self, x: &State<N>) -> Vector<N> {
        let trig = if S == 0 { self.base } else { self.base.at(&x.q) };
        self.plant.acceleration_trig(&trig, x, &self.net[NET_OF_STAGE[S]])
    }
}

/// A continuous plant driven through a zero-order hold: the engine's plant trait. The input
/// `tau` (actuator output) is held over a step; disturbances are the plant's own, evaluated at
/// each stage's time and state.
pub trait ContinuousPlant<const N: usize> {
    /// Per-run evaluation state (e.g. a disturbance evaluated along the sub-step grid).
    type Cursor;

    /// The cursor at `t = 0` for steps of `h` \[s\].
    fn cursor(&self, h: f64) -> Self::Cursor;

    /// Advances `x` over `[t, t + h]` under the held input `tau`. Steps are taken in order.
    fn step(&self, cursor: &mut Self::Cursor, t: f64, x: &State<N>, tau: &Vector<N>, h: f64) -> State<N>;
}

impl<const N: usize, M: Manipulator<N>> ContinuousPlant<N> for Plant<N, M> {
    /// A time-only disturbance's oscillator bank on the half-step grid (RK4 stage times); empty
    /// for the other kinds.
    type Cursor = Oscillators<N>;

    fn cursor(&self, h: f64) -> Oscillators<N> {
        match self.sines() {
            Some((signals, _)) => Oscillators::new(signals, 0.5 * h),
            None => Oscillators::new(&JointSignals::zero(), 0.5 * h),
        }
    }

    #[inline(always)]
    fn step(&self, dist: &mut Oscillators<N>, t: f64, x: &State<N>, tau: &Vector<N>, h: f64) -> State<N> {
        match (self.integration, self.sines()) {
            (Integration::Continuous, Some((_, sign))) => self.step_with(x, tau, h, &step_disturbance(dist, sign)),
            _ => self.step_state_dependent(t, x, tau, h),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dzlab_core::dynamics::TwoLinkArm;

    /// With no input, friction or gravity, total kinetic energy is conserved to RK4's order.
    #[test]
    fn integration_conserves_energy_without_input() {
        let arm = TwoLinkArm { g: 0.0, ..TwoLinkArm::seed000() };
        let p = Plant::with_load_disturbance(arm, Friction::NONE, JointSignals::zero());
        let energy = |x: &State<2>| 0.5 * (x.dq.transpose() * arm.mass_matrix(&x.q) * x.dq)[0];
        let mut x = State { q: Vector::<2>::new(0.3, 1.0), dq: Vector::<2>::new(1.0, -2.0) };
        let e0 = energy(&x);
        let tau = Vector::<2>::zeros();
        let drift = |h: f64| {
            let mut y = x;
            let n = (1.0 / h).round() as usize;
            for k in 0..n {
                y = p.step_at(k as f64 * h, &y, &tau, h);
            }
            (energy(&y) - e0).abs()
        };
        let (d1, d2) = (drift(1e-2), drift(5e-3));
        assert!(d1 < 1e-5 * e0, "drift {d1}");
        // Fourth order: halving h divides the error by about 16 (allow 8..32).
        assert!(d1 / d2 > 8.0 && d1 / d2 < 40.0, "ratio {}", d1 / d2);
        x = p.step_at(0.0, &x, &tau, 1e-3);
        assert!(x.q.iter().all(|v| v.is_finite()));
    }
}
