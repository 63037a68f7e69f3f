//! Values across the boundary: Python keyword values into TOML (so that `Leaf(...)`
//! is parsed and validated exactly as a leaf file is) and serialisable core values into
//! Python objects (through JSON text, which keeps the fields in declaration order).

use crate::error::to_py;
use phyllo_core::Error;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde::Serialize;

/// One Python value as a TOML value; `field` names it in the error message.
pub fn py_to_toml(field: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    // bool before int: Python's bool is an int.
    if let Ok(b) = v.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if let Ok(f) = v.cast::<PyFloat>() {
        return Ok(toml::Value::Float(f.value()));
    }
    if v.is_instance_of::<PyInt>() {
        return match v.extract::<i64>() {
            Ok(i) => Ok(toml::Value::Integer(i)),
            Err(_) => Err(to_py(Error::invalid(
                field,
                v.repr()?,
                "a number that fits in 64 bits",
            ))),
        };
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml::Value::String(s.extract::<String>()?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items = v
            .try_iter()?
            .map(|x| py_to_toml(field, &x?))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(toml::Value::Table(kwargs_to_table(Some(d))?));
    }
    // Other numbers (numpy scalars, Fraction, ...) through `__float__`.
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(to_py(Error::invalid(
        field,
        v.repr()?,
        "a number, a string, a boolean or a list of them",
    )))
}

/// Keyword arguments as a TOML table; `None` values are left out (as an absent key).
pub fn kwargs_to_table(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<toml::Table> {
    let mut table = toml::Table::new();
    if let Some(d) = kwargs {
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            if v.is_none() {
                continue;
            }
            let value = py_to_toml(&key, &v)?;
            table.insert(key, value);
        }
    }
    Ok(table)
}

/// A serialisable core value as Python objects (dicts keep the field order).
pub fn to_python<'py>(py: Python<'py>, value: &impl Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| to_py(Error::Parse(format!("cannot serialise: {e}"))))?;
    py.import("json")?.call_method1("loads", (text,))
}
