//! The sliding-mode controller: its slip model against the simulator, its reaching condition in
//! closed loop, determinism, configs, and the paper's claims (docs/physics.md, “The paper's experiments”) on our physics.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics

use std::sync::Arc;

use bekker_baselines::config::ControllerConfig;
use bekker_baselines::policy::Policy;
use bekker_baselines::rollout::{evaluate, rollout};
use bekker_baselines::smc::{Smc, SmcConfig, Strategy, Surface, slip_dynamics};
use bekker_env_core::control::Controller;
use bekker_env_core::drive::SpeedHold;
use bekker_env_core::env::Env;
use bekker_env_core::rover::{Rover, RoverConfig};
use bekker_env_core::scenario::{ActionMode, ScenarioConfig};
use bekker_env_core::terrain::TerrainConfig;
use bekker_env_core::vec_env::{AutoresetMode, VecEnv};

fn slope_rover() -> Rover {
    let terrain: TerrainConfig = serde_json::from_str(
        r#"{"profile": {"family": "slope", "run_in_m": -1.0, "angle_deg": 8.0}}"#,
    )
    .unwrap();
    let terrain = Arc::new(terrain.build(0).unwrap());
    Rover::new(RoverConfig::default(), terrain, 0.0).unwrap()
}

/// λ, ω_abs, v_t and the link rate of every wheel.
fn wheel_kinematics(rover: &Rover) -> [(f64, f64, f64, f64); 3] {
    rover.outputs().wheels.map(|w| {
        (
            w.slip,
            w.absolute_spin_rate_rad_s,
            w.tangential_speed_m_s,
            w.spin_rate_rad_s - w.absolute_spin_rate_rad_s,
        )
    })
}

#[test]
fn the_slip_model_matches_the_simulators_finite_difference_slip_rate() {
    // λ̇ = f + B u (smc.rs module docs): from a moving state on the 8° slope, step the simulator by
    // h = 1e-5 s with two torque sets and difference λ. The accelerations v̇, Ω̇ that enter f are
    // taken from the same steps (they are the body's response, not part of the wheel model); what
    // is checked is the wheel model: B and the −B T_s term, i.e. the whole of f + B u.
    let mut rover = slope_rover();
    let cfg = *rover.config();
    let mut hold = SpeedHold::paper(cfg.motor_torque_limit_nm);
    for _ in 0..(20.0 / 0.005) as usize {
        let t = hold.torques(rover.outputs(), 0.005);
        rover.step(&t, 0.005).unwrap();
    }
    let base = hold.torques(rover.outputs(), 0.005);
    // The wheel outputs of a step are at its start state; refresh them to the current one.
    rover.refresh_outputs();
    let snapshot = rover.snapshot();
    let before = wheel_kinematics(&rover);
    let h = 1e-5;
    let r = cfg.wheel.radius_m;
    let mut rates = Vec::new();
    for delta in [0.0, 0.2] {
        rover.restore(snapshot);
        let u = base.map(|t| t + delta);
        rover.step(&u, h).unwrap();
        rover.refresh_outputs();
        let after = wheel_kinematics(&rover);
        for i in 0..3 {
            let (slip0, omega0, v0, link0) = before[i];
            let (slip1, _, v1, link1) = after[i];
            let fd = (slip1 - slip0) / h;
            let w = &snapshot.outputs.wheels[i];
            let model = slip_dynamics(
                r * omega0,
                v0,
                w.soil_torque_nm,
                (link1 - link0) / h,
                (v1 - v0) / h,
                r,
                cfg.wheel_spin_inertia_kg_m2,
                cfg.slip_velocity_epsilon_m_s,
            );
            let predicted = model.f + model.b * u[i];
            // The implicit step is first order: the FD differs from the derivative at t by O(h).
            let tol = 0.02 * fd.abs().max(model.b * 0.2);
            assert!(
                (fd - predicted).abs() < tol,
                "wheel {i}, Δu {delta}: FD λ̇ {fd} vs f + B u {predicted} (f {}, B {})",
                model.f,
                model.b
            );
            rates.push((fd, model.b));
        }
    }
    // ∂λ̇/∂u = B directly: the difference of the two runs' FD rates over Δu = 0.2 N·m.
    for i in 0..3 {
        let dbdu = (rates[3 + i].0 - rates[i].0) / 0.2;
        let b = rates[i].1;
        assert!(
            (dbdu - b).abs() < 0.02 * b,
            "wheel {i}: ∂λ̇/∂u {dbdu} vs B {b}"
        );
        // Driving branch: B = (1 − λ)/(I_w ω_abs) (hand derivation in the module docs).
        let (slip, omega, _, _) = before[i];
        let hand = (1.0 - slip) / (cfg.wheel_spin_inertia_kg_m2 * omega);
        assert!(
            (b - hand).abs() < 1e-9 * hand,
            "wheel {i}: B {b} vs (1−λ)/(I_w ω) {hand}"
        );
    }
}

