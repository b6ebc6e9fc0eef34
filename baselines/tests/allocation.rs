//! The model-based references and the prior art: `energy_optimal`'s search finds the least-power
//! split (against a brute-force scan), delivers the demanded pull, and on the paper's slope spends
//! no more than the SMC; the SMC on sensors alone reads nothing privileged; `min_max_tn` lowers
//! max(Tᵢ/Nᵢ) below velocity-only control and the SMC; `slip_tracking` holds its targets.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics

use bekker_baselines::allocation::{
    CURVE_SLIP_MAX, CURVE_SLIP_MIN, CURVE_SLIPS, WheelCurve, least_power_split, wheel_curves,
};
use bekker_baselines::config::ControllerConfig;
use bekker_baselines::rollout::rollout;
use bekker_baselines::slip_tracking::{SlipTracking, SlipTrackingConfig, peak_efficiency_slip};
use bekker_env_core::control::ControlInput;
use bekker_env_core::control::Controller;
use bekker_env_core::drive::SpeedHold;
use bekker_env_core::env::Env;
use bekker_env_core::scenario::ScenarioConfig;

/// An env on the paper's slope driven 20 s by a speed hold, so every wheel moves at speed.
fn moving_on_the_slope() -> Env {
    let sc = ScenarioConfig::builtin("paper-slope").unwrap();
    let limit = sc.rover.motor_torque_limit_nm;
    let mut env = Env::new(sc.clone()).unwrap();
    let mut obs = vec![0.0; env.observation_spec().len()];
    env.reset(Some(0), &mut obs).unwrap();
    let mut hold = SpeedHold::paper(limit);
    for _ in 0..400 {
        let t = hold.torques(env.rover().outputs(), sc.control_dt_s());
        env.step(&t.map(|t| t / limit), &mut obs).unwrap();
    }
    env
}

#[test]
fn the_least_power_split_is_the_brute_force_optimum_and_meets_the_demand() {
    let env = moving_on_the_slope();
    let curves = wheel_curves(&env.control_input());
    assert!(curves.iter().all(Option::is_some));
    let c: Vec<&WheelCurve> = curves.iter().flatten().collect();
    // The demand of equal torques of 1.5 N·m.
    let demand: f64 = c
        .iter()
        .map(|w| w.drawbar_pull_at(w.index_of_torque(1.5)))
        .sum();
    let x = least_power_split(&curves, demand).unwrap();
    let pull: f64 = (0..3).map(|i| c[i].drawbar_pull_at(x[i])).sum();
    assert!(
        (pull - demand).abs() < 1e-6 * demand.abs().max(1.0),
        "{pull} vs {demand}"
    );
    let power: f64 = (0..3).map(|i| c[i].power_at(x[i])).sum();
    // Brute force over a grid 4× finer than the search's coarse one, the last wheel solved from
    // the constraint: nothing beats the search by more than its interpolation error.
    let mut best = f64::INFINITY;
    let n = 4 * (CURVE_SLIPS - 1);
    for j in 0..=n {
        for k in 0..=n {
            let (a, b) = (j as f64 / 4.0, k as f64 / 4.0);
            let rest = demand - c[0].drawbar_pull_at(a) - c[1].drawbar_pull_at(b);
            if let Some(l) = c[2].index_of_pull(rest) {
                best = best.min(c[0].power_at(a) + c[1].power_at(b) + c[2].power_at(l));
            }
        }
    }
    assert!(
        power <= best * (1.0 + 1e-3),
        "search {power} W, brute force {best} W"
    );
    // And it beats the equal-torque split it was asked to improve on.
    let equal: f64 = c.iter().map(|w| w.power_at(w.index_of_torque(1.5))).sum();
    assert!(power <= equal + 1e-9, "{power} vs equal torques {equal}");
}

#[test]
fn energy_optimal_spends_no_more_than_the_smc_on_the_slope() {
    // On steady terrain equal slips are within 0.1% of the least-power split (the quasi-static
    // check above): energy_optimal may save little, but must not spend more than the SMC.
    let sc = ScenarioConfig::builtin("paper-slope").unwrap();
    let by = |name: &str| {
        let (_, m) = rollout(&sc, &ControllerConfig::by_name(name).unwrap(), 0).unwrap();
        m
    };
    let (optimal, smc, velocity) = (by("energy_optimal"), by("smc"), by("velocity_pid"));
    assert!(
        optimal.energy_j <= smc.energy_j,
        "{} vs {}",
        optimal.energy_j,
        smc.energy_j
    );
    // It saves 0.6% (190.0 J against 191.2 J with the partials fresh at every step; the same
    // with the finite-difference partials of the first implementation at jacobian_interval = 1).
    assert!(optimal.energy_j > 0.99 * smc.energy_j);
    assert!(optimal.energy_j < 0.85 * velocity.energy_j);
    assert!((optimal.distance_m - smc.distance_m).abs() < 0.01);
}

