//! The observation and action layouts (docs/environments.md): every component's name, unit, bounds and
//! normalisation, and the writing of one observation (clipping, counting, normalising).
//!
//! # Bounds: the operating envelope
//! Each component's bounds are the physical envelope the rover operates in, derived from the
//! scenario, so that they are useful for scaling (not 100× the range in use):
//!
//! | component | bounds | from |
//! |---|---|---|
//! | spin rates | ±ω₀ | the motors' no-load speed (no motor drives a wheel faster) |
//! | torques | ±T_max | the motor torque limit |
//! | pitch | ±tip-over pitch | beyond it the episode has ended |
//! | pitch rate | ±1 rad/s | 2× the largest seen at full torque over rocks |
//! | bogie angle | ±bogie limit | the bogie's end stop |
//! | speed estimate | ±r ω₀ | the no-load rim speed |
//! | slip estimates, true slips | ±1 | the slip's definition |
//! | commanded speed | its range over episodes, at least ±25% about the middle | its randomisation range (or its value) |
//! | normal loads | [0, 4 W₀] | W₀ = m₀ g/3; impacts beyond are clipped |
//! | sinkages | [0, r/2] | |
//! | terrain slopes | ±60° | the steepest slope family |
//! | soil (cohesion, φ, K) | [0, 2 kPa], [0, 50°], [0, 0.1 m] | beyond both presets and every built-in range |
//!
//! A value beyond its bounds is clipped to them; the number of clipped components of an
//! observation is reported (`obs_clipped` in the step info), so clipping is never silent.
//!
//! # Normalised observations
//! With `observation.normalize` each component is emitted as (x − offset)/scale with an offset
//! and scale that put its operating range near [−1, 1] (listed per component in the spec and the
//! README). The bounds are mapped the same way; a controller reading the observation recovers the
//! physical value as offset + scale · x ([`VectorSpec::physical`]).

use serde::{Deserialize, Serialize};

use crate::task::scenario::{ActionMode, ScenarioConfig};

/// Number of always-present observation components (the measured part of the observation, which
/// [`crate::task::control::Measurements`] parses).
pub const MEASURED_OBS: usize = 14;

/// The largest observation: the measured part plus every privileged term.
pub const MAX_OBS: usize = MEASURED_OBS + 4 * 3 + 3;

/// One component of an observation or action vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Component {
    /// Name, e.g. `spin_rate_front`.
    pub name: String,
    /// Unit of the physical value, e.g. `rad/s` (`1` for dimensionless).
    pub unit: String,
    /// Lower bound of the emitted value (normalised when the observation is).
    pub low: f64,
    /// Upper bound of the emitted value.
    pub high: f64,
    /// The physical value is `offset + scale × emitted` (0 and 1 unless normalised).
    pub offset: f64,
    /// See `offset`.
    pub scale: f64,
    /// One-line description.
    pub description: String,
}

/// The layout of a vector: its components in order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct VectorSpec {
    /// Components, in vector order.
    pub components: Vec<Component>,
}

impl VectorSpec {
    /// Number of components.
    pub fn len(&self) -> usize {
        self.components.len()
    }

    /// True when there are no components.
    pub fn is_empty(&self) -> bool {
        self.components.is_empty()
    }

    /// The physical value of component `i` given its emitted value `x`.
    pub fn physical(&self, i: usize, x: f64) -> f64 {
        let c = &self.components[i];
        c.offset + c.scale * x
    }

    /// Clips `physical` (one value per component) to the bounds, writes the emitted values into
    /// `out` (normalised if the spec is), puts the clipped physical values, rounded to `f32` as a
    /// physical observation carries them, back into `physical` (so what the env's controllers see
    /// does not depend on the normalisation), and returns how many components were clipped.
    pub(crate) fn emit(&self, physical: &mut [f64], out: &mut [f32]) -> u32 {
        let mut clipped = 0;
        for ((x, o), c) in physical
            .iter_mut()
            .zip(out.iter_mut())
            .zip(&self.components)
        {
            let lo = c.offset + c.scale * c.low;
            let hi = c.offset + c.scale * c.high;
            let kept = x.clamp(lo, hi);
            if kept != *x {
                clipped += 1;
            }
            *o = ((kept - c.offset) / c.scale) as f32;
            *x = f64::from(kept as f32);
        }
        clipped
    }

