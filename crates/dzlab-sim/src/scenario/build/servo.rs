//! `[[actuator]] kind = "servo"`: the XL-330-class servo as an actuator stage of the one arm
//! schema (issue 24), in voltage mode or, with `[actuator.firmware]`, in position mode.
//!
//! The scenario's plant must be a 1-joint chain that is the servo's pendulum bench: one revolute
//! joint, a point mass `m` at `l` from the axis, hanging down at `q = 0` (checked against the chain
//! model itself: `M(q) = m l²`, `G(q) = m g l sin q` with `g` the standard gravity the servo model
//! uses), with no armature of its own, no `[friction]` and no disturbance (the servo's motor
//! armature and friction budget are the stage's).
//!
//! **Voltage mode** (no `[actuator.firmware]`): the run is the compensation study's (`dzlab
//! reproduce servo`, [`crate::studies::servo_compensation::simulate`]): the engine with
//! [`ServoPlant`] as the plant and the scenario's torque controller behind the nominal motor
//! inverse ([`VoltageDrive`]), the actuator's dead zone and saturation on the voltage.
//!
//! **Position mode** (`[actuator.firmware]`): the controller is `kind = "goal"` (the reference
//! passed through), the plant is [`ServoFirmwarePlant`]: the servo's firmware loop on the
//! simulated state, the supply `V_in` the actuator's `saturation` or a log's measured one, the
//! bridge open where a log's `torque_enable` is false. With `[reference] kind = "log"` this is
//! `dzlab replay`'s computation of that log (the same firmware law and servo step; the angle
//! trace the same bits, `crates/dzlab-sim/tests/servo_actuator.rs`).
//!
//! The stage's tables are a servo replay scenario's ([`ServoScenario`]): the model is built by
//! [`ServoScenario::build`], the one servo model of `dzlab replay` and `dzlab fit`.

use super::*;
use crate::engine::{self, Observer, Termination, TraceRecorder};
use crate::servo_log::{ServoLog, UniformServoLog};
use crate::servo_plant::{FirmwareLogInputs, ServoFirmwarePlant, ServoPlant};
use crate::servo_replay::{Pendulum, STANDARD_GRAVITY, Supply};
use crate::servo_scenario::{FirmwareSpec, ServoScenario};
use crate::simulator::RunOutput;
use crate::urdf::ChainDescription;
use dzlab_core::actuator::{DcMotor, ServoFirmware};
use dzlab_core::control::{Controller, VoltageDrive};
use dzlab_core::dynamics::Manipulator;
use dzlab_core::dynamics::chain::{ChainModel, JointKind};

/// A validated scenario whose one joint is driven by a servo, ready to run.
#[derive(Debug, Clone)]
pub struct ServoBuilt {
    /// Everything but the plant: the controller (f64 or f32), reference, sensor, initial
    /// state, timing, metrics; its actuator chain (dead zone, saturation `±V_in`) acts on the
    /// voltage in voltage mode (in position mode it is ideal: the goal is not clipped). Its
    /// `plant` (the rigid pendulum) is not what runs.
    pub arm: ArmBuilt<1, ChainModel<1>>,
    /// The servo on its pendulum (what runs in voltage mode; inside [`ServoMode::Position`]'s
    /// plant in position mode).
    pub plant: ServoPlant,
    /// Voltage or position mode.
    pub mode: ServoMode,
}

/// How the controller drives the servo.
#[derive(Debug, Clone)]
pub enum ServoMode {
    /// The controller's torque request through the nominal motor inverse (`[actuator.drive]`).
    Voltage {
        /// The nominal motor the drive inverts.
        drive: DcMotor,
    },
    /// The controller's output is the goal angle of the servo's own firmware loop
    /// (`[actuator.firmware]`).
    Position(Box<ServoFirmwarePlant>),
}

impl ServoBuilt {
    /// Runs `controller` (commanding volts) on the servo in voltage mode, with the scenario's
    /// actuator chain, sensor, reference, initial state, timing and limits, feeding every row to
    /// `observers`.
    pub fn run_with<C: Controller<1>>(&self, controller: &C, observers: &mut [&mut dyn Observer]) -> Termination {
        engine::run(&self.arm.system_with(&self.plant, controller), observers)
    }

