//! # The two stages as systems of the one loop
//!
//! Each stage is a [`System`] run by [`crate::engine::run`] (time, zero-order hold, sub-steps,
//! termination after every sub-step, recording): [`IdentificationRig`] (stage 1: both arms under
//! the excitation PD with their RLS) and [`TeleoperationRig`] (stage 2: the master, the slave and
//! the delayed channel between them, one system). Per control tick `k` (`t_k = k T`, the t = 0 convention of [`crate::simulator`]):
//!
//! 1. every encoder is read: `q_meas = Encoder(q(t_k) + noise)` (noise: [`Noise`], one seeded
//!    ChaCha12 stream per encoder); the differentiators take it;
//! 2. **stage 1**: eq. (16) with the measured angle and causal velocity gives `τ`, the drive
//!    command `u = τ / gain`; the identification differentiator's time-aligned window (sample
//!    `k − w`) feeds `y = row_j(M q̈ + C q̇) / gain` and `τ̄` to each actuator's RLS.
//!    **stage 2**: each side sends its `(q_meas, q̇)` into the channel and receives the other's,
//!    `d` samples old; it computes `τ_{i.1}` (locked/shape SMC) plus the acceleration feedback
//!    (19–20) and the command `u = IDZ(τ / gain)` (IDZ on) or `τ / gain` (off);
//! 3. the row is recorded;
//! 4. the commands are held while both plants take `T / h` steps of the one [`rk4`]; the operator
//!    torque `T_h` and the environment torque `T_E` are evaluated at every RK4 stage from the
//!    stage's state.
//!
//! Trace columns: `t`, then for `m_` and `s_` and each joint `q_j, dq_j, qref_j, u_j, tau_j`
//! (true angle and velocity, reference, drive command \[%\], joint torque from the drive
//! \[N·m\]); then `m_qmeas_j, s_qmeas_j` (encoder readings). Stage 1 adds per arm and joint the
//! estimates `mp_j, hp_j, mm_j, hm_j` (`m⁺, h⁺, m⁻, h⁻`) and `pn_j` (the larger `‖P‖_F`);
//! `qref` is `q_d`. Stage 2 adds `m_th_j` (true operator torque), `s_te_j` (true environment
//! torque), `m_th_hat_j`, `s_te_hat_j` (eqs. 50–51, which refer to sample `k − w_id`: the
//! centred differences lag by the identification window) and `idz` (0/1); `m_qref` is the
//! operator's intended motion, `s_qref` the master's angle.

use super::{
    AccelerationStartup, BuiltMode, BuiltTeleop, EnvironmentSpec, HandDamping, JOINTS, TeleopArm, TeleopBuilt,
};
use crate::engine::rk4::{STAGE_TIME, rk4};
use crate::engine::{self, Check, Observer, System, Termination, Timing, TraceRecorder, check_box};
use crate::plant::State;
use crate::signal::JointSignals;
use crate::trace::Trace;
use dzlab_core::Vector;
use dzlab_core::control::teleop::{ExcitationPd, Side, SideState, acceleration_feedback, interaction_torque};
use dzlab_core::dynamics::Manipulator;
use dzlab_core::estimator::{
    DeadZoneEstimate, DeadZoneRls, DeadZoneRlsState, DirectionStatus, ReceivedTorque, Rls2, Verdict,
    windowed_received_torque,
};
use dzlab_core::sensor::{DelayLine, Differentiator};
use rand::SeedableRng;
use rand::rngs::ChaCha12Rng;
use rand_distr::{Distribution, StandardNormal};

/// Capacity of the delay lines: delays up to `MAX_DELAY − 1` samples.
pub const MAX_DELAY: usize = 64;

/// Stage-1 result per arm (`[master, slave]`) and joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// Final estimates.
    pub estimates: [[DeadZoneEstimate; JOINTS]; 2],
    /// 95 % half-widths `[m⁺, h⁺, m⁻, h⁻]`.
    pub confidence: [[[Option<f64>; 4]; JOINTS]; 2],
    /// First time the stop rule held (both directions) \[s\].
    pub converged_at: [[Option<f64>; JOINTS]; 2],
    /// First time each direction's `‖P‖_F` fell below the threshold `[arm][joint][plus, minus]`.
    pub direction_converged_at: [[[Option<f64>; 2]; JOINTS]; 2],
    /// Samples learnt from `(plus, minus)`.
    pub samples: [[(u64, u64); JOINTS]; 2],
    /// The verdict on each direction `[arm][joint][plus, minus]` ([`DeadZoneRls::verdicts`]):
    /// identified when the 95 % half-widths are within `estimator.identified_within`.
    pub verdicts: [[[Verdict; 2]; JOINTS]; 2],
    /// `verdicts`' status alone.
    pub status: [[[DirectionStatus; 2]; JOINTS]; 2],
}

