//! `bekker._native` functions of the wheel–soil model (`bekker.terramechanics` wraps them).

use bekker_env_core::terramechanics::ContactForces;
use std::sync::atomic::Ordering;

use bekker_env_core::{CoreError, SoilPreset, SoilSpec, Wheel, WongReece};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;

use crate::errors::{InputError, to_py};

/// The six output columns of a force evaluation, in `ContactForces` field order.
type Columns<'py> = [Bound<'py, PyArray1<f64>>; 6];

fn model(
    radius_m: f64,
    width_m: f64,
    soil_json: &str,
    quadrature_points: usize,
) -> PyResult<WongReece> {
    let soil = SoilSpec::from_json(soil_json)
        .and_then(|spec| spec.resolve("soil"))
        .map_err(to_py)?;
    WongReece::new(Wheel { radius_m, width_m }, soil, quadrature_points).map_err(to_py)
}

/// Elements per cancellation check of the batch calls (≈ 10 ms of force evaluations).
const CHUNK: usize = 1 << 16;

/// An element error of a chunk that starts at `offset`, re-indexed into the whole batch.
fn shifted(e: CoreError, offset: usize) -> CoreError {
    match e {
        CoreError::AtIndex { index, source } => CoreError::AtIndex {
            index: index + offset,
            source,
        },
        other => other,
    }
}

fn copy_in(argument: &str, array: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
    array
        .to_vec()
        .map_err(|e| InputError::new_err(format!("`{argument}`: {e}")))
}

fn columns<'py>(py: Python<'py>, rows: &[ContactForces]) -> Columns<'py> {
    let col = |f: fn(&ContactForces) -> f64| PyArray1::from_iter(py, rows.iter().map(f));
    [
        col(|c| c.normal_force_n),
        col(|c| c.drawbar_pull_n),
        col(|c| c.soil_torque_nm),
        col(|c| c.entry_angle_rad),
        col(|c| c.exit_angle_rad),
        col(|c| c.peak_stress_angle_rad),
    ]
}

/// Wong–Reece forces for paired 1-D float64 arrays of sinkage (m) and slip; returns the columns
/// (normal force N, drawbar pull N, soil torque N·m, entry, exit and peak-stress angles rad).
#[pyfunction]
#[pyo3(signature = (sinkage_m, slip, radius_m, width_m, soil_json, quadrature_points))]
fn wheel_forces<'py>(
    py: Python<'py>,
    sinkage_m: PyReadonlyArray1<'py, f64>,
    slip: PyReadonlyArray1<'py, f64>,
    radius_m: f64,
    width_m: f64,
    soil_json: &str,
    quadrature_points: usize,
) -> PyResult<Columns<'py>> {
    let model = model(radius_m, width_m, soil_json, quadrature_points)?;
    let (z, s) = (copy_in("sinkage", &sinkage_m)?, copy_in("slip", &slip)?);
    drop((sinkage_m, slip));
    if z.len() != s.len() {
        // The core's message names the lengths.
        return Err(to_py(
            model
                .forces_many(&z, &s)
                .err()
                .unwrap_or(CoreError::Interrupted),
        ));
    }
    let rows = crate::detach_interruptible(py, |cancel| {
        let mut rows = Vec::with_capacity(z.len());
        for (k, (zc, sc)) in z.chunks(CHUNK).zip(s.chunks(CHUNK)).enumerate() {
            if cancel.load(Ordering::Relaxed) {
                return Err(CoreError::Interrupted);
            }
            rows.extend(
                model
                    .forces_many(zc, sc)
                    .map_err(|e| shifted(e, k * CHUNK))?,
            );
        }
        Ok(rows)
    })?;
    Ok(columns(py, &rows))
}

/// The static single-wheel problem for paired 1-D arrays of load (N) and slip: returns the sinkage
/// (m) and the force columns. With `nan_on_failure`, an element whose load no sinkage carries gets
/// NaN outputs instead of raising; invalid inputs always raise.
#[pyfunction]
#[pyo3(signature = (load_n, slip, radius_m, width_m, soil_json, quadrature_points, nan_on_failure))]
#[allow(clippy::too_many_arguments)]
fn solve_sinkage<'py>(
    py: Python<'py>,
    load_n: PyReadonlyArray1<'py, f64>,
    slip: PyReadonlyArray1<'py, f64>,
    radius_m: f64,
    width_m: f64,
    soil_json: &str,
    quadrature_points: usize,
    nan_on_failure: bool,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Columns<'py>)> {
    let model = model(radius_m, width_m, soil_json, quadrature_points)?;
    let (w, s) = (copy_in("load", &load_n)?, copy_in("slip", &slip)?);
    drop((load_n, slip));
    if w.len() != s.len() {
        return Err(to_py(
            model
                .solve_sinkage_many(&w, &s)
                .err()
                .unwrap_or(CoreError::Interrupted),
        ));
    }
    let results = crate::detach_interruptible(py, |cancel| {
        let mut out = Vec::with_capacity(w.len());
        for (wc, sc) in w.chunks(CHUNK / 16).zip(s.chunks(CHUNK / 16)) {
            if cancel.load(Ordering::Relaxed) {
                return Err(CoreError::Interrupted);
            }
            out.extend(model.solve_sinkage_many(wc, sc)?);
        }
        Ok(out)
    })?;
    let nan = ContactForces {
        normal_force_n: f64::NAN,
        drawbar_pull_n: f64::NAN,
        soil_torque_nm: f64::NAN,
        entry_angle_rad: f64::NAN,
        exit_angle_rad: f64::NAN,
        peak_stress_angle_rad: f64::NAN,
    };
    let mut sinkage = Vec::with_capacity(results.len());
    let mut rows = Vec::with_capacity(results.len());
    for (i, result) in results.into_iter().enumerate() {
        match result {
            Ok(sol) => {
                sinkage.push(sol.sinkage_m);
                rows.push(sol.forces);
            }
            Err(CoreError::LoadExceedsCapacity { .. }) if nan_on_failure => {
                sinkage.push(f64::NAN);
                rows.push(nan);
            }
            Err(e) => return Err(to_py(e.at_index(i))),
        }
    }
    Ok((PyArray1::from_vec(py, sinkage), columns(py, &rows)))
}

/// The names of the soil presets.
#[pyfunction]
fn soil_presets() -> Vec<&'static str> {
    SoilPreset::ALL.iter().map(|p| p.name()).collect()
}

/// The resolved, validated parameters of a soil spec (JSON: a preset name or an object), as a
/// JSON object (the field names are `SoilParams`'s own, so nothing is listed twice).
#[pyfunction]
fn soil_parameters_json(soil_json: &str) -> PyResult<String> {
    let soil = SoilSpec::from_json(soil_json)
        .and_then(|spec| spec.resolve("soil"))
        .map_err(to_py)?;
    serde_json::to_string(&soil).map_err(|e| InputError::new_err(e.to_string()))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(wheel_forces, m)?)?;
    m.add_function(wrap_pyfunction!(solve_sinkage, m)?)?;
    m.add_function(wrap_pyfunction!(soil_presets, m)?)?;
    m.add_function(wrap_pyfunction!(soil_parameters_json, m)?)?;
    m.add(
        "FAST_QUADRATURE_POINTS",
        bekker_env_core::terramechanics::FAST_POINTS,
    )?;
    m.add(
        "CONVERGED_QUADRATURE_POINTS",
        bekker_env_core::terramechanics::CONVERGED_POINTS,
    )?;
    Ok(())
}
