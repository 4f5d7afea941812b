//! Study B on the command line: `dzlab reproduce teleop`, `dzlab run` of a teleoperation scenario,
//! and `dzlab identify` (offline RLS from a logged CSV).

use crate::plots::{Series, chart};
use anyhow::{Context, Result, anyhow, bail};
use dzlab_sim::Trace;
use dzlab_sim::studies::StudyInputs;
use dzlab_sim::studies::teleop::{self, Study};
use dzlab_sim::teleop::identify::{
    IdentifySettings, Log, LogColumns, MIN_ROWS, check_length, identify, read_log_delimited, to_params,
};
use dzlab_sim::teleop::{BuiltMode, TeleopBuilt, TeleopScenario};
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

fn write_trace(path: &Path, tr: &Trace) -> Result<()> {
    crate::stream::write_trace_atomic(path, tr)
}

fn xy(tr: &Trace, x: &str, y: &str, scale: f64) -> Vec<(f64, f64)> {
    tr.column(x).into_iter().zip(tr.column(y).into_iter().map(|v| v * scale)).collect()
}

fn sync_err(tr: &Trace, j: usize) -> Vec<(f64, f64)> {
    let (t, m, s) = (tr.column("t"), tr.column(&format!("m_q_{j}")), tr.column(&format!("s_q_{j}")));
    (0..t.len()).map(|k| (t[k], (m[k] - s[k]).to_degrees())).collect()
}

/// Master vs slave angles and the sync error, per joint.
fn stage2_plots(dir: &Path, tr: &Trace, title: &str) -> Result<()> {
    for j in 1..=2 {
        chart(
            &dir.join(format!("angles_{j}.svg")),
            &format!("{title}: joint {j}, master vs slave"),
            "t [s]",
            "angle [deg]",
            &[
                (format!("q_m.{j}"), xy(tr, "t", &format!("m_q_{j}"), 57.29577951308232)),
                (format!("q_s.{j}"), xy(tr, "t", &format!("s_q_{j}"), 57.29577951308232)),
            ],
            false,
        )?;
    }
    chart(
        &dir.join("sync_error.svg"),
        &format!("{title}: sync error q_m - q_s"),
        "t [s]",
        "error [deg]",
        &[("joint 1".into(), sync_err(tr, 1)), ("joint 2".into(), sync_err(tr, 2))],
        false,
    )
}

fn stage1_plots(dir: &Path, tr: &Trace) -> Result<()> {
    for (p, arm) in [("m", "master"), ("s", "slave")] {
        for j in 1..=2 {
            let s: Vec<Series> = [("mp", "m+"), ("mm", "m-")]
                .iter()
                .map(|(c, l)| (l.to_string(), xy(tr, "t", &format!("{p}_{c}_{j}"), 1.0)))
                .collect();
            chart(
                &dir.join(format!("slopes_{arm}_{j}.svg")),
                &format!("{arm} joint {j}: slope estimates"),
                "t [s]",
                "slope",
                &s,
                false,
            )?;
            let h: Vec<Series> = [("hp", "h+"), ("hm", "h-")]
                .iter()
                .map(|(c, l)| (l.to_string(), xy(tr, "t", &format!("{p}_{c}_{j}"), 1.0)))
                .collect();
            chart(
                &dir.join(format!("offsets_{arm}_{j}.svg")),
                &format!("{arm} joint {j}: offset estimates"),
                "t [s]",
                "offset [%]",
                &h,
                false,
            )?;
        }
    }
    Ok(())
}

