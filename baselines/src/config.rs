//! One serde config for every controller, so Python (and JSON files) can name and tune them.
//!
//! ```json
//! {"kind": "velocity_pid", "pid": {"kp": 100}}
//! {"kind": "velocity_pid_kn"}
//! {"kind": "smc", "strategy": "cascade", "k": 6}
//! {"kind": "smc", "sensing": "sensors"}
//! {"kind": "energy_optimal"}
//! {"kind": "min_max_tn"}
//! {"kind": "slip_tracking", "slip_kp": 0.3}
//! ```
//! Unknown fields are refused with their path.

use serde::{Deserialize, Serialize};

use bekker_env_core::control::Controller;
use bekker_env_core::{CoreError, Result};

use crate::allocation::{AllocationRule, Allocator, AllocatorConfig};
use crate::pid::{PidGains, VelocityPid, VelocityPidKn};
use crate::slip_tracking::{SlipTracking, SlipTrackingConfig};
use crate::smc::{Smc, SmcConfig};

/// Gains of the velocity baselines.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// The PID gains.
    pub pid: PidGains,
}

/// A controller by name with its configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ControllerConfig {
    /// [`VelocityPid`]: the paper's velocity-only control, equal torques.
    VelocityPid(PidConfig),
    /// [`VelocityPidKn`]: torque ∝ normal load.
    VelocityPidKn(PidConfig),
    /// [`Smc`]: the paper's sliding-mode traction coordinating controller.
    Smc(SmcConfig),
    /// [`Allocator`] with [`AllocationRule::LeastPower`]: the velocity PID's traction demand at
    /// the least motor power.
    EnergyOptimal(AllocatorConfig),
    /// [`Allocator`] with [`AllocationRule::LeastMaxTorquePerLoad`]: the velocity PID's traction
    /// demand at the least max(Tᵢ/Nᵢ).
    MinMaxTn(AllocatorConfig),
    /// [`SlipTracking`]: each wheel's slip held at a model-chosen target.
    SlipTracking(SlipTrackingConfig),
}

impl ControllerConfig {
    /// The names of the controllers, as in `kind`.
    pub const NAMES: [&'static str; 6] = [
        "velocity_pid",
        "velocity_pid_kn",
        "smc",
        "energy_optimal",
        "min_max_tn",
        "slip_tracking",
    ];

    /// The controller's name (its `kind`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::VelocityPid(_) => "velocity_pid",
            Self::VelocityPidKn(_) => "velocity_pid_kn",
            Self::Smc(_) => "smc",
            Self::EnergyOptimal(_) => "energy_optimal",
            Self::MinMaxTn(_) => "min_max_tn",
            Self::SlipTracking(_) => "slip_tracking",
        }
    }

    /// The default configuration of the controller named `name`.
    pub fn by_name(name: &str) -> Result<Self> {
        match name {
            "velocity_pid" => Ok(Self::VelocityPid(PidConfig::default())),
            "velocity_pid_kn" => Ok(Self::VelocityPidKn(PidConfig::default())),
            "smc" => Ok(Self::Smc(SmcConfig::default())),
            "energy_optimal" => Ok(Self::EnergyOptimal(AllocatorConfig::default())),
            "min_max_tn" => Ok(Self::MinMaxTn(AllocatorConfig::default())),
            "slip_tracking" => Ok(Self::SlipTracking(SlipTrackingConfig::default())),
            other => Err(CoreError::config(
                "kind",
                format!(
                    "unknown controller {other:?}; known: {}",
                    Self::NAMES.join(", ")
                ),
            )),
        }
    }

    /// Parses a JSON config; errors name the offending path (e.g. `smc.pid.kq`).
    pub fn from_json(text: &str) -> Result<Self> {
        let mut value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| CoreError::ConfigParse(format!("controller: {e}")))?;
        let object = value.as_object_mut().ok_or_else(|| {
            CoreError::ConfigParse("controller: expected a JSON object with a \"kind\"".into())
        })?;
        let kind = match object.remove("kind") {
            Some(serde_json::Value::String(k)) => k,
            Some(other) => {
                return Err(CoreError::config(
                    "kind",
                    format!("{other} is not a string"),
                ));
            }
            None => {
                return Err(CoreError::config(
                    "kind",
                    format!("missing; one of {}", Self::NAMES.join(", ")),
                ));
            }
        };
        // Deserialise the rest into the named variant's struct, so errors keep their path
        // (serde's internally tagged enums lose it).
        fn parse<T: serde::de::DeserializeOwned>(kind: &str, v: serde_json::Value) -> Result<T> {
            serde_path_to_error::deserialize(v).map_err(|e| {
                let path = e.path().to_string();
                let field = if path == "." {
                    kind.to_string()
                } else {
                    format!("{kind}.{path}")
                };
                CoreError::config(field, e.into_inner().to_string())
            })
        }
        let config = match ControllerConfig::by_name(&kind)? {
            Self::VelocityPid(_) => Self::VelocityPid(parse(&kind, value)?),
            Self::VelocityPidKn(_) => Self::VelocityPidKn(parse(&kind, value)?),
            Self::Smc(_) => Self::Smc(parse(&kind, value)?),
            Self::EnergyOptimal(_) => Self::EnergyOptimal(parse(&kind, value)?),
            Self::MinMaxTn(_) => Self::MinMaxTn(parse(&kind, value)?),
            Self::SlipTracking(_) => Self::SlipTracking(parse(&kind, value)?),
        };
        Ok(config)
    }

    /// A controller from a name (its defaults) or a JSON config (starting with `{`).
    pub fn resolve(spec: &str) -> Result<Self> {
        if spec.trim_start().starts_with('{') {
            Self::from_json(spec)
        } else {
            Self::by_name(spec.trim())
        }
    }

    /// The config as JSON (every field, defaults filled in).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Builds the controller (validating the config). The torque limit comes from each step's
    /// [`ControlInput`](bekker_env_core::control::ControlInput).
    pub fn build(&self) -> Result<Box<dyn Controller>> {
        Ok(match self {
            Self::VelocityPid(c) => Box::new(VelocityPid::new(c.pid, 1.0)?),
            Self::VelocityPidKn(c) => Box::new(VelocityPidKn::new(c.pid, 1.0)?),
            Self::Smc(c) => Box::new(Smc::new(*c)?),
            Self::EnergyOptimal(c) => Box::new(Allocator::new(AllocationRule::LeastPower, *c)?),
            Self::MinMaxTn(c) => {
                Box::new(Allocator::new(AllocationRule::LeastMaxTorquePerLoad, *c)?)
            }
            Self::SlipTracking(c) => Box::new(SlipTracking::new(*c)?),
        })
    }
}
