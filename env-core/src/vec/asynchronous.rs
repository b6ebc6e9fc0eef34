//! The vector env's asynchronous face, EnvPool's `send` / `recv`: [`VecEnv::send`] hands actions
//! for some sub-envs to a worker and returns at once; the worker steps them on the vector env's
//! pool while the caller computes the next actions; [`VecEnv::recv`] blocks until `batch_size`
//! results are ready and returns them with their sub-env ids.
//!
//! # Which results come back first
//! EnvPool returns the sub-envs that finish first in wall-clock time, which no two runs agree on.
//! Here the results form one queue in the order the sub-envs were sent — send by send, and within
//! a send in the order of its `env_ids` — and [`VecEnv::recv`] returns the first `batch_size` of
//! that queue once they are all stepped. Sub-envs sent earlier come back earlier, as with
//! EnvPool when every step costs the same, and the order depends only on the order of the sends:
//! never on the number of threads or on timing. [`VecEnv::async_reset`] queues every sub-env's
//! reset result, by id.
//!
//! # Trajectories and autoreset
//! A sub-env is stepped by the very function the synchronous [`VecEnv::step`] runs, so its own
//! trajectory is bit-identical to its trajectory under `step`, whatever the batching, the order
//! of the sends or the threads. The autoreset mode is the vector env's: NEXT_STEP (EnvPool's
//! behaviour: a sub-env whose episode ended is reset by its next send, that send's action
//! ignored, its result the reset observation with reward 0 and both flags false), SAME_STEP (reset
//! within the send that ends the episode, the final observation and info kept,
//! [`VecEnv::final_info`]) or DISABLED (an ended sub-env stays frozen; a synchronous
//! [`VecEnv::reset`] restarts it once every result is received).
//!
//! # Ownership and the synchronous calls
//! While a sub-env is in flight (sent, or reset by `async_reset`, and not yet received) the worker
//! or the results queue owns it: [`VecEnv::env`] is `None` for it and a second send to it is an
//! error. The synchronous calls that change sub-envs (`reset`, `step`, `set_state`,
//! `set_full_state`) and `full_state` need every result received; then they take the sub-envs
//! back and the vector env is synchronous again until the next `async_reset`. `set_attr` needs
//! every result received too, and leaves the asynchronous mode on (the next sends go on). Each call
//! checks everything before it changes anything: a bad call is an error that changes nothing.
//!
//! Entering the asynchronous mode moves each sub-env into a box of its own (allocated then); a
//! send and a recv allocate nothing.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use rayon::prelude::*;

use crate::env::{Env, StepInfo};
use crate::error::{CoreError, Result};
use crate::physics::rover::NUM_WHEELS;
use crate::vec::{AutoresetMode, SubEnvOut, VecEnv, step_sub_env};

/// A sub-env with its action and the buffers its asynchronous step writes into.
#[derive(Debug)]
pub(crate) struct Cell {
    env: Env,
    action: [f64; NUM_WHEELS],
    obs: Vec<f32>,
    reward: f64,
    terminated: bool,
    truncated: bool,
    error: Option<CoreError>,
    has_final: bool,
    /// SAME_STEP only (empty otherwise).
    final_obs: Vec<f32>,
    final_info: StepInfo,
}

impl Cell {
    /// A sub-env entering the asynchronous mode with its last result (the synchronous buffers'
    /// row), not in flight.
    fn idle(
        env: Env,
        obs: &[f32],
        reward: f64,
        terminated: bool,
        truncated: bool,
        error: Option<CoreError>,
        same_step: bool,
    ) -> Box<Self> {
        Box::new(Self {
            env,
            action: [0.0; NUM_WHEELS],
            obs: obs.to_vec(),
            reward,
            terminated,
            truncated,
            error,
            has_final: false,
            final_obs: if same_step {
                vec![0.0; obs.len()]
            } else {
                Vec::new()
            },
            final_info: StepInfo::default(),
        })
    }

    fn step(&mut self, mode: AutoresetMode) {
        let finals = (mode == AutoresetMode::SameStep)
            .then_some((self.final_obs.as_mut_slice(), &mut self.final_info));
        step_sub_env(
            mode,
            &mut self.env,
            &self.action,
            SubEnvOut {
                obs: &mut self.obs,
                reward: &mut self.reward,
                terminated: &mut self.terminated,
                truncated: &mut self.truncated,
                error: &mut self.error,
                has_final: &mut self.has_final,
                finals,
            },
        );
    }
}

