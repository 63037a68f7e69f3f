//! Core errors as Python exceptions, variant by variant (as polars' `error.rs` does). Every message is the core's one line, unchanged.

use phyllo_core::Error;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::PyErr;

/// A core error on its way to Python; `?` converts it.
pub struct PyPhylloError(pub Error);

impl From<Error> for PyPhylloError {
    fn from(e: Error) -> Self {
        PyPhylloError(e)
    }
}

impl From<PyPhylloError> for PyErr {
    fn from(e: PyPhylloError) -> PyErr {
        match e.0 {
            Error::Cancelled => PyKeyboardInterrupt::new_err(e.0.to_string()),
            Error::Internal(_) => PyRuntimeError::new_err(e.0.to_string()),
            Error::InvalidParameter { .. }
            | Error::UnknownPreset { .. }
            | Error::UnknownModel { .. }
            | Error::Parse(_) => PyValueError::new_err(e.0.to_string()),
        }
    }
}

/// Shorthand: a core error as a Python exception.
pub fn to_py(e: Error) -> PyErr {
    PyPhylloError(e).into()
}
