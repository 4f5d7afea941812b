//! # Long runs: streamed traces, whole-or-marked outputs, interruption, progress
//!
//! - [`TraceSink`]: an engine [`Observer`] that writes the trace as it is produced (CSV or Arrow
//!   IPC, every `[output] trace_every`-th sample and always the last), into a temporary file
//!   (`.trace.csv.tmp`) renamed when complete: memory does not grow with the duration.
//! - [`PlotRows`]: a bounded copy of the trace for the plots (every row up to
//!   [`PLOT_VALUES`] values, then every 2nd, 4th, … row).
//! - [`check_size`]: the output-size estimate, refused over `--max-output-gb` before anything runs.
//! - [`install_interrupt_handler`] / [`Interrupt`]: SIGINT/SIGTERM set a flag that the engine
//!   sees at the next control sample ([`Termination::Interrupted`]); a second signal exits at once.
//!   It is dzlab-sim's process-wide flag ([`dzlab_sim::engine::interrupt`]), which every engine
//!   loop also reads on its own every few hundred samples (a study's runs included).
//! - [`write_atomic`] and [`OutDir`]: files written under a temporary name and renamed, each
//!   recorded in the command's `manifest.json` as it is written; cleaning a reused folder removes
//!   only dzlab's own unchanged files ([`crate::outdir`] has the contract).
//! - [`progress`]: `indicatif` bars on stderr (off when stderr is not a terminal, or `--quiet`).

use anyhow::{Context, Result, bail};
use dzlab_sim::Trace;
use dzlab_sim::engine::{Observer, Termination};
use dzlab_sim::scenario::{OutputSpec, TraceFormat};
use dzlab_sim::trace::CsvRows;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Exit status of a command stopped by SIGINT/SIGTERM (128 + SIGINT).
pub const EXIT_INTERRUPTED: u8 = 130;

/// Default limit on the estimated output of one command \[GB\].
pub const DEFAULT_MAX_OUTPUT_GB: f64 = 2.0;

/// Estimated bytes per value of a CSV trace (Rust's shortest round-trip form of a double is
/// 17–22 characters for most simulated values, plus the separator; measured 19.4 on
/// `ffsgr_rasmc`).
pub const CSV_BYTES_PER_VALUE: f64 = 20.0;

/// Bytes per value of an Arrow trace (`Float64`).
pub const ARROW_BYTES_PER_VALUE: f64 = 8.0;

/// The interrupt flag: dzlab-sim's process-wide one ([`dzlab_sim::engine::interrupt`]), which
/// every engine loop reads, so a signal stops a study's runs too.
fn flag() -> &'static Arc<AtomicBool> {
    dzlab_sim::engine::interrupt::shared()
}

/// Makes SIGINT and SIGTERM set the interrupt flag (the running commands stop at their next
/// control sample and finish their files); a second signal while the flag is set exits at once
/// with status 130. Called by the `dzlab` binary; library callers without it are never
/// interrupted.
pub fn install_interrupt_handler() -> Result<()> {
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, i32::from(EXIT_INTERRUPTED), Arc::clone(flag()))
            .context("cannot install the signal handler")?;
        signal_hook::flag::register(sig, Arc::clone(flag())).context("cannot install the signal handler")?;
    }
    Ok(())
}

/// Whether a SIGINT/SIGTERM arrived.
pub fn interrupted() -> bool {
    dzlab_sim::engine::interrupt::requested()
}

/// Sets the interrupt flag (as a signal does; for tests and embedding front ends).
pub fn request_interrupt() {
    dzlab_sim::engine::interrupt::request();
}

/// Clears the interrupt flag (an embedding front end that turned its own interrupt into an error,
/// so that its next call runs).
pub fn clear_interrupt() {
    dzlab_sim::engine::interrupt::clear();
}

/// The engine observer that stops a run at the next control sample after a signal.
#[derive(Debug, Clone, Copy, Default)]
pub struct Interrupt;

impl Observer for Interrupt {
    #[inline]
    fn row(&mut self, _row: &[f64]) {}
    #[inline]
    fn stop(&self) -> bool {
        interrupted()
    }
}

/// Runs a teleoperation scenario (study B, held in memory) so that a SIGINT/SIGTERM stops it at
/// the next control sample.
pub fn run_teleop(b: &dzlab_sim::teleop::TeleopBuilt) -> dzlab_sim::teleop::run::TeleopRun {
    let mut rec = dzlab_sim::engine::TraceRecorder::default();
    let (termination, identification) = b.run_observed(&mut [&mut rec, &mut Interrupt]);
    dzlab_sim::teleop::run::TeleopRun { trace: rec.into_trace(), termination, identification }
}

