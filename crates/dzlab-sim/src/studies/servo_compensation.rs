//! # Issue 24: the papers' compensators on the identified XL-330 servo (`dzlab reproduce servo`)
//!
//! **Question.** Does seed 000's compensation (RASMC: SMC + the RBF dead-zone estimator and
//! compensator) help on a real servo whose "dead zone" is stiction and load-dependent friction,
//! compared with the servo's own firmware position loop? By how much, and when not?
//!
//! **Plant.** The identified XL-330 pendulum: the fitted servo model of
//! `scenarios/servo/fitted/xl330_m6.toml` (dzlab's best held-out model, BAM's M6 friction class)
//! on the logs' bench (0.49 kg at 0.10 m), as the engine's [`ServoPlant`]: input = winding voltage,
//! clipped at `±V_in` by the actuator chain's saturation (no dead zone there: the servo's is in its
//! friction budget), one 5-ms servo step per control sample (the step it was identified with).
//!
//! **Controllers**, all commanding the voltage on the same references, durations, sensor (the
//! servo's 12-bit encoder, backward-difference speed) and sample period:
//! - `firmware_kp{K}`: the servo's own P loop ([`FirmwareLoop`]) at the register gains of the
//!   study file (the logs used 100…800);
//! - `pd`, `smc`, `rasmc`: the core's laws from ordinary scenario files (`pd.toml`, `smc.toml`,
//!   `rasmc.toml` beside the study file) with `N = 1` and the nominal rigid pendulum of
//!   `models/xl330_pendulum.urdf` (`m l²`, `m g l`; no friction, no armature), their torque request
//!   turned into a voltage by the **nominal motor inverse** `u = R τ / k_t + k_t q̇`
//!   ([`VoltageDrive`], motor of the study file's `[drive]`).
//!
//! **Cases.** Each `[[case]]` of the study file replaces the controller files' `[[reference]]`.
//!
//! **Monte Carlo.** `[uncertainty] draws` servo models whose every fitted parameter is drawn
//! uniformly and independently in its leave-one-log-out range `[loo_min, loo_max]` of the fit's
//! `fit.json` (the spread of the refits that each left one log out: how well the eight logs pin
//! the parameter down), seeded (ChaCha12, one stream per draw). Every controller runs every case
//! on every draw; the report gives the median and the 10th/90th percentiles of the tracking MAE.
//!
//! **Tracking MAE** of a run: `mean_k |q_ref(t_k) − q(t_k)|` over the trace's rows (the true
//! plant angle, not the quantised one) \[rad\].
//!
//! The claims ([`claims`]) are checks stated before the study was run; they are reported as they
//! come out.
use super::{Claim, StudyInputs};
use crate::engine::arm::ArmSystem;
use crate::engine::{self, TraceRecorder};
use crate::metrics::RunMetrics;
use crate::scenario::{AnyBuilt, ArmBuilt, Scenario, ScenarioError};
use crate::servo_plant::ServoPlant;
use crate::servo_replay::{Pendulum, ServoModel};
use crate::servo_scenario::ServoScenario;
use crate::simulator::RunOutput;
use dzlab_core::actuator::{Actuator, DcMotor, Saturation, ServoFirmware};
use dzlab_core::control::{Controller, FirmwareLoop, VoltageDrive};
use dzlab_core::dynamics::chain::ChainModel;
use rand::SeedableRng;
use rand::rngs::ChaCha12Rng;
use rand_distr::{Distribution, Uniform};
use schemars::JsonSchema;
use serde::Deserialize;
use serde_json::json;

/// The study file, relative to `scenarios/`.
pub const STUDY_FILE: &str = "servo/compensation/study.toml";

/// The study's name in `dzlab reproduce`.
pub const STUDY: &str = "servo";

/// Claim thresholds, fixed before the study was run (see [`claims`]).
pub mod thresholds {
    /// RASMC's MAE at least this fraction below the stiffest firmware loop's, on every case.
    pub const RASMC_VS_FIRMWARE: f64 = 0.30;
    /// RASMC's MAE at least this fraction below SMC's (the networks' own contribution), on every
    /// case: study A's 6-joint criterion (10 %).
    pub const RASMC_VS_SMC: f64 = 0.10;
    /// Fraction of Monte Carlo draws on which RASMC beats the stiffest firmware loop on every case.
    pub const MC_WIN_FRACTION: f64 = 0.90;
    /// `|MAE(f32) − MAE(f64)|` of RASMC at most this \[rad\] on every case.
    pub const F32_MAE_DIFF: f64 = 1e-3;
}

