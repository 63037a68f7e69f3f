//! How a long command runs: a progress bar on a terminal, and Ctrl-C (SIGINT) or
//! SIGTERM stopping the work at the next block, with one line and the conventional
//! exit status (130 or 143), nothing written and no process left behind.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

/// Set by SIGINT or SIGTERM; the core's cancel flag.
static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();
/// The signal that set it (2 or 15), 0 before.
static SIGNAL: AtomicU8 = AtomicU8::new(0);

/// Register the handlers (once): a signal sets the stop flag; the run then stops at
/// its next block.
pub fn install() {
    let stop = STOP
        .get_or_init(|| Arc::new(AtomicBool::new(false)))
        .clone();
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let flag = Arc::new(AtomicBool::new(false));
        // A second signal of the same kind ends the process at once.
        let _ = signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, flag.clone());
        let _ = signal_hook::flag::register(sig, flag);
        let _ = signal_hook::flag::register(sig, stop.clone());
        // SAFETY: the closure only stores an atomic, which is async-signal-safe.
        let _ = unsafe {
            signal_hook::low_level::register(sig, move || {
                SIGNAL.store(sig as u8, Ordering::Relaxed);
            })
        };
    }
}

/// The stop flag (never set before [`install`]).
pub fn stop_flag() -> &'static AtomicBool {
    STOP.get_or_init(|| Arc::new(AtomicBool::new(false)))
}

/// Whether a signal asked to stop.
pub fn stopped() -> bool {
    stop_flag().load(Ordering::Relaxed)
}

/// The exit status for a run stopped by a signal: 128 + its number.
pub fn exit_status() -> u8 {
    match SIGNAL.load(Ordering::Relaxed) {
        0 => 130,
        s => 128 + s,
    }
}

/// A progress bar on stderr that appears once a run has lasted a second, and only
/// when stderr is a terminal.
pub struct Progress {
    bar: ProgressBar,
    start: Instant,
    shown: AtomicBool,
}

impl Progress {
    /// A bar for `total` rays.
    pub fn new(total: u64) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template(
                "{bar:40} {percent:>3}% {human_pos}/{human_len} rays, eta {eta}",
            )
            .expect("valid template"),
        );
        Progress {
            bar,
            start: Instant::now(),
            shown: AtomicBool::new(false),
        }
    }

    /// Count finished rays.
    pub fn inc(&self, n: u64) {
        if !self.shown.load(Ordering::Relaxed)
            && self.start.elapsed().as_secs_f64() > 1.0
            && !self.shown.swap(true, Ordering::Relaxed)
        {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        self.bar.inc(n);
    }

    /// Remove the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// Run `f` with a [`phyllo_core::Control`] on `threads` threads, a progress bar of
/// `total` rays and the signal flag as its cancel flag.
pub fn with_control<T>(
    threads: Option<usize>,
    total: u64,
    f: impl FnOnce(&phyllo_core::Control) -> phyllo_core::Result<T>,
) -> Result<T, crate::Failure> {
    let progress = Progress::new(total);
    let report = |n: u64| progress.inc(n);
    let control = phyllo_core::Control {
        threads,
        progress: Some(&report),
        cancel: Some(stop_flag()),
    };
    let out = f(&control);
    progress.finish();
    Ok(out?)
}
