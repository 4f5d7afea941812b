//! # Friction budgets and the stiction step
//!
//! BAM (Duclusaud & Passault, "Extended friction models for the physics simulation of servo
//! actuators", 2024, sec. III; Rhoban/bam `bam/model.py`, `bam/simulate.py`) does not write
//! friction as a torque of the velocity's sign. It gives, at each step, a **budget**
//! `τ_f,max(τ_m, τ_e, q̇) ≥ 0`: the largest torque friction can deliver. Friction then applies
//! whatever part of that budget stops the joint within the step:
//!
//! `τ_stop = J q̇ / Δt + τ_m + τ_e` (the torque that brings `q̇` to 0 after `Δt`),
//! `τ_f = −sgn(τ_stop) · min(|τ_stop|, τ_f,max)`, `q̈ = (τ_m + τ_e + τ_f) / J`.
//!
//! So a joint at rest stays at rest while the drive cannot exceed the budget (stiction), and a
//! moving joint is never reversed by friction within one step. [`stiction_step`] is that step;
//! the integration after it (semi-implicit Euler, BAM's) is [`semi_implicit_step`].
//!
//! Torques: `τ_m` the motor's (drive), `τ_e` the external one (gravity, load), both \[N·m\] at the
//! joint, positive along `q`.
use crate::Real;

use crate::ParamError;
use crate::error::{non_negative, positive};
use crate::math::{exp, pow, sgn};

/// A friction model given as the largest torque friction can deliver.
pub trait FrictionBudget {
    /// `τ_f,max ≥ 0` \[N·m\] for the motor torque `tau_m`, the external torque `tau_e` (both
    /// \[N·m\]) and the joint speed `dq` \[rad/s\]. It includes the viscous part `F_v |q̇|`.
    fn budget(&self, tau_m: Real, tau_e: Real, dq: Real) -> Real;
}

/// BAM's M1: `τ_f,max = F_c + F_v |q̇|` (Coulomb + viscous).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoulombViscousBudget {
    /// Coulomb level `F_c` \[N·m\] (BAM's `friction_base`), ≥ 0.
    pub coulomb: Real,
    /// Viscous coefficient `F_v` \[N·m·s/rad\] (BAM's `friction_viscous`), ≥ 0.
    pub viscous: Real,
}

impl CoulombViscousBudget {
    /// Validated constructor.
    pub fn new(coulomb: Real, viscous: Real) -> Result<Self, ParamError> {
        non_negative("friction_base", coulomb, ">= 0 (N m)")?;
        non_negative("friction_viscous", viscous, ">= 0 (N m s/rad)")?;
        Ok(Self { coulomb, viscous })
    }
}

impl FrictionBudget for CoulombViscousBudget {
    #[inline]
    fn budget(&self, _tau_m: Real, _tau_e: Real, dq: Real) -> Real {
        self.coulomb + self.viscous * dq.abs()
    }
}

/// BAM's M6: Stribeck, load-dependent, directional (drive vs backdrive), quadratic.
///
/// With `s = exp(−|q̇ / q̇_s|^α)` (1 at rest, → 0 moving):
///
/// `τ_f,max = F_c + |K_e τ_e − K_m τ_m| + s (F_s + |K_es τ_e − K_ms τ_m|
///           + [sgn τ_e ≠ sgn τ_m] ([|τ_e| < |τ_m|] Q_e τ_e² + [|τ_e| > |τ_m|] Q_m τ_m²)) + F_v |q̇|`.
///
/// The load-dependent term is directional: `K_m` weighs the torque the motor drives the gearbox
/// with, `K_e` the torque the load backdrives it with. The quadratic term acts only when motor and
/// load oppose: while the motor wins (driving) it grows with the load torque squared, while the
/// load wins (backdriving) with the motor torque squared. Field names follow BAM's parameter
/// files (`bam/params/<motor>/m6.json`), whose naming of the two quadratic coefficients this
/// keeps: `quad_external` multiplies `τ_e²` (driving), `quad_motor` multiplies `τ_m²`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StribeckLoadBudget {
    /// Constant part `F_c` \[N·m\] (`friction_base`).
    pub base: Real,
    /// Stribeck part `F_s` \[N·m\] at rest (`friction_stribeck`).
    pub stribeck: Real,
    /// `K_m`, load friction per N·m of motor torque (`load_friction_motor`).
    pub load_motor: Real,
    /// `K_e`, per N·m of external torque (`load_friction_external`).
    pub load_external: Real,
    /// `K_ms`, Stribeck part of `K_m` (`load_friction_motor_stribeck`).
    pub load_motor_stribeck: Real,
    /// `K_es`, Stribeck part of `K_e` (`load_friction_external_stribeck`).
    pub load_external_stribeck: Real,
    /// `Q_m` \[1/(N·m)\], multiplies `τ_m²` when backdriven (`load_friction_motor_quad`).
    pub quad_motor: Real,
    /// `Q_e` \[1/(N·m)\], multiplies `τ_e²` when driving (`load_friction_external_quad`).
    pub quad_external: Real,
    /// Stribeck speed `q̇_s` \[rad/s\] (`dtheta_stribeck`), > 0.
    pub stribeck_speed: Real,
    /// Stribeck exponent `α` (`alpha`), > 0.
    pub alpha: Real,
    /// Viscous coefficient `F_v` \[N·m·s/rad\] (`friction_viscous`).
    pub viscous: Real,
}

