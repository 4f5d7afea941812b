//! # Study B: master–slave arms with dead zones (seed 001) — the rig in the one scenario schema
//!
//! A study-B scenario is an ordinary scenario file (TOML, `deny_unknown_fields`, every value
//! stated) whose plant is the master–slave rig: `[plant] kind = "master_slave"` — two identical
//! planar 2-DOF arms (seed 001: "the slave device including the motors is an exact replica of the
//! master"; planar, so no gravity term, as in its eqs. 1–2). The other tables are the arm
//! schema's, with the rig's contents:
//!
//! - `[actuator]`: the motor drive of every joint (`gain`, `limit`) and the true dead zones,
//!   `[[actuator.master]]` / `[[actuator.slave]]`, one per joint (eq. 4 notation);
//! - `[sensor]`: the encoders and the differentiation windows;
//! - `[initial] q`: both arms at rest in this pose;
//! - `[controller] kind` picks the stage:
//!   - `"excitation_pd"` — stage 1 (Fig. 3): each arm tracks `[[reference]]` under the PD law
//!     (16) (`[controller.excitation_pd]`) while the sign-split RLS (7–15), `[estimator] kind =
//!     "dead_zone_rls"`, estimates every actuator's dead zone from encoder angles; the result is
//!     a [`params::DeadZoneParams`] file;
//!   - `"teleop_passivity"` — stage 2: the passivity-based SMC (17–46, `[controller.passivity]`)
//!     with or without the inverse dead zone (47–49, `[controller.idz]`) built from stage-1
//!     estimates (`[controller.estimates]` or `controller.estimates_file`); an operator model
//!     (`[operator]`) drives the master, the slave optionally touches an object
//!     (`[environment]`), and the two sides exchange their states over the delayed `[channel]`;
//!     `[metrics] sync_start` opens the window of the sync-error metrics.
//!
//! A table of the other stage is an error naming it. Loading is `parse → --set overrides →
//! deserialize → validate`; every failure is a one-line [`ScenarioError`] naming the file, the
//! field and the allowed range. Trace columns follow the SPEC contract with the prefixes `m_`
//! (master) and `s_` (slave); see [`run`].

pub mod identify;
pub mod params;
pub mod run;

use crate::scenario::Validator as V;
use crate::scenario::{Document, LimitsSpec, ScenarioError, SignalSpec, TimingSpec};
use crate::signal::JointSignals;
use crate::studies::teleop::{ReproduceSpec, Stage1Study, Stage2Study};
use dzlab_core::actuator::DeadZone;
use dzlab_core::actuator::Friction;
use dzlab_core::control::teleop::{Drive, ExcitationPd, MC_STABILITY_LIMIT, PassivitySmc, mc_eigen_range};
use dzlab_core::dynamics::{DynamicsTerms, G1Form, Manipulator, TwoLinkArm, TwoLinkInertial};
use dzlab_core::estimator::{DeadZoneRls, Gate, ReceivedTorque, Rls2};
use dzlab_core::sensor::{Encoder, MAX_WINDOW};
use dzlab_core::{ParamError, Vector};
use params::DeadZoneParams;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Joints per arm.
pub const JOINTS: usize = 2;

/// A teleoperation-study scenario as written in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TeleopScenario {
    /// Short identifier, used in reports.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Simulated time \[s\], a whole number of control periods.
    pub duration: f64,
    /// Seed of the encoder noise.
    pub seed: u64,
    /// Controller period (seed 001: 200 Hz) and RK4 step.
    pub timing: TimingSpec,
    /// `[plant]`: the rig (`kind = "master_slave"`); both arms are this arm.
    pub plant: ArmSpec,
    /// `[actuator]`: the drives and the true dead zones of both arms.
    pub actuator: RigActuatorSpec,
    /// Encoders and differentiation.
    pub sensor: SensorSpec,
    /// `[initial]`: the pose both arms start in, at rest.
    pub initial: RigInitialSpec,
    /// `[[reference]]`: stage 1's joint reference `q_d(t)` \[rad\], the same for both arms
    /// (`excitation_pd` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<Vec<SignalSpec>>,
    /// `[controller]`: the stage and its law.
    pub controller: RigControllerSpec,
    /// `[estimator]`: stage 1's dead-zone RLS (`excitation_pd` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimator: Option<RlsSpec>,
    /// `[channel]`: the communication channel of stage 2 (`teleop_passivity` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<ChannelSpec>,
    /// `[operator]`: the human operator on the master (`teleop_passivity` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub operator: Option<OperatorSpec>,
    /// `[environment]`: what the slave touches (`teleop_passivity` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub environment: Option<EnvironmentSpec>,
    /// `[metrics]`: the window of the sync-error metrics (`teleop_passivity` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<RigMetricsSpec>,
    /// Divergence limits.
    pub limits: LimitsSpec,
    /// `[reproduce]`: what `dzlab reproduce teleop` runs on top of this file. Its form is the
    /// stage's: with `controller.kind = "excitation_pd"` stage 1's table (the stage-1 variants,
    /// the claims' tolerances), with `"teleop_passivity"` stage 2's (delays, operator cases,
    /// contact object and operator, Fig. 11 timing, sensitivity rows, tolerances). Read and
    /// checked when the file is loaded, by every command (an unknown key is an error naming it,
    /// with its line); only `dzlab reproduce teleop` runs it.
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "reproduce_later")]
    #[schemars(with = "Option<crate::studies::teleop::ReproduceSpec>")]
    pub reproduce: Option<ReproduceSpec>,
}

/// `[reproduce]` in the derived `Deserialize` of [`TeleopScenario`]: accepted as any value and
/// left `None`, because its form depends on `controller.kind`, which serde has not necessarily
/// read yet. [`TeleopScenario::from_document`] (the one loader: `load`, `from_toml_str`, `dzlab
/// run`, `sweep`, `compare`) reads it afterwards as the stage's table, from the positioned
/// document, so its errors keep their line and column.
fn reproduce_later<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<ReproduceSpec>, D::Error> {
    serde::de::IgnoredAny::deserialize(d)?;
    Ok(None)
}

/// `[plant]` of a study-B scenario (`kind = "master_slave"`): the planar 2-link arm of both
/// sides (no gravity). With `m1, m2, l1, l2` only: point
/// masses at the link ends ([`TwoLinkArm`], seed 000's model). With the centres of mass and link
/// inertias (`lc1, lc2, i1, i2`, all four) and/or rotor inertias: the general two-link model
/// ([`TwoLinkInertial`], the model of study C's `two_link_inertial` plant) with the rotor
/// inertias added to the diagonal of `M`; point masses are `lc = l`, `i = 0` there. Joint
/// friction (`friction`) acts on both arms and is part of the model the controllers and the
/// identifier use (the paper's arms are known: its stage 1 identifies only the dead zones).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    /// `"master_slave"`: the rig of two replica arms and the delayed channel.
    pub kind: RigKind,
    /// Link masses \[kg\] > 0 (at the link ends unless `lc1`/`lc2` place them).
    pub m1: f64,
    /// \[kg\] > 0
    pub m2: f64,
    /// Link lengths \[m\] > 0
    pub l1: f64,
    /// \[m\] > 0
    pub l2: f64,
    /// Joint → centre of mass of link 1 \[m\] ≥ 0 (with `lc2`, `i1`, `i2`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lc1: Option<f64>,
    /// Joint → centre of mass of link 2 \[m\] ≥ 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lc2: Option<f64>,
    /// Inertia of link 1 about its centre of mass \[kg·m²\] ≥ 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub i1: Option<f64>,
    /// Inertia of link 2 about its centre of mass \[kg·m²\] ≥ 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub i2: Option<f64>,
    /// Rotor inertia reflected to each joint (gear ratio² × motor inertia) \[kg·m²\] ≥ 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor: Option<[f64; JOINTS]>,
    /// Joint friction `F_c sgn(q̇) + F_v q̇` per joint (default none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<ArmFrictionSpec>,
}

