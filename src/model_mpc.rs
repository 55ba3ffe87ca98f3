//! Footstep MPC for any [`HybridModel`] whose section state carries the
//! foothold: every step, an iLQR plan over the return map
//! ([`ModelDynamics`]) from the measured section state, with a tracking
//! cost and the terrain cost on the planned footholds; the plant takes the
//! plan's first control. No model type appears here (the SLIP runner's
//! scenario builds it, `models::slip::scenario`); the compass gait keeps its
//! own loop with viability margins (`mpc`).
//!
//! Symbols (units are the model's):
//! - `x`, `u`: section state and once-per-step controls; `x_ref`, `u_ref`
//!   the gait tracked (its fixed point), `q`, `q_final`, `r` diagonal
//!   weights of `½ (x − x_ref)ᵀ Q (x − x_ref) + ½ (u − u_ref)ᵀ R (u − u_ref)`;
//! - `foothold_index`: which component of `x` is the touchdown point `p`
//!   [m] of the step that ended at `x`; `terrain_weight` multiplies `c(p)`;
//! - a kick `(n, dx)`: the plant's section state jumps by `dx` before step
//!   `n` (a push at the section, e.g. a horizontal impulse at the apex).
//!
//! The episode keeps the plant's integrated trajectory (the integrator's
//! dense output, every phase, [`FRAME_RATE`] plus the exact ends of each
//! phase) for the report; it is recorded after the replan, outside its
//! timing and allocation-free path.

use crate::cost::{ControlTracking, FootholdCost, FootholdTerm, QuadraticCost};
use crate::error::{Error, ensure_fits};
use crate::hybrid::HybridModel;
use crate::ilqr::{Dynamics, Settings as SolverSettings, Solver, Status, Tail};
use crate::integrate::{Settings, StepRecord};
use crate::model_dynamics::ModelDynamics;
use crate::mpc::Ground;
use crate::return_map::{ReturnMap, StepOutcome};
use nalgebra::{SMatrix, SVector};
use std::time::Instant;

/// Most steps one episode may run.
pub const MAX_STEPS: usize = 10_000;

/// Rate [Hz] of the fixed time grid the plant's trajectory is sampled on
/// (besides the exact start and end of every phase): the default SLIP's
/// stance of 0.25 s gets ~27 frames.
pub const FRAME_RATE: f64 = 100.0;

/// The planning problem of one model, the same at every step.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem<const NX: usize, const NU: usize> {
    pub x_ref: SVector<f64, NX>,
    pub u_ref: SVector<f64, NU>,
    pub q: SVector<f64, NX>,
    pub q_final: SVector<f64, NX>,
    pub r: SVector<f64, NU>,
    pub foothold_index: usize,
    pub terrain_weight: f64,
    /// Lower bound on the modelled terrain curvature [1/m²] (`FootholdTerm`).
    pub curvature_floor: f64,
    /// Steps planned ahead, in [1, `ilqr::MAX_HORIZON`].
    pub horizon: usize,
    pub solver: SolverSettings,
    /// The planner's integrator (the plant runs at the accurate setting).
    pub planner_integration: Settings,
    /// Steps past the horizon that the LQR baseline's feedback law
    /// ([`Policy::Feedback`] with [`lqr_gain`], its back-off included) must
    /// survive from a plan's last state for the plan to be accepted, in
    /// 0..=[`MAX_LOOKAHEAD`] (0: no condition). A plan over a few steps can
    /// survive its horizon and still end where nothing does; the condition
    /// makes the receding horizon recursively feasible as far as the law
    /// reaches.
    pub terminal_lookahead: usize,
}

/// Largest [`Problem::terminal_lookahead`] accepted [steps].
pub const MAX_LOOKAHEAD: usize = 100;

