//! # Scenario files (TOML)
//!
//! A scenario states everything of a run: plant and its parameters, friction, disturbance,
//! reference, initial state, actuator (dead zone and saturation) per joint, controller kind, gains,
//! the nominal model the controller believes and its estimator settings, timing, metric settings
//! and divergence limits. Unknown keys are errors; nothing has a hidden default except the free-text
//! `description`.
//!
//! Loading is `parse → override (--set) → deserialize → validate → build`. Every failure is a
//! [`ScenarioError`] whose `Display` is one line naming the file, the field and the allowed range.

use crate::metrics::MetricSettings;
use crate::plant::{Plant, State};
use crate::reference::Reference;
use crate::signal::{JointSignals, Sine, SumOfSines};
use crate::simulator::{RunOutput, SimConfig, simulate};
use dzlab_core::actuator::{Actuator, DeadZone, Friction, NegativeBranch, Saturation};
use dzlab_core::control::{NominalModel, Pd, Rasmc, SlidingModeLaw, SlidingSurface, Smc, Switching, SwitchingSign};
use dzlab_core::dynamics::{G1Form, TwoLinkArm};
use dzlab_core::estimator::{DeadZoneNn, RbfLayer, SNorm, WidthConvention};
use dzlab_core::{ParamError, Vector};
use serde::{Deserialize, Serialize};
use std::path::Path;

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
    /// External disturbance `τ_d(t)` per joint \[N·m\].
    pub disturbance: Vec<SignalSpec>,
    /// Reference `q_d(t)` per joint \[rad\].
    pub reference: Vec<SignalSpec>,
    /// Initial state.
    pub initial: InitialSpec,
    /// Actuator per joint.
    pub actuator: Vec<ActuatorSpec>,
    /// Controller.
    pub controller: ControllerSpec,
    /// Metric settings.
    pub metrics: MetricsSpec,
    /// Divergence limits.
    pub limits: LimitsSpec,
}

/// `[timing]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Controller sample period `T` \[s\], > 0.
    pub control_period: f64,
    /// RK4 step `h` \[s\], > 0, with `T / h` a whole number.
    pub plant_step: f64,
}

/// `[plant]` (also the controller's nominal model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
    /// `pd`, `smc` or `rasmc`.
    pub kind: ControllerKind,
    /// The model the controller believes (`f₀` of eq. 31, gravity compensation of PD).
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
}

impl ControllerKind {
    /// Name as written in files.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Pd => "pd",
            Self::Smc => "smc",
            Self::Rasmc => "rasmc",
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
    /// Initial estimator weights.
    pub w_d0: f64,
    /// Initial compensator weights.
    pub w_c0: f64,
    /// `joint` or `vector`: meaning of `‖s‖` in eq. (25).
    pub s_norm: SNormSpec,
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsSpec {
    /// Convergence band \[rad\] > 0.
    pub band: f64,
    /// Steady-state window start as a fraction of the duration, in [0, 1).
    pub steady_state_start: f64,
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
    #[error("{file}: cannot read: {message}")]
    Io {
        /// Path.
        file: String,
        /// OS message.
        message: String,
    },
    /// TOML syntax or schema error (unknown key, wrong type, missing field).
    #[error("{file}{location}: {message}")]
    Parse {
        /// Path.
        file: String,
        /// `:line:col` where known.
        location: String,
        /// Message from the TOML parser, on one line.
        message: String,
    },
    /// A value outside its allowed range.
    #[error("{file}: `{field}` = {value}: allowed {allowed}")]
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
    /// A bad `--set` assignment.
    #[error("{file}: --set {assignment}: {message}")]
    Override {
        /// Path.
        file: String,
        /// The assignment as given.
        assignment: String,
        /// What is wrong.
        message: String,
    },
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
    if overrides.is_empty() {
        // Straight from the text, so schema errors keep their position.
        return toml::from_str(text).map_err(parse_err);
    }
    let mut table: toml::Table = toml::from_str(text).map_err(parse_err)?;
    for a in overrides {
        apply_override(&mut table, a).map_err(|message| ScenarioError::Override {
            file: file.to_string(),
            assignment: a.clone(),
            message,
        })?;
    }
    T::deserialize(table).map_err(|e| ScenarioError::Parse {
        file: file.to_string(),
        location: format!(" (after --set {})", overrides.join(" --set ")),
        message: one_line(e.message()),
    })
}

impl Scenario {
    /// Reads `path`, applies `overrides` (`key.path=value`, TOML values), deserializes and
    /// validates.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::Io { file: file.clone(), message: e.to_string() })?;
        Self::from_toml_str(&text, &file, overrides)
    }

    /// As [`Scenario::load`], from text; `file` names the source in errors.
    pub fn from_toml_str(text: &str, file: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        let sc: Scenario = parse_toml(text, file, overrides)?;
        sc.build(file)?;
        Ok(sc)
    }

