//! The scenario config's JSON Schema (`bekker-env-core`'s `schema` module) for Python.

use pyo3::prelude::*;

/// The scenario config's JSON Schema, as pretty-printed JSON text.
#[pyfunction]
fn config_schema() -> String {
    // A `serde_json::Value` always serialises; the fallback only keeps a panic out of Python.
    serde_json::to_string_pretty(&bekker_env_core::schema::scenario_schema())
        .unwrap_or_else(|_| "{}".to_string())
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(config_schema, m)?)?;
    Ok(())
}
