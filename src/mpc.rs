//! Model-predictive control over footsteps (paper §III-C, last paragraph):
//! at every touchdown measure the state, warm-start from the shifted plan,
//! replan `N` steps with iLQR, apply `u₀ + K₀ (x − x₀*)` clamped to the
//! bounds, simulate one step of the plant (which may differ from the model
//! and be disturbed), repeat.
//!
//! Symbols and units:
//! - `x = [θst⁻, θ̇st⁻, θ̇sw⁻, p]` section state just before a touchdown
//!   [rad, rad/s, rad/s, m]; `x_ref` the passive gait's section state;
//!   `q = [θst, θsw, θ̇st, θ̇sw]` the full state.
//! - `u = [ι1, ι2, kp1, kp2, kd1, kd2]` [N·s, N·s, N·m/rad, N·m/rad,
//!   N·m·s/rad, N·m·s/rad]; `k_fb` (`K₀`) the first feedback gain of the plan.
//! - step `n` is the swing from touchdown `n` (state `x_n`) to touchdown
//!   `n + 1`; its stance toe, the **foothold of step n**, is
//!   `x_{n+1}[3] = x_n[3] + step_length(q⁻(x_n))` [m] along the ramp.
//! - `t` time since the start of the walk [s]; a push acts at `time` [s]
//!   after the impact that starts its step.
//!
//! What the plant may do to the walker ([`Disturbances`]): a hip push
//! ([`Push`], impulse [N·s]), a stance-toe slip ([`Slip`], [m]), sensor noise
//! ([`SensorNoise`], seeded ChaCha8, Gaussian by Box–Muller) and terrain the
//! planner learns late (a [`Ground`] whose [`Ground::view`] depends on the
//! step). Parameter mismatch: the [`Plant`] has its own parameters and the
//! planner's PD reference.
//!
//! A fall of the plant ends the walk and is reported in [`Walk::outcome`];
//! it is never an error.
//!
//! Allocation: the iLQR solver is set up once per walk and a replan does not
//! allocate (`tests/no_alloc.rs`, `tests/mpc.rs`). The loop itself allocates
//! outside the replan: the step log, trajectory samples, the recorded plan
//! and iteration history (one `Vec` each per step), the integrator records
//! of a plant step (a buffer reused across steps), and whatever
//! [`Ground::view`] builds (the terrain adapter builds the windowed map of
//! the step).

use crate::baseline::{FootholdsFirst, FootholdsFirstSettings};
use crate::cost::{FootholdCost, WalkingCost, WalkingCostSettings};
use crate::error::Error;
use crate::estimate::{Adaptation, EstimatorSettings};
use crate::gait::Walker;
use crate::hybrid::HybridModel;
use crate::ilqr::{Iteration, Settings as SolverSettings, Solver, Status, Tail};
use crate::integrate::{Settings, StepRecord};
use crate::models::compass_gait::{CompassGait, ControlBounds, Controls, Params, Section, State};
use crate::planner::{PlannerSettings, WalkerDynamics};
use crate::report::TerrainProfile;
use crate::return_map::{ReturnMap, StepOutcome, Swinging};
use crate::terrain::{
    LocalModelSettings, LocalQuadratic, PerceptionWindow, TerrainMap, TerrainTimeline,
};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use std::time::Instant;

pub mod reaction;
pub use reaction::{
    GAIN_PRESETS, MAX_DETECTION_DELAY, MAX_EVALUATIONS, Reaction, ReactionSettings, Score,
    recovery_candidates,
};
use reaction::{ReactionProblem, TailPolicy, fill_and_score};

/// What the walker stands on: the true cost of a foothold, and what the
/// planner knows of it at each step.
pub trait Ground {
    /// The planner's view at one step (a foothold cost with local models).
    type View<'a>: FootholdCost
    where
        Self: 'a;
    /// True cost `c(s)` of a foothold at `s` [m] (every late update included:
    /// the obstacle is there, the planner just has not seen it).
    fn cost(&self, s: f64) -> f64;
    /// What the planner knows at MPC step `step` with its stance foot at
    /// `foothold` [m] (perception window, updates known so far).
    fn view(&self, step: usize, foothold: f64) -> Self::View<'_>;
    /// Steps at which the planner learns something new, with a label (for
    /// the report's "obstacle" markers). Default none.
    fn reveals(&self) -> Vec<(usize, String)> {
        Vec::new()
    }
    /// The true cost sampled along the ramp, for the report. Default empty.
    fn profile(&self) -> TerrainProfile {
        TerrainProfile::default()
    }
}

/// A ground known completely from the start, given by one foothold cost.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Static<F>(pub F);

impl<F: FootholdCost> Ground for Static<F> {
    type View<'a>
        = &'a F
    where
        F: 'a;
    fn cost(&self, s: f64) -> f64 {
        self.0.cost(s)
    }
    fn view(&self, _step: usize, _foothold: f64) -> &F {
        &self.0
    }
    fn profile(&self) -> TerrainProfile {
        let s: Vec<f64> = (0..=2000).map(|i| i as f64 * 0.01).collect();
        let cost = s.iter().map(|&s| self.0.cost(s)).collect();
        TerrainProfile { s, cost }
    }
}

