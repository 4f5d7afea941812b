//! # The identified servo pendulum as the engine's plant (issue 24, compensation study)
//!
//! [`ServoPlant`] is a [`ContinuousPlant<1>`] whose input is the **winding voltage** `u` \[V\]
//! (the actuator chain's output: a controller's voltage after the `±V_in` saturation), and whose
//! step is the replay's ([`ServoModel::step`]: DC motor, gravity, friction budget, stiction step,
//! BAM's semi-implicit step — the same code, not a copy). The motor is always on (PWM mode with
//! torque enabled). One engine sub-step is one servo step: the sub-step `h` is the step `dt` the
//! model was identified with (the fitted scenarios' `bench.dt` = 5 ms; the study checks it).
//!
//! State: `q` \[rad\] from hanging down, `q̇` \[rad/s\]; `u > 0` drives `q` positive.
//!
//! [`ServoFirmwarePlant`] is the same servo in **position mode** (`[actuator.firmware]`): its
//! input is the goal angle \[rad\], and the servo's firmware loop runs inside it at every step on
//! the simulated state, as in `dzlab replay` ([`crate::servo_replay`]): `u = V_in · duty`,
//! `duty = clip(k_p g_e (goal − (q + τ q̇)), ±d_max)` ([`ServoFirmware::voltage`] and
//! [`ServoFirmware::seen_position`]), no voltage at all (bridge open) while `torque_enable` is
//! false; then the same [`ServoModel::step`].
use crate::plant::{ContinuousPlant, State};
use crate::servo_replay::{Pendulum, ServoModel, Supply};
use dzlab_core::Vector;
use dzlab_core::actuator::ServoFirmware;

/// The servo on its pendulum bench, voltage in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoPlant {
    /// The servo model (motor, friction budget, bench offset; its firmware fields are unused: the
    /// controller commands the voltage).
    pub model: ServoModel,
    /// The pendulum.
    pub bench: Pendulum,
}

impl ContinuousPlant<1> for ServoPlant {
    /// Nothing: the plant has no disturbance of its own.
    type Cursor = ();

    fn cursor(&self, _h: f64) {}

    #[inline]
    fn step(&self, _: &mut (), _t: f64, x: &State<1>, u: &Vector<1>, h: f64) -> State<1> {
        let inertia = self.model.inertia(&self.bench);
        let (q, dq) = self.model.step(&self.bench, inertia, h, x.q[0], x.dq[0], Some(u[0]));
        State { q: Vector::<1>::new(q), dq: Vector::<1>::new(dq) }
    }
}

/// What a log gives the firmware besides the goal, one entry per control sample (`[reference]
/// kind = "log"`).
#[derive(Debug, Clone, PartialEq)]
pub struct FirmwareLogInputs {
    /// Motor on (false: bridge open).
    pub torque_enable: Vec<bool>,
    /// Measured supply `input_volts` \[V\] (used with [`Supply::Measured`]).
    pub input_volts: Vec<f64>,
}

/// The servo on its pendulum in position mode: goal angle in, firmware loop inside (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ServoFirmwarePlant {
    /// The servo on its pendulum (its model's `supply` says where `V_in` comes from).
    pub servo: ServoPlant,
    /// The firmware's loop: `k_p`, `g_e` and `d_max` (the model's `error_gain`, `max_duty`).
    pub firmware: ServoFirmware,
    /// The nominal supply `V_in` \[V\] (with [`Supply::Nominal`]).
    pub v_in: f64,
    /// The log's torque-enable and measured supply per control sample (`None`: the motor always
    /// on, the nominal supply); after its last entry the last one holds.
    pub log: Option<FirmwareLogInputs>,
    /// Plant steps per control period (which control sample a step belongs to).
    pub substeps: usize,
}

impl ServoFirmwarePlant {
    /// The supply \[V\] and torque-enable of control sample `k`.
    #[inline]
    fn inputs(&self, k: usize) -> (f64, bool) {
        match &self.log {
            None => (self.v_in, true),
            Some(l) => {
                let i = k.min(l.torque_enable.len() - 1);
                let v = match self.servo.model.supply {
                    Supply::Nominal => self.v_in,
                    Supply::Measured => l.input_volts[i],
                };
                (v, l.torque_enable[i])
            }
        }
    }
}

impl ContinuousPlant<1> for ServoFirmwarePlant {
    /// The number of steps taken so far.
    type Cursor = usize;

    fn cursor(&self, _h: f64) -> usize {
        0
    }

    #[inline]
    fn step(&self, steps: &mut usize, _t: f64, x: &State<1>, goal: &Vector<1>, h: f64) -> State<1> {
        let (v_in, torque_enable) = self.inputs(*steps / self.substeps.max(1));
        *steps += 1;
        let (q, dq) = (x.q[0], x.dq[0]);
        let model = &self.servo.model;
        let seen = ServoFirmware::seen_position(q, dq, model.position_lead);
        let u = self.firmware.voltage(goal[0], seen, v_in, torque_enable);
        let inertia = model.inertia(&self.servo.bench);
        let (q, dq) = model.step(&self.servo.bench, inertia, h, q, dq, u);
        State { q: Vector::<1>::new(q), dq: Vector::<1>::new(dq) }
    }
}
