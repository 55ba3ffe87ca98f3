//! A start that survives on uneven ground (issue 13): the planner's start
//! rollout (the tracker's controls) searched depth first for controls with
//! which every step of the horizon survives in the planner's model, so that
//! iLQR has a feasible rollout to improve.
//!
//! The iLQR needs a start whose rollout completes the whole horizon; on the
//! ramp `u = 0` or the tracker's rollout is one, but ten steps of stairs or
//! rough ground ahead are rarely survived passively (measured:
//! `EXPERIMENTS.md`, "Uneven ground"), and a riser's fall is often decided
//! a step before it (where the foot lands). So the search backtracks: at
//! each step it tries the tracker's control first, then candidates drawn
//! from a fixed seed in a fixed order — the same state gives the same
//! controls, on any thread — inside the control bounds (impulses over their
//! whole range, gains over the middle half of theirs), at most
//! [`CANDIDATES`] per step, and at most [`BUDGET`] steps of the model in
//! all. It returns the longest surviving prefix found.
//!
//! Symbols: `x` section state, `u = [ι1, ι2, kp1, kp2, kd1, kd2]` controls
//! (`models::compass_gait`).

use crate::ilqr::Dynamics;
use crate::models::compass_gait::{Controls, Section};
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

/// Most candidate controls tried at one step of the search (the tracker's included).
pub const CANDIDATES: usize = 24;

/// Most model steps one search takes.
pub const BUDGET: usize = 3000;

/// The seed of the candidate sequence.
const SEED: u64 = 0x5EED_0013;

/// The search's state: the candidates (drawn once), the budget left, the
/// best prefix found.
struct Search<'a, D> {
    dynamics: &'a D,
    candidates: Vec<Controls>,
    budget: usize,
    best: Vec<Controls>,
}

impl<D: Dynamics<4, 6>> Search<'_, D> {
    /// Depth first from `x` at depth `k` with the prefix `path`; `true` when
    /// the horizon is complete.
    fn dive(
        &mut self,
        x: &Section,
        path: &mut Vec<Controls>,
        horizon: usize,
        track: &dyn Fn(&Section) -> Controls,
    ) -> bool {
        if path.len() == horizon {
            return true;
        }
        for j in 0..CANDIDATES {
            if self.budget == 0 {
                return false;
            }
            self.budget -= 1;
            let u = if j == 0 {
                track(x)
            } else {
                self.candidates[j - 1]
            };
            if let Some(next) = self.dynamics.step(x, &u) {
                path.push(u);
                if path.len() > self.best.len() {
                    self.best.clone_from(path);
                }
                if self.dive(&next, path, horizon, track) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
}

/// Controls for the `horizon` steps from `x`: the first that all survive in
/// the model, else the longest surviving prefix found (possibly empty).
pub(crate) fn surviving_rollout<D: Dynamics<4, 6>>(
    dynamics: &D,
    x: &Section,
    horizon: usize,
    track: &dyn Fn(&Section) -> Controls,
) -> Vec<Controls> {
    let (lower, upper) = dynamics.control_bounds();
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut uniform = || (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    let candidates = (1..CANDIDATES)
        .map(|_| {
            Controls::from_fn(|i, _| {
                let (lo, hi) = (lower[i], upper[i]);
                let v = uniform();
                if !(lo.is_finite() && hi.is_finite()) {
                    0.0_f64.clamp(lo, hi)
                } else if i < 2 {
                    lo + (hi - lo) * v
                } else {
                    lo + (hi - lo) * (0.25 + 0.5 * v)
                }
            })
        })
        .collect();
    let mut search = Search {
        dynamics,
        candidates,
        budget: BUDGET,
        best: Vec::with_capacity(horizon),
    };
    let mut path = Vec::with_capacity(horizon);
    if search.dive(x, &mut path, horizon, track) {
        path
    } else {
        search.best
    }
}
