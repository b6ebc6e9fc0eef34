//! `bekker._native.Env`: a thin wrapper of the core's `Env` (the Gymnasium class in
//! `bekker/envs.py` wraps it).

use bekker_env_core::env::Env;
use bekker_env_core::state::EnvState;
use bekker_env_core::task::episode;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{InputError, exclusive, shared, to_py};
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
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let mut this = exclusive(slf)?;
        let this = &mut *this;
        let (env, obs) = (&mut this.inner, &mut this.obs);
        crate::detach(py, || env.reset(seed, obs))?.map_err(to_py)?;
        Ok((
            PyArray1::from_slice(py, &this.obs),
            info_dict(py, this.inner.info())?,
        ))
    }

    /// Steps with a float64 action of 3 elements; returns (obs, reward, terminated, truncated,
    /// info).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let mut this = exclusive(slf)?;
        let this = &mut *this;
        let mut a = [0.0; 3];
        copy_action(&action, &mut a)?;
        drop(action);
        let (env, obs) = (&mut this.inner, &mut this.obs);
        let (reward, terminated, truncated) =
            crate::detach(py, || env.step(&a, obs))?.map_err(to_py)?;
        Ok((
            PyArray1::from_slice(py, &this.obs),
            reward,
            terminated,
            truncated,
            info_dict(py, this.inner.info())?,
        ))
    }

    /// The observation components (name, unit, low, high, description).
    fn observation_spec<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyList>> {
        let this = shared(slf)?;
        spec_list(py, this.inner.observation_spec())
    }

    /// The action components.
    fn action_spec<'py>(slf: &Bound<'py, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let this = shared(slf)?;
        spec_list(py, this.inner.action_spec())
    }

    /// The scenario, as JSON.
    fn scenario_json(slf: &Bound<'_, Self>) -> PyResult<String> {
        let this = shared(slf)?;
        serde_json::to_string(this.inner.scenario()).map_err(|e| InputError::new_err(e.to_string()))
    }

    /// The current episode's scenario (randomised fields drawn), as JSON.
    fn episode_scenario_json(slf: &Bound<'_, Self>) -> PyResult<String> {
        let this = shared(slf)?;
        serde_json::to_string(this.inner.episode_scenario())
            .map_err(|e| InputError::new_err(e.to_string()))
    }

    /// Control step (substeps × physics_dt), s.
    #[getter]
    fn control_dt(slf: &Bound<'_, Self>) -> PyResult<f64> {
        let this = shared(slf)?;
        Ok(this.inner.scenario().control_dt_s())
    }

    /// The saved state (JSON text of the core's `EnvState`).
    fn get_state(slf: &Bound<'_, Self>, py: Python<'_>) -> PyResult<String> {
        let this = shared(slf)?;
        let env = &this.inner;
        crate::detach(py, || env.state().to_json())?.map_err(to_py)
    }

    /// Restores a saved state (JSON text); on error the env is unchanged.
    fn set_state(slf: &Bound<'_, Self>, py: Python<'_>, state_json: &str) -> PyResult<()> {
        let mut this = exclusive(slf)?;
        let this = &mut *this;
        let env = &mut this.inner;
        crate::detach(py, || {
            EnvState::from_json(state_json).and_then(|state| env.set_state(&state))
        })?
        .map_err(to_py)
    }

    /// Whether the env has been reset.
    #[getter]
    fn has_reset(slf: &Bound<'_, Self>) -> PyResult<bool> {
        let this = shared(slf)?;
        Ok(this.inner.has_reset())
    }

    /// An independent copy with the same state (a native clone: no serialisation).
    fn clone(slf: &Bound<'_, Self>) -> PyResult<Self> {
        let this = shared(slf)?;
        Ok(Self {
            inner: this.inner.clone(),
            obs: this.obs.clone(),
        })
    }

    /// The last observation (float32; zeros before the first reset).
    fn last_observation<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let this = shared(slf)?;
        Ok(PyArray1::from_slice(py, this.inner.last_observation()))
    }

    /// The most env steps an episode can last (the time limit over the control step; with a
    /// randomised time limit, its range's upper end).
    #[getter]
    fn max_episode_steps(slf: &Bound<'_, Self>) -> PyResult<u64> {
        let this = shared(slf)?;
        Ok(episode::max_episode_steps(this.inner.scenario()))
    }

    /// What the renderer draws (see `render_data` in the bindings).
    fn render_data<'py>(slf: &Bound<'py, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let this = shared(slf)?;
        render_data(py, &this.inner)
    }

    /// The ground surface heights (m) and soil indices at `n` evenly spaced x in [x0, x1]; the soil
    /// index is 2³² − 1 where a rigid obstacle (rock) is the surface.
    #[allow(clippy::type_complexity)]
    fn terrain_profile<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        x0: f64,
        x1: f64,
        n: usize,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<u32>>)> {
        let this = shared(slf)?;
        terrain_profile(py, &this.inner, x0, x1, n)
    }

    /// Terrain heights h(x), m, at the given x (for rendering).
    fn terrain_heights(slf: &Bound<'_, Self>, xs: Vec<f64>) -> PyResult<Vec<f64>> {
        let this = shared(slf)?;
        let terrain = this.inner.rover().terrain();
        Ok(xs.iter().map(|&x| terrain.height(x)).collect())
    }

    /// World positions of the front, middle and rear axles, m (for rendering).
    fn axle_positions(slf: &Bound<'_, Self>) -> PyResult<Vec<[f64; 2]>> {
        let this = shared(slf)?;
        Ok(this.inner.rover().axle_positions().to_vec())
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEnv>()?;
    Ok(())
}
