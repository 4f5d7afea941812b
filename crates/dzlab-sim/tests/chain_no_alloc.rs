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
    let plant = Plant { model: arm, friction: arm.friction(), disturbance: JointSignals::zero() };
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
            x = plant.rk4_step(t, &x, &u, 1e-3);
        }
    });
    assert_eq!(n, 0, "PD on a chain or the chain plant's RK4 step allocates");
    assert!(x.q.iter().all(|v| v.is_finite()));
}
