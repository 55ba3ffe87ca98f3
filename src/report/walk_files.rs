//! The files of `stepwise walk` and `stepwise plan` as bytes, so that the
//! command line and the Python bindings write the same columns and the same
//! bytes for the same scenario.
//!
//! [`walk_files`]: `steps.csv`, `trajectory.csv`, `plans.csv`,
//! `iterations.csv`, `timings.csv` (wall times of the replans, the only
//! non-deterministic file), `summary.json`, `report.html`, from the walks of
//! one scenario (one per controller). [`plan_files`]: `footholds.csv`,
//! `iterations.csv`, `steps.csv`, `plan.json` of one open-loop plan.
//! Units are those of the log ([`crate::mpc`]): angles [rad], rates
//! [rad/s], positions along the ramp [m], times [s], impulses [N·s]; each
//! column with a unit names it as a suffix (`theta_st_rad`, `foothold_m`,
//! `i1_N_s`, `kp1_N_m_per_rad`; `docs/report.md`). Step `n` begins at
//! touchdown `n`; `foothold_m` of step `n` is its stance toe, `p_m` the
//! section state's toe just before that touchdown (the foothold of step
//! `n − 1`).

use crate::mpc::{StepLog, Walk, WalkSummary};
use crate::output::{csv_bytes, json_bytes};
use crate::paper::PlanExperiment;
use crate::report::{
    self, Disturbance, Foothold, Frame, ModelInfo, Plan, ReportData, ReportError, RunData, Series,
    TerrainProfile,
};
use crate::scenario::Scenario;
use crate::terrain::TerrainMap;
use serde::Serialize;

/// Why the files could not be made (never expected for a finished walk:
/// every number in the log is finite).
#[derive(Debug, thiserror::Error)]
pub enum FilesError {
    #[error("cannot write CSV: {0}")]
    Csv(#[from] csv::Error),
    #[error("cannot write JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error(transparent)]
    Report(#[from] ReportError),
}

/// Named files, in the order the command line writes them.
pub type Files = Vec<(&'static str, Vec<u8>)>;

/// The names of the walk files, in the order [`walk_files`] returns them.
pub const WALK_FILES: [&str; 7] = [
    "steps.csv",
    "trajectory.csv",
    "plans.csv",
    "iterations.csv",
    "timings.csv",
    "summary.json",
    "report.html",
];

/// One row of `steps.csv`: step `n` begins at touchdown `n` (`t_start`);
/// `x` is the section state just before that touchdown, so `p_m` is the
/// trailing toe (the foothold of step `n − 1`) and `foothold_m` the stance
/// toe of step `n` (`p_m` + the step length).
#[derive(Serialize)]
#[allow(non_snake_case)] // column names carry SI unit symbols (N, J)
struct StepRow<'a> {
    controller: &'a str,
    step: usize,
    t_start_s: f64,
    duration_s: f64,
    theta_st_rad: f64,
    dtheta_st_rad_per_s: f64,
    dtheta_sw_rad_per_s: f64,
    p_m: f64,
    meas_theta_st_rad: f64,
    meas_dtheta_st_rad_per_s: f64,
    meas_dtheta_sw_rad_per_s: f64,
    meas_p_m: f64,
    i1_N_s: f64,
    i2_N_s: f64,
    kp1_N_m_per_rad: f64,
    kp2_N_m_per_rad: f64,
    kd1_N_m_s_per_rad: f64,
    kd2_N_m_s_per_rad: f64,
    foothold_m: f64,
    foothold_cost: f64,
    energy_J: f64,
    energy_deviation_J: f64,
    /// max of `|x − x_ref|` over `θst, θ̇st, θ̇sw`: rad and rad/s mixed.
    deviation: f64,
    torque_sq_N2_m2_s: f64,
    outcome: &'a str,
    status: String,
    iterations: Option<usize>,
    plan_cost: Option<f64>,
    cold_restart: Option<bool>,
    /// The safety filter (`mpc::robust`): sigma models walked, how many the
    /// plan's control and the committed one survived, and the blend toward
    /// the passive tracker committed (0 = the plan's; empty for `u = 0`).
    safety_models: Option<usize>,
    safety_survived_plan: Option<usize>,
    safety_survived: Option<usize>,
    safety_alpha: Option<f64>,
    /// The global foothold search (`foothold_search`): it ran, its
    /// candidate's plan won, the iLQR iterations it spent.
    global_triggered: Option<bool>,
    global_won: Option<bool>,
    global_iterations: Option<usize>,
    /// In-step reaction to a push: when the new gains act [s after the
    /// impact] and the gains applied from then on (empty without one).
    reaction_time_s: Option<f64>,
    reaction_kp1_N_m_per_rad: Option<f64>,
    reaction_kp2_N_m_per_rad: Option<f64>,
    reaction_kd1_N_m_s_per_rad: Option<f64>,
    reaction_kd2_N_m_s_per_rad: Option<f64>,
}

/// One row of `trajectory.csv`; `foothold_m` is the stance toe of `step`.
#[derive(Serialize)]
struct TrajRow<'a> {
    controller: &'a str,
    t_s: f64,
    step: usize,
    foothold_m: f64,
    theta_st_rad: f64,
    theta_sw_rad: f64,
    dtheta_st_rad_per_s: f64,
    dtheta_sw_rad_per_s: f64,
}

#[derive(Serialize)]
struct PlanRow<'a> {
    controller: &'a str,
    step: usize,
    /// Predicted stance toe (foothold) of step `step + k`.
    k: usize,
    foothold_m: f64,
}

