//! Simple scripted drivers for examples, tests and benchmarks of the bare simulator.
//!
//! These are not the paper's controllers (those, with their documented gains, are in the
//! `bekker-baselines` crate); they exist so the simulator can be exercised without an env.

use crate::physics::rover::{NUM_WHEELS, RoverOutputs};

/// A PI loop on body speed giving the same torque to every wheel, with the integrator clamped
/// (anti-windup) to the torque limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedHold {
    /// Commanded body speed, m/s.
    pub target_m_s: f64,
    /// Proportional gain, N·m per m/s.
    pub kp: f64,
    /// Integral gain, N·m per m.
    pub ki: f64,
    /// Torque limit, N·m.
    pub limit_nm: f64,
    integral: f64,
}

impl SpeedHold {
    /// Commanded speed 200 m/h (the paper's), kp = 100 N·m/(m/s), ki = 40 N·m/m, limit `limit_nm`.
    pub fn paper(limit_nm: f64) -> Self {
        Self::new(200.0 / 3600.0, 100.0, 40.0, limit_nm)
    }

    /// A speed hold with the given gains.
    pub fn new(target_m_s: f64, kp: f64, ki: f64, limit_nm: f64) -> Self {
        Self {
            target_m_s,
            kp,
            ki,
            limit_nm,
            integral: 0.0,
        }
    }

    /// Torques for the next step of `dt_s` seconds from the rover's outputs.
    pub fn torques(&mut self, outputs: &RoverOutputs, dt_s: f64) -> [f64; NUM_WHEELS] {
        let error = self.target_m_s - outputs.body_speed_m_s;
        let bound = if self.ki > 0.0 {
            self.limit_nm / self.ki
        } else {
            0.0
        };
        self.integral = (self.integral + error * dt_s).clamp(-bound, bound);
        let torque =
            (self.kp * error + self.ki * self.integral).clamp(-self.limit_nm, self.limit_nm);
        [torque; NUM_WHEELS]
    }
}
