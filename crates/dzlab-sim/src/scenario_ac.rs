//! # Scenario files of study C (seed 002): actor–critic, discrete PD, saturated robust control
//!
//! A separate schema from [`crate::scenario`] (seed 002 has a state-dependent disturbance, a
//! preview of the reference, no dead zone and its own controllers), marked by the top-level key
//! `study = "actor_critic"` so that every command can tell the kinds apart ([`crate::kind::ScenarioKind`]). Unknown keys
//! are errors; every parameter is stated in the file; errors are one line naming file and field
//! ([`ScenarioError`]). Loading is `parse → --set overrides → deserialize → validate → build`.
//!
//! A built scenario runs in the one loop of [`crate::engine`] as an
//! [`ArmSystem`]: the plant is a [`DisturbedArm`] (the disturbance `τ_d,j = a cos(ω t) cos(q_j)`
//! added to the input, evaluated at every RK4 stage, or at the sample for the eq. 10 plant), the
//! reference preview `p_dᵏ⁺² = q_d(t_k + 2T)` reaches the actor–critic through
//! `Sample::q_ref_ahead`, and the actuator is ideal (`tau = u`): seed 002 has no dead zone.

use crate::engine::arm::{ArmSystem, Limits};
use crate::engine::{self, Observer, RunOutput, Termination, Timing, TraceRecorder};
use crate::metrics::{MetricSettings, RunMetrics};
use crate::plant::{DisturbedArm, Integration, State};
use crate::reference::Reference;
use crate::scenario::Validator as V;
use crate::scenario::{LimitsSpec, MetricsSpec, ScenarioError, SignalSpec, parse_toml};
use crate::signal::{JointSignals, Sine, SumOfSines};
use dzlab_core::actuator::Actuator;
use dzlab_core::control::actor_critic::{AcParams, ActorBase, MTauSource, NetworkOutput, Preview, Utility};
use dzlab_core::control::robust_sat::{FHat, RobustState};
use dzlab_core::control::sampled_loop;
use dzlab_core::control::{ActorCritic, Controller, DiscretePd, Padding, RobustSat};
use dzlab_core::dynamics::{Manipulator, TwoLinkInertial};
use dzlab_core::estimator::{CentreLayout, GaussianLayer, WidthConvention};
use dzlab_core::{Matrix, ParamError, Vector};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Joints of study C's arm.
pub const JOINTS: usize = 2;

/// The value of the top-level `study` key that marks a study-C scenario.
pub const STUDY_KEY: &str = "actor_critic";

/// A study-C scenario as written in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcScenario {
    /// Must be `"actor_critic"`.
    pub study: String,
    /// Short identifier, used in reports.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Simulated time \[s\], a whole number of control periods.
    pub duration: f64,
    /// Random seed (unused: every run is deterministic).
    pub seed: u64,
    /// `[timing]`.
    pub timing: AcTiming,
    /// `[plant]`: the true arm and how it is integrated.
    pub plant: AcPlantSpec,
    /// `[disturbance]`: `τ_d,j = amplitude cos(omega t) cos(q_j)`.
    pub disturbance: AcDisturbanceSpec,
    /// `[[reference]]` per joint \[rad\].
    pub reference: Vec<SignalSpec>,
    /// `[initial]`.
    pub initial: AcInitialSpec,
    /// `[controller]`.
    pub controller: AcControllerSpec,
    /// `[metrics]`.
    pub metrics: MetricsSpec,
    /// `[limits]`.
    pub limits: LimitsSpec,
}

/// `[timing]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcTiming {
    /// Controller period `T` \[s\] > 0.
    pub control_period: f64,
    /// RK4 step \[s\] > 0, `T / h` whole (ignored by the eq. 10 plant, which steps once per `T`).
    pub plant_step: f64,
}

/// Arm parameters of eq. (53).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    /// \[kg\]
    pub m1: f64,
    /// \[kg\]
    pub m2: f64,
    /// \[m\]
    pub l1: f64,
    /// \[m\]
    pub l2: f64,
    /// \[m\]
    pub lc1: f64,
    /// \[m\]
    pub lc2: f64,
    /// \[kg·m²\]
    pub i1: f64,
    /// \[kg·m²\]
    pub i2: f64,
    /// \[m/s²\]
    pub g: f64,
}