/// A sub-env id and its cell.
type Item = (usize, Box<Cell>);

/// The queues the caller and the worker share (capacity `num_envs` each, reserved up front).
#[derive(Debug, Default)]
struct Queues {
    /// Sent, not yet taken by the worker (in send order).
    pending: VecDeque<Item>,
    /// Stepped (or reset by `async_reset`), not yet received (in send order).
    done: VecDeque<Item>,
    /// Set by the owner's drop: the worker exits.
    shutdown: bool,
    /// The worker's step panicked (an internal error): the sub-envs it held are lost.
    failed: bool,
}

#[derive(Debug, Default)]
struct Shared {
    queues: Mutex<Queues>,
    /// Signalled when something is pending (or at shutdown).
    work: Condvar,
    /// Signalled when results are done (or the worker failed).
    ready: Condvar,
}

fn lock(m: &Mutex<Queues>) -> MutexGuard<'_, Queues> {
    // The queues hold no invariant a panicking holder could break halfway (the worker's step runs
    // outside the lock), so a poisoned lock is still sound to use.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The worker: takes every pending sub-env, steps them in parallel on the pool, appends them to
/// the done queue in the order they were taken, and waits for more.
fn worker(shared: Arc<Shared>, pool: Arc<rayon::ThreadPool>, mode: AutoresetMode, n: usize) {
    let mut batch: Vec<Item> = Vec::with_capacity(n);
    loop {
        {
            let mut q = lock(&shared.queues);
            while q.pending.is_empty() && !q.shutdown {
                q = shared.work.wait(q).unwrap_or_else(PoisonError::into_inner);
            }
            if q.shutdown {
                return;
            }
            batch.extend(q.pending.drain(..));
        }
        let stepped = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.install(|| batch.par_iter_mut().for_each(|(_, cell)| cell.step(mode)));
        }));
        let mut q = lock(&shared.queues);
        if stepped.is_ok() {
            q.done.extend(batch.drain(..));
        } else {
            batch.clear();
            q.failed = true;
        }
        shared.ready.notify_all();
    }
}

/// The asynchronous mode's state inside a [`VecEnv`].
#[derive(Debug, Default)]
pub(crate) struct AsyncParts {
    /// Between `async_reset` and the next synchronous call.
    active: bool,
    /// Each sub-env's cell while it is not in flight (None while it is).
    cells: Vec<Option<Box<Cell>>>,
    shared: Arc<Shared>,
    worker: Option<JoinHandle<()>>,
    /// Sent or reset, not yet received.
    outstanding: usize,
    /// Marks of one send's ids (duplicate check), all false between calls.
    marks: Vec<bool>,
    /// The last recv's cells on their way back, and its results.
    received: Vec<Item>,
    batch_ids: Vec<usize>,
    batch_obs: Vec<f32>,
    batch_rewards: Vec<f64>,
    batch_terminated: Vec<bool>,
    batch_truncated: Vec<bool>,
}

impl AsyncParts {
    /// Whether the asynchronous API holds the sub-envs.
    pub(crate) fn is_active(&self) -> bool {
        self.active
    }

    /// Every sub-env not in flight.
    pub(crate) fn envs_mut(&mut self) -> impl Iterator<Item = &mut Env> {
        self.cells.iter_mut().flatten().map(|c| &mut c.env)
    }

    /// Sub-env `i` when it is not in flight.
    pub(crate) fn env(&self, i: usize) -> Option<&Env> {
        self.cells.get(i)?.as_ref().map(|c| &c.env)
    }
}

impl Drop for AsyncParts {
    fn drop(&mut self) {
        lock(&self.shared.queues).shutdown = true;
        self.shared.work.notify_all();
        if let Some(worker) = self.worker.take() {
            // The worker finishes its batch (at most one step) and exits; it cannot panic (its
            // step is caught), so there is nothing to report from the join.
            let _ = worker.join();
        }
    }
}

/// What [`VecEnv::recv`] returns: `batch_size` sub-envs' results, row k belonging to sub-env
/// `env_ids[k]`.
#[derive(Debug, Clone, Copy)]
pub struct RecvBatch<'a> {
    /// The sub-env of each row.
    pub env_ids: &'a [usize],
    /// Observations, batch_size × obs_dim, row-major.
    pub observations: &'a [f32],
    /// Rewards.
    pub rewards: &'a [f64],
    /// Terminated flags.
    pub terminated: &'a [bool],
    /// Truncated flags.
    pub truncated: &'a [bool],
}

