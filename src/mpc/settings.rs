//! Settings of the receding-horizon loop and of its controllers, in one
//! place with their defaults and their one `validate()` each. A scenario's
//! `[walk]` table is [`MpcSettings`]' own keys; its nested settings are the
//! `[solver]`, `[planner]`, `[cost]` and `[reaction]` tables.

use super::robust::RobustSettings;
use crate::cost::WalkingCostSettings;
use crate::error::Error;
use crate::estimate::EstimatorSettings;
use crate::foothold_search::GlobalSearchSettings;
use crate::ilqr::{Settings as SolverSettings, Tail};
use crate::planner::PlannerSettings;
use serde::{Deserialize, Serialize};

/// Where the replan starts from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanFrom {
    /// The measured state at the touchdown (the paper: replace `x₁ → x₀`,
    /// replan). Then `x₀* = x` and the feedback term `K₀ (x − x₀*)` is zero.
    #[default]
    Measured,
    /// The state predicted one step earlier by the planner's model from the
    /// previous measurement and the applied control, as a real-time
    /// controller that plans during the swing would; `K₀ (x − x₀*)` then
    /// corrects for what the prediction missed.
    Predicted,
}

/// Settings of the receding-horizon loop. Defaults in [`MpcSettings::default`].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcSettings {
    /// Look-ahead `N` [steps], in 1..=[`crate::ilqr::MAX_HORIZON`]. Default 10 (paper).
    pub horizon: usize,
    /// Steps to walk, in 1..=[`MAX_STEPS`]. Default 30.
    pub steps: usize,
    /// How the shifted plan's last control is filled. Default [`Tail::Zero`]
    /// (passive: the final cost asks for the passive gait anyway).
    pub tail: Tail,
    /// Where the replan starts. Default [`PlanFrom::Measured`].
    pub plan_from: PlanFrom,
    /// iLQR settings (scenario `[solver]`). Default [`SolverSettings::default`].
    #[serde(skip)]
    pub solver: SolverSettings,
    /// Planner model accuracy, lineariser and viability margins (scenario
    /// `[planner]`). Default fast + analytic.
    #[serde(skip)]
    pub planner: PlannerSettings,
    /// Cost weights (scenario `[cost]`). Default [`WalkingCostSettings::default`].
    #[serde(skip)]
    pub cost: WalkingCostSettings,
    /// Trajectory sampling rate [Hz], in (0, 10000] (plus the exact frames
    /// at every impact). Default 60.
    pub frame_rate: f64,
    /// A step counts as recovered from a push when its deviation from the
    /// passive gait (max over `θst, θ̇st, θ̇sw` [rad, rad/s]) is at most this.
    /// Default 0.02.
    pub recovery_tolerance: f64,
    /// The unified controller's in-step reaction to a push and its recovery
    /// guesses (scenario `[reaction]`). Default [`ReactionSettings::default`].
    #[serde(skip)]
    pub reaction: ReactionSettings,
    /// Gain `β ∈ [0, 1]` of the unified controller's model-error estimate
    /// (offset-free MPC): after each step, `d ← d + β (x̂ − x̂_pred)` with
    /// `x̂_pred` the planner's prediction of that step (offset included),
    /// and every planned step becomes `P(x, u) + d`. A step with a detected
    /// push is not used. 0 turns it off. Default 0 (off): on twelve
    /// mismatched or noisy variants of the default walk it turned three
    /// falls into two different ones (`docs/mpc.md`).
    pub model_error_gain: f64,
    /// Most model steps one pass of the unified controller's cold search
    /// for a start that survives the horizon takes (`mpc::survive`), in
    /// 1..=[`MAX_SEARCH_BUDGET`]. Default 3000.
    pub search_budget: usize,
    /// On uneven ground, further passes of that search, each with its own
    /// candidates and `search_budget`, while none has found a start, in
    /// 0..=[`MAX_SEARCH_RESTARTS`] (a replan's search takes at most
    /// `(1 + search_restarts) · search_budget` model steps). Default 2
    /// (measured: `EXPERIMENTS.md`, "Uneven ground"); the ramp searches once.
    pub search_restarts: usize,
    /// The unified controller's global foothold search (scenario
    /// `[global]`, issue 11). Default [`GlobalSearchSettings::default`] (on).
    #[serde(skip)]
    pub global: GlobalSearchSettings,
    /// The unified controller's online parameter estimate, the model it
    /// replans with, and the margins for what is still unknown (scenario
    /// `[estimator]`, [`crate::estimate`]). Default
    /// [`EstimatorSettings::default`].
    #[serde(skip)]
    pub estimator: EstimatorSettings,
    /// The unified controller's safety filter: the committed step tried on
    /// the models the estimate still allows (scenario `[robust]`,
    /// [`super::robust`]). Default [`RobustSettings::default`] (on).
    #[serde(skip)]
    pub robust: RobustSettings,
}

impl Default for MpcSettings {
    fn default() -> Self {
        MpcSettings {
            horizon: 10,
            steps: 30,
            tail: Tail::Zero,
            plan_from: PlanFrom::Measured,
            solver: SolverSettings::default(),
            planner: PlannerSettings::default(),
            cost: WalkingCostSettings::default(),
            frame_rate: 60.0,
            recovery_tolerance: 0.02,
            reaction: ReactionSettings::default(),
            model_error_gain: 0.0,
            search_budget: super::survive::BUDGET,
            search_restarts: super::survive::RESTARTS,
            global: GlobalSearchSettings::default(),
            estimator: EstimatorSettings::default(),
            robust: RobustSettings::default(),
        }
    }
}

