//! The vector env's live scenario attributes: [`VecEnv::get_attr`] and [`VecEnv::set_attr`] read
//! and change the scenario fields of [`crate::task::live`] on every sub-env, applied at each
//! sub-env's next reset.

use std::sync::Arc;

use serde_json::Value;

use crate::env::{Env, estimated_env_bytes};
use crate::error::{CoreError, Result};
use crate::physics::terrain::Terrain;
use crate::task::live::{get, with_field};
use crate::task::scenario::ScenarioConfig;
use crate::vec::{MAX_VEC_ENV_BYTES, VecEnv};

// Named only by the docs' links.
#[cfg(doc)]
use crate::task::live::LIVE_FIELDS;

/// One distinct change of a [`VecEnv::set_attr`].
struct Change<'a> {
    from: Arc<ScenarioConfig>,
    value: &'a Value,
    next: Arc<ScenarioConfig>,
    terrain: Option<Arc<Terrain>>,
    bytes: usize,
}

impl VecEnv {
    /// Each sub-env's value of the scenario field at dotted `path` ([`get`]), from the scenario
    /// its next reset starts from (a pending [`VecEnv::set_attr`] change, else its current one).
    /// An error for a path that is not a field, or a sub-env in flight ([`VecEnv::send`]).
    pub fn get_attr(&self, path: &str) -> Result<Vec<Value>> {
        (0..self.num_envs())
            .map(|i| {
                let env = self.env(i).ok_or_else(|| {
                    CoreError::input(
                        "get_attr",
                        format!("sub-env {i} is in flight (sent, not yet received): recv it first"),
                    )
                })?;
                get(env.next_scenario(), path)
            })
            .collect()
    }

    /// Sets the scenario field at dotted `path` ([`LIVE_FIELDS`]) of each sub-env i to
    /// `values[i]`, applied at its next reset (the running episode is unchanged; NEXT_STEP and
    /// SAME_STEP autoresets apply it, DISABLED at the next masked reset). Each distinct change is
    /// parsed and validated once as a whole scenario, with the construction's checks; the
    /// sub-envs' memory is checked against [`MAX_VEC_ENV_BYTES`] as at construction.
    ///
    /// Errors, changing nothing: a path that is not live (listing those that are), a bad value
    /// (a [`CoreError::InvalidConfig`] or [`CoreError::ConfigParse`] naming the field), a wrong
    /// number of values, asynchronous results outstanding (in the asynchronous mode, receive
    /// every result first; the mode stays on).
    pub fn set_attr(&mut self, path: &str, values: &[Value]) -> Result<()> {
        let n = self.num_envs();
        if values.len() != n {
            return Err(CoreError::input(
                "values",
                format!("has {} entries, expected num_envs = {n}", values.len()),
            ));
        }
        // Every result received (the asynchronous mode then stays on: the next sends go on).
        self.check_no_outstanding("set_attr")?;
        let spec = self.observation_spec().clone();
        let mut envs: Vec<&mut Env> = if self.asynchronous.is_active() {
            self.asynchronous.envs_mut().collect()
        } else {
            self.envs.iter_mut().collect()
        };
        // One change per distinct (scenario, value): sub-envs sharing both share the result.
        let mut distinct: Vec<Change<'_>> = Vec::new();
        let mut chosen = Vec::with_capacity(n);
        let mut bytes = 0.0;
        for (env, value) in envs.iter().zip(values) {
            let from = env.next_scenario_arc();
            let k = match distinct
                .iter()
                .position(|c| Arc::ptr_eq(&c.from, from) && c.value == value)
            {
                Some(k) => k,
                None => {
                    let next = Arc::new(with_field(from, path, value, &spec)?);
                    // A new fixed terrain is built once here for every sub-env that takes it.
                    let terrain = if next.terrain != from.terrain && !next.terrain_per_episode() {
                        Some(Arc::new(next.terrain.build(0)?))
                    } else {
                        None
                    };
                    let bytes = estimated_env_bytes(&next)?;
                    distinct.push(Change {
                        from: from.clone(),
                        value,
                        next,
                        terrain,
                        bytes,
                    });
                    distinct.len() - 1
                }
            };
            bytes += distinct[k].bytes as f64;
            chosen.push((distinct[k].next.clone(), distinct[k].terrain.clone()));
        }
        if bytes > MAX_VEC_ENV_BYTES as f64 {
            return Err(CoreError::config(
                path,
                format!(
                    "the sub-envs would need ≈ {:.2} GiB (each building its own terrain); at most \
                     {} GiB are allowed",
                    bytes / f64::from(1u32 << 30),
                    MAX_VEC_ENV_BYTES >> 30
                ),
            ));
        }
        for (env, (next, terrain)) in envs.iter_mut().zip(chosen) {
            env.set_next_scenario_checked(next, terrain);
        }
        Ok(())
    }
}
