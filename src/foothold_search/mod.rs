//! The global layer of the unified planner (issue 11): footholds the
//! gradient cannot find.
//!
//! The unified iLQR moves footholds by the local slope of the terrain cost.
//! Inside a flat no-go band, on a plateau, or exactly on top of a patch that
//! slope is zero and the plan stays where it is. This layer adds **one more
//! start** beside the incumbent (shifted) plan:
//!
//! 1. **Trigger**: a planned foothold of the incumbent sits on a cost of at
//!    least `trigger_cost`, or the incumbent is infeasible.
//! 2. **Search** (discrete, over what the controller sees): a dynamic
//!    programme over footholds on a grid of spacing `step_spacing`, with step
//!    lengths inside the walker's one-step reach ([`Reachability`], measured
//!    on the planner's model), minimising
//!    `Σ_k w_terrain c(f_k) + w_nominal (L_k − L*)²`.
//! 3. **Guess through the model**: an iLQR solve with all six controls on the
//!    walking cost's quadratic part plus `½ guide_weight (p_n − f_n)²`, which
//!    pulls the planned footholds onto the searched ones (no terrain slope is
//!    needed to get there).
//! 4. **Full unified solve** on the true cost from that guess, in a second,
//!    preallocated solver. The plan with the lower true cost among the
//!    feasible ones wins; the winner is left in the controller's solver.
//!
//! Symbols: `f_k` searched footholds [m] (`f_0 = x_1[3]`, fixed by the step
//! being taken), `L_k = f_k − f_{k−1}` step lengths [m], `L*` the passive
//! step [m], `p_n = x_n[3]` planned footholds [m], `c` the terrain cost [–].
//! The plan's foothold `x_{n+1}[3]` is set by `u_{n−1}` (through the stance
//! angle at touchdown `n`), so the search covers `f_1 … f_{N−1}`.
//!
//! The budget is counted in iterations, not wall time, so a replan stays
//! deterministic: at most `guide_iterations` + the solver's
//! `max_iterations` extra iterations per triggered replan. Everything is
//! allocated in [`GlobalSearch::new`]; [`GlobalSearch::improve`] does not
//! allocate (`tests/no_alloc.rs`).

mod reach;

pub use reach::{REACH_HORIZON, Reachability};

use crate::cost::{
    Cost, FinalExpansion, FootholdCost, QuadraticCost, StageExpansion, WalkingCost,
    WalkingCostSettings,
};
use crate::error::Error;
use crate::hybrid::HybridModel;
use crate::ilqr::{Settings as SolverSettings, Solver, Status};
use crate::models::compass_gait::{Controls, Section};
use crate::planner::WalkerDynamics;
use nalgebra::SVector;

/// Settings of the global foothold search. Defaults in `Default`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GlobalSearchSettings {
    /// Run the layer. Default true.
    pub enabled: bool,
    /// Trigger: a planned foothold of the incumbent on a terrain cost `c` of
    /// at least this [–]. Default 0.5.
    pub trigger_cost: f64,
    /// Extra starts per replan (0 or 1 in this version). Default 1.
    pub max_starts: usize,
    /// Grid spacing of the search [m]. Default 0.01.
    pub step_spacing: f64,
    /// Weight on `(L − L*)²` in the search [1/m²]. Default 10.
    pub w_nominal: f64,
    /// Safety margin taken off each end of the measured one-step reach [m].
    /// Default 0.02.
    pub reach_margin: f64,
    /// Weight of the guide term `½ w (p_n − f_n)²` [1/m²]. Default 1e4.
    pub guide_weight: f64,
    /// iLQR iterations of the guide solve. Default 10.
    pub guide_iterations: usize,
}

impl Default for GlobalSearchSettings {
    fn default() -> Self {
        GlobalSearchSettings {
            enabled: true,
            trigger_cost: 0.5,
            max_starts: 1,
            step_spacing: 0.01,
            w_nominal: 10.0,
            reach_margin: 0.02,
            guide_weight: 1e4,
            guide_iterations: 10,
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
        if !(self.step_spacing >= 1e-3 && self.step_spacing <= 0.1) {
            return bad(
                "step_spacing",
                self.step_spacing,
                "must be in [0.001, 0.1] m",
            );
        }
        if !(self.reach_margin.is_finite() && (0.0..=0.2).contains(&self.reach_margin)) {
            return bad("reach_margin", self.reach_margin, "must be in [0, 0.2] m");
        }
        for (field, v) in [
            ("w_nominal", self.w_nominal),
            ("guide_weight", self.guide_weight),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, v, "must be finite and >= 0");
            }
        }
        if !(1..=1000).contains(&self.guide_iterations) {
            return bad(
                "guide_iterations",
                self.guide_iterations as f64,
                "must be in 1..=1000",
            );
        }
        Ok(())
    }
}

