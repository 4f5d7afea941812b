//! # Stability of the sampled PD loop (seed 002, Section 5)
//!
//! The discrete PD `τᵏ = −k_p eᵏ − k_d (eᵏ − eᵏ⁻¹)` drives an inertia `λ` (one mode of `M(q)`)
//! through a zero-order hold of period `T`. The ZOH double integrator is
//! `G(z) = (T²/2λ) (z + 1)/(z − 1)²` and the controller `C(z) = ((k_p + k_d) z − k_d)/z`, so the
//! closed loop has the characteristic polynomial (with `α = k_d T²/λ`, `β = k_p T²/λ`)
//!
//! `z³ + (α/2 + β/2 − 2) z² + (1 + β/2) z − α/2`.
//!
//! Jury's conditions for a cubic `z³ + a₂z² + a₁z + a₀`: `P(1) = β > 0`; `−P(−1) = 4 > 0` (always);
//! `|a₀| < 1 ⇔ α < 2`; and `1 − a₀² > |a₁ − a₀a₂|`, which (since `α < 2`, `β > 0` make the right
//! side `(1 − α/2)² + β(2 + α)/4 > 0`) reduces to
//!
//! **`2α(2 − α) > β(2 + α)`**, i.e. `T²/λ < (4k_d − 2k_p) / (k_d (2k_d + k_p))`.
//!
//! This implies `α < 2` (the rough rule `k_d T²/λ < 2`, exact as `k_p → 0`) and needs `k_d > k_p/2`.
//! For `M(q)` with scalar gains the modes decouple along the eigenvectors of `M`, and the fastest
//! mode is the smallest eigenvalue `λ_min` of `M(q)` over the states visited, so the loop is stable
//! near the reference when the condition holds with `λ = λ_min`.
//!
//! **Seed 002's eq. (10) map** (forward Euler, `qᵏ⁺¹ = qᵏ + T q̇ᵏ`, `q̇ᵏ⁺¹ = q̇ᵏ + T M⁻¹ τᵏ`) is a
//! different loop: eliminating `q̇`, `pᵏ⁺² − 2pᵏ⁺¹ + pᵏ = (T²/λ) τᵏ`, so with the same PD
//!
//! `z³ − 2z² + (1 + α + β) z − α`,
//!
//! and Jury's conditions (`P(1) = β > 0`, `−P(−1) = 4 + 2α + β > 0`, `|a₀| < 1 ⇔ α < 1`,
//! `1 − α² > |1 − α + β|`) reduce to **`α(1 − α) > β`**, i.e. `T²/λ < (k_d − k_p)/k_d²`: about
//! half the ZOH loop's period range ([`pd_euler_stable`], [`euler_safe_period`]).
use crate::Real;

/// The figure `k_d T² / λ` (the rough rule says unstable at ≥ 2).
pub fn figure(kd: Real, period: Real, lambda: Real) -> Real {
    kd * period * period / lambda
}

/// Exact Schur stability of the ZOH PD loop on inertia `lambda` (all three poles inside |z| < 1).
pub fn pd_zoh_stable(kp: Real, kd: Real, period: Real, lambda: Real) -> bool {
    let s = period * period / lambda;
    let (alpha, beta) = (kd * s, kp * s);
    beta > 0.0 && alpha < 2.0 && 2.0 * alpha * (2.0 - alpha) > beta * (2.0 + alpha)
}

/// The largest stable sample period `T_max = sqrt(λ (4k_d − 2k_p) / (k_d (2k_d + k_p)))` \[s\]
/// (`0` when `k_d ≤ k_p/2`, where no period is stable; `∞` when `k_d = 0` and `k_p = 0`).
pub fn safe_period(kp: Real, kd: Real, lambda: Real) -> Real {
    if kd <= 0.5 * kp {
        return if kd == 0.0 && kp == 0.0 { Real::INFINITY } else { 0.0 };
    }
    let s = (4.0 * kd - 2.0 * kp) / (kd * (2.0 * kd + kp));
    crate::math::sqrt(lambda * s)
}

/// Exact Schur stability of the PD loop on inertia `lambda` through seed 002's eq. (10) map
/// (forward Euler): `α(1 − α) > β`.
pub fn pd_euler_stable(kp: Real, kd: Real, period: Real, lambda: Real) -> bool {
    let s = period * period / lambda;
    let (alpha, beta) = (kd * s, kp * s);
    beta > 0.0 && alpha * (1.0 - alpha) > beta
}

/// The largest stable period through the eq. (10) map, `T_max = sqrt(λ (k_d − k_p) / k_d²)` \[s\]
/// (`0` when `k_d ≤ k_p`).
pub fn euler_safe_period(kp: Real, kd: Real, lambda: Real) -> Real {
    if kd <= kp {
        return if kd == 0.0 && kp == 0.0 { Real::INFINITY } else { 0.0 };
    }
    crate::math::sqrt(lambda * (kd - kp) / (kd * kd))
}

