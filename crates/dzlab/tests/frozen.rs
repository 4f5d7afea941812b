//! Frozen results: every scenario of `scenarios/` through `dzlab run`, and every built-in study
//! through `dzlab reproduce`, hashed (FNV-1a 64 of each `trace.csv`, each `metrics.json`, and each
//! `report.json` with its wall-clock fields removed) and compared with `tests/frozen_hashes.txt`.
//!
//! A refactor keeps every hash. A deliberate change of results (a bug fix, a new default) is
//! re-recorded with `DZLAB_BLESS=1 cargo test --release -p dzlab --test frozen` in a commit of its
//! own that says why.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
const HASHES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/frozen_hashes.txt");

/// Scenario files `dzlab run` takes (every `scenarios/*.toml` but the study-level ones listed
/// here, which only `reproduce` reads).
const NOT_RUNNABLE: &[&str] = &[];

/// The built-in studies.
const STUDIES: &[&str] = &["ffsgr", "ffsgr-6dof", "teleop", "actor-critic", "servo"];

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Removes every key that holds a wall-clock time (the only non-deterministic values).
fn strip_wall_times(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            m.retain(|k, _| !k.contains("wall_time"));
            m.values_mut().for_each(strip_wall_times);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(strip_wall_times),
        _ => {}
    }
}

/// Hashes of the result files under `dir`, keyed `prefix/relative/path`.
fn hash_outputs(dir: &Path, prefix: &str, out: &mut BTreeMap<String, String>) {
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read output dir") {
            let p = e.expect("dir entry").path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            let bytes = match name {
                "trace.csv" | "metrics.json" => std::fs::read(&p).expect("read output"),
                "report.json" => {
                    let mut v: serde_json::Value =
                        serde_json::from_slice(&std::fs::read(&p).expect("read report")).expect("report is JSON");
                    strip_wall_times(&mut v);
                    serde_json::to_vec(&v).expect("serialize")
                }
                _ => continue,
            };
            let rel = p.strip_prefix(dir).expect("under dir").to_string_lossy().replace('\\', "/");
            out.insert(format!("{prefix}/{rel}"), format!("{:016x}", fnv1a(&bytes)));
        }
    }
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-frozen-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn dzlab(args: &[&str], cwd: &Path) {
    let o = Command::new(BIN).args(args).current_dir(cwd).output().expect("run dzlab");
    assert!(o.status.success(), "dzlab {args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn every_scenario_and_study_keeps_its_results() {
    let root = Path::new(ROOT).canonicalize().expect("repository root");
    let mut got = BTreeMap::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(root.join("scenarios"))
        .expect("scenarios/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let tmp = temp_dir("all");
    for f in &files {
        let name = f.file_name().unwrap().to_str().unwrap().to_string();
        if NOT_RUNNABLE.contains(&name.as_str()) {
            continue;
        }
        let out = tmp.join(format!("run-{name}"));
        dzlab(&["run", f.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"], &root);
        hash_outputs(&out, &format!("run/{name}"), &mut got);
    }
    for s in STUDIES {
        let out = tmp.join(format!("reproduce-{s}"));
        dzlab(&["reproduce", s, "--out", out.to_str().unwrap()], &root);
        hash_outputs(&out, &format!("reproduce/{s}"), &mut got);
    }
    let _ = std::fs::remove_dir_all(&tmp);
    let text: String = got.iter().map(|(k, v)| format!("{k} {v}\n")).collect();
    if std::env::var_os("DZLAB_BLESS").is_some() {
        std::fs::write(HASHES, text).expect("write hashes");
        return;
    }
    let want_text = std::fs::read_to_string(HASHES).expect("tests/frozen_hashes.txt (record with DZLAB_BLESS=1)");
    let want: BTreeMap<String, String> = want_text
        .lines()
        .filter_map(|l| l.split_once(' ').map(|(k, v)| (k.to_string(), v.trim().to_string())))
        .collect();
    let mut diffs = Vec::new();
    for (k, v) in &want {
        match got.get(k) {
            None => diffs.push(format!("missing: {k}")),
            Some(g) if g != v => diffs.push(format!("changed: {k} ({v} -> {g})")),
            _ => {}
        }
    }
    for k in got.keys().filter(|k| !want.contains_key(*k)) {
        diffs.push(format!("new: {k}"));
    }
    assert!(diffs.is_empty(), "{} result files differ from the frozen hashes:\n{}", diffs.len(), diffs.join("\n"));
}
