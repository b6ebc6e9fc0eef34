//! The batched vector environment (SPEC.md §7): N sub-envs of one scenario stepped in parallel on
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
//! Sub-env i is seeded with `seed + i`, so its trajectory does not depend on N or on the number of
//! threads: results are bit-identical for any thread count. A step allocates nothing (for
//! scenarios without per-reset randomisation; a randomised autoreset rebuilds its terrain).

use std::sync::Arc;

use rayon::iter::Either;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::control::Controller;
use crate::env::{EndReason, Env, StepInfo, VectorSpec, action_spec, observation_spec};
use crate::error::{CoreError, Result};
use crate::rover::NUM_WHEELS;
use crate::scenario::ScenarioConfig;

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
struct Slot {
    /// NEXT_STEP: the episode ended at the previous step; reset at this one.
    needs_reset: bool,
    /// SAME_STEP: this step ended an episode; the final observation/info are kept.
    has_final: bool,
}

/// How a reset seeds the sub-envs.
#[derive(Debug, Clone, Copy)]
enum Seeds<'a> {
    /// Sub-env i gets seed + i (None: continue each stream).
    Consecutive(Option<u64>),
    /// Sub-env i gets its own seed.
    Each(&'a [u64]),
}

/// N sub-envs of one scenario.
#[derive(Debug)]
pub struct VecEnv {
    envs: Vec<Env>,
    pool: rayon::ThreadPool,
    mode: AutoresetMode,
    obs_dim: usize,
    obs: Vec<f32>,
    /// SAME_STEP only (empty otherwise, to keep a sub-env small): the final observations and
    /// infos of the episodes that ended in the last step.
    final_obs: Vec<f32>,
    final_infos: Vec<StepInfo>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    slots: Vec<Slot>,
    /// Per-sub-env error of the last parallel call (kept allocated).
    errors: Vec<Option<CoreError>>,
    has_reset: bool,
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
            specs,
        )?;
        let envs = vec![first; num_envs];
        let obs_dim = envs[0].observation_spec().len();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(num_threads)
            .thread_name(|i| format!("bekker-vec-{i}"))
            .build()
            .map_err(|e| CoreError::config("num_threads", format!("cannot start the pool: {e}")))?;
        Ok(Self {
            envs,
            pool,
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
            step_time: std::time::Duration::ZERO,
        })
    }

    /// Number of sub-envs.
    pub fn num_envs(&self) -> usize {
        self.envs.len()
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
        self.envs[0].observation_spec()
    }

    /// The action layout (of each sub-env).
    pub fn action_spec(&self) -> &VectorSpec {
        self.envs[0].action_spec()
    }

    /// The scenario.
    pub fn scenario(&self) -> &ScenarioConfig {
        self.envs[0].scenario()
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

    /// Sub-env `i` (read-only).
    pub fn env(&self, i: usize) -> Option<&Env> {
        self.envs.get(i)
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
        self.envs.get(i).map(|e| e.info())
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
        self.reset_with(Seeds::Consecutive(seed), mask)
    }

    /// As [`Self::reset`], with sub-env i seeded `seeds[i]` (any values, repeats allowed: two
    /// sub-envs given one seed run the same episode, as antithetic rollouts want).
    pub fn reset_seeds(&mut self, seeds: &[u64], mask: Option<&[bool]>) -> Result<()> {
        if seeds.len() != self.envs.len() {
            return Err(CoreError::input(
                "seeds",
                format!(
                    "has {} elements, expected num_envs = {}",
                    seeds.len(),
                    self.envs.len()
                ),
            ));
        }
        self.reset_with(Seeds::Each(seeds), mask)
    }

    fn reset_with(&mut self, seeds: Seeds<'_>, mask: Option<&[bool]>) -> Result<()> {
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
        for slot in &mut self.slots {
            slot.has_final = false;
        }
        let d = self.obs_dim;
        let errors = &mut self.errors;
        self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(self.obs.par_chunks_mut(d))
                .zip(self.slots.par_iter_mut())
                .zip(self.rewards.par_iter_mut())
                .zip(self.terminated.par_iter_mut())
                .zip(self.truncated.par_iter_mut())
                .zip(errors.par_iter_mut())
                .enumerate()
                .for_each(
                    |(i, ((((((env, obs), slot), reward), term), trunc), err))| {
                        if mask.is_some_and(|m| !m[i]) {
                            *err = None;
                            return;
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
        self.first_error()?;
        self.has_reset = true;
        Ok(())
    }

    /// Steps every sub-env with its row of `actions` (N × 3, row-major, each in [−1, 1]).
    ///
    /// Every action is checked before anything is stepped: a wrong length, a NaN or inf or a step
    /// before the first reset is an error that changes nothing. (DISABLED: ended sub-envs are
    /// frozen, see the module docs.) A simulation error in sub-env i leaves that sub-env unchanged and is returned
    /// after the others have stepped.
    pub fn step(&mut self, actions: &[f64]) -> Result<()> {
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
                    |(
                        (((((((env, obs), mut finals), slot), reward), term), trunc), err),
                        action,
                    )| {
                        *err = None;
                        slot.has_final = false;
                        if mode == AutoresetMode::Disabled && env.end_reason() != EndReason::Running
                        {
                            // Frozen until reset: no physics, reward 0, the end's flags kept.
                            *reward = 0.0;
                            return;
                        }
                        if mode == AutoresetMode::NextStep && slot.needs_reset {
                            if let Err(e) = env.reset(None, obs) {
                                *err = Some(e);
                                return;
                            }
                            slot.needs_reset = false;
                            *reward = 0.0;
                            *term = false;
                            *trunc = false;
                            return;
                        }
                        match env.step(action, obs) {
                            Ok((r, te, tr)) => {
                                *reward = r;
                                *term = te;
                                *trunc = tr;
                                if te || tr {
                                    match mode {
                                        AutoresetMode::NextStep => slot.needs_reset = true,
                                        AutoresetMode::SameStep => {
                                            if let Some((final_obs, final_info)) = finals.as_mut() {
                                                final_obs.copy_from_slice(obs);
                                                **final_info = *env.info();
                                            }
                                            slot.has_final = true;
                                            if let Err(e) = env.reset(None, obs) {
                                                *err = Some(e);
                                            }
                                        }
                                        AutoresetMode::Disabled => {}
                                    }
                                }
                            }
                            Err(e) => *err = Some(e),
                        }
                    },
                );
        });
        self.step_time += started.elapsed();
        self.first_error()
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
