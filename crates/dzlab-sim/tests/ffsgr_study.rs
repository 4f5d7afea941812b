//! Integration test of study A (seed 000, Section 4.1): reproduces the four runs from the committed
//! scenario files and checks the qualitative results the study stands on.

use dzlab_sim::studies::ffsgr;
use std::path::Path;

fn study() -> ffsgr::Study {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    ffsgr::run(&dir).expect("study scenarios load")
}

#[test]
fn compensation_beats_its_ablation_and_smc_chatters_more() {
    let s = study();
    let names: Vec<&str> = s.runs.iter().map(|r| r.scenario.name.as_str()).collect();
    assert_eq!(names, ffsgr::RUNS);
    for r in &s.runs {
        assert_eq!(r.metrics.termination, "completed", "{}", r.scenario.name);
        assert_eq!(r.output.trace.len(), 20_001, "{}: one row per 1-ms sample over 20 s", r.scenario.name);
    }
    let ss = |i: usize| s.runs[i].metrics.joints.iter().map(|j| j.steady_state_max_abs_error).fold(0.0, f64::max);
    let (ablation, rasmc) = (ss(2), ss(3));
    // RASMC's steady-state error is well below that of the same law without its networks.
    assert!(rasmc * 3.0 < ablation, "RASMC {rasmc} vs ablation {ablation}");
    // The ablation's error is the dead band seen through the linear gain: about d+/(c Kg) = 13/180.
    assert!((ablation - 13.0 / 180.0).abs() < 0.04, "ablation {ablation}");
    // SMC with a switching gain that covers the dead zone chatters far more than RASMC.
    let chat = |i: usize| s.runs[i].metrics.joints.iter().map(|j| j.chattering).sum::<f64>();
    assert!(chat(1) > 5.0 * chat(3), "SMC {} vs RASMC {}", chat(1), chat(3));
    // ... and tracks tightly (that is what its large gain buys).
    assert!(ss(1) < 0.01, "SMC steady-state error {}", ss(1));
}

#[test]
fn report_has_every_claim_and_the_sensitivity_rows() {
    let s = study();
    let ids: Vec<&str> = s.claims.iter().map(|c| c.id.as_str()).collect();
    for id in [
        "convergence_joint1_pd",
        "convergence_joint1_smc",
        "convergence_joint1_rasmc",
        "steady_state_error_reduction",
        "smaller_switching_gain",
        "less_chattering",
        "dead_zone_identified",
    ] {
        assert!(ids.contains(&id), "missing claim {id}");
    }
    assert_eq!(s.sensitivity.len(), ffsgr::variants().len());
    // Exactly the rows that change nothing are flagged as the default.
    let defaults: Vec<&str> = s.sensitivity.iter().filter(|v| v.is_default).map(|v| v.label.as_str()).collect();
    assert_eq!(defaults.len(), 2, "{defaults:?}");
    // Zero initial weights are an equilibrium of eq. (25): RASMC then equals its ablation exactly.
    let zero = s.sensitivity.iter().find(|v| v.label.starts_with("initial weights zero")).unwrap();
    let abl = &s.runs[2].metrics.joints[0];
    assert_eq!(zero.joint1_steady_state_max_abs_error, abl.steady_state_max_abs_error);
}
