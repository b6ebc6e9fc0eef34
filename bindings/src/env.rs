//! `bekker._native.Env` and `bekker._native.VecEnv`: thin wrappers of the core's `Env` and
//! `VecEnv` (the Gymnasium classes in `bekker/envs.py` wrap these).

use bekker_baselines::ControllerConfig;
use bekker_env_core::CoreError;
use bekker_env_core::control::Controller;
use bekker_env_core::env::{Env, StepInfo, VectorSpec};
use bekker_env_core::scenario::{ActionMode, BUILTIN_SCENARIOS, ScenarioConfig};
use bekker_env_core::state::EnvState;
use bekker_env_core::vec_env::{AutoresetMode, VecEnv, VecEnvState};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList, PyString};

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

fn spec_list<'py>(py: Python<'py>, spec: &VectorSpec) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for c in &spec.components {
        let d = PyDict::new(py);
        d.set_item("name", &c.name)?;
        d.set_item("unit", &c.unit)?;
        d.set_item("low", c.low)?;
        d.set_item("high", c.high)?;
        d.set_item("offset", c.offset)?;
        d.set_item("scale", c.scale)?;
        d.set_item("description", &c.description)?;
        list.append(d)?;
    }
    Ok(list)
}

/// The info's real-valued keys, each with its field (one list for the single env's dict and the
/// vector env's dict of arrays, so the two cannot drift). Every value is finite: Gymnasium's
/// checker compares infos with `==`, which a NaN fails, so ratios that may be undefined (energy
/// per metre, time to goal) are left to the reader of the sums.
type Scalar = (&'static str, fn(&StepInfo) -> f64);
const SCALAR_INFO: [Scalar; 25] = [
    ("reward_progress", |i| i.reward_terms.progress),
    ("reward_arrival", |i| i.reward_terms.arrival),
    ("reward_failure", |i| i.reward_terms.failure),
    ("reward_energy", |i| i.reward_terms.energy),
    ("reward_slip_excess", |i| i.reward_terms.slip_excess),
    ("reward_slip_spread", |i| i.reward_terms.slip_spread),
    ("needed_slip", |i| i.needed_slip),
    ("energy_j", |i| i.energy_j),
    ("energy_absolute_j", |i| i.energy_absolute_j),
    ("distance_m", |i| i.distance_m),
    ("time_s", |i| i.time_s),
    ("body_speed_m_s", |i| i.body_speed_m_s),
    ("episode_return", |i| i.episode.reward_sum),
    ("episode_reward_progress", |i| {
        i.episode.reward_terms_sum.progress
    }),
    ("episode_reward_arrival", |i| {
        i.episode.reward_terms_sum.arrival
    }),
    ("episode_reward_failure", |i| {
        i.episode.reward_terms_sum.failure
    }),
    ("episode_reward_energy", |i| {
        i.episode.reward_terms_sum.energy
    }),
    ("episode_reward_slip_excess", |i| {
        i.episode.reward_terms_sum.slip_excess
    }),
    ("episode_reward_slip_spread", |i| {
        i.episode.reward_terms_sum.slip_spread
    }),
    ("episode_furthest_m", |i| i.episode.furthest_m),
    ("episode_slip_excess", |i| i.episode.slip_excess()),
    ("episode_slip_spread", |i| i.episode.slip_spread()),
    ("episode_mean_needed_slip", |i| i.episode.mean_needed_slip()),
    ("episode_max_torque_per_load_m", |i| {
        i.episode.mean_max_torque_per_load()
    }),
    ("episode_energy_j", |i| i.episode.energy_j),
];
type Count = (&'static str, fn(&StepInfo) -> u64);
const COUNT_INFO: [Count; 3] = [
    ("obs_clipped", |i| u64::from(i.obs_clipped)),
    ("episode_steps", |i| i.episode.steps),
    ("episode_obs_clipped", |i| i.episode.obs_clipped),
];
type Triple = (&'static str, fn(&StepInfo) -> [f64; 3]);
const TRIPLE_INFO: [Triple; 5] = [
    ("slips", |i| i.slips),
    ("normal_loads_n", |i| i.normal_loads_n),
    ("torques_nm", |i| i.torques_nm),
    ("episode_peak_slip", |i| i.episode.peak_slip()),
    ("episode_mean_slip", |i| i.episode.mean_slip()),
];

/// The info dict's keys as interned Python strings, made once (a step then builds no key).
static INFO_KEYS: PyOnceLock<Vec<Py<PyString>>> = PyOnceLock::new();

fn info_keys(py: Python<'_>) -> &[Py<PyString>] {
    INFO_KEYS.get_or_init(py, || {
        SCALAR_INFO
            .iter()
            .map(|(k, _)| *k)
            .chain(COUNT_INFO.iter().map(|(k, _)| *k))
            .chain(TRIPLE_INFO.iter().map(|(k, _)| *k))
            .chain(["end_reason"])
            .map(|k| PyString::intern(py, k).unbind())
            .collect()
    })
}

fn info_dict<'py>(py: Python<'py>, info: &StepInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let keys = info_keys(py);
    let (scalars, rest) = keys.split_at(SCALAR_INFO.len());
    let (counts, rest) = rest.split_at(COUNT_INFO.len());
    let (triples, last) = rest.split_at(TRIPLE_INFO.len());
    for (key, (_, f)) in scalars.iter().zip(SCALAR_INFO) {
        d.set_item(key.bind(py), f(info))?;
    }
    for (key, (_, f)) in counts.iter().zip(COUNT_INFO) {
        d.set_item(key.bind(py), f(info))?;
    }
    for (key, (_, f)) in triples.iter().zip(TRIPLE_INFO) {
        d.set_item(key.bind(py), PyArray1::from_slice(py, &f(info)))?;
    }
    for key in last {
        d.set_item(key.bind(py), info.end_reason.name())?;
    }
    Ok(d)
}

pub(crate) fn parse_scenario(scenario_json: &str) -> PyResult<ScenarioConfig> {
    ScenarioConfig::from_json(scenario_json).map_err(to_py)
}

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

/// What the renderer draws of an env, as a dict: the time, speeds, distance and energy, the pose
/// (rocker pivot, pitch, bogie angle), the axles, and per wheel the contact's slip, loads, torques,
/// spin rates, sinkage, contact angle and soil.
fn render_data<'py>(py: Python<'py>, env: &Env) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let rover = env.rover();
    let s = rover.state();
    let o = rover.outputs();
    let info = env.info();
    let sc = env.episode_scenario();
    d.set_item("time_s", s.time_s)?;
    d.set_item("distance_m", info.distance_m)?;
    d.set_item("speed_m_s", o.body_speed_m_s)?;
    d.set_item("commanded_speed_m_s", sc.control.commanded_speed_m_s)?;
    d.set_item("energy_j", s.energy.positive_j)?;
    d.set_item("end_reason", env.end_reason().name())?;
    d.set_item("episode_index", env.episode_index())?;
    d.set_item("pivot", [s.pose.x_m, s.pose.z_m])?;
    d.set_item("pitch_rad", s.pose.pitch_rad)?;
    d.set_item("bogie_rad", s.pose.bogie_rad)?;
    d.set_item("axles", rover.axle_positions().to_vec())?;
    d.set_item("radius_m", sc.rover.wheel.radius_m)?;
    d.set_item("weight_n", sc.rover.side_mass_kg() * sc.rover.gravity_m_s2)?;
    let w = &o.wheels;
    d.set_item("slip", w.map(|w| w.slip))?;
    d.set_item("normal_load_n", w.map(|w| w.normal_load_n))?;
    d.set_item("drawbar_pull_n", w.map(|w| w.drawbar_pull_n))?;
    d.set_item("motor_torque_nm", w.map(|w| w.motor_torque_nm))?;
    d.set_item("spin_rate_rad_s", w.map(|w| w.spin_rate_rad_s))?;
    d.set_item(
        "absolute_spin_rate_rad_s",
        w.map(|w| w.absolute_spin_rate_rad_s),
    )?;
    d.set_item("sinkage_m", w.map(|w| w.sinkage_m))?;
    d.set_item("contact_angle_rad", w.map(|w| w.contact_angle_rad))?;
    d.set_item("soil_index", w.map(|w| w.soil_index))?;
    d.set_item("contacts", w.map(|w| w.contacts))?;
    Ok(d)
}

