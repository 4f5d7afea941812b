//! The runtime of a built scenario: [`ArmBuilt`], [`HeapBuilt`], [`AnyBuilt`] (the controller,
//! [`AnyController`], is generated with the kinds in [`crate::scenario::controllers`]).

use super::*;
use crate::discrete_control::SampledLoopCheck;
use crate::engine::TraceRecorder;
use crate::engine::arm::ArmSystem;
use crate::engine::heap_arm::{HeapArmSystem, HeapController, HeapPlant, HeapReference};
use crate::engine::{self, Observer, Termination};
use crate::joint_limits::{JointLimitCrossing, JointLimits};
use crate::metrics::MetricSettings;
use crate::plant::{Plant, State};
use crate::reference::Reference;
use crate::scenario::controllers::each_controller;
use crate::simulator::{RunOutput, SimConfig};
use dzlab_core::actuator::Actuator;
use dzlab_core::control::Controller;
use dzlab_core::dynamics::chain::ChainModel;
use dzlab_core::dynamics::{Manipulator, TwoLinkArm, TwoLinkInertial};
use dzlab_core::sensor::JointSensors;

/// A validated scenario of `N` joints on the rigid-body model `M`, ready to run.
#[derive(Debug, Clone)]
pub struct ArmBuilt<const N: usize, M> {
    /// Scenario name.
    pub name: String,
    /// Controller kind.
    pub kind: ControllerKind,
    /// Timing.
    pub sim: SimConfig,
    /// True plant.
    pub plant: Plant<N, M>,
    /// Actuators.
    pub actuators: [Actuator; N],
    /// The measurement stage.
    pub sensors: JointSensors,
    /// Controller.
    pub controller: AnyController<N, M>,
    /// Reference.
    pub reference: Reference<N>,
    /// Initial state.
    pub x0: State<N>,
    /// Metric settings.
    pub metrics: MetricSettings,
    /// For a `cartesian_line` reference: the IK's largest distance from the line \[m\].
    pub ik_max_error_m: Option<f64>,
    /// For a controller with a discrete PD part (`discrete_pd`, `actor_critic`): the stability
    /// check of that part under the zero-order hold.
    pub loop_check: Option<SampledLoopCheck>,
    /// A chain's joint position limits under `[limits] joints = "warn" | "stop"` (`None`: nothing
    /// to check — `"ignore"`, a 2-link arm, a chain without limits).
    pub joint_limits: Option<JointLimits>,
}

/// The 2-link arm's built scenario (study A).
pub type Built = ArmBuilt<JOINTS, TwoLinkArm>;

impl<const N: usize, M: Manipulator<N>> ArmBuilt<N, M> {
    /// Runs the scenario through the engine, recording the trace.
    pub fn run(&self) -> RunOutput {
        let mut rec = TraceRecorder::default();
        let termination = self.run_observed(&mut [&mut rec]);
        RunOutput { trace: rec.into_trace(), termination }
    }

    /// Runs the scenario through the engine, feeding every row to `observers` (and to the watch
    /// of the joint position limits, [`crate::joint_limits`], whose crossings are dropped: see
    /// [`Self::run_watched`]).
    pub fn run_observed(&self, observers: &mut [&mut dyn Observer]) -> Termination {
        self.run_watched(observers).0
    }

    /// [`Self::run_observed`], and the first crossing of each joint that left its position limits.
    pub fn run_watched(&self, observers: &mut [&mut dyn Observer]) -> (Termination, Vec<JointLimitCrossing>) {
        watched(self.joint_limits.as_ref(), observers, |obs| self.run_engine(obs))
    }

    fn run_engine(&self, observers: &mut [&mut dyn Observer]) -> Termination {
        each_controller!(&self.controller, k => engine::run(&self.system_with(&self.plant, k), observers))
    }

