//! # `dzlab montecarlo`: one scenario over random parameter draws
//!
//! `dzlab montecarlo FILE --draws N --seed S --out DIR [--start K] [--set …] [--draw KEY=DIST …]
//! [--traces]` runs draws `K .. K+N` of FILE (every scenario kind: arm, actor–critic,
//! teleoperation), each with every distributed key replaced by a value drawn from its
//! distribution, and writes the study's statistics.
//!
//! ## The distributions
//!
//! In the scenario file, a `[montecarlo.draws]` table maps key paths (as for `--set`: `a.b`,
//! `name[i]`, e.g. `actuator[0].dead_zone.d_plus`, `controller.sliding.ks[1]`) to a distribution,
//! written either as a string or as an inline table:
//!
//! ```toml
//! [montecarlo.draws]
//! "plant.m2" = "uniform(1.5, 2.5)"                       # a < b
//! "controller.sliding.ks[1]" = "normal(1.0, 0.1)"        # mu, sigma > 0
//! "actuator[0].dead_zone.d_plus" = "normal(13, 2, 9, 17)" # truncated to [9, 17]
//! "plant.l2" = { dist = "lognormal", mu = 0.0, sigma = 0.05, truncate = [0.9, 1.1] }
//! ```
//!
//! `uniform(a, b)` (finite `a < b`), `normal(mu, sigma)` and `lognormal(mu, sigma)` (`mu`, `sigma`
//! of the underlying normal; finite `mu`, finite `sigma > 0`). A normal or lognormal may be
//! truncated to `[lo, hi]` (`lo < hi`, `lo >= 0` for a lognormal, and the interval must hold at
//! least 0.1 % of the distribution) by two more arguments or `truncate = [lo, hi]`; values
//! outside are redrawn. `--draw KEY=DIST` (the string form) adds or replaces one key (the command
//! line wins over the file). Every key must name a number the scenario has (after `--set`).
//! The `[montecarlo]` table is stripped before the scenario reaches its kind's loader, so `dzlab
//! run`, `sweep` and `compare` take such a file too and ignore the table.
//!
//! ## Seeding
//!
//! Draw `i`'s value of key `k` depends on `(S, i, k)` only: it comes from a ChaCha12 stream
//! ([`rand::rngs::ChaCha12Rng`], a counter-based generator) whose 256-bit key is
//! `S` (8 bytes, little-endian) ‖ FNV-1a-64 of `k` (8 bytes, little-endian) ‖ `"dzlab-montecarlo"`
//! and whose stream number is `i`. The thread count, `--start`, `N`, the order of the keys and the
//! other keys change nothing.
//!
//! ## Invalid draws
//!
//! A malformed distribution (syntax, range, unknown key) stops the study before anything runs,
//! with one line naming the file (or `--draw`), the field and the allowed range. Every draw is then
//! validated (its scenario loaded and checked as `dzlab run` would) before any draw runs; a draw
//! the scenario rejects (e.g. a negative mass, `d_plus < d_minus`) is not fatal: it is a result row
//! with termination `invalid` and the loader's message, counted in the invalid rate. Robustness
//! studies want to know how often a distribution leaves the valid region; truncation is the tool to
//! keep draws inside it. If every draw is invalid the command fails (after writing the files).
//!
//! ## Outputs
//!
//! `montecarlo.csv` (one row per draw: `draw`, the drawn values, `termination`, the kind's summary
//! columns as `sweep.csv` has, `error`), `montecarlo.json` (the same with the full metrics),
//! `summary.json` (per summary column: count, min, 5/25/50/75/95 % quantiles, max, mean, std;
//! the completion / divergence / non-finite rates over the draws that ran and the invalid rate over
//! all draws, and for arm kinds the convergence rate per joint, each with a 95 % Wilson interval),
//! `report.html` with its plots (`hist_<metric>.svg`: a histogram per metric; `failure_<key>.svg`:
//! failure against each drawn value, with the failure rate per bin; and the failed draws, each with
//! the command that reruns it, [`rerun_command`]) and, with `--traces`, each draw's run folder
//! (`draw_000000/`, …).

use crate::any::{AnyRun, Prepared, prepare_text};
use anyhow::{Context, Result, anyhow, bail};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::path::Path;
use std::process::ExitCode;

/// Most draws one invocation may ask for (every row is kept in memory until the files are written;
/// split a larger study with `--start`).
pub const MAX_DRAWS: u64 = 1_000_000;

pub use dzlab_sim::scenario::overrides::draw::{
    ALLOWED, Dist, TABLE, cli_dist, draw_overrides, draw_values, file_dists, merge as merge_dists, stream,
};

/// `Wilson` 95 % interval of `k` successes in `n` trials (`None` for `n = 0`): with `p = k/n` and
/// `z = 1.959964` (the normal's 97.5 % quantile), the bounds are
/// `(p + z²/2n ± z √(p(1-p)/n + z²/4n²)) / (1 + z²/n)` — the score interval of E. B. Wilson,
/// "Probable inference, the law of succession, and statistical inference", J. Amer. Statist.
/// Assoc. 22 (1927) 209–212; see also Brown, Cai & DasGupta, "Interval estimation for a binomial
/// proportion", Statist. Sci. 16 (2001) 101–133, eq. (4). Every rate of summary.json and the
/// failure rate of report.html use this one function.
pub fn wilson(k: u64, n: u64) -> Option<(f64, f64)> {
    if n == 0 {
        return None;
    }
    let z = 1.959_963_984_540_054_f64;
    let (p, n) = (k as f64 / n as f64, n as f64);
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // The bounds are exactly 0 and 1 at k = 0 and k = n (rounding would leave them a hair inside).
    let lo = if k == 0 { 0.0 } else { (centre - half).max(0.0) };
    let hi = if k as f64 == n { 1.0 } else { (centre + half).min(1.0) };
    Some((lo, hi))
}

