//! # Study A: the grinding robot (seed 000, Section 4.1)
//!
//! Runs PD, SMC (switching gain sized for the worst-case dead-zone loss), the ablation "RASMC
//! without its networks" (SMC with RASMC's small switching gain) and RASMC; checks the paper's
//! claims; and re-runs RASMC with one open or misprinted choice changed at a time (sensitivity).
//!
//! Some claims hinge on a gain the paper does not state (the PD gains, the SMC switching gain):
//! [`readings`] is the documented table of the plausible readings of each, and every claim that
//! uses such a run is re-checked under each reading ([`ClaimReadings`]), one reading at a time,
//! the other runs at their defaults. The default runs (and so each claim's `holds`) are unchanged.

use super::{Claim, ScenarioText, StudyInputs, close};
use crate::metrics::RunMetrics;
use crate::scenario::{ControllerSpec, DeadZoneSpec, DisturbanceSpec, JOINTS, PdController, Scenario, ScenarioError};
use crate::simulator::RunOutput;
use rayon::prelude::*;
use serde::Serialize;
use serde_json::json;
use std::path::Path;

/// Scenario files of the study, in report order (file stem = run name).
pub const RUNS: [&str; 4] = ["ffsgr_pd", "ffsgr_smc", "ffsgr_smc_small_gain", "ffsgr_rasmc"];

/// A run of the study.
#[derive(Debug, Clone)]
pub struct StudyRun {
    /// Scenario as run.
    pub scenario: Scenario,
    /// Trace and termination.
    pub output: RunOutput,
    /// Metrics.
    pub metrics: RunMetrics,
}

/// One sensitivity variant: RASMC with `overrides` applied.
#[derive(Debug, Clone, Serialize)]
pub struct Variant {
    /// What changed.
    pub label: String,
    /// The `--set` assignments that make the variant.
    pub overrides: Vec<String>,
    /// Termination kind.
    pub termination: String,
    /// Joint-1 convergence time \[s\] (`null` = never within the band).
    pub joint1_convergence_time_s: Option<f64>,
    /// Joint-1 steady-state max |e| \[rad\].
    pub joint1_steady_state_max_abs_error: f64,
    /// Joint-2 convergence time \[s\].
    pub joint2_convergence_time_s: Option<f64>,
    /// Joint-2 steady-state max |e| \[rad\].
    pub joint2_steady_state_max_abs_error: f64,
    /// Joint-1 chattering \[N·m/s\].
    pub joint1_chattering: f64,
    /// Joint-1 steady-state RMS of D̂ − D.
    pub joint1_dead_zone_rms_error: Option<f64>,
    /// This variant is the default scenario.
    pub is_default: bool,
}

/// One plausible reading of a gain the paper leaves unstated: a run of the study ([`RUNS`])
/// with `overrides` applied (the empty list: the scenario file as it is, the default reading).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Reading {
    /// Stable identifier (`pd_...`, `smc_...`).
    pub id: String,
    /// The run it replaces (a [`RUNS`] entry).
    pub run: String,
    /// What the reading is.
    pub label: String,
    /// Why it is plausible (and how its gains were sized).
    pub why: String,
    /// The `--set` assignments that make it (after the user's `--set`).
    pub overrides: Vec<String>,
}

/// The readings of the unstated gains, in report order: for each run whose gains the paper does
/// not give, the scenario file's own choice first (no overrides), then the other plausible
/// readings. The labels (and the `why` of the file's own readings) here are those of the shipped
/// scenario files; [`run_with`] rebuilds them from each reading's resolved scenario
/// ([`relabel`]), so a `--set` or another `--scenarios` folder is what the report says.
///
/// - PD (`ffsgr_pd`): the file's `k_p = 180`, `k_d = 30` with gravity compensation (the linear
///   part of the sliding-mode law, see the file); and the literal *pure* PD (no gravity
///   compensation) with large gains, sized so that the worst static error, (max |G₁| + the
///   larger dead-band offset) / k_p = (60 + 15) N·m / k_p, equals one of the convergence bands:
///   `k_p = 1500` for 0.05 rad and `k_p = 3750` for 0.02 rad; `k_d = k_p / 6` keeps the error
///   dynamics of the sliding surface (c = 6).
/// - SMC (`ffsgr_smc`): the file's switching gain 16 (the worst dead-zone loss plus friction
///   plus disturbance, 15.7, rounded up) and 20.
pub fn readings() -> Vec<Reading> {
    let r = |id: &str, run: &str, label: &str, why: &str, o: &[&str]| Reading {
        id: id.into(),
        run: run.into(),
        label: label.into(),
        why: why.into(),
        overrides: o.iter().map(|x| x.to_string()).collect(),
    };
    let pure = |kp: &str, kd: &str| {
        [
            format!("controller.pd.kp=[{kp}, {kp}]"),
            format!("controller.pd.kd=[{kd}, {kd}]"),
            "controller.pd.gravity_compensation=false".to_string(),
        ]
    };
    let (p1, p2) = (pure("1500.0", "250.0"), pure("3750.0", "625.0"));
    vec![
        r(
            "pd_180_30_gravity_compensated",
            "ffsgr_pd",
            "PD k_p = 180, k_d = 30 with gravity compensation (the scenario file)",
            "the linear part K_g s of the sliding-mode law (31), c K_g = 180, K_g = 30, so PD, SMC and RASMC share one linear feedback",
            &[],
        ),
        r(
            "pd_pure_1500_250",
            "ffsgr_pd",
            "pure PD k_p = 1500, k_d = 250, no gravity compensation",
            "the literal PD with a large gain: (max |G1| + max dead-band offset) / k_p = (60 + 15) / 1500 = 0.05 rad, the convergence band; k_d = k_p / 6 (the surface's c = 6)",
            &p1.iter().map(String::as_str).collect::<Vec<_>>(),
        ),
        r(
            "pd_pure_3750_625",
            "ffsgr_pd",
            "pure PD k_p = 3750, k_d = 625, no gravity compensation",
            "the literal PD with a larger gain: (60 + 15) / 3750 = 0.02 rad, the narrower band; k_d = k_p / 6",
            &p2.iter().map(String::as_str).collect::<Vec<_>>(),
        ),
        r(
            "smc_ks_16",
            "ffsgr_smc",
            "SMC switching gain K_s = 16 (the scenario file)",
            "covers the worst dead-zone loss plus friction plus disturbance: 15 + 0.2 + 0.5 = 15.7, rounded up",
            &[],
        ),
        r(
            "smc_ks_20",
            "ffsgr_smc",
            "SMC switching gain K_s = 20",
            "a rounder margin above the same 15.7 N m bound",
            &["controller.sliding.ks=[20.0, 20.0]"],
        ),
    ]
}

