//! # The two stages' simulation loops
//!
//! Per control tick `k` (`t_k = k T`, the t = 0 convention of [`crate::simulator`]):
//!
//! 1. every encoder is read: `q_meas = Encoder(q(t_k) + noise)`; the differentiators take it;
//! 2. **stage 1**: eq. (16) with the measured angle and causal velocity gives `τ`, the drive
//!    command `u = τ / gain`; the identification differentiator's time-aligned window (sample
//!    `k − w`) feeds `y = row_j(M q̈ + C q̇) / gain` and `τ̄` to each actuator's RLS.
//!    **stage 2**: each side sends its `(q_meas, q̇)` into the channel and receives the other's,
//!    `d` samples old; it computes `τ_{i.1}` (locked/shape SMC) plus the acceleration feedback
//!    (19–20) and the command `u = IDZ(τ / gain)` (IDZ on) or `τ / gain` (off);
//! 3. the row is recorded;
//! 4. the commands are held while both plants take `T / h` RK4 steps; the operator torque `T_h`
//!    and the environment torque `T_E` are evaluated at every RK4 stage from the stage's state.
//!
//! Trace columns: `t`, then for `m_` and `s_` and each joint `q_j, dq_j, qref_j, u_j, tau_j`
//! (true angle and velocity, reference, drive command \[%\], joint torque from the drive
//! \[N·m\]); then `m_qmeas_j, s_qmeas_j` (encoder readings). Stage 1 adds per arm and joint the
//! estimates `mp_j, hp_j, mm_j, hm_j` (`m⁺, h⁺, m⁻, h⁻`) and `pn_j` (the larger `‖P‖_F`);
//! `qref` is `q_d`. Stage 2 adds `m_th_j` (true operator torque), `s_te_j` (true environment
//! torque), `m_th_hat_j`, `s_te_hat_j` (eqs. 50–51, which refer to sample `k − w_id`: the
//! centred differences lag by the identification window) and `idz` (0/1); `m_qref` is the
//! operator's intended motion, `s_qref` the master's angle.

use super::{BuiltMode, BuiltTeleop, EnvironmentSpec, JOINTS, TeleopBuilt};
use crate::plant::State;
use crate::simulator::Termination;
use crate::trace::Trace;
use dzlab_core::Vector;
use dzlab_core::control::teleop::{Side, acceleration_feedback, interaction_torque};
use dzlab_core::dynamics::{Manipulator, TwoLinkArm};
use dzlab_core::estimator::{DeadZoneEstimate, DeadZoneRls, DeadZoneRlsState, Rls2};
use dzlab_core::sensor::{DelayLine, Differentiator};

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

/// Deterministic xorshift64* with Box–Muller normals (encoder noise).
#[derive(Debug, Clone)]
pub struct Noise {
    s: u64,
    spare: Option<f64>,
}

