//! The scenario file's serde types: what a file may say, with each field's unit and range on
//! its doc comment. No behaviour beyond (de)serialization lives here.
//!
//! The enums chosen by a `kind` key (`ControllerSpec`, `PlantSpec`, `ReferenceKindSpec`,
//! `DisturbanceKindSpec`, `DeadZoneSpec`) are written internally tagged (`#[serde(tag = "kind")]`,
//! also their JSON Schema) and read through an externally tagged mirror ([`super::tagged`]), so an
//! error inside such a table keeps its own line and column.

use super::controllers::ControllerSpec;
use crate::joint_limits::JointLimitMode;
use crate::urdf::{InertiaPolicy, MimicPolicy};
use dzlab_core::control::SwitchingSign;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A scenario as written in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short identifier, used in reports.
    pub name: String,
    /// Free text: what the run is and where its values come from.
    #[serde(default)]
    pub description: String,
    /// Simulated time \[s\], a whole number of control periods.
    pub duration: f64,
    /// Random seed, an integer in `0 ..= 2^64 − 1` (for noise and randomised studies; unused by
    /// deterministic runs).
    pub seed: u64,
    /// Controller period and plant step.
    pub timing: TimingSpec,
    /// The true plant.
    pub plant: PlantSpec,
    /// The true joint friction.
    pub friction: FrictionSpec,
    /// External disturbance \[N·m\]: `[[disturbance]]` sums of sines per joint (seed 000's
    /// `τ_d(t)`, on the left side of eq. 1), or one `[disturbance]` table with a `kind`
    /// ([`DisturbanceKindSpec`]) that states where it enters.
    pub disturbance: DisturbanceSpec,
    /// Reference `q_d(t)` \[rad\]: `[[reference]]` sums of sines per joint, or a `[reference]`
    /// table with `kind = "table"` (CSV) or `kind = "cartesian_line"` (differential IK).
    pub reference: ReferenceSpec,
    /// Initial state.
    pub initial: InitialSpec,
    /// Actuator per joint.
    pub actuator: Vec<ActuatorSpec>,
    /// What the controller measures of the state (encoder, velocity, delay), the same on every
    /// joint.
    pub sensor: SensorSpec,
    /// Controller.
    pub controller: ControllerSpec,
    /// Metric settings.
    pub metrics: MetricsSpec,
    /// Divergence limits.
    pub limits: LimitsSpec,
    /// How the trace is written (`[output]`, optional; absent = every sample, CSV). Recorded in
    /// the resolved scenario when it is not the default.
    #[serde(default, skip_serializing_if = "OutputSpec::is_default")]
    pub output: OutputSpec,
}

/// `[output]`: how the commands write the trace of a run (the metrics are always computed from
/// every sample).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Write every N-th control sample (rows `0, N, 2N, …` and always the last one), `N` in
    /// `1 ..= 1e9`; default 1 (every sample).
    #[serde(default = "OutputSpec::one")]
    pub trace_every: u64,
    /// `csv` (`trace.csv`, the default) or `arrow` (`trace.arrow`, Arrow IPC file format, one
    /// `Float64` column per trace column; pandas: `pd.read_feather`, polars: `pl.read_ipc`).
    #[serde(default)]
    pub format: TraceFormat,
}

/// `[output] format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TraceFormat {
    /// `trace.csv`.
    #[default]
    Csv,
    /// `trace.arrow` (Arrow IPC file).
    Arrow,
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self { trace_every: 1, format: TraceFormat::Csv }
    }
}

impl OutputSpec {
    fn one() -> u64 {
        1
    }

    /// Whether this is the default (every sample, CSV).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Rows of the trace written for a run of `periods` control periods (rows `0, N, 2N, …` and
    /// the last).
    pub fn rows(&self, periods: u64) -> u64 {
        let n = self.trace_every.max(1);
        periods / n + 1 + u64::from(!periods.is_multiple_of(n))
    }
}

/// `[timing]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TimingSpec {
    /// Controller sample period `T` \[s\], > 0.
    pub control_period: f64,
    /// RK4 step `h` \[s\], > 0, with `T / h` a whole number (the eq. 10 map steps once per `T`).
    pub plant_step: f64,
    /// How the plant advances: `rk4` (the continuous arm under zero-order hold, sub-steps of
    /// `plant_step`) or `discrete_eq10` (seed 002's discrete model, one step per control period).
    pub integration: IntegrationSpec,
}

