//! `dzlab fit LOG... --scenario FILE --out DIR [--validate LOG...]`: fits the free parameters of a
//! servo scenario's `[fit]` table on real servo logs ([`dzlab_sim::servo_fit`]: CMA-ES on the mean
//! closed-loop replay MAE) and writes, through the output-folder contract:
//!
//! - `DIR/scenario.toml`: the complete fitted scenario (no `[fit]` table), runnable by
//!   `dzlab replay`; its replay MAE on each log is the one `fit.json` reports, bit for bit;
//! - `DIR/fit.json`: `{"scenario", "friction_kind", "supply", "seed", "population",
//!   "generations_run", "evaluations", "start", "start_mean_mae_rad", "least_squares",
//!   "parameters": [{"name", "lower", "upper", "start", "value", "loo_std", "loo_min",
//!   "loo_max"}], "logs": [{"log", "mae_rad"}], "mean_mae_rad", "leave_one_out",
//!   "validation": {"logs": [{"log", "mae_rad"}], "mean_mae_rad"} | null, "timing": {"fit_s",
//!   "leave_one_out_s", "threads"}}`. Everything but `timing` is the same bytes on rerun;
//! - `DIR/train_LOG.svg` and `DIR/validation_LOG.svg`: each log's measured angle beside the
//!   fitted scenario's replay (`LOG` the file stem), and `DIR/report.html`: the per-log MAE table
//!   (train, leave-one-out, held out), the parameters with their leave-one-out spread, and these
//!   overlays.
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use dzlab_sim::servo_fit::{FitLog, fit, maes, mean};
use dzlab_sim::servo_log::ServoLog;
use dzlab_sim::servo_replay::replay;
use dzlab_sim::servo_scenario::{FitStart, ServoScenario, SupplySpec};
use serde_json::{Value, json};

use crate::html::{self, Page};
use crate::stream;

fn read_logs(paths: &[PathBuf], dt: f64) -> Result<Vec<FitLog>> {
    paths
        .iter()
        .map(|p| {
            let log = ServoLog::read(p)?;
            let l = FitLog::new(p.display().to_string(), &log, dt);
            if l.grid.samples.len() < 2 {
                bail!(
                    "{}: {} s long: too short for the {dt} s grid (need 2 samples)",
                    p.display(),
                    log.samples[log.samples.len() - 1].t
                );
            }
            Ok(l)
        })
        .collect()
}

fn per_log(logs: &[FitLog], m: &[f64]) -> Value {
    Value::Array(logs.iter().zip(m).map(|(l, m)| json!({"log": l.name, "mae_rad": m})).collect())
}

