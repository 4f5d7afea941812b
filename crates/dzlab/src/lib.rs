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

/// `println!` that never panics or stops the command: a closed stdout (`dzlab … | head -1`)
/// stops the printing, not the work (the files and the manifest are still written).
#[macro_export]
macro_rules! outln {
    () => {
        $crate::stdout_write(format_args!(""), true)
    };
    ($($t:tt)*) => {
        $crate::stdout_write(format_args!($($t)*), true)
    };
}

/// `print!` as [`outln!`] (no newline).
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => {
        $crate::stdout_write(format_args!($($t)*), false)
    };
}

/// Writes to stdout; after the first failure (a closed pipe) writes nothing more, and nothing
/// while a [`stream::progress::Hush`] is alive.
#[doc(hidden)]
pub fn stdout_write(args: std::fmt::Arguments<'_>, newline: bool) {
    use std::io::Write as _;
    use std::sync::atomic::{AtomicBool, Ordering};
    static CLOSED: AtomicBool = AtomicBool::new(false);
    if CLOSED.load(Ordering::Relaxed) || stream::progress::hushed() {
        return;
    }
    // One write per call, the newline included (a line is never split around stderr's).
    let mut line = args.to_string();
    if newline {
        line.push('\n');
    }
    let r = std::io::stdout().lock().write_all(line.as_bytes());
    if r.is_err() {
        CLOSED.store(true, Ordering::Relaxed);
    }
}

pub mod any;
pub mod cli_reference;
pub mod fit;
pub mod html;
pub mod montecarlo;
pub mod numfmt;
pub mod outdir;
pub mod pil;
pub mod plots;
pub mod replay;
pub mod report;
mod report_ac;
mod report_chain;
mod report_servo;
pub mod stream;
pub mod sweep;
pub mod teleop_cli;

use anyhow::{Context, Result, bail};
use dzlab_sim::metrics::RunMetrics;
use dzlab_sim::{Scenario, Trace};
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

/// Runs [`dzlab_sim::batch::BATCH`] loaded arm scenarios together when they can share the batched
/// loop ([`dzlab_sim::batch`]: the 2-link arm under RASMC, one timing, reference, disturbance and
/// controller structure): what as many [`execute_streamed`] calls without an output folder (no
/// plot rows, no progress) return, bit for bit: the metrics are accumulated in the loop
/// ([`dzlab_sim::batch::run_batch_metrics`]). `Ok(None)`: they cannot share it; run them one by
/// one. A lane that stopped early (diverged, non-finite, interrupted) is run again on its own.
pub fn execute_batch(
    scenarios: [&Scenario; dzlab_sim::batch::BATCH],
    file: &str,
) -> Result<Option<[Finished; dzlab_sim::batch::BATCH]>> {
    use dzlab_sim::scenario::AnyBuilt;
    let mut builts = Vec::with_capacity(dzlab_sim::batch::BATCH);
    for sc in scenarios {
        match sc.build_arm(file).map_err(|e| anyhow::anyhow!("{e}"))? {
            AnyBuilt::TwoLink(b) => builts.push(b),
            _ => return Ok(None),
        }
    }
    let builts: [_; dzlab_sim::batch::BATCH] = builts.try_into().expect("one per scenario");
    let Some(lanes) = dzlab_sim::batch::run_batch_metrics(builts.each_ref(), &stream::interrupted) else {
        return Ok(None);
    };
    let mut out = Vec::with_capacity(dzlab_sim::batch::BATCH);
    for ((sc, b), (termination, online)) in scenarios.into_iter().zip(&builts).zip(lanes) {
        // A lane that stopped early: its single run (the steady-state window depends on the stop).
        let Some(online) = online else {
            let opts = StreamOptions { max_output_gb: None, plot_rows: false, progress: false };
            out.push(execute_streamed(sc.clone(), file, None, &opts)?);
            continue;
        };
        let metrics = online.finish_metrics(&sc.name, b.kind.as_str(), termination.kind());
        out.push(Finished {
            scenario: sc.clone(),
            output: dzlab_sim::RunOutput { trace: Trace::with_capacity(Vec::new(), 0), termination },
            metrics,
            loop_check: b.loop_check,
        });
    }
    match out.try_into() {
        Ok(runs) => Ok(Some(runs)),
        Err(_) => unreachable!("one run per scenario"),
    }
}

