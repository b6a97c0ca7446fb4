//! How core errors become Python exceptions: the exception types the module defines and one
//! conversion per core error type. Messages are the core's, which name the argument or value at
//! fault; a Rust panic surfaces as `pyo3_runtime.PanicException`, never an abort.
//!
//! | core error | Python exception |
//! |---|---|
//! | `EnvError`, `TabletopError`, `StateError`, `EnvFailure`, a generation run's | `ValueError` |
//! | the bot's `BotError` | `nlgoals_rs.BotError` (a `RuntimeError`) with `kind` |
//! | `DataError` | `nlgoals_rs.DatasetError` (a `ValueError`) with `path` and `offset` |

use gridworld::babyai::bot::BotError as CoreBotError;
use gridworld::EnvError;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use rollout::DataError;
use std::fmt::Display;
use tabletop::TabletopError;

pyo3::create_exception!(
    nlgoals_rs,
    BotError,
    PyRuntimeError,
    "The BabyAI bot cannot go on: `kind` names the failure (Minigrid's bot crashes or hangs there)."
);

pyo3::create_exception!(
    nlgoals_rs,
    DatasetError,
    PyValueError,
    "A dataset file is missing, incomplete or damaged: `path` names the file, `offset` the byte (or None)."
);

/// A ValueError with the error's message: a bad argument or state (`EnvError`, `TabletopError`,
/// `StateError`, a rollout run's error).
pub fn value_err(e: impl Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A ValueError for an env error.
pub fn env_err(e: EnvError) -> PyErr {
    value_err(e)
}

/// A ValueError for a tabletop error.
pub fn tabletop_err(e: TabletopError) -> PyErr {
    value_err(e)
}

/// A `BotError` exception carrying `kind`.
pub fn bot_err(py: Python<'_>, e: &CoreBotError) -> PyErr {
    let err = BotError::new_err(e.to_string());
    if let Err(set) = err.value(py).setattr("kind", e.kind()) {
        return set;
    }
    err
}

/// A `DatasetError` carrying `path` and `offset`.
pub fn data_err(py: Python<'_>, e: &DataError) -> PyErr {
    let err = DatasetError::new_err(e.to_string());
    let v = err.value(py);
    if let Err(set) =
        v.setattr("path", e.path.display().to_string()).and_then(|_| v.setattr("offset", e.offset))
    {
        return set;
    }
    err
}

/// `dtype` and `shape` of an array-like, or its type name, for error messages.
pub fn describe_array(obj: &Bound<'_, PyAny>) -> String {
    match (obj.getattr("dtype"), obj.getattr("shape")) {
        (Ok(d), Ok(s)) => format!("dtype {d} shape {s}"),
        _ => obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "an unknown object".into()),
    }
}

/// Panics inside Rust; exists so the tests can check that a panic becomes a Python exception.
#[pyfunction]
pub fn _panic_for_tests() {
    panic!("deliberate panic from nlgoals_rs._native._panic_for_tests");
}
