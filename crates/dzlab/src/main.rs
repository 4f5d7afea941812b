//! `dzlab`: run, compare and reproduce dead-zone control studies.
//!
//! - `dzlab run SCENARIO.toml --out DIR [--set key=value ...]`
//! - `dzlab compare A.toml B.toml ... --out DIR`
//! - `dzlab sweep SCENARIO.toml --out DIR --vary key=v1,v2,... [--set ...]`
//! - `dzlab montecarlo SCENARIO.toml --draws N --seed S --out DIR [--draw key=normal(mu,sigma) ...]`
//! - `dzlab reproduce ffsgr --out DIR [--scenarios DIR] [--set key=value ...]` (the built-in
//!   scenario files are embedded: it runs from any folder)
//! - `dzlab reproduce actor-critic --out DIR` (study C; `dzlab run` also takes its `ac_*.toml` files)
//! - `dzlab reproduce ffsgr-6dof --out DIR` (the 6-joint grinding pass on a chain)
//! - `dzlab reproduce servo --out DIR` (issue 24: compensators on the identified XL-330 servo)
//! - `dzlab identify --log FILE.csv --out params.toml [--scenario STAGE1.toml]` (study B)
//! - `dzlab pil SCENARIO.toml --out DIR [--set ...] [--port TTY --baud B | --udp ADDR]`
//!   (processor-in-the-loop, see `pil.rs`) and `dzlab pil-serve SCENARIO.toml --udp ADDR`

use clap::{CommandFactory, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser)]
#[command(name = "dzlab", version, about = "Robust adaptive control of manipulators with actuator dead zones")]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// No progress bars and no hints on stderr (errors and warnings are still printed).
    #[arg(long, global = true)]
    quiet: bool,
    /// Write into a non-empty --out folder that holds no dzlab manifest, and replace files in it
    /// that dzlab did not write (without it both are refused; dzlab never deletes such files).
    #[arg(long, global = true)]
    force: bool,
    /// When another dzlab command is writing into the same --out folder, wait for it to end
    /// (without it the command exits 2, naming the other's PID).
    #[arg(long, global = true)]
    wait: bool,
}

