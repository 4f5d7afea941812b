//! # Discrete-time actor–critic RBF control (seed 002, eqs. 20, 25–33)
//!
//! Control (20): `τᵏ = −k_p eᵏ − k_d (eᵏ − eᵏ⁻¹) + Ŵ_τᵏᵀ S_τ(z̄ᵏ)`, `eᵏ = pᵏ − p_dᵏ`,
//! actor input `z̄ᵏ = [pᵏ, pᵏ⁻¹, vᵏ, vᵏ⁻¹, τᵏ⁻¹, p_dᵏ⁺²]` (6n), critic input `z̲ᵏ` the same
//! without `p_dᵏ⁺²` (5n).
//!
//! Critic: `Q̂ᵏ = Ŵ_dᵏᵀ S_d(z̲ᵏ)` (28); prediction error `e_dᵏ = Q̂ᵏ − β₀ Q̂ᵏ⁻¹ + β₀^{N_a+1} rᵏ`
//! (29); update `Ŵ_dᵏ⁺¹ = Ŵ_dᵏ − γ_d S_dᵏ e_dᵏᵀ` (30–31).
//!
//! Actor: `e₁ᵏ = eᵏ + M_τᵏ⁻² (k_pd eᵏ⁻² − k_d eᵏ⁻³)` (32), `Q̂_τᵏ = β_d β₀^{N_a+1} Q̂ᵏ`,
//! `Ŵ_τᵏ⁺¹ = Ŵ_τ^{base} − γ_τ S_τᵏ⁻² (e₁ᵏ − Q̂_τᵏ)ᵀ` (33), `k_pd = k_p + k_d`.
//!
//! ## Open choices (each a named option, defaults justified where they are defined)
//! - centre layout and Gaussian denominator: in the [`GaussianLayer`]s;
//! - [`ActorBase`]: `Ŵ^{k−2}` as printed (default) or `Ŵ^k`;
//! - [`MTauSource`]: how `M_τ = T² M⁻¹(ξ)` in `e₁` is obtained;
//! - [`Utility`]: the causal form of `rᵏ = β_d e₂ᵏ⁺²` (non-causal as printed);
//! - `g₁`, `g₂` of `e₂`;
//! - [`Padding`]: histories before `k = 0`; basis vectors before `k = 0` are zero in every mode,
//!   so the actor learns nothing from samples that did not happen (updates start at `k = 2`);
//! - [`Preview`]: where `p_dᵏ⁺²` comes from when the caller does not supply it;
//! - [`NetworkOutput`]: `Off` keeps every update but adds nothing to τ (then τ equals the PD's
//!   bit for bit — the ablation of "what the networks contribute").
//!
//! Weights are output-major (`w[r · N + i]`). Evaluation and update never allocate: every buffer is
//! in the state, made once by [`Controller::initial_state`].
use crate::Real;

use super::discrete_pd::{Padding, pd_law};
use super::{Controller, Sample};
use crate::dynamics::Manipulator;
use crate::dynamics::discrete::m_tau;
use crate::estimator::GaussianLayer;
use crate::estimator::gaussian::{CornerFactors, FusedUpdate};
use crate::{Matrix, ParamError, Vector};
use alloc::vec;
use alloc::vec::Vec;

/// Which weights eq. (33) starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActorBase {
    /// `Ŵ_τᵏ⁺¹ = Ŵ_τᵏ⁻² + ΔŴ`, as printed: three interleaved weight sequences, each updated every
    /// third sample. Default, because it is what the paper writes and what its Lyapunov term
    /// `V₃` (a sum over three consecutive weights) is built for.
    #[default]
    Literal,
    /// `Ŵ_τᵏ⁺¹ = Ŵ_τᵏ + ΔŴ`, the usual gradient recursion.
    Current,
}

