//! # Offline dead-zone identification from a logged CSV (`dzlab identify`)
//!
//! The same estimator as stage 1, fed from a file: per row a time stamp, the drive command of each
//! joint \[%\] and each joint's measured angle \[rad\]. The angles are differentiated with the
//! centred, time-aligned window of [`dzlab_core::sensor::Differentiator`], `y = row_j(M q̈ + C q̇)
//! / gain` goes to the sign-split RLS with the same gate and stop rule as stage 1, and the result
//! is a [`DeadZoneParams`] with covariance-based 95 % half-widths.
//!
//! The log is read with the `csv` crate: a UTF-8 byte-order mark, quoted headers and fields, and
//! another delimiter (`dzlab identify --delimiter ';'`) are accepted. Bad input stops with a
//! one-line message naming the file, the line (1-based, the header's line counts) and the
//! column: a missing column (with a `--delimiter` hint when the header line looks split by
//! another delimiter, [`delimiter_hint`]), a mapped column name the header holds twice (both
//! positions named), a ragged row, a non-numeric or non-finite cell, time not strictly
//! increasing, sampling that is not uniform (the differences assume a fixed period), or fewer rows
//! than one differentiation window ([`check_length`]: "too short", not "not excited"). Each
//! direction gets a verdict ([`IdentifyResult::verdicts`], [`DeadZoneRls::verdicts`]): identified
//! only when its 95 % interval is within `estimator.identified_within` of the estimates; one not
//! identified (not excited, drive saturated, interval too wide) is listed with its reason in the
//! parameters file's `unidentified` (stage 2 refuses such a file unless told). Windows with a
//! command at the drive's limit (`actuator.limit`) are counted and, by default, left out.

use super::JOINTS;
use super::LinearDeadZone;
use super::params::DeadZoneParams;
use crate::scenario::{ScenarioError, parse_toml};
use dzlab_core::Vector;
use dzlab_core::dynamics::Manipulator;
use dzlab_core::estimator::{
    DeadZoneEstimate, DeadZoneRls, DeadZoneRlsState, DirectionStatus, ReceivedTorque, Verdict,
};
use dzlab_core::sensor::Differentiator;
use serde::Deserialize;

/// Which CSV columns hold what (also the schema of a `--map` file).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogColumns {
    /// Time \[s\].
    pub time: String,
    /// Drive command per joint \[%\].
    pub command: Vec<String>,
    /// Measured angle per joint \[rad\].
    pub angle: Vec<String>,
}

impl LogColumns {
    /// Reads a mapping file (`time = "t"`, `command = [..]`, `angle = [..]`); one-line errors
    /// naming the file (and `line:col` for a schema error).
    pub fn load(path: &std::path::Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::Io { file: file.clone(), message: e.to_string() })?;
        parse_toml(&text, &file, &[])
    }
}

