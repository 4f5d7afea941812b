//! # Recursive least squares for dead-zone slopes and offsets (seed 001, Section III)
//!
//! Per actuator and direction, the linear dead zone (eq. 4) is linear in its parameters outside
//! the band: `y = m⁺ τ − m⁺h⁺` for `τ > h⁺`, `y = m⁻ τ + m⁻h⁻` for `τ < −h⁻`, so with the
//! regressor `Φ± = [τ, ∓1]` and `Θ± = [m±, (m h)±]` (eqs. 7–10), `y = Φᵀ Θ`. `y` is the torque the
//! joint actually received, `row_j(M q̈ + C q̇)` (eq. 8). Estimates by RLS with forgetting `λ`:
//!
//! ```text
//! E = y − Φᵀ Θ,  H = λ + Φᵀ P Φ,  L = P Φ / H,  Θ ← Θ + L E,  P ← (P − L Φᵀ P) / λ
//! ```
//!
//! SPEC fix: eq. (12) as printed, `P ← P/λ (I − L Φᵀ)`, multiplies in the other order; written with
//! the standard order above (`(I − L Φᵀ) P / λ`, kept symmetric), the covariance stays positive
//! definite.
//!
//! The paper splits the samples by the sign of `τ` alone ([`Gate::Literal`]); samples inside the
//! dead band then have `y = 0` but a non-zero regressor, which biases both estimates. The default
//! [`Gate::Gated`] learns only from samples whose command is outside the current estimated band and
//! whose joint responds (`|q̇| ≥ min_speed`).
//!
//! Both rules above depend on the band estimate or on `τ`'s sign; [`Gate::Evidence`] does not depend
//! on the initial guess at all: it gates on a *proven* upper bound of the band, the lowest command
//! at which the joint was seen to receive more torque than noise can fake (`|y| > y_floor`). Every sample
//! it admits lies wholly on the linear branch, so the RLS is unbiased whatever `Θ₀` was.
//!
//! Stop rule (Fig. 3): stop when `‖P‖_F < threshold`. Under forgetting `P` does not go to zero:
//! for a stationary regressor with `R = E[Φ Φᵀ]` it settles near `(1 − λ) R⁻¹`
//! ([`covariance_floor`]); a threshold below that floor is never reached.
use crate::Real;

use crate::ParamError;

/// RLS with exponential forgetting on two parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rls2 {
    /// Forgetting factor `λ ∈ (0, 1]` (1 = no forgetting).
    pub lambda: Real,
}

/// Estimate and covariance of an [`Rls2`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rls2State {
    /// `Θ`.
    pub theta: [Real; 2],
    /// `P` (symmetric positive definite).
    pub p: [[Real; 2]; 2],
    /// Number of samples learnt from.
    pub samples: u64,
    /// Forgetting-weighted sum of squared a-posteriori errors `Σ λ^(k−i) ε_i²` (for the noise
    /// variance behind [`DeadZoneRls::confidence`]).
    pub sse: Real,
    /// Forgetting-weighted sample count `Σ λ^(k−i)`.
    pub weight: Real,
}

impl Rls2 {
    /// Validated constructor.
    pub fn new(lambda: Real) -> Result<Self, ParamError> {
        if lambda > 0.0 && lambda <= 1.0 {
            Ok(Self { lambda })
        } else {
            Err(ParamError::new("lambda", lambda, "(0, 1]"))
        }
    }

    /// State with estimate `theta0` and covariance `p0 · I`.
    pub fn initial_state(theta0: [Real; 2], p0: Real) -> Rls2State {
        Rls2State { theta: theta0, p: [[p0, 0.0], [0.0, p0]], samples: 0, sse: 0.0, weight: 0.0 }
    }

    /// One update with regressor `phi` and measurement `y`; returns the a-priori error `E`.
    #[inline]
    pub fn update(&self, st: &mut Rls2State, phi: [Real; 2], y: Real) -> Real {
        let e = y - (phi[0] * st.theta[0] + phi[1] * st.theta[1]);
        let p = st.p;
        let pphi = [p[0][0] * phi[0] + p[0][1] * phi[1], p[1][0] * phi[0] + p[1][1] * phi[1]];
        let h = self.lambda + phi[0] * pphi[0] + phi[1] * pphi[1];
        let l = [pphi[0] / h, pphi[1] / h];
        st.theta[0] += l[0] * e;
        st.theta[1] += l[1] * e;
        // P ← (P − (PΦ)(PΦ)ᵀ / H) / λ: symmetric by construction.
        for i in 0..2 {
            for j in 0..2 {
                st.p[i][j] = (p[i][j] - pphi[i] * pphi[j] / h) / self.lambda;
            }
        }
        st.samples += 1;
        // A-posteriori error ε = y − Φᵀ Θ_new = λ E / H.
        let eps = self.lambda * e / h;
        st.sse = self.lambda * st.sse + eps * eps;
        st.weight = self.lambda * st.weight + 1.0;
        e
    }

