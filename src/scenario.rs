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

use crate::cost::WalkingCostSettings;
use crate::error::Error;
use crate::gait::Walker;
use crate::ilqr::Settings as SolverSettings;
use crate::integrate::Settings;
use crate::models::compass_gait::{ControlBounds, Params, Section};
use crate::mpc::{
    Disturbances, FootholdsFirstSettings, MpcSettings, Plant, Push, ReactionSettings, SensorNoise,
    Slip, TerrainGround, WalkSetup, start_state,
};
use crate::numbers::fmt_value;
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

impl ScenarioError {
    /// The error without its line: for a document written out again after
    /// `--set`, whose lines are not the user's file's.
    pub fn without_line(self) -> ScenarioError {
        match self {
            ScenarioError::Parse {
                file, key, message, ..
            } => ScenarioError::Parse {
                file,
                line: None,
                key,
                message,
            },
            ScenarioError::Invalid {
                file,
                key,
                value,
                reason,
                ..
            } => ScenarioError::Invalid {
                file,
                line: None,
                key,
                value,
                reason,
            },
            other => other,
        }
    }
}

/// `[start]`: the initial state.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct StartSpec {
    /// Where the first stance foot stands [m]. Default 0.
    pub first_foothold: f64,
    /// Offset from the passive gait's `[θst, θ̇st, θ̇sw]` [rad, rad/s, rad/s]. Default 0.
    #[serde(deserialize_with = "exactly")]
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

/// `[plant]`: the simulated robot, as overrides of `[model]`: a parameter
/// left out is the model's (so the table cannot be the model's own type).
#[derive(Clone, Debug, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSpec {
    /// Leg mass [kg].
    pub m: Option<f64>,
    /// Hip mass [kg].
    pub mh: Option<f64>,
    /// Leg length [m].
    pub l: Option<f64>,
    /// Hip to leg mass [m].
    pub b: Option<f64>,
    /// Gravity [m/s²].
    pub g: Option<f64>,
    /// Ramp slope [rad].
    pub slope: Option<f64>,
    /// Plant integrator. Default [`Settings::accurate`] (rtol = atol = 1e-12);
    /// a partial table keeps the accurate preset's values for the keys it
    /// leaves out.
    #[serde(deserialize_with = "crate::integrate::accurate_preset")]
    pub integrator: Option<Settings>,
}

impl PlantSpec {
    /// The plant's parameters: `model`'s with these overrides.
    pub fn params(&self, model: &Params) -> Params {
        Params {
            m: self.m.unwrap_or(model.m),
            mh: self.mh.unwrap_or(model.mh),
            l: self.l.unwrap_or(model.l),
            b: self.b.unwrap_or(model.b),
            g: self.g.unwrap_or(model.g),
            slope: self.slope.unwrap_or(model.slope),
        }
    }
}

/// `[noise]`: Gaussian sensor noise (seeded by the scenario's `seed`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// Standard deviations of `[θst, θ̇st, θ̇sw, p]` [rad, rad/s, rad/s, m].
    #[serde(deserialize_with = "exactly")]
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
    /// The loop's own keys ([`MpcSettings`]); its nested settings are the
    /// `[reaction]`, `[solver]`, `[planner]` and `[cost]` tables below
    /// (assembled in [`Scenario::setup`]'s `settings`).
    #[serde(default)]
    pub walk: MpcSettings,
    #[serde(default)]
    pub reaction: ReactionSettings,
    #[serde(default)]
    pub start: StartSpec,
    /// Model parameters (Drake's defaults).
    #[serde(default)]
    pub model: Params,
    #[serde(default)]
    pub bounds: ControlBounds,
    #[serde(default)]
    pub cost: WalkingCostSettings,
    #[serde(default)]
    pub planner: PlannerSettings,
    #[serde(default)]
    pub solver: SolverSettings,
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
    /// `[global]`: the unified planner's global foothold search.
    #[serde(default)]
    pub global: crate::foothold_search::GlobalSearchSettings,
    /// `[estimator]`: the unified controller's parameter estimate and margins.
    #[serde(default)]
    pub estimator: crate::estimate::EstimatorSettings,
    /// `[robust]`: the unified controller's safety filter.
    #[serde(default)]
    pub robust: crate::mpc::RobustSettings,
}

/// `[local_model]`: [`LocalModelSettings`] whose `nominal_step` may be left
/// out (then: the passive gait's step length).
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LocalModelToml {
    pub model: Option<crate::terrain::LocalModelKind>,
    pub nominal_step: Option<f64>,
    pub fit_fraction: Option<f64>,
    pub min_curvature: Option<f64>,
    pub min_points: Option<usize>,
    pub max_points: Option<usize>,
}

