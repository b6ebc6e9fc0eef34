//! `bekker._native.Env`: a thin wrapper of the core's `Env` (the Gymnasium class in
//! `bekker/envs.py` wraps it).

use bekker_env_core::env::Env;
use bekker_env_core::state::EnvState;
use bekker_env_core::task::episode;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{InputError, to_py};
use crate::info::info_dict;
use crate::render::{render_data, terrain_profile};
use crate::scenario::{base_controller, parse_scenario};
use crate::spaces::spec_list;

fn copy_action(action: &PyReadonlyArray1<'_, f64>, out: &mut [f64; 3]) -> PyResult<()> {
    let view = action.as_array();
    if view.len() != 3 {
        return Err(InputError::new_err(format!(
            "invalid argument `action`: has {} elements, expected 3 (one per wheel)",
            view.len()
        )));
    }
    for (o, a) in out.iter_mut().zip(view.iter()) {
        *o = *a;
    }
    Ok(())
}

/// One environment of a scenario (JSON).
#[pyclass(module = "bekker._native", name = "Env")]
pub struct PyEnv {
    pub(crate) inner: Env,
    obs: Vec<f32>,
}

#[pymethods]
impl PyEnv {
    #[new]
    #[pyo3(signature = (scenario_json, base_controller_json = None))]
    fn new(scenario_json: &str, base_controller_json: Option<&str>) -> PyResult<Self> {
        let scenario = parse_scenario(scenario_json)?;
        let inner = match base_controller(&scenario, base_controller_json)? {
            Some(base) => Env::with_base_controller(scenario, base),
            None => Env::new(scenario),
        }
        .map_err(to_py)?;
        let obs = vec![0.0; inner.observation_spec().len()];
        Ok(Self { inner, obs })
    }

    /// Resets; returns (observation float32 array, info dict).
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let (env, obs) = (&mut self.inner, &mut self.obs);
        crate::detach(py, || env.reset(seed, obs))?.map_err(to_py)?;
        Ok((
            PyArray1::from_slice(py, &self.obs),
            info_dict(py, self.inner.info())?,
        ))
    }

    /// Steps with a float64 action of 3 elements; returns (obs, reward, terminated, truncated,
    /// info).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let mut a = [0.0; 3];
        copy_action(&action, &mut a)?;
        drop(action);
        let (env, obs) = (&mut self.inner, &mut self.obs);
        let (reward, terminated, truncated) =
            crate::detach(py, || env.step(&a, obs))?.map_err(to_py)?;
        Ok((
            PyArray1::from_slice(py, &self.obs),
            reward,
            terminated,
            truncated,
            info_dict(py, self.inner.info())?,
        ))
    }

    /// The observation components (name, unit, low, high, description).
    fn observation_spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        spec_list(py, self.inner.observation_spec())
    }

    /// The action components.
    fn action_spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        spec_list(py, self.inner.action_spec())
    }

    /// The scenario, as JSON.
    fn scenario_json(&self) -> PyResult<String> {
        serde_json::to_string(self.inner.scenario()).map_err(|e| InputError::new_err(e.to_string()))
    }

    /// The current episode's scenario (randomised fields drawn), as JSON.
    fn episode_scenario_json(&self) -> PyResult<String> {
        serde_json::to_string(self.inner.episode_scenario())
            .map_err(|e| InputError::new_err(e.to_string()))
    }

    /// Control step (substeps × physics_dt), s.
    #[getter]
    fn control_dt(&self) -> f64 {
        self.inner.scenario().control_dt_s()
    }

    /// The saved state (JSON text of the core's `EnvState`).
    fn get_state(&self, py: Python<'_>) -> PyResult<String> {
        let env = &self.inner;
        crate::detach(py, || env.state().to_json())?.map_err(to_py)
    }

    /// Restores a saved state (JSON text); on error the env is unchanged.
    fn set_state(&mut self, py: Python<'_>, state_json: &str) -> PyResult<()> {
        let env = &mut self.inner;
        crate::detach(py, || {
            EnvState::from_json(state_json).and_then(|state| env.set_state(&state))
        })?
        .map_err(to_py)
    }

    /// Whether the env has been reset.
    #[getter]
    fn has_reset(&self) -> bool {
        self.inner.has_reset()
    }

    /// An independent copy with the same state (a native clone: no serialisation).
    fn clone(&self) -> Self {
        Self {
            inner: self.inner.clone(),
            obs: self.obs.clone(),
        }
    }

    /// The last observation (float32; zeros before the first reset).
    fn last_observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, self.inner.last_observation())
    }

    /// The most env steps an episode can last (the time limit over the control step; with a
    /// randomised time limit, its range's upper end).
    #[getter]
    fn max_episode_steps(&self) -> u64 {
        episode::max_episode_steps(self.inner.scenario())
    }

    /// What the renderer draws (see `render_data` in the bindings).
    fn render_data<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        render_data(py, &self.inner)
    }

    /// The terrain's heights (m) and soil indices at `n` evenly spaced x in [x0, x1].
    #[allow(clippy::type_complexity)]
    fn terrain_profile<'py>(
        &self,
        py: Python<'py>,
        x0: f64,
        x1: f64,
        n: usize,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<u32>>)> {
        terrain_profile(py, &self.inner, x0, x1, n)
    }

    /// Terrain heights h(x), m, at the given x (for rendering).
    fn terrain_heights(&self, xs: Vec<f64>) -> Vec<f64> {
        let terrain = self.inner.rover().terrain();
        xs.iter().map(|&x| terrain.height(x)).collect()
    }

    /// World positions of the front, middle and rear axles, m (for rendering).
    fn axle_positions(&self) -> Vec<[f64; 2]> {
        self.inner.rover().axle_positions().to_vec()
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEnv>()?;
    Ok(())
}
