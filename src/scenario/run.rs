//! Running a scenario: the plant on a bus in real time (or lock-step), the optional
//! built-in reference controller as the device under test, per-tick samples out of
//! the loop through the telemetry channel, then the verdict.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::Scenario;
use super::judge::{TickSample, Verdict, judge};
use super::lockstep::LockStepBus;
use crate::can::{Bus, BusError, Frame, Ids, InProcessBus};
use crate::controller::SkyhookController;
use crate::hil::daemon::open_bus_on;
use crate::hil::faultlog::{FaultBook, FaultLogSink};
use crate::hil::plant::{Counters, Plant};
use crate::hil::recording::{self, ConfigSource, Manifest, RecordError, Recorder, ScenarioSource};
use crate::hil::ring::{self, Record, RecordSink, TickRecord};
use crate::hil::rt::{
    self, Clock, LoopError, LoopParams, MonotonicClock, SimClock, TickHook, Timing,
};
use crate::units::{Quantity as Kind, parse_quantity};

/// The device under test that `test` starts itself, if any.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Controller {
    /// Whatever is on the bus (nothing, with `inprocess`: the plant runs passive).
    External,
    /// The built-in skyhook reference controller, gain N·s/m.
    Reference {
        /// Skyhook coefficient, N·s/m.
        gain: f64,
    },
}

/// Skyhook gain of `--controller reference` without `:GAIN`, N·s/m (the demo's).
pub const DEFAULT_REFERENCE_GAIN: f64 = 2000.0;

impl Controller {
    /// `reference`, `reference:3000` (N·s/m) or `reference:3 kN*s/m`; `none`/`external`.
    pub fn parse(s: &str) -> Result<Controller, String> {
        match s.split_once(':') {
            None if s == "reference" => Ok(Controller::Reference {
                gain: DEFAULT_REFERENCE_GAIN,
            }),
            None if s == "none" || s == "external" => Ok(Controller::External),
            Some(("reference", g)) => {
                let g = g.trim();
                let gain = match g.parse::<f64>() {
                    Ok(x) => x,
                    Err(_) => parse_quantity(g, Kind::DampingCoefficient)
                        .map_err(|e| format!("--controller reference:{g}: {e}"))?,
                };
                if !(gain.is_finite() && gain >= 0.0) {
                    return Err(format!(
                        "--controller reference:{g}: the gain must be a non-negative N*s/m"
                    ));
                }
                Ok(Controller::Reference { gain })
            }
            _ => Err(format!(
                "--controller {s}: expected `reference`, `reference:GAIN` (N*s/m) or `none`"
            )),
        }
    }

    /// For reports.
    pub fn describe(&self) -> String {
        match self {
            Controller::External => "external (whatever is on the bus)".into(),
            Controller::Reference { gain } => {
                format!("built-in reference skyhook, {gain} N*s/m")
            }
        }
    }
}

/// How `test` runs scenarios.
#[derive(Clone, Debug)]
pub struct TestOptions {
    /// `vcan0`, `can0`, … or `inprocess`; `None`: the plant config's `hil.interface`.
    pub interface: Option<String>,
    /// Device under test.
    pub controller: Controller,
    /// Lock-step on a simulated clock instead of real time.
    pub lockstep: bool,
    /// Lock-step: how long a tick waits for its command before counting a miss.
    pub lockstep_timeout: Duration,
    /// Record the run (every frame, every tick, manifest) into this folder.
    pub record_dir: Option<PathBuf>,
    /// Serve live operation (control socket, dashboard, metrics) while the scenario runs.
    pub live: Option<LiveServe>,
}

/// Where `test` serves live operation (each off when `None`), as `run` does.
#[derive(Clone, Debug, Default)]
pub struct LiveServe {
    /// Control socket path.
    pub control_socket: Option<PathBuf>,
    /// Dashboard address.
    pub http: Option<std::net::SocketAddr>,
    /// Prometheus metrics address.
    pub metrics: Option<std::net::SocketAddr>,
    /// Serve non-loopback addresses (`hil.http_allow_remote`).
    pub allow_remote: bool,
}

