//! # `dzlab._dzlab`: the Python extension module of dzlab (PyO3 + NumPy)
//!
//! A thin layer over the `dzlab` library: every function here calls the same function the command
//! line calls ([`dzlab::any::prepare_text`], [`dzlab::sweep::plan`], [`dzlab::montecarlo::study`],
//! [`dzlab::report::reproduce`], [`dzlab::teleop_cli::log_from_arrays`]), so a result is the
//! command's result bit for bit and an error is the command's one-line message, raised as
//! `dzlab.DzlabError` (a `ValueError`), and so is a panic (never `PanicException`). Runs release
//! the GIL and Ctrl-C stops them as `KeyboardInterrupt` (`work::interruptible`). Trace columns
//! are not copied: the engine's row-major buffer becomes a NumPy array (rows × columns,
//! [`IntoPyArray`]) and each column is a view into it. The Python package `dzlab` (`python/dzlab/`) wraps this module.

mod work;

use anyhow::Context;
use dzlab::any::{AnyRun, Prepared, prepare_text, strip_montecarlo};
use dzlab::montecarlo::Study;
use dzlab::sweep::Grid;
use dzlab::{Finished, StreamOptions};
use dzlab_sim::Trace;
use dzlab_sim::engine::{Observer, Termination};
use dzlab_sim::scenario::OutputSpec;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{IntoPyDict, PyBool, PyBytes, PyDict, PyFloat, PyInt, PyList, PySlice, PyString, PyTuple};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use work::{interruptible, no_panic};

create_exception!(dzlab, DzlabError, PyValueError, "A dzlab error: the command line's one-line message.");

/// anyhow → `DzlabError` with the command line's one-line text.
pub(crate) fn err(e: anyhow::Error) -> PyErr {
    DzlabError::new_err(dzlab::one_line(&e))
}

/// A JSON value as Python objects (dict, list, int, float, str, bool, None).
fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => u.into_pyobject(py)?.into_any(),
            (_, Some(i)) => i.into_pyobject(py)?.into_any(),
            _ => PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => PyList::new(py, a.iter().map(|x| to_py(py, x)).collect::<PyResult<Vec<_>>>()?)?.into_any(),
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// Whether `v` is a NumPy scalar or array (`np.float64(3.0)`, `np.int64(7)`, `np.bool_`, an
/// `ndarray`): its type's module is `numpy`.
fn is_numpy(v: &Bound<'_, PyAny>) -> bool {
    v.get_type().module().is_ok_and(|m| m.to_cow().is_ok_and(|m| m == "numpy"))
}

/// A Python value as TOML (bool, int, float, str, list/tuple, dict; a NumPy scalar or array as its
/// `tolist()`: an int64 stays an integer, an array becomes a (nested) list).
fn to_toml(v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if is_numpy(v) {
        return to_toml(&v.call_method0("tolist")?);
    }
    if let Ok(b) = v.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            t.insert(k.extract::<String>()?, to_toml(&x)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        return Ok(toml::Value::Array(v.try_iter()?.map(|x| to_toml(&x?)).collect::<PyResult<_>>()?));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    Err(DzlabError::new_err(format!("{}: allowed a bool, number, string, list or dict", v.repr()?)))
}

/// A value of `set=`/`vary=` as the text `--set KEY=VALUE` takes: a string as it is (TOML, or a
/// bare string, as on the command line), anything else as its TOML form.
fn toml_text(v: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(s.to_cow()?.into_owned());
    }
    Ok(match to_toml(v)? {
        // Shortest round-trip digits; TOML needs a point or an exponent in a float.
        toml::Value::Float(x) if x.is_finite() => format!("{x:?}"),
        toml::Value::Float(x) => (if x.is_nan() {
            "nan"
        } else if x > 0.0 {
            "inf"
        } else {
            "-inf"
        })
        .to_string(),
        other => other.to_string(),
    })
}

/// `set=` as `KEY=VALUE` assignments: a dict (values as [`toml_text`]) or a list of strings.
fn assignments(set: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(set) = set else { return Ok(Vec::new()) };
    if set.is_none() {
        return Ok(Vec::new());
    }
    if let Ok(d) = set.cast::<PyDict>() {
        return d.iter().map(|(k, v)| Ok(format!("{}={}", k.extract::<String>()?, toml_text(&v)?))).collect();
    }
    set.try_iter()?.map(|a| a?.extract::<String>()).collect()
}

/// What `__reduce__` returns: the function that rebuilds the object, and its arguments.
type Reduced<'py, A> = (Bound<'py, PyAny>, A);

/// A loaded, validated scenario of any kind (arm, teleoperation).
#[pyclass(frozen, module = "dzlab._dzlab")]
struct Scenario {
    path: PathBuf,
    raw: String,
    set: Vec<String>,
    prepared: Prepared,
}

impl Scenario {
    fn new(path: PathBuf, raw: String, set: Vec<String>) -> anyhow::Result<Self> {
        let prepared = prepare_text(&path, &strip_montecarlo(&raw), &set)?;
        Ok(Self { path, raw, set, prepared })
    }

    fn file(&self) -> String {
        self.path.display().to_string()
    }

    fn text(&self) -> String {
        strip_montecarlo(&self.raw)
    }
}

#[pymethods]
impl Scenario {
    /// The scenario's `name`.
    #[getter]
    fn name(&self) -> String {
        match &self.prepared {
            Prepared::Arm(s) => s.name.clone(),
            Prepared::Teleop(s, _) => s.name.clone(),
        }
    }

