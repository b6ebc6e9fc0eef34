//! Scenario helpers for Python: built-in scenarios resolved to JSON, validation, the live fields,
//! and the base controller a `residual` scenario's env steps over.

use bekker_baselines::ControllerConfig;
use bekker_env_core::control::Controller;
use bekker_env_core::scenario::{ActionMode, BUILTIN_SCENARIOS, ScenarioConfig};
use pyo3::prelude::*;

use crate::errors::{ConfigError, InputError, to_py};

/// The resolved JSON of a built-in scenario with JSON overrides merged in.
#[pyfunction]
#[pyo3(signature = (name, overrides_json = "{}"))]
fn scenario_json(name: &str, overrides_json: &str) -> PyResult<String> {
    let sc = ScenarioConfig::builtin(name)
        .and_then(|s| s.with_overrides(overrides_json))
        .map_err(to_py)?;
    serde_json::to_string(&sc).map_err(|e| InputError::new_err(e.to_string()))
}

/// A scenario JSON document, parsed and validated, returned in its resolved form.
#[pyfunction]
fn validate_scenario_json(text: &str) -> PyResult<String> {
    let sc = ScenarioConfig::from_json(text).map_err(to_py)?;
    serde_json::to_string(&sc).map_err(|e| InputError::new_err(e.to_string()))
}

/// The names of the built-in scenarios.
#[pyfunction]
fn builtin_scenarios() -> Vec<&'static str> {
    BUILTIN_SCENARIOS.to_vec()
}

/// The scenario fields that may change on a live env (the core's `live::LIVE_FIELDS`).
#[pyfunction]
fn live_fields() -> Vec<&'static str> {
    bekker_env_core::live::LIVE_FIELDS.to_vec()
}

pub(crate) fn parse_scenario(scenario_json: &str) -> PyResult<ScenarioConfig> {
    ScenarioConfig::from_json(scenario_json).map_err(to_py)
}

/// The base controller of a `residual` scenario: `base_controller_json` (a controller config or
/// name) or the default SMC; `None` for `torque` mode, where giving one is an error.
pub(crate) fn base_controller(
    scenario: &ScenarioConfig,
    base_controller_json: Option<&str>,
) -> PyResult<Option<Box<dyn Controller>>> {
    match (scenario.control.action_mode, base_controller_json) {
        (ActionMode::Torque, None) => Ok(None),
        (ActionMode::Torque, Some(_)) => Err(ConfigError::new_err(
            "invalid config field `base_controller`: only a \"residual\" scenario \
             (control.action_mode) has a base controller",
        )),
        (ActionMode::Residual, spec) => {
            let config = ControllerConfig::resolve(spec.unwrap_or("smc")).map_err(to_py)?;
            config.build().map(Some).map_err(to_py)
        }
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(validate_scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(live_fields, m)?)?;
    Ok(())
}