impl Default for TestOptions {
    fn default() -> TestOptions {
        TestOptions {
            interface: None,
            controller: Controller::External,
            lockstep: false,
            lockstep_timeout: Duration::from_millis(200),
            record_dir: None,
            live: None,
        }
    }
}

/// A live progress report, a few times per second from the telemetry thread.
#[derive(Clone, Debug)]
pub struct Progress {
    /// Scenario name.
    pub scenario: String,
    /// Plant time, s.
    pub time_s: f64,
    /// Scenario duration, s.
    pub duration_s: f64,
    /// Current speed, m/s.
    pub speed_m_per_s: f64,
    /// Largest |collector displacement| so far, m.
    pub max_disp_m: f64,
    /// The plant runs passive on stale commands now.
    pub stale: bool,
    /// Wall time since the start, s.
    pub wall_s: f64,
}

/// A progress callback (called from the consumer thread).
pub type ProgressFn<'a> = Box<dyn FnMut(&Progress) + Send + 'a>;

/// How a run went, beyond the samples.
#[derive(Clone, Debug, Serialize)]
pub struct RunInfo {
    /// Scenario name.
    pub scenario: String,
    /// Bus it ran on.
    pub interface: String,
    /// Device under test.
    pub controller: String,
    /// Lock-step mode.
    pub lockstep: bool,
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// Ticks run.
    pub ticks: u64,
    /// Plant time, s.
    pub sim_seconds: f64,
    /// Wall time, s.
    pub wall_seconds: f64,
    /// Plant time per wall time.
    pub realtime_factor: f64,
    /// Lock-step ticks whose command did not come within the timeout.
    pub lockstep_misses: u64,
    /// Lock-step ticks released by their matching command.
    pub lockstep_matched: u64,
    /// Per-tick samples lost (telemetry channel full); 0 unless something is badly wrong.
    pub samples_dropped: u64,
    /// Loop timing summary.
    pub timing: String,
    /// Final plant counters.
    pub counters: Counters,
    /// Frames the bus would not take.
    pub tx_dropped: u64,
    /// The recording folder (every frame, tick and the manifest), when recorded.
    pub recording: Option<PathBuf>,
}

/// Samples, run facts and verdict of one scenario run.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    /// One per tick.
    pub samples: Vec<TickSample>,
    /// Run facts.
    pub info: RunInfo,
    /// The verdict.
    pub verdict: Verdict,
    /// Lock-step only: every frame the plant read, with the 0-based tick it was read before.
    pub rx_log: Vec<(u64, Frame)>,
    /// The recording's final manifest, when the run was recorded.
    pub manifest: Option<Manifest>,
}