/// Writes trace.csv, metrics.json and scenario.resolved.toml of a run into `dir` (each under a
/// temporary name renamed when complete).
pub fn write_run(dir: &Path, f: &Finished) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    stream::write_trace_atomic(&dir.join("trace.csv"), &f.output.trace)?;
    write_run_meta(dir, f)
}

/// Writes metrics.json and scenario.resolved.toml of a run into `dir` (atomically).
pub fn write_run_meta(dir: &Path, f: &Finished) -> Result<()> {
    stream::write_atomic(dir.join("metrics.json"), serde_json::to_string_pretty(&f.metrics)? + "\n")?;
    stream::write_atomic(dir.join("scenario.resolved.toml"), f.scenario.to_toml())
}

/// How a streamed run writes and shows itself.
#[derive(Debug, Clone, Copy)]
pub struct StreamOptions {
    /// Refuse a run whose estimated trace is over this many GB (`None`: no check).
    pub max_output_gb: Option<f64>,
    /// Keep a bounded copy of the trace for the plots ([`stream::PlotRows`]).
    pub plot_rows: bool,
    /// Show a progress bar over simulated time (stderr, when it is a terminal).
    pub progress: bool,
}

/// Runs a loaded arm scenario with bounded memory: the trace is streamed into `dir` (when
/// given: `trace.csv` or `trace.arrow` per `[output]`, then metrics.json and
/// scenario.resolved.toml), the metrics are computed row by row
/// ([`dzlab_sim::metrics::OnlineMetrics`]), and a SIGINT/SIGTERM stops the run at the next control
/// sample ([`dzlab_sim::Termination::Interrupted`]; the files then hold the run up to it). The
/// returned [`Finished`]'s trace is the bounded plot copy when `opts.plot_rows`, else empty.
pub fn execute_streamed(scenario: Scenario, file: &str, dir: Option<&Path>, opts: &StreamOptions) -> Result<Finished> {
    let built = scenario.build_arm(file).map_err(|e| anyhow::anyhow!("{e}"))?;
    execute_built(scenario, &built, file, dir, opts)
}