/// `v` per joint as written in a label: one number when every joint has it (`180`), else the list
/// (`[1000, 180]`). (Rust's shortest round-trip form: `180`, `0.5`.)
fn per_joint(v: &[f64]) -> String {
    match v {
        [first, rest @ ..] if rest.iter().all(|x| x == first) => format!("{first}"),
        _ => format!("[{}]", v.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(", ")),
    }
}

/// `x` rounded to 1e-9 for a label (`15 + 0.2 + 0.5` prints `15.7`, not a representation error).
fn shown(x: f64) -> f64 {
    (x * 1e9).round() / 1e9
}

/// The label of a PD run from its resolved `[controller.pd]`: `PD k_p = …, k_d = … with gravity
/// compensation`, or `pure PD k_p = …, k_d = …, no gravity compensation`.
pub fn pd_label(s: &Scenario) -> String {
    match &s.controller {
        ControllerSpec::Pd(PdController { pd, .. }) if pd.gravity_compensation => {
            format!("PD k_p = {}, k_d = {} with gravity compensation", per_joint(&pd.kp), per_joint(&pd.kd))
        }
        ControllerSpec::Pd(PdController { pd, .. }) => {
            format!("pure PD k_p = {}, k_d = {}, no gravity compensation", per_joint(&pd.kp), per_joint(&pd.kd))
        }
        other => format!("controller.kind = {:?} (not PD)", other.kind()),
    }
}

/// The label of an SMC run from its resolved `[controller.sliding]`: `SMC switching gain K_s = …`.
pub fn smc_label(s: &Scenario) -> String {
    match s.controller.sliding() {
        Some(sl) => format!("SMC switching gain K_s = {}", per_joint(&sl.ks)),
        None => format!("controller.kind = {:?} (no switching gain)", s.controller.kind()),
    }
}

/// The bound a switching gain must cover on the worst joint, `(dead-zone loss, friction,
/// disturbance)` \[N·m\], from the resolved scenario: the larger dead-band breakpoint
/// `max(d⁺, −d⁻)` (the command lost inside the band), the Coulomb level, and the disturbance's
/// `|offset| + Σ |a|`. `None` when the scenario has another dead-zone or disturbance form.
fn switching_bound(s: &Scenario) -> Option<(f64, f64, f64)> {
    let mut dz = 0.0_f64;
    for a in &s.actuator {
        match a.dead_zone {
            DeadZoneSpec::Asymmetric { d_plus, d_minus, .. } => dz = dz.max(d_plus).max(-d_minus),
            DeadZoneSpec::None => {}
        }
    }
    let fr = s.friction.coulomb.iter().copied().fold(0.0, f64::max);
    let DisturbanceSpec::Sines(d) = &s.disturbance else { return None };
    let dist =
        d.iter().map(|x| x.offset.abs() + x.sines.iter().map(|w| w.amplitude.abs()).sum::<f64>()).fold(0.0, f64::max);
    Some((dz, fr, dist))
}

/// The `why` of an SMC reading under its resolved scenario: how its `K_s` compares with the
/// worst dead-zone loss plus friction plus disturbance ([`switching_bound`]); `default` is the
/// file's own reading (the others were sized as a margin above the bound).
fn smc_why(s: &Scenario, default: bool) -> String {
    let ks = s.controller.sliding().map_or(f64::NAN, |x| x.ks.iter().copied().fold(f64::INFINITY, f64::min));
    let Some((dz, fr, dist)) = switching_bound(s) else {
        return format!("K_s = {ks} (the scenario as run; its dead zone or disturbance has no closed-form bound here)");
    };
    let sum = shown(dz + fr + dist);
    let terms = format!("{} + {} + {} = {sum}", shown(dz), shown(fr), shown(dist));
    match (default, ks >= sum) {
        (true, true) if ks == sum.ceil() => {
            format!("covers the worst dead-zone loss plus friction plus disturbance: {terms}, rounded up")
        }
        (true, true) => format!("covers the worst dead-zone loss plus friction plus disturbance: {terms}"),
        (false, true) => format!("a rounder margin above the same {sum} N m bound"),
        (_, false) => format!(
            "below the worst dead-zone loss plus friction plus disturbance: {terms} (K_s = {ks} does not cover it)"
        ),
    }
}

