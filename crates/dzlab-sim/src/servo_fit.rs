//! # Fitting a servo scenario to real logs (`dzlab fit`)
//!
//! The free parameters of a servo scenario's `[fit]` table ([`crate::servo_scenario`]) are fitted
//! by minimising the **mean over the logs of the closed-loop replay position MAE**
//! ([`crate::servo_replay::replay_mae`], BAM's own objective, `bam/fit.py`) with CMA-ES
//! ([`crate::cmaes`]) over the box of their bounds, each parameter mapped linearly onto `[0, 1]`;
//! with `restarts = K`, K independent runs from the same start (seeds `seed + r·2³²`), the one
//! with the lowest objective kept (the objective is rugged: stick-slip makes the replay MAE jump).
//!
//! - **Start.** `start = "scenario"`: the stated values. `start = "least_squares"`: the stated
//!   values with those a linear least-squares regression covers replaced by its estimate
//!   ([`least_squares`]; clamped into their bounds, and only where free).
//! - **Parallel, deterministic.** Each generation's `λ` candidates × the logs are replayed in
//!   parallel (rayon), the per-log MAEs collected in order and averaged in log order, so the result
//!   is the same bits whatever the thread count; CMA-ES's draws come from one stream seeded by
//!   `[fit] seed`.
//! - **Uncertainty.** With `leave_one_out_generations > 0`, one refit per log on the other logs,
//!   warm-started at the full fit (step `σ/4`, seed `seed + (1 + i)·2⁴⁸`, that many generations): the
//!   spread of each parameter over these refits (jackknife standard deviation
//!   `√((L−1)/L Σ (θᵢ − θ̄)²)`, min, max), and each left-out log's MAE under the refit that did not
//!   see it (a cross-validation figure on the training logs).
//! - **Objective.** `objective = "replay"` (default): the mean full-replay MAE above.
//!   `"windows"` (multiple shooting): the mean over the logs of
//!   [`windows_mae`], each log cut into consecutive windows of
//!   `window` seconds (rounded to whole grid steps), each replayed from the logged state at its
//!   start. `"windows_then_replay"`: the windows objective for `generations`, then a CMA-ES run on
//!   the replay objective warm-started at its optimum (step `σ/4`, seed `seed + 3·2⁴⁰`,
//!   `refine_generations`), kept if it beats that optimum's replay MAE. The start point is kept
//!   over CMA-ES's best when it is better by the objective of the last stage; the leave-one-out
//!   refits minimise that last stage's objective. Every reported MAE (per log, leave-one-out,
//!   held out) is the full closed-loop replay's whatever the objective.
use std::time::Instant;

use dzlab_core::ParamError;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::cmaes::{CmaesConfig, minimize};
use crate::servo_log::{ServoLog, UniformServoLog};
use crate::servo_replay::{Pendulum, STANDARD_GRAVITY, ServoModel, Supply, WindowSpeed, replay_mae, windows_mae};
use crate::servo_scenario::{
    FitObjective, FitSpec, FitSpecError, FitStart, FrictionSpec, ServoScenario, WindowSpeedSpec,
};

/// What one log contributes to the fit's objective.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// Its full closed-loop replay MAE.
    Replay,
    /// Its [`windows_mae`] with windows of `steps` grid samples starting at `speed`.
    Windows {
        /// Window length in grid samples.
        steps: usize,
        /// The speed each window starts from.
        speed: WindowSpeed,
    },
}

impl Objective {
    /// The objective of the first (windowed) stage of `spec` on the grid `dt` \[s\]
    /// ([`Objective::Replay`] for `objective = "replay"`).
    pub fn first_stage(spec: &FitSpec, dt: f64) -> Self {
        match (spec.objective, spec.window) {
            (FitObjective::Replay, _) | (_, None) => Self::Replay,
            (_, Some(w)) => Self::Windows {
                steps: ((w / dt).round() as usize).max(2),
                speed: match spec.window_speed.unwrap_or_default() {
                    WindowSpeedSpec::Log => WindowSpeed::Log,
                    WindowSpeedSpec::Difference => WindowSpeed::Difference,
                },
            },
        }
    }
}

/// One log, ready to be replayed.
#[derive(Debug, Clone, PartialEq)]
pub struct FitLog {
    /// How the log is named in reports (its path as given).
    pub name: String,
    /// Its bench.
    pub bench: Pendulum,
    /// Its firmware gain (register units).
    pub kp: f64,
    /// Its nominal supply \[V\].
    pub vin: f64,
    /// The log on the scenario's grid.
    pub grid: UniformServoLog,
}

