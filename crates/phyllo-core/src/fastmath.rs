//! The elementary functions the hot loops need faster than libm gives them, each
//! tested against libm: the walk's azimuth `sincos(2 pi u)`, the lobe's and the
//! absorption budget's `ln(u)` for `u` in `(0, 1]`, the sieve effect's `cos(mu)` and
//! the path-reuse estimator's `exp(x)` for `x <= 0`, written without branches so that
//! loops over lanes and wavelengths vectorise. Each in `f64` (to about 1e-15) and in
//! `f32` for the SIMD lanes (to about 2e-7, with polynomials of the degree that needs;
//! [`crate::real`]).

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
    sincos_2pi_with::<false>(u)
}

/// [`sincos_2pi`], its polynomials evaluated with fused multiply-adds when `FUSED`.
/// The quadrant is applied by selects, not a branch, so that loops over lanes
/// vectorise; the 32-bit quadrant converts in SIMD registers on every x86-64.
#[inline(always)]
pub fn sincos_2pi_with<const FUSED: bool>(u: f64) -> (f64, f64) {
    // For u in [0, 1) the clamp changes nothing; it keeps any other input (NaN
    // included) in the range where the unchecked conversion is defined.
    #[allow(clippy::manual_clamp)] // clamp keeps NaN; max(NaN, 0) is 0
    let x = (4.0 * u).max(0.0).min(3.999_999_999_999_999_6);
    // SAFETY: x is finite and in [0, 4), so it fits an i32. The unchecked conversion
    // is one SIMD instruction; `as i32` saturates, which compiles to scalar code.
    let q: i32 = unsafe { x.to_int_unchecked() }; // truncation is floor here
    let t = (x - f64::from(q) - 0.5) * FRAC_PI_2; // in [-pi/4, pi/4)
    let (s, c) = sincos_quarter::<FUSED>(t);
    // angle = q pi/2 + pi/4 + t: q = 0: (s1, c1), 1: (c1, -s1), 2: (-s1, -c1),
    // 3: (-c1, s1).
    let s1 = (s + c) * FRAC_1_SQRT_2;
    let c1 = (c - s) * FRAC_1_SQRT_2;
    let odd = q & 1 != 0;
    let (a, b) = if odd { (c1, s1) } else { (s1, c1) };
    let neg_sin = q & 2 != 0;
    let neg_cos = (q ^ (q >> 1)) & 1 != 0;
    (if neg_sin { -a } else { a }, if neg_cos { -b } else { b })
}

/// `(sin t, cos t)` for `t` in `[-pi/4, pi/4]` by their Taylor series to degree 15/14
/// (error below 2e-14): the kernel of [`sincos_2pi`] and of the lanes' copy of it.
#[inline(always)]
pub fn sincos_quarter<const FUSED: bool>(t: f64) -> (f64, f64) {
    let t2 = t * t;
    (
        horner::<FUSED>(t2, &SIN_TAYLOR) * t,
        horner::<FUSED>(t2, &COS_TAYLOR),
    )
}