    /// Runs the scenario (voltage mode: its controller behind the drive's motor inverse;
    /// position mode: its goal into the firmware loop), feeding every row to `observers`.
    pub fn run_observed(&self, observers: &mut [&mut dyn Observer]) -> Termination {
        match &self.mode {
            ServoMode::Voltage { drive } => {
                self.run_with(&VoltageDrive::new(self.arm.controller.clone(), *drive), observers)
            }
            ServoMode::Position(plant) => {
                engine::run(&self.arm.system_with(plant.as_ref(), &self.arm.controller), observers)
            }
        }
    }

    /// Runs the scenario, recording the trace.
    pub fn run(&self) -> RunOutput {
        let mut rec = TraceRecorder::default();
        let termination = self.run_observed(&mut [&mut rec]);
        RunOutput { trace: rec.into_trace(), termination }
    }
}

/// The table a servo model's refused parameter belongs to (its [`ParamError`] names the field
/// only): `k_t` → `motor.k_t`.
fn servo_field(sc: &ServoScenario, field: &str) -> String {
    if field.contains('.') {
        return field.to_string();
    }
    if let Some((name, _)) =
        sc.parameters().into_iter().find(|(n, _)| n.split_once('.').is_some_and(|(_, f)| f == field))
    {
        return name.to_string();
    }
    match field {
        "dt" | "substeps" => format!("bench.{field}"),
        f => f.to_string(),
    }
}

impl Scenario {
    /// The index of the first `kind = "servo"` actuator, if any.
    pub(super) fn servo_actuator(&self) -> Option<usize> {
        self.actuator.iter().position(|a| a.kind == ActuatorKindSpec::Servo)
    }

    /// A servo actuator's tables on a `kind = "torque"` one, refused naming the first.
    pub(super) fn check_torque_actuators(&self, v: &Validator) -> Result<(), ScenarioError> {
        for (j, a) in self.actuator.iter().enumerate() {
            if a.kind != ActuatorKindSpec::Torque {
                continue;
            }
            for (name, given) in [
                ("firmware", a.firmware.is_some()),
                ("drive", a.drive.is_some()),
                ("motor", a.motor.is_some()),
                ("friction", a.friction.is_some()),
                ("friction_off", a.friction_off.is_some()),
                ("static_friction", a.static_friction.is_some()),
                ("bench", a.bench.is_some()),
            ] {
                if given {
                    return Err(v.invalid(
                        &format!("actuator[{j}].{name}"),
                        "a table",
                        "absent for kind = \"torque\" (the servo's tables need kind = \"servo\")",
                    ));
                }
            }
        }
        Ok(())
    }

    /// `[reference] kind = "log"` and `[controller] kind = "goal"` without a servo stage in
    /// position mode (`[actuator.firmware]`), refused naming the field.
    pub(super) fn check_position_mode(&self, v: &Validator) -> Result<(), ScenarioError> {
        let position = self.servo_actuator().is_some_and(|j| self.actuator[j].firmware.is_some());
        if position {
            return Ok(());
        }
        if matches!(self.reference, ReferenceSpec::Tagged(ReferenceKindSpec::Log { .. })) {
            return Err(v.invalid(
                "reference.kind",
                "\"log\"",
                "\"log\" only with a servo actuator in position mode ([[actuator]] kind = \"servo\" with [actuator.firmware])",
            ));
        }
        if matches!(self.controller, ControllerSpec::Goal(_)) {
            return Err(v.invalid(
                "controller.kind",
                "\"goal\"",
                "\"goal\" only with a servo actuator in position mode ([[actuator]] kind = \"servo\" with [actuator.firmware]): it commands a goal angle, not a torque",
            ));
        }
        Ok(())
    }

