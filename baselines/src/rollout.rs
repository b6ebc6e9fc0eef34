//! Closed-loop episodes of a controller on a scenario: time series (one [`Record`] per step) and the
//! metrics of docs/physics.md, “Motors and energy” ([`EpisodeMetrics`]), single or many seeds in parallel.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use bekker_env_core::env::{EndReason, Env};
use bekker_env_core::metrics::EpisodeStats;
pub use bekker_env_core::metrics::STARTUP_S;
use bekker_env_core::rover::NUM_WHEELS;
use bekker_env_core::scenario::{ActionMode, ScenarioConfig};
use bekker_env_core::{CoreError, Result};

use crate::config::ControllerConfig;
use crate::policy::Policy;

/// One control step of an episode (the reset's state is the first).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Record {
    /// Time since reset, s.
    pub time_s: f64,
    /// Distance along x since reset, m.
    pub distance_m: f64,
    /// Body speed, m/s.
    pub speed_m_s: f64,
    /// True slip ratio per wheel (front, middle, rear).
    pub slip: [f64; NUM_WHEELS],
    /// Motor torque per wheel, N·m.
    pub torque_nm: [f64; NUM_WHEELS],
    /// Normal load per wheel, N.
    pub normal_load_n: [f64; NUM_WHEELS],
    /// Wheel spin rate relative to its link, rad/s.
    pub spin_rate_rad_s: [f64; NUM_WHEELS],
    /// Sinkage per wheel, m.
    pub sinkage_m: [f64; NUM_WHEELS],
    /// Positive motor energy E⁺ since reset, J.
    pub energy_j: f64,
}

/// The metrics of one episode (docs/physics.md, “Motors and energy”; the env's [`EpisodeStats`] plus the final slips).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// Seed of the episode's reset.
    pub seed: u64,
    /// Why it ended.
    pub end_reason: EndReason,
    /// Duration, s.
    pub duration_s: f64,
    /// Distance along x at the end, m.
    pub distance_m: f64,
    /// Furthest distance reached, m.
    pub furthest_m: f64,
    /// E⁺, J.
    pub energy_j: f64,
    /// E⁺ per metre of the furthest distance, J/m (NaN when the rover did not advance 1 mm).
    pub energy_per_m: f64,
    /// Time to the goal distance, s (NaN when it was not reached).
    pub time_to_goal_s: f64,
    /// The episode's return.
    pub episode_return: f64,
    /// Mean slip per wheel over the episode.
    pub mean_slip: [f64; NUM_WHEELS],
    /// Peak slip per wheel after the start from rest (t ≥ [`STARTUP_S`]; the whole episode if it
    /// is shorter): every controller here starts with the velocity PID's spin-up, whose transient
    /// would otherwise be every wheel's peak.
    pub peak_slip: [f64; NUM_WHEELS],
    /// Mean slip per wheel over the last [`FINAL_WINDOW_S`] (or the whole episode if shorter).
    pub final_slip: [f64; NUM_WHEELS],
    /// Time mean of the wheels' mean |λᵢ − λ̄| (the coordination error).
    pub mean_abs_slip_deviation: f64,
    /// Mean slip beyond the terrain's need over the rims' travel
    /// ([`EpisodeStats::slip_excess`]).
    pub slip_excess: f64,
    /// Time mean of the needed slip.
    pub mean_needed_slip: f64,
    /// Time mean of max(|Tᵢ|/Nᵢ) over the wheels in contact, m (the traction-optimisation
    /// criterion).
    pub mean_max_torque_per_load_m: f64,
}

/// The window of [`EpisodeMetrics::final_slip`], s.
pub const FINAL_WINDOW_S: f64 = 10.0;

fn record(env: &Env) -> Record {
    let info = env.info();
    let o = env.rover().outputs();
    Record {
        time_s: info.time_s,
        distance_m: info.distance_m,
        speed_m_s: info.body_speed_m_s,
        slip: info.slips,
        torque_nm: info.torques_nm,
        normal_load_n: info.normal_loads_n,
        spin_rate_rad_s: o.wheels.map(|w| w.spin_rate_rad_s),
        sinkage_m: o.wheels.map(|w| w.sinkage_m),
        energy_j: info.energy_j,
    }
}

fn check_torque_mode(scenario: &ScenarioConfig) -> Result<()> {
    if scenario.control.action_mode == ActionMode::Residual {
        return Err(CoreError::config(
            "control.action_mode",
            "rollouts drive the env with the controller's torques: use \"torque\"",
        ));
    }
    Ok(())
}

/// Runs one episode of `controller` on `scenario` from `seed`; returns every control step's
/// record (the reset's first) and the metrics.
pub fn rollout(
    scenario: &ScenarioConfig,
    controller: &ControllerConfig,
    seed: u64,
) -> Result<(Vec<Record>, EpisodeMetrics)> {
    rollout_cancellable(scenario, controller, seed, &AtomicBool::new(false))
}

/// As [`rollout`], checking `cancel` at every control step: once it is set, the episode stops
/// with [`CoreError::Interrupted`].
pub fn rollout_cancellable(
    scenario: &ScenarioConfig,
    controller: &ControllerConfig,
    seed: u64,
    cancel: &AtomicBool,
) -> Result<(Vec<Record>, EpisodeMetrics)> {
    let mut trace = Vec::new();
    let metrics = run_episode(scenario, controller, seed, Some(&mut trace), cancel)?;
    Ok((trace, metrics))
}

