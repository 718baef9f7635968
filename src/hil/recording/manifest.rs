//! `manifest.json`: what ran, with what, how it ended, and what the recording holds.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::hil::rt::record::Dropped;

/// The format tag in every manifest; readers refuse other formats.
pub const FORMAT: &str = "collector-hil-recording/2";

/// The format before file hashes: read only unverified (`replay --no-verify`).
pub const FORMAT_1: &str = "collector-hil-recording/1";

/// `exit_reason` while the run is going on (and after a SIGKILL).
pub const RUNNING: &str = "running";

/// The program that recorded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Program {
    /// Crate name.
    pub name: String,
    /// Crate version.
    pub version: String,
    /// Git revision of the build (`HEAD` when it was built), when known.
    pub git_revision: Option<String>,
}

impl Program {
    /// This build.
    pub fn this() -> Program {
        Program {
            name: env!("CARGO_PKG_NAME").into(),
            version: env!("CARGO_PKG_VERSION").into(),
            git_revision: option_env!("COLLECTOR_HIL_GIT_REV").map(str::to_string),
        }
    }
}

/// The configuration a run used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConfigInfo {
    /// The file it was loaded from (relative paths in it are anchored there).
    pub source: String,
    /// `--set KEY=VALUE` overrides applied, in order.
    pub overrides: Vec<String>,
    /// The copy of the file's text in the recording folder.
    pub file: String,
    /// SHA-256 of the file's text, hex.
    pub file_sha256: String,
    /// Every resolved value (after overrides and validation), SI.
    pub resolved: serde_json::Value,
    /// SHA-256 of `resolved` as compact JSON, hex.
    pub resolved_sha256: String,
    /// Data files the config names (speed, heave, irregularity profiles), copied in.
    #[serde(default)]
    pub inputs: Vec<InputInfo>,
}

/// A data file a config or scenario names, copied into the recording folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputInfo {
    /// The key that names it (`run.profile`, `rail_model.heave_profile`, `speed_profile`).
    pub key: String,
    /// The file it was read from.
    pub source: String,
    /// Its copy in the recording folder.
    pub file: String,
    /// SHA-256 of its bytes, hex.
    pub sha256: String,
}

/// One file of a closed recording: its size and hash, in the order a reader reads them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "FileEntryText")]
pub struct FileEntry {
    /// Name in the folder.
    pub name: String,
    /// Bytes (`None` while running, or in a format-1 manifest).
    pub size: Option<u64>,
    /// SHA-256, hex (`None` as `size`).
    pub sha256: Option<String>,
}

/// A file entry as written: a bare name (format 1, or while running) or the full entry.
#[derive(Deserialize)]
#[serde(untagged)]
enum FileEntryText {
    Name(String),
    Full {
        name: String,
        size: Option<u64>,
        sha256: Option<String>,
    },
}

impl From<FileEntryText> for FileEntry {
    fn from(t: FileEntryText) -> FileEntry {
        match t {
            FileEntryText::Name(name) => FileEntry::named(&name),
            FileEntryText::Full { name, size, sha256 } => FileEntry { name, size, sha256 },
        }
    }
}

impl FileEntry {
    /// An entry not hashed yet.
    pub fn named(name: &str) -> FileEntry {
        FileEntry {
            name: name.to_string(),
            size: None,
            sha256: None,
        }
    }
}

/// The first write the recorder could not make (disk full, I/O error): the files end at
/// the last whole row written before it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WriteFailure {
    /// The file it failed on.
    pub file: String,
    /// The last tick recorded when it failed.
    pub tick: u64,
    /// The error.
    pub error: String,
}

impl std::fmt::Display for WriteFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "writing {} failed at tick {}: {}",
            self.file, self.tick, self.error
        )
    }
}

/// The scenario a run used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScenarioInfo {
    /// The file it was loaded from.
    pub source: String,
    /// The copy of its text in the recording folder.
    pub file: String,
    /// SHA-256 of its text, hex.
    pub sha256: String,
    /// Data files it names (`speed_profile`), copied in.
    #[serde(default)]
    pub inputs: Vec<InputInfo>,
}

