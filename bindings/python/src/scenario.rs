//! `Scenario`, `walk` and `plan`: the MPC walk and the open-loop plan of a
//! scenario, with the files and columns of `stepwise walk` / `stepwise plan`
//! (made by the library's `report::walk_files`, so the bytes are the CLI's).

use crate::errors::{os_error, value_error};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use std::path::{Path, PathBuf};
use stepwise::mpc::{ControllerKind, StepLog, walk as run_walk};
use stepwise::output::write_atomic;
use stepwise::paper::plan_experiment;
use stepwise::report::walk_files::{Files, plan_files, walk_files};

/// A walking scenario: the model, planner, MPC, terrain, disturbances and
/// seed of one experiment, as in a scenario TOML file (docs/mpc.md lists its
/// tables and keys). Build it with Scenario.default(), Scenario.paper(),
/// Scenario.from_toml(path), Scenario.from_str(text) or Scenario.from_dict(d);
/// unknown keys and values out of range raise StepwiseError naming the
/// file, line and key.
#[pyclass(module = "stepwise", frozen)]
pub struct Scenario {
    pub(crate) sc: stepwise::scenario::Scenario,
}

fn built(
    py: Python<'_>,
    f: impl FnOnce() -> Result<stepwise::scenario::Scenario, stepwise::scenario::ScenarioError> + Send,
) -> PyResult<Scenario> {
    py.detach(f).map(|sc| Scenario { sc }).map_err(value_error)
}

#[pymethods]
impl Scenario {
    /// The embedded default scenario (what `stepwise walk` runs without --scenario).
    #[staticmethod]
    fn default(py: Python<'_>) -> PyResult<Scenario> {
        built(py, stepwise::scenario::Scenario::default_scenario)
    }

    /// The embedded paper experiment (what `stepwise plan` plans without --scenario).
    #[staticmethod]
    fn paper(py: Python<'_>) -> PyResult<Scenario> {
        built(py, stepwise::scenario::Scenario::paper)
    }

    /// Read a scenario TOML file; relative paths in it resolve against its folder.
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> PyResult<Scenario> {
        built(py, move || stepwise::scenario::Scenario::load(&path))
    }

    /// A scenario from TOML text; `name` names it in errors, relative paths
    /// resolve against `base_dir`.
    #[staticmethod]
    #[pyo3(signature = (text, name="<string>", base_dir=PathBuf::from(".")))]
    fn from_str(py: Python<'_>, text: &str, name: &str, base_dir: PathBuf) -> PyResult<Scenario> {
        built(py, || {
            stepwise::scenario::Scenario::from_str(text, name, &base_dir)
        })
    }

    /// A scenario from a dict of its TOML tables (JSON-like values; the
    /// same keys as the file). Errors name the key; their line numbers
    /// refer to the dict written as TOML (`Scenario.dict_to_toml(d)`).
    #[staticmethod]
    #[pyo3(signature = (d, base_dir=PathBuf::from(".")))]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyDict>, base_dir: PathBuf) -> PyResult<Scenario> {
        let text = Scenario::dict_to_toml(py, d)?;
        built(py, || {
            stepwise::scenario::Scenario::from_str(&text, "<dict>", &base_dir)
        })
    }

    /// The TOML text `from_dict` reads for `d`.
    #[staticmethod]
    fn dict_to_toml(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<String> {
        let json: String = py
            .import("json")?
            .call_method1("dumps", (d,))
            .map_err(|e| value_error(format!("scenario dict: {e}")))?
            .extract()?;
        let value: serde_json::Value = serde_json::from_str(&json).map_err(value_error)?;
        toml::to_string(&value).map_err(|e| value_error(format!("scenario dict: {e}")))
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> &str {
        &self.sc.spec.name
    }
    /// Where it came from: a path, "<default>", "<paper>", "<string>" or "<dict>".
    #[getter]
    fn file(&self) -> &str {
        &self.sc.file
    }
    #[getter]
    fn description(&self) -> &str {
        &self.sc.spec.description
    }
    /// The seed of its noise.
    #[getter]
    fn seed(&self) -> u64 {
        self.sc.spec.seed
    }
    /// Steps to walk.
    #[getter]
    fn steps(&self) -> usize {
        self.sc.setup.settings.steps
    }
    /// Planning horizon [steps].
    #[getter]
    fn horizon(&self) -> usize {
        self.sc.setup.settings.horizon
    }
    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, file={:?}, steps={}, horizon={})",
            self.sc.spec.name,
            self.sc.file,
            self.sc.setup.settings.steps,
            self.sc.setup.settings.horizon
        )
    }
}

