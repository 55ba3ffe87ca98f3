//! `fixed-point`, `step`, `simulate` and `linearize`: the return map of the
//! compass gait from the command line.

use super::util::z;
use clap::Args;
use serde_json::{Value, json};
use std::path::PathBuf;
use stepwise::gait::{PassiveGait, Walker};
use stepwise::integrate::Settings;
use stepwise::linearize::{Linearizer, relative_disagreement};
use stepwise::models::compass_gait::{CONTROL_NAMES, ControlBounds, Controls, Params, Section};
use stepwise::output::{csv_bytes, json_bytes, write_atomic};
use stepwise::paper::{Timings, time_linearisers};
use stepwise::return_map::{Jacobians, StepOutcome};
use stepwise::simulate::simulate;

/// Which legged system.
#[derive(clap::ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ModelKind {
    /// The compass-gait walker (one phase per step, section before touchdown).
    #[default]
    CompassGait,
    /// The SLIP runner (flight, compression, extension, flight; section at the apex).
    Slip,
}

/// The walker's slope and the integrator accuracy.
#[derive(Args, Clone, Debug)]
pub struct ModelArgs {
    /// The legged system: compass-gait or slip.
    #[arg(long, value_enum, default_value_t = ModelKind::CompassGait)]
    pub(super) model: ModelKind,
    /// Slope of the ramp [rad], in [0, π/2). Default 3° (π/60).
    #[arg(long, allow_hyphen_values = true)]
    pub(super) slope: Option<f64>,
    /// Use the planner's faster integrator setting (~1e-7) instead of the accurate one (~1e-10).
    #[arg(long)]
    pub(super) fast: bool,
}

impl ModelArgs {
    fn walker(&self) -> Result<Walker, String> {
        let params = Params {
            slope: self.slope.unwrap_or(Params::default().slope),
            ..Params::default()
        };
        let settings = if self.fast {
            Settings::fast()
        } else {
            Settings::accurate()
        };
        Walker::new(params, ControlBounds::default(), settings).map_err(|e| e.to_string())
    }
}

/// Pre-impact section state and controls.
#[derive(Args, Clone, Debug)]
pub struct PointArgs {
    /// Section state just before a touchdown: θst, θ̇st, θ̇sw [rad, rad/s]. Default: the passive fixed point.
    #[arg(long, allow_hyphen_values = true)]
    pub(super) state: Option<String>,
    /// Controls ι1, ι2 [N·s], kp1, kp2 [N·m/rad], kd1, kd2 [N·m·s/rad]. Default: all zero (passive).
    #[arg(long, allow_hyphen_values = true)]
    pub(super) controls: Option<String>,
}

impl PointArgs {
    fn resolve(&self, walker: &Walker) -> Result<(Section, Controls), String> {
        let x = match &self.state {
            Some(text) => {
                let v = parse_list("--state", text, 3)?;
                Section::new(v[0], v[1], v[2], 0.0)
            }
            None => walker.gait().section,
        };
        let u = match &self.controls {
            Some(text) => Controls::from_column_slice(&parse_list("--controls", text, 6)?),
            None => Controls::zeros(),
        };
        walker
            .model()
            .check_controls(&u)
            .map_err(|e| e.to_string())?;
        Ok((x, u))
    }
}

/// Parse `n` comma-separated finite numbers.
pub(super) fn parse_list(flag: &str, text: &str, n: usize) -> Result<Vec<f64>, String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != n {
        return Err(format!(
            "{flag} '{text}': expected {n} comma-separated numbers, found {}",
            parts.len()
        ));
    }
    parts
        .iter()
        .map(|p| match p.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!("{flag} '{text}': '{p}' is not a finite number")),
        })
        .collect()
}

pub(super) fn print_json(value: &Value) -> Result<(), String> {
    let bytes = json_bytes(value).map_err(|e| e.to_string())?;
    println!("{}", String::from_utf8_lossy(&bytes));
    Ok(())
}

fn complex_pairs(gait: &PassiveGait) -> Vec<[f64; 2]> {
    gait.eigenvalues.iter().map(|c| [c.re, c.im]).collect()
}