    /// `"arm"` (studies A and C, chains) or `"teleop"` (study B).
    #[getter]
    fn kind(&self) -> &'static str {
        match &self.prepared {
            Prepared::Arm(_) => "arm",
            Prepared::Teleop(..) => "teleop",
        }
    }

    /// The file as errors name it.
    #[getter]
    fn path(&self) -> String {
        self.file()
    }

    /// The `KEY=VALUE` overrides applied.
    #[getter]
    fn set(&self) -> Vec<String> {
        self.set.clone()
    }

    /// The file's text (with its `[montecarlo]` table, if any).
    #[getter]
    fn source(&self) -> String {
        self.raw.clone()
    }

    /// Every parameter after the overrides, as `scenario.resolved.toml` has them.
    fn to_toml(&self) -> String {
        match &self.prepared {
            Prepared::Arm(s) => s.to_toml(),
            Prepared::Teleop(s, _) => s.to_toml(),
        }
    }

    /// The same scenario with more overrides (applied after these).
    #[pyo3(signature = (set))]
    fn with_set(&self, set: &Bound<'_, PyAny>) -> PyResult<Scenario> {
        no_panic(|| {
            let mut all = self.set.clone();
            all.extend(assignments(Some(set))?);
            Scenario::new(self.path.clone(), self.raw.clone(), all).map_err(err)
        })
    }

    /// Runs it as `dzlab run` does (the GIL is released while it runs; Ctrl-C raises
    /// `KeyboardInterrupt`): `[output] trace_every` decimates the trace kept (rows `0, N, 2N, …`
    /// and the last, as trace.csv has them), `[output] format` is the file `write` writes, and a
    /// run whose trace file would be over `max_output_gb` GB is refused before it starts, with
    /// the command's message.
    #[pyo3(signature = (max_output_gb = dzlab::stream::DEFAULT_MAX_OUTPUT_GB))]
    fn run(&self, py: Python<'_>, max_output_gb: f64) -> PyResult<Run> {
        no_panic(|| {
            let (p, file) = (self.prepared.clone(), self.file());
            let r = interruptible(py, move || run_any(p, &file, max_output_gb))?;
            Run::new(py, self.file(), r)
        })
    }

    fn __repr__(&self) -> String {
        format!("<dzlab.Scenario {} ({}, {})>", self.name(), self.kind(), self.file())
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Reduced<'py, (String, String, Vec<String>)>> {
        let f = py.import("dzlab._dzlab")?.getattr("_scenario")?;
        Ok((f, (self.file(), self.raw.clone(), self.set.clone())))
    }
}

/// The run of `dzlab run` without its folder: an arm scenario as [`dzlab::execute_streamed`] runs
/// it (metrics row by row, the interrupt flag polled), its trace decimated per `[output]` in
/// memory ([`Decimated`]); a teleoperation scenario through [`Prepared::run_to`]. Both refused
/// first, as the command does, when the trace file would be over `max_gb` GB.
fn run_any(p: Prepared, file: &str, max_gb: f64) -> anyhow::Result<AnyRun> {
    match p {
        Prepared::Arm(sc) => Ok(AnyRun::Arm(run_arm(sc, file, max_gb)?)),
        teleop @ Prepared::Teleop(..) => {
            let (periods, cols, output) = teleop.trace_shape(file)?;
            dzlab::stream::check_size_of(file, periods, cols, &output, 1, max_gb, false)?;
            teleop.run_to(file, None, &StreamOptions { max_output_gb: None, plot_rows: false, progress: false })
        }
    }
}

/// [`dzlab::execute_streamed`]'s run (the same observers, the same replay for the steady-state
/// window of an early stop) with the trace kept as its `TraceSink` writes it, in memory.
fn run_arm(scenario: dzlab_sim::Scenario, file: &str, max_gb: f64) -> anyhow::Result<Finished> {
    use dzlab_sim::engine::StopAfter;
    use dzlab_sim::metrics::OnlineMetrics;
    let built = scenario.build_arm(file).map_err(|e| anyhow::anyhow!("{e}"))?;
    let sim = *built.sim();
    dzlab::stream::check_size(file, sim.periods, built.columns().len(), &scenario.output, 1, max_gb)?;
    let end = sim.periods as f64 * sim.control_period;
    let new_metrics = |end: f64| OnlineMetrics::with_end(built.joints(), *built.metrics(), end);
    let mut online = new_metrics(end);
    let mut kept = Decimated::new(&scenario.output, sim.periods as u64);
    let mut interrupt = dzlab::stream::Interrupt;
    let (termination, crossings) = built.run_watched(&mut [&mut online, &mut interrupt, &mut kept]);
    if dzlab::stream::interrupted() {
        // A Ctrl-C: the call raises KeyboardInterrupt (no replay for the metrics of a dropped run).
        anyhow::bail!("interrupted");
    }
    if !online.window_known() {
        let mut again = new_metrics(online.last_time());
        let mut stop = StopAfter::new(online.rows());
        built.run_observed(&mut [&mut again, &mut stop]);
        online = again;
    }
    let mut metrics = online.finish_metrics(&scenario.name, built.kind().as_str(), termination.kind());
    if let Termination::Interrupted { t } = termination {
        metrics.interrupted_at_s = Some(t);
    }
    metrics.joint_limits = crossings;
    Ok(Finished {
        scenario,
        output: dzlab_sim::RunOutput { trace: kept.into_trace(), termination },
        metrics,
        loop_check: built.loop_check().copied(),
    })
}

/// Values preallocated for a decimated trace at most (beyond, the buffer grows as it fills).
const PREALLOCATED_VALUES: u64 = 1 << 24;

/// The rows [`dzlab::stream::TraceSink`] writes (`0, N, 2N, …` for `[output] trace_every = N`,
/// and always the last), kept in one row-major buffer.
struct Decimated {
    every: u64,
    expected_rows: u64,
    k: u64,
    names: Vec<String>,
    data: Vec<f64>,
    last: Vec<f64>,
    last_kept: bool,
}

impl Decimated {
    fn new(output: &OutputSpec, periods: u64) -> Self {
        Self {
            every: output.trace_every.max(1),
            expected_rows: output.rows(periods),
            k: 0,
            names: Vec::new(),
            data: Vec::new(),
            last: Vec::new(),
            last_kept: true,
        }
    }

    fn into_trace(self) -> Trace {
        Trace::from_parts(self.names, self.data)
    }
}

impl Observer for Decimated {
    fn start(&mut self, columns: &[String], _rows: usize) {
        self.names = columns.to_vec();
        self.last = vec![0.0; columns.len()];
        let values = self.expected_rows.saturating_mul(columns.len() as u64).min(PREALLOCATED_VALUES);
        self.data = Vec::with_capacity(usize::try_from(values).unwrap_or(0));
    }

