//! Rigid wheel geometry.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::error::{Result, check_range};

/// Smallest accepted wheel radius and width, m.
pub const MIN_WHEEL_SIZE_M: f64 = 0.02;
/// Largest accepted wheel radius and width, m.
pub const MAX_WHEEL_SIZE_M: f64 = 2.0;

/// A rigid cylindrical wheel (no grousers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Wheel {
    /// Wheel radius r, m. Default 0.15 (a Yutu-class rover's). Allowed [0.02, 2]:
    /// planetary rover wheels run from Sojourner's 0.065 m to the Apollo LRV's 0.41 m; a smaller
    /// wheel is a degenerate contact (the sinkage is then a large fraction of the radius).
    pub radius_m: f64,
    /// Wheel width b, m. Default 0.15. Allowed [0.02, 2] (k_c/b grows without bound as b → 0).
    pub width_m: f64,
}

impl Default for Wheel {
    fn default() -> Self {
        Self {
            radius_m: 0.15,
            width_m: 0.15,
        }
    }
}

impl Wheel {
    /// Checks both dimensions, naming the field (prefixed by `path`, e.g. `"wheel"`).
    pub fn validate(&self, path: &str) -> Result<()> {
        let sep = if path.is_empty() { "" } else { "." };
        check_range(
            &format!("{path}{sep}radius_m"),
            self.radius_m,
            MIN_WHEEL_SIZE_M,
            true,
            MAX_WHEEL_SIZE_M,
            true,
        )?;
        check_range(
            &format!("{path}{sep}width_m"),
            self.width_m,
            MIN_WHEEL_SIZE_M,
            true,
            MAX_WHEEL_SIZE_M,
            true,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_width_is_an_error_naming_the_field() {
        let w = Wheel {
            width_m: -0.1,
            ..Wheel::default()
        };
        let err = w.validate("wheel").unwrap_err().to_string();
        assert!(err.contains("`wheel.width_m`"), "{err}");
        assert!(Wheel::default().validate("wheel").is_ok());
    }
}
