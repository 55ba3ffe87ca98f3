//! Scenarios: one TOML file holding everything a walk needs — model
//! parameters and bounds, the terrain (with timed updates), the perception
//! window and local model, cost weights, horizon and number of steps,
//! planner and solver settings, disturbances, plant mismatch, noise, seed.
//!
//! Every table rejects unknown keys; values are range-checked after parsing.
//! Errors name the file, the line and the key ([`ScenarioError`]), e.g.
//! `bad.toml line 4: walk.horizon = 0: must be at least 1 step`.
//! Relative paths (terrain CSV files) resolve against the scenario's folder.
//!
//! The embedded scenarios ([`DEFAULT`], [`PAPER`]) are `scenarios/*.toml`.
//! See `docs/mpc.md` for the format with every key, unit and default.

use crate::baseline::FootholdsFirstSettings;
use crate::cost::WalkingCostSettings;
use crate::error::Error;
use crate::gait::Walker;
use crate::ilqr::{Settings as SolverSettings, Tail};
use crate::integrate::Settings;
use crate::linearize::Linearizer;
use crate::models::compass_gait::{ControlBounds, Params};
use crate::mpc::{
    Disturbances, MpcSettings, PlanFrom, Plant, Push, ReactionSettings, SensorNoise, Slip,
    TerrainGround, WalkSetup,
};
use crate::planner::PlannerSettings;
use crate::terrain::{LocalModelSettings, PerceptionWindow, TerrainError, TerrainSpec};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use thiserror::Error as ThisError;

/// The default walk: 3° slope, cost patches on the passive footholds,
/// 30 steps, one hip push, one obstacle revealed late.
pub const DEFAULT: &str = include_str!("../scenarios/default.toml");
/// The paper's 10-step open-loop experiment (Fig. 7–8).
pub const PAPER: &str = include_str!("../scenarios/paper.toml");

/// The comment that opens `scenarios/paper.toml`'s closing `[local_model]`
/// section (see [`Scenario::paper_with_default_planner`]).
const PAPER_LOCAL_MODEL: &str = "\n# The paper's local foothold model";

/// A scenario error: where (file, line, key) and why.
#[derive(Debug, ThisError, Clone, PartialEq)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: {message}")]
    Io { file: String, message: String },
    /// TOML syntax, an unknown key, a wrong type, a missing key.
    #[error("{file}{}{}: {message}", line.map(|l| format!(" line {l}")).unwrap_or_default(), key.as_ref().map(|k| format!(": {k}")).unwrap_or_default())]
    Parse {
        file: String,
        line: Option<usize>,
        key: Option<String>,
        message: String,
    },
    /// A value outside its range.
    #[error("{file}{}: {key} = {value}: {reason}", line.map(|l| format!(" line {l}")).unwrap_or_default())]
    Invalid {
        file: String,
        line: Option<usize>,
        key: String,
        value: String,
        reason: String,
    },
    /// The terrain could not be built (missing CSV file, bad feature …).
    #[error("{file}: terrain: {source}")]
    Terrain { file: String, source: TerrainError },
    /// The model has no passive gait or another model-level problem.
    #[error("{file}: {source}")]
    Model { file: String, source: Error },
}

/// `[walk]`: the receding-horizon loop.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct WalkSpec {
    /// Steps to walk. Default 30.
    pub steps: usize,
    /// Look-ahead N [steps]. Default 10.
    pub horizon: usize,
    /// `"zero"` (passive) or `"repeat_last"`. Default `"zero"`.
    pub tail: TailName,
    /// `"measured"` or `"predicted"`. Default `"measured"`.
    pub plan_from: PlanFrom,
    /// Trajectory sampling rate [Hz]. Default 60.
    pub frame_rate: f64,
    /// Recovery tolerance [rad, rad/s]. Default 0.02.
    pub recovery_tolerance: f64,
    /// The unified controller re-chooses its gains within a pushed step.
    /// Default: [`ReactionSettings::default`]'s `enabled`.
    pub react_within_step: bool,
    /// From the push to the moment the new gains act [s], in [0, 1]. Default 0.02.
    pub push_detection_delay: f64,
    /// Candidate gains evaluated per reaction, in 1..=10000. Default 60.
    pub reaction_evaluations: usize,
    /// Extra iLQR starts when every other guess falls at a touchdown. Default true.
    pub recovery_guesses: bool,
    /// Gain of the model-error estimate (offset-free MPC), in [0, 1]. Default 0 (off).
    pub model_error_gain: f64,
}

