//! Estimators turn walks into numbers; they are separate from the walk (which only
//! moves rays) and from the instruments (which decide where rays come from and what
//! counts as reflected).
//!
//! The analog estimator (spec 4.1) is the definition: one ray, one wavelength,
//! absorption decided by a draw at each absorbing crossing, and the ray counted in
//! exactly one of top / bottom / absorbed.

use crate::rng::WalkRng;
use crate::stack::Stack;
use crate::vec3::Vec3;
use crate::walk::{walk, AnalogAbsorption, Exit, Side};

/// Counts of an analog run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tally {
    /// Rays shot.
    pub rays: u64,
    /// Rays that left going up out of interface 1.
    pub top: u64,
    /// Rays that left going down out of interface K.
    pub bottom: u64,
    /// Rays absorbed.
    pub absorbed: u64,
    /// Interface visits, all rays together.
    pub events: u64,
}

impl Tally {
    /// Sum of two tallies.
    pub fn merge(self, o: Tally) -> Tally {
        Tally {
            rays: self.rays + o.rays,
            top: self.top + o.top,
            bottom: self.bottom + o.bottom,
            absorbed: self.absorbed + o.absorbed,
            events: self.events + o.events,
        }
    }

    /// Rays that exited on the illuminated side.
    pub fn reflected(&self, side: Side) -> u64 {
        match side {
            Side::Adaxial => self.top,
            Side::Abaxial => self.bottom,
        }
    }

    /// Rays that exited on the other side.
    pub fn transmitted(&self, side: Side) -> u64 {
        match side {
            Side::Adaxial => self.bottom,
            Side::Abaxial => self.top,
        }
    }
}

/// A fraction and its standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The estimated fraction.
    pub value: f64,
    /// Its standard error.
    pub se: f64,
}

impl Estimate {
    /// The fraction `m / n` of rays with its standard error (spec 4.3): the sample
    /// standard deviation of the 0/1 contributions over `sqrt(n)`,
    /// `sqrt(p (1 - p) / (n - 1))`.
    pub fn fraction(m: u64, n: u64) -> Estimate {
        if n == 0 {
            return Estimate {
                value: f64::NAN,
                se: f64::NAN,
            };
        }
        let p = m as f64 / n as f64;
        let dof = (n.max(2) - 1) as f64;
        Estimate {
            value: p,
            se: (p * (1.0 - p) / dof).sqrt(),
        }
    }
}

/// Shoot `rays` analog rays into `stack` from `side`, each with a direction drawn by
/// `source` (which returns a direction into the leaf on that side), on one stream.
pub fn analog_block(
    stack: &Stack,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    mut source: impl FnMut(&mut WalkRng) -> Vec3,
) -> Tally {
    let mut t = Tally {
        rays,
        ..Tally::default()
    };
    let mut absorption = AnalogAbsorption;
    for _ in 0..rays {
        let d = source(rng);
        let o = walk(stack, side, d, rng, &mut absorption);
        t.events += o.events as u64;
        match o.exit {
            Exit::Top => t.top += 1,
            Exit::Bottom => t.bottom += 1,
            Exit::Absorbed => t.absorbed += 1,
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fraction_standard_error_matches_the_binomial() {
        let e = Estimate::fraction(250, 1000);
        assert_eq!(e.value, 0.25);
        assert!((e.se - (0.25f64 * 0.75 / 999.0).sqrt()).abs() < 1e-15);
    }
}
