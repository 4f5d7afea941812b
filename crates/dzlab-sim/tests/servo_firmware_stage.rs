//! `[actuator.firmware]` (issue 24): a servo stage in position mode, the servo's own firmware loop
//! inside the stage and `[controller] kind = "goal"` passing the reference through. With
//! `[reference] kind = "log"` a run of `scenarios/xl330_pendulum_firmware.toml`'s servo (the fitted
//! M6 of `scenarios/servo/fitted/xl330_m6.toml`) is `dzlab replay`'s computation of that log
//! ([`dzlab_sim::servo_replay::replay`]), the same angle trace bit for bit; bad input is one line
//! naming the file and the field.
use dzlab_sim::scenario::{AnyBuilt, Scenario, ScenarioError, ServoMode};
use dzlab_sim::servo_log::ServoLog;
use dzlab_sim::servo_replay::{Pendulum, replay};
use dzlab_sim::servo_scenario::{ServoScenario, SupplySpec};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
const SCENARIO: &str = "scenarios/xl330_pendulum_firmware.toml";

fn read(rel: &str) -> String {
    std::fs::read_to_string(format!("{ROOT}/{rel}")).unwrap()
}

/// The scenario's text with its sine reference replaced by `reference` (a `[reference]` table).
fn with_reference(reference: &str) -> String {
    let text = read(SCENARIO);
    let (a, b) = (text.find("[[reference]]").unwrap(), text.find("[initial]").unwrap());
    format!("{}{reference}\n{}", &text[..a], &text[b..])
}

fn log_path(name: &str) -> String {
    format!("{ROOT}/data/xl330-pendulum/{name}.json")
}

/// A run of the firmware scenario on the log `name` (its gain, the run as long as its grid).
fn scenario_run(name: &str, supply: &str) -> (Vec<f64>, Vec<f64>) {
    let log = ServoLog::read(log_path(name)).unwrap();
    let n = log.resample(0.005).samples.len();
    let text = with_reference(&format!(
        "[reference]\nkind = \"log\"\nfile = \"../data/xl330-pendulum/{name}.json\"\ninitial = \"log\"\n"
    ));
    let path = format!("{ROOT}/scenarios/firmware_log.toml");
    let set = vec![
        format!("actuator[0].firmware.kp={}", log.kp),
        format!("actuator[0].firmware.supply=\"{supply}\""),
        format!("duration={}", (n - 1) as f64 * 0.005),
    ];
    let sc = Scenario::from_toml_str(&text, &path, &set).unwrap();
    let built = sc.build_arm(&path).unwrap();
    let AnyBuilt::Servo(b) = &built else { panic!("a servo arm") };
    assert!(matches!(b.mode, ServoMode::Position(_)), "position mode");
    let out = built.run();
    assert_eq!(out.termination.kind(), "completed");
    (out.trace.column("q_1"), out.trace.column("qref_1"))
}