    /// Frobenius norm of `P` (the stop rule's figure).
    pub fn covariance_norm(st: &Rls2State) -> Real {
        let p = &st.p;
        crate::math::sqrt(p[0][0] * p[0][0] + p[0][1] * p[0][1] + p[1][0] * p[1][0] + p[1][1] * p[1][1])
    }
}

/// `‖(1 − λ) R⁻¹‖_F`, the level the covariance settles at under forgetting for a stationary
/// regressor with second-moment matrix `r = E[Φ Φᵀ]` (positive definite). For `λ = 1` the floor
/// is 0: without forgetting the covariance keeps shrinking.
pub fn covariance_floor(lambda: Real, r: [[Real; 2]; 2]) -> Real {
    let det = r[0][0] * r[1][1] - r[0][1] * r[1][0];
    let s = (1.0 - lambda) / det;
    let inv = [[r[1][1] * s, -r[0][1] * s], [-r[1][0] * s, r[0][0] * s]];
    crate::math::sqrt(inv[0][0] * inv[0][0] + inv[0][1] * inv[0][1] + inv[1][0] * inv[1][0] + inv[1][1] * inv[1][1])
}

/// Which samples the dead-zone RLS learns from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gate {
    /// Split by the sign of `τ` only (seed 001 as written): biased by in-band samples.
    Literal,
    /// Learn only when `τ` is outside the current estimated band and `|q̇| ≥ min_speed` [rad/s].
    Gated {
        /// Minimum joint speed for the joint to count as responding \[rad/s\].
        min_speed: Real,
    },
    /// Learn only when the whole window lies beyond the direction's *evidence bound* and
    /// `|q̇| ≥ min_speed`. The evidence bound of the positive direction is the lowest window-top
    /// command `τ_max` of any window whose received torque was `y > y_floor` (a window with
    /// `y > 0` reaches beyond the band somewhere, so `h⁺ < τ_max`); the negative direction's is the
    /// lowest `−τ_min` of any window with `y < −y_floor`. `y_floor` is the caller's bound on the
    /// noise of `y` for that sample (see [`DeadZoneRls::update_window`]). Before the first proof
    /// a direction learns nothing. The bound only ever decreases, towards `h± + y_floor/m±`, and
    /// stays above the true offset as long as noise alone never pushes `|y|` past `y_floor`.
    Evidence {
        /// Minimum joint speed for the joint to count as responding \[rad/s\].
        min_speed: Real,
    },
}

/// The verdict on one direction of one dead zone ([`DeadZoneRls::verdicts`]).
///
/// Until issue 25 this was the stop rule's state (`converged` when `‖P‖_F` fell below the
/// threshold): a statement about the covariance's size alone, unscaled by the residuals and blind
/// to *which* combination of slope and offset the data pinned down, so that estimates 18 % off
/// read `converged`. The verdict is now the estimator's own confidence interval against a stated
/// relative bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DirectionStatus {
    /// The 95 % half-widths of both the slope and the offset are within the bound (relative to
    /// the estimates).
    Identified,
    /// No window (or fewer than 3) was learnt from: the estimate is the initial guess.
    NotExcited,
    /// The interval is too wide (or there is none) and the drive was at its limit in most
    /// windows beyond the band ([`Verdict::saturated_percent`] ≥ [`SATURATED_MAJORITY`]):
    /// those windows were excluded from, or carry one regressor value only into, the
    /// regression.
    Saturated,
    /// The interval is wider than the bound.
    IntervalTooWide,
    /// The estimated offset lies beyond the innermost command of a window learnt from
    /// ([`DeadZoneRlsState::edge`]): by the fit's own account it learnt from windows inside the
    /// band, where `y = 0` does not follow the linear branch, so the estimate is biased whatever
    /// its interval says (the literal split; the estimate-capped gate from a guess below the
    /// truth). The evidence gate admits only windows beyond a proven bound of the band.
    InsideBand,
}

