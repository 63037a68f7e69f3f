//! One policy for both front ends: what a spectrophotometer run may ask for, the
//! defaults it gets, the combinations it refuses, and the record of what ran (the
//! result's `instrument` object, [`Provenance`]). The command line and the Python
//! package both build a [`MeasureOptions`] from their arguments and call
//! [`MeasureOptions::resolve`]; neither decides anything on its own.
//!
//! Defaults: the adaxial side, the model's wavelength grid, the paper's disk emitter
//! at 8 degrees, the path-reuse estimator where it applies (models whose refractive
//! indices do not vary with wavelength) and the analog one elsewhere, adaptive
//! precision to +-0.001 at 95% unless a ray count is given, seed 0. Refused: a grid
//! without the exact solver; rays or a tolerance with it (it shoots no rays); turning
//! off roulette outside the path-reuse estimator (nothing to turn off); path reuse
//! where the indices vary.

pub use crate::control::{check_threads, MAX_THREADS};
use crate::error::{Error, Result};
use crate::estimator::white_geometry;
use crate::measurement::{check_rays, check_wavelength_count, Estimator, Request};
use crate::models::Leaf;
use crate::source::{Side, Source};
use crate::spectrophotometer::Spectrophotometer;
use serde::Serialize;

/// The default tolerance: the paper's precision, +-0.001 at 95% (spec 3.1).
pub const DEFAULT_TOLERANCE: f64 = 0.001;

/// The default angle of incidence, degrees (the paper's).
pub const DEFAULT_INCIDENCE_DEG: f64 = 8.0;

impl std::str::FromStr for Estimator {
    type Err = Error;
    fn from_str(s: &str) -> Result<Estimator> {
        match s {
            "analog" => Ok(Estimator::Analog),
            "white" => Ok(Estimator::White),
            "exact" => Ok(Estimator::Exact),
            other => Err(Error::invalid(
                "estimator",
                crate::error::quoted(other),
                "analog, white or exact",
            )),
        }
    }
}

/// Parse wavelengths in nm: `START:END:STEP` (END included) or a comma-separated list.
/// The count of a range is computed before anything is built, so an absurd step is
/// refused, never allocated.
pub fn parse_wavelengths(text: &str) -> Result<Vec<f64>> {
    let bad = |why: &str| Error::invalid("wavelengths", crate::error::quoted(text), why);
    let num = |part: &str, what: &str| -> Result<f64> {
        part.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| bad(&format!("{what} must be a finite number of nm")))
    };
    let out = if text.contains(':') {
        let parts: Vec<&str> = text.split(':').collect();
        if parts.len() != 3 {
            return Err(bad(
                "START:END:STEP in nm, END included, or a list 450,550,680",
            ));
        }
        let (start, end, step) = (
            num(parts[0], "START")?,
            num(parts[1], "END")?,
            num(parts[2], "STEP")?,
        );
        if step <= 0.0 {
            return Err(bad("STEP > 0"));
        }
        if end < start {
            return Err(bad("END >= START"));
        }
        let count = ((end - start) / step + 1e-9).floor() + 1.0;
        if count.is_nan() || count > crate::measurement::MAX_WAVELENGTHS as f64 {
            return Err(bad("at most 100000 wavelengths"));
        }
        (0..count as usize)
            .map(|i| start + step * i as f64)
            .collect()
    } else {
        text.split(',')
            .map(|p| num(p, "every wavelength"))
            .collect::<Result<Vec<f64>>>()?
    };
    check_wavelength_count(out.len())?;
    Ok(out)
}

/// What a spectrophotometer result records about how it was made: the `instrument`
/// object of `phyllo spectrum --format json` and of `phyllo.Spectrum.instrument`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    /// `"spectrophotometer"`.
    pub name: &'static str,
    /// `"disk"` or `"collimated"`.
    pub source: &'static str,
    /// Nominal angle of incidence, degrees.
    pub incidence_deg: f64,
    /// Rays per value (the cap with a tolerance; 0 for the exact solver).
    pub rays: u64,
    /// The tolerance the rays came from (`None` when they were given, or exact).
    pub tolerance: Option<f64>,
    /// The seed.
    pub seed: u64,
    /// `"analog"`, `"white"` or `"exact"`.
    pub estimator: &'static str,
    /// Whether Russian roulette played (only ever with path reuse).
    pub roulette: bool,
    /// The exact solver's grid.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grid: Option<usize>,
    /// Whether the values come from a stored path set (`phyllo.walk`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path_set: Option<bool>,
}