impl FitLog {
    /// The log `log` named `name`, resampled at `dt` \[s\].
    pub fn new(name: impl Into<String>, log: &ServoLog, dt: f64) -> Self {
        Self {
            name: name.into(),
            bench: Pendulum { mass: log.mass, length: log.length },
            kp: log.kp,
            vin: log.vin,
            grid: log.resample(dt),
        }
    }

    /// The replay MAE \[rad\] of `model` on this log.
    pub fn mae(&self, model: &ServoModel) -> f64 {
        replay_mae(model, &self.bench, self.kp, self.vin, &self.grid)
    }

    /// This log's objective value \[rad\] for `model`.
    pub fn objective(&self, model: &ServoModel, objective: Objective) -> f64 {
        match objective {
            Objective::Replay => self.mae(model),
            Objective::Windows { steps, speed } => {
                windows_mae(model, &self.bench, self.kp, self.vin, &self.grid, steps, speed)
            }
        }
    }
}

/// Why a fit could not run.
#[derive(Debug, Clone, PartialEq)]
pub enum FitError {
    /// The scenario has no `[fit]` table.
    NoFitTable,
    /// The `[fit]` table is wrong.
    Spec(FitSpecError),
    /// The scenario's stated model is invalid.
    Param(ParamError),
    /// No log to fit on.
    NoLogs,
}

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoFitTable => f.write_str(
                "no [fit] table: name the free parameters and their bounds (see docs/guide/identification.md)",
            ),
            Self::Spec(e) => write!(f, "{e}"),
            Self::Param(e) => write!(f, "{e}"),
            Self::NoLogs => f.write_str("no log to fit on"),
        }
    }
}

impl std::error::Error for FitError {}

/// The per-log MAEs \[rad\] of `sc` on `logs` (parallel over logs, in log order).
pub fn maes(sc: &ServoScenario, logs: &[FitLog]) -> Result<Vec<f64>, ParamError> {
    let (model, _) = sc.build()?;
    Ok(logs.par_iter().map(|l| l.mae(&model)).collect())
}

/// The mean of `v` in order.
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// A free parameter's result.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeParam {
    /// `"table.field"`.
    pub name: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Where CMA-ES started.
    pub start: f64,
    /// Fitted value.
    pub value: f64,
    /// Leave-one-log-out spread `(jackknife std, min, max)`, if computed.
    pub loo: Option<(f64, f64, f64)>,
}

/// The linear least-squares estimate (see [`least_squares`]).
#[derive(Debug, Clone, PartialEq)]
pub struct LeastSquares {
    /// `(parameter, estimate)` in the scenario's names and units.
    pub estimates: Vec<(String, f64)>,
    /// Samples used.
    pub samples: usize,
    /// RMS residual torque \[N·m\].
    pub rms_residual: f64,
}

/// The leave-one-log-out refits.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaveOneOut {
    /// Generations of each refit.
    pub generations: usize,
    /// MAE \[rad\] of log `i` under the refit without it.
    pub held_out_mae: Vec<f64>,
    /// Wall time of all refits \[s\].
    pub wall_s: f64,
}

/// A finished fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOutcome {
    /// The fitted scenario (its `[fit]` table removed).
    pub scenario: ServoScenario,
    /// The free parameters, in `[fit.free]` order.
    pub free: Vec<FreeParam>,
    /// Mean MAE \[rad\] at the start point.
    pub start_mean_mae: f64,
    /// Per-log MAE \[rad\] of the fitted scenario, in log order.
    pub maes: Vec<f64>,
    /// Their mean \[rad\] (the objective).
    pub mean_mae: f64,
    /// CMA-ES population.
    pub population: usize,
    /// CMA-ES generations run (by the best restart).
    pub generations: usize,
    /// Objective evaluations.
    pub evaluations: usize,
    /// The least-squares start, if asked for and solvable.
    pub least_squares: Option<LeastSquares>,
    /// `start = "least_squares"` asked but the regression was unusable: why.
    pub least_squares_failed: Option<String>,
    /// The refits, if asked for.
    pub leave_one_out: Option<LeaveOneOut>,
    /// Wall time of the main fit \[s\] (start point, CMA-ES, final replay).
    pub fit_wall_s: f64,
    /// With a windows objective: the mean windowed objective \[rad\] at the fitted point.
    pub windows_mean: Option<f64>,
    /// With `"windows_then_replay"`: generations the refinement ran, and whether it was kept.
    pub refine: Option<(usize, bool)>,
}

