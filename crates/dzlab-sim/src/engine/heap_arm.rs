//! # A chain of any joint count in the loop (heap-sized)
//!
//! [`super::arm::ArmSystem`] is monomorphised for `N = 1 …` [`crate::scenario::MAX_CHAIN_JOINTS`]
//! joints, everything on the stack. Beyond that, [`HeapArmSystem`] runs the same sample and
//! sub-step sequence on `Vec`s sized once from the file (a 50-joint humanoid, a 1000-joint chain):
//! the core's heap chain ([`ChainModelDyn`]: the same rigid-body code as the fixed-size chains),
//! the one RK4 ([`rk4_in`]), the PD law ([`PdDyn`]: the same joint law as [`dzlab_core::control::Pd`])
//! the sliding-mode law ([`SmcDyn`]: [`dzlab_core::control::Smc`]'s operations on the heap
//! chain's `M₀`, `C₀`, `G₀`) or RASMC ([`RasmcDyn`]: that law and
//! [`dzlab_core::control::Rasmc`]'s joint loops of the RBF networks),
//! each joint's actuator chain, and the sum-of-sines reference and disturbance on the same
//! oscillator banks ([`OscillatorBank`]). For a chain of up to 7 joints it therefore gives the
//! fixed-size loop's trace bit for bit (tested); the context is allocated once before the first
//! sample and the loop allocates nothing.
//!
//! A chain with mimic joints ([`HeapPlant::coupling`]) runs here whatever its size, in reduced
//! coordinates: the plant's `q̈ = M_r⁻¹ (τ − F − h_r)` and PD's gravity term `G_r` come from
//! [`dzlab_core::dynamics::chain::coupled`] (the full chain reduced by the constant coupling),
//! with its workspace allocated with the context.
//!
//! What runs here: `[controller] kind = "pd"`, `"smc"` or `"rasmc"` (`"pd"` only with mimic joints), the `[sensor]` stage (encoder, exact or
//! differentiated velocity, delay), `rk4` integration, sum-of-sines
//! (`recurrence` or `direct`) and `table` references, sum-of-sines disturbances; the scenario layer refuses the rest for
//! such a chain, naming the field.

use super::arm::{arm_row_is_finite, column_names_n};
use super::{Check, System, Timing, check_box};
use crate::engine::arm::Limits;
use crate::plant::DisturbanceSign;
use crate::reference::ReferenceTableDyn;
use crate::signal::{OscillatorBank, SumOfSines};
use dzlab_core::actuator::{Actuator, less_friction};
use dzlab_core::control::{PdDyn, RasmcDyn, RasmcDynState, SmcDyn, SmcDynWork};
use dzlab_core::dynamics::chain::coupled::{self, CoupledData, Coupling};
use dzlab_core::dynamics::chain::{ChainDataDyn, ChainModelDyn, heap};
use dzlab_core::dynamics::rk4::{Rk4Work, StagesIn, rk4_in};
use dzlab_core::sensor::{JointSensors, JointSensorsDyn};

/// Which of the three net inputs (at `t`, `t + h/2`, `t + h`) RK4 stage `S` uses.
use crate::plant::NET_OF_STAGE;

/// A joint reference of any joint count.
#[derive(Debug, Clone, PartialEq)]
pub enum HeapReference {
    /// Sums of sines, one per joint.
    Sines {
        /// One signal per joint.
        signals: Vec<SumOfSines>,
        /// `true`: the rotation recurrence on the control grid (as
        /// [`crate::reference::Reference::Sines`]); `false`: direct evaluation at `k T` (as
        /// `SinesExact`).
        recurrence: bool,
    },
    /// One sample per control tick (as [`crate::reference::Reference::Table`]).
    Table(ReferenceTableDyn),
}

