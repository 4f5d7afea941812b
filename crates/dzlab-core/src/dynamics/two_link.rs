//! # Planar two-link arm with point masses at the link ends
//!
//! Seed 000, eqs. (47)–(49) (the model of its reference [10]); also the arm of seed 002, eq. (53),
//! with `g = 0`. Angles are measured from the horizontal (`q1`) and relative to link 1 (`q2`).
//!
//! ```text
//! M11 = (m1+m2) l1² + m2 l2² + 2 m2 l1 l2 cos q2
//! M12 = M21 = m2 l2² + m2 l1 l2 cos q2,   M22 = m2 l2²
//! C11 = −h q̇2,  C12 = −h (q̇1 + q̇2),  C21 = h q̇1,  C22 = 0,   h = m2 l1 l2 sin q2
//! G1  = (m1+m2) l1 g cos q1 + m2 l2 g cos(q1+q2),   G2 = m2 l2 g cos(q1+q2)
//! ```
//! SPEC typo fix: seed 000 prints `cos(q2)` in the first term of `G1`; the standard model (and the
//! only one consistent with the potential energy of `M`) has `cos(q1)`. Both are available as
//! [`G1Form`].
use crate::Real;

use super::{DynamicsTerms, JointTrig, Manipulator};
use crate::error::{non_negative, positive};
use crate::{Matrix, ParamError, Vector};

/// Which first term of `G1` to use (seed 000, eq. 48).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum G1Form {
    /// `(m1+m2) l1 g cos(q1)`: the standard model, the gradient of the potential energy.
    #[default]
    Standard,
    /// `(m1+m2) l1 g cos(q2)`, as printed in seed 000 eq. (48). Not a gradient field.
    AsPrinted,
}

/// Planar 2-link arm (seed 000 eqs. 47–49).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkArm {
    /// Mass at the end of link 1 \[kg\], > 0.
    pub m1: Real,
    /// Mass at the end of link 2 \[kg\], > 0.
    pub m2: Real,
    /// Length of link 1 \[m\], > 0.
    pub l1: Real,
    /// Length of link 2 \[m\], > 0.
    pub l2: Real,
    /// Gravitational acceleration \[m/s²\], ≥ 0 (seed 000 uses 10, seed 002 uses 0).
    pub g: Real,
    /// First term of `G1` (SPEC typo fix).
    pub g1_form: G1Form,
}

impl TwoLinkArm {
    /// Validated constructor.
    pub fn new(m1: Real, m2: Real, l1: Real, l2: Real, g: Real, g1_form: G1Form) -> Result<Self, ParamError> {
        positive("m1", m1, "> 0 (kg)")?;
        positive("m2", m2, "> 0 (kg)")?;
        positive("l1", l1, "> 0 (m)")?;
        positive("l2", l2, "> 0 (m)")?;
        non_negative("g", g, ">= 0 (m/s^2)")?;
        Ok(Self { m1, m2, l1, l2, g, g1_form })
    }

    /// The arm of seed 000 eq. (49): m1 = 3 kg, m2 = 2 kg, l1 = 0.8 m, l2 = 1 m, g = 10 m/s².
    pub const fn seed000() -> Self {
        Self { m1: 3.0, m2: 2.0, l1: 0.8, l2: 1.0, g: 10.0, g1_form: G1Form::Standard }
    }
}

impl TwoLinkArm {
    /// The products of the parameters that eq. (48) uses ([`TwoLinkCoefficients`]).
    #[inline(always)]
    pub fn coefficients(&self) -> TwoLinkCoefficients {
        TwoLinkCoefficients::new(self)
    }
}

/// The products of a [`TwoLinkArm`]'s parameters that seed 000 eq. (48) uses, each formed as the
/// left-to-right prefix of the printed expression (`M11 = (m1+m2) l1² + m2 l2² + 2 m2 l1 l2 cos q2`
/// is `m11_const + b2 cos q2`, `G1 = g1_coef cos q1 + g2_coef cos(q1+q2)`, …), so that a caller
/// that forms them once (the simulator's four-lane batch, per lane) gets the bits of forming
/// them at every evaluation (this arm's [`Manipulator`] methods).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkCoefficients {
    /// `(m1+m2) l1 l1 + m2 l2 l2` \[kg·m²\]: the constant part of `M11`.
    pub m11_const: Real,
    /// `a = m2 l2 l2` \[kg·m²\] `= M22`.
    pub a: Real,
    /// `b = m2 l1 l2` \[kg·m²\].
    pub b: Real,
    /// `2 b` \[kg·m²\].
    pub b2: Real,
    /// `(m1+m2) l1 g` \[N·m\]: the coefficient of `G1`'s first term.
    pub g1_coef: Real,
    /// `m2 l2 g` \[N·m\]: the coefficient of `cos(q1+q2)` in `G1` and `G2`.
    pub g2_coef: Real,
    /// `G1`'s first term.
    pub g1_form: G1Form,
}

