//! `CompassGait`, its `PassiveGait` and one step's `StepResult`: the return
//! map `P(x, u)` and its Jacobians from Python. Symbols and units as in the
//! crate's `gait` and `return_map` modules (see `lib.rs`).

use crate::errors::value_error;
use numpy::ndarray::Array2;
use numpy::{Complex64, IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use stepwise::Error;
use stepwise::gait::Walker;
use stepwise::integrate::Settings;
use stepwise::linearize::Linearizer;
use stepwise::models::compass_gait::{ControlBounds, Controls, Params, Section};
use stepwise::return_map::StepOutcome;

/// The entries of `obj` as f64: a float64 numpy array without a copy of
/// its Python objects, anything else (list, tuple, other dtype) through
/// the sequence protocol. `what` names the argument in errors.
pub(crate) fn floats(obj: &Bound<'_, PyAny>, what: &'static str) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>() {
        a.as_array().iter().copied().collect()
    } else {
        obj.extract::<Vec<f64>>().map_err(|_| {
            value_error(format!(
                "{what}: expected a 1-D sequence of numbers, got {}",
                obj.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ))
        })?
    };
    Ok(v)
}

/// Section state from 3 entries (`p = 0`, as the CLI's `--state`) or 4.
pub(crate) fn section(obj: &Bound<'_, PyAny>) -> PyResult<Section> {
    let v = floats(obj, "x")?;
    match v.len() {
        3 => Ok(Section::new(v[0], v[1], v[2], 0.0)),
        4 => Ok(Section::from_column_slice(&v)),
        n => Err(value_error(Error::DimensionMismatch {
            what: "x (section state [θst, θ̇st, θ̇sw] or [θst, θ̇st, θ̇sw, p])",
            expected: 3,
            found: n,
        })),
    }
}

pub(crate) fn controls(obj: &Bound<'_, PyAny>) -> PyResult<Controls> {
    let v = floats(obj, "u")?;
    if v.len() != 6 {
        return Err(value_error(Error::DimensionMismatch {
            what: "u (controls [ι1, ι2, kp1, kp2, kd1, kd2])",
            expected: 6,
            found: v.len(),
        }));
    }
    Ok(Controls::from_column_slice(&v))
}

/// The Jacobians `A` (4, 4) and `B` (4, 6) as numpy arrays.
type AB<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

fn array1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

fn matrix<'py>(
    py: Python<'py>,
    shape: (usize, usize),
    at: impl Fn((usize, usize)) -> f64,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn(shape, at).into_pyarray(py)
}

/// Drake's compass gait walker on a ramp, tracking its own passive gait
/// with the hip PD law; one call of `step` is one whole step of the return
/// map `P(x, u)`.
///
/// CompassGait(slope=π/60, *, m=5.0, mh=10.0, l=1.0, b=0.5, g=9.81, fast=False)
///
/// slope [rad] in [0, π/2); m leg mass [kg]; mh hip mass [kg]; l leg length
/// [m]; b hip to leg mass [m]; g gravity [m/s²] (Drake's defaults). `fast`
/// uses the planner's integrator setting (~1e-7) instead of the accurate one
/// (~1e-10), like the CLI's `--fast`. Raises StepwiseError for a parameter
/// out of its range or a slope without a passive gait.
#[pyclass(module = "stepwise", frozen)]
pub struct CompassGait {
    pub walker: Walker,
}

#[pymethods]
impl CompassGait {
    #[new]
    #[pyo3(signature = (slope=None, *, m=None, mh=None, l=None, b=None, g=None, fast=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        slope: Option<f64>,
        m: Option<f64>,
        mh: Option<f64>,
        l: Option<f64>,
        b: Option<f64>,
        g: Option<f64>,
        fast: bool,
    ) -> PyResult<Self> {
        let d = Params::default();
        let params = Params {
            m: m.unwrap_or(d.m),
            mh: mh.unwrap_or(d.mh),
            l: l.unwrap_or(d.l),
            b: b.unwrap_or(d.b),
            g: g.unwrap_or(d.g),
            slope: slope.unwrap_or(d.slope),
        };
        let settings = if fast {
            Settings::fast()
        } else {
            Settings::accurate()
        };
        let walker = py
            .detach(|| Walker::new(params, ControlBounds::default(), settings))
            .map_err(value_error)?;
        Ok(CompassGait { walker })
    }

    /// The model parameters: dict with keys m, mh, l, b, g, slope.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.walker.model().params();
        let d = PyDict::new(py);
        for (k, v) in [
            ("m", p.m),
            ("mh", p.mh),
            ("l", p.l),
            ("b", p.b),
            ("g", p.g),
            ("slope", p.slope),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// The passive period-one gait (the fixed point of P(x, 0)), the PD reference.
    fn passive_gait(&self) -> PassiveGait {
        PassiveGait {
            gait: self.walker.gait().clone(),
        }
    }

    /// One step of the return map from section state x ((3,) or (4,) with
    /// the stance toe p [m]) with controls u (6,). A fall is an outcome
    /// (StepResult.outcome), not an error; raises StepwiseError for a
    /// non-finite state, a wrong shape or a control outside its bounds.
    fn step(&self, x: &Bound<'_, PyAny>, u: &Bound<'_, PyAny>) -> PyResult<StepResult> {
        let (x, u) = (section(x)?, controls(u)?);
        let outcome = self.walker.step(&x, &u).map_err(value_error)?;
        Ok(StepResult::new(&self.walker, &outcome))
    }

    /// The Jacobians (A (4, 4), B (4, 6)) of the return map at (x, u), x in
    /// [θst, θ̇st, θ̇sw, p] order, by method "analytic" (default), "forward",
    /// "central" or "dual". Raises StepwiseError when the step from (x, u)
    /// does not end in a touchdown.
    #[pyo3(signature = (x, u, method="analytic"))]
    fn linearize<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        method: &str,
    ) -> PyResult<AB<'py>> {
        let m = Linearizer::from_name(method).ok_or_else(|| {
            value_error(format!(
                "method '{method}': expected analytic, forward, central or dual"
            ))
        })?;
        let (x, u) = (section(x)?, controls(u)?);
        let (outcome, jac) = self.walker.linearize(m, &x, &u).map_err(value_error)?;
        let j = jac.ok_or_else(|| {
            value_error(format!(
                "no Jacobian at this point: the step ends in '{}'",
                outcome.label()
            ))
        })?;
        Ok((
            matrix(py, (4, 4), |ij| j.a[ij]),
            matrix(py, (4, 6), |ij| j.b[ij]),
        ))
    }

    fn __repr__(&self) -> String {
        let p = self.walker.model().params();
        format!(
            "CompassGait(slope={}, m={}, mh={}, l={}, b={}, g={})",
            p.slope, p.m, p.mh, p.l, p.b, p.g
        )
    }
}

