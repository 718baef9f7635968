//! Live operation of a running plant: the control socket, the web dashboard and the
//! Prometheus metrics, all on non-real-time threads.
//!
//! Everything meets in [`Live`]: it owns the client end of the loop's [`link`](crate::hil::rt::link) (requests
//! go to the loop through a bounded wait-free ring and are applied at a tick
//! boundary), reads the counters the loop publishes as atomics ([`LiveStats`]), and
//! keeps a short history of telemetry samples for the plots, fed by whoever drains
//! the telemetry ring. The socket ([`control`]), the dashboard ([`web`]) and the
//! metrics endpoint ([`metrics`]) all call [`Live::handle`] / read [`Live`]: one path.

pub mod control;
mod handle;
mod history;
pub mod http;
pub mod metrics;
mod requests;
mod status;
pub mod web;

pub use handle::{MAX_SPEED_KMH, overrides_with};
pub use history::{HISTORY_RATE_HZ, HISTORY_SECONDS, History, LiveSink, Sample};
pub use requests::{
    FaultCheck, LiveError, LiveEvent, LiveEventKind, ParamValidator, RecordRefused,
    RecorderControl, Request, SetRefused, Validator,
};

use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::hil::rt::link::{Action, LinkClient, LiveStats, Outcome};

use crate::hil::faultlog::FaultBook;

/// How long a request waits for the loop to take it.
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(2);

/// Fixed facts of the run the status reports.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StatusInfo {
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// The bus, as `Bus::describe` says.
    pub bus: String,
    /// The config file.
    pub config: String,
}

/// The hub of live operation (shared by the socket, the dashboard and the metrics threads).
pub struct Live {
    client: Mutex<LinkClient>,
    stats: Arc<LiveStats>,
    history: Mutex<History>,
    info: StatusInfo,
    validator: Option<Validator>,
    overrides: Mutex<Vec<(String, String)>>,
    subscribers: Mutex<Vec<crossbeam_channel::Sender<LiveEvent>>>,
    recorder: Mutex<Option<Arc<dyn RecorderControl>>>,
    recording: Mutex<Option<PathBuf>>,
    faults: Arc<FaultBook>,
    fault_check: Option<FaultCheck>,
}

pub(super) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panicked holder leaves plain data behind: keep serving.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Live {
    /// The hub for a loop: the client end of its link and its counters.
    pub fn new(client: LinkClient, stats: Arc<LiveStats>, info: StatusInfo) -> Live {
        Live {
            client: Mutex::new(client),
            stats,
            history: Mutex::new(History::new(info.rate_hz)),
            info,
            validator: None,
            overrides: Mutex::new(Vec::new()),
            subscribers: Mutex::new(Vec::new()),
            recorder: Mutex::new(None),
            recording: Mutex::new(None),
            faults: Arc::new(FaultBook::default()),
            fault_check: None,
        }
    }

    /// Faults are listed from `book` (which holds the run's timeline) and live starts are
    /// checked by `check` (without one, `fault-start` is refused).
    pub fn with_faults(mut self, book: Arc<FaultBook>, check: FaultCheck) -> Live {
        self.faults = book;
        self.fault_check = Some(check);
        self
    }

    /// The run's fault book.
    pub fn fault_book(&self) -> &Arc<FaultBook> {
        &self.faults
    }

    /// Parameter changes are validated by `v` (without one, `set` is refused).
    pub fn with_validator(mut self, v: Validator) -> Live {
        self.validator = Some(v);
        self
    }

    /// Recording start/stop go to `r`.
    pub fn set_recorder(&self, r: Arc<dyn RecorderControl>) {
        *lock(&self.recorder) = Some(r);
    }

    /// Say that a recording started outside `record-start` (`run --record`) writes into
    /// `dir`, for the status.
    pub fn note_recording(&self, dir: Option<PathBuf>) {
        *lock(&self.recording) = dir;
    }

    /// The counters the loop publishes.
    pub fn stats(&self) -> &LiveStats {
        &self.stats
    }

    /// Facts of the run.
    pub fn info(&self) -> &StatusInfo {
        &self.info
    }

    /// The telemetry history (locked briefly; the loop never takes this lock).
    pub fn history(&self) -> MutexGuard<'_, History> {
        lock(&self.history)
    }

    /// One telemetry sample (called by the thread that drains the telemetry ring).
    pub fn on_sample(&self, s: &Sample) {
        lock(&self.history).push(s);
    }

    /// Live inputs from now on, for the recording.
    pub fn subscribe(&self) -> crossbeam_channel::Receiver<LiveEvent> {
        let (tx, rx) = crossbeam_channel::unbounded();
        lock(&self.subscribers).push(tx);
        rx
    }

    pub(super) fn emit(&self, tick: u64, kind: LiveEventKind) {
        let e = LiveEvent { tick, kind };
        lock(&self.subscribers).retain(|s| s.send(e.clone()).is_ok());
    }

    /// Send one action to the loop and wait (off the loop) for its outcome.
    pub fn request(&self, action: Action) -> Result<Outcome, LiveError> {
        let mut c = lock(&self.client);
        c.seq += 1;
        let seq = c.seq;
        c.push(seq, action).map_err(|_| LiveError::Busy)?;
        let deadline = Instant::now() + REQUEST_TIMEOUT;
        loop {
            while let Some((s, o)) = c.pop() {
                // Older outcomes belong to requests that timed out; they are dropped here.
                if s == seq {
                    return Ok(o);
                }
            }
            if Instant::now() > deadline {
                return Err(LiveError::Timeout(REQUEST_TIMEOUT));
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }
}