/// `a b + c`, with one rounding (a fused multiply-add) when `FUSED`, else two. Rust
/// never fuses on its own, so each choice gives the same bits on every processor; the
/// SIMD lanes ([`crate::lanes`]) fuse where the processor has the instruction.
#[inline(always)]
pub fn madd<const FUSED: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FUSED {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// The polynomial with coefficients `c` (highest degree first) at `x`, by Horner's rule.
#[inline(always)]
fn horner<const FUSED: bool>(x: f64, c: &[f64]) -> f64 {
    let mut p = c[0];
    for &k in &c[1..] {
        p = madd::<FUSED>(p, x, k);
    }
    p
}

/// `exp(x)` for `x <= 0` (any `x < -708` gives 0), relative error below 1e-15.
///
/// Cody-Waite reduction `x = k ln2 + r`, `|r| <= ln2/2`, with `k` rounded by the
/// 1.5 * 2^52 trick (whose low mantissa bits then hold `k`), a degree-12 Taylor
/// polynomial for `exp(r)` (remainder < 2e-16), and `2^k` built from its exponent bits.
/// No branches: a loop over wavelengths that calls it vectorises.
#[inline(always)]
pub fn exp_neg(x: f64) -> f64 {
    exp_neg_with::<false>(x)
}

/// [`exp_neg`], its polynomial evaluated with fused multiply-adds when `FUSED`.
#[inline(always)]
pub fn exp_neg_with<const FUSED: bool>(x: f64) -> f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
    const LN2_HI: f64 = 0.693_147_180_369_123_8; // fdlibm's ln2_hi (0x3fe62e42fee00000)
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let xc = x.max(-708.0);
    let t = xc * std::f64::consts::LOG2_E + MAGIC;
    let kf = t - MAGIC;
    let r = (xc - kf * LN2_HI) - kf * LN2_LO;
    // Horner over 1/n!, n = 12..0 (unrolled by the compiler).
    let p = horner::<FUSED>(r, &EXP_TAYLOR);
    let k = (t.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64);
    let scale = f64::from_bits(((k + 1023) as u64) << 52);
    if x < -708.0 {
        0.0
    } else {
        p * scale
    }
}

/// `2 atanh(s) / (2 s) = sum s^(2n) / (2n + 1)`, n = 11..0, for [`ln_unit`].
const ATANH_SERIES: [f64; 12] = [
    1.0 / 23.0,
    1.0 / 21.0,
    1.0 / 19.0,
    1.0 / 17.0,
    1.0 / 15.0,
    1.0 / 13.0,
    1.0 / 11.0,
    1.0 / 9.0,
    1.0 / 7.0,
    1.0 / 5.0,
    1.0 / 3.0,
    1.0,
];

/// `ln(u)` for a normal `u > 0` (the walk's `1 - xi` in `(0, 1]`): relative error below
/// 1e-15, absolute error below 2e-16 for `u` in `[1/2, 1]`.
///
/// `u = m 2^e` with `m` in `[sqrt(1/2), sqrt(2))` from the bits, then
/// `ln m = 2 atanh(s)`, `s = (m - 1)/(m + 1)`, `|s| <= 0.172`, by its series to
/// `s^23` (remainder below 1e-19), and `e ln 2` in two parts.
#[inline(always)]
pub fn ln_unit(u: f64) -> f64 {
    ln_unit_with::<false>(u)
}

/// [`ln_unit`], its polynomial evaluated with fused multiply-adds when `FUSED`. The
/// exponent becomes a float through its bits (exact; no integer-to-float instruction,
/// which SIMD units lack for 64-bit integers before AVX-512).
#[inline(always)]
pub fn ln_unit_with<const FUSED: bool>(u: f64) -> f64 {
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const TWO52: f64 = 4_503_599_627_370_496.0;
    let bits = u.to_bits();
    let ebits = (bits >> 52) & 0x7ff;
    let e0 = (f64::from_bits(0x4330_0000_0000_0000 | ebits) - TWO52) - 1023.0;
    let m0 = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    let big = m0 > std::f64::consts::SQRT_2;
    let m = if big { 0.5 * m0 } else { m0 };
    let e = if big { e0 + 1.0 } else { e0 };
    let s = (m - 1.0) / (m + 1.0);
    let p = horner::<FUSED>(s * s, &ATANH_SERIES);
    e * LN2_HI + (2.0 * s * p + e * LN2_LO)
}

/// `cos(x)` for `|x| <= 1` (the sieve effect's `cos(mu)`, spec 2.2), within one unit
/// in the last place: Taylor to `x^18` (remainder below 1e-18).
#[inline(always)]
pub fn cos_unit(x: f64) -> f64 {
    cos_unit_with::<false>(x)
}

