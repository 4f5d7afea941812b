//! Schema → engine systems: every arm (2-link, fixed-size chain, heap chain) and the f32 path.

use super::*;
use crate::discrete_control::{SampledLoopCheck, pd_gains};
use crate::engine::heap_arm::{HeapController, HeapPlant, HeapReference};
use crate::joint_limits::{JointLimitMode, JointLimits};
use crate::metrics::MetricSettings;
use crate::plant::{Disturbance, DisturbanceSign, Integration, Plant, State};
use crate::precision::{self, Precision, SingleCtl};
use crate::reference::{CartesianLine, Reference, ReferenceTable, ReferenceTableDyn};
use crate::simulator::SimConfig;
use crate::urdf::ChainDescription;
use dzlab_core::Vector;
use dzlab_core::actuator::{Actuator, DeadZone, NegativeBranch, Saturation};
use dzlab_core::control::{PdDyn, RasmcDyn, SmcDyn};
use dzlab_core::dynamics::Manipulator;
use dzlab_core::dynamics::chain::ChainModel;
use dzlab_core::estimator::WidthConvention;

mod runtime;
mod servo;

pub use runtime::*;
pub use servo::{ServoBuilt, ServoMode};

impl Scenario {
    /// Validates and builds the runtime objects of a 2-link scenario (`[plant] kind =
    /// "two_link"`); a chain plant is an error here (use [`Scenario::build_arm`]). `file` names
    /// the source in errors and locates files the scenario refers to.
    pub fn build(&self, file: &str) -> Result<Built, ScenarioError> {
        match self.build_arm(file)? {
            AnyBuilt::TwoLink(b) => Ok(b),
            other => Err(Validator { file }.invalid(
                "plant.kind",
                match &self.plant {
                    PlantSpec::Urdf { .. } | PlantSpec::Dh { .. } => {
                        format!("{} (a chain of {} joints)", plant_kind(&self.plant), other.joints())
                    }
                    p => plant_kind(p).to_string(),
                },
                "\"two_link\" here (this command runs the 2-link arm of study A only)",
            )),
        }
    }