impl Noise {
    /// Seeded generator (seed 0 is remapped).
    pub fn new(seed: u64) -> Self {
        Self { s: seed ^ 0x9E37_79B9_7F4A_7C15 | 1, spare: None }
    }
    fn uniform(&mut self) -> f64 {
        self.s ^= self.s >> 12;
        self.s ^= self.s << 25;
        self.s ^= self.s >> 27;
        ((self.s.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(x) = self.spare.take() {
            return x;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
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
/// evaluated at each stage.
#[inline]
fn rk4<F: Fn(f64, &State<JOINTS>) -> Vector<JOINTS>>(
    arm: &TwoLinkArm,
    t: f64,
    x: &State<JOINTS>,
    tau: &Vector<JOINTS>,
    h: f64,
    ext: F,
) -> State<JOINTS> {
    let f = |tt: f64, s: &State<JOINTS>| (s.dq, arm.forward_dynamics(&s.q, &s.dq, &(tau + ext(tt, s))));
    let (k1q, k1v) = f(t, x);
    let x2 = State { q: x.q + k1q * (0.5 * h), dq: x.dq + k1v * (0.5 * h) };
    let (k2q, k2v) = f(t + 0.5 * h, &x2);
    let x3 = State { q: x.q + k2q * (0.5 * h), dq: x.dq + k2v * (0.5 * h) };
    let (k3q, k3v) = f(t + 0.5 * h, &x3);
    let x4 = State { q: x.q + k3q * h, dq: x.dq + k3v * h };
    let (k4q, k4v) = f(t + h, &x4);
    let w = h / 6.0;
    State { q: x.q + (k1q + (k2q + k3q) * 2.0 + k4q) * w, dq: x.dq + (k1v + (k2v + k3v) * 2.0 + k4v) * w }
}

fn check(x: &State<JOINTS>, t: f64, limits: (f64, f64)) -> Option<Termination> {
    let v = |a: &Vector<JOINTS>| a.iter().copied().collect::<Vec<_>>();
    if !x.q.iter().chain(x.dq.iter()).all(|v| v.is_finite()) {
        return Some(Termination::NonFinite { t, what: "plant state", q: v(&x.q), dq: v(&x.dq) });
    }
    if x.q.amax() > limits.0 || x.dq.amax() > limits.1 {
        return Some(Termination::Diverged { t, q: v(&x.q), dq: v(&x.dq) });
    }
    None
}

/// Operator torque on the master (see `OperatorSpec`).
#[inline]
pub fn operator_torque(c: &BuiltTeleop, t: f64, x: &State<JOINTS>) -> Vector<JOINTS> {
    let (qh, dqh, _) = c.intent.eval(t);
    Vector::<JOINTS>::from_fn(|j, _| {
        if c.active[j] {
            let f = c.stiffness[j] * (qh[j] - x.q[j]) + c.damping[j] * (dqh[j] - x.dq[j]);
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
    fn measure(&self, q: &Vector<JOINTS>, noise: &mut Noise) -> Vector<JOINTS> {
        Vector::<JOINTS>::from_fn(|j, _| {
            let n = if self.noise_std > 0.0 { self.noise_std * noise.normal() } else { 0.0 };
            self.encoder.measure(q[j] + n)
        })
    }

    /// Runs the scenario.
    pub fn run(&self) -> TeleopRun {
        match &self.mode {
            BuiltMode::Identification { .. } => self.run_identification(),
            BuiltMode::Teleoperation(c) => self.run_teleoperation(c),
        }
    }

    fn run_identification(&self) -> TeleopRun {
        let BuiltMode::Identification { pd, reference, q0, rls, stop_threshold, stop_on_convergence } = &self.mode
        else {
            unreachable!("identification mode")
        };
        let mut trace = Trace::with_capacity(columns(true), self.periods + 1);
        let mut row = vec![0.0; trace.width()];
        let mut noise = Noise::new(self.seed);
        let h = self.period / self.substeps as f64;
        let (wv, _, wid) = self.windows;
        let mut x = [State { q: *q0, dq: Vector::zeros() }; 2];
        let mut dv = [Differentiator::<JOINTS>::new(self.period, wv); 2];
        let mut did = [Differentiator::<JOINTS>::new(self.period, wid); 2];
        let mut st: [[DeadZoneRlsState; JOINTS]; 2] = [[rls.initial_state(); JOINTS]; 2];
        let mut conv: [[Option<f64>; JOINTS]; 2] = [[None; JOINTS]; 2];
        let mut dconv: [[[Option<f64>; 2]; JOINTS]; 2] = [[[None; 2]; JOINTS]; 2];
        let mut termination = Termination::Completed;
        'outer: for k in 0..=self.periods {
            let t = k as f64 * self.period;
            let (qd, dqd, ddqd) = reference.eval(t);
            row[0] = t;
            let mut taus = [Vector::<JOINTS>::zeros(); 2];
            for a in 0..2 {
                let qm = self.measure(&x[a].q, &mut noise);
                dv[a].push_angle(qm);
                did[a].push_angle(qm);
                let (dqm, _) = dv[a].backward();
                let tau_des = pd.torque(&self.arm, &qm, &dqm, &qd, &dqd, &ddqd);
                let u = Vector::<JOINTS>::from_fn(|j, _| self.drive.command(tau_des[j], None));
                did[a].set_command(u);
                if let Some(al) = did[a].aligned(k + 1) {
                    let tm = self.arm.terms(&al.q, &al.dq);
                    let y = (tm.mass * al.ddq + tm.coriolis * al.dq) / self.drive.gain;
                    for j in 0..JOINTS {
                        if *stop_on_convergence && conv[a][j].is_some() {
                            continue;
                        }
                        rls.update_window(&mut st[a][j], al.u[j], al.u_min[j], al.u_max[j], y[j], al.dq[j]);
                        if conv[a][j].is_none() && DeadZoneRls::converged(&st[a][j], *stop_threshold) {
                            conv[a][j] = Some(t);
                        }
                        for (d, s) in [&st[a][j].plus, &st[a][j].minus].into_iter().enumerate() {
                            if dconv[a][j][d].is_none() && Rls2::covariance_norm(s) < *stop_threshold {
                                dconv[a][j][d] = Some(t);
                            }
                        }
                    }
                }
                let tau = Vector::<JOINTS>::from_fn(|j, _| self.drive.torque(&self.truth[a][j], u[j]));
                taus[a] = tau;
                for j in 0..JOINTS {
                    let b = 1 + a * 5 * JOINTS + 5 * j;
                    row[b..b + 5].copy_from_slice(&[x[a].q[j], x[a].dq[j], qd[j], u[j], tau[j]]);
                    row[1 + 10 * JOINTS + a * JOINTS + j] = qm[j];
                    let e = DeadZoneRls::estimate(&st[a][j]);
                    let pn = Rls2::covariance_norm(&st[a][j].plus).max(Rls2::covariance_norm(&st[a][j].minus));
                    let c = 1 + 10 * JOINTS + 2 * JOINTS + (a * JOINTS + j) * 5;
                    row[c..c + 5].copy_from_slice(&[e.slope_plus, e.offset_plus, e.slope_minus, e.offset_minus, pn]);
                }
            }
            trace.push(&row);
            if k == self.periods {
                break;
            }
            for a in 0..2 {
                for i in 0..self.substeps {
                    let ts = t + i as f64 * h;
                    x[a] = rk4(&self.arm, ts, &x[a], &taus[a], h, |_, _| Vector::zeros());
                    if let Some(term) = check(&x[a], ts + h, self.limits) {
                        termination = term;
                        break 'outer;
                    }
                }
            }
        }
        let identification = Identification {
            estimates: core::array::from_fn(|a| core::array::from_fn(|j| DeadZoneRls::estimate(&st[a][j]))),
            confidence: core::array::from_fn(|a| core::array::from_fn(|j| DeadZoneRls::confidence(&st[a][j]))),
            converged_at: conv,
            direction_converged_at: dconv,
            samples: core::array::from_fn(|a| {
                core::array::from_fn(|j| (st[a][j].plus.samples, st[a][j].minus.samples))
            }),
        };
        TeleopRun { trace, termination, identification: Some(identification) }
    }

    fn run_teleoperation(&self, c: &BuiltTeleop) -> TeleopRun {
        let mut trace = Trace::with_capacity(columns(false), self.periods + 1);
        let mut row = vec![0.0; trace.width()];
        let mut noise = Noise::new(self.seed);
        let h = self.period / self.substeps as f64;
        let (wv, wa, wid) = self.windows;
        let mut x = [State { q: c.q0, dq: Vector::zeros() }; 2];
        let mut dv = [Differentiator::<JOINTS>::new(self.period, wv); 2];
        let mut da = [Differentiator::<JOINTS>::new(self.period, wa); 2];
        let mut did = [Differentiator::<JOINTS>::new(self.period, wid); 2];
        let init = [c.q0[0], c.q0[1], 0.0, 0.0];
        let mut m_to_s = DelayLine::<[f64; 4], MAX_DELAY>::new(c.delay, init).expect("delay validated");
        let mut s_to_m = DelayLine::<[f64; 4], MAX_DELAY>::new(c.delay, init).expect("delay validated");
        let mut sides = [c.smc.initial_state(), c.smc.initial_state()];
        let mc = [c.smc.mc_master, c.smc.mc_slave];
        let mut termination = Termination::Completed;
        let base_meas = 1 + 10 * JOINTS;
        let base_ext = base_meas + 2 * JOINTS;
        'outer: for k in 0..=self.periods {
            let t = k as f64 * self.period;
            row[0] = t;
            let mut meas = [(Vector::<JOINTS>::zeros(), Vector::<JOINTS>::zeros(), Vector::<JOINTS>::zeros()); 2];
            for a in 0..2 {
                let qm = self.measure(&x[a].q, &mut noise);
                dv[a].push_angle(qm);
                da[a].push_angle(qm);
                did[a].push_angle(qm);
                meas[a] = (qm, dv[a].backward().0, da[a].backward().1);
            }
            let pack = |m: &(Vector<JOINTS>, Vector<JOINTS>, Vector<JOINTS>)| [m.0[0], m.0[1], m.1[0], m.1[1]];
            let at_slave = m_to_s.push(pack(&meas[0]));
            let at_master = s_to_m.push(pack(&meas[1]));
            let idz_on = t >= c.idz_from;
            let (qh, _, _) = c.intent.eval(t);
            let th = operator_torque(c, t, &x[0]);
            let te = environment_torque(&c.environment, &x[1]);
            let mut taus = [Vector::<JOINTS>::zeros(); 2];
            for a in 0..2 {
                let (side, recv) = if a == 0 { (Side::Master, at_master) } else { (Side::Slave, at_slave) };
                let (oq, odq) = (Vector::<JOINTS>::new(recv[0], recv[1]), Vector::<JOINTS>::new(recv[2], recv[3]));
                let (q, dq, ddq) = meas[a];
                let out = c.smc.side_update(side, &mut sides[a], &q, &dq, &oq, &odq);
                let mut tau_des = out.tau1;
                if c.acceleration_feedback {
                    tau_des += acceleration_feedback(&self.arm, &mc[a], &q, &dq, &ddq);
                }
                let u = Vector::<JOINTS>::from_fn(|j, _| {
                    self.drive.command(tau_des[j], if idz_on { Some(&c.estimates[a][j]) } else { None })
                });
                let applied_est = Vector::<JOINTS>::from_fn(|j, _| self.drive.torque(&c.estimates[a][j], u[j]));
                did[a].set_command(applied_est);
                let that = match did[a].aligned(k + 1) {
                    Some(al) => Vector::<JOINTS>::from_fn(|j, _| {
                        interaction_torque(&self.arm, &al.q, &al.dq, &al.ddq, j, al.u[j])
                    }),
                    None => Vector::zeros(),
                };
                let tau = Vector::<JOINTS>::from_fn(|j, _| self.drive.torque(&self.truth[a][j], u[j]));
                taus[a] = tau;
                for j in 0..JOINTS {
                    let qref = if a == 0 { if c.active[j] { qh[j] } else { x[0].q[j] } } else { x[0].q[j] };
                    let b = 1 + a * 5 * JOINTS + 5 * j;
                    row[b..b + 5].copy_from_slice(&[x[a].q[j], x[a].dq[j], qref, u[j], tau[j]]);
                    row[base_meas + a * JOINTS + j] = q[j];
                    row[base_ext + (2 + a) * JOINTS + j] = that[j];
                }
            }
            for j in 0..JOINTS {
                row[base_ext + j] = th[j];
                row[base_ext + JOINTS + j] = te[j];
            }
            row[base_ext + 4 * JOINTS] = if idz_on { 1.0 } else { 0.0 };
            trace.push(&row);
            if !taus.iter().all(|v| v.iter().all(|x| x.is_finite())) {
                let v = |a: &Vector<JOINTS>| a.iter().copied().collect::<Vec<_>>();
                termination = Termination::NonFinite { t, what: "controller output", q: v(&x[0].q), dq: v(&x[0].dq) };
                break;
            }
            if k == self.periods {
                break;
            }
            for i in 0..self.substeps {
                let ts = t + i as f64 * h;
                x[0] = rk4(&self.arm, ts, &x[0], &taus[0], h, |tt, s| operator_torque(c, tt, s));
                x[1] = rk4(&self.arm, ts, &x[1], &taus[1], h, |_, s| environment_torque(&c.environment, s));
                for a in 0..2 {
                    if let Some(term) = check(&x[a], ts + h, self.limits) {
                        termination = term;
                        break 'outer;
                    }
                }
            }
        }
        TeleopRun { trace, termination, identification: None }
    }
}
