//! The rigid-body algorithms over a [`ChainModel`] and its [`ChainData`] workspace.
//!
//! Featherstone, *Rigid Body Dynamics Algorithms* (2008): RNEA §5.3, CRBA §6.2, ABA §7.3; the
//! Coriolis matrix follows Echeandia & Wensing, "Numerical methods to compute the Coriolis matrix
//! and Christoffel symbols for rigid-body systems", J. Comput. Nonlinear Dyn. 16 (2021), which is
//! also Pinocchio's `computeCoriolisMatrix`. RNEA, ABA and CRBA work in the bodies' local frames,
//! the Coriolis matrix and the Jacobian in the base frame.
use crate::Real;

use super::spatial::{Force, Inertia, Motion, Se3, V3, skew};
use super::view::{AbaRef, ChainRef, KinematicsRef, RneaRef};
use super::{AbaData, ChainData, ChainModel, JointKind, RneaData};
use crate::{Matrix, Vector};
use core::ops::IndexMut;
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector6};

/// Motion subspace `S_i` of joint `i` (a unit twist in the joint frame).
#[inline(always)]
fn subspace(model: &ChainRef, i: usize) -> Motion {
    match model.kind[i] {
        JointKind::Revolute => Motion { lin: V3::zeros(), ang: model.axis[i] },
        JointKind::Prismatic => Motion { lin: model.axis[i], ang: V3::zeros() },
    }
}

/// `S_iᵀ f` without forming the product.
#[inline(always)]
fn project(model: &ChainRef, i: usize, f: &Force) -> Real {
    match model.kind[i] {
        JointKind::Revolute => model.axis[i].dot(&f.ang),
        JointKind::Prismatic => model.axis[i].dot(&f.lin),
    }
}

/// RNEA over views (every algorithm of this module is written once, over [`ChainRef`] and the
/// workspace views; the fixed-size functions below and the heap-sized ones of
/// [`ChainModelDyn`](super::ChainModelDyn) call these). `v`, `a` unused where `use_v`, `use_a`
/// are false.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn rnea_ref(
    model: &ChainRef,
    data: &mut RneaRef,
    q: &[Real],
    v: &[Real],
    a: &[Real],
    use_v: bool,
    use_a: bool,
    use_g: bool,
) {
    let n = model.len();
    let a0 = Motion { lin: if use_g { -model.gravity } else { V3::zeros() }, ang: V3::zeros() };
    for i in 0..n {
        let x = model.joint_placement(i, q[i]);
        data.li_m_i[i] = x;
        let s = subspace(model, i);
        let (vp, ap) = match model.parent[i] {
            Some(p) => (data.v[p], data.a[p]),
            None => (Motion::ZERO, a0),
        };
        let mut ai = x.act_inv_motion(&ap);
        if use_a {
            ai = ai.add(&s.scale(a[i]));
        }
        let y = &model.inertia[i];
        if use_v {
            let vj = s.scale(v[i]);
            let vi = x.act_inv_motion(&vp).add(&vj);
            ai = ai.add(&vi.cross(&vj));
            data.v[i] = vi;
            data.f[i] = y.mul(&ai).add(&vi.cross_force(&y.mul(&vi)));
        } else {
            data.f[i] = y.mul(&ai);
        }
        data.a[i] = ai;
    }
    for i in (0..n).rev() {
        let f = data.f[i];
        data.tau[i] = project(model, i, &f) + if use_a { model.armature[i] * a[i] } else { 0.0 };
        if let Some(p) = model.parent[i] {
            let fp = data.li_m_i[i].act_force(&f);
            data.f[p] = data.f[p].add(&fp);
        }
    }
}

/// Inverse dynamics by the recursive Newton–Euler algorithm:
/// `τ = M(q) q̈ + C(q, q̇) q̇ + G(q)` (armature included, friction not). Result in `data.rnea.tau`.
///
/// `q`: joint positions \[rad | m\], `v`: velocities, `a`: accelerations (dimension `N`).
#[inline]
pub fn rnea<'d, const N: usize>(
    model: &ChainModel<N>,
    data: &'d mut ChainData<N>,
    q: &Vector<N>,
    v: &Vector<N>,
    a: &Vector<N>,
) -> &'d Vector<N> {
    rnea_ref(&model.view(), &mut data.rnea.view_mut(), q.as_slice(), v.as_slice(), a.as_slice(), true, true, true);
    &data.rnea.tau
}