/// One episode; the env accumulates its statistics as it runs (this keeps only the final-slip
/// window, so memory is bounded), and the records are appended to `trace` if one is given.
fn run_episode(
    scenario: &ScenarioConfig,
    controller: &ControllerConfig,
    seed: u64,
    mut trace: Option<&mut Vec<Record>>,
    cancel: &AtomicBool,
) -> Result<EpisodeMetrics> {
    check_torque_mode(scenario)?;
    let mut env = Env::new(scenario.clone())?;
    let mut policy = Policy::new(controller.build()?);
    let mut obs = vec![0.0f32; env.observation_spec().len()];
    env.reset(Some(seed), &mut obs)?;
    let dt = env.episode_scenario().control_dt_s();
    let steps = env.episode_scenario().episode.time_limit_s / dt;
    if let Some(t) = trace.as_deref_mut() {
        // A first guess only (a long time limit must not reserve its whole length up front).
        t.reserve((steps.ceil() as usize).saturating_add(1).min(1 << 16));
        t.push(record(&env));
    }
    let mut window = FinalWindow::new(dt);
    loop {
        if cancel.load(Ordering::Relaxed) {
            return Err(CoreError::Interrupted);
        }
        let action = policy.act(&env, &obs)?;
        let (_, terminated, truncated) = env.step(&action, &mut obs)?;
        let r = record(&env);
        window.push(r.time_s, r.slip);
        if let Some(t) = trace.as_deref_mut() {
            t.push(r);
        }
        if terminated || truncated {
            break;
        }
    }
    Ok(metrics_of(
        env.episode_stats(),
        env.info().distance_m,
        env.end_reason(),
        seed,
        window.mean(),
    ))
}

/// The metrics of an episode from the env's statistics, its final distance and end, its seed and
/// its final slips.
pub fn metrics_of(
    stats: &EpisodeStats,
    distance_m: f64,
    end_reason: EndReason,
    seed: u64,
    final_slip: [f64; NUM_WHEELS],
) -> EpisodeMetrics {
    EpisodeMetrics {
        seed,
        end_reason,
        duration_s: stats.time_s,
        distance_m,
        furthest_m: stats.furthest_m,
        energy_j: stats.energy_j,
        energy_per_m: stats.energy_per_m(),
        time_to_goal_s: stats.time_to_goal_s.unwrap_or(f64::NAN),
        episode_return: stats.reward_sum,
        mean_slip: stats.mean_slip(),
        peak_slip: stats.peak_slip(),
        final_slip,
        mean_abs_slip_deviation: stats.slip_spread(),
        slip_excess: stats.slip_excess(),
        mean_needed_slip: stats.mean_needed_slip(),
        mean_max_torque_per_load_m: stats.mean_max_torque_per_load(),
    }
}

/// The slips of the last [`FINAL_WINDOW_S`] of an episode.
struct FinalWindow {
    /// (time, slips) over the last [`FINAL_WINDOW_S`].
    window: std::collections::VecDeque<(f64, [f64; NUM_WHEELS])>,
}

impl FinalWindow {
    fn new(dt: f64) -> Self {
        let capacity = ((FINAL_WINDOW_S / dt).ceil() as usize)
            .saturating_add(2)
            .min(1 << 20);
        Self {
            window: std::collections::VecDeque::with_capacity(capacity),
        }
    }

    fn push(&mut self, time_s: f64, slips: [f64; NUM_WHEELS]) {
        self.window.push_back((time_s, slips));
        while self
            .window
            .front()
            .is_some_and(|(t, _)| *t < time_s - FINAL_WINDOW_S - 1e-9)
        {
            self.window.pop_front();
        }
    }

    /// Mean slip of each wheel over the window (0 when empty).
    fn mean(&self) -> [f64; NUM_WHEELS] {
        let mut mean = [0.0; NUM_WHEELS];
        for (_, slips) in &self.window {
            for (m, s) in mean.iter_mut().zip(slips) {
                *m += s / self.window.len() as f64;
            }
        }
        mean
    }
}

/// Runs one episode per seed, in parallel on `num_threads` threads (0: one per core); the result
/// is in seed order and does not depend on the thread count.
pub fn evaluate(
    scenario: &ScenarioConfig,
    controller: &ControllerConfig,
    seeds: &[u64],
    num_threads: usize,
) -> Result<Vec<EpisodeMetrics>> {
    evaluate_cancellable(
        scenario,
        controller,
        seeds,
        num_threads,
        &AtomicBool::new(false),
    )
}

/// As [`evaluate`], checking `cancel` at every control step of every episode: once it is set,
/// the call stops with [`CoreError::Interrupted`].
pub fn evaluate_cancellable(
    scenario: &ScenarioConfig,
    controller: &ControllerConfig,
    seeds: &[u64],
    num_threads: usize,
    cancel: &AtomicBool,
) -> Result<Vec<EpisodeMetrics>> {
    check_torque_mode(scenario)?;
    scenario.validate()?;
    controller.build()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(num_threads)
        .build()
        .map_err(|e| CoreError::config("num_threads", format!("cannot start the pool: {e}")))?;
    pool.install(|| {
        seeds
            .par_iter()
            .map(|&seed| run_episode(scenario, controller, seed, None, cancel))
            .collect()
    })
}