impl VecEnv {
    /// Resets every sub-env (as [`VecEnv::reset`] with `seed`) and enters the asynchronous mode,
    /// with every sub-env's reset result queued by id: the next [`VecEnv::recv`] returns sub-envs
    /// 0 … batch_size − 1. Needs every earlier result received.
    pub fn async_reset(&mut self, seed: Option<u64>) -> Result<()> {
        self.reset(seed, None)?;
        self.enter_async()
    }

    /// As [`VecEnv::async_reset`] with sub-env i seeded `seeds[i]` ([`VecEnv::reset_seeds`]).
    pub fn async_reset_seeds(&mut self, seeds: &[u64]) -> Result<()> {
        self.reset_seeds(seeds, None)?;
        self.enter_async()
    }

    /// Moves every sub-env into its cell and queues them all as done, by id.
    fn enter_async(&mut self) -> Result<()> {
        let n = self.num_envs();
        let d = self.obs_dim;
        let same_step = self.mode == AutoresetMode::SameStep;
        let a = &mut self.asynchronous;
        if a.worker.is_none() {
            let (shared, pool, mode) = (a.shared.clone(), self.pool.clone(), self.mode);
            let worker = std::thread::Builder::new()
                .name("bekker-vec-async".to_string())
                .spawn(move || worker(shared, pool, mode, n))
                .map_err(|e| {
                    CoreError::input("async_reset", format!("cannot start the worker: {e}"))
                })?;
            a.worker = Some(worker);
            let mut q = lock(&a.shared.queues);
            q.pending.reserve_exact(n);
            q.done.reserve_exact(n);
            drop(q);
            a.marks = vec![false; n];
            a.received = Vec::with_capacity(n);
            a.batch_ids = vec![0; n];
            a.batch_obs = vec![0.0; n * d];
            a.batch_rewards = vec![0.0; n];
            a.batch_terminated = vec![false; n];
            a.batch_truncated = vec![false; n];
        }
        a.cells.clear();
        a.cells.resize_with(n, || None);
        let mut q = lock(&a.shared.queues);
        for (i, env) in self.envs.drain(..).enumerate() {
            let row = &self.obs[i * d..(i + 1) * d];
            let error = self.errors[i].take();
            let cell = Cell::idle(
                env,
                row,
                self.rewards[i],
                self.terminated[i],
                self.truncated[i],
                error,
                same_step,
            );
            q.done.push_back((i, cell));
        }
        drop(q);
        a.outstanding = n;
        a.active = true;
        Ok(())
    }

    /// Sends `actions` (len(env_ids) × 3, row-major, each in [−1, 1]) to the sub-envs `env_ids`
    /// and returns at once; the worker steps them in the background. Results come back through
    /// [`VecEnv::recv`], in the order of the sends (the module docs).
    ///
    /// Errors, changing nothing: no [`VecEnv::async_reset`] since the last synchronous call, an
    /// empty `env_ids`, an id out of range, repeated, or of a sub-env in flight (sent and not yet
    /// received), a wrong number of actions, a NaN or inf.
    pub fn send(&mut self, actions: &[f64], env_ids: &[usize]) -> Result<()> {
        let n = self.num_envs();
        let a = &mut self.asynchronous;
        if !a.active {
            return Err(CoreError::input(
                "send",
                "call async_reset before sending (the vector env is synchronous: a reset, step \
                 or set_state since the last async_reset ended the asynchronous mode)",
            ));
        }
        if env_ids.is_empty() {
            return Err(CoreError::input(
                "env_ids",
                "is empty: send at least one sub-env",
            ));
        }
        if actions.len() != env_ids.len() * NUM_WHEELS {
            return Err(CoreError::input(
                "actions",
                format!(
                    "has {} elements, expected len(env_ids) × 3 = {}",
                    actions.len(),
                    env_ids.len() * NUM_WHEELS
                ),
            ));
        }
        if let Some(k) = actions.iter().position(|x| !x.is_finite()) {
            return Err(CoreError::input(
                "actions",
                format!(
                    "row {} (sub-env {}) wheel {} is {} (must be finite)",
                    k / NUM_WHEELS,
                    env_ids[k / NUM_WHEELS],
                    k % NUM_WHEELS,
                    actions[k]
                ),
            ));
        }
        let checked = check_ids(&a.cells, &mut a.marks, env_ids, n);
        for &id in env_ids {
            if let Some(m) = a.marks.get_mut(id) {
                *m = false;
            }
        }
        checked?;
        let mut q = lock(&a.shared.queues);
        if q.failed {
            return Err(worker_failed());
        }
        for (&id, action) in env_ids.iter().zip(actions.chunks_exact(NUM_WHEELS)) {
            if let Some(mut cell) = a.cells[id].take() {
                cell.action.copy_from_slice(action);
                q.pending.push_back((id, cell));
            }
        }
        drop(q);
        a.outstanding += env_ids.len();
        a.shared.work.notify_one();
        Ok(())
    }

