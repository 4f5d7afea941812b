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
//!   "leave_one_out_s", "threads"}}`, and with a windows `[fit] objective` only, `"objective":
//!   {"kind", "window_s", "window_speed", "windows_mean_rad", "refine_generations_run",
//!   "refine_kept"}`. Everything but `timing` is the same bytes on rerun;
//! - `DIR/train_LOG.svg` and `DIR/validation_LOG.svg`: each log's measured angle beside the
//!   fitted scenario's replay (`LOG` the file stem), and `DIR/report.html`: the per-log MAE table
//!   (train, leave-one-out, held out), the parameters with their leave-one-out spread, and these
//!   overlays.
//!
//! With `--scenario` given more than once (one scenario per model kind), each kind is fitted on
//! the same logs and its complete outputs (the files above) go into `DIR/STEM/` (`STEM` the
//! scenario's file stem; two scenarios with the same stem are refused before anything is
//! written), and `DIR/` gets:
//!
//! - `DIR/kinds.json`: `{"train_logs", "validation_logs", "kinds": [{"kind", "scenario", "dir",
//!   "friction_kind", "supply", "free_parameters", "train_mean_mae_rad",
//!   "leave_one_out_mean_mae_rad", "validation_mean_mae_rad", "logs", "leave_one_out",
//!   "validation", "timing": {"fit_s", "leave_one_out_s"}}], "best_validation",
//!   "best_leave_one_out", "timing": {"wall_s", "threads"}}`. Everything but the `timing`
//!   objects is the same bytes on rerun;
//! - `DIR/validation_LOG.svg` (`DIR/train_LOG.svg` without `--validate`): the log's measured angle
//!   and every kind's replay on one chart, and `DIR/report.html`: the table of the kinds side by
//!   side (train, leave-one-out and held-out mean MAE, free parameters, fit time; the best
//!   held-out row marked), a link to each kind's own page, and these overlays.
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use dzlab_sim::servo_fit::{FitLog, fit, maes, mean};
use dzlab_sim::servo_log::ServoLog;
use dzlab_sim::servo_replay::{ReplayTrace, replay};
use dzlab_sim::servo_scenario::{FitObjective, FitStart, ServoScenario, SupplySpec, WindowSpeedSpec};
use serde_json::{Value, json};

use crate::html::{self, Page};
use crate::plots::{Series, chart};
use crate::stream;

/// Reads every log once (a bad log is one line naming it).
fn load_logs(paths: &[PathBuf]) -> Result<Vec<(PathBuf, ServoLog)>> {
    paths.iter().map(|p| Ok((p.clone(), ServoLog::read(p)?))).collect()
}

