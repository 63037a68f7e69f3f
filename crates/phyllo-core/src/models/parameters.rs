//! Each model's parameters as a table: key, meaning, unit and the range on which the
//! model is tested (every estimator gives finite results there that agree with each
//! other within their errors). Validation, the documentation and the explorer page all
//! read these tables; there is no second copy of a range.

use crate::error::{check_range, range_text, Result};
use serde::Serialize;

/// One numeric parameter of a leaf model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Parameter {
    /// The key in leaf files (and Python keyword).
    pub key: &'static str,
    /// What it is.
    pub meaning: &'static str,
    /// Its unit (`"-"` for none).
    pub unit: &'static str,
    /// The smallest value allowed.
    pub min: f64,
    /// Whether `min` itself is allowed.
    pub min_inclusive: bool,
    /// The largest value allowed (inclusive).
    pub max: f64,
    /// Whether a leaf file may leave it out (its default then applies).
    pub optional: bool,
}

impl Parameter {
    /// A required parameter in `[min, max]`.
    pub const fn new(
        key: &'static str,
        meaning: &'static str,
        unit: &'static str,
        min: f64,
        max: f64,
    ) -> Parameter {
        Parameter {
            key,
            meaning,
            unit,
            min,
            min_inclusive: true,
            max,
            optional: false,
        }
    }

    /// The same, with `min` excluded.
    pub const fn above(mut self) -> Parameter {
        self.min_inclusive = false;
        self
    }

    /// The same, optional.
    pub const fn optional(mut self) -> Parameter {
        self.optional = true;
        self
    }

    /// `value` if it lies in the range, else the one-line error naming the key.
    pub fn check(&self, value: f64) -> Result<f64> {
        check_range(
            self.key,
            value,
            self.min,
            self.min_inclusive,
            self.max,
            true,
        )
    }

    /// The range in words, as the error messages give it.
    pub fn allowed(&self) -> String {
        range_text(self.min, self.min_inclusive, self.max, true)
    }
}