/// `study.toml` of `dzlab reproduce servo` (`scenarios/servo/compensation/study.toml`).
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "ServoCompensationStudy")]
pub struct CompensationSpec {
    /// Study name.
    pub name: String,
    /// What it is.
    pub description: String,
    /// The identified servo model (a `dzlab fit` output scenario), relative to this file.
    pub servo: String,
    /// Its `fit.json` (parameters and leave-one-log-out ranges), relative to this file.
    pub fit: String,
    /// The torque-law scenario files (PD, SMC, RASMC), relative to this file.
    pub controllers: Vec<String>,
    /// Supply `V_in` \[V\] > 0: the actuator saturation `±V_in` and the firmware's duty scale.
    pub supply: f64,
    /// The bench.
    pub bench: BenchSpec,
    /// The firmware baselines.
    pub firmware: FirmwareSpec,
    /// The nominal motor the torque laws invert.
    pub drive: DriveSpec,
    /// The reference cases.
    pub case: Vec<CaseSpec>,
    /// Monte Carlo over the fitted parameters.
    pub uncertainty: McSpec,
}

/// `[bench]`.
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "ServoStudyBench")]
pub struct BenchSpec {
    /// Load mass \[kg\] > 0.
    pub mass: f64,
    /// Its distance from the axis \[m\] > 0.
    pub length: f64,
}

/// `[firmware]`.
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "ServoStudyFirmware")]
pub struct FirmwareSpec {
    /// Register gains `k_p` > 0 of the baseline runs (the last is "the stiffest", used by the
    /// claims).
    pub kp: Vec<f64>,
}

/// `[drive]`: the nominal motor of [`VoltageDrive`] (also an arm scenario's `[actuator.drive]`
/// for `[[actuator]] kind = "servo"`).
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "ServoStudyDrive")]
pub struct DriveSpec {
    /// `k_t` \[N·m/A\] > 0.
    pub k_t: f64,
    /// `R` \[Ω\] > 0.
    pub resistance: f64,
    /// Gear ratio > 0 (1: output-side `k_t`).
    pub gear_ratio: f64,
}

/// `[[case]]`.
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "ServoStudyCase")]
pub struct CaseSpec {
    /// Case name (a folder name).
    pub name: String,
    /// What it tests.
    pub description: String,
    /// The reference: `[[reference]]`'s array (one sum of sines), as in an arm scenario.
    #[schemars(with = "crate::scenario::ReferenceSpec")]
    pub reference: toml::Value,
}

/// `[uncertainty]`: the Monte Carlo over the fitted parameters.
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "ServoStudyUncertainty")]
pub struct McSpec {
    /// Number of draws (0 ..= 10000; 0 = none).
    pub draws: usize,
    /// Seed.
    pub seed: u64,
}

/// One simulated run.
#[derive(Debug, Clone)]
pub struct ServoRun {
    /// `CASE/CONTROLLER`.
    pub name: String,
    /// Case name.
    pub case: String,
    /// Controller name (`firmware_kp800`, `pd`, `smc`, `rasmc`, `rasmc_f32`).
    pub controller: String,
    /// Trace and termination.
    pub output: RunOutput,
    /// SPEC metrics.
    pub metrics: RunMetrics,
    /// Tracking MAE \[rad\].
    pub mae_rad: f64,
}

/// Percentiles of one controller's MAE on one case over the draws.
#[derive(Debug, Clone, PartialEq)]
pub struct McRow {
    /// Case.
    pub case: String,
    /// Controller.
    pub controller: String,
    /// Every draw's MAE \[rad\], in draw order.
    pub mae_rad: Vec<f64>,
}

