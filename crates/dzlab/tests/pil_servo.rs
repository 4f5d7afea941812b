//! PIL of a 1-joint arm (issue 24: "the compensator runs in PIL (f32) like the others"): the
//! f32 RASMC of the servo compensation study (`scenarios/servo/compensation/rasmc.toml`, the
//! XL-330 pendulum, one joint) built into the firmware (`build.rs` writes `N = 1` and the
//! pendulum's chain model from the scenario), run under QEMU by `dzlab pil`, gives `dzlab run`'s
//! `trace.csv` and `metrics.json` byte for byte, with no safe command applied and no command
//! dropped. 1 s simulated (200 samples at the servo's 5-ms period), one firmware build.
//!
//! Needs `qemu-system-arm` and the `thumbv7em-none-eabihf` target (CI's PIL section has both and
//! sets `DZLAB_PIL_REQUIRED=1`); without either the test prints why and passes.

use std::path::Path;
use std::process::{Command, Stdio};

mod common;

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
const SCENARIO: &str = "scenarios/servo/compensation/rasmc.toml";

fn dzlab(cmd: &str, out: &Path) {
    let args = [
        cmd,
        SCENARIO,
        "--no-plots",
        "--set",
        "duration=1.0",
        "--set",
        r#"controller.precision="f32""#,
        "--out",
        &out.display().to_string(),
    ];
    let run = Command::new(BIN)
        .args(args)
        .current_dir(ROOT)
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .expect("run dzlab");
    assert!(run.status.success(), "dzlab {}: {}\n{}", args.join(" "), run.status, String::from_utf8_lossy(&run.stderr));
}

#[test]
fn the_f32_rasmc_of_the_servo_study_on_the_board_gives_dzlab_runs_trace() {
    if !common::pil_tools_present() {
        return;
    }
    let t = std::time::Instant::now();
    let dir = std::env::temp_dir().join(format!("dzlab-pil-servo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (pil, sim) = (dir.join("pil"), dir.join("sim"));
    dzlab("pil", &pil); // builds the 1-joint f32 firmware from the resolved scenario, runs it under QEMU
    dzlab("run", &sim);
    let read = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap_or_else(|e| panic!("{}: {e}", d.join(f).display()));
    let trace = read(&pil, "trace.csv");
    assert!(trace == read(&sim, "trace.csv"), "trace.csv differs from dzlab run's");
    assert!(read(&pil, "metrics.json") == read(&sim, "metrics.json"), "metrics.json differs from dzlab run's");
    // One joint: the trace has u_1 and no u_2; one row per sample exchanged over the wire, the
    // samples at the servo's 5-ms period over 1 s.
    let text = String::from_utf8(trace).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert!(header.contains(&"u_1") && !header.contains(&"u_2"), "{header:?}");
    let json: serde_json::Value = serde_json::from_slice(&read(&pil, "pil.json")).unwrap();
    assert_eq!(json["board_identity"]["precision"], "f32", "{json}");
    assert_eq!(json["board_identity"]["kind"], "rasmc", "{json}");
    assert_eq!(json["board_identity"]["period_s"], 0.005, "{json}");
    let samples = json["samples"].as_u64().unwrap_or_else(|| panic!("no samples: {json}"));
    assert_eq!(samples as usize, text.lines().count() - 1, "a sample per trace row");
    assert!(samples >= 200, "1 s at 5 ms: {samples} samples");
    for key in ["safe_commands_applied", "dropped_commands", "controller_bad_frames", "nonfinite_commands_received"] {
        assert_eq!(json[key], 0, "{key}: {json}");
    }
    // The round trip of one joint: a 1-joint sample and command on the wire.
    assert_eq!(json["wire"]["bytes"]["sample"], dzlab_wire::round_trip_bytes(dzlab_wire::Format::Full, 1, 0).0);
    println!(
        "f32 RASMC of the 1-joint XL-330 pendulum, 1 s: identical to dzlab run, {:.1} s",
        t.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
