//! The virtual goniophotometer (spec 3.2, paper section 4.1, eqs. 12-13).
//!
//! A collector sphere around the specimen is divided into `theta x phi` patches: the
//! polar angle in equal bands (half of them per hemisphere) and the azimuth in equal
//! bins. Every ray that leaves the leaf lands in exactly one patch; a patch's BDF is
//!
//! ```text
//! f = m / (N * Omega_p),   Omega_p = (sin^2 theta_2 - sin^2 theta_1) / 2 * delta_phi
//! ```
//!
//! (eq. 12 with the exact projected solid angle of which eq. 13 is the small-patch
//! form), `m` the rays in the patch and `N` the rays shot. Upper-hemisphere patches
//! give the BRDF `f_r`, lower ones the BTDF `f_t`; the sum of `f * Omega_p` over a
//! hemisphere is the directional-hemispherical reflectance (transmittance) of the
//! spectrophotometer with the same source.
//!
//! # Collector frame
//!
//! The collector frame has the illuminated side up: it is the leaf's frame for the
//! adaxial side, and the leaf's frame turned over about its x axis,
//! `(x, y, z) -> (x, -y, -z)`, for the abaxial side. In it:
//!
//! - the polar angle `theta` of a reflected ray is measured from the normal on the
//!   illuminated side, that of a transmitted ray from the normal on the other side;
//! - the azimuth `phi = atan2(y, x)` increases counter-clockwise seen from above the
//!   illuminated side, the same for both hemispheres (a transmission patch is the
//!   mirror image through the leaf plane of the reflection patch with the same index);
//! - the source sits at azimuth `azimuth_deg` (default 0): the light travels toward
//!   `-x` for azimuth 0, so with the default the patches at `phi = 0` look back at
//!   the source and those at `phi = 180` hold the specular direction (and the
//!   straight-through direction of the BTDF): both lie in the plane of incidence.
//!
//! Azimuth bins are centred on multiples of `360 / phi` degrees (edges at
//! `-delta_phi / 2, delta_phi / 2, ...`), so that the plane of incidence runs through
//! the middle of the patches at azimuth 0 and 180 rather than along their edges.
//!
//! # Estimator and randomness
//!
//! Analog (spec 4.1): one walk per ray per wavelength with [`AnalogAbsorption`]. Rays
//! run in blocks of [`BLOCK_RAYS`], each on its own stream keyed by (seed, side,
//! wavelength bits, incidence bits, block index); patch counts are integers summed
//! over blocks, so the result is bit-identical for any thread count, and memory is the
//! patch arrays (per worker), independent of the ray count.
//!
//! [`AnalogAbsorption`]: crate::walk::AnalogAbsorption
//! [`BLOCK_RAYS`]: crate::schedule::BLOCK_RAYS

use crate::control::Control;
use crate::error::{Error, Result};
use crate::estimator::Estimate;
use crate::measurement::{Estimator, Request};
use crate::models::Leaf;
pub use crate::patches::{Patches, MAX_PHI_PATCHES, MAX_THETA_PATCHES};
use crate::rng::{stream, WalkRng};
use crate::schedule;
use crate::source::Side;
use crate::source::{Emitter, Incident, Source};
use crate::stack::Stack;
use crate::vec3::Vec3;
use crate::walk::Exit;
use serde::Serialize;
use std::f64::consts::PI;

/// The goniophotometer: a source (collimated beam or the paper's disk emitter), the
/// angles of incidence it is set to, its azimuth, and the collector's patches.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Goniophotometer {
    /// Collimated beam (default) or disk emitter (spec 3.1 geometry).
    pub source: Source,
    /// Nominal angles of incidence from the normal, degrees, each in `[0, 90)`; each
    /// is measured separately.
    pub incidence_deg: Vec<f64>,
    /// Azimuth of the source in the collector frame, degrees (0 = at `+x`).
    pub azimuth_deg: f64,
    /// The collector's division.
    pub patches: Patches,
    #[serde(skip)]
    emitters: Vec<Emitter>,
}

