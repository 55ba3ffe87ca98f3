//! Walk reports: the data a walk leaves behind, and a self-contained HTML page
//! that shows it (issue 5).
//!
//! [`ReportData`] is what `stepwise walk` fills in: the model, the terrain
//! cost profile and one [`RunData`] per controller (several with `--compare`).
//! [`render_html`] turns it into one HTML file with the data embedded as JSON
//! and all script and style inline; [`write_html`] writes that file atomically.
//! The page format is described in `docs/report.md`.
//!
//! Conventions (design notes §2): angles in radians from the vertical, world
//! `x` forward/downhill, `y` up, the ramp descends with slope `γ`, and `s` is the
//! distance along the ramp in metres. A point at ramp distance `s` lies at
//! `(s cos γ, −s sin γ)`; the hip is `toe + l (sin θst, cos θst)` and the swing
//! toe is `hip − l (sin θsw, cos θsw)`.
//!
//! Validation happens before rendering: any non-finite number, mismatched
//! lengths or time running backwards is a [`ReportError`] naming the field,
//! e.g. `runs[0].frames[12].theta_st`.

mod html;
pub mod slip;
pub mod walk_files;

pub use html::{Page, render_html, write_html};

use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use thiserror::Error;

/// Everything one report page shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportData {
    /// Page title, e.g. `"stepwise walk — 30 steps on patches.csv"`. Plain text.
    pub title: String,
    /// The walker that was simulated.
    pub model: ModelInfo,
    /// The terrain cost profile along the ground.
    pub terrain: TerrainProfile,
    /// One entry per controller run; several runs share one timeline on the page.
    pub runs: Vec<RunData>,
}

/// The compass-gait parameters the page needs to draw the walker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelInfo {
    /// Leg length `l` [m]. Must be positive.
    pub leg_length_m: f64,
    /// Ramp slope `γ` [rad], positive downhill. Must satisfy `|γ| < π/4`.
    pub slope_rad: f64,
    /// Hip point mass `mh` [kg]. Only shown as text.
    pub hip_mass_kg: f64,
    /// Leg point mass `m` [kg]. Only shown as text.
    pub leg_mass_kg: f64,
    /// Distance `b` from the hip to each leg mass [m]; the page draws the leg
    /// masses there. Must lie in `[0, leg_length_m]`.
    pub leg_mass_from_hip_m: f64,
}

/// Terrain cost sampled along the ground.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TerrainProfile {
    /// Distance along the ramp [m], non-decreasing.
    pub s: Vec<f64>,
    /// Terrain cost at each `s` [dimensionless, ≥ 0 by convention]; same length as `s`.
    pub cost: Vec<f64>,
}

/// One controller run of a walk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunData {
    /// Controller name, e.g. `"unified"`, `"footholds-first"`, `"passive"`.
    pub name: String,
    /// One line on how the run ended, e.g. `"walked 30 steps"` or
    /// `"fell at step 12: hip below ground"`.
    pub outcome: String,
    /// True when the walker fell; the page marks the run in red.
    pub fell: bool,
    /// The continuous trajectory sampled at a fixed rate (60 Hz is plenty;
    /// see [`downsample_frames`]). At least one frame; `t` non-decreasing.
    pub frames: Vec<Frame>,
    /// Where each stance foot stood, in step order.
    pub footholds: Vec<Foothold>,
    /// Each replan's predicted future footholds.
    pub plans: Vec<Plan>,
    /// Pushes, slips, obstacles… applied to the plant.
    pub disturbances: Vec<Disturbance>,
    /// Per-step curves plotted under the animation; series with the same
    /// `name` in different runs share one plot.
    pub series: Vec<Series>,
    /// Rows of the summary table: (quantity, value as text). Rows with the
    /// same quantity in different runs share one table row.
    pub summary: Vec<(String, String)>,
}

/// The walker at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Time since the start of the walk [s].
    pub t: f64,
    /// Index of the step being taken (0 for the first swing).
    pub step: usize,
    /// Stance-toe position, distance along the ramp [m].
    pub stance_toe_s: f64,
    /// Stance-leg angle from the vertical [rad], positive when the hip is
    /// downhill of the stance toe.
    pub theta_st: f64,
    /// Swing-leg angle from the vertical [rad], same sign convention.
    pub theta_sw: f64,
}

/// A foothold that was used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Foothold {
    /// The step during which this foot is the stance foot: foothold `n` is
    /// drawn from the moment frame `step` reaches `n` (foothold 0 is the start).
    pub step: usize,
    /// Position along the ramp [m].
    pub s: f64,
    /// Terrain cost at `s` [dimensionless]; sets the marker colour.
    pub cost: f64,
}

