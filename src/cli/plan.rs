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

use clap::Args;
use serde::Serialize;
use std::path::PathBuf;
use stepwise::hybrid::HybridModel;
use stepwise::mpc::{Ground, deviation, open_loop_plan};
use stepwise::output::{csv_bytes, write_atomic};
use stepwise::scenario::Scenario;

#[derive(Args)]
pub struct PlanArgs {
    /// Scenario TOML file. Default: the embedded paper experiment.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out/plan")]
    out: PathBuf,
}

#[derive(Serialize)]
struct FootRow {
    iteration: usize,
    step: usize,
    foothold: f64,
    terrain_cost: f64,
}

#[derive(Serialize)]
struct IterRow {
    iteration: usize,
    cost: f64,
    terrain_cost: f64,
    step_size: f64,
    mu: f64,
    expected_reduction: f64,
}

#[derive(Serialize)]
struct StepRow {
    step: usize,
    nominal_theta_st: f64,
    nominal_dtheta_st: f64,
    nominal_dtheta_sw: f64,
    nominal_foothold: f64,
    theta_st: f64,
    dtheta_st: f64,
    dtheta_sw: f64,
    foothold: f64,
    i1: Option<f64>,
    i2: Option<f64>,
    kp1: Option<f64>,
    kp2: Option<f64>,
    kd1: Option<f64>,
    kd2: Option<f64>,
    deviation: f64,
    deviation_scaled: f64,
    energy: f64,
    energy_nominal: f64,
    energy_deviation: f64,
}

pub fn run(args: PlanArgs) -> Result<(), String> {
    let sc = match &args.scenario {
        Some(p) => Scenario::load(p),
        None => Scenario::paper(),
    }
    .map_err(|e| e.to_string())?;
    let plan = open_loop_plan(&sc.setup, &sc.ground).map_err(|e| e.to_string())?;
    let model = sc.setup.walker.model();
    let x_ref = sc.setup.walker.gait().section;
    let mut feet = Vec::new();
    for (k, xs) in plan.states.iter().enumerate() {
        for (n, x) in xs.iter().enumerate().skip(1) {
            feet.push(FootRow {
                iteration: k,
                step: n,
                foothold: x[3],
                terrain_cost: sc.ground.cost(x[3]),
            });
        }
    }
    let iters: Vec<IterRow> = plan
        .history
        .iter()
        .enumerate()
        .map(|(i, it)| IterRow {
            iteration: i + 1,
            cost: it.cost,
            terrain_cost: it.terrain_cost,
            step_size: it.step_size,
            mu: it.mu,
            expected_reduction: it.expected_reduction,
        })
        .collect();
    let nominal = &plan.states[0];
    let best = &plan.states[plan.states.len() - 1];
    let us = &plan.controls[plan.controls.len() - 1];
    let max_dev = best
        .iter()
        .map(|x| deviation(x, &x_ref))
        .fold(0.0, f64::max)
        .max(1e-300);
    let energy = |x: &stepwise::models::compass_gait::Section| model.energy(&model.lift(x), x[3]);
    let steps: Vec<StepRow> = best
        .iter()
        .zip(nominal)
        .enumerate()
        .map(|(n, (x, xn))| {
            let u = us.get(n);
            StepRow {
                step: n,
                nominal_theta_st: xn[0],
                nominal_dtheta_st: xn[1],
                nominal_dtheta_sw: xn[2],
                nominal_foothold: xn[3],
                theta_st: x[0],
                dtheta_st: x[1],
                dtheta_sw: x[2],
                foothold: x[3],
                i1: u.map(|u| u[0]),
                i2: u.map(|u| u[1]),
                kp1: u.map(|u| u[2]),
                kp2: u.map(|u| u[3]),
                kd1: u.map(|u| u[4]),
                kd2: u.map(|u| u[5]),
                deviation: deviation(x, &x_ref),
                deviation_scaled: deviation(x, &x_ref) / max_dev,
                energy: energy(x),
                energy_nominal: energy(xn),
                energy_deviation: energy(x) - energy(xn),
            }
        })
        .collect();
    let json = serde_json::to_vec_pretty(&serde_json::json!({
        "scenario": sc.spec.name,
        "file": sc.file,
        "horizon": sc.setup.settings.horizon,
        "status": format!("{:?}", plan.status),
        "iterations": plan.iterations,
        "footholds_settled_after": plan.footholds_settled_after,
        "nominal_terrain_cost": nominal.iter().skip(1).map(|x| sc.ground.cost(x[3])).sum::<f64>(),
        "optimised_terrain_cost": best.iter().skip(1).map(|x| sc.ground.cost(x[3])).sum::<f64>(),
        "final_deviation": deviation(&best[best.len() - 1], &x_ref),
        "cost": plan.history.last().map(|h| h.cost),
    }))
    .map_err(|e| e.to_string())?;
    let files = [
        ("footholds.csv", csv_bytes(feet).map_err(|e| e.to_string())?),
        (
            "iterations.csv",
            csv_bytes(iters).map_err(|e| e.to_string())?,
        ),
        ("steps.csv", csv_bytes(steps).map_err(|e| e.to_string())?),
        ("plan.json", json),
    ];
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    for (name, bytes) in &files {
        let path = args.out.join(name);
        write_atomic(&path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    println!("{:>4} {:>10} {:>10} {:>10}", "it", "cost", "terrain", "α");
    for (i, it) in plan.history.iter().enumerate() {
        println!(
            "{:>4} {:>10.5} {:>10.5} {:>10.4}",
            i + 1,
            it.cost,
            it.terrain_cost,
            it.step_size
        );
    }
    println!(
        "{:>4} {:>10} {:>10} {:>10} {:>10}",
        "step", "nominal", "optimised", "c(nom)", "c(opt)"
    );
    for n in 1..best.len() {
        println!(
            "{:>4} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
            n,
            nominal[n][3],
            best[n][3],
            sc.ground.cost(nominal[n][3]),
            sc.ground.cost(best[n][3])
        );
    }
    println!(
        "status {:?} after {} iterations (footholds settled after {}), {:.2} ms; final deviation {:.2e}",
        plan.status,
        plan.iterations,
        plan.footholds_settled_after,
        plan.time_s * 1e3,
        deviation(&best[best.len() - 1], &x_ref)
    );
    println!(
        "wrote {}/{{footholds,iterations,steps}}.csv, plan.json",
        args.out.display()
    );
    Ok(())
}
