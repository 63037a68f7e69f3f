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
//! has [`FIRST_BATCH_BLOCKS`] blocks; after each batch every task reports its
//! *shortfall*, the largest ratio of one of its standard errors to the one asked for.
//! A task whose shortfall is 1 or less stops; the others run on to the rays their
//! shortfall predicts (standard errors fall as `1/sqrt(rays)`, so the rays must grow
//! by the shortfall squared), with a margin of [`MARGIN`], at least one block and at
//! most [`MAX_GROWTH`] times the rays done, up to the cap. The schedule depends only
//! on whole batches' results, so it is thread-independent too. Between blocks the
//! scheduler checks for cancellation (Ctrl-C) and reports progress.

use crate::control::Control;
use crate::error::Result;
use rayon::prelude::*;

/// Rays per block of the instruments: the unit of parallel work and of random streams.
pub const BLOCK_RAYS: u64 = 16_384;

/// Blocks in the first batch of an adaptive run (65,536 rays); later batches run to
/// the rays that the standard errors so far predict (see the module's text).
pub const FIRST_BATCH_BLOCKS: u64 = 4;

/// The factor on the predicted rays of an adaptive batch: 5% more rays (2.5% on the
/// standard errors), so that the batch after the first usually ends the task rather
/// than falling just short of its tolerance.
pub const MARGIN: f64 = 1.05;

/// The most an adaptive batch multiplies the rays done so far, which bounds the cost of
/// a shortfall estimated from few rays.
pub const MAX_GROWTH: u64 = 16;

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
    /// Batches sized by each task's shortfall, tested after each (adaptive
    /// precision); otherwise every task runs all its rays.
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

/// The blocks a task runs to after `done` blocks with shortfall `shortfall` (the
/// largest ratio of a standard error to the one asked for), up to `cap`: the rays the
/// shortfall predicts, times [`MARGIN`], at least one block more and at most
/// [`MAX_GROWTH`] times `done`.
pub fn next_target(done: u64, shortfall: f64, cap: u64) -> u64 {
    let most = done.saturating_mul(MAX_GROWTH).max(done + 1);
    let predicted = (done as f64 * shortfall * shortfall * MARGIN).ceil();
    // A NaN shortfall takes the most (a float's conversion saturates otherwise).
    let predicted = if predicted.is_nan() {
        most
    } else {
        predicted as u64
    };
    predicted.clamp(done + 1, most).min(cap)
}

/// Run `plan`: `block(task, b, rays)` computes block `b` of `task`, `merge` adds a
/// block's result into its task's accumulator (started by `empty(task)`), in block
/// order; with `plan.adaptive`, after each batch `shortfall(task, accumulator)` (the
/// largest ratio of the task's standard errors to the ones asked for) stops the task
/// at 1 or less and otherwise sizes its next batch ([`next_target`]). Returns the
/// accumulators in task order.
pub fn run<T, B>(
    control: &Control,
    plan: Plan,
    empty: impl Fn(usize) -> T,
    block: impl Fn(usize, u64, u64) -> B + Sync,
    merge: impl Fn(&mut T, B) + Sync,
    shortfall: impl Fn(usize, &T) -> f64 + Sync,
) -> Result<Vec<T>>
where
    T: Send,
    B: Send,
{
    let cap = plan.blocks();
    let mut acc: Vec<T> = (0..plan.tasks).map(&empty).collect();
    // Each running task with the blocks it has done and the blocks of its batch.
    let first = if plan.adaptive {
        cap.min(FIRST_BATCH_BLOCKS)
    } else {
        cap
    };
    let mut active: Vec<(usize, u64, u64)> = (0..plan.tasks).map(|t| (t, 0, first)).collect();
    control.install(|| {
        let window = BLOCKS_PER_THREAD * rayon::current_num_threads().max(1);
        while !active.is_empty() {
            // The batch's (task, block) pairs, task by task, a window at a time:
            // pair `i` is block `i - starts[a]` of the batch of `active[a]`.
            let mut starts = Vec::with_capacity(active.len() + 1);
            let mut total = 0u64;
            for &(_, b0, b1) in &active {
                starts.push(total);
                total += b1 - b0;
            }
            let pair = |i: u64| {
                let a = starts.partition_point(|&s| s <= i) - 1;
                let (t, b0, _) = active[a];
                (t, b0 + (i - starts[a]))
            };
            let mut next = 0u64;
            while next < total {
                let end = total.min(next + window as u64);
                let results: Vec<B> = (0..(end - next) as usize)
                    .into_par_iter()
                    .with_max_len(1)
                    .map(|j| {
                        control.check_cancel()?;
                        let (t, b) = pair(next + j as u64);
                        let n = plan.rays_in(b);
                        let out = block(t, b, n);
                        control.report(n * plan.progress_per_ray);
                        Ok(out)
                    })
                    .collect::<Result<_>>()?;
                for (i, r) in (next..end).zip(results) {
                    merge(&mut acc[pair(i).0], r);
                }
                next = end;
            }
            active = active
                .iter()
                .filter_map(|&(t, _, b1)| {
                    if b1 >= cap || !plan.adaptive {
                        return None;
                    }
                    let short = shortfall(t, &acc[t]);
                    (short > 1.0).then(|| (t, b1, next_target(b1, short, cap)))
                })
                .collect();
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
                |_, _| 0.0,
            )
            .unwrap()
        };
        let a = go(1);
        assert_eq!(a, go(3));
        assert!(a.iter().all(|x| x.1 == 1000));
    }

    #[test]
    fn adaptive_batches_follow_the_shortfall_until_done() {
        let plan = Plan {
            tasks: 3,
            rays: 100 * 10,
            block_rays: 10,
            adaptive: true,
            progress_per_ray: 1,
        };
        // Standard errors that fall as 1/sqrt(blocks), reaching the tolerance at 30
        // blocks (task 0) and never (task 2); task 1 is done after its first batch.
        let blocks = run(
            &Control::default(),
            plan,
            |_| 0u64,
            |_, _, _| 1u64,
            |acc, x| *acc += x,
            |t, acc| match t {
                0 => (30.0 / *acc as f64).sqrt(),
                1 => 0.5,
                _ => f64::INFINITY,
            },
        )
        .unwrap();
        // Task 0: 4 blocks, then ceil(4 * 7.5 * 1.05) = 32 and done; task 2 grows
        // 16-fold per batch to the cap.
        assert_eq!(blocks, vec![32, 4, 100]);
    }

    #[test]
    fn next_target_is_the_prediction_within_its_bounds() {
        assert_eq!(next_target(10, 2.0, 1000), 42); // 10 * 4 * 1.05
        assert_eq!(next_target(10, 1.0001, 1000), 11); // at least one block more
        assert_eq!(next_target(10, 100.0, 1000), 160); // at most 16 times
        assert_eq!(next_target(10, f64::NAN, 1000), 160);
        assert_eq!(next_target(10, 100.0, 50), 50); // the cap
    }
}