#[test]
fn slip_dynamics_covers_the_braking_and_rest_branches() {
    let (r, iw, eps) = (0.15, 0.05, 1e-3);
    // Braking, a < v: λ = a/v − 1, B = r/(I_w v), f = −B T_s − (1 + λ) v̇/v − r Ω̇/v.
    let (a, v, ts, link_accel, accel) = (0.04, 0.05, -0.3, 0.01, 0.002);
    let d = slip_dynamics(a, v, ts, link_accel, accel, r, iw, eps);
    let slip = a / v - 1.0;
    let b = r / (iw * v);
    assert!((d.b - b).abs() < 1e-12 * b);
    let f = -b * ts - (1.0 + slip) * accel / v - r * link_accel / v;
    assert!((d.f - f).abs() < 1e-12 * f.abs(), "{} vs {f}", d.f);
    // Near rest the regularised slip (a − v)/v_eps: B = r/(I_w v_eps).
    let d = slip_dynamics(2e-4, 1e-4, 0.0, 0.0, 0.0, r, iw, eps);
    assert!((d.b - r / (iw * eps)).abs() < 1e-9 * d.b);
    // A clamped slip (spinning in place) is out of the model's reach: B = 0.
    assert_eq!(slip_dynamics(0.5, 0.0, 1.0, 0.0, 0.0, r, iw, eps).b, 0.0);
}

/// Runs `smc` from rest on `scenario` for `steps` env steps. Over the steps in `kick` a torque
/// disturbance `kick_nm` is added to the SMC's torques (pushing the slips apart). Per step: the
/// surfaces, and whether the step counts: the SMC has been engaged for at least
/// `SETTLE_STEPS`, and the step applied its own torques as commanded (no disturbance, not clipped
/// by the limit or by the speed envelope at the step's start or end).
fn smc_run(
    scenario: &str,
    smc: &mut Smc,
    steps: usize,
    kick: std::ops::Range<usize>,
    kick_nm: [f64; 3],
) -> Vec<([f64; 3], bool)> {
    let sc = ScenarioConfig::builtin(scenario).unwrap();
    let limit = sc.rover.motor_torque_limit_nm;
    let mut env = Env::new(sc).unwrap();
    let mut obs = vec![0.0; env.observation_spec().len()];
    env.reset(Some(0), &mut obs).unwrap();
    smc.reset();
    let mut out = Vec::new();
    let mut engaged_for = 0;
    for k in 0..steps {
        let mut torques = smc.torques(&env.control_input());
        engaged_for = if smc.engaged() { engaged_for + 1 } else { 0 };
        let kicked = kick.contains(&k);
        if kicked {
            torques = [0, 1, 2].map(|i| torques[i] + kick_nm[i]);
        }
        let before = [0, 1, 2].map(|i| env.rover().torque_bounds(i).unwrap());
        env.step(&torques.map(|t| t / limit), &mut obs).unwrap();
        let after = [0, 1, 2].map(|i| env.rover().torque_bounds(i).unwrap());
        let applied = env.info().torques_nm;
        let delivered = (0..3).all(|i| {
            let inside = |(lo, hi): (f64, f64)| torques[i] > lo && torques[i] < hi;
            inside(before[i]) && inside(after[i]) && (applied[i] - torques[i]).abs() < 1e-12
        });
        out.push((
            smc.surfaces(),
            delivered && !kicked && engaged_for > SETTLE_STEPS,
        ));
    }
    out
}