/// One measurement: BRDF and BTDF per patch for one side, wavelength and incidence.
#[derive(Debug, Clone, PartialEq)]
pub struct Bdf {
    /// The side facing the light.
    pub side: Side,
    /// Wavelength, nm.
    pub wavelength_nm: f64,
    /// Nominal angle of incidence, degrees.
    pub incidence_deg: f64,
    /// The collector's division.
    pub patches: Patches,
    /// BRDF, 1/sr, row-major `[i * phi + j]`: polar band `i` of the upper (reflection)
    /// hemisphere, azimuth bin `j`.
    pub brdf: Vec<f64>,
    /// Standard errors of `brdf`.
    pub brdf_se: Vec<f64>,
    /// BTDF, 1/sr, same layout for the lower (transmission) hemisphere.
    pub btdf: Vec<f64>,
    /// Standard errors of `btdf`.
    pub btdf_se: Vec<f64>,
    /// Directional-hemispherical reflectance (all reflected rays over `rays`).
    pub reflectance: Estimate,
    /// Directional-hemispherical transmittance.
    pub transmittance: Estimate,
    /// Absorptance.
    pub absorptance: Estimate,
    /// Rays shot.
    pub rays: u64,
    /// Interface visits of those rays.
    pub events: u64,
}

impl Bdf {
    /// BRDF of patch `(i, j)`, 1/sr.
    pub fn brdf_at(&self, i: usize, j: usize) -> f64 {
        self.brdf[i * self.patches.phi + j]
    }

    /// BTDF of patch `(i, j)`, 1/sr.
    pub fn btdf_at(&self, i: usize, j: usize) -> f64 {
        self.btdf[i * self.patches.phi + j]
    }

    /// `sum f * Omega_p` over a hemisphere's patches: the reflectance (`brdf`) or
    /// transmittance (`btdf`) the patches add up to.
    pub fn integrate(&self, f: &[f64]) -> f64 {
        let phi = self.patches.phi;
        f.chunks(phi)
            .enumerate()
            .map(|(i, row)| row.iter().sum::<f64>() * self.patches.projected_solid_angle_sr(i))
            .sum()
    }
}

/// Rays counted into the collector's patches: what the goniophotometer counts for one
/// (side, wavelength, incidence), and the BSDF table for one of its cells.
#[derive(Debug, Clone, PartialEq)]
pub struct PatchCounts {
    /// Rays shot.
    pub rays: u64,
    /// Their interface visits.
    pub events: u64,
    /// Rays absorbed.
    pub absorbed: u64,
    /// Rays per reflection patch (row-major `[band * phi + bin]`).
    pub reflected: Vec<u64>,
    /// Rays per transmission patch.
    pub transmitted: Vec<u64>,
}

impl PatchCounts {
    /// No rays, for `patches`.
    pub fn new(patches: &Patches) -> Self {
        PatchCounts {
            rays: 0,
            events: 0,
            absorbed: 0,
            reflected: vec![0; patches.len()],
            transmitted: vec![0; patches.len()],
        }
    }

    /// Add another set of counts.
    pub fn merge(&mut self, o: &PatchCounts) {
        self.rays += o.rays;
        self.events += o.events;
        self.absorbed += o.absorbed;
        for (a, b) in self.reflected.iter_mut().zip(&o.reflected) {
            *a += b;
        }
        for (a, b) in self.transmitted.iter_mut().zip(&o.transmitted) {
            *a += b;
        }
    }

    /// Count one finished ray of a walk that lit `side`: its end, its last direction
    /// in the leaf's frame and its visits. Returns the patch it landed in, and whether
    /// that is a transmission patch (`None` when absorbed).
    #[inline]
    pub fn count(
        &mut self,
        patches: &Patches,
        side: Side,
        exit: Exit,
        dir: Vec3,
        events: u32,
    ) -> Option<(usize, bool)> {
        self.events += u64::from(events);
        if exit == Exit::Absorbed {
            self.absorbed += 1;
            return None;
        }
        // Collector frame: reflected rays go up (+z), transmitted ones down.
        let d = side.orient(dir);
        let idx = patches.index(d.z.abs(), d.x, d.y);
        let transmitted = d.z < 0.0;
        if transmitted {
            self.transmitted[idx] += 1;
        } else {
            self.reflected[idx] += 1;
        }
        Some((idx, transmitted))
    }
}

