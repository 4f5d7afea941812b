//! # Robust adaptive sliding-mode control, RASMC (seed 000, Section 3)
//!
//! The ideal law (31) `u = f₀ + K_g s + K_s sgn(s)` ([`SlidingModeLaw`]) followed, per joint, by
//! the RBF compensator `û_NN = Ŵ_Cᵀ ζ_C(u)` and the command `u_C = u + û_NN` (eqs. 9, 26), while the
//! estimator `D̂(u_C) = Ŵ_Dᵀ ζ_D(u_C)` and both weight vectors adapt by eq. (25)
//! ([`DeadZoneNn`]). The command returned to the actuator is `u_C`.
//!
//! [`Rasmc`] runs on the core's fixed-size types (`N` joints on the stack); [`RasmcDyn`] (`alloc`)
//! is the same controller for a heap-sized chain of any joint count: the ideal law of
//! [`super::SmcDyn`] and the same joint loops ([`compensate_joints`], [`adapt_joints`]), so for a
//! chain of up to 7 joints it gives [`Rasmc`]'s command, weights and diagnostics bit for bit.
use crate::Real;

use super::{Controller, Sample, SlidingModeLaw};
#[cfg(feature = "alloc")]
use super::{SmcDyn, SmcDynWork};
use crate::dynamics::Manipulator;
use crate::estimator::{DeadZoneNn, DeadZoneNnState, SNorm, WcNorm};
use crate::math::exp_low_latency_in_range;
use crate::{ParamError, Vector};
#[cfg(feature = "alloc")]
use alloc::{vec, vec::Vec};

/// The trace's diagnostic channels of RASMC, per joint: the ideal command `u` (eq. 31), the
/// compensation `û_NN`, the dead-zone estimate `D̂(u_C)` and the sliding variable `s`.
pub const DIAGNOSTICS: &[&str] = &["u_ideal", "u_nn", "dz_hat", "s"];

/// RASMC configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rasmc<const N: usize, M> {
    /// Ideal law (31).
    pub law: SlidingModeLaw<N, M>,
    /// Estimator/compensator pair per joint.
    pub nn: [DeadZoneNn; N],
    /// Meaning of `‖s‖` in eq. (25).
    pub s_norm: SNorm,
    /// Meaning of `‖Ŵ_C‖` in eq. (25).
    pub wc_norm: WcNorm,
    /// Control sample period \[s\] over which eq. (25) is integrated, > 0.
    pub dt: Real,
}

/// RASMC state: the weights and the last sample's signals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RasmcState<const N: usize> {
    /// Weights per joint.
    pub nn: [DeadZoneNnState; N],
    /// Last ideal command `u`.
    pub u_ideal: Vector<N>,
    /// Last compensation `û_NN`.
    pub u_nn: Vector<N>,
    /// Last dead-zone estimate `D̂(u_C)`.
    pub d_hat: Vector<N>,
    /// Last sliding variable `s`.
    pub s: Vector<N>,
}

impl<const N: usize, M: Manipulator<N>> Rasmc<N, M> {
    /// Validated constructor.
    pub fn new(
        law: SlidingModeLaw<N, M>,
        nn: [DeadZoneNn; N],
        s_norm: SNorm,
        wc_norm: WcNorm,
        dt: Real,
    ) -> Result<Self, ParamError> {
        law.validate()?;
        for n in &nn {
            n.validate()?;
        }
        crate::error::positive("control_period", dt, "> 0 (s)")?;
        Ok(Self { law, nn, s_norm, wc_norm, dt })
    }
}

impl<const N: usize, M: Manipulator<N>> Controller<N> for Rasmc<N, M> {
    type State = RasmcState<N>;

    fn initial_state(&self) -> RasmcState<N> {
        RasmcState {
            nn: core::array::from_fn(|j| self.nn[j].initial_state()),
            u_ideal: Vector::zeros(),
            u_nn: Vector::zeros(),
            d_hat: Vector::zeros(),
            s: Vector::zeros(),
        }
    }

    #[inline]
    fn update(&self, st: &mut RasmcState<N>, y: &Sample<N>) -> Vector<N> {
        let u_c = self.command(st, y);
        self.adapt(st, y);
        u_c
    }