/// Coefficients `[a₀, a₁, a₂]` of the monic characteristic cubic.
pub fn characteristic(kp: Real, kd: Real, period: Real, lambda: Real) -> [Real; 3] {
    let s = period * period / lambda;
    let (alpha, beta) = (kd * s, kp * s);
    [-alpha / 2.0, 1.0 + beta / 2.0, alpha / 2.0 + beta / 2.0 - 2.0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    /// Spectral radius of the loop, from the ZOH state-space recursion itself (not the polynomial):
    /// state (p, v, e_prev), regulation to 0.
    fn spectral_radius(kp: Real, kd: Real, t: Real, lambda: Real) -> Real {
        // τ = −kp p − kd (p − p_prev); p⁺ = p + T v + T²/(2λ) τ; v⁺ = v + T/λ τ; p_prev⁺ = p.
        let (a, b) = (t * t / (2.0 * lambda), t / lambda);
        let tp = -(kp + kd);
        let tq = kd;
        let m = Matrix3::new(1.0 + a * tp, t, a * tq, b * tp, 1.0, b * tq, 1.0, 0.0, 0.0);
        m.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, Real::max)
    }

    #[test]
    fn jury_condition_matches_eigenvalues() {
        let mut checked = 0;
        for &lambda in &[0.0025, 0.01, 0.1] {
            for &kp in &[0.5, 5.0, 50.0] {
                for &kd in &[1.0, 120.0, 1200.0] {
                    for &t in &[0.0005, 0.001, 0.003, 0.006, 0.01, 0.02] {
                        let rho = spectral_radius(kp, kd, t, lambda);
                        if (rho - 1.0).abs() < 1e-6 {
                            continue;
                        }
                        assert_eq!(
                            pd_zoh_stable(kp, kd, t, lambda),
                            rho < 1.0,
                            "kp {kp} kd {kd} T {t} λ {lambda}: ρ {rho}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 100);
    }

    /// Spectral radius through the eq. (10) map: p⁺ = p + T v, v⁺ = v + (T/λ) τ.
    fn euler_spectral_radius(kp: Real, kd: Real, t: Real, lambda: Real) -> Real {
        let b = t / lambda;
        let (tp, tq) = (-(kp + kd), kd);
        let m = Matrix3::new(1.0, t, 0.0, b * tp, 1.0, b * tq, 1.0, 0.0, 0.0);
        m.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, Real::max)
    }

    #[test]
    fn euler_condition_matches_eigenvalues() {
        let mut checked = 0;
        for &lambda in &[0.0015, 0.0025, 0.01, 0.1] {
            for &kp in &[0.5, 5.0, 50.0] {
                for &kd in &[1.0, 120.0, 180.0, 1200.0] {
                    for &t in &[0.0005, 0.001, 0.003, 0.005, 0.006, 0.01, 0.02] {
                        let rho = euler_spectral_radius(kp, kd, t, lambda);
                        if (rho - 1.0).abs() < 1e-6 {
                            continue;
                        }
                        assert_eq!(
                            pd_euler_stable(kp, kd, t, lambda),
                            rho < 1.0,
                            "kp {kp} kd {kd} T {t} λ {lambda}: ρ {rho}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 200);
        let (kp, kd, l) = (0.5, 120.0, 0.0025);
        let ts = euler_safe_period(kp, kd, l);
        assert!(pd_euler_stable(kp, kd, ts * 0.999, l) && !pd_euler_stable(kp, kd, ts * 1.001, l));
        assert!(ts < safe_period(kp, kd, l));
    }

    #[test]
    fn characteristic_polynomial_has_the_loop_poles() {
        let (kp, kd, t, l) = (0.5, 120.0, 0.01, 0.0025);
        let [a0, a1, a2] = characteristic(kp, kd, t, l);
        let comp = Matrix3::new(-a2, -a1, -a0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let r1 = comp.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, Real::max);
        assert!((r1 - spectral_radius(kp, kd, t, l)).abs() < 1e-9);
    }

    #[test]
    fn safe_period_is_the_boundary() {
        let (kp, kd, l) = (0.5, 120.0, 0.0025);
        let ts = safe_period(kp, kd, l);
        assert!(pd_zoh_stable(kp, kd, ts * 0.999, l));
        assert!(!pd_zoh_stable(kp, kd, ts * 1.001, l));
        assert!((spectral_radius(kp, kd, ts, l) - 1.0).abs() < 1e-6);
        // The paper's gains at T = 10 ms on the stretched arm: figure ≈ 4.8, unstable.
        assert!(figure(kd, 0.01, l) > 2.0 && !pd_zoh_stable(kp, kd, 0.01, l));
        // T = 1 ms with k_d T kept (k_d = 1200): stable.
        assert!(pd_zoh_stable(kp, 1200.0, 0.001, l));
    }
}
