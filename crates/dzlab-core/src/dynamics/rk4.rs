//! # The one integrator: classical fixed-step Runge–Kutta 4
//!
//! Every continuous plant of dzlab (the arms of study A, B and C, URDF/DH chains; the simulator's
//! engine and the core's own tests) advances its joint state `(q, q̇)` by [`rk4`]. The input is
//! held over the step (zero-order hold); the caller's `accel(stage, x)` returns `q̈` at the stage's
//! state, with the stage's time `t + STAGE_TIME[stage] h` for time-dependent disturbances.
use crate::Real;

use crate::Vector;

/// Joint state `(q, q̇)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<const N: usize> {
    /// Angles \[rad\].
    pub q: Vector<N>,
    /// Velocities \[rad/s\].
    pub dq: Vector<N>,
}

/// Stage times of RK4 as fractions of the step: `t + STAGE_TIME[i] h`.
pub const STAGE_TIME: [Real; 4] = [0.0, 0.5, 0.5, 1.0];

/// The right-hand side of an RK4 step: `q̈` at each of the four stages. A closure
/// `FnMut(stage, &State) -> q̈` is one; a hot plant may implement it with the stage as a constant
/// (`S = 0 … 3`), so each stage is its own inlined code.
pub trait Stages<const N: usize> {
    /// `q̈` at stage `S` (`0 … 3`, time `t + STAGE_TIME[S] h`) and the stage's state `x`.
    fn accel<const S: usize>(&mut self, x: &State<N>) -> Vector<N>;
}

impl<const N: usize, F: FnMut(usize, &State<N>) -> Vector<N>> Stages<N> for F {
    #[inline(always)]
    fn accel<const S: usize>(&mut self, x: &State<N>) -> Vector<N> {
        self(S, x)
    }
}

/// One RK4 step of length `h` \[s\] from `x`:
/// `k₁ = f(x)`, `k₂ = f(x + h/2 k₁)`, `k₃ = f(x + h/2 k₂)`, `k₄ = f(x + h k₃)`,
/// `x⁺ = x + h/6 (k₁ + 2 k₂ + 2 k₃ + k₄)`, with `f(q, q̇) = (q̇, accel(stage, ·))`.
#[inline(always)]
pub fn rk4<const N: usize>(x: &State<N>, h: Real, mut accel: impl Stages<N>) -> State<N> {
    let (k1q, k1v) = (x.dq, accel.accel::<0>(x));
    let x2 = State { q: x.q + k1q * (0.5 * h), dq: x.dq + k1v * (0.5 * h) };
    let (k2q, k2v) = (x2.dq, accel.accel::<1>(&x2));
    let x3 = State { q: x.q + k2q * (0.5 * h), dq: x.dq + k2v * (0.5 * h) };
    let (k3q, k3v) = (x3.dq, accel.accel::<2>(&x3));
    let x4 = State { q: x.q + k3q * h, dq: x.dq + k3v * h };
    let (k4q, k4v) = (x4.dq, accel.accel::<3>(&x4));
    let w = h / 6.0;
    State { q: x.q + (k1q + (k2q + k3q) * 2.0 + k4q) * w, dq: x.dq + (k1v + (k2v + k3v) * 2.0 + k4v) * w }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `q̈ = −q` from (1, 0): after one period 2π the state returns to (1, 0) with RK4's
    /// fourth-order error (halving h divides it by ≈ 16).
    #[test]
    fn harmonic_oscillator_is_fourth_order() {
        let err = |n: usize| {
            let h = crate::math::consts::TAU / n as Real;
            let mut x = State { q: Vector::<1>::new(1.0), dq: Vector::<1>::new(0.0) };
            for _ in 0..n {
                x = rk4(&x, h, |_: usize, s: &State<1>| -s.q);
            }
            libm::sqrt((x.q[0] - 1.0) * (x.q[0] - 1.0) + x.dq[0] * x.dq[0])
        };
        let (e1, e2) = (err(100), err(200));
        assert!(e1 < 1e-5, "{e1}");
        assert!((12.0..20.0).contains(&(e1 / e2)), "ratio {}", e1 / e2);
    }
}
