//! The virtual spectrophotometer with an integrating sphere (spec 3.1, paper section 4).
//!
//! Emitter: a disk of radius 8 mm, its centre 30 mm from the specimen centre in the
//! direction of incidence, facing the specimen; origins uniform on it (eq. 14).
//! Specimen: a square of 40 mm^2 split into two triangles, targets uniform on it
//! (eqs. 15-16). A ray's direction is `normalize(target - origin)`. Reflectance and
//! transmittance are the fractions of rays leaving on each side (eqs. 10-11).
//! `Source::Collimated` sends every ray along the nominal direction instead.

use crate::control::Control;
use crate::error::{check_range, Error, Result};
use crate::estimator::{
    analog_block, analog_block_one_ray, white_block, Estimate, Tally, WhiteTally,
};
use crate::models::Leaf;
use crate::rng::{stream, WalkRng};
use crate::stack::Stack;
use crate::vec3::Vec3;
use crate::walk::Side;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Emitter disk radius, mm (spec 3.1).
pub const DISK_RADIUS_MM: f64 = 8.0;
/// Distance from the specimen centre to the emitter centre, mm.
pub const DISK_DISTANCE_MM: f64 = 30.0;
/// Specimen area, mm^2.
pub const SPECIMEN_AREA_MM2: f64 = 40.0;
/// Rays per block: the unit of parallel work and of random streams.
pub const BLOCK_RAYS: u64 = 16_384;

/// Where the rays come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The paper's disk emitter and two-triangle specimen.
    Disk,
    /// A collimated beam along the nominal direction.
    Collimated,
}

impl Source {
    /// `"disk"` or `"collimated"`.
    pub fn name(self) -> &'static str {
        match self {
            Source::Disk => "disk",
            Source::Collimated => "collimated",
        }
    }
}

/// The number of rays that bounds the 95% half-width of any fraction by `tolerance`
/// (spec 3.1): `N = ceil(1.96^2 / (4 tolerance^2))`; 960,400 for 0.001.
pub fn rays_for_tolerance(tolerance: f64) -> Result<u64> {
    check_range("tolerance", tolerance, 0.0, false, 0.5, true)?;
    Ok((1.96f64 * 1.96 / (4.0 * tolerance * tolerance)).ceil() as u64)
}

/// The instrument: its source and the nominal angle of incidence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spectrophotometer {
    /// Disk emitter or collimated beam.
    pub source: Source,
    /// Nominal angle of incidence from the normal, degrees, in `[0, 90)`.
    pub incidence_deg: f64,
    #[serde(skip)]
    frame: Frame,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Frame {
    centre: Vec3,
    u1: Vec3,
    u2: Vec3,
    nominal: Vec3,
}

impl Spectrophotometer {
    /// An instrument; the incidence must lie in `[0, 90)` degrees.
    pub fn new(source: Source, incidence_deg: f64) -> Result<Self> {
        check_range("incidence_deg", incidence_deg, 0.0, true, 90.0, false)?;
        let th = incidence_deg.to_radians();
        let (s, c) = th.sin_cos();
        // The emitter sits above the specimen in the x-z plane, at +x; light travels
        // toward -x and down.
        let centre = Vec3::new(s, 0.0, c) * DISK_DISTANCE_MM;
        Ok(Spectrophotometer {
            source,
            incidence_deg,
            frame: Frame {
                centre,
                u1: Vec3::new(c, 0.0, -s),
                u2: Vec3::new(0.0, 1.0, 0.0),
                nominal: Vec3::new(-s, 0.0, -c),
            },
        })
    }

    /// The nominal direction of the light (going down onto the adaxial side).
    pub fn nominal_direction(&self) -> Vec3 {
        self.frame.nominal
    }

    /// One incident direction onto the adaxial side from five uniforms, or `None` when
    /// the drawn ray would not arrive from above (only possible for the disk beyond
    /// about 75 degrees, where part of the disk lies below the specimen plane; the
    /// caller draws again).
    #[inline(always)]
    pub fn direction(&self, u: [f64; 5]) -> Option<Vec3> {
        let (d, ok) = self.drawn(u);
        ok.then_some(d)
    }

