//! The random walk of one ray through a stack (spec 1.1), one interface visit after
//! another: the definition every faster walk ([`crate::lanes`]) is tested against.
//!
//! The walk owns the generator; the physics of a visit is the kernel's ([`snell`],
//! [`fresnel`], [`crate::lobe`], [`beer`]); absorption is delegated to an
//! [`Absorption`] policy so that estimators (analog, path reuse) share the same walk
//! without it knowing which one runs, nor which model built the stack.

use crate::rng::{uniform, WalkRng};
use crate::source::Side;
use crate::stack::{Face, Layer, Stack};
use crate::vec3::Vec3;
use crate::{beer, fresnel, snell};

/// Where a walk ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Left going up out of interface 1.
    Top,
    /// Left going down out of interface K.
    Bottom,
    /// Absorbed inside the leaf.
    Absorbed,
}

/// The result of one walk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Where the ray ended.
    pub exit: Exit,
    /// The last direction of the ray (the exit direction when it left the leaf).
    pub direction: Vec3,
    /// Interface visits (state transitions, paper Fig. 8).
    pub events: u32,
}

/// How a walk treats absorbing layers (spec 1.1 step 1); implemented by estimators.
pub trait Absorption {
    /// The ray crossed absorbing layer `layer` (an index into [`Stack::layers`]) with
    /// coefficient `a_per_cm` along a slant path of `path_cm` (`t / mu`, or
    /// `t / cos(mu)` with the sieve effect). Return `false` if the ray is absorbed.
    fn cross(&mut self, rng: &mut WalkRng, layer: usize, a_per_cm: f64, path_cm: f64) -> bool;
}

/// The analog decision of the paper (eqs. 7-8): the ray survives with probability
/// `exp(-a * path)`.
#[derive(Debug, Clone, Copy, Default)]
pub struct AnalogAbsorption;

impl Absorption for AnalogAbsorption {
    #[inline(always)]
    fn cross(&mut self, rng: &mut WalkRng, _layer: usize, a_per_cm: f64, path_cm: f64) -> bool {
        // P(survive) = exp(-a t / mu); a draw xi < exp(-a t/mu) is the paper's free
        // path -(1/a) ln(xi) mu > t.
        a_per_cm == 0.0 || uniform(rng) < beer::survival(a_per_cm * path_cm)
    }
}

/// No absorption at all (every ray exits).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoAbsorption;

impl Absorption for NoAbsorption {
    #[inline(always)]
    fn cross(&mut self, _: &mut WalkRng, _: usize, _: f64, _: f64) -> bool {
        true
    }
}

/// The roulette threshold of the path-reuse estimator: when the largest weight a walk
/// could still carry over the requested wavelengths, `f exp(-a_min L)`, falls below
/// it, the walk survives with probability `w_max / threshold` and its weights are
/// divided by that probability (unbiased Russian roulette, spec 4.2).
pub const ROULETTE_THRESHOLD: f64 = 0.01;

/// The absorption policy of the path-reuse ("white") estimator, spec 4.2: no
/// absorption in the walk; the slant path through absorbing layers is accumulated,
/// `L = sum t / mu` (or `t / cos(mu)` with the sieve effect), for weighting afterwards.
#[derive(Debug, Clone, Copy)]
pub struct PathRecorder {
    /// Accumulated slant path `L`, cm.
    pub path_cm: f64,
    /// The roulette factor (1 until roulette is survived).
    pub factor: f64,
    /// Smallest absorption coefficient over the wavelengths, 1/cm; roulette is off
    /// when it is 0 (or when built with `roulette = false`).
    a_min: f64,
}

impl PathRecorder {
    /// A recorder for one walk; `a_min` is the smallest coefficient over the
    /// requested wavelengths (roulette off when `roulette` is false).
    pub fn new(a_min: f64, roulette: bool) -> Self {
        PathRecorder {
            path_cm: 0.0,
            factor: 1.0,
            a_min: if roulette { a_min } else { 0.0 },
        }
    }
}

impl Absorption for PathRecorder {
    #[inline(always)]
    fn cross(&mut self, rng: &mut WalkRng, _layer: usize, _a: f64, path_cm: f64) -> bool {
        self.path_cm += path_cm;
        if self.a_min > 0.0 {
            let w_max = self.factor * beer::attenuation(self.a_min, self.path_cm);
            if w_max < ROULETTE_THRESHOLD {
                let p = w_max / ROULETTE_THRESHOLD;
                if uniform(rng) < p {
                    self.factor /= p;
                } else {
                    return false;
                }
            }
        }
        true
    }
}