/// `M(q)`, `C(q, q̇)`, `G(q)` of seed 000 eq. (48) at one state, entry by entry (`M21 = M12`,
/// `C22 = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkTerms {
    /// `M11`.
    pub m11: Real,
    /// `M12 = M21`.
    pub m12: Real,
    /// `M22`.
    pub m22: Real,
    /// `C11 = −h q̇2`.
    pub c11: Real,
    /// `C12 = −h (q̇1 + q̇2)`.
    pub c12: Real,
    /// `C21 = h q̇1`.
    pub c21: Real,
    /// `G1`.
    pub g1: Real,
    /// `G2`.
    pub g2: Real,
}

impl TwoLinkCoefficients {
    /// The products of `arm`'s parameters.
    #[inline(always)]
    pub fn new(arm: &TwoLinkArm) -> Self {
        let TwoLinkArm { m1, m2, l1, l2, g, g1_form } = *arm;
        let a = m2 * l2 * l2;
        let b = m2 * l1 * l2;
        Self {
            m11_const: (m1 + m2) * l1 * l1 + a,
            a,
            b,
            b2: 2.0 * b,
            g1_coef: (m1 + m2) * l1 * g,
            g2_coef: m2 * l2 * g,
            g1_form,
        }
    }

    /// Seed 000 eq. (48) at the joint sines `sin = [sin q1, sin q2]`, cosines `cos` and
    /// velocities `dq` \[rad/s\]: the one writing of the 2-link arm's `M`, `C` and `G`.
    #[inline(always)]
    pub fn terms(&self, sin: [Real; 2], cos: [Real; 2], dq: [Real; 2]) -> TwoLinkTerms {
        let [s1, s2] = sin;
        let [c1, c2] = cos;
        // cos(q1 + q2) from the two sincos pairs: one trig call fewer per evaluation.
        let c12 = c1 * c2 - s1 * s2;
        let (a, b) = (self.a, self.b);
        let h = b * s2;
        let first = match self.g1_form {
            G1Form::Standard => c1,
            G1Form::AsPrinted => c2,
        };
        let g2 = self.g2_coef * c12;
        TwoLinkTerms {
            m11: self.m11_const + self.b2 * c2,
            m12: a + b * c2,
            m22: a,
            c11: -h * dq[1],
            c12: -h * (dq[0] + dq[1]),
            c21: h * dq[0],
            g1: self.g1_coef * first + g2,
            g2,
        }
    }

    /// `q̈ = M⁻¹ (τ − C q̇ − G)` (seed 000 eq. 1 solved for `q̈`, eq. 48's terms) with `C q̇`
    /// written out (`C22 = 0`) and the 2 × 2 solve in closed form ([`super::solve_spd2`], NaN
    /// unless `M` is positive definite). `tau` is the torque on the rigid body \[N·m\] (the
    /// plant's friction already taken off). The one 2-link forward dynamics: this arm's
    /// [`Manipulator::forward_dynamics_trig`] and the simulator's four-lane batch (per lane) call it.
    #[inline(always)]
    pub fn forward_dynamics(&self, sin: [Real; 2], cos: [Real; 2], dq: [Real; 2], tau: [Real; 2]) -> [Real; 2] {
        let t = self.terms(sin, cos, dq);
        let rhs0 = (tau[0] - (t.c11 * dq[0] + t.c12 * dq[1])) - t.g1;
        let rhs1 = (tau[1] - t.c21 * dq[0]) - t.g2;
        super::solve_spd2(t.m11, t.m12, t.m22, [rhs0, rhs1])
    }
}

impl Manipulator<2> for TwoLinkArm {
    const USES_JOINT_TRIG: bool = true;

    #[inline(always)]
    fn terms(&self, q: &Vector<2>, dq: &Vector<2>) -> DynamicsTerms<2> {
        self.terms_trig(&JointTrig::new(q), dq)
    }

    #[inline(always)]
    fn terms_trig(&self, trig: &JointTrig<2>, dq: &Vector<2>) -> DynamicsTerms<2> {
        let t = self.coefficients().terms([trig.sin[0], trig.sin[1]], [trig.cos[0], trig.cos[1]], [dq[0], dq[1]]);
        DynamicsTerms {
            mass: Matrix::<2>::new(t.m11, t.m12, t.m12, t.m22),
            coriolis: Matrix::<2>::new(t.c11, t.c12, t.c21, 0.0),
            gravity: Vector::<2>::new(t.g1, t.g2),
        }
    }