#[derive(Args, Debug)]
pub struct FixedPointArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// SLIP only: the touchdown angle [rad] from the vertical. Default 0.6.
    #[arg(long, allow_hyphen_values = true)]
    touchdown_angle: Option<f64>,
    /// SLIP only: the energy E/(m·g·r0) [1]. Default 2.1.
    #[arg(long, allow_hyphen_values = true)]
    energy: Option<f64>,
    /// Print JSON (keys: slope, x_minus, x_plus, period, step_length, eigenvalues;
    /// SLIP: x_apex, period, step_length, eigenvalues).
    #[arg(long)]
    json: bool,
}

pub fn fixed_point(args: FixedPointArgs) -> Result<(), String> {
    if args.model.model == ModelKind::Slip {
        return super::slip::fixed_point(&args.model, args.touchdown_angle, args.energy, args.json);
    }
    if args.touchdown_angle.is_some() || args.energy.is_some() {
        return Err("--touchdown-angle and --energy need --model slip".into());
    }
    let walker = args.model.walker()?;
    let g = walker.gait();
    let largest = g.eigenvalues.iter().map(|c| c.norm()).fold(0.0, f64::max);
    if args.json {
        return print_json(&json!({
            "slope": g.slope,
            "x_minus": g.x_minus.as_slice(),
            "x_plus": g.x_plus.as_slice(),
            "period": g.period,
            "step_length": g.step_length,
            "eigenvalues": complex_pairs(g),
            "stable": largest < 1.0,
            "largest_eigenvalue_modulus": largest,
        }));
    }
    let v = |s: &[f64]| {
        s.iter()
            .map(|x| format!("{x:+.10}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!("passive gait on slope {:.6} rad", g.slope);
    println!(
        "  q just before impact  [θst, θsw, θ̇st, θ̇sw] = [{}]",
        v(g.x_minus.as_slice())
    );
    println!(
        "  q just after impact                       = [{}]",
        v(g.x_plus.as_slice())
    );
    println!(
        "  period {:.10} s, step length {:.10} m",
        g.period, g.step_length
    );
    let eig: Vec<String> = g
        .eigenvalues
        .iter()
        .map(|c| format!("{:+.6}{:+.6}i (|λ| = {:.6})", c.re, c.im, c.norm()))
        .collect();
    println!("  return-map eigenvalues: {}", eig.join(", "));
    println!("  fixed-point residual {:.1e}", g.residual);
    if largest < 1.0 {
        println!("  stable: largest |λ| = {largest:.6} < 1");
    } else {
        println!(
            "  UNSTABLE: largest |λ| = {largest:.6} ≥ 1, so a small error grows from step to step (the passive walker cannot keep this gait)"
        );
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct StepArgs {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    point: PointArgs,
    /// Print JSON (keys: x_next, q_minus, time, step_length, outcome).
    #[arg(long)]
    json: bool,
}

pub fn step(args: StepArgs) -> Result<(), String> {
    if args.model.model == ModelKind::Slip {
        return super::slip::step(&args.model, &args.point, args.json);
    }
    let walker = args.model.walker()?;
    let (x, u) = args.point.resolve(&walker)?;
    let outcome = walker.step(&x, &u).map_err(|e| e.to_string())?;
    let (x_next, q_minus, time, step_length) = match &outcome {
        StepOutcome::Impact(s) => (
            Some(
                s.x_next
                    .fixed_rows::<3>(0)
                    .iter()
                    .copied()
                    .collect::<Vec<_>>(),
            ),
            s.q_minus,
            s.time,
            Some(walker.model().step_length(&s.q_minus)),
        ),
        StepOutcome::Fell { time, q, .. } | StepOutcome::NoImpact { time, q } => {
            (None, *q, *time, None)
        }
    };
    if args.json {
        return print_json(&json!({
            "x_next": x_next,
            "q_minus": q_minus.as_slice(),
            "time": time,
            "step_length": step_length,
            "outcome": outcome.label(),
        }));
    }
    println!("outcome: {}", outcome.label());
    match x_next {
        Some(xn) => println!(
            "x_next [θst, θ̇st, θ̇sw] = [{:+.10}, {:+.10}, {:+.10}]",
            xn[0], xn[1], xn[2]
        ),
        None => println!(
            "state at the end [θst, θsw, θ̇st, θ̇sw] = {:?}",
            q_minus.as_slice()
        ),
    }
    println!("time {time:.10} s");
    if let Some(l) = step_length {
        println!("step length {l:.10} m");
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    point: PointArgs,
    /// Number of steps.
    #[arg(long, default_value_t = 10)]
    steps: usize,
    /// Sample spacing of the continuous trajectory [s].
    #[arg(long, default_value_t = 0.01)]
    dt: f64,
    /// Output directory for trajectory.csv and steps.csv.
    #[arg(long, default_value = "out/simulate")]
    out: PathBuf,
}

pub fn simulate_cmd(args: SimulateArgs) -> Result<(), String> {
    if args.model.model == ModelKind::Slip {
        return super::slip::simulate(&args.model, &args.point, args.steps, &args.out);
    }
    super::util::check_out_dir(&args.out)?;
    let walker = args.model.walker()?;
    let (x, u) = args.point.resolve(&walker)?;
    let sim = simulate(&walker, &x, &u, args.steps, args.dt).map_err(|e| e.to_string())?;
    let trajectory = csv_bytes(&sim.samples).map_err(|e| e.to_string())?;
    let steps = csv_bytes(&sim.steps).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    for (name, bytes) in [("trajectory.csv", &trajectory), ("steps.csv", &steps)] {
        let path = args.out.join(name);
        write_atomic(&path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    // One row per step, numbered as `walk` numbers them: the state just
    // before the touchdown that begins the step, and that step's foothold.
    println!(
        "{:>4} {:>10} {:>9} {:>12} {:>12} {:>12} {:>9} {:>9}  outcome",
        "step", "t_start", "duration", "θst", "θ̇st", "θ̇sw", "length", "foothold"
    );
    for r in &sim.steps {
        println!(
            "{:>4} {:>10.5} {:>9} {:>12.8} {:>12.8} {:>12.8} {:>9.5} {:>9.5}  {}",
            r.step,
            z(r.t_start, 5),
            r.duration
                .map_or("—".to_string(), |d| format!("{:.5}", z(d, 5))),
            z(r.theta_st, 8),
            z(r.dtheta_st, 8),
            z(r.dtheta_sw, 8),
            z(r.step_length, 5),
            z(r.foothold, 5),
            if r.outcome.is_empty() {
                "(where the last step ended)"
            } else {
                &r.outcome
            }
        );
    }
    println!(
        "wrote {} samples to {}",
        sim.samples.len(),
        args.out.join("trajectory.csv").display()
    );
    Ok(())
}

#[derive(Args, Debug)]
pub struct LinearizeArgs {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    point: PointArgs,
    /// analytic, forward, central, dual, or all.
    #[arg(long, default_value = "analytic")]
    method: String,
    /// Time every method in one run (median of repeated calls) and print the ratios (paper Table I).
    #[arg(long)]
    bench: bool,
    /// Repetitions per method for --bench.
    #[arg(long, default_value_t = 200)]
    repeat: usize,
    /// Print JSON (keys: A, B per method; max_disagreement with all; timings with --bench).
    #[arg(long)]
    json: bool,
}

pub fn linearize(args: LinearizeArgs) -> Result<(), String> {
    if args.bench {
        stepwise::paper::check_repeat(args.repeat).map_err(|e| e.to_string())?;
    }
    if args.model.model == ModelKind::Slip {
        let methods = methods_of(&args.method, args.bench)?;
        let repeat = args.bench.then_some(args.repeat);
        return super::slip::linearize(&args.model, &args.point, &methods, repeat, args.json);
    }
    let walker = args.model.walker()?;
    let (x, u) = args.point.resolve(&walker)?;
    let methods = methods_of(&args.method, args.bench)?;
    let mut results: Vec<(Linearizer, Jacobians<4, 6>)> = Vec::new();
    for &m in &methods {
        let (outcome, jac) = walker.linearize(m, &x, &u).map_err(|e| e.to_string())?;
        let jac = jac.ok_or_else(|| {
            format!(
                "no Jacobian at this point: the step ends in '{}'",
                outcome.label()
            )
        })?;
        results.push((m, jac));
    }
    let disagreement = (results.len() > 1).then(|| {
        results[1..]
            .iter()
            .map(|(m, j)| (m.name(), relative_disagreement(&results[0].1, j)))
            .collect::<Vec<_>>()
    });
    let timings = if args.bench {
        Some(time_linearisers(&walker, &x, &u, args.repeat).map_err(|e| e.to_string())?)
    } else {
        None
    };
    if args.json {
        let mut obj = serde_json::Map::new();
        for (m, j) in &results {
            obj.insert(m.name().into(), json!({ "A": rows(&j.a), "B": rows(&j.b) }));
        }
        linearize_extras(
            &mut obj,
            disagreement.as_deref().unwrap_or(&[]),
            timings.as_ref(),
        );
        return print_json(&Value::Object(obj));
    }
    print_linearize(
        &results,
        "θst, θ̇st, θ̇sw, p",
        &CONTROL_NAMES,
        disagreement.as_deref().unwrap_or(&[]),
        timings.as_ref(),
    );
    Ok(())
}

/// `linearize`'s text output, for any model: each method's `A` and `B`
/// (`states`: the row/column names; `controls`: `B`'s columns), the
/// disagreements and the timings.
pub(super) fn print_linearize<const NX: usize, const NU: usize>(
    results: &[(Linearizer, Jacobians<NX, NU>)],
    states: &str,
    controls: &[&str],
    disagreement: &[(&str, f64)],
    timings: Option<&Timings>,
) {
    for (m, j) in results {
        println!("{} — A = ∂P/∂x (rows/cols {states}):", m.name());
        print_matrix(&rows(&j.a));
        println!("{} — B = ∂P/∂u (cols {}):", m.name(), controls.join(", "));
        print_matrix(&rows(&j.b));
    }
    for (name, v) in disagreement {
        println!("relative disagreement analytic vs {name}: {v:.2e}");
    }
    if let Some(t) = timings {
        print_timings(t);
    }
}

/// `linearize --json`'s keys beside the matrices: `max_disagreement` and
/// `disagreement_vs_analytic` (with several methods), `timings` (`--bench`).
pub(super) fn linearize_extras(
    obj: &mut serde_json::Map<String, Value>,
    disagreement: &[(&str, f64)],
    timings: Option<&Timings>,
) {
    if !disagreement.is_empty() {
        let worst = disagreement.iter().map(|(_, v)| *v).fold(0.0, f64::max);
        obj.insert("max_disagreement".into(), json!(worst));
        let per_method: serde_json::Map<String, Value> = disagreement
            .iter()
            .map(|(n, v)| (n.to_string(), json!(v)))
            .collect();
        obj.insert("disagreement_vs_analytic".into(), Value::Object(per_method));
    }
    if let Some(t) = timings {
        obj.insert("timings".into(), timings_json(t));
    }
}

/// The linearisers `--method` names (all of them for `--bench`).
fn methods_of(method: &str, bench: bool) -> Result<Vec<Linearizer>, String> {
    if method == "all" || bench {
        return Ok(Linearizer::ALL.to_vec());
    }
    Ok(vec![Linearizer::from_name(method).ok_or_else(|| {
        format!("--method '{method}': expected analytic, forward, central, dual or all")
    })?])
}

pub(super) fn rows<const R: usize, const C: usize>(
    m: &nalgebra::SMatrix<f64, R, C>,
) -> Vec<Vec<f64>> {
    (0..R)
        .map(|i| (0..C).map(|j| m[(i, j)]).collect())
        .collect()
}

pub(super) fn print_matrix(rows: &[Vec<f64>]) {
    for r in rows {
        println!(
            "  [{}]",
            r.iter()
                .map(|v| format!("{v:+.9e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
}

pub(super) fn timings_json(t: &Timings) -> Value {
    let a = t.of(Linearizer::Analytic);
    json!({
        "step_median_s": t.step_s,
        "analytic_over_step": a / t.step_s,
        "methods": t.methods.iter().map(|(m, s)| json!({
            "method": m.name(), "median_s": s, "ratio_to_analytic": s / a,
        })).collect::<Vec<_>>(),
    })
}

pub(super) fn print_timings(t: &Timings) {
    let a = t.of(Linearizer::Analytic);
    println!("timing (median over repeated calls, one run):");
    println!(
        "  {:<10} {:>12} {:>18}",
        "method", "median", "ratio to analytic"
    );
    for (m, s) in &t.methods {
        println!("  {:<10} {:>9.1} µs {:>18.2}", m.name(), s * 1e6, s / a);
    }
    println!("  {:<10} {:>9.1} µs", "one step", t.step_s * 1e6);
    println!("  analytic / one plain step = {:.2}", a / t.step_s);
}