impl<const NX: usize, const NU: usize> Problem<NX, NU> {
    /// The cost of one plan over the terrain the planner sees.
    pub fn cost<F: FootholdCost>(
        &self,
        foothold: F,
    ) -> (
        QuadraticCost<NX, NU>,
        (ControlTracking<NU>, FootholdTerm<F>),
    ) {
        let tracking = QuadraticCost {
            x_ref: self.x_ref,
            q: SMatrix::from_diagonal(&self.q),
            r: SMatrix::zeros(),
            q_final: SMatrix::from_diagonal(&self.q_final),
        };
        let control = ControlTracking {
            u_ref: self.u_ref,
            r: self.r,
        };
        let terrain = FootholdTerm {
            foothold,
            index: self.foothold_index,
            weight: self.terrain_weight,
            curvature_floor: self.curvature_floor,
            spread: crate::cost::FootholdSpread::default(),
        };
        (tracking, (control, terrain))
    }

    fn validate(&self) -> Result<(), Error> {
        let weights = self.q.iter().chain(&self.q_final).chain(&self.r);
        for &w in weights.chain([&self.terrain_weight]) {
            if !(w.is_finite() && w >= 0.0) {
                return Err(Error::InvalidParameter {
                    field: "weight",
                    value: w,
                    reason: "must be finite and ≥ 0",
                });
            }
        }
        if self.terminal_lookahead > MAX_LOOKAHEAD {
            return Err(Error::InvalidParameter {
                field: "terminal_lookahead",
                value: self.terminal_lookahead as f64,
                reason: "must be at most 100 steps",
            });
        }
        if self.foothold_index >= NX {
            return Err(Error::InvalidParameter {
                field: "foothold_index",
                value: self.foothold_index as f64,
                reason: "must index the section state",
            });
        }
        Ok(())
    }
}

/// One step of an episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeStep<const NX: usize, const NU: usize> {
    /// The measured section state the plan started from (after any kick).
    pub x: SVector<f64, NX>,
    pub u: SVector<f64, NU>,
    /// The section state reached; `None` = the plant fell in this step.
    pub x_next: Option<SVector<f64, NX>>,
    /// The true terrain cost at the foothold of this step (`NaN` after a fall).
    pub foothold_cost: f64,
    /// The step's outcome label (`impact` or the fall).
    pub outcome: String,
    /// The replan's status; `None` under a [`Policy::Feedback`].
    pub status: Option<Status>,
    pub iterations: usize,
    /// Wall time of the replan [s] (the only non-reproducible field).
    pub replan_s: f64,
    /// When the step began [s since the episode's start].
    pub t_start: f64,
    /// Its duration [s]: to the next section, or to the fall.
    pub duration: f64,
    /// The footholds the replan predicted for this step and the next ones
    /// (`x[foothold_index]` of its planned states 1…horizon); empty when
    /// no start of the plan survived.
    pub planned_footholds: Vec<f64>,
}

/// One instant of the plant's integrated trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrajectorySample<const NQ: usize> {
    /// Time since the start of the episode [s].
    pub t: f64,
    /// The step being taken.
    pub step: usize,
    /// The phase of the step ([`HybridModel::phase_count`]).
    pub phase: usize,
    /// The full state.
    pub q: SVector<f64, NQ>,
}

/// A closed-loop episode: the steps up to the last one (a fall ends it).
#[derive(Clone, Debug, PartialEq)]
pub struct Episode<const NQ: usize, const NX: usize, const NU: usize> {
    pub steps: Vec<EpisodeStep<NX, NU>>,
    /// The plant's trajectory, step by step and phase by phase: each phase's
    /// exact first and last state (its last before the transition, so a
    /// phase boundary appears twice at one time) and the states on the
    /// [`FRAME_RATE`] grid between them, from the integrator's dense
    /// output; it ends where the last step ended (a fall: at the fall).
    pub trajectory: Vec<TrajectorySample<NQ>>,
}

impl<const NQ: usize, const NX: usize, const NU: usize> Episode<NQ, NX, NU> {
    /// The step at which the plant fell, if it did.
    pub fn fell_at(&self) -> Option<usize> {
        self.steps.iter().position(|s| s.x_next.is_none())
    }
    /// `Σ c(p)` and the worst `c(p)` over the footholds reached.
    pub fn foothold_costs(&self) -> (f64, f64) {
        let reached = self.steps.iter().filter(|s| s.x_next.is_some());
        reached.fold((0.0, 0.0), |(sum, worst), s| {
            (sum + s.foothold_cost, f64::max(worst, s.foothold_cost))
        })
    }
}

