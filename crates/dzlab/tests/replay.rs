//! `dzlab replay`: one real XL-330 log with BAM's M6, through the output-folder contract.
use std::path::PathBuf;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

#[test]
fn replay_writes_the_mae_and_both_traces() {
    let out: PathBuf = std::env::temp_dir().join(format!("dzlab-replay-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(BIN)
        .args(["replay", "data/xl330-pendulum/2026-01-15_10h28m10.json", "--scenario", "scenarios/servo/xl330_m6.toml"])
        .arg("--out")
        .arg(&out)
        .current_dir(ROOT)
        .output()
        .expect("run dzlab");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("replay.json")).unwrap()).unwrap();
    // BAM: 30.4 mrad (see dzlab-sim's tests/servo_replay.rs).
    let mae = j["mae_rad"].as_f64().unwrap() * 1e3;
    assert!((mae - 30.4).abs() <= 0.05, "{mae}");
    assert!(j["max_abs_error_rad"].as_f64().unwrap() >= j["mae_rad"].as_f64().unwrap());
    let n = j["samples"].as_u64().unwrap() as usize;
    let csv = std::fs::read_to_string(out.join("replay.csv")).unwrap();
    assert_eq!(csv.lines().count(), n + 1);
    assert!(csv.starts_with("t_s,q_sim_rad,q_log_rad,goal_rad,duty_sim,duty_log\n"));
    assert!(out.join("manifest.json").is_file());
    let _ = std::fs::remove_dir_all(&out);
}
