//! The paper's experiments regenerated: Table I (time and accuracy of the
//! four linearisers), with our numbers beside the published ones.
//!
//! Accuracy is measured against the independent scipy reference committed
//! in `data/compass_gait_reference.json` (variational equations at
//! rtol 3e-14, cross-checked by Richardson-extrapolated differences to
//! ~1e-12 relative; see `tools/reference/README.md`). Times are medians of
//! repeated calls, the methods interleaved so that a change of machine load
//! hits them alike; only ratios measured in one run are meaningful.

use crate::error::Error;
use crate::gait::Walker;
use crate::linearize::Linearizer;
use crate::models::compass_gait::{Controls, Section};
use nalgebra::{SMatrix, SVector};
use serde::Serialize;
use std::time::Instant;

/// The paper's Table I (MATLAB, 3.1 GHz i7, mean of 10 000 runs) [s].
pub const PAPER_TABLE_I: [(Linearizer, f64); 3] = [
    (Linearizer::CentralDifference, 12.99e-3),
    (Linearizer::ForwardDifference, 6.85e-3),
    (Linearizer::Analytic, 0.93e-3),
];

/// Median time of each lineariser and of one plain step, one run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Timings {
    /// One plain step of the return map [s].
    pub step_s: f64,
    /// `(method, median [s])`, in [`Linearizer::ALL`] order.
    pub methods: Vec<(Linearizer, f64)>,
}

impl Timings {
    /// Median time of `method` [s].
    pub fn of(&self, method: Linearizer) -> f64 {
        self.methods
            .iter()
            .find(|(m, _)| *m == method)
            .map_or(f64::NAN, |(_, t)| *t)
    }
}

/// Time one plain step and every lineariser at `(x, u)`, `repeat` times each,
/// interleaved; medians.
pub fn time_linearisers(
    walker: &Walker,
    x: &Section,
    u: &Controls,
    repeat: usize,
) -> Result<Timings, Error> {
    time_calls(
        repeat,
        || walker.step(x, u).map(drop),
        |m| walker.linearize(m, x, u).map(drop),
    )
}

/// [`time_linearisers`] for the return map of any model (the SLIP's Table I).
/// `ND = NX + NU`.
pub fn time_return_map<M, const NQ: usize, const NX: usize, const NU: usize, const ND: usize>(
    map: &crate::return_map::ReturnMap<'_, M>,
    x: &nalgebra::SVector<f64, NX>,
    u: &nalgebra::SVector<f64, NU>,
    repeat: usize,
) -> Result<Timings, Error>
where
    M: crate::hybrid::HybridModel<NQ, NX, NU>,
{
    time_calls(
        repeat,
        || {
            std::hint::black_box(map.step::<NQ, NX, NU>(x, u));
            Ok(())
        },
        |m| map.linearize::<NQ, NX, NU, ND>(m, x, u).map(drop),
    )
}

/// `step` and `linearize(m)` for every lineariser, `repeat` times each,
/// interleaved (so a change of machine load hits them alike); medians.
fn time_calls(
    repeat: usize,
    mut step: impl FnMut() -> Result<(), Error>,
    mut linearize: impl FnMut(Linearizer) -> Result<(), Error>,
) -> Result<Timings, Error> {
    check_repeat(repeat)?;
    let mut samples: Vec<Vec<f64>> = vec![Vec::with_capacity(repeat); Linearizer::ALL.len() + 1];
    for _ in 0..repeat {
        let start = Instant::now();
        std::hint::black_box(step()?);
        samples[0].push(start.elapsed().as_secs_f64());
        for (i, &m) in Linearizer::ALL.iter().enumerate() {
            let start = Instant::now();
            std::hint::black_box(linearize(m)?);
            samples[i + 1].push(start.elapsed().as_secs_f64());
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let step_s = median(&mut samples[0]);
    let methods = Linearizer::ALL
        .iter()
        .enumerate()
        .map(|(i, &m)| (m, median(&mut samples[i + 1])))
        .collect();
    Ok(Timings { step_s, methods })
}

/// Most calls [`time_linearisers`] makes (one step and four linearisations
/// per repeat): about ten minutes at the accurate setting.
pub const MAX_TIMED_CALLS: f64 = 500_000.0;

/// `repeat` must be at least 1 and imply at most [`MAX_TIMED_CALLS`] calls.
pub fn check_repeat(repeat: usize) -> Result<(), Error> {
    if repeat == 0 {
        return Err(Error::InvalidParameter {
            field: "repeat",
            value: 0.0,
            reason: "must be at least 1",
        });
    }
    let per_repeat = (Linearizer::ALL.len() + 1) as f64;
    crate::error::ensure_fits(
        "repeat",
        repeat as f64,
        repeat as f64 * per_repeat,
        MAX_TIMED_CALLS,
        "timed calls",
        || (MAX_TIMED_CALLS / per_repeat).floor(),
    )?;
    Ok(())
}

/// One row of Table I.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TableRow {
    pub method: Linearizer,
    /// Plain-step evaluations per linearisation (for the finite differences) —
    /// the paper's "computational complexity" column; `None` for the
    /// single-pass methods.
    pub steps_per_call: Option<usize>,
    /// Our median time [s].
    pub median_s: f64,
    /// Our time over the analytic method's.
    pub ratio_to_analytic: f64,
    /// The paper's time [s] and ratio, where it has one.
    pub paper_s: Option<f64>,
    pub paper_ratio: Option<f64>,
    /// `max|A − A_ref| / max|A_ref|` and the same for `B`.
    pub error_a: f64,
    pub error_b: f64,
}

/// Table I, measured at the reference's controlled point on a 3° slope.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TableI {
    pub rows: Vec<TableRow>,
    /// One plain step [s] and the analytic method's ratio to it.
    pub step_s: f64,
    pub analytic_over_step: f64,
    pub x: Vec<f64>,
    pub u: Vec<f64>,
    pub repeat: usize,
    pub integrator: String,
}