impl LocalModelToml {
    /// The settings: what is written, `nominal_step` [m] for a missing
    /// nominal step, the library's defaults for the rest.
    pub fn settings(&self, nominal_step: f64) -> LocalModelSettings {
        let d = LocalModelSettings::default();
        LocalModelSettings {
            model: self.model.unwrap_or(d.model),
            nominal_step: self.nominal_step.unwrap_or(nominal_step),
            fit_fraction: self.fit_fraction.unwrap_or(d.fit_fraction),
            min_curvature: self.min_curvature.unwrap_or(d.min_curvature),
            min_points: self.min_points.unwrap_or(d.min_points),
            max_points: self.max_points.unwrap_or(d.max_points),
            sparse: d.sparse,
        }
    }
}

fn default_name() -> String {
    "scenario".into()
}

/// A fixed-size array that must have exactly `N` entries (serde's own
/// would silently drop extra ones).
fn exactly<'de, D: serde::Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    let found = v.len();
    v.try_into()
        .map_err(|_| serde::de::Error::custom(format!("expected {N} numbers, found {found}")))
}

/// Tables of the file that must be tables (serde would also read a
/// struct from an array: `walk = [1, 2]` as `steps = 1, horizon = 2`).
const TABLES: [&str; 16] = [
    "walk",
    "reaction",
    "start",
    "model",
    "bounds",
    "cost",
    "planner",
    "solver",
    "terrain",
    "perception",
    "local_model",
    "plant",
    "noise",
    "global",
    "estimator",
    "robust",
];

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
        // An inline table in its parent's table: `model = { …, psi = -1 }`
        // under `[local_model]` for `local_model.model.psi`.
        if let Some((parent, child)) = table_name.rsplit_once('.')
            && current == parent
            && k == child
            && line.contains(&format!("{leaf} ="))
        {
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
        let text = crate::input::read_text(path, crate::input::MAX_TOML_BYTES).map_err(|e| {
            ScenarioError::Io {
                file: file.clone(),
                message: e.to_string(),
            }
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
        let src = Source { text, file };
        let spec = src.parse()?;
        let settings = src.settings(&spec)?;
        let disturbances = src.disturbances(&spec)?;
        src.check_model_and_start(&spec)?;
        let walker =
            Walker::new(spec.model, spec.bounds, Settings::accurate()).map_err(|e| src.model(e))?;
        let plant_integrator = spec.plant.integrator.unwrap_or_else(Settings::accurate);
        src.check_integrator("plant.integrator", &walker, plant_integrator)?;
        src.check_integrator("planner.integrator", &walker, spec.planner.integrator)?;
        // Uneven ground (`[terrain.heights]`): the plant walks the true
        // profile; the controller's walker knows it too (the heights are
        // mapped before the walk; the perception window and the timed
        // updates restrict the cost only).
        let heights = spec
            .terrain
            .build_heights(base_dir)
            .map_err(|e| src.terrain(e))?;
        let walker = walker.with_heights(heights.clone());
        if heights.is_some() {
            src.check_ground(&walker, plant_integrator)?;
            src.check_ground(&walker, spec.planner.integrator)?;
        }
        let plant = src.plant(&spec, &walker)?.with_heights(heights);
        let ground = src.ground(&spec, &walker, base_dir)?;
        let x0 = src.start(&spec, &walker)?;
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
            footholds_first: spec.baselines.footholds_first,
            spec,
        })
    }
}

/// The text of a scenario and its name, for errors that say where.
struct Source<'a> {
    text: &'a str,
    file: &'a str,
}