    /// The servo stage of a 1-joint chain scenario built as `arm` (plant description `desc`).
    pub(super) fn servo_stage(
        &self,
        v: &Validator,
        desc: &ChainDescription,
        arm: ArmBuilt<1, ChainModel<1>>,
    ) -> Result<ServoBuilt, ScenarioError> {
        let a = &self.actuator[0];
        let need = |name: &str, what: &str| {
            v.invalid(&format!("actuator[0].{name}"), "missing", &format!("{what} for kind = \"servo\""))
        };
        let position = a.firmware.is_some();
        let drive = match (&a.drive, position) {
            (Some(_), true) => {
                return Err(v.invalid(
                    "actuator[0].drive",
                    "a table",
                    "absent with [actuator.firmware] (position mode: the firmware loop drives the motor, no motor inverse)",
                ));
            }
            (None, true) => None,
            (None, false) => {
                return Err(need(
                    "drive",
                    "a [actuator.drive] table (k_t, resistance, gear_ratio; voltage mode) or [actuator.firmware] (position mode)",
                ));
            }
            (Some(d), false) => Some(DcMotor::new(d.k_t, d.resistance, 0.0, d.gear_ratio).map_err(|e| {
                let field = if e.field == "R" { "resistance" } else { e.field };
                v.invalid(&format!("actuator[0].drive.{field}"), e.value, e.allowed)
            })?),
        };
        let is_goal = matches!(self.controller, ControllerSpec::Goal(_));
        if position != is_goal {
            let kind = format!("\"{}\"", self.controller.kind().as_str());
            return Err(if position {
                v.invalid(
                    "controller.kind",
                    kind,
                    "\"goal\" with [actuator.firmware] (position mode: the controller's output is the firmware's goal angle)",
                )
            } else {
                v.invalid(
                    "controller.kind",
                    kind,
                    "a torque controller in voltage mode (\"goal\" needs [actuator.firmware]: position mode)",
                )
            });
        }
        let sc = ServoScenario {
            motor: a.motor.clone().ok_or_else(|| need("motor", "a [actuator.motor] table (k_t, R, armature)"))?,
            firmware: a.firmware.as_ref().map_or_else(FirmwareSpec::default, |f| f.law.clone()),
            friction: a
                .friction
                .clone()
                .ok_or_else(|| need("friction", "a [actuator.friction] table (kind = \"m1\" or \"m6\")"))?,
            friction_off: a.friction_off.clone(),
            static_friction: a.static_friction.clone(),
            bench: a.bench.clone().unwrap_or_default(),
            fit: None,
        };
        let (model, dt) = sc
            .build()
            .map_err(|e| v.invalid(&format!("actuator[0].{}", servo_field(&sc, e.field)), e.value, e.allowed))?;
        // What the servo plant does not model is refused, not ignored.
        if sc.friction_kind() == "lugre" {
            return Err(v.invalid(
                "actuator[0].friction.kind",
                "\"lugre\"",
                "\"m1\" or \"m6\" (the servo plant carries no bristle state; `dzlab replay`/`fit` do)",
            ));
        }
        if model.resistance_temp_coeff != 0.0 {
            return Err(v.invalid(
                "actuator[0].motor.resistance_temp_coeff",
                model.resistance_temp_coeff,
                "0 (the servo plant has no winding temperature)",
            ));
        }
        if model.substeps != 1 {
            return Err(v.invalid(
                "actuator[0].bench.substeps",
                model.substeps,
                "1 (the engine's plant step is the servo's step: timing.plant_step)",
            ));
        }
        let h = self.timing.plant_step;
        if (h - dt).abs() > 1e-12 * dt {
            return Err(v.invalid(
                "timing.plant_step",
                h,
                &format!("the servo model's step actuator[0].bench.dt = {dt} s (the step it was identified with)"),
            ));
        }
        if self.timing.integration != IntegrationSpec::Rk4 {
            return Err(v.invalid(
                "timing.integration",
                "\"discrete_eq10\"",
                "\"rk4\" with a servo actuator (the plant steps by the servo's own semi-implicit step)",
            ));
        }
        // The plant: the servo's pendulum and nothing else.
        let (coulomb, viscous) = v.friction_values("friction", &self.friction, 1)?;
        if coulomb[0] != 0.0 || viscous[0] != 0.0 {
            return Err(v.invalid(
                "friction",
                format!("coulomb {}, viscous {}", coulomb[0], viscous[0]),
                "0 and 0 with a servo actuator (its friction is actuator[0].friction)",
            ));
        }
        if desc.armature[0] != 0.0 {
            return Err(v.invalid(
                "plant.armature",
                format!("[{}]", desc.armature[0]),
                "[0.0] with a servo actuator (its armature is actuator[0].motor.armature)",
            ));
        }
        let zero_signal = |s: &SignalSpec| s.offset == 0.0 && s.sines.iter().all(|x| x.amplitude == 0.0);
        let no_disturbance = match &self.disturbance {
            DisturbanceSpec::Sines(s) => s.iter().all(zero_signal),
            DisturbanceSpec::Tagged(DisturbanceKindSpec::Sines { joints, .. }) => joints.iter().all(zero_signal),
            DisturbanceSpec::Tagged(DisturbanceKindSpec::StateCos { amplitude, .. }) => *amplitude == 0.0,
        };
        if !no_disturbance {
            return Err(v.invalid(
                "disturbance",
                "a non-zero disturbance",
                "zero with a servo actuator (the servo plant has none)",
            ));
        }
        let bench = pendulum_of(v, desc, &arm.plant.model)?;
        let plant = ServoPlant { model, bench };
        let mut arm = arm;
        let mode = match (drive, &a.firmware) {
            (Some(drive), _) => ServoMode::Voltage { drive },
            (None, None) => unreachable!("a servo stage without a drive has [actuator.firmware]"),
            (None, Some(f)) => {
                if let Some(k) = f.unknown.keys().next() {
                    return Err(v.invalid(
                        &format!("actuator[0].firmware.{k}"),
                        "a key",
                        "one of kp, error_gain, max_duty, supply, position_lead, goal_delay",
                    ));
                }
                // error_gain and max_duty are the model's, validated above: only kp can be refused.
                let firmware = ServoFirmware::new(f.kp, model.error_gain, model.max_duty)
                    .map_err(|e| v.invalid(&format!("actuator[0].firmware.{}", e.field), e.value, e.allowed))?;
                if model.goal_delay != 0.0 {
                    return Err(v.invalid(
                        "actuator[0].firmware.goal_delay",
                        model.goal_delay,
                        "0 in a servo stage (the stage keeps no goal history; `dzlab replay` models the delay)",
                    ));
                }
                if a.dead_zone != DeadZoneSpec::None {
                    return Err(v.invalid(
                        "actuator[0].dead_zone.kind",
                        "\"asymmetric\"",
                        "\"none\" with [actuator.firmware] (position mode: the goal goes to the firmware as it is)",
                    ));
                }
                if !a.saturation.is_finite() {
                    return Err(v.invalid(
                        "actuator[0].saturation",
                        a.saturation,
                        "the finite nominal supply V_in [V] with [actuator.firmware] (the firmware's duty multiplies it)",
                    ));
                }
                let log = match self.servo_log(v)? {
                    Some((_, grid)) => {
                        if let ReferenceSpec::Tagged(ReferenceKindSpec::Log { initial: LogInitialSpec::Log, .. }) =
                            &self.reference
                        {
                            let s0 = &grid.samples[0];
                            arm.x0 = State { q: Vector::<1>::new(s0.position), dq: Vector::<1>::new(s0.speed) };
                        }
                        Some(FirmwareLogInputs {
                            torque_enable: grid.samples.iter().map(|s| s.torque_enable).collect(),
                            input_volts: grid.samples.iter().map(|s| s.input_volts).collect(),
                        })
                    }
                    None if model.supply == Supply::Measured => {
                        return Err(v.invalid(
                            "actuator[0].firmware.supply",
                            "\"input_volts\"",
                            "\"nominal\" without [reference] kind = \"log\" (the measured supply is a log's)",
                        ));
                    }
                    None => None,
                };
                // The goal reaches the firmware as it is: no dead zone, no clipping.
                arm.actuators[0] = dzlab_core::actuator::Actuator::IDEAL;
                let substeps = arm.sim.substeps;
                ServoMode::Position(Box::new(ServoFirmwarePlant {
                    servo: plant,
                    firmware,
                    v_in: a.saturation,
                    log,
                    substeps,
                }))
            }
        };
        Ok(ServoBuilt { arm, plant, mode })
    }

