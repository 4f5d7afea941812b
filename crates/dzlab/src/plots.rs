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

/// Size of a chart, in SVG pixels. report.html shows two charts a row on a 1 400 px window (about
/// 620 px wide each, the text of `FONT` at 11 px or more: `.ci/check_html.py` checks it).
pub const CHART_SIZE: (u32, u32) = (700, 380);

/// Size of a histogram, in SVG pixels.
pub const HISTOGRAM_SIZE: (u32, u32) = (600, 340);

/// Tick labels, axis names and legends (plotters sizes: the SVG's font-size is this / 1.24, 12.9
/// px; at 620/700 of its size, 11.4 px on the page).
const FONT: u32 = 16;

/// Chart titles.
const TITLE_FONT: u32 = 18;

/// Room for the x tick labels and axis name, and the y ones.
const X_LABEL_AREA: u32 = 48;
const Y_LABEL_AREA: u32 = 72;

/// Keeps at most `max` points by taking every k-th (plots stay small and fast). For markers;
/// a line keeps its extremes with [`envelope`].
fn decimate(points: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max {
        return points;
    }
    let k = points.len().div_ceil(max);
    points.into_iter().step_by(k).collect()
}

/// At most about `max` points of a line: the points in buckets of k consecutive samples, each
/// bucket kept as its least and its greatest y, in time order (a min–max envelope, as
/// oscilloscopes and MATLAB's large-data plots decimate). Taking every k-th sample instead
/// aliases a chattering command (a sign flip each sample) into a false slow wave; the envelope
/// draws it as the band it is. Non-finite points are kept (they break the line).
fn envelope(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max {
        return points.to_vec();
    }
    let k = points.len().div_ceil(max / 2).max(2);
    let mut out = Vec::with_capacity(2 * points.len().div_ceil(k));
    for b in points.chunks(k) {
        let finite = || b.iter().enumerate().filter(|(_, p)| p.1.is_finite());
        let lo = finite().min_by(|a, c| a.1.1.total_cmp(&c.1.1));
        let hi = finite().max_by(|a, c| a.1.1.total_cmp(&c.1.1));
        match (lo, hi) {
            (Some((i, &a)), Some((j, &c))) => {
                if i <= j {
                    out.extend([a, c]);
                } else {
                    out.extend([c, a]);
                }
            }
            _ => out.push(b[0]),
        }
    }
    out
}

/// A chart of [`frame`]: f64 on both axes, into an SVG string.
type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The chart of every dzlab plot on `root`: the title, the x range `x` and y range `y`, and a
/// mesh of 7 labelled ticks on each axis with the axis names (the one set-up of [`chart`],
/// [`layered`] and [`histogram`]).
fn frame<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    path: &Path,
    title: &str,
    (x_label, y_label): (&str, &str),
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> Result<Chart<'a, 'b>> {
    let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut c = ChartBuilder::on(root)
        .caption(title, ("sans-serif", TITLE_FONT))
        .margin(10)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x, y)
        .map_err(|e| err(&e))?;
    c.configure_mesh()
        .label_style(("sans-serif", FONT))
        .axis_desc_style(("sans-serif", FONT))
        .x_labels(7)
        .y_labels(7)
        .x_desc(x_label)
        .y_desc(y_label)
        .draw()
        .map_err(|e| err(&e))?;
    Ok(c)
}

/// The legend box of a chart whose series have labels.
fn legend<'a, 'b: 'a>(c: &mut Chart<'a, 'b>, path: &Path) -> Result<()> {
    c.configure_series_labels()
        .label_font(("sans-serif", FONT))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow!("plot {}: {e}", path.display()))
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
        let root = SVGBackend::with_string(&mut svg, CHART_SIZE).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
        let mut c = frame(&root, path, title, (x_label, y_label), x0..x1, y0..y1)?;
        for (i, (label, p)) in series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            let p = if scatter { decimate(p.clone(), 3000) } else { envelope(p, 3000) };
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
        legend(&mut c, path)?;
        root.present().map_err(|e| err(&e))?;
    }
    crate::stream::write_atomic(path, svg)
}

/// Height of one panel of [`panels`], in SVG pixels.
pub const PANEL_HEIGHT: u32 = 200;

