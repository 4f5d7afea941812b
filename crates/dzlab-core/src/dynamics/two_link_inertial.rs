//! # Planar two-link arm with distributed link inertia (seed 002, eq. 53)
//!
//! ```text
//! M11 = m1 lc1² + m2 (l1² + lc2² + 2 l1 lc2 cos q2) + I1 + I2
//! M12 = M21 = m2 (lc2² + l1 lc2 cos q2) + I2,   M22 = m2 lc2² + I2
//! C11 = −h q̇2,  C12 = −h (q̇1 + q̇2),  C21 = h q̇1,  C22 = 0,   h = m2 l1 lc2 sin q2
//! G1  = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2),   G2 = m2 lc2 g cos(q1 + q2)
//! ```
//! Seed 002 uses `G = 0` (`g = 0`); gravity is kept for generality. With `lc = l`, `I = 0` this is
//! [`super::TwoLinkArm`].
use crate::Real;

use super::{DynamicsTerms, Manipulator};
use crate::error::{non_negative, positive};
use crate::math::sin_cos2;
use crate::{Matrix, ParamError, Vector};

/// Two-link arm with centres of mass at `lc1`, `lc2` and link inertias `I1`, `I2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkInertial {
    /// Link masses \[kg\], > 0.
    pub m1: Real,
    /// \[kg\], > 0.
    pub m2: Real,
    /// Link lengths \[m\], > 0.
    pub l1: Real,
    /// \[m\], > 0 (only enters through `lc2`; kept for completeness).
    pub l2: Real,
    /// Distances joint → centre of mass \[m\], ≥ 0.
    pub lc1: Real,
    /// \[m\], ≥ 0.
    pub lc2: Real,
    /// Link inertias about the centre of mass \[kg·m²\], ≥ 0.
    pub i1: Real,
    /// \[kg·m²\], ≥ 0.
    pub i2: Real,
    /// Gravity \[m/s²\], ≥ 0 (seed 002: 0).
    pub g: Real,
}

impl TwoLinkInertial {
    /// Validated constructor.
    pub fn new(
        m1: Real,
        m2: Real,
        l1: Real,
        l2: Real,
        lc1: Real,
        lc2: Real,
        i1: Real,
        i2: Real,
        g: Real,
    ) -> Result<Self, ParamError> {
        positive("m1", m1, "> 0 (kg)")?;
        positive("m2", m2, "> 0 (kg)")?;
        positive("l1", l1, "> 0 (m)")?;
        positive("l2", l2, "> 0 (m)")?;
        non_negative("lc1", lc1, ">= 0 (m)")?;
        non_negative("lc2", lc2, ">= 0 (m)")?;
        non_negative("i1", i1, ">= 0 (kg m^2)")?;
        non_negative("i2", i2, ">= 0 (kg m^2)")?;
        non_negative("g", g, ">= 0 (m/s^2)")?;
        Ok(Self { m1, m2, l1, l2, lc1, lc2, i1, i2, g })
    }

    /// Seed 002 Section 5.1: m = 1 kg, l = 0.2 m, lc = 0.1 m, I = 0.003 kg·m², G = 0.
    pub const fn seed002() -> Self {
        Self { m1: 1.0, m2: 1.0, l1: 0.2, l2: 0.2, lc1: 0.1, lc2: 0.1, i1: 0.003, i2: 0.003, g: 0.0 }
    }
}

impl Manipulator<2> for TwoLinkInertial {
    #[inline]
    fn terms(&self, q: &Vector<2>, dq: &Vector<2>) -> DynamicsTerms<2> {
        let Self { m1, m2, l1, lc1, lc2, i1, i2, g, .. } = *self;
        let ([s1, s2], [c1, c2]) = sin_cos2([q[0], q[1]]);
        let c12 = c1 * c2 - s1 * s2;
        let b = m2 * l1 * lc2;
        let m22 = m2 * lc2 * lc2 + i2;
        let m12 = m22 + b * c2;
        let m11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2) + 2.0 * b * c2 + i1 + i2;
        let h = b * s2;
        let mass = Matrix::<2>::new(m11, m12, m12, m22);
        let coriolis = Matrix::<2>::new(-h * dq[1], -h * (dq[0] + dq[1]), h * dq[0], 0.0);
        let g2 = m2 * lc2 * g * c12;
        let gravity = Vector::<2>::new((m1 * lc1 + m2 * l1) * g * c1 + g2, g2);
        DynamicsTerms { mass, coriolis, gravity }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed002_values() {
        let a = TwoLinkInertial::seed002();
        let m = a.mass_matrix(&Vector::<2>::new(0.0, 0.0));
        assert!((m[(0, 0)] - 0.106).abs() < 1e-15);
        assert!((m[(0, 1)] - 0.033).abs() < 1e-15);
        assert!((m[(1, 1)] - 0.013).abs() < 1e-15);
        // det M = M11 M22 − M12² = 6.89e-4 − 4e-4 cos² q2 for this arm.
        for q2 in [0.0f64, 1.0, 2.5] {
            let m = a.mass_matrix(&Vector::<2>::new(0.3, q2));
            assert!((m.determinant() - (6.89e-4 - 4e-4 * q2.cos().powi(2))).abs() < 1e-15);
        }
        assert_eq!(a.gravity(&Vector::<2>::new(0.3, 0.2)), Vector::<2>::zeros());
    }

    #[test]
    fn mdot_minus_2c_is_skew() {
        let a = TwoLinkInertial { g: 9.81, ..TwoLinkInertial::seed002() };
        let (q, dq) = (Vector::<2>::new(0.4, 1.1), Vector::<2>::new(-0.7, 2.0));
        let h = 1e-6;
        let mdot = (a.mass_matrix(&(q + dq * h)) - a.mass_matrix(&(q - dq * h))) / (2.0 * h);
        let n = mdot - 2.0 * a.coriolis_matrix(&q, &dq);
        assert!((n + n.transpose()).abs().max() < 1e-8);
    }
}
