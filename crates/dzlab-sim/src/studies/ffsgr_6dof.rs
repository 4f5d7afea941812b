//! # Study A, experiment: the 6-joint grinding pass (seed 000, Section 4.2)
//!
//! The paper's experiment ran on a Yaskawa MH-24 at 100 Hz: a straight 300-mm grinding pass in
//! 5 s, with a limiter on the output of joint 1's controller (upper limit 0.8, lower −2) standing
//! in for the dead zone; it reports joint 4's steady-state peak error falling from 1.21 to 0.96 rad
//! (−21 %) with compensation, and the dead zone identified with a steady-state peak error of 0.08.
//!
//! Here: the MH-24-class arm of `models/mh24_class.urdf` (a chain, see
//! [`dzlab_core::dynamics::chain`]), a straight 300-mm line along the base `y` axis with the tool
//! held vertical, joint references from the Cartesian line by damped-least-squares differential
//! IK (1 kHz), control at 100 Hz through a zero-order hold, the plant integrated by RK4 at 1 ms,
//! and on joint 1 an asymmetric dead zone with the paper's limits read in units of
//! [`Config::torque_unit`] N·m. PD, SMC and RASMC (networks on joint 1) run on the same plant.
//!
//! Every value of the study is a field of [`Config`], read from `scenarios/ffsgr6_study.toml`
//! (unknown keys are errors) and written back to `report.json`.

use super::Claim;
use crate::metrics::{MetricSettings, RunMetrics};
use crate::plant::{Plant, State};
use crate::signal::JointSignals;
use crate::simulator::{RunOutput, Termination, column_names};
use crate::trace::Trace;
use crate::urdf::ChainDescription;
use dzlab_core::actuator::{Actuator, DeadZone, Friction, Saturation};
use dzlab_core::control::{
    Controller, NominalModel, Pd, Rasmc, Sample, SlidingModeLaw, SlidingSurface, Smc, Switching, SwitchingSign,
};
use dzlab_core::dynamics::chain::spatial::V3;
use dzlab_core::dynamics::chain::{self, ChainData, ChainModel};
use dzlab_core::estimator::{DeadZoneNn, RbfLayer, SNorm, WidthConvention};
use dzlab_core::{Matrix, Vector};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;

/// Joints of the arm.
pub const J: usize = 6;

/// Everything the run depends on, as stated in `scenarios/ffsgr6_study.toml`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// URDF of the arm, relative to the repository root.
    pub urdf: String,
    /// Armature (reflected rotor inertia) per joint \[kg·m²\]: not in URDF; CHOICE of the order of
    /// a 1.5e-4 kg·m² motor behind a 1:120 gear on the big axes.
    pub armature: [f64; J],
    /// Paper's dead-zone limits (joint 1): upper 0.8, lower −2 (command units).
    pub dead_zone_limits: [f64; 2],
    /// N·m per paper command unit: CHOICE, 1 % of joint 1's effort limit (2500 N·m), so the dead
    /// band is [−50, 20] N·m.
    pub torque_unit: f64,
    /// Controller period \[s\] (paper: 100 Hz).
    pub control_period: f64,
    /// RK4 step of the plant \[s\].
    pub plant_step: f64,
    /// Rest before the pass \[s\].
    pub hold_before: f64,
    /// Pass duration \[s\] (paper: 5 s).
    pub pass_duration: f64,
    /// Rest after the pass \[s\].
    pub hold_after: f64,
    /// Pass length \[m\] (paper: 0.3 m) along `direction`.
    pub length: f64,
    /// Direction of the line in the base frame.
    pub direction: [f64; 3],
    /// Start configuration \[rad\] (tool vertical: q5 = q2 − q3 − π/2).
    pub q_start: [f64; J],
    /// Differential-IK position and orientation gains \[1/s\] and damping.
    pub ik_gains: [f64; 3],
    /// Sliding-surface slopes `c` \[1/s\] (study A: 6).
    pub c: [f64; J],
    /// `K_g` per joint \[N·m·s/rad\]: CHOICE, study A's 30 scaled by the joints' inertia.
    pub kg: [f64; J],
    /// `K_s` per joint \[N·m\] (small, as in study A's RASMC).
    pub ks: [f64; J],
    /// PD gains: `K_p = c K_g`, `K_d = K_g` (CHOICE: the SMC law without feedforward and switching).
    pub pd_note: String,
    /// RBF centres of joint 1's networks: study A's (−50 … 40) scaled by the ratio of dead-band
    /// widths (70 / 28 = 2.5).
    pub centres: Vec<f64>,
    /// RBF width (study A's 100 × 2.5).
    pub width: f64,
    /// `[S, T, K1, K2, W0]`: learning gains and leakages as study A; initial weights `W0`: CHOICE
    /// 5 (study A's 20 scaled by 2.5 gives about 7 × 50 N·m of initial compensation, five times
    /// the 70-N·m band, and makes joint 1 worse; see the report's sensitivity rows).
    pub nn: [f64; 5],
    /// Fraction of the run where the steady-state window starts (SPEC default 0.5).
    pub steady_state_start: f64,
    /// Convergence band \[rad\].
    pub band: f64,
    /// Nominal friction the controllers assume: CHOICE none (the URDF friction is the uncertainty).
    pub nominal_friction: String,
}

