//! # Voltage-commanding controllers for a servo driven in PWM mode (issue 24)
//!
//! A hobby servo in PWM (voltage) mode takes a winding voltage `u` \[V\], not a torque. Two
//! controllers here command that voltage:
//!
//! - [`FirmwareLoop`]: the servo's own position loop ([`ServoFirmware`]) as a [`Controller`]:
//!   `u_j = V_in · clip(k_p g_e (q_d,j − q_j), ±d_max)` — the baseline the compensators are
//!   compared with (the motor is always on: `torque_enable = true`);
//! - [`VoltageDrive`]: any torque controller (PD, SMC, RASMC with their nominal rigid-body model)
//!   followed by the **nominal motor inverse**, the one stated stage that turns a torque request
//!   `τ` \[N·m\] into a voltage: inverting [`DcMotor::torque`] (`τ = N k_t (u − k_t N q̇)/R`) at the
//!   measured speed,
//!
//!   `u = R τ / (N k_t) + k_t N q̇`
//!
//!   with the nominal `k_t`, `R`, `N` (back-EMF compensation included). The motor's armature is
//!   not part of it (it is inertia, which the torque law's nominal model either holds or not).
//!
//! Neither clips: the supply limit `±V_in` is the actuator chain's [`Saturation`](crate::actuator::Saturation)
//! (the firmware's own duty clip keeps its output inside it anyway).
//!
//! Sign convention: `u > 0` drives `q` positive (as [`DcMotor`]); `e = q_d − q`.
use super::{Controller, Sample};
use crate::actuator::{DcMotor, ServoFirmware};
use crate::error::positive;
use crate::{ParamError, Real, Vector};

/// The servo firmware's P loop on every joint, commanding the winding voltage \[V\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirmwareLoop {
    /// The firmware law (gain `k_p` in register units, error gain, duty limit).
    pub firmware: ServoFirmware,
    /// Supply voltage `V_in` \[V\] the duty multiplies, > 0.
    pub supply: Real,
}

impl FirmwareLoop {
    /// Validated constructor.
    pub fn new(firmware: ServoFirmware, supply: Real) -> Result<Self, ParamError> {
        positive("supply", supply, "> 0 (V)")?;
        Ok(Self { firmware, supply })
    }
}

impl<const N: usize> Controller<N> for FirmwareLoop {
    type State = ();

    fn initial_state(&self) {}

    /// `u_j = V_in · duty(q_d,j, q_j)` \[V\] ([`ServoFirmware::voltage`] with the motor on).
    #[inline]
    fn update(&self, _: &mut (), y: &Sample<N>) -> Vector<N> {
        Vector::<N>::from_fn(|j, _| self.firmware.voltage(y.q_ref[j], y.q[j], self.supply, true).unwrap_or(0.0))
    }
}

/// The nominal motor inverse `u = R τ / (N k_t) + k_t N q̇` \[V\] of [`DcMotor::torque`]: the
/// voltage that makes `motor` deliver the joint torque `tau` \[N·m\] at the joint speed `dq`
/// \[rad/s\] (no current limit, no saturation).
#[inline]
pub fn motor_inverse(motor: &DcMotor, tau: Real, dq: Real) -> Real {
    let n = motor.gear_ratio;
    motor.resistance * tau / (n * motor.k_t) + motor.k_t * (n * dq)
}

/// A torque controller `C` behind the nominal motor inverse ([`motor_inverse`]): commands the
/// winding voltage \[V\] that the nominal motor needs to deliver `C`'s torque request.
#[derive(Debug, Clone, PartialEq)]
pub struct VoltageDrive<C> {
    /// The torque law (its command is a joint torque \[N·m\]).
    pub torque: C,
    /// The nominal motor it inverts (the controller's knowledge, not the plant's).
    pub motor: DcMotor,
}

impl<C> VoltageDrive<C> {
    /// Wraps `torque` behind the inverse of the (validated) nominal `motor`.
    pub fn new(torque: C, motor: DcMotor) -> Self {
        Self { torque, motor }
    }