/// Where the replan starts from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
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
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MpcSettings {
    /// Look-ahead `N` [steps]. Default 10 (paper).
    pub horizon: usize,
    /// Steps to walk. Default 30.
    pub steps: usize,
    /// How the shifted plan's last control is filled. Default [`Tail::Zero`]
    /// (passive: the final cost asks for the passive gait anyway).
    pub tail: Tail,
    /// Where the replan starts. Default [`PlanFrom::Measured`].
    pub plan_from: PlanFrom,
    /// iLQR settings. Default [`SolverSettings::default`].
    pub solver: SolverSettings,
    /// Planner model accuracy and lineariser. Default fast + analytic.
    pub planner: PlannerSettings,
    /// Cost weights. Default [`WalkingCostSettings::default`].
    pub cost: WalkingCostSettings,
    /// Trajectory sampling rate [Hz] (plus the exact frames at every impact).
    /// Default 60.
    pub frame_rate: f64,
    /// A step counts as recovered from a push when its deviation from the
    /// passive gait (max over `θst, θ̇st, θ̇sw` [rad, rad/s]) is at most this.
    /// Default 0.02.
    pub recovery_tolerance: f64,
    /// The unified controller's in-step reaction to a push and its recovery
    /// guesses. Default [`ReactionSettings::default`].
    pub reaction: ReactionSettings,
    /// Gain `β ∈ [0, 1]` of the unified controller's model-error estimate
    /// (offset-free MPC): after each step, `d ← d + β (x̂ − x̂_pred)` with
    /// `x̂_pred` the planner's prediction of that step (offset included),
    /// and every planned step becomes `P(x, u) + d`. A step with a detected
    /// push is not used. 0 turns it off. Default 0 (off): on twelve
    /// mismatched or noisy variants of the default walk it turned three
    /// falls into two different ones (`docs/mpc.md`).
    pub model_error_gain: f64,
    /// The unified controller's online parameter estimate, the model it
    /// replans with, and the margins for what is still unknown
    /// ([`crate::estimate`]). Default [`EstimatorSettings::default`].
    pub estimator: EstimatorSettings,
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
            estimator: EstimatorSettings::default(),
        }
    }
}

/// Longest walk accepted [steps].
pub const MAX_STEPS: usize = 100_000;

impl MpcSettings {
    /// Check ranges. The error names the field and value.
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
        self.reaction.validate()?;
        self.estimator.validate()?;
        self.solver.validate()?;
        self.cost.validate()?;
        Ok(())
    }
}

/// A push on the hip.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// Step during which it acts.
    pub step: usize,
    /// Time after the impact that starts the step [s], ≥ 0.
    pub time: f64,
    /// Horizontal impulse [N·s], positive forward (downhill).
    pub impulse: f64,
    /// Vertical impulse [N·s], positive up. Default 0.
    #[serde(default)]
    pub vertical: f64,
}

/// The stance toe slips: the foothold of step `step` is displaced.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Slip {
    /// Step whose stance toe slips (just after its touchdown).
    pub step: usize,
    /// Displacement along the ramp [m], positive forward.
    pub distance: f64,
}

/// Gaussian measurement noise on the section state, seeded.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorNoise {
    /// Seed of the ChaCha8 generator.
    pub seed: u64,
    /// Standard deviations of `[θst, θ̇st, θ̇sw, p]` [rad, rad/s, rad/s, m], ≥ 0.
    pub std: [f64; 4],
}

/// What happens to the plant that the planner does not expect.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Disturbances {
    pub pushes: Vec<Push>,
    pub slips: Vec<Slip>,
    pub noise: Option<SensorNoise>,
}

impl Disturbances {
    /// Check ranges; the field is named with its index.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field, value: f64, reason| {
            Err(Error::InvalidParameter {
                field,
                value,
                reason,
            })
        };
        for p in &self.pushes {
            if !(p.time.is_finite() && p.time >= 0.0) {
                return bad("push.time", p.time, "must be finite and >= 0");
            }
            if !p.impulse.is_finite() || !p.vertical.is_finite() {
                return bad("push.impulse", p.impulse, "must be finite");
            }
        }
        for s in &self.slips {
            if !s.distance.is_finite() {
                return bad("slip.distance", s.distance, "must be finite");
            }
        }
        if let Some(n) = &self.noise
            && let Some(&v) = n.std.iter().find(|v| !(v.is_finite() && **v >= 0.0))
        {
            return bad("noise.std", v, "must be finite and >= 0");
        }
        Ok(())
    }
}

/// The simulated robot: its own parameters (mismatch), the planner's PD
/// reference (the controller's), accurate integration.
#[derive(Clone, Debug)]
pub struct Plant {
    model: CompassGait,
    settings: Settings,
}

/// One simulated plant step.
#[derive(Clone, Debug)]
pub struct PlantStep {
    /// How it ended (a fall is a value).
    pub outcome: StepOutcome<4, 4>,
    /// Full state just after the impact that started the step.
    pub q_plus: State,
    /// Time after the impact at which a push was applied [s], if one was.
    pub push_time: Option<f64>,
    /// `∫ τ² dt` over the swing [N²·m²·s] (Simpson on every integrator step).
    pub torque_sq: f64,
}

impl Plant {
    /// A plant with parameters `params` tracking the PD reference of
    /// `controller` (the planner's walker), integrated with `settings`.
    pub fn new(
        params: Params,
        bounds: ControlBounds,
        controller: &Walker,
        settings: Settings,
    ) -> Result<Plant, Error> {
        let model = CompassGait::new(params, bounds)?
            .with_reference(controller.model().reference().clone());
        // Reuse the walker's validation of integrator settings.
        controller.with_settings(settings)?;
        Ok(Plant { model, settings })
    }

    /// Track the controller's new PD reference from the next step on.
    pub fn set_reference(&mut self, reference: &crate::reference::Reference<4>) {
        self.model = self.model.clone().with_reference(reference.clone());
    }

    /// The plant's model.
    pub fn model(&self) -> &CompassGait {
        &self.model
    }

