//! # The two-link plant, four draws at a time
//!
//! [`TwoLinkPlantBatch`] advances [`BATCH`] copies ("lanes") of study A's plant — seed 000's
//! planar two-link arm (eqs. 47–49, [`TwoLinkArm`]) with Coulomb + viscous friction and a
//! time-only sum-of-sines load disturbance (eq. 1: `M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) = u_D ± τ_d`)
//! — by one RK4 step together. Each lane may have its own masses, lengths, `g` and friction; the
//! disturbance values and `G1Form` are shared.
//!
//! Arrays are structure-of-arrays, joint-major: `a[j][l]` is joint `j` (0 or 1) of lane `l`
//! (`0 … BATCH − 1`), so that an element-wise loop over one `[f64; BATCH]` is one 4-wide SIMD
//! operation (AVX2 `ymm` of `f64`). Angles in rad, velocities in rad/s, torques in N·m, time in s.
//!
//! **Bit identity.** Lane `l` of [`TwoLinkPlantBatch::step_with`] equals, bit for bit, the scalar
//! [`Plant::step_with`] of lane `l`'s plant. There is no second integrator: the batch is viewed as
//! one `State<8>` (`q = [q₁ of lanes 0…3, q₂ of lanes 0…3]`, likewise `q̇`) and stepped by the core's
//! one [`rk4`] with `N = 2·BATCH`, whose element-wise vector arithmetic is exactly the per-lane
//! arithmetic of `rk4::<2>`. There is no second right-hand side either: the stages ([`Stages`])
//! are `plant.rs`'s `TrigStages` per lane — the joint trig of the step's start ([`sin_cos2`] per
//! lane), shifted to each later stage's angles by [`sin_cos_shift`] with the per-lane fallback of
//! [`dzlab_core::dynamics::JointTrig::at`] (a lane any of whose joints moved more than
//! [`SHIFT_LIMIT`], or NaN, is evaluated directly), then, per lane, the core's one
//! [`less_friction`] and [`TwoLinkCoefficients::forward_dynamics`] (eq. 48's terms and the closed
//! 2 × 2 solve with its NaN rule), the functions the scalar `TwoLinkArm` calls. The per-lane
//! [`TwoLinkCoefficients`] (`m₂ l₂²`, `(m₁+m₂) l₁ g`, …) are formed once in
//! [`TwoLinkPlantBatch::new`] by the same `TwoLinkCoefficients::new`, so they carry the same bits.

use crate::plant::{Disturbance, DisturbanceSign, Integration, NET_OF_STAGE, Plant, State};
use crate::signal::JointSignals;
use dzlab_core::Vector;
use dzlab_core::actuator::{Actuator, less_friction};
use dzlab_core::dynamics::rk4::{Stages, rk4};
use dzlab_core::dynamics::{G1Form, TwoLinkArm, TwoLinkCoefficients};
use dzlab_core::math::{SHIFT_LIMIT, sin_cos_lanes, sin_cos_shift, sin_cos2};

/// Number of lanes (simulations) advanced together: four `f64`, one AVX2 register.
pub const BATCH: usize = 4;

/// One value per joint and lane, joint-major: `[joint][lane]`.
pub type JointLanes = [[f64; BATCH]; 2];

/// `[q₁ of lanes 0…3, q₂ of lanes 0…3]`: the `Vector<8>` view of [`JointLanes`] that [`rk4`] steps.
#[inline(always)]
fn flat(a: &JointLanes) -> Vector<{ 2 * BATCH }> {
    Vector::<{ 2 * BATCH }>::from(core::array::from_fn::<f64, { 2 * BATCH }, _>(|i| a[i / BATCH][i % BATCH]))
}

/// The inverse of [`flat`].
#[inline(always)]
fn unflat(v: &Vector<{ 2 * BATCH }>) -> JointLanes {
    core::array::from_fn(|j| core::array::from_fn(|l| v[j * BATCH + l]))
}

/// The joint states `(q, q̇)` of [`BATCH`] two-link arms, `[joint][lane]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StateBatch {
    /// Angles \[rad\] (seed 000: `q₁` from the horizontal, `q₂` relative to link 1).
    pub q: JointLanes,
    /// Velocities \[rad/s\].
    pub dq: JointLanes,
}

