//! `bekker._native.VecEnv`: a thin wrapper of the core's `VecEnv` (the Gymnasium vector env class
//! in `bekker/envs.py` wraps it): synchronous and asynchronous steps, resets with masks, saved
//! states, live attributes.

use bekker_env_core::CoreError;
use bekker_env_core::env::StepInfo;
use bekker_env_core::state::EnvState;
use bekker_env_core::task::episode;
use bekker_env_core::vec_env::{AutoresetMode, VecEnv, VecEnvState};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{ConfigError, InputError, to_py};
use crate::info::infos_of;
use crate::render::{render_data, terrain_profile};
use crate::scenario::{base_controller, parse_scenario};
use crate::spaces::spec_list;

fn parse_mode(mode: &str) -> PyResult<AutoresetMode> {
    match mode {
        "next-step" | "NextStep" | "next_step" => Ok(AutoresetMode::NextStep),
        "same-step" | "SameStep" | "same_step" => Ok(AutoresetMode::SameStep),
        "disabled" | "Disabled" => Ok(AutoresetMode::Disabled),
        other => Err(InputError::new_err(format!(
            "invalid argument `autoreset_mode`: {other:?}; expected next-step, same-step or disabled"
        ))),
    }
}

/// N sub-envs stepped in parallel in Rust.
#[pyclass(module = "bekker._native", name = "VecEnv")]
pub struct PyVecEnv {
    pub(crate) inner: VecEnv,
    actions: Vec<f64>,
    mask: Vec<bool>,
    /// The ids of a send (kept allocated).
    send_ids: Vec<usize>,
}

impl PyVecEnv {
    /// Resets (see `reset` and `reset_seeds`). A reset expected to last beyond ≈ 0.25 s (a
    /// randomised scenario rebuilds a terrain per sub-env, ≈ 4 ms each) runs interruptibly: Ctrl-C
    /// cancels it, putting every sub-env back, and raises `KeyboardInterrupt`.
    fn reset_any(
        &mut self,
        py: Python<'_>,
        seed: Option<u64>,
        seeds: Option<&[u64]>,
        use_mask: bool,
    ) -> PyResult<()> {
        let n = self.inner.num_envs();
        let randomised = self.inner.scenario().randomization.is_active();
        let long = if randomised { n >= 64 } else { n >= 8192 };
        let (env, mask) = (&mut self.inner, &self.mask);
        let mask = use_mask.then_some(mask.as_slice());
        if long {
            crate::detach_interruptible(py, |cancel| {
                env.reset_cancellable(seed, seeds, mask, cancel)
            })
        } else {
            crate::detach(py, || match seeds {
                Some(all) => env.reset_seeds(all, mask),
                None => env.reset(seed, mask),
            })?
            .map_err(to_py)
        }
    }

    /// Infos of the sub-envs `ids` (row k: sub-env ids[k]) as a dict of arrays, as `infos`.
    fn infos_for<'py>(&self, py: Python<'py>, ids: &[usize]) -> PyResult<Bound<'py, PyDict>> {
        let rows: Vec<StepInfo> = ids
            .iter()
            .filter_map(|&i| self.inner.info(i).copied())
            .collect();
        let d = infos_of(py, &rows)?;
        let failed: Vec<bool> = ids.iter().map(|&i| self.inner.error(i).is_some()).collect();
        if failed.iter().any(|&f| f) {
            let messages = PyList::new(
                py,
                ids.iter()
                    .map(|&i| self.inner.error(i).map_or(String::new(), |e| e.to_string())),
            )?;
            let np = py.import("numpy")?;
            d.set_item("error", np.call_method1("array", (messages,))?)?;
            d.set_item("_error", PyArray1::from_slice(py, &failed))?;
        }
        if ids.iter().any(|&i| self.inner.has_final(i)) {
            let obs_dim = self.inner.observation_spec().len();
            let final_obs = PyList::empty(py);
            let mask: Vec<bool> = ids.iter().map(|&i| self.inner.has_final(i)).collect();
            let final_rows: Vec<StepInfo> = ids
                .iter()
                .filter_map(|&i| self.inner.final_info(i).copied())
                .collect();
            let all = self.inner.final_observations();
            for (has, &i) in mask.iter().zip(ids) {
                if *has {
                    let row = &all[i * obs_dim..(i + 1) * obs_dim];
                    final_obs.append(PyArray1::from_slice(py, row))?;
                } else {
                    final_obs.append(py.None())?;
                }
            }
            d.set_item("final_obs", final_obs)?;
            d.set_item("_final_obs", PyArray1::from_slice(py, &mask))?;
            let fi = infos_of(py, &final_rows)?;
            // Mask every final-info key to the sub-envs that have one.
            let keys: Vec<String> = fi.keys().extract()?;
            for k in keys {
                if !k.starts_with('_') {
                    fi.set_item(format!("_{k}"), PyArray1::from_slice(py, &mask))?;
                }
            }
            d.set_item("final_info", fi)?;
            d.set_item("_final_info", PyArray1::from_slice(py, &mask))?;
        }
        Ok(d)
    }

    /// Copies a reset mask into the kept buffer; whether one was given.
    fn copy_mask(&mut self, mask: Option<PyReadonlyArray1<'_, bool>>) -> PyResult<bool> {
        Ok(match mask {
            Some(m) => {
                let view = m.as_array();
                if view.len() != self.mask.len() {
                    return Err(InputError::new_err(format!(
                        "invalid argument `mask`: has {} elements, expected num_envs = {}",
                        view.len(),
                        self.mask.len()
                    )));
                }
                for (o, v) in self.mask.iter_mut().zip(view.iter()) {
                    *o = *v;
                }
                true
            }
            None => false,
        })
    }
}