impl Goniophotometer {
    /// An instrument with `source` at each of `incidence_deg` (each in `[0, 90)`) and
    /// azimuth `azimuth_deg` (any finite number), collecting into `patches`.
    pub fn new(
        source: Source,
        incidence_deg: Vec<f64>,
        azimuth_deg: f64,
        patches: Patches,
    ) -> Result<Self> {
        if incidence_deg.is_empty() {
            return Err(Error::invalid(
                "incidence_deg",
                "(none)",
                "at least one angle in [0, 90) degrees",
            ));
        }
        let emitters = incidence_deg
            .iter()
            .map(|&a| Emitter::new(source, a, azimuth_deg))
            .collect::<Result<Vec<_>>>()?;
        Patches::new(patches.theta, patches.phi)?;
        Ok(Goniophotometer {
            source,
            incidence_deg,
            azimuth_deg,
            patches,
            emitters,
        })
    }

    /// The paper's Figure 7 instrument: collimated, 15, 30 and 45 degrees, 20 x 40.
    pub fn figure_7() -> Self {
        Goniophotometer::new(
            Source::Collimated,
            vec![15.0, 30.0, 45.0],
            0.0,
            Patches::default(),
        )
        .expect("valid settings")
    }

    /// One incident direction into the leaf (leaf frame) on `side`, incidence `k`.
    #[inline]
    pub fn sample(&self, side: Side, k: usize, rng: &mut WalkRng) -> Vec3 {
        self.emitters[k].sample(side, rng)
    }

