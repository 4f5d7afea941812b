//! A chain with mimic joints in the loop (issue 25): `tests/fixtures/panda_pd.toml` runs PD on
//! example-robot-data's Panda with `panda_finger_joint2` coupled to `panda_finger_joint1` (8
//! coordinates, 9 joints). Each plant step of the trace is recomputed here from the full chain
//! with a dense `G` (`M_r = Gᵀ M G`, `h_r = Gᵀ h`, one RK4 step under the held torque) and each
//! command from `kp e + kd ė + Gᵀ g(G q + o)`; the loader's policies are refused or accepted by
//! name. The reduced dynamics themselves are compared with Pinocchio's mimic model in
//! `urdf_corpus.rs`.

use dzlab_core::dynamics::chain::{ChainDataDyn, ChainModelDyn, heap};
use dzlab_sim::Scenario;
use dzlab_sim::scenario::AnyBuilt;
use dzlab_sim::urdf::{ChainDescription, UrdfOptions};
use nalgebra::{DMatrix, DVector};
use std::path::{Path, PathBuf};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/panda_pd.toml")
}

/// The full Panda (9 joints) and its dense coupling `(G, o)`.
fn panda() -> (ChainModelDyn, DMatrix<f64>, DVector<f64>) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/urdf_corpus/panda.urdf");
    let opts = UrdfOptions { tip: Some("panda_hand_tcp".into()), ..UrdfOptions::default() };
    let mut d = ChainDescription::from_urdf_file_with(&p, &opts).unwrap();
    assert_eq!((d.dof(), d.mimic.len()), (9, 1));
    // The scenario's armature, on the coordinates' own joints.
    d.armature = vec![0.1, 0.1, 0.05, 0.05, 0.02, 0.02, 0.01, 0.0, 0.0];
    let (mut g, mut o) = (DMatrix::zeros(9, 8), DVector::zeros(9));
    for j in 0..8 {
        g[(j, j)] = 1.0;
    }
    let m = d.mimic[0];
    assert_eq!(
        (d.joint_names[m.joint].as_str(), d.joint_names[m.primary].as_str()),
        ("panda_finger_joint2", "panda_finger_joint1")
    );
    g[(m.joint, m.primary)] = m.multiplier;
    o[m.joint] = m.offset;
    (d.model_dyn().unwrap(), g, o)
}

/// `q̈ = (Gᵀ M G)⁻¹ (τ − Gᵀ h)` with dense matrices.
fn accel(
    model: &ChainModelDyn,
    g: &DMatrix<f64>,
    o: &DVector<f64>,
    q: &DVector<f64>,
    v: &DVector<f64>,
    tau: &DVector<f64>,
) -> DVector<f64> {
    let mut data = ChainDataDyn::new(9);
    let (qf, vf) = (g * q + o, g * v);
    let m = heap::crba(model, &mut data, qf.as_slice()).clone();
    let h = DVector::from_column_slice(heap::rnea(model, &mut data, qf.as_slice(), vf.as_slice(), &[0.0; 9]));
    let mr = g.transpose() * m * g;
    mr.cholesky().unwrap().solve(&(tau - g.transpose() * h))
}