/// The passive gait of a CompassGait: x_minus, x_plus (4,) full states just
/// before / after the impact [θst, θsw, θ̇st, θ̇sw]; section (3,) the section
/// state [θst⁻, θ̇st⁻, θ̇sw⁻]; period [s]; step_length [m]; eigenvalues
/// complex (3,) of jacobian (3, 3), the section map's Jacobian; slope [rad];
/// residual, Newton's max|P(x) − x|.
#[pyclass(module = "stepwise", frozen)]
pub struct PassiveGait {
    gait: stepwise::gait::PassiveGait,
}

#[pymethods]
impl PassiveGait {
    #[getter]
    fn x_minus<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.gait.x_minus.as_slice())
    }
    #[getter]
    fn x_plus<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.gait.x_plus.as_slice())
    }
    #[getter]
    fn section<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.gait.section.as_slice()[..3])
    }
    #[getter]
    fn period(&self) -> f64 {
        self.gait.period
    }
    #[getter]
    fn step_length(&self) -> f64 {
        self.gait.step_length
    }
    #[getter]
    fn slope(&self) -> f64 {
        self.gait.slope
    }
    #[getter]
    fn residual(&self) -> f64 {
        self.gait.residual
    }
    #[getter]
    fn jacobian<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, (3, 3), |ij| self.gait.jacobian[ij])
    }
    #[getter]
    fn eigenvalues<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<Complex64>> {
        let v: Vec<Complex64> = self
            .gait
            .eigenvalues
            .iter()
            .map(|c| Complex64::new(c.re, c.im))
            .collect();
        PyArray1::from_vec(py, v)
    }
    fn __repr__(&self) -> String {
        format!(
            "PassiveGait(slope={}, period={}, step_length={})",
            self.gait.slope, self.gait.period, self.gait.step_length
        )
    }
}

/// One step of the return map: x_next (3,) the next section state
/// [θst⁻, θ̇st⁻, θ̇sw⁻] or None when the step did not end in a touchdown;
/// q_minus (4,) the full state at the touchdown (or where the step ended);
/// time [s] of the swing; step_length [m] (None without a touchdown);
/// outcome "impact", "fell: <reason>" or "no_impact". The keys of the CLI's
/// `stepwise step --json`, with the same numbers.
#[pyclass(module = "stepwise", frozen)]
pub struct StepResult {
    x_next: Option<[f64; 3]>,
    q_minus: [f64; 4],
    #[pyo3(get)]
    time: f64,
    #[pyo3(get)]
    step_length: Option<f64>,
    #[pyo3(get)]
    outcome: String,
}

impl StepResult {
    fn new(walker: &Walker, outcome: &StepOutcome<4, 4>) -> StepResult {
        let (x_next, q, time, step_length) = match outcome {
            StepOutcome::Impact(s) => (
                Some([s.x_next[0], s.x_next[1], s.x_next[2]]),
                s.q_minus,
                s.time,
                Some(walker.model().step_length(&s.q_minus)),
            ),
            StepOutcome::Fell { time, q, .. } | StepOutcome::NoImpact { time, q } => {
                (None, *q, *time, None)
            }
        };
        StepResult {
            x_next,
            q_minus: [q[0], q[1], q[2], q[3]],
            time,
            step_length,
            outcome: outcome.label(),
        }
    }
}

#[pymethods]
impl StepResult {
    #[getter]
    fn x_next<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.x_next.map(|x| array1(py, &x))
    }
    #[getter]
    fn q_minus<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.q_minus)
    }
    fn __repr__(&self) -> String {
        format!(
            "StepResult(outcome={:?}, time={}, x_next={})",
            self.outcome,
            self.time,
            self.x_next.map_or("None".into(), |x| format!("{x:?}"))
        )
    }
}

/// Seconds per call of the Rust `Walker::step` alone (mean of `n` calls),
/// for measuring the bindings' overhead; not part of the public API.
#[pyfunction]
pub fn time_rust_step(
    walker: &CompassGait,
    x: &Bound<'_, PyAny>,
    u: &Bound<'_, PyAny>,
    n: usize,
) -> PyResult<f64> {
    if !(1..=10_000_000).contains(&n) {
        return Err(value_error(format!("n = {n}: must be in [1, 10000000]")));
    }
    let (x, u) = (section(x)?, controls(u)?);
    let start = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(walker.walker.step(std::hint::black_box(&x), &u))
            .map_err(value_error)?;
    }
    Ok(start.elapsed().as_secs_f64() / n as f64)
}
