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
use crate::plant::{ContinuousPlant, State};
use crate::servo_replay::{Pendulum, ServoModel};
use dzlab_core::Vector;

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