/// Why a run could not happen (a failed criterion is not an error).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The loop stopped on a bus error.
    #[error(transparent)]
    Loop(#[from] LoopError),
    /// The recording could not be created or written.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A file the recording copies could not be read.
    #[error("reading {}: {cause}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Cause (not a `source`: printed once, here).
        cause: std::io::Error,
    },
    /// The bus would not open, or a live endpoint could not be served.
    #[error(transparent)]
    Live(#[from] crate::hil::daemon::DaemonError),
    /// A thread panicked.
    #[error("the {0} thread panicked")]
    Panicked(&'static str),
    /// The scenario's fault timeline does not fit the plant.
    #[error("fault timeline")]
    Fault(#[from] crate::hil::fault::FaultError),
    /// The window model could not be built (`[rail_model]`).
    #[error("[rail_model]")]
    Rail(#[from] crate::model::rail::RailError),
}

/// The judge's sample of one tick record from the loop.
pub fn sample_of(r: &TickRecord, rate_hz: f64) -> TickSample {
    TickSample {
        tick: r.tick,
        // As the recording's ticks.csv has it (plant time = ticks × period), so a re-read
        // recording gives these samples bit for bit.
        time_s: r.tick as f64 * (rt::period_ns(rate_hz) as f64 * 1e-9),
        speed_m_per_s: r.applied.speed,
        collector_disp_m: r.outputs.collector_disp,
        brush_upper_n: r.outputs.brush_pressure[0],
        brush_lower_n: r.outputs.brush_pressure[1],
        commanded_force_n: r.commanded_force,
        applied_force_n: r.applied.damper_force,
        command_stale: r.command_stale,
        rejected_commands: r.counters.rejected_commands(),
        watchdog_fallbacks: r.counters.watchdog_fallbacks,
        overruns: r.overruns,
        latency_ns: r.latency_ns,
        compute_ns: r.compute_ns,
    }
}

/// Records in the ring between the loop and the judge's consumer.
const RING_CAPACITY: usize = 1 << 16;
/// Lock-step: ticks the loop may run ahead of the consumer before it waits (a slot of the
/// ring per frame and per tick, about 6 per tick, so this keeps the ring under half full).
const LOCKSTEP_AHEAD: u64 = 4096;

/// Lock-step back-pressure: on simulated time the loop may wait for the consumer, so no
/// record is dropped however slowly the consumer thread is scheduled.
struct Backpressure<'a> {
    consumed: &'a AtomicU64,
}

impl TickHook for Backpressure<'_> {
    fn after_tick(&mut self, tick: u64, _: &Timing) {
        while tick.saturating_sub(self.consumed.load(Ordering::Acquire)) > LOCKSTEP_AHEAD {
            std::thread::sleep(Duration::from_micros(100));
        }
    }
}

/// The judge's side of the ring: one sample per tick record, the progress reports, and
/// the last tick consumed (lock-step back-pressure).
struct SampleSink<'a> {
    rate: f64,
    ticks: u64,
    name: String,
    duration: f64,
    started: Instant,
    out: Vec<TickSample>,
    max_disp: f64,
    last_report: Instant,
    progress: Option<ProgressFn<'a>>,
    consumed: &'a AtomicU64,
}

impl RecordSink for SampleSink<'_> {
    fn record(&mut self, r: &Record) -> std::io::Result<()> {
        let Record::Tick(r) = r else {
            return Ok(());
        };
        self.consumed.store(r.tick, Ordering::Release);
        let smp = sample_of(r, self.rate);
        self.max_disp = self.max_disp.max(smp.collector_disp_m.abs());
        self.out.push(smp);
        if let Some(p) = self.progress.as_mut()
            && (self.last_report.elapsed() >= Duration::from_millis(250) || smp.tick == self.ticks)
        {
            self.last_report = Instant::now();
            p(&Progress {
                scenario: self.name.clone(),
                time_s: smp.time_s,
                duration_s: self.duration,
                speed_m_per_s: smp.speed_m_per_s,
                max_disp_m: self.max_disp,
                stale: smp.command_stale,
                wall_s: self.started.elapsed().as_secs_f64(),
            });
        }
        Ok(())
    }
}

/// The recorder of `sc` in `dir`: copies of its plant config (with the scenario's
/// overrides, so `replay DIR` rebuilds the same plant) and of the scenario itself.
fn scenario_recorder(
    sc: &Scenario,
    dir: &Path,
    interface: &str,
    lockstep: bool,
    ring_capacity: usize,
) -> Result<Recorder, RunError> {
    let read = |p: &Path| {
        crate::config::presets::read(p).map_err(|source| RunError::Read {
            path: p.to_path_buf(),
            cause: source,
        })
    };
    let h = &sc.config.hil;
    // A lock-step run is on simulated time from 0; a real-time run on the monotonic clock.
    let (start_unix_ns, clock_origin_ns) = if lockstep {
        (recording::RunInfo::now_pair().0, 0)
    } else {
        recording::RunInfo::now_pair()
    };
    Ok(Recorder::create(
        dir,
        recording::RunInfo {
            command: if lockstep { "test --lockstep" } else { "test" }.into(),
            interface: interface.to_string(),
            can_fd: h.data_bitrate.is_some(),
            rate_hz: h.plant.rate_hz,
            period_ns: rt::period_ns(h.plant.rate_hz),
            clock_origin_ns,
            start_unix_ns,
            config: ConfigSource {
                source: std::path::absolute(&sc.config_path)
                    .unwrap_or_else(|_| sc.config_path.clone()),
                text: read(&sc.config_path)?,
                overrides: sc.overrides.clone(),
                resolved: serde_json::to_value(&sc.config).unwrap_or_default(),
            },
            scenario: Some(ScenarioSource {
                source: std::path::absolute(&sc.source).unwrap_or_else(|_| sc.source.clone()),
                text: read(&sc.source)?,
            }),
            ring_capacity,
        },
    )?)
}

