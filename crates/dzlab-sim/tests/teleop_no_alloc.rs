//! Study B's per-sample code allocates nothing: the sensors (encoder, differentiator, delay
//! line), the windowed dead-zone RLS, the drive with its inverse dead zone, the passivity-based SMC
//! sides, the acceleration feedback (19), the interaction torque (50) and the encoder noise
//! (ChaCha12 + `rand_distr`'s normal), each called 1000 times,
//! perform zero heap allocations (counting global allocator, per thread).

use dzlab_core::Vector;
use dzlab_core::actuator::DeadZone;
use dzlab_core::control::teleop::{Drive, PassivitySmc, Side, acceleration_feedback, interaction_torque};
use dzlab_core::dynamics::{G1Form, TwoLinkArm};
use dzlab_core::estimator::{DeadZoneRls, Gate, Rls2};
use dzlab_core::sensor::{DelayLine, Differentiator, Encoder};
use std::hint::black_box;

mod counting_alloc;
use counting_alloc::allocations_in;

#[test]
fn teleop_per_sample_code_does_not_allocate() {
    assert!(allocations_in(|| drop(black_box(vec![1u8; 16]))) >= 1, "counting allocator is not active");
    let arm = TwoLinkArm::new(0.6, 0.25, 0.25, 0.2, 0.0, G1Form::Standard).unwrap();
    let enc = Encoder::new(5000, true);
    let mut diff = Differentiator::<2>::new(0.005, 6);
    let mut line = DelayLine::<[f64; 4], 64>::new(3, [0.0; 4]).unwrap();
    let rls = DeadZoneRls {
        rls: Rls2::new(0.999).unwrap(),
        gate: Gate::Evidence { min_speed: 0.05 },
        theta0: [1.0, 25.0],
        p0: 100.0,
    };
    let mut st = rls.initial_state();
    let dz = DeadZone::linear(13.8, -15.25, 0.841, 0.842).unwrap();
    let drive = Drive::new(0.015, 100.0).unwrap();
    let smc = PassivitySmc {
        alpha_lock: Vector::<2>::new(1.0, 1.0),
        alpha_shape: Vector::<2>::new(15.0, 15.0),
        n: 3.0,
        gamma_lock: 0.5,
        gamma_shape: 5.0,
        eps_lock: 0.5,
        eps_shape: 0.2,
        mc_master: Vector::<2>::new(0.03, 0.004),
        mc_slave: Vector::<2>::new(0.03, 0.004),
        period: 0.005,
    };
    let (mut sm, mut ss) = (smc.initial_state(), smc.initial_state());
    let mut noise = dzlab_sim::teleop::run::Noise::new(1);
    let n = allocations_in(|| {
        for k in 0..1000 {
            let t = k as f64 * 0.005;
            let (n1, n2) = (1e-4 * noise.normal(k % 2, 0), 1e-4 * noise.normal(k % 2, 1));
            let q = Vector::<2>::new(enc.measure((2.0 * t).sin() + n1), enc.measure(0.5 + (1.3 * t).cos() + n2));
            diff.push_angle(q);
            let (dq, ddq) = diff.backward();
            let recv = line.push([q[0], q[1], dq[0], dq[1]]);
            let (oq, odq) = (Vector::<2>::new(recv[0], recv[1]), Vector::<2>::new(recv[2], recv[3]));
            let m = smc.side_update(Side::Master, &mut sm, &q, &dq, &oq, &odq);
            let s = smc.side_update(Side::Slave, &mut ss, &oq, &odq, &q, &dq);
            let tau = m.tau1 + s.tau1 + acceleration_feedback(&arm, &smc.mc_master, &q, &dq, &ddq);
            let u =
                Vector::<2>::new(drive.command(tau[0] + 0.5 * (3.0 * t).sin(), Some(&dz)), drive.command(tau[1], None));
            diff.set_command(u);
            if let Some(a) = diff.aligned(k + 1) {
                black_box(rls.update_window(
                    &mut st,
                    a.u[0],
                    a.u_min[0],
                    a.u_max[0],
                    0.8 * a.u[0] - 11.0,
                    0.3,
                    a.dq[0],
                ));
                black_box(interaction_torque(&arm, &a.q, &a.dq, &a.ddq, 1, drive.torque(&dz, a.u[1])));
            }
            black_box(DeadZoneRls::converged(&st, 0.05));
            black_box(DeadZoneRls::confidence(&st));
        }
    });
    assert_eq!(n, 0, "teleop per-sample code allocates");
}
