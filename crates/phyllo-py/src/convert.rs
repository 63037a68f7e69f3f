//! Values across the boundary, each converted once: Python keyword values into TOML
//! (so that `Leaf(...)` is parsed and validated exactly as a leaf file is), typed
//! arguments (seed, rays, threads, sides, source, estimator, grid, wavelengths) into
//! the core's types with the core's one-line messages, and serialisable core values
//! into Python objects (through JSON text, which keeps the fields in declaration
//! order).

use crate::error::to_py;
use numpy::PyReadonlyArray1;
use phyllo_core::{Error, Estimator, Side, Source};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde::Serialize;

/// Whether `v` is a boolean: Python's `bool` or numpy's `bool_`.
pub fn is_bool(v: &Bound<'_, PyAny>) -> bool {
    v.is_instance_of::<PyBool>()
        || v.get_type()
            .fully_qualified_name()
            .is_ok_and(|n| matches!(n.to_string().as_str(), "numpy.bool" | "numpy.bool_"))
}

/// The repr of `v` for a message.
pub fn repr(v: &Bound<'_, PyAny>) -> String {
    v.repr().map(|r| r.to_string()).unwrap_or_default()
}

/// An integer argument: a Python or numpy integer (not a bool, not a float) from 0 to
/// 2^64 - 1; anything else is `ValueError` naming `field` and `allowed`.
pub fn integer(field: &str, v: &Bound<'_, PyAny>, allowed: &str) -> PyResult<u64> {
    let bad = || to_py(Error::invalid(field, repr(v), allowed));
    if is_bool(v) || v.is_instance_of::<PyFloat>() {
        return Err(bad());
    }
    let index = if v.is_instance_of::<PyInt>() {
        v.clone()
    } else {
        // numpy integers and anything with `__index__`.
        v.py()
            .import("operator")?
            .call_method1("index", (v,))
            .map_err(|_| bad())?
    };
    index.extract::<u64>().map_err(|_| bad())
}

/// A boolean argument: `bool` or numpy's `bool_`.
pub fn boolean(field: &str, v: &Bound<'_, PyAny>) -> PyResult<bool> {
    if is_bool(v) {
        return v.is_truthy();
    }
    Err(to_py(Error::invalid(field, repr(v), "True or False")))
}

macro_rules! argument {
    ($(#[$doc:meta])* $name:ident($t:ty), |$v:ident| $body:expr) => {
        $(#[$doc])*
        pub struct $name(pub $t);
        impl<'a, 'py> FromPyObject<'a, 'py> for $name {
            type Error = PyErr;
            fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
                let $v: &Bound<'py, PyAny> = &obj.to_owned();
                Ok($name($body?))
            }
        }
    };
}

fn text<'py>(field: &str, v: &Bound<'py, PyAny>, allowed: &str) -> PyResult<String> {
    v.cast::<PyString>()
        .map_err(|_| to_py(Error::invalid(field, repr(v), allowed)))?
        .extract::<String>()
}

argument!(
    /// `seed`: an integer from 0 to 2^64 - 1.
    Seed(u64),
    |v| integer("seed", v, "an integer from 0 to 2^64 - 1")
);

argument!(
    /// `rays`: an integer from 1 to 10^12.
    Rays(u64),
    |v| integer("rays", v, "an integer from 1 to 10^12 (per side and wavelength)")
        .and_then(|n| phyllo_core::measurement::check_rays("rays", n).map_err(to_py))
);

argument!(
    /// `threads`: an integer from 1 to 1024.
    Threads(usize),
    |v| integer("threads", v, "an integer from 1 to 1024 (default: all cores)")
        .and_then(|n| phyllo_core::options::check_threads(n).map_err(to_py))
);

argument!(
    /// `grid`: a multiple of 4 from 8 to 256.
    Grid(usize),
    |v| integer("grid", v, "a multiple of 4 from 8 to 256").and_then(|n| {
        phyllo_core::exact::check_grid(usize::try_from(n).unwrap_or(usize::MAX)).map_err(|_| {
            to_py(Error::invalid("grid", n, "a multiple of 4 from 8 to 256"))
        })
    })
);

argument!(
    /// `side`: `"adaxial"`, `"abaxial"` or `"both"`.
    Sides(Vec<Side>),
    |v| text("side", v, "\"adaxial\", \"abaxial\" or \"both\"")
        .and_then(|s| Side::parse_many(&s).map_err(to_py))
);