/// The `why` of the file's own PD reading under the resolved PD and SMC scenarios: whether its
/// gains are the linear part `K_g s` of the sliding-mode law (31), `k_p = c K_g`, `k_d = K_g`.
fn pd_why(pd: &Scenario, smc: &Scenario) -> String {
    let (ControllerSpec::Pd(PdController { pd: g, .. }), Some(sl)) = (&pd.controller, smc.controller.sliding()) else {
        return "the scenario as run (no sliding-mode law to compare its gains with)".into();
    };
    let ckg: Vec<f64> = sl.c.iter().zip(&sl.kg).map(|(c, k)| c * k).collect();
    let linear = format!(
        "the linear part K_g s of the sliding-mode law (31), c K_g = {}, K_g = {}",
        per_joint(&ckg),
        per_joint(&sl.kg)
    );
    if g.kp == ckg && g.kd == sl.kg {
        format!("{linear}, so PD, SMC and RASMC share one linear feedback")
    } else {
        format!(
            "the scenario as run; its gains are not {linear}, so PD does not share SMC's and RASMC's linear feedback"
        )
    }
}

/// [`readings`]'s `table` with each label (and each SMC reading's `why`, and the PD file
/// reading's) rebuilt from the resolved scenario of its run (`runs[i]`, one per table entry);
/// `pd` and `smc` are the study's default PD and SMC runs; `with_set[i]` says the user's `--set`
/// touched that reading's file (its own reading is then "the scenario file with --set").
pub fn relabel(
    table: &[Reading],
    runs: &[&Scenario],
    pd: &Scenario,
    smc: &Scenario,
    with_set: &[bool],
) -> Vec<Reading> {
    table
        .iter()
        .zip(runs)
        .zip(with_set)
        .map(|((r, sc), set)| {
            let mut r = r.clone();
            let default = r.overrides.is_empty();
            let own = if *set { " (the scenario file with --set)" } else { " (the scenario file)" };
            let suffix = if default { own } else { "" };
            match r.run.as_str() {
                "ffsgr_pd" => {
                    r.label = format!("{}{suffix}", pd_label(sc));
                    if default {
                        r.why = pd_why(pd, smc);
                    }
                }
                "ffsgr_smc" => {
                    r.label = format!("{}{suffix}", smc_label(sc));
                    r.why = smc_why(sc, default);
                }
                _ => {}
            }
            r
        })
        .collect()
}

/// The run of one [`Reading`]: its metrics, summarised.
#[derive(Debug, Clone, Serialize)]
pub struct ReadingRun {
    /// The reading.
    #[serde(flatten)]
    pub reading: Reading,
    /// The reading is the scenario file as it is.
    pub is_default: bool,
    /// The run's metrics (the project's contract).
    pub metrics: RunMetrics,
}

/// One reading's verdict on a claim.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ReadingVerdict {
    /// [`Reading::id`].
    pub reading: String,
    /// [`Reading::label`].
    pub label: String,
    /// Our value under the reading.
    pub ours: serde_json::Value,
    /// Whether the claim holds under the reading (by the claim's criterion).
    pub holds: bool,
}

/// The verdicts of one claim under every reading of the unstated gains of the runs it uses.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ClaimReadings {
    /// [`Claim::id`].
    pub claim: String,
    /// One verdict per reading of each run the claim uses (the default reading included).
    pub readings: Vec<ReadingVerdict>,
}

impl ClaimReadings {
    /// `"holds under every reading"`, `"fails under every reading"` or `"holds under A, B; fails
    /// under C"`: for which reading the verdict holds.
    pub fn summary(&self) -> String {
        let (yes, no): (Vec<&ReadingVerdict>, Vec<&ReadingVerdict>) = self.readings.iter().partition(|r| r.holds);
        let ids = |v: &[&ReadingVerdict]| v.iter().map(|r| r.reading.as_str()).collect::<Vec<_>>().join(", ");
        match (yes.is_empty(), no.is_empty()) {
            (false, true) => "holds under every reading".into(),
            (true, _) => "fails under every reading".into(),
            _ => format!("holds under {}; fails under {}", ids(&yes), ids(&no)),
        }
    }
}

/// The two SPEC ambiguities of the 2×2 ([`WidthG1`]): the RBF width convention of RASMC's
/// estimator (`[controller.estimator] width_convention`) and the form of `G1`'s first term
/// (`[plant] g1_form`, in the plant and the nominal model of every run).
pub const WIDTH_CONVENTIONS: [&str; 2] = ["two_b_squared", "b_squared"];
/// The `G1` forms of the 2×2 (see [`WIDTH_CONVENTIONS`]).
pub const G1_FORMS: [&str; 2] = ["standard", "as_printed"];

/// One claim's verdict under one combination of the 2×2.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ComboVerdict {
    /// [`Claim::id`].
    pub claim: String,
    /// Our value under the combination.
    pub ours: serde_json::Value,
    /// Whether the claim holds under it (by the claim's criterion).
    pub holds: bool,
}