impl Default for WalkSpec {
    fn default() -> Self {
        let m = MpcSettings::default();
        WalkSpec {
            steps: m.steps,
            horizon: m.horizon,
            tail: TailName::Zero,
            plan_from: m.plan_from,
            frame_rate: m.frame_rate,
            recovery_tolerance: m.recovery_tolerance,
            react_within_step: m.reaction.enabled,
            push_detection_delay: m.reaction.detection_delay,
            reaction_evaluations: m.reaction.max_evaluations,
            recovery_guesses: m.reaction.recovery_guesses,
            model_error_gain: m.model_error_gain,
        }
    }
}

/// How the shifted plan's last stage is filled.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TailName {
    Zero,
    RepeatLast,
}

/// `[start]`: the initial state.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct StartSpec {
    /// Where the first stance foot stands [m]. Default 0.
    pub first_foothold: f64,
    /// Offset from the passive gait's `[θst, θ̇st, θ̇sw]` [rad, rad/s, rad/s]. Default 0.
    pub offset: [f64; 3],
}

impl Default for StartSpec {
    fn default() -> Self {
        StartSpec {
            first_foothold: 0.0,
            offset: [0.0; 3],
        }
    }
}

/// `[planner]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSpec {
    /// `"analytic"`, `"forward_difference"`, `"central_difference"`, `"dual"`. Default analytic.
    pub linearizer: Linearizer,
    /// Planner integrator. Default [`Settings::fast`] (DOP853, rtol = atol = 1e-7).
    pub integrator: Settings,
    /// Smallest mid-stance clearance of a planned step [rad]. Default 0.01.
    pub clearance_margin: f64,
    /// Smallest forward rate of a planned stance leg behind the vertical
    /// [rad/s]. Default 0.2.
    pub stance_speed_margin: f64,
    /// Clearance where the viability penalty starts [rad]. Default 0.05.
    pub clearance_soft_margin: f64,
    /// Stance speed where the viability penalty starts [rad/s]. Default 0.35.
    pub stance_speed_soft_margin: f64,
    /// Weight of the viability penalty [–]. Default 10.
    pub viability_weight: f64,
}

impl Default for PlannerSpec {
    fn default() -> Self {
        let p = PlannerSettings::default();
        PlannerSpec {
            linearizer: p.linearizer,
            integrator: p.integrator,
            clearance_margin: p.clearance_margin,
            stance_speed_margin: p.stance_speed_margin,
            clearance_soft_margin: p.clearance_soft_margin,
            stance_speed_soft_margin: p.stance_speed_soft_margin,
            viability_weight: p.viability_weight,
        }
    }
}

/// `[solver]`: the iLQR settings most worth changing (others at defaults).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    pub max_iterations: usize,
    pub cost_tolerance: f64,
    pub gradient_tolerance: f64,
    pub expected_reduction_tolerance: f64,
    pub mu_init: f64,
    pub mu_max: f64,
    pub step_min: f64,
}

impl Default for SolverSpec {
    fn default() -> Self {
        let s = SolverSettings::default();
        SolverSpec {
            max_iterations: s.max_iterations,
            cost_tolerance: s.cost_tolerance,
            gradient_tolerance: s.gradient_tolerance,
            expected_reduction_tolerance: s.expected_reduction_tolerance,
            mu_init: s.mu_init,
            mu_max: s.mu_max,
            step_min: s.step_min,
        }
    }
}

/// `[cost]`: the walking cost's weights (see `docs/planner.md`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CostSpec {
    pub q_theta_st: f64,
    pub q_theta_dot_st: f64,
    pub q_theta_dot_sw: f64,
    pub r_impulse: f64,
    pub r_kp: f64,
    pub r_kd: f64,
    pub w_terrain: f64,
    pub final_weight: f64,
    pub terrain_curvature_floor: f64,
}

impl Default for CostSpec {
    fn default() -> Self {
        let c = WalkingCostSettings::default();
        CostSpec {
            q_theta_st: c.q_theta_st,
            q_theta_dot_st: c.q_theta_dot_st,
            q_theta_dot_sw: c.q_theta_dot_sw,
            r_impulse: c.r_impulse,
            r_kp: c.r_kp,
            r_kd: c.r_kd,
            w_terrain: c.w_terrain,
            final_weight: c.final_weight,
            terrain_curvature_floor: c.terrain_curvature_floor,
        }
    }
}

