//! # Servo replay scenario (TOML)
//!
//! The plain data a user writes to replay a servo log (`scenarios/servo/*.toml`); `build()` turns
//! it into a [`ServoModel`]. Kept apart from [`crate::scenario`] for now: it should join that
//! schema later as one more plant kind (`[plant] kind = "servo_bench"` with these tables).
//!
//! ```toml
//! [motor]      # DcMotor: k_t [N m/A], R [ohm], armature [kg m^2], gear_ratio (default 1),
//!              # current_limit [A] (optional, default none: BAM's model),
//!              # resistance_temp_coeff [1/K] (default 0: constant R, BAM's),
//!              # reference_temperature [°C] (where R holds, default 25)
//! [firmware]   # error_gain (default: the XL-330's), max_duty (default 1),
//!              # supply = "nominal" (the log's vin, BAM's; default) | "input_volts" (measured),
//!              # position_lead [s] (default 0), goal_delay [s] (default 0)
//! [friction]   # kind = "m1" | "m6" and BAM's parameter names, or "lugre": M6's names plus
//!              # sigma_0 [N m/rad], sigma_1 [N m s/rad] (a bristle state over M6's curve)
//! [friction_off] # optional, as [friction]: the budget while torque_enable = false (default:
//!              # [friction] in both states, BAM's)
//! [static_friction] # optional: base [N m], load_motor, load_external (each default 0): the
//!              # breakaway excess while the joint is stuck (default: none, BAM's)
//! [bench]      # q_offset [rad] (BAM's), dt [s] (grid step, default 0.005),
//!              # gravity_scale (factor on the log's m g l, default 1),
//!              # substeps (integration steps per grid step, default 1: BAM's)
//! [fit]        # only for `dzlab fit`: which parameters are free, their bounds, the optimiser
//! ```
//!
//! ## `[fit]` (every field required)
//! ```toml
//! [fit]
//! seed = 1                       # CMA-ES seed (same seed, same logs: same bytes)
//! generations = 300              # CMA-ES generations at most (1 ..= 100000)
//! population = 0                 # λ; 0 = 4 + ⌊3 ln n⌋ for n free parameters (else 4 ..= 1000)
//! sigma = 0.25                   # initial step, as a fraction of each bound's width, (0, 1]
//! restarts = 1                   # independent CMA-ES runs from the start (1 ..= 64), best kept
//! start = "least_squares"        # "scenario" (the stated values) | "least_squares" (see servo_fit)
//! leave_one_out_generations = 60 # 0 = no leave-one-log-out refits (0 ..= 100000)
//! [fit.free]                     # "table.field" = [lower, upper], the stated value inside
//! "motor.k_t" = [0.1, 3.0]
//! ```
//! A free parameter's bounds must be finite, lower < upper, inside the parameter's own allowed
//! range (e.g. `> 0` for `motor.R`) and hold its stated value; [`FitSpec::check`] says which
//! field breaks which rule. The names are [`ServoScenario::parameters`].
use dzlab_core::ParamError;
use schemars::JsonSchema;
use std::collections::BTreeMap;
use std::fmt;

use dzlab_core::actuator::{
    CoulombViscousBudget, DcMotor, FrictionBudgetModel, LuGre, ServoFirmware, StaticFriction, StribeckLoadBudget,
};
use serde::{Deserialize, Serialize};

use crate::servo_replay::{ServoModel, Supply};

/// A servo replay scenario.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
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
    /// Its friction budget while the motor is off (`torque_enable = false`: the bridge open, the
    /// gearbox backdriven by the load alone), kind `m1` or `m6`. Absent: `[friction]` in
    /// both states (BAM's model). Not BAM's: a named option (docs/guide/identification.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_off: Option<FrictionSpec>,
    /// A static (breakaway) friction while the joint is stuck, on top of the budget in force.
    /// Absent: none (BAM's model, no stuck state). Not BAM's: a named option
    /// (docs/guide/identification.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub static_friction: Option<StaticFrictionSpec>,
    /// The bench. Absent: every key's default.
    #[serde(default)]
    pub bench: BenchSpec,
    /// What `dzlab fit` frees (ignored by `dzlab replay`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<FitSpec>,
}

