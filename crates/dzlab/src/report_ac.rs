//! Study C (seed 002): `dzlab reproduce actor-critic --out DIR`, and the actor–critic's own plots
//! (`dzlab run` draws them for any trace that has the critic's columns).

use crate::plots::{self, Series, chart};
use anyhow::{Context, Result};
use dzlab_sim::Scenario;
use dzlab_sim::Trace;
use dzlab_sim::metrics::RunMetrics;
use dzlab_sim::scenario::JOINTS;
use dzlab_sim::studies::StudyInputs;
use dzlab_sim::studies::actor_critic::{self, AcStudyRun};
use serde_json::json;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

fn xy(trace: &Trace, y: &str) -> Vec<(f64, f64)> {
    trace.column("t").into_iter().zip(trace.column(y)).collect()
}

/// Q̂ and weight-norm plots of an actor–critic trace (no-op for other controllers).
pub fn ac_plots(dir: &Path, trace: &Trace) -> Result<()> {
    if trace.index("qhat_1").is_none() {
        return Ok(());
    }
    let per = |base: &str| -> Vec<Series> {
        (1..=JOINTS).map(|j| (format!("{base}_{j}"), xy(trace, &format!("{base}_{j}")))).collect()
    };
    chart(&dir.join("qhat.svg"), "Critic output Q^ (strategic utility)", "t [s]", "Q^", &per("qhat"), false)?;
    chart(
        &dir.join("nn.svg"),
        "Actor output tau^_n (added to the PD law)",
        "t [s]",
        "torque [N m]",
        &per("nn"),
        false,
    )?;
    let mut w = per("wtau_norm");
    w.extend(per("wd_norm"));
    chart(&dir.join("weight_norms.svg"), "Weight norms ||W_tau,j||, ||W_d,j||", "t [s]", "norm", &w, false)?;
    Ok(())
}

fn write_run(dir: &Path, trace: &Trace, metrics: &RunMetrics, scenario: &Scenario, plots_on: bool) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    crate::stream::write_trace_atomic(&dir.join("trace.csv"), trace)?;
    crate::stream::write_atomic(dir.join("metrics.json"), serde_json::to_string_pretty(metrics)? + "\n")?;
    crate::stream::write_atomic(dir.join("scenario.resolved.toml"), scenario.to_toml())?;
    if plots_on {
        plots::run_plots(dir, trace, JOINTS)?;
        ac_plots(dir, trace)?;
    }
    Ok(())
}

fn overlay(dir: &Path, runs: &[&AcStudyRun]) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    let traces: Vec<(&str, &Trace)> = runs.iter().map(|r| (r.name.as_str(), &r.output.trace)).collect();
    plots::overlay_plots(dir, &traces, JOINTS)
}

