//! `dzlab` from a folder outside the repository: `reproduce` runs the built-in (embedded) scenario
//! files and arm models, the same results as from the files on disk; `--set` changes exactly the
//! runs whose scenario file has the key, the study's own rows applied after it; a key no run has
//! is an error naming it; `identify` defaults to the built-in stage-1 scenario.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const SCENARIOS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");

/// A fresh folder under the system temp dir (outside the repository), removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        let dir = std::env::temp_dir().join(format!("dzlab-anywhere-{tag}-{}-{n}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create temp dir");
        let repo = Path::new(SCENARIOS).parent().unwrap().canonicalize().unwrap();
        assert!(!dir.canonicalize().unwrap().starts_with(&repo), "temp dir must be outside the repository");
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs `dzlab args` with `cwd` as working directory.
fn dzlab(cwd: &Path, args: &[&str]) -> Output {
    Command::new(BIN).args(args).current_dir(cwd).output().expect("run dzlab")
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// report.json without its wall-clock fields.
fn report(dir: &Path) -> Value {
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().retain(|k, _| !k.contains("wall_time"));
    v
}

/// `reproduce ffsgr` from a temp folder with the built-in files (computed once for all tests).
fn ffsgr_builtin() -> &'static Value {
    static R: OnceLock<Value> = OnceLock::new();
    R.get_or_init(|| {
        let d = TempDir::new("ffsgr");
        ok(&dzlab(&d.0, &["reproduce", "ffsgr", "--out", "x"]));
        report(&d.0.join("x"))
    })
}

#[test]
fn reproduce_ffsgr_runs_from_outside_the_repository_as_from_the_files() {
    let builtin = ffsgr_builtin();
    assert_eq!(builtin["study"], "ffsgr");
    assert!(builtin.get("set").is_none(), "no --set, no `set` in the report");
    let d = TempDir::new("ffsgr-disk");
    ok(&dzlab(&d.0, &["reproduce", "ffsgr", "--out", "x", "--scenarios", SCENARIOS]));
    assert_eq!(&report(&d.0.join("x")), builtin, "embedded files = scenarios/ on disk");
}

#[test]
fn set_changes_the_runs_whose_file_has_the_key_and_rows_keep_their_own_value() {
    let base = ffsgr_builtin();
    let d = TempDir::new("ffsgr-set");
    ok(&dzlab(&d.0, &["reproduce", "ffsgr", "--out", "y", "--set", "controller.estimator.k2=1e-6"]));
    let set = report(&d.0.join("y"));
    assert_eq!(set["set"], serde_json::json!(["controller.estimator.k2=1e-6"]));
    let runs = |r: &Value| r["runs"].as_array().unwrap().clone();
    for (a, b) in runs(base).iter().zip(&runs(&set)) {
        let name = a["scenario"].as_str().unwrap();
        if name == "ffsgr_rasmc" {
            assert_ne!(a, b, "{name}: RASMC has controller.estimator.k2, so it changes");
        } else {
            assert_eq!(a, b, "{name}: no [controller.estimator], so --set leaves it alone");
        }
    }
    let resolved = std::fs::read_to_string(d.0.join("y/ffsgr_rasmc/scenario.resolved.toml")).unwrap();
    assert!(resolved.lines().any(|l| l.trim() == "k2 = 0.000001"), "{resolved}");
    let pd = std::fs::read_to_string(d.0.join("y/ffsgr_pd/scenario.resolved.toml")).unwrap();
    assert!(!pd.contains("k2"));
    // Sensitivity rows: those that set K2 themselves keep their value (identical results); the
    // others run on the new K2.
    let rows = |r: &Value| r["sensitivity"]["variants"].as_array().unwrap().clone();
    let (before, after) = (rows(base), rows(&set));
    assert_eq!(before.len(), after.len());
    let mut changed = 0;
    for (a, b) in before.iter().zip(&after) {
        let sets_k2 = a["overrides"].as_array().unwrap().iter().any(|o| o.as_str().unwrap().contains("estimator.k2="));
        if sets_k2 {
            assert_eq!(
                a["joint1_steady_state_max_abs_error"], b["joint1_steady_state_max_abs_error"],
                "{}",
                a["label"]
            );
        } else if a["joint1_steady_state_max_abs_error"] != b["joint1_steady_state_max_abs_error"] {
            changed += 1;
        }
    }
    assert!(changed >= 5, "rows without their own K2 use the new one ({changed} changed)");
    // The grid row with K2 = 1e-6 at the default K1 is now the default scenario.
    let default_rows: Vec<&str> =
        after.iter().filter(|v| v["is_default"] == true).map(|v| v["label"].as_str().unwrap()).collect();
    assert!(default_rows.contains(&"K1 = 0.0001, K2 = 0.000001"), "{default_rows:?}");
}

