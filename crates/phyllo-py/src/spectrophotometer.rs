//! The spectrophotometer (spec 3.1) from Python: typed arguments ([`crate::convert`]),
//! the core's policy ([`MeasureOptions::resolve`]), one core `measure` call through
//! [`run_detached`], and the core's CSV and JSON writers for the results.

use crate::convert::{
    from_python, numbers, to_python, EstimatorArg, Grid, Rays, Roulette, Seed, Sides, SourceArg,
    Threads,
};
use crate::detach::run_detached;
use crate::error::{to_py, PyPhylloError};
use crate::leaf::PyLeaf;
use numpy::{PyArray1, PyArrayMethods};
use phyllo_core::measurement::pretty;
use phyllo_core::pathset::PathSet;
use phyllo_core::records;
use phyllo_core::{Error, MeasureOptions, Provenance, Request, Side, SideSpectrum, Spectrum};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// The results list of a spectrum as dicts of numpy arrays.
fn results<'py>(py: Python<'py>, spectrum: Spectrum) -> PyResult<Bound<'py, PyList>> {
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

/// `{"leaf", "instrument", "results"}` of a spectrum.
pub(crate) fn result_dict<'py>(
    py: Python<'py>,
    leaf: &phyllo_core::Leaf,
    instrument: &Provenance,
    spectrum: Spectrum,
) -> PyResult<Bound<'py, PyDict>> {
    spectrum.check_finite().map_err(to_py)?;
    let out = PyDict::new(py);
    out.set_item("leaf", to_python(py, leaf)?)?;
    out.set_item("instrument", to_python(py, instrument)?)?;
    out.set_item("results", results(py, spectrum)?)?;
    Ok(out)
}

/// The number of rays that bounds the 95% half-width of any fraction by `tolerance`
/// (spec 3.1): `ceil(1.96^2 / (4 tolerance^2))`, 960,400 for 0.001.
#[pyfunction]
pub fn rays_for_tolerance(tolerance: f64) -> PyResult<u64> {
    Ok(phyllo_core::measurement::rays_for_tolerance(tolerance).map_err(PyPhylloError::from)?)
}

/// Measure reflectance and transmittance with the virtual spectrophotometer; the
/// result is a dict `{"leaf", "instrument", "results"}` with numpy arrays in
/// `results` (`phyllo.spectrum` wraps it in a `Spectrum`). `None` takes the core's
/// default, and the core decides what is allowed ([`MeasureOptions::resolve`]).
#[pyfunction]
#[pyo3(signature = (
    leaf, side = None, wavelengths_nm = None, incidence_deg = None, source = None,
    rays = None, tolerance = None, seed = None, threads = None, estimator = None,
    roulette = None, grid = None
))]
#[allow(clippy::too_many_arguments)]
pub fn measure_spectrum<'py>(
    py: Python<'py>,
    leaf: &PyLeaf,
    side: Option<Sides>,
    wavelengths_nm: Option<&Bound<'py, PyAny>>,
    incidence_deg: Option<&Bound<'py, PyAny>>,
    source: Option<SourceArg>,
    rays: Option<Rays>,
    tolerance: Option<&Bound<'py, PyAny>>,
    seed: Option<Seed>,
    threads: Option<Threads>,
    estimator: Option<EstimatorArg>,
    roulette: Option<Roulette>,
    grid: Option<Grid>,
) -> PyResult<Bound<'py, PyDict>> {
    let number = |field: &str, v: Option<&Bound<'py, PyAny>>, allowed: &str| {
        v.filter(|v| !v.is_none())
            .map(|v| crate::convert::number(field, v, allowed))
            .transpose()
    };
    let options = MeasureOptions {
        sides: side.map(|s| s.0),
        wavelengths_nm: wavelengths_nm
            .filter(|v| !v.is_none())
            .map(|v| numbers("wavelengths_nm", v))
            .transpose()?,
        incidence_deg: number("incidence_deg", incidence_deg, "degrees in [0, 90)")?,
        source: source.map(|s| s.0),
        rays: rays.map(|r| r.0),
        tolerance: number("tolerance", tolerance, "a number from 1e-6 to 0.5")?,
        seed: seed.map(|s| s.0),
        estimator: estimator.map(|e| e.0),
        roulette: roulette.map(|r| r.0),
        grid: grid.map(|g| g.0),
    };
    let core_leaf = &leaf.inner;
    let m = options
        .resolve(core_leaf)
        .map_err(|e| to_py(crate::convert::rename_user(e)))?;
    let spectrum = run_detached(py, threads.map(|t| t.0), |control| {
        m.instrument.measure(core_leaf, &m.request, control)
    })?;
    result_dict(py, core_leaf, &m.provenance, spectrum)
}

