//! `phyllo.Leaf`: a model and its parameters, built only through the core's parsers
//! and validators, so a keyword argument, a TOML key and a preset behave alike.

use crate::convert::{kwargs_to_table, to_python};
use crate::error::PyPhylloError;
use numpy::PyArray1;
use phyllo_core::presets as core_presets;
use phyllo_core::{Error, Leaf};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;

/// A leaf: a model (`"abm97"`, `"abm97-reduced"`, `"abmb"`, `"abmu"`) and its
/// parameters.
///
/// Build it from a preset (`Leaf.preset("soybean-1997")`), a TOML leaf file
/// (`Leaf.from_file("leaf.toml")`, `Leaf.from_toml(text)`) or keyword arguments named
/// as in a leaf file: `Leaf(model="abm97", eta_c=1.6, ob=5.0, eta_m=1.41,
/// chlorophyll_ug_cm2=43.62, mesophyll_thickness_cm=0.0072, eta_a=1.42)`.
///
/// `abm97` parameters: `eta_c` (epidermis wall refractive index, >= 1), `ob`
/// (epidermal cell oblateness, a lobe exponent, >= 0), `eta_m` (mesophyll wall
/// refractive index, >= 1), `chlorophyll_ug_cm2` (chlorophyll a+b, ug/cm^2, >= 0),
/// `mesophyll_thickness_cm` (cm, > 0), `eta_a` (antidermal wall refractive index,
/// >= 1; optional for `abm97-reduced`), `carotenoids_ug_cm2` (ug/cm^2, >= 0,
/// default 0), `chlorophyll_sac` (`"npsg"`, default, or `"prospect"`).
///
/// `abmb` (bifacial) and `abmu` (unifacial) parameters, 400-2500 nm: `thickness_m`
/// (whole leaf, m, > 0), `mesophyll_fraction` (in (0, 1]), `chlorophyll_a_g_cm3`,
/// `chlorophyll_b_g_cm3`, `carotenoids_g_cm3`, `protein_g_cm3`, `cellulose_g_cm3`,
/// `lignin_g_cm3` (g/cm^3 of mesophyll, >= 0), the lobe exponents (aspect ratios,
/// >= 0) `cuticle_undulations`, `epidermis_cell_caps`, `palisade_cell_caps` (`abmb`
/// only) and `spongy_cell_caps`, and `sieve` (sieve and detour effects, default
/// True). `Leaf.preset("soybean-0219")` (ABM-B) and `Leaf.preset("corn-0141")`
/// (ABM-U) are the reference program's samples;
/// `Leaf.from_file("lopex_0141_0142.json", model="abmu")` reads such a file.
/// A bad or unknown parameter raises `ValueError`.
#[pyclass(name = "Leaf", module = "phyllo", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyLeaf {
    pub inner: Leaf,
}

/// Build a leaf of `model` from keyword arguments (through the core's table parser).
fn from_kwargs(model: &str, params: Option<&Bound<'_, PyDict>>) -> PyResult<PyLeaf> {
    let table = kwargs_to_table(params)?;
    let inner = Leaf::from_table(model, toml::Value::Table(table), "Leaf()")
        .map_err(PyPhylloError::from)?;
    Ok(PyLeaf { inner })
}

#[pymethods]
impl PyLeaf {
    #[new]
    #[pyo3(signature = (model = "abm97", **params))]
    fn new(model: &str, params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        from_kwargs(model, params)
    }

