//! The batched vector environment (docs/environments.md): N sub-envs of one scenario stepped in parallel on
//! the vector env's own rayon pool, writing into buffers allocated once.
//!
//! Autoreset follows Gymnasium 1.x (`gymnasium.vector.AutoresetMode`):
//! - `NextStep` (Gymnasium's default): a sub-env that ends at step t returns its final observation
//!   at t; at step t + 1 its action is ignored, it is reset, and it returns the reset observation
//!   with reward 0 and both flags false.
//! - `SameStep` (what Stable-Baselines3 expects): a sub-env that ends at step t is reset within
//!   step t; the returned observation is the reset one, the final observation and info are kept
//!   ([`VecEnv::final_observations`], [`VecEnv::final_info`], flagged by
//!   [`VecEnv::has_final`]); reward and flags are those of the final step.
//! - `Disabled`: nothing resets by itself. A sub-env whose episode has ended is frozen and costs no
//!   physics: its action is ignored, its observation and info stay the final ones, its reward is
//!   0 and its terminated/truncated flags stay as they were at the end, until it is reset through
//!   [`VecEnv::reset`] with a mask. (An evaluation steps every sub-env until all have ended.)
//!
//! Errors are per sub-env: a sub-env whose step diverges (a [`CoreError::Diverged`]) is ended
//! at that step as truncated, with [`EndReason::Error`] and its error kept
//! ([`VecEnv::error`]); the batch carries on.
//!
//! Sub-env i is seeded with `seed + i`, so its trajectory does not depend on N or on the number of
//! threads: results are bit-identical for any thread count. A step allocates nothing (for
//! scenarios without per-reset randomisation; a randomised autoreset rebuilds its terrain).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::iter::Either;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::control::Controller;
use crate::env::{
    EndReason, Env, StepInfo, VectorSpec, action_spec, estimated_env_bytes, observation_spec,
};
use crate::error::{CoreError, Result};
use crate::rover::NUM_WHEELS;
use crate::scenario::ScenarioConfig;
use crate::state::EnvState;

/// The `format` field of a saved vector env state.
pub const VEC_STATE_FORMAT: &str = "bekker-vec-env-state";

/// The largest memory a vector env's sub-envs may hold together, bytes (2 GiB): `num_envs`
/// times [`estimated_env_bytes`] is checked against it before
/// anything is allocated.
pub const MAX_VEC_ENV_BYTES: usize = 2 << 30;

/// A saved vector env state ([`VecEnv::full_state`]): each sub-env's [`EnvState`] and the last
/// step's rewards and flags.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VecEnvState {
    /// Always [`VEC_STATE_FORMAT`].
    pub format: String,
    /// [`crate::state::STATE_VERSION`] of the build that saved it.
    pub version: u32,
    /// The vector env's autoreset mode.
    pub autoreset_mode: AutoresetMode,
    /// Whether it has been reset.
    pub has_reset: bool,
    /// Each sub-env's state.
    pub envs: Vec<EnvState>,
    /// The last step's rewards.
    pub rewards: Vec<f64>,
    /// The last step's terminated flags.
    pub terminated: Vec<bool>,
    /// The last step's truncated flags.
    pub truncated: Vec<bool>,
}

/// Gymnasium's autoreset modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AutoresetMode {
    /// Reset at the step after the end (Gymnasium's default).
    #[default]
    NextStep,
    /// Reset within the step that ends, keeping the final observation and info.
    SameStep,
    /// No automatic reset.
    Disabled,
}

/// What each sub-env did in the last call, besides the flat buffers.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Slot {
    /// SAME_STEP: this step ended an episode; the final observation/info are kept.
    pub(crate) has_final: bool,
}

/// How a reset seeds the sub-envs.
#[derive(Debug, Clone, Copy)]
enum Seeds<'a> {
    /// Sub-env i gets seed + i (None: continue each stream).
    Consecutive(Option<u64>),
    /// Sub-env i gets its own seed.
    Each(&'a [u64]),
}

