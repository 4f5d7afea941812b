//! # Brushed DC motor behind a voltage-driven H-bridge
//!
//! Steady-state armature current (electrical time constant neglected, as BAM does):
//! `i = (u − k_e ω_m) / R`, motor torque `k_t i`, with `k_e = k_t` in SI units and the motor speed
//! `ω_m = N q̇` behind a gearbox of ratio `N`. At the joint:
//!
//! `τ_m = N k_t (u − k_t N q̇) / R`, reflected armature `N² J_m`.
//!
//! BAM (Duclusaud & Passault, "Extended friction models for the physics simulation of servo
//! actuators", 2024, eq. 2; Rhoban/bam `bam/actuator.py`, `VoltageControlledActuator`) writes the
//! same law on the output side, `τ_m = k_t u / R − k_t² q̇ / R`: its identified `k_t` and
//! `armature` already include the gearbox, i.e. they are this model with `N = 1`. With `N = 1` the
//! operations below are BAM's, in BAM's order, so a replay reproduces its floating-point results.
//!
//! Sign convention: `u > 0` drives `q` positive; back-EMF opposes `q̇`.
use crate::Real;

use crate::ParamError;
use crate::error::{non_negative, positive};

/// A DC motor with its gearbox, seen from the joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DcMotor {
    /// Torque constant `k_t` (= back-EMF constant `k_e`) \[N·m/A = V·s/rad\], motor side, > 0.
    pub k_t: Real,
    /// Armature (winding) resistance `R` \[Ω\], > 0.
    pub resistance: Real,
    /// Rotor + gearbox inertia `J_m` \[kg·m²\], motor side, ≥ 0.
    pub armature: Real,
    /// Gear ratio `N = ω_m / q̇` (1 for a direct drive, or for output-side `k_t` and `armature`).
    pub gear_ratio: Real,
}

impl DcMotor {
    /// Validated constructor.
    pub fn new(k_t: Real, resistance: Real, armature: Real, gear_ratio: Real) -> Result<Self, ParamError> {
        positive("k_t", k_t, "> 0 (N m/A)")?;
        positive("R", resistance, "> 0 (ohm)")?;
        non_negative("armature", armature, ">= 0 (kg m^2)")?;
        positive("gear_ratio", gear_ratio, "> 0")?;
        Ok(Self { k_t, resistance, armature, gear_ratio })
    }

    /// Joint torque `τ_m = N (k_t u / R − k_t² N q̇ / R)` \[N·m\] for the voltage `u` \[V\] across
    /// the winding and the joint speed `dq` \[rad/s\].
    #[inline]
    pub fn torque(&self, u: Real, dq: Real) -> Real {
        let (k_t, r) = (self.k_t, self.resistance);
        let w = self.gear_ratio * dq;
        self.gear_ratio * (k_t * u / r - k_t * k_t * w / r)
    }

    /// Joint torque with the winding current limited to `±i_max` \[A\] (a firmware or driver
    /// current limit, or a supply that cannot deliver more): `τ_m = N k_t clip((u − k_t N q̇)/R,
    /// ±i_max)` \[N·m\]. Not BAM's: its voltage-controlled XL-330 has no limit
    /// ([`DcMotor::torque`]); its current-controlled actuators clip the same way. `i_max = ∞`
    /// gives the unlimited torque up to rounding (a different operation order).
    #[inline]
    pub fn torque_current_limited(&self, u: Real, dq: Real, i_max: Real) -> Real {
        let w = self.gear_ratio * dq;
        let i = ((u - self.k_t * w) / self.resistance).clamp(-i_max, i_max);
        self.gear_ratio * self.k_t * i
    }

    /// Joint torque when the bridge may be off: `None` = open circuit (no current, so no torque
    /// and no back-EMF braking either), `Some(u)` = [`DcMotor::torque`].
    #[inline]
    pub fn torque_or_off(&self, u: Option<Real>, dq: Real) -> Real {
        match u {
            Some(u) => self.torque(u, dq),
            None => 0.0,
        }
    }

    /// The winding resistance at the winding temperature `temp` \[°C\]: `R (1 + α (T − T_ref))`
    /// \[Ω\], the linear law of a metal's resistance (copper: `α ≈ 0.0039 /K` near 20 °C; CRC
    /// Handbook of Chemistry and Physics, "Electrical resistivity of pure metals"), with `R` this
    /// motor's resistance at `t_ref` \[°C\] and `alpha` = `α` \[1/K\] ≥ 0. Exactly `R` when `α = 0`.
    /// Not BAM's (its R is one constant). The caller keeps `1 + α (T − T_ref) > 0`.
    #[inline]
    pub fn resistance_at(&self, temp: Real, alpha: Real, t_ref: Real) -> Real {
        if alpha == 0.0 { self.resistance } else { self.resistance * (1.0 + alpha * (temp - t_ref)) }
    }

    /// The armature reflected to the joint, `N² J_m` \[kg·m²\].
    #[inline]
    pub fn reflected_armature(&self) -> Real {
        self.gear_ratio * self.gear_ratio * self.armature
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stall_torque_and_back_emf() {
        let m = DcMotor::new(0.5, 2.0, 1e-3, 1.0).unwrap();
        // Stall: k_t u / R.
        assert_eq!(m.torque(4.0, 0.0), 1.0);
        // No-load speed u / k_t: zero torque.
        assert_eq!(m.torque(4.0, 8.0), 0.0);
        // Backdriven with the bridge shorted (u = 0): braking, opposing q̇.
        assert!(m.torque(0.0, 1.0) < 0.0);
        // Open circuit: nothing.
        assert_eq!(m.torque_or_off(None, 1.0), 0.0);
        // A current limit caps the stall torque at k_t i_max, both ways, and leaves small currents.
        assert_eq!(m.torque_current_limited(4.0, 0.0, 1.5), 0.75);
        assert_eq!(m.torque_current_limited(-4.0, 0.0, 1.5), -0.75);
        assert!((m.torque_current_limited(1.0, 0.0, 1.5) - m.torque(1.0, 0.0)).abs() < 1e-15);
        assert!((m.torque_current_limited(0.0, 1.0, f64::INFINITY as Real) - m.torque(0.0, 1.0)).abs() < 1e-15);
        // Resistance with temperature: R itself without a coefficient, +3.9 % at 10 K above T_ref.
        assert_eq!(m.resistance_at(40.0, 0.0, 25.0), 2.0);
        assert!((m.resistance_at(35.0, 0.0039, 25.0) - 2.078).abs() < 1e-6);
    }

    #[test]
    fn gearbox_scales_torque_by_n_and_inertia_by_n_squared() {
        let direct = DcMotor::new(0.01, 2.0, 1e-6, 1.0).unwrap();
        let geared = DcMotor::new(0.01, 2.0, 1e-6, 100.0).unwrap();
        assert!((geared.torque(4.0, 0.0) - 100.0 * direct.torque(4.0, 0.0)).abs() < 1e-12);
        // No-load joint speed falls by N.
        assert!(geared.torque(4.0, 4.0).abs() < 1e-12);
        assert!((geared.reflected_armature() - 1e-2).abs() < 1e-15);
        assert!(DcMotor::new(0.0, 2.0, 0.0, 1.0).is_err());
        assert!(DcMotor::new(0.1, 2.0, 0.0, 0.0).is_err());
    }
}
