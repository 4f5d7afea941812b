//! # Gaussian RBF layer on a scalar input
//!
//! `ζ_i(x) = exp(−(x − c_i)² / den_i)`, with `den_i = 2 b_i²` ([`WidthConvention::TwoBSquared`],
//! Jinkun Liu's books and SPEC's reading of seed 002 eq. 5) or `den_i = b_i²`
//! ([`WidthConvention::BSquared`]). Seed 000 eq. (52) gives `b_i = 100` without saying which.
//! The input derivative is `ζ_i'(x) = −2 (x − c_i) / den_i · ζ_i(x)` (used by eq. 25).
//!
//! Storage is inline (at most [`MAX_NODES`] nodes), so a layer is `Copy`, lives on the stack or in
//! a `static`, and evaluation never allocates.
//!
//! **Lattice factorisation.** When all nodes share one width and the centres lie on a lattice
//! `c_i = c₀ + p_i δ` (integers `p_i`, ascending; seed 000's −50 −20 −10 0 10 20 40 is one, with
//! `δ = 10`), `ζ_i(x) = A · Bᵖⁱ · K_i` with `A = exp(−a u²)`, `B = exp(2 a δ u)`, `u = x − c₀`,
//! `a = 1/den` and the constants `K_i = exp(−a δ² p_i²)`: two `exp` per evaluation instead of one
//! per node, the powers by multiplication. It is used where all three factors stay far from
//! overflow (`a (|u| + δ p_max)² ≤ 600`), otherwise the direct formula is; both agree to 10⁻¹²
//! relative (tested). The Gaussians use [`crate::math::exp`].

use crate::ParamError;
use crate::math::exp;

/// Largest number of nodes of an [`RbfLayer`].
pub const MAX_NODES: usize = 32;

/// Which denominator the Gaussian uses for width `b`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WidthConvention {
    /// `exp(−‖x − c‖² / (2 b²))`.
    #[default]
    TwoBSquared,
    /// `exp(−‖x − c‖² / b²)`.
    BSquared,
}

/// A layer of Gaussian nodes on a scalar input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RbfLayer {
    len: usize,
    centres: [f64; MAX_NODES],
    /// `1 / den_i`.
    inv_den: [f64; MAX_NODES],
    lattice: Option<Lattice>,
}

/// Centres `c₀ + p_i δ` with one common `a = 1/den` (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Lattice {
    c0: f64,
    delta: f64,
    a: f64,
    p: [u32; MAX_NODES],
    k: [f64; MAX_NODES],
    /// `δ p_max`.
    reach: f64,
}

impl Lattice {
    /// Detects the lattice structure of ascending centres with a common width.
    fn detect(centres: &[f64], inv_den: &[f64]) -> Option<Self> {
        let a = inv_den[0];
        if centres.len() < 3 || inv_den.iter().any(|&x| x != a) || centres.windows(2).any(|w| w[1] <= w[0]) {
            return None;
        }
        let c0 = centres[0];
        let span = centres[centres.len() - 1] - c0;
        let min_gap = centres.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
        let tol = 1e-12 * centres.iter().fold(1.0f64, |m, c| m.max(c.abs()));
        (1..=8u32).find_map(|m| {
            let delta = min_gap / m as f64;
            let p_max = crate::math::round(span / delta);
            if p_max > 64.0 {
                return None;
            }
            let mut l = Self { c0, delta, a, p: [0; MAX_NODES], k: [0.0; MAX_NODES], reach: delta * p_max };
            for (i, &c) in centres.iter().enumerate() {
                let p = crate::math::round((c - c0) / delta);
                if (c0 + p * delta - c).abs() > tol {
                    return None;
                }
                l.p[i] = p as u32;
                l.k[i] = exp(-a * delta * delta * p * p);
            }
            Some(l)
        })
    }