impl Identification {
    /// The `unidentified` lines of both arms (empty when every direction is identified).
    pub fn unidentified(&self) -> Vec<String> {
        let mut v = super::params::unidentified_lines("master", &self.verdicts[0]);
        v.extend(super::params::unidentified_lines("slave", &self.verdicts[1]));
        v
    }
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct TeleopRun {
    /// Trace.
    pub trace: Trace,
    /// Why it stopped.
    pub termination: Termination,
    /// Stage-1 result (stage 1 only).
    pub identification: Option<Identification>,
}

/// Encoder noise of study B (`[sensor] noise_std` > 0): white normal noise on each of the four
/// encoders, from `rand`'s ChaCha12 generator ([`ChaCha12Rng`], counter-based, its output fixed
/// by the algorithm) through `rand_distr`'s [`StandardNormal`] (ziggurat), scaled by `noise_std`.
///
/// The stream is part of the reproducibility contract: the 256-bit key is the scenario's `seed`
/// (8 bytes, little-endian), 8 zero bytes and the tag `dzlab-teleop-enc` (16 bytes); each encoder
/// has its own stream number, `2 × arm + (joint − 1)` (master joint 1 → 0, master joint 2 → 1,
/// slave joint 1 → 2, slave joint 2 → 3), and draws one normal per control sample, in sample
/// order. So a channel's noise depends on `(seed, arm, joint)` only — not on the other channels,
/// the stage, or `noise_std` (which scales it) — and no draw is made while `noise_std` = 0. The
/// generators live in the run's context: drawing allocates nothing.
#[derive(Debug)]
pub struct Noise {
    channels: [[ChaCha12Rng; JOINTS]; 2],
}

impl Noise {
    /// Tag in the key of every stream (see the type's doc).
    pub const TAG: &[u8; 16] = b"dzlab-teleop-enc";

    /// The four encoder streams of `seed`.
    pub fn new(seed: u64) -> Self {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&seed.to_le_bytes());
        key[16..].copy_from_slice(Self::TAG);
        let stream = |n: u64| {
            let mut rng = ChaCha12Rng::from_seed(key);
            rng.set_stream(n);
            rng
        };
        Self { channels: std::array::from_fn(|a| std::array::from_fn(|j| stream((JOINTS * a + j) as u64))) }
    }

    /// The next standard normal of `arm` (0 master, 1 slave), joint `j` (0-based).
    #[inline]
    pub fn normal(&mut self, arm: usize, j: usize) -> f64 {
        StandardNormal.sample(&mut self.channels[arm][j])
    }
}

/// Column names (see module docs).
pub fn columns(stage1: bool) -> Vec<String> {
    let mut n = vec!["t".to_string()];
    for p in ["m", "s"] {
        for j in 1..=JOINTS {
            for b in ["q", "dq", "qref", "u", "tau"] {
                n.push(format!("{p}_{b}_{j}"));
            }
        }
    }
    for p in ["m", "s"] {
        for j in 1..=JOINTS {
            n.push(format!("{p}_qmeas_{j}"));
        }
    }
    if stage1 {
        for p in ["m", "s"] {
            for j in 1..=JOINTS {
                for b in ["mp", "hp", "mm", "hm", "pn"] {
                    n.push(format!("{p}_{b}_{j}"));
                }
            }
        }
    } else {
        for b in ["m_th", "s_te", "m_th_hat", "s_te_hat"] {
            for j in 1..=JOINTS {
                n.push(format!("{b}_{j}"));
            }
        }
        n.push("idz".into());
    }
    n
}

/// One RK4 step of an arm with held drive torque `tau` and an external torque `ext(t, x)`
/// evaluated at each stage (added to the drive torque), less the joint friction `F(q̇)`.
#[inline]
fn arm_step<F: Fn(f64, &State<JOINTS>) -> Vector<JOINTS>>(
    arm: &TeleopArm,
    t: f64,
    x: &State<JOINTS>,
    tau: &Vector<JOINTS>,
    h: f64,
    ext: F,
) -> State<JOINTS> {
    rk4(x, h, |stage: usize, s: &State<JOINTS>| {
        let tt = t + STAGE_TIME[stage] * h;
        let applied = tau + ext(tt, s);
        match &arm.friction {
            Some(f) => arm.forward_dynamics(&s.q, &s.dq, &f.input(&applied, &s.dq)),
            None => arm.forward_dynamics(&s.q, &s.dq, &applied),
        }
    })
}

