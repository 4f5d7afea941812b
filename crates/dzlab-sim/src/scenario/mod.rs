//! # Scenario files (TOML)
//!
//! A scenario states everything of a run: plant and its parameters, friction, disturbance,
//! reference, initial state, actuator (dead zone and saturation) per joint, controller kind, gains,
//! the nominal model the controller believes and its estimator settings, timing, metric settings
//! and divergence limits. Unknown keys are errors. A few optional keys have a default, documented on
//! its field (and stated in the built-in files where it matters to a result): the free-text
//! `description`; `[output]` (every sample, CSV); `[controller] precision` (`"f64"`); a chain's
//! `[plant] tip` (the end of the unique longest chain; an error when that is ambiguous) and
//! `inertia` (`"warn"`); `[metrics] bands` (`[0.05, 0.02]`); and tables that only some choices
//! need (a boundary layer only for `switching = "boundary_layer"`, …).
//!
//! The arm is `[plant] kind = "two_link"` (the closed form of seed 000 eq. 49) or a chain read from a
//! file, its joint count `N` taken from the file and dispatched onto a monomorphised
//! `ChainModel<N>` ([`Scenario::build_arm`], `N = 1 …` [`MAX_CHAIN_JOINTS`]); every per-joint
//! vector must then have `N` entries:
//!
//! ```toml
//! [plant]
//! kind = "urdf"                          # or "dh" (a DH table in TOML), or "two_link"
//! file = "../models/mh24_class.urdf"     # relative to this scenario file
//! inertia = "warn"                       # or "reject": a body whose inertia is not physical
//! armature = [2.0, 2.0, 1.0, 0.3, 0.3, 0.1]
//! gravity = [0.0, 0.0, -9.81]
//!
//! [controller.nominal]
//! plant = { kind = "same_as_plant" }     # or a model of the same kind and joint count
//! friction = { coulomb = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], viscous = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0] }
//!
//! [reference]                            # or [[reference]] sums of sines, one per joint
//! kind = "table"                         # or "cartesian_line" (see ReferenceKindSpec)
//! file = "pass.csv"
//! time = "t"
//! columns = ["q1", "q2", "q3", "q4", "q5", "q6"]
//! ```
//!
//! Loading is `parse → override (--set) → deserialize → validate → build`. Every failure is a
//! [`ScenarioError`] whose `Display` is one line naming the file, the field and the allowed range.

use crate::discrete_control::{
    DiscretePdSpec, LayerSpec, LearningSpec, RobustSpec, SampledLoopCheck, actor_critic, discrete_pd, pd_gains,
    robust_sat,
};
use crate::engine::TraceRecorder;
use crate::engine::arm::ArmSystem;
use crate::engine::heap_arm::{HeapArmSystem, HeapController, HeapPlant, HeapReference};
use crate::engine::{self, Observer, Termination};
use crate::metrics::MetricSettings;
use crate::plant::{Disturbance, DisturbanceSign, Integration, Plant, State};
use crate::precision::{self, Precision, SingleCtl};
use crate::reference::{CartesianLine, Reference, ReferenceTable, ReferenceTableDyn};
use crate::signal::{JointSignals, Sine, SumOfSines};
use crate::simulator::{RunOutput, SimConfig};
use crate::urdf::{ChainDescription, DhSpec, InertiaPolicy, UrdfError, UrdfOptions};
use dzlab_core::actuator::{Actuator, DeadZone, Friction, NegativeBranch, Saturation};
use dzlab_core::control::{ActorCritic, DiscretePd, PdDyn, RobustSat, SmcDyn};
use dzlab_core::control::{
    Controller, NominalModel, Pd, Rasmc, SlidingModeLaw, SlidingSurface, Smc, Switching, SwitchingSign,
};
use dzlab_core::dynamics::chain::ChainModel;
use dzlab_core::dynamics::{G1Form, Manipulator, TwoLinkArm, TwoLinkInertial};
use dzlab_core::estimator::{DeadZoneNn, RbfLayer, SNorm, WcNorm, WidthConvention};
use dzlab_core::sensor::{Encoder, JointSensors, VelocitySource};
use dzlab_core::{ParamError, Vector};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Number of joints of the built-in plants (2-link arm).
pub const JOINTS: usize = 2;

/// A scenario as written in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short identifier, used in reports.
    pub name: String,
    /// Free text: what the run is and where its values come from.
    #[serde(default)]
    pub description: String,
    /// Simulated time \[s\], a whole number of control periods.
    pub duration: f64,
    /// Random seed (for noise and randomised studies; unused by deterministic runs).
    pub seed: u64,
    /// Controller period and plant step.
    pub timing: Timing,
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Controller sample period `T` \[s\], > 0.
    pub control_period: f64,
    /// RK4 step `h` \[s\], > 0, with `T / h` a whole number (the eq. 10 map steps once per `T`).
    pub plant_step: f64,
    /// How the plant advances: `rk4` (the continuous arm under zero-order hold, sub-steps of
    /// `plant_step`) or `discrete_eq10` (seed 002's discrete model, one step per control period).
    pub integration: IntegrationSpec,
}

/// `[timing] integration`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// A chain from a URDF file (see [`crate::urdf`]), 1 to [`MAX_CHAIN_JOINTS`] movable joints.
    Urdf {
        /// URDF path, relative to the scenario file's folder ([`resolve_relative`]).
        file: String,
        /// Tool link (for Cartesian references, the tool's Jacobian and pose): any link or fixed
        /// frame that moves. Optional; absent = the end of the unique longest chain (an error
        /// naming the candidates when the tree has several).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tip: Option<String>,
        /// What the loader does with a body whose inertia is not physical (indefinite, or principal
        /// moments against the triangle inequality): `"warn"` loads the numbers as given, as
        /// Pinocchio does, with a warning naming the link and why (the default, see
        /// [`InertiaPolicy`]); `"reject"` refuses the file naming the link. Either way the chain's
        /// mass matrix must be positive definite. Written out (by [`Scenario::to_toml`] and in
        /// reports) only when it is not the default, as `tip` only when given: adding the key
        /// left every earlier resolved scenario as it was.
        #[serde(default, skip_serializing_if = "InertiaPolicy::is_default")]
        inertia: InertiaPolicy,
        /// Armature (reflected rotor inertia) per joint \[kg·m²\] ≥ 0 (not part of URDF).
        armature: Vec<f64>,
        /// Gravity in the base frame \[m/s²\], e.g. `[0.0, 0.0, -9.81]`.
        gravity: [f64; 3],
    },
    /// A chain from a DH table in TOML (see [`crate::urdf::DhSpec`]).
    Dh {
        /// DH file path, relative to the scenario file's folder ([`resolve_relative`]).
        file: String,
        /// Armature per joint \[kg·m²\] ≥ 0.
        armature: Vec<f64>,
        /// Gravity in the base frame \[m/s²\] (replaces the DH file's).
        gravity: [f64; 3],
    },
    /// Only in `[controller.nominal]`: the nominal rigid-body model is the plant's own.
    SameAsPlant,
}

/// Largest joint count of a fixed-size chain: chains are monomorphised for `N = 1 …` this
/// (stack storage, every controller); a file with more joints runs on the heap-sized path
/// ([`HeapBuilt`]).
pub const MAX_CHAIN_JOINTS: usize = 7;

/// Largest joint count of a heap-sized chain: loading validates the mass matrix by a dense
/// Cholesky factorisation, `O(n³)` (≈ 3·10⁹ operations, a few seconds, at this size); a file
/// with more joints is rejected with an error naming it, counted right after parsing (before any
/// `O(n²)` storage or `O(n³)` work).
pub const MAX_HEAP_JOINTS: usize = 2048;

/// Resolves a path written in a scenario file: relative paths are taken from the scenario file's
/// folder, absolute ones as they are. The one place where scenario-relative files are found.
pub fn resolve_relative(scenario_file: &Path, rel: &str) -> PathBuf {
    let r = Path::new(rel);
    if r.is_absolute() {
        return r.to_path_buf();
    }
    scenario_file.parent().unwrap_or(Path::new("")).join(r)
}

/// Reads the file `rel` named by the scenario `scenario_file` (a model, a CSV table): relative to
/// the scenario's folder ([`resolve_relative`]), or, for a built-in scenario (named
/// `scenarios/NAME (built in)`, see [`crate::builtin`]), the built-in file it resolves to. Returns
/// the text and the name to use in messages.
pub fn read_relative(scenario_file: &str, rel: &str) -> Result<(String, String), FileReadError> {
    if let Some(base) = crate::builtin::unlabel(scenario_file) {
        let path = crate::builtin::resolve(base, rel);
        return match crate::builtin::get(&path) {
            Some(text) => Ok((text.to_string(), crate::builtin::label(&path))),
            None => Err(FileReadError { name: crate::builtin::label(&path), message: "no such built-in file".into() }),
        };
    }
    let path = resolve_relative(Path::new(scenario_file), rel);
    let name = path.display().to_string();
    match crate::file::read_text(&path) {
        Ok(t) => Ok((t, name)),
        Err(e) => Err(FileReadError { name, message: format!("cannot read: {e}") }),
    }
}

/// A file named by a scenario could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{name}: {message}")]
pub struct FileReadError {
    /// The file as named in messages.
    pub name: String,
    /// What went wrong.
    pub message: String,
}

/// `[reference]`: `[[reference]]` sums of sines per joint, or one `[reference]` table with a
/// `kind` ([`ReferenceKindSpec`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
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
             kind = \"sines\", \"table\" or \"cartesian_line\"",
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
#[derive(Debug, Clone, PartialEq, Serialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceSignSpec {
    /// `u_D − τ_d` (seed 000 eq. 1: on the left side, with the load).
    Minus,
    /// `τ + τ_d` (seed 002 eq. 1: added to the input).
    Plus,
}

/// How `[reference] kind = "sines"` is evaluated along the control grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SinesEvaluationSpec {
    /// `sin_cos` at every sample (study C's files).
    Direct,
    /// The exact rotation recurrence (as `[[reference]]`; agrees with `direct` to ~1e-14).
    Recurrence,
}

/// `[reference] kind = …`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
}

/// A per-joint value written as one number for every joint or as a list.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same for every joint.
    All(f64),
    /// One per joint.
    Each(Vec<f64>),
}

impl PerJoint {
    fn get(&self, j: usize) -> f64 {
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum G1FormSpec {
    /// `(m1+m2) l1 g cos q1`
    Standard,
    /// `(m1+m2) l1 g cos q2` (seed 000 as printed)
    AsPrinted,
}

/// Coulomb + viscous friction per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionSpec {
    /// Coulomb level per joint \[N·m\] ≥ 0.
    pub coulomb: Vec<f64>,
    /// Viscous coefficient per joint \[N·m·s/rad\] ≥ 0.
    pub viscous: Vec<f64>,
}

/// A signal `offset + Σ a sin(ω t + φ)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SignalSpec {
    /// Constant part.
    pub offset: f64,
    /// Sinusoidal terms.
    pub sines: Vec<SineSpec>,
}

/// `a sin(ω t + φ)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineSpec {
    /// Amplitude.
    pub amplitude: f64,
    /// \[rad/s\]
    pub omega: f64,
    /// \[rad\]
    pub phase: f64,
}

