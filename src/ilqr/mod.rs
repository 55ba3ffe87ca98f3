//! iLQR over footsteps (paper eq. 15): each stage is one whole step of the walker,
//! `x_{n+1} = P(x_n, u_n)`, so an N-step look-ahead is an N-stage problem.
//!
//! ```text
//! min_u  Φ(x_N) + Σ_{n=0}^{N-1} L_n(x_n, u_n)   s.t.  x_{n+1} = P(x_n, u_n),  x_0 given,
//!                                                     u_lower ≤ u_n ≤ u_upper
//! ```
//!
//! One iteration reads as the algorithm (see [`Solver::solve`]):
//! expand (linearise `P`, quadratise the cost at the nominal) → backward pass (box-constrained,
//! regularised) → forward pass (line search on the true cost through the true map) → converged?
//!
//! Symbols, once:
//! - `N` horizon, `n` stage; `xs`, `us` the nominal trajectory; `x0` the initial state.
//! - `a` = `A_n = ∂P/∂x`, `b` = `B_n = ∂P/∂u` at `(x_n, u_n)`.
//! - `l_x, l_u, l_xx, l_uu, l_ux`, `phi_x, phi_xx`: cost expansions ([`crate::cost`]).
//! - `q_x, q_u, q_xx, q_uu, q_ux`: expansion of `Q_n(δx, δu) = l_n + V_{n+1}(P(x, u))`.
//! - `v_x, v_xx`: expansion of the cost-to-go `V_n`.
//! - `k_ff` (feed-forward `k_n`), `k_fb` (feedback gains `K_n`): `δu = α k_ff + k_fb δx`.
//! - `mu` (μ), `delta` (Δ): regularisation and its adaptive factor (Tassa, Erez & Todorov 2012).
//! - `alpha` (α): line-search step size; `dv1 = Σ k_ffᵀ q_u`, `dv2 = ½ Σ k_ffᵀ q_uu k_ff`, so the
//!   expected reduction at α is `−(α dv1 + α² dv2)`.
//!
//! See `docs/planner.md` for the choices and their reasons.
//!
//! ```
//! use nalgebra::{SMatrix, SVector};
//! use stepwise::cost::QuadraticCost;
//! use stepwise::ilqr::{Dynamics, Settings, Solver, Status, Tail};
//!
//! /// `x⁺ = x + u`, `|u| ≤ 0.3`.
//! struct Walk;
//! impl Dynamics<1, 1> for Walk {
//!     fn step(&self, x: &SVector<f64, 1>, u: &SVector<f64, 1>) -> Option<SVector<f64, 1>> {
//!         Some(x + u)
//!     }
//!     fn linearize(&self, x: &SVector<f64, 1>, u: &SVector<f64, 1>)
//!         -> Option<(SVector<f64, 1>, SMatrix<f64, 1, 1>, SMatrix<f64, 1, 1>)> {
//!         Some((x + u, SMatrix::identity(), SMatrix::identity()))
//!     }
//!     fn control_bounds(&self) -> (SVector<f64, 1>, SVector<f64, 1>) {
//!         (SVector::repeat(-0.3), SVector::repeat(0.3))
//!     }
//! }
//!
//! let cost = QuadraticCost::<1, 1> {
//!     x_ref: SVector::repeat(1.0),
//!     q: SMatrix::repeat(0.0),
//!     r: SMatrix::repeat(0.01),
//!     q_final: SMatrix::repeat(100.0),
//! };
//! let mut solver = Solver::<1, 1>::new(5, Settings::default())?; // allocates once
//! let plan = solver.solve(&SVector::zeros(), &[SVector::zeros(); 5], &Walk, &cost)?;
//! assert_eq!(plan.status, Status::Converged);
//! assert!(plan.us.iter().all(|u| u[0].abs() <= 0.3));
//! let x1 = plan.xs[1];
//!
//! // MPC: drop u_0, replan from the measured state (no allocation).
//! solver.shift(Tail::RepeatLast);
//! let replan = solver.solve_warm(&x1, &Walk, &cost)?;
//! assert_eq!(replan.status, Status::Converged);
//! # Ok::<(), stepwise::ilqr::SetupError>(())
//! ```