/// Runs the `fit` command.
pub fn fit_cmd(logs: &[PathBuf], scenario: &Path, out: &Path, validate: &[PathBuf]) -> Result<ExitCode> {
    if logs.is_empty() {
        bail!("no log to fit on: give at least one LOG");
    }
    let file = scenario.display();
    let text = std::fs::read_to_string(scenario).with_context(|| format!("cannot read {file}"))?;
    let sc = ServoScenario::parse(&text).map_err(|e| anyhow::anyhow!("{file}: {}", one_line(&e.to_string())))?;
    let (_, dt) = sc.build().map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    let Some(spec) = sc.fit.clone() else {
        bail!(
            "{file}: no [fit] table: name the free parameters and their bounds (docs/guide/identification.md, `dzlab fit`)"
        );
    };
    spec.check(&sc).map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    let train = read_logs(logs, dt)?;
    let held_out = read_logs(validate, dt)?;
    let od = stream::OutDir::begin(out)?;
    let since = html::start(out)?;
    let r = fit(&sc, &train).map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    let validation = if held_out.is_empty() {
        Value::Null
    } else {
        let m = maes(&r.scenario, &held_out).map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
        json!({"logs": per_log(&held_out, &m), "mean_mae_rad": mean(&m)})
    };
    let parameters: Vec<Value> = r
        .free
        .iter()
        .map(|p| {
            json!({
                "name": p.name, "lower": p.lo, "upper": p.hi, "start": p.start, "value": p.value,
                "loo_std": p.loo.map(|l| l.0), "loo_min": p.loo.map(|l| l.1), "loo_max": p.loo.map(|l| l.2),
            })
        })
        .collect();
    let least_squares = match (&r.least_squares, &r.least_squares_failed) {
        (Some(ls), _) => json!({
            "estimates": ls.estimates.iter().map(|(n, v)| json!({"name": n, "value": v})).collect::<Vec<_>>(),
            "samples": ls.samples,
            "rms_residual_Nm": ls.rms_residual,
        }),
        (None, Some(why)) => json!({"failed": why}),
        (None, None) => Value::Null,
    };
    let leave_one_out = match &r.leave_one_out {
        Some(l) => json!({
            "generations": l.generations,
            "held_out": per_log(&train, &l.held_out_mae),
            "mean_held_out_mae_rad": mean(&l.held_out_mae),
        }),
        None => Value::Null,
    };
    let summary = json!({
        "scenario": scenario.display().to_string(),
        "friction_kind": sc.friction_kind(),
        "supply": match sc.firmware.supply { SupplySpec::Nominal => "nominal", SupplySpec::InputVolts => "input_volts" },
        "seed": spec.seed,
        "population": r.population,
        "generations_run": r.generations,
        "evaluations": r.evaluations,
        "start": match spec.start { FitStart::Scenario => "scenario", FitStart::LeastSquares => "least_squares" },
        "start_mean_mae_rad": r.start_mean_mae,
        "least_squares": least_squares,
        "parameters": parameters,
        "logs": per_log(&train, &r.maes),
        "mean_mae_rad": r.mean_mae,
        "leave_one_out": leave_one_out,
        "validation": validation,
        "timing": {
            "fit_s": r.fit_wall_s,
            "leave_one_out_s": r.leave_one_out.as_ref().map(|l| l.wall_s),
            "threads": rayon::current_num_threads(),
        },
    });
    let toml = r.scenario.to_toml().context("cannot write the fitted scenario as TOML")?;
    let header = format!(
        "# Fitted by `dzlab fit` from {file} on {} logs (seed {}): mean replay MAE {:.6} rad.\n# See fit.json beside it.\n",
        train.len(),
        spec.seed,
        r.mean_mae
    );
    stream::write_atomic(out.join("scenario.toml"), header + &toml)?;
    stream::write_atomic(out.join("fit.json"), serde_json::to_string_pretty(&summary)? + "\n")?;
    fit_page(out, &file.to_string(), &summary, &r.scenario, &train, &held_out, since)?;
    od.finish(true)?;
    println!(
        "fit {} ({} free, {} logs): mean MAE {:.2} mrad (start {:.2}) in {:.2} s",
        sc.friction_kind(),
        r.free.len(),
        train.len(),
        r.mean_mae * 1e3,
        r.start_mean_mae * 1e3,
        r.fit_wall_s
    );
    if let Some(v) = validation.get("mean_mae_rad").and_then(Value::as_f64) {
        println!("held out ({} logs): mean MAE {:.2} mrad", held_out.len(), v * 1e3);
    }
    Ok(ExitCode::SUCCESS)
}