#[test]
fn a_set_key_no_run_of_the_study_has_is_an_error_naming_it() {
    let d = TempDir::new("bad-set");
    for (study, key) in [
        ("ffsgr", "controller.estimator.k3"),
        ("teleop", "estimator.lambdaa"),
        ("actor-critic", "controller.nope"),
        ("ffsgr-6dof", "controller.estimator.k3"),
        ("servo", "controller.estimator.k3"),
    ] {
        let o = dzlab(&d.0, &["reproduce", study, "--out", "z", "--set", &format!("{key}=1.0")]);
        assert!(!o.status.success(), "{study}: should fail");
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(e.trim().lines().count(), 1, "{study}: one line: {e}");
        assert!(e.contains(&format!("--set {key}=1.0")) && e.contains(&format!("`{key}`")), "{study}: {e}");
        assert!(e.contains("(built in)"), "{study}: names the built-in files: {e}");
        assert!(!d.0.join("z").exists(), "{study}: nothing written");
    }
    // A value of the wrong type still names the built-in file and the assignment.
    let o = dzlab(&d.0, &["reproduce", "ffsgr", "--out", "z", "--set", "controller.estimator.k2=\"abc\""]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("scenarios/ffsgr_rasmc.toml (built in)"), "{e}");
}

#[test]
fn ffsgr_6dof_runs_from_outside_with_the_built_in_urdf_and_takes_set() {
    let d = TempDir::new("ffsgr6");
    let w = "[10.0, 0.0, 0.0, 0.0, 0.0, 0.0]";
    let (wd, wc) = (format!("controller.estimator.w_d0={w}"), format!("controller.estimator.w_c0={w}"));
    ok(&dzlab(&d.0, &["reproduce", "ffsgr-6dof", "--out", "x", "--set", &wd, "--set", &wc]));
    let r = report(&d.0.join("x"));
    let text = r["scenarios"].to_string();
    assert!(text.contains("mh24_class.urdf"), "the built-in arm: {text}");
    let rows = r["sensitivity"]["variants"].as_array().unwrap();
    let default: Vec<f64> =
        rows.iter().filter(|v| v["is_default"] == true).map(|v| v["w0"].as_f64().unwrap()).collect();
    assert_eq!(default, [10.0], "the W0 rows set W0 after --set; the default is the --set value");
}

#[test]
fn identify_without_scenario_uses_the_built_in_stage_1() {
    let d = TempDir::new("identify");
    let stage1 = Path::new(SCENARIOS).join("teleop_stage1.toml");
    ok(&dzlab(&d.0, &["run", stage1.to_str().unwrap(), "--out", "run", "--no-plots"]));
    ok(&dzlab(&d.0, &["identify", "--log", "run/trace.csv", "--out", "a.toml"]));
    ok(&dzlab(
        &d.0,
        &["identify", "--log", "run/trace.csv", "--out", "b.toml", "--scenario", stage1.to_str().unwrap()],
    ));
    let (a, b) =
        (std::fs::read_to_string(d.0.join("a.toml")).unwrap(), std::fs::read_to_string(d.0.join("b.toml")).unwrap());
    assert!(a.contains("[[master]]"), "{a}");
    assert_eq!(a, b, "the built-in stage 1 is scenarios/teleop_stage1.toml");
}

#[test]
fn teleop_set_applies_to_the_stage_whose_file_has_the_key() {
    let d = TempDir::new("teleop-set");
    ok(&dzlab(&d.0, &["reproduce", "teleop", "--out", "a"]));
    ok(&dzlab(&d.0, &["reproduce", "teleop", "--out", "b", "--set", "controller.passivity.alpha_shape=[10.0, 10.0]"]));
    let (a, b) = (report(&d.0.join("a")), report(&d.0.join("b")));
    // Stage 1 has no [controller.passivity]: its runs are unchanged; stage 2's change.
    assert_eq!(a["stage1"], b["stage1"]);
    assert_ne!(a["cases"], b["cases"]);
    // The sensitivity row that is now the base case is marked default.
    let default = |r: &Value| -> Vec<String> {
        let rows = r["sensitivity"]["variants"].as_array().unwrap();
        rows.iter().filter(|v| v["is_default"] == true).map(|v| v["label"].as_str().unwrap().to_string()).collect()
    };
    assert_eq!(default(&a), ["alpha_shape = 15.0 1/s"]);
    assert_eq!(default(&b), ["alpha_shape = 10.0 1/s"]);
}