/// `[initial]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// \[rad\]
    pub q: Vec<f64>,
    /// \[rad/s\]
    pub dq: Vec<f64>,
}

/// `[sensor]`: the measurement stage between the plant and the controller
/// ([`dzlab_core::sensor::JointSensors`]). The ideal sensor is `ppr = 0`, `velocity = "exact"`,
/// `delay_samples = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// Encoder pulses per revolution; `0` = exact angles.
    pub ppr: u32,
    /// Quadrature decoding (×4 counts).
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VelocitySpec {
    /// The plant's velocity at the sample.
    Exact,
    /// `(q_k − q_{k−w}) / (w T)` of the measured angles.
    BackwardDifference,
}

/// `[[actuator]]`, one per joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSpec {
    /// Dead zone.
    pub dead_zone: DeadZoneSpec,
    /// Output saturation level > 0 (`inf` for none).
    pub saturation: f64,
}

/// Dead-zone model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DeadZoneSpec {
    /// Ideal actuator.
    None,
    /// Asymmetric dead zone with smooth branches (see `dzlab_core::actuator::dead_zone`).
    Asymmetric {
        /// Right breakpoint ≥ 0.
        d_plus: f64,
        /// Left breakpoint ≤ 0.
        d_minus: f64,
        /// > 0
        slope_plus: f64,
        /// > 0
        slope_minus: f64,
        /// ≥ 0
        curvature_plus: f64,
        /// ≥ 0
        curvature_minus: f64,
        /// `continuous` (SPEC fix) or `as_printed` (seed 000 eq. 50).
        negative_branch: NegativeBranchSpec,
    },
}

/// Left-branch offset sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NegativeBranchSpec {
    /// `u − d⁻`
    Continuous,
    /// `u + d⁻`
    AsPrinted,
}

/// `[controller]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// `pd`, `smc`, `rasmc`, `discrete_pd`, `robust_sat` or `actor_critic`.
    pub kind: ControllerKind,
    /// The model the controller believes (`f₀` of eq. 31, gravity compensation of PD, `M_τ` and
    /// `f̂` of seed 002's controllers).
    pub nominal: NominalSpec,
    /// `[controller.pd]`, only for `kind = "pd"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pd: Option<PdSpec>,
    /// `[controller.sliding]`, for `smc` and `rasmc`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sliding: Option<SlidingSpec>,
    /// `[controller.estimator]`, only for `rasmc`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimator: Option<EstimatorSpec>,
    /// `[controller.discrete_pd]`, for `discrete_pd` and `actor_critic`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discrete_pd: Option<DiscretePdSpec>,
    /// `[controller.actor]`, only for `actor_critic`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actor: Option<LayerSpec>,
    /// `[controller.critic]`, only for `actor_critic`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critic: Option<LayerSpec>,
    /// `[controller.learning]`, only for `actor_critic`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learning: Option<LearningSpec>,
    /// `[controller.robust]`, only for `robust_sat`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<RobustSpec>,
    /// Arithmetic of the controller: `"f64"` (default) or `"f32"`, the core's single-precision
    /// build as a Cortex-M4F's FPU runs it (`pd`, `smc`, `rasmc` on the 2-link arm and on chains;
    /// see [`crate::precision`]).
    #[serde(default)]
    pub precision: Precision,
}

/// Controller kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// PD (+ optional nominal gravity).
    Pd,
    /// Sliding-mode control, eq. (31).
    Smc,
    /// SMC + RBF dead-zone estimator/compensator.
    Rasmc,
    /// Seed 002's discrete PD `−k_p eᵏ − k_d (eᵏ − eᵏ⁻¹)`.
    DiscretePd,
    /// Seed 002's saturated robust law `sat(K₁ x + K₂ f̂)`.
    RobustSat,
    /// Seed 002's actor–critic RBF control, eq. (20).
    ActorCritic,
}

impl ControllerKind {
    /// Every kind, in the order of the schema's documentation.
    pub const ALL: [Self; 6] = [Self::Pd, Self::Smc, Self::Rasmc, Self::DiscretePd, Self::RobustSat, Self::ActorCritic];

    /// Name as written in files.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Pd => "pd",
            Self::Smc => "smc",
            Self::Rasmc => "rasmc",
            Self::DiscretePd => "discrete_pd",
            Self::RobustSat => "robust_sat",
            Self::ActorCritic => "actor_critic",
        }
    }
}

/// `[controller.nominal]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalSpec {
    /// Nominal rigid-body model.
    pub plant: PlantSpec,
    /// Nominal friction `F₀`.
    pub friction: FrictionSpec,
}

/// `[controller.pd]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlidingSpec {
    /// Surface slopes `c` [1/s] > 0 per joint.
    pub c: Vec<f64>,
    /// `K_g` ≥ 0 per joint.
    pub kg: Vec<f64>,
    /// `K_s` ≥ 0 per joint.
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SwitchingKind {
    /// `sgn(s)`
    Sign,
    /// `sat(s/φ)`
    BoundaryLayer,
}

/// Sign of the switching term.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorSpec {
    /// Node centres (command unit), 1..=32.
    pub centres: Vec<f64>,
    /// Width `b` > 0.
    pub width: f64,
    /// `two_b_squared` or `b_squared`.
    pub width_convention: WidthConventionSpec,
    /// Estimator gain `S` > 0 per joint.
    pub s_gain: Vec<f64>,
    /// Compensator gain `T` > 0 per joint.
    pub t_gain: Vec<f64>,
    /// Leakage `K1` ≥ 0.
    pub k1: f64,
    /// Cubic leakage `K2` ≥ 0.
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WcNormSpec {
    /// `‖Ŵ_C‖_F` of the whole weight matrix (as printed).
    Matrix,
    /// This joint's weight vector.
    Joint,
}

/// Gaussian denominator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WidthConventionSpec {
    /// `2 b²`
    TwoBSquared,
    /// `b²`
    BSquared,
}

/// `‖s‖` of eq. (25).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SNormSpec {
    /// `|s_k|`
    Joint,
    /// `‖s‖₂`
    Vector,
}

/// `[metrics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsSpec {
    /// Convergence band \[rad\] > 0 (`convergence_time_s`).
    pub band: f64,
    /// Steady-state window start as a fraction of the duration, in [0, 1).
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsSpec {
    /// Stop as diverged when any `|q_j|` exceeds this \[rad\] > 0.
    pub max_abs_q: f64,
    /// Stop as diverged when any `|q̇_j|` exceeds this \[rad/s\] > 0.
    pub max_abs_dq: f64,
}

/// A scenario error; `Display` is one line naming the file and the field.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{}: cannot read: {}", ol(.file), ol(.message))]
    Io {
        /// Path.
        file: String,
        /// OS message.
        message: String,
    },
    /// TOML syntax or schema error (unknown key, wrong type, missing field).
    #[error("{}{}: {}", ol(.file), ol(.location), ol(.message))]
    Parse {
        /// Path.
        file: String,
        /// `:line:col` where known.
        location: String,
        /// Message from the TOML parser, on one line.
        message: String,
    },
    /// A value outside its allowed range.
    #[error("{}: `{}` = {}: {}", ol(.file), ol(.field), ol(.value), ol(&dzlab_core::error::Allowed::of_text(.value, .allowed).to_string()))]
    Invalid {
        /// Path.
        file: String,
        /// Dotted field path.
        field: String,
        /// Rejected value.
        value: String,
        /// Allowed range.
        allowed: String,
    },
    /// A model or data file referenced by the scenario was rejected.
    #[error("{}: `{}`: {}", ol(.file), ol(.field), ol(.message))]
    File {
        /// The scenario.
        file: String,
        /// Field naming the file.
        field: String,
        /// What is wrong (names the referenced file).
        message: String,
    },
    /// A bad `--set` assignment.
    #[error("{}: --set {}: {}", ol(.file), ol(.assignment), ol(.message))]
    Override {
        /// Path.
        file: String,
        /// The assignment as given.
        assignment: String,
        /// What is wrong.
        message: String,
    },
    /// A run was stopped by the process-wide interrupt request ([`crate::engine::interrupt`]),
    /// so a study's results would be partial.
    #[error("interrupted")]
    Interrupted,
}

/// Prints a loader warning on stderr once per process (a command builds its scenario more than
/// once: checks, then the run).
fn warn_once(line: &str) {
    static SEEN: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
    let mut seen = SEEN.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    if !seen.iter().any(|s| s == line) {
        eprintln!("{line}");
        seen.push(line.to_string());
    }
}

/// `s` with its line breaks as spaces: a [`ScenarioError`] is one line whatever its parts hold
/// (a value written back from a multi-line TOML table, a file name with a newline). Text without
/// line breaks is unchanged.
fn ol(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains(['\n', '\r']) { s.replace(['\n', '\r'], " ").into() } else { s.into() }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, col)
}

/// Parses a scenario text into `T`: TOML syntax, then the `--set` overrides, then the schema
/// (`deny_unknown_fields`). Errors are one line naming the file; without overrides they also give
/// `line:col` and quote the offending line. Shared by every scenario kind.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    file: &str,
    overrides: &[String],
) -> Result<T, ScenarioError> {
    let parse_err = |e: toml::de::Error| {
        let (location, snippet) = match e.span() {
            Some(s) => {
                let (l, c) = line_col(text, s.start);
                let src = text.lines().nth(l - 1).unwrap_or("").trim();
                (format!(":{l}:{c}"), format!(" (in `{src}`)"))
            }
            None => (String::new(), String::new()),
        };
        ScenarioError::Parse { file: file.to_string(), location, message: one_line(e.message()) + &snippet }
    };
    // A huge array is refused on the text, before the TOML parser holds it (issue 22).
    let max = crate::file::MAX_ARRAY_VALUES;
    let too_long = |at: usize| {
        let (l, c) = line_col(text, at);
        ScenarioError::Parse {
            file: file.to_string(),
            location: format!(":{l}:{c}"),
            message: format!(
                "an array of more than {max} values; no scenario field takes that many (a per-joint array holds one value a joint; long data belong in a CSV file the scenario names)"
            ),
        }
    };
    if let Some(at) = crate::file::oversized_array(text, max) {
        return Err(too_long(at));
    }
    for a in overrides {
        if crate::file::oversized_array(&format!("v = {}", a.split_once('=').map_or("", |(_, v)| v)), max).is_some() {
            return Err(ScenarioError::Override {
                file: file.to_string(),
                assignment: a.chars().take(60).collect::<String>() + "…",
                message: format!("an array of more than {max} values; no scenario field takes that many"),
            });
        }
    }
    if overrides.is_empty() {
        // Straight from the text, so schema errors keep their position.
        return toml::from_str(text).map_err(parse_err);
    }
    let mut table: toml::Table = toml::from_str(text).map_err(parse_err)?;
    for a in overrides {
        apply_override(&mut table, a).map_err(|e| ScenarioError::Override {
            file: file.to_string(),
            assignment: a.clone(),
            message: e.to_string(),
        })?;
    }
    T::deserialize(table.clone()).map_err(|e| ScenarioError::Parse {
        file: file.to_string(),
        location: format!(" (after --set {})", overrides.join(" --set ")),
        message: one_line(e.message()) + &table_of_error::<T>(&table),
    })
}