    fn map(&self) -> ReturnMap<'_, CompassGait> {
        ReturnMap::new(&self.model, self.settings)
    }

    /// Hip torque of the PD law at `(t, q)` [N·m].
    fn torque(&self, t: f64, q: &State, u: &Controls) -> f64 {
        let d = q - self.model.reference().eval(t);
        -(u[2] * d[0] + u[3] * d[1] + u[4] * d[2] + u[5] * d[3])
    }

    /// One step from `x` with `u`, a push if given; every accepted
    /// integrator step is pushed to `records` (cleared first).
    pub fn step(
        &self,
        x: &Section,
        u: &Controls,
        push: Option<&Push>,
        records: &mut Vec<StepRecord<State>>,
    ) -> PlantStep {
        records.clear();
        let q_plus = self.model.reset(&self.model.lift(x), u);
        let map = self.map();
        let mut observe = |r: &StepRecord<State>| records.push(*r);
        let t_pause = push.map_or(f64::INFINITY, |p| p.time);
        let mut push_time = None;
        let outcome = match map.swing::<4, 4, 6>(x, 0.0, &q_plus, u, t_pause, Some(&mut observe)) {
            Swinging::Ended(o) => o,
            Swinging::Paused { time, q } => {
                let p = push.map_or([0.0, 0.0], |p| [p.impulse, p.vertical]);
                let q_pushed = self.model.hip_impulse(&q, p);
                push_time = Some(time);
                match map.swing::<4, 4, 6>(x, time, &q_pushed, u, f64::INFINITY, Some(&mut observe))
                {
                    Swinging::Ended(o) => o,
                    Swinging::Paused { time, q } => StepOutcome::NoImpact { time, q },
                }
            }
        };
        let outcome = match outcome {
            StepOutcome::Impact(mut s) => {
                s.q_plus = q_plus;
                StepOutcome::Impact(s)
            }
            o => o,
        };
        let torque_sq = self.torque_sq(records, u, None);
        PlantStep {
            outcome,
            q_plus,
            push_time,
            torque_sq,
        }
    }

    /// `∫ τ² dt` over `records` (Simpson on every integrator step), with the
    /// controls `u` up to record `switch.0` and `switch.1` from it on.
    fn torque_sq(
        &self,
        records: &[StepRecord<State>],
        u: &Controls,
        switch: Option<(usize, Controls)>,
    ) -> f64 {
        records
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let u = match &switch {
                    Some((from, u_new)) if i >= *from => u_new,
                    _ => u,
                };
                let h = r.t1 - r.t0;
                let ym = hermite(r, 0.5);
                let f = |t: f64, y: &State| self.torque(t, y, u).powi(2);
                h / 6.0 * (f(r.t0, &r.y0) + 4.0 * f(r.t0 + 0.5 * h, &ym) + f(r.t1, &r.y1))
            })
            .sum()
    }

    /// One step from `x` with `u` and the push `push`, with a controller
    /// that reacts within the step: the swing pauses at the push (the
    /// impulse is applied), then again `delay` [s] later, where `react` gets
    /// the time after the impact [s] and the true full state and returns
    /// the controls for the rest of the swing (only the gains matter: the
    /// impulses of the step were applied at its impact). A swing that ends
    /// before either pause ends as without it. [`PlantStep::torque_sq`] uses
    /// each part's gains.
    pub fn step_reacting(
        &self,
        x: &Section,
        u: &Controls,
        push: &Push,
        delay: f64,
        react: &mut dyn FnMut(f64, &State) -> Controls,
        records: &mut Vec<StepRecord<State>>,
    ) -> PlantStep {
        records.clear();
        let q_plus = self.model.reset(&self.model.lift(x), u);
        let map = self.map();
        let mut u_now = *u;
        let mut switch = None;
        let mut push_time = None;
        let (mut t, mut q) = (0.0, q_plus);
        let outcome = loop {
            let t_pause = match push_time {
                None => push.time,
                Some(tp) if switch.is_none() => tp + delay,
                Some(_) => f64::INFINITY,
            };
            let swung = {
                let mut observe = |r: &StepRecord<State>| records.push(*r);
                map.swing::<4, 4, 6>(x, t, &q, &u_now, t_pause, Some(&mut observe))
            };
            match swung {
                Swinging::Ended(o) => break o,
                Swinging::Paused { time, q: qp } if t_pause.is_finite() => {
                    t = time;
                    if push_time.is_none() {
                        q = self.model.hip_impulse(&qp, [push.impulse, push.vertical]);
                        push_time = Some(time);
                    } else {
                        q = qp;
                        let new = react(time, &qp);
                        let mut u_new = u_now;
                        for i in 2..6 {
                            u_new[i] = new[i];
                        }
                        switch = Some((records.len(), u_new));
                        u_now = u_new;
                    }
                }
                Swinging::Paused { time, q } => break StepOutcome::NoImpact { time, q },
            }
        };
        let outcome = match outcome {
            StepOutcome::Impact(mut s) => {
                s.q_plus = q_plus;
                StepOutcome::Impact(s)
            }
            o => o,
        };
        let torque_sq = self.torque_sq(records, u, switch);
        PlantStep {
            outcome,
            q_plus,
            push_time,
            torque_sq,
        }
    }
}

/// Cubic Hermite interpolation on one integrator step at fraction `s ∈ [0, 1]`.
fn hermite(r: &StepRecord<State>, s: f64) -> State {
    let h = r.t1 - r.t0;
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    r.y0 * h00 + r.f0 * (h10 * h) + r.y1 * h01 + r.f1 * (h11 * h)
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
    /// none survived the horizon). `None` otherwise or when none beat the
    /// tracker's.
    pub recovery_guess: Option<RecoveryGuess>,
    /// Wall time of the replan [s]. Not deterministic.
    pub time_s: f64,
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

/// The controllers compared by `stepwise walk --compare`.
#[derive(Clone, Debug, PartialEq)]
pub enum ControllerKind {
    /// The paper's: iLQR over footsteps chooses footholds, motion and gains
    /// together, replanned every step.
    Unified,
    /// `u = 0`.
    Passive,
    /// Footholds by a discrete search, then a fixed tracking controller
    /// ([`crate::baseline`]).
    FootholdsFirst(FootholdsFirstSettings),
}

impl ControllerKind {
    /// `unified`, `passive`, `footholds-first`.
    pub fn name(&self) -> &'static str {
        match self {
            ControllerKind::Unified => "unified",
            ControllerKind::Passive => "passive",
            ControllerKind::FootholdsFirst(_) => "footholds-first",
        }
    }
}

