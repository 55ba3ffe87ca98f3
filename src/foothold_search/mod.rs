//! The global layer of the unified planner (issue 11): footholds the
//! gradient cannot find, within a real-time budget.
//!
//! The unified iLQR moves footholds by the local slope of the terrain cost.
//! Inside a flat no-go band, on a plateau, or exactly on top of a patch that
//! slope is zero and the plan stays where it is. This layer keeps **one
//! candidate plan** beside the incumbent (shifted) plan:
//!
//! 1. **Trigger on what changed**: the incumbent is infeasible, or a planned
//!    foothold `x_n[3]`, `n ≥ 2`, sits on a cost `c ≥ trigger_cost` *and*
//!    either the map the controller sees changed since the last replan (new
//!    terrain revealed, a timed update: `grid`) or the incumbent was not on
//!    high cost at the last replan. The same map with the same verdict is
//!    not searched again.
//! 2. **Search** (discrete, over what the controller sees): a dynamic
//!    programme over footholds on a grid of spacing `step_spacing`, step
//!    lengths inside the walker's one-step reach ([`Reachability`]),
//!    minimising `J = Σ_k w_terrain c(f_k) + w_nominal (L_k − L*)²`. A
//!    candidate starts only when the search beats the incumbent's own
//!    footholds by `w_terrain · trigger_cost` in `J`.
//! 3. **Guide through the model**: iLQR with all six controls on the
//!    walking cost's quadratic part plus `½ guide_weight (p_n − f_n)²`
//!    (`guide`), `guide_iterations` in all.
//! 4. **Full unified solve** on the true cost from the guide's controls,
//!    the solver's `max_iterations` in all. Then the feasible plan with the
//!    lower true cost wins and is left in the controller's solver — if it
//!    is not one the sensor noise could topple: every viability margin
//!    along its plan must stay `noise_sigmas` standard deviations above its
//!    hard margin, the deviation that of the sensor noise `N` propagated
//!    through the candidate's own closed loop,
//!    `Σ_{n+1} = (A_n + B_n K_n) Σ_n (A_n + B_n K_n)ᵀ + N`, `Σ_0 = N`
//!    (a margin `m` with gradient `m_x` has the std `√(m_xᵀ Σ_n m_x)`). A
//!    long step at the edge of the reach amplifies the noise several times
//!    over; the estimate's margins are propagated at the passive gait and
//!    do not see that (`EXPERIMENTS.md`, issue 11 under sensor noise).
//!
//! **Budget**: steps 3–4 spend at most `budget_iterations` iLQR iterations
//! per replan. A candidate that loses is not kept (its controls were planned
//! from this touchdown and are not applied); the layer tries again at the
//! next replan while the cost ahead is still blind, the obstacle one step
//! closer. The tracker's seed is rolled out once, as the guide's first
//! rollout ([`Solver::solve_from_law`]), and the full solve takes the guide's
//! plan over without rolling it out again ([`Solver::solve_from_plan`]).
//! Counting iterations, not wall time, keeps a replan deterministic (same
//! inputs, same bytes). Everything is allocated in [`GlobalSearch::new`];
//! [`GlobalSearch::improve`] does not allocate (`tests/no_alloc.rs`).
//!
//! **Model**: the search's `L*` is the passive step of the model the
//! controller plans with (its estimate, when it has one); the reach is
//! measured once, on the model at set-up, and scaled by the ratio of the two
//! passive steps.
//!
//! Symbols: `f_k` searched footholds [m] (`f_0 = x_1[3]`, fixed by the step
//! being taken), `L_k = f_k − f_{k−1}` step lengths [m], `L*` the passive
//! step [m], `p_n = x_n[3]` planned footholds [m], `c` the terrain cost [–].
//! The plan's foothold `x_{n+1}[3]` is set by `u_{n−1}` (through the stance
//! angle at touchdown `n`), so the search covers `f_1 … f_{N−1}` =
//! `x_2[3] … x_N[3]`.

mod grid;
mod guide;
mod reach;

pub use reach::{REACH_HORIZON, Reachability};

use crate::cost::{FootholdCost, WalkingCost, WalkingCostSettings};
use crate::error::Error;
use crate::hybrid::HybridModel;
use crate::ilqr::{Settings as SolverSettings, Solver, Status};
use crate::models::compass_gait::{Controls, Section};
use crate::planner::WalkerDynamics;
use grid::{Grid, objective};
use guide::Guided;
use nalgebra::SMatrix;

