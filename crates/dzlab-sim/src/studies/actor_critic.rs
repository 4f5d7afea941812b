//! # Study C: discrete-time actor–critic RBF control (seed 002, Section 5)
//!
//! Runs the actor–critic (20), the discrete PD and the saturated robust baseline under the small
//! and the large disturbance at the paper's settings (T = 10 ms, 60 s); the same at T = 1 ms with
//! `k_d` scaled to keep `k_d T` (the continuous-time derivative gain; `k_p`, and the robust gains,
//! which act on `e` and `ė`, unchanged); measures what the networks contribute (actor–critic minus
//! PD, which is the actor–critic with its output forced to zero, bit for bit); checks the paper's
//! claims; runs the sampled-loop check; and re-runs the actor–critic with one choice changed at a
//! time (sensitivity). Nothing is tuned to make a claim hold.

use super::{Claim, ScenarioText, StudyInputs};
use crate::discrete_control::SampledLoopCheck;
use crate::metrics::RunMetrics;
use crate::scenario::{Scenario, ScenarioError};
use crate::simulator::RunOutput;
use rayon::prelude::*;
use serde::Serialize;
use serde_json::json;
use std::path::Path;

/// Scenario files of the study, in report order (file stem = run name).
pub const RUNS: [&str; 6] = [
    "ac_actor_critic_small",
    "ac_pd_small",
    "ac_robust_small",
    "ac_actor_critic_large",
    "ac_pd_large",
    "ac_robust_large",
];

/// Overrides that make the T = 1 ms variant of a run (`k_d` × 10 keeps `k_d T`).
pub fn one_ms_overrides(name: &str) -> Vec<String> {
    let mut o = vec!["timing.control_period=0.001".to_string(), "timing.plant_step=0.001".to_string()];
    if !name.contains("robust") {
        o.push("controller.discrete_pd.kd=[1200.0, 1200.0]".into());
    }
    o
}

/// A run of the study.
#[derive(Debug, Clone)]
pub struct AcStudyRun {
    /// Run name (scenario name, `_1ms` appended for the T = 1 ms variants).
    pub name: String,
    /// Scenario as run (after overrides).
    pub scenario: Scenario,
    /// Trace and termination.
    pub output: RunOutput,
    /// Metrics (the project's contract).
    pub metrics: RunMetrics,
    /// Sampled-loop check of the PD part (`None` for the robust controller).
    pub check: Option<SampledLoopCheck>,
}

/// What the networks contribute: actor–critic minus PD on the same plant, disturbance and period.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Contribution {
    /// Which pair.
    pub label: String,
    /// max over time and joints of |q_AC − q_PD| \[rad\].
    pub max_abs_dq_rad: f64,
    /// max |τ_AC − τ_PD| \[N·m\].
    pub max_abs_dtau: f64,
    /// max |τ̂_n| (the actor output itself) \[N·m\].
    pub max_abs_nn: f64,
    /// RMS error difference AC − PD per joint \[rad\] (negative = the networks help).
    pub rms_error_difference: Vec<f64>,
    /// Relative RMS error difference per joint, (AC − PD) / PD.
    pub rms_error_relative: Vec<f64>,
    /// Some joint's RMS error differs by ≥ 1 % (relative). A large `max_abs_dq_rad` alone is not
    /// counted: where the sampled PD loop is unstable, the response is chaotic and any perturbation,
    /// however small, moves the trajectory.
    pub measurable: bool,
}

/// One sensitivity variant of the actor–critic.
#[derive(Debug, Clone, Serialize)]
pub struct AcVariant {
    /// What changed.
    pub label: String,
    /// Disturbance (`small`, `large`).
    pub disturbance: String,
    /// `--set` assignments.
    pub overrides: Vec<String>,
    /// Termination kind.
    pub termination: String,
    /// RMS error per joint \[rad\].
    pub rms_error: Vec<f64>,
    /// Steady-state max |e| per joint \[rad\].
    pub steady_state_max_abs_error: Vec<f64>,
    /// The networks' contribution against the PD on the same plant and period.
    pub contribution: Contribution,
    /// Final ‖Ŵ_τ,j‖ and ‖Ŵ_d,j‖ per joint.
    pub final_weight_norms: serde_json::Value,
}

