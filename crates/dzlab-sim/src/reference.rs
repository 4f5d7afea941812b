//! # References `q_d(t)` on the control grid
//!
//! A reference gives, at every control sample `t_k = k T`, the desired joint angles with their first
//! two derivatives `(q_d, q̇_d, q̈_d)`, and, for controllers that look ahead (seed 002's actor input
//! `p_dᵏ⁺²`), the angles `n` samples later.
//!
//! - [`Reference::Sines`]: offset + sum of sinusoids per joint, evaluated along the grid by the
//!   exact rotation recurrence of [`Oscillators`] (study A's files);
//! - [`Reference::SinesExact`]: the same signals evaluated directly with `sin_cos` at every sample
//!   (study C's files: their frozen results were computed this way; the two agree to 1e-14);
//! - [`Reference::Table`]: one tabulated sample per control tick (a CSV table interpolated onto the
//!   grid, or the differential-IK line of the 6-joint pass); after the last entry it holds.

use crate::signal::{JointSignals, Oscillators};
use dzlab_core::Vector;

/// `(q_d, q̇_d, q̈_d)` \[rad, rad/s, rad/s²\].
pub type RefSample<const N: usize> = (Vector<N>, Vector<N>, Vector<N>);

/// A tabulated reference: entry `k` is the sample at `t_k = k T`.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceTable<const N: usize> {
    /// One sample per control tick, from `k = 0`.
    pub samples: Vec<RefSample<N>>,
}

impl<const N: usize> ReferenceTable<N> {
    /// Sample `k` (the last entry for `k` beyond the table).
    #[inline]
    pub fn at(&self, k: usize) -> RefSample<N> {
        self.samples[k.min(self.samples.len() - 1)]
    }
}

/// A joint reference (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub enum Reference<const N: usize> {
    /// Sums of sinusoids, evaluated by the rotation recurrence.
    Sines(JointSignals<N>),
    /// Sums of sinusoids, evaluated directly at each sample.
    SinesExact(JointSignals<N>),
    /// One sample per control tick.
    Table(ReferenceTable<N>),
}

impl<const N: usize> From<JointSignals<N>> for Reference<N> {
    fn from(s: JointSignals<N>) -> Self {
        Self::Sines(s)
    }
}

impl<const N: usize> Reference<N> {
    /// Sample `k` of the grid of period `T`, evaluated directly (sinusoids with `sin_cos` at
    /// `k T`): for tests and tools; a run walks the grid with a [`ReferenceCursor`].
    pub fn sample(&self, k: usize, period: f64) -> RefSample<N> {
        match self {
            Self::Sines(s) | Self::SinesExact(s) => s.eval(k as f64 * period),
            Self::Table(t) => t.at(k),
        }
    }
}

/// Walks a [`Reference`] along the control grid of period `T` (per-run state).
#[derive(Debug, Clone)]
pub struct ReferenceCursor<'a, const N: usize> {
    reference: &'a Reference<N>,
    period: f64,
    k: usize,
    oscillators: Option<Oscillators<N>>,
}

impl<'a, const N: usize> ReferenceCursor<'a, N> {
    /// Positioned at `k = 0`.
    pub fn new(reference: &'a Reference<N>, period: f64) -> Self {
        let oscillators = match reference {
            Reference::Sines(s) => Some(Oscillators::new(s, period)),
            _ => None,
        };
        Self { reference, period, k: 0, oscillators }
    }

    /// The sample at the current tick, then moves to the next one.
    #[inline]
    pub fn next_sample(&mut self) -> RefSample<N> {
        let k = self.k;
        self.k += 1;
        match (self.reference, &mut self.oscillators) {
            (Reference::Sines(_), Some(o)) => {
                let s = o.eval();
                o.advance();
                s
            }
            (Reference::SinesExact(s) | Reference::Sines(s), _) => s.eval(k as f64 * self.period),
            (Reference::Table(t), _) => t.at(k),
        }
    }

    /// `q_d` at `t_k + n T` for the tick `k` last returned by [`ReferenceCursor::next_sample`]
    /// (sinusoids evaluated directly at `t_k + n T`).
    #[inline]
    pub fn ahead(&self, n: usize) -> Vector<N> {
        let k = self.k.saturating_sub(1);
        match self.reference {
            Reference::Sines(s) | Reference::SinesExact(s) => s.value(k as f64 * self.period + n as f64 * self.period),
            Reference::Table(t) => t.at(k + n).0,
        }
    }
}