/// The study's result.
#[derive(Debug, Clone)]
pub struct ServoStudy {
    /// The study file as read.
    pub spec: CompensationSpec,
    /// How errors name it.
    pub file: String,
    /// The nominal (fitted) servo model.
    pub model: ServoModel,
    /// Runs on the fitted model, case-major, controllers in [`ServoStudy::controllers`] order.
    pub runs: Vec<ServoRun>,
    /// Controller names in run order.
    pub controllers: Vec<String>,
    /// Monte Carlo rows (case-major, the f64 controllers).
    pub montecarlo: Vec<McRow>,
    /// The drawn parameters' names and ranges `(name, lo, hi)`.
    pub mc_ranges: Vec<(String, f64, f64)>,
    /// RASMC's tracking MAE per case \[rad\] for each initial weight of [`SENSITIVITY_W0`].
    pub sensitivity: Vec<(f64, Vec<f64>)>,
    /// Claims.
    pub claims: Vec<Claim>,
}

/// The initial weights `W0` (both networks) of RASMC's sensitivity rows.
pub const SENSITIVITY_W0: [f64; 5] = [0.0, 0.05, 0.1, 0.2, 0.5];

fn invalid(file: &str, field: &str, value: impl ToString, allowed: &str) -> ScenarioError {
    ScenarioError::Invalid { file: file.into(), field: field.into(), value: value.to_string(), allowed: allowed.into() }
}

/// One controller file (`text`, named `file`), built for one case (its reference replacing the
/// file's) with those of `overrides` whose key the file has: the 1-joint chain scenario.
pub fn build_case(
    text: &str,
    file: &str,
    case: &CaseSpec,
    overrides: &[String],
) -> Result<Box<ArmBuilt<1, ChainModel<1>>>, ScenarioError> {
    let mut table: toml::Table =
        toml::from_str(text).map_err(|e| invalid(file, "(file)", e.message(), "a TOML arm scenario"))?;
    let overrides: Vec<String> = overrides.iter().filter(|a| crate::scenario::has_key(&table, a)).cloned().collect();
    table.insert("reference".into(), case.reference.clone());
    let text = toml::to_string(&table).map_err(|e| invalid(file, "reference", e, "a TOML value"))?;
    let sc = Scenario::from_toml_str(&text, file, &overrides)?;
    match sc.build_arm(file)? {
        AnyBuilt::Chain1(b) => Ok(b),
        other => {
            Err(invalid(file, "plant.file", format!("{} joints", other.joints()), "a 1-joint chain (the pendulum)"))
        }
    }
}

/// Runs `c` (commanding volts) on the servo `plant` through the actuator chain `act`, with the
/// scenario `b`'s reference, sensor, initial state, timing and limits, on the engine.
pub fn simulate<C: Controller<1>>(
    b: &ArmBuilt<1, ChainModel<1>>,
    plant: &ServoPlant,
    act: &[Actuator; 1],
    c: &C,
) -> RunOutput {
    let system = ArmSystem {
        plant,
        actuators: act,
        sensors: &b.sensors,
        controller: c,
        reference: &b.reference,
        x0: b.x0,
        timing: b.sim.timing(),
        limits: b.sim.limits(),
    };
    let mut rec = TraceRecorder::default();
    let termination = engine::run(&system, &mut [&mut rec]);
    RunOutput { trace: rec.into_trace(), termination }
}

/// Tracking MAE `mean |q_ref − q|` \[rad\] of a 1-joint trace (NaN for an empty one).
pub fn tracking_mae(out: &RunOutput) -> f64 {
    let (q, r) = (out.trace.column("q_1"), out.trace.column("qref_1"));
    q.iter().zip(&r).map(|(a, b)| (b - a).abs()).sum::<f64>() / q.len() as f64
}

/// The controllers of one case, ready to run.
struct CaseControllers {
    case: String,
    /// `(name, built scenario)` of the torque laws (f64) and, for the last (RASMC), its f32 twin.
    laws: Vec<(String, Box<ArmBuilt<1, ChainModel<1>>>)>,
}