/// Nonlinear effects `C(q, q̇) q̇ + G(q)` (RNEA with `q̈ = 0`). Result in `data.rnea.tau`.
#[inline]
pub fn nonlinear_effects<'d, const N: usize>(
    model: &ChainModel<N>,
    data: &'d mut ChainData<N>,
    q: &Vector<N>,
    v: &Vector<N>,
) -> &'d Vector<N> {
    rnea_ref(&model.view(), &mut data.rnea.view_mut(), q.as_slice(), v.as_slice(), &[], true, false, true);
    &data.rnea.tau
}

/// Coriolis and centripetal torques `C(q, q̇) q̇` (RNEA without gravity and with `q̈ = 0`).
#[inline]
pub fn coriolis_torque<'d, const N: usize>(
    model: &ChainModel<N>,
    data: &'d mut ChainData<N>,
    q: &Vector<N>,
    v: &Vector<N>,
) -> &'d Vector<N> {
    rnea_ref(&model.view(), &mut data.rnea.view_mut(), q.as_slice(), v.as_slice(), &[], true, false, false);
    &data.rnea.tau
}

/// Gravity torques `G(q)` (RNEA with `q̇ = q̈ = 0`). Result in `data.rnea.tau`.
#[inline]
pub fn gravity<'d, const N: usize>(model: &ChainModel<N>, data: &'d mut ChainData<N>, q: &Vector<N>) -> &'d Vector<N> {
    rnea_ref(&model.view(), &mut data.rnea.view_mut(), q.as_slice(), &[], &[], false, false, true);
    &data.rnea.tau
}

/// [`gravity`] with only the RNEA's own workspace [`RneaData`].
#[inline]
pub fn gravity_with<'d, const N: usize>(
    model: &ChainModel<N>,
    data: &'d mut RneaData<N>,
    q: &Vector<N>,
) -> &'d Vector<N> {
    rnea_ref(&model.view(), &mut data.view_mut(), q.as_slice(), &[], &[], false, false, true);
    &data.tau
}

/// [`rnea`] with only the RNEA's own workspace [`RneaData`].
#[inline]
pub fn rnea_with<'d, const N: usize>(
    model: &ChainModel<N>,
    data: &'d mut RneaData<N>,
    q: &Vector<N>,
    v: &Vector<N>,
    a: &Vector<N>,
) -> &'d Vector<N> {
    rnea_ref(&model.view(), &mut data.view_mut(), q.as_slice(), v.as_slice(), a.as_slice(), true, true, true);
    &data.tau
}

/// Forward kinematics over views: `li_m_i` (body in parent) and `o_m_i` (body in base) at `q`.
#[inline(always)]
pub(crate) fn forward_kinematics_ref(model: &ChainRef, data: &mut KinematicsRef, q: &[Real]) {
    for i in 0..model.len() {
        let x = model.joint_placement(i, q[i]);
        data.li_m_i[i] = x;
        data.o_m_i[i] = match model.parent[i] {
            Some(p) => data.o_m_i[p].compose(&x),
            None => x,
        };
    }
}

/// Forward kinematics: `data.li_m_i` (body in parent) and `data.o_m_i` (body in base) at `q`.
#[inline]
pub fn forward_kinematics<const N: usize>(model: &ChainModel<N>, data: &mut ChainData<N>, q: &Vector<N>) {
    forward_kinematics_ref(&model.view(), &mut data.kinematics().0, q.as_slice());
}

/// Forward kinematics, then the placement of the tool frame of the model in the base frame.
#[inline]
pub fn tool_placement<const N: usize>(model: &ChainModel<N>, data: &mut ChainData<N>, q: &Vector<N>) -> Se3 {
    forward_kinematics(model, data, q);
    data.o_m_i[model.tool_body].compose(&model.tool)
}

/// Forward kinematics, then the base-frame twist columns `S_i` (`data.s_world`).
#[inline(always)]
fn world_columns(model: &ChainRef, data: &mut KinematicsRef, q: &[Real]) {
    forward_kinematics_ref(model, data, q);
    for i in 0..model.len() {
        let x = &data.o_m_i[i];
        let a = x.rot * model.axis[i];
        data.s_world[i] = match model.kind[i] {
            JointKind::Revolute => Motion { lin: x.trans.cross(&a), ang: a },
            JointKind::Prismatic => Motion { lin: a, ang: V3::zeros() },
        };
    }
}

