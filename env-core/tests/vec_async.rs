//! The vector env's asynchronous send / recv: each sub-env's trajectory is bit-identical to its
//! trajectory under the synchronous step whatever the batch size, the order of the sends or the
//! threads; results come back in send order; bad calls are errors that change nothing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics

use bekker_env_core::scenario::ScenarioConfig;
use bekker_env_core::vec_env::{AutoresetMode, VecEnv};

fn scenario(name: &str, overrides: &str) -> ScenarioConfig {
    ScenarioConfig::builtin(name)
        .and_then(|s| s.with_overrides(overrides))
        .unwrap()
}

/// Sub-env i's action at its own step t (drives, brakes, reverses; differs per sub-env).
fn action(i: usize, t: usize) -> [f64; 3] {
    let x = (t as f64 * 0.31 + i as f64).sin();
    [x, 0.7 * x.abs(), 1.0 - 0.4 * x]
}

/// The bits of one result: observation, reward and flags.
fn record(obs: &[f32], reward: f64, terminated: bool, truncated: bool) -> Vec<u64> {
    let mut out: Vec<u64> = obs.iter().map(|x| u64::from(x.to_bits())).collect();
    out.extend([
        reward.to_bits(),
        u64::from(terminated),
        u64::from(truncated),
    ]);
    out
}

/// Each sub-env's results over `steps` synchronous steps after a reset with `seed`.
fn sync_run(
    sc: &ScenarioConfig,
    n: usize,
    mode: AutoresetMode,
    seed: u64,
    steps: usize,
) -> Vec<Vec<Vec<u64>>> {
    let mut v = VecEnv::new(sc.clone(), n, 1, mode).unwrap();
    v.reset(Some(seed), None).unwrap();
    let d = v.observation_spec().len();
    let mut out: Vec<Vec<Vec<u64>>> = (0..n)
        .map(|i| {
            vec![record(
                &v.observations()[i * d..(i + 1) * d],
                0.0,
                false,
                false,
            )]
        })
        .collect();
    for t in 0..steps {
        let actions: Vec<f64> = (0..n).flat_map(|i| action(i, t)).collect();
        v.step(&actions).unwrap();
        for (i, rows) in out.iter_mut().enumerate() {
            rows.push(record(
                &v.observations()[i * d..(i + 1) * d],
                v.rewards()[i],
                v.terminated()[i],
                v.truncated()[i],
            ));
        }
    }
    out
}

/// The same through async_reset / recv(batch) / send, sending back what each recv returned
/// (reversed when `reverse`, to vary the order), until every sub-env has `steps` results past
/// its reset.
fn async_run(
    sc: &ScenarioConfig,
    n: usize,
    mode: AutoresetMode,
    seed: u64,
    steps: usize,
    (batch, threads, reverse): (usize, usize, bool),
) -> (Vec<Vec<Vec<u64>>>, Vec<usize>) {
    let mut v = VecEnv::new(sc.clone(), n, threads, mode).unwrap();
    v.async_reset(Some(seed)).unwrap();
    let d = v.observation_spec().len();
    let mut out: Vec<Vec<Vec<u64>>> = vec![Vec::new(); n];
    let mut order = Vec::new();
    let mut ids = Vec::new();
    let mut actions = Vec::new();
    while out.iter().any(|r| r.len() <= steps) {
        let got = v.recv(batch).unwrap();
        ids.clear();
        actions.clear();
        for (k, &i) in got.env_ids.iter().enumerate() {
            order.push(i);
            out[i].push(record(
                &got.observations[k * d..(k + 1) * d],
                got.rewards[k],
                got.terminated[k],
                got.truncated[k],
            ));
            ids.push(i);
        }
        if reverse {
            ids.reverse();
        }
        for &i in &ids {
            actions.extend(action(i, out[i].len() - 1));
        }
        v.send(&actions, &ids).unwrap();
    }
    for rows in &mut out {
        rows.truncate(steps + 1);
    }
    (out, order)
}