/// A bad log file; `Display` is one line naming the file, the line (1-based, the header's line
/// counts) and the column. (The `row` fields hold that line.)
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The column mapping does not give one command and one angle column per joint.
    #[error("{file}: need {JOINTS} command and {JOINTS} angle columns (got {commands} and {angles})")]
    Mapping {
        /// Source.
        file: String,
        /// Command columns given.
        commands: usize,
        /// Angle columns given.
        angles: usize,
    },
    /// No header row.
    #[error("{file}: empty file (no header row)")]
    Empty {
        /// Source.
        file: String,
    },
    /// A mapped column is not in the header. `hint` (empty, or starting with `; `) says which
    /// other delimiter the header line appears to use, when one is found ([`delimiter_hint`]).
    #[error("{file}: line {row} (header): column `{column}` not found; the header has {header}{hint}")]
    MissingColumn {
        /// Source.
        file: String,
        /// Line of the header (1-based).
        row: usize,
        /// The column looked for.
        column: String,
        /// The header as read.
        header: String,
        /// A `--delimiter` hint (empty when none applies).
        hint: String,
    },
    /// A mapped column's name is in the header more than once (the log is ambiguous: which
    /// column holds it?).
    #[error(
        "{file}: line {row} (header): column `{column}` appears more than once (columns {first} and {second}); rename one of them"
    )]
    DuplicateColumn {
        /// Source.
        file: String,
        /// Line of the header (1-based).
        row: usize,
        /// The column name.
        column: String,
        /// First position (1-based).
        first: usize,
        /// Second position (1-based).
        second: usize,
    },
    /// A row with another cell count than the header.
    #[error("{file}: line {row}: {cells} cells, the header has {expected}")]
    Ragged {
        /// Source.
        file: String,
        /// Line (1-based; the header's line counts).
        row: usize,
        /// Cells found.
        cells: usize,
        /// Cells of the header.
        expected: usize,
    },
    /// A cell that is not a finite number.
    #[error("{file}: line {row}, column `{column}` (column {index}): `{cell}` is not a finite number")]
    NotANumber {
        /// Source.
        file: String,
        /// Line (1-based; the header's line counts).
        row: usize,
        /// Column name.
        column: String,
        /// Column index (1-based).
        index: usize,
        /// The cell's text.
        cell: String,
    },
    /// Time does not strictly increase.
    #[error("{file}: line {row}, column `{column}`: time {t} does not increase (previous line: {previous})")]
    TimeNotIncreasing {
        /// Source.
        file: String,
        /// Line (1-based; the header's line counts).
        row: usize,
        /// Time column.
        column: String,
        /// This row's time.
        t: f64,
        /// The previous row's time.
        previous: f64,
    },
    /// Text that is not CSV (invalid UTF-8 in a field, a quote left open, …).
    #[error("{file}: line {row}: {message}")]
    Csv {
        /// Source.
        file: String,
        /// Line (1-based) where the reader stopped.
        row: usize,
        /// What the CSV reader found, on one line.
        message: String,
    },
    /// Fewer data rows than the reading ([`MIN_ROWS`]: the sample period) or the identification
    /// ([`min_rows`]: one differentiation window) needs.
    #[error("{file}: too short ({rows} rows, needs at least {needed}: {why})")]
    TooShort {
        /// Source.
        file: String,
        /// Data rows.
        rows: usize,
        /// Rows needed.
        needed: usize,
        /// What needs them.
        why: String,
    },
    /// Non-uniform sampling.
    #[error(
        "{file}: line {row}, column `{column}`: step {step} s differs from the sample period {period} s by more than 5 % (resample the log to a fixed rate)"
    )]
    Irregular {
        /// Source.
        file: String,
        /// Line (1-based; the header's line counts).
        row: usize,
        /// Time column.
        column: String,
        /// The step found \[s\].
        step: f64,
        /// The median step \[s\].
        period: f64,
    },
}

/// A parsed log.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    /// Time stamps.
    pub t: Vec<f64>,
    /// Commands per row.
    pub u: Vec<[f64; JOINTS]>,
    /// Angles per row.
    pub q: Vec<[f64; JOINTS]>,
    /// Sample period (median of the differences) \[s\].
    pub period: f64,
}

/// Parses `text` (CSV with a header, `,`-separated). `file` names the source in errors. See
/// [`read_log_delimited`].
pub fn read_log(text: &str, file: &str, cols: &LogColumns) -> Result<Log, LogError> {
    read_log_delimited(text, file, cols, b',')
}