/// ` (in `[header]`)`: the table a deserialization error of `table` is in, found by reading the
/// table back from its own TOML text (where every value has a position); empty for a top-level
/// key or when the text cannot locate it. Names the table of an error after `--set` overrides,
/// whose values have no position in the scenario file.
fn table_of_error<T: serde::de::DeserializeOwned>(table: &toml::Table) -> String {
    let Ok(probe) = toml::to_string(table) else { return String::new() };
    let Some(at) = toml::from_str::<T>(&probe).err().and_then(|e| e.span()).map(|s| s.start.min(probe.len())) else {
        return String::new();
    };
    let line_end = probe[at..].find('\n').map_or(probe.len(), |i| at + i);
    probe[..line_end]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .and_then(|h| h.find(']').map(|i| &h[..=i + usize::from(h.starts_with("[["))]))
        .map(|h| format!(" (in `{h}`)"))
        .unwrap_or_default()
}

impl Scenario {
    /// Reads `path`, applies `overrides` (`key.path=value`, TOML values), deserializes and
    /// validates.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = crate::file::read_scenario(path)
            .map_err(|e| ScenarioError::Io { file: file.clone(), message: e.to_string() })?;
        Self::from_toml_str(&text, &file, overrides)
    }

    /// As [`Scenario::load`], from text; `file` names the source in errors.
    pub fn from_toml_str(text: &str, file: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        let sc: Scenario = parse_toml(text, file, overrides)?;
        sc.build_arm(file)?;
        Ok(sc)
    }

    /// The scenario as TOML (every parameter, after overrides).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("scenario serializes")
    }

    /// Validates and builds the runtime objects of a 2-link scenario (`[plant] kind =
    /// "two_link"`); a chain plant is an error here (use [`Scenario::build_arm`]). `file` names
    /// the source in errors and locates files the scenario refers to.
    pub fn build(&self, file: &str) -> Result<Built, ScenarioError> {
        match self.build_arm(file)? {
            AnyBuilt::TwoLink(b) => Ok(b),
            other => Err(Validator { file }.invalid(
                "plant.kind",
                match &self.plant {
                    PlantSpec::Urdf { .. } | PlantSpec::Dh { .. } => {
                        format!("{} (a chain of {} joints)", plant_kind(&self.plant), other.joints())
                    }
                    p => plant_kind(p).to_string(),
                },
                "\"two_link\" here (this command runs the 2-link arm of study A only)",
            )),
        }
    }

    /// Validates and builds any arm: the 2-link arm, or a chain whose joint count (from its file)
    /// is dispatched onto a monomorphised `N = 1 …` [`MAX_CHAIN_JOINTS`].
    pub fn build_arm(&self, file: &str) -> Result<AnyBuilt, ScenarioError> {
        let v = Validator { file };
        let grid = self.grid(&v)?;
        if self.controller.precision == Precision::F32 && matches!(self.plant, PlantSpec::TwoLinkInertial { .. }) {
            return Err(v.invalid(
                "controller.precision",
                "\"f32\"",
                &format!(
                    "\"f64\" for plant kind = \"{}\" (\"f32\" runs on plant kind = \"two_link\", \"urdf\" or \"dh\")",
                    plant_kind(&self.plant).trim_matches('"')
                ),
            ));
        }
        let nominal = &self.controller.nominal.plant;
        match &self.plant {
            PlantSpec::TwoLink { .. } => {
                let model = v.plant("plant", &self.plant)?;
                let nominal_model = match nominal {
                    PlantSpec::SameAsPlant => model,
                    PlantSpec::TwoLink { .. } => v.plant("controller.nominal.plant", nominal)?,
                    other => {
                        return Err(v.invalid(
                            "controller.nominal.plant.kind",
                            plant_kind(other),
                            "\"two_link\" or \"same_as_plant\" for a two_link plant",
                        ));
                    }
                };
                let built = self.build_with(&v, model, nominal_model, None, grid)?;
                Ok(AnyBuilt::TwoLink(match self.controller.precision {
                    Precision::F64 => built,
                    Precision::F32 => self.lower_to_single(&v, built)?,
                }))
            }
            PlantSpec::TwoLinkInertial { .. } => {
                let model = v.plant_inertial("plant", &self.plant)?;
                let nominal_model = match nominal {
                    PlantSpec::SameAsPlant => model,
                    PlantSpec::TwoLinkInertial { .. } => v.plant_inertial("controller.nominal.plant", nominal)?,
                    other => {
                        return Err(v.invalid(
                            "controller.nominal.plant.kind",
                            plant_kind(other),
                            "\"two_link_inertial\" or \"same_as_plant\" for a two_link_inertial plant",
                        ));
                    }
                };
                Ok(AnyBuilt::TwoLinkInertial(Box::new(self.build_with(&v, model, nominal_model, None, grid)?)))
            }
            PlantSpec::SameAsPlant => Err(v.invalid(
                "plant.kind",
                "\"same_as_plant\"",
                "\"two_link\", \"two_link_inertial\", \"urdf\" or \"dh\" (same_as_plant is for controller.nominal.plant)",
            )),
            PlantSpec::Urdf { .. } | PlantSpec::Dh { .. } => {
                let desc = v.chain("plant", &self.plant)?;
                let nominal_desc = match nominal {
                    PlantSpec::SameAsPlant => None,
                    PlantSpec::Urdf { .. } | PlantSpec::Dh { .. } => {
                        let d = v.chain("controller.nominal.plant", nominal)?;
                        if d.dof() != desc.dof() {
                            return Err(v.invalid(
                                "controller.nominal.plant.file",
                                format!("a chain of {} joints", d.dof()),
                                &format!("a chain of the plant's {} joints", desc.dof()),
                            ));
                        }
                        Some(d)
                    }
                    PlantSpec::TwoLink { .. } | PlantSpec::TwoLinkInertial { .. } => {
                        return Err(v.invalid(
                            "controller.nominal.plant.kind",
                            plant_kind(nominal),
                            "\"urdf\", \"dh\" or \"same_as_plant\" for a chain plant",
                        ));
                    }
                };
                macro_rules! dispatch {
                    ($($n:literal => $var:ident),*) => {
                        match desc.dof() {
                            $($n => {
                                let m = v.chain_model::<$n>("plant", &desc)?;
                                let nm = match &nominal_desc {
                                    Some(d) => v.chain_model::<$n>("controller.nominal.plant", d)?,
                                    None => m,
                                };
                                let built = self.build_with(&v, m, nm, Some(&m), grid)?;
                                Ok(AnyBuilt::$var(Box::new(match self.controller.precision {
                                    Precision::F64 => built,
                                    Precision::F32 => self.lower_chain_to_single(&v, built)?,
                                })))
                            })*
                            k if k <= MAX_HEAP_JOINTS => {
                                Ok(AnyBuilt::Heap(Box::new(self.build_heap(&v, &desc, nominal_desc.as_ref(), grid)?)))
                            }
                            k => Err(v.invalid(
                                "plant.file",
                                format!("{} with {k} joints", plant_file(&self.plant)),
                                &format!("at most {MAX_HEAP_JOINTS} movable joints"),
                            )),
                        }
                    };
                }
                dispatch!(1 => Chain1, 2 => Chain2, 3 => Chain3, 4 => Chain4, 5 => Chain5, 6 => Chain6, 7 => Chain7)
            }
        }
    }

    /// The loop's timing and divergence limits for `substeps` plant steps per period and
    /// `periods` control periods.
    fn sim_config(&self, substeps: usize, periods: usize) -> SimConfig {
        SimConfig {
            control_period: self.timing.control_period,
            substeps,
            periods,
            max_abs_q: self.limits.max_abs_q,
            max_abs_dq: self.limits.max_abs_dq,
        }
    }

    /// A chain of more than [`MAX_CHAIN_JOINTS`] joints, on the heap ([`HeapBuilt`]): PD on the
    /// rigid-body chain, everything else of the scenario validated as for the fixed sizes; what
    /// the heap path does not run is refused naming the field.
    fn build_heap(
        &self,
        v: &Validator,
        desc: &ChainDescription,
        nominal_desc: Option<&ChainDescription>,
        (substeps, periods): (usize, usize),
    ) -> Result<HeapBuilt, ScenarioError> {
        let n = desc.dof();
        let beyond = |field: &str, value: String, allowed: &str| {
            v.invalid(field, value, &format!("{allowed} for a chain of {n} joints (beyond {MAX_CHAIN_JOINTS} joints the heap-sized path runs these only)"))
        };
        let kind = self.controller.kind;
        if !matches!(kind, ControllerKind::Pd | ControllerKind::Smc) {
            return Err(beyond("controller.kind", format!("\"{}\"", kind.as_str()), "\"pd\" or \"smc\""));
        }
        if self.controller.precision != Precision::F64 {
            return Err(beyond("controller.precision", "\"f32\"".into(), "\"f64\""));
        }
        if self.timing.integration != IntegrationSpec::Rk4 {
            return Err(beyond("timing.integration", "\"discrete_eq10\"".into(), "\"rk4\""));
        }
        let sensors = v.sensors(&self.sensor)?;
        let chain_model = |prefix: &str, d: &ChainDescription| {
            d.model_dyn().map_err(|e| ScenarioError::File {
                file: v.file.into(),
                field: format!("{prefix}.file"),
                message: e.to_string(),
            })
        };
        let model = chain_model("plant", desc)?;
        let nominal = match nominal_desc {
            Some(d) => chain_model("controller.nominal.plant", d)?,
            None => model.clone(),
        };
        let (coulomb, viscous) = v.friction_values("friction", &self.friction, n)?;
        let (disturbance, sign) = match &self.disturbance {
            DisturbanceSpec::Sines(s) => (v.signal_list("disturbance", s, n)?, DisturbanceSign::Minus),
            DisturbanceSpec::Tagged(DisturbanceKindSpec::Sines { sign, joints }) => (
                v.signal_list("disturbance.joints", joints, n)?,
                match sign {
                    DisturbanceSignSpec::Minus => DisturbanceSign::Minus,
                    DisturbanceSignSpec::Plus => DisturbanceSign::Plus,
                },
            ),
            DisturbanceSpec::Tagged(DisturbanceKindSpec::StateCos { .. }) => {
                return Err(beyond("disturbance.kind", "\"state_cos\"".into(), "\"sines\""));
            }
        };
        let reference = match &self.reference {
            ReferenceSpec::Sines(s) => {
                HeapReference::Sines { signals: v.signal_list("reference", s, n)?, recurrence: true }
            }
            ReferenceSpec::Tagged(ReferenceKindSpec::Sines { evaluation, joints }) => HeapReference::Sines {
                signals: v.signal_list("reference.joints", joints, n)?,
                recurrence: *evaluation == SinesEvaluationSpec::Recurrence,
            },
            ReferenceSpec::Tagged(ReferenceKindSpec::Table { file, time, columns }) => {
                HeapReference::Table(self.reference_table(v, (file, time, columns), n, periods)?)
            }
            ReferenceSpec::Tagged(ReferenceKindSpec::CartesianLine { .. }) => {
                return Err(beyond("reference.kind", "\"cartesian_line\"".into(), "\"sines\" or \"table\""));
            }
        };
        let q0 = v.joint_values("initial.q", &self.initial.q, f64::NEG_INFINITY, "a finite angle (rad)", n)?;
        let dq0 = v.joint_values("initial.dq", &self.initial.dq, f64::NEG_INFINITY, "a finite velocity (rad/s)", n)?;
        let actuators = self.actuator_list(v, n)?;
        let metrics = self.metric_settings(v)?;
        // The nominal friction is validated as for every kind (PD does not use it).
        let nominal_friction =
            v.friction_values("controller.nominal.friction", &self.controller.nominal.friction, n)?;
        let own = if kind == ControllerKind::Pd { "pd" } else { "sliding" };
        for t in ["pd", "sliding", "estimator", "discrete_pd", "actor", "critic", "learning", "robust"] {
            let present = match t {
                "pd" => self.controller.pd.is_some(),
                "sliding" => self.controller.sliding.is_some(),
                "estimator" => self.controller.estimator.is_some(),
                "discrete_pd" => self.controller.discrete_pd.is_some(),
                "actor" => self.controller.actor.is_some(),
                "critic" => self.controller.critic.is_some(),
                "learning" => self.controller.learning.is_some(),
                _ => self.controller.robust.is_some(),
            };
            if present && t != own {
                return Err(v.invalid(
                    &format!("controller.{t}"),
                    "a table",
                    &format!("absent for kind = \"{}\"", kind.as_str()),
                ));
            }
        }
        let controller = if kind == ControllerKind::Pd {
            let p = self
                .controller
                .pd
                .as_ref()
                .ok_or_else(|| v.invalid("controller.pd", "missing", "a table for kind = \"pd\""))?;
            let kp = v.joint_values("controller.pd.kp", &p.kp, 0.0, ">= 0", n)?;
            let kd = v.joint_values("controller.pd.kd", &p.kd, 0.0, ">= 0", n)?;
            HeapController::Pd(
                PdDyn::new(kp, kd, p.gravity_compensation.then_some(nominal))
                    .map_err(|e| v.param("controller.pd", e))?,
            )
        } else {
            let sl = self
                .controller
                .sliding
                .as_ref()
                .ok_or_else(|| v.invalid("controller.sliding", "missing", "a table for kind = \"smc\""))?;
            let c = v.joint_values("controller.sliding.c", &sl.c, 0.0, "> 0 (1/s)", n)?;
            let kg = v.joint_values("controller.sliding.kg", &sl.kg, 0.0, ">= 0", n)?;
            let ks = v.joint_values("controller.sliding.ks", &sl.ks, 0.0, ">= 0", n)?;
            let boundary_layer = match (sl.switching, &sl.boundary_layer) {
                (SwitchingKind::Sign, _) => None,
                (SwitchingKind::BoundaryLayer, Some(phi)) => {
                    Some(v.joint_values("controller.sliding.boundary_layer", phi, 0.0, "> 0 (rad/s)", n)?)
                }
                (SwitchingKind::BoundaryLayer, None) => return Err(v.missing_boundary_layer()),
            };
            HeapController::Smc(
                SmcDyn::new((c, kg, ks), boundary_layer, sl.switching_sign.into(), nominal, nominal_friction)
                    .map_err(|e| v.param("controller.sliding", e))?,
            )
        };
        Ok(HeapBuilt {
            name: self.name.clone(),
            kind: self.controller.kind,
            sim: self.sim_config(substeps, periods),
            plant: HeapPlant { model, coulomb, viscous, disturbance, sign },
            actuators,
            sensors,
            controller,
            reference,
            q0,
            dq0,
            metrics,
            ik_max_error_m: None,
            loop_check: None,
        })
    }

    /// [`Scenario::build_arm`] forced onto the heap-sized path for a chain of any joint count
    /// (for tests: up to [`MAX_CHAIN_JOINTS`] joints it must give the fixed-size trace bit for bit).
    pub fn build_heap_arm(&self, file: &str) -> Result<HeapBuilt, ScenarioError> {
        let v = Validator { file };
        let grid = self.grid(&v)?;
        let desc = v.chain("plant", &self.plant)?;
        let nominal = match &self.controller.nominal.plant {
            PlantSpec::SameAsPlant => None,
            p => Some(v.chain("controller.nominal.plant", p)?),
        };
        self.build_heap(&v, &desc, nominal.as_ref(), grid)
    }

    /// The 2-link scenario with its controller lowered to single precision ([`crate::precision`]).
    fn lower_to_single(&self, v: &Validator, mut b: Built) -> Result<Built, ScenarioError> {
        use crate::precision::Single;
        let single = match &b.controller {
            AnyController::Pd(c) => precision::lower_pd(c).map(Single::Pd),
            AnyController::Smc(c) => precision::lower_smc(c).map(Single::Smc),
            AnyController::Rasmc(c) => {
                precision::lower_rasmc(c, &self.layer_args(2)).map(|r| Single::Rasmc(Box::new(r)))
            }
            _ => return Err(f32_refused(v, b.kind)),
        }
        .map_err(|e| lower_error(v, e))?;
        b.controller = AnyController::Single(Box::new(SingleCtl::new(single)));
        Ok(b)
    }

    /// A chain scenario with its controller lowered to single precision.
    fn lower_chain_to_single<const N: usize>(
        &self,
        v: &Validator,
        mut b: ArmBuilt<N, ChainModel<N>>,
    ) -> Result<ArmBuilt<N, ChainModel<N>>, ScenarioError> {
        use crate::precision::Single;
        let single = match &b.controller {
            AnyController::Pd(c) => precision::lower_pd(c).map(|c| Single::ChainPd(Box::new(c))),
            AnyController::Smc(c) => precision::lower_smc(c).map(|c| Single::ChainSmc(Box::new(c))),
            AnyController::Rasmc(c) => {
                precision::lower_rasmc(c, &self.layer_args(N)).map(|r| Single::ChainRasmc(Box::new(r)))
            }
            _ => return Err(f32_refused(v, b.kind)),
        }
        .map_err(|e| lower_error(v, e))?;
        b.controller = AnyController::Single(Box::new(SingleCtl::new(single)));
        Ok(b)
    }

    /// The arguments of RASMC's `2 n` RBF layers (every layer is built from the one
    /// `[controller.estimator]`; the `f64` controller keeps `1/den`, not the width).
    fn layer_args(&self, n: usize) -> Vec<precision::LayerArgs> {
        let e = self.controller.estimator.as_ref().expect("a validated RASMC has [controller.estimator]");
        let convention = match e.width_convention {
            WidthConventionSpec::TwoBSquared => WidthConvention::TwoBSquared,
            WidthConventionSpec::BSquared => WidthConvention::BSquared,
        };
        vec![precision::LayerArgs { centres: e.centres.clone(), width: e.width, convention }; 2 * n]
    }

    /// `(substeps, periods)` after checking the timing.
    fn grid(&self, v: &Validator) -> Result<(usize, usize), ScenarioError> {
        if !(1..=1_000_000_000).contains(&self.output.trace_every) {
            return Err(v.invalid(
                "output.trace_every",
                self.output.trace_every,
                "1 ..= 1000000000 (write every N-th control sample)",
            ));
        }
        v.positive("duration", self.duration)?;
        v.positive("timing.control_period", self.timing.control_period)?;
        v.positive("timing.plant_step", self.timing.plant_step)?;
        let ratio = self.timing.control_period / self.timing.plant_step;
        if ratio.round() < 1.0 || (ratio - ratio.round()).abs() > 1e-9 * ratio {
            return Err(v.invalid(
                "timing.plant_step",
                self.timing.plant_step,
                &format!(
                    "a divisor of timing.control_period = {} (T/h a whole number >= 1)",
                    self.timing.control_period
                ),
            ));
        }
        let periods = self.duration / self.timing.control_period;
        if (periods - periods.round()).abs() > 1e-6 * periods.max(1.0) {
            return Err(v.invalid(
                "duration",
                self.duration,
                &format!("a whole number of control periods ({} s)", self.timing.control_period),
            ));
        }
        Ok((ratio.round() as usize, periods.round() as usize))
    }

    /// Builds the runtime objects for `N` joints, true model `model`, nominal model `nominal`;
    /// `chain` is the plant as a chain (for Cartesian references).
    fn build_with<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        v: &Validator,
        model: M,
        nominal: M,
        chain: Option<&ChainModel<N>>,
        (substeps, periods): (usize, usize),
    ) -> Result<ArmBuilt<N, M>, ScenarioError> {
        let friction = v.friction::<N>("friction", &self.friction)?;
        let disturbance = self.disturbance::<N>(v)?;
        let integration = match self.timing.integration {
            IntegrationSpec::Rk4 => Integration::Continuous,
            IntegrationSpec::DiscreteEq10 => Integration::DiscreteEq10,
        };
        let (reference, ik_max_error_m) = self.reference::<N>(v, chain, periods)?;
        let q0 = v.joint_vec::<N>("initial.q", &self.initial.q, f64::NEG_INFINITY, "a finite angle (rad)")?;
        let dq0 = v.joint_vec::<N>("initial.dq", &self.initial.dq, f64::NEG_INFINITY, "a finite velocity (rad/s)")?;
        let list = self.actuator_list(v, N)?;
        let actuators: [Actuator; N] = core::array::from_fn(|j| list[j]);
        let metrics = self.metric_settings(v)?;
        let sensors = v.sensors(&self.sensor)?;
        let controller = v.controller::<N, M>(&self.controller, self.timing.control_period, nominal)?;
        let loop_check = match (&self.controller.kind, &self.controller.discrete_pd) {
            (ControllerKind::DiscretePd | ControllerKind::ActorCritic, Some(pd)) => Some(SampledLoopCheck::of(
                &model,
                &nominal,
                integration,
                pd_gains::<N>(v, pd)?,
                self.timing.control_period,
                &q0,
                (0..=periods).map(|k| reference.sample(k, self.timing.control_period).0),
            )),
            _ => None,
        };
        // The eq. (10) map is one step per control period.
        let substeps = if integration == Integration::DiscreteEq10 { 1 } else { substeps };
        Ok(ArmBuilt {
            name: self.name.clone(),
            kind: self.controller.kind,
            sim: self.sim_config(substeps, periods),
            plant: Plant { model, friction, disturbance, integration },
            actuators,
            sensors,
            controller,
            reference,
            x0: State { q: q0, dq: dq0 },
            metrics,
            ik_max_error_m,
            loop_check,
        })
    }

    /// The `[[actuator]]` chains, validated, for `n` joints.
    fn actuator_list(&self, v: &Validator, n: usize) -> Result<Vec<Actuator>, ScenarioError> {
        if self.actuator.len() != n {
            return Err(v.count_of("actuator", self.actuator.len(), n));
        }
        let mut actuators = vec![Actuator::IDEAL; n];
        for (j, a) in self.actuator.iter().enumerate() {
            let path = format!("actuator[{j}]");
            let saturation = Saturation::new(a.saturation).map_err(|e| v.param(&path, e))?;
            let dead_zone = match a.dead_zone {
                DeadZoneSpec::None => None,
                DeadZoneSpec::Asymmetric {
                    d_plus,
                    d_minus,
                    slope_plus,
                    slope_minus,
                    curvature_plus,
                    curvature_minus,
                    negative_branch,
                } => {
                    if d_plus.is_finite() && d_minus.is_finite() && d_plus < d_minus {
                        return Err(v.invalid(
                            &format!("{path}.dead_zone.d_plus"),
                            d_plus,
                            &format!(">= d_minus = {d_minus}"),
                        ));
                    }
                    let nb = match negative_branch {
                        NegativeBranchSpec::Continuous => NegativeBranch::Continuous,
                        NegativeBranchSpec::AsPrinted => NegativeBranch::AsPrinted,
                    };
                    Some(
                        DeadZone::new(d_plus, d_minus, slope_plus, slope_minus, curvature_plus, curvature_minus, nb)
                            .map_err(|e| v.param(&format!("{path}.dead_zone"), e))?,
                    )
                }
            };
            actuators[j] = Actuator { dead_zone, saturation };
        }
        Ok(actuators)
    }

    /// `[metrics]` and `[limits]`, validated.
    fn metric_settings(&self, v: &Validator) -> Result<MetricSettings, ScenarioError> {
        v.positive("metrics.band", self.metrics.band)?;
        if self.metrics.bands.len() > crate::metrics::MAX_BANDS {
            return Err(v.invalid(
                "metrics.bands",
                format!("{} entries", self.metrics.bands.len()),
                &format!("at most {} bands", crate::metrics::MAX_BANDS),
            ));
        }
        for (i, &b) in self.metrics.bands.iter().enumerate() {
            v.positive(&format!("metrics.bands[{i}]"), b)?;
        }
        let ss = self.metrics.steady_state_start;
        if !(ss.is_finite() && (0.0..1.0).contains(&ss)) {
            return Err(v.invalid("metrics.steady_state_start", ss, "[0, 1) (fraction of the duration)"));
        }
        v.positive("limits.max_abs_q", self.limits.max_abs_q)?;
        v.positive("limits.max_abs_dq", self.limits.max_abs_dq)?;
        Ok(MetricSettings::new(self.metrics.band, ss, &self.metrics.bands))
    }

    /// The plant's disturbance.
    fn disturbance<const N: usize>(&self, v: &Validator) -> Result<Disturbance<N>, ScenarioError> {
        let sign = |s: DisturbanceSignSpec| match s {
            DisturbanceSignSpec::Minus => DisturbanceSign::Minus,
            DisturbanceSignSpec::Plus => DisturbanceSign::Plus,
        };
        Ok(match &self.disturbance {
            DisturbanceSpec::Sines(s) => {
                Disturbance::Sines { signals: v.signals::<N>("disturbance", s)?, sign: DisturbanceSign::Minus }
            }
            DisturbanceSpec::Tagged(DisturbanceKindSpec::Sines { sign: sg, joints }) => {
                Disturbance::Sines { signals: v.signals::<N>("disturbance.joints", joints)?, sign: sign(*sg) }
            }
            DisturbanceSpec::Tagged(DisturbanceKindSpec::StateCos { sign: sg, amplitude, omega }) => {
                v.finite("disturbance.amplitude", *amplitude)?;
                v.finite("disturbance.omega", *omega)?;
                Disturbance::StateCos { amplitude: *amplitude, omega: *omega, sign: sign(*sg) }
            }
        })
    }

    /// A `kind = "table"` reference for `n` joints on the grid of `periods` control periods: the
    /// CSV read and checked (its columns, times covering the run, strictly increasing), each
    /// joint a natural cubic spline sampled at `k T`.
    fn reference_table(
        &self,
        v: &Validator,
        (file, time, columns): (&str, &str, &[String]),
        n: usize,
        periods: usize,
    ) -> Result<ReferenceTableDyn, ScenarioError> {
        let dt = self.timing.control_period;
        if columns.len() != n {
            return Err(v.count_of("reference.columns", columns.len(), n));
        }
        let (t, cols, name) = read_csv_columns(v, "reference.file", file, time, columns)?;
        let end = periods as f64 * dt;
        if t.len() < 2 || t[0] > 0.0 || t[t.len() - 1] < end * (1.0 - 1e-12) {
            return Err(v.invalid(
                "reference.file",
                format!("{name} with times {:?} … {:?}", t.first(), t.last()),
                &format!("at least 2 rows covering [0, duration = {end}] s"),
            ));
        }
        if let Some(i) = t.windows(2).position(|w| w[1] <= w[0]) {
            return Err(v.invalid(
                &format!("reference.file `{time}` row {}", i + 2),
                t[i + 1],
                "strictly increasing times",
            ));
        }
        Ok(ReferenceTableDyn::from_samples(&t, &cols, dt, periods))
    }

    /// The reference on the grid of `periods` control periods, and the IK's largest Cartesian
    /// error \[m\] for a `cartesian_line`.
    fn reference<const N: usize>(
        &self,
        v: &Validator,
        chain: Option<&ChainModel<N>>,
        periods: usize,
    ) -> Result<(Reference<N>, Option<f64>), ScenarioError> {
        let dt = self.timing.control_period;
        match &self.reference {
            ReferenceSpec::Sines(s) => Ok((Reference::Sines(v.signals::<N>("reference", s)?), None)),
            ReferenceSpec::Tagged(ReferenceKindSpec::Sines { evaluation, joints }) => {
                let s = v.signals::<N>("reference.joints", joints)?;
                Ok((
                    match evaluation {
                        SinesEvaluationSpec::Direct => Reference::SinesExact(s),
                        SinesEvaluationSpec::Recurrence => Reference::Sines(s),
                    },
                    None,
                ))
            }
            ReferenceSpec::Tagged(ReferenceKindSpec::Table { file, time, columns }) => {
                let tab = self.reference_table(v, (file, time, columns), N, periods)?;
                Ok((Reference::Table(ReferenceTable::from_table(&tab)), None))
            }
            ReferenceSpec::Tagged(ReferenceKindSpec::CartesianLine {
                start,
                direction,
                length,
                hold_before,
                pass_duration,
                hold_after,
                ik_gains,
                ik_step,
            }) => {
                let Some(model) = chain else {
                    return Err(v.invalid(
                        "reference.kind",
                        "\"cartesian_line\"",
                        "\"cartesian_line\" only with a chain plant (urdf, dh)",
                    ));
                };
                let start = v.joint_vec::<N>("reference.start", start, f64::NEG_INFINITY, "a finite angle (rad)")?;
                if !(direction.iter().all(|x| x.is_finite()) && direction.iter().any(|&x| x != 0.0)) {
                    return Err(v.invalid("reference.direction", format!("{direction:?}"), "a finite non-zero vector"));
                }
                v.positive("reference.length", *length)?;
                v.positive("reference.pass_duration", *pass_duration)?;
                v.positive("reference.ik_step", *ik_step)?;
                for (f, x) in [("reference.hold_before", *hold_before), ("reference.hold_after", *hold_after)] {
                    if !(x.is_finite() && x >= 0.0) {
                        return Err(v.invalid(f, x, ">= 0 (finite)"));
                    }
                }
                for (i, &g) in ik_gains.iter().enumerate() {
                    if !(g.is_finite() && g >= 0.0) {
                        return Err(v.invalid(&format!("reference.ik_gains[{i}]"), g, ">= 0 (finite)"));
                    }
                }
                let ratio = dt / ik_step;
                if ratio.round() < 1.0 || (ratio - ratio.round()).abs() > 1e-9 * ratio {
                    return Err(v.invalid(
                        "reference.ik_step",
                        ik_step,
                        &format!("a divisor of timing.control_period = {dt}"),
                    ));
                }
                let total = hold_before + pass_duration + hold_after;
                if total < self.duration * (1.0 - 1e-12) {
                    return Err(v.invalid(
                        "reference.hold_after",
                        hold_after,
                        &format!("hold_before + pass_duration + hold_after >= duration = {}", self.duration),
                    ));
                }
                // The differential IK is tabulated at every ik_step: bound the table's size (a
                // 6-joint table of 10 million samples is ~1 GB) before computing it.
                let samples = total / ik_step;
                if samples > MAX_IK_SAMPLES {
                    return Err(v.invalid(
                        "reference.ik_step",
                        ik_step,
                        &format!(
                            "a step giving at most {MAX_IK_SAMPLES:e} IK samples over hold_before + pass_duration + hold_after = {total} s (this gives {samples:.3e}): a larger ik_step or a shorter pass"
                        ),
                    ));
                }
                let line = CartesianLine {
                    start,
                    direction: *direction,
                    length: *length,
                    hold_before: *hold_before,
                    pass_duration: *pass_duration,
                    hold_after: *hold_after,
                    kp: ik_gains[0],
                    ko: ik_gains[1],
                    lambda: ik_gains[2],
                    step: *ik_step,
                };
                let (table, err) = line.table(model, dt);
                Ok((Reference::Table(table), Some(err)))
            }
        }
    }
}

