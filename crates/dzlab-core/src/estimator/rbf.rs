//! # Gaussian RBF layer on a scalar input
//!
//! `ζ_i(x) = exp(−(x − c_i)² / den_i)`, with `den_i = 2 b_i²` ([`WidthConvention::TwoBSquared`],
//! Jinkun Liu's books and SPEC's reading of seed 002 eq. 5) or `den_i = b_i²`
//! ([`WidthConvention::BSquared`]). Seed 000 eq. (52) gives `b_i = 100` without saying which.
//! The input derivative is `ζ_i'(x) = −2 (x − c_i) / den_i · ζ_i(x)` (used by eq. 25).
//!
//! Storage is inline (at most [`MAX_NODES`] nodes), so a layer is `Copy`, lives on the stack or in
//! a `static`, and evaluation never allocates.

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
        let mut layer = Self { len: centres.len(), centres: [0.0; MAX_NODES], inv_den: [0.0; MAX_NODES] };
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

    /// Hidden-layer outputs `ζ(x)` into `phi[..len]`.
    #[inline]
    pub fn eval(&self, x: f64, phi: &mut [f64]) {
        debug_assert!(phi.len() >= self.len);
        for i in 0..self.len {
            let d = x - self.centres[i];
            phi[i] = exp(-d * d * self.inv_den[i]);
        }
    }

    /// `ζ(x)` and `ζ'(x) = dζ/dx` into `phi` and `dphi`.
    #[inline]
    pub fn eval_with_derivative(&self, x: f64, phi: &mut [f64], dphi: &mut [f64]) {
        debug_assert!(phi.len() >= self.len && dphi.len() >= self.len);
        for i in 0..self.len {
            let d = x - self.centres[i];
            let z = exp(-d * d * self.inv_den[i]);
            phi[i] = z;
            dphi[i] = -2.0 * d * self.inv_den[i] * z;
        }
    }

    /// Network output `Wᵀ ζ(x)` for weights `w[..len]`.
    #[inline]
    pub fn output(&self, w: &[f64], x: f64) -> f64 {
        let mut acc = 0.0;
        for i in 0..self.len {
            let d = x - self.centres[i];
            acc += w[i] * exp(-d * d * self.inv_den[i]);
        }
        acc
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

    proptest! {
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
