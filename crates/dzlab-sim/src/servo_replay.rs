//! # Closed-loop replay of a servo log
//!
//! Simulates the servo bench of a [`ServoLog`](crate::servo_log::ServoLog): a pendulum (point mass `m` at `l`, angle 0 =
//! hanging down, gravity torque `τ_e = −m g l sin(q + q₀)`, inertia `m l² + J_a`) driven by a
//! [`ServoModel`]: its firmware loop turns the log's goal angle and the **simulated** angle into
//! a voltage ([`ServoFirmware`]; `torque_enable = false` opens the bridge), the [`DcMotor`] turns
//! it into `τ_m`, the friction budget and the stiction step give the friction
//! ([`dzlab_core::actuator::friction_budget`]), and BAM's semi-implicit step advances the state
//! by the grid step. This is BAM's `Simulator.rollout_log(simulate_control=True)`
//! (Rhoban/bam `bam/simulate.py`): the simulated angle recorded at `t_k` is the one *before* the
//! step at `t_k`, the state starts at the resampled log's first position and speed, the supply is
//! the log's nominal `vin` (BAM's choice, [`Supply::Nominal`]) or, as a named option that is not
//! BAM's, the log's measured `input_volts` at each grid sample ([`Supply::Measured`]), and `q₀`
//! (BAM's `q_offset`, the bench's angle error) enters gravity only.
//!
//! Further options, all off in BAM's model (and then the same bits as without them): a winding
//! current limit ([`ServoModel::current_limit`], [`DcMotor::torque_current_limited`]), a factor on
//! the gravity torque ([`ServoModel::gravity_scale`]), a friction budget of its own while the bridge is
//! open ([`ServoModel::friction_off`]), a lead of the angle the firmware sees
//! ([`ServoModel::position_lead`], [`ServoFirmware::seen_position`]), a delay of the goal
//! ([`ServoModel::goal_delay`]: the goal at `t_k − τ_g`, linearly interpolated between grid
//! samples, the first sample's before the start), sub-steps ([`ServoModel::substeps`]: the grid
//! step split into `N` equal steps, the firmware's duty recomputed from the simulated state at each,
//! the goal and supply held over the grid step; `N = 1` is BAM's), and a winding resistance that
//! follows the log's temperature ([`ServoModel::resistance_temp_coeff`], [`DcMotor::resistance_at`]),
//! and a static (breakaway) friction above the kinetic budget while the joint is stuck
//! ([`ServoModel::static_friction`], [`StaticFriction`]: a stuck state, `q̇ = 0` exactly).
//!
//! A LuGre friction ([`FrictionBudgetModel::LuGre`], [`dzlab_core::actuator::lugre`]) carries a
//! bristle state `z` (0, unloaded, at the log's start) and takes its own implicit step
//! ([`LuGre::step`](dzlab_core::actuator::LuGre::step)) in place of the stiction step and BAM's semi-implicit one: that is
//! [`ServoModel::step_state`]; [`ServoModel::step`] (stateless) would restart the bristle at each
//! step, so the compensation study's plant refuses it.
//!
//! [`replay`] records the traces; [`replay_mae`] computes only the MAE, with the same loop (the
//! same bits) and no allocation at all: it is the fit's objective (`crate::servo_fit`).
//! [`replay_windows`] and [`windows_mae`] are the same loop over consecutive windows, each
//! started from the logged state (multiple shooting, the fit's `"windows"` objective); one window
//! over the whole log is [`replay`].
//!
//! The error measure is [`ReplayTrace::mae`], `mean_k |q_sim(t_k) − q_log(t_k)|` over the
//! resampled grid (BAM's `bam/mae.py`).
use dzlab_core::actuator::{
    CoulombViscousBudget, DcMotor, FrictionBudget, FrictionBudgetModel, ServoFirmware, StaticFriction,
    StribeckLoadBudget, breakaway_step, semi_implicit_step, stiction_step,
};

use crate::servo_log::UniformServoLog;

/// Standard gravity \[m/s²\] (BAM's `testbench.py` uses the same).
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// BAM's speed clip in its integration step \[rad/s\].
pub const BAM_SPEED_LIMIT: f64 = 100.0;

/// Where the firmware's supply voltage `V_in` comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Supply {
    /// The log's nominal `vin` (7.4 V on the XL-330 bench), constant: BAM's replay.
    #[default]
    Nominal,
    /// The log's measured `input_volts` at each grid sample (linearly resampled).
    Measured,
}