/// [`execute_streamed`] of a scenario already built: `built` is `scenario.build_arm(file)` (so a
/// command that built it to check it does not build it again).
fn execute_built(
    scenario: Scenario,
    built: &dzlab_sim::scenario::AnyBuilt,
    file: &str,
    dir: Option<&Path>,
    opts: &StreamOptions,
) -> Result<Finished> {
    use dzlab_sim::engine::{Observer, StopAfter};
    use dzlab_sim::metrics::OnlineMetrics;
    let sim = *built.sim();
    if let Some(max) = opts.max_output_gb.filter(|_| dir.is_some()) {
        stream::check_size(file, sim.periods, built.columns().len(), &scenario.output, 1, max)?;
    }
    let end = sim.periods as f64 * sim.control_period;
    let new_metrics = |end: f64| OnlineMetrics::with_end(built.joints(), *built.metrics(), end);
    let mut online = new_metrics(end);
    let mut sink = match dir {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
            Some(stream::TraceSink::create(d, &scenario.output)?)
        }
        None => None,
    };
    let mut plot = opts.plot_rows.then(stream::PlotRows::default);
    let mut progress = opts.progress.then(|| {
        stream::progress::SimProgress::new(
            stream::progress::sim_bar(sim.periods as u64, sim.control_period),
            sim.control_period,
        )
    });
    let mut interrupt = stream::Interrupt;
    let (termination, crossings) = {
        let mut obs: Vec<&mut dyn Observer> = vec![&mut online, &mut interrupt];
        if let Some(s) = &mut sink {
            obs.push(s);
        }
        if let Some(p) = &mut plot {
            obs.push(p);
        }
        if let Some(p) = &mut progress {
            obs.push(p);
        }
        built.run_watched(&mut obs)
    };
    // `[limits] joints = "warn"`: one line per joint that left its position limits (a stop says
    // so in its termination).
    if !matches!(termination, dzlab_sim::Termination::JointLimit { .. }) {
        for c in &crossings {
            eprintln!("{}", c.warning(file));
        }
    }
    // An interrupted run without a folder is not replayed (sweep and Monte Carlo drop it, the
    // Python package raises KeyboardInterrupt): the replay would take as long as the run so far.
    let dropped = dir.is_none() && matches!(termination, dzlab_sim::Termination::Interrupted { .. });
    if !online.window_known() && !dropped {
        // The steady-state window of D̂ − D starts at a fraction of the stop time: replay the run
        // (deterministic) up to the same sample with that window.
        let mut again = new_metrics(online.last_time());
        let mut stop = StopAfter::new(online.rows());
        built.run_observed(&mut [&mut again, &mut stop]);
        debug_assert_eq!(again.rows(), online.rows());
        online = again;
    }
    let mut metrics = online.finish_metrics(&scenario.name, built.kind().as_str(), termination.kind());
    if let dzlab_sim::Termination::Interrupted { t } = termination {
        metrics.interrupted_at_s = Some(t);
    }
    metrics.joint_limits = crossings;
    let trace = plot.map_or_else(|| Trace::with_capacity(Vec::new(), 0), stream::PlotRows::into_trace);
    let f = Finished {
        scenario,
        output: dzlab_sim::RunOutput { trace, termination },
        metrics,
        loop_check: built.loop_check().copied(),
    };
    if let (Some(d), Some(s)) = (dir, sink) {
        // A trace of the other format left by an earlier run is dzlab's own file: the output
        // folder's manifest removes it at the end of the command (if unchanged), not this write.
        s.commit()?;
        write_run_meta(d, &f)?;
    }
    Ok(f)
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or("never".into(), |v| format!("{v:.3}"))
}

/// Prints the metrics table of several runs.
pub fn print_table(runs: &[&RunMetrics]) {
    crate::outln!(
        "{:<28} {:>5} {:>10} {:>12} {:>10} {:>10} {:>12} {:>12}",
        "run",
        "joint",
        "conv [s]",
        "ss max|e|",
        "rms e",
        "max|e|",
        "energy",
        "chattering"
    );
    for m in runs {
        for j in &m.joints {
            crate::outln!(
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
            crate::outln!("{:<28} stopped early: {}", m.scenario, m.termination);
        }
    }
}

/// Prints metrics with one column per run and one row per metric and joint.
pub fn print_side_by_side(runs: &[&RunMetrics]) {
    let w = runs.iter().map(|m| m.scenario.len()).max().unwrap_or(8).max(12);
    crate::out!("{:<34}", "metric");
    for m in runs {
        crate::out!(" {:>w$}", m.scenario);
    }
    crate::outln!();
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
            crate::out!("{:<34}", format!("{name} (joint {})", joint + 1));
            for m in runs {
                crate::out!(" {:>w$}", m.joints.get(joint).map_or("-".into(), get));
            }
            crate::outln!();
        }
    }
    crate::out!("{:<34}", "termination");
    for m in runs {
        crate::out!(" {:>w$}", m.termination);
    }
    crate::outln!();
}

