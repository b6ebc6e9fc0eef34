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

pub mod asynchronous;
mod attributes;
mod autoreset;
mod state;

pub use autoreset::AutoresetMode;
pub(crate) use autoreset::{Slot, SubEnvOut, step_sub_env};
pub use state::{VEC_STATE_FORMAT, VecEnvState};

use std::sync::Arc;

use crate::env::{Env, StepInfo, VectorSpec, action_spec, estimated_env_bytes, observation_spec};
use crate::error::{CoreError, Result};
use crate::task::control::Controller;
use crate::task::scenario::ScenarioConfig;

// Named only by the docs' links.
#[cfg(doc)]
use crate::task::episode::EndReason;

/// The largest memory a vector env's sub-envs may hold together, bytes (2 GiB): `num_envs`
/// times [`estimated_env_bytes`] is checked against it before
/// anything is allocated.
pub const MAX_VEC_ENV_BYTES: usize = 2 << 30;

/// N sub-envs of one scenario.
#[derive(Debug)]
pub struct VecEnv {
    /// The sub-envs (empty while the asynchronous API holds them: [`crate::vec::asynchronous`]).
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
    /// The asynchronous API's sub-envs, queues and worker ([`crate::vec::asynchronous`]).
    pub(crate) asynchronous: crate::vec::asynchronous::AsyncParts,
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
            asynchronous: crate::vec::asynchronous::AsyncParts::default(),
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

    /// The error of sub-env `i` in the last [`VecEnv::step`], if it had one: its step diverged
    /// (it was ended there, [`EndReason::Error`], truncated, reward 0, its observation the one
    /// before the step) or its autoreset failed (it stays ended and is reset again at the next
    /// step).
    pub fn error(&self, i: usize) -> Option<&CoreError> {
        self.errors.get(i).and_then(Option::as_ref)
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
