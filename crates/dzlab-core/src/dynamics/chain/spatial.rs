//! # Spatial algebra for the chain algorithms
//!
//! Six-dimensional motion and force vectors split into their linear and angular 3-vectors, rigid
//! transforms and rigid-body inertias, in the conventions of Pinocchio (and of Featherstone,
//! *Rigid Body Dynamics Algorithms*, 2008, ch. 2, with the linear part first):
//!
//! - a motion `(v, ω)` is the velocity of the point at the frame's origin and the angular
//!   velocity, both in the frame's coordinates;
//! - a force `(f, n)` is the force and the moment about the frame's origin;
//! - a placement `(R, p)` of frame `i` in frame `λ` maps coordinates `x_λ = R x_i + p`;
//! - a rigid-body inertia is stored as `(m, h = m c, I_O)`, the mass, the first moment and the
//!   rotational inertia about the frame's origin, so that addition and transformation are linear
//!   and massless bodies need no special case: `f = m v − h × ω`, `n = I_O ω + h × v`.
use crate::Real;

use nalgebra::{Matrix3, Vector3};

/// 3-vector.
pub type V3 = Vector3<Real>;
/// 3 × 3 matrix.
pub type M3 = Matrix3<Real>;

/// `[a×]`, the cross-product matrix of `a`.
#[inline(always)]
pub fn skew(a: &V3) -> M3 {
    M3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// A spatial motion vector (twist or spatial acceleration).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Linear part `v` (velocity of the point at the origin) \[m/s\].
    pub lin: V3,
    /// Angular part `ω` \[rad/s\].
    pub ang: V3,
}

/// A spatial force vector (wrench).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    /// Force `f` \[N\].
    pub lin: V3,
    /// Moment about the origin `n` \[N·m\].
    pub ang: V3,
}

impl Motion {
    /// The zero motion.
    pub const ZERO: Self = Self { lin: V3::new(0.0, 0.0, 0.0), ang: V3::new(0.0, 0.0, 0.0) };

    /// `self × m` (motion cross product, Featherstone's `v×`).
    #[inline(always)]
    pub fn cross(&self, m: &Motion) -> Motion {
        Motion { lin: self.ang.cross(&m.lin) + self.lin.cross(&m.ang), ang: self.ang.cross(&m.ang) }
    }

    /// `self ×* f` (dual cross product acting on forces).
    #[inline(always)]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force { lin: self.ang.cross(&f.lin), ang: self.ang.cross(&f.ang) + self.lin.cross(&f.lin) }
    }

    /// `a·self + other` componentwise helper: `self * s`.
    #[inline(always)]
    pub fn scale(&self, s: Real) -> Motion {
        Motion { lin: self.lin * s, ang: self.ang * s }
    }

    /// `self + m`.
    #[inline(always)]
    pub fn add(&self, m: &Motion) -> Motion {
        Motion { lin: self.lin + m.lin, ang: self.ang + m.ang }
    }

    /// Pairing with a force `fᵀ m` (power).
    #[inline(always)]
    pub fn dot(&self, f: &Force) -> Real {
        self.lin.dot(&f.lin) + self.ang.dot(&f.ang)
    }
}

impl Force {
    /// The zero force.
    pub const ZERO: Self = Self { lin: V3::new(0.0, 0.0, 0.0), ang: V3::new(0.0, 0.0, 0.0) };

    /// `self + f`.
    #[inline(always)]
    pub fn add(&self, f: &Force) -> Force {
        Force { lin: self.lin + f.lin, ang: self.ang + f.ang }
    }

    /// `self − f`.
    #[inline(always)]
    pub fn sub(&self, f: &Force) -> Force {
        Force { lin: self.lin - f.lin, ang: self.ang - f.ang }
    }

    /// `self * s`.
    #[inline(always)]
    pub fn scale(&self, s: Real) -> Force {
        Force { lin: self.lin * s, ang: self.ang * s }
    }
}

/// A rigid placement `(R, p)`: `x_parent = R x_child + p`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Se3 {
    /// Rotation `R` (orthonormal, det +1).
    pub rot: M3,
    /// Translation `p` \[m\].
    pub trans: V3,
}

impl Default for Se3 {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Se3 {
    /// The identity placement.
    pub const IDENTITY: Self =
        Self { rot: M3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), trans: V3::new(0.0, 0.0, 0.0) };

    /// `self * other` (placement composition).
    #[inline(always)]
    pub fn compose(&self, o: &Se3) -> Se3 {
        Se3 { rot: self.rot * o.rot, trans: self.rot * o.trans + self.trans }
    }

    /// The inverse placement.
    #[inline]
    pub fn inverse(&self) -> Se3 {
        let rt = self.rot.transpose();
        Se3 { rot: rt, trans: -(rt * self.trans) }
    }

