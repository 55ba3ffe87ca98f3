//! Sweeps: a base scenario × variations × controllers, one row per episode
//! (`stepwise sweep`, `docs/sweep.md`).
//!
//! - [`spec`]: the spec file, dotted-path variations on the scenario's TOML
//!   document, the episode list (index order: base, case, point,
//!   controller, push direction) and its bounds.
//! - [`run`]: episode `i` as a pure function of `(spec, i)`: build, walk (or
//!   bisect the push limit), reduce to an [`EpisodeResult`].
//! - [`table`]: the CSV, the markdown summary, the heatmaps and the HTML page,
//!   all functions of the rows in index order (so any `--jobs` and any
//!   sharding give the same bytes).
//!
//! Units in the rows: foothold costs [–], impulses [N·s], `∫τ²` [N²·m²·s],
//! push limits [N·s], wall times [s] (the only non-deterministic numbers,
//! kept in `timings.csv`).

pub mod run;
pub mod spec;
pub mod table;

pub use run::{EpisodeResult, Status, Timing, run_episode};
pub use spec::{
    Direction, Episode, MAX_EPISODES, MAX_TOTAL_STEPS, Overrides, PushLimitSpec, SweepPlan,
};
pub use table::{Manifest, Outputs, outputs};

use thiserror::Error as ThisError;

/// A sweep error: a bad spec (file, line, key) or inconsistent results.
#[derive(Debug, ThisError, Clone, PartialEq)]
pub enum SweepError {
    /// The spec could not be read or is wrong.
    #[error("{file}{}{}: {message}", line.map(|l| format!(" line {l}")).unwrap_or_default(), key.as_ref().map(|k| format!(": {k}")).unwrap_or_default())]
    Spec {
        file: String,
        line: Option<usize>,
        key: Option<String>,
        message: String,
    },
    /// Results that do not belong together (merge, resume).
    #[error("{what}: {message}")]
    Results { what: String, message: String },
}