impl DirectionStatus {
    /// Lower-case label (`identified`, `not excited`, `drive saturated`, `interval too wide`,
    /// `learnt inside its band`).
    pub fn label(self) -> &'static str {
        match self {
            Self::Identified => "identified",
            Self::NotExcited => "not excited",
            Self::Saturated => "drive saturated",
            Self::IntervalTooWide => "interval too wide",
            Self::InsideBand => "learnt inside its band",
        }
    }

    /// True for [`Identified`](Self::Identified).
    pub fn identified(self) -> bool {
        self == Self::Identified
    }
}

/// Share of a direction's windows beyond the band with the drive at its limit \[%\] from which a
/// direction that is not identified is reported [`DirectionStatus::Saturated`] rather than
/// [`DirectionStatus::IntervalTooWide`].
pub const SATURATED_MAJORITY: Real = 50.0;

/// Two-sided 95 % quantile of the normal distribution (the half-widths of
/// [`DeadZoneRls::confidence`]).
pub const Z95: Real = 1.96;

/// The verdict on one direction, with what it rests on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// Identified, or why not.
    pub status: DirectionStatus,
    /// The larger of the slope's and the offset's 95 % half-width relative to its estimate \[%\]
    /// (`None` with fewer than 3 windows learnt from).
    pub half_width_percent: Option<Real>,
    /// The bound the half-widths were held to \[%\].
    pub bound_percent: Real,
    /// Windows learnt from.
    pub samples: u64,
    /// Windows beyond the band with the drive at its limit (excluded from the regression when
    /// the estimator excludes them).
    pub saturated: u64,
    /// `100 · saturated / (saturated + windows learnt from)` \[%\] (0 when both are 0): the
    /// share of the direction's windows beyond the band in which the drive saturated.
    pub saturated_percent: Real,
    /// The estimated offset \[command unit\] and the innermost command learnt from
    /// ([`DeadZoneRlsState::edge`]).
    pub offset_and_edge: [Real; 2],
}

/// Sign-split RLS estimator of one actuator's linear dead zone (eqs. 7–15).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZoneRls {
    /// The RLS (same forgetting factor for both directions).
    pub rls: Rls2,
    /// Sample selection.
    pub gate: Gate,
    /// Initial guess `[m, m h]` for both directions. The gate uses the current estimate, so start
    /// from an over-estimate of the band (`h` above the true offsets): then no in-band sample is
    /// ever admitted, and the band estimate shrinks onto the truth.
    pub theta0: [Real; 2],
    /// Initial covariance `p0 · I`, > 0.
    pub p0: Real,
}

/// State of a [`DeadZoneRls`]: one RLS per direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZoneRlsState {
    /// Positive direction `Θ⁺ = [m⁺, m⁺h⁺]`.
    pub plus: Rls2State,
    /// Negative direction `Θ⁻ = [m⁻, m⁻h⁻]`.
    pub minus: Rls2State,
    /// Evidence bounds `[h⁺ bound, h⁻ bound]` of [`Gate::Evidence`] (`+∞` until the first proof;
    /// the other gates leave them at `+∞`).
    pub bound: [Real; 2],
    /// Windows the gate admitted `[positive, negative]` with the drive at its limit somewhere in
    /// the window ([`DeadZoneRls::update_window_drive`]; the other updates leave them at 0).
    pub saturated: [u64; 2],
    /// The innermost command of any window learnt from `[positive, negative]`: the lowest
    /// `τ_min` of the positive direction's windows, the lowest `−τ_max` of the negative's (`+∞`
    /// before the first). An estimated offset above it says that the fit learnt from windows
    /// inside its own band ([`DirectionStatus::InsideBand`]).
    pub edge: [Real; 2],
}

/// Slopes and offsets in the form of seed 001 eq. (4): `h⁺ ≥ 0`, `h⁻ ≥ 0` (band `[−h⁻, h⁺]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZoneEstimate {
    /// `m⁺`.
    pub slope_plus: Real,
    /// `h⁺`.
    pub offset_plus: Real,
    /// `m⁻`.
    pub slope_minus: Real,
    /// `h⁻`.
    pub offset_minus: Real,
}

