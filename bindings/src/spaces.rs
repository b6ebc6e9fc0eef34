//! The observation and action layouts (the core's `VectorSpec`) as lists of dicts, from which the
//! Python package builds its spaces and docs.

use bekker_env_core::env::VectorSpec;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// The components of `spec` as a list of dicts (name, unit, low, high, offset, scale,
/// description).
pub(crate) fn spec_list<'py>(py: Python<'py>, spec: &VectorSpec) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for c in &spec.components {
        let d = PyDict::new(py);
        d.set_item("name", &c.name)?;
        d.set_item("unit", &c.unit)?;
        d.set_item("low", c.low)?;
        d.set_item("high", c.high)?;
        d.set_item("offset", c.offset)?;
        d.set_item("scale", c.scale)?;
        d.set_item("description", &c.description)?;
        list.append(d)?;
    }
    Ok(list)
}
