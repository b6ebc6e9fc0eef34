//! Controllers as policies on the single and the vector env.
//!
//! A [`Policy`] holds one controller per sub-env and turns its torques into the env's `torque`-mode
//! action (torque / limit, in [−1, 1]). It watches each env's [`Env::episode_index`] and resets a
//! sub-env's controller when a new episode has started there, so it follows autoresets without
//! being told.

use rayon::prelude::*;

use bekker_env_core::control::{Controller, Measurements};
use bekker_env_core::env::Env;
use bekker_env_core::rover::NUM_WHEELS;
use bekker_env_core::scenario::ActionMode;
use bekker_env_core::vec_env::VecEnv;
use bekker_env_core::{CoreError, Result};

/// A controller acting as a policy: one copy per sub-env.
#[derive(Debug, Clone)]
pub struct Policy {
    template: Box<dyn Controller>,
    controllers: Vec<Box<dyn Controller>>,
    episodes: Vec<Option<u64>>,
}

impl Policy {
    /// A policy running `controller`.
    pub fn new(controller: Box<dyn Controller>) -> Self {
        Self {
            template: controller,
            controllers: Vec::new(),
            episodes: Vec::new(),
        }
    }

    /// Undoes the last [`Policy::act`] / [`Policy::act_batch`] call in every sub-env's controller
    /// (for a caller whose env step then failed, so a retry gets the same action). One level.
    pub fn undo(&mut self) {
        for c in &mut self.controllers {
            c.undo();
        }
    }

    /// Forgets every sub-env's state (the next call starts fresh).
    pub fn reset(&mut self) {
        self.controllers.clear();
        self.episodes.clear();
    }

    /// The controller of sub-env `i` (after the first call).
    pub fn controller(&self, i: usize) -> Option<&dyn Controller> {
        self.controllers.get(i).map(|c| c.as_ref())
    }

    fn ensure(&mut self, n: usize) {
        if self.controllers.len() != n {
            self.controllers = vec![self.template.clone(); n];
            self.episodes = vec![None; n];
        }
    }

    fn check_mode(mode: ActionMode) -> Result<()> {
        if mode == ActionMode::Residual {
            return Err(CoreError::input(
                "env",
                "is in residual mode, whose actions add to its own base controller; a baseline \
                 policy gives absolute torques and drives a torque-mode env (in residual mode, \
                 the zero action is the base controller alone)",
            ));
        }
        Ok(())
    }

    fn act_one(
        controller: &mut dyn Controller,
        seen: &mut Option<u64>,
        env: &Env,
        obs: &[f32],
    ) -> Result<[f64; NUM_WHEELS]> {
        let measured = Measurements::from_observation(obs, env.observation_spec())?;
        if *seen != Some(env.episode_index()) {
            controller.reset();
            *seen = Some(env.episode_index());
        }
        let mut input = env.control_input();
        input.measured = &measured;
        let limit = input.rover.motor_torque_limit_nm;
        let torques = controller.torques(&input);
        Ok(torques.map(|t| (t / limit).clamp(-1.0, 1.0)))
    }

    /// The action for `env` given its observation `obs` (the privileged state is read from the
    /// env). Errors on a residual-mode env or a malformed observation.
    pub fn act(&mut self, env: &Env, obs: &[f32]) -> Result<[f64; NUM_WHEELS]> {
        Self::check_mode(env.scenario().control.action_mode)?;
        if obs.len() != env.observation_spec().len() {
            return Err(CoreError::input(
                "observation",
                format!(
                    "has {} elements, the env's observation has {}",
                    obs.len(),
                    env.observation_spec().len()
                ),
            ));
        }
        self.ensure(1);
        Self::act_one(
            self.controllers[0].as_mut(),
            &mut self.episodes[0],
            env,
            obs,
        )
    }

    /// Actions for every sub-env of `envs` (N × 3, row-major, into `out`) from their observations
    /// `obs` (N × obs_dim, row-major). Nothing changes on an error.
    pub fn act_batch(&mut self, envs: &VecEnv, obs: &[f32], out: &mut [f64]) -> Result<()> {
        Self::check_mode(envs.scenario().control.action_mode)?;
        let n = envs.num_envs();
        let d = envs.observation_spec().len();
        if obs.len() != n * d {
            return Err(CoreError::input(
                "observations",
                format!(
                    "have {} elements, expected num_envs × {d} = {}",
                    obs.len(),
                    n * d
                ),
            ));
        }
        if out.len() != n * NUM_WHEELS {
            return Err(CoreError::input(
                "out",
                format!("has {} elements, expected {}", out.len(), n * NUM_WHEELS),
            ));
        }
        if let Some(k) = obs.iter().position(|x| !x.is_finite()) {
            return Err(CoreError::input(
                "observations",
                format!(
                    "sub-env {} element {} is {} (must be finite)",
                    k / d,
                    k % d,
                    obs[k]
                ),
            ));
        }
        self.ensure(n);
        // One controller per sub-env, independent: computed in parallel on the vector env's pool
        // (model-based controllers cost as much as the physics), the same whatever the threads.
        let controllers = &mut self.controllers;
        let episodes = &mut self.episodes;
        envs.install(|| {
            controllers
                .par_iter_mut()
                .zip(episodes.par_iter_mut())
                .zip(out.par_chunks_mut(NUM_WHEELS))
                .zip(obs.par_chunks(d))
                .enumerate()
                .try_for_each(|(i, (((controller, seen), out), obs))| {
                    let env = envs
                        .env(i)
                        .ok_or_else(|| CoreError::input("envs", "missing sub-env"))?;
                    let action = Self::act_one(controller.as_mut(), seen, env, obs)?;
                    out.copy_from_slice(&action);
                    Ok(())
                })
        })
    }
}
