//! Runs one study-C scenario and prints its metrics (development aid).
fn main() {
    let p = std::env::args().nth(1).expect("scenario path");
    let set: Vec<String> = std::env::args().skip(2).collect();
    let sc = dzlab_sim::Scenario::load(std::path::Path::new(&p), &set).unwrap_or_else(|e| panic!("{e}"));
    let b = sc.build_arm(&p).unwrap();
    println!("{:?}", b.loop_check());
    let t0 = std::time::Instant::now();
    let (out, m) = b.run_with_metrics(&sc.name);
    println!("{:.3} s  {}", t0.elapsed().as_secs_f64(), out.termination.describe());
    println!("{}", serde_json::to_string(&m).unwrap());
    let tr = &out.trace;
    for name in ["u_1", "u_2", "nn_1", "qhat_1", "wtau_norm_1", "wd_norm_1"] {
        if tr.index(name).is_some() {
            let c = tr.column(name);
            println!(
                "{name}: max|.| {:.4e} last {:.4e}",
                c.iter().fold(0.0f64, |a, b| a.max(b.abs())),
                c.last().unwrap()
            );
        }
    }
}