impl StateBatch {
    /// The batch of the given per-lane states.
    pub fn from_lanes(x: &[State<2>; BATCH]) -> Self {
        let mut b = Self::default();
        for (l, s) in x.iter().enumerate() {
            b.set_lane(l, s);
        }
        b
    }

    /// Lane `l`'s state.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> State<2> {
        State { q: Vector::<2>::new(self.q[0][l], self.q[1][l]), dq: Vector::<2>::new(self.dq[0][l], self.dq[1][l]) }
    }

    /// Overwrites lane `l` with `x`.
    #[inline(always)]
    pub fn set_lane(&mut self, l: usize, x: &State<2>) {
        for j in 0..2 {
            self.q[j][l] = x.q[j];
            self.dq[j][l] = x.dq[j];
        }
    }
}

/// Joint sines and cosines of every lane, `[joint][lane]`.
#[derive(Debug, Clone, Copy)]
struct TrigBatch {
    sin: JointLanes,
    cos: JointLanes,
}

impl TrigBatch {
    /// Direct evaluation of every lane and joint in one vector pass ([`sin_cos_lanes`]: per angle
    /// the bits of `sin_cos`, which are those of `JointTrig::new`'s `sin_cos2`).
    #[inline(always)]
    fn new(q: &JointLanes) -> Self {
        let (s, c) = sin_cos_lanes::<{ 2 * BATCH }>(core::array::from_fn(|i| q[i / BATCH][i % BATCH]));
        let mut t = Self { sin: [[0.0; BATCH]; 2], cos: [[0.0; BATCH]; 2] };
        for i in 0..2 * BATCH {
            (t.sin[i / BATCH][i % BATCH], t.cos[i / BATCH][i % BATCH]) = (s[i], c[i]);
        }
        t
    }

    #[inline(always)]
    fn set_direct(&mut self, l: usize, q: &JointLanes) {
        let (s, c) = sin_cos2([q[0][l], q[1][l]]);
        (self.sin[0][l], self.sin[1][l], self.cos[0][l], self.cos[1][l]) = (s[0], s[1], c[0], c[1]);
    }

    /// `JointTrig::at` for every lane: the trig at `q`, shifted from `self` (taken at `q0`) by
    /// [`sin_cos_shift`] (vectorised over lanes), and evaluated directly for a lane any of whose
    /// `|q_j − q0_j|` exceeds [`SHIFT_LIMIT`] or is NaN (the scalar rule, which falls back for the
    /// whole lane).
    #[inline(always)]
    fn at(&self, q0: &JointLanes, q: &JointLanes) -> Self {
        let mut t = Self { sin: [[0.0; BATCH]; 2], cos: [[0.0; BATCH]; 2] };
        let mut near = [true; BATCH];
        for j in 0..2 {
            for l in 0..BATCH {
                let d = q[j][l] - q0[j][l];
                // False for NaN too, so that NaN takes the direct path, as in `JointTrig::at`.
                near[l] &= d.abs() <= SHIFT_LIMIT;
                (t.sin[j][l], t.cos[j][l]) = sin_cos_shift(self.sin[j][l], self.cos[j][l], d);
            }
        }
        let far = near.map(|n| !n);
        if far.iter().any(|&f| f) {
            t.fallback(&far, q);
        }
        #[cfg(test)]
        counts::record(&far);
        t
    }

    /// The lanes flagged `far`, evaluated directly (out of line: rare on the common path).
    #[cold]
    #[inline(never)]
    fn fallback(&mut self, far: &[bool; BATCH], q: &JointLanes) {
        for l in 0..BATCH {
            if far[l] {
                self.set_direct(l, q);
            }
        }
    }
}

/// Test-only tally of the lane-stages that were shifted and evaluated directly.
#[cfg(test)]
mod counts {
    use super::BATCH;
    use std::cell::Cell;

    thread_local! {
        static COUNTS: Cell<[u64; 2]> = const { Cell::new([0; 2]) };
    }

