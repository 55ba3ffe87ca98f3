//! The record of a walk: one [`StepLog`] per step, the sampled trajectory,
//! the predicted footholds of every replan, the events (pushes, slips, late
//! terrain, in-step reactions), and the summary numbers of the comparison
//! table. The report and the CSV files are made from this record; nothing
//! here knows how they look.
//!
//! Symbols: `x` section state, `q` full state, `u` controls (module
//! [`super`]); energies [J]; `∫ τ² dt` [N²·m²·s].

use super::controller::{Reaction, Replan};
use super::settings::MpcSettings;
use crate::ilqr::Status;
use crate::models::compass_gait::{Controls, Section, State};

/// Something that happened during a walk.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Step during which it happened.
    pub step: usize,
    /// Time since the start of the walk [s].
    pub t: f64,
    pub kind: EventKind,
    /// Size in the unit of its kind: push impulse [N·s] (positive forward),
    /// slip [m]; 1 for a terrain update, 0 for a reaction.
    pub magnitude: f64,
    /// One line for the report, e.g. `push +2.00 N·s`.
    pub label: String,
}

/// One sample of the continuous trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Time since the start of the walk [s].
    pub t: f64,
    /// Step being taken.
    pub step: usize,
    /// Stance toe along the ramp [m].
    pub stance_toe: f64,
    /// Full state `[θst, θsw, θ̇st, θ̇sw]`.
    pub q: State,
}

/// The kinds of [`Event`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventKind {
    /// A hip push acted.
    Push,
    /// The stance toe slipped.
    Slip,
    /// The controller learnt of a terrain update.
    Obstacle,
    /// An in-step reaction changed the gains.
    Reaction,
    /// A push did not act: the step ended (touchdown or fall) before its
    /// time, or the walk ended before its step (`step ≥ steps`).
    PushMissed,
    /// A slip did not act: the walk ended before its step (`step ≥ steps`).
    SlipMissed,
}

impl EventKind {
    /// `push`, `slip`, `obstacle`, `reaction`, `push_missed`, `slip_missed`.
    pub fn name(&self) -> &'static str {
        match self {
            EventKind::Push => "push",
            EventKind::Slip => "slip",
            EventKind::Obstacle => "obstacle",
            EventKind::Reaction => "reaction",
            EventKind::PushMissed => "push_missed",
            EventKind::SlipMissed => "slip_missed",
        }
    }

    /// A scheduled disturbance that did not act ([`EventKind::PushMissed`],
    /// [`EventKind::SlipMissed`]).
    pub fn missed(&self) -> bool {
        matches!(self, EventKind::PushMissed | EventKind::SlipMissed)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum WalkOutcome {
    /// Every step taken.
    Completed { steps: usize },
    /// The plant fell during step `step`, `time` [s] after the start of the walk.
    Fell {
        step: usize,
        time: f64,
        reason: String,
    },
}

impl WalkOutcome {
    /// One line for tables and the report.
    pub fn describe(&self) -> String {
        match self {
            WalkOutcome::Completed { steps } => format!("walked {steps} steps"),
            WalkOutcome::Fell { step, time, reason } => {
                format!("fell at step {step} (t = {time:.3} s): {reason}")
            }
        }
    }
}

/// The log of one step.
#[derive(Clone, Debug, PartialEq)]
pub struct StepLog {
    pub step: usize,
    /// Start of the step (its impact) [s].
    pub t_start: f64,
    /// Duration [s] (up to the fall for a falling step).
    pub duration: f64,
    /// True state at the touchdown starting the step (after any slip).
    pub x: Section,
    /// What the controller measured.
    pub x_measured: Section,
    pub u: Controls,
    pub u_planned: Controls,
    /// Stance toe of this step [m].
    pub foothold: f64,
    /// True terrain cost there.
    pub foothold_cost: f64,
    /// Plant energy at the touchdown [J] (`q⁻`, stance toe `x[3]`).
    pub energy: f64,
    /// Energy minus the passive gait's at the same foothold [J].
    pub energy_deviation: f64,
    /// max over `θst, θ̇st, θ̇sw` of `|x − x_ref|` [rad, rad/s].
    pub deviation: f64,
    /// `∫ τ² dt` [N²·m²·s].
    pub torque_sq: f64,
    /// The outcome label: `impact`, `fell: …`, `no_impact`.
    pub outcome: String,
    pub replan: Option<Replan>,
    /// The unified controller's in-step reaction to a push in this step
    /// (`u` above is the touchdown's; the reaction's gains act from its time on).
    pub reaction: Option<Reaction>,
}

/// Everything a walk produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Walk {
    pub controller: String,
    pub outcome: WalkOutcome,
    pub steps: Vec<StepLog>,
    pub samples: Vec<Sample>,
    /// Each step's predicted footholds, `(step, footholds of steps step, step+1, …)`.
    pub plans: Vec<(usize, Vec<f64>)>,
    /// What happened to the plant and what the controller learnt, in order.
    pub events: Vec<Event>,
    /// State after the last completed step.
    pub x_final: Section,
    /// The passive gait's section state (the reference of the deviations).
    pub x_ref: Section,
}

