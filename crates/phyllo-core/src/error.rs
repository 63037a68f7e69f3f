//! The one error type of the core. Every message is a single line that names the
//! field, the value and what is allowed, so the CLI can print it as is (exit 2) and the
//! Python bindings can raise it as `ValueError`.

use thiserror::Error;

/// Everything that can go wrong in the core.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// A parameter outside its allowed range (or NaN).
    #[error("invalid {field}: {value} (allowed: {allowed})")]
    InvalidParameter {
        field: String,
        value: String,
        allowed: String,
    },
    /// A preset name that does not exist.
    #[error("unknown preset: {name:?} (allowed: {allowed})")]
    UnknownPreset { name: String, allowed: String },
    /// A model name that does not exist.
    #[error("unknown model: {name:?} (allowed: {allowed})")]
    UnknownModel { name: String, allowed: String },
    /// A leaf description that could not be read (malformed TOML/JSON, unknown key, ...).
    #[error("{0}")]
    Parse(String),
    /// The run was cancelled by the caller (Ctrl-C).
    #[error("cancelled")]
    Cancelled,
}

/// Shorthand for results of the core.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Build an [`Error::InvalidParameter`].
    pub fn invalid(field: &str, value: impl std::fmt::Display, allowed: &str) -> Self {
        Error::InvalidParameter {
            field: field.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }
}

/// Check that `value` is finite and lies in `[lo, hi]` (either bound may be open).
pub fn check_range(
    field: &str,
    value: f64,
    lo: f64,
    lo_inclusive: bool,
    hi: f64,
    hi_inclusive: bool,
) -> Result<f64> {
    let ok_lo = if lo_inclusive {
        value >= lo
    } else {
        value > lo
    };
    let ok_hi = if hi_inclusive {
        value <= hi
    } else {
        value < hi
    };
    if value.is_finite() && ok_lo && ok_hi {
        return Ok(value);
    }
    let lo_s = if lo.is_infinite() {
        String::new()
    } else if lo_inclusive {
        format!(">= {lo}")
    } else {
        format!("> {lo}")
    };
    let hi_s = if hi.is_infinite() {
        String::new()
    } else if hi_inclusive {
        format!("<= {hi}")
    } else {
        format!("< {hi}")
    };
    let allowed = match (lo_s.is_empty(), hi_s.is_empty()) {
        (false, false) => format!("a finite number {lo_s} and {hi_s}"),
        (false, true) => format!("a finite number {lo_s}"),
        (true, false) => format!("a finite number {hi_s}"),
        (true, true) => "a finite number".to_string(),
    };
    Err(Error::invalid(field, value, &allowed))
}