    /// Validates and builds any arm: the 2-link arm, or a chain whose joint count (from its file)
    /// is dispatched onto a monomorphised `N = 1 …` [`MAX_CHAIN_JOINTS`].
    pub fn build_arm(&self, file: &str) -> Result<AnyBuilt, ScenarioError> {
        let v = Validator { file };
        let grid = self.grid(&v)?;
        if self.controller.precision() == Precision::F32 && matches!(self.plant, PlantSpec::TwoLinkInertial { .. }) {
            return Err(v.invalid(
                "controller.precision",
                "\"f32\"",
                &format!(
                    "\"f64\" for plant kind = \"{}\" (\"f32\" runs on plant kind = \"two_link\", \"urdf\" or \"dh\")",
                    plant_kind(&self.plant).trim_matches('"')
                ),
            ));
        }
        self.check_torque_actuators(&v)?;
        self.check_position_mode(&v)?;
        if self.servo_actuator().is_some() && !matches!(self.plant, PlantSpec::Urdf { .. } | PlantSpec::Dh { .. }) {
            return Err(v.invalid(
                "actuator[0].kind",
                "\"servo\"",
                &format!(
                    "\"torque\" for plant kind = {} (a servo actuator drives a 1-joint pendulum chain: kind = \"urdf\" or \"dh\")",
                    plant_kind(&self.plant)
                ),
            ));
        }
        let nominal = &self.controller.nominal().plant;
        if self.limits.joints == JointLimitMode::Stop
            && matches!(self.plant, PlantSpec::TwoLink { .. } | PlantSpec::TwoLinkInertial { .. })
        {
            return Err(v.invalid(
                "limits.joints",
                "\"stop\"",
                &format!(
                    "\"warn\" or \"ignore\" for plant kind = {} (it has no position limits, so a run could never stop at one: only a kind = \"urdf\" plant's <limit> elements give them)",
                    plant_kind(&self.plant)
                ),
            ));
        }
        match &self.plant {
            PlantSpec::TwoLink { .. } => {
                let model = v.plant("plant", &self.plant)?;
                let nominal_model = match nominal {
                    PlantSpec::SameAsPlant => model,
                    PlantSpec::TwoLink { .. } => v.plant("controller.nominal.plant", nominal)?,
                    other => {
                        return Err(v.invalid(
                            "controller.nominal.plant.kind",
                            plant_kind(other),
                            "\"two_link\" or \"same_as_plant\" for a two_link plant",
                        ));
                    }
                };
                let built = self.build_with(&v, model, nominal_model, None, grid)?;
                Ok(AnyBuilt::TwoLink(match self.controller.precision() {
                    Precision::F64 => built,
                    Precision::F32 => self.lower_to_single(&v, built)?,
                }))
            }
            PlantSpec::TwoLinkInertial { .. } => {
                let model = v.plant_inertial("plant", &self.plant)?;
                let nominal_model = match nominal {
                    PlantSpec::SameAsPlant => model,
                    PlantSpec::TwoLinkInertial { .. } => v.plant_inertial("controller.nominal.plant", nominal)?,
                    other => {
                        return Err(v.invalid(
                            "controller.nominal.plant.kind",
                            plant_kind(other),
                            "\"two_link_inertial\" or \"same_as_plant\" for a two_link_inertial plant",
                        ));
                    }
                };
                Ok(AnyBuilt::TwoLinkInertial(Box::new(self.build_with(&v, model, nominal_model, None, grid)?)))
            }
            PlantSpec::SameAsPlant => Err(v.invalid(
                "plant.kind",
                "\"same_as_plant\"",
                "\"two_link\", \"two_link_inertial\", \"urdf\" or \"dh\" (same_as_plant is for controller.nominal.plant)",
            )),
            PlantSpec::Urdf { .. } | PlantSpec::Dh { .. } => {
                let desc = v.chain("plant", &self.plant)?;
                if self.limits.joints != JointLimitMode::Ignore {
                    v.warn_beyond_joint_limits(&desc, &self.initial.q);
                }
                let joint_limits = JointLimits::of(&desc, self.limits.joints);
                let nominal_desc = match nominal {
                    PlantSpec::SameAsPlant => None,
                    PlantSpec::Urdf { .. } | PlantSpec::Dh { .. } => {
                        let d = v.chain("controller.nominal.plant", nominal)?;
                        if d.coupling() != desc.coupling() {
                            return Err(v.invalid(
                                "controller.nominal.plant.file",
                                "a chain with other mimic joints",
                                "a chain with the plant's mimic joints (the same coupling)",
                            ));
                        }
                        if d.dof() != desc.dof() {
                            return Err(v.invalid(
                                "controller.nominal.plant.file",
                                format!("a chain of {} joints", d.dof()),
                                &format!("a chain of the plant's {} joints", desc.dof()),
                            ));
                        }
                        Some(d)
                    }
                    PlantSpec::TwoLink { .. } | PlantSpec::TwoLinkInertial { .. } => {
                        return Err(v.invalid(
                            "controller.nominal.plant.kind",
                            plant_kind(nominal),
                            "\"urdf\", \"dh\" or \"same_as_plant\" for a chain plant",
                        ));
                    }
                };
                // A servo actuator: the 1-joint pendulum chain, the servo as its plant.
                if let Some(j) = self.servo_actuator() {
                    if desc.dof() != 1 || !desc.mimic.is_empty() || j != 0 {
                        return Err(v.invalid(
                            &format!("actuator[{j}].kind"),
                            "\"servo\"",
                            &format!(
                                "\"torque\" on a chain of {} joints (a servo actuator drives a 1-joint pendulum chain)",
                                desc.dof()
                            ),
                        ));
                    }
                    let m = v.chain_model::<1>("plant", &desc)?;
                    let nm = match &nominal_desc {
                        Some(d) => v.chain_model::<1>("controller.nominal.plant", d)?,
                        None => m,
                    };
                    let built = self.build_with(&v, m, nm, Some(&m), grid)?;
                    let arm = match self.controller.precision() {
                        Precision::F64 => built,
                        Precision::F32 => self.lower_chain_to_single(&v, built)?,
                    };
                    return Ok(AnyBuilt::Servo(Box::new(self.servo_stage(&v, &desc, arm)?)));
                }
                // A chain with mimic joints runs in reduced coordinates on the heap-sized path.
                if !desc.mimic.is_empty() && desc.dof() <= MAX_HEAP_JOINTS {
                    return Ok(AnyBuilt::Heap(Box::new(self.build_heap(&v, &desc, nominal_desc.as_ref(), grid)?)));
                }
                let with_limits = |mut b: AnyBuilt| {
                    b.set_joint_limits(joint_limits.clone());
                    b
                };
                macro_rules! dispatch {
                    ($($n:literal => $var:ident),*) => {
                        match desc.dof() {
                            $($n => {
                                let m = v.chain_model::<$n>("plant", &desc)?;
                                let nm = match &nominal_desc {
                                    Some(d) => v.chain_model::<$n>("controller.nominal.plant", d)?,
                                    None => m,
                                };
                                let built = self.build_with(&v, m, nm, Some(&m), grid)?;
                                Ok(with_limits(AnyBuilt::$var(Box::new(match self.controller.precision() {
                                    Precision::F64 => built,
                                    Precision::F32 => self.lower_chain_to_single(&v, built)?,
                                }))))
                            })*
                            k if k <= MAX_HEAP_JOINTS => {
                                Ok(AnyBuilt::Heap(Box::new(self.build_heap(&v, &desc, nominal_desc.as_ref(), grid)?)))
                            }
                            k => Err(v.invalid(
                                "plant.file",
                                format!("{} with {k} joints", plant_file(&self.plant)),
                                &format!("at most {MAX_HEAP_JOINTS} movable joints"),
                            )),
                        }
                    };
                }
                dispatch!(1 => Chain1, 2 => Chain2, 3 => Chain3, 4 => Chain4, 5 => Chain5, 6 => Chain6, 7 => Chain7)
            }
        }
    }

