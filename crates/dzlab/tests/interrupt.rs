//! SIGINT mid-way through `dzlab run` and `dzlab sweep --traces` (issue 11): every file left is
//! whole and parseable, metrics.json says interrupted, sweep.csv holds every finished run, and
//! `--resume` completes the sweep into exactly the files of an uninterrupted one; the same for a
//! Monte Carlo study.
//!
//! Robust on a loaded machine: the signal is sent once the output shows the run in progress (the
//! streamed trace has grown, the sweep journal holds finished runs), never after a fixed sleep,
//! and the runs are long enough that they cannot all be over by then.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-interrupt-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn wait_for(what: &str, child: &mut Child, cond: impl Fn() -> bool) {
    let start = Instant::now();
    while !cond() {
        if let Some(status) = child.try_wait().expect("try_wait") {
            panic!("dzlab exited ({status}) before {what}");
        }
        assert!(start.elapsed() < Duration::from_secs(300), "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn sigint(child: &Child) {
    let ok = Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill").success();
    assert!(ok, "kill -INT failed");
}

fn spawn(args: &[&str]) -> Child {
    Command::new(BIN)
        .args(args)
        .current_dir(ROOT)
        .env("RAYON_NUM_THREADS", "2")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn dzlab")
}

fn finish(mut child: Child) -> (Option<i32>, String) {
    let status = child.wait().expect("wait");
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut err);
    }
    (status.code(), err)
}

/// A whole CSV trace: a header, rows of the same width ending in a newline, every cell a number.
/// Returns the rows.
fn check_trace(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(text.ends_with('\n'), "{} does not end with a whole row", path.display());
    let mut lines = text.lines();
    let width = lines.next().expect("header").split(',').count();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            let cells: Vec<f64> = l
                .split(',')
                .map(|c| c.parse().unwrap_or_else(|_| panic!("{}: cell `{c}` is not a number", path.display())))
                .collect();
            assert_eq!(
                cells.len(),
                width,
                "{}: a row of {} cells under a header of {width}",
                path.display(),
                cells.len()
            );
            cells
        })
        .collect();
    assert!(!rows.is_empty(), "{} has no rows", path.display());
    rows
}

fn json(path: &Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

fn no_temporaries(dir: &Path) {
    for e in walk(dir) {
        let name = e.file_name().unwrap().to_string_lossy().into_owned();
        assert!(!name.ends_with(".tmp") && name != ".dzlab-writing", "left behind: {}", e.display());
    }
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read_dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn sigint_stops_a_run_at_a_sample_with_whole_files() {
    let out = temp_dir("run");
    let out_s = out.to_str().unwrap();
    // One simulated hour: far longer than the wait for its first megabyte.
    let mut child =
        spawn(&["run", "scenarios/ffsgr_rasmc.toml", "--out", out_s, "--no-plots", "--set", "duration=3600"]);
    let tmp = out.join(".trace.csv.tmp");
    wait_for("the streamed trace to grow", &mut child, || std::fs::metadata(&tmp).is_ok_and(|m| m.len() > 4 << 20));
    sigint(&child);
    let (code, err) = finish(child);
    assert_eq!(code, Some(130), "exit status of an interrupted run; stderr: {err}");
    assert!(err.contains("interrupted at t = "), "stderr says where it stopped: {err}");
    no_temporaries(&out);
    let rows = check_trace(&out.join("trace.csv"));
    let m = json(&out.join("metrics.json"));
    assert_eq!(m["termination"], "interrupted");
    let t_last = rows.last().unwrap()[0];
    assert_eq!(m["interrupted_at_s"].as_f64(), Some(t_last), "metrics.json's time is the trace's last sample");
    assert_eq!(m["duration_s"].as_f64(), Some(t_last));
    assert!(t_last > 0.0 && t_last < 3600.0, "stopped mid-way: {t_last}");
    // The rows are the samples 0, T, 2T, … up to the last one, none missing.
    assert_eq!(rows.len(), (t_last / 0.001).round() as usize + 1);
    let manifest = json(&out.join("manifest.json"));
    assert_eq!(manifest["complete"], false);
    assert!(manifest["files"].as_array().unwrap().iter().any(|f| f == "trace.csv"));
    // report.html is the run's page (not the "not finished" placeholder), and it says where the
    // run stopped.
    let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    assert!(html.contains("interrupted at t = ") && html.contains("ffsgr_rasmc"), "report.html of the interrupted run");
    let _ = std::fs::remove_dir_all(&out);
}

fn sweep_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "sweep",
        "scenarios/ffsgr_rasmc.toml",
        "--out",
        out,
        "--traces",
        "--set",
        "duration=200",
        "--set",
        "output.trace_every=100",
        "--vary",
        "controller.estimator.k1=0.0001,0.0002,0.0003,0.0004,0.0005,0.0006,0.0007,0.0008,0.0009,0.001,0.0011,0.0012",
    ];
    a.extend_from_slice(extra);
    a
}