impl Config {
    /// Reads and checks a study file; errors are one line naming the file and the field.
    pub fn load(path: &Path) -> Result<Self, String> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| format!("{file}: cannot read: {e}"))?;
        Self::from_toml_str(&text, &file, &[])
    }

    /// As [`Config::load`], from text (`file` names it in errors), with `--set` overrides
    /// (`key=value`, as for scenarios) applied before the checks.
    pub fn from_toml_str(text: &str, file: &str, overrides: &[String]) -> Result<Self, String> {
        let cfg: Self = if overrides.is_empty() {
            toml::from_str(text).map_err(|e| {
                let msg = e.message().split_whitespace().collect::<Vec<_>>().join(" ");
                match e.span() {
                    Some(sp) => format!("{file}:{}: {msg}", text[..sp.start].matches('\n').count() + 1),
                    None => format!("{file}: {msg}"),
                }
            })?
        } else {
            crate::scenario::parse_toml(text, file, overrides).map_err(|e| e.to_string())?
        };
        let positive = [
            ("torque_unit", cfg.torque_unit),
            ("control_period", cfg.control_period),
            ("plant_step", cfg.plant_step),
            ("pass_duration", cfg.pass_duration),
            ("length", cfg.length),
            ("width", cfg.width),
            ("band", cfg.band),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{file}: `{field}` = {v}: allowed > 0 (finite)"));
            }
        }
        for (field, v) in [("hold_before", cfg.hold_before), ("hold_after", cfg.hold_after)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{file}: `{field}` = {v}: allowed >= 0 (finite)"));
            }
        }
        let ratio = cfg.control_period / cfg.plant_step;
        if (ratio - ratio.round()).abs() > 1e-9 * ratio || ratio.round() < 1.0 {
            return Err(format!(
                "{file}: `plant_step` = {}: allowed a divisor of control_period = {}",
                cfg.plant_step, cfg.control_period
            ));
        }
        if !(cfg.dead_zone_limits[0] >= 0.0 && cfg.dead_zone_limits[1] <= 0.0) {
            return Err(format!(
                "{file}: `dead_zone_limits` = {:?}: allowed [upper >= 0, lower <= 0]",
                cfg.dead_zone_limits
            ));
        }
        if !(0.0..1.0).contains(&cfg.steady_state_start) {
            return Err(format!("{file}: `steady_state_start` = {}: allowed [0, 1)", cfg.steady_state_start));
        }
        Ok(cfg)
    }
}

/// The arm's description from `urdf` (relative to `root`, or, without a root, the built-in copy of
/// that path in [`crate::builtin`]).
pub fn arm(root: Option<&Path>, urdf: &str) -> Result<ChainDescription, String> {
    match root {
        Some(r) => ChainDescription::from_urdf_file(&r.join(urdf)).map_err(|e| e.to_string()),
        None => {
            let text = crate::builtin::get(urdf).ok_or_else(|| {
                format!(
                    "{}: no such built-in model (built in: {}; read files from disk with --scenarios DIR)",
                    crate::builtin::label(urdf),
                    crate::builtin::list("models")
                )
            })?;
            ChainDescription::from_urdf_str(text, &crate::builtin::label(urdf)).map_err(|e| e.to_string())
        }
    }
}

