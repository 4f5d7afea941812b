//! The chain model: flat per-joint arrays, validated once at construction.
use crate::Real;

use super::spatial::{Inertia, M3, Se3, V3, axis_rotation};
use crate::actuator::Friction;
use crate::math::sin_cos;
use core::fmt;

/// Kind of a one-degree-of-freedom joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JointKind {
    /// Rotation about the joint axis by `q` \[rad\].
    #[default]
    Revolute,
    /// Translation along the joint axis by `q` \[m\].
    Prismatic,
}

/// A rigid-body tree of `N` one-DOF joints (a serial chain when `parent[i] = i − 1`), in the
/// layout of Pinocchio's `Model`: every array is indexed by joint; body `i` is the body that joint
/// `i` moves, and its frame is joint `i`'s frame after the joint motion.
///
/// Units: lengths \[m\], masses \[kg\], inertias \[kg·m²\], angles \[rad\]; a prismatic joint's
/// `q` is in \[m\] and its "torque" is a force \[N\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainModel<const N: usize> {
    /// Parent joint of joint `i` (`None` = the fixed base); parents come before children
    /// (`parent[i] < i`).
    pub parent: [Option<usize>; N],
    /// Joint kinds.
    pub kind: [JointKind; N],
    /// Joint axes, unit vectors in the joint frame.
    pub axis: [V3; N],
    /// Placement of joint `i`'s frame (at `q_i = 0`) in its parent body's frame (in the base frame
    /// for root joints).
    pub placement: [Se3; N],
    /// Spatial inertia of body `i` in its own frame.
    pub inertia: [Inertia; N],
    /// Armature (reflected rotor inertia) per joint \[kg·m²\] (or \[kg\] for prismatic), ≥ 0:
    /// adds `armature_i q̈_i` to the joint's torque and to `M_ii`.
    pub armature: [Real; N],
    /// Viscous friction per joint \[N·m·s/rad\], ≥ 0 (used by plants, not by the rigid-body terms).
    pub viscous: [Real; N],
    /// Coulomb friction per joint \[N·m\], ≥ 0 (used by plants, not by the rigid-body terms).
    pub coulomb: [Real; N],
    /// Lower position limit \[rad\] or \[m\] (`−∞` for none).
    pub lower: [Real; N],
    /// Upper position limit (`+∞` for none), ≥ `lower`.
    pub upper: [Real; N],
    /// Effort limit \[N·m\] or \[N\] (`+∞` for none), > 0.
    pub effort: [Real; N],
    /// Velocity limit \[rad/s\] or \[m/s\] (`+∞` for none), > 0.
    pub velocity: [Real; N],
    /// Gravitational acceleration in the base frame \[m/s²\] (e.g. `(0, 0, −9.81)`).
    pub gravity: V3,
    /// Tool (end-effector) frame in the frame of body `tool_body`.
    pub tool: Se3,
    /// The body the tool frame is fixed to (`N − 1`, the last body, for serial chains; any body
    /// of a tree).
    pub tool_body: usize,
}

/// A chain model that failed validation. Joints are numbered from 0 (the loaders map them to
/// names).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ChainError {
    /// `parent[joint]` is not an earlier joint.
    BadParent {
        /// Offending joint.
        joint: usize,
    },
    /// The joint axis has (near) zero length or is not finite.
    ZeroAxis {
        /// Offending joint.
        joint: usize,
    },
    /// A non-finite number in a joint's data.
    NonFinite {
        /// Offending joint.
        joint: usize,
        /// Which field.
        field: &'static str,
    },
    /// Negative mass, or a rotational inertia (about the centre of mass) that is not positive
    /// semi-definite (or violates the triangle inequality of principal moments).
    BadInertia {
        /// Offending joint (its body).
        joint: usize,
    },
    /// A negative armature or friction coefficient, a non-positive effort or velocity limit, or
    /// `lower > upper`.
    BadJointParameter {
        /// Offending joint.
        joint: usize,
        /// Which field.
        field: &'static str,
    },
    /// The mass matrix is singular: no mass (and no armature) moves with this joint.
    Massless {
        /// Offending joint.
        joint: usize,
    },
}

