//! What feeds the lanes: a xoshiro128++ stream per lane, and the instrument's queue of
//! new rays (incident directions, split depths and absorption budgets, drawn [`LANES`]
//! at a time).

// Lanes are indexed in step across several arrays: the loops that vectorise.
#![allow(clippy::needless_range_loop)]

use super::{Start, LANES};
use crate::rng::{splitmix_pair, WalkRng};
use crate::source::RaySource;
use crate::vec3::Vec3;
use rand_core::Rng;

/// xoshiro128++ (Blackman & Vigna) on every lane at once: 32-bit words, so that a
/// vector holds as many generators as it holds `f32` lanes.
pub(crate) struct LaneRng {
    pub(super) s: [[u32; LANES]; 4],
}

impl LaneRng {
    /// Every lane seeded from the next output of the block's stream.
    pub(crate) fn new(block: &mut WalkRng) -> LaneRng {
        let mut r = LaneRng {
            s: [[0u32; LANES]; 4],
        };
        for i in 0..LANES {
            r.seed(i, block.next_u64());
        }
        r
    }

    /// Lanes to be seeded one by one ([`Self::seed`]) before they draw.
    pub(crate) fn unseeded() -> LaneRng {
        LaneRng {
            s: [[0u32; LANES]; 4],
        }
    }

    /// Seed lane `i` from `seed` as `Xoshiro128PlusPlus::seed_from_u64(seed)` does
    /// (the state from two SplitMix64 outputs; never all zero).
    #[inline]
    pub(crate) fn seed(&mut self, i: usize, seed: u64) {
        self.set(i, Self::state_of(seed));
    }

    /// The state [`Self::seed`] gives a lane from `seed`.
    #[inline(always)]
    pub(crate) fn state_of(seed: u64) -> [u32; 4] {
        let [w0, w1] = splitmix_pair(seed);
        let s = [w0 as u32, (w0 >> 32) as u32, w1 as u32, (w1 >> 32) as u32];
        // All zero is xoshiro's one forbidden state.
        let zero = u32::from(s == [0; 4]);
        [s[0] | zero, s[1], s[2], s[3]]
    }

    /// Put the state `s` (from [`Self::state_of`]) into lane `i`.
    #[inline(always)]
    pub(crate) fn set(&mut self, i: usize, s: [u32; 4]) {
        for j in 0..4 {
            self.s[j][i] = s[j];
        }
    }

    /// The next uniform of lane `i` alone.
    #[inline]
    pub(crate) fn uniform_of(&mut self, i: usize) -> f32 {
        let mut w = [self.s[0][i], self.s[1][i], self.s[2][i], self.s[3][i]];
        let u = next_uniform(&mut w);
        for j in 0..4 {
            self.s[j][i] = w[j];
        }
        u
    }

    /// One uniform in `[0, 1)` per lane ([`next_uniform`] on each lane's state).
    #[inline(always)]
    fn uniform(&mut self) -> [f32; LANES] {
        let mut out = [0.0; LANES];
        for (i, o) in out.iter_mut().enumerate() {
            let mut w = [self.s[0][i], self.s[1][i], self.s[2][i], self.s[3][i]];
            *o = next_uniform(&mut w);
            for j in 0..4 {
                self.s[j][i] = w[j];
            }
        }
        out
    }
}

