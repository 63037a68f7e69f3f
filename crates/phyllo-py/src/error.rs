//! Core errors as Python exceptions, variant by variant (as polars' `error.rs` does):
//! bad input as the classes of `phyllo._errors` (`InvalidParameter`, `LeafFileError`,
//! both `phyllo.PhylloError`, a `ValueError`), cancellation as `KeyboardInterrupt`, a
//! defect as `RuntimeError`. Every message is the core's one line, unchanged.

use phyllo_core::Error;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::PyErr;

/// A core error on its way to Python; `?` converts it.
pub struct PyPhylloError(pub Error);

impl From<Error> for PyPhylloError {
    fn from(e: Error) -> Self {
        PyPhylloError(e)
    }
}

/// An instance of `phyllo._errors.<class>` with `message` (a plain `ValueError` with
/// it where that module cannot be imported).
fn phyllo_error(class: &str, message: String) -> PyErr {
    Python::attach(|py| {
        let made = py
            .import("phyllo._errors")
            .and_then(|m| m.getattr(class))
            .and_then(|c| c.call1((message.as_str(),)));
        match made {
            Ok(instance) => PyErr::from_value(instance),
            Err(_) => PyValueError::new_err(message),
        }
    })
}

impl From<PyPhylloError> for PyErr {
    fn from(e: PyPhylloError) -> PyErr {
        match e.0 {
            Error::Cancelled => PyKeyboardInterrupt::new_err(e.0.to_string()),
            Error::Internal(_) => PyRuntimeError::new_err(e.0.to_string()),
            Error::InvalidParameter { .. }
            | Error::UnknownPreset { .. }
            | Error::UnknownModel { .. } => phyllo_error("InvalidParameter", e.0.to_string()),
            Error::Parse(_) => phyllo_error("LeafFileError", e.0.to_string()),
        }
    }
}

/// Shorthand: a core error as a Python exception.
pub fn to_py(e: Error) -> PyErr {
    PyPhylloError(e).into()
}