/// CRBA over views, into any `n × n` matrix `mass`.
///
/// A serial chain of up to `2B` joints (the fixed-size path: `B = N`) takes Pinocchio's backward
/// pass: at joint `i` every column `c ≥ i`, `F_c = X … Ycrb_c S_c`, is projected on `S_i` and
/// carried to the parent together, two columns per step in the lanes of one register
/// ([`crba_chain`]); a tree, or a longer chain, goes column by column ([`crba_by_column`]). Every
/// column goes through the same operations in the same order either way (those of
/// [`Inertia::mul`], [`Se3::act_force`] and the dot product of `project`), so both give the same
/// bits.
#[inline(always)]
pub(crate) fn crba_ref<M: IndexMut<(usize, usize), Output = Real>, const B: usize>(
    model: &ChainRef,
    data: &mut KinematicsRef,
    q: &[Real],
    mass: &mut M,
) {
    let n = model.len();
    for i in 0..n {
        data.li_m_i[i] = model.joint_placement(i, q[i]);
        data.ycrb[i] = model.inertia[i];
    }
    let chain = model.parent.iter().enumerate().all(|(i, p)| *p == i.checked_sub(1));
    if chain && n <= 2 * B {
        crba_chain::<M, B>(model, data, mass);
    } else {
        crba_by_column(model, data, mass);
    }
}

/// Two lanes of `(m_0 v_0 + m_1 v_1) + m_2 v_2`: a row of nalgebra's `Matrix3 * Vector3`, in its
/// order, for two vectors at once.
#[inline(always)]
fn row2(m0: Real, m1: Real, m2: Real, v0: [Real; 2], v1: [Real; 2], v2: [Real; 2]) -> [Real; 2] {
    [(m0 * v0[0] + m1 * v1[0]) + m2 * v2[0], (m0 * v0[1] + m1 * v1[1]) + m2 * v2[1]]
}

/// Two lanes of `x + (p u − q w)`: a row of the angular part of [`Se3::act_force`],
/// `R n + t × (R f)`, in its order.
#[inline(always)]
fn add_cross2(x: [Real; 2], p: Real, u: [Real; 2], q: Real, w: [Real; 2]) -> [Real; 2] {
    [x[0] + (p * u[0] - q * w[0]), x[1] + (p * u[1] - q * w[1])]
}

/// The backward pass of [`crba_ref`] for a serial chain (`parent[i] = i − 1`) of `n ≤ 2B`
/// joints. Column `c`'s force is held in lane `c % 2` of pair `c / 2`: `fl[r][c / 2]`,
/// `fa[r][c / 2]` its linear and angular components. At joint `i` the pairs from `i / 2` on are
/// carried to the parent; a lane of a column below `i` (not yet formed) or beyond `n` (padding)
/// is carried too, and overwritten or never read.
#[inline(always)]
fn crba_chain<M: IndexMut<(usize, usize), Output = Real>, const B: usize>(
    model: &ChainRef,
    data: &mut KinematicsRef,
    mass: &mut M,
) {
    let n = model.len();
    let mut fl = [[[0.0; 2]; B]; 3];
    let mut fa = [[[0.0; 2]; B]; 3];
    let pairs = n.div_ceil(2);
    for i in (0..n).rev() {
        let y = data.ycrb[i];
        let f = y.mul(&subspace(model, i));
        let (pi, li) = (i / 2, i % 2);
        for r in 0..3 {
            fl[r][pi][li] = f.lin[r];
            fa[r][pi][li] = f.ang[r];
        }
        let a = model.axis[i];
        let s = match model.kind[i] {
            JointKind::Revolute => &fa,
            JointKind::Prismatic => &fl,
        };
        let col = |c: usize| (a.x * s[0][c / 2][c % 2] + a.y * s[1][c / 2][c % 2]) + a.z * s[2][c / 2][c % 2];
        mass[(i, i)] = col(i) + model.armature[i];
        for c in i + 1..n {
            let m = col(c);
            mass[(i, c)] = m;
            mass[(c, i)] = m;
        }
        if i == 0 {
            break;
        }
        let x = data.li_m_i[i];
        data.ycrb[i - 1] = data.ycrb[i - 1].add(&x.act_inertia(&y));
        let (r, t) = (&x.rot, &x.trans);
        for k in pi..pairs {
            let (l0, l1, l2) = (fl[0][k], fl[1][k], fl[2][k]);
            let (g0, g1, g2) = (fa[0][k], fa[1][k], fa[2][k]);
            let n0 = row2(r[(0, 0)], r[(0, 1)], r[(0, 2)], l0, l1, l2);
            let n1 = row2(r[(1, 0)], r[(1, 1)], r[(1, 2)], l0, l1, l2);
            let n2 = row2(r[(2, 0)], r[(2, 1)], r[(2, 2)], l0, l1, l2);
            fa[0][k] = add_cross2(row2(r[(0, 0)], r[(0, 1)], r[(0, 2)], g0, g1, g2), t.y, n2, t.z, n1);
            fa[1][k] = add_cross2(row2(r[(1, 0)], r[(1, 1)], r[(1, 2)], g0, g1, g2), t.z, n0, t.x, n2);
            fa[2][k] = add_cross2(row2(r[(2, 0)], r[(2, 1)], r[(2, 2)], g0, g1, g2), t.x, n1, t.y, n0);
            (fl[0][k], fl[1][k], fl[2][k]) = (n0, n1, n2);
        }
    }
}

