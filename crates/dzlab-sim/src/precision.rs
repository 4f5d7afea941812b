//! # Single-precision controllers in the double-precision loop
//!
//! `[controller] precision = "f32"` runs the controller as the core's single-precision build
//! (`dzlab-core-f32`: the same sources with `Real = f32`), the arithmetic a Cortex-M4F's FPU does
//! in hardware; the plant, the actuator, the sensors and the trace stay `f64`. The loop sees an
//! ordinary [`Controller`] ([`SingleCtl`]): each sample is rounded to `f32` field by field (`as
//! f32`), the command comes back widened (`as f64`) — exactly what the `f32` firmware does with the
//! `f64` fields of a wire frame, so a processor-in-the-loop run of the `f32` board equals this
//! simulation bit for bit.
//!
//! The `f32` controller is *lowered* from the validated `f64` one: every parameter rounded once
//! (`as f32`) and passed to the single-precision constructors, which recompute what they derive
//! (the RBF layers' `1/den`, their lattice) in `f32`. Available for `pd`, `smc` and `rasmc` on
//! the 2-link arm (`[plant] kind = "two_link"`, what the firmware runs) and on URDF/DH chains;
//! any other combination is a scenario error naming `controller.precision`.
//!
//! Default `"f64"`: every existing scenario and its frozen results are unchanged.

use dzlab_core::control::{Controller, Sample};
use dzlab_core::dynamics::TwoLinkArm;
use dzlab_core::dynamics::chain::ChainModel;
use dzlab_core::estimator::WidthConvention;
use dzlab_core::{ParamError, Vector};
use dzlab_core_f32 as single;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Arithmetic of the controller (`[controller] precision`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// Double precision, the core as the simulator builds it (default).
    #[default]
    F64,
    /// Single precision (`dzlab-core-f32`), as a Cortex-M4F computes.
    F32,
}

impl Precision {
    /// The name in scenario files.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::F64 => "f64",
            Self::F32 => "f32",
        }
    }
}

/// The 2-link nominal model in single precision.
pub type SingleArm = single::dynamics::TwoLinkArm;

/// A serial chain (URDF/DH arm) in single precision.
pub type SingleChain<const N: usize> = single::dynamics::chain::ChainModel<N>;

/// A single-precision controller: of the 2-link arm (the kinds the firmware runs), or of an
/// `N`-joint chain.
#[derive(Debug, Clone, PartialEq)]
pub enum Single<const N: usize = 2> {
    /// PD (with or without gravity compensation) of the 2-link arm.
    Pd(single::control::Pd<2, SingleArm>),
    /// Sliding-mode control, eq. (31), of the 2-link arm.
    Smc(single::control::Smc<2, SingleArm>),
    /// RASMC of the 2-link arm (boxed: its layers are large).
    Rasmc(Box<single::control::Rasmc<2, SingleArm>>),
    /// PD of a chain.
    ChainPd(Box<single::control::Pd<N, SingleChain<N>>>),
    /// SMC of a chain.
    ChainSmc(Box<single::control::Smc<N, SingleChain<N>>>),
    /// RASMC of a chain.
    ChainRasmc(Box<single::control::Rasmc<N, SingleChain<N>>>),
}

/// The state of a [`Single`] controller.
#[derive(Debug, Clone, PartialEq)]
pub enum SingleState<const N: usize = 2> {
    /// PD keeps nothing.
    Pd,
    /// SMC's last `s` (2-link).
    Smc(single::control::SmcState<2>),
    /// RASMC's weights and signals (2-link).
    Rasmc(Box<single::control::RasmcState<2>>),
    /// SMC's last `s` (chain).
    ChainSmc(single::control::SmcState<N>),
    /// RASMC's weights and signals (chain).
    ChainRasmc(Box<single::control::RasmcState<N>>),
}

/// A [`Single`] controller as a controller of the `f64` loop of `N` joints. The 2-link variants
/// exist only with `N = 2` ([`SingleCtl::new`] checks).
#[derive(Debug, Clone, PartialEq)]
pub struct SingleCtl<const N: usize> {
    /// The single-precision controller.
    pub inner: Single<N>,
}

impl<const N: usize> SingleCtl<N> {
    /// Wraps `inner`; a 2-link controller needs `N = 2`.
    pub fn new(inner: Single<N>) -> Self {
        assert!(
            N == 2 || matches!(inner, Single::ChainPd(_) | Single::ChainSmc(_) | Single::ChainRasmc(_)),
            "a 2-link controller in a {N}-joint loop"
        );
        Self { inner }
    }
}

/// Diagnostic channels of RASMC (the most of any [`Single`] kind) times the most joints of a
/// chain (`scenario::MAX_CHAIN_JOINTS`).
const MAX_DIAG: usize = 4 * 7;

