//! # LuGre (dynamic bristle) friction over M6's load-dependent Stribeck curve
//!
//! Canudas de Wit, Olsson, Åström & Lischinsky, "A new model for control of systems with
//! friction", IEEE TAC 40(3), 1995, eq. (1)–(3): the contact is a bristle of mean deflection `z`,
//!
//! `ż = v − σ₀ |v| z / g(v)`, `F = σ₀ z + σ₁ ż + σ₂ v`,
//! `g(v) = F_c + (F_s − F_c) e^{−(v/v_s)²}` (their Stribeck curve),
//!
//! `v = q̇`, `F` the friction torque opposing the motion (on the joint: `−F`). At a constant
//! speed `z` settles at `g(v) sgn(v) / σ₀` and `F = g(v) sgn(v) + σ₂ v`: the Stribeck curve
//! (eq. 4). At rest with a drive below `g(0)` the bristle deflects by `τ / σ₀` and holds
//! (presliding); above it, it slides.
//!
//! Here `g` is not their two-level curve but M6's budget without its viscous part
//! ([`StribeckLoadBudget`], BAM's), which depends on the motor and load torques too:
//! `g(v; τ_m, τ_e) = τ_f,max(τ_m, τ_e, v) − F_v |v|`, and `σ₂ = F_v`. With the load terms 0 and
//! `α = 2` it is their `g` exactly (`F_c` = `friction_base`, `F_s − F_c` = `friction_stribeck`,
//! `v_s` = `dtheta_stribeck`). Its steady state is M6's kinetic friction; what it adds is the
//! bristle's state: presliding compliance, frictional lag and damping near rest.
//!
//! **Integration** ([`LuGre::step`]; not BAM's step): over one step `h` the bristle equation is
//! linear in `z` for a frozen `|v|` and `g`, and is taken implicitly together with the speed
//! (implicit Euler, stable for any stiffness `σ₀`):
//!
//! `z' = (z + h v') / (1 + h σ₀ |v̂| / g(v̂))`, `ż = (z' − z)/h`,
//! `J (v' − v)/h = τ_m + τ_e − (σ₀ z' + σ₁ ż + σ₂ v')`, `q' = q + h v'`,
//!
//! linear in `v'`, solved in closed form. `v̂` is the speed the bristle's dissipation and `g` are
//! taken at: the step's start speed on a first pass, then that pass's `v'` (one fixed-point
//! iteration). The speed is clipped to `±q̇_max` afterwards.
use crate::Real;

use crate::ParamError;
use crate::actuator::friction_budget::{FrictionBudget, StribeckLoadBudget};
use crate::error::{non_negative, positive};

/// The floor on `g` \[N·m\] below which the bristle is treated as having that much strength (a
/// curve with every coefficient 0 would divide by zero).
pub const G_FLOOR: Real = 1e-9;

/// LuGre friction with M6's curve as `g` (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LuGre {
    /// The steady-state curve: M6's budget; its `viscous` is `σ₂`.
    pub curve: StribeckLoadBudget,
    /// Bristle stiffness `σ₀` \[N·m/rad\] > 0.
    pub sigma0: Real,
    /// Bristle damping `σ₁` \[N·m·s/rad\] ≥ 0.
    pub sigma1: Real,
}

