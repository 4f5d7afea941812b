//! Sub-chain selection (issue 25): `[plant] base`, `tip` and `locked` simulate the path from
//! `base` to `tip` of a branching robot, every other joint locked and its bodies merged where
//! they hang, as Pinocchio's `buildReducedModel` does.
//!
//! - The reduced chains of `tests/fixtures/subchain.json` (one arm of Baxter; Baxter's arm with a
//!   gripper finger, whose mimic joint off the path moves with it; one arm of Talos, its torso
//!   above the base, head, legs, other arm and grippers locked, mimic joints included) have
//!   Pinocchio's coordinates and mimic joints, and `M(q)`, the bias `RNEA(q, q̇, 0)`, RNEA at an
//!   acceleration and the tip's placement in the world agree with Pinocchio's reduced model at
//!   random states to 1e-12 relative to the largest entry of each quantity
//!   (`gen_subchain.py` wrote the numbers; `.ci/run` reruns it with `--check`).
//! - `tests/fixtures/baxter_left_arm_pd.toml` runs PD on Baxter's left arm on the fixed-size
//!   7-joint path, and tracks.
//! - Each wrong `base`, `tip` or `locked` is refused in one line naming the scenario file, the
//!   field and what is allowed.

use dzlab_core::dynamics::chain::{ChainData, ChainDataDyn, ChainModel, coupled, crba, heap, rnea};
use dzlab_core::{Matrix, Vector};
use dzlab_sim::Scenario;
use dzlab_sim::scenario::AnyBuilt;
use dzlab_sim::urdf::{ChainDescription, UrdfError, UrdfOptions};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod pinocchio_fixture;
use pinocchio_fixture::{assert_coupling, check, flat};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn options(case: &Value) -> UrdfOptions {
    let locked: BTreeMap<String, f64> =
        case["locked"].as_object().unwrap().iter().map(|(k, v)| (k.clone(), v.as_f64().unwrap())).collect();
    UrdfOptions {
        base: Some(case["base"].as_str().unwrap().into()),
        tip: Some(case["tip"].as_str().unwrap().into()),
        locked,
        ..UrdfOptions::default()
    }
}

