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
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The stream for one block: `keys` are the block's coordinates (e.g. side, wavelength
/// bits, block index). Distinct coordinates give independent streams.
pub fn stream(seed: u64, keys: &[u64]) -> WalkRng {
    let mut h = mix64(seed);
    for &k in keys {
        h = mix64(h ^ k);
    }
    WalkRng::seed_from_u64(h)
}

/// Four words of generator state from one 64-bit seed by SplitMix64, as
/// `seed_from_u64` fills xoshiro256++ (never all zero).
pub(crate) fn splitmix_state(seed: u64) -> [u64; 4] {
    let mut z = seed;
    let mut w = [0u64; 4];
    for x in &mut w {
        *x = mix64(z);
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    }
    if w == [0; 4] {
        w[0] = 1;
    }
    w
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