/// The controller of a heap-sized chain.
#[derive(Debug, Clone, PartialEq)]
pub enum HeapController {
    /// `kind = "pd"`.
    Pd(PdDyn),
    /// `kind = "smc"` (its trace adds the surface `s_j`, as the fixed-size SMC's).
    Smc(SmcDyn),
    /// `kind = "rasmc"` (its trace adds `u_ideal_j`, `u_nn_j`, `dz_hat_j`, `s_j`, as the
    /// fixed-size RASMC's).
    Rasmc(Box<RasmcDyn>),
    /// `kind = "pd"` on a chain with mimic joints: the PD law (`pd`, without a gravity model of
    /// its own) plus, with gravity compensation, the nominal model's `G_r(q)` in reduced
    /// coordinates.
    PdCoupled {
        /// The joint law.
        pd: PdDyn,
        /// The nominal full chain and its coupling, or `None` (no gravity compensation).
        gravity: Option<Box<(ChainModelDyn, Coupling)>>,
    },
}

impl HeapController {
    /// The diagnostic channels it records after the base columns.
    pub fn diagnostic_names(&self) -> &'static [&'static str] {
        match self {
            Self::Pd(_) | Self::PdCoupled { .. } => &[],
            Self::Smc(_) => &["s"],
            Self::Rasmc(_) => dzlab_core::control::rasmc::DIAGNOSTICS,
        }
    }
}

/// The heap-sized plant: `M(q) q̈ + C q̇ + G + F(q̇) = u_D ± τ_d(t)`.
#[derive(Debug, Clone, PartialEq)]
pub struct HeapPlant {
    /// Rigid-body model (the truth): the full chain, mimic joints included.
    pub model: ChainModelDyn,
    /// The mimic joints' coupling to the coordinates (`None`: every joint is a coordinate).
    pub coupling: Option<Coupling>,
    /// Coulomb friction per joint \[N·m\].
    pub coulomb: Vec<f64>,
    /// Viscous friction per joint \[N·m·s/rad\].
    pub viscous: Vec<f64>,
    /// A sum of sines per joint, `τ_d(t)`.
    pub disturbance: Vec<SumOfSines>,
    /// Where it enters.
    pub sign: DisturbanceSign,
}

/// A chain of any joint count with its actuators and PD controller (borrowed configuration).
#[derive(Debug)]
pub struct HeapArmSystem<'a> {
    /// The plant.
    pub plant: &'a HeapPlant,
    /// Actuator chain per joint.
    pub actuators: &'a [Actuator],
    /// The measurement stage ([`JointSensors::IDEAL`]: the controller sees the plant's state).
    pub sensors: &'a JointSensors,
    /// The controller.
    pub controller: &'a HeapController,
    /// The reference.
    pub reference: &'a HeapReference,
    /// Initial angles \[rad\].
    pub q0: &'a [f64],
    /// Initial velocities \[rad/s\].
    pub dq0: &'a [f64],
    /// Timing.
    pub timing: Timing,
    /// Divergence limits.
    pub limits: Limits,
}

/// Run state of a [`HeapArmSystem`], allocated once.
#[derive(Debug)]
pub struct HeapArmContext {
    q: Vec<f64>,
    dq: Vec<f64>,
    q_next: Vec<f64>,
    dq_next: Vec<f64>,
    tau: Vec<f64>,
    u: Vec<f64>,
    q_ref: Vec<f64>,
    dq_ref: Vec<f64>,
    ddq_ref: Vec<f64>,
    reference: Option<OscillatorBank>,
    k: usize,
    /// The measurement stage's state (`None` for ideal sensors) and what it gives the controller.
    sensors: Option<JointSensorsDyn>,
    q_meas: Vec<f64>,
    dq_meas: Vec<f64>,
    disturbance: OscillatorBank,
    net: [Vec<f64>; 3],
    rhs: Vec<f64>,
    rk4: Rk4Work<Vec<f64>>,
    plant_data: ChainDataDyn,
    plant_coupled: Option<CoupledData>,
    controller: ControllerWork,
}

/// The controller's workspace, of its kind.
#[derive(Debug)]
enum ControllerWork {
    /// The gravity model's workspace.
    Pd(ChainDataDyn),
    /// The nominal model's workspace and the surface `s` (recorded).
    Smc(SmcDynWork, Vec<f64>),
    /// The reduced gravity's workspace (gravity compensation on a chain with mimic joints).
    PdCoupled(Option<CoupledData>),
    /// The weights, the last sample's signals (recorded) and the nominal model's workspace.
    Rasmc(Box<RasmcDynState>),
}

