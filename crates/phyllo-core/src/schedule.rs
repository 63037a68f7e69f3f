//! The one block scheduler every instrument and table runs on.
//!
//! Work is a set of independent *tasks* (a side and wavelength of a spectrum, a
//! side, wavelength and incidence of a goniophotometer, ...), each a sequence of
//! *blocks* of rays. A block is the unit of parallel work and of randomness: its
//! caller keys its generator by (seed, task coordinates, block index), never by the
//! thread that runs it. Blocks run in parallel on the caller's pool ([`Control`]), in
//! windows of a bounded number of blocks (so memory does not grow with the ray
//! count), and each task's block results are merged in block order, so sums are
//! bit-identical for any number of threads.
//!
//! With a tolerance (adaptive precision), the tasks run in batches: the first batch
//! has [`FIRST_BATCH_BLOCKS`] blocks, each later one doubles the blocks done so far,
//! up to the cap; after each batch a task whose `done` test holds stops. The schedule
//! depends only on whole batches' results, so it is thread-independent too. Between
//! blocks the scheduler checks for cancellation (Ctrl-C) and reports progress.

use crate::control::Control;
use crate::error::Result;
use rayon::prelude::*;

/// Rays per block of the instruments: the unit of parallel work and of random streams.
pub const BLOCK_RAYS: u64 = 16_384;

/// Blocks in the first batch of an adaptive run (65,536 rays); later batches double
/// the rays done so far, up to the cap.
pub const FIRST_BATCH_BLOCKS: u64 = 4;

/// Blocks in flight per worker thread: enough to balance the load, few enough that
/// the results of a window stay small whatever the ray count.
const BLOCKS_PER_THREAD: usize = 16;

/// How a run is cut into blocks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// Independent tasks.
    pub tasks: usize,
    /// Rays per task (the cap with `adaptive`).
    pub rays: u64,
    /// Rays per block.
    pub block_rays: u64,
    /// Batches of doubling size with a `done` test after each (adaptive precision);
    /// otherwise every task runs all its rays.
    pub adaptive: bool,
    /// Progress units per ray (a path-reuse walk serves every wavelength).
    pub progress_per_ray: u64,
}

impl Plan {
    /// `tasks` tasks of `rays` rays each in blocks of [`BLOCK_RAYS`], not adaptive.
    pub fn new(tasks: usize, rays: u64) -> Plan {
        Plan {
            tasks,
            rays,
            block_rays: BLOCK_RAYS,
            adaptive: false,
            progress_per_ray: 1,
        }
    }

    /// Blocks per task.
    pub fn blocks(&self) -> u64 {
        self.rays.div_ceil(self.block_rays)
    }

    /// Rays in block `b`.
    pub fn rays_in(&self, b: u64) -> u64 {
        self.block_rays.min(self.rays - b * self.block_rays)
    }
}

/// Run `plan`: `block(task, b, rays)` computes block `b` of `task`, `merge` adds a
/// block's result into its task's accumulator (started by `empty(task)`), in block
/// order; with `plan.adaptive`, a task stops after the first batch after which
/// `done(task, accumulator)` holds. Returns the accumulators in task order.
pub fn run<T, B>(
    control: &Control,
    plan: Plan,
    empty: impl Fn(usize) -> T,
    block: impl Fn(usize, u64, u64) -> B + Sync,
    merge: impl Fn(&mut T, B) + Sync,
    done: impl Fn(usize, &T) -> bool + Sync,
) -> Result<Vec<T>>
where
    T: Send,
    B: Send,
{
    let cap = plan.blocks();
    let mut acc: Vec<T> = (0..plan.tasks).map(&empty).collect();
    let mut active: Vec<usize> = (0..plan.tasks).collect();
    let mut b0 = 0u64;
    control.install(|| {
        let window = BLOCKS_PER_THREAD * rayon::current_num_threads().max(1);
        while b0 < cap && !active.is_empty() {
            let b1 = if plan.adaptive {
                cap.min(FIRST_BATCH_BLOCKS.max(2 * b0))
            } else {
                cap
            };
            // The batch's (task, block) pairs, task by task, a window at a time.
            let per = b1 - b0;
            let total = active.len() as u64 * per;
            let mut next = 0u64;
            while next < total {
                let end = total.min(next + window as u64);
                let results: Vec<B> = (0..(end - next) as usize)
                    .into_par_iter()
                    .with_max_len(1)
                    .map(|j| {
                        control.check_cancel()?;
                        let i = next + j as u64;
                        let t = active[(i / per) as usize];
                        let b = b0 + i % per;
                        let n = plan.rays_in(b);
                        let out = block(t, b, n);
                        control.report(n * plan.progress_per_ray);
                        Ok(out)
                    })
                    .collect::<Result<_>>()?;
                for (i, r) in (next..end).zip(results) {
                    merge(&mut acc[active[(i / per) as usize]], r);
                }
                next = end;
            }
            b0 = b1;
            if plan.adaptive {
                active.retain(|&t| !done(t, &acc[t]));
            }
        }
        Ok(())
    })?;
    Ok(acc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_merge_in_order_whatever_the_threads() {
        // Floating-point sums depend on their order; the result must not depend on
        // the pool.
        let plan = Plan {
            tasks: 3,
            rays: 1000,
            block_rays: 7,
            adaptive: false,
            progress_per_ray: 1,
        };
        let go = |threads| {
            let control = Control {
                threads: Some(threads),
                ..Control::default()
            };
            run(
                &control,
                plan,
                |_| (0.0f64, 0u64, 0u64),
                |t, b, n| (1.0 / (1.0 + (t as f64) * 3.7 + b as f64), n, b),
                |acc, (x, n, b)| {
                    assert_eq!(b, acc.2, "blocks of a task merge in order");
                    acc.0 += x;
                    acc.1 += n;
                    acc.2 += 1;
                },
                |_, _| false,
            )
            .unwrap()
        };
        let a = go(1);
        assert_eq!(a, go(3));
        assert!(a.iter().all(|x| x.1 == 1000));
    }

    #[test]
    fn adaptive_batches_double_until_done() {
        let plan = Plan {
            tasks: 2,
            rays: 100 * 10,
            block_rays: 10,
            adaptive: true,
            progress_per_ray: 1,
        };
        let blocks = run(
            &Control::default(),
            plan,
            |_| 0u64,
            |_, _, _| 1u64,
            |acc, x| *acc += x,
            |t, acc| t == 0 && *acc >= 8,
        )
        .unwrap();
        // Task 0: 4, then 8 blocks, then done; task 1 runs to the cap.
        assert_eq!(blocks, vec![8, 100]);
    }
}