/// Who chooses each step's control.
#[derive(Clone, Debug, PartialEq)]
pub enum Policy<const NX: usize, const NU: usize> {
    /// Footstep MPC: an iLQR plan from every measured section state.
    Mpc,
    /// A fixed feedback law about the gait, `u = clamp(u_ref + (1 − α) K (x − x_ref))` within
    /// the model's bounds, `α` the first of `0, ¼, ½, ¾, 1` whose step survives in the planner's
    /// model (a linear law knows no state-dependent limit, e.g. the SLIP's leg that cannot be
    /// placed from a low apex); `K = 0` is the gait's own controls, open loop (the passive
    /// walker's counterpart). Footholds are not chosen: the terrain is not seen.
    Feedback(SMatrix<f64, NU, NX>),
}

/// The feedback law of [`Policy::Feedback`] at `x`: `clamp(u_ref + (1 − α) K (x − x_ref))`,
/// `α` the first of `0, ¼, ½, ¾` whose step survives in `dynamics`, else `α = 1`.
fn feedback<D: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
    dynamics: &D,
    k: &SMatrix<f64, NU, NX>,
    problem: &Problem<NX, NU>,
    x: &SVector<f64, NX>,
) -> SVector<f64, NU> {
    let (lower, upper) = dynamics.control_bounds();
    let du = k * (x - problem.x_ref);
    let blend =
        |alpha: f64| crate::ilqr::clamp(&(problem.u_ref + du * (1.0 - alpha)), &lower, &upper);
    [0.0, 0.25, 0.5, 0.75]
        .into_iter()
        .map(blend)
        .find(|u| dynamics.step(x, u).is_some())
        .unwrap_or_else(|| blend(1.0))
}

/// The planner's dynamics with [`Problem::terminal_lookahead`] steps of the
/// feedback law `k` past the horizon ([`Dynamics::terminal_viable`]): what
/// [`run`] plans through.
pub struct Lookahead<'a, D, const NX: usize, const NU: usize> {
    dynamics: &'a D,
    k: SMatrix<f64, NU, NX>,
    problem: &'a Problem<NX, NU>,
}

impl<'a, D, const NX: usize, const NU: usize> Lookahead<'a, D, NX, NU> {
    /// `dynamics` with the look-ahead of `problem` under the law of gain `k` ([`lqr_gain`]).
    pub fn new(dynamics: &'a D, k: SMatrix<f64, NU, NX>, problem: &'a Problem<NX, NU>) -> Self {
        Lookahead {
            dynamics,
            k,
            problem,
        }
    }
}