/// The terrain's height (m) and soil index at `n` evenly spaced x in [x0, x1] (for rendering).
#[allow(clippy::type_complexity)]
fn terrain_profile<'py>(
    py: Python<'py>,
    env: &Env,
    x0: f64,
    x1: f64,
    n: usize,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<u32>>)> {
    if !(x0.is_finite() && x1.is_finite() && x1 > x0 && (2..=100_000).contains(&n)) {
        return Err(InputError::new_err(format!(
            "invalid argument `terrain_profile`: needs finite x0 < x1 and 2 ≤ n ≤ 100000, got \
             x0 = {x0}, x1 = {x1}, n = {n}"
        )));
    }
    let terrain = env.rover().terrain();
    let step = (x1 - x0) / (n - 1) as f64;
    if !step.is_finite() {
        return Err(InputError::new_err(format!(
            "invalid argument `terrain_profile`: the span {x0} … {x1} m is too wide"
        )));
    }
    let xs = (0..n).map(|k| x0 + step * k as f64);
    let heights = PyArray1::from_iter(py, xs.clone().map(|x| terrain.height(x)));
    let soils = PyArray1::from_iter(py, xs.map(|x| terrain.soil_index(x) as u32));
    Ok((heights, soils))
}

/// One environment of a scenario (JSON).
#[pyclass(module = "bekker._native", name = "Env")]
pub struct PyEnv {
    pub(crate) inner: Env,
    obs: Vec<f32>,
}

