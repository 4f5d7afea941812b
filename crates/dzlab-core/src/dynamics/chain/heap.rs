//! # Heap-sized chains: any joint count (`alloc` feature)
//!
//! [`ChainModelDyn`] holds the same per-joint arrays as [`ChainModel<N>`] in `Vec`s, so the joint
//! count is a run-time value (a 50- or 101-joint humanoid, a 1000-joint chain, without a stack
//! of `N`-sized arrays); [`ChainDataDyn`] is its workspace, allocated once by
//! [`ChainDataDyn::new`]. The functions of this module are the algorithms of the fixed-size
//! ones, called on the heap arrays: the very same code (written over the borrowed views,
//! [`ChainRef`] and its workspaces), so for a model of `N` joints both forms give the same bits. Vectors are slices of the model's length (a slice of
//! another length panics, as nalgebra's dimension checks do). After [`ChainDataDyn::new`] no call
//! allocates.
use crate::Real;

use super::ChainModel;
use super::algorithms::{aba_ref, coriolis_matrix_ref, crba_ref, forward_kinematics_ref, jacobian_ref, rnea_ref};
use super::model::{ChainError, DhLink, JointKind, dh_row};
use super::spatial::{ArticulatedInertia, Force, Inertia, Motion, Se3, V3};
use super::view::{
    AbaRef, ChainRef, KinematicsRef, RneaRef, chain_ref, first_singular_joint, kinematics_ref, validation_q,
};
use alloc::vec;
use alloc::vec::Vec;
use nalgebra::{DMatrix, Matrix6};

/// A rigid-body tree of one-DOF joints whose joint count is known at run time: the fields of
/// [`ChainModel`] (same meaning, units and conventions), each a `Vec` of the joint count.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainModelDyn {
    /// Parent joint of joint `i` (`None` = the fixed base), `parent[i] < i`.
    pub parent: Vec<Option<usize>>,
    /// Joint kinds.
    pub kind: Vec<JointKind>,
    /// Unit joint axes in the joint frames.
    pub axis: Vec<V3>,
    /// Joint placements at `q = 0` in the parent body.
    pub placement: Vec<Se3>,
    /// Body spatial inertias in the body frames.
    pub inertia: Vec<Inertia>,
    /// Armature per joint \[kg·m²\] or \[kg\], ≥ 0.
    pub armature: Vec<Real>,
    /// Viscous friction per joint \[N·m·s/rad\], ≥ 0.
    pub viscous: Vec<Real>,
    /// Coulomb friction per joint \[N·m\], ≥ 0.
    pub coulomb: Vec<Real>,
    /// Lower position limits (`−∞` for none).
    pub lower: Vec<Real>,
    /// Upper position limits (`+∞` for none).
    pub upper: Vec<Real>,
    /// Effort limits (`+∞` for none), > 0.
    pub effort: Vec<Real>,
    /// Velocity limits (`+∞` for none), > 0.
    pub velocity: Vec<Real>,
    /// Gravitational acceleration in the base frame \[m/s²\].
    pub gravity: V3,
    /// Tool frame in the frame of body `tool_body`.
    pub tool: Se3,
    /// The body the tool frame is fixed to.
    pub tool_body: usize,
}

