//! Live operation of a running plant: the control socket, the web dashboard and the
//! Prometheus metrics, all on non-real-time threads.
//!
//! Everything meets in [`Live`]: it owns the client end of the loop's [`link`] (requests
//! go to the loop through a bounded wait-free ring and are applied at a tick
//! boundary), reads the counters the loop publishes as atomics ([`LiveStats`]), and
//! keeps a short history of telemetry samples for the plots, fed by whoever drains
//! the telemetry ring. The socket ([`control`]), the dashboard ([`web`]) and the
//! metrics endpoint ([`metrics`]) all call [`Live::handle`] / read [`Live`]: one path.

pub mod control;
pub mod http;
pub mod metrics;
pub mod web;

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use crate::hil::rt::link::{self, Action, LinkClient, LiveParams, LiveStats, Outcome};

use crate::hil::fault::{Duration as FaultDuration, FaultError, FaultSpec, TimedFault};
use crate::hil::faultlog::{BookEntry, FaultBook, text_of};
use crate::hil::rt::plant::SpeedOverride;
use crate::units::{Quantity, parse_quantity};

/// How long a request waits for the loop to take it.
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(2);

/// Seconds of samples kept for the plots.
pub const HISTORY_SECONDS: f64 = 10.0;

/// Plot samples per second at most (the telemetry is decimated to this).
pub const HISTORY_RATE_HZ: f64 = 500.0;

/// Fastest speed `set-speed` accepts: the top of the `SpeedCommand` signal, so a live speed
/// is one a bus could also command.
pub const MAX_SPEED_KMH: f64 = 655.35;

/// The live overrides after `key = value`: `current` without `key`, then `key = value` (a
/// later change of a key replaces the earlier one).
pub fn overrides_with(
    current: &[(String, String)],
    key: &str,
    value: &str,
) -> Vec<(String, String)> {
    let mut all: Vec<(String, String)> =
        current.iter().filter(|(k, _)| k != key).cloned().collect();
    all.push((key.to_string(), value.to_string()));
    all
}

/// One telemetry sample, as the dashboard plots it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Sample {
    /// Plant tick.
    pub tick: u64,
    /// Collector displacement, m.
    pub collector_disp: f64,
    /// Brush pressures (upper, lower), N.
    pub brush_pressure: [f64; 2],
    /// Damper force the last valid command asked for, N (0 when passive).
    pub commanded_force: f64,
    /// Damper force the actuator applied, N.
    pub applied_force: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// Wake-up latency, ns.
    pub latency_ns: u64,
    /// Compute time, ns.
    pub compute_ns: u64,
}

/// Feeds the dashboard history from the record ring (one sink on the telemetry thread).
pub struct LiveSink(pub Arc<Live>);

impl crate::hil::ring::RecordSink for LiveSink {
    fn record(&mut self, r: &crate::hil::rt::record::Record) -> std::io::Result<()> {
        if let crate::hil::rt::record::Record::Tick(t) = r {
            self.0.on_sample(&Sample {
                tick: t.tick,
                collector_disp: t.outputs.collector_disp,
                brush_pressure: t.outputs.brush_pressure,
                commanded_force: t.commanded_force,
                applied_force: t.applied.damper_force,
                speed: t.applied.speed,
                latency_ns: t.latency_ns,
                compute_ns: t.compute_ns,
            });
        }
        Ok(())
    }
}

/// What the telemetry side has seen: the recent samples and the timing histograms.
pub struct History {
    samples: VecDeque<Sample>,
    capacity: usize,
    every: u64,
    /// Wake-up latency over every sample seen, ns.
    pub latency: Histogram<u64>,
    /// Compute time over every sample seen, ns.
    pub compute: Histogram<u64>,
    /// Samples seen.
    pub seen: u64,
}

impl History {
    fn new(rate_hz: f64) -> History {
        let every = (rate_hz / HISTORY_RATE_HZ).ceil().max(1.0) as u64;
        let capacity = (HISTORY_SECONDS * rate_hz / every as f64).ceil() as usize;
        let h = || Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds");
        History {
            samples: VecDeque::with_capacity(capacity),
            capacity,
            every,
            latency: h(),
            compute: h(),
            seen: 0,
        }
    }

    fn push(&mut self, s: &Sample) {
        self.seen += 1;
        self.latency.saturating_record(s.latency_ns.max(1));
        self.compute.saturating_record(s.compute_ns.max(1));
        if s.tick.is_multiple_of(self.every) {
            if self.samples.len() == self.capacity {
                self.samples.pop_front();
            }
            self.samples.push_back(*s);
        }
    }