/// Longest walk accepted [steps].
pub const MAX_STEPS: usize = 100_000;
/// Largest `search_budget` accepted [model steps].
pub const MAX_SEARCH_BUDGET: usize = 100_000;
/// Most `search_restarts` accepted.
pub const MAX_SEARCH_RESTARTS: usize = 10;

impl MpcSettings {
    /// Check ranges, the nested settings' too. The error names the field
    /// (as the scenario key, relative to its table) and value.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field, value: f64, reason| {
            Err(Error::InvalidParameter {
                field,
                value,
                reason,
            })
        };
        if self.horizon == 0 {
            return bad("horizon", 0.0, "must be at least 1 step");
        }
        if self.horizon > crate::ilqr::MAX_HORIZON {
            return bad(
                "horizon",
                self.horizon as f64,
                "exceeds the maximum of 1000 steps",
            );
        }
        if self.steps == 0 || self.steps > MAX_STEPS {
            return bad("steps", self.steps as f64, "must be in 1..=100000");
        }
        if !(self.frame_rate.is_finite() && self.frame_rate > 0.0 && self.frame_rate <= 10_000.0) {
            return bad("frame_rate", self.frame_rate, "must be in (0, 10000] Hz");
        }
        if !(self.recovery_tolerance.is_finite() && self.recovery_tolerance > 0.0) {
            return bad(
                "recovery_tolerance",
                self.recovery_tolerance,
                "must be finite and > 0",
            );
        }
        if !(0.0..=1.0).contains(&self.model_error_gain) {
            return bad(
                "model_error_gain",
                self.model_error_gain,
                "must be in [0, 1]",
            );
        }
        if self.search_budget == 0 || self.search_budget > MAX_SEARCH_BUDGET {
            return bad(
                "search_budget",
                self.search_budget as f64,
                "must be in 1..=100000 model steps",
            );
        }
        if self.search_restarts > MAX_SEARCH_RESTARTS {
            return bad(
                "search_restarts",
                self.search_restarts as f64,
                "must be in 0..=10",
            );
        }
        self.reaction.validate()?;
        self.estimator.validate()?;
        self.robust.validate()?;
        self.solver.validate()?;
        self.planner.validate()?;
        self.cost.validate()?;
        Ok(())
    }
}

/// Settings of the in-step reaction and of the recovery guesses (scenario
/// `[reaction]`). Defaults in [`Default`].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReactionSettings {
    /// React to a push within the pushed step.
    /// Default `true` (measured: `EXPERIMENTS.md`, push section).
    pub enabled: bool,
    /// Time from the push to the moment the new gains act [s], in [0, 1].
    /// Default 0.02.
    pub detection_delay: f64,
    /// Largest number of candidate gains evaluated per reaction, in
    /// 1..=10000. Default 60 (25–80 µs each on the default walker).
    pub max_evaluations: usize,
    /// Try the recovery guesses ([`super::reaction`]) when every other
    /// guess falls at a touchdown. Default `true`.
    pub recovery_guesses: bool,
    /// When no start survives the horizon, apply a one-step plan's control
    /// if its step survives (the unified controller's rescue, [`super::unified`]);
    /// on the ramp only, not on uneven ground (measured: `scenarios/stairs_up.toml`).
    /// Default `true` (measured: `EXPERIMENTS.md`, mismatch benchmark).
    pub one_step_rescue: bool,
    /// When no start survives (nor a rescue) with the viability margins
    /// raised for what the parameter estimate does not know yet
    /// ([`crate::estimate`]), try the same starts and rescue with the
    /// settings' margins only ([`super::unified`]); on the ramp only, not on
    /// uneven ground (measured: `scenarios/stairs_up.toml`). Default `true`
    /// (measured: `EXPERIMENTS.md`, mismatch benchmark).
    pub relax_margins: bool,
}

impl Default for ReactionSettings {
    fn default() -> Self {
        ReactionSettings {
            enabled: true,
            detection_delay: 0.02,
            max_evaluations: 60,
            recovery_guesses: true,
            one_step_rescue: true,
            relax_margins: true,
        }
    }
}

/// Longest detection delay accepted [s].
pub const MAX_DETECTION_DELAY: f64 = 1.0;
/// Largest evaluation budget accepted.
pub const MAX_EVALUATIONS: usize = 10_000;

impl ReactionSettings {
    /// Check ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.detection_delay.is_finite()
            && (0.0..=MAX_DETECTION_DELAY).contains(&self.detection_delay))
        {
            return Err(Error::InvalidParameter {
                field: "detection_delay",
                value: self.detection_delay,
                reason: "must be in [0, 1] s",
            });
        }
        if self.max_evaluations == 0 || self.max_evaluations > MAX_EVALUATIONS {
            return Err(Error::InvalidParameter {
                field: "max_evaluations",
                value: self.max_evaluations as f64,
                reason: "must be in 1..=10000",
            });
        }
        Ok(())
    }
}