impl ChainModelDyn {
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.parent.len()
    }

    /// The model's arrays, borrowed (panics when the arrays' lengths differ).
    #[inline]
    pub fn view(&self) -> ChainRef<'_> {
        let n = self.parent.len();
        let lens = [
            self.kind.len(),
            self.axis.len(),
            self.placement.len(),
            self.inertia.len(),
            self.armature.len(),
            self.viscous.len(),
            self.coulomb.len(),
            self.lower.len(),
            self.upper.len(),
            self.effort.len(),
            self.velocity.len(),
        ];
        assert!(lens.iter().all(|&l| l == n), "ChainModelDyn: arrays of different lengths");
        chain_ref!(self)
    }

    /// The heap form of a fixed-size model (same arrays).
    pub fn from_fixed<const N: usize>(m: &ChainModel<N>) -> Self {
        Self {
            parent: m.parent.to_vec(),
            kind: m.kind.to_vec(),
            axis: m.axis.to_vec(),
            placement: m.placement.to_vec(),
            inertia: m.inertia.to_vec(),
            armature: m.armature.to_vec(),
            viscous: m.viscous.to_vec(),
            coulomb: m.coulomb.to_vec(),
            lower: m.lower.to_vec(),
            upper: m.upper.to_vec(),
            effort: m.effort.to_vec(),
            velocity: m.velocity.to_vec(),
            gravity: m.gravity,
            tool: m.tool,
            tool_body: m.tool_body,
        }
    }

    /// The serial chain of a standard DH table of any length ([`ChainModel::from_dh`], the same
    /// rows), validated.
    pub fn from_dh(links: &[DhLink], base: Se3, tool: Se3, gravity: V3) -> Result<Self, ChainError> {
        let m = Self::from_dh_rows(links, base, tool, gravity)?;
        m.validate()?;
        Ok(m)
    }

    /// [`Self::from_dh`] without the model's validation (each row's own checks only): for a
    /// caller that validates the model once itself (`O(n³)`: the mass matrix's factorisation).
    pub fn from_dh_rows(links: &[DhLink], base: Se3, tool: Se3, gravity: V3) -> Result<Self, ChainError> {
        let n = links.len();
        let mut m = Self::from_fixed(&ChainModel::<0>::serial_template());
        m.parent = (0..n).map(|i| i.checked_sub(1)).collect();
        m.kind = links.iter().map(|l| l.kind).collect();
        m.axis = vec![V3::z(); n];
        m.armature = vec![0.0; n];
        m.viscous = vec![0.0; n];
        m.coulomb = vec![0.0; n];
        m.lower = vec![Real::NEG_INFINITY; n];
        m.upper = vec![Real::INFINITY; n];
        m.effort = vec![Real::INFINITY; n];
        m.velocity = vec![Real::INFINITY; n];
        m.gravity = gravity;
        m.tool_body = n.saturating_sub(1);
        let mut prev_post = base;
        for (i, l) in links.iter().enumerate() {
            let (placement, inertia, post) = dh_row(i, l, &prev_post)?;
            m.placement.push(placement);
            m.inertia.push(inertia);
            prev_post = post;
        }
        m.tool = prev_post.compose(&tool);
        Ok(m)
    }

    /// The fixed-size form of these arrays, or `None` when the model does not have `N` joints.
    pub fn to_fixed<const N: usize>(&self) -> Option<ChainModel<N>> {
        if self.dof() != N {
            return None;
        }
        let m = self.view();
        let arr = |v: &[Real]| -> [Real; N] { core::array::from_fn(|i| v[i]) };
        Some(ChainModel {
            parent: core::array::from_fn(|i| m.parent[i]),
            kind: core::array::from_fn(|i| m.kind[i]),
            axis: core::array::from_fn(|i| m.axis[i]),
            placement: core::array::from_fn(|i| m.placement[i]),
            inertia: core::array::from_fn(|i| m.inertia[i]),
            armature: arr(m.armature),
            viscous: arr(m.viscous),
            coulomb: arr(m.coulomb),
            lower: arr(m.lower),
            upper: arr(m.upper),
            effort: arr(m.effort),
            velocity: arr(m.velocity),
            gravity: m.gravity,
            tool: m.tool,
            tool_body: m.tool_body,
        })
    }

    /// [`ChainModel::validate`] of these arrays.
    pub fn validate(&self) -> Result<(), ChainError> {
        self.validate_accepting(|_| false)
    }

    /// [`ChainModel::validate_accepting`] of these arrays (the mass-matrix test on the heap).
    pub fn validate_accepting(&self, accept_unphysical: impl Fn(usize) -> bool) -> Result<(), ChainError> {
        let n = self.dof();
        let mut data = ChainDataDyn::new(n);
        let mut q = vec![0.0; n];
        self.view().validate_accepting(accept_unphysical, |generic| {
            for (i, qi) in q.iter_mut().enumerate() {
                *qi = validation_q(i, generic);
            }
            let mm = crba(self, &mut data, &q).clone();
            let mut l = mm.clone();
            first_singular_joint(n, &mm, &mut l)
        })
    }
}