/// The arguments of a spectrophotometer run as a front end received them; `None`
/// where the user said nothing.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MeasureOptions {
    /// Sides facing the light (default adaxial).
    pub sides: Option<Vec<Side>>,
    /// Wavelengths, nm (default the model's grid).
    pub wavelengths_nm: Option<Vec<f64>>,
    /// Nominal angle of incidence, degrees (default 8).
    pub incidence_deg: Option<f64>,
    /// The source (default the disk emitter).
    pub source: Option<Source>,
    /// Exactly this many rays per value.
    pub rays: Option<u64>,
    /// Adaptive precision (default 0.001 unless `rays` is given).
    pub tolerance: Option<f64>,
    /// Seed (default 0).
    pub seed: Option<u64>,
    /// Estimator (default: path reuse where it applies, else analog).
    pub estimator: Option<Estimator>,
    /// Russian roulette in path reuse (default on; `Some(false)` only with path reuse).
    pub roulette: Option<bool>,
    /// The exact solver's grid (only with the exact solver).
    pub grid: Option<usize>,
}

/// A resolved run: the instrument, the request, and the record of both.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// The spectrophotometer.
    pub instrument: Spectrophotometer,
    /// What it measures.
    pub request: Request,
    /// How, as the result records it.
    pub provenance: Provenance,
}

