//! # Sliding-mode control (seed 000, Section 3.2)
//!
//! Sliding surface (eq. 28) `s = c e + ė`, `e = q_d − q` (eq. 27). With the auxiliary reference
//! `q̇_s = q̇_d + c e`, `q̈_s = q̈_d + c ė` (eq. 29), the ideal law is
//!
//! `u = f₀ + K_g s + K_s sgn(s)`,  `f₀ = M₀ q̈_s + C₀ q̇_s + G₀ + F₀(q̇)`  (eq. 31)
//!
//! SPEC typo fix: eq. (31) prints `− K_s sgn(s)`; the closed loop (33) and the proof need `+`.
//! The printed sign is kept as [`SwitchingSign::AsPrinted`]. `sgn` may be replaced by a boundary
//! layer `sat(s/φ)` ([`Switching::BoundaryLayer`]). The nominal disturbance `τ₀` of `f₀` is
//! taken as zero (the controller is not told the disturbance).
use crate::Real;

use super::{Controller, Sample};
use crate::actuator::Friction;
use crate::dynamics::Manipulator;
#[cfg(feature = "alloc")]
use crate::dynamics::chain::{ChainDataDyn, ChainModelDyn};
use crate::math::{sat, sgn};
use crate::{ParamError, Vector};
#[cfg(feature = "alloc")]
use alloc::{vec, vec::Vec};

/// Eqs. (27)–(29) for one joint: `(s, q̇_s, q̈_s) = (c e + ė, q̇_d + c e, q̈_d + c ė)` from the slope
/// `c` \[1/s\], the errors `e = q_d − q` \[rad\] and `ė` \[rad/s\], and the reference's `q̇_d`, `q̈_d`
/// (the surface of [`SlidingSurface`] and [`SmcDyn`]).
#[inline(always)]
pub fn surface_joint(c: Real, e: Real, de: Real, dq_ref: Real, ddq_ref: Real) -> (Real, Real, Real) {
    (c * e + de, dq_ref + c * e, ddq_ref + c * de)
}

/// The switching function of one joint: `sgn(s)`, or `sat(s / φ)` with a boundary layer `φ`.
#[inline(always)]
pub fn switching_joint(s: Real, phi: Option<Real>) -> Real {
    match phi {
        None => sgn(s),
        Some(phi) => sat(s / phi),
    }
}

/// Eq. (31) for one joint, given its `f₀`: `f₀ + K_g s ± K_s σ` with `σ` the switching function's
/// value (`+` by the SPEC fix, `−` as printed).
#[inline(always)]
pub fn sliding_command(f0: Real, kg: Real, ks: Real, s: Real, sigma: Real, sign: SwitchingSign) -> Real {
    match sign {
        SwitchingSign::Plus => f0 + kg * s + ks * sigma,
        SwitchingSign::AsPrinted => f0 + kg * s - ks * sigma,
    }
}

/// The gains' ranges (`c > 0`, `K_g ≥ 0`, `K_s ≥ 0`, `φ > 0`), for [`SlidingModeLaw`] and [`SmcDyn`].
fn validate_gains<'a>(
    c: impl IntoIterator<Item = &'a Real>,
    kg: impl IntoIterator<Item = &'a Real>,
    ks: impl IntoIterator<Item = &'a Real>,
    phi: Option<impl IntoIterator<Item = &'a Real>>,
) -> Result<(), ParamError> {
    for &c in c {
        crate::error::positive("c", c, "> 0 (1/s)")?;
    }
    for &k in kg {
        crate::error::non_negative("kg", k, ">= 0")?;
    }
    for &k in ks {
        crate::error::non_negative("ks", k, ">= 0")?;
    }
    for &p in phi.into_iter().flatten() {
        crate::error::positive("phi", p, "> 0 (rad/s)")?;
    }
    Ok(())
}

/// Linear sliding surface `s = c e + ė` (eq. 28), `c` diagonal [1/s].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlidingSurface<const N: usize> {
    /// Surface slopes (diagonal of `c`), > 0 [1/s].
    pub c: Vector<N>,
}