/// Quantile `p` of sorted values, linear between order statistics (`x[(n-1)p]`, NumPy's default).
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// The quantiles reported, with their names.
const QUANTILES: [(&str, f64); 7] =
    [("min", 0.0), ("p05", 0.05), ("p25", 0.25), ("p50", 0.5), ("p75", 0.75), ("p95", 0.95), ("max", 1.0)];

/// Count, quantiles, mean and sample standard deviation of the finite values (`null` entries when
/// there are none; std `null` below two values).
pub fn stats(values: &[f64]) -> Value {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let mut m = serde_json::Map::new();
    m.insert("count".into(), json!(v.len()));
    m.insert("non_finite".into(), json!(values.len() - v.len()));
    let n = v.len() as f64;
    let mean = (!v.is_empty()).then(|| v.iter().sum::<f64>() / n);
    for (name, p) in QUANTILES {
        m.insert(name.into(), json!((!v.is_empty()).then(|| quantile(&v, p))));
    }
    m.insert("mean".into(), json!(mean));
    let std =
        mean.filter(|_| v.len() >= 2).map(|mu| (v.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    m.insert("std".into(), json!(std));
    Value::Object(m)
}

/// A rate with its Wilson interval.
fn rate(k: u64, n: u64) -> Value {
    let ci = wilson(k, n);
    json!({
        "count": k,
        "of": n,
        "rate": (n > 0).then(|| k as f64 / n as f64),
        "ci95": ci.map(|(a, b)| [a, b]),
    })
}

/// What one draw gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Draw index.
    pub draw: u64,
    /// The drawn values, in the order of the study's distributions (NaN where drawing failed).
    #[serde(with = "f64_bits")]
    pub values: Vec<f64>,
    /// `completed`, `diverged`, `non_finite` or `invalid`.
    pub termination: String,
    /// The loader's message of an invalid draw.
    pub error: Option<String>,
    /// The kind's summary columns (as `sweep.csv` has them), as written in the CSV.
    pub summary: Vec<(String, String)>,
    /// metrics.json of the run (`null` for an invalid draw).
    pub metrics: Value,
    /// Per joint: converged (arm kinds).
    pub converged: Option<Vec<bool>>,
}

mod f64_bits {
    //! Floats as their bit patterns (exact, NaN included) for [`super::Study`]'s serialised form.
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|x| x.to_bits()))
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<u64>::deserialize(d)?.into_iter().map(f64::from_bits).collect())
    }
}

/// A finished Monte Carlo study (draws `start .. start + draws`): everything the files hold.
/// Studies of consecutive draw ranges of one setup [`merge`](Study::merge) into the study of the
/// whole range, equal to it bit for bit (draw `i` depends on `(seed, i, key)` only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Study {
    /// The scenario file as named on the command line.
    pub file: String,
    /// Seed.
    pub seed: u64,
    /// First draw.
    pub start: u64,
    /// Number of draws.
    pub draws: u64,
    /// The `--set` overrides.
    pub set: Vec<String>,
    /// The distributions, in column order.
    pub dists: Vec<(String, Dist)>,
    /// One row per draw, in draw order.
    pub rows: Vec<Row>,
}

/// Runs draws `start .. start + draws` of the scenario at `path` whose text (with its
/// `[montecarlo]` table) is `raw`: what `dzlab montecarlo` computes, without writing or printing.
/// With `out`, the folder is created once every draw is validated and, with `traces`, each
/// draw's run folder is written into it. `batch`: run four draws together where they can share
/// the batched loop ([`McOptions::batch`]; the same bits either way).
#[allow(clippy::too_many_arguments)]
pub fn study(
    path: &Path,
    raw: &str,
    set: &[String],
    draw_specs: &[String],
    draws: u64,
    start: u64,
    seed: u64,
    out: Option<&Path>,
    traces: bool,
    batch: bool,
) -> Result<Study> {
    study_resumed(path, raw, set, draw_specs, draws, start, seed, out, traces, None, Vec::new(), batch)
}

