//! # A process-wide stop request that every run polls
//!
//! One flag for the whole process: [`request`] sets it (a signal handler, an embedding front end
//! such as the Python package on Ctrl-C), [`clear`] resets it, [`requested`] reads it. The engine
//! loop ([`super::run_in`]) reads it every [`EVERY`] control samples and stops the run there as
//! [`Termination::Interrupted`](super::Termination::Interrupted), so every run anywhere (a study's
//! runs included) stops without an observer of its own; the batched loop and the offline
//! identification read it at the same kind of interval, and the studies return
//! [`ScenarioError::Interrupted`](crate::scenario::ScenarioError::Interrupted) after a run that it
//! stopped. A read is one relaxed atomic load (no allocation, no lock after the first call), and a
//! run that is not interrupted computes exactly what it computes without the flag.
//!
//! The flag is an `Arc<AtomicBool>` ([`shared`]) so that `signal-hook` can set it from a signal
//! handler (`dzlab`'s `stream::install_interrupt_handler`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

/// How often (in control samples, a power of two) the engine loop reads the flag: at 1–100 µs a
/// sample, a stop is seen within a few milliseconds of the request.
pub const EVERY: usize = 256;

/// The flag itself, for a signal handler that sets it (`signal_hook::flag::register`).
pub fn shared() -> &'static Arc<AtomicBool> {
    FLAG.get_or_init(|| Arc::new(AtomicBool::new(false)))
}

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// Asks every run in the process to stop at its next check.
pub fn request() {
    shared().store(true, Ordering::Relaxed);
}

/// Withdraws the request (a front end that has turned it into its own error, so that its next
/// call runs).
pub fn clear() {
    if let Some(f) = FLAG.get() {
        f.store(false, Ordering::Relaxed);
    }
}

/// Whether a stop was requested. Never allocates: a flag not made yet was never set (a run's
/// first read must not be its one allocation, `tests/engine_no_alloc.rs`).
#[inline]
pub fn requested() -> bool {
    FLAG.get().is_some_and(|f| f.load(Ordering::Relaxed))
}

/// Whether the loop at sample `k` should stop: every [`EVERY`]-th sample, the flag.
#[inline(always)]
pub fn due(k: usize) -> bool {
    k & (EVERY - 1) == 0 && requested()
}
