//! # Servo replay scenario (TOML)
//!
//! The plain data a user writes to replay a servo log (`scenarios/servo/*.toml`); `build()` turns
//! it into a [`ServoModel`]. Kept apart from [`crate::scenario`] for now: it should join that
//! schema later as one more plant kind (`[plant] kind = "servo_bench"` with these tables).
//!
//! ```toml
//! [motor]      # DcMotor: k_t [N m/A], R [ohm], armature [kg m^2], gear_ratio (default 1)
//! [firmware]   # error_gain (default: the XL-330's), max_duty (default 1)
//! [friction]   # kind = "m1" | "m6" and BAM's parameter names
//! [bench]      # q_offset [rad] (BAM's), dt [s] (grid and integration step, default 0.005)
//! ```
use dzlab_core::ParamError;
use dzlab_core::actuator::{CoulombViscousBudget, DcMotor, FrictionBudgetModel, ServoFirmware, StribeckLoadBudget};
use schemars::JsonSchema;
use serde::Deserialize;

use crate::servo_replay::ServoModel;

/// A servo replay scenario.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ServoScenario {
    /// Its DC motor.
    pub motor: MotorSpec,
    /// Its firmware loop's conventions (the gain `kp` comes from the log). Absent: every key's
    /// default (the XL-330's).
    #[serde(default)]
    pub firmware: FirmwareSpec,
    /// Its friction budget.
    pub friction: FrictionSpec,
    /// The bench. Absent: every key's default.
    #[serde(default)]
    pub bench: BenchSpec,
}

/// `[motor]`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MotorSpec {
    /// Torque constant `k_t` \[N·m/A\] > 0.
    pub k_t: f64,
    /// Winding resistance `R` \[Ω\] > 0.
    #[serde(rename = "R")]
    pub resistance: f64,
    /// Armature \[kg·m²\] ≥ 0.
    pub armature: f64,
    /// Gear ratio \[-\] > 0 (1: output-side `k_t` and armature, as BAM's); default 1.
    #[serde(default = "one")]
    pub gear_ratio: f64,
}

/// `[firmware]`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FirmwareSpec {
    /// Error gain `g_e` \[duty/rad per firmware unit of `kp`\] > 0; default the XL-330's,
    /// `(4096 / 2π) / (256 · 885)` ([`ServoFirmware::XL330_ERROR_GAIN`]).
    #[serde(default = "xl330_gain")]
    pub error_gain: f64,
    /// Duty limit \[fraction of full PWM\] > 0; default 1.
    #[serde(default = "one")]
    pub max_duty: f64,
}

impl Default for FirmwareSpec {
    fn default() -> Self {
        Self { error_gain: xl330_gain(), max_duty: 1.0 }
    }
}

/// `[bench]`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BenchSpec {
    /// BAM's `q_offset` \[rad\] (finite); default 0.
    #[serde(default)]
    pub q_offset: f64,
    /// Resampling grid and integration step \[s\] > 0; default 0.005.
    #[serde(default = "five_ms")]
    pub dt: f64,
}

impl Default for BenchSpec {
    fn default() -> Self {
        Self { q_offset: 0.0, dt: five_ms() }
    }
}

