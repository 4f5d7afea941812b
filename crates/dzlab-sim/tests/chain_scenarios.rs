//! Chain plants through scenario files: `[plant] kind = "urdf" | "dh"`, the joint count chosen at
//! run time, the `table` and `cartesian_line` references, and the errors.

use dzlab_core::Vector;
use dzlab_core::actuator::{Actuator, Friction};
use dzlab_core::control::Pd;
use dzlab_core::dynamics::chain::ChainModel;
use dzlab_sim::Scenario;
use dzlab_sim::plant::{Plant, State};
use dzlab_sim::scenario::{AnyBuilt, resolve_relative};
use dzlab_sim::signal::{JointSignals, Sine, SumOfSines};
use dzlab_sim::simulator::{SimConfig, simulate};
use dzlab_sim::urdf::ChainDescription;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario(name: &str) -> PathBuf {
    root().join("scenarios").join(name)
}

fn build(path: &Path, set: &[&str]) -> Result<AnyBuilt, String> {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let file = path.display().to_string();
    Scenario::load(path, &set).and_then(|s| s.build_arm(&file)).map_err(|e| e.to_string())
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dzlab-chain-scen-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `scenarios/iiwa_pd.toml` is the Pinocchio-checked PD loop of `chain_fixtures.rs`: the same
/// trace bit for bit, hence the same final state (Pinocchio's to 1e-6).
#[test]
fn iiwa_pd_file_reproduces_the_pinocchio_checked_loop() {
    let b = build(&scenario("iiwa_pd.toml"), &[]).unwrap();
    assert!(matches!(b, AnyBuilt::Chain7(_)));
    let out = b.run();
    assert_eq!(out.termination.kind(), "completed");

    let desc = ChainDescription::from_urdf_file(&root().join("models/iiwa14_class.urdf")).unwrap();
    let mut m: ChainModel<7> = desc.model().unwrap();
    m.armature = [0.1, 0.1, 0.05, 0.05, 0.02, 0.02, 0.01];
    let kp = Vector::<7>::from_column_slice(&[300.0, 300.0, 150.0, 150.0, 50.0, 30.0, 10.0]);
    let kd = Vector::<7>::from_column_slice(&[30.0, 30.0, 15.0, 15.0, 5.0, 3.0, 1.0]);
    let pd = Pd::new(kp, kd, Some(m)).unwrap();
    let reference = dzlab_sim::reference::Reference::Sines(JointSignals(core::array::from_fn(|j| SumOfSines {
        offset: 0.2,
        terms: vec![Sine { amplitude: 0.5, omega: 1.0 + 0.1 * j as f64, phase: 0.0 }],
    })));
    let cfg = SimConfig { control_period: 1e-3, substeps: 1, periods: 20_000, max_abs_q: 1e3, max_abs_dq: 1e3 };
    let plant = Plant::with_load_disturbance(m, Friction::NONE, JointSignals::zero());
    let x0 = State { q: Vector::zeros(), dq: Vector::zeros() };
    let direct = simulate(&cfg, &plant, &[Actuator::IDEAL; 7], &pd, &reference, x0);
    assert_eq!(out.trace.len(), direct.trace.len());
    let (a, d) = (out.trace.row(out.trace.len() - 1), direct.trace.row(direct.trace.len() - 1));
    assert_eq!(a, d, "final rows differ");
    let pin = [0.657295, 0.191604, -0.256689, 0.584996, 0.335317, -0.294958, 0.476356];
    for (j, p) in pin.iter().enumerate() {
        assert!((a[1 + 5 * j] - p).abs() < 1e-6, "joint {}", j + 1);
    }
}

/// The 2-link arm as a DH chain (`models/planar2_dh.toml`) under study A's PD file gives the
/// closed-form arm's trace to 1e-9.
#[test]
fn dh_plant_matches_the_closed_form_two_link_run() {
    let p = scenario("ffsgr_pd.toml");
    let two = build(&p, &[]).unwrap().run();
    let dh = build(
        &p,
        &[
            r#"plant={ kind = "dh", file = "../models/planar2_dh.toml", armature = [0.0, 0.0], gravity = [0.0, -10.0, 0.0] }"#,
            r#"controller.nominal.plant={ kind = "same_as_plant" }"#,
        ],
    )
    .unwrap();
    assert!(matches!(dh, AnyBuilt::Chain2(_)));
    let dh = dh.run();
    assert_eq!(two.trace.len(), dh.trace.len());
    let (a, b) = (two.trace.row(two.trace.len() - 1), dh.trace.row(dh.trace.len() - 1));
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= 1e-9 * (1.0 + x.abs()), "{x} vs {y}");
    }
}