/// A side's arrays from a results dict.
fn side_of(d: &Bound<'_, PyAny>) -> PyResult<SideSpectrum> {
    let side: String = d.get_item("side")?.extract()?;
    let side = match side.as_str() {
        "adaxial" => Side::Adaxial,
        "abaxial" => Side::Abaxial,
        other => {
            return Err(to_py(Error::invalid(
                "side",
                format!("{other:?}"),
                "adaxial or abaxial",
            )))
        }
    };
    let arr = |k: &str| -> PyResult<Vec<f64>> {
        let v = d.get_item(k)?;
        numbers(k, &v)
    };
    let wl = arr("wavelength_nm")?;
    let n = wl.len();
    let mut s = SideSpectrum {
        side,
        wavelength_nm: wl,
        reflectance: arr("reflectance")?,
        reflectance_se: arr("reflectance_se")?,
        transmittance: arr("transmittance")?,
        transmittance_se: arr("transmittance_se")?,
        absorptance: arr("absorptance")?,
        // A record from before the field was written: its error unknown.
        absorptance_se: match d.get_item("absorptance_se") {
            Ok(v) => numbers("absorptance_se", &v)?,
            Err(_) => vec![f64::NAN; n],
        },
        rays: vec![0; n],
        walks: 0,
        events: 0,
    };
    if let Ok(r) = d.get_item("rays") {
        if let Ok(a) = r.extract::<numpy::PyReadonlyArray1<'_, u64>>() {
            s.rays = a.to_vec()?;
        } else if let Ok(v) = r.extract::<Vec<u64>>() {
            s.rays = v;
        }
    }
    for (k, v) in [
        ("reflectance", &s.reflectance),
        ("reflectance_se", &s.reflectance_se),
        ("transmittance", &s.transmittance),
        ("transmittance_se", &s.transmittance_se),
        ("absorptance", &s.absorptance),
        ("absorptance_se", &s.absorptance_se),
    ] {
        if v.len() != n {
            return Err(to_py(Error::invalid(
                k,
                format!("{} values", v.len()),
                &format!("{n}, one per wavelength"),
            )));
        }
    }
    if s.rays.len() != n {
        s.rays = vec![0; n];
    }
    Ok(s)
}

/// The text of a result `{"leaf", "instrument", "results"}` as the command line writes
/// it, by the core's writers (so both front ends write the same bytes): `kind` is
/// `"spectrum"` (`phyllo spectrum`), `"bdf"` (`phyllo gonio`) or `"interactions"`;
/// `format` is `"csv"` or `"json"`.
#[pyfunction]
pub fn format_result(kind: &str, result: &Bound<'_, PyAny>, format: &str) -> PyResult<String> {
    let bad_format = || {
        to_py(Error::invalid(
            "format",
            phyllo_core::error::quoted(format),
            "\"csv\" or \"json\"",
        ))
    };
    if !matches!(format, "csv" | "json") {
        return Err(bad_format());
    }
    if kind == "spectrum" {
        let sides = result
            .get_item("results")?
            .try_iter()?
            .map(|d| side_of(&d?))
            .collect::<PyResult<Vec<_>>>()?;
        let spectrum = Spectrum { sides };
        if format == "csv" {
            return Ok(spectrum.to_csv());
        }
        let leaf = from_python(&result.get_item("leaf")?)?;
        let instrument = from_python(&result.get_item("instrument")?)?;
        return Ok(pretty(&spectrum.to_json(&leaf, &instrument)));
    }
    let record = from_python(result)?;
    match (kind, format) {
        (_, "json") if matches!(kind, "bdf" | "interactions") => Ok(pretty(&record)),
        ("bdf", _) => records::bdf_csv(&record).map_err(to_py),
        ("interactions", _) => records::interactions_csv(&record).map_err(to_py),
        _ => Err(to_py(Error::invalid(
            "kind",
            phyllo_core::error::quoted(kind),
            "\"spectrum\", \"bdf\" or \"interactions\"",
        ))),
    }
}

/// Numbers as the core's CSV writes them: the shortest text that reads back exactly,
/// never in exponent form (Rust's `Display`).
#[pyfunction]
pub fn format_numbers(values: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    Ok(numbers("values", values)?
        .iter()
        .map(|v| format!("{v}"))
        .collect())
}

/// A reusable set of walks (spec 4.2): `phyllo.walk` shoots once; `spectrum` evaluates
/// any wavelengths and any pigment contents of the same leaf geometry without new
/// walks. Memory: a histogram of path lengths, 63 KB per side, whatever the rays.
#[pyclass(name = "PathSet", module = "phyllo._phyllo", frozen)]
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
        let wl = match wavelengths_nm.filter(|v| !v.is_none()) {
            Some(v) => numbers("wavelengths_nm", v)?,
            None => leaf.inner.default_wavelengths_nm(),
        };
        let spectrum = py
            .detach(|| self.inner.spectrum(&leaf.inner, &wl))
            .map_err(to_py)?;
        let inst = &self.inner.instrument;
        let provenance = Provenance {
            name: "spectrophotometer",
            source: inst.source.name(),
            incidence_deg: inst.incidence_deg,
            rays: self.rays,
            tolerance: None,
            seed: self.inner.seed,
            estimator: "white",
            roulette: false,
            grid: None,
            path_set: Some(true),
        };
        result_dict(py, &leaf.inner, &provenance, spectrum)
    }
}

/// Walk `rays` rays per side once, for re-evaluation (`PathSet.spectrum`).
#[pyfunction]
#[pyo3(signature = (
    leaf, side = None, incidence_deg = None, source = None, rays = None, seed = None,
    threads = None
))]
#[allow(clippy::too_many_arguments)]
pub fn walk(
    py: Python<'_>,
    leaf: &PyLeaf,
    side: Option<Sides>,
    incidence_deg: Option<&Bound<'_, PyAny>>,
    source: Option<SourceArg>,
    rays: Option<Rays>,
    seed: Option<Seed>,
    threads: Option<Threads>,
) -> PyResult<PyPathSet> {
    let sides = side.map_or_else(|| vec![Side::Adaxial], |s| s.0);
    let instrument = crate::convert::spectrophotometer(source, incidence_deg)?;
    let rays = rays.map_or(1_000_000, |r| r.0);
    let seed = seed.map_or(0, |s| s.0);
    let request = Request::new(sides, leaf.inner.default_wavelengths_nm(), rays, seed);
    let core_leaf = &leaf.inner;
    let inner = run_detached(py, threads.map(|t| t.0), |control| {
        PathSet::walk(core_leaf, &instrument, &request, control)
    })?;
    Ok(PyPathSet { inner, rays })
}