/// Where one sub-env's step writes its results: a row of the vector env's buffers (the
/// synchronous step) or an in-flight sub-env's own (the asynchronous one, [`crate::vec_async`]).
pub(crate) struct SubEnvOut<'a> {
    pub(crate) obs: &'a mut [f32],
    pub(crate) reward: &'a mut f64,
    pub(crate) terminated: &'a mut bool,
    pub(crate) truncated: &'a mut bool,
    pub(crate) error: &'a mut Option<CoreError>,
    pub(crate) has_final: &'a mut bool,
    /// SAME_STEP: where the final observation and info go (None in the other modes).
    pub(crate) finals: Option<(&'a mut [f32], &'a mut StepInfo)>,
}

/// One sub-env's step with its `action`, under the autoreset `mode` (the module docs): the one
/// function both the synchronous and the asynchronous step run, so that a sub-env's trajectory is
/// the same whichever steps it.
pub(crate) fn step_sub_env(mode: AutoresetMode, env: &mut Env, action: &[f64], out: SubEnvOut<'_>) {
    let SubEnvOut {
        obs,
        reward,
        terminated: term,
        truncated: trunc,
        error: err,
        has_final,
        mut finals,
    } = out;
    *err = None;
    *has_final = false;
    let running = env.end_reason() == EndReason::Running;
    if mode == AutoresetMode::Disabled && !running {
        // Frozen until reset: no physics, reward 0, the end's flags kept.
        *reward = 0.0;
        return;
    }
    if !running {
        // NEXT_STEP: the episode ended at the previous step (SAME_STEP: an autoreset that
        // failed, or a restored state that had ended).
        *reward = 0.0;
        *term = false;
        *trunc = false;
        if let Err(e) = env.reset(None, obs) {
            *trunc = true;
            *err = Some(e);
        }
        return;
    }
    let ended = match env.step(action, obs) {
        Ok((r, te, tr)) => {
            *reward = r;
            *term = te;
            *trunc = tr;
            te || tr
        }
        Err(e) => {
            // The sub-env is unchanged by the failed step: end it there.
            env.end_with_error();
            obs.copy_from_slice(env.last_observation());
            *reward = 0.0;
            *term = false;
            *trunc = true;
            *err = Some(e);
            true
        }
    };
    if ended && mode == AutoresetMode::SameStep {
        if let Some((final_obs, final_info)) = finals.as_mut() {
            final_obs.copy_from_slice(obs);
            **final_info = *env.info();
        }
        *has_final = true;
        if let Err(e) = env.reset(None, obs) {
            err.get_or_insert(e);
        }
    }
}

/// N sub-envs of one scenario.
#[derive(Debug)]
pub struct VecEnv {
    /// The sub-envs (empty while the asynchronous API holds them: [`crate::vec_async`]).
    pub(crate) envs: Vec<Env>,
    /// The scenario the vector env was built with (its spaces and buffers follow it).
    scenario: Arc<ScenarioConfig>,
    /// The observation and action layouts of every sub-env.
    specs: (Arc<VectorSpec>, Arc<VectorSpec>),
    pub(crate) pool: Arc<rayon::ThreadPool>,
    pub(crate) mode: AutoresetMode,
    pub(crate) obs_dim: usize,
    pub(crate) obs: Vec<f32>,
    /// SAME_STEP only (empty otherwise, to keep a sub-env small): the final observations and
    /// infos of the episodes that ended in the last step.
    pub(crate) final_obs: Vec<f32>,
    pub(crate) final_infos: Vec<StepInfo>,
    pub(crate) rewards: Vec<f64>,
    pub(crate) terminated: Vec<bool>,
    pub(crate) truncated: Vec<bool>,
    pub(crate) slots: Vec<Slot>,
    /// Per-sub-env error of the last parallel call (kept allocated).
    pub(crate) errors: Vec<Option<CoreError>>,
    pub(crate) has_reset: bool,
    /// The asynchronous API's sub-envs, queues and worker ([`crate::vec_async`]).
    pub(crate) asynchronous: crate::vec_async::AsyncParts,
    /// Wall time spent in the parallel section of [`VecEnv::step`] since construction.
    step_time: std::time::Duration,
}

impl VecEnv {
    /// `num_envs` sub-envs of a `torque`-mode `scenario` on a pool of `num_threads` threads (0: one
    /// per core).
    pub fn new(
        scenario: ScenarioConfig,
        num_envs: usize,
        num_threads: usize,
        mode: AutoresetMode,
    ) -> Result<Self> {
        Self::build(scenario, num_envs, num_threads, mode, None)
    }