impl ArmSpec {
    fn build(&self) -> Result<TwoLinkInertial, ParamError> {
        TwoLinkInertial::new(self.m1, self.m2, self.l1, self.l2, self.lc1, self.lc2, self.i1, self.i2, self.g)
    }
}

/// How the plant advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantModel {
    /// The continuous arm (53), RK4 sub-steps under zero-order hold.
    Continuous,
    /// The paper's discrete model (10), one step per control period.
    DiscreteEq10,
}

/// `[plant]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcPlantSpec {
    /// `continuous` or `discrete_eq10`.
    pub model: PlantModel,
    /// Arm parameters.
    pub arm: ArmSpec,
}

/// `[disturbance]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcDisturbanceSpec {
    /// Amplitude `a` \[N·m\] (0.05 small, 40 large).
    pub amplitude: f64,
    /// `ω` \[rad/s\] (0.01).
    pub omega: f64,
}

/// `[initial]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcInitialSpec {
    /// \[rad\]
    pub q: Vec<f64>,
    /// \[rad/s\]
    pub dq: Vec<f64>,
}

/// Controller kinds of study C.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AcKind {
    /// Eq. (20) with critic and actor.
    ActorCritic,
    /// `−k_p e − k_d (eᵏ − eᵏ⁻¹)`.
    Pd,
    /// `sat(K₁ x + K₂ f̂)`.
    Robust,
}

impl AcKind {
    /// Name in reports.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::ActorCritic => "actor_critic",
            Self::Pd => "discrete_pd",
            Self::Robust => "robust_sat",
        }
    }
}

/// `[controller]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcControllerSpec {
    /// `actor_critic`, `pd` or `robust`.
    pub kind: AcKind,
    /// `hold` or `zero`: histories before `k = 0`.
    pub padding: PaddingSpec,
    /// `k_p` per joint \[N·m/rad\] (actor_critic, pd).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kp: Option<Vec<f64>>,
    /// `k_d` per joint \[N·m/rad\] (actor_critic, pd).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kd: Option<Vec<f64>>,
    /// `[controller.actor]` (actor_critic).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actor: Option<LayerSpec>,
    /// `[controller.critic]` (actor_critic).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critic: Option<LayerSpec>,
    /// `[controller.learning]` (actor_critic).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learning: Option<LearningSpec>,
    /// `[controller.robust]` (robust).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<RobustSpec>,
    /// `[controller.nominal]`: the arm the controller believes (for `M_τ` and `f̂`).
    pub nominal: ArmSpec,
}

/// History padding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PaddingSpec {
    /// Repeat the first sample.
    Hold,
    /// Zeros.
    Zero,
}

/// One RBF layer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerSpec {
    /// Node count (`2^inputs` for corners).
    pub nodes: usize,
    /// `corners` or `diagonal`.
    pub layout: LayoutSpec,
    /// Width `b` > 0.
    pub width: f64,
    /// `two_b_squared` or `b_squared`.
    pub denominator: DenominatorSpec,
    /// Learning rate `γ` > 0.
    pub gamma: f64,
    /// Use the corner factorisation (corners only; `false` = direct evaluation).
    pub factorised: bool,
}

/// Centre layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LayoutSpec {
    /// Corners of \[−1, 1\]^d.
    Corners,
    /// Along the diagonal.
    Diagonal,
}

/// Gaussian denominator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DenominatorSpec {
    /// `2 b²`.
    TwoBSquared,
    /// `b²`.
    BSquared,
}

/// `[controller.learning]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearningSpec {
    /// `β_d` > 0.
    pub beta_d: f64,
    /// `β₀` in (0, 1).
    pub beta0: f64,
    /// `N_a` ≥ 0.
    pub na: u32,
    /// `g₁` ≥ 0.
    pub g1: f64,
    /// `g₂` ≥ 0.
    pub g2: f64,
    /// `literal` (Ŵ^{k−2}) or `current` (Ŵ^k).
    pub actor_base: ActorBaseSpec,
    /// `nominal`, `zero`.
    pub m_tau: MTauSpec,
    /// `delayed` or `error_only`.
    pub utility: UtilitySpec,
    /// `on` or `off` (networks learn but add nothing).
    pub network: NetworkSpec,
}

