//! What every instrument shares: the request (sides, wavelengths, rays, seed,
//! estimator), the spectrum it returns, and the precision rule of spec 3.1.
//!
//! A value's standard error is that of spec 4.3; the 95% half-width of a fraction is
//! `1.96 se`, and `N = ceil(1.96^2 / (4 tolerance^2))` rays bound it by `tolerance`
//! for every fraction (960,400 for 0.001, the paper's 10^6).

use crate::error::{Error, Result};
use crate::estimator::{Estimate, Tally};
use crate::schedule::{Plan, BLOCK_RAYS};
use crate::source::Side;
use serde::{Deserialize, Serialize};

/// The most rays one value may ask for (per side and wavelength): at about 3e7 rays
/// per second on two cores, some ten hours.
pub const MAX_RAYS: u64 = 1_000_000_000_000;

/// The most rays one request may ask for, all values together.
pub const MAX_TOTAL_RAYS: u64 = 10_000_000_000_000;

/// The most wavelengths one request may ask for.
pub const MAX_WAVELENGTHS: usize = 100_000;

/// The smallest tolerance: the one that needs [`MAX_RAYS`] rays,
/// `1.96 / (2 sqrt(MAX_RAYS))`, rounded up.
pub const MIN_TOLERANCE: f64 = 1e-6;

/// The number of rays that bounds the 95% half-width of any fraction by `tolerance`
/// (spec 3.1): `N = ceil(1.96^2 / (4 tolerance^2))`; 960,400 for 0.001. Tolerances from
/// [`MIN_TOLERANCE`] to 0.5.
pub fn rays_for_tolerance(tolerance: f64) -> Result<u64> {
    if !(tolerance.is_finite() && (MIN_TOLERANCE..=0.5).contains(&tolerance)) {
        return Err(Error::invalid_number(
            "tolerance",
            tolerance,
            "a number from 1e-6 to 0.5 (a 95% half-width; smaller ones would need more \
             than 10^12 rays per value)",
        ));
    }
    Ok((Z95 * Z95 / (4.0 * tolerance * tolerance)).ceil() as u64)
}

/// Check a ray count: from 1 to [`MAX_RAYS`].
pub fn check_rays(field: &str, rays: u64) -> Result<u64> {
    if (1..=MAX_RAYS).contains(&rays) {
        Ok(rays)
    } else {
        Err(Error::invalid(
            field,
            rays,
            "an integer from 1 to 10^12 (per side and wavelength)",
        ))
    }
}

/// The normal quantile of a two-sided 95% interval.
pub const Z95: f64 = 1.96;