    pub(super) fn record(far: &[bool; BATCH]) {
        COUNTS.with(|c| {
            let mut v = c.get();
            for &f in far {
                v[f as usize] += 1;
            }
            c.set(v);
        });
    }

    /// `[shifted, direct]` lane-stages since the last call (this thread).
    pub(super) fn take() -> [u64; 2] {
        COUNTS.with(|c| c.replace([0; 2]))
    }
}

/// [`BATCH`] lanes of `Plant<2, TwoLinkArm>` (study A's plant of seed 000) with per-lane
/// parameters and friction, shared disturbance and `G1Form`, stepped together by RK4.
///
/// The per-lane constants are the fields of [`TwoLinkCoefficients`], stored structure-of-arrays
/// (one `[f64; BATCH]` per field, so that the lanes' loads are one vector load each).
#[derive(Debug, Clone, PartialEq)]
pub struct TwoLinkPlantBatch {
    /// [`TwoLinkCoefficients::m11_const`] per lane \[kg·m²\].
    m11_const: [f64; BATCH],
    /// [`TwoLinkCoefficients::a`] per lane \[kg·m²\].
    a: [f64; BATCH],
    /// [`TwoLinkCoefficients::b`] per lane \[kg·m²\].
    b: [f64; BATCH],
    /// [`TwoLinkCoefficients::b2`] per lane \[kg·m²\].
    b2: [f64; BATCH],
    /// [`TwoLinkCoefficients::g1_coef`] per lane \[N·m\].
    g1_coef: [f64; BATCH],
    /// [`TwoLinkCoefficients::g2_coef`] per lane \[N·m\].
    g2_coef: [f64; BATCH],
    /// Coulomb levels `F_c` \[N·m\], `[joint][lane]`.
    coulomb: JointLanes,
    /// Viscous coefficients `F_v` \[N·m·s/rad\], `[joint][lane]`.
    viscous: JointLanes,
    /// `G₁`'s first term, `cos q₁` or (as printed) `cos q₂`, shared.
    g1_form: G1Form,
    /// The shared disturbance signals and where they enter.
    signals: JointSignals<2>,
    sign: DisturbanceSign,
}

impl TwoLinkPlantBatch {
    /// The batch of four plants. `None` unless every lane's plant is [`Integration::Continuous`]
    /// with a [`Disturbance::Sines`] of the same signals and the same sign (the disturbance
    /// *values* are passed to [`Self::step_with`], shared by all lanes) and the same `g1_form`.
    /// Per lane may differ: `m1`, `m2`, `l1`, `l2`, `g` and the friction.
    pub fn new(lanes: &[&Plant<2, TwoLinkArm>; BATCH]) -> Option<Self> {
        let (signals, sign) = match &lanes[0].disturbance {
            Disturbance::Sines { signals, sign } => (signals, *sign),
            Disturbance::StateCos { .. } => return None,
        };
        let g1_form = lanes[0].model.g1_form;
        for p in lanes {
            let same_disturbance = matches!(&p.disturbance,
                Disturbance::Sines { signals: s, sign: g } if s == signals && *g == sign);
            if !same_disturbance || p.integration != Integration::Continuous || p.model.g1_form != g1_form {
                return None;
            }
        }
        // Each lane's products as the scalar arm forms them (the one `TwoLinkCoefficients::new`).
        let k: [TwoLinkCoefficients; BATCH] = core::array::from_fn(|l| lanes[l].model.coefficients());
        let per = |f: fn(&TwoLinkCoefficients) -> f64| core::array::from_fn(|l| f(&k[l]));
        Some(Self {
            m11_const: per(|k| k.m11_const),
            a: per(|k| k.a),
            b: per(|k| k.b),
            b2: per(|k| k.b2),
            g1_coef: per(|k| k.g1_coef),
            g2_coef: per(|k| k.g2_coef),
            coulomb: core::array::from_fn(|j| core::array::from_fn(|l| lanes[l].friction.coulomb[j])),
            viscous: core::array::from_fn(|j| core::array::from_fn(|l| lanes[l].friction.viscous[j])),
            g1_form,
            signals: signals.clone(),
            sign,
        })
    }

