//! `phyllo._phyllo`: the Python bindings of phyllo-core, a thin layer over the core's
//! calls. Every long call goes through `detach::run_detached`; every
//! core error becomes a `phyllo.PhylloError` (a `ValueError`) with the core's one-line
//! text (`error`).

mod bsdf;
mod convert;
mod detach;
mod error;
mod goniophotometer;
mod leaf;
mod prepared;
mod spectrophotometer;

use pyo3::prelude::*;

#[pymodule]
fn _phyllo(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MODELS", phyllo_core::models::MODELS.to_vec())?;
    m.add_class::<leaf::PyLeaf>()?;
    m.add_class::<bsdf::PyBsdfSampler>()?;
    m.add_class::<bsdf::PyBsdfTable>()?;
    m.add_function(wrap_pyfunction!(leaf::presets, m)?)?;
    m.add_function(wrap_pyfunction!(leaf::parameters, m)?)?;
    m.add_function(wrap_pyfunction!(spectrophotometer::rays_for_tolerance, m)?)?;
    m.add_function(wrap_pyfunction!(spectrophotometer::measure_spectrum, m)?)?;
    m.add_function(wrap_pyfunction!(spectrophotometer::format_result, m)?)?;
    m.add_function(wrap_pyfunction!(spectrophotometer::format_numbers, m)?)?;
    m.add_class::<spectrophotometer::PyPathSet>()?;
    m.add_function(wrap_pyfunction!(spectrophotometer::walk, m)?)?;
    m.add_class::<prepared::PyPrepared>()?;
    m.add_function(wrap_pyfunction!(prepared::prepare, m)?)?;
    m.add_function(wrap_pyfunction!(goniophotometer::measure_bdf, m)?)?;
    m.add_function(wrap_pyfunction!(goniophotometer::measure_interactions, m)?)?;
    Ok(())
}
