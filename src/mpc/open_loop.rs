//! One open-loop plan, the paper's Fig. 7–8 experiment: iLQR from the
//! start state over the horizon, with the plan after every iteration.

use super::ground::Ground;
use super::run::WalkSetup;
use crate::cost::WalkingCost;
use crate::error::Error;
use crate::hybrid::HybridModel;
use crate::ilqr::{Dynamics, Iteration, Settings as SolverSettings, Solver, Status};
use crate::models::compass_gait::{Controls, Section};
use crate::planner::WalkerDynamics;
use std::time::Instant;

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
        let next = dynamics
            .step(&last, &Controls::zeros())
            .ok_or_else(|| Error::Numerical {
                what: "open-loop plan",
                reason: "the passive nominal rollout falls".into(),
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