/// A servo model: motor, firmware gain convention, friction budget, bench angle offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoModel {
    /// The DC motor (output-side `k_t`, armature with `gear_ratio = 1` for BAM's parameters).
    pub motor: DcMotor,
    /// Firmware error gain `g_e` (see [`ServoFirmware`]).
    pub error_gain: f64,
    /// Firmware duty limit.
    pub max_duty: f64,
    /// Friction budget (M1 or M6).
    pub friction: FrictionBudgetModel,
    /// Friction budget while the bridge is open (`torque_enable = false`: the gearbox backdriven
    /// by the load alone); `None`: [`ServoModel::friction`] in both states (BAM's model).
    pub friction_off: Option<FrictionBudgetModel>,
    /// Bench angle offset `q₀` \[rad\] added to `q` in the gravity torque (BAM's `q_offset`).
    pub q_offset: f64,
    /// The supply the firmware's duty multiplies.
    pub supply: Supply,
    /// Factor on the log's gravity torque `m g l` (1: the log's mass and length as they are, BAM's;
    /// a fitted value stands for the bench's unstated bar and clamp mass).
    pub gravity_scale: f64,
    /// Winding current limit \[A\] (`f64::INFINITY`: none, BAM's model; see
    /// [`DcMotor::torque_current_limited`]).
    pub current_limit: f64,
    /// Lead `τ` \[s\] of the angle the firmware sees, `q + τ q̇` (0: BAM's law; see
    /// [`ServoFirmware::seen_position`]).
    pub position_lead: f64,
    /// Delay `τ_g` ≥ 0 \[s\] of the goal the firmware acts on (0: none, BAM's).
    pub goal_delay: f64,
    /// Integration sub-steps per grid step, ≥ 1 (1: BAM's single step).
    pub substeps: usize,
    /// Temperature coefficient `α` ≥ 0 \[1/K\] of the winding resistance, with the log's `temp` as
    /// the winding temperature (0: constant `R`, BAM's; see [`DcMotor::resistance_at`]).
    pub resistance_temp_coeff: f64,
    /// Temperature \[°C\] at which the motor's `R` holds (used only when `α ≠ 0`).
    pub reference_temperature: f64,
    /// Static (breakaway) friction excess while the joint is stuck, on top of the budget in
    /// force ([`StaticFriction`]; [`StaticFriction::NONE`]: no stuck state, BAM's model). It
    /// acts with the motor on and off.
    pub static_friction: StaticFriction,
}

impl ServoModel {
    /// BAM's identified XL-330 M1 (Rhoban/bam `bam/params/xl330/m1.json`, commit 1b5a1ce).
    pub fn bam_xl330_m1() -> Self {
        Self {
            motor: DcMotor::new(0.3866957639281311, 4.017129222290597, 0.0018141672784458866, 1.0).expect("BAM M1"),
            error_gain: ServoFirmware::XL330_ERROR_GAIN,
            max_duty: 1.0,
            friction: FrictionBudgetModel::CoulombViscous(
                CoulombViscousBudget::new(0.01283272036582759, 0.003661672282824312).expect("BAM M1"),
            ),
            friction_off: None,
            q_offset: 0.030871000250528358,
            supply: Supply::Nominal,
            gravity_scale: 1.0,
            current_limit: f64::INFINITY,
            position_lead: 0.0,
            goal_delay: 0.0,
            substeps: 1,
            resistance_temp_coeff: 0.0,
            reference_temperature: 25.0,
            static_friction: StaticFriction::NONE,
        }
    }

    /// BAM's identified XL-330 M6 (Rhoban/bam `bam/params/xl330/m6.json`, commit 1b5a1ce).
    pub fn bam_xl330_m6() -> Self {
        Self {
            motor: DcMotor::new(0.36601349688984386, 2.8113923539223227, 0.0018077432831600838, 1.0).expect("BAM M6"),
            error_gain: ServoFirmware::XL330_ERROR_GAIN,
            max_duty: 1.0,
            friction: FrictionBudgetModel::StribeckLoad(StribeckLoadBudget::XL330_BAM_M6),
            friction_off: None,
            q_offset: 0.0271132870444849,
            supply: Supply::Nominal,
            gravity_scale: 1.0,
            current_limit: f64::INFINITY,
            position_lead: 0.0,
            goal_delay: 0.0,
            substeps: 1,
            resistance_temp_coeff: 0.0,
            reference_temperature: 25.0,
            static_friction: StaticFriction::NONE,
        }
    }
}

