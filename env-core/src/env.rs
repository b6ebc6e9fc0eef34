//! The single environment (docs/environments.md): `reset(seed)` / `step(action)` over the rover simulator,
//! with the observation, reward and episode ends of a [`ScenarioConfig`].
//!
//! # Observation
//! A flat `f32` vector; [`Env::observation_spec`] names every component with its unit, bounds and
//! normalisation ([`crate::observation`]; the Python spaces and the docs are built from it).
//! Always present, in order: wheel spin rates (3), applied motor torques (3), body pitch and pitch
//! rate, bogie angle, estimated body speed, slip ratios from that estimate (3), the commanded
//! speed. Then the privileged terms selected by
//! [`PrivilegedConfig`](crate::scenario::PrivilegedConfig). Sensor noise (seeded) is added to the
//! measured terms; the estimated slip uses the noisy speed and spin rates. Every component is
//! clipped to its operating envelope, and the clipped components are counted in the step info.
//!
//! # Action
//! Three values in [−1, 1] (one per wheel; finite values outside are clipped), scaled by the motor
//! torque limit; in `residual` mode added to the base controller's torque. The torque is held over
//! the env step's substeps; the motor envelope applies at every substep.
//!
//! # Reward
//! See [`crate::reward`]: progress on new ground, arrival at the goal, failure, energy per metre,
//! slip beyond the terrain's need ([`crate::traction`]) and slip spread, each in the step info.
//!
//! # Episode ends
//! Terminated: goal distance reached, tip-over (|pitch| beyond the limit), or immobilised (less
//! than `immobile_distance_m` of progress over the last `immobile_time_s`). Truncated: the time
//! limit. A rover that stands still with zero torque is therefore terminated as immobilised after
//! `immobile_time_s` (10 s by default), unless the time limit comes first.

use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::control::{ControlInput, Controller, MEASURED_OBS, Measurements};
use crate::error::{CoreError, Result};
use crate::metrics::{EpisodeStats, StepRecord};
use crate::observation::MAX_OBS;
pub use crate::observation::{Component, VectorSpec, action_spec, observation_spec};
pub use crate::reward::RewardTerms;
use crate::reward::{Slides, StepOutcome, reward_terms};
use crate::rover::{NUM_WHEELS, Rover};
use crate::scenario::{ActionMode, ScenarioConfig};
use crate::state::{
    EnvState, EpisodeDraw, ProgressWindow, RngState, STATE_FORMAT, STATE_VERSION, from_hex,
    scenario_fingerprint, to_hex,
};
use crate::terrain::Terrain;
use crate::traction::{TractionTable, needed_slip};

/// Why an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndReason {
    /// Not ended.
    #[default]
    Running,
    /// Goal distance reached (terminated).
    Goal,
    /// Pitch beyond the tip-over limit (terminated).
    TipOver,
    /// No progress over the immobilised window (terminated).
    Immobilised,
    /// Time limit (truncated).
    TimeLimit,
    /// The simulation failed (a vector env ends a sub-env whose step diverged; truncated).
    Error,
}

impl EndReason {
    /// The reason's name as in configs and infos.
    pub fn name(self) -> &'static str {
        match self {
            EndReason::Running => "running",
            EndReason::Goal => "goal",
            EndReason::TipOver => "tip-over",
            EndReason::Immobilised => "immobilised",
            EndReason::TimeLimit => "time-limit",
            EndReason::Error => "error",
        }
    }

    /// Terminated (a true end of the task), as opposed to truncated or running.
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            EndReason::Goal | EndReason::TipOver | EndReason::Immobilised
        )
    }
}

/// Per-step information (Gymnasium's `info`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepInfo {
    /// The reward's terms.
    pub reward_terms: RewardTerms,
    /// True slip ratio of each wheel.
    pub slips: [f64; NUM_WHEELS],
    /// The slip the terrain needs now ([`crate::traction::needed_slip`]).
    pub needed_slip: f64,
    /// Normal load of each wheel, N.
    pub normal_loads_n: [f64; NUM_WHEELS],
    /// Motor torque applied to each wheel, N·m.
    pub torques_nm: [f64; NUM_WHEELS],
    /// Positive motor energy E⁺ since reset, J.
    pub energy_j: f64,
    /// ∫ Σ |T ω| dt since reset, J.
    pub energy_absolute_j: f64,
    /// Distance along x since reset, m.
    pub distance_m: f64,
    /// Simulated time since reset, s.
    pub time_s: f64,
    /// Body speed, m/s.
    pub body_speed_m_s: f64,
    /// Observation components clipped to their bounds in this observation.
    pub obs_clipped: u32,
    /// Why the episode ended (or `Running`).
    pub end_reason: EndReason,
    /// The episode's statistics so far (return, energy per metre, slip excess, ...).
    pub episode: EpisodeStats,
}

/// Draws a randomised reset may make before it reports the last draw's error.
pub const MAX_DRAWS: usize = 32;

/// The longest immobilised window, in env steps (`episode.immobile_time_s` over the control
/// step): 2²⁴ entries of 4 bytes, 64 MiB per env. (The defaults need 201.)
pub const MAX_PROGRESS_WINDOW: usize = 1 << 24;

