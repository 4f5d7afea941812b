//! `dzlab reproduce STUDY --out DIR`: runs a built-in study, writes every run's files and plots,
//! overlay plots, and `report.json` (all runs' metrics, the `claims` list, the sensitivity section).

use crate::plots;
use anyhow::{Result, bail};
use dzlab_sim::scenario::JOINTS;
use dzlab_sim::studies::{StudyInputs, ffsgr};
use dzlab_sim::{Trace, metrics::RunMetrics};
use rayon_free::par_for_each;
use serde_json::json;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

mod rayon_free {
    //! Writes run folders on scoped threads (the plots dominate the study's wall time).
    pub fn par_for_each<T: Sync, F: Fn(&T) -> anyhow::Result<()> + Sync>(items: &[T], f: F) -> anyhow::Result<()> {
        std::thread::scope(|s| {
            let handles: Vec<_> = items.iter().map(|it| s.spawn(|| f(it))).collect();
            handles.into_iter().try_for_each(|h| h.join().expect("plot thread panicked"))
        })
    }
}

/// Prints a study's claims (paper vs ours, the criterion) and returns how many hold.
pub fn print_claims(claims: &[dzlab_sim::studies::Claim]) -> usize {
    crate::outln!("\nClaims (paper vs ours):");
    for c in claims {
        crate::outln!(
            "  [{}] {}\n        paper: {}   ours: {}\n        criterion: {}",
            if c.holds { "holds" } else { "FAILS" },
            c.claim,
            crate::numfmt::json(&c.paper),
            crate::numfmt::json(&c.ours),
            c.criterion
        );
    }
    let held = claims.iter().filter(|c| c.holds).count();
    crate::outln!("  {held} of {} claims hold in this implementation.", claims.len());
    held
}

/// Runs a built-in study from `inputs` (the scenario files: a folder or the built-in copies; the
/// user's `--set`).
pub fn reproduce(study: &str, out: &Path, inputs: &StudyInputs) -> Result<ExitCode> {
    if !["ffsgr", "ffsgr-6dof", "teleop", "actor-critic", "servo"].contains(&study) {
        bail!("unknown study `{study}`: allowed `ffsgr`, `ffsgr-6dof`, `teleop`, `actor-critic`, `servo`");
    }
    let existed = out.exists();
    let od = crate::stream::OutDir::begin(out)?;
    // The studies but ffsgr print as they go: a stage line rather than a live spinner for them.
    let code = if study == "ffsgr" {
        let stages = crate::stream::progress::stages("ffsgr: starting");
        let code = reproduce_ffsgr(out, inputs, &stages);
        stages.finish_and_clear();
        code
    } else {
        crate::stream::progress::note(&format!("{study}: running the study (its tables follow when it is done)"));
        match study {
            "ffsgr-6dof" => crate::report_chain::reproduce_ffsgr_6dof(out, inputs),
            "teleop" => crate::teleop_cli::reproduce(out, inputs),
            "servo" => crate::report_servo::reproduce(out, inputs),
            _ => crate::report_ac::reproduce_ac(out, inputs),
        }
    };
    let code = match code {
        Ok(c) => c,
        Err(e) => {
            // A study refused before it wrote anything (a bad --set, a bad file): leave no folder
            // behind that it created; anything it did write stays.
            od.abandon(existed);
            return Err(e);
        }
    };
    od.finish(true)?;
    crate::stream::print_outputs(out);
    Ok(code)
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or("never".into(), |v| format!("{v:.3}"))
}

/// Records the user's `--set` in a report (only when there are some, so a plain run's report is
/// unchanged).
pub fn record_set(report: &mut serde_json::Value, inputs: &StudyInputs) {
    if !inputs.set.is_empty() {
        report["set"] = json!(inputs.set);
    }
}

