//! # `dzlab sweep`: one scenario over a grid of parameter values
//!
//! The Cartesian product of every `--vary KEY=V1,V2,…` (each value is TOML, as for `--set`; the
//! first `--vary` changes slowest), applied on top of the file and its `--set` overrides. Every
//! combination is validated before anything runs (a bad value names the file, the field and the
//! allowed range, with the combination); then the runs go in parallel (rayon), each exactly the run
//! `dzlab run FILE --set …` would make, and the results are written in grid order: `sweep.csv`
//! (one row per run: the varied values, the termination and the SPEC metrics per joint),
//! `sweep.json` (the same with the full metrics) and, with `--traces`, every run's folder as
//! `dzlab run` writes it (`run_0000/`, …). A run that stops early is a result, reported in its row.

use crate::{execute, load, write_run};
use anyhow::{Context, Result, bail};
use dzlab_sim::metrics::RunMetrics;
use rayon::prelude::*;
use std::path::Path;
use std::process::ExitCode;

/// Most runs one sweep may ask for.
const MAX_RUNS: usize = 100_000;

/// Splits `KEY=V1,V2,…` into the key and its values (commas inside `[…]`, `{…}` or quotes belong
/// to a value).
fn parse_vary(spec: &str) -> Result<(String, Vec<String>)> {
    let Some((key, list)) = spec.split_once('=') else {
        bail!("--vary {spec}: expected KEY=V1,V2,... (e.g. controller.estimator.k1=0.0001,0.001)");
    };
    let (mut values, mut cur, mut depth, mut quoted) = (Vec::new(), String::new(), 0i32, false);
    for ch in list.chars() {
        match ch {
            '"' => quoted = !quoted,
            '[' | '{' if !quoted => depth += 1,
            ']' | '}' if !quoted => depth -= 1,
            ',' if !quoted && depth == 0 => {
                values.push(std::mem::take(&mut cur).trim().to_string());
                continue;
            }
            _ => {}
        }
        cur.push(ch);
    }
    values.push(cur.trim().to_string());
    if key.trim().is_empty() || values.iter().any(String::is_empty) {
        bail!("--vary {spec}: expected KEY=V1,V2,... with no empty value");
    }
    Ok((key.trim().to_string(), values))
}

/// Every combination, first key slowest.
fn grid(axes: &[(String, Vec<String>)]) -> Vec<Vec<String>> {
    let mut combos = vec![Vec::new()];
    for (_, values) in axes {
        combos = combos
            .into_iter()
            .flat_map(|c| {
                values.iter().map(move |v| {
                    let mut next = c.clone();
                    next.push(v.clone());
                    next
                })
            })
            .collect();
    }
    combos
}