#[test]
fn the_panda_runs_pd_in_reduced_coordinates() {
    let file = fixture();
    let s = Scenario::load(&file, &["duration=1.0".to_string()]).unwrap_or_else(|e| panic!("{e}"));
    let built = s.build_arm(&file.display().to_string()).unwrap_or_else(|e| panic!("{e}"));
    assert!(matches!(built, AnyBuilt::Heap(_)), "a chain with mimic joints runs on the heap-sized path");
    let r = built.run();
    assert_eq!(r.termination.kind(), "completed");
    let t = &r.trace;
    assert_eq!(t.names().len(), 1 + 5 * 8, "8 coordinates in the trace");
    assert!(t.len() > 900);
    let (model, g, o) = panda();
    let kp = [300.0, 300.0, 150.0, 150.0, 50.0, 30.0, 10.0, 200.0];
    let kd = [30.0, 30.0, 15.0, 15.0, 5.0, 3.0, 1.0, 2.0];
    let col = |k: usize, j: usize, c: usize| t.row(k)[1 + 5 * j + c];
    let vec = |k: usize, c: usize| DVector::from_fn(8, |j, _| col(k, j, c));
    let h = 0.001;
    let (mut worst_step, mut worst_u) = (0.0f64, 0.0f64);
    for k in (0..t.len() - 1).step_by(37) {
        let (q, v, qref, u, tau) = (vec(k, 0), vec(k, 1), vec(k, 2), vec(k, 3), vec(k, 4));
        // The command: PD plus the reduced gravity (q̇_d from the scenario's sums of sines).
        let mut data = ChainDataDyn::new(9);
        let gf = DVector::from_column_slice(heap::gravity(&model, &mut data, (&g * &q + &o).as_slice()));
        let gr = g.transpose() * gf;
        for j in 0..8 {
            let tk = t.row(k)[0];
            let (b, w) = match j {
                7 => (0.01, 2.0),
                _ => (0.5, 1.0 + 0.1 * j as f64),
            };
            let dqref = b * w * (w * tk).cos();
            let expect = kp[j] * (qref[j] - q[j]) + kd[j] * (dqref - v[j]) + gr[j];
            worst_u = worst_u.max((u[j] - expect).abs() / (1.0 + expect.abs()));
        }
        // One RK4 step under the held torque (no friction, no disturbance).
        let f = |q: &DVector<f64>, v: &DVector<f64>| accel(&model, &g, &o, q, v, &tau);
        let k1v = f(&q, &v);
        let k1q = v.clone();
        let k2q = &v + &k1v * (h / 2.0);
        let k2v = f(&(&q + &k1q * (h / 2.0)), &k2q);
        let k3q = &v + &k2v * (h / 2.0);
        let k3v = f(&(&q + &k2q * (h / 2.0)), &k3q);
        let k4q = &v + &k3v * h;
        let k4v = f(&(&q + &k3q * h), &k4q);
        let qn = &q + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
        let vn = &v + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
        let (q1, v1) = (vec(k + 1, 0), vec(k + 1, 1));
        worst_step = worst_step.max((qn - q1).amax() / 1.0).max((&vn - &v1).amax() / (1.0 + v1.amax()));
    }
    println!("plant steps agree to {worst_step:.1e}, commands to {worst_u:.1e} relative");
    assert!(worst_step < 1e-12, "the engine's plant step differs from the dense reduced dynamics: {worst_step:e}");
    assert!(worst_u < 1e-12, "the PD command differs from kp e + kd ė + Gᵀ g: {worst_u:e}");
    // PD with gravity compensation tracks: the last 0.5 s within 0.05 rad on every arm joint and
    // 1 mm on the fingers.
    let last = t.len() - 1;
    for k in last / 2..=last {
        for j in 0..8 {
            let e = (col(k, j, 2) - col(k, j, 0)).abs();
            assert!(e < if j == 7 { 1e-3 } else { 0.05 }, "joint {} at row {k}: error {e}", j + 1);
        }
    }
}

#[test]
fn mimic_policies_are_named_in_the_scenario() {
    let file = fixture();
    let name = file.display().to_string();
    // "reject": an error naming the mimic joint.
    let refused = |set: &str| match Scenario::load(&file, &[set.to_string()]) {
        Err(e) => e.to_string(),
        Ok(s) => match s.build_arm(&name) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{set}: built"),
        },
    };
    let e = refused("plant.mimic=\"reject\"");
    assert!(e.contains("panda_finger_joint2") && e.contains("reject"), "{e}");
    // "independent": 9 joints, so the 8-entry vectors are refused naming the field.
    let e = refused("plant.mimic=\"independent\"");
    assert!(e.contains("plant.armature") && e.contains("exactly 9"), "{e}");
}
