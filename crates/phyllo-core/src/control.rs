//! How a caller steers a long run: thread count, progress and cancellation.

use crate::error::{Error, Result};
use std::sync::atomic::{AtomicBool, Ordering};

/// The most worker threads a run may ask for.
pub const MAX_THREADS: usize = 1024;

/// Check a thread count: from 1 to [`MAX_THREADS`].
pub fn check_threads(threads: u64) -> Result<usize> {
    if (1..=MAX_THREADS as u64).contains(&threads) {
        Ok(threads as usize)
    } else {
        Err(Error::invalid(
            "threads",
            threads,
            "an integer from 1 to 1024 (default: all cores)",
        ))
    }
}

/// Run options that do not change results (the seed does; the thread count never does).
#[derive(Default, Clone, Copy)]
pub struct Control<'a> {
    /// Number of worker threads; `None` = all cores.
    pub threads: Option<usize>,
    /// Called from worker threads with the number of rays just finished.
    pub progress: Option<&'a (dyn Fn(u64) + Sync)>,
    /// When set to true, the run stops at the next block with [`Error::Cancelled`].
    pub cancel: Option<&'a AtomicBool>,
}

impl Control<'_> {
    /// Run `f` on a pool of the requested size.
    pub fn install<T: Send>(&self, f: impl FnOnce() -> Result<T> + Send) -> Result<T> {
        match self.threads {
            None => f(),
            Some(n) if check_threads(n as u64).is_err() => {
                Err(check_threads(n as u64).unwrap_err())
            }
            Some(n) => rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| Error::parse(format!("cannot start {n} threads: {e}")))?
                .install(f),
        }
    }

    /// An error if the caller asked to stop.
    pub fn check_cancel(&self) -> Result<()> {
        match self.cancel {
            Some(c) if c.load(Ordering::Relaxed) => Err(Error::Cancelled),
            _ => Ok(()),
        }
    }

    /// Report finished rays.
    pub fn report(&self, rays: u64) {
        if let Some(p) = self.progress {
            p(rays);
        }
    }
}