    /// The law (31) and the compensators (9, 26): `u_C`, the weights untouched.
    #[inline]
    fn command(&self, st: &mut RasmcState<N>, y: &Sample<N>) -> Vector<N> {
        let (u, s) = self.law.ideal(y);
        let factors = lattice_factors::<N>(core::array::from_fn(|j| self.nn[j].compensator.lattice_exponents(u[j])));
        let mut u_c = Vector::<N>::zeros();
        compensate_joints(
            &self.nn,
            &mut st.nn,
            self.wc_norm,
            u.as_slice(),
            |j, _| factors[j],
            u_c.as_mut_slice(),
            st.u_nn.as_mut_slice(),
        );
        st.u_ideal = u;
        st.s = s;
        u_c
    }

    /// The estimators (9) and the adaptive law (25) for the sample of the last `command`.
    #[inline]
    fn adapt(&self, st: &mut RasmcState<N>, _: &Sample<N>) {
        let factors =
            lattice_factors::<N>(core::array::from_fn(|j| self.nn[j].estimator.lattice_exponents(st.nn[j].u_c)));
        adapt_joints(
            &self.nn,
            &mut st.nn,
            (self.s_norm, self.dt),
            st.s.as_slice(),
            |j, _| factors[j],
            st.d_hat.as_mut_slice(),
        );
    }

    fn diagnostic_names(&self) -> &'static [&'static str] {
        DIAGNOSTICS
    }

    fn diagnostics(&self, st: &RasmcState<N>, out: &mut [Real]) {
        write_diagnostics([&st.u_ideal, &st.u_nn, &st.d_hat, &st.s].map(|v| v.as_slice()), out);
    }
}

/// The command side of one sample on every joint: `û_NN = Ŵ_Cᵀ ζ_C(u)` (eq. 9) and `u_C = u + û_NN`
/// (eq. 26) into `u_c` and `u_nn`, each joint's pair by [`DeadZoneNn::compensate`]; then, for
/// [`WcNorm::Matrix`], eq. (25) as printed: every joint's cubic leakage reads `‖Ŵ_C‖_F` of the whole
/// weight matrix (the joints' own norms summed in joint order). `factors(j, u_j)`: the exponentials
/// of joint `j`'s compensator lattice exponents of `u_j` (one vector pass for all joints, or joint
/// by joint: the same bits).
#[inline(always)]
pub fn compensate_joints(
    nn: &[DeadZoneNn],
    st: &mut [DeadZoneNnState],
    wc_norm: WcNorm,
    u: &[Real],
    factors: impl Fn(usize, Real) -> Option<[Real; 2]>,
    u_c: &mut [Real],
    u_nn: &mut [Real],
) {
    for j in 0..nn.len() {
        u_c[j] = nn[j].compensate(&mut st[j], u[j], factors(j, u[j]));
        u_nn[j] = st[j].u_nn;
    }
    if wc_norm == WcNorm::Matrix {
        let mut sq = 0.0;
        for n in st.iter() {
            sq += n.wc_norm * n.wc_norm;
        }
        let f = crate::math::sqrt(sq);
        for n in st.iter_mut() {
            n.wc_norm = f;
        }
    }
}

/// The learning side of the sample begun by [`compensate_joints`] on every joint: `D̂(u_C)` (eq. 9)
/// into `d_hat` and eq. (25) over `dt` seconds, each joint's pair by [`DeadZoneNn::adapt`] with its
/// sliding variable `s_j` and `‖s‖` as [`SNorm`] says (`|s_j|`, or [`s_vector_norm`] of the whole
/// `s`). `factors(j, u_C,j)`: the exponentials of joint `j`'s estimator lattice exponents of `u_C,j`.
#[inline(always)]
pub fn adapt_joints(
    nn: &[DeadZoneNn],
    st: &mut [DeadZoneNnState],
    (s_norm, dt): (SNorm, Real),
    s: &[Real],
    factors: impl Fn(usize, Real) -> Option<[Real; 2]>,
    d_hat: &mut [Real],
) {
    let s_vec_norm = s_vector_norm(s);
    for j in 0..nn.len() {
        let sn = match s_norm {
            SNorm::Joint => s[j].abs(),
            SNorm::Vector => s_vec_norm,
        };
        let f = factors(j, st[j].u_c);
        d_hat[j] = nn[j].adapt(&mut st[j], s[j], sn, dt, f);
    }
}

