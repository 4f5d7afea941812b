//! SVG plots of traces (plotters, SVG backend only: no system fonts or C libraries needed).

use anyhow::{Result, anyhow};
use dzlab_sim::Trace;
use plotters::prelude::*;
use std::path::Path;

/// One line: legend label and points.
pub type Series = (String, Vec<(f64, f64)>);

const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Keeps at most `max` points by taking every k-th (plots stay small and fast).
fn decimate(points: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max {
        return points;
    }
    let k = points.len().div_ceil(max);
    points.into_iter().step_by(k).collect()
}

/// Draws `series` as lines (or dots, `scatter`) into an SVG file.
pub fn chart(path: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series], scatter: bool) -> Result<()> {
    let pts = series.iter().flat_map(|(_, p)| p.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        return Ok(());
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.05).max(1e-9);
    let (y0, y1) = (y0 - pad, y1 + pad);
    // Drawn into memory, then written as every output file is (guarded, atomic, recorded).
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 420)).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        c.configure_mesh().x_desc(x_label).y_desc(y_label).draw().map_err(|e| err(&e))?;
        for (i, (label, p)) in series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            let p = decimate(p.clone(), 3000);
            if scatter {
                c.draw_series(p.iter().map(|&xy| Circle::new(xy, 1, color.filled())))
                    .map_err(|e| err(&e))?
                    .label(label.as_str())
                    .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
            } else {
                c.draw_series(LineSeries::new(p, color.stroke_width(1)))
                    .map_err(|e| err(&e))?
                    .label(label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
        }
        c.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    crate::stream::write_atomic(path, svg)
}

fn xy(trace: &Trace, x: &str, y: &str) -> Vec<(f64, f64)> {
    trace.column(x).into_iter().zip(trace.column(y)).collect()
}

fn error_series(trace: &Trace, j: usize) -> Vec<(f64, f64)> {
    let t = trace.column("t");
    let q = trace.column(&format!("q_{j}"));
    let r = trace.column(&format!("qref_{j}"));
    t.into_iter().zip(r.iter().zip(&q).map(|(a, b)| a - b)).collect()
}

/// Plots of one run: tracking, error, command vs actuator output, D̂ vs D, sliding variable.
pub fn run_plots(dir: &Path, trace: &Trace, joints: usize) -> Result<()> {
    for j in 1..=joints {
        chart(
            &dir.join(format!("tracking_{j}.svg")),
            &format!("Joint {j}: q vs q_ref"),
            "t [s]",
            "angle [rad]",
            &[
                (format!("q_{j}"), xy(trace, "t", &format!("q_{j}"))),
                (format!("qref_{j}"), xy(trace, "t", &format!("qref_{j}"))),
            ],
            false,
        )?;
        chart(
            &dir.join(format!("command_{j}.svg")),
            &format!("Joint {j}: command u vs actuator output tau"),
            "t [s]",
            "torque [N m]",
            &[
                (format!("u_{j}"), xy(trace, "t", &format!("u_{j}"))),
                (format!("tau_{j}"), xy(trace, "t", &format!("tau_{j}"))),
            ],
            false,
        )?;
    }
    let errors: Vec<Series> = (1..=joints).map(|j| (format!("e_{j}"), error_series(trace, j))).collect();
    chart(&dir.join("error.svg"), "Tracking error e = q_ref - q", "t [s]", "error [rad]", &errors, false)?;
    if trace.index("dz_hat_1").is_some() {
        for j in 1..=joints {
            chart(
                &dir.join(format!("dead_zone_{j}.svg")),
                &format!("Joint {j}: estimated D^(u_C) vs true D(u_C)"),
                "u_C",
                "dead-zone output",
                &[
                    ("D(u_C) (actuator)".into(), xy(trace, &format!("u_{j}"), &format!("tau_{j}"))),
                    ("D^(u_C) (estimator)".into(), xy(trace, &format!("u_{j}"), &format!("dz_hat_{j}"))),
                ],
                true,
            )?;
        }
    }
    if trace.index("s_1").is_some() {
        let s: Vec<Series> = (1..=joints).map(|j| (format!("s_{j}"), xy(trace, "t", &format!("s_{j}")))).collect();
        chart(&dir.join("sliding.svg"), "Sliding variable s = c e + de", "t [s]", "s [rad/s]", &s, false)?;
    }
    Ok(())
}

/// Overlay plots of several runs: tracking, error and command per joint.
pub fn overlay_plots(dir: &Path, runs: &[(&str, &Trace)], joints: usize) -> Result<()> {
    for j in 1..=joints {
        let mut track: Vec<Series> = runs.iter().map(|(n, t)| (n.to_string(), xy(t, "t", &format!("q_{j}")))).collect();
        if let Some((_, t)) = runs.first() {
            track.push(("q_ref".into(), xy(t, "t", &format!("qref_{j}"))));
        }
        chart(&dir.join(format!("tracking_{j}.svg")), &format!("Joint {j}: q"), "t [s]", "angle [rad]", &track, false)?;
        let err: Vec<Series> = runs.iter().map(|(n, t)| (n.to_string(), error_series(t, j))).collect();
        chart(
            &dir.join(format!("error_{j}.svg")),
            &format!("Joint {j}: error e"),
            "t [s]",
            "error [rad]",
            &err,
            false,
        )?;
        let cmd: Vec<Series> = runs.iter().map(|(n, t)| (n.to_string(), xy(t, "t", &format!("u_{j}")))).collect();
        chart(
            &dir.join(format!("command_{j}.svg")),
            &format!("Joint {j}: command u"),
            "t [s]",
            "u [N m]",
            &cmd,
            false,
        )?;
    }
    Ok(())
}

