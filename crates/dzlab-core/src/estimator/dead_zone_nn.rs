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
//! the Euclidean norm of the whole `s` as printed in eq. 25), and what `‖Ŵ_C‖` is ([`WcNorm`]: the
//! Frobenius norm of the whole weight matrix as printed in eq. 25 and kept inside the per-joint
//! sum of eq. 39, or this joint's own weight vector). A single [`DeadZoneNn`] only knows its own
//! weights; the controller that holds every joint's pair ([`crate::control::Rasmc`]) supplies the
//! matrix norm (see [`DeadZoneNnState::wc_norm`]).
use crate::Real;

use super::rbf::{LANES, MAX_BLOCKS, MAX_NODES, RbfLayer};
use crate::ParamError;
use crate::error::{finite, non_negative, positive};
use crate::math::{exp_low_latency_in_range, sqrt};

/// What `‖s‖` means in eq. (25).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SNorm {
    /// `|s_k|` of this joint (the proof's per-joint form, eq. 37).
    #[default]
    Joint,
    /// `‖s‖₂` over all joints (eq. 25 as printed).
    Vector,
}

/// What `‖Ŵ_C‖` means in eq. (25).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WcNorm {
    /// `‖Ŵ_C‖_F`, the Frobenius norm of the compensator weights of every joint (eq. 25 as
    /// printed, and inside the per-joint sum of eq. 39).
    Matrix,
    /// This joint's own weight vector norm `‖Ŵ_C,k‖`.
    Joint,
}

/// Configuration of one joint's estimator/compensator pair (immutable while running).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZoneNn {
    /// Estimator layer ζ_D, on `u_C`.
    pub estimator: RbfLayer,
    /// Compensator layer ζ_C, on `u`.
    pub compensator: RbfLayer,
    /// Estimator learning gain `S` (> 0; eq. 52: 400).
    pub s_gain: Real,
    /// Compensator learning gain `T` (> 0; eq. 52: 500).
    pub t_gain: Real,
    /// Leakage gain `K1` (≥ 0; not given by the paper).
    pub k1: Real,
    /// Cubic leakage gain `K2` (≥ 0; not given by the paper).
    pub k2: Real,
    /// Initial estimator weights, all equal (eq. 52: 20).
    pub w_d0: Real,
    /// Initial compensator weights, all equal (eq. 52: 20).
    pub w_c0: Real,
}

/// Adapted weights of one joint, and the compensator's side of the current sample (written by
/// [`DeadZoneNn::compensate`], read by [`DeadZoneNn::adapt`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZoneNnState {
    /// Estimator weights `Ŵ_D`.
    pub w_d: [Real; MAX_NODES],
    /// Compensator weights `Ŵ_C`.
    pub w_c: [Real; MAX_NODES],
    /// `ζ_C(u)` of the current sample (zero beyond the nodes).
    pub zc: [Real; MAX_NODES],
    /// `û_NN` of the current sample.
    pub u_nn: Real,
    /// `u_C` of the current sample.
    pub u_c: Real,
    /// `‖Ŵ_C‖` before the current sample's update, as eq. (25)'s cubic leakage reads it:
    /// [`DeadZoneNn::compensate`] writes this joint's own norm; a controller using
    /// [`WcNorm::Matrix`] overwrites it with the Frobenius norm of every joint's weights before
    /// [`DeadZoneNn::adapt`].
    pub wc_norm: Real,
}