/// Loop timing of the run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimingInfo {
    /// Wake-up latency percentiles and maximum, ns.
    pub latency_p50_ns: u64,
    /// 99th percentile, ns.
    pub latency_p99_ns: u64,
    /// Largest, ns.
    pub latency_max_ns: u64,
    /// Compute time percentiles and maximum, ns.
    pub compute_p50_ns: u64,
    /// 99th percentile, ns.
    pub compute_p99_ns: u64,
    /// Largest, ns.
    pub compute_max_ns: u64,
    /// Missed deadlines.
    pub overruns: u64,
    /// Ticks skipped by re-phasing after overruns.
    pub skipped_ticks: u64,
    /// Frames the bus would not take.
    pub tx_dropped: u64,
    /// Frames received.
    pub rx_frames: u64,
}

impl TimingInfo {
    /// From the loop's timing.
    pub fn of(t: &crate::hil::rt::Timing) -> TimingInfo {
        TimingInfo {
            latency_p50_ns: t.latency.value_at_quantile(0.5),
            latency_p99_ns: t.latency.value_at_quantile(0.99),
            latency_max_ns: t.latency.max(),
            compute_p50_ns: t.compute.value_at_quantile(0.5),
            compute_p99_ns: t.compute.value_at_quantile(0.99),
            compute_max_ns: t.compute.max(),
            overruns: t.overruns,
            skipped_ticks: t.skipped_ticks,
            tx_dropped: t.tx_dropped,
            rx_frames: t.rx_frames,
        }
    }
}

/// What the recording holds.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RecordCounts {
    /// Rows in `ticks.csv`.
    pub ticks_written: u64,
    /// Rows in `frames.csv` (lines in `bus.log` are the rows that were on the bus).
    pub frames_written: u64,
    /// Rows in `events.csv`.
    #[serde(default)]
    pub events_written: u64,
    /// Lines in `bus.log`.
    #[serde(default)]
    pub bus_log_lines: u64,
    /// Records the loop dropped because the ring was full (the writer fell behind).
    pub dropped: Dropped,
    /// Ring capacity, records.
    pub ring_capacity: usize,
    /// Every record of the run is in the files (nothing dropped, the run ended cleanly).
    pub complete: bool,
}

/// `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`FORMAT`].
    pub format: String,
    /// The recording program.
    pub program: Program,
    /// The command that recorded (`run`, `test`, …).
    pub command: String,
    /// Start, RFC 3339 UTC.
    pub started_utc: String,
    /// Start, ns since the Unix epoch (the origin of `bus.log` times).
    pub started_unix_ns: u64,
    /// Stop, RFC 3339 UTC (`None` while running or after SIGKILL).
    pub stopped_utc: Option<String>,
    /// CAN interface (`vcan0`, `can0`, `inprocess`).
    pub interface: String,
    /// Frames sent as CAN FD.
    pub can_fd: bool,
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// Tick period, ns.
    pub period_ns: u64,
    /// Configuration.
    pub config: ConfigInfo,
    /// Scenario, when the run had one.
    pub scenario: Option<ScenarioInfo>,
    /// `running`, `signal`, `ticks` (the tick limit), `bus error: …`, or what the caller says.
    pub exit_reason: String,
    /// Plant ticks done.
    pub ticks: u64,
    /// The plant's counters at the end (or at the last manifest update).
    pub counters: serde_json::Value,
    /// Loop timing (at the end).
    pub timing: Option<TimingInfo>,
    /// What the files hold.
    pub records: RecordCounts,
    /// The evidence is whole: the run stopped cleanly, nothing was dropped, every write
    /// succeeded (`false` while running).
    #[serde(default)]
    pub complete: bool,
    /// Why it is not complete (`None` when it is, or while running).
    #[serde(default)]
    pub incomplete_reason: Option<String>,
    /// The first write that failed, when one did.
    #[serde(default)]
    pub write_failure: Option<WriteFailure>,
    /// The files of the recording, relative to its folder, in the order they are read;
    /// with their size and SHA-256 once it is closed.
    pub files: Vec<FileEntry>,
    /// The fault timeline in the text form with ticks (`silence at_tick=500 for_ticks=20`),
    /// entry `i` in engine slot `i`; live faults are in `events.csv`.
    #[serde(default)]
    pub faults: Vec<String>,
}

/// SHA-256 of `bytes`, lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let d = Sha256::digest(bytes);
    crate::hil::recording::table::hex(&d).to_ascii_lowercase()
}

/// RFC 3339 UTC with microseconds for ns since the Unix epoch.
pub fn rfc3339(unix_ns: u64) -> String {
    let t = std::time::UNIX_EPOCH + std::time::Duration::from_nanos(unix_ns);
    humantime::format_rfc3339_micros(t).to_string()
}