/// Runs the firmware baselines (gains of the study file) and every torque law of `cc` (behind the
/// nominal motor inverse `drive`) on the servo `model`: `(name, output, controller kind, firmware kp or 0)`.
fn run_case(
    spec: &CompensationSpec,
    cc: &CaseControllers,
    model: &ServoModel,
    drive: &DcMotor,
) -> Vec<(String, RunOutput, &'static str, f64)> {
    let plant = ServoPlant { model: *model, bench: Pendulum { mass: spec.bench.mass, length: spec.bench.length } };
    let act = [Actuator { dead_zone: None, saturation: Saturation { limit: spec.supply } }];
    let mut out = Vec::new();
    let first = &cc.laws[0].1;
    for &kp in &spec.firmware.kp {
        let fw = FirmwareLoop {
            firmware: ServoFirmware { kp, error_gain: model.error_gain, max_duty: model.max_duty },
            supply: spec.supply,
        };
        let o = simulate(first, &plant, &act, &fw);
        out.push((format!("firmware_kp{kp}"), o, "firmware", kp));
    }
    for (name, b) in &cc.laws {
        let c = VoltageDrive::new(b.controller.clone(), *drive);
        let o = simulate(b, &plant, &act, &c);
        out.push((name.clone(), o, b.kind.as_str(), 0.0));
    }
    out
}

