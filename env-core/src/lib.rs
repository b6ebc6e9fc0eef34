//! # bekker-env-core
//!
//! The pure-Rust core of bekker, a reinforcement-learning and optimisation environment of a
//! six-wheeled rocker-bogie lunar rover on deformable soil (Wu, Li, Zhao & Li 2011, Procedia
//! Engineering 15, 510–515). This crate has no Python dependency; `bekker-bindings` wraps it.
//!
//! The crate is four layers, each a folder, each building only on those below it (a test,
//! `tests/layers.rs`, fails on an import that runs back up):
//!
//! - [`physics`]: the wheel–soil model ([`soil`], [`wheel`], [`quadrature`], [`fastmath`],
//!   [`terramechanics`], the needed slip in [`traction`]), the terrain ([`terrain`]: profiles with
//!   soil patches, wheel–terrain contact) and the planar rocker-bogie half-rover ([`rover`]: its
//!   config, state, kinematics, contact law, placement and linearly implicit integrator);
//! - [`task`]: what an episode is — the scenario config ([`scenario`], its JSON Schema in
//!   [`schema`]), the observation and action layouts ([`observation`]), the controller interface
//!   ([`control`]), scripted drivers ([`drive`]), the reward ([`reward`]), the episode's ends
//!   ([`task::episode`]) and statistics ([`metrics`]), and the fields a live env may change
//!   ([`live`]);
//! - [`mod@env`]: the single environment — built, reset, stepped, its per-step info
//!   ([`env::info`], the one table of the info keys) and its saved states ([`state`]);
//! - [`mod@vec`]: N sub-envs stepped in parallel with Gymnasium's autoreset modes, the asynchronous
//!   `send` / `recv` (EnvPool's, deterministic; [`vec::asynchronous`]), live attributes and saved
//!   states;
//!
//! and [`error`], the crate's one error type, below them all. The modules' paths of the flat
//! layout the crate had before (`bekker_env_core::rover`, `::vec_env`, ...) are re-exported here.
//!
//! All quantities are SI; angles are radians except config fields named `*_deg`.

pub mod env;
pub mod error;
pub mod physics;
pub mod task;
pub mod vec;

// The paths of the flat layout the crate had before its layers became folders, kept for users.
pub use env::state;
pub use physics::{fastmath, quadrature, rover, soil, terrain, terramechanics, traction, wheel};
pub use task::{control, drive, live, metrics, observation, reward, scenario, schema};
pub use vec as vec_env;
pub use vec::asynchronous as vec_async;

pub use error::{CoreError, Result};
pub use physics::soil::{SoilParams, SoilPreset, SoilSpec};
pub use physics::terramechanics::{ContactForces, ForcePartials, StaticSolution, WongReece};
pub use physics::wheel::Wheel;
