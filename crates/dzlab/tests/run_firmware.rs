//! `dzlab run` of a servo in position mode (`[actuator.firmware]`, `[controller] kind = "goal"`) on
//! `[reference] kind = "log"` gives `dzlab replay`'s angle trace of that log, bit for bit (the two
//! commands' CSV files, both in Rust's shortest round-trip form); a missing log is one line naming
//! the scenario and `reference.file`, and nothing is written.
use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
const LOG: &str = "2026-01-15_10h29m21";

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-run-firmware-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The firmware scenario on the log `file` (absolute), written into `dir`.
fn log_scenario(dir: &Path, file: &str) -> PathBuf {
    let text = std::fs::read_to_string(format!("{ROOT}/scenarios/xl330_pendulum_firmware.toml")).unwrap();
    let (a, b) = (text.find("[[reference]]").unwrap(), text.find("[initial]").unwrap());
    let text =
        format!("{}[reference]\nkind = \"log\"\nfile = \"{file}\"\ninitial = \"log\"\n\n{}", &text[..a], &text[b..])
            .replace("../models/", &format!("{ROOT}/models/"));
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("firmware_log.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn column(csv: &str, name: &str) -> Vec<u64> {
    let mut lines = csv.lines();
    let i = lines.next().unwrap().split(',').position(|h| h == name).unwrap();
    lines.map(|l| l.split(',').nth(i).unwrap().parse::<f64>().unwrap().to_bits()).collect()
}

#[test]
fn run_on_a_log_is_replay_of_the_log() {
    let tmp = temp("same");
    let log = format!("{ROOT}/data/xl330-pendulum/{LOG}.json");
    let sc = log_scenario(&tmp, &log);
    let replay_out = tmp.join("replay");
    let o = Command::new(BIN)
        .args(["replay", &log, "--scenario", "scenarios/servo/fitted/xl330_m6.toml", "--out"])
        .arg(&replay_out)
        .current_dir(ROOT)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let replay_csv = std::fs::read_to_string(replay_out.join("replay.csv")).unwrap();
    let q_replay = column(&replay_csv, "q_sim_rad");
    let run_out = tmp.join("run");
    let duration = format!("duration={}", (q_replay.len() - 1) as f64 * 0.005);
    let o = Command::new(BIN)
        .arg("run")
        .arg(&sc)
        .args(["--set", "actuator[0].firmware.kp=400.0", "--set", &duration, "--no-plots", "--out"])
        .arg(&run_out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let q_run = column(&std::fs::read_to_string(run_out.join("trace.csv")).unwrap(), "q_1");
    assert_eq!(q_run.len(), q_replay.len());
    let differ = q_run.iter().zip(&q_replay).filter(|(a, b)| a != b).count();
    assert_eq!(differ, 0, "{differ} of {} angles differ", q_run.len());
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn a_missing_log_is_one_line_and_nothing_is_written() {
    let tmp = temp("missing");
    let sc = log_scenario(&tmp, &format!("{ROOT}/data/no_such_log.json"));
    let out = tmp.join("out");
    let o = Command::new(BIN).arg("run").arg(&sc).arg("--out").arg(&out).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    let line = err.trim_end();
    assert_eq!(line.lines().count(), 1, "{err}");
    assert!(
        line.contains(sc.to_str().unwrap()) && line.contains("`reference.file`") && line.contains("no_such_log.json"),
        "{line}"
    );
    assert!(!out.exists(), "an output folder was written");
    let _ = std::fs::remove_dir_all(&tmp);
}