/// The CRBA's backward pass column by column (each column's force carried to the root before the
/// next), after the forward pass of [`crba_ref`]: any tree, any size.
fn crba_by_column<M: IndexMut<(usize, usize), Output = Real>>(
    model: &ChainRef,
    data: &mut KinematicsRef,
    mass: &mut M,
) {
    let n = model.len();
    for i in (0..n).rev() {
        let mut f = data.ycrb[i].mul(&subspace(model, i));
        mass[(i, i)] = project(model, i, &f) + model.armature[i];
        let mut j = i;
        while let Some(p) = model.parent[j] {
            f = data.li_m_i[j].act_force(&f);
            let mji = project(model, p, &f);
            mass[(p, i)] = mji;
            mass[(i, p)] = mji;
            j = p;
        }
        if let Some(p) = model.parent[i] {
            let y = data.li_m_i[i].act_inertia(&data.ycrb[i]);
            data.ycrb[p] = data.ycrb[p].add(&y);
        }
    }
}

/// Mass matrix `M(q)` by the composite-rigid-body algorithm (armature on the diagonal), full
/// symmetric, in `data.mass`. Composite inertias are accumulated in the bodies' local frames and
/// each column's force is carried up to the root (Featherstone §6.2); on a serial chain the
/// columns travel together, two per register, as in Pinocchio's backward pass, and on x86-64
/// with AVX2 the function runs as a copy compiled for it (the same operations, the same bits).
#[inline]
pub fn crba<'d, const N: usize>(model: &ChainModel<N>, data: &'d mut ChainData<N>, q: &Vector<N>) -> &'d Matrix<N> {
    #[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
    if std::is_x86_feature_detected!("avx2") {
        x86::crba_avx2(model, data, q);
        return &data.mass;
    }
    crba_fixed(model, data, q);
    &data.mass
}

#[inline(always)]
fn crba_fixed<const N: usize>(model: &ChainModel<N>, data: &mut ChainData<N>, q: &Vector<N>) {
    let (mut kin, mass, _) = data.kinematics();
    crba_ref::<_, N>(&model.view(), &mut kin, q.as_slice(), mass);
}

#[cfg(all(feature = "std", target_arch = "x86_64", not(dzlab_f32)))]
#[allow(unsafe_code)]
mod x86 {
    //! [`super::crba_fixed`] recompiled with AVX2 enabled (wider registers, three-operand
    //! instructions). No fused multiply–add: every operation rounds as in the baseline build, so
    //! the bits are the same.
    use super::*;

    #[target_feature(enable = "avx2")]
    fn crba_avx2_impl<const N: usize>(model: &ChainModel<N>, data: &mut ChainData<N>, q: &Vector<N>) {
        crba_fixed(model, data, q);
    }

    /// Callers check `is_x86_feature_detected!("avx2")` first.
    #[inline(always)]
    pub(super) fn crba_avx2<const N: usize>(model: &ChainModel<N>, data: &mut ChainData<N>, q: &Vector<N>) {
        // SAFETY: the caller has confirmed AVX2 at run time.
        unsafe { crba_avx2_impl(model, data, q) }
    }
}

#[inline(always)]
fn m6(v: &Motion) -> Vector6<Real> {
    Vector6::new(v.lin.x, v.lin.y, v.lin.z, v.ang.x, v.ang.y, v.ang.z)
}

#[inline(always)]
fn blocks(a: &Matrix3<Real>, b: &Matrix3<Real>, c: &Matrix3<Real>, d: &Matrix3<Real>) -> Matrix6<Real> {
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(a);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(b);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(c);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(d);
    m
}

