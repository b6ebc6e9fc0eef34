//! Live scenario changes (`VecEnv::set_attr`): applied at each sub-env's next reset only, the
//! running episode unchanged; refused, changing nothing, for fields that cannot change live and
//! for bad values; carried by saved states.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics

use bekker_env_core::CoreError;
use bekker_env_core::scenario::{PAPER_SPEED_M_S, ScenarioConfig};
use bekker_env_core::terrain::TerrainFamily;
use bekker_env_core::vec_env::{AutoresetMode, VecEnv};
use serde_json::json;

fn scenario(name: &str, overrides: &str) -> ScenarioConfig {
    ScenarioConfig::builtin(name)
        .and_then(|s| s.with_overrides(overrides))
        .unwrap()
}

fn action(t: usize) -> [f64; 3] {
    let x = (t as f64 * 0.29).sin();
    [0.6 + 0.3 * x, 0.5, 0.7 - 0.2 * x]
}

/// `steps` steps of every sub-env with the same actions; each step's observations and rewards,
/// as bits.
fn run(v: &mut VecEnv, from: usize, steps: usize) -> Vec<Vec<u64>> {
    let n = v.num_envs();
    (from..from + steps)
        .map(|t| {
            let actions: Vec<f64> = (0..n).flat_map(|_| action(t)).collect();
            v.step(&actions).unwrap();
            let mut bits: Vec<u64> = v
                .observations()
                .iter()
                .map(|x| u64::from(x.to_bits()))
                .collect();
            bits.extend(v.rewards().iter().map(|r| r.to_bits()));
            bits
        })
        .collect()
}

/// Flat ground, 12-step episodes (0.6 s over the 0.05 s control step).
const SHORT: &str = r#"{"episode": {"time_limit_s": 0.6}}"#;

#[test]
fn a_change_applies_at_the_next_reset_and_the_running_episode_is_unchanged() {
    let base = scenario("flat", SHORT);
    let faster = 1.2 * PAPER_SPEED_M_S; // inside the command's bounds, [0.75 v, 1.25 v]
    let mut live = VecEnv::new(base.clone(), 1, 1, AutoresetMode::NextStep).unwrap();
    let mut plain = VecEnv::new(base.clone(), 1, 1, AutoresetMode::NextStep).unwrap();
    // The reference for the second episode: built with the new speed from the start (the
    // physics does not depend on the command; the reward and observation do).
    let mut rebuilt = VecEnv::new(
        scenario(
            "flat",
            &format!(
                r#"{{"episode": {{"time_limit_s": 0.6}}, "control": {{"commanded_speed_m_s": {faster}}}}}"#
            ),
        ),
        1,
        1,
        AutoresetMode::NextStep,
    )
    .unwrap();
    for v in [&mut live, &mut plain, &mut rebuilt] {
        v.reset(Some(4), None).unwrap();
    }
    let head = run(&mut live, 0, 3);
    live.set_attr("control.commanded_speed_m_s", &[json!(faster)])
        .unwrap();
    assert_eq!(
        live.get_attr("control.commanded_speed_m_s").unwrap(),
        [json!(faster)]
    );
    // The running episode (steps 3..12) as without the change; the next reset at step 12.
    let rest = run(&mut live, 3, 9);
    assert_eq!([head, rest].concat(), run(&mut plain, 0, 12));
    assert_eq!(
        live.env(0).unwrap().scenario().control.commanded_speed_m_s,
        PAPER_SPEED_M_S
    );
    run(&mut rebuilt, 0, 12);
    // Step 12 resets (NEXT_STEP): from there on the new command, as the rebuilt env has it.
    let after = run(&mut live, 12, 14);
    assert_eq!(after, run(&mut rebuilt, 12, 14));
    assert_eq!(live.observations()[13], faster as f32);
    assert_eq!(
        live.env(0).unwrap().scenario().control.commanded_speed_m_s,
        faster
    );
}