    #[inline]
    fn row(&mut self, row: &[f64]) {
        if self.k.is_multiple_of(self.every) {
            self.data.extend_from_slice(row);
            self.last_kept = true;
        } else {
            self.last.copy_from_slice(row);
            self.last_kept = false;
        }
        self.k += 1;
    }

    fn finish(&mut self, _termination: &Termination) {
        if !self.last_kept && self.k > 0 {
            self.data.extend_from_slice(&self.last);
            self.last_kept = true;
        }
    }
}

/// Writes an arm run's folder as `dzlab run` does: the trace through the command's
/// [`dzlab::stream::TraceSink`] (`[output] format`; the rows are decimated already), the other
/// format's trace file removed, then [`dzlab::write_run_meta`].
fn write_arm(dir: &Path, f: &Finished, names: &[String], data: &[f64]) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let format = f.scenario.output.format;
    let mut sink = dzlab::stream::TraceSink::create(dir, &OutputSpec { trace_every: 1, format })?;
    let w = names.len().max(1);
    sink.start(names, data.len() / w);
    for row in data.chunks_exact(w) {
        sink.row(row);
    }
    sink.finish(&f.output.termination);
    sink.commit()?;
    // A trace of the other format from an earlier run is removed by the folder's manifest (when
    // dzlab wrote it and it is unchanged), as `dzlab run` does.
    dzlab::write_run_meta(dir, f)
}

/// A finished run: the trace, the metrics and why it stopped.
#[pyclass(frozen, module = "dzlab._dzlab")]
struct Run {
    file: String,
    /// The run, its trace moved out into `array` (the column names stay); `None` in a Run restored
    /// from a pickle (it has the trace and metrics, and `write` refuses).
    run: Mutex<Option<AnyRun>>,
    name: String,
    termination: String,
    message: String,
    names: Vec<String>,
    /// The trace, rows × columns, owning the buffer the engine recorded into.
    array: Py<PyArray2<f64>>,
    trace: PyOnceLock<Py<PyDict>>,
    metrics: PyOnceLock<Py<PyAny>>,
}

/// The trace of a run, moved out (an empty trace with the same columns is left).
fn trace_mut(r: &mut AnyRun) -> &mut Trace {
    match r {
        AnyRun::Arm(f) => &mut f.output.trace,
        AnyRun::Teleop { run, .. } => &mut run.trace,
    }
}

impl Run {
    fn new(py: Python<'_>, file: String, mut run: AnyRun) -> PyResult<Self> {
        let tr = trace_mut(&mut run);
        let names = tr.names().to_vec();
        let (_, data) = std::mem::replace(tr, Trace::from_parts(names.clone(), Vec::new())).into_parts();
        let rows = data.len() / names.len().max(1);
        // Zero copy: NumPy takes the Vec the engine recorded into.
        let array = Array2::from_shape_vec((rows, names.len()), data)
            .map_err(|e| DzlabError::new_err(format!("trace shape: {e}")))?
            .into_pyarray(py)
            .unbind();
        Ok(Run {
            file,
            name: run.name().to_string(),
            termination: run.termination().kind().to_string(),
            message: run.termination().describe(),
            run: Mutex::new(Some(run)),
            names,
            array,
            trace: PyOnceLock::new(),
            metrics: PyOnceLock::new(),
        })
    }
}

#[pymethods]
impl Run {
    /// The columns of `trace.csv` (`t`, then per joint `q_j, dq_j, qref_j, u_j, tau_j`, then the
    /// controller's channels) as a dict of 1-D float64 arrays, in column order: views into
    /// `array` (no copy; strided, `numpy.ascontiguousarray` for a packed copy).
    #[getter]
    fn trace<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = self.trace.get_or_try_init(py, || -> PyResult<Py<PyDict>> {
            let a = self.array.bind(py);
            let d = PyDict::new(py);
            let all = PySlice::full(py);
            for (j, name) in self.names.iter().enumerate() {
                d.set_item(name, a.get_item((&all, j))?)?;
            }
            Ok(d.unbind())
        })?;
        Ok(d.bind(py).clone())
    }

    /// The whole trace as one float64 array, rows × columns (the engine's buffer, not a copy).
    #[getter]
    fn array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.array.bind(py).clone()
    }

    /// The column names, in order.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.names.clone()
    }

    /// metrics.json's content.
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self.metrics.get_or_try_init(py, || -> PyResult<Py<PyAny>> {
            let run = self.run.lock().map_err(|_| DzlabError::new_err("run poisoned"))?;
            let v = run.as_ref().ok_or_else(|| DzlabError::new_err("run: no metrics"))?.metrics_json().map_err(err)?;
            Ok(to_py(py, &v)?.unbind())
        })?;
        Ok(m.bind(py).clone())
    }

    /// `"completed"`, `"diverged"` or `"non_finite"`.
    #[getter]
    fn termination(&self) -> String {
        self.termination.clone()
    }

    /// Why it stopped, in words (with the time and state for an early stop).
    #[getter]
    fn message(&self) -> String {
        self.message.clone()
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.name.clone()
    }

    /// Raises `DzlabError` (the command line's message) unless the run completed.
    fn check(&self) -> PyResult<()> {
        if self.termination == "completed" {
            return Ok(());
        }
        Err(DzlabError::new_err(format!("{}: {}", self.file, self.message)))
    }

    /// Writes trace.csv (an arm run: or trace.arrow, per `[output] format`, the other one
    /// removed), metrics.json and scenario.resolved.toml into `out`, as `dzlab run` (arm runs,
    /// teleoperation stage 2) or `dzlab sweep --traces` (stage 1: its metrics.json holds the
    /// estimates; `dzlab run` writes params.toml) write them.
    fn write(&self, py: Python<'_>, out: PathBuf) -> PyResult<()> {
        no_panic(|| {
            let data = self.array.bind(py).readonly().as_slice().map_err(|e| err(anyhow::anyhow!("{e}")))?.to_vec();
            interruptible(py, || {
                // The CLI's output-folder contract: refusals, lock, manifest of what was written.
                let od = dzlab::outdir::OutDir::begin(&out)?;
                let mut guard = self.run.lock().map_err(|_| anyhow::anyhow!("run poisoned"))?;
                let Some(run) = guard.as_mut() else {
                    anyhow::bail!(
                        "{}: a Run restored from a pickle keeps its trace and metrics, not what write() needs: \
                         write it where it ran, or run the scenario again",
                        self.file
                    );
                };
                if let AnyRun::Arm(f) = &*run {
                    write_arm(&out, f, &self.names, &data)?;
                    od.finish(true)?;
                    return Ok(());
                }
                let trace = Trace::from_parts(self.names.clone(), data);
                let empty = std::mem::replace(trace_mut(run), trace);
                let r = run.write(&out);
                *trace_mut(run) = empty;
                r?;
                od.finish(true)?;
                Ok(())
            })
        })
    }

    /// The trace as a `pandas.DataFrame` (pandas must be installed).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pd = py.import("pandas")?;
        let kw = PyDict::new(py);
        kw.set_item("columns", self.columns())?;
        pd.getattr("DataFrame")?.call((self.array.bind(py),), Some(&kw))
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.array.bind(py).shape()[0]
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!("<dzlab.Run {}: {} rows, {}>", self.name, self.__len__(py), self.termination)
    }

    /// Pickles (Dask, multiprocessing) as its trace array, columns, metrics, termination and
    /// message; the restored Run has them all, and its `write` refuses (it needs the run itself).
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<
        Reduced<'py, (String, String, String, String, Vec<String>, Bound<'py, PyArray2<f64>>, Bound<'py, PyAny>)>,
    > {
        let f = py.import("dzlab._dzlab")?.getattr("_run_state")?;
        let state = (
            self.file.clone(),
            self.name.clone(),
            self.termination.clone(),
            self.message.clone(),
            self.names.clone(),
            self.array.bind(py).clone(),
            self.metrics(py)?,
        );
        Ok((f, state))
    }
}