/// `[timing] integration`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum IntegrationSpec {
    /// RK4 sub-steps of the continuous plant.
    Rk4,
    /// Seed 002 eq. (10), one step per control period.
    DiscreteEq10,
}

/// `[plant]` (also the controller's nominal model, `[controller.nominal] plant = {…}`).
///
/// A chain (`urdf`, `dh`) has as many joints as its file has movable joints; every per-joint
/// vector of the scenario must then have that length. The file's own friction
/// (`<dynamics damping friction>`) is not used: the plant's friction is `[friction]` and the
/// controller's `[controller.nominal.friction]`, stated in the scenario. Its effort limits are not
/// used either: each joint's saturation is `[[actuator]] saturation`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlantSpec {
    /// Planar 2-link arm, seed 000 eqs. (47)–(49).
    TwoLink {
        /// \[kg\] > 0
        m1: f64,
        /// \[kg\] > 0
        m2: f64,
        /// \[m\] > 0
        l1: f64,
        /// \[m\] > 0
        l2: f64,
        /// \[m/s²\] ≥ 0
        g: f64,
        /// `standard` or `as_printed` (SPEC typo fix of eq. 48).
        g1_form: G1FormSpec,
    },
    /// Planar 2-link arm with link centres of mass and inertias, seed 002 eq. (53).
    TwoLinkInertial {
        /// \[kg\] > 0
        m1: f64,
        /// \[kg\] > 0
        m2: f64,
        /// \[m\] > 0
        l1: f64,
        /// \[m\] > 0
        l2: f64,
        /// Centre of mass of link 1 from joint 1 \[m\].
        lc1: f64,
        /// Centre of mass of link 2 from joint 2 \[m\].
        lc2: f64,
        /// Link 1 inertia about its centre of mass \[kg·m²\].
        i1: f64,
        /// Link 2 inertia about its centre of mass \[kg·m²\].
        i2: f64,
        /// \[m/s²\] ≥ 0
        g: f64,
    },
    /// A chain from a URDF file (see [`crate::urdf`]), 1 to [`MAX_CHAIN_JOINTS`](super::MAX_CHAIN_JOINTS)
    /// movable joints.
    Urdf {
        /// URDF path, relative to the scenario file's folder ([`resolve_relative`](super::resolve_relative)).
        file: String,
        /// Tool link (for Cartesian references, the tool's Jacobian and pose): any link or fixed
        /// frame that moves. Optional; absent = the end of the unique longest chain (an error
        /// naming the candidates when the tree has several). Without `base` it picks only the
        /// tool frame (the whole tree is simulated); with `base` it is also the end of the
        /// simulated path, and absent there = the one chain end under `base` (the one leaf link
        /// below it whose path from `base` has a movable joint; an error naming the candidates
        /// when it has several).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tip: Option<String>,
        /// Sub-chain selection (one arm of a two-arm robot): the link where the simulated chain
        /// starts. Optional; absent = the whole tree. Given: the chain is the kinematic path from
        /// `base` down to `tip` (a link strictly below `base`; absent: the one chain end under
        /// `base`), and every
        /// other movable joint of the tree (above `base`, on the other branches, below `tip`) is
        /// locked at its value in `locked` and becomes a fixed joint: the bodies behind it are
        /// merged rigidly into the link they hang from, their inertia counted there (fixed to the
        /// world above `base`), as Pinocchio's `buildReducedModel`. The chain stays in the root
        /// link's frame (`gravity`, the tool pose). A coupled mimic joint whose primary is locked
        /// is locked at `multiplier · value + offset`; one whose primary is on the path moves
        /// with it. The per-joint vectors have one entry per joint of the path (mimic joints
        /// excepted). Written out only when given.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        base: Option<String>,
        /// The locked joints' configuration (with `base` only): `{ joint_name = value, … }`
        /// \[rad, or m for a prismatic joint\], each a movable joint off the path from `base` to
        /// `tip` that is not a coupled mimic joint (a joint of the path, an unknown name or a
        /// mimic joint is an error naming the joints that can be locked). Default: empty, every
        /// joint off the path locked at 0. A value outside the joint's `<limit>` draws a warning.
        /// Written out only when not empty.
        #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
        locked: BTreeMap<String, f64>,
        /// What the loader does with a body whose inertia is not physical (indefinite, or principal
        /// moments against the triangle inequality): `"warn"` loads the numbers as given, as
        /// Pinocchio does, with a warning naming the link and why (the default, see
        /// [`InertiaPolicy`]); `"reject"` refuses the file naming the link. Either way the chain's
        /// mass matrix must be positive definite. Written out (by [`Scenario::to_toml`] and in
        /// reports) only when it is not the default, as `tip` only when given: adding the key
        /// left every earlier resolved scenario as it was.
        #[serde(default, skip_serializing_if = "InertiaPolicy::is_default")]
        inertia: InertiaPolicy,
        /// What the loader does with a `<mimic joint multiplier offset>` on a movable joint:
        /// `"coupled"` (the default) makes it follow its primary joint, `q = multiplier ·
        /// q_primary + offset`, with no coordinate of its own, as Pinocchio's mimic joints: the
        /// scenario's per-joint vectors (`initial.q`, gains, `armature`, …) and the trace have one
        /// entry per coordinate (the movable joints that are not mimic joints, in model order), and
        /// the dynamics are the full chain's reduced by the coupling (`M_r = Gᵀ M G`, `h_r = Gᵀ h`,
        /// see [`crate::urdf::MimicPolicy`]); such a chain runs on the heap-sized path (PD).
        /// `"independent"`: the mimic joint is a joint of its own (Pinocchio's `mimic=False`), with
        /// a warning. `"reject"`: an error naming the joint. Written out only when not the default.
        #[serde(default, skip_serializing_if = "MimicPolicy::is_default")]
        mimic: MimicPolicy,
        /// Armature (reflected rotor inertia) per coordinate \[kg·m²\] ≥ 0 (not part of URDF).
        armature: Vec<f64>,
        /// Gravity in the base frame \[m/s²\], e.g. `[0.0, 0.0, -9.81]`: the URDF's root link's
        /// frame (with `base` too).
        gravity: [f64; 3],
    },
    /// A chain from a DH table in TOML (see [`crate::urdf::DhSpec`]).
    Dh {
        /// DH file path, relative to the scenario file's folder ([`resolve_relative`](super::resolve_relative)).
        file: String,
        /// Armature per joint \[kg·m²\] ≥ 0.
        armature: Vec<f64>,
        /// Gravity in the base frame \[m/s²\] (replaces the DH file's).
        gravity: [f64; 3],
    },
    /// Only in `[controller.nominal]`: the nominal rigid-body model is the plant's own.
    SameAsPlant,
}