/// Most samples of a Cartesian-line reference's IK table (`reference.kind = "cartesian_line"`).
pub const MAX_IK_SAMPLES: f64 = 1e7;

/// `controller.precision = "f32"` for a controller kind the single-precision path does not run.
fn f32_refused(v: &Validator, kind: ControllerKind) -> ScenarioError {
    v.invalid(
        "controller.precision",
        "\"f32\"",
        &format!("\"f64\" for kind = \"{}\" (\"f32\" runs pd, smc or rasmc)", kind.as_str()),
    )
}

/// A parameter valid in `f64` that the single-precision constructors refuse.
fn lower_error(v: &Validator, e: precision::LowerError) -> ScenarioError {
    let table = if e.error.field == "control_period" { "timing" } else { e.table };
    v.invalid(&format!("{table}.{}", e.error.field), e.error.value, &format!("{} (in f32)", e.error.allowed))
}

fn plant_kind(p: &PlantSpec) -> &'static str {
    match p {
        PlantSpec::TwoLink { .. } => "\"two_link\"",
        PlantSpec::TwoLinkInertial { .. } => "\"two_link_inertial\"",
        PlantSpec::Urdf { .. } => "\"urdf\"",
        PlantSpec::Dh { .. } => "\"dh\"",
        PlantSpec::SameAsPlant => "\"same_as_plant\"",
    }
}