/// The problem in unit-box coordinates.
struct Problem<'a> {
    base: ServoScenario,
    free: Vec<(String, f64, f64)>,
    logs: &'a [FitLog],
}

impl Problem<'_> {
    fn scenario_at(&self, x: &[f64]) -> ServoScenario {
        let mut sc = self.base.clone();
        for ((name, lo, hi), &u) in self.free.iter().zip(x) {
            sc.set_param(name, lo + (hi - lo) * u);
        }
        sc
    }

    fn unit(&self, sc: &ServoScenario) -> Vec<f64> {
        self.free
            .iter()
            .map(|(name, lo, hi)| ((sc.param(name).unwrap_or(*lo) - lo) / (hi - lo)).clamp(0.0, 1.0))
            .collect()
    }

    /// Mean objective of each point over the logs, without log `skip`.
    fn eval(&self, points: &[Vec<f64>], skip: Option<usize>, objective: Objective) -> Vec<f64> {
        let models: Vec<Option<ServoModel>> =
            points.iter().map(|p| self.scenario_at(p).build().ok().map(|(m, _)| m)).collect();
        let logs: Vec<&FitLog> =
            self.logs.iter().enumerate().filter(|(i, _)| Some(*i) != skip).map(|(_, l)| l).collect();
        let nl = logs.len();
        let per: Vec<f64> = (0..points.len() * nl)
            .into_par_iter()
            .map(|j| models[j / nl].as_ref().map_or(f64::INFINITY, |m| logs[j % nl].objective(m, objective)))
            .collect();
        per.chunks(nl).map(mean).collect()
    }
}

