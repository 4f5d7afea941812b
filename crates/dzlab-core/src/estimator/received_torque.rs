//! # The torque a joint received over an identification window (seed 001, eq. 8)
//!
//! Stage 1 of seed 001 regresses the received torque `y = M(q) q̈ + C(q, q̇) q̇ (+ G(q))` on the
//! command (eq. 8). From sampled angles `y` is only known as an average over a window; the
//! [`Differentiator`]'s aligned window weighs the commands with the triangular kernel
//! `k(t) = (W − |t − t_c|) / W²` (`W = w T`, `t_c` the window's centre), so the regression is
//! exact when `ȳ = ∫ k(t) y(t) dt` is computed with the same kernel. Two ways to compute it:
//!
//! - [`ReceivedTorque::Centred`]: `M(q_c) q̈_c + C(q_c, q̇_c) q̇_c` with the centred second and first
//!   differences at the centre sample. The second difference is exactly `∫ k q̈ dt`, but `M`,
//!   `C` are frozen at the centre: when another joint accelerates hard inside the window
//!   (stick–slip on its dead zone) the coupling `M_jk(q(t)) q̈_k(t)` is not what `M_jk(q_c)`
//!   times the averaged `q̈_k` gives.
//! - [`ReceivedTorque::Momentum`]: the Euler–Lagrange form `y = ṗ − ∂T/∂q + G` with the momentum
//!   `p = M(q) q̇` and `∂T/∂q = C(q, q̇)ᵀ q̇` (for a `C` with `Ṁ − 2C` skew, as [`Manipulator`]
//!   requires). Integrating by parts,
//!
//!   ```text
//!   ∫ k ṗ dt = ( ∫_{t_c}^{t_c+W} p dt − ∫_{t_c−W}^{t_c} p dt ) / W²,   ∫ p dt = ∫ M(q) dq
//!   ```
//!
//!   a path integral along the sampled angles (trapezoidal rule per sample interval), so `M`
//!   moves with the arm and no acceleration is differentiated; the velocity terms `Cᵀ q̇`, `G`
//!   and the caller's extra torque (friction) are averaged over the intervals with the kernel's
//!   interval weights, at the interval's mid-angle and difference velocity. For constant `M` it is
//!   the second difference again (the same noise from quantised angles).
use crate::Real;
use crate::Vector;
use crate::dynamics::Manipulator;
use crate::sensor::Differentiator;

/// How [`windowed_received_torque`] evaluates `ȳ`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReceivedTorque {
    /// `M(q_c) q̈_c + C(q_c, q̇_c) q̇_c + G(q_c)` at the window's centre.
    Centred,
    /// Momentum (Euler–Lagrange) form over the whole window (see the module docs).
    Momentum,
}