/// Draws each of `series` in a panel of its own, stacked top to bottom in the series' order (small
/// multiples, as MATLAB's `stackedplot`): one x range for all, each panel its own y range and
/// the series' label as its title, in the series' colour of the overlays. Where one run's command
/// chatters over the whole range an overlay hides every other run under it; here each stays
/// visible, and the y ticks give each its scale. Nothing finite in a series: its panel says so.
pub fn panels(path: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<()> {
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(x, _) in series.iter().flat_map(|(_, p)| p.iter()).filter(finite) {
        x0 = x0.min(x);
        x1 = x1.max(x);
    }
    if !x0.is_finite() || series.is_empty() {
        return Ok(());
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let head = 34;
    let n = series.len() as u32;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (CHART_SIZE.0, head + n * PANEL_HEIGHT)).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let body = root.titled(title, ("sans-serif", TITLE_FONT)).map_err(|e| err(&e))?;
        for (i, ((label, p), area)) in series.iter().zip(body.split_evenly((series.len(), 1))).enumerate() {
            let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
            for &(_, y) in p.iter().filter(finite) {
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
            let none = !y0.is_finite();
            if none {
                (y0, y1) = (-1.0, 1.0);
            }
            let pad = ((y1 - y0) * 0.05).max(1e-9);
            let name = if none { format!("{label} (no finite value)") } else { label.clone() };
            let mut c = frame(&area, path, &name, (x_label, y_label), x0..x1, (y0 - pad)..(y1 + pad))?;
            let color = COLORS[i % COLORS.len()];
            c.draw_series(LineSeries::new(envelope(p, 3000), color.stroke_width(1))).map_err(|e| err(&e))?;
        }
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

/// Plots of several runs: per joint the tracking and the error overlaid, and the commands in
/// small multiples ([`panels`]).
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
        // The commands in small multiples: one run's chattering command covers the others in
        // an overlay (study C's robust law, at its ±50 N m bounds every sample).
        let cmd: Vec<Series> = runs.iter().map(|(n, t)| (n.to_string(), xy(t, "t", &format!("u_{j}")))).collect();
        panels(
            &dir.join(format!("command_{j}.svg")),
            &format!("Joint {j}: command u, one panel per run"),
            "t [s]",
            "u [N m]",
            &cmd,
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
/// run index when no axis is numeric) and one line per joint and combination of the other axes'
/// values, with a marker at every grid point. Every run is shown: a run without a value (a
/// convergence time never reached, a non-finite metric) is a cross at the top edge of the plot
/// ("no value"), a run that stopped early (diverged, non-finite) a red ring at its value (or at
/// the top edge); the lines join completed runs with values only, and break at the others.
/// Returns the number of files written.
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
    /// One line: its label, its points (x, y; NaN y where the line breaks), and the runs set
    /// apart: (x, y or NaN, stopped early).
    type Group = (String, Vec<(f64, f64)>, Vec<(f64, f64, bool)>);
    let mut written = 0;
    for (stem, joints) in &stems {
        let mut lines: Vec<Group> = Vec::new();
        for j in joints {
            let col = format!("{stem}_{j}");
            // One line per combination of the other axes' values, in grid order.
            let mut groups: Vec<Group> = Vec::new();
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
                let Some(cell) = row.summary.iter().find(|(k, _)| *k == col).map(|(_, v)| v) else { continue };
                let y = cell.parse::<f64>().ok().filter(|y| y.is_finite());
                let stopped = row.termination != "completed";
                let g = match groups.iter_mut().position(|(l, _, _)| *l == label) {
                    Some(p) => &mut groups[p],
                    None => {
                        groups.push((label, Vec::new(), Vec::new()));
                        groups.last_mut().expect("just pushed")
                    }
                };
                match y {
                    Some(y) if !stopped => g.1.push((x, y)),
                    _ => {
                        g.1.push((x, f64::NAN));
                        g.2.push((x, y.unwrap_or(f64::NAN), stopped));
                    }
                }
            }
            for (label, mut pts, apart) in groups {
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                lines.push((label, pts, apart));
            }
        }
        if lines.is_empty() {
            continue;
        }
        let total = lines.len();
        lines.truncate(SWEEP_MAX_LINES);
        // The y range of the values (completed or not), then a top edge above it for the runs
        // without a value.
        let ys = lines
            .iter()
            .flat_map(|(_, p, a)| p.iter().map(|q| q.1).chain(a.iter().map(|q| q.1)))
            .filter(|y| y.is_finite());
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
        let (lo, hi) = if lo > hi {
            (0.0, 1.0)
        } else if hi > lo {
            (lo, hi)
        } else {
            (lo - 0.5 * lo.abs().max(1e-9), hi + 0.5 * hi.abs().max(1e-9))
        };
        let span = hi - lo;
        let missing = lines.iter().flat_map(|l| &l.2).filter(|a| !a.1.is_finite()).count();
        let edge = if missing > 0 { hi + 0.1 * span } else { hi };
        let y_range = (lo - 0.05 * span, edge + 0.05 * span);
        let at = |y: f64| if y.is_finite() { y } else { edge };
        let no_value: Vec<(f64, f64)> =
            lines.iter().flat_map(|l| &l.2).filter(|a| !a.1.is_finite()).map(|a| (a.0, edge)).collect();
        let stopped: Vec<(f64, f64)> =
            lines.iter().flat_map(|l| &l.2).filter(|a| a.2).map(|a| (a.0, at(a.1))).collect();
        let mut layers: Vec<Layer> = lines
            .into_iter()
            .filter(|(_, p, _)| p.iter().any(|q| q.1.is_finite()))
            .map(|(label, points, _)| Layer { label, points, style: Style::LineMarkers, color: None })
            .collect();
        if !no_value.is_empty() {
            layers.push(Layer {
                label: format!("no value: not converged / non-finite ({}), at the top edge", no_value.len()),
                points: no_value,
                style: Style::Crosses,
                color: Some(ALERT),
            });
        }
        if !stopped.is_empty() {
            layers.push(Layer {
                label: format!("run stopped early: diverged / non-finite ({})", stopped.len()),
                points: stopped,
                style: Style::Rings,
                color: Some(ALERT),
            });
        }
        let title = if total > SWEEP_MAX_LINES {
            format!("{stem} vs {x_label} (first {SWEEP_MAX_LINES} of {total} lines)")
        } else {
            format!("{stem} vs {x_label}")
        };
        let file = format!("sweep_{}.svg", file_stem(stem));
        if layered(&dir.join(file), &title, &x_label, stem, &layers, Some(y_range), CHART_SIZE)? {
            written += 1;
        }
    }
    Ok(written)
}

// ---- layered charts: lines with markers, dots, hollow marks; histograms ----------------------

/// How a [`Layer`] is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// Lines through the points with a filled marker at each; a non-finite y breaks the line.
    LineMarkers,
    /// Small filled dots (a scatter).
    Dots,
    /// Hollow rings (runs set apart: stopped early, …).
    Rings,
    /// Crosses (points without a value, drawn at an edge).
    Crosses,
}

/// One legend entry of a [`layered`] chart.
#[derive(Debug, Clone)]
pub struct Layer {
    /// Legend label.
    pub label: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// How they are drawn.
    pub style: Style,
    /// Colour (`None`: the palette's next colour).
    pub color: Option<RGBColor>,
}

/// Marks set apart (failed draws, runs that stopped early or never converged).
pub const ALERT: RGBColor = RGBColor(214, 39, 40);

/// Most points one layer draws (every k-th beyond).
const MAX_POINTS: usize = 3000;

/// The extent of the finite points of `layers`, each axis widened when empty or flat.
fn extent<'a>(pts: impl Iterator<Item = &'a (f64, f64)>) -> Option<(f64, f64, f64, f64)> {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        return None;
    }
    let widen = |a: f64, b: f64| if b > a { (a, b) } else { (a - 0.5 * a.abs().max(1.0), b + 0.5 * b.abs().max(1.0)) };
    let (x0, x1) = widen(x0, x1);
    let (y0, y1) = widen(y0, y1);
    Some((x0, x1, y0, y1))
}