/// `dir/.NAME.tmp`: where `dir/NAME` is written before its rename.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp"))
}

/// Writes `bytes` to `path` through a temporary file renamed when complete (a reader sees the
/// old file or the new one, never a part; the temporary file is removed if the write fails).
/// Refuses a file of the output folder that dzlab did not write ([`crate::outdir::guard`]) and
/// records the file in the command's manifest ([`record`]).
pub fn write_atomic(path: impl AsRef<Path>, bytes: impl AsRef<[u8]>) -> Result<()> {
    let path = path.as_ref();
    crate::outdir::guard(path)?;
    crate::outdir::write_via_temp(path, &temp_path(path), bytes.as_ref())?;
    record(path);
    Ok(())
}

/// As [`write_atomic`], for dzlab's own bookkeeping files (the manifest): neither guarded nor
/// recorded.
pub(crate) fn write_atomic_unrecorded(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    crate::outdir::write_via_temp(path, &temp_path(path), bytes.as_ref())
}

/// Writes a trace through [`write_atomic`]'s scheme (CSV).
pub fn write_trace_atomic(path: &Path, trace: &Trace) -> Result<()> {
    crate::outdir::guard(path)?;
    let tmp = temp_path(path);
    let r = File::create(&tmp).map_err(anyhow::Error::from).and_then(|file| {
        let mut w = BufWriter::new(file);
        trace.write_csv(&mut w)?;
        w.flush()?;
        Ok(())
    });
    if let Err(e) = r {
        let _ = std::fs::remove_file(&tmp);
        return Err(e.context(format!("cannot write {}", tmp.display())));
    }
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
    record(path);
    Ok(())
}

/// Creates `path` for writing by hand (a file dzlab streams into): guarded as [`write_atomic`];
/// call [`record`] once it is complete.
pub fn create_file(path: &Path) -> Result<File> {
    crate::outdir::guard(path)?;
    File::create(path).with_context(|| format!("cannot write {}", path.display()))
}

/// The file name of a trace in `format`.
pub fn trace_file_name(format: TraceFormat) -> &'static str {
    match format {
        TraceFormat::Csv => "trace.csv",
        TraceFormat::Arrow => "trace.arrow",
    }
}

/// Rows per Arrow record batch.
const ARROW_BATCH: usize = 65_536;

struct ArrowRows {
    writer: Option<arrow_ipc::writer::FileWriter<BufWriter<File>>>,
    file: Option<BufWriter<File>>,
    schema: Option<arrow_schema::SchemaRef>,
    cols: Vec<Vec<f64>>,
}

impl ArrowRows {
    fn start(&mut self, columns: &[String]) -> io::Result<()> {
        use arrow_schema::{DataType, Field, Schema};
        let schema =
            Arc::new(Schema::new(columns.iter().map(|c| Field::new(c, DataType::Float64, false)).collect::<Vec<_>>()));
        let file = self.file.take().expect("started once");
        self.writer = Some(arrow_ipc::writer::FileWriter::try_new(file, &schema).map_err(io::Error::other)?);
        self.schema = Some(schema);
        self.cols = columns.iter().map(|_| Vec::with_capacity(ARROW_BATCH)).collect();
        Ok(())
    }

    #[inline]
    fn row(&mut self, row: &[f64]) -> io::Result<()> {
        for (c, v) in self.cols.iter_mut().zip(row) {
            c.push(*v);
        }
        if self.cols.first().is_some_and(|c| c.len() == ARROW_BATCH) { self.flush_batch() } else { Ok(()) }
    }

    fn flush_batch(&mut self) -> io::Result<()> {
        let (Some(w), Some(schema)) = (&mut self.writer, &self.schema) else { return Ok(()) };
        if self.cols.first().is_none_or(Vec::is_empty) {
            return Ok(());
        }
        let arrays: Vec<arrow_array::ArrayRef> = self
            .cols
            .iter_mut()
            .map(|c| {
                let v = std::mem::replace(c, Vec::with_capacity(ARROW_BATCH));
                Arc::new(arrow_array::Float64Array::from(v)) as arrow_array::ArrayRef
            })
            .collect();
        let batch = arrow_array::RecordBatch::try_new(Arc::clone(schema), arrays).map_err(io::Error::other)?;
        w.write(&batch).map_err(io::Error::other)
    }

