//! `Controller`: one of the walk's controllers driven touchdown by touchdown
//! from the caller's own loop — a simulator or a robot — through the
//! library's `mpc::Online` (the decisions `walk` would make from the same
//! measured states).

use crate::errors::value_error;
use crate::scenario::Scenario;
use crate::walker::{controls, floats, section};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use stepwise::Error;
use stepwise::models::compass_gait::State;
use stepwise::mpc::{ControllerKind, Online, TerrainGround};

/// A controller of `scenario` ("unified", "unified-h1", "footholds-first",
/// "footholds-first-lqr" or "passive") for the caller's own loop. At
/// touchdown `step` give `decide` the measured section state
/// [θst⁻, θ̇st⁻, θ̇sw⁻, p]; it returns the controls of the coming step. During
/// the step the hip tracks `reference(t)` with the decided gains
/// (`hip_torque(t, q, u)`, t [s] after the impact), and the toe impulses act
/// at the impact. The terrain it sees is the scenario's, with its perception
/// window and timed updates. Pushes are the caller's: when one is detected,
/// `react(t, q)` gives the gains for the rest of the swing.
#[pyclass(module = "stepwise", unsendable)]
pub struct Controller {
    online: Online<TerrainGround>,
}

#[pymethods]
impl Controller {
    #[new]
    #[pyo3(signature = (scenario, controller="unified"))]
    fn new(scenario: &Scenario, controller: &str) -> PyResult<Controller> {
        let sc = &scenario.sc;
        let kind = ControllerKind::from_name(controller, sc.footholds_first).ok_or_else(|| {
            value_error(format!(
                "controller: unknown controller {controller} (one of {})",
                ControllerKind::NAMES.join(", ")
            ))
        })?;
        let online = Online::new(
            sc.setup.walker.clone(),
            &sc.setup.settings,
            sc.ground.clone(),
            &kind,
        )
        .map_err(value_error)?;
        Ok(Controller { online })
    }

    /// The controller's name.
    #[getter]
    fn name(&self) -> &'static str {
        self.online.name()
    }

    /// The decision at touchdown `step` from the measured section state `x`
    /// (4,): a dict with `u` (6,) the controls, `footholds` the planned
    /// footholds [m] (empty without a plan), and, for a controller that
    /// plans, `status`, `iterations` and `time_s` of its replan.
    fn decide<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        step: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let x = section(x)?;
        let d = self.online.decide(step, &x).map_err(value_error)?;
        let out = PyDict::new(py);
        out.set_item("u", PyArray1::from_slice(py, d.u.as_slice()))?;
        out.set_item("footholds", PyArray1::from_slice(py, &d.footholds))?;
        if let Some(r) = &d.replan {
            out.set_item("status", format!("{:?}", r.status))?;
            out.set_item("iterations", r.iterations)?;
            out.set_item("time_s", r.time_s)?;
        }
        Ok(out)
    }

    /// A push was detected in the step last decided: `t` [s] after its
    /// impact the measured full state is `q` (4,). The controls `u` (6,) for
    /// the rest of the swing (same impulses, new gains), or None to keep the
    /// step's (and for a controller that does not react within a step).
    fn react<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        let q = full_state(q)?;
        let r = self.online.react(t, &q).map_err(value_error)?;
        Ok(r.map(|r| PyArray1::from_slice(py, r.u.as_slice())))
    }

    /// The PD reference `qᵈ(t)` (4,) of the coming step at `t` [s] after the impact.
    fn reference<'py>(&self, py: Python<'py>, t: f64) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.online.reference().eval(t).as_slice())
    }

    /// The hip torque [N·m] of the gains of `u` (6,) at `t` [s] after the
    /// impact in full state `q` = [θst, θsw, θ̇st, θ̇sw] (4,).
    fn hip_torque(&self, t: f64, q: &Bound<'_, PyAny>, u: &Bound<'_, PyAny>) -> PyResult<f64> {
        Ok(self.online.hip_torque(t, &full_state(q)?, &controls(u)?))
    }
}

fn full_state(q: &Bound<'_, PyAny>) -> PyResult<State> {
    let v = floats(q, "q")?;
    if v.len() != 4 {
        return Err(value_error(Error::DimensionMismatch {
            what: "q (full state [θst, θsw, θ̇st, θ̇sw])",
            expected: 4,
            found: v.len(),
        }));
    }
    Ok(State::from_column_slice(&v))
}