/// The workspace of every algorithm of this module for a model of `n` joints (the fields of
/// [`ChainData`](super::ChainData), [`RneaData`](super::RneaData) and
/// [`AbaData`](super::AbaData), heap-sized). Public fields hold the last results: `tau` after
/// [`rnea`] / [`gravity`], `ddq` after [`aba`], `mass` after [`crba`], `coriolis` after
/// [`coriolis_matrix`], `o_m_i` after [`forward_kinematics`], `jacobian` after [`jacobian`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChainDataDyn {
    /// RNEA: body placements in the parent body.
    pub rnea_li_m_i: Vec<Se3>,
    /// RNEA: body twists.
    pub rnea_v: Vec<Motion>,
    /// RNEA: body spatial accelerations.
    pub rnea_a: Vec<Motion>,
    /// RNEA: body forces.
    pub rnea_f: Vec<Force>,
    /// Joint torques of the last [`rnea`] or [`gravity`].
    pub tau: Vec<Real>,
    /// ABA: body placements in the parent body.
    pub aba_li_m_i: Vec<Se3>,
    /// ABA: body twists.
    pub aba_v: Vec<Motion>,
    /// ABA: body spatial accelerations.
    pub aba_a: Vec<Motion>,
    /// ABA: articulated inertias.
    pub ia: Vec<ArticulatedInertia>,
    /// ABA: articulated bias forces.
    pub pa: Vec<Force>,
    /// ABA: velocity-product accelerations.
    pub c: Vec<Motion>,
    /// ABA: `U_i = I^A_i S_i`.
    pub u_col: Vec<Force>,
    /// ABA: `1 / D_i`.
    pub d_inv: Vec<Real>,
    /// ABA: `u_i`.
    pub u: Vec<Real>,
    /// Joint accelerations of the last [`aba`].
    pub ddq: Vec<Real>,
    /// Kinematics: body placements in the parent body.
    pub li_m_i: Vec<Se3>,
    /// Kinematics: body placements in the base frame.
    pub o_m_i: Vec<Se3>,
    /// Joint twist columns in the base frame.
    pub s_world: Vec<Motion>,
    /// Their rates.
    pub ds_world: Vec<Motion>,
    /// Body twists in the base frame.
    pub v_world: Vec<Motion>,
    /// Composite inertias.
    pub ycrb: Vec<Inertia>,
    /// Mass matrix of the last [`crba`] (`n × n`).
    pub mass: DMatrix<Real>,
    /// Coriolis matrix of the last [`coriolis_matrix`] (`n × n`).
    pub coriolis: DMatrix<Real>,
    /// Jacobian of the last [`jacobian`] (`6 × n`).
    pub jacobian: DMatrix<Real>,
    icrb6: Vec<Matrix6<Real>>,
    bcrb6: Vec<Matrix6<Real>>,
}

impl ChainDataDyn {
    /// A zeroed workspace for `n` joints.
    pub fn new(n: usize) -> Self {
        Self {
            rnea_li_m_i: vec![Se3::IDENTITY; n],
            rnea_v: vec![Motion::ZERO; n],
            rnea_a: vec![Motion::ZERO; n],
            rnea_f: vec![Force::ZERO; n],
            tau: vec![0.0; n],
            aba_li_m_i: vec![Se3::IDENTITY; n],
            aba_v: vec![Motion::ZERO; n],
            aba_a: vec![Motion::ZERO; n],
            ia: vec![ArticulatedInertia::default(); n],
            pa: vec![Force::ZERO; n],
            c: vec![Motion::ZERO; n],
            u_col: vec![Force::ZERO; n],
            d_inv: vec![0.0; n],
            u: vec![0.0; n],
            ddq: vec![0.0; n],
            li_m_i: vec![Se3::IDENTITY; n],
            o_m_i: vec![Se3::IDENTITY; n],
            s_world: vec![Motion::ZERO; n],
            ds_world: vec![Motion::ZERO; n],
            v_world: vec![Motion::ZERO; n],
            ycrb: vec![Inertia::ZERO; n],
            mass: DMatrix::zeros(n, n),
            coriolis: DMatrix::zeros(n, n),
            jacobian: DMatrix::zeros(6, n),
            icrb6: vec![Matrix6::zeros(); n],
            bcrb6: vec![Matrix6::zeros(); n],
        }
    }

