//! `Sweep` and `sweep`: the batch runner of `stepwise sweep` (base scenarios
//! × variations × controllers, or push-limit searches), with the rows,
//! columns and files the command line writes (made by the library's
//! `sweep::outputs`, so `sweep.csv` is the CLI's to the byte).

use crate::errors::value_error;
use crate::scenario::{file, files_dict, table, write_files};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyList};
use rayon::prelude::*;
use std::path::PathBuf;
use stepwise::sweep::{EpisodeResult, Manifest, SweepPlan, outputs, run_episode};

/// Named files, in the order `stepwise sweep` writes them.
type Files = Vec<(String, Vec<u8>)>;

/// Most episodes run at once (`stepwise sweep --jobs`).
const MAX_JOBS: usize = 1024;

/// A sweep spec (docs/sweep.md): its base scenarios, variations, controllers
/// and optional [push_limit] search, checked as `stepwise sweep` checks it
/// (every key, value type and size before any episode runs). Build it with
/// Sweep.from_toml(path) or Sweep.from_str(text); errors raise StepwiseError
/// naming the file, line and key.
#[pyclass(module = "stepwise", frozen)]
pub struct Sweep {
    plan: SweepPlan,
}

#[pymethods]
impl Sweep {
    /// Read a spec file; its scenario paths resolve against its folder.
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> PyResult<Sweep> {
        py.detach(|| SweepPlan::load(&path))
            .map(|plan| Sweep { plan })
            .map_err(value_error)
    }

    /// A spec from TOML text; `name` names it in errors, scenario paths
    /// resolve against `base_dir`.
    #[staticmethod]
    #[pyo3(signature = (text, name="<string>", base_dir=PathBuf::from(".")))]
    fn from_str(py: Python<'_>, text: &str, name: &str, base_dir: PathBuf) -> PyResult<Sweep> {
        py.detach(|| SweepPlan::from_str(text, name, &base_dir))
            .map(|plan| Sweep { plan })
            .map_err(value_error)
    }

    /// The spec's name.
    #[getter]
    fn name(&self) -> &str {
        &self.plan.spec.name
    }
    /// Number of episodes (rows).
    #[getter]
    fn episodes(&self) -> usize {
        self.plan.episodes.len()
    }
    /// The controllers, in the order of the rows.
    #[getter]
    fn controllers(&self) -> Vec<String> {
        self.plan.spec.controllers.clone()
    }
    /// The varied keys (the CSV's parameter columns).
    #[getter]
    fn keys(&self) -> Vec<String> {
        self.plan.keys.clone()
    }
    /// Whether the spec searches push limits ([push_limit]).
    #[getter]
    fn push_limit(&self) -> bool {
        self.plan.spec.push_limit.is_some()
    }
    fn __repr__(&self) -> String {
        format!(
            "Sweep(name={:?}, episodes={}, controllers={:?}, push_limit={})",
            self.plan.spec.name,
            self.plan.episodes.len(),
            self.plan.spec.controllers,
            self.plan.spec.push_limit.is_some()
        )
    }
}

/// The rows of a sweep: rows (list of dicts, one per episode in index
/// order, the columns of sweep.csv with ints, floats, bools, None for an
/// empty cell and str otherwise), columns (dict of numpy arrays of the
/// same), summary (summary.md as text), csv (the bytes of sweep.csv),
/// files (name → bytes) and write(dir).
#[pyclass(module = "stepwise", frozen)]
pub struct SweepResult {
    files: Files,
}

/// One CSV cell as a Python value: int, float, bool, None (empty) or str.
fn cell<'py>(py: Python<'py>, c: &str) -> PyResult<Bound<'py, PyAny>> {
    Ok(if c.is_empty() {
        py.None().into_bound(py)
    } else if let Ok(i) = c.parse::<i64>() {
        i.into_pyobject(py)?.into_any()
    } else if let Ok(f) = c.parse::<f64>() {
        f.into_pyobject(py)?.into_any()
    } else if c == "true" || c == "false" {
        PyBool::new(py, c == "true").to_owned().into_any()
    } else {
        c.into_pyobject(py)?.into_any()
    })
}

