//! What feeds the lanes: a xoshiro256++ stream per lane, and the queue of new rays'
//! incident directions, split depths and absorption budgets, drawn [`LANES`] at a time.

// Lanes are indexed in step across several arrays: the loops that vectorise.
#![allow(clippy::needless_range_loop)]

use super::LANES;
use crate::fastmath::ln_unit_with;
use crate::rng::{splitmix_state, WalkRng};
use crate::source::RaySource;
use crate::vec3::Vec3;
use rand_core::Rng;

/// xoshiro256++ on every lane at once (the generator of [`WalkRng`]).
pub(super) struct LaneRng {
    pub(super) s: [[u64; LANES]; 4],
}

impl LaneRng {
    pub(super) fn new(block: &mut WalkRng) -> LaneRng {
        let mut s = [[0u64; LANES]; 4];
        for i in 0..LANES {
            let w = splitmix_state(block.next_u64());
            for j in 0..4 {
                s[j][i] = w[j];
            }
        }
        LaneRng { s }
    }

    /// One uniform in `[0, 1)` per lane ([`next_uniform`] on each lane's state).
    #[inline(always)]
    fn uniform(&mut self) -> [f64; LANES] {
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

/// One step of xoshiro256++ on the state `w`, as a uniform in `[0, 1)` on a grid of
/// `2^-52` (the 52 high bits of the output as a mantissa), as [`LaneRng::uniform`].
#[inline(always)]
pub(super) fn next_uniform(w: &mut [u64; 4]) -> f64 {
    let r = w[0].wrapping_add(w[3]).rotate_left(23).wrapping_add(w[0]);
    let t = w[1] << 17;
    w[2] ^= w[0];
    w[3] ^= w[1];
    w[1] ^= w[2];
    w[0] ^= w[3];
    w[2] ^= t;
    w[3] = w[3].rotate_left(45);
    f64::from_bits((r >> 12) | 0x3ff0_0000_0000_0000) - 1.0
}

/// The next rays' incident directions, split depths and absorption budgets, drawn
/// [`LANES`] at a time from the lanes' streams.
pub(super) struct Queue {
    dx: [f64; LANES],
    dy: [f64; LANES],
    dz: [f64; LANES],
    p: [f64; LANES],
    tau: [f64; LANES],
    /// The next one to hand out, and how many were drawn.
    head: usize,
    len: usize,
}

/// A new ray: direction, split depth (0 without a split) and absorption budget.
pub(super) type Fresh = (Vec3, f64, f64);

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

    /// The next ray.
    #[inline(always)]
    pub(super) fn pop<const FUSED: bool, S: RaySource>(
        &mut self,
        lanes: &mut LaneRng,
        source: &S,
        split: bool,
    ) -> Fresh {
        while self.head == self.len {
            self.refill::<FUSED, S>(lanes, source, split);
        }
        let i = self.head;
        self.head += 1;
        (
            Vec3::new(self.dx[i], self.dy[i], self.dz[i]),
            self.p[i],
            self.tau[i],
        )
    }

    /// Draw [`LANES`] candidates and keep those the source accepts, in lane order.
    #[inline(always)]
    fn refill<const FUSED: bool, S: RaySource>(
        &mut self,
        lanes: &mut LaneRng,
        source: &S,
        split: bool,
    ) {
        let mut d = [[0.0; 3]; LANES];
        let mut ok = [true; LANES];
        if let Some(v) = source.fixed() {
            d = [[v.x, v.y, v.z]; LANES];
        } else {
            let u = [
                lanes.uniform(),
                lanes.uniform(),
                lanes.uniform(),
                lanes.uniform(),
                lanes.uniform(),
            ];
            for i in 0..LANES {
                let (v, keep) = source.direction([u[0][i], u[1][i], u[2][i], u[3][i], u[4][i]]);
                ok[i] = keep;
                d[i] = [v.x, v.y, v.z];
            }
        }
        let p = if split { lanes.uniform() } else { [0.0; LANES] };
        // The optical depth the ray will cross before it is absorbed: Exp(1), as
        // -ln(1 - u) with 1 - u in (0, 1].
        let u = lanes.uniform();
        let mut tau = [0.0; LANES];
        for i in 0..LANES {
            tau[i] = -ln_unit_with::<FUSED>(1.0 - u[i]);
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

    #[test]
    fn lane_generator_is_xoshiro256plusplus() {
        // The lanes' generator gives the same outputs as rand_xoshiro's from the same
        // SplitMix64 seeding, as uniforms from their 52 high bits.
        for seed in [0u64, 1, 2026, u64::MAX] {
            let mut w = splitmix_state(seed);
            let mut r = WalkRng::seed_from_u64(seed);
            for _ in 0..64 {
                let x = r.next_u64();
                let expect = f64::from_bits((x >> 12) | 0x3ff0_0000_0000_0000) - 1.0;
                assert_eq!(next_uniform(&mut w), expect);
            }
        }
    }
}
