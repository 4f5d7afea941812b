//! # Continuous plant and its integrator
//!
//! Seed 000 eq. (1): `M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) + τ_d(t) = u_D`, integrated with the
//! classical fixed-step Runge–Kutta 4 method. The actuator output `u_D` is held constant over a
//! step (zero-order hold); friction `F(q̇)` and the disturbance `τ_d(t)` are evaluated inside every
//! RK4 stage, at the stage's own state and time.

use crate::engine::rk4::{STAGE_TIME, Stages, rk4};
use crate::signal::{JointSignals, Oscillators};
use dzlab_core::Vector;
use dzlab_core::actuator::Friction;
use dzlab_core::dynamics::{JointTrig, Manipulator, discrete};

pub use dzlab_core::dynamics::State;

/// The true plant: rigid-body model, friction and external disturbance.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant<const N: usize, M> {
    /// Rigid-body model (the truth, not the controller's nominal model).
    pub model: M,
    /// Joint friction `F(q̇)`.
    pub friction: Friction<N>,
    /// Disturbance `τ_d(t)` per joint \[N·m\], entering eq. (1) on the left side.
    pub disturbance: JointSignals<N>,
}

impl<const N: usize, M: Manipulator<N>> Plant<N, M> {
    /// `q̈ = M⁻¹ (u_D − C q̇ − G − F(q̇) − τ_d(t))`.
    #[inline]
    pub fn acceleration(&self, t: f64, x: &State<N>, tau: &Vector<N>) -> Vector<N> {
        self.acceleration_with(x, &(tau - self.disturbance.value(t)))
    }

    /// `q̈` for a net input `tau − τ_d` already evaluated.
    #[inline(always)]
    fn acceleration_with(&self, x: &State<N>, net: &Vector<N>) -> Vector<N> {
        let rhs = net - self.friction.torque(&x.dq);
        self.model.forward_dynamics(&x.q, &x.dq, &rhs)
    }

    /// The same with the joint sines and cosines of `x.q` given.
    #[inline(always)]
    fn acceleration_trig(&self, trig: &JointTrig<N>, x: &State<N>, net: &Vector<N>) -> Vector<N> {
        let rhs = net - self.friction.torque(&x.dq);
        self.model.forward_dynamics_trig(trig, &x.dq, &rhs)
    }

    /// One RK4 step of length `h` \[s\] from `(t, x)` with the held input `tau`. The disturbance
    /// is evaluated once per distinct stage time (`t`, `t + h/2`, `t + h`).
    #[inline]
    pub fn step_at(&self, t: f64, x: &State<N>, tau: &Vector<N>, h: f64) -> State<N> {
        let d = [self.disturbance.value(t), self.disturbance.value(t + 0.5 * h), self.disturbance.value(t + h)];
        self.step_with(x, tau, h, &d)
    }

    /// [`Plant::step_at`] with the disturbance already evaluated at `t`, `t + h/2` and `t + h`
    /// (the simulator supplies them from an [`crate::signal::Oscillators`] bank), by the one
    /// [`rk4`].
    ///
    /// For a model with [`Manipulator::USES_JOINT_TRIG`], the joint sines and cosines are
    /// evaluated once at the step's start and shifted to each stage's angles
    /// ([`JointTrig::at`], exact to a few ulp); the stages then wait on a short polynomial instead
    /// of a full `sin_cos`.
    #[inline(never)]
    pub fn step_with(&self, x: &State<N>, tau: &Vector<N>, h: f64, d: &[Vector<N>; 3]) -> State<N> {
        let net = [tau - d[0], tau - d[1], tau - d[2]];
        if M::USES_JOINT_TRIG {
            return rk4(x, h, TrigStages { plant: self, base: JointTrig::new(&x.q), net });
        }
        rk4(x, h, PlainStages { plant: self, net })
    }
}

/// Which of the three net inputs (at `t`, `t + h/2`, `t + h`) RK4 stage `S` uses.
const NET_OF_STAGE: [usize; 4] = [0, 1, 1, 2];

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
    /// The disturbance's oscillator bank on the half-step grid (RK4 stage times).
    type Cursor = Oscillators<N>;

    fn cursor(&self, h: f64) -> Oscillators<N> {
        Oscillators::new(&self.disturbance, 0.5 * h)
    }

    #[inline(always)]
    fn step(&self, dist: &mut Oscillators<N>, _t: f64, x: &State<N>, tau: &Vector<N>, h: f64) -> State<N> {
        let d0 = dist.value();
        dist.advance();
        let d_mid = dist.value();
        dist.advance();
        self.step_with(x, tau, h, &[d0, d_mid, dist.value()])
    }
}

/// How a [`DisturbedArm`] advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integration {
    /// The continuous arm, [`rk4`] sub-steps under the zero-order hold.
    Continuous,
    /// Seed 002's discrete model (eq. 10), one step per control period.
    DiscreteEq10,
}

/// Seed 002's plant (eq. 1 with the arm of eq. 53): `M(q) q̈ + C(q, q̇) q̇ + G(q) = τ + τ_d(t, q)`,
/// the disturbance `τ_d,j = a cos(ω t) cos(q_j)` entering on the **input** side (added to `τ`;
/// seed 000's [`Plant`] subtracts its `τ_d(t)`), no friction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbedArm<M> {
    /// Rigid-body model.
    pub model: M,
    /// Disturbance amplitude `a` \[N·m\].
    pub amplitude: f64,
    /// Disturbance frequency `ω` \[rad/s\].
    pub omega: f64,
    /// Continuous (RK4) or the discrete eq. (10) map.
    pub integration: Integration,
}

impl<M> DisturbedArm<M> {
    /// `τ_d(t, q)`.
    #[inline]
    pub fn disturbance<const N: usize>(&self, t: f64, q: &Vector<N>) -> Vector<N> {
        let c = self.amplitude * (self.omega * t).cos();
        q.map(|x| c * x.cos())
    }
}

impl<const N: usize, M: Manipulator<N>> ContinuousPlant<N> for DisturbedArm<M> {
    type Cursor = ();

    fn cursor(&self, _h: f64) {}

    #[inline]
    fn step(&self, _: &mut (), t: f64, x: &State<N>, tau: &Vector<N>, h: f64) -> State<N> {
        match self.integration {
            Integration::Continuous => rk4(x, h, |stage: usize, s: &State<N>| {
                let ts = t + STAGE_TIME[stage] * h;
                self.model.forward_dynamics(&s.q, &s.dq, &(tau + self.disturbance(ts, &s.q)))
            }),
            Integration::DiscreteEq10 => {
                let (q, dq) = discrete::step(&self.model, &x.q, &x.dq, tau, &self.disturbance(t, &x.q), h);
                State { q, dq }
            }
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
        let p = Plant { model: arm, friction: Friction::NONE, disturbance: JointSignals::zero() };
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
