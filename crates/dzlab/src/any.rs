//! # Every scenario kind through one door: load, validate, run, write
//!
//! `compare` and `sweep` take any scenario `dzlab run` takes (arm scenarios: study A, the chains
//! and study C; study B's teleoperation files): [`prepare`] detects the
//! kind ([`ScenarioKind`]), loads and validates; [`Prepared::run`] runs it in the engine and
//! returns an [`AnyRun`], whose metrics, summary columns and output files follow the kind.

use crate::{Finished, StreamOptions, execute, execute_streamed, write_run};
use anyhow::{Context, Result, anyhow};
use dzlab_sim::metrics::RunMetrics;
use dzlab_sim::studies::teleop as teleop_study;
use dzlab_sim::teleop::run::TeleopRun;
use dzlab_sim::teleop::{BuiltMode, TeleopScenario};
use dzlab_sim::{Scenario, ScenarioKind, Termination, Trace};
use serde_json::json;
use std::path::{Path, PathBuf};

/// A loaded and validated scenario of any kind (a few values per command, so not boxed).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Prepared {
    /// Studies A and C, chains.
    Arm(Scenario),
    /// Study B (either stage).
    Teleop(TeleopScenario, PathBuf),
}

/// Detects the kind of `path`, loads it with `set` applied and validates it. A `[montecarlo]`
/// table (read by `dzlab montecarlo`) is ignored.
pub fn prepare(path: &Path, set: &[String]) -> Result<Prepared> {
    prepare_text(path, &scenario_text(path)?, set)
}

/// As [`prepare`], from the file's text as [`scenario_text`] returns it (`path` names it in
/// messages and locates the files it refers to).
pub fn prepare_text(path: &Path, text: &str, set: &[String]) -> Result<Prepared> {
    let e = |e: dzlab_sim::ScenarioError| anyhow!("{e}");
    let file = path.display().to_string();
    let doc = dzlab_sim::scenario::Document::parse(text, &file).map_err(e)?;
    Ok(match ScenarioKind::of(&doc).map_err(e)? {
        ScenarioKind::Arm => {
            let sc: Scenario = doc.deserialize(set).map_err(e)?;
            sc.build_arm(&file).map_err(e)?;
            Prepared::Arm(sc)
        }
        ScenarioKind::Teleop => {
            let sc = TeleopScenario::from_document(&doc, set).map_err(e)?;
            sc.build(path).map_err(e)?;
            Prepared::Teleop(sc, path.to_path_buf())
        }
    })
}

/// The text of the scenario file at `path` without its `[montecarlo]` table (the distributions of
/// `dzlab montecarlo`, which no kind's loader knows). The table's lines are blanked, so the
/// loaders' `line:col` positions still point into the file; where blanking lines cannot remove it
/// exactly (a `montecarlo` key written inside another construct), the rest of the file is
/// re-serialised instead. A file without the table is returned as it is.
pub fn scenario_text(path: &Path) -> Result<String> {
    let text = dzlab_sim::file::read_scenario(path).with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(strip_montecarlo(&text))
}

/// See [`scenario_text`]. Text that is not valid TOML is returned as it is (the loader reports
/// the syntax error with its position).
pub fn strip_montecarlo(text: &str) -> String {
    // Without the table's name, or with an array the loader refuses on the text, nothing to strip
    // (and no TOML parse of a huge input).
    if !text.contains(crate::montecarlo::TABLE)
        || dzlab_sim::file::oversized_array(text, dzlab_sim::file::MAX_ARRAY_VALUES).is_some()
    {
        return text.to_string();
    }
    let Ok(mut table) = toml::from_str::<toml::Table>(text) else { return text.to_string() };
    if table.remove(crate::montecarlo::TABLE).is_none() {
        return text.to_string();
    }
    let is_mc = |name: &str| {
        let n = name.trim().trim_matches('"');
        n == crate::montecarlo::TABLE
            || n.strip_prefix(crate::montecarlo::TABLE).is_some_and(|r| r.trim_start().starts_with('.'))
    };
    let (mut out, mut in_mc, mut at_root) = (String::with_capacity(text.len()), false, true);
    for line in text.lines() {
        let t = line.trim_start();
        let header = t.strip_prefix('[').and_then(|h| {
            let h = h.strip_prefix('[').unwrap_or(h);
            h.split_once(']').map(|(name, _)| name)
        });
        if let Some(name) = header {
            in_mc = is_mc(name);
            at_root = false;
        }
        let root_key = at_root
            && header.is_none()
            && t.split_once('=').is_some_and(|(k, _)| is_mc(k.split('.').next().unwrap_or("")));
        if !(in_mc || root_key) {
            out.push_str(line);
        }
        out.push('\n');
    }
    match toml::from_str::<toml::Table>(&out) {
        Ok(t) if t == table => out,
        _ => toml::to_string(&table).expect("a parsed table serialises"),
    }
}