/// The arguments `dzlab run` and `dzlab pil` share.
#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Override a scenario value, e.g. `--set controller.sliding.ks=[2.0,2.0]` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Skip the SVG plots.
    #[arg(long)]
    no_plots: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario: trace.csv, metrics.json, scenario.resolved.toml and SVG plots in DIR.
    Run {
        #[command(flatten)]
        run: RunArgs,
        /// Refuse a run whose estimated trace is over this many GB (rows x columns x bytes per
        /// value), before it starts.
        #[arg(long, value_name = "GB", default_value_t = dzlab::stream::DEFAULT_MAX_OUTPUT_GB, value_parser = gigabytes)]
        max_output_gb: f64,
        /// Stage-1 (identification) scenarios of study B: exit 0 even when a direction is not
        /// identified (its 95 % interval not within `estimator.identified_within`); params.toml
        /// lists such directions under `unidentified` either way. Without it such a run exits
        /// with status 1 (after writing its outputs).
        #[arg(long)]
        allow_partial: bool,
    },
    /// Run one scenario over a grid of values (the product of every `--vary`), in parallel:
    /// sweep.csv and sweep.json in DIR (per run: the values, the termination, the metrics).
    Sweep {
        /// Scenario file (TOML), of any kind `dzlab run` takes.
        scenario: PathBuf,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// One grid axis: `KEY=V1,V2,...`, each value TOML as for `--set`, e.g.
        /// `--vary controller.estimator.k1=0.0001,0.001,0.01` (repeatable; the first varies slowest).
        #[arg(long = "vary", value_name = "KEY=V1,V2,...", required = true)]
        vary: Vec<String>,
        /// Override applied to every run, as for `dzlab run` (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Also write every run's folder (trace.csv, metrics.json, scenario.resolved.toml).
        #[arg(long)]
        traces: bool,
        /// Continue an interrupted sweep in DIR: run only the grid points its journal lacks (the
        /// same scenario, --set and --vary).
        #[arg(long)]
        resume: bool,
        /// With --traces: refuse a sweep whose estimated traces are over this many GB in all.
        #[arg(long, value_name = "GB", default_value_t = dzlab::stream::DEFAULT_MAX_OUTPUT_GB, value_parser = gigabytes)]
        max_output_gb: f64,
    },
    /// Monte Carlo study: run one scenario (any kind) for draws K..K+N of random parameter values
    /// (a `[montecarlo.draws]` table in the file and/or `--draw`), in parallel: montecarlo.csv,
    /// montecarlo.json and summary.json (quantiles of every metric, rates with 95 % Wilson
    /// intervals) in DIR. Draw i depends only on (seed, i, key).
    Montecarlo {
        /// Scenario file (TOML), of any kind `dzlab run` takes.
        scenario: PathBuf,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// How many draws to run.
        #[arg(long)]
        draws: u64,
        /// Seed of the study.
        #[arg(long)]
        seed: u64,
        /// First draw index (draws START..START+N; split a study across machines with it).
        #[arg(long, default_value_t = 0)]
        start: u64,
        /// A distributed value: `KEY=DIST`, DIST one of `uniform(a, b)`, `normal(mu, sigma)`,
        /// `normal(mu, sigma, lo, hi)` (truncated), `lognormal(mu, sigma[, lo, hi])`, e.g.
        /// `--draw plant.m2=uniform(1.5,2.5)` (repeatable; replaces the file's entry for KEY).
        #[arg(long = "draw", value_name = "KEY=DIST")]
        draw: Vec<String>,
        /// Override applied to every draw, as for `dzlab run` (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Also write every draw's run folder (draw_000000/, ...).
        #[arg(long)]
        traces: bool,
        /// Continue the interrupted study in DIR (the same command otherwise): only the draws
        /// missing from its journal run; the result equals an uninterrupted study.
        #[arg(long)]
        resume: bool,
        /// With --traces: refuse a study whose estimated traces are over this many GB in all.
        #[arg(long, value_name = "GB", default_value_t = dzlab::stream::DEFAULT_MAX_OUTPUT_GB, value_parser = gigabytes)]
        max_output_gb: f64,
        /// Run every draw on its own instead of four draws together where they can share the
        /// batched loop (2-link RASMC; the results are the same bits either way).
        #[arg(long)]
        no_batch: bool,
    },
    /// Run several scenarios: side-by-side metrics table, metrics.json and overlay plots in DIR.
    Compare {
        /// Scenario files.
        #[arg(required = true, num_args = 2..)]
        scenarios: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Refuse a comparison whose estimated traces are over this many GB in all.
        #[arg(long, value_name = "GB", default_value_t = dzlab::stream::DEFAULT_MAX_OUTPUT_GB, value_parser = gigabytes)]
        max_output_gb: f64,
    },
    /// Reproduce a built-in study: every run, the comparison table and report.json with claims.
    /// The study's scenario files (and the arm models) are built into the binary, so this runs
    /// from any folder; `--scenarios DIR` reads them from DIR instead.
    Reproduce {
        /// Study name: `ffsgr` (seed 000, grinding robot), `ffsgr-6dof` (its 6-joint experiment),
        /// `teleop` (seed 001, master-slave arms), `actor-critic` (seed 002) or `servo` (issue 24:
        /// PD/SMC/RASMC vs the firmware loop on the identified XL-330 servo).
        study: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Folder holding the study's scenario files (default: the built-in copies of
        /// `scenarios/`; for `ffsgr-6dof` the URDF is then read relative to DIR's parent).
        #[arg(long)]
        scenarios: Option<PathBuf>,
        /// Override a scenario value in every run of the study whose scenario file has that key,
        /// e.g. `--set controller.estimator.k2=1e-6` changes every RASMC run of `ffsgr` (main and
        /// sensitivity rows) and no PD or SMC run (they have no `[controller.estimator]`); for
        /// `ffsgr-6dof` those of `ffsgr6_pd/smc/rasmc.toml`. The study's own per-run
        /// variations (sensitivity/ablation rows, cases) are applied after it, so a row that sets
        /// the same key keeps its own value. A key no scenario file of the study has is an error.
        /// Repeatable, applied in order.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Replay a real servo log (BAM's raw JSON, e.g. `data/xl330-pendulum/*.json`) closed-loop
    /// with a servo scenario (`scenarios/servo/*.toml`); writes replay.json (MAE), replay.csv, the
    /// angle/error/duty plots and report.html.
    Replay {
        /// The log (BAM raw JSON).
        log: PathBuf,
        /// Servo scenario (TOML: [motor], [friction], [firmware], [bench]).
        #[arg(long)]
        scenario: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Fit a servo scenario's free parameters (its `[fit]` table) on real servo logs by CMA-ES on
    /// the mean closed-loop replay MAE; writes scenario.toml (the fitted scenario, runnable by
    /// `replay`), fit.json (per-log MAE, parameters, leave-one-log-out spread, validation) and
    /// report.html (one measured-vs-fitted overlay per log). With several --scenario (model
    /// kinds), each kind's outputs go into DIR/STEM/ and DIR gets kinds.json and a report.html
    /// with the kinds side by side.
    Fit {
        /// The logs to fit on (BAM raw JSON).
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// Servo scenario with a [fit] table (e.g. `scenarios/servo/fit/xl330_m6.toml`). Give it
        /// once per model kind to compare kinds on the same logs (their file stems must differ).
        #[arg(long, required = true)]
        scenario: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Held-out logs: their MAE under the fitted scenario goes into fit.json.
        #[arg(long, num_args = 1..)]
        validate: Vec<PathBuf>,
        /// CMA-ES seed, in place of every scenario's `[fit] seed` (fit.json's `seed` and the
        /// fitted scenario's header say which was used).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Identify dead zones offline from a logged CSV (time, command and angle per joint) with the
    /// stage-1 RLS of study B; writes a parameters file.
    Identify {
        /// Logged CSV with a header row.
        #[arg(long)]
        log: PathBuf,
        /// Parameters file to write (TOML).
        #[arg(long)]
        out: PathBuf,
        /// Stage-1 scenario giving the arm, the drive gain, the RLS and the difference window
        /// (default: the built-in `scenarios/teleop_stage1.toml`, the arm of study B).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Which arm the log is of (`master` or `slave`): the key written and the default columns.
        /// `both`: the master and the slave from the one log, both keys in one file (what stage 2
        /// loads); then `--command`, `--angle` and the `--map` lists name four columns, the
        /// master's joints 1 and 2, then the slave's.
        #[arg(long, default_value = "master")]
        arm: String,
        /// Column mapping file (TOML: `time = "t"`, `command = ["u1", "u2"]`, `angle = ["q1", "q2"]`;
        /// four names in each list with `--arm both`).
        #[arg(long)]
        map: Option<PathBuf>,
        /// Time column (default `t`).
        #[arg(long)]
        time: Option<String>,
        /// Command columns, comma-separated (default `m_u_1,m_u_2` for the master, `s_u_1,s_u_2`
        /// for the slave, `m_u_1,m_u_2,s_u_1,s_u_2` for both).
        #[arg(long)]
        command: Option<String>,
        /// Angle columns, comma-separated (default `m_qmeas_1,m_qmeas_2` for the master,
        /// `s_qmeas_1,s_qmeas_2` for the slave, all four for both).
        #[arg(long)]
        angle: Option<String>,
        /// Write the parameters file even when a direction was not identified (its 95 % interval
        /// not within `estimator.identified_within` of the stage-1 scenario: not excited, drive
        /// saturated, interval too wide), listing them under `unidentified` (stage 2 then refuses
        /// it unless `controller.allow_unidentified = true`). Without it such a log exits with
        /// status 1 and writes nothing.
        #[arg(long)]
        allow_partial: bool,
        /// Field delimiter of the log: one ASCII character (`';'` for a European spreadsheet's
        /// CSV) or `tab`. A UTF-8 byte-order mark and quoted fields are read either way.
        #[arg(long, default_value = ",")]
        delimiter: String,
    },
    /// Processor-in-the-loop: the plant on the host, the scenario's controller on a board (QEMU's
    /// MPS2-AN386 by default, a serial port, or a UDP controller), one round trip per sample.
    /// Writes what `dzlab run` writes, plus board_cost.csv and pil.json. The scenario is a 2-link
    /// arm (study A) with a PD, SMC or RASMC controller; the firmware is built from the resolved scenario
    /// (`--set` included).
    ///
    /// Under QEMU (processor in the loop) time is virtual: the host waits for each reply and faults
    /// happen only where --flip-every / --gap-at inject them, never from wall-clock slowness. A
    /// watchdog trip of the board while the host was slow (a loaded machine) is counted in
    /// pil.json (safe_commands_counted_not_applied), not applied, so the trace is that of `dzlab
    /// run` whatever the load; a safe command (u = 0) is applied only as the answer to a sample
    /// the injected faults kept from the board. On a real board (--port) or a UDP controller
    /// (--udp), hardware in the loop, deadlines are wall-clock: a missed one is a fault, its safe
    /// command applied and counted (safe_commands_applied).
    Pil {
        #[command(flatten)]
        run: RunArgs,
        /// A prebuilt MPS2-AN386 firmware ELF for QEMU (default: build firmware/ from the scenario).
        #[arg(long)]
        firmware: Option<PathBuf>,
        /// The QEMU binary.
        #[arg(long, default_value = "qemu-system-arm")]
        qemu: String,
        /// A board on this serial port instead of QEMU (e.g. /dev/ttyACM0).
        #[arg(long, conflicts_with = "udp")]
        port: Option<String>,
        /// Baud rate of --port.
        #[arg(long, default_value_t = 921_600)]
        baud: u32,
        /// A controller on UDP at HOST:PORT instead of QEMU (e.g. `dzlab pil-serve`).
        #[arg(long)]
        udp: Option<std::net::SocketAddr>,
        /// Longest wait for one command, in ms; a link silent that long ends the run with an error
        /// naming the sample [default: 30000 under QEMU (a slow reply is waited for), 5000 with
        /// --port or --udp].
        #[arg(long)]
        timeout_ms: Option<u64>,
        /// Fault injection: invert every N-th byte sent.
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
        flip_every: Option<u64>,
        /// Fault injection: send no sample for --gap-ms from this time, in s.
        #[arg(long)]
        gap_at: Option<f64>,
        /// Length of the --gap-at outage, in ms [default: 20] (only with --gap-at: without it
        /// nothing is injected).
        #[arg(long, requires = "gap_at")]
        gap_ms: Option<f64>,
        /// Fault injection: T=VALUE puts VALUE (nan, inf, -inf or a number) into the frame of the
        /// first sample at or after T s in place of q_1 (a well-formed frame, CRC right; the
        /// plant's state is untouched). The board refuses a non-finite value or one beyond
        /// 1e6 (dzlab_wire::SAMPLE_LIMIT): counted, u = 0 for that sample. Repeatable.
        #[arg(long, value_name = "T=VALUE")]
        poison: Vec<String>,
        /// Frames on the wire: `full` (f64 values, CRC-32) or `compact` (f32 values, CRC-16, one
        /// link counter per command: 86 bytes a round trip for 2 joints, 0.93 ms at 921 600 baud;
        /// only for an f32 controller, which loses nothing by it). See dzlab-wire, "Compact frames".
        #[arg(long, value_enum, default_value_t = dzlab::pil::FrameChoice::Full)]
        frame: dzlab::pil::FrameChoice,
        /// With --frame compact: ask for the controller's diagnostics in every N-th command only
        /// (the trace holds each diagnostic value until the next; 1: every command, the trace
        /// is dzlab run's).
        #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..), requires = "frame")]
        diag_every: u32,
        /// With --port or --udp: the board runs on virtual time (an emulator, e.g. QEMU behind a
        /// pseudo-terminal), so its watchdog trips while the host is slow are counted, not
        /// applied, as under QEMU (a real board's deadlines are wall-clock: leave it off).
        #[arg(long)]
        virtual_time: bool,
    },
    /// Print the JSON Schema of the scenario format (every kind: one arm, the master-slave rig,
    /// a servo replay; with `[montecarlo]` and `[reproduce]`) on stdout. Editors (taplo, Even
    /// Better TOML) complete a file under scenarios/ whose first line is `#:schema
    /// ../target/dzlab-scenario.schema.json` after `dzlab schema > target/dzlab-scenario.schema.json`.
    Schema {
        /// Print the scenario reference (Markdown, docs/scenario-reference.md) generated from the
        /// schema instead.
        #[arg(long)]
        markdown: bool,
    },
    /// Print the CLI reference (Markdown, docs/guide/cli-reference.md) generated from this
    /// command line's definition (hidden: for the docs).
    #[command(hide = true)]
    CliReference,
    /// The host as the controller: answer samples on UDP with the scenario's controller (the
    /// `dzlab-wire` framing of `dzlab pil`), with a watchdog that sends the safe command (u = 0).
    PilServe {
        /// Scenario file (TOML), a 2-link arm (study A).
        scenario: PathBuf,
        /// Address to listen on, e.g. 127.0.0.1:9000.
        #[arg(long)]
        udp: std::net::SocketAddr,
        /// Override a scenario value (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Watchdog deadline, in ms.
        #[arg(long, default_value_t = 5.0)]
        watchdog_ms: f64,
        /// Exit after this many seconds without a sample (default: serve until killed).
        #[arg(long)]
        idle_exit_s: Option<f64>,
    },
}

/// `--max-output-gb`: a positive, finite number of GB (`nan`, `inf`, 0 and negatives refused).
fn gigabytes(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!("{v}: allowed a finite number of GB > 0")),
        Err(e) => Err(format!("{s:?}: {e}; allowed a finite number of GB > 0")),
    }
}

