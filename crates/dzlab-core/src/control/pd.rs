//! # PD control (baseline of seed 000, Section 4.1)
//!
//! `u = K_p e + K_d ė [+ G₀(q)]`, `e = q_d − q`. The paper names PD as a baseline without gains;
//! the scenario states them. Gravity compensation from the nominal model is an option because
//! without it the static error against gravity alone is `G/K_p`.

use super::{Controller, Sample};
use crate::dynamics::Manipulator;
use crate::{ParamError, Vector};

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
        let u = self.kp.component_mul(&y.error()) + self.kd.component_mul(&y.error_rate());
        match &self.gravity_compensation {
            Some(m) => u + m.gravity(&y.q),
            None => u,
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
