//! # Study A: the grinding robot (seed 000, Section 4.1)
//!
//! Runs PD, SMC (switching gain sized for the worst-case dead-zone loss), the ablation "RASMC
//! without its networks" (SMC with RASMC's small switching gain) and RASMC; checks the paper's
//! claims; and re-runs RASMC with one open or misprinted choice changed at a time (sensitivity).

use super::{Claim, ScenarioText, StudyInputs, close};
use crate::metrics::RunMetrics;
use crate::scenario::{JOINTS, Scenario, ScenarioError};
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

/// The whole study.
#[derive(Debug, Clone)]
pub struct Study {
    /// The four runs, in [`RUNS`] order.
    pub runs: Vec<StudyRun>,
    /// Claims.
    pub claims: Vec<Claim>,
    /// Sensitivity variants.
    pub sensitivity: Vec<Variant>,
}

fn run_one(sc: Scenario, file: &str) -> Result<StudyRun, ScenarioError> {
    let built = sc.build(file)?;
    let output = built.run();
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
    let claims = claims(&runs);
    Ok(Study { runs, claims, sensitivity })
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
    let (pd, smc, abl, ras) = (&runs[0].metrics, &runs[1].metrics, &runs[2].metrics, &runs[3].metrics);
    let conv = |m: &RunMetrics, j: usize| m.joints[j].convergence_time_s;
    let mut c = Vec::new();
    let tol = 0.25;
    for (id, name, m, paper, joint) in [
        ("convergence_joint1_pd", "PD", pd, 3.0, 0),
        ("convergence_joint1_smc", "SMC", smc, 1.1, 0),
        ("convergence_joint1_rasmc", "RASMC", ras, 0.8, 0),
        ("convergence_joint2_pd", "PD", pd, 0.9, 1),
        ("convergence_joint2_smc", "SMC", smc, 2.8, 1),
        ("convergence_joint2_rasmc", "RASMC", ras, 6.4, 1),
    ] {
        c.push(Claim {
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
        });
    }
    let order = matches!((conv(ras, 0), conv(smc, 0), conv(pd, 0)), (Some(r), Some(s), Some(p)) if r < s && s < p);
    c.push(Claim {
        id: "convergence_joint1_order".into(),
        claim: "RASMC converges faster than SMC, SMC faster than PD on joint 1 (0.8 < 1.1 < 3 s)".into(),
        paper: json!("RASMC < SMC < PD"),
        ours: json!({"rasmc": conv(ras, 0), "smc": conv(smc, 0), "pd": conv(pd, 0)}),
        criterion: "strict order of the joint-1 convergence times, all finite".into(),
        holds: order,
    });
    let (a, r) = (max_ss(abl), max_ss(ras));
    c.push(Claim {
        id: "steady_state_error_rasmc".into(),
        claim: "maximum steady-state error with compensation is 0.015 rad (abstract, Section 4.1)".into(),
        paper: json!(0.015),
        ours: json!(r),
        criterion: "RASMC's max steady-state |e| over both joints <= 0.015 rad × 1.25".into(),
        holds: r <= 0.015 * 1.25,
    });
    c.push(Claim {
        id: "steady_state_error_reduction".into(),
        claim: "compensation reduces the maximum steady-state error from 0.06 to 0.015 rad (4×)".into(),
        paper: json!({"without": 0.06, "with": 0.015, "ratio": 4.0}),
        ours: json!({"without (ablation: SMC, Ks = 1, no networks)": a, "with (RASMC)": r, "ratio": a / r}),
        criterion: "ablation / RASMC max steady-state |e| >= 3".into(),
        holds: a / r >= 3.0,
    });
    let (ks_smc, ks_ras) = (ks(&runs[1].scenario), ks(&runs[3].scenario));
    let (ss_smc, ss_ras) = (max_ss(smc), max_ss(ras));
    c.push(Claim {
        id: "smaller_switching_gain".into(),
        claim: "with compensation the robust (switching) gain is greatly reduced without losing tracking (Fig. 10)"
            .into(),
        paper: json!("Ks reduced; tracking kept"),
        ours: json!({"ks_smc": ks_smc, "ks_rasmc": ks_ras, "max_ss_error_smc": ss_smc, "max_ss_error_rasmc": ss_ras}),
        criterion: "RASMC's Ks < SMC's Ks and RASMC's max steady-state |e| <= 1.25 × SMC's".into(),
        holds: ks_ras < ks_smc && ss_ras <= 1.25 * ss_smc,
    });
    let ch = |m: &RunMetrics| m.joints.iter().map(|j| j.chattering).sum::<f64>();
    // The paper's Fig. 10 shows torque: the actuator output's total variation is reported beside
    // the command's (the dead zone hides command chatter inside the band).
    let ch_tau = |m: &RunMetrics| m.joints.iter().map(|j| j.chattering_tau).sum::<f64>();
    c.push(Claim {
        id: "less_chattering".into(),
        claim: "chattering is significantly weakened with compensation (Fig. 10)".into(),
        paper: json!("RASMC chattering << SMC chattering"),
        ours: json!({"smc": ch(smc), "rasmc": ch(ras), "ratio_smc_over_rasmc": ch(smc) / ch(ras),
                     "smc_tau": ch_tau(smc), "rasmc_tau": ch_tau(ras), "ratio_smc_over_rasmc_tau": ch_tau(smc) / ch_tau(ras)}),
        criterion: "SMC's command total variation per second (both joints) >= 2 × RASMC's, and the same of the actuator torque".into(),
        holds: ch(smc) >= 2.0 * ch(ras) && ch_tau(smc) >= 2.0 * ch_tau(ras),
    });
    let dz: Vec<Option<f64>> = (0..JOINTS)
        .map(|j| ras.study.get("dead_zone_estimation").and_then(|v| v[j]["steady_state_rms_error"].as_f64()))
        .collect();
    let rel: Vec<Option<f64>> = (0..JOINTS).map(|j| dz[j].map(|e| e / rms_tau(&runs[3], j + 1).max(1e-12))).collect();
    c.push(Claim {
        id: "dead_zone_identified".into(),
        claim: "the RBF estimator identifies the dead zone accurately (Fig. 8)".into(),
        paper: json!("D^(u_C) ≈ D(u_C)"),
        ours: json!({"steady_state_rms_error": dz, "relative_to_rms_D": rel}),
        criterion: "steady-state RMS(D^ − D) <= 10 % of RMS(D) on both joints".into(),
        holds: rel.iter().all(|r| r.is_some_and(|r| r <= 0.10)),
    });
    c
}

fn ks(s: &Scenario) -> f64 {
    s.controller.sliding.as_ref().map_or(f64::NAN, |x| x.ks[0])
}
