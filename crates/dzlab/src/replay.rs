//! `dzlab replay LOG --scenario FILE --out DIR`: replays a real servo log (BAM's raw JSON, see
//! [`dzlab_sim::servo_log`]) closed-loop with the servo model of a servo scenario
//! ([`dzlab_sim::servo_scenario`]) and writes, through the output-folder contract:
//!
//! - `DIR/replay.json`: `{"log", "scenario", "mae_rad", "max_abs_error_rad", "samples", "dt_s",
//!   "kp", "v_in_V", "supply"}` (`v_in_V` the log's nominal supply; `supply` `"nominal"` when the
//!   replay used it, `"input_volts"` when it used the measured one);
//! - `DIR/replay.csv`: `t_s, q_sim_rad, q_log_rad, goal_rad, duty_sim, duty_log` per grid sample;
//! - `DIR/angle.svg` (measured, simulated and goal angle), `DIR/error.svg` (simulated − measured)
//!   and `DIR/duty.svg` (the firmware's duty, logged and simulated), and `DIR/report.html` with
//!   replay.json's figures and these plots.
use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use dzlab_sim::servo_log::ServoLog;
use dzlab_sim::servo_replay::{Pendulum, ReplayTrace, replay};
use dzlab_sim::servo_scenario::ServoScenario;

use crate::html::{self, Page};
use crate::plots::{Series, chart};
use crate::stream;

/// `(t, v)` pairs of two equally long columns.
pub(crate) fn pairs(t: &[f64], v: &[f64]) -> Vec<(f64, f64)> {
    t.iter().copied().zip(v.iter().copied()).collect()
}

/// The measured, simulated and goal angle of a replay against time, as `path` (SVG), titled
/// `title`. Shared by `replay` and `fit` (one overlay per log).
pub fn angle_plot(path: &Path, title: &str, tr: &ReplayTrace) -> Result<()> {
    let series: Vec<Series> = vec![
        ("measured q".into(), pairs(&tr.t, &tr.q_log)),
        ("simulated q".into(), pairs(&tr.t, &tr.q_sim)),
        ("goal".into(), pairs(&tr.t, &tr.goal)),
    ];
    chart(path, title, "t [s]", "angle [rad]", &series, false)
}

/// The plots of one replay into `dir`: angle, error and duty.
fn replay_plots(dir: &Path, name: &str, tr: &ReplayTrace) -> Result<()> {
    angle_plot(&dir.join("angle.svg"), &format!("{name}: measured vs simulated angle"), tr)?;
    let err: Vec<f64> = tr.q_sim.iter().zip(&tr.q_log).map(|(s, l)| s - l).collect();
    chart(
        &dir.join("error.svg"),
        &format!("{name}: simulated − measured angle"),
        "t [s]",
        "error [rad]",
        &[("q_sim − q_log".into(), pairs(&tr.t, &err))],
        false,
    )?;
    chart(
        &dir.join("duty.svg"),
        &format!("{name}: firmware duty (0 with torque off)"),
        "t [s]",
        "duty [-1, 1]",
        &[("logged".into(), pairs(&tr.t, &tr.duty_log)), ("simulated".into(), pairs(&tr.t, &tr.duty_sim))],
        false,
    )
}

/// A log's name for titles: its file stem.
pub fn log_name(log: &Path) -> String {
    log.file_stem().map_or_else(|| log.display().to_string(), |s| s.to_string_lossy().into_owned())
}

/// Runs the `replay` command.
pub fn replay_cmd(log: &Path, scenario: &Path, out: &Path) -> Result<ExitCode> {
    let text = std::fs::read_to_string(scenario).with_context(|| format!("cannot read {}", scenario.display()))?;
    let sc = ServoScenario::parse(&text).map_err(|e| anyhow::anyhow!("{}: {e}", scenario.display()))?;
    let (model, dt) = sc.build().map_err(|e| anyhow::anyhow!("{}: {e}", scenario.display()))?;
    let servo_log = ServoLog::read(log)?;
    let grid = servo_log.resample(dt);
    let bench = Pendulum { mass: servo_log.mass, length: servo_log.length };
    let tr = replay(&model, &bench, servo_log.kp, servo_log.vin, &grid);
    let od = stream::OutDir::begin(out)?;
    let since = html::start(out)?;
    let summary = serde_json::json!({
        "log": log.display().to_string(),
        "scenario": scenario.display().to_string(),
        "mae_rad": tr.mae(),
        "max_abs_error_rad": tr.max_abs_error(),
        "samples": tr.t.len(),
        "dt_s": dt,
        "kp": servo_log.kp,
        "v_in_V": servo_log.vin,
        "supply": match sc.firmware.supply {
            dzlab_sim::servo_scenario::SupplySpec::Nominal => "nominal",
            dzlab_sim::servo_scenario::SupplySpec::InputVolts => "input_volts",
        },
    });
    stream::write_atomic(out.join("replay.json"), serde_json::to_string_pretty(&summary)? + "\n")?;
    let mut csv = String::from("t_s,q_sim_rad,q_log_rad,goal_rad,duty_sim,duty_log\n");
    for k in 0..tr.t.len() {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{}",
            tr.t[k], tr.q_sim[k], tr.q_log[k], tr.goal[k], tr.duty_sim[k], tr.duty_log[k]
        );
    }
    stream::write_atomic(out.join("replay.csv"), csv)?;
    let name = log_name(log);
    replay_plots(out, &name, &tr)?;
    let mut page = Page::new("dzlab replay", &format!("log {}, scenario {}", log.display(), scenario.display()));
    page.section("plots", "Measured vs simulated");
    page.plots(out, since)?;
    page.section("summary", "replay.json");
    page.value(&summary);
    page.write(out)?;
    od.finish(true)?;
    println!("{}: MAE {:.2} mrad over {} samples", log.display(), tr.mae() * 1e3, tr.t.len());
    Ok(ExitCode::SUCCESS)
}