/// Draws `layers` into an SVG file of `size` pixels: `y_range` fixes the y axis (else the
/// points' extent, padded 5 %). Returns whether anything was drawn (no finite point: no file).
pub fn layered(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    layers: &[Layer],
    y_range: Option<(f64, f64)>,
    size: (u32, u32),
) -> Result<bool> {
    let Some((x0, x1, mut y0, mut y1)) = extent(layers.iter().flat_map(|l| l.points.iter())) else { return Ok(false) };
    match y_range {
        Some((a, b)) => (y0, y1) = (a, b),
        None => {
            let pad = ((y1 - y0) * 0.05).max(1e-9);
            (y0, y1) = (y0 - pad, y1 + pad);
        }
    }
    let xpad = (x1 - x0) * 0.03;
    let (x0, x1) = (x0 - xpad, x1 + xpad);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
        let mut c = frame(&root, path, title, (x_label, y_label), x0..x1, y0..y1)?;
        // The palette without its red (kept for the marks set apart, [`ALERT`]).
        let palette: Vec<RGBColor> = COLORS.iter().copied().filter(|c| *c != ALERT).collect();
        let mut next = 0;
        for l in layers {
            let color = l.color.unwrap_or_else(|| {
                next += 1;
                palette[(next - 1) % palette.len()]
            });
            let pts: Vec<(f64, f64)> = l.points.iter().copied().filter(|(x, _)| x.is_finite()).collect();
            let label = l.label.as_str();
            match l.style {
                Style::LineMarkers => {
                    // Segments between non-finite y values; the legend entry on the markers.
                    let mut seg: Vec<(f64, f64)> = Vec::new();
                    for &(x, y) in pts.iter().chain(std::iter::once(&(0.0, f64::NAN))) {
                        if y.is_finite() {
                            seg.push((x, y));
                        } else if !seg.is_empty() {
                            c.draw_series(LineSeries::new(std::mem::take(&mut seg), color.stroke_width(1)))
                                .map_err(|e| err(&e))?;
                        }
                    }
                    let marks = decimate(pts.into_iter().filter(|(_, y)| y.is_finite()).collect(), MAX_POINTS);
                    c.draw_series(marks.iter().map(|&xy| Circle::new(xy, 3, color.filled())))
                        .map_err(|e| err(&e))?
                        .label(label)
                        .legend(move |(x, y)| {
                            EmptyElement::at((x, y))
                                + PathElement::new(vec![(0, 0), (20, 0)], color)
                                + Circle::new((10, 0), 3, color.filled())
                        });
                }
                Style::Dots => {
                    let p = decimate(pts.into_iter().filter(|(_, y)| y.is_finite()).collect(), MAX_POINTS);
                    c.draw_series(p.iter().map(|&xy| Circle::new(xy, 2, color.filled())))
                        .map_err(|e| err(&e))?
                        .label(label)
                        .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
                }
                Style::Rings => {
                    let p = decimate(pts.into_iter().filter(|(_, y)| y.is_finite()).collect(), MAX_POINTS);
                    c.draw_series(p.iter().map(|&xy| Circle::new(xy, 6, color.stroke_width(2))))
                        .map_err(|e| err(&e))?
                        .label(label)
                        .legend(move |(x, y)| Circle::new((x + 10, y), 5, color.stroke_width(2)));
                }
                Style::Crosses => {
                    let p = decimate(pts.into_iter().filter(|(_, y)| y.is_finite()).collect(), MAX_POINTS);
                    c.draw_series(p.iter().map(|&xy| Cross::new(xy, 5, color.stroke_width(2))))
                        .map_err(|e| err(&e))?
                        .label(label)
                        .legend(move |(x, y)| Cross::new((x + 10, y), 5, color.stroke_width(2)));
                }
            }
        }
        legend(&mut c, path)?;
        root.present().map_err(|e| err(&e))?;
    }
    crate::stream::write_atomic(path, svg)?;
    Ok(true)
}

