//! `bekker._native.Policy`, `rollout` and `evaluate`: the baselines crate's controllers as
//! policies on the native envs, and closed-loop episodes (the Python face is
//! `bekker/baselines.py`).

use bekker_baselines::ControllerConfig;
use bekker_baselines::policy::Policy;
use bekker_baselines::rollout::{
    EpisodeMetrics, Record, evaluate_cancellable, rollout_cancellable,
};
use std::borrow::Cow;

use numpy::ndarray::Dimension;
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray, PyReadonlyArray1, PyReadonlyArray2,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::env::PyEnv;
use crate::errors::{InputError, shared, to_py};
use crate::scenario::parse_scenario;
use crate::vec_env::PyVecEnv;

/// The array's elements in row-major order: borrowed in place when it is contiguous (the Python
/// side makes it so, so no call copies), else copied.
fn in_order<'a, D: Dimension>(array: &'a PyReadonlyArray<'_, f32, D>) -> Cow<'a, [f32]> {
    match array.as_slice() {
        Ok(slice) => Cow::Borrowed(slice),
        Err(_) => Cow::Owned(array.as_array().iter().copied().collect()),
    }
}

fn resolve(controller_json: &str) -> PyResult<ControllerConfig> {
    ControllerConfig::resolve(controller_json).map_err(to_py)
}

/// A controller config (a name or JSON) resolved to its full JSON, every default filled in.
#[pyfunction]
fn controller_json(spec: &str) -> PyResult<String> {
    let config = resolve(spec)?;
    config.build().map_err(to_py)?; // validates
    Ok(config.to_json())
}

/// The controllers' names.
#[pyfunction]
fn controller_names() -> Vec<&'static str> {
    ControllerConfig::NAMES.to_vec()
}

/// A controller acting as a policy: one state per sub-env, reset with each episode.
#[pyclass(module = "bekker._native", name = "Policy")]
pub struct PyPolicy {
    inner: Policy,
    config: ControllerConfig,
    actions: Vec<f64>,
}

#[pymethods]
impl PyPolicy {
    #[new]
    fn new(controller_json: &str) -> PyResult<Self> {
        let config = resolve(controller_json)?;
        let inner = Policy::new(config.build().map_err(to_py)?);
        Ok(Self {
            inner,
            config,
            actions: Vec::new(),
        })
    }

    /// The resolved controller config, as JSON.
    fn config_json(&self) -> String {
        self.config.to_json()
    }

    /// Forgets every sub-env's state.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// Undoes the last call in every sub-env's controller (after a failed env step).
    fn undo(&mut self) {
        self.inner.undo();
    }

    /// The action (3,) float64 for `env` given its observation (float32).
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        env: &Bound<'py, PyEnv>,
        observation: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let env = shared(env)?;
        let action = self
            .inner
            .act(&env.inner, &in_order(&observation))
            .map_err(to_py)?;
        Ok(PyArray1::from_slice(py, &action))
    }

    /// Actions (N, 3) float64 for every sub-env of `env` given the observations (N, D) float32.
    fn act_batch<'py>(
        &mut self,
        py: Python<'py>,
        env: &Bound<'py, PyVecEnv>,
        observations: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let env = shared(env)?;
        let view = observations.as_array();
        let n = env.inner.num_envs();
        let d = env.inner.observation_spec().len();
        if view.shape() != [n, d] {
            return Err(InputError::new_err(format!(
                "invalid argument `observations`: shape {:?}, expected ({n}, {d})",
                view.shape()
            )));
        }
        self.actions.resize(n * 3, 0.0);
        self.inner
            .act_batch(&env.inner, &in_order(&observations), &mut self.actions)
            .map_err(to_py)?;
        PyArray1::from_slice(py, &self.actions).reshape([n, 3])
    }
}

