//! Running one episode: build its scenario from the modified document, walk
//! it with its controller (or search its push limit: a scan, then bisection) and
//! reduce the walk to one row. A fall is a row; so is a setup error.

use super::spec::{Direction, Episode, SweepPlan, cell};
use crate::model_mpc::Episode as SlipEpisode;
use crate::models::slip::scenario::SlipScenario;
use crate::mpc::{ControllerKind, EventKind, Walk, walk};
use crate::overrides::set_path;
use crate::scenario::{Scenario, ScenarioError};
use serde::{Deserialize, Serialize};
use std::time::Instant;
use toml::Value;

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// Every step walked (push-limit mode: the search finished).
    Walked,
    /// The plant fell.
    Fell,
    /// The scenario could not be built (a value out of range, no passive gait …).
    SetupError,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Walked => "walked",
            Status::Fell => "fell",
            Status::SetupError => "setup-error",
        }
    }
}

/// One episode's row. Everything but `timing` is deterministic.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    pub index: usize,
    pub scenario: String,
    pub case: String,
    /// `(key, value)` of the varied parameters.
    pub params: Vec<(String, String)>,
    pub controller: String,
    pub direction: Option<String>,
    pub status: Status,
    /// The fall, or the setup error, in one line (empty when walked).
    pub message: String,
    pub fell_step: Option<usize>,
    pub steps_walked: usize,
    /// Σ and max of the true foothold cost over the steps taken.
    pub cost_sum: f64,
    pub cost_worst: f64,
    /// `Σ (ι1 + ι2)` [N·s], `Σ ∫ τ² dt` [N²·m²·s], `Σ ½ uᵀ R u` [–].
    pub impulse_sum: f64,
    pub torque_sq_sum: f64,
    pub effort_cost: f64,
    pub replans_not_converged: usize,
    pub reactions: usize,
    /// Push-limit mode: the largest magnitude walked [N·s], whether `max`
    /// itself was walked, and the walks the search took.
    pub push_limit: Option<f64>,
    pub push_limit_reached_max: Option<bool>,
    pub push_walks: Option<usize>,
    pub timing: Timing,
}

impl EpisodeResult {
    /// Whether `self` and `other` are the same episode with the same result: every
    /// field but the wall times in `timing`, which differ between two runs of one episode.
    pub fn same_result(&self, other: &EpisodeResult) -> bool {
        let untimed = |r: &EpisodeResult| EpisodeResult {
            timing: Timing::default(),
            ..r.clone()
        };
        untimed(self) == untimed(other)
    }
}

/// Wall times [s]: not deterministic, written to `timings.csv` only.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub replan_mean_s: Option<f64>,
    pub replan_max_s: Option<f64>,
    pub wall_s: f64,
}

fn setup_message(e: &ScenarioError) -> String {
    match e {
        ScenarioError::Invalid {
            key, value, reason, ..
        } => format!("{key} = {value}: {reason}"),
        ScenarioError::Parse { key, message, .. } => {
            format!(
                "{}{message}",
                key.as_ref().map_or(String::new(), |k| format!("{k}: "))
            )
        }
        ScenarioError::Terrain { source, .. } => format!("terrain: {source}"),
        ScenarioError::Model { source, .. } => source.to_string(),
        ScenarioError::Io { message, .. } => message.clone(),
    }
}

/// One episode's run: the compass gait's walk, or the SLIP's.
enum Run {
    Walker(Box<Scenario>, Walk),
    Slip(Box<SlipScenario>, SlipEpisode<6, 4, 2>),
}

impl Run {
    fn fell(&self) -> bool {
        match self {
            Run::Walker(_, w) => matches!(w.outcome, crate::mpc::WalkOutcome::Fell { .. }),
            Run::Slip(_, ep) => ep.fell_at().is_some(),
        }
    }

    /// How the run ended, in one line.
    fn outcome(&self) -> String {
        match self {
            Run::Walker(sc, w) => w.summary(&sc.setup.settings).outcome,
            Run::Slip(_, ep) => {
                slip_outcome(ep).unwrap_or_else(|| format!("ran {} steps", ep.steps.len()))
            }
        }
    }

    /// The run's numbers into `row`.
    fn fill(&self, row: &mut EpisodeResult) {
        match self {
            Run::Walker(sc, w) => fill(row, sc, w),
            Run::Slip(sc, ep) => fill_slip(row, sc, ep),
        }
    }
}

