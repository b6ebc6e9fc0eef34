//! pyo3 bindings of `bekker-env-core`, imported in Python as `bekker._native`.
//!
//! This crate only converts types, maps errors (`errors`) and releases the GIL around long calls
//! (`detach`). The public Python API lives in `bindings/python/bekker`, which wraps these
//! functions with argument handling (broadcasting, dtype conversion) and documentation.

use pyo3::prelude::*;

mod baselines;
mod bench;
mod env;
mod errors;
mod terramechanics;

/// Runs `f` with the GIL released: the one helper every long native call goes through.
///
/// Inputs must already be copied into Rust-owned memory; no numpy borrow may be held across it.
pub(crate) fn detach<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> T {
    py.detach(f)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    terramechanics::register(m)?;
    env::register(m)?;
    baselines::register(m)?;
    bench::register(m)?;
    Ok(())
}