/// Joint references on the control grid: `(q_d, q̇_d, q̈_d)` per tick, and the Cartesian error
/// of the IK on the same grid.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Per control tick.
    pub samples: Vec<(Vector<J>, Vector<J>, Vector<J>)>,
    /// Max distance of the IK's tool point from the line \[m\].
    pub max_ik_error_m: f64,
}

fn min_jerk(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (s * s * s * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) * (1.0 - s))
}

/// Damped-least-squares differential IK of the line, integrated at the plant step.
pub fn reference(model: &ChainModel<J>, cfg: &Config) -> Reference {
    let mut d = ChainData::<J>::new();
    let mut q = Vector::<J>::from_column_slice(&cfg.q_start);
    let x0 = chain::tool_placement(model, &mut d, &q);
    let dir = V3::from(cfg.direction).normalize();
    let h = cfg.plant_step;
    let total = cfg.hold_before + cfg.pass_duration + cfg.hold_after;
    let n = (total / h).round() as usize;
    let per = (cfg.control_period / h).round() as usize;
    let (kp, ko, lambda) = (cfg.ik_gains[0], cfg.ik_gains[1], cfg.ik_gains[2]);
    let mut qs = Vec::with_capacity(n + 1);
    let mut dqs = Vec::with_capacity(n + 1);
    let mut max_err = 0.0f64;
    for k in 0..=n {
        let t = k as f64 * h;
        let (s, ds) = min_jerk((t - cfg.hold_before) / cfg.pass_duration);
        let p_d = x0.trans + dir * (cfg.length * s);
        let v_d = dir * (cfg.length * ds / cfg.pass_duration);
        let x = chain::tool_placement(model, &mut d, &q);
        let e_p = p_d - x.trans;
        max_err = max_err.max(e_p.norm());
        let e_o = (0..3).map(|i| x.rot.column(i).cross(&x0.rot.column(i))).fold(V3::zeros(), |a, b| a + b) * 0.5;
        let jac = chain::tool_jacobian(model, &mut d, &q);
        let mut twist = Vector::<J>::zeros();
        for r in 0..3 {
            twist[r] = v_d[r] + kp * e_p[r];
            twist[r + 3] = ko * e_o[r];
        }
        let jjt: Matrix<J> = jac * jac.transpose() + Matrix::<J>::identity() * (lambda * lambda);
        let dq = jac.transpose() * jjt.cholesky().expect("J Jᵀ + λ² 1 is SPD").solve(&twist);
        qs.push(q);
        dqs.push(dq);
        q += dq * h;
    }
    let samples = (0..=n / per)
        .map(|k| {
            let i = k * per;
            let ddq = if i == 0 || i >= n { Vector::zeros() } else { (dqs[i + 1] - dqs[i - 1]) / (2.0 * h) };
            (qs[i], dqs[i], ddq)
        })
        .collect();
    Reference { samples, max_ik_error_m: max_err }
}

