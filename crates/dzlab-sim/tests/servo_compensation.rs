//! Issue 24's compensation study (`dzlab reproduce servo`): its plant is the replay's servo, and
//! the study runs end to end from the built-in files (short duration here; the full study's
//! results are frozen by `crates/dzlab/tests/frozen.rs`).
use dzlab_core::actuator::{Actuator, Saturation, ServoFirmware};
use dzlab_core::control::FirmwareLoop;
use dzlab_sim::servo_log::{ServoSample, UniformServoLog};
use dzlab_sim::servo_plant::ServoPlant;
use dzlab_sim::servo_replay::{Pendulum, replay};
use dzlab_sim::servo_scenario::ServoScenario;
use dzlab_sim::studies::StudyInputs;
use dzlab_sim::studies::servo_compensation::{self, CaseSpec, build_case, simulate};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn read(rel: &str) -> String {
    std::fs::read_to_string(format!("{ROOT}/{rel}")).unwrap()
}

/// The firmware baseline on the engine (ServoPlant + FirmwareLoop, exact sensor) gives the angles
/// of `dzlab replay`'s loop on a log with the same goals, bit for bit: the study's plant is the
/// identified servo of the replay, not a second copy of it.
#[test]
fn the_engine_firmware_baseline_is_the_replay_loop() {
    let (model, dt) = ServoScenario::parse(&read("scenarios/servo/fitted/xl330_m6.toml")).unwrap().build().unwrap();
    let bench = Pendulum { mass: 0.49, length: 0.10 };
    let case = CaseSpec {
        name: "step".into(),
        description: String::new(),
        reference: toml::from_str::<toml::Table>("r = [{ offset = 0.8, sines = [] }]").unwrap()["r"].clone(),
    };
    let file = format!("{ROOT}/scenarios/servo/compensation/pd.toml");
    let set = ["duration=2.0".to_string(), "sensor.ppr=0".into(), "sensor.velocity=\"exact\"".into()];
    let b = build_case(&read("scenarios/servo/compensation/pd.toml"), &file, &case, &set).unwrap();
    let plant = ServoPlant { model, bench };
    let act = [Actuator { dead_zone: None, saturation: Saturation { limit: 7.4 } }];
    for kp in [400.0, 800.0] {
        let fw = FirmwareLoop::new(ServoFirmware { kp, error_gain: model.error_gain, max_duty: model.max_duty }, 7.4)
            .unwrap();
        let out = simulate(&b, &plant, &act, &fw);
        assert_eq!(out.termination.kind(), "completed");
        let q = out.trace.column("q_1");
        let n = q.len();
        assert_eq!(n, 401); // t = 0, 5 ms, …, 2 s
        let samples = (0..n)
            .map(|k| ServoSample {
                t: k as f64 * dt,
                position: 0.0,
                speed: 0.0,
                goal: 0.8,
                duty: 0.0,
                input_volts: 7.4,
                temp: 30.0,
                torque_enable: true,
            })
            .collect();
        let tr = replay(&model, &bench, kp, 7.4, &UniformServoLog { dt, samples });
        assert_eq!(q, tr.q_sim, "kp {kp}");
        // It moved and stuck short of the goal (stiction against gravity): not a trivial trace.
        assert!(q[n - 1] > 0.5 && q[n - 1] < 0.8, "kp {kp}: {}", q[n - 1]);
    }
}

/// The study from the built-in files, 2 s instead of 8: every run completes, the report holds
/// every case x controller, the Monte Carlo rows and four claims, and a rerun gives the same report.
#[test]
fn the_study_runs_from_the_builtin_files_and_is_deterministic() {
    let inputs = StudyInputs { dir: None, set: vec!["duration=2.0".into()] };
    let s = servo_compensation::run(&inputs).unwrap();
    let (cases, ctls) = (s.spec.case.len(), s.controllers.len());
    assert_eq!(ctls, s.spec.firmware.kp.len() + 3 + 1, "{:?}", s.controllers);
    assert_eq!(s.runs.len(), cases * ctls);
    for r in &s.runs {
        assert_eq!(r.metrics.termination, "completed", "{}", r.name);
        assert!(r.mae_rad.is_finite() && r.mae_rad > 0.0, "{}", r.name);
        assert_eq!(r.output.trace.column("t").len(), 401, "{}", r.name);
    }
    assert_eq!(s.montecarlo.len(), cases * (ctls - 1));
    assert!(s.montecarlo.iter().all(|m| m.mae_rad.len() == s.spec.uncertainty.draws));
    assert_eq!(s.claims.len(), 4);
    let again = servo_compensation::run(&inputs).unwrap();
    assert_eq!(servo_compensation::report_json(&s), servo_compensation::report_json(&again));
    // The f32 twin runs the same law: its MAE is within the claim's tolerance of the f64 one.
    for c in &s.spec.case {
        let m = |k: &str| s.runs.iter().find(|r| r.case == c.name && r.controller == k).unwrap().mae_rad;
        assert!((m("rasmc") - m("rasmc_f32")).abs() < 1e-3, "{}", c.name);
    }
}

/// Bad input: one line naming the file and the field.
#[test]
fn a_bad_study_file_names_file_and_field() {
    let dir = std::env::temp_dir().join(format!("dzlab-servo-study-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("servo/compensation")).unwrap();
    let text = read("scenarios/servo/compensation/study.toml")
        .replace("\"../fitted/", &format!("\"{ROOT}/scenarios/servo/fitted/"))
        .replace("[\"pd.toml\", \"smc.toml\", \"rasmc.toml\"]", &{
            let p = |f: &str| format!("\"{ROOT}/scenarios/servo/compensation/{f}\"");
            format!("[{}, {}, {}]", p("pd.toml"), p("smc.toml"), p("rasmc.toml"))
        });
    for (from, to, field) in [
        ("supply = 7.4 ", "supply = -1.0 ", "supply"),
        ("kp = [400.0, 800.0]", "kp = []", "firmware.kp"),
        ("resistance = 2.8699117724891208", "resistance = 0.0", "drive.R"),
        ("draws = 32", "draws = 100000", "uncertainty.draws"),
    ] {
        assert!(text.contains(from), "{from}");
        std::fs::write(dir.join("servo/compensation/study.toml"), text.replace(from, to)).unwrap();
        let e = servo_compensation::run(&StudyInputs::from_dir(&dir)).unwrap_err().to_string();
        assert!(e.contains("study.toml") && e.contains(field) && !e.contains('\n'), "{field}: {e}");
    }
    // A servo file with a replay-only option this plant does not model (the fitted goal-delay kind).
    let gd = text.replace("/scenarios/servo/fitted/xl330_m6.toml", "/scenarios/servo/fitted/xl330_m6_vi_gd.toml");
    assert_ne!(gd, text);
    std::fs::write(dir.join("servo/compensation/study.toml"), gd).unwrap();
    let e = servo_compensation::run(&StudyInputs::from_dir(&dir)).unwrap_err().to_string();
    assert!(e.contains("xl330_m6_vi_gd.toml") && e.contains("firmware.goal_delay") && !e.contains('\n'), "{e}");
    let e = servo_compensation::run(&StudyInputs { dir: None, set: vec!["controller.nope=1".into()] })
        .unwrap_err()
        .to_string();
    assert!(e.contains("controller.nope") && !e.contains('\n'), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
