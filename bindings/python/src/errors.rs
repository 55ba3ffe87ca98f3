//! Every error that crosses into Python, translated in one place.
//!
//! The library's typed errors become `stepwise.StepwiseError` (a
//! `ValueError`) carrying the message the command line prints for the same
//! input; a file that cannot be written becomes `OSError`. Falls are
//! outcomes (`StepResult.outcome`, the walk's summary), never exceptions.

use pyo3::PyErr;
use pyo3::exceptions::{PyOSError, PyValueError};

pyo3::create_exception!(
    stepwise,
    StepwiseError,
    PyValueError,
    "Bad input to stepwise: a parameter, array, control or scenario key that cannot be used.\n\n\
     The message is the one the `stepwise` command line prints for the same input and names the\n\
     field and its value, e.g. `control i2 = 9 is outside its bounds [0, 0.5]` or\n\
     `<string> line 3: walk.steps: ...`."
);

/// A library error (or any message the CLI would print) as `StepwiseError`.
pub fn value_error(e: impl std::fmt::Display) -> PyErr {
    StepwiseError::new_err(e.to_string())
}

/// A file-system error naming the path, as `OSError`.
pub fn os_error(path: &std::path::Path, e: impl std::fmt::Display) -> PyErr {
    PyOSError::new_err(format!("{}: {e}", path.display()))
}
