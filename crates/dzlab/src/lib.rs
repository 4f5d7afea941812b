//! # dzlab: the library behind the `dzlab` command
//!
//! Every command of the `dzlab` binary is a function here, so that the command line
//! (`src/main.rs`, which only parses arguments) and other front ends (the Python package
//! `crates/dzlab-py`) run exactly the same code:
//!
//! - [`run_cmd`] (`dzlab run`), [`compare`] (`dzlab compare`);
//! - [`any`]: every scenario kind through one door ([`any::prepare`], [`any::prepare_text`],
//!   [`any::Prepared::run`] → [`any::AnyRun`]);
//! - [`sweep::sweep`]: `dzlab sweep`, and without files [`sweep::plan`] (validate a grid or a range
//!   of it) then [`sweep::run_plan`] → [`sweep::Grid`] (the rows of sweep.csv and sweep.json);
//! - [`montecarlo::montecarlo`]: `dzlab montecarlo`, and without files [`montecarlo::study`] →
//!   [`montecarlo::Study`] (montecarlo.csv, montecarlo.json and summary.json's content; studies
//!   of consecutive draw ranges merge into the whole study bit for bit);
//! - [`report::reproduce`]: `dzlab reproduce STUDY`;
//! - [`teleop_cli::identify_cmd`]: `dzlab identify` from a logged CSV, and from arrays
//!   [`teleop_cli::log_from_arrays`] with [`teleop_cli::identify_settings`].
//!
//! Every command also writes `report.html` ([`html`]); printed numbers go through [`numfmt`].
//!
//! Errors are [`anyhow::Error`]s whose `{:#}` form, with newlines replaced by spaces, is the
//! command line's one-line message ([`one_line`]).

pub mod any;
pub mod html;
pub mod montecarlo;
pub mod numfmt;
pub mod pil;
pub mod plots;
pub mod report;
mod report_ac;
mod report_chain;
pub mod sweep;
pub mod teleop_cli;

use anyhow::{Context, Result, bail};
use dzlab_sim::Scenario;
use dzlab_sim::metrics::RunMetrics;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The one-line form of an error, as the command line prints it after `error: `.
pub fn one_line(e: &anyhow::Error) -> String {
    format!("{e:#}").replace('\n', " ")
}

/// A finished run with its metrics.
pub struct Finished {
    /// The scenario (after overrides).
    pub scenario: Scenario,
    /// Trace and termination.
    pub output: dzlab_sim::RunOutput,
    /// Metrics.
    pub metrics: RunMetrics,
    /// The sampled-loop check of a discrete PD part (`discrete_pd`, `actor_critic`).
    pub loop_check: Option<dzlab_sim::discrete_control::SampledLoopCheck>,
}

/// Runs a loaded scenario (any arm: the joint count comes from the plant).
pub fn execute(scenario: Scenario, file: &str) -> Result<Finished> {
    let built = scenario.build_arm(file).map_err(|e| anyhow::anyhow!("{e}"))?;
    let (output, metrics) = built.run_with_metrics(&scenario.name);
    Ok(Finished { scenario, output, metrics, loop_check: built.loop_check().copied() })
}

/// Writes trace.csv, metrics.json and scenario.resolved.toml of a run into `dir`.
pub fn write_run(dir: &Path, f: &Finished) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let trace_path = dir.join("trace.csv");
    let file = std::fs::File::create(&trace_path).with_context(|| format!("cannot write {}", trace_path.display()))?;
    f.output.trace.write_csv(file).with_context(|| format!("cannot write {}", trace_path.display()))?;
    std::fs::write(dir.join("metrics.json"), serde_json::to_string_pretty(&f.metrics)? + "\n")?;
    std::fs::write(dir.join("scenario.resolved.toml"), f.scenario.to_toml())?;
    Ok(())
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or("never".into(), |v| format!("{v:.3}"))
}

/// Prints the metrics table of several runs.
pub fn print_table(runs: &[&RunMetrics]) {
    println!(
        "{:<28} {:>5} {:>10} {:>12} {:>10} {:>10} {:>12} {:>12}",
        "run", "joint", "conv [s]", "ss max|e|", "rms e", "max|e|", "energy", "chattering"
    );
    for m in runs {
        for j in &m.joints {
            println!(
                "{:<28} {:>5} {:>10} {:>12.5} {:>10.5} {:>10.4} {:>12.1} {:>12.1}",
                m.scenario,
                j.joint,
                fmt_opt(j.convergence_time_s),
                j.steady_state_max_abs_error,
                j.rms_error,
                j.max_abs_error,
                j.control_energy,
                j.chattering
            );
        }
        if m.termination != "completed" {
            println!("{:<28} stopped early: {}", m.scenario, m.termination);
        }
    }
}