fn check_arms(x: &[State<JOINTS>; 2], limits: (f64, f64)) -> Check {
    let q = [x[0].q[0], x[0].q[1], x[1].q[0], x[1].q[1]];
    let dq = [x[0].dq[0], x[0].dq[1], x[1].dq[0], x[1].dq[1]];
    check_box(&q, &dq, limits.0, limits.1)
}

fn arms_state(x: &[State<JOINTS>; 2]) -> (Vec<f64>, Vec<f64>) {
    (x.iter().flat_map(|s| s.q.iter().copied()).collect(), x.iter().flat_map(|s| s.dq.iter().copied()).collect())
}

/// The hand target `(q, q̇)` at `t` \[rad, rad/s\]: the intended motion `q_h(t)`, or during
/// `[operator] ramp` the ramp from the initial pose to it (see `OperatorSpec::ramp`).
#[inline]
pub fn hand_target(c: &BuiltTeleop, t: f64) -> (Vector<JOINTS>, Vector<JOINTS>) {
    let (qh, dqh, _) = c.intent.eval(t);
    if c.ramp > 0.0 && t < c.ramp {
        let s = (t / c.ramp).max(0.0);
        let dev = qh - c.q0;
        (c.q0 + dev * s, dqh * s + dev / c.ramp)
    } else {
        (qh, dqh)
    }
}

/// Operator torque on the master (see `OperatorSpec`).
#[inline]
pub fn operator_torque(c: &BuiltTeleop, t: f64, x: &State<JOINTS>) -> Vector<JOINTS> {
    let (qh, dqh) = hand_target(c, t);
    Vector::<JOINTS>::from_fn(|j, _| {
        if c.active[j] {
            let f = match c.damping_form {
                HandDamping::Relative => c.stiffness[j] * (qh[j] - x.q[j]) + c.damping[j] * (dqh[j] - x.dq[j]),
                HandDamping::Absolute => c.stiffness[j] * (qh[j] - x.q[j]) - c.damping[j] * x.dq[j],
            };
            f.clamp(-c.limit, c.limit)
        } else {
            0.0
        }
    })
}

/// Environment torque on the slave.
#[inline]
pub fn environment_torque(env: &EnvironmentSpec, x: &State<JOINTS>) -> Vector<JOINTS> {
    let mut out = Vector::<JOINTS>::zeros();
    if let EnvironmentSpec::Wall { joint, position, stiffness, damping } = *env {
        let j = joint - 1;
        let pen = x.q[j] - position;
        if pen > 0.0 {
            out[j] = (-stiffness * pen - damping * x.dq[j]).min(0.0);
        }
    }
    out
}

impl TeleopBuilt {
    fn measure(&self, arm: usize, q: &Vector<JOINTS>, noise: &mut Noise) -> Vector<JOINTS> {
        Vector::<JOINTS>::from_fn(|j, _| {
            let n = if self.noise_std > 0.0 { self.noise_std * noise.normal(arm, j) } else { 0.0 };
            self.encoder.measure(q[j] + n)
        })
    }

    fn timing(&self) -> Timing {
        Timing { control_period: self.period, substeps: self.substeps, periods: self.periods }
    }

    /// Runs the scenario in the engine.
    pub fn run(&self) -> TeleopRun {
        let mut rec = TraceRecorder::default();
        let (termination, identification) = self.run_observed(&mut [&mut rec]);
        TeleopRun { trace: rec.into_trace(), termination, identification }
    }

