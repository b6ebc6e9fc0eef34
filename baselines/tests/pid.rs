//! The velocity baselines in closed loop on the simulator.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics

use bekker_baselines::{PidGains, VelocityPid, VelocityPidKn};
use bekker_env_core::control::Controller;
use bekker_env_core::env::Env;
use bekker_env_core::scenario::ScenarioConfig;

/// Runs `controller` as a policy (torque / limit) for `steps` env steps; returns the per-step
/// (body speed, slips, torques) records.
fn closed_loop(
    scenario: &str,
    controller: &mut dyn Controller,
    steps: usize,
) -> Vec<(f64, [f64; 3], [f64; 3])> {
    let sc = ScenarioConfig::builtin(scenario).unwrap();
    let limit = sc.rover.motor_torque_limit_nm;
    let mut env = Env::new(sc).unwrap();
    let mut obs = vec![0.0; env.observation_spec().len()];
    env.reset(Some(0), &mut obs).unwrap();
    controller.reset();
    let mut out = Vec::new();
    for _ in 0..steps {
        let torques = controller.torques(&env.control_input());
        let action = torques.map(|t| t / limit);
        env.step(&action, &mut obs).unwrap();
        let info = env.info();
        out.push((info.body_speed_m_s, info.slips, info.torques_nm));
    }
    out
}

#[test]
fn the_pid_holds_the_commanded_speed_on_flat_ground() {
    let mut pid = VelocityPid::new(PidGains::default(), 5.0).unwrap();
    let run = closed_loop("flat", &mut pid, 600); // 30 s
    let v_cmd = 200.0 / 3600.0;
    // Mean speed over the last 10 s within 1% of 200 m/h.
    let tail: Vec<f64> = run[400..].iter().map(|r| r.0).collect();
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    assert!((mean - v_cmd).abs() < 0.01 * v_cmd, "mean speed {mean}");
    // Equal torques on every wheel.
    let (_, _, t) = run[599];
    assert!(t[0] == t[1] && t[1] == t[2]);
}

#[test]
fn velocity_only_control_gives_the_front_wheel_the_highest_slip_on_the_slope() {
    // docs/physics.md, “The paper's experiments” (a): the unloaded front wheel slips most under equal torques.
    let mut pid = VelocityPid::new(PidGains::default(), 5.0).unwrap();
    let run = closed_loop("paper-slope", &mut pid, 1400); // the paper's 70 s
    let (_, slips, _) = run[1399];
    eprintln!("slips after 70 s on 8°: {slips:?}");
    assert!(
        slips[0] > slips[1] && slips[0] > slips[2],
        "slips {slips:?}"
    );
}

#[test]
fn kn_allocation_makes_torques_proportional_to_loads() {
    let loads = [28.0, 29.0, 39.0];
    let kn = VelocityPidKn::load_coefficients(&loads);
    let mean = loads.iter().sum::<f64>() / 3.0;
    for i in 0..3 {
        assert!((kn[i] - loads[i] / mean).abs() < 1e-15);
    }
    assert!((kn.iter().sum::<f64>() - 3.0).abs() < 1e-12);
    assert_eq!(VelocityPidKn::load_coefficients(&[0.0; 3]), [1.0; 3]);
    // In closed loop on the slope the rear (heaviest) wheel gets the most torque.
    let mut kn_pid = VelocityPidKn::new(PidGains::default(), 5.0).unwrap();
    let run = closed_loop("paper-slope", &mut kn_pid, 400);
    let (_, _, t) = run[399];
    assert!(t[2] > t[1] && t[2] > t[0], "torques {t:?}");
}

#[test]
fn the_controllers_are_deterministic() {
    for make in [
        || Box::new(VelocityPid::new(PidGains::default(), 5.0).unwrap()) as Box<dyn Controller>,
        || Box::new(VelocityPidKn::new(PidGains::default(), 5.0).unwrap()) as Box<dyn Controller>,
    ] {
        let a = closed_loop("paper-ditch", make().as_mut(), 300);
        let b = closed_loop("paper-ditch", make().as_mut(), 300);
        assert!(a == b);
    }
}

#[test]
fn bad_gains_are_config_errors_naming_the_gain() {
    let gains = PidGains {
        ki: -1.0,
        ..PidGains::default()
    };
    let err = VelocityPid::new(gains, 5.0).unwrap_err().to_string();
    assert!(err.contains("pid.ki"), "{err}");
    assert!(VelocityPid::new(PidGains::default(), f64::NAN).is_err());
}