/// One cell of the 2×2: every run of the study under one width convention and one `G1` form.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Combination {
    /// `[controller.estimator] width_convention` of the RASMC run (the other runs have no
    /// estimator).
    pub width_convention: String,
    /// `[plant] g1_form` (and `controller.nominal.plant.g1_form`) of every run.
    pub g1_form: String,
    /// The `--set` assignments of RASMC's file (after the user's); the PD, SMC and ablation runs
    /// take the `g1_form` ones.
    pub overrides: Vec<String>,
    /// The combination of the scenario files as run (the study's own claims).
    pub is_default: bool,
    /// Every claim's verdict, in the claims' order.
    pub claims: Vec<ComboVerdict>,
}

/// A claim whose verdict is not the same in the four cells, and the choice(s) that decide it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FlippedClaim {
    /// [`Claim::id`].
    pub claim: String,
    /// `"width_convention"` (it alone decides), `"g1_form"` (it alone decides), `"pair"` (one
    /// pair of choices gives the other verdict, either choice alone does not) or `"both"` (the
    /// verdict depends on both choices otherwise).
    pub decided_by: String,
    /// For `"pair"`: the pair that gives the odd verdict, `{width_convention, g1_form, holds}`.
    pub pair: Option<serde_json::Value>,
    /// In words.
    pub summary: String,
}

/// The 2×2 of width convention × `G1` form (issue 25): the four combinations with each claim's
/// verdict, and the claims whose verdict flips with the choice that decides each.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct WidthG1 {
    /// What the table is.
    pub what: String,
    /// The four combinations: `(width, g1)` in the order `(two_b_squared, standard)`,
    /// `(b_squared, standard)`, `(two_b_squared, as_printed)`, `(b_squared, as_printed)`.
    pub combinations: Vec<Combination>,
    /// The claims whose verdict differs between the combinations.
    pub flipped: Vec<FlippedClaim>,
}

/// Which choice decides a claim whose verdicts `h[w][g]` (width index, `G1` index into
/// [`WIDTH_CONVENTIONS`] and [`G1_FORMS`]) are not all equal; `None` when they are.
pub fn decide(claim: &str, h: [[bool; 2]; 2]) -> Option<FlippedClaim> {
    let verdict = |b: bool| if b { "holds" } else { "fails" };
    let all = [h[0][0], h[0][1], h[1][0], h[1][1]];
    if all.iter().all(|&x| x == all[0]) {
        return None;
    }
    let (w, g) = (WIDTH_CONVENTIONS, G1_FORMS);
    let f = |decided_by: &str, pair: Option<serde_json::Value>, summary: String| {
        Some(FlippedClaim { claim: claim.into(), decided_by: decided_by.into(), pair, summary })
    };
    if h[0][0] == h[0][1] && h[1][0] == h[1][1] {
        return f(
            "width_convention",
            None,
            format!(
                "the width convention alone: {} with {}, {} with {} (either G1 form)",
                verdict(h[0][0]),
                w[0],
                verdict(h[1][0]),
                w[1]
            ),
        );
    }
    if h[0][0] == h[1][0] && h[0][1] == h[1][1] {
        return f(
            "g1_form",
            None,
            format!(
                "the G1 form alone: {} with {}, {} with {} (either width convention)",
                verdict(h[0][0]),
                g[0],
                verdict(h[0][1]),
                g[1]
            ),
        );
    }
    // Three cells agree: the fourth is the pair that decides.
    for (wi, gi) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
        let odd = h[wi][gi];
        let others = [(0, 0), (0, 1), (1, 0), (1, 1)].into_iter().filter(|&c| c != (wi, gi));
        if others.clone().all(|(a, b)| h[a][b] != odd) {
            return f(
                "pair",
                Some(json!({"width_convention": w[wi], "g1_form": g[gi], "holds": odd})),
                format!(
                    "the pair width {} with G1 {}: it {} there; either choice alone keeps \"{}\"",
                    w[wi],
                    g[gi],
                    verdict(odd),
                    verdict(!odd)
                ),
            );
        }
    }
    f(
        "both",
        None,
        format!(
            "both choices: {} with ({}, {}) and ({}, {}), {} with the two other pairs",
            verdict(h[0][0]),
            w[0],
            g[0],
            w[1],
            g[1],
            verdict(!h[0][0])
        ),
    )
}

/// The whole study.
#[derive(Debug, Clone)]
pub struct Study {
    /// The four runs, in [`RUNS`] order.
    pub runs: Vec<StudyRun>,
    /// Claims.
    pub claims: Vec<Claim>,
    /// Sensitivity variants.
    pub sensitivity: Vec<Variant>,
    /// The runs of every [`readings`] entry (the default readings are the default runs).
    pub readings: Vec<ReadingRun>,
    /// Per claim that uses a run with readings: its verdict under each.
    pub claim_readings: Vec<ClaimReadings>,
    /// The 2×2 of width convention × `G1` form.
    pub width_g1: WidthG1,
}

fn run_one(sc: Scenario, file: &str) -> Result<StudyRun, ScenarioError> {
    super::not_interrupted()?;
    let built = sc.build(file)?;
    let output = built.run();
    super::not_interrupted()?;
    let metrics = RunMetrics::compute(
        &sc.name,
        built.kind.as_str(),
        output.termination.kind(),
        &output.trace,
        JOINTS,
        &built.metrics,
    );
    Ok(StudyRun { scenario: sc, output, metrics })
}