/// `record-start`/`record-stop` in `test`: refused, the scenario's folder is the recording.
struct TestFolder(Option<PathBuf>);

impl TestFolder {
    fn refuse(&self) -> String {
        match &self.0 {
            Some(d) => format!(
                "`test` records every scenario run into its folder ({}): record-start/record-stop are for `run`",
                d.display()
            ),
            None => {
                "this scenario run is not recorded: record-start/record-stop are for `run`".into()
            }
        }
    }
}

impl crate::hil::live::RecorderControl for TestFolder {
    fn start(&self, _: Option<&Path>, _: u64) -> Result<PathBuf, String> {
        Err(self.refuse())
    }
    fn stop(&self, _: u64) -> Result<PathBuf, String> {
        Err(self.refuse())
    }
}

/// The verdict's note on live inputs that changed the run (`None`: none did): the verdict
/// judges the run as it went, not the scenario file alone.
fn live_note(events: impl Iterator<Item = crate::hil::live::LiveEvent>) -> Option<String> {
    use crate::hil::live::LiveEventKind as K;
    let mut seen: Vec<String> = Vec::new();
    for e in events {
        let what = match &e.kind {
            K::Set { key, value } => format!("set {key}={value}"),
            K::SpeedSource {
                source,
                speed: Some(v),
            } => format!("speed {source} {v:.3} m/s"),
            K::SpeedSource { source, .. } => format!("speed {source}"),
            K::FaultStart { fault, .. } => format!("fault-start {fault}"),
            K::FaultStop { slot: Some(s) } => format!("fault-stop {s}"),
            K::FaultStop { slot: None } => "fault-stop all".into(),
            K::Mark { .. } | K::RecordStart { .. } | K::RecordStop => continue,
        };
        seen.push(format!("tick {}: {what}", e.tick));
    }
    (!seen.is_empty()).then(|| {
        format!(
            "live inputs over the control socket changed this run ({}); they are in events.csv and `replay` re-applies them",
            seen.join("; ")
        )
    })
}

/// Run one scenario and judge it. `progress` is called a few times per second.
pub fn run_scenario(
    sc: &Scenario,
    opts: &TestOptions,
    progress: Option<ProgressFn<'_>>,
) -> Result<RunOutcome, RunError> {
    crate::dispatch_modes!(sc.config.model.modes, run_n(sc, opts, progress))
}