/// `[plant] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RigKind {
    /// Seed 001's master–slave rig.
    MasterSlave,
}

/// `[plant.friction]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ArmFrictionSpec {
    /// Coulomb level per joint \[N·m\] ≥ 0.
    pub coulomb: [f64; JOINTS],
    /// Viscous coefficient per joint \[N·m·s/rad\] ≥ 0.
    pub viscous: [f64; JOINTS],
}

/// The rigid-body model of study B's arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ArmLinks {
    /// Point masses at the link ends.
    PointMass(TwoLinkArm),
    /// The general two-link model plus rotor inertias on the diagonal of `M` \[kg·m²\].
    General {
        /// Links.
        links: TwoLinkInertial,
        /// Rotor inertia per joint \[kg·m²\].
        rotor: [f64; JOINTS],
    },
}

/// Study B's arm (both sides): rigid body and joint friction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeleopArm {
    /// `M`, `C` (and `G = 0`: planar).
    pub links: ArmLinks,
    /// Joint friction; `None` without `[plant] friction`.
    pub friction: Option<Friction<JOINTS>>,
}

impl TeleopArm {
    /// Point masses, no friction.
    pub const fn point_mass(arm: TwoLinkArm) -> Self {
        Self { links: ArmLinks::PointMass(arm), friction: None }
    }

    /// `tau + F(q̇)`: a torque with the joint friction added (the model-based terms cancel it);
    /// `tau` itself without friction (bit for bit).
    #[inline]
    pub fn with_friction(&self, tau: Vector<JOINTS>, dq: &Vector<JOINTS>) -> Vector<JOINTS> {
        match &self.friction {
            Some(f) => tau + f.torque(dq),
            None => tau,
        }
    }
}

impl Manipulator<JOINTS> for TeleopArm {
    #[inline]
    fn terms(&self, q: &Vector<JOINTS>, dq: &Vector<JOINTS>) -> DynamicsTerms<JOINTS> {
        match &self.links {
            ArmLinks::PointMass(a) => a.terms(q, dq),
            ArmLinks::General { links, rotor } => {
                let mut t = links.terms(q, dq);
                t.mass[(0, 0)] += rotor[0];
                t.mass[(1, 1)] += rotor[1];
                t
            }
        }
    }

    #[inline]
    fn forward_dynamics(&self, q: &Vector<JOINTS>, dq: &Vector<JOINTS>, tau: &Vector<JOINTS>) -> Vector<JOINTS> {
        match &self.links {
            ArmLinks::PointMass(a) => a.forward_dynamics(q, dq, tau),
            ArmLinks::General { .. } => self.terms(q, dq).forward(dq, tau),
        }
    }
}

/// `[actuator]` of the rig: one drive model for every joint of both arms (the slave "including
/// the motors is an exact replica"), and each drive's true dead zone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RigActuatorSpec {
    /// Joint torque per command unit \[N·m/%\] > 0.
    pub gain: f64,
    /// Command limit \[%\] > 0.
    pub limit: f64,
    /// `[[actuator.master]]`: the master's dead zones, one per joint.
    pub master: Vec<LinearDeadZone>,
    /// `[[actuator.slave]]`: the slave's dead zones, one per joint.
    pub slave: Vec<LinearDeadZone>,
}

/// One drive's linear dead zone in seed 001's notation (eq. 4): band `[−h⁻, h⁺]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LinearDeadZone {
    /// `m⁺` > 0
    pub slope_plus: f64,
    /// `h⁺` ≥ 0 \[%\]
    pub offset_plus: f64,
    /// `m⁻` > 0
    pub slope_minus: f64,
    /// `h⁻` ≥ 0 \[%\]
    pub offset_minus: f64,
}

impl LinearDeadZone {
    /// The core model (`d⁺ = h⁺`, `d⁻ = −h⁻`).
    pub fn to_dead_zone(&self) -> Result<DeadZone, ParamError> {
        DeadZone::linear(self.offset_plus, -self.offset_minus, self.slope_plus, self.slope_minus)
    }

    /// `[m⁺, h⁺, m⁻, h⁻]`.
    pub fn as_array(&self) -> [f64; 4] {
        [self.slope_plus, self.offset_plus, self.slope_minus, self.offset_minus]
    }
}

/// `[sensor]` of the rig: the encoders, their noise and the differentiation windows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "RigSensorSpec")]
pub struct SensorSpec {
    /// Encoder pulses per revolution (0 = exact angles).
    pub ppr: u32,
    /// Quadrature decoding (×4 counts).
    pub quadrature: bool,
    /// Standard deviation of white angle noise added before quantisation \[rad\] ≥ 0.
    pub noise_std: f64,
    /// Window `w` \[samples\] of the causal velocity `(q_k − q_{k−w})/(wT)` used by controllers.
    pub velocity_window: usize,
    /// Window `w` \[samples\] of the causal acceleration used by the feedback (19).
    pub acceleration_window: usize,
    /// Window `w` \[samples\] of the centred, time-aligned differences used by the RLS (8) and
    /// by the interaction-torque estimates (50–51).
    pub identification_window: usize,
}

/// `[initial]` of the rig.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RigInitialSpec {
    /// Initial angles of both arms \[rad\] (at rest, synchronised).
    pub q: Vec<f64>,
}

/// `[controller]` of the rig: `kind` picks the stage; each kind reads its own tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RigControllerSpec {
    /// `excitation_pd` (stage 1) or `teleop_passivity` (stage 2).
    pub kind: RigControllerKind,
    /// Accept estimates whose `unidentified` list is not empty (directions stage 1 or `dzlab
    /// identify` did not identify: their 95 % interval is not within the bound, or they were
    /// never excited). Default `false`: such estimates are refused, naming the directions
    /// (`teleop_passivity` only).
    #[serde(default)]
    pub allow_unidentified: bool,
    /// Dead-zone estimates used by the IDZ and by (50–51): a parameters file written by stage 1
    /// (path relative to the scenario file) …
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimates_file: Option<String>,
    /// `[controller.excitation_pd]`: eq. (16) (`excitation_pd` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub excitation_pd: Option<ExcitationPdSpec>,
    /// `[controller.passivity]`: eqs. (29–34), (45) (`teleop_passivity` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub passivity: Option<SmcSpec>,
    /// `[controller.idz]`: the inverse dead zone's schedule (`teleop_passivity` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub idz: Option<IdzSpec>,
    /// … or `[controller.estimates]`, inline values (exactly one of the two).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimates: Option<DeadZoneParams>,
}