    /// The loop's timing and divergence limits for `substeps` plant steps per period and
    /// `periods` control periods.
    fn sim_config(&self, substeps: usize, periods: usize) -> SimConfig {
        SimConfig {
            control_period: self.timing.control_period,
            substeps,
            periods,
            max_abs_q: self.limits.max_abs_q,
            max_abs_dq: self.limits.max_abs_dq,
        }
    }

    /// A chain of more than [`MAX_CHAIN_JOINTS`] joints, on the heap ([`HeapBuilt`]): PD, SMC or
    /// RASMC (PD only with mimic joints) on the rigid-body chain, everything else of the scenario
    /// validated as for the fixed sizes; what the heap path does not run is refused naming the
    /// field.
    fn build_heap(
        &self,
        v: &Validator,
        desc: &ChainDescription,
        nominal_desc: Option<&ChainDescription>,
        (substeps, periods): (usize, usize),
    ) -> Result<HeapBuilt, ScenarioError> {
        // One entry per coordinate (the joints but the mimic joints).
        let n = desc.coordinates().len();
        let coupling = (!desc.mimic.is_empty()).then(|| desc.coupling());
        let beyond = |field: &str, value: String, allowed: &str| {
            if coupling.is_some() {
                v.invalid(field, value, &format!("{allowed} for a chain with mimic joints (it runs on the heap-sized path, which runs these only)"))
            } else {
                v.invalid(field, value, &format!("{allowed} for a chain of {n} joints (beyond {MAX_CHAIN_JOINTS} joints the heap-sized path runs these only)"))
            }
        };
        if self.controller.precision() != Precision::F64 {
            return Err(beyond("controller.precision", "\"f32\"".into(), "\"f64\""));
        }
        if let Some(j) = self.servo_actuator() {
            return Err(beyond(&format!("actuator[{j}].kind"), "\"servo\"".into(), "\"torque\""));
        }
        if self.timing.integration != IntegrationSpec::Rk4 {
            return Err(beyond("timing.integration", "\"discrete_eq10\"".into(), "\"rk4\""));
        }
        let sensors = v.sensors(&self.sensor)?;
        let chain_model = |prefix: &str, d: &ChainDescription| {
            d.model_dyn().map_err(|e| ScenarioError::File {
                file: v.file.into(),
                field: format!("{prefix}.file"),
                message: e.to_string(),
            })
        };
        let model = chain_model("plant", desc)?;
        let nominal = match nominal_desc {
            Some(d) => chain_model("controller.nominal.plant", d)?,
            None => model.clone(),
        };
        let (coulomb, viscous) = v.friction_values("friction", &self.friction, n)?;
        let (disturbance, sign) = match &self.disturbance {
            DisturbanceSpec::Sines(s) => (v.signal_list("disturbance", s, n)?, DisturbanceSign::Minus),
            DisturbanceSpec::Tagged(DisturbanceKindSpec::Sines { sign, joints }) => (
                v.signal_list("disturbance.joints", joints, n)?,
                match sign {
                    DisturbanceSignSpec::Minus => DisturbanceSign::Minus,
                    DisturbanceSignSpec::Plus => DisturbanceSign::Plus,
                },
            ),
            DisturbanceSpec::Tagged(DisturbanceKindSpec::StateCos { .. }) => {
                return Err(beyond("disturbance.kind", "\"state_cos\"".into(), "\"sines\""));
            }
        };
        let reference = match &self.reference {
            ReferenceSpec::Sines(s) => {
                HeapReference::Sines { signals: v.signal_list("reference", s, n)?, recurrence: true }
            }
            ReferenceSpec::Tagged(ReferenceKindSpec::Sines { evaluation, joints }) => HeapReference::Sines {
                signals: v.signal_list("reference.joints", joints, n)?,
                recurrence: *evaluation == SinesEvaluationSpec::Recurrence,
            },
            ReferenceSpec::Tagged(ReferenceKindSpec::Table { file, time, columns }) => {
                HeapReference::Table(self.reference_table(v, (file, time, columns), n, periods)?)
            }
            ReferenceSpec::Tagged(ReferenceKindSpec::CartesianLine { .. }) => {
                return Err(beyond("reference.kind", "\"cartesian_line\"".into(), "\"sines\" or \"table\""));
            }
            ReferenceSpec::Tagged(ReferenceKindSpec::Log { .. }) => {
                return Err(beyond("reference.kind", "\"log\"".into(), "\"sines\" or \"table\""));
            }
        };
        let q0 = v.joint_values("initial.q", &self.initial.q, f64::NEG_INFINITY, "a finite angle (rad)", n)?;
        let dq0 = v.joint_values("initial.dq", &self.initial.dq, f64::NEG_INFINITY, "a finite velocity (rad/s)", n)?;
        match &coupling {
            None => {
                let mut data = dzlab_core::dynamics::chain::heap::ChainDataDyn::new(n);
                let m = dzlab_core::dynamics::chain::heap::crba(&model, &mut data, &q0);
                v.warn_ill_conditioned(n, m.as_slice());
            }
            Some(c) => {
                use dzlab_core::dynamics::chain::coupled;
                let mut data = coupled::CoupledData::new(c);
                let m = coupled::crba(&model, c, &mut data, &q0);
                v.warn_ill_conditioned(n, m.as_slice());
            }
        }
        let actuators = self.actuator_list(v, n)?;
        let metrics = self.metric_settings(v)?;
        // The nominal friction is validated as for every kind (PD does not use it).
        let nominal_friction =
            v.friction_values("controller.nominal.friction", &self.controller.nominal().friction, n)?;
        // The coupling goes with the controller that needs it: the match binds it.
        let controller = match (&self.controller, &coupling) {
            (ControllerSpec::Pd(PdController { pd: p, .. }), Some(c)) => {
                let kp = v.joint_values("controller.pd.kp", &p.kp, 0.0, ">= 0", n)?;
                let kd = v.joint_values("controller.pd.kd", &p.kd, 0.0, ">= 0", n)?;
                HeapController::PdCoupled {
                    pd: PdDyn::new(kp, kd, None).map_err(|e| v.param("controller.pd", e))?,
                    gravity: p.gravity_compensation.then(|| Box::new((nominal, c.clone()))),
                }
            }
            (ControllerSpec::Pd(PdController { pd: p, .. }), None) => {
                let kp = v.joint_values("controller.pd.kp", &p.kp, 0.0, ">= 0", n)?;
                let kd = v.joint_values("controller.pd.kd", &p.kd, 0.0, ">= 0", n)?;
                HeapController::Pd(
                    PdDyn::new(kp, kd, p.gravity_compensation.then_some(nominal))
                        .map_err(|e| v.param("controller.pd", e))?,
                )
            }
            (ControllerSpec::Smc(_) | ControllerSpec::Rasmc(_), Some(_)) => {
                let kind = format!("\"{}\"", self.controller.kind().as_str());
                return Err(beyond("controller.kind", kind, "\"pd\""));
            }
            (ControllerSpec::Smc(SmcController { sliding, .. }), None) => {
                HeapController::Smc(heap_sliding(v, sliding, n, nominal, nominal_friction)?)
            }
            (ControllerSpec::Rasmc(r @ RasmcController { sliding, .. }), None) => {
                let law = heap_sliding(v, sliding, n, nominal, nominal_friction)?;
                let (nn, s_norm, wc_norm) = r.networks(v, n)?;
                HeapController::Rasmc(Box::new(
                    RasmcDyn::new(law, nn, s_norm, wc_norm, self.timing.control_period)
                        .map_err(|e| v.param("controller.estimator", e))?,
                ))
            }
            (other, _) => {
                return Err(beyond(
                    "controller.kind",
                    format!("\"{}\"", other.kind().as_str()),
                    "\"pd\", \"smc\" or \"rasmc\"",
                ));
            }
        };
        Ok(HeapBuilt {
            name: self.name.clone(),
            kind: self.controller.kind(),
            sim: self.sim_config(substeps, periods),
            plant: HeapPlant { model, coupling, coulomb, viscous, disturbance, sign },
            actuators,
            sensors,
            controller,
            reference,
            q0,
            dq0,
            metrics,
            ik_max_error_m: None,
            loop_check: None,
            joint_limits: JointLimits::of(desc, self.limits.joints),
        })
    }

