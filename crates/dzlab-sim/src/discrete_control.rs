//! # The sampled-data controllers of seed 002 in the scenario schema
//!
//! `[controller] kind = "discrete_pd" | "robust_sat" | "actor_critic"` (seed 002 Section 5) with
//! their tables, as the rest of [`crate::scenario`]:
//!
//! ```toml
//! [controller]
//! kind = "actor_critic"              # or "discrete_pd", "robust_sat"
//! nominal = { plant = { kind = "same_as_plant" }, friction = { coulomb = [0.0, 0.0], viscous = [0.0, 0.0] } }
//!
//! [controller.discrete_pd]           # discrete_pd and actor_critic: u = -k_p e^k - k_d (e^k - e^(k-1)) (+ networks)
//! kp = [0.5, 0.5]
//! kd = [120.0, 120.0]
//! padding = "hold"
//!
//! [controller.actor]                 # actor_critic: eqs. (20)-(33)
//! # [controller.critic], [controller.learning]
//!
//! [controller.robust]                # robust_sat: sat(K1 x + K2 f^)
//! ```
//!
//! The controllers use only the nominal rigid-body model (`M_τ`, `f̂`); the nominal friction must be
//! zero for them. [`SampledLoopCheck`] is the stability check of a discrete PD part under the
//! zero-order hold ([`dzlab_core::control::sampled_loop`]).

use crate::scenario::{ScenarioError, Validator as V};
use dzlab_core::control::actor_critic::{AcParams, ActorBase, MTauSource, NetworkOutput, Preview, Utility};
use dzlab_core::control::robust_sat::{FHat, ObserverSample, RobustState};
use dzlab_core::control::{ActorCritic, DiscretePd, Padding, RobustSat};
use dzlab_core::dynamics::Manipulator;
use dzlab_core::estimator::{CentreLayout, GaussianLayer, WidthConvention};
use dzlab_core::{Matrix, Vector};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `[controller.discrete_pd]` (kinds `discrete_pd` and `actor_critic`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DiscretePdSpec {
    /// `k_p` per joint \[N·m/rad\].
    pub kp: Vec<f64>,
    /// `k_d` per joint \[N·m/rad\] (acts on `eᵏ − eᵏ⁻¹`).
    pub kd: Vec<f64>,
    /// `hold` or `zero`: histories before `k = 0`.
    pub padding: PaddingSpec,
}

/// History padding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PaddingSpec {
    /// Repeat the first sample.
    Hold,
    /// Zeros.
    Zero,
}

/// One RBF layer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LayoutSpec {
    /// Corners of \[−1, 1\]^d.
    Corners,
    /// Along the diagonal.
    Diagonal,
}

/// Gaussian denominator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DenominatorSpec {
    /// `2 b²`.
    TwoBSquared,
    /// `b²`.
    BSquared,
}

/// `[controller.learning]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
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
    /// `"nominal"`, `"zero"` or `{ constant = [[...], ...] }` (an `n × n` matrix).
    pub m_tau: MTauSpec,
    /// `delayed` or `error_only`.
    pub utility: UtilitySpec,
    /// `on` or `off` (networks learn but add nothing).
    pub network: NetworkSpec,
}

/// Actor base.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ActorBaseSpec {
    /// `Ŵ^{k−2}`.
    Literal,
    /// `Ŵ^k`.
    Current,
}

/// `M_τ` source: `m_tau = "nominal"`, `"zero"`, or `m_tau = { constant = [[a, b], [c, d]] }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum MTauSpec {
    /// `T² M⁻¹(ξ)` of the nominal model.
    Nominal,
    /// Zero.
    Zero,
    /// A constant `n × n` matrix \[rad/(N·m)\], rows (e.g. `T² M⁻¹` at one pose).
    Constant(Vec<Vec<f64>>),
}

/// Causal utility.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum UtilitySpec {
    /// `β_d (eᵏ + g₁ eᵏ⁻² − g₂ eᵏ⁻³)`.
    Delayed,
    /// `β_d eᵏ`.
    ErrorOnly,
}

/// Network output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum NetworkSpec {
    /// Added to τ.
    On,
    /// Not added.
    Off,
}

