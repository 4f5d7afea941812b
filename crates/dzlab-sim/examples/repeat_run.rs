//! Runs a scenario `n` times (for instruction counting with `valgrind --tool=callgrind`, whose
//! counts are repeatable on a shared machine where wall-clock benchmarks are noisy).
//!
//! `cargo run --release -p dzlab-sim --example repeat_run -- scenarios/ffsgr_rasmc.toml 3`
//!
//! Also prints the fastest run's wall time (the best of `n`: the cost of a run that no other
//! process interrupted, useful beside criterion's mean on a shared machine).
use dzlab_sim::Scenario;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "scenarios/ffsgr_rasmc.toml".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let built = Scenario::load(path.as_ref(), &[]).and_then(|s| s.build(&path)).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let mut rows = 0;
    let mut best = f64::INFINITY;
    for _ in 0..n {
        let t0 = std::time::Instant::now();
        rows += std::hint::black_box(built.run()).trace.len();
        best = best.min(t0.elapsed().as_secs_f64());
    }
    println!("{rows} rows; best of {n} runs: {:.3} ms", best * 1e3);
}
