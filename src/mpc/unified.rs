//! The paper's controller: at every touchdown, iLQR over the next `N` steps
//! chooses footholds, motion and feedback gains together from the measured
//! state, warm-started from the shifted previous plan; the first control
//! plus its feedback `u₀ + K₀ (x − x₀*)`, clamped to the bounds, is applied.
//!
//! When the warm start falls in the planner's model the replan falls back,
//! in order, on: the previous plan's policy (after an in-step reaction),
//! `u = 0`, the footholds-first tracker's rollout, and the recovery guesses
//! ([`super::reaction`]). With none feasible over the horizon, on the ramp a one-step
//! plan from the fallback control (the rescue: the horizon shrinks to what
//! the model can still survive, as the one-step-horizon controller does) is
//! applied if it survives its step, else the tracker's (or the best recovery
//! guess's) control. When all of that fails with the viability margins
//! raised for what the estimate does not know, it is tried once more with
//! the settings' margins (`relax_margins`).
//!
//! Symbols: `x` measured section state, `x_ref` the passive gait's, `u`
//! controls, `d` the model-error estimate (module [`super`]).

use super::controller::{Controller, Decision, Reaction, RecoveryGuess, Replan, Score};
use super::footholds_first::FootholdsFirst;
use super::reaction::{ReactionProblem, TailPolicy, fill_and_score, recovery_candidates};
use super::robust::Robust;
use super::settings::{MpcSettings, PlanFrom, ReactionSettings};
use super::survive::{Lookahead, Survive};
use crate::cost::{Cost, FootholdCost, WalkingCost, WalkingCostSettings};
use crate::error::Error;
use crate::estimate::Adaptation;
use crate::foothold_search::{GlobalOutcome, GlobalSearch};
use crate::gait::Walker;
use crate::hybrid::HybridModel;
use crate::ilqr::{Dynamics, Solver, Status, Tail, clamp};
use crate::models::compass_gait::{Controls, Section, State};
use crate::planner::WalkerDynamics;
use nalgebra::SMatrix;
use std::time::Instant;

/// A plan's `xs`, `us` and feedback gains `K`.
type ShiftedPlan = (Vec<Section>, Vec<Controls>, Vec<SMatrix<f64, 6, 4>>);

/// The unified MPC controller: one solver, set up once. `Clone` so that a
/// replan can be repeated from the same controller state (benchmarks).
#[derive(Clone)]
pub struct Unified {
    solver: Solver<4, 6>,
    /// The one-step rescue solver (`None` when the horizon is one step or
    /// the rescue is off).
    rescue: Option<Solver<4, 6>>,
    dynamics: WalkerDynamics,
    x_ref: Section,
    cost: WalkingCostSettings,
    tail: Tail,
    plan_from: PlanFrom,
    reaction: ReactionSettings,
    cold: bool,
    predicted: Option<Section>,
    guess: Vec<Controls>,
    /// Scratch guess and the best candidate's, for the fallback starts.
    scratch: Vec<Controls>,
    best_guess: Vec<Controls>,
    /// The shifted previous plan (`xs`, `us`, `K`), kept before the warm
    /// solve overwrites it, for the [`RecoveryGuess::PlanPolicy`] guess.
    shifted: Option<ShiftedPlan>,
    /// Recovery guesses when even `u = 0` falls: the footholds-first tracker
    /// aiming at the passive step.
    tracker: FootholdsFirst,
    /// The last touchdown: measured state, applied controls, whether the
    /// solver holds a feasible plan from it.
    touchdown: Option<(Section, Controls, bool)>,
    /// An in-step reaction changed the gains of the step being taken.
    reacted: bool,
    /// A push was detected in the step being taken (its outcome says
    /// nothing about the model's error).
    pushed: bool,
    /// Model-error estimate: gain, the prediction of the step being taken.
    model_error_gain: f64,
    prediction: Option<Section>,
    /// The surviving-start search's buffers (uneven ground).
    survive: Survive,
    /// The global foothold search, when enabled.
    global: Option<Box<GlobalSearch>>,
    /// Parameter estimate and the model rebuilt from it (`None`: off).
    adaptation: Option<Adaptation>,
    /// The safety filter on the sigma models of the estimate (`None`: off,
    /// or no estimate to take them from).
    robust: Option<Robust>,
    settings: MpcSettings,
}