/// Fits the scenario's `[fit.free]` parameters on `logs` (module docs).
pub fn fit(sc: &ServoScenario, logs: &[FitLog]) -> Result<FitOutcome, FitError> {
    let t0 = Instant::now();
    let spec = sc.fit.clone().ok_or(FitError::NoFitTable)?;
    let free = spec.check(sc).map_err(FitError::Spec)?;
    if logs.is_empty() {
        return Err(FitError::NoLogs);
    }
    let mut base = sc.clone();
    base.fit = None;
    base.build().map_err(FitError::Param)?;
    let (mut least, mut least_failed) = (None, None);
    if spec.start == FitStart::LeastSquares {
        match least_squares(&base, logs) {
            Ok(ls) => {
                for (name, v) in &ls.estimates {
                    if let Some((_, lo, hi)) = free.iter().find(|(n, _, _)| n == name) {
                        base.set_param(name, v.clamp(*lo, *hi));
                    }
                }
                least = Some(ls);
            }
            Err(why) => least_failed = Some(why),
        }
    }
    let problem = Problem { base, free, logs };
    let x0 = problem.unit(&problem.base);
    let start_mean_mae = problem.eval(std::slice::from_ref(&x0), None, Objective::Replay)[0];
    let first = Objective::first_stage(&spec, sc.bench.dt);
    let mut evaluations = 0;
    let start_first = if first == Objective::Replay {
        start_mean_mae
    } else {
        evaluations += 1;
        problem.eval(std::slice::from_ref(&x0), None, first)[0]
    };
    let n = x0.len();
    let population = if spec.population == 0 { CmaesConfig::default_population(n) } else { spec.population };
    let cfg =
        CmaesConfig { population, sigma0: spec.sigma, generations: spec.generations, tol_x: 1e-9, seed: spec.seed };
    let mut best = minimize(&x0, &cfg, |p| problem.eval(p, None, first));
    evaluations += best.evaluations;
    for r in 1..spec.restarts {
        let cfg_r = CmaesConfig { seed: spec.seed.wrapping_add((r as u64) << 32), ..cfg };
        let run = minimize(&x0, &cfg_r, |p| problem.eval(p, None, first));
        evaluations += run.evaluations;
        if run.f < best.f {
            best = run;
        }
    }
    // CMA-ES's best point, or the start if nothing beat it.
    let mut x_best = if best.f <= start_first { best.x.clone() } else { x0.clone() };
    // The replay refinement of "windows_then_replay", warm-started at the windowed optimum.
    let mut last = first;
    let mut refine = None;
    if let (FitObjective::WindowsThenReplay, Some(g)) = (spec.objective, spec.refine_generations) {
        last = Objective::Replay;
        let at_windows = problem.eval(std::slice::from_ref(&x_best), None, Objective::Replay)[0];
        let cfg_r =
            CmaesConfig { sigma0: spec.sigma / 4.0, generations: g, seed: spec.seed.wrapping_add(3 << 40), ..cfg };
        let r = minimize(&x_best, &cfg_r, |p| problem.eval(p, None, Objective::Replay));
        evaluations += 1 + r.evaluations;
        let kept = r.f <= at_windows;
        if kept {
            x_best = r.x;
        }
        refine = Some((r.generations, kept));
    }
    let fitted = problem.scenario_at(&x_best);
    let per_log = maes(&fitted, logs).map_err(FitError::Param)?;
    let windows_mean =
        (first != Objective::Replay).then(|| problem.eval(std::slice::from_ref(&x_best), None, first)[0]);
    let fit_wall_s = t0.elapsed().as_secs_f64();

    let mut loo_values: Vec<Vec<f64>> = Vec::new();
    let leave_one_out = (spec.leave_one_out_generations > 0 && logs.len() > 1).then(|| {
        let t1 = Instant::now();
        let cfg_i = CmaesConfig { sigma0: spec.sigma / 4.0, generations: spec.leave_one_out_generations, ..cfg };
        let mut held_out_mae = Vec::with_capacity(logs.len());
        for i in 0..logs.len() {
            let r =
                minimize(&x_best, &CmaesConfig { seed: spec.seed.wrapping_add((1 + i as u64) << 48), ..cfg_i }, |p| {
                    problem.eval(p, Some(i), last)
                });
            let sc_i = problem.scenario_at(&r.x);
            held_out_mae.push(sc_i.build().map_or(f64::INFINITY, |(m, _)| logs[i].mae(&m)));
            loo_values.push(problem.free.iter().map(|(name, _, _)| sc_i.param(name).unwrap_or(f64::NAN)).collect());
        }
        LeaveOneOut { generations: spec.leave_one_out_generations, held_out_mae, wall_s: t1.elapsed().as_secs_f64() }
    });
    let l = loo_values.len() as f64;
    let free = problem
        .free
        .iter()
        .enumerate()
        .map(|(j, (name, lo, hi))| {
            let loo = (!loo_values.is_empty()).then(|| {
                let v: Vec<f64> = loo_values.iter().map(|r| r[j]).collect();
                let m = mean(&v);
                let ss: f64 = v.iter().map(|x| (x - m) * (x - m)).sum();
                (
                    (ss * (l - 1.0) / l).sqrt(),
                    v.iter().copied().fold(f64::INFINITY, f64::min),
                    v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                )
            });
            FreeParam {
                name: name.clone(),
                lo: *lo,
                hi: *hi,
                start: problem.base.param(name).unwrap_or(f64::NAN),
                value: fitted.param(name).unwrap_or(f64::NAN),
                loo,
            }
        })
        .collect();
    Ok(FitOutcome {
        scenario: fitted,
        free,
        start_mean_mae,
        mean_mae: mean(&per_log),
        maes: per_log,
        population,
        generations: best.generations,
        evaluations: evaluations + 1,
        least_squares: least,
        least_squares_failed: least_failed,
        leave_one_out,
        fit_wall_s,
        windows_mean,
        refine,
    })
}

/// Half-width (in grid steps) of the central differences of [`least_squares`].
pub const LS_HALF_WIDTH: usize = 3;

/// Least speed \[rad/s\] of a sample [`least_squares`] uses (a moving joint: friction is the whole
/// budget against the motion).
pub const LS_MIN_SPEED: f64 = 0.1;

