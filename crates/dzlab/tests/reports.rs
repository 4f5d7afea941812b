//! The built reports of the four studies (`dzlab reproduce ffsgr | ffsgr-6dof | actor-critic |
//! teleop`), each run once for the whole file:
//!
//! - every claim carries its criterion in words and numbers (issue 10);
//! - study C's report (what `cli_ac.rs` checked before: claims, contributions, sensitivity,
//!   plots, and the criteria of "bounded inputs" and "better than the robust baseline").

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");

/// The studies, as `dzlab reproduce` names them.
const STUDIES: [&str; 4] = ["ffsgr", "ffsgr-6dof", "actor-critic", "teleop"];

/// Study B's claims whose criterion has no number yet (teleop is another helper's: listed here so
/// that this test passes on the other studies and fails as soon as one of these gains a number —
/// then remove it from the list).
const TELEOP_WITHOUT_NUMBERS: [&str; 2] = ["error_grows_with_delay_op_joint2", "error_grows_with_delay_op_both"];

/// The output folder of every study, built once (the four commands run concurrently).
fn outputs() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("dzlab-reports-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        std::thread::scope(|s| {
            for study in STUDIES {
                let out = dir.join(study);
                s.spawn(move || {
                    let o = Command::new(BIN)
                        .args(["reproduce", study, "--out", out.to_str().unwrap(), "--quiet"])
                        .output()
                        .expect("run dzlab");
                    assert!(o.status.success(), "reproduce {study}: {}", String::from_utf8_lossy(&o.stderr));
                });
            }
        });
        dir
    })
}

/// Each study's `report.json`.
fn reports() -> &'static BTreeMap<&'static str, Value> {
    static R: OnceLock<BTreeMap<&'static str, Value>> = OnceLock::new();
    R.get_or_init(|| {
        let dir = outputs();
        STUDIES
            .iter()
            .map(|s| {
                let text = std::fs::read_to_string(dir.join(s).join("report.json")).expect("report.json");
                (*s, serde_json::from_str(&text).expect("report.json is JSON"))
            })
            .collect()
    })
}

#[test]
fn every_claim_states_its_criterion_in_words_and_numbers() {
    let mut without = Vec::new();
    for (study, r) in reports() {
        let claims = r["claims"].as_array().unwrap_or_else(|| panic!("{study}: claims"));
        assert!(!claims.is_empty(), "{study}");
        for c in claims {
            let id = c["id"].as_str().expect("claim id");
            let crit = c["criterion"].as_str().unwrap_or_else(|| panic!("{study} {id}: criterion"));
            // Words: a sentence, not a bare formula.
            assert!(
                crit.split_whitespace().filter(|w| w.chars().all(char::is_alphabetic)).count() >= 3,
                "{study} {id}: {crit}"
            );
            assert!(c["holds"].is_boolean(), "{study} {id}");
            if !crit.chars().any(|ch| ch.is_ascii_digit()) {
                without.push(format!("{study}/{id}"));
            }
        }
    }
    let pending: Vec<String> = TELEOP_WITHOUT_NUMBERS.iter().map(|id| format!("teleop/{id}")).collect();
    assert_eq!(without, pending, "criteria without a number (the teleop list is the known rest)");
}

#[test]
fn actor_critic_report_has_its_claims_contributions_and_plots() {
    let out = outputs().join("actor-critic");
    let r = &reports()["actor-critic"];
    assert_eq!(r["runs"].as_array().unwrap().len(), 6);
    assert_eq!(r["runs_1ms"]["runs"].as_array().unwrap().len(), 6);
    let claims = r["claims"].as_array().unwrap();
    assert!(claims.len() >= 7 && claims.iter().all(|c| c["holds"].is_boolean()));
    assert!(r["sensitivity"]["variants"].as_array().unwrap().len() >= 10);
    assert_eq!(r["network_contribution"].as_array().unwrap().len(), 4);
    assert!(r["verdict"].is_string());
    // "Bounded inputs" is judged against the robust baseline's torque bound and lists the bursts.
    let claim = |id: &str| claims.iter().find(|c| c["id"] == id).unwrap_or_else(|| panic!("claim {id}"));
    let b = claim("bounded_inputs");
    assert_eq!(b["ours"]["bound_nm"], serde_json::json!([50.0, 50.0]));
    assert!(b["criterion"].as_str().unwrap().contains("<= 50 N m"), "{}", b["criterion"]);
    let max = b["ours"]["max_abs_tau_small"].as_f64().unwrap();
    assert_eq!(b["holds"], max <= 50.0 && b["ours"]["max_abs_tau_large"].as_f64().unwrap() <= 50.0);
    let joints = &b["ours"]["bursts"][0]["joints"];
    let peak = joints[0]["max_abs_u_nm"].as_f64().unwrap().max(joints[1]["max_abs_u_nm"].as_f64().unwrap());
    assert_eq!(peak, max);
    assert!(joints[1]["samples_above_bound"].as_u64().unwrap() > 0);
    // "Better than the robust baseline" is made at both periods, the 10-ms one reporting how the
    // robust law sits at its bounds.
    for d in ["small", "large"] {
        let (c10, c1) = (claim(&format!("better_than_robust_{d}")), claim(&format!("better_than_robust_{d}_1ms")));
        assert_eq!(c10["ours"]["holds_at_1ms"], c1["holds"]);
        let rc = &c10["ours"]["robust_command"];
        for j in 0..2 {
            let f = rc["fraction_of_samples_at_bound"][j].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&f));
            assert!(rc["chattering_nm_per_s"][j].as_f64().unwrap() > 0.0);
        }
        assert!(c1["criterion"].as_str().unwrap().contains("T = 1 ms"));
    }
    for f in
        ["ac_actor_critic_small/qhat.svg", "ac_actor_critic_large/weight_norms.svg", "compare_small/tracking_1.svg"]
    {
        assert!(out.join(f).exists(), "{f}");
    }
}
