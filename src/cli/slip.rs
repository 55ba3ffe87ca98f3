//! `--model slip` for `fixed-point`, `step`, `simulate`, `linearize`, `plan`
//! and `walk`:
//! the SLIP runner's apex map from the command line. Section states are
//! apexes `[z, ẋ]` (the body's position and the foothold start at 0);
//! controls `[θ, e]`, an omitted `e` is 0 (energy conserved).

use super::gait::{
    ModelArgs, PointArgs, linearize_extras, parse_list, print_json, print_linearize, rows,
};
use serde_json::{Value, json};
use std::path::Path;
use stepwise::integrate::Settings;
use stepwise::linearize::{Linearizer, relative_disagreement};
use stepwise::models::slip::fixed_point::{FixedPoint, eigenvalues_2x2};
use stepwise::models::slip::scenario::SlipScenario;
use stepwise::models::slip::{CONTROL_NAMES, Controls, Params, Section, Slip};
use stepwise::mpc::Ground;
use stepwise::return_map::{Jacobians, ReturnMap, StepOutcome};

/// The default running gait: touchdown angle [rad] and energy E/(m·g·r0).
pub const DEFAULT_TOUCHDOWN_ANGLE: f64 = 0.6;
pub const DEFAULT_ENERGY: f64 = 2.1;

fn runner(model: &ModelArgs) -> Result<(Slip, Settings), String> {
    if let Some(slope) = model.slope {
        return Err(format!(
            "--slope {slope}: the SLIP runs on flat ground; --slope needs --model compass-gait"
        ));
    }
    let slip = Slip::new(Params::default()).map_err(|e| e.to_string())?;
    let settings = if model.fast {
        Settings::fast()
    } else {
        Settings::accurate()
    };
    Ok((slip, settings))
}

fn gait(slip: &Slip, settings: &Settings, theta: f64, energy: f64) -> Result<FixedPoint, String> {
    slip.fixed_point(theta, energy, settings)
        .map_err(|e| e.to_string())
}

/// The apex and controls of `--state Z,XDOT` and `--controls THETA[,E]`;
/// defaults: the default gait's apex and touchdown angle, `e = 0`.
fn resolve(
    slip: &Slip,
    settings: &Settings,
    point: &PointArgs,
) -> Result<(Section, Controls), String> {
    let default = || gait(slip, settings, DEFAULT_TOUCHDOWN_ANGLE, DEFAULT_ENERGY);
    let x = match &point.state {
        Some(text) => {
            let v = parse_list("--state", text, 2)?;
            if v[0] <= 0.0 {
                return Err(format!(
                    "--state '{text}': apex height z = {} must be > 0",
                    v[0]
                ));
            }
            Slip::apex(v[0], v[1])
        }
        None => {
            let fp = default()?;
            Slip::apex(fp.x_apex[0], fp.x_apex[1])
        }
    };
    let u = match &point.controls {
        Some(text) => {
            let n = text.split(',').count();
            let v = parse_list("--controls", text, if n == 1 { 1 } else { 2 })?;
            Controls::new(v[0], v.get(1).copied().unwrap_or(0.0))
        }
        None => Controls::new(DEFAULT_TOUCHDOWN_ANGLE, 0.0),
    };
    let (lo, hi) = stepwise::hybrid::HybridModel::control_bounds(slip);
    for i in 0..2 {
        if !(u[i] >= lo[i] && u[i] <= hi[i]) {
            return Err(format!(
                "--controls: {} = {} is outside [{}, {}]",
                CONTROL_NAMES[i], u[i], lo[i], hi[i]
            ));
        }
    }
    Ok((x, u))
}

pub fn fixed_point(
    model: &ModelArgs,
    theta: Option<f64>,
    energy: Option<f64>,
    as_json: bool,
) -> Result<(), String> {
    let (slip, settings) = runner(model)?;
    let theta = theta.unwrap_or(DEFAULT_TOUCHDOWN_ANGLE);
    let energy = energy.unwrap_or(DEFAULT_ENERGY);
    let fp = gait(&slip, &settings, theta, energy)?;
    if as_json {
        return print_json(&json!({
            "touchdown_angle": theta,
            "energy": energy,
            "x_apex": fp.x_apex.as_slice(),
            "period": fp.period,
            "step_length": fp.step_length,
            "foothold": fp.foothold,
            "eigenvalues": fp.eigenvalues,
        }));
    }
    println!("SLIP running gait at touchdown angle {theta} rad, energy E/(m·g·r0) = {energy}");
    println!(
        "  apex [z, ẋ] = [{:.10} m, {:.10} m/s]",
        fp.x_apex[0], fp.x_apex[1]
    );
    println!(
        "  period {:.10} s, step length {:.10} m, foothold {:.10} m ahead of the apex",
        fp.period, fp.step_length, fp.foothold
    );
    let [a, b] = fp.eigenvalues;
    println!(
        "  apex-map eigenvalues: {:+.9}{:+.9}i (energy), {:+.9}{:+.9}i (|λ| = {:.6} < 1: stable)",
        a[0],
        a[1],
        b[0],
        b[1],
        b[0].hypot(b[1])
    );
    Ok(())
}

