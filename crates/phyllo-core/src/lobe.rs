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
//! lies in the other z-hemisphere from the one the ray must travel in is discarded and
//! drawn again by the walk (rejection); the sampler itself is one draw from uniforms.

use crate::fastmath::sincos_2pi;
use crate::vec3::Vec3;

/// How `u^(1/(e+1))` is computed: exactly, with the cheapest root that does it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Root {
    /// `e = 0`: `u`.
    One,
    /// `e = 1`: `sqrt(u)`.
    Sqrt,
    /// `e = 3`: `sqrt(sqrt(u))`.
    Sqrt2,
    /// Any other exponent: `u^(1/(e+1)) = exp(ln(u) / (e+1))` ([`crate::fastmath`]).
    Pow(f64),
}

/// An exponentiated-cosine lobe of exponent `e >= 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lobe {
    /// The exponent `e`.
    pub exponent: f64,
    root: Root,
}

impl Lobe {
    /// A lobe of exponent `e`; `e` must be finite and `>= 0` (checked by the stack).
    pub fn new(exponent: f64) -> Self {
        let root = if exponent == 0.0 {
            Root::One
        } else if exponent == 1.0 {
            Root::Sqrt
        } else if exponent == 3.0 {
            Root::Sqrt2
        } else {
            Root::Pow(1.0 / (exponent + 1.0))
        };
        Lobe { exponent, root }
    }

    /// `cos alpha = (1 - xi1)^(1/(e+1))` (paper eq. 5), with exact fast paths for
    /// `e = 0, 1, 3`.
    #[inline(always)]
    pub fn cos_alpha(&self, xi1: f64) -> f64 {
        let u = 1.0 - xi1;
        match self.root {
            Root::One => u,
            Root::Sqrt => u.sqrt(),
            Root::Sqrt2 => u.sqrt().sqrt(),
            // u in (0, 1], so k ln u <= 0: the fast, accurate kernels apply.
            Root::Pow(k) => crate::fastmath::exp_neg(crate::fastmath::ln_unit(u) * k),
        }
    }

    /// One direction drawn from the lobe around the unit vector `w`, from two uniforms.
    #[inline(always)]
    pub fn sample(&self, w: Vec3, xi1: f64, xi2: f64) -> Vec3 {
        let cos_a = self.cos_alpha(xi1);
        let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
        let (s, c) = sincos_2pi(xi2);
        let (t1, t2) = w.frame();
        t1 * (sin_a * c) + t2 * (sin_a * s) + w * cos_a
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
    fn root_fast_paths_equal_powf() {
        for e in [0.0, 1.0, 2.0, 3.0, 5.0, 4.0, 10.0] {
            let lobe = Lobe::new(e);
            for i in 0..1000 {
                let xi = i as f64 / 1000.0;
                let exact = (1.0 - xi).powf(1.0 / (e + 1.0));
                assert!((lobe.cos_alpha(xi) - exact).abs() < 1e-14, "e={e}");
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