/// Parses `text`, CSV with a header row and `delimiter` between fields, read with the `csv`
/// crate ([`crate::csv_input`]): a UTF-8 byte-order mark is skipped, fields (header included) may
/// be quoted (`"m_u_1"`, `"1.5"`, a quoted delimiter), spaces around fields are trimmed, blank
/// lines are skipped. Errors name the file, the line (1-based, the header's line counts) and the
/// column.
pub fn read_log_delimited(text: &str, file: &str, cols: &LogColumns, delimiter: u8) -> Result<Log, LogError> {
    let file = file.to_string();
    if cols.command.len() != JOINTS || cols.angle.len() != JOINTS {
        return Err(LogError::Mapping { file, commands: cols.command.len(), angles: cols.angle.len() });
    }
    let mut rd = crate::csv_input::reader(text, delimiter);
    let lines = crate::csv_input::Lines::new(text);
    let bad = |file: &str, e: csv::Error| {
        let (line, message) = crate::csv_input::describe(&e, &lines);
        LogError::Csv { file: file.to_string(), row: line, message }
    };
    let header = rd.headers().map_err(|e| bad(&file, e))?.clone();
    let names: Vec<&str> = header.iter().collect();
    if names.iter().all(|n| n.is_empty()) {
        return Err(LogError::Empty { file });
    }
    let header_line = header.position().map_or(1, |p| lines.of(p));
    let find = |c: &str| {
        let mut at = names.iter().enumerate().filter(|(_, n)| **n == c).map(|(i, _)| i);
        let Some(i) = at.next() else {
            return Err(LogError::MissingColumn {
                file: file.clone(),
                row: header_line,
                column: crate::csv_input::one_line(c),
                header: crate::csv_input::one_line(&names.join(&char::from(delimiter).to_string())),
                hint: delimiter_hint(&names, delimiter, c),
            });
        };
        match at.next() {
            Some(k) => Err(LogError::DuplicateColumn {
                file: file.clone(),
                row: header_line,
                column: crate::csv_input::one_line(c),
                first: i + 1,
                second: k + 1,
            }),
            None => Ok(i),
        }
    };
    let it = find(&cols.time)?;
    let iu: Vec<usize> = cols.command.iter().map(|c| find(c)).collect::<Result<_, _>>()?;
    let iq: Vec<usize> = cols.angle.iter().map(|c| find(c)).collect::<Result<_, _>>()?;
    let (mut t, mut u, mut q) = (Vec::new(), Vec::new(), Vec::new());
    let mut rows = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        match rd.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(bad(&file, e)),
        }
        let row = record.position().map_or(0, |p| lines.of(p));
        if record.len() == 1 && record[0].is_empty() {
            continue; // a line of spaces only
        }
        if record.len() != names.len() {
            return Err(LogError::Ragged { file, row, cells: record.len(), expected: names.len() });
        }
        let num = |i: usize| -> Result<f64, LogError> {
            let c = &record[i];
            match c.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                _ => Err(LogError::NotANumber {
                    file: file.clone(),
                    row,
                    column: crate::csv_input::one_line(names[i]),
                    index: i + 1,
                    cell: crate::csv_input::shown(c),
                }),
            }
        };
        let tk = num(it)?;
        if let Some(&prev) = t.last()
            && tk <= prev
        {
            return Err(LogError::TimeNotIncreasing {
                file,
                row,
                column: crate::csv_input::one_line(&cols.time),
                t: tk,
                previous: prev,
            });
        }
        t.push(tk);
        u.push([num(iu[0])?, num(iu[1])?]);
        q.push([num(iq[0])?, num(iq[1])?]);
        rows.push(row);
    }
    if t.len() < MIN_ROWS {
        return Err(LogError::TooShort {
            file,
            rows: t.len(),
            needed: MIN_ROWS,
            why: "the sample period is the median of the time steps".into(),
        });
    }
    let mut d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let mut sorted = d.clone();
    sorted.sort_by(f64::total_cmp);
    let period = sorted[sorted.len() / 2];
    if let Some(k) = d.iter_mut().position(|x| (*x - period).abs() > 0.05 * period) {
        return Err(LogError::Irregular {
            file,
            row: rows[k + 1],
            column: crate::csv_input::one_line(&cols.time),
            step: d[k],
            period,
        });
    }
    Ok(Log { t, u, q, period })
}

/// Fewest data rows [`read_log_delimited`] accepts (two time steps, for the sample period).
pub const MIN_ROWS: usize = 3;

/// Delimiters [`delimiter_hint`] looks for, each with the `--delimiter` argument that selects it.
const OTHER_DELIMITERS: [(char, &str); 5] = [(',', "','"), (';', "';'"), ('\t', "tab"), ('|', "'|'"), (' ', "' '")];