fn plant_file(p: &PlantSpec) -> &str {
    match p {
        PlantSpec::Urdf { file, .. } | PlantSpec::Dh { file, .. } => file,
        _ => "",
    }
}

/// `(time, columns, file name)` of a CSV table.
type CsvColumns = (Vec<f64>, Vec<Vec<f64>>, String);

/// Reads a CSV file (`rel` to the scenario, [`read_relative`]) with a header row, through
/// [`crate::csv_input`] (BOM, quoting, `,` separated): the `time` column and the `columns`, as
/// numbers, and the file's name. Errors name the scenario, `field`, the CSV file, the line and
/// the column.
fn read_csv_columns(
    v: &Validator,
    field: &str,
    rel: &str,
    time: &str,
    columns: &[String],
) -> Result<CsvColumns, ScenarioError> {
    let err = |message: String| ScenarioError::File { file: v.file.into(), field: field.into(), message };
    let (text, f) = read_relative(v.file, rel).map_err(|e| err(one_line(&e.to_string())))?;
    let mut rd = crate::csv_input::reader(&text, b',');
    let lines = crate::csv_input::Lines::new(&text);
    let csv_err = |e: csv::Error| {
        let (line, m) = crate::csv_input::describe(&e, &lines);
        err(format!("{f}: line {line}: {m}"))
    };
    let header = rd.headers().map_err(csv_err)?.clone();
    if header.iter().all(str::is_empty) {
        return Err(err(format!("{f}: empty file")));
    }
    let names: Vec<&str> = header.iter().collect();
    let find = |name: &str| {
        names.iter().position(|h| *h == name).ok_or_else(|| {
            err(format!("{f}: no column `{name}` (header: {})", crate::csv_input::one_line(&names.join(","))))
        })
    };
    let it = find(time)?;
    let ic: Vec<usize> = columns.iter().map(|c| find(c)).collect::<Result<_, _>>()?;
    let (mut t, mut cols) = (Vec::new(), vec![Vec::new(); columns.len()]);
    let mut record = csv::StringRecord::new();
    while rd.read_record(&mut record).map_err(csv_err)? {
        if record.len() == 1 && record[0].is_empty() {
            continue;
        }
        let line = record.position().map_or(0, |p| lines.of(p));
        let num = |i: usize| -> Result<f64, ScenarioError> {
            let c = record
                .get(i)
                .ok_or_else(|| err(format!("{f}: line {line}: missing column `{}` (column {})", names[i], i + 1)))?;
            c.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| {
                err(format!(
                    "{f}: line {line}, column `{}` (column {}): `{}` is not a finite number",
                    names[i],
                    i + 1,
                    crate::csv_input::shown(c)
                ))
            })
        };
        t.push(num(it)?);
        for (k, &i) in ic.iter().enumerate() {
            cols[k].push(num(i)?);
        }
    }
    Ok((t, cols, f))
}