    /// As [`VecEnv::new`] for a `residual`-mode scenario: every sub-env gets its own copy of
    /// `base` as its base controller.
    pub fn with_base_controller(
        scenario: ScenarioConfig,
        num_envs: usize,
        num_threads: usize,
        mode: AutoresetMode,
        base: &dyn Controller,
    ) -> Result<Self> {
        Self::build(scenario, num_envs, num_threads, mode, Some(base))
    }

    fn build(
        scenario: ScenarioConfig,
        num_envs: usize,
        num_threads: usize,
        mode: AutoresetMode,
        base: Option<&dyn Controller>,
    ) -> Result<Self> {
        if num_envs == 0 || num_envs > 1_000_000 {
            return Err(CoreError::config(
                "num_envs",
                format!("{num_envs} is out of range: allowed [1, 1000000]"),
            ));
        }
        if num_threads > 1024 {
            return Err(CoreError::config(
                "num_threads",
                format!("{num_threads} is out of range: allowed [0, 1024] (0 = one per core)"),
            ));
        }
        scenario.validate()?;
        let per_env = estimated_env_bytes(&scenario)?;
        let total = per_env as f64 * num_envs as f64;
        if total > MAX_VEC_ENV_BYTES as f64 {
            return Err(CoreError::config(
                "num_envs",
                format!(
                    "{num_envs} sub-envs of ≈ {per_env} bytes each (episode.immobile_time_s sets \
                     the immobilised window's size; a scenario that draws its terrain per episode, \
                     terrain.* and randomization, builds one per sub-env) need ≈ {:.2} GiB; at \
                     most {} GiB are allowed",
                    total / f64::from(1u32 << 30),
                    MAX_VEC_ENV_BYTES >> 30
                ),
            ));
        }
        let scenario = Arc::new(scenario);
        // One terrain for all: immutable and shared.
        let terrain = Arc::new(scenario.terrain.build(0)?);
        // One copy of the specs for all (they hold strings: a few KiB per sub-env otherwise).
        let specs = (
            Arc::new(observation_spec(&scenario)),
            Arc::new(action_spec(&scenario)),
        );
        // Every sub-env starts as a copy of the first: they share the specs and the wheel–soil
        // models, and the rover is placed once.
        let first = Env::with_shared(
            scenario.clone(),
            terrain.clone(),
            base.map(|b| b.boxed_clone()),
            specs.clone(),
        )?;
        let mut envs = Vec::new();
        envs.try_reserve_exact(num_envs).map_err(|e| {
            CoreError::config(
                "num_envs",
                format!("cannot allocate {num_envs} sub-envs: {e}"),
            )
        })?;
        envs.extend(std::iter::repeat_n(first, num_envs));
        let obs_dim = envs[0].observation_spec().len();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(num_threads)
            .thread_name(|i| format!("bekker-vec-{i}"))
            .build()
            .map_err(|e| CoreError::config("num_threads", format!("cannot start the pool: {e}")))?;
        Ok(Self {
            envs,
            scenario,
            specs,
            pool: Arc::new(pool),
            mode,
            obs_dim,
            obs: vec![0.0; num_envs * obs_dim],
            final_obs: if mode == AutoresetMode::SameStep {
                vec![0.0; num_envs * obs_dim]
            } else {
                Vec::new()
            },
            final_infos: if mode == AutoresetMode::SameStep {
                vec![StepInfo::default(); num_envs]
            } else {
                Vec::new()
            },
            rewards: vec![0.0; num_envs],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
            slots: vec![Slot::default(); num_envs],
            errors: vec![None; num_envs],
            has_reset: false,
            asynchronous: crate::vec_async::AsyncParts::default(),
            step_time: std::time::Duration::ZERO,
        })
    }

    /// Number of sub-envs.
    pub fn num_envs(&self) -> usize {
        self.rewards.len()
    }

    /// Threads of the pool.
    pub fn num_threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// The autoreset mode.
    pub fn autoreset_mode(&self) -> AutoresetMode {
        self.mode
    }

    /// The observation layout (of each sub-env).
    pub fn observation_spec(&self) -> &VectorSpec {
        &self.specs.0
    }

    /// The action layout (of each sub-env).
    pub fn action_spec(&self) -> &VectorSpec {
        &self.specs.1
    }

