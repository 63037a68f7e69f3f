//! What every instrument shares: the request (sides, wavelengths, rays, seed,
//! estimator), the spectrum it returns, and the precision rule of spec 3.1.
//!
//! A value's standard error is that of spec 4.3; the 95% half-width of a fraction is
//! `1.96 se`, and `N = ceil(1.96^2 / (4 tolerance^2))` rays bound it by `tolerance`
//! for every fraction (960,400 for 0.001, the paper's 10^6).

use crate::error::{check_range, Error, Result};
use crate::estimator::{Estimate, Tally};
use crate::schedule::{Plan, BLOCK_RAYS};
use crate::source::Side;
use serde::{Deserialize, Serialize};

/// The number of rays that bounds the 95% half-width of any fraction by `tolerance`
/// (spec 3.1): `N = ceil(1.96^2 / (4 tolerance^2))`; 960,400 for 0.001.
pub fn rays_for_tolerance(tolerance: f64) -> Result<u64> {
    check_range("tolerance", tolerance, 0.0, false, 0.5, true)?;
    Ok((1.96f64 * 1.96 / (4.0 * tolerance * tolerance)).ceil() as u64)
}

/// The normal quantile of a two-sided 95% interval.
pub const Z95: f64 = 1.96;

/// The absorptance `1 - R - T` from weighted estimates over `n` rays. A ray credits
/// either R or T, never both, so the per-ray covariance is `-R T` and
/// `se_A^2 = se_R^2 + se_T^2 - 2 R T / (n - 1)`.
pub(crate) fn absorptance(r: Estimate, tr: Estimate, n: u64) -> Estimate {
    let var = r.se * r.se + tr.se * tr.se - 2.0 * r.value * tr.value / ((n.max(2) - 1) as f64);
    Estimate {
        value: 1.0 - r.value - tr.value,
        se: var.max(0.0).sqrt(),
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
    /// on a grid of direction cosines (`crate::exact`); the standard errors are the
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

    /// The scheduler's plan for `tasks` tasks of this request's rays (adaptive with a
    /// tolerance); `progress_per_ray` progress units per ray.
    pub fn plan(&self, tasks: usize, progress_per_ray: u64) -> Plan {
        Plan {
            tasks,
            rays: self.rays,
            block_rays: BLOCK_RAYS,
            adaptive: self.tolerance.is_some(),
            progress_per_ray,
        }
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

    pub(crate) fn push(&mut self, t: &Tally) {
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