/// [`study`], continuing from the rows `done` of draws already finished (they are not run again)
/// and appending each newly finished draw's row to `journal`.
#[allow(clippy::too_many_arguments)]
fn study_resumed(
    path: &Path,
    raw: &str,
    set: &[String],
    draw_specs: &[String],
    draws: u64,
    start: u64,
    seed: u64,
    out: Option<&Path>,
    traces: bool,
    journal: Option<&crate::stream::Journal>,
    done: Vec<Row>,
    batch: bool,
) -> Result<Study> {
    if draws == 0 || draws > MAX_DRAWS {
        bail!("--draws {draws}: allowed 1 ..= {MAX_DRAWS}");
    }
    let end = start.checked_add(draws).ok_or_else(|| anyhow!("--start {start} + --draws {draws} overflows"))?;
    let file = path.display().to_string();
    let cli = draw_specs.iter().map(|s| cli_dist(s)).collect::<Result<Vec<_>, String>>().map_err(anyhow::Error::msg)?;
    let text = crate::any::strip_montecarlo(raw);
    // The nominal scenario must load (a syntax error is reported here, with its position).
    prepare_text(path, &text, set)?;
    let dists = merge_dists(file_dists(raw, &file).map_err(anyhow::Error::msg)?, cli);
    if dists.is_empty() {
        bail!("{file}: no distributions: give a [{TABLE}.draws] table or --draw KEY=DIST ({ALLOWED})");
    }
    // Every key must name a number of the scenario.
    let mut table: toml::Table = toml::from_str(&text).map_err(|e| anyhow!("{file}: {e}"))?;
    for a in set {
        dzlab_sim::scenario::apply_override(&mut table, a).map_err(|m| anyhow!("{file}: --set {a}: {m}"))?;
    }
    for (k, _) in &dists {
        if !is_number(&table, k) {
            bail!("{file}: montecarlo key `{k}`: allowed the path of a number of the scenario (as for --set)");
        }
    }
    let mut done: Vec<Row> = done.into_iter().filter(|r| (start..end).contains(&r.draw)).collect();
    done.sort_by_key(|r| r.draw);
    done.dedup_by_key(|r| r.draw);
    let have: std::collections::BTreeSet<u64> = done.iter().map(|r| r.draw).collect();
    // Every draw's values and scenario, before anything runs.
    let prepared: Vec<PreparedDraw> = (start..end)
        .filter(|i| !have.contains(i))
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|i| {
            let values = draw_values(seed, i, &dists);
            let sc = values.as_ref().map_err(String::clone).and_then(|v| {
                prepare_text(path, &text, &draw_overrides(set, &dists, v)).map_err(|e| crate::one_line(&e))
            });
            (i, values.unwrap_or_else(|_| vec![f64::NAN; dists.len()]), sc)
        })
        .collect();
    if let Some(out) = out {
        std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    }
    let bar = crate::stream::progress::bar(if out.is_some() { draws } else { 0 }, "draws");
    if out.is_none() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_position(have.len() as u64);
    let opts = crate::StreamOptions { max_output_gb: None, plot_rows: false, progress: false };
    let finish = |draw: u64, values: Vec<f64>, run: Result<AnyRun, String>| -> Result<Option<Row>> {
        bar.inc(1);
        if run.as_ref().is_ok_and(|r| matches!(r.termination(), dzlab_sim::Termination::Interrupted { .. })) {
            return Ok(None);
        }
        let r = match run {
            Err(error) => Row {
                draw,
                values,
                termination: "invalid".into(),
                error: Some(error),
                summary: Vec::new(),
                metrics: Value::Null,
                converged: None,
            },
            Ok(r) => row(draw, values, &r)?,
        };
        if let Some(j) = journal {
            j.append(&r)?;
        }
        Ok(Some(r))
    };
    let single = |draw: u64, values: Vec<f64>, sc: Result<Prepared, String>| -> Result<Option<Row>> {
        if crate::stream::interrupted() {
            return Ok(None);
        }
        let dir = (traces && out.is_some()).then(|| out.unwrap_or(path).join(format!("draw_{draw:06}")));
        let run = match sc {
            Ok(sc) => sc.run_to(&file, dir.as_deref(), &opts).map_err(|e| crate::one_line(&e)),
            Err(e) => Err(e),
        };
        finish(draw, values, run)
    };
    // Consecutive draws in groups of four: a group that can share the batched loop runs together
    // (the same bits as one by one), any other draw on its own.
    let batch = batch && !(traces && out.is_some());
    let mut groups: Vec<Vec<PreparedDraw>> = Vec::new();
    let mut rest = prepared.into_iter().peekable();
    while rest.peek().is_some() {
        groups.push(rest.by_ref().take(if batch { dzlab_sim::batch::BATCH } else { 1 }).collect());
    }
    let new_rows: Vec<Option<Row>> = groups
        .into_par_iter()
        .map(|group| -> Result<Vec<Option<Row>>> {
            if crate::stream::interrupted() {
                return Ok(Vec::new());
            }
            if let Some(runs) = run_group(&group, &file)? {
                return group
                    .into_iter()
                    .zip(runs)
                    .map(|((draw, values, _), run)| finish(draw, values, Ok(run)))
                    .collect();
            }
            group.into_iter().map(|(draw, values, sc)| single(draw, values, sc)).collect()
        })
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .flatten()
        .collect();
    bar.finish_and_clear();
    let mut rows: Vec<Row> = done;
    rows.extend(new_rows.into_iter().flatten());
    rows.sort_by_key(|r| r.draw);
    Ok(Study { file, seed, start, draws, set: set.to_vec(), dists, rows })
}

impl Study {
    /// The header shared by montecarlo.json and summary.json.
    fn header(&self) -> Value {
        json!({
            "scenario": self.file,
            "seed": self.seed,
            "start": self.start,
            "draws": self.draws,
            "set": self.set,
            "distributions": self.dists.iter().map(|(k, d)| (k.clone(), json!(d.describe()))).collect::<serde_json::Map<_, _>>(),
        })
    }

    /// montecarlo.json's content.
    pub fn json(&self) -> Value {
        let json_rows: Vec<Value> = self
            .rows
            .iter()
            .map(|r| {
                let values: serde_json::Map<String, Value> =
                    self.dists.iter().zip(&r.values).map(|((k, _), x)| (k.clone(), json!(x))).collect();
                json!({"draw": r.draw, "values": values, "termination": r.termination, "error": r.error, "metrics": r.metrics})
            })
            .collect();
        let mut all = self.header();
        all["rows"] = Value::Array(json_rows);
        all
    }

    /// summary.json's content.
    pub fn summary(&self) -> Value {
        summarize(self.header(), &self.dists, &self.rows)
    }

    /// montecarlo.csv's records, the header first (the cells exactly as written).
    pub fn csv_records(&self) -> Vec<Vec<String>> {
        let names = column_names(&self.rows);
        let mut header = vec!["draw".to_string()];
        header.extend(self.dists.iter().map(|(k, _)| k.clone()));
        header.push("termination".into());
        header.extend(names.iter().cloned());
        header.push("error".into());
        let mut out = vec![header];
        for r in &self.rows {
            let mut rec = vec![r.draw.to_string()];
            rec.extend(r.values.iter().map(f64::to_string));
            rec.push(r.termination.clone());
            for n in &names {
                rec.push(r.summary.iter().find(|(k, _)| k == n).map_or(String::new(), |(_, v)| v.clone()));
            }
            rec.push(r.error.clone().unwrap_or_default());
            out.push(rec);
        }
        out
    }

    /// Per summary column, the draws its quantiles (summary.json's `metrics`) are taken over: those
    /// that ran and have a value (a convergence time: those that converged in that band).
    pub fn quantile_draws(&self) -> Vec<(String, Vec<u64>)> {
        metric_values(&self.rows).into_iter().map(|(k, v)| (k, v.into_iter().map(|(d, _)| d).collect())).collect()
    }