/// Run episode `e` (with `extra` set on top of its scenario).
fn run_one(plan: &SweepPlan, e: &Episode, extra: Option<(&str, f64)>) -> Result<Run, String> {
    let mut t = plan.table_of(e)?;
    if let Some((k, v)) = extra {
        set_path(&mut t, k, Value::Float(v))?;
    }
    let text = toml::to_string(&t).map_err(|e| e.to_string())?;
    let base = &plan.bases[e.base];
    let name = &e.controller;
    let unknown = || format!("unknown controller {name}");
    if base.slip {
        let sc =
            SlipScenario::from_str(&text, &base.label, &base.dir).map_err(|e| setup_message(&e))?;
        let ep = sc.run_named(name).ok_or_else(unknown)?;
        let ep = ep.map_err(|e| e.to_string())?;
        return Ok(Run::Slip(Box::new(sc), ep));
    }
    let sc = Scenario::from_str(&text, &base.label, &base.dir).map_err(|e| setup_message(&e))?;
    let kind = ControllerKind::from_name(name, sc.footholds_first).ok_or_else(unknown)?;
    let w = walk(&sc.setup, &sc.ground, &kind, &mut |_| {}).map_err(|e| e.to_string())?;
    Ok(Run::Walker(Box::new(sc), w))
}

/// Run episode `index` of `plan`: a pure function of `(plan, index)` but for `timing`.
pub fn run_episode(plan: &SweepPlan, index: usize) -> EpisodeResult {
    let start = Instant::now();
    let e = &plan.episodes[index];
    let mut row = EpisodeResult {
        index,
        scenario: plan.bases[e.base].label.clone(),
        case: plan.cases[e.case].name.clone(),
        params: plan.cases[e.case].points[e.point]
            .iter()
            .map(|(k, v)| (k.clone(), cell(v)))
            .collect(),
        controller: e.controller.clone(),
        direction: e.direction.map(|d| d.name().to_string()),
        status: Status::Walked,
        message: String::new(),
        fell_step: None,
        steps_walked: 0,
        cost_sum: 0.0,
        cost_worst: 0.0,
        impulse_sum: 0.0,
        torque_sq_sum: 0.0,
        effort_cost: 0.0,
        replans_not_converged: 0,
        reactions: 0,
        push_limit: None,
        push_limit_reached_max: None,
        push_walks: None,
        timing: Timing::default(),
    };
    let result = match (&plan.spec.push_limit, e.direction) {
        (Some(pl), Some(d)) => {
            push_limit(plan, e, &pl.key, pl.max, pl.tolerance, pl.scan, d, &mut row)
        }
        _ => run_one(plan, e, None).map(|run| run.fill(&mut row)),
    };
    if let Err(message) = result {
        row.status = Status::SetupError;
        row.message = message;
    }
    row.timing.wall_s = start.elapsed().as_secs_f64();
    row
}

/// The walk's numbers into `row`.
fn fill(row: &mut EpisodeResult, sc: &Scenario, w: &Walk) {
    let s = w.summary(&sc.setup.settings);
    row.status = if s.fell { Status::Fell } else { Status::Walked };
    // A push that never acted is said beside the outcome, not left out.
    let missed = w
        .events
        .iter()
        .filter(|e| e.kind == EventKind::PushMissed)
        .map(|e| e.label.as_str());
    let fell = s.fell.then_some(s.outcome.as_str());
    row.message = fell
        .into_iter()
        .chain(missed)
        .collect::<Vec<_>>()
        .join("; ");
    row.fell_step = match w.outcome {
        crate::mpc::WalkOutcome::Fell { step, .. } => Some(step),
        _ => None,
    };
    row.steps_walked = s.steps_walked;
    row.cost_sum = s.total_foothold_cost;
    row.cost_worst = s.worst_foothold_cost;
    row.impulse_sum = s.impulse_total;
    row.torque_sq_sum = s.torque_sq_total;
    row.effort_cost = s.effort_cost;
    row.replans_not_converged = s.replans_not_converged;
    row.reactions = s.reactions;
    let times: Vec<f64> = w
        .steps
        .iter()
        .filter_map(|s| s.replan.as_ref().map(|r| r.time_s))
        .collect();
    if !times.is_empty() {
        row.timing.replan_mean_s = Some(times.iter().sum::<f64>() / times.len() as f64);
        row.timing.replan_max_s = Some(times.iter().copied().fold(0.0, f64::max));
    }
}