/// Why a `--set key.path=value` assignment cannot be applied.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum OverrideError {
    /// No `=`.
    #[error("expected key=value")]
    NoEquals,
    /// An empty segment in the key path.
    #[error("bad key path `{0}`")]
    BadPath(String),
    /// `name[i]` with a bad index.
    #[error("bad index in `{0}`")]
    BadIndex(String),
    /// A path segment that is not a table.
    #[error("`{0}` is not a table")]
    NotATable(String),
    /// An index into something that is not an array.
    #[error("`{0}` is not an array")]
    NotAnArray(String),
    /// An index past the end.
    #[error("index {index} out of range for `{name}` (length {len})")]
    OutOfRange {
        /// The array.
        name: String,
        /// The index given.
        index: usize,
        /// Its length.
        len: usize,
    },
}

/// Applies one `key.path=value` assignment to a TOML table. Path segments are table keys or
/// `name[i]` for arrays; the value is parsed as TOML (a bare word is taken as a string).
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), OverrideError> {
    let (key, raw) = assignment.split_once('=').ok_or(OverrideError::NoEquals)?;
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {}", raw.trim())) {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => toml::Value::String(raw.trim().to_string()),
    };
    let segments: Vec<&str> = key.trim().split('.').collect();
    if segments.iter().any(|s| s.is_empty()) {
        return Err(OverrideError::BadPath(key.to_string()));
    }
    let mut cur: &mut toml::Table = table;
    for (i, seg) in segments.iter().enumerate() {
        let last = i + 1 == segments.len();
        let (name, index) = match seg.split_once('[') {
            Some((n, rest)) => {
                let idx: usize = rest
                    .strip_suffix(']')
                    .and_then(|s| s.parse().ok())
                    .ok_or_else(|| OverrideError::BadIndex(seg.to_string()))?;
                (n, Some(idx))
            }
            None => (*seg, None),
        };
        match index {
            None if last => {
                cur.insert(name.to_string(), value);
                return Ok(());
            }
            None => {
                let entry = cur.entry(name.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
                cur = entry.as_table_mut().ok_or_else(|| OverrideError::NotATable(name.to_string()))?;
            }
            Some(idx) => {
                let arr = cur
                    .get_mut(name)
                    .and_then(|v| v.as_array_mut())
                    .ok_or_else(|| OverrideError::NotAnArray(name.to_string()))?;
                let len = arr.len();
                let slot = arr.get_mut(idx).ok_or_else(|| OverrideError::OutOfRange {
                    name: name.to_string(),
                    index: idx,
                    len,
                })?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                cur = slot.as_table_mut().ok_or_else(|| OverrideError::NotATable(format!("{name}[{idx}]")))?;
            }
        }
    }
    Ok(())
}

/// The value a `--set` key path names in `table` (segments as for [`apply_override`]:
/// table keys, `name[i]` for array elements), if every segment exists and every index is in range.
pub fn get_key<'a>(table: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let key = key.trim();
    if key.is_empty() {
        return None;
    }
    let mut cur = Some(table);
    let mut value = None;
    for seg in key.split('.') {
        let (name, index) = match seg.split_once('[') {
            Some((n, rest)) => (n, Some(rest.strip_suffix(']').and_then(|s| s.parse::<usize>().ok())?)),
            None => (seg, None),
        };
        let mut v = cur?.get(name);
        if let Some(i) = index {
            v = v.and_then(|v| v.as_array()).and_then(|a| a.get(i));
        }
        let v = v?;
        value = Some(v);
        cur = v.as_table();
    }
    value
}

/// Whether the key path of a `--set` assignment (the part before `=`, or the whole string when it
/// has none) names a value present in `table` ([`get_key`]). `controller.estimator.k2` is present
/// in a RASMC scenario, not in a PD one (no `[controller.estimator]`).
pub fn has_key(table: &toml::Table, assignment: &str) -> bool {
    get_key(table, assignment.split_once('=').map_or(assignment, |(k, _)| k)).is_some()
}

/// Validation context: builds errors that name the file. Shared by every scenario kind (arms
/// here and in [`crate::discrete_control`], study B in `teleop`, which adds its own checks in its
/// own `impl Validator` block).
pub(crate) struct Validator<'a> {
    /// The source named in errors.
    pub(crate) file: &'a str,
}