/// `[motor]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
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
    /// Winding current limit \[A\], > 0; absent: none (BAM's model).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub current_limit: Option<f64>,
    /// Temperature coefficient `α` of `R` \[1/K\], in \[0, 0.01\] (copper ≈ 0.0039): the
    /// resistance at the log's temperature `T` is `R (1 + α (T − T_ref))`; default 0 (constant `R`,
    /// BAM's).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub resistance_temp_coeff: f64,
    /// `T_ref` \[°C\], in \[−40, 125\]: the temperature at which `R` holds; default 25.
    #[serde(default = "t25", skip_serializing_if = "is_t25")]
    pub reference_temperature: f64,
}

/// `[firmware]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FirmwareSpec {
    /// Error gain `g_e` \[duty/rad per firmware unit of `kp`\] > 0; default the XL-330's,
    /// `(4096 / 2π) / (256 · 885)` ([`ServoFirmware::XL330_ERROR_GAIN`]).
    #[serde(default = "xl330_gain")]
    pub error_gain: f64,
    /// Duty limit \[fraction of full PWM\] > 0; default 1.
    #[serde(default = "one")]
    pub max_duty: f64,
    /// Supply voltage source.
    #[serde(default)]
    pub supply: SupplySpec,
    /// Lead `τ` \[s\] of the angle the loop sees, `q + τ q̇` (the logged PWM matches `τ ≈ 2–3 ms`
    /// on the XL-330 logs), in \[−0.05, 0.05\]; default 0 (BAM's law).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub position_lead: f64,
    /// Delay `τ_g` \[s\] of the goal the loop acts on (linear between grid samples), in
    /// \[0, 0.1\]; default 0 (BAM's).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub goal_delay: f64,
}

impl Default for FirmwareSpec {
    fn default() -> Self {
        Self {
            error_gain: xl330_gain(),
            max_duty: 1.0,
            supply: SupplySpec::Nominal,
            position_lead: 0.0,
            goal_delay: 0.0,
        }
    }
}

/// `[static_friction]`: the breakaway excess `Δτ_st = base + |load_external · τ_e − load_motor · τ_m|`
/// added to the friction budget while the joint is stuck (its speed exactly 0; a step the budget
/// stops ends stuck), so a stuck joint breaks away only when the drive exceeds the kinetic budget
/// at rest plus this excess; moving, the kinetic budget alone acts
/// ([`dzlab_core::actuator::StaticFriction`]).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StaticFrictionSpec {
    /// `F_st` \[N·m\] ≥ 0; default 0.
    #[serde(default)]
    pub base: f64,
    /// `K_st,m` \[-\] ≥ 0, per N·m of motor torque; default 0.
    #[serde(default)]
    pub load_motor: f64,
    /// `K_st,e` \[-\] ≥ 0, per N·m of external (gravity) torque; default 0.
    #[serde(default)]
    pub load_external: f64,
}

/// `[firmware] supply`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize, JsonSchema)]
pub enum SupplySpec {
    /// The log's nominal `vin` (BAM's replay).
    #[default]
    #[serde(rename = "nominal")]
    Nominal,
    /// The log's measured `input_volts`.
    #[serde(rename = "input_volts")]
    InputVolts,
}

/// `[fit] start`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, JsonSchema)]
pub enum FitStart {
    /// CMA-ES starts at the scenario's stated values.
    #[serde(rename = "scenario")]
    Scenario,
    /// At the linear least-squares estimate of the parameters it covers (`crate::servo_fit`),
    /// the stated values for the others.
    #[serde(rename = "least_squares")]
    LeastSquares,
}

/// `[fit]`: which parameters `dzlab fit` frees, their bounds, and the optimiser's settings
/// (every field required).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FitSpec {
    /// CMA-ES seed (same seed, same logs: same bytes).
    pub seed: u64,
    /// Most CMA-ES generations, 1 ..= 100000.
    pub generations: usize,
    /// Population λ, 4 ..= 1000 (0: the default `4 + ⌊3 ln n⌋` for `n` free parameters).
    pub population: usize,
    /// Initial step as a fraction of each bound's width, in (0, 1].
    pub sigma: f64,
    /// Independent CMA-ES runs (seeds `seed + r·2³²`), 1 ..= 64; the best on the fit logs kept.
    pub restarts: usize,
    /// Where CMA-ES starts: `"scenario"` (the stated values) or `"least_squares"`.
    pub start: FitStart,
    /// Generations of each warm-started leave-one-log-out refit, 0 ..= 100000 (0: none).
    pub leave_one_out_generations: usize,
    /// Free parameters: `"table.field"` → `[lower, upper]` (in the parameter's unit; finite,
    /// lower < upper, inside the parameter's own range, holding its stated value).
    #[schemars(schema_with = "free_schema")]
    pub free: BTreeMap<String, [f64; 2]>,
}

