//! Recording a run into one folder, from the consumer side of the loop's ring:
//!
//! | file | what |
//! |---|---|
//! | `bus.log` | every frame received and sent, candump log format (`canplayer`, python-can `LogReader`) |
//! | `frames.csv` | the same frames with their tick, direction and whether the bus took them (replay's input) |
//! | `ticks.csv` | one row per tick: timing, applied inputs, plant outputs, counters ([`TickRow`]) |
//! | `ticks.mf4` | the per-tick signals as ASAM MDF 4 (written when the run stops) |
//! | `config.toml`, `scenario.toml` | copies of the files the run used |
//! | `manifest.json` | program, config (resolved, hashed), scenario, rate, interface, times, exit reason, counters, dropped records ([`Manifest`]) |
//!
//! Lines are only ever written whole: rows are formatted into a buffer and the
//! buffer goes to the file at line boundaries, every [`FLUSH_INTERVAL`] (and when
//! it grows past [`FLUSH_BYTES`]). A run stopped by SIGINT/SIGTERM flushes and
//! closes everything; one killed by SIGKILL leaves every file readable up to the
//! last flush (and a manifest at most [`MANIFEST_INTERVAL`] old saying `running`).

pub mod candump;
pub mod load;
pub mod manifest;
pub mod mdf;
pub mod table;

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

pub use load::{LoadError, Recording, load_recording};
pub use manifest::{ConfigInfo, Manifest, Program, RecordCounts, ScenarioInfo, TimingInfo};
pub use table::{FRAME_COLUMNS, FrameRow, TICK_COLUMNS, TickRow};

use crate::hil::ring::RecordSink;
use crate::hil::rt::plant::Counters;
use crate::hil::rt::record::{Direction, Dropped, Record};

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

/// The configuration to put in the manifest (built by the caller, which owns the config layer).
#[derive(Clone, Debug)]
pub struct ConfigSource {
    /// The file it came from.
    pub source: PathBuf,
    /// Its text.
    pub text: String,
    /// `--set` overrides, in order.
    pub overrides: Vec<String>,
    /// Every resolved value, SI (the validated config, serialised).
    pub resolved: serde_json::Value,
}

/// The scenario to put in the manifest.
#[derive(Clone, Debug)]
pub struct ScenarioSource {
    /// The file it came from.
    pub source: PathBuf,
    /// Its text.
    pub text: String,
}

/// What a recording needs to know before the first record.
#[derive(Clone, Debug)]
pub struct RunInfo {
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

impl RunInfo {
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

/// Rows buffered in memory and written to their file at line boundaries only.
struct Lines {
    path: PathBuf,
    file: File,
    buf: Vec<u8>,
}

impl Lines {
    fn create(path: PathBuf) -> Result<Lines, RecordError> {
        let file = File::create(&path).map_err(|source| RecordError {
            path: path.clone(),
            cause: source,
        })?;
        Ok(Lines {
            path,
            file,
            buf: Vec::with_capacity(FLUSH_BYTES),
        })
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if !self.buf.is_empty() {
            self.file.write_all(&self.buf)?;
            self.buf.clear();
        }
        Ok(())
    }

    fn error(&self, source: std::io::Error) -> std::io::Error {
        std::io::Error::new(source.kind(), format!("{}: {source}", self.path.display()))
    }
}

/// A CSV file of serde rows, written through [`Lines`].
struct CsvLines {
    lines: Lines,
}

impl CsvLines {
    fn create(path: PathBuf) -> Result<CsvLines, RecordError> {
        Ok(CsvLines {
            lines: Lines::create(path)?,
        })
    }