impl<D: Dynamics<NX, NU>, const NX: usize, const NU: usize> Dynamics<NX, NU>
    for Lookahead<'_, D, NX, NU>
{
    fn step(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> Option<SVector<f64, NX>> {
        self.dynamics.step(x, u)
    }
    fn linearize(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Option<(SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)> {
        self.dynamics.linearize(x, u)
    }
    fn control_bounds(&self) -> (SVector<f64, NU>, SVector<f64, NU>) {
        self.dynamics.control_bounds()
    }
    fn terminal_viable(&self, x: &SVector<f64, NX>) -> bool {
        let mut x = *x;
        for _ in 0..self.problem.terminal_lookahead {
            let u = feedback(self.dynamics, &self.k, self.problem, &x);
            match self.dynamics.step(&x, &u) {
                Some(next) => x = next,
                None => return false,
            }
        }
        true
    }
}

/// The one-step LQR gain `K` of the tracking cost's weights (`q`, `r` of `problem`) on the
/// model's return map linearised at the gait (`x_ref` with `u_ref`), by the Riccati recursion
/// to its fixed point (at most [`LQR_ITERATIONS`]): the baseline that tracks the gait with
/// every control and sees no terrain — Raibert's foot placement is its one-gain special case.
/// `Err` when the gait falls or the recursion does not settle.
pub fn lqr_gain<M, const NQ: usize, const NX: usize, const NU: usize, const ND: usize>(
    model: &M,
    problem: &Problem<NX, NU>,
) -> Result<SMatrix<f64, NU, NX>, Error>
where
    M: HybridModel<NQ, NX, NU>,
{
    problem.validate()?;
    let dynamics = ModelDynamics::<M, NQ, ND>::new(model, Settings::accurate());
    let (_, a, b) = crate::ilqr::Dynamics::linearize(&dynamics, &problem.x_ref, &problem.u_ref)
        .ok_or(Error::InvalidParameter {
            field: "x_ref",
            value: problem.x_ref[0],
            reason: "the gait falls: no linearisation for the LQR baseline",
        })?;
    let q = SMatrix::<f64, NX, NX>::from_diagonal(&problem.q);
    let r = SMatrix::<f64, NU, NU>::from_diagonal(&problem.r);
    let mut p = SMatrix::<f64, NX, NX>::from_diagonal(&problem.q_final);
    let mut k = SMatrix::<f64, NU, NX>::zeros();
    for _ in 0..LQR_ITERATIONS {
        let s = r + b.transpose() * p * b;
        let k_next = -s.try_inverse().ok_or(Error::InvalidParameter {
            field: "r",
            value: problem.r[0],
            reason: "R + BᵀPB is singular: no LQR gain",
        })? * b.transpose()
            * p
            * a;
        let a_cl = a + b * k_next;
        p = q + k_next.transpose() * r * k_next + a_cl.transpose() * p * a_cl;
        let settled = (k_next - k).amax() <= 1e-12 * (1.0 + k_next.amax());
        k = k_next;
        if settled {
            return Ok(k);
        }
    }
    Err(Error::InvalidParameter {
        field: "q",
        value: problem.q[0],
        reason: "the LQR recursion did not settle",
    })
}

/// Most Riccati steps of [`lqr_gain`].
pub const LQR_ITERATIONS: usize = 10_000;

/// Runs `steps` steps on the model (the plant is the model itself at the
/// accurate setting) over `ground`, from `x0`, with `kicks`, the controls
/// chosen by `policy` (footstep MPC, or a baseline's feedback law). A fall
/// ends the episode (an outcome, not an error).
pub fn run<M, G, const NQ: usize, const NX: usize, const NU: usize, const ND: usize>(
    model: &M,
    ground: &G,
    problem: &Problem<NX, NU>,
    x0: &SVector<f64, NX>,
    steps: usize,
    kicks: &[(usize, SVector<f64, NX>)],
    policy: &Policy<NX, NU>,
) -> Result<Episode<NQ, NX, NU>, Error>
where
    M: HybridModel<NQ, NX, NU>,
    G: Ground,
{
    ensure_fits(
        "steps",
        steps as f64,
        steps as f64,
        MAX_STEPS as f64,
        "steps of one episode",
        || MAX_STEPS as f64,
    )?;
    problem.validate()?;
    let mut solver = Solver::<NX, NU>::new(problem.horizon, problem.solver)?;
    let dynamics = ModelDynamics::<M, NQ, ND>::new(model, problem.planner_integration);
    let k = match (policy, problem.terminal_lookahead) {
        (Policy::Mpc, 1..) => lqr_gain::<M, NQ, NX, NU, ND>(model, problem)?,
        _ => SMatrix::zeros(),
    };
    let lookahead = Lookahead::new(&dynamics, k, problem);
    let plant = ReturnMap::new(model, Settings::accurate());
    let neutral = vec![problem.u_ref; problem.horizon];
    let mut x = *x0;
    let mut out = Vec::with_capacity(steps);
    let mut trajectory = Vec::new();
    let mut records: Vec<(usize, StepRecord<SVector<f64, NQ>>)> = Vec::new();
    let mut t_start = 0.0;
    for n in 0..steps {
        for (_, dx) in kicks.iter().filter(|(k, _)| *k == n) {
            x += dx;
        }
        // The control, and the replan's record: status, iterations, predicted footholds.
        let mut start = Instant::now();
        let (u, status, iterations, planned_footholds) = match policy {
            Policy::Feedback(k) => (feedback(&dynamics, k, problem, &x), None, 0, Vec::new()),
            Policy::Mpc => {
                let view = ground.view(n, x[problem.foothold_index]);
                let cost = problem.cost(&view);
                start = Instant::now(); // the replan, not the view's set-up
                let mut status = if n == 0 {
                    solver.solve(&x, &neutral, &lookahead, &cost)?.status
                } else {
                    solver.shift(Tail::RepeatLast);
                    solver.solve_warm(&x, &lookahead, &cost)?.status
                };
                if status == Status::InitialRolloutFailed {
                    // The shifted plan falls from this state (after a kick): start
                    // again from a guess that does not fall.
                    if let Some(guess) = greedy_guess(&dynamics, &cost, problem, &x) {
                        status = solver.solve(&x, &guess, &lookahead, &cost)?.status;
                    }
                }
                let plan = solver.solution();
                if status == Status::InitialRolloutFailed {
                    // No plan: the gait's controls, or with the look-ahead its feedback law.
                    let u = match problem.terminal_lookahead {
                        0 => problem.u_ref,
                        _ => feedback(&dynamics, &lookahead.k, problem, &x),
                    };
                    (u, Some(status), plan.iterations, Vec::new())
                } else {
                    let footholds = plan.xs[1..]
                        .iter()
                        .map(|x| x[problem.foothold_index])
                        .collect();
                    (plan.us[0], Some(status), plan.iterations, footholds)
                }
            }
        };
        let replan_s = start.elapsed().as_secs_f64();
        let (step, next) = take_step(
            &plant,
            ground,
            problem,
            &x,
            &u,
            n,
            t_start,
            &mut records,
            &mut trajectory,
        );
        t_start += step.duration;
        out.push(EpisodeStep {
            status,
            iterations,
            replan_s,
            planned_footholds,
            ..step
        });
        match next {
            Some(xn) => x = xn,
            None => break,
        }
    }
    Ok(Episode {
        steps: out,
        trajectory,
    })
}

/// The plant's step `n` from `x` with `u` (begun at `t_start`): its record (the replan's fields
/// empty) and the next section state, `None` after a fall; its trajectory appended.
#[allow(clippy::too_many_arguments)]
fn take_step<M, G, const NQ: usize, const NX: usize, const NU: usize>(
    plant: &ReturnMap<'_, M>,
    ground: &G,
    problem: &Problem<NX, NU>,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    n: usize,
    t_start: f64,
    records: &mut Vec<(usize, StepRecord<SVector<f64, NQ>>)>,
    trajectory: &mut Vec<TrajectorySample<NQ>>,
) -> (EpisodeStep<NX, NU>, Option<SVector<f64, NX>>)
where
    M: HybridModel<NQ, NX, NU>,
    G: Ground,
{
    records.clear();
    let outcome =
        plant.step_phased::<NQ, NX, NU>(x, u, Some(&mut |phase, r| records.push((phase, *r))));
    let duration = match &outcome {
        StepOutcome::Impact(s) => s.time,
        StepOutcome::Fell { time, .. } | StepOutcome::NoImpact { time, .. } => *time,
    };
    sample_step(trajectory, n, t_start, records);
    let x_next = outcome.impact().map(|s| s.x_next);
    let foothold_cost = x_next.map_or(f64::NAN, |xn| ground.cost(xn[problem.foothold_index]));
    let step = EpisodeStep {
        x: *x,
        u: *u,
        x_next,
        foothold_cost,
        outcome: outcome.label(),
        status: None,
        iterations: 0,
        replan_s: 0.0,
        t_start,
        duration,
        planned_footholds: Vec::new(),
    };
    (step, x_next)
}

/// Appends the samples of step `n` (begun at `t_start`) from its phase-
/// tagged integrator records: each phase's exact first and last state, and
/// the [`FRAME_RATE`] grid of episode time in between, by the records'
/// Hermite interpolant.
fn sample_step<const NQ: usize>(
    out: &mut Vec<TrajectorySample<NQ>>,
    n: usize,
    t_start: f64,
    records: &[(usize, StepRecord<SVector<f64, NQ>>)],
) {
    let sample = |t, phase, q| TrajectorySample {
        t,
        step: n,
        phase,
        q,
    };
    // Grid points by index, so that no rounding accumulates over a long episode.
    let mut k = (t_start * FRAME_RATE).floor() + 1.0;
    for (i, (phase, r)) in records.iter().enumerate() {
        if i == 0 || records[i - 1].0 != *phase {
            out.push(sample(t_start + r.t0, *phase, r.y0));
        }
        while k / FRAME_RATE < t_start + r.t1 {
            let local = k / FRAME_RATE - t_start;
            if local > r.t0 {
                let s = ((local - r.t0) / (r.t1 - r.t0)).clamp(0.0, 1.0);
                out.push(sample(k / FRAME_RATE, *phase, r.interpolate(s)));
            }
            k += 1.0;
        }
        if i + 1 == records.len() || records[i + 1].0 != *phase {
            out.push(sample(t_start + r.t1, *phase, r.y1));
        }
    }
}

/// Offsets tried per control in [`greedy_guess`], as fractions of its
/// bound range.
const GUESS_OFFSETS: [f64; 5] = [-0.2, -0.1, 0.0, 0.1, 0.2];

/// A control guess over the horizon that does not fall: stage by stage, of
/// `u_ref` plus every combination of [`GUESS_OFFSETS`] (clamped to the
/// bounds), the one whose next state has the lowest stage cost. For a
/// state the shifted plan and `u_ref` both fall from (after a push), where
/// the iLQR needs a feasible start. `None` when every candidate falls at
/// some stage. `5^NU` candidates per stage: for small `NU` only.
fn greedy_guess<D, C, const NX: usize, const NU: usize>(
    dynamics: &D,
    cost: &C,
    problem: &Problem<NX, NU>,
    x0: &SVector<f64, NX>,
) -> Option<Vec<SVector<f64, NU>>>
where
    D: crate::ilqr::Dynamics<NX, NU>,
    C: crate::cost::Cost<NX, NU>,
{
    let (lo, hi) = dynamics.control_bounds();
    let count = GUESS_OFFSETS.len().checked_pow(NU as u32)?;
    if count > 625 {
        return None;
    }
    let candidate = |mut index: usize| {
        let mut u = problem.u_ref;
        for i in 0..NU {
            let range = if (hi[i] - lo[i]).is_finite() {
                hi[i] - lo[i]
            } else {
                1.0
            };
            u[i] = (u[i] + GUESS_OFFSETS[index % GUESS_OFFSETS.len()] * range).clamp(lo[i], hi[i]);
            index /= GUESS_OFFSETS.len();
        }
        u
    };
    let mut x = *x0;
    let mut guess = Vec::with_capacity(problem.horizon);
    for n in 0..problem.horizon {
        let (_, u, x_next) = (0..count)
            .filter_map(|k| {
                let u = candidate(k);
                let x_next = dynamics.step(&x, &u)?;
                Some((cost.stage_cost(n + 1, &x_next, &u), u, x_next))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))?;
        guess.push(u);
        x = x_next;
    }
    Some(guess)
}

/// One open-loop plan of `steps` stages from `x0` over what the planner
/// sees of `ground` at step 0, from the gait's controls.
pub fn plan<M, G, const NQ: usize, const NX: usize, const NU: usize, const ND: usize>(
    model: &M,
    ground: &G,
    problem: &Problem<NX, NU>,
    x0: &SVector<f64, NX>,
    steps: usize,
) -> Result<crate::ilqr::Solution<NX, NU>, Error>
where
    M: HybridModel<NQ, NX, NU>,
    G: Ground,
{
    problem.validate()?;
    let mut solver = Solver::<NX, NU>::new(steps, problem.solver)?;
    let dynamics = ModelDynamics::<M, NQ, ND>::new(model, problem.planner_integration);
    let view = ground.view(0, x0[problem.foothold_index]);
    let cost = problem.cost(&view);
    let neutral = vec![problem.u_ref; steps];
    Ok(solver.solve(x0, &neutral, &dynamics, &cost)?.clone())
}