impl<const N: usize> SlidingSurface<N> {
    /// `s = c e + ė` \[rad/s\].
    #[inline]
    pub fn s(&self, y: &Sample<N>) -> Vector<N> {
        let (e, de) = (y.error(), y.error_rate());
        Vector::<N>::from_fn(|i, _| surface_joint(self.c[i], e[i], de[i], 0.0, 0.0).0)
    }

    /// `(q̇_s, q̈_s) = (q̇_d + c e, q̈_d + c ė)` (eq. 29).
    #[inline]
    pub fn auxiliary(&self, y: &Sample<N>) -> (Vector<N>, Vector<N>) {
        let (e, de) = (y.error(), y.error_rate());
        let joint = |i: usize| surface_joint(self.c[i], e[i], de[i], y.dq_ref[i], y.ddq_ref[i]);
        (Vector::<N>::from_fn(|i, _| joint(i).1), Vector::<N>::from_fn(|i, _| joint(i).2))
    }
}

/// Switching function of the robust term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Switching<const N: usize> {
    /// `sgn(s)` (eq. 31).
    Sign,
    /// `sat(s / φ)` with boundary-layer widths `φ > 0` \[rad/s\] per joint.
    BoundaryLayer(Vector<N>),
}

impl<const N: usize> Switching<N> {
    #[inline]
    fn apply(&self, s: &Vector<N>) -> Vector<N> {
        Vector::<N>::from_fn(|i, _| switching_joint(s[i], self.width(i)))
    }

    /// Joint `i`'s boundary-layer width, `None` for `sgn`.
    #[inline(always)]
    fn width(&self, i: usize) -> Option<Real> {
        match self {
            Self::Sign => None,
            Self::BoundaryLayer(phi) => Some(phi[i]),
        }
    }
}

/// Sign of the switching term of eq. (31) (SPEC typo fix).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SwitchingSign {
    /// `+ K_s sgn(s)`: what the closed loop (33) and the Lyapunov proof need.
    #[default]
    Plus,
    /// `− K_s sgn(s)`, as printed in eq. (31).
    AsPrinted,
}

/// The model the controller believes: `M₀, C₀, G₀` and the nominal friction `F₀`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalModel<const N: usize, M> {
    /// Nominal rigid-body model.
    pub model: M,
    /// Nominal friction `F₀(q̇)`.
    pub friction: Friction<N>,
}

/// The ideal sliding-mode law of eq. (31), shared by [`Smc`] and [`super::Rasmc`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlidingModeLaw<const N: usize, M> {
    /// Sliding surface (eq. 28).
    pub surface: SlidingSurface<N>,
    /// Linear gain `K_g` (diagonal) \[N·m·s/rad\], ≥ 0.
    pub kg: Vector<N>,
    /// Switching gain `K_s` (diagonal) \[N·m\], ≥ 0.
    pub ks: Vector<N>,
    /// `sgn` or boundary layer.
    pub switching: Switching<N>,
    /// Sign of the switching term.
    pub sign: SwitchingSign,
    /// Model used by `f₀`.
    pub nominal: NominalModel<N, M>,
}

impl<const N: usize, M: Manipulator<N>> SlidingModeLaw<N, M> {
    /// Checks gains: `c > 0`, `K_g ≥ 0`, `K_s ≥ 0`, `φ > 0`.
    pub fn validate(&self) -> Result<(), ParamError> {
        let phi = match &self.switching {
            Switching::Sign => None,
            Switching::BoundaryLayer(phi) => Some(phi.iter()),
        };
        validate_gains(self.surface.c.iter(), self.kg.iter(), self.ks.iter(), phi)
    }