/// A linear least-squares estimate of the motor, the armature, the bench offset and the
/// Coulomb–viscous friction from the measured motion.
///
/// With `q̇`, `q̈` the central differences of the measured (resampled) angle over `±h` steps
/// ([`LS_HALF_WIDTH`]), the applied voltage `u = duty_log · V` (the **logged** PWM duty, the
/// firmware's real output; `V` the supply of the scenario's `[firmware] supply`), and only
/// moving samples (`|q̇| >` [`LS_MIN_SPEED`]) away from a motor on/off switch, the model
/// `(m l² + J_a) q̈ = (k_t/R) u − (k_t²/R) q̇ − m g l sin(q + q₀) − sgn(q̇)(F_c + F_v |q̇|)`
/// (motor terms only while it is on; `sin(q + q₀) ≈ sin q + q₀ cos q`) is linear in
/// `θ = (k_t/R, k_t²/R, J_a, q₀, F_c, F_v)`:
///
/// `m l² q̈ + m g l sin q = [u, −q̇, −q̈, −m g l cos q, −sgn q̇, −q̇] · θ` (the first two columns 0
/// while off).
///
/// It gives `motor.k_t = θ₂/θ₁`, `motor.R = θ₂/θ₁²`, `motor.armature`, `bench.q_offset`, and,
/// for the `m1` kind, `friction.friction_base` and `friction.friction_viscous` (for `m6` only
/// `friction_viscous`: its Coulomb level is split over load-dependent and Stribeck terms the
/// regression does not have). The Stribeck speed and exponent are not linear in anything: M6's
/// other terms keep their stated values. Needs motor-off samples (e.g. `lift_and_drop` logs) to
/// tell back-EMF `k_t²/R` from viscous friction `F_v`; an error says why when the regression is
/// unusable (rank-deficient, or a non-positive `k_t/R`, `k_t²/R`).
pub fn least_squares(sc: &ServoScenario, logs: &[FitLog]) -> Result<LeastSquares, String> {
    const P: usize = 6;
    let mut ata = DMatrix::<f64>::zeros(P, P);
    let mut aty = DVector::<f64>::zeros(P);
    let mut yy = 0.0;
    let mut samples = 0;
    let h = LS_HALF_WIDTH;
    let measured = matches!(sc.build().map(|(m, _)| m.supply), Ok(Supply::Measured));
    for l in logs {
        let s = &l.grid.samples;
        let dt = l.grid.dt * h as f64;
        let mgl = l.bench.mass * STANDARD_GRAVITY * l.bench.length;
        let ml2 = l.bench.inertia();
        for k in h..s.len().saturating_sub(h) {
            let (a, b, c) = (&s[k - h], &s[k], &s[k + h]);
            if a.torque_enable != c.torque_enable || b.torque_enable != a.torque_enable {
                continue;
            }
            let dq = (c.position - a.position) / (2.0 * dt);
            if dq.abs() <= LS_MIN_SPEED {
                continue;
            }
            let ddq = (c.position - 2.0 * b.position + a.position) / (dt * dt);
            let v = if measured { b.input_volts } else { l.vin };
            let on = if b.torque_enable { 1.0 } else { 0.0 };
            let row = [on * b.duty * v, -on * dq, -ddq, -mgl * b.position.cos(), -dq.signum(), -dq];
            let y = ml2 * ddq + mgl * b.position.sin();
            for i in 0..P {
                aty[i] += row[i] * y;
                for j in 0..P {
                    ata[(i, j)] += row[i] * row[j];
                }
            }
            yy += y * y;
            samples += 1;
        }
    }
    if samples < 4 * P {
        return Err(format!("{samples} usable samples: too few"));
    }
    let svd = ata.clone().svd(true, true);
    let (smax, smin) = (svd.singular_values.max(), svd.singular_values.min());
    if smin.is_nan() || smin <= smax * 1e-12 {
        return Err("rank-deficient regression (no motor-off samples to tell back-EMF from viscous friction?)".into());
    }
    let theta = svd.solve(&aty, 0.0).map_err(|e| e.to_string())?;
    let (ka, kb) = (theta[0], theta[1]);
    if !(ka > 0.0 && kb > 0.0) {
        return Err(format!("k_t/R = {ka}, k_t^2/R = {kb}: need both > 0"));
    }
    // Residual sum of squares yᵀy − 2θᵀAᵀy + θᵀAᵀAθ.
    let rss = (yy - 2.0 * theta.dot(&aty) + theta.dot(&(&ata * &theta))).max(0.0);
    let k_t = kb / ka;
    let mut estimates = vec![
        ("motor.k_t".to_string(), k_t),
        ("motor.R".to_string(), k_t / ka),
        ("motor.armature".to_string(), theta[2]),
        ("bench.q_offset".to_string(), theta[3]),
    ];
    if matches!(sc.friction, FrictionSpec::M1 { .. }) {
        estimates.push(("friction.friction_base".to_string(), theta[4]));
    }
    estimates.push(("friction.friction_viscous".to_string(), theta[5]));
    Ok(LeastSquares { estimates, samples, rms_residual: (rss / samples as f64).sqrt() })
}
