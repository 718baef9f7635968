//! The session's recording slot: filled at the start (`run --record`, `test`) or by a
//! live `record-start`, emptied by `record-stop` or at the end. The consumer thread
//! feeds whatever recorder is in it (a lock on the consumer side only, never in the tick).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, Weak};
use std::time::{Duration, Instant};

use crate::hil::live::{Live, RecordRefused, RecorderControl};
use crate::hil::recording::{ConfigSource, RecordError, Recorder, RecordingHeader, ScenarioSource};
use crate::hil::ring::RecordSink;
use crate::hil::rt::record::Record;

/// What a session is asked to record; the caller builds the config part (it owns the
/// config layer).
#[derive(Clone, Debug)]
pub struct RecordRequest {
    /// The recording folder.
    pub dir: PathBuf,
    /// The command that records (`run`, `test`).
    pub command: String,
    /// The configuration (file, text, overrides, resolved values).
    pub config: ConfigSource,
    /// The scenario, if any.
    pub scenario: Option<ScenarioSource>,
    /// A folder holding a recording is replaced (`test` re-runs into its folder) rather
    /// than refused.
    pub replace: bool,
    /// The loop runs on a simulated clock from 0 (lock-step).
    pub simulated_clock: bool,
}

type Factory = Box<dyn Fn() -> (RecordingHeader, crate::hil::recording::EventSource) + Send + Sync>;

/// The slot (see the module docs).
pub(super) struct Recordings {
    slot: Mutex<Option<Recorder>>,
    /// Makes the `RecordingHeader` and event feed of a recording started now (`None`: refused).
    new: Option<Factory>,
    /// Why a live start is refused, when it is.
    refusal: String,
    /// The fault timeline's texts, for every recording's manifest.
    pub(super) faults: Vec<String>,
    /// The last tick the consumer has handed to the slot (`u64::MAX` once it finished):
    /// a `record-stop` at tick T waits for it to reach T, so the recording holds every
    /// tick up to the stop although the consumer polls the ring up to 20 ms late.
    drained: AtomicU64,
}

/// How long a `record-stop` waits for the consumer to reach its tick (it is at most one
/// poll behind, 20 ms; far more only when the host is starved).
const STOP_WAIT: Duration = Duration::from_secs(2);

impl Recordings {
    /// An empty slot that refuses live starts.
    pub(super) fn new(faults: Vec<String>) -> Recordings {
        Recordings {
            slot: Mutex::new(None),
            new: None,
            refusal: "this run cannot start recordings (no config source)".into(),
            faults,
            drained: AtomicU64::new(0),
        }
    }

    fn slot(&self) -> MutexGuard<'_, Option<Recorder>> {
        self.slot.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Put `r` in the slot.
    pub(super) fn put(&self, r: Recorder) {
        *self.slot() = Some(r);
    }

    /// Take the recorder out of the slot.
    pub(super) fn take(&self) -> Option<Recorder> {
        self.slot().take()
    }

    /// A slot like this one (its recorder moved over) whose live starts record with
    /// `base` (the start times renewed) and `hub`'s events (`base` `None`: refused with
    /// `refusal`).
    pub(super) fn with_live_start(
        &self,
        base: Option<RecordingHeader>,
        hub: Weak<Live>,
        refusal: String,
    ) -> Recordings {
        let new: Option<Factory> = match base {
            None => None,
            Some(base) => Some(Box::new(move || {
                let (start_unix_ns, clock_origin_ns) = RecordingHeader::now_pair();
                let feed = match hub.upgrade() {
                    Some(h) => super::live::event_feed(&h),
                    None => Box::new(|| None),
                };
                (
                    RecordingHeader {
                        start_unix_ns,
                        clock_origin_ns,
                        ..base.clone()
                    },
                    feed,
                )
            })),
        };
        Recordings {
            slot: Mutex::new(self.take()),
            new,
            refusal,
            drained: AtomicU64::new(self.drained.load(Ordering::Acquire)),
            faults: self.faults.clone(),
        }
    }
}

/// Why a live `record-start`/`record-stop` was refused.
#[derive(Debug, thiserror::Error)]
pub enum RecordingsError {
    /// This run cannot start recordings (why, from its assembly).
    #[error("{0}")]
    Unavailable(String),
    /// A recording is already going.
    #[error("already recording into {}", .0.display())]
    AlreadyRecording(PathBuf),
    /// `record-stop` with no recording going.
    #[error("not recording")]
    NotRecording,
    /// The recorder's own error (its folder, the file).
    #[error(transparent)]
    Recorder(#[from] RecordError),
}

impl RecorderControl for Recordings {
    fn start(&self, dir: Option<&Path>, tick: u64) -> Result<PathBuf, RecordRefused> {
        let new = self
            .new
            .as_ref()
            .ok_or_else(|| RecordingsError::Unavailable(self.refusal.clone()))?;
        if let Some(r) = self.slot().as_ref() {
            return Err(RecordingsError::AlreadyRecording(r.dir().to_path_buf()).into());
        }
        let dir = match dir {
            Some(d) => d.to_path_buf(),
            None => PathBuf::from(format!("recording-tick-{tick}")),
        };
        // Made without the lock: the telemetry thread takes it for every record, and the
        // file system may be slow.
        let (info, events) = new();
        let mut r = Recorder::create_new(&dir, info).map_err(RecordingsError::from)?;
        // A refused start removes what it created: a retry into the same folder works.
        let ready = r
            .set_faults(self.faults.clone())
            .and_then(|()| r.add_event_source(events));
        if let Err(e) = ready {
            r.abandon();
            return Err(RecordingsError::from(e).into());
        }
        let mut slot = self.slot();
        if let Some(cur) = slot.as_ref() {
            let busy = RecordingsError::AlreadyRecording(cur.dir().to_path_buf());
            drop(slot);
            r.abandon();
            return Err(busy.into());
        }
        *slot = Some(r);
        Ok(dir)
    }

    fn stop(&self, tick: u64) -> Result<PathBuf, RecordRefused> {
        let deadline = Instant::now() + STOP_WAIT;
        while self.drained.load(Ordering::Acquire) < tick && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        let r = self.slot().take().ok_or(RecordingsError::NotRecording)?;
        let dir = r.dir().to_path_buf();
        let m = r
            .close_now(&format!("record-stop at tick {tick}"))
            .map_err(RecordingsError::from)?;
        if let Some(why) = &m.incomplete_reason {
            tracing::warn!(dir = %dir.display(), "recording incomplete: {why}");
        }
        Ok(dir)
    }
}

/// The consumer side of [`Recordings`].
pub(super) struct RecordingsSink(pub(super) Arc<Recordings>);

impl RecordSink for RecordingsSink {
    fn record(&mut self, r: &Record) -> std::io::Result<()> {
        let written = match self.0.slot().as_mut() {
            Some(rec) => rec.record(r),
            None => Ok(()),
        };
        if let Record::Tick(t) = r {
            self.0.drained.store(t.tick, Ordering::Release);
        }
        written
    }
    fn idle(&mut self) -> std::io::Result<()> {
        match self.0.slot().as_mut() {
            Some(rec) => rec.idle(),
            None => Ok(()),
        }
    }
    fn finish(&mut self) -> std::io::Result<()> {
        self.0.drained.store(u64::MAX, Ordering::Release);
        match self.0.slot().as_mut() {
            Some(rec) => rec.finish(),
            None => Ok(()),
        }
    }
}
