//! `[limits] joints = "warn" | "stop" | "ignore"` (issue 25): a URDF run whose reference drives
//! the joint past its position limit (`tests/fixtures/pendulum_past_limit.toml`, 2 s).
//!
//! - `"warn"` (the default): the run completes, one warning line names the time, the joint, its
//!   value and the limits, and `metrics.json` lists the crossing under `joint_limits`; the trace is
//!   the one of `"ignore"`, byte for byte;
//! - `"stop"`: the run stops at the first sample beyond the limit (exit 2, an error line naming the
//!   joint, the value, the limits and the time), the trace ending with that sample;
//! - `"ignore"`: no warning, no `joint_limits` key;
//! - `"stop"` on the 2-link arm is refused (exit 2) naming the field and the allowed values;
//! - a coupled mimic joint is checked against its own limits (`tests/fixtures/mimic_past_limit.toml`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/pendulum_past_limit.toml");
/// The URDF's `<limit upper="3.14159">` as written (not π).
#[allow(clippy::approx_constant)]
const UPPER: f64 = 3.14159;

fn run(tag: &str, set: &[&str]) -> (PathBuf, Output) {
    let out = std::env::temp_dir().join(format!("dzlab_joint_limits_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut cmd = Command::new(BIN);
    cmd.args(["run", FIXTURE, "--out"]).arg(&out).arg("--no-plots");
    for s in set {
        cmd.args(["--set", s]);
    }
    (out.clone(), cmd.output().expect("run dzlab"))
}

fn metrics(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap()
}

/// `(t, q_1)` of every trace row.
fn trace(out: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (it, iq) = (header.iter().position(|h| *h == "t").unwrap(), header.iter().position(|h| *h == "q_1").unwrap());
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[it], v[iq])
        })
        .collect()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn warn_stop_and_ignore_on_a_reference_past_the_limit() {
    // warn (the default): completes, warns once, records the crossing.
    let (warn_dir, o) = run("warn", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = trace(&warn_dir);
    assert_eq!(rows.len(), 2001, "a completed 2 s run at 1 kHz");
    let first = rows.iter().position(|&(_, q)| q > UPPER).expect("the reference drives the joint past its limit");
    let (t_cross, q_cross) = rows[first];
    assert!((1.0..1.3).contains(&t_cross), "crossing at {t_cross}");
    let err = stderr(&o);
    let warnings: Vec<&str> = err.lines().filter(|l| l.contains("outside its position limits")).collect();
    assert_eq!(warnings.len(), 1, "one warning for the one joint: {}", stderr(&o));
    let w = warnings[0];
    assert!(w.starts_with("warning: ") && w.contains("pendulum_past_limit.toml"), "{w}");
    assert!(w.contains(&format!("at t = {t_cross:.6} s joint `servo` (q_1) = {q_cross}")), "{w}");
    assert!(w.contains("[-3.14159, 3.14159]"), "{w}");
    let m = metrics(&warn_dir);
    assert_eq!(m["termination"], "completed");
    let c = m["joint_limits"].as_array().expect("joint_limits listed");
    assert_eq!(c.len(), 1);
    assert_eq!(c[0]["joint"], "servo");
    assert_eq!(c[0]["coordinate"], 1);
    assert_eq!(c[0]["t"].as_f64(), Some(t_cross));
    assert_eq!(c[0]["value"].as_f64(), Some(q_cross));
    assert_eq!((c[0]["lower"].as_f64(), c[0]["upper"].as_f64()), (Some(-UPPER), Some(UPPER)));

    // ignore: silent, the same trace byte for byte.
    let (ignore_dir, o) = run("ignore", &["limits.joints=\"ignore\""]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("position limits"), "{}", stderr(&o));
    assert!(metrics(&ignore_dir).get("joint_limits").is_none());
    assert_eq!(
        std::fs::read(warn_dir.join("trace.csv")).unwrap(),
        std::fs::read(ignore_dir.join("trace.csv")).unwrap(),
        "warn does not change the run"
    );

    // stop: the run ends at the crossing sample, with the message.
    let (stop_dir, o) = run("stop", &["limits.joints=\"stop\""]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    let line = e.lines().find(|l| l.contains("stopped at")).unwrap_or_else(|| panic!("{e}"));
    assert!(
        line.contains(&format!("stopped at t = {t_cross:.6} s: joint `servo` at {q_cross} is outside its position limits [-3.14159, 3.14159]")),
        "{line}"
    );
    assert!(line.contains("trace kept in"), "{line}");
    let stopped = trace(&stop_dir);
    assert_eq!(stopped.len(), first + 1, "the trace ends with the crossing sample");
    assert_eq!(stopped[..], rows[..=first], "the same run up to there");
    let m = metrics(&stop_dir);
    assert_eq!(m["termination"], "joint_limit");
    assert_eq!(m["duration_s"].as_f64(), Some(t_cross));
    assert_eq!(m["joint_limits"][0]["t"].as_f64(), Some(t_cross));
    for d in [warn_dir, ignore_dir, stop_dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn stop_on_the_two_link_arm_is_refused_naming_the_field() {
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/ffsgr_pd.toml");
    let out = std::env::temp_dir().join(format!("dzlab_joint_limits_2link_{}", std::process::id()));
    let o = Command::new(BIN)
        .args(["run", file, "--out"])
        .arg(&out)
        .args(["--no-plots", "--set", "limits.joints=\"stop\""])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(e.contains("ffsgr_pd.toml") && e.contains("`limits.joints` = \"stop\""), "{e}");
    assert!(e.contains("\"warn\" or \"ignore\" for plant kind = \"two_link\""), "{e}");
    let o = Command::new(BIN)
        .args(["run", file, "--out"])
        .arg(&out)
        .args(["--no-plots", "--set", "limits.joints=\"sometimes\""])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("ffsgr_pd.toml") && e.contains("sometimes"), "{e}");
    assert!(e.contains("ignore") && e.contains("warn") && e.contains("stop"), "names the allowed values: {e}");
    let _ = std::fs::remove_dir_all(&out);
}

/// A coupled mimic joint is checked against its own `<limit>` at its position `m · q + o`
/// (`tests/fixtures/mimic_past_limit.toml`, 1.5 s): `follower` = 2 `drive` + 0.1 leaves [-1, 1]
/// while `drive` stays within [-3, 3]. Under "warn" one warning names the mimic joint, its
/// formula and the joint it follows, and `metrics.json` lists it (with a `mimic` object); under
/// "stop" the run ends at that sample naming the mimic joint.
#[test]
fn a_mimic_joint_is_checked_against_its_own_limits() {
    const MIMIC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/mimic_past_limit.toml");
    let go = |tag: &str, set: &[&str]| -> (PathBuf, Output) {
        let out = std::env::temp_dir().join(format!("dzlab_joint_limits_mimic_{tag}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let mut cmd = Command::new(BIN);
        cmd.args(["run", MIMIC, "--out"]).arg(&out).arg("--no-plots");
        for s in set {
            cmd.args(["--set", s]);
        }
        (out.clone(), cmd.output().expect("run dzlab"))
    };
    let (warn_dir, o) = go("warn", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = trace(&warn_dir);
    assert_eq!(rows.len(), 1501, "a completed 1.5 s run at 1 kHz");
    assert!(rows.iter().all(|&(_, q)| (-3.0..=3.0).contains(&q)), "the primary `drive` stays within its limits");
    let follower = |q: f64| 2.0 * q + 0.1;
    let first = rows.iter().position(|&(_, q)| follower(q) > 1.0).expect("the mimic joint passes its upper limit");
    let (t_cross, q_cross) = rows[first];
    assert!((0.7..1.0).contains(&t_cross), "crossing at {t_cross}");
    let value = follower(q_cross);
    let e = stderr(&o);
    let warnings: Vec<&str> = e.lines().filter(|l| l.contains("outside its position limits")).collect();
    assert_eq!(warnings.len(), 1, "one warning, for the mimic joint only: {e}");
    assert!(
        warnings[0].contains(&format!(
            "at t = {t_cross:.6} s mimic joint `follower` (2 · q_1 + 0.1, q_1 = `drive`) = {value} is outside its position limits [-1, 1]"
        )),
        "{}",
        warnings[0]
    );
    let m = metrics(&warn_dir);
    let c = m["joint_limits"].as_array().expect("joint_limits listed");
    assert_eq!(c.len(), 1);
    assert_eq!(c[0]["joint"], "follower");
    assert_eq!(c[0]["coordinate"], 1);
    assert_eq!((c[0]["t"].as_f64(), c[0]["value"].as_f64()), (Some(t_cross), Some(value)));
    assert_eq!((c[0]["lower"].as_f64(), c[0]["upper"].as_f64()), (Some(-1.0), Some(1.0)));
    assert_eq!(c[0]["mimic"], serde_json::json!({"joint": "drive", "multiplier": 2.0, "offset": 0.1}));

    let (stop_dir, o) = go("stop", &["limits.joints=\"stop\""]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    let line = e.lines().find(|l| l.contains("stopped at")).unwrap_or_else(|| panic!("{e}"));
    assert!(
        line.contains(&format!(
            "stopped at t = {t_cross:.6} s: joint `follower` at {value} is outside its position limits [-1, 1]"
        )),
        "{line}"
    );
    let stopped = trace(&stop_dir);
    assert_eq!(stopped[..], rows[..=first], "the same run up to the crossing sample");
    for d in [warn_dir, stop_dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}
