//! Integration tests of the `dzlab` binary: bad input is one line on stderr naming the file and
//! the field, `dzlab run` writes the SPEC outputs, runs are deterministic, divergence keeps the
//! trace, and the first trace row follows the zero-order-hold `t = 0` convention.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const SCENARIOS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");

/// The per-joint base columns of every trace (SPEC contract).
const BASE_HEADER: &str = "t,q_1,dq_1,qref_1,u_1,tau_1,q_2,dq_2,qref_2,u_2,tau_2";

fn scenario(name: &str) -> PathBuf {
    Path::new(SCENARIOS).join(name)
}

/// A fresh, unique folder under the system temp dir; removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        let dir = std::env::temp_dir().join(format!("dzlab-cli-{tag}-{}-{n}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create temp dir");
        Self(dir)
    }

    fn join(&self, p: &str) -> PathBuf {
        self.0.join(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn dzlab(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("run dzlab")
}

/// `dzlab run FILE --out OUT --no-plots [--set S ...]`.
fn run(file: &Path, out: &Path, sets: &[&str]) -> Output {
    let (file, out) = (file.to_str().unwrap(), out.to_str().unwrap());
    let mut args = vec!["run", file, "--out", out, "--no-plots"];
    for s in sets {
        args.push("--set");
        args.push(s);
    }
    dzlab(&args)
}

/// A copy of `base` (from `scenarios/`) with the first occurrence of `from` replaced by `to`.
fn edited_copy(dir: &TempDir, base: &str, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(scenario(base)).expect("read scenario");
    assert!(text.contains(from), "`{from}` not in {base}");
    let path = dir.join("edited.toml");
    std::fs::write(&path, text.replacen(from, to, 1)).expect("write edited scenario");
    path
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).expect("stderr is UTF-8")
}

/// Asserts a failed run whose stderr is exactly one line containing every `needle`; returns it.
fn assert_one_line_error(o: &Output, needles: &[&str]) -> String {
    let err = stderr(o);
    assert!(!o.status.success(), "expected failure, got {:?}; stderr: {err}", o.status);
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "stderr must be exactly one line, got {}: {err:?}", lines.len());
    for n in needles {
        assert!(lines[0].contains(n), "stderr does not contain `{n}`: {err:?}");
    }
    lines[0].to_string()
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = String::from_utf8(read(path)).expect("trace is UTF-8");
    let mut lines = text.lines();
    let header = lines.next().expect("header").split(',').map(str::to_string).collect::<Vec<_>>();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().unwrap_or_else(|_| panic!("bad number `{v}` in {l}")))
                .collect::<Vec<_>>()
        })
        .collect::<Vec<_>>();
    for r in &rows {
        assert_eq!(r.len(), header.len(), "row width differs from header");
    }
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

// ---------------------------------------------------------------------------------------------
// Bad input: exit non-zero, one line on stderr, naming the file and the field (and the range).
// ---------------------------------------------------------------------------------------------

