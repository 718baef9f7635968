//! The recorder: a [`RecordSink`] writing one recording folder.

use std::path::{Path, PathBuf};
use std::time::Instant;

use tracing::warn;

use super::folder::{Copies, Created, copy_sources, first_entry, io_err, tidy};
use super::lines::{self, CsvLines, Lines};
use super::manifest::{
    self, ConfigInfo, FileEntry, Manifest, Program, RecordCounts, TimingInfo, WriteFailure,
};
use super::table::{FRAME_COLUMNS, FrameRow, TICK_COLUMNS, TickRow};
use super::{
    EventSource, FLUSH_BYTES, FLUSH_INTERVAL, MANIFEST_INTERVAL, RecordError, RecordingHeader,
    candump, files, mdf,
};
use crate::hil::ring::RecordSink;
use crate::hil::rt::plant::Counters;
use crate::hil::rt::record::{Direction, Dropped, Record};

/// Bytes kept free in [`files::RESERVE`] while recording: the final manifest is a few KB.
const RESERVE_BYTES: usize = 64 * 1024;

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
    /// Files written whole at creation (config, scenario, inputs): name, size, SHA-256.
    copies: Vec<(String, u64, String)>,
    /// The last tick record taken (written or not).
    last_tick: u64,
    failure: Option<WriteFailure>,
    /// What this recording created, for [`Recorder::abandon`].
    created: Created,
}

/// The resolved config with a speed profile's points replaced by their count and hash:
/// a long profile would otherwise be copied into every manifest update.
fn compact_resolved(mut v: serde_json::Value) -> serde_json::Value {
    if let Some(p) = v.pointer_mut("/hil/plant/speed/Profile")
        && let Some(points) = p.get("points").and_then(|x| x.as_array())
    {
        let json = serde_json::to_vec(points).unwrap_or_default();
        *p = serde_json::json!({
            "points": points.len(),
            "points_sha256": manifest::sha256_hex(&json),
        });
    }
    v
}

impl Recorder {
    /// Poll `source` for events (each poll of the ring, until it returns `None`) and
    /// write them to `events.csv`.
    pub fn add_event_source(&mut self, source: EventSource) -> Result<(), RecordError> {
        if self.events.is_none() {
            let t = CsvLines::create(&self.dir, files::EVENTS, "tick,kind,value")?;
            self.created.files.push(self.dir.join(files::EVENTS));
            self.events = Some((t, Vec::new()));
            let at = self
                .manifest
                .files
                .iter()
                .position(|f| f.name == files::FRAMES)
                .unwrap_or(self.manifest.files.len());
            self.manifest
                .files
                .insert(at, FileEntry::named(files::EVENTS));
        }
        if let Some((_, sources)) = self.events.as_mut() {
            sources.push(source);
        }
        Ok(())
    }

    fn poll_events(&mut self) {
        let mut failed = None;
        if let Some((t, sources)) = self.events.as_mut() {
            for s in sources.iter_mut() {
                while let Some(e) = s() {
                    if failed.is_none()
                        && let Err(e) = t.row(&e)
                    {
                        failed = Some(e);
                    }
                }
            }
        }
        if let Some(e) = failed {
            self.fail(files::EVENTS, e);
        }
    }

    /// As [`Recorder::create`], but only into a new or empty folder: a `run --record` or
    /// `ctl record-start` never overwrites evidence, and a folder holding anything else
    /// would give a recording that `replay` refuses (`not part of the recording`).
    pub fn create_new(dir: &Path, info: RecordingHeader) -> Result<Recorder, RecordError> {
        let manifest = dir.join(files::MANIFEST);
        let problem = match std::fs::symlink_metadata(&manifest) {
            Ok(m) if m.is_file() => Some(
                "holds a recording already (manifest.json); choose another folder or remove it"
                    .to_string(),
            ),
            Ok(m) => Some(format!("manifest.json is {}; refused", lines::kind(&m))),
            Err(_) => first_entry(dir)?.map(|(name, m)| {
                format!(
                    "is not empty: it holds `{name}` ({}); a recording goes into a new or empty \
                     folder, so that every file in it is the recording's (choose another folder \
                     or remove it)",
                    lines::kind(&m)
                )
            }),
        };
        if let Some(problem) = problem {
            return Err(RecordError {
                path: dir.to_path_buf(),
                cause: std::io::Error::new(std::io::ErrorKind::AlreadyExists, problem),
            });
        }
        Recorder::open(dir, info)
    }

    /// Create (or reuse) `dir` and open every file; writes `manifest.json` (running)
    /// and the copies of the config, the scenario and their input files. A recording
    /// already in `dir` is replaced (its regular files removed; anything else under a
    /// recording's file names is refused).
    pub fn create(dir: &Path, info: RecordingHeader) -> Result<Recorder, RecordError> {
        if dir.is_dir() {
            tidy(dir)?;
        }
        Recorder::open(dir, info)
    }

