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

use crate::StreamOptions;
use crate::any::{AnyRun, Prepared, prepare_text, scenario_text};
use crate::stream::Journal;
use anyhow::{Context, Result, bail};
use dzlab_sim::Termination;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;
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

/// One run of a sweep, as its row of sweep.csv and its entry of sweep.json hold it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridRow {
    /// Index in the grid.
    pub run: usize,
    /// The varied values (TOML, as given), in axis order.
    pub values: Vec<String>,
    /// Why it stopped.
    pub termination: String,
    /// The kind's summary columns, as written in the CSV.
    pub summary: Vec<(String, String)>,
    /// metrics.json of the run.
    pub metrics: serde_json::Value,
}

impl GridRow {
    fn of(run: usize, values: &[String], r: &AnyRun) -> Result<Self> {
        Ok(Self {
            run,
            values: values.to_vec(),
            termination: r.termination().kind().to_string(),
            summary: r.summary_columns(),
            metrics: r.metrics_json()?,
        })
    }
}

/// A finished sweep (runs `first .. first + rows.len()` of the grid). Sweeps of consecutive
/// ranges of one grid [`merge`](Grid::merge) into the sweep of the whole range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// The axes: key and values.
    pub axes: Vec<(String, Vec<String>)>,
    /// One row per run, in grid order.
    pub rows: Vec<GridRow>,
}

/// The number of runs of the grid of `vary` (`KEY=V1,V2,...` each).
pub fn size(vary: &[String]) -> Result<usize> {
    vary.iter().map(|s| parse_vary(s).map(|(_, v)| v.len())).product()
}

/// The validated runs of a grid: the axes, and per combination its values and prepared scenario.
pub struct Plan {
    /// The axes: key and values.
    pub axes: Vec<(String, Vec<String>)>,
    /// Per combination (grid order): the values and the prepared scenario.
    pub runs: Vec<(Vec<String>, Prepared)>,
}