    /// The shared disturbance signals and where they enter (to build the
    /// [`crate::signal::Oscillators`] bank the signed values of [`Self::step_with`] come from, as
    /// in `ContinuousPlant::step`).
    pub fn disturbance(&self) -> (&JointSignals<2>, DisturbanceSign) {
        (&self.signals, self.sign)
    }

    /// One RK4 step of length `h` \[s\] of every lane under its held input `tau[j][l]` \[N·m\]
    /// (the actuator output `u_D`, zero-order hold). `d` are the disturbance values at `t`,
    /// `t + h/2` and `t + h` *as they enter* (already signed: for seed 000's
    /// [`DisturbanceSign::Minus`] the negated `τ_d`), shared by all lanes; RK4 stage `S` uses
    /// `net = tau + d[NET_OF_STAGE[S]]` (`[0, 1, 1, 2]`).
    ///
    /// Lane `l` afterwards equals, bit for bit, `plant_l.step_with(&x_l, &tau_l, h, d)`. A lane
    /// whose state or input is NaN stays NaN and leaves the other lanes untouched.
    #[inline(always)]
    pub fn step_with(&self, x: &mut StateBatch, tau: &JointLanes, h: f64, d: &[Vector<2>; 3]) {
        let net: [JointLanes; 3] =
            core::array::from_fn(|k| core::array::from_fn(|j| core::array::from_fn(|l| tau[j][l] + d[k][j])));
        let stages = BatchStages { plant: self, q0: x.q, base: TrigBatch::new(&x.q), net };
        let y = rk4(&State { q: flat(&x.q), dq: flat(&x.dq) }, h, stages);
        x.q = unflat(&y.q);
        x.dq = unflat(&y.dq);
    }

    /// Lane `l`'s [`TwoLinkCoefficients`], gathered from the structure-of-arrays fields.
    #[inline(always)]
    fn coefficients(&self, l: usize) -> TwoLinkCoefficients {
        TwoLinkCoefficients {
            m11_const: self.m11_const[l],
            a: self.a[l],
            b: self.b[l],
            b2: self.b2[l],
            g1_coef: self.g1_coef[l],
            g2_coef: self.g2_coef[l],
            g1_form: self.g1_form,
        }
    }

    /// `q̈` of every lane, `M⁻¹ (net − F(q̇) − C q̇ − G)` with the joint trig given: per lane the
    /// scalar plant's own right-hand side (`Plant::acceleration_trig`), [`less_friction`] per
    /// joint then [`TwoLinkCoefficients::forward_dynamics`] (seed 000 eqs. 1, 48), nothing
    /// rewritten here. Inlined, the lane loop is one 4-wide pass.
    #[inline(always)]
    fn acceleration(&self, t: &TrigBatch, dq: &JointLanes, net: &JointLanes) -> JointLanes {
        let mut out = [[0.0; BATCH]; 2];
        for l in 0..BATCH {
            let dq_l = [dq[0][l], dq[1][l]];
            let rhs: [f64; 2] =
                core::array::from_fn(|j| less_friction(net[j][l], self.coulomb[j][l], self.viscous[j][l], dq_l[j]));
            let x = self.coefficients(l).forward_dynamics(
                [t.sin[0][l], t.sin[1][l]],
                [t.cos[0][l], t.cos[1][l]],
                dq_l,
                rhs,
            );
            (out[0][l], out[1][l]) = (x[0], x[1]);
        }
        out
    }
}

/// The stages of [`TwoLinkPlantBatch::step_with`] on the `State<8>` view: `plant.rs`'s
/// `TrigStages` for every lane.
struct BatchStages<'a> {
    plant: &'a TwoLinkPlantBatch,
    /// Angles at the step's start, where `base` was evaluated.
    q0: JointLanes,
    base: TrigBatch,
    /// Net inputs `tau + d[k]` at `t`, `t + h/2`, `t + h`.
    net: [JointLanes; 3],
}

