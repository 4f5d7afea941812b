//! # PD control (baseline of seed 000, Section 4.1)
//!
//! `u = K_p e + K_d ė [+ G₀(q)]`, `e = q_d − q`. The paper names PD as a baseline without gains;
//! the scenario states them. Gravity compensation from the nominal model is an option because
//! without it the static error against gravity alone is `G/K_p`.

use super::{Controller, Sample};
use crate::dynamics::Manipulator;
#[cfg(feature = "alloc")]
use crate::dynamics::chain::{ChainDataDyn, ChainModelDyn};
use crate::{ParamError, Real, Vector};
#[cfg(feature = "alloc")]
use alloc::vec::Vec;

/// PD controller with optional nominal gravity compensation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pd<const N: usize, M> {
    /// Proportional gains (diagonal) \[N·m/rad\], ≥ 0.
    pub kp: Vector<N>,
    /// Derivative gains (diagonal) \[N·m·s/rad\], ≥ 0.
    pub kd: Vector<N>,
    /// Nominal model whose `G₀(q)` is added, or `None`.
    pub gravity_compensation: Option<M>,
}

impl<const N: usize, M: Manipulator<N>> Pd<N, M> {
    /// Validated constructor.
    pub fn new(kp: Vector<N>, kd: Vector<N>, gravity_compensation: Option<M>) -> Result<Self, ParamError> {
        for &k in kp.iter() {
            crate::error::non_negative("kp", k, ">= 0")?;
        }
        for &k in kd.iter() {
            crate::error::non_negative("kd", k, ">= 0")?;
        }
        Ok(Self { kp, kd, gravity_compensation })
    }
}

impl<const N: usize, M: Manipulator<N>> Controller<N> for Pd<N, M> {
    type State = ();

    fn initial_state(&self) {}

    #[inline]
    fn update(&self, _: &mut (), y: &Sample<N>) -> Vector<N> {
        let (e, de) = (y.error(), y.error_rate());
        let u = Vector::<N>::from_fn(|j, _| pd_joint(self.kp[j], self.kd[j], e[j], de[j]));
        match &self.gravity_compensation {
            Some(m) => u + m.gravity(&y.q),
            None => u,
        }
    }
}

/// One joint's `K_p e + K_d ė` (the PD law of [`Pd`] and [`PdDyn`]).
#[inline(always)]
pub fn pd_joint(kp: Real, kd: Real, e: Real, de: Real) -> Real {
    kp * e + kd * de
}

/// [`Pd`] for a heap-sized chain ([`ChainModelDyn`], any joint count): the same law, joint by
/// joint, with the nominal gravity `G₀(q)` from the heap RNEA.
#[cfg(feature = "alloc")]
#[derive(Debug, Clone, PartialEq)]
pub struct PdDyn {
    /// Proportional gains \[N·m/rad\], ≥ 0.
    pub kp: Vec<Real>,
    /// Derivative gains \[N·m·s/rad\], ≥ 0.
    pub kd: Vec<Real>,
    /// Nominal model whose `G₀(q)` is added, or `None`.
    pub gravity_compensation: Option<ChainModelDyn>,
}

#[cfg(feature = "alloc")]
impl PdDyn {
    /// Validated constructor (`kp`, `kd` and the model of one joint count).
    pub fn new(kp: Vec<Real>, kd: Vec<Real>, gravity_compensation: Option<ChainModelDyn>) -> Result<Self, ParamError> {
        for &k in &kp {
            crate::error::non_negative("kp", k, ">= 0")?;
        }
        for &k in &kd {
            crate::error::non_negative("kd", k, ">= 0")?;
        }
        let n = kp.len();
        if kd.len() != n || gravity_compensation.as_ref().is_some_and(|m| m.dof() != n) {
            return Err(ParamError::new("kd", kd.len() as Real, "one gain per joint of kp and of the model"));
        }
        Ok(Self { kp, kd, gravity_compensation })
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.kp.len()
    }

    /// The command `u` for the measured `(q, q̇)` and the reference `(q_d, q̇_d)`, into `u`;
    /// `data` is the gravity model's workspace ([`ChainDataDyn::new`] of the joint count).
    pub fn update_into(
        &self,
        data: &mut ChainDataDyn,
        (q, dq): (&[Real], &[Real]),
        (q_ref, dq_ref): (&[Real], &[Real]),
        u: &mut [Real],
    ) {
        for j in 0..self.kp.len() {
            u[j] = pd_joint(self.kp[j], self.kd[j], q_ref[j] - q[j], dq_ref[j] - dq[j]);
        }
        if let Some(m) = &self.gravity_compensation {
            let g = crate::dynamics::chain::heap::gravity(m, data, q);
            for (u, g) in u.iter_mut().zip(g) {
                *u += g;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::TwoLinkArm;

    #[test]
    fn matches_hand_computed_law() {
        let y = Sample {
            t: 0.0,
            q: Vector::<2>::new(0.1, -0.2),
            dq: Vector::<2>::new(1.0, 0.5),
            q_ref: Vector::<2>::new(0.3, 0.1),
            dq_ref: Vector::<2>::new(0.0, 2.0),
            ddq_ref: Vector::<2>::zeros(),
            q_ref_ahead: None,
        };
        let pd = Pd::<2, TwoLinkArm>::new(Vector::<2>::new(100.0, 50.0), Vector::<2>::new(10.0, 5.0), None).unwrap();
        let u = pd.update(&mut (), &y);
        assert!((u[0] - (100.0 * 0.2 - 10.0)).abs() < 1e-12);
        assert!((u[1] - (50.0 * 0.3 + 5.0 * 1.5)).abs() < 1e-12);
        let arm = TwoLinkArm::seed000();
        let pdg = Pd::new(pd.kp, pd.kd, Some(arm)).unwrap();
        let ug = pdg.update(&mut (), &y);
        assert!((ug - u - arm.gravity(&y.q)).abs().max() < 1e-12);
    }
}
