//! `dzlab reproduce ffsgr-6dof`: runs, writes the report with the per-joint table and the claims,
//! and leaves study A's contract alone.

use std::path::PathBuf;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const SCENARIOS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");

#[test]
fn reproduce_ffsgr_6dof_writes_report_with_claims() {
    let out = std::env::temp_dir().join(format!("dzlab_cli_chain_{}", std::process::id()));
    let o = Command::new(BIN)
        .args(["reproduce", "ffsgr-6dof", "--out"])
        .arg(&out)
        .args(["--scenarios", SCENARIOS])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("Steady-state max |e| per joint"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["study"], "ffsgr-6dof");
    let claims = report["claims"].as_array().unwrap();
    assert!(claims.iter().any(|c| c["id"] == "joint4_steady_state_error_reduction"));
    for c in claims {
        assert!(c["holds"].is_boolean() && c["paper"] != serde_json::Value::Null);
    }
    let table = report["steady_state_error_table"].as_array().unwrap();
    assert_eq!(table.len(), 3);
    assert_eq!(table[0]["steady_state_max_abs_error"].as_array().unwrap().len(), 6);
    for run in ["ffsgr6_pd", "ffsgr6_smc", "ffsgr6_rasmc"] {
        let p: PathBuf = out.join(run).join("trace.csv");
        let header = std::fs::read_to_string(&p).unwrap().lines().next().unwrap().to_string();
        assert!(header.starts_with("t,q_1,dq_1,qref_1,u_1,tau_1,q_2"), "{header}");
        assert!(header.contains("tau_6"));
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn unknown_study_is_still_an_error() {
    let o = Command::new(BIN).args(["reproduce", "nope", "--out", "/tmp/dzlab_nope"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown study"));
}

fn run_scenario(name: &str, tag: &str, set: &[String]) -> (PathBuf, std::process::Output) {
    let out = std::env::temp_dir().join(format!("dzlab_cli_chain_{tag}_{}", std::process::id()));
    let mut cmd = Command::new(BIN);
    cmd.arg("run").arg(PathBuf::from(SCENARIOS).join(name)).arg("--out").arg(&out);
    for s in set {
        cmd.args(["--set", s]);
    }
    (out.clone(), cmd.output().unwrap())
}

fn header(out: &std::path::Path) -> String {
    std::fs::read_to_string(out.join("trace.csv")).unwrap().lines().next().unwrap().to_string()
}

/// `dzlab run` on a URDF arm writes the usual trace, metrics and plots for its joint count.
#[test]
fn run_mh24_rasmc_writes_six_joint_outputs() {
    let (out, o) = run_scenario("mh24_rasmc.toml", "mh24", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let h = header(&out);
    assert!(h.starts_with("t,q_1,dq_1,qref_1,u_1,tau_1,q_2") && h.contains("tau_6") && !h.contains("q_7"), "{h}");
    assert!(h.contains("dz_hat_1"), "{h}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["joints"].as_array().unwrap().len(), 6);
    assert_eq!(m["termination"], "completed");
    for j in 1..=6 {
        assert!(out.join(format!("tracking_{j}.svg")).exists(), "tracking_{j}.svg");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// The same file on the 7-joint arm: the plant file and every per-joint vector set to 7 entries.
#[test]
fn run_mh24_file_on_the_seven_joint_arm() {
    let v = |x: f64| format!("[{x:?}, {x:?}, {x:?}, {x:?}, {x:?}, {x:?}, {x:?}]");
    let many = |item: &str| format!("[{}]", [item; 7].join(", "));
    let set = vec![
        "plant.file=\"../models/iiwa14_class.urdf\"".to_string(),
        "plant.armature=[0.1, 0.1, 0.05, 0.05, 0.02, 0.02, 0.01]".into(),
        format!("friction.coulomb={}", v(0.5)),
        format!("friction.viscous={}", v(0.5)),
        format!("disturbance={}", many("{ offset = 0.0, sines = [] }")),
        format!("reference={}", many("{ offset = 0.2, sines = [{ amplitude = 0.1, omega = 1.0, phase = 0.0 }] }")),
        format!("initial.q={}", v(0.2)),
        format!("initial.dq={}", v(0.0)),
        format!(
            "actuator=[{{ saturation = 320.0, dead_zone = {{ kind = \"asymmetric\", d_plus = 2.0, d_minus = -5.0, \
             slope_plus = 1.0, slope_minus = 1.0, curvature_plus = 0.0, curvature_minus = 0.0, \
             negative_branch = \"continuous\" }} }}, {}]",
            ["{ saturation = 320.0, dead_zone = { kind = \"none\" } }"; 6].join(", ")
        ),
        format!("controller.nominal.friction={{ coulomb = {}, viscous = {} }}", v(0.0), v(0.0)),
        format!("controller.sliding.c={}", v(6.0)),
        "controller.sliding.kg=[60.0, 60.0, 30.0, 30.0, 10.0, 5.0, 2.0]".into(),
        format!("controller.sliding.ks={}", v(0.1)),
        format!("controller.estimator.s_gain={}", v(400.0)),
        format!("controller.estimator.t_gain={}", v(500.0)),
        "controller.estimator.w_d0=[0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]".into(),
        "controller.estimator.w_c0=[0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]".into(),
        "duration=2.0".into(),
    ];
    let (out, o) = run_scenario("mh24_rasmc.toml", "iiwa", &set);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let h = header(&out);
    assert!(h.contains("tau_7") && h.contains("dz_hat_7") && !h.contains("q_8"), "{h}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["joints"].as_array().unwrap().len(), 7);
    assert!(out.join("tracking_7.svg").exists());
    // A vector left at 6 entries names its field.
    let (_, o) = run_scenario("mh24_rasmc.toml", "iiwa_bad", &set[..3]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("`friction.viscous`") && e.contains("exactly 7"), "{e}");
    let _ = std::fs::remove_dir_all(&out);
}