impl fmt::Display for ChainError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadParent { joint } => write!(f, "joint {joint}: parent must be an earlier joint or the base"),
            Self::ZeroAxis { joint } => write!(f, "joint {joint}: axis has zero length"),
            Self::NonFinite { joint, field } => write!(f, "joint {joint}: `{field}` is not finite"),
            Self::BadInertia { joint } => {
                write!(f, "joint {joint}: body inertia is not physical (negative mass or not positive definite)")
            }
            Self::BadJointParameter { joint, field } => write!(f, "joint {joint}: `{field}` is out of range"),
            Self::Massless { joint } => write!(
                f,
                "joint {joint}: moves no mass, the mass matrix is singular (at q = 0 and at a generic configuration)"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ChainError {}

/// Eigen-free check that a symmetric 3 × 3 matrix is positive semi-definite and satisfies the
/// triangle inequality of principal moments (within a relative tolerance).
///
/// The triangle inequality is checked on the principal moments, in any frame: `I` is the inertia
/// of some mass distribution exactly when `Σ = ½ tr(I) 𝟙 − I` (its second moment `∫ ρ r rᵀ`) is
/// positive semi-definite, whose eigenvalues are `(b + c − a) / 2`, … for principal moments
/// `a, b, c` (and `Σ ⪰ 0` implies `I = tr(Σ) 𝟙 − Σ ⪰ 0`). Checking the diagonal alone misses a
/// rotated inertia whose principal moments break it (two bodies of the LAAS small Romeo of
/// `example-robot-data`).
pub fn inertia_is_physical(m: Real, i_c: &M3) -> bool {
    if m.is_nan() || m < 0.0 {
        return false;
    }
    let tol = 1e-9 * (1.0 + i_c.abs().max());
    if (i_c - i_c.transpose()).abs().max() > tol {
        return false;
    }
    // Principal moments >= -tol, and a + b >= c - tol for each ordering (Σ's eigenvalues >= -tol/2).
    let sigma = M3::identity() * (0.5 * i_c.trace()) - i_c;
    smallest_eigenvalue_at_least(i_c, -tol) && smallest_eigenvalue_at_least(&sigma, -0.5 * tol)
}

/// Whether the symmetric `x` has no eigenvalue below `bound`: `x − bound 𝟙` positive
/// semi-definite, by Sylvester's criterion (every principal minor `>= 0`). Shifting first makes
/// the tolerance one on the eigenvalues, whatever the matrix's scale.
fn smallest_eigenvalue_at_least(x: &M3, bound: Real) -> bool {
    let y = x - M3::identity() * bound;
    let (a, b, c) = (y[(0, 0)], y[(1, 1)], y[(2, 2)]);
    let sq = |v: Real| v * v;
    let minors2 = [a * b - sq(y[(0, 1)]), a * c - sq(y[(0, 2)]), b * c - sq(y[(1, 2)])];
    a >= 0.0 && b >= 0.0 && c >= 0.0 && minors2.iter().all(|&v| v >= 0.0) && y.determinant() >= 0.0
}

/// One row of a standard (distal) Denavit–Hartenberg table with the link's inertial data.
///
/// Frame `i` is reached from frame `i − 1` by `Rz(θ) Tz(d) Tx(a) Rx(α)`; a revolute joint adds
/// `q` to `θ`, a prismatic joint adds `q` to `d`. The link's centre of mass and inertia are given
/// in frame `i` (the usual convention of DH tables).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhLink {
    /// Joint kind.
    pub kind: JointKind,
    /// Link length `a` \[m\].
    pub a: Real,
    /// Link twist `α` \[rad\].
    pub alpha: Real,
    /// Link offset `d` \[m\] (the offset at `q = 0` for prismatic joints).
    pub d: Real,
    /// Joint angle offset `θ` \[rad\] at `q = 0`.
    pub theta: Real,
    /// Mass \[kg\].
    pub mass: Real,
    /// Centre of mass in frame `i` \[m\].
    pub com: V3,
    /// Rotational inertia about the centre of mass, axes of frame `i` \[kg·m²\].
    pub inertia: M3,
}

fn rot_z(t: Real) -> M3 {
    let (s, c) = sin_cos(t);
    axis_rotation(&V3::z(), s, c)
}

fn rot_x(t: Real) -> M3 {
    let (s, c) = sin_cos(t);
    axis_rotation(&V3::x(), s, c)
}