fn reproduce_ffsgr(out: &Path, inputs: &StudyInputs, stages: &indicatif::ProgressBar) -> Result<ExitCode> {
    let start = Instant::now();
    stages.set_message("ffsgr: running PD, SMC, the ablation, RASMC and the sensitivity rows");
    let study = ffsgr::run_with(inputs).map_err(|e| anyhow::anyhow!("{e}"))?;
    stages.set_message("ffsgr: writing the run folders and their plots");
    let since = crate::html::start(out)?;
    par_for_each(&study.runs, |r| {
        let dir = out.join(&r.scenario.name);
        let f = crate::Finished {
            scenario: r.scenario.clone(),
            output: r.output.clone(),
            metrics: r.metrics.clone(),
            loop_check: None,
        };
        crate::write_run(&dir, &f)?;
        plots::run_plots(&dir, &r.output.trace, JOINTS)
    })?;
    let traces: Vec<(&str, &Trace)> = study.runs.iter().map(|r| (r.scenario.name.as_str(), &r.output.trace)).collect();
    stages.set_message("ffsgr: overlay plots and report.json");
    let cmp = out.join("compare");
    std::fs::create_dir_all(&cmp)?;
    plots::overlay_plots(&cmp, &traces, JOINTS)?;
    stages.finish_and_clear();

    let metrics: Vec<&RunMetrics> = study.runs.iter().map(|r| &r.metrics).collect();
    crate::outln!("Study A: grinding robot (seed 000, Section 4.1) — PD vs SMC vs ablation vs RASMC\n");
    crate::print_table(&metrics);
    let held = crate::report::print_claims(&study.claims);
    crate::outln!("\nSensitivity of RASMC (one choice changed at a time):");
    crate::outln!(
        "  {:<84} {:>9} {:>10} {:>9} {:>10} {:>10}",
        "variant",
        "conv1 [s]",
        "ss1 [rad]",
        "conv2 [s]",
        "ss2 [rad]",
        "chat1"
    );
    for v in &study.sensitivity {
        crate::outln!(
            "  {:<84} {:>9} {:>10.4} {:>9} {:>10.4} {:>10.1}{}",
            format!("{}{}", v.label, if v.is_default { " *" } else { "" }),
            fmt_opt(v.joint1_convergence_time_s),
            v.joint1_steady_state_max_abs_error,
            fmt_opt(v.joint2_convergence_time_s),
            v.joint2_steady_state_max_abs_error,
            v.joint1_chattering,
            if v.termination == "completed" { String::new() } else { format!("  ({})", v.termination) }
        );
    }
    crate::outln!("  (* = the default scenario)");
    crate::outln!("\nWidth convention × G1 form (every run; claims held per pair):");
    for c in &study.width_g1.combinations {
        let held = c.claims.iter().filter(|v| v.holds).count();
        crate::outln!(
            "  width {:<14} G1 {:<11} {held} of {} claims hold{}",
            c.width_convention,
            c.g1_form,
            c.claims.len(),
            if c.is_default { " *" } else { "" }
        );
    }
    for f in &study.width_g1.flipped {
        crate::outln!("  {:<32} decided by {}", f.claim, f.summary);
    }
    crate::outln!("\nReadings of the gains the paper does not state (one run replaced at a time):");
    crate::outln!(
        "  {:<72} {:>9} {:>10} {:>9} {:>10} {:>10}",
        "reading",
        "conv1 [s]",
        "ss1 [rad]",
        "conv2 [s]",
        "ss2 [rad]",
        "chat1"
    );
    for r in &study.readings {
        let j = &r.metrics.joints;
        crate::outln!(
            "  {:<72} {:>9} {:>10.4} {:>9} {:>10.4} {:>10.1}",
            format!("{}{}", r.reading.label, if r.is_default { " *" } else { "" }),
            fmt_opt(j[0].convergence_time_s),
            j[0].steady_state_max_abs_error,
            fmt_opt(j[1].convergence_time_s),
            j[1].steady_state_max_abs_error,
            j[0].chattering
        );
    }
    for cr in &study.claim_readings {
        crate::outln!("  {:<32} {}", cr.claim, cr.summary());
    }
    // Each claim that uses a run with readings carries its verdict under each (`readings`) and
    // for which it holds (`readings_summary`); `holds` stays the default reading's verdict.
    let mut claims = serde_json::to_value(&study.claims)?;
    for c in claims.as_array_mut().into_iter().flatten() {
        if let Some(cr) = study.claim_readings.iter().find(|x| c["id"] == x.claim.as_str()) {
            c["readings"] = serde_json::to_value(&cr.readings)?;
            c["readings_summary"] = json!(cr.summary());
        }
    }
    let mut report = json!({
        "study": "ffsgr",
        "paper": "seed 000: A Robust Adaptive Trajectory Tracking Algorithm Using SMC and Machine Learning for FFSGRs with Actuator Dead Zones, Section 4.1",
        "runs": metrics,
        "claims": claims,
        "claims_held": format!("{held} of {}", study.claims.len()),
        "readings": {
            "what": "the runs whose gains the paper does not state, under each plausible reading (the scenario file's own first, marked is_default); every claim that uses such a run lists its verdict under each reading in its `readings`, the other runs at their defaults",
            "runs": study.readings,
        },
        "sensitivity": {
            "base": "ffsgr_rasmc",
            "what": "RASMC re-run with one open or misprinted choice changed at a time",
            "variants": study.sensitivity,
            "width_convention_x_g1_form": study.width_g1,
        },
        "notes": [
            "The paper gives no K1, K2, PD gains, SMC gain, nominal model, RBF width convention or exact reference; the scenario files state and justify each choice.",
            "The adaptive law (25) has W_D = W_C = 0 as an equilibrium: where the leakage wins, both networks decay to zero and RASMC becomes its ablation (see the sensitivity rows).",
            "D(u_C) in the dead-zone estimation metric is the actuator output tau (no saturation in this study)."
        ],
        "wall_time_s": start.elapsed().as_secs_f64(),
    });
    record_set(&mut report, inputs);
    crate::stream::write_atomic(out.join("report.json"), serde_json::to_string_pretty(&report)? + "\n")?;
    let runs: Vec<_> = study.runs.iter().map(|r| (r.scenario.name.as_str(), &r.scenario, &r.output.trace)).collect();
    crate::html::write_study(out, &report, &crate::html::poses::study_arms(&runs, |_| String::new()), since)?;
    crate::outln!("\nwrote {} in {:.2} s", out.display(), start.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}