/// A CSV file as a dict of columns: integers as int64, other numbers as
/// float64 with empty cells NaN, anything else as a numpy str array.
pub(crate) fn table<'py>(py: Python<'py>, bytes: &[u8]) -> PyResult<Bound<'py, PyDict>> {
    let mut reader = csv::Reader::from_reader(bytes);
    let header: Vec<String> = reader
        .headers()
        .map_err(value_error)?
        .iter()
        .map(String::from)
        .collect();
    let mut cols: Vec<Vec<String>> = vec![Vec::new(); header.len()];
    for row in reader.records() {
        let row = row.map_err(value_error)?;
        for (c, cell) in cols.iter_mut().zip(row.iter()) {
            c.push(cell.to_string());
        }
    }
    let np = py.import("numpy")?;
    let d = PyDict::new(py);
    for (name, cells) in header.iter().zip(cols) {
        if let Some(ints) = cells
            .iter()
            .map(|c| c.parse::<i64>().ok())
            .collect::<Option<Vec<i64>>>()
            .filter(|v| !v.is_empty())
        {
            d.set_item(name, PyArray1::from_vec(py, ints))?;
        } else if let Some(floats) = cells
            .iter()
            .map(|c| {
                if c.is_empty() {
                    Some(f64::NAN)
                } else {
                    c.parse::<f64>().ok()
                }
            })
            .collect::<Option<Vec<f64>>>()
        {
            d.set_item(name, PyArray1::from_vec(py, floats))?;
        } else {
            d.set_item(
                name,
                np.call_method1("array", (PyList::new(py, cells)?, "U"))?,
            )?;
        }
    }
    Ok(d)
}

/// The bytes of file `name` in `files` (empty when absent).
pub(crate) fn file<'a, N: AsRef<str>>(files: &'a [(N, Vec<u8>)], name: &str) -> &'a [u8] {
    files
        .iter()
        .find(|(n, _)| n.as_ref() == name)
        .map(|(_, b)| b.as_slice())
        .unwrap_or_default()
}

/// Write `files` into `dir` (created if missing), each atomically.
pub(crate) fn write_files<N: AsRef<str>>(files: &[(N, Vec<u8>)], dir: &Path) -> PyResult<()> {
    std::fs::create_dir_all(dir).map_err(|e| os_error(dir, e))?;
    for (name, bytes) in files {
        let path = dir.join(name.as_ref());
        write_atomic(&path, bytes).map_err(|e| os_error(&path, e))?;
    }
    Ok(())
}

fn json<'py>(py: Python<'py>, bytes: &[u8]) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?
        .call_method1("loads", (PyBytes::new(py, bytes),))
}

/// The walks of one scenario (one per controller): summary (dict, the keys
/// of summary.json: scenario, file, seed, steps, horizon, runs — one dict
/// per controller), steps / trajectory / plans / iterations (dicts of numpy
/// arrays: the columns of steps.csv, trajectory.csv, plans.csv,
/// iterations.csv), files (name → bytes) and write(dir), which writes the
/// files `stepwise walk` writes.
#[pyclass(module = "stepwise", frozen)]
pub struct WalkResult {
    files: Files,
}

#[pymethods]
impl WalkResult {
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json(py, file(&self.files, "summary.json"))
    }
    #[getter]
    fn steps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table(py, file(&self.files, "steps.csv"))
    }
    #[getter]
    fn trajectory<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table(py, file(&self.files, "trajectory.csv"))
    }
    #[getter]
    fn plans<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table(py, file(&self.files, "plans.csv"))
    }
    #[getter]
    fn iterations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table(py, file(&self.files, "iterations.csv"))
    }
    /// The files of `stepwise walk`, name → bytes (timings.csv holds wall times).
    #[getter]
    fn files<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        files_dict(py, &self.files)
    }
    /// Write the files into `dir` (created if missing), each atomically.
    fn write(&self, dir: PathBuf) -> PyResult<()> {
        write_files(&self.files, &dir)
    }
}

