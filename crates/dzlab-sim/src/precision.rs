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
//! (the RBF layers' `1/den`, their lattice) in `f32`. Available for the controllers the firmware
//! runs — `pd`, `smc` and `rasmc` on the 2-link arm (`[plant] kind = "two_link"`); any other
//! combination is a scenario error naming `controller.precision`.
//!
//! Default `"f64"`: every existing scenario and its frozen results are unchanged.

use dzlab_core::control::{Controller, Sample};
use dzlab_core::dynamics::TwoLinkArm;
use dzlab_core::estimator::WidthConvention;
use dzlab_core::{ParamError, Vector};
use dzlab_core_f32 as single;
use serde::{Deserialize, Serialize};

/// Arithmetic of the controller (`[controller] precision`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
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

/// A single-precision controller of the 2-link arm (the kinds the firmware runs).
#[derive(Debug, Clone, PartialEq)]
pub enum Single {
    /// PD (with or without gravity compensation).
    Pd(single::control::Pd<2, SingleArm>),
    /// Sliding-mode control, eq. (31).
    Smc(single::control::Smc<2, SingleArm>),
    /// RASMC (boxed: its layers are large).
    Rasmc(Box<single::control::Rasmc<2, SingleArm>>),
}

/// The state of a [`Single`] controller.
#[derive(Debug, Clone, PartialEq)]
pub enum SingleState {
    /// PD keeps nothing.
    Pd,
    /// SMC's last `s`.
    Smc(single::control::SmcState<2>),
    /// RASMC's weights and signals.
    Rasmc(Box<single::control::RasmcState<2>>),
}

/// A [`Single`] controller as a controller of the `f64` loop. `N` is 2: [`SingleCtl::new`] is the
/// only constructor and takes a 2-joint controller (the impl is generic so that the scenario's
/// `N`-generic dispatch can hold it).
#[derive(Debug, Clone, PartialEq)]
pub struct SingleCtl<const N: usize> {
    /// The single-precision controller.
    pub inner: Single,
}

impl SingleCtl<2> {
    /// Wraps `inner`.
    pub fn new(inner: Single) -> Self {
        Self { inner }
    }
}

/// Diagnostic channels of RASMC (the most of any [`Single`] kind) times the joints.
const MAX_DIAG: usize = 4 * 2;

/// `v` rounded to single precision, element by element.
#[inline(always)]
fn lower_vec<const N: usize>(v: &Vector<N>) -> single::Vector<2> {
    single::Vector::<2>::new(v[0] as f32, v[1] as f32)
}