impl ServoModel {
    /// The joint's inertia on `bench`: `m l² + N² J_m` \[kg·m²\].
    #[inline]
    pub fn inertia(&self, bench: &Pendulum) -> f64 {
        bench.inertia() + self.motor.reflected_armature()
    }

    /// One step of the servo on `bench` from `(q, q̇)` \[rad, rad/s\] over `dt` \[s\] with the
    /// winding voltage `u` \[V\] (`None`: bridge open), `inertia` = [`ServoModel::inertia`]:
    /// gravity `τ_e = −m g l sin(q + q₀) · gravity_scale`, the motor's `τ_m` (current-limited if
    /// the model says so), the friction budget (the off-state one while the bridge is open, if
    /// the model has one) and the stiction step (with the stuck state of
    /// [`ServoModel::static_friction`] when it has one), then BAM's semi-implicit
    /// step (module docs). The one servo step: [`replay`] and the compensation study's plant
    /// ([`crate::servo_plant::ServoPlant`]) both take it. Returns `(q', q̇')`.
    #[inline]
    pub fn step(&self, bench: &Pendulum, inertia: f64, dt: f64, q: f64, dq: f64, u: Option<f64>) -> (f64, f64) {
        self.step_with(&self.motor, bench, inertia, dt, q, dq, u)
    }

    /// [`ServoModel::step`] with `motor` in place of the model's own (the replay's winding
    /// resistance at the log's temperature, [`DcMotor::resistance_at`]).
    #[inline]
    pub fn step_with(
        &self,
        motor: &DcMotor,
        bench: &Pendulum,
        inertia: f64,
        dt: f64,
        q: f64,
        dq: f64,
        u: Option<f64>,
    ) -> (f64, f64) {
        let (q, dq, _) = self.step_state(motor, bench, inertia, dt, q, dq, 0.0, u);
        (q, dq)
    }

    /// [`ServoModel::step_with`] with the friction's state `z` \[rad\] (a LuGre bristle's
    /// deflection; unused and returned as it is by the other kinds): returns `(q', q̇', z')`.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn step_state(
        &self,
        motor: &DcMotor,
        bench: &Pendulum,
        inertia: f64,
        dt: f64,
        q: f64,
        dq: f64,
        z: f64,
        u: Option<f64>,
    ) -> (f64, f64, f64) {
        let tau_e = bench.gravity_torque(q + self.q_offset) * self.gravity_scale;
        let tau_m = match u {
            Some(u) if self.current_limit.is_finite() => motor.torque_current_limited(u, dq, self.current_limit),
            u => motor.torque_or_off(u, dq),
        };
        let friction = match (u, &self.friction_off) {
            (None, Some(off)) => off,
            _ => &self.friction,
        };
        if let FrictionBudgetModel::LuGre(l) = friction {
            return l.step(inertia, dt, q, dq, z, tau_m, tau_e, BAM_SPEED_LIMIT);
        }
        let budget = friction.budget(tau_m, tau_e, dq);
        let tau = tau_m + tau_e;
        if self.static_friction.is_none() {
            let tau_f = stiction_step(inertia, dt, dq, tau, budget);
            let (q, dq) = semi_implicit_step(q, dq, tau + tau_f, inertia, dt, BAM_SPEED_LIMIT);
            return (q, dq, z);
        }
        // A stuck state: stuck iff q̇ = 0, the static excess on top while stuck, and a step that
        // sticks ends at q̇ = 0 exactly (`breakaway_step`).
        let excess = self.static_friction.excess(tau_m, tau_e);
        let (tau_f, sticks) = breakaway_step(inertia, dt, dq, tau, budget, excess);
        let (q, dq) = semi_implicit_step(q, dq, tau + tau_f, inertia, dt, BAM_SPEED_LIMIT);
        (q, if sticks { 0.0 } else { dq }, z)
    }
}

/// The pendulum bench of a log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pendulum {
    /// Load mass `m` \[kg\].
    pub mass: f64,
    /// Its distance `l` from the axis \[m\].
    pub length: f64,
}

impl Pendulum {
    /// Gravity torque `−m g l sin q` \[N·m\] at the angle `q` \[rad\] from hanging down.
    #[inline]
    pub fn gravity_torque(&self, q: f64) -> f64 {
        self.mass * -STANDARD_GRAVITY * self.length * dzlab_core::math::sin(q)
    }