/// Reads the study from `inputs` and runs it.
pub fn run(inputs: &StudyInputs) -> Result<ServoStudy, ScenarioError> {
    super::not_interrupted()?;
    let sf = inputs.read(STUDY_FILE)?;
    let file = sf.file.clone();
    let spec: CompensationSpec = toml::from_str(&sf.text)
        .map_err(|e| invalid(&file, "(file)", e.message().trim(), "the study schema (docs/servo_compensation.md)"))?;
    if !(spec.supply.is_finite() && spec.supply > 0.0) {
        return Err(invalid(&file, "supply", spec.supply, "> 0 (V)"));
    }
    for (k, v) in [("bench.mass", spec.bench.mass), ("bench.length", spec.bench.length)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(&file, k, v, "> 0"));
        }
    }
    if spec.firmware.kp.is_empty() || spec.firmware.kp.iter().any(|k| !(k.is_finite() && *k > 0.0)) {
        return Err(invalid(&file, "firmware.kp", format!("{:?}", spec.firmware.kp), "a non-empty list of gains > 0"));
    }
    let drive = DcMotor::new(spec.drive.k_t, spec.drive.resistance, 0.0, spec.drive.gear_ratio)
        .map_err(|e| invalid(&file, &format!("drive.{}", e.field), e.value, e.allowed))?;
    if spec.case.is_empty() {
        return Err(invalid(&file, "case", "none", "at least one [[case]]"));
    }
    if spec.uncertainty.draws > 10_000 {
        return Err(invalid(&file, "uncertainty.draws", spec.uncertainty.draws, "0 ..= 10000"));
    }
    if spec.controllers.is_empty() {
        return Err(invalid(&file, "controllers", "[]", "the torque-law scenario files (pd, smc, rasmc)"));
    }
    // The servo model and its fit.
    let (servo_text, servo_file) = crate::scenario::read_relative(&file, &spec.servo)
        .map_err(|e| invalid(&file, "servo", e, "a readable servo scenario"))?;
    let servo_sc = ServoScenario::parse(&servo_text)
        .map_err(|e| invalid(&servo_file, "(file)", e.message().trim(), "a servo scenario (scenarios/servo/)"))?;
    let (model, dt) = servo_sc.build().map_err(|e| invalid(&servo_file, e.field, e.value, e.allowed))?;
    // The replay-only options of the fidelity steps are not part of this plant (ServoPlant takes
    // one servo step per period with the model's own motor; the firmware baseline acts on the goal
    // at once): a servo file that uses one is refused rather than silently run without it.
    for (field, off, value) in [
        ("firmware.goal_delay", model.goal_delay == 0.0, model.goal_delay.to_string()),
        ("firmware.position_lead", model.position_lead == 0.0, model.position_lead.to_string()),
        ("bench.substeps", model.substeps == 1, model.substeps.to_string()),
        ("motor.resistance_temp_coeff", model.resistance_temp_coeff == 0.0, model.resistance_temp_coeff.to_string()),
    ] {
        if !off {
            return Err(invalid(&servo_file, field, value, "its default (this study's plant does not model it)"));
        }
    }
    if servo_sc.friction_kind() == "lugre" {
        return Err(invalid(
            &servo_file,
            "friction.kind",
            "lugre",
            "\"m1\" or \"m6\" (this study's plant has no bristle state)",
        ));
    }
    let (fit_text, fit_file) = crate::scenario::read_relative(&file, &spec.fit)
        .map_err(|e| invalid(&file, "fit", e, "a readable fit.json"))?;
    let mc_ranges = loo_ranges(&fit_text, &fit_file, &servo_sc)?;

    // The controller files, one build per case.
    let mut texts = Vec::new();
    for (i, c) in spec.controllers.iter().enumerate() {
        let (t, f) = crate::scenario::read_relative(&file, c)
            .map_err(|e| invalid(&file, &format!("controllers[{i}]"), e, "a readable arm scenario"))?;
        texts.push((t, f));
    }
    // The user's --set: each must name a value of at least one controller file.
    for a in &inputs.set {
        let known = texts
            .iter()
            .any(|(t, _)| toml::from_str::<toml::Table>(t).is_ok_and(|tb| crate::scenario::has_key(&tb, a)));
        if !known {
            return Err(ScenarioError::Override {
                file: format!("reproduce {STUDY}"),
                assignment: a.clone(),
                message: format!(
                    "`{}` names no field of any scenario file of the study ({})",
                    a.split_once('=').map_or(a.as_str(), |(k, _)| k.trim()),
                    texts.iter().map(|(_, f)| f.as_str()).collect::<Vec<_>>().join(", ")
                ),
            });
        }
    }
    let mut cases = Vec::new();
    for case in &spec.case {
        let mut laws = Vec::new();
        for (t, f) in &texts {
            let b = build_case(t, f, case, &inputs.set)?;
            let timing = b.sim.timing();
            if timing.substeps != 1 || (timing.control_period - dt).abs() > 1e-12 * dt {
                return Err(invalid(
                    f,
                    "timing.plant_step",
                    format!("{} s with {} sub-steps", timing.control_period / timing.substeps as f64, timing.substeps),
                    &format!("one plant step per control period, equal to the servo model's bench.dt = {dt} s"),
                ));
            }
            laws.push((b.name.strip_prefix("servo_").unwrap_or(&b.name).to_string(), b));
        }
        // RASMC's f32 twin (the last file), for the precision claim.
        let (t, f) = texts.last().expect("controllers is non-empty");
        let mut set = inputs.set.clone();
        set.push("controller.precision=\"f32\"".into());
        let b = build_case(t, f, case, &set)?;
        laws.push((format!("{}_f32", b.name.strip_prefix("servo_").unwrap_or(&b.name)), b));
        cases.push(CaseControllers { case: case.name.clone(), laws });
    }
    let first = &cases[0].laws[0].1;
    let (duration, x0) = (first.sim.timing().periods, first.x0);
    for cc in &cases {
        for (_, b) in &cc.laws {
            if b.sim.timing().periods != duration || b.x0 != x0 {
                return Err(invalid(
                    &file,
                    "controllers",
                    &b.name,
                    "files with the same duration, timing and [initial] state",
                ));
            }
        }
    }

    // The runs on the fitted model, one thread per case.
    let results: Vec<Vec<(String, RunOutput, &'static str, f64)>> = std::thread::scope(|s| {
        let hs: Vec<_> = cases.iter().map(|cc| s.spawn(|| run_case(&spec, cc, &model, &drive))).collect();
        hs.into_iter().map(|h| h.join().expect("servo run panicked")).collect()
    });
    super::not_interrupted()?;
    let first = &cases[0].laws[0].1;
    let mut runs = Vec::new();
    let mut controllers = Vec::new();
    for (cc, res) in cases.iter().zip(results) {
        controllers = res.iter().map(|r| r.0.clone()).collect();
        for (name, output, kind, _) in res {
            let full = format!("{}/{}", cc.case, name);
            let metrics = RunMetrics::compute(&full, kind, output.termination.kind(), &output.trace, 1, &first.metrics);
            let mae_rad = tracking_mae(&output);
            runs.push(ServoRun { name: full, case: cc.case.clone(), controller: name, output, metrics, mae_rad });
        }
    }

    // Monte Carlo: the f64 controllers on drawn models (a thread per draw chunk).
    let draws = spec.uncertainty.draws;
    let models: Vec<ServoModel> = (0..draws)
        .map(|i| draw_model(&servo_sc, &mc_ranges, spec.uncertainty.seed, i as u64, &servo_file))
        .collect::<Result<_, _>>()?;
    let per_draw: Vec<Vec<Vec<f64>>> = {
        use rayon::prelude::*;
        models
            .par_iter()
            .map(|m| {
                cases
                    .iter()
                    .map(|cc| {
                        let n = cc.laws.len() - 1; // without the f32 twin
                        let cc1 = CaseControllers { case: cc.case.clone(), laws: cc.laws[..n].to_vec() };
                        run_case(&spec, &cc1, m, &drive).iter().map(|r| tracking_mae(&r.1)).collect()
                    })
                    .collect()
            })
            .collect()
    };
    super::not_interrupted()?;
    let mut montecarlo = Vec::new();
    let n_f64 = controllers.len() - 1;
    for (ci, cc) in cases.iter().enumerate() {
        for (k, name) in controllers[..n_f64].iter().enumerate() {
            montecarlo.push(McRow {
                case: cc.case.clone(),
                controller: name.clone(),
                mae_rad: per_draw.iter().map(|d| d[ci][k]).collect(),
            });
        }
    }
    // Sensitivity of RASMC (the last file) to its initial weights, on the fitted model.
    let (t, f) = texts.last().expect("controllers is non-empty");
    let plant = ServoPlant { model, bench: Pendulum { mass: spec.bench.mass, length: spec.bench.length } };
    let act = [Actuator { dead_zone: None, saturation: Saturation { limit: spec.supply } }];
    let mut sensitivity = Vec::new();
    for &w0 in &SENSITIVITY_W0 {
        let mut set = inputs.set.clone();
        set.push(format!("controller.estimator.w_d0=[{w0:?}]"));
        set.push(format!("controller.estimator.w_c0=[{w0:?}]"));
        let mut maes = Vec::new();
        for case in &spec.case {
            let b = build_case(t, f, case, &set)?;
            maes.push(tracking_mae(&simulate(&b, &plant, &act, &VoltageDrive::new(b.controller.clone(), drive))));
        }
        sensitivity.push((w0, maes));
    }
    super::not_interrupted()?;
    let claims = claims(&spec, &runs, &controllers, &montecarlo, draws);
    Ok(ServoStudy { spec, file, model, runs, controllers, montecarlo, mc_ranges, sensitivity, claims })
}