/// `dzlab reproduce actor-critic --out DIR`.
pub fn reproduce_ac(out: &Path, inputs: &StudyInputs) -> Result<ExitCode> {
    let start = Instant::now();
    let study = actor_critic::run_with(inputs).map_err(|e| anyhow::anyhow!("{e}"))?;
    let sim_s = start.elapsed().as_secs_f64();
    let since = crate::html::start(out)?;
    let all: Vec<&AcStudyRun> = study.runs.iter().chain(&study.runs_1ms).collect();
    std::thread::scope(|s| {
        let hs: Vec<_> = all
            .iter()
            .map(|r| {
                s.spawn(|| {
                    let dir = out.join(&r.name);
                    if r.name.ends_with("_1ms") {
                        // T = 1 ms variants: metrics and scenario only (60 001-row traces would
                        // dominate the study's wall time and size; `dzlab run` writes them).
                        std::fs::create_dir_all(&dir)?;
                        crate::stream::write_atomic(
                            dir.join("metrics.json"),
                            serde_json::to_string_pretty(&r.metrics)? + "\n",
                        )?;
                        crate::stream::write_atomic(dir.join("scenario.resolved.toml"), r.scenario.to_toml())?;
                        Ok(())
                    } else {
                        write_run(&dir, &r.output.trace, &r.metrics, &r.scenario, true)
                    }
                })
            })
            .collect();
        hs.into_iter().try_for_each(|h| h.join().expect("plot thread panicked"))
    })?;
    for (d, dist) in ["small", "large"].iter().enumerate() {
        let r = &study.runs;
        overlay(&out.join(format!("compare_{dist}")), &[&r[3 * d], &r[3 * d + 1], &r[3 * d + 2]])?;
    }
    crate::outln!("Study C: discrete-time actor-critic RBF control (seed 002, Section 5)\n");
    crate::outln!(
        "Sampled-loop check of the discrete PD part (k_d (e^k - e^(k-1)) on inertia lambda_min of M(q) over q_d):"
    );
    for r in &all {
        if let Some(c) = r.check {
            crate::outln!(
                "  {:<28} k_d T^2/lambda_min = {:>6.3}  {}  safe T < {:.2} ms",
                r.name,
                c.figure,
                if c.stable { "stable  " } else { "UNSTABLE" },
                c.safe_period * 1e3
            );
        }
    }
    crate::outln!();
    let metrics: Vec<&RunMetrics> = all.iter().map(|r| &r.metrics).collect();
    crate::print_table(&metrics);
    crate::outln!("\nWhat the networks contribute (actor-critic minus PD, same plant, disturbance and period):");
    for c in &study.contributions {
        crate::outln!(
            "  {:<44} max|dq| = {:.3e} rad  max|dtau| = {:.3e} N m  max|nn| = {:.3e} N m  dRMS = [{:+.2e}, {:+.2e}] rad  {}",
            c.label,
            c.max_abs_dq_rad,
            c.max_abs_dtau,
            c.max_abs_nn,
            c.rms_error_difference[0],
            c.rms_error_difference[1],
            if c.measurable { "measurable" } else { "NOT measurable" }
        );
    }
    crate::outln!("\nClaims (paper vs ours):");
    for c in &study.claims {
        crate::outln!(
            "  [{}] {}\n        criterion: {}",
            if c.holds { "holds" } else { "FAILS" },
            c.claim,
            c.criterion
        );
    }
    let held = study.claims.iter().filter(|c| c.holds).count();
    crate::outln!("  {held} of {} claims hold in this implementation.", study.claims.len());
    crate::outln!("\nSensitivity of the actor-critic (one choice changed at a time):");
    crate::outln!(
        "  {:<58} {:>6} {:>10} {:>10} {:>11} {:>11}",
        "variant",
        "dist",
        "rms1",
        "rms2",
        "max|dq|",
        "max|nn|"
    );
    for v in &study.sensitivity {
        crate::outln!(
            "  {:<58} {:>6} {:>10.5} {:>10.5} {:>11.3e} {:>11.3e}{}",
            v.label,
            v.disturbance,
            v.rms_error[0],
            v.rms_error[1],
            v.contribution.max_abs_dq_rad,
            v.contribution.max_abs_nn,
            if v.termination == "completed" { String::new() } else { format!("  ({})", v.termination) }
        );
    }
    let any_measurable = study.contributions.iter().any(|c| c.measurable);
    let verdict = if study.contributions[..2].iter().all(|c| !c.measurable) {
        format!(
            "At the paper's settings the networks contribute nothing measurable: the actor output is at most {:.2e} N m (the PD part reaches {:.0} N m) and the RMS tracking error of actor-critic and PD differs by at most {:.2} %. Where q differs more (max {:.2e} rad), it is because the sampled PD loop is outside its stability region and the response is chaotic: any perturbation, however small, moves it.",
            study.contributions[..2].iter().map(|c| c.max_abs_nn).fold(0.0, f64::max),
            study.runs[0].output.trace.column("u_2").iter().fold(0.0f64, |m, x| m.max(x.abs())),
            100.0
                * study.contributions[..2]
                    .iter()
                    .flat_map(|c| c.rms_error_relative.iter())
                    .fold(0.0f64, |m, x| m.max(x.abs())),
            study.contributions[..2].iter().map(|c| c.max_abs_dq_rad).fold(0.0, f64::max),
        )
    } else {
        "At the paper's settings the networks change the RMS tracking error by 1 % or more on some joint (see network_contribution).".to_string()
    };
    // The robust comparison at both periods, from the claims (issue 10: the verdict says both).
    let claim = |id: &str| study.claims.iter().find(|c| c.id == id);
    let robust: Vec<String> = ["small", "large"]
        .iter()
        .filter_map(|d| {
            let (c10, c1) = (claim(&format!("better_than_robust_{d}"))?, claim(&format!("better_than_robust_{d}_1ms"))?);
            let rc = &c10.ours["robust_command"];
            let pct = |v: &serde_json::Value| {
                v.as_array().map_or(String::new(), |a| {
                    a.iter().map(|x| format!("{:.0} %", 100.0 * x.as_f64().unwrap_or(f64::NAN))).collect::<Vec<_>>().join(" / ")
                })
            };
            Some(format!(
                "{d} disturbance: {} at T = 10 ms, where the robust law's command is at its bounds in {} of the samples (chattering {} N m/s); {} at T = 1 ms",
                if c10.holds { "better than the robust law" } else { "not better than the robust law" },
                pct(&rc["fraction_of_samples_at_bound"]),
                rc["chattering_nm_per_s"]
                    .as_array()
                    .map_or(String::new(), |a| a.iter().map(|x| format!("{:.0}", x.as_f64().unwrap_or(f64::NAN))).collect::<Vec<_>>().join(" / ")),
                if c1.holds { "better as well" } else { "the robust law is ahead" },
            ))
        })
        .collect();
    let verdict = format!("{verdict} Against the robust baseline — {}.", robust.join("; "));
    let verdict_numbers = json!({
        "max_abs_nn_nm": study.contributions[..2].iter().map(|c| c.max_abs_nn).fold(0.0, f64::max),
        "max_abs_pd_part_nm": study.runs[0].output.trace.column("u_2").iter().fold(0.0f64, |m, x| m.max(x.abs())),
        "max_rms_relative_difference": study.contributions[..2]
            .iter()
            .flat_map(|c| c.rms_error_relative.iter())
            .fold(0.0f64, |m, x| m.max(x.abs())),
        "max_abs_dq_rad": study.contributions[..2].iter().map(|c| c.max_abs_dq_rad).fold(0.0, f64::max),
    });
    let unstable: Vec<&str> =
        all.iter().filter(|r| r.check.is_some_and(|c| !c.stable)).map(|r| r.name.as_str()).collect();
    crate::outln!("\n{verdict}");
    let mut report = json!({
        "study": "actor-critic",
        "paper": "seed 002: Yang, Yang, Chen, Annamalai (2017), Discrete-time Optimal Adaptive RBFNN Control for Robot Manipulators with Uncertain Dynamics, Neurocomputing, Section 5",
        "runs": study.runs.iter().map(|r| &r.metrics).collect::<Vec<_>>(),
        "runs_1ms": {
            "what": "the same six runs at T = 1 ms with k_d = 1200 (k_d T kept = 1.2 N m s/rad); k_p and the robust gains unchanged",
            "runs": study.runs_1ms.iter().map(|r| &r.metrics).collect::<Vec<_>>(),
        },
        "sampled_loop_check": all.iter().filter_map(|r| r.check.map(|c| json!({"run": r.name, "check": c}))).collect::<Vec<_>>(),
        "sampled_loop_unstable_runs": unstable,
        "network_contribution": study.contributions,
        "networks_contribute_measurably": any_measurable,
        "verdict": verdict,
        "verdict_numbers": verdict_numbers,
        "claims": study.claims,
        "claims_held": format!("{held} of {}", study.claims.len()),
        "sensitivity": {
            "base": ["ac_actor_critic_small", "ac_actor_critic_large"],
            "what": "the actor-critic re-run with one choice changed at a time; contribution against the PD on the same plant and period",
            "variants": study.sensitivity,
        },
        "notes": [
            "PD = the actor-critic with its network output forced to zero, bit for bit (tested), so actor-critic minus PD is exactly what the networks add.",
            "The exact stability condition of the ZOH discrete PD on inertia lambda is 2a(2-a) > b(2+a), a = k_d T^2/lambda, b = k_p T^2/lambda (rough rule k_d T^2/lambda < 2).",
            "The robust controller's saturation level, state x and observer f^ are not given in the paper; the scenario files state the choices.",
            "Inputs of the actor and critic are raw (rad, rad/s, N m), as in the paper; with centres in [-1, 1] and width 1, large torques and angles of 1.5 rad put the input far from most centres.",
        ],
        "wall_time_s": start.elapsed().as_secs_f64(),
        "simulation_wall_time_s": sim_s,
    });
    crate::report::record_set(&mut report, inputs);
    crate::stream::write_atomic(out.join("report.json"), serde_json::to_string_pretty(&report)? + "\n")?;
    let runs: Vec<_> = study.runs.iter().map(|r| (r.name.as_str(), &r.scenario, &r.output.trace)).collect();
    crate::html::write_study(out, &report, &crate::html::poses::study_arms(&runs, |_| String::new()), since)?;
    crate::outln!("\nwrote {} in {:.2} s", out.display(), start.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}