struct ReferencePoint {
    x: Section,
    u: Controls,
    a: SMatrix<f64, 4, 4>,
    b: SMatrix<f64, 4, 6>,
}

/// The independent reference (`data/compass_gait_reference.json`, made by
/// `tools/reference/compass_gait_reference.py`: scipy DOP853 with sympy's
/// derivatives) as JSON text: passive gaits, steps and Jacobians.
pub const REFERENCE_JSON: &str = include_str!("../data/compass_gait_reference.json");

/// The controlled point of the committed reference (3° slope).
fn reference_point() -> Result<ReferencePoint, Error> {
    let bad = |reason: &str| Error::Numerical {
        what: "reference data",
        reason: reason.into(),
    };
    let data: serde_json::Value =
        serde_json::from_str(REFERENCE_JSON).map_err(|e| bad(&e.to_string()))?;
    let point = data["cases"][0]["jacobians"]
        .as_array()
        .and_then(|ps| ps.iter().find(|p| p["label"] == "perturbed_A"))
        .ok_or_else(|| bad("no perturbed_A point"))?;
    let num = |v: &serde_json::Value| v.as_f64().ok_or_else(|| bad("not a number"));
    let vector = |v: &serde_json::Value, n: usize| -> Result<Vec<f64>, Error> {
        (0..n).map(|i| num(&v[i])).collect()
    };
    let x = SVector::from_column_slice(&vector(&point["x"], 4)?);
    let u = SVector::from_column_slice(&vector(&point["u"], 6)?);
    let mut a = SMatrix::<f64, 4, 4>::zeros();
    let mut b = SMatrix::<f64, 4, 6>::zeros();
    for i in 0..4 {
        a.set_row(
            i,
            &SVector::<f64, 4>::from_column_slice(&vector(&point["A"][i], 4)?).transpose(),
        );
        b.set_row(
            i,
            &SVector::<f64, 6>::from_column_slice(&vector(&point["B"][i], 6)?).transpose(),
        );
    }
    Ok(ReferencePoint { x, u, a, b })
}

/// Measure Table I with `walker` (a 3° walker; its settings are the
/// "same tolerance" of the comparison).
pub fn table_i(walker: &Walker, repeat: usize) -> Result<TableI, Error> {
    let r = reference_point()?;
    let timings = time_linearisers(walker, &r.x, &r.u, repeat)?;
    let analytic = timings.of(Linearizer::Analytic);
    let paper_analytic = PAPER_TABLE_I[2].1;
    let mut rows = Vec::new();
    for &method in &Linearizer::ALL {
        let (_, jac) = walker.linearize(method, &r.x, &r.u)?;
        let jac = jac.ok_or_else(|| Error::Numerical {
            what: "Table I",
            reason: format!(
                "{} found no regular step at the reference point",
                method.name()
            ),
        })?;
        let paper_s = PAPER_TABLE_I
            .iter()
            .find(|(m, _)| *m == method)
            .map(|(_, t)| *t);
        let (nx, nu) = (4, 6);
        rows.push(TableRow {
            method,
            steps_per_call: method.plain_steps_per_call(nx, nu),
            median_s: timings.of(method),
            ratio_to_analytic: timings.of(method) / analytic,
            paper_s,
            paper_ratio: paper_s.map(|t| t / paper_analytic),
            error_a: (jac.a - r.a).amax() / r.a.amax(),
            error_b: (jac.b - r.b).amax() / r.b.amax(),
        });
    }
    let s = walker.settings();
    Ok(TableI {
        rows,
        step_s: timings.step_s,
        analytic_over_step: analytic / timings.step_s,
        x: r.x.iter().copied().collect(),
        u: r.u.iter().copied().collect(),
        repeat,
        integrator: format!("rtol {:e}, atol {:e}", s.rtol, s.atol),
    })
}