/// [`cos_unit`], its polynomial evaluated with fused multiply-adds when `FUSED`.
#[inline(always)]
pub fn cos_unit_with<const FUSED: bool>(x: f64) -> f64 {
    const C: [f64; 8] = [
        1.0 / 6_402_373_705_728_000.0, // 1/18!
        -1.0 / 20_922_789_888_000.0,   // 1/16!
        1.0 / 87_178_291_200.0,        // 1/14!
        -1.0 / 479_001_600.0,          // 1/12!
        1.0 / 3_628_800.0,             // 1/10!
        -1.0 / 40_320.0,               // 1/8!
        1.0 / 720.0,                   // 1/6!
        -1.0 / 24.0,                   // 1/4!
    ];
    let x2 = x * x;
    let p = horner::<FUSED>(x2, &C);
    // p(x^2) = -(1/4! - x^2/6! + ...), so cos = 1 - (x^2/2 + x^4 p): one rounding at
    // the end.
    1.0 - x2 * (0.5 + x2 * p)
}

/// [`horner`] in `f32`.
#[inline(always)]
fn horner_f32<const FUSED: bool>(x: f32, c: &[f32]) -> f32 {
    let mut p = c[0];
    for &k in &c[1..] {
        p = if FUSED { p.mul_add(x, k) } else { p * x + k };
    }
    p
}

/// [`ln_unit`] in `f32` (the lanes' `ln(1 - xi)`): relative error below 3e-7 for a
/// normal `u` in `(0, 1]`.
///
/// The same reduction (`u = m 2^e`, `m` in `[sqrt(1/2), sqrt(2))`, `ln m = 2 atanh(s)`)
/// with the series to `s^9` (remainder below 2e-9) and fdlibm's two-part `ln 2` for
/// `f32`; the exponent converts as a 32-bit integer, which every SIMD unit does.
#[inline(always)]
pub fn ln_unit_f32<const FUSED: bool>(u: f32) -> f32 {
    const LN2_HI: f32 = 0.693_138_1; // 0x3f317180: e LN2_HI is exact
    const LN2_LO: f32 = 9.058_001e-6; // 0x3717f7d1
    const SERIES: [f32; 5] = [1.0 / 9.0, 1.0 / 7.0, 1.0 / 5.0, 1.0 / 3.0, 1.0];
    let bits = u.to_bits();
    let e0 = ((bits >> 23) & 0xff) as i32 - 127;
    let m0 = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    let big = m0 > std::f32::consts::SQRT_2;
    let m = if big { 0.5 * m0 } else { m0 };
    let e = (e0 + i32::from(big)) as f32;
    let s = (m - 1.0) / (m + 1.0);
    let p = horner_f32::<FUSED>(s * s, &SERIES);
    e * LN2_HI + (2.0 * s * p + e * LN2_LO)
}

/// [`exp_neg`] in `f32`: `exp(x)` for `x <= 0`, relative error below 2e-7 down to
/// `x = -87` (the smallest normal `f32` result); 0 below.
///
/// Cody-Waite reduction with Cephes' two-part `ln 2` for `f32`, `k` rounded by the
/// `1.5 * 2^23` trick, and Taylor's polynomial of degree 7 for `exp(r)`,
/// `|r| <= ln2/2` (remainder below 5e-9).
#[inline(always)]
pub fn exp_neg_f32<const FUSED: bool>(x: f32) -> f32 {
    const MAGIC: f32 = 12_582_912.0; // 1.5 * 2^23
    const LN2_HI: f32 = 0.693_359_4; // 0x3f318000: k LN2_HI is exact
    const LN2_LO: f32 = -2.121_944_4e-4;
    const TAYLOR: [f32; 8] = [
        1.0 / 5040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];
    let xc = x.max(-87.0);
    let t = xc * std::f32::consts::LOG2_E + MAGIC;
    let kf = t - MAGIC;
    let r = (xc - kf * LN2_HI) - kf * LN2_LO;
    let p = horner_f32::<FUSED>(r, &TAYLOR);
    let k = (t.to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32);
    let scale = f32::from_bits(((k + 127) as u32) << 23);
    if x < -87.0 {
        0.0
    } else {
        p * scale
    }
}