    /// The scenario as TOML (every parameter, after overrides).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("scenario serializes")
    }

    /// Validates and builds the runtime objects. `file` names the source in errors.
    pub fn build(&self, file: &str) -> Result<Built, ScenarioError> {
        let v = Validator { file };
        let n = JOINTS;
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
        let plant_model = v.plant("plant", &self.plant)?;
        let friction = v.friction("friction", &self.friction)?;
        let disturbance = v.signals("disturbance", &self.disturbance)?;
        let reference = v.signals("reference", &self.reference)?;
        let q0 = v.joint_vec("initial.q", &self.initial.q, f64::NEG_INFINITY, "a finite angle (rad)")?;
        let dq0 = v.joint_vec("initial.dq", &self.initial.dq, f64::NEG_INFINITY, "a finite velocity (rad/s)")?;
        if self.actuator.len() != n {
            return Err(v.count("actuator", self.actuator.len()));
        }
        let mut actuators = [Actuator::IDEAL; JOINTS];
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
        v.positive("metrics.band", self.metrics.band)?;
        let ss = self.metrics.steady_state_start;
        if !(ss.is_finite() && (0.0..1.0).contains(&ss)) {
            return Err(v.invalid("metrics.steady_state_start", ss, "[0, 1) (fraction of the duration)"));
        }
        v.positive("limits.max_abs_q", self.limits.max_abs_q)?;
        v.positive("limits.max_abs_dq", self.limits.max_abs_dq)?;
        let controller = v.controller(&self.controller, self.timing.control_period)?;
        Ok(Built {
            name: self.name.clone(),
            kind: self.controller.kind,
            sim: SimConfig {
                control_period: self.timing.control_period,
                substeps: ratio.round() as usize,
                periods: periods.round() as usize,
                max_abs_q: self.limits.max_abs_q,
                max_abs_dq: self.limits.max_abs_dq,
            },
            plant: Plant { model: plant_model, friction, disturbance },
            actuators,
            controller,
            reference: Reference::Sines(reference),
            x0: State { q: q0, dq: dq0 },
            metrics: MetricSettings { band: self.metrics.band, steady_state_start: ss },
        })
    }
}

/// Applies one `key.path=value` assignment to a TOML table. Path segments are table keys or
/// `name[i]` for arrays; the value is parsed as TOML (a bare word is taken as a string).
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), String> {
    let (key, raw) = assignment.split_once('=').ok_or("expected key=value")?;
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {}", raw.trim())) {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => toml::Value::String(raw.trim().to_string()),
    };
    let segments: Vec<&str> = key.trim().split('.').collect();
    if segments.iter().any(|s| s.is_empty()) {
        return Err(format!("bad key path `{key}`"));
    }
    let mut cur: &mut toml::Table = table;
    for (i, seg) in segments.iter().enumerate() {
        let last = i + 1 == segments.len();
        let (name, index) = match seg.split_once('[') {
            Some((n, rest)) => {
                let idx: usize =
                    rest.strip_suffix(']').and_then(|s| s.parse().ok()).ok_or(format!("bad index in `{seg}`"))?;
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
                cur = entry.as_table_mut().ok_or(format!("`{name}` is not a table"))?;
            }
            Some(idx) => {
                let arr =
                    cur.get_mut(name).and_then(|v| v.as_array_mut()).ok_or(format!("`{name}` is not an array"))?;
                let len = arr.len();
                let slot = arr.get_mut(idx).ok_or(format!("index {idx} out of range for `{name}` (length {len})"))?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                cur = slot.as_table_mut().ok_or(format!("`{name}[{idx}]` is not a table"))?;
            }
        }
    }
    Ok(())
}

/// Whether the key path of a `--set` assignment (the part before `=`, or the whole string when it
/// has none; segments as for [`apply_override`]) names a value present in `table`: every segment
/// exists, `name[i]` with `i` in range. `controller.estimator.k2` is present in a RASMC scenario,
/// not in a PD one (no `[controller.estimator]`).
pub fn has_key(table: &toml::Table, assignment: &str) -> bool {
    let key = assignment.split_once('=').map_or(assignment, |(k, _)| k).trim();
    let mut cur = Some(table);
    let mut value: Option<&toml::Value> = None;
    for seg in key.split('.') {
        let (name, index) = match seg.split_once('[') {
            Some((n, rest)) => match rest.strip_suffix(']').and_then(|s| s.parse::<usize>().ok()) {
                Some(i) => (n, Some(i)),
                None => return false,
            },
            None => (seg, None),
        };
        let Some(t) = cur else { return false };
        let mut v = t.get(name);
        if let Some(i) = index {
            v = v.and_then(|v| v.as_array()).and_then(|a| a.get(i));
        }
        let Some(v) = v else { return false };
        value = Some(v);
        cur = v.as_table();
    }
    value.is_some() && !key.is_empty()
}