impl Stages<{ 2 * BATCH }> for BatchStages<'_> {
    #[inline(always)]
    fn accel<const S: usize>(&mut self, x: &State<{ 2 * BATCH }>) -> Vector<{ 2 * BATCH }> {
        let q = unflat(&x.q);
        let trig = if S == 0 { self.base } else { self.base.at(&self.q0, &q) };
        flat(&self.plant.acceleration(&trig, &unflat(&x.dq), &self.net[NET_OF_STAGE[S]]))
    }
}

/// The actuators (`τ = sat(D(u_C))` per joint, seed 000 eq. 3) of [`BATCH`] lanes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorBatch {
    /// `[lane][joint]`.
    lanes: [[Actuator; 2]; BATCH],
}

impl ActuatorBatch {
    /// The batch of each lane's two joint actuators.
    pub fn new(lanes: [&[Actuator; 2]; BATCH]) -> Self {
        Self { lanes: lanes.map(|a| *a) }
    }

    /// Lane `l`'s actuators.
    pub fn lane(&self, l: usize) -> &[Actuator; 2] {
        &self.lanes[l]
    }

    /// The output torques `u_D[j][l]` for the commands `u[j][l]` (same unit), equal per lane and
    /// joint to [`Actuator::output`] (which it calls: a dead zone's three branches and a clamp).
    #[inline(always)]
    pub fn output(&self, u: &JointLanes) -> JointLanes {
        core::array::from_fn(|j| core::array::from_fn(|l| self.lanes[l][j].output(u[j][l])))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::{Sine, SumOfSines};
    use dzlab_core::actuator::{DeadZone, Friction, NegativeBranch, Saturation};

    fn sines(terms: &[(f64, f64, f64)]) -> SumOfSines {
        SumOfSines {
            offset: 0.1,
            terms: terms.iter().map(|&(amplitude, omega, phase)| Sine { amplitude, omega, phase }).collect(),
        }
    }

    /// Seed 000-like load disturbance, shared by the lanes.
    fn load() -> JointSignals<2> {
        JointSignals([sines(&[(0.5, 1.3, 0.0), (0.2, 7.0, 0.4)]), sines(&[(0.3, 2.1, 1.0)])])
    }

    /// Four different arms (masses, lengths, g, friction); lane 2 is light and driven hard, so its
    /// stage angles move more than `SHIFT_LIMIT` within a step.
    fn plants(form: G1Form) -> [Plant<2, TwoLinkArm>; BATCH] {
        let arm = |m1, m2, l1, l2, g| TwoLinkArm::new(m1, m2, l1, l2, g, form).unwrap();
        let fr = |c: [f64; 2], v: [f64; 2]| Friction::new(c, v).unwrap();
        [
            Plant::with_load_disturbance(arm(3.0, 2.0, 0.8, 1.0, 10.0), fr([0.2, 0.2], [0.0, 0.0]), load()),
            Plant::with_load_disturbance(arm(1.2, 0.7, 0.5, 0.6, 9.81), fr([0.5, 0.1], [0.3, 0.05]), load()),
            Plant::with_load_disturbance(arm(0.2, 0.1, 0.3, 0.25, 1.5), fr([0.05, 0.05], [0.01, 0.005]), load()),
            Plant::with_load_disturbance(arm(2.0, 3.0, 1.1, 0.4, 10.0), fr([0.0, 0.3], [0.5, 0.5]), load()),
        ]
    }

    fn initial() -> [State<2>; BATCH] {
        let s = |q0, q1, v0, v1| State { q: Vector::<2>::new(q0, q1), dq: Vector::<2>::new(v0, v1) };
        [s(0.1, -0.2, 0.0, 0.0), s(-1.0, 0.5, 0.3, -0.7), s(2.0, 1.0, 5.0, -3.0), s(0.7, -2.2, -1.0, 0.0)]
    }

    /// Lane-dependent input torques at `t` \[N·m\]; lane 2 spins (mean torque against light viscous
    /// friction), the others oscillate through q̇ = 0.
    fn torque(l: usize, t: f64) -> Vector<2> {
        match l {
            0 => Vector::<2>::new(45.0 + 30.0 * (2.0 * t).sin(), 12.0 * (3.0 * t + 0.5).sin()),
            1 => Vector::<2>::new(8.0 * (1.1 * t).sin(), -3.0 + 2.0 * (0.9 * t).cos()),
            2 => Vector::<2>::new(1.0 + 0.5 * (0.7 * t).sin(), -0.4 + 0.3 * (1.3 * t).sin()),
            _ => Vector::<2>::new(100.0 * (0.5 * t).sin(), 20.0 * (1.7 * t).cos()),
        }
    }

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits()
    }