impl StribeckLoadBudget {
    /// Checks every coefficient ≥ 0 and `q̇_s`, `α` > 0.
    pub fn validate(&self) -> Result<(), ParamError> {
        non_negative("friction_base", self.base, ">= 0 (N m)")?;
        non_negative("friction_stribeck", self.stribeck, ">= 0 (N m)")?;
        non_negative("load_friction_motor", self.load_motor, ">= 0")?;
        non_negative("load_friction_external", self.load_external, ">= 0")?;
        non_negative("load_friction_motor_stribeck", self.load_motor_stribeck, ">= 0")?;
        non_negative("load_friction_external_stribeck", self.load_external_stribeck, ">= 0")?;
        non_negative("load_friction_motor_quad", self.quad_motor, ">= 0 (1/(N m))")?;
        non_negative("load_friction_external_quad", self.quad_external, ">= 0 (1/(N m))")?;
        positive("dtheta_stribeck", self.stribeck_speed, "> 0 (rad/s)")?;
        positive("alpha", self.alpha, "> 0")?;
        non_negative("friction_viscous", self.viscous, ">= 0 (N m s/rad)")
    }

    /// The Stribeck weight `s = exp(−|q̇ / q̇_s|^α)` ∈ (0, 1].
    #[inline]
    pub fn stribeck_weight(&self, dq: Real) -> Real {
        exp(-pow((dq / self.stribeck_speed).abs(), self.alpha))
    }
}

impl FrictionBudget for StribeckLoadBudget {
    #[inline]
    fn budget(&self, tau_m: Real, tau_e: Real, dq: Real) -> Real {
        // Summed in BAM's order (`Model.compute_frictions`) so that a replay matches it bit for bit.
        let load = (tau_e * self.load_external - tau_m * self.load_motor).abs();
        let load_s = (tau_e * self.load_external_stribeck - tau_m * self.load_motor_stribeck).abs();
        let s = self.stribeck_weight(dq);
        let mut f = self.base;
        f += load;
        f += s * self.stribeck;
        f += load_s * s;
        let opposed = (sgn(tau_e) != sgn(tau_m)) as u8 as Real;
        let driving = (tau_e.abs() < tau_m.abs()) as u8 as Real;
        let backdriven = (tau_e.abs() > tau_m.abs()) as u8 as Real;
        let quad_driving = self.quad_external * (tau_e.abs() * tau_e.abs());
        let quad_backdriven = self.quad_motor * (tau_m.abs() * tau_m.abs());
        f += s * (driving * quad_driving + backdriven * quad_backdriven) * opposed;
        f + self.viscous * dq.abs()
    }
}

/// The budgets a scenario can name (dispatched by enum, not `dyn`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrictionBudgetModel {
    /// BAM's M1.
    CoulombViscous(CoulombViscousBudget),
    /// BAM's M6.
    StribeckLoad(StribeckLoadBudget),
    /// LuGre over M6's curve ([`crate::actuator::lugre`]): a bristle state, integrated by
    /// [`LuGre::step`](crate::actuator::LuGre::step), not by the stiction step. As a budget it is
    /// its steady-state curve, M6's.
    LuGre(crate::actuator::LuGre),
}

impl FrictionBudget for FrictionBudgetModel {
    #[inline]
    fn budget(&self, tau_m: Real, tau_e: Real, dq: Real) -> Real {
        match self {
            Self::CoulombViscous(b) => b.budget(tau_m, tau_e, dq),
            Self::StribeckLoad(b) => b.budget(tau_m, tau_e, dq),
            Self::LuGre(l) => l.curve.budget(tau_m, tau_e, dq),
        }
    }
}