/// `[reference]`: `[[reference]]` sums of sines per joint, or one `[reference]` table with a
/// `kind` ([`ReferenceKindSpec`]).
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum ReferenceSpec {
    /// `[[reference]]`, one sum of sines per joint (study A's form).
    Sines(Vec<SignalSpec>),
    /// `[reference]` with a `kind`.
    Tagged(ReferenceKindSpec),
}

impl<'de> Deserialize<'de> for ReferenceSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        list_or_kind(
            d,
            "`[[reference]]` tables (one sum of sines per joint) or one `[reference]` table with \
             kind = \"sines\", \"table\", \"cartesian_line\" or \"log\"",
            ReferenceSpec::Sines,
            ReferenceSpec::Tagged,
        )
    }
}

/// Deserializes a key written either as an array of tables (`[[name]]`, each a `L`) or as one
/// table with a `kind` (a `K`), into `R`.
fn list_or_kind<'de, D, L, K, R>(
    d: D,
    expecting: &'static str,
    list: fn(Vec<L>) -> R,
    kind: fn(K) -> R,
) -> Result<R, D::Error>
where
    D: serde::Deserializer<'de>,
    L: Deserialize<'de>,
    K: Deserialize<'de>,
{
    struct V<L, K, R> {
        expecting: &'static str,
        list: fn(Vec<L>) -> R,
        kind: fn(K) -> R,
    }
    impl<'de, L: Deserialize<'de>, K: Deserialize<'de>, R> serde::de::Visitor<'de> for V<L, K, R> {
        type Value = R;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str(self.expecting)
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<R, A::Error> {
            Vec::<L>::deserialize(serde::de::value::SeqAccessDeserializer::new(seq)).map(self.list)
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<R, A::Error> {
            K::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(self.kind)
        }
    }
    d.deserialize_any(V { expecting, list, kind })
}

/// `[disturbance]`: `[[disturbance]]` sums of sines per joint, or one `[disturbance]` table with a
/// `kind` ([`DisturbanceKindSpec`]).
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum DisturbanceSpec {
    /// `[[disturbance]]`, one sum of sines per joint: seed 000's `τ_d(t)`, on the left side of its
    /// eq. (1) (`M q̈ + C q̇ + G + F + τ_d = u_D`), i.e. `sign = "minus"`.
    Sines(Vec<SignalSpec>),
    /// `[disturbance]` with a `kind`.
    Tagged(DisturbanceKindSpec),
}

impl<'de> Deserialize<'de> for DisturbanceSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        list_or_kind(
            d,
            "`[[disturbance]]` tables (one sum of sines per joint) or one `[disturbance]` table with \
             kind = \"sines\" or \"state_cos\"",
            DisturbanceSpec::Sines,
            DisturbanceSpec::Tagged,
        )
    }
}