    /// Inertia `m l²` about the axis \[kg·m²\].
    #[inline]
    pub fn inertia(&self) -> f64 {
        self.mass * (self.length * self.length)
    }
}

/// The simulated beside the measured angle on the replay grid.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayTrace {
    /// Grid times \[s\].
    pub t: Vec<f64>,
    /// Simulated angle \[rad\] (before the step at `t`).
    pub q_sim: Vec<f64>,
    /// Measured angle, resampled \[rad\].
    pub q_log: Vec<f64>,
    /// Goal angle \[rad\].
    pub goal: Vec<f64>,
    /// Simulated firmware duty (0 while the motor is off).
    pub duty_sim: Vec<f64>,
    /// Measured duty.
    pub duty_log: Vec<f64>,
}

impl ReplayTrace {
    /// Mean absolute position error \[rad\] over the grid.
    pub fn mae(&self) -> f64 {
        let n = self.q_sim.len() as f64;
        self.q_sim.iter().zip(&self.q_log).map(|(a, b)| (a - b).abs()).sum::<f64>() / n
    }

    /// Largest absolute position error \[rad\].
    pub fn max_abs_error(&self) -> f64 {
        self.q_sim.iter().zip(&self.q_log).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
    }
}

/// Replays `log` (on its uniform grid, whose step is the integration step) with `model` on
/// `bench`, with firmware gain `kp` and nominal supply `v_in` \[V\] (used when
/// `model.supply` is [`Supply::Nominal`]; module docs): one window over the whole log from its
/// first sample's position and speed ([`replay_windows`]).
pub fn replay(model: &ServoModel, bench: &Pendulum, kp: f64, v_in: f64, log: &UniformServoLog) -> ReplayTrace {
    replay_windows(model, bench, kp, v_in, log, usize::MAX, WindowSpeed::Log)
}

/// The position MAE \[rad\] of [`replay`] (the same value, bit for bit: the same loop, the same
/// summation order), without recording anything: no allocation.
pub fn replay_mae(model: &ServoModel, bench: &Pendulum, kp: f64, v_in: f64, log: &UniformServoLog) -> f64 {
    windows_mae(model, bench, kp, v_in, log, usize::MAX, WindowSpeed::Log)
}

/// The speed a window of [`replay_windows`] starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WindowSpeed {
    /// The log's own `speed` at the window's first sample (the servo's estimate, resampled): what
    /// [`replay`] starts from.
    #[default]
    Log,
    /// The centred difference of the resampled positions, `(q_{k+1} − q_{k−1}) / (2 dt)`; the
    /// one-sided difference at the log's first and last sample.
    Difference,
}

impl WindowSpeed {
    /// The speed \[rad/s\] at grid sample `k` of `log`.
    pub fn at(self, log: &UniformServoLog, k: usize) -> f64 {
        let s = &log.samples;
        match self {
            Self::Log => s[k].speed,
            Self::Difference => {
                let (a, b) = (k.saturating_sub(1), (k + 1).min(s.len() - 1));
                if a == b { 0.0 } else { (s[b].position - s[a].position) / ((b - a) as f64 * log.dt) }
            }
        }
    }
}

/// Multiple shooting: `log` split into consecutive windows of `steps` grid samples (the last
/// one shorter if `steps` does not divide the log), each replayed closed-loop as [`replay`] does
/// but from the **logged** state at its first sample: `q` the logged (resampled) angle, `q̇` by
/// `speed`, a LuGre bristle unloaded (`z = 0`, as at the start of [`replay`]), a static
/// friction's stuck state iff that speed is 0. The goal delay reads the logged goals before the
/// window (its delay line holds the log's own goals), the supply and temperature are the log's
/// at each sample. The traces are those of the windows one after the other; with `steps` ≥ the
/// log's length and [`WindowSpeed::Log`] this is [`replay`], bit for bit.
pub fn replay_windows(
    model: &ServoModel,
    bench: &Pendulum,
    kp: f64,
    v_in: f64,
    log: &UniformServoLog,
    steps: usize,
    speed: WindowSpeed,
) -> ReplayTrace {
    let n = log.samples.len();
    let mut tr = ReplayTrace {
        t: Vec::with_capacity(n),
        q_sim: Vec::with_capacity(n),
        q_log: Vec::with_capacity(n),
        goal: Vec::with_capacity(n),
        duty_sim: Vec::with_capacity(n),
        duty_log: Vec::with_capacity(n),
    };
    run_windows(model, bench, kp, v_in, log, steps, speed, |s, q, duty| {
        tr.t.push(s.t);
        tr.q_sim.push(q);
        tr.q_log.push(s.position);
        tr.goal.push(s.goal);
        tr.duty_log.push(s.duty);
        tr.duty_sim.push(duty);
    });
    tr
}