/// The friction torque `τ_f = −sgn(τ_stop) min(|τ_stop|, τ_f,max)` \[N·m\] with
/// `τ_stop = J q̇ / Δt + τ_net`: the part of the budget `budget` (≥ 0, \[N·m\]) that stops the
/// joint of inertia `inertia` \[kg·m²\], speed `dq` \[rad/s\], net drive `tau_net` (motor +
/// external, \[N·m\]) within the step `dt` \[s\]. Add it to `tau_net`.
#[inline]
pub fn stiction_step(inertia: Real, dt: Real, dq: Real, tau_net: Real, budget: Real) -> Real {
    debug_assert!(inertia > 0.0 && dt > 0.0 && budget >= 0.0);
    let tau_stop = (inertia / dt) * dq + tau_net;
    -sgn(tau_stop) * tau_stop.abs().min(budget)
}

/// A **static** (breakaway) friction budget beside a kinetic one: the extra torque friction can
/// deliver while the joint is *stuck* (at rest at the step's start), on top of the kinetic budget
/// `τ_f,max` of any [`FrictionBudget`]. Not BAM's (its budgets have no stuck state); off when all
/// three coefficients are 0 ([`StaticFriction::NONE`]).
///
/// `Δτ_st = F_st + |K_st,e τ_e − K_st,m τ_m|`, so the budget while stuck is
/// `τ_f,max(τ_m, τ_e, 0) + Δτ_st` and, once moving, `τ_f,max(τ_m, τ_e, q̇)` alone: breakaway
/// versus kinetic friction, with a load-dependent breakaway (directional as M6's load term: while
/// the motor drives against the load, `τ_m` and `τ_e` of opposite signs, it is
/// `F_st + K_st,m |τ_m| + K_st,e |τ_e|`: a gearbox that locks harder the more torque it carries).
///
/// The sticking logic ([`breakaway_step`]): the joint is stuck when its speed at the step's
/// start is exactly 0 (the state starts so when it starts at rest, and a step that sticks ends
/// with `q̇ = 0` exactly). Stuck, it stays stuck while `|τ_m + τ_e|` cannot exceed the static
/// budget, and breaks away above it with the static budget as its friction in that step. Moving,
/// the kinetic budget alone stops it (the [`stiction_step`] rule), which makes it stuck again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticFriction {
    /// `F_st` \[N·m\] ≥ 0, constant breakaway excess.
    pub base: Real,
    /// `K_st,m` ≥ 0, breakaway excess per N·m of motor torque.
    pub load_motor: Real,
    /// `K_st,e` ≥ 0, breakaway excess per N·m of external torque.
    pub load_external: Real,
}

impl StaticFriction {
    /// No static excess: the kinetic budget at rest holds a stuck joint (BAM's model).
    pub const NONE: Self = Self { base: 0.0, load_motor: 0.0, load_external: 0.0 };

    /// Checks every coefficient ≥ 0.
    pub fn validate(&self) -> Result<(), ParamError> {
        non_negative("static_friction.base", self.base, ">= 0 (N m)")?;
        non_negative("static_friction.load_motor", self.load_motor, ">= 0")?;
        non_negative("static_friction.load_external", self.load_external, ">= 0")
    }

    /// Whether it adds nothing (all coefficients 0).
    #[inline]
    pub fn is_none(&self) -> bool {
        self.base == 0.0 && self.load_motor == 0.0 && self.load_external == 0.0
    }

    /// The excess `Δτ_st = F_st + |K_st,e τ_e − K_st,m τ_m|` ≥ 0 \[N·m\] while stuck.
    #[inline]
    pub fn excess(&self, tau_m: Real, tau_e: Real) -> Real {
        self.base + (tau_e * self.load_external - tau_m * self.load_motor).abs()
    }
}