mod box_qp;
mod solver;

pub use box_qp::{BoxQp, BoxQpError, BoxQpSettings, BoxQpStatus, clamp, solve_box_qp};
pub use solver::Solver;

use crate::cost::StageExpansion;
use nalgebra::{SMatrix, SVector};
use thiserror::Error;

/// A discrete map `x_{n+1} = P(x_n, u_n)` with its Jacobians and control bounds.
///
/// Implementations must not allocate (the solver promises an allocation-free solve).
pub trait Dynamics<const NX: usize, const NU: usize> {
    /// One step through the true map; `None` = the step failed (the walker fell): a rollout
    /// containing it is rejected.
    fn step(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> Option<SVector<f64, NX>>;
    /// `x_next` and the Jacobians (`A = ∂P/∂x`, `B = ∂P/∂u`) at `(x, u)`; `None` = fell.
    #[allow(clippy::type_complexity)]
    fn linearize(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Option<(SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)>;
    /// Box bounds on `u` (lower, upper); may contain ±inf.
    fn control_bounds(&self) -> (SVector<f64, NU>, SVector<f64, NU>);

    /// Can the motion go on from the horizon's last state `x_N` (default: yes)? A rollout
    /// ending where it cannot is rejected as one that falls: a plan whose end state is doomed
    /// leaves the next replan, after the shift, no control for its new last stage.
    fn terminal_viable(&self, _x: &SVector<f64, NX>) -> bool {
        true
    }

    /// [`step`](Self::step) with the value of the stage cost the dynamics carries itself
    /// (default: none, 0). A map that is a whole simulated motion can have costs no function
    /// of `(x, u)` expresses in closed form — for the walker, a penalty on viability margins
    /// read off the continuous swing. The solver adds it to the stage cost in every rollout.
    fn step_with_cost(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Option<(SVector<f64, NX>, f64)> {
        self.step(x, u).map(|x_next| (x_next, 0.0))
    }

    /// [`linearize`](Self::linearize) with the expansion of that stage cost at `(x, u)`
    /// (default: zero). The solver adds it to the stage cost's expansion; its value must equal
    /// [`step_with_cost`](Self::step_with_cost)'s.
    #[allow(clippy::type_complexity)]
    fn linearize_with_cost(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Option<(
        SVector<f64, NX>,
        SMatrix<f64, NX, NX>,
        SMatrix<f64, NX, NU>,
        StageExpansion<NX, NU>,
    )> {
        self.linearize(x, u)
            .map(|(x_next, a, b)| (x_next, a, b, StageExpansion::zero()))
    }
}

impl<const NX: usize, const NU: usize, D: Dynamics<NX, NU> + ?Sized> Dynamics<NX, NU> for &D {
    fn step(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> Option<SVector<f64, NX>> {
        (**self).step(x, u)
    }
    fn linearize(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Option<(SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)> {
        (**self).linearize(x, u)
    }
    fn control_bounds(&self) -> (SVector<f64, NU>, SVector<f64, NU>) {
        (**self).control_bounds()
    }
    fn step_with_cost(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Option<(SVector<f64, NX>, f64)> {
        (**self).step_with_cost(x, u)
    }
    fn linearize_with_cost(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Option<(
        SVector<f64, NX>,
        SMatrix<f64, NX, NX>,
        SMatrix<f64, NX, NU>,
        StageExpansion<NX, NU>,
    )> {
        (**self).linearize_with_cost(x, u)
    }
}

/// Longest horizon a [`Solver`] accepts. A footstep look-ahead is tens of steps; thousands
/// is a configuration mistake, not a plan.
pub const MAX_HORIZON: usize = 1000;

/// Solver settings. Every field has a documented default ([`Settings::default`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// Maximum iterations (backward passes). Default 50. Also the history's capacity.
    pub max_iterations: usize,
    /// Converged when an accepted step lowers the cost by less than
    /// `cost_tolerance · (1 + |J|)`. Default 1e-4 (Altro.jl's default, made relative): the
    /// walker plan is within 1e-4 of its converged cost 7 iterations sooner than at 1e-7
    /// (`docs/planner.md`); in MPC the next replan refines it anyway.
    pub cost_tolerance: f64,
    /// Converged when the mean over stages of `max_i |k_ff_i| / (|u_i| + 1)` is below this
    /// (and `mu ≤ convergence_mu_max`). Default 1e-5.
    pub gradient_tolerance: f64,
    /// Converged when the expected reduction of a full step, `−(dv1 + dv2)`, is below
    /// `expected_reduction_tolerance · (1 + |J|)` (and `mu ≤ convergence_mu_max`). Default 1e-10.
    pub expected_reduction_tolerance: f64,
    /// The two tests above count only when `mu` is at most this: a heavily damped step is small
    /// because of the damping, not because the plan is optimal. Default 1e-5.
    pub convergence_mu_max: f64,
    /// Initial regularisation μ. Default 0.0: a pure Newton step first, so a linear–quadratic
    /// problem is solved in one iteration.
    pub mu_init: f64,
    /// Smallest nonzero μ; a decrease below it sets μ = 0. Default 1e-3 (a tenth of the walker's
    /// smallest control weight; smaller damping changes no step, see `docs/planner.md`).
    pub mu_min: f64,
    /// Largest μ; exceeding it ends the solve (`BackwardPassFailed` / `LineSearchFailed`). Default 1e4
    /// (beyond it a step is below the planner's cost noise).
    pub mu_max: f64,
    /// Δ₀ > 1 of the schedule: on increase `Δ ← max(Δ₀, Δ·Δ₀)`, `μ ← max(μ_min, μ·Δ)`; on
    /// decrease `Δ ← min(1/Δ₀, Δ/Δ₀)`, `μ ← μ·Δ` (0 below μ_min). Default 1.6.
    pub mu_factor: f64,
    /// First line-search step α. Default 1.0.
    pub step_initial: f64,
    /// α shrink factor between tries. Default 0.5 (1, 0.5, 0.25, …).
    pub step_factor: f64,
    /// Smallest α tried. Default 1e-3 (10 tries from 1).
    pub step_min: f64,
    /// Accept a step when `actual / expected reduction > acceptance_ratio` (and the cost went
    /// down). Default 1e-4.
    pub acceptance_ratio: f64,
    /// Settings of the box QP of the backward pass.
    pub box_qp: BoxQpSettings,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iterations: 50,
            cost_tolerance: 1e-4,
            gradient_tolerance: 1e-5,
            expected_reduction_tolerance: 1e-10,
            convergence_mu_max: 1e-5,
            mu_init: 0.0,
            mu_min: 1e-3,
            mu_max: 1e4,
            mu_factor: 1.6,
            step_initial: 1.0,
            step_factor: 0.5,
            step_min: 1e-3,
            acceptance_ratio: 1e-4,
            box_qp: BoxQpSettings::default(),
        }
    }
}

impl Settings {
    /// Checks ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), SetupError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| {
            Err(SetupError::InvalidSetting {
                field,
                value,
                reason,
            })
        };
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if self.max_iterations == 0 {
            return bad("max_iterations", 0.0, "must be at least 1");
        }
        // The history is allocated up front with one entry per iteration.
        let per_iteration = std::mem::size_of::<Iteration>() as f64;
        crate::error::ensure_fits(
            "max_iterations",
            self.max_iterations as f64,
            self.max_iterations as f64 * per_iteration,
            crate::error::MAX_BUFFER_BYTES,
            "bytes of iteration history",
            || (crate::error::MAX_BUFFER_BYTES / per_iteration).floor(),
        )?;
        for (field, value) in [
            ("cost_tolerance", self.cost_tolerance),
            ("gradient_tolerance", self.gradient_tolerance),
            (
                "expected_reduction_tolerance",
                self.expected_reduction_tolerance,
            ),
            ("convergence_mu_max", self.convergence_mu_max),
            ("mu_init", self.mu_init),
        ] {
            if !nonneg(value) {
                return bad(field, value, "must be finite and >= 0");
            }
        }
        if !(self.mu_min.is_finite() && self.mu_min > 0.0) {
            return bad("mu_min", self.mu_min, "must be finite and > 0");
        }
        if !(self.mu_max.is_finite() && self.mu_max >= self.mu_min) {
            return bad("mu_max", self.mu_max, "must be finite and >= mu_min");
        }
        if self.mu_max < self.mu_init {
            return bad("mu_max", self.mu_max, "must be >= mu_init");
        }
        if !(self.mu_factor.is_finite() && self.mu_factor > 1.0) {
            return bad("mu_factor", self.mu_factor, "must be finite and > 1");
        }
        if !(self.step_initial > 0.0 && self.step_initial <= 1.0) {
            return bad("step_initial", self.step_initial, "must be in (0, 1]");
        }
        if !(self.step_factor > 0.0 && self.step_factor < 1.0) {
            return bad("step_factor", self.step_factor, "must be in (0, 1)");
        }
        if !(self.step_min > 0.0 && self.step_min <= self.step_initial) {
            return bad("step_min", self.step_min, "must be in (0, step_initial]");
        }
        if !(self.acceptance_ratio >= 0.0 && self.acceptance_ratio < 1.0) {
            return bad(
                "acceptance_ratio",
                self.acceptance_ratio,
                "must be in [0, 1)",
            );
        }
        let b = &self.box_qp;
        if b.max_iterations == 0 {
            return bad("box_qp.max_iterations", 0.0, "must be at least 1");
        }
        if !(b.step_factor > 0.0 && b.step_factor < 1.0) {
            return bad("box_qp.step_factor", b.step_factor, "must be in (0, 1)");
        }
        if !(b.armijo > 0.0 && b.armijo < 1.0) {
            return bad("box_qp.armijo", b.armijo, "must be in (0, 1)");
        }
        for (field, value) in [
            ("box_qp.min_gradient", b.min_gradient),
            (
                "box_qp.min_relative_improvement",
                b.min_relative_improvement,
            ),
            ("box_qp.min_step", b.min_step),
        ] {
            if !nonneg(value) {
                return bad(field, value, "must be finite and >= 0");
            }
        }
        Ok(())
    }
}

/// How a solve ended. Only `Converged` means a local optimum; every other status still returns
/// the best feasible plan found (except `InitialRolloutFailed`, which has none).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// A convergence test passed (cost change, gradient or expected reduction).
    Converged,
    /// `max_iterations` reached; the plan is the best found.
    MaxIterations,
    /// No step size reduced the cost enough even with μ at `mu_max`.
    LineSearchFailed,
    /// `q_uu + μI` stayed indefinite (or non-finite) up to `mu_max`.
    BackwardPassFailed,
    /// `Dynamics::linearize` returned `None` along a nominal that `step` accepted.
    LinearizationFailed,
    /// The initial guess falls (a `step` returned `None`) or its cost is not finite.
    InitialRolloutFailed,
}

impl Status {
    /// What the status means for the plan, in one line.
    pub fn describe(&self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::MaxIterations => "iteration budget used; the plan is the best found",
            Status::LineSearchFailed => {
                "no step along the last search direction lowered the cost; the plan is the best found"
            }
            Status::BackwardPassFailed => {
                "the backward pass stayed indefinite up to mu_max; the plan is the best found"
            }
            Status::LinearizationFailed => "a step of the plan could not be linearised",
            Status::InitialRolloutFailed => "the initial guess falls: no plan",
        }
    }
}

/// One iteration of the solver, for the history.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iteration {
    /// Total true cost after the iteration.
    pub cost: f64,
    /// Its terrain part.
    pub terrain_cost: f64,
    /// Accepted α; 0.0 when no step was taken (rejected line search or converged).
    pub step_size: f64,
    /// μ used in this iteration's backward pass.
    pub mu: f64,
    /// Expected reduction `−(α dv1 + α² dv2)` at the accepted α (at α = 1 when none).
    pub expected_reduction: f64,
    /// Wall time since the start of the solve [s]. The only non-deterministic field.
    pub time_s: f64,
}

