//! # Manipulator dynamics
//!
//! Rigid-body model of seed 000, eq. (1) (friction and disturbance excluded, they live in
//! [`crate::actuator::friction`] and in the simulator):
//!
//! `M(q) q̈ + C(q, q̇) q̇ + G(q) = τ`
//!
//! `M` symmetric positive definite (Property 1), `Ṁ − 2C` skew-symmetric (Property 2).
use crate::Real;

pub mod chain;
pub mod discrete;
pub mod rk4;
mod two_link;
mod two_link_inertial;

pub use chain::{ChainData, ChainModel};
pub use rk4::State;
pub use two_link::{G1Form, TwoLinkArm};
pub use two_link_inertial::TwoLinkInertial;

use crate::{Matrix, Vector};

/// The dynamic terms at one state, computed together so that trigonometric functions are
/// evaluated once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicsTerms<const N: usize> {
    /// Inertia matrix `M(q)` \[kg·m²\].
    pub mass: Matrix<N>,
    /// Coriolis/centripetal matrix `C(q, q̇)` \[kg·m²/s\], chosen so that `Ṁ − 2C` is skew.
    pub coriolis: Matrix<N>,
    /// Gravity torque `G(q)` \[N·m\].
    pub gravity: Vector<N>,
}

/// Joint angles with the sine and cosine of each: what a model whose terms are trigonometric
/// in the joint angles needs, computed once and shifted cheaply to nearby angles (the stages of
/// one RK4 step) by [`crate::math::sin_cos_shift`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTrig<const N: usize> {
    /// Angles `q` \[rad\].
    pub q: Vector<N>,
    /// `sin q_j`.
    pub sin: Vector<N>,
    /// `cos q_j`.
    pub cos: Vector<N>,
}

impl<const N: usize> JointTrig<N> {
    /// Direct evaluation at `q` ([`crate::math::sin_cos`]; both joints in one pass for `N = 2`).
    #[inline(always)]
    pub fn new(q: &Vector<N>) -> Self {
        let (mut sin, mut cos) = (Vector::<N>::zeros(), Vector::<N>::zeros());
        if N == 2 {
            let (s, c) = crate::math::sin_cos2([q[0], q[1]]);
            (sin[0], sin[1], cos[0], cos[1]) = (s[0], s[1], c[0], c[1]);
        } else {
            for j in 0..N {
                (sin[j], cos[j]) = crate::math::sin_cos(q[j]);
            }
        }
        Self { q: *q, sin, cos }
    }

    /// The same at `q`, shifted from `self` by the angle-addition formulas when every
    /// `|q_j − self.q_j| ≤` [`crate::math::SHIFT_LIMIT`], else evaluated directly.
    #[inline(always)]
    pub fn at(&self, q: &Vector<N>) -> Self {
        let d = q - self.q;
        // Written so that NaN also takes the direct path.
        if !d.iter().all(|v| v.abs() <= crate::math::SHIFT_LIMIT) {
            return Self::new(q);
        }
        let (mut sin, mut cos) = (Vector::<N>::zeros(), Vector::<N>::zeros());
        for j in 0..N {
            (sin[j], cos[j]) = crate::math::sin_cos_shift(self.sin[j], self.cos[j], d[j]);
        }
        Self { q: *q, sin, cos }
    }
}

/// An `N`-joint rigid manipulator. Angles in rad, torques in N·m.
///
/// One required method, [`Manipulator::terms`]; the rest have defaults built on it.
pub trait Manipulator<const N: usize> {
    /// Whether [`Manipulator::terms_trig`] uses the sines and cosines it is given (models whose
    /// terms are trigonometric in the joint angles). The RK4 integrator then evaluates them once
    /// per step and shifts them to the stage angles ([`JointTrig::at`]). Default: `false`.
    const USES_JOINT_TRIG: bool = false;

    /// `M(q)`, `C(q, q̇)` and `G(q)` at one state.
    fn terms(&self, q: &Vector<N>, dq: &Vector<N>) -> DynamicsTerms<N>;

    /// [`Manipulator::terms`] at `trig.q` with the joint sines and cosines already evaluated.
    /// Default: `terms(&trig.q, dq)`.
    #[inline(always)]
    fn terms_trig(&self, trig: &JointTrig<N>, dq: &Vector<N>) -> DynamicsTerms<N> {
        self.terms(&trig.q, dq)
    }

    /// [`Manipulator::forward_dynamics`] at `trig.q` with the joint sines and cosines given.
    #[inline(always)]
    fn forward_dynamics_trig(&self, trig: &JointTrig<N>, dq: &Vector<N>, tau: &Vector<N>) -> Vector<N> {
        if Self::USES_JOINT_TRIG {
            let t = self.terms_trig(trig, dq);
            solve_spd(&t.mass, &(tau - t.coriolis * dq - t.gravity))
        } else {
            self.forward_dynamics(&trig.q, dq, tau)
        }
    }

    /// `M(q)`.
    fn mass_matrix(&self, q: &Vector<N>) -> Matrix<N> {
        self.terms(q, &Vector::zeros()).mass
    }

    /// `C(q, q̇)`.
    fn coriolis_matrix(&self, q: &Vector<N>, dq: &Vector<N>) -> Matrix<N> {
        self.terms(q, dq).coriolis
    }

    /// `G(q)`.
    fn gravity(&self, q: &Vector<N>) -> Vector<N> {
        self.terms(q, &Vector::zeros()).gravity
    }

    /// Inverse dynamics `τ = M q̈ + C q̇ + G`.
    fn inverse_dynamics(&self, q: &Vector<N>, dq: &Vector<N>, ddq: &Vector<N>) -> Vector<N> {
        let t = self.terms(q, dq);
        t.mass * ddq + t.coriolis * dq + t.gravity
    }

    /// Forward dynamics `q̈ = M⁻¹ (τ − C q̇ − G)`. Returns NaN when `M` is not positive definite,
    /// so that the simulator's non-finite check stops the run.
    fn forward_dynamics(&self, q: &Vector<N>, dq: &Vector<N>, tau: &Vector<N>) -> Vector<N> {
        let t = self.terms(q, dq);
        solve_spd(&t.mass, &(tau - t.coriolis * dq - t.gravity))
    }
}

/// Solves `M x = b` for symmetric positive definite `M` (closed form for `N ≤ 2`, Cholesky above).
/// Returns NaNs if `M` is not positive definite.
#[inline]
pub fn solve_spd<const N: usize>(m: &Matrix<N>, b: &Vector<N>) -> Vector<N> {
    if N == 1 {
        return b / m[(0, 0)];
    }
    if N == 2 {
        let (a, bb, d) = (m[(0, 0)], m[(0, 1)], m[(1, 1)]);
        let det = a * d - bb * bb;
        if !(det > 0.0 && a > 0.0) {
            return Vector::from_element(Real::NAN);
        }
        let inv = 1.0 / det;
        let mut x = Vector::zeros();
        x[0] = (d * b[0] - bb * b[1]) * inv;
        x[1] = (a * b[1] - bb * b[0]) * inv;
        return x;
    }
    match m.cholesky() {
        Some(ch) => ch.solve(b),
        None => Vector::from_element(Real::NAN),
    }
}
