//! The spectrophotometer (spec 3.1) from Python: argument checks with the core's
//! messages, then one core `measure` call through [`run_detached`].

use crate::convert::to_python;
use crate::detach::run_detached;
use crate::error::{to_py, PyPhylloError};
use crate::leaf::PyLeaf;
use numpy::{PyArray1, PyReadonlyArray1};
use phyllo_core::estimator::white_geometry;
use phyllo_core::measurement::rays_for_tolerance as core_rays_for_tolerance;
use phyllo_core::pathset::PathSet;
use phyllo_core::{Error, Estimator, Request, Side, Source, Spectrophotometer};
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
    roulette: bool,
    /// The exact solver's grid (only with `estimator="exact"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    grid: Option<usize>,
}

fn parse_estimator(name: Option<&str>, leaf: &phyllo_core::Leaf) -> phyllo_core::Result<Estimator> {
    match name {
        None if leaf.indices_constant() => Ok(Estimator::White),
        None => Ok(Estimator::Analog),
        Some("analog") => Ok(Estimator::Analog),
        Some("white") => Ok(Estimator::White),
        Some("exact") => Ok(Estimator::Exact),
        Some(other) => Err(Error::invalid(
            "estimator",
            format!("{other:?}"),
            "analog, white or exact",
        )),
    }
}

pub(crate) fn parse_seed(seed: i128) -> phyllo_core::Result<u64> {
    u64::try_from(seed).map_err(|_| Error::invalid("seed", seed, "an integer from 0 to 2^64 - 1"))
}

pub(crate) fn parse_threads(threads: Option<i64>) -> phyllo_core::Result<Option<usize>> {
    threads
        .map(|t| positive("threads", t).map(|t| t as usize))
        .transpose()
}

fn wavelengths_or_default(
    leaf: &PyLeaf,
    wavelengths_nm: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<f64>> {
    match wavelengths_nm {
        Some(v) if !v.is_none() => parse_wavelengths(v),
        _ => Ok(leaf.inner.default_wavelengths_nm()),
    }
}

/// The results list of a spectrum as dicts of numpy arrays.
fn results<'py>(py: Python<'py>, spectrum: phyllo_core::Spectrum) -> PyResult<Bound<'py, PyList>> {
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
        d.set_item("rays", PyArray1::from_vec(py, s.rays))?;
        results.append(d)?;
    }
    Ok(results)
}

pub(crate) fn parse_sides(side: &str) -> phyllo_core::Result<Vec<Side>> {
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

pub(crate) fn parse_source(source: &str) -> phyllo_core::Result<Source> {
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

pub(crate) fn positive(field: &str, v: i64) -> phyllo_core::Result<u64> {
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
    rays = None, tolerance = 0.001, seed = 0, threads = None, estimator = None,
    roulette = true, grid = None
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
    estimator: Option<&str>,
    roulette: bool,
    grid: Option<i64>,
) -> PyResult<Bound<'py, PyDict>> {
    let sides = parse_sides(side).map_err(to_py)?;
    let estimator = parse_estimator(estimator, &leaf.inner).map_err(to_py)?;
    let exact = estimator == Estimator::Exact;
    // As the CLI: a grid only for the exact solver, which shoots no rays.
    let grid = match grid {
        None => None,
        Some(_) if !exact => {
            return Err(to_py(Error::invalid(
                "grid",
                format!("{grid:?}"),
                "None unless estimator=\"exact\"",
            )))
        }
        Some(g) => Some(
            phyllo_core::exact::check_grid(usize::try_from(g).unwrap_or(0)).map_err(|_| {
                to_py(Error::invalid(
                    "grid",
                    g,
                    &format!("a multiple of 4 from 8 to {}", phyllo_core::exact::MAX_GRID),
                ))
            })?,
        ),
    };
    if exact && rays.is_some() {
        return Err(to_py(Error::invalid(
            "rays",
            format!("{rays:?}"),
            "None with estimator=\"exact\" (it shoots no rays; its precision is set by grid)",
        )));
    }
    let instrument = Spectrophotometer::new(parse_source(source).map_err(to_py)?, incidence_deg)
        .map_err(to_py)?;
    let seed = parse_seed(seed).map_err(to_py)?;
    let threads = parse_threads(threads).map_err(to_py)?;
    let wavelengths_nm = wavelengths_or_default(leaf, wavelengths_nm)?;
    let mut request = Request::new(sides, wavelengths_nm, 1, seed).with_estimator(estimator);
    request.roulette = roulette;
    request.grid = grid;
    // As the CLI: given rays are exact; otherwise the tolerance drives adaptive
    // precision (and is only checked then).
    let request = match rays {
        Some(n) => Request {
            rays: positive("rays", n).map_err(to_py)?,
            ..request
        },
        None if exact => request,
        None => request.with_tolerance(tolerance).map_err(to_py)?,
    };
    if estimator == Estimator::White {
        white_geometry(&leaf.inner, &request.wavelengths_nm).map_err(to_py)?;
    }
    let (rays, tolerance) = if exact {
        (0, None)
    } else {
        (request.rays, request.tolerance)
    };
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
                estimator: estimator.name(),
                roulette: estimator == Estimator::White && request.roulette,
                grid: exact.then(|| {
                    request
                        .grid
                        .unwrap_or_else(|| core_leaf.exact_settings().grid)
                }),
            },
        )?,
    )?;
    let results = results(py, spectrum)?;
    out.set_item("results", results)?;
    Ok(out)
}