    /// Runs the scenario in the engine, feeding every row to `observers`; stage 1 also returns
    /// its identification result.
    pub fn run_observed(&self, observers: &mut [&mut dyn Observer]) -> (Termination, Option<Identification>) {
        match &self.mode {
            BuiltMode::Identification {
                pd,
                reference,
                q0,
                rls,
                stop_threshold,
                stop_on_convergence,
                min_accel,
                received_torque,
                exclude_saturated,
                identified_within,
            } => {
                let rig = IdentificationRig {
                    b: self,
                    pd,
                    reference,
                    q0: *q0,
                    rls,
                    stop_threshold: *stop_threshold,
                    stop_on_convergence: *stop_on_convergence,
                    min_accel: *min_accel,
                    received_torque: *received_torque,
                    exclude_saturated: *exclude_saturated,
                };
                let mut ctx = rig.context();
                let termination = engine::run_in(&rig, &mut ctx, observers);
                let st = &ctx.rls;
                let identification = Identification {
                    estimates: core::array::from_fn(|a| core::array::from_fn(|j| DeadZoneRls::estimate(&st[a][j]))),
                    confidence: core::array::from_fn(|a| core::array::from_fn(|j| DeadZoneRls::confidence(&st[a][j]))),
                    converged_at: ctx.converged_at,
                    direction_converged_at: ctx.direction_converged_at,
                    samples: core::array::from_fn(|a| {
                        core::array::from_fn(|j| (st[a][j].plus.samples, st[a][j].minus.samples))
                    }),
                    verdicts: core::array::from_fn(|a| {
                        core::array::from_fn(|j| DeadZoneRls::verdicts(&st[a][j], *identified_within))
                    }),
                    status: core::array::from_fn(|a| {
                        core::array::from_fn(|j| DeadZoneRls::verdicts(&st[a][j], *identified_within).map(|v| v.status))
                    }),
                };
                (termination, Some(identification))
            }
            BuiltMode::Teleoperation(c) => (engine::run(&TeleoperationRig { b: self, c }, observers), None),
        }
    }
}

/// Stage 1: both arms track the excitation reference under eq. (16) while each actuator's
/// sign-split RLS (7–15) learns from the encoder angles (one system, two independent arms).
#[derive(Debug)]
pub struct IdentificationRig<'a> {
    b: &'a TeleopBuilt,
    pd: &'a ExcitationPd<JOINTS>,
    reference: &'a JointSignals<JOINTS>,
    q0: Vector<JOINTS>,
    rls: &'a DeadZoneRls,
    stop_threshold: f64,
    stop_on_convergence: bool,
    min_accel: f64,
    received_torque: ReceivedTorque,
    exclude_saturated: bool,
}

/// Run state of [`IdentificationRig`].
#[derive(Debug)]
pub struct IdentificationContext {
    x: [State<JOINTS>; 2],
    noise: Noise,
    dv: [Differentiator<JOINTS>; 2],
    did: [Differentiator<JOINTS>; 2],
    rls: [[DeadZoneRlsState; JOINTS]; 2],
    converged_at: [[Option<f64>; JOINTS]; 2],
    direction_converged_at: [[[Option<f64>; 2]; JOINTS]; 2],
    taus: [Vector<JOINTS>; 2],
}