    /// One component per wheel, named `{prefix}_front`, `{prefix}_middle`, `{prefix}_rear`.
    fn push_per_wheel(&mut self, prefix: &str, unit: &str, range: Range, description: &str) {
        for wheel in ["front", "middle", "rear"] {
            self.push(&format!("{prefix}_{wheel}"), unit, range, description);
        }
    }

    fn push(&mut self, name: &str, unit: &str, range: Range, description: &str) {
        self.components.push(Component {
            name: name.into(),
            unit: unit.into(),
            low: range.low,
            high: range.high,
            offset: range.offset,
            scale: range.scale,
            description: description.into(),
        });
    }

    /// Maps every component to (x − offset)/scale.
    fn normalise(mut self) -> Self {
        for c in &mut self.components {
            c.low = (c.low - c.offset) / c.scale;
            c.high = (c.high - c.offset) / c.scale;
        }
        self
    }

    /// Every component in physical units (offset 0, scale 1).
    fn physical_units(mut self) -> Self {
        for c in &mut self.components {
            c.offset = 0.0;
            c.scale = 1.0;
        }
        self
    }
}

/// A component's physical bounds and its normalisation.
#[derive(Debug, Clone, Copy)]
struct Range {
    low: f64,
    high: f64,
    offset: f64,
    scale: f64,
}

fn symmetric(bound: f64, scale: f64) -> Range {
    Range {
        low: -bound,
        high: bound,
        offset: 0.0,
        scale,
    }
}

/// The observation layout of a scenario: the measured components, then the privileged ones it
/// enables, with the envelope bounds of the module docs; normalised if the scenario says so.
pub fn observation_spec(sc: &ScenarioConfig) -> VectorSpec {
    use std::f64::consts::PI;
    let rover = &sc.rover;
    let limit = rover.motor_torque_limit_nm;
    let r = rover.wheel.radius_m;
    let no_load = rover.motor_no_load_speed_rad_s;
    let static_load = rover.side_mass_kg() * rover.gravity_m_s2 / 3.0;
    // The command's range over episodes, at least ±25% about its middle (the built-in rough
    // scenario's range), so that a fixed command still has a proper interval.
    let (lo, hi) = sc.commanded_speed_range();
    let v_nom = 0.5 * (lo + hi);
    let (v_lo, v_hi) = (lo.min(0.75 * v_nom), hi.max(1.25 * v_nom));
    let mut s = VectorSpec::default();
    s.push_per_wheel(
        "spin_rate",
        "rad/s",
        symmetric(no_load, 2.0 * v_nom / r),
        "wheel spin rate relative to its link, forward positive (measured)",
    );
    s.push_per_wheel(
        "torque",
        "N·m",
        symmetric(limit, 0.5 * limit),
        "motor torque applied over the last step",
    );
    s.push(
        "pitch",
        "rad",
        symmetric(sc.episode.tipover_pitch_deg.to_radians(), 0.2),
        "body pitch, nose-up positive (measured)",
    );
    s.push(
        "pitch_rate",
        "rad/s",
        symmetric(1.0, 0.1),
        "body pitch rate (measured)",
    );
    s.push(
        "bogie_angle",
        "rad",
        symmetric(rover.bogie_angle_limit_deg.to_radians(), 0.2),
        "bogie angle relative to the rocker (measured)",
    );
    s.push(
        "speed_estimate",
        "m/s",
        symmetric(r * no_load, v_nom),
        "estimated body speed along the body's axis",
    );
    s.push_per_wheel(
        "slip_estimate",
        "1",
        symmetric(1.0, 0.5),
        "slip ratio from the speed estimate and the wheel's spin rate",
    );
    s.push(
        "commanded_speed",
        "m/s",
        Range {
            low: v_lo,
            high: v_hi,
            offset: v_nom,
            scale: 0.5 * (v_hi - v_lo),
        },
        "the commanded body speed (drawn per episode when the scenario randomises it)",
    );
    let p = sc.observation.privileged;
    if p.normal_loads {
        s.push_per_wheel(
            "normal_load",
            "N",
            Range {
                low: 0.0,
                high: 4.0 * static_load,
                offset: 0.0,
                scale: static_load,
            },
            "true normal load (privileged)",
        );
    }
    if p.true_slips {
        s.push_per_wheel(
            "slip",
            "1",
            symmetric(1.0, 0.5),
            "true slip ratio (privileged)",
        );
    }
    if p.sinkages {
        s.push_per_wheel(
            "sinkage",
            "m",
            Range {
                low: 0.0,
                high: 0.5 * r,
                offset: 0.0,
                scale: r / 15.0,
            },
            "sinkage (privileged)",
        );
    }
    if p.terrain_slopes {
        s.push_per_wheel(
            "terrain_slope",
            "rad",
            symmetric(PI / 3.0, 0.2),
            "contact angle of the terrain under the wheel, climbing positive (privileged)",
        );
    }
    if p.soil {
        s.push(
            "soil_cohesion",
            "Pa",
            Range {
                low: 0.0,
                high: 2000.0,
                offset: 400.0,
                scale: 400.0,
            },
            "cohesion of the soil under the middle wheel (privileged)",
        );
        s.push(
            "soil_friction_angle",
            "rad",
            Range {
                low: 0.0,
                high: 50f64.to_radians(),
                offset: 35f64.to_radians(),
                scale: 5f64.to_radians(),
            },
            "friction angle of the soil under the middle wheel (privileged)",
        );
        s.push(
            "soil_shear_modulus",
            "m",
            Range {
                low: 0.0,
                high: 0.1,
                offset: 0.024,
                scale: 0.012,
            },
            "shear deformation modulus K under the middle wheel (privileged)",
        );
    }
    if sc.observation.normalize {
        s.normalise()
    } else {
        s.physical_units()
    }
}

