//! Every command takes every scenario kind: `sweep` and `compare` on teleoperation (study B) and
//! actor–critic (study C) files, and a wrong `study` is one line naming the file, the field and
//! the allowed values.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const SCENARIOS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");

fn scenario(name: &str) -> String {
    Path::new(SCENARIOS).join(name).display().to_string()
}

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-kinds-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn dzlab(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("run dzlab")
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn csv(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .expect("read csv")
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

/// Sweep of a stage-2 teleoperation file: one row per delay with the sync errors, each equal
/// to the metrics.json that `dzlab run` writes for the same values.
#[test]
fn sweep_teleop_stage2_rows_equal_dzlab_run() {
    let out = temp("sw-teleop");
    let o = dzlab(&[
        "sweep",
        &scenario("teleop_stage2.toml"),
        "--out",
        out.to_str().unwrap(),
        "--set",
        "duration=1.0",
        "--vary",
        "channel.delay=0.005,0.015",
    ]);
    ok(&o);
    let rows = csv(&out.join("sweep.csv"));
    assert_eq!(rows[0][..4], ["run", "channel.delay", "termination", "sync_max_deg_1"]);
    assert_eq!(rows.len(), 3);
    let run_out = temp("run-teleop");
    ok(&dzlab(&[
        "run",
        &scenario("teleop_stage2.toml"),
        "--out",
        run_out.to_str().unwrap(),
        "--no-plots",
        "--set",
        "duration=1.0",
        "--set",
        "channel.delay=0.015",
    ]));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_out.join("metrics.json")).unwrap()).unwrap();
    let want = m["sync_error"]["max_deg"][0].as_f64().unwrap();
    assert_eq!(rows[2][3].parse::<f64>().unwrap(), want);
    assert!(rows[2][3] != rows[1][3], "the delay changes the sync error");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&run_out);
}

/// Sweep of an actor–critic file: the SPEC per-joint metric columns, as for study A.
#[test]
fn sweep_actor_critic_writes_spec_metrics() {
    let out = temp("sw-ac");
    ok(&dzlab(&[
        "sweep",
        &scenario("ac_pd_small.toml"),
        "--out",
        out.to_str().unwrap(),
        "--set",
        "duration=1.0",
        "--vary",
        "controller.discrete_pd.kp=[0.5,0.5],[1.0,1.0]",
        "--traces",
    ]));
    let text = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header
            .starts_with("run,controller.discrete_pd.kp,termination,convergence_time_s_1,steady_state_max_abs_error_1")
    );
    assert_eq!(text.lines().count(), 3);
    assert!(out.join("run_0001/trace.csv").is_file());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn compare_takes_actor_critic_files() {
    let out = temp("cmp-ac");
    ok(&dzlab(&[
        "compare",
        &scenario("ac_pd_small.toml"),
        &scenario("ac_robust_small.toml"),
        "--out",
        out.to_str().unwrap(),
    ]));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m.as_array().unwrap().len(), 2);
    assert!(out.join("ac_pd_small/trace.csv").is_file());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn an_old_study_key_is_one_line_naming_field_and_the_new_form() {
    let dir = temp("bad-study");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(scenario("ac_pd_small.toml")).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, format!("study = \"actor_critik\"\n{text}")).unwrap();
    for cmd in [
        vec!["run", bad.to_str().unwrap(), "--out", "x"],
        vec!["compare", bad.to_str().unwrap(), bad.to_str().unwrap(), "--out", "x"],
    ] {
        let o = dzlab(&cmd);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains("bad.toml: `study` = \"actor_critik\": allowed no `study` key"), "{err}");
        assert!(err.contains("[controller] kind = \"actor_critic\""), "{err}");
    }
    // A misspelt controller kind lists the allowed kinds.
    let text = std::fs::read_to_string(scenario("ffsgr_pd.toml")).unwrap();
    let bad = dir.join("bad_kind.toml");
    std::fs::write(&bad, text.replacen("kind = \"pd\"", "kind = \"pdd\"", 1)).unwrap();
    let o = dzlab(&["run", bad.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("bad_kind.toml") && err.contains("pdd") && err.contains("`rasmc`"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
