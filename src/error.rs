//! Typed errors. Every variant carries the offending field and value.
//! A fall of the walker is not an error (see `return_map::StepOutcome`).

use thiserror::Error;

/// Errors raised when a user-supplied value cannot be used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A parameter is outside its physical or documented range.
    #[error("invalid {field} = {value}: {reason}")]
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
    #[error("control {name} = {value} is outside its bounds [{lower}, {upper}]")]
    ControlOutOfBounds {
        name: &'static str,
        value: f64,
        lower: f64,
        upper: f64,
    },
    /// A terrain map or spec could not be used.
    #[error(transparent)]
    Terrain(#[from] crate::terrain::TerrainError),
    /// A numerical procedure failed to produce a usable result.
    #[error("{what} failed: {reason}")]
    Numerical { what: &'static str, reason: String },
}