/// A reusable set of walks (spec 4.2): `phyllo.walk` shoots once; `spectrum` evaluates
/// any wavelengths and any pigment contents of the same leaf geometry without new
/// walks. Memory: a histogram of path lengths, 63 KB per side, whatever the rays.
#[pyclass(name = "PathSet", module = "phyllo", frozen)]
pub struct PyPathSet {
    inner: PathSet,
    rays: u64,
}

#[pymethods]
impl PyPathSet {
    /// The walked leaf.
    #[getter]
    fn leaf(&self) -> PyLeaf {
        PyLeaf {
            inner: self.inner.leaf.clone(),
        }
    }

    /// Rays walked per side.
    #[getter]
    fn rays(&self) -> u64 {
        self.rays
    }

    /// The sides walked.
    #[getter]
    fn sides(&self) -> Vec<&'static str> {
        self.inner.sides.iter().map(|s| s.side.name()).collect()
    }

    /// Reflectance and transmittance of `leaf` (default: the walked leaf; otherwise
    /// one that differs only in its absorption, e.g. pigment contents) at
    /// `wavelengths_nm` (default the model's grid), as a dict like `measure_spectrum`.
    #[pyo3(signature = (leaf = None, wavelengths_nm = None))]
    fn spectrum<'py>(
        &self,
        py: Python<'py>,
        leaf: Option<&PyLeaf>,
        wavelengths_nm: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let walked = self.leaf();
        let leaf = leaf.unwrap_or(&walked);
        let wl = wavelengths_or_default(leaf, wavelengths_nm)?;
        let spectrum = py
            .detach(|| self.inner.spectrum(&leaf.inner, &wl))
            .map_err(to_py)?;
        let out = PyDict::new(py);
        out.set_item("leaf", to_python(py, &leaf.inner)?)?;
        let inst = &self.inner.instrument;
        let instrument = serde_json::json!({
            "name": "spectrophotometer",
            "source": inst.source.name(),
            "incidence_deg": inst.incidence_deg,
            "rays": self.rays,
            "tolerance": null,
            "seed": self.inner.seed,
            "estimator": "white",
            "roulette": false,
            "path_set": true,
        });
        out.set_item("instrument", to_python(py, &instrument)?)?;
        out.set_item("results", results(py, spectrum)?)?;
        Ok(out)
    }
}

/// Walk `rays` rays per side once, for re-evaluation (`PathSet.spectrum`).
#[pyfunction]
#[pyo3(signature = (
    leaf, side = "adaxial", incidence_deg = 8.0, source = "disk", rays = 1_000_000,
    seed = 0, threads = None
))]
#[allow(clippy::too_many_arguments)]
pub fn walk(
    py: Python<'_>,
    leaf: &PyLeaf,
    side: &str,
    incidence_deg: f64,
    source: &str,
    rays: i64,
    seed: i128,
    threads: Option<i64>,
) -> PyResult<PyPathSet> {
    let sides = parse_sides(side).map_err(to_py)?;
    let instrument = Spectrophotometer::new(parse_source(source).map_err(to_py)?, incidence_deg)
        .map_err(to_py)?;
    let rays = positive("rays", rays).map_err(to_py)?;
    let seed = parse_seed(seed).map_err(to_py)?;
    let threads = parse_threads(threads).map_err(to_py)?;
    let request = Request::new(sides, leaf.inner.default_wavelengths_nm(), rays, seed);
    let core_leaf = &leaf.inner;
    let inner = run_detached(py, threads, |control| {
        PathSet::walk(core_leaf, &instrument, &request, control)
    })?;
    Ok(PyPathSet { inner, rays })
}