/// `[disturbance] kind = …`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DisturbanceKindSpec {
    /// A sum of sines per joint, `τ_d(t)`.
    Sines {
        /// `minus` (`u_D − τ_d`, seed 000) or `plus` (`τ + τ_d`, seed 002).
        sign: DisturbanceSignSpec,
        /// One signal per joint.
        joints: Vec<SignalSpec>,
    },
    /// `τ_d,j = amplitude cos(omega t) cos(q_j)`, seed 002 Section 5.1.
    StateCos {
        /// `minus` or `plus` (seed 002 adds it to the input).
        sign: DisturbanceSignSpec,
        /// Amplitude \[N·m\] (finite).
        amplitude: f64,
        /// Frequency \[rad/s\] (finite).
        omega: f64,
    },
}

/// Where a disturbance enters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceSignSpec {
    /// `u_D − τ_d` (seed 000 eq. 1: on the left side, with the load).
    Minus,
    /// `τ + τ_d` (seed 002 eq. 1: added to the input).
    Plus,
}

/// How `[reference] kind = "sines"` is evaluated along the control grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SinesEvaluationSpec {
    /// `sin_cos` at every sample (study C's files).
    Direct,
    /// The exact rotation recurrence (as `[[reference]]`; agrees with `direct` to ~1e-14).
    Recurrence,
}

/// `[reference] kind = …`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ReferenceKindSpec {
    /// Sums of sines per joint, with the evaluation stated.
    Sines {
        /// `direct` or `recurrence`.
        evaluation: SinesEvaluationSpec,
        /// One signal per joint \[rad\].
        joints: Vec<SignalSpec>,
    },
    /// A CSV file (header row, comma-separated numbers) of time and joint angles, interpolated
    /// onto the control grid by a natural cubic spline per joint (`q̇_d`, `q̈_d` its derivatives).
    Table {
        /// CSV path, relative to the scenario file's folder.
        file: String,
        /// Name of the time column \[s\] (strictly increasing, covering `[0, duration]`).
        time: String,
        /// Names of the joint columns \[rad\], one per joint.
        columns: Vec<String>,
    },
    /// A straight tool-point line through differential IK ([`crate::reference::CartesianLine`]);
    /// chain plants only.
    CartesianLine {
        /// Start configuration \[rad\], one per joint (also the run's `[initial] q`).
        start: Vec<f64>,
        /// Direction in the base frame (any length > 0).
        direction: [f64; 3],
        /// Length \[m\] > 0.
        length: f64,
        /// Rest before the pass \[s\] ≥ 0.
        hold_before: f64,
        /// Pass duration \[s\] > 0.
        pass_duration: f64,
        /// Rest after the pass \[s\] ≥ 0; `hold_before + pass_duration + hold_after ≥ duration`.
        hold_after: f64,
        /// `[k_p, k_o, λ]`: position and orientation gains \[1/s\] ≥ 0, damping ≥ 0.
        ik_gains: [f64; 3],
        /// IK integration step \[s\] > 0, a divisor of the control period.
        ik_step: f64,
    },
    /// A real servo log (BAM's raw JSON, [`crate::servo_log`]), resampled onto the control grid
    /// by linear interpolation as `dzlab replay` does ([`crate::servo_log::ServoLog::resample`]):
    /// its goal angle is `q_d` (`q̇_d = q̈_d = 0`: the firmware reads the goal only), and its
    /// `torque_enable` and measured `input_volts` at each control sample go to the servo stage
    /// (`torque_enable = false`: the bridge open; `input_volts`: the supply when
    /// `actuator.firmware.supply = "input_volts"`). Only with a servo actuator in position mode
    /// (`[actuator.firmware]`, `[controller] kind = "goal"`); `duration` at most the log's grid,
    /// `(n − 1) T` for its `n` samples.
    Log {
        /// The log's path, relative to the scenario file's folder.
        file: String,
        /// Where the run starts: `"log"` (the log's first resampled angle and speed, as `dzlab
        /// replay`; `[initial]` is then not used) or `"scenario"` (`[initial]`).
        initial: LogInitialSpec,
    },
}

