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

#[test]
fn claims_that_hinge_on_an_unstated_gain_carry_their_verdict_under_each_reading() {
    let s = study();
    let table = ffsgr::readings();
    assert_eq!(s.readings.len(), table.len());
    // The scenario file's own choice is a reading of each run with readings, and is its run.
    for run in ["ffsgr_pd", "ffsgr_smc"] {
        let own: Vec<&ffsgr::ReadingRun> = s.readings.iter().filter(|r| r.reading.run == run && r.is_default).collect();
        assert_eq!(own.len(), 1, "{run}");
        let i = ffsgr::RUNS.iter().position(|n| *n == run).unwrap();
        assert_eq!(own[0].metrics, s.runs[i].metrics, "{run}: the default reading is the default run");
        assert!(s.readings.iter().filter(|r| r.reading.run == run).count() >= 2, "{run}: another reading");
    }
    // The pure-PD readings switch gravity compensation off and raise the gains.
    for r in table.iter().filter(|r| r.id.starts_with("pd_pure")) {
        assert!(r.overrides.iter().any(|o| o == "controller.pd.gravity_compensation=false"), "{}", r.id);
    }
    // Every claim that uses PD or SMC lists each of their readings, the default one with the
    // claim's own verdict and value; the claims of the other runs list none.
    for c in &s.claims {
        let cr = s.claim_readings.iter().find(|x| x.claim == c.id);
        let uses_pd_or_smc = c.id.contains("_pd")
            || c.id.contains("_smc")
            || c.id.contains("order")
            || c.id == "smaller_switching_gain"
            || c.id == "less_chattering";
        assert_eq!(cr.is_some(), uses_pd_or_smc, "{}", c.id);
        let Some(cr) = cr else { continue };
        for v in &cr.readings {
            let r = table.iter().find(|r| r.id == v.reading).unwrap();
            if r.overrides.is_empty() {
                assert_eq!((v.holds, &v.ours), (c.holds, &c.ours), "{}: {}", c.id, v.reading);
            }
        }
    }
    // The verdicts are the runs': e.g. SMC's joint-1 convergence (paper 1.1 s ± 25 %) under K_s = 20.
    let ks20 = s.readings.iter().find(|r| r.reading.id == "smc_ks_20").unwrap();
    let t = ks20.metrics.joints[0].convergence_time_s;
    let cr = s.claim_readings.iter().find(|x| x.claim == "convergence_joint1_smc").unwrap();
    let v = cr.readings.iter().find(|v| v.reading == "smc_ks_20").unwrap();
    assert_eq!(v.ours, serde_json::json!(t));
    assert_eq!(v.holds, t.is_some_and(|t| (t - 1.1).abs() <= 0.25 * 1.1));
    assert!(cr.summary().contains("smc_ks") || cr.summary().contains("every reading"), "{}", cr.summary());
}