/// CSV cells as NumPy arrays: `int64` for `draw`/`run`, `float64` where every cell is a number or
/// empty (NaN), else a list of strings.
fn table<'py>(py: Python<'py>, records: &[Vec<String>], strings: &[&str]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let Some((header, rows)) = records.split_first() else { return Ok(d) };
    for (i, name) in header.iter().enumerate() {
        let cells: Vec<&str> = rows.iter().map(|r| r[i].as_str()).collect();
        if name == "draw" || name == "run" {
            let v: Vec<i64> = cells.iter().map(|c| c.parse().unwrap_or(-1)).collect();
            d.set_item(name, v.into_pyarray(py))?;
            continue;
        }
        let floats: Option<Vec<f64>> = (!strings.contains(&name.as_str()))
            .then(|| cells.iter().map(|c| if c.is_empty() { Some(f64::NAN) } else { c.parse().ok() }).collect())
            .flatten();
        match floats {
            Some(v) => d.set_item(name, v.into_pyarray(py))?,
            None => d.set_item(name, PyList::new(py, cells)?)?,
        }
    }
    Ok(d)
}

fn to_pandas<'py>(py: Python<'py>, t: Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
    py.import("pandas")?.getattr("DataFrame")?.call1((t,))
}

/// A finished sweep: sweep.csv as arrays (`table`), sweep.json (`rows`).
#[pyclass(frozen, module = "dzlab._dzlab")]
struct SweepResult {
    grid: Grid,
}

#[pymethods]
impl SweepResult {
    /// sweep.csv's columns: `run`, the varied keys (float64 when every value is a number, else
    /// the TOML texts), `termination`, the metric columns (float64, NaN where empty).
    #[getter]
    fn table<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table(py, &self.grid.csv_records(), &["termination"])
    }

    /// sweep.json's content: per run `{"values": {...}, "metrics": {...}}`.
    #[getter]
    fn rows<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.grid.json())
    }

    /// The varied keys and their values (TOML texts).
    #[getter]
    fn axes(&self) -> Vec<(String, Vec<String>)> {
        self.grid.axes.clone()
    }

    /// `table` as a `pandas.DataFrame`.
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_pandas(py, self.table(py)?)
    }

    /// sweep.csv's text, as `dzlab sweep` writes it.
    fn to_csv(&self) -> PyResult<String> {
        csv_text(&self.grid.csv_records())
    }

    fn __len__(&self) -> usize {
        self.grid.rows.len()
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Reduced<'py, (Bound<'py, PyBytes>,)>> {
        let state = serde_json::to_vec(&self.grid).map_err(|e| err(e.into()))?;
        Ok((py.import("dzlab._dzlab")?.getattr("_sweep_state")?, (PyBytes::new(py, &state),)))
    }
}

fn csv_text(records: &[Vec<String>]) -> PyResult<String> {
    let mut w = csv_writer();
    for r in records {
        w.write_record(r).map_err(|e| err(e.into()))?;
    }
    String::from_utf8(w.into_inner().map_err(|e| err(anyhow::anyhow!("{e}")))?).map_err(|e| err(e.into()))
}

fn csv_writer() -> csv::Writer<Vec<u8>> {
    csv::Writer::from_writer(Vec::new())
}

/// A finished Monte Carlo study: montecarlo.csv as arrays (`table`), montecarlo.json's rows
/// (`rows`), summary.json (`summary`).
#[pyclass(frozen, module = "dzlab._dzlab")]
struct MonteCarlo {
    study: Study,
    /// The scenario file's text (with its `[montecarlo]` table), for `rerun`.
    raw: Option<String>,
}