/// Actor base.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActorBaseSpec {
    /// `Ŵ^{k−2}`.
    Literal,
    /// `Ŵ^k`.
    Current,
}

/// `M_τ` source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MTauSpec {
    /// Nominal model.
    Nominal,
    /// Zero.
    Zero,
}

/// Causal utility.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UtilitySpec {
    /// `β_d (eᵏ + g₁ eᵏ⁻² − g₂ eᵏ⁻³)`.
    Delayed,
    /// `β_d eᵏ`.
    ErrorOnly,
}

/// Network output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NetworkSpec {
    /// Added to τ.
    On,
    /// Not added.
    Off,
}

/// `[controller.robust]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustSpec {
    /// `K₁₁`, rows (n × n).
    pub k11: Vec<Vec<f64>>,
    /// `K₁₂`, rows (n × n).
    pub k12: Vec<Vec<f64>>,
    /// `K₂`, rows (n × n).
    pub k2: Vec<Vec<f64>>,
    /// Saturation per joint \[N·m\] > 0.
    pub saturation: Vec<f64>,
    /// `error_and_rate` or `error_and_difference`.
    pub state: RobustStateSpec,
    /// `observer` or `zero`.
    pub f_hat: FHatSpec,
}

/// Robust state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobustStateSpec {
    /// `[e; ė]`.
    ErrorAndRate,
    /// `[e; Δe/T]`.
    ErrorAndDifference,
}

/// `f̂`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FHatSpec {
    /// Nominal one-step observer.
    Observer,
    /// Zero.
    Zero,
}

/// The runtime controller.
#[derive(Debug, Clone)]
pub enum AcController {
    /// Actor–critic.
    ActorCritic(Box<ActorCritic<JOINTS, TwoLinkInertial>>),
    /// Discrete PD.
    Pd(DiscretePd<JOINTS>),
    /// Saturated robust.
    Robust(RobustSat<JOINTS, TwoLinkInertial>),
}

/// The sampled-loop check of the discrete PD part (see [`sampled_loop`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SampledLoopCheck {
    /// Smallest eigenvalue of the nominal `M(q)` over the reference (sampled every `T`) and the
    /// initial state (where the arm starts) \[kg·m²\].
    pub lambda_min: f64,
    /// Largest `k_d` over the joints \[N·m/rad\].
    pub kd: f64,
    /// Largest `k_p` \[N·m/rad\].
    pub kp: f64,
    /// `T` \[s\].
    pub period: f64,
    /// `k_d T² / λ_min` (rough rule: unstable at ≥ 2).
    pub figure: f64,
    /// Exact condition `2α(2 − α) > β(2 + α)` holds.
    pub stable: bool,
    /// Largest stable period at `λ_min` \[s\].
    pub safe_period: f64,
}

impl SampledLoopCheck {
    /// One-line warning, or `None` when the loop is stable.
    pub fn warning(&self) -> Option<String> {
        (!self.stable).then(|| {
            format!(
                "sampled PD loop outside its stability region: k_d T^2 / lambda_min = {:.3} (k_d = {}, T = {} s, lambda_min = {:.5} kg m^2); safe period T < {:.5} s",
                self.figure, self.kd, self.period, self.lambda_min, self.safe_period
            )
        })
    }
}

/// A validated, built study-C scenario.
#[derive(Debug, Clone)]
pub struct AcBuilt {
    /// The true plant: the arm, the input-side disturbance and how it is integrated.
    pub plant: DisturbedArm<TwoLinkInertial>,
    /// Reference (evaluated exactly at every sample).
    pub reference: Reference<JOINTS>,
    /// Initial state.
    pub x0: State<JOINTS>,
    /// Controller.
    pub controller: AcController,
    /// Timing (one plant step per period for the eq. 10 plant).
    pub timing: Timing,
    /// Limits.
    pub limits: Limits,
    /// Metric settings.
    pub metrics: MetricSettings,
    /// Sampled-loop check (controllers with a PD part).
    pub check: Option<SampledLoopCheck>,
}