/// `[plant]`: the simulated robot. Unset parameters are the model's.
#[derive(Clone, Debug, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSpec {
    pub m: Option<f64>,
    pub mh: Option<f64>,
    pub l: Option<f64>,
    pub b: Option<f64>,
    pub g: Option<f64>,
    pub slope: Option<f64>,
    /// Plant integrator. Default rtol = atol = 1e-12.
    pub integrator: Option<Settings>,
}

/// `[noise]`: Gaussian sensor noise (seeded by the scenario's `seed`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// Standard deviations of `[θst, θ̇st, θ̇sw, p]` [rad, rad/s, rad/s, m].
    pub std: [f64; 4],
}

/// `[baselines]`.
#[derive(Clone, Debug, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct BaselinesSpec {
    pub footholds_first: FootholdsFirstSettings,
}

/// A whole scenario file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Shown in titles. Default "scenario".
    #[serde(default = "default_name")]
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Seed of every random choice (sensor noise). Default 0.
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub walk: WalkSpec,
    #[serde(default)]
    pub start: StartSpec,
    /// Model parameters (Drake's defaults).
    #[serde(default)]
    pub model: Params,
    #[serde(default)]
    pub bounds: ControlBounds,
    #[serde(default)]
    pub cost: CostSpec,
    #[serde(default)]
    pub planner: PlannerSpec,
    #[serde(default)]
    pub solver: SolverSpec,
    /// The terrain cost map (terrain module's spec, with `[[terrain.updates]]`).
    #[serde(default)]
    pub terrain: TerrainSpec,
    /// Perception window; absent = the planner sees the whole map.
    pub perception: Option<PerceptionWindow>,
    /// Local foothold model; `nominal_step` defaults to the passive step.
    pub local_model: Option<LocalModelToml>,
    #[serde(default)]
    pub plant: PlantSpec,
    #[serde(default)]
    pub pushes: Vec<Push>,
    #[serde(default)]
    pub slips: Vec<Slip>,
    pub noise: Option<NoiseSpec>,
    #[serde(default)]
    pub baselines: BaselinesSpec,
    /// `[estimator]`: the unified controller's parameter estimate and margins.
    #[serde(default)]
    pub estimator: crate::estimate::EstimatorSettings,
}

/// `[local_model]`: [`LocalModelSettings`] whose `nominal_step` may be left
/// out (then: the passive gait's step length).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LocalModelToml {
    pub model: Option<crate::terrain::LocalModelKind>,
    pub nominal_step: Option<f64>,
    pub fit_fraction: Option<f64>,
    pub min_curvature: Option<f64>,
    pub min_points: Option<usize>,
    pub max_points: Option<usize>,
}

fn default_name() -> String {
    "scenario".into()
}

/// A scenario ready to walk.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub spec: ScenarioSpec,
    /// Where it came from (`<default>` for the embedded one).
    pub file: String,
    pub setup: WalkSetup,
    pub ground: TerrainGround,
    pub footholds_first: FootholdsFirstSettings,
}

/// The 1-based line of byte offset `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text[..at.min(text.len())].matches('\n').count() + 1
}

/// The line and the key written at a parse error's span, if any.
fn key_at(text: &str, at: usize) -> (usize, Option<String>) {
    let line = line_of(text, at);
    let src = text.lines().nth(line - 1).unwrap_or("");
    let key = src
        .split_once('=')
        .map(|(k, _)| k.trim().trim_matches('"').to_string())
        .filter(|k| !k.is_empty());
    (line, key)
}

