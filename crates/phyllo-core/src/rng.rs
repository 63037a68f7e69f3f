//! Reproducible random streams: one independent generator per block of rays.
//!
//! A block's stream is keyed by the run's seed and the block's coordinates (side,
//! wavelength, block index), never by the thread that happens to run it, so the same
//! seed gives bit-identical results whatever the number of threads. The generator is
//! xoshiro256++ (Blackman & Vigna), seeded through SplitMix64 from a 64-bit key that is
//! itself a SplitMix64 hash chain of the coordinates.

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// The generator every walk uses.
pub type WalkRng = Xoshiro256PlusPlus;

/// SplitMix64's finaliser (Steele, Lea & Flood 2014): a bijective 64-bit mixer.
#[inline(always)]
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The stream for one block: `keys` are the block's coordinates (e.g. side, wavelength
/// bits, block index). Distinct coordinates give independent streams.
pub fn stream(seed: u64, keys: &[u64]) -> WalkRng {
    WalkRng::seed_from_u64(stream_key(seed, keys))
}

/// The 64-bit key [`stream`] seeds its generator from (the lanes seed theirs from it
/// too).
pub fn stream_key(seed: u64, keys: &[u64]) -> u64 {
    keys.iter().fold(mix64(seed), |h, &k| chain_key(h, k))
}

/// The key of one more coordinate `k` after the key `h`:
/// `stream_key(seed, [a, b]) == chain_key(stream_key(seed, [a]), b)`.
#[inline]
pub fn chain_key(h: u64, k: u64) -> u64 {
    mix64(h ^ k)
}

/// Two words of generator state from one 64-bit seed by SplitMix64, as
/// `seed_from_u64` fills a 128-bit state (xoshiro128++).
#[inline]
pub(crate) fn splitmix_pair(seed: u64) -> [u64; 2] {
    [mix64(seed), mix64(seed.wrapping_add(0x9E37_79B9_7F4A_7C15))]
}

/// A uniform number in `[0, 1)` with 53 random bits.
#[inline(always)]
pub fn uniform<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_by_key_and_repeat_by_key() {
        let mut a = stream(7, &[0, 1]);
        let mut b = stream(7, &[0, 1]);
        let mut c = stream(7, &[0, 2]);
        let xa: Vec<u64> = (0..4).map(|_| a.next_u64()).collect();
        let xb: Vec<u64> = (0..4).map(|_| b.next_u64()).collect();
        let xc: Vec<u64> = (0..4).map(|_| c.next_u64()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    #[test]
    fn keys_chain() {
        assert_eq!(stream_key(7, &[1, 2]), chain_key(stream_key(7, &[1]), 2));
    }

    #[test]
    fn uniform_mean_is_one_half() {
        let mut r = stream(1, &[]);
        let n = 200_000;
        let s: f64 = (0..n).map(|_| uniform(&mut r)).sum();
        let mean = s / n as f64;
        // sd of a U(0,1) mean: sqrt(1/12/n)
        let se = (1.0 / 12.0 / n as f64).sqrt();
        assert!((mean - 0.5).abs() < 4.0 * se, "mean {mean}");
    }
}