impl V<'_> {
    fn vec2(&self, field: &str, v: &[f64]) -> Result<Vector<JOINTS>, ScenarioError> {
        if v.len() != JOINTS {
            return Err(self.invalid(field, format!("{} entries", v.len()), "exactly 2 (one per joint)"));
        }
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            return Err(self.invalid(field, x, "finite numbers"));
        }
        Ok(Vector::<JOINTS>::from_column_slice(v))
    }
    fn matrix(&self, field: &str, rows: &[Vec<f64>]) -> Result<Matrix<JOINTS>, ScenarioError> {
        let cols = rows.iter().map(|r| r.len()).max().unwrap_or(0);
        if rows.len() != JOINTS || rows.iter().any(|r| r.len() != JOINTS) {
            return Err(self.invalid(field, format!("a {}x{} matrix", rows.len(), cols), "a 2x2 matrix (2 rows of 2)"));
        }
        let mut m = Matrix::<JOINTS>::zeros();
        for (i, r) in rows.iter().enumerate() {
            for (j, &x) in r.iter().enumerate() {
                if !x.is_finite() {
                    return Err(self.invalid(field, x, "finite numbers"));
                }
                m[(i, j)] = x;
            }
        }
        Ok(m)
    }
    fn layer(&self, field: &str, s: &LayerSpec, dim: usize) -> Result<GaussianLayer, ScenarioError> {
        let layout = match s.layout {
            LayoutSpec::Corners => CentreLayout::Corners,
            LayoutSpec::Diagonal => CentreLayout::Diagonal,
        };
        if layout == CentreLayout::Corners && s.nodes != 1usize << dim {
            return Err(self.invalid(
                &format!("{field}.nodes"),
                s.nodes,
                &format!("{} = 2^{dim} for the corner layout on {dim} inputs", 1usize << dim),
            ));
        }
        self.positive(&format!("{field}.width"), s.width)?;
        self.positive(&format!("{field}.gamma"), s.gamma)?;
        let den = match s.denominator {
            DenominatorSpec::TwoBSquared => WidthConvention::TwoBSquared,
            DenominatorSpec::BSquared => WidthConvention::BSquared,
        };
        let l = GaussianLayer::new(dim, s.nodes, layout, s.width, den).map_err(|e| self.param(field, e))?;
        Ok(l.with_factorisation(s.factorised))
    }
}

