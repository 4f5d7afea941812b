//! Criterion benches of study B (seed 001).
//!
//! - `teleop_stage2_20s_200hz`: one whole stage-2 run of `scenarios/teleop_stage2.toml` (both
//!   arms, 20 s at 200 Hz, one RK4 step per period, operator, 5 ms delay line, IDZ on, encoder
//!   quantisation, trace recording); `…_rk4_1ms` the same with a 1-ms plant step (5 RK4 steps per
//!   period);
//! - `teleop_stage1_30s_200hz`: one whole stage-1 run (both arms, 30 s, 8 RLS estimators);
//! - `teleop_side_update`: one side's per-sample control (locked/shape SMC, acceleration
//!   feedback (19), drive command through the IDZ) for both joints;
//! - `rls_update_window`: one windowed dead-zone RLS update;
//! - `differentiator_push_aligned`: one encoder read, push and centred window of two joints.
//!
//! Run with `cargo bench -p dzlab-sim --bench teleop`.

#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use dzlab_core::Vector;
use dzlab_core::actuator::DeadZone;
use dzlab_core::control::teleop::{Drive, PassivitySmc, Side, acceleration_feedback};
use dzlab_core::dynamics::{G1Form, TwoLinkArm};
use dzlab_core::estimator::{DeadZoneRls, Gate, Rls2};
use dzlab_core::sensor::{Differentiator, Encoder};
use dzlab_sim::teleop::{TeleopBuilt, TeleopScenario};
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

fn build(name: &str, set: &[&str]) -> TeleopBuilt {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    let o: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let sc = TeleopScenario::load(&path, &o).unwrap_or_else(|e| panic!("{e}"));
    sc.build(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn whole_runs(c: &mut Criterion) {
    for (name, set, id) in [
        ("teleop_stage2.toml", &[][..], "teleop_stage2_20s_200hz"),
        ("teleop_stage2.toml", &["timing.plant_step=0.001"][..], "teleop_stage2_20s_200hz_rk4_1ms"),
        ("teleop_stage1.toml", &[][..], "teleop_stage1_30s_200hz"),
    ] {
        let b = build(name, set);
        assert_eq!(b.run().termination.kind(), "completed", "{id}");
        c.bench_function(id, |bch| bch.iter(|| black_box(black_box(&b).run())));
    }
}

fn steps(c: &mut Criterion) {
    let arm = TwoLinkArm::new(0.6, 0.25, 0.25, 0.2, 0.0, G1Form::Standard).unwrap();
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
    let dz =
        [DeadZone::linear(13.8, -15.25, 0.841, 0.842).unwrap(), DeadZone::linear(13.1, -5.7, 0.81, 0.601).unwrap()];
    let drive = Drive::new(0.015, 100.0).unwrap();
    let mut st = smc.initial_state();
    let (q, dq, ddq) = (Vector::<2>::new(0.3, 0.9), Vector::<2>::new(0.5, -0.2), Vector::<2>::new(1.0, 3.0));
    let (oq, odq) = (Vector::<2>::new(0.31, 0.88), Vector::<2>::new(0.45, -0.1));
    c.bench_function("teleop_side_update", |bch| {
        bch.iter(|| {
            let out =
                smc.side_update(Side::Master, &mut st, black_box(&q), black_box(&dq), black_box(&oq), black_box(&odq));
            let tau = out.tau1 + acceleration_feedback(&arm, &smc.mc_master, &q, &dq, black_box(&ddq));
            black_box([drive.command(tau[0], Some(&dz[0])), drive.command(tau[1], Some(&dz[1]))])
        })
    });
    let rls = DeadZoneRls {
        rls: Rls2::new(0.999).unwrap(),
        gate: Gate::Gated { min_speed: 0.05 },
        theta0: [1.0, 25.0],
        p0: 100.0,
    };
    let mut rs = rls.initial_state();
    let mut k = 0u32;
    c.bench_function("rls_update_window", |bch| {
        bch.iter(|| {
            k = k.wrapping_add(1);
            let u = if k.is_multiple_of(2) { 40.0 + (k % 17) as f64 } else { -40.0 - (k % 13) as f64 };
            black_box(rls.update_window(&mut rs, black_box(u), u - 1.0, u + 1.0, 0.84 * u - 11.6, 0.3, 1.0))
        })
    });
    let enc = Encoder::new(5000, true);
    let mut d = Differentiator::<2>::new(0.005, 6);
    let mut n = 0usize;
    c.bench_function("differentiator_push_aligned", |bch| {
        bch.iter(|| {
            n += 1;
            let t = n as f64 * 0.005;
            d.push_angle(Vector::<2>::new(enc.measure(t.sin()), enc.measure(t.cos())));
            d.set_command(Vector::<2>::new(30.0, -20.0));
            black_box(d.aligned(n))
        })
    });
}

fn config() -> Criterion {
    Criterion::default().sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1))
}

criterion_group! {
    name = benches;
    config = config();
    targets = whole_runs, steps
}
criterion_main!(benches);
