//! A firmware-style control loop on the `no_std` core alone: build RASMC from the paper's values
//! (seed 000, eqs. 51–52), then call `update` once per sample with "measured" angles. On a
//! microcontroller the same calls run from the timer interrupt; only the I/O differs.
//!
//! `cargo run -p dzlab-core --example rasmc_loop`

use dzlab_core::Vector;
use dzlab_core::actuator::Friction;
use dzlab_core::control::{
    Controller, NominalModel, Rasmc, Sample, SlidingModeLaw, SlidingSurface, Switching, SwitchingSign,
};
use dzlab_core::dynamics::TwoLinkArm;
use dzlab_core::estimator::{DeadZoneNn, RbfLayer, SNorm, WcNorm, WidthConvention};

fn main() {
    let layer = RbfLayer::new(&[-50.0, -20.0, -10.0, 0.0, 10.0, 20.0, 40.0], &[100.0], WidthConvention::TwoBSquared)
        .expect("valid layer");
    let nn = DeadZoneNn {
        estimator: layer,
        compensator: layer,
        s_gain: 400.0,
        t_gain: 500.0,
        k1: 1e-4,
        k2: 1e-5,
        w_d0: 20.0,
        w_c0: 20.0,
    };
    let law = SlidingModeLaw {
        surface: SlidingSurface { c: Vector::<2>::new(6.0, 6.0) },
        kg: Vector::<2>::new(30.0, 30.0),
        ks: Vector::<2>::new(1.0, 1.0),
        switching: Switching::Sign,
        sign: SwitchingSign::Plus,
        nominal: NominalModel { model: TwoLinkArm::seed000(), friction: Friction::NONE },
    };
    let ctrl = Rasmc::new(law, [nn; 2], SNorm::Joint, WcNorm::Matrix, 1e-3).expect("valid gains");
    let mut state = ctrl.initial_state(); // lives in a `static` or on the stack on the target
    for k in 0..5 {
        let t = k as f64 * 1e-3;
        let w = 0.2 * core::f64::consts::PI;
        let y = Sample {
            t,
            q: Vector::<2>::new(0.0, 0.0), // from the encoders
            dq: Vector::<2>::new(0.0, 0.0),
            q_ref: Vector::<2>::new(2.0 * (w * t).sin(), (w * t).cos()),
            dq_ref: Vector::<2>::new(2.0 * w * (w * t).cos(), -w * (w * t).sin()),
            ddq_ref: Vector::<2>::new(-2.0 * w * w * (w * t).sin(), -w * w * (w * t).cos()),
            q_ref_ahead: None,
        };
        // Command first (the law and the compensators), written to the drives at once; then the
        // learning step of the same sample. `command` + `adapt` is exactly `update`.
        let u = ctrl.command(&mut state, &y); // to the drives
        ctrl.adapt(&mut state, &y);
        println!(
            "t = {t:.3} s  u_C = [{:8.3}, {:8.3}]  u_nn = [{:7.3}, {:7.3}]",
            u[0], u[1], state.u_nn[0], state.u_nn[1]
        );
    }
}
