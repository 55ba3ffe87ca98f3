//! `stepwise walk`: the unified MPC walking a scenario (with `--compare`,
//! also the passive and footholds-first baselines on the same plant,
//! terrain and disturbances). Everything is computed in memory first, then
//! written atomically, so an error leaves nothing half-written.
//!
//! Outputs in `--out` (default `out/`): `steps.csv`, `trajectory.csv`,
//! `plans.csv`, `iterations.csv`, `summary.json`, `report.html` — the same
//! scenario gives the same bytes — and `timings.csv` (wall times of the
//! replans; the only non-deterministic file).

use super::util::z;
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use std::path::{Path, PathBuf};
use stepwise::ilqr::Status;
use stepwise::mpc::{ControllerKind, Ground, StepLog, Walk, WalkSummary, walk};
use stepwise::output::{csv_bytes, write_atomic};
use stepwise::report::{
    self, Disturbance, Foothold, Frame, ModelInfo, Plan, ReportData, RunData, Series,
    TerrainProfile,
};
use stepwise::scenario::Scenario;
use stepwise::terrain::TerrainMap;

#[derive(Args)]
pub struct WalkArgs {
    /// Scenario TOML file. Default: the embedded default scenario.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Also run the passive and footholds-first baselines and print a comparison.
    #[arg(long)]
    compare: bool,
    /// No progress bar and no per-step table (the summary is still printed).
    #[arg(long)]
    quiet: bool,
}

pub fn load(scenario: &Option<PathBuf>) -> Result<Scenario, String> {
    match scenario {
        Some(p) => Scenario::load(p),
        None => Scenario::default_scenario(),
    }
    .map_err(|e| e.to_string())
}

#[derive(Serialize)]
struct StepRow<'a> {
    controller: &'a str,
    step: usize,
    t_start: f64,
    duration: f64,
    theta_st: f64,
    dtheta_st: f64,
    dtheta_sw: f64,
    p: f64,
    meas_theta_st: f64,
    meas_dtheta_st: f64,
    meas_dtheta_sw: f64,
    meas_p: f64,
    i1: f64,
    i2: f64,
    kp1: f64,
    kp2: f64,
    kd1: f64,
    kd2: f64,
    foothold: f64,
    foothold_cost: f64,
    energy: f64,
    energy_deviation: f64,
    deviation: f64,
    torque_sq: f64,
    outcome: &'a str,
    status: String,
    iterations: Option<usize>,
    plan_cost: Option<f64>,
    cold_restart: Option<bool>,
    /// In-step reaction to a push: when the new gains act [s after the
    /// impact] and the gains applied from then on (empty without one).
    reaction_time: Option<f64>,
    reaction_kp1: Option<f64>,
    reaction_kp2: Option<f64>,
    reaction_kd1: Option<f64>,
    reaction_kd2: Option<f64>,
}

#[derive(Serialize)]
struct TrajRow<'a> {
    controller: &'a str,
    t: f64,
    step: usize,
    stance_toe: f64,
    theta_st: f64,
    theta_sw: f64,
    dtheta_st: f64,
    dtheta_sw: f64,
}

#[derive(Serialize)]
struct PlanRow<'a> {
    controller: &'a str,
    step: usize,
    /// Predicted stance toe of step `step + k`.
    k: usize,
    foothold: f64,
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

/// A replan's status in the console table: the iteration cap of a
/// real-time-iteration scenario is its budget, not a failure.
fn console_status(status: Status) -> String {
    match status {
        Status::MaxIterations => "budget used".into(),
        other => format!("{other:?}"),
    }
}