/// The reference controller (or a silent listener) on its end of the bus: one command
/// per `PlantMotion` frame, so it answers every tick in real time and in lock-step alike.
fn controller_loop(
    bus: &mut dyn Bus,
    ids: Ids,
    mut ctl: Option<SkyhookController>,
    stop: &AtomicBool,
    spin: u32,
) -> Result<(), BusError> {
    let mut idle = 0u32;
    while !stop.load(Ordering::Relaxed) {
        match bus.try_recv() {
            Ok(Some(f)) => {
                idle = 0;
                if let Some(c) = ctl.as_mut() {
                    c.on_frame(&ids, &f);
                    if f.id == ids.plant_motion {
                        match bus.send(&c.command(&ids)) {
                            Ok(_) => {}
                            Err(BusError::Disconnected) => return Ok(()),
                            Err(e) => return Err(e),
                        }
                    }
                }
            }
            Ok(None) => {
                idle = idle.saturating_add(1);
                if idle < spin {
                    std::thread::yield_now();
                } else {
                    std::thread::sleep(Duration::from_micros(20));
                }
            }
            Err(BusError::Disconnected) => return Ok(()),
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

fn run_n<const N: usize>(
    sc: &Scenario,
    opts: &TestOptions,
    progress: Option<ProgressFn<'_>>,
) -> Result<RunOutcome, RunError> {
    let cfg = &sc.config;
    let h = &cfg.hil;
    let rate = h.plant.rate_hz;
    let ids = h.plant.ids;
    let ticks = sc.ticks();
    let interface = opts
        .interface
        .clone()
        .unwrap_or_else(|| h.interface.clone());
    let (mut plant_bus, controller_bus): (Box<dyn Bus>, Option<Box<dyn Bus>>) =
        if interface == "inprocess" {
            let (a, b) = InProcessBus::pair(1 << 16);
            (Box::new(a), Some(Box::new(b)))
        } else {
            let p = open_bus_on(h, &interface)?;
            let c = match opts.controller {
                Controller::Reference { .. } => Some(open_bus_on(h, &interface)?),
                Controller::External => None,
            };
            (p, c)
        };
    let reference = match opts.controller {
        Controller::Reference { gain } => {
            Some(SkyhookController::new(gain, h.plant.actuator.max_force))
        }
        Controller::External => None,
    };
    let mut plant: Plant<N> = cfg.setup().plant()?;
    plant.set_faults(sc.faults.clone())?;
    let book = std::sync::Arc::new(FaultBook::from_timeline(&sc.faults));
    let (tx, rx) = ring::ring(RING_CAPACITY.max(h.telemetry_capacity));
    let mut recorder = match &opts.record_dir {
        Some(dir) => {
            let mut r = scenario_recorder(sc, dir, &interface, opts.lockstep, tx.capacity())?;
            // The timeline goes into the manifest, so `replay FOLDER` applies it too.
            r.set_faults(book.entries().into_iter().map(|e| e.text).collect())?;
            Some(r)
        }
        None => None,
    };
    // Live operation, as `run` serves it: requests reach the loop through the link's rings;
    // parameter changes, speed changes and faults go into the recording's events.csv, so
    // `replay FOLDER` re-applies them.
    let mut live_inputs = None;
    let (mut link_end, mut live_sink, _servers) = match &opts.live {
        Some(l) => {
            let (end, client, stats) = crate::hil::live::link(&ids);
            let validator = {
                let (path, base) = (sc.config_path.clone(), sc.overrides.clone());
                cfg.live_validator(move |extra: &[String]| {
                    let all: Vec<String> = base.iter().chain(extra).cloned().collect();
                    crate::config::Config::load_with_overrides(&path, &all)
                })
            };
            let check = {
                let (model, step, window) = (
                    cfg.model.clone(),
                    h.integration.h(),
                    cfg.rail_model.is_some(),
                );
                move |s: &crate::hil::fault::FaultSpec| {
                    s.check_against(&model, step, window)
                        .map_err(|e| e.to_string())
                }
            };
            let hub = std::sync::Arc::new(
                crate::hil::live::Live::new(
                    client,
                    stats,
                    crate::hil::live::RunInfo {
                        rate_hz: rate,
                        bus: plant_bus.describe(),
                        config: sc.source.display().to_string(),
                    },
                )
                .with_validator(validator)
                .with_faults(book.clone(), Box::new(check)),
            );
            hub.set_recorder(std::sync::Arc::new(TestFolder(opts.record_dir.clone())));
            if let Some(r) = recorder.as_mut() {
                let events = hub.subscribe();
                r.add_event_source(Box::new(move || {
                    events
                        .try_recv()
                        .ok()
                        .map(|e| crate::hil::daemon::event_row(&e))
                }))?;
            }
            live_inputs = Some(hub.subscribe());
            let served = crate::hil::daemon::serve_live(
                &crate::hil::daemon::LiveOptions {
                    control_socket: l.control_socket.clone(),
                    control_socket_required: true,
                    http: l.http,
                    metrics: l.metrics,
                    allow_remote: l.allow_remote,
                    http_limits: Default::default(),
                    validator: None,
                    config_name: sc.source.display().to_string(),
                    faults: Default::default(),
                    record_config: None,
                },
                &hub,
            )?;
            (
                Some(end),
                Some(crate::hil::live::LiveSink(hub)),
                Some(served),
            )
        }
        None => (None, None, None),
    };
    let consumed = AtomicU64::new(0);
    let stop = AtomicBool::new(false);
    let loop_stop = AtomicBool::new(false);
    let params = LoopParams {
        period_ns: rt::period_ns(rate),
        overrun: h.overrun,
        max_ticks: Some(ticks),
    };
    let started = Instant::now();
    let name = sc.name.clone();
    let duration = sc.duration;
    let lockstep = opts.lockstep;
    let timeout = opts.lockstep_timeout;
    let (rt_opts_fifo, rt_opts_lock, rt_opts_cpu) = (h.fifo_priority, h.mlockall, h.cpu);

    let (loop_result, samples) = std::thread::scope(|s| {
        let consumed = &consumed;
        let collector = s.spawn(move || {
            let mut samples = SampleSink {
                rate,
                ticks,
                name,
                duration,
                started,
                out: Vec::with_capacity(ticks as usize),
                max_disp: 0.0,
                last_report: Instant::now(),
                progress,
                consumed,
            };
            let mut recorder = recorder;
            // Fault starts and ends are logged here, on the consumer thread.
            let mut fault_log = FaultLogSink::new(book);
            let mut sinks: Vec<&mut dyn RecordSink> = vec![&mut samples, &mut fault_log];
            if let Some(r) = recorder.as_mut() {
                sinks.push(r);
            }
            if let Some(l) = live_sink.as_mut() {
                sinks.push(l);
            }
            let drained = ring::drain(rx, &mut sinks);
            drop(sinks);
            (samples.out, recorder, drained)
        });
        let controller = controller_bus.map(|mut bus| {
            let stop = &stop;
            let spin = if lockstep { 5000 } else { 20 };
            s.spawn(move || controller_loop(bus.as_mut(), ids, reference, stop, spin))
        });
        let looped = s.spawn(move || {
            let mut tx = tx;
            if !lockstep {
                for w in rt::apply_rt_options(rt_opts_fifo, rt_opts_lock, rt_opts_cpu) {
                    tracing::warn!("{w}; running without it");
                }
            }
            let r = if lockstep {
                let mut bus = LockStepBus::new(plant_bus.as_mut(), ids.damper_command, timeout);
                let mut clock = SimClock::new(|_| 0);
                let t = rt::run_loop(
                    &mut plant,
                    &mut bus,
                    &mut clock as &mut dyn Clock,
                    params,
                    &loop_stop,
                    Some(&mut tx),
                    &mut Backpressure { consumed },
                    link_end.as_mut(),
                );
                t.map(|t| (t, bus.misses, bus.matched, std::mem::take(&mut bus.log)))
            } else {
                let mut clock = MonotonicClock;
                rt::run_loop(
                    &mut plant,
                    plant_bus.as_mut(),
                    &mut clock,
                    params,
                    &loop_stop,
                    Some(&mut tx),
                    &mut (),
                    link_end.as_mut(),
                )
                .map(|t| (t, 0, 0, Vec::new()))
            };
            let dropped = tx.dropped();
            drop(tx);
            (r, plant, plant_bus, dropped)
        });
        let looped = looped.join().map_err(|_| RunError::Panicked("rt-loop"));
        stop.store(true, Ordering::Relaxed);
        let ctl = controller.map(|c| c.join().map_err(|_| RunError::Panicked("controller")));
        let samples = collector
            .join()
            .map_err(|_| RunError::Panicked("telemetry"));
        (
            looped.and_then(|l| {
                if let Some(c) = ctl {
                    c?.map_err(|e| RunError::Loop(LoopError::Bus(e)))?;
                }
                Ok(l)
            }),
            samples,
        )
    });
    let (result, plant, _bus, dropped) = loop_result?;
    let (samples, recorder, drained) = samples?;
    // Close the recording before any loop error propagates: its manifest says why it ended.
    let manifest = match recorder {
        Some(r) => {
            let reason = match &result {
                Err(e) => format!("bus error: {e}"),
                Ok(_) if plant.ticks() >= ticks => "ticks".to_string(),
                Ok(_) => "stopped".to_string(),
            };
            let closed = r.close(
                &reason,
                result.as_ref().ok().map(|r| &r.0),
                plant.counters(),
                dropped,
                plant.ticks(),
            );
            // A write error of the recorder surfaces after the drain; files stay whole up to it.
            drained.map_err(|source| RecordError {
                path: opts.record_dir.clone().unwrap_or_default(),
                cause: source,
            })?;
            Some(closed?)
        }
        None => None,
    };
    let (timing, misses, matched, rx_log) = result?;
    let wall = started.elapsed().as_secs_f64();
    let sim = plant.ticks() as f64 / rate;
    let mut verdict = judge(sc, &samples, rate);
    if let Some(note) = live_inputs.and_then(|rx| live_note(rx.try_iter())) {
        verdict.notes.push(note);
    }
    if let Controller::External = opts.controller
        && interface == "inprocess"
    {
        verdict.notes.insert(
            0,
            "no controller on the bus (--interface inprocess without --controller): the plant ran passive after its watchdog".into(),
        );
    }
    if lockstep && misses > 0 {
        verdict.notes.push(format!(
            "lock-step: {misses} of {} ticks got no command within {:.0} ms (counted as misses)",
            plant.ticks(),
            timeout.as_secs_f64() * 1e3
        ));
    }
    let info = RunInfo {
        scenario: sc.name.clone(),
        interface: interface.clone(),
        controller: opts.controller.describe(),
        lockstep,
        rate_hz: rate,
        ticks: plant.ticks(),
        sim_seconds: sim,
        wall_seconds: wall,
        realtime_factor: if wall > 0.0 {
            sim / wall
        } else {
            f64::INFINITY
        },
        lockstep_misses: misses,
        lockstep_matched: matched,
        samples_dropped: dropped.ticks,
        timing: timing.summary(),
        counters: *plant.counters(),
        tx_dropped: timing.tx_dropped,
        recording: manifest.as_ref().and(opts.record_dir.clone()),
    };
    Ok(RunOutcome {
        samples,
        info,
        verdict,
        rx_log,
        manifest,
    })
}

/// Re-run the plant offline on recorded received frames (`rx_log` as a lock-step run
/// gives it) for `ticks` ticks: the samples a loop with no timing effects produces.
pub fn replay_frames(sc: &Scenario, rx_log: &[(u64, Frame)], ticks: u64) -> Vec<TickSample> {
    crate::dispatch_modes!(sc.config.model.modes, replay_n(sc, rx_log, ticks))
}

fn replay_n<const N: usize>(sc: &Scenario, rx_log: &[(u64, Frame)], ticks: u64) -> Vec<TickSample> {
    let h = &sc.config.hil;
    // Built and checked when the scenario ran, so it fits this plant.
    let Ok(mut plant) = sc.config.setup().plant::<N>() else {
        return Vec::new();
    };
    if plant.set_faults(sc.faults.clone()).is_err() {
        return Vec::new();
    }
    let mut out = Vec::with_capacity(ticks as usize);
    let mut k = 0;
    for t in 0..ticks {
        while k < rx_log.len() && rx_log[k].0 <= t {
            plant.on_frame(&rx_log[k].1);
            k += 1;
        }
        plant.tick();
        let o = plant.outputs();
        let c = plant.counters();
        let tick = plant.ticks();
        out.push(TickSample {
            tick,
            time_s: tick as f64 * (rt::period_ns(h.plant.rate_hz) as f64 * 1e-9),
            speed_m_per_s: plant.applied().speed,
            collector_disp_m: o.collector_disp,
            brush_upper_n: o.brush_pressure[0],
            brush_lower_n: o.brush_pressure[1],
            commanded_force_n: plant.commanded_force(),
            applied_force_n: plant.applied().damper_force,
            command_stale: plant.command_stale(),
            rejected_commands: c.rejected_commands(),
            watchdog_fallbacks: c.watchdog_fallbacks,
            overruns: 0,
            latency_ns: 0,
            compute_ns: 0,
        });
    }
    out
}