/// The fitted parameters' leave-one-log-out ranges `(name, loo_min, loo_max)` from `fit.json`,
/// each a parameter of `sc` with `loo_min ≤ loo_max`, both finite.
fn loo_ranges(text: &str, file: &str, sc: &ServoScenario) -> Result<Vec<(String, f64, f64)>, ScenarioError> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| invalid(file, "(file)", e, "JSON"))?;
    let params = v["parameters"].as_array().ok_or_else(|| invalid(file, "parameters", "missing", "a list"))?;
    let mut out = Vec::new();
    for (i, p) in params.iter().enumerate() {
        let name =
            p["name"].as_str().ok_or_else(|| invalid(file, &format!("parameters[{i}].name"), "missing", "a string"))?;
        if sc.param(name).is_none() {
            return Err(invalid(file, &format!("parameters[{i}].name"), name, "a parameter of the servo scenario"));
        }
        let num = |k: &str| {
            p[k].as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| invalid(file, &format!("parameters[{i}].{k}"), &p[k], "a finite number"))
        };
        let (lo, hi) = (num("loo_min")?, num("loo_max")?);
        if lo > hi {
            return Err(invalid(file, &format!("parameters[{i}].loo_min"), lo, "<= loo_max"));
        }
        out.push((name.to_string(), lo, hi));
    }
    Ok(out)
}

/// Draw `i` of the servo model: every ranged parameter uniform in its range (stream `(seed, i)`).
fn draw_model(
    sc: &ServoScenario,
    ranges: &[(String, f64, f64)],
    seed: u64,
    i: u64,
    file: &str,
) -> Result<ServoModel, ScenarioError> {
    let mut rng = ChaCha12Rng::seed_from_u64(seed ^ i.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let mut s = sc.clone();
    for (name, lo, hi) in ranges {
        let x = if hi > lo { Uniform::new_inclusive(*lo, *hi).expect("finite range").sample(&mut rng) } else { *lo };
        s.set_param(name, x);
    }
    s.build()
        .map(|m| m.0)
        .map_err(|e| invalid(file, e.field, e.value, &format!("{} (Monte Carlo draw {i})", e.allowed)))
}

/// The `q`-th quantile (0 ..= 1) of `v` by linear interpolation between order statistics (NaN
/// for an empty `v`).
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return f64::NAN;
    }
    let x = q * (s.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x - x.floor());
    if i + 1 < s.len() { s[i] + f * (s[i + 1] - s[i]) } else { s[i] }
}