/// What the layer did in one replan.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct GlobalOutcome {
    /// The layer was triggered.
    pub triggered: bool,
    /// Extra full solves run.
    pub starts: usize,
    /// The extra start's plan replaced the incumbent.
    pub won: bool,
}

/// The walking cost's quadratic part plus `½ w (x_n[3] − f_n)²` on the
/// stages with a target (`targets[n]` finite).
struct Guided<'a> {
    quadratic: &'a QuadraticCost<4, 6>,
    targets: &'a [f64],
    weight: f64,
}

impl Guided<'_> {
    fn term(&self, n: usize, x: &Section) -> (f64, f64) {
        match self.targets.get(n) {
            Some(&f) if f.is_finite() => {
                let d = x[3] - f;
                (0.5 * self.weight * d * d, self.weight * d)
            }
            _ => (0.0, 0.0),
        }
    }
}

impl Cost<4, 6> for Guided<'_> {
    fn stage_cost(&self, n: usize, x: &Section, u: &SVector<f64, 6>) -> f64 {
        self.quadratic.stage_cost(n, x, u) + self.term(n, x).0
    }
    fn stage_expansion(&self, n: usize, x: &Section, u: &SVector<f64, 6>) -> StageExpansion<4, 6> {
        let mut e = self.quadratic.stage_expansion(n, x, u);
        if self.targets.get(n).is_some_and(|f| f.is_finite()) {
            let (v, g) = self.term(n, x);
            e.l += v;
            e.l_x[3] += g;
            e.l_xx[(3, 3)] += self.weight;
        }
        e
    }
    fn final_cost(&self, x: &Section) -> f64 {
        self.quadratic.final_cost(x) + self.term(self.targets.len() - 1, x).0
    }
    fn final_expansion(&self, x: &Section) -> FinalExpansion<4> {
        let mut e = self.quadratic.final_expansion(x);
        let n = self.targets.len() - 1;
        if self.targets[n].is_finite() {
            let (v, g) = self.term(n, x);
            e.phi += v;
            e.phi_x[3] += g;
            e.phi_xx[(3, 3)] += self.weight;
        }
        e
    }
}

/// The global layer's workspace: the reach table, the search's tables, the
/// guide and the extra solver. Set up once per controller.
#[derive(Clone, Debug)]
pub struct GlobalSearch {
    settings: GlobalSearchSettings,
    reach: Reachability,
    step_passive: f64,
    /// `targets[n]`: the searched foothold for `x_n[3]` (NaN: free).
    targets: Vec<f64>,
    /// DP tables `value[k * np + p]`, `back[k * np + p]` (previous grid index).
    value: Vec<f64>,
    back: Vec<u32>,
    np: usize,
    zeros: Vec<Controls>,
    guide: Solver<4, 6>,
    extra: Solver<4, 6>,
}