/// How a replan's solves went, fallbacks included.
#[derive(Clone, Copy, Debug)]
struct Attempt {
    status: Status,
    /// The warm start was not the plan kept.
    cold_restart: bool,
    /// The recovery guess the plan (or the applied control) came from.
    recovery: Option<RecoveryGuess>,
    /// The control to apply when no start is feasible.
    fallback_u: Option<Controls>,
    /// What the global foothold search did.
    global: GlobalOutcome,
}

impl Attempt {
    fn failed(&self) -> bool {
        self.status == Status::InitialRolloutFailed
    }
}

impl Unified {
    pub fn new(walker: &Walker, settings: &MpcSettings) -> Result<Unified, Error> {
        settings.reaction.validate()?;
        let horizon = settings.horizon;
        let dynamics = WalkerDynamics::new(walker, &settings.planner)?;
        let global = match settings.global.enabled {
            true => Some(Box::new(GlobalSearch::new(
                &dynamics,
                &walker.gait().section,
                horizon,
                settings.solver,
                &settings.cost,
                &settings.global,
                &settings.estimator.sensor_std,
            )?)),
            false => None,
        };
        let adaptation = (settings.estimator.enabled || settings.estimator.margin_sigmas > 0.0)
            .then(|| Adaptation::new(walker, &settings.estimator))
            .transpose()?;
        let robust = (settings.robust.enabled && adaptation.is_some())
            .then(|| Robust::new(&settings.robust, &settings.planner))
            .transpose()?;
        Ok(Unified {
            solver: Solver::new(horizon, settings.solver)?,
            rescue: (horizon > 1 && settings.reaction.one_step_rescue)
                .then(|| Solver::new(1, settings.solver))
                .transpose()?,
            dynamics,
            x_ref: walker.gait().section,
            cost: settings.cost,
            tail: settings.tail,
            plan_from: settings.plan_from,
            reaction: settings.reaction,
            cold: true,
            predicted: None,
            guess: vec![Controls::zeros(); horizon],
            scratch: vec![Controls::zeros(); horizon],
            best_guess: vec![Controls::zeros(); horizon],
            shifted: (settings.reaction.recovery_guesses || settings.reaction.enabled).then(|| {
                (
                    vec![Section::zeros(); horizon + 1],
                    vec![Controls::zeros(); horizon],
                    vec![SMatrix::zeros(); horizon],
                )
            }),
            tracker: FootholdsFirst::tracker(walker, settings)?,
            touchdown: None,
            reacted: false,
            pushed: false,
            model_error_gain: settings.model_error_gain,
            prediction: None,
            survive: Survive::new(horizon),
            global,
            adaptation,
            robust,
            settings: *settings,
        })
    }

    /// The parameter estimate and the controller's current model, if
    /// estimation or the margins are on.
    pub fn adaptation(&self) -> Option<&Adaptation> {
        self.adaptation.as_ref()
    }

    /// The PD reference the controller commands (its model's passive gait).
    pub fn reference(&self) -> &crate::reference::Reference<4> {
        self.dynamics.walker().model().reference()
    }