/// The first `K` entries of `v` rounded to single precision (`K = N`, or 2 for a 2-link
/// controller, whose loop has `N = 2`).
#[inline(always)]
fn lower_vec<const K: usize, const N: usize>(v: &Vector<N>) -> single::Vector<K> {
    single::Vector::<K>::from_fn(|i, _| v[i] as f32)
}

/// The sample as the `f32` firmware builds it from a wire frame: every field rounded (`as f32`).
#[inline]
pub fn lower_sample<const K: usize, const N: usize>(y: &Sample<N>) -> single::control::Sample<K> {
    single::control::Sample {
        t: y.t as f32,
        q: lower_vec(&y.q),
        dq: lower_vec(&y.dq),
        q_ref: lower_vec(&y.q_ref),
        dq_ref: lower_vec(&y.dq_ref),
        ddq_ref: lower_vec(&y.ddq_ref),
        q_ref_ahead: y.q_ref_ahead.as_ref().map(lower_vec),
    }
}

#[inline(always)]
fn widen<const K: usize, const N: usize>(u: single::Vector<K>) -> Vector<N> {
    Vector::<N>::from_fn(|i, _| u[i] as f64)
}

const WRONG_STATE: &str = "a SingleState comes from its own controller's initial_state";

impl<const N: usize> Controller<N> for SingleCtl<N> {
    type State = SingleState<N>;

    fn initial_state(&self) -> SingleState<N> {
        use single::control::Controller as _;
        match &self.inner {
            Single::Pd(_) | Single::ChainPd(_) => SingleState::Pd,
            Single::Smc(c) => SingleState::Smc(c.initial_state()),
            Single::Rasmc(c) => SingleState::Rasmc(Box::new(c.initial_state())),
            Single::ChainSmc(c) => SingleState::ChainSmc(c.initial_state()),
            Single::ChainRasmc(c) => SingleState::ChainRasmc(Box::new(c.initial_state())),
        }
    }

    #[inline]
    fn update(&self, st: &mut SingleState<N>, y: &Sample<N>) -> Vector<N> {
        let u = self.command(st, y);
        self.adapt(st, y);
        u
    }

    #[inline]
    fn command(&self, st: &mut SingleState<N>, y: &Sample<N>) -> Vector<N> {
        use single::control::Controller as _;
        match (&self.inner, st) {
            (Single::Pd(c), SingleState::Pd) => widen(c.command(&mut (), &lower_sample(y))),
            (Single::Smc(c), SingleState::Smc(s)) => widen(c.command(s, &lower_sample(y))),
            (Single::Rasmc(c), SingleState::Rasmc(s)) => widen(c.command(s, &lower_sample(y))),
            (Single::ChainPd(c), SingleState::Pd) => widen(c.command(&mut (), &lower_sample(y))),
            (Single::ChainSmc(c), SingleState::ChainSmc(s)) => widen(c.command(s, &lower_sample(y))),
            (Single::ChainRasmc(c), SingleState::ChainRasmc(s)) => widen(c.command(s, &lower_sample(y))),
            _ => unreachable!("{WRONG_STATE}"),
        }
    }

    #[inline]
    fn adapt(&self, st: &mut SingleState<N>, y: &Sample<N>) {
        use single::control::Controller as _;
        match (&self.inner, st) {
            (Single::Pd(c), SingleState::Pd) => c.adapt(&mut (), &lower_sample(y)),
            (Single::Smc(c), SingleState::Smc(s)) => c.adapt(s, &lower_sample(y)),
            (Single::Rasmc(c), SingleState::Rasmc(s)) => c.adapt(s, &lower_sample(y)),
            (Single::ChainPd(c), SingleState::Pd) => c.adapt(&mut (), &lower_sample(y)),
            (Single::ChainSmc(c), SingleState::ChainSmc(s)) => c.adapt(s, &lower_sample(y)),
            (Single::ChainRasmc(c), SingleState::ChainRasmc(s)) => c.adapt(s, &lower_sample(y)),
            _ => unreachable!("{WRONG_STATE}"),
        }
    }