/// How `M_τᵏ⁻² = T² M⁻¹(ξᵏ⁻²)` in `e₁` is obtained (the true `M` is unknown to the controller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MTauSource<const N: usize, M> {
    /// From a nominal model at `ξᵏ⁻² = pᵏ⁻² + T vᵏ⁻²`. Default (SPEC): the study's nominal model.
    Nominal(M),
    /// A constant matrix \[rad/(N·m)\].
    Constant(Matrix<N>),
    /// `M_τ = 0`: `e₁ = eᵏ`.
    Zero,
}

/// Causal form of the utility `rᵏ = β_d e₂ᵏ⁺²`, `e₂ᵏ⁺² = eᵏ⁺² + g₁ eᵏ − g₂ eᵏ⁻¹` (25), which
/// needs `eᵏ⁺²`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Utility {
    /// Shift by two samples: `rᵏ = β_d (eᵏ + g₁ eᵏ⁻² − g₂ eᵏ⁻³)`, the form the proof uses
    /// (`ℱᵏ = ℰ e₂ᵏ` below eq. 38). Default.
    #[default]
    Delayed,
    /// `rᵏ = β_d eᵏ` (no error-difference terms).
    ErrorOnly,
}

/// Where `p_dᵏ⁺²` comes from when the sample carries no preview (`Sample::q_ref_ahead = None`;
/// the simulator passes the exact reference two samples ahead, which takes precedence).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Preview {
    /// Second-order Taylor step from the sample's reference derivatives:
    /// `p_d + 2T ṗ_d + 2T² p̈_d`. Default.
    #[default]
    Taylor,
    /// `p_dᵏ` (no preview).
    Hold,
}

/// Whether the actor's output enters τ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NetworkOutput {
    /// Eq. (20) as printed. Default.
    #[default]
    On,
    /// Networks run and learn, but τ is the PD law alone (bit for bit).
    Off,
}

/// Learning and utility parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcParams {
    /// Actor learning rate `γ_τ` > 0.
    pub gamma_tau: Real,
    /// Critic learning rate `γ_d` > 0.
    pub gamma_d: Real,
    /// Utility scale `β_d` > 0.
    pub beta_d: Real,
    /// Discount `β₀` in (0, 1).
    pub beta0: Real,
    /// Horizon `N_a` ≥ 0.
    pub na: u32,
    /// `g₁` ≥ 0 of `e₂`.
    pub g1: Real,
    /// `g₂` ≥ 0 of `e₂`.
    pub g2: Real,
}

/// The actor–critic controller.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorCritic<const N: usize, M> {
    /// Proportional gains \[N·m/rad\].
    pub kp: Vector<N>,
    /// Difference gains \[N·m/rad\].
    pub kd: Vector<N>,
    /// Actor layer on `6N` inputs.
    pub actor: GaussianLayer,
    /// Critic layer on `5N` inputs.
    pub critic: GaussianLayer,
    /// Learning parameters.
    pub params: AcParams,
    /// Sample period `T` \[s\].
    pub period: Real,
    /// Actor update base.
    pub actor_base: ActorBase,
    /// `M_τ` in `e₁`.
    pub m_tau: MTauSource<N, M>,
    /// Causal utility.
    pub utility: Utility,
    /// Histories before `k = 0`.
    pub padding: Padding,
    /// Preview source for [`Controller::update`].
    pub preview: Preview,
    /// Network output on/off.
    pub network: NetworkOutput,
}