    /// At a touchdown (`pushed`: a push was detected in the step just
    /// taken): update the parameter estimate, rebuild the planner's model
    /// from it when it moved ([`crate::estimate`]), and tighten the
    /// viability margins by the spread of what is still unknown. Between
    /// replans: the solve itself is untouched.
    fn adapt(&mut self, x: &Section, pushed: bool) -> Result<(), Error> {
        let Some(adaptation) = self.adaptation.as_mut() else {
            return Ok(());
        };
        if adaptation.observe(x, pushed) {
            let walker = adaptation.walker();
            self.dynamics.set_walker(walker)?;
            self.x_ref = walker.gait().section;
            self.tracker = FootholdsFirst::tracker(walker, &self.settings)?;
        }
        // The closed loop the spread is propagated through: the fallback
        // tracker's fixed feedback at the passive gait, so that the margins
        // move only with what the estimate still does not know. With the
        // plan's own `K₀` (the open loop after a replan that found none)
        // they jumped with every plan — up to their cap after a failed
        // replan — and on 1 cm rough ground the plan the previous replan
        // left was infeasible under the next one's margins: MFPT 38.6
        // against 420 steps (`EXPERIMENTS.md`, "Uneven ground").
        let k = self.tracker.feedback_gain();
        let p = &self.settings.planner;
        let hard = (p.clearance_margin, p.stance_speed_margin);
        let unknowns = adaptation.tightening(&self.dynamics, &k, self.guess.len(), hard);
        // The user's spread, raised to the estimate's where that is wider.
        let user = self.settings.cost;
        self.cost = user.with_spread(user.spread().widest(unknowns.foothold_spread));
        if let Some(robust) = self.robust.as_mut() {
            robust.update(
                adaptation.estimator(),
                adaptation.walker(),
                adaptation.version(),
            );
        }
        self.dynamics
            .set_tightening(unknowns.clearance, unknowns.stance_speed)
    }

    /// The solver (its last plan).
    pub fn solver(&self) -> &Solver<4, 6> {
        &self.solver
    }

    /// The model-error estimate `d` the planner adds to every step.
    pub fn model_error(&self) -> &Section {
        self.dynamics.offset()
    }

    /// `d ← d + β (x̂ − x̂_pred)` unless the step was pushed.
    fn update_model_error(&mut self, x: &Section) -> Result<(), Error> {
        let pushed = std::mem::take(&mut self.pushed);
        if let Some(predicted) = self.prediction.take().filter(|_| !pushed) {
            let d = self.dynamics.offset() + (x - predicted) * self.model_error_gain;
            self.dynamics.set_offset(d)?;
        }
        Ok(())
    }

    /// The state the plan starts from ([`PlanFrom`]).
    fn planning_start(&self, x: &Section) -> Section {
        match (self.plan_from, self.predicted) {
            (PlanFrom::Predicted, Some(p)) => p,
            _ => *x,
        }
    }

    /// Solve from `x`, then fall back start by start while every start falls.
    fn replan<F: FootholdCost>(
        &mut self,
        x: &Section,
        cost: &WalkingCost<F>,
    ) -> Result<Attempt, Error> {
        let warm = !self.cold;
        let reacted = std::mem::take(&mut self.reacted);
        let mut a = Attempt {
            status: self.solve_warm_or_cold(x, cost)?,
            cold_restart: false,
            recovery: None,
            fallback_u: None,
            global: GlobalOutcome::default(),
        };
        if a.failed() && warm && reacted {
            self.restart_from_plan_policy(x, cost, &mut a)?;
        }
        if a.failed() && warm {
            a.cold_restart = true;
            a.status = self
                .solver
                .solve(
                    x,
                    &self.guess,
                    &Lookahead::on(&self.dynamics, &self.tracker),
                    cost,
                )?
                .status;
        }
        if a.failed() {
            self.restart_from_tracker(x, cost, warm && !reacted, &mut a)?;
        }
        if a.failed() {
            self.rescue(x, cost, &mut a)?;
        }
        if a.failed() {
            self.without_tightening(x, cost, warm && !reacted, &mut a)?;
        }
        if let Some(g) = self.global.as_mut() {
            let tracker = &self.tracker;
            let track = |x: &Section, l: f64| tracker.track(x, l);
            (a.global, a.status) =
                g.improve(x, &mut self.solver, a.status, &self.dynamics, cost, &track)?;
            if a.global.won {
                a.recovery = None;
            }
        }
        Ok(a)
    }

