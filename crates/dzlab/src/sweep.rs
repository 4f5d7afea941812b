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

use crate::any::{AnyRun, prepare};
use anyhow::{Context, Result, bail};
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

/// `dzlab sweep FILE --out DIR [--set …] --vary KEY=V1,V2,… [--vary …] [--traces]`, for every
/// scenario kind (arm, actor–critic, teleoperation).
pub fn sweep(path: &Path, out: &Path, set: &[String], vary: &[String], traces: bool) -> Result<ExitCode> {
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
            prepare(path, &sets).with_context(|| format!("in the combination {}", describe(&axes, combo)))
        })
        .collect::<Result<Vec<_>>>()?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let results: Vec<AnyRun> = scenarios
        .into_par_iter()
        .enumerate()
        .map(|(i, sc)| {
            let r = sc.run(&file)?;
            if traces {
                r.write(&out.join(format!("run_{i:04}")))?;
            }
            Ok(r)
        })
        .collect::<Result<Vec<_>>>()?;
    write_csv(&out.join("sweep.csv"), &axes, &combos, &results)?;
    let json = combos
        .iter()
        .zip(&results)
        .map(|(combo, r)| {
            let values: serde_json::Map<String, serde_json::Value> =
                axes.iter().zip(combo).map(|((k, _), v)| (k.clone(), serde_json::Value::String(v.clone()))).collect();
            Ok(serde_json::json!({ "values": values, "metrics": r.metrics_json()? }))
        })
        .collect::<Result<Vec<_>>>()?;
    std::fs::write(out.join("sweep.json"), serde_json::to_string_pretty(&json)? + "\n")?;
    print_summary(&axes, &combos, &results);
    let stopped = results.iter().filter(|r| r.termination().kind() != "completed").count();
    if stopped > 0 {
        println!("{stopped} of {} runs stopped early (see the termination column)", results.len());
    }
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

fn describe(axes: &[(String, Vec<String>)], combo: &[String]) -> String {
    axes.iter().zip(combo).map(|((k, _), v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
}

/// One row per run: the values, the termination, then the kind's summary columns (for arm and
/// actor–critic runs the SPEC metrics per joint; a column some run lacks is left empty).
fn write_csv(path: &Path, axes: &[(String, Vec<String>)], combos: &[Vec<String>], results: &[AnyRun]) -> Result<()> {
    let rows: Vec<Vec<(String, String)>> = results.iter().map(AnyRun::summary_columns).collect();
    let mut names: Vec<String> = Vec::new();
    for row in &rows {
        for (k, _) in row {
            if !names.contains(k) {
                names.push(k.clone());
            }
        }
    }
    let mut w = csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut header = vec!["run".to_string()];
    header.extend(axes.iter().map(|(k, _)| k.clone()));
    header.push("termination".into());
    header.extend(names.iter().cloned());
    w.write_record(&header)?;
    for (i, ((combo, r), cols)) in combos.iter().zip(results).zip(&rows).enumerate() {
        let mut row = vec![i.to_string()];
        row.extend(combo.iter().cloned());
        row.push(r.termination().kind().to_string());
        for n in &names {
            row.push(cols.iter().find(|(k, _)| k == n).map_or(String::new(), |(_, v)| v.clone()));
        }
        w.write_record(&row)?;
    }
    w.flush()?;
    Ok(())
}

fn print_summary(axes: &[(String, Vec<String>)], combos: &[Vec<String>], results: &[AnyRun]) {
    for (i, (combo, r)) in combos.iter().zip(results).enumerate() {
        let cols = r.summary_columns();
        let shown: Vec<String> = match r.run_metrics() {
            Some(m) => {
                let j1 = &m.joints[0];
                vec![format!("ss_err_1 {:.5}", j1.steady_state_max_abs_error), format!("rms_1 {:.5}", j1.rms_error)]
            }
            None => cols.iter().take(2).map(|(k, v)| format!("{k} {v:.8}")).collect(),
        };
        println!("{i:>5}  {:<50} {}  {}", describe(axes, combo), shown.join("  "), r.termination().kind());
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