/// Outputs of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NnOutput {
    /// Compensation `û_NN(u)`.
    pub u_nn: Real,
    /// Command to the actuator `u_C = u + û_NN`.
    pub u_c: Real,
    /// Estimated dead-zone output `D̂(u_C)`.
    pub d_hat: Real,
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

    /// Weights at t = 0 (the padding beyond each layer's nodes is 0 and stays 0).
    pub fn initial_state(&self) -> DeadZoneNnState {
        let fill = |w0: Real, n: usize| core::array::from_fn(|i| if i < n { w0 } else { 0.0 });
        DeadZoneNnState {
            w_d: fill(self.w_d0, self.estimator.len()),
            w_c: fill(self.w_c0, self.compensator.len()),
            zc: [0.0; MAX_NODES],
            u_nn: 0.0,
            u_c: 0.0,
            wc_norm: 0.0,
        }
    }

    /// One control sample: computes `û_NN`, `u_C` and `D̂(u_C)` from the current weights, then
    /// advances the weights by eq. (25) over `dt` seconds. `s` is this joint's sliding variable,
    /// `s_norm` the value of `‖s‖` chosen by [`SNorm`]. Exactly [`Self::compensate`] followed by
    /// [`Self::adapt`].
    #[inline]
    pub fn step(&self, st: &mut DeadZoneNnState, u: Real, s: Real, s_norm: Real, dt: Real) -> NnOutput {
        self.compensate(st, u, self.compensator.lattice_exponents(u).map(exp_low_latency_in_range));
        let d_hat =
            self.adapt(st, s, s_norm, dt, self.estimator.lattice_exponents(st.u_c).map(exp_low_latency_in_range));
        NnOutput { u_nn: st.u_nn, u_c: st.u_c, d_hat }
    }

    /// The command side of a sample: `û_NN = Ŵ_Cᵀ ζ_C(u)` (eq. 9) and `u_C = u + û_NN` (eq. 26),
    /// returned and kept in `st` with what [`Self::adapt`] needs. Weights unchanged. `factors`:
    /// the exponentials of `compensator.lattice_exponents(u)` ([`RbfLayer::eval_blocks_with_factors`]),
    /// computed by the caller so that several joints share one vector pass.
    #[inline]
    pub fn compensate(&self, st: &mut DeadZoneNnState, u: Real, factors: Option<[Real; 2]>) -> Real {
        with_blocks!(self.blocks(), B => self.compensate_blocks::<B>(st, u, factors))
    }

    /// The learning side of the sample begun by [`Self::compensate`]: `D̂(u_C)` (returned) and
    /// eq. (25) over `dt` seconds. `factors`: the exponentials of
    /// `estimator.lattice_exponents(st.u_c)`, as for [`Self::compensate`].
    #[inline]
    pub fn adapt(&self, st: &mut DeadZoneNnState, s: Real, s_norm: Real, dt: Real, factors: Option<[Real; 2]>) -> Real {
        with_blocks!(self.blocks(), B => self.adapt_blocks::<B>(st, s, s_norm, dt, factors))
    }

    /// Blocks of [`LANES`] nodes covering both layers.
    #[inline]
    fn blocks(&self) -> usize {
        self.compensator.blocks().max(self.estimator.blocks())
    }

    /// [`Self::compensate`] over `B` blocks ([`RbfLayer::eval_blocks`]); padding nodes have
    /// `ζ = 0` and zero weights.
    #[inline(always)]
    fn compensate_blocks<const B: usize>(&self, st: &mut DeadZoneNnState, u: Real, factors: Option<[Real; 2]>) -> Real {
        // Compensator, eq. (9): û_NN = Ŵ_Cᵀ ζ_C(u), and ‖Ŵ_C‖ (old weights).
        let zc = self.compensator.eval_blocks_with_factors::<B>(u, factors);
        let w_c = blocks::<B>(&st.w_c);
        let (mut acc_u, mut acc_w) = ([0.0; LANES], [0.0; LANES]);
        for b in 0..B {
            for l in 0..LANES {
                let w = w_c[b][l];
                acc_u[l] += w * zc[b][l];
                acc_w[l] += w * w;
            }
        }
        st.u_nn = hsum(acc_u);
        st.wc_norm = sqrt(hsum(acc_w));
        *blocks_mut::<B>(&mut st.zc) = zc;
        // Eq. (26): the command.
        st.u_c = u + st.u_nn;
        st.u_c
    }

    /// [`Self::adapt`] over `B` blocks. The estimator's forward pass and its weight update share
    /// one pass (each weight read once, its old value feeding `D̂` and `D̂'` before it is
    /// overwritten). Padding nodes have `ζ = ζ' = 0` and zero weights, which eq. (25) keeps at zero.
    #[inline(always)]
    fn adapt_blocks<const B: usize>(
        &self,
        st: &mut DeadZoneNnState,
        s: Real,
        s_norm: Real,
        dt: Real,
        factors: Option<[Real; 2]>,
    ) -> Real {
        let (sg, tg) = (self.s_gain, self.t_gain);
        // Estimator, eq. (9): D̂(u_C) = Ŵ_Dᵀ ζ_D(u_C), D̂'(u_C) = Ŵ_Dᵀ ζ_D'(u_C); and the first line
        // of eq. (25), dŴ_D/dt = −S ζ_D'(u_C) û_NN s − K1 S ‖s‖ Ŵ_D, explicit Euler over dt.
        let (zd, dzd) = self.estimator.eval_blocks_with_derivative_factors::<B>(st.u_c, factors);
        let (g_d, leak_d) = (-sg * st.u_nn * s, self.k1 * sg * s_norm);
        let (mut acc_d, mut acc_s) = ([0.0; LANES], [0.0; LANES]);
        let w_d = blocks_mut::<B>(&mut st.w_d);
        for b in 0..B {
            for l in 0..LANES {
                let w = &mut w_d[b][l];
                acc_d[l] += *w * zd[b][l];
                acc_s[l] += *w * dzd[b][l];
                *w += dt * (g_d * dzd[b][l] - leak_d * *w);
            }
        }
        let d_hat_slope = hsum(acc_s);
        // Second line of eq. (25): dŴ_C/dt = T ζ_C(u) s D̂'(u_C) − K1 T ‖s‖ Ŵ_C − K2 T ‖s‖ ‖Ŵ_C‖ Ŵ_C.
        let (g_c, leak_c) = (tg * s * d_hat_slope, self.k1 * tg * s_norm + self.k2 * tg * s_norm * st.wc_norm);
        let zc = *blocks::<B>(&st.zc);
        let w_c = blocks_mut::<B>(&mut st.w_c);
        for b in 0..B {
            for l in 0..LANES {
                let w = &mut w_c[b][l];
                *w += dt * (g_c * zc[b][l] - leak_c * *w);
            }
        }
        hsum(acc_d)
    }

    /// `D̂(v)` with the given weights (for plotting the learned dead zone).
    pub fn estimate(&self, st: &DeadZoneNnState, v: Real) -> Real {
        self.estimator.output(&st.w_d, v)
    }
}