    /// The rays of incidence `k` into the leaf on `side`, as the walks draw them.
    pub fn rays_into(&self, side: Side, k: usize) -> Incident<'_> {
        self.emitters[k].rays_into(side)
    }

    /// Shoot one block of `rays` rays of incidence `k` onto `side` and count them.
    fn block(
        &self,
        stack: &Stack,
        side: Side,
        k: usize,
        rays: u64,
        rng: &mut WalkRng,
    ) -> PatchCounts {
        let p = &self.patches;
        let mut c = PatchCounts::new(p);
        c.rays = rays;
        let source = self.rays_into(side, k);
        crate::lanes::run(stack, side, rays, rng, &source, &mut |exit, dir, events| {
            c.count(p, side, exit, dir, events);
        });
        c
    }

    /// Measure BRDF and BTDF of `leaf` for every side and wavelength of `request` (its
    /// rays and seed; the estimator must be analog, and a tolerance for adaptive
    /// precision does not apply: exactly `rays` rays are shot) and every incidence of
    /// the instrument, in parallel over blocks of rays. The results come side by side,
    /// then wavelength by wavelength, then incidence by incidence.
    pub fn measure(&self, leaf: &Leaf, request: &Request, control: &Control) -> Result<Vec<Bdf>> {
        request.validate()?;
        let stacks = leaf.stacks(&request.wavelengths_nm)?;
        self.measure_stacks(&stacks, request, control)
    }

    /// As [`measure`](Self::measure) for stacks built by hand: `stacks[w]` is the
    /// stack at `request.wavelengths_nm[w]` (which only labels it and keys its
    /// streams).
    pub fn measure_stacks(
        &self,
        stacks: &[Stack],
        request: &Request,
        control: &Control,
    ) -> Result<Vec<Bdf>> {
        request.validate()?;
        if stacks.len() != request.wavelengths_nm.len() {
            return Err(Error::invalid(
                "stacks",
                stacks.len(),
                "one stack per requested wavelength",
            ));
        }
        if request.estimator != Estimator::Analog {
            return Err(Error::invalid(
                "estimator",
                request.estimator.name(),
                "analog (the goniophotometer counts analog rays into patches)",
            ));
        }
        let (ns, nw, ni) = (request.sides.len(), stacks.len(), self.incidence_deg.len());
        let combos = ns * nw * ni;
        // Exactly `rays` rays: a tolerance does not apply here.
        let mut plan = request.plan(combos, 1);
        plan.adaptive = false;
        let counts = schedule::run(
            control,
            plan,
            |_| PatchCounts::new(&self.patches),
            |combo, b, n| {
                let (si, rest) = (combo / (nw * ni), combo % (nw * ni));
                let (wi, k) = (rest / ni, rest % ni);
                let side = request.sides[si];
                let keys = [
                    side as u64,
                    request.wavelengths_nm[wi].to_bits(),
                    self.incidence_deg[k].to_bits(),
                    b,
                ];
                let mut rng = stream(request.seed, &keys);
                self.block(&stacks[wi], side, k, n, &mut rng)
            },
            |acc, c| acc.merge(&c),
            |_, _| 0.0,
        )?;
        Ok(counts
            .iter()
            .enumerate()
            .map(|(combo, c)| {
                let (si, rest) = (combo / (nw * ni), combo % (nw * ni));
                let (wi, k) = (rest / ni, rest % ni);
                self.finish(
                    request.sides[si],
                    request.wavelengths_nm[wi],
                    self.incidence_deg[k],
                    c,
                )
            })
            .collect())
    }

    fn finish(&self, side: Side, wavelength_nm: f64, incidence_deg: f64, c: &PatchCounts) -> Bdf {
        let p = &self.patches;
        let bdf = |m: &[u64]| -> (Vec<f64>, Vec<f64>) {
            let mut f = Vec::with_capacity(m.len());
            let mut se = Vec::with_capacity(m.len());
            for (idx, &count) in m.iter().enumerate() {
                let omega = p.projected_solid_angle_sr(idx / p.phi);
                let e = Estimate::fraction(count, c.rays);
                f.push(e.value / omega);
                se.push(e.se / omega);
            }
            (f, se)
        };
        let (brdf, brdf_se) = bdf(&c.reflected);
        let (btdf, btdf_se) = bdf(&c.transmitted);
        let r: u64 = c.reflected.iter().sum();
        let t: u64 = c.transmitted.iter().sum();
        Bdf {
            side,
            wavelength_nm,
            incidence_deg,
            patches: *p,
            brdf,
            brdf_se,
            btdf,
            btdf_se,
            reflectance: Estimate::fraction(r, c.rays),
            transmittance: Estimate::fraction(t, c.rays),
            absorptance: Estimate::fraction(c.absorbed, c.rays),
            rays: c.rays,
            events: c.events,
        }
    }
}

/// The Lambertian BDF of a hemisphere that carries the fraction `total`: `total / pi`.
pub fn lambertian(total: f64) -> f64 {
    total / PI
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream;

    #[test]
    fn incidence_and_azimuth_are_checked() {
        let p = Patches::default();
        assert!(Goniophotometer::new(Source::Collimated, vec![90.0], 0.0, p).is_err());
        assert!(Goniophotometer::new(Source::Collimated, vec![], 0.0, p).is_err());
        assert!(Goniophotometer::new(Source::Collimated, vec![10.0], f64::NAN, p).is_err());
        let e = Goniophotometer::new(Source::Collimated, vec![15.0, 95.0], 0.0, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("incidence_deg") && e.contains("95"), "{e}");
    }

    #[test]
    fn the_source_comes_from_its_azimuth_and_the_abaxial_side_is_turned_over() {
        let g =
            Goniophotometer::new(Source::Collimated, vec![30.0], 90.0, Patches::default()).unwrap();
        let mut rng = stream(1, &[]);
        let d = g.sample(Side::Adaxial, 0, &mut rng);
        // Light from +y travels toward -y and down.
        assert!(
            d.x.abs() < 1e-12 && (d.y + 0.5).abs() < 1e-12 && d.z < 0.0,
            "{d:?}"
        );
        let d = g.sample(Side::Abaxial, 0, &mut rng);
        assert!((d.y - 0.5).abs() < 1e-12 && d.z > 0.0, "{d:?}");
    }
}
