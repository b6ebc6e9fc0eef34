//! # bekker-baselines
//!
//! The reference controllers of SPEC.md §8 (velocity PID, load-proportional torque allocation and
//! the paper's sliding-mode traction coordinating controller) over `bekker-env-core`'s types.
//!
//! The controllers need the rover and the environment of `bekker-env-core`, which later work adds;
//! until then this crate holds no code, only its place in the workspace (issue 6 fills it).

pub use bekker_env_core as core;
