//! Typed errors. Every variant carries the offending field and value.
//! A fall of the walker is not an error (see `return_map::StepOutcome`).
//!
//! Also the two helpers every error message uses: [`fmt_value`] (numbers a
//! person can read: exponent notation for the very large and very small)
//! and [`ensure_fits`] (refuse an input that sets a size — iterations,
//! steps, samples, repeats, grid cells — when what it implies exceeds a
//! documented limit, before any of the work is done).

use std::fmt;
use thiserror::Error;

/// Largest buffer one input may size [bytes]: 256 MiB. A sweep runs many
/// episodes side by side; one of them must not take the machine's memory.
pub const MAX_BUFFER_BYTES: f64 = 256.0 * 1024.0 * 1024.0;

/// `v` for a message: as Rust prints it when `1e-5 ≤ |v| < 1e9` (or 0,
/// NaN, ±inf), in exponent notation otherwise (`1e308`, not 309 digits).
pub fn fmt_value(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-5..1e9).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `v > 0` rounded up to three significant digits (a limit to quote).
pub fn ceil_3_digits(v: f64) -> f64 {
    let unit = 10f64.powf(v.log10().floor() - 2.0);
    (v / unit).ceil() * unit
}

/// A number shown with [`fmt_value`] (for `{}` in messages).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Value(pub f64);

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&fmt_value(self.0))
    }
}

/// An input that implies more work or memory than its documented limit.
#[derive(Debug, Error, Clone, PartialEq)]
#[error(
    "{field} = {} implies {} {what}, above the limit of {}; {field} = {} fits",
    Value(*.value),
    Value(*.implied),
    Value(*.limit),
    Value(*.fits)
)]
pub struct TooLarge {
    /// The input, as the user names it.
    pub field: &'static str,
    pub value: f64,
    /// What the input implies, with its unit (`"bytes of iteration history"`).
    pub what: String,
    pub implied: f64,
    pub limit: f64,
    /// The value of `field` nearest to `value` that fits (the largest, or
    /// the smallest for a spacing), the other inputs unchanged.
    pub fits: f64,
}

/// `Err` when `implied` (what `value` of `field` implies, a count of
/// `what`) exceeds `limit` or is not a number; `fits` computes the value of
/// `field` that would fit, only when needed. Call it before the work.
pub fn ensure_fits(
    field: &'static str,
    value: f64,
    implied: f64,
    limit: f64,
    what: impl Into<String>,
    fits: impl FnOnce() -> f64,
) -> Result<(), TooLarge> {
    if implied <= limit {
        return Ok(());
    }
    Err(TooLarge {
        field,
        value,
        what: what.into(),
        implied,
        limit,
        fits: fits(),
    })
}

/// Errors raised when a user-supplied value cannot be used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A parameter is outside its physical or documented range.
    #[error("invalid {field} = {}: {reason}", Value(*.value))]
    InvalidParameter {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// A vector has the wrong number of entries.
    #[error("{what}: expected {expected} values, found {found}")]
    DimensionMismatch {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    /// A control lies outside its bounds.
    #[error(
        "control {name} = {} is outside its bounds [{}, {}]",
        Value(*.value),
        Value(*.lower),
        Value(*.upper)
    )]
    ControlOutOfBounds {
        name: &'static str,
        value: f64,
        lower: f64,
        upper: f64,
    },
    /// An input implies more work or memory than its limit.
    #[error(transparent)]
    TooLarge(#[from] TooLarge),
    /// A terrain map or spec could not be used.
    #[error(transparent)]
    Terrain(#[from] crate::terrain::TerrainError),
    /// A numerical procedure failed to produce a usable result.
    #[error("{what} failed: {reason}")]
    Numerical { what: &'static str, reason: String },
}