/// Runs `$e` with the constant `$b` equal to the block count `$n` (1 ..= [`MAX_BLOCKS`]), so that
/// every loop in `$e` has a constant trip count.
macro_rules! with_blocks {
    ($n:expr, $b:ident => $e:expr) => {
        match $n {
            1 => {
                const $b: usize = 1;
                $e
            }
            2 => {
                const $b: usize = 2;
                $e
            }
            3 => {
                const $b: usize = 3;
                $e
            }
            4 => {
                const $b: usize = 4;
                $e
            }
            5 => {
                const $b: usize = 5;
                $e
            }
            6 => {
                const $b: usize = 6;
                $e
            }
            7 => {
                const $b: usize = 7;
                $e
            }
            _ => {
                const $b: usize = MAX_BLOCKS;
                $e
            }
        }
    };
}
pub(crate) use with_blocks;

/// The first `B` blocks of a node vector.
#[inline(always)]
fn blocks<const B: usize>(w: &[Real; MAX_NODES]) -> &[[Real; LANES]; B] {
    let (blocks, _) = w.as_chunks::<LANES>();
    (&blocks[..B]).try_into().expect("B <= MAX_BLOCKS")
}

/// The first `B` blocks of a weight vector, mutable.
#[inline(always)]
fn blocks_mut<const B: usize>(w: &mut [Real; MAX_NODES]) -> &mut [[Real; LANES]; B] {
    let (blocks, _) = w.as_chunks_mut::<LANES>();
    (&mut blocks[..B]).try_into().expect("B <= MAX_BLOCKS")
}

/// Sum of a block's lanes, pairwise.
#[inline(always)]
fn hsum(a: [Real; LANES]) -> Real {
    const { assert!(LANES == 4) };
    (a[0] + a[1]) + (a[2] + a[3])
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
        let g = |x: Real, ci: Real| (-(x - ci) * (x - ci) / 20000.0).exp();
        let gd = |x: Real, ci: Real| -2.0 * (x - ci) / 20000.0 * g(x, ci);
        let u_nn: Real = c.iter().map(|&ci| 20.0 * g(u, ci)).sum();
        let u_c = u + u_nn;
        let d_hat: Real = c.iter().map(|&ci| 20.0 * g(u_c, ci)).sum();
        let slope: Real = c.iter().map(|&ci| 20.0 * gd(u_c, ci)).sum();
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
        let st0 = n.initial_state();
        assert_eq!((st.w_d, st.w_c), (st0.w_d, st0.w_c));
    }
}