    /// Make the folder and every file; on an error remove what this attempt made.
    fn open(dir: &Path, info: RecordingHeader) -> Result<Recorder, RecordError> {
        let mut created = Created::make_dirs(dir)?;
        match Recorder::open_in(dir, info, &mut created) {
            Ok(mut r) => {
                r.created = created;
                Ok(r)
            }
            Err(e) => {
                created.remove();
                Err(e)
            }
        }
    }

    /// Stop this recording and remove everything it created (a refused `record-start`):
    /// the folder is as it was before, so a retry starts clean.
    pub fn abandon(mut self) {
        let created = std::mem::take(&mut self.created);
        // The files close first.
        drop(self);
        created.remove();
    }

    fn open_in(
        dir: &Path,
        info: RecordingHeader,
        created: &mut Created,
    ) -> Result<Recorder, RecordError> {
        // First, so a disk too full for it fails here, before the run.
        let reserve = dir.join(files::RESERVE);
        lines::write_new(&reserve, &[0u8; RESERVE_BYTES])?;
        created.files.push(reserve);
        let Copies {
            copies,
            config_sha,
            config_inputs,
            scenario,
        } = copy_sources(dir, &info, created)?;
        let resolved = compact_resolved(info.config.resolved.clone());
        let resolved_json = serde_json::to_vec(&resolved).unwrap_or_default();
        let mut names: Vec<String> = copies.iter().map(|c| c.0.clone()).collect();
        names.extend([files::FRAMES, files::TICKS, files::BUS_LOG, files::MF4].map(str::to_string));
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
                file_sha256: config_sha,
                resolved,
                resolved_sha256: manifest::sha256_hex(&resolved_json),
                inputs: config_inputs,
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
            complete: false,
            incomplete_reason: None,
            write_failure: None,
            files: names.iter().map(|n| FileEntry::named(n)).collect(),
            faults: Vec::new(),
        };
        let bus_log = Lines::create(dir, files::BUS_LOG)?;
        created.files.push(dir.join(files::BUS_LOG));
        let frames = CsvLines::create(dir, files::FRAMES, &FRAME_COLUMNS.join(","))?;
        created.files.push(dir.join(files::FRAMES));
        let ticks = CsvLines::create(dir, files::TICKS, &TICK_COLUMNS.join(","))?;
        created.files.push(dir.join(files::TICKS));
        let mut r = Recorder {
            dir: dir.to_path_buf(),
            bus_log,
            frames,
            ticks,
            manifest,
            line: String::with_capacity(128),
            period_s: info.period_ns as f64 * 1e-9,
            origin_ns: info.clock_origin_ns,
            start_unix_ns: info.start_unix_ns,
            last_flush: Instant::now(),
            last_manifest: Instant::now(),
            counters: Counters::default(),
            events: None,
            copies,
            last_tick: 0,
            failure: None,
            created: Created::default(),
        };
        // Headers now, so even an empty recording has readable tables.
        r.flush_files();
        if let Some(f) = &r.failure {
            return Err(RecordError {
                path: dir.join(&f.file),
                cause: std::io::Error::other(f.error.clone()),
            });
        }
        r.write_manifest()
            .map_err(io_err(&dir.join(files::MANIFEST)))?;
        created.files.push(dir.join(files::MANIFEST));
        Ok(r)
    }

    /// The recording folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The first write that failed (the recording then ends at the last whole row before it).
    pub fn write_failure(&self) -> Option<&WriteFailure> {
        self.failure.as_ref()
    }

    /// Put the run's fault timeline (text form with ticks, slot order) in the manifest,
    /// so a replay applies it; call before the loop starts.
    pub fn set_faults(&mut self, faults: Vec<String>) -> Result<(), RecordError> {
        self.manifest.faults = faults;
        self.write_manifest()
            .map_err(io_err(&self.dir.join(files::MANIFEST)))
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

    /// The first failed write: said once, and from then on nothing more is written
    /// (the files stay consistent with each other, each ending at a whole row).
    fn fail(&mut self, file: &str, e: std::io::Error) {
        if self.failure.is_none() {
            warn!(
                file = %self.dir.join(file).display(),
                tick = self.last_tick,
                error = %e,
                "recording: a write failed; the recording ends at the last whole row before tick {}, marked incomplete (the run goes on)",
                self.last_tick
            );
            self.failure = Some(WriteFailure {
                file: file.to_string(),
                tick: self.last_tick,
                error: e.to_string(),
            });
        }
        self.discard();
    }

    fn discard(&mut self) {
        self.bus_log.discard();
        self.frames.lines.discard();
        self.ticks.lines.discard();
        if let Some((t, _)) = self.events.as_mut() {
            t.lines.discard();
        }
    }

    fn flush_files(&mut self) {
        self.last_flush = Instant::now();
        if self.failure.is_some() {
            return self.discard();
        }
        // Frames first: every tick in ticks.csv has its frames on disk.
        let mut all: Vec<&mut Lines> = vec![
            &mut self.bus_log,
            &mut self.frames.lines,
            &mut self.ticks.lines,
        ];
        if let Some((t, _)) = self.events.as_mut() {
            all.push(&mut t.lines);
        }
        let mut failed = None;
        for l in all {
            if let Err(e) = l.flush() {
                failed = Some((l.name, e));
                break;
            }
        }
        if let Some((name, e)) = failed {
            self.fail(name, e);
        }
    }

    /// [`Recorder::close`] while the run goes on (a live `record-stop`): the counters of
    /// the last tick recorded, no loop timing, no ring drops (the run reports those).
    pub fn close_now(self, exit_reason: &str) -> Result<Manifest, RecordError> {
        let (counters, ticks) = (self.counters, self.last_tick);
        self.close(exit_reason, None, &counters, Dropped::default(), ticks)
    }

    /// Flush, write `ticks.mf4`, then the final manifest: exit reason, timing, counters,
    /// dropped records, whether the evidence is complete (and why not), and the size and
    /// SHA-256 of every file. `counters` are the plant's at the end. A failed write
    /// during the run is not an error here: the manifest carries it
    /// ([`Manifest::write_failure`]); an error is returned only when the manifest itself
    /// cannot be written.
    pub fn close(
        mut self,
        exit_reason: &str,
        timing: Option<&crate::hil::rt::Timing>,
        counters: &Counters,
        dropped: Dropped,
        ticks: u64,
    ) -> Result<Manifest, RecordError> {
        let dir = self.dir.clone();
        self.poll_events();
        self.flush_files();
        if self.failure.is_none() {
            let mut synced = Ok(());
            for l in [&self.bus_log, &self.frames.lines, &self.ticks.lines] {
                if let Err(e) = l.sync() {
                    synced = Err((l.name, e));
                    break;
                }
            }
            if let Err((name, e)) = synced {
                self.fail(name, e);
            }
        }
        let mf4 = mdf::write_from_table(&dir.join(files::TICKS), &dir.join(files::MF4));
        // The space kept for this manifest.
        let _ = std::fs::remove_file(dir.join(files::RESERVE));
        let mut entries = Vec::new();
        for f in &self.manifest.files {
            let name = f.name.as_str();
            let (size, sha) = if let Some(c) = self.copies.iter().find(|c| c.0 == name) {
                (c.1, c.2.clone())
            } else if name == files::BUS_LOG {
                self.bus_log.digest()
            } else if name == files::FRAMES {
                self.frames.lines.digest()
            } else if name == files::TICKS {
                self.ticks.lines.digest()
            } else if name == files::EVENTS
                && let Some((t, _)) = &self.events
            {
                t.lines.digest()
            } else if name == files::MF4 {
                match &mf4 {
                    Ok(()) => match lines::hash_file(&dir.join(files::MF4)) {
                        Ok(h) => h,
                        Err(e) => {
                            warn!(file = %dir.join(files::MF4).display(), error = %e, "recording: cannot hash the MDF 4 file; left out of the manifest");
                            continue;
                        }
                    },
                    Err(e) => {
                        warn!(file = %dir.join(files::MF4).display(), error = %e, "recording: ticks.mf4 not written (ticks.csv holds the same data)");
                        continue;
                    }
                }
            } else {
                continue;
            };
            entries.push(FileEntry {
                name: name.to_string(),
                size: Some(size),
                sha256: Some(sha),
            });
        }
        let m = &mut self.manifest;
        m.files = entries;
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
        m.records.ticks_written = self.ticks.lines.rows;
        m.records.frames_written = self.frames.lines.rows;
        m.records.bus_log_lines = self.bus_log.rows;
        m.records.events_written = self.events.as_ref().map_or(0, |(t, _)| t.lines.rows);
        m.records.complete = dropped.total() == 0 && self.failure.is_none();
        m.complete = m.records.complete;
        m.write_failure = self.failure.clone();
        m.incomplete_reason = match &self.failure {
            Some(f) => Some(format!(
                "{f}; the files end at the last whole row before it ({} tick rows)",
                m.records.ticks_written
            )),
            None if dropped.total() > 0 => Some(format!(
                "the loop dropped {} tick and {} frame records (the writer fell behind)",
                dropped.ticks, dropped.frames
            )),
            None => None,
        };
        self.write_manifest()
            .map_err(io_err(&dir.join(files::MANIFEST)))?;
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

/// Never an error: a failed write is kept ([`Recorder::write_failure`]) and reported
/// once, and records are still taken, so the drain and the loop run on.
impl RecordSink for Recorder {
    fn record(&mut self, r: &Record) -> std::io::Result<()> {
        if let Record::Tick(t) = r {
            self.last_tick = t.tick;
            self.counters = t.counters;
        }
        if self.failure.is_some() {
            return Ok(());
        }
        let row = match r {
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
                    self.bus_log.pending_rows += 1;
                }
                self.frames
                    .row(&FrameRow::of(f, self.manifest.can_fd, self.origin_ns))
                    .map_err(|e| (files::FRAMES, e))
            }
            Record::Tick(t) => self
                .ticks
                .row(&TickRow::of(t, self.period_s, self.origin_ns))
                .map_err(|e| (files::TICKS, e)),
        };
        if let Err((name, e)) = row {
            self.fail(name, e);
            return Ok(());
        }
        if self.ticks.lines.buf.len() > FLUSH_BYTES
            || self.frames.lines.buf.len() > FLUSH_BYTES
            || self.bus_log.buf.len() > FLUSH_BYTES
        {
            self.flush_files();
        }
        Ok(())
    }

    fn idle(&mut self) -> std::io::Result<()> {
        self.poll_events();
        if self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush_files();
        }
        if self.failure.is_none() && self.last_manifest.elapsed() >= MANIFEST_INTERVAL {
            self.manifest.counters = serde_json::to_value(self.counters).unwrap_or_default();
            self.manifest.ticks = self.last_tick;
            self.manifest.records.ticks_written = self.ticks.lines.rows;
            self.manifest.records.frames_written = self.frames.lines.rows;
            if let Err(e) = self.write_manifest() {
                self.fail(files::MANIFEST, e);
            }
            self.last_manifest = Instant::now();
        }
        Ok(())
    }

    fn finish(&mut self) -> std::io::Result<()> {
        self.poll_events();
        self.flush_files();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::InputFile;
    use super::*;

    #[test]
    fn a_speed_profile_is_kept_as_its_count_and_hash() {
        let v = serde_json::json!({"hil": {"plant": {"speed": {"Profile": {"points": [[0.0, 1.0], [1.0, 2.0]]}}}}});
        let c = compact_resolved(v);
        assert_eq!(c["hil"]["plant"]["speed"]["Profile"]["points"], 2);
        assert!(c["hil"]["plant"]["speed"]["Profile"]["points_sha256"].is_string());
    }

    fn header(inputs: Vec<InputFile>, scenario_inputs: Vec<InputFile>) -> RecordingHeader {
        RecordingHeader {
            command: "run".into(),
            interface: "inprocess".into(),
            can_fd: false,
            rate_hz: 1000.0,
            period_ns: 1_000_000,
            clock_origin_ns: 0,
            start_unix_ns: 0,
            config: super::super::ConfigSource {
                text: "x = 1\n".into(),
                inputs,
                ..Default::default()
            },
            scenario: Some(super::super::ScenarioSource {
                text: "y = 2\n".into(),
                inputs: scenario_inputs,
                ..Default::default()
            }),
            ring_capacity: 16,
        }
    }

    /// A start that fails midway (here: two inputs copied under one name, after the
    /// reserve, config.toml, the first input and scenario.toml were written) removes
    /// exactly what it created, the folders it made included; a retry then works.
    #[test]
    fn a_start_that_fails_midway_removes_what_it_created_and_nothing_else() {
        let tmp = tempfile::tempdir().unwrap();
        let input = |key: &str| InputFile {
            key: key.into(),
            source: PathBuf::from("p.csv"),
            bytes: b"time_s,speed_m_per_s\n0,1\n".to_vec(),
        };
        let dir = tmp.path().join("new/rec");
        let e = Recorder::create_new(&dir, header(vec![input("a")], vec![input("a")]))
            .err()
            .expect("the second copy is refused");
        assert!(e.to_string().contains("input.a.csv"), "{e}");
        assert!(!tmp.path().join("new").exists(), "a made folder stayed");

        // In a folder that was there with something in it (`create`: a test's folder),
        // what was there stays.
        let dir = tmp.path().join("kept");
        std::fs::create_dir(&dir).unwrap();
        std::fs::write(dir.join("summary.json"), "{}").unwrap();
        let e = Recorder::create(&dir, header(vec![input("a")], vec![input("a")]));
        assert!(e.is_err());
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["summary.json"]);
        let r = Recorder::create(&dir, header(vec![input("a")], vec![input("b")])).unwrap();
        assert!(dir.join("input.b.csv").exists());
        r.abandon();
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["summary.json"], "abandon removes what it made");
    }
}
