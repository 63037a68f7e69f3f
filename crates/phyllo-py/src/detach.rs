//! The one helper through which every long call runs (as polars' `utils.rs` has it).
//!
//! The core call runs on a scoped worker thread while the calling thread waits with the
//! interpreter released, in slices of [`SLICE`]; between slices it reattaches to call
//! `check_signals`, so Ctrl-C (or any signal handler that raises) stops the run: the
//! helper sets the core's cancel flag, waits for the worker to finish its current
//! block, and returns the Python exception.

use crate::error::to_py;
use phyllo_core::Control;
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::Duration;

/// How long the caller waits with the interpreter released before checking signals.
pub const SLICE: Duration = Duration::from_millis(50);

/// Run `f` with a [`Control`] on `threads` worker threads (`None` = all cores), with
/// the interpreter released, stopping on Ctrl-C; core errors become Python exceptions
/// (`Error::Cancelled` -> `KeyboardInterrupt`).
pub fn run_detached<T, F>(py: Python<'_>, threads: Option<usize>, f: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&Control) -> phyllo_core::Result<T> + Send,
{
    let cancel = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let (tx, rx) = channel::<()>();
        let cancel_ref = &cancel;
        let worker = scope.spawn(move || {
            let control = Control {
                threads,
                progress: None,
                cancel: Some(cancel_ref),
            };
            let out = f(&control);
            // The caller may already have gone away (it only stops listening after a
            // signal, once the cancel flag is set); nothing to do then.
            let _ = tx.send(());
            out
        });
        let mut rx: Receiver<()> = rx;
        loop {
            // The receiver travels into the released section and back: it is `Send`
            // but not `Sync`, so it cannot be borrowed there.
            let (back, finished) = py.detach(move || {
                let finished = !matches!(rx.recv_timeout(SLICE), Err(RecvTimeoutError::Timeout));
                (rx, finished)
            });
            rx = back;
            if finished {
                break;
            }
            if let Err(interrupt) = py.check_signals() {
                cancel.store(true, Ordering::Relaxed);
                // Wait (released) for the worker to stop at its next block; its result
                // (normally `Cancelled`) is superseded by the signal's exception.
                let _ = py.detach(move || worker.join());
                return Err(interrupt);
            }
        }
        match py.detach(move || worker.join()) {
            Ok(out) => out.map_err(to_py),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}