    /// [`Scenario::build_arm`] forced onto the heap-sized path for a chain of any joint count
    /// (for tests: up to [`MAX_CHAIN_JOINTS`] joints it must give the fixed-size trace bit for bit).
    pub fn build_heap_arm(&self, file: &str) -> Result<HeapBuilt, ScenarioError> {
        let v = Validator { file };
        let grid = self.grid(&v)?;
        let desc = v.chain("plant", &self.plant)?;
        if self.limits.joints != JointLimitMode::Ignore {
            v.warn_beyond_joint_limits(&desc, &self.initial.q);
        }
        let nominal = match &self.controller.nominal().plant {
            PlantSpec::SameAsPlant => None,
            p => Some(v.chain("controller.nominal.plant", p)?),
        };
        self.build_heap(&v, &desc, nominal.as_ref(), grid)
    }

    /// The 2-link scenario with its controller lowered to single precision ([`crate::precision`]).
    fn lower_to_single(&self, v: &Validator, mut b: Built) -> Result<Built, ScenarioError> {
        use crate::precision::Single;
        let single = match (&b.controller, &self.controller) {
            (AnyController::Pd(c), _) => precision::lower_pd(c).map(Single::Pd),
            (AnyController::Smc(c), _) => precision::lower_smc(c).map(Single::Smc),
            (AnyController::Rasmc(c), ControllerSpec::Rasmc(RasmcController { estimator, .. })) => {
                precision::lower_rasmc(c, &layer_args(estimator, 2)).map(|r| Single::Rasmc(Box::new(r)))
            }
            _ => return Err(f32_refused(v, b.kind)),
        }
        .map_err(|e| lower_error(v, e))?;
        b.controller = AnyController::Single(Box::new(SingleCtl::new(single)));
        Ok(b)
    }