/// `dzlab replay`'s computation of the log `name` with the fitted M6 (its supply set to `supply`).
fn replay_run(name: &str, supply: SupplySpec) -> (Vec<f64>, Vec<f64>) {
    let mut sc = ServoScenario::parse(&read("scenarios/servo/fitted/xl330_m6.toml")).unwrap();
    sc.firmware.supply = supply;
    let (model, dt) = sc.build().unwrap();
    let log = ServoLog::read(log_path(name)).unwrap();
    let tr = replay(&model, &Pendulum { mass: log.mass, length: log.length }, log.kp, log.vin, &log.resample(dt));
    (tr.q_sim, tr.goal)
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn a_run_on_a_log_is_the_replay_of_that_log_bit_for_bit() {
    // kp 400 with the torque off for most of the log (lift and drop), both supplies; kp 100.
    for (name, supply, spec) in [
        ("2026-01-15_10h29m21", "nominal", SupplySpec::Nominal),
        ("2026-01-15_10h29m21", "input_volts", SupplySpec::InputVolts),
        ("2026-01-15_10h28m32", "nominal", SupplySpec::Nominal),
    ] {
        let (q, goal) = scenario_run(name, supply);
        let (q_replay, goal_replay) = replay_run(name, spec);
        assert_eq!(q.len(), q_replay.len(), "{name} {supply}: the run covers the log's grid");
        assert!(q.len() > 1000, "{name}: {} samples", q.len());
        assert_eq!(bits(&goal), bits(&goal_replay), "{name} {supply}: the goal");
        let differ = q.iter().zip(&q_replay).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
        assert_eq!(differ, 0, "{name} {supply}: {differ} angles differ from the replay's");
        // The servo moved (not a trivially equal trace at rest).
        let span = q.iter().fold(f64::NEG_INFINITY, |m, x| m.max(*x)) - q.iter().fold(f64::INFINITY, |m, x| m.min(*x));
        assert!(span > 0.5, "{name}: span {span} rad");
    }
}

#[test]
fn the_sine_scenario_tracks_its_goal_under_the_firmware_loop() {
    let path = format!("{ROOT}/{SCENARIO}");
    let sc = Scenario::from_toml_str(&read(SCENARIO), &path, &[]).unwrap();
    let built = sc.build_arm(&path).unwrap();
    let AnyBuilt::Servo(b) = &built else { panic!("a servo arm") };
    let ServoMode::Position(p) = &b.mode else { panic!("position mode") };
    assert_eq!((p.firmware.kp, p.v_in, p.log.is_none()), (400.0, 7.4, true));
    let out = built.run();
    assert_eq!(out.termination.kind(), "completed");
    let (q, qref, u) = (out.trace.column("q_1"), out.trace.column("qref_1"), out.trace.column("u_1"));
    // The command is the goal (kind = "goal"), and the loop follows it after the first second,
    // within half the goal's 1 rad: the P loop's stiffness kp g_e k_t V_in / R is about
    // 1.0 N m/rad against gravity up to m g l sin(1) = 0.40 N m (and the swing's inertia and
    // back-EMF damping), so errors of 0.4-0.5 rad at the peaks are the loop's, not a fault.
    assert_eq!(bits(&u), bits(&qref));
    let err: Vec<f64> = q.iter().zip(&qref).skip(200).map(|(a, b)| (a - b).abs()).collect();
    let worst = err.iter().fold(0.0, |m: f64, x| m.max(*x));
    let mean = err.iter().sum::<f64>() / err.len() as f64;
    assert!(worst < 0.5 && mean < 0.3 && mean > 0.0, "largest error {worst} rad, mean {mean} rad");
    // The written scenario reads back the same (the firmware table included).
    assert_eq!(Scenario::from_toml_str(&sc.to_toml(), &path, &[]).unwrap(), sc);
}

/// The refusal of `text` (at `path`) with `set`: one line, starting with the file.
fn error_of(text: &str, path: &str, set: &[&str]) -> String {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let r = Scenario::from_toml_str(text, path, &set).and_then(|sc| sc.build_arm(path).map(|_| ()));
    match r {
        Err(e @ (ScenarioError::Invalid { .. } | ScenarioError::File { .. })) => {
            let line = e.to_string();
            assert_eq!(line.lines().count(), 1, "{line}");
            assert!(line.starts_with(path), "{line}");
            line
        }
        other => panic!("{set:?}: expected a refusal, got {other:?}"),
    }
}

#[test]
fn bad_firmware_input_is_one_line_naming_the_file_and_the_field() {
    let path = format!("{ROOT}/scenarios/firmware_log.toml");
    let log =
        |file: &str| with_reference(&format!("[reference]\nkind = \"log\"\nfile = \"{file}\"\ninitial = \"log\"\n"));
    // A missing log.
    let e = error_of(&log("../data/no_such_log.json"), &path, &["duration=1.0"]);
    assert!(e.contains("`reference.file`") && e.contains("no_such_log.json"), "{e}");
    // A run longer than the log.
    let e = error_of(&log("../data/xl330-pendulum/2026-01-15_10h29m21.json"), &path, &["duration=9.0"]);
    assert!(e.contains("`duration` = 9") && e.contains("at most the log's grid"), "{e}");
    // A log reference without a servo in position mode: the voltage-mode servo, a torque arm.
    let volt = read("scenarios/xl330_pendulum.toml");
    let (a, b) = (volt.find("[[reference]]").unwrap(), volt.find("[initial]").unwrap());
    let text = format!(
        "{}[reference]\nkind = \"log\"\nfile = \"../data/xl330-pendulum/2026-01-15_10h29m21.json\"\ninitial = \"log\"\n\n{}",
        &volt[..a],
        &volt[b..]
    );
    let e = error_of(&text, &path, &[]);
    assert!(e.contains("`reference.kind` = \"log\"") && e.contains("position mode"), "{e}");
    let arm = read("scenarios/ffsgr_pd.toml");
    let (a, b) = (arm.find("[[reference]]").unwrap(), arm.find("[initial]").unwrap());
    let text =
        format!("{}[reference]\nkind = \"log\"\nfile = \"x.json\"\ninitial = \"log\"\n\n{}", &arm[..a], &arm[b..]);
    let e = error_of(&text, &path, &[]);
    assert!(e.contains("`reference.kind` = \"log\""), "{e}");
    // Firmware on a torque stage.
    let fw = read(SCENARIO);
    let e = error_of(&fw, &path, &["actuator[0].kind=\"torque\""]);
    assert!(e.contains("`actuator[0].firmware`") && e.contains("kind = \"servo\""), "{e}");
    // The firmware's own fields, named in their table.
    let e = error_of(&fw, &path, &["actuator[0].firmware.kp=0.0"]);
    assert!(e.contains("`actuator[0].firmware.kp` = 0") && e.contains("> 0"), "{e}");
    let e = error_of(&fw, &path, &["actuator[0].firmware.error_gain=-1.0"]);
    assert!(e.contains("`actuator[0].firmware.error_gain` = -1"), "{e}");
    let e = error_of(&fw, &path, &["actuator[0].firmware.goal_delay=0.01"]);
    assert!(e.contains("`actuator[0].firmware.goal_delay` = 0.01"), "{e}");
    // An unknown key in the firmware table.
    let e = error_of(&fw, &path, &["actuator[0].firmware.kd=1.0"]);
    assert!(e.contains("`actuator[0].firmware.kd`") && e.contains("one of kp"), "{e}");
    // The measured supply needs a log; position mode has no motor inverse and takes kind = "goal".
    let e = error_of(&fw, &path, &["actuator[0].firmware.supply=\"input_volts\""]);
    assert!(e.contains("`actuator[0].firmware.supply`") && e.contains("kind = \"log\""), "{e}");
    let e = error_of(&fw, &path, &["actuator[0].drive={ k_t = 0.34, resistance = 2.87, gear_ratio = 1.0 }"]);
    assert!(e.contains("`actuator[0].drive`") && e.contains("position mode"), "{e}");
    // kind = "goal" without a firmware stage.
    let e =
        error_of(&fw, &path, &["actuator[0]={ kind = \"torque\", saturation = 1.0, dead_zone = { kind = \"none\" } }"]);
    assert!(e.contains("`controller.kind` = \"goal\""), "{e}");
}