/// The sample as the `f32` firmware builds it from a wire frame: every field rounded (`as f32`).
#[inline]
pub fn lower_sample<const N: usize>(y: &Sample<N>) -> single::control::Sample<2> {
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
fn widen<const N: usize>(u: single::Vector<2>) -> Vector<N> {
    Vector::<N>::from_fn(|i, _| u[i] as f64)
}

impl<const N: usize> Controller<N> for SingleCtl<N> {
    type State = SingleState;

    fn initial_state(&self) -> SingleState {
        use single::control::Controller as _;
        match &self.inner {
            Single::Pd(_) => SingleState::Pd,
            Single::Smc(c) => SingleState::Smc(c.initial_state()),
            Single::Rasmc(c) => SingleState::Rasmc(Box::new(c.initial_state())),
        }
    }

    #[inline]
    fn update(&self, st: &mut SingleState, y: &Sample<N>) -> Vector<N> {
        let u = self.command(st, y);
        self.adapt(st, y);
        u
    }

    #[inline]
    fn command(&self, st: &mut SingleState, y: &Sample<N>) -> Vector<N> {
        use single::control::Controller as _;
        let y = lower_sample(y);
        widen(match (&self.inner, st) {
            (Single::Pd(c), SingleState::Pd) => c.command(&mut (), &y),
            (Single::Smc(c), SingleState::Smc(s)) => c.command(s, &y),
            (Single::Rasmc(c), SingleState::Rasmc(s)) => c.command(s, &y),
            _ => unreachable!("a SingleState comes from its own controller's initial_state"),
        })
    }

    #[inline]
    fn adapt(&self, st: &mut SingleState, y: &Sample<N>) {
        use single::control::Controller as _;
        let y = lower_sample(y);
        match (&self.inner, st) {
            (Single::Pd(c), SingleState::Pd) => c.adapt(&mut (), &y),
            (Single::Smc(c), SingleState::Smc(s)) => c.adapt(s, &y),
            (Single::Rasmc(c), SingleState::Rasmc(s)) => c.adapt(s, &y),
            _ => unreachable!("a SingleState comes from its own controller's initial_state"),
        }
    }

    fn diagnostic_names(&self) -> &'static [&'static str] {
        use single::control::Controller as _;
        match &self.inner {
            Single::Pd(c) => c.diagnostic_names(),
            Single::Smc(c) => c.diagnostic_names(),
            Single::Rasmc(c) => c.diagnostic_names(),
        }
    }

    fn diagnostics(&self, st: &SingleState, out: &mut [f64]) {
        use single::control::Controller as _;
        let mut d = [0.0f32; MAX_DIAG];
        let d = &mut d[..out.len()];
        match (&self.inner, st) {
            (Single::Pd(c), SingleState::Pd) => c.diagnostics(&(), d),
            (Single::Smc(c), SingleState::Smc(s)) => c.diagnostics(s, d),
            (Single::Rasmc(c), SingleState::Rasmc(s)) => c.diagnostics(s, d),
            _ => unreachable!("a SingleState comes from its own controller's initial_state"),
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

fn lower_arm(m: &TwoLinkArm, table: &'static str) -> Result<SingleArm, LowerError> {
    let g1 = match m.g1_form {
        dzlab_core::dynamics::G1Form::Standard => single::dynamics::G1Form::Standard,
        dzlab_core::dynamics::G1Form::AsPrinted => single::dynamics::G1Form::AsPrinted,
    };
    SingleArm::new(m.m1 as f32, m.m2 as f32, m.l1 as f32, m.l2 as f32, m.g as f32, g1).map_err(widen_error(table))
}

fn lower_array<const K: usize>(a: &[f64; K]) -> [f32; K] {
    a.map(|x| x as f32)
}

/// PD in single precision.
pub fn lower_pd(c: &dzlab_core::control::Pd<2, TwoLinkArm>) -> Result<Single, LowerError> {
    let gravity = c.gravity_compensation.as_ref().map(|m| lower_arm(m, "controller.nominal.plant")).transpose()?;
    let pd =
        single::control::Pd::new(lower_vec(&c.kp), lower_vec(&c.kd), gravity).map_err(widen_error("controller.pd"))?;
    Ok(Single::Pd(pd))
}

fn lower_law(
    l: &dzlab_core::control::SlidingModeLaw<2, TwoLinkArm>,
) -> Result<single::control::SlidingModeLaw<2, SingleArm>, LowerError> {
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
            model: lower_arm(&l.nominal.model, "controller.nominal.plant")?,
            friction: single::actuator::Friction::new(lower_array(&f.coulomb), lower_array(&f.viscous))
                .map_err(widen_error("controller.nominal.friction"))?,
        },
    };
    law.validate().map_err(widen_error("controller.sliding"))?;
    Ok(law)
}

/// SMC in single precision.
pub fn lower_smc(c: &dzlab_core::control::Smc<2, TwoLinkArm>) -> Result<Single, LowerError> {
    Ok(Single::Smc(single::control::Smc { law: lower_law(&c.law)? }))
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

/// RASMC in single precision; `layers` are the arguments of its four RBF layers (estimator and
/// compensator of joint 1, then of joint 2).
pub fn lower_rasmc(
    c: &dzlab_core::control::Rasmc<2, TwoLinkArm>,
    layers: &[LayerArgs; 4],
) -> Result<Single, LowerError> {
    use dzlab_core::estimator::{SNorm, WcNorm};
    let law = lower_law(&c.law)?;
    let layer = |a: &LayerArgs| {
        let conv = match a.convention {
            WidthConvention::TwoBSquared => single::estimator::WidthConvention::TwoBSquared,
            WidthConvention::BSquared => single::estimator::WidthConvention::BSquared,
        };
        let centres: Vec<f32> = a.centres.iter().map(|&x| x as f32).collect();
        single::estimator::RbfLayer::new(&centres, &[a.width as f32], conv).map_err(widen_error("controller.estimator"))
    };
    let mut nn = [None, None];
    for j in 0..2 {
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
    let nn = nn.map(|n| n.expect("both joints lowered"));
    let r = single::control::Rasmc::new(law, nn, s_norm, wc_norm, c.dt as f32)
        .map_err(widen_error("controller.estimator"))?;
    Ok(Single::Rasmc(Box::new(r)))
}