    fn row(&mut self, row: &impl serde::Serialize) -> std::io::Result<()> {
        // A writer per row over the line buffer, flushed at once: `buf` only ever
        // holds complete lines. (The header is written by hand at creation.)
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .buffer_capacity(512)
            .from_writer(&mut self.lines.buf);
        w.serialize(row).map_err(std::io::Error::other)?;
        w.flush()
    }
}

/// The recorder: a [`RecordSink`] writing one folder. Create it before the loop
/// starts, run it on the ring's consumer thread, [`Recorder::close`] it after the loop.
pub struct Recorder {
    dir: PathBuf,
    manifest: Manifest,
    bus_log: Lines,
    frames: CsvLines,
    ticks: CsvLines,
    line: String,
    period_s: f64,
    origin_ns: u64,
    start_unix_ns: u64,
    last_flush: Instant,
    last_manifest: Instant,
    counters: Counters,
    events: Option<(CsvLines, Vec<EventSource>)>,
}

impl Recorder {
    /// Poll `source` for events (each poll of the ring, until it returns `None`) and
    /// write them to `events.csv`.
    pub fn add_event_source(&mut self, source: EventSource) -> Result<(), RecordError> {
        if self.events.is_none() {
            let mut t = CsvLines::create(self.dir.join(files::EVENTS))?;
            t.lines.buf.extend_from_slice(b"tick,kind,value\n");
            self.events = Some((t, Vec::new()));
            self.manifest.files.push(files::EVENTS.into());
        }
        if let Some((_, sources)) = self.events.as_mut() {
            sources.push(source);
        }
        Ok(())
    }

    fn poll_events(&mut self) -> std::io::Result<()> {
        if let Some((t, sources)) = self.events.as_mut() {
            for s in sources.iter_mut() {
                while let Some(e) = s() {
                    t.row(&e)?;
                }
            }
        }
        Ok(())
    }

    /// As [`Recorder::create`], but refuse a folder that holds a recording already:
    /// a `run --record` or `ctl record-start` never overwrites evidence.
    pub fn create_new(dir: &Path, info: RunInfo) -> Result<Recorder, RecordError> {
        let manifest = dir.join(files::MANIFEST);
        if manifest.exists() {
            return Err(RecordError {
                path: dir.to_path_buf(),
                cause: std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    "holds a recording already (manifest.json); choose another folder or remove it",
                ),
            });
        }
        Recorder::create(dir, info)
    }

    /// Create (or reuse) `dir` and open every file; writes `manifest.json` (running)
    /// and the copies of the config and scenario.
    pub fn create(dir: &Path, info: RunInfo) -> Result<Recorder, RecordError> {
        let err = |path: &Path| {
            let path = path.to_path_buf();
            move |source| RecordError {
                path,
                cause: source,
            }
        };
        std::fs::create_dir_all(dir).map_err(err(dir))?;
        let write = |name: &str, text: &str| {
            let p = dir.join(name);
            crate::report::output::write_atomically(&p, |w| w.write_all(text.as_bytes()))
                .map_err(err(&p))
        };
        write(files::CONFIG, &info.config.text)?;
        let resolved_json = serde_json::to_vec(&info.config.resolved).unwrap_or_default();
        let scenario = match &info.scenario {
            Some(s) => {
                write(files::SCENARIO, &s.text)?;
                Some(ScenarioInfo {
                    source: s.source.display().to_string(),
                    file: files::SCENARIO.into(),
                    sha256: manifest::sha256_hex(s.text.as_bytes()),
                })
            }
            None => None,
        };
        let mut names = vec![
            files::BUS_LOG,
            files::FRAMES,
            files::TICKS,
            files::MF4,
            files::CONFIG,
        ];
        if scenario.is_some() {
            names.push(files::SCENARIO);
        }
        let manifest = Manifest {
            format: manifest::FORMAT.into(),
            program: Program::this(),
            command: info.command.clone(),
            started_utc: manifest::rfc3339(info.start_unix_ns),
            started_unix_ns: info.start_unix_ns,
            stopped_utc: None,
            interface: info.interface.clone(),
            can_fd: info.can_fd,
            rate_hz: info.rate_hz,
            period_ns: info.period_ns,
            config: ConfigInfo {
                source: info.config.source.display().to_string(),
                overrides: info.config.overrides.clone(),
                file: files::CONFIG.into(),
                file_sha256: manifest::sha256_hex(info.config.text.as_bytes()),
                resolved: info.config.resolved.clone(),
                resolved_sha256: manifest::sha256_hex(&resolved_json),
            },
            scenario,
            exit_reason: manifest::RUNNING.into(),
            ticks: 0,
            counters: serde_json::to_value(Counters::default()).unwrap_or_default(),
            timing: None,
            records: RecordCounts {
                ring_capacity: info.ring_capacity,
                ..RecordCounts::default()
            },
            files: names.iter().map(|s| s.to_string()).collect(),
            faults: Vec::new(),
        };
        let mut r = Recorder {
            dir: dir.to_path_buf(),
            bus_log: Lines::create(dir.join(files::BUS_LOG))?,
            frames: CsvLines::create(dir.join(files::FRAMES))?,
            ticks: CsvLines::create(dir.join(files::TICKS))?,
            manifest,
            line: String::with_capacity(128),
            period_s: info.period_ns as f64 * 1e-9,
            origin_ns: info.clock_origin_ns,
            start_unix_ns: info.start_unix_ns,
            last_flush: Instant::now(),
            last_manifest: Instant::now(),
            counters: Counters::default(),
            events: None,
        };
        // Headers now, so even an empty recording has readable tables.
        r.write_headers().map_err(err(dir))?;
        r.write_manifest()
            .map_err(err(&dir.join(files::MANIFEST)))?;
        Ok(r)
    }