#[pymethods]
impl SweepResult {
    #[getter]
    fn rows<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let mut reader = csv::Reader::from_reader(file(&self.files, "sweep.csv"));
        let header: Vec<String> = reader
            .headers()
            .map_err(value_error)?
            .iter()
            .map(String::from)
            .collect();
        let rows = PyList::empty(py);
        for record in reader.records() {
            let record = record.map_err(value_error)?;
            let d = PyDict::new(py);
            for (name, c) in header.iter().zip(record.iter()) {
                d.set_item(name, cell(py, c)?)?;
            }
            rows.append(d)?;
        }
        Ok(rows)
    }
    #[getter]
    fn columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table(py, file(&self.files, "sweep.csv"))
    }
    #[getter]
    fn summary(&self) -> String {
        String::from_utf8_lossy(file(&self.files, "summary.md")).into_owned()
    }
    #[getter]
    fn csv<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, file(&self.files, "sweep.csv"))
    }
    /// The files of `stepwise sweep` but its episodes/ folder, name → bytes
    /// (timings.csv holds wall times).
    #[getter]
    fn files<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        files_dict(py, &self.files)
    }
    /// Write the files into `dir` (created if missing), each atomically.
    fn write(&self, dir: PathBuf) -> PyResult<()> {
        write_files(&self.files, &dir)
    }
}

/// Run every episode of `spec` (a Sweep, or the path of a spec file; TOML
/// text through Sweep.from_str) on `jobs` threads (default one per core):
/// the rows of `stepwise sweep`, the same for any `jobs`. A spec with
/// [push_limit] bisects each episode's push magnitude (columns direction,
/// push_limit_N_s, reached_max, walks). Releases the GIL while running.
#[pyfunction]
#[pyo3(signature = (spec, jobs=None))]
pub fn sweep(
    py: Python<'_>,
    spec: &Bound<'_, PyAny>,
    jobs: Option<usize>,
) -> PyResult<SweepResult> {
    let jobs = match jobs {
        Some(j) if j == 0 || j > MAX_JOBS => {
            return Err(value_error(format!(
                "jobs = {j}: must be in 1..={MAX_JOBS}"
            )));
        }
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let loaded;
    let spec: PyRef<'_, Sweep> = if let Ok(s) = spec.extract::<PyRef<'_, Sweep>>() {
        s
    } else if let Ok(path) = spec.extract::<PathBuf>() {
        loaded = Bound::new(py, Sweep::from_toml(py, path)?)?;
        loaded.borrow()
    } else {
        return Err(value_error(
            "spec: expected a Sweep or the path of a spec file (TOML text: Sweep.from_str(text))",
        ));
    };
    let plan = &spec.plan;
    let manifest = Manifest::of(plan);
    let files = py.detach(|| -> Result<Files, String> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .build()
            .map_err(|e| e.to_string())?;
        // Episode i is a pure function of (plan, i): the rows, collected in
        // index order, do not depend on the number of threads.
        let rows: Vec<EpisodeResult> = pool.install(|| {
            (0..plan.episodes.len())
                .into_par_iter()
                .map(|i| run_episode(plan, i))
                .collect()
        });
        let o = outputs(&manifest, &rows)?;
        let mut files: Files = vec![
            ("sweep.csv".into(), o.csv),
            ("timings.csv".into(), o.timings),
            ("summary.md".into(), o.summary.into_bytes()),
        ];
        files.extend(o.figures);
        files.push(("report.html".into(), o.html.into_bytes()));
        let json = serde_json::to_vec_pretty(&manifest).map_err(|e| e.to_string())?;
        files.push(("sweep.json".into(), json));
        Ok(files)
    });
    Ok(SweepResult {
        files: files.map_err(value_error)?,
    })
}