/// The variants of the sensitivity section: `(label, overrides)`; the empty list is the default.
pub fn variants() -> Vec<(String, Vec<String>)> {
    let mut v: Vec<(String, Vec<String>)> = Vec::new();
    for k1 in ["0.00001", "0.0001", "0.001", "0.01"] {
        for k2 in ["0.000001", "0.00001", "0.0001"] {
            let o = vec![format!("controller.estimator.k1={k1}"), format!("controller.estimator.k2={k2}")];
            v.push((format!("K1 = {k1}, K2 = {k2}"), o));
        }
    }
    let set = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    v.push((
        "no leakage (K1 = K2 = 0, outside the theorem)".into(),
        set(&["controller.estimator.k1=0.0", "controller.estimator.k2=0.0"]),
    ));
    v.push(("estimator initial weights sign flipped (W_D0 = -20)".into(), set(&["controller.estimator.w_d0=-20.0"])));
    v.push(("initial weights zero".into(), set(&["controller.estimator.w_d0=0.0", "controller.estimator.w_c0=0.0"])));
    v.push((
        "switching-term sign as printed (u = f0 + Kg s - Ks sgn s)".into(),
        set(&["controller.sliding.switching_sign=\"as_printed\""]),
    ));
    v.push((
        "dead zone as printed (n(u) = u + d-, discontinuous)".into(),
        set(&[
            "actuator[0].dead_zone.negative_branch=\"as_printed\"",
            "actuator[1].dead_zone.negative_branch=\"as_printed\"",
        ]),
    ));
    v.push((
        "G1 as printed (cos q2), plant and nominal model".into(),
        set(&["plant.g1_form=\"as_printed\"", "controller.nominal.plant.g1_form=\"as_printed\""]),
    ));
    v.push((
        "RBF width convention exp(-(x-c)^2/b^2)".into(),
        set(&["controller.estimator.width_convention=\"b_squared\""]),
    ));
    v.push((
        "||s|| as printed in (25): Euclidean norm of the whole s".into(),
        set(&["controller.estimator.s_norm=\"vector\""]),
    ));
    v.push(("||W_C|| per joint (dzlab before 2026-12-15)".into(), set(&["controller.estimator.wc_norm=\"joint\""])));
    // The rows whose verdict moves most between the two readings of ||W_C||, under the per-joint
    // one (the rows above use the printed matrix norm).
    let joint = "controller.estimator.wc_norm=\"joint\"".to_string();
    let moved: Vec<(String, Vec<String>)> = v
        .iter()
        .filter(|(label, _)| {
            label.starts_with("switching-term sign")
                || label.starts_with("G1 as printed")
                || label.starts_with("RBF width convention")
                || label == "K1 = 0.00001, K2 = 0.000001"
        })
        .map(|(label, o)| (format!("{label}, ||W_C|| per joint"), o.iter().cloned().chain([joint.clone()]).collect()))
        .collect();
    v.extend(moved);
    v.push(("control period 1 ms (default)".into(), set(&["timing.control_period=0.001", "timing.plant_step=0.001"])));
    v.push(("control period 5 ms".into(), set(&["timing.control_period=0.005", "timing.plant_step=0.001"])));
    v.push(("control period 10 ms".into(), set(&["timing.control_period=0.01", "timing.plant_step=0.001"])));
    v
}

/// Runs the study from the scenario files in `dir`.
pub fn run(dir: &Path) -> Result<Study, ScenarioError> {
    run_with(&StudyInputs::from_dir(dir))
}