/// One replan's prediction, shown as ghost markers while its step plays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The step at whose start the plan was made; shown while frames of this
    /// step play (or of later steps, until a newer plan exists).
    pub step: usize,
    /// Predicted positions along the ramp [m] of the next stance feet
    /// (steps `step + 1, step + 2, …`).
    pub footholds: Vec<f64>,
}

/// A disturbance applied to the simulated plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Disturbance {
    /// Step during which it acted.
    pub step: usize,
    /// Time since the start of the walk [s]; marked on the timeline and
    /// flashed on the canvas for 0.6 s.
    pub t: f64,
    /// `"push"`, `"slip"`, `"obstacle"`, `"terrain"`, … (free text; the first
    /// three get their own drawing).
    pub kind: String,
    /// Size in the unit of its kind (push: impulse [N·s], positive forward;
    /// slip: stance-toe displacement [m]; otherwise as `label` says).
    pub magnitude: f64,
    /// Text shown beside the marker, e.g. `"push 4 N·s"`.
    pub label: String,
    /// Where along the ground it is [m], if it has a place of its own (an
    /// `obstacle`: the updated feature); the marker is drawn there instead
    /// of at the walker. Omitted from the JSON when `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub s: Option<f64>,
}

/// One per-step curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// Plot title, e.g. `"foothold cost"`.
    pub name: String,
    /// Unit of `y`, e.g. `"rad"`, `"J"`, `"-"`.
    pub unit: String,
    /// Abscissa: the step index (as a number). Same length as `y`.
    pub x: Vec<f64>,
    /// Values.
    pub y: Vec<f64>,
}

/// Why report data could not be rendered or written.
#[derive(Debug, Error)]
pub enum ReportError {
    /// A number is NaN or infinite.
    #[error("{field} is not finite ({value})")]
    NonFinite { field: String, value: f64 },
    /// Two vectors that go together have different lengths.
    #[error("{field}: expected {expected} values (as many as {paired_with}), found {found}")]
    LengthMismatch {
        field: String,
        paired_with: String,
        expected: usize,
        found: usize,
    },
    /// A sequence that must not decrease does (by more than round-off,
    /// `1e-9 · (1 + |previous|)`).
    #[error("{field} decreases at index {index}: {previous} then {value}")]
    Decreasing {
        field: String,
        index: usize,
        previous: f64,
        value: f64,
    },
    /// A list that needs at least one entry has none.
    #[error("{field} is empty")]
    Empty { field: String },
    /// A value outside its documented range.
    #[error("invalid {field} = {value}: {reason}")]
    InvalidValue {
        field: String,
        value: f64,
        reason: &'static str,
    },
    /// The data could not be turned into JSON.
    #[error("cannot serialise the report data: {0}")]
    Json(#[from] serde_json::Error),
    /// The file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn finite(field: impl FnOnce() -> String, value: f64) -> Result<(), ReportError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ReportError::NonFinite {
            field: field(),
            value,
        })
    }
}

fn all_finite(field: &str, values: &[f64]) -> Result<(), ReportError> {
    for (i, &v) in values.iter().enumerate() {
        finite(|| format!("{field}[{i}]"), v)?;
    }
    Ok(())
}

fn non_decreasing(
    field: impl Fn(usize) -> String,
    values: impl Iterator<Item = f64>,
) -> Result<(), ReportError> {
    let mut previous = f64::NEG_INFINITY;
    for (index, value) in values.enumerate() {
        // round-off (e.g. `n * T + T` against `(n + 1) * T`) is not a decrease
        if value < previous - 1e-9 * (1.0 + previous.abs()) {
            return Err(ReportError::Decreasing {
                field: field(index),
                index,
                previous,
                value,
            });
        }
        previous = value;
    }
    Ok(())
}

impl ReportData {
    /// Checks everything the page relies on; the error names the first bad field.
    pub fn validate(&self) -> Result<(), ReportError> {
        let m = &self.model;
        finite(|| "model.leg_length_m".into(), m.leg_length_m)?;
        if m.leg_length_m <= 0.0 {
            return Err(ReportError::InvalidValue {
                field: "model.leg_length_m".into(),
                value: m.leg_length_m,
                reason: "must be positive",
            });
        }
        finite(|| "model.slope_rad".into(), m.slope_rad)?;
        if m.slope_rad.abs() >= std::f64::consts::FRAC_PI_4 {
            return Err(ReportError::InvalidValue {
                field: "model.slope_rad".into(),
                value: m.slope_rad,
                reason: "must satisfy |slope| < pi/4",
            });
        }
        finite(|| "model.hip_mass_kg".into(), m.hip_mass_kg)?;
        finite(|| "model.leg_mass_kg".into(), m.leg_mass_kg)?;
        finite(|| "model.leg_mass_from_hip_m".into(), m.leg_mass_from_hip_m)?;
        if !(0.0..=m.leg_length_m).contains(&m.leg_mass_from_hip_m) {
            return Err(ReportError::InvalidValue {
                field: "model.leg_mass_from_hip_m".into(),
                value: m.leg_mass_from_hip_m,
                reason: "must lie between 0 and the leg length",
            });
        }

        self.terrain.validate()?;

        if self.runs.is_empty() {
            return Err(ReportError::Empty {
                field: "runs".into(),
            });
        }
        for (r, run) in self.runs.iter().enumerate() {
            run.validate(&format!("runs[{r}]"))?;
        }
        Ok(())
    }
}