impl<const N: usize, M: Manipulator<N>> ActorCritic<N, M> {
    /// Validated constructor. Errors name the field: `actor.dim` / `critic.dim` (must be 6N / 5N),
    /// `gamma_tau`, `gamma_d`, `beta_d`, `beta0`, `g1`, `g2`, `kp`, `kd`, `period`.
    pub fn new(
        kp: Vector<N>,
        kd: Vector<N>,
        actor: GaussianLayer,
        critic: GaussianLayer,
        params: AcParams,
        period: Real,
        m_tau: MTauSource<N, M>,
    ) -> Result<Self, ParamError> {
        for &k in kp.iter() {
            crate::error::non_negative("kp", k, ">= 0 (N m/rad)")?;
        }
        for &k in kd.iter() {
            crate::error::non_negative("kd", k, ">= 0 (N m/rad)")?;
        }
        if actor.dim() != 6 * N {
            return Err(ParamError::new("actor.dim", actor.dim() as Real, "6 x joints (p, p-, v, v-, tau-, p_d+2)"));
        }
        if critic.dim() != 5 * N {
            return Err(ParamError::new("critic.dim", critic.dim() as Real, "5 x joints (p, p-, v, v-, tau-)"));
        }
        crate::error::positive("gamma_tau", params.gamma_tau, "> 0")?;
        crate::error::positive("gamma_d", params.gamma_d, "> 0")?;
        crate::error::positive("beta_d", params.beta_d, "> 0")?;
        if !(params.beta0 > 0.0 && params.beta0 < 1.0) {
            return Err(ParamError::new("beta0", params.beta0, "in (0, 1)"));
        }
        crate::error::non_negative("g1", params.g1, ">= 0")?;
        crate::error::non_negative("g2", params.g2, ">= 0")?;
        crate::error::positive("period", period, "> 0 (s)")?;
        Ok(Self {
            kp,
            kd,
            actor,
            critic,
            params,
            period,
            actor_base: ActorBase::default(),
            m_tau,
            utility: Utility::default(),
            padding: Padding::default(),
            preview: Preview::default(),
            network: NetworkOutput::default(),
        })
    }

    fn slots(&self) -> usize {
        match self.actor_base {
            ActorBase::Literal => 3,
            ActorBase::Current => 1,
        }
    }

    /// `M_τ` at `(p, v)` by the configured source.
    #[inline]
    fn m_tau_at(&self, p: &Vector<N>, v: &Vector<N>) -> Matrix<N> {
        match &self.m_tau {
            MTauSource::Nominal(m) => m_tau(m, p, v, self.period),
            MTauSource::Constant(c) => *c,
            MTauSource::Zero => Matrix::zeros(),
        }
    }
}

/// Everything the actor–critic adapts or remembers.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorCriticState<const N: usize> {
    /// Sample index `k` of the next update.
    pub k: u64,
    /// Actor weights, `slots × N × N_τ` (3 slots for [`ActorBase::Literal`]: slot `k mod 3` holds
    /// `Ŵ_τᵏ`).
    pub w_tau: Vec<Real>,
    /// Critic weights `N × N_d`.
    pub w_d: Vec<Real>,
    /// Actor basis ring: slot `k mod 3` holds `S_τᵏ`.
    s_tau: Vec<Real>,
    /// Critic basis scratch.
    s_d: Vec<Real>,
    /// Product-form actor basis ring (factorised corner layout), slot `k mod 3` = step `k`.
    fac_tau: Vec<CornerFactors>,
    /// Product-form critic basis (factorised corner layout).
    fac_d: CornerFactors,
    z_actor: Vec<Real>,
    z_critic: Vec<Real>,
    /// `eᵏ⁻¹, eᵏ⁻², eᵏ⁻³`.
    e_hist: [Vector<N>; 3],
    /// `M_τᵏ⁻¹, M_τᵏ⁻²`.
    m_hist: [Matrix<N>; 2],
    p_prev: Vector<N>,
    v_prev: Vector<N>,
    tau_prev: Vector<N>,
    /// Critic output `Q̂ᵏ` of the last update.
    pub q_hat: Vector<N>,
    /// Actor output `τ̂_nᵏ` of the last update (added to τ only with [`NetworkOutput::On`]).
    pub nn: Vector<N>,
    /// `e₁ᵏ` of the last update.
    pub e1: Vector<N>,
}