/// Runs the study from `inputs` (a folder or the built-in files, and the user's `--set`: see
/// [`StudyInputs`]; the sensitivity rows apply their own overrides after the user's).
pub fn run_with(inputs: &StudyInputs) -> Result<Study, ScenarioError> {
    let files: Vec<ScenarioText> =
        RUNS.iter().map(|name| inputs.read(&format!("{name}.toml"))).collect::<Result<_, _>>()?;
    inputs.check_set("ffsgr", &files.iter().collect::<Vec<_>>())?;
    let loaded: Vec<(Scenario, &str)> = files
        .iter()
        .map(|f| Scenario::from_toml_str(&f.text, &f.file, &inputs.overrides(f, &[])).map(|s| (s, f.file.as_str())))
        .collect::<Result<_, _>>()?;
    let runs: Vec<StudyRun> = loaded.into_par_iter().map(|(s, f)| run_one(s, f)).collect::<Result<_, _>>()?;
    let rasmc = &files[3];
    let base = runs[3].scenario.clone();
    let sensitivity: Vec<Variant> = variants()
        .into_par_iter()
        .map(|(label, overrides)| {
            let sc = Scenario::from_toml_str(&rasmc.text, &rasmc.file, &inputs.overrides(rasmc, &overrides))?;
            let is_default = sc == base;
            let r = run_one(sc, &rasmc.file)?;
            let j = &r.metrics.joints;
            let dz = r.metrics.study.get("dead_zone_estimation").and_then(|v| v[0]["steady_state_rms_error"].as_f64());
            Ok(Variant {
                label,
                overrides,
                termination: r.metrics.termination.clone(),
                joint1_convergence_time_s: j[0].convergence_time_s,
                joint1_steady_state_max_abs_error: j[0].steady_state_max_abs_error,
                joint2_convergence_time_s: j[1].convergence_time_s,
                joint2_steady_state_max_abs_error: j[1].steady_state_max_abs_error,
                joint1_chattering: j[0].chattering,
                joint1_dead_zone_rms_error: dz,
                is_default,
            })
        })
        .collect::<Result<_, ScenarioError>>()?;
    // The readings: one run each (the default readings are the default runs, not re-run).
    let table = readings();
    let reading_runs: Vec<StudyRun> = table
        .par_iter()
        .map(|r| {
            let i = RUNS.iter().position(|n| *n == r.run).expect("a reading names a run of the study");
            if r.overrides.is_empty() {
                return Ok(runs[i].clone());
            }
            let f = &files[i];
            let sc = Scenario::from_toml_str(&f.text, &f.file, &inputs.overrides(f, &r.overrides))?;
            run_one(sc, &f.file)
        })
        .collect::<Result<_, ScenarioError>>()?;
    // Every label from the scenario as run (issue 25: a `--set` of the PD gains was not in them).
    let with_set: Vec<bool> = table
        .iter()
        .map(|r| {
            let i = RUNS.iter().position(|n| *n == r.run).expect("a reading names a run of the study");
            !inputs.overrides(&files[i], &[]).is_empty()
        })
        .collect();
    let scenarios: Vec<&Scenario> = reading_runs.iter().map(|r| &r.scenario).collect();
    let table = relabel(&table, &scenarios, &runs[0].scenario, &runs[1].scenario, &with_set);
    let base: Vec<(Claim, Vec<usize>)> = claims_using(&runs.iter().collect::<Vec<_>>());
    let mut claim_readings: Vec<ClaimReadings> = Vec::new();
    for (reading, rr) in table.iter().zip(&reading_runs) {
        let i = RUNS.iter().position(|n| *n == reading.run).expect("a reading names a run of the study");
        let mut with: Vec<&StudyRun> = runs.iter().collect();
        with[i] = rr;
        for ((default, uses), (c, _)) in base.iter().zip(claims_using(&with)) {
            if !uses.contains(&i) {
                continue;
            }
            let v = ReadingVerdict {
                reading: reading.id.clone(),
                label: reading.label.clone(),
                ours: c.ours,
                holds: c.holds,
            };
            match claim_readings.iter_mut().find(|x| x.claim == default.id) {
                Some(x) => x.readings.push(v),
                None => claim_readings.push(ClaimReadings { claim: default.id.clone(), readings: vec![v] }),
            }
        }
    }
    let readings = table
        .into_iter()
        .zip(reading_runs)
        .map(|(reading, r)| ReadingRun { is_default: reading.overrides.is_empty(), reading, metrics: r.metrics })
        .collect();
    let claims: Vec<Claim> = base.into_iter().map(|(c, _)| c).collect();
    let width_g1 = width_g1(inputs, &files, &runs, &claims)?;
    Ok(Study { runs, claims, sensitivity, readings, claim_readings, width_g1 })
}

/// The overrides of the run `sc` for the cell `(width, g1)` of the 2×2: the `G1` form in the
/// plant and (when it is a 2-link model of its own) the nominal model of every run, the width
/// convention in a RASMC run's estimator.
fn cell_overrides(sc: &Scenario, width: &str, g1: &str) -> Vec<String> {
    let mut o = vec![format!("plant.g1_form=\"{g1}\"")];
    if matches!(sc.controller.nominal().plant, crate::scenario::PlantSpec::TwoLink { .. }) {
        o.push(format!("controller.nominal.plant.g1_form=\"{g1}\""));
    }
    if matches!(sc.controller, ControllerSpec::Rasmc(_)) {
        o.push(format!("controller.estimator.width_convention=\"{width}\""));
    }
    o
}