/// `[reference] kind = "log"`: `initial`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LogInitialSpec {
    /// The log's first resampled sample (angle, speed).
    Log,
    /// The scenario's `[initial]`.
    Scenario,
}

/// A per-joint value written as one number for every joint or as a list.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same for every joint.
    All(f64),
    /// One per joint.
    Each(Vec<f64>),
}

impl PerJoint {
    pub(super) fn get(&self, j: usize) -> f64 {
        match self {
            Self::All(x) => *x,
            Self::Each(v) => v[j],
        }
    }
}

impl<'de> Deserialize<'de> for PerJoint {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = PerJoint;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or an array of numbers (one per joint)")
            }
            fn visit_f64<E>(self, x: f64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(x))
            }
            fn visit_i64<E>(self, x: i64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(x as f64))
            }
            fn visit_u64<E>(self, x: u64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(x as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<PerJoint, A::Error> {
                Vec::<f64>::deserialize(serde::de::value::SeqAccessDeserializer::new(seq)).map(PerJoint::Each)
            }
        }
        d.deserialize_any(V)
    }
}

/// First term of `G1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum G1FormSpec {
    /// `(m1+m2) l1 g cos q1`
    Standard,
    /// `(m1+m2) l1 g cos q2` (seed 000 as printed)
    AsPrinted,
}

/// Coulomb + viscous friction per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FrictionSpec {
    /// Coulomb level per joint \[N·m\] ≥ 0.
    pub coulomb: Vec<f64>,
    /// Viscous coefficient per joint \[N·m·s/rad\] ≥ 0.
    pub viscous: Vec<f64>,
}

/// A signal `offset + Σ a sin(ω t + φ)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SignalSpec {
    /// Constant part, finite, in the signal's unit (\[rad\] for a reference, \[N·m\] for a
    /// disturbance).
    pub offset: f64,
    /// Sinusoidal terms (any number, `[]` for a constant).
    pub sines: Vec<SineSpec>,
}

/// `a sin(ω t + φ)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SineSpec {
    /// Amplitude, finite, in the signal's unit (\[rad\] for a reference, \[N·m\] for a
    /// disturbance).
    pub amplitude: f64,
    /// Angular frequency `ω` \[rad/s\], finite.
    pub omega: f64,
    /// Phase `φ` \[rad\], finite.
    pub phase: f64,
}

/// `[initial]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Joint angles at `t = 0` \[rad\], one per joint, finite.
    pub q: Vec<f64>,
    /// Joint velocities at `t = 0` \[rad/s\], one per joint, finite.
    pub dq: Vec<f64>,
}

/// `[sensor]`: the measurement stage between the plant and the controller
/// ([`dzlab_core::sensor::JointSensors`]). The ideal sensor is `ppr = 0`, `velocity = "exact"`,
/// `delay_samples = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// Encoder pulses per revolution \[1/rev\], an integer ≥ 0; `0` = exact angles.
    pub ppr: u32,
    /// Quadrature decoding (×4 counts; `true` or `false`).
    pub quadrature: bool,
    /// `exact` (the plant's velocity) or `backward_difference` of the measured angles.
    pub velocity: VelocitySpec,
    /// Window of the backward difference \[samples\], 1 ..= 31 (validated for every `velocity`,
    /// used by `backward_difference`).
    pub velocity_window: usize,
    /// Measurement delay \[control samples\], 0 ..= 63.
    pub delay_samples: usize,
}