/// A walk that has not ended after this many interface visits is counted as absorbed.
/// With any real leaf the chance of reaching it is far below 1e-12 per ray; it only
/// guards pathological hand-built stacks that trap light forever.
pub const MAX_EVENTS: u32 = 10_000_000;

/// Perturb the ideal direction `w` with `lobe` (spec 1.1 step 3), redrawing until the
/// result travels in the required z-direction (`down`).
#[inline(always)]
fn perturb(w: Vec3, lobe: &crate::lobe::Lobe, down: bool, rng: &mut WalkRng) -> Vec3 {
    loop {
        let d = lobe.sample(w, uniform(rng), uniform(rng));
        if crate::lobe::travels(d, down) {
            return d;
        }
    }
}

/// Walk one ray entering the leaf on `side` with unit direction `d0` (going down,
/// `d0.z < 0`, for the adaxial side; going up for the abaxial side).
#[inline]
pub fn walk<A: Absorption>(
    stack: &Stack,
    side: Side,
    d0: Vec3,
    rng: &mut WalkRng,
    absorption: &mut A,
) -> Outcome {
    let last = stack.len() - 1;
    let (mut k, mut down) = match side {
        Side::Adaxial => (0usize, true),
        Side::Abaxial => (last, false),
    };
    // ABM-U: the mesophyll split depth, drawn once per ray (spec 2.2).
    let p = if stack.has_split { uniform(rng) } else { 0.0 };
    let mut d = d0;
    let mut events = 0u32;
    loop {
        events += 1;
        if events > MAX_EVENTS {
            return Outcome {
                exit: Exit::Absorbed,
                direction: d,
                events,
            };
        }
        let face: &Face = if down { &stack.down[k] } else { &stack.up[k] };
        let mu = d.z.abs();
        let sin2_t = snell::sin2_t(face.eta, mu);
        let cos_t = snell::cos_t(sin2_t);
        let lobe;
        if uniform(rng) <= fresnel::reflectance(face.eta, mu, sin2_t, cos_t) {
            d = snell::reflect(d);
            down = !down;
            lobe = &face.lobe_r;
        } else {
            d = snell::refract(d, face.eta, cos_t);
            lobe = &face.lobe_t;
        }
        if let Some(lobe) = lobe {
            d = perturb(d, lobe, down, rng);
        }
        // Move to the next interface, crossing the layer in between.
        let layer = if down {
            if k == last {
                return Outcome {
                    exit: Exit::Bottom,
                    direction: d,
                    events,
                };
            }
            k += 1;
            k - 1
        } else {
            if k == 0 {
                return Outcome {
                    exit: Exit::Top,
                    direction: d,
                    events,
                };
            }
            k -= 1;
            k
        };
        if let Layer::Absorbing(a) = &stack.layers()[layer] {
            let path = beer::crossing::<f64, false>(
                a.thickness_cm,
                a.split.coefficient(),
                p,
                d.z.abs(),
                a.sieve,
            );
            if !absorption.cross(rng, layer, a.absorption_per_cm, path) {
                return Outcome {
                    exit: Exit::Absorbed,
                    direction: d,
                    events,
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lobe::Lobe;
    use crate::rng::stream;

    #[test]
    fn rejection_keeps_every_sample_in_the_required_hemisphere() {
        // Ideal directions near the horizon, where half of a wide lobe falls on the
        // wrong side: every accepted draw travels the required way.
        let mut rng = stream(21, &[]);
        for e in [0.0, 1.0, 5.0] {
            let lobe = Lobe::new(e);
            for wz in [-0.999, -0.3, -0.01, -1e-9, 0.01, 0.5] {
                let w = Vec3::new((1.0f64 - wz * wz).sqrt(), 0.0, wz);
                let down = wz < 0.0;
                for _ in 0..20_000 {
                    let d = perturb(w, &lobe, down, &mut rng);
                    assert!(if down { d.z < 0.0 } else { d.z > 0.0 });
                    assert!((d.length() - 1.0).abs() < 1e-12);
                }
            }
        }
    }
}