/// `‖s‖₂` of eq. (25) as printed ([`SNorm::Vector`]): `√(s₁² + s₂² + …)`, summed in joint order
/// from the first square, for [`Rasmc`] and [`RasmcDyn`] alike (the bits of nalgebra's `norm` of a
/// vector of 1 to 7 entries but 4, which nalgebra sums as `(s₁² + s₃²) + (s₂² + s₄²)`).
#[inline(always)]
pub fn s_vector_norm(s: &[Real]) -> Real {
    let Some((first, rest)) = s.split_first() else { return 0.0 };
    let mut sq = first * first;
    for x in rest {
        sq += x * x;
    }
    crate::math::sqrt(sq)
}

/// The diagnostics of [`DIAGNOSTICS`] into `out`, four per joint: `[u_ideal, u_nn, d_hat, s]`.
#[inline(always)]
fn write_diagnostics([u_ideal, u_nn, d_hat, s]: [&[Real]; 4], out: &mut [Real]) {
    for (j, o) in out[..4 * s.len()].chunks_exact_mut(4).enumerate() {
        o.copy_from_slice(&[u_ideal[j], u_nn[j], d_hat[j], s[j]]);
    }
}

/// [`Rasmc`] for a heap-sized chain (any joint count): the sliding-mode law of [`SmcDyn`] (eqs.
/// 27–31 on the heap chain's `M₀`, `C₀`, `G₀`) followed by the same joint loops as [`Rasmc`]
/// ([`compensate_joints`], [`adapt_joints`]: eqs. 9, 25, 26), each joint's exponentials taken on
/// its own (the bits of [`Rasmc`]'s shared vector pass). Everything it needs per sample is
/// allocated by [`Self::initial_state`]; a sample allocates nothing.
#[cfg(feature = "alloc")]
#[derive(Debug, Clone, PartialEq)]
pub struct RasmcDyn {
    /// Ideal law (31).
    pub law: SmcDyn,
    /// Estimator/compensator pair per joint.
    pub nn: Vec<DeadZoneNn>,
    /// Meaning of `‖s‖` in eq. (25).
    pub s_norm: SNorm,
    /// Meaning of `‖Ŵ_C‖` in eq. (25).
    pub wc_norm: WcNorm,
    /// Control sample period \[s\] over which eq. (25) is integrated, > 0.
    pub dt: Real,
}

/// State of a [`RasmcDyn`] ([`RasmcState`] on the heap) and the ideal law's workspace.
#[cfg(feature = "alloc")]
#[derive(Debug, Clone, PartialEq)]
pub struct RasmcDynState {
    /// Weights per joint.
    pub nn: Vec<DeadZoneNnState>,
    /// Last ideal command `u`.
    pub u_ideal: Vec<Real>,
    /// Last compensation `û_NN`.
    pub u_nn: Vec<Real>,
    /// Last dead-zone estimate `D̂(u_C)`.
    pub d_hat: Vec<Real>,
    /// Last sliding variable `s`.
    pub s: Vec<Real>,
    /// The nominal model's workspace.
    pub work: SmcDynWork,
}

#[cfg(feature = "alloc")]
impl RasmcDyn {
    /// Validated constructor: one pair of networks per joint of the law, each validated, `dt > 0`.
    pub fn new(law: SmcDyn, nn: Vec<DeadZoneNn>, s_norm: SNorm, wc_norm: WcNorm, dt: Real) -> Result<Self, ParamError> {
        if nn.len() != law.joints() {
            return Err(ParamError::new("nn", nn.len() as Real, "one estimator/compensator pair per joint"));
        }
        for n in &nn {
            n.validate()?;
        }
        crate::error::positive("control_period", dt, "> 0 (s)")?;
        Ok(Self { law, nn, s_norm, wc_norm, dt })
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.nn.len()
    }

    /// Weights at t = 0 and the workspace (the one allocation of a run).
    pub fn initial_state(&self) -> RasmcDynState {
        let n = self.joints();
        RasmcDynState {
            nn: self.nn.iter().map(DeadZoneNn::initial_state).collect(),
            u_ideal: vec![0.0; n],
            u_nn: vec![0.0; n],
            d_hat: vec![0.0; n],
            s: vec![0.0; n],
            work: SmcDynWork::new(n),
        }
    }

