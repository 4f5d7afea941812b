//! # Master–slave synchronisation: PD excitation, passivity-based SMC, inverse dead zone
//!
//! Seed 001 (Jung & Jeon 2022), Sections III–IV. Two identical arms
//! `M_i(q_i) q̈_i + C_i q̇_i = DZ_i(τ_i) + T_i` (eqs. 1–2; `T_m = T_h` the operator, `T_s = T_E`
//! the environment).
//!
//! - **Drive** ([`Drive`]): the controllers compute joint torques \[N·m\]; the motor driver takes
//!   a command `u` in its own unit (percent of full PWM in seed 001: its offsets 13–15 are percent
//!   of drive) with `u = τ / gain`, clamped to `±limit`; the joint receives `gain · DZ(u)`.
//! - **Stage 1** ([`ExcitationPd`], eq. 16): `τ = M q̈_d + C q̇ − C_D (q̇ − q̇_d) − K_p (q − q_d)`.
//! - **Stage 2** ([`PassivitySmc`]): `τ_i = τ_{i.1} + τ_{i.2}` (17–18) with the acceleration
//!   feedback `τ_{i.2} = (M_i(q_i) − M_{i.c}) q̈_i + C_i q̇_i` (19–20, [`acceleration_feedback`]),
//!   leaving `M_{i.c} q̈_i = τ_{i.1} + T_i` (21–22). In the locked coordinate
//!   `q_L = (q_m + q_s)/2` and the shape coordinate `q_S = q_m − q_s` (23–28):
//!
//!   ```text
//!   τ_L = −α_L q̇_L + T_{L.A}                                          (29)
//!   τ_S = −α_S [n q̇_S + n α_S q_S + α_S² ∫q_S] + T_{S.A}              (30)
//!   T_A = −γ G/‖G‖ if ‖G‖ > ε,  −γ G/ε otherwise (boundary layer)     (31–32)
//!   G_L = q̇_L,   G_S = q̇_S + (n − 1) α_S q_S + α_S² ∫q_S               (33–34)
//!   ```
//!   so that `Ġ = −α G + T_A + τ_E` (35–36). Back to the arms by (45):
//!   `τ_{m.1} = M_{m.c} (τ_L + τ_S/2)`, `τ_{s.1} = M_{s.c} (τ_L − τ_S/2)`.
//! - **Inverse dead zone** (47–49, eq. 5): `u = IDZ(τ / gain)` with the stage-1 estimates
//!   ([`Drive::command`]).
//! - **Sensor-less interaction torques** (50–51, [`interaction_torque`]):
//!   `T̂ = row_j(M q̈ + C q̇) − gain · DẐ_j(u_j)`.
//!
//! SPEC typo fixes: (45)–(46) print `M_{m.s}` where `M_{s.c}` is meant; (41) writes `τ_{shape.E}`
//! where `τ_{Lock.E}` is meant (the proof, not the law). Gains are diagonal and stored as vectors.
//!
//! **Delay.** Each side evaluates the law with its own current state and the other side's state
//! as received over the channel ([`PassivitySmc::side_update`]); each keeps its own `∫ q_S`. With
//! no delay the two sides together compute exactly the centralised law above.
//!
//! **Stability of (19).** The acceleration feedback uses a *measured* `q̈` from a previous sample;
//! the loop `q̈_k = (I − M⁻¹ M_c) q̈_{k−1} + …` is stable only when the eigenvalues of
//! `M(q)⁻¹ M_c` lie in `(0, 2)` for every pose ([`check_mc`]).
use crate::Real;

use crate::actuator::DeadZone;
use crate::dynamics::Manipulator;
use crate::math::sqrt;
use crate::{Matrix, ParamError, Vector};

/// Motor driver: command unit, gain to torque and command limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// Torque per command unit at the joint (gearbox included) \[N·m/unit\], > 0.
    pub gain: Real,
    /// Command limit `±limit` \[unit\] (100 for percent of PWM), > 0.
    pub limit: Real,
}