/// `files` as a dict name → bytes.
pub(crate) fn files_dict<'py, N: AsRef<str>>(
    py: Python<'py>,
    files: &[(N, Vec<u8>)],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, bytes) in files {
        d.set_item(name.as_ref(), PyBytes::new(py, bytes))?;
    }
    Ok(d)
}

/// One open-loop plan: summary (dict, the keys of plan.json), footholds /
/// iterations / steps (dicts of numpy arrays: the columns of footholds.csv,
/// iterations.csv, steps.csv), files and write(dir), as `stepwise plan`.
#[pyclass(module = "stepwise", frozen)]
pub struct PlanResult {
    files: Files,
}

#[pymethods]
impl PlanResult {
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json(py, file(&self.files, "plan.json"))
    }
    #[getter]
    fn footholds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table(py, file(&self.files, "footholds.csv"))
    }
    #[getter]
    fn iterations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table(py, file(&self.files, "iterations.csv"))
    }
    #[getter]
    fn steps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table(py, file(&self.files, "steps.csv"))
    }
    #[getter]
    fn files<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        files_dict(py, &self.files)
    }
    fn write(&self, dir: PathBuf) -> PyResult<()> {
        write_files(&self.files, &dir)
    }
}

/// The controller names, as `stepwise walk --controllers` takes them.
fn controllers() -> String {
    ControllerKind::NAMES.join(", ")
}

/// Walk `scenario` with `controller` (one of "unified", "unified-h1",
/// "footholds-first", "footholds-first-lqr", "passive", or a list of them:
/// all five in that order is `stepwise walk --compare`), all on the same
/// plant, terrain and disturbances. A fall is an outcome (summary["runs"][i]["fell"]).
/// Releases the GIL while walking.
#[pyfunction]
#[pyo3(signature = (scenario, controller=None))]
pub fn walk(
    py: Python<'_>,
    scenario: &Scenario,
    controller: Option<&Bound<'_, PyAny>>,
) -> PyResult<WalkResult> {
    let names: Vec<String> = match controller {
        None => vec!["unified".into()],
        Some(c) => match c.extract::<String>() {
            Ok(s) => vec![s],
            Err(_) => c.extract::<Vec<String>>().map_err(|_| {
                value_error(format!(
                    "controller: expected one of {}, or a list of them",
                    controllers()
                ))
            })?,
        },
    };
    if names.is_empty() || names.len() > ControllerKind::NAMES.len() {
        return Err(value_error(format!(
            "controller: {} entries; expected 1 to {} of {}",
            names.len(),
            ControllerKind::NAMES.len(),
            controllers()
        )));
    }
    if let Some((_, dup)) = names
        .iter()
        .enumerate()
        .find(|(i, n)| names[..*i].contains(n))
    {
        return Err(value_error(format!("controller '{dup}': listed twice")));
    }
    let sc = &scenario.sc;
    let kinds = names
        .iter()
        .map(|n| {
            ControllerKind::from_name(n, sc.footholds_first).ok_or_else(|| {
                value_error(format!(
                    "controller '{n}': expected one of {}",
                    controllers()
                ))
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    let files = py.detach(|| -> Result<Files, String> {
        let mut walks = Vec::new();
        for kind in &kinds {
            walks.push(
                run_walk(&sc.setup, &sc.ground, kind, &mut |_: &StepLog| {})
                    .map_err(|e| e.to_string())?,
            );
        }
        walk_files(sc, &walks)
            .map(|(_, f)| f)
            .map_err(|e| e.to_string())
    });
    Ok(WalkResult {
        files: files.map_err(value_error)?,
    })
}

/// The open-loop plan of `scenario` (`stepwise plan`; the paper's Fig. 7–8
/// for Scenario.paper()). Releases the GIL while planning.
#[pyfunction]
pub fn plan(py: Python<'_>, scenario: &Scenario) -> PyResult<PlanResult> {
    let sc = &scenario.sc;
    let files = py.detach(|| -> Result<Files, String> {
        let ex = plan_experiment(sc).map_err(|e| e.to_string())?;
        plan_files(sc, &ex).map_err(|e| e.to_string())
    });
    Ok(PlanResult {
        files: files.map_err(value_error)?,
    })
}