/// What else happened at this step, for the console table.
fn step_marks(sc: &Scenario, s: &StepLog) -> String {
    let mut marks = String::new();
    if sc.ground.reveals().iter().any(|(k, _)| *k == s.step) {
        marks.push_str(" [map update]");
    }
    if sc.setup.disturbances.slips_at(s.step).next().is_some() {
        marks.push_str(" [slip]");
    }
    if sc.setup.disturbances.push_at(s.step).is_some() {
        marks.push_str(" [push]");
    }
    if s.reaction.as_ref().is_some_and(|r| r.changed()) {
        marks.push_str(" [in-step reaction]");
    }
    marks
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
        t_start: s.t_start,
        duration: s.duration,
        theta_st: s.x[0],
        dtheta_st: s.x[1],
        dtheta_sw: s.x[2],
        p: s.x[3],
        meas_theta_st: s.x_measured[0],
        meas_dtheta_st: s.x_measured[1],
        meas_dtheta_sw: s.x_measured[2],
        meas_p: s.x_measured[3],
        i1: s.u[0],
        i2: s.u[1],
        kp1: s.u[2],
        kp2: s.u[3],
        kd1: s.u[4],
        kd2: s.u[5],
        foothold: s.foothold,
        foothold_cost: s.foothold_cost,
        energy: s.energy,
        energy_deviation: s.energy_deviation,
        deviation: s.deviation,
        torque_sq: s.torque_sq,
        outcome: &s.outcome,
        status: status_name(s),
        iterations: s.replan.as_ref().map(|r| r.iterations),
        plan_cost: s.replan.as_ref().map(|r| r.cost),
        cold_restart: s.replan.as_ref().map(|r| r.cold_restart),
        reaction_time: s.reaction.as_ref().map(|r| r.time),
        reaction_kp1: s.reaction.as_ref().map(|r| r.u[2]),
        reaction_kp2: s.reaction.as_ref().map(|r| r.u[3]),
        reaction_kd1: s.reaction.as_ref().map(|r| r.u[4]),
        reaction_kd2: s.reaction.as_ref().map(|r| r.u[5]),
    })
}

