//! Which step lengths the walker can reach within its control bounds,
//! measured on the planner's model (the return map with its hard viability
//! margins).
//!
//! From the passive gait (`x_0 = x_ref`, foothold 0), for each target step
//! `L_t` of a grid, an iLQR solve with all six controls over
//! [`REACH_HORIZON`] steps on the walking cost's quadratic part plus a guide
//! term `½ w (p_n − f_n)²` asks for
//!
//! - **one step**: the first foothold the controls can move,
//!   `f_2 = x_1[3] + L_t`, the rest free (the final cost brings the gait
//!   back);
//! - **sustained**: `f_n = x_1[3] + (n − 1) L_t` for `n = 2 … N − 1`, three
//!   steps of `L_t` in a row, the last step free to recover.
//!
//! A solve whose plan is feasible (it does not fall and keeps the hard
//! margins) shows that the lengths it achieved are reachable; the table keeps
//! the achieved lengths (one step: `L_2`; sustained: the shortest of the
//! guided steps, for a long target, and the longest, for a short one). The
//! reach is the range over all feasible solves: a lower bound on the true
//! reach (iLQR is local), measured, not assumed.

use super::guide::Guided;
use crate::cost::{WalkingCost, WalkingCostSettings};
use crate::error::Error;
use crate::hybrid::HybridModel;
use crate::ilqr::{Settings as SolverSettings, Solver, Status};
use crate::models::compass_gait::{Controls, Section};
use crate::planner::WalkerDynamics;

/// Horizon of the reach solves [steps].
pub const REACH_HORIZON: usize = 5;

/// Target step lengths of the full scan, as multiples of the passive step [–].
pub const TARGETS: [f64; 9] = [0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0];

/// Targets of the quick scan the planner runs at set-up (one step only): a
/// short and a long one beyond the measured one-step reach (full scan on the
/// default walker: 0.22 .. 0.76 m; quick: 0.32 .. 0.756 m), ~30 ms instead of
/// ~0.25 s (`cargo run --release --example reachability`).
pub const QUICK_TARGETS: [f64; 2] = [0.6, 1.6];

/// iLQR iterations per solve of the full scan.
const REACH_ITERATIONS: usize = 40;

/// iLQR iterations per solve of the quick scan.
pub const QUICK_ITERATIONS: usize = 30;

/// Guide weight of the reach solves [1/m²].
const REACH_WEIGHT: f64 = 1e4;

/// The measured reach. Lengths [m].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Reachability {
    /// The passive step `L*`.
    pub passive: f64,
    /// Shortest and longest single step reached from the gait.
    pub one_step: (f64, f64),
    /// Shortest and longest step held for three steps in a row.
    pub sustained: (f64, f64),
    /// Per target `L_t`: `(L_t, one step achieved, sustained achieved)`,
    /// NaN where the solve found no feasible plan.
    pub table: Vec<(f64, f64, f64)>,
}

impl Reachability {
    /// The full scan (`TARGETS`, one step and sustained) on `dynamics`
    /// from the gait `x_ref` with the quadratic part of the walking cost
    /// `cost` (terrain off).
    pub fn measure(
        dynamics: &WalkerDynamics,
        x_ref: &Section,
        cost: &WalkingCostSettings,
        solver: SolverSettings,
    ) -> Result<Reachability, Error> {
        Self::scan(
            dynamics,
            x_ref,
            cost,
            solver,
            &TARGETS,
            REACH_ITERATIONS,
            true,
        )
    }

    /// The quick scan (`QUICK_TARGETS`, one step only; `sustained` is
    /// left at the passive step) the global search uses.
    pub fn measure_one_step(
        dynamics: &WalkerDynamics,
        x_ref: &Section,
        cost: &WalkingCostSettings,
        solver: SolverSettings,
    ) -> Result<Reachability, Error> {
        Self::scan(
            dynamics,
            x_ref,
            cost,
            solver,
            &QUICK_TARGETS,
            QUICK_ITERATIONS,
            false,
        )
    }

    fn scan(
        dynamics: &WalkerDynamics,
        x_ref: &Section,
        cost: &WalkingCostSettings,
        solver: SolverSettings,
        fractions: &[f64],
        iterations: usize,
        sustained_too: bool,
    ) -> Result<Reachability, Error> {
        let n = REACH_HORIZON;
        let mut solver = Solver::new(
            n,
            SolverSettings {
                max_iterations: iterations,
                ..solver
            },
        )?;
        let walking = WalkingCost::new(*x_ref, crate::cost::Flat, *cost)?;
        let model = dynamics.walker().model();
        let mut x0 = *x_ref;
        x0[3] = 0.0;
        let passive = model.step_length(&model.lift(&x0));
        let guess = vec![Controls::zeros(); n];
        let mut targets = vec![f64::NAN; n + 1];
        let mut table = Vec::with_capacity(TARGETS.len());
        let mut one_step = (passive, passive);
        let mut sustained = (passive, passive);
        for &fraction in fractions {
            let l_t = fraction * passive;
            let mut achieved = [f64::NAN; 2];
            for (kind, slot) in achieved
                .iter_mut()
                .enumerate()
                .take(1 + sustained_too as usize)
            {
                targets.fill(f64::NAN);
                let last = if kind == 0 { 2 } else { n - 1 };
                for (k, t) in targets.iter_mut().enumerate().take(last + 1).skip(2) {
                    *t = passive + (k - 1) as f64 * l_t;
                }
                let guided = Guided {
                    quadratic: &walking.quadratic,
                    targets: &targets,
                    weight: REACH_WEIGHT,
                };
                let sol = solver.solve(&x0, &guess, dynamics, &guided)?;
                if sol.status == Status::InitialRolloutFailed {
                    continue;
                }
                let steps = (2..=last).map(|k| sol.xs[k][3] - sol.xs[k - 1][3]);
                *slot = if fraction >= 1.0 {
                    steps.fold(f64::INFINITY, f64::min)
                } else {
                    steps.fold(f64::NEG_INFINITY, f64::max)
                };
                let range = if kind == 0 {
                    &mut one_step
                } else {
                    &mut sustained
                };
                range.0 = range.0.min(*slot);
                range.1 = range.1.max(*slot);
            }
            table.push((l_t, achieved[0], achieved[1]));
        }
        Ok(Reachability {
            passive,
            one_step,
            sustained,
            table,
        })
    }
}