    fn write_headers(&mut self) -> std::io::Result<()> {
        for (t, cols) in [
            (&mut self.frames, &FRAME_COLUMNS[..]),
            (&mut self.ticks, &TICK_COLUMNS[..]),
        ] {
            // By hand, so even an empty run has a header.
            t.lines.buf.extend_from_slice(cols.join(",").as_bytes());
            t.lines.buf.push(b'\n');
        }
        self.flush_files()
    }

    /// The recording folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Put the run's fault timeline (text form with ticks, slot order) in the manifest,
    /// so a replay applies it; call before the loop starts.
    pub fn set_faults(&mut self, faults: Vec<String>) -> Result<(), RecordError> {
        self.manifest.faults = faults;
        self.write_manifest().map_err(|source| RecordError {
            path: self.dir.join(files::MANIFEST),
            cause: source,
        })
    }

    /// The manifest as it stands.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    fn write_manifest(&self) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(&self.manifest).map_err(std::io::Error::other)?;
        crate::report::output::write_atomically(&self.dir.join(files::MANIFEST), |w| {
            w.write_all(text.as_bytes())?;
            w.write_all(b"\n")
        })
    }

    fn flush_files(&mut self) -> std::io::Result<()> {
        // Frames first: every tick in ticks.csv has its frames on disk.
        for l in [
            &mut self.bus_log,
            &mut self.frames.lines,
            &mut self.ticks.lines,
        ] {
            l.flush().map_err(|e| l.error(e))?;
        }
        if let Some((t, _)) = self.events.as_mut() {
            t.lines.flush().map_err(|e| t.lines.error(e))?;
        }
        self.last_flush = Instant::now();
        Ok(())
    }

    /// [`Recorder::close`] while the run goes on (a live `record-stop`): the counters of
    /// the last tick recorded, no loop timing, no ring drops (the run reports those).
    pub fn close_now(self, exit_reason: &str) -> Result<Manifest, RecordError> {
        let (counters, ticks) = (self.counters, self.manifest.ticks);
        self.close(exit_reason, None, &counters, Dropped::default(), ticks)
    }