/// The closed loop on the tabulated reference (the same ZOH and t = 0 conventions as
/// [`crate::simulator::simulate`]).
fn run_loop<C: Controller<J>>(
    cfg: &Config,
    plant: &Plant<J, ChainModel<J>>,
    act: &[Actuator; J],
    ctrl: &C,
    r: &Reference,
) -> RunOutput {
    let names = ctrl.diagnostic_names();
    let mut trace = Trace::with_capacity(column_names::<J>(names), r.samples.len());
    let mut row = vec![0.0; trace.width()];
    let mut diag = vec![0.0; names.len() * J];
    let mut st = ctrl.initial_state();
    let sub = (cfg.control_period / cfg.plant_step).round() as usize;
    let h = cfg.control_period / sub as f64;
    let mut x = State { q: r.samples[0].0, dq: Vector::zeros() };
    for (k, (q_ref, dq_ref, ddq_ref)) in r.samples.iter().enumerate() {
        let t = k as f64 * cfg.control_period;
        let y = Sample { t, q: x.q, dq: x.dq, q_ref: *q_ref, dq_ref: *dq_ref, ddq_ref: *ddq_ref, q_ref_ahead: None };
        let u = ctrl.update(&mut st, &y);
        let tau = Vector::<J>::from_fn(|j, _| act[j].output(u[j]));
        ctrl.diagnostics(&st, &mut diag);
        row[0] = t;
        for j in 0..J {
            row[1 + 5 * j..6 + 5 * j].copy_from_slice(&[x.q[j], x.dq[j], q_ref[j], u[j], tau[j]]);
        }
        row[1 + 5 * J..].copy_from_slice(&diag);
        trace.push(&row);
        let fin = |v: &Vector<J>| v.iter().all(|a| a.is_finite());
        let vecs = |x: &State<J>| (x.q.iter().copied().collect(), x.dq.iter().copied().collect());
        if !fin(&u) {
            let (q, dq) = vecs(&x);
            return RunOutput { trace, termination: Termination::NonFinite { t, what: "controller output", q, dq } };
        }
        if k + 1 == r.samples.len() {
            break;
        }
        for i in 0..sub {
            x = plant.rk4_step(t + i as f64 * h, &x, &tau, h);
        }
        if !(fin(&x.q) && fin(&x.dq)) || x.q.amax() > 100.0 || x.dq.amax() > 1e3 {
            let (q, dq) = vecs(&x);
            return RunOutput { trace, termination: Termination::Diverged { t, q, dq } };
        }
    }
    RunOutput { trace, termination: Termination::Completed }
}

/// One run of the study.
#[derive(Debug, Clone)]
pub struct Run6 {
    /// `ffsgr6_pd`, `ffsgr6_smc` or `ffsgr6_rasmc`.
    pub name: String,
    /// Trace and termination.
    pub output: RunOutput,
    /// Metrics.
    pub metrics: RunMetrics,
}

/// The study's result.
#[derive(Debug, Clone)]
pub struct Study6 {
    /// Settings.
    pub config: Config,
    /// PD, SMC, RASMC.
    pub runs: Vec<Run6>,
    /// Claims.
    pub claims: Vec<Claim>,
    /// IK accuracy \[m\].
    pub max_ik_error_m: f64,
    /// Joint-1 dead band \[N·m\].
    pub dead_band_nm: [f64; 2],
}

/// Runs the study; `root` is the repository root (for the URDF), `None` for the built-in models.
pub fn run(root: Option<&Path>, cfg: &Config) -> Result<Study6, String> {
    let desc = arm(root, &cfg.urdf)?;
    let mut model: ChainModel<J> = desc.model().map_err(|e| e.to_string())?;
    model.armature = cfg.armature;
    model.validate().map_err(|e| e.to_string())?;
    let r = reference(&model, cfg);
    let plant = Plant { model, friction: model.friction(), disturbance: JointSignals::zero() };
    let (up, lo) = (cfg.dead_zone_limits[0] * cfg.torque_unit, cfg.dead_zone_limits[1] * cfg.torque_unit);
    let mut act = [Actuator::IDEAL; J];
    for (j, a) in act.iter_mut().enumerate() {
        a.saturation = Saturation::new(model.effort[j]).map_err(|e| e.to_string())?;
    }
    act[0].dead_zone = Some(DeadZone::linear(up, lo, 1.0, 1.0).map_err(|e| e.to_string())?);
    let v = |a: [f64; J]| Vector::<J>::from_column_slice(&a);
    let law = SlidingModeLaw {
        surface: SlidingSurface { c: v(cfg.c) },
        kg: v(cfg.kg),
        ks: v(cfg.ks),
        switching: Switching::Sign,
        sign: SwitchingSign::Plus,
        nominal: NominalModel { model, friction: Friction::NONE },
    };
    law.validate().map_err(|e| e.to_string())?;
    let kp = v(cfg.c).component_mul(&v(cfg.kg));
    let pd = Pd::new(kp, v(cfg.kg), Some(model)).map_err(|e| e.to_string())?;
    let layer = RbfLayer::new(&cfg.centres, &[cfg.width], WidthConvention::TwoBSquared).map_err(|e| e.to_string())?;
    let [s_gain, t_gain, k1, k2, w0] = cfg.nn;
    let net = DeadZoneNn { estimator: layer, compensator: layer, s_gain, t_gain, k1, k2, w_d0: w0, w_c0: w0 };
    // Joints 2–6 have no dead zone: zero weights, which eq. (25) keeps at zero (pure SMC there).
    let mut nns = [DeadZoneNn { w_d0: 0.0, w_c0: 0.0, ..net }; J];
    nns[0] = net;
    let rasmc = Rasmc::new(law, nns, SNorm::Joint, cfg.control_period).map_err(|e| e.to_string())?;
    let smc = Smc { law };
    let settings = MetricSettings { band: cfg.band, steady_state_start: cfg.steady_state_start };
    let outs: Vec<(&str, &str, RunOutput)> = std::thread::scope(|s| {
        let a = s.spawn(|| run_loop(cfg, &plant, &act, &pd, &r));
        let b = s.spawn(|| run_loop(cfg, &plant, &act, &smc, &r));
        let c = run_loop(cfg, &plant, &act, &rasmc, &r);
        vec![
            ("ffsgr6_pd", "pd", a.join().expect("PD run panicked")),
            ("ffsgr6_smc", "smc", b.join().expect("SMC run panicked")),
            ("ffsgr6_rasmc", "rasmc", c),
        ]
    });
    let runs: Vec<Run6> = outs
        .into_iter()
        .map(|(name, kind, output)| {
            let metrics = RunMetrics::compute(name, kind, output.termination.kind(), &output.trace, J, &settings);
            Run6 { name: name.into(), output, metrics }
        })
        .collect();
    let claims = claims(&runs, cfg);
    Ok(Study6 { config: cfg.clone(), runs, claims, max_ik_error_m: r.max_ik_error_m, dead_band_nm: [lo, up] })
}

