//! Closed-loop episodes of a controller on a scenario: time series (one [`Record`] per step) and the
//! metrics of SPEC.md §6 ([`EpisodeMetrics`]), single or many seeds in parallel.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use bekker_env_core::env::{EndReason, Env};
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

/// The metrics of one episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// Seed of the episode's reset.
    pub seed: u64,
    /// Why it ended.
    pub end_reason: EndReason,
    /// Duration, s.
    pub duration_s: f64,
    /// Distance along x, m.
    pub distance_m: f64,
    /// E⁺, J.
    pub energy_j: f64,
    /// E⁺ per metre of distance, J/m (NaN when the rover did not advance).
    pub energy_per_m: f64,
    /// Time to the goal distance, s (NaN when it was not reached).
    pub time_to_goal_s: f64,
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
}

/// The window of [`EpisodeMetrics::final_slip`], s.
pub const FINAL_WINDOW_S: f64 = 10.0;

/// The start-up excluded from [`EpisodeMetrics::peak_slip`], s.
pub const STARTUP_S: f64 = 10.0;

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
    let mut trace = Vec::new();
    let metrics = run_episode(scenario, controller, seed, Some(&mut trace))?;
    Ok((trace, metrics))
}

/// One episode; its metrics are accumulated as it runs (memory bounded by the final-slip window),
/// and the records are appended to `trace` if one is given.
fn run_episode(
    scenario: &ScenarioConfig,
    controller: &ControllerConfig,
    seed: u64,
    mut trace: Option<&mut Vec<Record>>,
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
    let mut tracker = Tracker::new(dt);
    loop {
        let action = policy.act(&env, &obs)?;
        let (_, terminated, truncated) = env.step(&action, &mut obs)?;
        let r = record(&env);
        tracker.push(&r);
        if let Some(t) = trace.as_deref_mut() {
            t.push(r);
        }
        if terminated || truncated {
            break;
        }
    }
    Ok(tracker.finish(env.end_reason(), seed))
}

/// The metrics of a trace (SPEC.md §6): the reset's record first, then one per step.
pub fn metrics(trace: &[Record], end_reason: EndReason, seed: u64) -> EpisodeMetrics {
    let dt = match trace {
        [_, a, b, ..] => (b.time_s - a.time_s).max(1e-6),
        _ => 0.05,
    };
    let mut tracker = Tracker::new(dt);
    for r in trace.iter().skip(1) {
        tracker.push(r);
    }
    tracker.finish(end_reason, seed)
}

/// Accumulates [`EpisodeMetrics`] step by step.
struct Tracker {
    count: usize,
    last: Record,
    slip_sum: [f64; NUM_WHEELS],
    peak_all: [f64; NUM_WHEELS],
    peak_after_startup: [f64; NUM_WHEELS],
    deviation_sum: f64,
    /// (time, slips) over the last [`FINAL_WINDOW_S`].
    window: std::collections::VecDeque<(f64, [f64; NUM_WHEELS])>,
}

impl Tracker {
    fn new(dt: f64) -> Self {
        let window = ((FINAL_WINDOW_S / dt).ceil() as usize)
            .saturating_add(2)
            .min(1 << 20);
        Self {
            count: 0,
            last: Record::default(),
            slip_sum: [0.0; NUM_WHEELS],
            peak_all: [f64::NEG_INFINITY; NUM_WHEELS],
            peak_after_startup: [f64::NEG_INFINITY; NUM_WHEELS],
            deviation_sum: 0.0,
            window: std::collections::VecDeque::with_capacity(window),
        }
    }

    fn push(&mut self, r: &Record) {
        self.count += 1;
        self.last = *r;
        let mean = r.slip.iter().sum::<f64>() / NUM_WHEELS as f64;
        self.deviation_sum +=
            r.slip.iter().map(|s| (s - mean).abs()).sum::<f64>() / NUM_WHEELS as f64;
        for i in 0..NUM_WHEELS {
            self.slip_sum[i] += r.slip[i];
            self.peak_all[i] = self.peak_all[i].max(r.slip[i]);
            if r.time_s >= STARTUP_S {
                self.peak_after_startup[i] = self.peak_after_startup[i].max(r.slip[i]);
            }
        }
        self.window.push_back((r.time_s, r.slip));
        while self
            .window
            .front()
            .is_some_and(|(t, _)| *t < r.time_s - FINAL_WINDOW_S - 1e-9)
        {
            self.window.pop_front();
        }
    }

    fn finish(self, end_reason: EndReason, seed: u64) -> EpisodeMetrics {
        let last = self.last;
        let n = self.count.max(1) as f64;
        let peak_slip = if self.count == 0 {
            [0.0; NUM_WHEELS]
        } else if last.time_s > STARTUP_S {
            self.peak_after_startup
        } else {
            self.peak_all
        };
        let mut final_slip = [0.0; NUM_WHEELS];
        for (_, slips) in &self.window {
            for (f, s) in final_slip.iter_mut().zip(slips) {
                *f += s / self.window.len() as f64;
            }
        }
        EpisodeMetrics {
            seed,
            end_reason,
            duration_s: last.time_s,
            distance_m: last.distance_m,
            energy_j: last.energy_j,
            energy_per_m: if last.distance_m > 0.0 {
                last.energy_j / last.distance_m
            } else {
                f64::NAN
            },
            time_to_goal_s: if end_reason == EndReason::Goal {
                last.time_s
            } else {
                f64::NAN
            },
            mean_slip: self.slip_sum.map(|s| s / n),
            peak_slip,
            final_slip,
            mean_abs_slip_deviation: self.deviation_sum / n,
        }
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
            .map(|&seed| run_episode(scenario, controller, seed, None))
            .collect()
    })
}