/// The 2×2 of width convention × `G1` form: each cell's runs (a run whose resolved scenario is a
/// default run's is that run, not re-run; the PD, SMC and ablation runs of one `G1` form are
/// shared by both widths), each claim's verdict per cell, and the claims that flip.
fn width_g1(
    inputs: &StudyInputs,
    files: &[ScenarioText],
    runs: &[StudyRun],
    claims: &[Claim],
) -> Result<WidthG1, ScenarioError> {
    let cells: Vec<(&str, &str)> =
        G1_FORMS.iter().flat_map(|g| WIDTH_CONVENTIONS.iter().map(move |w| (*w, *g))).collect();
    // Every distinct scenario of the cells, run once.
    let mut todo: Vec<(usize, Scenario)> = Vec::new();
    let mut cell_runs: Vec<[Option<usize>; 4]> = Vec::new(); // index into `todo`, None = the default run
    for &(w, g) in &cells {
        let mut idx = [None; 4];
        for (i, f) in files.iter().enumerate() {
            let o = cell_overrides(&runs[i].scenario, w, g);
            let sc = Scenario::from_toml_str(&f.text, &f.file, &inputs.overrides(f, &o))?;
            if sc == runs[i].scenario {
                continue;
            }
            idx[i] = Some(match todo.iter().position(|(j, s)| *j == i && *s == sc) {
                Some(k) => k,
                None => {
                    todo.push((i, sc));
                    todo.len() - 1
                }
            });
        }
        cell_runs.push(idx);
    }
    let extra: Vec<StudyRun> =
        todo.into_par_iter().map(|(i, sc)| run_one(sc, &files[i].file)).collect::<Result<_, ScenarioError>>()?;
    let mut combinations = Vec::new();
    for (&(w, g), idx) in cells.iter().zip(&cell_runs) {
        let with: Vec<&StudyRun> = (0..4).map(|i| idx[i].map_or(&runs[i], |k| &extra[k])).collect();
        let verdicts: Vec<ComboVerdict> = claims_using(&with)
            .into_iter()
            .map(|(c, _)| ComboVerdict { claim: c.id, ours: c.ours, holds: c.holds })
            .collect();
        combinations.push(Combination {
            width_convention: w.into(),
            g1_form: g.into(),
            overrides: cell_overrides(&runs[3].scenario, w, g),
            is_default: idx.iter().all(Option::is_none),
            claims: verdicts,
        });
    }
    let holds = |cell: usize, k: usize| combinations[cell].claims[k].holds;
    // cells: 0 = (w0, g0), 1 = (w1, g0), 2 = (w0, g1), 3 = (w1, g1).
    let flipped = claims
        .iter()
        .enumerate()
        .filter_map(|(k, c)| decide(&c.id, [[holds(0, k), holds(2, k)], [holds(1, k), holds(3, k)]]))
        .collect();
    Ok(WidthG1 {
        what: "every run re-run under each pair of the two SPEC ambiguities that interact — the RBF width convention of RASMC's estimator (two_b_squared: exp(-(x-c)^2/(2b^2)), b_squared: exp(-(x-c)^2/b^2)) and G1's first term (standard: cos q1, as_printed: cos q2, in the plant and the nominal model of every run) — with each claim's verdict per pair; `flipped` names, for each claim whose verdict is not the same in the four, the choice or the pair of choices that decides it".into(),
        combinations,
        flipped,
    })
}

fn max_ss(m: &RunMetrics) -> f64 {
    m.joints.iter().map(|j| j.steady_state_max_abs_error).fold(0.0, f64::max)
}