/// Peak |D̂ − D| on joint 1 in the steady-state window, in paper units.
fn dz_peak_error(r: &Run6, cfg: &Config) -> Option<f64> {
    let tr = &r.output.trace;
    let (t, a, b) = (tr.column("t"), tr.column("dz_hat_1"), tr.column("tau_1"));
    if a.is_empty() {
        return None;
    }
    let from = cfg.steady_state_start * t.last().copied().unwrap_or(0.0);
    let peak = (0..t.len()).filter(|&k| t[k] >= from).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max);
    Some(peak / cfg.torque_unit)
}

/// The paper's claims of Section 4.2.
pub fn claims(runs: &[Run6], cfg: &Config) -> Vec<Claim> {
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
        criterion: "every run completes without divergence".into(),
        holds: all_done,
    });
    let dz = dz_peak_error(&runs[2], cfg);
    c.push(Claim {
        id: "dead_zone_identified_joint1".into(),
        claim: "in steady state the RBF networks identify joint 1's dead zone; peak |error| 0.08 (Fig. 12)".into(),
        paper: json!(0.08),
        ours: json!(dz),
        criterion: format!(
            "steady-state peak |D^ − D| on joint 1, in paper units ({} N·m each), ≤ 0.08 × 1.25",
            cfg.torque_unit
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
        "config": s.config,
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
    use super::Config;
    use std::path::Path;

    fn study_file() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ffsgr6_study.toml")
    }

    fn with(edit: impl Fn(String) -> String) -> Result<Config, String> {
        let text = edit(std::fs::read_to_string(study_file()).unwrap());
        let p = std::env::temp_dir().join(format!(
            "dzlab-ffsgr6-{}-{:?}.toml",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::write(&p, text).unwrap();
        let r = Config::load(&p);
        let _ = std::fs::remove_file(&p);
        r
    }

    #[test]
    fn committed_study_file_loads() {
        let c = Config::load(&study_file()).unwrap();
        assert_eq!(c.control_period, 0.01);
        assert_eq!(c.dead_zone_limits, [0.8, -2.0]);
    }

    #[test]
    fn bad_study_files_name_the_field() {
        let e = with(|t| t + "\nmasss = 1.0\n").unwrap_err();
        assert!(e.contains("unknown field") && e.contains("masss") && !e.contains('\n'), "{e}");
        let e = with(|t| t.replace("plant_step = 0.001", "plant_step = 0.003")).unwrap_err();
        assert!(e.contains("`plant_step`") && e.contains("divisor"), "{e}");
        let e = with(|t| t.replace("torque_unit = 25.0", "torque_unit = -25.0")).unwrap_err();
        assert!(e.contains("`torque_unit`") && e.contains("> 0"), "{e}");
    }
}