/// `[controller.robust]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RobustSpec {
    /// `hold` or `zero`: histories before `k = 0`.
    pub padding: PaddingSpec,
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
    /// `current` (default) or `previous`: the sample at which the observer evaluates the
    /// nominal `M`, `C` and `G` ([`dzlab_core::control::robust_sat::ObserverSample`]).
    #[serde(default)]
    pub observer_sample: ObserverSampleSpec,
}

/// `[controller.robust] observer_sample`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ObserverSampleSpec {
    /// `M₀(pᵏ)`, `C₀(pᵏ, vᵏ) vᵏ`: the newest sample.
    #[default]
    Current,
    /// `M₀(pᵏ⁻¹)`, `C₀(pᵏ⁻¹, vᵏ⁻¹) vᵏ⁻¹`: the start of the period over which `τᵏ⁻¹` acted.
    Previous,
}

/// Robust state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RobustStateSpec {
    /// `[e; ė]`.
    ErrorAndRate,
    /// `[e; Δe/T]`.
    ErrorAndDifference,
}

/// `f̂`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FHatSpec {
    /// Nominal one-step observer.
    Observer,
    /// Zero.
    Zero,
}

/// The sampled-loop check of the discrete PD part (see [`dzlab_core::control::sampled_loop`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SampledLoopCheck {
    /// Smallest eigenvalue of the *plant's* `M(q)` (the loop that is simulated) over the reference
    /// (sampled every `T`) and the initial state (where the arm starts) \[kg·m²\].
    pub lambda_min: f64,
    /// The same of the controller's nominal model (differs when the nominal model is not the
    /// plant) \[kg·m²\].
    pub nominal_lambda_min: f64,
    /// The plant map checked: `zoh` (the continuous arm under the zero-order hold) or
    /// `euler_eq10` (seed 002's eq. 10 map, forward Euler: stable for about half the ZOH periods).
    pub map: &'static str,
    /// Largest `k_d` over the joints \[N·m/rad\].
    pub kd: f64,
    /// Largest `k_p` \[N·m/rad\].
    pub kp: f64,
    /// `T` \[s\].
    pub period: f64,
    /// `k_d T² / λ_min` (rough rule: unstable at ≥ 2).
    pub figure: f64,
    /// The exact condition of `map` holds (`2α(2 − α) > β(2 + α)` under the ZOH, `α(1 − α) > β`
    /// through eq. 10).
    pub stable: bool,
    /// Largest stable period of `map` at `λ_min` \[s\].
    pub safe_period: f64,
}

impl SampledLoopCheck {
    /// One-line warning, or `None` when the loop is stable.
    pub fn warning(&self) -> Option<String> {
        (!self.stable).then(|| {
            let map = if self.map == "euler_eq10" { " through the eq. (10) map" } else { " under the ZOH" };
            let nominal = if (self.nominal_lambda_min - self.lambda_min).abs() > 1e-9 * self.lambda_min.abs() {
                format!(" (the plant's; the nominal model's is {:.5})", self.nominal_lambda_min)
            } else {
                String::new()
            };
            format!(
                "sampled PD loop outside its stability region{map}: k_d T^2 / lambda_min = {:.3} (k_d = {}, T = {} s, lambda_min = {:.5} kg m^2{nominal}); safe period T < {:.5} s",
                self.figure, self.kd, self.period, self.lambda_min, self.safe_period
            )
        })
    }
}

fn padding(p: PaddingSpec) -> Padding {
    match p {
        PaddingSpec::Hold => Padding::Hold,
        PaddingSpec::Zero => Padding::Zero,
    }
}

fn matrix<const N: usize>(v: &V, field: &str, rows: &[Vec<f64>]) -> Result<Matrix<N>, ScenarioError> {
    let cols = rows.iter().map(|r| r.len()).max().unwrap_or(0);
    if rows.len() != N || rows.iter().any(|r| r.len() != N) {
        return Err(v.invalid(
            field,
            format!("a {}x{} matrix", rows.len(), cols),
            &format!("a {N}x{N} matrix ({N} rows of {N})"),
        ));
    }
    let mut m = Matrix::<N>::zeros();
    for (i, r) in rows.iter().enumerate() {
        for (j, &x) in r.iter().enumerate() {
            if !x.is_finite() {
                return Err(v.invalid(&format!("{field}[{i}][{j}]"), x, "a finite number"));
            }
            m[(i, j)] = x;
        }
    }
    Ok(m)
}