/// Successive poses of both arms (like seed 001 Fig. 10), as a hand-written SVG.
pub fn poses_svg(path: &Path, tr: &Trace, l1: f64, l2: f64, times: &[f64]) -> Result<()> {
    let t = tr.column("t");
    let cols = ["m_q_1", "m_q_2", "s_q_1", "s_q_2"].map(|c| tr.column(c));
    let cell = 180.0;
    let n = times.len();
    // At most four poses a row (the figure stays 720 px wide: its text readable on the page).
    let per_row = n.clamp(1, 4);
    let rows = n.div_ceil(per_row).max(1);
    let row_h = cell + 24.0;
    let (w, h) = (cell * per_row as f64, 30.0 + row_h * rows as f64);
    let scale = 0.42 * cell / (l1 + l2);
    let mut s = String::new();
    let _ = writeln!(s, r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">"#);
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="8" y="16" font-family="sans-serif" font-size="15">Successive poses: master (blue, solid) and slave (red, dashed)</text>"#
    );
    for (i, &ti) in times.iter().enumerate() {
        let k = t.iter().position(|&x| x >= ti - 1e-9).unwrap_or(t.len().saturating_sub(1));
        let (ox, oy) = (cell * (i % per_row) as f64 + cell / 2.0, 30.0 + row_h * (i / per_row) as f64 + cell / 2.0);
        let _ = writeln!(s, r#"<circle cx="{ox}" cy="{oy}" r="3" fill="black"/>"#);
        for (a, (color, dash)) in [("#1f77b4", ""), ("#d62728", r#" stroke-dasharray="5,3""#)].iter().enumerate() {
            let (q1, q2) = (cols[2 * a][k], cols[2 * a + 1][k]);
            let (x1, y1) = (ox + scale * l1 * q1.cos(), oy - scale * l1 * q1.sin());
            let (x2, y2) = (x1 + scale * l2 * (q1 + q2).cos(), y1 - scale * l2 * (q1 + q2).sin());
            let _ = writeln!(
                s,
                r#"<polyline points="{ox:.1},{oy:.1} {x1:.1},{y1:.1} {x2:.1},{y2:.1}" fill="none" stroke="{color}" stroke-width="2"{dash}/>"#
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-family="sans-serif" font-size="14">t = {:.1} s</text>"#,
            ox - 26.0,
            oy + cell / 2.0 + 16.0,
            t[k]
        );
    }
    s.push_str("</svg>\n");
    crate::stream::write_atomic(path, s)
}

fn fmt2(a: [f64; 2]) -> String {
    format!("{:>7.3} {:>7.3}", a[0], a[1])
}

/// `dzlab reproduce teleop --out DIR`.
pub fn reproduce(out: &Path, inputs: &StudyInputs) -> Result<ExitCode> {
    let start = Instant::now();
    let study = teleop::run_with(inputs).map_err(|e| anyhow!("{e}"))?;
    let sim_s = start.elapsed().as_secs_f64();
    let since = crate::html::start(out)?;
    let p2 = inputs.read("teleop_stage2.toml").map_err(|e| anyhow!("{e}"))?;
    let base2 =
        TeleopScenario::from_toml_str(&p2.text, &p2.file, &inputs.overrides(&p2, &[])).map_err(|e| anyhow!("{e}"))?;
    write_outputs(out, &study, base2.plant.l1, base2.plant.l2)?;
    print_report(&study);
    let held = study.claims.iter().filter(|c| c.holds).count();
    let mut report = json!({
        "study": "teleop",
        "paper": "seed 001: Jung & Jeon, Synchronous Control of 2-D.O.F Master-Slave Manipulators Using Actuators With Asymmetric Nonlinear Dead-Zone Characteristics, IEEE Access 2022",
        "stage1": study.stage1,
        "delays": study.delays,
        "fig11": study.fig11,
        "cases": study.cases,
        "claims": study.claims,
        "claims_held": format!("{held} of {}", study.claims.len()),
        "labels": study.labels,
        "reproduce": study.spec,
        "sensitivity": {
            "base": format!("teleop_stage2 ({}, stage-1 estimates)", study.labels.sensitivity_base),
            "variants": study.sensitivity,
        },
        "notes": [
            "Simulation, not the paper's hardware: scenarios/teleop_stage*.toml state the arm, the drive gain and every gain the paper omits, each with its reason; their [reproduce] tables state what this study runs (variants, delays, operator cases, contact object, Fig. 11 timing, sensitivity rows).",
            format!("Sync error = true q_m - q_s over the metric window ({}); torque-sync error = T^_h + T^_E on the contact joint from the sensor-less estimates (50-51): in steady contact the operator and the wall push against each other through the pair, so perfect torque sync is T_h = -T_E.", study.labels.window),
            "The estimates of (50-51) come from centred differences and refer to sample k - w (w = identification window); the T^_h - T_h error removes that lag.",
            "In contact the IDZ jumps across the band (eq. 5) at every sign change of the desired torque; command_variation_per_s of the contact cases shows how much more the commands vary with IDZ, per delay.",
            "gamma_L is deliberately below the bound of tau_Lock.E: the proof's condition gamma_L > delta_L.E would hold the pair still against the operator.",
            "Stage 2 uses the estimates of the first stage-1 variant; nothing is tuned per claim. The sensitivity rows show how the errors with and without IDZ move with the gains.",
            "Claims are evaluated separately for each operator case (ids ending op_NAME; the id keeps the paper's delay, the claim text names ours); the stage-1 claims for the sensor options named in `ours`.",
            "Deprecated key: estimates_converge's ours.max_abs_error_percent_quadrature_window6 (its window 6 is stale: the default window is 10) holds the same value as ours.max_abs_error_percent_default and is removed in the next release (docs/guide/outputs.md, Deprecated report keys)."
        ],
        "simulation_wall_time_s": sim_s,
        "wall_time_s": start.elapsed().as_secs_f64(),
    });
    crate::report::record_set(&mut report, inputs);
    crate::stream::write_atomic(out.join("report.json"), serde_json::to_string_pretty(&report)? + "\n")?;
    let mut shown = vec![(study.fig11_case.name.as_str(), &study.fig11_case.trace)];
    if let Some(c) = traced_case(&study) {
        shown.push((c.name.as_str(), &c.trace));
    }
    let title = "Successive poses (as Fig. 10): master (blue) and slave (red, dashed)";
    let poses: Vec<_> = crate::html::poses::teleop(title, base2.plant.l1, base2.plant.l2, &shown).into_iter().collect();
    crate::html::write_study(out, &report, &poses, since)?;
    crate::outln!("\nwrote {} in {:.2} s (simulation {:.2} s)", out.display(), start.elapsed().as_secs_f64(), sim_s);
    Ok(ExitCode::SUCCESS)
}

/// The traced stage-2 case: `[reproduce] traced_operator` with IDZ at the claim delay.
fn traced_case(study: &Study) -> Option<&teleop::Case> {
    let d = (study.spec.claim_delay * 1000.0).round() as u32;
    study
        .cases
        .iter()
        .find(|c| !c.contact && c.delay_ms == d && c.operator == study.spec.traced_operator && c.idz == "on")
}

fn write_outputs(out: &Path, study: &Study, l1: f64, l2: f64) -> Result<()> {
    let s1 = out.join("stage1");
    std::fs::create_dir_all(&s1)?;
    let st = &study.stage1[0];
    std::thread::scope(|sc| -> Result<()> {
        let h1 = sc.spawn(|| -> Result<()> {
            write_trace(&s1.join("trace.csv"), &st.trace)?;
            crate::stream::write_atomic(s1.join("params.toml"), st.params.to_toml())?;
            stage1_plots(&s1, &st.trace)
        });
        let h2 = sc.spawn(|| -> Result<()> {
            let c = &study.fig11_case;
            let d = out.join(&c.name);
            std::fs::create_dir_all(&d)?;
            write_trace(&d.join("trace.csv"), &c.trace)?;
            stage2_plots(
                &d,
                &c.trace,
                &format!("IDZ off, then on from {} s ({} ms)", study.fig11.switch_time, c.delay_ms),
            )?;
            if let Some(c) = traced_case(study) {
                let d = out.join(&c.name);
                std::fs::create_dir_all(&d)?;
                write_trace(&d.join("trace.csv"), &c.trace)?;
                let op = study.spec.operator.iter().find(|o| o.name == c.operator).map_or("", |o| o.label.as_str());
                stage2_plots(&d, &c.trace, &format!("IDZ on, {} ms, {op}", c.delay_ms))?;
                let p = study.spec.poses;
                let times: Vec<f64> = (0..p.count).map(|i| p.start + p.step * i as f64).collect();
                poses_svg(&out.join("poses.svg"), &c.trace, l1, l2, &times)?;
            }
            Ok(())
        });
        let h3 = sc.spawn(|| -> Result<()> {
            let d = out.join("delay");
            std::fs::create_dir_all(&d)?;
            for j in 1..=2 {
                let s: Vec<Series> = study
                    .cases
                    .iter()
                    .filter(|c| !c.contact && c.operator == study.spec.operator[0].name && c.idz == "on")
                    .map(|c| (format!("{} ms", c.delay_ms), sync_err(&c.trace, j)))
                    .collect();
                chart(
                    &d.join(format!("sync_error_{j}.svg")),
                    &format!("Effect of delay: joint {j}, IDZ on"),
                    "t [s]",
                    "q_m - q_s [deg]",
                    &s,
                    false,
                )?;
            }
            let cd = (study.spec.contact_delay * 1000.0).round() as u32;
            let d = out.join(format!("contact_{cd}ms"));
            std::fs::create_dir_all(&d)?;
            for idz in ["off", "on"] {
                if let Some(c) = study.cases.iter().find(|c| c.contact && c.delay_ms == cd && c.idz == idz) {
                    write_trace(&d.join(format!("trace_idz_{idz}.csv")), &c.trace)?;
                    let tr = &c.trace;
                    let neg: Vec<(f64, f64)> = xy(tr, "t", "s_te_hat_2", -1.0);
                    chart(
                        &d.join(format!("torque_sync_idz_{idz}.svg")),
                        &format!("Contact, {cd} ms, IDZ {idz}: T^_h vs -T^_E (eqs. 50-51)"),
                        "t [s]",
                        "torque [N m]",
                        &[
                            ("T^_h".into(), xy(tr, "t", "m_th_hat_2", 1.0)),
                            ("-T^_E".into(), neg),
                            ("T_h (true)".into(), xy(tr, "t", "m_th_2", 1.0)),
                        ],
                        false,
                    )?;
                }
            }
            Ok(())
        });
        for h in [h1, h2, h3] {
            h.join().map_err(|_| anyhow!("plot thread panicked"))??;
        }
        Ok(())
    })
}

fn print_report(study: &Study) {
    crate::outln!(
        "Study B: master-slave arms with dead zones (seed 001) — RLS identification, passivity SMC, IDZ, delay\n"
    );
    crate::outln!("Stage 1: dead-zone estimates (truth = {})", study.labels.truth);
    let w = study.stage1.iter().map(|s| s.label.chars().count()).max().unwrap_or(0);
    for s in &study.stage1 {
        let n = s.verdicts.iter().filter(|v| v.identified).count();
        crate::outln!(
            "  {:<w$} max |error| {:>7.3} %   {n} of {} directions identified   ({})",
            s.label,
            s.max_abs_error_percent,
            s.verdicts.len(),
            s.termination
        );
    }
    crate::outln!(
        "\n  {:<7} {:>5} {:<13} {:>8} {:>9} {:>8} {:>9} {:>10} {:>10}",
        "arm",
        "joint",
        "parameter",
        "truth",
        "estimate",
        "err [%]",
        "±95 %",
        "dir ||P||",
        "stop [s]"
    );
    for r in &study.stage1[0].rows {
        crate::outln!(
            "  {:<7} {:>5} {:<13} {:>8.3} {:>9.4} {:>8.3} {:>9} {:>10} {:>10}",
            r.arm,
            r.joint,
            r.parameter,
            r.truth,
            r.estimate,
            r.error_percent,
            r.confidence_95.map_or("-".into(), |c| format!("{c:.4}")),
            r.direction_converged_at_s.map_or("never".into(), |c| format!("{c:.2}")),
            r.converged_at_s.map_or("never".into(), |c| format!("{c:.2}"))
        );
    }
    crate::outln!("\n  Verdicts ({}):", study.stage1[0].label);
    for v in &study.stage1[0].verdicts {
        crate::outln!("  {:<7} {:>5} {:<9} {}", v.arm, v.joint, v.direction, v.reason);
    }
    crate::outln!("\nSync error |q_m - q_s| [deg] per joint (1 2), IDZ off vs on, {}", study.labels.window);
    crate::outln!(
        "  {:<8} {:>6} {:>15} {:>15} {:>15} {:>15} {:>15}",
        "operator",
        "delay",
        "max off",
        "max on",
        "reduction %",
        "rms off",
        "rms on"
    );
    for r in &study.delays {
        crate::outln!(
            "  {:<8} {:>4}ms {} {} {} {} {}",
            r.operator,
            r.delay_ms,
            fmt2(r.off.max_deg),
            fmt2(r.on.max_deg),
            fmt2(r.reduction_max_percent),
            fmt2(r.off.rms_deg),
            fmt2(r.on.rms_deg)
        );
    }
    let f = &study.fig11;
    crate::outln!(
        "\nFig. 11-like run ({} ms, IDZ on from {} s): max before {} deg, after {} deg, reduction {} %",
        study.fig11_case.delay_ms,
        f.switch_time,
        fmt2(f.before.max_deg),
        fmt2(f.after.max_deg),
        fmt2(f.reduction_max_percent)
    );
    crate::outln!("\nContact ({}): torque sync T^_h + T^_E [N m]", study.labels.contact);
    let cj = study.spec.contact.joint().unwrap_or(2) - 1;
    crate::outln!(
        "  {:>6} {:>5} {:>9} {:>9} {:>10} {:>12} {:>16}",
        "delay",
        "IDZ",
        "max",
        "rms",
        "true rms",
        "T^_h err rms",
        format!("sum|du|/s m{0} s{0}", cj + 1)
    );
    for c in study.cases.iter().filter(|c| c.contact) {
        if let Some(t) = c.torque {
            let v = c.command_variation_per_s;
            crate::outln!(
                "  {:>4}ms {:>5} {:>9.4} {:>9.4} {:>10.4} {:>12.4} {:>8.0} {:>7.0}",
                c.delay_ms,
                c.idz,
                t.max_abs,
                t.rms,
                t.true_rms,
                t.th_estimation_rms,
                v[cj],
                v[2 + cj]
            );
        }
    }
    crate::outln!("\nSensitivity ({}): max sync error [deg] off / on, reduction", study.labels.sensitivity_base);
    for v in &study.sensitivity {
        crate::outln!(
            "  {:<64} off {}  on {}  red {} %{}",
            format!("{}{}", v.label, if v.is_default { " *" } else { "" }),
            fmt2(v.off.max_deg),
            fmt2(v.on.max_deg),
            fmt2(v.reduction_max_percent),
            if v.termination.0 == "completed" && v.termination.1 == "completed" {
                String::new()
            } else {
                format!("  ({}, {})", v.termination.0, v.termination.1)
            }
        );
    }
    crate::outln!("  (* = the default scenario)");
    crate::report::print_claims(&study.claims);
}

/// `dzlab run` of a teleoperation scenario: trace.csv, scenario.resolved.toml, params.toml
/// (stage 1) or metrics.json (stage 2), plots.
/// `sc` is the file at `path` as parsed (overrides applied) and `b` its build.
pub fn run(
    path: &Path,
    sc: &TeleopScenario,
    b: &TeleopBuilt,
    out: &Path,
    plots: bool,
    allow_partial: bool,
) -> Result<ExitCode> {
    let r = crate::stream::run_teleop(b);
    let since = crate::html::start(out)?;
    let page_metrics;
    let mut unidentified = Vec::new();
    write_trace(&out.join("trace.csv"), &r.trace)?;
    crate::stream::write_atomic(out.join("scenario.resolved.toml"), sc.to_toml())?;
    match &b.mode {
        BuiltMode::Identification { .. } => {
            let id = r.identification.as_ref().expect("stage 1 result");
            let p = dzlab_sim::teleop::params::DeadZoneParams {
                source: format!("dzlab run {}", path.display()),
                master: id.estimates[0].iter().map(dzlab_sim::teleop::identify::to_linear).collect(),
                slave: id.estimates[1].iter().map(dzlab_sim::teleop::identify::to_linear).collect(),
                master_confidence: id.confidence[0]
                    .iter()
                    .map(dzlab_sim::teleop::identify::confidence_to_linear)
                    .collect(),
                slave_confidence: id.confidence[1]
                    .iter()
                    .map(dzlab_sim::teleop::identify::confidence_to_linear)
                    .collect(),
                unidentified: id.unidentified(),
            };
            crate::stream::write_atomic(out.join("params.toml"), p.to_toml())?;
            page_metrics = serde_json::to_value(&p)?;
            if plots {
                stage1_plots(out, &r.trace)?;
            }
            for (a, arm) in ["master", "slave"].iter().enumerate() {
                for j in 0..2 {
                    let e = id.estimates[a][j];
                    crate::outln!(
                        "{arm} joint {}: m+ {:.4} h+ {:.3} m- {:.4} h- {:.3} (stop rule met at {})",
                        j + 1,
                        e.slope_plus,
                        e.offset_plus,
                        e.slope_minus,
                        e.offset_minus,
                        id.converged_at[a][j].map_or("never".into(), |t| format!("{t:.2} s")),
                    );
                    for (k, dir) in ["positive", "negative"].into_iter().enumerate() {
                        crate::outln!("  {dir}: {}", dzlab_sim::teleop::params::reason(&id.verdicts[a][j][k]));
                    }
                }
            }
            unidentified = id.unidentified();
        }
        BuiltMode::Teleoperation(c) => {
            let from = c.metrics_start * sc.duration;
            let m = teleop::sync_metrics(&r.trace, from, sc.duration);
            let mut metrics = json!({"scenario": sc.name, "termination": r.termination.kind(), "sync_error": m});
            if let Some(joint) = c.environment.joint() {
                metrics["torque_sync"] = json!(teleop::torque_sync(&r.trace, from, sc.duration, b.windows.2, joint));
            }
            crate::stream::write_atomic(out.join("metrics.json"), serde_json::to_string_pretty(&metrics)? + "\n")?;
            if plots {
                stage2_plots(out, &r.trace, &sc.name)?;
            }
            page_metrics = metrics;
            crate::outln!("sync error max [deg] {}  rms [deg] {}", fmt2(m.max_deg), fmt2(m.rms_deg));
        }
    }
    let title = "Successive poses: master (blue) and slave (red, dashed)";
    let page = crate::html::RunPage {
        name: &sc.name,
        file: &path.display().to_string(),
        resolved: &sc.to_toml(),
        termination: r.termination.describe(),
        metrics: page_metrics,
        poses: crate::html::poses::teleop(title, sc.plant.l1, sc.plant.l2, &[(&sc.name, &r.trace)]),
    };
    crate::html::write_run(out, &page, since)?;
    crate::outln!("wrote {}", out.display());
    if r.termination.kind() != "completed" {
        bail!("{}: {} (trace kept in {})", path.display(), r.termination.describe(), out.join("trace.csv").display());
    }
    if !unidentified.is_empty() && !allow_partial {
        eprintln!(
            "error: {}: not identified: {} (params.toml lists them under `unidentified`; --allow-partial exits 0)",
            path.display(),
            unidentified.join("; ")
        );
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

/// Column mapping from `--map`, or from flags, or the defaults for a dzlab stage-1 trace, for the
/// arms `prefixes` (`["m"]`, `["s"]` or `["m", "s"]`): one [`LogColumns`] per arm. With two arms
/// the map's and the flags' `command` and `angle` lists hold four names, the master's joints 1
/// and 2 then the slave's.
fn columns(
    map: Option<&Path>,
    time: Option<String>,
    command: Option<String>,
    angle: Option<String>,
    prefixes: &[&str],
) -> Result<Vec<LogColumns>> {
    let n = 2 * prefixes.len();
    let mut cols = match map {
        Some(p) => LogColumns::load(p).map_err(|e| anyhow!(e))?,
        None => LogColumns {
            time: "t".into(),
            command: prefixes.iter().flat_map(|p| [format!("{p}_u_1"), format!("{p}_u_2")]).collect(),
            angle: prefixes.iter().flat_map(|p| [format!("{p}_qmeas_1"), format!("{p}_qmeas_2")]).collect(),
        },
    };
    let split = |s: String| s.split(',').map(|x| x.trim().to_string()).collect::<Vec<_>>();
    if let Some(t) = time {
        cols.time = t;
    }
    if let Some(c) = command {
        cols.command = split(c);
    }
    if let Some(a) = angle {
        cols.angle = split(a);
    }
    if prefixes.len() == 1 {
        return Ok(vec![cols]);
    }
    let from = map.map_or("--command/--angle".to_string(), |p| format!("{} (or --command/--angle)", p.display()));
    for (what, names) in [("command", &cols.command), ("angle", &cols.angle)] {
        if names.len() != n {
            bail!(
                "--arm both: {from} gives {} {what} columns ({}): allowed {n}, the master's joints 1 and 2 then the slave's",
                names.len(),
                names.join(",")
            );
        }
    }
    Ok((0..prefixes.len())
        .map(|a| LogColumns {
            time: cols.time.clone(),
            command: cols.command[2 * a..2 * a + 2].to_vec(),
            angle: cols.angle[2 * a..2 * a + 2].to_vec(),
        })
        .collect())
}

/// The identification settings of a stage-1 scenario (default: the built-in
/// `scenarios/teleop_stage1.toml`): the arm, the drive gain, the RLS and the difference window.
pub fn identify_settings(scenario: Option<&Path>) -> Result<IdentifySettings> {
    let (sc, scenario) = match scenario {
        Some(p) => (TeleopScenario::load(p, &[]).map_err(|e| anyhow!("{e}"))?, p.to_path_buf()),
        None => {
            let f = StudyInputs::builtin().read("teleop_stage1.toml").map_err(|e| anyhow!("{e}"))?;
            (TeleopScenario::from_toml_str(&f.text, &f.file, &[]).map_err(|e| anyhow!("{e}"))?, f.file.into())
        }
    };
    let b = sc.build(&scenario).map_err(|e| anyhow!("{e}"))?;
    IdentifySettings::from_built(&b).ok_or_else(|| {
        anyhow!(
            "{}: `controller.kind` must be \"excitation_pd\" (stage 1: the RLS settings come from its [estimator])",
            scenario.display()
        )
    })
}

/// A log from arrays (time, and per row the command and the angle of both joints), checked as
/// `dzlab identify` checks a CSV log: equal lengths, finite values, strictly increasing time, at
/// least 3 rows, a fixed sample period (every step within 5 % of the median).
pub fn log_from_arrays(t: &[f64], u: &[[f64; 2]], q: &[[f64; 2]]) -> Result<Log> {
    if u.len() != t.len() || q.len() != t.len() {
        bail!("identify: t has {} samples, u {} and q {}: allowed equal lengths", t.len(), u.len(), q.len());
    }
    for (name, rows) in [("u", u), ("q", q)] {
        if let Some((k, j)) =
            (0..rows.len()).flat_map(|k| (0..2).map(move |j| (k, j))).find(|&(k, j)| !rows[k][j].is_finite())
        {
            bail!("identify: {name}[{k}, {j}] = {}: must be finite", rows[k][j]);
        }
    }
    for k in 0..t.len() {
        if !t[k].is_finite() {
            bail!("identify: t[{k}] = {}: must be finite", t[k]);
        }
        if k > 0 && t[k] <= t[k - 1] {
            bail!("identify: t[{k}] = {} does not increase (t[{}] = {})", t[k], k - 1, t[k - 1]);
        }
    }
    if t.len() < MIN_ROWS {
        bail!(
            "identify: too short ({} rows, needs at least {MIN_ROWS}: the sample period is the median of the time steps)",
            t.len()
        );
    }
    let d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let mut sorted = d.clone();
    sorted.sort_by(f64::total_cmp);
    let period = sorted[sorted.len() / 2];
    if let Some(k) = d.iter().position(|x| (*x - period).abs() > 0.05 * period) {
        bail!(
            "identify: t[{}] - t[{k}] = {} s differs from the sample period {period} s by more than 5 % (resample to a fixed rate)",
            k + 1,
            d[k]
        );
    }
    Ok(Log { t: t.to_vec(), u: u.to_vec(), q: q.to_vec(), period })
}

/// How `dzlab identify` reads its log: the column mapping (`--map`, or `--time`, `--command`,
/// `--angle`, or the defaults of a dzlab stage-1 trace) and the field delimiter (`--delimiter`).
#[derive(Debug, Clone)]
pub struct ColumnOptions {
    /// `--map FILE`.
    pub map: Option<PathBuf>,
    /// `--time NAME`.
    pub time: Option<String>,
    /// `--command A,B`.
    pub command: Option<String>,
    /// `--angle A,B`.
    pub angle: Option<String>,
    /// `--delimiter C`: one ASCII character or `tab`.
    pub delimiter: String,
}

impl Default for ColumnOptions {
    fn default() -> Self {
        Self { map: None, time: None, command: None, angle: None, delimiter: ",".into() }
    }
}

/// `dzlab identify --log FILE.csv --out params.toml [--scenario STAGE1.toml] [--arm
/// master|slave|both] [--delimiter ';'] [--allow-partial]` (default scenario: the built-in
/// `scenarios/teleop_stage1.toml`). `--arm both` identifies the master and the slave from the
/// one log (each arm's columns, as `columns` picks them) and writes both arms' keys into one file, the form
/// stage 2 loads. A direction (of either arm) not identified exits 1 and writes nothing unless
/// `allow_partial`.
pub fn identify_cmd(
    log: &Path,
    out: &Path,
    scenario: Option<&Path>,
    arm: &str,
    o: ColumnOptions,
    allow_partial: bool,
) -> Result<ExitCode> {
    let ColumnOptions { map, time, command, angle, delimiter } = o;
    let delimiter = dzlab_sim::csv_input::parse_delimiter(&delimiter).map_err(|e| anyhow!(e))?;
    let map = map.as_deref();
    let arms: &[(&str, &str)] = match arm {
        "master" => &[("master", "m")],
        "slave" => &[("slave", "s")],
        "both" => &[("master", "m"), ("slave", "s")],
        other => bail!("--arm {other}: allowed `master`, `slave` or `both`"),
    };
    let settings = identify_settings(scenario)?;
    let prefixes: Vec<&str> = arms.iter().map(|a| a.1).collect();
    let cols = columns(map, time, command, angle, &prefixes)?;
    let text = std::fs::read_to_string(log).with_context(|| format!("cannot read {}", log.display()))?;
    let file = log.display().to_string();
    // Every arm's columns are read (and the log's length checked) before any is identified.
    let mut parsed = Vec::new();
    for c in &cols {
        let p = read_log_delimited(&text, &file, c, delimiter).map_err(|e| anyhow!(e))?;
        check_length(&p, &file, settings.window).map_err(|e| anyhow!(e))?;
        parsed.push(p);
    }
    let mut results = Vec::new();
    for p in &parsed {
        let r = identify(p, &settings);
        if let Some(t) = r.interrupted_at {
            bail!("identify: interrupted (the log was read up to t = {t} s); nothing written");
        }
        results.push(r);
    }
    crate::outln!(
        "identify {} ({} rows, period {} s, window {} samples)",
        log.display(),
        parsed[0].t.len(),
        crate::numfmt::num(parsed[0].period),
        settings.window
    );
    for ((name, _), r) in arms.iter().zip(&results) {
        if arms.len() > 1 {
            crate::outln!("  {name}");
        }
        print_identified(r);
    }
    for r in &results {
        for w in &r.warnings {
            eprintln!("warning: {}: {w}", log.display());
        }
    }
    let source = if arms.len() > 1 {
        format!("dzlab identify --log {} --arm both", log.display())
    } else {
        format!("dzlab identify --log {}", log.display())
    };
    let mut p = to_params(&results[0], arms[0].0 == "master", &source);
    if let Some(r) = results.get(1) {
        let s = to_params(r, false, &source);
        (p.slave, p.slave_confidence) = (s.slave, s.slave_confidence);
        p.unidentified.extend(s.unidentified);
    }
    if !p.unidentified.is_empty() && !allow_partial {
        eprintln!(
            "error: {}: not identified: {} (wrote nothing; --allow-partial writes the file with these directions marked unidentified)",
            log.display(),
            p.unidentified.join("; ")
        );
        return Ok(ExitCode::FAILURE);
    }
    crate::stream::write_atomic(out, p.to_toml())?;
    if p.unidentified.is_empty() {
        crate::outln!("wrote {}", out.display());
    } else {
        crate::outln!("wrote {} (marked unidentified: {})", out.display(), p.unidentified.join("; "));
    }
    Ok(ExitCode::SUCCESS)
}

/// One arm's estimates, 95 % half-widths and verdicts, a table row pair per joint.
fn print_identified(r: &dzlab_sim::teleop::identify::IdentifyResult) {
    crate::outln!(
        "  {:>5} {:>9} {:>9} {:>9} {:>9}  {:>10} {:>12}",
        "joint",
        "m+",
        "h+",
        "m-",
        "h-",
        "conv [s]",
        "samples +/-"
    );
    for j in 0..2 {
        let e = r.estimates[j];
        let c = r.confidence[j].map(|x| x.map_or("?".to_string(), |v| format!("{v:.3}")));
        crate::outln!(
            "  {:>5} {:>9.4} {:>9.3} {:>9.4} {:>9.3}  {:>10} {:>6}/{:<6}",
            j + 1,
            e.slope_plus,
            e.offset_plus,
            e.slope_minus,
            e.offset_minus,
            r.converged_at[j].map_or("never".into(), |t| format!("{t:.2}")),
            r.samples[j].0,
            r.samples[j].1
        );
        crate::outln!("  {:>5} ±{:>8} ±{:>8} ±{:>8} ±{:>8}  (95 % from the covariance)", "", c[0], c[1], c[2], c[3]);
        for (k, dir) in ["positive", "negative"].into_iter().enumerate() {
            crate::outln!("  {:>5} {dir}: {}", "", dzlab_sim::teleop::params::reason(&r.verdicts[j][k]));
        }
    }
}