pub fn step(model: &ModelArgs, point: &PointArgs, as_json: bool) -> Result<(), String> {
    let (slip, settings) = runner(model)?;
    let (x, u) = resolve(&slip, &settings, point)?;
    let outcome = ReturnMap::new(&slip, settings).step(&x, &u);
    let (x_next, step_length, foothold, time) = match &outcome {
        StepOutcome::Impact(s) => (
            Some([s.x_next[0], s.x_next[1]]),
            Some(s.x_next[2] - x[2]),
            Some(s.x_next[3] - x[2]),
            s.time,
        ),
        StepOutcome::Fell { time, .. } | StepOutcome::NoImpact { time, .. } => {
            (None, None, None, *time)
        }
    };
    if as_json {
        return print_json(&json!({
            "x_next": x_next,
            "step_length": step_length,
            "foothold": foothold,
            "time": time,
            "outcome": outcome.label(),
        }));
    }
    println!("outcome: {}", outcome.label());
    if let (Some(xn), Some(l), Some(f)) = (x_next, step_length, foothold) {
        println!("next apex [z, ẋ] = [{:.10} m, {:.10} m/s]", xn[0], xn[1]);
        println!("step length {l:.10} m, foothold {f:.10} m ahead of the start apex");
    }
    println!("time {time:.10} s");
    Ok(())
}

/// `simulate --model slip`: the apex after each step, printed and written
/// to `OUT/steps.csv` (the step's apex, or the last one before a fall).
pub fn simulate(
    model: &ModelArgs,
    point: &PointArgs,
    steps: usize,
    out: &Path,
) -> Result<(), String> {
    super::util::check_out_dir(out)?;
    stepwise::error::ensure_fits(
        "steps",
        steps as f64,
        steps as f64,
        100_000.0,
        "steps",
        || 100_000.0,
    )
    .map_err(|e| e.to_string())?;
    let (slip, settings) = runner(model)?;
    let (mut x, u) = resolve(&slip, &settings, point)?;
    let map = ReturnMap::new(&slip, settings);
    let mut csv = String::from("step,z_m,xdot_m_s,s_m,foothold_m,time_s,outcome\n");
    println!(
        "{:>4} {:>12} {:>12} {:>10} {:>10} {:>9}  outcome",
        "step", "z_apex", "xdot_apex", "s", "foothold", "time"
    );
    for n in 0..steps {
        let outcome = map.step(&x, &u);
        let mut line = |x: &Section, time: f64, label: &str| {
            println!(
                "{n:>4} {:>12.8} {:>12.8} {:>10.5} {:>10.5} {:>9.5}  {label}",
                x[0], x[1], x[2], x[3], time
            );
            csv.push_str(&format!(
                "{n},{},{},{},{},{time},{label}\n",
                x[0], x[1], x[2], x[3]
            ));
        };
        match outcome {
            StepOutcome::Impact(s) => {
                line(&s.x_next, s.time, "apex");
                x = s.x_next;
            }
            other => {
                line(&x, f64::NAN, &other.label());
                break;
            }
        }
    }
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let path = out.join("steps.csv");
    stepwise::output::write_atomic(&path, csv.as_bytes())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(())
}

pub fn linearize(
    model: &ModelArgs,
    point: &PointArgs,
    methods: &[Linearizer],
    bench_repeat: Option<usize>,
    as_json: bool,
) -> Result<(), String> {
    let (slip, settings) = runner(model)?;
    let (x, u) = resolve(&slip, &settings, point)?;
    let map = ReturnMap::new(&slip, settings);
    let mut results: Vec<(Linearizer, Jacobians<4, 2>)> = Vec::new();
    for &m in methods {
        let (outcome, jac) = map
            .linearize::<6, 4, 2, 6>(m, &x, &u)
            .map_err(|e| e.to_string())?;
        let jac = jac.ok_or_else(|| {
            format!(
                "no Jacobian at this point: the step ends in '{}'",
                outcome.label()
            )
        })?;
        results.push((m, jac));
    }
    let disagreement: Vec<(&str, f64)> = results
        .iter()
        .skip(1)
        .map(|(m, j)| (m.name(), relative_disagreement(&results[0].1, j)))
        .collect();
    let timings = match bench_repeat {
        Some(repeat) => Some(
            stepwise::paper::time_return_map::<_, 6, 4, 2, 6>(&map, &x, &u, repeat)
                .map_err(|e| e.to_string())?,
        ),
        None => None,
    };
    let apex_block =
        |j: &Jacobians<4, 2>| eigenvalues_2x2(&j.a.fixed_view::<2, 2>(0, 0).into_owned());
    if as_json {
        let mut obj = serde_json::Map::new();
        for (m, j) in &results {
            obj.insert(
                m.name().into(),
                json!({ "A": rows(&j.a), "B": rows(&j.b), "eigenvalues": apex_block(j) }),
            );
        }
        linearize_extras(&mut obj, &disagreement, timings.as_ref());
        return print_json(&Value::Object(obj));
    }
    print_linearize(
        &results,
        "z, ẋ, s, p",
        &CONTROL_NAMES,
        &disagreement,
        timings.as_ref(),
    );
    Ok(())
}

