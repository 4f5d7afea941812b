//! Runs a scenario file through the library API and prints its metrics.
//!
//! `cargo run --release -p dzlab-sim --example run_scenario -- scenarios/ffsgr_rasmc.toml [key=value ...]`
use dzlab_sim::Scenario;
use dzlab_sim::metrics::RunMetrics;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "scenarios/ffsgr_rasmc.toml".into());
    let overrides: Vec<String> = args.collect();
    let sc = match Scenario::load(path.as_ref(), &overrides) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let built = sc.build(&path).expect("validated on load");
    let out = built.run();
    let m = RunMetrics::compute(&sc.name, built.kind.as_str(), out.termination.kind(), &out.trace, 2, &built.metrics);
    println!("{}", serde_json::to_string_pretty(&m).unwrap());
    println!("{}", out.termination.describe());
}
