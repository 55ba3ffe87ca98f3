//! A start that survives on uneven ground (issue 13): controls with which
//! every step of the horizon survives in the planner's model, so that iLQR
//! has a feasible rollout to improve.
//!
//! The iLQR needs a start whose rollout completes the whole horizon; on the
//! ramp `u = 0` or the tracker's rollout is one, but ten steps of stairs or
//! rough ground ahead are rarely survived passively (measured:
//! `EXPERIMENTS.md`, "Uneven ground"), and a riser's fall is often decided
//! a step before it (where the foot lands). Two ways in, one search:
//!
//! - [`Survive::repair`], the warm start: the shifted plan's feedback policy
//!   `clamp(u_n + K_n (x − x_n*))` tried first at every stage, at the stage
//!   the shift left without a plan (the last) the tracker aimed at each of
//!   the look-ahead's step lengths ([`LOOKAHEAD_STEPS`], the lengths that
//!   certified the previous plan's end) instead of `u = 0`. The first path
//!   tried is the policy's rollout; only where it
//!   falls does the search backtrack (often a stage or two: the previous
//!   plan ended in a state from which no control survives the new last step),
//!   so a replan pays for a search only where the plan met ground it had not
//!   planned for.
//! - [`Survive::search`], the cold start: the whole horizon searched, and
//!   on uneven ground searched again with candidates drawn afresh while no
//!   pass has found a start (randomised restarts).
//!
//! The search is depth first with backtracking: at each step the tracker's
//! control first, then candidates drawn from a fixed seed in a fixed order
//! — the same state gives the same controls, on any thread — inside the
//! control bounds (impulses over their whole range, gains over the middle
//! half of theirs), at most [`CANDIDATES`] per step (the policy's and, at a
//! repair's unplanned stage, the tracker's other look-ahead lengths
//! besides), and at most a budget of model steps in all ([`BUDGET`] a cold
//! pass by default, [`REPAIR_BUDGET`] for a repair). It
//! returns the longest surviving prefix found. The buffers are allocated
//! once ([`Survive::new`]): a search allocates nothing.
//!
//! Symbols: `x` section state, `u = [ι1, ι2, kp1, kp2, kd1, kd2]` controls
//! (`models::compass_gait`), `N` the horizon, `K_n` the plan's feedback gains.

use super::footholds_first::FootholdsFirst;
use crate::cost::StageExpansion;
use crate::ilqr::Dynamics;
use crate::models::compass_gait::{Controls, Section};
use crate::planner::WalkerDynamics;
use nalgebra::SMatrix;
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

/// Most candidate controls tried at one step of the search (the tracker's included).
pub const CANDIDATES: usize = 24;

/// Most model steps one pass of a cold search takes, by default
/// ([`MpcSettings::search_budget`](super::MpcSettings::search_budget)).
pub const BUDGET: usize = 3000;

/// Further passes of a cold search on uneven ground that found no start, by
/// default ([`MpcSettings::search_restarts`](super::MpcSettings::search_restarts)).
pub const RESTARTS: usize = 2;

/// Most model steps a warm repair takes beyond the policy's rollout: a
/// repair that needs more falls back to the cold starts.
pub const REPAIR_BUDGET: usize = 4 * CANDIDATES;

/// The step lengths, as fractions of the passive step, the tracker aims at
/// in the look-ahead, in order (the first that survives ends the check): a
/// step of its own length first, then shorter and longer ones — before a
/// riser or a bump the passive length can put the toe on its edge where a
/// shorter or longer step clears it (measured: `EXPERIMENTS.md`, "Uneven
/// ground").
pub(crate) const LOOKAHEAD_STEPS: [f64; 5] = [1.0, 0.85, 1.15, 0.7, 1.3];

