//! Saved vector env states: one sub-env's ([`VecEnv::state`]) or the whole env's
//! ([`VecEnv::full_state`]: every sub-env's state and the last step's rewards and flags).

use serde::{Deserialize, Serialize};

use super::{AutoresetMode, Slot, VecEnv};
use crate::env::state::{EnvState, STATE_VERSION, parse_state};
use crate::env::{EndReason, Env};
use crate::error::{CoreError, Result};

/// The `format` field of a saved vector env state.
pub const VEC_STATE_FORMAT: &str = "bekker-vec-env-state";

/// A saved vector env state ([`VecEnv::full_state`]): each sub-env's [`EnvState`] and the last
/// step's rewards and flags.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VecEnvState {
    /// Always [`VEC_STATE_FORMAT`].
    pub format: String,
    /// [`crate::env::state::STATE_VERSION`] of the build that saved it.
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

impl VecEnvState {
    /// Parses a saved vector env state's JSON text (the same compatibility rule as a sub-env's
    /// state: [`crate::env::state::STATE_VERSION`]); its format, version and fit are checked by
    /// [`VecEnv::set_full_state`].
    pub fn from_json(text: &str) -> Result<Self> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| CoreError::input("state", format!("not a saved vector env state: {e}")))?;
        let format = value.get("format").and_then(|f| f.as_str());
        let version = value.get("version").and_then(serde_json::Value::as_u64);
        if format != Some(VEC_STATE_FORMAT) || version != Some(u64::from(STATE_VERSION)) {
            return Err(CoreError::input(
                "state",
                format!(
                    "format {format:?} version {} is not a vector env state {VEC_STATE_FORMAT:?} \
                     version {STATE_VERSION}, the version this bekker ({}) reads",
                    version.map_or("none".to_string(), |v| v.to_string()),
                    env!("CARGO_PKG_VERSION"),
                ),
            ));
        }
        parse_state(value, "saved vector env state")
    }
}

impl VecEnv {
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

    pub(super) fn set_state_sync(&mut self, i: usize, state: &EnvState) -> Result<()> {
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
            version: crate::env::state::STATE_VERSION,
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

    pub(super) fn set_full_state_sync(&mut self, state: &VecEnvState) -> Result<()> {
        let n = self.envs.len();
        if state.format != VEC_STATE_FORMAT || state.version != crate::env::state::STATE_VERSION {
            return Err(CoreError::input(
                "state",
                format!(
                    "format {:?} version {} is not a vector env state {VEC_STATE_FORMAT:?} \
                     version {}",
                    state.format,
                    state.version,
                    crate::env::state::STATE_VERSION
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
}
