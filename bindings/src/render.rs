//! What the Python renderer draws of an env: its state and outputs as a dict, and the terrain's
//! profile.

use bekker_env_core::env::Env;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::InputError;

/// What the renderer draws of an env, as a dict: the time, speeds, distance and energy, the pose
/// (rocker pivot, pitch, bogie angle), the axles, and per wheel the contact's slip, loads, torques,
/// spin rates, sinkage, contact angle and soil.
pub(crate) fn render_data<'py>(py: Python<'py>, env: &Env) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let rover = env.rover();
    let s = rover.state();
    let o = rover.outputs();
    let info = env.info();
    let sc = env.episode_scenario();
    d.set_item("time_s", s.time_s)?;
    d.set_item("distance_m", info.distance_m)?;
    d.set_item("speed_m_s", o.body_speed_m_s)?;
    d.set_item("commanded_speed_m_s", sc.control.commanded_speed_m_s)?;
    d.set_item("energy_j", s.energy.positive_j)?;
    d.set_item("end_reason", env.end_reason().name())?;
    d.set_item("episode_index", env.episode_index())?;
    d.set_item("pivot", [s.pose.x_m, s.pose.z_m])?;
    d.set_item("pitch_rad", s.pose.pitch_rad)?;
    d.set_item("bogie_rad", s.pose.bogie_rad)?;
    d.set_item("axles", rover.axle_positions().to_vec())?;
    d.set_item("radius_m", sc.rover.wheel.radius_m)?;
    d.set_item("weight_n", sc.rover.side_mass_kg() * sc.rover.gravity_m_s2)?;
    let w = &o.wheels;
    d.set_item("slip", w.map(|w| w.slip))?;
    d.set_item("normal_load_n", w.map(|w| w.normal_load_n))?;
    d.set_item("drawbar_pull_n", w.map(|w| w.drawbar_pull_n))?;
    d.set_item("motor_torque_nm", w.map(|w| w.motor_torque_nm))?;
    d.set_item("spin_rate_rad_s", w.map(|w| w.spin_rate_rad_s))?;
    d.set_item(
        "absolute_spin_rate_rad_s",
        w.map(|w| w.absolute_spin_rate_rad_s),
    )?;
    d.set_item("sinkage_m", w.map(|w| w.sinkage_m))?;
    d.set_item("contact_angle_rad", w.map(|w| w.contact_angle_rad))?;
    d.set_item("soil_index", w.map(|w| w.soil_index))?;
    d.set_item("contacts", w.map(|w| w.contacts))?;
    d.set_item("rock_contacts", w.map(|w| w.rock_contacts))?;
    Ok(d)
}

/// Soil index `terrain_profile` reports where rock is the surface.
pub(crate) const ROCK_SURFACE: u32 = u32::MAX;

/// The terrain's surface height (m) and soil index at `n` evenly spaced x in [x0, x1] (for
/// rendering): the soil under x, or [`ROCK_SURFACE`] where a rigid obstacle is the surface.
#[allow(clippy::type_complexity)]
pub(crate) fn terrain_profile<'py>(
    py: Python<'py>,
    env: &Env,
    x0: f64,
    x1: f64,
    n: usize,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<u32>>)> {
    if !(x0.is_finite() && x1.is_finite() && x1 > x0 && (2..=100_000).contains(&n)) {
        return Err(InputError::new_err(format!(
            "invalid argument `terrain_profile`: needs finite x0 < x1 and 2 ≤ n ≤ 100000, got \
             x0 = {x0}, x1 = {x1}, n = {n}"
        )));
    }
    let terrain = env.rover().terrain();
    let step = (x1 - x0) / (n - 1) as f64;
    if !step.is_finite() {
        return Err(InputError::new_err(format!(
            "invalid argument `terrain_profile`: the span {x0} … {x1} m is too wide"
        )));
    }
    let xs = (0..n).map(|k| x0 + step * k as f64);
    let heights = PyArray1::from_iter(py, xs.clone().map(|x| terrain.height(x)));
    let soils = PyArray1::from_iter(
        py,
        xs.map(|x| match terrain.bedrock() {
            Some(rock) if rock.profile_height(x) >= terrain.profile_height(x) => ROCK_SURFACE,
            _ => terrain.soil_index(x) as u32,
        }),
    );
    Ok((heights, soils))
}
