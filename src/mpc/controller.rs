//! The interface between the walk loop and a controller, and the records of
//! what a controller did. Only measurements cross it: the measured section
//! state at a touchdown, the measured full state after a detected push, and
//! the view of the terrain the controller may see — never the plant.
//!
//! Symbols: `x` section state, `q` full state, `u` controls (module
//! [`super`]); `K₀` the plan's first feedback gain.

use crate::cost::FootholdCost;
use crate::error::Error;
use crate::ilqr::{Iteration, Status};
use crate::models::compass_gait::{Controls, Section, State};

/// A controller of the walk loop ([`super::run::walk`]).
pub trait Controller {
    /// Name in tables and files (`unified`, `footholds-first`, `passive`).
    fn name(&self) -> &'static str;

    /// At a touchdown: from the measured section state `x` and what it sees
    /// of the terrain, the control to apply during the coming step.
    fn decide(&mut self, x: &Section, view: &dyn FootholdCost) -> Result<Decision, Error>;

    /// Whether the controller re-chooses the rest of a pushed step's
    /// controls ([`Controller::react`]). Default `false`: the plant then
    /// swings through the push without pausing for it.
    fn reacts_within_step(&self) -> bool {
        false
    }

    /// The PD reference `qᵈ(t)` the controller commands, with a version
    /// that changes whenever the reference does (an estimating controller
    /// re-finds its model's passive gait). The robot tracks it from the
    /// next step on. Default `None`: the reference the plant was built with.
    fn reference(&self) -> Option<(u64, &crate::reference::Reference<4>)> {
        None
    }

    /// Where the controller believes the stance foot of the coming step will
    /// be [m], from the measured section state `x` and its own (estimated)
    /// model; the ground centres the controller's view there. Default
    /// `None`: with the model the controller was set up with.
    fn next_foothold(&self, _x: &Section) -> Option<f64> {
        None
    }

    /// A push was detected: `t` [s] after the step's impact the measured
    /// full state is `q`. The controls for the rest of the swing (only the
    /// gains can still act) and what the search did; `None` keeps the
    /// step's controls. Default `None`.
    fn react(
        &mut self,
        _t: f64,
        _q: &State,
        _view: &dyn FootholdCost,
    ) -> Result<Option<Reaction>, Error> {
        Ok(None)
    }
}

/// `u = 0` at every step: the passive walker.
#[derive(Clone, Copy, Debug, Default)]
pub struct Passive;

impl Controller for Passive {
    fn name(&self) -> &'static str {
        "passive"
    }
    fn decide(&mut self, _x: &Section, _view: &dyn FootholdCost) -> Result<Decision, Error> {
        Ok(Decision::open_loop(Controls::zeros()))
    }
}

/// What a controller decided at a touchdown.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    /// Applied control (within bounds).
    pub u: Controls,
    /// The plan's `u₀` before feedback.
    pub u_planned: Controls,
    /// Predicted footholds of steps `n, n+1, …` (the first is already fixed
    /// by the state).
    pub footholds: Vec<f64>,
    pub replan: Option<Replan>,
}

impl Decision {
    /// `u` with no plan behind it.
    pub fn open_loop(u: Controls) -> Decision {
        Decision {
            u,
            u_planned: u,
            footholds: Vec::new(),
            replan: None,
        }
    }
}

/// A replan: how the solve went.
#[derive(Clone, Debug, PartialEq)]
pub struct Replan {
    pub status: Status,
    pub iterations: usize,
    /// Planned total cost and its terrain part (planner's view).
    pub cost: f64,
    pub terrain_cost: f64,
    /// The solver's iteration history (its `time_s` is wall time).
    pub history: Vec<Iteration>,
    /// The warm start fell from the measured state and the plan was
    /// recomputed from another guess (`u = 0`, the tracker's rollout, a
    /// recovery guess).
    pub cold_restart: bool,
    /// The recovery guess used, if one was: after an in-step reaction, the
    /// [`RecoveryGuess::PlanPolicy`] start when the warm start fell; when
    /// the warm start, `u = 0` and the tracker's guess all fell, the best
    /// recovery guess (as the iLQR start, or for the applied control when
    /// none survived the horizon); [`RecoveryGuess::OneStep`] when no start
    /// survived the horizon and the one-step rescue plan was applied.
    /// `None` otherwise or when none beat the tracker's.
    pub recovery_guess: Option<RecoveryGuess>,
    /// Wall time of the replan [s]. Not deterministic.
    pub time_s: f64,
    /// What the global foothold search did in this replan.
    pub global: crate::foothold_search::GlobalOutcome,
    /// What the safety filter did to the committed control, when it ran.
    pub safety: Option<super::robust::SafetyCheck>,
}

/// Which recovery guess started a replan ([`super::reaction`]'s docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecoveryGuess {
    /// The previous plan's feedback policy `clamp(u_n + K_n (x − x_n*))`,
    /// shifted by one step, rolled out from the measured state.
    PlanPolicy,
    /// Entry `i` of [`super::reaction::recovery_candidates`].
    Preset(usize),
    /// No start survived the horizon: the control of a one-step plan
    /// ([`super::unified`]'s rescue).
    OneStep,
}

/// How a candidate did in the planner's model: whole steps survived
/// (0 = the current swing falls, `N` = the whole remaining plan) and its
/// cost (what the cost includes is the scorer's: `mpc::reaction`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Score {
    pub stages: usize,
    pub cost: f64,
}

impl Score {
    /// Falls at once.
    pub const FELL: Score = Score {
        stages: 0,
        cost: f64::INFINITY,
    };

    /// `stages` survived at `cost` (`Σ L_n + Φ`); a cost that is not finite
    /// counts as infinite.
    pub fn new(stages: usize, cost: f64) -> Score {
        Score {
            stages,
            cost: if cost.is_finite() {
                cost
            } else {
                f64::INFINITY
            },
        }
    }

    /// Lexicographic: more steps survived, then lower cost.
    pub fn beats(&self, other: &Score) -> bool {
        self.stages > other.stages || (self.stages == other.stages && self.cost < other.cost)
    }
}

/// What an in-step reaction did.
#[derive(Clone, Debug, PartialEq)]
pub struct Reaction {
    /// Time after the impact at which the new gains act [s].
    pub time: f64,
    /// The measured full state `[θst, θsw, θ̇st, θ̇sw]` then.
    pub q_measured: State,
    /// Controls of the step before the reaction (applied at the touchdown).
    pub u_before: Controls,
    /// Controls for the rest of the swing (same impulses, new gains).
    pub u: Controls,
    /// Score of the planned gains and of the chosen ones.
    pub planned: Score,
    pub chosen: Score,
    /// Candidates evaluated.
    pub evaluations: usize,
    /// Wall time of the search [s]. Not deterministic.
    pub time_s: f64,
}

impl Reaction {
    /// Did the reaction change the gains?
    pub fn changed(&self) -> bool {
        self.u != self.u_before
    }
}
