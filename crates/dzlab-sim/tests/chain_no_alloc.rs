//! No chain algorithm allocates once its workspace is built: RNEA, gravity, nonlinear effects,
//! CRBA, the Coriolis matrix, ABA, forward kinematics and the Jacobian on the 7-DOF arm, and a PD
//! controller plus an RK4 plant step on the 6-DOF arm, each called many times under a counting
//! global allocator.

use dzlab_core::Vector;
use dzlab_core::control::{Controller, Pd, Sample};
use dzlab_core::dynamics::chain::{self, ChainData, ChainModel};
use dzlab_sim::plant::{Plant, State};
use dzlab_sim::signal::JointSignals;
use dzlab_sim::urdf::ChainDescription;
use std::hint::black_box;
use std::path::Path;

mod counting_alloc;
use counting_alloc::allocations_in;

fn load<const N: usize>(file: &str) -> ChainModel<N> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models").join(file);
    ChainDescription::from_urdf_file(&p).unwrap().model().unwrap()
}

#[test]
fn chain_algorithms_do_not_allocate() {
    assert!(allocations_in(|| drop(black_box(vec![1u8; 16]))) >= 1, "counting allocator is not active");
    let m: ChainModel<7> = load("iiwa14_class.urdf");
    let mut d = ChainData::new();
    let n = allocations_in(|| {
        for k in 0..500 {
            let t = k as f64 * 0.01;
            let q = Vector::<7>::from_fn(|i, _| (t + i as f64).sin());
            let v = Vector::<7>::from_fn(|i, _| (2.0 * t - i as f64).cos());
            black_box(chain::rnea(&m, &mut d, &q, &v, &v));
            black_box(chain::gravity(&m, &mut d, &q));
            black_box(chain::nonlinear_effects(&m, &mut d, &q, &v));
            black_box(chain::crba(&m, &mut d, &q));
            black_box(chain::coriolis_matrix(&m, &mut d, &q, &v));
            black_box(chain::aba(&m, &mut d, &q, &v, &v));
            chain::forward_kinematics(&m, &mut d, &q);
            black_box(chain::tool_placement(&m, &mut d, &q));
            black_box(chain::tool_jacobian(&m, &mut d, &q));
        }
    });
    assert_eq!(n, 0, "a chain algorithm allocates");

    let arm: ChainModel<6> = load("mh24_class.urdf");
    let kp = Vector::<6>::from_column_slice(&[2000.0, 2000.0, 1000.0, 100.0, 100.0, 30.0]);
    let kd = Vector::<6>::from_column_slice(&[200.0, 200.0, 100.0, 5.0, 5.0, 1.0]);
    let pd = Pd::new(kp, kd, Some(arm)).unwrap();
    let plant = Plant::with_load_disturbance(arm, arm.friction(), JointSignals::zero());
    let mut x = State { q: Vector::<6>::from_element(0.1), dq: Vector::<6>::zeros() };
    let n = allocations_in(|| {
        for k in 0..500 {
            let t = k as f64 * 1e-3;
            let y = Sample {
                t,
                q: x.q,
                dq: x.dq,
                q_ref: Vector::zeros(),
                dq_ref: Vector::zeros(),
                ddq_ref: Vector::zeros(),
                q_ref_ahead: None,
            };
            let u = pd.update(&mut (), black_box(&y));
            x = plant.step_at(t, &x, &u, 1e-3);
        }
    });
    assert_eq!(n, 0, "PD on a chain or the chain plant's RK4 step allocates");
    assert!(x.q.iter().all(|v| v.is_finite()));
}

