//! CLI tests of study C (seed 002): `dzlab run` on an `ac_*.toml` file writes the contract outputs
//! and warns about the sampled loop; bad input is one line naming file and field;
//! `dzlab reproduce actor-critic` writes report.json with claims, contribution and sensitivity.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_dzlab");
const SCENARIOS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");

fn scenario(name: &str) -> PathBuf {
    Path::new(SCENARIOS).join(name)
}

fn temp(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    let d = std::env::temp_dir().join(format!("dzlab-cli-ac-{tag}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn dzlab(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("run dzlab")
}

#[test]
fn run_writes_contract_outputs_and_warns_about_the_sampled_loop() {
    let out = temp("run");
    let o = dzlab(&[
        "run",
        scenario("ac_actor_critic_small.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
        "--set",
        "duration=0.5",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("sampled PD loop outside its stability region") && err.contains("safe period"), "{err}");
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let header = trace.lines().next().unwrap();
    assert!(header.starts_with("t,q_1,dq_1,qref_1,u_1,tau_1,q_2,dq_2,qref_2,u_2,tau_2,"), "{header}");
    assert!(header.contains("qhat_1") && header.contains("wtau_norm_2"));
    assert_eq!(trace.lines().count(), 1 + 51);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["controller"], "actor_critic");
    assert!(out.join("scenario.resolved.toml").exists());
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn bad_input_is_one_line_naming_file_and_field() {
    let out = temp("bad");
    for (file, set, field) in [
        ("ac_actor_critic_small.toml", "controller.actor.nodes=1000", "controller.actor.nodes"),
        ("ac_actor_critic_small.toml", "controller.critic.width=0.0", "controller.critic.width"),
        ("ac_actor_critic_small.toml", "controller.actor.gamma=-1e-4", "controller.actor.gamma"),
        ("ac_robust_large.toml", "controller.robust.k12=[[1.0, 2.0, 3.0]]", "controller.robust.k12"),
    ] {
        let o = dzlab(&["run", scenario(file).to_str().unwrap(), "--out", out.to_str().unwrap(), "--set", set]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(field) && err.contains(file), "{err}");
    }
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn reproduce_actor_critic_writes_report_with_claims() {
    let out = temp("repro");
    let o = dzlab(&["reproduce", "actor-critic", "--out", out.to_str().unwrap(), "--scenarios", SCENARIOS]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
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
    let j2 = &b["ours"]["bursts"][0]["joints"][1];
    assert_eq!(
        j2["max_abs_u_nm"].as_f64().unwrap().max(b["ours"]["bursts"][0]["joints"][0]["max_abs_u_nm"].as_f64().unwrap()),
        max
    );
    assert!(j2["samples_above_bound"].as_u64().unwrap() > 0);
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
    let _ = std::fs::remove_dir_all(out);
}