impl LuGre {
    /// Checks the curve (as M6's) and `σ₀ > 0`, `σ₁ ≥ 0`.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.curve.validate()?;
        positive("sigma_0", self.sigma0, "> 0 (N m/rad)")?;
        non_negative("sigma_1", self.sigma1, ">= 0 (N m s/rad)")
    }

    /// `g(v; τ_m, τ_e)` \[N·m\]: M6's budget without its viscous part, at least [`G_FLOOR`].
    #[inline]
    pub fn g(&self, tau_m: Real, tau_e: Real, v: Real) -> Real {
        let b = self.curve.budget(tau_m, tau_e, v) - self.curve.viscous * v.abs();
        if b > G_FLOOR { b } else { G_FLOOR }
    }

    /// The steady-state friction `g(v) sgn(v) + σ₂ v` \[N·m\] at the constant speed `v` (eq. 4;
    /// 0 at rest).
    #[inline]
    pub fn steady_state(&self, tau_m: Real, tau_e: Real, v: Real) -> Real {
        let s = if v > 0.0 {
            1.0
        } else if v < 0.0 {
            -1.0
        } else {
            0.0
        };
        self.g(tau_m, tau_e, v) * s + self.curve.viscous * v
    }

    /// The step's friction torque `F` \[N·m\] (opposing `v`; the joint receives `−F`) of the state
    /// reached by one implicit step, for a bristle at `z` \[rad\], speed `v` \[rad/s\], the speed
    /// `v_hat` the dissipation is taken at, drive `tau_m`, `tau_e` \[N·m\], inertia \[kg·m²\] and
    /// step `h` \[s\]. Returns `(v', z', F)`.
    #[inline]
    fn implicit(
        &self,
        inertia: Real,
        h: Real,
        v: Real,
        z: Real,
        v_hat: Real,
        tau_m: Real,
        tau_e: Real,
    ) -> (Real, Real, Real) {
        let g = self.g(tau_m, tau_e, v_hat);
        let d = 1.0 / (1.0 + h * self.sigma0 * v_hat.abs() / g);
        // z' = c0 + c1 v', F = a + b v'.
        let (c0, c1) = (z * d, h * d);
        let a = self.sigma0 * c0 + self.sigma1 * (c0 - z) / h;
        let b = self.sigma0 * c1 + self.sigma1 * c1 / h + self.curve.viscous;
        let m = inertia / h;
        let v1 = (m * v + tau_m + tau_e - a) / (m + b);
        let z1 = c0 + c1 * v1;
        (v1, z1, a + b * v1)
    }

    /// One step (module docs): from `(q, v, z)` \[rad, rad/s, rad\] with motor torque `tau_m` and
    /// external torque `tau_e` \[N·m\], joint inertia `inertia` \[kg·m²\], step `h` \[s\], speed
    /// limit `v_max` \[rad/s\]. Returns `(q', v', z')`.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &self,
        inertia: Real,
        h: Real,
        q: Real,
        v: Real,
        z: Real,
        tau_m: Real,
        tau_e: Real,
        v_max: Real,
    ) -> (Real, Real, Real) {
        debug_assert!(inertia > 0.0 && h > 0.0);
        let (v1, _, _) = self.implicit(inertia, h, v, z, v, tau_m, tau_e);
        let (v1, z1, _) = self.implicit(inertia, h, v, z, v1, tau_m, tau_e);
        let v1 = v1.clamp(-v_max, v_max);
        (q + h * v1, v1, z1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lugre(sigma0: Real, sigma1: Real) -> LuGre {
        LuGre { curve: StribeckLoadBudget::XL330_BAM_M6, sigma0, sigma1 }
    }

    #[test]
    fn its_steady_state_at_a_constant_speed_is_the_stribeck_curve() {
        // Canudas de Wit's own g (load terms 0, α = 2): F_ss = F_c + (F_s − F_c) e^{−(v/v_s)²} + σ₂ v.
        let (fc, fs, vs, s2) = (0.02, 0.05, 0.3, 0.01);
        let curve = StribeckLoadBudget {
            base: fc,
            stribeck: fs - fc,
            load_motor: 0.0,
            load_external: 0.0,
            load_motor_stribeck: 0.0,
            load_external_stribeck: 0.0,
            quad_motor: 0.0,
            quad_external: 0.0,
            stribeck_speed: vs,
            alpha: 2.0,
            viscous: s2,
        };
        let f = LuGre { curve, sigma0: 300.0, sigma1: 0.5 };
        f.validate().unwrap();
        for v in [-2.0, -0.3, -0.05, 0.01, 0.2, 1.5] {
            let want = (fc + (fs - fc) * exp_neg_sq(v / vs)) * v.signum() + s2 * v;
            assert!((f.steady_state(0.0, 0.0, v) - want).abs() < 1e-15, "v {v}");
            // Holding the speed (the drive that keeps it constant), the bristle settles there.
            let (mut z, h) = (0.0, 0.005);
            for _ in 0..2000 {
                let d = 1.0 / (1.0 + h * f.sigma0 * v.abs() / f.g(0.0, 0.0, v));
                z = (z + h * v) * d;
            }
            let zdot = v - f.sigma0 * v.abs() * z / f.g(0.0, 0.0, v);
            let force = f.sigma0 * z + f.sigma1 * zdot + s2 * v;
            assert!((force - want).abs() < 1e-9, "v {v}: {force} vs {want}");
        }
        // With load terms its steady state is M6's kinetic budget, signed.
        let m = lugre(300.0, 0.5);
        for (tm, te, v) in [(0.4, -0.3, 0.5), (0.3, -0.4, -0.2), (0.1, 0.2, 3.0)] {
            let b = m.curve.budget(tm, te, v);
            assert!((m.steady_state(tm, te, v) - b * v.signum()).abs() < 1e-15);
        }
    }

    fn exp_neg_sq(x: Real) -> Real {
        crate::math::exp(-(x * x))
    }

    #[test]
    fn it_sticks_below_breakaway_and_slides_above() {
        let (j, h) = (0.0067, 0.005);
        let f = lugre(500.0, 2.0);
        f.validate().unwrap();
        // The drive is the motor's (M6's load terms make g depend on it); no external torque.
        let te = 0.0;
        let g_at = |drive: Real, v: Real| f.g(drive, te, v);
        // A drive of 0.9 g(0): the bristle deflects by τ/σ₀ and the joint stops there.
        let drive = 0.9 * g_at(0.0, 0.0) / (1.0 - 0.9 * f.curve.load_motor);
        assert!(drive < g_at(drive, 0.0));
        let (mut q, mut v, mut z) = (0.3, 0.0, 0.0);
        for _ in 0..4000 {
            (q, v, z) = f.step(j, h, q, v, z, drive, te, 100.0);
        }
        assert!(v.abs() < 1e-9, "v {v}");
        assert!((f.sigma0 * z - drive).abs() < 1e-6 * drive, "z {z}");
        // It moved only by a creep in the step's transient (0.14 mrad here, under the encoder's
        // 1.5 mrad) and then holds: 4000 more steps do not move it.
        let g0 = g_at(drive, 0.0);
        assert!((q - 0.3).abs() < 2e-4, "q {q}");
        let q_held = q;
        for _ in 0..4000 {
            (q, v, z) = f.step(j, h, q, v, z, drive, te, 100.0);
        }
        assert!((q - q_held).abs() < 1e-12 && v.abs() < 1e-9, "q {q} v {v}");
        // Past the breakaway level it keeps moving.
        let drive = 1.5 * g0;
        assert!(drive > g_at(drive, 0.0));
        let (mut q, mut v, mut z) = (0.3, 0.0, 0.0);
        for _ in 0..400 {
            (q, v, z) = f.step(j, h, q, v, z, drive, te, 100.0);
        }
        assert!(v > 0.01 && q > 0.35, "v {v} q {q}");
        // Sliding, the bristle sits at its steady deflection g(v)/σ₀ (to the step's lag).
        let rel = (f.sigma0 * z / g_at(drive, v) - 1.0).abs();
        assert!(z > 0.0 && rel < 0.01, "z {z}: {rel}");
        // With the drive gone, friction slows it down.
        let (_, v2, _) = f.step(j, h, q, v, z, 0.0, 0.0, 100.0);
        assert!(v2 < v);
        assert!(LuGre { sigma0: 0.0, ..f }.validate().is_err());
        assert!(LuGre { sigma1: -1.0, ..f }.validate().is_err());
    }
}