/// A plan's `xs`, `us` and feedback gains `K`.
type ShiftedPlan = (
    Vec<Section>,
    Vec<Controls>,
    Vec<nalgebra::SMatrix<f64, 6, 4>>,
);

/// Which recovery guess started a replan (module [`reaction`]'s docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecoveryGuess {
    /// The previous plan's feedback policy `clamp(u_n + K_n (x − x_n*))`,
    /// shifted by one step, rolled out from the measured state.
    PlanPolicy,
    /// Entry `i` of [`recovery_candidates`].
    Preset(usize),
}

/// The unified MPC controller: one solver, set up once.
pub struct Unified {
    solver: Solver<4, 6>,
    dynamics: WalkerDynamics,
    x_ref: Section,
    cost: WalkingCostSettings,
    tail: Tail,
    plan_from: PlanFrom,
    reaction: ReactionSettings,
    cold: bool,
    predicted: Option<Section>,
    guess: Vec<Controls>,
    /// Scratch guess and the best candidate's, for the recovery guesses.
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
    /// Parameter estimate and the model rebuilt from it (`None`: off).
    adaptation: Option<Adaptation>,
    settings: MpcSettings,
}

impl Unified {
    pub fn new(walker: &Walker, settings: &MpcSettings) -> Result<Unified, Error> {
        settings.reaction.validate()?;
        Ok(Unified {
            solver: Solver::new(settings.horizon, settings.solver)?,
            dynamics: WalkerDynamics::new(walker, &settings.planner)?,
            x_ref: walker.gait().section,
            cost: settings.cost,
            tail: settings.tail,
            plan_from: settings.plan_from,
            reaction: settings.reaction,
            cold: true,
            predicted: None,
            guess: vec![Controls::zeros(); settings.horizon],
            scratch: vec![Controls::zeros(); settings.horizon],
            best_guess: vec![Controls::zeros(); settings.horizon],
            shifted: (settings.reaction.recovery_guesses || settings.reaction.enabled).then(|| {
                (
                    vec![Section::zeros(); settings.horizon + 1],
                    vec![Controls::zeros(); settings.horizon],
                    vec![nalgebra::SMatrix::zeros(); settings.horizon],
                )
            }),
            tracker: FootholdsFirst::new(walker, settings, &FootholdsFirstSettings::default())?,
            touchdown: None,
            reacted: false,
            pushed: false,
            model_error_gain: settings.model_error_gain,
            prediction: None,
            adaptation: (settings.estimator.enabled || settings.estimator.margin_sigmas > 0.0)
                .then(|| Adaptation::new(walker, &settings.estimator))
                .transpose()?,
            settings: *settings,
        })
    }

    /// The parameter estimate and the controller's current model, if
    /// estimation is on.
    pub fn adaptation(&self) -> Option<&Adaptation> {
        self.adaptation.as_ref()
    }

    /// The PD reference the controller commands (its model's passive gait):
    /// the robot tracks this one.
    pub fn reference(&self) -> &crate::reference::Reference<4> {
        self.dynamics.walker().model().reference()
    }

    /// Counts the changes of [`Unified::reference`].
    pub fn reference_version(&self) -> u64 {
        self.adaptation.as_ref().map_or(0, |a| a.version())
    }

    /// The solver (its last plan).
    pub fn solver(&self) -> &Solver<4, 6> {
        &self.solver
    }

    /// The model-error estimate `d` the planner adds to every step.
    pub fn model_error(&self) -> &Section {
        self.dynamics.offset()
    }