impl GlobalSearch {
    /// Measures the walker's reach on `dynamics` (from `x_ref`, the passive
    /// gait) and allocates every buffer for `horizon` steps.
    pub fn new(
        dynamics: &WalkerDynamics,
        x_ref: &Section,
        horizon: usize,
        solver: SolverSettings,
        cost: &WalkingCostSettings,
        settings: &GlobalSearchSettings,
    ) -> Result<GlobalSearch, Error> {
        settings.validate()?;
        let guide_settings = SolverSettings {
            max_iterations: settings.guide_iterations,
            ..solver
        };
        let reach = Reachability::measure_one_step(dynamics, x_ref, cost, solver)?;
        let guide = Solver::new(horizon, guide_settings)?;
        let step_passive = reach.passive;
        let m_max = ((reach.one_step.1 / settings.step_spacing).ceil() as usize).max(1);
        let np = horizon.saturating_sub(1) * m_max + 1;
        Ok(GlobalSearch {
            settings: *settings,
            reach,
            step_passive,
            targets: vec![f64::NAN; horizon + 1],
            value: vec![f64::INFINITY; horizon.max(1) * np],
            back: vec![u32::MAX; horizon.max(1) * np],
            np,
            zeros: vec![Controls::zeros(); horizon],
            guide,
            extra: Solver::new(horizon, solver)?,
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

    /// Whether the incumbent plan in `solver` (with `status`) asks for the
    /// layer on `cost`'s terrain.
    fn triggered<F: FootholdCost>(
        &self,
        solver: &Solver<4, 6>,
        status: Status,
        cost: &WalkingCost<F>,
    ) -> bool {
        status == Status::InitialRolloutFailed
            || solver.solution().xs[2..]
                .iter()
                .any(|x| cost.terrain.foothold.cost(x[3]) >= self.settings.trigger_cost)
    }

    /// The dynamic programme from `f0` (the foothold of the step being
    /// taken) on `view`: fills `targets[2..=N]`. Returns its cost.
    fn search<F: FootholdCost>(&mut self, f0: f64, view: &F, w_terrain: f64) -> f64 {
        let s = &self.settings;
        let d = s.step_spacing;
        let n_steps = self.targets.len().saturating_sub(2);
        self.targets.fill(f64::NAN);
        if n_steps == 0 {
            return 0.0;
        }
        let lo = self.reach.one_step.0 + s.reach_margin;
        let hi = (self.reach.one_step.1 - s.reach_margin).max(lo);
        let m_min = ((lo / d).ceil() as usize).max(1);
        let m_max = ((hi / d).floor() as usize).max(m_min);
        let np = self.np.min(n_steps * m_max + 1);
        let stage = |p: usize, m: usize| {
            let l = m as f64 * d;
            w_terrain * view.cost(f0 + p as f64 * d) + s.w_nominal * (l - self.step_passive).powi(2)
        };
        let stride = self.np;
        self.value[..n_steps * stride].fill(f64::INFINITY);
        self.back[..n_steps * stride].fill(u32::MAX);
        for m in m_min..=m_max.min(np - 1) {
            self.value[m] = stage(m, m);
            self.back[m] = 0;
        }
        for k in 1..n_steps {
            let (done, rest) = self.value.split_at_mut(k * stride);
            let prev = &done[(k - 1) * stride..];
            let cur = &mut rest[..stride];
            let back = &mut self.back[k * stride..(k + 1) * stride];
            for p2 in m_min..np {
                let mut best = (f64::INFINITY, u32::MAX);
                for m in m_min..=m_max.min(p2) {
                    let v = prev[p2 - m];
                    if v < best.0 {
                        best = (v, (p2 - m) as u32);
                    }
                }
                if best.0.is_finite() {
                    cur[p2] = best.0 + stage(p2, p2 - best.1 as usize);
                    back[p2] = best.1;
                }
            }
        }
        let last = &self.value[(n_steps - 1) * stride..(n_steps - 1) * stride + np];
        let mut p = (0..np)
            .min_by(|&a, &b| last[a].total_cmp(&last[b]))
            .unwrap_or(0);
        let total = last[p];
        if !total.is_finite() {
            // Nothing reachable on the grid (or a non-finite cost): no targets.
            return total;
        }
        for k in (0..n_steps).rev() {
            self.targets[k + 2] = f0 + p as f64 * d;
            p = self.back[k * stride + p] as usize;
        }
        total
    }

    /// Run the layer after the incumbent replan (status `status`, plan in
    /// `solver`) from `x0`: if triggered, search, guide, solve in the extra
    /// solver and swap it in when it is feasible and cheaper on the true
    /// cost. Returns what happened and the status of the plan now held.
    pub fn improve<F: FootholdCost>(
        &mut self,
        x0: &Section,
        solver: &mut Solver<4, 6>,
        status: Status,
        dynamics: &WalkerDynamics,
        cost: &WalkingCost<F>,
    ) -> Result<(GlobalOutcome, Status), Error> {
        let mut outcome = GlobalOutcome::default();
        if !self.settings.enabled
            || self.settings.max_starts == 0
            || self.targets.len() < 3
            || !self.triggered(solver, status, cost)
        {
            return Ok((outcome, status));
        }
        outcome.triggered = true;
        let model = dynamics.walker().model();
        let f0 = x0[3] + model.step_length(&model.lift(x0));
        if !self
            .search(f0, &cost.terrain.foothold, cost.settings.w_terrain)
            .is_finite()
        {
            return Ok((outcome, status));
        }
        let guided = Guided {
            quadratic: &cost.quadratic,
            targets: &self.targets,
            weight: self.settings.guide_weight,
        };
        // The guide starts from the incumbent's controls when it has a plan.
        let guess = if status == Status::InitialRolloutFailed {
            &self.zeros
        } else {
            &solver.solution().us
        };
        let g = self.guide.solve(x0, guess, dynamics, &guided)?.status;
        if g == Status::InitialRolloutFailed {
            return Ok((outcome, status));
        }
        outcome.starts = 1;
        let s = self
            .extra
            .solve(x0, &self.guide.solution().us, dynamics, cost)?
            .status;
        let incumbent = if status == Status::InitialRolloutFailed {
            f64::INFINITY
        } else {
            solver.solution().cost
        };
        if s != Status::InitialRolloutFailed && self.extra.solution().cost < incumbent {
            std::mem::swap(solver, &mut self.extra);
            outcome.won = true;
            return Ok((outcome, s));
        }
        Ok((outcome, status))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The guide term's analytic expansion against central differences of its value.
    #[test]
    fn guide_expansion_matches_finite_differences() {
        let quadratic = QuadraticCost {
            x_ref: Section::new(0.3, 1.5, 1.8, 0.0),
            q: nalgebra::SMatrix::from_diagonal(&SVector::from([10.0, 1.0, 1.0, 0.0])),
            r: nalgebra::SMatrix::identity(),
            q_final: nalgebra::SMatrix::identity() * 100.0,
        };
        let targets = [f64::NAN, f64::NAN, 1.1, 1.6];
        let g = Guided {
            quadratic: &quadratic,
            targets: &targets,
            weight: 1e4,
        };
        let x = Section::new(0.31, 1.4, 1.9, 1.05);
        let u = Controls::from([0.1, 0.2, 1.0, -1.0, 0.5, 0.1]);
        let h = 1e-5;
        let dx = |f: &dyn Fn(&Section) -> f64, x: &Section| {
            let (mut a, mut b) = (*x, *x);
            a[3] += h;
            b[3] -= h;
            (f(&a) - f(&b)) / (2.0 * h)
        };
        for n in [1, 2] {
            let e = g.stage_expansion(n, &x, &u);
            let value = |x: &Section| g.stage_cost(n, x, &u);
            let slope = |x: &Section| g.stage_expansion(n, x, &u).l_x[3];
            assert!((e.l - value(&x)).abs() < 1e-12);
            assert!((e.l_x[3] - dx(&value, &x)).abs() < 1e-4 * (1.0 + e.l_x[3].abs()));
            assert!((e.l_xx[(3, 3)] - dx(&slope, &x)).abs() < 1e-4 * (1.0 + e.l_xx[(3, 3)]));
        }
        let e = g.final_expansion(&x);
        let value = |x: &Section| g.final_cost(x);
        let slope = |x: &Section| g.final_expansion(x).phi_x[3];
        assert!((e.phi - value(&x)).abs() < 1e-12);
        assert!((e.phi_x[3] - dx(&value, &x)).abs() < 1e-4 * (1.0 + e.phi_x[3].abs()));
        assert!((e.phi_xx[(3, 3)] - dx(&slope, &x)).abs() < 1e-4 * (1.0 + e.phi_xx[(3, 3)]));
    }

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
        }
        let walker = crate::gait::Walker::default_walker().unwrap();
        let dynamics =
            WalkerDynamics::new(&walker, &crate::planner::PlannerSettings::default()).unwrap();
        let settings = GlobalSearchSettings::default();
        let mut g = GlobalSearch::new(
            &dynamics,
            &walker.gait().section,
            10,
            SolverSettings::default(),
            &WalkingCostSettings::default(),
            &settings,
        )
        .unwrap();
        let total = g.search(0.5, &Band, 1.0);
        assert!(total.is_finite() && total < 10.0, "{total}");
        let (lo, hi) = g.reach.one_step;
        let t = &g.targets;
        assert!(t[..2].iter().all(|v| v.is_nan()));
        let mut last = 0.5;
        for &f in &t[2..] {
            assert!(!(2.0..=2.6).contains(&f), "{t:?}");
            let l = f - last;
            assert!(
                l >= lo + settings.reach_margin - 1e-9 && l <= hi - settings.reach_margin + 1e-9
            );
            last = f;
        }
        assert!(last > 2.6);
    }
}
