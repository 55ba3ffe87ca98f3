//! `stepwise walk`: the unified MPC walking a scenario (with `--compare`,
//! also the baselines unified-h1, footholds-first, footholds-first-lqr and
//! passive on the same plant,
//! terrain and disturbances). Everything is computed in memory first, then
//! written as one set ([`write_set_atomic`]): every file goes to a temporary
//! file in the folder and all are renamed only when all were written, so an
//! error leaves the folder as it was, never half-written.
//!
//! A walk whose planner never produced a plan is still a result: its files
//! are written (they show what happened), and then `walk` exits 1 with a
//! message saying so.
//!
//! Outputs in `--out` (default `out/`): `steps.csv`, `trajectory.csv`,
//! `plans.csv`, `iterations.csv`, `summary.json`, `report.html` — the same
//! scenario gives the same bytes — and `timings.csv` (wall times of the
//! replans; the only non-deterministic file).

use super::util::{Source, z};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::path::PathBuf;
use stepwise::ilqr::Status;
use stepwise::mpc::{ControllerKind, Ground, StepLog, WalkSummary, walk};
use stepwise::output::write_set_atomic;
use stepwise::report::walk_files::walk_files;
use stepwise::scenario::{DEFAULT, Scenario};

#[derive(Args)]
pub struct WalkArgs {
    /// Scenario TOML file. Default: the embedded default scenario.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Output folder. Its files are written all together or not at all; a
    /// walk whose planner never produced a plan is written, then exits 1.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Also run the baselines (unified-h1, footholds-first, footholds-first-lqr,
    /// passive) and print a comparison.
    #[arg(long)]
    compare: bool,
    /// The controllers to run, comma-separated (overrides --compare): unified,
    /// unified-h1, footholds-first, footholds-first-lqr, passive.
    #[arg(long, value_delimiter = ',')]
    controllers: Vec<String>,
    /// No progress bar and no per-step table (the summary is still printed).
    #[arg(long)]
    quiet: bool,
    /// The legged system. Default: the scenario's (`[model] kind = "slip"`
    /// runs the SLIP, otherwise the compass gait); one that contradicts the
    /// scenario's kind is an error.
    #[arg(long, value_enum)]
    model: Option<super::gait::ModelKind>,
    /// Set a scenario key before the walk (repeatable): `--set plant.l=0.95`,
    /// `--set pushes[0].impulse=-3`, `--set seed=3`. The value is read as TOML,
    /// else as a string; the key must be one the scenario format accepts.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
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

fn e(err: impl std::fmt::Display) -> String {
    err.to_string()
}

pub fn run(args: WalkArgs) -> Result<(), String> {
    let (src, slip) = Source::for_model(
        args.scenario.as_deref(),
        args.model,
        (DEFAULT, "<default>"),
        &args.set,
    )?;
    if slip {
        if !args.controllers.is_empty() {
            return Err(
                "--controllers: the SLIP runs its footstep MPC (with --compare: and the lqr and neutral baselines)"
                    .into(),
            );
        }
        return super::slip::walk(&src, &args.out, args.quiet, args.compare);
    }
    super::util::check_out_dir(&args.out)?;
    let sc = Scenario::from_str(&src.text, &src.file, &src.dir).map_err(|err| src.error(err))?;
    let names: Vec<&str> = if !args.controllers.is_empty() {
        args.controllers.iter().map(String::as_str).collect()
    } else if args.compare {
        ControllerKind::NAMES.to_vec()
    } else {
        vec!["unified"]
    };
    if let Some((i, n)) = names
        .iter()
        .enumerate()
        .find(|(i, n)| names[..*i].contains(n))
    {
        return Err(format!(
            "--controllers: {n} is given twice (entries {} and {}); each controller runs once",
            names.iter().position(|m| m == n).unwrap_or(0) + 1,
            i + 1
        ));
    }
    let kinds = names
        .iter()
        .map(|n| {
            ControllerKind::from_name(n, sc.footholds_first).ok_or_else(|| {
                format!(
                    "--controllers {n}: unknown controller (one of {})",
                    ControllerKind::NAMES.join(", ")
                )
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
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
    let (summaries, files) = walk_files(&sc, &walks).map_err(e)?;

    // All files or none: a failure leaves `--out` as it was.
    write_set_atomic(&args.out, &files).map_err(e)?;

    print_summary(&summaries);
    for w in &walks {
        for ev in w.events.iter().filter(|ev| ev.kind.missed()) {
            println!("note: {}: step {}: {}", w.controller, ev.step, ev.label);
        }
    }
    println!(
        "wrote {}/{{steps,trajectory,plans,iterations,timings}}.csv, summary.json, report.html",
        args.out.display()
    );
    match summaries.iter().find(|s| s.never_planned()) {
        Some(s) => Err(format!(
            "{}: the planner produced no plan in any of its {} replans (every start fell in its model); the files in {} show the walk",
            s.controller,
            s.replans,
            args.out.display()
        )),
        None => Ok(()),
    }
}

pub fn print_summary(summaries: &[WalkSummary]) {
    println!();
    println!(
        "{:<20} {:>6} {:>10} {:>10} {:>10} {:>12} {:>9} {:>6}  outcome",
        "controller", "steps", "Σ cost", "worst", "Σ ι [N·s]", "Σ∫τ² [N²m²s]", "recovery", "iter"
    );
    for s in summaries {
        println!(
            "{:<20} {:>6} {:>10.4} {:>10.4} {:>10.3} {:>12.3} {:>9} {:>6}  {}",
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
