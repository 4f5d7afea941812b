//! Criterion benches of the batched loop (issue 12, item 4): four draws of study A's RASMC
//! Monte Carlo (dead-zone breakpoints and slopes, payload; the draws of BENCHMARKS.md) run
//!
//! - `rasmc_20s_x4_single`: one by one, each a whole `Built::run_observed` (20 s at 1 kHz, RK4),
//!   metrics computed online as `dzlab montecarlo` does, no trace kept;
//! - `rasmc_20s_x4_batched`: together, `dzlab_sim::batch::run_batch_metrics` (what `montecarlo`
//!   runs: the same metrics, bit for bit, accumulated in the loop, structure-of-arrays);
//! - `rasmc_20s_x4_single_sim`, `rasmc_20s_x4_batched_sim`: the simulation alone (the single runs
//!   form their rows and nothing reads them; `run_batch` without observers forms none).
//!
//! Per RASMC sim-step and draw: the time divided by 4 × 20 000. Run with
//! `cargo bench -p dzlab-sim --bench batch`.

#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use dzlab_sim::Scenario;
use dzlab_sim::batch::{BATCH, run_batch, run_batch_metrics};
use dzlab_sim::metrics::OnlineMetrics;
use dzlab_sim::scenario::Built;
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

fn build(sets: &[&str]) -> Built {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ffsgr_rasmc.toml");
    let file = path.display().to_string();
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::load(&path, &sets).unwrap_or_else(|e| panic!("{e}")).build(&file).unwrap_or_else(|e| panic!("{e}"))
}

/// Four draws within the ±30 % ranges of the Monte Carlo study in BENCHMARKS.md.
fn draws() -> [Built; BATCH] {
    [
        build(&[]),
        build(&[
            "actuator[0].dead_zone.d_plus=16.1",
            "actuator[1].dead_zone.d_minus=-11.2",
            "actuator[0].dead_zone.slope_plus=0.73",
            "plant.m2=2.55",
        ]),
        build(&[
            "actuator[1].dead_zone.d_plus=9.4",
            "actuator[0].dead_zone.slope_minus=1.27",
            "actuator[1].dead_zone.slope_plus=1.18",
            "plant.m2=1.45",
        ]),
        build(&["actuator[0].dead_zone.d_minus=-18.9", "actuator[1].dead_zone.slope_minus=0.81", "plant.m2=2.2"]),
    ]
}

fn metrics(b: &Built) -> OnlineMetrics {
    OnlineMetrics::with_end(2, b.metrics, b.sim.periods as f64 * b.sim.control_period)
}

fn benches(c: &mut Criterion) {
    let lanes = draws();
    c.bench_function("rasmc_20s_x4_single", |bench| {
        bench.iter(|| {
            for b in &lanes {
                let mut m = metrics(b);
                black_box(b.run_observed(&mut [&mut m]));
                black_box(m.rows());
            }
        })
    });
    c.bench_function("rasmc_20s_x4_batched", |bench| {
        bench.iter(|| {
            let out = run_batch_metrics(lanes.each_ref(), &|| false).expect("the four draws share the batched loop");
            black_box(out.map(|(t, m)| (t, m.map(|m| m.rows()))));
        })
    });
}

fn benches_sim(c: &mut Criterion) {
    let lanes = draws();
    c.bench_function("rasmc_20s_x4_single_sim", |bench| {
        bench.iter(|| {
            for b in &lanes {
                black_box(b.run_observed(&mut []));
            }
        })
    });
    c.bench_function("rasmc_20s_x4_batched_sim", |bench| {
        bench.iter(|| {
            let t = run_batch(lanes.each_ref(), [&mut [], &mut [], &mut [], &mut []]);
            black_box(t.expect("the four draws share the batched loop"));
        })
    });
}

criterion_group! {
    name = batch;
    config = Criterion::default().measurement_time(Duration::from_secs(10)).sample_size(20).warm_up_time(Duration::from_secs(2));
    targets = benches, benches_sim
}
criterion_main!(batch);