#[inline(always)]
fn inertia6(y: &Inertia) -> Matrix6<Real> {
    let hx = skew(&y.h);
    blocks(&(Matrix3::identity() * y.m), &(-hx), &hx, &y.i_o)
}

/// The Coriolis matrix over views, into any `n × n` matrix `coriolis`, with `icrb6`, `bcrb6`
/// (length `n`) as scratch.
#[inline(always)]
pub(crate) fn coriolis_matrix_ref<M: IndexMut<(usize, usize), Output = Real>>(
    model: &ChainRef,
    data: &mut KinematicsRef,
    q: &[Real],
    v: &[Real],
    coriolis: &mut M,
    icrb6: &mut [Matrix6<Real>],
    bcrb6: &mut [Matrix6<Real>],
) {
    let n = model.len();
    world_columns(model, data, q);
    for i in 0..n {
        let vj = data.s_world[i].scale(v[i]);
        let ov = match model.parent[i] {
            Some(p) => data.v_world[p].add(&vj),
            None => vj,
        };
        data.v_world[i] = ov;
        data.ds_world[i] = ov.cross(&data.s_world[i]);
        let y = data.o_m_i[i].act_inertia(&model.inertia[i]);
        let i6 = inertia6(&y);
        let (w, l) = (skew(&ov.ang), skew(&ov.lin));
        let z = Matrix3::zeros();
        let crm = blocks(&w, &l, &z, &w);
        let crf = blocks(&w, &z, &l, &w);
        let h = y.mul(&ov);
        let (fx, nx) = (skew(&h.lin), skew(&h.ang));
        let bar = blocks(&z, &(-fx), &(-fx), &(-nx));
        icrb6[i] = i6;
        bcrb6[i] = (crf * i6 - i6 * crm + bar) * 0.5;
    }
    for i in (0..n).rev() {
        let si = m6(&data.s_world[i]);
        let dsi = m6(&data.ds_world[i]);
        let f = icrb6[i] * dsi + bcrb6[i] * si;
        let g1 = icrb6[i] * si;
        let g2 = bcrb6[i].tr_mul(&si);
        coriolis[(i, i)] = si.dot(&f);
        let mut j = i;
        while let Some(p) = model.parent[j] {
            let sp = m6(&data.s_world[p]);
            let dsp = m6(&data.ds_world[p]);
            coriolis[(p, i)] = sp.dot(&f);
            coriolis[(i, p)] = g1.dot(&dsp) + g2.dot(&sp);
            j = p;
        }
        if let Some(p) = model.parent[i] {
            let (ic, bc) = (icrb6[i], bcrb6[i]);
            icrb6[p] += ic;
            bcrb6[p] += bc;
        }
    }
}

/// Coriolis matrix `C(q, q̇)` with `Ṁ − 2C` skew-symmetric and `C q̇` equal to the Coriolis and
/// centripetal torques, in `data.coriolis`:
///
/// `C = Σ_k J_kᵀ (I_k J̇_k + B_k J_k)`, `B(I, v) = ½ [(v×*) I − I (v×) + (I v)×̄*]`,
///
/// all in the base frame (`J_k` the body Jacobian columns, `J̇_k` their rates `v_j × S_j`).
pub fn coriolis_matrix<'d, const N: usize>(
    model: &ChainModel<N>,
    data: &'d mut ChainData<N>,
    q: &Vector<N>,
    v: &Vector<N>,
) -> &'d Matrix<N> {
    let mut icrb6 = [Matrix6::<Real>::zeros(); N];
    let mut bcrb6 = [Matrix6::<Real>::zeros(); N];
    let (mut kin, _, coriolis) = data.kinematics();
    coriolis_matrix_ref(&model.view(), &mut kin, q.as_slice(), v.as_slice(), coriolis, &mut icrb6, &mut bcrb6);
    &data.coriolis
}