/// `dzlab run FILE --out DIR [--set …] [--no-plots] [--max-output-gb X]`: runs one scenario of
/// any kind and writes its files (trace.csv or trace.arrow, metrics.json, scenario.resolved.toml,
/// plots, manifest.json) into `out`. An arm's trace is streamed (bounded memory); a run whose
/// estimated trace is over `max_output_gb` is refused before it starts. SIGINT/SIGTERM stop the
/// run at the next control sample: the files are finished and the exit status is 130.
pub fn run_cmd(path: &Path, out: &Path, set: &[String], plots: bool, max_output_gb: f64) -> Result<ExitCode> {
    run_cmd_with(path, out, set, plots, max_output_gb, false)
}

/// [`run_cmd`] with `dzlab run --allow-partial`: a study-B stage-1 run with a direction not
/// identified exits 0 instead of 1 (its params.toml lists the direction under `unidentified`
/// either way).
pub fn run_cmd_with(
    path: &Path,
    out: &Path,
    set: &[String],
    plots: bool,
    max_output_gb: f64,
    allow_partial: bool,
) -> Result<ExitCode> {
    let file = path.display().to_string();
    // The file is parsed once ([`Document`]): the kind, the scenario and its build come from it.
    let text = dzlab_sim::file::read_scenario(path).with_context(|| format!("{file}: cannot read"))?;
    let e = |e: dzlab_sim::ScenarioError| anyhow::anyhow!("{e}");
    let mut doc = dzlab_sim::scenario::Document::parse(&text, &file).map_err(e)?;
    doc.take(montecarlo::TABLE);
    match dzlab_sim::ScenarioKind::of(&doc).map_err(e)? {
        dzlab_sim::ScenarioKind::Teleop => {
            let sc = dzlab_sim::teleop::TeleopScenario::from_document(&doc, set).map_err(e)?;
            let b = sc.build(path).map_err(e)?;
            // Study B's run is held in memory: refuse one too long before it starts.
            let stage1 = matches!(b.mode, dzlab_sim::teleop::BuiltMode::Identification { .. });
            let cols = dzlab_sim::teleop::run::columns(stage1).len();
            stream::check_size_of(&file, b.periods, cols, &Default::default(), 1, max_output_gb, false)?;
            let od = stream::OutDir::begin(out)?;
            let result = teleop_cli::run(path, &sc, &b, out, plots, allow_partial);
            od.finish(result.is_ok() && !stream::interrupted())?;
            if result.is_ok() {
                stream::print_outputs(out);
            }
            if stream::interrupted() {
                if let Err(e) = &result {
                    eprintln!("{}", one_line(e));
                }
                return Ok(ExitCode::from(stream::EXIT_INTERRUPTED));
            }
            return result;
        }
        dzlab_sim::ScenarioKind::Arm => {}
    }
    // Parsed once, then validated by building it (what `Scenario::from_toml_str` does), built
    // once: the built scenario is both the size check's and the run's.
    let sc: Scenario = doc.deserialize(set).map_err(e)?;
    let built = sc.build_arm(&file).map_err(e)?;
    // A bounded in-memory copy of the trace (plots, and report.html's pose animation) even with --no-plots.
    let opts = StreamOptions { max_output_gb: None, plot_rows: true, progress: true };
    // Refuse an oversized run before touching the folder.
    stream::check_size(&file, built.sim().periods, built.columns().len(), &sc.output, 1, max_output_gb)?;
    let od = stream::OutDir::begin(out)?;
    let f = execute_built(sc, &built, &file, Some(out), &opts)?;
    drop(built); // freed before the plots and the report, as when execute_streamed owned it
    if let Some(w) = f.loop_check.and_then(|c| c.warning()) {
        eprintln!("warning: {file}: {w}");
    }
    let since = html::start(out)?;
    let interrupted = matches!(f.output.termination, dzlab_sim::Termination::Interrupted { .. });
    // An interrupted run is plotted too: the plots show the part that was computed.
    if plots {
        plots::run_plots(out, &f.output.trace, f.metrics.joints.len())?;
        report_ac::ac_plots(out, &f.output.trace)?;
    }
    // An interrupted run's page says so (its termination) and shows the metrics up to that sample.
    html::write_arm_run(out, &file, &f, since)?;
    od.finish(!interrupted)?;
    print_table(&[&f.metrics]);
    crate::outln!("wrote {}", out.display());
    if interrupted {
        eprintln!(
            "{}: {}; the files in {} hold the run up to that sample",
            path.display(),
            f.output.termination.describe(),
            out.display()
        );
        return Ok(ExitCode::from(stream::EXIT_INTERRUPTED));
    }
    if f.output.termination.kind() != "completed" {
        // One line on stderr (the error names the trace kept), no outputs hint beside it.
        bail!(
            "{}: {} (trace kept in {})",
            path.display(),
            f.output.termination.describe(),
            out.join("trace.csv").display()
        );
    }
    stream::print_outputs(out);
    Ok(ExitCode::SUCCESS)
}