impl TableI {
    /// The table as Markdown, ours beside the paper's.
    pub fn markdown(&self) -> String {
        let mut out = String::from(
            "| method | plain steps per call | ours [µs] | ours / analytic | paper [ms] | paper / analytic | rel. error A | rel. error B |\n|---|---|---|---|---|---|---|---|\n",
        );
        for r in &self.rows {
            let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or("—".to_string(), f);
            out.push_str(&format!(
                "| {} | {} | {:.1} | {:.2} | {} | {} | {:.1e} | {:.1e} |\n",
                r.method.name(),
                r.steps_per_call
                    .map_or("1 pass".to_string(), |n| n.to_string()),
                r.median_s * 1e6,
                r.ratio_to_analytic,
                opt(r.paper_s, &|t| format!("{:.2}", t * 1e3)),
                opt(r.paper_ratio, &|t| format!("{t:.2}")),
                r.error_a,
                r.error_b,
            ));
        }
        out.push_str(&format!(
            "\nOne plain step: {:.1} µs; analytic / one plain step = {:.2} (paper: 0.93 ms for the analytic gradient). \
             Integrator {}; medians of {} interleaved calls.\n",
            self.step_s * 1e6,
            self.analytic_over_step,
            self.integrator,
            self.repeat
        ));
        out
    }
}

// ---------------------------------------------------------------------------
// Fig. 7–8: one open-loop plan over the paper's 10 steps.

use crate::mpc::{Ground, OpenLoopPlan, deviation, open_loop_plan};
use crate::plot::{LineChart, Series};
use crate::scenario::Scenario;

/// A foothold of the plan after one iteration (iteration 0 = passive
/// nominal): the stance toe of step `step` (placed by touchdown `step`),
/// numbered as in `stepwise walk`'s files. CSV columns carry their units
/// (`foothold_m`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FootRow {
    pub iteration: usize,
    pub step: usize,
    /// Stance-toe position along the ramp [m].
    #[serde(rename = "foothold_m")]
    pub foothold: f64,
    /// True terrain cost there.
    pub terrain_cost: f64,
}

/// One iteration of the solve.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IterRow {
    pub iteration: usize,
    pub cost: f64,
    pub terrain_cost: f64,
    pub step_size: f64,
    pub mu: f64,
    pub expected_reduction: f64,
}