/// Settings of the global foothold search. Defaults in `Default`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GlobalSearchSettings {
    /// Run the layer. Default true.
    pub enabled: bool,
    /// Trigger: a planned foothold of the incumbent on a terrain cost `c` of
    /// at least this [–]; a candidate must beat the incumbent by
    /// `w_terrain` times this in the search's `J`. Default 0.5.
    pub trigger_cost: f64,
    /// A costly foothold is blind to the gradient where the planner's local
    /// terrain model has a slope of at most this [1/m]. Default 5 (a
    /// default patch, height 3 and width 0.08 m, is blind within 1.1 cm of
    /// its top; at 3 cm off it the gradient alone moves the foot off).
    pub blind_slope: f64,
    /// Candidate plans kept (0 or 1 in this version). Default 1.
    pub max_starts: usize,
    /// iLQR iterations the layer may spend in one replan, the guide's and
    /// the full solve's together (≥ 2). Default 3.
    pub budget_iterations: usize,
    /// Grid spacing of the search [m]. Default 0.01.
    pub step_spacing: f64,
    /// Weight on `(L − L*)²` in the search [1/m²]. Default 10.
    pub w_nominal: f64,
    /// Safety margin taken off each end of the measured one-step reach [m].
    /// Default 0.02.
    pub reach_margin: f64,
    /// Weight of the guide term `½ w (p_n − f_n)²` [1/m²]. Default 1e4.
    pub guide_weight: f64,
    /// The guide's share of `budget_iterations` (at least 1, less than the
    /// budget); the full solve gets the rest. Default 2.
    pub guide_iterations: usize,
    /// How many standard deviations of the propagated sensor noise a winning
    /// candidate's viability margins must keep above the hard margins
    /// [–], in [0, 10]. Default 2; 0 turns the check off.
    pub noise_sigmas: f64,
}

impl Default for GlobalSearchSettings {
    fn default() -> Self {
        GlobalSearchSettings {
            enabled: true,
            trigger_cost: 0.5,
            blind_slope: 5.0,
            max_starts: 1,
            budget_iterations: 3,
            step_spacing: 0.01,
            w_nominal: 10.0,
            reach_margin: 0.02,
            guide_weight: 1e4,
            guide_iterations: 2,
            noise_sigmas: 2.0,
        }
    }
}

impl GlobalSearchSettings {
    /// Check every field against its documented range.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field, value: f64, reason| {
            Err(Error::InvalidParameter {
                field,
                value,
                reason,
            })
        };
        if !(self.trigger_cost.is_finite() && self.trigger_cost >= 0.0) {
            return bad("trigger_cost", self.trigger_cost, "must be finite and >= 0");
        }
        if self.max_starts > 1 {
            return bad("max_starts", self.max_starts as f64, "must be 0 or 1");
        }
        if !(2..=1000).contains(&self.budget_iterations) {
            return bad(
                "budget_iterations",
                self.budget_iterations as f64,
                "must be in 2..=1000 (a guide and a full iteration)",
            );
        }
        if !(self.step_spacing >= 1e-3 && self.step_spacing <= 0.1) {
            return bad(
                "step_spacing",
                self.step_spacing,
                "must be in [0.001, 0.1] m",
            );
        }
        if !(self.noise_sigmas.is_finite() && (0.0..=10.0).contains(&self.noise_sigmas)) {
            return bad("noise_sigmas", self.noise_sigmas, "must be in [0, 10]");
        }
        if !(self.reach_margin.is_finite() && (0.0..=0.2).contains(&self.reach_margin)) {
            return bad("reach_margin", self.reach_margin, "must be in [0, 0.2] m");
        }
        for (field, v) in [
            ("blind_slope", self.blind_slope),
            ("w_nominal", self.w_nominal),
            ("guide_weight", self.guide_weight),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, v, "must be finite and >= 0");
            }
        }
        if !(1..self.budget_iterations).contains(&self.guide_iterations) {
            return bad(
                "guide_iterations",
                self.guide_iterations as f64,
                "must be at least 1 and less than budget_iterations",
            );
        }
        Ok(())
    }
}

/// What the layer did in one replan.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct GlobalOutcome {
    /// The search ran (a new candidate, or new targets for one in flight).
    pub triggered: bool,
    /// A candidate was worked on (0 or 1).
    pub starts: usize,
    /// The candidate's plan replaced the incumbent.
    pub won: bool,
    /// iLQR iterations the layer spent in this replan (≤ the budget).
    pub iterations: usize,
}