#[test]
fn async_trajectories_equal_the_synchronous_ones_for_any_batch_order_and_threads() {
    // Short episodes: the runs cross autoresets (rough: randomised draws at each).
    for (name, overrides, mode) in [
        (
            "flat",
            r#"{"episode": {"time_limit_s": 0.6}}"#,
            AutoresetMode::NextStep,
        ),
        (
            "rough",
            r#"{"episode": {"time_limit_s": 0.5}}"#,
            AutoresetMode::SameStep,
        ),
        (
            "paper-ditch",
            r#"{"episode": {"time_limit_s": 0.4}}"#,
            AutoresetMode::Disabled,
        ),
    ] {
        let sc = scenario(name, overrides);
        let n = 5;
        let steps = 24;
        let expected = sync_run(&sc, n, mode, 9, steps);
        for config in [(5, 1, false), (2, 3, true), (1, 2, false), (3, 2, true)] {
            let (got, _) = async_run(&sc, n, mode, 9, steps, config);
            for i in 0..n {
                assert!(
                    got[i] == expected[i],
                    "{name} {mode:?}, batch/threads/reverse {config:?}: sub-env {i} differs"
                );
            }
        }
    }
}

#[test]
fn results_come_back_in_send_order_whatever_the_threads() {
    let sc = scenario("flat", "{}");
    let mut orders = Vec::new();
    for threads in [1, 2, 4] {
        let mut v = VecEnv::new(sc.clone(), 6, threads, AutoresetMode::NextStep).unwrap();
        v.async_reset(Some(1)).unwrap();
        let mut order = Vec::new();
        // async_reset queues every sub-env by id.
        order.extend_from_slice(v.recv(4).unwrap().env_ids);
        assert_eq!(order, [0, 1, 2, 3]);
        v.send(&[0.5; 6], &[3, 1]).unwrap();
        v.send(&[0.5; 3], &[0]).unwrap();
        // Sub-envs 4 and 5 (reset) first, then 3, 1 (the first send, in its order), then 0.
        order.extend_from_slice(v.recv(3).unwrap().env_ids);
        order.extend_from_slice(v.recv(2).unwrap().env_ids);
        assert_eq!(order, [0, 1, 2, 3, 4, 5, 3, 1, 0]);
        assert_eq!(v.outstanding(), 0);
        orders.push(order);
    }
    assert!(orders.windows(2).all(|w| w[0] == w[1]));
}