    /// The ideal command `u` of eq. (31) and the sliding variable `s`.
    #[inline]
    pub fn ideal(&self, y: &Sample<N>) -> (Vector<N>, Vector<N>) {
        let s = self.surface.s(y);
        let (dqs, ddqs) = self.surface.auxiliary(y);
        let t = self.nominal.model.terms(&y.q, &y.dq);
        let f0 = t.mass * ddqs + t.coriolis * dqs + t.gravity + self.nominal.friction.torque(&y.dq);
        let sigma = self.switching.apply(&s);
        let u = Vector::<N>::from_fn(|i, _| sliding_command(f0[i], self.kg[i], self.ks[i], s[i], sigma[i], self.sign));
        (u, s)
    }
}

/// Plain sliding-mode controller: eq. (31), no dead-zone compensation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smc<const N: usize, M> {
    /// The law.
    pub law: SlidingModeLaw<N, M>,
}

/// State of [`Smc`]: only the last sliding variable, for the trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmcState<const N: usize> {
    /// `s` at the last sample.
    pub s: Vector<N>,
}

impl<const N: usize, M: Manipulator<N>> Controller<N> for Smc<N, M> {
    type State = SmcState<N>;

    fn initial_state(&self) -> SmcState<N> {
        SmcState { s: Vector::zeros() }
    }

    #[inline]
    fn update(&self, st: &mut SmcState<N>, y: &Sample<N>) -> Vector<N> {
        let (u, s) = self.law.ideal(y);
        st.s = s;
        u
    }

    fn diagnostic_names(&self) -> &'static [&'static str] {
        &["s"]
    }

    fn diagnostics(&self, st: &SmcState<N>, out: &mut [Real]) {
        out[..N].copy_from_slice(st.s.as_slice());
    }
}

/// [`Smc`] for a heap-sized chain ([`ChainModelDyn`], any joint count): the same law (eqs. 27–31
/// with the SPEC sign fix, `f₀ = M₀ q̈_s + C₀ q̇_s + G₀ + F₀(q̇)` from the heap CRBA, Coriolis
/// matrix and RNEA), the same operations in the same order, so for a chain of up to 7 joints it
/// gives [`Smc`]'s command bit for bit. Units and signs as [`SlidingModeLaw`]: `e = q_d − q`
/// \[rad\], `s = c e + ė` \[rad/s\], `u` \[N·m\].
#[cfg(feature = "alloc")]
#[derive(Debug, Clone, PartialEq)]
pub struct SmcDyn {
    /// Surface slopes `c` \[1/s\], > 0, one per joint.
    pub c: Vec<Real>,
    /// `K_g` \[N·m·s/rad\], ≥ 0.
    pub kg: Vec<Real>,
    /// `K_s` \[N·m\], ≥ 0.
    pub ks: Vec<Real>,
    /// Boundary-layer widths `φ` \[rad/s\] (`sat(s/φ)`), or `None` for `sgn(s)`.
    pub boundary_layer: Option<Vec<Real>>,
    /// Sign of the switching term.
    pub sign: SwitchingSign,
    /// The nominal rigid-body model `M₀, C₀, G₀`.
    pub nominal: ChainModelDyn,
    /// The nominal friction `F₀(q̇)`: Coulomb level \[N·m\] and viscous coefficient
    /// \[N·m·s/rad\] per joint.
    pub friction: (Vec<Real>, Vec<Real>),
}

/// Work space of [`SmcDyn::update_into`], sized once ([`SmcDynWork::new`]).
#[cfg(feature = "alloc")]
#[derive(Debug, Clone, PartialEq)]
pub struct SmcDynWork {
    /// The nominal model's workspace.
    pub data: ChainDataDyn,
    dqs: Vec<Real>,
    ddqs: Vec<Real>,
    f0: Vec<Real>,
}

#[cfg(feature = "alloc")]
impl SmcDynWork {
    /// For a chain of `n` joints.
    pub fn new(n: usize) -> Self {
        Self { data: ChainDataDyn::new(n), dqs: vec![0.0; n], ddqs: vec![0.0; n], f0: vec![0.0; n] }
    }
}