    /// The scenario the vector env was built with (a sub-env's own, changed live:
    /// [`Env::scenario`] of [`VecEnv::env`], or [`VecEnv::get_attr`]).
    pub fn scenario(&self) -> &ScenarioConfig {
        &self.scenario
    }

    /// Wall time spent stepping the sub-envs (the parallel section of [`VecEnv::step`]: physics,
    /// rewards, observations, autoresets) since construction, s. What a caller measures beyond it
    /// is the cost of getting there (argument checks, bindings, Python).
    pub fn step_seconds(&self) -> f64 {
        self.step_time.as_secs_f64()
    }

    /// Runs `f` on the vector env's thread pool (for work over the sub-envs done beside the step,
    /// such as computing their policies' actions in parallel).
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        self.pool.install(f)
    }

    /// Sub-env `i` (read-only; None out of range, or while an asynchronous send holds it).
    pub fn env(&self, i: usize) -> Option<&Env> {
        if self.asynchronous.is_active() {
            self.asynchronous.env(i)
        } else {
            self.envs.get(i)
        }
    }

    /// Observations, N × obs_dim, row-major.
    pub fn observations(&self) -> &[f32] {
        &self.obs
    }

    /// Rewards of the last step.
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }

    /// Terminated flags of the last step.
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }

    /// Truncated flags of the last step.
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }

    /// Info of sub-env `i` for the last call (after a SAME_STEP reset: the reset's info).
    pub fn info(&self, i: usize) -> Option<&StepInfo> {
        self.env(i).map(|e| e.info())
    }

    /// SAME_STEP: whether sub-env `i` ended in the last step (its final observation/info kept).
    pub fn has_final(&self, i: usize) -> bool {
        self.slots.get(i).is_some_and(|s| s.has_final)
    }

    /// SAME_STEP: final observations, N × obs_dim (rows valid where [`Self::has_final`]; empty in
    /// the other modes).
    pub fn final_observations(&self) -> &[f32] {
        &self.final_obs
    }

    /// SAME_STEP: final info of sub-env `i` (valid where [`Self::has_final`]; None in the other
    /// modes).
    pub fn final_info(&self, i: usize) -> Option<&StepInfo> {
        self.final_infos.get(i)
    }

    /// Resets the sub-envs selected by `mask` (all when `None`); sub-env i is seeded with
    /// `seed + i` when a seed is given. The first reset without a seed uses seed 0 (so the
    /// sub-envs differ; callers wanting fresh entropy pass their own seed, as the Python class
    /// does); later ones continue each sub-env's stream. Rewards and flags of reset sub-envs are
    /// cleared, and so is every sub-env's final observation/info.
    pub fn reset(&mut self, seed: Option<u64>, mask: Option<&[bool]>) -> Result<()> {
        self.reset_with(Seeds::Consecutive(seed), mask, None)
    }

    /// As [`Self::reset`], with sub-env i seeded `seeds[i]` (any values, repeats allowed: two
    /// sub-envs given one seed run the same episode, as antithetic rollouts want).
    pub fn reset_seeds(&mut self, seeds: &[u64], mask: Option<&[bool]>) -> Result<()> {
        self.check_seeds(seeds)?;
        self.reset_with(Seeds::Each(seeds), mask, None)
    }

    /// As [`Self::reset`] (with `seeds`: [`Self::reset_seeds`]), checking `cancel` before each
    /// sub-env's reset: once it is set, every sub-env reset so far is put back as it was and the
    /// call fails with [`CoreError::Interrupted`], changing nothing. (A backup of each sub-env is
    /// kept while it resets: for the long resets of randomised scenarios and large batches.)
    pub fn reset_cancellable(
        &mut self,
        seed: Option<u64>,
        seeds: Option<&[u64]>,
        mask: Option<&[bool]>,
        cancel: &AtomicBool,
    ) -> Result<()> {
        match seeds {
            Some(all) => {
                self.check_seeds(all)?;
                self.reset_with(Seeds::Each(all), mask, Some(cancel))
            }
            None => self.reset_with(Seeds::Consecutive(seed), mask, Some(cancel)),
        }
    }

    fn check_seeds(&self, seeds: &[u64]) -> Result<()> {
        if seeds.len() != self.num_envs() {
            return Err(CoreError::input(
                "seeds",
                format!(
                    "has {} elements, expected num_envs = {}",
                    seeds.len(),
                    self.num_envs()
                ),
            ));
        }
        Ok(())
    }

    fn reset_with(
        &mut self,
        seeds: Seeds<'_>,
        mask: Option<&[bool]>,
        cancel: Option<&AtomicBool>,
    ) -> Result<()> {
        self.sync_call("reset", |s| s.reset_sync(seeds, mask, cancel))
    }

    fn reset_sync(
        &mut self,
        seeds: Seeds<'_>,
        mask: Option<&[bool]>,
        cancel: Option<&AtomicBool>,
    ) -> Result<()> {
        let n = self.envs.len();
        if let Some(m) = mask
            && m.len() != n
        {
            return Err(CoreError::input(
                "mask",
                format!("has {} elements, expected num_envs = {n}", m.len()),
            ));
        }
        if !self.has_reset && mask.is_some_and(|m| !m.iter().all(|&b| b)) {
            return Err(CoreError::input(
                "mask",
                "the first reset must reset every sub-env",
            ));
        }
        let seeds = match seeds {
            Seeds::Consecutive(None) if !self.has_reset => Seeds::Consecutive(Some(0)),
            other => other,
        };
        if let Seeds::Consecutive(Some(s)) = seeds
            && s.checked_add(n as u64 - 1).is_none()
        {
            return Err(CoreError::input(
                "seed",
                format!("{s} + {} (the last sub-env's seed) overflows u64", n - 1),
            ));
        }
        // What a cancelled reset puts back: the flat buffers now, each sub-env as it resets.
        let saved = cancel.map(|_| {
            (
                self.slots.clone(),
                self.rewards.clone(),
                self.terminated.clone(),
                self.truncated.clone(),
            )
        });
        let mut backups: Vec<Option<Env>> = Vec::new();
        if cancel.is_some() {
            backups.resize_with(n, || None);
        }
        for slot in &mut self.slots {
            slot.has_final = false;
        }
        let d = self.obs_dim;
        let errors = &mut self.errors;
        let backup_slots = if cancel.is_some() {
            Either::Left(backups.par_iter_mut().map(Some))
        } else {
            Either::Right((0..n).into_par_iter().map(|_| None))
        };
        self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(self.obs.par_chunks_mut(d))
                .zip(self.slots.par_iter_mut())
                .zip(self.rewards.par_iter_mut())
                .zip(self.terminated.par_iter_mut())
                .zip(self.truncated.par_iter_mut())
                .zip(errors.par_iter_mut())
                .zip(backup_slots)
                .enumerate()
                .for_each(
                    |(i, (((((((env, obs), slot), reward), term), trunc), err), backup))| {
                        if mask.is_some_and(|m| !m[i]) {
                            *err = None;
                            return;
                        }
                        if let Some(backup) = backup {
                            if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                                *err = None;
                                return;
                            }
                            *backup = Some(env.clone());
                        }
                        let sub_seed = match seeds {
                            Seeds::Consecutive(seed) => seed.map(|s| s + i as u64),
                            Seeds::Each(all) => Some(all[i]),
                        };
                        *err = env.reset(sub_seed, obs).err();
                        *slot = Slot::default();
                        *reward = 0.0;
                        *term = false;
                        *trunc = false;
                    },
                );
        });
        if let (Some(cancel), Some((slots, rewards, terminated, truncated))) = (cancel, saved)
            && cancel.load(Ordering::Relaxed)
        {
            for (i, backup) in backups.into_iter().enumerate() {
                if let Some(env) = backup {
                    self.obs[i * d..(i + 1) * d].copy_from_slice(env.last_observation());
                    self.envs[i] = env;
                }
            }
            self.slots = slots;
            self.rewards = rewards;
            self.terminated = terminated;
            self.truncated = truncated;
            self.errors.iter_mut().for_each(|e| *e = None);
            return Err(CoreError::Interrupted);
        }
        self.first_error()?;
        self.has_reset = true;
        Ok(())
    }

    /// Steps every sub-env with its row of `actions` (N × 3, row-major, each in [−1, 1]).
    ///
    /// Every action is checked before anything is stepped: a wrong length, a NaN or inf or a step
    /// before the first reset is an error that changes nothing. (DISABLED: ended sub-envs are
    /// frozen, see the module docs.) A sub-env's own failure is not an error of the call: a
    /// sub-env whose step diverges is ended there ([`EndReason::Error`], truncated, reward 0, its
    /// observation and state those before the step) and autoreset like any ended episode; the
    /// others' results are returned as usual. [`VecEnv::error`] gives each sub-env's error.
    pub fn step(&mut self, actions: &[f64]) -> Result<()> {
        self.sync_call("step", |s| s.step_sync(actions))
    }

    fn step_sync(&mut self, actions: &[f64]) -> Result<()> {
        let n = self.envs.len();
        if actions.len() != n * NUM_WHEELS {
            return Err(CoreError::input(
                "actions",
                format!(
                    "has {} elements, expected num_envs × 3 = {}",
                    actions.len(),
                    n * NUM_WHEELS
                ),
            ));
        }
        if let Some(k) = actions.iter().position(|a| !a.is_finite()) {
            return Err(CoreError::input(
                "actions",
                format!(
                    "sub-env {} wheel {} is {} (must be finite)",
                    k / NUM_WHEELS,
                    k % NUM_WHEELS,
                    actions[k]
                ),
            ));
        }
        if !self.has_reset {
            return Err(CoreError::input("step", "call reset before the first step"));
        }
        if let Some(i) = self.envs.iter().position(|e| !e.has_reset()) {
            return Err(CoreError::input(
                "step",
                format!(
                    "sub-env {i} has never been reset (a restored state of a fresh env): reset it \
                     (with a mask) before stepping"
                ),
            ));
        }
        let d = self.obs_dim;
        let mode = self.mode;
        let errors = &mut self.errors;
        let started = std::time::Instant::now();
        // Where a SAME_STEP sub-env keeps its final observation and info (nowhere in the others).
        let finals = if mode == AutoresetMode::SameStep {
            Either::Left(
                self.final_obs
                    .par_chunks_mut(d)
                    .zip(self.final_infos.par_iter_mut())
                    .map(Some),
            )
        } else {
            Either::Right((0..n).into_par_iter().map(|_| None))
        };
        self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(self.obs.par_chunks_mut(d))
                .zip(finals)
                .zip(self.slots.par_iter_mut())
                .zip(self.rewards.par_iter_mut())
                .zip(self.terminated.par_iter_mut())
                .zip(self.truncated.par_iter_mut())
                .zip(errors.par_iter_mut())
                .zip(actions.par_chunks(NUM_WHEELS))
                .for_each(
                    |((((((((env, obs), finals), slot), reward), term), trunc), err), action)| {
                        step_sub_env(
                            mode,
                            env,
                            action,
                            SubEnvOut {
                                obs,
                                reward,
                                terminated: term,
                                truncated: trunc,
                                error: err,
                                has_final: &mut slot.has_final,
                                finals,
                            },
                        );
                    },
                );
        });
        self.step_time += started.elapsed();
        Ok(())
    }

    /// The error of sub-env `i` in the last [`VecEnv::step`], if it had one: its step diverged
    /// (it was ended there, [`EndReason::Error`], truncated, reward 0, its observation the one
    /// before the step) or its autoreset failed (it stays ended and is reset again at the next
    /// step).
    pub fn error(&self, i: usize) -> Option<&CoreError> {
        self.errors.get(i).and_then(Option::as_ref)
    }

    /// The saved state of sub-env `i` ([`Env::state`]).
    pub fn state(&self, i: usize) -> Result<EnvState> {
        self.check_index(i)?;
        self.env(i).map(Env::state).ok_or_else(|| {
            CoreError::input(
                "index",
                format!("sub-env {i} is in flight (sent, not yet received): recv it first"),
            )
        })
    }

    /// Restores sub-env `i` from a saved state ([`Env::set_state`]: one of this scenario, from a
    /// sub-env of a vector env or a single env). Its observation row becomes the state's, its
    /// reward 0 and its flags those of the state's end; a state whose episode has ended is reset
    /// at the next step (except with DISABLED, where it stays frozen). On error nothing changes.
    pub fn set_state(&mut self, i: usize, state: &EnvState) -> Result<()> {
        self.check_index(i)?;
        self.sync_call("set_state", |s| s.set_state_sync(i, state))
    }

    fn set_state_sync(&mut self, i: usize, state: &EnvState) -> Result<()> {
        let env = &mut self.envs[i];
        env.set_state(state)?;
        let d = self.obs_dim;
        self.obs[i * d..(i + 1) * d].copy_from_slice(env.last_observation());
        let end = env.end_reason();
        self.rewards[i] = 0.0;
        self.terminated[i] = end.is_terminal();
        self.truncated[i] = matches!(end, EndReason::TimeLimit | EndReason::Error);
        self.slots[i] = Slot::default();
        self.errors[i] = None;
        if state.has_reset {
            self.has_reset = true;
        }
        Ok(())
    }

    /// The saved state of the whole vector env: every sub-env's state and the last step's
    /// rewards and flags (what DISABLED's frozen sub-envs keep returning). An error while
    /// asynchronous results are outstanding ([`VecEnv::send`]: receive them first).
    pub fn full_state(&self) -> Result<VecEnvState> {
        self.check_no_outstanding("full_state")?;
        let envs = (0..self.num_envs())
            .filter_map(|i| self.env(i).map(Env::state))
            .collect();
        Ok(VecEnvState {
            format: VEC_STATE_FORMAT.to_string(),
            version: crate::state::STATE_VERSION,
            autoreset_mode: self.mode,
            has_reset: self.has_reset,
            envs,
            rewards: self.rewards.clone(),
            terminated: self.terminated.clone(),
            truncated: self.truncated.clone(),
        })
    }

    /// Restores a [`VecEnv::full_state`] of a vector env of the same scenario, number of sub-envs
    /// and autoreset mode. Checked in full first: on error nothing changes.
    pub fn set_full_state(&mut self, state: &VecEnvState) -> Result<()> {
        self.sync_call("set_full_state", |s| s.set_full_state_sync(state))
    }

    fn set_full_state_sync(&mut self, state: &VecEnvState) -> Result<()> {
        let n = self.envs.len();
        if state.format != VEC_STATE_FORMAT || state.version != crate::state::STATE_VERSION {
            return Err(CoreError::input(
                "state",
                format!(
                    "format {:?} version {} is not a vector env state {VEC_STATE_FORMAT:?} \
                     version {}",
                    state.format,
                    state.version,
                    crate::state::STATE_VERSION
                ),
            ));
        }
        if state.envs.len() != n
            || state.rewards.len() != n
            || state.terminated.len() != n
            || state.truncated.len() != n
        {
            return Err(CoreError::input(
                "state",
                format!(
                    "the state has {} sub-envs, this vector env {n}",
                    state.envs.len()
                ),
            ));
        }
        if state.autoreset_mode != self.mode {
            return Err(CoreError::input(
                "state",
                format!(
                    "the state's autoreset mode is {:?}, this vector env's {:?}",
                    state.autoreset_mode, self.mode
                ),
            ));
        }
        if let Some(r) = state.rewards.iter().find(|r| !r.is_finite()) {
            return Err(CoreError::input(
                "state",
                format!("a reward is {r} (must be finite)"),
            ));
        }
        // Restore into copies, so that a bad sub-env state leaves every sub-env unchanged.
        let mut envs = self.envs.clone();
        for (i, (env, saved)) in envs.iter_mut().zip(&state.envs).enumerate() {
            env.set_state(saved).map_err(|e| e.at_index(i))?;
        }
        self.envs = envs;
        let d = self.obs_dim;
        for (row, env) in self.obs.chunks_mut(d).zip(&self.envs) {
            row.copy_from_slice(env.last_observation());
        }
        self.rewards.clone_from(&state.rewards);
        self.terminated.clone_from(&state.terminated);
        self.truncated.clone_from(&state.truncated);
        self.slots.iter_mut().for_each(|s| *s = Slot::default());
        self.errors.iter_mut().for_each(|e| *e = None);
        self.has_reset = state.has_reset;
        Ok(())
    }

    fn check_index(&self, i: usize) -> Result<()> {
        if i < self.num_envs() {
            Ok(())
        } else {
            Err(CoreError::input(
                "index",
                format!(
                    "{i} is out of range: the vector env has {} sub-envs",
                    self.num_envs()
                ),
            ))
        }
    }

    /// The lowest-indexed sub-env error of the last parallel call, wrapped with its index.
    fn first_error(&mut self) -> Result<()> {
        for (i, slot) in self.errors.iter_mut().enumerate() {
            if let Some(err) = slot.take() {
                return Err(err.at_index(i));
            }
        }
        Ok(())
    }
}