    fn diagnostic_names(&self) -> &'static [&'static str] {
        use single::control::Controller as _;
        match &self.inner {
            Single::Pd(c) => c.diagnostic_names(),
            Single::Smc(c) => c.diagnostic_names(),
            Single::Rasmc(c) => c.diagnostic_names(),
            Single::ChainPd(c) => c.diagnostic_names(),
            Single::ChainSmc(c) => c.diagnostic_names(),
            Single::ChainRasmc(c) => c.diagnostic_names(),
        }
    }

    fn diagnostics(&self, st: &SingleState<N>, out: &mut [f64]) {
        use single::control::Controller as _;
        let mut d = [0.0f32; MAX_DIAG];
        let d = &mut d[..out.len()];
        match (&self.inner, st) {
            (Single::Pd(c), SingleState::Pd) => c.diagnostics(&(), d),
            (Single::Smc(c), SingleState::Smc(s)) => c.diagnostics(s, d),
            (Single::Rasmc(c), SingleState::Rasmc(s)) => c.diagnostics(s, d),
            (Single::ChainPd(c), SingleState::Pd) => c.diagnostics(&(), d),
            (Single::ChainSmc(c), SingleState::ChainSmc(s)) => c.diagnostics(s, d),
            (Single::ChainRasmc(c), SingleState::ChainRasmc(s)) => c.diagnostics(s, d),
            _ => unreachable!("{WRONG_STATE}"),
        }
        for (o, &x) in out.iter_mut().zip(d.iter()) {
            *o = x as f64;
        }
    }
}

/// A single-precision constructor's rejection: a parameter that is valid in `f64` can still fail
/// in `f32` (e.g. one that rounds to `inf`). `table` is the scenario table the parameter comes
/// from (`controller.sliding`, …), `error` the `f64` error type (the value widened).
#[derive(Debug, Clone, PartialEq)]
pub struct LowerError {
    /// The scenario table of the parameter.
    pub table: &'static str,
    /// The constructor's error.
    pub error: ParamError,
}

/// `e` from the table `table`.
fn widen_error(table: &'static str) -> impl Fn(single::ParamError) -> LowerError {
    move |e| LowerError { table, error: ParamError::new(e.field, e.value as f64, e.allowed) }
}

/// A nominal model of the `f64` build that has a single-precision counterpart.
pub trait LowerModel<const N: usize> {
    /// Its single-precision type.
    type Single: single::dynamics::Manipulator<N> + Copy;
    /// The model with every parameter rounded once (`as f32`); `table` names its scenario table
    /// in errors.
    fn lower(&self, table: &'static str) -> Result<Self::Single, LowerError>;
}

impl LowerModel<2> for TwoLinkArm {
    type Single = SingleArm;

    fn lower(&self, table: &'static str) -> Result<SingleArm, LowerError> {
        let m = self;
        let g1 = match m.g1_form {
            dzlab_core::dynamics::G1Form::Standard => single::dynamics::G1Form::Standard,
            dzlab_core::dynamics::G1Form::AsPrinted => single::dynamics::G1Form::AsPrinted,
        };
        SingleArm::new(m.m1 as f32, m.m2 as f32, m.l1 as f32, m.l2 as f32, m.g as f32, g1).map_err(widen_error(table))
    }
}

impl<const N: usize> LowerModel<N> for ChainModel<N> {
    type Single = SingleChain<N>;

