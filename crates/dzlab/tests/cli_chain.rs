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