/// Aggregates for the comparison table.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct WalkSummary {
    pub controller: String,
    pub outcome: String,
    pub fell: bool,
    /// Steps completed before the end or the fall.
    pub steps_walked: usize,
    pub total_foothold_cost: f64,
    pub worst_foothold_cost: f64,
    /// `Σ (ι1 + ι2)` [N·s].
    pub impulse_total: f64,
    /// `Σ ∫ τ² dt` [N²·m²·s].
    pub torque_sq_total: f64,
    /// `Σ ½ uᵀ R u` with the scenario's effort weights.
    pub effort_cost: f64,
    /// Steps after the first push that acted until the deviation from the
    /// passive gait is within the recovery tolerance; `None` when no push
    /// acted or there was no recovery.
    pub recovery_steps: Option<usize>,
    pub max_deviation: f64,
    pub mean_iterations: Option<f64>,
    /// Replans (touchdowns at which the controller planned).
    pub replans: usize,
    pub replans_not_converged: usize,
    /// Replans at which every start fell in the planner's model: no plan.
    pub replans_without_plan: usize,
    /// In-step reactions that changed the gains.
    pub reactions: usize,
}

impl WalkSummary {
    /// The controller planned, and not one of its replans produced a plan:
    /// whatever the walk did, it was not the planner's doing.
    pub fn never_planned(&self) -> bool {
        self.replans > 0 && self.replans_without_plan == self.replans
    }
}

impl Walk {
    /// Deviation of the state after the last step from the passive gait;
    /// infinite after a fall.
    pub fn final_deviation(&self) -> f64 {
        match self.outcome {
            WalkOutcome::Completed { .. } => deviation(&self.x_final, &self.x_ref),
            WalkOutcome::Fell { .. } => f64::INFINITY,
        }
    }

    /// The comparison numbers.
    pub fn summary(&self, settings: &MpcSettings) -> WalkSummary {
        let completed: Vec<&StepLog> = self
            .steps
            .iter()
            .filter(|s| s.outcome == "impact")
            .collect();
        let c = &settings.cost;
        let effort = |u: &Controls| {
            0.5 * (c.r_impulse * (u[0] * u[0] + u[1] * u[1])
                + c.r_kp * (u[2] * u[2] + u[3] * u[3])
                + c.r_kd * (u[4] * u[4] + u[5] * u[5]))
        };
        // The first push that acted (one timed after its step's end did not).
        let first_push = self
            .events
            .iter()
            .filter(|e| e.kind == EventKind::Push)
            .map(|e| e.step)
            .min();
        // Deviation at touchdown n + 1 is the state after step n.
        let recovery_steps = first_push.and_then(|k| {
            self.steps
                .iter()
                .skip(k + 1)
                .map(|s| (s.step, s.deviation))
                .chain(std::iter::once((self.steps.len(), self.final_deviation())))
                .find(|&(_, d)| d <= settings.recovery_tolerance)
                .map(|(n, _)| n - k)
        });
        let replans: Vec<&Replan> = self
            .steps
            .iter()
            .filter_map(|s| s.replan.as_ref())
            .collect();
        let replans_without_plan = replans
            .iter()
            .filter(|r| r.status == Status::InitialRolloutFailed)
            .count();
        let mut outcome = self.outcome.describe();
        if !replans.is_empty() && replans_without_plan == replans.len() {
            outcome.push_str(&format!(
                ", but the planner never produced a plan (every start of its {} replans fell)",
                replans.len()
            ));
        }
        WalkSummary {
            controller: self.controller.clone(),
            outcome,
            fell: matches!(self.outcome, WalkOutcome::Fell { .. }),
            steps_walked: completed.len(),
            total_foothold_cost: self.steps.iter().map(|s| s.foothold_cost).sum(),
            worst_foothold_cost: self
                .steps
                .iter()
                .map(|s| s.foothold_cost)
                .fold(0.0, f64::max),
            impulse_total: self.steps.iter().map(|s| s.u[0] + s.u[1]).sum(),
            torque_sq_total: self.steps.iter().map(|s| s.torque_sq).sum(),
            effort_cost: self.steps.iter().map(|s| effort(&s.u)).sum(),
            recovery_steps,
            max_deviation: self.steps.iter().map(|s| s.deviation).fold(0.0, f64::max),
            mean_iterations: (!replans.is_empty()).then(|| {
                replans.iter().map(|r| r.iterations as f64).sum::<f64>() / replans.len() as f64
            }),
            replans: replans.len(),
            replans_not_converged: replans
                .iter()
                .filter(|r| r.status != Status::Converged)
                .count(),
            replans_without_plan,
            reactions: self
                .steps
                .iter()
                .filter(|s| s.reaction.as_ref().is_some_and(|r| r.changed()))
                .count(),
        }
    }
}

/// max over `θst, θ̇st, θ̇sw` of `|x − x_ref|`.
pub fn deviation(x: &Section, x_ref: &Section) -> f64 {
    (0..3).map(|i| (x[i] - x_ref[i]).abs()).fold(0.0, f64::max)
}