    #[inline(always)]
    fn forward_dynamics(&self, q: &Vector<2>, dq: &Vector<2>, tau: &Vector<2>) -> Vector<2> {
        self.forward_dynamics_trig(&JointTrig::new(q), dq, tau)
    }

    /// [`TwoLinkCoefficients::forward_dynamics`]; inlined into every RK4 stage.
    #[inline(always)]
    fn forward_dynamics_trig(&self, trig: &JointTrig<2>, dq: &Vector<2>, tau: &Vector<2>) -> Vector<2> {
        let x = self.coefficients().forward_dynamics(
            [trig.sin[0], trig.sin[1]],
            [trig.cos[0], trig.cos[1]],
            [dq[0], dq[1]],
            [tau[0], tau[1]],
        );
        Vector::<2>::new(x[0], x[1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn arm() -> TwoLinkArm {
        TwoLinkArm::seed000()
    }

    #[test]
    fn rejects_negative_mass() {
        let e = TwoLinkArm::new(-1.0, 2.0, 0.8, 1.0, 10.0, G1Form::Standard).unwrap_err();
        assert_eq!(e.field, "m1");
    }

    #[test]
    fn gravity_at_horizontal_rest() {
        // q = 0: both links horizontal, G1 = (m1+m2) l1 g + m2 l2 g = 5*0.8*10 + 2*1*10 = 60.
        let g = arm().gravity(&Vector::<2>::zeros());
        assert!((g[0] - 60.0).abs() < 1e-12);
        assert!((g[1] - 20.0).abs() < 1e-12);
    }

    #[test]
    fn standard_gravity_is_gradient_of_potential() {
        // P(q) = (m1+m2) g l1 sin q1 + m2 g l2 sin(q1+q2) for point masses, angles from horizontal.
        let a = arm();
        let p = |q: &Vector<2>| (a.m1 + a.m2) * a.g * a.l1 * q[0].sin() + a.m2 * a.g * a.l2 * (q[0] + q[1]).sin();
        let q = Vector::<2>::new(0.3, -1.1);
        let h = 1e-6;
        for i in 0..2 {
            let mut qp = q;
            let mut qm = q;
            qp[i] += h;
            qm[i] -= h;
            let fd = (p(&qp) - p(&qm)) / (2.0 * h);
            assert!((fd - a.gravity(&q)[i]).abs() < 1e-6);
        }
    }

    proptest! {
        /// Property 1: M(q) symmetric positive definite.
        #[test]
        fn mass_matrix_spd(q1 in -10.0f64..10.0, q2 in -10.0f64..10.0,
                           x0 in -1.0f64..1.0, x1 in -1.0f64..1.0) {
            let m = arm().mass_matrix(&Vector::<2>::new(q1, q2));
            prop_assert_eq!(m[(0, 1)], m[(1, 0)]);
            prop_assert!(m[(0, 0)] > 0.0 && m.determinant() > 0.0);
            let x = Vector::<2>::new(x0, x1);
            if x.norm() > 1e-6 {
                prop_assert!((x.transpose() * m * x)[0] > 0.0);
            }
        }

        /// Property 2: Ṁ − 2C skew-symmetric, Ṁ by central finite differences along q̇.
        #[test]
        fn mdot_minus_2c_skew(q1 in -4.0f64..4.0, q2 in -4.0f64..4.0,
                              v1 in -5.0f64..5.0, v2 in -5.0f64..5.0) {
            let a = arm();
            let q = Vector::<2>::new(q1, q2);
            let dq = Vector::<2>::new(v1, v2);
            let h = 1e-6;
            let mdot = (a.mass_matrix(&(q + dq * h)) - a.mass_matrix(&(q - dq * h))) / (2.0 * h);
            let n = mdot - 2.0 * a.coriolis_matrix(&q, &dq);
            let sk = n + n.transpose();
            prop_assert!(sk.abs().max() < 1e-6, "Ṁ − 2C + (Ṁ − 2C)ᵀ = {}", sk);
        }

        /// Forward and inverse dynamics are inverses of each other.
        #[test]
        fn forward_inverse_roundtrip(q1 in -4.0f64..4.0, q2 in -4.0f64..4.0,
                                     v1 in -5.0f64..5.0, v2 in -5.0f64..5.0,
                                     t1 in -50.0f64..50.0, t2 in -50.0f64..50.0) {
            let a = arm();
            let (q, dq, tau) = (Vector::<2>::new(q1, q2), Vector::<2>::new(v1, v2), Vector::<2>::new(t1, t2));
            let ddq = a.forward_dynamics(&q, &dq, &tau);
            let back = a.inverse_dynamics(&q, &dq, &ddq);
            prop_assert!((back - tau).abs().max() < 1e-9);
        }
    }
}
