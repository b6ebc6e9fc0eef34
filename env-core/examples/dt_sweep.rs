//! The physics-step sweep of docs/physics.md, “Integration”: a 70 s slope climb (8°) and a ditch crossing (0.1 m deep,
//! 0.6 m wide, 30° walls) under the paper-speed hold, at physics steps from 0.5 ms to 200 ms;
//! final x and positive energy against the 0.5 ms run, and the peak front-wheel slip.
//!
//! `cargo run --release -p bekker-env-core --example dt_sweep`

use std::sync::Arc;

use bekker_env_core::drive::SpeedHold;
use bekker_env_core::rover::{Rover, RoverConfig};
use bekker_env_core::terrain::TerrainConfig;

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
    let dts: [f64; 9] = [0.0005, 0.001, 0.0025, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2];
    let cfg = RoverConfig::default();
    println!(
        "| scenario | dt (ms) | final x (m) | Δx vs 0.5 ms | E+ (J) | ΔE+ vs 0.5 ms | peak front slip |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (name, json) in scenarios {
        let terrain = Arc::new(serde_json::from_str::<TerrainConfig>(json)?.build(0)?);
        let mut reference = None;
        for dt in dts {
            let mut rover = Rover::new(cfg, terrain.clone(), 0.0)?;
            let mut hold = SpeedHold::paper(cfg.motor_torque_limit_nm);
            let mut peak: f64 = 0.0;
            let mut failure = None;
            for _ in 0..(70.0 / dt).round() as usize {
                let u = hold.torques(rover.outputs(), dt);
                if let Err(e) = rover.step(&u, dt) {
                    failure = Some(e);
                    break;
                }
                peak = peak.max(rover.outputs().wheels[0].slip);
            }
            let (x, e) = (rover.state().pose.x_m, rover.state().energy.positive_j);
            let (x0, e0) = *reference.get_or_insert((x, e));
            match failure {
                Some(err) => println!("| {name} | {} | — | — | — | — | {err} |", dt * 1e3),
                None => println!(
                    "| {name} | {} | {x:.4} | {:+.3}% | {e:.2} | {:+.2}% | {peak:.3} |",
                    dt * 1e3,
                    100.0 * (x - x0) / x0,
                    100.0 * (e - e0) / e0
                ),
            }
        }
    }
    Ok(())
}
