//! SLIP scenarios (`[model] kind = "slip"`): the runner's gait, the terrain
//! cost map over the ground (`s` horizontal [m], the footholds are the
//! touchdown points), pushes at the apex, and the footstep MPC's weights;
//! run by the generic [`crate::model_mpc`] loop. The embedded default is
//! `scenarios/slip.toml`.
//!
//! Keys (all optional but `[model] kind`):
//! - `[model]`: `kind = "slip"`, `touchdown_angle` [rad] and `energy`
//!   `E/(m·g·r0)` [1] of the gait the runner starts on and tracks, and the
//!   parameters `m`, `r0`, `g`, `k_dimensionless` ([`Params`]);
//! - `[walk]`: `steps`, `horizon`;
//! - `[cost]`: `q_z` [1/m²], `q_xdot` [s²/m²] (stage and, ×`final_factor`,
//!   final), `r_theta` [1/rad²], `r_e` [1], `terrain_weight` [1],
//!   `curvature_floor` [1/m²];
//! - `[terrain]`, `[perception]`: as for the compass gait (`docs/mpc.md`);
//! - `[[pushes]]`: `step`, `impulse` [N·s], horizontal, at the apex that
//!   starts `step` (`ẋ` jumps by `impulse / m`);
//! - `[solver]`: the iLQR's settings (`crate::ilqr::Settings`).

use super::fixed_point::FixedPoint;
use super::{Params, Section, Slip};
use crate::error::Error;
use crate::ilqr::Settings as SolverSettings;
use crate::integrate::Settings;
use crate::model_mpc::{Episode, Policy, Problem, lqr_gain, run};
use crate::mpc::TerrainGround;
use crate::scenario::{ScenarioError, locate};
use crate::terrain::{LocalModelSettings, PerceptionWindow, TerrainSpec};
use nalgebra::{Vector2, Vector4};
use serde::Deserialize;
use std::path::Path;

/// The default SLIP scenario: running over cost patches, with a push.
pub const DEFAULT: &str = include_str!("../../../scenarios/slip.toml");

/// `[model]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    pub kind: String,
    #[serde(default = "default_touchdown_angle")]
    pub touchdown_angle: f64,
    #[serde(default = "default_energy")]
    pub energy: f64,
    #[serde(default = "default_m")]
    pub m: f64,
    #[serde(default = "default_r0")]
    pub r0: f64,
    #[serde(default = "default_g")]
    pub g: f64,
    #[serde(default = "default_k")]
    pub k_dimensionless: f64,
}

fn default_touchdown_angle() -> f64 {
    0.6
}
fn default_energy() -> f64 {
    2.1
}
fn default_m() -> f64 {
    Params::default().m
}
fn default_r0() -> f64 {
    Params::default().r0
}
fn default_g() -> f64 {
    Params::default().g
}
fn default_k() -> f64 {
    Params::default().k_dimensionless
}

/// `[walk]`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct WalkSpec {
    /// Steps of the episode. Default 20.
    pub steps: usize,
    /// Steps planned ahead. Default 6.
    pub horizon: usize,
    /// Steps past the horizon the LQR baseline's feedback law must survive
    /// from a plan's last state ([`crate::model_mpc::Problem::terminal_lookahead`]),
    /// in 0..=100. Default 1 (measured: `EXPERIMENTS.md`, SLIP push limits).
    pub lookahead: usize,
}

impl Default for WalkSpec {
    fn default() -> Self {
        WalkSpec {
            steps: 20,
            horizon: 6,
            lookahead: 1,
        }
    }
}

/// `[cost]`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CostSpec {
    pub q_z: f64,
    pub q_xdot: f64,
    pub final_factor: f64,
    pub r_theta: f64,
    pub r_e: f64,
    pub terrain_weight: f64,
    pub curvature_floor: f64,
}

impl Default for CostSpec {
    fn default() -> Self {
        CostSpec {
            q_z: 10.0,
            q_xdot: 1.0,
            final_factor: 10.0,
            r_theta: 1.0,
            r_e: 1.0,
            terrain_weight: 1.0,
            curvature_floor: 0.0,
        }
    }
}

/// `[[pushes]]`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PushSpec {
    pub step: usize,
    pub impulse: f64,
}

/// A SLIP scenario file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SlipScenarioSpec {
    #[serde(default = "default_name")]
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub model: ModelSpec,
    #[serde(default)]
    pub walk: WalkSpec,
    #[serde(default)]
    pub cost: CostSpec,
    #[serde(default)]
    pub terrain: TerrainSpec,
    pub perception: Option<PerceptionWindow>,
    #[serde(default)]
    pub pushes: Vec<PushSpec>,
    /// `[solver]`: the iLQR's settings (`max_iterations` is the real-time
    /// budget of every replan).
    #[serde(default)]
    pub solver: SolverSettings,
}

