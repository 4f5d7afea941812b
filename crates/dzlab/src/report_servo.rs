//! `dzlab reproduce servo --out DIR`: issue 24's compensation study on the identified XL-330
//! servo (see `dzlab_sim::studies::servo_compensation` and docs/servo_compensation.md). Writes
//! `DIR/CASE/CONTROLLER/{trace.csv, metrics.json, tracking_1.svg, …}` for every run on the fitted
//! model, `DIR/CASE/compare/` overlays, `DIR/report.json` (runs, Monte Carlo percentiles,
//! claims) and `DIR/report.html`.

use crate::plots;
use anyhow::{Result, anyhow};
use dzlab_sim::Trace;
use dzlab_sim::studies::StudyInputs;
use dzlab_sim::studies::servo_compensation::{self, quantile};
use serde_json::json;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

/// Runs the study from `scenarios/servo/compensation/study.toml` (built in, or under
/// `--scenarios DIR`) with the user's `--set` (applied to the controller files that have the key).
pub fn reproduce(out: &Path, inputs: &StudyInputs) -> Result<ExitCode> {
    let start = Instant::now();
    let study = servo_compensation::run(inputs).map_err(|e| anyhow!("{e}"))?;
    let since = crate::html::start(out)?;
    for r in &study.runs {
        let dir = out.join(&r.case).join(&r.controller);
        std::fs::create_dir_all(&dir)?;
        crate::stream::write_trace_atomic(&dir.join("trace.csv"), &r.output.trace)?;
        crate::stream::write_atomic(dir.join("metrics.json"), serde_json::to_string_pretty(&r.metrics)? + "\n")?;
        plots::run_plots(&dir, &r.output.trace, 1)?;
    }
    for c in &study.spec.case {
        let traces: Vec<(&str, &Trace)> =
            study.runs.iter().filter(|r| r.case == c.name).map(|r| (r.controller.as_str(), &r.output.trace)).collect();
        let cmp = out.join(&c.name).join("compare");
        std::fs::create_dir_all(&cmp)?;
        plots::overlay_plots(&cmp, &traces, 1)?;
    }

    crate::outln!("Issue 24: compensators on the identified XL-330 servo (voltage mode) vs its firmware loop");
    crate::outln!(
        "plant {} (servo step {} s), supply ±{} V, {} Monte Carlo draws over the fit's leave-one-log-out ranges\n",
        study.spec.servo,
        study.runs[0].output.trace.column("t").get(1).copied().unwrap_or(f64::NAN),
        study.spec.supply,
        study.spec.uncertainty.draws
    );
    crate::outln!("Tracking MAE [rad] on the fitted model (Monte Carlo median [p10, p90]):");
    crate::outln!(
        "  {:<16} {}",
        "controller",
        study.spec.case.iter().map(|c| format!("{:>34}", c.name)).collect::<String>()
    );
    for ctl in &study.controllers {
        let mut row = String::new();
        for c in &study.spec.case {
            let mae =
                study.runs.iter().find(|r| r.case == c.name && &r.controller == ctl).map_or(f64::NAN, |r| r.mae_rad);
            let mc = study.montecarlo.iter().find(|m| m.case == c.name && &m.controller == ctl);
            let cell = match mc {
                Some(m) if !m.mae_rad.is_empty() => format!(
                    "{mae:.4} ({:.4} [{:.4}, {:.4}])",
                    quantile(&m.mae_rad, 0.5),
                    quantile(&m.mae_rad, 0.1),
                    quantile(&m.mae_rad, 0.9)
                ),
                _ => format!("{mae:.4}"),
            };
            row.push_str(&format!("{cell:>34}"));
        }
        crate::outln!("  {ctl:<16} {row}");
    }
    crate::outln!("\nSensitivity of RASMC to its initial weights W0 (tracking MAE [rad] on the fitted model):");
    for (w0, m) in &study.sensitivity {
        let cells: String = m.iter().map(|x| format!("{x:>12.4}")).collect();
        crate::outln!("  W0 = {w0:<6} {cells}");
    }
    crate::report::print_claims(&study.claims);
    let mut report = servo_compensation::report_json(&study);
    crate::report::record_set(&mut report, inputs);
    report["wall_time_s"] = json!(start.elapsed().as_secs_f64());
    crate::stream::write_atomic(out.join("report.json"), serde_json::to_string_pretty(&report)? + "\n")?;
    crate::html::write_study(out, &report, &[], since)?;
    crate::outln!("\nwrote {} in {:.2} s", out.display(), start.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}
