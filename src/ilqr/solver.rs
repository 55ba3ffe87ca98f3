//! The iLQR solver and its workspace. Symbols as in the module docs of [`crate::ilqr`].

use std::time::Instant;

use nalgebra::{SMatrix, SVector};

use super::box_qp::solve_box_qp;
use super::{Dynamics, Iteration, MAX_HORIZON, Settings, SetupError, Solution, Status, Tail};
use crate::cost::{Cost, FinalExpansion, StageExpansion};

/// A feedback law `u_n = law(n, x_n)` for a first rollout.
type Law<'a, const NX: usize, const NU: usize> =
    &'a mut dyn FnMut(usize, &SVector<f64, NX>) -> SVector<f64, NU>;

/// The backward pass met an indefinite (or non-finite) `q_uu + μI`.
struct NotPositiveDefinite;

/// An iLQR solver for a fixed horizon `N`, holding every buffer a solve needs: once created,
/// [`solve`](Self::solve) and [`solve_warm`](Self::solve_warm) do not allocate.
#[derive(Clone, Debug)]
pub struct Solver<const NX: usize, const NU: usize> {
    settings: Settings,
    horizon: usize,
    /// The nominal trajectory lives in the solution (`xs`, `us`, `k_fb`).
    solution: Solution<NX, NU>,
    xs_new: Vec<SVector<f64, NX>>,
    us_new: Vec<SVector<f64, NU>>,
    /// The cost the dynamics carries on each stage of the nominal
    /// ([`Dynamics::step_with_cost`]), and of the line search's candidate:
    /// what [`solve_from_plan`](Self::solve_from_plan) needs to take over a
    /// nominal without rolling it out again.
    carried: Vec<f64>,
    carried_new: Vec<f64>,
    /// The solution's `xs` are the rollout of its `us` from `xs[0]` (false before any solve,
    /// after a failed first rollout and after a shift).
    rolled_out: bool,
    a: Vec<SMatrix<f64, NX, NX>>,
    b: Vec<SMatrix<f64, NX, NU>>,
    stage: Vec<StageExpansion<NX, NU>>,
    fin: FinalExpansion<NX>,
    k_ff: Vec<SVector<f64, NU>>,
    u_lower: SVector<f64, NU>,
    u_upper: SVector<f64, NU>,
    mu: f64,
    delta: f64,
    dv1: f64,
    dv2: f64,
}

impl<const NX: usize, const NU: usize> Solver<NX, NU> {
    /// Allocates the workspace for `horizon` steps. Errors on a horizon of 0 or above
    /// [`MAX_HORIZON`], and on invalid settings. The held plan starts at `u = 0`.
    pub fn new(horizon: usize, settings: Settings) -> Result<Self, SetupError> {
        if horizon == 0 {
            return Err(SetupError::HorizonZero);
        }
        if horizon > MAX_HORIZON {
            return Err(SetupError::HorizonTooLong {
                horizon,
                max: MAX_HORIZON,
            });
        }
        settings.validate()?;
        let n = horizon;
        Ok(Self {
            settings,
            horizon,
            solution: Solution {
                status: Status::MaxIterations,
                xs: vec![SVector::zeros(); n + 1],
                us: vec![SVector::zeros(); n],
                k_fb: vec![SMatrix::zeros(); n],
                cost: f64::NAN,
                terrain_cost: f64::NAN,
                history: Vec::with_capacity(settings.max_iterations),
                iterations: 0,
            },
            xs_new: vec![SVector::zeros(); n + 1],
            us_new: vec![SVector::zeros(); n],
            carried: vec![0.0; n],
            carried_new: vec![0.0; n],
            rolled_out: false,
            a: vec![SMatrix::zeros(); n],
            b: vec![SMatrix::zeros(); n],
            stage: vec![StageExpansion::zero(); n],
            fin: FinalExpansion::zero(),
            k_ff: vec![SVector::zeros(); n],
            u_lower: SVector::zeros(),
            u_upper: SVector::zeros(),
            mu: settings.mu_init,
            delta: 1.0,
            dv1: 0.0,
            dv2: 0.0,
        })
    }

