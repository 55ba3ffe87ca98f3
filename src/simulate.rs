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

/// One sample of the continuous trajectory. CSV columns carry their
/// units (`t_s`, `theta_st_rad`, …, `foothold_m`, `energy_J`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Sample {
    /// Time since the start [s].
    #[serde(rename = "t_s")]
    pub t: f64,
    /// Step index (0 for the first swing).
    pub step: usize,
    #[serde(rename = "theta_st_rad")]
    pub theta_st: f64,
    #[serde(rename = "theta_sw_rad")]
    pub theta_sw: f64,
    #[serde(rename = "dtheta_st_rad_per_s")]
    pub dtheta_st: f64,
    #[serde(rename = "dtheta_sw_rad_per_s")]
    pub dtheta_sw: f64,
    /// Stance-toe position along the ramp [m]: the foothold of `step`.
    #[serde(rename = "foothold_m")]
    pub p: f64,
    /// Total mechanical energy [J].
    #[serde(rename = "energy_J")]
    pub energy: f64,
}

/// One step, numbered as `stepwise walk` numbers them: step `n` begins at
/// touchdown `n`, and its row holds the section state just before that
/// touchdown (so `p` is the trailing toe, the foothold of step `n − 1`),
/// the step length there, the foothold of step `n` (its stance toe) and
/// how the swing ended. After the last step, if it ended in a touchdown, one
/// more row holds that touchdown's state (no duration or outcome).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepRow {
    pub step: usize,
    /// Time of touchdown `step`, since the start [s].
    #[serde(rename = "t_start_s")]
    pub t_start: f64,
    /// Duration of the swing [s] (up to the fall for a falling step).
    #[serde(rename = "duration_s")]
    pub duration: Option<f64>,
    /// Section state just before touchdown `step`.
    #[serde(rename = "theta_st_rad")]
    pub theta_st: f64,
    #[serde(rename = "dtheta_st_rad_per_s")]
    pub dtheta_st: f64,
    #[serde(rename = "dtheta_sw_rad_per_s")]
    pub dtheta_sw: f64,
    /// The trailing (old stance) toe just before touchdown `step` [m].
    #[serde(rename = "p_m")]
    pub p: f64,
    /// Distance between the toes at touchdown `step` [m].
    #[serde(rename = "step_length_m")]
    pub step_length: f64,
    /// Stance toe of step `step`: where touchdown `step` put the foot [m].
    #[serde(rename = "foothold_m")]
    pub foothold: f64,
    /// How the swing ended: `impact`, `fell: …` or `no_impact` (empty in
    /// the closing row).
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
    let row = |n: usize, t_start: f64, x: &Section| {
        let step_length = model.step_length(&crate::hybrid::HybridModel::lift(model, x));
        StepRow {
            step: n,
            t_start,
            duration: None,
            theta_st: x[0],
            dtheta_st: x[1],
            dtheta_sw: x[2],
            p: x[3],
            step_length,
            foothold: x[3] + step_length,
            outcome: String::new(),
        }
    };
    for n in 0..steps {
        let mut this = row(n, t_start, &x);
        let p = this.foothold;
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
        let period = match &outcome {
            StepOutcome::Impact(s) => s.time,
            StepOutcome::Fell { time, .. } | StepOutcome::NoImpact { time, .. } => *time,
        };
        this.duration = Some(period);
        this.outcome = outcome.label();
        sim.steps.push(this);
        let StepOutcome::Impact(s) = outcome else {
            break;
        };
        x = s.x_next;
        t_start += period;
        if n + 1 == steps {
            sim.steps.push(row(steps, t_start, &x));
        }
    }
    Ok(sim)
}

/// Bytes of one step's row, its label included.
const ROW_BYTES: f64 = (std::mem::size_of::<StepRow>() + 64) as f64;

/// Refuse `steps` and `dt` when the output they can imply exceeds
/// [`MAX_BUFFER_BYTES`]: a swing lasts at most `t_max`, so `steps` steps
/// give at most `steps · t_max / dt` samples and `steps + 1` rows.
fn check_size(steps: usize, dt: f64, t_max: f64) -> Result<(), Error> {
    let n = steps as f64;
    let sample = std::mem::size_of::<Sample>() as f64;
    let samples = (n * t_max / dt).ceil() + 1.0;
    ensure_fits(
        "steps",
        n,
        (n + 1.0) * ROW_BYTES,
        MAX_BUFFER_BYTES,
        "bytes of step rows",
        || (MAX_BUFFER_BYTES / ROW_BYTES).floor() - 1.0,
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