    /// Joins studies of consecutive draw ranges of one setup (same file, seed, overrides and
    /// distributions; given in any order) into the study of the whole range.
    pub fn merge(mut parts: Vec<Study>) -> Result<Study> {
        parts.sort_by_key(|p| p.start);
        let mut it = parts.into_iter();
        let Some(mut all) = it.next() else { bail!("no studies to merge") };
        for p in it {
            if (&p.file, p.seed, &p.set, &p.dists) != (&all.file, all.seed, &all.set, &all.dists) {
                bail!("cannot merge Monte Carlo studies of different setups (file, seed, --set or distributions)");
            }
            if p.start != all.start + all.draws {
                bail!(
                    "cannot merge draws {}..{} after {}..{}: the ranges must be consecutive",
                    p.start,
                    p.start + p.draws,
                    all.start,
                    all.start + all.draws
                );
            }
            all.draws += p.draws;
            all.rows.extend(p.rows);
        }
        Ok(all)
    }
}

/// Options of `dzlab montecarlo` beyond the study's definition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct McOptions {
    /// Also write every draw's run folder (`draw_NNNNNN/`).
    pub traces: bool,
    /// Continue the interrupted study in the output folder (its journal).
    pub resume: bool,
    /// With `traces`: the limit on the estimated traces in all \[GB\].
    pub max_output_gb: f64,
    /// Run four draws together where they can share the batched loop
    /// ([`dzlab_sim::batch`]; the same bits as one by one). `false`: every draw on its own.
    pub batch: bool,
}

/// The journal of a Monte Carlo study in progress: an identity line, then one [`Row`] (JSON) per
/// finished draw, in the order they finished.
pub const JOURNAL: &str = "montecarlo.journal.jsonl";

/// `dzlab montecarlo FILE --draws N --seed S --out DIR [--start K] [--set …] [--draw KEY=DIST …]
/// [--traces] [--resume]`. Each finished draw is appended to the journal
/// (`montecarlo.journal.jsonl`) as it completes; SIGINT/SIGTERM stop the draws in progress and
/// start no more, the files then hold the finished draws (`manifest.json` says complete: false),
/// and the same command with `--resume` runs the missing draws only. A completed study's files
/// are in draw order and the same, resumed or not.
#[allow(clippy::too_many_arguments)]
pub fn montecarlo(
    path: &Path,
    out: &Path,
    set: &[String],
    draw_specs: &[String],
    draws: u64,
    start: u64,
    seed: u64,
    opts: &McOptions,
) -> Result<ExitCode> {
    let traces = opts.traces;
    let file = path.display().to_string();
    if draws == 0 || draws > MAX_DRAWS {
        bail!("--draws {draws}: allowed 1 ..= {MAX_DRAWS}");
    }
    start.checked_add(draws).ok_or_else(|| anyhow!("--start {start} + --draws {draws} overflows"))?;
    draw_specs.iter().try_for_each(|s| cli_dist(s).map(drop)).map_err(anyhow::Error::msg)?;
    let raw = dzlab_sim::file::read_scenario(path).with_context(|| format!("{file}: cannot read"))?;
    if traces {
        let nominal = prepare_text(path, &crate::any::strip_montecarlo(&raw), set)?;
        let (periods, cols, output) = nominal.trace_shape(&file)?;
        crate::stream::check_size(&file, periods, cols, &output, draws as usize, opts.max_output_gb)?;
    }
    let id = json!({
        "dzlab_montecarlo_journal": 1,
        "scenario_fnv1a": format!("{:016x}", crate::stream::fnv1a(raw.as_bytes())),
        "set": set,
        "draw": draw_specs,
        "draws": draws,
        "start": start,
        "seed": seed,
        "traces": traces,
    });
    let journal_path = out.join(JOURNAL);
    let (od, journal, done) = if opts.resume {
        let (journal, done) = crate::stream::Journal::resume::<Row>(
            &journal_path,
            &id,
            "Monte Carlo study",
            "scenario file, --set, --draw, --draws, --start, --seed or --traces",
        )?;
        (crate::stream::OutDir::resume(out)?, journal, done)
    } else {
        let od = crate::stream::OutDir::begin(out)?;
        (od, crate::stream::Journal::create(&journal_path, &id)?, Vec::new())
    };
    let s = study_resumed(
        path,
        &raw,
        set,
        draw_specs,
        draws,
        start,
        seed,
        Some(out),
        traces,
        Some(&journal),
        done,
        opts.batch,
    )?;
    let complete = s.rows.len() as u64 == draws;
    write_csv(&out.join("montecarlo.csv"), &s.csv_records())?;
    crate::stream::write_atomic(out.join("montecarlo.json"), serde_json::to_string_pretty(&s.json())? + "\n")?;
    let mut summary = s.summary();
    if !complete {
        // An interrupted study says so in its summary (a completed one's bytes are unchanged).
        summary["partial"] = json!(true);
        summary["draws_done"] = json!(s.rows.len());
        summary["draws_planned"] = json!(draws);
    }
    crate::stream::write_atomic(out.join("summary.json"), serde_json::to_string_pretty(&summary)? + "\n")?;
    let text = summary_text(&summary);
    crate::out!("{text}");
    if complete {
        write_page(out, &s, draw_specs, &summary, &text)?;
        journal.remove();
    } else {
        let note = format!(
            "interrupted: {} of {draws} draws finished (the summary covers those only; continue with the same command and --resume)\n\n{text}",
            s.rows.len()
        );
        write_page(out, &s, draw_specs, &summary, &note)?;
    }
    od.finish(complete)?;
    crate::outln!("wrote {}", out.display());
    crate::stream::print_outputs(out);
    if !complete {
        eprintln!(
            "interrupted: {} of {draws} draws finished; montecarlo.csv and summary.json hold those only (manifest.json says complete: false); continue with the same command and --resume",
            s.rows.len()
        );
        return Ok(ExitCode::from(crate::stream::EXIT_INTERRUPTED));
    }
    let rows = &s.rows;
    if rows.iter().all(|r| r.termination == "invalid") {
        bail!("every draw is invalid; draw {}: {}", rows[0].draw, rows[0].error.as_deref().unwrap_or(""));
    }
    Ok(ExitCode::SUCCESS)
}

