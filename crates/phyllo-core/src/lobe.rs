//! The exponentiated-cosine lobe that perturbs a ray around its ideal direction.
//!
//! Spec 1.1 step 3 (paper eqs. 5 and 6): around the ideal direction `w`, draw
//!
//! ```text
//! alpha = arccos((1 - xi1)^(1/(e+1))),   beta = 2 pi xi2
//! ```
//!
//! in an orthonormal frame whose third axis is `w`. The polar density is
//! `p(cos alpha) = (e+1) cos^e alpha`, so `E[cos alpha] = (e+1)/(e+2)`. Eq. 6 of the
//! paper, `alpha = arccos(sqrt(xi1))`, is the lobe with `e = 1`. A drawn direction that
//! lies in the other z-hemisphere from the one the ray must travel in ([`travels`]) is
//! discarded and drawn again by the walk (rejection); the sampler itself is one draw
//! from two uniforms, written once, without branches, for every walk (the one-ray walk
//! in `f64`, the SIMD lanes in `f32`, the BSDF); the exact solver integrates the same
//! density.

use crate::real::Real;
use crate::vec3::Vec3;

/// An exponentiated-cosine lobe of exponent `e >= 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lobe {
    /// The exponent `e`.
    pub exponent: f64,
    /// `1 / (e + 1)`, the power of eq. 5.
    pub k: f64,
}

impl Lobe {
    /// A lobe of exponent `e`; `e` must be finite and `>= 0` (checked by the stack).
    pub fn new(exponent: f64) -> Self {
        Lobe {
            exponent,
            k: 1.0 / (exponent + 1.0),
        }
    }

    /// `cos alpha = (1 - xi1)^(1/(e+1))` (eq. 5).
    #[inline(always)]
    pub fn cos_alpha(&self, xi1: f64) -> f64 {
        cos_alpha::<f64, false>(self.k, xi1)
    }

    /// One direction drawn from the lobe around the unit vector `w`, from two uniforms.
    #[inline(always)]
    pub fn sample(&self, w: Vec3, xi1: f64, xi2: f64) -> Vec3 {
        around::<f64, false>(w, self.cos_alpha(xi1), xi2)
    }
}

/// `cos alpha = (1 - xi1)^k` with `k = 1/(e+1)` (eq. 5), as `exp(k ln(1 - xi1))` for
/// `xi1` in `[0, 1)`; fused multiply-adds in the polynomials when `FUSED`.
#[inline(always)]
pub fn cos_alpha<F: Real, const FUSED: bool>(k: F, xi1: F) -> F {
    // 1 - xi1 lies in (0, 1], so k ln(1 - xi1) <= 0: the fast kernels apply.
    ((F::of(1.0) - xi1).ln_unit::<FUSED>() * k).exp_neg::<FUSED>()
}

/// The unit direction at polar angle `alpha` (given by `cos_a`) and azimuth
/// `beta = 2 pi xi2` around the unit vector `w` (eqs. 5-6).
#[inline(always)]
pub fn around<F: Real, const FUSED: bool>(w: Vec3<F>, cos_a: F, xi2: F) -> Vec3<F> {
    let sin_a = (F::of(1.0) - cos_a * cos_a).max(F::of(0.0)).sqrt();
    let (s, c) = xi2.sincos_2pi::<FUSED>();
    let (t1, t2) = w.frame();
    t1 * (sin_a * c) + t2 * (sin_a * s) + w * cos_a
}

/// Whether `d` travels the way the ray must (`down`: `d.z < 0`; up: `d.z > 0`); a lobe
/// draw that does not is rejected.
#[inline(always)]
pub fn travels<F: Real>(d: Vec3<F>, down: bool) -> bool {
    if down {
        d.z < F::of(0.0)
    } else {
        d.z > F::of(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{stream, uniform};

    #[test]
    fn mean_cosine_is_e_plus_one_over_e_plus_two() {
        let mut rng = stream(11, &[]);
        let w = Vec3::new(0.3, -0.5, 0.6).normalized();
        let n = 400_000;
        for e in [0.0, 1.0, 2.5, 5.0, 10.0, 40.0] {
            let lobe = Lobe::new(e);
            let mut s = 0.0;
            let mut s2 = 0.0;
            for _ in 0..n {
                let d = lobe.sample(w, uniform(&mut rng), uniform(&mut rng));
                assert!((d.length() - 1.0).abs() < 1e-12);
                let c = d.dot(w);
                s += c;
                s2 += c * c;
            }
            let mean = s / n as f64;
            let var = s2 / n as f64 - mean * mean;
            let se = (var / n as f64).sqrt();
            let expect = (e + 1.0) / (e + 2.0);
            assert!(
                (mean - expect).abs() < 4.0 * se,
                "e={e}: mean {mean} expected {expect} se {se}"
            );
        }
    }

    #[test]
    fn cos_alpha_is_the_root_of_eq_5() {
        for e in [0.0, 1.0, 2.0, 3.0, 5.0, 4.0, 10.0, 1e3] {
            let lobe = Lobe::new(e);
            for i in 0..1000 {
                let xi = i as f64 / 1000.0;
                let exact = (1.0 - xi).powf(1.0 / (e + 1.0));
                assert!((lobe.cos_alpha(xi) - exact).abs() < 1e-14, "e={e}");
                assert!(
                    (cos_alpha::<f64, true>(lobe.k, xi) - exact).abs() < 1e-14,
                    "e={e}"
                );
            }
        }
    }

    #[test]
    fn azimuth_is_uniform_around_the_axis() {
        // The mean of the perpendicular components vanishes.
        let mut rng = stream(12, &[]);
        let w = Vec3::new(0.0, 0.6, -0.8);
        let (t1, t2) = w.frame();
        let lobe = Lobe::new(1.0);
        let n = 200_000;
        let (mut a, mut b) = (0.0, 0.0);
        for _ in 0..n {
            let d = lobe.sample(w, uniform(&mut rng), uniform(&mut rng));
            a += d.dot(t1);
            b += d.dot(t2);
        }
        // each component has variance E[sin^2 a]/2 <= 1/2
        let se = (0.5 / n as f64).sqrt();
        assert!((a / n as f64).abs() < 4.0 * se);
        assert!((b / n as f64).abs() < 4.0 * se);
    }
}