/// The immobilised window's length in env steps (at least 2), or a config error naming the
/// fields when it would exceed [`MAX_PROGRESS_WINDOW`].
fn progress_window_len(scenario: &ScenarioConfig) -> Result<usize> {
    let steps = (scenario.episode.immobile_time_s / scenario.control_dt_s()).ceil() + 1.0;
    if steps.is_nan() || steps > MAX_PROGRESS_WINDOW as f64 {
        return Err(CoreError::config(
            "episode.immobile_time_s",
            format!(
                "{} s over the control step of {} s (control.physics_dt_s × control.substeps) is \
                 a window of {steps} steps; at most {MAX_PROGRESS_WINDOW} are allowed",
                scenario.episode.immobile_time_s,
                scenario.control_dt_s()
            ),
        ));
    }
    Ok((steps as usize).max(2))
}

/// The memory an env of `scenario` holds, bytes (for the vector env's bound on N × this): the
/// struct and its immobilised window, and when the scenario draws its terrain per episode, the
/// largest terrain it can draw ([`ScenarioConfig::terrain_bytes`]) and its wheel–soil models and
/// traction tables ([`EPISODE_MODELS_BYTES`]). (A shared terrain is counted once, by the caller.)
pub fn estimated_env_bytes(scenario: &ScenarioConfig) -> Result<usize> {
    let window = progress_window_len(scenario)?;
    let own = std::mem::size_of::<Env>() + window * std::mem::size_of::<f32>();
    if scenario.terrain_per_episode() {
        Ok(own
            .saturating_add(scenario.terrain_bytes())
            .saturating_add(EPISODE_MODELS_BYTES))
    } else {
        Ok(own)
    }
}

/// What an episode's own wheel–soil models (with their stiffness tables) and traction tables hold
/// at most, bytes: a generous bound (a soil's pair is ≈ 10 KiB; a terrain has a few soils).
pub const EPISODE_MODELS_BYTES: usize = 64 << 10;

/// Number of always-present observation components.
const BASE_OBS: usize = MEASURED_OBS;

/// The traction tables of a rover's soils ([`crate::traction`]), one per soil index.
fn traction_tables(rover: &Rover) -> Result<Arc<[TractionTable]>> {
    let c = rover.config();
    let static_load = c.side_mass_kg() * c.gravity_m_s2 / NUM_WHEELS as f64;
    rover
        .models()
        .iter()
        .map(|m| TractionTable::new(m, static_load))
        .collect()
}

/// The single environment.
#[derive(Debug, Clone)]
pub struct Env {
    /// The scenario the env was built with (its spaces and buffers follow it).
    built: Arc<ScenarioConfig>,
    /// The scenario episodes start from: `built`, or a live change of it ([`crate::live`]).
    scenario: Arc<ScenarioConfig>,
    /// A live change waiting for the next reset ([`Env::set_next_scenario`]), with its seed-0
    /// terrain when a vector env built it once for all its sub-envs.
    pending: Option<Arc<ScenarioConfig>>,
    pending_terrain: Option<Arc<Terrain>>,
    /// The terrain of `scenario` built with seed 0 (used when the randomisation draws nothing
    /// terrain-wise).
    base_terrain: Arc<Terrain>,
    rover: Rover,
    /// The traction table of each of the rover's soils (for the needed slip).
    traction: Arc<[TractionTable]>,
    rng: ChaCha8Rng,
    /// The base controller of `residual` mode (None in `torque` mode).
    base: Option<Box<dyn Controller>>,
    /// The measured part of the last observation (what controllers see).
    measured: Measurements,
    /// Number of resets so far (policies watch it to reset their own state).
    episode_index: u64,
    obs_spec: Arc<VectorSpec>,
    action_spec: Arc<VectorSpec>,
    start_x_m: f64,
    /// Ring buffer of x at each step for the immobilised check; fixed capacity.
    /// (f32 offsets from the episode's start x: 1 mm resolution up to 10 km, far finer than the
    /// immobile distance, at half the memory.)
    progress_ring: Vec<f32>,
    ring_head: usize,
    ring_len: usize,
    last_torques: [f64; NUM_WHEELS],
    last_info: StepInfo,
    ended: EndReason,
    has_reset: bool,
    /// Per-episode scenario (differs from `scenario` when randomised).
    episode_scenario: Arc<ScenarioConfig>,
    /// The seed the episode's terrain was built with (0 unless randomised).
    terrain_seed: u64,
    /// The last observation written (its first `obs_spec.len()` entries), for saved states.
    last_obs: [f32; MAX_OBS],
}

impl Env {
    /// Builds the env of a validated scenario in `torque` action mode. Call [`Env::reset`] before
    /// stepping. A `residual` scenario needs its base controller: [`Env::with_base_controller`].
    pub fn new(scenario: ScenarioConfig) -> Result<Self> {
        Self::build(scenario, None)
    }

    /// Builds the env of a `residual`-mode scenario, whose actions add to `base`'s torques (the
    /// baselines crate's SMC is the reference; any [`Controller`] works).
    pub fn with_base_controller(
        scenario: ScenarioConfig,
        base: Box<dyn Controller>,
    ) -> Result<Self> {
        Self::build(scenario, Some(base))
    }

    fn build(scenario: ScenarioConfig, base: Option<Box<dyn Controller>>) -> Result<Self> {
        scenario.validate()?;
        let scenario = Arc::new(scenario);
        let base_terrain = Arc::new(scenario.terrain.build(0)?);
        Self::with_terrain(scenario, base_terrain, base)
    }

