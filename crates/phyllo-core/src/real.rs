//! The floating-point types the physics kernel ([`crate::snell`], [`crate::fresnel`],
//! [`crate::lobe`], [`crate::beer`]) is written for: `f64`, in which the one-ray walk
//! (the definition), the exact solver and the estimators' weights run, and `f32`, in
//! which the SIMD lanes ([`crate::lanes`]) run, twice as many rays per vector.
//!
//! Each type brings its own elementary functions ([`crate::fastmath`]): the `f64` ones
//! accurate to about 1e-15, the `f32` ones to a few units in the last place of `f32`
//! (about 3e-7), with polynomials of the degree that precision needs.
//!
//! Why `f32` is enough for the walk's decisions: every probability a lane compares a
//! uniform against (a Fresnel reflectance, a lobe's polar cosine, a survival) is then
//! exact to a relative 1e-6 or better, and the uniforms themselves lie on a grid of
//! `2^-24`; the walk's distribution moves by that much, far below any Monte Carlo
//! resolution (1e-6 of a fraction needs 10^13 rays to see). Directions do not drift:
//! refraction recomputes `d.z` from Snell's law and a lobe draw builds a new unit
//! vector around the old one, so rounding does not compound over a walk.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

/// A floating-point type the kernel runs in (`f64` or `f32`).
pub trait Real:
    Copy
    + PartialOrd
    + Add<Output = Self>
    + AddAssign
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Default
    + std::fmt::Debug
{
    /// The constant `x` in this type (rounded to nearest for `f32`).
    fn of(x: f64) -> Self;
    /// The value as `f64` (exact).
    fn to_f64(self) -> f64;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// The larger of the two (the other one when `self` is NaN).
    fn max(self, o: Self) -> Self;
    /// The smaller of the two (the other one when `self` is NaN).
    fn min(self, o: Self) -> Self;
    /// `self` with the sign of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// Whether the sign bit is set (also for `-0.0`).
    fn is_sign_negative(self) -> bool;
    /// `a b + c`: one rounding when `FUSED` (a fused multiply-add), two otherwise.
    fn madd<const FUSED: bool>(a: Self, b: Self, c: Self) -> Self;
    /// `ln(u)` for a normal `u > 0` ([`crate::fastmath::ln_unit`]).
    fn ln_unit<const FUSED: bool>(self) -> Self;
    /// `exp(x)` for `x <= 0` ([`crate::fastmath::exp_neg`]; 0 far below the range).
    fn exp_neg<const FUSED: bool>(self) -> Self;
    /// `(sin, cos)` of `2 pi u` for `u` in `[0, 1)` ([`crate::fastmath::sincos_2pi`]).
    fn sincos_2pi<const FUSED: bool>(self) -> (Self, Self);
    /// `cos(x)` for `|x| <= 1` ([`crate::fastmath::cos_unit`]).
    fn cos_unit<const FUSED: bool>(self) -> Self;
}

macro_rules! common {
    ($t:ty) => {
        #[inline(always)]
        fn sqrt(self) -> Self {
            <$t>::sqrt(self)
        }
        #[inline(always)]
        fn abs(self) -> Self {
            <$t>::abs(self)
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            <$t>::max(self, o)
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            <$t>::min(self, o)
        }
        #[inline(always)]
        fn copysign(self, sign: Self) -> Self {
            <$t>::copysign(self, sign)
        }
        #[inline(always)]
        fn is_sign_negative(self) -> bool {
            <$t>::is_sign_negative(self)
        }
        #[inline(always)]
        fn madd<const FUSED: bool>(a: Self, b: Self, c: Self) -> Self {
            if FUSED {
                a.mul_add(b, c)
            } else {
                a * b + c
            }
        }
    };
}

impl Real for f64 {
    #[inline(always)]
    fn of(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    common!(f64);
    #[inline(always)]
    fn ln_unit<const FUSED: bool>(self) -> f64 {
        crate::fastmath::ln_unit_with::<FUSED>(self)
    }
    #[inline(always)]
    fn exp_neg<const FUSED: bool>(self) -> f64 {
        crate::fastmath::exp_neg_with::<FUSED>(self)
    }
    #[inline(always)]
    fn sincos_2pi<const FUSED: bool>(self) -> (f64, f64) {
        crate::fastmath::sincos_2pi_with::<FUSED>(self)
    }
    #[inline(always)]
    fn cos_unit<const FUSED: bool>(self) -> f64 {
        crate::fastmath::cos_unit_with::<FUSED>(self)
    }
}

impl Real for f32 {
    #[inline(always)]
    fn of(x: f64) -> f32 {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    common!(f32);
    #[inline(always)]
    fn ln_unit<const FUSED: bool>(self) -> f32 {
        crate::fastmath::ln_unit_f32::<FUSED>(self)
    }
    #[inline(always)]
    fn exp_neg<const FUSED: bool>(self) -> f32 {
        crate::fastmath::exp_neg_f32::<FUSED>(self)
    }
    #[inline(always)]
    fn sincos_2pi<const FUSED: bool>(self) -> (f32, f32) {
        crate::fastmath::sincos_2pi_f32::<FUSED>(self)
    }
    #[inline(always)]
    fn cos_unit<const FUSED: bool>(self) -> f32 {
        crate::fastmath::cos_unit_f32::<FUSED>(self)
    }
}