    /// Waits up to `timeout` for the first `batch_size` queued results to be ready, consuming
    /// nothing: true when a [`VecEnv::recv`] of `batch_size` would return at once. A caller that
    /// must stay responsive while it waits (the bindings check for Ctrl-C between waits) calls it
    /// in a loop, then `recv`. The errors are `recv`'s, and a failed worker.
    pub fn wait_ready(&self, batch_size: usize, timeout: Duration) -> Result<bool> {
        let n = self.num_envs();
        let a = &self.asynchronous;
        if !(1..=n).contains(&batch_size) {
            return Err(CoreError::input(
                "batch_size",
                format!("{batch_size} is out of range: allowed [1, num_envs = {n}]"),
            ));
        }
        if !a.active {
            return Err(CoreError::input(
                "recv",
                "nothing is pending: call async_reset, then send",
            ));
        }
        if a.outstanding < batch_size {
            return Err(CoreError::input(
                "recv",
                format!(
                    "{} results are outstanding (sent or reset, not yet received) but recv waits \
                     for batch_size = {batch_size}: send more sub-envs first",
                    a.outstanding
                ),
            ));
        }
        let q = lock(&a.shared.queues);
        let (q, _) = a
            .shared
            .ready
            .wait_timeout_while(q, timeout, |q| q.done.len() < batch_size && !q.failed)
            .unwrap_or_else(PoisonError::into_inner);
        if q.failed {
            return Err(worker_failed());
        }
        Ok(q.done.len() >= batch_size)
    }