fn load(case: &Value) -> ChainDescription {
    let path = fixtures().join(case["urdf"].as_str().unwrap());
    ChainDescription::from_urdf_file_with(&path, &options(case)).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn reduced_chains_agree_with_pinocchios_build_reduced_model() {
    let text = std::fs::read_to_string(fixtures().join("subchain.json")).unwrap();
    let fx: Value = serde_json::from_str(&text).unwrap();
    let cases = fx["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 3);
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let desc = load(case);
        // Pinocchio's coordinates (in its order) and mimic joints.
        assert_coupling(name, &desc, case);
        let model = desc.model_dyn().unwrap_or_else(|e| panic!("{name}: {e}"));
        let c = desc.coupling();
        let (n, r) = (desc.dof(), c.coordinates);
        let mut data = coupled::CoupledData::new(&c);
        let mut full = ChainDataDyn::new(n);
        let mut worst = 0.0f64;
        for (k, st) in case["states"].as_array().unwrap().iter().enumerate() {
            let (q, v, a) = (flat(&st["q"]), flat(&st["v"]), flat(&st["a"]));
            assert_eq!(q.len(), r, "{name}");
            let what = |x: &str| format!("{name} state {k}: {x}");
            let m = coupled::crba(&model, &c, &mut data, &q);
            // Pinocchio's matrix row by row (JSON), ours column-major: symmetric either way.
            worst = worst.max(check(&what("M(q)"), m.as_slice(), &flat(&st["mass"])));
            worst = worst.max(check(&what("bias"), coupled::bias(&model, &c, &mut data, &q, &v), &flat(&st["bias"])));
            worst =
                worst.max(check(&what("RNEA"), coupled::rnea(&model, &c, &mut data, &q, &v, &a), &flat(&st["rnea"])));
            let mut qf = vec![0.0; n];
            c.expand_q(&q, &mut qf);
            let x = heap::tool_placement(&model, &mut full, &qf);
            let mut ours = x.trans.iter().copied().collect::<Vec<_>>();
            ours.extend((0..3).flat_map(|i| (0..3).map(move |j| (i, j))).map(|(i, j)| x.rot[(i, j)]));
            worst = worst.max(check(&what("tip placement"), &ours, &flat(&st["tip"])));
            // The 7-joint chains run on the fixed-size path (`dzlab run`): the same numbers.
            if n == 7 {
                let m7: ChainModel<7> = desc.model::<7>().unwrap();
                let mut d7 = ChainData::<7>::new();
                let q7 = Vector::<7>::from_column_slice(&q);
                let mass: Matrix<7> = *crba(&m7, &mut d7, &q7);
                check(&what("M(q), fixed size"), mass.as_slice(), &flat(&st["mass"]));
                let (v7, z7) = (Vector::<7>::from_column_slice(&v), Vector::<7>::zeros());
                let bias = *rnea(&m7, &mut d7, &q7, &v7, &z7);
                check(&what("bias, fixed size"), bias.as_slice(), &flat(&st["bias"]));
            }
        }
        println!("{name}: {r} coordinates ({n} joints), worst error {worst:.1e} relative");
    }
}

#[test]
fn one_arm_of_baxter_runs_pd() {
    let file = fixtures().join("baxter_left_arm_pd.toml");
    let s = Scenario::load(&file, &["duration=1.0".to_string()]).unwrap_or_else(|e| panic!("{e}"));
    let built = s.build_arm(&file.display().to_string()).unwrap_or_else(|e| panic!("{e}"));
    assert!(matches!(built, AnyBuilt::Chain7(_)), "one arm of Baxter is a 7-joint chain (fixed-size path)");
    let r = built.run();
    assert_eq!(r.termination.kind(), "completed");
    let t = &r.trace;
    assert_eq!(t.names().len(), 1 + 5 * 7, "7 joints in the trace");
    assert_eq!(t.len(), 1001);
    // PD with gravity compensation of the reduced chain (the locked bodies' weight included)
    // tracks: the last half second within 0.02 rad on every joint.
    for k in t.len() / 2..t.len() {
        for j in 0..7 {
            let e = (t.row(k)[1 + 5 * j + 2] - t.row(k)[1 + 5 * j]).abs();
            assert!(e < 0.02, "joint {} at row {k}: error {e}", j + 1);
        }
    }
}

#[test]
fn without_base_the_whole_tree_is_simulated_and_tip_picks_the_tool_frame() {
    let path = fixtures().join("urdf_corpus/baxter.urdf");
    let tip = UrdfOptions { tip: Some("left_gripper".into()), ..UrdfOptions::default() };
    let whole = ChainDescription::from_urdf_file_with(&path, &tip).unwrap();
    assert_eq!((whole.dof(), whole.coordinates().len()), (19, 17));
    let arm = UrdfOptions { base: Some("torso".into()), ..tip.clone() };
    let arm = ChainDescription::from_urdf_file_with(&path, &arm).unwrap();
    assert_eq!(arm.dof(), 7);
    // The same tool frame on either model at the same arm angles with the rest at 0.
    let q = [0.3, -0.4, 0.5, 1.0, -0.6, 0.7, 0.2];
    let mut qw = vec![0.0; 19];
    for (i, name) in ["left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2"].iter().enumerate() {
        qw[whole.joint_names.iter().position(|n| n == name).unwrap()] = q[i];
    }
    let xw = heap::tool_placement(&whole.model_dyn().unwrap(), &mut ChainDataDyn::new(19), &qw);
    let xa = heap::tool_placement(&arm.model_dyn().unwrap(), &mut ChainDataDyn::new(7), &q);
    assert!((xw.trans - xa.trans).amax() < 1e-14 && (xw.rot - xa.rot).amax() < 1e-14);
    // The locked bodies' mass is counted where they hang: the arm's bodies weigh what the
    // whole tree's left arm and left gripper do (the fingers' bodies merged into the last body).
    let mass = |d: &ChainDescription, names: &[&str]| -> f64 {
        d.link_names.iter().zip(&d.inertia).filter(|(l, _)| names.contains(&l.as_str())).map(|(_, y)| y.m).sum()
    };
    let arm_links = [
        "left_upper_shoulder",
        "left_lower_shoulder",
        "left_upper_elbow",
        "left_lower_elbow",
        "left_upper_forearm",
        "left_lower_forearm",
        "left_wrist",
    ];
    let mut with_fingers = arm_links.to_vec();
    with_fingers.extend(["l_gripper_l_finger", "l_gripper_r_finger"]);
    let (a, w) = (mass(&arm, &arm_links), mass(&whole, &with_fingers));
    assert!((a - w).abs() < 1e-12 * w, "{a} != {w}");
}

/// The one-line error of `--set` assignments on the Baxter scenario (a load or a build error).
fn refused(set: &[&str]) -> String {
    let file = fixtures().join("baxter_left_arm_pd.toml");
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let e = match Scenario::load(&file, &set) {
        Err(e) => e.to_string(),
        Ok(s) => match s.build_arm(&file.display().to_string()) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{set:?}: built"),
        },
    };
    assert!(!e.contains('\n'), "one line: {e}");
    assert!(e.contains("baxter_left_arm_pd.toml"), "names the scenario file: {e}");
    e
}