/// The absorptance `1 - R - T` from weighted estimates over `n` rays. A ray credits
/// either R or T, never both, so the per-ray covariance is `-R T` and
/// `se_A^2 = se_R^2 + se_T^2 - 2 R T / (n - 1)`. Where nothing absorbs, the weighted
/// sums of R and T can add up to a rounding above 1; `A` is then 0, not `-1e-17`.
pub(crate) fn absorptance(r: Estimate, tr: Estimate, n: u64) -> Estimate {
    let var = r.se * r.se + tr.se * tr.se - 2.0 * r.value * tr.value / ((n.max(2) - 1) as f64);
    let a = 1.0 - r.value - tr.value;
    Estimate {
        value: if a < 0.0 && a > -1e-12 { 0.0 } else { a },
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
    /// on a grid of direction cosines ([`crate::exact`]); the standard errors are the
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
    ///
    /// This is where the work a request may ask for is bounded: at most [`MAX_RAYS`]
    /// rays per value, [`MAX_WAVELENGTHS`] wavelengths and [`MAX_TOTAL_RAYS`] rays in
    /// all, a tolerance from [`MIN_TOLERANCE`] (the exact solver checks its grid,
    /// [`crate::exact::check_grid`]). Memory never grows with the ray count.
    pub fn validate(&self) -> Result<()> {
        check_rays("rays", self.rays)?;
        if let Some(t) = self.tolerance {
            rays_for_tolerance(t)?;
        }
        if self.sides.is_empty() {
            return Err(Error::invalid("side", "(none)", "adaxial, abaxial or both"));
        }
        check_wavelength_count(self.wavelengths_nm.len())?;
        if let Some(w) = self.wavelengths_nm.iter().find(|w| !w.is_finite()) {
            return Err(Error::invalid_number(
                "wavelengths",
                *w,
                "finite wavelengths, nm",
            ));
        }
        let values = (self.sides.len() * self.wavelengths_nm.len()) as u64;
        if self.estimator != Estimator::Exact && self.rays.saturating_mul(values) > MAX_TOTAL_RAYS {
            return Err(Error::invalid(
                "rays",
                self.rays,
                &format!(
                    "at most 10^13 rays in all: {values} values (sides x wavelengths) x {} rays",
                    self.rays
                ),
            ));
        }
        Ok(())
    }
}

/// Check a number of wavelengths: from 1 to [`MAX_WAVELENGTHS`].
pub fn check_wavelength_count(n: usize) -> Result<usize> {
    if n == 0 {
        return Err(Error::invalid(
            "wavelengths",
            "(none)",
            "at least one wavelength",
        ));
    }
    if n > MAX_WAVELENGTHS {
        return Err(Error::invalid(
            "wavelengths",
            format!("{n} wavelengths"),
            "at most 100000 wavelengths",
        ));
    }
    Ok(n)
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

    /// An error unless every value and standard error is finite: a non-finite number
    /// in a result is a defect of the core, never an answer.
    pub fn check_finite(&self) -> Result<()> {
        for s in &self.sides {
            for (name, v) in [
                ("reflectance", &s.reflectance),
                ("reflectance_se", &s.reflectance_se),
                ("transmittance", &s.transmittance),
                ("transmittance_se", &s.transmittance_se),
                ("absorptance", &s.absorptance),
            ] {
                if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                    return Err(Error::Internal(format!(
                        "{name} {} at {} nm, {} side; please report this leaf and request",
                        v[i],
                        crate::error::number(s.wavelength_nm[i]),
                        s.side.name()
                    )));
                }
            }
        }
        Ok(())
    }

    /// The spectrum as CSV: a header and one row per side and wavelength, `side,
    /// wavelength_nm, reflectance, reflectance_se, transmittance, transmittance_se,
    /// absorptance, absorptance_se` (numbers in their shortest round-trip form).
    pub fn to_csv(&self) -> String {
        let mut out = String::from(CSV_HEADER);
        out.push('\n');
        for r in &self.sides {
            for i in 0..r.wavelength_nm.len() {
                out.push_str(&format!(
                    "{},{},{},{},{},{},{},{}\n",
                    r.side.name(),
                    r.wavelength_nm[i],
                    r.reflectance[i],
                    r.reflectance_se[i],
                    r.transmittance[i],
                    r.transmittance_se[i],
                    r.absorptance[i],
                    r.absorptance_se[i]
                ));
            }
        }
        out
    }

    /// The spectrum as the JSON object `{"leaf", "instrument", "results"}`, with
    /// `results` one object per side (`side`, `wavelength_nm`, `reflectance`,
    /// `reflectance_se`, `transmittance`, `transmittance_se`, `absorptance`,
    /// `absorptance_se`, `rays`).
    pub fn to_json(
        &self,
        leaf: &serde_json::Value,
        instrument: &impl Serialize,
    ) -> serde_json::Value {
        let results: Vec<serde_json::Value> = self
            .sides
            .iter()
            .map(|r| {
                serde_json::json!({
                    "side": r.side.name(),
                    "wavelength_nm": r.wavelength_nm,
                    "reflectance": r.reflectance,
                    "reflectance_se": r.reflectance_se,
                    "transmittance": r.transmittance,
                    "transmittance_se": r.transmittance_se,
                    "absorptance": r.absorptance,
                    "absorptance_se": r.absorptance_se,
                    "rays": r.rays,
                })
            })
            .collect();
        serde_json::json!({
            "leaf": leaf,
            "instrument": serde_json::to_value(instrument).expect("serialisable"),
            "results": results,
        })
    }
}

/// A JSON result as `phyllo spectrum --format json` prints it: indented, with a final
/// newline.
pub fn pretty(value: &serde_json::Value) -> String {
    serde_json::to_string_pretty(value).expect("a JSON value serialises") + "\n"
}

/// The header of [`Spectrum::to_csv`].
pub const CSV_HEADER: &str = "side,wavelength_nm,reflectance,reflectance_se,transmittance,\
transmittance_se,absorptance,absorptance_se";
