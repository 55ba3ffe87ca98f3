//! Reacting to a push within the pushed step, and recovery guesses at a
//! touchdown where even the passive and tracker guesses fall.
//!
//! ## In-step reaction
//!
//! The controls are chosen once per step, at the touchdown: toe impulses
//! (applied at that impact) and four PD gains for the swing that follows.
//! When the plant is pushed, the unified controller learns of it after a
//! detection delay ([`super::ReactionSettings::detection_delay`]): the plant pauses
//! at push time + delay and hands it the measured full state
//! `q̂ = [θst, θsw, θ̇st, θ̇sw]` (true state plus sensor noise). The controller
//! then re-chooses the controls still open in this step — the gains
//! `k = [kp1, kp2, kd1, kd2]` for the rest of the swing — to minimise the cost
//! of the remaining plan ([`ReactionProblem::score`]):
//!
//! ```text
//! J(k) = L_0(x̂_0, u(k)) + Σ_{n=1}^{N-1} L_n(x_n, u_n) + Φ(x_N)
//! u(k) = [ι1, ι2, k]                          (this step's impulses are already applied)
//! x_1  = rest of the swing from (t, q̂) with u(k) through the planner's model
//! u_n  = clamp(u_n* + K_n (x_n − x_n*))       (the stored plan's policy; n ≥ 1)
//! x_{n+1} = P(x_n, u_n)                       (planner::WalkerDynamics)
//! ```
//!
//! scored with the true walking cost. The rest of the swing uses the
//! planner's integrator settings and its viability penalty
//! ([`WalkerDynamics::finish_swing`]) but not its hard margins: after a push
//! the state is what it is, and the conservative margins would reject gains
//! the plant survives (measured: a first version that required them on the
//! pushed swing lost up to 2 N·s of the backward push survived at some
//! detection delays, `EXPERIMENTS.md`). The later steps keep the margins:
//! they are the planner's.
//!
//! **Score.** After a large push the stored plan's policy may fall in the
//! model whatever the gains, so candidates are compared lexicographically
//! ([`Score`]): more whole steps survived in the model first (the rest of
//! the pushed swing counts as the first), then lower cost over the steps
//! survived, `Φ` of the last state reached included (the plan over the
//! shorter horizon: without it the cheapest first step won, and after a
//! backward push that was one ending 9 cm long, from which nothing
//! survived; `EXPERIMENTS.md`, "Pushes"). A candidate is
//! *feasible* when it survives at least the pushed swing. When no candidate
//! is feasible, or none beats the planned gains, the planned gains stay.
//!
//! **Search** (deterministic, no allocation): evaluate the planned gains,
//! zero gains and the tracking presets ([`GAIN_PRESETS`]); from the best,
//! a compass (pattern) search in the box `|kp| ≤ kp_max`, `|kd| ≤ kd_max`:
//! poll the 8 points `k ± δ·s_i e_i` (`s = [kp_max, kp_max, kd_max, kd_max]`,
//! clamped to the box), move to the best one if it beats the current point,
//! otherwise halve `δ`; start at `δ = 1/4`, stop when `δ < 1/128` or after
//! [`super::ReactionSettings::max_evaluations`] evaluations.
//!
//! After a reaction that changed the gains, the next replan tries the policy
//! the candidates were scored with as its start when the warm start falls,
//! before `u = 0` ([`crate::mpc::RecoveryGuess::PlanPolicy`]): the reaction
//! chose gains for which that policy carries the rest of the plan.
//!
//! The detection delay stands for sensing and computing together: the new
//! gains act from push time + delay; the wall time of the search is logged
//! ([`super::Reaction::time_s`]: 1–6 ms for the default 60 evaluations on the
//! default walker), not simulated.
//!
//! ## Recovery guesses
//!
//! When the warm start, `u = 0` and the footholds-first tracker's rollout all
//! fall in the planner's model at a touchdown, the unified controller tries,
//! in this order ([`crate::mpc::RecoveryGuess`]):
//!
//! 1. the previous plan's feedback policy, shifted by one step (the same
//!    policy an in-step reaction scores its candidates with, so a reaction
//!    that found the rest of the plan feasible hands the next replan a start
//!    that is): `u_n = clamp(u_n* + K_n (x_n − x_n*))` rolled out from the
//!    measured state (only when a plan was held, and not again when it was
//!    already tried after a reaction);
//! 2. [`recovery_candidates`]: step-0 controls with the gains of
//!    [`GAIN_PRESETS`], each without and with the tracker's toe impulses,
//!    the later stages filled by the tracker's rollout.
//!
//! Each is rolled out through the planner's model and scored as above
//! ([`Score`]); the best one that survives the whole horizon starts the
//! iLQR (so "best" = cheapest among the feasible). When none does, the one
//! with the best score, if it beats the tracker's guess and survives at
//! least the first step, gives the applied control (its step 0); otherwise
//! the tracker's control is applied, as without the recovery guesses.