impl AcScenario {
    /// Reads `path`, applies `overrides`, deserializes and validates.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::Io { file: file.clone(), message: e.to_string() })?;
        Self::from_toml_str(&text, &file, overrides)
    }

    /// As [`AcScenario::load`], from text.
    pub fn from_toml_str(text: &str, file: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        let sc: AcScenario = parse_toml(text, file, overrides)?;
        sc.build(file)?;
        Ok(sc)
    }

    /// The scenario as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("scenario serializes")
    }

    /// Validates and builds.
    pub fn build(&self, file: &str) -> Result<AcBuilt, ScenarioError> {
        let v = V { file };
        if self.study != STUDY_KEY {
            return Err(v.invalid("study", &self.study, "\"actor_critic\""));
        }
        v.positive("duration", self.duration)?;
        let t = self.timing.control_period;
        v.positive("timing.control_period", t)?;
        v.positive("timing.plant_step", self.timing.plant_step)?;
        let ratio = t / self.timing.plant_step;
        let substeps = ratio.round() as usize;
        if substeps == 0 || (ratio - substeps as f64).abs() > 1e-9 * ratio {
            return Err(v.invalid("timing.plant_step", self.timing.plant_step, "a whole fraction of control_period"));
        }
        let pr = self.duration / t;
        let periods = pr.round() as usize;
        if (pr - periods as f64).abs() > 1e-9 * pr {
            return Err(v.invalid("duration", self.duration, "a whole number of control periods"));
        }
        let arm = self.plant.arm.build().map_err(|e| v.param("plant.arm", e))?;
        let nominal = self.controller.nominal.build().map_err(|e| v.param("controller.nominal", e))?;
        if !self.disturbance.amplitude.is_finite() {
            return Err(v.invalid("disturbance.amplitude", self.disturbance.amplitude, "a finite number"));
        }
        if !self.disturbance.omega.is_finite() {
            return Err(v.invalid("disturbance.omega", self.disturbance.omega, "a finite number"));
        }
        if self.reference.len() != JOINTS {
            return Err(v.invalid("reference", format!("{} entries", self.reference.len()), "exactly 2"));
        }
        let reference = JointSignals(core::array::from_fn(|j| {
            let s = &self.reference[j];
            SumOfSines {
                offset: s.offset,
                terms: s
                    .sines
                    .iter()
                    .map(|x| Sine { amplitude: x.amplitude, omega: x.omega, phase: x.phase })
                    .collect(),
            }
        }));
        let x0 = (v.vec2("initial.q", &self.initial.q)?, v.vec2("initial.dq", &self.initial.dq)?);
        v.positive("metrics.band", self.metrics.band)?;
        if !(0.0..1.0).contains(&self.metrics.steady_state_start) {
            return Err(v.invalid("metrics.steady_state_start", self.metrics.steady_state_start, "in [0, 1)"));
        }
        v.positive("limits.max_abs_q", self.limits.max_abs_q)?;
        v.positive("limits.max_abs_dq", self.limits.max_abs_dq)?;
        let c = &self.controller;
        let padding = match c.padding {
            PaddingSpec::Hold => Padding::Hold,
            PaddingSpec::Zero => Padding::Zero,
        };
        let need =
            |field: &str| v.invalid(&format!("controller.{field}"), "missing", "required by this controller kind");
        let gains = || -> Result<(Vector<JOINTS>, Vector<JOINTS>), ScenarioError> {
            let kp = v.vec2("controller.kp", c.kp.as_deref().ok_or_else(|| need("kp"))?)?;
            let kd = v.vec2("controller.kd", c.kd.as_deref().ok_or_else(|| need("kd"))?)?;
            Ok((kp, kd))
        };
        let controller = match c.kind {
            AcKind::Pd => {
                let (kp, kd) = gains()?;
                AcController::Pd(DiscretePd::new(kp, kd, padding).map_err(|e| v.param("controller", e))?)
            }
            AcKind::ActorCritic => {
                let (kp, kd) = gains()?;
                let a = c.actor.as_ref().ok_or_else(|| need("actor"))?;
                let cr = c.critic.as_ref().ok_or_else(|| need("critic"))?;
                let l = c.learning.as_ref().ok_or_else(|| need("learning"))?;
                let actor = v.layer("controller.actor", a, 6 * JOINTS)?;
                let critic = v.layer("controller.critic", cr, 5 * JOINTS)?;
                let params = AcParams {
                    gamma_tau: a.gamma,
                    gamma_d: cr.gamma,
                    beta_d: l.beta_d,
                    beta0: l.beta0,
                    na: l.na,
                    g1: l.g1,
                    g2: l.g2,
                };
                let m_tau = match l.m_tau {
                    MTauSpec::Nominal => MTauSource::Nominal(nominal),
                    MTauSpec::Zero => MTauSource::Zero,
                };
                let mut ac = ActorCritic::new(kp, kd, actor, critic, params, t, m_tau).map_err(|e| {
                    let f = match e.field {
                        "gamma_tau" => "actor.gamma".to_string(),
                        "gamma_d" => "critic.gamma".to_string(),
                        f @ ("kp" | "kd") => f.to_string(),
                        f => format!("learning.{f}"),
                    };
                    v.invalid(&format!("controller.{f}"), e.value, e.allowed)
                })?;
                ac.padding = padding;
                ac.actor_base = match l.actor_base {
                    ActorBaseSpec::Literal => ActorBase::Literal,
                    ActorBaseSpec::Current => ActorBase::Current,
                };
                ac.utility = match l.utility {
                    UtilitySpec::Delayed => Utility::Delayed,
                    UtilitySpec::ErrorOnly => Utility::ErrorOnly,
                };
                ac.network = match l.network {
                    NetworkSpec::On => NetworkOutput::On,
                    NetworkSpec::Off => NetworkOutput::Off,
                };
                ac.preview = Preview::Taylor;
                AcController::ActorCritic(Box::new(ac))
            }
            AcKind::Robust => {
                let r = c.robust.as_ref().ok_or_else(|| need("robust"))?;
                let k11 = v.matrix("controller.robust.k11", &r.k11)?;
                let k12 = v.matrix("controller.robust.k12", &r.k12)?;
                let k2 = v.matrix("controller.robust.k2", &r.k2)?;
                if r.saturation.len() != JOINTS {
                    return Err(v.invalid(
                        "controller.robust.saturation",
                        format!("{} entries", r.saturation.len()),
                        "exactly 2",
                    ));
                }
                let sat = Vector::<JOINTS>::from_column_slice(&r.saturation);
                let state = match r.state {
                    RobustStateSpec::ErrorAndRate => RobustState::ErrorAndRate,
                    RobustStateSpec::ErrorAndDifference => RobustState::ErrorAndDifference,
                };
                let f_hat = match r.f_hat {
                    FHatSpec::Observer => FHat::Observer(nominal),
                    FHatSpec::Zero => FHat::Zero,
                };
                AcController::Robust(
                    RobustSat::new(k11, k12, k2, sat, state, f_hat, t, padding)
                        .map_err(|e| v.param("controller.robust", e))?,
                )
            }
        };
        let check = match (&controller, c.kind) {
            (_, AcKind::Robust) => None,
            _ => {
                let (kp, kd) = gains()?;
                let lambda_at = |q: &Vector<JOINTS>| nominal.mass_matrix(q).symmetric_eigenvalues().min();
                let lambda_min =
                    (0..=periods).map(|k| lambda_at(&reference.eval(k as f64 * t).0)).fold(lambda_at(&x0.0), f64::min);
                let (kp, kd) = (kp.max(), kd.max());
                Some(SampledLoopCheck {
                    lambda_min,
                    kd,
                    kp,
                    period: t,
                    figure: sampled_loop::figure(kd, t, lambda_min),
                    stable: sampled_loop::pd_zoh_stable(kp, kd, t, lambda_min),
                    safe_period: sampled_loop::safe_period(kp, kd, lambda_min),
                })
            }
        };
        let integration = match self.plant.model {
            PlantModel::Continuous => Integration::Continuous,
            PlantModel::DiscreteEq10 => Integration::DiscreteEq10,
        };
        Ok(AcBuilt {
            plant: DisturbedArm {
                model: arm,
                amplitude: self.disturbance.amplitude,
                omega: self.disturbance.omega,
                integration,
            },
            reference: Reference::SinesExact(reference),
            x0: State { q: x0.0, dq: x0.1 },
            controller,
            timing: Timing {
                control_period: t,
                substeps: if integration == Integration::DiscreteEq10 { 1 } else { substeps },
                periods,
            },
            limits: Limits { max_abs_q: self.limits.max_abs_q, max_abs_dq: self.limits.max_abs_dq },
            metrics: MetricSettings { band: self.metrics.band, steady_state_start: self.metrics.steady_state_start },
            check,
        })
    }
}

