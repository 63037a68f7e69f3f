//! The exact solver's prepared geometry from Python ([`phyllo_core::exact::Prepared`]):
//! `phyllo.prepare` builds a leaf's geometry once (interface operators, lobe kernels,
//! clear layers eliminated, per wavelength); `Prepared.spectrum` and
//! `Prepared.spectra` then solve any leaf with the same refractive indices and lobes
//! (pigments, water, dry matter and thicknesses free) for the price of the absorbing
//! core alone. Inversions and look-up tables call it many times.

use crate::convert::{numbers, spectrophotometer, Grid, Sides, SourceArg, Threads};
use crate::detach::run_detached;
use crate::leaf::PyLeaf;
use crate::spectrophotometer::result_dict;
use numpy::{PyArray1, PyArrayMethods};
use phyllo_core::exact::Prepared;
use phyllo_core::{Control, Leaf, Provenance, Side, Source};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

/// A leaf's exact-solver geometry, prepared once (`phyllo.prepare`).
#[pyclass(name = "Prepared", module = "phyllo._phyllo", frozen)]
pub struct PyPrepared {
    inner: Prepared,
    leaf: Leaf,
    sides: Vec<Side>,
    source: Source,
    incidence_deg: f64,
    grid: usize,
    threads: Option<usize>,
}

impl PyPrepared {
    /// One leaf's spectrum: from the depth table where one was made, else exact.
    fn solve(&self, leaf: &Leaf, control: &Control) -> phyllo_core::Result<phyllo_core::Spectrum> {
        if self.inner.is_tabulated() {
            self.inner.spectrum_tabulated(leaf, control)
        } else {
            self.inner.spectrum(leaf, control)
        }
    }

    fn provenance(&self) -> Provenance {
        Provenance {
            name: "spectrophotometer",
            source: self.source.name(),
            incidence_deg: self.incidence_deg,
            rays: 0,
            tolerance: None,
            seed: 0,
            estimator: "exact",
            roulette: false,
            grid: Some(self.grid),
            path_set: None,
        }
    }
}

#[pymethods]
impl PyPrepared {
    /// The leaf the geometry was prepared from.
    #[getter]
    fn leaf(&self) -> PyLeaf {
        PyLeaf {
            inner: self.leaf.clone(),
        }
    }