    /// The horizon `N`.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Change the iteration limit of the next solves (e.g. an iteration
    /// budget that differs between uses of one solver). Allocates nothing:
    /// the history keeps at most as many iterations as the limit at
    /// construction.
    pub fn set_max_iterations(&mut self, max_iterations: usize) -> Result<(), SetupError> {
        Settings {
            max_iterations,
            ..self.settings
        }
        .validate()?;
        self.settings.max_iterations = max_iterations;
        Ok(())
    }

    /// The last solution (or the held plan before any solve).
    pub fn solution(&self) -> &Solution<NX, NU> {
        &self.solution
    }

    /// Warm start for MPC: drop `u_0` (and `x_0`, `K_0`), move the rest one step earlier and fill
    /// the last stage per `tail`. The next [`solve_warm`](Self::solve_warm) starts from this plan.
    pub fn shift(&mut self, tail: Tail) {
        self.rolled_out = false;
        let s = &mut self.solution;
        let last_u = s.us[self.horizon - 1];
        let last_k = s.k_fb[self.horizon - 1];
        s.us.rotate_left(1);
        s.k_fb.rotate_left(1);
        s.xs.rotate_left(1);
        let (u, k) = match tail {
            Tail::RepeatLast => (last_u, last_k),
            Tail::Zero => (SVector::zeros(), SMatrix::zeros()),
        };
        s.us[self.horizon - 1] = u;
        s.k_fb[self.horizon - 1] = k;
        s.xs[self.horizon] = s.xs[self.horizon - 1];
    }