impl MeasureOptions {
    /// The defaults, the refusals and the bounds of a run of `leaf` (see the module
    /// documentation): every bad value or combination is refused here, before any
    /// work, with one line naming the field.
    pub fn resolve(&self, leaf: &Leaf) -> Result<Measurement> {
        let estimator = self.estimator.unwrap_or(if leaf.indices_constant() {
            Estimator::White
        } else {
            Estimator::Analog
        });
        let exact = estimator == Estimator::Exact;
        let white = estimator == Estimator::White;
        if self.grid.is_some() && !exact {
            return Err(Error::invalid(
                "grid",
                self.grid.unwrap_or_default(),
                "only with the exact estimator",
            ));
        }
        if exact && self.rays.is_some() {
            return Err(Error::invalid(
                "rays",
                self.rays.unwrap_or_default(),
                "none with the exact estimator (it shoots no rays; its precision is set by the grid)",
            ));
        }
        if exact && self.tolerance.is_some() {
            return Err(Error::invalid_number(
                "tolerance",
                self.tolerance.unwrap_or_default(),
                "none with the exact estimator (it shoots no rays; its precision is set by the grid)",
            ));
        }
        if self.rays.is_some() && self.tolerance.is_some() {
            return Err(Error::invalid(
                "tolerance",
                crate::error::number(self.tolerance.unwrap_or_default()),
                "none with a ray count (rays gives exactly that many rays per value)",
            ));
        }
        if self.roulette == Some(false) && !white {
            return Err(Error::invalid(
                "roulette",
                "off",
                &format!(
                    "on with the {} estimator (only the white estimator plays Russian roulette)",
                    estimator.name()
                ),
            ));
        }
        let source = self.source.unwrap_or(Source::Disk);
        let incidence_deg = self.incidence_deg.unwrap_or(DEFAULT_INCIDENCE_DEG);
        let instrument = Spectrophotometer::new(source, incidence_deg)?;
        let sides = self.sides.clone().unwrap_or_else(|| vec![Side::Adaxial]);
        let wavelengths_nm = match &self.wavelengths_nm {
            Some(w) => w.clone(),
            None => leaf.default_wavelengths_nm(),
        };
        let seed = self.seed.unwrap_or(0);
        let mut request = Request::new(sides, wavelengths_nm, 1, seed).with_estimator(estimator);
        request.roulette = self.roulette.unwrap_or(true);
        request.grid = self.grid;
        if !exact {
            request = match self.rays {
                Some(n) => Request {
                    rays: check_rays("rays", n)?,
                    ..request
                },
                None => request.with_tolerance(self.tolerance.unwrap_or(DEFAULT_TOLERANCE))?,
            };
        }
        request.validate()?;
        if let Some(g) = request.grid {
            crate::exact::check_grid(g)?;
        }
        // Every wavelength against the model's data, before any work.
        for &w in &request.wavelengths_nm {
            leaf.stack(w)?;
        }
        if white {
            white_geometry(leaf, &request.wavelengths_nm)?;
        }
        let provenance = Provenance {
            name: "spectrophotometer",
            source: source.name(),
            incidence_deg,
            rays: if exact { 0 } else { request.rays },
            tolerance: if exact { None } else { request.tolerance },
            seed,
            estimator: estimator.name(),
            roulette: white && request.roulette,
            grid: exact.then(|| request.grid.unwrap_or_else(|| leaf.exact_settings().grid)),
            path_set: None,
        };
        Ok(Measurement {
            instrument,
            request,
            provenance,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::preset;

    #[test]
    fn defaults_follow_the_model() {
        let soy = preset("soybean-1997").unwrap();
        let m = MeasureOptions::default().resolve(&soy).unwrap();
        assert_eq!(m.request.estimator, Estimator::White);
        assert_eq!(m.request.rays, 960_400);
        assert_eq!(m.provenance.tolerance, Some(0.001));
        let abmb = preset("soybean-0219").unwrap();
        let m = MeasureOptions::default().resolve(&abmb).unwrap();
        assert_eq!(m.request.estimator, Estimator::Analog);
        assert_eq!(m.request.wavelengths_nm.len(), 421);
    }

    #[test]
    fn options_that_would_do_nothing_are_refused() {
        let soy = preset("soybean-1997").unwrap();
        let exact = Some(Estimator::Exact);
        for (o, field) in [
            (
                MeasureOptions {
                    grid: Some(16),
                    ..Default::default()
                },
                "grid",
            ),
            (
                MeasureOptions {
                    estimator: exact,
                    rays: Some(10),
                    ..Default::default()
                },
                "rays",
            ),
            (
                MeasureOptions {
                    estimator: exact,
                    tolerance: Some(0.01),
                    ..Default::default()
                },
                "tolerance",
            ),
            (
                MeasureOptions {
                    estimator: Some(Estimator::Analog),
                    roulette: Some(false),
                    ..Default::default()
                },
                "roulette",
            ),
            (
                MeasureOptions {
                    estimator: exact,
                    roulette: Some(false),
                    ..Default::default()
                },
                "roulette",
            ),
            (
                MeasureOptions {
                    rays: Some(10),
                    tolerance: Some(0.01),
                    ..Default::default()
                },
                "tolerance",
            ),
            (
                MeasureOptions {
                    tolerance: Some(1e-9),
                    ..Default::default()
                },
                "tolerance",
            ),
            (
                MeasureOptions {
                    rays: Some(u64::MAX),
                    ..Default::default()
                },
                "rays",
            ),
            (
                MeasureOptions {
                    rays: Some(0),
                    ..Default::default()
                },
                "rays",
            ),
        ] {
            let e = o.resolve(&soy).unwrap_err().to_string();
            assert!(e.contains(field) && !e.contains('\n'), "{field}: {e}");
        }
        let abmb = preset("soybean-0219").unwrap();
        let e = MeasureOptions {
            estimator: Some(Estimator::White),
            ..Default::default()
        }
        .resolve(&abmb)
        .unwrap_err();
        assert!(e.to_string().contains("estimator"), "{e}");
    }

    #[test]
    fn wavelength_ranges_are_counted_before_they_are_built() {
        assert_eq!(
            parse_wavelengths("400:700:100").unwrap(),
            vec![400.0, 500.0, 600.0, 700.0]
        );
        assert_eq!(parse_wavelengths("450, 550").unwrap(), vec![450.0, 550.0]);
        for bad in [
            "400:700:1e-300",
            "400:700:0",
            "700:400:5",
            "400:700",
            "a,b",
            "",
            "400:inf:5",
            "1:1e12:1",
        ] {
            let e = parse_wavelengths(bad).unwrap_err().to_string();
            assert!(e.starts_with("invalid wavelengths"), "{bad}: {e}");
        }
        assert!(check_threads(0).is_err() && check_threads(99_999_999_999).is_err());
        assert_eq!(check_threads(4).unwrap(), 4);
    }
}
