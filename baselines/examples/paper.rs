//! The paper's two experiments with every controller and strategy: energy, peak and final slips.
//!
//! `cargo run --release -p bekker-baselines --example paper [json overrides of the SMC]`

#![allow(clippy::unwrap_used, clippy::expect_used)]

use bekker_baselines::config::ControllerConfig;
use bekker_baselines::rollout::rollout;
use bekker_baselines::smc::{SmcConfig, Strategy, Surface};
use bekker_env_core::scenario::ScenarioConfig;

fn main() {
    let extra = std::env::args().nth(1).unwrap_or_else(|| "{}".into());
    let mut controllers = vec![
        (
            "velocity_pid".to_string(),
            ControllerConfig::by_name("velocity_pid").unwrap(),
        ),
        (
            "velocity_pid_kn".to_string(),
            ControllerConfig::by_name("velocity_pid_kn").unwrap(),
        ),
    ];
    for strategy in [Strategy::Additive, Strategy::Limiter, Strategy::Cascade] {
        for surface in [Surface::Integral, Surface::Paper] {
            let base: SmcConfig = serde_json::from_str(&extra).unwrap();
            let cfg = SmcConfig {
                strategy,
                surface,
                ..base
            };
            controllers.push((
                format!("smc {strategy:?}/{surface:?}"),
                ControllerConfig::Smc(cfg),
            ));
        }
    }
    for scenario in ["paper-slope", "paper-ditch"] {
        let sc = ScenarioConfig::builtin(scenario).unwrap();
        println!("{scenario}");
        for (name, c) in &controllers {
            match rollout(&sc, c, 0) {
                Ok((_, m)) => println!(
                    "  {name:28} E {:7.2} J  d {:5.2} m  peak {:?}  final {:?}  dev {:.3} {:?}",
                    m.energy_j,
                    m.distance_m,
                    m.peak_slip.map(|s| (s * 1000.0).round() / 1000.0),
                    m.final_slip.map(|s| (s * 1000.0).round() / 1000.0),
                    m.mean_abs_slip_deviation,
                    m.end_reason
                ),
                Err(e) => println!("  {name:28} error {e}"),
            }
        }
    }
}