/// `[sensor] velocity`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum VelocitySpec {
    /// The plant's velocity at the sample.
    Exact,
    /// `(q_k − q_{k−w}) / (w T)` of the measured angles.
    BackwardDifference,
}

/// `[[actuator]]`, one per joint.
///
/// `kind = "torque"` (the default): the controller's command goes through the dead zone and the
/// saturation to the joint as a torque. `kind = "servo"` (issue 24): the joint is driven by a
/// servo in PWM (voltage) mode, the plant a 1-joint pendulum chain: the controller's torque
/// request `τ` becomes a winding voltage by the nominal motor inverse of `[actuator.drive]`,
/// `u = R τ / (N k_t) + k_t N q̇` ([`dzlab_core::control::VoltageDrive`]); the dead zone and the
/// saturation (`±V_in`, in volts) act on that voltage; the servo's DC motor (`[actuator.motor]`),
/// friction budget (`[actuator.friction]`, with the optional `[actuator.friction_off]` and
/// `[actuator.static_friction]`) and `[actuator.bench]` move the pendulum by the servo's own step
/// ([`crate::servo_plant::ServoPlant`], the step of `dzlab replay`). These tables are those of a
/// servo replay scenario (`scenarios/servo/*.toml`, the same types).
///
/// A servo stage with `[actuator.firmware]` is in **position mode**: its input is a goal angle
/// \[rad\], not a torque, and the servo's own firmware loop runs inside it at every plant step,
/// `u = V_in · clip(k_p g_e (goal − (q + τ q̇)), ±d_max)` on the simulated state
/// ([`dzlab_core::actuator::ServoFirmware`], the law of `dzlab replay`), `torque_enable = false`
/// (a `[reference] kind = "log"`'s) opening the bridge. The controller is then `kind = "goal"`
/// (the reference passed through as the goal), there is no `[actuator.drive]`, the dead zone is
/// `none`, and `saturation` is the nominal supply `V_in` \[V\] (`firmware.supply = "nominal"`;
/// the goal itself is not clipped).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSpec {
    /// `torque` (default) or `servo`.
    #[serde(default, skip_serializing_if = "ActuatorKindSpec::is_torque")]
    pub kind: ActuatorKindSpec,
    /// Dead zone (on the voltage for a servo; `none` in position mode).
    pub dead_zone: DeadZoneSpec,
    /// Output saturation level \[output unit: N·m, or V for a servo (the supply `V_in`)\] > 0
    /// (`inf` for none).
    pub saturation: f64,
    /// `kind = "servo"` only (required there): the nominal motor whose inverse turns the
    /// controller's torque request into a voltage.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive: Option<crate::studies::servo_compensation::DriveSpec>,
    /// `kind = "servo"` only (required there): the servo's DC motor, as a servo scenario's
    /// `[motor]` (its `resistance_temp_coeff` must be 0 here: no temperature).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor: Option<crate::servo_scenario::MotorSpec>,
    /// `kind = "servo"` only (required there): its friction budget, as a servo scenario's
    /// `[friction]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<crate::servo_scenario::FrictionSpec>,
    /// `kind = "servo"` only, optional: its budget with the bridge open (as a servo scenario's
    /// `[friction_off]`; the motor is always on in voltage mode, so it never acts here).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_off: Option<crate::servo_scenario::FrictionSpec>,
    /// `kind = "servo"` only, optional: its breakaway friction while stuck (as a servo
    /// scenario's `[static_friction]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub static_friction: Option<crate::servo_scenario::StaticFrictionSpec>,
    /// `kind = "servo"` only, optional (absent: every key's default): `q_offset` (in gravity),
    /// `gravity_scale`, and `dt`, the step the servo model was identified with, which must equal
    /// `timing.plant_step` (`substeps` must be 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bench: Option<crate::servo_scenario::BenchSpec>,
    /// `kind = "servo"` only, optional: the servo's firmware position loop; present, the stage is
    /// in position mode (see above).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub firmware: Option<ActuatorFirmwareSpec>,
}

