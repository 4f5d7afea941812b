//! Borrowed views of a chain model and of its workspaces, of any joint count.
//!
//! The rigid-body algorithms ([`super::algorithms`]) are written once, over these views: a
//! [`ChainRef`] borrows the per-joint arrays of a fixed-size [`ChainModel<N>`] (on the stack, the
//! form every controller and plant of dzlab uses up to 7 joints) or of a heap-sized
//! [`ChainModelDyn`](super::ChainModelDyn) (`alloc` feature: any joint count, e.g. Tiago dual's
//! 101), and the `*Ref` workspaces borrow the arrays of [`RneaData`], [`AbaData`] and
//! [`ChainData`] or of their heap-sized forms. Both forms therefore compute the same numbers, bit
//! for bit, by the same code.
use crate::Real;

use super::model::{ChainError, JointKind, inertia_is_physical};
use super::spatial::{ArticulatedInertia, Force, Inertia, M3, Motion, Se3, V3, axis_rotation};
use super::{AbaData, ChainData, ChainModel, RneaData};
use crate::math::sin_cos;
use core::ops::IndexMut;

/// `r` with its columns `CI`, `CJ` turned by the angle of sine `s` and cosine `c` (`r` times a
/// rotation about the third base axis); the column indices are constants, so each case compiles
/// to straight-line code.
#[inline(always)]
fn turn_columns<const CI: usize, const CJ: usize>(r: &M3, s: Real, c: Real) -> M3 {
    let mut out = *r;
    for row in 0..3 {
        out[(row, CI)] = c * r[(row, CI)] + s * r[(row, CJ)];
        out[(row, CJ)] = -s * r[(row, CI)] + c * r[(row, CJ)];
    }
    out
}

/// The per-joint arrays of a chain model, borrowed (see [`ChainModel`] for each field's meaning
/// and units). Every slice has the model's joint count.
#[derive(Debug, Clone, Copy)]
pub struct ChainRef<'a> {
    /// Parent joint of each joint (`None` = the fixed base).
    pub parent: &'a [Option<usize>],
    /// Joint kinds.
    pub kind: &'a [JointKind],
    /// Unit joint axes in the joint frames.
    pub axis: &'a [V3],
    /// Joint placements at `q = 0` in the parent body.
    pub placement: &'a [Se3],
    /// Body spatial inertias in the body frames.
    pub inertia: &'a [Inertia],
    /// Armature per joint.
    pub armature: &'a [Real],
    /// Viscous friction per joint.
    pub viscous: &'a [Real],
    /// Coulomb friction per joint.
    pub coulomb: &'a [Real],
    /// Lower position limits.
    pub lower: &'a [Real],
    /// Upper position limits.
    pub upper: &'a [Real],
    /// Effort limits.
    pub effort: &'a [Real],
    /// Velocity limits.
    pub velocity: &'a [Real],
    /// Gravitational acceleration in the base frame \[m/s²\].
    pub gravity: V3,
    /// Tool frame in the frame of body `tool_body`.
    pub tool: Se3,
    /// The body the tool frame is fixed to.
    pub tool_body: usize,
}

impl<'a> ChainRef<'a> {
    /// Number of joints.
    #[inline(always)]
    pub fn len(&self) -> usize {
        self.parent.len()
    }

    /// Whether the model has no joint.
    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    /// Joint `i`'s motion `(R, p)` relative to its frame at `q_i = 0`, composed with its placement:
    /// the placement of body `i` in its parent body at position `q_i`.
    #[inline(always)]
    pub fn joint_placement(&self, i: usize, q: Real) -> Se3 {
        let pl = &self.placement[i];
        match self.kind[i] {
            JointKind::Revolute => {
                let (s, c) = sin_cos(q);
                let a = &self.axis[i];
                // An axis along ±x, ±y or ±z (the usual case) turns two columns of the placement.
                let k = if a.y == 0.0 && a.z == 0.0 {
                    0
                } else if a.x == 0.0 && a.z == 0.0 {
                    1
                } else if a.x == 0.0 && a.y == 0.0 {
                    2
                } else {
                    return Se3 { rot: pl.rot * axis_rotation(a, s, c), trans: pl.trans };
                };
                let s = s * a[k];
                let rot = match k {
                    0 => turn_columns::<1, 2>(&pl.rot, s, c),
                    1 => turn_columns::<2, 0>(&pl.rot, s, c),
                    _ => turn_columns::<0, 1>(&pl.rot, s, c),
                };
                Se3 { rot, trans: pl.trans }
            }
            JointKind::Prismatic => Se3 { rot: pl.rot, trans: pl.trans + pl.rot * (self.axis[i] * q) },
        }
    }