/// `[controller] kind` of the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RigControllerKind {
    /// Stage 1: the excitation PD (16) on each arm, the dead-zone RLS listening.
    ExcitationPd,
    /// Stage 2: the passivity-based synchronising SMC (17–46) with the inverse dead zone.
    TeleopPassivity,
}

impl RigControllerKind {
    /// Both stages.
    pub const ALL: [Self; 2] = [Self::ExcitationPd, Self::TeleopPassivity];

    /// The name in files.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::ExcitationPd => "excitation_pd",
            Self::TeleopPassivity => "teleop_passivity",
        }
    }
}

/// `[controller.excitation_pd]`: the PD law (16) of stage 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ExcitationPdSpec {
    /// `K_p` of eq. (16) per joint \[N·m/rad\] > 0.
    pub kp: Vec<f64>,
    /// `C_D` of eq. (16) per joint \[N·m·s/rad\] > 0.
    pub cd: Vec<f64>,
    /// Factor on the amplitude of every `[[reference]]` sinusoid (the excitation) > 0, default
    /// 1: lower it when a direction is reported `drive saturated` (the arm then needs less torque
    /// to follow, so the PD command stays within `actuator.limit` more often).
    #[serde(default = "one")]
    pub excitation_scale: f64,
}

fn one() -> f64 {
    1.0
}

fn two() -> f64 {
    2.0
}

/// `[estimator]` of stage 1: the sign-split dead-zone RLS (7–15).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RlsSpec {
    /// `"dead_zone_rls"`.
    pub kind: EstimatorKind,
    /// Forgetting factor `λ ∈ (0, 1]`.
    pub lambda: f64,
    /// Initial covariance `p0 I`, > 0.
    pub p0: f64,
    /// Initial slope guess (both directions) > 0.
    pub slope0: f64,
    /// Initial offset guess \[%\] ≥ 0 (above the true offsets, see `DeadZoneRls::theta0`).
    pub offset0: f64,
    /// `evidence` (default of dzlab: gate on a proven bound of the band, independent of the
    /// initial guess), `gated` (gate on the current estimate, capped at the initial guess: needs
    /// a guess above the true offsets) or `literal` (split by the sign of τ as printed).
    pub gate: GateSpec,
    /// Minimum joint speed of the gate \[rad/s\] ≥ 0.
    pub min_speed: f64,
    /// `evidence` gate only: the acceleration noise the proof must beat \[rad/s²\] > 0. A window
    /// proves that joint `j`'s command left the band when `|y_j| > min_accel · Σ_k |M_jk(q)| /
    /// gain`, the largest received torque that an error of `min_accel` in every `q̈_k` can fake;
    /// choose it above the peak quantisation noise of the differentiated `q̈`, `2 D / (w T)²` for
    /// `D` rad per count and a `w`-sample window. Required with `gate = "evidence"`, ignored by
    /// the other gates.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_accel: Option<f64>,
    /// How the window's received torque `y` (eq. 8) is computed from the sampled angles:
    /// `momentum` (Euler–Lagrange form over the window: `M(q)` moves with the arm, exact for the
    /// kernel-weighted torque; see `dzlab_core::estimator::received_torque`) or `centred`
    /// (`M q̈ + C q̇` frozen at the window's centre: biased when another joint accelerates hard
    /// inside the window).
    pub received_torque: ReceivedTorqueSpec,
    /// Stop rule: `‖P‖_F` below this in both directions \[-\] > 0.
    pub stop_threshold: f64,
    /// Freeze an actuator's estimates once its stop rule is met (Fig. 3).
    pub stop_on_convergence: bool,
    /// The verdict's bound \[%\] > 0, default 2: a direction is `identified` only when the 95 %
    /// half-widths of its slope and its offset (the RLS covariance `P` scaled by the residual
    /// variance, `dzlab_core::estimator::DeadZoneRls::confidence`) are both within this share of
    /// their estimates; otherwise `not identified` with the reason (not excited, drive saturated
    /// X % of the window, interval too wide). The stop rule only freezes; it no longer decides.
    #[serde(default = "two")]
    pub identified_within: f64,
    /// Windows beyond the band with the drive at `actuator.limit` somewhere in the window:
    /// `exclude` (default) leaves them out of the regression, `include` learns from them as from
    /// any other (exact only for a drive whose limit is a clean clamp of the command). Either
    /// way they are counted, and a direction not identified with most of its windows saturated is
    /// reported `drive saturated`.
    #[serde(default)]
    pub saturated: SaturatedSpec,
}

/// `[estimator] saturated`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SaturatedSpec {
    /// Leave windows with the drive at its limit out of the regression.
    #[default]
    Exclude,
    /// Learn from them.
    Include,
}

/// `[estimator] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// Seed 001's sign-split RLS of the dead-zone slopes and offsets.
    DeadZoneRls,
}

/// `[estimator] received_torque`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ReceivedTorqueSpec {
    /// `ReceivedTorque::Momentum`.
    Momentum,
    /// `ReceivedTorque::Centred`.
    Centred,
}

impl ReceivedTorqueSpec {
    /// The core's form.
    pub fn form(self) -> ReceivedTorque {
        match self {
            Self::Momentum => ReceivedTorque::Momentum,
            Self::Centred => ReceivedTorque::Centred,
        }
    }
}

/// RLS sample selection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum GateSpec {
    /// Learn only beyond a proven bound of the band and while moving (`Gate::Evidence`).
    Evidence,
    /// Learn only outside the estimated band and while moving.
    Gated,
    /// Split by the sign of `τ` (seed 001 as printed; biased).
    Literal,
}

/// `[channel]`: the communication channel between master and slave.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    /// One-way delay in each direction \[s\], a whole number of control periods.
    pub delay: f64,
}

/// `[metrics]` of stage 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RigMetricsSpec {
    /// Start of the window of the sync-error metrics, fraction of the duration in `[0, 1)`.
    pub sync_start: f64,
}

/// `[controller.idz]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct IdzSpec {
    /// `off`, `on` or `switch` (off before `switch_time`, on after: Fig. 11).
    pub mode: IdzMode,
    /// Switch time \[s\] (used by `switch`).
    pub switch_time: f64,
}

/// IDZ schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum IdzMode {
    /// Never.
    Off,
    /// Always.
    On,
    /// From `switch_time` on.
    Switch,
}