fn mae_of(runs: &[ServoRun], case: &str, controller: &str) -> f64 {
    runs.iter().find(|r| r.case == case && r.controller == controller).map_or(f64::NAN, |r| r.mae_rad)
}

/// The study's claims, each a measurable check with its threshold ([`thresholds`]).
pub fn claims(
    spec: &CompensationSpec,
    runs: &[ServoRun],
    controllers: &[String],
    mc: &[McRow],
    draws: usize,
) -> Vec<Claim> {
    let fw = controllers.iter().rfind(|c| c.starts_with("firmware_")).cloned().unwrap_or_default();
    let cases: Vec<&str> = spec.case.iter().map(|c| c.name.as_str()).collect();
    let red = |a: &str, b: &str| -> Vec<(String, f64, f64, f64)> {
        cases
            .iter()
            .map(|c| {
                let (x, y) = (mae_of(runs, c, a), mae_of(runs, c, b));
                (c.to_string(), x, y, 1.0 - x / y)
            })
            .collect()
    };
    let table = |v: &[(String, f64, f64, f64)], a: &str, b: &str| {
        json!(v.iter().map(|(c, x, y, r)| json!({"case": c, a: x, b: y, "reduction": r})).collect::<Vec<_>>())
    };
    let mut out = Vec::new();
    let r = red("rasmc", &fw);
    out.push(Claim {
        id: "rasmc_beats_firmware".into(),
        claim: format!("RASMC (voltage mode, nominal pendulum model, RBF compensator) tracks better than the servo's own firmware loop at its stiffest gain ({fw}) on the identified servo"),
        paper: json!(format!("tracking MAE at least {:.0} % lower on every case", 100.0 * thresholds::RASMC_VS_FIRMWARE)),
        ours: table(&r, "rasmc_mae_rad", "firmware_mae_rad"),
        criterion: format!("1 − MAE(rasmc)/MAE({fw}) ≥ {} on every case (fitted model)", thresholds::RASMC_VS_FIRMWARE),
        holds: r.iter().all(|x| x.3 >= thresholds::RASMC_VS_FIRMWARE),
    });
    let r = red("rasmc", "smc");
    out.push(Claim {
        id: "rbf_compensation_helps".into(),
        claim: "the RBF dead-zone estimator/compensator itself helps: RASMC tracks better than the same SMC without the networks (seed 000's claim, here on real stiction and friction it was never told about)".into(),
        paper: json!(format!("tracking MAE at least {:.0} % lower than SMC's on every case", 100.0 * thresholds::RASMC_VS_SMC)),
        ours: table(&r, "rasmc_mae_rad", "smc_mae_rad"),
        criterion: format!("1 − MAE(rasmc)/MAE(smc) ≥ {} on every case (fitted model)", thresholds::RASMC_VS_SMC),
        holds: r.iter().all(|x| x.3 >= thresholds::RASMC_VS_SMC),
    });
    let win = if draws == 0 {
        f64::NAN
    } else {
        (0..draws)
            .filter(|&i| {
                cases.iter().all(|c| {
                    let m = |k: &str| {
                        mc.iter().find(|r| r.case == *c && r.controller == k).map_or(f64::NAN, |r| r.mae_rad[i])
                    };
                    m("rasmc") < m(&fw)
                })
            })
            .count() as f64
            / draws as f64
    };
    out.push(Claim {
        id: "rasmc_beats_firmware_over_the_fit_uncertainty".into(),
        claim: format!("RASMC's advantage over {fw} survives the fitted parameters' uncertainty (Monte Carlo over their leave-one-log-out ranges)"),
        paper: json!(format!("RASMC better on every case in at least {:.0} % of the draws", 100.0 * thresholds::MC_WIN_FRACTION)),
        ours: json!({"draws": draws, "fraction_rasmc_better_on_every_case": win}),
        criterion: format!("the fraction of draws in which RASMC is better on every case is at least {} (with no draws the claim fails)", thresholds::MC_WIN_FRACTION),
        holds: win >= thresholds::MC_WIN_FRACTION,
    });
    let d: Vec<(String, f64)> = cases
        .iter()
        .map(|c| (c.to_string(), (mae_of(runs, c, "rasmc_f32") - mae_of(runs, c, "rasmc")).abs()))
        .collect();
    out.push(Claim {
        id: "rasmc_f32_matches_f64".into(),
        claim: "the RASMC torque law computed in single precision (the core's f32 build, as a Cortex-M4F runs it; `[controller] precision = \"f32\"`) tracks as the f64 one on the servo".into(),
        paper: json!(format!("|MAE(f32) − MAE(f64)| ≤ {} rad on every case", thresholds::F32_MAE_DIFF)),
        ours: json!(d.iter().map(|(c, x)| json!({"case": c, "abs_mae_difference_rad": x})).collect::<Vec<_>>()),
        criterion: format!("≤ {} rad on every case", thresholds::F32_MAE_DIFF),
        holds: d.iter().all(|x| x.1 <= thresholds::F32_MAE_DIFF),
    });
    out
}