fn default_name() -> String {
    "slip".into()
}

/// A SLIP scenario ready to run.
#[derive(Clone, Debug)]
pub struct SlipScenario {
    pub spec: SlipScenarioSpec,
    pub file: String,
    pub slip: Slip,
    /// The gait the runner starts on and tracks.
    pub gait: FixedPoint,
    pub ground: TerrainGround,
    pub problem: Problem<4, 2>,
    /// The start apex: the gait's, the body at `s = 0`.
    pub x0: Section,
    pub kicks: Vec<(usize, Section)>,
}

/// The controllers of a SLIP scenario: the footstep MPC and the two
/// baselines of [`SlipScenario::baselines`].
pub const CONTROLLERS: [&str; 3] = ["mpc", "lqr", "neutral"];

/// Whether a scenario text asks for the SLIP (`[model] kind = "slip"`).
pub fn is_slip(text: &str) -> bool {
    let Ok(value) = text.parse::<toml::Table>() else {
        return false;
    };
    value
        .get("model")
        .and_then(|m| m.get("kind"))
        .and_then(|k| k.as_str())
        == Some("slip")
}

impl SlipScenario {
    /// The embedded default.
    pub fn default_scenario() -> Result<SlipScenario, ScenarioError> {
        SlipScenario::from_str(DEFAULT, "<slip>", Path::new("."))
    }

