//! Multi-step simulation with fixed controls and dense output: the
//! continuous trajectory sampled at a fixed rate (cubic Hermite between the
//! integrator's accepted steps) and a per-step table.
//!
//! Symbols: `t` time since the start of the simulation [s], `dt` output
//! sample spacing [s], `p` stance-toe position along the ramp [m].

use crate::error::{Error, MAX_BUFFER_BYTES, ceil_3_digits, ensure_fits};
use crate::gait::Walker;
use crate::integrate::StepRecord;
use crate::models::compass_gait::{Controls, Section, State};
use crate::return_map::StepOutcome;
use serde::Serialize;

/// One sample of the continuous trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Sample {
    /// Time since the start [s].
    pub t: f64,
    /// Step index (0 for the first swing).
    pub step: usize,
    pub theta_st: f64,
    pub theta_sw: f64,
    pub dtheta_st: f64,
    pub dtheta_sw: f64,
    /// Stance-toe position along the ramp [m].
    pub p: f64,
    /// Total mechanical energy [J].
    pub energy: f64,
}

/// One completed (or failed) step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepRow {
    pub step: usize,
    /// Time of the touchdown ending the step, since the start [s].
    pub t_end: f64,
    /// Duration of the swing [s].
    pub period: f64,
    /// Section state at the touchdown.
    pub theta_st: f64,
    pub dtheta_st: f64,
    pub dtheta_sw: f64,
    /// Stance-toe position during this step [m].
    pub p: f64,
    /// Distance between the toes at the touchdown [m].
    pub step_length: f64,
    /// Where the swing toe landed [m].
    pub foothold: f64,
    /// `impact`, `fell: …` or `no_impact`.
    pub outcome: String,
}

/// The result of [`simulate`].
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Simulation {
    pub samples: Vec<Sample>,
    pub steps: Vec<StepRow>,
}

/// Simulate `steps` steps from the section state `x0` with the controls `u`
/// applied at every step, sampling the trajectory every `dt` seconds.
/// Stops early at a fall (reported in the last row).
pub fn simulate(
    walker: &Walker,
    x0: &Section,
    u: &Controls,
    steps: usize,
    dt: f64,
) -> Result<Simulation, Error> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::InvalidParameter {
            field: "dt",
            value: dt,
            reason: "must be a finite number > 0",
        });
    }
    if steps == 0 {
        return Err(Error::InvalidParameter {
            field: "steps",
            value: 0.0,
            reason: "must be at least 1",
        });
    }
    check_size(steps, dt, walker.settings().t_max)?;
    walker.step(x0, u)?; // validates the inputs once
    let model = walker.model();
    let map = walker.return_map();
    let mut sim = Simulation::default();
    let (mut x, mut t_start) = (*x0, 0.0);
    for n in 0..steps {
        let p = x[3] + model.step_length(&crate::hybrid::HybridModel::lift(model, &x));
        let mut next_sample = ((t_start / dt).ceil() as usize).max(sim.samples.len());
        let mut record = |r: &StepRecord<State>| {
            while (next_sample as f64) * dt < t_start + r.t1 {
                let t = next_sample as f64 * dt;
                let q = at_time(r, t - t_start);
                sim.samples.push(Sample {
                    t,
                    step: n,
                    theta_st: q[0],
                    theta_sw: q[1],
                    dtheta_st: q[2],
                    dtheta_sw: q[3],
                    p,
                    energy: model.energy(&q, p),
                });
                next_sample += 1;
            }
        };
        let outcome = map.step_observed(&x, u, Some(&mut record));
        let (period, row_x, step_length, label) = match &outcome {
            StepOutcome::Impact(s) => (
                s.time,
                s.x_next,
                model.step_length(&s.q_minus),
                outcome.label(),
            ),
            StepOutcome::Fell { time, q, .. } | StepOutcome::NoImpact { time, q } => (
                *time,
                Section::new(q[0], q[2], q[3], p),
                f64::NAN,
                outcome.label(),
            ),
        };
        sim.steps.push(StepRow {
            step: n,
            t_end: t_start + period,
            period,
            theta_st: row_x[0],
            dtheta_st: row_x[1],
            dtheta_sw: row_x[2],
            p,
            step_length,
            foothold: p + step_length,
            outcome: label,
        });
        let StepOutcome::Impact(s) = outcome else {
            break;
        };
        x = s.x_next;
        t_start += period;
    }
    Ok(sim)
}

/// Bytes of one step's row, its label included.
const ROW_BYTES: f64 = (std::mem::size_of::<StepRow>() + 64) as f64;

/// Refuse `steps` and `dt` when the output they can imply exceeds
/// [`MAX_BUFFER_BYTES`]: a swing lasts at most `t_max`, so `steps` steps
/// give at most `steps · t_max / dt` samples and `steps` rows.
fn check_size(steps: usize, dt: f64, t_max: f64) -> Result<(), Error> {
    let n = steps as f64;
    let sample = std::mem::size_of::<Sample>() as f64;
    let samples = (n * t_max / dt).ceil() + 1.0;
    ensure_fits(
        "steps",
        n,
        n * ROW_BYTES,
        MAX_BUFFER_BYTES,
        "bytes of step rows",
        || (MAX_BUFFER_BYTES / ROW_BYTES).floor(),
    )?;
    ensure_fits(
        "dt",
        dt,
        samples * sample,
        MAX_BUFFER_BYTES,
        format!("bytes of trajectory samples over {steps} steps of up to t_max = {t_max} s"),
        || ceil_3_digits(n * t_max / (MAX_BUFFER_BYTES / sample - 2.0)),
    )?;
    Ok(())
}

/// The step's interpolant at time `t` [s] inside it (clamped to the step).
fn at_time(r: &StepRecord<State>, t: f64) -> State {
    let h = r.t1 - r.t0;
    if h <= 0.0 {
        return r.y1;
    }
    r.interpolate(((t - r.t0) / h).clamp(0.0, 1.0))
}