/// The fittable parameters of every servo scenario (names as `[fit.free]` keys).
const COMMON_PARAMETERS: [(&str, Domain); 13] = [
    ("motor.k_t", Domain::Positive),
    ("motor.R", Domain::Positive),
    ("motor.armature", Domain::NonNegative),
    ("motor.gear_ratio", Domain::Positive),
    ("motor.current_limit", Domain::Positive),
    ("firmware.error_gain", Domain::Positive),
    ("firmware.max_duty", Domain::Positive),
    ("bench.q_offset", Domain::Finite),
    ("bench.gravity_scale", Domain::Positive),
    ("firmware.position_lead", Domain::Finite),
    ("firmware.goal_delay", Domain::NonNegative),
    ("motor.resistance_temp_coeff", Domain::NonNegative),
    ("motor.reference_temperature", Domain::Finite),
];

/// The fittable parameters of an M1 friction table (`[friction]` or `[friction_off]`, the
/// prefix), each with its domain.
macro_rules! m1_parameters {
    ($table:literal) => {
        [
            (concat!($table, ".friction_base"), Domain::NonNegative),
            (concat!($table, ".friction_viscous"), Domain::NonNegative),
        ]
    };
}

/// The fittable parameters of an M6 friction table (`[friction]` or `[friction_off]`).
macro_rules! m6_parameters {
    ($table:literal) => {
        [
            (concat!($table, ".friction_base"), Domain::NonNegative),
            (concat!($table, ".friction_stribeck"), Domain::NonNegative),
            (concat!($table, ".load_friction_motor"), Domain::NonNegative),
            (concat!($table, ".load_friction_external"), Domain::NonNegative),
            (concat!($table, ".load_friction_motor_stribeck"), Domain::NonNegative),
            (concat!($table, ".load_friction_external_stribeck"), Domain::NonNegative),
            (concat!($table, ".load_friction_motor_quad"), Domain::NonNegative),
            (concat!($table, ".load_friction_external_quad"), Domain::NonNegative),
            (concat!($table, ".dtheta_stribeck"), Domain::Positive),
            (concat!($table, ".alpha"), Domain::Positive),
            (concat!($table, ".friction_viscous"), Domain::NonNegative),
        ]
    };
}

/// The fittable parameters of `[friction] kind = "lugre"` beyond M6's.
const LUGRE_PARAMETERS: [(&str, Domain); 2] =
    [("friction.sigma_0", Domain::Positive), ("friction.sigma_1", Domain::NonNegative)];

/// The fittable parameters of `[friction] kind = "m1"`.
const M1_PARAMETERS: [(&str, Domain); 2] = m1_parameters!("friction");

/// The fittable parameters of `[friction] kind = "m6"`.
const M6_PARAMETERS: [(&str, Domain); 11] = m6_parameters!("friction");

/// The fittable parameters of `[friction_off] kind = "m1"`.
const M1_OFF_PARAMETERS: [(&str, Domain); 2] = m1_parameters!("friction_off");

/// The fittable parameters of `[friction_off] kind = "m6"`.
const M6_OFF_PARAMETERS: [(&str, Domain); 11] = m6_parameters!("friction_off");

/// The fittable parameters of `[static_friction]`.
const STATIC_PARAMETERS: [(&str, Domain); 3] = [
    ("static_friction.base", Domain::NonNegative),
    ("static_friction.load_motor", Domain::NonNegative),
    ("static_friction.load_external", Domain::NonNegative),
];

/// JSON Schema of `[fit.free]`: keys are the fittable parameters' names (of any friction kind;
/// the loader checks the file's own kind), values `[lower, upper]`.
fn free_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
    let mut names: Vec<&str> = COMMON_PARAMETERS
        .iter()
        .chain(&M1_PARAMETERS)
        .chain(&M6_PARAMETERS)
        .chain(&M1_OFF_PARAMETERS)
        .chain(&M6_OFF_PARAMETERS)
        .chain(&STATIC_PARAMETERS)
        .chain(&LUGRE_PARAMETERS)
        .map(|(n, _)| *n)
        .collect();
    names.sort_unstable();
    names.dedup();
    schemars::json_schema!({
        "type": "object",
        "propertyNames": { "enum": names },
        "additionalProperties": {
            "type": "array",
            "items": { "type": "number" },
            "minItems": 2,
            "maxItems": 2
        }
    })
}

