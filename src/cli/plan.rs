//! `stepwise plan`: one open-loop plan of the paper's 10-step experiment
//! (Fig. 7–8) or of any scenario: nominal vs optimised footholds after every
//! iteration, cost per iteration, deviation and energy per step.
//!
//! Outputs in `--out` (default `out/plan/`), written atomically after
//! everything is computed: `footholds.csv` (iteration, step, foothold, true
//! terrain cost; iteration 0 = passive nominal), `iterations.csv`,
//! `steps.csv` (nominal and optimised state, controls, deviation, energy per
//! step), `plan.json` (status, iterations, footholds settled after; no
//! timings, so the bytes are reproducible).

use super::util::{Source, z};
use clap::Args;
use std::path::PathBuf;
use stepwise::mpc::Ground;
use stepwise::output::write_set_atomic;
use stepwise::paper::plan_experiment;
use stepwise::report::walk_files::plan_files;
use stepwise::scenario::{PAPER, Scenario};

#[derive(Args)]
pub struct PlanArgs {
    /// Scenario TOML file. Default: the embedded paper experiment.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out/plan")]
    out: PathBuf,
    /// The legged system. Default: the scenario's (`[model] kind = "slip"`
    /// plans the SLIP, otherwise the compass gait); one that contradicts the
    /// scenario's kind is an error.
    #[arg(long, value_enum)]
    model: Option<super::gait::ModelKind>,
    /// Set a scenario key before planning (repeatable), as `walk --set`:
    /// `--set cost.w_terrain=30`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

/// Scenario keys the open-loop plan does not read (`stepwise walk` does).
const PLAN_IGNORES: [&str; 17] = [
    "walk.steps",
    "walk.tail",
    "walk.plan_from",
    "walk.frame_rate",
    "walk.recovery_tolerance",
    "walk.model_error_gain",
    "walk.search_budget",
    "walk.search_restarts",
    "reaction",
    "pushes",
    "slips",
    "noise",
    "seed",
    "plant",
    "global",
    "estimator",
    "robust",
];

pub fn run(args: PlanArgs) -> Result<(), String> {
    let (src, slip) = Source::for_model(
        args.scenario.as_deref(),
        args.model,
        (PAPER, "<paper>"),
        &args.set,
    )?;
    if slip {
        return super::slip::plan(&src, &args.out);
    }
    // Keys only the closed loop reads: set on `plan`'s command line they
    // would change nothing, so they are refused rather than dropped.
    Source::refuse_ignored_keys(
        &args.set,
        &PLAN_IGNORES,
        "plan",
        "it plans walk.horizon steps open loop on the model; the closed loop of `walk` reads it",
    )?;
    super::util::check_out_dir(&args.out)?;
    let sc = Scenario::from_str(&src.text, &src.file, &src.dir).map_err(|e| src.error(e))?;
    let ex = plan_experiment(&sc).map_err(|e| e.to_string())?;
    let plan = &ex.plan;
    let files = plan_files(&sc, &ex).map_err(|e| e.to_string())?;
    // All files or none, as `walk`.
    write_set_atomic(&args.out, &files).map_err(|e| e.to_string())?;
    println!("{:>4} {:>10} {:>10} {:>10}", "it", "cost", "terrain", "α");
    for it in &ex.iterations {
        println!(
            "{:>4} {:>10.5} {:>10.5} {:>10.4}",
            it.iteration,
            z(it.cost, 5),
            z(it.terrain_cost, 5),
            z(it.step_size, 4)
        );
    }
    println!(
        "{:>4} {:>10} {:>10} {:>10} {:>10}",
        "step", "nominal", "optimised", "c(nom)", "c(opt)"
    );
    // The foothold of each step (its stance toe), as in `walk`'s files.
    for s in &ex.steps {
        let (Some(nominal), Some(optimised)) = (s.nominal_foothold, s.foothold) else {
            continue;
        };
        println!(
            "{:>4} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
            s.step,
            z(nominal, 4),
            z(optimised, 4),
            z(sc.ground.cost(nominal), 4),
            z(sc.ground.cost(optimised), 4)
        );
    }
    println!(
        "status {:?} ({}) after {} iterations (footholds settled after {}), {:.2} ms; final deviation {:.2e}",
        plan.status,
        plan.status.describe(),
        plan.iterations,
        plan.footholds_settled_after,
        plan.time_s * 1e3,
        ex.final_deviation
    );
    println!(
        "wrote {}/{{footholds,iterations,steps}}.csv, plan.json",
        args.out.display()
    );
    Ok(())
}