    /// Builds an env sharing an already-built terrain (vector envs build it once). `base` is the
    /// base controller: required in `residual` mode, refused in `torque` mode.
    pub fn with_terrain(
        scenario: Arc<ScenarioConfig>,
        base_terrain: Arc<Terrain>,
        base: Option<Box<dyn Controller>>,
    ) -> Result<Self> {
        let specs = (
            Arc::new(observation_spec(&scenario)),
            Arc::new(action_spec(&scenario)),
        );
        Self::with_shared(scenario, base_terrain, base, specs)
    }

    /// As [`Env::with_terrain`], with the observation and action specs of `scenario` already
    /// built: a vector env's sub-envs share one copy (they hold strings, some KiB per sub-env).
    pub(crate) fn with_shared(
        scenario: Arc<ScenarioConfig>,
        base_terrain: Arc<Terrain>,
        base: Option<Box<dyn Controller>>,
        (obs_spec, action_spec): (Arc<VectorSpec>, Arc<VectorSpec>),
    ) -> Result<Self> {
        match (scenario.control.action_mode, base.is_some()) {
            (ActionMode::Residual, false) => {
                return Err(CoreError::config(
                    "control.action_mode",
                    "\"residual\" adds the action to a base controller's torque: build the env \
                     with a base controller (Env::with_base_controller; the Python envs attach \
                     the SMC by default)",
                ));
            }
            (ActionMode::Torque, true) => {
                return Err(CoreError::config(
                    "control.action_mode",
                    "a base controller was given but the mode is \"torque\"; set \"residual\"",
                ));
            }
            _ => {}
        }
        let ring = progress_window_len(&scenario)?;
        let rover = Rover::new(scenario.rover, base_terrain.clone(), scenario.start_x_m)?;
        let traction = traction_tables(&rover)?;
        let mut progress_ring = Vec::new();
        progress_ring.try_reserve_exact(ring).map_err(|e| {
            CoreError::config(
                "episode.immobile_time_s",
                format!("cannot allocate the immobilised window of {ring} steps: {e}"),
            )
        })?;
        progress_ring.resize(ring, 0.0);
        Ok(Self {
            obs_spec,
            action_spec,
            episode_scenario: scenario.clone(),
            built: scenario.clone(),
            scenario,
            pending: None,
            pending_terrain: None,
            base_terrain,
            rover,
            traction,
            rng: ChaCha8Rng::seed_from_u64(0),
            base,
            measured: Measurements::default(),
            episode_index: 0,
            start_x_m: 0.0,
            progress_ring,
            ring_head: 0,
            ring_len: 0,
            last_torques: [0.0; NUM_WHEELS],
            last_info: StepInfo::default(),
            ended: EndReason::Running,
            has_reset: false,
            terrain_seed: 0,
            last_obs: [0.0; MAX_OBS],
        })
    }

    /// The base controller of `residual` mode.
    pub fn base_controller(&self) -> Option<&dyn Controller> {
        self.base.as_deref()
    }

    /// The measured part of the last observation (reset's or step's), as a controller sees it.
    pub fn measurements(&self) -> &Measurements {
        &self.measured
    }