/// `[controller.passivity]`: eqs. (29–34), (45).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SmcSpec {
    /// `α_Lock` per joint \[1/s\] > 0.
    pub alpha_lock: Vec<f64>,
    /// `α_shape` per joint \[1/s\] > 0.
    pub alpha_shape: Vec<f64>,
    /// `n` > 1.
    pub n: f64,
    /// `γ_L` \[rad/s²\] ≥ 0.
    pub gamma_lock: f64,
    /// `γ_S` \[rad/s²\] ≥ 0.
    pub gamma_shape: f64,
    /// `ε_L` \[rad/s\] > 0.
    pub eps_lock: f64,
    /// `ε_S` \[rad/s\] > 0.
    pub eps_shape: f64,
    /// `M_{m.c}` diagonal \[kg·m²\].
    pub mc_master: Vec<f64>,
    /// `M_{s.c}` diagonal \[kg·m²\].
    pub mc_slave: Vec<f64>,
    /// Apply the acceleration feedback (19–20).
    pub acceleration_feedback: bool,
    /// Admissibility bound of `M_c` with the acceleration feedback: every eigenvalue of
    /// `M(q)⁻¹ M_c` must lie in `(0, mc_bound)` over all poses; `(0, 2]`, default 2 (the
    /// stability limit of (19) with a one-sample-old `q̈`).
    #[serde(default = "mc_bound_default")]
    pub mc_bound: f64,
    /// What the acceleration feedback (19–20) uses before the causal `q̈` exists: the second
    /// difference over `w = sensor.acceleration_window` samples needs `2w + 1` angles, so for
    /// the first `2w` samples (`t < 2wT`) there is no measured `q̈`. The paper does not say.
    /// `zero` (default): `q̈ = 0` there, so `τ_{i.2} = C(q, q̇) q̇` (both arms start at rest,
    /// where `q̈ = 0` is the true value at `t = 0`; dzlab's behaviour from the start, kept so
    /// results stay as they were); `feedback_off`: no `τ_{i.2}` at all until `q̈` exists (as with
    /// `acceleration_feedback = false` for those samples).
    #[serde(default)]
    pub acceleration_startup: AccelerationStartup,
}

/// `[controller.passivity] acceleration_startup`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum AccelerationStartup {
    /// `q̈ = 0` in (19–20) until the window is full.
    #[default]
    Zero,
    /// No acceleration feedback until the window is full.
    FeedbackOff,
}

/// `[operator] damping_form`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum HandDamping {
    /// `B (q̇_h − q̇_m)`: the hand damps the motion relative to its intended motion.
    #[default]
    Relative,
    /// `−B q̇_m`: the hand damps the master's absolute velocity.
    Absolute,
}

fn mc_bound_default() -> f64 {
    MC_STABILITY_LIMIT
}

/// `[operator]`: `T_h,j = clamp(K (q_h,j − q_m,j) + B (q̇_h,j − q̇_m,j), ±limit)` on the
/// active joints, with the intended motion `q_h(t)` (`damping_form` and `ramp` name the other
/// readings: `−B q̇_m`, and a hand target that moves from the initial pose to `q_h` over `ramp`
/// seconds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OperatorSpec {
    /// Joints the hand acts on (seed 001 eq. 1: joint 2 only; Fig. 9: both).
    pub active: Vec<bool>,
    /// Hand stiffness per joint \[N·m/rad\] ≥ 0.
    pub stiffness: Vec<f64>,
    /// Hand damping per joint \[N·m·s/rad\] ≥ 0.
    pub damping: Vec<f64>,
    /// Torque bound `ρ₁` \[N·m\] > 0.
    pub limit: f64,
    /// Intended motion per joint \[rad\].
    pub intent: Vec<SignalSpec>,
    /// Hand-target ramp \[s\] ≥ 0: the hand pulls towards `q_0 + s(t) (q_h(t) − q_0)` (`q_0` =
    /// `initial.q`, `s = min(t / ramp, 1)`, target velocity `s q̇_h + (q_h − q_0) / ramp` while
    /// `t < ramp`), so a motion that does not start at the initial pose is taken up gradually.
    /// Default 0: `q_h(t)` itself from `t = 0` (the paper states no start-up; the built-in
    /// intent starts at the initial pose, so there is no jump to ramp).
    #[serde(default)]
    pub ramp: f64,
    /// The hand's damping term: `relative` (default), `B (q̇_h − q̇_m)`, the spring–damper
    /// towards the intended motion (with `q_h` it moves with, the hand does not brake the motion
    /// it intends; dzlab's reading from the start, kept so results stay as they were), or
    /// `absolute`, `−B q̇_m` (a hand that damps every motion of the master, intended or not).
    #[serde(default)]
    pub damping_form: HandDamping,
}

/// `[environment]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EnvironmentSpec {
    /// Free motion (`T_E = 0`).
    None,
    /// A passive, firm object: one-sided spring–damper on one slave joint, active while
    /// `q_j > position`: `T_E = −min(0, …)`-clamped `−k (q − q_w) − b q̇` (never pulls).
    Wall {
        /// Joint, 1-based.
        joint: usize,
        /// Contact angle \[rad\].
        position: f64,
        /// \[N·m/rad\] > 0
        stiffness: f64,
        /// \[N·m·s/rad\] ≥ 0
        damping: f64,
    },
}

impl EnvironmentSpec {
    /// The joint the object acts on (1-based), `None` for free motion.
    pub fn joint(&self) -> Option<usize> {
        match *self {
            EnvironmentSpec::None => None,
            EnvironmentSpec::Wall { joint, .. } => Some(joint),
        }
    }
}

/// Runtime form of a validated scenario.
#[derive(Debug, Clone)]
pub struct TeleopBuilt {
    /// Name.
    pub name: String,
    /// Arm model (both arms).
    pub arm: TeleopArm,
    /// Drive.
    pub drive: Drive,
    /// True dead zones `[master, slave][joint]`.
    pub truth: [[DeadZone; JOINTS]; 2],
    /// Encoder.
    pub encoder: Encoder,
    /// Noise std \[rad\].
    pub noise_std: f64,
    /// Windows `(velocity, acceleration, identification)`.
    pub windows: (usize, usize, usize),
    /// Control period \[s\].
    pub period: f64,
    /// RK4 steps per period.
    pub substeps: usize,
    /// Number of periods.
    pub periods: usize,
    /// Seed.
    pub seed: u64,
    /// Divergence limits `(|q|, |q̇|)`.
    pub limits: (f64, f64),
    /// Mode.
    pub mode: BuiltMode,
}

/// Built mode.
#[derive(Debug, Clone)]
pub enum BuiltMode {
    /// Stage 1.
    Identification {
        /// Eq. (16).
        pd: ExcitationPd<JOINTS>,
        /// Reference.
        reference: JointSignals<JOINTS>,
        /// Initial angles.
        q0: Vector<JOINTS>,
        /// Estimator.
        rls: DeadZoneRls,
        /// Stop threshold.
        stop_threshold: f64,
        /// Freeze on convergence.
        stop_on_convergence: bool,
        /// Evidence gate's acceleration noise bound \[rad/s²\] (0 for the other gates).
        min_accel: f64,
        /// How `y` is computed.
        received_torque: ReceivedTorque,
        /// Leave windows with the drive at its limit out of the regression.
        exclude_saturated: bool,
        /// The verdict's bound on the relative 95 % half-widths \[%\].
        identified_within: f64,
    },
    /// Stage 2.
    Teleoperation(Box<BuiltTeleop>),
}

/// Built stage 2.
#[derive(Debug, Clone)]
pub struct BuiltTeleop {
    /// Delay \[samples\].
    pub delay: usize,
    /// IDZ schedule: on from this time (∞ = never).
    pub idz_from: f64,
    /// Estimates `[master, slave][joint]`.
    pub estimates: [[DeadZone; JOINTS]; 2],
    /// Controller.
    pub smc: PassivitySmc<JOINTS>,
    /// Acceleration feedback on.
    pub acceleration_feedback: bool,
    /// Operator active joints.
    pub active: [bool; JOINTS],
    /// Hand stiffness.
    pub stiffness: Vector<JOINTS>,
    /// Hand damping.
    pub damping: Vector<JOINTS>,
    /// Hand torque limit.
    pub limit: f64,
    /// Intended motion.
    pub intent: JointSignals<JOINTS>,
    /// Hand-target ramp \[s\] (0: none).
    pub ramp: f64,
    /// Hand damping form.
    pub damping_form: HandDamping,
    /// Acceleration feedback before the causal `q̈` exists.
    pub acceleration_startup: AccelerationStartup,
    /// Environment.
    pub environment: EnvironmentSpec,
    /// Initial angles.
    pub q0: Vector<JOINTS>,
    /// Metric window start fraction.
    pub metrics_start: f64,
}