#[derive(Serialize)]
struct IterRow {
    step: usize,
    iteration: usize,
    cost: f64,
    terrain_cost: f64,
    step_size: f64,
    mu: f64,
    expected_reduction: f64,
}

#[derive(Serialize)]
struct TimingRow<'a> {
    controller: &'a str,
    step: usize,
    iterations: usize,
    replan_s: f64,
}

fn status_name(s: &StepLog) -> String {
    s.replan
        .as_ref()
        .map(|r| format!("{:?}", r.status))
        .unwrap_or_default()
}

fn step_rows<'a>(w: &'a Walk) -> impl Iterator<Item = StepRow<'a>> {
    w.steps.iter().map(move |s| StepRow {
        controller: &w.controller,
        step: s.step,
        t_start_s: s.t_start,
        duration_s: s.duration,
        theta_st_rad: s.x[0],
        dtheta_st_rad_per_s: s.x[1],
        dtheta_sw_rad_per_s: s.x[2],
        p_m: s.x[3],
        meas_theta_st_rad: s.x_measured[0],
        meas_dtheta_st_rad_per_s: s.x_measured[1],
        meas_dtheta_sw_rad_per_s: s.x_measured[2],
        meas_p_m: s.x_measured[3],
        i1_N_s: s.u[0],
        i2_N_s: s.u[1],
        kp1_N_m_per_rad: s.u[2],
        kp2_N_m_per_rad: s.u[3],
        kd1_N_m_s_per_rad: s.u[4],
        kd2_N_m_s_per_rad: s.u[5],
        foothold_m: s.foothold,
        foothold_cost: s.foothold_cost,
        energy_J: s.energy,
        energy_deviation_J: s.energy_deviation,
        deviation: s.deviation,
        torque_sq_N2_m2_s: s.torque_sq,
        outcome: &s.outcome,
        status: status_name(s),
        iterations: s.replan.as_ref().map(|r| r.iterations),
        plan_cost: s.replan.as_ref().map(|r| r.cost),
        cold_restart: s.replan.as_ref().map(|r| r.cold_restart),
        safety_models: safety(s).map(|c| c.models),
        safety_survived_plan: safety(s).map(|c| c.survived_plan),
        safety_survived: safety(s).map(|c| c.survived),
        safety_alpha: safety(s).and_then(|c| c.alpha),
        global_triggered: s.replan.as_ref().map(|r| r.global.triggered),
        global_won: s.replan.as_ref().map(|r| r.global.won),
        global_iterations: s.replan.as_ref().map(|r| r.global.iterations),
        reaction_time_s: s.reaction.as_ref().map(|r| r.time),
        reaction_kp1_N_m_per_rad: s.reaction.as_ref().map(|r| r.u[2]),
        reaction_kp2_N_m_per_rad: s.reaction.as_ref().map(|r| r.u[3]),
        reaction_kd1_N_m_s_per_rad: s.reaction.as_ref().map(|r| r.u[4]),
        reaction_kd2_N_m_s_per_rad: s.reaction.as_ref().map(|r| r.u[5]),
    })
}