    /// A point of the child frame in parent coordinates.
    #[inline(always)]
    pub fn act_point(&self, x: &V3) -> V3 {
        self.rot * x + self.trans
    }

    /// Motion of the child frame expressed in the parent frame.
    #[inline(always)]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let ang = self.rot * m.ang;
        Motion { lin: self.rot * m.lin + self.trans.cross(&ang), ang }
    }

    /// Motion of the parent frame expressed in the child frame.
    #[inline(always)]
    pub fn act_inv_motion(&self, m: &Motion) -> Motion {
        let rt = self.rot.transpose();
        Motion { lin: rt * (m.lin - self.trans.cross(&m.ang)), ang: rt * m.ang }
    }

    /// Force of the child frame expressed in the parent frame.
    #[inline(always)]
    pub fn act_force(&self, f: &Force) -> Force {
        let lin = self.rot * f.lin;
        Force { lin, ang: self.rot * f.ang + self.trans.cross(&lin) }
    }

    /// Rigid inertia of the child frame expressed in the parent frame:
    /// `I_O' = R I_O Rᵀ − (p hᵀ + h pᵀ) + 2 (h·p) 1 − m (p pᵀ − (p·p) 1)` with `h = R h_child`
    /// (the parallel-axis theorem with `[a×][b×] = b aᵀ − (a·b) 1`).
    #[inline(always)]
    pub fn act_inertia(&self, y: &Inertia) -> Inertia {
        let rh = self.rot * y.h;
        let ri = self.rot * y.i_o * self.rot.transpose();
        let p = &self.trans;
        let ph = p * rh.transpose();
        let pp = p * p.transpose();
        let diag = 2.0 * p.dot(&rh) + y.m * p.dot(p);
        let mut i_o = ri - ph - ph.transpose() - pp * y.m;
        for k in 0..3 {
            i_o[(k, k)] += diag;
        }
        Inertia { m: y.m, h: rh + p * y.m, i_o }
    }

    /// Articulated (general symmetric 6 × 6) inertia of the child frame in the parent frame.
    #[inline(always)]
    pub fn act_articulated(&self, y: &ArticulatedInertia) -> ArticulatedInertia {
        let r = &self.rot;
        let rt = r.transpose();
        let a = r * y.a * rt;
        let b = r * y.b * rt;
        let d = r * y.d * rt;
        let p = skew(&self.trans);
        let pb = p * b;
        let ap = a * p;
        ArticulatedInertia { a, b: b - ap, d: d + pb + pb.transpose() - p * ap }
    }
}

/// Rigid-body spatial inertia `(m, h = m c, I_O)` about the frame's origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass `m` \[kg\], ≥ 0.
    pub m: Real,
    /// First moment `h = m c` \[kg·m\], `c` the centre of mass.
    pub h: V3,
    /// Rotational inertia about the frame's origin `I_O = I_C − m [c×]²` \[kg·m²\].
    pub i_o: M3,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::ZERO
    }
}

impl Inertia {
    /// No mass.
    pub const ZERO: Self =
        Self { m: 0.0, h: V3::new(0.0, 0.0, 0.0), i_o: M3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) };

    /// From mass, centre of mass and rotational inertia about the centre of mass (axes parallel
    /// to the frame's).
    pub fn from_com(m: Real, com: V3, i_c: M3) -> Self {
        let c = skew(&com);
        Self { m, h: com * m, i_o: i_c - c * c * m }
    }

    /// A point mass `m` at `com`.
    pub fn point_mass(m: Real, com: V3) -> Self {
        Self::from_com(m, com, M3::zeros())
    }

    /// Centre of mass `h / m` (the origin when massless).
    pub fn com(&self) -> V3 {
        if self.m > 0.0 { self.h / self.m } else { V3::zeros() }
    }

    /// Rotational inertia about the centre of mass.
    pub fn i_com(&self) -> M3 {
        let c = skew(&self.com());
        self.i_o + c * c * self.m
    }

    /// `self + other` (both in the same frame).
    #[inline(always)]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia { m: self.m + o.m, h: self.h + o.h, i_o: self.i_o + o.i_o }
    }

    /// Momentum `I v`.
    #[inline(always)]
    pub fn mul(&self, v: &Motion) -> Force {
        Force { lin: v.lin * self.m - self.h.cross(&v.ang), ang: self.i_o * v.ang + self.h.cross(&v.lin) }
    }

    /// As a general 6 × 6 articulated inertia.
    #[inline(always)]
    pub fn to_articulated(&self) -> ArticulatedInertia {
        let hx = skew(&self.h);
        ArticulatedInertia { a: M3::identity() * self.m, b: -hx, d: self.i_o }
    }
}