    /// [`Self::direction`] as the direction and whether it counts, without branches
    /// (the walk's lanes draw many at once).
    #[inline(always)]
    pub(crate) fn drawn(&self, u: [f64; 5]) -> (Vec3, bool) {
        match self.source {
            Source::Collimated => (self.frame.nominal, true),
            Source::Disk => self.disk_direction(u),
        }
    }

    /// The disk emitter's direction from five uniforms and whether it arrives from
    /// above, without branches (the walk's lanes draw many at once).
    #[inline(always)]
    fn disk_direction(&self, u: [f64; 5]) -> (Vec3, bool) {
        // eq. 14: origin uniform on the disk.
        let r = DISK_RADIUS_MM * u[1].sqrt();
        let (sp, cp) = crate::fastmath::sincos_2pi(u[0]);
        let origin = self.frame.centre + self.frame.u1 * (r * cp) + self.frame.u2 * (r * sp);
        // eqs. 15-16: target uniform on one of two equal triangles, (q0, q1, q2) =
        // ((-h, -h), (h, -h), (h, h)) or ((-h, -h), (h, h), (-h, h)).
        let h = 0.5 * SPECIMEN_AREA_MM2.sqrt();
        let first = u[2] < 0.5;
        let (q1x, q1y) = if first { (h, -h) } else { (h, h) };
        let (q2x, q2y) = if first { (h, h) } else { (-h, h) };
        let s = 1.0 - (1.0 - u[3]).sqrt();
        let t = (1.0 - s) * u[4];
        let target = Vec3::new(
            -h + s * (q1x + h) + t * (q2x + h),
            -h + s * (q1y + h) + t * (q2y + h),
            0.0,
        );
        let d = (target - origin).normalized();
        (d, d.z < 0.0)
    }

    /// [`Self::direction`] into the leaf on `side` (z mirrored for the abaxial side).
    #[inline(always)]
    pub fn direction_into(&self, side: Side, u: [f64; 5]) -> Option<Vec3> {
        self.direction(u).map(|d| into_side(d, side))
    }

