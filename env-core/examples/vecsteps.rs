//! Steps a vector env of `paper-slope` (16 sub-envs, one thread, every action 0.6) for 1000 env
//! steps: a fixed amount of work to count instructions of, e.g. with ruts or slip-sinkage (n₁ =
//! 0.78 on the scenario's soil) off and on.
//!
//! ```text
//! cargo build --release -p bekker-env-core --example vecsteps
//! valgrind --tool=cachegrind --cache-sim=no target/release/examples/vecsteps [ruts] [sinks]
//! ```

use bekker_env_core::scenario::ScenarioConfig;
use bekker_env_core::vec_env::{AutoresetMode, VecEnv};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut scenario = serde_json::to_value(ScenarioConfig::builtin("paper-slope")?)?;
    if args.iter().any(|a| a == "ruts") {
        scenario["rover"]["ruts"] = serde_json::json!(true);
    }
    if args.iter().any(|a| a == "sinks") {
        scenario["terrain"]["soil"]["slip_sinkage_exponent"] = serde_json::json!(0.78);
    }
    let scenario: ScenarioConfig = serde_json::from_value(scenario)?;
    let n = 16;
    let mut env = VecEnv::new(scenario, n, 1, AutoresetMode::NextStep)?;
    env.reset(Some(0), None)?;
    let actions = vec![0.6; n * 3];
    for _ in 0..1000 {
        env.step(&actions)?;
    }
    Ok(())
}