/// A symmetric 6 × 6 inertia `[[A, B], [Bᵀ, D]]` (articulated-body inertia):
/// `f = A v + B ω`, `n = Bᵀ v + D ω`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArticulatedInertia {
    /// Linear–linear block.
    pub a: M3,
    /// Linear–angular block.
    pub b: M3,
    /// Angular–angular block.
    pub d: M3,
}

impl Default for ArticulatedInertia {
    fn default() -> Self {
        Inertia::ZERO.to_articulated()
    }
}

impl ArticulatedInertia {
    /// `I v`.
    #[inline(always)]
    pub fn mul(&self, v: &Motion) -> Force {
        Force { lin: self.a * v.lin + self.b * v.ang, ang: self.b.tr_mul(&v.lin) + self.d * v.ang }
    }

    /// `self += other`.
    #[inline(always)]
    pub fn add_assign(&mut self, o: &ArticulatedInertia) {
        self.a += o.a;
        self.b += o.b;
        self.d += o.d;
    }

    /// `self − u uᵀ / d` for a force-like column `u` (the articulated-body update).
    #[inline(always)]
    pub fn sub_outer(&self, u: &Force, dinv: Real) -> ArticulatedInertia {
        let ul = u.lin * dinv;
        let ua = u.ang * dinv;
        ArticulatedInertia {
            a: self.a - ul * u.lin.transpose(),
            b: self.b - ul * u.ang.transpose(),
            d: self.d - ua * u.ang.transpose(),
        }
    }
}

/// Rotation about the unit axis `a` by the angle with sine `s` and cosine `c` (Rodrigues).
#[inline(always)]
pub fn axis_rotation(a: &V3, s: Real, c: Real) -> M3 {
    let t = 1.0 - c;
    let (x, y, z) = (a.x, a.y, a.z);
    M3::new(
        c + t * x * x,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        c + t * y * y,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        c + t * z * z,
    )
}

/// Rotation from roll–pitch–yaw angles (URDF convention: `R = Rz(yaw) Ry(pitch) Rx(roll)`).
pub fn rpy(roll: Real, pitch: Real, yaw: Real) -> M3 {
    use crate::math::sin_cos;
    let (sr, cr) = sin_cos(roll);
    let (sp, cp) = sin_cos(pitch);
    let (sy, cy) = sin_cos(yaw);
    M3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x() -> Se3 {
        Se3 { rot: rpy(0.3, -0.7, 1.1), trans: V3::new(0.2, -0.5, 0.9) }
    }

    #[test]
    fn force_and_motion_transforms_are_dual() {
        let m = Motion { lin: V3::new(1.0, 2.0, 3.0), ang: V3::new(-0.5, 0.4, 0.1) };
        let f = Force { lin: V3::new(0.3, -1.0, 2.0), ang: V3::new(1.0, 0.0, -2.0) };
        let x = x();
        // Power is invariant: (X f)·(X m) = f·m.
        assert!((x.act_motion(&m).dot(&x.act_force(&f)) - m.dot(&f)).abs() < 1e-12);
        let back = x.act_inv_motion(&x.act_motion(&m));
        assert!((back.lin - m.lin).norm() < 1e-12 && (back.ang - m.ang).norm() < 1e-12);
    }

    #[test]
    fn inertia_transform_commutes_with_application() {
        let y =
            Inertia::from_com(2.5, V3::new(0.1, -0.2, 0.3), M3::new(0.4, 0.01, 0.0, 0.01, 0.3, 0.02, 0.0, 0.02, 0.2));
        let x = x();
        let m = Motion { lin: V3::new(1.0, 2.0, 3.0), ang: V3::new(-0.5, 0.4, 0.1) };
        // (X I X⁻¹) (X m) = X (I m)
        let lhs = x.act_inertia(&y).mul(&x.act_motion(&m));
        let rhs = x.act_force(&y.mul(&m));
        assert!((lhs.lin - rhs.lin).norm() < 1e-12 && (lhs.ang - rhs.ang).norm() < 1e-12);
        let lhs2 = x.act_articulated(&y.to_articulated()).mul(&x.act_motion(&m));
        assert!((lhs2.lin - rhs.lin).norm() < 1e-12 && (lhs2.ang - rhs.ang).norm() < 1e-12);
        assert!((y.com() - V3::new(0.1, -0.2, 0.3)).norm() < 1e-14);
    }

    #[test]
    fn rodrigues_is_a_rotation() {
        let a = V3::new(1.0, 2.0, -0.5).normalize();
        let r = axis_rotation(&a, 0.7f64.sin(), 0.7f64.cos());
        assert!((r * r.transpose() - M3::identity()).norm() < 1e-14);
        assert!((r * a - a).norm() < 1e-14);
    }
}
