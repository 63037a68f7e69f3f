//! Fresnel reflectance of a planar interface between two dielectrics.
//!
//! Spec 1.1 step 2 (paper eq. 2 in another form): with `cos_i = mu` and Snell's law
//! ([`crate::snell`]), the ray is totally reflected when `sin^2 t >= 1`; otherwise the
//! unpolarised reflectance is `F = (r_s^2 + r_p^2) / 2` with
//!
//! ```text
//! r_s = (n1 cos_i - n2 cos_t) / (n1 cos_i + n2 cos_t)
//! r_p = (n1 cos_t - n2 cos_i) / (n1 cos_t + n2 cos_i)
//! ```
//!
//! Dividing both amplitudes by `n2` leaves the relative index `eta = n1 / n2` as the
//! only parameter: `r_s = (eta mu - cos_t) / (eta mu + cos_t)`,
//! `r_p = (eta cos_t - mu) / (eta cos_t + mu)`, which [`reflectance`] evaluates over
//! one common denominator, without branches (the walk's SIMD lanes run it on many rays
//! at once, in `f32`; every walk, the exact solver and the BSDF call it).

use crate::real::Real;
use crate::snell;

/// The result of meeting an interface: the reflectance and the transmitted cosine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fresnel {
    /// Unpolarised reflectance `F` in `[0, 1]`.
    pub reflectance: f64,
    /// `cos_t`, the cosine of the refracted ray with the normal (0 under total internal
    /// reflection).
    pub cos_t: f64,
}

/// The unpolarised reflectance for cosine `mu`, relative index `eta = n1 / n2`, and
/// Snell's `sin^2 t` and `cos_t` ([`snell::sin2_t`], [`snell::cos_t`]): 1 under total
/// internal reflection.
#[inline(always)]
pub fn reflectance<F: Real>(eta: F, mu: F, sin2_t: F, cos_t: F) -> F {
    let (ns, ds) = (eta * mu - cos_t, eta * mu + cos_t);
    let (np, dp) = (eta * cos_t - mu, eta * cos_t + mu);
    let (ns2, ds2, np2, dp2) = (ns * ns, ds * ds, np * np, dp * dp);
    let f = F::of(0.5) * (ns2 * dp2 + np2 * ds2) / (ds2 * dp2);
    if sin2_t >= F::of(1.0) {
        F::of(1.0)
    } else {
        f
    }
}

/// Fresnel at relative index `eta = n1 / n2` for a ray with cosine `mu`: the
/// reflectance and the refracted cosine.
#[inline(always)]
pub fn at(eta: f64, mu: f64) -> Fresnel {
    let s2 = snell::sin2_t(eta, mu);
    let cos_t = snell::cos_t(s2);
    Fresnel {
        reflectance: reflectance(eta, mu, s2, cos_t),
        cos_t,
    }
}

/// Reflectance for a ray arriving with `cos_i` in `[0, 1]` from index `n1` onto `n2`.
#[inline(always)]
pub fn fresnel(cos_i: f64, n1: f64, n2: f64) -> Fresnel {
    at(n1 / n2, cos_i)
}

/// The s- and p-polarised amplitude ratios `(r_s, r_p)` (for tests and documentation).
pub fn amplitudes(cos_i: f64, n1: f64, n2: f64) -> Option<(f64, f64)> {
    let s2 = snell::sin2_t(n1 / n2, cos_i);
    if s2 >= 1.0 {
        return None;
    }
    let cos_t = snell::cos_t(s2);
    Some((
        (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t),
        (n1 * cos_t - n2 * cos_i) / (n1 * cos_t + n2 * cos_i),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_incidence_reflects_four_percent() {
        let f = fresnel(1.0, 1.0, 1.5);
        assert!((f.reflectance - 0.04).abs() < 1e-15);
        for (n1, n2) in [(1.0f64, 1.6f64), (1.41, 1.0), (1.0, 1.42), (1.6, 1.0)] {
            let expect: f64 = ((n1 - n2) / (n1 + n2)).powi(2);
            assert!((fresnel(1.0, n1, n2).reflectance - expect).abs() < 1e-15);
        }
    }

    #[test]
    fn relative_index_form_equals_the_textbook_amplitudes() {
        for (n1, n2) in [(1.0f64, 1.6f64), (1.41, 1.0), (1.6, 1.0), (1.0, 1.42)] {
            for i in 0..=100 {
                let c = i as f64 / 100.0;
                let f = fresnel(c, n1, n2).reflectance;
                match amplitudes(c, n1, n2) {
                    Some((rs, rp)) => assert!((f - 0.5 * (rs * rs + rp * rp)).abs() < 1e-14),
                    None => assert_eq!(f, 1.0),
                }
            }
        }
    }

    #[test]
    fn brewster_angle_cancels_p_polarisation() {
        for (n1, n2) in [(1.0f64, 1.5f64), (1.5, 1.0), (1.0, 1.6)] {
            let theta_b = (n2 / n1).atan();
            let (r_s, r_p) = amplitudes(theta_b.cos(), n1, n2).unwrap();
            assert!(r_p.abs() < 1e-12, "r_p {r_p}");
            assert!(r_s.abs() > 0.01);
        }
    }

    #[test]
    fn total_internal_reflection_past_the_critical_angle() {
        let (n1, n2) = (1.5f64, 1.0f64);
        let theta_c = (n2 / n1).asin();
        let past = (theta_c + 1e-6).cos();
        let before = (theta_c - 1e-3).cos();
        assert_eq!(fresnel(past, n1, n2).reflectance, 1.0);
        assert_eq!(fresnel(past, n1, n2).cos_t, 0.0);
        assert!(fresnel(before, n1, n2).reflectance < 1.0);
        assert_eq!(fresnel(0.0, n1, n2).reflectance, 1.0);
    }

    #[test]
    fn equal_indices_reflect_nothing() {
        for c in [0.1, 0.5, 1.0] {
            let f = fresnel(c, 1.4, 1.4);
            assert!(f.reflectance.abs() < 1e-15);
            assert!((f.cos_t - c).abs() < 1e-15);
        }
    }

    #[test]
    fn reflected_and_transmitted_power_sum_to_one() {
        // Energy at one interface: R + T = 1 with T from the transmitted amplitudes
        // t_s = 2 n1 cos_i / (n1 cos_i + n2 cos_t), t_p = 2 n1 cos_i / (n1 cos_t + n2 cos_i),
        // power T_x = (n2 cos_t)/(n1 cos_i) t_x^2.
        for (n1, n2) in [(1.0f64, 1.6f64), (1.41, 1.0), (1.6, 1.0), (1.0, 1.42)] {
            for i in 1..=99 {
                let cos_i = i as f64 / 100.0;
                let f = fresnel(cos_i, n1, n2);
                if f.reflectance == 1.0 {
                    continue;
                }
                let ct = f.cos_t;
                let ts = 2.0 * n1 * cos_i / (n1 * cos_i + n2 * ct);
                let tp = 2.0 * n1 * cos_i / (n1 * ct + n2 * cos_i);
                let t = (n2 * ct) / (n1 * cos_i) * 0.5 * (ts * ts + tp * tp);
                assert!((f.reflectance + t - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn grazing_incidence_reflects_everything() {
        let f = fresnel(0.0, 1.0, 1.5);
        assert!((f.reflectance - 1.0).abs() < 1e-15);
    }
}
