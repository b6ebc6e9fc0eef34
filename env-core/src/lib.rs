//! # bekker-env-core
//!
//! The pure-Rust core of bekker, a reinforcement-learning and optimisation environment of a
//! six-wheeled rocker-bogie lunar rover on deformable soil (Wu, Li, Zhao & Li 2011, Procedia
//! Engineering 15, 510–515). This crate has no Python dependency; `bekker-bindings` wraps it.
//!
//! - [`soil`]: soil parameters and the named presets;
//! - [`wheel`]: rigid wheel geometry;
//! - [`terramechanics`]: the Wong–Reece wheel–soil model and the static single-wheel problem;
//! - [`quadrature`]: Gauss–Legendre rules;
//! - [`terrain`]: height profiles with soil patches, and wheel–terrain contact;
//! - [`rover`]: the planar rocker-bogie half-rover, its integrator and energy accounting;
//! - [`scenario`]: the scenario config (JSON) and the built-in scenarios;
//! - [`schema`]: the scenario config's JSON Schema (for docs and editors);
//! - [`control`]: the controller interface (measurements, privileged state, the trait);
//! - [`mod@env`]: the single environment: observation, action, reward, episode ends;
//! - [`observation`]: the observation and action layouts: bounds, units, normalisation;
//! - [`reward`]: the reward's terms (progress on new ground, arrival, failure, energy per metre,
//!   slip beyond the terrain's need);
//! - [`traction`]: the slip the terrain needs (the reference of the reward's slip term);
//! - [`metrics`]: episode statistics accumulated as the env steps;
//! - [`live`]: the scenario fields that may change on a live env (curriculum), at its next reset;
//! - [`state`]: saved env states (save, restore, clone) for planning and checkpoints;
//! - [`vec_env`]: N sub-envs stepped in parallel with Gymnasium's autoreset modes;
//! - [`vec_async`]: the vector env's asynchronous `send` / `recv` (EnvPool's), deterministic;
//! - [`drive`]: scripted drivers (speed hold) for examples and tests;
//! - [`error`]: the crate's one error type.
//!
//! All quantities are SI; angles are radians except config fields named `*_deg`.

pub mod control;
pub mod drive;
pub mod env;
pub mod error;
pub mod fastmath;
pub mod live;
pub mod metrics;
pub mod observation;
pub mod quadrature;
pub mod reward;
pub mod rover;
pub mod scenario;
pub mod schema;
pub mod soil;
pub mod state;
pub mod terrain;
pub mod terramechanics;
pub mod traction;
pub mod vec_async;
pub mod vec_env;
pub mod wheel;

pub use error::{CoreError, Result};
pub use soil::{SoilParams, SoilPreset, SoilSpec};
pub use terramechanics::{ContactForces, ForcePartials, StaticSolution, WongReece};
pub use wheel::Wheel;
