//! # Continuous plant and its integrator
//!
//! Seed 000 eq. (1): `M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) + τ_d(t) = u_D`, integrated with the
//! classical fixed-step Runge–Kutta 4 method. The actuator output `u_D` is held constant over a
//! step (zero-order hold); friction `F(q̇)` and the disturbance `τ_d(t)` are evaluated inside every
//! RK4 stage, at the stage's own state and time.

use crate::signal::JointSignals;
use dzlab_core::Vector;
use dzlab_core::actuator::Friction;
use dzlab_core::dynamics::{JointTrig, Manipulator};

/// Joint state `(q, q̇)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<const N: usize> {
    /// Angles \[rad\].
    pub q: Vector<N>,
    /// Velocities \[rad/s\].
    pub dq: Vector<N>,
}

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
    pub fn rk4_step(&self, t: f64, x: &State<N>, tau: &Vector<N>, h: f64) -> State<N> {
        let d = [self.disturbance.value(t), self.disturbance.value(t + 0.5 * h), self.disturbance.value(t + h)];
        self.rk4_step_with(x, tau, h, &d)
    }

    /// [`Plant::rk4_step`] with the disturbance already evaluated at `t`, `t + h/2` and `t + h`
    /// (the simulator supplies them from an [`crate::signal::Oscillators`] bank).
    ///
    /// For a model with [`Manipulator::USES_JOINT_TRIG`], the joint sines and cosines are
    /// evaluated once at the step's start and shifted to each stage's angles
    /// ([`JointTrig::at`], exact to a few ulp); the stages then wait on a short polynomial instead
    /// of a full `sin_cos`.
    #[inline]
    pub fn rk4_step_with(&self, x: &State<N>, tau: &Vector<N>, h: f64, d: &[Vector<N>; 3]) -> State<N> {
        let net0 = tau - d[0];
        let net_mid = tau - d[1];
        let net1 = tau - d[2];
        if M::USES_JOINT_TRIG {
            let base = JointTrig::new(&x.q);
            let f = |s: &State<N>, trig: &JointTrig<N>, net: &Vector<N>| (s.dq, self.acceleration_trig(trig, s, net));
            let (k1q, k1v) = f(x, &base, &net0);
            let x2 = State { q: x.q + k1q * (0.5 * h), dq: x.dq + k1v * (0.5 * h) };
            let (k2q, k2v) = f(&x2, &base.at(&x2.q), &net_mid);
            let x3 = State { q: x.q + k2q * (0.5 * h), dq: x.dq + k2v * (0.5 * h) };
            let (k3q, k3v) = f(&x3, &base.at(&x3.q), &net_mid);
            let x4 = State { q: x.q + k3q * h, dq: x.dq + k3v * h };
            let (k4q, k4v) = f(&x4, &base.at(&x4.q), &net1);
            let w = h / 6.0;
            return State {
                q: x.q + (k1q + (k2q + k3q) * 2.0 + k4q) * w,
                dq: x.dq + (k1v + (k2v + k3v) * 2.0 + k4v) * w,
            };
        }
        let f = |s: &State<N>, net: &Vector<N>| (s.dq, self.acceleration_with(s, net));
        let (k1q, k1v) = f(x, &net0);
        let x2 = State { q: x.q + k1q * (0.5 * h), dq: x.dq + k1v * (0.5 * h) };
        let (k2q, k2v) = f(&x2, &net_mid);
        let x3 = State { q: x.q + k2q * (0.5 * h), dq: x.dq + k2v * (0.5 * h) };
        let (k3q, k3v) = f(&x3, &net_mid);
        let x4 = State { q: x.q + k3q * h, dq: x.dq + k3v * h };
        let (k4q, k4v) = f(&x4, &net1);
        let w = h / 6.0;
        State { q: x.q + (k1q + (k2q + k3q) * 2.0 + k4q) * w, dq: x.dq + (k1v + (k2v + k3v) * 2.0 + k4v) * w }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dzlab_core::dynamics::TwoLinkArm;

    /// With no input, friction or gravity, total kinetic energy is conserved to RK4's order.
    #[test]
    fn rk4_conserves_energy_without_input() {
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
                y = p.rk4_step(k as f64 * h, &y, &tau, h);
            }
            (energy(&y) - e0).abs()
        };
        let (d1, d2) = (drift(1e-2), drift(5e-3));
        assert!(d1 < 1e-5 * e0, "drift {d1}");
        // Fourth order: halving h divides the error by about 16 (allow 8..32).
        assert!(d1 / d2 > 8.0 && d1 / d2 < 40.0, "ratio {}", d1 / d2);
        x = p.rk4_step(0.0, &x, &tau, 1e-3);
        assert!(x.q.iter().all(|v| v.is_finite()));
    }
}
