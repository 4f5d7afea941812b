//! Joint friction `F(q̇) = F_c sgn(q̇) + F_v q̇` (seed 000 eq. 48: `F_i = 0.2 sign(q̇_i)`).
//! `sgn(0) = 0`: a joint at rest feels no Coulomb friction (no stiction model).
use crate::Real;

use crate::ParamError;
use crate::Vector;
use crate::error::non_negative;
use crate::math::sgn;

/// One joint's `F_c sgn(q̇) + F_v q̇` \[N·m\] (the fixed-size [`Friction::torque`] and the
/// heap-sized chains both evaluate it).
#[inline(always)]
pub fn joint_friction(coulomb: Real, viscous: Real, dq: Real) -> Real {
    coulomb * sgn(dq) + viscous * dq
}

/// One joint's drive less its friction, `u − F(q̇)` \[N·m\]: what is left of the net joint input
/// `u` (the actuator output `u_D` with the disturbance, seed 000 eq. 1) to drive the rigid body,
/// `M q̈ + C q̇ + G = u − F(q̇)`. The one writing of it: the fixed-size plant ([`Friction::input`]),
/// the heap-sized chains and the four-lane batch evaluate it per joint.
#[inline(always)]
pub fn less_friction(u: Real, coulomb: Real, viscous: Real, dq: Real) -> Real {
    u - joint_friction(coulomb, viscous, dq)
}

/// Coulomb + viscous friction per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction<const N: usize> {
    /// Coulomb level `F_c` per joint \[N·m\], ≥ 0.
    pub coulomb: [Real; N],
    /// Viscous coefficient `F_v` per joint \[N·m·s/rad\], ≥ 0.
    pub viscous: [Real; N],
}

impl<const N: usize> Friction<N> {
    /// No friction.
    pub const NONE: Self = Self { coulomb: [0.0; N], viscous: [0.0; N] };

    /// Validated constructor.
    pub fn new(coulomb: [Real; N], viscous: [Real; N]) -> Result<Self, ParamError> {
        for c in coulomb {
            non_negative("coulomb", c, ">= 0 (N m)")?;
        }
        for v in viscous {
            non_negative("viscous", v, ">= 0 (N m s/rad)")?;
        }
        Ok(Self { coulomb, viscous })
    }

    /// `F(q̇)`, the torque friction opposes the motion with (enters eq. 1 on the left side).
    #[inline]
    pub fn torque(&self, dq: &Vector<N>) -> Vector<N> {
        Vector::<N>::from_fn(|i, _| joint_friction(self.coulomb[i], self.viscous[i], dq[i]))
    }

    /// `u − F(q̇)` per joint ([`less_friction`]).
    #[inline(always)]
    pub fn input(&self, u: &Vector<N>, dq: &Vector<N>) -> Vector<N> {
        Vector::<N>::from_fn(|i, _| less_friction(u[i], self.coulomb[i], self.viscous[i], dq[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coulomb_and_viscous() {
        let f = Friction::new([0.2, 0.2], [0.0, 1.0]).unwrap();
        let t = f.torque(&Vector::<2>::new(-3.0, 0.5));
        assert_eq!(t[0], -0.2);
        assert_eq!(t[1], 0.2 + 0.5);
        assert_eq!(f.torque(&Vector::<2>::zeros()), Vector::<2>::zeros());
        assert!(Friction::new([-0.1, 0.0], [0.0, 0.0]).is_err());
    }
}