    /// What a controller sees now: the last observation's measurements and the privileged state.
    pub fn control_input(&self) -> ControlInput<'_> {
        ControlInput {
            measured: &self.measured,
            privileged: self.rover.outputs(),
            rover: &self.episode_scenario.rover,
            models: self.rover.models(),
            dt_s: self.episode_scenario.control_dt_s(),
        }
    }

    /// Number of resets so far: it changes exactly when a new episode starts (policies that act
    /// on this env reset their state when it does).
    pub fn episode_index(&self) -> u64 {
        self.episode_index
    }

    /// The scenario episodes start from: the one the env was built with, or the live change the
    /// last reset applied ([`Env::set_next_scenario`]).
    pub fn scenario(&self) -> &ScenarioConfig {
        &self.scenario
    }

    /// The scenario the env was built with.
    pub fn built_scenario(&self) -> &ScenarioConfig {
        &self.built
    }

    /// The scenario the next reset starts from: the pending live change, else [`Env::scenario`].
    pub fn next_scenario(&self) -> &ScenarioConfig {
        self.pending.as_deref().unwrap_or(&self.scenario)
    }

    /// The pending live change, else the current scenario (shared).
    pub(crate) fn next_scenario_arc(&self) -> &Arc<ScenarioConfig> {
        self.pending.as_ref().unwrap_or(&self.scenario)
    }

    /// [`Env::set_next_scenario`] for a change the caller has checked.
    /// `terrain`, when given, is `next`'s seed-0 terrain (shared by the sub-envs of a vector env).
    pub(crate) fn set_next_scenario_checked(
        &mut self,
        next: Arc<ScenarioConfig>,
        terrain: Option<Arc<Terrain>>,
    ) {
        let changed = *next != *self.scenario;
        self.pending_terrain = terrain.filter(|_| changed);
        self.pending = changed.then_some(next);
    }

    /// Sets the scenario the next reset starts from (a curriculum's change on a live env): it
    /// must differ from the env's only in [`crate::live::LIVE_FIELDS`], keep the commanded speed
    /// within its observation bounds ([`crate::live::check_compatible`]) and validate (the
    /// caller has validated it: [`crate::live::with_field`] does). The running episode is
    /// unaffected; the next reset builds the new terrain if it changed. On error nothing changes.
    pub fn set_next_scenario(&mut self, next: Arc<ScenarioConfig>) -> Result<()> {
        crate::live::check_compatible(&self.scenario, &next, &self.obs_spec)?;
        self.set_next_scenario_checked(next, None);
        Ok(())
    }

    /// The scenario of the current episode (with its randomised fields drawn).
    pub fn episode_scenario(&self) -> &ScenarioConfig {
        &self.episode_scenario
    }

    /// The observation layout.
    pub fn observation_spec(&self) -> &VectorSpec {
        &self.obs_spec
    }

    /// The action layout.
    pub fn action_spec(&self) -> &VectorSpec {
        &self.action_spec
    }

    /// The simulator (read-only).
    pub fn rover(&self) -> &Rover {
        &self.rover
    }

    /// The traction tables of the current episode's soils (index = soil index).
    pub fn traction_tables(&self) -> &[TractionTable] {
        &self.traction
    }

    /// The last step's info (or the reset's).
    pub fn info(&self) -> &StepInfo {
        &self.last_info
    }

    /// The statistics of the current episode so far.
    pub fn episode_stats(&self) -> &EpisodeStats {
        &self.last_info.episode
    }

    /// Why the current episode ended, or `Running`.
    pub fn end_reason(&self) -> EndReason {
        self.ended
    }

    /// Whether the env has been reset (stepping needs it).
    pub fn has_reset(&self) -> bool {
        self.has_reset
    }

    /// The last observation written by [`Env::reset`] or [`Env::step`] (zeros before the first
    /// reset).
    pub fn last_observation(&self) -> &[f32] {
        &self.last_obs[..self.obs_spec.len()]
    }

    /// Ends the episode as failed ([`EndReason::Error`], truncated): what a vector env does to a
    /// sub-env whose step diverged (the state is the one before that step). The next step is
    /// refused until a reset.
    pub fn end_with_error(&mut self) {
        if self.has_reset {
            self.ended = EndReason::Error;
            self.last_info.end_reason = EndReason::Error;
        }
    }

    /// The env's saved state ([`crate::state`]): restoring it with [`Env::set_state`], on this env
    /// or on another of the same scenario, continues bit for bit as this env would.
    pub fn state(&self) -> EnvState {
        let n = self.obs_spec.len();
        let randomised = self.scenario.randomization.is_active() && self.has_reset;
        EnvState {
            format: STATE_FORMAT.to_string(),
            version: STATE_VERSION,
            bekker_version: env!("CARGO_PKG_VERSION").to_string(),
            scenario_fingerprint: scenario_fingerprint(&self.scenario),
            scenario: (*self.scenario != *self.built).then(|| (*self.scenario).clone()),
            next_scenario: self.pending.as_deref().cloned(),
            episode_index: self.episode_index,
            has_reset: self.has_reset,
            end_reason: self.ended,
            rng: RngState {
                seed_hex: to_hex(&self.rng.get_seed()),
                stream: self.rng.get_stream(),
                word_pos: self.rng.get_word_pos(),
            },
            episode: randomised.then(|| EpisodeDraw {
                scenario: (*self.episode_scenario).clone(),
                terrain_seed: self.terrain_seed,
            }),
            rover: self.rover.snapshot(),
            start_x_m: self.start_x_m,
            progress: ProgressWindow {
                offsets_m: self.progress_ring.iter().map(|&x| f64::from(x)).collect(),
                head: self.ring_head,
                len: self.ring_len,
            },
            last_torques_nm: self.last_torques,
            measurements: self.measured,
            info: self.last_info,
            observation: self.last_obs[..n].iter().map(|&x| f64::from(x)).collect(),
            base_controller: self.base.as_ref().map(|b| b.state_json()),
        }
    }

    /// Restores a saved state ([`Env::state`] of this env or of another env of the same
    /// scenario). Refuses, leaving the env unchanged, a state of another scenario, one whose
    /// base controller differs, or one that is malformed (wrong sizes, non-finite numbers).
    pub fn set_state(&mut self, state: &EnvState) -> Result<()> {
        let bad = |why: String| Err(CoreError::input("state", why));
        if state.format != STATE_FORMAT || state.version != STATE_VERSION {
            return bad(format!(
                "format {:?} version {} is not {STATE_FORMAT:?} version {STATE_VERSION}",
                state.format, state.version
            ));
        }
        // The scenario the state's episodes start from: this env's, the one it was built with,
        // or a live change of it that the state carries.
        let target = self.state_scenario(state)?;
        let next = match &state.next_scenario {
            Some(sc) => Some(self.live_change(sc)?),
            None => None,
        };
        let target_base = self.terrain_of(&target)?;
        let switching = !Arc::ptr_eq(&target, &self.scenario);
        let n = self.obs_spec.len();
        let cap = self.progress_ring.len();
        let p = &state.progress;
        if state.observation.len() != n {
            return bad(format!(
                "the observation has {} elements, this env's has {n}",
                state.observation.len()
            ));
        }
        if p.offsets_m.len() != cap || p.head >= cap || p.len > cap {
            return bad(format!(
                "the progress window has {} entries (head {}, len {}), this env's has {cap}",
                p.offsets_m.len(),
                p.head,
                p.len
            ));
        }
        let m = &state.measurements;
        // The f32 buffers must hold their values: finite as f32, not only as f64.
        let f32_finite = state
            .observation
            .iter()
            .chain(&p.offsets_m)
            .all(|&x| (x as f32).is_finite());
        if !f32_finite {
            return bad("the observation or progress window holds a value beyond f32".to_string());
        }
        // (The observation and the window passed the f32 check above, which implies this one.)
        let finite = state
            .last_torques_nm
            .iter()
            .chain(&[state.start_x_m])
            .chain(&m.spin_rate_rad_s)
            .chain(&m.torque_nm)
            .chain(&m.slip_estimate)
            .chain(&[
                m.pitch_rad,
                m.pitch_rate_rad_s,
                m.bogie_rad,
                m.speed_estimate_m_s,
                m.commanded_speed_m_s,
            ])
            .all(|x| x.is_finite());
        if !finite {
            return bad("the state holds a non-finite number".to_string());
        }
        if state.base_controller.is_some() != self.base.is_some() {
            return bad(format!(
                "the state {} a base controller, this env {}",
                if state.base_controller.is_some() {
                    "has"
                } else {
                    "has no"
                },
                if self.base.is_some() {
                    "has one"
                } else {
                    "has none"
                },
            ));
        }
        let mut rng = ChaCha8Rng::from_seed(from_hex(&state.rng.seed_hex)?);
        rng.set_stream(state.rng.stream);
        rng.set_word_pos(state.rng.word_pos);
        // The episode's rover: this one, or one rebuilt on the saved draw's terrain.
        let randomised = target.randomization.is_active();
        let rebuilt = match (&state.episode, randomised && state.has_reset) {
            (None, false) if (randomised && self.has_reset) || switching => {
                // A never-reset env's state on an env that has drawn an episode, or a state of
                // another live scenario: the scenario's own rover.
                let sc = &target;
                let rover = Rover::new(sc.rover, target_base.clone(), sc.start_x_m)?;
                let traction = self.traction_for(&rover)?;
                Some((sc.clone(), rover, traction, 0))
            }
            (None, false) => None,
            (Some(draw), true) => {
                let same = *self.episode_scenario == draw.scenario
                    && self.terrain_seed == draw.terrain_seed
                    && self.has_reset;
                if same {
                    None
                } else {
                    draw.scenario.validate()?;
                    let terrain = Self::episode_terrain(
                        &target,
                        &target_base,
                        &draw.scenario,
                        draw.terrain_seed,
                    )?;
                    let rover = Rover::new(draw.scenario.rover, terrain, draw.scenario.start_x_m)?;
                    let traction = self.traction_for(&rover)?;
                    Some((Arc::new(draw.scenario.clone()), rover, traction, draw.terrain_seed))
                }
            }
            (Some(_), false) => return bad("the state has an episode draw, this env's scenario is not randomised (or the state was never reset)".to_string()),
            (None, true) => return bad("the state has no episode draw, this env's scenario is randomised".to_string()),
        };
        let rover = match &rebuilt {
            Some((_, rover, _, _)) => rover,
            None => &self.rover,
        };
        rover.check_snapshot(&state.rover)?;
        let base = match (&self.base, &state.base_controller) {
            (Some(base), Some(saved)) => {
                let mut base = base.clone();
                base.set_state_json(saved)?;
                Some(base)
            }
            _ => None,
        };
        // Everything checked: commit.
        if let Some((episode, rover, traction, terrain_seed)) = rebuilt {
            self.episode_scenario = episode;
            self.rover = rover;
            self.traction = traction;
            self.terrain_seed = terrain_seed;
        } else if !(randomised && state.has_reset) {
            self.episode_scenario = target.clone();
            self.terrain_seed = 0;
        }
        self.scenario = target;
        self.base_terrain = target_base;
        self.pending = next;
        self.pending_terrain = None;
        self.rover.restore(state.rover);
        if base.is_some() {
            self.base = base;
        }
        self.rng = rng;
        self.episode_index = state.episode_index;
        self.has_reset = state.has_reset;
        self.ended = state.end_reason;
        self.start_x_m = state.start_x_m;
        for (o, &x) in self.progress_ring.iter_mut().zip(&p.offsets_m) {
            *o = x as f32;
        }
        self.ring_head = p.head;
        self.ring_len = p.len;
        self.last_torques = state.last_torques_nm;
        self.measured = state.measurements;
        self.last_info = state.info;
        for (o, &x) in self.last_obs.iter_mut().zip(&state.observation) {
            *o = x as f32;
        }
        Ok(())
    }

    /// The scenario a saved state's episodes start from, checked against this env (see
    /// [`Env::set_state`]).
    fn state_scenario(&self, state: &EnvState) -> Result<Arc<ScenarioConfig>> {
        let fingerprint = &state.scenario_fingerprint;
        match &state.scenario {
            Some(sc) if scenario_fingerprint(sc) != *fingerprint => Err(CoreError::input(
                "state",
                "the state's scenario does not match its fingerprint (edited?)",
            )),
            Some(sc) => self.live_change(sc),
            None if *fingerprint == scenario_fingerprint(&self.scenario) => {
                Ok(self.scenario.clone())
            }
            None if *fingerprint == scenario_fingerprint(&self.built) => Ok(self.built.clone()),
            None => Err(CoreError::input(
                "state",
                format!(
                    "the state is of another scenario (fingerprint {fingerprint}; this env's \
                     scenario is {}): restore it on an env built from the same scenario",
                    scenario_fingerprint(&self.built)
                ),
            )),
        }
    }

    /// `sc` as a live change of the scenario this env was built with: shared when it is this
    /// env's current or built scenario, else checked ([`crate::live::check_compatible`]) and
    /// validated.
    fn live_change(&self, sc: &ScenarioConfig) -> Result<Arc<ScenarioConfig>> {
        if *sc == *self.scenario {
            return Ok(self.scenario.clone());
        }
        if *sc == *self.built {
            return Ok(self.built.clone());
        }
        crate::live::check_compatible(&self.built, sc, &self.obs_spec).map_err(|e| {
            CoreError::input(
                "state",
                format!("the state's scenario is not a live change of this env's: {e}"),
            )
        })?;
        sc.validate()?;
        Ok(Arc::new(sc.clone()))
    }

    /// Starts an episode. With `Some(seed)` the env's generator is re-seeded (Gymnasium
    /// semantics); with `None` it continues its stream. Draws the randomised scenario fields and
    /// the terrain seed, places the rover at rest and writes the first observation into `obs`
    /// (length [`VectorSpec::len`] of the observation spec).
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<()> {
        self.check_obs_len(obs)?;
        let mut rng = match seed {
            Some(s) => ChaCha8Rng::seed_from_u64(s),
            None => self.rng.clone(),
        };
        // A pending live change: its scenario, and its terrain when that changed (allocates; only
        // the reset after a change comes here).
        let (scenario, base_terrain) = match &self.pending {
            Some(next) => match &self.pending_terrain {
                Some(terrain) => (next.clone(), terrain.clone()),
                None => (next.clone(), self.terrain_of(next)?),
            },
            None => (self.scenario.clone(), self.base_terrain.clone()),
        };
        let switching = self.pending.is_some();
        if scenario.randomization.is_active() {
            // A new terrain or rover: rebuild (allocates; fixed scenarios never come here). A draw
            // whose fields clash (e.g. a ditch too deep for its drawn width) is redrawn.
            let (episode, rover, traction, terrain_seed) =
                self.draw_episode(&scenario, &base_terrain, &mut rng)?;
            self.rover = rover;
            self.traction = traction;
            self.episode_scenario = episode;
            self.terrain_seed = terrain_seed;
        } else if switching {
            let rover = Rover::new(scenario.rover, base_terrain.clone(), scenario.start_x_m)?;
            self.traction = self.traction_for(&rover)?;
            self.rover = rover;
            self.episode_scenario = scenario.clone();
            self.terrain_seed = 0;
        } else {
            let snapshot = self.rover.snapshot();
            if let Err(e) = self.rover.reset(self.scenario.start_x_m) {
                self.rover.restore(snapshot);
                return Err(e);
            }
        }
        self.rover.set_brakes([false; NUM_WHEELS]);
        // Commit the rest: nothing above touched the episode state.
        if switching {
            self.scenario = scenario;
            self.base_terrain = base_terrain;
            self.pending = None;
            self.pending_terrain = None;
        }
        self.rng = rng;
        if let Some(base) = self.base.as_mut() {
            base.reset();
        }
        self.episode_index += 1;
        self.start_x_m = self.rover.state().pose.x_m;
        self.ring_head = 0;
        self.ring_len = 0;
        self.push_progress(self.start_x_m);
        self.last_torques = [0.0; NUM_WHEELS];
        self.ended = EndReason::Running;
        self.has_reset = true;
        let needed = needed_slip(&self.traction, &self.rover.outputs().wheels);
        self.last_info = self.info_now(RewardTerms::default(), needed, EpisodeStats::default());
        let clipped = self.write_observation(obs);
        self.last_info.obs_clipped = clipped;
        self.last_info.episode.obs_clipped = u64::from(clipped);
        Ok(())
    }

    /// Draws a randomised episode: the scenario's ranges (uniform, lo + u (hi − lo)), the terrain
    /// seed, the terrain, the rover placed at rest and its traction tables (the current ones when
    /// the soils and the wheel are unchanged). Up to [`MAX_DRAWS`] draws, for ranges whose fields
    /// constrain each other; the last error if none builds.
    #[allow(clippy::type_complexity)]
    fn draw_episode(
        &self,
        scenario: &ScenarioConfig,
        base_terrain: &Arc<Terrain>,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Arc<ScenarioConfig>, Rover, Arc<[TractionTable]>, u64)> {
        let randomization = &scenario.randomization;
        let mut last_error = None;
        for _ in 0..MAX_DRAWS {
            let attempt = scenario
                .sample(|lo, hi| lo + rng.random::<f64>() * (hi - lo))
                .and_then(|episode| {
                    let terrain_seed = if randomization.terrain_seed {
                        rng.random::<u64>()
                    } else {
                        0
                    };
                    let terrain =
                        Self::episode_terrain(scenario, base_terrain, &episode, terrain_seed)?;
                    let rover = Rover::new(episode.rover, terrain, episode.start_x_m)?;
                    let traction = self.traction_for(&rover)?;
                    Ok((Arc::new(episode), rover, traction, terrain_seed))
                });
            match attempt {
                Ok(done) => return Ok(done),
                Err(e) => last_error = Some(e),
            }
        }
        Err(last_error.unwrap_or_else(|| CoreError::config("randomization", "no draw")))
    }

    /// The traction tables of `rover`: the current ones when its soils, wheel and load are
    /// those of the current rover (building them is the dear part of a randomised reset).
    fn traction_for(&self, rover: &Rover) -> Result<Arc<[TractionTable]>> {
        let (a, b) = (rover.config(), self.rover.config());
        let same_models = a.wheel == b.wheel
            && a.side_mass_kg() * a.gravity_m_s2 == b.side_mass_kg() * b.gravity_m_s2
            && rover.terrain().soils() == self.rover.terrain().soils();
        if same_models {
            Ok(self.traction.clone())
        } else {
            traction_tables(rover)
        }
    }

    /// The episode's terrain for a randomised draw: rebuilt when the draw touches the terrain,
    /// else the one built at construction.
    fn episode_terrain(
        scenario: &ScenarioConfig,
        base_terrain: &Arc<Terrain>,
        episode: &ScenarioConfig,
        terrain_seed: u64,
    ) -> Result<Arc<Terrain>> {
        if scenario.terrain_per_episode() {
            Ok(Arc::new(episode.terrain.build(terrain_seed)?))
        } else {
            Ok(base_terrain.clone())
        }
    }

    /// The seed-0 terrain of `scenario`: the current one when its terrain section is unchanged.
    fn terrain_of(&self, scenario: &ScenarioConfig) -> Result<Arc<Terrain>> {
        if scenario.terrain == self.scenario.terrain {
            Ok(self.base_terrain.clone())
        } else {
            Ok(Arc::new(scenario.terrain.build(0)?))
        }
    }

    fn check_obs_len(&self, obs: &[f32]) -> Result<()> {
        if obs.len() == self.obs_spec.len() {
            Ok(())
        } else {
            Err(CoreError::input(
                "obs",
                format!(
                    "buffer has {} elements, the observation has {}",
                    obs.len(),
                    self.obs_spec.len()
                ),
            ))
        }
    }

    /// Checks an action: three finite values.
    pub fn check_action(action: &[f64]) -> Result<()> {
        if action.len() != NUM_WHEELS {
            return Err(CoreError::input(
                "action",
                format!(
                    "has {} elements, expected {NUM_WHEELS} (one per wheel)",
                    action.len()
                ),
            ));
        }
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(CoreError::input(
                "action",
                format!("element {i} is {} (must be finite)", action[i]),
            ));
        }
        Ok(())
    }

    /// Advances one env step. Writes the observation into `obs` and returns (reward, terminated,
    /// truncated). Errors (a bad action, a step before reset or after the episode ended, a
    /// diverged simulation) leave the env unchanged.
    pub fn step(&mut self, action: &[f64], obs: &mut [f32]) -> Result<(f64, bool, bool)> {
        Self::check_action(action)?;
        self.check_obs_len(obs)?;
        if !self.has_reset {
            return Err(CoreError::input("step", "call reset before the first step"));
        }
        if self.ended != EndReason::Running {
            return Err(CoreError::input(
                "step",
                format!("the episode has ended ({}); call reset", self.ended.name()),
            ));
        }
        let sc = Arc::clone(&self.episode_scenario);
        let limit = sc.rover.motor_torque_limit_nm;
        let dt = sc.control_dt_s();
        let base = match self.base.as_mut() {
            Some(base) => base.torques(&ControlInput {
                measured: &self.measured,
                privileged: self.rover.outputs(),
                rover: &sc.rover,
                models: self.rover.models(),
                dt_s: dt,
            }),
            None => [0.0; NUM_WHEELS],
        };
        let mut torques = [0.0; NUM_WHEELS];
        for i in 0..NUM_WHEELS {
            torques[i] = (base[i] + action[i].clamp(-1.0, 1.0) * limit).clamp(-limit, limit);
        }
        // On a simulation error, put the rover back so the env is unchanged.
        let snapshot = self.rover.snapshot();
        let e_before = snapshot.state.energy.positive_j;
        for _ in 0..sc.control.substeps {
            if let Err(e) = self.rover.step(&torques, sc.control.physics_dt_s) {
                self.rover.restore(snapshot);
                if let Some(base) = self.base.as_mut() {
                    base.undo();
                }
                return Err(e);
            }
        }
        // Observation, reward, info and the controllers all see the end-of-step state.
        self.rover.refresh_outputs();
        self.last_torques = [0, 1, 2].map(|i| self.rover.outputs().wheels[i].motor_torque_nm);
        let state = *self.rover.state();
        self.push_progress(state.pose.x_m);

        let ep = &sc.episode;
        let distance = state.pose.x_m - self.start_x_m;
        let reason = if distance >= ep.goal_distance_m {
            EndReason::Goal
        } else if state.pose.pitch_rad.abs() > ep.tipover_pitch_deg.to_radians() {
            EndReason::TipOver
        } else if self.immobilised() {
            EndReason::Immobilised
        } else if state.time_s >= ep.time_limit_s - 1e-9 {
            EndReason::TimeLimit
        } else {
            EndReason::Running
        };

        let wheels = self.rover.outputs().wheels;
        let needed = needed_slip(&self.traction, &wheels);
        let furthest_before = self.last_info.episode.furthest_m;
        let furthest = furthest_before.max(distance);
        let slides = Slides::of(&wheels, needed, sc.rover.wheel.radius_m, dt);
        let terms = reward_terms(
            &sc.reward,
            &StepOutcome {
                furthest_before_m: furthest_before,
                furthest_after_m: furthest,
                energy_j: state.energy.positive_j - e_before,
                slides,
                end: reason,
                goal_distance_m: ep.goal_distance_m,
                commanded_speed_m_s: sc.control.commanded_speed_m_s,
                dt_s: dt,
                weight_n: sc.rover.side_mass_kg() * sc.rover.gravity_m_s2,
            },
        );
        let mut stats = self.last_info.episode;
        stats.push(&StepRecord {
            terms,
            time_s: state.time_s,
            furthest_m: furthest,
            energy_j: state.energy.positive_j,
            slips: wheels.map(|w| w.slip),
            needed_slip: needed,
            max_torque_per_load_m: wheels
                .iter()
                .filter(|w| w.contacts > 0 && w.normal_load_n > 0.0)
                .map(|w| w.motor_torque_nm.abs() / w.normal_load_n)
                .fold(0.0, f64::max),
            slides,
            reached_goal: reason == EndReason::Goal,
        });
        self.ended = reason;
        self.last_info = self.info_now(terms, needed, stats);
        let clipped = self.write_observation(obs);
        self.last_info.obs_clipped = clipped;
        self.last_info.episode.obs_clipped += u64::from(clipped);
        Ok((
            terms.total(),
            reason.is_terminal(),
            reason == EndReason::TimeLimit,
        ))
    }

    fn push_progress(&mut self, x: f64) {
        let cap = self.progress_ring.len();
        self.progress_ring[self.ring_head] = (x - self.start_x_m) as f32;
        self.ring_head = (self.ring_head + 1) % cap;
        self.ring_len = (self.ring_len + 1).min(cap);
    }

    /// True when the ring is full (the window has elapsed) and the rover advanced less than the
    /// immobile distance over it.
    fn immobilised(&self) -> bool {
        let cap = self.progress_ring.len();
        if self.ring_len < cap {
            return false;
        }
        let newest = f64::from(self.progress_ring[(self.ring_head + cap - 1) % cap]);
        let oldest = f64::from(self.progress_ring[self.ring_head % cap]);
        newest - oldest < self.episode_scenario.episode.immobile_distance_m
    }

    fn info_now(&self, terms: RewardTerms, needed_slip: f64, episode: EpisodeStats) -> StepInfo {
        let s = self.rover.state();
        let o = self.rover.outputs();
        StepInfo {
            reward_terms: terms,
            slips: o.wheels.map(|w| w.slip),
            needed_slip,
            normal_loads_n: o.wheels.map(|w| w.normal_load_n),
            torques_nm: self.last_torques,
            energy_j: s.energy.positive_j,
            energy_absolute_j: s.energy.absolute_j,
            distance_m: s.pose.x_m - self.start_x_m,
            time_s: s.time_s,
            body_speed_m_s: o.body_speed_m_s,
            obs_clipped: 0,
            end_reason: self.ended,
            episode,
        }
    }

    /// Writes the observation of the current state into `obs` and keeps its measured part (in
    /// physical units, as clipped) for the controllers; returns the number of clipped components.
    fn write_observation(&mut self, obs: &mut [f32]) -> u32 {
        let sc = &self.episode_scenario;
        let noise = sc.observation.noise;
        let o = *self.rover.outputs();
        let r = sc.rover.wheel.radius_m;
        let eps = sc.rover.slip_velocity_epsilon_m_s;
        let rng = &mut self.rng;
        let mut gauss = |sd: f64| {
            if sd > 0.0 {
                sd * standard_normal(rng)
            } else {
                0.0
            }
        };
        let spin = o.wheels.map(|w| w.spin_rate_rad_s);
        let spin_meas = spin.map(|w| w + gauss(noise.spin_rate_rad_s));
        let speed = o.body_speed_m_s + gauss(noise.speed_m_s);
        let pitch = o.pitch_rad + gauss(noise.angle_rad);
        let pitch_rate = o.pitch_rate_rad_s + gauss(noise.pitch_rate_rad_s);
        let bogie = o.bogie_rad + gauss(noise.angle_rad);
        let mut v = [0.0f64; MAX_OBS];
        v[0..3].copy_from_slice(&spin_meas);
        v[3..6].copy_from_slice(&self.last_torques);
        v[6] = pitch;
        v[7] = pitch_rate;
        v[8] = bogie;
        v[9] = speed;
        for i in 0..NUM_WHEELS {
            // The link's own rotation is not known to this estimate: rω with the motor-side rate.
            let rim = r * spin_meas[i];
            v[10 + i] = ((rim - speed) / rim.abs().max(speed.abs()).max(eps)).clamp(-1.0, 1.0);
        }
        v[13] = sc.control.commanded_speed_m_s;
        let mut k = BASE_OBS;
        let p = sc.observation.privileged;
        let mut put = |x: f64| {
            v[k] = x;
            k += 1;
        };
        if p.normal_loads {
            o.wheels.iter().for_each(|w| put(w.normal_load_n));
        }
        if p.true_slips {
            o.wheels.iter().for_each(|w| put(w.slip));
        }
        if p.sinkages {
            o.wheels.iter().for_each(|w| put(w.sinkage_m));
        }
        if p.terrain_slopes {
            o.wheels.iter().for_each(|w| put(w.contact_angle_rad));
        }
        if p.soil {
            let axle_x = self.rover.axle_positions()[1][0];
            let terrain = self.rover.terrain();
            let soil = terrain.soils()[terrain.soil_index(axle_x)];
            put(soil.cohesion_pa);
            put(soil.friction_angle_rad());
            put(soil.shear_modulus_m);
        }
        let n = self.obs_spec.len();
        let clipped = self.obs_spec.emit(&mut v[..n], obs);
        self.last_obs[..n].copy_from_slice(obs);
        self.measured = Measurements::from_vector(&std::array::from_fn(|i| v[i]));
        clipped
    }
}

/// A standard normal draw (Box–Muller on the env's generator: deterministic and allocation-free).
fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