/// One step of the final plan beside the passive nominal: the section
/// state `x_n` just before touchdown `n` (so `p` is the trailing toe, the
/// foothold of step `n − 1`), the controls of step `n` and the foothold
/// of step `n` (`x_{n+1}`'s toe). The last row is the state the horizon
/// ends in, without controls or foothold. CSV columns carry their units.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepRow {
    pub step: usize,
    #[serde(rename = "nominal_theta_st_rad")]
    pub nominal_theta_st: f64,
    #[serde(rename = "nominal_dtheta_st_rad_per_s")]
    pub nominal_dtheta_st: f64,
    #[serde(rename = "nominal_dtheta_sw_rad_per_s")]
    pub nominal_dtheta_sw: f64,
    #[serde(rename = "nominal_p_m")]
    pub nominal_p: f64,
    /// The passive nominal's foothold of step `n` [m].
    #[serde(rename = "nominal_foothold_m")]
    pub nominal_foothold: Option<f64>,
    #[serde(rename = "theta_st_rad")]
    pub theta_st: f64,
    #[serde(rename = "dtheta_st_rad_per_s")]
    pub dtheta_st: f64,
    #[serde(rename = "dtheta_sw_rad_per_s")]
    pub dtheta_sw: f64,
    #[serde(rename = "p_m")]
    pub p: f64,
    /// The plan's foothold of step `n` [m].
    #[serde(rename = "foothold_m")]
    pub foothold: Option<f64>,
    #[serde(rename = "i1_N_s")]
    pub i1: Option<f64>,
    #[serde(rename = "i2_N_s")]
    pub i2: Option<f64>,
    #[serde(rename = "kp1_N_m_per_rad")]
    pub kp1: Option<f64>,
    #[serde(rename = "kp2_N_m_per_rad")]
    pub kp2: Option<f64>,
    #[serde(rename = "kd1_N_m_s_per_rad")]
    pub kd1: Option<f64>,
    #[serde(rename = "kd2_N_m_s_per_rad")]
    pub kd2: Option<f64>,
    /// Weighted distance from the passive gait's section state.
    pub deviation: f64,
    /// `deviation` over its largest value along the plan (Fig. 8b).
    pub deviation_scaled: f64,
    /// Kinetic energy just before the touchdown [J].
    #[serde(rename = "kinetic_energy_J")]
    pub kinetic_energy: f64,
    /// Total mechanical energy just before the touchdown [J] and its
    /// deviation from the passive nominal's at the same step (Fig. 8c).
    #[serde(rename = "energy_J")]
    pub energy: f64,
    #[serde(rename = "energy_nominal_J")]
    pub energy_nominal: f64,
    #[serde(rename = "energy_deviation_J")]
    pub energy_deviation: f64,
}

/// The data behind Fig. 7 and 8.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanExperiment {
    pub plan: OpenLoopPlan,
    pub footholds: Vec<FootRow>,
    pub iterations: Vec<IterRow>,
    pub steps: Vec<StepRow>,
    /// Sum of the true terrain cost over the footholds, nominal and optimised.
    pub nominal_terrain_cost: f64,
    pub optimised_terrain_cost: f64,
    /// Deviation from the passive gait at the end of the horizon.
    pub final_deviation: f64,
}

/// Plan the scenario open-loop and tabulate what Fig. 7–8 show.
pub fn plan_experiment(sc: &Scenario) -> Result<PlanExperiment, Error> {
    let plan = open_loop_plan(&sc.setup, &sc.ground)?;
    let model = sc.setup.walker.model();
    let x_ref = sc.setup.walker.gait().section;
    let cost = |p: f64| sc.ground.cost(p);
    let footholds = plan
        .states
        .iter()
        .enumerate()
        .flat_map(|(k, xs)| {
            // x_n's toe is the foothold of step n − 1.
            xs.iter().enumerate().skip(1).map(move |(n, x)| FootRow {
                iteration: k,
                step: n - 1,
                foothold: x[3],
                terrain_cost: cost(x[3]),
            })
        })
        .collect();
    let iterations = plan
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
        .max(f64::MIN_POSITIVE);
    let energy = |x: &Section| model.energy(&crate::hybrid::HybridModel::lift(model, x), x[3]);
    let kinetic = |x: &Section| model.kinetic_energy(&crate::hybrid::HybridModel::lift(model, x));
    let steps = best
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
                nominal_p: xn[3],
                nominal_foothold: nominal.get(n + 1).map(|x| x[3]),
                theta_st: x[0],
                dtheta_st: x[1],
                dtheta_sw: x[2],
                p: x[3],
                foothold: best.get(n + 1).map(|x| x[3]),
                i1: u.map(|u| u[0]),
                i2: u.map(|u| u[1]),
                kp1: u.map(|u| u[2]),
                kp2: u.map(|u| u[3]),
                kd1: u.map(|u| u[4]),
                kd2: u.map(|u| u[5]),
                deviation: deviation(x, &x_ref),
                deviation_scaled: deviation(x, &x_ref) / max_dev,
                kinetic_energy: kinetic(x),
                energy: energy(x),
                energy_nominal: energy(xn),
                energy_deviation: energy(x) - energy(xn),
            }
        })
        .collect();
    let total = |xs: &[Section]| xs.iter().skip(1).map(|x| cost(x[3])).sum::<f64>();
    Ok(PlanExperiment {
        nominal_terrain_cost: total(nominal),
        optimised_terrain_cost: total(best),
        final_deviation: deviation(&best[best.len() - 1], &x_ref),
        plan,
        footholds,
        iterations,
        steps,
    })
}

impl PlanExperiment {
    /// Footholds of iteration `k`.
    pub fn footholds_of(&self, k: usize) -> Vec<&FootRow> {
        self.footholds.iter().filter(|f| f.iteration == k).collect()
    }