/// RMS of the actuator output in the steady-state window (to normalise the D̂ − D error).
fn rms_tau(r: &StudyRun, j: usize) -> f64 {
    let t = r.output.trace.column("t");
    let tau = r.output.trace.column(&format!("tau_{j}"));
    let from = r.scenario.metrics.steady_state_start * t.last().copied().unwrap_or(0.0);
    let v: Vec<f64> = t.iter().zip(&tau).filter(|(tk, _)| **tk >= from).map(|(_, x)| *x).collect();
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// The paper's claims, each with its criterion.
pub fn claims(runs: &[StudyRun]) -> Vec<Claim> {
    claims_using(&runs.iter().collect::<Vec<_>>()).into_iter().map(|(c, _)| c).collect()
}

/// The claims, each with the indices (in [`RUNS`]) of the runs it uses.
fn claims_using(runs: &[&StudyRun]) -> Vec<(Claim, Vec<usize>)> {
    let (pd, smc, abl, ras) = (&runs[0].metrics, &runs[1].metrics, &runs[2].metrics, &runs[3].metrics);
    let conv = |m: &RunMetrics, j: usize| m.joints[j].convergence_time_s;
    let mut c = Vec::new();
    let tol = 0.25;
    for (id, name, m, paper, joint, run) in [
        ("convergence_joint1_pd", "PD", pd, 3.0, 0, 0),
        ("convergence_joint1_smc", "SMC", smc, 1.1, 0, 1),
        ("convergence_joint1_rasmc", "RASMC", ras, 0.8, 0, 3),
        ("convergence_joint2_pd", "PD", pd, 0.9, 1, 0),
        ("convergence_joint2_smc", "SMC", smc, 2.8, 1, 1),
        ("convergence_joint2_rasmc", "RASMC", ras, 6.4, 1, 3),
    ] {
        c.push((
            Claim {
                id: id.into(),
                claim: format!("joint-{} convergence time of {name} is {paper} s (Section 4.1)", joint + 1),
                paper: json!(paper),
                ours: json!(conv(m, joint)),
                criterion: format!(
                    "within ±{:.0} % of the paper's value (band {} rad)",
                    tol * 100.0,
                    runs[0].scenario.metrics.band
                ),
                holds: close(conv(m, joint), paper, tol),
            },
            vec![run],
        ));
    }
    let order = matches!((conv(ras, 0), conv(smc, 0), conv(pd, 0)), (Some(r), Some(s), Some(p)) if r < s && s < p);
    c.push((
        Claim {
            id: "convergence_joint1_order".into(),
            claim: "RASMC converges faster than SMC, SMC faster than PD on joint 1 (0.8 < 1.1 < 3 s)".into(),
            paper: json!("RASMC < SMC < PD"),
            ours: json!({"rasmc": conv(ras, 0), "smc": conv(smc, 0), "pd": conv(pd, 0)}),
            criterion: format!(
                    "strict order of the joint-1 convergence times (band {} rad), each finite (in the band from some time of the {} s run on)",
                    runs[0].scenario.metrics.band, runs[0].scenario.duration
                ),
            holds: order,
        },
        vec![0, 1, 3],
    ));
    let (a, r) = (max_ss(abl), max_ss(ras));
    c.push((
        Claim {
            id: "steady_state_error_rasmc".into(),
            claim: "maximum steady-state error with compensation is 0.015 rad (abstract, Section 4.1)".into(),
            paper: json!(0.015),
            ours: json!(r),
            criterion: "RASMC's max steady-state |e| over both joints <= 0.015 rad × 1.25".into(),
            holds: r <= 0.015 * 1.25,
        },
        vec![3],
    ));
    c.push((
        Claim {
            id: "steady_state_error_reduction".into(),
            claim: "compensation reduces the maximum steady-state error from 0.06 to 0.015 rad (4×)".into(),
            paper: json!({"without": 0.06, "with": 0.015, "ratio": 4.0}),
            ours: json!({"without (ablation: SMC, Ks = 1, no networks)": a, "with (RASMC)": r, "ratio": a / r}),
            criterion: "ablation / RASMC max steady-state |e| >= 3".into(),
            holds: a / r >= 3.0,
        },
        vec![2, 3],
    ));
    let (ks_smc, ks_ras) = (ks(&runs[1].scenario), ks(&runs[3].scenario));
    let (ss_smc, ss_ras) = (max_ss(smc), max_ss(ras));
    c.push((Claim {
        id: "smaller_switching_gain".into(),
        claim: "with compensation the robust (switching) gain is greatly reduced without losing tracking (Fig. 10)"
            .into(),
        paper: json!("Ks reduced; tracking kept"),
        ours: json!({"ks_smc": ks_smc, "ks_rasmc": ks_ras, "max_ss_error_smc": ss_smc, "max_ss_error_rasmc": ss_ras}),
        criterion: "RASMC's Ks < SMC's Ks and RASMC's max steady-state |e| <= 1.25 × SMC's".into(),
        holds: ks_ras < ks_smc && ss_ras <= 1.25 * ss_smc,
    }, vec![1, 3]));
    let ch = |m: &RunMetrics| m.joints.iter().map(|j| j.chattering).sum::<f64>();
    // The paper's Fig. 10 shows torque: the actuator output's total variation is reported beside
    // the command's (the dead zone hides command chatter inside the band).
    let ch_tau = |m: &RunMetrics| m.joints.iter().map(|j| j.chattering_tau).sum::<f64>();
    c.push((Claim {
        id: "less_chattering".into(),
        claim: "chattering is significantly weakened with compensation (Fig. 10)".into(),
        paper: json!("RASMC chattering << SMC chattering"),
        ours: json!({"smc": ch(smc), "rasmc": ch(ras), "ratio_smc_over_rasmc": ch(smc) / ch(ras),
                     "smc_tau": ch_tau(smc), "rasmc_tau": ch_tau(ras), "ratio_smc_over_rasmc_tau": ch_tau(smc) / ch_tau(ras)}),
        criterion: "SMC's command total variation per second (both joints) >= 2 × RASMC's, and the same of the actuator torque".into(),
        holds: ch(smc) >= 2.0 * ch(ras) && ch_tau(smc) >= 2.0 * ch_tau(ras),
    }, vec![1, 3]));
    let dz: Vec<Option<f64>> = (0..JOINTS)
        .map(|j| ras.study.get("dead_zone_estimation").and_then(|v| v[j]["steady_state_rms_error"].as_f64()))
        .collect();
    let rel: Vec<Option<f64>> = (0..JOINTS).map(|j| dz[j].map(|e| e / rms_tau(runs[3], j + 1).max(1e-12))).collect();
    c.push((
        Claim {
            id: "dead_zone_identified".into(),
            claim: "the RBF estimator identifies the dead zone accurately (Fig. 8)".into(),
            paper: json!("D^(u_C) ≈ D(u_C)"),
            ours: json!({"steady_state_rms_error": dz, "relative_to_rms_D": rel}),
            criterion: "steady-state RMS(D^ − D) <= 10 % of RMS(D) on both joints".into(),
            holds: rel.iter().all(|r| r.is_some_and(|r| r <= 0.10)),
        },
        vec![3],
    ));
    c
}

fn ks(s: &Scenario) -> f64 {
    s.controller.sliding().map_or(f64::NAN, |x| x.ks[0])
}

#[cfg(test)]
mod tests {
    use super::decide;

    #[test]
    fn decide_names_the_choice_or_the_pair() {
        // h[width][g1]
        assert_eq!(decide("c", [[true, true], [true, true]]), None);
        let d = decide("c", [[true, true], [false, false]]).unwrap();
        assert_eq!(d.decided_by, "width_convention");
        assert!(d.summary.contains("holds with two_b_squared, fails with b_squared"), "{}", d.summary);
        let d = decide("c", [[true, false], [true, false]]).unwrap();
        assert_eq!(d.decided_by, "g1_form");
        assert!(d.summary.contains("holds with standard, fails with as_printed"), "{}", d.summary);
        // Only b² with the printed G1 fails: the pair decides.
        let d = decide("c", [[true, true], [true, false]]).unwrap();
        assert_eq!(d.decided_by, "pair");
        let p = d.pair.unwrap();
        assert_eq!((p["width_convention"].as_str(), p["g1_form"].as_str()), (Some("b_squared"), Some("as_printed")));
        assert_eq!(p["holds"], false);
        assert!(d.summary.contains("either choice alone keeps \"holds\""), "{}", d.summary);
        let d = decide("c", [[true, false], [false, true]]).unwrap();
        assert_eq!(d.decided_by, "both");
        assert!(d.pair.is_none());
    }
}