/// A scenario path to an endless source (`/dev/zero`) or a folder stops at once with one line,
/// instead of reading forever; nothing is written.
#[test]
fn endless_or_folder_scenario_is_one_line() {
    let dir = TempDir::new("endless");
    let out = dir.join("out");
    if cfg!(unix) {
        let o = dzlab(&["run", "/dev/zero", "--out", out.to_str().unwrap()]);
        assert_one_line_error(&o, &["/dev/zero: cannot read: more than 16 MiB"]);
    }
    let folder = dir.join("a_folder");
    std::fs::create_dir_all(&folder).unwrap();
    let o = dzlab(&["run", folder.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_one_line_error(&o, &["a_folder: cannot read: is a folder"]);
    assert!(!out.exists(), "nothing written");
}

#[test]
fn malformed_toml_is_one_line_naming_file_and_field() {
    let dir = TempDir::new("syntax");
    // `m1 = 3.0.0` on line 14 of the PD scenario, in [plant].
    let file = edited_copy(&dir, "ffsgr_pd.toml", "m1 = 3.0\n", "m1 = 3.0.0\n");
    let line = std::fs::read_to_string(&file).unwrap().lines().position(|l| l.starts_with("m1 = 3.0.0")).unwrap() + 1;
    let o = run(&file, &dir.join("out"), &[]);
    let f = file.display().to_string();
    let loc = format!("{f}:{line}:");
    assert_one_line_error(&o, &[&loc, "m1"]);
}

#[test]
fn unknown_key_is_one_line_naming_file_and_key() {
    let dir = TempDir::new("unknown");
    let file = edited_copy(&dir, "ffsgr_pd.toml", "m1 = 3.0\n", "masss = 3.0\n");
    let o = run(&file, &dir.join("out"), &[]);
    assert_one_line_error(&o, &[&file.display().to_string(), "masss"]);
}

#[test]
fn negative_mass_is_rejected_with_range() {
    let dir = TempDir::new("mass");
    let file = scenario("ffsgr_pd.toml");
    let o = run(&file, &dir.join("out"), &["plant.m1=-3.0"]);
    assert_one_line_error(&o, &[&file.display().to_string(), "plant.m1", "allowed", "> 0"]);
}

#[test]
fn non_positive_plant_step_is_rejected_with_range() {
    let dir = TempDir::new("step");
    let file = scenario("ffsgr_pd.toml");
    let o = run(&file, &dir.join("out"), &["timing.plant_step=0.0"]);
    assert_one_line_error(&o, &[&file.display().to_string(), "timing.plant_step", "allowed", "> 0"]);
}

#[test]
fn control_period_not_a_multiple_of_plant_step_is_rejected() {
    let dir = TempDir::new("divisor");
    let file = scenario("ffsgr_pd.toml");
    let o = run(&file, &dir.join("out"), &["timing.control_period=0.001", "timing.plant_step=0.0003"]);
    assert_one_line_error(
        &o,
        &[&file.display().to_string(), "timing.plant_step", "allowed", "whole number", "control_period"],
    );
}

#[test]
fn positive_d_minus_is_rejected_with_range() {
    let dir = TempDir::new("dminus");
    let file = scenario("ffsgr_pd.toml");
    let o = run(&file, &dir.join("out"), &["actuator[0].dead_zone.d_minus=5.0"]);
    assert_one_line_error(&o, &[&file.display().to_string(), "actuator[0].dead_zone.d_minus", "allowed", "<= 0"]);
}

#[test]
fn negative_d_plus_in_file_is_rejected_with_range() {
    let dir = TempDir::new("dplus");
    let file = edited_copy(&dir, "ffsgr_pd.toml", "d_plus = 13.0", "d_plus = -1.0");
    let o = run(&file, &dir.join("out"), &[]);
    assert_one_line_error(&o, &[&file.display().to_string(), "actuator[0].dead_zone.d_plus", "allowed", ">= 0"]);
}

#[test]
fn zero_slope_is_rejected_with_range() {
    let dir = TempDir::new("slope");
    let file = scenario("ffsgr_pd.toml");
    let o = run(&file, &dir.join("out"), &["actuator[0].dead_zone.slope_plus=0.0"]);
    assert_one_line_error(&o, &[&file.display().to_string(), "actuator[0].dead_zone.slope_plus", "allowed", "> 0"]);
}

#[test]
fn nan_override_is_rejected_with_range() {
    let dir = TempDir::new("nanset");
    let file = scenario("ffsgr_pd.toml");
    let o = run(&file, &dir.join("out"), &["plant.m2=nan"]);
    assert_one_line_error(&o, &[&file.display().to_string(), "plant.m2", "NaN", "allowed", "> 0"]);
}

#[test]
fn nan_in_file_is_rejected_with_range() {
    let dir = TempDir::new("nanfile");
    let file = edited_copy(&dir, "ffsgr_pd.toml", "m2 = 2.0\n", "m2 = nan\n");
    let o = run(&file, &dir.join("out"), &[]);
    assert_one_line_error(&o, &[&file.display().to_string(), "plant.m2", "NaN", "allowed", "> 0"]);
}

#[test]
fn infinite_and_nan_gains_are_rejected_as_not_finite() {
    let dir = TempDir::new("infkg");
    // In the file (issue 11: "= inf: allowed >= 0" did not say what is wrong, inf is >= 0).
    let file = edited_copy(&dir, "ffsgr_rasmc.toml", "kg = [30.0, 30.0]", "kg = [inf, inf]");
    let e = assert_one_line_error(&run(&file, &dir.join("out"), &[]), &[]);
    assert_eq!(
        e,
        format!("error: {}: `controller.sliding.kg[0]` = inf: must be finite (allowed >= 0)", file.display())
    );
    // From --set, NaN and -inf; a finite value out of range keeps the plain wording.
    let file = scenario("ffsgr_rasmc.toml");
    let f = file.display().to_string();
    let e = assert_one_line_error(&run(&file, &dir.join("out"), &["controller.sliding.kg=[30, nan]"]), &[]);
    assert_eq!(e, format!("error: {f}: `controller.sliding.kg[1]` = NaN: must be finite (allowed >= 0)"));
    let e = assert_one_line_error(&run(&file, &dir.join("out"), &["plant.m2=-inf"]), &[]);
    assert!(e.ends_with("`plant.m2` = -inf: must be finite (allowed > 0 (kg))"), "{e}");
    let e = assert_one_line_error(&run(&file, &dir.join("out"), &["controller.sliding.kg=[-1, 30]"]), &[]);
    assert!(e.ends_with("`controller.sliding.kg[0]` = -1: allowed >= 0"), "{e}");
}

#[test]
fn a_run_stopped_at_t0_by_huge_gains_has_no_converged_joint() {
    // Gains of 1e308 overflow the first command: the run stops at t = 0 (non-finite), and its
    // one-sample trace is inside the band for joint 1. It must not read "converged at 0 s".
    let dir = TempDir::new("hugekg");
    let out = dir.join("out");
    let o = run(
        &scenario("ffsgr_rasmc.toml"),
        &out,
        &["controller.sliding.kg=[1e308, 1e308]", "controller.sliding.ks=[1e308, 1e308]"],
    );
    let e = assert_one_line_error(&o, &["stopped at t = 0", "non-finite"]);
    assert!(e.contains("trace kept in"), "{e}");
    let m: serde_json::Value = serde_json::from_slice(&read(&out.join("metrics.json"))).expect("metrics.json is JSON");
    assert_eq!(m["termination"], "non_finite");
    for j in m["joints"].as_array().unwrap() {
        assert!(j["convergence_time_s"].is_null(), "{j}");
        assert_eq!(j["complete"], false, "{j}");
        assert_eq!(j["stopped_at_s"], 0.0, "{j}");
    }
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(!table.contains("-0.0"), "{table}");
}

// ---------------------------------------------------------------------------------------------
// Outputs of `dzlab run`.
// ---------------------------------------------------------------------------------------------

#[test]
fn run_writes_spec_outputs_and_resolved_scenario_reproduces_trace() {
    let dir = TempDir::new("outputs");
    let out = dir.join("out");
    let file = scenario("ffsgr_rasmc.toml");
    // With plots (the default), to exercise the whole command.
    let o = dzlab(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--set", "duration=1.0"]);
    assert!(o.status.success(), "dzlab run failed: {}", stderr(&o));

    // trace.csv: SPEC header, then the RASMC diagnostics, joint-major.
    let trace = read(&out.join("trace.csv"));
    let text = String::from_utf8(trace.clone()).unwrap();
    let header = text.lines().next().unwrap();
    let expected = format!("{BASE_HEADER},u_ideal_1,u_nn_1,dz_hat_1,s_1,u_ideal_2,u_nn_2,dz_hat_2,s_2");
    assert_eq!(header, expected);
    // 1 s at 1 kHz: samples at t = 0, 0.001, ..., 1.0.
    assert_eq!(text.lines().count(), 1 + 1001);

    // metrics.json.
    let m: serde_json::Value = serde_json::from_slice(&read(&out.join("metrics.json"))).expect("metrics.json is JSON");
    assert_eq!(m["scenario"], "ffsgr_rasmc");
    assert_eq!(m["controller"], "rasmc");
    assert_eq!(m["termination"], "completed");
    assert!((m["duration_s"].as_f64().expect("duration_s is a number") - 1.0).abs() < 1e-12);
    let joints = m["joints"].as_array().expect("joints is an array");
    assert_eq!(joints.len(), 2);
    for j in joints {
        let c = &j["convergence_time_s"];
        assert!(c.is_null() || c.is_f64(), "convergence_time_s is a number or null: {c}");
        for key in ["steady_state_max_abs_error", "rms_error", "max_abs_error", "control_energy", "chattering"] {
            let v = j[key].as_f64().unwrap_or_else(|| panic!("joints[*].{key} is a number: {j}"));
            assert!(v.is_finite() && v >= 0.0, "{key} = {v}");
        }
    }

    // scenario.resolved.toml loads and runs to a byte-identical trace.
    let resolved = out.join("scenario.resolved.toml");
    assert!(resolved.is_file());
    let out2 = dir.join("out2");
    let o2 = run(&resolved, &out2, &[]);
    assert!(o2.status.success(), "resolved scenario failed: {}", stderr(&o2));
    assert!(read(&out2.join("trace.csv")) == trace, "resolved scenario gives a different trace");
    assert_eq!(read(&out2.join("scenario.resolved.toml")), read(&resolved), "resolving is not idempotent");
}

#[test]
fn pd_and_smc_traces_have_spec_header() {
    let dir = TempDir::new("headers");
    for (name, extra) in [("ffsgr_pd.toml", ""), ("ffsgr_smc.toml", ",s_1,s_2")] {
        let out = dir.join(name);
        let o = run(&scenario(name), &out, &["duration=0.01"]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let text = String::from_utf8(read(&out.join("trace.csv"))).unwrap();
        assert_eq!(text.lines().next().unwrap(), format!("{BASE_HEADER}{extra}"), "{name}");
        assert_eq!(text.lines().count(), 1 + 11, "{name}");
    }
}

#[test]
fn same_scenario_twice_gives_identical_trace() {
    let dir = TempDir::new("determinism");
    for name in ["ffsgr_rasmc.toml", "ffsgr_smc.toml", "ffsgr_pd.toml"] {
        let (a, b) = (dir.join(&format!("{name}-a")), dir.join(&format!("{name}-b")));
        for out in [&a, &b] {
            let o = run(&scenario(name), out, &["duration=2.0"]);
            assert!(o.status.success(), "{name}: {}", stderr(&o));
        }
        let (ta, tb) = (read(&a.join("trace.csv")), read(&b.join("trace.csv")));
        assert!(!ta.is_empty());
        assert!(ta == tb, "{name}: two runs differ");
        assert_eq!(read(&a.join("metrics.json")), read(&b.join("metrics.json")), "{name}: metrics differ");
    }
}

#[test]
fn divergence_exits_non_zero_and_keeps_partial_trace() {
    let dir = TempDir::new("diverge");
    let out = dir.join("out");
    // The reference of joint 2 starts at 1 rad; a 0.01 rad box is left within the first periods.
    let o = run(&scenario("ffsgr_pd.toml"), &out, &["duration=1.0", "limits.max_abs_q=0.01"]);
    let err = assert_one_line_error(&o, &["diverged", "t = ", "q = ", "dq = "]);
    // The stop time is printed and lies inside the run.
    let t: f64 = err
        .split("t = ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .expect("time on stderr");
    assert!(t > 0.0 && t < 1.0, "stop time {t}");
    let (header, rows) = read_csv(&out.join("trace.csv"));
    assert!(!rows.is_empty(), "trace keeps at least the first row");
    assert!(rows.len() < 1001, "trace has {} rows, a full run has 1001", rows.len());
    // Rows are the samples before the stop.
    let last_t = rows.last().unwrap()[col(&header, "t")];
    assert!(last_t < t, "last row t = {last_t}, stop at {t}");
    let m: serde_json::Value = serde_json::from_slice(&read(&out.join("metrics.json"))).expect("metrics.json is JSON");
    assert_eq!(m["termination"], "diverged");
    for j in m["joints"].as_array().unwrap() {
        assert!(j["convergence_time_s"].is_null() && j["complete"] == false, "{j}");
        assert!((j["stopped_at_s"].as_f64().unwrap() - last_t).abs() < 1e-12, "{j}");
    }
}

// ---------------------------------------------------------------------------------------------
// Zero-order hold, t = 0 convention.
// ---------------------------------------------------------------------------------------------

#[test]
fn first_row_is_initial_state_and_command_from_it() {
    let dir = TempDir::new("zoh");
    let out = dir.join("out");
    let o = run(&scenario("ffsgr_pd.toml"), &out, &["duration=0.01"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (h, rows) = read_csv(&out.join("trace.csv"));
    let r0 = &rows[0];
    let c = |n: &str| col(&h, n);
    assert_eq!(r0[c("t")], 0.0);
    // Initial state of the scenario: q = dq = 0.
    for n in ["q_1", "q_2", "dq_1", "dq_2"] {
        assert_eq!(r0[c(n)], 0.0, "{n}");
    }
    // Reference at t = 0: q_d = [2 sin 0, cos 0] = [0, 1], q̇_d = [2 · 0.2π, 0].
    assert!((r0[c("qref_1")] - 0.0).abs() < 1e-15);
    assert!((r0[c("qref_2")] - 1.0).abs() < 1e-15);
    let (kp, kd) = (180.0, 30.0);
    let dqref = [2.0 * 0.2 * std::f64::consts::PI, 0.0];
    // G(q = 0) for m1 = 3, m2 = 2, l1 = 0.8, l2 = 1, g = 10: G1 = (m1+m2) l1 g + m2 l2 g = 60, G2 = 20.
    let u1 = kp * (0.0 - 0.0) + kd * (dqref[0] - 0.0) + 60.0;
    let u2 = kp * (1.0 - 0.0) + kd * (dqref[1] - 0.0) + 20.0;
    assert!((r0[c("u_1")] - u1).abs() < 1e-9, "u_1 = {}, expected {u1}", r0[c("u_1")]);
    assert!((r0[c("u_2")] - u2).abs() < 1e-9, "u_2 = {}, expected {u2}", r0[c("u_2")]);
    // Actuator output of that command: dead zone d+ = 13, slope 1, no curvature: τ = u − 13.
    assert!((r0[c("tau_1")] - (u1 - 13.0)).abs() < 1e-9);
    assert!((r0[c("tau_2")] - (u2 - 13.0)).abs() < 1e-9);
    // The next sample is one control period later, and the state has moved.
    assert!((rows[1][c("t")] - 0.001).abs() < 1e-15, "second row t = {}", rows[1][c("t")]);
    assert!(rows[1][c("dq_1")] != 0.0 && rows[1][c("dq_2")] != 0.0);
    // n periods give n + 1 rows; the last is the sample at t = duration.
    assert_eq!(rows.len(), 11);
    assert!((rows[10][c("t")] - 0.01).abs() < 1e-12);
}

/// `dzlab sweep FILE --out OUT ARGS...`.
fn sweep(file: &Path, out: &Path, args: &[&str]) -> Output {
    let mut all = vec!["sweep", file.to_str().unwrap(), "--out", out.to_str().unwrap()];
    all.extend_from_slice(args);
    dzlab(&all)
}

/// `dzlab sweep`: the grid's rows come in order, each equal to the `dzlab run` of the same values.
#[test]
fn sweep_rows_equal_single_runs() {
    let dir = TempDir::new("sweep");
    let out = dir.join("sw");
    let file = scenario("ffsgr_rasmc.toml");
    let o = sweep(
        &file,
        &out,
        &[
            "--set",
            "duration=1.0",
            "--vary",
            "controller.estimator.k1=0.0001,0.01",
            "--vary",
            "timing.control_period=0.001,0.002",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut rd = csv::Reader::from_path(out.join("sweep.csv")).expect("sweep.csv");
    let header = rd.headers().expect("header").clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    let rows: Vec<csv::StringRecord> = rd.records().map(|r| r.expect("row")).collect();
    assert_eq!(rows.len(), 4);
    let expect = [("0.0001", "0.001"), ("0.0001", "0.002"), ("0.01", "0.001"), ("0.01", "0.002")];
    for (row, (k1, period)) in rows.iter().zip(expect) {
        assert_eq!((&row[col("controller.estimator.k1")], &row[col("timing.control_period")]), (k1, period));
    }
    // Row 3 against `dzlab run` with the same overrides.
    let single = dir.join("single");
    let o = run(&file, &single, &["duration=1.0", "controller.estimator.k1=0.01", "timing.control_period=0.002"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(single.join("metrics.json")).expect("metrics")).expect("json");
    for (j, joint) in m["joints"].as_array().expect("joints").iter().enumerate() {
        for key in ["rms_error", "steady_state_max_abs_error", "chattering"] {
            let swept: f64 = rows[3][col(&format!("{key}_{}", j + 1))].parse().expect("number");
            assert_eq!(swept, joint[key].as_f64().expect("number"), "{key}, joint {}", j + 1);
        }
        let swept: f64 = rows[3][col(&format!("chattering_tau_{}", j + 1))].parse().expect("number");
        assert_eq!(swept, joint["chattering_tau"].as_f64().expect("number"));
        // One column per band of `[metrics] bands` (empty when the joint never converged in it).
        for b in joint["convergence"].as_array().expect("bands") {
            let cell = &rows[3][col(&format!("convergence_time_s_band{}_{}", b["band_rad"], j + 1))];
            match b["time_s"].as_f64() {
                Some(t) => assert_eq!(cell.parse::<f64>().expect("number"), t),
                None => assert_eq!(cell, ""),
            }
        }
    }
    // The metric-against-parameter plots: x is the first numeric axis (k1 spans two decades, so
    // in log10), one line per joint and value of the other axis; report.html shows them.
    let svg = std::fs::read_to_string(out.join("sweep_rms_error.svg")).expect("sweep_rms_error.svg");
    assert!(svg.contains("rms_error vs log10(controller.estimator.k1)"), "title");
    for label in ["joint 1, timing.control_period=0.001", "joint 2, timing.control_period=0.002"] {
        assert!(svg.contains(label), "legend {label}");
    }
    let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    assert!(html.contains("rms_error vs log10(controller.estimator.k1)"), "plot inlined in report.html");
}

/// A bad grid value stops the sweep before any run, naming the field and the combination.
#[test]
fn sweep_rejects_a_bad_value_before_running() {
    let dir = TempDir::new("sweep-bad");
    let out = dir.join("sw");
    let o = sweep(&scenario("ffsgr_rasmc.toml"), &out, &["--vary", "controller.estimator.k1=0.001,-1"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("controller.estimator.k1") && err.contains(">= 0") && err.contains("k1=-1"), "{err}");
    assert!(!out.join("sweep.csv").exists());
}

/// Issue 27: docs/guide/cli-reference.md is what the hidden `dzlab cli-reference` prints from the
/// clap definition: every visible command with its options, their help texts and defaults.
#[test]
fn the_committed_cli_reference_is_the_generated_one() {
    let o = dzlab(&["cli-reference"]);
    assert!(o.status.success(), "dzlab cli-reference failed: {}", stderr(&o));
    let generated = String::from_utf8(o.stdout).expect("UTF-8");
    // Every visible command has its section, and an option's help text and default are there.
    let help = dzlab(&["help"]);
    let help = String::from_utf8_lossy(&help.stdout).into_owned();
    let commands: Vec<&str> = help
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .collect();
    assert!(commands.len() >= 10, "`dzlab help` lists {commands:?}");
    for c in &commands {
        assert!(generated.contains(&format!("\n## `dzlab {c}`\n")), "no section for `dzlab {c}`");
    }
    assert!(!generated.contains("cli-reference`\n"), "the hidden command has a section");
    assert!(generated.contains("- `--start <START>` (default `0`): First draw index"), "{generated}");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/guide/cli-reference.md");
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "{} is not the CLI reference generated from the clap definition: regenerate it with \
         `cargo run --release -p dzlab -- cli-reference > docs/guide/cli-reference.md`",
        path.display()
    );
}