impl DeadZoneRls {
    /// Checks `p0 > 0`, gate speed ≥ 0.
    pub fn validate(&self) -> Result<(), ParamError> {
        crate::error::positive("p0", self.p0, "> 0")?;
        match self.gate {
            Gate::Gated { min_speed } => {
                crate::error::non_negative("min_speed", min_speed, ">= 0 (rad/s)")?;
            }
            Gate::Evidence { min_speed } => {
                crate::error::non_negative("min_speed", min_speed, ">= 0 (rad/s)")?;
            }
            Gate::Literal => {}
        }
        Rls2::new(self.rls.lambda).map(|_| ())
    }

    /// Initial state.
    pub fn initial_state(&self) -> DeadZoneRlsState {
        DeadZoneRlsState {
            plus: Rls2::initial_state(self.theta0, self.p0),
            minus: Rls2::initial_state(self.theta0, self.p0),
            bound: [Real::INFINITY; 2],
            saturated: [0; 2],
            edge: [Real::INFINITY; 2],
        }
    }

    /// The verdict on each direction `[positive, negative]`: [`DirectionStatus::Identified`]
    /// when the 95 % half-widths of [`confidence`](Self::confidence) (the RLS covariance `P`
    /// scaled by the residual variance) of both the slope and the offset are within
    /// `bound_percent` of their estimates; otherwise not excited (fewer than 3 windows learnt
    /// from and none saturated), drive saturated (the interval too wide or missing and at least
    /// [`SATURATED_MAJORITY`] % of the direction's windows beyond the band at the drive's limit),
    /// or interval too wide; and, before all of these, `learnt inside its band` when the estimated
    /// offset lies beyond the innermost command of a window learnt from (a biased fit, whatever
    /// its interval: [`DirectionStatus::InsideBand`]).
    pub fn verdicts(st: &DeadZoneRlsState, bound_percent: Real) -> [Verdict; 2] {
        let c = Self::confidence(st);
        let e = Self::estimate(st);
        let one = |s: &Rls2State, sat: u64, hw: [Option<Real>; 2], est: [Real; 2], edge: Real| {
            let rel = |h: Option<Real>, x: Real| h.map(|h| if x != 0.0 { 100.0 * h / x.abs() } else { Real::INFINITY });
            let half_width_percent = match (rel(hw[0], est[0]), rel(hw[1], est[1])) {
                (Some(a), Some(b)) => Some(if a.is_nan() || b.is_nan() { Real::INFINITY } else { a.max(b) }),
                _ => None,
            };
            let total = sat + s.samples;
            let saturated_percent = if total > 0 { 100.0 * sat as Real / total as Real } else { 0.0 };
            let inside = s.samples > 0 && est[1] > edge;
            let status = match half_width_percent {
                _ if inside => DirectionStatus::InsideBand,
                Some(h) if h <= bound_percent => DirectionStatus::Identified,
                _ if sat > 0 && saturated_percent >= SATURATED_MAJORITY => DirectionStatus::Saturated,
                None => DirectionStatus::NotExcited,
                Some(_) => DirectionStatus::IntervalTooWide,
            };
            Verdict {
                status,
                half_width_percent,
                bound_percent,
                samples: s.samples,
                saturated: sat,
                saturated_percent,
                offset_and_edge: [est[1], edge],
            }
        };
        [
            one(&st.plus, st.saturated[0], [c[0], c[1]], [e.slope_plus, e.offset_plus], st.edge[0]),
            one(&st.minus, st.saturated[1], [c[2], c[3]], [e.slope_minus, e.offset_minus], st.edge[1]),
        ]
    }

    /// Current estimates.
    pub fn estimate(st: &DeadZoneRlsState) -> DeadZoneEstimate {
        let off = |t: [Real; 2]| if t[0] != 0.0 { t[1] / t[0] } else { 0.0 };
        DeadZoneEstimate {
            slope_plus: st.plus.theta[0],
            offset_plus: off(st.plus.theta),
            slope_minus: st.minus.theta[0],
            offset_minus: off(st.minus.theta),
        }
    }