#[test]
fn a_wrong_base_tip_or_locked_joint_is_refused_naming_the_field() {
    let e = refused(&["plant.base=\"torsoo\""]);
    assert!(
        e.contains("`plant.base`") && e.contains("base `torsoo`: no such link") && e.contains("`left_gripper`"),
        "{e}"
    );
    let e = refused(&["plant.tip=\"left_grippr\""]);
    assert!(e.contains("`plant.tip`") && e.contains("no such link") && e.contains("`left_gripper`"), "{e}");
    let e = refused(&["plant.tip=\"collision_head_link_1\""]);
    assert!(e.contains("`plant.tip`") && e.contains("is not below base `torso`"), "{e}");
    let e = refused(&["plant.base=\"left_arm_mount\"", "plant.tip=\"right_gripper\""]);
    assert!(e.contains("`plant.tip`") && e.contains("is not below base `left_arm_mount`"), "{e}");
    let e = refused(&["plant.tip=\"torso\""]);
    assert!(e.contains("`plant.tip`") && e.contains("the base itself"), "{e}");
    let e = refused(&["plant.base=\"left_hand_link\""]);
    assert!(e.contains("`plant.tip`") && e.contains("no movable joint"), "{e}");
    // `locked` names a joint of the path, an unknown joint, a mimic joint, a fixed joint.
    let e = refused(&["plant.locked.left_e1=0.5"]);
    assert!(
        e.contains("`plant.locked.left_e1`") && e.contains("on the path from base `torso` to tip `left_gripper`"),
        "{e}"
    );
    assert!(e.contains("the joints that can be locked: `head_pan`"), "names the allowed joints: {e}");
    let e = refused(&["plant.locked.neck=0.5"]);
    assert!(e.contains("`plant.locked.neck`") && e.contains("no such joint") && e.contains("`right_s0`"), "{e}");
    let e = refused(&["plant.locked.l_gripper_r_finger_joint=0.01"]);
    assert!(
        e.contains("mimic joint of `l_gripper_l_finger_joint`") && e.contains("lock `l_gripper_l_finger_joint`"),
        "{e}"
    );
    let e = refused(&["plant.locked.torso_t0=0.1"]);
    assert!(e.contains("`plant.locked.torso_t0`") && e.contains("fixed joint"), "{e}");
    // `locked` without `base`, `base` without `tip`: the URDF loader refuses them by field too.
    let path = fixtures().join("urdf_corpus/baxter.urdf");
    let no_base = UrdfOptions {
        tip: Some("left_gripper".into()),
        locked: BTreeMap::from([("head_pan".to_string(), 0.1)]),
        ..UrdfOptions::default()
    };
    let e = ChainDescription::from_urdf_file_with(&path, &no_base).unwrap_err();
    assert!(matches!(&e, UrdfError::BadLocked { joint, .. } if joint == "head_pan"), "{e}");
    assert!(e.to_string().contains("`locked` needs `base`"), "{e}");
    // `base` without `tip` under which the subtree has several chain ends: one line naming them.
    let no_tip = UrdfOptions { base: Some("torso".into()), ..UrdfOptions::default() };
    let e = ChainDescription::from_urdf_file_with(&path, &no_tip).unwrap_err();
    assert!(matches!(&e, UrdfError::BadBase { link, .. } if link == "torso"), "{e}");
    let e = e.to_string();
    assert!(!e.contains('\n'), "{e}");
    assert!(e.contains("the one chain end under base, and it has 23:"), "{e}");
    for end in ["`left_gripper`", "`right_gripper`", "`l_gripper_l_finger_tip`", "`head_camera_link`"] {
        assert!(e.contains(end), "names {end}: {e}");
    }
    assert!(e.contains("name one with `tip` in [plant]"), "{e}");
    // A non-finite locked value.
    let e = refused(&["plant.locked.head_pan=nan"]);
    assert!(e.contains("`plant.locked.head_pan`") && e.contains("not finite"), "{e}");
}

