//! `[[actuator]] kind = "servo"` (issue 24): the identified XL-330 servo as an actuator stage of the
//! one arm schema. `scenarios/xl330_pendulum.toml` (the URDF pendulum + the study's fitted servo +
//! the study's RASMC behind the nominal motor inverse) runs the compensation study's own
//! computation of its sine case (`dzlab reproduce servo`'s `sine/rasmc`, and its f32 twin), bit
//! for bit; bad servo input is one line naming the file, the field and the allowed range.
use dzlab_core::actuator::{Actuator, DcMotor, Saturation};
use dzlab_core::control::VoltageDrive;
use dzlab_sim::scenario::{AnyBuilt, Scenario, ScenarioError};
use dzlab_sim::servo_plant::ServoPlant;
use dzlab_sim::servo_replay::Pendulum;
use dzlab_sim::servo_scenario::ServoScenario;
use dzlab_sim::studies::servo_compensation::{CompensationSpec, build_case, simulate};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
const SCENARIO: &str = "scenarios/xl330_pendulum.toml";

fn read(rel: &str) -> String {
    std::fs::read_to_string(format!("{ROOT}/{rel}")).unwrap()
}

fn bits(t: dzlab_sim::trace::Trace) -> (Vec<String>, Vec<u64>) {
    let (names, data) = t.into_parts();
    (names, data.into_iter().map(f64::to_bits).collect())
}

/// The study's run of RASMC (or its f32 twin) on its sine case with `set`.
fn study_run(set: &[String]) -> dzlab_sim::RunOutput {
    let folder = "scenarios/servo/compensation";
    let spec: CompensationSpec = toml::from_str(&read(&format!("{folder}/study.toml"))).unwrap();
    let (model, _) = ServoScenario::parse(&read("scenarios/servo/fitted/xl330_m6.toml")).unwrap().build().unwrap();
    assert_eq!(spec.servo, "../fitted/xl330_m6.toml", "the study's plant is the file this test reads");
    let plant = ServoPlant { model, bench: Pendulum { mass: spec.bench.mass, length: spec.bench.length } };
    let act = [Actuator { dead_zone: None, saturation: Saturation { limit: spec.supply } }];
    let drive = DcMotor::new(spec.drive.k_t, spec.drive.resistance, 0.0, spec.drive.gear_ratio).unwrap();
    let case = spec.case.iter().find(|c| c.name == "sine").expect("the sine case");
    let file = format!("{ROOT}/{folder}/rasmc.toml");
    let b = build_case(&read(&format!("{folder}/rasmc.toml")), &file, case, set).unwrap();
    simulate(&b, &plant, &act, &VoltageDrive::new(b.controller.clone(), drive))
}

fn scenario_run(set: &[String]) -> dzlab_sim::RunOutput {
    let path = format!("{ROOT}/{SCENARIO}");
    let sc = Scenario::from_toml_str(&read(SCENARIO), &path, set).unwrap();
    let built = sc.build_arm(&path).unwrap();
    assert!(matches!(built, AnyBuilt::Servo(_)), "a servo-driven arm");
    assert_eq!(built.joints(), 1);
    built.run()
}

#[test]
fn the_scenario_is_the_studys_sine_case_bit_for_bit() {
    for set in [vec![], vec![r#"controller.precision="f32""#.to_string()]] {
        let (ours, study) = (scenario_run(&set), study_run(&set));
        assert_eq!(ours.termination.kind(), "completed", "{set:?}");
        assert_eq!(ours.termination, study.termination, "{set:?}");
        let (ours, study) = (bits(ours.trace), bits(study.trace));
        assert_eq!(ours.0, study.0, "{set:?}");
        assert_eq!(ours.1.len(), study.1.len(), "{set:?}");
        assert_eq!(ours.1.len(), 1601 * ours.0.len(), "8 s at 5 ms: {set:?}");
        let differ = ours.1.iter().zip(&study.1).filter(|(a, b)| a != b).count();
        assert_eq!(differ, 0, "{set:?}: {differ} trace values differ from the study's run");
    }
}

#[test]
fn the_pendulum_is_read_from_the_urdf() {
    let path = format!("{ROOT}/{SCENARIO}");
    let sc = Scenario::from_toml_str(&read(SCENARIO), &path, &[]).unwrap();
    let AnyBuilt::Servo(b) = sc.build_arm(&path).unwrap() else { panic!("a servo arm") };
    assert_eq!(b.plant.bench, Pendulum { mass: 0.49, length: 0.10 });
    assert_eq!(b.arm.actuators[0].saturation.limit, 7.4);
    // The written scenario reads back the same (the servo's tables included).
    let back = Scenario::from_toml_str(&sc.to_toml(), &path, &[]).unwrap();
    assert_eq!(back, sc);
}

fn error_of(set: &[&str]) -> String {
    let path = format!("{ROOT}/{SCENARIO}");
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    match Scenario::from_toml_str(&read(SCENARIO), &path, &set) {
        Err(e @ ScenarioError::Invalid { .. }) => {
            let line = e.to_string();
            assert_eq!(line.lines().count(), 1, "{line}");
            assert!(line.starts_with(&path), "{line}");
            line
        }
        other => panic!("{set:?}: expected a refusal, got {other:?}"),
    }
}

#[test]
fn bad_servo_input_is_one_line_naming_the_field_and_its_range() {
    let e = error_of(&["actuator[0].motor.k_t=-0.3"]);
    assert!(e.contains("`actuator[0].motor.k_t` = -0.3") && e.contains("> 0"), "{e}");
    let e = error_of(&["actuator[0].friction.alpha=0.0"]);
    assert!(e.contains("`actuator[0].friction.alpha` = 0") && e.contains("> 0"), "{e}");
    let e = error_of(&["actuator[0].drive.resistance=0.0"]);
    assert!(e.contains("`actuator[0].drive.resistance` = 0") && e.contains("> 0"), "{e}");
    let e = error_of(&["timing.plant_step=0.001"]);
    assert!(e.contains("`timing.plant_step` = 0.001") && e.contains("bench.dt = 0.005"), "{e}");
    let e = error_of(&["plant.armature=[0.001]"]);
    assert!(e.contains("`plant.armature`") && e.contains("actuator[0].motor.armature"), "{e}");
    let e = error_of(&["friction.coulomb=[0.01]"]);
    assert!(e.contains("`friction`") && e.contains("actuator[0].friction"), "{e}");
    let e = error_of(&["actuator[0].kind=\"torque\""]);
    assert!(e.contains("`actuator[0].drive`") && e.contains("kind = \"servo\""), "{e}");
}

#[test]
fn a_servo_needs_the_pendulum() {
    // Not a pendulum: the 6-joint arm of study A's chain scenarios.
    let text = read("scenarios/ffsgr_rasmc.toml");
    let path = format!("{ROOT}/scenarios/ffsgr_rasmc.toml");
    let set = ["actuator[0].kind=\"servo\"".to_string()];
    let e = Scenario::from_toml_str(&text, &path, &set).unwrap_err().to_string();
    assert!(e.contains("`actuator[0].kind` = \"servo\"") && e.contains("1-joint pendulum chain"), "{e}");
}
