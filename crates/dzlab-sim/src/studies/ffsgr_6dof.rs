//! # Study A, experiment: the 6-joint grinding pass (seed 000, Section 4.2)
//!
//! The paper's experiment ran on a Yaskawa MH-24 at 100 Hz: a straight 300-mm grinding pass in
//! 5 s, with a limiter on the output of joint 1's controller (upper limit 0.8, lower −2) standing
//! in for the dead zone; it reports joint 4's steady-state peak error falling from 1.21 to 0.96 rad
//! (−21 %) with compensation, and the dead zone identified with a steady-state peak error of 0.08.
//!
//! Here: three ordinary scenario files, `scenarios/ffsgr6_pd.toml`, `ffsgr6_smc.toml` and
//! `ffsgr6_rasmc.toml` (the MH-24-class arm of `models/mh24_class.urdf` as a chain, a
//! `cartesian_line` reference: a straight 300-mm line along the base `y` axis with the tool held
//! vertical, joint references by damped-least-squares differential IK at 1 kHz, control at 100 Hz
//! through a zero-order hold, RK4 at 1 ms, and on joint 1 an asymmetric dead zone with the paper's
//! limits read in units of `torque_unit` N·m), loaded through [`Scenario`] and run by the engine
//! ([`crate::scenario::AnyBuilt::run`]). Every value of the study is in those files; the paper's
//! own numbers used by the claims are the constants below.

use super::{Claim, StudyInputs};
use crate::metrics::RunMetrics;
use crate::scenario::{DeadZoneSpec, Scenario, ScenarioError};
use crate::simulator::RunOutput;
use serde_json::json;

/// Joints of the arm.
pub const J: usize = 6;

/// The study's scenario files, in run order (PD, SMC, RASMC).
pub const RUNS: [&str; 3] = ["ffsgr6_pd.toml", "ffsgr6_smc.toml", "ffsgr6_rasmc.toml"];

/// The paper's limiter on joint 1's controller output, `[upper, lower]` (paper command units).
pub const PAPER_DEAD_ZONE_LIMITS: [f64; 2] = [0.8, -2.0];

/// One run of the study.
#[derive(Debug, Clone)]
pub struct Run6 {
    /// `ffsgr6_pd`, `ffsgr6_smc` or `ffsgr6_rasmc`.
    pub name: String,
    /// The scenario (after overrides).
    pub scenario: Scenario,
    /// Trace and termination.
    pub output: RunOutput,
    /// Metrics.
    pub metrics: RunMetrics,
    /// The IK's largest Cartesian error \[m\].
    pub max_ik_error_m: f64,
}

/// The study's result.
#[derive(Debug, Clone)]
pub struct Study6 {
    /// PD, SMC, RASMC.
    pub runs: Vec<Run6>,
    /// Claims.
    pub claims: Vec<Claim>,
    /// IK accuracy \[m\].
    pub max_ik_error_m: f64,
    /// Joint-1 dead band `[d⁻, d⁺]` \[N·m\] (of the RASMC file's `actuator[0]`).
    pub dead_band_nm: [f64; 2],
    /// N·m per paper command unit: `d⁻ / −2` of joint 1's dead zone.
    pub torque_unit: f64,
}

/// Loads the study file `name` (from `inputs`: a folder or the built-in copies) with the user's
/// applicable `--set` and then the study's own `row` overrides, and runs it on the engine.
pub fn run_one(inputs: &StudyInputs, name: &str, row: &[String]) -> Result<Run6, ScenarioError> {
    super::not_interrupted()?;
    let f = inputs.read(name)?;
    let sc = Scenario::from_toml_str(&f.text, &f.file, &inputs.overrides(&f, row))?;
    let built = sc.build_arm(&f.file)?;
    let (output, metrics) = built.run_with_metrics(&sc.name);
    super::not_interrupted()?;
    let max_ik_error_m = built.ik_max_error_m().unwrap_or(0.0);
    Ok(Run6 { name: sc.name.clone(), scenario: sc, output, metrics, max_ik_error_m })
}

/// Joint 1's dead band `[d⁻, d⁺]` of a scenario, if it has one.
fn dead_band(sc: &Scenario) -> Option<[f64; 2]> {
    match sc.actuator.first()?.dead_zone {
        DeadZoneSpec::Asymmetric { d_plus, d_minus, .. } => Some([d_minus, d_plus]),
        DeadZoneSpec::None => None,
    }
}