    /// The source as the walk's lanes draw from it, for rays into the leaf on `side`.
    pub fn rays_into(&self, side: Side) -> Incident<'_> {
        Incident { sp: self, side }
    }

    /// Draw an incident direction into the leaf on `side` (z mirrored for the abaxial
    /// side).
    #[inline]
    pub fn sample(&self, side: Side, rng: &mut WalkRng) -> Vec3 {
        // Five uniforms per try for either source (a closure declares no fixed
        // direction), so the streams of the estimators that call this stay as they were
        // before the lanes came.
        crate::lanes::draw(&|u| self.direction_into(side, u), rng)
    }

    /// Measure reflectance and transmittance of `leaf` at every wavelength and side of
    /// `request` with the requested estimator, in parallel over blocks of rays.
    pub fn measure(&self, leaf: &Leaf, request: &Request, control: &Control) -> Result<Spectrum> {
        match request.estimator {
            Estimator::Analog => self.measure_analog(leaf, request, control),
            Estimator::White => self.measure_white(leaf, request, request.roulette, control),
            Estimator::Exact => crate::exact::measure(self, leaf, request, control),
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
        let stacks: Vec<Stack> = request
            .wavelengths_nm
            .iter()
            .map(|&w| leaf.stack(w))
            .collect::<Result<_>>()?;
        let nw = stacks.len();
        let tallies = run_tasks(
            control,
            request,
            request.sides.len() * nw,
            |_| Tally::default(),
            |task, b, n| {
                let side = request.sides[task / nw];
                let wi = task % nw;
                let keys = [side as u64, request.wavelengths_nm[wi].to_bits(), b];
                let mut rng = stream(request.seed, &keys);
                control.report(n);
                if one_ray {
                    analog_block_one_ray(&stacks[wi], side, n, &mut rng, self.rays_into(side))
                } else {
                    analog_block(&stacks[wi], side, n, &mut rng, self.rays_into(side))
                }
            },
            |acc, t| *acc = acc.merge(*t),
            |task, t, tol| {
                let side = request.sides[task / nw];
                [t.reflected(side), t.transmitted(side), t.absorbed]
                    .iter()
                    .all(|&m| Estimate::fraction(m, t.rays).se * Z95 < tol)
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
}

/// A direction onto the adaxial side as one into the leaf on `side` (z mirrored for
/// the abaxial side).
#[inline(always)]
fn into_side(d: Vec3, side: Side) -> Vec3 {
    match side {
        Side::Adaxial => d,
        Side::Abaxial => Vec3::new(d.x, d.y, -d.z),
    }
}

/// The rays of a [`Spectrophotometer`] into the leaf on one side: the source the
/// walk's lanes draw from ([`crate::lanes::RaySource`]).
#[derive(Debug, Clone, Copy)]
pub struct Incident<'a> {
    sp: &'a Spectrophotometer,
    side: Side,
}

impl crate::lanes::RaySource for Incident<'_> {
    #[inline(always)]
    fn direction(&self, u: [f64; 5]) -> (Vec3, bool) {
        let (d, ok) = self.sp.drawn(u);
        (into_side(d, self.side), ok)
    }

    #[inline(always)]
    fn fixed(&self) -> Option<Vec3> {
        match self.sp.source {
            Source::Collimated => self.sp.direction_into(self.side, [0.0; 5]),
            Source::Disk => None,
        }
    }
}

/// The normal quantile of a two-sided 95% interval.
pub const Z95: f64 = 1.96;

/// Blocks in the first batch of an adaptive run (65,536 rays); later batches double
/// the rays done so far, up to the cap.
pub const FIRST_BATCH_BLOCKS: u64 = 4;

/// Run `ntasks` independent tasks, each a sequence of blocks of rays, in parallel.
///
/// With a fixed ray count every task runs `request.rays` rays. With a tolerance
/// (adaptive precision), the tasks run in batches of blocks (4 blocks, then doubling
/// the blocks done so far, up to the cap `request.rays`); after each batch a task whose
/// `done(task, sums, tolerance)` holds stops. The schedule depends only on the results
/// of whole batches, merged in block order, so results are the same for any thread
/// count.
#[allow(clippy::too_many_arguments)]
fn run_tasks<T: Send + Sync>(
    control: &Control,
    request: &Request,
    ntasks: usize,
    empty: impl Fn(usize) -> T + Sync,
    block: impl Fn(usize, u64, u64) -> T + Sync,
    merge: impl Fn(&mut T, &T),
    done: impl Fn(usize, &T, f64) -> bool,
) -> Result<Vec<T>> {
    let cap_blocks = request.rays.div_ceil(BLOCK_RAYS);
    let mut acc: Vec<T> = (0..ntasks).map(&empty).collect();
    let mut active: Vec<usize> = (0..ntasks).collect();
    let mut b0 = 0u64;
    while b0 < cap_blocks && !active.is_empty() {
        let b1 = match request.tolerance {
            None => cap_blocks,
            Some(_) => cap_blocks.min(FIRST_BATCH_BLOCKS.max(2 * b0)),
        };
        let items: Vec<(usize, u64)> = active
            .iter()
            .flat_map(|&t| (b0..b1).map(move |b| (t, b)))
            .collect();
        let results: Vec<T> = control.install(|| {
            items
                .par_iter()
                .with_max_len(1)
                .map(|&(t, b)| {
                    control.check_cancel()?;
                    let n = BLOCK_RAYS.min(request.rays - b * BLOCK_RAYS);
                    Ok(block(t, b, n))
                })
                .collect::<Result<Vec<T>>>()
        })?;
        for (&(t, _), r) in items.iter().zip(&results) {
            merge(&mut acc[t], r);
        }
        b0 = b1;
        if let Some(tol) = request.tolerance {
            active.retain(|&t| !done(t, &acc[t], tol));
        }
    }
    Ok(acc)
}

/// The stacks of `leaf` at every wavelength, their common geometry and the absorption
/// coefficient of their one absorbing medium per wavelength, or an error naming why the
/// path-reuse estimator does not apply (spec 4.2).
pub fn white_geometry(leaf: &Leaf, wavelengths_nm: &[f64]) -> Result<(Stack, Vec<f64>)> {
    if wavelengths_nm.is_empty() {
        return Err(Error::invalid(
            "wavelengths",
            "(none)",
            "at least one wavelength",
        ));
    }
    let stacks: Vec<Stack> = wavelengths_nm
        .iter()
        .map(|&w| leaf.stack(w))
        .collect::<Result<_>>()?;
    let refuse = |why: &str| {
        Error::invalid(
            "estimator",
            "white",
            &format!("analog for this leaf: {why}"),
        )
    };
    let first = &stacks[0];
    let mut a = Vec::with_capacity(stacks.len());
    for s in &stacks {
        if !first.same_geometry(s) {
            return Err(refuse(&format!(
                "the {} model's refractive indices or structure vary over the requested wavelengths",
                leaf.model()
            )));
        }
        a.push(
            s.medium_absorption_per_cm()
                .ok_or_else(|| refuse("its absorbing layers have different coefficients"))?,
        );
    }
    Ok((first.with_absorption(|_, _| 0.0)?, a))
}

/// Reflectance and transmittance at wavelength `j` of a path-reuse tally.
fn white_estimates(t: &WhiteTally, side: Side, j: usize) -> (Estimate, Estimate) {
    (
        t.reflected(side).estimate(j, t.rays),
        t.transmitted(side).estimate(j, t.rays),
    )
}

/// The absorptance `1 - R - T` from weighted estimates over `n` rays. A ray credits
/// either R or T, never both, so the per-ray covariance is `-R T` and
/// `se_A^2 = se_R^2 + se_T^2 - 2 R T / (n - 1)`.
fn absorptance(r: Estimate, tr: Estimate, n: u64) -> Estimate {
    let var = r.se * r.se + tr.se * tr.se - 2.0 * r.value * tr.value / ((n.max(2) - 1) as f64);
    Estimate {
        value: 1.0 - r.value - tr.value,
        se: var.max(0.0).sqrt(),
    }
}

/// Key of the path-reuse streams in place of a wavelength (they serve all of them).
const WHITE_STREAM: u64 = 0x57_4849_5445; // "WHITE"

impl Spectrophotometer {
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
        request.validate()?;
        let (geometry, a) = white_geometry(leaf, &request.wavelengths_nm)?;
        let a_padded = crate::estimator::pad4(&a);
        let nw = a.len() as u64;
        let a_min = if roulette {
            a.iter().copied().fold(f64::INFINITY, f64::min)
        } else {
            0.0
        };
        let tallies = run_tasks(
            control,
            request,
            request.sides.len(),
            |_| WhiteTally::new(a_padded.len()),
            |task, b, n| {
                let side = request.sides[task];
                let mut rng = stream(request.seed, &[side as u64, WHITE_STREAM, b]);
                control.report(n * nw);
                white_block(&geometry, side, n, &mut rng, &a_padded, a_min, |r| {
                    self.sample(side, r)
                })
            },
            |acc, t| acc.merge(t),
            |task, t, tol| {
                let side = request.sides[task];
                (0..a.len()).all(|j| {
                    let (r, tr) = white_estimates(t, side, j);
                    let ab = absorptance(r, tr, t.rays);
                    [r, tr, ab].iter().all(|e| e.se * Z95 < tol)
                })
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

/// Which estimator turns walks into numbers (spec 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Estimator {
    /// One walk per ray and wavelength, absorption by a draw (spec 4.1): the definition.
    #[default]
    Analog,
    /// Spectral path reuse (spec 4.2): one walk per ray for every wavelength; needs
    /// refractive indices constant over the requested wavelengths.
    White,
    /// No walks: the expected values of the walk solved as a linear transport problem
    /// on a grid of direction cosines (`exact.rs`); the standard errors are the
    /// discretisation error estimates.
    Exact,
}

impl Estimator {
    /// `"analog"`, `"white"` or `"exact"`.
    pub fn name(self) -> &'static str {
        match self {
            Estimator::Analog => "analog",
            Estimator::White => "white",
            Estimator::Exact => "exact",
        }
    }
}

/// What to measure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Request {
    /// Sides facing the light, each measured separately.
    pub sides: Vec<Side>,
    /// Wavelengths, nm.
    pub wavelengths_nm: Vec<f64>,
    /// Rays per side and wavelength.
    pub rays: u64,
    /// Seed of every random stream.
    pub seed: u64,
    /// The estimator.
    pub estimator: Estimator,
    /// Russian roulette in the path-reuse estimator (ignored by the analog one).
    pub roulette: bool,
    /// Adaptive precision: stop a value's rays once its 95% half-width `1.96 se` is
    /// below this (for R, T and A alike); `rays` is then the cap. `None`: exactly
    /// `rays` rays.
    pub tolerance: Option<f64>,
    /// Cells of the exact solver's grid in `mu` (`None`: its default); other
    /// estimators ignore it.
    pub grid: Option<usize>,
}

impl Request {
    /// A request with the analog estimator.
    pub fn new(sides: Vec<Side>, wavelengths_nm: Vec<f64>, rays: u64, seed: u64) -> Self {
        Request {
            sides,
            wavelengths_nm,
            rays,
            seed,
            estimator: Estimator::Analog,
            roulette: true,
            tolerance: None,
            grid: None,
        }
    }

    /// Adaptive precision to the 95% half-width `tolerance`, capped by the worst-case
    /// bound of spec 3.1 (`rays_for_tolerance`).
    pub fn with_tolerance(mut self, tolerance: f64) -> Result<Self> {
        self.rays = rays_for_tolerance(tolerance)?;
        self.tolerance = Some(tolerance);
        Ok(self)
    }

    /// The same request with another estimator.
    pub fn with_estimator(mut self, estimator: Estimator) -> Self {
        self.estimator = estimator;
        self
    }

    /// Check the request (the wavelengths are checked against the model's data by the
    /// model).
    pub fn validate(&self) -> Result<()> {
        if self.rays == 0 {
            return Err(Error::invalid("rays", 0, "an integer >= 1"));
        }
        if self.sides.is_empty() {
            return Err(Error::invalid("side", "(none)", "adaxial, abaxial or both"));
        }
        if self.wavelengths_nm.is_empty() {
            return Err(Error::invalid(
                "wavelengths",
                "(none)",
                "at least one wavelength",
            ));
        }
        Ok(())
    }
}

/// Reflectance and transmittance for one side over wavelengths.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SideSpectrum {
    /// The side facing the light.
    pub side: Side,
    /// Wavelengths, nm.
    pub wavelength_nm: Vec<f64>,
    /// Directional-hemispherical reflectance.
    pub reflectance: Vec<f64>,
    /// Its standard error.
    pub reflectance_se: Vec<f64>,
    /// Directional-hemispherical transmittance.
    pub transmittance: Vec<f64>,
    /// Its standard error.
    pub transmittance_se: Vec<f64>,
    /// `1 - reflectance - transmittance`.
    pub absorptance: Vec<f64>,
    /// Its standard error.
    #[serde(skip)]
    pub absorptance_se: Vec<f64>,
    /// Rays behind each value.
    #[serde(skip)]
    pub rays: Vec<u64>,
    /// Walks actually run for this side (the analog estimator walks once per ray and
    /// wavelength; path reuse once per ray for all wavelengths).
    #[serde(skip)]
    pub walks: u64,
    /// Interface visits of those walks.
    #[serde(skip)]
    pub events: u64,
}

