//! Interaction statistics (spec 3.3, paper Fig. 8): how many interface visits (state
//! transitions) a ray makes before it leaves the leaf or is absorbed.
//!
//! The rays are those of the spectrophotometer (spec 3.1) with the analog estimator:
//! the same source, the same blocks of [`BLOCK_RAYS`] and the same streams, keyed by
//! (seed, side, wavelength bits, block index), walked by the same lanes
//! ([`crate::lanes`]), so a histogram describes exactly the walks behind the
//! spectrophotometer's numbers for the same request. Each ray's
//! [`Outcome::events`](crate::walk::Outcome) goes into a bin `0..=max_events`, or into
//! the overflow count above it; the mean uses every ray's exact count. Memory is one
//! histogram per worker and (side, wavelength), independent of the ray count.
//!
//! [`BLOCK_RAYS`]: crate::schedule::BLOCK_RAYS

use crate::control::Control;
use crate::error::{Error, Result};
use crate::estimator::Estimate;
use crate::measurement::{Estimator, Request};
use crate::models::Leaf;
use crate::rng::{stream, WalkRng};
use crate::schedule;
use crate::source::Side;
use crate::spectrophotometer::Spectrophotometer;
use crate::stack::Stack;
use crate::walk::Exit;

/// The paper's range of Fig. 8: zero to fifty interactions.
pub const DEFAULT_MAX_EVENTS: u32 = 50;

/// Largest histogram range accepted.
pub const MAX_HISTOGRAM_EVENTS: u32 = 1_000_000;

/// The histogram of interface visits per ray for one side and wavelength.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// The side facing the light.
    pub side: Side,
    /// Wavelength, nm.
    pub wavelength_nm: f64,
    /// `counts[n]` = rays with exactly `n` interface visits, `n = 0..=max_events`
    /// (`counts[0]` is always 0: every ray meets the first interface).
    pub counts: Vec<u64>,
    /// Rays with more than `max_events` visits.
    pub overflow: u64,
    /// Rays shot.
    pub rays: u64,
    /// Interface visits, all rays together.
    pub events: u64,
    /// Rays that left on the illuminated side.
    pub reflected: u64,
    /// Rays that left on the other side.
    pub transmitted: u64,
    /// Rays absorbed.
    pub absorbed: u64,
    /// The largest visit count seen.
    pub max_seen: u32,
    sum2: u128,
}

impl Histogram {
    fn new(side: Side, wavelength_nm: f64, max_events: u32) -> Self {
        Histogram {
            side,
            wavelength_nm,
            counts: vec![0; max_events as usize + 1],
            overflow: 0,
            rays: 0,
            events: 0,
            reflected: 0,
            transmitted: 0,
            absorbed: 0,
            max_seen: 0,
            sum2: 0,
        }
    }

    fn merge(&mut self, o: &Histogram) {
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += b;
        }
        self.overflow += o.overflow;
        self.rays += o.rays;
        self.events += o.events;
        self.reflected += o.reflected;
        self.transmitted += o.transmitted;
        self.absorbed += o.absorbed;
        self.max_seen = self.max_seen.max(o.max_seen);
        self.sum2 += o.sum2;
    }

    /// The highest bin (`max_events`).
    pub fn max_events(&self) -> u32 {
        (self.counts.len() - 1) as u32
    }

    /// Mean interface visits per ray, with its standard error.
    pub fn mean(&self) -> Estimate {
        let n = self.rays as f64;
        let mean = self.events as f64 / n;
        let dof = (self.rays.max(2) - 1) as f64;
        let var = ((self.sum2 as f64 - self.events as f64 * mean) / dof).max(0.0);
        Estimate {
            value: mean,
            se: (var / n).sqrt(),
        }
    }

    /// Share of rays reflected (left on the illuminated side).
    pub fn reflectance(&self) -> Estimate {
        Estimate::fraction(self.reflected, self.rays)
    }

    /// Share of rays transmitted.
    pub fn transmittance(&self) -> Estimate {
        Estimate::fraction(self.transmitted, self.rays)
    }

    /// Share of rays absorbed.
    pub fn absorptance(&self) -> Estimate {
        Estimate::fraction(self.absorbed, self.rays)
    }

    /// The most frequent visit count within the histogram's range.
    pub fn mode(&self) -> u32 {
        let mut best = 0;
        for (n, &c) in self.counts.iter().enumerate() {
            if c > self.counts[best] {
                best = n;
            }
        }
        best as u32
    }

    fn add_block(
        &mut self,
        instrument: &Spectrophotometer,
        stack: &Stack,
        rays: u64,
        rng: &mut WalkRng,
    ) {
        let side = self.side;
        let top = self.counts.len() as u32;
        self.rays += rays;
        let source = instrument.rays_into(side);
        crate::lanes::run(stack, side, rays, rng, &source, &mut |exit, _, e| {
            self.events += e as u64;
            self.sum2 += u128::from(e) * u128::from(e);
            self.max_seen = self.max_seen.max(e);
            if e < top {
                self.counts[e as usize] += 1;
            } else {
                self.overflow += 1;
            }
            match (exit, side) {
                (Exit::Absorbed, _) => self.absorbed += 1,
                (Exit::Top, Side::Adaxial) | (Exit::Bottom, Side::Abaxial) => self.reflected += 1,
                _ => self.transmitted += 1,
            }
        });
    }
}

/// Check a histogram range.
pub fn check_max_events(max_events: u32) -> Result<u32> {
    if (1..=MAX_HISTOGRAM_EVENTS).contains(&max_events) {
        Ok(max_events)
    } else {
        Err(Error::invalid(
            "max_events",
            max_events,
            "an integer from 1 to 1000000",
        ))
    }
}

/// The interaction histogram of `leaf` for every side and wavelength of `request`
/// (analog estimator only) with `instrument`'s rays, bins `0..=max_events`; in
/// parallel over blocks of rays, identical for any thread count. Results come side by
/// side, then wavelength by wavelength.
pub fn interactions(
    instrument: &Spectrophotometer,
    leaf: &Leaf,
    request: &Request,
    max_events: u32,
    control: &Control,
) -> Result<Vec<Histogram>> {
    request.validate()?;
    check_max_events(max_events)?;
    if request.estimator != Estimator::Analog {
        return Err(Error::invalid(
            "estimator",
            request.estimator.name(),
            "analog (interaction statistics count the analog walks' visits)",
        ));
    }
    let stacks = leaf.stacks(&request.wavelengths_nm)?;
    let nw = stacks.len();
    // Exactly `rays` rays: a tolerance does not apply here.
    let mut plan = request.plan(request.sides.len() * nw, 1);
    plan.adaptive = false;
    schedule::run(
        control,
        plan,
        |combo| {
            let (si, wi) = (combo / nw, combo % nw);
            Histogram::new(request.sides[si], request.wavelengths_nm[wi], max_events)
        },
        |combo, b, n| {
            let (si, wi) = (combo / nw, combo % nw);
            let side = request.sides[si];
            let wl = request.wavelengths_nm[wi];
            let mut rng = stream(request.seed, &[side as u64, wl.to_bits(), b]);
            let mut h = Histogram::new(side, wl, max_events);
            h.add_block(instrument, &stacks[wi], n, &mut rng);
            h
        },
        |acc, h| acc.merge(&h),
        |_, _| 0.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_events_must_be_positive_and_bounded() {
        assert!(check_max_events(0).is_err());
        assert!(check_max_events(1).is_ok());
        assert!(check_max_events(2_000_000).is_err());
    }
}