/// A draw that did not complete, as report.html lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct FailedDraw {
    /// Draw index.
    pub draw: u64,
    /// `diverged`, `non_finite` or `invalid`.
    pub termination: String,
    /// The loader's message of an invalid draw, else where the run stopped.
    pub why: String,
    /// The command line that runs this draw again, alone and with its trace.
    pub command: String,
}

/// A word as a POSIX shell reads it back: as it is when it holds only safe characters, else in
/// single quotes (a `'` inside as `'\''`).
pub fn shell_quote(w: &str) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "_-./=:,+@%".contains(c);
    if !w.is_empty() && w.chars().all(safe) { w.to_string() } else { format!("'{}'", w.replace('\'', "'\\''")) }
}

/// The command that runs draw `draw` of study `s` again, alone and with its trace, into
/// `out` + `_draw_NNNNNN` (beside the study's folder): `dzlab montecarlo FILE --seed S --start
/// DRAW --draws 1` with the study's `--set` and `--draw` (`draw_specs`), `--traces`. Draw `i`
/// depends on `(seed, i, key)` only, so it is the study's draw bit for bit.
pub fn rerun_command(s: &Study, draw_specs: &[String], draw: u64, out: &Path) -> String {
    let name = out.file_name().map_or("montecarlo".into(), |n| n.to_string_lossy().into_owned());
    let dir = out.with_file_name(format!("{name}_draw_{draw:06}"));
    let mut w: Vec<String> = vec!["dzlab".into(), "montecarlo".into(), s.file.clone()];
    w.extend(["--seed".into(), s.seed.to_string(), "--start".into(), draw.to_string(), "--draws".into(), "1".into()]);
    for a in &s.set {
        w.extend(["--set".into(), a.clone()]);
    }
    for d in draw_specs {
        w.extend(["--draw".into(), d.clone()]);
    }
    w.extend(["--traces".into(), "--out".into(), dir.display().to_string()]);
    w.iter().map(|x| shell_quote(x)).collect::<Vec<_>>().join(" ")
}

/// The draws of `s` that did not complete, in draw order, each with its rerun command.
pub fn failed_draws(s: &Study, draw_specs: &[String], out: &Path) -> Vec<FailedDraw> {
    s.rows
        .iter()
        .filter_map(|r| {
            r.why_failed().map(|why| FailedDraw {
                draw: r.draw,
                termination: r.termination.clone(),
                why,
                command: rerun_command(s, draw_specs, r.draw, out),
            })
        })
        .collect()
}

impl Row {
    /// Why this draw did not complete (`None` when it did): the loader's message of an `invalid`
    /// draw, else where the run stopped (`diverged after 3.2 s simulated`).
    pub fn why_failed(&self) -> Option<String> {
        if self.termination == "completed" {
            return None;
        }
        Some(match (&self.error, self.metrics.get("duration_s").and_then(Value::as_f64)) {
            (Some(e), _) => e.clone(),
            (None, Some(t)) => format!("{} after {t} s simulated", self.termination),
            (None, None) => self.termination.clone(),
        })
    }
}

/// Bins of x with the fraction of its points that are `true`: `(centre, rate)` per non-empty
/// bin, at most `max_bins` equal-width bins over the finite x (one bin when they are all equal).
pub fn binned_rate(points: &[(f64, bool)], max_bins: usize) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, bool)> = points.iter().copied().filter(|(x, _)| x.is_finite()).collect();
    let Some(lo) = pts.iter().map(|p| p.0).reduce(f64::min) else { return Vec::new() };
    let hi = pts.iter().map(|p| p.0).fold(lo, f64::max);
    let k = if hi > lo { ((pts.len() as f64).sqrt().ceil() as usize).clamp(1, max_bins.max(1)) } else { 1 };
    let w = if hi > lo { (hi - lo) / k as f64 } else { 1.0 };
    let mut bins = vec![(0usize, 0usize); k];
    for &(x, f) in &pts {
        let i = (((x - lo) / w).floor() as usize).min(k - 1);
        bins[i].0 += 1;
        bins[i].1 += usize::from(f);
    }
    bins.iter()
        .enumerate()
        .filter(|(_, b)| b.0 > 0)
        .map(|(i, &(n, f))| (if hi > lo { lo + (i as f64 + 0.5) * w } else { lo }, f as f64 / n as f64))
        .collect()
}

/// Bins of the failure-rate line of a failure scatter.
const RATE_BINS: usize = 10;