    /// `ζ(x)` by the factorisation, or `false` where it could leave the floating-point range.
    #[inline]
    fn eval(&self, len: usize, x: f64, phi: &mut [f64]) -> bool {
        let u = x - self.c0;
        let r = u.abs() + self.reach;
        // Written so that a NaN input also falls back to the direct formula.
        if (self.a * r * r).partial_cmp(&600.0) != Some(core::cmp::Ordering::Less) {
            return false;
        }
        let big_a = exp(-self.a * u * u);
        let b = exp(2.0 * self.a * self.delta * u);
        let (mut pow, mut p) = (1.0, 0u32);
        for i in 0..len {
            while p < self.p[i] {
                pow *= b;
                p += 1;
            }
            phi[i] = big_a * pow * self.k[i];
        }
        true
    }
}

impl RbfLayer {
    /// Layer with the given centres (input unit) and one width `b > 0` per node (or a single width
    /// repeated when `widths.len() == 1`).
    pub fn new(centres: &[f64], widths: &[f64], convention: WidthConvention) -> Result<Self, ParamError> {
        if centres.is_empty() || centres.len() > MAX_NODES {
            return Err(ParamError::new("centres", centres.len() as f64, "1..=32 nodes"));
        }
        if widths.len() != 1 && widths.len() != centres.len() {
            return Err(ParamError::new("width", widths.len() as f64, "one width, or one per centre"));
        }
        let mut layer =
            Self { len: centres.len(), centres: [0.0; MAX_NODES], inv_den: [0.0; MAX_NODES], lattice: None };
        for (i, &c) in centres.iter().enumerate() {
            crate::error::finite("centres", c)?;
            let b = if widths.len() == 1 { widths[0] } else { widths[i] };
            crate::error::positive("width", b, "> 0")?;
            let den = match convention {
                WidthConvention::TwoBSquared => 2.0 * b * b,
                WidthConvention::BSquared => b * b,
            };
            layer.centres[i] = c;
            layer.inv_den[i] = 1.0 / den;
        }
        layer.lattice = Lattice::detect(&layer.centres[..layer.len], &layer.inv_den[..layer.len]);
        Ok(layer)
    }

    /// Number of nodes.
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false: a layer has at least one node.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Node centres.
    pub fn centres(&self) -> &[f64] {
        &self.centres[..self.len]
    }

    /// Whether the lattice factorisation is in use (see the module docs).
    pub fn is_lattice(&self) -> bool {
        self.lattice.is_some()
    }

    /// Hidden-layer outputs `ζ(x)` into `phi[..len]`.
    #[inline]
    pub fn eval(&self, x: f64, phi: &mut [f64]) {
        debug_assert!(phi.len() >= self.len);
        if let Some(l) = &self.lattice
            && l.eval(self.len, x, phi)
        {
            return;
        }
        self.eval_direct(x, phi);
    }

    /// `ζ(x)` by the direct formula, one `exp` per node.
    #[inline]
    pub fn eval_direct(&self, x: f64, phi: &mut [f64]) {
        for i in 0..self.len {
            let d = x - self.centres[i];
            phi[i] = exp(-d * d * self.inv_den[i]);
        }
    }

    /// `ζ(x)` and `ζ'(x) = dζ/dx = −2 (x − c_i) / den_i · ζ_i` into `phi` and `dphi`.
    #[inline]
    pub fn eval_with_derivative(&self, x: f64, phi: &mut [f64], dphi: &mut [f64]) {
        debug_assert!(phi.len() >= self.len && dphi.len() >= self.len);
        self.eval(x, phi);
        for i in 0..self.len {
            dphi[i] = -2.0 * (x - self.centres[i]) * self.inv_den[i] * phi[i];
        }
    }