/// The planner's dynamics with one step of look-ahead past the horizon: a
/// plan is viable only if the tracker's control survives one more step from
/// its last state ([`Dynamics::terminal_viable`]), so that the next replan
/// has a control for the stage the shift leaves unplanned. `lookahead`
/// false: the dynamics unchanged (flat ground keeps its bits).
pub(crate) struct Lookahead<'a, D> {
    pub dynamics: &'a D,
    pub tracker: &'a FootholdsFirst,
    pub lookahead: bool,
    /// The path a search found ([`Survive::found`]): its steps and its last
    /// state's look-ahead are answered from it, so the solve that starts
    /// from the path does not take them again (the same bits: each is the
    /// step the search took from the same `x` with the same `u`).
    pub found: Found<'a>,
}

/// A complete path of a search: the steps it took and its last state
/// (whose look-ahead survived). Empty: nothing known.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Found<'a> {
    steps: &'a [Taken],
    terminal: Option<Section>,
}

/// A step `x → next` under `u` with its viability penalty.
#[derive(Clone, Copy, Debug)]
struct Taken {
    x: Section,
    u: Controls,
    next: Section,
    penalty: f64,
}

/// The same bits (`==` would take −0 for 0).
fn same<const N: usize>(a: &nalgebra::SVector<f64, N>, b: &nalgebra::SVector<f64, N>) -> bool {
    a.iter()
        .zip(b.iter())
        .all(|(a, b)| a.to_bits() == b.to_bits())
}

impl<'a> Lookahead<'a, WalkerDynamics> {
    /// The planner's dynamics as the unified controller plans through them:
    /// with the look-ahead on uneven ground only.
    pub(crate) fn on(dynamics: &'a WalkerDynamics, tracker: &'a FootholdsFirst) -> Self {
        Lookahead {
            dynamics,
            tracker,
            lookahead: dynamics.walker().model().heights().is_some(),
            found: Found::default(),
        }
    }

    /// [`Lookahead::on`], with the steps of the path `found` known.
    pub(crate) fn with_found(self, found: Found<'a>) -> Self {
        Lookahead { found, ..self }
    }
}

impl<D> Lookahead<'_, D> {
    fn known(&self, x: &Section, u: &Controls) -> Option<&Taken> {
        self.found
            .steps
            .iter()
            .find(|t| same(&t.x, x) && same(&t.u, u))
    }
}

impl<D: Dynamics<4, 6>> Dynamics<4, 6> for Lookahead<'_, D> {
    fn step(&self, x: &Section, u: &Controls) -> Option<Section> {
        match self.known(x, u) {
            Some(t) => Some(t.next),
            None => self.dynamics.step(x, u),
        }
    }
    fn linearize(
        &self,
        x: &Section,
        u: &Controls,
    ) -> Option<(Section, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 6>)> {
        self.dynamics.linearize(x, u)
    }
    fn control_bounds(&self) -> (Controls, Controls) {
        self.dynamics.control_bounds()
    }
    fn terminal_viable(&self, x: &Section) -> bool {
        !self.lookahead
            || self.found.terminal.is_some_and(|t| same(&t, x))
            || LOOKAHEAD_STEPS.iter().any(|f| {
                let step = self.tracker.passive_step() * f;
                self.dynamics
                    .step(x, &self.tracker.track(x, step))
                    .is_some()
            })
    }
    fn step_with_cost(&self, x: &Section, u: &Controls) -> Option<(Section, f64)> {
        match self.known(x, u) {
            Some(t) => Some((t.next, t.penalty)),
            None => self.dynamics.step_with_cost(x, u),
        }
    }
    fn linearize_with_cost(
        &self,
        x: &Section,
        u: &Controls,
    ) -> Option<(
        Section,
        SMatrix<f64, 4, 4>,
        SMatrix<f64, 4, 6>,
        StageExpansion<4, 6>,
    )> {
        self.dynamics.linearize_with_cost(x, u)
    }
}

/// What one search may try.
#[derive(Clone, Copy, Debug)]
struct Scope {
    /// The tracker's step lengths (fractions of its passive step) at a
    /// stage the policy has no plan for.
    unplanned: &'static [f64],
    /// Most model steps in all.
    budget: usize,
    /// Which candidate sequence (`0`: the first; each pass of a restarted
    /// search draws its own).
    pass: u64,
}