    /// Replan from `x` (measured) on `view` and return the control to apply.
    pub fn decide<F: FootholdCost>(&mut self, x: &Section, view: F) -> Result<Decision, Error> {
        let pushed = std::mem::take(&mut self.pushed);
        if let Some(adaptation) = self.adaptation.as_mut()
            && adaptation.observe(x, pushed)
        {
            let walker = adaptation.walker();
            self.dynamics.set_walker(walker)?;
            self.x_ref = walker.gait().section;
            self.tracker =
                FootholdsFirst::new(walker, &self.settings, &FootholdsFirstSettings::default())?;
        }
        if let Some(adaptation) = self.adaptation.as_mut() {
            let k = if self.cold {
                nalgebra::SMatrix::zeros()
            } else {
                self.solver.solution().k_fb[0]
            };
            let p = &self.settings.planner;
            let hard = (p.clearance_margin, p.stance_speed_margin);
            let (dc, ds) = adaptation.tightening(&self.dynamics, &k, self.guess.len(), hard);
            self.dynamics.set_tightening(dc, ds)?;
        }
        if let Some(predicted) = self.prediction.take().filter(|_| !pushed) {
            let d = self.dynamics.offset() + (x - predicted) * self.model_error_gain;
            self.dynamics.set_offset(d)?;
        }
        let cost = WalkingCost::new(self.x_ref, view, self.cost)?;
        let x_plan = match (self.plan_from, self.predicted) {
            (PlanFrom::Predicted, Some(p)) => p,
            _ => *x,
        };
        let start = Instant::now();
        let mut cold_restart = false;
        let warm = !self.cold;
        let mut status = if self.cold {
            self.solver
                .solve(&x_plan, &self.guess, &self.dynamics, &cost)?
                .status
        } else {
            self.solver.shift(self.tail);
            if let Some((xs, us, ks)) = self.shifted.as_mut() {
                let sol = self.solver.solution();
                xs.copy_from_slice(&sol.xs);
                us.copy_from_slice(&sol.us);
                ks.copy_from_slice(&sol.k_fb);
            }
            self.solver
                .solve_warm(&x_plan, &self.dynamics, &cost)?
                .status
        };
        let mut recovery_index = None;
        let reacted = std::mem::take(&mut self.reacted);
        if status == Status::InitialRolloutFailed && warm && reacted {
            // After an in-step reaction: the policy its candidates were scored with.
            cold_restart = true;
            let horizon = self.guess.len();
            if self.plan_policy(&x_plan, &cost).map(|s| s.stages) == Some(horizon) {
                status = self
                    .solver
                    .solve(&x_plan, &self.scratch, &self.dynamics, &cost)?
                    .status;
                recovery_index = Some(RecoveryGuess::PlanPolicy);
            }
        }
        if status == Status::InitialRolloutFailed && !self.cold {
            cold_restart = true;
            status = self
                .solver
                .solve(&x_plan, &self.guess, &self.dynamics, &cost)?
                .status;
        }
        let mut recovery_guess = None;
        if status == Status::InitialRolloutFailed {
            // Even the passive guess falls (after a push): start from the tracker's rollout
            // through the planner's model (u = 0 past a predicted fall).
            cold_restart = true;
            let mut guess = self.guess.clone();
            let mut xk = x_plan;
            for g in guess.iter_mut() {
                *g = self.tracker.track(&xk, self.tracker.passive_step());
                match crate::ilqr::Dynamics::step(&self.dynamics, &xk, g) {
                    Some(next) => xk = next,
                    None => break,
                }
            }
            status = self
                .solver
                .solve(&x_plan, &guess, &self.dynamics, &cost)?
                .status;
            recovery_guess = Some(guess[0]);
            if status == Status::InitialRolloutFailed && self.reaction.recovery_guesses {
                recovery_index = self.recovery(&x_plan, &guess[0], warm && !reacted, &cost);
                if recovery_index.is_some() {
                    recovery_guess = Some(self.best_guess[0]);
                    status = self
                        .solver
                        .solve(&x_plan, &self.best_guess, &self.dynamics, &cost)?
                        .status;
                }
            }
        }
        let time_s = start.elapsed().as_secs_f64();
        let (lower, upper) = self.dynamics.walker().model().bounds().vectors();
        let sol = self.solver.solution();
        let failed = status == Status::InitialRolloutFailed;
        self.cold = failed;
        let (u_planned, u) = if failed {
            // No feasible plan: apply the tracker's control (or the best recovery guess's).
            let u = recovery_guess.unwrap_or_else(Controls::zeros);
            (u, u)
        } else {
            let u0 = sol.us[0];
            (
                u0,
                (u0 + sol.k_fb[0] * (x - sol.xs[0]))
                    .zip_zip_map(&lower, &upper, |v, l, h| v.max(l).min(h)),
            )
        };
        let wants = self.plan_from == PlanFrom::Predicted || self.model_error_gain > 0.0;
        let prediction = wants
            .then(|| crate::ilqr::Dynamics::step(&self.dynamics, x, &u))
            .flatten();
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
        Ok(Decision {
            u,
            u_planned,
            footholds,
            replan: Some(Replan {
                status,
                iterations: sol.iterations,
                cost: sol.cost,
                terrain_cost: sol.terrain_cost,
                history: sol.history.clone(),
                cold_restart,
                recovery_guess: recovery_index,
                time_s,
            }),
        })
    }

