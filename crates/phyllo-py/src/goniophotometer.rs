//! The goniophotometer (spec 3.2) and the interaction statistics (spec 3.3) from
//! Python: argument checks with the core's messages, then one core call through
//! [`run_detached`]; results as dicts of numpy arrays (`phyllo.goniophotometer` and
//! `phyllo.interactions` wrap them).

use crate::convert::to_python;
use crate::convert::{integer, number, numbers, Rays, Seed, Sides, SourceArg, Threads};
use crate::detach::run_detached;
use crate::error::to_py;
use crate::leaf::PyLeaf;
use numpy::{PyArray1, PyArrayMethods};
use phyllo_core::goniophotometer::{Goniophotometer, Patches};
use phyllo_core::interactions::{check_max_events, interactions};
use phyllo_core::{Error, Request};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::json;

/// Measure BRDF and BTDF with the virtual goniophotometer; the result is a dict of
/// numpy arrays, one row per (side, wavelength, incidence) in that order
/// (`phyllo.goniophotometer` wraps it in a `BDF`).
#[pyfunction]
#[pyo3(signature = (
    leaf, side = None, wavelength_nm = None, incidence_deg = None, patches = None,
    rays = None, seed = None, threads = None, source = None, azimuth_deg = None
))]
#[allow(clippy::too_many_arguments)]
pub fn measure_bdf<'py>(
    py: Python<'py>,
    leaf: &PyLeaf,
    side: Option<Sides>,
    wavelength_nm: Option<&Bound<'py, PyAny>>,
    incidence_deg: Option<&Bound<'py, PyAny>>,
    patches: Option<&Bound<'py, PyAny>>,
    rays: Option<Rays>,
    seed: Option<Seed>,
    threads: Option<Threads>,
    source: Option<SourceArg>,
    azimuth_deg: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let azimuth_deg = match azimuth_deg.filter(|v| !v.is_none()) {
        Some(v) => number("azimuth_deg", v, "a finite number of degrees")?,
        None => 0.0,
    };
    let sides = side.map_or_else(|| vec![phyllo_core::Side::Adaxial], |s| s.0);
    let wavelengths = match wavelength_nm {
        Some(v) if !v.is_none() => numbers("wavelength_nm", v)?,
        _ => vec![550.0],
    };
    let incidences = match incidence_deg {
        Some(v) if !v.is_none() => numbers("incidence_deg", v)?,
        _ => vec![15.0, 30.0, 45.0],
    };
    let bad_patches = || {
        to_py(Error::invalid(
            "patches",
            patches
                .and_then(|v| v.repr().ok())
                .map(|r| r.to_string())
                .unwrap_or_default(),
            "a pair (theta, phi) of integers: theta even, 2 to 1800 (polar bands over the whole sphere, half per hemisphere), phi 1 to 3600 (azimuth bins)",
        ))
    };
    let (theta, phi) = match patches {
        None => (20, 40),
        Some(v) if v.is_none() => (20, 40),
        Some(v) => match v.extract::<Vec<usize>>() {
            Ok(tp) if tp.len() == 2 => (tp[0], tp[1]),
            _ => v.extract::<(usize, usize)>().map_err(|_| bad_patches())?,
        },
    };
    let p = Patches::new(theta, phi).map_err(|_| bad_patches())?;
    let g = Goniophotometer::new(
        source.map_or(phyllo_core::Source::Collimated, |s| s.0),
        incidences,
        azimuth_deg,
        p,
    )
    .map_err(to_py)?;
    let rays = rays.map_or(1_000_000, |r| r.0);
    let seed = seed.map_or(0, |s| s.0);
    let threads = threads.map(|t| t.0);
    let request = Request::new(sides, wavelengths, rays, seed);
    request.validate().map_err(to_py)?;
    let core_leaf = &leaf.inner;
    let bdfs = run_detached(py, threads, |control| {
        g.measure(core_leaf, &request, control)
    })?;

    let (n, nt, np) = (bdfs.len(), p.per_hemisphere(), p.phi);
    let stack = |get: &dyn Fn(&phyllo_core::Bdf) -> &Vec<f64>| -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = bdfs.iter().flat_map(|b| get(b).iter().copied()).collect();
        Ok(PyArray1::from_vec(py, flat)
            .reshape([n, nt, np])?
            .into_any())
    };
    let column = |get: &dyn Fn(&phyllo_core::Bdf) -> f64| -> Bound<'py, PyAny> {
        PyArray1::from_vec(py, bdfs.iter().map(get).collect()).into_any()
    };
    let out = PyDict::new(py);
    out.set_item("leaf", to_python(py, core_leaf)?)?;
    out.set_item(
        "instrument",
        to_python(
            py,
            &json!({
                "name": "goniophotometer",
                "source": g.source.name(),
                "incidence_deg": g.incidence_deg,
                "azimuth_deg": g.azimuth_deg,
                "patches": [p.theta, p.phi],
                "rays": rays,
                "seed": seed,
                "estimator": "analog",
            }),
        )?,
    )?;
    let side_names = PyList::new(py, bdfs.iter().map(|b| b.side.name()))?;
    out.set_item("side", side_names)?;
    out.set_item("wavelength_nm", column(&|b| b.wavelength_nm))?;
    out.set_item("incidence_deg", column(&|b| b.incidence_deg))?;
    out.set_item(
        "theta_edges_deg",
        PyArray1::from_vec(py, p.theta_edges_deg()),
    )?;
    out.set_item("phi_edges_deg", PyArray1::from_vec(py, p.phi_edges_deg()))?;
    out.set_item(
        "projected_solid_angle_sr",
        PyArray1::from_vec(py, (0..nt).map(|i| p.projected_solid_angle_sr(i)).collect()),
    )?;
    out.set_item("brdf", stack(&|b| &b.brdf)?)?;
    out.set_item("brdf_se", stack(&|b| &b.brdf_se)?)?;
    out.set_item("btdf", stack(&|b| &b.btdf)?)?;
    out.set_item("btdf_se", stack(&|b| &b.btdf_se)?)?;
    out.set_item("reflectance", column(&|b| b.reflectance.value))?;
    out.set_item("reflectance_se", column(&|b| b.reflectance.se))?;
    out.set_item("transmittance", column(&|b| b.transmittance.value))?;
    out.set_item("transmittance_se", column(&|b| b.transmittance.se))?;
    out.set_item("absorptance", column(&|b| b.absorptance.value))?;
    let counts = |get: &dyn Fn(&phyllo_core::Bdf) -> u64| {
        PyArray1::from_vec(py, bdfs.iter().map(|b| get(b) as i64).collect()).into_any()
    };
    out.set_item("rays", counts(&|b| b.rays))?;
    out.set_item("events", counts(&|b| b.events))?;
    Ok(out)
}