/// When `column` is not among the header's `names` (read with `delimiter`): a hint naming the
/// delimiter the header line appears to use instead, as ``"; the header line looks `;`-delimited
/// (try --delimiter ';')"``, or `""` when none is found. A delimiter is found when splitting the
/// header's fields further by it gives more fields, one of them `column`; failing that, when the
/// whole header was read as one field, the first other delimiter that splits it is named.
pub fn delimiter_hint(names: &[&str], delimiter: u8, column: &str) -> String {
    let others = || OTHER_DELIMITERS.iter().filter(|(c, _)| *c != char::from(delimiter));
    let split =
        |c: char| -> Vec<&str> { names.iter().flat_map(|n| n.split(c)).map(|f| f.trim().trim_matches('"')).collect() };
    let found = others()
        .find(|(c, _)| {
            let f = split(*c);
            f.len() > names.len() && f.contains(&column)
        })
        .or_else(|| if names.len() == 1 { others().find(|(c, _)| split(*c).len() > 1) } else { None });
    match found {
        Some(('\t', arg)) => format!("; the header line looks tab-delimited (try --delimiter {arg})"),
        Some((c, arg)) => format!("; the header line looks `{c}`-delimited (try --delimiter {arg})"),
        None => String::new(),
    }
}

/// Fewest data rows [`identify`] needs with a differentiation window of `window` samples: one
/// centred window, `2 window + 1` angles (fewer give no sample to learn from at all).
pub fn min_rows(window: usize) -> usize {
    2 * window + 1
}

/// `Err(TooShort)` when `log` has fewer rows than [`min_rows`]`(window)` (`file` names it);
/// `dzlab identify` and the Python `identify` check it before [`identify`], which would otherwise
/// report every direction "not excited".
pub fn check_length(log: &Log, file: &str, window: usize) -> Result<(), LogError> {
    let needed = min_rows(window);
    if log.t.len() < needed {
        return Err(LogError::TooShort {
            file: file.to_string(),
            rows: log.t.len(),
            needed,
            why: format!("one centred differentiation window of 2 x {window} + 1 samples"),
        });
    }
    Ok(())
}

/// Settings of an offline identification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifySettings {
    /// The arm model (rigid body and joint friction).
    pub arm: super::TeleopArm,
    /// Drive gain \[N·m/%\].
    pub gain: f64,
    /// The estimator (gate, forgetting, initial guess).
    pub rls: DeadZoneRls,
    /// Centred difference window \[samples\].
    pub window: usize,
    /// Stop rule threshold on `‖P‖_F`.
    pub stop_threshold: f64,
    /// Freeze each actuator once its stop rule holds.
    pub stop_on_convergence: bool,
    /// Evidence gate's acceleration noise bound \[rad/s²\] (`estimator.min_accel`; 0 for the
    /// other gates).
    pub min_accel: f64,
    /// How the window's received torque is computed (`estimator.received_torque`).
    pub received_torque: ReceivedTorque,
    /// The drive's command limit `±limit` (`actuator.limit`): a window with a command at it is
    /// saturated.
    pub limit: f64,
    /// Leave saturated windows out of the regression (`estimator.saturated = "exclude"`).
    pub exclude_saturated: bool,
    /// The verdict's bound on the relative 95 % half-widths \[%\] (`estimator.identified_within`).
    pub identified_within: f64,
}

impl IdentifySettings {
    /// The settings of a built stage-1 scenario (its arm, drive gain, RLS, differentiation window
    /// and stop rule); `None` when the scenario is not an identification.
    pub fn from_built(b: &super::TeleopBuilt) -> Option<Self> {
        let super::BuiltMode::Identification {
            rls,
            stop_threshold,
            stop_on_convergence,
            min_accel,
            received_torque,
            exclude_saturated,
            identified_within,
            ..
        } = b.mode
        else {
            return None;
        };
        Some(Self {
            arm: b.arm,
            gain: b.drive.gain,
            rls,
            window: b.windows.2,
            stop_threshold,
            stop_on_convergence,
            min_accel,
            received_torque,
            limit: b.drive.limit,
            exclude_saturated,
            identified_within,
        })
    }
}