impl Drive {
    /// Validated constructor.
    pub fn new(gain: Real, limit: Real) -> Result<Self, ParamError> {
        crate::error::positive("gain", gain, "> 0 (N m per command unit)")?;
        crate::error::positive("limit", limit, "> 0 (command unit)")?;
        Ok(Self { gain, limit })
    }

    /// Command for a desired joint torque `tau` \[N·m\], through the inverse dead zone `idz` when
    /// given (eq. 47), clamped to `±limit`.
    #[inline]
    pub fn command(&self, tau: Real, idz: Option<&DeadZone>) -> Real {
        let v = tau / self.gain;
        let u = match idz {
            Some(d) => d.inverse(v),
            None => v,
        };
        u.clamp(-self.limit, self.limit)
    }

    /// Torque the joint receives for command `u` through the dead zone `dz` \[N·m\].
    #[inline]
    pub fn torque(&self, dz: &DeadZone, u: Real) -> Real {
        self.gain * dz.apply(u.clamp(-self.limit, self.limit))
    }
}

/// Seed 001 eq. (16): PD-based excitation with model feed-forward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExcitationPd<const N: usize> {
    /// `K_p` (diagonal) \[N·m/rad\], > 0.
    pub kp: Vector<N>,
    /// `C_D` (diagonal) \[N·m·s/rad\], > 0.
    pub cd: Vector<N>,
}

impl<const N: usize> ExcitationPd<N> {
    /// Desired torque \[N·m\] for state `(q, q̇)` and reference `(q_d, q̇_d, q̈_d)`.
    #[inline]
    pub fn torque<M: Manipulator<N>>(
        &self,
        model: &M,
        q: &Vector<N>,
        dq: &Vector<N>,
        qd: &Vector<N>,
        dqd: &Vector<N>,
        ddqd: &Vector<N>,
    ) -> Vector<N> {
        let t = model.terms(q, dq);
        t.mass * ddqd + t.coriolis * dq - self.cd.component_mul(&(dq - dqd)) - self.kp.component_mul(&(q - qd))
    }
}

/// `τ_{i.2} = (M(q) − M_c) q̈ + C(q, q̇) q̇` (eqs. 19–20) with the measured `q̈`.
#[inline]
pub fn acceleration_feedback<const N: usize, M: Manipulator<N>>(
    model: &M,
    mc: &Vector<N>,
    q: &Vector<N>,
    dq: &Vector<N>,
    ddq: &Vector<N>,
) -> Vector<N> {
    let t = model.terms(q, dq);
    (t.mass - Matrix::<N>::from_diagonal(mc)) * ddq + t.coriolis * dq
}

/// Sensor-less interaction torque on joint `j` (0-based), eqs. (50–51):
/// `row_j(M q̈ + C q̇) − applied`, with `applied = gain · DẐ_j(u_j)` the torque the model says the
/// drive delivered.
#[inline]
pub fn interaction_torque<const N: usize, M: Manipulator<N>>(
    model: &M,
    q: &Vector<N>,
    dq: &Vector<N>,
    ddq: &Vector<N>,
    j: usize,
    applied: Real,
) -> Real {
    let t = model.terms(q, dq);
    (t.mass * ddq + t.coriolis * dq)[j] - applied
}

/// Eigenvalues (real, ascending) of `M(q)⁻¹ diag(mc)` over `q2 ∈ [0, 2π)` (720 poses, `q1 = 0`;
/// the 2-link inertia depends on `q2` only): `(smallest, largest)`.
pub fn mc_eigen_range<M: Manipulator<2>>(model: &M, mc: &Vector<2>) -> (Real, Real) {
    let (mut lo, mut hi) = (Real::INFINITY, Real::NEG_INFINITY);
    for i in 0..720 {
        let q2 = i as Real * crate::math::consts::TAU / 720.0;
        let m = model.mass_matrix(&Vector::<2>::new(0.0, q2));
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        // A = M⁻¹ Mc: tr and det in closed form.
        let inv = [[m[(1, 1)] / det, -m[(0, 1)] / det], [-m[(1, 0)] / det, m[(0, 0)] / det]];
        let a = [[inv[0][0] * mc[0], inv[0][1] * mc[1]], [inv[1][0] * mc[0], inv[1][1] * mc[1]]];
        let tr = a[0][0] + a[1][1];
        let dt = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let disc = sqrt((tr * tr / 4.0 - dt).max(0.0));
        lo = lo.min(tr / 2.0 - disc);
        hi = hi.max(tr / 2.0 + disc);
    }
    (lo, hi)
}