/// The base controller of a `residual` scenario: `base_controller_json` (a controller config or
/// name) or the default SMC; `None` for `torque` mode, where giving one is an error.
fn base_controller(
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
        max_episode_steps(self.inner.scenario())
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

/// The env steps until the time limit truncates an episode: the env ends it at the first step
/// whose time reaches `time_limit_s − 1e-9`, its time accumulated one physics step at a time,
/// which this replays (up to 2²² physics steps; beyond, the quotient of the limit and the control
/// step, which the accumulated rounding can only move by a step in episodes that long).
fn max_episode_steps(scenario: &ScenarioConfig) -> u64 {
    let limit = scenario
        .randomization
        .ranges
        .get("episode.time_limit_s")
        .map_or(scenario.episode.time_limit_s, |r| {
            r[1].max(scenario.episode.time_limit_s)
        });
    let end = limit - 1e-9;
    let substeps = scenario.control.substeps.max(1);
    let h = scenario.control.physics_dt_s;
    let quotient = (end / scenario.control_dt_s()).ceil().max(1.0);
    if quotient * substeps as f64 > f64::from(1u32 << 22) {
        return quotient as u64;
    }
    let (mut t, mut steps) = (0.0, 0u64);
    loop {
        for _ in 0..substeps {
            t += h;
        }
        steps += 1;
        if t >= end {
            return steps;
        }
    }
}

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
        max_episode_steps(self.inner.scenario())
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

/// Gymnasium-style dict of arrays (with all-true `_key` masks) from per-sub-env infos.
fn infos_of<'py>(py: Python<'py>, rows: &[StepInfo]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = rows.len();
    let mask = PyArray1::from_vec(py, vec![true; n]);
    let put = |key: &str, value: Bound<'py, PyAny>| -> PyResult<()> {
        d.set_item(key, value)?;
        d.set_item(format!("_{key}"), mask.clone())
    };
    for (key, f) in SCALAR_INFO {
        put(key, PyArray1::from_iter(py, rows.iter().map(f)).into_any())?;
    }
    for (key, f) in COUNT_INFO {
        put(key, PyArray1::from_iter(py, rows.iter().map(f)).into_any())?;
    }
    for (key, f) in TRIPLE_INFO {
        let array = PyArray1::from_iter(py, rows.iter().flat_map(f)).reshape([n, 3])?;
        put(key, array.into_any())?;
    }
    let reasons = PyList::new(py, rows.iter().map(|i| i.end_reason.name()))?;
    let np = py.import("numpy")?;
    put("end_reason", np.call_method1("array", (reasons,))?)?;
    Ok(d)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEnv>()?;
    m.add_class::<PyVecEnv>()?;
    m.add_function(wrap_pyfunction!(scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(validate_scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(live_fields, m)?)?;
    Ok(())
}
