//! Issue 14: every accepted config is physically valid. One test per finding (2, 3, 4, 5, 6, 8),
//! each with the issue's reproducer: a config the issue found accepted and failing is now either
//! refused with a config error naming its field, or runs.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics

use std::sync::Arc;

use bekker_env_core::env::Env;
use bekker_env_core::error::CoreError;
use bekker_env_core::rover::{MAX_STEP_PER_MOTOR_TIME_CONSTANT, NUM_WHEELS, Rover};
use bekker_env_core::scenario::{BUILTIN_SCENARIOS, ScenarioConfig};
use bekker_env_core::terrain::{BYTES_PER_VERTEX, MAX_ROUGH_SAMPLES, TerrainConfig};

fn built(name: &str, overrides: &str) -> Result<ScenarioConfig, CoreError> {
    ScenarioConfig::builtin(name)?.with_overrides(overrides)
}

/// The field a config error names, or a panic with the error.
fn refused_field(result: Result<ScenarioConfig, CoreError>) -> (String, String) {
    match result {
        Err(CoreError::InvalidConfig { field, reason }) => (field, reason),
        other => panic!("expected a config error, got {other:?}"),
    }
}

/// Finding 2: the slope family accepts ±60°, and the rover is placed on every such slope (the
/// whole rover on the incline; before, anything above ~15.6° was a "singular placement" input
/// error). On a uniform incline the three axles sit on one line parallel to it, so the rest pose
/// has the body pitched by the slope angle and the bogie straight (geometry of docs/physics.md, “The rocker-bogie half-rover”).
#[test]
fn the_rover_is_placed_on_every_accepted_slope() {
    for angle in (-60..=60).step_by(5) {
        let sc = built(
            "paper-slope",
            &format!(r#"{{"terrain": {{"profile": {{"angle_deg": {angle}}}}}}}"#),
        )
        .unwrap();
        let mut env = Env::new(sc).unwrap_or_else(|e| panic!("{angle}°: {e}"));
        let mut obs = vec![0.0; env.observation_spec().len()];
        env.reset(Some(0), &mut obs).unwrap();
        let pose = env.rover().state().pose;
        let want = f64::from(angle).to_radians();
        assert!(
            (pose.pitch_rad - want).abs() < 1e-6,
            "{angle}°: pitch {}",
            pose.pitch_rad
        );
        assert!(
            pose.bogie_rad.abs() < 1e-6,
            "{angle}°: bogie {}",
            pose.bogie_rad
        );
    }
}

/// Finding 3: at a 50 ms physics step with torques reversed at every step, the `rough`
/// scenario's wheels chattered up to 258 rad/s (50× the 5 rad/s no-load speed) and threw the
/// rover over in 1.2 s, reported as an ordinary tip-over. The scenario now refuses the step
/// (allowed up to 10 ms). Stepped that way directly, the rover splits the steps whose
/// linearisation does not hold (`Rover::step`'s step control) and stays upright and on the
/// ground for the 10 s; at 100 ms steps the halves (down to 1.6 ms) no longer hold it, and it
/// reports `Diverged` before it tips (at step 48, measured), its state left as it was before
/// the failing step.
#[test]
fn a_non_physical_state_is_diverged_never_an_ending() {
    let (field, _) = refused_field(built(
        "rough",
        r#"{"control": {"physics_dt_s": 0.05, "substeps": 1}}"#,
    ));
    assert_eq!(field, "control.physics_dt_s");

    // The episode the issue ran: the `rough` scenario's first reset with seed 0 (its drawn
    // soil and terrain), stepped directly (`Rover::step` accepts up to 200 ms).
    let mut env = Env::new(ScenarioConfig::builtin("rough").unwrap()).unwrap();
    let mut obs = vec![0.0; env.observation_spec().len()];
    env.reset(Some(0), &mut obs).unwrap();
    let sc = env.episode_scenario().clone();
    let tip = sc.episode.tipover_pitch_deg.to_radians();
    let run = |dt: f64| {
        let terrain = Arc::clone(env.rover().terrain());
        let mut rover = Rover::new(sc.rover, terrain, sc.start_x_m).unwrap();
        for k in 0..200 {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            let before = rover.snapshot();
            match rover.step(&[5.0 * sign; NUM_WHEELS], dt) {
                Ok(()) => assert!(
                    rover.state().pose.pitch_rad.abs() <= tip,
                    "{dt} s: tipped over at step {k} without a divergence being reported"
                ),
                Err(e) => {
                    assert_eq!(
                        rover.snapshot(),
                        before,
                        "the failing step changed the state"
                    );
                    return (Some(e), rover);
                }
            }
        }
        (None, rover)
    };
    let (err, rover) = run(0.05);
    assert!(err.is_none(), "{err:?}");
    let pose = rover.state().pose;
    assert!(
        pose.pitch_rad.abs() < 0.1 && pose.bogie_rad.abs() < 0.1 && pose.x_m.abs() < 1.0,
        "{pose:?}"
    );
    let err = run(0.1)
        .0
        .expect("the 100 ms alternating run no longer diverges");
    assert!(matches!(err, CoreError::Diverged { .. }), "{err}");
    assert!(err.to_string().contains("spins at"), "{err}");
}

/// Finding 4: a commanded speed of 5e-324 m/s gave a reward of −∞, 1e-6 m/s −1e4 per step, and
/// a torque limit of 5e-324 N·m NaN. Each is a config error now; so is a commanded speed too slow
/// for the motors (the reward's per-step scale ω0 r / v* above 1000). At the slowest accepted
/// speed, a full-torque run's per-step rewards stay within that scale.
#[test]
fn degenerate_speeds_and_torques_are_refused_and_rewards_stay_bounded() {
    for (overrides, want) in [
        (
            r#"{"control": {"commanded_speed_m_s": 5e-324}}"#,
            "control.commanded_speed_m_s",
        ),
        (
            r#"{"control": {"commanded_speed_m_s": 1e-6}}"#,
            "control.commanded_speed_m_s",
        ),
        (
            r#"{"rover": {"motor_torque_limit_nm": 5e-324}}"#,
            "rover.motor_torque_limit_nm",
        ),
        // ω0 r / v* = 1000 × 0.15 / 0.05 = 3000 > 1000.
        (
            r#"{"control": {"commanded_speed_m_s": 0.05}, "rover": {"motor_no_load_speed_rad_s": 1000}}"#,
            "control.commanded_speed_m_s",
        ),
    ] {
        let (field, reason) = refused_field(built("flat", overrides));
        assert_eq!(field, want, "{overrides}: {reason}");
    }
    let sc = built("flat", r#"{"control": {"commanded_speed_m_s": 0.01}}"#).unwrap();
    let mut env = Env::new(sc).unwrap();
    let mut obs = vec![0.0; env.observation_spec().len()];
    env.reset(Some(0), &mut obs).unwrap();
    for _ in 0..400 {
        let (reward, terminated, truncated) = env.step(&[1.0; 3], &mut obs).unwrap();
        let t = env.info().reward_terms;
        let per_step = reward - t.arrival - t.failure;
        assert!(per_step.is_finite() && per_step.abs() <= 1000.0, "{t:?}");
        if terminated || truncated {
            break;
        }
    }
}

/// Finding 5 (the terrain part): a rough terrain at the finest resolution and the longest length
/// asked for 4e6 samples, about 300 MB per terrain, 20 GB for a 64-env vector env. The sample
/// count is bounded by `MAX_ROUGH_SAMPLES` (2²⁰, ≈ 75 MB), refused naming the field, and the
/// terrain's memory is known before it is built.
#[test]
fn terrain_memory_is_bounded_and_known_before_the_build() {
    let (field, reason) = refused_field(built(
        "rough",
        r#"{"terrain": {"resolution_m": 1e-4, "profile": {"length_m": 1e6}}}"#,
    ));
    assert_eq!(field, "terrain.profile.length_m", "{reason}");
    assert!(MAX_ROUGH_SAMPLES * BYTES_PER_VERTEX as f64 <= 80e6);

    // The rough builtin: (30 − 1) m / 5 mm = 5800 samples, plus 3 (both exact ends and slack).
    let sc = ScenarioConfig::builtin("rough").unwrap();
    let bytes = sc.terrain.estimated_bytes();
    assert!((5803 * BYTES_PER_VERTEX..5803 * BYTES_PER_VERTEX + 4096).contains(&bytes));
    assert!(sc.terrain_per_episode());
    assert_eq!(sc.terrain_bytes(), bytes);
    // A drawn length: the estimate takes the longest.
    let long = built(
        "rough",
        r#"{"randomization": {"ranges": {"terrain.profile.length_m": [20, 60]}}}"#,
    )
    .unwrap();
    let mut at_60 = long.terrain.clone();
    if let bekker_env_core::terrain::TerrainFamily::Rough { length_m, .. } = &mut at_60.profile {
        *length_m = 60.0;
    }
    assert_eq!(long.terrain_bytes(), at_60.estimated_bytes());
    // A fixed terrain is built once and shared.
    assert!(
        !ScenarioConfig::builtin("paper-ditch")
            .unwrap()
            .terrain_per_episode()
    );
    // The largest accepted profile builds (its allocations checked, not aborted).
    let profile = TerrainConfig {
        profile: bekker_env_core::terrain::TerrainFamily::Profile {
            points: (0..MAX_ROUGH_SAMPLES as usize)
                .map(|i| [i as f64 * 1e-3, 0.0])
                .collect(),
        },
        ..TerrainConfig::default()
    };
    assert!(profile.build(0).is_ok());
}

/// Finding 6: a spin inertia of 5e-5 kg·m² diverged at step 10 under full torque and a cohesion
/// of 1e6 Pa in 1.15 s (cohesion, k_c and k_φ were accepted up to the largest float). The spin
/// inertia is checked against the physics step, naming both fields: the motor's (h ≤ 2 τ_m,
/// τ_m = Iw ω0 / T_s) and the soil grip's (h T_grip / Iw ≤ 1 rad/s); the soil's moduli have
/// physical bounds. The builtins sit at h/τ_m = 0.1, twenty times inside the motor's bound.
#[test]
fn unstable_inertias_and_soils_are_refused() {
    let (field, reason) = refused_field(built(
        "flat",
        r#"{"rover": {"wheel_spin_inertia_kg_m2": 5e-5}}"#,
    ));
    assert_eq!(field, "rover.wheel_spin_inertia_kg_m2");
    assert!(reason.contains("control.physics_dt_s"), "{reason}");
    // The motor: τ_m = 0.05 × 5 / T_s; h = 5 ms ≤ 2 τ_m allows T_s ≤ 100 N·m.
    assert!(built("flat", r#"{"rover": {"motor_torque_limit_nm": 99.9}}"#).is_ok());
    let (field, reason) = refused_field(built(
        "flat",
        r#"{"rover": {"motor_torque_limit_nm": 100.1}}"#,
    ));
    assert_eq!(field, "rover.wheel_spin_inertia_kg_m2", "{reason}");
    assert!(reason.contains("τ_m"), "{reason}");
    // The soil's grip: W = 60 kg × 1.62 m/s² / 3 = 32.4 N, r (W tan 35° + 170 Pa × 0.15 m ×
    // 0.15 m × 0.5) = 3.690 N·m, Δω = 5 ms × 3.690 N·m / Iw ≤ 1 rad/s for Iw ≥ 0.01845 kg·m².
    assert!(built("flat", r#"{"rover": {"wheel_spin_inertia_kg_m2": 0.0185}}"#).is_ok());
    let (field, reason) = refused_field(built(
        "flat",
        r#"{"rover": {"wheel_spin_inertia_kg_m2": 0.0184}}"#,
    ));
    assert_eq!(field, "rover.wheel_spin_inertia_kg_m2", "{reason}");
    assert!(reason.contains("grip"), "{reason}");
    for (overrides, want) in [
        (r#"{"cohesion_pa": 1e6}"#, "terrain.soil.cohesion_pa"),
        (r#"{"k_c": 1e300}"#, "terrain.soil.k_c"),
        (r#"{"k_phi": 1e300}"#, "terrain.soil.k_phi"),
        (
            r#"{"shear_modulus_m": 1e-9}"#,
            "terrain.soil.shear_modulus_m",
        ),
        (
            r#"{"friction_angle_deg": 70}"#,
            "terrain.soil.friction_angle_deg",
        ),
        (
            r#"{"sinkage_exponent": 0.01}"#,
            "terrain.soil.sinkage_exponent",
        ),
    ] {
        let json = format!(r#"{{"terrain": {{"soil": {overrides}}}}}"#);
        let (field, reason) = refused_field(built("flat", &json));
        assert_eq!(field, want, "{reason}");
    }
    for name in BUILTIN_SCENARIOS {
        let sc = ScenarioConfig::builtin(name).unwrap();
        let ratio = sc.control.physics_dt_s / sc.rover.motor_time_constant_s();
        assert!(
            ratio * 19.9 <= MAX_STEP_PER_MOTOR_TIME_CONSTANT,
            "{name}: {ratio}"
        );
    }
}

/// Finding 8: only the ends of the ranges were checked, so a box whose ends build but whose
/// inside does not failed every reset after 32 draws. Here the rover starts in front of a 1 m
/// vertical step: at −0.64 m and −0.49 m it is placed (measured), but from −0.635 m to −0.495 m,
/// with its front wheel against the wall, it has no rest pose (measured: 93% of the box). The box is refused at
/// construction, naming the ranges; a box whose fields clash only in part (the ditch's depth
/// and width of the env's redraw test in `tests/env.rs`) is kept.
#[test]
fn a_randomisation_box_that_mostly_fails_is_refused_at_construction() {
    let wall = r#"{"terrain": {"profile": {"family": "step", "start_m": 0, "height_m": 1,
        "face_angle_deg": 90}}, "randomization": {"ranges": {"start_x_m": [-0.64, -0.49]}}}"#;
    let (field, reason) = refused_field(built("flat", wall));
    assert_eq!(field, "randomization.ranges");
    assert!(reason.contains("draws from inside the ranges"), "{reason}");
    assert!(reason.contains("start_x_m"), "{reason}");
    // Each end on its own builds.
    for x in [-0.64, -0.49] {
        let one = format!(
            r#"{{"start_x_m": {x}, "terrain": {{"profile": {{"family": "step", "start_m": 0,
            "height_m": 1, "face_angle_deg": 90}}}}}}"#
        );
        Env::new(built("flat", &one).unwrap()).unwrap();
    }
    // The issue's ditch box: refused (its upper end's bottom width is negative), never a reset
    // error.
    let (field, _) = refused_field(built(
        "paper-ditch",
        r#"{"randomization": {"ranges": {"terrain.profile.depth_m": [1e-6, 100],
            "terrain.profile.top_width_m": [1.2e-4, 0.01]}}}"#,
    ));
    assert_eq!(field, "randomization.ranges");
    assert!(
        built(
            "paper-ditch",
            r#"{"randomization": {"ranges": {"terrain.profile.depth_m": [0.05, 0.2],
                "terrain.profile.top_width_m": [0.3, 0.8]}}}"#,
        )
        .is_ok()
    );
}
