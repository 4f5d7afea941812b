//! Long runs (issue 11): the Arrow trace reads back equal to the CSV one, `[output] trace_every`
//! decimates the trace and not the metrics, oversized runs are refused before they start, a reused
//! folder keeps only this run's files, and a closed stdout ends dzlab quietly.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-long-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn dzlab(args: &[&str]) -> Output {
    Command::new(BIN).args(args).current_dir(ROOT).output().expect("run dzlab")
}

fn ok(args: &[&str]) {
    let o = dzlab(args);
    assert!(o.status.success(), "dzlab {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).expect("trace.csv");
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    (header, lines.map(|l| l.split(',').map(|c| c.parse().unwrap()).collect()).collect())
}

#[test]
fn the_arrow_trace_reads_back_equal_to_the_csv_trace() {
    let (csv_dir, arrow_dir) = (temp_dir("csv"), temp_dir("arrow"));
    for (dir, fmt) in [(&csv_dir, "\"csv\""), (&arrow_dir, "\"arrow\"")] {
        let set = format!("output.format={fmt}");
        ok(&[
            "run",
            "scenarios/ffsgr_rasmc.toml",
            "--out",
            dir.to_str().unwrap(),
            "--no-plots",
            "--set",
            "duration=70",
            "--set",
            &set,
        ]);
    }
    let (header, rows) = csv_rows(&csv_dir.join("trace.csv"));
    assert!(!arrow_dir.join("trace.csv").exists());
    let file = std::fs::File::open(arrow_dir.join("trace.arrow")).expect("trace.arrow");
    let reader = arrow_ipc::reader::FileReader::try_new(file, None).expect("an Arrow IPC file");
    let names: Vec<String> = reader.schema().fields().iter().map(|f| f.name().clone()).collect();
    assert_eq!(names, header);
    let mut k = 0;
    let mut batches = 0;
    for batch in reader {
        let batch = batch.expect("batch");
        batches += 1;
        let cols: Vec<&arrow_array::Float64Array> =
            batch.columns().iter().map(|c| c.as_any().downcast_ref().expect("Float64 column")).collect();
        for r in 0..batch.num_rows() {
            for (c, col) in cols.iter().enumerate() {
                assert_eq!(col.value(r).to_bits(), rows[k][c].to_bits(), "row {k}, column {}", header[c]);
            }
            k += 1;
        }
    }
    assert_eq!(k, rows.len(), "every row");
    assert!(batches > 1, "70 001 rows span several record batches");
    // Same metrics, either format.
    assert_eq!(
        std::fs::read(csv_dir.join("metrics.json")).unwrap(),
        std::fs::read(arrow_dir.join("metrics.json")).unwrap()
    );
    // Writing CSV into the Arrow folder replaces the trace: never two traces in one folder.
    ok(&[
        "run",
        "scenarios/ffsgr_rasmc.toml",
        "--out",
        arrow_dir.to_str().unwrap(),
        "--no-plots",
        "--set",
        "duration=1",
    ]);
    assert!(arrow_dir.join("trace.csv").exists() && !arrow_dir.join("trace.arrow").exists());
    let _ = std::fs::remove_dir_all(&csv_dir);
    let _ = std::fs::remove_dir_all(&arrow_dir);
}

#[test]
fn trace_every_decimates_the_trace_and_not_the_metrics() {
    let (full, every) = (temp_dir("full"), temp_dir("every"));
    ok(&["run", "scenarios/ffsgr_rasmc.toml", "--out", full.to_str().unwrap(), "--no-plots", "--set", "duration=1"]);
    ok(&[
        "run",
        "scenarios/ffsgr_rasmc.toml",
        "--out",
        every.to_str().unwrap(),
        "--no-plots",
        "--set",
        "duration=1",
        "--set",
        "output.trace_every=7",
    ]);
    let (_, all) = csv_rows(&full.join("trace.csv"));
    let (_, some) = csv_rows(&every.join("trace.csv"));
    // Samples 0, 7, …, 994 and the last one (1000).
    let want: Vec<&Vec<f64>> = all.iter().step_by(7).chain(std::iter::once(all.last().unwrap())).collect();
    assert_eq!(some.len(), 144);
    assert_eq!(some.iter().collect::<Vec<_>>(), want);
    assert_eq!(std::fs::read(full.join("metrics.json")).unwrap(), std::fs::read(every.join("metrics.json")).unwrap());
    let resolved = std::fs::read_to_string(every.join("scenario.resolved.toml")).unwrap();
    assert!(resolved.contains("[output]") && resolved.contains("trace_every = 7"), "{resolved}");
    let plain = std::fs::read_to_string(full.join("scenario.resolved.toml")).unwrap();
    assert!(!plain.contains("[output]"), "the default is not written");
    let _ = std::fs::remove_dir_all(&full);
    let _ = std::fs::remove_dir_all(&every);
}

#[test]
fn oversized_and_bad_outputs_are_refused_before_anything_runs() {
    let out = temp_dir("huge");
    let o = dzlab(&["run", "scenarios/ffsgr_rasmc.toml", "--out", out.to_str().unwrap(), "--set", "duration=1e9"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.contains("1000000000001 rows x 19 columns"), "{err}");
    assert!(err.contains("over the limit of 2.0 GB") && err.contains("output.trace_every="), "{err}");
    assert!(!out.exists(), "nothing written");
    // --max-output-gb lowers or raises the limit.
    let o = dzlab(&[
        "run",
        "scenarios/ffsgr_rasmc.toml",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "duration=100",
        "--max-output-gb",
        "0.01",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("over the limit of 10 MB"));
    ok(&[
        "run",
        "scenarios/ffsgr_rasmc.toml",
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
        "--set",
        "duration=10",
        "--max-output-gb",
        "0.01",
    ]);
    // A sweep with --traces counts every run.
    let o = dzlab(&[
        "sweep",
        "scenarios/ffsgr_rasmc.toml",
        "--out",
        out.to_str().unwrap(),
        "--traces",
        "--set",
        "duration=3000",
        "--vary",
        "controller.estimator.k1=0.001,0.002",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("for 2 runs"), "{err}");
    for (set, field) in [("output.trace_every=0", "output.trace_every"), ("output.format=\"parquet\"", "output.format")]
    {
        let o = dzlab(&["run", "scenarios/ffsgr_rasmc.toml", "--out", out.to_str().unwrap(), "--set", set]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(field), "{set}: {err}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_reused_folder_keeps_only_this_runs_files() {
    let out = temp_dir("reuse");
    let o = out.to_str().unwrap();
    ok(&["run", "scenarios/ffsgr_rasmc.toml", "--out", o, "--set", "duration=1"]);
    assert!(out.join("dead_zone_1.svg").exists() && out.join("sliding.svg").exists());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    ok(&["run", "scenarios/ffsgr_pd.toml", "--out", o, "--set", "duration=1"]);
    assert!(!out.join("dead_zone_1.svg").exists(), "RASMC's plot of the earlier run removed");
    assert!(!out.join("sliding.svg").exists());
    assert!(out.join("tracking_1.svg").exists() && out.join("trace.csv").exists());
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine", "not dzlab's: left alone");
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["complete"], true);
    let files: Vec<&str> = m["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
    assert!(files.contains(&"trace.csv") && files.contains(&"metrics.json") && !files.contains(&"notes.txt"));
    assert!(!files.contains(&"sliding.svg"));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_closed_stdout_ends_dzlab_quietly() {
    let out = temp_dir("pipe");
    let mut child = Command::new(BIN)
        .args([
            "run",
            "scenarios/ffsgr_rasmc.toml",
            "--out",
            out.to_str().unwrap(),
            "--no-plots",
            "--set",
            "duration=20",
        ])
        .current_dir(ROOT)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    // Close the reading end before the run prints its table (as `| head -0` would).
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(out.join("metrics.json").exists(), "the files were written before the print");
    let _ = std::fs::remove_dir_all(&out);
}