/// `[actuator.firmware]`: the servo's firmware position loop in a servo stage (position mode).
/// The same keys as a servo scenario's `[firmware]` ([`crate::servo_scenario::FirmwareSpec`],
/// with its defaults), and the gain `kp` (which `dzlab replay` takes from the log).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct ActuatorFirmwareSpec {
    /// Position gain `k_p` in the firmware's units (the `Position P Gain` register) > 0.
    pub kp: f64,
    /// The law's conventions: `error_gain`, `max_duty`, `supply` (`"nominal"`: the actuator's
    /// `saturation`; `"input_volts"`: a `[reference] kind = "log"`'s measured supply),
    /// `position_lead`, `goal_delay` (0 here).
    #[serde(flatten)]
    pub law: crate::servo_scenario::FirmwareSpec,
    /// Any other key (a flattened table's `deny_unknown_fields` does not act): refused by the
    /// build, naming it.
    #[serde(flatten, default, skip_serializing_if = "BTreeMap::is_empty")]
    #[schemars(skip)]
    pub unknown: BTreeMap<String, toml::Value>,
}

/// `[[actuator]] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ActuatorKindSpec {
    /// Dead zone and saturation on the controller's torque.
    #[default]
    Torque,
    /// A servo in voltage mode on a 1-joint pendulum (see [`ActuatorSpec`]).
    Servo,
}

impl ActuatorKindSpec {
    /// Whether this is the default, `torque`.
    pub fn is_torque(&self) -> bool {
        *self == Self::Torque
    }
}

/// Dead-zone model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DeadZoneSpec {
    /// Ideal actuator.
    None,
    /// Asymmetric dead zone with smooth branches (see `dzlab_core::actuator::dead_zone`).
    Asymmetric {
        /// Right breakpoint `d⁺` \[command unit\] ≥ 0 (and ≥ `d_minus`).
        d_plus: f64,
        /// Left breakpoint `d⁻` \[command unit\] ≤ 0.
        d_minus: f64,
        /// Right-branch slope `m⁺` \[output/command\] > 0.
        slope_plus: f64,
        /// Left-branch slope `m⁻` \[output/command\] > 0.
        slope_minus: f64,
        /// Right-branch curvature `k⁺` \[output/command²\] ≥ 0 (0: linear branch).
        curvature_plus: f64,
        /// Left-branch curvature `k⁻` \[output/command²\] ≥ 0 (0: linear branch).
        curvature_minus: f64,
        /// `continuous` (SPEC fix) or `as_printed` (seed 000 eq. 50).
        negative_branch: NegativeBranchSpec,
    },
}

/// Left-branch offset sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum NegativeBranchSpec {
    /// `u − d⁻`
    Continuous,
    /// `u + d⁻`
    AsPrinted,
}

/// `[controller.nominal]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NominalSpec {
    /// Nominal rigid-body model.
    pub plant: PlantSpec,
    /// Nominal friction `F₀`.
    pub friction: FrictionSpec,
}

/// `[controller.pd]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PdSpec {
    /// \[N·m/rad\] ≥ 0 per joint.
    pub kp: Vec<f64>,
    /// \[N·m·s/rad\] ≥ 0 per joint.
    pub kd: Vec<f64>,
    /// Add the nominal `G₀(q)`.
    pub gravity_compensation: bool,
}

/// `[controller.sliding]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SlidingSpec {
    /// Surface slopes `c` \[1/s\] > 0 per joint.
    pub c: Vec<f64>,
    /// `K_g` of eq. (31) per joint, ≥ 0 (finite).
    pub kg: Vec<f64>,
    /// Switching gain `K_s` of eq. (31) per joint \[N·m\] ≥ 0 (finite).
    pub ks: Vec<f64>,
    /// `sign` or `boundary_layer`.
    pub switching: SwitchingKind,
    /// Boundary-layer widths `φ` \[rad/s\] > 0 per joint (required for `boundary_layer`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boundary_layer: Option<Vec<f64>>,
    /// `plus` (SPEC fix) or `as_printed` (`−K_s sgn(s)`).
    pub switching_sign: SwitchingSignSpec,
}

/// Switching function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SwitchingKind {
    /// `sgn(s)`
    Sign,
    /// `sat(s/φ)`
    BoundaryLayer,
}