/// Slots `a` (mutable) and `b ≠ a` of a ring of `len`-value slots.
fn ring_pair(v: &mut [Real], len: usize, a: usize, b: usize) -> (&mut [Real], &[Real]) {
    debug_assert_ne!(a, b);
    if a < b {
        let (x, y) = v.split_at_mut(b * len);
        (&mut x[a * len..(a + 1) * len], &y[..len])
    } else {
        let (x, y) = v.split_at_mut(a * len);
        (&mut y[..len], &x[b * len..(b + 1) * len])
    }
}

fn col_norm(w: &[Real], r: usize, n: usize) -> Real {
    crate::math::sqrt(w[r * n..(r + 1) * n].iter().map(|x| x * x).sum::<Real>())
}

impl<const N: usize, M: Manipulator<N>> ActorCritic<N, M> {
    /// Frobenius-style column norms `‖Ŵ_τ,r‖`, `‖Ŵ_d,r‖` of the current weights, per output `r`.
    pub fn weight_norms(&self, st: &ActorCriticState<N>) -> (Vector<N>, Vector<N>) {
        let (nt, nd) = (self.actor.nodes(), self.critic.nodes());
        let slot = if self.slots() == 3 { (st.k % 3) as usize } else { 0 };
        let w = &st.w_tau[slot * N * nt..(slot + 1) * N * nt];
        (Vector::<N>::from_fn(|r, _| col_norm(w, r, nt)), Vector::<N>::from_fn(|r, _| col_norm(&st.w_d, r, nd)))
    }