/// The logs on a scenario's `dt` grid.
fn grid_logs(logs: &[(PathBuf, ServoLog)], dt: f64) -> Result<Vec<FitLog>> {
    logs.iter()
        .map(|(p, log)| {
            let l = FitLog::new(p.display().to_string(), log, dt);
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

/// One scenario of `--scenario`, checked, with the logs on its grid.
struct Kind {
    /// The file as given.
    path: PathBuf,
    /// Its file stem (the folder of its outputs when there are several kinds).
    stem: String,
    sc: ServoScenario,
    train: Vec<FitLog>,
    held_out: Vec<FitLog>,
}

/// Reads and checks a scenario: parsed, buildable, with a valid `[fit]` table.
fn read_scenario(scenario: &Path) -> Result<(ServoScenario, f64)> {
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
    Ok((sc, dt))
}

/// What one kind's fit gave: its `fit.json` and the fitted scenario.
struct Fitted {
    summary: Value,
    scenario: ServoScenario,
    free: usize,
}

/// Runs the `fit` command: one kind per `--scenario` (module docs).
/// `seed` (`--seed`), when given, replaces every scenario's `[fit] seed`.
pub fn fit_cmd(
    logs: &[PathBuf],
    scenarios: &[PathBuf],
    out: &Path,
    validate: &[PathBuf],
    seed: Option<u64>,
) -> Result<ExitCode> {
    if logs.is_empty() {
        bail!("no log to fit on: give at least one LOG");
    }
    if scenarios.is_empty() {
        bail!("no scenario: give --scenario FILE (once per model kind)");
    }
    // Everything is checked before anything is written: the scenarios, their stems, the logs.
    let mut checked: Vec<(PathBuf, String, (ServoScenario, f64))> = Vec::with_capacity(scenarios.len());
    for p in scenarios {
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        if scenarios.len() > 1 {
            if stem.is_empty() || stem.starts_with('.') {
                bail!("--scenario {}: no file stem to name its output folder DIR/STEM/", p.display());
            }
            if ["kinds.json", "report.html", stream::MANIFEST].contains(&stem.as_str()) || stem.ends_with(".svg") {
                bail!(
                    "--scenario {}: its file stem `{stem}` would name a folder DIR/{stem}/ where dzlab writes a file of that name; rename it",
                    p.display()
                );
            }
            if let Some((q, _, _)) = checked.iter().find(|c| c.1 == stem) {
                bail!(
                    "--scenario {} and --scenario {}: the same file stem `{stem}` (each kind's outputs go into DIR/{stem}/); rename one",
                    q.display(),
                    p.display()
                );
            }
        }
        let (mut sc, dt) = read_scenario(p)?;
        if let (Some(seed), Some(f)) = (seed, sc.fit.as_mut()) {
            f.seed = seed;
        }
        checked.push((p.clone(), stem, (sc, dt)));
    }
    let train_logs = load_logs(logs)?;
    let held_out_logs = load_logs(validate)?;
    let mut kinds = Vec::with_capacity(checked.len());
    for (path, stem, (sc, dt)) in checked {
        let train = grid_logs(&train_logs, dt)?;
        let held_out = grid_logs(&held_out_logs, dt)?;
        kinds.push(Kind { path, stem, sc, train, held_out });
    }
    let od = stream::OutDir::begin(out)?;
    if let [kind] = kinds.as_slice() {
        let f = fit_one(kind, out)?;
        od.finish(true)?;
        print_fit("", kind, &f);
        return Ok(ExitCode::SUCCESS);
    }
    let t0 = Instant::now();
    html::start(out)?;
    let mut fitted = Vec::with_capacity(kinds.len());
    for kind in &kinds {
        let f = fit_one(kind, &out.join(&kind.stem))?;
        print_fit(&format!("{}: ", kind.stem), kind, &f);
        fitted.push(f);
    }
    let summary = kinds_json(&kinds, &fitted, t0.elapsed().as_secs_f64());
    stream::write_atomic(out.join("kinds.json"), serde_json::to_string_pretty(&summary)? + "\n")?;
    kinds_page(out, &kinds, &fitted, &summary)?;
    od.finish(true)?;
    print_kinds(&summary);
    Ok(ExitCode::SUCCESS)
}

/// The line `fit` prints for one kind (`prefix` names it when there are several).
fn print_fit(prefix: &str, kind: &Kind, f: &Fitted) {
    let s = &f.summary;
    let num = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    println!(
        "{prefix}fit {} ({} free, {} logs): mean MAE {:.2} mrad (start {:.2}) in {:.2} s",
        kind.sc.fitted_kind(),
        f.free,
        kind.train.len(),
        num(&s["mean_mae_rad"]) * 1e3,
        num(&s["start_mean_mae_rad"]) * 1e3,
        num(&s["timing"]["fit_s"])
    );
    if let Some(v) = s["validation"].get("mean_mae_rad").and_then(Value::as_f64) {
        println!("{prefix}held out ({} logs): mean MAE {:.2} mrad", kind.held_out.len(), v * 1e3);
    }
}

/// Fits one kind and writes its outputs into `out` (`scenario.toml`, `fit.json`, the overlays and
/// `report.html`; module docs).
fn fit_one(kind: &Kind, out: &Path) -> Result<Fitted> {
    let Kind { path: scenario, sc, train, held_out, .. } = kind;
    let file = scenario.display();
    let spec = sc.fit.clone().context("no [fit] table")?;
    let since = html::start(out)?;
    let r = fit(sc, train).map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    let validation = if held_out.is_empty() {
        Value::Null
    } else {
        let m = maes(&r.scenario, held_out).map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
        json!({"logs": per_log(held_out, &m), "mean_mae_rad": mean(&m)})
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
            "held_out": per_log(train, &l.held_out_mae),
            "mean_held_out_mae_rad": mean(&l.held_out_mae),
        }),
        None => Value::Null,
    };
    let mut summary = json!({
        "scenario": scenario.display().to_string(),
        "friction_kind": sc.fitted_kind(),
        "supply": match sc.firmware.supply { SupplySpec::Nominal => "nominal", SupplySpec::InputVolts => "input_volts" },
        "seed": spec.seed,
        "population": r.population,
        "generations_run": r.generations,
        "evaluations": r.evaluations,
        "start": match spec.start { FitStart::Scenario => "scenario", FitStart::LeastSquares => "least_squares" },
        "start_mean_mae_rad": r.start_mean_mae,
        "least_squares": least_squares,
        "parameters": parameters,
        "logs": per_log(train, &r.maes),
        "mean_mae_rad": r.mean_mae,
        "leave_one_out": leave_one_out,
        "validation": validation,
        "timing": {
            "fit_s": r.fit_wall_s,
            "leave_one_out_s": r.leave_one_out.as_ref().map(|l| l.wall_s),
            "threads": rayon::current_num_threads(),
        },
    });
    if spec.objective != FitObjective::Replay {
        // Only with a windows objective: the replay objective's fit.json stays as it was.
        summary["objective"] = json!({
            "kind": match spec.objective {
                FitObjective::Windows => "windows",
                _ => "windows_then_replay",
            },
            "window_s": spec.window,
            "window_speed": match spec.window_speed.unwrap_or_default() {
                WindowSpeedSpec::Log => "log",
                WindowSpeedSpec::Difference => "difference",
            },
            "windows_mean_rad": r.windows_mean,
            "refine_generations_run": r.refine.map(|(g, _)| g),
            "refine_kept": r.refine.map(|(_, k)| k),
        });
    }
    let toml = r.scenario.to_toml().context("cannot write the fitted scenario as TOML")?;
    let header = format!(
        "# Fitted by `dzlab fit` from {file} on {} logs (seed {}): mean replay MAE {:.6} rad.\n# See fit.json beside it.\n",
        train.len(),
        spec.seed,
        r.mean_mae
    );
    stream::write_atomic(out.join("scenario.toml"), header + &toml)?;
    stream::write_atomic(out.join("fit.json"), serde_json::to_string_pretty(&summary)? + "\n")?;
    fit_page(out, &file.to_string(), &summary, &r.scenario, train, held_out, since)?;
    Ok(Fitted { summary, scenario: r.scenario, free: r.free.len() })
}

/// `kinds.json` (module docs).
fn kinds_json(kinds: &[Kind], fitted: &[Fitted], wall_s: f64) -> Value {
    let names = |logs: &[FitLog]| logs.iter().map(|l| l.name.clone()).collect::<Vec<_>>();
    let rows: Vec<Value> = kinds
        .iter()
        .zip(fitted)
        .map(|(k, f)| {
            let s = &f.summary;
            let free: Vec<&Value> =
                s["parameters"].as_array().map(|p| p.iter().map(|p| &p["name"]).collect()).unwrap_or_default();
            json!({
                "kind": k.stem,
                "scenario": k.path.display().to_string(),
                "dir": k.stem,
                "friction_kind": s["friction_kind"],
                "supply": s["supply"],
                "free_parameters": free,
                "train_mean_mae_rad": s["mean_mae_rad"],
                "leave_one_out_mean_mae_rad": s["leave_one_out"].get("mean_held_out_mae_rad").unwrap_or(&Value::Null),
                "validation_mean_mae_rad": s["validation"].get("mean_mae_rad").unwrap_or(&Value::Null),
                "logs": s["logs"],
                "leave_one_out": s["leave_one_out"].get("held_out").unwrap_or(&Value::Null),
                "validation": s["validation"].get("logs").unwrap_or(&Value::Null),
                "timing": {"fit_s": s["timing"]["fit_s"], "leave_one_out_s": s["timing"]["leave_one_out_s"]},
            })
        })
        .collect();
    json!({
        "train_logs": names(&kinds[0].train),
        "validation_logs": names(&kinds[0].held_out),
        "best_validation": best(&rows, "validation_mean_mae_rad"),
        "best_leave_one_out": best(&rows, "leave_one_out_mean_mae_rad"),
        "kinds": rows,
        "timing": {"wall_s": wall_s, "threads": rayon::current_num_threads()},
    })
}

/// The kind with the lowest `key` (the first of equals), or null when none has one.
fn best(rows: &[Value], key: &str) -> Value {
    let mut found: Option<(f64, &Value)> = None;
    for r in rows {
        if let Some(v) = r[key].as_f64()
            && found.is_none_or(|(b, _)| v < b)
        {
            found = Some((v, &r["kind"]));
        }
    }
    found.map_or(Value::Null, |(_, k)| k.clone())
}

/// The side-by-side table `fit` prints with several kinds.
fn print_kinds(summary: &Value) {
    let mrad = |v: &Value| v.as_f64().map_or_else(|| "—".to_string(), |v| format!("{:.1}", v * 1e3));
    let empty = Vec::new();
    let rows = summary["kinds"].as_array().unwrap_or(&empty);
    let w = rows.iter().filter_map(|r| r["kind"].as_str()).map(str::len).max().unwrap_or(4).max(4);
    println!("\nmean MAE [mrad] by model kind:");
    println!(
        "  {:<w$}  {:>5}  {:>7}  {:>13}  {:>8}  {:>7}",
        "kind", "free", "train", "leave-one-out", "held out", "fit [s]"
    );
    for r in rows {
        let kind = r["kind"].as_str().unwrap_or("");
        let mark = if summary["best_validation"].as_str() == Some(kind) { "  best held out" } else { "" };
        println!(
            "  {kind:<w$}  {:>5}  {:>7}  {:>13}  {:>8}  {:>7.2}{mark}",
            r["free_parameters"].as_array().map_or(0, Vec::len),
            mrad(&r["train_mean_mae_rad"]),
            mrad(&r["leave_one_out_mean_mae_rad"]),
            mrad(&r["validation_mean_mae_rad"]),
            r["timing"]["fit_s"].as_f64().unwrap_or(f64::NAN),
        );
    }
}

/// `DIR/report.html` of several kinds and its overlays (module docs).
fn kinds_page(out: &Path, kinds: &[Kind], fitted: &[Fitted], summary: &Value) -> Result<()> {
    // One overlay per held-out log (per training log without --validate): measured, every kind.
    let (set, n) = if kinds[0].held_out.is_empty() {
        ("train", kinds[0].train.len())
    } else {
        ("validation", kinds[0].held_out.len())
    };
    let models = kinds
        .iter()
        .zip(fitted)
        .map(|(k, f)| {
            f.scenario
                .build()
                .map(|(m, _)| m)
                .map_err(|e| anyhow::anyhow!("{}: the fitted scenario: {e}", k.path.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut files = Vec::with_capacity(n);
    for i in 0..n {
        let mut series: Vec<Series> = Vec::with_capacity(kinds.len() + 1);
        let mut name = String::new();
        for (j, (k, model)) in kinds.iter().zip(&models).enumerate() {
            let l = if set == "train" { &k.train[i] } else { &k.held_out[i] };
            let tr: ReplayTrace = replay(model, &l.bench, l.kp, l.vin, &l.grid);
            if j == 0 {
                name = crate::replay::log_name(Path::new(&l.name));
                series.push(("measured q".into(), crate::replay::pairs(&tr.t, &tr.q_log)));
            }
            series.push((format!("{} ({:.1} mrad)", k.stem, tr.mae() * 1e3), crate::replay::pairs(&tr.t, &tr.q_sim)));
        }
        let path = out.join(format!("{set}_{name}.svg"));
        chart(
            &path,
            &format!("{set}: {name}, measured vs each kind's replay"),
            "t [s]",
            "angle [rad]",
            &series,
            false,
        )?;
        files.push(path);
    }
    let mrad = |v: &Value| v.as_f64().map_or_else(String::new, |v| format!("{:.1}", v * 1e3));
    let empty = Vec::new();
    let rows_json = summary["kinds"].as_array().unwrap_or(&empty);
    let mut page = Page::new(
        "dzlab fit: model kinds side by side",
        &format!("{} kinds, {} training logs, {} held out", kinds.len(), kinds[0].train.len(), kinds[0].held_out.len()),
    );
    page.section("kinds", "Model kinds");
    let best = summary["best_validation"].as_str();
    let mut marked = None;
    let rows: Vec<Vec<String>> = rows_json
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let kind = r["kind"].as_str().unwrap_or("").to_string();
            let kind = if best == Some(kind.as_str()) {
                marked = Some(i);
                format!("{kind} (best held out)")
            } else {
                kind
            };
            vec![
                kind,
                r["scenario"].as_str().unwrap_or("").to_string(),
                r["friction_kind"].as_str().unwrap_or("").to_string(),
                mrad(&r["train_mean_mae_rad"]),
                mrad(&r["leave_one_out_mean_mae_rad"]),
                mrad(&r["validation_mean_mae_rad"]),
                r["free_parameters"].as_array().map_or(0, Vec::len).to_string(),
                r["timing"]["fit_s"].as_f64().map_or_else(String::new, |v| format!("{v:.2}")),
                r["timing"]["leave_one_out_s"].as_f64().map_or_else(String::new, |v| format!("{v:.2}")),
            ]
        })
        .collect();
    let header = [
        "kind",
        "scenario",
        "friction",
        "train MAE [mrad]",
        "leave-one-log-out MAE [mrad]",
        "held-out MAE [mrad]",
        "free parameters",
        "fit [s]",
        "leave-one-out refits [s]",
    ]
    .map(String::from);
    page.table_marked("fit-kinds", &header, &rows, marked);
    page.para("Mean over the logs of the closed-loop replay position MAE. Leave-one-log-out: each training log under the refit that left it out.");
    page.heading("Each kind's own page");
    let links: Vec<(String, String)> = kinds
        .iter()
        .map(|k| (format!("{}/report.html", k.stem), format!("{}: {}", k.stem, k.path.display())))
        .collect();
    page.links(&links);
    page.section(
        "plots",
        if set == "train" {
            "Measured vs each kind's replay, per training log"
        } else {
            "Measured vs each kind's replay, per held-out log"
        },
    );
    page.figures(out, &files, "kinds")?;
    page.section("logs", "MAE per log and kind");
    let mut header = vec!["log".to_string(), "set".to_string()];
    header.extend(kinds.iter().map(|k| format!("{} [mrad]", k.stem)));
    let mut rows = Vec::new();
    for (set, key) in [("train", "logs"), ("left out of the fit", "leave_one_out"), ("validation", "validation")] {
        let Some(first) = rows_json.first().and_then(|r| r[key].as_array()) else { continue };
        for (i, l) in first.iter().enumerate() {
            let mut row = vec![crate::replay::log_name(Path::new(l["log"].as_str().unwrap_or(""))), set.to_string()];
            row.extend(rows_json.iter().map(|r| mrad(&r[key][i]["mae_rad"])));
            rows.push(row);
        }
    }
    page.table("fit-kind-logs", &header, &rows);
    page.section("details", "kinds.json");
    page.folded_text("kinds.json", &serde_json::to_string_pretty(summary)?);
    page.write(out)?;
    Ok(())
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