/// The global layer's workspace: the reach table, the grid, the candidate's
/// two solvers. Set up once per controller.
#[derive(Clone, Debug)]
pub struct GlobalSearch {
    settings: GlobalSearchSettings,
    reach: Reachability,
    grid: Grid,
    /// `targets[n]`: the searched foothold for `x_n[3]` (NaN: free).
    targets: Vec<f64>,
    zeros: Vec<Controls>,
    guide: Solver<4, 6>,
    extra: Solver<4, 6>,
    /// `N = diag(sensor_std²)`, the measurement noise the candidate's
    /// margins are checked against.
    noise: SMatrix<f64, 4, 4>,
}

impl GlobalSearch {
    /// Measures the walker's reach on `dynamics` (from `x_ref`, the passive
    /// gait) and allocates every buffer for `horizon` steps; `sensor_std`
    /// is the std of each measured state component (the estimator's
    /// `sensor_std`).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        dynamics: &WalkerDynamics,
        x_ref: &Section,
        horizon: usize,
        solver: SolverSettings,
        cost: &WalkingCostSettings,
        settings: &GlobalSearchSettings,
        sensor_std: &[f64; 4],
    ) -> Result<GlobalSearch, Error> {
        settings.validate()?;
        if let Some(&v) = sensor_std.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(Error::InvalidParameter {
                field: "sensor_std",
                value: v,
                reason: "must be finite and >= 0",
            });
        }
        let std = Section::from(*sensor_std);
        let guide_settings = SolverSettings {
            max_iterations: settings.guide_iterations,
            ..solver
        };
        let full_settings = SolverSettings {
            max_iterations: settings.budget_iterations - settings.guide_iterations,
            ..solver
        };
        let reach = Reachability::measure_one_step(dynamics, x_ref, cost, solver)?;
        // Room for a model whose passive step is up to 1.5× the measured one.
        let grid = Grid::new(
            settings.step_spacing,
            horizon.saturating_sub(1),
            1.5 * reach.one_step.1,
        );
        Ok(GlobalSearch {
            settings: *settings,
            reach,
            grid,
            targets: vec![f64::NAN; horizon + 1],
            zeros: vec![Controls::zeros(); horizon],
            guide: Solver::new(horizon, guide_settings)?,
            extra: Solver::new(horizon, full_settings)?,
            noise: SMatrix::from_diagonal(&std.component_mul(&std)),
        })
    }

    /// The measured reach.
    pub fn reachability(&self) -> &Reachability {
        &self.reach
    }

    /// The footholds of the last search, `targets[n]` for `x_n[3]` (NaN
    /// where free).
    pub fn targets(&self) -> &[f64] {
        &self.targets
    }

    /// The search's `L*` and reach `[lo, hi]` on the planner's current model
    /// (walking cost `cost`, whose `x_ref` is that model's gait).
    fn step_and_reach<F: FootholdCost>(
        &self,
        dynamics: &WalkerDynamics,
        cost: &WalkingCost<F>,
    ) -> (f64, (f64, f64)) {
        let model = dynamics.walker().model();
        let step = model.step_length(&model.lift(&cost.quadratic.x_ref));
        let step = match step.is_finite() && step > 0.0 {
            true => step,
            false => self.reach.passive,
        };
        let scale = step / self.reach.passive;
        let m = self.settings.reach_margin;
        let lo = self.reach.one_step.0 * scale + m;
        let hi = (self.reach.one_step.1 * scale - m).max(lo);
        (step, (lo, hi))
    }

    /// Whether the candidate's plan keeps every viability margin
    /// `noise_sigmas` standard deviations of the propagated sensor noise
    /// above its hard margin (module docs, step 4).
    fn clears_noise(&self, dynamics: &WalkerDynamics) -> bool {
        let kappa = self.settings.noise_sigmas;
        if kappa == 0.0 {
            return true;
        }
        let (clearance, stance_speed) = dynamics.base_margins();
        let plan = self.extra.solution();
        let mut sigma = self.noise;
        for ((x, u), k) in plan.xs.iter().zip(&plan.us).zip(&plan.k_fb) {
            let Some((_, jac, margins)) = dynamics.linearize_with_margins(x, u) else {
                return false;
            };
            for (hard, margin) in [
                (clearance, margins.clearance),
                (stance_speed, margins.stance_speed),
            ] {
                if let Some(m) = margin {
                    let std = (m.m_x.transpose() * sigma * m.m_x)[(0, 0)].max(0.0).sqrt();
                    if m.value - hard < kappa * std {
                        return false;
                    }
                }
            }
            let a_cl = jac.a + jac.b * k;
            sigma = a_cl * sigma * a_cl.transpose() + self.noise;
        }
        true
    }

    /// Search from `f0` into `targets[2..]`; whether the optimum beats the
    /// incumbent's footholds `xs` (or the incumbent is infeasible).
    #[allow(clippy::too_many_arguments)]
    fn search<F: FootholdCost>(
        &mut self,
        f0: f64,
        xs: Option<&[Section]>,
        step: f64,
        reach: (f64, f64),
        cost: &WalkingCost<F>,
    ) -> bool {
        let (w_t, w_n) = (cost.settings.w_terrain, self.settings.w_nominal);
        self.targets.fill(f64::NAN);
        let best = self
            .grid
            .search(f0, reach, step, w_t, w_n, &mut self.targets[2..]);
        if !best.is_finite() {
            self.targets.fill(f64::NAN);
            return false;
        }
        let Some(xs) = xs else { return true };
        let view = &cost.terrain.foothold;
        let incumbent = objective(xs[1..].iter().map(|x| x[3]), view, w_t, w_n, step);
        incumbent - best >= w_t * self.settings.trigger_cost
    }

    /// Run the layer after the incumbent replan (status `status`, plan in
    /// `solver`) from `x0`; see the module docs. `track(x, l)` is a cheap
    /// step-length tracker (the footholds-first LQR): the control from `x`
    /// for a next step of `l` [m], which seeds the candidate. Returns what
    /// happened and the status of the plan now held.
    #[allow(clippy::too_many_arguments)]
    pub fn improve<F: FootholdCost>(
        &mut self,
        x0: &Section,
        solver: &mut Solver<4, 6>,
        status: Status,
        dynamics: &WalkerDynamics,
        cost: &WalkingCost<F>,
        track: &dyn Fn(&Section, f64) -> Controls,
    ) -> Result<(GlobalOutcome, Status), Error> {
        let mut outcome = GlobalOutcome::default();
        if !self.settings.enabled || self.settings.max_starts == 0 || self.targets.len() < 3 {
            return Ok((outcome, status));
        }
        let horizon = self.targets.len() - 1;
        let view = &cost.terrain.foothold;
        let infeasible = status == Status::InitialRolloutFailed;
        let xs = &solver.solution().xs;
        let trigger = self.settings.trigger_cost;
        let (mut high, mut blind) = (infeasible, infeasible);
        for x in &xs[2..=horizon] {
            if view.cost(x[3]) >= trigger {
                high = true;
                // Costly where the planner's local model has (almost) no
                // slope: the gradient cannot move it off.
                blind |= view.local(x[3]).slope.abs() <= self.settings.blind_slope;
            }
        }
        let model = dynamics.walker().model();
        let f0 = x0[3] + model.step_length(&model.lift(x0));
        let changed = self.grid.sample(f0, view);
        if !(blind || (high && changed)) {
            // Nothing costly ahead that the gradient cannot see, and no new
            // terrain under a costly plan.
            return Ok((outcome, status));
        }
        outcome.triggered = true;
        let (step, reach) = self.step_and_reach(dynamics, cost);
        let incumbent = (!infeasible).then_some(&xs[..]);
        if !self.search(f0, incumbent, step, reach, cost) {
            return Ok((outcome, status));
        }
        outcome.starts = 1;
        let guided = Guided {
            quadratic: &cost.quadratic,
            targets: &self.targets,
            weight: self.settings.guide_weight,
        };
        // Seeded by the tracker aimed at the searched footholds, rolled out
        // once through the model: `u_n` sets the step from `x_{n+1}[3]` to
        // `x_{n+2}[3]` (the passive step past the targets).
        let targets = &self.targets;
        let mut law = |n: usize, x: &Section| {
            let next = x[3] + model.step_length(&model.lift(x));
            let l = match targets.get(n + 2) {
                Some(&f) if f.is_finite() => f - next,
                _ => step,
            };
            track(x, l)
        };
        let mut g = self.guide.solve_from_law(x0, &mut law, dynamics, &guided)?;
        if g.status == Status::InitialRolloutFailed {
            // The tracker falls in the model: guide from the incumbent.
            let from = match infeasible {
                true => &self.zeros,
                false => &solver.solution().us,
            };
            g = self.guide.solve(x0, from, dynamics, &guided)?;
        }
        outcome.iterations += g.iterations;
        if g.status == Status::InitialRolloutFailed {
            return Ok((outcome, status));
        }
        let s = self
            .extra
            .solve_from_plan(x0, &self.guide, dynamics, cost)?;
        outcome.iterations += s.iterations;
        let s = s.status;
        let incumbent = match infeasible {
            true => f64::INFINITY,
            false => solver.solution().cost,
        };
        if s != Status::InitialRolloutFailed
            && self.extra.solution().cost < incumbent
            && self.clears_noise(dynamics)
        {
            // The controller's solver and the extra one trade plans and keep
            // their own iteration limits.
            let (mine, theirs) = (
                self.extra.settings().max_iterations,
                solver.settings().max_iterations,
            );
            std::mem::swap(solver, &mut self.extra);
            solver.set_max_iterations(theirs)?;
            self.extra.set_max_iterations(mine)?;
            outcome.won = true;
            return Ok((outcome, s));
        }
        Ok((outcome, status))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A band of constant cost 10 on [2.0, 2.6] m: no searched foothold in it, every step
    /// within the reach the search was given.
    #[test]
    fn the_search_steps_over_a_flat_band_within_the_reach() {
        struct Band;
        impl FootholdCost for Band {
            fn cost(&self, p: f64) -> f64 {
                if (2.0..=2.6).contains(&p) { 10.0 } else { 0.0 }
            }
            fn local(&self, p0: f64) -> crate::cost::LocalQuadratic {
                crate::cost::LocalQuadratic {
                    p0,
                    value: self.cost(p0),
                    slope: 0.0,
                    curvature: 0.0,
                }
            }
            // Searched without a spread.
            fn smoothed(&self, p0: f64, _sigma: f64) -> crate::cost::LocalQuadratic {
                self.local(p0)
            }
        }
        let walker = crate::gait::Walker::default_walker().unwrap();
        let dynamics =
            WalkerDynamics::new(&walker, &crate::planner::PlannerSettings::default()).unwrap();
        let settings = GlobalSearchSettings::default();
        let x_ref = walker.gait().section;
        let mut g = GlobalSearch::new(
            &dynamics,
            &x_ref,
            10,
            SolverSettings::default(),
            &WalkingCostSettings::default(),
            &settings,
            &crate::estimate::EstimatorSettings::default().sensor_std,
        )
        .unwrap();
        let cost = WalkingCost::new(x_ref, Band, WalkingCostSettings::default()).unwrap();
        let (step, reach) = g.step_and_reach(&dynamics, &cost);
        assert!(
            (step - g.reach.passive).abs() < 1e-12,
            "the model at set-up"
        );
        // A rebuilt model (shorter legs, as an estimate would give): L* is its
        // passive step, the reach scaled by the ratio of the passive steps.
        let short = walker
            .with_params(crate::models::compass_gait::Params {
                l: 0.95,
                ..*walker.model().params()
            })
            .unwrap();
        let short_dynamics =
            WalkerDynamics::new(&short, &crate::planner::PlannerSettings::default()).unwrap();
        let short_cost =
            WalkingCost::new(short.gait().section, Band, WalkingCostSettings::default()).unwrap();
        let (short_step, short_reach) = g.step_and_reach(&short_dynamics, &short_cost);
        assert!((short_step - short.gait().step_length).abs() < 1e-9);
        assert!(short_step < step);
        let scale = short_step / step;
        let m = settings.reach_margin;
        assert!((short_reach.1 - ((reach.1 + m) * scale - m)).abs() < 1e-12);
        assert!((short_reach.0 - ((reach.0 - m) * scale + m)).abs() < 1e-12);
        assert!(!g.grid.sample(0.5, &Band), "a first sample is no change");
        assert!(g.search(0.5, None, step, reach, &cost));
        let (lo, hi) = g.reach.one_step;
        let t = &g.targets;
        assert!(t[..2].iter().all(|v| v.is_nan()));
        let mut last = 0.5;
        for &f in &t[2..] {
            assert!(!(2.0..=2.6).contains(&f), "{t:?}");
            let l = f - last;
            assert!(
                l >= lo + settings.reach_margin - 1e-9 && l <= hi - settings.reach_margin + 1e-9,
                "{l} {t:?}"
            );
            last = f;
        }
        assert!(last > 2.6);
    }
}