    /// The sides solved, in order.
    #[getter]
    fn sides(&self) -> Vec<&'static str> {
        self.sides.iter().map(|s| s.name()).collect()
    }

    /// The wavelengths, nm.
    #[getter]
    fn wavelengths_nm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.wavelengths_nm().to_vec())
    }

    /// The grid's cell count (the finest of the three nested grids).
    #[getter]
    fn grid(&self) -> usize {
        self.grid
    }

    /// Whether spectra come from a table in the absorbing layer's optical depth
    /// (`prepare(..., table=True)` on a model with one absorbing layer).
    #[getter]
    fn tabulated(&self) -> bool {
        self.inner.is_tabulated()
    }

    /// The spectrum of `leaf` (default the prepared one), which must have the prepared
    /// geometry: the same model, refractive indices and lobes; absorbers and
    /// thicknesses may differ. A dict like `measure_spectrum`'s, with exactly its
    /// values.
    #[pyo3(signature = (leaf = None))]
    fn spectrum<'py>(
        &self,
        py: Python<'py>,
        leaf: Option<&PyLeaf>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let leaf = leaf.map_or(&self.leaf, |l| &l.inner);
        let spectrum = run_detached(py, self.threads, |control| self.solve(leaf, control))?;
        result_dict(py, leaf, &self.provenance(), spectrum)
    }

    /// The spectra of many leaves with the prepared geometry, in parallel: a dict of
    /// arrays `reflectance`, `transmittance`, `reflectance_se`, `transmittance_se` of
    /// shape `(len(leaves), len(sides), len(wavelengths_nm))`, plus `side` and
    /// `wavelength_nm`. Each leaf's values are exactly `spectrum(leaf)`'s.
    fn spectra<'py>(
        &self,
        py: Python<'py>,
        leaves: Vec<PyRef<'py, PyLeaf>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let leaves: Vec<Leaf> = leaves.iter().map(|l| l.inner.clone()).collect();
        let spectra = run_detached(py, self.threads, |control| {
            control.install(|| {
                let inner = Control {
                    threads: None,
                    progress: None,
                    cancel: control.cancel,
                };
                leaves
                    .par_iter()
                    .map(|l| {
                        let s = self.solve(l, &inner)?;
                        s.check_finite()?;
                        Ok(s)
                    })
                    .collect::<phyllo_core::Result<Vec<_>>>()
            })
        })?;
        let (n, ns, nw) = (
            spectra.len(),
            self.sides.len(),
            self.inner.wavelengths_nm().len(),
        );
        let mut arrays = [(); 4].map(|_| Vec::with_capacity(n * ns * nw));
        for s in &spectra {
            for side in &s.sides {
                arrays[0].extend_from_slice(&side.reflectance);
                arrays[1].extend_from_slice(&side.transmittance);
                arrays[2].extend_from_slice(&side.reflectance_se);
                arrays[3].extend_from_slice(&side.transmittance_se);
            }
        }
        let out = PyDict::new(py);
        let names = [
            "reflectance",
            "transmittance",
            "reflectance_se",
            "transmittance_se",
        ];
        for (name, v) in names.into_iter().zip(arrays) {
            out.set_item(name, PyArray1::from_vec(py, v).reshape([n, ns, nw])?)?;
        }
        out.set_item("side", self.sides())?;
        out.set_item("wavelength_nm", self.wavelengths_nm(py))?;
        Ok(out)
    }
}

/// Prepare `leaf`'s exact-solver geometry at `wavelengths_nm` (default the model's
/// grid) for `side` (default adaxial), light from `source` at `incidence_deg`, on a
/// grid of `grid` cells (default the model's); with `table`, also each geometry's
/// values tabulated in the absorbing layer's optical depth, from which spectra are
/// then interpolated (within 3e-8 and a tenth of the reported error of the exact
/// values; exact where a model has several absorbing layers).
#[pyfunction]
#[pyo3(signature = (
    leaf, side = None, incidence_deg = None, source = None, wavelengths_nm = None,
    grid = None, threads = None, table = false
))]
#[allow(clippy::too_many_arguments)]
pub fn prepare(
    py: Python<'_>,
    leaf: &PyLeaf,
    side: Option<Sides>,
    incidence_deg: Option<&Bound<'_, PyAny>>,
    source: Option<SourceArg>,
    wavelengths_nm: Option<&Bound<'_, PyAny>>,
    grid: Option<Grid>,
    threads: Option<Threads>,
    table: bool,
) -> PyResult<PyPrepared> {
    let sides = side.map_or_else(|| vec![Side::Adaxial], |s| s.0);
    let instrument = spectrophotometer(source, incidence_deg)?;
    let wl = match wavelengths_nm.filter(|v| !v.is_none()) {
        Some(v) => numbers("wavelengths_nm", v)?,
        None => leaf.inner.default_wavelengths_nm(),
    };
    let grid = grid.map_or_else(|| leaf.inner.exact_settings().grid, |g| g.0);
    let threads = threads.map(|t| t.0);
    let core_leaf = &leaf.inner;
    let inner = run_detached(py, threads, |control| {
        let mut p = Prepared::new(
            core_leaf,
            instrument.emitter(),
            &sides,
            &wl,
            Some(grid),
            control,
        )?;
        if table {
            p.tabulate();
        }
        Ok(p)
    })?;
    Ok(PyPrepared {
        inner,
        leaf: leaf.inner.clone(),
        sides,
        source: instrument.source,
        incidence_deg: instrument.incidence_deg,
        grid,
        threads,
    })
}