/// A parameter's own allowed range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Domain {
    /// `> 0`.
    Positive,
    /// `>= 0`.
    NonNegative,
    /// Any finite number.
    Finite,
}

impl Domain {
    fn holds(self, x: f64) -> bool {
        x.is_finite()
            && match self {
                Self::Positive => x > 0.0,
                Self::NonNegative => x >= 0.0,
                Self::Finite => true,
            }
    }

    fn describe(self) -> &'static str {
        match self {
            Self::Positive => "> 0",
            Self::NonNegative => ">= 0",
            Self::Finite => "finite",
        }
    }
}

/// A `[fit]` table refused: `[fit] `field`: problem` (the caller adds the file).
#[derive(Debug, Clone, PartialEq)]
pub struct FitSpecError {
    /// The field, e.g. `free."motor.k_t"` or `sigma`.
    pub field: String,
    /// What is wrong, with the allowed range.
    pub problem: String,
}

impl fmt::Display for FitSpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[fit] `{}`: {}", self.field, self.problem)
    }
}

impl std::error::Error for FitSpecError {}

impl FitSpec {
    /// Checks the table against the scenario `sc` it belongs to (module docs); returns the free
    /// parameters in order with their bounds.
    pub fn check(&self, sc: &ServoScenario) -> Result<Vec<(String, f64, f64)>, FitSpecError> {
        let bad = |field: &str, problem: String| FitSpecError { field: field.to_string(), problem };
        if !(1..=100_000).contains(&self.generations) {
            return Err(bad("generations", format!("{}: allowed 1 ..= 100000", self.generations)));
        }
        if self.population != 0 && !(4..=1000).contains(&self.population) {
            return Err(bad("population", format!("{}: allowed 0 (default) or 4 ..= 1000", self.population)));
        }
        if !(self.sigma > 0.0 && self.sigma <= 1.0) {
            return Err(bad("sigma", format!("{}: allowed (0, 1] (a fraction of each bound's width)", self.sigma)));
        }
        if !(1..=64).contains(&self.restarts) {
            return Err(bad("restarts", format!("{}: allowed 1 ..= 64", self.restarts)));
        }
        if self.leave_one_out_generations > 100_000 {
            return Err(bad(
                "leave_one_out_generations",
                format!("{}: allowed 0 ..= 100000", self.leave_one_out_generations),
            ));
        }
        if self.free.is_empty() {
            return Err(bad(
                "free",
                "no free parameter: name at least one (`\"table.field\" = [lower, upper]`)".into(),
            ));
        }
        let known = sc.parameters();
        let mut out = Vec::with_capacity(self.free.len());
        for (name, &[lo, hi]) in &self.free {
            let field = format!("free.\"{name}\"");
            let Some(&(_, domain)) = known.iter().find(|(n, _)| n == name) else {
                let names: Vec<&str> = known.iter().map(|(n, _)| *n).collect();
                return Err(bad(&field, format!("unknown parameter; allowed: {}", names.join(", "))));
            };
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(bad(&field, format!("[{lo}, {hi}]: need finite bounds with lower < upper")));
            }
            if !(domain.holds(lo) && domain.holds(hi)) {
                return Err(bad(&field, format!("[{lo}, {hi}]: both bounds must be {}", domain.describe())));
            }
            let Some(v) = sc.param(name) else {
                return Err(bad(
                    &field,
                    format!("not stated in the scenario: state its starting value in [{lo}, {hi}]"),
                ));
            };
            if !(lo..=hi).contains(&v) {
                return Err(bad(&field, format!("stated value {v} is outside its bounds [{lo}, {hi}]")));
            }
            out.push((name.clone(), lo, hi));
        }
        Ok(out)
    }
}

/// `[bench]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BenchSpec {
    /// BAM's `q_offset` \[rad\] (finite); default 0.
    #[serde(default)]
    pub q_offset: f64,
    /// Resampling grid and integration step \[s\] > 0; default 0.005.
    #[serde(default = "five_ms")]
    pub dt: f64,
    /// Factor on the log's gravity torque `m g l`, > 0 (default 1: BAM's).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub gravity_scale: f64,
    /// Integration steps per grid step, 1 ..= 100 (the firmware's duty recomputed at each from the
    /// simulated state, goal and supply held); default 1 (BAM's).
    #[serde(default = "one_step", skip_serializing_if = "is_one_step")]
    pub substeps: usize,
}