    /// One sample: command `tau`, received torque `y` (eq. 8), joint speed `dq`. Returns whether
    /// the sample was learnt from. [`Gate::Evidence`] takes `y` as exact here (no noise floor:
    /// any `y ≠ 0` proves the command left the band); noisy data goes through
    /// [`update_window`](Self::update_window).
    #[inline]
    pub fn update(&self, st: &mut DeadZoneRlsState, tau: Real, y: Real, dq: Real) -> bool {
        let est = Self::estimate(st);
        let (plus, minus) = match self.gate {
            Gate::Literal => (tau > 0.0, tau < 0.0),
            Gate::Gated { min_speed } => {
                let moving = dq.abs() >= min_speed;
                (moving && tau > est.offset_plus.max(0.0), moving && tau < -est.offset_minus.max(0.0))
            }
            Gate::Evidence { min_speed } => Self::evidence(st, min_speed, 0.0, tau, tau, y, dq),
        };
        Self::learn(&self.rls, st, plus, minus, tau, tau, tau, y)
    }

    /// One time-aligned window (see [`crate::sensor::Differentiator::aligned`]): weighted command
    /// `tau` with the window's command range `[tau_min, tau_max]`, received torque `y`, speed
    /// `dq`. The gated rule learns only when the *whole* window lies outside the current estimated
    /// band on one side (so that `y` is linear in `τ̄`) and the joint moves; the literal rule splits
    /// by the sign of `τ̄` alone. The gate's band is the current estimate clamped to `[0, h₀]` (`h₀` the
    /// initial guess). The evidence rule admits the window when it lies wholly beyond the proven
    /// bound; `y_floor` ≥ 0 is the largest `|y|` that noise alone can produce for this sample (same
    /// units as `y`; the other gates ignore it). Returns whether the sample was learnt from.
    #[inline]
    pub fn update_window(
        &self,
        st: &mut DeadZoneRlsState,
        tau: Real,
        tau_min: Real,
        tau_max: Real,
        y: Real,
        y_floor: Real,
        dq: Real,
    ) -> bool {
        // No drive limit: only a window with an infinite command would count as saturated.
        self.update_window_drive(st, tau, tau_min, tau_max, y, y_floor, dq, Real::INFINITY, false)
    }