#[test]
fn bad_async_calls_are_errors_that_change_nothing() {
    let sc = scenario("flat", r#"{"episode": {"time_limit_s": 0.5}}"#);
    let n = 4;
    let mut v = VecEnv::new(sc.clone(), n, 2, AutoresetMode::NextStep).unwrap();
    // Before async_reset.
    assert!(v.send(&[0.0; 3], &[0]).is_err());
    assert!(v.recv(1).is_err());
    v.async_reset(Some(3)).unwrap();
    let expect = |v: &mut VecEnv, what: &str, err: bekker_env_core::CoreError| {
        let text = err.to_string();
        assert!(text.contains(what), "{what}: {text}");
        assert_eq!(v.outstanding(), n, "{what} changed the outstanding count");
    };
    // Every sub-env's reset result is outstanding: every send is to one in flight.
    let e = v.send(&[0.0; 3], &[1]).unwrap_err();
    expect(&mut v, "in flight", e);
    let _ = v.recv(n).unwrap().env_ids.to_vec();
    let cases: [(&[f64], &[usize], &str); 5] = [
        (&[0.0; 3], &[4], "out of range"),
        (&[0.0; 6], &[2, 2], "twice"),
        (&[0.0; 3], &[0, 1], "expected len(env_ids) × 3"),
        (&[0.0, f64::NAN, 0.0], &[0], "must be finite"),
        (&[], &[], "empty"),
    ];
    for (actions, ids, what) in cases {
        let text = v.send(actions, ids).unwrap_err().to_string();
        assert!(text.contains(what), "{what}: {text}");
        assert_eq!(v.outstanding(), 0);
        assert!((0..n).all(|i| !v.in_flight(i)));
    }
    v.send(&[0.3; 6], &[0, 2]).unwrap();
    // Too few outstanding for the batch; synchronous calls while results are out.
    assert!(v.recv(3).unwrap_err().to_string().contains("outstanding"));
    assert!(v.step(&[0.0; 12]).unwrap_err().to_string().contains("recv"));
    assert!(
        v.reset(None, None)
            .unwrap_err()
            .to_string()
            .contains("recv")
    );
    assert!(v.full_state().is_err());
    assert!(v.state(0).is_err() && v.state(1).is_ok());
    assert!(v.env(0).is_none() && v.env(1).is_some());
    assert_eq!(v.outstanding(), 2);
    let got = v.recv(2).unwrap();
    assert_eq!(got.env_ids, [0, 2]);
    // All received: the synchronous API takes the sub-envs back.
    v.step(&[0.1; 12]).unwrap();
    assert!(!v.is_async());
    assert!(v.send(&[0.0; 3], &[0]).is_err());
}

#[test]
fn the_errors_above_leave_trajectories_as_the_synchronous_ones() {
    // The same run as the equality test, with a refused call before every send.
    let sc = scenario("flat", r#"{"episode": {"time_limit_s": 0.6}}"#);
    let (n, steps) = (3, 20);
    let expected = sync_run(&sc, n, AutoresetMode::NextStep, 5, steps);
    let mut v = VecEnv::new(sc, n, 2, AutoresetMode::NextStep).unwrap();
    v.async_reset(Some(5)).unwrap();
    let d = v.observation_spec().len();
    let mut out: Vec<Vec<Vec<u64>>> = vec![Vec::new(); n];
    while out.iter().any(|r| r.len() <= steps) {
        let got = v.recv(n).unwrap();
        for (k, &i) in got.env_ids.iter().enumerate() {
            out[i].push(record(
                &got.observations[k * d..(k + 1) * d],
                got.rewards[k],
                got.terminated[k],
                got.truncated[k],
            ));
        }
        assert!(v.send(&[f64::INFINITY, 0.0, 0.0], &[0]).is_err());
        assert!(v.send(&[0.0; 6], &[1, 1]).is_err());
        let actions: Vec<f64> = (0..n).flat_map(|i| action(i, out[i].len() - 1)).collect();
        v.send(&actions, &[0, 1, 2]).unwrap();
        assert!(v.send(&actions[..3], &[1]).is_err());
    }
    for (i, rows) in out.iter_mut().enumerate() {
        rows.truncate(steps + 1);
        assert!(*rows == expected[i], "sub-env {i} differs");
    }
}

#[test]
fn dropping_a_vector_env_with_sends_in_flight_stops_its_worker() {
    let sc = scenario("rough", "{}");
    let mut v = VecEnv::new(sc, 8, 2, AutoresetMode::NextStep).unwrap();
    v.async_reset(Some(0)).unwrap();
    let ids: Vec<usize> = v.recv(8).unwrap().env_ids.to_vec();
    v.send(&[0.5; 24], &ids).unwrap();
    drop(v); // joins the worker after its batch: the test would hang otherwise
}

#[test]
fn a_failed_synchronous_call_leaves_the_asynchronous_mode_on() {
    // A bad step, reset mask or restore is an error that changes nothing: with every result
    // received, the env stays asynchronous and its sub-envs' trajectories go on unchanged.
    let sc = scenario("flat", "{}");
    let n = 3;
    let mut reference = VecEnv::new(sc.clone(), n, 1, AutoresetMode::NextStep).unwrap();
    let mut v = VecEnv::new(sc.clone(), n, 1, AutoresetMode::NextStep).unwrap();
    for e in [&mut reference, &mut v] {
        e.async_reset(Some(7)).unwrap();
        let _ = e.recv(n).unwrap();
    }
    let mut bad_nan = [0.0; 9];
    bad_nan[4] = f64::NAN;
    assert!(v.step(&bad_nan).is_err());
    assert!(v.is_async(), "a refused step ended the asynchronous mode");
    assert!(v.reset(None, Some(&[true])).is_err());
    assert!(v.is_async(), "a refused reset ended the asynchronous mode");
    let mut fresh =
        VecEnv::new(scenario("paper-ditch", "{}"), 1, 1, AutoresetMode::NextStep).unwrap();
    fresh.reset(Some(0), None).unwrap();
    let foreign = fresh.state(0).unwrap();
    assert!(v.set_state(0, &foreign).is_err());
    assert!(
        v.is_async(),
        "a refused set_state ended the asynchronous mode"
    );
    for t in 0..5 {
        let actions: Vec<f64> = (0..n).flat_map(|i| action(i, t)).collect();
        let ids: Vec<usize> = (0..n).collect();
        let mut got = Vec::new();
        for e in [&mut reference, &mut v] {
            e.send(&actions, &ids).unwrap();
            let batch = e.recv(n).unwrap();
            got.push((
                batch.env_ids.to_vec(),
                batch.observations.to_vec(),
                batch.rewards.to_vec(),
            ));
        }
        assert_eq!(got[0], got[1], "step {t}");
    }
}
