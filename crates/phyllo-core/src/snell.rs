//! Snell's law at a planar interface: the refracted cosine, and the reflected and
//! refracted directions (spec 1.1 step 2; paper eqs. 3 and 4).
//!
//! A ray arriving with `cos_i = mu` from index `n1` onto `n2` refracts with
//! `n1 sin_i = n2 sin_t`, so with the relative index `eta = n1 / n2`
//!
//! ```text
//! sin^2 t = eta^2 (1 - mu^2),    cos_t = sqrt(1 - sin^2 t)
//! ```
//!
//! and is totally reflected when `sin^2 t >= 1`. The reflected direction mirrors `d.z`
//! (eq. 3); the refracted one scales `d.x, d.y` by `eta` and keeps the sign of `d.z`
//! with magnitude `cos_t` (eq. 4, Heckbert's formula for a plane). Every walk, the
//! exact solver and the BSDF call these functions; they have no branches, so the
//! walk's SIMD lanes vectorise them.

use crate::real::Real;
use crate::vec3::Vec3;

/// `sin^2 t = eta^2 (1 - mu^2)` for a ray with cosine `mu` and relative index
/// `eta = n1 / n2`; `>= 1` means total internal reflection.
#[inline(always)]
pub fn sin2_t<F: Real>(eta: F, mu: F) -> F {
    eta * eta * (F::of(1.0) - mu * mu)
}

/// `sin^2 i = (1 - cos_t^2) / eta^2`: Snell's law backwards, the incidence at relative
/// index `eta = n1 / n2` that refracts to the cosine `cos_t` (`>= 1`: none does).
#[inline(always)]
pub fn sin2_i(eta: f64, cos_t: f64) -> f64 {
    (1.0 - cos_t * cos_t) / (eta * eta)
}

/// The refracted cosine `cos_t = sqrt(1 - sin^2 t)`, 0 under total internal
/// reflection.
#[inline(always)]
pub fn cos_t<F: Real>(sin2_t: F) -> F {
    (F::of(1.0) - sin2_t).max(F::of(0.0)).sqrt()
}

/// The critical cosine `sqrt(1 - 1 / eta^2)` of a ray from the denser side
/// (`eta = n1 / n2 > 1`): below it the ray is totally reflected. It is where a grazing
/// ray from the other side refracts to; `None` for `eta <= 1`.
#[inline]
pub fn critical_cos(eta: f64) -> Option<f64> {
    (eta > 1.0).then(|| cos_t(sin2_i(eta, 0.0)))
}

/// The reflected direction (eq. 3): `d.z -> -d.z`.
#[inline(always)]
pub fn reflect<F: Real>(d: Vec3<F>) -> Vec3<F> {
    Vec3::new(d.x, d.y, -d.z)
}

/// The refracted direction (eq. 4): `(eta d.x, eta d.y, sign(d.z) cos_t)`.
#[inline(always)]
pub fn refract<F: Real>(d: Vec3<F>, eta: F, cos_t: F) -> Vec3<F> {
    Vec3::new(d.x * eta, d.y * eta, cos_t.copysign(d.z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refraction_keeps_unit_length_and_snells_sines() {
        for (n1, n2) in [(1.0f64, 1.5f64), (1.6, 1.0), (1.41, 1.42)] {
            let eta = n1 / n2;
            for i in 1..100 {
                let mu = i as f64 / 100.0;
                let s2 = sin2_t(eta, mu);
                if s2 >= 1.0 {
                    assert_eq!(cos_t(s2), 0.0);
                    continue;
                }
                let s = (1.0 - mu * mu).sqrt();
                let d = Vec3::new(s, 0.0, -mu);
                let t = refract(d, eta, cos_t(s2));
                assert!((t.length() - 1.0).abs() < 1e-14);
                // n1 sin_i = n2 sin_t
                assert!((n1 * s - n2 * t.x).abs() < 1e-14);
                assert!(t.z < 0.0);
            }
        }
    }

    #[test]
    fn snell_backwards_undoes_the_refraction() {
        for eta in [1.0 / 1.6, 1.41 / 1.42, 1.5] {
            for i in 0..=100 {
                let mu = i as f64 / 100.0;
                let s2 = sin2_t(eta, mu);
                if s2 < 1.0 {
                    assert!((cos_t(sin2_i(eta, cos_t(s2))) - mu).abs() < 1e-7);
                }
            }
        }
    }

    #[test]
    fn critical_cosine_is_where_total_reflection_begins() {
        for (n1, n2) in [(1.5f64, 1.0f64), (1.6, 1.41), (3.0, 1.0)] {
            let c = critical_cos(n1 / n2).unwrap();
            assert!((c - (1.0 - (n2 / n1).powi(2)).sqrt()).abs() < 1e-15);
            assert!(sin2_t(n1 / n2, c + 1e-9) < 1.0 && sin2_t(n1 / n2, c - 1e-9) > 1.0);
        }
        assert_eq!(critical_cos(1.0), None);
        assert_eq!(critical_cos(1.0 / 1.5), None);
    }

    #[test]
    fn reflection_mirrors_the_normal_component() {
        let d = Vec3::new(0.3, -0.4, 0.5);
        assert_eq!(reflect(d), Vec3::new(0.3, -0.4, -0.5));
    }
}