/// The whole study.
#[derive(Debug, Clone)]
pub struct AcStudy {
    /// The six runs at the paper's settings, in [`RUNS`] order.
    pub runs: Vec<AcStudyRun>,
    /// The same at T = 1 ms.
    pub runs_1ms: Vec<AcStudyRun>,
    /// Contributions: small/large at 10 ms and 1 ms.
    pub contributions: Vec<Contribution>,
    /// Claims.
    pub claims: Vec<Claim>,
    /// Sensitivity variants.
    pub sensitivity: Vec<AcVariant>,
}

fn run_one(
    inputs: &StudyInputs,
    file: &ScenarioText,
    name: String,
    overrides: &[String],
) -> Result<AcStudyRun, ScenarioError> {
    super::not_interrupted()?;
    let mut scenario = Scenario::from_toml_str(&file.text, &file.file, &inputs.overrides(file, overrides))?;
    scenario.name = name.clone();
    let built = scenario.build_arm(&file.file)?;
    let (output, metrics) = built.run_with_metrics(&name);
    super::not_interrupted()?;
    Ok(AcStudyRun { name, scenario, output, metrics, check: built.loop_check().copied() })
}

/// Column `name` of a run's trace.
pub fn col(r: &AcStudyRun, name: &str) -> Vec<f64> {
    r.output.trace.column(name)
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    if a.len() != b.len() {
        return f64::INFINITY;
    }
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// The networks' contribution: `ac` minus `pd` (same plant, disturbance, period).
pub fn contribution(label: &str, ac: &AcStudyRun, pd: &AcStudyRun) -> Contribution {
    let (mut dq, mut dtau, mut nn) = (0.0f64, 0.0f64, 0.0f64);
    let (mut diff, mut rel) = (Vec::new(), Vec::new());
    for j in 1..=2 {
        dq = dq.max(max_abs_diff(&col(ac, &format!("q_{j}")), &col(pd, &format!("q_{j}"))));
        dtau = dtau.max(max_abs_diff(&col(ac, &format!("tau_{j}")), &col(pd, &format!("tau_{j}"))));
        nn = col(ac, &format!("nn_{j}")).iter().fold(nn, |m, x| m.max(x.abs()));
        let (a, p) = (ac.metrics.joints[j - 1].rms_error, pd.metrics.joints[j - 1].rms_error);
        diff.push(a - p);
        rel.push((a - p) / p);
    }
    let measurable = rel.iter().any(|r| r.abs() >= 0.01);
    Contribution {
        label: label.into(),
        max_abs_dq_rad: dq,
        max_abs_dtau: dtau,
        max_abs_nn: nn,
        rms_error_difference: diff,
        rms_error_relative: rel,
        measurable,
    }
}

/// The sensitivity variants: `(label, actor–critic overrides, PD overrides when the plant or
/// period changes)`.
pub fn variants() -> Vec<(String, Vec<String>, Option<Vec<String>>)> {
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let mut v = Vec::new();
    for (f, gt, gd) in [("10", "0.001", "0.005"), ("100", "0.01", "0.05"), ("1000", "0.1", "0.5")] {
        v.push((
            format!("learning rates x{f} (gamma_tau = {gt}, gamma_d = {gd})"),
            s(&[&format!("controller.actor.gamma={gt}"), &format!("controller.critic.gamma={gd}")]),
            None,
        ));
    }
    v.push((
        "centres along the diagonal (direct evaluation)".into(),
        s(&[
            "controller.actor.layout=\"diagonal\"",
            "controller.critic.layout=\"diagonal\"",
            "controller.actor.factorised=false",
            "controller.critic.factorised=false",
        ]),
        None,
    ));
    v.push(("actor base W^k instead of W^(k-2)".into(), s(&["controller.learning.actor_base=\"current\""]), None));
    v.push((
        "learning rates x1000 and actor base W^k".into(),
        s(&["controller.actor.gamma=0.1", "controller.critic.gamma=0.5", "controller.learning.actor_base=\"current\""]),
        None,
    ));
    let eq10 = s(&["timing.integration=\"discrete_eq10\""]);
    v.push(("plant: the paper's discrete model (10)".into(), eq10.clone(), Some(eq10)));
    v
}

fn weight_norms(r: &AcStudyRun) -> serde_json::Value {
    let last = |n: &str| col(r, n).last().copied();
    json!({
        "actor": [last("wtau_norm_1"), last("wtau_norm_2")],
        "critic": [last("wd_norm_1"), last("wd_norm_2")],
    })
}

/// Runs the study from the scenario files in `dir`.
pub fn run(dir: &Path) -> Result<AcStudy, ScenarioError> {
    run_with(&StudyInputs::from_dir(dir))
}

/// Runs the study from `inputs` (a folder or the built-in files, and the user's `--set`: see
/// [`StudyInputs`]; the T = 1 ms and sensitivity runs apply their own overrides after the user's).
pub fn run_with(inputs: &StudyInputs) -> Result<AcStudy, ScenarioError> {
    let files: Vec<ScenarioText> = RUNS.iter().map(|n| inputs.read(&format!("{n}.toml"))).collect::<Result<_, _>>()?;
    inputs.check_set("actor-critic", &files.iter().collect::<Vec<_>>())?;
    let file = |stem: &str| &files[RUNS.iter().position(|n| *n == stem).expect("a run of the study")];
    // All runs are independent: one parallel batch.
    let mut jobs: Vec<(String, String, Vec<String>)> = Vec::new();
    for n in RUNS {
        jobs.push((n.into(), n.into(), vec![]));
    }
    for n in RUNS {
        jobs.push((n.into(), format!("{n}_1ms"), one_ms_overrides(n)));
    }
    let vars = variants();
    for dist in ["small", "large"] {
        for (i, (_, o, pd)) in vars.iter().enumerate() {
            jobs.push((format!("ac_actor_critic_{dist}"), format!("ac_actor_critic_{dist}_var{i}"), o.clone()));
            if let Some(p) = pd {
                jobs.push((format!("ac_pd_{dist}"), format!("ac_pd_{dist}_var{i}"), p.clone()));
            }
        }
    }
    let mut done: Vec<AcStudyRun> =
        jobs.into_par_iter().map(|(f, n, o)| run_one(inputs, file(&f), n, &o)).collect::<Result<_, _>>()?;
    let take = |done: &mut Vec<AcStudyRun>, name: &str| -> AcStudyRun {
        let i = done.iter().position(|r| r.name == name).expect("run exists");
        done.swap_remove(i)
    };
    let runs: Vec<AcStudyRun> = RUNS.iter().map(|n| take(&mut done, n)).collect();
    let runs_1ms: Vec<AcStudyRun> = RUNS.iter().map(|n| take(&mut done, &format!("{n}_1ms"))).collect();
    let contributions = vec![
        contribution("small disturbance, T = 10 ms", &runs[0], &runs[1]),
        contribution("large disturbance, T = 10 ms", &runs[3], &runs[4]),
        contribution("small disturbance, T = 1 ms (k_d = 1200)", &runs_1ms[0], &runs_1ms[1]),
        contribution("large disturbance, T = 1 ms (k_d = 1200)", &runs_1ms[3], &runs_1ms[4]),
    ];
    let mut sensitivity = Vec::new();
    for (d, dist) in ["small", "large"].iter().enumerate() {
        for (i, (label, o, pd)) in vars.iter().enumerate() {
            let r = take(&mut done, &format!("ac_actor_critic_{dist}_var{i}"));
            let base_pd = &runs[3 * d + 1];
            let pd_run = pd.as_ref().map(|_| take(&mut done, &format!("ac_pd_{dist}_var{i}")));
            let c = contribution(label, &r, pd_run.as_ref().unwrap_or(base_pd));
            sensitivity.push(AcVariant {
                label: label.clone(),
                disturbance: dist.to_string(),
                overrides: o.clone(),
                termination: r.metrics.termination.clone(),
                rms_error: r.metrics.joints.iter().map(|j| j.rms_error).collect(),
                steady_state_max_abs_error: r.metrics.joints.iter().map(|j| j.steady_state_max_abs_error).collect(),
                contribution: c,
                final_weight_norms: weight_norms(&r),
            });
        }
    }
    let claims = claims(&runs, &runs_1ms, &contributions);
    Ok(AcStudy { runs, runs_1ms, contributions, claims, sensitivity })
}

fn rms(m: &RunMetrics) -> Vec<f64> {
    m.joints.iter().map(|j| j.rms_error).collect()
}

/// max |x| over the steady-state window (`from` = start time).
fn max_after(r: &AcStudyRun, name: &str, from: f64) -> f64 {
    let t = col(r, "t");
    t.iter().zip(col(r, name)).filter(|(tk, _)| **tk >= from).map(|(_, x)| x.abs()).fold(0.0, f64::max)
}

/// Value of a column at the first sample with `t ≥ at`.
fn value_at(r: &AcStudyRun, name: &str, at: f64) -> f64 {
    let t = col(r, "t");
    let i = t.iter().position(|x| *x >= at - 1e-12).unwrap_or(t.len() - 1);
    col(r, name)[i]
}

/// The robust law's saturation level per joint \[N·m\] (`None` for another controller).
fn robust_bound(r: &AcStudyRun) -> Option<Vec<f64>> {
    r.scenario.controller.robust().map(|x| x.saturation.clone())
}

/// How the robust law's command sits at its bounds: per joint the fraction of samples with
/// `|u_j|` at its saturation level (within 1e-9 relative) and the chattering (Σ|Δu| / duration)
/// \[N·m/s\].
fn robust_at_bounds(r: &AcStudyRun) -> serde_json::Value {
    let bound = robust_bound(r).unwrap_or_default();
    let frac: Vec<f64> = (0..bound.len())
        .map(|j| {
            let u = col(r, &format!("u_{}", j + 1));
            let at = u.iter().filter(|x| x.abs() >= bound[j] * (1.0 - 1e-9)).count();
            at as f64 / u.len().max(1) as f64
        })
        .collect();
    json!({
        "saturation_nm": bound,
        "fraction_of_samples_at_bound": frac,
        "chattering_nm_per_s": r.metrics.joints.iter().map(|j| j.chattering).collect::<Vec<_>>(),
    })
}

/// The bursts of `|u|` above `bound` in a run: per joint the largest `|u|` and its time, the
/// samples above the bound (count, first and last time), and the RMS of `u` (the torque's scale).
fn bursts(r: &AcStudyRun, bound: f64) -> serde_json::Value {
    let t = col(r, "t");
    let joints: Vec<serde_json::Value> = (1..=r.metrics.joints.len())
        .map(|j| {
            let u = col(r, &format!("u_{j}"));
            let (imax, umax) =
                u.iter().enumerate().fold((0, 0.0f64), |m, (i, x)| if x.abs() > m.1 { (i, x.abs()) } else { m });
            let above: Vec<usize> = (0..u.len()).filter(|&i| u[i].abs() > bound).collect();
            let rms = (u.iter().map(|x| x * x).sum::<f64>() / u.len().max(1) as f64).sqrt();
            json!({
                "max_abs_u_nm": umax,
                "at_s": t.get(imax),
                "samples_above_bound": above.len(),
                "first_above_s": above.first().map(|&i| t[i]),
                "last_above_s": above.last().map(|&i| t[i]),
                "rms_u_nm": rms,
            })
        })
        .collect();
    json!({"run": r.name, "joints": joints})
}

/// The paper's claims, each with its criterion. `runs_1ms` are the same six runs at T = 1 ms
/// (the robust comparison is made at both periods).
pub fn claims(runs: &[AcStudyRun], runs_1ms: &[AcStudyRun], contributions: &[Contribution]) -> Vec<Claim> {
    let mut c = Vec::new();
    let better = |ac: &AcStudyRun, other: &AcStudyRun| {
        let (a, o) = (rms(&ac.metrics), rms(&other.metrics));
        // A margin of 1 %: below it the difference is of the size the chaotic (unstable
        // sampled-loop) response produces from any perturbation, not an improvement.
        let holds = ac.metrics.termination == "completed" && a.iter().zip(&o).all(|(x, y)| *x < 0.99 * y);
        let ours = json!({
            "rms_error_actor_critic": a,
            "rms_error_other": o,
            "relative_difference": a.iter().zip(&o).map(|(x, y)| (x - y) / y).collect::<Vec<_>>(),
            "other_termination": other.metrics.termination,
        });
        (ours, holds)
    };
    let rule = "actor-critic run completed and its RMS error is at least 1 % lower on both joints";
    for (d, dist) in ["small", "large"].iter().enumerate() {
        let (ac, pd, rb) = (&runs[3 * d], &runs[3 * d + 1], &runs[3 * d + 2]);
        let (ours, holds) = better(ac, pd);
        c.push(Claim {
            id: format!("better_than_pd_{dist}"),
            claim: format!(
                "the actor-critic tracks better than PD under the {dist} disturbance (Section 5.2, Figs. 1-2)"
            ),
            paper: json!("smaller tracking error"),
            ours,
            criterion: format!("{rule} (T = {} ms)", ac.scenario.timing.control_period * 1e3),
            holds,
        });
        // Against the robust law, at the paper's period and at 1 ms: at T = 10 ms the robust
        // law's command sits at its bounds (reported), at 1 ms it is not.
        let (ac1, rb1) = (&runs_1ms[3 * d], &runs_1ms[3 * d + 2]);
        let (mut ours, holds) = better(ac, rb);
        let (ours1, holds1) = better(ac1, rb1);
        ours["robust_command"] = robust_at_bounds(rb);
        ours["holds_at_1ms"] = json!(holds1);
        let (t10, t1) = (ac.scenario.timing.control_period * 1e3, ac1.scenario.timing.control_period * 1e3);
        c.push(Claim {
            id: format!("better_than_robust_{dist}"),
            claim: format!(
                "the actor-critic tracks better than the robust controller under the {dist} disturbance (Section 5.2, Figs. 1-2), at the paper's T = {t10} ms; better_than_robust_{dist}_1ms is the same at T = {t1} ms"
            ),
            paper: json!("smaller tracking error"),
            ours,
            criterion: format!(
                "{rule} (T = {t10} ms); ours.robust_command reports how often the robust law's command sits at its ±{} N m bounds (joint 1 / 2) and its chattering",
                robust_bound(rb).unwrap_or_default().iter().map(|b| b.to_string()).collect::<Vec<_>>().join(" / ")
            ),
            holds,
        });
        let mut ours1 = ours1;
        ours1["robust_command"] = robust_at_bounds(rb1);
        c.push(Claim {
            id: format!("better_than_robust_{dist}_1ms"),
            claim: format!(
                "the actor-critic tracks better than the robust controller under the {dist} disturbance at T = {t1} ms (k_d × 10, k_p and the robust gains unchanged)"
            ),
            paper: json!("smaller tracking error"),
            ours: ours1,
            criterion: format!("{rule} (T = {t1} ms)"),
            holds: holds1,
        });
    }
    let ac_runs = [&runs[0], &runs[3]];
    // "Bounded" against a bound with a meaning: the torque bound the study holds its robust
    // baseline to (the same disturbance's `controller.robust.saturation`; the actor-critic's own
    // actuators are unbounded, saturation = inf), a CHOICE above the large disturbance's peak.
    let bounds: Vec<f64> = [&runs[2], &runs[5]]
        .iter()
        .map(|r| robust_bound(r).unwrap_or_default().into_iter().fold(f64::INFINITY, f64::min))
        .collect();
    let max_u: Vec<f64> =
        ac_runs.iter().map(|r| (1..=2).map(|j| max_after(r, &format!("u_{j}"), 0.0)).fold(0.0, f64::max)).collect();
    let bounded = ac_runs.iter().all(|r| r.metrics.termination == "completed")
        && max_u.iter().zip(&bounds).all(|(u, b)| *u <= *b);
    let actuator: Vec<f64> = ac_runs[0].scenario.actuator.iter().map(|a| a.saturation).collect();
    c.push(Claim {
        id: "bounded_inputs".into(),
        claim: "the actor-critic's control inputs stay bounded under both disturbances (Figs. 3-4)".into(),
        paper: json!("bounded tau"),
        ours: json!({
            "max_abs_tau_small": max_u[0],
            "max_abs_tau_large": max_u[1],
            "bound_nm": bounds,
            "actuator_saturation_nm": actuator.iter().map(|x| if x.is_finite() { json!(x) } else { json!("inf") }).collect::<Vec<_>>(),
            "bursts": ac_runs.iter().zip(&bounds).map(|(r, b)| bursts(r, *b)).collect::<Vec<_>>(),
        }),
        criterion: format!(
            "both runs complete (no divergence) and max |tau| <= {} N m (small) / {} N m (large) on both joints: the torque bound the study holds the robust baseline to (controller.robust.saturation of ac_robust_small/large; the actor-critic's actuators have saturation = {:?}, no bound)",
            bounds[0], bounds[1], actuator
        ),
        holds: bounded,
    });
    let half = |r: &AcStudyRun| r.scenario.metrics.steady_state_start * r.scenario.duration;
    let qmax: Vec<f64> = ac_runs
        .iter()
        .map(|r| (1..=2).map(|j| max_after(r, &format!("qhat_{j}"), half(r))).fold(0.0, f64::max))
        .collect();
    c.push(Claim {
        id: "critic_near_zero".into(),
        claim: "the critic's strategic utility Q^ stays near zero (Figs. 5-6)".into(),
        paper: json!("Q^ ≈ 0"),
        ours: json!({"max_abs_qhat_second_half_small": qmax[0], "max_abs_qhat_second_half_large": qmax[1]}),
        criterion: "max |Q^| over the second half <= 0.01 on both joints and disturbances".into(),
        holds: qmax.iter().all(|q| *q <= 0.01),
    });
    let mut conv = Vec::new();
    let mut all = true;
    for r in ac_runs {
        let end = r.scenario.duration;
        for n in ["wtau_norm", "wd_norm"] {
            for j in 1..=2 {
                let name = format!("{n}_{j}");
                let (a, b) = (value_at(r, &name, end - 10.0), value_at(r, &name, end));
                let rel = if b > 0.0 { (b - a).abs() / b } else { 0.0 };
                all &= rel <= 0.05 && b.is_finite();
                conv.push(json!({"run": r.name, "norm": name, "at_50_s": a, "at_60_s": b, "relative_change": rel}));
            }
        }
    }
    c.push(Claim {
        id: "weight_norms_converge".into(),
        claim: "the critic and actor weight norms converge (Figs. 7-10)".into(),
        paper: json!("||W_d||, ||W_tau|| settle"),
        ours: json!(conv),
        criterion: "each norm changes by <= 5 % of its final value over the last 10 s (both runs)".into(),
        holds: all,
    });
    c.push(Claim {
        id: "networks_contribute".into(),
        claim: "the improvement comes from the networks (implicit in Section 5's comparison with PD)".into(),
        paper: json!("actor-critic differs from PD"),
        ours: json!(contributions[..2]),
        criterion: "the RMS error differs by >= 1 % (relative) on some joint, under both disturbances at T = 10 ms"
            .into(),
        holds: contributions[..2].iter().all(|x| x.measurable),
    });
    c
}
