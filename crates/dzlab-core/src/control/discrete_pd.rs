//! # Discrete PD of seed 002 (Section 5, the baseline; also the PD part of eq. 20)
//!
//! `τᵏ = −k_p eᵏ − k_d (eᵏ − eᵏ⁻¹)` with the paper's error `eᵏ = pᵏ − p_dᵏ` (opposite sign to seed
//! 000's `e = q_d − q`, hence the minus signs). The paper calls `k_d` "integral" but it multiplies a
//! backward difference: it is a derivative gain with unit N·m/rad (continuous-time equivalent
//! `k_d T` N·m·s/rad). Gains are diagonal, stored as vectors.
//!
//! The one sample before `k = 0` does not exist: [`Padding`] says what `e⁻¹` is.
use crate::Real;

use super::{Controller, Sample};
use crate::{ParamError, Vector};

/// How histories before `k = 0` are padded (`e⁻¹`, `p⁻¹`, `v⁻¹`, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Padding {
    /// Repeat the first sample (`e⁻¹ = e⁰`, `p⁻¹ = p⁰`, `v⁻¹ = v⁰`). Default: a controller switched
    /// on has no earlier sample, and zero padding would fire a derivative kick `k_d e⁰` at `k = 0`
    /// (≈ 180 N·m on a 0.01 kg·m² link at the paper's gains and start).
    #[default]
    Hold,
    /// Zeros before `k = 0`, the literal reading of a causal filter started from rest.
    Zero,
}

/// Past torques `τ⁻¹` are zero under both paddings (nothing was applied before the start).
pub const TAU_PADDING: Real = 0.0;

/// The law `−k_p e − k_d (e − e_prev)`, component-wise. Shared with the actor–critic so that both
/// compute exactly the same bits.
#[inline(always)]
pub fn pd_law<const N: usize>(kp: &Vector<N>, kd: &Vector<N>, e: &Vector<N>, e_prev: &Vector<N>) -> Vector<N> {
    Vector::<N>::from_fn(|j, _| -(kp[j] * e[j]) - kd[j] * (e[j] - e_prev[j]))
}

/// The padded previous error at `k = 0`.
#[inline]
pub fn padded<const N: usize>(padding: Padding, first: &Vector<N>) -> Vector<N> {
    match padding {
        Padding::Hold => *first,
        Padding::Zero => Vector::zeros(),
    }
}

/// Discrete PD with backward-difference derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscretePd<const N: usize> {
    /// Proportional gains (diagonal) \[N·m/rad\], > 0.
    pub kp: Vector<N>,
    /// Difference gains (diagonal) \[N·m/rad\] per sample, > 0.
    pub kd: Vector<N>,
    /// History before `k = 0`.
    pub padding: Padding,
}

impl<const N: usize> DiscretePd<N> {
    /// Validated constructor (`kp`, `kd` ≥ 0 and finite).
    pub fn new(kp: Vector<N>, kd: Vector<N>, padding: Padding) -> Result<Self, ParamError> {
        for &k in kp.iter() {
            crate::error::non_negative("kp", k, ">= 0 (N m/rad)")?;
        }
        for &k in kd.iter() {
            crate::error::non_negative("kd", k, ">= 0 (N m/rad)")?;
        }
        Ok(Self { kp, kd, padding })
    }
}

/// State of [`DiscretePd`]: `eᵏ⁻¹`, `None` before the first sample.
pub type DiscretePdState<const N: usize> = Option<Vector<N>>;

impl<const N: usize> Controller<N> for DiscretePd<N> {
    type State = DiscretePdState<N>;

    fn initial_state(&self) -> Self::State {
        None
    }

    #[inline]
    fn update(&self, state: &mut Self::State, y: &Sample<N>) -> Vector<N> {
        let e = y.q - y.q_ref;
        let e_prev = state.unwrap_or_else(|| padded(self.padding, &e));
        *state = Some(e);
        pd_law(&self.kp, &self.kd, &e, &e_prev)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn y(q: [Real; 2], r: [Real; 2]) -> Sample<2> {
        Sample {
            t: 0.0,
            q: Vector::<2>::new(q[0], q[1]),
            dq: Vector::<2>::zeros(),
            q_ref: Vector::<2>::new(r[0], r[1]),
            dq_ref: Vector::<2>::zeros(),
            ddq_ref: Vector::<2>::zeros(),
            q_ref_ahead: None,
        }
    }

    #[test]
    fn hand_computed_law_and_padding() {
        let pd = DiscretePd::new(Vector::<2>::new(0.5, 2.0), Vector::<2>::new(120.0, 10.0), Padding::Hold).unwrap();
        let mut st = pd.initial_state();
        // k = 0, Hold: e⁻¹ = e⁰, τ = −k_p e.  e = q − q_d = (−1.5, −2.0).
        let u = pd.update(&mut st, &y([0.0, 0.0], [1.5, 2.0]));
        assert_eq!(u, Vector::<2>::new(0.75, 4.0));
        // k = 1: e = (−1.4, −1.9), Δe = (0.1, 0.1): τ = (0.7 − 12, 3.8 − 1).
        let u = pd.update(&mut st, &y([0.1, 0.1], [1.5, 2.0]));
        assert!((u - Vector::<2>::new(0.7 - 12.0, 3.8 - 1.0)).abs().max() < 1e-12);
        // Zero padding: e⁻¹ = 0 → derivative kick −k_d e⁰.
        let pz = DiscretePd { padding: Padding::Zero, ..pd };
        let mut st = pz.initial_state();
        let u = pz.update(&mut st, &y([0.0, 0.0], [1.5, 2.0]));
        assert_eq!(u, Vector::<2>::new(0.75 + 180.0, 4.0 + 20.0));
    }
}