argument!(
    /// `source`: `"disk"` or `"collimated"`.
    SourceArg(Source),
    |v| text("source", v, "\"disk\" or \"collimated\"")
        .and_then(|s| s.parse::<Source>().map_err(to_py))
);

argument!(
    /// `estimator`: `"analog"`, `"white"` or `"exact"`.
    EstimatorArg(Estimator),
    |v| text("estimator", v, "\"analog\", \"white\" or \"exact\"")
        .and_then(|s| s.parse::<Estimator>().map_err(to_py))
);

argument!(
    /// A boolean flag (`roulette`).
    Roulette(bool),
    |v| boolean("roulette", v)
);

/// A finite number for `field` (a Python or numpy number, not a bool).
pub fn number(field: &str, v: &Bound<'_, PyAny>, allowed: &str) -> PyResult<f64> {
    let bad = || to_py(Error::invalid(field, repr(v), allowed));
    if is_bool(v) || v.is_instance_of::<PyString>() {
        return Err(bad());
    }
    v.extract::<f64>().map_err(|_| bad())
}

/// The spectrophotometer of the Python arguments `source` (default the disk emitter)
/// and `incidence_deg` (degrees in [0, 90), default 8; `None` takes the default).
pub fn spectrophotometer(
    source: Option<SourceArg>,
    incidence_deg: Option<&Bound<'_, PyAny>>,
) -> PyResult<phyllo_core::Spectrophotometer> {
    let incidence_deg = match incidence_deg.filter(|v| !v.is_none()) {
        Some(v) => number("incidence_deg", v, "degrees in [0, 90)")?,
        None => phyllo_core::options::DEFAULT_INCIDENCE_DEG,
    };
    phyllo_core::Spectrophotometer::new(source.map_or(Source::Disk, |s| s.0), incidence_deg)
        .map_err(to_py)
}

/// Numbers from a number, a sequence or a 1-D array, or a `"START:END:STEP"` /
/// `"450,550"` string; `field` names them in errors.
pub fn numbers(field: &str, v: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let allowed = "a number, a 1-D sequence of numbers, or \"START:END:STEP\"";
    if let Ok(s) = v.cast::<PyString>() {
        return phyllo_core::options::parse_wavelengths(&s.extract::<String>()?)
            .map_err(|e| to_py(rename(e, field)));
    }
    if is_bool(v) {
        return Err(to_py(Error::invalid(field, repr(v), allowed)));
    }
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
    v.extract::<f64>()
        .map(|w| vec![w])
        .map_err(|_| to_py(Error::invalid(field, repr(v), allowed)))
}

/// `e` with its field renamed to `field` (the argument the user gave).
pub fn rename(e: Error, field: &str) -> Error {
    match e {
        Error::InvalidParameter { value, allowed, .. } => Error::InvalidParameter {
            field: field.to_string(),
            value,
            allowed,
        },
        e => e,
    }
}

/// A core error with the names of the Python keyword arguments: the policy's
/// `wavelengths` and `roulette` are `wavelengths_nm` and `roulette` here.
pub fn rename_user(e: Error) -> Error {
    match &e {
        Error::InvalidParameter { field, .. } if field == "wavelengths" => {
            rename(e, "wavelengths_nm")
        }
        _ => e,
    }
}

/// One Python value as a TOML value; `field` names it in the error message.
pub fn py_to_toml(field: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    // bool before int: Python's bool is an int.
    if is_bool(v) {
        return Ok(toml::Value::Boolean(v.is_truthy()?));
    }
    if let Ok(f) = v.cast::<PyFloat>() {
        return Ok(toml::Value::Float(f.value()));
    }
    if v.is_instance_of::<PyInt>() {
        return match v.extract::<i64>() {
            Ok(i) => Ok(toml::Value::Integer(i)),
            Err(_) => Err(to_py(Error::invalid(
                field,
                repr(v),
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
        repr(v),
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
        .map_err(|e| to_py(Error::Internal(format!("cannot serialise: {e}"))))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A Python object (dicts, lists, numbers, strings, numpy arrays) as a JSON value.
pub fn from_python(v: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    let py = v.py();
    let default = py
        .import("builtins")?
        .getattr("eval")?
        .call1(("lambda o: o.tolist() if hasattr(o, 'tolist') else str(o)",))?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("default", default)?;
    let text: String = py
        .import("json")?
        .call_method("dumps", (v,), Some(&kwargs))?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| to_py(Error::Parse(format!("invalid result: {e}"))))
}