impl System for IdentificationRig<'_> {
    type Context = IdentificationContext;

    fn columns(&self) -> Vec<String> {
        columns(true)
    }

    fn timing(&self) -> Timing {
        self.b.timing()
    }

    fn context(&self) -> IdentificationContext {
        let (wv, _, wid) = self.b.windows;
        let period = self.b.period;
        IdentificationContext {
            x: [State { q: self.q0, dq: Vector::zeros() }; 2],
            noise: Noise::new(self.b.seed),
            dv: [Differentiator::<JOINTS>::new(period, wv); 2],
            did: [Differentiator::<JOINTS>::new(period, wid); 2],
            rls: [[self.rls.initial_state(); JOINTS]; 2],
            converged_at: [[None; JOINTS]; 2],
            direction_converged_at: [[[None; 2]; JOINTS]; 2],
            taus: [Vector::zeros(); 2],
        }
    }

    fn sample(&self, ctx: &mut IdentificationContext, k: usize, t: f64, row: &mut [f64]) {
        let b = self.b;
        let (rls, stop_threshold) = (self.rls, self.stop_threshold);
        let (qd, dqd, ddqd) = self.reference.eval(t);
        row[0] = t;
        for a in 0..2 {
            let qm = b.measure(a, &ctx.x[a].q, &mut ctx.noise);
            ctx.dv[a].push_angle(qm);
            ctx.did[a].push_angle(qm);
            let (dqm, _) = ctx.dv[a].backward();
            let tau_des = b.arm.with_friction(self.pd.torque(&b.arm, &qm, &dqm, &qd, &dqd, &ddqd), &dqm);
            let u = Vector::<JOINTS>::from_fn(|j, _| b.drive.command(tau_des[j], None));
            ctx.did[a].set_command(u);
            if let Some(al) = ctx.did[a].aligned(k + 1) {
                let y = received_torque(&b.arm, self.received_torque, &ctx.did[a]) / b.drive.gain;
                let y_floor = received_torque_floor(&b.arm.mass_matrix(&al.q), self.min_accel, b.drive.gain);
                for j in 0..JOINTS {
                    if self.stop_on_convergence && ctx.converged_at[a][j].is_some() {
                        continue;
                    }
                    let st = &mut ctx.rls[a][j];
                    rls.update_window_drive(
                        st,
                        al.u[j],
                        al.u_min[j],
                        al.u_max[j],
                        y[j],
                        y_floor[j],
                        al.dq[j],
                        b.drive.limit,
                        self.exclude_saturated,
                    );
                    if ctx.converged_at[a][j].is_none() && DeadZoneRls::converged(st, stop_threshold) {
                        ctx.converged_at[a][j] = Some(t);
                    }
                    for (d, s) in [&st.plus, &st.minus].into_iter().enumerate() {
                        if ctx.direction_converged_at[a][j][d].is_none() && Rls2::covariance_norm(s) < stop_threshold {
                            ctx.direction_converged_at[a][j][d] = Some(t);
                        }
                    }
                }
            }
            let tau = Vector::<JOINTS>::from_fn(|j, _| b.drive.torque(&b.truth[a][j], u[j]));
            ctx.taus[a] = tau;
            let x = &ctx.x[a];
            for j in 0..JOINTS {
                let c0 = 1 + a * 5 * JOINTS + 5 * j;
                row[c0..c0 + 5].copy_from_slice(&[x.q[j], x.dq[j], qd[j], u[j], tau[j]]);
                row[1 + 10 * JOINTS + a * JOINTS + j] = qm[j];
                let st = &ctx.rls[a][j];
                let e = DeadZoneRls::estimate(st);
                let pn = Rls2::covariance_norm(&st.plus).max(Rls2::covariance_norm(&st.minus));
                let c = 1 + 10 * JOINTS + 2 * JOINTS + (a * JOINTS + j) * 5;
                row[c..c + 5].copy_from_slice(&[e.slope_plus, e.offset_plus, e.slope_minus, e.offset_minus, pn]);
            }
        }
    }

    fn advance(&self, ctx: &mut IdentificationContext, t: f64, h: f64) {
        for a in 0..2 {
            ctx.x[a] = arm_step(&self.b.arm, t, &ctx.x[a], &ctx.taus[a], h, |_, _| Vector::zeros());
        }
    }

    fn check(&self, ctx: &IdentificationContext) -> Check {
        check_arms(&ctx.x, self.b.limits)
    }

    fn state(&self, ctx: &IdentificationContext) -> (Vec<f64>, Vec<f64>) {
        arms_state(&ctx.x)
    }
}

/// Stage 2: the master (driven by the operator), the slave (possibly touching the wall) and the
/// delayed channel between them, as one system.
#[derive(Debug)]
pub struct TeleoperationRig<'a> {
    b: &'a TeleopBuilt,
    c: &'a BuiltTeleop,
}

/// Run state of [`TeleoperationRig`].
#[derive(Debug)]
pub struct TeleoperationContext {
    x: [State<JOINTS>; 2],
    noise: Noise,
    dv: [Differentiator<JOINTS>; 2],
    da: [Differentiator<JOINTS>; 2],
    did: [Differentiator<JOINTS>; 2],
    m_to_s: DelayLine<[f64; 4], MAX_DELAY>,
    s_to_m: DelayLine<[f64; 4], MAX_DELAY>,
    sides: [SideState<JOINTS>; 2],
    taus: [Vector<JOINTS>; 2],
}

