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
pub use two_link::{G1Form, TwoLinkArm, TwoLinkCoefficients, TwoLinkTerms};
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

impl<const N: usize> DynamicsTerms<N> {
    /// Forward dynamics from the terms: `q̈ = M⁻¹ (τ − C q̇ − G)` (seed 000 eq. 1 solved for `q̈`;
    /// `τ` is what drives the rigid body, the plant's friction already taken off). The one
    /// writing of it for every model that forms its `M`, `C`, `G` as matrices (the default
    /// [`Manipulator::forward_dynamics`], the teleoperation rig's rotor-augmented arms); the 2-link
    /// arm's closed form is [`TwoLinkCoefficients::forward_dynamics`], a chain's is its ABA.
    #[inline(always)]
    pub fn forward(&self, dq: &Vector<N>, tau: &Vector<N>) -> Vector<N> {
        solve_spd(&self.mass, &(tau - self.coriolis * dq - self.gravity))
    }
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
            self.terms_trig(trig, dq).forward(dq, tau)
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
        self.terms(q, dq).forward(dq, tau)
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
        let x2 = solve_spd2(m[(0, 0)], m[(0, 1)], m[(1, 1)], [b[0], b[1]]);
        let mut x = Vector::zeros();
        (x[0], x[1]) = (x2[0], x2[1]);
        return x;
    }
    match m.cholesky() {
        Some(ch) => ch.solve(b),
        None => Vector::from_element(Real::NAN),
    }
}

/// The closed 2 × 2 form of [`solve_spd`]: `M x = b` for `M = [[m11, m12], [m12, m22]]`, both
/// entries NaN unless `det M > 0` and `m11 > 0` (Sylvester's criterion; so that the simulator's
/// non-finite check stops a run whose `M` lost definiteness). Written as a select, without an
/// early return, so that the four-lane batch ([`TwoLinkCoefficients::forward_dynamics`] once per
/// lane) vectorises; the bits are those of either form.
#[inline(always)]
pub fn solve_spd2(m11: Real, m12: Real, m22: Real, b: [Real; 2]) -> [Real; 2] {
    let det = m11 * m22 - m12 * m12;
    let spd = (det > 0.0) & (m11 > 0.0);
    let inv = 1.0 / det;
    let x0 = (m22 * b[0] - m12 * b[1]) * inv;
    let x1 = (m11 * b[1] - m12 * b[0]) * inv;
    [if spd { x0 } else { Real::NAN }, if spd { x1 } else { Real::NAN }]
}