impl Validator<'_> {
    pub(crate) fn invalid(&self, field: &str, value: impl ToString, allowed: &str) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.into(),
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// `switching = "boundary_layer"` without its widths.
    fn missing_boundary_layer(&self) -> ScenarioError {
        self.invalid(
            "controller.sliding.boundary_layer",
            "missing",
            "one width > 0 per joint for switching = \"boundary_layer\"",
        )
    }

    pub(crate) fn param(&self, prefix: &str, e: ParamError) -> ScenarioError {
        self.invalid(&format!("{prefix}.{}", e.field), e.value, e.allowed)
    }

    /// `field` has `len` entries where `n` (one per joint) are needed.
    pub(crate) fn count_of(&self, field: &str, len: usize, n: usize) -> ScenarioError {
        self.invalid(field, format!("{len} entries"), &format!("exactly {n} (one per joint)"))
    }

    pub(crate) fn positive(&self, field: &str, x: f64) -> Result<(), ScenarioError> {
        if x.is_finite() && x > 0.0 { Ok(()) } else { Err(self.invalid(field, x, "> 0 (finite)")) }
    }

    pub(crate) fn finite(&self, field: &str, x: f64) -> Result<(), ScenarioError> {
        if x.is_finite() { Ok(()) } else { Err(self.invalid(field, x, "a finite number")) }
    }

    /// A per-joint vector with every entry finite and ≥ `min`.
    pub(crate) fn joint_vec<const N: usize>(
        &self,
        field: &str,
        xs: &[f64],
        min: f64,
        allowed: &str,
    ) -> Result<Vector<N>, ScenarioError> {
        Ok(Vector::<N>::from_column_slice(&self.joint_values(field, xs, min, allowed, N)?))
    }

    /// [`Self::joint_vec`] for `n` joints known at run time.
    pub(crate) fn joint_values(
        &self,
        field: &str,
        xs: &[f64],
        min: f64,
        allowed: &str,
        n: usize,
    ) -> Result<Vec<f64>, ScenarioError> {
        if xs.len() != n {
            return Err(self.count_of(field, xs.len(), n));
        }
        for (j, &x) in xs.iter().enumerate() {
            if !(x.is_finite() && x >= min) {
                return Err(self.invalid(&format!("{field}[{j}]"), x, allowed));
            }
        }
        Ok(xs.to_vec())
    }

    fn positive_vec<const N: usize>(&self, field: &str, xs: &[f64]) -> Result<Vector<N>, ScenarioError> {
        let v = self.joint_vec::<N>(field, xs, 0.0, "> 0 (finite)")?;
        match v.iter().position(|&x| x <= 0.0) {
            Some(j) => Err(self.invalid(&format!("{field}[{j}]"), v[j], "> 0 (finite)")),
            None => Ok(v),
        }
    }

    /// A [`PerJoint`] value for `n` joints, every entry finite.
    fn per_joint(&self, field: &str, p: &PerJoint, n: usize) -> Result<Vec<f64>, ScenarioError> {
        match p {
            PerJoint::Each(v) if v.len() != n => return Err(self.count_of(field, v.len(), n)),
            _ => {}
        }
        let out: Vec<f64> = (0..n).map(|j| p.get(j)).collect();
        match out.iter().position(|x| !x.is_finite()) {
            Some(j) => Err(self.invalid(&format!("{field}[{j}]"), out[j], "a finite number")),
            None => Ok(out),
        }
    }

    fn plant(&self, prefix: &str, p: &PlantSpec) -> Result<TwoLinkArm, ScenarioError> {
        match *p {
            PlantSpec::TwoLink { m1, m2, l1, l2, g, g1_form } => {
                let form = match g1_form {
                    G1FormSpec::Standard => G1Form::Standard,
                    G1FormSpec::AsPrinted => G1Form::AsPrinted,
                };
                TwoLinkArm::new(m1, m2, l1, l2, g, form).map_err(|e| self.param(prefix, e))
            }
            ref other => Err(self.invalid(&format!("{prefix}.kind"), plant_kind(other), "\"two_link\"")),
        }
    }

    /// A chain plant's description: the file (relative to the scenario's folder) read, its
    /// armature and gravity replaced by the scenario's.
    fn sensors(&self, s: &SensorSpec) -> Result<JointSensors, ScenarioError> {
        if !(1..=dzlab_core::sensor::MAX_WINDOW).contains(&s.velocity_window) {
            return Err(self.invalid("sensor.velocity_window", s.velocity_window, "1 ..= 31 (samples)"));
        }
        let encoder = if s.ppr == 0 { Encoder::EXACT } else { Encoder::new(s.ppr, s.quadrature) };
        let velocity = match s.velocity {
            VelocitySpec::Exact => VelocitySource::Exact,
            VelocitySpec::BackwardDifference => VelocitySource::BackwardDifference { window: s.velocity_window },
        };
        JointSensors::new(encoder, velocity, s.delay_samples).map_err(|e| self.param("sensor", e))
    }

    fn plant_inertial(&self, prefix: &str, p: &PlantSpec) -> Result<TwoLinkInertial, ScenarioError> {
        match *p {
            PlantSpec::TwoLinkInertial { m1, m2, l1, l2, lc1, lc2, i1, i2, g } => {
                TwoLinkInertial::new(m1, m2, l1, l2, lc1, lc2, i1, i2, g).map_err(|e| self.param(prefix, e))
            }
            ref other => Err(self.invalid(&format!("{prefix}.kind"), plant_kind(other), "\"two_link_inertial\"")),
        }
    }

    fn chain(&self, prefix: &str, p: &PlantSpec) -> Result<ChainDescription, ScenarioError> {
        let (file, armature, gravity, urdf) = match p {
            PlantSpec::Urdf { file, tip, inertia, armature, gravity } => {
                (file, armature, gravity, Some((tip, *inertia)))
            }
            PlantSpec::Dh { file, armature, gravity } => (file, armature, gravity, None),
            other => return Err(self.invalid(&format!("{prefix}.kind"), plant_kind(other), "\"urdf\" or \"dh\"")),
        };
        let err = |message: String| ScenarioError::File {
            file: self.file.into(),
            field: format!("{prefix}.file"),
            message: one_line(&message),
        };
        let (text, name) = read_relative(self.file, file).map_err(|e| err(e.to_string()))?;
        // The joint count is bounded before anything beyond parsing (validation is O(n³) in time
        // and O(n²) in memory: a file of 10⁵ joints would otherwise run out of memory).
        let too_many = |n: usize| {
            if n > MAX_HEAP_JOINTS {
                Err(self.invalid(
                    &format!("{prefix}.file"),
                    format!("{file} with {n} joints"),
                    &format!("at most {MAX_HEAP_JOINTS} movable joints"),
                ))
            } else {
                Ok(())
            }
        };
        let mut desc = if let Some((tip, inertia)) = urdf {
            let options = UrdfOptions { tip: tip.clone(), inertia, ..UrdfOptions::default() };
            ChainDescription::from_urdf_str_with(&text, &name, &options).map_err(|e| match e {
                UrdfError::BadTip { .. } | UrdfError::AmbiguousTip { .. } => ScenarioError::File {
                    file: self.file.into(),
                    field: format!("{prefix}.tip"),
                    message: format!("{name}: {e}"),
                },
                e => err(format!("{name}: {e}")),
            })?
        } else {
            let spec = DhSpec::parse(&text, &name).map_err(|e| err(format!("{name}: {e}")))?;
            too_many(spec.links.len())?;
            spec.description().map_err(|e| err(format!("{name}: {e}")))?
        };
        let n = desc.dof();
        too_many(n)?;
        if armature.len() != n {
            return Err(self.invalid(
                &format!("{prefix}.armature"),
                format!("{} entries", armature.len()),
                &format!("exactly {n} (one per joint of {})", name),
            ));
        }
        for (j, &a) in armature.iter().enumerate() {
            if !(a.is_finite() && a >= 0.0) {
                return Err(self.invalid(&format!("{prefix}.armature[{j}]"), a, ">= 0 (kg m^2)"));
            }
        }
        for (i, &g) in gravity.iter().enumerate() {
            self.finite(&format!("{prefix}.gravity[{i}]"), g)?;
        }
        for w in &desc.warnings {
            warn_once(&format!("warning: {}: {name}: {w}", self.file));
        }
        desc.armature = armature.clone();
        desc.gravity = (*gravity).into();
        Ok(desc)
    }

    /// The fixed-size model of a chain whose joint count is `N`.
    fn chain_model<const N: usize>(&self, prefix: &str, d: &ChainDescription) -> Result<ChainModel<N>, ScenarioError> {
        d.model::<N>().map_err(|e| ScenarioError::File {
            file: self.file.into(),
            field: format!("{prefix}.file"),
            message: e.to_string(),
        })
    }

    fn friction<const N: usize>(&self, prefix: &str, f: &FrictionSpec) -> Result<Friction<N>, ScenarioError> {
        let (c, v) = self.friction_values(prefix, f, N)?;
        let (c, v) = (Vector::<N>::from_column_slice(&c), Vector::<N>::from_column_slice(&v));
        Friction::new(c.into(), v.into()).map_err(|e| self.param(prefix, e))
    }

    /// `(coulomb, viscous)` of a `[friction]` table for `n` joints, each ≥ 0.
    fn friction_values(&self, prefix: &str, f: &FrictionSpec, n: usize) -> Result<(Vec<f64>, Vec<f64>), ScenarioError> {
        let c = self.joint_values(&format!("{prefix}.coulomb"), &f.coulomb, 0.0, ">= 0 (N m)", n)?;
        let v = self.joint_values(&format!("{prefix}.viscous"), &f.viscous, 0.0, ">= 0 (N m s/rad)", n)?;
        Ok((c, v))
    }

    pub(crate) fn signals<const N: usize>(
        &self,
        prefix: &str,
        s: &[SignalSpec],
    ) -> Result<JointSignals<N>, ScenarioError> {
        let mut list = self.signal_list(prefix, s, N)?.into_iter();
        Ok(JointSignals(core::array::from_fn(|_| list.next().expect("one signal per joint"))))
    }

    /// One validated sum of sines per joint, for `n` joints.
    pub(crate) fn signal_list(
        &self,
        prefix: &str,
        s: &[SignalSpec],
        n: usize,
    ) -> Result<Vec<SumOfSines>, ScenarioError> {
        if s.len() != n {
            return Err(self.count_of(prefix, s.len(), n));
        }
        let mut out = Vec::with_capacity(n);
        for (j, sig) in s.iter().enumerate() {
            self.finite(&format!("{prefix}[{j}].offset"), sig.offset)?;
            let mut terms = Vec::with_capacity(sig.sines.len());
            for (i, t) in sig.sines.iter().enumerate() {
                let p = format!("{prefix}[{j}].sines[{i}]");
                self.finite(&format!("{p}.amplitude"), t.amplitude)?;
                self.finite(&format!("{p}.omega"), t.omega)?;
                self.finite(&format!("{p}.phase"), t.phase)?;
                terms.push(Sine { amplitude: t.amplitude, omega: t.omega, phase: t.phase });
            }
            out.push(SumOfSines { offset: sig.offset, terms });
        }
        Ok(out)
    }

    fn controller<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        c: &ControllerSpec,
        dt: f64,
        model: M,
    ) -> Result<AnyController<N, M>, ScenarioError> {
        let friction = self.friction::<N>("controller.nominal.friction", &c.nominal.friction)?;
        let nominal = NominalModel { model, friction };
        let kind = c.kind.as_str();
        let missing = |section: &str| {
            self.invalid(&format!("controller.{section}"), "missing", &format!("a table for kind = \"{kind}\""))
        };
        // Each kind's tables; any other table present is an error naming it.
        let present = [
            ("pd", c.pd.is_some()),
            ("sliding", c.sliding.is_some()),
            ("estimator", c.estimator.is_some()),
            ("discrete_pd", c.discrete_pd.is_some()),
            ("actor", c.actor.is_some()),
            ("critic", c.critic.is_some()),
            ("learning", c.learning.is_some()),
            ("robust", c.robust.is_some()),
        ];
        let used: &[&str] = match c.kind {
            ControllerKind::Pd => &["pd"],
            ControllerKind::Smc => &["sliding"],
            ControllerKind::Rasmc => &["sliding", "estimator"],
            ControllerKind::DiscretePd => &["discrete_pd"],
            ControllerKind::RobustSat => &["robust"],
            ControllerKind::ActorCritic => &["discrete_pd", "actor", "critic", "learning"],
        };
        if let Some((t, _)) = present.iter().find(|(t, p)| *p && !used.contains(t)) {
            return Err(self.invalid(&format!("controller.{t}"), "a table", &format!("absent for kind = \"{kind}\"")));
        }
        let model_only =
            matches!(c.kind, ControllerKind::DiscretePd | ControllerKind::RobustSat | ControllerKind::ActorCritic);
        if model_only && friction != Friction::NONE {
            return Err(self.invalid(
                "controller.nominal.friction",
                "non-zero",
                &format!("zero coulomb and viscous for kind = \"{kind}\" (it uses the rigid-body model only)"),
            ));
        }
        match c.kind {
            ControllerKind::Pd => {
                let p = c.pd.as_ref().ok_or_else(|| missing("pd"))?;
                let kp = self.joint_vec::<N>("controller.pd.kp", &p.kp, 0.0, ">= 0")?;
                let kd = self.joint_vec::<N>("controller.pd.kd", &p.kd, 0.0, ">= 0")?;
                let pd = Pd::new(kp, kd, p.gravity_compensation.then_some(model))
                    .map_err(|e| self.param("controller.pd", e))?;
                Ok(AnyController::Pd(pd))
            }
            ControllerKind::Smc => {
                let s = c.sliding.as_ref().ok_or_else(|| missing("sliding"))?;
                Ok(AnyController::Smc(Smc { law: self.sliding::<N, M>(s, nominal)? }))
            }
            ControllerKind::Rasmc => {
                let s = c.sliding.as_ref().ok_or_else(|| missing("sliding"))?;
                let law = self.sliding::<N, M>(s, nominal)?;
                let e = c.estimator.as_ref().ok_or_else(|| missing("estimator"))?;
                let conv = match e.width_convention {
                    WidthConventionSpec::TwoBSquared => WidthConvention::TwoBSquared,
                    WidthConventionSpec::BSquared => WidthConvention::BSquared,
                };
                let layer =
                    RbfLayer::new(&e.centres, &[e.width], conv).map_err(|e| self.param("controller.estimator", e))?;
                let sg = self.positive_vec::<N>("controller.estimator.s_gain", &e.s_gain)?;
                let tg = self.positive_vec::<N>("controller.estimator.t_gain", &e.t_gain)?;
                let wd = self.per_joint("controller.estimator.w_d0", &e.w_d0, N)?;
                let wc = self.per_joint("controller.estimator.w_c0", &e.w_c0, N)?;
                let nn: [DeadZoneNn; N] = core::array::from_fn(|j| DeadZoneNn {
                    estimator: layer,
                    compensator: layer,
                    s_gain: sg[j],
                    t_gain: tg[j],
                    k1: e.k1,
                    k2: e.k2,
                    w_d0: wd[j],
                    w_c0: wc[j],
                });
                let s_norm = match e.s_norm {
                    SNormSpec::Joint => SNorm::Joint,
                    SNormSpec::Vector => SNorm::Vector,
                };
                let wc_norm = match e.wc_norm {
                    WcNormSpec::Matrix => WcNorm::Matrix,
                    WcNormSpec::Joint => WcNorm::Joint,
                };
                let r = Rasmc::new(law, nn, s_norm, wc_norm, dt).map_err(|e| self.param("controller.estimator", e))?;
                Ok(AnyController::Rasmc(r))
            }
            ControllerKind::DiscretePd => {
                let s = c.discrete_pd.as_ref().ok_or_else(|| missing("discrete_pd"))?;
                Ok(AnyController::DiscretePd(discrete_pd::<N>(self, s)?))
            }
            ControllerKind::RobustSat => {
                let r = c.robust.as_ref().ok_or_else(|| missing("robust"))?;
                Ok(AnyController::RobustSat(robust_sat::<N, M>(self, r, dt, model)?))
            }
            ControllerKind::ActorCritic => {
                let pd = c.discrete_pd.as_ref().ok_or_else(|| missing("discrete_pd"))?;
                let a = c.actor.as_ref().ok_or_else(|| missing("actor"))?;
                let cr = c.critic.as_ref().ok_or_else(|| missing("critic"))?;
                let l = c.learning.as_ref().ok_or_else(|| missing("learning"))?;
                Ok(AnyController::ActorCritic(Box::new(actor_critic::<N, M>(self, pd, a, cr, l, dt, model)?)))
            }
        }
    }

    fn sliding<const N: usize, M: Manipulator<N>>(
        &self,
        s: &SlidingSpec,
        nominal: NominalModel<N, M>,
    ) -> Result<SlidingModeLaw<N, M>, ScenarioError> {
        let c = self.positive_vec::<N>("controller.sliding.c", &s.c)?;
        let kg = self.joint_vec::<N>("controller.sliding.kg", &s.kg, 0.0, ">= 0")?;
        let ks = self.joint_vec::<N>("controller.sliding.ks", &s.ks, 0.0, ">= 0")?;
        let switching = match (s.switching, &s.boundary_layer) {
            (SwitchingKind::Sign, _) => Switching::Sign,
            (SwitchingKind::BoundaryLayer, Some(phi)) => {
                Switching::BoundaryLayer(self.positive_vec::<N>("controller.sliding.boundary_layer", phi)?)
            }
            (SwitchingKind::BoundaryLayer, None) => return Err(self.missing_boundary_layer()),
        };
        let law =
            SlidingModeLaw { surface: SlidingSurface { c }, kg, ks, switching, sign: s.switching_sign.into(), nominal };
        law.validate().map_err(|e| self.param("controller.sliding", e))?;
        Ok(law)
    }
}

