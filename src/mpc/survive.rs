//! A start that survives on uneven ground (issue 13): when the tracker's
//! control of a step of the planner's start rollout falls in the planner's
//! model (a riser or a bump ahead), look for controls that survive that step
//! and the next one, so that iLQR has a feasible rollout to improve.
//!
//! The iLQR needs a start whose rollout completes the whole horizon; on the
//! ramp `u = 0` or the tracker's rollout is one, but ten steps of stairs or
//! rough ground ahead are rarely survived passively (measured:
//! `EXPERIMENTS.md`, "Uneven ground"). The candidates are drawn from a fixed
//! seed in a fixed order — the same state gives the same controls, on any
//! thread — inside the control bounds, impulses over their whole range and
//! gains over the middle half of theirs. The first that survives the step
//! and one more step under `next` wins. At most [`CANDIDATES`] are tried
//! (each costs one or two steps of the planner's model).
//!
//! Symbols: `x` section state, `u = [ι1, ι2, kp1, kp2, kd1, kd2]` controls
//! (`models::compass_gait`).

use crate::ilqr::Dynamics;
use crate::models::compass_gait::{Controls, Section};
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

/// Most candidate controls tried for one step.
pub const CANDIDATES: usize = 256;

/// The seed of the candidate sequence.
const SEED: u64 = 0x5EED_0013;

/// Controls for the step from `x` that survive it and the step after it
/// under `next(x₁)`, or `None` if none of the candidates does.
pub(crate) fn surviving_control<D: Dynamics<4, 6>>(
    dynamics: &D,
    x: &Section,
    next: impl Fn(&Section) -> Controls,
) -> Option<Controls> {
    let (lower, upper) = dynamics.control_bounds();
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut uniform = || (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    for _ in 0..CANDIDATES {
        let u = Controls::from_fn(|i, _| {
            let (lo, hi) = (lower[i], upper[i]);
            if !(lo.is_finite() && hi.is_finite()) {
                return 0.0_f64.clamp(lo, hi);
            }
            let v = uniform();
            if i < 2 {
                lo + (hi - lo) * v
            } else {
                lo + (hi - lo) * (0.25 + 0.5 * v)
            }
        });
        if let Some(x1) = dynamics.step(x, &u)
            && dynamics.step(&x1, &next(&x1)).is_some()
        {
            return Some(u);
        }
    }
    None
}