/// [`sincos_2pi`] in `f32`: `(sin, cos)` of `2 pi u` for `u` in `[0, 1)`, to within
/// 2e-7. The same exact quadrant and rotation by `pi/4`; Taylor to degree 9/10.
#[inline(always)]
pub fn sincos_2pi_f32<const FUSED: bool>(u: f32) -> (f32, f32) {
    const SIN: [f32; 5] = [1.0 / 362_880.0, -1.0 / 5040.0, 1.0 / 120.0, -1.0 / 6.0, 1.0];
    const COS: [f32; 6] = [
        -1.0 / 3_628_800.0,
        1.0 / 40_320.0,
        -1.0 / 720.0,
        1.0 / 24.0,
        -0.5,
        1.0,
    ];
    #[allow(clippy::manual_clamp)] // clamp keeps NaN; max(NaN, 0) is 0
    let x = (4.0 * u).max(0.0).min(3.999_999_8);
    // SAFETY: x is finite and in [0, 4), so it fits an i32.
    let q: i32 = unsafe { x.to_int_unchecked() };
    let t = (x - q as f32 - 0.5) * std::f32::consts::FRAC_PI_2;
    let t2 = t * t;
    let (s, c) = (
        horner_f32::<FUSED>(t2, &SIN) * t,
        horner_f32::<FUSED>(t2, &COS),
    );
    let s1 = (s + c) * std::f32::consts::FRAC_1_SQRT_2;
    let c1 = (c - s) * std::f32::consts::FRAC_1_SQRT_2;
    let odd = q & 1 != 0;
    let (a, b) = if odd { (c1, s1) } else { (s1, c1) };
    let neg_sin = q & 2 != 0;
    let neg_cos = (q ^ (q >> 1)) & 1 != 0;
    (if neg_sin { -a } else { a }, if neg_cos { -b } else { b })
}

