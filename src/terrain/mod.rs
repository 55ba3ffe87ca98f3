//! Terrain cost maps and local foothold cost models (issue 3; paper §II-A,
//! §III-C eqs. 12–14, Fig. 5).
//!
//! A terrain cost map is a point cloud `{(s_i, c_i)}` along the ground: `s` is
//! the ground distance from the start along the slope [m] and `c ≥ 0` is the
//! cost of stepping there [dimensionless cost units]. From the cloud we build
//!
//! * the **true cost** `c(s)`: a monotone piecewise cubic (PCHIP) through the points, with
//!   analytic `c'(s)` [1/m] and `c''(s)` [1/m²] ([`TerrainMap::cost`],
//!   [`TerrainMap::derivatives`]); this is what the planner reports and what
//!   its line search accepts on;
//! * **local quadratic models** at a foothold `p0` ([`TerrainMap::local_model`]):
//!   the paper's eq. 14, a least-squares quadratic with clamped curvature, or
//!   the clamped second-order expansion of the interpolant ([`LocalModelKind`]).
//!
//! Sources: CSV files (`s,cost`), TOML generators ([`TerrainSpec`]: flat,
//! Gaussian patches, soft no-go bands, a seeded rough field and a
//! height-profile → cost generator), a perception window ([`PerceptionWindow`])
//! and timed map updates ([`MapUpdate`], [`TerrainTimeline`]).
//!
//! ## Symbols and units
//!
//! | symbol | meaning | unit |
//! | --- | --- | --- |
//! | `s` | ground distance along the slope from the start | m |
//! | `c`, `c'`, `c''` | cost and its derivatives along `s` | –, 1/m, 1/m² |
//! | `p`, `p0` | foothold position, expansion point (nominal foothold `x*`) | m |
//! | `h` | local least-squares fit of the cost near `p0` (paper's `h_[n]`) | – |
//! | `zeta` (`ζ`) | slope of the fit at `p0`, `ζ = h'(p0)` | 1/m |
//! | `psi` (`ψ`) | slope amplification of eq. 14, `ψ > 0`, default 1 | – |
//! | `H` | `sign(ζ) ψ h(p0)`, eq. 13 | – |
//! | `w` | fit half-width = `fit_fraction` × nominal step length | m |
//! | `z` | terrain height (height-profile generator), normal to the slope | m |
//!
//! Beyond the data range the map is extended by a **constant** (the value of
//! the first/last point, `c' = c'' = 0`); queries never panic. A NaN query
//! position returns NaN. See `docs/terrain.md` for the formulas.
//!
//! All queries ([`TerrainMap::cost`], [`TerrainMap::derivatives`],
//! [`TerrainMap::local_model`]) are `O(log n)` and allocation-free.

mod generate;
mod heights;
mod interp;
mod local;
mod map;
mod plot;
mod smooth;
mod window;

pub use generate::{
    Feature, FeatureField, Grid, HeightNoise, HeightProfile, HeightProfileCost, MapUpdate,
    TerrainSpec,
};
pub use heights::{HeightFeature, Heights, HeightsSpec, MAX_HEIGHT_POINTS};
pub use local::{FitInfo, LocalModelKind, LocalModelSettings, LocalQuadratic, SparseFallback};
pub use map::TerrainMap;
pub use plot::{Figure, ImageFormat, image_format};
pub use window::{PerceptionWindow, TerrainTimeline, Visible};

use thiserror::Error;

/// Errors of the terrain module. Every variant names where the problem is
/// (file and line, point index, or TOML field) and the offending value.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TerrainError {
    /// A file could not be opened, read or written.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    /// A CSV or TOML document could not be parsed (syntax, missing column,
    /// unknown key, wrong type).
    #[error("{at}: {message}")]
    Parse { at: String, message: String },
    /// A point or generated value is unusable (NaN, infinite, negative cost).
    #[error("{at}: {field} = {} {reason}", crate::numbers::Value(*.value))]
    InvalidValue {
        at: String,
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// Two points share `s` but disagree on the value (`what`: `cost` or
    /// `height`).
    #[error(
        "{at}: s = {s} already given with {what} {first} at {first_at}, now with {what} {second}"
    )]
    ConflictingDuplicate {
        at: String,
        what: &'static str,
        first_at: String,
        s: f64,
        first: f64,
        second: f64,
    },
    /// A map (or a window of one) or a height profile has no points
    /// (`what`: `terrain map` or `height profile`).
    #[error("{origin}: the {what} has no points")]
    Empty { origin: String, what: &'static str },
    /// A feature narrower than the spacing of the positions it is sampled
    /// at: the samples would miss it or blur it into a ramp.
    #[error(
        "{at}{field} = {} m is narrower than {spacing} m: the samples cannot resolve it (widen it or make the spacing finer)",
        crate::numbers::Value(*.value)
    )]
    TooNarrow {
        at: String,
        field: &'static str,
        value: f64,
        /// What sets the spacing and its value [m] (to 9 decimals), as
        /// printed: `grid.spacing = 0.01`.
        spacing: String,
    },
    /// The local fit window holds fewer points than the fit needs and the
    /// settings ask for an error rather than the documented fallback.
    #[error(
        "local fit at p0 = {p0} m: {found} point(s) in [{lo}, {hi}] m, the fit needs at least {needed}"
    )]
    TooFewPoints {
        p0: f64,
        lo: f64,
        hi: f64,
        found: usize,
        needed: usize,
    },
    /// A setting or argument is outside its documented range.
    #[error("invalid {field} = {}: {reason}", crate::numbers::Value(*.value))]
    InvalidParameter {
        field: String,
        value: f64,
        reason: &'static str,
    },
    /// The plotting backend failed.
    #[error("plot: {message}")]
    Plot { message: String },
}

/// A spacing [m] as an error prints it: 9 decimals, trailing zeros cut
/// (a grid's `0.009999999999999787` is its `0.01`).
pub(crate) fn fmt_spacing(spacing: f64) -> String {
    let s = format!("{spacing:.9}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    match s {
        "" | "0" | "-0" => format!("{spacing:e}"),
        s => s.to_string(),
    }
}

impl TerrainError {
    pub(crate) fn param(field: impl Into<String>, value: f64, reason: &'static str) -> Self {
        TerrainError::InvalidParameter {
            field: field.into(),
            value,
            reason,
        }
    }
}

/// `Err` naming `field` unless `v` is finite.
fn finite(field: &str, v: f64) -> Result<(), TerrainError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(TerrainError::param(field, v, "must be a finite number"))
    }
}

/// `Err` naming `field` unless `v` is finite and > 0.
fn positive(field: &str, v: f64) -> Result<(), TerrainError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(TerrainError::param(field, v, "must be a finite number > 0"))
    }
}