/// `ȳ = ∫ k(t) (M q̈ + C q̇ + G)(t) dt + ∫ k(t) extra(q̇) dt` of the [`Differentiator`]'s full
/// aligned window (`None` until `2w + 1` angles are in). `extra(q̇)` is any further torque the
/// joints receive as a function of the velocity (friction known to the identifier; return zero
/// for none) \[N·m\]. Allocates nothing.
#[inline]
pub fn windowed_received_torque<const N: usize, A: Manipulator<N>>(
    how: ReceivedTorque,
    arm: &A,
    d: &Differentiator<N>,
    extra: impl Fn(&Vector<N>) -> Vector<N>,
) -> Option<Vector<N>> {
    let al = d.aligned(0)?;
    let w = d.window;
    match how {
        ReceivedTorque::Centred => {
            let tm = arm.terms(&al.q, &al.dq);
            Some(tm.mass * al.ddq + tm.coriolis * al.dq + tm.gravity + extra(&al.dq))
        }
        ReceivedTorque::Momentum => {
            let t = d.period;
            let wt = w as Real * t;
            let norm = 1.0 / (2.0 * (w * w) as Real);
            // ∫ p dt over the later half minus the earlier half (trapezoidal path integral).
            let mut dp = Vector::<N>::zeros();
            let mut avg = Vector::<N>::zeros();
            let mut q0 = d.window_angle(0);
            let mut m0 = arm.mass_matrix(&q0);
            for i in 0..2 * w {
                let q1 = d.window_angle(i + 1);
                let m1 = arm.mass_matrix(&q1);
                let dq = q1 - q0;
                let step = (m0 + m1) * dq * 0.5;
                if i < w {
                    dp -= step;
                } else {
                    dp += step;
                }
                // Velocity-dependent terms at the interval's middle, kernel-weighted.
                let qm = (q0 + q1) * 0.5;
                let v = dq / t;
                let tm = arm.terms(&qm, &v);
                let weight = (2 * i.min(2 * w - 1 - i) + 1) as Real * norm;
                avg += (tm.gravity - tm.coriolis.transpose() * v + extra(&v)) * weight;
                q0 = q1;
                m0 = m1;
            }
            Some(dp / (wt * wt) + avg)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::TwoLinkArm;

    /// A two-link arm driven by piecewise-constant torques (held over each sample, one joint
    /// switching hard): the momentum form reproduces the kernel-weighted applied torque to the
    /// integrator's accuracy, the centred form does not.
    #[test]
    fn momentum_form_is_exact_where_the_centred_form_is_not() {
        let arm = TwoLinkArm::new(0.6, 0.25, 0.25, 0.2, 0.0, crate::dynamics::G1Form::Standard).unwrap();
        let (t, w, sub) = (0.005, 6, 50);
        let mut d = Differentiator::<2>::new(t, w);
        let mut x = crate::dynamics::State { q: Vector::<2>::new(0.3, -0.4), dq: Vector::<2>::new(0.5, 0.0) };
        let norm = 1.0 / (2.0 * (w * w) as Real);
        let mut applied: [Vector<2>; 64] = [Vector::zeros(); 64];
        let (mut worst_momentum, mut worst_centred, mut scale): (Real, Real, Real) = (0.0, 0.0, 0.0);
        for k in 0..400 {
            d.push_angle(x.q);
            // Joint 2 bangs between ±0.05 N m every 3 samples (stick–slip-like), joint 1 between
            // ±0.1 N m every 20 (speeds stay below ~2 rad/s, as in stage 1).
            let tau = Vector::<2>::new(
                if (k / 20) % 2 == 0 { 0.1 } else { -0.1 },
                if (k / 3) % 2 == 0 { 0.05 } else { -0.05 },
            );
            d.set_command(tau);
            applied[k % 64] = tau;
            if k >= 2 * w {
                // Exact kernel-weighted applied torque over the window's 2w intervals.
                let mut exact = Vector::<2>::zeros();
                for i in 0..2 * w {
                    let weight = (2 * i.min(2 * w - 1 - i) + 1) as Real * norm;
                    exact += applied[(k - 2 * w + i) % 64] * weight;
                }
                let none = |_: &Vector<2>| Vector::<2>::zeros();
                let m = windowed_received_torque(ReceivedTorque::Momentum, &arm, &d, none).unwrap();
                let c = windowed_received_torque(ReceivedTorque::Centred, &arm, &d, none).unwrap();
                worst_momentum = worst_momentum.max((m - exact).amax());
                worst_centred = worst_centred.max((c - exact).amax());
                scale = scale.max(exact.amax());
            }
            for _ in 0..sub {
                x = crate::dynamics::rk4::rk4(&x, t / sub as Real, |_, s: &crate::dynamics::State<2>| {
                    arm.forward_dynamics(&s.q, &s.dq, &tau)
                });
            }
        }
        // Measured: momentum 4.7e-5 of the torque scale (RK4 with 50 sub-steps, the midpoint
        // rule of the velocity terms), centred 1.6e-3.
        assert!(worst_momentum < 1e-4 * scale, "momentum {worst_momentum:e}, scale {scale}");
        assert!(worst_centred > 10.0 * worst_momentum, "centred {worst_centred:e}, momentum {worst_momentum:e}");
    }
}