    /// Blocks until the first `batch_size` queued results (in send order) are ready and returns
    /// them. Each returned sub-env's row of [`VecEnv::observations`], its reward, flags, error and
    /// SAME_STEP final observation and info ([`VecEnv::final_info`]) are updated as a
    /// synchronous step would.
    ///
    /// Errors, changing nothing: not in the asynchronous mode, `batch_size` outside
    /// [1, num_envs], or fewer than `batch_size` results outstanding (it would wait forever).
    pub fn recv(&mut self, batch_size: usize) -> Result<RecvBatch<'_>> {
        while !self.wait_ready(batch_size, Duration::from_secs(3600))? {}
        let d = self.obs_dim;
        let a = &mut self.asynchronous;
        {
            let mut q = lock(&a.shared.queues);
            if q.failed {
                return Err(worker_failed());
            }
            a.received.extend(q.done.drain(..batch_size));
        }
        a.outstanding -= batch_size;
        for (k, (id, mut cell)) in a.received.drain(..).enumerate() {
            let row = id * d..(id + 1) * d;
            self.obs[row.clone()].copy_from_slice(&cell.obs);
            a.batch_obs[k * d..(k + 1) * d].copy_from_slice(&cell.obs);
            a.batch_ids[k] = id;
            a.batch_rewards[k] = cell.reward;
            a.batch_terminated[k] = cell.terminated;
            a.batch_truncated[k] = cell.truncated;
            self.rewards[id] = cell.reward;
            self.terminated[id] = cell.terminated;
            self.truncated[id] = cell.truncated;
            self.errors[id] = cell.error.take();
            self.slots[id].has_final = cell.has_final;
            if cell.has_final && !self.final_obs.is_empty() {
                self.final_obs[row].copy_from_slice(&cell.final_obs);
                self.final_infos[id] = cell.final_info;
            }
            a.cells[id] = Some(cell);
        }
        Ok(RecvBatch {
            env_ids: &a.batch_ids[..batch_size],
            observations: &a.batch_obs[..batch_size * d],
            rewards: &a.batch_rewards[..batch_size],
            terminated: &a.batch_terminated[..batch_size],
            truncated: &a.batch_truncated[..batch_size],
        })
    }

    /// Results sent (or reset by [`VecEnv::async_reset`]) and not yet received.
    pub fn outstanding(&self) -> usize {
        self.asynchronous.outstanding
    }

    /// Whether the vector env is in the asynchronous mode (since [`VecEnv::async_reset`], until
    /// the next synchronous call that changes its sub-envs).
    pub fn is_async(&self) -> bool {
        self.asynchronous.active
    }

    /// Whether sub-env `i` is in flight (sent or reset, its result not yet received).
    pub fn in_flight(&self, i: usize) -> bool {
        self.asynchronous.active && self.asynchronous.env(i).is_none() && i < self.num_envs()
    }

    /// An error naming `what` when asynchronous results are outstanding.
    pub(crate) fn check_no_outstanding(&self, what: &'static str) -> Result<()> {
        let k = self.asynchronous.outstanding;
        if k == 0 {
            Ok(())
        } else {
            Err(CoreError::input(
                what,
                format!(
                    "{k} asynchronous results are outstanding (sent or reset, not yet received): \
                     recv them before calling {what}"
                ),
            ))
        }
    }

    /// Leaves the asynchronous mode (every result must be received): the sub-envs come back
    /// from their cells.
    /// Runs a synchronous call `f` (a reset, step or restore): it ends the asynchronous mode
    /// ([`VecEnv::ensure_sync`]) and, if `f` fails — an error that changes nothing — puts the
    /// sub-envs back in the asynchronous mode with nothing pending, so the failed call changes
    /// nothing there either and sends go on as before.
    pub(crate) fn sync_call<T>(
        &mut self,
        what: &'static str,
        f: impl FnOnce(&mut Self) -> Result<T>,
    ) -> Result<T> {
        let was_async = self.asynchronous.active;
        self.ensure_sync(what)?;
        let result = f(self);
        if result.is_err() && was_async {
            self.resume_async_idle();
        }
        result
    }

    /// Back to the asynchronous mode after a failed synchronous call: every sub-env idle (not
    /// in flight, nothing queued), its cell holding the rows of the synchronous buffers.
    fn resume_async_idle(&mut self) {
        let n = self.envs.len();
        let d = self.obs_dim;
        let same_step = self.mode == AutoresetMode::SameStep;
        let a = &mut self.asynchronous;
        a.cells.clear();
        a.cells.resize_with(n, || None);
        for (i, env) in self.envs.drain(..).enumerate() {
            let row = &self.obs[i * d..(i + 1) * d];
            let error = self.errors[i].clone();
            a.cells[i] = Some(Cell::idle(
                env,
                row,
                self.rewards[i],
                self.terminated[i],
                self.truncated[i],
                error,
                same_step,
            ));
        }
        a.outstanding = 0;
        a.active = true;
    }

    pub(crate) fn ensure_sync(&mut self, what: &'static str) -> Result<()> {
        if !self.asynchronous.active {
            return Ok(());
        }
        self.check_no_outstanding(what)?;
        let a = &mut self.asynchronous;
        if lock(&a.shared.queues).failed {
            return Err(worker_failed());
        }
        self.envs
            .extend(a.cells.drain(..).flatten().map(|cell| cell.env));
        a.active = false;
        Ok(())
    }
}

/// Checks one send's ids (in range, not repeated, not in flight), marking each in `marks`.
fn check_ids(
    cells: &[Option<Box<Cell>>],
    marks: &mut [bool],
    env_ids: &[usize],
    n: usize,
) -> Result<()> {
    for (k, &id) in env_ids.iter().enumerate() {
        if id >= n {
            return Err(CoreError::input(
                "env_ids",
                format!("env_ids[{k}] = {id} is out of range [0, {n})"),
            ));
        }
        if marks[id] {
            return Err(CoreError::input(
                "env_ids",
                format!("sub-env {id} appears twice in one send"),
            ));
        }
        marks[id] = true;
        if cells[id].is_none() {
            return Err(CoreError::input(
                "env_ids",
                format!(
                    "sub-env {id} is in flight (sent or reset, its result not yet received): \
                     recv it before sending to it again"
                ),
            ));
        }
    }
    Ok(())
}

fn worker_failed() -> CoreError {
    CoreError::input(
        "recv",
        "the asynchronous worker's step panicked (an internal error; please report it): the \
         sub-envs it held are lost; build a new vector env",
    )
}
