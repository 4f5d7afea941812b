//! # Saturated robust baseline of seed 002 (Section 5)
//!
//! `τᵏ = sat(K₁ xᵏ + K₂ f̂ᵏ)`, `K₁ = [K₁₁ K₁₂]` (`n × 2n`), with the paper's LMI gains
//! `K₁₁ = [−10 −5; −5 −22]`, `K₁₂ = [−10 −5; −2 −10]`, `K₂ = [0.015 0.025; 0.035 0.05]`.
//! The paper writes `sat(K₁ eᵏ + K₂ f̂(k))` with a `K₁` of two blocks, so `x` stacks the error and a
//! second error signal; it does not say which ([`RobustState`]), nor what observer gives `f̂`
//! ([`FHat`]) nor the saturation level (a parameter). Error sign as in the paper, `e = p − p_d`.
use crate::Real;

use super::discrete_pd::{Padding, padded};
use super::{Controller, Sample};
use crate::dynamics::Manipulator;
use crate::{Matrix, ParamError, Vector};

/// What `K₁₂` multiplies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RobustState {
    /// `x = [eᵏ; ėᵏ]`, `ė = v − v_d` from the measured velocity. Default: negative `K₁₂` is then a
    /// damping term, the usual structure of an LMI state-feedback gain on `(e, ė)`.
    #[default]
    ErrorAndRate,
    /// `x = [eᵏ; (eᵏ − eᵏ⁻¹)/T]`, the backward-difference rate.
    ErrorAndDifference,
}

/// Where `f̂` (the estimate of "all uncertain terms") comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FHat<M> {
    /// `f̂ = 0`: the LMI state feedback alone.
    Zero,
    /// One-step nominal-model disturbance observer: `f̂ᵏ = M₀(pᵏ)(vᵏ − vᵏ⁻¹)/T + C₀(pᵏ, vᵏ) vᵏ +
    /// G₀(pᵏ) − τ_appliedᵏ⁻¹`, the torque the nominal model cannot explain over the last period
    /// (`f̂⁰ = 0`). Default: the paper's "bounded observer" of the uncertain terms.
    Observer(M),
}

/// At which sample the observer of [`FHat::Observer`] evaluates the nominal `M₀`, `C₀` and `G₀`
/// (the paper does not say).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ObserverSample {
    /// `f̂ᵏ = M₀(pᵏ)(vᵏ − vᵏ⁻¹)/T + C₀(pᵏ, vᵏ) vᵏ + G₀(pᵏ) − τᵏ⁻¹`: the model at the newest
    /// measurement. Default.
    #[default]
    Current,
    /// `f̂ᵏ = M₀(pᵏ⁻¹)(vᵏ − vᵏ⁻¹)/T + C₀(pᵏ⁻¹, vᵏ⁻¹) vᵏ⁻¹ + G₀(pᵏ⁻¹) − τᵏ⁻¹`: the model at the
    /// start of the period over which `τᵏ⁻¹` acted (the forward-Euler residual of the discrete
    /// model, seed 002 eq. 10).
    Previous,
}

/// The saturated robust controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustSat<const N: usize, M> {
    /// `K₁₁` (on `e`) \[N·m/rad\].
    pub k11: Matrix<N>,
    /// `K₁₂` (on the second part of `x`) \[N·m·s/rad\].
    pub k12: Matrix<N>,
    /// `K₂` (on `f̂`), dimensionless.
    pub k2: Matrix<N>,
    /// Symmetric saturation level per joint \[N·m\], > 0 (`∞` for none).
    pub saturation: Vector<N>,
    /// What `x` is.
    pub state: RobustState,
    /// How `f̂` is obtained.
    pub f_hat: FHat<M>,
    /// Where the observer evaluates the nominal model ([`ObserverSample::Current`] from
    /// [`RobustSat::new`]).
    pub observer_sample: ObserverSample,
    /// Sample period `T` \[s\] (for the difference rate and the observer).
    pub period: Real,
    /// History before `k = 0`.
    pub padding: Padding,
}