    /// Flush, then write the final manifest (exit reason, timing, counters, dropped
    /// records) and `ticks.mf4`. `counters` are the plant's at the end.
    pub fn close(
        mut self,
        exit_reason: &str,
        timing: Option<&crate::hil::rt::Timing>,
        counters: &Counters,
        dropped: Dropped,
        ticks: u64,
    ) -> Result<Manifest, RecordError> {
        let dir = self.dir.clone();
        let err = |path: PathBuf| {
            move |source| RecordError {
                path,
                cause: source,
            }
        };
        self.flush_files().map_err(err(dir.clone()))?;
        for l in [&self.bus_log, &self.frames.lines, &self.ticks.lines] {
            l.file.sync_all().map_err(err(l.path.clone()))?;
        }
        let mf4 = dir.join(files::MF4);
        let mf4_result = mdf::write_from_table(&dir.join(files::TICKS), &mf4);
        let m = &mut self.manifest;
        m.exit_reason = exit_reason.to_string();
        m.stopped_utc = Some(manifest::rfc3339(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos() as u64)
                .unwrap_or(0),
        ));
        m.ticks = ticks;
        m.counters = serde_json::to_value(counters).unwrap_or_default();
        m.timing = timing.map(TimingInfo::of);
        m.records.dropped = dropped;
        m.records.complete = dropped.total() == 0;
        if mf4_result.is_err() {
            m.files.retain(|f| f != files::MF4);
        }
        self.write_manifest()
            .map_err(err(dir.join(files::MANIFEST)))?;
        mf4_result.map_err(|e| RecordError {
            path: mf4,
            cause: std::io::Error::other(e),
        })?;
        Ok(self.manifest)
    }
}

/// Drain `rx` into `recorder` on a new thread named `recorder`; join the handle after the
/// loop has dropped its `RecordTx` to get the recorder back (and [`Recorder::close`] it).
pub fn spawn(
    rx: crate::hil::ring::RecordRx,
    mut recorder: Recorder,
) -> std::io::Result<std::thread::JoinHandle<(std::io::Result<u64>, Recorder)>> {
    std::thread::Builder::new()
        .name("recorder".into())
        .spawn(move || {
            let n = crate::hil::ring::drain(rx, &mut [&mut recorder]);
            (n, recorder)
        })
}

impl RecordSink for Recorder {
    fn record(&mut self, r: &Record) -> std::io::Result<()> {
        match r {
            Record::Frame(f) => {
                if f.sent || f.dir == Direction::Rx {
                    let unix = self.start_unix_ns + f.time_ns.saturating_sub(self.origin_ns);
                    let fd =
                        (self.manifest.can_fd && f.dir == Direction::Tx).then_some(candump::FD_BRS);
                    self.line.clear();
                    candump::write_line(
                        &mut self.line,
                        unix,
                        &self.manifest.interface,
                        &f.frame,
                        fd,
                    );
                    self.bus_log.buf.extend_from_slice(self.line.as_bytes());
                }
                self.frames
                    .row(&FrameRow::of(f, self.manifest.can_fd, self.origin_ns))?;
                self.manifest.records.frames_written += 1;
            }
            Record::Tick(t) => {
                self.ticks
                    .row(&TickRow::of(t, self.period_s, self.origin_ns))?;
                self.manifest.records.ticks_written += 1;
                self.manifest.ticks = t.tick;
                self.counters = t.counters;
            }
        }
        if self.ticks.lines.buf.len() > FLUSH_BYTES
            || self.frames.lines.buf.len() > FLUSH_BYTES
            || self.bus_log.buf.len() > FLUSH_BYTES
        {
            self.flush_files()?;
        }
        Ok(())
    }

    fn idle(&mut self) -> std::io::Result<()> {
        self.poll_events()?;
        if self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush_files()?;
        }
        if self.last_manifest.elapsed() >= MANIFEST_INTERVAL {
            self.manifest.counters = serde_json::to_value(self.counters).unwrap_or_default();
            self.write_manifest()?;
            self.last_manifest = Instant::now();
        }
        Ok(())
    }

    fn finish(&mut self) -> std::io::Result<()> {
        self.poll_events()?;
        self.flush_files()
    }
}
