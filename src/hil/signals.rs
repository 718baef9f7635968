//! SIGINT, SIGTERM and SIGHUP as one stop flag for the whole process: installed once (by
//! the first command that asks, before it opens anything), read by every loop after.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

static STOP: Mutex<Option<Arc<AtomicBool>>> = Mutex::new(None);

/// The process's stop flag, set by SIGINT, SIGTERM or SIGHUP; the handler is installed
/// on the first call.
pub fn stop_flag() -> Result<Arc<AtomicBool>, ctrlc::Error> {
    let mut slot = STOP.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(s) = slot.as_ref() {
        return Ok(s.clone());
    }
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))?;
    // A parent may have started us with these blocked (a signal sent before the handler
    // existed then waits, pending): with the handler in place, take them.
    // SAFETY: a sigset_t built by sigemptyset/sigaddset, the calling thread's mask.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut set, sig);
        }
        libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
    }
    *slot = Some(stop.clone());
    Ok(stop)
}

/// Whether a signal has asked the process to stop (false before [`stop_flag`]).
pub fn stop_requested() -> bool {
    let slot = STOP.lock().unwrap_or_else(|e| e.into_inner());
    slot.as_ref().is_some_and(|s| s.load(Ordering::Relaxed))
}