    /// [`update_window`](Self::update_window) for a drive with command limit `±limit`: a window
    /// the gate admits with a command at the limit (`tau_max ≥ limit` or `tau_min ≤ −limit`) is
    /// counted in [`DeadZoneRlsState::saturated`] and, when `exclude_saturated`, not learnt from.
    /// Such a window is linear in `τ̄` only if the drive's limit is a clean clamp of the command
    /// (the simulator's, not a real drive's current or voltage limit), and windows parked at the
    /// limit all carry the one regressor `[±limit, ∓1]`: they pin `m (limit − h)` and shrink
    /// `‖P‖_F` while leaving `m` and `h` apart to the few other windows. Returns whether the
    /// sample was learnt from.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn update_window_drive(
        &self,
        st: &mut DeadZoneRlsState,
        tau: Real,
        tau_min: Real,
        tau_max: Real,
        y: Real,
        y_floor: Real,
        dq: Real,
        limit: Real,
        exclude_saturated: bool,
    ) -> bool {
        // The band used by the gate stays within [0, initial guess] (see `admit`): an early wild
        // estimate can neither admit in-band samples nor lock the gate shut.
        let (plus, minus) = self.admit(st, tau, tau_min, tau_max, y_floor, y, dq);
        let saturated = tau_max >= limit || tau_min <= -limit;
        if (plus || minus) && saturated {
            st.saturated[if plus { 0 } else { 1 }] += 1;
            if exclude_saturated {
                return false;
            }
        }
        Self::learn(&self.rls, st, plus, minus, tau, tau_min, tau_max, y)
    }

    /// The gate of [`update_window`](Self::update_window): `(plus, minus)` (the evidence gate's
    /// bounds tightened first).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn admit(
        &self,
        st: &mut DeadZoneRlsState,
        tau: Real,
        tau_min: Real,
        tau_max: Real,
        y_floor: Real,
        y: Real,
        dq: Real,
    ) -> (bool, bool) {
        let est = Self::estimate(st);
        let cap = if self.theta0[0] != 0.0 { (self.theta0[1] / self.theta0[0]).max(0.0) } else { Real::INFINITY };
        let band = |h: Real| if h.is_finite() { h.clamp(0.0, cap) } else { cap };
        match self.gate {
            Gate::Literal => (tau > 0.0, tau < 0.0),
            Gate::Gated { min_speed } => {
                let moving = dq.abs() >= min_speed;
                (moving && tau_min > band(est.offset_plus), moving && tau_max < -band(est.offset_minus))
            }
            Gate::Evidence { min_speed } => Self::evidence(st, min_speed, y_floor, tau_min, tau_max, y, dq),
        }
    }

    /// The RLS update of the direction admitted, and its [`DeadZoneRlsState::edge`].
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn learn(
        rls: &Rls2,
        st: &mut DeadZoneRlsState,
        plus: bool,
        minus: bool,
        tau: Real,
        tau_min: Real,
        tau_max: Real,
        y: Real,
    ) -> bool {
        if plus {
            rls.update(&mut st.plus, [tau, -1.0], y);
            st.edge[0] = st.edge[0].min(tau_min);
        } else if minus {
            rls.update(&mut st.minus, [tau, 1.0], y);
            st.edge[1] = st.edge[1].min(-tau_max);
        }
        plus || minus
    }

    /// [`Gate::Evidence`]: tightens the bounds with this window's proof, then admits the window
    /// when it lies wholly beyond the bound (`τ_min > bound⁺` or `τ_max < −bound⁻`) and the joint
    /// moves. Returns `(plus, minus)`.
    #[inline]
    fn evidence(
        st: &mut DeadZoneRlsState,
        min_speed: Real,
        y_floor: Real,
        tau_min: Real,
        tau_max: Real,
        y: Real,
        dq: Real,
    ) -> (bool, bool) {
        if y > y_floor && tau_max > 0.0 {
            st.bound[0] = st.bound[0].min(tau_max);
        } else if y < -y_floor && tau_min < 0.0 {
            st.bound[1] = st.bound[1].min(-tau_min);
        }
        let moving = dq.abs() >= min_speed;
        (moving && tau_min > st.bound[0], moving && tau_max < -st.bound[1])
    }

    /// Stop rule of Fig. 3: both directions' `‖P‖_F` below `threshold` (a direction never learnt
    /// from keeps `P = p0 I` and never passes). Choose `threshold` above [`covariance_floor`].
    pub fn converged(st: &DeadZoneRlsState, threshold: Real) -> bool {
        Rls2::covariance_norm(&st.plus) < threshold && Rls2::covariance_norm(&st.minus) < threshold
    }

    /// Covariance-based 95 % half-widths `[m⁺, h⁺, m⁻, h⁻]` of the estimates, the interval the
    /// verdicts ([`verdicts`](Self::verdicts)) are built on. Per direction, with `Θ = [m, m h]`:
    ///
    /// ```text
    /// Cov(Θ̂) ≈ σ̂² P,   σ̂² = Σ λ^(k−i) ε_i² / (Σ λ^(k−i) − 2)
    /// half-width(m) = 1.96 √(σ̂² P₁₁)
    /// half-width(h) = 1.96 √(σ̂² (P₂₂ − 2 h P₁₂ + h² P₁₁)) / |m|      (h = Θ₂/Θ₁, delta method)
    /// ```
    ///
    /// `P` is the RLS matrix, `(p0⁻¹ I + Σ λ^(k−i) Φ_i Φ_iᵀ)⁻¹`, and `ε_i` the a-posteriori errors
    /// ([`Rls2State::sse`], [`Rls2State::weight`]; two parameters, hence `− 2`). This is the
    /// least-squares covariance `σ² (Σ Φ Φᵀ)⁻¹` for `y = Φᵀ Θ + e` with white `e` of variance
    /// `σ²` (Åström & Wittenmark, *Adaptive Control*, 2nd ed., 1995, §2.2: the covariance of
    /// the least-squares estimate and its recursive computation with `P`; Ljung, *System
    /// Identification: Theory for the User*, 2nd ed., 1999, ch. 9 for the covariance of the
    /// estimate and §11.2 for the recursive algorithm), with the prior `p0` negligible once data
    /// dominate. It is
    /// only as honest as its assumptions: windows that overlap correlate the errors of
    /// neighbouring samples, and a biased regressor (in-band samples of the literal split) is no
    /// variance at all — the grid of `crates/dzlab-sim/tests/teleop_verdicts.rs` measures how
    /// the bound holds on study B's rig. `None` per direction with fewer than 3 samples.
    pub fn confidence(st: &DeadZoneRlsState) -> [Option<Real>; 4] {
        let one = |s: &Rls2State| -> (Option<Real>, Option<Real>) {
            if s.samples < 3 || s.weight <= 2.0 {
                return (None, None);
            }
            let var = s.sse / (s.weight - 2.0);
            let m = s.theta[0];
            let h = if m != 0.0 { s.theta[1] / m } else { 0.0 };
            let vm = var * s.p[0][0];
            let vh = var * (s.p[1][1] - 2.0 * h * s.p[0][1] + h * h * s.p[0][0]) / (m * m);
            (Some(Z95 * crate::math::sqrt(vm.max(0.0))), Some(Z95 * crate::math::sqrt(vh.max(0.0))))
        };
        let (a, b) = one(&st.plus);
        let (c, d) = one(&st.minus);
        [a, b, c, d]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuator::DeadZone;

    /// The dead-zone estimator with `gate`, without forgetting (λ = 1).
    fn without_forgetting(gate: Gate, theta0: [Real; 2], p0: Real) -> DeadZoneRls {
        DeadZoneRls { rls: Rls2::new(1.0).unwrap(), gate, theta0, p0 }
    }

    /// RLS recovers exact synthetic data of a line.
    #[test]
    fn recovers_exact_parameters() {
        let rls = Rls2::new(1.0).unwrap();
        let mut st = Rls2::initial_state([0.0, 0.0], 1e6);
        for k in 0..200 {
            let tau = 20.0 + (k as Real * 0.37).sin() * 10.0;
            rls.update(&mut st, [tau, -1.0], 0.84 * tau - 0.84 * 13.8);
        }
        assert!((st.theta[0] - 0.84).abs() < 1e-6, "{:?}", st.theta);
        assert!((st.theta[1] / st.theta[0] - 13.8).abs() < 1e-5);
        assert!(st.p[0][1] == st.p[1][0]);
    }

    /// Table 1-like dead zone: the gated estimator recovers both directions exactly, the literal
    /// split is biased by in-band samples.
    #[test]
    fn gated_is_exact_literal_is_biased() {
        let truth = DeadZone::linear(13.8, -15.25, 0.84, 0.81).unwrap();
        let mk = |gate| DeadZoneRls { rls: Rls2::new(0.999).unwrap(), gate, theta0: [1.0, 30.0], p0: 1e3 };
        let (g, l) = (mk(Gate::Gated { min_speed: 0.0 }), mk(Gate::Literal));
        let (mut sg, mut sl) = (g.initial_state(), l.initial_state());
        for k in 0..5000 {
            let tau = 40.0 * (k as Real * 0.01).sin();
            let y = truth.apply(tau);
            g.update(&mut sg, tau, y, 1.0);
            l.update(&mut sl, tau, y, 1.0);
        }
        let eg = DeadZoneRls::estimate(&sg);
        assert!((eg.slope_plus - 0.84).abs() < 1e-3 && (eg.offset_plus - 13.8).abs() < 1e-2, "{eg:?}");
        assert!((eg.slope_minus - 0.81).abs() < 1e-3 && (eg.offset_minus - 15.25).abs() < 1e-2, "{eg:?}");
        let el = DeadZoneRls::estimate(&sl);
        assert!((el.offset_plus - 13.8).abs() > 0.5, "literal split should be biased: {el:?}");
        // Its verdict says so, whatever its interval: the fit learnt from windows inside its band.
        let v = DeadZoneRls::verdicts(&sl, 2.0);
        assert_eq!(v.map(|v| v.status), [DirectionStatus::InsideBand; 2], "{v:?}");
        assert!(v[0].offset_and_edge[0] > v[0].offset_and_edge[1]);
    }

    /// The windowed update on exact synthetic windows recovers both directions; a window that
    /// straddles the band edge is never admitted by the gate.
    #[test]
    fn windowed_gate_recovers_exact_synthetic_data() {
        let truth = DeadZone::linear(13.1, -5.7, 0.81, 0.601).unwrap();
        let est = without_forgetting(Gate::Gated { min_speed: 0.1 }, [1.0, 25.0], 1e6);
        let mut st = est.initial_state();
        for k in 0..4000 {
            let c = 45.0 * (k as Real * 0.013).sin();
            let (lo, hi) = (c - 2.0, c + 2.0);
            // y of a window wholly on one branch is the branch at the mean command; a window
            // reaching more than its half-width into the band would give garbage.
            let y = if lo > 13.1 - 2.0 || hi < -5.7 + 2.0 { truth.apply(c) } else { 1e3 };
            est.update_window(&mut st, c, lo, hi, y, 0.0, 1.0);
            // Not moving: never learnt from.
            assert!(!est.update_window(&mut st, 30.0, 29.0, 31.0, 1e3, 0.0, 0.0));
        }
        let e = DeadZoneRls::estimate(&st);
        assert!((e.slope_plus - 0.81).abs() < 1e-6 && (e.offset_plus - 13.1).abs() < 1e-5, "{e:?}");
        assert!((e.slope_minus - 0.601).abs() < 1e-6 && (e.offset_minus - 5.7).abs() < 1e-5, "{e:?}");
        assert!(DeadZoneRls::converged(&st, 0.05));
        let c = DeadZoneRls::confidence(&st);
        assert!(c.iter().all(|x| x.is_some_and(|v| v < 1e-4)), "{c:?}");
    }

    /// The evidence gate recovers an asymmetric dead zone from an initial guess below and far
    /// above the truth alike; noise under `y_floor` inside the band never opens the gate there.
    #[test]
    fn evidence_gate_does_not_depend_on_the_guess() {
        let truth = DeadZone::linear(31.0, -3.5, 1.45, 0.62).unwrap();
        for theta0 in [[1.0, 0.0], [2.9, 2.9 * 62.0], [0.0, 0.0]] {
            // p0 large: the prior's pull towards θ₀ (weight 1/p0) is negligible, so any error left
            // would be the gate's.
            let est = without_forgetting(Gate::Evidence { min_speed: 0.1 }, theta0, 1e9);
            let mut st = est.initial_state();
            for k in 0..6000 {
                let c = 45.0 * (k as Real * 0.011).sin();
                let (lo, hi) = (c - 1.5, c + 1.5);
                // In-band noise of ±0.4 (below the floor of 0.5); out of band the exact branch
                // at the mean command (windows straddling an edge get an in-between value).
                let wobble = 0.4 * (k as Real * 1.7).sin();
                let y = if lo > 31.0 || hi < -3.5 {
                    truth.apply(c)
                } else if hi > 31.0 || lo < -3.5 {
                    0.5 * truth.apply(if c > 0.0 { hi } else { lo })
                } else {
                    wobble
                };
                est.update_window(&mut st, c, lo, hi, y, 0.5, 1.0);
            }
            let e = DeadZoneRls::estimate(&st);
            assert!((e.slope_plus - 1.45).abs() < 1e-6 && (e.offset_plus - 31.0).abs() < 1e-5, "{theta0:?} {e:?}");
            assert!((e.slope_minus - 0.62).abs() < 1e-6 && (e.offset_minus - 3.5).abs() < 1e-5, "{theta0:?} {e:?}");
            assert!(
                st.bound[0] > 31.0 && st.bound[0] < 33.0 && st.bound[1] > 3.5 && st.bound[1] < 6.0,
                "{:?}",
                st.bound
            );
            assert_eq!(DeadZoneRls::verdicts(&st, 2.0).map(|v| v.status), [DirectionStatus::Identified; 2]);
        }
        // Never driven past the band: nothing learnt, reported not excited.
        let est = without_forgetting(Gate::Evidence { min_speed: 0.0 }, [1.0, 0.0], 1e3);
        let mut st = est.initial_state();
        for k in 0..1000 {
            let c = 20.0 * (k as Real * 0.01).sin();
            assert!(!est.update_window(&mut st, c, c - 1.0, c + 1.0, 0.3, 0.5, 1.0));
        }
        assert_eq!(DeadZoneRls::verdicts(&st, 2.0).map(|v| v.status), [DirectionStatus::NotExcited; 2]);
    }

    #[test]
    fn covariance_settles_at_the_forgetting_floor() {
        let lambda = 0.99;
        let rls = Rls2::new(lambda).unwrap();
        let mut st = Rls2::initial_state([0.0, 0.0], 1e3);
        // Alternating regressors [2, −1] and [3, −1]: R = [[6.5, −2.5], [−2.5, 1]].
        for k in 0..20000 {
            let tau = if k % 2 == 0 { 2.0 } else { 3.0 };
            rls.update(&mut st, [tau, -1.0], tau);
        }
        let floor = covariance_floor(lambda, [[6.5, -2.5], [-2.5, 1.0]]);
        let n = Rls2::covariance_norm(&st);
        assert!((n / floor - 1.0).abs() < 0.05, "norm {n} floor {floor}");
        assert!(Rls2::new(0.0).is_err() && Rls2::new(1.1).is_err());
    }
}