impl Default for BenchSpec {
    fn default() -> Self {
        Self { q_offset: 0.0, dt: five_ms(), gravity_scale: 1.0, substeps: 1 }
    }
}

fn is_one(x: &f64) -> bool {
    *x == 1.0
}
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}
fn t25() -> f64 {
    25.0
}
fn is_t25(x: &f64) -> bool {
    *x == 25.0
}
fn one_step() -> usize {
    1
}
fn is_one_step(x: &usize) -> bool {
    *x == 1
}

/// `[friction]`, with BAM's parameter names.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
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
    /// LuGre (Canudas de Wit et al. 1995): a bristle state `z` with `ż = v − σ₀|v| z / g`,
    /// `F = σ₀ z + σ₁ ż + σ₂ v`, whose curve `g` is M6's budget without its viscous part and
    /// `σ₂` M6's viscous coefficient ([`dzlab_core::actuator::lugre`]). Not BAM's; only in
    /// `[friction]`, without `[static_friction]`.
    #[serde(rename = "lugre")]
    LuGre {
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
        /// Viscous coefficient `σ₂` \[N·m·s/rad\] ≥ 0.
        friction_viscous: f64,
        /// Bristle stiffness `σ₀` \[N·m/rad\] > 0.
        sigma_0: f64,
        /// Bristle damping `σ₁` \[N·m·s/rad\] ≥ 0.
        sigma_1: f64,
    },
}

impl FrictionSpec {
    /// The validated budget.
    pub fn build(&self) -> Result<FrictionBudgetModel, ParamError> {
        Ok(match *self {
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
            FrictionSpec::LuGre {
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
                sigma_0,
                sigma_1,
            } => {
                let curve = StribeckLoadBudget {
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
                let l = LuGre { curve, sigma0: sigma_0, sigma1: sigma_1 };
                l.validate()?;
                FrictionBudgetModel::LuGre(l)
            }
        })
    }

    /// The coefficient named `field` (BAM's name, without the table).
    fn field_mut(&mut self, field: &str) -> Option<&mut f64> {
        Some(match self {
            FrictionSpec::M1 { friction_base, friction_viscous } => match field {
                "friction_base" => friction_base,
                "friction_viscous" => friction_viscous,
                _ => return None,
            },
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
            } => match field {
                "friction_base" => friction_base,
                "friction_stribeck" => friction_stribeck,
                "load_friction_motor" => load_friction_motor,
                "load_friction_external" => load_friction_external,
                "load_friction_motor_stribeck" => load_friction_motor_stribeck,
                "load_friction_external_stribeck" => load_friction_external_stribeck,
                "load_friction_motor_quad" => load_friction_motor_quad,
                "load_friction_external_quad" => load_friction_external_quad,
                "dtheta_stribeck" => dtheta_stribeck,
                "alpha" => alpha,
                "friction_viscous" => friction_viscous,
                _ => return None,
            },
            FrictionSpec::LuGre {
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
                sigma_0,
                sigma_1,
            } => match field {
                "friction_base" => friction_base,
                "friction_stribeck" => friction_stribeck,
                "load_friction_motor" => load_friction_motor,
                "load_friction_external" => load_friction_external,
                "load_friction_motor_stribeck" => load_friction_motor_stribeck,
                "load_friction_external_stribeck" => load_friction_external_stribeck,
                "load_friction_motor_quad" => load_friction_motor_quad,
                "load_friction_external_quad" => load_friction_external_quad,
                "dtheta_stribeck" => dtheta_stribeck,
                "alpha" => alpha,
                "friction_viscous" => friction_viscous,
                "sigma_0" => sigma_0,
                "sigma_1" => sigma_1,
                _ => return None,
            },
        })
    }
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
    /// The parameters `[fit.free]` may name, with their allowed ranges, for this friction kind.
    pub fn parameters(&self) -> Vec<(&'static str, Domain)> {
        let mut v = COMMON_PARAMETERS.to_vec();
        v.extend_from_slice(match self.friction {
            FrictionSpec::M1 { .. } => &M1_PARAMETERS,
            FrictionSpec::M6 { .. } | FrictionSpec::LuGre { .. } => &M6_PARAMETERS,
        });
        if matches!(self.friction, FrictionSpec::LuGre { .. }) {
            v.extend_from_slice(&LUGRE_PARAMETERS);
        }
        v.extend_from_slice(match self.friction_off {
            None | Some(FrictionSpec::LuGre { .. }) => &[],
            Some(FrictionSpec::M1 { .. }) => &M1_OFF_PARAMETERS[..],
            Some(FrictionSpec::M6 { .. }) => &M6_OFF_PARAMETERS[..],
        });
        if self.static_friction.is_some() {
            v.extend_from_slice(&STATIC_PARAMETERS);
        }
        v
    }

