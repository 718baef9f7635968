//! The Python module `collector_hil._native` (PyO3): the library's offline API over the
//! config as the command line reads it. The pure-Python package `collector_hil`
//! (python/collector_hil/) wraps it into dicts of NumPy arrays.
//!
//! Every run releases the GIL (`py.detach`) and runs on its own thread while the
//! caller's thread waits, checking for signals, so Ctrl-C raises `KeyboardInterrupt`
//! at once (the abandoned run finishes in the background and is dropped).

mod config;
mod runs;

use std::sync::mpsc;
use std::time::Duration;

use pyo3::prelude::*;

pyo3::create_exception!(
    _native,
    CollectorHilError,
    pyo3::exceptions::PyValueError,
    "Bad input or a run that failed: the message is the command line's."
);

/// An error with the command line's message.
pub(crate) fn error(msg: impl std::fmt::Display) -> PyErr {
    CollectorHilError::new_err(msg.to_string())
}

/// Run `f` on its own thread without the GIL; check for signals every 50 ms while
/// waiting, so that Ctrl-C (or any signal handler's exception) ends the wait.
pub(crate) fn run_detached<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    T: Send + 'static,
    F: FnOnce() -> Result<T, String> + Send + 'static,
{
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("collector-hil-run".into())
        .spawn(move || {
            // The caller may have gone (Ctrl-C): then nobody wants the result.
            let _ = tx.send(f());
        })
        .map_err(|e| error(format!("cannot start the run's thread: {e}")))?;
    let mut rx = rx;
    loop {
        // The receiver is Send, not Sync: it goes into the GIL-free wait and back.
        let (back, got) = py.detach(move || {
            let got = rx.recv_timeout(Duration::from_millis(50));
            (rx, got)
        });
        rx = back;
        match got {
            Ok(r) => return r.map_err(error),
            Err(mpsc::RecvTimeoutError::Timeout) => py.check_signals()?,
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(error("the run's thread panicked (a bug: please report it)"));
            }
        }
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("CollectorHilError", m.py().get_type::<CollectorHilError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<config::Config>()?;
    runs::register(m)?;
    Ok(())
}
