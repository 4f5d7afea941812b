//! PIL of a 1-joint arm (issue 24: "the compensator runs in PIL (f32) like the others"): the
//! f32 RASMC of the servo compensation study (`scenarios/servo/compensation/rasmc.toml`, the
//! XL-330 pendulum, one joint) built into the firmware (`build.rs` writes `N = 1` and the
//! pendulum's chain model from the scenario), run under QEMU by `dzlab pil`, gives `dzlab run`'s
//! `trace.csv` and `metrics.json` byte for byte, with no safe command applied and no command
//! dropped. 1 s simulated (201 samples, t = 0 … 1 s at the servo's 5-ms period), one firmware build.
//!
//! Then the same board on the identified servo, through the CLI: `scenarios/xl330_pendulum.toml`
//! (`[[actuator]] kind = "servo"`: the study's fitted servo behind the nominal motor inverse, the
//! study's sine case of RASMC; the same torque law, so the ELF just built serves, `--firmware`):
//! `dzlab pil` runs the motor inverse and the servo plant on the host and gives `dzlab run`'s
//! `trace.csv` and `metrics.json` byte for byte. (`dzlab run` of that file is the study's own run
//! bit for bit: `crates/dzlab-sim/tests/servo_actuator.rs`.)
//!
//! Needs `qemu-system-arm` and the `thumbv7em-none-eabihf` target (CI's PIL section has both and
//! sets `DZLAB_PIL_REQUIRED=1`); without either the test prints why and passes.

use std::path::Path;

mod common;
use common::ROOT;

const SCENARIO: &str = "scenarios/servo/compensation/rasmc.toml";

fn dzlab(cmd: &str, out: &Path) {
    dzlab_on(cmd, SCENARIO, &[], out);
}

/// `dzlab CMD SCENARIO` for 1 s of the f32 controller, with `extra` arguments.
fn dzlab_on(cmd: &str, scenario: &str, extra: &[&str], out: &Path) {
    let mut args = vec![cmd, scenario, "--no-plots", "--set", "duration=1.0", "--set", r#"controller.precision="f32""#];
    args.extend_from_slice(extra);
    let out = out.display().to_string();
    args.extend_from_slice(&["--out", &out]);
    common::dzlab_ok(&args);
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

    // The same firmware (the ELF `dzlab pil` just built; the handshake checks it runs this
    // controller) on the identified servo: scenarios/xl330_pendulum.toml through the CLI.
    let t = std::time::Instant::now();
    let elf = Path::new(ROOT).join("firmware/target/thumbv7em-none-eabihf/release/dzlab-firmware");
    let elf = elf.display().to_string();
    let (pil, sim) = (dir.join("servo_pil"), dir.join("servo_sim"));
    let servo = "scenarios/xl330_pendulum.toml";
    dzlab_on("pil", servo, &["--firmware", &elf], &pil);
    dzlab_on("run", servo, &[], &sim);
    let trace = read(&pil, "trace.csv");
    assert!(trace == read(&sim, "trace.csv"), "{servo}: trace.csv differs from dzlab run's");
    assert!(read(&pil, "metrics.json") == read(&sim, "metrics.json"), "{servo}: metrics.json differs from dzlab run's");
    let text = String::from_utf8(trace).unwrap();
    let json: serde_json::Value = serde_json::from_slice(&read(&pil, "pil.json")).unwrap();
    assert_eq!(json["board_identity"]["precision"], "f32", "{json}");
    assert_eq!(json["board_identity"]["kind"], "rasmc", "{json}");
    let samples = json["samples"].as_u64().unwrap_or_else(|| panic!("no samples: {json}"));
    assert_eq!(samples as usize, text.lines().count() - 1, "a sample per trace row");
    assert_eq!(samples, 201, "1 s at 5 ms");
    for key in ["safe_commands_applied", "dropped_commands", "controller_bad_frames", "nonfinite_commands_received"] {
        assert_eq!(json[key], 0, "{key}: {json}");
    }
    // The servo, not the rigid pendulum: the voltage command saturates at ±V_in = 7.4 V in the
    // first samples (the rigid run's torque saturation is 0.88 N m).
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let tau = header.iter().position(|h| *h == "tau_1").expect("tau_1");
    let first: Vec<f64> = text.lines().nth(1).unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    assert_eq!(first[tau], 7.4, "{header:?} {first:?}");
    println!(
        "the same board on the identified servo ({servo}, 1 s, {samples} samples): dzlab run's trace byte for byte, {:.1} s",
        t.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