impl TerrainProfile {
    fn validate(&self) -> Result<(), ReportError> {
        all_finite("terrain.s", &self.s)?;
        all_finite("terrain.cost", &self.cost)?;
        if self.cost.len() != self.s.len() {
            return Err(ReportError::LengthMismatch {
                field: "terrain.cost".into(),
                paired_with: "terrain.s".into(),
                expected: self.s.len(),
                found: self.cost.len(),
            });
        }
        non_decreasing(|i| format!("terrain.s[{i}]"), self.s.iter().copied())
    }
}

/// The checks of a run's footholds, plans, disturbances and series, which
/// both models' pages share.
fn validate_marks<'a>(
    at: &str,
    footholds: &[Foothold],
    plans: &[Plan],
    disturbances: &[Disturbance],
    series: impl Iterator<Item = &'a Series>,
) -> Result<(), ReportError> {
    for (i, f) in footholds.iter().enumerate() {
        finite(|| format!("{at}.footholds[{i}].s"), f.s)?;
        finite(|| format!("{at}.footholds[{i}].cost"), f.cost)?;
    }
    for (i, p) in plans.iter().enumerate() {
        all_finite(&format!("{at}.plans[{i}].footholds"), &p.footholds)?;
    }
    for (i, d) in disturbances.iter().enumerate() {
        finite(|| format!("{at}.disturbances[{i}].t"), d.t)?;
        finite(|| format!("{at}.disturbances[{i}].magnitude"), d.magnitude)?;
        if let Some(x) = d.s {
            finite(|| format!("{at}.disturbances[{i}].s"), x)?;
        }
    }
    for (i, s) in series.enumerate() {
        let x = format!("{at}.series[{i}].x");
        let y = format!("{at}.series[{i}].y");
        all_finite(&x, &s.x)?;
        all_finite(&y, &s.y)?;
        if s.y.len() != s.x.len() {
            return Err(ReportError::LengthMismatch {
                field: y,
                paired_with: x,
                expected: s.x.len(),
                found: s.y.len(),
            });
        }
    }
    Ok(())
}

impl RunData {
    fn validate(&self, at: &str) -> Result<(), ReportError> {
        if self.frames.is_empty() {
            return Err(ReportError::Empty {
                field: format!("{at}.frames"),
            });
        }
        for (i, f) in self.frames.iter().enumerate() {
            let field = |name: &str| format!("{at}.frames[{i}].{name}");
            finite(|| field("t"), f.t)?;
            finite(|| field("stance_toe_s"), f.stance_toe_s)?;
            finite(|| field("theta_st"), f.theta_st)?;
            finite(|| field("theta_sw"), f.theta_sw)?;
        }
        non_decreasing(
            |i| format!("{at}.frames[{i}].t"),
            self.frames.iter().map(|f| f.t),
        )?;
        non_decreasing(
            |i| format!("{at}.frames[{i}].step"),
            self.frames.iter().map(|f| f.step as f64),
        )?;
        validate_marks(
            at,
            &self.footholds,
            &self.plans,
            &self.disturbances,
            self.series.iter(),
        )
    }
}

/// Thins a trajectory for the page: keeps a frame when at least `min_dt`
/// seconds have passed since the last kept one, and always keeps the first
/// and last frame of every step (so impacts are drawn where they happen).
///
/// `min_dt = 1/60` turns a fine integrator output into ~60 Hz playback; a
/// 30-step walk then needs about 1 300 frames (≈ 110 kB of JSON) per run.
/// A `min_dt` that is not positive keeps every frame.
pub fn downsample_frames(frames: &[Frame], min_dt: f64) -> Vec<Frame> {
    let mut kept: Vec<Frame> = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        let first_of_step = i == 0 || frames[i - 1].step != f.step;
        let last_of_step = i + 1 == frames.len() || frames[i + 1].step != f.step;
        let due = kept.last().is_none_or(|k| f.t - k.t >= min_dt);
        if first_of_step || last_of_step || due || min_dt.is_nan() || min_dt <= 0.0 {
            kept.push(*f);
        }
    }
    kept
}