    /// The voltages for the torques `tau` at the measured speeds of `y`.
    #[inline]
    fn volts<const N: usize>(&self, tau: &Vector<N>, y: &Sample<N>) -> Vector<N> {
        Vector::<N>::from_fn(|j, _| motor_inverse(&self.motor, tau[j], y.dq[j]))
    }
}

impl<const N: usize, C: Controller<N>> Controller<N> for VoltageDrive<C> {
    type State = C::State;

    fn initial_state(&self) -> C::State {
        self.torque.initial_state()
    }

    #[inline]
    fn update(&self, st: &mut C::State, y: &Sample<N>) -> Vector<N> {
        let tau = self.torque.update(st, y);
        self.volts(&tau, y)
    }

    #[inline]
    fn command(&self, st: &mut C::State, y: &Sample<N>) -> Vector<N> {
        let tau = self.torque.command(st, y);
        self.volts(&tau, y)
    }

    #[inline]
    fn adapt(&self, st: &mut C::State, y: &Sample<N>) {
        self.torque.adapt(st, y)
    }

    fn preview_samples(&self) -> usize {
        self.torque.preview_samples()
    }

    fn diagnostic_names(&self) -> &'static [&'static str] {
        self.torque.diagnostic_names()
    }

    fn diagnostics(&self, st: &C::State, out: &mut [Real]) {
        self.torque.diagnostics(st, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Matrix;
    use crate::control::Pd;
    use crate::dynamics::{DynamicsTerms, Manipulator};

    /// A unit point mass on a massless rod, no gravity (only to instantiate PD).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct Unit;
    impl Manipulator<1> for Unit {
        fn terms(&self, _: &Vector<1>, _: &Vector<1>) -> DynamicsTerms<1> {
            DynamicsTerms {
                mass: Matrix::<1>::identity(),
                coriolis: Matrix::<1>::zeros(),
                gravity: Vector::<1>::zeros(),
            }
        }
    }

    fn sample(q: Real, dq: Real, q_ref: Real) -> Sample<1> {
        Sample {
            t: 0.0,
            q: Vector::<1>::new(q),
            dq: Vector::<1>::new(dq),
            q_ref: Vector::<1>::new(q_ref),
            dq_ref: Vector::<1>::zeros(),
            ddq_ref: Vector::<1>::zeros(),
            q_ref_ahead: None,
        }
    }

    #[test]
    fn the_inverse_gives_back_the_requested_torque() {
        for n in [1.0, 50.0] {
            let m = DcMotor::new(0.34, 2.87, 1.8e-3, n).unwrap();
            for (tau, dq) in [(0.3, 0.0), (-0.2, 1.5), (0.05, -3.0)] {
                let u = motor_inverse(&m, tau, dq);
                assert!((m.torque(u, dq) - tau).abs() < 1e-12, "n {n}, tau {tau}, dq {dq}");
            }
        }
    }

    #[test]
    fn firmware_loop_is_the_firmware_law_and_drive_wraps_the_torque_law() {
        let f = FirmwareLoop::new(ServoFirmware::xl330(400.0).unwrap(), 7.4).unwrap();
        let y = sample(0.1, 0.0, 0.2);
        let u = Controller::<1>::update(&f, &mut (), &y)[0];
        assert_eq!(u, 7.4 * ServoFirmware::xl330(400.0).unwrap().duty(0.2, 0.1));
        assert!(FirmwareLoop::new(ServoFirmware::xl330(400.0).unwrap(), 0.0).is_err());

        let m = DcMotor::new(0.34, 2.87, 0.0, 1.0).unwrap();
        let pd: Pd<1, Unit> = Pd::new(Vector::<1>::new(2.0), Vector::<1>::new(0.1), None).unwrap();
        let d = VoltageDrive::new(pd, m);
        let y = sample(0.1, 0.5, 0.3);
        let tau = pd.update(&mut (), &y)[0];
        assert_eq!(d.update(&mut (), &y)[0], motor_inverse(&m, tau, 0.5));
        assert_eq!(d.command(&mut (), &y), d.update(&mut (), &y));
    }
}