/// Find the line of dotted `key` (`walk.horizon`, `pushes[1].time`, `seed`)
/// by following table headers. `None` when the key is not written (a default).
pub fn locate(text: &str, key: &str) -> Option<usize> {
    let (table, leaf) = match key.rsplit_once('.') {
        Some((t, l)) => (t.to_string(), l),
        None => (String::new(), key),
    };
    let (table_name, index) = match table.split_once('[') {
        Some((name, rest)) => (
            name.to_string(),
            rest.trim_end_matches(']').parse::<usize>().ok(),
        ),
        None => (table.clone(), None),
    };
    let mut current = String::new();
    let mut counts: std::collections::HashMap<String, usize> = Default::default();
    let mut current_index: Option<usize> = None;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(h) = line.strip_prefix("[[").and_then(|l| l.split("]]").next()) {
            let h = h.trim().to_string();
            let c = counts.entry(h.clone()).or_insert(0);
            current_index = Some(*c);
            *c += 1;
            current = h;
            continue;
        }
        if let Some(h) = line.strip_prefix('[').and_then(|l| l.split(']').next()) {
            current = h.trim().to_string();
            current_index = None;
            continue;
        }
        let Some((k, _)) = line.split_once('=') else {
            continue;
        };
        let k = k.trim().trim_matches('"');
        let in_table = current == table_name && (index.is_none() || index == current_index);
        if in_table && k == leaf {
            return Some(i + 1);
        }
        // Dotted or inline form: `walk.horizon = …` at the top, or `leaf` inside an inline table.
        if current.is_empty() && k == key {
            return Some(i + 1);
        }
        if current.is_empty() && k == table_name && line.contains(&format!("{leaf} =")) {
            return Some(i + 1);
        }
    }
    None
}

impl Scenario {
    /// The embedded default scenario.
    pub fn default_scenario() -> Result<Scenario, ScenarioError> {
        Scenario::from_str(DEFAULT, "<default>", Path::new("."))
    }

    /// The embedded paper experiment, with the paper's eq. 14 local terrain model.
    pub fn paper() -> Result<Scenario, ScenarioError> {
        Scenario::from_str(PAPER, "<paper>", Path::new("."))
    }

    /// The paper experiment with the library's default planner: the same
    /// file without its closing `[local_model]` section (eq. 14), so the
    /// exact-slope default applies.
    pub fn paper_with_default_planner() -> Result<Scenario, ScenarioError> {
        let text = PAPER
            .find(PAPER_LOCAL_MODEL)
            .map_or(PAPER, |cut| &PAPER[..cut]);
        Scenario::from_str(text, "<paper, default planner>", Path::new("."))
    }