    /// The recovery guesses of [`reaction`]'s module docs, from `x`: the
    /// chosen guess (left in `best_guess`) — the cheapest that survives the
    /// horizon, else the one that survives the most steps if it beats the
    /// tracker's guess (the tracker at every stage; stage-0 control
    /// `tracker_u`) — or `None`. The previous plan's policy is a candidate
    /// when `policy` (a plan was held and it was not tried already).
    fn recovery<C: crate::cost::Cost<4, 6>>(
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
        if policy {
            let score = self.plan_policy(x, cost);
            if let Some(score) = score {
                best = Some((RecoveryGuess::PlanPolicy, score));
                self.best_guess.copy_from_slice(&self.scratch);
            }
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
    fn plan_policy<C: crate::cost::Cost<4, 6>>(&mut self, x: &Section, cost: &C) -> Option<Score> {
        let (lower, upper) = self.dynamics.walker().model().bounds().vectors();
        let (xs, us, ks) = self.shifted.as_ref()?;
        let policy = |n: usize, x: &Section| {
            Some(
                (us[n] + ks[n] * (x - xs[n]))
                    .zip_zip_map(&lower, &upper, |v, l, h| v.max(l).min(h)),
            )
        };
        Some(fill_and_score(
            &mut self.scratch,
            x,
            &policy,
            &self.tracker,
            &self.dynamics,
            cost,
        ))
    }

    /// React within the current step to a push detected at `t` [s] after
    /// the impact, from the measured full state `q` (module [`reaction`]):
    /// the controls for the rest of the swing and what the search did.
    /// `None` before the first touchdown.
    pub fn react<F: FootholdCost>(
        &mut self,
        t: f64,
        q: &State,
        view: F,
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

enum Controller {
    Unified(Box<Unified>),
    Passive,
    FootholdsFirst(Box<FootholdsFirst>),
}

/// Everything a walk needs besides the ground and the controller.
#[derive(Clone, Debug)]
pub struct WalkSetup {
    /// The planner's walker (model, passive gait, PD reference).
    pub walker: Walker,
    /// The simulated robot.
    pub plant: Plant,
    /// Initial section state (true).
    pub x0: Section,
    pub settings: MpcSettings,
    pub disturbances: Disturbances,
}

impl WalkSetup {
    /// The default walker as both model and plant (accurate), from its
    /// passive gait with the first foothold at `s = 0`, no disturbances.
    pub fn passive_start(settings: MpcSettings) -> Result<WalkSetup, Error> {
        let walker = Walker::default_walker()?;
        let plant = Plant::new(
            *walker.model().params(),
            *walker.model().bounds(),
            &walker,
            Settings::accurate(),
        )?;
        let x0 = start_state(&walker, 0.0);
        Ok(WalkSetup {
            walker,
            plant,
            x0,
            settings,
            disturbances: Disturbances::default(),
        })
    }
}

/// The passive gait's section state whose step-0 foothold lies at `s` [m].
pub fn start_state(walker: &Walker, first_foothold: f64) -> Section {
    let mut x = walker.gait().section;
    x[3] = first_foothold - walker.gait().step_length;
    x
}

/// How a walk ended.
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
    /// Disturbances that acted (for the report).
    pub disturbances: Vec<crate::report::Disturbance>,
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
    /// Steps after the (first) push until the deviation from the passive gait
    /// is within the recovery tolerance; `None` when there was no push or no
    /// recovery.
    pub recovery_steps: Option<usize>,
    pub max_deviation: f64,
    pub mean_iterations: Option<f64>,
    pub replans_not_converged: usize,
    /// In-step reactions that changed the gains.
    pub reactions: usize,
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
    pub fn summary(&self, settings: &MpcSettings, disturbances: &Disturbances) -> WalkSummary {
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
        let first_push = disturbances.pushes.iter().map(|p| p.step).min();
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
        WalkSummary {
            controller: self.controller.clone(),
            outcome: self.outcome.describe(),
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
            replans_not_converged: replans
                .iter()
                .filter(|r| r.status != Status::Converged)
                .count(),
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

/// Box–Muller standard normal from two uniforms in (0, 1].
fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let uniform =
        |rng: &mut ChaCha8Rng| ((rng.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
    let (u1, u2) = (uniform(rng), uniform(rng));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Walk `setup.settings.steps` steps on `ground` with `controller`.
/// `Err` only for an invalid setup; a fall is [`WalkOutcome::Fell`].
/// `progress` is called after every step with the step's log.
pub fn walk<G: Ground>(
    setup: &WalkSetup,
    ground: &G,
    kind: &ControllerKind,
    progress: &mut dyn FnMut(&StepLog),
) -> Result<Walk, Error> {
    let s = &setup.settings;
    s.validate()?;
    setup.disturbances.validate()?;
    let d = &setup.disturbances;
    let mut controller = match kind {
        ControllerKind::Unified => Controller::Unified(Box::new(Unified::new(&setup.walker, s)?)),
        ControllerKind::Passive => Controller::Passive,
        ControllerKind::FootholdsFirst(fs) => {
            Controller::FootholdsFirst(Box::new(FootholdsFirst::new(&setup.walker, s, fs)?))
        }
    };
    // The plant tracks the controller's PD reference, which an estimating
    // controller re-finds with its model.
    let mut plant = setup.plant.clone();
    let mut reference_version = 0;
    let model = setup.plant.model();
    let x_ref = setup.walker.gait().section;
    let mut rng = d.noise.map(|n| ChaCha8Rng::seed_from_u64(n.seed));
    let mut records = Vec::with_capacity(4096);
    let reveals = ground.reveals();
    let mut walk = Walk {
        controller: kind.name().to_string(),
        outcome: WalkOutcome::Completed { steps: s.steps },
        steps: Vec::with_capacity(s.steps),
        samples: Vec::new(),
        plans: Vec::with_capacity(s.steps),
        disturbances: Vec::new(),
        x_final: setup.x0,
        x_ref,
    };
    let dt_frame = 1.0 / s.frame_rate;
    let mut x = setup.x0;
    let mut t = 0.0;
    for n in 0..s.steps {
        for slip in d.slips.iter().filter(|sl| sl.step == n) {
            x[3] += slip.distance;
            walk.disturbances.push(crate::report::Disturbance {
                step: n,
                t,
                kind: "slip".into(),
                magnitude: slip.distance,
                label: format!("slip {:+.3} m", slip.distance),
            });
        }
        for (_, label) in reveals.iter().filter(|(k, _)| *k == n) {
            walk.disturbances.push(crate::report::Disturbance {
                step: n,
                t,
                kind: "obstacle".into(),
                magnitude: 1.0,
                label: label.clone(),
            });
        }
        let mut x_meas = x;
        if let (Some(rng), Some(noise)) = (rng.as_mut(), d.noise.as_ref()) {
            for i in 0..4 {
                x_meas[i] += noise.std[i] * standard_normal(rng);
            }
        }
        let foothold_meas = x_meas[3] + model.step_length(&model.lift(&x_meas));
        let view = match controller {
            Controller::Passive => None,
            _ => Some(ground.view(n, foothold_meas)),
        };
        let decision = match (&mut controller, &view) {
            (Controller::Unified(c), Some(v)) => c.decide(&x_meas, v)?,
            (Controller::FootholdsFirst(c), Some(v)) => c.decide(&x_meas, v),
            _ => Decision {
                u: Controls::zeros(),
                u_planned: Controls::zeros(),
                footholds: Vec::new(),
                replan: None,
            },
        };
        if let Controller::Unified(c) = &controller
            && c.reference_version() != reference_version
        {
            plant.set_reference(c.reference());
            reference_version = c.reference_version();
        }
        if !decision.footholds.is_empty() {
            walk.plans.push((n, decision.footholds.clone()));
        }
        let u = decision.u;
        let push = d.pushes.iter().find(|p| p.step == n);
        let mut reaction: Option<Result<Option<Reaction>, Error>> = None;
        let ps = match (&mut controller, push, &view) {
            (Controller::Unified(c), Some(p), Some(v)) if s.reaction.enabled => {
                let mut react = |time: f64, q: &State| {
                    let mut q_meas = *q;
                    if let (Some(rng), Some(noise)) = (rng.as_mut(), d.noise.as_ref()) {
                        // Angles with the stance angle's std, rates with the section's rates'.
                        for (i, std) in [noise.std[0], noise.std[0], noise.std[1], noise.std[2]]
                            .into_iter()
                            .enumerate()
                        {
                            q_meas[i] += std * standard_normal(rng);
                        }
                    }
                    let r = c.react(time, &q_meas, v);
                    let applied = match &r {
                        Ok(Some(r)) => r.u,
                        _ => u,
                    };
                    reaction = Some(r);
                    applied
                };
                plant.step_reacting(
                    &x,
                    &u,
                    p,
                    s.reaction.detection_delay,
                    &mut react,
                    &mut records,
                )
            }
            _ => plant.step(&x, &u, push, &mut records),
        };
        let reaction = reaction.transpose()?.flatten();
        if let (Some(p), Some(tp)) = (push, ps.push_time) {
            walk.disturbances.push(crate::report::Disturbance {
                step: n,
                t: t + tp,
                kind: "push".into(),
                magnitude: p.impulse,
                label: format!("push {:+.2} N·s", p.impulse),
            });
        }
        if let Some(r) = reaction.as_ref().filter(|r| r.changed()) {
            walk.disturbances.push(crate::report::Disturbance {
                step: n,
                t: t + r.time,
                kind: "reaction".into(),
                magnitude: 0.0,
                label: format!(
                    "in-step reaction: gains [{:.1}, {:.1}, {:.1}, {:.1}]",
                    r.u[2], r.u[3], r.u[4], r.u[5]
                ),
            });
        }
        let foothold = x[3] + model.step_length(&model.lift(&x));
        let q_minus = model.lift(&x);
        let energy = model.energy(&q_minus, x[3]);
        let mut x_ref_here = x_ref;
        x_ref_here[3] = x[3];
        let energy_ref = model.energy(&model.lift(&x_ref_here), x[3]);
        // Samples: the exact post-impact frame, the fixed-rate grid, the exact end.
        walk.samples.push(Sample {
            t,
            step: n,
            stance_toe: foothold,
            q: ps.q_plus,
        });
        let mut next_grid = ((t / dt_frame).floor() + 1.0) * dt_frame;
        for r in &records {
            while next_grid < t + r.t1 {
                let local = next_grid - t;
                if local > r.t0 {
                    let sfrac = ((local - r.t0) / (r.t1 - r.t0)).clamp(0.0, 1.0);
                    walk.samples.push(Sample {
                        t: next_grid,
                        step: n,
                        stance_toe: foothold,
                        q: hermite(r, sfrac),
                    });
                }
                next_grid += dt_frame;
            }
        }
        let (duration, end_q) = match &ps.outcome {
            StepOutcome::Impact(st) => (st.time, st.q_minus),
            StepOutcome::Fell { time, q, .. } | StepOutcome::NoImpact { time, q } => (*time, *q),
        };
        walk.samples.push(Sample {
            t: t + duration,
            step: n,
            stance_toe: foothold,
            q: end_q,
        });
        let log = StepLog {
            step: n,
            t_start: t,
            duration,
            x,
            x_measured: x_meas,
            u,
            u_planned: decision.u_planned,
            foothold,
            foothold_cost: ground.cost(foothold),
            energy,
            energy_deviation: energy - energy_ref,
            deviation: deviation(&x, &x_ref),
            torque_sq: ps.torque_sq,
            outcome: ps.outcome.label(),
            replan: decision.replan,
            reaction,
        };
        progress(&log);
        walk.steps.push(log);
        match ps.outcome {
            StepOutcome::Impact(st) => {
                x = st.x_next;
                t += st.time;
                walk.x_final = x;
            }
            StepOutcome::Fell { reason, time, .. } => {
                walk.outcome = WalkOutcome::Fell {
                    step: n,
                    time: t + time,
                    reason: reason.describe().to_string(),
                };
                break;
            }
            StepOutcome::NoImpact { time, .. } => {
                walk.outcome = WalkOutcome::Fell {
                    step: n,
                    time: t + time,
                    reason: "no touchdown within the time limit".into(),
                };
                break;
            }
        }
    }
    Ok(walk)
}

/// A terrain cost map as the walker's ground: the true map has every timed
/// update applied; the planner sees at step `n` the map with the updates
/// known by then ([`TerrainTimeline::at_step`]), restricted to its
/// perception window around the stance foothold when one is set
/// ([`PerceptionWindow::view`]: constant extension beyond the window).
#[derive(Clone, Debug)]
pub struct TerrainGround {
    timeline: TerrainTimeline,
    window: Option<PerceptionWindow>,
    local: LocalModelSettings,
    reveals: Vec<(usize, String)>,
}

impl TerrainGround {
    /// `reveals` labels the steps at which updates become known (for the report).
    pub fn new(
        timeline: TerrainTimeline,
        window: Option<PerceptionWindow>,
        local: LocalModelSettings,
    ) -> Result<TerrainGround, Error> {
        local.validate()?;
        if let Some(w) = &window {
            w.validate()?;
        }
        let reveals = timeline
            .update_steps()
            .map(|k| (k, format!("terrain update known at step {k}")))
            .collect();
        Ok(TerrainGround {
            timeline,
            window,
            local,
            reveals,
        })
    }

    /// The local-model settings the planner's view uses.
    pub fn local_settings(&self) -> &LocalModelSettings {
        &self.local
    }

    /// The true map (every update applied).
    pub fn truth(&self) -> &TerrainMap {
        self.timeline.at_step(usize::MAX)
    }
}

/// The planner's view of a [`TerrainGround`] at one step.
#[derive(Clone, Debug)]
pub enum TerrainView<'a> {
    /// The whole map known at this step.
    Full(&'a TerrainMap, LocalModelSettings),
    /// The map restricted to the perception window.
    Window(TerrainMap, LocalModelSettings),
    /// Nothing visible: zero cost.
    Blind,
}

impl TerrainView<'_> {
    fn parts(&self) -> Option<(&TerrainMap, &LocalModelSettings)> {
        match self {
            TerrainView::Full(m, s) => Some((m, s)),
            TerrainView::Window(m, s) => Some((m, s)),
            TerrainView::Blind => None,
        }
    }
}

impl FootholdCost for TerrainView<'_> {
    fn cost(&self, p: f64) -> f64 {
        self.parts().map_or(0.0, |(m, _)| m.cost(p))
    }
    /// The terrain module's local model with its value replaced by the true
    /// `c(p0)` (the cost contract: `local(p0).value == cost(p0)`; eq. 14's
    /// value is the fit's). A failed fit falls back to the interpolant's
    /// expansion with the curvature floored at `min_curvature`.
    fn local(&self, p0: f64) -> LocalQuadratic {
        let Some((m, s)) = self.parts() else {
            return LocalQuadratic {
                p0,
                value: 0.0,
                slope: 0.0,
                curvature: 0.0,
            };
        };
        let value = m.cost(p0);
        match m.local_model(p0, s) {
            Ok(q) => LocalQuadratic { value, ..q },
            Err(_) => {
                let (c, c1, c2) = m.derivatives(p0);
                LocalQuadratic {
                    p0,
                    value: c,
                    slope: c1,
                    curvature: c2.max(s.min_curvature),
                }
            }
        }
    }
}

impl Ground for TerrainGround {
    type View<'a> = TerrainView<'a>;
    fn cost(&self, s: f64) -> f64 {
        self.truth().cost(s)
    }
    fn view(&self, step: usize, foothold: f64) -> TerrainView<'_> {
        let map = self.timeline.at_step(step);
        match &self.window {
            None => TerrainView::Full(map, self.local),
            Some(w) => match w.view(map, foothold) {
                Ok(m) => TerrainView::Window(m, self.local),
                Err(_) => TerrainView::Blind,
            },
        }
    }
    fn reveals(&self) -> Vec<(usize, String)> {
        self.reveals.clone()
    }
    fn profile(&self) -> TerrainProfile {
        let m = self.truth();
        let (s, c) = (m.s(), m.costs());
        let stride = s.len().div_ceil(3000).max(1);
        let mut out = TerrainProfile::default();
        for i in (0..s.len()).step_by(stride) {
            out.s.push(s[i]);
            out.cost.push(c[i]);
        }
        out
    }
}

/// One open-loop plan (the paper's Fig. 7–8): iLQR from `x0` over the
/// horizon, with the plan after every iteration.
#[derive(Clone, Debug, PartialEq)]
pub struct OpenLoopPlan {
    /// `xs` after iteration `k` (`k = 0`: the passive nominal rollout).
    pub states: Vec<Vec<Section>>,
    /// `us` after iteration `k`.
    pub controls: Vec<Vec<Controls>>,
    /// The final solve's history (its `time_s` is wall time).
    pub history: Vec<Iteration>,
    pub status: Status,
    pub iterations: usize,
    /// Iteration after which the footholds stop moving by more than 1 mm
    /// (the paper's "converged in about 4").
    pub footholds_settled_after: usize,
    /// Wall time of the full solve [s]. Not deterministic.
    pub time_s: f64,
}

/// Plan `settings.horizon` steps from `setup.x0` on `ground` (step-0 view),
/// keeping the plan after every iteration (by re-solving with the
/// iteration cap `k`, which reproduces the first `k` iterations exactly).
pub fn open_loop_plan<G: Ground>(setup: &WalkSetup, ground: &G) -> Result<OpenLoopPlan, Error> {
    let s = &setup.settings;
    s.validate()?;
    let walker = &setup.walker;
    let dynamics = WalkerDynamics::new(walker, &s.planner)?;
    let model = walker.model();
    let x0 = setup.x0;
    let view = ground.view(0, x0[3] + model.step_length(&model.lift(&x0)));
    let cost = WalkingCost::new(walker.gait().section, &view, s.cost)?;
    let guess = vec![Controls::zeros(); s.horizon];
    let mut solver = Solver::new(s.horizon, s.solver)?;
    let start = Instant::now();
    let full = solver.solve(&x0, &guess, &dynamics, &cost)?.clone();
    let time_s = start.elapsed().as_secs_f64();
    if full.status == Status::InitialRolloutFailed {
        return Err(Error::Numerical {
            what: "open-loop plan",
            reason: "the passive walker falls from x0".into(),
        });
    }
    let mut nominal = vec![x0];
    for _ in 0..s.horizon {
        let last = nominal[nominal.len() - 1];
        let next =
            crate::ilqr::Dynamics::step(&dynamics, &last, &Controls::zeros()).ok_or_else(|| {
                Error::Numerical {
                    what: "open-loop plan",
                    reason: "the passive nominal rollout falls".into(),
                }
            })?;
        nominal.push(next);
    }
    let mut states = vec![nominal];
    let mut controls = vec![guess.clone()];
    for k in 1..=full.iterations {
        let mut capped = Solver::new(
            s.horizon,
            SolverSettings {
                max_iterations: k,
                ..s.solver
            },
        )?;
        let sol = capped.solve(&x0, &guess, &dynamics, &cost)?;
        states.push(sol.xs.clone());
        controls.push(sol.us.clone());
    }
    let last = &states[states.len() - 1];
    let settled = states
        .iter()
        .position(|xs| {
            xs.iter()
                .zip(last)
                .all(|(a, b)| (a[3] - b[3]).abs() <= 1e-3)
        })
        .unwrap_or(states.len() - 1);
    Ok(OpenLoopPlan {
        states,
        controls,
        history: full.history.clone(),
        status: full.status,
        iterations: full.iterations,
        footholds_settled_after: settled,
        time_s,
    })
}