/// Validation context: builds errors that name the file. Shared by every scenario kind (study A
/// here, study B in `teleop`, study C in `scenario_ac`, which add their own checks in their own
/// `impl Validator` blocks).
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

    pub(crate) fn param(&self, prefix: &str, e: ParamError) -> ScenarioError {
        self.invalid(&format!("{prefix}.{}", e.field), e.value, e.allowed)
    }

    pub(crate) fn count(&self, field: &str, len: usize) -> ScenarioError {
        self.invalid(field, format!("{len} entries"), &format!("exactly {JOINTS} (one per joint)"))
    }

    pub(crate) fn positive(&self, field: &str, x: f64) -> Result<(), ScenarioError> {
        if x.is_finite() && x > 0.0 { Ok(()) } else { Err(self.invalid(field, x, "> 0 (finite)")) }
    }

    pub(crate) fn finite(&self, field: &str, x: f64) -> Result<(), ScenarioError> {
        if x.is_finite() { Ok(()) } else { Err(self.invalid(field, x, "a finite number")) }
    }

    /// A per-joint vector with every entry finite and ≥ `min`.
    fn joint_vec(&self, field: &str, xs: &[f64], min: f64, allowed: &str) -> Result<Vector<JOINTS>, ScenarioError> {
        if xs.len() != JOINTS {
            return Err(self.count(field, xs.len()));
        }
        for (j, &x) in xs.iter().enumerate() {
            if !(x.is_finite() && x >= min) {
                return Err(self.invalid(&format!("{field}[{j}]"), x, allowed));
            }
        }
        Ok(Vector::<JOINTS>::from_column_slice(xs))
    }

    fn positive_vec(&self, field: &str, xs: &[f64]) -> Result<Vector<JOINTS>, ScenarioError> {
        let v = self.joint_vec(field, xs, 0.0, "> 0 (finite)")?;
        match v.iter().position(|&x| x <= 0.0) {
            Some(j) => Err(self.invalid(&format!("{field}[{j}]"), v[j], "> 0 (finite)")),
            None => Ok(v),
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
        }
    }

    fn friction(&self, prefix: &str, f: &FrictionSpec) -> Result<Friction<JOINTS>, ScenarioError> {
        let c = self.joint_vec(&format!("{prefix}.coulomb"), &f.coulomb, 0.0, ">= 0 (N m)")?;
        let v = self.joint_vec(&format!("{prefix}.viscous"), &f.viscous, 0.0, ">= 0 (N m s/rad)")?;
        Friction::new(c.into(), v.into()).map_err(|e| self.param(prefix, e))
    }

    pub(crate) fn signals(&self, prefix: &str, s: &[SignalSpec]) -> Result<JointSignals<JOINTS>, ScenarioError> {
        if s.len() != JOINTS {
            return Err(self.count(prefix, s.len()));
        }
        let mut out = JointSignals::zero();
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
            out.0[j] = SumOfSines { offset: sig.offset, terms };
        }
        Ok(out)
    }

    fn controller(&self, c: &ControllerSpec, dt: f64) -> Result<AnyController, ScenarioError> {
        let model = self.plant("controller.nominal.plant", &c.nominal.plant)?;
        let friction = self.friction("controller.nominal.friction", &c.nominal.friction)?;
        let nominal = NominalModel { model, friction };
        let kind = c.kind.as_str();
        let unused = |section: &str| {
            self.invalid(&format!("controller.{section}"), "a table", &format!("absent for kind = \"{kind}\""))
        };
        let missing = |section: &str| {
            self.invalid(&format!("controller.{section}"), "missing", &format!("a table for kind = \"{kind}\""))
        };
        match c.kind {
            ControllerKind::Pd => {
                if c.sliding.is_some() {
                    return Err(unused("sliding"));
                }
                if c.estimator.is_some() {
                    return Err(unused("estimator"));
                }
                let p = c.pd.as_ref().ok_or_else(|| missing("pd"))?;
                let kp = self.joint_vec("controller.pd.kp", &p.kp, 0.0, ">= 0")?;
                let kd = self.joint_vec("controller.pd.kd", &p.kd, 0.0, ">= 0")?;
                let pd = Pd::new(kp, kd, p.gravity_compensation.then_some(model))
                    .map_err(|e| self.param("controller.pd", e))?;
                Ok(AnyController::Pd(pd))
            }
            ControllerKind::Smc | ControllerKind::Rasmc => {
                if c.pd.is_some() {
                    return Err(unused("pd"));
                }
                let s = c.sliding.as_ref().ok_or_else(|| missing("sliding"))?;
                let law = self.sliding(s, nominal)?;
                if c.kind == ControllerKind::Smc {
                    if c.estimator.is_some() {
                        return Err(unused("estimator"));
                    }
                    return Ok(AnyController::Smc(Smc { law }));
                }
                let e = c.estimator.as_ref().ok_or_else(|| missing("estimator"))?;
                let conv = match e.width_convention {
                    WidthConventionSpec::TwoBSquared => WidthConvention::TwoBSquared,
                    WidthConventionSpec::BSquared => WidthConvention::BSquared,
                };
                let layer =
                    RbfLayer::new(&e.centres, &[e.width], conv).map_err(|e| self.param("controller.estimator", e))?;
                let sg = self.positive_vec("controller.estimator.s_gain", &e.s_gain)?;
                let tg = self.positive_vec("controller.estimator.t_gain", &e.t_gain)?;
                let nn: [DeadZoneNn; JOINTS] = core::array::from_fn(|j| DeadZoneNn {
                    estimator: layer,
                    compensator: layer,
                    s_gain: sg[j],
                    t_gain: tg[j],
                    k1: e.k1,
                    k2: e.k2,
                    w_d0: e.w_d0,
                    w_c0: e.w_c0,
                });
                let s_norm = match e.s_norm {
                    SNormSpec::Joint => SNorm::Joint,
                    SNormSpec::Vector => SNorm::Vector,
                };
                let r = Rasmc::new(law, nn, s_norm, dt).map_err(|e| self.param("controller.estimator", e))?;
                Ok(AnyController::Rasmc(r))
            }
        }
    }

    fn sliding(
        &self,
        s: &SlidingSpec,
        nominal: NominalModel<JOINTS, TwoLinkArm>,
    ) -> Result<SlidingModeLaw<JOINTS, TwoLinkArm>, ScenarioError> {
        let c = self.positive_vec("controller.sliding.c", &s.c)?;
        let kg = self.joint_vec("controller.sliding.kg", &s.kg, 0.0, ">= 0")?;
        let ks = self.joint_vec("controller.sliding.ks", &s.ks, 0.0, ">= 0")?;
        let switching = match (s.switching, &s.boundary_layer) {
            (SwitchingKind::Sign, _) => Switching::Sign,
            (SwitchingKind::BoundaryLayer, Some(phi)) => {
                Switching::BoundaryLayer(self.positive_vec("controller.sliding.boundary_layer", phi)?)
            }
            (SwitchingKind::BoundaryLayer, None) => {
                return Err(self.invalid(
                    "controller.sliding.boundary_layer",
                    "missing",
                    "one width > 0 per joint for switching = \"boundary_layer\"",
                ));
            }
        };
        let sign = match s.switching_sign {
            SwitchingSignSpec::Plus => SwitchingSign::Plus,
            SwitchingSignSpec::AsPrinted => SwitchingSign::AsPrinted,
        };
        let law = SlidingModeLaw { surface: SlidingSurface { c }, kg, ks, switching, sign, nominal };
        law.validate().map_err(|e| self.param("controller.sliding", e))?;
        Ok(law)
    }
}

