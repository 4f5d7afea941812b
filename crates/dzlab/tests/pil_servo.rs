//! PIL of a 1-joint arm (issue 24: "the compensator runs in PIL (f32) like the others"): the
//! f32 RASMC of the servo compensation study (`scenarios/servo/compensation/rasmc.toml`, the
//! XL-330 pendulum, one joint) built into the firmware (`build.rs` writes `N = 1` and the
//! pendulum's chain model from the scenario), run under QEMU by `dzlab pil`, gives `dzlab run`'s
//! `trace.csv` and `metrics.json` byte for byte, with no safe command applied and no command
//! dropped. 1 s simulated (201 samples, t = 0 … 1 s at the servo's 5-ms period), one firmware build.
//!
//! Then the same board on the study's plant (`dzlab reproduce servo`): the identified XL-330
//! servo (`ServoPlant` of the study's fitted model) behind the study's nominal motor inverse
//! (`VoltageDrive`, on the host, f64 as in the study) with the board's torque law inside it, on
//! the study's sine case: the trace is the study's own run of the f32 RASMC (its
//! `servo_compensation::simulate`), bit for bit.
//!
//! Needs `qemu-system-arm` and the `thumbv7em-none-eabihf` target (CI's PIL section has both and
//! sets `DZLAB_PIL_REQUIRED=1`); without either the test prints why and passes.

use dzlab::pil::{Faults, Qemu, SafePolicy, WireController, WireFormat, expected_identity};
use dzlab_core::actuator::{Actuator, DcMotor, Saturation};
use dzlab_core::control::{Controller, VoltageDrive};
use dzlab_sim::servo_plant::ServoPlant;
use dzlab_sim::servo_replay::Pendulum;
use dzlab_sim::servo_scenario::ServoScenario;
use dzlab_sim::studies::servo_compensation::{CompensationSpec, build_case, simulate};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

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

    // The same firmware (the ELF `dzlab pil` just built; the handshake checks it runs this
    // controller) on the study's servo plant.
    let t = std::time::Instant::now();
    let folder = Path::new(ROOT).join("scenarios/servo/compensation");
    let text = |p: &Path| std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let spec: CompensationSpec = toml::from_str(&text(&folder.join("study.toml"))).expect("study.toml");
    let (model, _) = ServoScenario::parse(&text(&folder.join(&spec.servo))).expect("servo file").build().unwrap();
    let plant = ServoPlant { model, bench: Pendulum { mass: spec.bench.mass, length: spec.bench.length } };
    let act = [Actuator { dead_zone: None, saturation: Saturation { limit: spec.supply } }];
    let drive = DcMotor::new(spec.drive.k_t, spec.drive.resistance, 0.0, spec.drive.gear_ratio).unwrap();
    let case = spec.case.iter().find(|c| c.name == "sine").expect("the study's sine case");
    let file = folder.join("rasmc.toml");
    let set = ["duration=1.0".to_string(), r#"controller.precision="f32""#.to_string()];
    let b = build_case(&text(&file), &file.display().to_string(), case, &set).expect("the case");
    let study = simulate(&b, &plant, &act, &VoltageDrive::new(b.controller.clone(), drive));
    let elf = Path::new(ROOT).join("firmware/target/thumbv7em-none-eabihf/release/dzlab-firmware");
    let (_qemu, sock) = Qemu::start("qemu-system-arm", &elf).expect("start QEMU");
    let (names, preview) = (b.controller.diagnostic_names(), b.controller.preview_samples());
    let wire = WireController::<_, 1>::new(
        sock,
        names,
        preview,
        Duration::from_secs(30),
        SafePolicy::Virtual,
        Faults::default(),
        b.sim.periods,
        WireFormat::default(),
    );
    wire.connect(&expected_identity(&*b)).expect("the board runs the case's controller");
    let on_board = VoltageDrive::new(wire, drive);
    let board = simulate(&b, &plant, &act, &on_board);
    let wire = on_board.torque;
    assert_eq!(wire.error(), None);
    assert_eq!(board.termination.kind(), "completed");
    assert_eq!(study.termination.kind(), "completed");
    let (study_names, study_data) = study.trace.into_parts();
    let (board_names, board_data) = board.trace.into_parts();
    assert_eq!(board_names, study_names);
    assert_eq!(board_data.len(), study_data.len());
    let differ = board_data.iter().zip(&study_data).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
    assert_eq!(differ, 0, "{differ} trace values differ from the study's run");
    let s = wire.summary();
    assert_eq!(s.samples, board_data.len() / board_names.len(), "a sample per row");
    assert_eq!((s.safe_applied, s.dropped_commands(), s.board_bad_frames), (0, 0, 0), "{s:?}");
    println!(
        "the same board on the study's identified servo (sine case, 1 s, {} samples): the study's trace bit for bit, {:.1} s",
        s.samples,
        t.elapsed().as_secs_f64()
    );
}
