//! The one error type of the core. Every message is a single line that names the
//! field, the value and what is allowed, so the CLI can print it as is (exit 2) and the
//! Python bindings can raise it as `ValueError`. A value is echoed in at most
//! [`MAX_ECHO`] characters, and numbers in their shortest form.

use thiserror::Error;

/// The longest echo of a bad value in a message, characters.
pub const MAX_ECHO: usize = 80;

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
    #[error("unknown preset: {name} (allowed: {allowed})")]
    UnknownPreset { name: String, allowed: String },
    /// A model name that does not exist.
    #[error("unknown model: {name} (allowed: {allowed})")]
    UnknownModel { name: String, allowed: String },
    /// A leaf description that could not be read (malformed TOML/JSON, unknown key, ...).
    #[error("{0}")]
    Parse(String),
    /// The run was cancelled by the caller (Ctrl-C).
    #[error("cancelled")]
    Cancelled,
    /// A result the core cannot vouch for (a non-finite value): a defect, not bad input.
    #[error("internal error: {0}")]
    Internal(String),
}

/// Shorthand for results of the core.
pub type Result<T> = std::result::Result<T, Error>;

/// `text` cut to [`MAX_ECHO`] characters (with `...` where it was cut), on one line.
pub fn echo(text: &str) -> String {
    let one_line: String = text
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    if one_line.chars().count() <= MAX_ECHO {
        return one_line;
    }
    let cut: String = one_line.chars().take(MAX_ECHO - 3).collect();
    format!("{cut}...")
}

/// `text` on one line: control characters (a newline in a key read from a file, say)
/// become spaces.
pub fn one_line(text: &str) -> String {
    text.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

/// A string as a message quotes it: `"text"`, cut to [`MAX_ECHO`] characters.
pub fn quoted(text: &str) -> String {
    echo(&format!("{text:?}"))
}

/// A number in its shortest readable form: Rust's shortest round-trip digits, or
/// scientific notation where those would be long (`1e-308`, not 300 digits).
pub fn number(v: f64) -> String {
    let plain = format!("{v}");
    if plain.len() <= 16 {
        plain
    } else {
        format!("{v:e}")
    }
}

impl Error {
    /// Build an [`Error::InvalidParameter`]; the value is echoed in at most
    /// [`MAX_ECHO`] characters.
    pub fn invalid(field: &str, value: impl std::fmt::Display, allowed: &str) -> Self {
        Error::InvalidParameter {
            field: field.to_string(),
            value: echo(&value.to_string()),
            allowed: allowed.to_string(),
        }
    }

    /// An [`Error::Parse`] of `text` made one line.
    pub fn parse(text: impl AsRef<str>) -> Self {
        Error::Parse(one_line(text.as_ref()))
    }

    /// [`Error::invalid`] for a number.
    pub fn invalid_number(field: &str, value: f64, allowed: &str) -> Self {
        Error::invalid(field, number(value), allowed)
    }
}

/// Check that `value` is finite and lies in `[lo, hi]` (either bound may be open).
#[inline]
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
    Err(Error::invalid_number(
        field,
        value,
        &range_text(lo, lo_inclusive, hi, hi_inclusive),
    ))
}

/// What [`check_range`] allows, in words.
pub fn range_text(lo: f64, lo_inclusive: bool, hi: f64, hi_inclusive: bool) -> String {
    let lo_s = if lo.is_infinite() {
        String::new()
    } else if lo_inclusive {
        format!(">= {}", number(lo))
    } else {
        format!("> {}", number(lo))
    };
    let hi_s = if hi.is_infinite() {
        String::new()
    } else if hi_inclusive {
        format!("<= {}", number(hi))
    } else {
        format!("< {}", number(hi))
    };
    match (lo_s.is_empty(), hi_s.is_empty()) {
        (false, false) => format!("a finite number {lo_s} and {hi_s}"),
        (false, true) => format!("a finite number {lo_s}"),
        (true, false) => format!("a finite number {hi_s}"),
        (true, true) => "a finite number".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_values_are_cut_and_numbers_are_short() {
        let e = Error::invalid("preset", "x".repeat(1_000_000), "a name");
        assert!(e.to_string().len() < 150, "{}", e.to_string().len());
        assert_eq!(number(1e-308), "1e-308");
        assert_eq!(number(0.001), "0.001");
        assert_eq!(number(43.62), "43.62");
        let e = check_range("t", 5e-324, 1.0, true, 2.0, true).unwrap_err();
        assert!(e.to_string().contains("5e-324"), "{e}");
        assert!(!echo("a\nb").contains('\n'));
    }
}