    /// The first solve: warm from the shifted plan (kept for the plan-policy
    /// guess), or cold from `u = 0`.
    fn solve_warm_or_cold<C: Cost<4, 6>>(
        &mut self,
        x: &Section,
        cost: &C,
    ) -> Result<Status, Error> {
        if self.cold {
            return Ok(self
                .solver
                .solve(
                    x,
                    &self.guess,
                    &Lookahead::on(&self.dynamics, &self.tracker),
                    cost,
                )?
                .status);
        }
        self.solver.shift(self.tail);
        if let Some((xs, us, ks)) = self.shifted.as_mut() {
            let sol = self.solver.solution();
            xs.copy_from_slice(&sol.xs);
            us.copy_from_slice(&sol.us);
            ks.copy_from_slice(&sol.k_fb);
        }
        if self.dynamics.walker().model().heights().is_some()
            && let Some((xs, us, ks)) = self.shifted.as_ref()
        {
            // On uneven ground (only there): the shifted plan's policy, its
            // last stage and any stage that falls repaired (`mpc::survive`).
            let (lower, upper) = self.dynamics.walker().model().bounds().vectors();
            let last = us.len() - 1;
            let policy = |n: usize, x: &Section| {
                (n < last).then(|| clamp(&(us[n] + ks[n] * (x - xs[n])), &lower, &upper))
            };
            let tracker = &self.tracker;
            let track = |x: &Section, f: f64| tracker.track(x, tracker.passive_step() * f);
            let lookahead = Lookahead::on(&self.dynamics, tracker);
            let repaired = self
                .survive
                .repair(&lookahead, x, &mut self.scratch, &policy, &track);
            if repaired.is_ok() {
                let lookahead = lookahead.with_found(self.survive.found());
                return Ok(self
                    .solver
                    .solve(x, &self.scratch, &lookahead, cost)?
                    .status);
            }
        }
        Ok(self
            .solver
            .solve_warm(x, &Lookahead::on(&self.dynamics, &self.tracker), cost)?
            .status)
    }

    /// After an in-step reaction: start from the policy its candidates were
    /// scored with, when it survives the horizon.
    fn restart_from_plan_policy<C: Cost<4, 6>>(
        &mut self,
        x: &Section,
        cost: &C,
        a: &mut Attempt,
    ) -> Result<(), Error> {
        a.cold_restart = true;
        if self.plan_policy(x, cost).map(|s| s.stages) == Some(self.guess.len()) {
            a.status = self
                .solver
                .solve(
                    x,
                    &self.scratch,
                    &Lookahead::on(&self.dynamics, &self.tracker),
                    cost,
                )?
                .status;
            a.recovery = Some(RecoveryGuess::PlanPolicy);
        }
        Ok(())
    }