/// A finished run of any kind (one value per run, so the variants are not boxed).
#[allow(clippy::large_enum_variant)]
pub enum AnyRun {
    /// Studies A and C, chains.
    Arm(Finished),
    /// Study B.
    Teleop {
        /// Scenario after overrides.
        scenario: TeleopScenario,
        /// Trace, termination, identification.
        run: TeleopRun,
        /// Stage 2: sync (and torque-sync) metrics; stage 1: the estimates.
        metrics: serde_json::Value,
        /// One-line summary values for sweep.csv, in order.
        summary: Vec<(String, f64)>,
    },
}

impl Prepared {
    /// The scenario's name.
    pub fn name(&self) -> &str {
        match self {
            Self::Arm(sc) => &sc.name,
            Self::Teleop(sc, _) => &sc.name,
        }
    }

    /// The shape of its trace: `(periods, columns, output settings)` (a teleoperation trace is
    /// written as CSV, every sample).
    pub fn trace_shape(&self, file: &str) -> Result<(usize, usize, dzlab_sim::scenario::OutputSpec)> {
        Ok(match self {
            Self::Arm(sc) => {
                let b = sc.build_arm(file).map_err(|e| anyhow!("{e}"))?;
                (b.sim().periods, b.columns().len(), sc.output)
            }
            Self::Teleop(sc, path) => {
                let b = sc.build(path).map_err(|e| anyhow!("{e}"))?;
                let stage1 = matches!(b.mode, BuiltMode::Identification { .. });
                (b.periods, dzlab_sim::teleop::run::columns(stage1).len(), Default::default())
            }
        })
    }

    /// Runs it with bounded memory where the kind allows: an arm scenario through
    /// [`execute_streamed`] (its folder written into `dir` when given, the trace streamed; the
    /// returned run's trace is only the bounded plot copy, or empty), a teleoperation scenario in
    /// memory (its folder then written into `dir`).
    pub fn run_to(self, file: &str, dir: Option<&Path>, opts: &StreamOptions) -> Result<AnyRun> {
        match self {
            Self::Arm(sc) => Ok(AnyRun::Arm(execute_streamed(sc, file, dir, opts)?)),
            Self::Teleop(scenario, path) => {
                let b = scenario.build(&path).map_err(|e| anyhow!("{e}"))?;
                let run = crate::stream::run_teleop(&b);
                let (metrics, summary) = teleop_metrics(&scenario, &b, &run);
                let r = AnyRun::Teleop { scenario, run, metrics, summary };
                if let Some(d) = dir {
                    r.write(d)?;
                }
                Ok(r)
            }
        }
    }

    /// Runs it (`file` names it in messages).
    pub fn run(self, file: &str) -> Result<AnyRun> {
        Ok(match self {
            Self::Arm(sc) => AnyRun::Arm(execute(sc, file)?),
            Self::Teleop(scenario, path) => {
                let b = scenario.build(&path).map_err(|e| anyhow!("{e}"))?;
                let run = b.run();
                let (metrics, summary) = teleop_metrics(&scenario, &b, &run);
                AnyRun::Teleop { scenario, run, metrics, summary }
            }
        })
    }
}

fn teleop_metrics(
    sc: &TeleopScenario,
    b: &dzlab_sim::teleop::TeleopBuilt,
    r: &TeleopRun,
) -> (serde_json::Value, Vec<(String, f64)>) {
    match &b.mode {
        BuiltMode::Teleoperation(c) => {
            let from = c.metrics_start * sc.duration;
            let m = teleop_study::sync_metrics(&r.trace, from, sc.duration);
            let mut metrics = json!({"scenario": sc.name, "termination": r.termination.kind(), "sync_error": m});
            let mut summary = Vec::new();
            for j in 0..2 {
                summary.push((format!("sync_max_deg_{}", j + 1), m.max_deg[j]));
                summary.push((format!("sync_rms_deg_{}", j + 1), m.rms_deg[j]));
            }
            if let Some(joint) = c.environment.joint() {
                let t = teleop_study::torque_sync(&r.trace, from, sc.duration, b.windows.2, joint);
                metrics["torque_sync"] = json!(t);
                summary.push(("torque_sync_max_abs".into(), t.max_abs));
                summary.push(("torque_sync_rms".into(), t.rms));
            }
            (metrics, summary)
        }
        BuiltMode::Identification { .. } => {
            let id = r.identification.as_ref().expect("stage 1 result");
            let mut summary = Vec::new();
            let mut arms = serde_json::Map::new();
            for (a, arm) in ["master", "slave"].iter().enumerate() {
                let mut joints = Vec::new();
                for j in 0..2 {
                    let e = id.estimates[a][j];
                    let vals = [
                        ("slope_plus", e.slope_plus),
                        ("offset_plus", e.offset_plus),
                        ("slope_minus", e.slope_minus),
                        ("offset_minus", e.offset_minus),
                    ];
                    for (k, v) in vals {
                        summary.push((format!("{arm}_{k}_{}", j + 1), v));
                    }
                    joints.push(json!({
                        "joint": j + 1,
                        "slope_plus": e.slope_plus, "offset_plus": e.offset_plus,
                        "slope_minus": e.slope_minus, "offset_minus": e.offset_minus,
                        "converged_at_s": id.converged_at[a][j],
                    }));
                }
                arms.insert(arm.to_string(), serde_json::Value::Array(joints));
            }
            let metrics = json!({"scenario": sc.name, "termination": r.termination.kind(), "estimates": arms});
            (metrics, summary)
        }
    }
}

