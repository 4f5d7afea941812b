//! Criterion benches of `dzlab fit`'s objective (issue 24) on the eight training logs of the
//! XL-330 pendulum (`data/xl330-pendulum/`), with the starting point of
//! `scenarios/servo/fit/xl330_m6_vi.toml` (M6 + measured supply + current limit, the richest kind):
//!
//! - `replay_mae_m6_vi_8logs_serial`: the eight closed-loop replays (9 600 steps of 5 ms), one
//!   thread, no allocation (`servo_replay::replay_mae`);
//! - `objective_m6_vi_8logs_rayon`: the same through `servo_fit::maes` (rayon over the logs);
//! - `fit_m6_vi_8logs_20gen`: a whole `servo_fit::fit` with 20 CMA-ES generations (λ = 12, plus the
//!   start point: 241 objective evaluations), no leave-one-out.
//!
//! Run with `cargo bench -p dzlab-sim --bench servo_fit`.

#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use dzlab_sim::servo_fit::{FitLog, fit, maes};
use dzlab_sim::servo_log::ServoLog;
use dzlab_sim::servo_scenario::ServoScenario;
use std::hint::black_box;
use std::time::Duration;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
const TRAIN: [&str; 8] =
    ["10h28m10", "10h28m24", "10h28m49", "10h29m04", "10h29m14", "10h29m29", "10h29m54", "10h30m10"];

fn benches(c: &mut Criterion) {
    let logs: Vec<FitLog> = TRAIN
        .iter()
        .map(|n| {
            let l = ServoLog::read(format!("{ROOT}/data/xl330-pendulum/2026-01-15_{n}.json")).unwrap();
            FitLog::new(*n, &l, 0.005)
        })
        .collect();
    let text = std::fs::read_to_string(format!("{ROOT}/scenarios/servo/fit/xl330_m6_vi.toml")).unwrap();
    let mut sc = ServoScenario::parse(&text).unwrap();
    let (model, _) = sc.build().unwrap();
    c.bench_function("replay_mae_m6_vi_8logs_serial", |b| {
        b.iter(|| black_box(logs.iter().map(|l| l.mae(black_box(&model))).sum::<f64>()))
    });
    c.bench_function("objective_m6_vi_8logs_rayon", |b| b.iter(|| black_box(maes(black_box(&sc), &logs).unwrap())));
    let f = sc.fit.as_mut().unwrap();
    f.generations = 20;
    f.leave_one_out_generations = 0;
    c.bench_function("fit_m6_vi_8logs_20gen", |b| b.iter(|| black_box(fit(black_box(&sc), &logs).unwrap().mean_mae)));
}

fn config() -> Criterion {
    Criterion::default().sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(5))
}

criterion_group! {
    name = servo_fit_benches;
    config = config();
    targets = benches
}
criterion_main!(servo_fit_benches);