    /// The leaf of a named preset (see `phyllo.presets()`).
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        let inner = core_presets::preset(name).map_err(PyPhylloError::from)?;
        Ok(PyLeaf { inner })
    }

    /// Parse a TOML leaf description (a `model` key and the model's parameters);
    /// `source` names the text in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_toml(text: &str, source: &str) -> PyResult<Self> {
        let inner = Leaf::from_toml(text, source).map_err(PyPhylloError::from)?;
        Ok(PyLeaf { inner })
    }

    /// Read a leaf file (`OSError` if it cannot be read): TOML with a `model` key, or
    /// a sample file of the ABM-B/ABM-U reference program (JSON with its own keys, a
    /// `.json` name or text opening with `{`), whose model `"abmb"` or `"abmu"` must
    /// then be given as `model` (for `"abmu"` the file's palisade ratio is ignored).
    #[staticmethod]
    #[pyo3(signature = (path, model = None))]
    fn from_file(path: PathBuf, model: Option<&str>) -> PyResult<Self> {
        let bytes = std::fs::read(&path).map_err(|e| {
            let text = format!("cannot read leaf file {}: {e}", path.display());
            match e.kind() {
                std::io::ErrorKind::NotFound => {
                    pyo3::exceptions::PyFileNotFoundError::new_err(text)
                }
                std::io::ErrorKind::PermissionDenied => {
                    pyo3::exceptions::PyPermissionError::new_err(text)
                }
                _ => pyo3::exceptions::PyOSError::new_err(text),
            }
        })?;
        let inner =
            Leaf::read(&bytes, &path.display().to_string(), model).map_err(PyPhylloError::from)?;
        Ok(PyLeaf { inner })
    }

    /// The same leaf with some parameters changed, e.g.
    /// `leaf.replace(chlorophyll_ug_cm2=20.0)`; `None` removes a parameter.
    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let params = self.to_dict(py)?;
        if let Some(c) = changes {
            params.update(c.as_mapping())?;
        }
        let model = match params.get_item("model")? {
            Some(m) => {
                params.del_item("model")?;
                m.extract::<String>().map_err(|_| {
                    PyPhylloError(Error::invalid(
                        "model",
                        m.repr().map(|r| r.to_string()).unwrap_or_default(),
                        &format!(
                            "a string, one of {}",
                            phyllo_core::models::MODELS.join(", ")
                        ),
                    ))
                })?
            }
            None => self.inner.model().to_string(),
        };
        from_kwargs(&model, Some(&params))
    }

    /// The model's name: `"abm97"`, `"abm97-reduced"`, `"abmb"` or `"abmu"`.
    #[getter]
    fn model(&self) -> &'static str {
        self.inner.model()
    }

    /// The range of wavelengths the model's data covers, nm: `(first, last)`.
    #[getter]
    fn wavelength_range_nm(&self) -> (f64, f64) {
        self.inner.wavelength_range_nm()
    }

    /// The model's default wavelength grid, nm (400-700 nm every 5 nm for `abm97`,
    /// 400-2500 nm every 5 nm for `abmb` and `abmu`).
    fn default_wavelengths_nm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.default_wavelengths_nm())
    }

    /// The parameters as a dict with the `model` key, as in a leaf file.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        Ok(to_python(py, &self.inner)?.cast_into::<PyDict>()?)
    }

    /// For pickle and `copy`: `Leaf(model, **params)` rebuilds it.
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<((&'static str,), Bound<'py, PyDict>)> {
        let params = self.to_dict(py)?;
        params.del_item("model")?;
        Ok(((self.inner.model(),), params))
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let d = self.to_dict(py)?;
        let args = d
            .iter()
            .map(|(k, v)| Ok(format!("{}={}", k.extract::<String>()?, v.repr()?)))
            .collect::<PyResult<Vec<_>>>()?;
        Ok(format!("Leaf({})", args.join(", ")))
    }
}

/// The numeric parameters of `model`, as dicts `{"key", "meaning", "unit", "min",
/// "min_inclusive", "max", "optional"}`: the ranges on which the model is tested and
/// which a leaf is validated against (the core's tables, the one copy of them).
#[pyfunction]
pub fn parameters<'py>(py: Python<'py>, model: &str) -> PyResult<Bound<'py, PyAny>> {
    let table = phyllo_core::models::parameters(model).ok_or_else(|| {
        PyPhylloError(Error::UnknownModel {
            name: phyllo_core::error::quoted(model),
            allowed: phyllo_core::models::MODELS.join(", "),
        })
    })?;
    to_python(py, &table)
}

/// Every preset phyllo ships, as dicts `{"name", "model", "source"}`.
#[pyfunction]
pub fn presets(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let list = PyList::empty(py);
    for p in core_presets::PRESETS {
        let d = PyDict::new(py);
        d.set_item("name", p.name)?;
        d.set_item("model", p.model)?;
        d.set_item("source", p.source)?;
        list.append(d)?;
    }
    Ok(list)
}
