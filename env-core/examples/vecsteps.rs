//! Steps a vector env of `paper-slope` (16 sub-envs, one thread, every action 0.6) for 1000 env
//! steps: a fixed amount of work to count instructions of, e.g. with ruts off and on.
//!
//! ```text
//! cargo build --release -p bekker-env-core --example vecsteps
//! valgrind --tool=cachegrind --cache-sim=no target/release/examples/vecsteps [ruts]
//! ```

use bekker_env_core::scenario::ScenarioConfig;
use bekker_env_core::vec_env::{AutoresetMode, VecEnv};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let ruts = std::env::args().nth(1).is_some_and(|a| a == "ruts");
    let mut scenario = serde_json::to_value(ScenarioConfig::builtin("paper-slope")?)?;
    if ruts {
        scenario["rover"]["ruts"] = serde_json::json!(true);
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