    /// A `[reference] kind = "log"`'s log, read (relative to the scenario) and resampled onto the
    /// control grid as `dzlab replay` resamples it ([`ServoLog::resample`]); `None` for another
    /// reference. A bad log is one line naming the scenario, `reference.file` and the log's own
    /// entry and field; a log shorter than the run is refused.
    pub(super) fn servo_log(&self, v: &Validator) -> Result<Option<(ServoLog, UniformServoLog)>, ScenarioError> {
        let ReferenceSpec::Tagged(ReferenceKindSpec::Log { file, .. }) = &self.reference else {
            return Ok(None);
        };
        let err =
            |message: String| ScenarioError::File { file: v.file.into(), field: "reference.file".into(), message };
        let (text, name) = read_relative(v.file, file).map_err(|e| err(one_line(&e.to_string())))?;
        let log = ServoLog::parse(&name, &text).map_err(|e| err(one_line(&e.to_string())))?;
        let dt = self.timing.control_period;
        let grid = log.resample(dt);
        let periods = (self.duration / dt).round() as usize;
        if grid.samples.len() < periods + 1 {
            let n = grid.samples.len();
            return Err(v.invalid(
                "duration",
                self.duration,
                &format!(
                    "at most the log's grid, {} s ({name}: {n} samples at {dt} s)",
                    n.saturating_sub(1) as f64 * dt
                ),
            ));
        }
        Ok(Some((log, grid)))
    }
}