impl SideSpectrum {
    pub(crate) fn new(side: Side, wavelength_nm: Vec<f64>) -> Self {
        SideSpectrum {
            side,
            wavelength_nm,
            reflectance: vec![],
            reflectance_se: vec![],
            transmittance: vec![],
            transmittance_se: vec![],
            absorptance: vec![],
            absorptance_se: vec![],
            rays: vec![],
            walks: 0,
            events: 0,
        }
    }

    fn push(&mut self, t: &Tally) {
        let r = Estimate::fraction(t.reflected(self.side), t.rays);
        let tr = Estimate::fraction(t.transmitted(self.side), t.rays);
        let a = Estimate::fraction(t.absorbed, t.rays);
        self.push_values(r, tr, a, t.rays);
        self.walks += t.rays;
        self.events += t.events;
    }

    /// Push weighted estimates of R and T from `n` rays (the absorptance follows).
    pub(crate) fn push_weighted(&mut self, r: Estimate, tr: Estimate, n: u64) {
        self.push_values(r, tr, absorptance(r, tr, n), n);
    }

    fn push_values(&mut self, r: Estimate, tr: Estimate, a: Estimate, rays: u64) {
        self.reflectance.push(r.value);
        self.reflectance_se.push(r.se);
        self.transmittance.push(tr.value);
        self.transmittance_se.push(tr.se);
        self.absorptance.push(a.value);
        self.absorptance_se.push(a.se);
        self.rays.push(rays);
    }
}