/// Most bins of a [`histogram`].
pub const MAX_BINS: usize = 40;

/// Equal-width bins of the finite `values`: `(lo, hi, count)` each, ⌈√n⌉ bins (1 ..= `max_bins`)
/// from the least to the greatest value (the last bin holds its upper edge). All values equal:
/// one bin of width 1 centred on the value. No finite value: no bin.
pub fn histogram_bins(values: &[f64], max_bins: usize) -> Vec<(f64, f64, usize)> {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let Some(lo) = v.iter().copied().reduce(f64::min) else { return Vec::new() };
    let hi = v.iter().copied().fold(lo, f64::max);
    if hi <= lo {
        return vec![(lo - 0.5, lo + 0.5, v.len())];
    }
    let k = ((v.len() as f64).sqrt().ceil() as usize).clamp(1, max_bins.max(1));
    let w = (hi - lo) / k as f64;
    let mut counts = vec![0usize; k];
    for x in &v {
        let i = (((x - lo) / w).floor() as usize).min(k - 1);
        counts[i] += 1;
    }
    counts
        .into_iter()
        .enumerate()
        .map(|(i, n)| (lo + i as f64 * w, if i + 1 == k { hi } else { lo + (i + 1) as f64 * w }, n))
        .collect()
}

/// A histogram of the finite `values` ([`histogram_bins`]) into an SVG file: filled bars and
/// their outline. Returns whether it was drawn (no finite value: no file).
pub fn histogram(path: &Path, title: &str, x_label: &str, values: &[f64]) -> Result<bool> {
    let bins = histogram_bins(values, MAX_BINS);
    let (Some(first), Some(last)) = (bins.first(), bins.last()) else { return Ok(false) };
    let (x0, x1) = (first.0, last.1);
    let top = bins.iter().map(|b| b.2).max().unwrap_or(1).max(1) as f64 * 1.08;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, HISTOGRAM_SIZE).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
        let mut c = frame(&root, path, title, (x_label, "draws"), x0..x1, 0.0..top)?;
        let fill = COLORS[0].mix(0.45);
        c.draw_series(
            bins.iter().filter(|b| b.2 > 0).map(|&(a, b, n)| Rectangle::new([(a, 0.0), (b, n as f64)], fill.filled())),
        )
        .map_err(|e| err(&e))?;
        // The outline: a step line over the bars.
        let mut outline = vec![(x0, 0.0)];
        for &(a, b, n) in &bins {
            outline.push((a, n as f64));
            outline.push((b, n as f64));
        }
        outline.push((x1, 0.0));
        c.draw_series(LineSeries::new(outline, COLORS[0].stroke_width(1))).map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    crate::stream::write_atomic(path, svg)?;
    Ok(true)
}

