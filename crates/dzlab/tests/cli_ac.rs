//! CLI tests of study C (seed 002): `dzlab run` on an `ac_*.toml` file writes the contract outputs
//! and warns about the sampled loop; bad input is one line naming file and field;
//! `dzlab reproduce actor-critic`'s report.json: `reports.rs`.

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

// `dzlab reproduce actor-critic`'s report is checked in `reports.rs` (built once there with the other
// studies' reports).
