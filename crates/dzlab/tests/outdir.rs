//! Output folders (issue 22): dzlab deletes or replaces only what it wrote itself. User files put
//! into a folder before and during a run survive every later command into it; a checkout, `/` and
//! a foreign non-empty folder are refused without writing anything; one command at a time per
//! folder (the second names the first's PID and exits 2); a killed command leaves the earlier
//! result marked stale; a closed stdout still gives whole files and the manifest.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-outdir-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn dzlab(args: &[&str]) -> Output {
    Command::new(BIN).args(args).current_dir(ROOT).output().expect("run dzlab")
}

fn ok(args: &[&str]) -> Output {
    let o = dzlab(args);
    assert!(o.status.success(), "dzlab {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).expect("manifest.json")).unwrap()
}

fn listed(dir: &Path) -> Vec<String> {
    manifest(dir)["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().to_string()).collect()
}

/// Every entry under `dir` (relative paths), to show that nothing was written.
fn tree(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            out.push(e.path().strip_prefix(dir).unwrap().display().to_string());
            if e.file_type().unwrap().is_dir() {
                stack.push(e.path());
            }
        }
    }
    out.sort();
    out
}

/// A long run in the background (killed when dropped).
struct Background(std::process::Child);

impl Drop for Background {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn long_run(out: &Path) -> Background {
    let child = Command::new(BIN)
        .args(["run", "scenarios/ffsgr_rasmc.toml", "--no-plots", "--out", out.to_str().unwrap()])
        .args(["--set", "duration=100000", "--set", "output.trace_every=1000", "--max-output-gb", "100"])
        .current_dir(ROOT)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn dzlab");
    // Wait until it holds the folder (its lock file names it).
    let start = Instant::now();
    while std::fs::read_to_string(out.join(".dzlab.lock")).map_or(true, |s| s.trim() != child.id().to_string()) {
        assert!(start.elapsed() < Duration::from_secs(30), "the background run did not start");
        std::thread::sleep(Duration::from_millis(10));
    }
    Background(child)
}

#[test]
fn user_files_survive_every_command_into_the_folder() {
    let out = temp_dir("user");
    let o = out.to_str().unwrap();
    ok(&["run", "scenarios/ffsgr_rasmc.toml", "--out", o, "--set", "duration=1"]);
    // Before a run: a note, a file in a sub-folder, and a file of the same name as one of dzlab's
    // earlier outputs that the user then edited (dzlab's, changed since: kept, never removed).
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    std::fs::create_dir_all(out.join("mydata")).unwrap();
    std::fs::write(out.join("mydata/log.txt"), "log").unwrap();
    std::fs::write(out.join("sliding.svg"), "<svg>edited by hand</svg>").unwrap();
    // During a run: a long run holds the folder; the user edits and creates files meanwhile.
    {
        let bg = long_run(&out);
        std::fs::write(out.join("notes.txt"), "mine, edited during the run").unwrap();
        std::fs::create_dir_all(out.join("src")).unwrap();
        std::fs::write(out.join("src/new.py"), "print(1)\n").unwrap();
        std::thread::sleep(Duration::from_millis(300));
        // Stop it as Ctrl-C would: it finishes its files and its manifest.
        Command::new("kill").args(["-INT", &bg.0.id().to_string()]).status().unwrap();
        let mut bg = bg;
        let st = bg.0.wait().unwrap();
        assert_eq!(st.code(), Some(130));
    }
    let files = listed(&out);
    for f in ["notes.txt", "src/new.py", "mydata/log.txt", "sliding.svg"] {
        assert!(!files.contains(&f.to_string()), "{f} is not dzlab's: {files:?}");
    }
    // Three more commands into the folder.
    ok(&["run", "scenarios/ffsgr_pd.toml", "--out", o, "--set", "duration=1"]);
    let rep = ok(&["reproduce", "ffsgr", "--out", o]);
    ok(&["sweep", "scenarios/ffsgr_pd.toml", "--out", o, "--vary", "duration=0.5,1"]);
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine, edited during the run");
    assert_eq!(std::fs::read_to_string(out.join("src/new.py")).unwrap(), "print(1)\n");
    assert_eq!(std::fs::read_to_string(out.join("mydata/log.txt")).unwrap(), "log");
    assert_eq!(std::fs::read_to_string(out.join("sliding.svg")).unwrap(), "<svg>edited by hand</svg>");
    // The earlier commands' own files are gone; the kept ones were named once per command.
    assert!(!out.join("trace.csv").exists() && !out.join("report.json").exists(), "{:?}", tree(&out));
    assert!(out.join("sweep.csv").exists());
    let err = String::from_utf8_lossy(&rep.stderr);
    assert_eq!(err.matches("kept 4 files dzlab did not write").count(), 1, "{err}");
    assert!(err.contains("mydata/log.txt") && err.contains("src/new.py"), "{err}");
    let m = manifest(&out);
    assert_eq!(m["complete"], true);
    assert!(m.get("in_progress").is_none());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_file_dzlab_did_not_write_is_never_replaced_without_force() {
    let out = temp_dir("replace");
    let o = out.to_str().unwrap();
    ok(&["run", "scenarios/ffsgr_pd.toml", "--out", o, "--set", "duration=0.5"]);
    // RASMC writes sliding.svg, which the PD run did not: the user's file of that name stays.
    std::fs::write(out.join("sliding.svg"), "mine").unwrap();
    let r = dzlab(&["run", "scenarios/ffsgr_rasmc.toml", "--out", o, "--set", "duration=0.5"]);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("sliding.svg") && err.contains("not written by dzlab") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read_to_string(out.join("sliding.svg")).unwrap(), "mine");
    // What it computed before the refusal is kept and listed (the manifest says incomplete).
    let m = manifest(&out);
    assert_eq!(m["complete"], false);
    assert!(listed(&out).contains(&"trace.csv".to_string()));
    // --force replaces it.
    ok(&["--force", "run", "scenarios/ffsgr_rasmc.toml", "--out", o, "--set", "duration=0.5"]);
    assert_ne!(std::fs::read_to_string(out.join("sliding.svg")).unwrap(), "mine");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_checkout_the_root_and_a_foreign_folder_are_refused_without_writing() {
    // A checkout: a folder holding .git.
    let repo = temp_dir("checkout");
    std::fs::create_dir_all(repo.join(".git")).unwrap();
    std::fs::write(repo.join("main.rs"), "fn main() {}\n").unwrap();
    let before = tree(&repo);
    for force in [false, true] {
        let mut args = vec!["run", "scenarios/ffsgr_pd.toml", "--out", repo.to_str().unwrap()];
        if force {
            args.insert(0, "--force");
        }
        let r = dzlab(&args);
        assert_eq!(r.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&r.stderr).contains("a checkout (it holds .git)"));
        assert_eq!(tree(&repo), before, "nothing written into the checkout");
    }
    // This project's own checkout (when the tests run from one).
    if Path::new(ROOT).join(".git").exists() {
        let r = dzlab(&["run", "scenarios/ffsgr_pd.toml", "--out", "."]);
        assert_eq!(r.status.code(), Some(2));
        assert!(!Path::new(ROOT).join("manifest.json").exists() && !Path::new(ROOT).join(".dzlab.lock").exists());
    }
    // The filesystem root.
    let had = ["/manifest.json", "/.dzlab.lock", "/trace.csv"].map(|p| Path::new(p).exists());
    let r = dzlab(&["--force", "run", "scenarios/ffsgr_pd.toml", "--out", "/"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("a filesystem root"));
    assert_eq!(["/manifest.json", "/.dzlab.lock", "/trace.csv"].map(|p| Path::new(p).exists()), had);
    // A non-empty folder that is not dzlab's: refused, naming the first file; --force writes.
    let foreign = temp_dir("foreign");
    std::fs::create_dir_all(foreign.join("data")).unwrap();
    std::fs::write(foreign.join("data/results.csv"), "1,2\n").unwrap();
    let before = tree(&foreign);
    let r = dzlab(&["run", "scenarios/ffsgr_pd.toml", "--out", foreign.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("not a dzlab output folder") && err.contains("data/results.csv"), "{err}");
    assert_eq!(tree(&foreign), before);
    ok(&["--force", "run", "scenarios/ffsgr_pd.toml", "--out", foreign.to_str().unwrap(), "--set", "duration=0.5"]);
    assert_eq!(std::fs::read_to_string(foreign.join("data/results.csv")).unwrap(), "1,2\n");
    assert!(!listed(&foreign).contains(&"data/results.csv".to_string()));
    let _ = std::fs::remove_dir_all(&repo);
    let _ = std::fs::remove_dir_all(&foreign);
}

#[test]
fn two_commands_into_one_folder_the_second_names_the_first_and_exits_2() {
    let out = temp_dir("lock");
    let o = out.to_str().unwrap();
    let bg = long_run(&out);
    let pid = bg.0.id().to_string();
    let r = dzlab(&["run", "scenarios/ffsgr_pd.toml", "--out", o]);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains(&format!("process {pid}")) && err.contains("--wait"), "{err}");
    // --wait: waits for the first to end (here: it is stopped after a while).
    let waiter = Command::new(BIN)
        .args(["--wait", "run", "scenarios/ffsgr_pd.toml", "--out", o, "--set", "duration=0.5", "--no-plots"])
        .current_dir(ROOT)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    Command::new("kill").args(["-INT", &pid]).status().unwrap();
    let w = waiter.wait_with_output().unwrap();
    assert!(w.status.success(), "{}", String::from_utf8_lossy(&w.stderr));
    assert!(String::from_utf8_lossy(&w.stderr).contains("waiting (--wait)"));
    drop(bg);
    assert_eq!(manifest(&out)["complete"], true);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_killed_command_leaves_the_earlier_result_marked_stale() {
    let out = temp_dir("killed");
    let o = out.to_str().unwrap();
    ok(&["run", "scenarios/ffsgr_pd.toml", "--out", o, "--set", "duration=0.5"]);
    assert_eq!(manifest(&out)["complete"], true);
    let mut bg = long_run(&out);
    bg.0.kill().unwrap(); // SIGKILL: no handler runs
    bg.0.wait().unwrap();
    let m = manifest(&out);
    assert_eq!(m["complete"], false, "{m}");
    assert!(m["in_progress"].is_u64());
    // The earlier files are still listed as dzlab's: the next command cleans them.
    assert!(listed(&out).contains(&"tracking_1.svg".to_string()));
    ok(&["run", "scenarios/ffsgr_pd.toml", "--out", o, "--set", "duration=0.5", "--no-plots"]);
    assert!(!out.join("tracking_1.svg").exists());
    assert!(tree(&out).iter().all(|f| !f.ends_with(".tmp")), "{:?}", tree(&out));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_closed_stdout_still_gives_whole_files_and_the_manifest() {
    let out = temp_dir("pipe");
    let mut child = Command::new(BIN)
        .args(["reproduce", "ffsgr", "--out", out.to_str().unwrap()])
        .current_dir(ROOT)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    // `| head -0`: the reader is gone before the first line.
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(0), "{err}");
    let m = manifest(&out);
    assert_eq!(m["complete"], true);
    assert!(listed(&out).contains(&"report.json".to_string()) && out.join("report.html").is_file());
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert!(r["claims"].is_array());
    let _ = std::fs::remove_dir_all(&out);
}