    /// Steps the batch and the four scalar plants side by side and asserts bit identity of every
    /// lane at every step. Lane 3's input turns NaN at `nan_from` (if given). Returns the
    /// `[shifted, direct]` stage tally and the number of q̇ sign changes per lane.
    fn run(form: G1Form, h: f64, steps: usize, nan_from: Option<usize>) -> ([u64; 2], [usize; BATCH]) {
        let ps = plants(form);
        let batch = TwoLinkPlantBatch::new(&[&ps[0], &ps[1], &ps[2], &ps[3]]).unwrap();
        let mut xs = initial();
        let mut xb = StateBatch::from_lanes(&xs);
        let mut crossings = [0; BATCH];
        counts::take();
        for k in 0..steps {
            let t = k as f64 * h;
            let d = [t, t + 0.5 * h, t + h].map(|ts| ps[0].disturbance.signed(ts, &xs[0].q));
            let mut taus = [Vector::<2>::zeros(); BATCH];
            let mut tau = [[0.0; BATCH]; 2];
            for l in 0..BATCH {
                taus[l] = torque(l, t);
                if l == 3 && nan_from.is_some_and(|n| k >= n) {
                    taus[l][0] = f64::NAN;
                }
                (tau[0][l], tau[1][l]) = (taus[l][0], taus[l][1]);
            }
            batch.step_with(&mut xb, &tau, h, &d);
            for l in 0..BATCH {
                let y = ps[l].step_with(&xs[l], &taus[l], h, &d);
                for j in 0..2 {
                    if (y.dq[j] > 0.0) != (xs[l].dq[j] > 0.0) {
                        crossings[l] += 1;
                    }
                }
                xs[l] = y;
                let b = xb.lane(l);
                for j in 0..2 {
                    assert!(
                        same(b.q[j], y.q[j]) && same(b.dq[j], y.dq[j]),
                        "{form:?} h {h} step {k} lane {l} joint {j}: batch {b:?} scalar {y:?}"
                    );
                }
            }
        }
        for l in 0..BATCH {
            let finite = xs[l].q.iter().chain(xs[l].dq.iter()).all(|v| v.is_finite());
            let nan = l == 3 && nan_from.is_some();
            assert_eq!(finite, !nan, "{form:?} h {h} lane {l}: {:?}", xs[l]);
        }
        (counts::take(), crossings)
    }

    #[test]
    fn batch_step_equals_scalar_bitwise_h1ms() {
        for form in [G1Form::Standard, G1Form::AsPrinted] {
            let (tally, crossings) = run(form, 1e-3, 4000, None);
            assert!(tally[0] > 0 && tally[1] > 0, "{form:?} shifted/direct {tally:?}");
            assert!(crossings[1] >= 4 && crossings[3] >= 4, "{crossings:?}");
        }
    }

    #[test]
    fn batch_step_equals_scalar_bitwise_h10ms() {
        for form in [G1Form::Standard, G1Form::AsPrinted] {
            let (tally, crossings) = run(form, 1e-2, 3000, None);
            assert!(tally[0] > 0 && tally[1] > 0, "{form:?} shifted/direct {tally:?}");
            assert!(crossings[1] >= 4 && crossings[3] >= 4, "{crossings:?}");
        }
    }

    /// A lane whose input turns NaN goes NaN and stays so; the other lanes keep their bits.
    #[test]
    fn batch_step_confines_nan_to_its_lane() {
        for (form, h) in [(G1Form::Standard, 1e-3), (G1Form::AsPrinted, 1e-2)] {
            let (tally, _) = run(form, h, 3000, Some(1500));
            assert!(tally[0] > 0 && tally[1] > 0, "{form:?} shifted/direct {tally:?}");
        }
    }