/// A measured spectrum: one entry per requested side.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spectrum {
    /// In the order requested.
    pub sides: Vec<SideSpectrum>,
}

impl Spectrum {
    /// Total interface visits (for benchmarks).
    pub fn total_events(&self) -> u64 {
        self.sides.iter().map(|s| s.events).sum()
    }
    /// Total walks run (for benchmarks).
    pub fn total_rays(&self) -> u64 {
        self.sides.iter().map(|s| s.walks).sum()
    }
}

/// The solid angle (sr) of the emitter disk seen from the specimen centre, for
/// documentation: `2 pi (1 - cos(atan(R/D)))`.
pub fn disk_solid_angle_sr() -> f64 {
    2.0 * PI * (1.0 - (DISK_RADIUS_MM / DISK_DISTANCE_MM).atan().cos())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tolerance_one_thousandth_gives_the_papers_million() {
        assert_eq!(rays_for_tolerance(0.001).unwrap(), 960_400);
        assert!(rays_for_tolerance(0.0).is_err());
        assert!(rays_for_tolerance(-1.0).is_err());
        assert!(rays_for_tolerance(f64::NAN).is_err());
    }

    #[test]
    fn incidence_outside_zero_to_ninety_is_an_error() {
        assert!(Spectrophotometer::new(Source::Disk, 90.0).is_err());
        assert!(Spectrophotometer::new(Source::Disk, -1.0).is_err());
        assert!(Spectrophotometer::new(Source::Disk, 89.0).is_ok());
    }

    #[test]
    fn disk_directions_spread_about_fifteen_degrees_around_the_nominal() {
        let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
        let mut rng = stream(3, &[]);
        let nominal = sp.nominal_direction();
        let mut max_angle: f64 = 0.0;
        let mut mean = Vec3::default();
        let n = 100_000;
        for _ in 0..n {
            let d = sp.sample(Side::Adaxial, &mut rng);
            assert!(d.z < 0.0);
            max_angle = max_angle.max(d.dot(nominal).min(1.0).acos().to_degrees());
            mean = mean + d;
        }
        // atan(8/30) = 14.9 degrees, plus up to atan(4.47/30) from the specimen.
        assert!(max_angle > 12.0 && max_angle < 25.0, "{max_angle}");
        let m = (mean * (1.0 / n as f64)).normalized();
        assert!(m.dot(nominal).acos().to_degrees() < 0.5);
    }

    #[test]
    fn grazing_disk_only_sends_rays_from_above() {
        let sp = Spectrophotometer::new(Source::Disk, 89.0).unwrap();
        let mut rng = stream(4, &[]);
        for _ in 0..10_000 {
            assert!(sp.sample(Side::Adaxial, &mut rng).z < 0.0);
            assert!(sp.sample(Side::Abaxial, &mut rng).z > 0.0);
        }
    }
}