/// Histograms of interface visits per ray for the spectrophotometer's rays; the
/// result is a dict of numpy arrays, one row per (side, wavelength)
/// (`phyllo.interactions` wraps it in an `Interactions`).
#[pyfunction]
#[pyo3(signature = (
    leaf, side = None, wavelengths_nm = None, rays = None, max_events = None,
    incidence_deg = None, source = None, seed = None, threads = None
))]
#[allow(clippy::too_many_arguments)]
pub fn measure_interactions<'py>(
    py: Python<'py>,
    leaf: &PyLeaf,
    side: Option<Sides>,
    wavelengths_nm: Option<&Bound<'py, PyAny>>,
    rays: Option<Rays>,
    max_events: Option<&Bound<'py, PyAny>>,
    incidence_deg: Option<&Bound<'py, PyAny>>,
    source: Option<SourceArg>,
    seed: Option<Seed>,
    threads: Option<Threads>,
) -> PyResult<Bound<'py, PyDict>> {
    let sides = side.map_or_else(|| vec![phyllo_core::Side::Adaxial], |s| s.0);
    let sp = crate::convert::spectrophotometer(source, incidence_deg)?;
    let allowed = "an integer from 1 to 1000000";
    let max_events = match max_events.filter(|v| !v.is_none()) {
        Some(v) => {
            let n = integer("max_events", v, allowed)?;
            let n =
                u32::try_from(n).map_err(|_| to_py(Error::invalid("max_events", n, allowed)))?;
            check_max_events(n).map_err(to_py)?
        }
        None => phyllo_core::interactions::DEFAULT_MAX_EVENTS,
    };
    let wavelengths = match wavelengths_nm {
        Some(v) if !v.is_none() => numbers("wavelengths_nm", v)?,
        _ => leaf.inner.default_wavelengths_nm(),
    };
    let rays = rays.map_or(10_000, |r| r.0);
    let seed = seed.map_or(0, |s| s.0);
    let threads = threads.map(|t| t.0);
    let request = Request::new(sides, wavelengths, rays, seed);
    request.validate().map_err(to_py)?;
    let core_leaf = &leaf.inner;
    let hist = run_detached(py, threads, |control| {
        interactions(&sp, core_leaf, &request, max_events, control)
    })?;

    let n = hist.len();
    let bins = max_events as usize + 1;
    let column = |get: &dyn Fn(&phyllo_core::interactions::Histogram) -> f64| {
        PyArray1::from_vec(py, hist.iter().map(get).collect()).into_any()
    };
    let icolumn = |get: &dyn Fn(&phyllo_core::interactions::Histogram) -> i64| {
        PyArray1::from_vec(py, hist.iter().map(get).collect()).into_any()
    };
    let out = PyDict::new(py);
    out.set_item("leaf", to_python(py, core_leaf)?)?;
    out.set_item(
        "instrument",
        to_python(
            py,
            &json!({
                "name": "spectrophotometer",
                "source": sp.source.name(),
                "incidence_deg": sp.incidence_deg,
                "rays": rays,
                "seed": seed,
                "estimator": "analog",
                "max_events": max_events,
            }),
        )?,
    )?;
    out.set_item("side", PyList::new(py, hist.iter().map(|h| h.side.name()))?)?;
    out.set_item("wavelength_nm", column(&|h| h.wavelength_nm))?;
    let counts: Vec<i64> = hist
        .iter()
        .flat_map(|h| h.counts.iter().map(|&c| c as i64))
        .collect();
    out.set_item("counts", PyArray1::from_vec(py, counts).reshape([n, bins])?)?;
    out.set_item("overflow", icolumn(&|h| h.overflow as i64))?;
    out.set_item("mean", column(&|h| h.mean().value))?;
    out.set_item("mean_se", column(&|h| h.mean().se))?;
    out.set_item("mode", icolumn(&|h| i64::from(h.mode())))?;
    out.set_item("max_seen", icolumn(&|h| i64::from(h.max_seen)))?;
    out.set_item("reflected", column(&|h| h.reflectance().value))?;
    out.set_item("reflected_se", column(&|h| h.reflectance().se))?;
    out.set_item("transmitted", column(&|h| h.transmittance().value))?;
    out.set_item("transmitted_se", column(&|h| h.transmittance().se))?;
    out.set_item("absorbed", column(&|h| h.absorptance().value))?;
    out.set_item("absorbed_se", column(&|h| h.absorptance().se))?;
    Ok(out)
}