use super::controller::Score;
use super::footholds_first::FootholdsFirst;
use crate::cost::Cost;
use crate::ilqr::{Dynamics, Solution};
use crate::models::compass_gait::{Controls, Section, State};
use crate::planner::WalkerDynamics;

/// Gain presets `[kp1, kp2, kd1, kd2]` as fractions of `[kp_max, kp_max,
/// kd_max, kd_max]`: the swing leg pulled to its reference (`kp2, kd2 > 0`),
/// alone or with the stance leg (`kp1, kd1 < 0`: the hip torque acts on the
/// stance leg with the opposite sign), at three magnitudes.
pub const GAIN_PRESETS: [[f64; 4]; 6] = [
    [0.0, 0.05, 0.0, 0.05],
    [0.0, 0.2, 0.0, 0.2],
    [0.0, 0.5, 0.0, 0.5],
    [-0.05, 0.05, -0.05, 0.05],
    [-0.2, 0.2, -0.2, 0.2],
    [-0.5, 0.5, -0.5, 0.5],
];

/// The tail of the remaining plan: how stages `n ≥ 1` are controlled in the
/// score.
#[derive(Clone, Copy)]
pub enum TailPolicy<'a> {
    /// The stored plan's policy `clamp(u_n + K_n (x − x_n))`.
    Plan(&'a Solution<4, 6>),
    /// No feasible plan: the footholds-first tracker aiming at the passive step.
    Tracker(&'a FootholdsFirst),
}

/// One reaction: everything the score needs.
pub struct ReactionProblem<'a, C> {
    pub dynamics: &'a WalkerDynamics,
    pub cost: &'a C,
    pub tail: TailPolicy<'a>,
    /// Horizon `N` of the remaining plan (stages 0..N).
    pub horizon: usize,
    /// The measured section state at the touchdown that started the step
    /// (carries the foothold).
    pub x_start: Section,
    /// Time after the impact [s] and measured full state now.
    pub t: f64,
    pub q: State,
    /// Controls applied at the touchdown.
    pub u: Controls,
}

impl<C: Cost<4, 6>> ReactionProblem<'_, C> {
    fn clamp(&self, u: Controls) -> Controls {
        let (lower, upper) = self.dynamics.control_bounds();
        u.zip_zip_map(&lower, &upper, |v, l, h| v.max(l).min(h))
    }

    fn with_gains(&self, k: &[f64; 4]) -> Controls {
        let mut u = self.u;
        for i in 0..4 {
            u[2 + i] = k[i];
        }
        self.clamp(u)
    }

    /// The rest of the swing from `(t, q̂)` with `u` through the planner's
    /// model, without its hard margins: the next section state and the
    /// viability penalty, or `None` (fell).
    pub fn finish_swing(&self, u: &Controls) -> Option<(Section, f64)> {
        self.dynamics
            .finish_swing(&self.x_start, self.t, &self.q, u)
    }

    /// `J(k)` as a [`Score`], and the predicted next section state.
    pub fn score(&self, k: &[f64; 4]) -> (Score, Option<Section>) {
        let u0 = self.with_gains(k);
        let Some((x1, penalty)) = self.finish_swing(&u0) else {
            return (Score::FELL, None);
        };
        let mut cost = self.cost.stage_cost(0, &self.x_start, &u0) + penalty;
        let mut x = x1;
        for n in 1..self.horizon {
            let u = match self.tail {
                TailPolicy::Plan(sol) => self.clamp(sol.us[n] + sol.k_fb[n] * (x - sol.xs[n])),
                TailPolicy::Tracker(t) => t.track(&x, t.passive_step()),
            };
            match self.dynamics.step_with_cost(&x, &u) {
                Some((next, penalty)) => {
                    cost += self.cost.stage_cost(n, &x, &u) + penalty;
                    x = next;
                }
                None => {
                    return (Score::new(n, cost + self.cost.final_cost(&x)), Some(x1));
                }
            }
        }
        cost += self.cost.final_cost(&x);
        (Score::new(self.horizon, cost), Some(x1))
    }

    /// The search of the module docs. Returns the controls for the rest of
    /// the swing (the planned ones unless a feasible candidate beats them),
    /// both scores, the evaluations and the predicted next section state.
    pub fn solve(&self, max_evaluations: usize) -> Solved {
        let mut evaluations = 0;
        let out = self.search(max_evaluations, &mut evaluations);
        let keep = out.best.stages == 0 || !out.best.beats(&out.planned);
        Solved {
            u: if keep {
                self.u
            } else {
                self.with_gains(&out.best_k)
            },
            planned: out.planned,
            chosen: if keep { out.planned } else { out.best },
            evaluations,
            x_next: if keep { out.planned_x1 } else { out.best_x1 },
        }
    }

    fn search(&self, max_evaluations: usize, evaluations: &mut usize) -> Search {
        let (lower, upper) = self.dynamics.control_bounds();
        let lo = [lower[2], lower[3], lower[4], lower[5]];
        let hi = [upper[2], upper[3], upper[4], upper[5]];
        let scale = hi;
        let clamp4 = |k: [f64; 4]| -> [f64; 4] {
            let mut out = k;
            for i in 0..4 {
                out[i] = out[i].max(lo[i]).min(hi[i]);
            }
            out
        };
        let planned_k = clamp4([self.u[2], self.u[3], self.u[4], self.u[5]]);
        let (planned, planned_x1) = self.score(&planned_k);
        *evaluations += 1;
        let (mut best_k, mut best, mut best_x1) = (planned_k, planned, planned_x1);
        let starts = std::iter::once([0.0; 4]).chain(GAIN_PRESETS.iter().map(|p| {
            [
                p[0] * scale[0],
                p[1] * scale[1],
                p[2] * scale[2],
                p[3] * scale[3],
            ]
        }));
        for k in starts {
            if *evaluations >= max_evaluations {
                break;
            }
            let k = clamp4(k);
            if k == best_k {
                continue;
            }
            let (s, x1) = self.score(&k);
            *evaluations += 1;
            if s.beats(&best) {
                (best_k, best, best_x1) = (k, s, x1);
            }
        }
        if best.stages > 0 {
            let mut delta = 0.25;
            while delta >= 1.0 / 128.0 && *evaluations < max_evaluations {
                let mut poll: Option<([f64; 4], Score, Option<Section>)> = None;
                'poll: for i in 0..4 {
                    for sign in [1.0, -1.0] {
                        if *evaluations >= max_evaluations {
                            break 'poll;
                        }
                        let mut k = best_k;
                        k[i] += sign * delta * scale[i];
                        let k = clamp4(k);
                        if k == best_k {
                            continue;
                        }
                        let (s, x1) = self.score(&k);
                        *evaluations += 1;
                        if s.beats(poll.as_ref().map_or(&best, |p| &p.1)) {
                            poll = Some((k, s, x1));
                        }
                    }
                }
                match poll {
                    Some((k, s, x1)) => (best_k, best, best_x1) = (k, s, x1),
                    None => delta *= 0.5,
                }
            }
        }
        Search {
            planned,
            planned_x1,
            best_k,
            best,
            best_x1,
        }
    }
}