/// One step of xoshiro128++ on the state `w`, as a uniform in `[0, 1)` on the grid of
/// `2^-24` (the 24 high bits of the output, as `rand` makes an `f32`).
#[inline(always)]
pub(crate) fn next_uniform(w: &mut [u32; 4]) -> f32 {
    let r = w[0].wrapping_add(w[3]).rotate_left(7).wrapping_add(w[0]);
    let t = w[1] << 9;
    w[2] ^= w[0];
    w[3] ^= w[1];
    w[1] ^= w[2];
    w[0] ^= w[3];
    w[2] ^= t;
    w[3] = w[3].rotate_left(11);
    // The 24-bit integer converts exactly (as a 32-bit signed integer, which SIMD
    // units convert in one instruction).
    ((r >> 8) as i32) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// The optical depth a ray crosses before it is absorbed, Exp(1), from a uniform `u`:
/// `-ln(1 - u)`, with `1 - u` in `[2^-24, 1]` (so at most 16.6: a ray is absorbed in
/// the crossing that takes it past 16.6 optical depths, which a ray survives with
/// probability 6e-8).
#[inline(always)]
pub(crate) fn exp1<const FUSED: bool>(u: f32) -> f32 {
    -crate::fastmath::ln_unit_f32::<FUSED>(1.0 - u)
}

/// The next rays of an instrument's source, drawn [`LANES`] at a time from the lanes'
/// streams: incident direction, split depth and absorption budget.
pub(super) struct Queue {
    dx: [f32; LANES],
    dy: [f32; LANES],
    dz: [f32; LANES],
    p: [f32; LANES],
    tau: [f32; LANES],
    /// The next one to hand out, and how many were drawn.
    head: usize,
    len: usize,
}

impl Queue {
    pub(super) fn new() -> Queue {
        Queue {
            dx: [0.0; LANES],
            dy: [0.0; LANES],
            dz: [0.0; LANES],
            p: [0.0; LANES],
            tau: [0.0; LANES],
            head: 0,
            len: 0,
        }
    }

    /// The next ray into the leaf going `down` (or up): an analog one with its budget,
    /// or with `white = Some(a_min)` a path-reuse one with its roulette's coefficient.
    #[inline(always)]
    pub(super) fn pop<const FUSED: bool, S: RaySource>(
        &mut self,
        lanes: &mut LaneRng,
        source: &S,
        split: bool,
        down: bool,
        white: Option<f32>,
    ) -> Start {
        while self.head == self.len {
            self.refill::<FUSED, S>(lanes, source, split, white.is_none());
        }
        let i = self.head;
        self.head += 1;
        Start {
            d: Vec3::new(self.dx[i], self.dy[i], self.dz[i]),
            down,
            p: self.p[i],
            budget: self.tau[i],
            a_min: white.unwrap_or(0.0),
            stack: 0,
        }
    }

    /// Draw [`LANES`] candidates and keep those the source accepts, in lane order;
    /// their budgets only with `budget` (0 otherwise: a path-reuse walk's path).
    #[inline(always)]
    fn refill<const FUSED: bool, S: RaySource>(
        &mut self,
        lanes: &mut LaneRng,
        source: &S,
        split: bool,
        budget: bool,
    ) {
        let mut d = [[0.0f32; 3]; LANES];
        let mut ok = [true; LANES];
        if let Some(v) = source.fixed() {
            d = [[v.x as f32, v.y as f32, v.z as f32]; LANES];
        } else {
            let u = [
                lanes.uniform(),
                lanes.uniform(),
                lanes.uniform(),
                lanes.uniform(),
                lanes.uniform(),
            ];
            for i in 0..LANES {
                let (v, keep) = source.direction([
                    f64::from(u[0][i]),
                    f64::from(u[1][i]),
                    f64::from(u[2][i]),
                    f64::from(u[3][i]),
                    f64::from(u[4][i]),
                ]);
                ok[i] = keep;
                d[i] = [v.x as f32, v.y as f32, v.z as f32];
            }
        }
        let p = if split { lanes.uniform() } else { [0.0; LANES] };
        let mut tau = [0.0; LANES];
        if budget {
            let u = lanes.uniform();
            for i in 0..LANES {
                tau[i] = exp1::<FUSED>(u[i]);
            }
        }
        self.head = 0;
        self.len = 0;
        for i in 0..LANES {
            if ok[i] {
                let j = self.len;
                (self.dx[j], self.dy[j], self.dz[j]) = (d[i][0], d[i][1], d[i][2]);
                self.p[j] = p[i];
                self.tau[j] = tau[i];
                self.len += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro128PlusPlus;

    #[test]
    fn lane_generator_is_xoshiro128plusplus() {
        // The lanes' generator gives the same outputs as rand_xoshiro's from the same
        // SplitMix64 seeding, as uniforms from their 24 high bits.
        for seed in [0u64, 1, 2026, u64::MAX] {
            let mut lanes = LaneRng {
                s: [[0u32; LANES]; 4],
            };
            lanes.seed(3, seed);
            let mut r = Xoshiro128PlusPlus::seed_from_u64(seed);
            for _ in 0..64 {
                let x = r.next_u32();
                let expect = (x >> 8) as f32 / (1u32 << 24) as f32;
                assert_eq!(lanes.uniform()[3], expect);
            }
        }
    }
}