    fn finish(&mut self) -> io::Result<()> {
        self.flush_batch()?;
        if let Some(w) = &mut self.writer {
            w.finish().map_err(io::Error::other)?;
            w.get_mut().flush()?;
        }
        Ok(())
    }
}

enum Sink {
    Csv(Option<BufWriter<File>>, Option<CsvRows<BufWriter<File>>>),
    Arrow(Box<ArrowRows>),
}

/// Streams a run's trace to `dir/trace.csv` or `dir/trace.arrow` (see the module docs): every
/// `trace_every`-th sample (rows `0, N, 2N, …`) and always the last one. Call
/// [`commit`](Self::commit) after the run to rename the file into place. A write error stops the
/// run ([`Observer::stop`]) and is returned by `commit`.
pub struct TraceSink {
    sink: Sink,
    every: u64,
    k: u64,
    last: Vec<f64>,
    last_written: bool,
    error: Option<io::Error>,
    tmp: PathBuf,
    path: PathBuf,
    rows_written: u64,
    committed: bool,
}

impl Drop for TraceSink {
    /// A trace never committed (an error, a full disk) leaves no temporary file behind.
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

impl TraceSink {
    /// Opens the temporary file for the trace of `dir` in the format and decimation of `output`.
    pub fn create(dir: &Path, output: &OutputSpec) -> Result<Self> {
        let path = dir.join(trace_file_name(output.format));
        crate::outdir::guard(&path)?;
        let tmp = temp_path(&path);
        let file = File::create(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
        let w = BufWriter::with_capacity(1 << 20, file);
        let sink = match output.format {
            TraceFormat::Csv => Sink::Csv(Some(w), None),
            TraceFormat::Arrow => {
                Sink::Arrow(Box::new(ArrowRows { writer: None, file: Some(w), schema: None, cols: Vec::new() }))
            }
        };
        Ok(Self {
            sink,
            every: output.trace_every.max(1),
            k: 0,
            last: Vec::new(),
            last_written: false,
            error: None,
            tmp,
            path,
            rows_written: 0,
            committed: false,
        })
    }

    fn write(&mut self, row: &[f64]) {
        if self.error.is_some() {
            return;
        }
        let r = match &mut self.sink {
            Sink::Csv(_, Some(w)) => w.row(row),
            Sink::Csv(_, None) => Ok(()),
            Sink::Arrow(a) => a.row(row),
        };
        match r {
            Ok(()) => self.rows_written += 1,
            Err(e) => self.error = Some(e),
        }
    }

    /// Rows written so far.
    pub fn rows_written(&self) -> u64 {
        self.rows_written
    }

    /// Flushes, closes and renames the file into place (recorded in the command's manifest);
    /// returns its path. On an error the temporary file is removed.
    pub fn commit(mut self) -> Result<PathBuf> {
        let r = match &mut self.sink {
            Sink::Csv(_, Some(w)) => w.get_mut().flush(),
            Sink::Csv(Some(w), None) => w.flush(),
            Sink::Csv(None, None) => Ok(()),
            Sink::Arrow(a) => a.finish(),
        };
        if let Some(e) = self.error.take() {
            bail!("cannot write {}: {e}", self.tmp.display());
        }
        r.with_context(|| format!("cannot write {}", self.tmp.display()))?;
        // Close the file before the rename.
        self.sink = Sink::Csv(None, None);
        std::fs::rename(&self.tmp, &self.path).with_context(|| format!("cannot write {}", self.path.display()))?;
        self.committed = true;
        record(&self.path);
        Ok(self.path.clone())
    }
}

impl Observer for TraceSink {
    fn start(&mut self, columns: &[String], _rows: usize) {
        self.last = vec![0.0; columns.len()];
        let r = match &mut self.sink {
            Sink::Csv(w, rows) => match w.take() {
                Some(w) => CsvRows::new(w, columns).map(|c| *rows = Some(c)),
                None => Ok(()),
            },
            Sink::Arrow(a) => a.start(columns),
        };
        if let Err(e) = r {
            self.error = Some(e);
        }
    }

    #[inline]
    fn row(&mut self, row: &[f64]) {
        if self.k.is_multiple_of(self.every) {
            self.write(row);
            self.last_written = true;
        } else {
            self.last.copy_from_slice(row);
            self.last_written = false;
        }
        self.k += 1;
    }