    /// The law (31) and the compensators (9, 26) for the measured `(q, q̇)` and the reference
    /// `(q_d, q̇_d, q̈_d)`: `u_C` into `u_c`, the weights untouched (as [`Controller::command`]).
    pub fn command_into(
        &self,
        st: &mut RasmcDynState,
        measured: (&[Real], &[Real]),
        reference: (&[Real], &[Real], &[Real]),
        u_c: &mut [Real],
    ) {
        self.law.update_into(&mut st.work, measured, reference, &mut st.u_ideal, &mut st.s);
        let nn = &self.nn;
        let factors = |j: usize, u: Real| nn[j].compensator.lattice_exponents(u).map(exp_low_latency_in_range);
        compensate_joints(nn, &mut st.nn, self.wc_norm, &st.u_ideal, factors, u_c, &mut st.u_nn);
    }

    /// The estimators (9) and the adaptive law (25) for the sample of the last
    /// [`Self::command_into`] (as [`Controller::adapt`]).
    pub fn adapt(&self, st: &mut RasmcDynState) {
        let nn = &self.nn;
        let factors = |j: usize, u_c: Real| nn[j].estimator.lattice_exponents(u_c).map(exp_low_latency_in_range);
        adapt_joints(nn, &mut st.nn, (self.s_norm, self.dt), &st.s, factors, &mut st.d_hat);
    }

    /// The diagnostics of [`DIAGNOSTICS`], four per joint, into `out` (as [`Controller::diagnostics`]).
    pub fn diagnostics_into(&self, st: &RasmcDynState, out: &mut [Real]) {
        write_diagnostics([&st.u_ideal[..], &st.u_nn, &st.d_hat, &st.s], out);
    }
}