/// `fell at step N: REASON` when the SLIP run fell.
fn slip_outcome(ep: &SlipEpisode<6, 4, 2>) -> Option<String> {
    let n = ep.fell_at()?;
    let reason = &ep.steps[n].outcome;
    Some(format!(
        "fell at step {n}: {}",
        reason.strip_prefix("fell: ").unwrap_or(reason)
    ))
}

/// The SLIP run's numbers into `row`: no impulses or hip torques; the
/// effort is the cost's control term `Σ ½ (u − u_ref)ᵀ diag(r) (u − u_ref)`
/// over the steps completed.
fn fill_slip(row: &mut EpisodeResult, sc: &SlipScenario, ep: &SlipEpisode<6, 4, 2>) {
    let fell_at = ep.fell_at();
    row.status = if fell_at.is_some() {
        Status::Fell
    } else {
        Status::Walked
    };
    row.fell_step = fell_at;
    row.message = slip_outcome(ep).unwrap_or_default();
    row.steps_walked = ep.steps.len() - usize::from(fell_at.is_some());
    (row.cost_sum, row.cost_worst) = ep.foothold_costs();
    let p = &sc.problem;
    let done = ep.steps.iter().filter(|s| s.x_next.is_some());
    row.effort_cost = done
        .map(|s| {
            let d = s.u - p.u_ref;
            0.5 * d.component_mul(&d).dot(&p.r)
        })
        .sum();
    row.replans_not_converged = ep
        .steps
        .iter()
        .filter(|s| {
            s.status
                .is_some_and(|st| st != crate::ilqr::Status::Converged)
        })
        .count();
    let times: Vec<f64> = ep
        .steps
        .iter()
        .filter(|s| s.status.is_some())
        .map(|s| s.replan_s)
        .collect();
    if !times.is_empty() {
        row.timing.replan_mean_s = Some(times.iter().sum::<f64>() / times.len() as f64);
        row.timing.replan_max_s = Some(times.iter().copied().fold(0.0, f64::max));
    }
}

/// The push limit: the magnitudes `max · i / scan` walked in order up to
/// the first that falls, then bisection between it and the last walked (or
/// 0). The row's walk numbers are those of the largest magnitude walked
/// below the first fall; its message is how the smallest magnitude that
/// fell, fell. A fall between two walked grid points below the limit is not
/// excluded; a fall at a grid point is.
#[allow(clippy::too_many_arguments)]
fn push_limit(
    plan: &SweepPlan,
    e: &Episode,
    key: &str,
    max: f64,
    tolerance: f64,
    scan: usize,
    d: Direction,
    row: &mut EpisodeResult,
) -> Result<(), String> {
    let mut walks = 0;
    let mut attempt = |magnitude: f64| -> Result<Run, String> {
        walks += 1;
        run_one(plan, e, Some((key, d.sign() * magnitude)))
    };
    let mut best: Option<Run> = None;
    let (mut lo, mut hi, mut fail_message) = (0.0, None, String::new());
    for i in 1..=scan {
        let magnitude = max * i as f64 / scan as f64;
        let run = attempt(magnitude)?;
        if run.fell() {
            (hi, fail_message) = (Some(magnitude), run.outcome());
            break;
        }
        (lo, best) = (magnitude, Some(run));
    }
    let Some(mut hi) = hi else {
        if let Some(run) = &best {
            run.fill(row);
        }
        row.push_limit = Some(max);
        row.push_limit_reached_max = Some(true);
        row.push_walks = Some(walks);
        return Ok(());
    };
    if best.is_none() {
        let run = attempt(0.0)?;
        if run.fell() {
            hi = 0.0;
            fail_message = run.outcome();
        }
        best = Some(run);
    }
    while hi - lo > tolerance {
        let mid = 0.5 * (lo + hi);
        let run = attempt(mid)?;
        if run.fell() {
            hi = mid;
            fail_message = run.outcome();
        } else {
            lo = mid;
            best = Some(run);
        }
    }
    if let Some(run) = &best {
        run.fill(row);
    }
    // The row reports the search, not the walk at `lo`: its status says whether it walked at 0.
    row.message = format!("at {:.3} N·s: {fail_message}", hi);
    row.push_limit = Some(lo);
    row.push_limit_reached_max = Some(false);
    row.push_walks = Some(walks);
    Ok(())
}