/// The seed of the candidate sequence.
const SEED: u64 = 0x5EED_0013;

/// The search's buffers, allocated once for a horizon.
#[derive(Clone, Debug)]
pub(crate) struct Survive {
    candidates: Vec<Controls>,
    /// The bounds and the pass the candidates were drawn for.
    bounds: Option<(Controls, Controls, u64)>,
    path: Vec<Controls>,
    /// The steps of `path`, and the last state of a complete one.
    taken: Vec<Taken>,
    terminal: Option<Section>,
    best: Vec<Controls>,
    /// The longest prefix of the passes before (a restarted search).
    kept: Vec<Controls>,
    budget: usize,
    /// The tracker's step lengths (fractions of its passive step) tried at
    /// a stage the policy has no plan for.
    unplanned: &'static [f64],
}

impl Survive {
    pub(crate) fn new(horizon: usize) -> Survive {
        Survive {
            candidates: Vec::with_capacity(CANDIDATES - 1),
            bounds: None,
            path: Vec::with_capacity(horizon),
            taken: Vec::with_capacity(horizon),
            terminal: None,
            best: Vec::with_capacity(horizon),
            kept: Vec::with_capacity(horizon),
            budget: 0,
            unplanned: &LOOKAHEAD_STEPS[..1],
        }
    }