    /// Samples with a tick after `after`, oldest first.
    pub fn since(&self, after: u64) -> Vec<Sample> {
        let start = self.samples.partition_point(|s| s.tick <= after);
        self.samples.range(start..).copied().collect()
    }
}

/// A live input, for the recording (emitted after the loop applied it).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LiveEvent {
    /// `Plant::ticks()` when applied: in effect from tick `tick + 1`.
    pub tick: u64,
    /// What happened.
    pub kind: LiveEventKind,
}

/// The kinds of [`LiveEvent`].
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "kebab-case")]
pub enum LiveEventKind {
    /// A config key changed (`key = value` as the override was written).
    Set {
        /// Dotted key.
        key: String,
        /// TOML value text.
        value: String,
    },
    /// The speed source changed.
    SpeedSource {
        /// `config`, `bus` or `constant`.
        source: String,
        /// For `constant`, the speed, m/s.
        speed: Option<f64>,
    },
    /// A mark in the recording.
    Mark {
        /// Free text.
        label: String,
    },
    /// A recording started.
    RecordStart {
        /// Its folder.
        dir: PathBuf,
    },
    /// A recording stopped.
    RecordStop,
    /// A fault started (its text form with its ticks, as [`TimedFault::parse`] reads it).
    FaultStart {
        /// Engine slot.
        slot: u8,
        /// Text form, e.g. `silence at_tick=1200 for_ticks=500`.
        fault: String,
    },
    /// A fault stopped (`slot`: `None` for all of them).
    FaultStop {
        /// Engine slot, or all.
        slot: Option<u8>,
    },
}

/// Start and stop recordings on request (implemented by the recorder).
pub trait RecorderControl: Send + Sync {
    /// Start recording at `tick` (into `dir`, or a folder of the recorder's choice); returns the folder.
    fn start(&self, dir: Option<&Path>, tick: u64) -> Result<PathBuf, String>;
    /// Stop the recording at `tick`; returns its folder.
    fn stop(&self, tick: u64) -> Result<PathBuf, String>;
}

/// Why a live parameter change was refused: the validator's own error (the layer that
/// knows the config keys defines it), which names the key and value.
pub type SetRefused = Box<dyn std::error::Error + Send + Sync>;

/// Checks live parameter changes against the configuration the run started with; the
/// layer that owns the config keys implements it, so this one sees typed values only.
pub trait ParamValidator: Send + Sync {
    /// The live parameters with `changes` (every live `(key, value)` so far, in order, a
    /// later one of a key replacing the earlier) on top of the run's configuration.
    fn validate(&self, changes: &[(String, String)]) -> Result<LiveParams, SetRefused>;
}

/// The validator a hub gets.
pub type Validator = Box<dyn ParamValidator>;

/// A request on the control socket or the dashboard (one JSON object per line).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(tag = "cmd", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Request {
    /// Tick, time, speed, source, state, active overrides.
    Status,
    /// Counters and timing percentiles.
    Stats,
    /// Switch the speed source: `config` (the run's speed or profile), `bus`, or
    /// `constant` (hold the current speed).
    SpeedSource {
        /// `config`, `bus` or `constant`.
        source: String,
    },
    /// Run at a constant speed (a quantity with its unit, e.g. `"120 km/h"`).
    SetSpeed {
        /// Speed with unit.
        speed: String,
    },
    /// Change a plant parameter: a config key and its value as `--set` takes it.
    Set {
        /// Dotted config key.
        key: String,
        /// Value (TOML; a bare word or a quantity is taken as a string).
        value: String,
    },
    /// Start a recording.
    RecordStart {
        /// Folder (optional).
        #[serde(default)]
        dir: Option<PathBuf>,
    },
    /// Stop the recording.
    RecordStop,
    /// Mark an event in the recording.
    Mark {
        /// Free text.
        label: String,
    },
    /// Start a fault at the next tick: the `--fault` text form without `at`/`at_tick`
    /// (`for`/`for_ticks` optional), e.g. `"drop message=PlantMotion for=500ms"`.
    FaultStart {
        /// The fault in the text form.
        spec: String,
    },
    /// Stop the fault with this id (its slot), or every fault with `all`.
    FaultStop {
        /// The fault's id (from `faults` or the `fault-start` reply).
        #[serde(default)]
        id: Option<u8>,
        /// Stop every fault.
        #[serde(default)]
        all: bool,
    },
    /// The faults of the run: active ones and every one known (timeline and live).
    Faults,
}