    /// The engine's system of this scenario with `plant` and `controller` in place of its own
    /// (its actuators, sensor, reference, initial state, timing and limits): the one
    /// constructor of its [`ArmSystem`] (the servo stage's plants run through it too).
    pub(crate) fn system_with<'a, P, C>(&'a self, plant: &'a P, controller: &'a C) -> ArmSystem<'a, N, P, C> {
        ArmSystem {
            plant,
            actuators: &self.actuators,
            sensors: &self.sensors,
            controller,
            reference: &self.reference,
            x0: self.x0,
            timing: self.sim.timing(),
            limits: self.sim.limits(),
        }
    }

    /// The trace's column names (as the run's first call to [`Observer::start`] gives them).
    pub fn columns(&self) -> Vec<String> {
        each_controller!(&self.controller, k => crate::engine::arm::column_names::<N>(k.diagnostic_names()))
    }
}

/// A validated chain scenario of any joint count on the heap ([`HeapArmSystem`]), ready to run.
#[derive(Debug, Clone)]
pub struct HeapBuilt {
    /// Scenario name.
    pub name: String,
    /// Controller kind (`pd`, `smc` or `rasmc`).
    pub kind: ControllerKind,
    /// Timing.
    pub sim: SimConfig,
    /// True plant.
    pub plant: HeapPlant,
    /// Actuators, one per joint.
    pub actuators: Vec<Actuator>,
    /// The measurement stage, the same on every joint.
    pub sensors: JointSensors,
    /// Controller.
    pub controller: HeapController,
    /// Reference.
    pub reference: HeapReference,
    /// Initial angles \[rad\].
    pub q0: Vec<f64>,
    /// Initial velocities \[rad/s\].
    pub dq0: Vec<f64>,
    /// Metric settings.
    pub metrics: MetricSettings,
    /// Always `None` (no `cartesian_line` here).
    pub ik_max_error_m: Option<f64>,
    /// Always `None` (no discrete PD part).
    pub loop_check: Option<SampledLoopCheck>,
    /// The joint position limits under `[limits] joints = "warn" | "stop"` (see [`ArmBuilt`]).
    pub joint_limits: Option<JointLimits>,
}

impl HeapBuilt {
    fn system(&self) -> HeapArmSystem<'_> {
        HeapArmSystem {
            plant: &self.plant,
            actuators: &self.actuators,
            sensors: &self.sensors,
            controller: &self.controller,
            reference: &self.reference,
            q0: &self.q0,
            dq0: &self.dq0,
            timing: self.sim.timing(),
            limits: self.sim.limits(),
        }
    }

    /// Runs the scenario through the engine, recording the trace.
    pub fn run(&self) -> RunOutput {
        let mut rec = TraceRecorder::default();
        let termination = self.run_observed(&mut [&mut rec]);
        RunOutput { trace: rec.into_trace(), termination }
    }

    /// Runs the scenario through the engine, feeding every row to `observers` (see
    /// [`ArmBuilt::run_observed`]).
    pub fn run_observed(&self, observers: &mut [&mut dyn Observer]) -> Termination {
        self.run_watched(observers).0
    }

    /// [`Self::run_observed`], and the first crossing of each joint that left its position limits.
    pub fn run_watched(&self, observers: &mut [&mut dyn Observer]) -> (Termination, Vec<JointLimitCrossing>) {
        watched(self.joint_limits.as_ref(), observers, |obs| engine::run(&self.system(), obs))
    }

    /// The trace's column names.
    pub fn columns(&self) -> Vec<String> {
        crate::engine::arm::column_names_n(self.q0.len(), self.controller.diagnostic_names())
    }
}

/// Runs `run` with `observers`, and first the watch of `limits` when there is one.
fn watched(
    limits: Option<&JointLimits>,
    observers: &mut [&mut dyn Observer],
    run: impl FnOnce(&mut [&mut dyn Observer]) -> Termination,
) -> (Termination, Vec<JointLimitCrossing>) {
    let Some(limits) = limits else {
        return (run(observers), Vec::new());
    };
    let mut watch = limits.watch();
    let termination = {
        let mut all: Vec<&mut dyn Observer> = Vec::with_capacity(observers.len() + 1);
        all.push(&mut watch);
        all.extend(observers.iter_mut().map(|o| &mut **o as &mut dyn Observer));
        run(&mut all)
    };
    (termination, watch.crossings())
}

