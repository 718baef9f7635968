//! Recording a run into one folder, from the consumer side of the loop's ring:
//!
//! | file | what |
//! |---|---|
//! | `bus.log` | every frame received and sent, candump log format (`canplayer`, python-can `LogReader`) |
//! | `frames.csv` | the same frames with their tick, direction and whether the bus took them (replay's input) |
//! | `ticks.csv` | one row per tick: timing, applied inputs, plant outputs, counters ([`TickRow`]) |
//! | `ticks.mf4` | the per-tick signals as ASAM MDF 4 (written when the run stops) |
//! | `config.toml`, `scenario.toml` | copies of the files the run used |
//! | `input.KEY.csv` | copies of the data files they name (speed, heave, irregularity profiles) |
//! | `manifest.json` | program, config (resolved, hashed), scenario, rate, interface, times, exit reason, counters, dropped records, every file's size and SHA-256 ([`Manifest`]) |
//!
//! Every file is created new (`O_EXCL | O_NOFOLLOW | O_NONBLOCK`): nothing already in
//! the folder — a link, a FIFO, an old file — is written through or waited on.
//! Lines are only ever written whole: rows are formatted into a buffer and the
//! buffer goes to the file at line boundaries, every [`FLUSH_INTERVAL`] (and when
//! it grows past [`FLUSH_BYTES`]). A write that fails (disk full) is reported once
//! (`warn!`, file and tick), the file is cut back to its last whole row, nothing more
//! is written, and the closed manifest says the recording is incomplete and why; the
//! recorder goes on taking records, so the run goes on. A run stopped by
//! SIGINT/SIGTERM flushes and closes everything; one killed by SIGKILL leaves every
//! file readable up to the last flush (and a manifest at most [`MANIFEST_INTERVAL`]
//! old saying `running`, without hashes: [`verify`] refuses it).

pub mod candump;
mod folder;
mod lines;
pub mod load;
pub mod manifest;
pub mod mdf;
mod recorder;
pub mod table;
pub mod verify;

use std::path::PathBuf;
use std::time::Duration;

pub use folder::is_recording_file;
pub use load::{LoadError, Recording, load_unverified};
pub use manifest::{
    ConfigInfo, FileEntry, InputInfo, Manifest, Program, RecordCounts, ScenarioInfo, TimingInfo,
    WriteFailure,
};
pub use recorder::{Recorder, spawn};
pub use table::{FRAME_COLUMNS, FrameRow, TICK_COLUMNS, TickRow};
pub use verify::{VerifyError, load_recording, verify};

/// Buffered rows go to the files at least this often.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(200);
/// … or when a buffer holds this many bytes.
pub const FLUSH_BYTES: usize = 256 * 1024;
/// `manifest.json` is rewritten (atomically) with the counters so far this often.
pub const MANIFEST_INTERVAL: Duration = Duration::from_secs(1);

/// File names inside a recording folder.
pub mod files {
    /// candump log.
    pub const BUS_LOG: &str = "bus.log";
    /// Frames with ticks.
    pub const FRAMES: &str = "frames.csv";
    /// Per-tick table.
    pub const TICKS: &str = "ticks.csv";
    /// MDF 4 of the per-tick signals.
    pub const MF4: &str = "ticks.mf4";
    /// Manifest.
    pub const MANIFEST: &str = "manifest.json";
    /// Copy of the config file.
    pub const CONFIG: &str = "config.toml";
    /// Copy of the scenario file.
    pub const SCENARIO: &str = "scenario.toml";
    /// Events applied to the running loop (control socket, live faults).
    pub const EVENTS: &str = "events.csv";
    /// Space kept free while recording, so the final manifest can be written on a full disk.
    pub const RESERVE: &str = "manifest.reserve";
    /// The MDF while it is written at close (a kill then leaves it behind).
    pub const MF4_TMP: &str = "ticks.mf4.tmp";
    /// What `test` writes next to its recording (derived from it, not evidence).
    pub const DERIVED: [&str; 3] = ["summary.json", "junit.xml", "report.html"];

