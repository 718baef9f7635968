//! Running a scenario: the plant on a bus in real time (or lock-step), the optional
//! built-in reference controller as the device under test, per-tick samples out of
//! the loop through the telemetry channel, then the verdict.

mod controller;
mod finish;
mod options;
mod samples;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64};

use serde::Serialize;

use super::Scenario;
use super::judge::{TickSample, Verdict};
use crate::can::{Bus, Frame, InProcessBus};
use crate::controller::SkyhookController;
use crate::hil::recording::{ConfigSource, Manifest, RecordError, ScenarioSource};
use crate::hil::rt::plant::Counters;
use crate::hil::rt::{LoopError, Timing};
use crate::hil::session::{
    BusOpenError, Ended, LiveOptions, LiveRecording, RealTime, RecordRequest, Session,
    SessionError, open_bus_on,
};
use controller::InTickController;
use finish::Driven;
pub use options::{Controller, DEFAULT_REFERENCE_GAIN, LiveServe, TestOptions};
use samples::SampleSink;
pub use samples::{Progress, ProgressFn, replay_frames, sample_of};

/// Records in the ring between the loop and the judge's consumer.
const RING_CAPACITY: usize = 1 << 16;

/// How a run went, beyond the samples.
#[derive(Clone, Debug, Serialize)]
pub struct ScenarioRunInfo {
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
    pub faults: Vec<super::fault_span::FaultSpan>,
}

/// Samples, run facts and verdict of one scenario run.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    /// One per tick.
    pub samples: Vec<TickSample>,
    /// Run facts.
    pub info: ScenarioRunInfo,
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

/// The plant's bus, the built-in controller's end of it when the controller runs on a
/// thread, and that controller.
type Buses = (
    Box<dyn Bus>,
    Option<Box<dyn Bus>>,
    Option<SkyhookController>,
);

/// The buses of a run on `interface`.
fn open_buses(sc: &Scenario, opts: &TestOptions, interface: &str) -> Result<Buses, RunError> {
    let h = &sc.config.hil;
    let ids = h.plant.ids;
    let reference = match opts.controller {
        Controller::Reference { gain } => {
            Some(SkyhookController::new(gain, h.plant.actuator.max_force))
        }
        Controller::External => None,
    };
    // Lock-step with the built-in controller on the in-process bus: the controller is a
    // function call in the tick, not a thread the tick hands off to and waits for.
    let in_tick = opts.lockstep && interface == "inprocess" && !opts.reference_on_thread;
    Ok(if let (true, Some(ctl)) = (in_tick, &reference) {
        (
            Box::new(InTickController::new(ids, ctl.clone())),
            None,
            None,
        )
    } else if interface == "inprocess" {
        let (a, b) = InProcessBus::pair(1 << 16);
        (Box::new(a), Some(Box::new(b)), reference)
    } else {
        let p = open_bus_on(h, interface)?;
        let c = match opts.controller {
            Controller::Reference { .. } => Some(open_bus_on(h, interface)?),
            Controller::External => None,
        };
        (p, c, reference)
    })
}

/// Live operation as `run` serves it, for a scenario: parameter changes, speed changes and
/// faults go into the recording's events.csv, so `replay FOLDER` re-applies them.
fn live_options(sc: &Scenario, opts: &TestOptions, l: &LiveServe) -> LiveOptions {
    let refusal = match &opts.record_dir {
        Some(d) => format!(
            "`test` records every scenario run into its folder ({}): record-start/record-stop are for `run`",
            d.display()
        ),
        None => "this scenario run is not recorded: record-start/record-stop are for `run`".into(),
    };
    LiveOptions {
        control_socket: l.control_socket.clone(),
        control_socket_required: true,
        http: l.http,
        metrics: l.metrics,
        allow_remote: l.allow_remote,
        http_limits: Default::default(),
        validator: Some(Box::new(sc.config.live_validator())),
        config_name: sc.source.display().to_string(),
        record: LiveRecording::Refused(refusal),
    }
}

/// Run one scenario and judge it. `progress` is called a few times per second.
pub fn run_scenario(
    sc: &Scenario,
    opts: &TestOptions,
    progress: Option<ProgressFn<'_>>,
) -> Result<RunOutcome, RunError> {
    let cfg = &sc.config;
    let h = &cfg.hil;
    let (rate, ids, ticks, lockstep) = (h.plant.rate_hz, h.plant.ids, sc.ticks(), opts.lockstep);
    let interface = opts
        .interface
        .clone()
        .unwrap_or_else(|| h.interface.clone());
    let mut setup = cfg.setup();
    setup.hil.interface = interface.clone();
    let (mut plant_bus, controller_bus, reference) = open_buses(sc, opts, &interface)?;
    let stop = opts
        .stop
        .clone()
        .unwrap_or_else(|| Arc::new(AtomicBool::new(false)));
    let consumed = AtomicU64::new(0);
    let mut samples = SampleSink::new(sc, rate, progress, &consumed);
    let mut session = Session::new(&setup, sc.faults.clone(), stop)?.ring_capacity(RING_CAPACITY);
    if !lockstep {
        session = session.realtime(RealTime::of(&setup));
    }
    let mut live_inputs = None;
    if let Some(l) = &opts.live {
        let (s, hub) = session.serve_live(live_options(sc, opts, l), plant_bus.describe())?;
        live_inputs = Some(hub.subscribe());
        session = s;
    }
    if let Some(dir) = &opts.record_dir {
        session = session.record(scenario_record_request(sc, dir, lockstep)?)?;
    }
    let book = session.fault_book().clone();
    let session = session.sink(&mut samples);
    let timeout = opts.lockstep_timeout;
    let driven = Driven::run(
        session,
        plant_bus.as_mut(),
        controller_bus,
        reference,
        ids,
        if lockstep { Some(timeout) } else { None },
        ticks,
        &consumed,
    )?;
    let live_events: Vec<_> = live_inputs
        .map(|rx| rx.try_iter().collect())
        .unwrap_or_default();
    finish::finish(sc, opts, interface, driven, samples.out, live_events, &book)
}
