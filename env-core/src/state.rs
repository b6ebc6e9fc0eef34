//! Saved env states: what [`Env::state`](crate::env::Env::state) returns and
//! [`Env::set_state`](crate::env::Env::set_state) restores, for model-predictive control, planning,
//! tree search and checkpoints.
//!
//! An [`EnvState`] is everything an episode's continuation depends on: the rover (pose,
//! velocities, time, energy, the last outputs and reused partials), the episode (start, progress
//! window, statistics, end reason, last observation and info), the env's random generator (its
//! seed, stream and position: noise and the next randomised draw continue as they would have), the
//! episode's drawn scenario and terrain seed when the scenario is randomised (the terrain is
//! rebuilt from them), and the base controller's internal state in `residual` mode. An env
//! restored from it continues bit for bit as the original would have.
//!
//! It serialises to JSON ([`EnvState::to_json`]; every `f64` round-trips exactly, `f32` values
//! are carried as the `f64` they widen to). It is versioned ([`STATE_VERSION`]) and names the
//! scenario it belongs to by a fingerprint of the scenario's resolved JSON, so a state from another
//! scenario, or from another version of the format, is refused with a clear error.

use serde::{Deserialize, Serialize};

use crate::control::Measurements;
use crate::env::{EndReason, StepInfo};
use crate::error::{CoreError, Result};
use crate::rover::{NUM_WHEELS, RoverSnapshot};
use crate::scenario::ScenarioConfig;

/// The `format` field of every saved env state.
pub const STATE_FORMAT: &str = "bekker-env-state";
/// The version of the saved-state layout this build reads and writes. It changes whenever a
/// field is added, removed or changes meaning.
pub const STATE_VERSION: u32 = 1;

/// The generator's position: ChaCha8's key, stream and word position (rand_chacha's own
/// accessors), so that a restored generator continues the same stream.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RngState {
    /// The 32-byte key, as 64 hex digits.
    pub seed_hex: String,
    /// The stream.
    pub stream: u64,
    /// Position in the stream, in 32-bit words.
    pub word_pos: u128,
}

/// A randomised episode's draw: its scenario (fields drawn) and terrain seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeDraw {
    /// The episode's scenario.
    pub scenario: ScenarioConfig,
    /// The seed its terrain was built with.
    pub terrain_seed: u64,
}

/// The immobilised check's window: x offsets from the episode's start at each step, m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProgressWindow {
    /// The ring buffer (f32 values widened to f64).
    pub offsets_m: Vec<f64>,
    /// Next write position.
    pub head: usize,
    /// Entries filled.
    pub len: usize,
}

/// A saved env state (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvState {
    /// Always [`STATE_FORMAT`].
    pub format: String,
    /// [`STATE_VERSION`] of the build that saved it.
    pub version: u32,
    /// The bekker version that saved it (informative).
    pub bekker_version: String,
    /// [`scenario_fingerprint`] of the scenario the env's episodes start from.
    pub scenario_fingerprint: String,
    /// That scenario, when it is a live change ([`crate::live`]) of the one the env was built
    /// with (absent otherwise, and in states saved before live changes existed): restored, the
    /// env continues with it, on any env built from the same scenario.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<ScenarioConfig>,
    /// A live change waiting for the env's next reset, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub next_scenario: Option<ScenarioConfig>,
    /// Resets so far.
    pub episode_index: u64,
    /// Whether the env has been reset (a fresh env's state has not).
    pub has_reset: bool,
    /// Why the episode ended, or running.
    pub end_reason: EndReason,
    /// The env's generator.
    pub rng: RngState,
    /// The episode's draw (randomised scenarios only).
    pub episode: Option<EpisodeDraw>,
    /// The rover.
    pub rover: RoverSnapshot,
    /// x of the rocker pivot at the episode's start, m.
    pub start_x_m: f64,
    /// The immobilised check's window.
    pub progress: ProgressWindow,
    /// Motor torques of the last step, N·m.
    pub last_torques_nm: [f64; NUM_WHEELS],
    /// The measured part of the last observation (what controllers see).
    pub measurements: Measurements,
    /// The last step's (or reset's) info.
    pub info: StepInfo,
    /// The last observation, as emitted (f32 values widened to f64).
    pub observation: Vec<f64>,
    /// The base controller's state (`residual` mode only).
    pub base_controller: Option<serde_json::Value>,
}

impl EnvState {
    /// The state as JSON text.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string(self)
            .map_err(|e| CoreError::input("state", format!("cannot serialise: {e}")))
    }

    /// Parses a state's JSON text, checking its format and version (not yet its scenario: see
    /// [`Env::set_state`](crate::env::Env::set_state)).
    pub fn from_json(text: &str) -> Result<Self> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| CoreError::input("state", format!("not a saved env state: {e}")))?;
        let format = value.get("format").and_then(|f| f.as_str());
        if format != Some(STATE_FORMAT) {
            return Err(CoreError::input(
                "state",
                format!("not a saved env state (format {format:?}, expected {STATE_FORMAT:?})"),
            ));
        }
        let version = value.get("version").and_then(serde_json::Value::as_u64);
        if version != Some(u64::from(STATE_VERSION)) {
            return Err(CoreError::input(
                "state",
                format!(
                    "saved by another version of the state format ({}); this bekker ({}) reads \
                     version {STATE_VERSION}",
                    version.map_or("none".to_string(), |v| v.to_string()),
                    env!("CARGO_PKG_VERSION"),
                ),
            ));
        }
        serde_json::from_value(value)
            .map_err(|e| CoreError::input("state", format!("malformed saved env state: {e}")))
    }
}

/// A scenario's fingerprint: FNV-1a (64 bit) of its resolved JSON, as 16 hex digits. Two
/// scenarios with the same fields have the same fingerprint; any change of a field changes it (up
/// to 64-bit hash collisions).
pub fn scenario_fingerprint(scenario: &ScenarioConfig) -> String {
    let text = serde_json::to_string(scenario).unwrap_or_default();
    let hash = text.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    });
    format!("{hash:016x}")
}

/// 32 bytes as 64 hex digits.
pub(crate) fn to_hex(bytes: &[u8; 32]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// 64 hex digits as 32 bytes.
pub(crate) fn from_hex(text: &str) -> Result<[u8; 32]> {
    let bad = || CoreError::input("state", "rng.seed_hex must be 64 hex digits");
    if text.len() != 64 || !text.is_ascii() {
        return Err(bad());
    }
    let mut out = [0u8; 32];
    for (i, o) in out.iter_mut().enumerate() {
        *o = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
    }
    Ok(out)
}