/// The runtime controller, dispatched by enum (no `Box<dyn>` in the loop). RASMC's inline weight
/// storage makes it the large variant; one value exists per run, so it is not boxed.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum AnyController<const N: usize = JOINTS, M = TwoLinkArm> {
    /// PD.
    Pd(Pd<N, M>),
    /// SMC.
    Smc(Smc<N, M>),
    /// RASMC.
    Rasmc(Rasmc<N, M>),
    /// Seed 002's discrete PD.
    DiscretePd(DiscretePd<N>),
    /// Seed 002's saturated robust law.
    RobustSat(RobustSat<N, M>),
    /// Seed 002's actor–critic (boxed: its networks' state is large).
    ActorCritic(Box<ActorCritic<N, M>>),
    /// A 2-link or chain controller in single precision (`[controller] precision = "f32"`).
    Single(Box<SingleCtl<N>>),
}

/// Calls `$e` with `$k` bound to the concrete controller of an [`AnyController`].
macro_rules! each_controller {
    ($c:expr, $k:ident => $e:expr) => {
        match $c {
            AnyController::Pd($k) => $e,
            AnyController::Smc($k) => $e,
            AnyController::Rasmc($k) => $e,
            AnyController::DiscretePd($k) => $e,
            AnyController::RobustSat($k) => $e,
            AnyController::ActorCritic($k) => {
                let $k = $k.as_ref();
                $e
            }
            AnyController::Single($k) => {
                let $k = $k.as_ref();
                $e
            }
        }
    };
}

/// A validated scenario of `N` joints on the rigid-body model `M`, ready to run.
#[derive(Debug, Clone)]
pub struct ArmBuilt<const N: usize, M> {
    /// Scenario name.
    pub name: String,
    /// Controller kind.
    pub kind: ControllerKind,
    /// Timing.
    pub sim: SimConfig,
    /// True plant.
    pub plant: Plant<N, M>,
    /// Actuators.
    pub actuators: [Actuator; N],
    /// The measurement stage.
    pub sensors: JointSensors,
    /// Controller.
    pub controller: AnyController<N, M>,
    /// Reference.
    pub reference: Reference<N>,
    /// Initial state.
    pub x0: State<N>,
    /// Metric settings.
    pub metrics: MetricSettings,
    /// For a `cartesian_line` reference: the IK's largest distance from the line \[m\].
    pub ik_max_error_m: Option<f64>,
    /// For a controller with a discrete PD part (`discrete_pd`, `actor_critic`): the stability
    /// check of that part under the zero-order hold.
    pub loop_check: Option<SampledLoopCheck>,
}

/// The 2-link arm's built scenario (study A).
pub type Built = ArmBuilt<JOINTS, TwoLinkArm>;

impl<const N: usize, M: Manipulator<N>> ArmBuilt<N, M> {
    /// Runs the scenario through the engine, recording the trace.
    pub fn run(&self) -> RunOutput {
        let mut rec = TraceRecorder::default();
        let termination = self.run_observed(&mut [&mut rec]);
        RunOutput { trace: rec.into_trace(), termination }
    }

    /// Runs the scenario through the engine, feeding every row to `observers`.
    pub fn run_observed(&self, observers: &mut [&mut dyn Observer]) -> Termination {
        fn go<const N: usize, M: Manipulator<N>, C: Controller<N>>(
            b: &ArmBuilt<N, M>,
            controller: &C,
            observers: &mut [&mut dyn Observer],
        ) -> Termination {
            let system = ArmSystem {
                plant: &b.plant,
                actuators: &b.actuators,
                sensors: &b.sensors,
                controller,
                reference: &b.reference,
                x0: b.x0,
                timing: b.sim.timing(),
                limits: b.sim.limits(),
            };
            engine::run(&system, observers)
        }
        each_controller!(&self.controller, k => go(self, k, observers))
    }

    /// The trace's column names (as the run's first call to [`Observer::start`] gives them).
    pub fn columns(&self) -> Vec<String> {
        each_controller!(&self.controller, k => crate::engine::arm::column_names::<N>(k.diagnostic_names()))
    }
}

/// A validated chain scenario of any joint count on the heap ([`HeapArmSystem`]), ready to run.
#[derive(Debug, Clone)]
pub struct HeapBuilt {
    /// Scenario name.
    pub name: String,
    /// Controller kind (`pd` or `smc`).
    pub kind: ControllerKind,
    /// Timing.
    pub sim: SimConfig,
    /// True plant.
    pub plant: HeapPlant,
    /// Actuators, one per joint.
    pub actuators: Vec<Actuator>,
    /// The measurement stage, the same on every joint.
    pub sensors: JointSensors,
    /// Controller.
    pub controller: HeapController,
    /// Reference.
    pub reference: HeapReference,
    /// Initial angles \[rad\].
    pub q0: Vec<f64>,
    /// Initial velocities \[rad/s\].
    pub dq0: Vec<f64>,
    /// Metric settings.
    pub metrics: MetricSettings,
    /// Always `None` (no `cartesian_line` here).
    pub ik_max_error_m: Option<f64>,
    /// Always `None` (no discrete PD part).
    pub loop_check: Option<SampledLoopCheck>,
}

impl HeapBuilt {
    fn system(&self) -> HeapArmSystem<'_> {
        HeapArmSystem {
            plant: &self.plant,
            actuators: &self.actuators,
            sensors: &self.sensors,
            controller: &self.controller,
            reference: &self.reference,
            q0: &self.q0,
            dq0: &self.dq0,
            timing: self.sim.timing(),
            limits: self.sim.limits(),
        }
    }

    /// Runs the scenario through the engine, recording the trace.
    pub fn run(&self) -> RunOutput {
        let mut rec = TraceRecorder::default();
        let termination = self.run_observed(&mut [&mut rec]);
        RunOutput { trace: rec.into_trace(), termination }
    }

    /// Runs the scenario through the engine, feeding every row to `observers`.
    pub fn run_observed(&self, observers: &mut [&mut dyn Observer]) -> Termination {
        engine::run(&self.system(), observers)
    }

    /// The trace's column names.
    pub fn columns(&self) -> Vec<String> {
        crate::engine::arm::column_names_n(self.q0.len(), &[])
    }
}

/// A built scenario of any arm: the closed-form 2-link arm, or a chain with its joint count as a
/// type parameter (boxed: the chain variants hold their models inline). The 2-link variant is kept
/// inline, as [`Scenario::build`] hands it out by value; one value exists per run.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum AnyBuilt {
    /// `[plant] kind = "two_link"`.
    TwoLink(Built),
    /// `[plant] kind = "two_link_inertial"` (seed 002's arm).
    TwoLinkInertial(Box<ArmBuilt<2, TwoLinkInertial>>),
    /// A 1-joint chain.
    Chain1(Box<ArmBuilt<1, ChainModel<1>>>),
    /// A 2-joint chain.
    Chain2(Box<ArmBuilt<2, ChainModel<2>>>),
    /// A 3-joint chain.
    Chain3(Box<ArmBuilt<3, ChainModel<3>>>),
    /// A 4-joint chain.
    Chain4(Box<ArmBuilt<4, ChainModel<4>>>),
    /// A 5-joint chain.
    Chain5(Box<ArmBuilt<5, ChainModel<5>>>),
    /// A 6-joint chain.
    Chain6(Box<ArmBuilt<6, ChainModel<6>>>),
    /// A 7-joint chain.
    Chain7(Box<ArmBuilt<7, ChainModel<7>>>),
    /// A chain of more than [`MAX_CHAIN_JOINTS`] joints (heap-sized, PD).
    Heap(Box<HeapBuilt>),
}

macro_rules! each_built {
    ($self:expr, $b:ident => $e:expr) => {
        match $self {
            AnyBuilt::TwoLink($b) => $e,
            AnyBuilt::TwoLinkInertial($b) => $e,
            AnyBuilt::Chain1($b) => $e,
            AnyBuilt::Chain2($b) => $e,
            AnyBuilt::Chain3($b) => $e,
            AnyBuilt::Chain4($b) => $e,
            AnyBuilt::Chain5($b) => $e,
            AnyBuilt::Chain6($b) => $e,
            AnyBuilt::Chain7($b) => $e,
            AnyBuilt::Heap($b) => $e,
        }
    };
}

impl AnyBuilt {
    /// Runs the scenario.
    pub fn run(&self) -> RunOutput {
        each_built!(self, b => b.run())
    }

    /// Runs the scenario through the engine, feeding every row to `observers`.
    pub fn run_observed(&self, observers: &mut [&mut dyn Observer]) -> Termination {
        each_built!(self, b => b.run_observed(observers))
    }

    /// The trace's column names.
    pub fn columns(&self) -> Vec<String> {
        each_built!(self, b => b.columns())
    }

    /// Runs and computes the SPEC metrics (`name` = the scenario's name).
    pub fn run_with_metrics(&self, name: &str) -> (RunOutput, crate::metrics::RunMetrics) {
        let output = self.run();
        let metrics = crate::metrics::RunMetrics::compute(
            name,
            self.kind().as_str(),
            output.termination.kind(),
            &output.trace,
            self.joints(),
            self.metrics(),
        );
        (output, metrics)
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        each_built!(self, b => b.actuators.len())
    }

    /// Controller kind.
    pub fn kind(&self) -> ControllerKind {
        each_built!(self, b => b.kind)
    }

    /// Metric settings.
    pub fn metrics(&self) -> &MetricSettings {
        each_built!(self, b => &b.metrics)
    }

    /// Timing and limits.
    pub fn sim(&self) -> &SimConfig {
        each_built!(self, b => &b.sim)
    }

    /// For a `cartesian_line` reference: the IK's largest distance from the line \[m\].
    pub fn ik_max_error_m(&self) -> Option<f64> {
        each_built!(self, b => b.ik_max_error_m)
    }

    /// The sampled-loop check of a discrete PD part (`discrete_pd`, `actor_critic`).
    pub fn loop_check(&self) -> Option<&SampledLoopCheck> {
        each_built!(self, b => b.loop_check.as_ref())
    }
}
