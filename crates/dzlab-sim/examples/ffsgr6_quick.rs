//! Runs the 6-DOF grinding-pass study and prints its steady-state table and claims.
//! `cargo run --release -p dzlab-sim --example ffsgr6_quick`
use dzlab_sim::studies::{StudyInputs, ffsgr_6dof};

fn main() {
    let s = ffsgr_6dof::run(&StudyInputs::builtin()).unwrap_or_else(|e| panic!("{e}"));
    println!("IK max error {:.2e} m, dead band {:?} N m", s.max_ik_error_m, s.dead_band_nm);
    for r in &s.runs {
        let e: Vec<String> = r.metrics.joints.iter().map(|j| format!("{:.5}", j.steady_state_max_abs_error)).collect();
        let m: Vec<String> = r.metrics.joints.iter().map(|j| format!("{:.4}", j.max_abs_error)).collect();
        println!("{:<14} {:<10} ss {}  max {}", r.name, r.metrics.termination, e.join(" "), m.join(" "));
    }
    for c in &s.claims {
        println!("[{}] {}: {}", if c.holds { "holds" } else { "FAILS" }, c.id, c.ours);
    }
}