/// Sign of the switching term.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SwitchingSignSpec {
    /// `+ K_s sgn(s)`
    Plus,
    /// `− K_s sgn(s)`
    AsPrinted,
}

impl From<SwitchingSignSpec> for SwitchingSign {
    fn from(s: SwitchingSignSpec) -> Self {
        match s {
            SwitchingSignSpec::Plus => SwitchingSign::Plus,
            SwitchingSignSpec::AsPrinted => SwitchingSign::AsPrinted,
        }
    }
}

/// `[controller.estimator]`: the RBF estimator/compensator pair, same layer layout for both.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EstimatorSpec {
    /// Node centres \[command unit\], 1 ..= 32 of them, finite.
    pub centres: Vec<f64>,
    /// Gaussian width `b` \[command unit\] > 0.
    pub width: f64,
    /// `two_b_squared` or `b_squared`.
    pub width_convention: WidthConventionSpec,
    /// Estimator gain `S` > 0 per joint (finite).
    pub s_gain: Vec<f64>,
    /// Compensator gain `T` > 0 per joint (finite).
    pub t_gain: Vec<f64>,
    /// Leakage `K1` of eq. (25) ≥ 0 (finite).
    pub k1: f64,
    /// Cubic leakage `K2` of eq. (25) ≥ 0 (finite).
    pub k2: f64,
    /// Initial estimator weights: one value for all joints or one per joint (0 on a joint without
    /// a dead zone keeps its weights at zero, eq. 25: pure SMC there).
    pub w_d0: PerJoint,
    /// Initial compensator weights, as `w_d0`.
    pub w_c0: PerJoint,
    /// `joint` or `vector`: meaning of `‖s‖` in eq. (25).
    pub s_norm: SNormSpec,
    /// `matrix` (eq. 25 as printed: `‖Ŵ_C‖_F` of every joint's compensator weights) or `joint`
    /// (each joint's own weight vector): meaning of `‖Ŵ_C‖` in eq. (25).
    pub wc_norm: WcNormSpec,
}

/// `‖Ŵ_C‖` of eq. (25).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum WcNormSpec {
    /// `‖Ŵ_C‖_F` of the whole weight matrix (as printed).
    Matrix,
    /// This joint's weight vector.
    Joint,
}

/// Gaussian denominator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum WidthConventionSpec {
    /// `2 b²`
    TwoBSquared,
    /// `b²`
    BSquared,
}

/// `‖s‖` of eq. (25).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SNormSpec {
    /// `|s_k|`
    Joint,
    /// `‖s‖₂`
    Vector,
}

/// `[metrics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MetricsSpec {
    /// Convergence band \[rad\] > 0 (`convergence_time_s`).
    pub band: f64,
    /// Steady-state window start as a fraction of the duration \[-\], in `[0, 1)`.
    pub steady_state_start: f64,
    /// Bands \[rad\] (each > 0, at most 4) whose convergence times `metrics.json` lists per joint
    /// under `convergence` (default `[0.05, 0.02]`).
    #[serde(default = "default_bands")]
    pub bands: Vec<f64>,
}

fn default_bands() -> Vec<f64> {
    vec![0.05, 0.02]
}

/// `[limits]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LimitsSpec {
    /// Stop as diverged when any `|q_j|` exceeds this \[rad\] > 0.
    pub max_abs_q: f64,
    /// Stop as diverged when any `|q̇_j|` exceeds this \[rad/s\] > 0.
    pub max_abs_dq: f64,
    /// What a run does when a joint is outside its position limits (a `kind = "urdf"` plant's
    /// `<limit lower upper>`), checked at every control sample: `"warn"` (default: the run goes on
    /// unchanged; the first crossing of each joint is printed and listed in `metrics.json` under
    /// `joint_limits`), `"stop"` (the run stops at that sample, termination `"joint_limit"`, the
    /// outputs kept up to it) or `"ignore"` (nothing checked, no warning for an initial state
    /// beyond them either). The 2-link arms and `kind = "dh"` tables have no position limits:
    /// `"warn"` and `"ignore"` then check nothing, `"stop"` is refused for a 2-link arm.
    /// Recorded in the resolved scenario when it is not the default.
    #[serde(default, skip_serializing_if = "JointLimitMode::is_default")]
    pub joints: JointLimitMode,
}