/// Result of an offline identification.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyResult {
    /// Estimates per joint.
    pub estimates: [DeadZoneEstimate; JOINTS],
    /// 95 % half-widths `[m⁺, h⁺, m⁻, h⁻]` per joint.
    pub confidence: [[Option<f64>; 4]; JOINTS],
    /// First time the stop rule held, per joint.
    pub converged_at: [Option<f64>; JOINTS],
    /// Samples learnt `(plus, minus)` per joint.
    pub samples: [(u64, u64); JOINTS],
    /// The verdict on each direction `[joint][plus, minus]` ([`DeadZoneRls::verdicts`]).
    pub verdicts: [[Verdict; 2]; JOINTS],
    /// `verdicts`' status alone.
    pub status: [[DirectionStatus; 2]; JOINTS],
    /// Warnings (directions never excited, no convergence, interrupted).
    pub warnings: Vec<String>,
    /// Time of the last sample learnt when the process-wide interrupt
    /// ([`crate::engine::interrupt`]) stopped the pass early (`None`: the whole log was read).
    pub interrupted_at: Option<f64>,
}

/// How often (in log rows, a power of two) [`identify`] reads the process-wide interrupt flag.
pub const INTERRUPT_EVERY: usize = 4096;

/// Runs the RLS over a log.
pub fn identify(log: &Log, s: &IdentifySettings) -> IdentifyResult {
    let mut d = Differentiator::<JOINTS>::new(log.period, s.window);
    let mut st: [DeadZoneRlsState; JOINTS] = [s.rls.initial_state(); JOINTS];
    let mut conv = [None; JOINTS];
    let mut interrupted_at = None;
    for k in 0..log.t.len() {
        if k > 0 && k & (INTERRUPT_EVERY - 1) == 0 && crate::engine::interrupt::requested() {
            interrupted_at = Some(log.t[k - 1]);
            break;
        }
        d.push_angle(Vector::<JOINTS>::from(log.q[k]));
        // The command logged at row k is the one held from t_k on.
        d.set_command(Vector::<JOINTS>::from(log.u[k]));
        if let Some(al) = d.aligned(k + 1) {
            let y = super::run::received_torque(&s.arm, s.received_torque, &d) / s.gain;
            let y_floor = super::run::received_torque_floor(&s.arm.mass_matrix(&al.q), s.min_accel, s.gain);
            for j in 0..JOINTS {
                if s.stop_on_convergence && conv[j].is_some() {
                    continue;
                }
                s.rls.update_window_drive(
                    &mut st[j],
                    al.u[j],
                    al.u_min[j],
                    al.u_max[j],
                    y[j],
                    y_floor[j],
                    al.dq[j],
                    s.limit,
                    s.exclude_saturated,
                );
                if conv[j].is_none() && DeadZoneRls::converged(&st[j], s.stop_threshold) {
                    conv[j] = Some(log.t[k]);
                }
            }
        }
    }
    let mut warnings = Vec::new();
    if let Some(t) = interrupted_at {
        warnings.push(format!("interrupted: the log was read up to t = {t} s"));
    }
    for j in 0..JOINTS {
        for (dir, n) in [("positive", st[j].plus.samples), ("negative", st[j].minus.samples)] {
            if n == 0 {
                warnings.push(format!(
                    "joint {}: the {dir} direction was never excited (no window with the command outside the band while the joint moved); its estimate is the initial guess",
                    j + 1
                ));
            }
        }
        if conv[j].is_none() && st[j].plus.samples > 0 && st[j].minus.samples > 0 {
            warnings.push(format!(
                "joint {}: the stop rule (||P|| < {}) never held; the estimates are the last values",
                j + 1,
                s.stop_threshold
            ));
        }
    }
    IdentifyResult {
        estimates: core::array::from_fn(|j| DeadZoneRls::estimate(&st[j])),
        confidence: core::array::from_fn(|j| DeadZoneRls::confidence(&st[j])),
        converged_at: conv,
        samples: core::array::from_fn(|j| (st[j].plus.samples, st[j].minus.samples)),
        verdicts: core::array::from_fn(|j| DeadZoneRls::verdicts(&st[j], s.identified_within)),
        status: core::array::from_fn(|j| DeadZoneRls::verdicts(&st[j], s.identified_within).map(|v| v.status)),
        warnings,
        interrupted_at,
    }
}