/// The stability limit of the eigenvalues of `M(q)⁻¹ M_c` under the acceleration feedback (19)
/// with a one-sample-old `q̈`: the loop `q̈_k = (I − M⁻¹ M_c) q̈_{k−1} + …` needs them in `(0, 2)`.
/// A scenario may demand a smaller bound (a margin).
pub const MC_STABILITY_LIMIT: Real = 2.0;

/// Rejects an `M_c` for which the acceleration feedback (19) is unstable: every eigenvalue of
/// `M(q)⁻¹ M_c` must lie in `(0, 2)`. `field` names the matrix in the error.
pub fn check_mc<M: Manipulator<2>>(model: &M, mc: &Vector<2>, field: &'static str) -> Result<(), ParamError> {
    for &x in mc.iter() {
        crate::error::positive(field, x, "> 0 (diagonal, kg m^2)")?;
    }
    let (lo, hi) = mc_eigen_range(model, mc);
    if lo.is_nan() || lo <= 0.0 {
        return Err(ParamError::new(field, lo, "eigenvalues of M(q)^-1 M_c in (0, 2) for all poses (eq. 19 stable)"));
    }
    if hi.is_nan() || hi >= 2.0 {
        return Err(ParamError::new(
            field,
            hi,
            "eigenvalues of M(q)^-1 M_c in (0, 2) for all poses (eq. 19 stable); reduce M_c",
        ));
    }
    Ok(())
}

/// Which arm a side is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The operator's arm.
    Master,
    /// The remote arm.
    Slave,
}

/// Passivity-based SMC in locked/shape coordinates (eqs. 23–46).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassivitySmc<const N: usize> {
    /// `α_Lock` (diagonal) \[1/s\], > 0.
    pub alpha_lock: Vector<N>,
    /// `α_shape` (diagonal) \[1/s\], > 0.
    pub alpha_shape: Vector<N>,
    /// `n` > 1 (so that `G_S` contains `q_S`); `n = 3` puts the three shape poles at `−α_S`.
    pub n: Real,
    /// `γ_L` \[rad/s²\] ≥ 0.
    pub gamma_lock: Real,
    /// `γ_S` \[rad/s²\] ≥ 0.
    pub gamma_shape: Real,
    /// Boundary layer `ε_L` \[rad/s\] > 0.
    pub eps_lock: Real,
    /// Boundary layer `ε_S` \[rad/s\] > 0.
    pub eps_shape: Real,
    /// `M_{m.c}` (diagonal) \[kg·m²\], > 0.
    pub mc_master: Vector<N>,
    /// `M_{s.c}` (diagonal) \[kg·m²\], > 0.
    pub mc_slave: Vector<N>,
    /// Sample period `T` \[s\] of the `∫ q_S` (rectangle rule).
    pub period: Real,
}

/// One side's memory: its own `∫ q_S dt` \[rad·s\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideState<const N: usize> {
    /// `∫ q_S dt` as seen by this side.
    pub integral: Vector<N>,
}

/// What a side computed at one sample (for traces).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideOutput<const N: usize> {
    /// `τ_{i.1}` of this side \[N·m\].
    pub tau1: Vector<N>,
    /// `τ_Lock` \[rad/s²\].
    pub tau_lock: Vector<N>,
    /// `τ_shape` \[rad/s²\].
    pub tau_shape: Vector<N>,
    /// `G_Lock` \[rad/s\].
    pub g_lock: Vector<N>,
    /// `G_shape` \[rad/s\].
    pub g_shape: Vector<N>,
}

