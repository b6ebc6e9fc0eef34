//! The one mapping from the core's error to Python exceptions.
//!
//! The exception classes are defined in Python (`bekker/errors.py`) so that each can subclass both
//! `bekker.BekkerError` and the builtin a user would catch (`ValueError`, `RuntimeError`).

use bekker_env_core::CoreError;
use pyo3::prelude::*;
use pyo3::{PyClass, PyErr};

pyo3::import_exception!(bekker.errors, ConfigError);
pyo3::import_exception!(bekker.errors, InputError);
pyo3::import_exception!(bekker.errors, NoSolutionError);
pyo3::import_exception!(bekker.errors, ConvergenceError);
pyo3::import_exception!(bekker.errors, SimulationError);
pyo3::import_exception!(bekker.errors, BekkerError);
pyo3::import_exception!(bekker.errors, EnvBusyError);

/// What a second thread's call on an env that another thread's call holds is told (the long calls
/// release the GIL, so two threads can reach one env at once).
const BUSY: &str = "the env is busy: another thread's call on it (a step, reset, saved state, …) \
                    is running; an env serves one call at a time. Give each thread its own env \
                    (env.clone() copies one), or serialise the calls with a lock";

/// The env `slf` for a call that changes it: an [`EnvBusyError`] if another call holds it (pyo3's
/// own borrow error would be a bare `RuntimeError('Already borrowed')`).
pub(crate) fn exclusive<'py, T: PyClass<Frozen = pyo3::pyclass::boolean_struct::False>>(
    slf: &Bound<'py, T>,
) -> PyResult<PyRefMut<'py, T>> {
    slf.try_borrow_mut()
        .map_err(|_| EnvBusyError::new_err(BUSY))
}

/// The env `slf` for a call that reads it: an [`EnvBusyError`] if a call that changes it holds it.
pub(crate) fn shared<'py, T: PyClass>(slf: &Bound<'py, T>) -> PyResult<PyRef<'py, T>> {
    slf.try_borrow().map_err(|_| EnvBusyError::new_err(BUSY))
}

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
