//! Time signals: sums of sinusoids with an offset, used for references and disturbances.
//!
//! `x(t) = offset + Σ_i a_i sin(ω_i t + φ_i)`, with analytic first and second derivatives.

use dzlab_core::Vector;

/// One sinusoid `a sin(ω t + φ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sine {
    /// Amplitude `a` (unit of the signal).
    pub amplitude: f64,
    /// Angular frequency `ω` \[rad/s\].
    pub omega: f64,
    /// Phase `φ` \[rad\] (`π/2` turns sin into cos).
    pub phase: f64,
}

/// Offset plus a sum of sinusoids.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SumOfSines {
    /// Constant part.
    pub offset: f64,
    /// Sinusoidal terms.
    pub terms: Vec<Sine>,
}

impl SumOfSines {
    /// `(x, ẋ, ẍ)` at time `t` \[s\].
    #[inline]
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let (mut x, mut dx, mut ddx) = (self.offset, 0.0, 0.0);
        for s in &self.terms {
            let (sn, cs) = (s.omega * t + s.phase).sin_cos();
            x += s.amplitude * sn;
            dx += s.amplitude * s.omega * cs;
            ddx -= s.amplitude * s.omega * s.omega * sn;
        }
        (x, dx, ddx)
    }

    /// `x(t)` only.
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        self.offset + self.terms.iter().map(|s| s.amplitude * (s.omega * t + s.phase).sin()).sum::<f64>()
    }
}

/// One signal per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSignals<const N: usize>(pub [SumOfSines; N]);

impl<const N: usize> JointSignals<N> {
    /// All joints zero.
    pub fn zero() -> Self {
        Self(core::array::from_fn(|_| SumOfSines::default()))
    }

    /// `(x, ẋ, ẍ)` for all joints at `t`.
    #[inline]
    pub fn eval(&self, t: f64) -> (Vector<N>, Vector<N>, Vector<N>) {
        let (mut x, mut dx, mut ddx) = (Vector::<N>::zeros(), Vector::<N>::zeros(), Vector::<N>::zeros());
        for j in 0..N {
            (x[j], dx[j], ddx[j]) = self.0[j].eval(t);
        }
        (x, dx, ddx)
    }

    /// Values for all joints at `t`.
    #[inline]
    pub fn value(&self, t: f64) -> Vector<N> {
        Vector::<N>::from_fn(|j, _| self.0[j].value(t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_are_analytic() {
        let s = SumOfSines { offset: 0.5, terms: vec![Sine { amplitude: 2.0, omega: 3.0, phase: 0.1 }] };
        let (x, dx, ddx) = s.eval(0.7);
        let a: f64 = 3.0 * 0.7 + 0.1;
        assert!((x - (0.5 + 2.0 * a.sin())).abs() < 1e-15);
        assert!((dx - 6.0 * a.cos()).abs() < 1e-14);
        assert!((ddx + 18.0 * a.sin()).abs() < 1e-14);
        assert_eq!(s.value(0.7), x);
    }
}
