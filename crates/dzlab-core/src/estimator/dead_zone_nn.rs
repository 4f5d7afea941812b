//! # RBF dead-zone estimator and compensator (seed 000, Section 3.1)
//!
//! Per joint, two Gaussian layers (Fig. 4): the compensator O₁ produces `û_NN = Ŵ_Cᵀ ζ_C(u)`
//! (eq. 9) and the command `u_C = u + û_NN` (eq. 26); the estimator O₂ models the dead zone,
//! `D̂(u_C) = Ŵ_Dᵀ ζ_D(u_C)` (eq. 9). Both are tuned online by eq. (25):
//!
//! ```text
//! dŴ_D/dt = −S ζ_D'(u_C) (Ŵ_Cᵀ ζ_C(u)) s − K1 S ‖s‖ Ŵ_D
//! dŴ_C/dt =  T ζ_C(u) s (Ŵ_Dᵀ ζ_D'(u_C)) − K1 T ‖s‖ Ŵ_C − K2 T ‖s‖ ‖Ŵ_C‖ Ŵ_C
//! ```
//!
//! with `s` the joint's sliding variable (eq. 28), `S`, `T` the learning gains (eq. 52) and `K1`,
//! `K2` the leakage gains the paper does not give. The law is integrated with explicit Euler at
//! the control sample period (the weights are held between samples, like the command).
//!
//! Open choices, named: what `‖s‖` is ([`SNorm`]: the joint's `|s_k|` as in the proof, eq. 37, or
//! the Euclidean norm of the whole `s` as printed in eq. 25), and `‖Ŵ_C‖` is this joint's weight
//! vector norm (the per-joint sum of the proof).

use super::rbf::{MAX_NODES, RbfLayer};
use crate::ParamError;
use crate::error::{finite, non_negative, positive};
use crate::math::sqrt;

/// What `‖s‖` means in eq. (25).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SNorm {
    /// `|s_k|` of this joint (the proof's per-joint form, eq. 37).
    #[default]
    Joint,
    /// `‖s‖₂` over all joints (eq. 25 as printed).
    Vector,
}

/// Configuration of one joint's estimator/compensator pair (immutable while running).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZoneNn {
    /// Estimator layer ζ_D, on `u_C`.
    pub estimator: RbfLayer,
    /// Compensator layer ζ_C, on `u`.
    pub compensator: RbfLayer,
    /// Estimator learning gain `S` (> 0; eq. 52: 400).
    pub s_gain: f64,
    /// Compensator learning gain `T` (> 0; eq. 52: 500).
    pub t_gain: f64,
    /// Leakage gain `K1` (≥ 0; not given by the paper).
    pub k1: f64,
    /// Cubic leakage gain `K2` (≥ 0; not given by the paper).
    pub k2: f64,
    /// Initial estimator weights, all equal (eq. 52: 20).
    pub w_d0: f64,
    /// Initial compensator weights, all equal (eq. 52: 20).
    pub w_c0: f64,
}

/// Adapted weights of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZoneNnState {
    /// Estimator weights `Ŵ_D`.
    pub w_d: [f64; MAX_NODES],
    /// Compensator weights `Ŵ_C`.
    pub w_c: [f64; MAX_NODES],
}

/// Outputs of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NnOutput {
    /// Compensation `û_NN(u)`.
    pub u_nn: f64,
    /// Command to the actuator `u_C = u + û_NN`.
    pub u_c: f64,
    /// Estimated dead-zone output `D̂(u_C)`.
    pub d_hat: f64,
}