/// Checks a live fault against the running model (span, stable stiffness); the error
/// names the key and value.
pub type FaultCheck = Box<dyn Fn(&FaultSpec) -> Result<(), FaultError> + Send + Sync>;

/// Fixed facts of the run the status reports.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RunInfo {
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
    info: RunInfo,
    validator: Option<Validator>,
    overrides: Mutex<Vec<(String, String)>>,
    subscribers: Mutex<Vec<crossbeam_channel::Sender<LiveEvent>>>,
    recorder: Mutex<Option<Arc<dyn RecorderControl>>>,
    recording: Mutex<Option<PathBuf>>,
    faults: Arc<FaultBook>,
    fault_check: Option<FaultCheck>,
}

/// Why a request failed (the reply's `error`).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LiveError {
    /// Bad request: names what and why.
    #[error("{0}")]
    Invalid(String),
    /// The loop did not take the request in time.
    #[error("the loop did not answer within {0:?} (not running, or stopped)")]
    Timeout(Duration),
    /// Too many requests queued.
    #[error("the request queue to the loop is full; retry")]
    Busy,
    /// Not available in this run.
    #[error("{0}")]
    Unavailable(String),
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panicked holder leaves plain data behind: keep serving.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Live {
    /// The hub for a loop: the client end of its link and its counters.
    pub fn new(client: LinkClient, stats: Arc<LiveStats>, info: RunInfo) -> Live {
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
    pub fn info(&self) -> &RunInfo {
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

    fn emit(&self, tick: u64, kind: LiveEventKind) {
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

    /// Answer one request (the socket and the dashboard both come here).
    pub fn handle(&self, req: &Request) -> Value {
        match self.try_handle(req) {
            Ok(mut v) => {
                v["ok"] = json!(true);
                v
            }
            Err(e) => json!({"ok": false, "error": e.to_string()}),
        }
    }

    fn try_handle(&self, req: &Request) -> Result<Value, LiveError> {
        match req {
            Request::Status => Ok(self.status()),
            Request::Stats => Ok(self.statistics()),
            Request::SpeedSource { source } => {
                let o = match source.as_str() {
                    "config" => SpeedOverride::Config,
                    "bus" => SpeedOverride::Bus,
                    "constant" => SpeedOverride::Constant(self.stats.speed()),
                    other => {
                        return Err(LiveError::Invalid(format!(
                            "speed source `{other}`: expected config, bus or constant"
                        )));
                    }
                };
                self.set_speed(o)
            }
            Request::SetSpeed { speed } => {
                let v = parse_quantity(speed, Quantity::Speed)
                    .map_err(|e| LiveError::Invalid(format!("speed `{speed}`: {e}")))?;
                if !(0.0..=MAX_SPEED_KMH / 3.6).contains(&v) {
                    return Err(LiveError::Invalid(format!(
                        "speed `{speed}`: must be within 0..={MAX_SPEED_KMH} km/h"
                    )));
                }
                self.set_speed(SpeedOverride::Constant(v))
            }
            Request::Set { key, value } => self.set(key, value),
            Request::RecordStart { dir } => {
                let r = lock(&self.recorder)
                    .clone()
                    .ok_or_else(|| LiveError::Unavailable("no recorder in this run".into()))?;
                let tick = self.request(Action::Ping)?.tick();
                let dir = r.start(dir.as_deref(), tick).map_err(LiveError::Invalid)?;
                *lock(&self.recording) = Some(dir.clone());
                self.emit(tick, LiveEventKind::RecordStart { dir: dir.clone() });
                Ok(json!({"tick": tick, "dir": dir}))
            }
            Request::RecordStop => {
                let r = lock(&self.recorder)
                    .clone()
                    .ok_or_else(|| LiveError::Unavailable("no recorder in this run".into()))?;
                let tick = self.request(Action::Ping)?.tick();
                self.emit(tick, LiveEventKind::RecordStop);
                let dir = r.stop(tick).map_err(LiveError::Invalid)?;
                *lock(&self.recording) = None;
                Ok(json!({"tick": tick, "dir": dir}))
            }
            Request::Mark { label } => {
                if label.len() > 1000 {
                    return Err(LiveError::Invalid(
                        "mark label longer than 1000 bytes".into(),
                    ));
                }
                let tick = self.request(Action::Ping)?.tick();
                self.emit(
                    tick,
                    LiveEventKind::Mark {
                        label: label.clone(),
                    },
                );
                Ok(json!({"tick": tick}))
            }
            Request::FaultStart { spec } => self.fault_start(spec),
            Request::FaultStop { id, all } => self.fault_stop(*id, *all),
            Request::Faults => Ok(self.faults_reply()),
        }
    }

    fn fault_start(&self, text: &str) -> Result<Value, LiveError> {
        let check = self.fault_check.as_ref().ok_or_else(|| {
            LiveError::Unavailable("live faults need the run's model (not in this run)".into())
        })?;
        let bad = |e: String| LiveError::Invalid(format!("fault `{text}`: {e}"));
        let t = TimedFault::parse(text).map_err(|e| bad(e.to_string()))?;
        if !matches!(t.start, crate::hil::fault::Start::Tick(0)) {
            return Err(bad(
                "a live fault starts at the next tick: leave out `at`/`at_tick`".into(),
            ));
        }
        check(&t.spec).map_err(|e| bad(e.to_string()))?;
        let duration_ticks = t.duration.map(|d| match d {
            FaultDuration::Ticks(n) => n,
            FaultDuration::Time(s) => ((s * self.info.rate_hz).round() as u64).max(1),
        });
        let (tick, slot) = match self.request(Action::FaultStart {
            spec: t.spec,
            duration_ticks,
        })? {
            Outcome::FaultStarted { tick, slot } => (tick, slot.map_err(|e| bad(e.into()))?),
            other => {
                return Err(bad(format!(
                    "unexpected answer from the loop at tick {}",
                    other.tick()
                )));
            }
        };
        let end = duration_ticks.map(|d| tick + d);
        let fault = text_of(t.spec, tick, end);
        self.faults.add(BookEntry {
            slot,
            start: tick,
            end,
            text: fault.clone(),
            live: true,
        });
        self.emit(
            tick,
            LiveEventKind::FaultStart {
                slot,
                fault: fault.clone(),
            },
        );
        Ok(json!({"tick": tick, "id": slot, "fault": fault}))
    }

    fn fault_stop(&self, id: Option<u8>, all: bool) -> Result<Value, LiveError> {
        let slot = match (id, all) {
            (Some(s), false) => Some(s),
            (None, true) => None,
            _ => {
                return Err(LiveError::Invalid(
                    "fault-stop: give either `id` (a fault's id) or `all`".into(),
                ));
            }
        };
        if slot.is_some_and(|s| s as usize >= crate::hil::fault::MAX_FAULTS) {
            return Err(LiveError::Invalid(format!(
                "fault id {}: ids are 0..{}",
                slot.unwrap_or_default(),
                crate::hil::fault::MAX_FAULTS
            )));
        }
        let (tick, stopped) = match self.request(Action::FaultStop(slot))? {
            Outcome::FaultStopped { tick, stopped } => (tick, stopped),
            other => (other.tick(), false),
        };
        if !stopped {
            return Err(LiveError::Invalid(format!(
                "fault id {}: no such fault active or scheduled",
                slot.unwrap_or_default()
            )));
        }
        let ended: Vec<String> = match slot {
            Some(s) => self
                .faults
                .stop(s, tick)
                .into_iter()
                .map(|e| e.text)
                .collect(),
            None => (0..crate::hil::fault::MAX_FAULTS as u8)
                .filter_map(|s| self.faults.stop(s, tick))
                .map(|e| e.text)
                .collect(),
        };
        self.emit(tick, LiveEventKind::FaultStop { slot });
        Ok(json!({"tick": tick, "stopped": ended}))
    }

    /// Active faults (by the loop's last published mask) as `{id, spec, start_tick, end_tick, live}`.
    pub fn active_faults(&self) -> Vec<Value> {
        let r = Ordering::Relaxed;
        let mask = self.stats.fault_slots.load(r) as u32;
        let tick = self.stats.ticks.load(r);
        self.faults
            .active(mask, tick)
            .into_iter()
            .map(|e| fault_json(&e))
            .collect()
    }

    /// `PlantStatus`'s fault bits of the last tick.
    pub fn fault_bits(&self) -> Value {
        let b = self.stats.fault_bits.load(Ordering::Relaxed);
        json!({
            "frames": b & 1 != 0,
            "signal": b & 2 != 0,
            "actuator": b & 4 != 0,
            "rail": b & 8 != 0,
        })
    }

    fn faults_reply(&self) -> Value {
        let all: Vec<Value> = self.faults.entries().iter().map(fault_json).collect();
        json!({
            "active": self.active_faults(),
            "fault_bits": self.fault_bits(),
            "all": all,
        })
    }
}

fn fault_json(e: &BookEntry) -> Value {
    json!({
        "id": e.slot,
        "spec": e.text,
        "start_tick": e.start,
        "end_tick": e.end,
        "live": e.live,
    })
}

impl Live {
    fn set_speed(&self, o: SpeedOverride) -> Result<Value, LiveError> {
        let tick = self.request(Action::Speed(o))?.tick();
        let (source, speed) = match o {
            SpeedOverride::Config => ("config", None),
            SpeedOverride::Bus => ("bus", None),
            SpeedOverride::Constant(v) => ("constant", Some(v)),
        };
        self.emit(
            tick,
            LiveEventKind::SpeedSource {
                source: source.into(),
                speed,
            },
        );
        Ok(json!({"tick": tick, "source": source, "speed_m_per_s": speed}))
    }

    fn set(&self, key: &str, value: &str) -> Result<Value, LiveError> {
        let v = self
            .validator
            .as_ref()
            .ok_or_else(|| LiveError::Unavailable("parameter changes need the config".into()))?;
        let all = overrides_with(&lock(&self.overrides), key, value);
        let params = v
            .validate(&all)
            .map_err(|e| LiveError::Invalid(e.to_string()))?;
        let tick = self.request(Action::Params(Box::new(params)))?.tick();
        *lock(&self.overrides) = all;
        self.emit(
            tick,
            LiveEventKind::Set {
                key: key.into(),
                value: value.into(),
            },
        );
        Ok(json!({"tick": tick, "key": key, "value": value}))
    }

    /// The `status` reply.
    pub fn status(&self) -> Value {
        let s = &*self.stats;
        let r = Ordering::Relaxed;
        let tick = s.ticks.load(r);
        let source = match s.speed_source.load(r) {
            0 => "config",
            1 => "bus",
            _ => "constant",
        };
        let overrides: Vec<String> = lock(&self.overrides)
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        json!({
            "running": s.running.load(r) == 1,
            "tick": tick,
            "time_s": tick as f64 / self.info.rate_hz,
            "rate_hz": self.info.rate_hz,
            "bus": self.info.bus,
            "config": self.info.config,
            "speed_m_per_s": s.speed(),
            "speed_km_per_h": s.speed() * 3.6,
            "speed_source": source,
            "state": if s.overrun_fault.load(r) == 1 { "fault" } else { "running" },
            "command_stale": s.command_stale.load(r) == 1,
            "overruns": s.overruns.load(r),
            "overrides": overrides,
            "recording": *lock(&self.recording),
            "faults": self.active_faults(),
            "fault_bits": self.fault_bits(),
        })
    }

    /// The `stats` reply.
    pub fn statistics(&self) -> Value {
        let s = &*self.stats;
        let r = Ordering::Relaxed;
        let per = |names: &[&str], v: &[std::sync::atomic::AtomicU64]| -> Value {
            names
                .iter()
                .zip(v)
                .map(|(n, a)| (n.to_string(), json!(a.load(r))))
                .collect::<serde_json::Map<_, _>>()
                .into()
        };
        let h = self.history();
        let pct = |h: &Histogram<u64>| {
            let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
            json!({"p50_us": us(0.5), "p99_us": us(0.99), "p999_us": us(0.999), "max_us": h.max() as f64 / 1e3, "count": h.len()})
        };
        let mut v = json!({
            "tick": s.ticks.load(r),
            "overruns": s.overruns.load(r),
            "skipped_ticks": s.skipped_ticks.load(r),
            "frames_sent": per(&link::TX_MESSAGES, &s.tx),
            "frames_dropped": per(&link::TX_MESSAGES, &s.tx_dropped),
            "frames_received": per(&link::RX_KINDS, &s.rx),
            "fault_frames_dropped": s.fault_tx_dropped.load(r),
            "fault_frames_discarded": s.fault_rx_dropped.load(r),
            "fault_starts": s.fault_starts.load(r),
            "latency": pct(&h.latency),
            "compute": pct(&h.compute),
            "telemetry_samples": h.seen,
        });
        if let Some(m) = v.as_object_mut() {
            m.extend(metrics::stats_counters(&s.counters(), self.info.rate_hz));
        }
        v
    }
}