fn safety(s: &crate::mpc::StepLog) -> Option<crate::mpc::SafetyCheck> {
    s.replan.as_ref()?.safety
}

/// The report's run for one walk.
pub fn run_data(w: &Walk, summary: &WalkSummary) -> RunData {
    let mut frames: Vec<Frame> = w
        .samples
        .iter()
        .map(|s| Frame {
            t: s.t,
            step: s.step,
            stance_toe_s: s.stance_toe,
            theta_st: s.q[0],
            theta_sw: s.q[1],
        })
        .collect();
    if frames.is_empty() {
        frames.push(Frame {
            t: 0.0,
            step: 0,
            stance_toe_s: 0.0,
            theta_st: 0.0,
            theta_sw: 0.0,
        });
    }
    let footholds = w
        .steps
        .iter()
        .map(|s| Foothold {
            step: s.step,
            s: s.foothold,
            cost: s.foothold_cost,
        })
        .collect();
    let plans = w
        .plans
        .iter()
        .map(|(n, f)| Plan {
            step: *n,
            footholds: f.iter().skip(1).copied().collect(),
        })
        .collect();
    let xs: Vec<f64> = w.steps.iter().map(|s| s.step as f64).collect();
    let series = |name: &str, unit: &str, f: &dyn Fn(&StepLog) -> f64| Series {
        name: name.into(),
        unit: unit.into(),
        x: xs.clone(),
        y: w.steps.iter().map(f).collect(),
    };
    let fmt = |v: f64| format!("{v:.4}");
    let mut summary_rows = vec![
        ("steps walked".into(), summary.steps_walked.to_string()),
        (
            "total foothold cost".into(),
            fmt(summary.total_foothold_cost),
        ),
        (
            "worst foothold cost".into(),
            fmt(summary.worst_foothold_cost),
        ),
        (
            "toe impulses Σ(ι1+ι2) [N·s]".into(),
            fmt(summary.impulse_total),
        ),
        (
            "hip effort Σ∫τ² dt [N²m²s]".into(),
            fmt(summary.torque_sq_total),
        ),
        (
            "recovery steps after push".into(),
            summary.recovery_steps.map_or("—".into(), |r| r.to_string()),
        ),
        (
            "max deviation [rad, rad/s]".into(),
            fmt(summary.max_deviation),
        ),
    ];
    if let Some(m) = summary.mean_iterations {
        summary_rows.push(("mean iLQR iterations".into(), format!("{m:.2}")));
    }
    RunData {
        name: w.controller.clone(),
        outcome: summary.outcome.clone(),
        fell: summary.fell,
        frames,
        footholds,
        plans,
        disturbances: w
            .events
            .iter()
            .map(|e| Disturbance {
                step: e.step,
                t: e.t,
                kind: e.kind.name().into(),
                magnitude: e.magnitude,
                label: e.label.clone(),
                s: None,
            })
            .collect(),
        series: vec![
            series("foothold cost", "-", &|s| s.foothold_cost),
            series("deviation from passive", "rad, rad/s", &|s| s.deviation),
            series("energy deviation", "J", &|s| s.energy_deviation),
            series("toe impulses ι1 + ι2", "N·s", &|s| s.u[0] + s.u[1]),
            series("hip effort ∫τ² dt", "N²m²s", &|s| s.torque_sq),
        ],
        summary: summary_rows,
    }
}

/// The true cost map as the report draws it: at most about 3000 of its points.
pub(crate) fn terrain_profile(m: &TerrainMap) -> TerrainProfile {
    let (s, c) = (m.s(), m.costs());
    let stride = s.len().div_ceil(3000).max(1);
    TerrainProfile {
        s: s.iter().step_by(stride).copied().collect(),
        cost: c.iter().step_by(stride).copied().collect(),
    }
}