#[pymethods]
impl MonteCarlo {
    /// montecarlo.csv's columns: `draw` (int64), the drawn values, `termination`, the metric
    /// columns (float64, NaN where empty), `error` (strings).
    #[getter]
    fn table<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table(py, &self.study.csv_records(), &["termination", "error"])
    }

    /// montecarlo.json's `rows`: per draw its values, termination, error and full metrics.
    #[getter]
    fn rows<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut j = self.study.json();
        to_py(py, &j["rows"].take())
    }

    /// summary.json's content.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.study.summary())
    }

    /// The summary as `dzlab montecarlo` prints it (rates with their 95 % Wilson intervals, then
    /// quantiles).
    fn summary_text(&self) -> String {
        dzlab::montecarlo::summary_text(&self.study.summary())
    }

    /// First draw.
    #[getter]
    fn start(&self) -> u64 {
        self.study.start
    }

    /// Number of draws.
    #[getter]
    fn draws(&self) -> u64 {
        self.study.draws
    }

    /// Seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.study.seed
    }

    /// `table` as a `pandas.DataFrame`.
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_pandas(py, self.table(py)?)
    }

    /// montecarlo.csv's text, as `dzlab montecarlo` writes it.
    fn to_csv(&self) -> PyResult<String> {
        csv_text(&self.study.csv_records())
    }

    /// Writes montecarlo.csv, montecarlo.json and summary.json into `out`, as the command does.
    fn write(&self, out: PathBuf) -> PyResult<()> {
        let w = || -> anyhow::Result<()> {
            // The CLI's output-folder contract: refusals, lock, manifest of what was written.
            let od = dzlab::outdir::OutDir::begin(&out)?;
            let write = dzlab::stream::write_atomic;
            write(
                out.join("montecarlo.csv"),
                csv_text(&self.study.csv_records()).map_err(|e| anyhow::anyhow!("{e}"))?,
            )?;
            write(out.join("montecarlo.json"), serde_json::to_string_pretty(&self.study.json())? + "\n")?;
            write(out.join("summary.json"), serde_json::to_string_pretty(&self.study.summary())? + "\n")?;
            od.finish(true)?;
            Ok(())
        };
        w().map_err(err)
    }

    fn __len__(&self) -> usize {
        self.study.rows.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "<dzlab.MonteCarlo {}: draws {}..{}, seed {}>",
            self.study.file,
            self.study.start,
            self.study.start + self.study.draws,
            self.study.seed
        )
    }

    /// The draws that did not complete, in draw order: `{"draw", "termination", "why"}` (`why`:
    /// the loader's message of an `invalid` draw, else where the run stopped). `rerun(draw)` runs
    /// one again with its trace.
    #[getter]
    fn failed<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v: Vec<Value> = self
            .study
            .rows
            .iter()
            .filter_map(|r| {
                r.why_failed().map(|why| serde_json::json!({"draw": r.draw, "termination": r.termination, "why": why}))
            })
            .collect();
        to_py(py, &Value::Array(v))
    }

    /// Per joint (`"joint_1"`, …; arm kinds), the draws whose joint converged (summary.json's
    /// `convergence` rates count them).
    #[getter]
    fn converged_draws<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let joints = self.study.rows.iter().filter_map(|r| r.converged.as_ref().map(Vec::len)).max().unwrap_or(0);
        (0..joints)
            .map(|j| {
                let draws = self
                    .study
                    .rows
                    .iter()
                    .filter(|r| {
                        r.termination != "invalid" && r.converged.as_ref().is_some_and(|c| c.get(j) == Some(&true))
                    })
                    .map(|r| r.draw)
                    .collect();
                (format!("joint_{}", j + 1), draws)
            })
            .collect::<Vec<(String, Vec<u64>)>>()
            .into_py_dict(py)
    }

    /// Per metric of summary.json's `metrics`, the draws its count, quantiles and mean are taken
    /// over: the draws that ran and have a value (a convergence time: those that converged).
    #[getter]
    fn quantile_draws<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.study.quantile_draws().into_py_dict(py)
    }

    /// Draw `draw` again, alone and with its trace, as `dzlab montecarlo FILE --start DRAW --draws
    /// 1 --traces` runs it (the same drawn values and overrides): its metrics are the draw's row's.
    #[pyo3(signature = (draw, max_output_gb = dzlab::stream::DEFAULT_MAX_OUTPUT_GB))]
    fn rerun(&self, py: Python<'_>, draw: i128, max_output_gb: f64) -> PyResult<Run> {
        no_panic(|| {
            let s = &self.study;
            let last = s.start + s.draws - 1;
            let draw = in_range("draw", draw, s.start, last)?;
            let raw = self.raw.clone().ok_or_else(|| DzlabError::new_err("rerun: this study has no scenario text"))?;
            let (file, set, dists, seed) = (s.file.clone(), s.set.clone(), s.dists.clone(), s.seed);
            let f = file.clone();
            let r = interruptible(py, move || {
                // The study's message of a draw it could not make (its row's `error`).
                let values = dzlab::montecarlo::draw_values(seed, draw, &dists).map_err(anyhow::Error::msg)?;
                let sets = dzlab::montecarlo::draw_overrides(&set, &dists, &values);
                let p = prepare_text(Path::new(&f), &strip_montecarlo(&raw), &sets)?;
                run_any(p, &f, max_output_gb)
            })?;
            Run::new(py, file, r)
        })
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Reduced<'py, (Bound<'py, PyBytes>, Option<String>)>> {
        let state = serde_json::to_vec(&self.study).map_err(|e| err(e.into()))?;
        Ok((py.import("dzlab._dzlab")?.getattr("_montecarlo_state")?, (PyBytes::new(py, &state), self.raw.clone())))
    }
}

/// Loads a scenario file (`path`) or a scenario text (`text`, named `name` in messages; files it
/// names are read relative to the current folder) with the overrides `set`.
#[pyfunction]
#[pyo3(signature = (path=None, text=None, set=None, name=None))]
fn load(
    path: Option<PathBuf>,
    text: Option<String>,
    set: Option<&Bound<'_, PyAny>>,
    name: Option<String>,
) -> PyResult<Scenario> {
    no_panic(|| {
        let set = assignments(set)?;
        let (path, raw) = match (path, text) {
            (Some(p), None) => {
                let raw = std::fs::read_to_string(&p)
                    .map_err(|e| DzlabError::new_err(format!("{}: cannot read: {e}", p.display())))?;
                (p, raw)
            }
            (None, Some(t)) => (PathBuf::from(name.unwrap_or_else(|| "<string>".into())), t),
            _ => return Err(DzlabError::new_err("load: give a path or a text (not both)")),
        };
        Scenario::new(path, raw, set).map_err(err)
    })
}