/// `walk --model slip`: the footstep MPC over the scenario; writes
/// `steps.csv`, `trajectory.csv` (the plant's integrated trajectory),
/// `summary.json` and `report.html` (the hopper animated; no timings: the
/// same bytes every run).
pub fn walk(
    src: &super::util::Source,
    out: &Path,
    quiet: bool,
    compare: bool,
) -> Result<(), String> {
    super::util::check_out_dir(out)?;
    let sc = SlipScenario::from_str(&src.text, &src.file, &src.dir).map_err(|e| src.error(e))?;
    let episode = sc.run().map_err(|e| e.to_string())?;
    // The baselines on the same plant, pushes and ground: one summary each.
    let mut baselines = Vec::new();
    if compare {
        for (name, policy) in sc.baselines().map_err(|e| e.to_string())? {
            baselines.push((name, sc.run_with(&policy).map_err(|e| e.to_string())?));
        }
    }
    let mut csv =
        String::from("step,z,xdot,s,theta,e,foothold,foothold_cost,outcome,status,iterations\n");
    if !quiet {
        println!(
            "{:>4} {:>8} {:>8} {:>9} {:>7} {:>7} {:>9} {:>8} {:>5} {:>8}  outcome",
            "step", "z", "ẋ", "s", "θ", "e", "foothold", "cost", "iter", "ms"
        );
    }
    for (n, s) in episode.steps.iter().enumerate() {
        let foothold = s.x_next.map_or(f64::NAN, |x| x[3]);
        // z, ẋ, s, θ, e, foothold, its cost: the CSV's and the table's columns.
        let v = [
            s.x[0],
            s.x[1],
            s.x[2],
            s.u[0],
            s.u[1],
            foothold,
            s.foothold_cost,
        ];
        let fields: Vec<String> = v.iter().map(f64::to_string).collect();
        csv.push_str(&format!(
            "{n},{},{},{:?},{}\n",
            fields.join(","),
            s.outcome,
            s.status
                .expect("the MPC's steps carry their replan's status"),
            s.iterations
        ));
        if !quiet {
            let push = if sc.kicks.iter().any(|(k, _)| *k == n) {
                " [push]"
            } else {
                ""
            };
            println!(
                "{n:>4} {:>8.4} {:>8.4} {:>9.4} {:>7.4} {:>7.4} {:>9.4} {:>8.4} {:>5} {:>8.3}  {}{push}",
                v[0],
                v[1],
                v[2],
                v[3],
                v[4],
                v[5],
                v[6],
                s.iterations,
                s.replan_s * 1e3,
                s.outcome
            );
        }
    }
    let (total, worst) = episode.foothold_costs();
    let fell_at = episode.fell_at();
    let steps_run = episode.steps.len() - usize::from(fell_at.is_some());
    let mut summary = json!({
        "scenario": sc.spec.name,
        "model": "slip",
        "steps": steps_run,
        "fell_at": fell_at,
        "total_foothold_cost": total,
        "worst_foothold_cost": worst,
    });
    // Said, not dropped: a push at a step the run never reached.
    let missed: Vec<usize> = match fell_at {
        Some(_) => Vec::new(),
        None => sc
            .kicks
            .iter()
            .map(|(k, _)| *k)
            .filter(|k| *k >= episode.steps.len())
            .collect(),
    };
    if !missed.is_empty() {
        summary["pushes_not_applied"] = json!(missed);
    }
    if compare {
        let rows = std::iter::once(("mpc", &episode))
            .chain(baselines.iter().map(|(n, e)| (*n, e)))
            .map(|(name, e)| {
                let (total, worst) = e.foothold_costs();
                let fell_at = e.fell_at();
                let effort = sc.control_deviation(e);
                json!({
                    "controller": name,
                    "steps": e.steps.len() - usize::from(fell_at.is_some()),
                    "fell_at": fell_at,
                    "total_foothold_cost": total,
                    "worst_foothold_cost": worst,
                    "control_deviation": effort,
                })
            })
            .collect::<Vec<_>>();
        println!(
            "\n{:<10} {:>6} {:>10} {:>10} {:>12}  outcome",
            "controller", "steps", "Σ cost", "worst", "Σ|u − u*|"
        );
        for r in &rows {
            println!(
                "{:<10} {:>6} {:>10.4} {:>10.4} {:>12.4}  {}",
                r["controller"].as_str().unwrap_or(""),
                r["steps"],
                r["total_foothold_cost"].as_f64().unwrap_or(f64::NAN),
                r["worst_foothold_cost"].as_f64().unwrap_or(f64::NAN),
                r["control_deviation"].as_f64().unwrap_or(f64::NAN),
                match r["fell_at"].as_u64() {
                    Some(k) => format!("fell in step {k}"),
                    None => "no fall".into(),
                }
            );
        }
        summary["compare"] = serde_json::Value::Array(rows);
    }
    let bytes = stepwise::output::json_bytes(&summary).map_err(|e| e.to_string())?;
    let trajectory = stepwise::report::slip::trajectory_csv(&episode).map_err(|e| e.to_string())?;
    let report = stepwise::report::slip::report_data(&sc, &episode);
    let html = stepwise::report::render_html(&report).map_err(|e| e.to_string())?;
    // All files or none, as for the compass gait's walk.
    let files = [
        ("steps.csv", csv.into_bytes()),
        ("trajectory.csv", trajectory),
        ("summary.json", bytes),
        ("report.html", html.into_bytes()),
    ];
    stepwise::output::write_set_atomic(out, &files).map_err(|e| e.to_string())?;
    let times: Vec<f64> = episode.steps.iter().map(|s| s.replan_s).collect();
    let mean_ms = 1e3 * times.iter().sum::<f64>() / times.len().max(1) as f64;
    let max_ms = 1e3 * times.iter().copied().fold(0.0, f64::max);
    println!(
        "{}: {} steps, Σ foothold cost {total:.4}, worst {worst:.4}, {}; replan mean {mean_ms:.2} ms, max {max_ms:.2} ms",
        sc.spec.name,
        steps_run,
        fell_at.map_or("no fall".into(), |k| format!("fell in step {k}"))
    );
    for k in &missed {
        println!(
            "note: push at step {k} not applied: the run ended after {} steps",
            episode.steps.len()
        );
    }
    println!(
        "wrote {}/{{steps,trajectory}}.csv, summary.json, report.html",
        out.display()
    );
    Ok(())
}