impl V<'_> {
    fn pos(&self, field: &str, x: f64) -> Result<f64, ScenarioError> {
        if x.is_finite() && x > 0.0 { Ok(x) } else { Err(self.invalid(field, x, "> 0 (finite)")) }
    }
    fn nonneg(&self, field: &str, x: f64) -> Result<f64, ScenarioError> {
        if x.is_finite() && x >= 0.0 { Ok(x) } else { Err(self.invalid(field, x, ">= 0 (finite)")) }
    }
    fn vec(&self, field: &str, xs: &[f64], min: f64, strict: bool) -> Result<Vector<JOINTS>, ScenarioError> {
        if xs.len() != JOINTS {
            return Err(self.invalid(field, format!("{} entries", xs.len()), "exactly 2 (one per joint)"));
        }
        for (j, &x) in xs.iter().enumerate() {
            let ok = x.is_finite() && if strict { x > min } else { x >= min };
            if !ok {
                let allowed = if min == f64::NEG_INFINITY {
                    "a finite number".to_string()
                } else {
                    format!("{} {min} (finite)", if strict { ">" } else { ">=" })
                };
                return Err(self.invalid(&format!("{field}[{j}]"), x, &allowed));
            }
        }
        Ok(Vector::<JOINTS>::from_column_slice(xs))
    }
    fn dead_zones(&self, prefix: &str, d: &[LinearDeadZone]) -> Result<[DeadZone; JOINTS], ScenarioError> {
        if d.len() != JOINTS {
            return Err(self.invalid(prefix, format!("{} entries", d.len()), "exactly 2 (one per joint)"));
        }
        let mut out = [DeadZone::seed000(); JOINTS];
        for (j, z) in d.iter().enumerate() {
            let p = format!("{prefix}[{j}]");
            self.nonneg(&format!("{p}.offset_plus"), z.offset_plus)?;
            self.nonneg(&format!("{p}.offset_minus"), z.offset_minus)?;
            self.pos(&format!("{p}.slope_plus"), z.slope_plus)?;
            self.pos(&format!("{p}.slope_minus"), z.slope_minus)?;
            out[j] = z.to_dead_zone().map_err(|e| self.param(&p, e))?;
        }
        Ok(out)
    }
    fn arm(&self, a: &ArmSpec) -> Result<TeleopArm, ScenarioError> {
        let inertial = [("lc1", a.lc1), ("lc2", a.lc2), ("i1", a.i1), ("i2", a.i2)];
        let given = inertial.iter().filter(|(_, x)| x.is_some()).count();
        let links = if given == 0 && a.rotor.is_none() {
            ArmLinks::PointMass(
                TwoLinkArm::new(a.m1, a.m2, a.l1, a.l2, 0.0, G1Form::Standard).map_err(|e| self.param("plant", e))?,
            )
        } else {
            if given != 0 && given != 4 {
                let (missing, _) = inertial.iter().find(|(_, x)| x.is_none()).expect("one is missing");
                return Err(self.invalid(
                    &format!("plant.{missing}"),
                    "missing",
                    "lc1, lc2, i1 and i2 together (m, kg m^2; or none of them: point masses at the link ends)",
                ));
            }
            // Point masses at the link ends in the general model: lc = l, i = 0.
            let [lc1, lc2, i1, i2] =
                [a.lc1.unwrap_or(a.l1), a.lc2.unwrap_or(a.l2), a.i1.unwrap_or(0.0), a.i2.unwrap_or(0.0)];
            let links = TwoLinkInertial::new(a.m1, a.m2, a.l1, a.l2, lc1, lc2, i1, i2, 0.0)
                .map_err(|e| self.param("plant", e))?;
            let rotor = a.rotor.unwrap_or([0.0; JOINTS]);
            for (j, &r) in rotor.iter().enumerate() {
                self.nonneg(&format!("plant.rotor[{j}]"), r)?;
            }
            ArmLinks::General { links, rotor }
        };
        let friction = match &a.friction {
            None => None,
            Some(f) => {
                for j in 0..JOINTS {
                    self.nonneg(&format!("plant.friction.coulomb[{j}]"), f.coulomb[j])?;
                    self.nonneg(&format!("plant.friction.viscous[{j}]"), f.viscous[j])?;
                }
                Some(Friction::new(f.coulomb, f.viscous).map_err(|e| self.param("plant.friction", e))?)
            }
        };
        Ok(TeleopArm { links, friction })
    }
    /// An `[operator]` table (`prefix`: where it is written) validated.
    fn operator(&self, prefix: &str, o: &OperatorSpec) -> Result<Hand, ScenarioError> {
        if o.active.len() != JOINTS {
            return Err(self.invalid(&format!("{prefix}.active"), format!("{} entries", o.active.len()), "exactly 2"));
        }
        Ok(Hand {
            active: [o.active[0], o.active[1]],
            stiffness: self.vec(&format!("{prefix}.stiffness"), &o.stiffness, 0.0, false)?,
            damping: self.vec(&format!("{prefix}.damping"), &o.damping, 0.0, false)?,
            limit: self.pos(&format!("{prefix}.limit"), o.limit)?,
            intent: self.signals(&format!("{prefix}.intent"), &o.intent)?,
            ramp: self.nonneg(&format!("{prefix}.ramp"), o.ramp)?,
        })
    }
    fn window(&self, field: &str, w: usize) -> Result<usize, ScenarioError> {
        if (1..=MAX_WINDOW).contains(&w) {
            Ok(w)
        } else {
            Err(self.invalid(field, w, &format!("1 ..= {MAX_WINDOW} (samples)")))
        }
    }
}

/// A validated `[operator]`.
struct Hand {
    active: [bool; JOINTS],
    stiffness: Vector<JOINTS>,
    damping: Vector<JOINTS>,
    limit: f64,
    intent: JointSignals<JOINTS>,
    ramp: f64,
}

/// Checks an `[operator]` table written at `prefix` of `file` (e.g.
/// `reproduce.contact_operator`) as the rig's `[operator]` is checked.
pub fn check_operator(file: &str, prefix: &str, o: &OperatorSpec) -> Result<(), ScenarioError> {
    V { file }.operator(prefix, o).map(|_| ())
}