/// The runtime controller, dispatched by enum (no `Box<dyn>` in the loop). RASMC's inline weight
/// storage makes it the large variant; one value exists per run, so it is not boxed.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum AnyController {
    /// PD.
    Pd(Pd<JOINTS, TwoLinkArm>),
    /// SMC.
    Smc(Smc<JOINTS, TwoLinkArm>),
    /// RASMC.
    Rasmc(Rasmc<JOINTS, TwoLinkArm>),
}

/// A validated scenario, ready to run.
#[derive(Debug, Clone)]
pub struct Built {
    /// Scenario name.
    pub name: String,
    /// Controller kind.
    pub kind: ControllerKind,
    /// Timing.
    pub sim: SimConfig,
    /// True plant.
    pub plant: Plant<JOINTS, TwoLinkArm>,
    /// Actuators.
    pub actuators: [Actuator; JOINTS],
    /// Controller.
    pub controller: AnyController,
    /// Reference.
    pub reference: Reference<JOINTS>,
    /// Initial state.
    pub x0: State<JOINTS>,
    /// Metric settings.
    pub metrics: MetricSettings,
}

impl Built {
    /// Runs the scenario.
    pub fn run(&self) -> RunOutput {
        let (c, p, a, r, x0) = (&self.sim, &self.plant, &self.actuators, &self.reference, self.x0);
        match &self.controller {
            AnyController::Pd(k) => simulate(c, p, a, k, r, x0),
            AnyController::Smc(k) => simulate(c, p, a, k, r, x0),
            AnyController::Rasmc(k) => simulate(c, p, a, k, r, x0),
        }
    }
}
