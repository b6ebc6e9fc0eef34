//! pyo3 bindings of `bekker-env-core`, imported in Python as `bekker._native`.
//!
//! This crate only converts types, maps errors (`errors`) and releases the GIL around long calls
//! (`detach`). The public Python API lives in `bindings/python/bekker`, which wraps these
//! functions with argument handling (broadcasting, dtype conversion) and documentation.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use pyo3::prelude::*;

mod baselines;
mod bench;
mod env;
mod errors;
mod info;
mod render;
mod scenario;
mod schema;
mod spaces;
mod terramechanics;
mod vec_env;

/// Runs `f` with the GIL released: the one helper every long native call goes through.
///
/// Inputs must already be copied into Rust-owned memory; no numpy borrow may be held across it.
/// A panic in `f` becomes a `BekkerError` (no panic crosses into Python).
pub(crate) fn detach<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)))
        .map_err(|_| errors::BekkerError::new_err(PANIC_MESSAGE))
}

const PANIC_MESSAGE: &str = "internal error: a native call panicked (please report it)";

/// How often a long call's caller checks for signals, ms (Ctrl-C then raises within this plus
/// one control step of the work).
pub(crate) const SIGNAL_CHECK_MS: u64 = 50;

/// Runs a long call `f` with the GIL released, on a worker thread, while the calling thread
/// checks for signals every [`SIGNAL_CHECK_MS`]: when a signal handler raises (Ctrl-C's
/// `KeyboardInterrupt`, an alarm's handler), `f`'s `cancel` flag is set, `f` returns
/// [`CoreError::Interrupted`](bekker_env_core::CoreError::Interrupted) at its next check, and the
/// handler's exception is raised. (A signal seen after `f`'s last check, as it completes, still
/// raises, with `f`'s work done.) A panic in `f` becomes a `BekkerError` (none crosses into
/// Python).
pub(crate) fn detach_interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&AtomicBool) -> bekker_env_core::Result<T> + Send,
) -> PyResult<T> {
    let cancel = AtomicBool::new(false);
    let (result, signal) = py.detach(|| {
        std::thread::scope(|scope| {
            let (tx, rx) = mpsc::channel();
            let cancel = &cancel;
            let worker = scope.spawn(move || {
                let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(cancel)));
                // The receiver outlives the worker (the scope joins it first).
                let _ = tx.send(());
                out
            });
            let mut signal = None;
            loop {
                match rx.recv_timeout(Duration::from_millis(SIGNAL_CHECK_MS)) {
                    Err(mpsc::RecvTimeoutError::Timeout) if signal.is_none() => {
                        if let Err(e) = Python::attach(|py| py.check_signals()) {
                            signal = Some(e);
                            cancel.store(true, Ordering::Relaxed);
                        }
                    }
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                    _ => break,
                }
            }
            (worker.join(), signal)
        })
    });
    if let Some(e) = signal {
        return Err(e);
    }
    match result {
        Ok(Ok(out)) => out.map_err(errors::to_py),
        _ => Err(errors::BekkerError::new_err(PANIC_MESSAGE)),
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Set up numpy's C API now: its lazy set-up at the first array would otherwise run inside
    // whatever call makes one, and a signal arriving then (Ctrl-C) made it panic.
    // numpy is imported first, so that a signal during that import raises (KeyboardInterrupt
    // from `import bekker`) rather than failing the set-up.
    m.py().import("numpy")?;
    let _ = numpy::PyArray1::<f64>::zeros(m.py(), 0, false);
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    terramechanics::register(m)?;
    scenario::register(m)?;
    info::register(m)?;
    env::register(m)?;
    vec_env::register(m)?;
    baselines::register(m)?;
    bench::register(m)?;
    schema::register(m)?;
    Ok(())
}