impl<const N: usize, M> RobustSat<N, M> {
    /// The paper's gains (2 joints).
    pub fn paper_gains() -> (Matrix<2>, Matrix<2>, Matrix<2>) {
        (
            Matrix::<2>::new(-10.0, -5.0, -5.0, -22.0),
            Matrix::<2>::new(-10.0, -5.0, -2.0, -10.0),
            Matrix::<2>::new(0.015, 0.025, 0.035, 0.05),
        )
    }

    /// Validated constructor (finite gains, saturation > 0, period > 0).
    pub fn new(
        k11: Matrix<N>,
        k12: Matrix<N>,
        k2: Matrix<N>,
        saturation: Vector<N>,
        state: RobustState,
        f_hat: FHat<M>,
        period: Real,
        padding: Padding,
    ) -> Result<Self, ParamError> {
        for (name, m) in [("k11", &k11), ("k12", &k12), ("k2", &k2)] {
            for &x in m.iter() {
                crate::error::finite(name, x)?;
            }
        }
        for &s in saturation.iter() {
            if s.is_nan() || s <= 0.0 {
                return Err(ParamError::new("saturation", s, "> 0 (N m), inf for none"));
            }
        }
        crate::error::positive("period", period, "> 0 (s)")?;
        Ok(Self { k11, k12, k2, saturation, state, f_hat, observer_sample: ObserverSample::Current, period, padding })
    }
}

/// State of [`RobustSat`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustSatState<const N: usize> {
    /// `eᵏ⁻¹`, `vᵏ⁻¹`, `τᵏ⁻¹`, `None` before the first sample.
    pub prev: Option<(Vector<N>, Vector<N>, Vector<N>)>,
    /// `pᵏ⁻¹` (the measured angles of the previous sample; zero before the first).
    pub q_prev: Vector<N>,
    /// Last `f̂`.
    pub f_hat: Vector<N>,
}

impl<const N: usize, M: Manipulator<N>> Controller<N> for RobustSat<N, M> {
    type State = RobustSatState<N>;

    fn initial_state(&self) -> Self::State {
        RobustSatState { prev: None, q_prev: Vector::zeros(), f_hat: Vector::zeros() }
    }

    #[inline]
    fn update(&self, st: &mut Self::State, y: &Sample<N>) -> Vector<N> {
        let e = y.q - y.q_ref;
        let (e_prev, v_prev, tau_prev) = st.prev.unwrap_or((padded(self.padding, &e), y.dq, Vector::zeros()));
        let x2 = match self.state {
            RobustState::ErrorAndRate => y.dq - y.dq_ref,
            RobustState::ErrorAndDifference => (e - e_prev) / self.period,
        };
        let f_hat = match (&self.f_hat, st.prev.is_some()) {
            (FHat::Observer(m), true) => {
                let (q, v) = match self.observer_sample {
                    ObserverSample::Current => (y.q, y.dq),
                    ObserverSample::Previous => (st.q_prev, v_prev),
                };
                let t = m.terms(&q, &v);
                t.mass * (y.dq - v_prev) / self.period + t.coriolis * v + t.gravity - tau_prev
            }
            _ => Vector::zeros(),
        };
        let raw = self.k11 * e + self.k12 * x2 + self.k2 * f_hat;
        let tau = Vector::<N>::from_fn(|j, _| raw[j].clamp(-self.saturation[j], self.saturation[j]));
        st.prev = Some((e, y.dq, tau));
        st.q_prev = y.q;
        st.f_hat = f_hat;
        tau
    }