/// The plots of report.html: a histogram per metric (the draws that ran and have a value) and,
/// per drawn parameter, failure (1) or completion (0) against its value with the failure rate
/// per bin. Returns (histograms, scatters), the files written into `out`.
fn page_plots(s: &Study, out: &Path) -> Result<(Vec<std::path::PathBuf>, Vec<std::path::PathBuf>)> {
    use crate::plots::{ALERT, Layer, Style, file_stem};
    let mut hists = Vec::new();
    for (name, v) in metric_values(&s.rows) {
        let v: Vec<f64> = v.into_iter().map(|(_, x)| x).collect();
        let path = out.join(format!("hist_{}.svg", file_stem(&name)));
        let title = format!("{name}: {} draws", v.iter().filter(|x| x.is_finite()).count());
        if crate::plots::histogram(&path, &title, &name, &v)? {
            hists.push(path);
        }
    }
    let mut scatters = Vec::new();
    let failed = |r: &Row| r.termination != "completed";
    // A deterministic vertical jitter in [-0.06, 0.06] (the golden-ratio sequence of the draw
    // index) keeps coincident marks apart.
    let jitter = |d: u64| ((d as f64 * 0.618_033_988_749_895).fract() - 0.5) * 0.12;
    for (i, (key, _)) in s.dists.iter().enumerate() {
        let pts: Vec<(f64, bool)> = s.rows.iter().map(|r| (r.values[i], failed(r))).collect();
        let mark = |f: bool| -> Vec<(f64, f64)> {
            s.rows
                .iter()
                .filter(|r| failed(r) == f)
                .map(|r| (r.values[i], f64::from(u8::from(f)) + jitter(r.draw)))
                .collect()
        };
        let nf = pts.iter().filter(|p| p.1).count();
        let layers = [
            Layer { label: "completed (0)".into(), points: mark(false), style: Style::Dots, color: None },
            Layer {
                label: "failed: diverged, non-finite or invalid (1)".into(),
                points: mark(true),
                style: Style::Dots,
                color: Some(ALERT),
            },
            Layer {
                label: format!("failure rate per bin ({RATE_BINS} bins at most)"),
                points: binned_rate(&pts, RATE_BINS),
                style: Style::LineMarkers,
                color: Some(RGB_BLACK),
            },
        ];
        let path = out.join(format!("failure_{}.svg", file_stem(key)));
        let title = format!("failure vs {key}: {nf} of {} draws failed", pts.len());
        if crate::plots::layered(
            &path,
            &title,
            key,
            "failed (1) / completed (0)",
            &layers,
            Some((-0.15, 1.15)),
            crate::plots::CHART_SIZE,
        )? {
            scatters.push(path);
        }
    }
    Ok((hists, scatters))
}

const RGB_BLACK: plotters::style::RGBColor = plotters::style::RGBColor(0, 0, 0);

/// Draws the page's plots and writes report.html of study `s` into `out`.
fn write_page(out: &Path, s: &Study, draw_specs: &[String], summary: &Value, text: &str) -> Result<()> {
    let (histograms, scatters) = page_plots(s, out)?;
    let failed = failed_draws(s, draw_specs, out);
    let n = s.rows.len() as u64;
    let page = crate::html::McPage {
        file: &s.file,
        summary,
        summary_text: text,
        failure: rate(failed.len() as u64, n),
        failed: &failed,
        histograms: &histograms,
        scatters: &scatters,
    };
    crate::html::write_montecarlo(out, &page)?;
    Ok(())
}

/// Whether `key` (segments as for `--set`) names a number (integer or float) in `table`.
/// A draw before it runs: its index, its drawn values, and its scenario (or why it is invalid).
type PreparedDraw = (u64, Vec<f64>, Result<Prepared, String>);

/// Runs a group of [`dzlab_sim::batch::BATCH`] valid arm draws together when they can share the
/// batched loop (`None`: run them one by one). Each run equals its single run bit for bit.
fn run_group(group: &[PreparedDraw], file: &str) -> Result<Option<Vec<AnyRun>>> {
    let scenarios: Option<Vec<&dzlab_sim::Scenario>> = group
        .iter()
        .map(|(_, _, sc)| match sc {
            Ok(Prepared::Arm(s)) => Some(s),
            _ => None,
        })
        .collect();
    let Some(Ok(scenarios)) = scenarios.map(<[&dzlab_sim::Scenario; dzlab_sim::batch::BATCH]>::try_from) else {
        return Ok(None);
    };
    Ok(crate::execute_batch(scenarios, file)?.map(|f| f.into_iter().map(AnyRun::Arm).collect()))
}

fn is_number(table: &toml::Table, key: &str) -> bool {
    matches!(dzlab_sim::scenario::get_key(table, key), Some(toml::Value::Float(_) | toml::Value::Integer(_)))
}

fn row(draw: u64, values: Vec<f64>, r: &AnyRun) -> Result<Row> {
    let converged = r.run_metrics().map(|m| m.joints.iter().map(|j| j.convergence_time_s.is_some()).collect());
    Ok(Row {
        draw,
        values,
        termination: r.termination().kind().to_string(),
        error: None,
        summary: r.summary_columns(),
        metrics: r.metrics_json()?,
        converged,
    })
}

/// Per summary column (in [`column_names`] order), the `(draw, value)` pairs its quantiles in
/// summary.json are taken over: the draws that ran (not `invalid`) whose cell is a number (an empty
/// cell is a convergence time never reached).
fn metric_values(rows: &[Row]) -> Vec<(String, Vec<(u64, f64)>)> {
    let ran: Vec<&Row> = rows.iter().filter(|r| r.termination != "invalid").collect();
    column_names(rows)
        .into_iter()
        .map(|name| {
            let v = ran
                .iter()
                .filter_map(|r| r.summary.iter().find(|(k, _)| *k == name).map(|(_, s)| (r.draw, s)))
                .filter_map(|(d, s)| s.parse::<f64>().ok().map(|x| (d, x)))
                .collect();
            (name, v)
        })
        .collect()
}

/// The union of the rows' summary column names, in first-seen order.
fn column_names(rows: &[Row]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for r in rows {
        for (k, _) in &r.summary {
            if !names.contains(k) {
                names.push(k.clone());
            }
        }
    }
    names
}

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