/// `[friction]`, with BAM's parameter names.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(tag = "kind", deny_unknown_fields)]
#[schemars(rename = "ServoFrictionSpec")]
pub enum FrictionSpec {
    /// Coulomb + viscous.
    #[serde(rename = "m1")]
    M1 {
        /// Coulomb level \[N·m\] ≥ 0.
        friction_base: f64,
        /// Viscous coefficient \[N·m·s/rad\] ≥ 0.
        friction_viscous: f64,
    },
    /// Stribeck, directional load-dependent, quadratic.
    #[serde(rename = "m6")]
    M6 {
        /// Coulomb level \[N·m\] ≥ 0.
        friction_base: f64,
        /// Stribeck level above the Coulomb one \[N·m\] ≥ 0.
        friction_stribeck: f64,
        /// `K_m`, load dependence from the motor side \[-\] ≥ 0.
        load_friction_motor: f64,
        /// `K_e`, load dependence from the external side \[-\] ≥ 0.
        load_friction_external: f64,
        /// `K_ms`, Stribeck load dependence, motor side \[-\] ≥ 0.
        load_friction_motor_stribeck: f64,
        /// `K_es`, Stribeck load dependence, external side \[-\] ≥ 0.
        load_friction_external_stribeck: f64,
        /// `Q_m`, quadratic load dependence, motor side \[1/(N·m)\] ≥ 0.
        load_friction_motor_quad: f64,
        /// `Q_e`, quadratic load dependence, external side \[1/(N·m)\] ≥ 0.
        load_friction_external_quad: f64,
        /// Stribeck speed \[rad/s\] > 0.
        dtheta_stribeck: f64,
        /// Stribeck exponent \[-\] > 0.
        alpha: f64,
        /// Viscous coefficient \[N·m·s/rad\] ≥ 0.
        friction_viscous: f64,
    },
}

fn one() -> f64 {
    1.0
}
fn five_ms() -> f64 {
    0.005
}
fn xl330_gain() -> f64 {
    ServoFirmware::XL330_ERROR_GAIN
}

impl ServoScenario {
    /// Parses the TOML text.
    pub fn parse(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }

    /// The validated model and the grid step \[s\].
    pub fn build(&self) -> Result<(ServoModel, f64), ParamError> {
        let m = &self.motor;
        let motor = DcMotor::new(m.k_t, m.resistance, m.armature, m.gear_ratio)?;
        ServoFirmware::new(1.0, self.firmware.error_gain, self.firmware.max_duty)?;
        let friction = match self.friction {
            FrictionSpec::M1 { friction_base, friction_viscous } => {
                FrictionBudgetModel::CoulombViscous(CoulombViscousBudget::new(friction_base, friction_viscous)?)
            }
            FrictionSpec::M6 {
                friction_base,
                friction_stribeck,
                load_friction_motor,
                load_friction_external,
                load_friction_motor_stribeck,
                load_friction_external_stribeck,
                load_friction_motor_quad,
                load_friction_external_quad,
                dtheta_stribeck,
                alpha,
                friction_viscous,
            } => {
                let b = StribeckLoadBudget {
                    base: friction_base,
                    stribeck: friction_stribeck,
                    load_motor: load_friction_motor,
                    load_external: load_friction_external,
                    load_motor_stribeck: load_friction_motor_stribeck,
                    load_external_stribeck: load_friction_external_stribeck,
                    quad_motor: load_friction_motor_quad,
                    quad_external: load_friction_external_quad,
                    stribeck_speed: dtheta_stribeck,
                    alpha,
                    viscous: friction_viscous,
                };
                b.validate()?;
                FrictionBudgetModel::StribeckLoad(b)
            }
        };
        dzlab_core::error::finite("q_offset", self.bench.q_offset)?;
        dzlab_core::error::positive("dt", self.bench.dt, "> 0 (s)")?;
        let model = ServoModel {
            motor,
            error_gain: self.firmware.error_gain,
            max_duty: self.firmware.max_duty,
            friction,
            q_offset: self.bench.q_offset,
        };
        Ok((model, self.bench.dt))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_scenarios_are_bams_parameters() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/servo/");
        for (f, want) in [("xl330_m1.toml", ServoModel::bam_xl330_m1()), ("xl330_m6.toml", ServoModel::bam_xl330_m6())]
        {
            let text = std::fs::read_to_string(format!("{root}{f}")).unwrap();
            let (got, dt) = ServoScenario::parse(&text).unwrap().build().unwrap();
            assert_eq!((got, dt), (want, 0.005), "{f}");
        }
    }
}