#[test]
fn sigint_keeps_every_finished_sweep_run_and_resume_completes_it() {
    let out = temp_dir("sweep");
    let reference = temp_dir("sweep-ref");
    let out_s = out.to_str().unwrap();
    let mut child = spawn(&sweep_args(out_s, &[]));
    let journal = out.join("sweep.journal.jsonl");
    // The identity line and two finished runs.
    wait_for("two finished runs in the journal", &mut child, || {
        std::fs::read_to_string(&journal).is_ok_and(|t| t.lines().count() >= 3)
    });
    sigint(&child);
    let (code, err) = finish(child);
    assert_eq!(code, Some(130), "exit status of an interrupted sweep; stderr: {err}");
    assert!(err.contains("--resume"), "stderr says how to continue: {err}");
    no_temporaries(&out);
    let status = json(&out.join("sweep.status.json"));
    assert_eq!(status["complete"], false);
    let finished = status["finished"].as_u64().unwrap() as usize;
    assert!((2..12).contains(&finished), "finished {finished} of 12");
    // sweep.csv: every finished run, in grid order, with whole rows.
    let mut rd = csv::Reader::from_path(out.join("sweep.csv")).expect("sweep.csv");
    let width = rd.headers().expect("header").len();
    let runs: Vec<usize> = rd
        .records()
        .map(|r| {
            let r = r.expect("whole record");
            assert_eq!(r.len(), width);
            r[0].parse().expect("run index")
        })
        .collect();
    assert_eq!(runs.len(), finished);
    assert!(runs.windows(2).all(|w| w[0] < w[1]), "grid order: {runs:?}");
    assert_eq!(json(&out.join("sweep.json")).as_array().unwrap().len(), finished);
    let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    assert!(
        html.contains(&format!("interrupted, {finished} of 12 runs finished")),
        "report.html of the interrupted sweep"
    );
    // Every run folder left is whole: finished runs completed, runs cut short say interrupted.
    for d in std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().path()).filter(|p| p.is_dir()) {
        check_trace(&d.join("trace.csv"));
        let m = json(&d.join("metrics.json"));
        let i: usize = d.file_name().unwrap().to_str().unwrap()["run_".len()..].parse().unwrap();
        let want = if runs.contains(&i) { "completed" } else { "interrupted" };
        assert_eq!(m["termination"], want, "{}", d.display());
    }

    let (code, err) = finish(spawn(&sweep_args(out_s, &["--resume"])));
    assert_eq!(code, Some(0), "resume: {err}");
    let (code, err) = finish(spawn(&sweep_args(reference.to_str().unwrap(), &[])));
    assert_eq!(code, Some(0), "reference sweep: {err}");
    assert_eq!(json(&out.join("sweep.status.json"))["complete"], true);
    assert!(!journal.exists(), "a completed sweep drops its journal");
    for f in ["sweep.csv", "sweep.json"] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(reference.join(f)).unwrap(),
            "{f} of the resumed sweep differs from the uninterrupted one"
        );
    }
    for i in 0..12 {
        for f in ["trace.csv", "metrics.json"] {
            let p = format!("run_{i:04}/{f}");
            assert_eq!(std::fs::read(out.join(&p)).unwrap(), std::fs::read(reference.join(&p)).unwrap(), "{p}");
        }
    }
    no_temporaries(&out);
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&reference);
}

fn montecarlo_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "montecarlo",
        "scenarios/ffsgr_rasmc.toml",
        "--out",
        out,
        "--draws",
        "12",
        "--seed",
        "5",
        "--set",
        "duration=1000",
        "--draw",
        "controller.estimator.k1=uniform(0.0001,0.001)",
    ];
    a.extend_from_slice(extra);
    a
}

/// SIGINT mid-way through `dzlab montecarlo`: the files hold every finished draw, in draw order;
/// `--resume` runs the missing draws only, and the result equals an uninterrupted study's bytes.
#[test]
fn sigint_keeps_every_finished_draw_and_resume_completes_the_study() {
    let out = temp_dir("mc");
    let reference = temp_dir("mc-ref");
    let out_s = out.to_str().unwrap();
    let mut child = spawn(&montecarlo_args(out_s, &[]));
    let journal = out.join("montecarlo.journal.jsonl");
    wait_for("two finished draws in the journal", &mut child, || {
        std::fs::read_to_string(&journal).is_ok_and(|t| t.lines().count() >= 3)
    });
    sigint(&child);
    let (code, err) = finish(child);
    assert_eq!(code, Some(130), "exit status of an interrupted study; stderr: {err}");
    assert!(err.contains("--resume"), "stderr says how to continue: {err}");
    no_temporaries(&out);
    assert_eq!(json(&out.join("manifest.json"))["complete"], false);
    let mut rd = csv::Reader::from_path(out.join("montecarlo.csv")).expect("montecarlo.csv");
    let draws: Vec<u64> = rd.records().map(|r| r.expect("whole record")[0].parse().expect("draw")).collect();
    assert!((2..12).contains(&draws.len()), "finished {} of 12", draws.len());
    assert!(draws.windows(2).all(|w| w[0] < w[1]), "draw order: {draws:?}");
    assert_eq!(json(&out.join("montecarlo.json"))["rows"].as_array().unwrap().len(), draws.len());
    // Resumed with other inputs: refused, nothing changed.
    let (code, err) = finish(spawn(&montecarlo_args(out_s, &["--resume", "--start", "1"])));
    assert_ne!(code, Some(0));
    assert!(err.contains("was started with another"), "{err}");

    let args: Vec<&str> = montecarlo_args(out_s, &["--resume"]);
    let (code, err) = finish(spawn(&args));
    assert_eq!(code, Some(0), "resume: {err}");
    let (code, err) = finish(spawn(&montecarlo_args(reference.to_str().unwrap(), &[])));
    assert_eq!(code, Some(0), "reference study: {err}");
    assert!(!journal.exists(), "a completed study drops its journal");
    assert_eq!(json(&out.join("manifest.json"))["complete"], true);
    for f in ["montecarlo.csv", "montecarlo.json", "summary.json"] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(reference.join(f)).unwrap(),
            "{f} of the resumed study differs from the uninterrupted one"
        );
    }
    no_temporaries(&out);
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&reference);
}