/// Runs the study from the files [`RUNS`] of `inputs` (the three runs in parallel).
pub fn run(inputs: &StudyInputs) -> Result<Study6, ScenarioError> {
    let files = RUNS.iter().map(|n| inputs.read(n)).collect::<Result<Vec<_>, _>>()?;
    inputs.check_set("ffsgr-6dof", &files.iter().collect::<Vec<_>>())?;
    let runs: Vec<Result<Run6, ScenarioError>> = std::thread::scope(|s| {
        let handles: Vec<_> = RUNS[..2].iter().map(|n| s.spawn(move || run_one(inputs, n, &[]))).collect();
        let last = run_one(inputs, RUNS[2], &[]);
        let mut v: Vec<_> = handles.into_iter().map(|h| h.join().expect("run panicked")).collect();
        v.push(last);
        v
    });
    let runs: Vec<Run6> = runs.into_iter().collect::<Result<_, _>>()?;
    let file = files[2].file.clone();
    let dead_band_nm = dead_band(&runs[2].scenario).ok_or_else(|| ScenarioError::Invalid {
        file,
        field: "actuator[0].dead_zone".into(),
        value: "none".into(),
        allowed: "an asymmetric dead zone on joint 1 (the paper's limiter)".into(),
    })?;
    let torque_unit = dead_band_nm[0] / PAPER_DEAD_ZONE_LIMITS[1];
    let claims = claims(&runs, torque_unit);
    let max_ik_error_m = runs[2].max_ik_error_m;
    Ok(Study6 { runs, claims, max_ik_error_m, dead_band_nm, torque_unit })
}

/// Peak |D̂ − D| on joint 1 in the steady-state window, in paper units.
fn dz_peak_error(r: &Run6, torque_unit: f64) -> Option<f64> {
    let tr = &r.output.trace;
    let (t, a, b) = (tr.column("t"), tr.column("dz_hat_1"), tr.column("tau_1"));
    if a.is_empty() {
        return None;
    }
    let from = r.scenario.metrics.steady_state_start * t.last().copied().unwrap_or(0.0);
    let peak = (0..t.len()).filter(|&k| t[k] >= from).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max);
    Some(peak / torque_unit)
}

/// The paper's claims of Section 4.2.
pub fn claims(runs: &[Run6], torque_unit: f64) -> Vec<Claim> {
    let (pd, smc, ras) = (&runs[0].metrics, &runs[1].metrics, &runs[2].metrics);
    let ss = |m: &RunMetrics, j: usize| m.joints[j].steady_state_max_abs_error;
    let (e_smc, e_ras) = (ss(smc, 3), ss(ras, 3));
    let red = 1.0 - e_ras / e_smc;
    let mut c = vec![Claim {
        id: "joint4_steady_state_error_reduction".into(),
        claim: "with dead-zone compensation joint 4's steady-state peak error falls from 1.21 to 0.96 rad (−21 %) (Section 4.2)".into(),
        paper: json!({"without": 1.21, "with": 0.96, "reduction": 0.21}),
        ours: json!({"without (SMC)": e_smc, "with (RASMC)": e_ras, "reduction": red}),
        criterion: "RASMC's joint-4 steady-state max |e| at least 10 % below SMC's (the absolute values are hardware errors and are not compared)".into(),
        holds: red >= 0.10,
    }];
    let red1 = 1.0 - ss(ras, 0) / ss(smc, 0);
    c.push(Claim {
        id: "joint1_steady_state_error_reduction".into(),
        claim: "compensation improves steady-state accuracy on the joint with the dead zone, and the same holds on the other joints (Section 4.2)".into(),
        paper: json!("smaller steady-state error with compensation on all joints"),
        ours: json!({
            "per_joint_smc": (0..J).map(|j| ss(smc, j)).collect::<Vec<_>>(),
            "per_joint_rasmc": (0..J).map(|j| ss(ras, j)).collect::<Vec<_>>(),
            "joint1_reduction": red1,
        }),
        criterion: "RASMC's steady-state max |e| below SMC's on joint 1 and not above it (×1.05) on joints 2–6".into(),
        holds: red1 > 0.0 && (1..J).all(|j| ss(ras, j) <= 1.05 * ss(smc, j)),
    });
    let all_done = [pd, smc, ras].iter().all(|m| m.termination == "completed");
    c.push(Claim {
        id: "all_joints_stable".into(),
        claim: "all six joints are stable under the controller (Fig. 13)".into(),
        paper: json!("stable"),
        ours: json!({"pd": pd.termination, "smc": smc.termination, "rasmc": ras.termination}),
        criterion: {
            // The divergence limits of each run (the files state them; one sentence when equal).
            let lim: Vec<(f64, f64, f64)> = runs
                .iter()
                .map(|r| (r.scenario.duration, r.scenario.limits.max_abs_q, r.scenario.limits.max_abs_dq))
                .collect();
            let one = |(d, q, dq): (f64, f64, f64)| format!("its {d} s with |q_j| <= {q} rad and |dq_j| <= {dq} rad/s");
            if lim.windows(2).all(|w| w[0] == w[1]) {
                format!("every run (PD, SMC, RASMC) completes {} on every joint (no divergence)", one(lim[0]))
            } else {
                let each: Vec<String> =
                    runs.iter().zip(&lim).map(|(r, l)| format!("{}: {}", r.name, one(*l))).collect();
                format!("every run completes without divergence ({})", each.join("; "))
            }
        },
        holds: all_done,
    });
    let dz = dz_peak_error(&runs[2], torque_unit);
    c.push(Claim {
        id: "dead_zone_identified_joint1".into(),
        claim: "in steady state the RBF networks identify joint 1's dead zone; peak |error| 0.08 (Fig. 12)".into(),
        paper: json!(0.08),
        ours: json!(dz),
        criterion: format!(
            "steady-state peak |D^ − D| on joint 1, in paper units ({} N·m each), ≤ 0.08 × 1.25",
            torque_unit
        ),
        holds: dz.is_some_and(|e| e <= 0.1),
    });
    c
}