/// `−γ G/‖G‖` outside the layer `‖G‖ > ε`, `−γ G/ε` inside (eqs. 31–32).
#[inline]
pub fn boundary_layer<const N: usize>(gamma: Real, eps: Real, g: &Vector<N>) -> Vector<N> {
    let norm = g.norm();
    if norm > eps { g * (-gamma / norm) } else { g * (-gamma / eps) }
}

impl<const N: usize> PassivitySmc<N> {
    /// Checks signs and ranges (not `M_c` against the arm: see [`check_mc`]).
    pub fn validate(&self) -> Result<(), ParamError> {
        for &a in self.alpha_lock.iter() {
            crate::error::positive("alpha_lock", a, "> 0 (1/s)")?;
        }
        for &a in self.alpha_shape.iter() {
            crate::error::positive("alpha_shape", a, "> 0 (1/s)")?;
        }
        if !(self.n.is_finite() && self.n > 1.0) {
            return Err(ParamError::new("n", self.n, "> 1"));
        }
        crate::error::non_negative("gamma_lock", self.gamma_lock, ">= 0 (rad/s^2)")?;
        crate::error::non_negative("gamma_shape", self.gamma_shape, ">= 0 (rad/s^2)")?;
        crate::error::positive("eps_lock", self.eps_lock, "> 0 (rad/s)")?;
        crate::error::positive("eps_shape", self.eps_shape, "> 0 (rad/s)")?;
        for &m in self.mc_master.iter() {
            crate::error::positive("mc_master", m, "> 0 (kg m^2)")?;
        }
        for &m in self.mc_slave.iter() {
            crate::error::positive("mc_slave", m, "> 0 (kg m^2)")?;
        }
        crate::error::positive("period", self.period, "> 0 (s)")
    }

    /// State at `t = 0`.
    pub fn initial_state(&self) -> SideState<N> {
        SideState { integral: Vector::zeros() }
    }

    /// Eq. (29) and the surface (33): `(τ_Lock, G_Lock)`.
    #[inline]
    pub fn lock_law(&self, dq_lock: &Vector<N>) -> (Vector<N>, Vector<N>) {
        let g = *dq_lock;
        (-self.alpha_lock.component_mul(dq_lock) + boundary_layer(self.gamma_lock, self.eps_lock, &g), g)
    }

    /// Eq. (30) and the surface (34): `(τ_shape, G_shape)` for `q_S`, `q̇_S`, `∫ q_S`.
    #[inline]
    pub fn shape_law(&self, q_s: &Vector<N>, dq_s: &Vector<N>, int_s: &Vector<N>) -> (Vector<N>, Vector<N>) {
        let a = &self.alpha_shape;
        let a2 = a.component_mul(a);
        let g = dq_s + a.component_mul(q_s) * (self.n - 1.0) + a2.component_mul(int_s);
        let inner = dq_s * self.n + a.component_mul(q_s) * self.n + a2.component_mul(int_s);
        (-a.component_mul(&inner) + boundary_layer(self.gamma_shape, self.eps_shape, &g), g)
    }

    /// Eq. (45) with the SPEC fix: `(τ_{m.1}, τ_{s.1})` from `(τ_Lock, τ_shape)`.
    #[inline]
    pub fn to_arms(&self, tau_lock: &Vector<N>, tau_shape: &Vector<N>) -> (Vector<N>, Vector<N>) {
        (
            self.mc_master.component_mul(&(tau_lock + tau_shape * 0.5)),
            self.mc_slave.component_mul(&(tau_lock - tau_shape * 0.5)),
        )
    }

    /// Eqs. (24), (27): `(τ_Lock, τ_shape)` from `(τ_{m.1}, τ_{s.1})`.
    #[inline]
    pub fn to_lock_shape(&self, tau_m1: &Vector<N>, tau_s1: &Vector<N>) -> (Vector<N>, Vector<N>) {
        let am = tau_m1.component_div(&self.mc_master);
        let as_ = tau_s1.component_div(&self.mc_slave);
        ((am + as_) * 0.5, am - as_)
    }