#[test]
fn table_reference_interpolates_a_csv() {
    let dir = temp("table");
    let mut csv = String::from("time,a,b\n");
    for i in 0..=260 {
        let t = i as f64 * 0.01 - 0.1;
        csv += &format!("{t},{},{}\n", 0.3 * t.sin(), 0.1 + 0.2 * (0.5 * t).cos());
    }
    std::fs::write(dir.join("ref.csv"), csv).unwrap();
    let text = std::fs::read_to_string(scenario("ffsgr_pd.toml")).unwrap();
    let a = text.find("[[reference]]").unwrap();
    let b = text.find("[initial]").unwrap();
    let text = format!(
        "{}[reference]\nkind = \"table\"\nfile = \"ref.csv\"\ntime = \"time\"\ncolumns = [\"a\", \"b\"]\n\n{}",
        &text[..a],
        &text[b..]
    )
    .replace("duration = 20.0", "duration = 2.0");
    let path = dir.join("table.toml");
    std::fs::write(&path, text).unwrap();
    let out = build(&path, &[]).unwrap().run();
    assert_eq!(out.termination.kind(), "completed");
    let (t, r1, r2) = (out.trace.column("t"), out.trace.column("qref_1"), out.trace.column("qref_2"));
    for k in 0..t.len() {
        assert!((r1[k] - 0.3 * t[k].sin()).abs() < 1e-6, "t = {}", t[k]);
        assert!((r2[k] - 0.1 - 0.2 * (0.5 * t[k]).cos()).abs() < 1e-6, "t = {}", t[k]);
    }
    // Too short a table, and a missing column, are errors naming the field.
    let e = build(&path, &["duration=3.0"]).unwrap_err();
    assert!(e.contains("`reference.file`") && e.contains("covering"), "{e}");
    let e = build(&path, &[r#"reference.columns=["a", "c"]"#]).unwrap_err();
    assert!(e.contains("`reference.file`") && e.contains("no column `c`"), "{e}");
    let e = build(&path, &[r#"reference.columns=["a"]"#]).unwrap_err();
    assert!(e.contains("`reference.columns`") && e.contains("exactly 2"), "{e}");
    // The same table as a spreadsheet writes it (byte-order mark, quoted header, CRLF) gives the
    // same trace; a bad cell names the CSV file, the line and the column.
    let plain = std::fs::read_to_string(dir.join("ref.csv")).unwrap();
    let mut rows: Vec<String> = plain.lines().map(String::from).collect();
    rows[0] = "\u{feff}\"time\",\"a\",\"b\"".into();
    std::fs::write(dir.join("ref.csv"), rows.join("\r\n") + "\r\n").unwrap();
    assert!(build(&path, &[]).unwrap().run().trace == out.trace, "BOM/quoted table reads differently");
    rows[5] = rows[5].replacen(',', ",x", 1);
    std::fs::write(dir.join("ref.csv"), rows.join("\n") + "\n").unwrap();
    let e = build(&path, &[]).unwrap_err();
    assert!(e.contains("ref.csv: line 6, column `a` (column 2): `x") && !e.contains('\n'), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn wrong_kinds_and_sizes_are_one_line_errors_naming_the_field() {
    let p = scenario("mh24_rasmc.toml");
    let e = build(&p, &["plant.kind=\"urdff\""]).unwrap_err();
    assert!(e.contains("mh24_rasmc.toml") && !e.contains('\n'), "{e}");
    assert!(e.contains("urdff") && e.contains("two_link") && e.contains("urdf") && e.contains("dh"), "{e}");
    let e = build(&p, &["plant.armature=[1.0, 2.0]"]).unwrap_err();
    assert!(e.contains("`plant.armature`") && e.contains("exactly 6"), "{e}");
    let e = build(&p, &["controller.sliding.kg=[1.0, 2.0]"]).unwrap_err();
    assert!(e.contains("`controller.sliding.kg`") && e.contains("exactly 6"), "{e}");
    let e = build(&p, &["plant.file=\"../models/nope.urdf\""]).unwrap_err();
    assert!(e.contains("`plant.file`") && e.contains("nope.urdf"), "{e}");
    let e = build(&p, &["plant.kind=\"same_as_plant\""]).unwrap_err();
    assert!(e.contains("unknown field") || e.contains("`plant.kind`"), "{e}");
    // A Cartesian line needs a chain.
    let line = build(&scenario("ffsgr6_pd.toml"), &[]).unwrap();
    assert!(line.ik_max_error_m().unwrap() < 1e-3);
    let e = build(
        &scenario("ffsgr_pd.toml"),
        &[r#"reference={ kind = "cartesian_line", start = [0.0, 0.0], direction = [1.0, 0.0, 0.0], length = 0.1, hold_before = 0.0, pass_duration = 20.0, hold_after = 0.0, ik_gains = [1.0, 1.0, 0.01], ik_step = 0.001 }"#],
    )
    .unwrap_err();
    assert!(e.contains("`reference.kind`") && e.contains("chain plant"), "{e}");
}

/// A serial URDF chain of `n` revolute joints about `z` (unit masses).
fn chain_urdf(n: usize) -> String {
    let mut s = String::from("<robot name=\"long\">\n<link name=\"l0\"/>\n");
    for i in 1..=n {
        s += &format!(
            "<link name=\"l{i}\"><inertial><mass value=\"1\"/><origin xyz=\"0.1 0 0\"/>\
             <inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\n\
             <joint name=\"j{i}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{i}\"/>\
             <origin xyz=\"0.1 0 0\"/><axis xyz=\"0 0 1\"/><limit lower=\"-3\" upper=\"3\" effort=\"10\" velocity=\"3\"/></joint>\n",
            i - 1
        );
    }
    s + "</robot>\n"
}

/// A long chain in a file made for another arm: beyond 7 joints the heap-sized path takes it
/// (`tests/heap_chain.rs` runs 50 and 1000 joints and refuses more than `MAX_HEAP_JOINTS`); the
/// per-joint lists of the 7-joint file then get one line naming the scenario, the field and the
/// count the chain needs (no stack overflow, however long the chain).
#[test]
fn too_many_joints_is_an_error_not_an_overflow() {
    let dir = temp("long");
    for n in [8usize, 1000] {
        let f = dir.join(format!("long{n}.urdf"));
        std::fs::write(&f, chain_urdf(n)).unwrap();
        let e = build(
            &scenario("iiwa_pd.toml"),
            &[&format!("plant.file=\"{}\"", f.display()), &format!("plant.armature={:?}", vec![0.0; n])],
        )
        .unwrap_err();
        assert!(!e.contains('\n'), "{e}");
        assert!(
            e.contains("iiwa_pd.toml")
                && e.contains("`friction.coulomb`")
                && e.contains(&format!("exactly {n} (one per joint)")),
            "{e}"
        );
    }
    // 3 joints: dispatched, runs.
    let f = dir.join("three.urdf");
    std::fs::write(&f, chain_urdf(3)).unwrap();
    let z = "[0.0, 0.0, 0.0]";
    let set = [
        format!("plant.file=\"{}\"", f.display()),
        format!("plant.armature={z}"),
        format!("friction.coulomb={z}"),
        format!("friction.viscous={z}"),
        "disturbance=[{offset = 0.0, sines = []}, {offset = 0.0, sines = []}, {offset = 0.0, sines = []}]".into(),
        "reference=[{offset = 0.1, sines = []}, {offset = 0.2, sines = []}, {offset = 0.3, sines = []}]".into(),
        format!("initial.q={z}"),
        format!("initial.dq={z}"),
        "actuator=[{saturation = inf, dead_zone = {kind = \"none\"}}, {saturation = inf, dead_zone = {kind = \"none\"}}, {saturation = inf, dead_zone = {kind = \"none\"}}]".into(),
        format!("controller.nominal.friction={{coulomb = {z}, viscous = {z}}}"),
        "controller.pd.kp=[10.0, 10.0, 10.0]".into(),
        "controller.pd.kd=[1.0, 1.0, 1.0]".into(),
        "duration=1.0".into(),
    ];
    let set: Vec<&str> = set.iter().map(String::as_str).collect();
    let b = build(&scenario("iiwa_pd.toml"), &set).unwrap();
    assert!(matches!(b, AnyBuilt::Chain3(_)));
    assert_eq!(b.run().termination.kind(), "completed");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn files_are_resolved_relative_to_the_scenario() {
    assert_eq!(
        resolve_relative(Path::new("scenarios/a.toml"), "../models/x.urdf"),
        Path::new("scenarios/../models/x.urdf")
    );
    assert_eq!(resolve_relative(Path::new("a.toml"), "x.urdf"), Path::new("x.urdf"));
    assert_eq!(resolve_relative(Path::new("scenarios/a.toml"), "/abs/x.urdf"), Path::new("/abs/x.urdf"));
}

/// `tip`: the default is the end of the chain; another link of the last body moves the tool
/// frame; a link of an inner body is a tool frame too (the Jacobian of that body: the Cartesian
/// line is then out of its reach); a link fixed to the base or no link is an error naming the field.
#[test]
fn tip_picks_the_tool_link() {
    let p = scenario("ffsgr6_pd.toml");
    let err = |b: AnyBuilt| b.ik_max_error_m().unwrap();
    let base = build(&p, &[]).unwrap();
    let same = build(&p, &["plant.tip=\"tool0\""]).unwrap();
    assert_eq!(base.run().trace.row(650), same.run().trace.row(650));
    let grinder = build(&p, &["plant.tip=\"grinder\""]).unwrap();
    assert!(err(grinder) < 1e-3);
    let inner = build(&p, &["plant.tip=\"link_1_s\""]).unwrap();
    assert!(err(inner) > 0.1, "joint 1 alone cannot draw the line");
    let e = build(&p, &["plant.tip=\"base_link\""]).unwrap_err();
    assert!(e.contains("`plant.tip`") && e.contains("base_link") && e.contains("does not move"), "{e}");
    let e = build(&p, &["plant.tip=\"nope\""]).unwrap_err();
    assert!(e.contains("`plant.tip`") && e.contains("no such link"), "{e}");
}

/// `[plant] inertia`: `"warn"` (the built-in files' and the default) loads a body whose inertia
/// is not physical as given (as Pinocchio does), `"reject"` refuses it naming the link; any other
/// value is a one-line error listing both. Only a non-default value is written out.
#[test]
fn inertia_policy_is_a_plant_option() {
    // iiwa_link_1 with izz = 0.08 > ixx + iyy = 0.0663: no body has these principal moments; the
    // chain's mass matrix stays positive definite.
    let text = std::fs::read_to_string(root().join("models/iiwa14_class.urdf")).unwrap();
    let bad = text.replacen(r#"iyy="0.033" iyz="0" izz="0.0123""#, r#"iyy="0.033" iyz="0" izz="0.08""#, 1);
    assert_ne!(bad, text);
    let dir = temp("inertia");
    let f = dir.join("iiwa_triangle.urdf");
    std::fs::write(&f, bad).unwrap();
    let file = format!("plant.file=\"{}\"", f.display());
    let p = scenario("iiwa_pd.toml");
    assert!(matches!(build(&p, &[&file]).unwrap(), AnyBuilt::Chain7(_)));
    let e = build(&p, &[&file, "plant.inertia=\"reject\""]).unwrap_err();
    assert!(!e.contains('\n') && e.contains("`plant.file`") && e.contains("`iiwa_link_1`"), "{e}");
    assert!(e.contains("not physical"), "{e}");
    let e = build(&p, &["plant.inertia=\"ignore\""]).unwrap_err();
    assert!(!e.contains('\n') && e.contains("ignore") && e.contains("warn") && e.contains("reject"), "{e}");
    // Written out when not the default, and read back the same.
    let s = Scenario::load(&p, &[]).unwrap();
    assert!(!s.to_toml().contains("inertia ="), "{}", s.to_toml());
    let r = Scenario::load(&p, &["plant.inertia=\"reject\"".into()]).unwrap();
    assert!(r.to_toml().contains("inertia = \"reject\""), "{}", r.to_toml());
    let _ = std::fs::remove_dir_all(&dir);
}
