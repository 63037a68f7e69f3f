//! The spectrophotometer (spec 3.1) from Python: argument checks with the core's
//! messages, then one core `measure` call through [`run_detached`].

use crate::convert::to_python;
use crate::detach::run_detached;
use crate::error::{to_py, PyPhylloError};
use crate::leaf::PyLeaf;
use numpy::{PyArray1, PyReadonlyArray1};
use phyllo_core::spectrophotometer::rays_for_tolerance as core_rays_for_tolerance;
use phyllo_core::{Error, Request, Side, Source, Spectrophotometer};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyInt, PyList};
use serde::Serialize;

/// The `instrument` object of a result, as `phyllo spectrum --format json` writes it.
#[derive(Serialize)]
struct Instrument {
    name: &'static str,
    source: &'static str,
    incidence_deg: f64,
    rays: u64,
    /// The tolerance the rays came from; `None` when the rays were given.
    tolerance: Option<f64>,
    seed: u64,
    estimator: &'static str,
}

fn parse_sides(side: &str) -> phyllo_core::Result<Vec<Side>> {
    match side {
        "adaxial" => Ok(vec![Side::Adaxial]),
        "abaxial" => Ok(vec![Side::Abaxial]),
        "both" => Ok(vec![Side::Adaxial, Side::Abaxial]),
        other => Err(Error::invalid(
            "side",
            format!("{other:?}"),
            "adaxial, abaxial or both",
        )),
    }
}

fn parse_source(source: &str) -> phyllo_core::Result<Source> {
    match source {
        "disk" => Ok(Source::Disk),
        "collimated" => Ok(Source::Collimated),
        other => Err(Error::invalid(
            "source",
            format!("{other:?}"),
            "disk or collimated",
        )),
    }
}

/// Wavelengths from a number, a sequence or a 1-D array.
fn parse_wavelengths(v: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    if v.is_instance_of::<PyFloat>() || v.is_instance_of::<PyInt>() {
        return Ok(vec![v.extract::<f64>()?]);
    }
    if let Ok(a) = v.extract::<PyReadonlyArray1<'_, f64>>() {
        return Ok(a.as_array().to_vec());
    }
    if let Ok(w) = v.extract::<Vec<f64>>() {
        return Ok(w);
    }
    // Other scalars: numpy's float32, 0-d arrays, anything with `__float__`.
    v.extract::<f64>().map(|w| vec![w]).map_err(|_| {
        to_py(Error::invalid(
            "wavelengths_nm",
            v.repr().map(|r| r.to_string()).unwrap_or_default(),
            "a number or a 1-D sequence of numbers, nm",
        ))
    })
}

fn positive(field: &str, v: i64) -> phyllo_core::Result<u64> {
    if v >= 1 {
        Ok(v as u64)
    } else {
        Err(Error::invalid(field, v, "an integer >= 1"))
    }
}

/// The number of rays that bounds the 95% half-width of any fraction by `tolerance`
/// (spec 3.1): `ceil(1.96^2 / (4 tolerance^2))`, 960,400 for 0.001.
#[pyfunction]
pub fn rays_for_tolerance(tolerance: f64) -> PyResult<u64> {
    Ok(core_rays_for_tolerance(tolerance).map_err(PyPhylloError::from)?)
}

/// Measure reflectance and transmittance with the virtual spectrophotometer; the
/// result is a dict `{"leaf", "instrument", "results"}` with numpy arrays in
/// `results` (`phyllo.spectrum` wraps it in a `Spectrum`).
#[pyfunction]
#[pyo3(signature = (
    leaf, side = "adaxial", wavelengths_nm = None, incidence_deg = 8.0, source = "disk",
    rays = None, tolerance = 0.001, seed = 0, threads = None
))]
#[allow(clippy::too_many_arguments)]
pub fn measure_spectrum<'py>(
    py: Python<'py>,
    leaf: &PyLeaf,
    side: &str,
    wavelengths_nm: Option<&Bound<'py, PyAny>>,
    incidence_deg: f64,
    source: &str,
    rays: Option<i64>,
    tolerance: f64,
    seed: i128,
    threads: Option<i64>,
) -> PyResult<Bound<'py, PyDict>> {
    let sides = parse_sides(side).map_err(to_py)?;
    let instrument = Spectrophotometer::new(parse_source(source).map_err(to_py)?, incidence_deg)
        .map_err(to_py)?;
    // As the CLI: the tolerance only counts (and is only checked) without `rays`.
    let (rays, tolerance) = match rays {
        Some(n) => (positive("rays", n).map_err(to_py)?, None),
        None => (
            core_rays_for_tolerance(tolerance).map_err(to_py)?,
            Some(tolerance),
        ),
    };
    let seed = u64::try_from(seed).map_err(|_| {
        to_py(Error::invalid(
            "seed",
            seed,
            "an integer from 0 to 2^64 - 1",
        ))
    })?;
    let threads = threads
        .map(|t| positive("threads", t).map(|t| t as usize))
        .transpose()
        .map_err(to_py)?;
    let wavelengths_nm = match wavelengths_nm {
        None => leaf.inner.default_wavelengths_nm(),
        Some(v) if v.is_none() => leaf.inner.default_wavelengths_nm(),
        Some(v) => parse_wavelengths(v)?,
    };
    let request = Request::new(sides, wavelengths_nm, rays, seed);
    let core_leaf = &leaf.inner;
    let spectrum = run_detached(py, threads, |control| {
        instrument.measure(core_leaf, &request, control)
    })?;

    let out = PyDict::new(py);
    out.set_item("leaf", to_python(py, core_leaf)?)?;
    out.set_item(
        "instrument",
        to_python(
            py,
            &Instrument {
                name: "spectrophotometer",
                source: instrument.source.name(),
                incidence_deg: instrument.incidence_deg,
                rays,
                tolerance,
                seed,
                estimator: "analog",
            },
        )?,
    )?;
    let results = PyList::empty(py);
    for s in spectrum.sides {
        let d = PyDict::new(py);
        d.set_item("side", s.side.name())?;
        d.set_item("wavelength_nm", PyArray1::from_vec(py, s.wavelength_nm))?;
        d.set_item("reflectance", PyArray1::from_vec(py, s.reflectance))?;
        d.set_item("reflectance_se", PyArray1::from_vec(py, s.reflectance_se))?;
        d.set_item("transmittance", PyArray1::from_vec(py, s.transmittance))?;
        d.set_item(
            "transmittance_se",
            PyArray1::from_vec(py, s.transmittance_se),
        )?;
        d.set_item("absorptance", PyArray1::from_vec(py, s.absorptance))?;
        d.set_item("absorptance_se", PyArray1::from_vec(py, s.absorptance_se))?;
        results.append(d)?;
    }
    out.set_item("results", results)?;
    Ok(out)
}
