//! The virtual spectrophotometer with an integrating sphere (spec 3.1, paper section 4).
//!
//! The emitter ([`crate::source::Emitter`]: the paper's disk and two-triangle specimen,
//! eqs. 14-16, or a collimated beam) lights the leaf on the requested side; the
//! reflectance and transmittance are the fractions of rays leaving on each side,
//! `rho = m_r / N` and `tau = m_t / N` (eqs. 10-11), by the analog estimator (spec
//! 4.1), path reuse (spec 4.2) or the exact solver ([`crate::exact`]).

use crate::control::Control;
use crate::error::Result;
use crate::estimator::{
    analog_block, analog_block_one_ray, white_block, white_block_one_ray, white_geometry, Estimate,
    Tally, WhiteTally,
};
use crate::measurement::{absorptance, Estimator, Request, SideSpectrum, Spectrum, Z95};
use crate::models::Leaf;
use crate::rng::{stream, WalkRng};
use crate::schedule;
use crate::source::{Emitter, Incident, Side, Source};
use crate::vec3::Vec3;
use serde::Serialize;

/// The instrument: its source and the nominal angle of incidence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spectrophotometer {
    /// Disk emitter or collimated beam.
    pub source: Source,
    /// Nominal angle of incidence from the normal, degrees, in `[0, 90)`.
    pub incidence_deg: f64,
    #[serde(skip)]
    emitter: Emitter,
}

/// Key of the path-reuse streams in place of a wavelength (they serve all of them).
const WHITE_STREAM: u64 = 0x57_4849_5445; // "WHITE"

impl Spectrophotometer {
    /// An instrument; the incidence must lie in `[0, 90)` degrees.
    pub fn new(source: Source, incidence_deg: f64) -> Result<Self> {
        Ok(Spectrophotometer {
            source,
            incidence_deg,
            emitter: Emitter::new(source, incidence_deg, 0.0)?,
        })
    }

    /// The emitter.
    pub fn emitter(&self) -> &Emitter {
        &self.emitter
    }

    /// The nominal direction of the light (going down onto the adaxial side).
    pub fn nominal_direction(&self) -> Vec3 {
        self.emitter.nominal_direction()
    }