impl System for TeleoperationRig<'_> {
    type Context = TeleoperationContext;

    fn columns(&self) -> Vec<String> {
        columns(false)
    }

    fn timing(&self) -> Timing {
        self.b.timing()
    }

    fn context(&self) -> TeleoperationContext {
        let (b, c) = (self.b, self.c);
        let (wv, wa, wid) = b.windows;
        let init = [c.q0[0], c.q0[1], 0.0, 0.0];
        TeleoperationContext {
            x: [State { q: c.q0, dq: Vector::zeros() }; 2],
            noise: Noise::new(b.seed),
            dv: [Differentiator::<JOINTS>::new(b.period, wv); 2],
            da: [Differentiator::<JOINTS>::new(b.period, wa); 2],
            did: [Differentiator::<JOINTS>::new(b.period, wid); 2],
            m_to_s: DelayLine::new(c.delay, init).expect("delay validated"),
            s_to_m: DelayLine::new(c.delay, init).expect("delay validated"),
            sides: [c.smc.initial_state(), c.smc.initial_state()],
            taus: [Vector::zeros(); 2],
        }
    }

    fn sample(&self, ctx: &mut TeleoperationContext, k: usize, t: f64, row: &mut [f64]) {
        let (b, c) = (self.b, self.c);
        let mc = [c.smc.mc_master, c.smc.mc_slave];
        let base_meas = 1 + 10 * JOINTS;
        let base_ext = base_meas + 2 * JOINTS;
        row[0] = t;
        let mut meas = [(Vector::<JOINTS>::zeros(), Vector::<JOINTS>::zeros(), Vector::<JOINTS>::zeros()); 2];
        for a in 0..2 {
            let qm = b.measure(a, &ctx.x[a].q, &mut ctx.noise);
            ctx.dv[a].push_angle(qm);
            ctx.da[a].push_angle(qm);
            ctx.did[a].push_angle(qm);
            meas[a] = (qm, ctx.dv[a].backward().0, ctx.da[a].backward().1);
        }
        let pack = |m: &(Vector<JOINTS>, Vector<JOINTS>, Vector<JOINTS>)| [m.0[0], m.0[1], m.1[0], m.1[1]];
        let at_slave = ctx.m_to_s.push(pack(&meas[0]));
        let at_master = ctx.s_to_m.push(pack(&meas[1]));
        let idz_on = t >= c.idz_from;
        // (19–20) with q̈ = 0 before the causal window holds 2w + 1 angles, or not at all then.
        let feedback =
            c.acceleration_feedback && (c.acceleration_startup == AccelerationStartup::Zero || k >= 2 * b.windows.1);
        let (qh, _) = hand_target(c, t);
        let th = operator_torque(c, t, &ctx.x[0]);
        let te = environment_torque(&c.environment, &ctx.x[1]);
        for a in 0..2 {
            let (side, recv) = if a == 0 { (Side::Master, at_master) } else { (Side::Slave, at_slave) };
            let (oq, odq) = (Vector::<JOINTS>::new(recv[0], recv[1]), Vector::<JOINTS>::new(recv[2], recv[3]));
            let (q, dq, ddq) = meas[a];
            let out = c.smc.side_update(side, &mut ctx.sides[a], &q, &dq, &oq, &odq);
            let mut tau_des = out.tau1;
            if feedback {
                tau_des += b.arm.with_friction(acceleration_feedback(&b.arm, &mc[a], &q, &dq, &ddq), &dq);
            }
            let u = Vector::<JOINTS>::from_fn(|j, _| {
                b.drive.command(tau_des[j], if idz_on { Some(&c.estimates[a][j]) } else { None })
            });
            let applied_est = Vector::<JOINTS>::from_fn(|j, _| b.drive.torque(&c.estimates[a][j], u[j]));
            ctx.did[a].set_command(applied_est);
            let that = match ctx.did[a].aligned(k + 1) {
                Some(al) => {
                    let th = Vector::<JOINTS>::from_fn(|j, _| {
                        interaction_torque(&b.arm, &al.q, &al.dq, &al.ddq, j, al.u[j])
                    });
                    b.arm.with_friction(th, &al.dq)
                }
                None => Vector::zeros(),
            };
            let tau = Vector::<JOINTS>::from_fn(|j, _| b.drive.torque(&b.truth[a][j], u[j]));
            ctx.taus[a] = tau;
            let x0 = &ctx.x[0];
            let x = &ctx.x[a];
            for j in 0..JOINTS {
                let qref = if a == 0 { if c.active[j] { qh[j] } else { x0.q[j] } } else { x0.q[j] };
                let c0 = 1 + a * 5 * JOINTS + 5 * j;
                row[c0..c0 + 5].copy_from_slice(&[x.q[j], x.dq[j], qref, u[j], tau[j]]);
                row[base_meas + a * JOINTS + j] = q[j];
                row[base_ext + (2 + a) * JOINTS + j] = that[j];
            }
        }
        for j in 0..JOINTS {
            row[base_ext + j] = th[j];
            row[base_ext + JOINTS + j] = te[j];
        }
        row[base_ext + 4 * JOINTS] = if idz_on { 1.0 } else { 0.0 };
    }

    fn advance(&self, ctx: &mut TeleoperationContext, t: f64, h: f64) {
        let (b, c) = (self.b, self.c);
        ctx.x[0] = arm_step(&b.arm, t, &ctx.x[0], &ctx.taus[0], h, |tt, s| operator_torque(c, tt, s));
        ctx.x[1] = arm_step(&b.arm, t, &ctx.x[1], &ctx.taus[1], h, |_, s| environment_torque(&c.environment, s));
    }

    fn check(&self, ctx: &TeleoperationContext) -> Check {
        check_arms(&ctx.x, self.b.limits)
    }

    fn state(&self, ctx: &TeleoperationContext) -> (Vec<f64>, Vec<f64>) {
        arms_state(&ctx.x)
    }
}