/// The exponentials of every joint's lattice exponents in one vector pass per factor (`None`
/// stays `None`: that joint's layer takes the direct path).
#[inline(always)]
fn lattice_factors<const N: usize>(e: [Option<[Real; 2]>; N]) -> [Option<[Real; 2]>; N] {
    let a = exp_low_latency_in_range(e.map(|x| x.map_or(0.0, |v| v[0])));
    let b = exp_low_latency_in_range(e.map(|x| x.map_or(0.0, |v| v[1])));
    core::array::from_fn(|j| e[j].map(|_| [a[j], b[j]]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::SwitchingSign;
    use crate::control::sliding_mode::tests::{law, sample};

    #[test]
    fn command_is_ideal_law_plus_compensation() {
        let c = [-50.0, -20.0, -10.0, 0.0, 10.0, 20.0, 40.0];
        let nn = crate::estimator::dead_zone_nn::tests::nn();
        let r = Rasmc::new(law(SwitchingSign::Plus), [nn; 2], SNorm::Joint, WcNorm::Joint, 1e-3).unwrap();
        let mut st = r.initial_state();
        let y = sample();
        let uc = r.update(&mut st, &y);
        let (u, s) = law(SwitchingSign::Plus).ideal(&y);
        for j in 0..2 {
            // û_NN with initial weights 20: 20 Σ ζ_C(u).
            let unn: Real = c.iter().map(|&ci| 20.0 * (-(u[j] - ci) * (u[j] - ci) / 20000.0).exp()).sum();
            assert!((uc[j] - (u[j] + unn)).abs() < 1e-10);
            assert_eq!(st.u_ideal[j], u[j]);
            assert_eq!(st.s[j], s[j]);
        }
        // With the networks' weights zero and no learning, RASMC is exactly SMC.
        let nn0 = DeadZoneNn { w_d0: 0.0, w_c0: 0.0, ..nn };
        let r0 = Rasmc::new(law(SwitchingSign::Plus), [nn0; 2], SNorm::Joint, WcNorm::Joint, 1e-3).unwrap();
        let mut st0 = r0.initial_state();
        assert_eq!(r0.update(&mut st0, &y), u);
    }

    /// The shared vector pass over the joints' exponentials (and the command/adapt split) gives
    /// the same bits as stepping each joint's networks on its own, over many samples, including a
    /// joint whose layer is not a lattice (direct path) and inputs that leave the lattice range.
    #[test]
    fn joint_shared_exponentials_equal_per_joint_steps() {
        let nn = crate::estimator::dead_zone_nn::tests::nn();
        let off = crate::estimator::RbfLayer::new(
            &[-50.0, -20.0, -10.0, 0.0, 10.0, 20.0, 40.0 + crate::math::consts::PI],
            &[100.0],
            crate::estimator::WidthConvention::TwoBSquared,
        )
        .unwrap();
        let nn2 = DeadZoneNn { estimator: off, ..nn };
        let law = law(SwitchingSign::Plus);
        let r = Rasmc::new(law, [nn, nn2], SNorm::Joint, WcNorm::Joint, 1e-3).unwrap();
        let mut st = r.initial_state();
        let mut per_joint = [nn.initial_state(), nn2.initial_state()];
        let (mut inside, mut outside) = (0, 0);
        for k in 0..400 {
            let mut y = sample();
            // Sweep u through the lattice range and beyond it.
            y.q_ref[0] += (k as Real * 0.03).sin() * 60.0;
            y.q_ref[1] += (k as Real * 0.05).sin() * 30.0;
            let uc = r.update(&mut st, &y);
            let (u, s) = law.ideal(&y);
            match nn.compensator.lattice_exponents(u[0]) {
                Some(_) => inside += 1,
                None => outside += 1,
            }
            for j in 0..2 {
                let out = r.nn[j].step(&mut per_joint[j], u[j], s[j], s[j].abs(), 1e-3);
                assert_eq!(uc[j].to_bits(), out.u_c.to_bits(), "u_C, joint {j}, sample {k}");
                assert_eq!(st.d_hat[j].to_bits(), out.d_hat.to_bits(), "D̂, joint {j}, sample {k}");
                assert_eq!(st.nn[j].w_c, per_joint[j].w_c);
                assert_eq!(st.nn[j].w_d, per_joint[j].w_d);
            }
        }
        assert!(inside > 50 && outside > 50, "both paths exercised: {inside} inside, {outside} outside");
    }

    /// `WcNorm::Matrix`: eq. (25)'s cubic leakage of every joint reads the Frobenius norm of all
    /// compensator weights; with one joint's weights at zero it equals the other joint's own norm,
    /// so that joint adapts exactly as under `WcNorm::Joint`.
    #[test]
    fn matrix_norm_is_the_frobenius_norm_of_every_joints_weights() {
        let nn = crate::estimator::dead_zone_nn::tests::nn();
        let nn_zero = DeadZoneNn { w_c0: 0.0, w_d0: 0.0, ..nn };
        let (m, j) = (WcNorm::Matrix, WcNorm::Joint);
        let rm = Rasmc::new(law(SwitchingSign::Plus), [nn, nn], SNorm::Joint, m, 1e-3).unwrap();
        let mut st = rm.initial_state();
        let y = sample();
        rm.command(&mut st, &y);
        let own = |s: &DeadZoneNnState| s.w_c.iter().map(|w| w * w).sum::<Real>();
        let f = (own(&st.nn[0]) + own(&st.nn[1])).sqrt();
        assert!(f > 0.0 && st.nn.iter().all(|n| (n.wc_norm - f).abs() <= 1e-12 * f), "{f}");
        // Joint 2 without weights: joint 1 adapts as with its own norm, bit for bit.
        let (a, b) = (
            Rasmc::new(law(SwitchingSign::Plus), [nn, nn_zero], SNorm::Joint, m, 1e-3).unwrap(),
            Rasmc::new(law(SwitchingSign::Plus), [nn, nn_zero], SNorm::Joint, j, 1e-3).unwrap(),
        );
        let (mut sa, mut sb) = (a.initial_state(), b.initial_state());
        for _ in 0..50 {
            assert_eq!(a.update(&mut sa, &y), b.update(&mut sb, &y));
        }
        assert_eq!(sa.nn[0].w_c, sb.nn[0].w_c);
        // Both joints with weights: the matrix norm leaks more, the weights differ.
        let (mut s1, mut s2) = (rm.initial_state(), rm.initial_state());
        let rj = Rasmc::new(law(SwitchingSign::Plus), [nn, nn], SNorm::Joint, j, 1e-3).unwrap();
        for _ in 0..50 {
            rm.update(&mut s1, &y);
            rj.update(&mut s2, &y);
        }
        assert_ne!(s1.nn[0].w_c, s2.nn[0].w_c);
    }
}
