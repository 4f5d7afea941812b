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

/// The joint-vector arithmetic of the one RK4, in place: a fixed-size `Vector<N>` (on the
/// stack) or a heap slice `[Real]` of any length. Both do, element by element, the same
/// floating-point operations in the same order, so a state gives the same bits either way.
pub trait JointArith {
    /// `out = x + k a`.
    fn axpy(out: &mut Self, x: &Self, k: &Self, a: Real);
    /// `out = x + (k₁ + (k₂ + k₃) 2 + k₄) w`.
    fn stage_sum(out: &mut Self, x: &Self, k: [&Self; 4], w: Real);
}

impl<const N: usize> JointArith for Vector<N> {
    #[inline(always)]
    fn axpy(out: &mut Self, x: &Self, k: &Self, a: Real) {
        *out = x + k * a;
    }
    #[inline(always)]
    fn stage_sum(out: &mut Self, x: &Self, k: [&Self; 4], w: Real) {
        *out = x + (k[0] + (k[1] + k[2]) * 2.0 + k[3]) * w;
    }
}

impl JointArith for [Real] {
    #[inline(always)]
    fn axpy(out: &mut Self, x: &Self, k: &Self, a: Real) {
        for ((o, x), k) in out.iter_mut().zip(x).zip(k) {
            *o = x + k * a;
        }
    }
    #[inline(always)]
    fn stage_sum(out: &mut Self, x: &Self, k: [&Self; 4], w: Real) {
        for i in 0..out.len() {
            out[i] = x[i] + (k[0][i] + (k[1][i] + k[2][i]) * 2.0 + k[3][i]) * w;
        }
    }
}

/// The right-hand side of [`rk4_in`]: writes `q̈` at stage `S` (`0 … 3`, time
/// `t + STAGE_TIME[S] h`) and the stage's state `(q, q̇)` into `out`.
pub trait StagesIn<V: ?Sized> {
    /// `q̈` at stage `S` into `out`.
    fn accel_into<const S: usize>(&mut self, q: &V, dq: &V, out: &mut V);
}

/// The intermediate vectors of one [`rk4_in`] step: the stage angles (reused), the stage
/// velocities of stages 2–4 and the four stage accelerations. For a heap state, allocate it once
/// (e.g. `Rk4Work::new(|| vec![0.0; n])`); the step then allocates nothing.
#[derive(Debug, Clone)]
pub struct Rk4Work<V> {
    /// Stage angles.
    pub q: V,
    /// Stage velocities `q̇₂, q̇₃, q̇₄`.
    pub dq: [V; 3],
    /// Stage accelerations `k₁ … k₄`.
    pub ddq: [V; 4],
}

impl<V> Rk4Work<V> {
    /// A workspace of vectors made by `zero`.
    pub fn new(mut zero: impl FnMut() -> V) -> Self {
        Self { q: zero(), dq: [zero(), zero(), zero()], ddq: [zero(), zero(), zero(), zero()] }
    }
}

/// One RK4 step of length `h` \[s\] from `(q, q̇)` into `(q⁺, q̇⁺)`, on any [`JointArith`] storage:
/// `k₁ = f(x)`, `k₂ = f(x + h/2 k₁)`, `k₃ = f(x + h/2 k₂)`, `k₄ = f(x + h k₃)`,
/// `x⁺ = x + h/6 (k₁ + 2 k₂ + 2 k₃ + k₄)`, with `f(q, q̇) = (q̇, accel(stage, ·))`. The one
/// integrator of dzlab: [`rk4`] is this step on a fixed-size [`State`].
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn rk4_in<V: JointArith + ?Sized, A: StagesIn<V>>(
    q: &V,
    dq: &V,
    h: Real,
    accel: &mut A,
    w: &mut Rk4Work<impl core::borrow::BorrowMut<V>>,
    q_out: &mut V,
    dq_out: &mut V,
) {
    let [d2, d3, d4] = &mut w.dq;
    let [a1, a2, a3, a4] = &mut w.ddq;
    let (qs, d2, d3, d4) = (w.q.borrow_mut(), d2.borrow_mut(), d3.borrow_mut(), d4.borrow_mut());
    let (a1, a2, a3, a4) = (a1.borrow_mut(), a2.borrow_mut(), a3.borrow_mut(), a4.borrow_mut());
    accel.accel_into::<0>(q, dq, a1);
    V::axpy(qs, q, dq, 0.5 * h);
    V::axpy(d2, dq, a1, 0.5 * h);
    accel.accel_into::<1>(qs, d2, a2);
    V::axpy(qs, q, d2, 0.5 * h);
    V::axpy(d3, dq, a2, 0.5 * h);
    accel.accel_into::<2>(qs, d3, a3);
    V::axpy(qs, q, d3, h);
    V::axpy(d4, dq, a3, h);
    accel.accel_into::<3>(qs, d4, a4);
    let w = h / 6.0;
    V::stage_sum(q_out, q, [dq, d2, d3, d4], w);
    V::stage_sum(dq_out, dq, [a1, a2, a3, a4], w);
}