/// The overlays of the fitted scenario on every log and `report.html` (see the module's docs).
fn fit_page(
    out: &Path,
    file: &str,
    summary: &Value,
    fitted: &ServoScenario,
    train: &[FitLog],
    held_out: &[FitLog],
    since: std::time::SystemTime,
) -> Result<()> {
    let (model, _) = fitted.build().map_err(|e| anyhow::anyhow!("{file}: the fitted scenario: {e}"))?;
    for (set, logs) in [("train", train), ("validation", held_out)] {
        for l in logs {
            let tr = replay(&model, &l.bench, l.kp, l.vin, &l.grid);
            let name = crate::replay::log_name(Path::new(&l.name));
            let title = format!("{set}: {name}, MAE {:.1} mrad", tr.mae() * 1e3);
            crate::replay::angle_plot(&out.join(format!("{set}_{name}.svg")), &title, &tr)?;
        }
    }
    let mrad = |v: Option<&Value>| v.and_then(Value::as_f64).map_or_else(String::new, |v| format!("{:.1}", v * 1e3));
    let mut page = Page::new("dzlab fit", &format!("scenario file {file}"));
    page.section("summary", "Summary");
    let loo = summary["leave_one_out"].get("mean_held_out_mae_rad");
    page.key_values(&[
        ("friction kind".into(), summary["friction_kind"].as_str().unwrap_or("").into()),
        ("supply".into(), summary["supply"].as_str().unwrap_or("").into()),
        ("seed".into(), summary["seed"].to_string()),
        ("train logs, mean MAE [mrad]".into(), mrad(summary.get("mean_mae_rad"))),
        ("leave-one-log-out, mean held-out MAE [mrad]".into(), mrad(loo)),
        ("validation logs, mean MAE [mrad]".into(), mrad(summary["validation"].get("mean_mae_rad"))),
        ("start, mean MAE [mrad]".into(), mrad(summary.get("start_mean_mae_rad"))),
    ]);
    page.section("plots", "Measured vs fitted replay, per log");
    page.plots(out, since)?;
    page.section("logs", "MAE per log");
    let mut rows = Vec::new();
    let empty = Vec::new();
    let loo_logs = summary["leave_one_out"].get("held_out").and_then(Value::as_array).unwrap_or(&empty);
    for (i, l) in summary["logs"].as_array().unwrap_or(&empty).iter().enumerate() {
        let name = crate::replay::log_name(Path::new(l["log"].as_str().unwrap_or("")));
        rows.push(vec![
            name,
            "train".into(),
            mrad(l.get("mae_rad")),
            mrad(loo_logs.get(i).and_then(|h| h.get("mae_rad"))),
        ]);
    }
    for l in summary["validation"].get("logs").and_then(Value::as_array).unwrap_or(&empty) {
        let name = crate::replay::log_name(Path::new(l["log"].as_str().unwrap_or("")));
        rows.push(vec![name, "validation".into(), mrad(l.get("mae_rad")), String::new()]);
    }
    let header = ["log", "set", "MAE [mrad]", "left out of the fit: MAE [mrad]"].map(String::from);
    page.table("fit-logs", &header, &rows);
    page.section("parameters", "Parameters");
    let num = |v: &Value| v.as_f64().map_or_else(String::new, |v| format!("{v:.6}"));
    let rows: Vec<Vec<String>> = summary["parameters"]
        .as_array()
        .unwrap_or(&empty)
        .iter()
        .map(|p| {
            vec![
                p["name"].as_str().unwrap_or("").to_string(),
                num(&p["lower"]),
                num(&p["upper"]),
                num(&p["start"]),
                num(&p["value"]),
                num(&p["loo_std"]),
                num(&p["loo_min"]),
                num(&p["loo_max"]),
            ]
        })
        .collect();
    let header =
        ["parameter", "lower", "upper", "start", "fitted", "leave-one-out std", "min", "max"].map(String::from);
    page.table("fit-params", &header, &rows);
    page.section("details", "fit.json");
    page.value(summary);
    page.write(out)?;
    Ok(())
}

/// A TOML error on one line: its first line (where) and its message, without the source excerpt
/// (`NN | text` and `| ^^^` lines) the toml crate adds.
fn one_line(e: &str) -> String {
    let excerpt = |l: &str| {
        let rest = l.trim_start_matches(|c: char| c.is_ascii_digit()).trim_start();
        rest.starts_with('|')
    };
    e.lines().map(str::trim).filter(|l| !l.is_empty() && !excerpt(l)).collect::<Vec<_>>().join(": ")
}