/// `dzlab compare A.toml B.toml … --out DIR`: runs several scenarios and writes their folders, a
/// side-by-side metrics.json and overlay plots (arm traces streamed into their folders; refused
/// before anything runs when the traces would be over `max_output_gb` GB in all).
pub fn compare(paths: &[PathBuf], out: &Path, max_output_gb: f64) -> Result<ExitCode> {
    let mut prepared = Vec::new();
    let mut bytes = 0.0;
    for p in paths {
        let file = p.display().to_string();
        let pr = any::prepare(p, &[])?;
        let (periods, cols, output) = pr.trace_shape(&file)?;
        stream::check_size(&file, periods, cols, &output, 1, max_output_gb)?;
        bytes += stream::trace_size(periods, cols, &output).2;
        prepared.push((file, pr));
    }
    if bytes > max_output_gb * 1e9 {
        bail!(
            "the traces of the {} runs would be about {} in all, over the limit of {}: write every N-th sample (`[output] trace_every = N` in the files), or raise the limit with --max-output-gb",
            paths.len(),
            stream::fmt_bytes(bytes),
            stream::fmt_bytes(max_output_gb * 1e9)
        );
    }
    let od = stream::OutDir::begin(out)?;
    let since = html::start(out)?;
    let opts = StreamOptions { max_output_gb: None, plot_rows: true, progress: true };
    let mut runs = Vec::new();
    for (file, pr) in prepared {
        if stream::interrupted() {
            break;
        }
        let dir = out.join(pr.name());
        runs.push(pr.run_to(&file, Some(&dir), &opts)?);
    }
    let arms = runs.iter().filter(|r| r.run_metrics().is_some()).count();
    if arms != 0 && arms != runs.len() {
        bail!("compare takes scenarios of one family: arm and actor-critic runs (SPEC metrics) or teleoperation runs");
    }
    let metrics = runs.iter().map(any::AnyRun::metrics_json).collect::<Result<Vec<_>>>()?;
    stream::write_atomic(out.join("metrics.json"), serde_json::to_string_pretty(&metrics)? + "\n")?;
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
            crate::outln!("{:<28} {}  {}", r.name(), cols.join("  "), r.termination().kind());
        }
    }
    let interrupted = stream::interrupted()
        || runs.iter().any(|r| matches!(r.termination(), dzlab_sim::Termination::Interrupted { .. }));
    if !interrupted {
        html::write_compare_runs(out, paths, &runs, &metrics, since)?;
    }
    od.finish(!interrupted)?;
    crate::outln!("wrote {}", out.display());
    if interrupted {
        eprintln!("interrupted: the files in {} hold each run up to where it stopped", out.display());
        return Ok(ExitCode::from(stream::EXIT_INTERRUPTED));
    }
    let failed: Vec<&str> = runs.iter().filter(|r| r.termination().kind() != "completed").map(|r| r.name()).collect();
    if !failed.is_empty() {
        bail!("runs stopped early: {}", failed.join(", "));
    }
    stream::print_outputs(out);
    Ok(ExitCode::SUCCESS)
}