/// A file-name-safe form of a key or metric name.
pub fn file_stem(name: &str) -> String {
    name.replace(|c: char| !c.is_ascii_alphanumeric() && c != '.', "_")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_bins_count_every_finite_value_once() {
        // 9 values, 3 bins of width (9 - 0) / 3 = 3: [0, 3) holds 0, 1, 2; [3, 6) holds 3, 4, 5;
        // [6, 9] holds 6, 7, 9 (the last bin keeps its upper edge).
        let v = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 9.0, f64::NAN, f64::INFINITY];
        let b = histogram_bins(&v, 40);
        assert_eq!(b, vec![(0.0, 3.0, 3), (3.0, 6.0, 3), (6.0, 9.0, 3)]);
        // ⌈√10⌉ = 4 bins, capped at max_bins.
        let ten: Vec<f64> = (0..10).map(f64::from).collect();
        assert_eq!(histogram_bins(&ten, 40).len(), 4);
        assert_eq!(histogram_bins(&ten, 2).len(), 2);
        assert_eq!(histogram_bins(&ten, 2).iter().map(|b| b.2).sum::<usize>(), 10);
        // Equal values: one bin of width 1 around them; nothing finite: no bin.
        assert_eq!(histogram_bins(&[2.0, 2.0], 40), vec![(1.5, 2.5, 2)]);
        assert!(histogram_bins(&[f64::NAN], 40).is_empty());
    }

    #[test]
    fn envelope_keeps_a_chattering_line_as_its_band() {
        // A command flipping sign every sample, 10 000 samples: every k-th sample (k even) is +1
        // only, a flat line that hides the chattering; the envelope keeps ±1 in every bucket.
        let p: Vec<(f64, f64)> = (0..10_000).map(|i| (f64::from(i), if i % 2 == 0 { 1.0 } else { -1.0 })).collect();
        assert!(decimate(p.clone(), 3000).iter().all(|&(_, y)| y == 1.0));
        let e = envelope(&p, 3000);
        assert!(e.len() <= 3000, "{}", e.len());
        for pair in e.chunks(2) {
            let mut ys = [pair[0].1, pair[1].1];
            ys.sort_by(f64::total_cmp);
            assert_eq!(ys, [-1.0, 1.0]);
        }
        // In time order, the first and last samples' buckets covered, a peak kept exactly.
        assert!(e.windows(2).all(|w| w[0].0 < w[1].0));
        let mut spike = p.clone();
        spike[4321].1 = 7.5;
        assert!(envelope(&spike, 3000).contains(&(4321.0, 7.5)));
        // Short lines are as they are.
        assert_eq!(envelope(&p[..100], 3000), p[..100].to_vec());
    }

    #[test]
    fn panels_draw_one_titled_panel_per_run() {
        let dir = std::env::temp_dir().join(format!("dzlab-panels-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.svg");
        let runs: Vec<Series> = vec![
            ("run_a".into(), (0..50).map(|i| (f64::from(i), f64::from(i).sin())).collect()),
            ("run_b".into(), (0..50).map(|i| (f64::from(i), 50.0 * f64::from(i % 2))).collect()),
            ("run_c".into(), vec![(0.0, f64::NAN)]),
        ];
        panels(&path, "Joint 1: command u", "t [s]", "u [N m]", &runs).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(svg.starts_with(&format!("<svg width=\"{}\" height=\"{}\"", CHART_SIZE.0, 34 + 3 * PANEL_HEIGHT)));
        for t in ["run_a", "run_b", "run_c (no finite value)", "Joint 1: command u"] {
            assert!(svg.contains(&format!("\n{t}\n")), "{t}");
        }
        // Each panel its own y scale: run_b's panel is labelled up to 50, run_a's in halves (on
        // one shared scale of [-1, 50] a tick at 0.5 would not exist).
        assert!(svg.contains("\n50.0\n"));
        assert!(svg.contains("\n0.5\n"));
    }
}
