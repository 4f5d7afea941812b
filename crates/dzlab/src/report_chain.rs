//! `dzlab reproduce ffsgr-6dof --out DIR`: the 6-joint grinding pass of seed 000, Section 4.2, on
//! the MH-24-class chain of `models/` (see `dzlab_sim::studies::ffsgr_6dof`). Writes each run's
//! `trace.csv`, `metrics.json` and plots, overlay plots, and `report.json` with the per-joint
//! steady-state error table, the claims and a sensitivity of RASMC to its initial weights.

use crate::plots;
use anyhow::{Result, anyhow};
use dzlab_sim::Trace;
use dzlab_sim::metrics::RunMetrics;
use dzlab_sim::studies::StudyInputs;
use dzlab_sim::studies::ffsgr_6dof::{self, Config, J};
use serde_json::json;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

/// Runs the study from `ffsgr6_study.toml` with the user's `--set` (keys of that file; the W0
/// sensitivity rows set W0 after them). With the built-in files the arm's URDF is the built-in
/// copy; with `--scenarios DIR` it is read relative to the parent of DIR.
pub fn reproduce_ffsgr_6dof(out: &Path, inputs: &StudyInputs) -> Result<ExitCode> {
    let start = Instant::now();
    let root =
        inputs.dir.as_deref().map(|d| d.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")));
    let file = inputs.read("ffsgr6_study.toml").map_err(|e| anyhow!("{e}"))?;
    inputs.check_set("ffsgr-6dof", &[&file]).map_err(|e| anyhow!("{e}"))?;
    let cfg =
        Config::from_toml_str(&file.text, &file.file, &inputs.overrides(&file, &[])).map_err(|e| anyhow!("{e}"))?;
    let study = ffsgr_6dof::run(root, &cfg).map_err(|e| anyhow!("{e}"))?;
    std::fs::create_dir_all(out)?;
    for r in &study.runs {
        let dir = out.join(&r.name);
        std::fs::create_dir_all(&dir)?;
        r.output.trace.write_csv(std::fs::File::create(dir.join("trace.csv"))?)?;
        std::fs::write(dir.join("metrics.json"), serde_json::to_string_pretty(&r.metrics)? + "\n")?;
        plots::run_plots(&dir, &r.output.trace, J)?;
    }
    let traces: Vec<(&str, &Trace)> = study.runs.iter().map(|r| (r.name.as_str(), &r.output.trace)).collect();
    let cmp = out.join("compare");
    std::fs::create_dir_all(&cmp)?;
    plots::overlay_plots(&cmp, &traces, J)?;

    println!("Study A, experiment: 6-joint grinding pass (seed 000, Section 4.2) — PD vs SMC vs RASMC");
    println!(
        "arm {}, joint-1 dead band [{}, {}] N·m (paper limits {:?} × {} N·m), IK error ≤ {:.1e} m\n",
        cfg.urdf,
        study.dead_band_nm[0],
        study.dead_band_nm[1],
        cfg.dead_zone_limits,
        cfg.torque_unit,
        study.max_ik_error_m
    );
    let metrics: Vec<&RunMetrics> = study.runs.iter().map(|r| &r.metrics).collect();
    crate::print_table(&metrics);
    println!("\nSteady-state max |e| per joint [rad]:");
    println!("  {:<14} {}", "run", (1..=J).map(|j| format!("{:>10}", format!("joint {j}"))).collect::<String>());
    for r in &study.runs {
        let row: String = r.metrics.joints.iter().map(|j| format!("{:>10.5}", j.steady_state_max_abs_error)).collect();
        println!("  {:<14} {row}", r.name);
    }
    crate::report::print_claims(&study.claims);

    // Sensitivity of RASMC to the initial weights of joint 1's networks.
    let mut sens = Vec::new();
    println!("\nSensitivity of RASMC to W0 (initial weights of joint 1's networks):");
    for w0 in [2.0, 5.0, 10.0, 50.0] {
        let mut c = cfg.clone();
        c.nn[4] = w0;
        let s = ffsgr_6dof::run(root, &c).map_err(|e| anyhow!("{e}"))?;
        let ras = &s.runs[2].metrics;
        let ss: Vec<f64> = ras.joints.iter().map(|j| j.steady_state_max_abs_error).collect();
        println!(
            "  W0 = {w0:>5}{}: joint-1 ss {:.5} rad, joint-4 ss {:.6} rad ({})",
            if w0 == cfg.nn[4] { " *" } else { "  " },
            ss[0],
            ss[3],
            ras.termination
        );
        sens.push(json!({"w0": w0, "is_default": w0 == cfg.nn[4], "termination": ras.termination, "rasmc_steady_state_max_abs_error": ss}));
    }
    let mut report = ffsgr_6dof::report_json(&study);
    report["sensitivity"] = json!({"base": "ffsgr6_rasmc", "what": "RASMC re-run with another initial weight W0 of joint 1's networks", "variants": sens});
    report["wall_time_s"] = json!(start.elapsed().as_secs_f64());
    crate::report::record_set(&mut report, inputs);
    std::fs::write(out.join("report.json"), serde_json::to_string_pretty(&report)? + "\n")?;
    println!("\nwrote {} in {:.2} s", out.display(), start.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}