    /// A chain scenario with its controller lowered to single precision.
    fn lower_chain_to_single<const N: usize>(
        &self,
        v: &Validator,
        mut b: ArmBuilt<N, ChainModel<N>>,
    ) -> Result<ArmBuilt<N, ChainModel<N>>, ScenarioError> {
        use crate::precision::Single;
        let single = match (&b.controller, &self.controller) {
            (AnyController::Pd(c), _) => precision::lower_pd(c).map(|c| Single::ChainPd(Box::new(c))),
            (AnyController::Smc(c), _) => precision::lower_smc(c).map(|c| Single::ChainSmc(Box::new(c))),
            (AnyController::Rasmc(c), ControllerSpec::Rasmc(RasmcController { estimator, .. })) => {
                precision::lower_rasmc(c, &layer_args(estimator, N)).map(|r| Single::ChainRasmc(Box::new(r)))
            }
            _ => return Err(f32_refused(v, b.kind)),
        }
        .map_err(|e| lower_error(v, e))?;
        b.controller = AnyController::Single(Box::new(SingleCtl::new(single)));
        Ok(b)
    }

    /// `(substeps, periods)` after checking the timing.
    fn grid(&self, v: &Validator) -> Result<(usize, usize), ScenarioError> {
        if !(1..=1_000_000_000).contains(&self.output.trace_every) {
            return Err(v.invalid(
                "output.trace_every",
                self.output.trace_every,
                "1 ..= 1000000000 (write every N-th control sample)",
            ));
        }
        v.positive("duration", self.duration)?;
        v.positive("timing.control_period", self.timing.control_period)?;
        v.positive("timing.plant_step", self.timing.plant_step)?;
        let ratio = self.timing.control_period / self.timing.plant_step;
        if ratio.round() < 1.0 || (ratio - ratio.round()).abs() > 1e-9 * ratio {
            return Err(v.invalid(
                "timing.plant_step",
                self.timing.plant_step,
                &format!(
                    "a divisor of timing.control_period = {} (T/h a whole number >= 1)",
                    self.timing.control_period
                ),
            ));
        }
        let periods = self.duration / self.timing.control_period;
        if (periods - periods.round()).abs() > 1e-6 * periods.max(1.0) {
            return Err(v.invalid(
                "duration",
                self.duration,
                &format!("a whole number of control periods ({} s)", self.timing.control_period),
            ));
        }
        Ok((ratio.round() as usize, periods.round() as usize))
    }