    fn diagnostic_names(&self) -> &'static [&'static str] {
        &["f_hat"]
    }

    fn diagnostics(&self, state: &Self::State, out: &mut [Real]) {
        out[..N].copy_from_slice(state.f_hat.as_slice());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::TwoLinkInertial;

    /// The paper's gains with the observer on seed 002's arm and saturation `sat` \[N·m\].
    fn observer_law(sat: Real) -> RobustSat<2, TwoLinkInertial> {
        let (k11, k12, k2) = RobustSat::<2, TwoLinkInertial>::paper_gains();
        RobustSat::new(
            k11,
            k12,
            k2,
            Vector::<2>::new(sat, sat),
            RobustState::ErrorAndRate,
            FHat::Observer(TwoLinkInertial::seed002()),
            0.01,
            Padding::Hold,
        )
        .unwrap()
    }

    /// The first sample of both tests.
    fn sample0() -> Sample<2> {
        Sample {
            t: 0.0,
            q: Vector::<2>::new(1.0, 1.9),
            dq: Vector::<2>::new(0.1, -0.2),
            q_ref: Vector::<2>::new(1.1, 2.0),
            dq_ref: Vector::<2>::new(0.0, 0.0),
            ddq_ref: Vector::<2>::zeros(),
            q_ref_ahead: None,
        }
    }

    #[test]
    fn hand_computed_law() {
        let (k11, k12, k2) = RobustSat::<2, TwoLinkInertial>::paper_gains();
        let arm = TwoLinkInertial::seed002();
        let c = observer_law(5.0);
        let mut st = c.initial_state();
        let y0 = sample0();
        // e = (−0.1, −0.1), ė = (0.1, −0.2), f̂ = 0 at k = 0.
        // K11 e = (1.5, 2.7); K12 ė = (−1 + 1, −0.2 + 2) = (0, 1.8).
        let u = c.update(&mut st, &y0);
        assert!((u - Vector::<2>::new(1.5, 4.5)).abs().max() < 1e-12, "{u}");
        // k = 1: f̂ from the observer, and the saturation clips.
        let y1 = Sample { dq: Vector::<2>::new(0.3, -0.2), ..y0 };
        let t = arm.terms(&y1.q, &y1.dq);
        let f = t.mass * Vector::<2>::new(20.0, 0.0) + t.coriolis * y1.dq - u;
        let raw = k11 * (y1.q - y1.q_ref) + k12 * y1.dq + k2 * f;
        let u1 = c.update(&mut st, &y1);
        for j in 0..2 {
            assert!((u1[j] - raw[j].clamp(-5.0, 5.0)).abs() < 1e-12);
        }
        assert!((st.f_hat - f).abs().max() < 1e-12);
    }

    #[test]
    fn observer_at_the_previous_sample() {
        let arm = TwoLinkInertial::seed002();
        let mut c = observer_law(1e9);
        c.observer_sample = ObserverSample::Previous;
        let mut st = c.initial_state();
        let y0 = sample0();
        let u0 = c.update(&mut st, &y0);
        let y1 = Sample { q: Vector::<2>::new(1.001, 1.898), dq: Vector::<2>::new(0.3, -0.1), ..y0 };
        c.update(&mut st, &y1);
        // M, C and G at (p⁰, v⁰), C multiplying v⁰; the difference quotient of v is unchanged.
        let t = arm.terms(&y0.q, &y0.dq);
        let want = t.mass * (y1.dq - y0.dq) / 0.01 + t.coriolis * y0.dq + t.gravity - u0;
        assert!((st.f_hat - want).abs().max() < 1e-12, "{} vs {want}", st.f_hat);
        // The default evaluates at (p¹, v¹): another value on this (non-constant M) arm.
        c.observer_sample = ObserverSample::Current;
        let mut sc = c.initial_state();
        c.update(&mut sc, &y0);
        c.update(&mut sc, &y1);
        let t1 = arm.terms(&y1.q, &y1.dq);
        let cur = t1.mass * (y1.dq - y0.dq) / 0.01 + t1.coriolis * y1.dq + t1.gravity - u0;
        assert!((sc.f_hat - cur).abs().max() < 1e-12);
        assert!((sc.f_hat - st.f_hat).abs().max() > 1e-6);
    }

    #[test]
    fn rejects_bad_saturation() {
        let (k11, k12, k2) = RobustSat::<2, TwoLinkInertial>::paper_gains();
        let e = RobustSat::<2, TwoLinkInertial>::new(
            k11,
            k12,
            k2,
            Vector::<2>::new(0.0, 5.0),
            RobustState::ErrorAndRate,
            FHat::Zero,
            0.01,
            Padding::Hold,
        )
        .unwrap_err();
        assert_eq!(e.field, "saturation");
    }
}