/// `base` without `tip` where the subtree under `base` has one chain end: that end is the tip, the
/// same chain as naming it (Talos's left leg from `leg_left_1_link` ends at `left_sole_link`).
#[test]
fn base_without_tip_takes_the_one_chain_end_under_it() {
    let path = fixtures().join("urdf_corpus/talos_full_v2.urdf");
    let base = Some("leg_left_1_link".to_string());
    let implicit = UrdfOptions { base: base.clone(), ..UrdfOptions::default() };
    let explicit = UrdfOptions { base, tip: Some("left_sole_link".into()), ..UrdfOptions::default() };
    let a = ChainDescription::from_urdf_file_with(&path, &implicit).unwrap_or_else(|e| panic!("{e}"));
    let b = ChainDescription::from_urdf_file_with(&path, &explicit).unwrap_or_else(|e| panic!("{e}"));
    let names = |d: &ChainDescription| d.coordinates().iter().map(|&j| d.joint_names[j].clone()).collect::<Vec<_>>();
    assert_eq!(
        names(&a),
        ["leg_left_2_joint", "leg_left_3_joint", "leg_left_4_joint", "leg_left_5_joint", "leg_left_6_joint"]
    );
    assert_eq!(names(&a), names(&b));
    assert_eq!((a.tool, a.tool_body), (b.tool, b.tool_body), "the same tool frame");
    let (ma, mb) = (a.model_dyn().unwrap(), b.model_dyn().unwrap());
    let q = [0.1, -0.2, 0.3, -0.4, 0.5];
    let (mut da, mut db) = (ChainDataDyn::new(5), ChainDataDyn::new(5));
    assert_eq!(heap::crba(&ma, &mut da, &q).as_slice(), heap::crba(&mb, &mut db, &q).as_slice());
    // A base whose subtree has no movable joint: no default tip, said in one line.
    let fixed = UrdfOptions { base: Some("left_sole_link".into()), ..UrdfOptions::default() };
    let e = ChainDescription::from_urdf_file_with(&path, &fixed).unwrap_err().to_string();
    assert!(e.contains("base `left_sole_link`: no movable joint below it"), "{e}");
}

#[test]
fn a_locked_value_beyond_the_joints_limits_is_loaded_with_a_warning() {
    let path = fixtures().join("urdf_corpus/baxter.urdf");
    let opts = UrdfOptions {
        base: Some("torso".into()),
        tip: Some("left_gripper".into()),
        locked: BTreeMap::from([("head_pan".to_string(), 2.0)]),
        ..UrdfOptions::default()
    };
    let d = ChainDescription::from_urdf_file_with(&path, &opts).unwrap();
    assert!(
        d.warnings.iter().any(|w| w.contains("joint `head_pan`: locked at 2, outside its position limits")),
        "{:?}",
        d.warnings
    );
}