/// A built-in scenario file (e.g. `ffsgr_rasmc.toml`; the same files as `scenarios/`).
#[pyfunction]
#[pyo3(signature = (name, set=None))]
fn builtin(name: &str, set: Option<&Bound<'_, PyAny>>) -> PyResult<Scenario> {
    no_panic(|| {
        let f =
            dzlab_sim::studies::StudyInputs::builtin().read(name).map_err(|e| DzlabError::new_err(e.to_string()))?;
        Scenario::new(PathBuf::from(f.file), f.text, assignments(set)?).map_err(err)
    })
}

/// The names of the built-in scenarios `builtin` loads (the top-level files of `scenarios/`,
/// embedded in the module: [`dzlab_sim::inputs::builtin_scenarios`]), sorted.
#[pyfunction]
fn scenarios() -> Vec<&'static str> {
    dzlab_sim::inputs::builtin_scenarios()
}

/// A scenario from a dict (the TOML tables as nested dicts).
#[pyfunction]
#[pyo3(signature = (table, set=None, name=None))]
fn from_dict(table: &Bound<'_, PyDict>, set: Option<&Bound<'_, PyAny>>, name: Option<String>) -> PyResult<Scenario> {
    no_panic(|| {
        let toml::Value::Table(t) = to_toml(table.as_any())? else { unreachable!("a dict is a table") };
        let text = toml::to_string(&t).map_err(|e| DzlabError::new_err(format!("from_dict: {e}")))?;
        Scenario::new(PathBuf::from(name.unwrap_or_else(|| "<dict>".into())), text, assignments(set)?).map_err(err)
    })
}

#[pyfunction]
fn _scenario(path: PathBuf, raw: String, set: Vec<String>) -> PyResult<Scenario> {
    Scenario::new(path, raw, set).map_err(err)
}

/// The files `scenario` reads when it is loaded and built (a URDF or DH model, a CSV table, a
/// stage-1 parameters file): `(path as the scenario names it, text)`, for a Dask task to carry.
/// A scenario that does not build lists what it read up to its error.
#[pyfunction]
fn _files(py: Python<'_>, scenario: PyRef<'_, Scenario>) -> PyResult<Vec<(String, String)>> {
    let (path, text, set, file) = (scenario.path.clone(), scenario.text(), scenario.set.clone(), scenario.file());
    let files = interruptible(py, move || {
        let ((), files) = dzlab_sim::file::record(|| {
            if let Ok(Prepared::Arm(sc)) = prepare_text(&path, &text, &set) {
                let _ = sc.build_arm(&file);
            }
        });
        Ok(files)
    })?;
    Ok(files.into_iter().map(|(p, t)| (p.display().to_string(), t)).collect())
}

/// Texts standing in for files, process-wide, until `close()` ([`dzlab_sim::file::Overlay`]).
#[pyclass(module = "dzlab._dzlab")]
struct FileOverlay {
    held: Mutex<Option<dzlab_sim::file::Overlay>>,
}

#[pymethods]
impl FileOverlay {
    /// Withdraws the texts (the files on disk are read again).
    fn close(&self) {
        drop(self.held.lock().unwrap_or_else(std::sync::PoisonError::into_inner).take());
    }
}

/// Makes `files` (`(path, text)` pairs, as [`_files`] lists them) stand in for those files until
/// the returned object's `close()`: a Dask worker runs a scenario whose files it does not have.
#[pyfunction]
fn _overlay(files: Vec<(String, String)>) -> PyResult<FileOverlay> {
    let o = dzlab_sim::file::Overlay::new(files.into_iter().map(|(p, t)| (PathBuf::from(p), t)))
        .map_err(DzlabError::new_err)?;
    Ok(FileOverlay { held: Mutex::new(Some(o)) })
}

#[pyfunction]
fn _sweep_state(state: &[u8]) -> PyResult<SweepResult> {
    Ok(SweepResult { grid: serde_json::from_slice(state).map_err(|e| err(e.into()))? })
}

#[pyfunction]
#[pyo3(signature = (state, raw=None))]
fn _montecarlo_state(state: &[u8], raw: Option<String>) -> PyResult<MonteCarlo> {
    Ok(MonteCarlo { study: serde_json::from_slice(state).map_err(|e| err(e.into()))?, raw })
}

#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn _run_state(
    py: Python<'_>,
    file: String,
    name: String,
    termination: String,
    message: String,
    names: Vec<String>,
    array: Bound<'_, PyArray2<f64>>,
    metrics: Bound<'_, PyAny>,
) -> PyResult<Run> {
    if array.shape()[1] != names.len() {
        return Err(DzlabError::new_err(format!(
            "Run state: {} columns named, the array has {}",
            names.len(),
            array.shape()[1]
        )));
    }
    let r = Run {
        file,
        run: Mutex::new(None),
        name,
        termination,
        message,
        names,
        array: array.unbind(),
        trace: PyOnceLock::new(),
        metrics: PyOnceLock::new(),
    };
    let _ = r.metrics.set(py, metrics.unbind());
    Ok(r)
}

/// `vary=` as `KEY=V1,V2,...` specs: a dict of key → list of values, or a list of strings.
fn vary_specs(vary: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    if let Ok(d) = vary.cast::<PyDict>() {
        return d
            .iter()
            .map(|(k, vs)| {
                let vals = vs.try_iter()?.map(|v| toml_text(&v?)).collect::<PyResult<Vec<_>>>()?;
                Ok(format!("{}={}", k.extract::<String>()?, vals.join(",")))
            })
            .collect();
    }
    vary.try_iter()?.map(|a| a?.extract::<String>()).collect()
}