/// The action layout of a scenario.
pub fn action_spec(sc: &ScenarioConfig) -> VectorSpec {
    let what = match sc.control.action_mode {
        ActionMode::Torque => "motor torque",
        ActionMode::Residual => "residual added to the base controller's torque",
    };
    let mut s = VectorSpec::default();
    let description = format!(
        "{what}, as a fraction of the {} N·m limit",
        sc.rover.motor_torque_limit_nm
    );
    s.push_per_wheel("torque", "1", symmetric(1.0, 1.0), &description);
    s.physical_units()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalised_bounds_map_back_to_the_physical_envelope() {
        let mut sc = ScenarioConfig::builtin("rough").unwrap();
        sc.observation.privileged.normal_loads = true;
        sc.observation.privileged.soil = true;
        let physical = observation_spec(&sc);
        sc.observation.normalize = true;
        let normalised = observation_spec(&sc);
        assert_eq!(physical.len(), normalised.len());
        for (i, (p, n)) in physical
            .components
            .iter()
            .zip(&normalised.components)
            .enumerate()
        {
            assert_eq!((p.offset, p.scale), (0.0, 1.0), "{}", p.name);
            assert!(
                (normalised.physical(i, n.low) - p.low).abs() < 1e-12,
                "{}",
                p.name
            );
            assert!(
                (normalised.physical(i, n.high) - p.high).abs() < 1e-12,
                "{}",
                p.name
            );
        }
        // The spin-rate envelope is the no-load speed, 5 rad/s by default.
        assert_eq!(physical.components[0].high, 5.0);
        // The rough scenario draws the commanded speed over ±25%: its bounds are the range's.
        let (lo, hi) = sc.commanded_speed_range();
        let c = &physical.components[13];
        assert!((c.low - lo).abs() < 1e-12 && (c.high - hi).abs() < 1e-12);
        // A fixed command gets ±25% about its value.
        let flat = observation_spec(&ScenarioConfig::builtin("flat").unwrap());
        let v = crate::task::scenario::PAPER_SPEED_M_S;
        let c = &flat.components[13];
        assert!((c.low - 0.75 * v).abs() < 1e-12 && (c.high - 1.25 * v).abs() < 1e-12);
    }

    #[test]
    fn emit_clips_counts_and_normalises() {
        let mut sc = ScenarioConfig::builtin("flat").unwrap();
        sc.observation.normalize = true;
        let spec = observation_spec(&sc);
        let mut values = [0.0; MEASURED_OBS];
        values[0] = 7.0; // beyond ω₀ = 5 rad/s
        values[3] = 2.5; // half the torque limit: 1 after normalising by T_max/2
        values[13] = sc.control.commanded_speed_m_s;
        let mut out = [0.0f32; MEASURED_OBS];
        assert_eq!(spec.emit(&mut values, &mut out), 1);
        assert!((values[0] - 5.0).abs() < 1e-6);
        assert!((out[3] - 1.0).abs() < 1e-6);
        assert_eq!(out[13], 0.0);
    }
}