    /// The value of the parameter `name` (one of [`ServoScenario::parameters`]).
    pub fn param(&self, name: &str) -> Option<f64> {
        self.clone().param_mut(name).map(|x| *x)
    }

    /// Sets the parameter `name`; false if there is none of that name.
    pub fn set_param(&mut self, name: &str, value: f64) -> bool {
        match self.param_mut(name) {
            Some(x) => {
                *x = value;
                true
            }
            None => false,
        }
    }

    fn param_mut(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "motor.k_t" => &mut self.motor.k_t,
            "motor.R" => &mut self.motor.resistance,
            "motor.armature" => &mut self.motor.armature,
            "motor.gear_ratio" => &mut self.motor.gear_ratio,
            "motor.current_limit" => self.motor.current_limit.as_mut()?,
            "firmware.error_gain" => &mut self.firmware.error_gain,
            "firmware.max_duty" => &mut self.firmware.max_duty,
            "bench.q_offset" => &mut self.bench.q_offset,
            "bench.gravity_scale" => &mut self.bench.gravity_scale,
            "firmware.position_lead" => &mut self.firmware.position_lead,
            "firmware.goal_delay" => &mut self.firmware.goal_delay,
            "motor.resistance_temp_coeff" => &mut self.motor.resistance_temp_coeff,
            "motor.reference_temperature" => &mut self.motor.reference_temperature,
            "static_friction.base" => &mut self.static_friction.as_mut()?.base,
            "static_friction.load_motor" => &mut self.static_friction.as_mut()?.load_motor,
            "static_friction.load_external" => &mut self.static_friction.as_mut()?.load_external,
            _ => {
                if let Some(field) = name.strip_prefix("friction.") {
                    self.friction.field_mut(field)?
                } else {
                    self.friction_off.as_mut()?.field_mut(name.strip_prefix("friction_off.")?)?
                }
            }
        })
    }

    /// The friction kind's name (`"m1"`, `"m6"`, `"lugre"`).
    pub fn friction_kind(&self) -> &'static str {
        match self.friction {
            FrictionSpec::M1 { .. } => "m1",
            FrictionSpec::M6 { .. } => "m6",
            FrictionSpec::LuGre { .. } => "lugre",
        }
    }

    /// What the model's friction is, as `fit.json` and `kinds.json` name it: the `[friction]`
    /// kind ([`ServoScenario::friction_kind`]), then `+off_KIND` with a `[friction_off]` budget
    /// and `+static` with a `[static_friction]` table (e.g. `"m6+static"`).
    pub fn fitted_kind(&self) -> String {
        let mut k = self.friction_kind().to_string();
        if let Some(off) = &self.friction_off {
            let off = ServoScenario { friction: off.clone(), ..self.clone() };
            k.push_str(&format!("+off_{}", off.friction_kind()));
        }
        if self.static_friction.is_some() {
            k.push_str("+static");
        }
        k
    }

    /// The scenario as TOML (what `dzlab fit` writes; parses back to the same values).
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    /// Parses the TOML text.
    pub fn parse(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }

    /// The validated model and the grid step \[s\].
    pub fn build(&self) -> Result<(ServoModel, f64), ParamError> {
        let m = &self.motor;
        let motor = DcMotor::new(m.k_t, m.resistance, m.armature, m.gear_ratio)?;
        ServoFirmware::new(1.0, self.firmware.error_gain, self.firmware.max_duty)?;
        let friction = self.friction.build()?;
        // An off-state budget's refusal names its own table's field (`friction_off.alpha`).
        let friction_off = match &self.friction_off {
            None => None,
            Some(f) => Some(f.build().map_err(|e| {
                let off = M6_OFF_PARAMETERS
                    .iter()
                    .map(|(n, _)| *n)
                    .find(|n| n.strip_prefix("friction_off.") == Some(e.field));
                let mut e = e;
                e.field = off.unwrap_or(e.field);
                e
            })?),
        };
        // LuGre's bristle state is integrated by its own step, which has no off-state budget and
        // no stuck state: refused rather than ignored.
        if matches!(self.friction_off, Some(FrictionSpec::LuGre { .. })) {
            return Err(ParamError::new(
                "friction_off.kind",
                f64::NAN,
                "\"m1\" or \"m6\" (\"lugre\" only in [friction])",
            ));
        }
        if matches!(friction, FrictionBudgetModel::LuGre(_)) && self.static_friction.is_some() {
            return Err(ParamError::new("static_friction", f64::NAN, "absent with [friction] kind = \"lugre\""));
        }
        let static_friction = match &self.static_friction {
            None => StaticFriction::NONE,
            Some(s) => {
                let s = StaticFriction { base: s.base, load_motor: s.load_motor, load_external: s.load_external };
                s.validate()?;
                s
            }
        };
        if let Some(i) = m.current_limit {
            dzlab_core::error::positive("current_limit", i, "> 0 (A)")?;
        }
        dzlab_core::error::finite("q_offset", self.bench.q_offset)?;
        dzlab_core::error::positive("dt", self.bench.dt, "> 0 (s)")?;
        dzlab_core::error::positive("gravity_scale", self.bench.gravity_scale, "> 0")?;
        let within = |name: &'static str, x: f64, lo: f64, hi: f64, range: &'static str| {
            if x.is_finite() && (lo..=hi).contains(&x) { Ok(()) } else { Err(ParamError::new(name, x, range)) }
        };
        within("position_lead", self.firmware.position_lead, -0.05, 0.05, "in [-0.05, 0.05] (s)")?;
        within("goal_delay", self.firmware.goal_delay, 0.0, 0.1, "in [0, 0.1] (s)")?;
        within("resistance_temp_coeff", m.resistance_temp_coeff, 0.0, 0.01, "in [0, 0.01] (1/K)")?;
        within("reference_temperature", m.reference_temperature, -40.0, 125.0, "in [-40, 125] (degC)")?;
        within("substeps", self.bench.substeps as f64, 1.0, 100.0, "in 1 ..= 100")?;
        let model = ServoModel {
            motor,
            error_gain: self.firmware.error_gain,
            max_duty: self.firmware.max_duty,
            friction,
            friction_off,
            q_offset: self.bench.q_offset,
            supply: match self.firmware.supply {
                SupplySpec::Nominal => Supply::Nominal,
                SupplySpec::InputVolts => Supply::Measured,
            },
            gravity_scale: self.bench.gravity_scale,
            current_limit: m.current_limit.unwrap_or(f64::INFINITY),
            position_lead: self.firmware.position_lead,
            goal_delay: self.firmware.goal_delay,
            substeps: self.bench.substeps,
            resistance_temp_coeff: m.resistance_temp_coeff,
            reference_temperature: m.reference_temperature,
            static_friction,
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

    const M6_OFF: &str = r#"
[motor]
k_t = 0.366
R = 2.81
armature = 0.0018
[friction]
kind = "m6"
friction_base = 0.0048
friction_stribeck = 0.0047
load_friction_motor = 0.27
load_friction_external = 0.0
load_friction_motor_stribeck = 0.0
load_friction_external_stribeck = 0.08
load_friction_motor_quad = 0.01
load_friction_external_quad = 0.005
dtheta_stribeck = 2.9
alpha = 8.7
friction_viscous = 0.0054
[friction_off]
kind = "m1"
friction_base = 1.0
friction_viscous = 0.0
"#;

    #[test]
    fn the_off_state_budget_holds_only_while_the_bridge_is_open() {
        let sc = ServoScenario::parse(M6_OFF).unwrap();
        let (m, dt) = sc.build().unwrap();
        assert!(matches!(m.friction_off, Some(FrictionBudgetModel::CoulombViscous(_))));
        let bench = crate::servo_replay::Pendulum { mass: 0.49, length: 0.1 };
        let j = m.inertia(&bench);
        // Released at 0.5 rad with the motor off: a 1 N m budget holds it (gravity 0.23 N m).
        assert_eq!(m.step(&bench, j, dt, 0.5, 0.0, None), (0.5, 0.0));
        // Without the off-state budget ([friction] in both states, BAM's) it falls.
        let bam = ServoModel { friction_off: None, ..m };
        assert!(bam.step(&bench, j, dt, 0.5, 0.0, None).1 < 0.0);
        // With the motor on, [friction] acts: the same step as the model without friction_off.
        assert_eq!(m.step(&bench, j, dt, 0.5, 0.0, Some(1.0)), bam.step(&bench, j, dt, 0.5, 0.0, Some(1.0)));
        // Its coefficients are fittable under their own table's name.
        let names: Vec<&str> = sc.parameters().iter().map(|(n, _)| *n).collect();
        assert!(names.contains(&"friction_off.friction_base") && names.contains(&"friction_off.friction_viscous"));
        assert!(!names.contains(&"friction_off.alpha"));
        let mut sc2 = sc.clone();
        assert!(sc2.set_param("friction_off.friction_base", 0.25));
        assert_eq!(sc2.param("friction_off.friction_base"), Some(0.25));
        assert_eq!(sc2.param("friction.friction_base"), Some(0.0048));
        // The written scenario reads back the same.
        assert_eq!(ServoScenario::parse(&sc2.to_toml().unwrap()).unwrap(), sc2);
    }

    #[test]
    fn a_bad_off_state_coefficient_is_named_in_its_own_table() {
        let text = M6_OFF.replace(
            "[friction_off]\nkind = \"m1\"\nfriction_base = 1.0",
            "[friction_off]\nkind = \"m1\"\nfriction_base = -1.0",
        );
        let e = ServoScenario::parse(&text).unwrap().build().unwrap_err();
        assert_eq!((e.field, e.value), ("friction_off.friction_base", -1.0));
        // A static friction's refusal names its table.
        let text = format!("{M6_OFF}[static_friction]\nload_motor = -0.1\n");
        let e = ServoScenario::parse(&text).unwrap().build().unwrap_err();
        assert_eq!((e.field, e.value), ("static_friction.load_motor", -0.1));
        let text = format!("{M6_OFF}[static_friction]\nload_motor = 0.1\n");
        let (m, _) = ServoScenario::parse(&text).unwrap().build().unwrap();
        assert_eq!((m.static_friction.load_motor, m.static_friction.base), (0.1, 0.0));
        // A LuGre friction only in [friction], and without a stuck state.
        let lugre = "[friction]\nkind = \"lugre\"\nfriction_base = 0.0048\nfriction_stribeck = 0.0047\n\
            load_friction_motor = 0.27\nload_friction_external = 0.0\nload_friction_motor_stribeck = 0.0\n\
            load_friction_external_stribeck = 0.08\nload_friction_motor_quad = 0.01\n\
            load_friction_external_quad = 0.005\ndtheta_stribeck = 2.9\nalpha = 8.7\n\
            friction_viscous = 0.0054\nsigma_0 = 200.0\nsigma_1 = 0.5\n";
        let m6_block = &M6_OFF[M6_OFF.find("[friction]").unwrap()..M6_OFF.find("[friction_off]").unwrap()];
        let text = M6_OFF.replace(m6_block, lugre);
        let sc = ServoScenario::parse(&text).unwrap();
        assert_eq!(sc.friction_kind(), "lugre");
        let names: Vec<&str> = sc.parameters().iter().map(|(n, _)| *n).collect();
        assert!(names.contains(&"friction.sigma_0") && names.contains(&"friction.alpha"));
        let (m, _) = sc.build().unwrap();
        assert!(matches!(m.friction, FrictionBudgetModel::LuGre(l) if l.sigma0 == 200.0 && l.sigma1 == 0.5));
        let e = ServoScenario::parse(&format!("{text}[static_friction]\nbase = 0.1\n")).unwrap().build().unwrap_err();
        assert_eq!(e.field, "static_friction");
        let off = format!(
            "{}[friction_off]\n{}",
            M6_OFF.replace(&M6_OFF[M6_OFF.find("[friction_off]").unwrap()..], ""),
            &lugre["[friction]\n".len()..]
        );
        assert_eq!(ServoScenario::parse(&off).unwrap().build().unwrap_err().field, "friction_off.kind");
        let e = ServoScenario::parse(&text.replace("sigma_0 = 200.0", "sigma_0 = 0.0")).unwrap().build().unwrap_err();
        assert_eq!(e.field, "sigma_0");
        // [friction]'s own refusal keeps its name.
        let text = M6_OFF.replace("alpha = 8.7", "alpha = 0.0");
        assert_eq!(ServoScenario::parse(&text).unwrap().build().unwrap_err().field, "alpha");
    }
}