/// [`Stages`] as the [`StagesIn`] of a fixed-size state.
struct FixedStages<S>(S);

impl<const N: usize, S: Stages<N>> StagesIn<Vector<N>> for FixedStages<S> {
    #[inline(always)]
    fn accel_into<const K: usize>(&mut self, q: &Vector<N>, dq: &Vector<N>, out: &mut Vector<N>) {
        *out = self.0.accel::<K>(&State { q: *q, dq: *dq });
    }
}

/// One RK4 step of length `h` \[s\] from `x` ([`rk4_in`] on the stack):
/// `k₁ = f(x)`, `k₂ = f(x + h/2 k₁)`, `k₃ = f(x + h/2 k₂)`, `k₄ = f(x + h k₃)`,
/// `x⁺ = x + h/6 (k₁ + 2 k₂ + 2 k₃ + k₄)`, with `f(q, q̇) = (q̇, accel(stage, ·))`.
#[inline(always)]
pub fn rk4<const N: usize>(x: &State<N>, h: Real, accel: impl Stages<N>) -> State<N> {
    let z = Vector::<N>::zeros();
    let mut w = Rk4Work { q: z, dq: [z; 3], ddq: [z; 4] };
    let mut out = State { q: z, dq: z };
    rk4_in(&x.q, &x.dq, h, &mut FixedStages(accel), &mut w, &mut out.q, &mut out.dq);
    out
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

    /// The heap form (slices, workspace allocated once) gives the fixed-size form's bits.
    #[cfg(feature = "alloc")]
    #[test]
    fn heap_step_equals_fixed_step_bit_for_bit() {
        use alloc::vec;
        struct Pendulums;
        impl StagesIn<[Real]> for Pendulums {
            fn accel_into<const S: usize>(&mut self, q: &[Real], dq: &[Real], out: &mut [Real]) {
                for i in 0..q.len() {
                    out[i] = -libm::sin(q[i]) * (1.0 + i as Real) - 0.1 * dq[i] + 0.3 * S as Real;
                }
            }
        }
        let f = |stage: usize, s: &State<3>| {
            Vector::<3>::from_fn(|i, _| -libm::sin(s.q[i]) * (1.0 + i as Real) - 0.1 * s.dq[i] + 0.3 * stage as Real)
        };
        let mut x = State { q: Vector::<3>::new(0.3, -1.2, 2.0), dq: Vector::<3>::new(0.0, 0.5, -0.7) };
        let (mut q, mut dq) = (x.q.as_slice().to_vec(), x.dq.as_slice().to_vec());
        let mut w = Rk4Work::new(|| vec![0.0; 3]);
        let (mut q1, mut dq1) = (vec![0.0; 3], vec![0.0; 3]);
        for _ in 0..1000 {
            x = rk4(&x, 1e-3, f);
            rk4_in(&q[..], &dq[..], 1e-3, &mut Pendulums, &mut w, &mut q1[..], &mut dq1[..]);
            (q, q1) = (q1, q);
            (dq, dq1) = (dq1, dq);
            for i in 0..3 {
                assert_eq!(x.q[i].to_bits(), q[i].to_bits());
                assert_eq!(x.dq[i].to_bits(), dq[i].to_bits());
            }
        }
    }
}