fn layer(v: &V, field: &str, s: &LayerSpec, dim: usize) -> Result<GaussianLayer, ScenarioError> {
    let layout = match s.layout {
        LayoutSpec::Corners => CentreLayout::Corners,
        LayoutSpec::Diagonal => CentreLayout::Diagonal,
    };
    if s.factorised && layout != CentreLayout::Corners {
        // The factorisation exists for the corner layout only: refuse rather than ignore it.
        return Err(v.invalid(
            &format!("{field}.factorised"),
            true,
            "false for layout = \"diagonal\" (the factorisation is of the corner layout only; true needs layout = \"corners\")",
        ));
    }
    if layout == CentreLayout::Corners && (dim >= usize::BITS as usize || s.nodes != 1usize << dim) {
        let want = if dim < 31 { format!("{} = 2^{dim}", 1usize << dim) } else { format!("2^{dim}") };
        return Err(v.invalid(
            &format!("{field}.nodes"),
            s.nodes,
            &format!("{want} for the corner layout on {dim} inputs"),
        ));
    }
    v.positive(&format!("{field}.width"), s.width)?;
    v.positive(&format!("{field}.gamma"), s.gamma)?;
    let den = match s.denominator {
        DenominatorSpec::TwoBSquared => WidthConvention::TwoBSquared,
        DenominatorSpec::BSquared => WidthConvention::BSquared,
    };
    let l = GaussianLayer::new(dim, s.nodes, layout, s.width, den).map_err(|e| v.param(field, e))?;
    Ok(l.with_factorisation(s.factorised))
}

/// `(k_p, k_d)` of `[controller.discrete_pd]`.
pub(crate) fn pd_gains<const N: usize>(v: &V, s: &DiscretePdSpec) -> Result<(Vector<N>, Vector<N>), ScenarioError> {
    let kp = v.joint_vec::<N>("controller.discrete_pd.kp", &s.kp, f64::NEG_INFINITY, "a finite number")?;
    let kd = v.joint_vec::<N>("controller.discrete_pd.kd", &s.kd, f64::NEG_INFINITY, "a finite number")?;
    Ok((kp, kd))
}

/// `kind = "discrete_pd"`: `u = −k_p eᵏ − k_d (eᵏ − eᵏ⁻¹)` (seed 002 Section 5.2's baseline).
pub(crate) fn discrete_pd<const N: usize>(v: &V, s: &DiscretePdSpec) -> Result<DiscretePd<N>, ScenarioError> {
    let (kp, kd) = pd_gains::<N>(v, s)?;
    DiscretePd::new(kp, kd, padding(s.padding)).map_err(|e| v.param("controller.discrete_pd", e))
}

/// `kind = "actor_critic"`: eq. (20) with the discrete PD part, the actor (on `6 N` inputs) and
/// the critic (on `5 N` inputs).
pub(crate) fn actor_critic<const N: usize, M: Manipulator<N> + Copy>(
    v: &V,
    pd: &DiscretePdSpec,
    a: &LayerSpec,
    cr: &LayerSpec,
    l: &LearningSpec,
    period: f64,
    nominal: M,
) -> Result<ActorCritic<N, M>, ScenarioError> {
    let (kp, kd) = pd_gains::<N>(v, pd)?;
    let actor = layer(v, "controller.actor", a, 6 * N)?;
    let critic = layer(v, "controller.critic", cr, 5 * N)?;
    let params = AcParams {
        gamma_tau: a.gamma,
        gamma_d: cr.gamma,
        beta_d: l.beta_d,
        beta0: l.beta0,
        na: l.na,
        g1: l.g1,
        g2: l.g2,
    };
    let m_tau = match &l.m_tau {
        MTauSpec::Nominal => MTauSource::Nominal(nominal),
        MTauSpec::Zero => MTauSource::Zero,
        MTauSpec::Constant(rows) => MTauSource::Constant(matrix::<N>(v, "controller.learning.m_tau.constant", rows)?),
    };
    let mut ac = ActorCritic::new(kp, kd, actor, critic, params, period, m_tau).map_err(|e| {
        let f = match e.field {
            "gamma_tau" => "actor.gamma".to_string(),
            "gamma_d" => "critic.gamma".to_string(),
            f @ ("kp" | "kd") => format!("discrete_pd.{f}"),
            f => format!("learning.{f}"),
        };
        v.invalid(&format!("controller.{f}"), e.value, e.allowed)
    })?;
    ac.padding = padding(pd.padding);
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
    Ok(ac)
}

