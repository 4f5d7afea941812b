//! Criterion bench of one whole run as the library (and so the Python package) makes it.
//!
//! `prepared_run_rasmc_20s`: `Prepared::clone().run()` of `scenarios/ffsgr_rasmc.toml` (20 s at
//! 1 kHz: build, the engine loop with the trace recorded, the metrics), the scenario loaded and
//! validated once outside the loop. This is exactly what `dzlab.Scenario.run()` calls with the
//! GIL released, so `timeit` of that Python call against this bench is the Python overhead
//! (BENCHMARKS.md). `cargo bench -p dzlab --bench run`.
//!
//! With `DZLAB_BENCH_RUNS=N` set, the binary instead runs the same call N times and exits (no
//! criterion): the driver for instruction counts (`valgrind --tool=callgrind`), whose difference
//! between two N is the instructions of one run.

#![allow(missing_docs)]

use criterion::{Criterion, criterion_group};
use std::hint::black_box;
use std::path::Path;

fn bench_run(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ffsgr_rasmc.toml");
    let file = path.display().to_string();
    let prepared = dzlab::any::prepare(&path, &[]).unwrap_or_else(|e| panic!("{e:#}"));
    c.bench_function("prepared_run_rasmc_20s", |b| {
        b.iter(|| black_box(prepared.clone().run(&file).unwrap_or_else(|e| panic!("{e:#}"))))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(50);
    targets = bench_run
}

fn main() {
    if let Some(n) = std::env::var("DZLAB_BENCH_RUNS").ok().and_then(|v| v.parse::<usize>().ok()) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ffsgr_rasmc.toml");
        let file = path.display().to_string();
        let prepared = dzlab::any::prepare(&path, &[]).unwrap_or_else(|e| panic!("{e:#}"));
        for _ in 0..n {
            black_box(prepared.clone().run(&file).unwrap_or_else(|e| panic!("{e:#}")));
        }
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