/// A URDF arm built from a scenario file (`scenarios/mh24_rasmc.toml`: RASMC on the 6-joint
/// chain, actuators with a dead zone and saturation): its controller + actuators + plant hot loop
/// allocates nothing, in f64 and with the controller in f32.
#[test]
fn urdf_scenario_hot_loop_does_not_allocate() {
    use dzlab_sim::Scenario;
    use dzlab_sim::scenario::{AnyBuilt, AnyController};
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/mh24_rasmc.toml");
    // f64, and the same controller in f32 (dzlab-core-f32 behind the f64 loop's adapter).
    for set in [vec![], vec!["controller.precision=\"f32\"".to_string()]] {
        let b = Scenario::load(&p, &set).unwrap().build_arm(&p.display().to_string()).unwrap();
        let AnyBuilt::Chain6(b) = b else { panic!("a 6-joint chain expected") };
        let n = match &b.controller {
            AnyController::Rasmc(ctrl) => loop_allocations(&b, ctrl),
            AnyController::Single(ctrl) if !set.is_empty() => loop_allocations(&b, ctrl.as_ref()),
            _ => panic!("RASMC expected ({set:?})"),
        };
        assert_eq!(n, 0, "the URDF scenario's controller, actuators or plant allocate ({set:?})");
    }
}

/// Allocations of 500 samples of `ctrl` + actuators + plant on the built URDF scenario.
fn loop_allocations<C: dzlab_core::control::Controller<6>>(
    b: &dzlab_sim::scenario::ArmBuilt<6, dzlab_core::dynamics::chain::ChainModel<6>>,
    ctrl: &C,
) -> u64 {
    let samples: Vec<_> = (0..500).map(|k| b.reference.sample(k, b.sim.control_period)).collect();
    let mut st = ctrl.initial_state();
    let mut x = b.x0;
    let h = b.sim.control_period / b.sim.substeps as f64;
    let n = allocations_in(|| {
        for (k, (q_ref, dq_ref, ddq_ref)) in samples.iter().enumerate() {
            let t = k as f64 * b.sim.control_period;
            let y =
                Sample { t, q: x.q, dq: x.dq, q_ref: *q_ref, dq_ref: *dq_ref, ddq_ref: *ddq_ref, q_ref_ahead: None };
            let u = ctrl.update(&mut st, black_box(&y));
            let tau = Vector::<6>::from_fn(|j, _| b.actuators[j].output(u[j]));
            for i in 0..b.sim.substeps {
                x = b.plant.step_at(t + i as f64 * h, &x, &tau, h);
            }
        }
    });
    assert!(x.q.iter().chain(x.dq.iter()).all(|v| v.is_finite()));
    n
}

/// The reduced dynamics of a chain with a mimic joint (example-robot-data's Panda: 9 joints, 8
/// coordinates) allocate nothing once their workspace is built: CRBA, RNEA, bias, gravity and
/// the forward dynamics of `dynamics::chain::coupled`.
#[test]
fn coupled_chain_dynamics_do_not_allocate() {
    use dzlab_core::dynamics::chain::coupled;
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/urdf_corpus/panda.urdf");
    let opts = dzlab_sim::urdf::UrdfOptions { tip: Some("panda_hand_tcp".into()), ..Default::default() };
    let d = ChainDescription::from_urdf_file_with(&p, &opts).unwrap();
    let (m, c) = (d.model_dyn().unwrap(), d.coupling());
    assert_eq!((m.dof(), c.coordinates), (9, 8));
    let mut w = coupled::CoupledData::new(&c);
    let (mut q, mut v) = (vec![0.0; 8], vec![0.0; 8]);
    let n = allocations_in(|| {
        for k in 0..300 {
            let t = k as f64 * 0.01;
            for i in 0..8 {
                q[i] = (t + i as f64).sin() * 0.02;
                v[i] = (2.0 * t - i as f64).cos();
            }
            black_box(coupled::crba(&m, &c, &mut w, &q));
            black_box(coupled::rnea(&m, &c, &mut w, &q, &v, &v));
            black_box(coupled::bias(&m, &c, &mut w, &q, &v));
            black_box(coupled::gravity(&m, &c, &mut w, &q));
            black_box(coupled::aba(&m, &c, &mut w, &q, &v, &v));
        }
    });
    assert_eq!(n, 0, "the coupled chain's dynamics allocate");
    assert!(w.out.iter().all(|x| x.is_finite()));
}