/// A closed stdout (`dzlab run … | head -1`) ends the process quietly instead of with the
/// panic of `println!`.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("failed printing to stdout") {
            std::process::exit(0);
        }
        default(info);
    }));
}

fn main() -> ExitCode {
    quiet_on_closed_stdout();
    let cli = Cli::parse();
    dzlab::stream::progress::set_quiet(cli.quiet);
    dzlab::outdir::set_force(cli.force);
    dzlab::outdir::set_wait(cli.wait);
    // The commands that stop at the next control sample and finish their files on SIGINT/SIGTERM;
    // the others keep the default (the signal ends them at once).
    let graceful = matches!(
        cli.command,
        Command::Run { .. } | Command::Compare { .. } | Command::Sweep { .. } | Command::Montecarlo { .. }
    );
    if graceful && let Err(e) = dzlab::stream::install_interrupt_handler() {
        eprintln!("warning: {}", dzlab::one_line(&e));
    }
    let result = match cli.command {
        Command::Run { run: RunArgs { scenario, out, set, no_plots }, max_output_gb, allow_partial } => {
            dzlab::run_cmd_with(&scenario, &out, &set, !no_plots, max_output_gb, allow_partial)
        }
        Command::Compare { scenarios, out, max_output_gb } => dzlab::compare(&scenarios, &out, max_output_gb),
        Command::Sweep { scenario, out, vary, set, traces, resume, max_output_gb } => {
            let opts = dzlab::sweep::SweepOptions { traces, resume, max_output_gb };
            dzlab::sweep::sweep(&scenario, &out, &set, &vary, &opts)
        }
        Command::Montecarlo {
            scenario,
            out,
            draws,
            seed,
            start,
            draw,
            set,
            traces,
            resume,
            max_output_gb,
            no_batch,
        } => {
            let opts = dzlab::montecarlo::McOptions { traces, resume, max_output_gb, batch: !no_batch };
            dzlab::montecarlo::montecarlo(&scenario, &out, &set, &draw, draws, start, seed, &opts)
        }
        Command::Reproduce { study, out, scenarios, set } => {
            dzlab::report::reproduce(&study, &out, &dzlab_sim::studies::StudyInputs { dir: scenarios, set })
        }
        Command::Replay { log, scenario, out } => dzlab::replay::replay_cmd(&log, &scenario, &out),
        Command::Fit { logs, scenario, out, validate, seed } => {
            dzlab::fit::fit_cmd(&logs, &scenario, &out, &validate, seed)
        }
        Command::Identify { log, out, scenario, arm, map, time, command, angle, delimiter, allow_partial } => {
            let cols = dzlab::teleop_cli::ColumnOptions { map, time, command, angle, delimiter };
            dzlab::teleop_cli::identify_cmd(&log, &out, scenario.as_deref(), &arm, cols, allow_partial)
        }
        Command::Pil {
            run: RunArgs { scenario, out, set, no_plots },
            firmware,
            qemu,
            port,
            baud,
            udp,
            timeout_ms,
            flip_every,
            gap_at,
            gap_ms,
            poison,
            frame,
            diag_every,
            virtual_time,
        } => {
            let target = match (port, udp) {
                (Some(port), _) => dzlab::pil::Target::Serial { port, baud },
                (None, Some(addr)) => dzlab::pil::Target::Udp(addr),
                (None, None) => dzlab::pil::Target::Qemu { firmware, qemu },
            };
            let timeout = timeout_ms.map(Duration::from_millis);
            dzlab::pil::Faults::from_options(flip_every, gap_at, gap_ms, &poison).and_then(|faults| {
                let opts = dzlab::pil::PilOptions {
                    target,
                    timeout,
                    faults,
                    plots: !no_plots,
                    frame,
                    diag_every,
                    virtual_time,
                };
                dzlab::pil::pil(&scenario, &out, &set, &opts)
            })
        }
        Command::Schema { markdown } => {
            if markdown {
                dzlab::out!("{}", dzlab_sim::json_schema::reference_markdown());
            } else {
                dzlab::out!("{}", dzlab_sim::json_schema::scenario_schema_text());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::CliReference => {
            dzlab::out!("{}", dzlab::cli_reference::markdown(&Cli::command()));
            Ok(ExitCode::SUCCESS)
        }
        Command::PilServe { scenario, udp, set, watchdog_ms, idle_exit_s } => dzlab::pil::serve(
            &scenario,
            &set,
            udp,
            Duration::from_secs_f64(watchdog_ms / 1e3),
            idle_exit_s.map(Duration::from_secs_f64),
        ),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", dzlab::one_line(&e));
            ExitCode::from(2)
        }
    }
}