    /// Read and build a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            file: file.clone(),
            message: e.to_string(),
        })?;
        let dir = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        Scenario::from_str(&text, &file, &dir)
    }

    /// Parse, check and build. `file` names the source in errors; relative
    /// paths resolve against `base_dir`.
    pub fn from_str(text: &str, file: &str, base_dir: &Path) -> Result<Scenario, ScenarioError> {
        let spec: ScenarioSpec = toml::from_str(text).map_err(|e| {
            let (line, key) = match e.span() {
                Some(sp) => {
                    let (l, k) = key_at(text, sp.start);
                    (Some(l), k)
                }
                None => (None, None),
            };
            ScenarioError::Parse {
                file: file.into(),
                line,
                key,
                message: e.message().trim().replace('\n', " "),
            }
        })?;
        let invalid = |key: &str, value: String, reason: &str| ScenarioError::Invalid {
            file: file.into(),
            line: locate(text, key),
            key: key.into(),
            value,
            reason: reason.into(),
        };
        // Named keys for library errors that carry a field name.
        let from_error = |table: &str, e: Error| match e {
            Error::InvalidParameter {
                field,
                value,
                reason,
            } => {
                let key = if table.is_empty() {
                    field.to_string()
                } else {
                    format!("{table}.{field}")
                };
                invalid(&key, value.to_string(), reason)
            }
            other => ScenarioError::Model {
                file: file.into(),
                source: other,
            },
        };
        let w = &spec.walk;
        if w.horizon == 0 {
            return Err(invalid(
                "walk.horizon",
                "0".into(),
                "must be at least 1 step",
            ));
        }
        if w.horizon > 100 {
            return Err(invalid(
                "walk.horizon",
                w.horizon.to_string(),
                "absurd: at most 100 steps of look-ahead",
            ));
        }
        for (key, value, max, unit) in [
            (
                "planner.clearance_margin",
                spec.planner.clearance_margin,
                0.5,
                " rad",
            ),
            (
                "planner.stance_speed_margin",
                spec.planner.stance_speed_margin,
                2.0,
                " rad/s",
            ),
            (
                "planner.clearance_soft_margin",
                spec.planner.clearance_soft_margin,
                0.5,
                " rad",
            ),
            (
                "planner.stance_speed_soft_margin",
                spec.planner.stance_speed_soft_margin,
                2.0,
                " rad/s",
            ),
            (
                "planner.viability_weight",
                spec.planner.viability_weight,
                1e6,
                "",
            ),
        ] {
            if !(value.is_finite() && (0.0..=max).contains(&value)) {
                return Err(invalid(
                    key,
                    value.to_string(),
                    &format!("must be in [0, {max}]{unit}"),
                ));
            }
        }
        for (key, soft, hard_key, hard) in [
            (
                "planner.clearance_soft_margin",
                spec.planner.clearance_soft_margin,
                "planner.clearance_margin",
                spec.planner.clearance_margin,
            ),
            (
                "planner.stance_speed_soft_margin",
                spec.planner.stance_speed_soft_margin,
                "planner.stance_speed_margin",
                spec.planner.stance_speed_margin,
            ),
        ] {
            if soft < hard {
                return Err(invalid(
                    key,
                    soft.to_string(),
                    &format!("must be at least {hard_key} ({hard})"),
                ));
            }
        }
        if w.steps == 0 || w.steps > 10_000 {
            return Err(invalid(
                "walk.steps",
                w.steps.to_string(),
                "must be in 1..=10000",
            ));
        }
        spec.model.validate().map_err(|e| from_error("model", e))?;
        let cost = WalkingCostSettings {
            q_theta_st: spec.cost.q_theta_st,
            q_theta_dot_st: spec.cost.q_theta_dot_st,
            q_theta_dot_sw: spec.cost.q_theta_dot_sw,
            r_impulse: spec.cost.r_impulse,
            r_kp: spec.cost.r_kp,
            r_kd: spec.cost.r_kd,
            w_terrain: spec.cost.w_terrain,
            final_weight: spec.cost.final_weight,
            terrain_curvature_floor: spec.cost.terrain_curvature_floor,
        };
        cost.validate().map_err(|e| from_error("cost", e))?;
        let sv = &spec.solver;
        let solver = SolverSettings {
            max_iterations: sv.max_iterations,
            cost_tolerance: sv.cost_tolerance,
            gradient_tolerance: sv.gradient_tolerance,
            expected_reduction_tolerance: sv.expected_reduction_tolerance,
            mu_init: sv.mu_init,
            mu_max: sv.mu_max,
            step_min: sv.step_min,
            ..SolverSettings::default()
        };
        solver
            .validate()
            .map_err(|e| from_error("solver", e.into()))?;
        let settings = MpcSettings {
            horizon: w.horizon,
            steps: w.steps,
            tail: match w.tail {
                TailName::Zero => Tail::Zero,
                TailName::RepeatLast => Tail::RepeatLast,
            },
            plan_from: w.plan_from,
            solver,
            planner: PlannerSettings {
                integrator: spec.planner.integrator,
                linearizer: spec.planner.linearizer,
                clearance_margin: spec.planner.clearance_margin,
                stance_speed_margin: spec.planner.stance_speed_margin,
                clearance_soft_margin: spec.planner.clearance_soft_margin,
                stance_speed_soft_margin: spec.planner.stance_speed_soft_margin,
                viability_weight: spec.planner.viability_weight,
            },
            cost,
            frame_rate: w.frame_rate,
            recovery_tolerance: w.recovery_tolerance,
            reaction: ReactionSettings {
                enabled: w.react_within_step,
                detection_delay: w.push_detection_delay,
                max_evaluations: w.reaction_evaluations,
                recovery_guesses: w.recovery_guesses,
            },
            model_error_gain: w.model_error_gain,
            estimator: spec.estimator,
        };
        settings.validate().map_err(|e| from_error("walk", e))?;
        for (i, p) in spec.pushes.iter().enumerate() {
            if !(p.time.is_finite() && (0.0..=3.0).contains(&p.time)) {
                return Err(invalid(
                    &format!("pushes[{i}].time"),
                    p.time.to_string(),
                    "must be in [0, 3] s",
                ));
            }
            if !(p.impulse.is_finite() && p.impulse.abs() <= 1000.0) {
                return Err(invalid(
                    &format!("pushes[{i}].impulse"),
                    p.impulse.to_string(),
                    "must be within ±1000 N·s",
                ));
            }
            if !(p.vertical.is_finite() && p.vertical.abs() <= 1000.0) {
                return Err(invalid(
                    &format!("pushes[{i}].vertical"),
                    p.vertical.to_string(),
                    "must be within ±1000 N·s",
                ));
            }
        }
        for (i, s) in spec.slips.iter().enumerate() {
            if !(s.distance.is_finite() && s.distance.abs() <= 1.0) {
                return Err(invalid(
                    &format!("slips[{i}].distance"),
                    s.distance.to_string(),
                    "must be within ±1 m",
                ));
            }
        }
        if let Some(n) = &spec.noise
            && let Some(v) = n
                .std
                .iter()
                .find(|v| !(v.is_finite() && **v >= 0.0 && **v <= 1.0))
        {
            return Err(invalid(
                "noise.std",
                v.to_string(),
                "each must be in [0, 1]",
            ));
        }
        if let Some(p) = &spec.perception {
            p.validate().map_err(|e| ScenarioError::Terrain {
                file: file.into(),
                source: e,
            })?;
        }
        spec.baselines
            .footholds_first
            .validate()
            .map_err(|e| from_error("baselines.footholds_first", e))?;

        // Build: walker (passive gait), plant, terrain.
        let walker = Walker::new(spec.model, spec.bounds, Settings::accurate()).map_err(|e| {
            ScenarioError::Model {
                file: file.into(),
                source: e,
            }
        })?;
        let ps = &spec.plant;
        let m = spec.model;
        let plant_params = Params {
            m: ps.m.unwrap_or(m.m),
            mh: ps.mh.unwrap_or(m.mh),
            l: ps.l.unwrap_or(m.l),
            b: ps.b.unwrap_or(m.b),
            g: ps.g.unwrap_or(m.g),
            slope: ps.slope.unwrap_or(m.slope),
        };
        plant_params
            .validate()
            .map_err(|e| from_error("plant", e))?;
        let plant = Plant::new(
            plant_params,
            spec.bounds,
            &walker,
            ps.integrator.unwrap_or_else(Settings::accurate),
        )
        .map_err(|e| from_error("plant.integrator", e))?;
        let lm = spec.local_model.clone();
        let d = LocalModelSettings::default();
        let local = LocalModelSettings {
            model: lm.as_ref().and_then(|l| l.model).unwrap_or(d.model),
            nominal_step: lm
                .as_ref()
                .and_then(|l| l.nominal_step)
                .unwrap_or(walker.gait().step_length),
            fit_fraction: lm
                .as_ref()
                .and_then(|l| l.fit_fraction)
                .unwrap_or(d.fit_fraction),
            min_curvature: lm
                .as_ref()
                .and_then(|l| l.min_curvature)
                .unwrap_or(d.min_curvature),
            min_points: lm
                .as_ref()
                .and_then(|l| l.min_points)
                .unwrap_or(d.min_points),
            max_points: lm
                .as_ref()
                .and_then(|l| l.max_points)
                .unwrap_or(d.max_points),
            sparse: d.sparse,
        };
        local.validate().map_err(|e| ScenarioError::Terrain {
            file: file.into(),
            source: e,
        })?;
        let timeline = spec
            .terrain
            .timeline(base_dir)
            .map_err(|e| ScenarioError::Terrain {
                file: file.into(),
                source: e,
            })?;
        let ground = TerrainGround::new(timeline, spec.perception, local).map_err(|e| {
            ScenarioError::Model {
                file: file.into(),
                source: e,
            }
        })?;
        let mut x0 = crate::mpc::start_state(&walker, spec.start.first_foothold);
        for i in 0..3 {
            x0[i] += spec.start.offset[i];
        }
        if !x0.iter().all(|v| v.is_finite()) {
            return Err(invalid(
                "start.offset",
                format!("{:?}", spec.start.offset),
                "must be finite",
            ));
        }
        let disturbances = Disturbances {
            pushes: spec.pushes.clone(),
            slips: spec.slips.clone(),
            noise: spec.noise.as_ref().map(|n| SensorNoise {
                seed: spec.seed,
                std: n.std,
            }),
        };
        let footholds_first = spec.baselines.footholds_first;
        Ok(Scenario {
            file: file.into(),
            setup: WalkSetup {
                walker,
                plant,
                x0,
                settings,
                disturbances,
            },
            ground,
            footholds_first,
            spec,
        })
    }
}