#[cfg(feature = "alloc")]
impl SmcDyn {
    /// Validated constructor: one value per joint of the nominal model in every vector, `c > 0`,
    /// `K_g, K_s ≥ 0`, `φ > 0`.
    pub fn new(
        (c, kg, ks): (Vec<Real>, Vec<Real>, Vec<Real>),
        boundary_layer: Option<Vec<Real>>,
        sign: SwitchingSign,
        nominal: ChainModelDyn,
        friction: (Vec<Real>, Vec<Real>),
    ) -> Result<Self, ParamError> {
        let n = nominal.dof();
        for (name, v) in
            [("c", &c), ("kg", &kg), ("ks", &ks), ("friction.coulomb", &friction.0), ("friction.viscous", &friction.1)]
        {
            if v.len() != n {
                return Err(ParamError::new(name, v.len() as Real, "one value per joint of the nominal model"));
            }
        }
        if let Some(phi) = boundary_layer.as_ref().filter(|phi| phi.len() != n) {
            return Err(ParamError::new("phi", phi.len() as Real, "one value per joint of the nominal model"));
        }
        validate_gains(&c, &kg, &ks, boundary_layer.as_ref())?;
        Ok(Self { c, kg, ks, boundary_layer, sign, nominal, friction })
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.c.len()
    }

    /// The command `u` and the surface `s` for the measured `(q, q̇)` and the reference
    /// `(q_d, q̇_d, q̈_d)` (eqs. 27–31), into `u` and `s`; allocates nothing.
    pub fn update_into(
        &self,
        w: &mut SmcDynWork,
        (q, dq): (&[Real], &[Real]),
        (q_ref, dq_ref, ddq_ref): (&[Real], &[Real], &[Real]),
        u: &mut [Real],
        s: &mut [Real],
    ) {
        let n = self.joints();
        // Eqs. (27)–(29): s = c e + ė, q̇_s = q̇_d + c e, q̈_s = q̈_d + c ė.
        for j in 0..n {
            (s[j], w.dqs[j], w.ddqs[j]) =
                surface_joint(self.c[j], q_ref[j] - q[j], dq_ref[j] - dq[j], dq_ref[j], ddq_ref[j]);
        }
        // Eq. (31): f₀ = M₀ q̈_s + C₀ q̇_s + G₀ + F₀(q̇), each product summed column by column as
        // nalgebra's matrix–vector product does for the fixed-size law.
        let mass = crate::dynamics::chain::heap::crba(&self.nominal, &mut w.data, q);
        mat_vec(mass, &w.ddqs, &mut w.f0);
        let coriolis = crate::dynamics::chain::heap::coriolis_matrix(&self.nominal, &mut w.data, q, dq);
        mat_vec_add(coriolis, &w.dqs, &w.f0, u);
        let g = crate::dynamics::chain::heap::gravity(&self.nominal, &mut w.data, q);
        for j in 0..n {
            let f0 = u[j] + g[j] + crate::actuator::joint_friction(self.friction.0[j], self.friction.1[j], dq[j]);
            let sigma = switching_joint(s[j], self.boundary_layer.as_ref().map(|phi| phi[j]));
            u[j] = sliding_command(f0, self.kg[j], self.ks[j], s[j], sigma, self.sign);
        }
    }
}

/// `y = A x` (`A` square, `n × n`), column by column: `y = A₀ x₀`, then `y += A_j x_j`.
#[cfg(feature = "alloc")]
fn mat_vec(a: &nalgebra::DMatrix<Real>, x: &[Real], y: &mut [Real]) {
    for (i, y) in y.iter_mut().enumerate() {
        *y = a[(i, 0)] * x[0];
    }
    for (j, &xj) in x.iter().enumerate().skip(1) {
        for (i, y) in y.iter_mut().enumerate() {
            *y += a[(i, j)] * xj;
        }
    }
}