    /// Field by field (the `f64` model was validated; rounding keeps it physical), without the
    /// `f32` validation, whose tolerances are written for `f64` (a unit axis to 1e-9).
    fn lower(&self, _: &'static str) -> Result<SingleChain<N>, LowerError> {
        use dzlab_core::dynamics::chain::JointKind;
        use dzlab_core::dynamics::chain::spatial::{Inertia, M3, Se3, V3};
        use single::dynamics::chain::spatial as sp;
        let v3 = |v: &V3| sp::V3::new(v.x as f32, v.y as f32, v.z as f32);
        let m3 = |m: &M3| sp::M3::from_fn(|r, c| m[(r, c)] as f32);
        let se3 = |x: &Se3| sp::Se3 { rot: m3(&x.rot), trans: v3(&x.trans) };
        let inertia = |y: &Inertia| sp::Inertia { m: y.m as f32, h: v3(&y.h), i_o: m3(&y.i_o) };
        let m = self;
        Ok(SingleChain {
            parent: m.parent,
            kind: m.kind.map(|k| match k {
                JointKind::Revolute => single::dynamics::chain::JointKind::Revolute,
                JointKind::Prismatic => single::dynamics::chain::JointKind::Prismatic,
            }),
            axis: m.axis.map(|a| v3(&a)),
            placement: m.placement.map(|x| se3(&x)),
            inertia: m.inertia.map(|y| inertia(&y)),
            armature: lower_array(&m.armature),
            viscous: lower_array(&m.viscous),
            coulomb: lower_array(&m.coulomb),
            lower: lower_array(&m.lower),
            upper: lower_array(&m.upper),
            effort: lower_array(&m.effort),
            velocity: lower_array(&m.velocity),
            gravity: v3(&m.gravity),
            tool: se3(&m.tool),
            tool_body: m.tool_body,
        })
    }
}

fn lower_array<const K: usize>(a: &[f64; K]) -> [f32; K] {
    a.map(|x| x as f32)
}

/// PD in single precision.
pub fn lower_pd<const N: usize, M: LowerModel<N>>(
    c: &dzlab_core::control::Pd<N, M>,
) -> Result<single::control::Pd<N, M::Single>, LowerError> {
    let gravity = c.gravity_compensation.as_ref().map(|m| m.lower("controller.nominal.plant")).transpose()?;
    single::control::Pd::new(lower_vec(&c.kp), lower_vec(&c.kd), gravity).map_err(widen_error("controller.pd"))
}

fn lower_law<const N: usize, M: LowerModel<N>>(
    l: &dzlab_core::control::SlidingModeLaw<N, M>,
) -> Result<single::control::SlidingModeLaw<N, M::Single>, LowerError> {
    use dzlab_core::control::{Switching, SwitchingSign};
    let f = &l.nominal.friction;
    let law = single::control::SlidingModeLaw {
        surface: single::control::SlidingSurface { c: lower_vec(&l.surface.c) },
        kg: lower_vec(&l.kg),
        ks: lower_vec(&l.ks),
        switching: match &l.switching {
            Switching::Sign => single::control::Switching::Sign,
            Switching::BoundaryLayer(phi) => single::control::Switching::BoundaryLayer(lower_vec(phi)),
        },
        sign: match l.sign {
            SwitchingSign::Plus => single::control::SwitchingSign::Plus,
            SwitchingSign::AsPrinted => single::control::SwitchingSign::AsPrinted,
        },
        nominal: single::control::NominalModel {
            model: l.nominal.model.lower("controller.nominal.plant")?,
            friction: single::actuator::Friction::new(lower_array(&f.coulomb), lower_array(&f.viscous))
                .map_err(widen_error("controller.nominal.friction"))?,
        },
    };
    law.validate().map_err(widen_error("controller.sliding"))?;
    Ok(law)
}

/// SMC in single precision.
pub fn lower_smc<const N: usize, M: LowerModel<N>>(
    c: &dzlab_core::control::Smc<N, M>,
) -> Result<single::control::Smc<N, M::Single>, LowerError> {
    Ok(single::control::Smc { law: lower_law(&c.law)? })
}

/// The arguments of an RBF layer's constructor (`RbfLayer::new(centres, [width], convention)`):
/// a built layer keeps `1/den` per node, not the width and its convention.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerArgs {
    /// Centres.
    pub centres: Vec<f64>,
    /// Width `b`.
    pub width: f64,
    /// Width convention.
    pub convention: WidthConvention,
}

/// RASMC in single precision; `layers` are the arguments of its `2 N` RBF layers (estimator and
/// compensator of joint 1, then of joint 2, …).
pub fn lower_rasmc<const N: usize, M: LowerModel<N>>(
    c: &dzlab_core::control::Rasmc<N, M>,
    layers: &[LayerArgs],
) -> Result<single::control::Rasmc<N, M::Single>, LowerError> {
    use dzlab_core::estimator::{SNorm, WcNorm};
    assert_eq!(layers.len(), 2 * N, "two layers per joint");
    let law = lower_law(&c.law)?;
    let layer = |a: &LayerArgs| {
        let conv = match a.convention {
            WidthConvention::TwoBSquared => single::estimator::WidthConvention::TwoBSquared,
            WidthConvention::BSquared => single::estimator::WidthConvention::BSquared,
        };
        let centres: Vec<f32> = a.centres.iter().map(|&x| x as f32).collect();
        single::estimator::RbfLayer::new(&centres, &[a.width as f32], conv).map_err(widen_error("controller.estimator"))
    };
    let mut nn: [Option<single::estimator::DeadZoneNn>; N] = [None; N];
    for j in 0..N {
        let n = &c.nn[j];
        nn[j] = Some(single::estimator::DeadZoneNn {
            estimator: layer(&layers[2 * j])?,
            compensator: layer(&layers[2 * j + 1])?,
            s_gain: n.s_gain as f32,
            t_gain: n.t_gain as f32,
            k1: n.k1 as f32,
            k2: n.k2 as f32,
            w_d0: n.w_d0 as f32,
            w_c0: n.w_c0 as f32,
        });
    }
    let s_norm = match c.s_norm {
        SNorm::Joint => single::estimator::SNorm::Joint,
        SNorm::Vector => single::estimator::SNorm::Vector,
    };
    let wc_norm = match c.wc_norm {
        WcNorm::Matrix => single::estimator::WcNorm::Matrix,
        WcNorm::Joint => single::estimator::WcNorm::Joint,
    };
    let nn = nn.map(|n| n.expect("every joint lowered"));
    single::control::Rasmc::new(law, nn, s_norm, wc_norm, c.dt as f32).map_err(widen_error("controller.estimator"))
}
