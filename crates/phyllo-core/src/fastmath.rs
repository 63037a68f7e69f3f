//! Two elementary functions the hot loops need faster than libm gives them, each
//! tested against libm: the walk's azimuth `sincos(2 pi u)` and the path-reuse
//! estimator's `exp(x)` for `x <= 0`, written without branches so that the compiler
//! vectorises the loop over wavelengths.

use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2};

/// Taylor coefficients of `sin(t)/t` in `t^2`, highest first: `(-1)^n / (2n+1)!`.
const SIN_TAYLOR: [f64; 8] = [
    -1.0 / 1_307_674_368_000.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 39_916_800.0,
    1.0 / 362_880.0,
    -1.0 / 5040.0,
    1.0 / 120.0,
    -1.0 / 6.0,
    1.0,
];

/// Taylor coefficients of `cos(t)` in `t^2`, highest first: `(-1)^n / (2n)!`.
const COS_TAYLOR: [f64; 8] = [
    -1.0 / 87_178_291_200.0,
    1.0 / 479_001_600.0,
    -1.0 / 3_628_800.0,
    1.0 / 40_320.0,
    -1.0 / 720.0,
    1.0 / 24.0,
    -0.5,
    1.0,
];

/// Taylor coefficients of `exp(r)`, highest first: `1/n!` for n = 12..0.
const EXP_TAYLOR: [f64; 13] = [
    1.0 / 479_001_600.0,
    1.0 / 39_916_800.0,
    1.0 / 3_628_800.0,
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
    1.0,
];

/// `(sin, cos)` of `2 pi u` for `u` in `[0, 1)`, to about 1e-14.
///
/// The walk draws an azimuth at almost every event; libm's general `sin_cos` (with its
/// argument reduction for any real) was a fifth of the run time. Here the quadrant is
/// exact (`4u` split into integer and fraction), the remainder lies in
/// `[-pi/4, pi/4]`, where Taylor series to degree 14/15 are accurate to 2e-14, and the
/// result is rotated by `pi/4` and the quadrant.
#[inline(always)]
pub fn sincos_2pi(u: f64) -> (f64, f64) {
    let x = 4.0 * u;
    let q = x as i64; // u >= 0: truncation is floor
    let t = (x - q as f64 - 0.5) * FRAC_PI_2; // in [-pi/4, pi/4)
    let t2 = t * t;
    let mut s = SIN_TAYLOR[0];
    for c in &SIN_TAYLOR[1..] {
        s = s * t2 + c;
    }
    let s = s * t;
    let mut c = COS_TAYLOR[0];
    for k in &COS_TAYLOR[1..] {
        c = c * t2 + k;
    }
    // angle = q pi/2 + pi/4 + t
    let s1 = (s + c) * FRAC_1_SQRT_2;
    let c1 = (c - s) * FRAC_1_SQRT_2;
    match q & 3 {
        0 => (s1, c1),
        1 => (c1, -s1),
        2 => (-s1, -c1),
        _ => (-c1, s1),
    }
}

/// `exp(x)` for `x <= 0` (any `x < -708` gives 0), relative error below 1e-15.
///
/// Cody-Waite reduction `x = k ln2 + r`, `|r| <= ln2/2`, with `k` rounded by the
/// 1.5 * 2^52 trick (whose low mantissa bits then hold `k`), a degree-12 Taylor
/// polynomial for `exp(r)` (remainder < 2e-16), and `2^k` built from its exponent bits.
/// No branches: a loop over wavelengths that calls it vectorises.
#[inline(always)]
pub fn exp_neg(x: f64) -> f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
    const LN2_HI: f64 = 0.693_147_180_369_123_8; // fdlibm's ln2_hi (0x3fe62e42fee00000)
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let xc = x.max(-708.0);
    let t = xc * std::f64::consts::LOG2_E + MAGIC;
    let kf = t - MAGIC;
    let r = (xc - kf * LN2_HI) - kf * LN2_LO;
    // Horner over 1/n!, n = 12..0 (unrolled by the compiler).
    let mut p = EXP_TAYLOR[0];
    for c in &EXP_TAYLOR[1..] {
        p = p * r + c;
    }
    let k = (t.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64);
    let scale = f64::from_bits(((k + 1023) as u64) << 52);
    if x < -708.0 {
        0.0
    } else {
        p * scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_sincos_matches_libm() {
        for i in 0..100_000 {
            let u = i as f64 / 100_000.0;
            let (s, c) = sincos_2pi(u);
            let (s0, c0) = (std::f64::consts::TAU * u).sin_cos();
            assert!((s - s0).abs() < 1e-13 && (c - c0).abs() < 1e-13, "u={u}");
        }
        let (s, c) = sincos_2pi(1.0 - f64::EPSILON);
        assert!((s.abs()) < 1e-13 && (c - 1.0).abs() < 1e-13);
    }

    #[test]
    fn fast_exp_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..=200_000 {
            let x = -(i as f64) * 708.0 / 200_000.0;
            let (a, b) = (exp_neg(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        for x in [0.0, -1e-300, -1e-12, -0.5, -0.3465, -1.0] {
            assert!(((exp_neg(x) - x.exp()) / x.exp()).abs() < 1e-15, "{x}");
        }
        assert!(worst < 1e-15, "worst relative error {worst}");
        assert_eq!(exp_neg(-709.0), 0.0);
        assert_eq!(exp_neg(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp_neg(0.0), 1.0);
    }
}
