//! `bekker._native.kernel_timings`: the physics kernels timed in Rust, so `python -m bekker bench`
//! reports them in the same run as the env throughput (criterion, in `make bench`, gives the
//! detailed statistics of the same kernels).

use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

use bekker_env_core::drive::SpeedHold;
use bekker_env_core::rover::{Rover, RoverConfig};
use bekker_env_core::terrain::TerrainConfig;
use bekker_env_core::{SoilParams, Wheel, WongReece};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{InputError, to_py};

const DT: f64 = 0.005;

/// Median over `trials` of the mean time per call of `f` over `calls` calls, ns.
fn median_ns(trials: usize, calls: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..trials)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..calls {
                f();
            }
            start.elapsed().as_secs_f64() * 1e9 / calls as f64
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// Median times, ns, of: one wheel's Wong–Reece forces on the fast path (driving, λ = 0.3), the
/// same with their partials, one physics substep of the default rover climbing the 8° slope under
/// the speed hold (partials fresh at every step), and the same substep reusing its partials for 5
/// steps (`jacobian_interval` = 5).
#[pyfunction]
#[pyo3(signature = (trials = 7))]
fn kernel_timings<'py>(py: Python<'py>, trials: usize) -> PyResult<Bound<'py, PyDict>> {
    if !(1..=1000).contains(&trials) {
        return Err(InputError::new_err(format!(
            "invalid argument `trials`: {trials} is out of range [1, 1000]"
        )));
    }
    let result = crate::detach(py, || -> bekker_env_core::Result<[f64; 4]> {
        let model = WongReece::fast(Wheel::default(), SoilParams::default())?;
        let wheel_ns = median_ns(trials, 20_000, || {
            black_box(model.forces_unchecked(black_box(0.012), black_box(0.3)));
        });
        let partials_ns = median_ns(trials, 20_000, || {
            black_box(model.forces_and_partials_unchecked(black_box(0.012), black_box(0.3)));
        });
        let terrain: TerrainConfig = serde_json::from_str(
            r#"{"profile": {"family": "slope", "run_in_m": 1.0, "angle_deg": 8.0}}"#,
        )
        .map_err(|e| bekker_env_core::CoreError::ConfigParse(e.to_string()))?;
        let terrain = Arc::new(terrain.build(0)?);
        let mut substeps = [0.0; 2];
        for (slot, interval) in substeps.iter_mut().zip([None, Some(5)]) {
            let mut config = RoverConfig::default();
            if let Some(k) = interval {
                config.jacobian_interval = k;
            }
            let mut rover = Rover::new(config, terrain.clone(), 0.0)?;
            let mut hold = SpeedHold::paper(config.motor_torque_limit_nm);
            for _ in 0..2000 {
                let u = hold.torques(rover.outputs(), DT);
                rover.step(&u, DT)?;
            }
            let mut failure = None;
            *slot = median_ns(trials, 2000, || {
                let u = hold.torques(rover.outputs(), DT);
                if let Err(e) = rover.step(black_box(&u), DT) {
                    failure = Some(e);
                }
            });
            if let Some(e) = failure {
                return Err(e);
            }
        }
        Ok([wheel_ns, partials_ns, substeps[0], substeps[1]])
    })?
    .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("wheel_forces_ns", result[0])?;
    d.set_item("wheel_forces_partials_ns", result[1])?;
    d.set_item("substep_ns", result[2])?;
    d.set_item("substep_reused_jacobian_ns", result[3])?;
    Ok(d)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(kernel_timings, m)?)?;
    Ok(())
}