#[test]
fn bad_changes_are_config_errors_that_change_nothing() {
    let mut v = VecEnv::new(scenario("flat", SHORT), 2, 1, AutoresetMode::NextStep).unwrap();
    v.reset(Some(0), None).unwrap();
    let before = v.get_attr("scenario").unwrap();
    let cases = [
        ("control.substeps", json!(5), "the fields that can change"),
        (
            "rover.wheel.radius_m",
            json!(0.2),
            "the fields that can change",
        ),
        ("episode.time_limit_s", json!(-1.0), "episode.time_limit_s"),
        ("reward.energy", json!("high"), "reward.energy"),
        (
            "control.commanded_speed_m_s",
            json!(0.2),
            "bounds of the observation",
        ),
        ("terrain.profile.nope", json!(1.0), "terrain"),
    ];
    for (path, value, what) in cases {
        let err = v.set_attr(path, &[value.clone(), value]).unwrap_err();
        assert!(
            matches!(
                err.innermost(),
                CoreError::InvalidConfig { .. } | CoreError::ConfigParse(_)
            ),
            "{path}: {err}"
        );
        assert!(err.to_string().contains(what), "{path}: {err}");
        assert_eq!(
            v.get_attr("scenario").unwrap(),
            before,
            "{path} changed something"
        );
    }
    assert!(v.set_attr("reward.energy", &[json!(1.0)]).is_err()); // one value for two sub-envs
    assert!(v.get_attr("reward.nope").is_err());
}

#[test]
fn terrain_difficulty_and_ranges_change_per_sub_env_on_the_rough_scenario() {
    let sc = scenario("rough", r#"{"episode": {"time_limit_s": 0.3}}"#);
    let mut v = VecEnv::new(sc, 3, 2, AutoresetMode::NextStep).unwrap();
    v.reset(Some(2), None).unwrap();
    v.set_attr(
        "terrain.profile.amplitude_m",
        &[json!(0.015), json!(0.03), json!(0.0)],
    )
    .unwrap();
    v.set_attr(
        "randomization.ranges.terrain.soil.cohesion_pa",
        &[json!([100.0, 800.0]), json!([700.0, 800.0]), json!(null)],
    )
    .unwrap();
    run(&mut v, 0, 7); // past the reset at step 6
    let amplitude =
        |v: &VecEnv, i: usize| match v.env(i).unwrap().episode_scenario().terrain.profile {
            TerrainFamily::Rough { amplitude_m, .. } => amplitude_m,
            _ => f64::NAN,
        };
    assert_eq!([0, 1, 2].map(|i| amplitude(&v, i)), [0.015, 0.03, 0.0]);
    let cohesion = v
        .env(1)
        .unwrap()
        .episode_scenario()
        .terrain
        .soil
        .cohesion_pa;
    assert!(
        cohesion.is_some_and(|c| (700.0..=800.0).contains(&c)),
        "{cohesion:?}"
    );
    // Sub-env 2 no longer draws the cohesion: the base scenario's value (None: the preset's).
    let base = v.scenario().terrain.soil.cohesion_pa;
    assert_eq!(
        v.env(2)
            .unwrap()
            .episode_scenario()
            .terrain
            .soil
            .cohesion_pa,
        base
    );
}

#[test]
fn saved_states_carry_the_live_and_the_pending_scenario() {
    let base = scenario("flat", SHORT);
    let faster = 1.2 * PAPER_SPEED_M_S;
    let mut a = VecEnv::new(base.clone(), 1, 1, AutoresetMode::NextStep).unwrap();
    a.reset(Some(8), None).unwrap();
    a.set_attr("control.commanded_speed_m_s", &[json!(faster)])
        .unwrap();
    run(&mut a, 0, 14); // the change applied at step 12
    a.set_attr("reward.energy", &[json!(3.0)]).unwrap(); // pending
    let saved = a.state(0).unwrap();
    assert!(saved.scenario.is_some() && saved.next_scenario.is_some());
    let text = saved.to_json().unwrap();
    // Onto a fresh vector env of the base scenario: it continues with both changes.
    let mut b = VecEnv::new(base, 1, 1, AutoresetMode::NextStep).unwrap();
    b.set_state(
        0,
        &bekker_env_core::state::EnvState::from_json(&text).unwrap(),
    )
    .unwrap();
    assert_eq!(b.get_attr("reward.energy").unwrap(), [json!(3.0)]);
    assert_eq!(run(&mut a, 14, 20), run(&mut b, 14, 20));
    assert_eq!(b.env(0).unwrap().scenario().reward.energy, 3.0);
    // A state whose scenario is not a live change of the env's is refused.
    let mut other = saved.clone();
    let mut sc = other.scenario.clone().unwrap();
    sc.control.substeps = 5;
    other.scenario_fingerprint = bekker_env_core::state::scenario_fingerprint(&sc);
    other.scenario = Some(sc);
    let err = b.set_state(0, &other).unwrap_err().to_string();
    assert!(err.contains("control.substeps"), "{err}");
}
