//! The leaf as a BSDF from Python: the walk's sampler and the tabulated BSDF,
//! over flat numpy arrays (the Python wrapper `phyllo.bsdf` checks shapes). Batches
//! release the interpreter; large ones go through [`run_detached`] (Ctrl-C stops them).

use crate::convert::{Rays, Roulette, Seed, Threads};
use crate::detach::run_detached;
use crate::error::{to_py, PyPhylloError};
use crate::leaf::PyLeaf;
use numpy::{PyArray1, PyReadonlyArray1};
use phyllo_core::bsdf::{
    default_table_wavelengths_nm, BsdfTable, LeafBsdf, DEFAULT_INCIDENCE_DEG, DEFAULT_PATCHES,
    DEFAULT_TABLE_RAYS_ANALOG, DEFAULT_TABLE_RAYS_WHITE,
};
use phyllo_core::{Control, Error, Patches};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Batches up to this size run on the calling thread (no worker start, no signal
/// checks: they take microseconds), larger ones on all requested threads.
const SMALL: usize = 4096;

fn vectors(name: &str, a: &[f64]) -> PyResult<Vec<[f64; 3]>> {
    if !a.len().is_multiple_of(3) {
        return Err(to_py(Error::invalid(
            name,
            format!("{} values", a.len()),
            "unit vectors, shape (n, 3)",
        )));
    }
    Ok(a.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// Run `f` with the interpreter released: inline for small batches, else detached.
fn released<T: Send>(
    py: Python<'_>,
    n: usize,
    threads: Option<usize>,
    f: impl FnOnce(&Control) -> phyllo_core::Result<T> + Send,
) -> PyResult<T> {
    if n <= SMALL {
        py.detach(|| {
            f(&Control {
                threads: None,
                ..Control::default()
            })
        })
        .map_err(to_py)
    } else {
        run_detached(py, threads, f)
    }
}

/// The sampler (see `phyllo.Bsdf`).
#[pyclass(name = "BsdfSampler", module = "phyllo._phyllo", frozen)]
pub struct PyBsdfSampler {
    inner: LeafBsdf,
}

#[pymethods]
impl PyBsdfSampler {
    #[new]
    fn new(leaf: &PyLeaf) -> PyResult<Self> {
        Ok(PyBsdfSampler {
            inner: LeafBsdf::new(&leaf.inner).map_err(PyPhylloError::from)?,
        })
    }

    /// The wavelengths `sample` accepts, nm.
    #[getter]
    fn wavelength_range_nm(&self) -> (f64, f64) {
        self.inner.wavelength_range_nm()
    }

    /// True when one walk serves every wavelength (abm97); false: hero wavelength.
    #[getter]
    fn reuses_paths(&self) -> bool {
        self.inner.reuses_paths()
    }

    /// `sample(wi, wavelengths_nm, k, seed, keys, roulette, threads)` -> `(wo, weight,
    /// is_transmission, absorbed)` as flat arrays.
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    #[pyo3(signature = (wi, wavelengths_nm, k, seed = None, keys = None, roulette = None, threads = None))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray1<'py, f64>,
        wavelengths_nm: PyReadonlyArray1<'py, f64>,
        k: usize,
        seed: Option<Seed>,
        keys: Option<PyReadonlyArray1<'py, u64>>,
        roulette: Option<Roulette>,
        threads: Option<Threads>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let seed = seed.map_or(0, |s| s.0);
        let threads = threads.map(|t| t.0);
        let roulette = roulette.is_none_or(|r| r.0);
        let wi = vectors("wi", wi.as_slice()?)?;
        let lam = wavelengths_nm.as_slice()?.to_vec();
        let keys: Option<Vec<u64>> = keys
            .map(|k| k.as_slice().map(<[u64]>::to_vec))
            .transpose()?;
        let n = wi.len();
        let b = released(py, n, threads, |c| {
            self.inner
                .sample_batch(&wi, &lam, k, seed, keys.as_deref(), roulette, c)
        })?;
        // The rows as one flat array, without a copy.
        let wo: Vec<f64> = b.wo.into_flattened();
        Ok((
            PyArray1::from_vec(py, wo),
            PyArray1::from_vec(py, b.weight),
            PyArray1::from_vec(py, b.is_transmission),
            PyArray1::from_vec(py, b.absorbed),
        ))
    }
}

/// The tabulated BSDF (see `phyllo.BsdfTable`).
#[pyclass(name = "BsdfTableData", module = "phyllo._phyllo", frozen)]
pub struct PyBsdfTable {
    inner: BsdfTable,
}

fn array<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

#[pymethods]
impl PyBsdfTable {
    /// Measure a table (see `phyllo.Bsdf`); `None` arguments take the defaults.
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (leaf, wavelengths_nm = None, incidence_deg = None, patches = None, rays = None, seed = None, threads = None))]
    fn build(
        py: Python<'_>,
        leaf: &PyLeaf,
        wavelengths_nm: Option<Vec<f64>>,
        incidence_deg: Option<Vec<f64>>,
        patches: Option<&str>,
        rays: Option<Rays>,
        seed: Option<Seed>,
        threads: Option<Threads>,
    ) -> PyResult<Self> {
        let seed = seed.map_or(0, |s| s.0);
        let threads = threads.map(|t| t.0);
        let leaf = leaf.inner.clone();
        let wl = wavelengths_nm.unwrap_or_else(|| default_table_wavelengths_nm(&leaf));
        let inc = incidence_deg.unwrap_or_else(|| DEFAULT_INCIDENCE_DEG.to_vec());
        let patches = match patches {
            None => DEFAULT_PATCHES,
            Some(p) => Patches::parse(p).map_err(to_py)?,
        };
        let rays = match rays {
            Some(r) => r.0,
            None if leaf.indices_constant() => DEFAULT_TABLE_RAYS_WHITE,
            None => DEFAULT_TABLE_RAYS_ANALOG,
        };
        let inner = run_detached(py, threads, move |c| {
            BsdfTable::build(&leaf, &wl, &inc, patches, rays, seed, c)
        })?;
        Ok(PyBsdfTable { inner })
    }

    /// A table from its arrays (flat, in the documented layout) and sizes.
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays(
        wavelengths_nm: Vec<f64>,
        incidence_deg: Vec<f64>,
        theta_bands: usize,
        phi_bins: usize,
        brdf: Vec<f64>,
        btdf: Vec<f64>,
        pdf_reflect: Vec<f64>,
        pdf_transmit: Vec<f64>,
        reflectance: Vec<f64>,
        transmittance: Vec<f64>,
        rays: u64,
        seed: u64,
    ) -> PyResult<Self> {
        let patches = Patches::new(2 * theta_bands, phi_bins).map_err(to_py)?;
        let inner = BsdfTable {
            wavelengths_nm,
            incidence_deg,
            patches,
            brdf,
            btdf,
            pdf_reflect,
            pdf_transmit,
            reflectance,
            transmittance,
            rays,
            seed,
        };
        inner.validate().map_err(to_py)?;
        Ok(PyBsdfTable { inner })
    }

    /// The interpolation weights of a band (see `phyllo_core::bsdf::integration_weights_sr`), sr.
    #[staticmethod]
    fn integration_weights_sr(
        py: Python<'_>,
        theta_bands: usize,
        phi_bins: usize,
    ) -> PyResult<Bound<'_, PyArray1<f64>>> {
        let p = Patches::new(2 * theta_bands, phi_bins).map_err(to_py)?;
        Ok(PyArray1::from_vec(
            py,
            phyllo_core::bsdf::integration_weights_sr(&p),
        ))
    }

    /// The arrays (flat) and sizes, as a dict.
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = &self.inner;
        let d = PyDict::new(py);
        d.set_item("wavelengths_nm", array(py, &t.wavelengths_nm))?;
        d.set_item("incidence_deg", array(py, &t.incidence_deg))?;
        d.set_item("theta_edges_deg", array(py, &t.patches.theta_edges_deg()))?;
        d.set_item("phi_edges_deg", array(py, &t.patches.phi_edges_deg()))?;
        d.set_item("brdf", array(py, &t.brdf))?;
        d.set_item("btdf", array(py, &t.btdf))?;
        d.set_item("pdf_reflect", array(py, &t.pdf_reflect))?;
        d.set_item("pdf_transmit", array(py, &t.pdf_transmit))?;
        d.set_item("reflectance", array(py, &t.reflectance))?;
        d.set_item("transmittance", array(py, &t.transmittance))?;
        d.set_item("rays", t.rays)?;
        d.set_item("seed", t.seed)?;
        Ok(d)
    }

    /// `eval(wi, wo, wavelengths_nm, k)` -> flat `(n * k)` BSDF values, 1/sr.
    fn eval<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray1<'py, f64>,
        wo: PyReadonlyArray1<'py, f64>,
        wavelengths_nm: PyReadonlyArray1<'py, f64>,
        k: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let wi = vectors("wi", wi.as_slice()?)?;
        let wo = vectors("wo", wo.as_slice()?)?;
        let lam = wavelengths_nm.as_slice()?.to_vec();
        let f = released(py, wi.len(), None, |_| {
            self.inner.eval_batch(&wi, &wo, &lam, k)
        })?;
        Ok(PyArray1::from_vec(py, f))
    }

    /// `pdf(wi, wo)` -> `(n,)` densities, 1/sr.
    fn pdf<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray1<'py, f64>,
        wo: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let wi = vectors("wi", wi.as_slice()?)?;
        let wo = vectors("wo", wo.as_slice()?)?;
        let p = released(py, wi.len(), None, |_| self.inner.pdf_batch(&wi, &wo))?;
        Ok(PyArray1::from_vec(py, p))
    }
}
