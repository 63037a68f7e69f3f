//! Beer's law across an absorbing layer, with ABM-U's split mesophyll and the sieve
//! and detour effects (spec 1.1 step 1, spec 2.2; paper eqs. 7-8).
//!
//! A ray that crosses a layer of thickness `t` and absorption coefficient `a` with
//! direction cosine `mu` survives with probability
//!
//! ```text
//! exp(-a t s / m),   m = mu (plain Beer's law) or cos(mu) (sieve and detour effects)
//! ```
//!
//! where `s` is the share of the thickness the ray crosses: 1 for a whole layer, and,
//! for a layer split at a depth `p ~ U(0,1)` drawn once per ray, `p` for its upper part
//! and `1 - p` for its lower part. `s = s0 + s1 p` with `s1` in `{0, 1, -1}`
//! ([`Split::coefficient`]) and `s0 = 1` unless `s1 = 1`. The paper draws a free path
//! `-(1/a) ln(xi) m` and absorbs the ray when it is shorter than `t s`, which is the
//! same survival. Every walk (one ray at a time, or in SIMD lanes), the path-reuse
//! estimator, the BSDF and the exact solver call these functions; they have no
//! branches, so the lanes vectorise them.

use crate::fastmath::exp_neg;
use crate::real::Real;
use crate::stack::Split;

impl Split {
    /// `s1` of the share `s0 + s1 p` of the thickness a ray crosses: 0 for the whole
    /// layer, 1 for the upper part (`p t`), -1 for the lower part (`(1 - p) t`).
    #[inline(always)]
    pub fn coefficient(self) -> f64 {
        match self {
            Split::None => 0.0,
            Split::Upper => 1.0,
            Split::Lower => -1.0,
        }
    }
}

/// The share `s0 + s1 p` of a layer's thickness crossed by a ray of split depth `p`
/// (see [`Split::coefficient`]).
#[inline(always)]
pub fn share<F: Real>(s1: F, p: F) -> F {
    let s0 = if s1 > F::of(0.0) {
        F::of(0.0)
    } else {
        F::of(1.0)
    };
    s0 + s1 * p
}

/// The cosine the slant path divides by: `mu`, or `cos(mu)` with the sieve and detour
/// effects (the reference multiplies the free path by `cos(cos(theta))`).
#[inline(always)]
pub fn slant<F: Real, const FUSED: bool>(mu: F, sieve: bool) -> F {
    if sieve {
        mu.cos_unit::<FUSED>()
    } else {
        mu
    }
}

/// One crossing of a layer by a ray of cosine `mu` and split depth `p`: `x s / m`, with
/// `x = a t` its optical depth (the exponent of its survival) or `x = t` its slant path
/// length (cm). A crossing of nothing (`x s = 0`) stays 0 even at a grazing angle.
#[inline(always)]
pub fn crossing<F: Real, const FUSED: bool>(x: F, s1: F, p: F, mu: F, sieve: bool) -> F {
    let normal = x * share(s1, p);
    let d = normal / slant::<F, FUSED>(mu, sieve);
    if normal == F::of(0.0) {
        F::of(0.0)
    } else {
        d
    }
}

/// Beer's law: the survival `exp(-depth)` of a crossing of optical depth `depth`
/// (eqs. 7-8).
#[inline(always)]
pub fn survival(depth: f64) -> f64 {
    exp_neg(-depth)
}

/// The survival `exp(-depth / m)` of one crossing, with `depth = a t s` the layer's
/// normal optical depth and `m` the [`slant`] of cosine `mu`: [`survival`] of
/// [`crossing`]. 1 where nothing absorbs (`depth = 0`), even at a grazing angle; 0 at
/// a grazing angle otherwise (without the sieve effect).
#[inline(always)]
pub fn crossing_survival(depth: f64, mu: f64, sieve: bool) -> f64 {
    survival(crossing::<f64, false>(depth, 0.0, 0.0, mu, sieve))
}

/// The weight `exp(-a L)` of a ray whose slant path through a medium of coefficient
/// `a` (1/cm) is `L` (cm): 1 where the medium does not absorb, even for an infinite
/// path (spec 4.2).
#[inline(always)]
pub fn attenuation(a: f64, path_cm: f64) -> f64 {
    exp_neg(attenuation_exponent(a, path_cm))
}

/// The exponent of [`attenuation`]: `-a L`, and 0 where the medium does not absorb
/// (`attenuation(a, L) == exp_neg(attenuation_exponent(a, L))`, to the bit).
#[inline(always)]
pub fn attenuation_exponent(a: f64, path_cm: f64) -> f64 {
    if a == 0.0 {
        0.0
    } else {
        -a * path_cm
    }
}

/// [`attenuation`] in `F`, fused multiply-adds in its polynomial when `FUSED` (the
/// lanes' roulette and the vectorised credit of a walk at every wavelength).
#[inline(always)]
pub fn attenuation_with<F: Real, const FUSED: bool>(a: F, path_cm: F) -> F {
    let x = if a == F::of(0.0) {
        F::of(0.0)
    } else {
        -a * path_cm
    };
    x.exp_neg::<FUSED>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_shares_add_up_to_the_whole_layer() {
        for p in [0.0, 0.25, 0.5, 0.999] {
            let up = share(Split::Upper.coefficient(), p);
            let low = share(Split::Lower.coefficient(), p);
            assert_eq!(share(Split::None.coefficient(), p), 1.0);
            assert!((up - p).abs() < 1e-16 && (up + low - 1.0).abs() < 1e-16);
        }
    }

    #[test]
    fn survival_is_beers_law_along_the_slant_path() {
        for (mu, sieve) in [(1.0, false), (0.5, false), (0.2, true), (0.9, true)] {
            let m: f64 = if sieve { f64::cos(mu) } else { mu };
            let d = crossing::<f64, false>(0.7, 0.0, 0.3, mu, sieve);
            assert!((survival(d) - (-0.7 / m).exp()).abs() < 1e-15);
        }
        // The sieve effect lengthens the path less than plain Beer's law for mu < 0.739.
        assert!(
            crossing::<f64, false>(1.0, 0.0, 0.0, 0.3, true)
                < crossing::<f64, false>(1.0, 0.0, 0.0, 0.3, false)
        );
    }

    #[test]
    fn nothing_to_cross_absorbs_nothing_even_at_grazing() {
        assert_eq!(crossing::<f64, false>(0.0, 0.0, 0.5, 0.0, false), 0.0);
        assert_eq!(crossing::<f64, false>(1.0, 1.0, 0.0, 0.0, false), 0.0);
        assert_eq!(
            survival(crossing::<f64, false>(2.0, 0.0, 0.5, 0.0, false)),
            0.0
        );
        for sieve in [false, true] {
            assert_eq!(crossing_survival(0.0, 0.0, sieve), 1.0);
            assert_eq!(crossing_survival(0.0, 0.5, sieve), 1.0);
        }
        assert_eq!(crossing_survival(2.0, 0.0, false), 0.0);
        assert!((crossing_survival(2.0, 0.0, true) - (-2.0f64).exp()).abs() < 1e-16);
        assert!((crossing_survival(0.7, 0.4, false) - (-0.7f64 / 0.4).exp()).abs() < 1e-15);
        assert_eq!(attenuation(0.0, f64::INFINITY), 1.0);
        assert_eq!(attenuation(1.0, f64::INFINITY), 0.0);
        assert!((attenuation(2.0, 0.5) - (-1.0f64).exp()).abs() < 1e-15);
    }
}