/// The RK4 stages of one plant sub-step: `q̈ = ABA(q, q̇, net_S − F(q̇))`.
struct Stages<'a> {
    plant: &'a HeapPlant,
    net: &'a [Vec<f64>; 3],
    rhs: &'a mut [f64],
    data: &'a mut ChainDataDyn,
    coupled: Option<&'a mut CoupledData>,
}

impl StagesIn<[f64]> for Stages<'_> {
    #[inline]
    fn accel_into<const S: usize>(&mut self, q: &[f64], dq: &[f64], out: &mut [f64]) {
        let net = &self.net[NET_OF_STAGE[S]];
        // Eq. (1)'s drive less friction, the core's one `less_friction` per joint (as the
        // fixed-size plant's `Friction::input`), then the chain's ABA.
        for j in 0..q.len() {
            self.rhs[j] = less_friction(net[j], self.plant.coulomb[j], self.plant.viscous[j], dq[j]);
        }
        match (&self.plant.coupling, &mut self.coupled) {
            (Some(c), Some(w)) => out.copy_from_slice(coupled::aba(&self.plant.model, c, w, q, dq, self.rhs)),
            _ => out.copy_from_slice(heap::aba(&self.plant.model, self.data, q, dq, self.rhs)),
        }
    }
}

impl System for HeapArmSystem<'_> {
    type Context = HeapArmContext;

    fn columns(&self) -> Vec<String> {
        column_names_n(self.q0.len(), self.controller.diagnostic_names())
    }

    fn timing(&self) -> Timing {
        self.timing
    }

    fn context(&self) -> HeapArmContext {
        let n = self.q0.len();
        let h = self.timing.control_period / self.timing.substeps as f64;
        let z = || vec![0.0; n];
        HeapArmContext {
            q: self.q0.to_vec(),
            dq: self.dq0.to_vec(),
            q_next: z(),
            dq_next: z(),
            tau: z(),
            u: z(),
            q_ref: z(),
            dq_ref: z(),
            ddq_ref: z(),
            reference: match self.reference {
                HeapReference::Sines { signals, recurrence: true } => {
                    Some(OscillatorBank::new(signals, self.timing.control_period))
                }
                _ => None,
            },
            k: 0,
            sensors: (!self.sensors.is_ideal())
                .then(|| JointSensorsDyn::new(*self.sensors, self.timing.control_period, self.q0, self.dq0)),
            q_meas: z(),
            dq_meas: z(),
            disturbance: OscillatorBank::new(&self.plant.disturbance, 0.5 * h),
            net: [z(), z(), z()],
            rhs: z(),
            rk4: Rk4Work::new(z),
            plant_data: ChainDataDyn::new(self.plant.model.dof()),
            plant_coupled: self.plant.coupling.as_ref().map(CoupledData::new),
            controller: match self.controller {
                HeapController::Pd(_) => ControllerWork::Pd(ChainDataDyn::new(n)),
                HeapController::PdCoupled { gravity, .. } => {
                    ControllerWork::PdCoupled(gravity.as_ref().map(|g| CoupledData::new(&g.1)))
                }
                HeapController::Smc(_) => ControllerWork::Smc(SmcDynWork::new(n), z()),
                HeapController::Rasmc(r) => ControllerWork::Rasmc(Box::new(r.initial_state())),
            },
        }
    }

    fn sample(&self, ctx: &mut HeapArmContext, _k: usize, t: f64, row: &mut [f64]) {
        let n = ctx.q.len();
        match (&mut ctx.reference, self.reference) {
            (Some(o), _) => {
                o.eval_into(&mut ctx.q_ref, &mut ctx.dq_ref, &mut ctx.ddq_ref);
                o.advance();
            }
            (None, HeapReference::Sines { signals, .. }) => {
                let tk = ctx.k as f64 * self.timing.control_period;
                for (j, s) in signals.iter().enumerate() {
                    (ctx.q_ref[j], ctx.dq_ref[j], ctx.ddq_ref[j]) = s.eval(tk);
                }
            }
            (None, HeapReference::Table(tab)) => {
                let (q, dq, ddq) = tab.row(ctx.k);
                ctx.q_ref.copy_from_slice(q);
                ctx.dq_ref.copy_from_slice(dq);
                ctx.ddq_ref.copy_from_slice(ddq);
            }
        }
        ctx.k += 1;
        let measured = match &mut ctx.sensors {
            None => (&ctx.q[..], &ctx.dq[..]),
            Some(s) => {
                s.measure(&ctx.q, &ctx.dq, &mut ctx.q_meas, &mut ctx.dq_meas);
                (&ctx.q_meas[..], &ctx.dq_meas[..])
            }
        };
        let reference = (&ctx.q_ref[..], &ctx.dq_ref[..], &ctx.ddq_ref[..]);
        match (self.controller, &mut ctx.controller) {
            (HeapController::Pd(pd), ControllerWork::Pd(data)) => {
                pd.update_into(data, measured, (reference.0, reference.1), &mut ctx.u);
            }
            (HeapController::PdCoupled { pd, gravity }, ControllerWork::PdCoupled(w)) => {
                pd.update_into(&mut ctx.plant_data, measured, (reference.0, reference.1), &mut ctx.u);
                if let (Some(g), Some(w)) = (gravity, w) {
                    for (u, g) in ctx.u.iter_mut().zip(coupled::gravity(&g.0, &g.1, w, measured.0)) {
                        *u += g;
                    }
                }
            }
            (HeapController::Smc(smc), ControllerWork::Smc(w, s)) => {
                smc.update_into(w, measured, reference, &mut ctx.u, s);
            }
            (HeapController::Rasmc(r), ControllerWork::Rasmc(st)) => {
                r.command_into(st, measured, reference, &mut ctx.u);
            }
            _ => unreachable!("the context is made for its system's controller"),
        }
        for j in 0..n {
            ctx.tau[j] = self.actuators[j].output(ctx.u[j]);
        }
        // RASMC learns after the command has gone out (the fixed-size loop's order).
        if let (HeapController::Rasmc(r), ControllerWork::Rasmc(st)) = (self.controller, &mut ctx.controller) {
            r.adapt(st);
        }
        row[0] = t;
        for (j, r) in row[1..1 + 5 * n].chunks_exact_mut(5).enumerate() {
            r.copy_from_slice(&[ctx.q[j], ctx.dq[j], ctx.q_ref[j], ctx.u[j], ctx.tau[j]]);
        }
        match (self.controller, &ctx.controller) {
            (_, ControllerWork::Smc(_, s)) => row[1 + 5 * n..1 + 6 * n].copy_from_slice(s),
            (HeapController::Rasmc(r), ControllerWork::Rasmc(st)) => r.diagnostics_into(st, &mut row[1 + 5 * n..]),
            _ => {}
        }
    }

    #[inline(always)]
    fn sample_is_finite(&self, row: &[f64]) -> bool {
        arm_row_is_finite(row, self.q0.len())
    }

    fn advance(&self, ctx: &mut HeapArmContext, _t: f64, h: f64) {
        // The signed disturbance at t, t + h/2, t + h on the half-step grid (as
        // `plant::step_disturbance`: two advances per step), and the net inputs.
        for (i, net) in ctx.net.iter_mut().enumerate() {
            if i > 0 {
                ctx.disturbance.advance();
            }
            ctx.disturbance.value_into(net);
            for (x, tau) in net.iter_mut().zip(&ctx.tau) {
                *x = tau + self.plant.sign.apply(*x);
            }
        }
        let mut stages = Stages {
            plant: self.plant,
            net: &ctx.net,
            rhs: &mut ctx.rhs,
            data: &mut ctx.plant_data,
            coupled: ctx.plant_coupled.as_mut(),
        };
        rk4_in(&ctx.q[..], &ctx.dq[..], h, &mut stages, &mut ctx.rk4, &mut ctx.q_next[..], &mut ctx.dq_next[..]);
        core::mem::swap(&mut ctx.q, &mut ctx.q_next);
        core::mem::swap(&mut ctx.dq, &mut ctx.dq_next);
    }

    fn check(&self, ctx: &HeapArmContext) -> Check {
        check_box(&ctx.q, &ctx.dq, self.limits.max_abs_q, self.limits.max_abs_dq)
    }

    fn state(&self, ctx: &HeapArmContext) -> (Vec<f64>, Vec<f64>) {
        (ctx.q.clone(), ctx.dq.clone())
    }
}