/// The report's JSON (without wall time), for `report.json`.
pub fn report_json(s: &Study6) -> serde_json::Value {
    let metrics: Vec<&RunMetrics> = s.runs.iter().map(|r| &r.metrics).collect();
    let held = s.claims.iter().filter(|c| c.holds).count();
    json!({
        "study": "ffsgr-6dof",
        "paper": "seed 000: A Robust Adaptive Trajectory Tracking Algorithm Using SMC and Machine Learning for FFSGRs with Actuator Dead Zones, Section 4.2 (experiment)",
        "scenarios": s.runs.iter().map(|r| json!({"file": format!("scenarios/{}.toml", r.name), "scenario": r.scenario})).collect::<Vec<_>>(),
        "torque_unit_nm": s.torque_unit,
        "joint1_dead_band_nm": s.dead_band_nm,
        "ik_max_cartesian_error_m": s.max_ik_error_m,
        "runs": metrics,
        "steady_state_error_table": steady_state_table(s),
        "claims": s.claims,
        "claims_held": format!("{held} of {}", s.claims.len()),
        "notes": [
            "Simulation of an MH-24-class arm (models/mh24_class.urdf, numbers sourced and assumed as stated there), not the paper's hardware: the paper's errors (around 1 rad on joint 4) are not reproducible in size and only their direction is checked.",
            "The paper's limiter (upper 0.8, lower -2) is modelled as an asymmetric dead zone on joint 1 with breakpoints 0.8 and -2 times torque_unit N·m, as the paper says it stands in for one.",
            "Joint references come from the Cartesian line by damped-least-squares differential IK at 1 kHz; the controllers see them at 100 Hz.",
        ],
    })
}

/// Per-joint steady-state max |e| \[rad\] of every run.
pub fn steady_state_table(s: &Study6) -> serde_json::Value {
    json!(s.runs.iter().map(|r| json!({
        "run": r.name,
        "steady_state_max_abs_error": r.metrics.joints.iter().map(|j| j.steady_state_max_abs_error).collect::<Vec<_>>(),
    })).collect::<Vec<_>>())
}

#[cfg(test)]
mod tests {
    use super::RUNS;
    use crate::Scenario;
    use std::path::Path;

    #[test]
    fn committed_study_files_load_as_six_joint_chains() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        for name in RUNS {
            let p = dir.join(name);
            let b = Scenario::load(&p, &[]).unwrap().build_arm(&p.display().to_string()).unwrap();
            assert_eq!(b.joints(), 6, "{name}");
            assert_eq!(b.sim().control_period, 0.01);
            assert_eq!(b.sim().max_abs_q, 100.0);
        }
    }

    #[test]
    fn bad_study_files_name_the_field() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ffsgr6_rasmc.toml");
        let e = Scenario::load(&p, &["masss=1.0".into()]).unwrap_err().to_string();
        assert!(e.contains("unknown field") && e.contains("masss") && !e.contains('\n'), "{e}");
        let e = Scenario::load(&p, &["timing.plant_step=0.003".into()]).unwrap_err().to_string();
        assert!(e.contains("`timing.plant_step`") && e.contains("divisor"), "{e}");
        let e = Scenario::load(&p, &["reference.ik_step=0.003".into()]).unwrap_err().to_string();
        assert!(e.contains("`reference.ik_step`") && e.contains("divisor"), "{e}");
        let e = Scenario::load(&p, &["controller.estimator.w_d0=[5.0, 0.0]".into()]).unwrap_err().to_string();
        assert!(e.contains("`controller.estimator.w_d0`") && e.contains("exactly 6"), "{e}");
    }
}