/// The number of runs of a grid, every combination validated (as `dzlab sweep` does first).
#[pyfunction]
fn sweep_size(py: Python<'_>, scenario: &Scenario, vary: &Bound<'_, PyAny>) -> PyResult<usize> {
    let specs = vary_specs(vary)?;
    let (path, text, set) = (scenario.path.clone(), scenario.text(), scenario.set.clone());
    interruptible(py, move || dzlab::sweep::plan(&path, &text, &set, &specs, None)).map(|p| p.runs.len())
}

/// `dzlab sweep`: the scenario over the product of `vary` (runs `start .. stop` of the grid, all
/// by default), in parallel.
#[pyfunction]
#[pyo3(signature = (scenario, vary, start=None, stop=None))]
fn sweep(
    py: Python<'_>,
    scenario: &Scenario,
    vary: &Bound<'_, PyAny>,
    start: Option<usize>,
    stop: Option<usize>,
) -> PyResult<SweepResult> {
    let specs = vary_specs(vary)?;
    let (path, text, set, file) = (scenario.path.clone(), scenario.text(), scenario.set.clone(), scenario.file());
    let grid = interruptible(py, move || -> anyhow::Result<Grid> {
        let range = match (start, stop) {
            (None, None) => None,
            (a, b) => Some(a.unwrap_or(0)..b.map_or_else(|| dzlab::sweep::size(&specs), Ok)?),
        };
        let first = range.as_ref().map_or(0, |r| r.start);
        let plan = dzlab::sweep::plan(&path, &text, &set, &specs, range)?;
        Ok(dzlab::sweep::run_plan(plan, first, &file, None)?.0)
    })?;
    Ok(SweepResult { grid })
}

/// Joins sweeps of consecutive run ranges of one grid.
#[pyfunction]
fn merge_sweeps(parts: Vec<PyRef<'_, SweepResult>>) -> PyResult<SweepResult> {
    no_panic(|| Ok(SweepResult { grid: Grid::merge(parts.iter().map(|p| p.grid.clone()).collect()).map_err(err)? }))
}

/// `dist=` as `--draw KEY=DIST` specs: a dict of key → distribution string, or a list of strings.
fn draw_specs(dist: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(dist) = dist else { return Ok(Vec::new()) };
    if dist.is_none() {
        return Ok(Vec::new());
    }
    if let Ok(d) = dist.cast::<PyDict>() {
        return d.iter().map(|(k, v)| Ok(format!("{}={}", k.extract::<String>()?, v.extract::<String>()?))).collect();
    }
    dist.try_iter()?.map(|a| a?.extract::<String>()).collect()
}

/// An integer argument `name` in `lo ..= hi` (a negative or too large one named, with its range).
fn in_range(name: &str, v: i128, lo: u64, hi: u64) -> PyResult<u64> {
    u64::try_from(v)
        .ok()
        .filter(|x| (lo..=hi).contains(x))
        .ok_or_else(|| DzlabError::new_err(format!("{name} = {v}: allowed {lo} ..= {hi}")))
}

/// `montecarlo`'s `draws` (1 ..= [`dzlab::montecarlo::MAX_DRAWS`]), `start` and `seed` (≥ 0)
/// checked; `dzlab.distributed.montecarlo` checks them with it before it splits the draws.
#[pyfunction]
fn _montecarlo_args(draws: i128, start: i128, seed: i128) -> PyResult<(u64, u64, u64)> {
    Ok((
        in_range("draws", draws, 1, dzlab::montecarlo::MAX_DRAWS)?,
        in_range("start", start, 0, u64::MAX)?,
        in_range("seed", seed, 0, u64::MAX)?,
    ))
}

/// `dzlab montecarlo`: draws `start .. start + draws` with the scenario's `[montecarlo.draws]` and
/// `dist` (which wins on the same key), in parallel; `batch = false` runs every draw on its own
/// (`--no-batch`; the same bits either way).
#[pyfunction]
#[pyo3(signature = (scenario, draws, seed, dist=None, start=0, batch=true))]
fn montecarlo(
    py: Python<'_>,
    scenario: &Scenario,
    draws: i128,
    seed: i128,
    dist: Option<&Bound<'_, PyAny>>,
    start: i128,
    batch: bool,
) -> PyResult<MonteCarlo> {
    let (draws, start, seed) = _montecarlo_args(draws, start, seed)?;
    let specs = draw_specs(dist)?;
    let (path, raw, set) = (scenario.path.clone(), scenario.raw.clone(), scenario.set.clone());
    let text = raw.clone();
    let study = interruptible(py, move || {
        dzlab::montecarlo::study(&path, &text, &set, &specs, draws, start, seed, None, false, batch)
    })?;
    Ok(MonteCarlo { study, raw: Some(raw) })
}

/// Joins studies of consecutive draw ranges of one setup into the whole study.
#[pyfunction]
fn merge_montecarlo(parts: Vec<PyRef<'_, MonteCarlo>>) -> PyResult<MonteCarlo> {
    no_panic(|| {
        let raw = parts.iter().find_map(|p| p.raw.clone());
        Ok(MonteCarlo { study: Study::merge(parts.iter().map(|p| p.study.clone()).collect()).map_err(err)?, raw })
    })
}