/// `report.json` (without the CLI's wall time).
pub fn report_json(s: &ServoStudy) -> serde_json::Value {
    let runs: Vec<_> = s
        .runs
        .iter()
        .map(|r| {
            json!({
                "run": r.name,
                "case": r.case,
                "controller": r.controller,
                "termination": r.metrics.termination,
                "tracking_mae_rad": r.mae_rad,
                "rms_error_rad": r.metrics.joints[0].rms_error,
                "max_abs_error_rad": r.metrics.joints[0].max_abs_error,
                "steady_state_max_abs_error_rad": r.metrics.joints[0].steady_state_max_abs_error,
                "control_energy": r.metrics.joints[0].control_energy,
            })
        })
        .collect();
    let mc: Vec<_> = s
        .montecarlo
        .iter()
        .map(|r| {
            json!({
                "run": format!("{}/{}", r.case, r.controller),
                "case": r.case,
                "controller": r.controller,
                "median_mae_rad": quantile(&r.mae_rad, 0.5),
                "p10_mae_rad": quantile(&r.mae_rad, 0.1),
                "p90_mae_rad": quantile(&r.mae_rad, 0.9),
                "mae_rad": r.mae_rad,
            })
        })
        .collect();
    json!({
        "study": STUDY,
        "file": s.file,
        "description": s.spec.description,
        "servo": s.spec.servo,
        "supply_v": s.spec.supply,
        "drive": {"k_t": s.spec.drive.k_t, "resistance": s.spec.drive.resistance, "gear_ratio": s.spec.drive.gear_ratio},
        "cases": s.spec.case.iter().map(|c| json!({"name": c.name, "description": c.description})).collect::<Vec<_>>(),
        "controllers": s.controllers,
        "runs": runs,
        "montecarlo": {
            "draws": s.spec.uncertainty.draws,
            "seed": s.spec.uncertainty.seed,
            "distribution": "each fitted parameter uniform and independent in its leave-one-log-out range [loo_min, loo_max] of fit.json",
            "ranges": s.mc_ranges.iter().map(|(n, lo, hi)| json!({"name": n, "lo": lo, "hi": hi})).collect::<Vec<_>>(),
            "rows": mc,
        },
        "best_per_case": s.spec.case.iter().map(|c| {
            let best = s.runs.iter().filter(|r| r.case == c.name && !r.controller.ends_with("_f32"))
                .min_by(|a, b| a.mae_rad.total_cmp(&b.mae_rad));
            json!({"case": c.name, "controller": best.map(|r| r.controller.clone()), "tracking_mae_rad": best.map(|r| r.mae_rad)})
        }).collect::<Vec<_>>(),
        "sensitivity": {
            "what": "RASMC rerun on the fitted model with another initial weight W0 of both networks (w_d0 = w_c0)",
            "rows": s.sensitivity.iter().map(|(w0, m)| json!({
                "w0": w0,
                "tracking_mae_rad": s.spec.case.iter().zip(m).map(|(c, x)| json!({"case": c.name, "mae_rad": x})).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
        },
        "claims": s.claims,
    })
}