    fn finish(&mut self, _termination: &Termination) {
        if !self.last_written && self.k > 0 {
            let last = std::mem::take(&mut self.last);
            self.write(&last);
            self.last = last;
            self.last_written = true;
        }
    }

    #[inline]
    fn stop(&self) -> bool {
        self.error.is_some()
    }
}

/// Most values [`PlotRows`] keeps (16 MB of doubles).
pub const PLOT_VALUES: usize = 2_000_000;

/// A bounded copy of the trace for the plots: every row while the copy holds at most
/// [`PLOT_VALUES`] values, then every 2nd row, every 4th, … (the stride doubles each time the
/// copy fills; the last row is always kept). A built-in study's trace is kept whole.
pub struct PlotRows {
    names: Vec<String>,
    data: Vec<f64>,
    stride: u64,
    k: u64,
    last: Vec<f64>,
    last_kept: bool,
}

impl Default for PlotRows {
    fn default() -> Self {
        Self { names: Vec::new(), data: Vec::new(), stride: 1, k: 0, last: Vec::new(), last_kept: true }
    }
}

impl PlotRows {
    /// The kept rows as a trace.
    pub fn into_trace(mut self) -> Trace {
        if !self.last_kept && !self.names.is_empty() {
            self.data.extend_from_slice(&self.last);
        }
        Trace::from_parts(self.names, self.data)
    }
}

impl Observer for PlotRows {
    fn start(&mut self, columns: &[String], rows: usize) {
        self.names = columns.to_vec();
        self.last = vec![0.0; columns.len()];
        self.data = Vec::with_capacity(rows.saturating_mul(columns.len()).min(PLOT_VALUES + columns.len()));
    }

    #[inline]
    fn row(&mut self, row: &[f64]) {
        let w = self.names.len().max(1);
        if self.k.is_multiple_of(self.stride) {
            if self.data.len() + w > PLOT_VALUES {
                // Keep every other kept row (rows 0, 2 stride, 4 stride, …) and double the stride.
                let rows = self.data.len() / w;
                let mut dst = 0;
                for r in (0..rows).step_by(2) {
                    self.data.copy_within(r * w..(r + 1) * w, dst * w);
                    dst += 1;
                }
                self.data.truncate(dst * w);
                self.stride *= 2;
            }
            if self.k.is_multiple_of(self.stride) {
                self.data.extend_from_slice(row);
                self.last_kept = true;
                self.k += 1;
                return;
            }
        }
        self.last.copy_from_slice(row);
        self.last_kept = false;
        self.k += 1;
    }
}

/// The estimated size of a run's trace: `(rows, columns, bytes)`.
pub fn trace_size(periods: usize, columns: usize, output: &OutputSpec) -> (u64, usize, f64) {
    let rows = output.rows(periods as u64);
    let bpv = match output.format {
        TraceFormat::Csv => CSV_BYTES_PER_VALUE,
        TraceFormat::Arrow => ARROW_BYTES_PER_VALUE,
    };
    (rows, columns, rows as f64 * columns as f64 * bpv)
}

/// Refuses a command whose estimated output (`runs` traces of `periods` periods and `columns`
/// columns each) is over `max_gb` GB, with one line: the size, the limit and how to decimate.
pub fn check_size(
    file: &str,
    periods: usize,
    columns: usize,
    output: &OutputSpec,
    runs: usize,
    max_gb: f64,
) -> Result<()> {
    check_size_of(file, periods, columns, output, runs, max_gb, true)
}

/// As [`check_size`]; `has_output` says whether the scenario kind takes `[output]` (arm
/// scenarios do, teleoperation files do not), which the message then suggests.
pub fn check_size_of(
    file: &str,
    periods: usize,
    columns: usize,
    output: &OutputSpec,
    runs: usize,
    max_gb: f64,
    has_output: bool,
) -> Result<()> {
    let (rows, cols, bytes) = trace_size(periods, columns, output);
    let total = bytes * runs as f64;
    let limit = max_gb * 1e9;
    if total > limit {
        let every = (output.trace_every as f64 * total / limit).ceil().max(2.0);
        let runs_note = if runs > 1 { format!(" for {runs} runs") } else { String::new() };
        if !has_output {
            bail!(
                "{file}: the trace{} would be about {} ({rows} rows x {cols} columns x ~{CSV_BYTES_PER_VALUE} bytes{runs_note}), over the limit of {}: shorten the duration or raise the limit with --max-output-gb (this kind of scenario has no [output] decimation)",
                if runs > 1 { "s" } else { "" },
                fmt_bytes(total),
                fmt_bytes(limit),
            );
        }
        bail!(
            "{file}: the trace{} would be about {} ({rows} rows x {cols} columns x ~{} bytes{runs_note}), over the limit of {}: write every N-th sample with `--set output.trace_every={every:.0}` (or larger), use `--set output.format=\"arrow\"` (8 bytes a value), shorten the duration, or raise the limit with --max-output-gb",
            if runs > 1 { "s" } else { "" },
            fmt_bytes(total),
            match output.format {
                TraceFormat::Csv => CSV_BYTES_PER_VALUE,
                TraceFormat::Arrow => ARROW_BYTES_PER_VALUE,
            },
            fmt_bytes(limit),
        );
    }
    Ok(())
}

/// `1.2 GB`, `350 MB`, `4.0e5 GB`: a size for messages.
pub fn fmt_bytes(b: f64) -> String {
    if b >= 1e14 {
        format!("{:.1e} GB", b / 1e9)
    } else if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.0} MB", b / 1e6)
    } else {
        format!("{:.0} kB", (b / 1e3).max(1.0))
    }
}