    /// Builds the runtime objects for `N` joints, true model `model`, nominal model `nominal`;
    /// `chain` is the plant as a chain (for Cartesian references).
    fn build_with<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        v: &Validator,
        model: M,
        nominal: M,
        chain: Option<&ChainModel<N>>,
        (substeps, periods): (usize, usize),
    ) -> Result<ArmBuilt<N, M>, ScenarioError> {
        let friction = v.friction::<N>("friction", &self.friction)?;
        let disturbance = self.disturbance::<N>(v)?;
        let integration = match self.timing.integration {
            IntegrationSpec::Rk4 => Integration::Continuous,
            IntegrationSpec::DiscreteEq10 => Integration::DiscreteEq10,
        };
        let (reference, ik_max_error_m) = self.reference::<N>(v, chain, periods)?;
        let q0 = v.joint_vec::<N>("initial.q", &self.initial.q, f64::NEG_INFINITY, "a finite angle (rad)")?;
        let dq0 = v.joint_vec::<N>("initial.dq", &self.initial.dq, f64::NEG_INFINITY, "a finite velocity (rad/s)")?;
        v.warn_ill_conditioned(N, model.mass_matrix(&q0).as_slice());
        let list = self.actuator_list(v, N)?;
        let actuators: [Actuator; N] = core::array::from_fn(|j| list[j]);
        let metrics = self.metric_settings(v)?;
        let sensors = v.sensors(&self.sensor)?;
        let controller = v.controller::<N, M>(&self.controller, self.timing.control_period, nominal)?;
        let loop_check = match &self.controller {
            ControllerSpec::DiscretePd(DiscretePdController { discrete_pd: pd, .. })
            | ControllerSpec::ActorCritic(ActorCriticController { discrete_pd: pd, .. }) => Some(SampledLoopCheck::of(
                &model,
                &nominal,
                integration,
                pd_gains::<N>(v, pd)?,
                self.timing.control_period,
                &q0,
                (0..=periods).map(|k| reference.sample(k, self.timing.control_period).0),
            )),
            _ => None,
        };
        // The eq. (10) map is one step per control period.
        let substeps = if integration == Integration::DiscreteEq10 { 1 } else { substeps };
        Ok(ArmBuilt {
            name: self.name.clone(),
            kind: self.controller.kind(),
            sim: self.sim_config(substeps, periods),
            plant: Plant { model, friction, disturbance, integration },
            actuators,
            sensors,
            controller,
            reference,
            x0: State { q: q0, dq: dq0 },
            metrics,
            ik_max_error_m,
            loop_check,
            joint_limits: None,
        })
    }

    /// The `[[actuator]]` chains, validated, for `n` joints.
    fn actuator_list(&self, v: &Validator, n: usize) -> Result<Vec<Actuator>, ScenarioError> {
        if self.actuator.len() != n {
            return Err(v.count_of("actuator", self.actuator.len(), n));
        }
        let mut actuators = vec![Actuator::IDEAL; n];
        for (j, a) in self.actuator.iter().enumerate() {
            let path = format!("actuator[{j}]");
            let saturation = Saturation::new(a.saturation).map_err(|e| v.param(&path, e))?;
            let dead_zone = match a.dead_zone {
                DeadZoneSpec::None => None,
                DeadZoneSpec::Asymmetric {
                    d_plus,
                    d_minus,
                    slope_plus,
                    slope_minus,
                    curvature_plus,
                    curvature_minus,
                    negative_branch,
                } => {
                    if d_plus.is_finite() && d_minus.is_finite() && d_plus < d_minus {
                        return Err(v.invalid(
                            &format!("{path}.dead_zone.d_plus"),
                            d_plus,
                            &format!(">= d_minus = {d_minus}"),
                        ));
                    }
                    let nb = match negative_branch {
                        NegativeBranchSpec::Continuous => NegativeBranch::Continuous,
                        NegativeBranchSpec::AsPrinted => NegativeBranch::AsPrinted,
                    };
                    Some(
                        DeadZone::new(d_plus, d_minus, slope_plus, slope_minus, curvature_plus, curvature_minus, nb)
                            .map_err(|e| v.param(&format!("{path}.dead_zone"), e))?,
                    )
                }
            };
            actuators[j] = Actuator { dead_zone, saturation };
        }
        Ok(actuators)
    }

    /// `[metrics]` and `[limits]`, validated.
    fn metric_settings(&self, v: &Validator) -> Result<MetricSettings, ScenarioError> {
        v.positive("metrics.band", self.metrics.band)?;
        if self.metrics.bands.len() > crate::metrics::MAX_BANDS {
            return Err(v.invalid(
                "metrics.bands",
                format!("{} entries", self.metrics.bands.len()),
                &format!("at most {} bands", crate::metrics::MAX_BANDS),
            ));
        }
        for (i, &b) in self.metrics.bands.iter().enumerate() {
            v.positive(&format!("metrics.bands[{i}]"), b)?;
        }
        let ss = self.metrics.steady_state_start;
        if !(ss.is_finite() && (0.0..1.0).contains(&ss)) {
            return Err(v.invalid("metrics.steady_state_start", ss, "[0, 1) (fraction of the duration)"));
        }
        v.positive("limits.max_abs_q", self.limits.max_abs_q)?;
        v.positive("limits.max_abs_dq", self.limits.max_abs_dq)?;
        Ok(MetricSettings::new(self.metrics.band, ss, &self.metrics.bands))
    }

    /// The plant's disturbance.
    fn disturbance<const N: usize>(&self, v: &Validator) -> Result<Disturbance<N>, ScenarioError> {
        let sign = |s: DisturbanceSignSpec| match s {
            DisturbanceSignSpec::Minus => DisturbanceSign::Minus,
            DisturbanceSignSpec::Plus => DisturbanceSign::Plus,
        };
        Ok(match &self.disturbance {
            DisturbanceSpec::Sines(s) => {
                Disturbance::Sines { signals: v.signals::<N>("disturbance", s)?, sign: DisturbanceSign::Minus }
            }
            DisturbanceSpec::Tagged(DisturbanceKindSpec::Sines { sign: sg, joints }) => {
                Disturbance::Sines { signals: v.signals::<N>("disturbance.joints", joints)?, sign: sign(*sg) }
            }
            DisturbanceSpec::Tagged(DisturbanceKindSpec::StateCos { sign: sg, amplitude, omega }) => {
                v.finite("disturbance.amplitude", *amplitude)?;
                v.finite("disturbance.omega", *omega)?;
                Disturbance::StateCos { amplitude: *amplitude, omega: *omega, sign: sign(*sg) }
            }
        })
    }

    /// A `kind = "table"` reference for `n` joints on the grid of `periods` control periods: the
    /// CSV read and checked (its columns, times covering the run, strictly increasing), each
    /// joint a natural cubic spline sampled at `k T`.
    fn reference_table(
        &self,
        v: &Validator,
        (file, time, columns): (&str, &str, &[String]),
        n: usize,
        periods: usize,
    ) -> Result<ReferenceTableDyn, ScenarioError> {
        let dt = self.timing.control_period;
        if columns.len() != n {
            return Err(v.count_of("reference.columns", columns.len(), n));
        }
        let (t, cols, name) = read_csv_columns(v, "reference.file", file, time, columns)?;
        let end = periods as f64 * dt;
        if t.len() < 2 || t[0] > 0.0 || t[t.len() - 1] < end * (1.0 - 1e-12) {
            return Err(v.invalid(
                "reference.file",
                format!("{name} with times {:?} … {:?}", t.first(), t.last()),
                &format!("at least 2 rows covering [0, duration = {end}] s"),
            ));
        }
        if let Some(i) = t.windows(2).position(|w| w[1] <= w[0]) {
            return Err(v.invalid(
                &format!("reference.file `{time}` row {}", i + 2),
                t[i + 1],
                "strictly increasing times",
            ));
        }
        Ok(ReferenceTableDyn::from_samples(&t, &cols, dt, periods))
    }

    /// The reference on the grid of `periods` control periods, and the IK's largest Cartesian
    /// error \[m\] for a `cartesian_line`.
    fn reference<const N: usize>(
        &self,
        v: &Validator,
        chain: Option<&ChainModel<N>>,
        periods: usize,
    ) -> Result<(Reference<N>, Option<f64>), ScenarioError> {
        let dt = self.timing.control_period;
        match &self.reference {
            ReferenceSpec::Sines(s) => Ok((Reference::Sines(v.signals::<N>("reference", s)?), None)),
            ReferenceSpec::Tagged(ReferenceKindSpec::Sines { evaluation, joints }) => {
                let s = v.signals::<N>("reference.joints", joints)?;
                Ok((
                    match evaluation {
                        SinesEvaluationSpec::Direct => Reference::SinesExact(s),
                        SinesEvaluationSpec::Recurrence => Reference::Sines(s),
                    },
                    None,
                ))
            }
            ReferenceSpec::Tagged(ReferenceKindSpec::Table { file, time, columns }) => {
                let tab = self.reference_table(v, (file, time, columns), N, periods)?;
                Ok((Reference::Table(ReferenceTable::from_table(&tab)), None))
            }
            ReferenceSpec::Tagged(ReferenceKindSpec::Log { .. }) => {
                // Only with a servo stage in position mode (checked by `build_arm`): its goal.
                let (_, grid) = self.servo_log(v)?.expect("a log reference");
                let zero = Vector::<N>::zeros();
                let samples = grid.samples.iter().map(|s| (Vector::<N>::from_element(s.goal), zero, zero)).collect();
                Ok((Reference::Table(ReferenceTable { samples }), None))
            }
            ReferenceSpec::Tagged(ReferenceKindSpec::CartesianLine {
                start,
                direction,
                length,
                hold_before,
                pass_duration,
                hold_after,
                ik_gains,
                ik_step,
            }) => {
                let Some(model) = chain else {
                    return Err(v.invalid(
                        "reference.kind",
                        "\"cartesian_line\"",
                        "\"cartesian_line\" only with a chain plant (urdf, dh)",
                    ));
                };
                let start = v.joint_vec::<N>("reference.start", start, f64::NEG_INFINITY, "a finite angle (rad)")?;
                if !(direction.iter().all(|x| x.is_finite()) && direction.iter().any(|&x| x != 0.0)) {
                    return Err(v.invalid("reference.direction", format!("{direction:?}"), "a finite non-zero vector"));
                }
                v.positive("reference.length", *length)?;
                v.positive("reference.pass_duration", *pass_duration)?;
                v.positive("reference.ik_step", *ik_step)?;
                for (f, x) in [("reference.hold_before", *hold_before), ("reference.hold_after", *hold_after)] {
                    if !(x.is_finite() && x >= 0.0) {
                        return Err(v.invalid(f, x, ">= 0 (finite)"));
                    }
                }
                for (i, &g) in ik_gains.iter().enumerate() {
                    if !(g.is_finite() && g >= 0.0) {
                        return Err(v.invalid(&format!("reference.ik_gains[{i}]"), g, ">= 0 (finite)"));
                    }
                }
                let ratio = dt / ik_step;
                if ratio.round() < 1.0 || (ratio - ratio.round()).abs() > 1e-9 * ratio {
                    return Err(v.invalid(
                        "reference.ik_step",
                        ik_step,
                        &format!("a divisor of timing.control_period = {dt}"),
                    ));
                }
                let total = hold_before + pass_duration + hold_after;
                if total < self.duration * (1.0 - 1e-12) {
                    return Err(v.invalid(
                        "reference.hold_after",
                        hold_after,
                        &format!("hold_before + pass_duration + hold_after >= duration = {}", self.duration),
                    ));
                }
                // The differential IK is tabulated at every ik_step: bound the table's size (a
                // 6-joint table of 10 million samples is ~1 GB) before computing it.
                let samples = total / ik_step;
                if samples > MAX_IK_SAMPLES {
                    return Err(v.invalid(
                        "reference.ik_step",
                        ik_step,
                        &format!(
                            "a step giving at most {MAX_IK_SAMPLES:e} IK samples over hold_before + pass_duration + hold_after = {total} s (this gives {samples:.3e}): a larger ik_step or a shorter pass"
                        ),
                    ));
                }
                let line = CartesianLine {
                    start,
                    direction: *direction,
                    length: *length,
                    hold_before: *hold_before,
                    pass_duration: *pass_duration,
                    hold_after: *hold_after,
                    kp: ik_gains[0],
                    ko: ik_gains[1],
                    lambda: ik_gains[2],
                    step: *ik_step,
                };
                let (table, err) = line.table(model, dt);
                Ok((Reference::Table(table), Some(err)))
            }
        }
    }
}