    /// One sample with the reference two steps ahead supplied.
    pub fn step(&self, st: &mut ActorCriticState<N>, y: &Sample<N>, pd_ahead: &Vector<N>) -> Vector<N> {
        let nt = self.actor.nodes();
        let p = &self.params;
        let e = y.q - y.q_ref;
        let mt_now = self.m_tau_at(&y.q, &y.dq);
        if st.k == 0 {
            let (ep, pp, vp) = match self.padding {
                Padding::Hold => (e, y.q, y.dq),
                Padding::Zero => (Vector::zeros(), Vector::zeros(), Vector::zeros()),
            };
            st.e_hist = [ep; 3];
            st.p_prev = pp;
            st.v_prev = vp;
            st.tau_prev = Vector::zeros();
            st.m_hist = [mt_now; 2];
        }
        let [e1p, e2p, e3p] = st.e_hist;
        // Inputs.
        for j in 0..N {
            let zc = &mut st.z_critic;
            zc[j] = y.q[j];
            zc[N + j] = st.p_prev[j];
            zc[2 * N + j] = y.dq[j];
            zc[3 * N + j] = st.v_prev[j];
            zc[4 * N + j] = st.tau_prev[j];
        }
        st.z_actor[..5 * N].copy_from_slice(&st.z_critic);
        st.z_actor[5 * N..].copy_from_slice(pd_ahead.as_slice());
        let slot_k = (st.k % 3) as usize;
        let slot_old = ((st.k + 1) % 3) as usize;
        let w_slot = |k: u64| if self.slots() == 3 { (k % 3) as usize * N * nt } else { 0 };
        let (wk, w_next) = (w_slot(st.k), w_slot(st.k + 1));
        let mut nn = Vector::<N>::zeros();
        // Critic (28–31).
        let mut q_hat = Vector::<N>::zeros();
        let fc = self.critic.factorised();
        if fc {
            self.critic.eval_factors(&st.z_critic, &mut st.fac_d);
            self.critic.forward_factors(&st.w_d, &st.fac_d, q_hat.as_mut_slice());
        } else {
            let out: &mut [Real; N] = q_hat.as_mut_slice().try_into().expect("N outputs");
            self.critic.eval_forward_update(&st.z_critic, &mut st.s_d, &mut st.w_d, 0, out, None);
        }
        let r = match self.utility {
            Utility::Delayed => (e + e2p * p.g1 - e3p * p.g2) * p.beta_d,
            Utility::ErrorOnly => e * p.beta_d,
        };
        let b_na1 = crate::math::pow(p.beta0, (p.na + 1) as Real);
        let e_d = q_hat - st.q_hat * p.beta0 + r * b_na1;
        if fc {
            self.critic.update_factors(&mut st.w_d, &st.fac_d, p.gamma_d, e_d.as_slice());
        } else {
            self.critic.update(&mut st.w_d, &st.s_d, p.gamma_d, e_d.as_slice());
        }
        // Actor error (32) and target.
        let kpd = self.kp + self.kd;
        let e1 = e + st.m_hist[1] * (kpd.component_mul(&e2p) - self.kd.component_mul(&e3p));
        let err = e1 - q_hat * (p.beta_d * b_na1);
        // Actor output with Ŵ_τᵏ (20) and update (33) from S_τᵏ⁻² (slot (k+1) mod 3) into Ŵ_τᵏ⁺¹,
        // in one pass over the weights (same bits as the forward, then the update); with direct
        // evaluation the actor's basis is formed in the same pass.
        let err: &[Real; N] = err.as_slice().try_into().expect("N outputs");
        if self.actor.factorised() {
            self.actor.eval_factors(&st.z_actor, &mut st.fac_tau[slot_k]);
            let out: &mut [Real; N] = nn.as_mut_slice().try_into().expect("N outputs");
            let (fk, fo) = (&st.fac_tau[slot_k], &st.fac_tau[slot_old]);
            if st.k >= 2 {
                self.actor.forward_update_factors(&mut st.w_tau, wk, fk, out, w_next, fo, p.gamma_tau, err);
            } else {
                self.actor.forward_factors(&st.w_tau[wk..wk + N * nt], fk, out);
            }
        } else {
            let (s_k, s_old) = ring_pair(&mut st.s_tau, nt, slot_k, slot_old);
            let upd = (st.k >= 2).then_some(FusedUpdate { offset: w_next, s_old, gain: p.gamma_tau, err });
            let out: &mut [Real; N] = nn.as_mut_slice().try_into().expect("N outputs");
            self.actor.eval_forward_update(&st.z_actor, s_k, &mut st.w_tau, wk, out, upd);
        }
        // Control (20).
        let pd = pd_law(&self.kp, &self.kd, &e, &e1p);
        let tau = match self.network {
            NetworkOutput::On => pd + nn,
            NetworkOutput::Off => pd,
        };
        // Shift histories.
        st.e_hist = [e, e1p, e2p];
        st.m_hist = [mt_now, st.m_hist[0]];
        st.p_prev = y.q;
        st.v_prev = y.dq;
        st.tau_prev = tau;
        st.q_hat = q_hat;
        st.nn = nn;
        st.e1 = e1;
        st.k += 1;
        tau
    }
}

impl<const N: usize, M: Manipulator<N>> Controller<N> for ActorCritic<N, M> {
    type State = ActorCriticState<N>;

    fn initial_state(&self) -> Self::State {
        let (nt, nd) = (self.actor.nodes(), self.critic.nodes());
        ActorCriticState {
            k: 0,
            w_tau: vec![0.0; self.slots() * N * nt],
            w_d: vec![0.0; N * nd],
            s_tau: if self.actor.factorised() { Vec::new() } else { vec![0.0; 3 * nt] },
            s_d: if self.critic.factorised() { Vec::new() } else { vec![0.0; nd] },
            fac_tau: (0..3).map(|_| self.actor.new_factors()).collect(),
            fac_d: self.critic.new_factors(),
            z_actor: vec![0.0; 6 * N],
            z_critic: vec![0.0; 5 * N],
            e_hist: [Vector::zeros(); 3],
            m_hist: [Matrix::zeros(); 2],
            p_prev: Vector::zeros(),
            v_prev: Vector::zeros(),
            tau_prev: Vector::zeros(),
            q_hat: Vector::zeros(),
            nn: Vector::zeros(),
            e1: Vector::zeros(),
        }
    }

