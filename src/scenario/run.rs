//! Running a scenario: the plant on a bus in real time (or lock-step), the optional
//! built-in reference controller as the device under test, per-tick samples out of
//! the loop through the telemetry channel, then the verdict.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::Scenario;
use super::judge::{TickSample, Verdict, judge};
use super::lockstep::LockStepBus;
use crate::can::{Bus, BusError, Frame, Ids, InProcessBus};
use crate::controller::SkyhookController;
use crate::hil::recording::{ConfigSource, Manifest, RecordError, ScenarioSource};
use crate::hil::ring::RecordSink;
use crate::hil::rt::plant::Counters;
use crate::hil::rt::record::{Record, TickRecord};
use crate::hil::rt::{self, Clock, LoopError, MonotonicClock, SimClock, TickHook, Timing};
use crate::hil::session::{
    BusOpenError, ClosedRecording, Ended, LiveOptions, LiveRecording, RealTime, RecordRequest,
    Session, SessionError, open_bus_on,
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
    /// Stops the scenario when set (the process's signal flag); `None`: never.
    pub stop: Option<Arc<AtomicBool>>,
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
            stop: None,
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
    /// Every fault of the run (timeline and live) and every live mark, for the report.
    pub faults: Vec<super::report::FaultSpan>,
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
    /// The recording's final manifest, when the run was recorded and closed complete.
    pub manifest: Option<Manifest>,
    /// How the loop ended (`Stopped`: a signal cut the scenario short).
    pub ended: Ended,
    /// Why the recording is incomplete, when a write or its close failed.
    pub recording_problem: Option<String>,
    /// The loop's timing.
    pub timing: Timing,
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
    /// The bus would not open.
    #[error(transparent)]
    BusOpen(#[from] BusOpenError),
    /// The session could not be set up (plant, faults, recording, live endpoints).
    #[error(transparent)]
    Session(#[from] SessionError),
    /// A thread panicked.
    #[error("the {0} thread panicked")]
    Panicked(&'static str),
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

/// What `sc` records in `dir`: copies of its plant config (with the scenario's
/// overrides, so `replay DIR` rebuilds the same plant) and of the scenario itself.
fn scenario_record_request(
    sc: &Scenario,
    dir: &Path,
    lockstep: bool,
) -> Result<RecordRequest, RunError> {
    let read = |p: &Path| {
        crate::config::presets::read(p).map_err(|source| RunError::Read {
            path: p.to_path_buf(),
            cause: source,
        })
    };
    Ok(RecordRequest {
        dir: dir.to_path_buf(),
        command: if lockstep { "test --lockstep" } else { "test" }.into(),
        config: {
            let text = read(&sc.config_path)?;
            ConfigSource {
                source: crate::config::inputs::source_path(&sc.config_path),
                inputs: crate::config::inputs::read_inputs(&text, &sc.config_path, &sc.overrides),
                text,
                overrides: sc.overrides.clone(),
                resolved: serde_json::to_value(&sc.config).unwrap_or_default(),
            }
        },
        scenario: Some(ScenarioSource {
            source: std::path::absolute(&sc.source).unwrap_or_else(|_| sc.source.clone()),
            text: read(&sc.source)?,
            inputs: match &sc.speed {
                crate::scenario::SpeedInput::ProfileFile(p) => {
                    vec![
                        crate::config::inputs::read_input("speed_profile", p).map_err(
                            |source| RunError::Read {
                                path: p.clone(),
                                cause: source,
                            },
                        )?,
                    ]
                }
                _ => Vec::new(),
            },
        }),
        // `test` re-runs a scenario into the same folder.
        replace: true,
        simulated_clock: lockstep,
    })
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
/// A failed bus (a link down) is reopened with the loop's backoff, as the plant's is;
/// returns the outages it saw.
fn controller_loop(
    bus: &mut dyn Bus,
    ids: Ids,
    mut ctl: Option<SkyhookController>,
    stop: &AtomicBool,
    spin: u32,
) -> u64 {
    let mut link = rt::BusLink::default();
    let mut clock = MonotonicClock;
    let mut idle = 0u32;
    while !stop.load(Ordering::Relaxed) {
        if !link.revive(bus, clock.now()) {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        }
        match bus.try_recv() {
            Ok(Some(f)) => {
                idle = 0;
                if let Some(c) = ctl.as_mut() {
                    c.on_frame(&ids, &f);
                    if f.id == ids.plant_motion {
                        match bus.send(&c.command(&ids)) {
                            Ok(_) => {}
                            Err(BusError::Disconnected) => break,
                            Err(e) => link.fail(&e, clock.now()),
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
            Err(BusError::Disconnected) => break,
            Err(e) => link.fail(&e, clock.now()),
        }
    }
    link.outages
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
    let mut setup = cfg.setup();
    setup.hil.interface = interface.clone();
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
    let lockstep = opts.lockstep;
    let stop = opts
        .stop
        .clone()
        .unwrap_or_else(|| Arc::new(AtomicBool::new(false)));
    let consumed = AtomicU64::new(0);
    let mut samples = SampleSink {
        rate,
        ticks,
        name: sc.name.clone(),
        duration: sc.duration,
        started: Instant::now(),
        out: Vec::with_capacity(ticks as usize),
        max_disp: 0.0,
        last_report: Instant::now(),
        progress,
        consumed: &consumed,
    };
    let mut session =
        Session::<N>::new(&setup, sc.faults.clone(), stop)?.ring_capacity(RING_CAPACITY);
    if !lockstep {
        session = session.realtime(RealTime::of(&setup));
    }
    // Live operation, as `run` serves it: parameter changes, speed changes and faults go
    // into the recording's events.csv, so `replay FOLDER` re-applies them.
    let mut live_inputs = None;
    if let Some(l) = &opts.live {
        let validator = Box::new(cfg.live_validator());
        let refusal = match &opts.record_dir {
            Some(d) => format!(
                "`test` records every scenario run into its folder ({}): record-start/record-stop are for `run`",
                d.display()
            ),
            None => {
                "this scenario run is not recorded: record-start/record-stop are for `run`".into()
            }
        };
        let (s, hub) = session.serve_live(
            LiveOptions {
                control_socket: l.control_socket.clone(),
                control_socket_required: true,
                http: l.http,
                metrics: l.metrics,
                allow_remote: l.allow_remote,
                http_limits: Default::default(),
                validator: Some(validator),
                config_name: sc.source.display().to_string(),
                record: LiveRecording::Refused(refusal),
            },
            plant_bus.describe(),
        )?;
        live_inputs = Some(hub.subscribe());
        session = s;
    }
    if let Some(dir) = &opts.record_dir {
        session = session.record(scenario_record_request(sc, dir, lockstep)?)?;
    }
    let book = session.fault_book().clone();
    let session = session.sink(&mut samples);
    let timeout = opts.lockstep_timeout;
    let controller_stop = AtomicBool::new(false);
    let (out, misses, matched, rx_log, ctl) = std::thread::scope(|s| {
        let controller = controller_bus.map(|mut bus| {
            let stop = &controller_stop;
            let spin = if lockstep { 5000 } else { 20 };
            s.spawn(move || controller_loop(bus.as_mut(), ids, reference, stop, spin))
        });
        let run = if lockstep {
            let mut bus = LockStepBus::new(plant_bus.as_mut(), ids.damper_command, timeout);
            let mut clock = SimClock::new(|_| 0);
            let mut hook = Backpressure {
                consumed: &consumed,
            };
            session
                .run(&mut bus, &mut clock, Some(ticks), &mut hook)
                .map(|o| (o, bus.misses, bus.matched, std::mem::take(&mut bus.log)))
        } else {
            session
                .run(
                    plant_bus.as_mut(),
                    &mut MonotonicClock,
                    Some(ticks),
                    &mut (),
                )
                .map(|o| (o, 0, 0, Vec::new()))
        };
        controller_stop.store(true, Ordering::Relaxed);
        let ctl = controller.map(|c| c.join().map_err(|_| RunError::Panicked("controller")));
        run.map(|(o, m, k, l)| (o, m, k, l, ctl))
    })?;
    let controller_outages = match ctl {
        Some(c) => c?,
        None => 0,
    };
    let plant = out.plant;
    let mut recording_problem = out
        .sink_error
        .as_ref()
        .map(|e| format!("a write to the recording failed ({e}): the evidence is incomplete"));
    let manifest = match out.recording {
        Some(ClosedRecording { manifest, .. }) => match manifest {
            Ok(m) => Some(m),
            Err(e) => {
                recording_problem.get_or_insert(format!(
                    "the recording could not be closed complete ({e}): the evidence is incomplete"
                ));
                None
            }
        },
        None => None,
    };
    let timing = out.timing?;
    let wall = out.wall_s;
    let sim = plant.ticks() as f64 / rate;
    let samples = samples.out;
    let mut verdict = judge(sc, &samples, rate);
    verdict.set_timing(crate::scenario::RunTiming::of(
        &timing,
        plant.ticks(),
        lockstep,
        misses,
    ));
    let live_events: Vec<_> = live_inputs
        .map(|rx| rx.try_iter().collect())
        .unwrap_or_default();
    if let Some(note) = live_note(live_events.iter().cloned()) {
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
    if timing.bus_outages > 0 || controller_outages > 0 {
        verdict.notes.push(format!(
            "the bus went down {} time{} during the run ({} ticks passive with the bus down, {} reopens){}; the outage is in the recording and `replay` reproduces it",
            timing.bus_outages,
            if timing.bus_outages == 1 { "" } else { "s" },
            timing.bus_down_ticks,
            timing.bus_reconnects,
            if controller_outages > 0 {
                format!("; the reference controller's end saw {controller_outages}")
            } else {
                String::new()
            }
        ));
    }
    if let Some(f) = manifest.as_ref().and_then(|m| m.write_failure.as_ref()) {
        recording_problem.get_or_insert(format!(
            "evidence incomplete: {f}; the recording ends at the last whole row before it"
        ));
    }
    if let Some(p) = &recording_problem {
        verdict.set_evidence_incomplete(p.clone());
    }
    if out.ended == Ended::Stopped {
        verdict.set_aborted("a signal (SIGINT, SIGTERM or SIGHUP)");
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
        samples_dropped: out.dropped.ticks,
        timing: timing.summary(),
        counters: *plant.counters(),
        tx_dropped: timing.tx_dropped,
        recording: manifest.as_ref().and(opts.record_dir.clone()),
        faults: super::report::FaultSpan::of_run(&book.entries(), &live_events, rate),
    };
    Ok(RunOutcome {
        samples,
        info,
        verdict,
        rx_log,
        manifest,
        ended: out.ended,
        recording_problem,
        timing,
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