#[pymethods]
impl PyVecEnv {
    #[new]
    #[pyo3(signature = (
        scenario_json, num_envs, num_threads = 0, autoreset_mode = "next-step",
        base_controller_json = None
    ))]
    fn new(
        py: Python<'_>,
        scenario_json: &str,
        num_envs: usize,
        num_threads: usize,
        autoreset_mode: &str,
        base_controller_json: Option<&str>,
    ) -> PyResult<Self> {
        let scenario = parse_scenario(scenario_json)?;
        let mode = parse_mode(autoreset_mode)?;
        let base = base_controller(&scenario, base_controller_json)?;
        let inner = crate::detach(py, || match base {
            Some(b) => VecEnv::with_base_controller(scenario, num_envs, num_threads, mode, &*b),
            None => VecEnv::new(scenario, num_envs, num_threads, mode),
        })?
        .map_err(to_py)?;
        Ok(Self {
            actions: vec![0.0; num_envs * 3],
            mask: vec![true; num_envs],
            send_ids: Vec::with_capacity(num_envs),
            inner,
        })
    }

    /// Number of sub-envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }

    /// Threads of the pool.
    #[getter]
    fn num_threads(&self) -> usize {
        self.inner.num_threads()
    }

    /// Resets the sub-envs in `mask` (all when None), sub-env i seeded seed + i; returns the
    /// observations (N × D float32).
    #[pyo3(signature = (seed = None, mask = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        mask: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let use_mask = self.copy_mask(mask)?;
        self.reset_any(py, seed, None, use_mask)?;
        self.observations(py)
    }

    /// As `reset`, with sub-env i seeded `seeds[i]` (repeats allowed).
    #[pyo3(signature = (seeds, mask = None))]
    fn reset_seeds<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<u64>,
        mask: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let use_mask = self.copy_mask(mask)?;
        self.reset_any(py, None, Some(&seeds), use_mask)?;
        self.observations(py)
    }

    /// Steps with actions of shape (N, 3) float64; returns (obs, rewards, terminated, truncated).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let view = actions.as_array();
        let n = self.inner.num_envs();
        if view.shape() != [n, 3] {
            return Err(InputError::new_err(format!(
                "invalid argument `actions`: shape {:?}, expected ({n}, 3)",
                view.shape()
            )));
        }
        for (o, a) in self.actions.iter_mut().zip(view.iter()) {
            *o = *a;
        }
        drop(actions);
        let (env, a) = (&mut self.inner, &self.actions);
        crate::detach(py, || env.step(a))?.map_err(to_py)?;
        Ok((
            self.observations(py)?,
            PyArray1::from_slice(py, self.inner.rewards()),
            PyArray1::from_slice(py, self.inner.terminated()),
            PyArray1::from_slice(py, self.inner.truncated()),
        ))
    }

    /// The current observations (N × D float32, a fresh array).
    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let d = self.inner.observation_spec().len();
        let flat = PyArray1::from_slice(py, self.inner.observations());
        flat.reshape([self.inner.num_envs(), d])
    }

    /// Per-sub-env infos as a dict of arrays (Gymnasium's vector convention, every key present
    /// for every sub-env). With SAME_STEP autoreset, sub-envs that ended this step also have
    /// `final_obs` and `final_info` (with their `_final_obs` / `_final_info` masks).
    fn infos<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let ids: Vec<usize> = (0..self.inner.num_envs()).collect();
        self.infos_for(py, &ids)
    }

    /// The observation components.
    fn observation_spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        spec_list(py, self.inner.observation_spec())
    }

    /// The action components.
    fn action_spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        spec_list(py, self.inner.action_spec())
    }

    /// Control step, s.
    #[getter]
    fn control_dt(&self) -> f64 {
        self.inner.scenario().control_dt_s()
    }

    /// The saved state of sub-env `index` (JSON text of the core's `EnvState`).
    fn get_state(&self, py: Python<'_>, index: usize) -> PyResult<String> {
        let env = &self.inner;
        crate::detach(py, || env.state(index).and_then(|s| s.to_json()))?.map_err(to_py)
    }

    /// Restores sub-env `index` from a saved state (of a sub-env or a single env of this
    /// scenario); on error nothing changes.
    fn set_state(&mut self, py: Python<'_>, index: usize, state_json: &str) -> PyResult<()> {
        let env = &mut self.inner;
        crate::detach(py, || {
            EnvState::from_json(state_json).and_then(|state| env.set_state(index, &state))
        })?
        .map_err(to_py)
    }

    /// The saved state of the whole vector env (JSON text of the core's `VecEnvState`).
    fn get_full_state(&self, py: Python<'_>) -> PyResult<String> {
        let env = &self.inner;
        crate::detach(py, || {
            env.full_state().and_then(|state| {
                serde_json::to_string(&state).map_err(|e| {
                    CoreError::input("state", format!("cannot serialise the state: {e}"))
                })
            })
        })?
        .map_err(to_py)
    }

    /// Restores a whole vector env's saved state; on error nothing changes.
    fn set_full_state(&mut self, py: Python<'_>, state_json: &str) -> PyResult<()> {
        let env = &mut self.inner;
        crate::detach(py, || {
            let state: VecEnvState = serde_json::from_str(state_json).map_err(|e| {
                CoreError::input("state", format!("not a saved vector env state: {e}"))
            })?;
            env.set_full_state(&state)
        })?
        .map_err(to_py)
    }

    /// The most env steps an episode can last.
    #[getter]
    fn max_episode_steps(&self) -> u64 {
        episode::max_episode_steps(self.inner.scenario())
    }

    /// What the renderer draws of sub-env `index`.
    fn render_data<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyDict>> {
        let env = self
            .inner
            .env(index)
            .ok_or_else(|| InputError::new_err(format!("sub-env index {index} is out of range")))?;
        render_data(py, env)
    }

    /// The terrain profile of sub-env `index` (as `Env.terrain_profile`).
    #[allow(clippy::type_complexity)]
    fn terrain_profile<'py>(
        &self,
        py: Python<'py>,
        index: usize,
        x0: f64,
        x1: f64,
        n: usize,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<u32>>)> {
        let env = self
            .inner
            .env(index)
            .ok_or_else(|| InputError::new_err(format!("sub-env index {index} is out of range")))?;
        terrain_profile(py, env, x0, x1, n)
    }

    /// Resets every sub-env (sub-env i seeded seed + i, or seeds[i]) and enters the asynchronous
    /// mode with every reset result queued by id (the core's `VecEnv::async_reset`).
    #[pyo3(signature = (seed = None, seeds = None))]
    fn async_reset(
        &mut self,
        py: Python<'_>,
        seed: Option<u64>,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<()> {
        let env = &mut self.inner;
        crate::detach(py, || match &seeds {
            Some(all) => env.async_reset_seeds(all),
            None => env.async_reset(seed),
        })?
        .map_err(to_py)
    }

    /// Sends actions (len(env_ids) × 3 float64) to the sub-envs `env_ids` (int64) and returns at
    /// once; the worker steps them while the caller goes on.
    fn send(
        &mut self,
        actions: PyReadonlyArray2<'_, f64>,
        env_ids: PyReadonlyArray1<'_, i64>,
    ) -> PyResult<()> {
        let ids = env_ids.as_array();
        let view = actions.as_array();
        let k = ids.len();
        if view.shape() != [k, 3] {
            return Err(InputError::new_err(format!(
                "invalid argument `actions`: shape {:?}, expected (len(env_ids), 3) = ({k}, 3)",
                view.shape()
            )));
        }
        if k > self.actions.len() / 3 {
            return Err(InputError::new_err(format!(
                "invalid argument `env_ids`: {k} ids for {} sub-envs",
                self.actions.len() / 3
            )));
        }
        self.send_ids.clear();
        for &id in ids.iter() {
            let id = usize::try_from(id).map_err(|_| {
                InputError::new_err(format!("invalid argument `env_ids`: {id} is negative"))
            })?;
            self.send_ids.push(id);
        }
        for (o, a) in self.actions.iter_mut().zip(view.iter()) {
            *o = *a;
        }
        self.inner
            .send(&self.actions[..3 * k], &self.send_ids)
            .map_err(to_py)
    }

    /// Blocks (with the GIL released) until the first `batch_size` queued results are ready;
    /// returns (env_ids int64, observations, rewards, terminated, truncated, infos of those
    /// sub-envs).
    #[allow(clippy::type_complexity)]
    fn recv<'py>(
        &mut self,
        py: Python<'py>,
        batch_size: usize,
    ) -> PyResult<(
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyDict>,
    )> {
        let d = self.inner.observation_spec().len();
        let env = &mut self.inner;
        let batch = crate::detach(py, || env.recv(batch_size))?.map_err(to_py)?;
        let ids: Vec<usize> = batch.env_ids.to_vec();
        let out = (
            PyArray1::from_iter(py, ids.iter().map(|&i| i as i64)),
            PyArray1::from_slice(py, batch.observations).reshape([ids.len(), d])?,
            PyArray1::from_slice(py, batch.rewards),
            PyArray1::from_slice(py, batch.terminated),
            PyArray1::from_slice(py, batch.truncated),
        );
        let infos = self.infos_for(py, &ids)?;
        Ok((out.0, out.1, out.2, out.3, out.4, infos))
    }

    /// The current episode's scenario of sub-env `index` (randomised fields drawn), as JSON.
    fn episode_scenario_json(&self, index: usize) -> PyResult<String> {
        let env = self.inner.env(index).ok_or_else(|| {
            InputError::new_err(format!(
                "sub-env index {index} is out of range or in flight (sent, not yet received)"
            ))
        })?;
        serde_json::to_string(env.episode_scenario())
            .map_err(|e| InputError::new_err(e.to_string()))
    }

    /// Results sent (or reset by `async_reset`) and not yet received.
    #[getter]
    fn outstanding(&self) -> usize {
        self.inner.outstanding()
    }

    /// Whether the vector env is in the asynchronous mode.
    #[getter]
    fn is_async(&self) -> bool {
        self.inner.is_async()
    }

    /// Each sub-env's value of the scenario field at dotted `path` (JSON text each; the pending
    /// live change's value if one is set).
    fn get_attr(&self, path: &str) -> PyResult<Vec<String>> {
        let values = self.inner.get_attr(path).map_err(to_py)?;
        Ok(values.iter().map(serde_json::Value::to_string).collect())
    }

    /// Sets the live scenario field at dotted `path` of each sub-env i to `values_json[i]` (JSON
    /// text), applied at its next reset; on error nothing changes.
    fn set_attr(&mut self, py: Python<'_>, path: &str, values_json: Vec<String>) -> PyResult<()> {
        let values = values_json
            .iter()
            .enumerate()
            .map(|(i, text)| {
                serde_json::from_str(text).map_err(|e| {
                    ConfigError::new_err(format!(
                        "could not parse config: the value for sub-env {i} of `{path}`: {e}"
                    ))
                })
            })
            .collect::<PyResult<Vec<serde_json::Value>>>()?;
        let env = &mut self.inner;
        crate::detach(py, || env.set_attr(path, &values))?.map_err(to_py)
    }

    /// Wall time spent inside the Rust batch step (the parallel section) since construction, s.
    #[getter]
    fn step_seconds(&self) -> f64 {
        self.inner.step_seconds()
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyVecEnv>()?;
    Ok(())
}
