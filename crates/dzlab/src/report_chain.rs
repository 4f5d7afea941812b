//! `dzlab reproduce ffsgr-6dof --out DIR`: the 6-joint grinding pass of seed 000, Section 4.2, on
//! the MH-24-class chain of `models/` (see `dzlab_sim::studies::ffsgr_6dof`). Writes each run's
//! `trace.csv`, `metrics.json` and plots, overlay plots, and `report.json` with the per-joint
//! steady-state error table, the claims and a sensitivity of RASMC to its initial weights.

use crate::plots;
use anyhow::{Result, anyhow};
use dzlab_sim::Trace;
use dzlab_sim::metrics::RunMetrics;
use dzlab_sim::scenario::PerJoint;
use dzlab_sim::studies::StudyInputs;
use dzlab_sim::studies::ffsgr_6dof::{self, J, PAPER_DEAD_ZONE_LIMITS};
use serde_json::json;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

/// Runs the study from `scenarios/ffsgr6_{pd,smc,rasmc}.toml` (built in, or from `--scenarios DIR`;
/// their model files are found relative to each scenario file) with the user's `--set` (the W0
/// sensitivity rows set W0 after them).
pub fn reproduce_ffsgr_6dof(out: &Path, inputs: &StudyInputs) -> Result<ExitCode> {
    let start = Instant::now();
    let study = ffsgr_6dof::run(inputs).map_err(|e| anyhow!("{e}"))?;
    let since = crate::html::start(out)?;
    for r in &study.runs {
        let dir = out.join(&r.name);
        std::fs::create_dir_all(&dir)?;
        crate::stream::write_trace_atomic(&dir.join("trace.csv"), &r.output.trace)?;
        crate::stream::write_atomic(dir.join("metrics.json"), serde_json::to_string_pretty(&r.metrics)? + "\n")?;
        plots::run_plots(&dir, &r.output.trace, J)?;
    }
    let traces: Vec<(&str, &Trace)> = study.runs.iter().map(|r| (r.name.as_str(), &r.output.trace)).collect();
    let cmp = out.join("compare");
    std::fs::create_dir_all(&cmp)?;
    plots::overlay_plots(&cmp, &traces, J)?;

    crate::outln!("Study A, experiment: 6-joint grinding pass (seed 000, Section 4.2) — PD vs SMC vs RASMC");
    crate::outln!(
        "arm {}, joint-1 dead band [{}, {}] N·m (paper limits {:?} × {} N·m), IK error ≤ {:.1e} m\n",
        match &study.runs[2].scenario.plant {
            dzlab_sim::scenario::PlantSpec::Urdf { file, .. } | dzlab_sim::scenario::PlantSpec::Dh { file, .. } =>
                file.as_str(),
            _ => "?",
        },
        study.dead_band_nm[0],
        study.dead_band_nm[1],
        PAPER_DEAD_ZONE_LIMITS,
        study.torque_unit,
        study.max_ik_error_m
    );
    let metrics: Vec<&RunMetrics> = study.runs.iter().map(|r| &r.metrics).collect();
    crate::print_table(&metrics);
    crate::outln!("\nSteady-state max |e| per joint [rad]:");
    crate::outln!("  {:<14} {}", "run", (1..=J).map(|j| format!("{:>10}", format!("joint {j}"))).collect::<String>());
    for r in &study.runs {
        let row: String = r.metrics.joints.iter().map(|j| format!("{:>10.5}", j.steady_state_max_abs_error)).collect();
        crate::outln!("  {:<14} {row}", r.name);
    }
    crate::report::print_claims(&study.claims);

    // Sensitivity of RASMC to the initial weights of joint 1's networks.
    let mut sens = Vec::new();
    crate::outln!("\nSensitivity of RASMC to W0 (initial weights of joint 1's networks):");
    let ras_file = ffsgr_6dof::RUNS[2];
    let default_w0 = match study.runs[2].scenario.controller.estimator() {
        Some(e) => match &e.w_d0 {
            PerJoint::All(x) => *x,
            PerJoint::Each(v) => v.first().copied().unwrap_or(f64::NAN),
        },
        None => f64::NAN,
    };
    for w0 in [2.0, 5.0, 10.0, 50.0] {
        let w = format!("[{w0:?}, 0.0, 0.0, 0.0, 0.0, 0.0]");
        let set = [format!("controller.estimator.w_d0={w}"), format!("controller.estimator.w_c0={w}")];
        let r = ffsgr_6dof::run_one(inputs, ras_file, &set).map_err(|e| anyhow!("{e}"))?;
        let ras = &r.metrics;
        let ss: Vec<f64> = ras.joints.iter().map(|j| j.steady_state_max_abs_error).collect();
        crate::outln!(
            "  W0 = {w0:>5}{}: joint-1 ss {:.5} rad, joint-4 ss {:.6} rad ({})",
            if w0 == default_w0 { " *" } else { "  " },
            ss[0],
            ss[3],
            ras.termination
        );
        sens.push(json!({"w0": w0, "is_default": w0 == default_w0, "termination": ras.termination, "rasmc_steady_state_max_abs_error": ss}));
    }
    let mut report = ffsgr_6dof::report_json(&study);
    report["sensitivity"] = json!({"base": "ffsgr6_rasmc", "what": "RASMC re-run with another initial weight W0 of joint 1's networks", "variants": sens});
    report["wall_time_s"] = json!(start.elapsed().as_secs_f64());
    crate::stream::write_atomic(out.join("report.json"), serde_json::to_string_pretty(&report)? + "\n")?;
    let runs: Vec<_> = study.runs.iter().map(|r| (r.name.as_str(), &r.scenario, &r.output.trace)).collect();
    let file = |i: usize| inputs.read(ffsgr_6dof::RUNS[i]).map(|f| f.file).unwrap_or_default();
    crate::html::write_study(out, &report, &crate::html::poses::study_arms(&runs, file), since)?;
    crate::outln!("\nwrote {} in {:.2} s", out.display(), start.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}