/// The friction step with a stuck state ([`StaticFriction`]'s sticking logic): for a joint of
/// inertia `inertia` \[kg·m²\] at speed `dq` \[rad/s\] (stuck iff `dq == 0`), net drive `tau_net`
/// (motor + external, \[N·m\]), the kinetic budget `kinetic` (≥ 0, evaluated at `dq`) and the
/// static excess `excess` (≥ 0, [`StaticFriction::excess`]) over the step `dt` \[s\]: returns
/// `(τ_f, sticks)`, `τ_f` as [`stiction_step`]'s with the budget `kinetic + excess` while stuck
/// and `kinetic` while moving, and `sticks` true when the budget stops the joint within the step
/// (`|τ_stop| ≤ budget`); the caller then sets the new speed to exactly 0.
#[inline]
pub fn breakaway_step(inertia: Real, dt: Real, dq: Real, tau_net: Real, kinetic: Real, excess: Real) -> (Real, bool) {
    debug_assert!(inertia > 0.0 && dt > 0.0 && kinetic >= 0.0 && excess >= 0.0);
    let budget = if dq == 0.0 { kinetic + excess } else { kinetic };
    let tau_stop = (inertia / dt) * dq + tau_net;
    (-sgn(tau_stop) * tau_stop.abs().min(budget), tau_stop.abs() <= budget)
}

/// BAM's integration step (`bam/simulate.py`, `Simulator.step`): `q̈ = τ / J`,
/// `q̇' = clip(q̇ + q̈ Δt, ±q̇_max)`, `q' = q + q̇' Δt + ½ q̈ Δt²` (the new speed in the position
/// update: semi-implicit). Returns `(q', q̇')` for the total torque `tau` (friction included)
/// \[N·m\], inertia \[kg·m²\], step `dt` \[s\] and speed limit `dq_max` \[rad/s\].
#[inline]
pub fn semi_implicit_step(q: Real, dq: Real, tau: Real, inertia: Real, dt: Real, dq_max: Real) -> (Real, Real) {
    let ddq = tau / inertia;
    let dq = (dq + ddq * dt).clamp(-dq_max, dq_max);
    (q + dq * dt + 0.5 * ddq * (dt * dt), dq)
}