    /// The name of the copy of the input file `key` (`run.profile` → `input.run.profile.csv`).
    pub fn input(key: &str, source: &std::path::Path) -> String {
        let ext = source
            .extension()
            .and_then(|e| e.to_str())
            .filter(|e| !e.is_empty() && e.chars().all(|c| c.is_ascii_alphanumeric()))
            .unwrap_or("csv");
        let key: String = key
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '_' || c == '.' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        format!("input.{key}.{ext}")
    }
}

/// One row of `events.csv`: something applied to the running loop from outside the
/// frames (a `--set` over the control socket, a live fault, a mark), with the tick
/// it took effect after.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EventRow {
    /// Plant tick when it was applied (in effect from tick + 1).
    pub tick: u64,
    /// What kind (`set`, `speed`, `fault-start`, `fault-stop`, `mark`, …).
    pub kind: String,
    /// Its text (e.g. `rails.natural_frequency="120 rad/s"`).
    pub value: String,
}

/// Where the recorder polls for events (called on the consumer thread, never blocks).
pub type EventSource = Box<dyn FnMut() -> Option<EventRow> + Send>;

/// A recording problem, naming the file.
#[derive(Debug, thiserror::Error)]
#[error("recording {}: {cause}", path.display())]
pub struct RecordError {
    /// The file or folder.
    pub path: PathBuf,
    /// Cause (not a `source`: printed once, in the message).
    pub cause: std::io::Error,
}

/// A data file a config or scenario names (a speed, heave or irregularity profile), to
/// be copied into the recording with its hash (read by the caller, which resolves it).
#[derive(Clone, Debug, Default)]
pub struct InputFile {
    /// The key that names it: `run.profile`, `rail_model.heave_profile`,
    /// `rail_model.irregularity.measured` (a config), `speed_profile` (a scenario).
    pub key: String,
    /// Where it was read from.
    pub source: PathBuf,
    /// Its bytes.
    pub bytes: Vec<u8>,
}

/// The configuration to put in the manifest (built by the caller, which owns the config layer).
#[derive(Clone, Debug, Default)]
pub struct ConfigSource {
    /// The file it came from.
    pub source: PathBuf,
    /// Its text.
    pub text: String,
    /// `--set` overrides, in order.
    pub overrides: Vec<String>,
    /// Every resolved value, SI (the validated config, serialised); a speed profile in it
    /// is kept as its point count and hash ([`InputFile`]s carry the data).
    pub resolved: serde_json::Value,
    /// The data files the config names, after the overrides.
    pub inputs: Vec<InputFile>,
}

/// The scenario to put in the manifest.
#[derive(Clone, Debug, Default)]
pub struct ScenarioSource {
    /// The file it came from.
    pub source: PathBuf,
    /// Its text.
    pub text: String,
    /// The data files it names (`speed_profile`).
    pub inputs: Vec<InputFile>,
}

/// What a recording needs to know before the first record.
#[derive(Clone, Debug)]
pub struct RecordingHeader {
    /// The command that records (`run`, `test`, …).
    pub command: String,
    /// Interface name as candump prints it (`vcan0`; `inprocess` for the in-process bus).
    pub interface: String,
    /// Frames are sent as CAN FD with bit-rate switching.
    pub can_fd: bool,
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// Tick period, ns.
    pub period_ns: u64,
    /// The loop clock's reading at `start_unix_ns` (0 for a simulated clock).
    pub clock_origin_ns: u64,
    /// Wall-clock start, ns since the Unix epoch.
    pub start_unix_ns: u64,
    /// Configuration.
    pub config: ConfigSource,
    /// Scenario, if any.
    pub scenario: Option<ScenarioSource>,
    /// Ring capacity, records (for the manifest).
    pub ring_capacity: usize,
}

impl RecordingHeader {
    /// Wall-clock now and the monotonic clock now, read together (for `start_unix_ns`
    /// and `clock_origin_ns` of a run on `MonotonicClock`).
    pub fn now_pair() -> (u64, u64) {
        use crate::hil::rt::Clock;
        let mono = crate::hil::rt::MonotonicClock.now();
        let unix = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        (unix, mono)
    }
}
