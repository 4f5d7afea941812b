//! # A hobby servo's firmware position loop (voltage mode)
//!
//! Each firmware sample the servo turns the position error into a PWM duty and applies
//! `duty · V_in` to its motor:
//!
//! `duty = clip(k_p g_e (q_goal − q), −d_max, d_max)`, `u = duty · V_in`,
//!
//! where `k_p` is the gain in the firmware's own units (the `Position P Gain` register) and `g_e`
//! converts `k_p · rad` into a duty. For the ROBOTIS XL-330, BAM (Rhoban/bam
//! `bam/dynamixel/actuator.py`, `XL330Actuator`) uses `g_e = (4096 / 2π) / (256 · 885)`: 4096
//! encoder counts a turn, the gain register divided by 256 (observed; the e-manual says 128), and
//! a PWM limit of 885 counts for duty 1. `torque_enable = false` opens the bridge (the motor is
//! off: no torque at all, not a zero voltage).
//!
//! Sign convention: a positive error `q_goal − q` gives a positive duty, which drives `q` up.
//!
//! ## The angle the loop sees ([`ServoFirmware::seen_position`])
//! On the XL-330 logs of `data/xl330-pendulum/` the logged PWM register is matched best (residual
//! 0.5–3 counts against 0.7–15 for the plain law) by `k_p g_e (q_goal − (q + τ q̇))` with
//! `τ ≈ 2–3 ms`, slope 1.00: the firmware's position sample leads the logged one by a few ms (or,
//! the same to first order, it adds a small D term proportional to `k_p`). A replay may model that
//! lead `τ` \[s\] by the first-order extrapolation `q + τ q̇`; `τ = 0` is BAM's law.
use crate::Real;

use crate::ParamError;
use crate::error::positive;

/// The firmware's proportional position loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoFirmware {
    /// Proportional gain `k_p` in the firmware's units (the register value), > 0.
    pub kp: Real,
    /// Error gain `g_e` \[duty per (k_p-unit · rad)\], > 0.
    pub error_gain: Real,
    /// Duty limit `d_max` (1 = the full supply), > 0.
    pub max_duty: Real,
}

impl ServoFirmware {
    /// The XL-330's `g_e = (4096 / 2π) / (256 · 885)` (BAM's `XL330Actuator`).
    pub const XL330_ERROR_GAIN: Real = (4096.0 / (2.0 * crate::math::consts::PI)) / (256.0 * 885.0);
    /// The XL-330's PWM register count for duty 1 (its default PWM limit).
    pub const XL330_PWM_FULL_SCALE: Real = 885.0;

    /// Validated constructor.
    pub fn new(kp: Real, error_gain: Real, max_duty: Real) -> Result<Self, ParamError> {
        positive("kp", kp, "> 0 (firmware units)")?;
        positive("error_gain", error_gain, "> 0")?;
        positive("max_duty", max_duty, "> 0")?;
        Ok(Self { kp, error_gain, max_duty })
    }

    /// An XL-330 with the register gain `kp` (BAM's error gain, duty limit 1).
    pub fn xl330(kp: Real) -> Result<Self, ParamError> {
        Self::new(kp, Self::XL330_ERROR_GAIN, 1.0)
    }

    /// `duty = clip(k_p g_e (q_goal − q), ±d_max)` for the goal and measured angles \[rad\].
    #[inline]
    pub fn duty(&self, goal: Real, q: Real) -> Real {
        ((goal - q) * self.kp * self.error_gain).clamp(-self.max_duty, self.max_duty)
    }

    /// The angle the firmware's loop sees, `q + τ q̇` \[rad\], when its position sample leads the
    /// modelled angle `q` \[rad\] (speed `dq` \[rad/s\]) by `lead` = `τ` \[s\] (module docs; a negative
    /// `τ` is a lag, to first order). Exactly `q` when `τ = 0`.
    #[inline]
    pub fn seen_position(q: Real, dq: Real, lead: Real) -> Real {
        if lead == 0.0 { q } else { q + lead * dq }
    }

    /// The winding voltage `duty · V_in` \[V\] for the supply `v_in` \[V\], or `None` when
    /// `torque_enable` is false (bridge open).
    #[inline]
    pub fn voltage(&self, goal: Real, q: Real, v_in: Real, torque_enable: bool) -> Option<Real> {
        torque_enable.then(|| v_in * self.duty(goal, q))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proportional_then_saturated() {
        let f = ServoFirmware::xl330(800.0).unwrap();
        // 1 count of error (2π/4096 rad) at kp = 256 gives 1/885 duty: the register convention.
        let one_count = 2.0 * crate::math::consts::PI / 4096.0;
        let g = ServoFirmware::xl330(256.0).unwrap();
        assert!((g.duty(one_count, 0.0) - 1.0 / 885.0).abs() < 1e-15);
        assert_eq!(f.duty(1.0, 0.0), 1.0);
        assert_eq!(f.duty(-1.0, 0.0), -1.0);
        assert_eq!(f.voltage(1.0, 0.0, 7.4, true), Some(7.4));
        assert_eq!(f.voltage(1.0, 0.0, 7.4, false), None);
        assert!(ServoFirmware::xl330(0.0).is_err());
        // The seen angle: q itself without a lead, extrapolated along q̇ with one.
        assert_eq!(ServoFirmware::seen_position(0.25, 3.0, 0.0), 0.25);
        assert!((ServoFirmware::seen_position(0.25, 3.0, 0.002) - 0.256).abs() < 1e-6);
    }
}
