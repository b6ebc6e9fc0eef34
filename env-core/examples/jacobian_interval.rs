//! What reusing the stiff partials costs in accuracy and saves in time: a 70 s slope climb (8°)
//! and a ditch crossing under the paper-speed hold at the default 5 ms step, for
//! `jacobian_interval` = 1 (re-evaluated every step), 2, 5, 10 and 20; final x and positive energy
//! against interval 1, against the 0.5 ms reference, and the wall time per step.
//!
//! `cargo run --release -p bekker-env-core --example jacobian_interval`

use std::sync::Arc;
use std::time::Instant;

use bekker_env_core::drive::SpeedHold;
use bekker_env_core::rover::{Rover, RoverConfig};
use bekker_env_core::terrain::TerrainConfig;

fn run(
    cfg: RoverConfig,
    terrain: &Arc<bekker_env_core::terrain::Terrain>,
    dt: f64,
) -> Result<(f64, f64, f64), Box<dyn std::error::Error>> {
    let mut rover = Rover::new(cfg, terrain.clone(), 0.0)?;
    let mut hold = SpeedHold::paper(cfg.motor_torque_limit_nm);
    let steps = (70.0 / dt).round() as usize;
    let start = Instant::now();
    for _ in 0..steps {
        let u = hold.torques(rover.outputs(), dt);
        rover.step(&u, dt)?;
    }
    let per_step = start.elapsed().as_secs_f64() / steps as f64;
    Ok((
        rover.state().pose.x_m,
        rover.state().energy.positive_j,
        per_step,
    ))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenarios = [
        (
            "slope 8°",
            r#"{"profile": {"family": "slope", "run_in_m": 1.0, "angle_deg": 8.0}}"#,
        ),
        (
            "ditch",
            r#"{"profile": {"family": "ditch", "start_m": 1.0, "depth_m": 0.1, "top_width_m": 0.6, "wall_angle_deg": 30.0}}"#,
        ),
    ];
    println!(
        "| scenario | interval | final x (m) | E+ (J) | ΔE+ vs interval 1 | ΔE+ vs 0.5 ms, interval 1 | µs per step |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (name, json) in scenarios {
        let terrain = Arc::new(serde_json::from_str::<TerrainConfig>(json)?.build(0)?);
        let exact = RoverConfig {
            jacobian_interval: 1,
            ..RoverConfig::default()
        };
        let (_, e_ref, _) = run(exact, &terrain, 0.0005)?;
        let (_, e1, _) = run(exact, &terrain, 0.005)?;
        for interval in [1, 2, 5, 10, 20] {
            let cfg = RoverConfig {
                jacobian_interval: interval,
                ..RoverConfig::default()
            };
            let (x, e, t) = run(cfg, &terrain, 0.005)?;
            println!(
                "| {name} | {interval} | {x:.4} | {e:.2} | {:+.3}% | {:+.3}% | {:.2} |",
                100.0 * (e - e1) / e1,
                100.0 * (e - e_ref) / e_ref,
                t * 1e6
            );
        }
    }
    Ok(())
}
