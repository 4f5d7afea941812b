//! # The discrete robot model of seed 002 (eqs. 9–14)
//!
//! Eq. (10), with `ξᵏ = pᵏ + T vᵏ`, `M_ξ = M(ξᵏ)`:
//! ```text
//! pᵏ⁺¹ = pᵏ + T vᵏ
//! vᵏ⁺¹ = [(1+T) I − T M_ξ⁻¹ M(pᵏ) − T M_ξ⁻¹ C(pᵏ, vᵏ)] vᵏ − T M_ξ⁻¹ G(pᵏ) + T M_ξ⁻¹ (τᵏ + τ_dᵏ)
//! ```
//! (the paper writes `T M⁻¹ C` without an argument; `M(ξᵏ)` is the only reading consistent with
//! eq. 9). Eq. (13) is the two-step predictor `pᵏ⁺² = (LᵏLᵏ⁻¹ − Rᵏ) pᵏ − Lᵏ Rᵏ⁻¹ pᵏ⁻¹ − Lᵏ M_τᵏ⁻¹ Gᵏ⁻¹
//! − M_τᵏ Gᵏ + Lᵏ M_τᵏ⁻¹ τᵏ⁻¹ + M_τᵏ τᵏ + Lᵏ M_τᵏ⁻¹ τ_dᵏ⁻¹ + M_τᵏ τ_dᵏ`, with
//! `Lᵏ = (2+T) I − T M_ξ⁻¹ M(pᵏ) − T M_ξ⁻¹ C`, `Rᵏ = Lᵏ − I`, `M_τᵏ = T² M⁻¹(ξᵏ)`.
//! Eq. (10) is dimensionally odd (the `(1+T)` term adds `T vᵏ` with unit rad/s·s to a velocity);
//! it is reproduced as printed, as an option, not as the default plant.
use crate::Real;

use super::{Manipulator, solve_spd};
use crate::{Matrix, Vector};

/// `M⁻¹` by solving against the identity (closed form for 2 joints, Cholesky above).
#[inline]
pub fn inverse_spd<const N: usize>(m: &Matrix<N>) -> Matrix<N> {
    let mut inv = Matrix::<N>::zeros();
    for j in 0..N {
        let mut e = Vector::<N>::zeros();
        e[j] = 1.0;
        inv.set_column(j, &solve_spd(m, &e));
    }
    inv
}

/// `M_τᵏ = T² M⁻¹(pᵏ + T vᵏ)` (seed 002, Section 3).
#[inline]
pub fn m_tau<const N: usize, M: Manipulator<N>>(model: &M, p: &Vector<N>, v: &Vector<N>, period: Real) -> Matrix<N> {
    inverse_spd(&model.mass_matrix(&(p + v * period))) * (period * period)
}

/// `(Lᵏ, Rᵏ, M_τᵏ, Gᵏ)` at one sample.
pub fn l_r_terms<const N: usize, M: Manipulator<N>>(
    model: &M,
    p: &Vector<N>,
    v: &Vector<N>,
    period: Real,
) -> (Matrix<N>, Matrix<N>, Matrix<N>, Vector<N>) {
    let t = model.terms(p, v);
    let mxi_inv = inverse_spd(&model.mass_matrix(&(p + v * period)));
    let r = Matrix::<N>::identity() * (1.0 + period) - mxi_inv * (t.mass + t.coriolis) * period;
    let l = r + Matrix::<N>::identity();
    (l, r, mxi_inv * (period * period), t.gravity)
}

/// One step of eq. (10): `(pᵏ⁺¹, vᵏ⁺¹)` from `(pᵏ, vᵏ)`, torque `τᵏ` and disturbance `τ_dᵏ`.
pub fn step<const N: usize, M: Manipulator<N>>(
    model: &M,
    p: &Vector<N>,
    v: &Vector<N>,
    tau: &Vector<N>,
    tau_d: &Vector<N>,
    period: Real,
) -> (Vector<N>, Vector<N>) {
    let (_, r, m_tau, g) = l_r_terms(model, p, v, period);
    let p1 = p + v * period;
    let v1 = r * v + (m_tau / period) * (tau + tau_d - g);
    (p1, v1)
}

/// Eq. (13): `pᵏ⁺²` from the current and previous samples and torques.
pub fn predict_two_steps<const N: usize, M: Manipulator<N>>(
    model: &M,
    (p, v): (&Vector<N>, &Vector<N>),
    (p_prev, v_prev): (&Vector<N>, &Vector<N>),
    (tau, tau_prev): (&Vector<N>, &Vector<N>),
    (tau_d, tau_d_prev): (&Vector<N>, &Vector<N>),
    period: Real,
) -> Vector<N> {
    let (l, r, mt, g) = l_r_terms(model, p, v, period);
    let (l1, r1, mt1, g1) = l_r_terms(model, p_prev, v_prev, period);
    (l * l1 - r) * p - l * r1 * p_prev - l * mt1 * g1 - mt * g
        + l * mt1 * tau_prev
        + mt * tau
        + l * mt1 * tau_d_prev
        + mt * tau_d
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::TwoLinkInertial;

    /// Eq. (13) equals stepping eq. (10) twice from sample k−1 (with gravity on, so every term counts).
    #[test]
    fn predictor_equals_two_steps_of_eq10() {
        let arm = TwoLinkInertial { g: 9.81, ..TwoLinkInertial::seed002() };
        let t = 0.01;
        let (p0, v0) = (Vector::<2>::new(0.3, 1.2), Vector::<2>::new(0.5, -0.8));
        let (tau0, tau1) = (Vector::<2>::new(0.4, -0.1), Vector::<2>::new(-0.2, 0.3));
        let (d0, d1) = (Vector::<2>::new(0.05, 0.02), Vector::<2>::new(-0.03, 0.04));
        let (p1, v1) = step(&arm, &p0, &v0, &tau0, &d0, t);
        let (p2, v2) = step(&arm, &p1, &v1, &tau1, &d1, t);
        let (p3, _) = step(&arm, &p2, &v2, &Vector::zeros(), &Vector::zeros(), t);
        let pred = predict_two_steps(&arm, (&p1, &v1), (&p0, &v0), (&tau1, &tau0), (&d1, &d0), t);
        // p^{k+2} with k = 1 is p3? No: the predictor at k = 1 gives p^{3} = p^{k+2}, using τ¹, τ⁰.
        // Stepping: p2 depends on τ⁰ (through v1), p3 on τ¹ (through v2).
        assert!((pred - p3).abs().max() < 1e-12 * p3.abs().max(), "{pred} vs {p3}");
    }

    #[test]
    fn inverse_is_inverse() {
        let m = Matrix::<3>::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        assert!((inverse_spd(&m) * m - Matrix::<3>::identity()).abs().max() < 1e-14);
    }
}