#[test]
fn the_sensor_only_smc_reads_nothing_privileged() {
    // The same observation with the privileged state replaced by garbage: the same torques.
    let env = moving_on_the_slope();
    let config = ControllerConfig::from_json(r#"{"kind": "smc", "sensing": "sensors"}"#).unwrap();
    let mut a = config.build().unwrap();
    let mut b = config.build().unwrap();
    let mut garbage = *env.rover().outputs();
    for w in &mut garbage.wheels {
        w.slip = 0.9;
        w.normal_load_n = 1000.0;
        w.soil_torque_nm = -3.0;
        w.tangential_speed_m_s = 7.0;
        w.absolute_spin_rate_rad_s = 1.0;
        w.contacts = 0;
    }
    for _ in 0..5 {
        let honest = env.control_input();
        let fake = ControlInput {
            privileged: &garbage,
            ..honest
        };
        assert_eq!(a.torques(&honest), b.torques(&fake));
    }
    // The privileged SMC does read it.
    let mut p = ControllerConfig::by_name("smc").unwrap().build().unwrap();
    let mut q = ControllerConfig::by_name("smc").unwrap().build().unwrap();
    let honest = env.control_input();
    let fake = ControlInput {
        privileged: &garbage,
        ..honest
    };
    assert_ne!(p.torques(&honest), q.torques(&fake));
}

#[test]
fn the_sensor_only_smc_converges_the_estimated_slips_on_the_slope() {
    let sc = ScenarioConfig::builtin("paper-slope").unwrap();
    let config = ControllerConfig::from_json(r#"{"kind": "smc", "sensing": "sensors"}"#).unwrap();
    let (_, m) = rollout(&sc, &config, 0).unwrap();
    let (lo, hi) = m
        .final_slip
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &s| {
            (a.min(s), b.max(s))
        });
    assert!(hi - lo < 0.01, "final slips {:?}", m.final_slip);
}

#[test]
fn min_max_tn_lowers_the_largest_torque_per_load_below_velocity_only_and_the_smc() {
    // Iagnemma & Dubowsky's criterion on the paper's 8° slope, all three at the same commanded
    // speed (they cover the same distance to 1 cm).
    let sc = ScenarioConfig::builtin("paper-slope").unwrap();
    let by = |name: &str| {
        let (_, m) = rollout(&sc, &ControllerConfig::by_name(name).unwrap(), 0).unwrap();
        m
    };
    let (tn, smc, velocity) = (by("min_max_tn"), by("smc"), by("velocity_pid"));
    assert!((tn.distance_m - smc.distance_m).abs() < 0.01);
    assert!((tn.distance_m - velocity.distance_m).abs() < 0.01);
    let ratio = |m: &bekker_baselines::rollout::EpisodeMetrics| m.mean_max_torque_per_load_m;
    assert!(
        ratio(&tn) < ratio(&smc),
        "{} vs smc {}",
        ratio(&tn),
        ratio(&smc)
    );
    assert!(
        ratio(&tn) < ratio(&velocity),
        "{} vs velocity {}",
        ratio(&tn),
        ratio(&velocity)
    );
}

#[test]
fn slip_tracking_holds_each_wheel_within_002_of_its_target_on_the_slope() {
    let sc = ScenarioConfig::builtin("paper-slope").unwrap();
    let limit = sc.rover.motor_torque_limit_nm;
    let mut env = Env::new(sc).unwrap();
    let mut obs = vec![0.0; env.observation_spec().len()];
    env.reset(Some(0), &mut obs).unwrap();
    let mut c = SlipTracking::new(SlipTrackingConfig::default()).unwrap();
    let mut worst: f64 = 0.0;
    let mut engaged_steps = 0;
    for _ in 0..1400 {
        let torques = c.torques(&env.control_input());
        env.step(&torques.map(|t| t / limit), &mut obs).unwrap();
        // After the start from rest (10 s), every wheel's slip at the end of the step is the
        // target the loop was given for it.
        if env.info().time_s >= 10.0 && c.engaged() {
            engaged_steps += 1;
            for (slip, target) in env.info().slips.iter().zip(c.targets()) {
                worst = worst.max((slip - target).abs());
            }
        }
    }
    assert!(engaged_steps > 1000, "{engaged_steps}");
    assert!(worst < 0.02, "largest |λ − λ*| {worst}");
}

#[test]
fn the_peak_efficiency_slip_is_where_pull_per_power_peaks() {
    // About 0.39 on lunar-nominal at the loads of the slope (the README's plot): the curve's
    // η = DP r (1 − λ)/T is lower one grid step either side.
    let env = moving_on_the_slope();
    let step = (CURVE_SLIP_MAX - CURVE_SLIP_MIN) / (CURVE_SLIPS - 1) as f64;
    for curve in wheel_curves(&env.control_input()).iter().flatten() {
        let slip = peak_efficiency_slip(curve);
        assert!((0.33..0.45).contains(&slip), "{slip}");
        let j = ((slip - CURVE_SLIP_MIN) / step).round() as usize;
        let eta = |j: usize| {
            let s = CURVE_SLIP_MIN + j as f64 * step;
            curve.drawbar_pull_n[j] * (1.0 - s) / curve.torque_nm[j]
        };
        assert!(eta(j) >= eta(j - 1) && eta(j) >= eta(j + 1));
    }
}