    /// Network output `Wᵀ ζ(x)` for weights `w[..len]`.
    #[inline]
    pub fn output(&self, w: &[f64], x: f64) -> f64 {
        let mut phi = [0.0; MAX_NODES];
        self.eval(x, &mut phi);
        (0..self.len).map(|i| w[i] * phi[i]).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const C: [f64; 7] = [-50.0, -20.0, -10.0, 0.0, 10.0, 20.0, 40.0];

    #[test]
    fn width_conventions() {
        let a = RbfLayer::new(&[0.0], &[2.0], WidthConvention::TwoBSquared).unwrap();
        let b = RbfLayer::new(&[0.0], &[2.0], WidthConvention::BSquared).unwrap();
        let mut p = [0.0];
        a.eval(2.0, &mut p);
        assert!((p[0] - (-0.5f64).exp()).abs() < 1e-15);
        b.eval(2.0, &mut p);
        assert!((p[0] - (-1.0f64).exp()).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_widths() {
        assert_eq!(RbfLayer::new(&C, &[0.0], WidthConvention::TwoBSquared).unwrap_err().field, "width");
        assert_eq!(RbfLayer::new(&C, &[1.0, 2.0], WidthConvention::TwoBSquared).unwrap_err().field, "width");
        assert_eq!(RbfLayer::new(&[], &[1.0], WidthConvention::TwoBSquared).unwrap_err().field, "centres");
    }

    #[test]
    fn lattice_detection() {
        let l = RbfLayer::new(&C, &[100.0], WidthConvention::TwoBSquared).unwrap();
        assert!(l.is_lattice());
        // Irrational spacing, unsorted centres or per-node widths: direct evaluation.
        assert!(
            !RbfLayer::new(&[0.0, 1.0, 1.0 + core::f64::consts::PI], &[1.0], WidthConvention::TwoBSquared)
                .unwrap()
                .is_lattice()
        );
        assert!(!RbfLayer::new(&[0.0, 2.0, 1.0], &[1.0], WidthConvention::TwoBSquared).unwrap().is_lattice());
        assert!(!RbfLayer::new(&[0.0, 1.0, 2.0], &[1.0, 2.0, 1.0], WidthConvention::TwoBSquared).unwrap().is_lattice());
    }

    proptest! {
        /// The lattice factorisation matches the direct formula to 1e-12 relative.
        #[test]
        fn lattice_matches_direct(x in -5000.0f64..5000.0, b in 1.0f64..300.0, conv in any::<bool>()) {
            let conv = if conv { WidthConvention::TwoBSquared } else { WidthConvention::BSquared };
            let l = RbfLayer::new(&C, &[b], conv).unwrap();
            prop_assert!(l.is_lattice());
            let (mut f, mut d) = ([0.0; 7], [0.0; 7]);
            l.eval(x, &mut f);
            l.eval_direct(x, &mut d);
            for i in 0..7 {
                prop_assert!((f[i] - d[i]).abs() <= 1e-12 * d[i] + 1e-300, "node {i}: {} vs {}", f[i], d[i]);
            }
        }

        /// ζ'(x) against central finite differences.
        #[test]
        fn derivative_matches_finite_differences(x in -80.0f64..80.0, b in 5.0f64..150.0, conv in any::<bool>()) {
            let conv = if conv { WidthConvention::TwoBSquared } else { WidthConvention::BSquared };
            let l = RbfLayer::new(&C, &[b], conv).unwrap();
            let (mut p, mut d, mut pp, mut pm) = ([0.0; 7], [0.0; 7], [0.0; 7], [0.0; 7]);
            l.eval_with_derivative(x, &mut p, &mut d);
            let h = 1e-5;
            l.eval(x + h, &mut pp);
            l.eval(x - h, &mut pm);
            for i in 0..7 {
                let fd = (pp[i] - pm[i]) / (2.0 * h);
                prop_assert!((fd - d[i]).abs() < 1e-8, "node {i}: fd {fd} analytic {}", d[i]);
            }
            let w = [1.0, -2.0, 0.5, 3.0, 0.0, 1.0, -1.0];
            let direct: f64 = (0..7).map(|i| w[i] * p[i]).sum();
            prop_assert!((l.output(&w, x) - direct).abs() < 1e-12);
        }
    }
}