    /// Fig. 7: the terrain cost along the ground with the nominal and the
    /// optimised footholds after each iteration.
    pub fn fig7(&self, sc: &Scenario) -> LineChart {
        let (lo, hi) = self
            .footholds
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), f| {
                (a.min(f.foothold), b.max(f.foothold))
            });
        let (lo, hi) = (lo - 0.3, hi + 0.3);
        let terrain = (0..=800)
            .map(|i| lo + (hi - lo) * i as f64 / 800.0)
            .map(|s| (s, sc.ground.cost(s)))
            .collect();
        let mut series = vec![Series {
            name: "terrain cost c(s)".into(),
            points: terrain,
            markers: false,
            line: true,
        }];
        let last = self.plan.states.len() - 1;
        for k in 0..=last {
            let name = match k {
                0 => "nominal (passive) footholds".to_string(),
                k if k == last => format!("optimised, iteration {k}"),
                k => format!("iteration {k}"),
            };
            if k == 0 || k == last || k <= 4 {
                let points = self
                    .footholds_of(k)
                    .iter()
                    .map(|f| (f.foothold, f.terrain_cost))
                    .collect();
                series.push(Series {
                    name,
                    points,
                    markers: true,
                    line: false,
                });
            }
        }
        LineChart {
            title: "Fig. 7 — footholds over the terrain cost, per iLQR iteration".into(),
            x_label: "s: distance along the ramp [m]".into(),
            y_label: "terrain cost".into(),
            series,
            log_y: false,
        }
    }

    /// Fig. 8a: each foothold's true cost after every iteration, and the total.
    pub fn fig8a(&self) -> LineChart {
        let last = self.plan.states.len() - 1;
        let horizon = self.steps.len() - 1;
        let mut series: Vec<Series> = (0..horizon)
            .filter(|&n| {
                self.footholds
                    .iter()
                    .any(|f| f.step == n && f.terrain_cost > 1e-3)
            })
            .map(|n| Series {
                name: format!("foothold of step {n}"),
                points: (0..=last)
                    .filter_map(|k| {
                        self.footholds
                            .iter()
                            .find(|f| f.iteration == k && f.step == n)
                    })
                    .map(|f| (f.iteration as f64, f.terrain_cost))
                    .collect(),
                markers: true,
                line: true,
            })
            .collect();
        series.push(Series {
            name: "total over the footholds".into(),
            points: (0..=last)
                .map(|k| {
                    (
                        k as f64,
                        self.footholds_of(k).iter().map(|f| f.terrain_cost).sum(),
                    )
                })
                .collect(),
            markers: true,
            line: true,
        });
        LineChart {
            title: "Fig. 8a — foothold cost per iteration".into(),
            x_label: "iLQR iteration".into(),
            y_label: "true terrain cost".into(),
            series,
            log_y: false,
        }
    }

    /// Fig. 8b: deviation from the passive gait per step, scaled by its maximum.
    pub fn fig8b(&self) -> LineChart {
        LineChart {
            title: "Fig. 8b — state deviation from the passive gait".into(),
            x_label: "step".into(),
            y_label: "deviation / max deviation".into(),
            series: vec![Series {
                name: "optimised plan".into(),
                points: self
                    .steps
                    .iter()
                    .map(|s| (s.step as f64, s.deviation_scaled))
                    .collect(),
                markers: true,
                line: true,
            }],
            log_y: false,
        }
    }

    /// Fig. 8c: energy deviation from the passive nominal per step.
    pub fn fig8c(&self) -> LineChart {
        let nominal_ke: Vec<f64> = self.steps.iter().map(|s| s.kinetic_energy).collect();
        let ke0 = nominal_ke.first().copied().unwrap_or(0.0);
        LineChart {
            title: "Fig. 8c — energy deviation from the passive nominal".into(),
            x_label: "step".into(),
            y_label: "energy deviation [J]".into(),
            series: vec![
                Series {
                    name: "total energy − nominal".into(),
                    points: self
                        .steps
                        .iter()
                        .map(|s| (s.step as f64, s.energy_deviation))
                        .collect(),
                    markers: true,
                    line: true,
                },
                Series {
                    name: "kinetic energy − its value at step 0".into(),
                    points: self
                        .steps
                        .iter()
                        .map(|s| (s.step as f64, s.kinetic_energy - ke0))
                        .collect(),
                    markers: true,
                    line: true,
                },
            ],
            log_y: false,
        }
    }
}