/// `controller.precision = "f32"` for a controller kind the single-precision path does not run.
fn f32_refused(v: &Validator, kind: ControllerKind) -> ScenarioError {
    v.invalid(
        "controller.precision",
        "\"f32\"",
        &format!("\"f64\" for kind = \"{}\" (\"f32\" runs pd, smc or rasmc)", kind.as_str()),
    )
}

/// A parameter valid in `f64` that the single-precision constructors refuse.
fn lower_error(v: &Validator, e: precision::LowerError) -> ScenarioError {
    let table = if e.error.field == "control_period" { "timing" } else { e.table };
    v.invalid(&format!("{table}.{}", e.error.field), e.error.value, &format!("{} (in f32)", e.error.allowed))
}

/// `(time, columns, file name)` of a CSV table.
type CsvColumns = (Vec<f64>, Vec<Vec<f64>>, String);

/// Reads a CSV file (`rel` to the scenario, [`read_relative`]) with a header row, through
/// [`crate::csv_input`] (BOM, quoting, `,` separated): the `time` column and the `columns`, as
/// numbers, and the file's name. Errors name the scenario, `field`, the CSV file, the line and
/// the column.
fn read_csv_columns(
    v: &Validator,
    field: &str,
    rel: &str,
    time: &str,
    columns: &[String],
) -> Result<CsvColumns, ScenarioError> {
    let err = |message: String| ScenarioError::File { file: v.file.into(), field: field.into(), message };
    let (text, f) = read_relative(v.file, rel).map_err(|e| err(one_line(&e.to_string())))?;
    let mut rd = crate::csv_input::reader(&text, b',');
    let lines = crate::csv_input::Lines::new(&text);
    let csv_err = |e: csv::Error| {
        let (line, m) = crate::csv_input::describe(&e, &lines);
        err(format!("{f}: line {line}: {m}"))
    };
    let header = rd.headers().map_err(csv_err)?.clone();
    if header.iter().all(str::is_empty) {
        return Err(err(format!("{f}: empty file")));
    }
    let names: Vec<&str> = header.iter().collect();
    let find = |name: &str| {
        names.iter().position(|h| *h == name).ok_or_else(|| {
            err(format!("{f}: no column `{name}` (header: {})", crate::csv_input::one_line(&names.join(","))))
        })
    };
    let it = find(time)?;
    let ic: Vec<usize> = columns.iter().map(|c| find(c)).collect::<Result<_, _>>()?;
    let (mut t, mut cols) = (Vec::new(), vec![Vec::new(); columns.len()]);
    let mut record = csv::StringRecord::new();
    while rd.read_record(&mut record).map_err(csv_err)? {
        if record.len() == 1 && record[0].is_empty() {
            continue;
        }
        let line = record.position().map_or(0, |p| lines.of(p));
        let num = |i: usize| -> Result<f64, ScenarioError> {
            let c = record
                .get(i)
                .ok_or_else(|| err(format!("{f}: line {line}: missing column `{}` (column {})", names[i], i + 1)))?;
            c.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| {
                err(format!(
                    "{f}: line {line}, column `{}` (column {}): `{}` is not a finite number",
                    names[i],
                    i + 1,
                    crate::csv_input::shown(c)
                ))
            })
        };
        t.push(num(it)?);
        for (k, &i) in ic.iter().enumerate() {
            cols[k].push(num(i)?);
        }
    }
    Ok((t, cols, f))
}