    /// Number of joints the workspace is sized for.
    pub fn dof(&self) -> usize {
        self.tau.len()
    }

    fn rnea_view(&mut self) -> RneaRef<'_> {
        RneaRef {
            li_m_i: &mut self.rnea_li_m_i,
            v: &mut self.rnea_v,
            a: &mut self.rnea_a,
            f: &mut self.rnea_f,
            tau: &mut self.tau,
        }
    }

    fn kinematics(&mut self) -> KinematicsRef<'_> {
        kinematics_ref!(self)
    }
}

/// Panics unless the model, the workspace and every vector have the same joint count.
#[inline]
fn sized<'a>(model: &'a ChainModelDyn, data: &ChainDataDyn, vectors: &[&[Real]]) -> ChainRef<'a> {
    let m = model.view();
    assert_eq!(data.dof(), m.len(), "ChainDataDyn sized for another joint count");
    assert!(vectors.iter().all(|v| v.len() == m.len()), "a joint vector of another length than the model's");
    m
}

/// [`rnea`](super::rnea) of a heap-sized model: `τ = M q̈ + C q̇ + G`, in `data.tau`.
pub fn rnea<'d>(model: &ChainModelDyn, data: &'d mut ChainDataDyn, q: &[Real], v: &[Real], a: &[Real]) -> &'d [Real] {
    let m = sized(model, data, &[q, v, a]);
    rnea_ref(&m, &mut data.rnea_view(), q, v, a, true, true, true);
    &data.tau
}

/// [`gravity`](super::gravity) of a heap-sized model: `G(q)`, in `data.tau`.
pub fn gravity<'d>(model: &ChainModelDyn, data: &'d mut ChainDataDyn, q: &[Real]) -> &'d [Real] {
    let m = sized(model, data, &[q]);
    rnea_ref(&m, &mut data.rnea_view(), q, &[], &[], false, false, true);
    &data.tau
}

/// [`aba`](super::aba) of a heap-sized model: `q̈ = M⁻¹ (τ − C q̇ − G)`, in `data.ddq`.
pub fn aba<'d>(model: &ChainModelDyn, data: &'d mut ChainDataDyn, q: &[Real], v: &[Real], tau: &[Real]) -> &'d [Real] {
    let m = sized(model, data, &[q, v, tau]);
    let mut view = AbaRef {
        li_m_i: &mut data.aba_li_m_i,
        v: &mut data.aba_v,
        a: &mut data.aba_a,
        ia: &mut data.ia,
        pa: &mut data.pa,
        c: &mut data.c,
        u_col: &mut data.u_col,
        d_inv: &mut data.d_inv,
        u: &mut data.u,
        ddq: &mut data.ddq,
    };
    aba_ref(&m, &mut view, q, v, tau);
    &data.ddq
}

/// [`crba`](super::crba) of a heap-sized model: `M(q)`, in `data.mass`.
pub fn crba<'d>(model: &ChainModelDyn, data: &'d mut ChainDataDyn, q: &[Real]) -> &'d DMatrix<Real> {
    let m = sized(model, data, &[q]);
    let mut mass = core::mem::replace(&mut data.mass, DMatrix::zeros(0, 0));
    crba_ref::<_, 16>(&m, &mut data.kinematics(), q, &mut mass);
    data.mass = mass;
    &data.mass
}

/// [`coriolis_matrix`](super::coriolis_matrix) of a heap-sized model: `C(q, q̇)`, in
/// `data.coriolis`.
pub fn coriolis_matrix<'d>(
    model: &ChainModelDyn,
    data: &'d mut ChainDataDyn,
    q: &[Real],
    v: &[Real],
) -> &'d DMatrix<Real> {
    let m = sized(model, data, &[q, v]);
    let mut coriolis = core::mem::replace(&mut data.coriolis, DMatrix::zeros(0, 0));
    let (mut icrb6, mut bcrb6) = (core::mem::take(&mut data.icrb6), core::mem::take(&mut data.bcrb6));
    coriolis_matrix_ref(&m, &mut data.kinematics(), q, v, &mut coriolis, &mut icrb6, &mut bcrb6);
    (data.coriolis, data.icrb6, data.bcrb6) = (coriolis, icrb6, bcrb6);
    &data.coriolis
}