/// Offline dead-zone identification (study B's stage-1 RLS) from arrays: `t` (n,), `u` and `q`
/// (n, 2): the command held from each sample on and the measured angle of both joints. Raises
/// `DzlabError` when a direction was not identified (not excited, drive saturated, interval too
/// wide: its 95 % interval not within `estimator.identified_within`), as `dzlab identify` exits
/// non-zero, unless `allow_partial=True` (the result's `unidentified` lists them,
/// and so does the file written to `out`).
#[pyfunction]
#[pyo3(signature = (t, u, q, scenario=None, arm="master", out=None, allow_partial=false))]
fn identify<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    u: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    scenario: Option<PathBuf>,
    arm: &str,
    out: Option<PathBuf>,
    allow_partial: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let master = match arm {
        "master" => true,
        "slave" => false,
        other => return Err(DzlabError::new_err(format!("arm = {other:?}: allowed \"master\" or \"slave\""))),
    };
    let pairs = |a: &PyReadonlyArray2<'py, f64>, name: &str| -> PyResult<Vec<[f64; 2]>> {
        let v = a.as_array();
        if v.ncols() != 2 {
            return Err(DzlabError::new_err(format!("identify: {name} has shape {:?}: allowed (n, 2)", v.shape())));
        }
        Ok(v.rows().into_iter().map(|r| [r[0], r[1]]).collect())
    };
    let (t, u, q) = (t.as_array().to_vec(), pairs(&u, "u")?, pairs(&q, "q")?);
    let r = interruptible(py, move || -> anyhow::Result<Value> {
        let settings = dzlab::teleop_cli::identify_settings(scenario.as_deref())?;
        let log = dzlab::teleop_cli::log_from_arrays(&t, &u, &q)?;
        dzlab_sim::teleop::identify::check_length(&log, "identify", settings.window)?;
        let r = dzlab_sim::teleop::identify::identify(&log, &settings);
        if r.interrupted_at.is_some() {
            anyhow::bail!("interrupted"); // the caller raises KeyboardInterrupt; nothing written
        }
        let p = dzlab_sim::teleop::identify::to_params(&r, master, "dzlab.identify (Python arrays)");
        if !p.unidentified.is_empty() && !allow_partial {
            anyhow::bail!(
                "identify: not identified: {} (allow_partial=True returns and writes them marked)",
                p.unidentified.join("; ")
            );
        }
        if let Some(out) = &out {
            p.save(out).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", out.display()))?;
        }
        let joints: Vec<Value> = (0..2)
            .map(|j| {
                let e = r.estimates[j];
                serde_json::json!({
                    "joint": j + 1,
                    "slope_plus": e.slope_plus, "offset_plus": e.offset_plus,
                    "slope_minus": e.slope_minus, "offset_minus": e.offset_minus,
                    "ci95": r.confidence[j],
                    "converged_at_s": r.converged_at[j],
                    "samples": [r.samples[j].0, r.samples[j].1],
                    "status": [r.status[j][0].label(), r.status[j][1].label()],
                    "identified": [r.verdicts[j][0].status.identified(), r.verdicts[j][1].status.identified()],
                    "reason": [
                        dzlab_sim::teleop::params::reason(&r.verdicts[j][0]),
                        dzlab_sim::teleop::params::reason(&r.verdicts[j][1]),
                    ],
                    "half_width_percent": [r.verdicts[j][0].half_width_percent, r.verdicts[j][1].half_width_percent],
                    "saturated_percent": [r.verdicts[j][0].saturated_percent, r.verdicts[j][1].saturated_percent],
                })
            })
            .collect();
        Ok(
            serde_json::json!({"period": log.period, "window": settings.window, "joints": joints, "warnings": r.warnings, "unidentified": p.unidentified}),
        )
    })?;
    to_py(py, &r)
}

/// `dzlab reproduce STUDY --out OUT [--scenarios DIR] [--set ...]`: runs a built-in study, writes
/// its files and returns report.json. `quiet = false` prints what the command prints (its tables
/// on stdout, where the outputs are on stderr); by default nothing but warnings.
#[pyfunction]
#[pyo3(signature = (study, out, scenarios=None, set=None, quiet=true))]
fn reproduce<'py>(
    py: Python<'py>,
    study: String,
    out: PathBuf,
    scenarios: Option<PathBuf>,
    set: Option<&Bound<'py, PyAny>>,
    quiet: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let inputs = dzlab_sim::studies::StudyInputs { dir: scenarios, set: assignments(set)? };
    let report = interruptible(py, move || -> anyhow::Result<Value> {
        let _hush = quiet.then(dzlab::stream::progress::Hush::begin);
        dzlab::report::reproduce(&study, &out, &inputs)?;
        let p = out.join("report.json");
        let text = std::fs::read_to_string(&p).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", p.display()))?;
        Ok(serde_json::from_str(&text)?)
    })?;
    to_py(py, &report)
}

/// Panics on purpose, in a call's work (`work=True`) or in its own code: for the tests that no
/// panic reaches Python as `PanicException`.
#[pyfunction]
fn _panic(py: Python<'_>, work: bool) -> PyResult<()> {
    if work {
        return interruptible(py, || -> anyhow::Result<()> { panic!("a test panic in the work") });
    }
    no_panic(|| -> PyResult<()> { panic!("a test panic in the call") })
}

/// The extension module.
#[pymodule]
fn _dzlab(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // NumPy's C API, loaded now: a first use later may come with a KeyboardInterrupt pending,
    // which would fail its import (numpy panics then).
    let py = m.py();
    py.import("numpy")?;
    drop(numpy::PyArray1::<f64>::zeros(py, 0, false));
    drop(numpy::PyArray1::<i64>::zeros(py, 0, false));
    m.add("DzlabError", m.py().get_type::<DzlabError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Scenario>()?;
    m.add_class::<Run>()?;
    m.add_class::<SweepResult>()?;
    m.add_class::<MonteCarlo>()?;
    m.add_class::<FileOverlay>()?;
    for f in [
        wrap_pyfunction!(load, m)?,
        wrap_pyfunction!(builtin, m)?,
        wrap_pyfunction!(from_dict, m)?,
        wrap_pyfunction!(_scenario, m)?,
        wrap_pyfunction!(_files, m)?,
        wrap_pyfunction!(_overlay, m)?,
        wrap_pyfunction!(_sweep_state, m)?,
        wrap_pyfunction!(_montecarlo_state, m)?,
        wrap_pyfunction!(_montecarlo_args, m)?,
        wrap_pyfunction!(_run_state, m)?,
        wrap_pyfunction!(scenarios, m)?,
        wrap_pyfunction!(sweep_size, m)?,
        wrap_pyfunction!(sweep, m)?,
        wrap_pyfunction!(merge_sweeps, m)?,
        wrap_pyfunction!(montecarlo, m)?,
        wrap_pyfunction!(merge_montecarlo, m)?,
        wrap_pyfunction!(identify, m)?,
        wrap_pyfunction!(reproduce, m)?,
        wrap_pyfunction!(_panic, m)?,
    ] {
        m.add_function(f)?;
    }
    Ok(())
}
