//! # bekker-baselines
//!
//! The reference controllers of SPEC.md §8 over `bekker-env-core`'s types. Each implements
//! [`bekker_env_core::env::BaseController`]: it maps the rover's outputs to wheel torques, so it can
//! drive the env's `residual` mode or, divided by the torque limit, act as a policy.
//!
//! - [`pid`]: the paper's velocity-only PID ([`VelocityPid`]) and its load-proportional variant
//!   ([`VelocityPidKn`]).
//!
//! The paper's sliding-mode traction coordinating controller comes next (issue 6).

pub mod pid;

pub use bekker_env_core as core;
pub use pid::{PidGains, VelocityPid, VelocityPidKn};