/// The summaries and files of the walks of `sc` (one per controller, in
/// the order run; `iterations.csv` holds the unified controller's replans).
pub fn walk_files(sc: &Scenario, walks: &[Walk]) -> Result<(Vec<WalkSummary>, Files), FilesError> {
    let summaries: Vec<WalkSummary> = walks
        .iter()
        .map(|w| w.summary(&sc.setup.settings))
        .collect();
    // Everything in memory first.
    let steps_csv = csv_bytes(walks.iter().flat_map(step_rows))?;
    let traj_csv = csv_bytes(walks.iter().flat_map(|w| {
        w.samples.iter().map(move |s| TrajRow {
            controller: &w.controller,
            t_s: s.t,
            step: s.step,
            foothold_m: s.stance_toe,
            theta_st_rad: s.q[0],
            theta_sw_rad: s.q[1],
            dtheta_st_rad_per_s: s.q[2],
            dtheta_sw_rad_per_s: s.q[3],
        })
    }))?;
    let plans_csv = csv_bytes(walks.iter().flat_map(|w| {
        w.plans.iter().flat_map(move |(n, f)| {
            f.iter().enumerate().map(move |(k, &foothold_m)| PlanRow {
                controller: &w.controller,
                step: *n,
                k,
                foothold_m,
            })
        })
    }))?;
    let iter_csv = csv_bytes(
        walks
            .iter()
            .filter(|w| w.controller == "unified")
            .flat_map(|w| {
                w.steps.iter().flat_map(|s| {
                    s.replan.iter().flat_map(move |r| {
                        r.history.iter().enumerate().map(move |(i, it)| IterRow {
                            step: s.step,
                            iteration: i + 1,
                            cost: it.cost,
                            terrain_cost: it.terrain_cost,
                            step_size: it.step_size,
                            mu: it.mu,
                            expected_reduction: it.expected_reduction,
                        })
                    })
                })
            }),
    )?;
    let timing_csv = csv_bytes(walks.iter().flat_map(|w| {
        w.steps.iter().filter_map(move |s| {
            s.replan.as_ref().map(|r| TimingRow {
                controller: &w.controller,
                step: s.step,
                iterations: r.iterations,
                replan_s: r.time_s,
            })
        })
    }))?;
    let summary_json = json_bytes(&serde_json::json!({
        "scenario": sc.spec.name,
        "file": sc.file,
        "seed": sc.spec.seed,
        "steps": sc.setup.settings.steps,
        "horizon": sc.setup.settings.horizon,
        "runs": summaries,
    }))?;
    let params = sc.setup.walker.model().params();
    let data = ReportData {
        title: format!(
            "stepwise walk — {} ({} steps)",
            sc.spec.name, sc.setup.settings.steps
        ),
        model: ModelInfo {
            leg_length_m: params.l,
            slope_rad: params.slope,
            hip_mass_kg: params.mh,
            leg_mass_kg: params.m,
            leg_mass_from_hip_m: params.b,
        },
        terrain: terrain_profile(sc.ground.truth()),
        runs: walks
            .iter()
            .zip(&summaries)
            .map(|(w, s)| {
                let mut run = run_data(w, s);
                // Obstacle markers at the updated feature, not at the walker.
                for d in run.disturbances.iter_mut().filter(|d| d.kind == "obstacle") {
                    d.s = sc.ground.update_position(d.step);
                }
                run
            })
            .collect(),
    };
    let html = report::render_html(&data)?;
    let files = WALK_FILES
        .into_iter()
        .zip([
            steps_csv,
            traj_csv,
            plans_csv,
            iter_csv,
            timing_csv,
            summary_json,
            html.into_bytes(),
        ])
        .collect();
    Ok((summaries, files))
}

/// The files of one open-loop plan of `sc` (no timings, so the bytes are
/// reproducible).
pub fn plan_files(sc: &Scenario, ex: &PlanExperiment) -> Result<Files, FilesError> {
    let plan = &ex.plan;
    let json = json_bytes(&serde_json::json!({
        "scenario": sc.spec.name,
        "file": sc.file,
        "horizon": sc.setup.settings.horizon,
        "status": format!("{:?}", plan.status),
        "iterations": plan.iterations,
        "footholds_settled_after": plan.footholds_settled_after,
        "nominal_terrain_cost": ex.nominal_terrain_cost,
        "optimised_terrain_cost": ex.optimised_terrain_cost,
        "final_deviation": ex.final_deviation,
        "cost": plan.history.last().map(|h| h.cost),
    }))?;
    Ok(vec![
        ("footholds.csv", csv_bytes(&ex.footholds)?),
        ("iterations.csv", csv_bytes(&ex.iterations)?),
        ("steps.csv", csv_bytes(&ex.steps)?),
        ("plan.json", json),
    ])
}