/// A built scenario of any arm: the closed-form 2-link arm, or a chain with its joint count as a
/// type parameter (boxed: the chain variants hold their models inline). The 2-link variant is kept
/// inline, as [`Scenario::build`] hands it out by value; one value exists per run.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum AnyBuilt {
    /// `[plant] kind = "two_link"`.
    TwoLink(Built),
    /// `[plant] kind = "two_link_inertial"` (seed 002's arm).
    TwoLinkInertial(Box<ArmBuilt<2, TwoLinkInertial>>),
    /// A 1-joint chain.
    Chain1(Box<ArmBuilt<1, ChainModel<1>>>),
    /// A 2-joint chain.
    Chain2(Box<ArmBuilt<2, ChainModel<2>>>),
    /// A 3-joint chain.
    Chain3(Box<ArmBuilt<3, ChainModel<3>>>),
    /// A 4-joint chain.
    Chain4(Box<ArmBuilt<4, ChainModel<4>>>),
    /// A 5-joint chain.
    Chain5(Box<ArmBuilt<5, ChainModel<5>>>),
    /// A 6-joint chain.
    Chain6(Box<ArmBuilt<6, ChainModel<6>>>),
    /// A 7-joint chain.
    Chain7(Box<ArmBuilt<7, ChainModel<7>>>),
    /// A chain of more than [`MAX_CHAIN_JOINTS`] joints, or one with mimic joints (heap-sized:
    /// PD, SMC or RASMC).
    Heap(Box<HeapBuilt>),
    /// A 1-joint pendulum chain driven by `[[actuator]] kind = "servo"` (voltage mode): the
    /// servo is the plant ([`ServoBuilt`]).
    Servo(Box<ServoBuilt>),
}

/// Runs `$e` with `$b` bound to the built arm of every variant (the servo's `arm`: its
/// controller, sensor, reference, timing; not what runs). `each_built!(@mut x, b => ...)` borrows
/// it mutably.
macro_rules! each_built {
    ($(@$m:tt)? $self:expr, $b:ident => $e:expr) => {
        match $self {
            AnyBuilt::TwoLink($b) => $e,
            AnyBuilt::TwoLinkInertial($b) => $e,
            AnyBuilt::Chain1($b) => $e,
            AnyBuilt::Chain2($b) => $e,
            AnyBuilt::Chain3($b) => $e,
            AnyBuilt::Chain4($b) => $e,
            AnyBuilt::Chain5($b) => $e,
            AnyBuilt::Chain6($b) => $e,
            AnyBuilt::Chain7($b) => $e,
            AnyBuilt::Heap($b) => $e,
            AnyBuilt::Servo(s) => {
                let $b = &$($m)? s.arm;
                $e
            }
        }
    };
}

impl AnyBuilt {
    /// Runs the scenario.
    pub fn run(&self) -> RunOutput {
        match self {
            AnyBuilt::Servo(s) => s.run(),
            _ => each_built!(self, b => b.run()),
        }
    }

    /// Runs the scenario through the engine, feeding every row to `observers`.
    pub fn run_observed(&self, observers: &mut [&mut dyn Observer]) -> Termination {
        match self {
            AnyBuilt::Servo(s) => s.run_observed(observers),
            _ => each_built!(self, b => b.run_observed(observers)),
        }
    }

    /// [`Self::run_observed`], and the first crossing of each joint that left its position limits
    /// (`[limits] joints = "warn" | "stop"`, [`crate::joint_limits`]).
    pub fn run_watched(&self, observers: &mut [&mut dyn Observer]) -> (Termination, Vec<JointLimitCrossing>) {
        match self {
            // The servo runs its own plant (not the arm's rigid pendulum), watched the same way.
            AnyBuilt::Servo(s) => watched(s.arm.joint_limits.as_ref(), observers, |obs| s.run_observed(obs)),
            _ => each_built!(self, b => b.run_watched(observers)),
        }
    }

    /// The joint position limits the runs check (`None`: none).
    pub fn joint_limits(&self) -> Option<&JointLimits> {
        each_built!(self, b => b.joint_limits.as_ref())
    }

    /// Sets the joint position limits the runs check.
    pub fn set_joint_limits(&mut self, limits: Option<JointLimits>) {
        each_built!(@mut self, b => b.joint_limits = limits)
    }

    /// The trace's column names.
    pub fn columns(&self) -> Vec<String> {
        each_built!(self, b => b.columns())
    }

