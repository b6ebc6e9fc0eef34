//! The synchronous reset and step of every sub-env in parallel, with Gymnasium's autoreset modes
//! (see the module docs of [`crate::vec`]).

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::iter::Either;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::VecEnv;
use crate::env::{EndReason, Env, StepInfo};
use crate::error::{CoreError, Result};
use crate::physics::rover::NUM_WHEELS;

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
pub(super) enum Seeds<'a> {
    /// Sub-env i gets seed + i (None: continue each stream).
    Consecutive(Option<u64>),
    /// Sub-env i gets its own seed.
    Each(&'a [u64]),
}

/// Where one sub-env's step writes its results: a row of the vector env's buffers (the
/// synchronous step) or an in-flight sub-env's own (the asynchronous one, [`crate::vec::asynchronous`]).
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

impl VecEnv {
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

    pub(super) fn check_seeds(&self, seeds: &[u64]) -> Result<()> {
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

    pub(super) fn reset_with(
        &mut self,
        seeds: Seeds<'_>,
        mask: Option<&[bool]>,
        cancel: Option<&AtomicBool>,
    ) -> Result<()> {
        self.sync_call("reset", |s| s.reset_sync(seeds, mask, cancel))
    }

    pub(super) fn reset_sync(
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
        self.sync_call("step", |s| s.step_sync(actions, None))
    }

    /// As [`Self::step`], checking `cancel` before each sub-env's step: once it is set, every
    /// sub-env stepped so far is put back as it was, with the buffers, and the call fails with
    /// [`CoreError::Interrupted`], changing nothing. (A copy of each sub-env and of the buffers
    /// is kept while it steps — at most the memory the vector env itself holds —, which
    /// allocates: for the long steps of randomised scenarios, whose autoresets rebuild terrains.)
    pub fn step_cancellable(&mut self, actions: &[f64], cancel: &AtomicBool) -> Result<()> {
        self.sync_call("step", |s| s.step_sync(actions, Some(cancel)))
    }

    pub(super) fn step_sync(&mut self, actions: &[f64], cancel: Option<&AtomicBool>) -> Result<()> {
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
        // What a cancelled step puts back: the buffers now, each sub-env as it steps.
        let saved = cancel.map(|_| StepBackup {
            obs: self.obs.clone(),
            slots: self.slots.clone(),
            rewards: self.rewards.clone(),
            terminated: self.terminated.clone(),
            truncated: self.truncated.clone(),
            errors: self.errors.clone(),
            final_obs: self.final_obs.clone(),
            final_infos: self.final_infos.clone(),
        });
        let mut backups: Vec<Option<Env>> = Vec::new();
        if cancel.is_some() {
            backups.resize_with(n, || None);
        }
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
        // One sub-env's step; when cancellable, a copy of it is kept first (and once the flag is
        // set, the sub-envs not yet stepped are left as they are).
        let step_one =
            |((((((((env, obs), finals), slot), reward), term), trunc), err), action): Row<'_>,
             backup: Option<&mut Option<Env>>| {
                if let Some(backup) = backup {
                    if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                        return;
                    }
                    *backup = Some(env.clone());
                }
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
            };
        self.pool.install(|| {
            let rows = self
                .envs
                .par_iter_mut()
                .zip(self.obs.par_chunks_mut(d))
                .zip(finals)
                .zip(self.slots.par_iter_mut())
                .zip(self.rewards.par_iter_mut())
                .zip(self.terminated.par_iter_mut())
                .zip(self.truncated.par_iter_mut())
                .zip(errors.par_iter_mut())
                .zip(actions.par_chunks(NUM_WHEELS));
            if cancel.is_some() {
                rows.zip(backups.par_iter_mut())
                    .for_each(|(row, backup)| step_one(row, Some(backup)));
            } else {
                rows.for_each(|row| step_one(row, None));
            }
        });
        if let (Some(cancel), Some(saved)) = (cancel, saved)
            && cancel.load(Ordering::Relaxed)
        {
            for (i, backup) in backups.into_iter().enumerate() {
                if let Some(env) = backup {
                    self.envs[i] = env;
                }
            }
            self.obs = saved.obs;
            self.slots = saved.slots;
            self.rewards = saved.rewards;
            self.terminated = saved.terminated;
            self.truncated = saved.truncated;
            self.errors = saved.errors;
            self.final_obs = saved.final_obs;
            self.final_infos = saved.final_infos;
            return Err(CoreError::Interrupted);
        }
        self.step_time += started.elapsed();
        Ok(())
    }
}

/// One sub-env's row of the synchronous step: the sub-env, its observation row, its SAME_STEP
/// final observation and info, its slot, reward, flags, error and action.
type Row<'a> = (
    (
        (
            (
                (
                    (
                        (
                            (&'a mut Env, &'a mut [f32]),
                            Option<(&'a mut [f32], &'a mut StepInfo)>,
                        ),
                        &'a mut Slot,
                    ),
                    &'a mut f64,
                ),
                &'a mut bool,
            ),
            &'a mut bool,
        ),
        &'a mut Option<CoreError>,
    ),
    &'a [f64],
);

/// The buffers a cancelled step puts back ([`VecEnv::step_cancellable`]).
struct StepBackup {
    obs: Vec<f32>,
    slots: Vec<Slot>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    errors: Vec<Option<CoreError>>,
    final_obs: Vec<f32>,
    final_infos: Vec<StepInfo>,
}