impl StribeckLoadBudget {
    /// BAM's published M6 parameters of the ROBOTIS XL-330 (Rhoban/bam at 1b5a1ce,
    /// `params/xl330/m6.json`; facts copied, BAM's names mapped as the struct's docs say).
    // BAM's digits as published; the f32 build rounds them.
    #[allow(clippy::excessive_precision)]
    pub const XL330_BAM_M6: Self = Self {
        base: 0.004771183165566,
        stribeck: 0.004676345799486616,
        load_motor: 0.2667860954283698,
        load_external: 8.515871897059342e-06,
        load_motor_stribeck: 1.0722918395099123e-05,
        load_external_stribeck: 0.08077928978935671,
        quad_motor: 0.009972471242139415,
        quad_external: 0.004902565732332559,
        stribeck_speed: 2.890372094130307,
        alpha: 8.683259907618984,
        viscous: 0.005359668274599504,
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    const M6_XL330: StribeckLoadBudget = StribeckLoadBudget::XL330_BAM_M6;

    #[test]
    fn no_motion_while_the_drive_cannot_exceed_the_budget() {
        let (j, dt) = (0.01, 0.005);
        let m1 = CoulombViscousBudget::new(0.05, 0.01).unwrap();
        for drive in [-0.049, -0.01, 0.0, 0.02, 0.0499] {
            let (mut q, mut dq) = (0.3, 0.0);
            for _ in 0..100 {
                let f = stiction_step(j, dt, dq, drive, m1.budget(drive, 0.0, dq));
                (q, dq) = semi_implicit_step(q, dq, drive + f, j, dt, 100.0);
            }
            assert_eq!((q, dq), (0.3, 0.0), "drive {drive}");
        }
        // Beyond the budget it moves, with the budget's friction subtracted.
        let f = stiction_step(j, dt, 0.0, 0.06, m1.budget(0.06, 0.0, 0.0));
        assert!((f + 0.05).abs() < 1e-15);
    }

    #[test]
    fn friction_never_reverses_the_joint_within_a_step() {
        let (j, dt) = (0.01, 0.005);
        let m1 = CoulombViscousBudget::new(1.0, 0.0).unwrap();
        let dq = 0.1;
        let f = stiction_step(j, dt, dq, 0.0, m1.budget(0.0, 0.0, dq));
        let (_, dq1) = semi_implicit_step(0.0, dq, f, j, dt, 100.0);
        assert_eq!(dq1, 0.0);
    }

    #[test]
    fn a_stuck_joint_holds_below_the_static_budget_and_breaks_away_above_it() {
        let (j, dt) = (0.01, 0.005);
        // Kinetic budget 0.05 N m; static excess 0.02 + 0.5 |τ_m| with the motor against the load.
        let kin = CoulombViscousBudget::new(0.05, 0.0).unwrap();
        let st = StaticFriction { base: 0.02, load_motor: 0.5, load_external: 0.0 };
        st.validate().unwrap();
        assert!(StaticFriction::NONE.is_none() && !st.is_none());
        let tau_e = -0.1;
        let step = |q: Real, dq: Real, tau_m: Real| {
            let net = tau_m + tau_e;
            let (f, sticks) = breakaway_step(j, dt, dq, net, kin.budget(tau_m, tau_e, dq), st.excess(tau_m, tau_e));
            let (q, dq) = semi_implicit_step(q, dq, net + f, j, dt, 100.0);
            (q, if sticks { 0.0 } else { dq }, f, sticks)
        };
        // τ_m = 0.3: net 0.2, static budget 0.05 + 0.02 + 0.15 = 0.22 > 0.2: it holds, step after step.
        let (mut q, mut dq) = (0.3, 0.0);
        for _ in 0..100 {
            let (q1, dq1, f, sticks) = step(q, dq, 0.3);
            assert!(sticks && (f + 0.2).abs() < 1e-12);
            (q, dq) = (q1, dq1);
        }
        assert_eq!((q, dq), (0.3, 0.0));
        // The kinetic budget alone (0.05) would not hold it: the static excess does.
        assert!(stiction_step(j, dt, 0.0, 0.2, kin.budget(0.3, tau_e, 0.0)).abs() < 0.2);
        // τ_m = 0.4: net 0.3 > 0.05 + 0.02 + 0.2 = 0.27: it breaks away, the static budget its friction.
        let (q1, dq1, f, sticks) = step(0.3, 0.0, 0.4);
        assert!(!sticks && (f + 0.27).abs() < 1e-12 && dq1 > 0.0 && q1 > 0.3);
        // Moving, only the kinetic budget acts (0.05), so at τ_m = 0.3 it keeps going.
        let (_, dq2, f, sticks) = step(q1, dq1, 0.3);
        assert!(!sticks && (f + 0.05).abs() < 1e-12 && dq2 > dq1);
        // No static excess: the same torque as the plain stiction step.
        for (dq, net) in [(0.0, 0.04), (0.0, 0.2), (0.3, -0.1), (-0.01, 0.02)] {
            let b = kin.budget(0.0, 0.0, dq);
            assert_eq!(breakaway_step(j, dt, dq, net, b, 0.0).0, stiction_step(j, dt, dq, net, b));
        }
    }

    #[test]
    fn m6_terms() {
        let b = M6_XL330;
        b.validate().unwrap();
        // At rest with no torque: base + Stribeck.
        assert!((b.budget(0.0, 0.0, 0.0) - (b.base + b.stribeck)).abs() < 1e-15);
        // Fast: the Stribeck part is gone, viscous remains.
        let fast = 10.0;
        assert!((b.budget(0.0, 0.0, fast) - (b.base + b.viscous * fast)).abs() < 1e-12);
        // Driving against the load (motor wins): K_m τ_m, K_es τ_e, Q_e τ_e².
        let (tm, te) = (0.4, -0.3);
        let load = (te * b.load_external - tm * b.load_motor).abs();
        let load_s = (te * b.load_external_stribeck - tm * b.load_motor_stribeck).abs();
        let want = b.base + load + b.stribeck + load_s + b.quad_external * te * te;
        assert!((b.budget(tm, te, 0.0) - want).abs() < 1e-15);
        // Backdriven (load wins): Q_m τ_m².
        let want = b.base + load + b.stribeck + load_s;
        let (tm2, te2) = (0.3, -0.4);
        let load = (te2 * b.load_external - tm2 * b.load_motor).abs();
        let load_s = (te2 * b.load_external_stribeck - tm2 * b.load_motor_stribeck).abs();
        let want2 = b.base + load + b.stribeck + load_s + b.quad_motor * tm2 * tm2;
        assert!((b.budget(tm2, te2, 0.0) - want2).abs() < 1e-15);
        assert!(want > 0.0);
        // Same signs: no quadratic term.
        let load = (0.3 * b.load_external - 0.4 * b.load_motor).abs();
        let load_s = (0.3 * b.load_external_stribeck - 0.4 * b.load_motor_stribeck).abs();
        assert!((b.budget(0.4, 0.3, 0.0) - (b.base + load + b.stribeck + load_s)).abs() < 1e-15);
        assert!(StribeckLoadBudget { alpha: 0.0, ..b }.validate().is_err());
    }
}
