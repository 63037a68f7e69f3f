//! A unit direction in the leaf's frame (normal along +z, adaxial side up).

use crate::real::Real;
use std::ops::{Add, Mul, Neg, Sub};

/// A 3-vector; the walk uses it for unit directions only. Components are `f64` unless
/// stated (the SIMD lanes hold `f32` directions, [`crate::real`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Vec3<F = f64> {
    pub x: F,
    pub y: F,
    pub z: F,
}

impl<F> Vec3<F> {
    /// Build from components.
    #[inline(always)]
    pub const fn new(x: F, y: F, z: F) -> Self {
        Vec3 { x, y, z }
    }
}

impl<F: Real> Vec3<F> {
    /// Dot product.
    #[inline(always)]
    pub fn dot(self, o: Self) -> F {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Euclidean length.
    #[inline(always)]
    pub fn length(self) -> F {
        self.dot(self).sqrt()
    }
    /// This vector scaled to unit length.
    #[inline(always)]
    pub fn normalized(self) -> Self {
        self * (F::of(1.0) / self.length())
    }
    /// Cross product.
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        Vec3::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    /// An orthonormal frame `(t1, t2)` completing the unit vector `self` to a
    /// right-handed basis (Duff et al. 2017, "Building an orthonormal basis, revisited").
    #[inline(always)]
    pub fn frame(self) -> (Self, Self) {
        let one = F::of(1.0);
        let sign = one.copysign(self.z);
        let a = -one / (sign + self.z);
        let b = self.x * self.y * a;
        (
            Vec3::new(one + sign * self.x * self.x * a, sign * b, -sign * self.x),
            Vec3::new(b, sign + self.y * self.y * a, -self.y),
        )
    }
}

impl Vec3<f32> {
    /// This `f32` direction as `f64`, scaled to unit length in `f64` (a lane's exit).
    #[inline]
    pub fn to_unit_f64(self) -> Vec3 {
        Vec3::new(f64::from(self.x), f64::from(self.y), f64::from(self.z)).normalized()
    }
}

impl<F: Real> Add for Vec3<F> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Vec3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl<F: Real> Sub for Vec3<F> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Vec3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl<F: Real> Mul<F> for Vec3<F> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: F) -> Self {
        Vec3::new(self.x * s, self.y * s, self.z * s)
    }
}
impl<F: Real> Neg for Vec3<F> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Vec3::new(-self.x, -self.y, -self.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal() {
        for w in [
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::new(0.3, -0.4, 0.2).normalized(),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(-0.6, 0.0, -0.8),
        ] {
            let (t1, t2) = w.frame();
            for (a, b) in [(t1, t2), (t1, w), (t2, w)] {
                assert!(a.dot(b).abs() < 1e-12);
            }
            for v in [t1, t2] {
                assert!((v.length() - 1.0).abs() < 1e-12);
            }
        }
    }
}
