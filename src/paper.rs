//! The paper's experiments regenerated: Table I (time and accuracy of the
//! four linearisers), with our numbers beside the published ones.
//!
//! Accuracy is measured against the independent scipy reference committed
//! in `tests/data/compass_gait_reference.json` (variational equations at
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
    let repeat = repeat.max(1);
    let mut samples: Vec<Vec<f64>> = vec![Vec::with_capacity(repeat); Linearizer::ALL.len() + 1];
    for _ in 0..repeat {
        let start = Instant::now();
        std::hint::black_box(walker.step(x, u)?);
        samples[0].push(start.elapsed().as_secs_f64());
        for (i, &m) in Linearizer::ALL.iter().enumerate() {
            let start = Instant::now();
            std::hint::black_box(walker.linearize(m, x, u)?);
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

/// The controlled point of the committed reference (3° slope).
fn reference_point() -> Result<ReferencePoint, Error> {
    let bad = |reason: &str| Error::Numerical {
        what: "reference data",
        reason: reason.into(),
    };
    let data: serde_json::Value =
        serde_json::from_str(include_str!("../tests/data/compass_gait_reference.json"))
            .map_err(|e| bad(&e.to_string()))?;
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
            steps_per_call: match method {
                Linearizer::ForwardDifference => Some(nx + nu + 1),
                Linearizer::CentralDifference => Some(2 * (nx + nu)),
                _ => None,
            },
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