fn metrics_dict<'py>(py: Python<'py>, m: &EpisodeMetrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("seed", m.seed)?;
    d.set_item("end_reason", m.end_reason.name())?;
    d.set_item("duration_s", m.duration_s)?;
    d.set_item("distance_m", m.distance_m)?;
    d.set_item("furthest_m", m.furthest_m)?;
    d.set_item("energy_j", m.energy_j)?;
    d.set_item("energy_per_m", m.energy_per_m)?;
    d.set_item("time_to_goal_s", m.time_to_goal_s)?;
    d.set_item("episode_return", m.episode_return)?;
    d.set_item("mean_slip", m.mean_slip.to_vec())?;
    d.set_item("peak_slip", m.peak_slip.to_vec())?;
    d.set_item("final_slip", m.final_slip.to_vec())?;
    d.set_item("mean_abs_slip_deviation", m.mean_abs_slip_deviation)?;
    d.set_item("slip_excess", m.slip_excess)?;
    d.set_item("mean_needed_slip", m.mean_needed_slip)?;
    d.set_item("mean_max_torque_per_load_m", m.mean_max_torque_per_load_m)?;
    Ok(d)
}

/// One closed-loop episode of a controller on a scenario (JSON) from `seed`: (time series as a
/// dict of arrays, one row per control step with the reset's first; metrics dict).
#[pyfunction]
fn rollout<'py>(
    py: Python<'py>,
    scenario_json: &str,
    controller_json: &str,
    seed: u64,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let scenario = parse_scenario(scenario_json)?;
    let config = resolve(controller_json)?;
    let (trace, metrics) = crate::detach_interruptible(py, |cancel| {
        rollout_cancellable(&scenario, &config, seed, cancel)
    })?;
    let d = PyDict::new(py);
    let n = trace.len();
    let col = |f: fn(&Record) -> f64| PyArray1::from_iter(py, trace.iter().map(f));
    let triple = |f: fn(&Record) -> [f64; 3]| -> PyResult<Bound<'py, PyArray2<f64>>> {
        PyArray1::from_iter(py, trace.iter().flat_map(f)).reshape([n, 3])
    };
    d.set_item("time_s", col(|r| r.time_s))?;
    d.set_item("distance_m", col(|r| r.distance_m))?;
    d.set_item("speed_m_s", col(|r| r.speed_m_s))?;
    d.set_item("energy_j", col(|r| r.energy_j))?;
    d.set_item("slip", triple(|r| r.slip)?)?;
    d.set_item("torque_nm", triple(|r| r.torque_nm)?)?;
    d.set_item("normal_load_n", triple(|r| r.normal_load_n)?)?;
    d.set_item("spin_rate_rad_s", triple(|r| r.spin_rate_rad_s)?)?;
    d.set_item("sinkage_m", triple(|r| r.sinkage_m)?)?;
    Ok((d, metrics_dict(py, &metrics)?))
}

/// One episode per seed, in parallel on `num_threads` threads (0: one per core), GIL released;
/// a list of metrics dicts in seed order (independent of the thread count).
#[pyfunction]
#[pyo3(signature = (scenario_json, controller_json, seeds, num_threads = 0))]
fn evaluate<'py>(
    py: Python<'py>,
    scenario_json: &str,
    controller_json: &str,
    seeds: Vec<u64>,
    num_threads: usize,
) -> PyResult<Bound<'py, PyList>> {
    let scenario = parse_scenario(scenario_json)?;
    let config = resolve(controller_json)?;
    if num_threads > 1024 {
        return Err(InputError::new_err(format!(
            "invalid argument `num_threads`: {num_threads} is out of range [0, 1024]"
        )));
    }
    let all = crate::detach_interruptible(py, |cancel| {
        evaluate_cancellable(&scenario, &config, &seeds, num_threads, cancel)
    })?;
    let list = PyList::empty(py);
    for m in &all {
        list.append(metrics_dict(py, m)?)?;
    }
    Ok(list)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPolicy>()?;
    m.add_function(wrap_pyfunction!(controller_json, m)?)?;
    m.add_function(wrap_pyfunction!(controller_names, m)?)?;
    m.add_function(wrap_pyfunction!(rollout, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    Ok(())
}