fn e(err: impl std::fmt::Display) -> String {
    err.to_string()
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
fn terrain_profile(m: &TerrainMap) -> TerrainProfile {
    let (s, c) = (m.s(), m.costs());
    let stride = s.len().div_ceil(3000).max(1);
    TerrainProfile {
        s: s.iter().step_by(stride).copied().collect(),
        cost: c.iter().step_by(stride).copied().collect(),
    }
}

pub fn run(args: WalkArgs) -> Result<(), String> {
    super::util::check_out_dir(&args.out)?;
    let sc = load(&args.scenario)?;
    let kinds = if args.compare {
        vec![
            ControllerKind::Unified,
            ControllerKind::FootholdsFirst(sc.footholds_first),
            ControllerKind::Passive,
        ]
    } else {
        vec![ControllerKind::Unified]
    };
    let steps = sc.setup.settings.steps;
    let mut walks = Vec::new();
    for kind in &kinds {
        let bar = if args.quiet {
            ProgressBar::hidden()
        } else {
            let b = ProgressBar::with_draw_target(Some(steps as u64), ProgressDrawTarget::stderr());
            b.set_style(
                ProgressStyle::with_template("{prefix:>16} [{bar:30}] {pos}/{len} {msg}")
                    .map_err(e)?
                    .progress_chars("=> "),
            );
            b.set_prefix(kind.name());
            b
        };
        if !args.quiet && kinds.len() == 1 {
            println!(
                "{:>4} {:>8} {:>9} {:>9} {:>7} {:>7} {:>8} {:>8} {:>5} {:>9}  status",
                "step", "t [s]", "foothold", "cost", "ι1", "ι2", "kp1", "kd1", "iter", "ms"
            );
        }
        let quiet = args.quiet || kinds.len() > 1;
        let w = walk(&sc.setup, &sc.ground, kind, &mut |s: &StepLog| {
            bar.inc(1);
            bar.set_message(format!("foothold cost {:.3}", s.foothold_cost));
            if !quiet {
                let (it, ms, st) = s.replan.as_ref().map_or((String::new(), String::new(), String::new()), |r| {
                    (r.iterations.to_string(), format!("{:.2}", r.time_s * 1e3), console_status(r.status))
                });
                let marks = step_marks(&sc, s);
                bar.suspend(|| {
                    println!(
                        "{:>4} {:>8.3} {:>9.4} {:>9.4} {:>7.3} {:>7.3} {:>8.2} {:>8.2} {:>5} {:>9}  {}{}{}",
                        s.step, z(s.t_start, 3), z(s.foothold, 4), z(s.foothold_cost, 4), z(s.u[0], 3), z(s.u[1], 3), z(s.u[2], 2), z(s.u[4], 2), it, ms, st,
                        marks,
                        if s.outcome == "impact" { String::new() } else { format!(" {}", s.outcome) }
                    )
                });
            }
        })
        .map_err(e)?;
        bar.finish_and_clear();
        walks.push(w);
    }
    let summaries: Vec<WalkSummary> = walks
        .iter()
        .map(|w| w.summary(&sc.setup.settings, &sc.setup.disturbances))
        .collect();

    // Everything in memory first.
    let steps_csv = csv_bytes(walks.iter().flat_map(step_rows)).map_err(e)?;
    let traj_csv = csv_bytes(walks.iter().flat_map(|w| {
        w.samples.iter().map(move |s| TrajRow {
            controller: &w.controller,
            t: s.t,
            step: s.step,
            stance_toe: s.stance_toe,
            theta_st: s.q[0],
            theta_sw: s.q[1],
            dtheta_st: s.q[2],
            dtheta_sw: s.q[3],
        })
    }))
    .map_err(e)?;
    let plans_csv = csv_bytes(walks.iter().flat_map(|w| {
        w.plans.iter().flat_map(move |(n, f)| {
            f.iter().enumerate().map(move |(k, &foothold)| PlanRow {
                controller: &w.controller,
                step: *n,
                k,
                foothold,
            })
        })
    }))
    .map_err(e)?;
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
    )
    .map_err(e)?;
    let timing_csv = csv_bytes(walks.iter().flat_map(|w| {
        w.steps.iter().filter_map(move |s| {
            s.replan.as_ref().map(|r| TimingRow {
                controller: &w.controller,
                step: s.step,
                iterations: r.iterations,
                replan_s: r.time_s,
            })
        })
    }))
    .map_err(e)?;
    let summary_json = serde_json::to_vec_pretty(&serde_json::json!({
        "scenario": sc.spec.name,
        "file": sc.file,
        "seed": sc.spec.seed,
        "steps": steps,
        "horizon": sc.setup.settings.horizon,
        "runs": summaries,
    }))
    .map_err(e)?;
    let params = sc.setup.walker.model().params();
    let data = ReportData {
        title: format!("stepwise walk — {} ({} steps)", sc.spec.name, steps),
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
                for d in run.disturbances.iter_mut().filter(|d| d.kind == "obstacle") {
                    d.s = sc.ground.update_position(d.step);
                }
                run
            })
            .collect(),
    };
    let html = report::render_html(&data).map_err(e)?;

    std::fs::create_dir_all(&args.out).map_err(|err| format!("{}: {err}", args.out.display()))?;
    let write = |name: &str, bytes: &[u8]| -> Result<(), String> {
        let path: PathBuf = Path::new(&args.out).join(name);
        write_atomic(&path, bytes).map_err(|err| format!("{}: {err}", path.display()))
    };
    write("steps.csv", &steps_csv)?;
    write("trajectory.csv", &traj_csv)?;
    write("plans.csv", &plans_csv)?;
    write("iterations.csv", &iter_csv)?;
    write("timings.csv", &timing_csv)?;
    write("summary.json", &summary_json)?;
    write("report.html", html.as_bytes())?;

    print_summary(&summaries);
    println!(
        "wrote {}/{{steps,trajectory,plans,iterations,timings}}.csv, summary.json, report.html",
        args.out.display()
    );
    match summaries.iter().find(|s| s.never_planned()) {
        Some(s) => Err(format!(
            "{}: the planner produced no plan in any of its {} replans (every start fell in its model)",
            s.controller, s.replans
        )),
        None => Ok(()),
    }
}

pub fn print_summary(summaries: &[WalkSummary]) {
    println!();
    println!(
        "{:<16} {:>6} {:>10} {:>10} {:>10} {:>12} {:>9} {:>6}  outcome",
        "controller", "steps", "Σ cost", "worst", "Σ ι [N·s]", "Σ∫τ² [N²m²s]", "recovery", "iter"
    );
    for s in summaries {
        println!(
            "{:<16} {:>6} {:>10.4} {:>10.4} {:>10.3} {:>12.3} {:>9} {:>6}  {}",
            s.controller,
            s.steps_walked,
            s.total_foothold_cost,
            s.worst_foothold_cost,
            s.impulse_total,
            s.torque_sq_total,
            s.recovery_steps.map_or("—".into(), |r| r.to_string()),
            s.mean_iterations.map_or("—".into(), |m| format!("{m:.2}")),
            s.outcome
        );
    }
}