/// [`forward_kinematics`](super::forward_kinematics) of a heap-sized model: `data.li_m_i` and
/// `data.o_m_i` at `q`.
pub fn forward_kinematics(model: &ChainModelDyn, data: &mut ChainDataDyn, q: &[Real]) {
    let m = sized(model, data, &[q]);
    forward_kinematics_ref(&m, &mut data.kinematics(), q);
}

/// [`tool_placement`](super::tool_placement) of a heap-sized model.
pub fn tool_placement(model: &ChainModelDyn, data: &mut ChainDataDyn, q: &[Real]) -> Se3 {
    forward_kinematics(model, data, q);
    data.o_m_i[model.tool_body].compose(&model.tool)
}

/// [`jacobian`](super::jacobian) of a heap-sized model (`6 × n`), in `data.jacobian`.
pub fn jacobian<'d>(
    model: &ChainModelDyn,
    data: &'d mut ChainDataDyn,
    q: &[Real],
    body: usize,
    point: &V3,
) -> &'d DMatrix<Real> {
    let m = sized(model, data, &[q]);
    let mut jac = core::mem::replace(&mut data.jacobian, DMatrix::zeros(0, 0));
    jac.fill(0.0);
    jacobian_ref(&m, &mut data.kinematics(), q, body, point, &mut jac);
    data.jacobian = jac;
    &data.jacobian
}

