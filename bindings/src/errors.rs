//! The one mapping from the core's error to Python exceptions.
//!
//! The exception classes are defined in Python (`bekker/errors.py`) so that each can subclass both
//! `bekker.BekkerError` and the builtin a user would catch (`ValueError`, `RuntimeError`).

use bekker_env_core::CoreError;
use pyo3::PyErr;

pyo3::import_exception!(bekker.errors, ConfigError);
pyo3::import_exception!(bekker.errors, InputError);
pyo3::import_exception!(bekker.errors, NoSolutionError);
pyo3::import_exception!(bekker.errors, ConvergenceError);
pyo3::import_exception!(bekker.errors, SimulationError);
pyo3::import_exception!(bekker.errors, BekkerError);

/// Maps a core error onto its exception class, by the kind of the innermost error (a batch
/// element's error keeps its index in the message). A function rather than `From<CoreError> for
/// PyErr`, which the orphan rule forbids here.
pub(crate) fn to_py(err: CoreError) -> PyErr {
    let message = err.to_string();
    match err.innermost() {
        CoreError::InvalidConfig { .. } | CoreError::ConfigParse(_) => {
            ConfigError::new_err(message)
        }
        CoreError::InvalidInput { .. } => InputError::new_err(message),
        CoreError::LoadExceedsCapacity { .. } => NoSolutionError::new_err(message),
        CoreError::NoConvergence { .. } => ConvergenceError::new_err(message),
        CoreError::Diverged { .. } => SimulationError::new_err(message),
        _ => BekkerError::new_err(message),
    }
}