/// Parses every `--vary`, and loads and validates the combinations `range` (all by default) of
/// the grid on top of the scenario at `path` with text `text` and the overrides `set`: a bad
/// value names the file, the field and the allowed range, with the combination.
pub fn plan(path: &Path, text: &str, set: &[String], vary: &[String], range: Option<Range<usize>>) -> Result<Plan> {
    let axes = vary.iter().map(|s| parse_vary(s)).collect::<Result<Vec<_>>>()?;
    let runs: usize = axes.iter().map(|(_, v)| v.len()).product();
    if runs > MAX_RUNS {
        bail!("the grid has {runs} runs; at most {MAX_RUNS}");
    }
    let range = range.unwrap_or(0..runs);
    if range.start > range.end || range.end > runs {
        bail!("runs {}..{}: the grid has {runs} runs", range.start, range.end);
    }
    let combos = grid(&axes);
    let runs = combos[range]
        .iter()
        .map(|combo| {
            let mut sets = set.to_vec();
            sets.extend(axes.iter().zip(combo).map(|((k, _), v)| format!("{k}={v}")));
            let p = prepare_text(path, text, &sets)
                .with_context(|| format!("in the combination {}", describe(&axes, combo)))?;
            Ok((combo.clone(), p))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Plan { axes, runs })
}

/// Runs a plan in parallel (`first` is the grid index of its first run; `file` names the
/// scenario in messages; with `traces`, each run's folder is written into it as `run_NNNN/`).
/// Arm runs are streamed ([`Prepared::run_to`]): the returned runs hold no trace.
pub fn run_plan(plan: Plan, first: usize, file: &str, traces: Option<&Path>) -> Result<(Grid, Vec<AnyRun>)> {
    let opts = StreamOptions { max_output_gb: None, plot_rows: false, progress: false };
    let results: Vec<(GridRow, AnyRun)> = plan
        .runs
        .into_par_iter()
        .enumerate()
        .map(|(i, (values, sc))| {
            let dir = traces.map(|out| out.join(run_dir(first + i)));
            let r = sc.run_to(file, dir.as_deref(), &opts)?;
            Ok((GridRow::of(first + i, &values, &r)?, r))
        })
        .collect::<Result<Vec<_>>>()?;
    let (rows, runs) = results.into_iter().unzip();
    Ok((Grid { axes: plan.axes, rows }, runs))
}

/// The folder of run `i` under a sweep's output folder.
fn run_dir(i: usize) -> String {
    format!("run_{i:04}")
}

impl Grid {
    /// sweep.csv's records, the header first (the cells exactly as written).
    pub fn csv_records(&self) -> Vec<Vec<String>> {
        let mut names: Vec<String> = Vec::new();
        for row in &self.rows {
            for (k, _) in &row.summary {
                if !names.contains(k) {
                    names.push(k.clone());
                }
            }
        }
        let mut header = vec!["run".to_string()];
        header.extend(self.axes.iter().map(|(k, _)| k.clone()));
        header.push("termination".into());
        header.extend(names.iter().cloned());
        let mut out = vec![header];
        for r in &self.rows {
            let mut row = vec![r.run.to_string()];
            row.extend(r.values.iter().cloned());
            row.push(r.termination.clone());
            for n in &names {
                row.push(r.summary.iter().find(|(k, _)| k == n).map_or(String::new(), |(_, v)| v.clone()));
            }
            out.push(row);
        }
        out
    }

    /// sweep.json's content.
    pub fn json(&self) -> serde_json::Value {
        let rows = self
            .rows
            .iter()
            .map(|r| {
                let values: serde_json::Map<String, serde_json::Value> = self
                    .axes
                    .iter()
                    .zip(&r.values)
                    .map(|((k, _), v)| (k.clone(), serde_json::Value::String(v.clone())))
                    .collect();
                serde_json::json!({ "values": values, "metrics": r.metrics })
            })
            .collect();
        serde_json::Value::Array(rows)
    }

    /// Joins sweeps of consecutive run ranges of one grid (in any order) into the sweep of the
    /// whole range.
    pub fn merge(mut parts: Vec<Grid>) -> Result<Grid> {
        parts.retain(|p| !p.rows.is_empty());
        parts.sort_by_key(|p| p.rows[0].run);
        let mut it = parts.into_iter();
        let Some(mut all) = it.next() else { bail!("no sweeps to merge") };
        for p in it {
            if p.axes != all.axes {
                bail!("cannot merge sweeps of different grids");
            }
            let next = all.rows.last().map_or(0, |r| r.run + 1);
            if p.rows[0].run != next {
                bail!(
                    "cannot merge runs from {} after run {}: the ranges must be consecutive",
                    p.rows[0].run,
                    next - 1
                );
            }
            all.rows.extend(p.rows);
        }
        Ok(all)
    }
}

/// Options of `dzlab sweep`.
#[derive(Debug, Clone, Copy)]
pub struct SweepOptions {
    /// Also write every run's folder (`run_NNNN/`).
    pub traces: bool,
    /// Continue the interrupted sweep in the output folder (its journal).
    pub resume: bool,
    /// With `traces`: the limit on the estimated traces in all \[GB\].
    pub max_output_gb: f64,
}

/// The journal of a sweep in progress: a first line with the sweep's identity, then one
/// [`GridRow`] (JSON) per finished run, in the order they finished.
pub const JOURNAL: &str = "sweep.journal.jsonl";

/// Whether the sweep in a folder is complete: `{"complete": …, "finished": …, "total": …}`.
pub const STATUS: &str = "sweep.status.json";

/// `dzlab sweep FILE --out DIR [--set …] --vary KEY=V1,V2,… [--vary …] [--traces] [--resume]`,
/// for every scenario kind (arm, actor–critic, teleoperation). Each finished run is appended to
/// the journal (`sweep.journal.jsonl`) as it completes; SIGINT/SIGTERM stop the runs in progress
/// at their next control sample and start no more: `sweep.csv`/`sweep.json` then hold every
/// finished run, `sweep.status.json` says `"complete": false`, and the same command with
/// `--resume` runs the missing grid points only. The files of a completed sweep are in grid
/// order and the same, resumed or not.
pub fn sweep(path: &Path, out: &Path, set: &[String], vary: &[String], opts: &SweepOptions) -> Result<ExitCode> {
    let file = path.display().to_string();
    let axes = vary.iter().map(|s| parse_vary(s)).collect::<Result<Vec<_>>>()?;
    let runs: usize = axes.iter().map(|(_, v)| v.len()).product();
    if runs > MAX_RUNS {
        bail!("the grid has {runs} runs; at most {MAX_RUNS}");
    }
    // Validate every combination before running any.
    let text = scenario_text(path)?;
    let plan = plan(path, &text, set, vary, None)?;
    if opts.traces {
        let mut largest = (0, 0, Default::default(), 0.0);
        for (_, p) in &plan.runs {
            let (periods, cols, output) = p.trace_shape(&file)?;
            let bytes = crate::stream::trace_size(periods, cols, &output).2;
            if bytes > largest.3 {
                largest = (periods, cols, output, bytes);
            }
        }
        crate::stream::check_size(&file, largest.0, largest.1, &largest.2, runs, opts.max_output_gb)?;
    }
    let id = serde_json::json!({
        "dzlab_sweep_journal": 1,
        "scenario_fnv1a": format!("{:016x}", crate::stream::fnv1a(text.as_bytes())),
        "set": set,
        "vary": vary,
        "traces": opts.traces,
    });
    let journal_path = out.join(JOURNAL);
    let mut done: Vec<GridRow> = Vec::new();
    let (od, journal) = if opts.resume {
        let (journal, rows) =
            Journal::resume::<GridRow>(&journal_path, &id, "sweep", "scenario file, --set, --vary or --traces")?;
        done = rows.into_iter().filter(|r| r.run < runs).collect();
        done.sort_by_key(|r| r.run);
        done.dedup_by_key(|r| r.run);
        (crate::stream::OutDir::resume(out)?, journal)
    } else {
        let od = crate::stream::OutDir::begin(out)?;
        (od, Journal::create(&journal_path, &id)?)
    };
    let since = crate::html::start(out)?;
    let have: std::collections::BTreeSet<usize> = done.iter().map(|r| r.run).collect();
    let bar = crate::stream::progress::bar(runs as u64, "runs");
    bar.set_position(have.len() as u64);
    let stream_opts = StreamOptions { max_output_gb: None, plot_rows: false, progress: false };
    let todo: Vec<(usize, (Vec<String>, Prepared))> =
        plan.runs.into_iter().enumerate().filter(|(i, _)| !have.contains(i)).collect();
    let new_rows: Vec<GridRow> = todo
        .into_par_iter()
        .filter_map(|(i, (values, sc))| {
            if crate::stream::interrupted() {
                return None;
            }
            let dir = opts.traces.then(|| out.join(run_dir(i)));
            let r = match sc.run_to(&file, dir.as_deref(), &stream_opts) {
                Ok(r) => r,
                Err(e) => return Some(Err(e)),
            };
            if matches!(r.termination(), Termination::Interrupted { .. }) {
                return None;
            }
            let row = match GridRow::of(i, &values, &r) {
                Ok(row) => row,
                Err(e) => return Some(Err(e)),
            };
            if let Err(e) = journal.append(&row) {
                return Some(Err(e));
            }
            bar.inc(1);
            Some(Ok(row))
        })
        .collect::<Result<Vec<_>>>()?;
    bar.finish_and_clear();
    done.extend(new_rows);
    done.sort_by_key(|r| r.run);
    let complete = done.len() == runs;
    let grid = Grid { axes, rows: done };
    write_csv(&out.join("sweep.csv"), &grid.csv_records())?;
    crate::stream::write_atomic(out.join("sweep.json"), serde_json::to_string_pretty(&grid.json())? + "\n")?;
    if complete {
        crate::plots::sweep_plots(out, &grid)?;
    }
    // An interrupted sweep's page lists the finished runs and says how many are missing.
    crate::html::write_sweep(out, &file, &grid, runs, since)?;
    let missing: Vec<usize> = {
        let have: std::collections::BTreeSet<usize> = grid.rows.iter().map(|r| r.run).collect();
        (0..runs).filter(|i| !have.contains(i)).collect()
    };
    let status = serde_json::json!({
        "complete": complete,
        "finished": grid.rows.len(),
        "total": runs,
        "missing": missing,
    });
    crate::stream::write_atomic(out.join(STATUS), serde_json::to_string_pretty(&status)? + "\n")?;
    if complete {
        journal.remove();
    }
    od.finish(complete)?;
    print_summary(&grid);
    let stopped = grid.rows.iter().filter(|r| r.termination != "completed").count();
    if stopped > 0 {
        crate::outln!("{stopped} of {} runs stopped early (see the termination column)", grid.rows.len());
    }
    crate::outln!("wrote {}", out.display());
    crate::stream::print_outputs(out);
    if !complete {
        eprintln!(
            "interrupted: {} of {runs} runs finished (sweep.csv holds them; sweep.status.json says complete: false); continue with the same command and --resume",
            grid.rows.len()
        );
        return Ok(ExitCode::from(crate::stream::EXIT_INTERRUPTED));
    }
    Ok(ExitCode::SUCCESS)
}

fn describe(axes: &[(String, Vec<String>)], combo: &[String]) -> String {
    axes.iter().zip(combo).map(|((k, _), v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
}

/// Writes CSV records.
fn write_csv(path: &Path, records: &[Vec<String>]) -> Result<()> {
    let tmp = crate::stream::temp_path(path);
    let mut w = csv::Writer::from_path(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
    for rec in records {
        w.write_record(rec)?;
    }
    w.flush()?;
    drop(w);
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

fn print_summary(grid: &Grid) {
    for r in &grid.rows {
        let j1 = r.metrics.get("joints").and_then(|j| j.get(0));
        let get = |k: &str| j1.and_then(|j| j.get(k)).and_then(serde_json::Value::as_f64).unwrap_or(f64::NAN);
        let shown: Vec<String> = match j1 {
            Some(_) => vec![
                format!("ss_err_1 {:.5}", get("steady_state_max_abs_error")),
                format!("rms_1 {:.5}", get("rms_error")),
            ],
            None => r.summary.iter().take(2).map(|(k, v)| format!("{k} {}", crate::numfmt::text(v))).collect(),
        };
        crate::outln!("{:>5}  {:<50} {}  {}", r.run, describe(&grid.axes, &r.values), shown.join("  "), r.termination);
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