/// Env steps (1.5 s) after the SMC engages during which the reaching condition is not asserted.
const SETTLE_STEPS: usize = 20;

/// (checks, violations) of s·ṡ < 0 outside the boundary layer along a run of `smc_run`.
fn reaching_checks(run: &[([f64; 3], bool)], layer: f64) -> (usize, Vec<(usize, usize, f64, f64)>) {
    let (mut checked, mut violations) = (0, Vec::new());
    for k in 0..run.len() - 1 {
        let (s, counts) = run[k];
        if !counts {
            continue;
        }
        for (i, &si) in s.iter().enumerate() {
            if si.abs() > layer {
                checked += 1;
                let ds = run[k + 1].0[i] - si;
                if si * ds >= 0.0 {
                    violations.push((k, i, si, ds));
                }
            }
        }
    }
    (checked, violations)
}

#[test]
fn the_reaching_condition_holds_outside_the_boundary_layer_in_closed_loop() {
    // s·ṡ < 0 wherever |s| > Δ (docs/physics.md, “Controllers”), with ṡ the difference of s over the next env step,
    // along the paper's 70 s slope run with the default SMC (integral surface): the slips start
    // apart as the rover gets going, and the SMC reaches its surface. Left out: steps where a
    // motor could not deliver the SMC's torque (limit or speed envelope: no deliverable torque
    // meets the reaching law), and the first 1 s after the SMC engages (it takes over from the
    // velocity PID at half speed, mid spin-up): there the body pitches and the loads shift faster
    // than the 20 Hz loop follows, and the condition fails for about 0.6 s.
    let config = SmcConfig::default();
    let mut smc = Smc::new(config).unwrap();
    let run = smc_run("paper-slope", &mut smc, 1400, 0..0, [0.0; 3]);
    let (checked, violations) = reaching_checks(&run, config.boundary_layer);
    assert!(checked >= 10, "only {checked} checks outside the layer");
    assert!(violations.is_empty(), "s·ṡ ≥ 0 at {violations:?}");
}

#[test]
fn where_the_reaching_condition_fails_it_is_measured() {
    // What the SMC does not achieve, pinned so a change shows (README, "The SMC"). In the ditch
    // the terrain keeps disturbing the slips: outside the layer s·ṡ < 0 holds at about 2 steps in
    // 3 (measured 606 of 905 at 20 Hz; with the partials reused for 5 steps 599 of 907, and at a
    // 200 Hz control rate 444 of 712, so it is not the sampling). The
    // reaching law with α = 1 is −(ε + k) s outside the layer, linear, with no switching margin
    // over a disturbance. A 0.25 s torque kick of +1/−0.6 N·m on the slope pushes the front wheel
    // past its traction peak (λ → 1, B → 0) and the condition fails, on and off, for ~4 s after.
    let config = SmcConfig::default();
    let mut smc = Smc::new(config).unwrap();
    let run = smc_run("paper-ditch", &mut smc, 1400, 0..0, [0.0; 3]);
    let (checked, violations) = reaching_checks(&run, config.boundary_layer);
    let held = 1.0 - violations.len() as f64 / checked as f64;
    eprintln!("ditch: {checked} checks, held at {held:.3}");
    assert!(
        checked > 500 && (0.55..0.8).contains(&held),
        "{checked} checks, held {held}"
    );
    let run = smc_run("paper-slope", &mut smc, 1400, 600..605, [1.0, -0.6, 0.0]);
    let (_, violations) = reaching_checks(&run, config.boundary_layer);
    assert!(!violations.is_empty());
    let last = violations.iter().map(|v| v.0).max().unwrap();
    eprintln!("kick: last violation at step {last}");
    assert!(
        violations.iter().all(|v| (600..700).contains(&v.0)),
        "{violations:?}"
    );
    // The paper's surface (ė differenced) fails at scattered steps on the slope too.
    let paper = SmcConfig {
        surface: Surface::Paper,
        ..config
    };
    let mut smc = Smc::new(paper).unwrap();
    let run = smc_run("paper-slope", &mut smc, 1400, 0..0, [0.0; 3]);
    let (checked, violations) = reaching_checks(&run, paper.boundary_layer);
    eprintln!(
        "paper surface, slope: {checked} checks, {} violations",
        violations.len()
    );
    assert!(!violations.is_empty());
}