/// One pass of the search.
struct Search {
    planned: Score,
    planned_x1: Option<Section>,
    best_k: [f64; 4],
    best: Score,
    best_x1: Option<Section>,
}

/// Result of [`ReactionProblem::solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Solved {
    pub u: Controls,
    pub planned: Score,
    pub chosen: Score,
    pub evaluations: usize,
    /// The model's prediction of the next section state with `u` (if it survives).
    pub x_next: Option<Section>,
}

/// The recovery candidates' step-0 controls, in the order tried: for each
/// of [`GAIN_PRESETS`] (scaled by the bounds), without toe impulses, then
/// with the tracker's impulses `tracker_u[0..2]`.
pub fn recovery_candidates(
    tracker_u: &Controls,
    lower: &Controls,
    upper: &Controls,
) -> impl Iterator<Item = Controls> {
    let (tracker_u, lower, upper) = (*tracker_u, *lower, *upper);
    GAIN_PRESETS.into_iter().flat_map(move |p| {
        [false, true].into_iter().map(move |impulses| {
            let mut u = Controls::zeros();
            if impulses {
                u[0] = tracker_u[0];
                u[1] = tracker_u[1];
            }
            for i in 0..4 {
                u[2 + i] = p[i] * upper[2 + i];
            }
            u.zip_zip_map(&lower, &upper, |v, l, h| v.max(l).min(h))
        })
    })
}

/// Fill `guess` by rolling out from `x0`: stage `n` gets `policy(n, x_n)`,
/// or the tracker's control aiming at the passive step where the policy
/// gives `None` (u = 0 past a predicted fall). Scored like
/// [`ReactionProblem::score`] from a touchdown: stages survived, then the
/// cost `Σ L_n + Φ` — of the stages survived alone when one falls (with `Φ`
/// of the last state reached, as the reaction scores, the recovery guesses
/// walked fewer steps of `sweeps/mismatch_third.toml`, `EXPERIMENTS.md`,
/// "Pushes").
pub fn fill_and_score<C: Cost<4, 6>>(
    guess: &mut [Controls],
    x0: &Section,
    policy: &dyn Fn(usize, &Section) -> Option<Controls>,
    tracker: &FootholdsFirst,
    dynamics: &WalkerDynamics,
    cost: &C,
) -> Score {
    guess.fill(Controls::zeros());
    let mut x = *x0;
    let mut total = 0.0;
    for (n, slot) in guess.iter_mut().enumerate() {
        let u = policy(n, &x).unwrap_or_else(|| tracker.track(&x, tracker.passive_step()));
        *slot = u;
        match dynamics.step(&x, &u) {
            Some(next) => {
                total += cost.stage_cost(n, &x, &u);
                x = next;
            }
            None => return Score::new(n, total),
        }
    }
    Score::new(guess.len(), total + cost.final_cost(&x))
}