    /// Runs and computes the SPEC metrics (`name` = the scenario's name), with the joint
    /// position-limit crossings.
    pub fn run_with_metrics(&self, name: &str) -> (RunOutput, crate::metrics::RunMetrics) {
        let mut rec = TraceRecorder::default();
        let (termination, crossings) = self.run_watched(&mut [&mut rec]);
        let output = RunOutput { trace: rec.into_trace(), termination };
        let mut metrics = crate::metrics::RunMetrics::compute(
            name,
            self.kind().as_str(),
            output.termination.kind(),
            &output.trace,
            self.joints(),
            self.metrics(),
        );
        metrics.joint_limits = crossings;
        (output, metrics)
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        each_built!(self, b => b.actuators.len())
    }

    /// Controller kind.
    pub fn kind(&self) -> ControllerKind {
        each_built!(self, b => b.kind)
    }

    /// Metric settings.
    pub fn metrics(&self) -> &MetricSettings {
        each_built!(self, b => &b.metrics)
    }

    /// Timing and limits.
    pub fn sim(&self) -> &SimConfig {
        each_built!(self, b => &b.sim)
    }

    /// For a `cartesian_line` reference: the IK's largest distance from the line \[m\].
    pub fn ik_max_error_m(&self) -> Option<f64> {
        each_built!(self, b => b.ik_max_error_m)
    }

    /// The sampled-loop check of a discrete PD part (`discrete_pd`, `actor_critic`).
    pub fn loop_check(&self) -> Option<&SampledLoopCheck> {
        each_built!(self, b => b.loop_check.as_ref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The engine's trace with `AnyController` run as one `Controller` equals its own per-kind
    /// dispatch's, bit for bit.
    fn same_trace<const N: usize, M: Manipulator<N>>(b: &ArmBuilt<N, M>, what: &str) {
        let own = b.run();
        let system = ArmSystem {
            plant: &b.plant,
            actuators: &b.actuators,
            sensors: &b.sensors,
            controller: &b.controller,
            reference: &b.reference,
            x0: b.x0,
            timing: b.sim.timing(),
            limits: b.sim.limits(),
        };
        let mut rec = TraceRecorder::default();
        let termination = engine::run(&system, &mut [&mut rec]);
        let one = rec.into_trace();
        assert_eq!(termination, own.termination, "{what}");
        assert_eq!(one.names(), own.trace.names(), "{what}");
        assert!(own.trace.len() > 40, "{what}: {} rows", own.trace.len());
        let bits = |t: crate::trace::Trace| t.into_parts().1.into_iter().map(f64::to_bits).collect::<Vec<_>>();
        assert_eq!(bits(one), bits(own.trace), "{what}");
    }

    /// The engine on `AnyController` as one `Controller` (the dispatch PIL and users take) gives
    /// the trace of the engine's own per-kind dispatch, for every kind, f32 and a chain.
    #[test]
    fn any_controller_as_one_controller_runs_the_same_trace() {
        for (file, extra) in [
            ("scenarios/ffsgr_pd.toml", None),
            ("scenarios/ffsgr_smc.toml", None),
            ("scenarios/ffsgr_rasmc.toml", None),
            ("scenarios/ffsgr_rasmc.toml", Some("controller.precision=\"f32\"")),
            ("scenarios/ac_pd_small.toml", None),
            ("scenarios/ac_robust_small.toml", None),
            ("scenarios/ac_actor_critic_small.toml", None),
            ("scenarios/ffsgr6_rasmc.toml", None),
        ] {
            let text = crate::builtin::get(file).unwrap();
            let mut set = vec!["duration=0.5".to_string()];
            set.extend(extra.map(String::from));
            // The checkout's path, where a chain's model file is found.
            let path = format!("{}/../../{file}", env!("CARGO_MANIFEST_DIR"));
            let sc = Scenario::from_toml_str(text, &path, &set).unwrap();
            let what = format!("{file} {extra:?}");
            match sc.build_arm(&path).unwrap() {
                AnyBuilt::TwoLink(b) => same_trace(&b, &what),
                AnyBuilt::TwoLinkInertial(b) => same_trace(b.as_ref(), &what),
                AnyBuilt::Chain6(b) => same_trace(b.as_ref(), &what),
                _ => panic!("{what}: an arm of this test's list"),
            }
        }
    }
}