/// `kind = "robust_sat"`: `sat(K₁ x + K₂ f̂)`.
pub(crate) fn robust_sat<const N: usize, M: Manipulator<N> + Copy>(
    v: &V,
    r: &RobustSpec,
    period: f64,
    nominal: M,
) -> Result<RobustSat<N, M>, ScenarioError> {
    let k11 = matrix::<N>(v, "controller.robust.k11", &r.k11)?;
    let k12 = matrix::<N>(v, "controller.robust.k12", &r.k12)?;
    let k2 = matrix::<N>(v, "controller.robust.k2", &r.k2)?;
    let sat = v.joint_vec::<N>("controller.robust.saturation", &r.saturation, f64::NEG_INFINITY, "a finite number")?;
    let state = match r.state {
        RobustStateSpec::ErrorAndRate => RobustState::ErrorAndRate,
        RobustStateSpec::ErrorAndDifference => RobustState::ErrorAndDifference,
    };
    let f_hat = match r.f_hat {
        FHatSpec::Observer => FHat::Observer(nominal),
        FHatSpec::Zero => FHat::Zero,
    };
    let mut c = RobustSat::new(k11, k12, k2, sat, state, f_hat, period, padding(r.padding))
        .map_err(|e| v.param("controller.robust", e))?;
    c.observer_sample = match r.observer_sample {
        ObserverSampleSpec::Current => ObserverSample::Current,
        ObserverSampleSpec::Previous => ObserverSample::Previous,
    };
    Ok(c)
}

impl SampledLoopCheck {
    /// The check of a discrete PD part with gains `(kp, kd)` under period `period` on the loop
    /// that is simulated: the `plant`'s smallest eigenvalue of `M(q)` over the reference samples
    /// `q_refs` and the initial angles `q0`, through the plant map `integration` (the continuous
    /// arm under the zero-order hold, or the eq. 10 map). The nominal model's eigenvalue is
    /// reported beside it.
    pub fn of<const N: usize, P: Manipulator<N>, M: Manipulator<N>>(
        plant: &P,
        nominal: &M,
        integration: crate::plant::Integration,
        (kp, kd): (Vector<N>, Vector<N>),
        period: f64,
        q0: &Vector<N>,
        q_refs: impl Iterator<Item = Vector<N>>,
    ) -> Self {
        use dzlab_core::control::sampled_loop;
        // nalgebra's symmetric eigen-decomposition on a dynamic matrix (the same algorithm for any N).
        fn lambda_at<const N: usize>(m: &impl Manipulator<N>, q: &Vector<N>) -> f64 {
            let m = m.mass_matrix(q);
            nalgebra::DMatrix::from_fn(N, N, |i, j| m[(i, j)]).symmetric_eigenvalues().min()
        }
        let (mut lambda_min, mut nominal_lambda_min) = (lambda_at(plant, q0), lambda_at(nominal, q0));
        for q in q_refs {
            lambda_min = lambda_min.min(lambda_at(plant, &q));
            nominal_lambda_min = nominal_lambda_min.min(lambda_at(nominal, &q));
        }
        let (kp, kd) = (kp.max(), kd.max());
        let euler = integration == crate::plant::Integration::DiscreteEq10;
        SampledLoopCheck {
            lambda_min,
            nominal_lambda_min,
            map: if euler { "euler_eq10" } else { "zoh" },
            kd,
            kp,
            period,
            figure: sampled_loop::figure(kd, period, lambda_min),
            stable: if euler {
                sampled_loop::pd_euler_stable(kp, kd, period, lambda_min)
            } else {
                sampled_loop::pd_zoh_stable(kp, kd, period, lambda_min)
            },
            safe_period: if euler {
                sampled_loop::euler_safe_period(kp, kd, lambda_min)
            } else {
                sampled_loop::safe_period(kp, kd, lambda_min)
            },
        }
    }
}