    /// Even `u = 0` falls (after a push, or under model error): start from
    /// the searched surviving rollout through the planner's model (`u = 0`
    /// past its longest surviving prefix), then from the recovery guesses.
    fn restart_from_tracker<C: Cost<4, 6>>(
        &mut self,
        x: &Section,
        cost: &C,
        policy: bool,
        a: &mut Attempt,
    ) -> Result<(), Error> {
        a.cold_restart = true;
        // A start whose every step survives, searched depth first
        // (`mpc::survive`): the tracker's rollout when it survives. On the
        // ramp too: under model error the tracker's rollout from a state
        // the plant reached can fall where a searched one walks (the
        // held-out mismatch sweep's first-step falls, `EXPERIMENTS.md`).
        let tracker = &self.tracker;
        let track = |x: &Section, f: f64| tracker.track(x, tracker.passive_step() * f);
        let lookahead = Lookahead::on(&self.dynamics, tracker);
        // An incomplete prefix is still tried: `u = 0` past it may survive.
        // Restarted with fresh candidates on uneven ground only (the ramp
        // keeps its one pass, and its bits).
        let restarts = match lookahead.lookahead {
            true => self.settings.search_restarts,
            false => 0,
        };
        let _ = self.survive.search(
            &lookahead,
            x,
            &mut self.scratch,
            &track,
            self.settings.search_budget,
            restarts,
        );
        let tracker_u = self.scratch[0];
        let lookahead = lookahead.with_found(self.survive.found());
        a.status = self
            .solver
            .solve(x, &self.scratch, &lookahead, cost)?
            .status;
        a.fallback_u = Some(tracker_u);
        if a.failed() && self.reaction.recovery_guesses {
            a.recovery = self.recovery(x, &tracker_u, policy, cost);
            if a.recovery.is_some() {
                a.fallback_u = Some(self.best_guess[0]);
                a.status = self
                    .solver
                    .solve(
                        x,
                        &self.best_guess,
                        &Lookahead::on(&self.dynamics, &self.tracker),
                        cost,
                    )?
                    .status;
            }
        }
        Ok(())
    }

    /// No start survives the horizon: plan one step, from the fallback
    /// control and then from `u = 0`, and apply its control if its step
    /// survives. Under model error the model's horizon can be unviable from
    /// a state the plant still walks out of (the held-out mismatch sweep,
    /// `EXPERIMENTS.md`), and one step planned with all six controls beats
    /// a control chosen for a horizon that fell.
    fn rescue<C: Cost<4, 6>>(
        &mut self,
        x: &Section,
        cost: &C,
        a: &mut Attempt,
    ) -> Result<(), Error> {
        // Not on uneven ground, where the fallback control comes from the
        // searched surviving start: there the one-step plan, even required
        // to leave the tracker one more surviving step, walked
        // `scenarios/stairs_up.toml` 12 steps against 30 without it.
        if self.dynamics.walker().model().heights().is_some() {
            return Ok(());
        }
        let Some(solver) = self.rescue.as_mut() else {
            return Ok(());
        };
        for guess in [
            a.fallback_u.unwrap_or_else(Controls::zeros),
            Controls::zeros(),
        ] {
            let sol = solver.solve(x, &[guess], &self.dynamics, cost)?;
            if sol.status != Status::InitialRolloutFailed {
                a.fallback_u = Some(sol.us[0]);
                a.recovery = Some(RecoveryGuess::OneStep);
                return Ok(());
            }
        }
        Ok(())
    }

    /// Nothing survives in the model with the margins raised for what is
    /// unknown: on the ramp, the same starts and rescue with the settings'
    /// margins only.
    /// The raised margins ask for room the plant may need; where no control
    /// leaves that room, one that keeps the walker up in the model beats one
    /// chosen from starts that all fell (the held-out mismatch sweep's
    /// first-step falls, `EXPERIMENTS.md`). Restored afterwards.
    fn without_tightening<C: Cost<4, 6>>(
        &mut self,
        x: &Section,
        cost: &C,
        policy: bool,
        a: &mut Attempt,
    ) -> Result<(), Error> {
        // Not on uneven ground, where the searched surviving start is the
        // fallback (as for the rescue): there the relaxed plan walked
        // `scenarios/stairs_up.toml` at +1.5 cm risers 24 steps against 30.
        let (clearance, stance_speed) = self.dynamics.tightening();
        let uneven = self.dynamics.walker().model().heights().is_some();
        if !self.reaction.relax_margins || uneven || (clearance == 0.0 && stance_speed == 0.0) {
            return Ok(());
        }
        self.dynamics.set_tightening(0.0, 0.0)?;
        let mut retry = *a;
        let result = self
            .restart_from_tracker(x, cost, policy, &mut retry)
            .and_then(|()| match retry.failed() {
                true => self.rescue(x, cost, &mut retry),
                false => Ok(()),
            });
        self.dynamics.set_tightening(clearance, stance_speed)?;
        result?;
        if !retry.failed() || retry.recovery == Some(RecoveryGuess::OneStep) {
            *a = retry;
        }
        Ok(())
    }

