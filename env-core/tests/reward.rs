//! The reward cannot be farmed and counts arrival and failure (the properties of `reward`'s module
//! docs), on the simulator: shuttles, overspeeding, waiting and stalling against driving to the
//! goal at the commanded speed.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics

use bekker_env_core::drive::SpeedHold;
use bekker_env_core::env::{EndReason, Env};
use bekker_env_core::metrics::EpisodeStats;
use bekker_env_core::scenario::ScenarioConfig;
use proptest::prelude::*;

/// Flat ground, a 1.2 m goal within 120 s.
fn flat() -> ScenarioConfig {
    ScenarioConfig::builtin("flat")
        .unwrap()
        .with_overrides(r#"{"episode": {"goal_distance_m": 1.2, "time_limit_s": 120}}"#)
        .unwrap()
}

/// One episode's return split into its terms' sums, and the end.
#[derive(Debug, Default, Clone, Copy)]
struct Episode {
    total: f64,
    progress: f64,
    arrival: f64,
    failure: f64,
    energy: f64,
    slip: f64,
    end: EndReason,
    stats: EpisodeStats,
}

impl Episode {
    /// The part of the return that depends on where the rover got, not on how.
    fn progress_and_arrival(&self) -> f64 {
        self.progress + self.arrival
    }
}

/// Runs an episode with `policy(step, env) -> action`.
fn run(sc: &ScenarioConfig, mut policy: impl FnMut(usize, &Env) -> [f64; 3]) -> Episode {
    let mut env = Env::new(sc.clone()).unwrap();
    let mut obs = vec![0.0; env.observation_spec().len()];
    env.reset(Some(0), &mut obs).unwrap();
    let mut e = Episode::default();
    for t in 0.. {
        let action = policy(t, &env);
        let (r, te, tr) = env.step(&action, &mut obs).unwrap();
        let terms = env.info().reward_terms;
        e.total += r;
        e.progress += terms.progress;
        e.arrival += terms.arrival;
        e.failure += terms.failure;
        e.energy += terms.energy;
        e.slip += terms.slip_excess + terms.slip_spread;
        if te || tr {
            e.end = env.end_reason();
            e.stats = *env.episode_stats();
            break;
        }
    }
    e
}

/// A speed hold at `factor` × the commanded speed, as an action.
fn driver(sc: &ScenarioConfig, factor: f64) -> impl FnMut(usize, &Env) -> [f64; 3] {
    let limit = sc.rover.motor_torque_limit_nm;
    let dt = sc.control_dt_s();
    let mut hold = SpeedHold::new(factor * sc.control.commanded_speed_m_s, 100.0, 40.0, limit);
    move |_, env| hold.torques(env.rover().outputs(), dt).map(|t| t / limit)
}

/// The ground one step at the commanded speed covers, m.
fn step_m(sc: &ScenarioConfig) -> f64 {
    sc.control.commanded_speed_m_s * sc.control_dt_s()
}

#[test]
fn no_shuttle_out_earns_driving_to_the_goal() {
    let sc = flat();
    let drive = run(&sc, driver(&sc, 1.0));
    assert_eq!(drive.end, EndReason::Goal);
    let steps_of = |s: f64| (s / sc.control_dt_s()).round() as usize;
    // Drive forward at the commanded speed, then reverse, over and over (cycles short enough to
    // escape the immobilised check): the v0 reward, which paid signed motion clipped to ±1 per
    // step, let such a shuttle beat the SMC.
    for (forward_s, reverse_s, reverse) in [
        (8.0, 1.0, -1.0),
        (6.0, 2.0, -1.0),
        (4.0, 0.5, -1.0),
        (8.0, 1.0, -0.4),
    ] {
        let (fw, period) = (steps_of(forward_s), steps_of(forward_s + reverse_s));
        let mut forward = driver(&sc, 1.0);
        let shuttle = run(&sc, move |t, env| {
            let a = forward(t, env);
            if t % period >= fw { [reverse; 3] } else { a }
        });
        assert!(
            shuttle.total < drive.total,
            "{forward_s}/{reverse_s}/{reverse}: shuttle {} ≥ drive {} ({:?})",
            shuttle.total,
            drive.total,
            shuttle.end
        );
        // Going back over old ground earns no progress twice.
        assert!(shuttle.progress <= drive.progress + 1e-9);
    }
}

#[test]
fn faster_than_commanded_earns_no_more_and_arriving_earns_the_same_at_any_speed() {
    let sc = flat();
    let nominal = run(&sc, driver(&sc, 1.0));
    // At the goal, progress and arrival are (w_p + w_a) D/s, whatever the speed.
    let w = sc.reward;
    let expected = (w.progress + w.arrival) * sc.episode.goal_distance_m / step_m(&sc);
    for factor in [1.0, 1.5, 2.0, 4.0] {
        let e = run(&sc, driver(&sc, factor));
        assert_eq!(e.end, EndReason::Goal, "{factor}× v*");
        assert!(
            (e.progress_and_arrival() - expected).abs() < 1e-9 * expected,
            "{factor}× v*: {} vs {expected}",
            e.progress_and_arrival()
        );
        // So a faster drive differs only by what it costs in energy and slip.
        assert!(
            e.total <= nominal.total + 1e-9 * nominal.total.abs(),
            "{factor}× v*: {} > {}",
            e.total,
            nominal.total
        );
    }
    // Full torque arrives soonest of all and still earns less.
    let full = run(&sc, |_, _| [1.0; 3]);
    assert_eq!(full.end, EndReason::Goal);
    assert!(full.stats.time_s < 0.3 * nominal.stats.time_s);
    assert!(full.total < nominal.total);
}

#[test]
fn reaching_the_goal_sooner_is_never_worse_and_later_is_never_better() {
    // Waiting at rest earns and costs nothing: no term depends on time itself. So the same drive
    // started later earns the same return, not more.
    let sc = flat();
    let now = run(&sc, driver(&sc, 1.0));
    let wait = 60; // 3 s, inside the 10 s immobilised window
    let mut drive = driver(&sc, 1.0);
    let mut waiting_sum = 0.0;
    let mut env = Env::new(sc.clone()).unwrap();
    let mut obs = vec![0.0; env.observation_spec().len()];
    env.reset(Some(0), &mut obs).unwrap();
    for _ in 0..wait {
        waiting_sum += env.step(&[0.0; 3], &mut obs).unwrap().0;
    }
    // (Not exactly 0: the wheels at rest keep a residual spin of order 1e-30 rad/s.)
    assert!(
        waiting_sum.abs() < 1e-12,
        "standing still costs or earns {waiting_sum}"
    );
    let later = run(
        &sc,
        move |t, env| {
            if t < wait { [0.0; 3] } else { drive(t, env) }
        },
    );
    assert_eq!(later.end, EndReason::Goal);
    assert!(later.stats.time_s > now.stats.time_s + 2.9);
    assert!(
        (later.total - now.total).abs() < 1e-6 * now.total.abs(),
        "now {}, 3 s later {}",
        now.total,
        later.total
    );
}

#[test]
fn a_stall_costs_at_least_the_progress_it_forfeits_and_ranks_below_arriving() {
    let sc = flat();
    let arrive = run(&sc, driver(&sc, 1.0));
    // Drive part of the way, then stop: immobilised 10 s later.
    let stall_at = |d: f64| {
        let mut drive = driver(&sc, 1.0);
        run(&sc, move |t, env| {
            if env.episode_stats().furthest_m < d {
                drive(t, env)
            } else {
                [0.0; 3]
            }
        })
    };
    let (early, late) = (stall_at(0.3), stall_at(0.8));
    for stall in [&early, &late] {
        assert_eq!(stall.end, EndReason::Immobilised);
        let forfeited = (sc.episode.goal_distance_m - stall.stats.furthest_m) / step_m(&sc);
        assert!(stall.failure <= -sc.reward.progress * forfeited + 1e-9);
        assert!(stall.total < arrive.total);
    }
    // Getting further before the stall is still better: the failure does not discourage progress.
    assert!(
        late.total > early.total,
        "{} vs {}",
        late.total,
        early.total
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Whatever the actions, the progress paid is the new ground reached, capped at the goal: its
    /// sum is w_p min(x⁺, D)/s and no step pays for going back.
    #[test]
    fn progress_pays_only_new_ground_up_to_the_goal(
        segments in proptest::collection::vec((-1.0f64..1.0, 5usize..60), 1..8)
    ) {
        let sc = ScenarioConfig::builtin("flat")
            .unwrap()
            .with_overrides(r#"{"episode": {"goal_distance_m": 0.3, "time_limit_s": 20}}"#)
            .unwrap();
        let mut env = Env::new(sc.clone()).unwrap();
        let mut obs = vec![0.0; env.observation_spec().len()];
        env.reset(Some(1), &mut obs).unwrap();
        let mut progress = 0.0;
        'episode: for (torque, steps) in segments {
            for _ in 0..steps {
                let (_, te, tr) = env.step(&[torque; 3], &mut obs).unwrap();
                let p = env.info().reward_terms.progress;
                prop_assert!(p >= 0.0);
                progress += p;
                if te || tr {
                    break 'episode;
                }
            }
        }
        let furthest = env.episode_stats().furthest_m.min(sc.episode.goal_distance_m);
        let expected = sc.reward.progress * furthest / step_m(&sc);
        prop_assert!((progress - expected).abs() <= 1e-9 * expected.max(1.0));
    }
}