/// The MAE \[rad\] of [`replay_windows`] (the same bits, no allocation): the absolute error
/// summed over every window's samples, over the log's samples (each window weighted by its
/// number of samples). The `"windows"` fit objective (`crate::servo_fit`).
pub fn windows_mae(
    model: &ServoModel,
    bench: &Pendulum,
    kp: f64,
    v_in: f64,
    log: &UniformServoLog,
    steps: usize,
    speed: WindowSpeed,
) -> f64 {
    let mut sum = 0.0;
    run_windows(model, bench, kp, v_in, log, steps, speed, |s, q, _| sum += (q - s.position).abs());
    sum / log.samples.len() as f64
}

/// The windows of [`replay_windows`], one [`run_range`] each.
#[allow(clippy::too_many_arguments)]
#[inline]
fn run_windows(
    model: &ServoModel,
    bench: &Pendulum,
    kp: f64,
    v_in: f64,
    log: &UniformServoLog,
    steps: usize,
    speed: WindowSpeed,
    mut visit: impl FnMut(&crate::servo_log::ServoSample, f64, f64),
) {
    let n = log.samples.len();
    let steps = steps.max(1);
    let mut k0 = 0;
    while k0 < n {
        let k1 = k0.saturating_add(steps).min(n);
        let start = (log.samples[k0].position, speed.at(log, k0));
        run_range(model, bench, kp, v_in, log, k0..k1, start, &mut visit);
        k0 = k1;
    }
}

/// The replay loop over the grid samples `range` from the state `(q, q̇)` at its first sample
/// (a LuGre bristle unloaded): `visit(sample, q_sim, duty_sim)` once per sample, before its step.
#[allow(clippy::too_many_arguments)]
#[inline]
fn run_range(
    model: &ServoModel,
    bench: &Pendulum,
    kp: f64,
    v_in: f64,
    log: &UniformServoLog,
    range: std::ops::Range<usize>,
    (q0, dq0): (f64, f64),
    mut visit: impl FnMut(&crate::servo_log::ServoSample, f64, f64),
) {
    let firmware = ServoFirmware { kp, error_gain: model.error_gain, max_duty: model.max_duty };
    let dt = log.dt;
    let n_sub = model.substeps.max(1);
    let h = dt / n_sub as f64;
    let inertia = model.inertia(bench);
    // The goal delay in grid steps: whole steps `lag`, fraction `frac` of the next one back.
    let lag_steps = model.goal_delay / dt;
    let (lag, frac) = (lag_steps.floor() as usize, lag_steps - lag_steps.floor());
    let goal_at = |k: usize| -> f64 {
        if model.goal_delay == 0.0 {
            return log.samples[k].goal;
        }
        let g = |i: usize| log.samples[i].goal;
        let a = k.saturating_sub(lag);
        let b = k.saturating_sub(lag + 1);
        g(a) + (g(b) - g(a)) * frac
    };
    let (mut q, mut dq, mut z) = (q0, dq0, 0.0);
    let k0 = range.start;
    for (k, s) in log.samples[range].iter().enumerate().map(|(i, s)| (k0 + i, s)) {
        let supply = match model.supply {
            Supply::Nominal => v_in,
            Supply::Measured => s.input_volts,
        };
        let motor = DcMotor {
            resistance: model.motor.resistance_at(s.temp, model.resistance_temp_coeff, model.reference_temperature),
            ..model.motor
        };
        let goal = goal_at(k);
        let lead = model.position_lead;
        let mut u = firmware.voltage(goal, ServoFirmware::seen_position(q, dq, lead), supply, s.torque_enable);
        visit(s, q, u.map_or(0.0, |u| u / supply));
        for j in 0..n_sub {
            if j > 0 {
                u = firmware.voltage(goal, ServoFirmware::seen_position(q, dq, lead), supply, s.torque_enable);
            }
            (q, dq, z) = model.step_state(&motor, bench, inertia, h, q, dq, z, u);
        }
    }
}