    /// The control to apply and the record of the replan; remembers the
    /// touchdown and the predictions the next replan needs.
    /// `start`: when the replan began (its recorded time includes the
    /// safety filter).
    fn commit(&mut self, x: &Section, a: Attempt, start: Instant) -> Decision {
        let (lower, upper) = self.dynamics.walker().model().bounds().vectors();
        let sol = self.solver.solution();
        let failed = a.failed();
        self.cold = failed;
        let (u_planned, u) = if failed {
            // No feasible plan: apply the tracker's control (or the best recovery guess's).
            let u = a.fallback_u.unwrap_or_else(Controls::zeros);
            (u, u)
        } else {
            let u0 = sol.us[0];
            (
                u0,
                clamp(&(u0 + sol.k_fb[0] * (x - sol.xs[0])), &lower, &upper),
            )
        };
        let (u, safety) = match self.robust.as_ref() {
            Some(robust) => {
                let plan = (!failed).then_some(sol);
                let (u, check) = robust.filter(x, &u, plan, &self.tracker, &self.dynamics);
                (u, Some(check))
            }
            None => (u, None),
        };
        let time_s = start.elapsed().as_secs_f64();
        let wants = self.plan_from == PlanFrom::Predicted || self.model_error_gain > 0.0;
        let prediction = wants.then(|| self.dynamics.step(x, &u)).flatten();
        self.prediction = prediction.filter(|_| self.model_error_gain > 0.0);
        self.predicted = prediction.filter(|_| self.plan_from == PlanFrom::Predicted);
        self.touchdown = Some((*x, u, !failed));
        if let Some(adaptation) = self.adaptation.as_mut() {
            adaptation.record(x, &u);
        }
        let footholds = if failed {
            Vec::new()
        } else {
            sol.xs[1..].iter().map(|x| x[3]).collect()
        };
        Decision {
            u,
            u_planned,
            footholds,
            replan: Some(Replan {
                status: a.status,
                iterations: sol.iterations,
                cost: sol.cost,
                terrain_cost: sol.terrain_cost,
                history: sol.history.clone(),
                cold_restart: a.cold_restart,
                recovery_guess: a.recovery,
                time_s,
                global: a.global,
                safety,
            }),
        }
    }

    /// The recovery guesses of [`super::reaction`]'s module docs, from `x`:
    /// the chosen guess (left in `best_guess`) — the cheapest that survives
    /// the horizon, else the one that survives the most steps if it beats
    /// the tracker's guess (the tracker at every stage; stage-0 control
    /// `tracker_u`) — or `None`. The previous plan's policy is a candidate
    /// when `policy` (a plan was held and it was not tried already).
    fn recovery<C: Cost<4, 6>>(
        &mut self,
        x: &Section,
        tracker_u: &Controls,
        policy: bool,
        cost: &C,
    ) -> Option<RecoveryGuess> {
        let (lower, upper) = self.dynamics.walker().model().bounds().vectors();
        let horizon = self.guess.len();
        let tracker_score = fill_and_score(
            &mut self.scratch,
            x,
            &|_, _| None,
            &self.tracker,
            &self.dynamics,
            cost,
        );
        let mut best: Option<(RecoveryGuess, Score)> = None;
        if policy && let Some(score) = self.plan_policy(x, cost) {
            best = Some((RecoveryGuess::PlanPolicy, score));
            self.best_guess.copy_from_slice(&self.scratch);
        }
        for (i, u0) in recovery_candidates(tracker_u, &lower, &upper).enumerate() {
            let score = fill_and_score(
                &mut self.scratch,
                x,
                &|n, _| (n == 0).then_some(u0),
                &self.tracker,
                &self.dynamics,
                cost,
            );
            if best.is_none_or(|(_, b)| score.beats(&b)) {
                best = Some((RecoveryGuess::Preset(i), score));
                self.best_guess.copy_from_slice(&self.scratch);
            }
        }
        match best {
            Some((g, b)) if b.stages == horizon || (b.stages > 0 && b.beats(&tracker_score)) => {
                Some(g)
            }
            _ => None,
        }
    }