/// Prints metrics with one column per run and one row per metric and joint.
pub fn print_side_by_side(runs: &[&RunMetrics]) {
    let w = runs.iter().map(|m| m.scenario.len()).max().unwrap_or(8).max(12);
    print!("{:<34}", "metric");
    for m in runs {
        print!(" {:>w$}", m.scenario);
    }
    println!();
    type Get = fn(&dzlab_sim::metrics::JointMetrics) -> String;
    let rows: [(&str, Get); 6] = [
        ("convergence_time_s", |j| fmt_opt(j.convergence_time_s)),
        ("steady_state_max_abs_error", |j| format!("{:.5}", j.steady_state_max_abs_error)),
        ("rms_error", |j| format!("{:.5}", j.rms_error)),
        ("max_abs_error", |j| format!("{:.4}", j.max_abs_error)),
        ("control_energy", |j| format!("{:.1}", j.control_energy)),
        ("chattering", |j| format!("{:.1}", j.chattering)),
    ];
    let joints = runs.iter().map(|m| m.joints.len()).max().unwrap_or(0);
    for joint in 0..joints {
        for (name, get) in &rows {
            print!("{:<34}", format!("{name} (joint {})", joint + 1));
            for m in runs {
                print!(" {:>w$}", m.joints.get(joint).map_or("-".into(), get));
            }
            println!();
        }
    }
    print!("{:<34}", "termination");
    for m in runs {
        print!(" {:>w$}", m.termination);
    }
    println!();
}

/// `dzlab run FILE --out DIR [--set …] [--no-plots]`: runs one scenario of any kind and writes its
/// files (trace.csv, metrics.json, scenario.resolved.toml, plots) into `out`.
pub fn run_cmd(path: &Path, out: &Path, set: &[String], plots: bool) -> Result<ExitCode> {
    let file = path.display().to_string();
    let text = any::scenario_text(path)?;
    match dzlab_sim::ScenarioKind::detect(&text, &file).map_err(|e| anyhow::anyhow!("{e}"))? {
        dzlab_sim::ScenarioKind::Teleop => return teleop_cli::run(path, out, set, plots),
        dzlab_sim::ScenarioKind::Arm => {}
    }
    let sc = Scenario::from_toml_str(&text, &file, set).map_err(|e| anyhow::anyhow!("{e}"))?;
    let f = execute(sc, &file)?;
    if let Some(w) = f.loop_check.and_then(|c| c.warning()) {
        eprintln!("warning: {file}: {w}");
    }
    let since = html::start(out)?;
    write_run(out, &f)?;
    if plots {
        plots::run_plots(out, &f.output.trace, f.metrics.joints.len())?;
        report_ac::ac_plots(out, &f.output.trace)?;
    }
    html::write_arm_run(out, &file, &f, since)?;
    print_table(&[&f.metrics]);
    println!("wrote {}", out.display());
    if f.output.termination.kind() != "completed" {
        bail!(
            "{}: {} (trace kept in {})",
            path.display(),
            f.output.termination.describe(),
            out.join("trace.csv").display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `dzlab compare A.toml B.toml … --out DIR`: runs several scenarios and writes their folders, a
/// side-by-side metrics.json and overlay plots.
pub fn compare(paths: &[PathBuf], out: &Path) -> Result<ExitCode> {
    let mut runs = Vec::new();
    for p in paths {
        runs.push(any::prepare(p, &[])?.run(&p.display().to_string())?);
    }
    let arms = runs.iter().filter(|r| r.run_metrics().is_some()).count();
    if arms != 0 && arms != runs.len() {
        bail!("compare takes scenarios of one family: arm and actor-critic runs (SPEC metrics) or teleoperation runs");
    }
    let since = html::start(out)?;
    for r in &runs {
        r.write(&out.join(r.name()))?;
    }
    let metrics = runs.iter().map(any::AnyRun::metrics_json).collect::<Result<Vec<_>>>()?;
    std::fs::write(out.join("metrics.json"), serde_json::to_string_pretty(&metrics)? + "\n")?;
    if arms > 0 {
        let traces: Vec<(&str, &dzlab_sim::Trace)> = runs.iter().map(|r| (r.name(), r.trace())).collect();
        let m: Vec<&RunMetrics> = runs.iter().filter_map(any::AnyRun::run_metrics).collect();
        let joints = m.iter().map(|m| m.joints.len()).max().unwrap_or(0);
        plots::overlay_plots(out, &traces, joints)?;
        print_table(&m);
    } else {
        for r in &runs {
            let cols: Vec<String> =
                r.summary_columns().iter().map(|(k, v)| format!("{k} {}", numfmt::text(v))).collect();
            println!("{:<28} {}  {}", r.name(), cols.join("  "), r.termination().kind());
        }
    }
    html::write_compare_runs(out, paths, &runs, &metrics, since)?;
    println!("wrote {}", out.display());
    let failed: Vec<&str> = runs.iter().filter(|r| r.termination().kind() != "completed").map(|r| r.name()).collect();
    if !failed.is_empty() {
        bail!("runs stopped early: {}", failed.join(", "));
    }
    Ok(ExitCode::SUCCESS)
}