/// Row `i` of a standard DH table after the previous row's post-joint transform `prev_post`:
/// joint `i`'s placement (about its local `z`), the body's spatial inertia in the body frame, and
/// this row's post-joint transform. Shared by [`ChainModel::from_dh`] and the heap-sized
/// `ChainModelDyn::from_dh`.
pub(crate) fn dh_row(i: usize, l: &DhLink, prev_post: &Se3) -> Result<(Se3, Inertia, Se3), ChainError> {
    let rz = Se3 { rot: rot_z(l.theta), trans: V3::zeros() };
    let tx_rx = Se3 { rot: rot_x(l.alpha), trans: V3::new(l.a, 0.0, 0.0) };
    let tz = Se3 { rot: M3::identity(), trans: V3::new(0.0, 0.0, l.d) };
    let (pre, post) = match l.kind {
        JointKind::Revolute => (rz, tz.compose(&tx_rx)),
        JointKind::Prismatic => (rz.compose(&tz), tx_rx),
    };
    if !inertia_is_physical(l.mass, &l.inertia) {
        return Err(ChainError::BadInertia { joint: i });
    }
    Ok((prev_post.compose(&pre), post.act_inertia(&Inertia::from_com(l.mass, l.com, l.inertia)), post))
}

impl<const N: usize> ChainModel<N> {
    /// A serial chain (`parent[i] = i − 1`) with every joint revolute about its local `z`, unit
    /// placements and massless bodies; fill in the arrays, then [`ChainModel::validate`].
    pub fn serial_template() -> Self {
        Self {
            parent: core::array::from_fn(|i| i.checked_sub(1)),
            kind: [JointKind::Revolute; N],
            axis: [V3::z(); N],
            placement: [Se3::IDENTITY; N],
            inertia: [Inertia::ZERO; N],
            armature: [0.0; N],
            viscous: [0.0; N],
            coulomb: [0.0; N],
            lower: [Real::NEG_INFINITY; N],
            upper: [Real::INFINITY; N],
            effort: [Real::INFINITY; N],
            velocity: [Real::INFINITY; N],
            gravity: V3::new(0.0, 0.0, -9.81),
            tool: Se3::IDENTITY,
            tool_body: N.saturating_sub(1),
        }
    }

    /// The serial chain of a standard DH table, the base frame 0 at `base` in the world, gravity
    /// `gravity`; the tool frame is frame `N` (then `tool`).
    pub fn from_dh(links: &[DhLink; N], base: Se3, tool: Se3, gravity: V3) -> Result<Self, ChainError> {
        let mut m = Self::serial_template();
        m.gravity = gravity;
        let mut prev_post = base;
        for (i, l) in links.iter().enumerate() {
            let (placement, inertia, post) = dh_row(i, l, &prev_post)?;
            m.kind[i] = l.kind;
            m.axis[i] = V3::z();
            m.placement[i] = placement;
            m.inertia[i] = inertia;
            prev_post = post;
        }
        m.tool = prev_post.compose(&tool);
        m.validate()?;
        Ok(m)
    }

    /// Checks the arrays: parents before children, unit-able axes, physical inertias, ranges of the
    /// joint parameters, and a mass matrix that is positive definite at `q = 0`.
    pub fn validate(&self) -> Result<(), ChainError> {
        self.validate_accepting(|_| false)
    }

    /// As [`validate`](Self::validate), except that a body `i` with `accept_unphysical(i)` may have
    /// a rotational inertia that is not physical ([`inertia_is_physical`]: indefinite, or against
    /// the triangle inequality), as some third-party URDF files have and Pinocchio loads. Its
    /// numbers must still be finite and its mass not negative, and the chain's mass matrix must be
    /// positive definite: a model that cannot move is refused either way.
    pub fn validate_accepting(&self, accept_unphysical: impl Fn(usize) -> bool) -> Result<(), ChainError> {
        // Cholesky by hand on the stack.
        self.view().validate_accepting(accept_unphysical, |generic| {
            let q = crate::Vector::<N>::from_fn(|i, _| super::view::validation_q(i, generic));
            let mm = *super::crba(self, &mut super::ChainData::<N>::new(), &q);
            let mut l = mm;
            super::view::first_singular_joint(N, &mm, &mut l)
        })
    }

    /// The joint friction of the model as the plant's friction model.
    pub fn friction(&self) -> Friction<N> {
        Friction { coulomb: self.coulomb, viscous: self.viscous }
    }

    /// Joint `i`'s motion `(R, p)` relative to its frame at `q_i = 0`, composed with its placement:
    /// the placement of body `i` in its parent body at position `q_i`.
    #[inline(always)]
    pub fn joint_placement(&self, i: usize, q: Real) -> Se3 {
        self.view().joint_placement(i, q)
    }
}