/// [`cos_unit`] in `f32`: `cos(x)` for `|x| <= 1`, Taylor to `x^10` (remainder below
/// 3e-9).
#[inline(always)]
pub fn cos_unit_f32<const FUSED: bool>(x: f32) -> f32 {
    const C: [f32; 4] = [
        1.0 / 3_628_800.0, // 1/10!
        -1.0 / 40_320.0,   // 1/8!
        1.0 / 720.0,       // 1/6!
        -1.0 / 24.0,       // 1/4!
    ];
    let x2 = x * x;
    let p = horner_f32::<FUSED>(x2, &C);
    1.0 - x2 * (0.5 + x2 * p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_ln_matches_libm() {
        let mut worst_rel: f64 = 0.0;
        let mut worst_abs: f64 = 0.0;
        for i in 1..=400_000u64 {
            // Uniform grid of (0, 1] and a log-spaced one down to 2^-53.
            for u in [i as f64 / 400_000.0, (-(i as f64) * 36.7 / 400_000.0).exp()] {
                let (a, b) = (ln_unit(u), u.ln());
                if u >= 0.5 {
                    // Near 1, where ln u is small: an absolute bound.
                    worst_abs = worst_abs.max((a - b).abs());
                }
                if b != 0.0 {
                    worst_rel = worst_rel.max(((a - b) / b).abs());
                }
            }
        }
        assert!(worst_abs < 2e-16, "worst absolute error {worst_abs}");
        assert!(worst_rel < 1e-15, "worst relative error {worst_rel}");
        assert_eq!(ln_unit(1.0), 0.0);
        let tiny = 2f64.powi(-53);
        assert!(((ln_unit(tiny) - tiny.ln()) / tiny.ln()).abs() < 1e-15);
        assert!(((ln_unit(2.5) - 2.5f64.ln()) / 2.5f64.ln()).abs() < 1e-15);
    }

    #[test]
    fn fast_cos_matches_libm() {
        for i in 0..=100_000 {
            let x = i as f64 / 100_000.0;
            let (a, b) = (cos_unit(x), x.cos());
            // One unit in the last place of values in [0.54, 1] is at most 2.2e-16.
            assert!((a - b).abs() <= 2.3e-16, "x={x}: {a} vs {b}");
            assert_eq!(cos_unit(-x), a);
        }
    }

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

    /// The largest relative error of an `f32` function against libm in `f64` over
    /// `xs`, where the exact value's magnitude is at least `floor` (an absolute error
    /// relative to `floor` below it).
    fn worst_f32(
        xs: impl Iterator<Item = f32>,
        f: impl Fn(f32) -> f32,
        exact: impl Fn(f64) -> f64,
        floor: f64,
    ) -> f64 {
        xs.map(|x| {
            let e = exact(f64::from(x));
            (f64::from(f(x)) - e).abs() / e.abs().max(floor)
        })
        .fold(0.0, f64::max)
    }

    #[test]
    fn fast_f32_ln_matches_libm() {
        // Every uniform the lanes draw has 24 bits: 1 - xi on the grid of 2^-24, and
        // beyond it a log-spaced sweep of (0, 1].
        let grid = (1..=1u32 << 24)
            .step_by(7)
            .map(|i| i as f32 / (1u32 << 24) as f32);
        let logs = (0..200_000).map(|i| (-(i as f64) * 87.0 / 200_000.0).exp() as f32);
        for (name, worst) in [
            (
                "grid",
                worst_f32(grid, ln_unit_f32::<false>, f64::ln, 1e-30),
            ),
            (
                "log-spaced",
                worst_f32(logs, ln_unit_f32::<true>, f64::ln, 1e-30),
            ),
        ] {
            // Near 1, ln u is tiny: relative to its magnitude the error is rounding of u.
            assert!(worst < 3e-7, "{name}: worst relative error {worst}");
        }
        assert_eq!(ln_unit_f32::<false>(1.0), 0.0);
    }

    #[test]
    fn fast_f32_exp_matches_libm() {
        let xs = (0..=400_000).map(|i| -(i as f32) * 87.0 / 400_000.0);
        let worst = worst_f32(xs, exp_neg_f32::<true>, f64::exp, 0.0);
        assert!(worst < 2e-7, "worst relative error {worst}");
        let xs = (0..=100_000).map(|i| -(i as f32) / 100_000.0);
        let worst = worst_f32(xs, exp_neg_f32::<false>, f64::exp, 0.0);
        assert!(worst < 2e-7, "worst relative error near 0: {worst}");
        assert_eq!(exp_neg_f32::<false>(0.0), 1.0);
        assert_eq!(exp_neg_f32::<false>(-88.0), 0.0);
        assert_eq!(exp_neg_f32::<false>(f32::NEG_INFINITY), 0.0);
    }

    #[test]
    fn fast_f32_sincos_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..(1u32 << 20) {
            let u = i as f32 / (1u32 << 20) as f32;
            let (s, c) = sincos_2pi_f32::<true>(u);
            let (s0, c0) = (std::f64::consts::TAU * f64::from(u)).sin_cos();
            worst = worst.max((f64::from(s) - s0).abs().max((f64::from(c) - c0).abs()));
        }
        assert!(worst < 2e-7, "worst absolute error {worst}");
    }

    #[test]
    fn fast_f32_cos_matches_libm() {
        let xs = (0..=100_000).map(|i| i as f32 / 100_000.0);
        let worst = worst_f32(xs, cos_unit_f32::<false>, f64::cos, 0.0);
        assert!(worst < 2e-7, "worst relative error {worst}");
    }
}