/// Per-joint metric columns of the SPEC metrics, in this order.
pub const METRICS: [&str; 6] =
    ["convergence_time_s", "steady_state_max_abs_error", "rms_error", "max_abs_error", "control_energy", "chattering"];

fn joint_columns(m: &RunMetrics) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for (j, jm) in m.joints.iter().enumerate() {
        let conv = jm.convergence_time_s.map_or(String::new(), |t| t.to_string());
        let vals = [jm.steady_state_max_abs_error, jm.rms_error, jm.max_abs_error, jm.control_energy, jm.chattering];
        out.push((format!("{}_{}", METRICS[0], j + 1), conv));
        for (name, x) in METRICS[1..].iter().zip(vals) {
            out.push((format!("{name}_{}", j + 1), x.to_string()));
        }
    }
    // Added after the first six per joint (so earlier columns keep their positions): the
    // actuator-output chattering and the convergence time in each `[metrics] bands` band.
    for (j, jm) in m.joints.iter().enumerate() {
        out.push((format!("chattering_tau_{}", j + 1), jm.chattering_tau.to_string()));
        for b in &jm.convergence {
            let t = b.time_s.map_or(String::new(), |t| t.to_string());
            out.push((format!("{}_{}", band_column(b.band_rad), j + 1), t));
        }
    }
    out
}

/// The sweep/Monte Carlo column stem of the convergence time in band `band` \[rad\]:
/// `convergence_time_s_band0.02` (the band as `f64::to_string` writes it).
pub fn band_column(band: f64) -> String {
    format!("convergence_time_s_band{band}")
}

impl AnyRun {
    /// Scenario name.
    pub fn name(&self) -> &str {
        match self {
            Self::Arm(f) => &f.scenario.name,
            Self::Teleop { scenario, .. } => &scenario.name,
        }
    }

    /// Why it stopped.
    pub fn termination(&self) -> &Termination {
        match self {
            Self::Arm(f) => &f.output.termination,
            Self::Teleop { run, .. } => &run.termination,
        }
    }

    /// The trace.
    pub fn trace(&self) -> &Trace {
        match self {
            Self::Arm(f) => &f.output.trace,
            Self::Teleop { run, .. } => &run.trace,
        }
    }

    /// The SPEC metrics (arm and actor–critic runs).
    pub fn run_metrics(&self) -> Option<&RunMetrics> {
        match self {
            Self::Arm(f) => Some(&f.metrics),
            Self::Teleop { .. } => None,
        }
    }

    /// metrics.json's content.
    pub fn metrics_json(&self) -> Result<serde_json::Value> {
        Ok(match self {
            Self::Teleop { metrics, .. } => metrics.clone(),
            _ => serde_json::to_value(self.run_metrics().expect("arm kinds have SPEC metrics"))?,
        })
    }

    /// `(column, value)` of this run's row in sweep.csv (after the varied values and the
    /// termination).
    pub fn summary_columns(&self) -> Vec<(String, String)> {
        match self {
            Self::Teleop { summary, .. } => summary.iter().map(|(k, v)| (k.clone(), v.to_string())).collect(),
            _ => joint_columns(self.run_metrics().expect("arm kinds have SPEC metrics")),
        }
    }

    /// Writes trace.csv, metrics.json and scenario.resolved.toml into `dir` (each under a
    /// temporary name renamed when complete). For a run of [`Prepared::run`] (a streamed run has
    /// written its folder already).
    pub fn write(&self, dir: &Path) -> Result<()> {
        if let Self::Arm(f) = self {
            return write_run(dir, f);
        }
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        crate::stream::write_trace_atomic(&dir.join("trace.csv"), self.trace())?;
        crate::stream::write_atomic(
            dir.join("metrics.json"),
            serde_json::to_string_pretty(&self.metrics_json()?)? + "\n",
        )?;
        let resolved = match self {
            Self::Teleop { scenario, .. } => scenario.to_toml(),
            Self::Arm(_) => unreachable!("handled above"),
        };
        crate::stream::write_atomic(dir.join("scenario.resolved.toml"), resolved)
    }
}
