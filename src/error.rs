//! Typed errors. Every variant carries the offending field and value.
//! A fall of the walker is not an error (see `return_map::StepOutcome`).
//!
//! Also [`ensure_fits`], which every input that sets a size goes through
//! (refuse an input — iterations, steps, samples, repeats, grid cells —
//! when what it implies exceeds a documented limit, before any of the work
//! is done). Numbers in messages are shown with [`crate::numbers`].

pub use crate::numbers::{Value, ceil_3_digits, fmt_value};
use thiserror::Error;

/// Largest buffer one input may size [bytes]: 256 MiB. A sweep runs many
/// episodes side by side; one of them must not take the machine's memory.
pub const MAX_BUFFER_BYTES: f64 = 256.0 * 1024.0 * 1024.0;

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