/// `out = b + A x`, with `A x` formed as [`mat_vec`] does (`b + A x` in that order).
#[cfg(feature = "alloc")]
fn mat_vec_add(a: &nalgebra::DMatrix<Real>, x: &[Real], b: &[Real], out: &mut [Real]) {
    mat_vec(a, x, out);
    for (o, &b) in out.iter_mut().zip(b) {
        *o += b;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::dynamics::TwoLinkArm;

    pub(crate) fn sample() -> Sample<2> {
        Sample {
            t: 0.5,
            q: Vector::<2>::new(0.1, -0.2),
            dq: Vector::<2>::new(1.0, 0.5),
            q_ref: Vector::<2>::new(0.3, 0.1),
            dq_ref: Vector::<2>::new(0.0, 2.0),
            ddq_ref: Vector::<2>::new(-1.0, 0.25),
            q_ref_ahead: None,
        }
    }

    pub(crate) fn law(sign: SwitchingSign) -> SlidingModeLaw<2, TwoLinkArm> {
        SlidingModeLaw {
            surface: SlidingSurface { c: Vector::<2>::new(6.0, 6.0) },
            kg: Vector::<2>::new(30.0, 30.0),
            ks: Vector::<2>::new(1.0, 1.0),
            switching: Switching::Sign,
            sign,
            nominal: NominalModel {
                model: TwoLinkArm::seed000(),
                friction: Friction::new([0.2, 0.2], [0.0, 0.0]).unwrap(),
            },
        }
    }

    /// Eq. (28), (29), (31) computed by hand with the explicit 2-link formulas.
    #[test]
    fn matches_hand_computed_law() {
        let y = sample();
        let (m1, m2, l1, l2, g) = (3.0f64, 2.0f64, 0.8f64, 1.0f64, 10.0f64);
        let e = [0.2, 0.3];
        let de = [-1.0, 1.5];
        let s = [6.0 * e[0] + de[0], 6.0 * e[1] + de[1]];
        let dqs = [0.0 + 6.0 * e[0], 2.0 + 6.0 * e[1]];
        let ddqs = [-1.0 + 6.0 * de[0], 0.25 + 6.0 * de[1]];
        let (q1, q2, v1, v2) = (0.1f64, -0.2f64, 1.0, 0.5);
        let m11 = (m1 + m2) * l1 * l1 + m2 * l2 * l2 + 2.0 * m2 * l1 * l2 * q2.cos();
        let m12 = m2 * l2 * l2 + m2 * l1 * l2 * q2.cos();
        let m22 = m2 * l2 * l2;
        let h = m2 * l1 * l2 * q2.sin();
        let (c11, c12, c21) = (-h * v2, -h * (v1 + v2), h * v1);
        let g1 = (m1 + m2) * l1 * g * q1.cos() + m2 * l2 * g * (q1 + q2).cos();
        let g2 = m2 * l2 * g * (q1 + q2).cos();
        let f0 = [
            m11 * ddqs[0] + m12 * ddqs[1] + c11 * dqs[0] + c12 * dqs[1] + g1 + 0.2 * 1.0,
            m12 * ddqs[0] + m22 * ddqs[1] + c21 * dqs[0] + g2 + 0.2 * 1.0,
        ];
        let want = [f0[0] + 30.0 * s[0] + s[0].signum(), f0[1] + 30.0 * s[1] + s[1].signum()];
        let (u, sv) = law(SwitchingSign::Plus).ideal(&y);
        for j in 0..2 {
            assert!((sv[j] - s[j]).abs() < 1e-12);
            assert!((u[j] - want[j]).abs() < 1e-10, "joint {j}: {} vs {}", u[j], want[j]);
        }
        let (up, _) = law(SwitchingSign::AsPrinted).ideal(&y);
        for j in 0..2 {
            assert!((up[j] - (want[j] - 2.0 * s[j].signum())).abs() < 1e-10);
        }
    }

    #[test]
    fn boundary_layer_is_linear_inside() {
        let mut l = law(SwitchingSign::Plus);
        let y = sample();
        let (u_sign, s) = l.ideal(&y);
        l.switching = Switching::BoundaryLayer(Vector::<2>::new(1e3, 1e3));
        let (u_bl, _) = l.ideal(&y);
        for j in 0..2 {
            let expect = u_sign[j] - s[j].signum() + s[j] / 1e3;
            assert!((u_bl[j] - expect).abs() < 1e-10);
        }
    }
}