/// `dzlab sweep FILE --out DIR [--set …] --vary KEY=V1,V2,… [--vary …] [--traces]`.
pub fn sweep(path: &Path, out: &Path, set: &[String], vary: &[String], traces: bool) -> Result<ExitCode> {
    if crate::teleop_cli::is_teleop(path) || dzlab_sim::scenario_ac::is_ac_file(path) {
        bail!(
            "{}: sweep runs the single-arm scenarios of `dzlab run` (study A kinds); not this file's kind",
            path.display()
        );
    }
    let axes = vary.iter().map(|s| parse_vary(s)).collect::<Result<Vec<_>>>()?;
    let runs: usize = axes.iter().map(|(_, v)| v.len()).product();
    if runs > MAX_RUNS {
        bail!("the grid has {runs} runs; at most {MAX_RUNS}");
    }
    let combos = grid(&axes);
    let file = path.display().to_string();
    // Validate every combination before running any.
    let scenarios = combos
        .iter()
        .map(|combo| {
            let mut sets = set.to_vec();
            sets.extend(axes.iter().zip(combo).map(|((k, _), v)| format!("{k}={v}")));
            let sc = load(path, &sets)?;
            sc.build_arm(&file).map_err(|e| anyhow::anyhow!("{e}"))?;
            Ok(sc)
        })
        .zip(&combos)
        .map(|(r, combo): (Result<_>, _)| r.with_context(|| format!("in the combination {}", describe(&axes, combo))))
        .collect::<Result<Vec<_>>>()?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let metrics: Vec<RunMetrics> = scenarios
        .into_par_iter()
        .enumerate()
        .map(|(i, sc)| {
            let f = execute(sc, &file)?;
            if traces {
                write_run(&out.join(format!("run_{i:04}")), &f)?;
            }
            Ok(f.metrics)
        })
        .collect::<Result<Vec<_>>>()?;
    write_csv(&out.join("sweep.csv"), &axes, &combos, &metrics)?;
    let json: Vec<serde_json::Value> = combos
        .iter()
        .zip(&metrics)
        .map(|(combo, m)| {
            let values: serde_json::Map<String, serde_json::Value> =
                axes.iter().zip(combo).map(|((k, _), v)| (k.clone(), serde_json::Value::String(v.clone()))).collect();
            serde_json::json!({ "values": values, "metrics": m })
        })
        .collect();
    std::fs::write(out.join("sweep.json"), serde_json::to_string_pretty(&json)? + "\n")?;
    print_summary(&axes, &combos, &metrics);
    let stopped = metrics.iter().filter(|m| m.termination != "completed").count();
    if stopped > 0 {
        println!("{stopped} of {} runs stopped early (see the termination column)", metrics.len());
    }
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

fn describe(axes: &[(String, Vec<String>)], combo: &[String]) -> String {
    axes.iter().zip(combo).map(|((k, _), v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
}

/// Per-joint metric columns of `sweep.csv`, in this order.
const METRICS: [&str; 6] =
    ["convergence_time_s", "steady_state_max_abs_error", "rms_error", "max_abs_error", "control_energy", "chattering"];

fn write_csv(
    path: &Path,
    axes: &[(String, Vec<String>)],
    combos: &[Vec<String>],
    metrics: &[RunMetrics],
) -> Result<()> {
    let mut w = csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut header = vec!["run".to_string()];
    header.extend(axes.iter().map(|(k, _)| k.clone()));
    header.push("termination".into());
    let joints = metrics.iter().map(|m| m.joints.len()).max().unwrap_or(0);
    for j in 1..=joints {
        header.extend(METRICS.iter().map(|m| format!("{m}_{j}")));
    }
    w.write_record(&header)?;
    for (i, (combo, m)) in combos.iter().zip(metrics).enumerate() {
        let mut row = vec![i.to_string()];
        row.extend(combo.iter().cloned());
        row.push(m.termination.clone());
        for jm in &m.joints {
            let conv = jm.convergence_time_s.map_or(String::new(), |t| t.to_string());
            row.push(conv);
            for x in [jm.steady_state_max_abs_error, jm.rms_error, jm.max_abs_error, jm.control_energy, jm.chattering] {
                row.push(x.to_string());
            }
        }
        w.write_record(&row)?;
    }
    w.flush()?;
    Ok(())
}

fn print_summary(axes: &[(String, Vec<String>)], combos: &[Vec<String>], metrics: &[RunMetrics]) {
    println!("{:>5}  {:<50} {:>12} {:>12} {:>12}", "run", "values", "ss_err_1", "rms_1", "termination");
    for (i, (combo, m)) in combos.iter().zip(metrics).enumerate() {
        let j1 = &m.joints[0];
        println!(
            "{i:>5}  {:<50} {:>12.5} {:>12.5} {:>12}",
            describe(axes, combo),
            j1.steady_state_max_abs_error,
            j1.rms_error,
            m.termination
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vary_splits_at_top_level_commas_only() {
        let (k, v) = parse_vary("controller.sliding.ks=[1.0,2.0], [3.0, 4.0],\"a,b\"").unwrap();
        assert_eq!(k, "controller.sliding.ks");
        assert_eq!(v, ["[1.0,2.0]", "[3.0, 4.0]", "\"a,b\""]);
        assert!(parse_vary("no_equals").is_err());
        assert!(parse_vary("k=1,,2").is_err());
    }

    #[test]
    fn grid_is_the_product_first_key_slowest() {
        let axes = vec![
            ("a".to_string(), vec!["1".into(), "2".into()]),
            ("b".to_string(), vec!["x".into(), "y".into(), "z".into()]),
        ];
        let g = grid(&axes);
        assert_eq!(g.len(), 6);
        assert_eq!(g[0], ["1", "x"]);
        assert_eq!(g[2], ["1", "z"]);
        assert_eq!(g[3], ["2", "x"]);
    }
}