/// [`tool_jacobian`](super::tool_jacobian) of a heap-sized model.
pub fn tool_jacobian<'d>(model: &ChainModelDyn, data: &'d mut ChainDataDyn, q: &[Real]) -> &'d DMatrix<Real> {
    jacobian(model, data, q, model.tool_body, &model.tool.trans)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vector;
    use crate::dynamics::chain::spatial::{M3, rpy};
    use crate::dynamics::chain::{ChainData, ChainModel};

    /// A 7-joint tree with every kind of axis, prismatic joints and armature.
    fn tree() -> ChainModel<7> {
        let mut m = ChainModel::<7>::serial_template();
        m.parent = [None, Some(0), Some(1), Some(1), Some(3), Some(0), Some(5)];
        let axes = [V3::z(), V3::y(), V3::x(), V3::new(0.6, 0.0, 0.8), V3::z(), V3::new(0.0, -0.8, 0.6), V3::y()];
        for i in 0..7 {
            m.axis[i] = axes[i];
            m.kind[i] = if i == 4 { JointKind::Prismatic } else { JointKind::Revolute };
            m.placement[i] = Se3 { rot: rpy(0.1 * i as Real, -0.2, 0.3), trans: V3::new(0.1, 0.05 * i as Real, 0.2) };
            let c = V3::new(0.05, -0.02, 0.1 + 0.01 * i as Real);
            let i_c = M3::from_diagonal(&V3::new(0.02, 0.03, 0.025)) * (1.0 + i as Real);
            m.inertia[i] = Inertia::from_com(1.0 + 0.3 * i as Real, c, i_c);
            m.armature[i] = 0.01 * i as Real;
        }
        m.tool_body = 6;
        m.tool = Se3 { rot: M3::identity(), trans: V3::new(0.0, 0.0, 0.12) };
        m.validate().unwrap();
        m
    }

    /// The heap form computes what the fixed-size form computes, bit for bit (one code).
    #[test]
    fn heap_chain_equals_fixed_chain_bit_for_bit() {
        let fixed = tree();
        let heap = ChainModelDyn::from_fixed(&fixed);
        heap.validate().unwrap();
        assert_eq!(heap.to_fixed::<7>(), Some(fixed));
        assert_eq!(heap.to_fixed::<6>(), None);
        let mut fd = ChainData::<7>::new();
        let mut hd = ChainDataDyn::new(7);
        for k in 0..20 {
            let t = k as Real;
            let q = Vector::<7>::from_fn(|i, _| (0.7 * t + i as Real).sin() * 2.0);
            let v = Vector::<7>::from_fn(|i, _| (1.3 * t - i as Real).cos() * 3.0);
            let a = Vector::<7>::from_fn(|i, _| (0.4 * t * i as Real).sin() * 5.0);
            let (qs, vs, as_) = (q.as_slice(), v.as_slice(), a.as_slice());
            let bits = |x: &[Real]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(super::super::rnea(&fixed, &mut fd, &q, &v, &a).as_slice()),
                bits(rnea(&heap, &mut hd, qs, vs, as_))
            );
            assert_eq!(bits(super::super::gravity(&fixed, &mut fd, &q).as_slice()), bits(gravity(&heap, &mut hd, qs)));
            assert_eq!(
                bits(super::super::aba(&fixed, &mut fd, &q, &v, &a).as_slice()),
                bits(aba(&heap, &mut hd, qs, vs, as_))
            );
            assert_eq!(
                bits(super::super::crba(&fixed, &mut fd, &q).as_slice()),
                bits(crba(&heap, &mut hd, qs).as_slice())
            );
            assert_eq!(
                bits(super::super::coriolis_matrix(&fixed, &mut fd, &q, &v).as_slice()),
                bits(coriolis_matrix(&heap, &mut hd, qs, vs).as_slice())
            );
            assert_eq!(
                bits(super::super::tool_jacobian(&fixed, &mut fd, &q).as_slice()),
                bits(tool_jacobian(&heap, &mut hd, qs).as_slice())
            );
            let (pf, ph) = (super::super::tool_placement(&fixed, &mut fd, &q), tool_placement(&heap, &mut hd, qs));
            assert_eq!(bits(pf.rot.as_slice()), bits(ph.rot.as_slice()));
            assert_eq!(bits(pf.trans.as_slice()), bits(ph.trans.as_slice()));
        }
    }

    /// A long chain needs no stack of its size: a 1000-joint serial arm validates, and its
    /// ABA inverts its RNEA.
    #[test]
    fn a_thousand_joint_chain_runs_on_the_heap() {
        let n: usize = 1000;
        let f = ChainModel::<1>::serial_template();
        let mut m = ChainModelDyn::from_fixed(&f);
        m.parent = (0..n).map(|i| i.checked_sub(1)).collect();
        m.kind = vec![JointKind::Revolute; n];
        m.axis = (0..n).map(|i| if i % 2 == 0 { V3::z() } else { V3::y() }).collect();
        m.placement = (0..n)
            .map(|i| Se3 { rot: M3::identity(), trans: V3::new(if i == 0 { 0.0 } else { 0.01 }, 0.0, 0.0) })
            .collect();
        m.inertia = (0..n).map(|_| Inertia::from_com(0.01, V3::new(0.005, 0.0, 0.0), M3::identity() * 1e-6)).collect();
        for v in [&mut m.armature, &mut m.viscous, &mut m.coulomb] {
            *v = vec![0.0; n];
        }
        m.armature = vec![1e-4; n];
        m.lower = vec![Real::NEG_INFINITY; n];
        m.upper = vec![Real::INFINITY; n];
        m.effort = vec![Real::INFINITY; n];
        m.velocity = vec![Real::INFINITY; n];
        m.tool_body = n - 1;
        m.validate().unwrap();
        let mut d = ChainDataDyn::new(n);
        let q: Vec<Real> = (0..n).map(|i| 0.01 * (i as Real).sin()).collect();
        let v: Vec<Real> = (0..n).map(|i| 0.1 * (i as Real).cos()).collect();
        let tau: Vec<Real> = (0..n).map(|i| 1e-3 * ((i % 7) as Real - 3.0)).collect();
        let ddq = aba(&m, &mut d, &q, &v, &tau).to_vec();
        assert!(ddq.iter().all(|x| x.is_finite()));
        let back = rnea(&m, &mut d, &q, &v, &ddq);
        let scale = tau.iter().fold(0.0 as Real, |s, x| s.max(x.abs()));
        let err = back.iter().zip(&tau).fold(0.0 as Real, |s, (a, b)| s.max((a - b).abs()));
        assert!(err < 1e-8 * scale, "RNEA(ABA(tau)) - tau = {err}");
    }

    #[test]
    #[should_panic(expected = "another length")]
    fn a_vector_of_another_length_is_refused() {
        let heap = ChainModelDyn::from_fixed(&tree());
        let mut d = ChainDataDyn::new(7);
        let _ = gravity(&heap, &mut d, &[0.0; 6]);
    }
}