    #[test]
    fn state_batch_lane_round_trip() {
        let xs = initial();
        let mut b = StateBatch::from_lanes(&xs);
        for l in 0..BATCH {
            assert_eq!(b.lane(l), xs[l]);
        }
        b.set_lane(2, &xs[0]);
        assert_eq!((b.lane(2), b.lane(1)), (xs[0], xs[1]));
    }

    #[test]
    fn new_requires_shared_disturbance_form_and_continuous_integration() {
        let ps = plants(G1Form::Standard);
        let with = |l: usize, p: Plant<2, TwoLinkArm>| {
            let mut v = ps.clone();
            v[l] = p;
            TwoLinkPlantBatch::new(&[&v[0], &v[1], &v[2], &v[3]])
        };
        assert!(with(0, ps[0].clone()).is_some());
        let printed = TwoLinkArm { g1_form: G1Form::AsPrinted, ..ps[2].model };
        assert!(with(2, Plant { model: printed, ..ps[2].clone() }).is_none());
        assert!(with(1, Plant { integration: Integration::DiscreteEq10, ..ps[1].clone() }).is_none());
        let state_cos = Disturbance::StateCos { amplitude: 1.0, omega: 2.0, sign: DisturbanceSign::Plus };
        assert!(with(0, Plant { disturbance: state_cos.clone(), ..ps[0].clone() }).is_none());
        assert!(with(3, Plant { disturbance: state_cos, ..ps[3].clone() }).is_none());
        let plus = Disturbance::Sines { signals: load(), sign: DisturbanceSign::Plus };
        assert!(with(3, Plant { disturbance: plus, ..ps[3].clone() }).is_none());
        assert!(with(1, Plant { disturbance: Disturbance::none(), ..ps[1].clone() }).is_none());
        let b = with(0, ps[0].clone()).unwrap();
        assert_eq!(b.disturbance(), (&load(), DisturbanceSign::Minus));
    }

    #[test]
    fn actuator_batch_equals_scalar_output() {
        let act =
            |dz: Option<DeadZone>, sat: f64| Actuator { dead_zone: dz, saturation: Saturation::new(sat).unwrap() };
        let dz = |dp, dm, sp, sm, kp, km, nb| Some(DeadZone::new(dp, dm, sp, sm, kp, km, nb).unwrap());
        let lanes = [
            [
                act(Some(DeadZone::seed000()), 40.0),
                act(dz(2.0, -5.0, 0.6, 1.6, 0.0, 0.0, NegativeBranch::Continuous), 25.0),
            ],
            [act(dz(13.0, -15.0, 1.0, 1.0, 0.0, 0.0, NegativeBranch::AsPrinted), 30.0), act(None, 10.0)],
            [act(dz(0.5, -3.0, 1.2, 0.8, 0.05, 0.1, NegativeBranch::Continuous), f64::INFINITY), Actuator::IDEAL],
            [
                act(dz(7.0, 0.0, 2.0, 0.5, 0.0, 0.02, NegativeBranch::Continuous), 5.0),
                act(dz(0.0, -1.0, 1.0, 3.0, 0.0, 0.0, NegativeBranch::Continuous), 60.0),
            ],
        ];
        let batch = ActuatorBatch::new([&lanes[0], &lanes[1], &lanes[2], &lanes[3]]);
        let mut inputs: Vec<f64> = (-1200..=1200).map(|i| i as f64 * 0.05).collect();
        inputs.extend([0.0, -0.0, 13.0, -15.0, 1e300, -1e300, f64::INFINITY, f64::NEG_INFINITY, f64::NAN]);
        for (i, &u0) in inputs.iter().enumerate() {
            // Different inputs per lane and joint.
            let u: JointLanes = core::array::from_fn(|j| {
                core::array::from_fn(|l| if (l + j) % 2 == 0 { u0 } else { inputs[(i + 37 * (l + 1)) % inputs.len()] })
            });
            let y = batch.output(&u);
            for l in 0..BATCH {
                assert_eq!(batch.lane(l), &lanes[l]);
                for j in 0..2 {
                    assert!(same(y[j][l], lanes[l][j].output(u[j][l])), "lane {l} joint {j} u {}", u[j][l]);
                }
            }
        }
    }
}