    /// One side's `τ_{i.1}` from its own current `(q, q̇)` and the other side's as received.
    /// Advances this side's `∫ q_S` by one period (rectangle rule, including the current `q_S`).
    #[inline]
    pub fn side_update(
        &self,
        side: Side,
        st: &mut SideState<N>,
        own_q: &Vector<N>,
        own_dq: &Vector<N>,
        other_q: &Vector<N>,
        other_dq: &Vector<N>,
    ) -> SideOutput<N> {
        let ((qm, dqm), (qs, dqs)) = match side {
            Side::Master => ((own_q, own_dq), (other_q, other_dq)),
            Side::Slave => ((other_q, other_dq), (own_q, own_dq)),
        };
        let q_s = qm - qs;
        let dq_s = dqm - dqs;
        let dq_l = (dqm + dqs) * 0.5;
        st.integral += q_s * self.period;
        let (tau_lock, g_lock) = self.lock_law(&dq_l);
        let (tau_shape, g_shape) = self.shape_law(&q_s, &dq_s, &st.integral);
        let (tm, ts) = self.to_arms(&tau_lock, &tau_shape);
        let tau1 = match side {
            Side::Master => tm,
            Side::Slave => ts,
        };
        SideOutput { tau1, tau_lock, tau_shape, g_lock, g_shape }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::{G1Form, TwoLinkArm};

    fn smc() -> PassivitySmc<2> {
        PassivitySmc {
            alpha_lock: Vector::<2>::new(2.0, 3.0),
            alpha_shape: Vector::<2>::new(12.0, 15.0),
            n: 3.0,
            gamma_lock: 0.7,
            gamma_shape: 4.0,
            eps_lock: 0.5,
            eps_shape: 0.3,
            mc_master: Vector::<2>::new(0.05, 0.01),
            mc_slave: Vector::<2>::new(0.04, 0.012),
            period: 0.005,
        }
    }

    /// Eq. (45) inverts (24)/(27) exactly, both ways.
    #[test]
    fn lock_shape_transform_inverts_exactly() {
        let c = smc();
        let (tl, ts) = (Vector::<2>::new(1.3, -0.7), Vector::<2>::new(-2.1, 0.4));
        let (tm, tsl) = c.to_arms(&tl, &ts);
        let (bl, bs) = c.to_lock_shape(&tm, &tsl);
        assert!((bl - tl).amax() < 1e-14 && (bs - ts).amax() < 1e-14);
        let (m1, s1) = (Vector::<2>::new(0.02, -0.03), Vector::<2>::new(0.5, 0.1));
        let (l, s) = c.to_lock_shape(&m1, &s1);
        let (bm, bsl) = c.to_arms(&l, &s);
        assert!((bm - m1).amax() < 1e-16 && (bsl - s1).amax() < 1e-16);
    }

    /// With `q̈_S = τ_shape + τ_{S.E}` (26), the surface obeys `Ġ_S = −α_S G_S + T_{S.A} + τ_{S.E}`
    /// (36); likewise (35) for the lock. Checked in and outside the boundary layer.
    #[test]
    fn closed_loop_36_holds() {
        let c = smc();
        for (q, dq, int) in [
            (Vector::<2>::new(0.01, -0.02), Vector::<2>::new(0.003, 0.001), Vector::<2>::new(1e-4, 2e-4)),
            (Vector::<2>::new(0.3, -0.5), Vector::<2>::new(2.0, -1.0), Vector::<2>::new(0.05, -0.02)),
        ] {
            let tau_e = Vector::<2>::new(0.8, -1.7);
            let (tau_s, g) = c.shape_law(&q, &dq, &int);
            let ddq = tau_s + tau_e;
            let a = c.alpha_shape;
            // Ġ = q̈ + (n−1) α q̇ + α² q.
            let g_dot = ddq + a.component_mul(&dq) * (c.n - 1.0) + a.component_mul(&a).component_mul(&q);
            let rhs = -a.component_mul(&g) + boundary_layer(c.gamma_shape, c.eps_shape, &g) + tau_e;
            assert!((g_dot - rhs).amax() < 1e-12, "{g_dot} vs {rhs}");
            let (tau_l, gl) = c.lock_law(&dq);
            let rhs_l = -c.alpha_lock.component_mul(&gl) + boundary_layer(c.gamma_lock, c.eps_lock, &gl) + tau_e;
            assert!(((tau_l + tau_e) - rhs_l).amax() < 1e-12);
        }
    }

    /// With no delay, the two sides' `τ_{i.1}` equal the centralised law mapped by (45).
    #[test]
    fn sides_without_delay_equal_the_centralised_law() {
        let c = smc();
        let (qm, dqm, qs, dqs) = (
            Vector::<2>::new(0.4, 1.0),
            Vector::<2>::new(0.2, -0.3),
            Vector::<2>::new(0.35, 1.1),
            Vector::<2>::new(0.1, 0.0),
        );
        let (mut a, mut b) = (c.initial_state(), c.initial_state());
        let m = c.side_update(Side::Master, &mut a, &qm, &dqm, &qs, &dqs);
        let s = c.side_update(Side::Slave, &mut b, &qs, &dqs, &qm, &dqm);
        let (tl, _) = c.lock_law(&((dqm + dqs) * 0.5));
        let (ts, _) = c.shape_law(&(qm - qs), &(dqm - dqs), &((qm - qs) * c.period));
        let (tm, tsl) = c.to_arms(&tl, &ts);
        assert!((m.tau1 - tm).amax() < 1e-15 && (s.tau1 - tsl).amax() < 1e-15);
    }

    #[test]
    fn mc_validation() {
        let arm = TwoLinkArm::new(0.6, 0.25, 0.25, 0.2, 0.0, G1Form::Standard).unwrap();
        // Small diagonal M_c: stable.
        assert!(check_mc(&arm, &Vector::<2>::new(0.03, 0.004), "mc_master").is_ok());
        // Too large: some eigenvalue of M⁻¹ M_c above 2.
        let e = check_mc(&arm, &Vector::<2>::new(0.5, 0.05), "mc_master").unwrap_err();
        assert_eq!(e.field, "mc_master");
        assert!(e.value >= 2.0, "{e}");
        assert!(check_mc(&arm, &Vector::<2>::new(-0.1, 0.01), "mc_slave").is_err());
    }

    /// Inverse dead zone through the drive: DZ(IDZ(v)) = v off zero, and the clamp.
    #[test]
    fn drive_idz_is_identity_off_zero() {
        let dz = DeadZone::linear(13.8, -15.25, 0.841, 0.842).unwrap();
        let d = Drive::new(0.015, 100.0).unwrap();
        for tau in [-0.9, -0.3, -1e-3, 1e-3, 0.2, 0.8] {
            let u = d.command(tau, Some(&dz));
            assert!((d.torque(&dz, u) - tau).abs() < 1e-12, "tau {tau}");
        }
        assert_eq!(d.command(0.0, Some(&dz)), 0.0);
        assert_eq!(d.command(10.0, None), 100.0);
    }

    #[test]
    fn interaction_torque_recovers_the_external_torque() {
        let arm = TwoLinkArm::new(0.6, 0.25, 0.25, 0.2, 0.0, G1Form::Standard).unwrap();
        let (q, dq) = (Vector::<2>::new(0.3, 0.9), Vector::<2>::new(0.5, -1.0));
        let (applied, t_ext) = (Vector::<2>::new(0.1, -0.05), Vector::<2>::new(0.0, 0.2));
        let ddq = arm.forward_dynamics(&q, &dq, &(applied + t_ext));
        let th = interaction_torque(&arm, &q, &dq, &ddq, 1, applied[1]);
        assert!((th - 0.2).abs() < 1e-12);
    }
}