/// ABA over views.
#[inline(always)]
pub(crate) fn aba_ref(model: &ChainRef, data: &mut AbaRef, q: &[Real], v: &[Real], tau: &[Real]) {
    let n = model.len();
    for i in 0..n {
        let x = model.joint_placement(i, q[i]);
        data.li_m_i[i] = x;
        let vj = subspace(model, i).scale(v[i]);
        let vi = match model.parent[i] {
            Some(p) => x.act_inv_motion(&data.v[p]).add(&vj),
            None => vj,
        };
        data.v[i] = vi;
        data.c[i] = vi.cross(&vj);
        let y = &model.inertia[i];
        data.ia[i] = y.to_articulated();
        data.pa[i] = vi.cross_force(&y.mul(&vi));
    }
    for i in (0..n).rev() {
        let s = subspace(model, i);
        let u_col = data.ia[i].mul(&s);
        let d = project(model, i, &u_col) + model.armature[i];
        let dinv = 1.0 / d;
        let u = tau[i] - project(model, i, &data.pa[i]);
        data.u_col[i] = u_col;
        data.d_inv[i] = dinv;
        data.u[i] = u;
        if let Some(p) = model.parent[i] {
            let ia_a = data.ia[i].sub_outer(&u_col, dinv);
            let pa = data.pa[i].add(&ia_a.mul(&data.c[i])).add(&u_col.scale(u * dinv));
            let x = data.li_m_i[i];
            let ia_p = x.act_articulated(&ia_a);
            data.ia[p].add_assign(&ia_p);
            let pa_p = x.act_force(&pa);
            data.pa[p] = data.pa[p].add(&pa_p);
        }
    }
    let a0 = Motion { lin: -model.gravity, ang: V3::zeros() };
    for i in 0..n {
        let ap = match model.parent[i] {
            Some(p) => data.a[p],
            None => a0,
        };
        let ai = data.li_m_i[i].act_inv_motion(&ap).add(&data.c[i]);
        let qdd = (data.u[i] - ai.dot(&data.u_col[i])) * data.d_inv[i];
        data.ddq[i] = qdd;
        data.a[i] = ai.add(&subspace(model, i).scale(qdd));
    }
}

/// Forward dynamics by the articulated-body algorithm: `q̈ = M⁻¹ (τ − C q̇ − G)` (armature
/// included), in `data.ddq`, with only the ABA's own workspace [`AbaData`].
#[inline]
pub fn aba_with<'d, const N: usize>(
    model: &ChainModel<N>,
    data: &'d mut AbaData<N>,
    q: &Vector<N>,
    v: &Vector<N>,
    tau: &Vector<N>,
) -> &'d Vector<N> {
    aba_ref(&model.view(), &mut data.view_mut(), q.as_slice(), v.as_slice(), tau.as_slice());
    &data.ddq
}

/// [`aba_with`] on the ABA part of a full workspace; the result is in `data.aba.ddq`.
#[inline]
pub fn aba<'d, const N: usize>(
    model: &ChainModel<N>,
    data: &'d mut ChainData<N>,
    q: &Vector<N>,
    v: &Vector<N>,
    tau: &Vector<N>,
) -> &'d Vector<N> {
    aba_with(model, &mut data.aba, q, v, tau)
}

/// The Jacobian over views, into any `6 × n` matrix `jac` (zeroed by the caller).
#[inline(always)]
pub(crate) fn jacobian_ref<M: IndexMut<(usize, usize), Output = Real>>(
    model: &ChainRef,
    data: &mut KinematicsRef,
    q: &[Real],
    body: usize,
    point: &V3,
    jac: &mut M,
) {
    world_columns(model, data, q);
    let p = data.o_m_i[body].act_point(point);
    let mut j = Some(body);
    while let Some(k) = j {
        let s = &data.s_world[k];
        let lin = s.lin + s.ang.cross(&p);
        for r in 0..3 {
            jac[(r, k)] = lin[r];
            jac[(r + 3, k)] = s.ang[r];
        }
        j = model.parent[k];
    }
}

/// Geometric Jacobian of a point of body `body` (coordinates `point` in the body frame), the
/// frame "local world aligned": rows 0–2 map `q̇` to the point's linear velocity in the base
/// frame \[m/s\], rows 3–5 to the body's angular velocity \[rad/s\]. Runs forward kinematics.
pub fn jacobian<const N: usize>(
    model: &ChainModel<N>,
    data: &mut ChainData<N>,
    q: &Vector<N>,
    body: usize,
    point: &V3,
) -> SMatrix<Real, 6, N> {
    let mut jac = SMatrix::<Real, 6, N>::zeros();
    jacobian_ref(&model.view(), &mut data.kinematics().0, q.as_slice(), body, point, &mut jac);
    jac
}

/// Jacobian of the model's tool frame origin (see [`jacobian`]).
pub fn tool_jacobian<const N: usize>(
    model: &ChainModel<N>,
    data: &mut ChainData<N>,
    q: &Vector<N>,
) -> SMatrix<Real, 6, N> {
    jacobian(model, data, q, model.tool_body, &model.tool.trans)
}
