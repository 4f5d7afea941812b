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
    // report.html inlines the three plots, each drawn from the log (a polyline of many points),
    // and shows replay.json's MAE.
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    for f in ["angle.svg", "error.svg", "duty.svg"] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        // The longest polyline (the axes and ticks are polylines of two points).
        let longest = svg
            .split("<polyline")
            .skip(1)
            .filter_map(|p| p.split("points=\"").nth(1)?.split('"').next())
            .map(|p| p.split_whitespace().count())
            .max();
        assert!(longest > Some(100), "{f}: longest polyline {longest:?}");
        assert!(page.contains(&format!("data-src=\"{f}\"")), "{f} not in report.html");
    }
    assert!(page.contains(&format!("{}", j["mae_rad"].as_f64().unwrap()).as_str()[..6]), "MAE not on the page");
    let _ = std::fs::remove_dir_all(&out);
}