/// The received torque `y` (eq. 8) of the differentiator's aligned window \[N·m\], friction known
/// to the identifier included (zeros until the window is full).
#[inline]
pub fn received_torque(arm: &TeleopArm, how: ReceivedTorque, d: &Differentiator<JOINTS>) -> Vector<JOINTS> {
    windowed_received_torque(how, arm, d, |v| arm.with_friction(Vector::zeros(), v)).unwrap_or_else(Vector::zeros)
}

/// The largest received torque `|y_j|` (in command units) that an error of `min_accel` \[rad/s²\]
/// in every differentiated `q̈_k` can fake: `min_accel · Σ_k |M_jk| / gain` (the noise floor of
/// the evidence gate, [`dzlab_core::estimator::Gate::Evidence`]).
pub fn received_torque_floor(mass: &dzlab_core::Matrix<JOINTS>, min_accel: f64, gain: f64) -> Vector<JOINTS> {
    Vector::<JOINTS>::from_fn(|j, _| min_accel * (0..JOINTS).map(|k| mass[(j, k)].abs()).sum::<f64>() / gain)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_streams_are_per_channel_and_pinned() {
        let draws = |seed: u64, arm: usize, j: usize, n: usize| {
            let mut g = Noise::new(seed);
            (0..n).map(|_| g.normal(arm, j)).collect::<Vec<f64>>()
        };
        // Reproducible, and each channel's draws do not depend on the other channels' use.
        let mut g = Noise::new(1);
        let interleaved: Vec<f64> = (0..100).map(|_| (g.normal(1, 0), g.normal(0, 0)).1).collect();
        assert_eq!(interleaved, draws(1, 0, 0, 100));
        // Four distinct streams, and seeds have their own.
        let all: Vec<Vec<f64>> = (0..4).map(|c| draws(1, c / 2, c % 2, 8)).collect();
        for a in 0..4 {
            for b in a + 1..4 {
                assert_ne!(all[a], all[b], "channels {a} and {b}");
            }
        }
        assert_ne!(draws(2, 0, 0, 8), all[0]);
        // Roughly standard normal.
        let x = draws(7, 1, 1, 20_000);
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (x.len() - 1) as f64;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.04, "mean {mean} var {var}");
        // The stream is pinned (docs/guide/study-b-teleop.md, encoder noise): a change of generator or of rand's ChaCha12
        // would change noisy traces, and must be deliberate.
        assert_eq!(draws(1, 0, 0, 3).iter().map(|v| v.to_bits()).collect::<Vec<_>>(), PINNED);
    }

    const PINNED: [u64; 3] = [4606012371820786490, 4605953284032622273, 13833323674440981369];

    /// The built-in stage 2 with `set`, built.
    fn stage2(set: &[&str]) -> TeleopBuilt {
        let path = "scenarios/teleop_stage2.toml";
        let (text, file) = (crate::builtin::get(path).unwrap(), crate::builtin::label(path));
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        let sc = super::super::TeleopScenario::from_toml_str(text, &file, &set).unwrap_or_else(|e| panic!("{e}"));
        sc.build(std::path::Path::new(&file)).unwrap_or_else(|e| panic!("{e}"))
    }

    fn teleop(b: &TeleopBuilt) -> &BuiltTeleop {
        match &b.mode {
            BuiltMode::Teleoperation(c) => c,
            BuiltMode::Identification { .. } => panic!("stage 2"),
        }
    }

    #[test]
    fn absolute_hand_damping_is_minus_b_times_the_master_velocity() {
        let both = "operator.active=[true, true]";
        let (abs, rel) = (stage2(&[both, "operator.damping_form=\"absolute\""]), stage2(&[both]));
        let (ca, cr) = (teleop(&abs), teleop(&rel));
        assert_eq!((ca.damping_form, cr.damping_form), (HandDamping::Absolute, HandDamping::Relative));
        // A known state, within the torque bound (0.6 N m): k = [0.6, 0.4], b = [0.03, 0.02].
        let x = State { q: Vector::<JOINTS>::new(0.1, 0.6), dq: Vector::<JOINTS>::new(0.3, -0.2) };
        let t = 1.0;
        let (qh, dqh, _) = ca.intent.eval(t);
        let want = [0.6 * (qh[0] - 0.1) - 0.03 * 0.3, 0.4 * (qh[1] - 0.6) + 0.02 * 0.2];
        let got = operator_torque(ca, t, &x);
        for j in 0..JOINTS {
            assert!(want[j].abs() < 0.6, "unclamped: {want:?}");
            assert!((got[j] - want[j]).abs() < 1e-15, "joint {j}: {} vs {}", got[j], want[j]);
        }
        // The relative form adds B q̇_h: the two differ by exactly that.
        let r = operator_torque(cr, t, &x);
        assert!(((r[0] - got[0]) - 0.03 * dqh[0]).abs() < 1e-15 && ((r[1] - got[1]) - 0.02 * dqh[1]).abs() < 1e-15);
        assert!(dqh.norm() > 0.1, "the intended motion moves at t = 1 s");
    }

    #[test]
    fn the_hand_target_ramps_from_the_initial_pose() {
        // Start away from the intended motion's start (0, 0.5 rad), ramp over 2 s.
        let start = "initial.q=[0.3, -0.2]";
        let b = stage2(&[start, "operator.ramp=2.0"]);
        let c = teleop(&b);
        let q0 = Vector::<JOINTS>::new(0.3, -0.2);
        assert_eq!(hand_target(c, 0.0).0, q0, "at t = 0 the target is the initial pose");
        let (qh, dqh, _) = c.intent.eval(1.0);
        let (q, dq) = hand_target(c, 1.0);
        assert!((q - (q0 + (qh - q0) * 0.5)).norm() < 1e-15, "half way at t = ramp / 2");
        assert!((dq - (dqh * 0.5 + (qh - q0) / 2.0)).norm() < 1e-15, "its velocity");
        let (qh, dqh, _) = c.intent.eval(2.5);
        assert_eq!(hand_target(c, 2.5), (qh, dqh), "the intended motion itself after the ramp");
        // Without a ramp the target is the intended motion from t = 0.
        let b0 = stage2(&[start]);
        let (qh0, _, _) = teleop(&b0).intent.eval(0.0);
        assert_eq!(hand_target(teleop(&b0), 0.0).0, qh0);
        assert_ne!(qh0, q0);
        // The trace's m_qref (the hand target on the active joint 2) ramps.
        let tr = b.run().trace;
        let (t, qref) = (tr.column("t"), tr.column("m_qref_2"));
        assert_eq!(qref[0], -0.2);
        let k = t.iter().position(|&x| x >= 1.0 - 1e-12).unwrap();
        let (qh, _, _) = c.intent.eval(t[k]);
        assert!((qref[k] - (-0.2 + (qh[1] + 0.2) * t[k] / 2.0)).abs() < 1e-12);
    }

    #[test]
    fn feedback_off_at_startup_applies_no_acceleration_feedback_until_the_window_is_full() {
        // Exact angles, so the arms' first motion shows in q̇ (and in C(q, q̇) q̇) at once.
        let base = ["sensor.ppr=0", "duration=0.1"];
        let run = |extra: &str| stage2(&[base[0], base[1], extra]).run().trace;
        let off = run("controller.passivity.acceleration_startup=\"feedback_off\"");
        let none = run("controller.passivity.acceleration_feedback=false");
        let zero = run("controller.passivity.acceleration_startup=\"zero\"");
        let w = 2; // sensor.acceleration_window of the built-in file
        let u = ["m_u_1", "m_u_2", "s_u_1", "s_u_2"];
        let rows = |tr: &Trace, k: usize| u.iter().map(|c| tr.column(c)[k]).collect::<Vec<f64>>();
        for k in 0..2 * w {
            assert_eq!(rows(&off, k), rows(&none, k), "sample {k}: no feedback before q̈ exists");
        }
        assert_ne!(rows(&off, 2 * w), rows(&none, 2 * w), "the feedback starts at sample 2w");
        // The default uses q̈ = 0, i.e. C(q, q̇) q̇, before then: not the same commands.
        assert!((1..2 * w).any(|k| rows(&zero, k) != rows(&none, k)), "q̈ = 0 still feeds back C q̇");
    }
}