    /// The source as the walks draw from it, for rays into the leaf on `side`.
    pub fn rays_into(&self, side: Side) -> Incident<'_> {
        self.emitter.rays_into(side)
    }

    /// Draw an incident direction into the leaf on `side`.
    #[inline]
    pub fn sample(&self, side: Side, rng: &mut WalkRng) -> Vec3 {
        self.emitter.sample(side, rng)
    }

    /// Measure reflectance and transmittance of `leaf` at every wavelength and side of
    /// `request` with the requested estimator, in parallel over blocks of rays.
    pub fn measure(&self, leaf: &Leaf, request: &Request, control: &Control) -> Result<Spectrum> {
        match request.estimator {
            Estimator::Analog => self.measure_analog(leaf, request, control),
            Estimator::White => self.measure_white(leaf, request, request.roulette, control),
            Estimator::Exact => crate::exact::measure(&self.emitter, leaf, request, control),
        }
    }

    /// Measure with the analog estimator (spec 4.1): every (side, wavelength) is an
    /// independent task of blocks of rays, each walked by the lanes
    /// ([`crate::lanes`]).
    pub fn measure_analog(
        &self,
        leaf: &Leaf,
        request: &Request,
        control: &Control,
    ) -> Result<Spectrum> {
        self.analog(leaf, request, control, false)
    }

    /// [`Self::measure_analog`] with the one-ray walk ([`crate::walk::walk`], the
    /// definition the lanes are tested against): the same statistics, slower; for
    /// tests and benchmarks.
    pub fn measure_analog_one_ray(
        &self,
        leaf: &Leaf,
        request: &Request,
        control: &Control,
    ) -> Result<Spectrum> {
        self.analog(leaf, request, control, true)
    }

    fn analog(
        &self,
        leaf: &Leaf,
        request: &Request,
        control: &Control,
        one_ray: bool,
    ) -> Result<Spectrum> {
        request.validate()?;
        // Build every stack first, so that a bad wavelength fails before any work.
        let stacks = leaf.stacks(&request.wavelengths_nm)?;
        let nw = stacks.len();
        let tallies = schedule::run(
            control,
            request.plan(request.sides.len() * nw, 1),
            |_| Tally::default(),
            |task, b, n| {
                let side = request.sides[task / nw];
                let wi = task % nw;
                let keys = [side as u64, request.wavelengths_nm[wi].to_bits(), b];
                let mut rng = stream(request.seed, &keys);
                if one_ray {
                    analog_block_one_ray(&stacks[wi], side, n, &mut rng, self.rays_into(side))
                } else {
                    analog_block(&stacks[wi], side, n, &mut rng, self.rays_into(side))
                }
            },
            |acc, t| *acc = acc.merge(t),
            |task, t| {
                let side = request.sides[task / nw];
                let tol = request.tolerance.unwrap_or(0.0);
                [t.reflected(side), t.transmitted(side), t.absorbed]
                    .iter()
                    .map(|&m| Estimate::fraction(m, t.rays).se * Z95 / tol)
                    .fold(0.0, f64::max)
            },
        )?;
        let mut sides = Vec::new();
        for (si, &side) in request.sides.iter().enumerate() {
            let mut s = SideSpectrum::new(side, request.wavelengths_nm.clone());
            for t in &tallies[si * nw..(si + 1) * nw] {
                s.push(t);
            }
            sides.push(s);
        }
        Ok(Spectrum { sides })
    }

    /// Measure with the path-reuse ("white") estimator of spec 4.2: one set of walks
    /// per side, without absorption, each exiting ray weighted by `exp(-a(lambda) L)`
    /// at every wavelength; `roulette` enables Russian roulette on the largest weight.
    pub fn measure_white(
        &self,
        leaf: &Leaf,
        request: &Request,
        roulette: bool,
        control: &Control,
    ) -> Result<Spectrum> {
        self.white(leaf, request, roulette, control, false)
    }

    /// [`Self::measure_white`] with the one-ray walk ([`white_block_one_ray`], the
    /// definition the lanes are tested against): the same statistics, slower; for tests
    /// and benchmarks.
    pub fn measure_white_one_ray(
        &self,
        leaf: &Leaf,
        request: &Request,
        roulette: bool,
        control: &Control,
    ) -> Result<Spectrum> {
        self.white(leaf, request, roulette, control, true)
    }

    fn white(
        &self,
        leaf: &Leaf,
        request: &Request,
        roulette: bool,
        control: &Control,
        one_ray: bool,
    ) -> Result<Spectrum> {
        request.validate()?;
        let (geometry, a) = white_geometry(leaf, &request.wavelengths_nm)?;
        let a_padded = crate::estimator::pad8(&a);
        let a_min = if roulette {
            a.iter().copied().fold(f64::INFINITY, f64::min)
        } else {
            0.0
        };
        let tallies = schedule::run(
            control,
            request.plan(request.sides.len(), a.len() as u64),
            |_| WhiteTally::new(a_padded.len()),
            |task, b, n| {
                let side = request.sides[task];
                let mut rng = stream(request.seed, &[side as u64, WHITE_STREAM, b]);
                let block = if one_ray {
                    white_block_one_ray
                } else {
                    white_block
                };
                block(
                    &geometry,
                    side,
                    n,
                    &mut rng,
                    &a_padded,
                    a_min,
                    self.rays_into(side),
                )
            },
            |acc, t| acc.merge(&t),
            |task, t| {
                let side = request.sides[task];
                let tol = request.tolerance.unwrap_or(0.0);
                (0..a.len())
                    .flat_map(|j| {
                        let (r, tr) = white_estimates(t, side, j);
                        [r, tr, absorptance(r, tr, t.rays)]
                    })
                    .map(|e| e.se * Z95 / tol)
                    .fold(0.0, f64::max)
            },
        )?;
        let mut sides = Vec::new();
        for (&side, t) in request.sides.iter().zip(&tallies) {
            let mut s = SideSpectrum::new(side, request.wavelengths_nm.clone());
            for j in 0..a.len() {
                let (r, tr) = white_estimates(t, side, j);
                s.push_weighted(r, tr, t.rays);
            }
            s.walks = t.rays;
            s.events = t.events;
            sides.push(s);
        }
        Ok(Spectrum { sides })
    }
}

/// Reflectance and transmittance at wavelength `j` of a path-reuse tally.
fn white_estimates(t: &WhiteTally, side: Side, j: usize) -> (Estimate, Estimate) {
    (
        t.reflected(side).estimate(j, t.rays),
        t.transmitted(side).estimate(j, t.rays),
    )
}

/// The solid angle (sr) of the emitter disk seen from the specimen centre, for
/// documentation: `2 pi (1 - cos(atan(R/D)))`.
pub fn disk_solid_angle_sr() -> f64 {
    use crate::source::{DISK_DISTANCE_MM, DISK_RADIUS_MM};
    2.0 * std::f64::consts::PI * (1.0 - (DISK_RADIUS_MM / DISK_DISTANCE_MM).atan().cos())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn incidence_outside_zero_to_ninety_is_an_error() {
        assert!(Spectrophotometer::new(Source::Disk, 90.0).is_err());
        assert!(Spectrophotometer::new(Source::Disk, -1.0).is_err());
        assert!(Spectrophotometer::new(Source::Disk, 89.0).is_ok());
    }
}