pub use crate::outdir::{MANIFEST, OutDir, record};

/// The file to open first in an output folder: `report.html` when there is one, else
/// `report.json`, else `metrics.json`, else `sweep.csv`/`montecarlo.csv`/`summary.json`.
pub fn open_first(dir: &Path) -> Option<PathBuf> {
    ["report.html", "report.json", "metrics.json", "summary.json", "sweep.csv"]
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.is_file())
}

/// Prints (stderr, unless `--quiet`) where the outputs are and which file to open first.
pub fn print_outputs(dir: &Path) {
    if progress::quiet() {
        return;
    }
    match open_first(dir) {
        Some(f) => eprintln!("outputs in {}; open first: {}", dir.display(), f.display()),
        None => eprintln!("outputs in {}", dir.display()),
    }
}

pub mod progress {
    //! Progress bars on stderr (`indicatif`): hidden when stderr is not a terminal or with the
    //! global `--quiet`.
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    use std::io::IsTerminal;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

    static QUIET: AtomicBool = AtomicBool::new(false);

    /// `--quiet`: no bars, no hints on stderr.
    pub fn set_quiet(q: bool) {
        QUIET.store(q, Ordering::Relaxed);
    }

    /// Calls in progress that print nothing ([`Hush`]).
    static HUSHED: AtomicUsize = AtomicUsize::new(0);

    /// While alive, nothing is printed on stdout ([`crate::outln!`], [`crate::out!`]) and, as with
    /// `--quiet`, no bars or hints on stderr (warnings still are): a library caller's quiet call
    /// (`dzlab.reproduce` from Python). Process-wide: output of other calls in progress at the same
    /// time is silenced too.
    pub struct Hush(());

    impl Hush {
        /// Silences the output until dropped.
        pub fn begin() -> Self {
            HUSHED.fetch_add(1, Ordering::Relaxed);
            Hush(())
        }
    }

    impl Drop for Hush {
        fn drop(&mut self) {
            HUSHED.fetch_sub(1, Ordering::Relaxed);
        }
    }

    /// Whether a [`Hush`] is alive.
    pub fn hushed() -> bool {
        HUSHED.load(Ordering::Relaxed) > 0
    }

    /// Whether `--quiet` was given (or a [`Hush`] is alive).
    pub fn quiet() -> bool {
        QUIET.load(Ordering::Relaxed) || hushed()
    }

    fn target() -> ProgressDrawTarget {
        if quiet() || !std::io::stderr().is_terminal() {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        }
    }

