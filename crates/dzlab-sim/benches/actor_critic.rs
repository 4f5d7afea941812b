//! Criterion benches of study C (seed 002): the actor–critic controller step at the paper's sizes
//! (N_τ = 4096 nodes on 12 inputs, N_d = 1024 on 10; forward + critic and actor updates), its parts,
//! the kernels, the memory floor, and one simulated second.
//!
//! - `ac_step/corners_factorised`: whole `update`, corner layout using its factorisation;
//! - `ac_step/general_{auto,avx512,avx2,portable}`: whole `update`, direct evaluation of every
//!   centre (what any non-corner layout costs), kernel chosen at run time or forced;
//! - `actor_layer/general_auto`: the actor layer alone (basis + forward + update);
//! - `exp_vec_4096`: 4096 vectorised exponentials; `centre_read_4096x12`: summing the 4096 × 12
//!   centre table (the L2-read floor of a general layout);
//! - `sim_1s/{corners,general}`: one simulated second of the paper's run at T = 10 ms (100 steps,
//!   RK4 sub-steps, trace recording).
//!
//! Run with `cargo bench -p dzlab-sim --bench actor_critic`.

#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use dzlab_core::control::{ActorCritic, Controller, Sample};
use dzlab_core::dynamics::TwoLinkInertial;
use dzlab_core::estimator::gaussian::exp_vec;
use dzlab_core::estimator::{GaussianLayer, Kernel};
use dzlab_sim::Scenario;
use dzlab_sim::scenario::{AnyBuilt, AnyController};
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

fn scenario(set: &[String]) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ac_actor_critic_small.toml");
    Scenario::load(&path, set).unwrap_or_else(|e| panic!("{e}"))
}

fn controller(general: bool) -> ActorCritic<2, TwoLinkInertial> {
    let sc = scenario(&[]);
    let AnyBuilt::TwoLinkInertial(b) = sc.build_arm("bench").unwrap() else { unreachable!() };
    match b.controller {
        AnyController::ActorCritic(c) => {
            let mut c = *c;
            if general {
                c.actor = c.actor.with_factorisation(false);
                c.critic = c.critic.with_factorisation(false);
            }
            c
        }
        _ => unreachable!(),
    }
}

fn samples() -> Vec<Sample<2>> {
    (0..64)
        .map(|k| {
            let t = k as f64 * 0.01;
            let q = dzlab_core::Vector::<2>::new(0.8 + 0.3 * (3.0 * t).sin(), 1.2 + 0.2 * (2.0 * t).cos());
            Sample { t, q, dq: q * 0.5, q_ref: q * 1.1, dq_ref: q * 0.1, ddq_ref: q * 0.0, q_ref_ahead: None }
        })
        .collect()
}

fn bench_step(c: &mut Criterion, name: &str, ac: &ActorCritic<2, TwoLinkInertial>) {
    let ys = samples();
    let mut st = ac.initial_state();
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % ys.len();
            black_box(ac.update(&mut st, black_box(&ys[k])))
        })
    });
}

fn benches(c: &mut Criterion) {
    println!("detected kernel: {:?}", Kernel::detect());
    bench_step(c, "ac_step/corners_factorised", &controller(false));
    let general = controller(true);
    bench_step(c, "ac_step/general_auto", &general);
    for (k, n) in [(Kernel::Avx512, "avx512"), (Kernel::Avx2, "avx2"), (Kernel::Portable, "portable")] {
        if !k.available() {
            continue;
        }
        let mut g = general.clone();
        g.actor = g.actor.with_kernel(k).unwrap();
        g.critic = g.critic.with_kernel(k).unwrap();
        bench_step(c, &format!("ac_step/general_{n}"), &g);
    }
    let layer: &GaussianLayer = &general.actor;
    let z: Vec<f64> = (0..12).map(|i| 0.1 * i as f64 - 0.5).collect();
    let (mut s, mut w, mut out) = (vec![0.0; 4096], vec![0.0; 2 * 4096], [0.0; 2]);
    c.bench_function("actor_layer/general_auto", |b| {
        b.iter(|| {
            layer.eval(black_box(&z), &mut s);
            layer.forward(&w, &s, &mut out);
            layer.update(&mut w, &s, 1e-4, black_box(&[1e-3, -1e-3]));
            black_box(out)
        })
    });
    let xs: Vec<f64> = (0..4096).map(|i| -(i as f64) * 0.003).collect();
    let mut ys = vec![0.0; 4096];
    c.bench_function("exp_vec_4096", |b| {
        b.iter(|| {
            for (y, x) in ys.iter_mut().zip(black_box(&xs)) {
                *y = exp_vec(*x);
            }
            black_box(ys[17])
        })
    });
    let table: Vec<f64> = (0..4096 * 12).map(|i| (i % 7) as f64).collect();
    c.bench_function("centre_read_4096x12", |b| {
        b.iter(|| {
            let mut acc = [0.0f64; 8];
            for ch in black_box(&table).chunks_exact(8) {
                for j in 0..8 {
                    acc[j] += ch[j];
                }
            }
            black_box(acc.iter().sum::<f64>())
        })
    });
    for (name, set) in [
        ("sim_1s/corners", vec!["duration=1.0".to_string()]),
        (
            "sim_1s/general",
            vec![
                "duration=1.0".to_string(),
                "controller.actor.factorised=false".into(),
                "controller.critic.factorised=false".into(),
            ],
        ),
    ] {
        let b1 = scenario(&set).build_arm("bench").unwrap();
        c.bench_function(name, |b| b.iter(|| black_box(b1.run().trace.len())));
    }
}

criterion_group! {
    name = group;
    config = Criterion::default().warm_up_time(Duration::from_millis(300)).measurement_time(Duration::from_secs(2)).sample_size(30);
    targets = benches
}
criterion_main!(group);