#[test]
fn undo_puts_the_controller_back() {
    let sc = ScenarioConfig::builtin("paper-slope").unwrap();
    let mut env = Env::new(sc).unwrap();
    let mut obs = vec![0.0; env.observation_spec().len()];
    env.reset(Some(0), &mut obs).unwrap();
    let mut configs: Vec<ControllerConfig> = ControllerConfig::NAMES
        .iter()
        .map(|n| ControllerConfig::by_name(n).unwrap())
        .collect();
    for strategy in [Strategy::Limiter, Strategy::Cascade] {
        configs.push(ControllerConfig::Smc(SmcConfig {
            strategy,
            ..SmcConfig::default()
        }));
    }
    for config in configs {
        let mut c = config.build().unwrap();
        // Long enough for the SMC to engage (and, in cascade, to stop stepping its PID).
        for _ in 0..60 {
            let t = c.torques(&env.control_input());
            env.step(&t.map(|x| x / 5.0), &mut obs).unwrap();
        }
        let mut twin = c.boxed_clone();
        let first = c.torques(&env.control_input());
        c.undo();
        let again = c.torques(&env.control_input());
        assert_eq!(first, again, "{config:?}");
        // And the state after undo + redo is the twin's after one call: the next calls agree too.
        twin.torques(&env.control_input());
        for _ in 0..30 {
            let a = c.torques(&env.control_input());
            let b = twin.torques(&env.control_input());
            assert_eq!(a, b, "{config:?}");
            env.step(&a.map(|x| x / 5.0), &mut obs).unwrap();
        }
    }
}

#[test]
fn every_controller_is_deterministic_and_thread_count_independent() {
    let sc = ScenarioConfig::builtin("paper-ditch").unwrap();
    for name in ControllerConfig::NAMES {
        let c = ControllerConfig::by_name(name).unwrap();
        let (a, _) = rollout(&sc, &c, 3).unwrap();
        let (b, _) = rollout(&sc, &c, 3).unwrap();
        assert_eq!(a, b, "{name}: two runs differ");
    }
    // In a batch on the vector env (autoreset), with 1 and 2 threads: bit-identical.
    let mut sc = ScenarioConfig::builtin("rough").unwrap();
    sc.episode.time_limit_s = 4.0;
    let smc = ControllerConfig::by_name("smc").unwrap();
    let mut runs = Vec::new();
    for threads in [1, 2] {
        let mut venv = VecEnv::new(sc.clone(), 4, threads, AutoresetMode::NextStep).unwrap();
        let mut policy = Policy::new(smc.build().unwrap());
        venv.reset(Some(11), None).unwrap();
        let mut actions = vec![0.0; 12];
        let mut trace = Vec::new();
        for _ in 0..200 {
            let obs = venv.observations().to_vec();
            policy.act_batch(&venv, &obs, &mut actions).unwrap();
            venv.step(&actions).unwrap();
            trace.extend_from_slice(venv.observations());
        }
        runs.push(trace);
    }
    assert_eq!(runs[0], runs[1]);
    // The parallel evaluation gives the serial results in seed order.
    let seeds = [5, 1, 9];
    let parallel = evaluate(&sc, &smc, &seeds, 2).unwrap();
    for (m, &seed) in parallel.iter().zip(&seeds) {
        // Debug strings: the metrics hold NaN (no goal), which is never == itself.
        let serial = rollout(&sc, &smc, seed).unwrap().1;
        assert_eq!(format!("{m:?}"), format!("{serial:?}"));
    }
}