    /// The checks of [`ChainModel::validate_accepting`] on the arrays; `singular_at(generic)`
    /// returns the first joint at which `M(q)` has no positive Cholesky pivot
    /// ([`first_singular_joint`]) at `q_i =` [`validation_q`]`(i, generic)`.
    pub(crate) fn validate_accepting(
        &self,
        accept_unphysical: impl Fn(usize) -> bool,
        mut singular_at: impl FnMut(bool) -> Option<usize>,
    ) -> Result<(), ChainError> {
        let n = self.len();
        for i in 0..n {
            if self.parent[i].is_some_and(|p| p >= i) {
                return Err(ChainError::BadParent { joint: i });
            }
            let norm = self.axis[i].norm();
            if !(norm.is_finite() && norm > 1e-12) {
                return Err(ChainError::ZeroAxis { joint: i });
            }
            if (norm - 1.0).abs() > 1e-9 {
                return Err(ChainError::BadJointParameter { joint: i, field: "axis (not unit length)" });
            }
            let pl = &self.placement[i];
            if !(pl.rot.iter().chain(pl.trans.iter()).all(|x| x.is_finite())) {
                return Err(ChainError::NonFinite { joint: i, field: "placement" });
            }
            let y = &self.inertia[i];
            if !(y.m.is_finite() && y.h.iter().chain(y.i_o.iter()).all(|x| x.is_finite())) {
                return Err(ChainError::NonFinite { joint: i, field: "inertia" });
            }
            let rotational_ok = accept_unphysical(i) || inertia_is_physical(y.m, &y.i_com());
            if y.m < 0.0 || !rotational_ok || (y.m == 0.0 && y.h.norm() > 0.0) {
                return Err(ChainError::BadInertia { joint: i });
            }
            let checks: [(&'static str, bool); 5] = [
                ("armature", self.armature[i] >= 0.0 && self.armature[i].is_finite()),
                ("viscous", self.viscous[i] >= 0.0 && self.viscous[i].is_finite()),
                ("coulomb", self.coulomb[i] >= 0.0 && self.coulomb[i].is_finite()),
                ("limits (lower > upper)", self.lower[i] <= self.upper[i]),
                ("effort/velocity limit", self.effort[i] > 0.0 && self.velocity[i] > 0.0),
            ];
            if let Some((field, _)) = checks.iter().find(|(_, ok)| !ok) {
                return Err(ChainError::BadJointParameter { joint: i, field });
            }
        }
        if !self.gravity.iter().all(|x| x.is_finite()) {
            return Err(ChainError::NonFinite { joint: 0, field: "gravity" });
        }
        if n > 0 && self.tool_body >= n {
            return Err(ChainError::BadJointParameter { joint: n - 1, field: "tool_body (not a body of the model)" });
        }
        if !(self.tool.rot.iter().chain(self.tool.trans.iter()).all(|x| x.is_finite())) {
            return Err(ChainError::NonFinite { joint: self.tool_body, field: "tool" });
        }
        // M(q) positive definite at q = 0 or, failing that, at one generic configuration: a joint
        // that moves no mass is singular everywhere, while two axes that line up at q = 0 across
        // massless links (iCub's neck) are singular only there.
        match singular_at(false) {
            None => Ok(()),
            Some(_) => match singular_at(true) {
                None => Ok(()),
                Some(j) => Err(ChainError::Massless { joint: j }),
            },
        }
    }
}

/// Joint `i`'s position in the validation's mass-matrix test: `0`, or for the generic
/// configuration golden-ratio steps in `[0.3, 1)` (no two joints alike).
#[inline]
pub(crate) fn validation_q(i: usize, generic: bool) -> Real {
    if generic {
        let x = (i as Real) * 0.618_034;
        0.3 + 0.7 * (x - crate::math::floor(x))
    } else {
        0.0
    }
}

/// The first joint at which the Cholesky factorisation of the symmetric `n × n` mass matrix `mm`
/// (copied into `l`, overwritten) finds no positive pivot (relative to `1 + M_jj`), or `None` when
/// it is positive definite.
///
/// The factor is kept as `Lᵀ` in the upper triangle (`l[(k, j)] = L_jk`), so every inner sum runs
/// down a column: contiguous in nalgebra's column-major storage (a 2048-joint chain's check was
/// dominated by strided row walks). The arithmetic is the row-wise algorithm's, term for term.
pub(crate) fn first_singular_joint<M: IndexMut<(usize, usize), Output = Real>>(
    n: usize,
    mm: &M,
    l: &mut M,
) -> Option<usize> {
    for j in 0..n {
        let mut d = l[(j, j)];
        for k in 0..j {
            d -= l[(k, j)] * l[(k, j)];
        }
        if d.is_nan() || d <= 1e-12 * (1.0 + mm[(j, j)].abs()) {
            return Some(j);
        }
        let d = crate::math::sqrt(d);
        l[(j, j)] = d;
        for r in j + 1..n {
            let mut s = l[(j, r)];
            for k in 0..j {
                s -= l[(k, r)] * l[(k, j)];
            }
            l[(j, r)] = s / d;
        }
    }
    None
}

/// The RNEA workspace, borrowed (see [`RneaData`]).
#[derive(Debug)]
pub struct RneaRef<'a> {
    /// Placement of body `i` in its parent body.
    pub li_m_i: &'a mut [Se3],
    /// Body twists.
    pub v: &'a mut [Motion],
    /// Body spatial accelerations.
    pub a: &'a mut [Motion],
    /// Body forces.
    pub f: &'a mut [Force],
    /// Joint torques of the last call.
    pub tau: &'a mut [Real],
}