/// The plan: states, controls, feedback gains and how the solve went.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution<const NX: usize, const NU: usize> {
    pub status: Status,
    /// `x_0 … x_N` (N + 1 states) of the accepted rollout through the true map.
    pub xs: Vec<SVector<f64, NX>>,
    /// `u_0 … u_{N-1}`, within bounds.
    pub us: Vec<SVector<f64, NU>>,
    /// Feedback gains `K_n` from the last backward pass (rows of clamped controls are zero):
    /// apply `clamp(u_n + K_n (x − x_n))`.
    pub k_fb: Vec<SMatrix<f64, NU, NX>>,
    /// True total cost `J` of (`xs`, `us`), with the cost the dynamics carries
    /// ([`Dynamics::step_with_cost`]).
    pub cost: f64,
    /// Its terrain part.
    pub terrain_cost: f64,
    /// One entry per iteration (capacity `max_iterations`, allocated once).
    pub history: Vec<Iteration>,
    /// Iterations (backward passes) performed.
    pub iterations: usize,
}

/// How [`Solver::shift`] fills the last control after dropping `u_0`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Tail {
    /// Repeat the last control `u_{N-1}` (and its gain).
    RepeatLast,
    /// Use `u = 0` (for the walker: passive) and a zero gain.
    Zero,
}