#[test]
fn residual_mode_with_a_zero_action_is_the_smc() {
    // The env's residual mode adds the action to its base controller: a zero action must give
    // the same trajectory as the SMC acting as a policy on a torque-mode env.
    let sc = ScenarioConfig::builtin("paper-slope").unwrap();
    let mut residual_sc = sc.clone();
    residual_sc.control.action_mode = ActionMode::Residual;
    let smc = ControllerConfig::by_name("smc").unwrap();
    let mut residual =
        Env::with_base_controller(residual_sc.clone(), smc.build().unwrap()).unwrap();
    let mut torque = Env::new(sc).unwrap();
    let mut policy = Policy::new(smc.build().unwrap());
    let n = torque.observation_spec().len();
    let (mut o1, mut o2) = (vec![0.0; n], vec![0.0; n]);
    residual.reset(Some(2), &mut o1).unwrap();
    torque.reset(Some(2), &mut o2).unwrap();
    for _ in 0..300 {
        residual.step(&[0.0; 3], &mut o1).unwrap();
        let a = policy.act(&torque, &o2).unwrap();
        torque.step(&a, &mut o2).unwrap();
    }
    assert_eq!(o1, o2);
    // Residual mode without a base controller is refused at construction, naming the field.
    let err = Env::new(residual_sc).unwrap_err().to_string();
    assert!(err.contains("control.action_mode"), "{err}");
    // And a policy refuses to drive a residual env.
    let err = policy.act(&residual, &o1).unwrap_err().to_string();
    assert!(err.contains("residual"), "{err}");
}

#[test]
fn configs_parse_by_name_and_refuse_unknown_fields_and_bad_values() {
    let c =
        ControllerConfig::from_json(r#"{"kind": "smc", "strategy": "cascade", "k": 6}"#).unwrap();
    match c {
        ControllerConfig::Smc(s) => {
            assert_eq!(s.strategy, Strategy::Cascade);
            assert_eq!(s.k, 6.0);
            assert_eq!(s.r1, SmcConfig::default().r1);
        }
        other => panic!("{other:?}"),
    }
    let round = ControllerConfig::from_json(&c.to_json()).unwrap();
    assert_eq!(round, c);
    let err = ControllerConfig::from_json(r#"{"kind": "smc", "kk": 6}"#)
        .unwrap_err()
        .to_string();
    assert!(err.contains("kk"), "{err}");
    let err = ControllerConfig::from_json(r#"{"kind": "velocity_pid", "pid": {"kq": 1}}"#)
        .unwrap_err()
        .to_string();
    assert!(err.contains("pid") && err.contains("kq"), "{err}");
    let err = ControllerConfig::by_name("mpc").unwrap_err().to_string();
    assert!(
        err.contains("smc") && err.contains("velocity_pid_kn"),
        "{err}"
    );
    let err = ControllerConfig::from_json(r#"{"kind": "smc", "boundary_layer": 0}"#)
        .unwrap()
        .build()
        .unwrap_err()
        .to_string();
    assert!(err.contains("smc.boundary_layer"), "{err}");
}

#[test]
fn the_papers_claims_on_our_physics() {
    // docs/physics.md, “The paper's experiments” / issue 6: on the slope, velocity-only control gives the front wheel the highest
    // slip; the SMC's three slips converge to within a few percent (here: 0.02 of each other over
    // the last 10 s); the SMC spends less energy than velocity-only control on slope and ditch.
    let pid = ControllerConfig::by_name("velocity_pid").unwrap();
    let smc = ControllerConfig::by_name("smc").unwrap();
    let slope = ScenarioConfig::builtin("paper-slope").unwrap();
    let ditch = ScenarioConfig::builtin("paper-ditch").unwrap();
    let (_, p) = rollout(&slope, &pid, 0).unwrap();
    let (_, s) = rollout(&slope, &smc, 0).unwrap();
    assert!(
        p.final_slip[0] > p.final_slip[1] && p.final_slip[0] > p.final_slip[2],
        "velocity-only final slips {:?}",
        p.final_slip
    );
    let spread = s.final_slip.iter().cloned().fold(f64::MIN, f64::max)
        - s.final_slip.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread < 0.02, "smc final slips {:?}", s.final_slip);
    assert!(
        s.energy_j < p.energy_j,
        "slope: smc {} J vs pid {} J",
        s.energy_j,
        p.energy_j
    );
    let (_, p) = rollout(&ditch, &pid, 0).unwrap();
    let (_, s) = rollout(&ditch, &smc, 0).unwrap();
    assert!(
        s.energy_j < p.energy_j,
        "ditch: smc {} J vs pid {} J",
        s.energy_j,
        p.energy_j
    );
    // Both cover the same ground at the commanded speed (within 2%).
    assert!((s.distance_m - p.distance_m).abs() < 0.02 * p.distance_m);
}