impl TeleopScenario {
    /// Reads `path`, applies `overrides`, deserializes and validates.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::Io { file: file.clone(), message: e.to_string() })?;
        let sc = Self::from_toml_str(&text, &file, overrides)?;
        sc.build(path)?;
        Ok(sc)
    }

    /// Parses and deserializes (no range validation of the rig; see [`TeleopScenario::build`]).
    /// Every table is a plain struct (its `kind` a field), so a schema error keeps its line and
    /// column.
    pub fn from_toml_str(text: &str, file: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        Self::from_document(&Document::parse(text, file)?, overrides)
    }

    /// The scenario of a parsed document with `overrides` applied: every table, then
    /// `[reproduce]` as the table of the stage `controller.kind` names ([`Stage1Study`] or
    /// [`Stage2Study`], `deny_unknown_fields`), with its ranges checked
    /// ([`ReproduceSpec::check`]). So a misspelt key anywhere in the file, `[reproduce]` included,
    /// is an error with the file, `line:col`, the key and the allowed ones, before any command
    /// writes anything.
    pub fn from_document(doc: &Document<'_>, overrides: &[String]) -> Result<Self, ScenarioError> {
        let mut sc: Self = doc.deserialize(overrides)?;
        // A table of the other stage is named first (a `--set controller.kind=…` that switches
        // the stage reads as that, not as an unknown key of the other stage's `[reproduce]`).
        sc.check_stage_tables(&V { file: doc.file() })?;
        sc.reproduce = match sc.controller.kind {
            RigControllerKind::ExcitationPd => {
                doc.part::<Stage1Study>("reproduce", overrides)?.map(ReproduceSpec::Stage1)
            }
            RigControllerKind::TeleopPassivity => {
                doc.part::<Stage2Study>("reproduce", overrides)?.map(ReproduceSpec::Stage2)
            }
        };
        if let Some(r) = &sc.reproduce {
            r.check(doc.file())?;
        }
        Ok(sc)
    }

    /// The scenario as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("scenario serializes")
    }

    /// Each stage reads its own tables; a table of the other stage is named, not ignored.
    fn check_stage_tables(&self, v: &V<'_>) -> Result<(), ScenarioError> {
        let c = &self.controller;
        let kind = c.kind;
        let stage_tables: [(&str, bool, RigControllerKind); 10] = [
            ("reference", self.reference.is_some(), RigControllerKind::ExcitationPd),
            ("estimator", self.estimator.is_some(), RigControllerKind::ExcitationPd),
            ("controller.excitation_pd", c.excitation_pd.is_some(), RigControllerKind::ExcitationPd),
            ("channel", self.channel.is_some(), RigControllerKind::TeleopPassivity),
            ("operator", self.operator.is_some(), RigControllerKind::TeleopPassivity),
            ("environment", self.environment.is_some(), RigControllerKind::TeleopPassivity),
            ("metrics", self.metrics.is_some(), RigControllerKind::TeleopPassivity),
            ("controller.passivity", c.passivity.is_some(), RigControllerKind::TeleopPassivity),
            ("controller.idz", c.idz.is_some(), RigControllerKind::TeleopPassivity),
            (
                "controller.estimates",
                c.estimates.is_some() || c.estimates_file.is_some() || c.allow_unidentified,
                RigControllerKind::TeleopPassivity,
            ),
        ];
        for (table, present, owner) in stage_tables {
            if present && owner != kind {
                return Err(v.invalid(
                    table,
                    "given",
                    &format!(
                        "absent with controller.kind = \"{}\" (it belongs to controller.kind = \"{}\")",
                        kind.as_str(),
                        owner.as_str()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Validates and builds. `path` locates the scenario (for `estimates_file`).
    pub fn build(&self, path: &Path) -> Result<TeleopBuilt, ScenarioError> {
        let file = path.display().to_string();
        let v = V { file: &file };
        v.pos("duration", self.duration)?;
        let period = v.pos("timing.control_period", self.timing.control_period)?;
        let h = v.pos("timing.plant_step", self.timing.plant_step)?;
        if self.timing.integration != crate::scenario::IntegrationSpec::Rk4 {
            return Err(v.invalid(
                "timing.integration",
                "\"discrete_eq10\"",
                "\"rk4\" (the master-slave rig integrates both arms with RK4)",
            ));
        }
        let ratio = period / h;
        if ratio.round() < 1.0 || (ratio - ratio.round()).abs() > 1e-9 * ratio {
            return Err(v.invalid(
                "timing.plant_step",
                h,
                &format!("a divisor of timing.control_period = {period} (T/h a whole number >= 1)"),
            ));
        }
        let periods = self.duration / period;
        if (periods - periods.round()).abs() > 1e-6 * periods.max(1.0) {
            return Err(v.invalid(
                "duration",
                self.duration,
                &format!("a whole number of control periods ({period} s)"),
            ));
        }
        let arm = v.arm(&self.plant)?;
        let act = &self.actuator;
        let drive = Drive::new(act.gain, act.limit).map_err(|e| v.param("actuator", e))?;
        let truth = [v.dead_zones("actuator.master", &act.master)?, v.dead_zones("actuator.slave", &act.slave)?];
        let s = &self.sensor;
        v.nonneg("sensor.noise_std", s.noise_std)?;
        let windows = (
            v.window("sensor.velocity_window", s.velocity_window)?,
            v.window("sensor.acceleration_window", s.acceleration_window)?,
            v.window("sensor.identification_window", s.identification_window)?,
        );
        let encoder = if s.ppr == 0 { Encoder::EXACT } else { Encoder::new(s.ppr, s.quadrature) };
        let limits =
            (v.pos("limits.max_abs_q", self.limits.max_abs_q)?, v.pos("limits.max_abs_dq", self.limits.max_abs_dq)?);
        if self.limits.joints == crate::joint_limits::JointLimitMode::Stop {
            return Err(v.invalid(
                "limits.joints",
                "\"stop\"",
                "\"warn\" or \"ignore\" for study B (its 2-link arms have no position limits, so a run could never stop at one)",
            ));
        }
        let q0 = v.vec("initial.q", &self.initial.q, f64::NEG_INFINITY, false)?;
        let c = &self.controller;
        let kind = c.kind;
        self.check_stage_tables(&v)?;
        fn required<'a, T>(
            v: &V<'_>,
            x: &'a Option<T>,
            table: &str,
            kind: RigControllerKind,
        ) -> Result<&'a T, ScenarioError> {
            x.as_ref().ok_or_else(|| {
                v.invalid(
                    table,
                    "missing",
                    &format!("a `[{table}]` table (required with controller.kind = \"{}\")", kind.as_str()),
                )
            })
        }
        let mode = match kind {
            RigControllerKind::ExcitationPd => {
                let pd = required(&v, &c.excitation_pd, "controller.excitation_pd", kind)?;
                let kp = v.vec("controller.excitation_pd.kp", &pd.kp, 0.0, true)?;
                let cd = v.vec("controller.excitation_pd.cd", &pd.cd, 0.0, true)?;
                let mut reference = v.signals("reference", required(&v, &self.reference, "reference", kind)?)?;
                let scale = v.pos("controller.excitation_pd.excitation_scale", pd.excitation_scale)?;
                for s in reference.0.iter_mut() {
                    for term in s.terms.iter_mut() {
                        term.amplitude *= scale;
                    }
                }
                let r = required(&v, &self.estimator, "estimator", kind)?;
                let identified_within = v.pos("estimator.identified_within", r.identified_within)?;
                let rls2 = Rls2::new(r.lambda).map_err(|e| v.param("estimator", e))?;
                v.pos("estimator.slope0", r.slope0)?;
                v.nonneg("estimator.offset0", r.offset0)?;
                v.nonneg("estimator.min_speed", r.min_speed)?;
                let stop_threshold = v.pos("estimator.stop_threshold", r.stop_threshold)?;
                let mut min_accel = 0.0;
                let gate = match (r.gate, r.min_accel) {
                    (GateSpec::Evidence, Some(a)) => {
                        min_accel = v.pos("estimator.min_accel", a)?;
                        Gate::Evidence { min_speed: r.min_speed }
                    }
                    (GateSpec::Evidence, None) => {
                        return Err(v.invalid(
                            "estimator.min_accel",
                            "missing",
                            "> 0 (rad/s^2, finite), required with gate = \"evidence\"",
                        ));
                    }
                    // The other gates do not use `min_accel` (a file may keep it, so that a `--set
                    // estimator.gate=...` variant of an evidence-gated file stays valid).
                    (GateSpec::Gated, _) => Gate::Gated { min_speed: r.min_speed },
                    (GateSpec::Literal, _) => Gate::Literal,
                };
                let rls = DeadZoneRls { rls: rls2, gate, theta0: [r.slope0, r.slope0 * r.offset0], p0: r.p0 };
                rls.validate().map_err(|e| v.param("estimator", e))?;
                BuiltMode::Identification {
                    pd: ExcitationPd { kp, cd },
                    reference,
                    q0,
                    rls,
                    stop_threshold,
                    stop_on_convergence: r.stop_on_convergence,
                    min_accel,
                    received_torque: r.received_torque.form(),
                    exclude_saturated: r.saturated == SaturatedSpec::Exclude,
                    identified_within,
                }
            }
            RigControllerKind::TeleopPassivity => {
                let ch = required(&v, &self.channel, "channel", kind)?;
                let d = v.nonneg("channel.delay", ch.delay)? / period;
                if (d - d.round()).abs() > 1e-9 * d.max(1.0) {
                    return Err(v.invalid(
                        "channel.delay",
                        ch.delay,
                        &format!("a whole number of control periods ({period} s)"),
                    ));
                }
                let delay = d.round() as usize;
                if delay >= run::MAX_DELAY {
                    return Err(v.invalid("channel.delay", ch.delay, &format!("< {} control periods", run::MAX_DELAY)));
                }
                let idz = required(&v, &c.idz, "controller.idz", kind)?;
                let idz_from = match idz.mode {
                    IdzMode::Off => f64::INFINITY,
                    IdzMode::On => f64::NEG_INFINITY,
                    IdzMode::Switch => v.nonneg("controller.idz.switch_time", idz.switch_time)?,
                };
                let est = match (&c.estimates_file, &c.estimates) {
                    (Some(f), None) => {
                        let p = resolve(path, f);
                        let est = DeadZoneParams::load(&p).map_err(|e| {
                            v.invalid(
                                "controller.estimates_file",
                                f,
                                &format!("a parameters file from stage 1 or `dzlab identify` ({e})"),
                            )
                        })?;
                        // A one-arm `dzlab identify` file: say how to get both arms in one.
                        for (arm, d) in [("master", &est.master), ("slave", &est.slave)] {
                            if d.is_empty() {
                                return Err(v.invalid(
                                    "controller.estimates_file",
                                    format!("{f} (no [[{arm}]] estimates: one arm's file)"),
                                    "a file with both arms' estimates (stage 1's params.toml, or `dzlab identify --arm both` on a log of both arms)",
                                ));
                            }
                        }
                        est
                    }
                    (None, Some(e)) => e.clone(),
                    _ => {
                        return Err(v.invalid(
                            "controller.estimates",
                            "both or neither of estimates / estimates_file",
                            "exactly one of them",
                        ));
                    }
                };
                if !est.unidentified.is_empty() && !c.allow_unidentified {
                    return Err(v.invalid(
                        "controller.estimates",
                        format!("unidentified directions ({})", est.unidentified.join("; ")),
                        "identified estimates (identify again with more excitation, or set controller.allow_unidentified = true)",
                    ));
                }
                let estimates = [
                    v.dead_zones("controller.estimates.master", &est.master)?,
                    v.dead_zones("controller.estimates.slave", &est.slave)?,
                ];
                let p = required(&v, &c.passivity, "controller.passivity", kind)?;
                let smc = PassivitySmc {
                    alpha_lock: v.vec("controller.passivity.alpha_lock", &p.alpha_lock, 0.0, true)?,
                    alpha_shape: v.vec("controller.passivity.alpha_shape", &p.alpha_shape, 0.0, true)?,
                    n: p.n,
                    gamma_lock: p.gamma_lock,
                    gamma_shape: p.gamma_shape,
                    eps_lock: p.eps_lock,
                    eps_shape: p.eps_shape,
                    mc_master: v.vec("controller.passivity.mc_master", &p.mc_master, 0.0, true)?,
                    mc_slave: v.vec("controller.passivity.mc_slave", &p.mc_slave, 0.0, true)?,
                    period,
                };
                smc.validate().map_err(|e| v.param("controller.passivity", e))?;
                let bound = p.mc_bound;
                if !(bound.is_finite() && bound > 0.0 && bound <= MC_STABILITY_LIMIT) {
                    return Err(v.invalid(
                        "controller.passivity.mc_bound",
                        bound,
                        "(0, 2]: the eigenvalues of M(q)^-1 M_c must stay below 2 for (19) to be stable; a smaller bound keeps a margin",
                    ));
                }
                if p.acceleration_feedback {
                    for (name, mc) in [("mc_master", &smc.mc_master), ("mc_slave", &smc.mc_slave)] {
                        let (lo, hi) = mc_eigen_range(&arm, mc);
                        if !(lo > 0.0 && hi < bound) {
                            return Err(v.invalid(
                                &format!("controller.passivity.{name}"),
                                format!("[{}, {}] (eigenvalues of M(q)^-1 M_c in [{lo:.3}, {hi:.3}])", mc[0], mc[1]),
                                &format!(
                                    "eigenvalues of M(q)^-1 M_c in (0, {bound}) for all poses (controller.passivity.mc_bound; eq. 19 stable below 2); reduce M_c"
                                ),
                            ));
                        }
                    }
                }
                let o = required(&v, &self.operator, "operator", kind)?;
                let hand = v.operator("operator", o)?;
                let environment = *required(&v, &self.environment, "environment", kind)?;
                if let EnvironmentSpec::Wall { joint, position, stiffness, damping } = environment {
                    if !(1..=JOINTS).contains(&joint) {
                        return Err(v.invalid("environment.joint", joint, "1 or 2"));
                    }
                    if !position.is_finite() {
                        return Err(v.invalid("environment.position", position, "a finite angle (rad)"));
                    }
                    v.pos("environment.stiffness", stiffness)?;
                    v.nonneg("environment.damping", damping)?;
                }
                let sync_start = required(&v, &self.metrics, "metrics", kind)?.sync_start;
                if !(sync_start.is_finite() && (0.0..1.0).contains(&sync_start)) {
                    return Err(v.invalid("metrics.sync_start", sync_start, "[0, 1) (fraction of the duration)"));
                }
                BuiltMode::Teleoperation(Box::new(BuiltTeleop {
                    delay,
                    idz_from,
                    estimates,
                    smc,
                    acceleration_feedback: p.acceleration_feedback,
                    active: hand.active,
                    stiffness: hand.stiffness,
                    damping: hand.damping,
                    limit: hand.limit,
                    intent: hand.intent,
                    ramp: hand.ramp,
                    damping_form: o.damping_form,
                    acceleration_startup: p.acceleration_startup,
                    environment,
                    q0,
                    metrics_start: sync_start,
                }))
            }
        };
        Ok(TeleopBuilt {
            name: self.name.clone(),
            arm,
            drive,
            truth,
            encoder,
            noise_std: s.noise_std,
            windows,
            period,
            substeps: ratio.round() as usize,
            periods: periods.round() as usize,
            seed: self.seed,
            limits,
            mode,
        })
    }
}

/// `f` relative to the folder of `scenario` (absolute paths unchanged).
pub fn resolve(scenario: &Path, f: &str) -> PathBuf {
    let p = Path::new(f);
    if p.is_absolute() { p.to_path_buf() } else { scenario.parent().unwrap_or(Path::new(".")).join(p) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn builtin(name: &str) -> (&'static str, String) {
        let path = format!("scenarios/{name}");
        (crate::builtin::get(&path).expect("built in"), crate::builtin::label(&path))
    }

    /// `(line, col)` (1-based) of the first occurrence of `needle` in `text`.
    fn position(text: &str, needle: &str) -> String {
        let at = text.find(needle).unwrap_or_else(|| panic!("{needle} not in the text"));
        let line = text[..at].matches('\n').count() + 1;
        let col = at - text[..at].rfind('\n').map_or(0, |i| i + 1) + 1;
        format!(":{line}:{col}")
    }

    #[test]
    fn every_builtin_rig_file_parses_with_its_stage_reproduce_table() {
        let mut rigs = 0;
        for (path, text) in crate::builtin::FILES {
            let Some(name) = path.strip_prefix("scenarios/") else { continue };
            if name.contains('/') || !name.ends_with(".toml") {
                continue;
            }
            let label = crate::builtin::label(path);
            if crate::kind::ScenarioKind::detect(text, &label).unwrap() != crate::kind::ScenarioKind::Teleop {
                continue;
            }
            let sc = TeleopScenario::from_toml_str(text, &label, &[]).unwrap_or_else(|e| panic!("{e}"));
            match (sc.controller.kind, &sc.reproduce) {
                (RigControllerKind::ExcitationPd, Some(ReproduceSpec::Stage1(s))) => assert!(!s.variant.is_empty()),
                (RigControllerKind::TeleopPassivity, Some(ReproduceSpec::Stage2(s))) => {
                    assert!(!s.delays.is_empty());
                    assert_eq!(
                        s.contact_operator, None,
                        "{name}: the shipped contact cases use the free-motion operator"
                    );
                }
                (k, r) => panic!("{name}: {k:?} with {r:?}"),
            }
            rigs += 1;
        }
        assert_eq!(rigs, 2, "teleop_stage1.toml and teleop_stage2.toml");
    }

    #[test]
    fn a_misspelt_reproduce_key_is_named_with_its_line_and_column_at_load() {
        // Stage 2, a top-level key of [reproduce].
        let (text, file) = builtin("teleop_stage2.toml");
        let bad = text.replace("claim_delay = 0.005", "claim_delai = 0.005");
        let e = TeleopScenario::from_toml_str(&bad, &file, &[]).unwrap_err();
        let ScenarioError::Parse { location, message, .. } = &e else { panic!("{e:?}") };
        assert_eq!(location, &position(&bad, "claim_delai"));
        assert!(message.starts_with("unknown field `claim_delai`, expected one of"), "{message}");
        assert!(message.contains("`claim_delay`") && message.contains("`contact_operator`"), "{message}");
        assert!(e.to_string().starts_with(&format!("{file}{location}: unknown field `claim_delai`")), "{e}");
        // Stage 2, inside [[reproduce.operator]].
        let bad =
            text.replacen("label = \"operator on joint 2 (eq. 1)\"", "lable = \"operator on joint 2 (eq. 1)\"", 1);
        let e = TeleopScenario::from_toml_str(&bad, &file, &[]).unwrap_err();
        let ScenarioError::Parse { location, message, .. } = &e else { panic!("{e:?}") };
        assert_eq!(location, &position(&bad, "lable"));
        assert!(message.starts_with("unknown field `lable`, expected one of `name`, `label`, `active`"), "{message}");
        // Stage 1: its own table's fields are the allowed ones.
        let (text1, file1) = builtin("teleop_stage1.toml");
        let bad = text1.replace("truth_source =", "truth_sorce =");
        let e = TeleopScenario::from_toml_str(&bad, &file1, &[]).unwrap_err();
        let ScenarioError::Parse { location, message, .. } = &e else { panic!("{e:?}") };
        assert_eq!(location, &position(&bad, "truth_sorce"));
        assert!(message.contains("expected one of `truth_source`, `variant`, `tolerances`"), "{message}");
        // The stage decides the form: stage 2's keys are unknown in a stage-1 file.
        let bad = text1.replace("truth_source =", "delays = [0.0]\ntruth_source =");
        let e = TeleopScenario::from_toml_str(&bad, &file1, &[]).unwrap_err().to_string();
        assert!(e.contains(&position(&bad, "delays = [0.0]")) && e.contains("unknown field `delays`"), "{e}");
        // After --set: the overrides and the table are named.
        let e = TeleopScenario::from_toml_str(text, &file, &["reproduce.claim_delai=0.005".into()]).unwrap_err();
        let ScenarioError::Parse { location, message, .. } = &e else { panic!("{e:?}") };
        assert_eq!(location, " (after --set reproduce.claim_delai=0.005)");
        assert!(
            message.starts_with("unknown field `claim_delai`") && message.ends_with("(in `[reproduce]`)"),
            "{message}"
        );
        assert!(!e.to_string().contains('\n'));
    }

    #[test]
    fn reproduce_ranges_are_checked_at_load() {
        let (text, file) = builtin("teleop_stage2.toml");
        let e = TeleopScenario::from_toml_str(text, &file, &["reproduce.tolerances.torque_ratio=-1.0".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`reproduce.tolerances.torque_ratio` = -1"), "{e}");
        let e = TeleopScenario::from_toml_str(text, &file, &["reproduce.claim_delay=0.007".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`reproduce.claim_delay` = 0.007") && e.contains("one of reproduce.delays"), "{e}");
        // The contact operator is checked as an [operator] table, named where it is written.
        let with = format!(
            "{text}\n[reproduce.contact_operator]\nactive = [false, true]\nstiffness = [0.6, -0.4]\ndamping = [0.03, 0.02]\nlimit = 0.6\nintent = [{{ offset = 0.0, sines = [] }}, {{ offset = 1.2, sines = [] }}]\n"
        );
        let e = TeleopScenario::from_toml_str(&with, &file, &[]).unwrap_err().to_string();
        assert!(e.contains("`reproduce.contact_operator.stiffness[1]` = -0.4"), "{e}");
        let e =
            TeleopScenario::from_toml_str(text, &file, &["operator.ramp=-1.0".into()]).unwrap().build(Path::new(&file));
        assert!(e.unwrap_err().to_string().contains("`operator.ramp` = -1"));
    }
}