    /// Roll the shifted previous plan's feedback policy
    /// `clamp(u_n + K_n (x_n − x_n*))` out from `x` into `scratch` and score
    /// it; `None` when no plan is kept.
    fn plan_policy<C: Cost<4, 6>>(&mut self, x: &Section, cost: &C) -> Option<Score> {
        let (lower, upper) = self.dynamics.walker().model().bounds().vectors();
        let (xs, us, ks) = self.shifted.as_ref()?;
        let policy =
            |n: usize, x: &Section| Some(clamp(&(us[n] + ks[n] * (x - xs[n])), &lower, &upper));
        Some(fill_and_score(
            &mut self.scratch,
            x,
            &policy,
            &self.tracker,
            &self.dynamics,
            cost,
        ))
    }
}

impl Controller for Unified {
    fn name(&self) -> &'static str {
        "unified"
    }

    /// Replan from `x` (measured) on `view` and return the control to apply.
    fn decide(&mut self, x: &Section, view: &dyn FootholdCost) -> Result<Decision, Error> {
        self.adapt(x, self.pushed)?;
        self.update_model_error(x)?;
        let cost = WalkingCost::new(self.x_ref, view, self.cost)?;
        let x_plan = self.planning_start(x);
        let start = Instant::now();
        let attempt = self.replan(&x_plan, &cost)?;
        Ok(self.commit(x, attempt, start))
    }

    fn next_foothold(&self, x: &Section) -> Option<f64> {
        let model = self.dynamics.walker().model();
        Some(x[3] + model.step_length(&model.lift(x)))
    }

    fn reacts_within_step(&self) -> bool {
        self.reaction.enabled
    }

    fn reference(&self) -> Option<(u64, &crate::reference::Reference<4>)> {
        let version = self.adaptation.as_ref()?.version();
        Some((version, Unified::reference(self)))
    }

    /// React within the current step to a push detected at `t` [s] after
    /// the impact, from the measured full state `q` (module
    /// [`super::reaction`]). `None` before the first touchdown.
    fn react(
        &mut self,
        t: f64,
        q: &State,
        view: &dyn FootholdCost,
    ) -> Result<Option<Reaction>, Error> {
        let Some((x_start, u, plan_ok)) = self.touchdown else {
            return Ok(None);
        };
        self.pushed = true;
        let cost = WalkingCost::new(self.x_ref, view, self.cost)?;
        let start = Instant::now();
        let sol = self.solver.solution();
        let problem = ReactionProblem {
            dynamics: &self.dynamics,
            cost: &cost,
            tail: if plan_ok {
                TailPolicy::Plan(sol)
            } else {
                TailPolicy::Tracker(&self.tracker)
            },
            horizon: self.guess.len(),
            x_start,
            t,
            q: *q,
            u,
        };
        let solved = problem.solve(self.reaction.max_evaluations);
        let time_s = start.elapsed().as_secs_f64();
        if self.plan_from == PlanFrom::Predicted {
            self.predicted = solved.x_next;
        }
        self.touchdown = Some((x_start, solved.u, plan_ok));
        self.reacted = solved.u != u;
        Ok(Some(Reaction {
            time: t,
            q_measured: *q,
            u_before: u,
            u: solved.u,
            planned: solved.planned,
            chosen: solved.chosen,
            evaluations: solved.evaluations,
            time_s,
        }))
    }
}