/// The sliding-mode law (eqs. 27–31) of a heap-sized chain of `n` coordinates from
/// `[controller.sliding]`, on the nominal model and friction (SMC's, and RASMC's ideal law).
fn heap_sliding(
    v: &Validator,
    sl: &SlidingSpec,
    n: usize,
    nominal: dzlab_core::dynamics::chain::ChainModelDyn,
    nominal_friction: (Vec<f64>, Vec<f64>),
) -> Result<SmcDyn, ScenarioError> {
    let c = v.joint_values("controller.sliding.c", &sl.c, 0.0, "> 0 (1/s)", n)?;
    let kg = v.joint_values("controller.sliding.kg", &sl.kg, 0.0, ">= 0", n)?;
    let ks = v.joint_values("controller.sliding.ks", &sl.ks, 0.0, ">= 0", n)?;
    let boundary_layer = match (sl.switching, &sl.boundary_layer) {
        (SwitchingKind::Sign, _) => None,
        (SwitchingKind::BoundaryLayer, Some(phi)) => {
            Some(v.joint_values("controller.sliding.boundary_layer", phi, 0.0, "> 0 (rad/s)", n)?)
        }
        (SwitchingKind::BoundaryLayer, None) => return Err(v.missing_boundary_layer()),
    };
    SmcDyn::new((c, kg, ks), boundary_layer, sl.switching_sign.into(), nominal, nominal_friction)
        .map_err(|e| v.param("controller.sliding", e))
}

/// The arguments of RASMC's `2 n` RBF layers (every layer is built from the one
/// `[controller.estimator]`; the `f64` controller keeps `1/den`, not the width).
fn layer_args(e: &EstimatorSpec, n: usize) -> Vec<precision::LayerArgs> {
    let convention = match e.width_convention {
        WidthConventionSpec::TwoBSquared => WidthConvention::TwoBSquared,
        WidthConventionSpec::BSquared => WidthConvention::BSquared,
    };
    vec![precision::LayerArgs { centres: e.centres.clone(), width: e.width, convention }; 2 * n]
}