    /// The steps of the complete path the last search returned (`Ok`), for
    /// [`Lookahead::with_found`]; empty after one that found none.
    pub(crate) fn found(&self) -> Found<'_> {
        match self.terminal {
            Some(_) => Found {
                steps: &self.taken,
                terminal: self.terminal,
            },
            None => Found::default(),
        }
    }

    /// Draw the candidates of `pass` inside `bounds` (again only when
    /// either changed): pass 0 from [`SEED`], pass `k` from `SEED + k`.
    fn draw(&mut self, (lower, upper): (Controls, Controls), pass: u64) {
        if self.bounds == Some((lower, upper, pass)) {
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(SEED.wrapping_add(pass));
        let mut uniform = || (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        self.candidates.clear();
        for _ in 1..CANDIDATES {
            self.candidates.push(Controls::from_fn(|i, _| {
                let (lo, hi) = (lower[i], upper[i]);
                let v = uniform();
                if !(lo.is_finite() && hi.is_finite()) {
                    0.0_f64.clamp(lo, hi)
                } else if i < 2 {
                    lo + (hi - lo) * v
                } else {
                    lo + (hi - lo) * (0.25 + 0.5 * v)
                }
            }));
        }
        self.bounds = Some((lower, upper, pass));
    }

    /// Controls for the `out.len()` steps from `x` (written to `out`): the
    /// first found that all survive in the model, else the longest surviving
    /// prefix found, the rest `u = 0`. Returns `Ok(N)` for a start the
    /// solver accepts (every stage survives and the last state is
    /// [`Dynamics::terminal_viable`]), else `Err` with the stages that survive.
    ///
    /// `budget` model steps a pass; a pass that finds no start is followed,
    /// up to `restarts` times, by another from the same `x` with candidates
    /// drawn afresh (the tracker's control still first), each within
    /// `budget`: a depth-first search that spends its budget below a
    /// doomed prefix is not helped by going on there, and the next pass's
    /// other candidates take it elsewhere at every stage (randomised
    /// restarts of a backtracking search; measured: `EXPERIMENTS.md`,
    /// "Uneven ground"). With no start found, the longest prefix of all
    /// passes (the first pass's on a tie).
    pub(crate) fn search<D: Dynamics<4, 6>>(
        &mut self,
        dynamics: &D,
        x: &Section,
        out: &mut [Controls],
        track: &dyn Fn(&Section, f64) -> Controls,
        budget: usize,
        restarts: usize,
    ) -> Result<usize, usize> {
        let mut scope = Scope {
            unplanned: &LOOKAHEAD_STEPS[..1],
            budget,
            pass: 0,
        };
        let mut found = self.search_within(dynamics, x, out, &|_, _| None, track, scope);
        for _ in 0..restarts {
            let Err(longest) = found else {
                break;
            };
            self.kept.clear();
            self.kept.extend_from_slice(&out[..longest]);
            scope.pass += 1;
            found = self.search_within(dynamics, x, out, &|_, _| None, track, scope);
            if let Err(n) = found
                && n <= longest
            {
                // This pass got no further: the longest prefix stays.
                out.fill(Controls::zeros());
                out[..longest].copy_from_slice(&self.kept);
                found = Err(longest);
            }
        }
        found
    }

    /// The warm start: the search with `policy(n, x_n)` tried first at every
    /// stage `n` (`None`: no plan there, the tracker first), so that the
    /// first path tried is the policy's own rollout, and a stage that falls
    /// is repaired there or a few stages before, within [`REPAIR_BUDGET`]
    /// model steps beyond that rollout. Returns as [`Survive::search`].
    ///
    /// At a stage without a plan — the one the shift leaves, whose step the
    /// previous plan's look-ahead certified — the tracker is tried at the
    /// look-ahead's step lengths in the look-ahead's order
    /// ([`LOOKAHEAD_STEPS`]), so the control that certified the plan is
    /// among the first tried. At the passive length alone the repair
    /// dropped it whenever another length had certified the plan: on
    /// `stairs_up.toml` the look-ahead before a riser often passes at 1.15
    /// or 1.3 of the passive step only, and the repair then fell through
    /// to the cold search (measured: `EXPERIMENTS.md`, "Uneven ground").
    pub(crate) fn repair<D: Dynamics<4, 6>>(
        &mut self,
        dynamics: &D,
        x: &Section,
        out: &mut [Controls],
        policy: &dyn Fn(usize, &Section) -> Option<Controls>,
        track: &dyn Fn(&Section, f64) -> Controls,
    ) -> Result<usize, usize> {
        let scope = Scope {
            unplanned: &LOOKAHEAD_STEPS,
            budget: out.len() + REPAIR_BUDGET,
            pass: 0,
        };
        self.search_within(dynamics, x, out, policy, track, scope)
    }

    fn search_within<D: Dynamics<4, 6>>(
        &mut self,
        dynamics: &D,
        x: &Section,
        out: &mut [Controls],
        policy: &dyn Fn(usize, &Section) -> Option<Controls>,
        track: &dyn Fn(&Section, f64) -> Controls,
        scope: Scope,
    ) -> Result<usize, usize> {
        self.draw(dynamics.control_bounds(), scope.pass);
        self.budget = scope.budget;
        self.unplanned = scope.unplanned;
        self.path.clear();
        self.taken.clear();
        self.terminal = None;
        self.best.clear();
        let horizon = out.len().min(self.path.capacity());
        // A path of `horizon` stages in `best` can still end doomed: only
        // `dive`'s success is a start.
        let complete = self.dive(dynamics, x, horizon, policy, track);
        let found = if complete { &self.path } else { &self.best };
        out.fill(Controls::zeros());
        out[..found.len()].copy_from_slice(found);
        if complete {
            Ok(found.len())
        } else {
            Err(found.len())
        }
    }

    /// Depth first from `x` at stage `self.path.len()`; `true` when the
    /// horizon is complete. Candidates in order: the policy's control (if
    /// any); the tracker's — at a stage without a plan at each of
    /// `self.unplanned`'s step lengths, else at the passive step; the drawn
    /// ones.
    fn dive<D: Dynamics<4, 6>>(
        &mut self,
        dynamics: &D,
        x: &Section,
        horizon: usize,
        policy: &dyn Fn(usize, &Section) -> Option<Controls>,
        track: &dyn Fn(&Section, f64) -> Controls,
    ) -> bool {
        let n = self.path.len();
        if n == horizon {
            let viable = dynamics.terminal_viable(x);
            self.terminal = viable.then_some(*x);
            return viable;
        }
        let planned = policy(n, x);
        let lengths = match planned {
            Some(_) => &LOOKAHEAD_STEPS[..1],
            None => self.unplanned,
        };
        let first = usize::from(planned.is_none());
        for j in first..=lengths.len() + self.candidates.len() {
            if self.budget == 0 {
                return false;
            }
            self.budget -= 1;
            let u = match planned.filter(|_| j == 0) {
                Some(u) => u,
                None if j <= lengths.len() => track(x, lengths[j - 1]),
                None => self.candidates[j - 1 - lengths.len()],
            };
            // With the penalty (the same step), for the solve that starts from the path.
            if let Some((next, penalty)) = dynamics.step_with_cost(x, &u) {
                self.path.push(u);
                self.taken.push(Taken {
                    x: *x,
                    u,
                    next,
                    penalty,
                });
                if self.path.len() > self.best.len() {
                    self.best.clone_from(&self.path);
                }
                if self.dive(dynamics, &next, horizon, policy, track) {
                    return true;
                }
                self.path.pop();
                self.taken.pop();
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// A toy with the walker's sizes: `x[0]` counts the steps, and the step
    /// from stage `FALL` falls unless its first impulse is inside `window`
    /// (below `−0.5`). Counts the steps it takes.
    struct Ledge {
        steps: Cell<usize>,
        /// The motion goes on past the horizon only from `x[3] ≤ reach`.
        reach: f64,
        window: (f64, f64),
    }

    impl Ledge {
        fn new(reach: f64) -> Ledge {
            Ledge {
                steps: Cell::new(0),
                reach,
                window: (f64::NEG_INFINITY, -0.5),
            }
        }
    }

    const FALL: f64 = 3.0;

    impl Dynamics<4, 6> for Ledge {
        fn step(&self, x: &Section, u: &Controls) -> Option<Section> {
            self.steps.set(self.steps.get() + 1);
            let mut next = *x;
            next[0] += 1.0;
            next[3] += u[1];
            let (lo, hi) = self.window;
            (x[0] != FALL || (lo < u[0] && u[0] < hi)).then_some(next)
        }
        fn linearize(
            &self,
            x: &Section,
            u: &Controls,
        ) -> Option<(Section, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 6>)> {
            Some((self.step(x, u)?, SMatrix::identity(), SMatrix::zeros()))
        }
        fn control_bounds(&self) -> (Controls, Controls) {
            (Controls::repeat(-1.0), Controls::repeat(1.0))
        }
        fn terminal_viable(&self, x: &Section) -> bool {
            x[3] <= self.reach
        }
    }

    #[test]
    fn a_path_that_survives_every_stage_but_ends_doomed_is_not_a_start() {
        // The policy's rollout survives all three stages but ends at x[3] = 0.9, past the
        // reach: the repair keeps the policy where it can and finds a last stage that ends
        // within reach; with no budget beyond the rollout it reports no start.
        let ledge = Ledge::new(0.5);
        let policy = |_: usize, _: &Section| Some(Controls::repeat(0.3));
        let track = |_: &Section, _: f64| Controls::repeat(-1.0);
        let mut out = [Controls::zeros(); 3];
        let mut survive = Survive::new(3);
        assert_eq!(
            survive.repair(&ledge, &Section::zeros(), &mut out, &policy, &track),
            Ok(3)
        );
        assert_eq!(out[..2], [Controls::repeat(0.3); 2]);
        assert!(out.iter().map(|u| u[1]).sum::<f64>() <= 0.5, "{out:?}");
        let found = survive.search_within(
            &ledge,
            &Section::zeros(),
            &mut out,
            &policy,
            &track,
            Scope {
                unplanned: &[1.0],
                budget: 3,
                pass: 0,
            },
        );
        assert_eq!(found, Err(3));
    }

    #[test]
    fn the_repair_tries_the_step_lengths_that_certified_the_plan_at_the_stage_the_shift_left() {
        // The shift leaves stage 3 unplanned; from there only the tracker aimed at 1.15
        // of its passive step survives (the toy's ledge). The previous plan's look-ahead
        // tries the lengths in `LOOKAHEAD_STEPS`' order, so it was certified by 1.15: the
        // repair finds it at the third try after the policy's rollout, before any drawn
        // candidate. Offered the passive length alone (the cold search's order), the
        // tracker's one try there falls and the stage is left to the drawn candidates.
        let ledge = Ledge::new(f64::INFINITY);
        let policy = |n: usize, _: &Section| (n < 3).then(Controls::zeros);
        let track = |_: &Section, f: f64| {
            let mut u = Controls::zeros();
            u[0] = if f == 1.15 { -0.9 } else { 0.0 };
            u
        };
        let mut out = [Controls::zeros(); 4];
        let mut survive = Survive::new(4);
        let tries = LOOKAHEAD_STEPS.iter().position(|&f| f == 1.15).unwrap() + 1;
        let budget = 3 + tries;
        let found = survive.search_within(
            &ledge,
            &Section::zeros(),
            &mut out,
            &policy,
            &track,
            Scope {
                unplanned: &LOOKAHEAD_STEPS,
                budget,
                pass: 0,
            },
        );
        assert_eq!(found, Ok(4));
        assert_eq!(out[3], track(&Section::zeros(), 1.15));
        assert_eq!(ledge.steps.get(), budget);
        let passive = survive.search_within(
            &ledge,
            &Section::zeros(),
            &mut out,
            &policy,
            &track,
            Scope {
                unplanned: &LOOKAHEAD_STEPS[..1],
                budget: 3 + 1,
                pass: 0,
            },
        );
        assert_eq!(passive, Err(3));
        // `repair` offers the look-ahead's lengths.
        assert_eq!(
            survive.repair(&ledge, &Section::zeros(), &mut out, &policy, &track),
            Ok(4)
        );
        assert_eq!(out[3], track(&Section::zeros(), 1.15));
    }

    #[test]
    fn a_cold_search_restarted_with_fresh_candidates_passes_a_ledge_its_first_candidates_cannot() {
        // Stage 3 survives only impulses in a narrow window that holds one of the
        // second pass's drawn impulses and none of the first's (nor the tracker's
        // zero): the first pass spends its whole budget backtracking below stage 3,
        // where more budget cannot help. The second pass draws other candidates, one
        // of them inside the window: it finds the start.
        let mut survive = Survive::new(6);
        let bounds = (Controls::repeat(-1.0), Controls::repeat(1.0));
        survive.draw(bounds, 1);
        let inside = survive.candidates[0][0];
        survive.draw(bounds, 0);
        let gap = survive
            .candidates
            .iter()
            .map(|u| u[0])
            .chain([0.0])
            .map(|v| (v - inside).abs())
            .fold(f64::MAX, f64::min);
        assert!(gap > 0.0);
        let ledge = Ledge {
            window: (inside - 0.5 * gap, inside + 0.5 * gap),
            ..Ledge::new(f64::INFINITY)
        };
        let track = |_: &Section, _: f64| Controls::zeros();
        let x0 = Section::zeros();
        let mut out = [Controls::zeros(); 6];
        let budget = 200;
        assert_eq!(
            survive.search(&ledge, &x0, &mut out, &track, budget, 0),
            Err(3)
        );
        assert_eq!(ledge.steps.get(), budget);
        // Ten times the budget in one pass does no better.
        assert_eq!(
            survive.search(&ledge, &x0, &mut out, &track, 10 * budget, 0),
            Err(3)
        );
        ledge.steps.set(0);
        assert_eq!(
            survive.search(&ledge, &x0, &mut out, &track, budget, 1),
            Ok(6)
        );
        assert_eq!(out[3][0], inside);
        assert!(ledge.steps.get() <= 2 * budget);
        // Every pass failing: the longest prefix found, the stages before the ledge.
        let wall = Ledge {
            window: (0.0, 0.0),
            ..Ledge::new(f64::INFINITY)
        };
        let mut failed = [Controls::repeat(7.0); 6];
        assert_eq!(
            survive.search(&wall, &x0, &mut failed, &track, budget, 2),
            Err(3)
        );
        assert_eq!(wall.steps.get(), 3 * budget);
        assert!(failed.iter().all(|u| *u == Controls::zeros()));
    }

    #[test]
    fn a_complete_search_keeps_the_steps_of_its_path_and_a_failed_one_none() {
        let ledge = Ledge::new(f64::INFINITY);
        let policy = |_: usize, _: &Section| Some(Controls::zeros());
        let track = |_: &Section, _: f64| Controls::zeros();
        let mut out = [Controls::zeros(); 6];
        let mut survive = Survive::new(6);
        let x0 = Section::zeros();
        assert_eq!(
            survive.repair(&ledge, &x0, &mut out, &policy, &track),
            Ok(6)
        );
        let found = survive.found();
        assert_eq!(found.steps.len(), 6);
        let mut x = x0;
        for (taken, u) in found.steps.iter().zip(&out) {
            assert_eq!((taken.x, taken.u), (x, *u));
            assert_eq!(Some(taken.next), ledge.step(&taken.x, &taken.u));
            x = taken.next;
        }
        assert_eq!(found.terminal, Some(x));
        // Out of budget before a complete path: nothing is known.
        let failed = survive.search_within(
            &ledge,
            &x0,
            &mut out,
            &|_, _| None,
            &track,
            Scope {
                unplanned: &[1.0],
                budget: 4,
                pass: 0,
            },
        );
        assert_eq!(failed, Err(3));
        assert!(survive.found().steps.is_empty() && survive.found().terminal.is_none());
    }

    #[test]
    fn a_policy_that_survives_is_the_start_at_the_cost_of_its_own_rollout() {
        let ledge = Ledge::new(f64::INFINITY);
        let mut survive = Survive::new(3);
        let mut out = [Controls::zeros(); 3];
        let policy = |n: usize, _: &Section| Some(Controls::repeat(0.1 * n as f64));
        let track = |_: &Section, _: f64| Controls::repeat(0.9);
        let survived = survive.repair(&ledge, &Section::zeros(), &mut out, &policy, &track);
        assert_eq!(survived, Ok(3));
        assert_eq!(ledge.steps.get(), 3);
        for (n, u) in out.iter().enumerate() {
            assert_eq!(*u, Controls::repeat(0.1 * n as f64));
        }
    }

    #[test]
    fn a_stage_that_falls_is_repaired_and_the_policy_kept_before_it() {
        let ledge = Ledge::new(f64::INFINITY);
        let mut survive = Survive::new(6);
        let policy = |_: usize, _: &Section| Some(Controls::zeros());
        let track = |_: &Section, _: f64| Controls::zeros();
        let mut out = [Controls::zeros(); 6];
        let survived = survive.repair(&ledge, &Section::zeros(), &mut out, &policy, &track);
        assert_eq!(survived, Ok(6));
        assert!(out[..3].iter().all(|u| *u == Controls::zeros()));
        assert!(out[3][0] < -0.5, "{:?}", out[3]);
        assert!(ledge.steps.get() <= 6 + CANDIDATES + 2);
        // The same state gives the same controls (the candidates are drawn from a fixed seed).
        let mut again = [Controls::repeat(7.0); 6];
        let repeated =
            Survive::new(6).repair(&ledge, &Section::zeros(), &mut again, &policy, &track);
        assert_eq!((out, survived), (again, repeated));
        // With no budget to search, the longest surviving prefix.
        let mut cold = [Controls::repeat(7.0); 6];
        let found = survive.search_within(
            &ledge,
            &Section::zeros(),
            &mut cold,
            &|_, _| None,
            &track,
            Scope {
                unplanned: &[1.0],
                budget: 4,
                pass: 0,
            },
        );
        assert_eq!(found, Err(3));
        assert!(cold.iter().all(|u| *u == Controls::zeros()));
    }
}
