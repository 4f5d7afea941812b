//! # Actuator models
//!
//! What lies between the controller's command `u_C` and the torque `u_D` that reaches the joint
//! (seed 000 eq. 1, 3; seed 001 eq. 4): a dead zone, then a saturation, per joint. Friction, which
//! acts on the joint side, is modelled here too because controllers use its nominal form. A
//! servo's own parts (its firmware loop, its DC motor, its friction budget) are here too, for
//! replaying real servo logs (issue 24).
use crate::Real;

pub mod dc_motor;
pub mod dead_zone;
pub mod friction;
pub mod friction_budget;
pub mod lugre;
pub mod saturation;
pub mod servo_firmware;

pub use dc_motor::DcMotor;
pub use dead_zone::{DeadZone, InverseDeadZone, NegativeBranch};
pub use friction::{Friction, joint_friction, less_friction};
pub use friction_budget::{
    CoulombViscousBudget, FrictionBudget, FrictionBudgetModel, StaticFriction, StribeckLoadBudget, breakaway_step,
    semi_implicit_step, stiction_step,
};
pub use lugre::LuGre;
pub use saturation::Saturation;
pub use servo_firmware::ServoFirmware;

/// One joint's actuator: `τ = sat(D(u_C))`. A missing dead zone is the identity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuator {
    /// Dead zone of the drive, if any.
    pub dead_zone: Option<DeadZone>,
    /// Output saturation (`±∞` for none).
    pub saturation: Saturation,
}

impl Actuator {
    /// An ideal actuator (`τ = u`).
    pub const IDEAL: Self = Self { dead_zone: None, saturation: Saturation::NONE };

    /// Output torque for command `u` (same unit as `u`).
    #[inline]
    pub fn output(&self, u: Real) -> Real {
        let v = match &self.dead_zone {
            Some(dz) => dz.apply(u),
            None => u,
        };
        self.saturation.apply(v)
    }
}