impl Source<'_> {
    fn invalid(&self, key: &str, value: String, reason: &str) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.into(),
            line: locate(self.text, key),
            key: key.into(),
            value,
            reason: reason.into(),
        }
    }

    /// A library error naming a field of table `table`.
    fn field(&self, table: &str, e: Error) -> ScenarioError {
        match e {
            Error::InvalidParameter {
                field,
                value,
                reason,
            } => {
                // Some types name their fields with their table already
                // (`robust.depth`): not prefixed twice.
                let key = match field.strip_prefix(table).and_then(|r| r.strip_prefix('.')) {
                    Some(_) => field.to_string(),
                    None => format!("{table}.{field}"),
                };
                self.invalid(&key, fmt_value(value), reason)
            }
            other => self.model(other),
        }
    }

    /// Integrator settings `settings` of table `key` (`plant.integrator`,
    /// `planner.integrator`) checked on the nominal ramp: each field in range,
    /// and enough steps of at most `h_max` for the passive gait's own step
    /// (the error names `h_max` when `h_max · max_steps` cannot reach it).
    fn check_integrator(
        &self,
        key: &str,
        walker: &Walker,
        settings: Settings,
    ) -> Result<(), ScenarioError> {
        settings.validate().map_err(|e| self.field(key, e))?;
        let period = walker.gait().period;
        let reach = settings.h_max * settings.max_steps as f64;
        if reach < period {
            return Err(self.invalid(
                &format!("{key}.h_max"),
                fmt_value(settings.h_max),
                &format!(
                    "with max_steps = {}, steps of at most h_max cover {} s, less than the passive gait's step of {:.3} s",
                    settings.max_steps,
                    fmt_value(reach),
                    period
                ),
            ));
        }
        walker
            .with_settings(settings)
            .map(|_| ())
            .map_err(|e| self.field(key, e))
    }

    /// On uneven ground: the passive gait's own step (the check every
    /// walker makes of its integrator settings) must complete on the
    /// ground, else the walk cannot be set up; the error says it is the
    /// ground, and how the step ended, rather than blaming settings that
    /// complete the step on the nominal ramp.
    fn check_ground(&self, walker: &Walker, settings: Settings) -> Result<(), ScenarioError> {
        let Ok(nominal) = walker.with_heights(None).with_settings(settings) else {
            return Ok(());
        };
        let on_ground = nominal.with_heights(walker.model().heights().cloned());
        let section = walker.gait().section;
        let outcome = on_ground
            .return_map()
            .step(&section, &crate::models::compass_gait::Controls::zeros());
        let how = match &outcome {
            crate::return_map::StepOutcome::Impact(_) => return Ok(()),
            crate::return_map::StepOutcome::Fell { reason, time, .. } => {
                format!("it fell at t = {time:.3} s: {}", reason.describe())
            }
            crate::return_map::StepOutcome::NoImpact { time, .. } => {
                format!("no touchdown by t = {time:.3} s")
            }
        };
        let foothold = format!("{:.4}", section[3] + walker.gait().step_length);
        Err(ScenarioError::Parse {
            file: self.file.into(),
            line: None,
            key: Some("terrain.heights".into()),
            message: format!(
                "the passive gait's own step, stance toe at s = {foothold} m, does not complete on this ground ({how}); the walk cannot start on it (the integrator settings complete the step on the nominal ramp)"
            ),
        })
    }

    fn model(&self, source: Error) -> ScenarioError {
        ScenarioError::Model {
            file: self.file.into(),
            source,
        }
    }

    fn terrain(&self, source: TerrainError) -> ScenarioError {
        ScenarioError::Terrain {
            file: self.file.into(),
            source,
        }
    }

    /// The file as written: TOML syntax, unknown keys, types, lengths.
    fn parse(&self) -> Result<ScenarioSpec, ScenarioError> {
        let (text, file) = (self.text, self.file);
        if let Ok(doc) = text.parse::<toml::Table>()
            && let Some(key) = TABLES
                .into_iter()
                .find(|k| doc.get(*k).is_some_and(|v| !v.is_table()))
        {
            return Err(ScenarioError::Parse {
                file: file.into(),
                line: locate(text, key),
                key: Some(key.into()),
                message: "must be a table".into(),
            });
        }
        toml::from_str(text).map_err(|e| {
            let (line, key) = match e.span() {
                Some(sp) => {
                    let (l, k) = key_at(text, sp.start);
                    (Some(l), k)
                }
                None => (None, None),
            };
            let mut message = e.message().trim().replace('\n', " ");
            // A table header given twice: name the table, not "a key".
            let header = line
                .and_then(|l| text.lines().nth(l - 1))
                .map(str::trim)
                .filter(|h| h.starts_with('[') && !h.starts_with("[["))
                .and_then(|h| h.strip_prefix('[')?.split(']').next())
                .map(|h| h.trim().to_string());
            let key = match header {
                Some(table) if message.starts_with("duplicate key") => {
                    message = format!("table [{table}] is given twice (give each table once)");
                    Some(table)
                }
                _ => key,
            };
            ScenarioError::Parse {
                file: file.into(),
                line,
                key,
                message,
            }
        })
    }

    /// The loop's settings: each nested table checked under its own name,
    /// then `[walk]`'s own keys.
    fn settings(&self, spec: &ScenarioSpec) -> Result<MpcSettings, ScenarioError> {
        spec.reaction
            .validate()
            .map_err(|e| self.field("reaction", e))?;
        spec.solver
            .validate()
            .map_err(|e| self.field("solver", e.into()))?;
        spec.planner
            .validate()
            .map_err(|e| self.field("planner", e))?;
        spec.planner
            .integrator
            .validate()
            .map_err(|e| self.field("planner.integrator", e))?;
        spec.cost.validate().map_err(|e| self.field("cost", e))?;
        spec.estimator
            .validate()
            .map_err(|e| self.field("estimator", e))?;
        spec.robust
            .validate()
            .map_err(|e| self.field("robust", e))?;
        let settings = MpcSettings {
            global: spec.global,
            solver: spec.solver,
            planner: spec.planner,
            cost: spec.cost,
            reaction: spec.reaction,
            estimator: spec.estimator,
            robust: spec.robust,
            ..spec.walk
        };
        spec.global
            .validate()
            .map_err(|e| self.field("global", e))?;
        settings.validate().map_err(|e| self.field("walk", e))?;
        Ok(settings)
    }

    fn disturbances(&self, spec: &ScenarioSpec) -> Result<Disturbances, ScenarioError> {
        for (i, p) in spec.pushes.iter().enumerate() {
            p.validate()
                .map_err(|e| self.field(&format!("pushes[{i}]"), e))?;
        }
        // `push_at` takes the first push of a step: a second one would be
        // dropped without a word.
        for (i, p) in spec.pushes.iter().enumerate() {
            if let Some(j) = spec.pushes[..i].iter().position(|q| q.step == p.step) {
                return Err(self.invalid(
                    &format!("pushes[{i}].step"),
                    p.step.to_string(),
                    &format!("pushes[{j}] is at this step too: one push per step"),
                ));
            }
        }
        for (i, sl) in spec.slips.iter().enumerate() {
            sl.validate()
                .map_err(|e| self.field(&format!("slips[{i}]"), e))?;
        }
        let noise = spec.noise.as_ref().map(|n| SensorNoise {
            seed: spec.seed,
            std: n.std,
        });
        if let Some(n) = &noise {
            n.validate().map_err(|e| self.field("noise", e))?;
        }
        Ok(Disturbances {
            pushes: spec.pushes.clone(),
            slips: spec.slips.clone(),
            noise,
        })
    }

    fn check_model_and_start(&self, spec: &ScenarioSpec) -> Result<(), ScenarioError> {
        spec.model.validate().map_err(|e| self.field("model", e))?;
        spec.bounds
            .validate()
            .map_err(|e| self.field("bounds", e))?;
        if let Some(p) = &spec.perception {
            p.validate().map_err(|e| self.terrain(e))?;
        }
        spec.baselines
            .footholds_first
            .validate()
            .map_err(|e| self.field("baselines.footholds_first", e))?;
        let start = &spec.start;
        if !start.first_foothold.is_finite() {
            return Err(self.invalid(
                "start.first_foothold",
                fmt_value(start.first_foothold),
                "must be finite",
            ));
        }
        if let Some(v) = start.offset.iter().find(|v| !v.is_finite()) {
            return Err(self.invalid("start.offset", fmt_value(*v), "must be finite"));
        }
        Ok(())
    }

    /// The simulated robot: the model with `[plant]`'s overrides.
    fn plant(&self, spec: &ScenarioSpec, walker: &Walker) -> Result<Plant, ScenarioError> {
        let params = spec.plant.params(&spec.model);
        params.validate().map_err(|e| self.field("plant", e))?;
        let integrator = spec.plant.integrator.unwrap_or_else(Settings::accurate);
        Plant::new(params, spec.bounds, walker, integrator)
            .map_err(|e| self.field("plant.integrator", e))
    }

    /// The terrain with its updates, the perception window and the local
    /// model (whose nominal step defaults to the walker's passive step).
    fn ground(
        &self,
        spec: &ScenarioSpec,
        walker: &Walker,
        base_dir: &Path,
    ) -> Result<TerrainGround, ScenarioError> {
        let local = spec
            .local_model
            .clone()
            .unwrap_or_default()
            .settings(walker.gait().step_length);
        local.validate().map_err(|e| match e {
            TerrainError::InvalidParameter {
                field,
                value,
                reason,
            } => {
                // `psi` is a parameter of the `model` table (`paper_eq14`).
                let table = match field.as_str() {
                    "psi" => "local_model.model",
                    _ => "local_model",
                };
                self.invalid(&format!("{table}.{field}"), fmt_value(value), reason)
            }
            other => self.terrain(other),
        })?;
        let timeline = spec
            .terrain
            .timeline(base_dir)
            .map_err(|e| self.terrain(e))?;
        TerrainGround::new(timeline, spec.perception, local).map_err(|e| self.model(e))
    }

    /// The passive gait's section state with `[start]`'s foothold and offset.
    fn start(&self, spec: &ScenarioSpec, walker: &Walker) -> Result<Section, ScenarioError> {
        let start = &spec.start;
        let mut x0 = start_state(walker, start.first_foothold);
        for i in 0..3 {
            x0[i] += start.offset[i];
        }
        match x0.iter().find(|v| !v.is_finite()) {
            Some(v) => Err(self.invalid(
                "start.offset",
                fmt_value(*v),
                "gives a start state that is not finite",
            )),
            None => Ok(x0),
        }
    }
}