    /// Solves from `x0` with the initial control guess `us_init` (length `N`; clamped to the
    /// bounds). See [`solve_warm`](Self::solve_warm).
    pub fn solve<D: Dynamics<NX, NU>, C: Cost<NX, NU>>(
        &mut self,
        x0: &SVector<f64, NX>,
        us_init: &[SVector<f64, NU>],
        dynamics: &D,
        cost: &C,
    ) -> Result<&Solution<NX, NU>, SetupError> {
        if us_init.len() != self.horizon {
            return Err(SetupError::GuessLength {
                expected: self.horizon,
                found: us_init.len(),
            });
        }
        for (stage, u) in us_init.iter().enumerate() {
            if let Some((index, &value)) = u.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(SetupError::NonFiniteGuess {
                    stage,
                    index,
                    value,
                });
            }
        }
        self.solution.us.copy_from_slice(us_init);
        self.solve_warm(x0, dynamics, cost)
    }

    /// Solves from `x0` starting from the plan the solver holds (the previous solution, usually
    /// [`shift`](Self::shift)ed). Returns `Err` only for an invalid setup; a plan that does not
    /// converge is reported in [`Solution::status`]. Deterministic: the same inputs give the same
    /// bits whatever the solver solved before (only `Iteration::time_s` varies).
    pub fn solve_warm<D: Dynamics<NX, NU>, C: Cost<NX, NU>>(
        &mut self,
        x0: &SVector<f64, NX>,
        dynamics: &D,
        cost: &C,
    ) -> Result<&Solution<NX, NU>, SetupError> {
        let start = Instant::now();
        self.set_up(x0, dynamics)?;
        let rolled_out = self.initial_rollout(x0, None, dynamics, cost);
        self.iterate(start, rolled_out, x0, dynamics, cost)
    }

    /// Solves from `x0` with the initial controls chosen along the first rollout by the
    /// feedback law `law(n, x_n)` (clamped to the bounds; a non-finite control fails the
    /// rollout): a closed-loop guess such as a tracker, rolled out once. See
    /// [`solve_warm`](Self::solve_warm).
    pub fn solve_from_law<D: Dynamics<NX, NU>, C: Cost<NX, NU>>(
        &mut self,
        x0: &SVector<f64, NX>,
        law: Law<'_, NX, NU>,
        dynamics: &D,
        cost: &C,
    ) -> Result<&Solution<NX, NU>, SetupError> {
        let start = Instant::now();
        self.set_up(x0, dynamics)?;
        let rolled_out = self.initial_rollout(x0, Some(law), dynamics, cost);
        self.iterate(start, rolled_out, x0, dynamics, cost)
    }

    /// Solves from the plan `from` holds (another solver of the same horizon, whose last solve
    /// ran from this `x0` through this `dynamics`), on this solver's `cost`: the nominal is
    /// taken over and only its cost re-summed — the same bits as rolling its controls out
    /// again, without the rollout. From another `x0`, after a failed solve or a shift, its
    /// controls are rolled out. `Err` for another horizon.
    pub fn solve_from_plan<D: Dynamics<NX, NU>, C: Cost<NX, NU>>(
        &mut self,
        x0: &SVector<f64, NX>,
        from: &Solver<NX, NU>,
        dynamics: &D,
        cost: &C,
    ) -> Result<&Solution<NX, NU>, SetupError> {
        if from.horizon != self.horizon {
            return Err(SetupError::GuessLength {
                expected: self.horizon,
                found: from.horizon,
            });
        }
        let start = Instant::now();
        self.set_up(x0, dynamics)?;
        let held = &from.solution;
        let rolled_out = match from.rolled_out && held.xs[0] == *x0 {
            true => {
                self.solution.xs.copy_from_slice(&held.xs);
                self.solution.us.copy_from_slice(&held.us);
                self.carried.copy_from_slice(&from.carried);
                self.sum_nominal_cost(dynamics, cost)
            }
            false => {
                self.solution.us.copy_from_slice(&held.us);
                self.initial_rollout(x0, None, dynamics, cost)
            }
        };
        self.iterate(start, rolled_out, x0, dynamics, cost)
    }

    /// The iterations after the first rollout (`rolled_out`: it succeeded).
    fn iterate<D: Dynamics<NX, NU>, C: Cost<NX, NU>>(
        &mut self,
        start: Instant,
        rolled_out: bool,
        x0: &SVector<f64, NX>,
        dynamics: &D,
        cost: &C,
    ) -> Result<&Solution<NX, NU>, SetupError> {
        self.rolled_out = rolled_out;
        if !rolled_out {
            self.solution.status = Status::InitialRolloutFailed;
            return Ok(&self.solution);
        }

        let mut status = Status::MaxIterations;
        let mut expanded = false;
        for iteration in 0..self.settings.max_iterations {
            self.solution.iterations = iteration + 1;

            if !expanded && !self.expand(dynamics, cost) {
                status = Status::LinearizationFailed;
                break;
            }
            expanded = true;

            while self.backward_pass().is_err() {
                if !self.increase_mu() {
                    status = Status::BackwardPassFailed;
                    break;
                }
            }
            if status == Status::BackwardPassFailed {
                break;
            }
            let mu = self.mu;

            if self.small_gradient_or_expected_reduction() {
                self.record(start, 0.0, mu, -(self.dv1 + self.dv2));
                status = Status::Converged;
                break;
            }

            match self.line_search(x0, dynamics, cost) {
                Some((alpha, cost_new)) => {
                    let reduction = self.solution.cost - cost_new;
                    std::mem::swap(&mut self.solution.xs, &mut self.xs_new);
                    std::mem::swap(&mut self.solution.us, &mut self.us_new);
                    std::mem::swap(&mut self.carried, &mut self.carried_new);
                    let cost_old = self.solution.cost;
                    self.solution.cost = cost_new;
                    self.solution.terrain_cost = self.terrain_cost(cost);
                    self.decrease_mu();
                    expanded = false;
                    self.record(
                        start,
                        alpha,
                        mu,
                        -(alpha * self.dv1 + alpha * alpha * self.dv2),
                    );
                    if reduction < self.settings.cost_tolerance * (1.0 + cost_old.abs()) {
                        status = Status::Converged;
                        break;
                    }
                }
                None => {
                    // Same nominal: keep the expansion, damp more and retry.
                    self.record(start, 0.0, mu, -(self.dv1 + self.dv2));
                    if !self.increase_mu() {
                        status = Status::LineSearchFailed;
                        break;
                    }
                }
            }
        }
        self.solution.status = status;
        Ok(&self.solution)
    }

    /// Validates `x0` and the bounds, and resets the per-solve state (so a reused solver gives
    /// the same bits as a fresh one).
    fn set_up<D: Dynamics<NX, NU>>(
        &mut self,
        x0: &SVector<f64, NX>,
        dynamics: &D,
    ) -> Result<(), SetupError> {
        if let Some((index, &value)) = x0.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(SetupError::NonFiniteInitialState { index, value });
        }
        let (lower, upper) = dynamics.control_bounds();
        for i in 0..NU {
            let (l, u) = (lower[i], upper[i]);
            if l.is_nan() || u.is_nan() || l > u || l == f64::INFINITY || u == f64::NEG_INFINITY {
                return Err(SetupError::InvalidBounds {
                    index: i,
                    lower: l,
                    upper: u,
                });
            }
        }
        self.u_lower = lower;
        self.u_upper = upper;
        self.mu = self.settings.mu_init;
        self.delta = 1.0;
        self.dv1 = 0.0;
        self.dv2 = 0.0;
        self.k_ff.fill(SVector::zeros());
        self.solution.k_fb.fill(SMatrix::zeros());
        self.solution.history.clear();
        self.solution.iterations = 0;
        self.solution.cost = f64::NAN;
        self.solution.terrain_cost = f64::NAN;
        Ok(())
    }

    /// Rolls out the (clamped) held controls from `x0`, or the controls of `law` when given;
    /// false if it falls or the cost is not finite.
    fn initial_rollout<D: Dynamics<NX, NU>, C: Cost<NX, NU>>(
        &mut self,
        x0: &SVector<f64, NX>,
        mut law: Option<Law<'_, NX, NU>>,
        dynamics: &D,
        cost: &C,
    ) -> bool {
        let s = &mut self.solution;
        s.xs[0] = *x0;
        for n in 0..self.horizon {
            if let Some(law) = law.as_mut() {
                s.us[n] = law(n, &s.xs[n]);
                if !is_finite(&s.us[n]) {
                    return false;
                }
            }
            let u = clamp(&s.us[n], &self.u_lower, &self.u_upper);
            s.us[n] = u;
            match dynamics.step_with_cost(&s.xs[n], &u) {
                Some((x, l)) if is_finite(&x) => {
                    s.xs[n + 1] = x;
                    self.carried[n] = l;
                }
                _ => return false,
            }
        }
        self.sum_nominal_cost(dynamics, cost)
    }

    /// The true cost of the nominal (its carried costs already in `carried`), summed in the
    /// rollout's order; false if it is not finite or the last state is not viable.
    fn sum_nominal_cost<D: Dynamics<NX, NU>, C: Cost<NX, NU>>(
        &mut self,
        dynamics: &D,
        cost: &C,
    ) -> bool {
        let s = &mut self.solution;
        let mut j = 0.0;
        for n in 0..self.horizon {
            j += cost.stage_cost(n, &s.xs[n], &s.us[n]);
            j += self.carried[n];
        }
        j += cost.final_cost(&s.xs[self.horizon]);
        if !j.is_finite() || !dynamics.terminal_viable(&s.xs[self.horizon]) {
            return false;
        }
        s.cost = j;
        self.solution.terrain_cost = self.terrain_cost(cost);
        true
    }

    /// Linearises the map and quadratises the cost along the nominal; false if a linearisation
    /// fails.
    fn expand<D: Dynamics<NX, NU>, C: Cost<NX, NU>>(&mut self, dynamics: &D, cost: &C) -> bool {
        let s = &self.solution;
        for n in 0..self.horizon {
            // The nominal state x_{n+1} is the rollout's; only the Jacobians are used.
            let Some((_, a, b, carried)) = dynamics.linearize_with_cost(&s.xs[n], &s.us[n]) else {
                return false;
            };
            self.a[n] = a;
            self.b[n] = b;
            self.stage[n] = cost.stage_expansion(n, &s.xs[n], &s.us[n]) + carried;
        }
        self.fin = cost.final_expansion(&s.xs[self.horizon]);
        true
    }

    /// Backward pass with control bounds (Tassa, Mansard & Todorov 2014): at each stage the
    /// feed-forward `k_ff` solves the box QP on `q_uu + μI`, the feedback `k_fb` is the
    /// unconstrained gain restricted to the free controls. The value update uses the
    /// unregularised `q` terms (Tassa, Erez & Todorov 2012, eq. 11).
    fn backward_pass(&mut self) -> Result<(), NotPositiveDefinite> {
        let mut v_x = self.fin.phi_x;
        let mut v_xx = sym(&self.fin.phi_xx);
        let (mut dv1, mut dv2) = (0.0, 0.0);
        for n in (0..self.horizon).rev() {
            let (a, b, l) = (&self.a[n], &self.b[n], &self.stage[n]);
            let q_x = l.l_x + a.transpose() * v_x;
            let q_u = l.l_u + b.transpose() * v_x;
            let q_xx = l.l_xx + a.transpose() * v_xx * a;
            let q_uu = sym(&(l.l_uu + b.transpose() * v_xx * b));
            let q_ux = l.l_ux + b.transpose() * v_xx * a;

            // Control regularisation: the walker has NU = 6 > NX = 4, so Bᵀ(μI)B (state
            // regularisation) is singular and cannot by itself make q_uu definite.
            let q_uu_reg = q_uu + SMatrix::<f64, NU, NU>::identity() * self.mu;
            let u = &self.solution.us[n];
            let lower = self.u_lower - u;
            let upper = self.u_upper - u;
            let qp = solve_box_qp(
                &q_uu_reg,
                &q_u,
                &lower,
                &upper,
                &self.k_ff[n],
                &self.settings.box_qp,
            )
            .map_err(|_| NotPositiveDefinite)?;
            let k_ff = qp.x;
            let k_fb = -qp.solve_free(&q_ux);
            if !is_finite(&k_ff) || k_fb.iter().any(|v| !v.is_finite()) {
                return Err(NotPositiveDefinite);
            }

            v_x = q_x
                + k_fb.transpose() * (q_uu * k_ff)
                + k_fb.transpose() * q_u
                + q_ux.transpose() * k_ff;
            v_xx = sym(&(q_xx
                + k_fb.transpose() * q_uu * k_fb
                + k_fb.transpose() * q_ux
                + q_ux.transpose() * k_fb));
            dv1 += k_ff.dot(&q_u);
            dv2 += 0.5 * k_ff.dot(&(q_uu * k_ff));
            self.k_ff[n] = k_ff;
            self.solution.k_fb[n] = k_fb;
        }
        self.dv1 = dv1;
        self.dv2 = dv2;
        Ok(())
    }

    /// Gradient test (Tassa's `g_norm`) or expected-reduction test, trusted only at small μ.
    fn small_gradient_or_expected_reduction(&self) -> bool {
        if self.mu > self.settings.convergence_mu_max {
            return false;
        }
        let g_norm = self
            .k_ff
            .iter()
            .zip(&self.solution.us)
            .map(|(k, u)| k.zip_fold(u, 0.0_f64, |m, k, u| m.max(k.abs() / (u.abs() + 1.0))))
            .sum::<f64>()
            / self.horizon as f64;
        let expected = -(self.dv1 + self.dv2);
        g_norm < self.settings.gradient_tolerance
            || expected
                < self.settings.expected_reduction_tolerance * (1.0 + self.solution.cost.abs())
    }

    /// Tries α = step_initial, ·step_factor, … ≥ step_min; returns the first α whose rollout
    /// succeeds and whose true cost drops by more than `acceptance_ratio` × the expected
    /// reduction, with its cost. The candidate is left in `xs_new`, `us_new`.
    fn line_search<D: Dynamics<NX, NU>, C: Cost<NX, NU>>(
        &mut self,
        x0: &SVector<f64, NX>,
        dynamics: &D,
        cost: &C,
    ) -> Option<(f64, f64)> {
        let mut alpha = self.settings.step_initial;
        while alpha >= self.settings.step_min {
            if let Some(cost_new) = self.forward_pass(alpha, x0, dynamics, cost) {
                let actual = self.solution.cost - cost_new;
                let expected = -(alpha * self.dv1 + alpha * alpha * self.dv2);
                let ratio = if expected > 0.0 {
                    actual / expected
                } else {
                    actual.signum()
                };
                if actual > 0.0 && ratio > self.settings.acceptance_ratio {
                    return Some((alpha, cost_new));
                }
            }
            alpha *= self.settings.step_factor;
        }
        None
    }

    /// Rollout of `u = clamp(u_n + α k_ff + K_n (x − x_n))` through the true map, with the true
    /// cost; `None` if a step falls or anything is not finite.
    fn forward_pass<D: Dynamics<NX, NU>, C: Cost<NX, NU>>(
        &mut self,
        alpha: f64,
        x0: &SVector<f64, NX>,
        dynamics: &D,
        cost: &C,
    ) -> Option<f64> {
        let s = &self.solution;
        self.xs_new[0] = *x0;
        let mut j = 0.0;
        for n in 0..self.horizon {
            let x = self.xs_new[n];
            let u = s.us[n] + self.k_ff[n] * alpha + s.k_fb[n] * (x - s.xs[n]);
            if !is_finite(&u) {
                return None;
            }
            let u = clamp(&u, &self.u_lower, &self.u_upper);
            self.us_new[n] = u;
            j += cost.stage_cost(n, &x, &u);
            let (x_next, l) = dynamics.step_with_cost(&x, &u)?;
            if !is_finite(&x_next) {
                return None;
            }
            j += l;
            self.carried_new[n] = l;
            self.xs_new[n + 1] = x_next;
        }
        j += cost.final_cost(&self.xs_new[self.horizon]);
        (j.is_finite() && dynamics.terminal_viable(&self.xs_new[self.horizon])).then_some(j)
    }

    /// Terrain part of the cost of the nominal trajectory.
    fn terrain_cost<C: Cost<NX, NU>>(&self, cost: &C) -> f64 {
        let s = &self.solution;
        (0..self.horizon)
            .map(|n| cost.stage_terrain_cost(n, &s.xs[n], &s.us[n]))
            .sum::<f64>()
            + cost.final_terrain_cost(&s.xs[self.horizon])
    }

    /// Tassa 2012 schedule; false once μ exceeds `mu_max`.
    fn increase_mu(&mut self) -> bool {
        let f = self.settings.mu_factor;
        self.delta = f.max(self.delta * f);
        self.mu = self.settings.mu_min.max(self.mu * self.delta);
        self.mu <= self.settings.mu_max
    }

    fn decrease_mu(&mut self) {
        let f = self.settings.mu_factor;
        self.delta = (1.0 / f).min(self.delta / f);
        let mu = self.mu * self.delta;
        self.mu = if mu > self.settings.mu_min { mu } else { 0.0 };
    }

    /// Appends to the preallocated history (never beyond its capacity `max_iterations`).
    fn record(&mut self, start: Instant, step_size: f64, mu: f64, expected_reduction: f64) {
        let h = &mut self.solution.history;
        if h.len() < h.capacity() {
            h.push(Iteration {
                cost: self.solution.cost,
                terrain_cost: self.solution.terrain_cost,
                step_size,
                mu,
                expected_reduction,
                time_s: start.elapsed().as_secs_f64(),
            });
        }
    }
}

fn sym<const D: usize>(m: &SMatrix<f64, D, D>) -> SMatrix<f64, D, D> {
    (m + m.transpose()) * 0.5
}

fn is_finite<const D: usize>(v: &SVector<f64, D>) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn clamp<const D: usize>(
    u: &SVector<f64, D>,
    lower: &SVector<f64, D>,
    upper: &SVector<f64, D>,
) -> SVector<f64, D> {
    u.zip_zip_map(lower, upper, |u, l, h| u.max(l).min(h))
}
