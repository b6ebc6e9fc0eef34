//! The info dicts: the single env's (one value per key) and the vector env's (one array per key,
//! with Gymnasium's all-true `_key` masks), both built from the core's one table of the keys
//! (`bekker_env_core::env::info::INFO_FIELDS`), which `info_fields` also hands to the Python
//! package (its `INFO_KEYS` and the docs' tables).

use bekker_env_core::env::StepInfo;
use bekker_env_core::env::info::{INFO_FIELDS, InfoGetter};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList, PyString};

/// The info dict's keys as interned Python strings, made once (a step then builds no key).
static INFO_KEYS: PyOnceLock<Vec<Py<PyString>>> = PyOnceLock::new();

fn info_keys(py: Python<'_>) -> &[Py<PyString>] {
    INFO_KEYS.get_or_init(py, || {
        INFO_FIELDS
            .iter()
            .map(|f| PyString::intern(py, f.name).unbind())
            .collect()
    })
}

/// The single env's info dict of one step.
pub(crate) fn info_dict<'py>(py: Python<'py>, info: &StepInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (key, field) in info_keys(py).iter().zip(&INFO_FIELDS) {
        let key = key.bind(py);
        match field.get {
            InfoGetter::Real(f) => d.set_item(key, f(info))?,
            InfoGetter::Count(f) => d.set_item(key, f(info))?,
            InfoGetter::Wheels(f) => d.set_item(key, PyArray1::from_slice(py, &f(info)))?,
            InfoGetter::Reason(f) => d.set_item(key, f(info))?,
        }
    }
    Ok(d)
}

/// Gymnasium-style dict of arrays (with all-true `_key` masks) from per-sub-env infos.
pub(crate) fn infos_of<'py>(py: Python<'py>, rows: &[StepInfo]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = rows.len();
    let mask = PyArray1::from_vec(py, vec![true; n]);
    let np = py.import("numpy")?;
    for field in &INFO_FIELDS {
        let value = match field.get {
            InfoGetter::Real(f) => PyArray1::from_iter(py, rows.iter().map(f)).into_any(),
            InfoGetter::Count(f) => PyArray1::from_iter(py, rows.iter().map(f)).into_any(),
            InfoGetter::Wheels(f) => PyArray1::from_iter(py, rows.iter().flat_map(f))
                .reshape([n, 3])?
                .into_any(),
            InfoGetter::Reason(f) => {
                let names = PyList::new(py, rows.iter().map(f))?;
                np.call_method1("array", (names,))?
            }
        };
        d.set_item(field.name, value)?;
        d.set_item(format!("_{}", field.name), mask.clone())?;
    }
    Ok(d)
}

/// Every info key, in order, as a dict of its name, its type (`float`, `int`, `float[3]`, `str`)
/// and what it holds.
#[pyfunction]
fn info_fields(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let list = PyList::empty(py);
    for field in &INFO_FIELDS {
        let d = PyDict::new(py);
        d.set_item("name", field.name)?;
        d.set_item("type", field.type_name())?;
        d.set_item("doc", field.doc)?;
        list.append(d)?;
    }
    Ok(list)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(info_fields, m)?)?;
    Ok(())
}
