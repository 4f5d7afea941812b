//! dzlab's chain algorithms against Pinocchio's, on the 6- and 7-DOF arms of `models/`.
//! The fixtures were written by `tests/fixtures/gen_pinocchio_fixtures.py`; this test reads only
//! the JSON files. Tolerance: 1e-9 relative to the largest entry of each reference quantity.

use dzlab_core::dynamics::chain::{
    ChainData, ChainModel, aba, coriolis_matrix, coriolis_torque, crba, gravity, rnea, tool_jacobian, tool_placement,
};
use dzlab_core::{Matrix, Vector};
use dzlab_sim::urdf::ChainDescription;
use serde_json::Value;
use std::path::Path;

const REL: f64 = 1e-9;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

fn vecn<const N: usize>(v: &Value) -> Vector<N> {
    Vector::<N>::from_iterator(v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
}

/// Row-major flattening of a JSON number, vector or matrix.
fn flat(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(flat).collect(),
        x => vec![x.as_f64().unwrap()],
    }
}

fn check(what: &str, k: usize, ours: &[f64], theirs: &[f64]) {
    assert_eq!(ours.len(), theirs.len(), "{what}");
    let scale = theirs.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
    let err = ours.iter().zip(theirs).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        err <= REL * scale,
        "state {k}, {what}: max error {err:e} > {REL:e} × {scale:e}\nours   {ours:?}\ntheirs {theirs:?}"
    );
}

fn mat_rows<const N: usize>(m: &Matrix<N>) -> Vec<f64> {
    (0..N).flat_map(|r| (0..N).map(move |c| m[(r, c)])).collect()
}

fn run<const N: usize>(file: &str) {
    let text = std::fs::read_to_string(root().join("crates/dzlab-sim/tests/fixtures").join(file)).unwrap();
    let fx: Value = serde_json::from_str(&text).unwrap();
    let urdf = root().join(fx["urdf"].as_str().unwrap());
    let desc = ChainDescription::from_urdf_file(&urdf).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = fx["joint_names"].as_array().unwrap().iter().map(|x| x.as_str().unwrap()).collect();
    assert_eq!(desc.joint_names, names);
    let mut model: ChainModel<N> = desc.model().unwrap();
    let arm = vecn::<N>(&fx["armature"]);
    model.armature = core::array::from_fn(|i| arm[i]);
    let g = vecn::<3>(&fx["gravity"]);
    assert!((model.gravity - nalgebra::Vector3::new(g[0], g[1], g[2])).norm() < 1e-15);
    let mut d = ChainData::<N>::new();
    for (k, s) in fx["states"].as_array().unwrap().iter().enumerate() {
        let (q, v, a, tau) = (vecn::<N>(&s["q"]), vecn::<N>(&s["v"]), vecn::<N>(&s["a"]), vecn::<N>(&s["tau"]));
        check("M", k, &mat_rows(crba(&model, &mut d, &q)), &flat(&s["mass"]));
        check("G", k, gravity(&model, &mut d, &q).as_slice(), &flat(&s["gravity"]));
        check("C v", k, coriolis_torque(&model, &mut d, &q, &v).as_slice(), &flat(&s["coriolis_v"]));
        check("C", k, &mat_rows(coriolis_matrix(&model, &mut d, &q, &v)), &flat(&s["coriolis"]));
        check("RNEA", k, rnea(&model, &mut d, &q, &v, &a).as_slice(), &flat(&s["rnea"]));
        check("ABA", k, aba(&model, &mut d, &q, &v, &tau).as_slice(), &flat(&s["aba"]));
        let x = tool_placement(&model, &mut d, &q);
        check("tool translation", k, x.trans.as_slice(), &flat(&s["tool_translation"]));
        let r: Vec<f64> = (0..3).flat_map(|i| (0..3).map(move |j| x.rot[(i, j)])).collect();
        check("tool rotation", k, &r, &flat(&s["tool_rotation"]));
        let jac = tool_jacobian(&model, &mut d, &q);
        let j: Vec<f64> = (0..6).flat_map(|i| (0..N).map(move |c| jac[(i, c)])).collect();
        check("tool Jacobian", k, &j, &flat(&s["tool_jacobian"]));
    }
}

#[test]
fn six_dof_matches_pinocchio() {
    run::<6>("pinocchio_mh24_class.json");
}

#[test]
fn seven_dof_matches_pinocchio() {
    run::<7>("pinocchio_iiwa14_class.json");
}

/// The closed loop of `benches/chain.rs` (7-DOF, PD + gravity compensation, 20 s at 1 kHz, RK4)
/// ends where the same loop written against Pinocchio ends (C++ and Python, 6 decimals, printed by
/// `benches/pinocchio_bench.sh`): the whole simulator path agrees with the reference library.
#[test]
fn pd_loop_ends_where_pinocchio_ends() {
    use dzlab_core::actuator::{Actuator, Friction};
    use dzlab_core::control::Pd;
    use dzlab_sim::plant::{Plant, State};
    use dzlab_sim::signal::{JointSignals, Sine, SumOfSines};
    use dzlab_sim::simulator::{SimConfig, simulate};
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
    let out = simulate(&cfg, &plant, &[Actuator::IDEAL; 7], &pd, &reference, x0);
    assert_eq!(out.termination.kind(), "completed");
    let last = out.trace.row(out.trace.len() - 1);
    let pin = [0.657295, 0.191604, -0.256689, 0.584996, 0.335317, -0.294958, 0.476356];
    for j in 0..7 {
        let q = last[1 + 5 * j];
        assert!((q - pin[j]).abs() < 1e-6, "joint {}: {q} vs Pinocchio {}", j + 1, pin[j]);
    }
}

/// `models/planar2_dh.toml` (DH/TOML) is the closed-form arm of seed 000 to 1e-12.
#[test]
fn dh_toml_arm_equals_closed_form_two_link() {
    use dzlab_core::dynamics::{Manipulator, TwoLinkArm};
    let text = std::fs::read_to_string(root().join("models/planar2_dh.toml")).unwrap();
    let m: ChainModel<2> = dzlab_sim::urdf::DhSpec::from_toml_str(&text, "planar2_dh.toml").unwrap().model().unwrap();
    let arm = TwoLinkArm::seed000();
    let mut d = ChainData::new();
    for k in 0..20 {
        let t = k as f64 * 0.37;
        let q = Vector::<2>::new(2.0 * t.sin(), (1.3 * t).cos());
        let v = Vector::<2>::new(t.cos(), -2.0 * t.sin());
        let tau = Vector::<2>::new(40.0 * t.sin(), 10.0);
        let want = arm.terms(&q, &v);
        assert!((*crba(&m, &mut d, &q) - want.mass).abs().max() < 1e-12);
        assert!((*coriolis_matrix(&m, &mut d, &q, &v) - want.coriolis).abs().max() < 1e-12);
        assert!((*gravity(&m, &mut d, &q) - want.gravity).abs().max() < 1e-12);
        let fd = arm.forward_dynamics(&q, &v, &tau);
        assert!((*aba(&m, &mut d, &q, &v, &tau) - fd).abs().max() < 1e-12 * (1.0 + fd.amax()));
    }
}