/// The point-mass pendulum of a 1-joint chain: `m` the body's mass, `l` its centre of mass's
/// distance from the origin of the joint's frame; refused (naming `plant.file`) unless the
/// chain's own dynamics are that pendulum's, `M(q) = m l²` and `G(q) = m g l sin q` with the
/// servo model's standard gravity, at a few angles (relative 1e-9).
fn pendulum_of(v: &Validator, desc: &ChainDescription, model: &ChainModel<1>) -> Result<Pendulum, ScenarioError> {
    let body = &desc.inertia[0];
    let m = body.m;
    let h = body.h;
    let l = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt() / m;
    let p = Pendulum { mass: m, length: l };
    let refuse = |why: String| {
        v.invalid(
            "plant.file",
            why,
            "the servo's pendulum for a servo actuator: one revolute joint, a point mass hanging down at q = 0, \
             axis horizontal, gravity 9.80665 m/s^2 (M = m l^2, G = m g l sin q)",
        )
    };
    if desc.kind[0] != JointKind::Revolute || !(m.is_finite() && m > 0.0 && l.is_finite() && l > 0.0) {
        return Err(refuse(format!("a joint of kind {:?}, body mass {m} kg at {l} m", desc.kind[0])));
    }
    let scale = m * STANDARD_GRAVITY * l;
    for q in [0.0, 0.3, 1.2, 2.5, -0.8] {
        let t = model.terms(&dzlab_core::Vector::<1>::new(q), &dzlab_core::Vector::<1>::zeros());
        let (mass, gravity) = (t.mass[(0, 0)], t.gravity[0]);
        let want_g = -p.gravity_torque(q);
        if (mass - p.inertia()).abs() > 1e-9 * p.inertia() || (gravity - want_g).abs() > 1e-9 * scale {
            return Err(refuse(format!(
                "a chain with M({q}) = {mass}, G({q}) = {gravity} (the pendulum of m = {m} kg at l = {l} m: {}, {want_g})",
                p.inertia()
            )));
        }
    }
    Ok(p)
}