/// The ABA workspace, borrowed (see [`AbaData`]).
#[derive(Debug)]
pub struct AbaRef<'a> {
    /// Placement of body `i` in its parent body.
    pub li_m_i: &'a mut [Se3],
    /// Body twists.
    pub v: &'a mut [Motion],
    /// Body spatial accelerations.
    pub a: &'a mut [Motion],
    /// Articulated inertias.
    pub ia: &'a mut [ArticulatedInertia],
    /// Articulated bias forces.
    pub pa: &'a mut [Force],
    /// Velocity-product accelerations.
    pub c: &'a mut [Motion],
    /// `U_i = I^A_i S_i`.
    pub u_col: &'a mut [Force],
    /// `1 / D_i`.
    pub d_inv: &'a mut [Real],
    /// `u_i = τ_i − S_iᵀ p^A_i`.
    pub u: &'a mut [Real],
    /// Joint accelerations of the last call.
    pub ddq: &'a mut [Real],
}

/// The kinematic part of a full workspace, borrowed (see [`ChainData`]).
#[derive(Debug)]
pub struct KinematicsRef<'a> {
    /// Placement of body `i` in its parent body.
    pub li_m_i: &'a mut [Se3],
    /// Placement of body `i` in the base frame.
    pub o_m_i: &'a mut [Se3],
    /// Joint twist columns in the base frame.
    pub s_world: &'a mut [Motion],
    /// Their rates `v_i × S_i`.
    pub ds_world: &'a mut [Motion],
    /// Body twists in the base frame.
    pub v_world: &'a mut [Motion],
    /// Composite inertias.
    pub ycrb: &'a mut [Inertia],
}

/// `ChainRef` borrowing the fields of a model that has them under the same names (the fixed-size
/// `ChainModel<N>`'s arrays and the heap-sized `ChainModelDyn`'s `Vec`s coerce to the slices).
macro_rules! chain_ref {
    ($m:expr) => {
        ChainRef {
            parent: &$m.parent,
            kind: &$m.kind,
            axis: &$m.axis,
            placement: &$m.placement,
            inertia: &$m.inertia,
            armature: &$m.armature,
            viscous: &$m.viscous,
            coulomb: &$m.coulomb,
            lower: &$m.lower,
            upper: &$m.upper,
            effort: &$m.effort,
            velocity: &$m.velocity,
            gravity: $m.gravity,
            tool: $m.tool,
            tool_body: $m.tool_body,
        }
    };
}
// Used by heap.rs too (the `alloc` feature); without it only here.
#[cfg(feature = "alloc")]
pub(crate) use chain_ref;

impl<const N: usize> ChainModel<N> {
    /// The model's arrays, borrowed.
    #[inline(always)]
    pub fn view(&self) -> ChainRef<'_> {
        chain_ref!(self)
    }
}

impl<const N: usize> RneaData<N> {
    /// The workspace, borrowed.
    #[inline(always)]
    pub fn view_mut(&mut self) -> RneaRef<'_> {
        RneaRef {
            li_m_i: &mut self.li_m_i,
            v: &mut self.v,
            a: &mut self.a,
            f: &mut self.f,
            tau: self.tau.as_mut_slice(),
        }
    }
}

impl<const N: usize> AbaData<N> {
    /// The workspace, borrowed.
    #[inline(always)]
    pub fn view_mut(&mut self) -> AbaRef<'_> {
        AbaRef {
            li_m_i: &mut self.li_m_i,
            v: &mut self.v,
            a: &mut self.a,
            ia: &mut self.ia,
            pa: &mut self.pa,
            c: &mut self.c,
            u_col: &mut self.u_col,
            d_inv: &mut self.d_inv,
            u: &mut self.u,
            ddq: self.ddq.as_mut_slice(),
        }
    }
}

/// `KinematicsRef` borrowing the kinematic workspace of a `ChainData<N>` or a `ChainDataDyn`
/// (the same field names; arrays and `Vec`s coerce to the slices).
macro_rules! kinematics_ref {
    ($d:expr) => {
        KinematicsRef {
            li_m_i: &mut $d.li_m_i,
            o_m_i: &mut $d.o_m_i,
            s_world: &mut $d.s_world,
            ds_world: &mut $d.ds_world,
            v_world: &mut $d.v_world,
            ycrb: &mut $d.ycrb,
        }
    };
}
#[cfg(feature = "alloc")]
pub(crate) use kinematics_ref;

impl<const N: usize> ChainData<N> {
    /// The kinematic workspace, borrowed, beside the mass and Coriolis matrices.
    #[inline(always)]
    pub fn kinematics(&mut self) -> (KinematicsRef<'_>, &mut crate::Matrix<N>, &mut crate::Matrix<N>) {
        (kinematics_ref!(self), &mut self.mass, &mut self.coriolis)
    }
}