/// Lines of one sweep plot at most (joints × values of the other axes); the rest are left out
/// and the title says how many.
const SWEEP_MAX_LINES: usize = 16;

/// Plots of a sweep, metric against parameter: for each per-joint summary column stem
/// (`rms_error` of `rms_error_1`, `rms_error_2`, …) one `sweep_<stem>.svg` with the first axis
/// whose values are all numbers on x (in log10 when they are positive and span two decades; the
/// run index when no axis is numeric) and one line per joint and
/// combination of the other axes' values. Points without a value (a convergence time of a run
/// that never converged) are left out. Returns the number of files written.
pub fn sweep_plots(dir: &Path, grid: &crate::sweep::Grid) -> Result<usize> {
    let x_axis = grid.axes.iter().position(|(_, v)| v.iter().all(|s| s.trim().parse::<f64>().is_ok()));
    // A positive axis spanning two decades or more (gains such as 1e-4 … 1e-2) is drawn in log10.
    let log_x = x_axis.is_some_and(|i| {
        let v: Vec<f64> = grid.axes[i].1.iter().filter_map(|s| s.trim().parse::<f64>().ok()).collect();
        let (lo, hi) = v.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        lo > 0.0 && hi / lo >= 100.0
    });
    let x_label = match x_axis {
        Some(i) if log_x => format!("log10({})", grid.axes[i].0),
        Some(i) => grid.axes[i].0.clone(),
        None => "run".to_string(),
    };
    // Stems in first-seen order, each with its joint suffixes.
    let mut stems: Vec<(String, Vec<String>)> = Vec::new();
    for row in &grid.rows {
        for (k, _) in &row.summary {
            let Some((stem, j)) = k.rsplit_once('_').filter(|(_, j)| j.parse::<usize>().is_ok()) else { continue };
            match stems.iter_mut().find(|(s, _)| s == stem) {
                Some((_, js)) if !js.iter().any(|x| x == j) => js.push(j.to_string()),
                Some(_) => {}
                None => stems.push((stem.to_string(), vec![j.to_string()])),
            }
        }
    }
    let mut written = 0;
    for (stem, joints) in &stems {
        let mut lines: Vec<Series> = Vec::new();
        for j in joints {
            let col = format!("{stem}_{j}");
            // One line per combination of the other axes' values, in grid order.
            let mut groups: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
            for row in &grid.rows {
                let others: Vec<String> = grid
                    .axes
                    .iter()
                    .zip(&row.values)
                    .enumerate()
                    .filter(|(i, _)| Some(*i) != x_axis)
                    .map(|(_, ((k, _), v))| format!("{k}={v}"))
                    .collect();
                let label =
                    if others.is_empty() { format!("joint {j}") } else { format!("joint {j}, {}", others.join(", ")) };
                let x = match x_axis {
                    Some(i) => {
                        row.values[i].trim().parse::<f64>().map_or(f64::NAN, |x| if log_x { x.log10() } else { x })
                    }
                    None => row.run as f64,
                };
                let y = row.summary.iter().find(|(k, _)| *k == col).and_then(|(_, v)| v.parse::<f64>().ok());
                let g = match groups.iter_mut().position(|(l, _)| *l == label) {
                    Some(p) => &mut groups[p].1,
                    None => {
                        groups.push((label, Vec::new()));
                        &mut groups.last_mut().expect("just pushed").1
                    }
                };
                if let Some(y) = y.filter(|y| y.is_finite()) {
                    g.push((x, y));
                }
            }
            for (label, mut pts) in groups {
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                if !pts.is_empty() {
                    lines.push((label, pts));
                }
            }
        }
        if lines.is_empty() {
            continue;
        }
        let total = lines.len();
        lines.truncate(SWEEP_MAX_LINES);
        let title = if total > SWEEP_MAX_LINES {
            format!("{stem} vs {x_label} (first {SWEEP_MAX_LINES} of {total} lines)")
        } else {
            format!("{stem} vs {x_label}")
        };
        // One point per line (a one-value axis) is drawn as a dot.
        let scatter = lines.iter().all(|(_, p)| p.len() < 2);
        let file = format!("sweep_{}.svg", stem.replace(|c: char| !c.is_ascii_alphanumeric() && c != '.', "_"));
        chart(&dir.join(file), &title, &x_label, stem, &lines, scatter)?;
        written += 1;
    }
    Ok(written)
}