    /// A bar over `total` items (`unit`: "runs", "draws"): done / total, rate, ETA.
    pub fn bar(total: u64, unit: &str) -> ProgressBar {
        let b = ProgressBar::with_draw_target(Some(total), target());
        let style =
            ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {unit}  {{rate}}  ETA {{eta}}  {{msg}}"))
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .with_key("rate", |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                    let r = s.per_sec();
                    let _ = if r >= 10.0 { write!(w, "{r:.0}/s") } else { write!(w, "{r:.2}/s") };
                });
        b.set_style(style);
        b
    }

    /// A bar over simulated time (`periods` control periods of `period` s).
    pub fn sim_bar(periods: u64, period: f64) -> ProgressBar {
        let b = ProgressBar::with_draw_target(Some(periods), target());
        let style = ProgressStyle::with_template(&format!(
            "{{bar:40}} {{msg}} / {:.0} s simulated  ETA {{eta}}",
            periods as f64 * period
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar());
        b.set_style(style);
        b
    }

    /// One line on stderr when bars are shown (a stage of a command that prints as it goes).
    pub fn note(msg: &str) {
        if !quiet() && std::io::stderr().is_terminal() {
            eprintln!("{msg}");
        }
    }

    /// A spinner with a message (stages of `reproduce`).
    pub fn stages(first: &str) -> ProgressBar {
        let b = ProgressBar::with_draw_target(None, target());
        b.set_style(
            ProgressStyle::with_template("{spinner} {elapsed} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        b.enable_steady_tick(std::time::Duration::from_millis(120));
        b.set_message(first.to_string());
        b
    }

    /// The engine observer that moves a [`sim_bar`] (every 4096 samples: no work per sample).
    pub struct SimProgress {
        /// The bar.
        pub bar: ProgressBar,
        /// Control period \[s\].
        pub period: f64,
        k: u64,
    }

    impl SimProgress {
        /// Moves `bar`.
        pub fn new(bar: ProgressBar, period: f64) -> Self {
            Self { bar, period, k: 0 }
        }
    }

    impl dzlab_sim::engine::Observer for SimProgress {
        #[inline]
        fn row(&mut self, _row: &[f64]) {
            self.k += 1;
            if self.k.is_multiple_of(4096) && !self.bar.is_hidden() {
                self.bar.set_position(self.k);
                self.bar.set_message(format!("{:.0} s", self.k as f64 * self.period));
            }
        }
        fn finish(&mut self, _termination: &dzlab_sim::engine::Termination) {
            self.bar.finish_and_clear();
        }
    }
}

/// The journal of a many-run command in progress (`sweep`, `montecarlo`): a first line with the
/// command's identity (JSON), then one JSON record per finished run, appended (and flushed) as
/// each finishes, from any thread. An interrupted command continues from it (`--resume`); a
/// completed one removes it.
pub struct Journal {
    path: PathBuf,
    file: std::sync::Mutex<File>,
}

impl Journal {
    /// Starts a journal at `path` with the identity `id`.
    pub fn create(path: &Path, id: &serde_json::Value) -> Result<Self> {
        crate::outdir::guard(path)?;
        std::fs::write(path, serde_json::to_string(id)? + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
        record(path);
        Self::open(path)
    }

    /// Continues the journal at `path`: checks that it was started with the identity `id` (else
    /// the error names the command `what` and the inputs `inputs` that must be the same) and
    /// returns it with the records of the finished runs (a last line cut short by a crash is
    /// ignored).
    pub fn resume<T: serde::de::DeserializeOwned>(
        path: &Path,
        id: &serde_json::Value,
        what: &str,
        inputs: &str,
    ) -> Result<(Self, Vec<T>)> {
        let text = std::fs::read_to_string(path).with_context(|| {
            format!("--resume: {}: cannot read (no interrupted {what} in this folder)", path.display())
        })?;
        let mut lines = text.lines();
        let old: serde_json::Value = lines
            .next()
            .and_then(|l| serde_json::from_str(l).ok())
            .with_context(|| format!("--resume: {}: not a {what} journal", path.display()))?;
        if old != *id {
            bail!(
                "--resume: {} was started with another {inputs}; run the same command, or start anew without --resume",
                path.display()
            );
        }
        let rows = lines.filter_map(|l| serde_json::from_str::<T>(l).ok()).collect();
        Ok((Self::open(path)?, rows))
    }

    fn open(path: &Path) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(Self { path: path.to_path_buf(), file: std::sync::Mutex::new(file) })
    }

    /// Appends one finished run's record (one line, flushed).
    pub fn append<T: serde::Serialize>(&self, record: &T) -> Result<()> {
        let line = serde_json::to_string(record)? + "\n";
        let mut f = self.file.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        f.write_all(line.as_bytes())
            .and_then(|()| f.flush())
            .with_context(|| format!("cannot write {}", self.path.display()))?;
        crate::outdir::record(&self.path);
        Ok(())
    }

    /// Removes the journal of a completed command.
    pub fn remove(self) {
        let Self { path, file } = self;
        drop(file);
        let _ = std::fs::remove_file(path);
    }
}

/// FNV-1a of `bytes` (identifies a scenario's text in a journal).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}