impl DeadZoneNn {
    /// Checks the gains.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("s_gain", self.s_gain, "> 0")?;
        positive("t_gain", self.t_gain, "> 0")?;
        non_negative("k1", self.k1, ">= 0")?;
        non_negative("k2", self.k2, ">= 0")?;
        finite("w_d0", self.w_d0)?;
        finite("w_c0", self.w_c0)
    }

    /// Weights at t = 0.
    pub fn initial_state(&self) -> DeadZoneNnState {
        DeadZoneNnState { w_d: [self.w_d0; MAX_NODES], w_c: [self.w_c0; MAX_NODES] }
    }

    /// One control sample: computes `û_NN`, `u_C` and `D̂(u_C)` from the current weights, then
    /// advances the weights by eq. (25) over `dt` seconds. `s` is this joint's sliding variable,
    /// `s_norm` the value of `‖s‖` chosen by [`SNorm`].
    #[inline]
    pub fn step(&self, st: &mut DeadZoneNnState, u: f64, s: f64, s_norm: f64, dt: f64) -> NnOutput {
        let nc = self.compensator.len();
        let nd = self.estimator.len();
        let mut zc = [0.0; MAX_NODES];
        let mut zd = [0.0; MAX_NODES];
        let mut dzd = [0.0; MAX_NODES];
        self.compensator.eval(u, &mut zc);
        let u_nn = dot(&st.w_c[..nc], &zc[..nc]);
        let u_c = u + u_nn;
        self.estimator.eval_with_derivative(u_c, &mut zd, &mut dzd);
        let d_hat = dot(&st.w_d[..nd], &zd[..nd]);
        // D̂'(u_C) = Ŵ_Dᵀ ζ_D'(u_C)
        let d_hat_slope = dot(&st.w_d[..nd], &dzd[..nd]);
        let wc_norm = sqrt(dot(&st.w_c[..nc], &st.w_c[..nc]));

        // Eq. (25), explicit Euler over one sample.
        let (sg, tg) = (self.s_gain, self.t_gain);
        for i in 0..nd {
            let dw = -sg * dzd[i] * u_nn * s - self.k1 * sg * s_norm * st.w_d[i];
            st.w_d[i] += dt * dw;
        }
        for i in 0..nc {
            let dw = tg * zc[i] * s * d_hat_slope
                - self.k1 * tg * s_norm * st.w_c[i]
                - self.k2 * tg * s_norm * wc_norm * st.w_c[i];
            st.w_c[i] += dt * dw;
        }
        NnOutput { u_nn, u_c, d_hat }
    }

    /// `D̂(v)` with the given weights (for plotting the learned dead zone).
    pub fn estimate(&self, st: &DeadZoneNnState, v: f64) -> f64 {
        self.estimator.output(&st.w_d, v)
    }
}

#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::estimator::WidthConvention;

    /// Seed 000's networks (eq. 52) with small leakage, shared by the RASMC tests.
    pub(crate) fn nn() -> DeadZoneNn {
        let c = [-50.0, -20.0, -10.0, 0.0, 10.0, 20.0, 40.0];
        let l = RbfLayer::new(&c, &[100.0], WidthConvention::TwoBSquared).unwrap();
        DeadZoneNn {
            estimator: l,
            compensator: l,
            s_gain: 400.0,
            t_gain: 500.0,
            k1: 0.01,
            k2: 0.001,
            w_d0: 20.0,
            w_c0: 20.0,
        }
    }

    /// One step against eq. (9), (26) and (25) written out by hand.
    #[test]
    fn step_matches_hand_computed_law() {
        let n = nn();
        let mut st = n.initial_state();
        let (u, s, dt) = (5.0, 0.3, 1e-3);
        let c = [-50.0, -20.0, -10.0, 0.0, 10.0, 20.0, 40.0];
        let g = |x: f64, ci: f64| (-(x - ci) * (x - ci) / 20000.0).exp();
        let gd = |x: f64, ci: f64| -2.0 * (x - ci) / 20000.0 * g(x, ci);
        let u_nn: f64 = c.iter().map(|&ci| 20.0 * g(u, ci)).sum();
        let u_c = u + u_nn;
        let d_hat: f64 = c.iter().map(|&ci| 20.0 * g(u_c, ci)).sum();
        let slope: f64 = c.iter().map(|&ci| 20.0 * gd(u_c, ci)).sum();
        let wc_norm = (7.0f64 * 400.0).sqrt();
        let out = n.step(&mut st, u, s, s.abs(), dt);
        assert!((out.u_nn - u_nn).abs() < 1e-10);
        assert!((out.u_c - u_c).abs() < 1e-10);
        assert!((out.d_hat - d_hat).abs() < 1e-10);
        for (i, &ci) in c.iter().enumerate() {
            let wd = 20.0 + dt * (-400.0 * gd(u_c, ci) * u_nn * s - 0.01 * 400.0 * s.abs() * 20.0);
            let wc = 20.0
                + dt * (500.0 * g(u, ci) * s * slope
                    - 0.01 * 500.0 * s.abs() * 20.0
                    - 0.001 * 500.0 * s.abs() * wc_norm * 20.0);
            assert!((st.w_d[i] - wd).abs() < 1e-10, "w_d[{i}]");
            assert!((st.w_c[i] - wc).abs() < 1e-10, "w_c[{i}]");
        }
    }

    #[test]
    fn no_sliding_no_learning() {
        let n = nn();
        let mut st = n.initial_state();
        n.step(&mut st, 3.0, 0.0, 0.0, 1e-3);
        assert_eq!(st, n.initial_state());
    }
}