/// An invalid problem setup. "Did not converge" is a [`Status`], not an error.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum SetupError {
    #[error("horizon must be at least 1 step, got 0")]
    HorizonZero,
    #[error("horizon {horizon} exceeds the maximum {max}")]
    HorizonTooLong { horizon: usize, max: usize },
    #[error("initial state x0[{index}] = {value} is not finite")]
    NonFiniteInitialState { index: usize, value: f64 },
    #[error("control bounds {index}: lower {lower} > upper {upper} (or NaN / empty)")]
    InvalidBounds {
        index: usize,
        lower: f64,
        upper: f64,
    },
    #[error("initial guess has {found} controls, the horizon needs {expected}")]
    GuessLength { expected: usize, found: usize },
    #[error("initial guess u[{stage}][{index}] = {value} is not finite")]
    NonFiniteGuess {
        stage: usize,
        index: usize,
        value: f64,
    },
    #[error("invalid setting {field} = {}: {reason}", crate::error::Value(*.value))]
    InvalidSetting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// A setting implies more memory than [`crate::error::MAX_BUFFER_BYTES`].
    #[error(transparent)]
    TooLarge(#[from] crate::error::TooLarge),
}

impl From<SetupError> for crate::Error {
    fn from(e: SetupError) -> Self {
        use crate::Error;
        match e {
            SetupError::HorizonZero => Error::InvalidParameter {
                field: "horizon",
                value: 0.0,
                reason: "must be at least 1",
            },
            SetupError::HorizonTooLong { horizon, .. } => Error::InvalidParameter {
                field: "horizon",
                value: horizon as f64,
                reason: "exceeds ilqr::MAX_HORIZON",
            },
            SetupError::NonFiniteInitialState { value, .. } => Error::InvalidParameter {
                field: "x0",
                value,
                reason: "must be finite",
            },
            SetupError::InvalidBounds { lower, .. } => Error::InvalidParameter {
                field: "control lower bound",
                value: lower,
                reason: "must be <= the upper bound",
            },
            SetupError::GuessLength { expected, found } => Error::DimensionMismatch {
                what: "initial control guess",
                expected,
                found,
            },
            SetupError::NonFiniteGuess { value, .. } => Error::InvalidParameter {
                field: "initial control guess",
                value,
                reason: "must be finite",
            },
            SetupError::InvalidSetting {
                field,
                value,
                reason,
            } => Error::InvalidParameter {
                field,
                value,
                reason,
            },
            SetupError::TooLarge(e) => Error::TooLarge(e),
        }
    }
}