fn summarize(mut header: Value, dists: &[(String, Dist)], rows: &[Row]) -> Value {
    let ran: Vec<&Row> = rows.iter().filter(|r| r.termination != "invalid").collect();
    let (n_all, n_ran) = (rows.len() as u64, ran.len() as u64);
    let count = |t: &str| ran.iter().filter(|r| r.termination == t).count() as u64;
    let mut rates = serde_json::Map::new();
    rates.insert("completion".into(), rate(count("completed"), n_ran));
    rates.insert("divergence".into(), rate(count("diverged"), n_ran));
    rates.insert("non_finite".into(), rate(count("non_finite"), n_ran));
    rates.insert("invalid".into(), rate(n_all - n_ran, n_all));
    header["rates"] = Value::Object(rates);
    let joints = ran.iter().filter_map(|r| r.converged.as_ref().map(Vec::len)).max();
    if let Some(nj) = joints {
        let conv: serde_json::Map<String, Value> = (0..nj)
            .map(|j| {
                let k = ran.iter().filter(|r| r.converged.as_ref().is_some_and(|c| c.get(j) == Some(&true))).count();
                (format!("joint_{}", j + 1), rate(k as u64, n_ran))
            })
            .collect();
        header["convergence"] = Value::Object(conv);
    }
    let mut values = serde_json::Map::new();
    for (i, (k, _)) in dists.iter().enumerate() {
        let v: Vec<f64> = rows.iter().map(|r| r.values[i]).collect();
        values.insert(k.clone(), stats(&v));
    }
    header["drawn"] = Value::Object(values);
    let mut metrics = serde_json::Map::new();
    for (name, v) in metric_values(rows) {
        let v: Vec<f64> = v.into_iter().map(|(_, x)| x).collect();
        metrics.insert(name, stats(&v));
    }
    header["metrics"] = Value::Object(metrics);
    header
}

/// A number in 10 characters or so: fixed between 1e-3 and 1e5, scientific outside.
fn short(x: Option<f64>) -> String {
    match x {
        None => "-".into(),
        Some(x) if x == 0.0 || (1e-3..1e5).contains(&x.abs()) => format!("{x:.4}"),
        Some(x) => format!("{x:.3e}"),
    }
}

