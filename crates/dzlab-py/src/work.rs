//! Work off the GIL that Ctrl-C stops, and no Rust panic into Python.
//!
//! [`interruptible`] runs a call's work on a thread of its own with the GIL released, while the
//! calling thread waits for it in slices of [`POLL`]: between two slices it takes the GIL and runs
//! Python's signal handlers ([`Python::check_signals`]; they run on the main thread only). When a
//! handler raises (Ctrl-C: `KeyboardInterrupt`), it sets dzlab's interrupt flag
//! ([`dzlab::stream::request_interrupt`], dzlab-sim's process-wide `engine::interrupt` flag),
//! which every engine loop reads every few hundred control samples (a study's runs included; the
//! [`dzlab::stream::Interrupt`] observer, the sweep and Monte Carlo schedulers after each sample
//! or run) and so does the offline identification, waits for the work to stop, and raises the
//! handler's exception. The flag is
//! cleared when the last call in progress returns, so the next call runs normally. A panic of the
//! work (or of a call's own code, [`no_panic`]) is raised as `DzlabError` with its message, never
//! as `pyo3_runtime.PanicException`.

use crate::DzlabError;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use std::any::Any;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::mpsc::{RecvTimeoutError, channel};
use std::sync::{Mutex, PoisonError};
use std::time::Duration;

/// How often a waiting call runs Python's signal handlers: the bound on the time from a Ctrl-C to
/// the interrupt flag (the work then stops at its next control sample).
pub const POLL: Duration = Duration::from_millis(20);

/// Stack of a work thread (the main thread's 8 MiB, not a spawned thread's 2 MiB: long chains
/// build on the stack).
const STACK: usize = 8 << 20;

/// Calls in progress (any thread); the last one to return clears the interrupt flag.
static ACTIVE: Mutex<usize> = Mutex::new(0);

struct Active;

impl Active {
    fn enter() -> Self {
        *ACTIVE.lock().unwrap_or_else(PoisonError::into_inner) += 1;
        Active
    }
}

impl Drop for Active {
    fn drop(&mut self) {
        let mut n = ACTIVE.lock().unwrap_or_else(PoisonError::into_inner);
        *n -= 1;
        if *n == 0 {
            dzlab::stream::clear_interrupt();
        }
    }
}

/// The message of a panic's payload.
fn panic_text(p: &(dyn Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

/// A panic as `DzlabError`.
fn panic_error(p: &(dyn Any + Send)) -> PyErr {
    DzlabError::new_err(format!("internal error (a bug in dzlab): {}", panic_text(p)))
}

/// Runs `f` (a call's own code, with the GIL), a panic raised as `DzlabError`.
pub fn no_panic<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|p| Err(panic_error(p.as_ref())))
}

/// Runs `work` on a thread of its own with the GIL released; a signal handler that raises while it
/// runs (Ctrl-C) stops it within [`POLL`] plus a control sample and its exception is raised. An
/// error of the work is `DzlabError` with the command line's one-line text, a panic `DzlabError`
/// with the panic's message.
pub fn interruptible<T: Send>(py: Python<'_>, work: impl FnOnce() -> anyhow::Result<T> + Send) -> PyResult<T> {
    let active = Active::enter();
    let result = std::thread::scope(|s| -> PyResult<T> {
        let (tx, mut rx) = channel::<()>();
        let handle = std::thread::Builder::new()
            .name("dzlab".into())
            .stack_size(STACK)
            .spawn_scoped(s, move || {
                let r = catch_unwind(AssertUnwindSafe(work));
                drop(tx); // wakes the waiting thread
                r
            })
            .map_err(|e| DzlabError::new_err(format!("cannot start a thread: {e}")))?;
        let mut signal = None;
        loop {
            let (r, back) = py.detach(move || (rx.recv_timeout(POLL), rx));
            rx = back;
            if !matches!(r, Err(RecvTimeoutError::Timeout)) {
                break;
            }
            if let Err(e) = py.check_signals() {
                dzlab::stream::request_interrupt();
                signal = Some(e);
                break;
            }
        }
        let joined = py.detach(move || handle.join());
        if let Some(e) = signal {
            return Err(e);
        }
        // Another thread's interrupt stopped this work too (the flag is the process's).
        if dzlab::stream::interrupted() {
            return Err(PyKeyboardInterrupt::new_err("interrupted (a KeyboardInterrupt in another thread)"));
        }
        match joined {
            Ok(Ok(r)) => r.map_err(crate::err),
            Ok(Err(p)) | Err(p) => Err(panic_error(p.as_ref())),
        }
    });
    drop(active);
    result
}