/// `plan --model slip`: one open-loop plan over every step of the scenario.
pub fn plan(src: &super::util::Source, out: &Path) -> Result<(), String> {
    super::util::check_out_dir(out)?;
    let sc = SlipScenario::from_str(&src.text, &src.file, &src.dir).map_err(|e| src.error(e))?;
    let plan = sc.plan().map_err(|e| e.to_string())?;
    // The n-th touchdown of the unperturbed gait, from the start apex at s = 0.
    let gait_foothold = |n: usize| sc.gait.foothold + sc.gait.step_length * n as f64;
    let mut csv = String::from("step,nominal_foothold,foothold,nominal_cost,cost,theta,e\n");
    println!(
        "{:>4} {:>10} {:>10} {:>8} {:>8} {:>7} {:>7}",
        "step", "nominal", "planned", "c(nom)", "c(plan)", "θ", "e"
    );
    for (n, u) in plan.us.iter().enumerate() {
        let (nominal, planned) = (gait_foothold(n), plan.xs[n + 1][3]);
        let (cn, cp) = (sc.ground.cost(nominal), sc.ground.cost(planned));
        csv.push_str(&format!(
            "{n},{nominal},{planned},{cn},{cp},{},{}\n",
            u[0], u[1]
        ));
        println!(
            "{n:>4} {nominal:>10.4} {planned:>10.4} {cn:>8.4} {cp:>8.4} {:>7.4} {:>7.4}",
            u[0], u[1]
        );
    }
    let summary = json!({
        "status": format!("{:?}", plan.status),
        "iterations": plan.iterations,
        "cost": plan.cost,
        "terrain_cost": plan.terrain_cost,
    });
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let bytes = stepwise::output::json_bytes(&summary).map_err(|e| e.to_string())?;
    for (name, data) in [("footholds.csv", csv.as_bytes()), ("plan.json", &bytes)] {
        let p = out.join(name);
        stepwise::output::write_atomic(&p, data).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    println!(
        "status {:?} ({}) after {} iterations, terrain cost {:.4}",
        plan.status,
        plan.status.describe(),
        plan.iterations,
        plan.terrain_cost
    );
    println!("wrote {}/footholds.csv, plan.json", out.display());
    Ok(())
}
