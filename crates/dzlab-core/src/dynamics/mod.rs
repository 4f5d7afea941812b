//! # Manipulator dynamics
//!
//! Rigid-body model of seed 000, eq. (1) (friction and disturbance excluded, they live in
//! [`crate::actuator::friction`] and in the simulator):
//!
//! `M(q) q̈ + C(q, q̇) q̇ + G(q) = τ`
//!
//! `M` symmetric positive definite (Property 1), `Ṁ − 2C` skew-symmetric (Property 2).

pub mod chain;
pub mod discrete;
mod two_link;
mod two_link_inertial;

pub use chain::{ChainData, ChainModel};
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

/// An `N`-joint rigid manipulator. Angles in rad, torques in N·m.
///
/// One required method, [`Manipulator::terms`]; the rest have defaults built on it.
pub trait Manipulator<const N: usize> {
    /// `M(q)`, `C(q, q̇)` and `G(q)` at one state.
    fn terms(&self, q: &Vector<N>, dq: &Vector<N>) -> DynamicsTerms<N>;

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
            return Vector::from_element(f64::NAN);
        }
        let inv = 1.0 / det;
        let mut x = Vector::zeros();
        x[0] = (d * b[0] - bb * b[1]) * inv;
        x[1] = (a * b[1] - bb * b[0]) * inv;
        return x;
    }
    match m.cholesky() {
        Some(ch) => ch.solve(b),
        None => Vector::from_element(f64::NAN),
    }
}