/// `DeadZoneEstimate` → file form.
pub fn to_linear(e: &DeadZoneEstimate) -> LinearDeadZone {
    LinearDeadZone {
        slope_plus: e.slope_plus,
        offset_plus: e.offset_plus,
        slope_minus: e.slope_minus,
        offset_minus: e.offset_minus,
    }
}

/// Confidence half-widths → file form (`nan` = unknown).
pub fn confidence_to_linear(c: &[Option<f64>; 4]) -> LinearDeadZone {
    let g = |x: Option<f64>| x.unwrap_or(f64::NAN);
    LinearDeadZone { slope_plus: g(c[0]), offset_plus: g(c[1]), slope_minus: g(c[2]), offset_minus: g(c[3]) }
}

/// The parameters file of one arm (`master` or `slave`).
pub fn to_params(r: &IdentifyResult, arm_is_master: bool, source: &str) -> DeadZoneParams {
    let est: Vec<LinearDeadZone> = r.estimates.iter().map(to_linear).collect();
    let conf: Vec<LinearDeadZone> = r.confidence.iter().map(confidence_to_linear).collect();
    let mut p = DeadZoneParams {
        source: source.into(),
        master: vec![],
        slave: vec![],
        master_confidence: vec![],
        slave_confidence: vec![],
        unidentified: super::params::unidentified_lines(if arm_is_master { "master" } else { "slave" }, &r.verdicts),
    };
    if arm_is_master {
        (p.master, p.master_confidence) = (est, conf);
    } else {
        (p.slave, p.slave_confidence) = (est, conf);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cols() -> LogColumns {
        LogColumns { time: "t".into(), command: vec!["u1".into(), "u2".into()], angle: vec!["q1".into(), "q2".into()] }
    }

    #[test]
    fn bad_inputs_name_line_and_column() {
        let e = read_log("t,u1,u2,q1\n0,1,2,3\n", "log.csv", &cols()).unwrap_err().to_string();
        assert_eq!(e, "log.csv: line 1 (header): column `q2` not found; the header has t,u1,u2,q1");
        let e = read_log("t,u1,u2,q1,q2\n0,1,2,3,4\n0.005,1,x,3,4\n", "log.csv", &cols()).unwrap_err().to_string();
        assert_eq!(e, "log.csv: line 3, column `u2` (column 3): `x` is not a finite number");
        let e = read_log("t,u1,u2,q1,q2\n0,1,2,3,4\n0.005,1,2,3,4\n0.004,1,2,3,4\n", "log.csv", &cols())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("log.csv: line 4, column `t`: time 0.004 does not increase"), "{e}");
        let e = read_log("t,u1,u2,q1,q2\n0,1,2,3,4\n0.005,1,2,3\n", "log.csv", &cols()).unwrap_err().to_string();
        assert_eq!(e, "log.csv: line 3: 4 cells, the header has 5");
        // Blank lines count: the bad cell is on line 4 of the file.
        let e = read_log("t,u1,u2,q1,q2\n0,1,2,3,4\n\n0.005,1,inf,3,4\n", "log.csv", &cols()).unwrap_err().to_string();
        assert_eq!(e, "log.csv: line 4, column `u2` (column 3): `inf` is not a finite number");
        let e = read_log("t,u1,u2,q1,q2\n0,1,2,3,4\n0.005,\"1,2,3,4\n", "log.csv", &cols()).unwrap_err().to_string();
        assert!(e.starts_with("log.csv: line 3: 2 cells") && !e.contains('\n'), "{e}");
        let ok = read_log("t,u1,u2,q1,q2\n0,1,2,3,4\n0.005,1,2,3,4\n0.01,1,2,3,4\n", "log.csv", &cols()).unwrap();
        assert!((ok.period - 0.005).abs() < 1e-12);
    }

    #[test]
    fn a_bom_quoted_headers_and_fields_and_semicolons_are_read() {
        let plain = read_log("t,u1,u2,q1,q2\n0,1,2,3,4\n0.005,1,2,3,4\n0.01,1,2,3,4\n", "log.csv", &cols()).unwrap();
        // Excel's "CSV UTF-8": a byte-order mark before the header.
        let bom = "\u{feff}t,u1,u2,q1,q2\n0,1,2,3,4\n0.005,1,2,3,4\n0.01,1,2,3,4\n";
        assert_eq!(read_log(bom, "log.csv", &cols()).unwrap(), plain);
        // Quoted header names and fields, CRLF line ends, spaces around fields.
        let quoted =
            "\"t\",\"u1\",\"u2\",\"q1\",\"q2\"\r\n\"0\", 1 ,2,3,4\r\n0.005,\"1\",2,3,4\r\n0.01,1,2,3,\"4\"\r\n";
        assert_eq!(read_log(quoted, "log.csv", &cols()).unwrap(), plain);
        // A European spreadsheet: `;` between fields (a quoted name may hold a `;`).
        let semi = "\u{feff}\"t\";u1;u2;q1;q2\n0;1;2;3;4\n0.005;1;2;3;4\n0.01;1;2;3;4\n";
        assert_eq!(read_log_delimited(semi, "log.csv", &cols(), b';').unwrap(), plain);
        // Read with the wrong delimiter, the header is one column, and the message says what it read.
        let e = read_log(semi, "log.csv", &cols()).unwrap_err().to_string();
        assert_eq!(
            e,
            "log.csv: line 1 (header): column `t` not found; the header has t;u1;u2;q1;q2; the header line looks `;`-delimited (try --delimiter ';')"
        );
    }

    #[test]
    fn a_wrong_delimiter_is_named_a_duplicate_column_and_a_short_log_are_errors() {
        let rows = "0\t1\t2\t3\t4\n0.005\t1\t2\t3\t4\n0.01\t1\t2\t3\t4\n";
        let e = read_log(&format!("t\tu1\tu2\tq1\tq2\n{rows}"), "log.csv", &cols()).unwrap_err().to_string();
        assert!(e.ends_with("; the header line looks tab-delimited (try --delimiter tab)"), "{e}");
        // A comma file read with `;`: the hint names `,`.
        let comma = "t,u1,u2,q1,q2\n0,1,2,3,4\n0.005,1,2,3,4\n0.01,1,2,3,4\n";
        let e = read_log_delimited(comma, "log.csv", &cols(), b';').unwrap_err().to_string();
        assert!(e.ends_with("the header line looks `,`-delimited (try --delimiter ',')"), "{e}");
        // A column truly missing from a well-read header: no hint.
        let e = read_log("t,u1,u2,q1,x\n0,1,2,3,4\n", "log.csv", &cols()).unwrap_err().to_string();
        assert_eq!(e, "log.csv: line 1 (header): column `q2` not found; the header has t,u1,u2,q1,x");
        // A mapped name twice (issue 25: the first was used silently): both positions named.
        let e = read_log("t,u1,u2,q1,u1,q2\n0,1,2,3,4,5\n", "log.csv", &cols()).unwrap_err().to_string();
        assert_eq!(
            e,
            "log.csv: line 1 (header): column `u1` appears more than once (columns 2 and 5); rename one of them"
        );
        // An unmapped name twice is no ambiguity.
        assert!(
            read_log("t,u1,u2,q1,q2,x,x\n0,1,2,3,4,5,6\n0.005,1,2,3,4,5,6\n0.01,1,2,3,4,5,6\n", "log.csv", &cols())
                .is_ok()
        );
        // Too short: for the period, then for one differentiation window (w = 10: 21 rows).
        let e = read_log("t,u1,u2,q1,q2\n0,1,2,3,4\n0.005,1,2,3,4\n", "log.csv", &cols()).unwrap_err().to_string();
        assert_eq!(
            e,
            "log.csv: too short (2 rows, needs at least 3: the sample period is the median of the time steps)"
        );
        let log = read_log(comma, "log.csv", &cols()).unwrap();
        let e = check_length(&log, "log.csv", 10).unwrap_err().to_string();
        assert_eq!(
            e,
            "log.csv: too short (3 rows, needs at least 21: one centred differentiation window of 2 x 10 + 1 samples)"
        );
        assert!(check_length(&log, "log.csv", 1).is_ok());
    }
}