    /// Parse, check and build; `file` names the source in errors.
    pub fn from_str(
        text: &str,
        file: &str,
        base_dir: &Path,
    ) -> Result<SlipScenario, ScenarioError> {
        let spec: SlipScenarioSpec = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: file.into(),
            line: e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1),
            key: None,
            message: e.message().to_string(),
        })?;
        let invalid = |key: &str, value: String, reason: &str| ScenarioError::Invalid {
            file: file.into(),
            line: locate(text, key),
            key: key.into(),
            value,
            reason: reason.into(),
        };
        let model_error = |source: Error| ScenarioError::Model {
            file: file.into(),
            source,
        };
        if spec.model.kind != "slip" {
            return Err(invalid(
                "model.kind",
                spec.model.kind.clone(),
                "a SLIP scenario needs kind = \"slip\"",
            ));
        }
        if spec.walk.horizon == 0 || spec.walk.horizon > crate::ilqr::MAX_HORIZON {
            return Err(invalid(
                "walk.horizon",
                spec.walk.horizon.to_string(),
                "must be in [1, 1000] steps",
            ));
        }
        if spec.walk.lookahead > crate::model_mpc::MAX_LOOKAHEAD {
            return Err(invalid(
                "walk.lookahead",
                spec.walk.lookahead.to_string(),
                "must be at most 100 steps",
            ));
        }
        if spec.walk.steps > crate::model_mpc::MAX_STEPS {
            return Err(invalid(
                "walk.steps",
                spec.walk.steps.to_string(),
                "must be at most 10000 steps",
            ));
        }
        let c = &spec.cost;
        for (key, w) in [
            ("cost.q_z", c.q_z),
            ("cost.q_xdot", c.q_xdot),
            ("cost.final_factor", c.final_factor),
            ("cost.r_theta", c.r_theta),
            ("cost.r_e", c.r_e),
            ("cost.terrain_weight", c.terrain_weight),
            ("cost.curvature_floor", c.curvature_floor),
        ] {
            if !(w.is_finite() && w >= 0.0) {
                return Err(invalid(key, w.to_string(), "must be finite and ≥ 0"));
            }
        }
        for (i, p) in spec.pushes.iter().enumerate() {
            if !p.impulse.is_finite() {
                return Err(invalid(
                    &format!("pushes[{i}].impulse"),
                    p.impulse.to_string(),
                    "must be finite",
                ));
            }
        }
        spec.solver.validate().map_err(|e| match e {
            crate::ilqr::SetupError::InvalidSetting {
                field,
                value,
                reason,
            } => invalid(&format!("solver.{field}"), value.to_string(), reason),
            other => model_error(other.into()),
        })?;
        let m = &spec.model;
        let slip = Slip::new(Params {
            m: m.m,
            r0: m.r0,
            g: m.g,
            k_dimensionless: m.k_dimensionless,
        })
        .map_err(model_error)?;
        let gait = slip
            .fixed_point(m.touchdown_angle, m.energy, &Settings::accurate())
            .map_err(model_error)?;
        let timeline =
            spec.terrain
                .timeline(base_dir)
                .map_err(|source| ScenarioError::Terrain {
                    file: file.into(),
                    source,
                })?;
        let local = LocalModelSettings {
            nominal_step: gait.step_length,
            ..LocalModelSettings::default()
        };
        let ground = TerrainGround::new(timeline, spec.perception, local).map_err(model_error)?;
        let x_ref = Vector4::new(gait.x_apex[0], gait.x_apex[1], 0.0, 0.0);
        let q = Vector4::new(c.q_z, c.q_xdot, 0.0, 0.0);
        let problem = Problem {
            x_ref,
            u_ref: gait.u,
            q,
            q_final: q * c.final_factor,
            r: Vector2::new(c.r_theta, c.r_e),
            foothold_index: 3,
            terrain_weight: c.terrain_weight,
            curvature_floor: c.curvature_floor,
            horizon: spec.walk.horizon,
            solver: spec.solver,
            planner_integration: Settings::fast(),
            terminal_lookahead: spec.walk.lookahead,
        };
        let kicks = spec
            .pushes
            .iter()
            .map(|p| (p.step, Vector4::new(0.0, p.impulse / m.m, 0.0, 0.0)))
            .collect();
        Ok(SlipScenario {
            x0: Slip::apex(gait.x_apex[0], gait.x_apex[1]),
            file: file.into(),
            slip,
            gait,
            ground,
            problem,
            kicks,
            spec,
        })
    }

    /// Read and build a scenario file.
    pub fn load(path: &Path) -> Result<SlipScenario, ScenarioError> {
        let file = path.display().to_string();
        let text = crate::input::read_text(path, crate::input::MAX_TOML_BYTES).map_err(|e| {
            ScenarioError::Io {
                file: file.clone(),
                message: e.to_string(),
            }
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        SlipScenario::from_str(&text, &file, dir)
    }

    /// The closed-loop run: `walk.steps` steps of footstep MPC.
    pub fn run(&self) -> Result<Episode<6, 4, 2>, Error> {
        self.run_with(&Policy::Mpc)
    }

    /// The same run with the controls chosen by `policy`.
    pub fn run_with(&self, policy: &Policy<4, 2>) -> Result<Episode<6, 4, 2>, Error> {
        run::<_, _, 6, 4, 2, 6>(
            &self.slip,
            &self.ground,
            &self.problem,
            &self.x0,
            self.spec.walk.steps,
            &self.kicks,
            policy,
        )
    }

    /// The baselines `walk --compare` runs beside the MPC: `lqr`, the one-step LQR on the
    /// apex map at the gait with the scenario's tracking weights (touchdown angle and energy
    /// from the apex error: Raibert's foot placement with a height loop, tuned by the model),
    /// and `neutral`, the gait's own controls every step (the SLIP's passive walker).
    pub fn baselines(&self) -> Result<[(&'static str, Policy<4, 2>); 2], Error> {
        let k = lqr_gain::<_, 6, 4, 2, 6>(&self.slip, &self.problem)?;
        Ok([
            ("lqr", Policy::Feedback(k)),
            ("neutral", Policy::Feedback(Default::default())),
        ])
    }

    /// The run of controller `name` (one of [`CONTROLLERS`]); `None` for
    /// another name.
    pub fn run_named(&self, name: &str) -> Option<Result<Episode<6, 4, 2>, Error>> {
        if name == "mpc" {
            return Some(self.run());
        }
        let baselines = match self.baselines() {
            Ok(b) => b,
            Err(e) => return Some(Err(e)),
        };
        let (_, policy) = baselines.into_iter().find(|(n, _)| *n == name)?;
        Some(self.run_with(&policy))
    }

    /// `Σ |u − u_ref|` over the steps of `episode` that completed: how far
    /// the controls moved from the gait's.
    pub fn control_deviation(&self, episode: &Episode<6, 4, 2>) -> f64 {
        episode
            .steps
            .iter()
            .filter(|s| s.x_next.is_some())
            .map(|s| (s.u - self.problem.u_ref).abs().sum())
            .sum()
    }

    /// One open-loop plan over all `walk.steps` steps from the start apex,
    /// solved with the default iteration limit (not the replans' real-time
    /// budget).
    pub fn plan(&self) -> Result<crate::ilqr::Solution<4, 2>, Error> {
        let problem = Problem {
            solver: SolverSettings {
                max_iterations: SolverSettings::default().max_iterations,
                ..self.problem.solver
            },
            ..self.problem.clone()
        };
        crate::model_mpc::plan::<_, _, 6, 4, 2, 6>(
            &self.slip,
            &self.ground,
            &problem,
            &self.x0,
            self.spec.walk.steps,
        )
    }
}