/// The summary as `dzlab montecarlo` prints it: the rates with their 95 % Wilson intervals, then
/// per drawn value and metric the count, 5/50/95 % quantiles and mean.
pub fn summary_text(s: &Value) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let rate_line = |o: &mut String, name: &str, r: &Value| {
        let ci = r["ci95"].as_array().map_or("-".to_string(), |a| {
            format!("[{:.3}, {:.3}]", a[0].as_f64().unwrap_or(f64::NAN), a[1].as_f64().unwrap_or(f64::NAN))
        });
        let count = format!("{} / {}", r["count"], r["of"]);
        let rate = r["rate"].as_f64().map_or("-".into(), |x| format!("{x:.3}"));
        let _ = writeln!(o, "{name:<30} {count:>13} {rate:>7}  {ci}");
    };
    let _ = writeln!(o, "{:<30} {:>13} {:>7}  95 % Wilson interval", "rate", "count", "rate");
    for k in ["completion", "divergence", "non_finite", "invalid"] {
        rate_line(&mut o, k, &s["rates"][k]);
    }
    for (k, r) in s["convergence"].as_object().into_iter().flatten() {
        rate_line(&mut o, &format!("convergence {k}"), r);
    }
    let _ = writeln!(o, "{:<30} {:>6} {:>11} {:>11} {:>11} {:>11}", "value", "count", "p05", "p50", "p95", "mean");
    for section in ["drawn", "metrics"] {
        for (k, m) in s[section].as_object().into_iter().flatten() {
            let q = |name: &str| short(m[name].as_f64());
            let _ = writeln!(
                o,
                "{k:<30} {:>6} {:>11} {:>11} {:>11} {:>11}",
                m["count"].to_string(),
                q("p05"),
                q("p50"),
                q("p95"),
                q("mean")
            );
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_hand_computed_values() {
        // z = 1.959964, z^2 = 3.841459, 1 + z^2/n = 1.384146 at n = 10. 5/10: centre 0.5, half =
        // (z / 1.384146) sqrt(0.025 + 0.009604) = 1.416004 * 0.186021 = 0.263407 → [0.236593,
        // 0.763407]; 0/10: centre = half = 0.192073 / 1.384146 = 0.138767 → [0, 0.277533]; 8/10:
        // centre (0.8 + 0.192073) / 1.384146 = 0.716740, half 0.226578 → [0.490162, 0.943318];
        // 10/10: [1 - 0.277533, 1].
        let close = |(a, b): (f64, f64), (x, y): (f64, f64)| (a - x).abs() < 1e-6 && (b - y).abs() < 1e-6;
        assert!(close(wilson(5, 10).unwrap(), (0.236_593, 0.763_407)), "{:?}", wilson(5, 10));
        assert!(close(wilson(0, 10).unwrap(), (0.0, 0.277_533)), "{:?}", wilson(0, 10));
        assert!(close(wilson(8, 10).unwrap(), (0.490_162, 0.943_318)), "{:?}", wilson(8, 10));
        let (a, b) = wilson(10, 10).unwrap();
        assert!((b - 1.0).abs() < 1e-12 && (a - 0.722_467).abs() < 1e-6, "{a} {b}");
        assert!(wilson(0, 0).is_none());
    }

    #[test]
    fn binned_rate_is_the_failed_fraction_per_bin() {
        // 9 points over [0, 8]: ⌈√9⌉ = 3 bins of width 8/3; [0, 2.67) holds 0, 1, 2 (1 failed),
        // [2.67, 5.33) holds 3, 4, 5 (3 failed), the last holds 6, 7, 8 (none failed).
        let pts: Vec<(f64, bool)> = (0..9).map(|i| (f64::from(i), i == 1 || (3..=5).contains(&i))).collect();
        let r = binned_rate(&pts, 10);
        assert_eq!(r.len(), 3);
        let w = 8.0 / 3.0;
        for ((c, rate), (want_c, want_rate)) in r.iter().zip([(0.5 * w, 1.0 / 3.0), (1.5 * w, 1.0), (2.5 * w, 0.0)]) {
            assert!((c - want_c).abs() < 1e-12 && (rate - want_rate).abs() < 1e-12, "{r:?}");
        }
        assert_eq!(binned_rate(&[(2.0, true), (2.0, false), (f64::NAN, true)], 10), vec![(2.0, 0.5)]);
        assert!(binned_rate(&[], 10).is_empty());
    }

    #[test]
    fn rerun_commands_quote_what_the_shell_would_split() {
        assert_eq!(shell_quote("plant.m2=1.5"), "plant.m2=1.5");
        assert_eq!(shell_quote("plant.m2=uniform(1.5, 2.5)"), "'plant.m2=uniform(1.5, 2.5)'");
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
        assert_eq!(shell_quote(""), "''");
        let s = Study {
            file: "scenarios/a b.toml".into(),
            seed: 7,
            start: 0,
            draws: 10,
            set: vec!["duration=1.5".into()],
            dists: Vec::new(),
            rows: Vec::new(),
        };
        assert_eq!(
            rerun_command(&s, &["plant.m2=uniform(1.5,2.5)".into()], 6, Path::new("out/mc")),
            "dzlab montecarlo 'scenarios/a b.toml' --seed 7 --start 6 --draws 1 --set duration=1.5 --draw \
             'plant.m2=uniform(1.5,2.5)' --traces --out out/mc_draw_000006"
        );
    }

    #[test]
    fn quantiles_and_stats_match_hand_computed_values() {
        let v = [1.0, 2.0, 3.0, 4.0];
        // h = 3p: p = 0.25 → x[0.75] = 1.75; 0.5 → 2.5; 0.05 → 1.15; 0.95 → 3.85.
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert!((quantile(&v, 0.05) - 1.15).abs() < 1e-12);
        assert!((quantile(&v, 0.25) - 1.75).abs() < 1e-12);
        assert!((quantile(&v, 0.5) - 2.5).abs() < 1e-12);
        assert!((quantile(&v, 0.95) - 3.85).abs() < 1e-12);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert_eq!(quantile(&[7.0], 0.3), 7.0);
        let s = stats(&[4.0, f64::NAN, 1.0, 3.0, 2.0]);
        assert_eq!(s["count"], 4);
        assert_eq!(s["non_finite"], 1);
        assert_eq!(s["p50"], 2.5);
        assert_eq!(s["mean"], 2.5);
        // sample variance: (2.25 + 0.25 + 0.25 + 2.25) / 3 = 5/3
        assert!((s["std"].as_f64().unwrap() - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!(stats(&[]).get("p50").unwrap().is_null());
    }

    #[test]
    fn the_montecarlo_table_is_stripped_keeping_line_numbers() {
        use crate::any::strip_montecarlo;
        let text = "name = \"a\"\n[montecarlo.draws]\n\"plant.m2\" = \"uniform(1, 2)\"\n[plant]\nm2 = 2.0\n\
                    [[montecarlo.extra]]\nx = 1\n[limits]\nq = 1\n";
        let s = strip_montecarlo(text);
        assert_eq!(s, "name = \"a\"\n\n\n[plant]\nm2 = 2.0\n\n\n[limits]\nq = 1\n");
        // A root-level dotted key, and a file without the table (returned as it is).
        assert_eq!(strip_montecarlo("montecarlo.draws.x = \"normal(0, 1)\"\nname = 1\n"), "\nname = 1\n");
        assert_eq!(strip_montecarlo("name = 1 # montecarlo\n"), "name = 1 # montecarlo\n");
        // A multi-line inline table cannot be blanked line by line: the rest is re-serialised.
        let s = strip_montecarlo("name = 1\nmontecarlo = { draws = {\n x = \"normal(0, 1)\" } }\n");
        assert_eq!(toml::from_str::<toml::Table>(&s).unwrap(), toml::from_str::<toml::Table>("name = 1").unwrap());
    }

    /// The schema's `[montecarlo]` type (`dzlab schema`) accepts exactly the tables this reader
    /// accepts, range checks aside (the schema types the table; `Dist::validate` checks `a < b`,
    /// `sigma > 0`, …; the string form's syntax is the schema's `pattern`).
    #[test]
    fn the_schema_type_of_the_table_accepts_what_the_reader_accepts() {
        use dzlab_sim::json_schema::MonteCarloSpec;
        let cases = [
            ("", true),
            ("[montecarlo]", true),
            ("[montecarlo.draws]\n\"plant.m2\" = \"uniform(1.5, 2.5)\"", true),
            ("[montecarlo.draws]\nx = { dist = \"uniform\", a = 1, b = 2 }", true),
            ("[montecarlo.draws]\nx = { dist = \"normal\", mu = 0.0, sigma = 1, truncate = [-1, 1.5] }", true),
            ("[montecarlo.draws]\nx = { dist = \"lognormal\", mu = 0.0, sigma = 0.1 }", true),
            ("[montecarlo]\ndraw = {}", false),
            ("[montecarlo]\ndraws = 1", false),
            ("montecarlo = 1", false),
            ("[montecarlo.draws]\nx = 1.0", false),
            ("[montecarlo.draws]\nx = { mu = 0.0, sigma = 1.0 }", false),
            ("[montecarlo.draws]\nx = { dist = \"gamma\", mu = 0.0, sigma = 1.0 }", false),
            ("[montecarlo.draws]\nx = { dist = \"uniform\", a = 1 }", false),
            ("[montecarlo.draws]\nx = { dist = \"uniform\", a = 1, b = 2, mu = 0 }", false),
            ("[montecarlo.draws]\nx = { dist = \"normal\", mu = 0, sigma = 1, truncate = [0, 1, 2] }", false),
            ("[montecarlo.draws]\nx = { dist = \"normal\", mu = 0, sigma = 1, truncate = [\"a\", 1] }", false),
        ];
        for (text, ok) in cases {
            let reader = file_dists(text, "f.toml");
            let mut table: toml::Table = toml::from_str(text).unwrap();
            let typed = match table.remove(TABLE) {
                None => Ok(()),
                Some(v) => v.try_into::<MonteCarloSpec>().map(|_| ()),
            };
            assert_eq!(reader.is_ok(), ok, "{text}: {reader:?}");
            assert_eq!(typed.is_ok(), ok, "{text}: {typed:?}");
        }
    }
}