    #[inline]
    fn update(&self, st: &mut Self::State, y: &Sample<N>) -> Vector<N> {
        let t = self.period;
        let ahead = match (y.q_ref_ahead, self.preview) {
            (Some(a), _) => a,
            (None, Preview::Taylor) => y.q_ref + y.dq_ref * (2.0 * t) + y.ddq_ref * (2.0 * t * t),
            (None, Preview::Hold) => y.q_ref,
        };
        self.step(st, y, &ahead)
    }

    /// Seed 002's actor input needs `p_dᵏ⁺²`.
    fn preview_samples(&self) -> usize {
        2
    }

    fn diagnostic_names(&self) -> &'static [&'static str] {
        &["qhat", "nn", "wtau_norm", "wd_norm"]
    }

    fn diagnostics(&self, st: &Self::State, out: &mut [Real]) {
        let (wt, wd) = self.weight_norms(st);
        for j in 0..N {
            out[4 * j..4 * j + 4].copy_from_slice(&[st.q_hat[j], st.nn[j], wt[j], wd[j]]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::discrete_pd::DiscretePd;
    use crate::dynamics::TwoLinkInertial;
    use crate::estimator::{CentreLayout, WidthConvention};

    /// A 1-joint point inertia (for the 1-joint hand computation).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct Mass1;
    impl Manipulator<1> for Mass1 {
        fn terms(&self, _: &Vector<1>, _: &Vector<1>) -> crate::dynamics::DynamicsTerms<1> {
            crate::dynamics::DynamicsTerms {
                mass: Matrix::<1>::new(1.0),
                coriolis: Matrix::zeros(),
                gravity: Vector::zeros(),
            }
        }
    }

    fn paper(n_tau: usize, n_d: usize, layout: CentreLayout) -> ActorCritic<2, TwoLinkInertial> {
        let actor = GaussianLayer::new(12, n_tau, layout, 1.0, WidthConvention::TwoBSquared).unwrap();
        let critic = GaussianLayer::new(10, n_d, layout, 1.0, WidthConvention::TwoBSquared).unwrap();
        let params = AcParams { gamma_tau: 1e-4, gamma_d: 5e-4, beta_d: 0.8, beta0: 0.5, na: 3, g1: 1.0, g2: 0.5 };
        ActorCritic::new(
            Vector::<2>::new(0.5, 0.5),
            Vector::<2>::new(120.0, 120.0),
            actor,
            critic,
            params,
            0.01,
            MTauSource::Nominal(TwoLinkInertial::seed002()),
        )
        .unwrap()
    }

    fn sample(k: usize) -> Sample<2> {
        let t = k as Real * 0.01;
        Sample {
            t,
            q: Vector::<2>::new(0.3 * (3.0 * t).sin(), 0.2 * (2.0 * t).cos()),
            dq: Vector::<2>::new(0.9 * (3.0 * t).cos(), -0.4 * (2.0 * t).sin()),
            q_ref: Vector::<2>::new(0.5, 0.4 + 0.1 * t),
            dq_ref: Vector::<2>::new(0.0, 0.1),
            ddq_ref: Vector::<2>::zeros(),
            q_ref_ahead: None,
        }
    }

    #[test]
    fn network_off_equals_pd_bit_for_bit() {
        for padding in [Padding::Hold, Padding::Zero] {
            let mut ac = paper(4096, 1024, CentreLayout::Corners);
            ac.network = NetworkOutput::Off;
            ac.padding = padding;
            let pd = DiscretePd::new(ac.kp, ac.kd, padding).unwrap();
            let (mut sa, mut sp) = (ac.initial_state(), pd.initial_state());
            for k in 0..50 {
                let y = sample(k);
                let (ua, up) = (ac.update(&mut sa, &y), pd.update(&mut sp, &y));
                assert_eq!(ua[0].to_bits(), up[0].to_bits());
                assert_eq!(ua[1].to_bits(), up[1].to_bits());
            }
            // The networks did learn meanwhile.
            assert!(sa.w_d.iter().any(|w| *w != 0.0));
        }
    }

    /// Three steps of the law against a hand computation with a tiny corner network (N = 1 joint:
    /// 6 actor inputs → 64 nodes, 5 critic inputs → 32 nodes), `M_τ` constant, `ActorBase::Current`;
    /// with the product form and with the fused direct pass.
    #[test]
    fn hand_computed_three_steps() {
        for factorised in [true, false] {
            hand_computed_three_steps_with(factorised);
        }
    }

    fn hand_computed_three_steps_with(factorised: bool) {
        let actor = GaussianLayer::new(6, 64, CentreLayout::Corners, 1.0, WidthConvention::TwoBSquared)
            .unwrap()
            .with_factorisation(factorised);
        let critic = GaussianLayer::new(5, 32, CentreLayout::Corners, 1.0, WidthConvention::TwoBSquared)
            .unwrap()
            .with_factorisation(factorised);
        let prm = AcParams { gamma_tau: 0.1, gamma_d: 0.2, beta_d: 0.8, beta0: 0.5, na: 3, g1: 1.0, g2: 0.5 };
        let mt = 0.3;
        let mut ac = ActorCritic::<1, Mass1>::new(
            Vector::<1>::new(0.5),
            Vector::<1>::new(2.0),
            actor.clone(),
            critic.clone(),
            prm,
            0.01,
            MTauSource::Constant(Matrix::<1>::new(mt)),
        )
        .unwrap();
        ac.actor_base = ActorBase::Current;
        let mut st = ac.initial_state();
        // Hand model.
        let gauss = |z: &[Real], l: &GaussianLayer, i: usize| {
            let d2: Real = (0..z.len()).map(|k| (z[k] - l.centre(i, k)).powi(2)).sum();
            (-d2 / 2.0).exp()
        };
        let (mut wt, mut wd) = (vec![0.0; 64], vec![0.0; 32]);
        let mut s_hist: Vec<Vec<Real>> = Vec::new();
        let (mut eh, mut qprev) = (Vec::<Real>::new(), 0.0);
        let (mut pprev, mut vprev, mut tprev) = (0.0, 0.0, 0.0);
        let ys = [(0.1, 0.2, 1.0, 1.1), (0.15, 0.3, 1.0, 1.2), (0.2, 0.1, 1.05, 1.3), (0.22, 0.0, 1.1, 1.3)];
        for (k, &(q, v, r, ahead)) in ys.iter().enumerate() {
            let y = Sample {
                t: 0.0,
                q: Vector::<1>::new(q),
                dq: Vector::<1>::new(v),
                q_ref: Vector::<1>::new(r),
                dq_ref: Vector::<1>::zeros(),
                ddq_ref: Vector::<1>::zeros(),
                q_ref_ahead: None,
            };
            let u = ac.step(&mut st, &y, &Vector::<1>::new(ahead));
            let e = q - r;
            if k == 0 {
                eh = vec![e; 3];
                pprev = q;
                vprev = v;
            }
            let zc = [q, pprev, v, vprev, tprev];
            let za = [q, pprev, v, vprev, tprev, ahead];
            let sd: Vec<Real> = (0..32).map(|i| gauss(&zc, &critic, i)).collect();
            let sa: Vec<Real> = (0..64).map(|i| gauss(&za, &actor, i)).collect();
            let qh: Real = (0..32).map(|i| wd[i] * sd[i]).sum();
            let rr = 0.8 * (e + 1.0 * eh[1] - 0.5 * eh[2]);
            let ed = qh - 0.5 * qprev + 0.5f64.powi(4) * rr;
            for i in 0..32 {
                wd[i] -= 0.2 * sd[i] * ed;
            }
            let e1 = e + mt * (2.5 * eh[1] - 2.0 * eh[2]);
            let err = e1 - 0.8 * 0.5f64.powi(4) * qh;
            let nn: Real = (0..64).map(|i| wt[i] * sa[i]).sum();
            s_hist.push(sa);
            if k >= 2 {
                for i in 0..64 {
                    wt[i] -= 0.1 * s_hist[k - 2][i] * err;
                }
            }
            let tau = -0.5 * e - 2.0 * (e - eh[0]) + nn;
            assert!((u[0] - tau).abs() < 1e-12, "k = {k}: {} vs {tau}", u[0]);
            assert!((st.q_hat[0] - qh).abs() < 1e-12 && (st.e1[0] - e1).abs() < 1e-12);
            eh = vec![e, eh[0], eh[1]];
            qprev = qh;
            pprev = q;
            vprev = v;
            tprev = tau;
        }
        assert!(wt.iter().zip(&st.w_tau).all(|(a, b)| (a - b).abs() < 1e-12));
        assert!(wt.iter().any(|w| *w != 0.0));
    }

    #[test]
    fn factorised_and_direct_evaluation_agree() {
        let f = paper(4096, 1024, CentreLayout::Corners);
        let mut g = f.clone();
        g.actor = g.actor.with_factorisation(false);
        g.critic = g.critic.with_factorisation(false);
        let (mut sf, mut sg) = (f.initial_state(), g.initial_state());
        for k in 0..60 {
            let y = sample(k);
            let (a, b) = (f.update(&mut sf, &y), g.update(&mut sg, &y));
            assert!((a - b).abs().max() <= 1e-12 * b.abs().max().max(1.0), "k = {k}");
            assert!((sf.nn - sg.nn).abs().max() <= 1e-12 * sg.nn.abs().max().max(1e-6));
        }
        assert!(sf.w_tau.iter().zip(&sg.w_tau).all(|(a, b)| (a - b).abs() <= 1e-12 * b.abs().max(1e-9)));
    }

    #[test]
    fn literal_base_updates_every_third_weight_set() {
        let ac = paper(4096, 1024, CentreLayout::Corners);
        let mut st = ac.initial_state();
        for k in 0..6 {
            ac.update(&mut st, &sample(k));
        }
        let n = 2 * 4096;
        // After k = 2..5, slots 0, 1, 2 each got updates (k+1 = 3, 4, 5, 6).
        for s in 0..3 {
            assert!(st.w_tau[s * n..(s + 1) * n].iter().any(|w| *w != 0.0));
        }
    }

    #[test]
    fn bad_input_names_the_field() {
        let actor = GaussianLayer::new(10, 1024, CentreLayout::Corners, 1.0, WidthConvention::TwoBSquared).unwrap();
        let critic = GaussianLayer::new(10, 1024, CentreLayout::Corners, 1.0, WidthConvention::TwoBSquared).unwrap();
        let prm = AcParams { gamma_tau: 1e-4, gamma_d: 5e-4, beta_d: 0.8, beta0: 0.5, na: 3, g1: 1.0, g2: 0.5 };
        let mk = |a: &GaussianLayer, p: AcParams| {
            ActorCritic::<2, TwoLinkInertial>::new(
                Vector::<2>::repeat(0.5),
                Vector::<2>::repeat(120.0),
                a.clone(),
                critic.clone(),
                p,
                0.01,
                MTauSource::Zero,
            )
        };
        assert_eq!(mk(&actor, prm).unwrap_err().field, "actor.dim");
        let actor = GaussianLayer::new(12, 4096, CentreLayout::Corners, 1.0, WidthConvention::TwoBSquared).unwrap();
        assert_eq!(mk(&actor, AcParams { gamma_tau: 0.0, ..prm }).unwrap_err().field, "gamma_tau");
        assert_eq!(mk(&actor, AcParams { gamma_d: -1.0, ..prm }).unwrap_err().field, "gamma_d");
        assert_eq!(mk(&actor, AcParams { beta0: 1.0, ..prm }).unwrap_err().field, "beta0");
    }
}