/// A finished study-C run.
pub type AcRunOutput = RunOutput;

impl AcBuilt {
    /// Controller kind name.
    pub fn kind(&self) -> &'static str {
        match &self.controller {
            AcController::ActorCritic(_) => "actor_critic",
            AcController::Pd(_) => "discrete_pd",
            AcController::Robust(_) => "robust_sat",
        }
    }

    /// Runs the closed loop in the engine (deterministic): the trace and the termination.
    pub fn run(&self) -> RunOutput {
        let mut rec = TraceRecorder::default();
        let termination = self.run_observed(&mut [&mut rec]);
        RunOutput { trace: rec.into_trace(), termination }
    }

    /// Runs the closed loop in the engine, feeding every row to `observers`.
    pub fn run_observed(&self, observers: &mut [&mut dyn Observer]) -> Termination {
        fn go<C: Controller<JOINTS>>(b: &AcBuilt, controller: &C, obs: &mut [&mut dyn Observer]) -> Termination {
            let system = ArmSystem {
                plant: &b.plant,
                actuators: &[Actuator::IDEAL; JOINTS],
                controller,
                reference: &b.reference,
                x0: b.x0,
                timing: b.timing,
                limits: b.limits,
            };
            engine::run(&system, obs)
        }
        match &self.controller {
            AcController::ActorCritic(c) => go(self, c.as_ref(), observers),
            AcController::Pd(c) => go(self, c, observers),
            AcController::Robust(c) => go(self, c, observers),
        }
    }

    /// Runs and computes the metrics (`name` = scenario name).
    pub fn run_with_metrics(&self, name: &str) -> (RunOutput, RunMetrics) {
        let out = self.run();
        let m = RunMetrics::compute(name, self.kind(), out.termination.kind(), &out.trace, JOINTS, &self.metrics);
        (out, m)
    }
}
