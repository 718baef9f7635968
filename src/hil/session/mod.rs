//! One run of the plant, assembled once: the plant with its fault timeline, the record
//! ring out of the loop, the consumer thread feeding every sink (fault log, recording,
//! live history and the caller's own), optional live endpoints, the real-time thread
//! around [`rt::run_loop`](crate::hil::rt::run_loop), and the close of the recording.
//!
//! `run`, `test`, `demo` and `bench-loop` build a [`Session`], add what they need and
//! call [`Session::run`]; it returns one [`SessionOutcome`]. A stop (a signal, or the
//! caller's flag), a failed sink and a loop error are all handled here, so every
//! command ends them the same way: the recording closed with its reason, the counters
//! and timing handed back for the summary.
//!
//! Non-real-time: this module allocates and spawns; the loop thread it starts runs only
//! `rt::run_loop`.

mod bus;
mod live;
mod recordings;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use crate::can::Bus;
use crate::hil::Setup;
use crate::hil::fault::{FaultError, FaultTimeline};
use crate::hil::faultlog::{FaultBook, FaultLogSink};
use crate::hil::live::Live;
use crate::hil::qos::{CpuDmaLatency, QosOutcome};
use crate::hil::recording::{Manifest, RecordError, Recorder, RecordingHeader};
use crate::hil::ring::{self, RecordSink};
use crate::hil::rt::plant::Plant;
use crate::hil::rt::record::Dropped;
use crate::hil::rt::{self, Clock, LoopError, LoopParams, TickHook, Timing};

pub use bus::{BusOpenError, open_bus_on, plant_filter};
pub use live::{LiveOptions, LiveRecording, LiveServers, ServeError, event_row};
pub use recordings::RecordRequest;
use recordings::{Recordings, RecordingsSink};

/// Why a session could not be set up (what goes wrong while it runs is in its outcome).
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The fault timeline does not fit the plant.
    #[error("fault timeline")]
    Fault(#[from] FaultError),
    /// The window model could not be built (`[rail_model]`).
    #[error("[rail_model]")]
    Rail(#[from] crate::model::rail::RailError),
    /// The recording could not be created.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A live endpoint could not be served.
    #[error(transparent)]
    Serve(#[from] ServeError),
    /// A thread could not be started.
    #[error("starting the {what} thread: {cause}")]
    Thread {
        /// Which thread.
        what: &'static str,
        /// The OS error.
        cause: std::io::Error,
    },
    /// A thread of the session panicked.
    #[error("the {0} thread panicked")]
    Panicked(&'static str),
}

/// How a session's loop ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Ended {
    /// It ran the ticks it was asked for.
    Ticks,
    /// The stop flag was set first (a signal: SIGINT, SIGTERM or SIGHUP, or the caller).
    Stopped,
    /// The loop stopped on an error (the plant diverged).
    Error(String),
}

impl Ended {
    /// The recording manifest's `exit_reason`.
    pub fn exit_reason(&self) -> String {
        match self {
            Ended::Ticks => "ticks".into(),
            Ended::Stopped => "signal".into(),
            Ended::Error(e) => format!("error: {e}"),
        }
    }
}

/// The loop's real-time settings, applied on its own thread (`None` in a session: none).
#[derive(Clone, Copy, Debug)]
pub struct RealTime {
    /// SCHED_FIFO priority.
    pub fifo_priority: Option<i32>,
    /// mlockall.
    pub mlockall: bool,
    /// CPU affinity.
    pub cpu: Option<usize>,
    /// The PM QoS request, µs.
    pub cpu_dma_latency_us: Option<u32>,
}

impl RealTime {
    /// The settings of `setup`'s `[hil]`.
    pub fn of(setup: &Setup) -> RealTime {
        let h = &setup.hil;
        RealTime {
            fifo_priority: h.fifo_priority,
            mlockall: h.mlockall,
            cpu: h.cpu,
            cpu_dma_latency_us: h.cpu_dma_latency_us,
        }
    }
}

/// The recording a session closed.
#[derive(Debug)]
pub struct ClosedRecording {
    /// Its folder.
    pub dir: PathBuf,
    /// Its final manifest, or why the close failed.
    pub manifest: Result<Manifest, RecordError>,
}

/// Everything a session hands back.
pub struct SessionOutcome {
    /// The plant as the loop left it (counters, contact summary, ticks).
    pub plant: Plant,
    /// The loop's timing, or why it stopped.
    pub timing: Result<Timing, LoopError>,
    /// How it ended.
    pub ended: Ended,
    /// Records the ring dropped.
    pub dropped: Dropped,
    /// The recording in the slot at the end, closed (a live `record-stop` closes its own).
    pub recording: Option<ClosedRecording>,
    /// The first error of any sink (the drain goes on past it).
    pub sink_error: Option<std::io::Error>,
    /// Wall time of the loop, s.
    pub wall_s: f64,
    /// The PM QoS request's outcome, when real-time settings were asked for.
    pub qos: Option<QosOutcome>,
    /// The real-time settings the OS refused, one line each (the loop ran without them).
    pub rt_refused: Vec<String>,
}

/// One run of the plant (see the module docs).
pub struct Session<'s> {
    setup: &'s Setup,
    plant: Plant,
    book: Arc<FaultBook>,
    ring_capacity: usize,
    recordings: Arc<Recordings>,
    live: Option<(Arc<Live>, crate::hil::rt::link::LoopLink, LiveServers)>,
    sinks: Vec<&'s mut dyn RecordSink>,
    realtime: Option<RealTime>,
    stop: Arc<AtomicBool>,
}

impl<'s> Session<'s> {
    /// The plant of `setup` with `faults`; stops when `stop` is set.
    pub fn new(
        setup: &'s Setup,
        faults: FaultTimeline,
        stop: Arc<AtomicBool>,
    ) -> Result<Session<'s>, SessionError> {
        let mut plant = setup.plant()?;
        let book = Arc::new(FaultBook::from_timeline(&faults));
        plant.set_faults(faults)?;
        let texts = book.entries().into_iter().map(|e| e.text).collect();
        Ok(Session {
            setup,
            plant,
            book,
            ring_capacity: setup.hil.telemetry_capacity,
            recordings: Arc::new(Recordings::new(texts)),
            live: None,
            sinks: Vec::new(),
            realtime: None,
            stop,
        })
    }

    /// At least `capacity` records in the ring (the config's `telemetry_capacity` else).
    pub fn ring_capacity(mut self, capacity: usize) -> Self {
        self.ring_capacity = self.ring_capacity.max(capacity);
        self
    }

    /// Apply `rt` on the loop's thread.
    pub fn realtime(mut self, rt: RealTime) -> Self {
        self.realtime = Some(rt);
        self
    }

    /// Feed every record of the ring to `sink` too (on the consumer thread).
    pub fn sink(mut self, sink: &'s mut dyn RecordSink) -> Self {
        self.sinks.push(sink);
        self
    }

    /// The fault book (slot → fault text), for the caller's own sinks.
    pub fn fault_book(&self) -> &Arc<FaultBook> {
        &self.book
    }

    /// The plant, before the run (e.g. what it reads).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Record the run into `req.dir`.
    pub fn record(self, req: RecordRequest) -> Result<Self, SessionError> {
        let info = self.recording_header(&req);
        let mut r = if req.replace {
            Recorder::create(&req.dir, info)?
        } else {
            Recorder::create_new(&req.dir, info)?
        };
        r.set_faults(self.recordings.faults.clone())?;
        if let Some((hub, _, _)) = &self.live {
            r.add_event_source(live::event_feed(hub))?;
            // The status and the dashboard name it, as they do a live `record-start`.
            hub.note_recording(Some(req.dir.clone()));
        }
        self.recordings.put(r);
        Ok(self)
    }

    /// Serve live operation as `opts` asks on a bus described as `bus`; returns the hub
    /// (to subscribe to its events). Call before [`Session::record`] so the recording
    /// carries the live inputs.
    pub fn serve_live(
        mut self,
        mut opts: LiveOptions,
        bus: String,
    ) -> Result<(Self, Arc<Live>), SessionError> {
        let h = &self.setup.hil;
        let (end, client, stats) = crate::hil::rt::link::link(&h.plant.ids);
        let mut hub = Live::new(
            client,
            stats,
            crate::hil::live::StatusInfo {
                rate_hz: h.plant.rate_hz,
                bus,
                config: opts.config_name.clone(),
            },
        );
        if let Some(v) = opts.validator.take() {
            hub = hub.with_validator(v);
        }
        let check = {
            let (model, step, window) = (
                self.setup.model.clone(),
                h.integration.h(),
                self.setup.rail.is_some(),
            );
            move |s: &crate::hil::fault::FaultSpec| s.check_against(&model, step, window)
        };
        let hub = Arc::new(hub.with_faults(self.book.clone(), Box::new(check)));
        // A recording started live keeps this run's facts; a weak reference to the hub
        // (which holds the recordings) avoids a cycle.
        let (base, refusal) = match std::mem::take(&mut opts.record) {
            LiveRecording::Allowed(config) => (
                Some(self.recording_header(&RecordRequest {
                    dir: PathBuf::new(),
                    command: "run (ctl record-start)".into(),
                    config,
                    scenario: None,
                    replace: false,
                    simulated_clock: false,
                })),
                String::new(),
            ),
            LiveRecording::Refused(why) => (None, why),
        };
        self.recordings = Arc::new(self.recordings.with_live_start(
            base,
            Arc::downgrade(&hub),
            refusal,
        ));
        hub.set_recorder(self.recordings.clone());
        let servers = live::serve(&opts, &hub)?;
        self.live = Some((hub.clone(), end, servers));
        Ok((self, hub))
    }

    fn recording_header(&self, req: &RecordRequest) -> RecordingHeader {
        let h = &self.setup.hil;
        let (start_unix_ns, monotonic_ns) = RecordingHeader::now_pair();
        RecordingHeader {
            command: req.command.clone(),
            interface: h.interface.clone(),
            can_fd: h.data_bitrate.is_some(),
            rate_hz: h.plant.rate_hz,
            period_ns: rt::period_ns(h.plant.rate_hz),
            // A simulated clock starts at 0.
            clock_origin_ns: if req.simulated_clock { 0 } else { monotonic_ns },
            start_unix_ns,
            config: req.config.clone(),
            scenario: req.scenario.clone(),
            ring_capacity: self.ring_capacity.max(1),
        }
    }

    /// Run the loop on `bus` and `clock` for `max_ticks` (or until stopped); `hook` runs
    /// after every tick on the loop's thread.
    pub fn run(
        self,
        bus: &mut dyn Bus,
        clock: &mut (dyn Clock + Send),
        max_ticks: Option<u64>,
        hook: &mut (dyn TickHook + Send),
    ) -> Result<SessionOutcome, SessionError> {
        let Session {
            setup,
            mut plant,
            book,
            ring_capacity,
            recordings,
            live,
            mut sinks,
            realtime,
            stop,
        } = self;
        let h = &setup.hil;
        let (mut tx, rx) = ring::ring(ring_capacity);
        let (hub, mut link_end, servers) = match live {
            Some((hub, end, servers)) => (Some(hub), Some(end), Some(servers)),
            None => (None, None, None),
        };
        let mut live_sink = hub.clone().map(crate::hil::live::LiveSink);
        let mut fault_log = FaultLogSink::new(book);
        let mut rec_sink = RecordingsSink(recordings.clone());
        let params = LoopParams {
            period_ns: rt::period_ns(h.plant.rate_hz),
            overrun: h.overrun,
            max_ticks,
        };
        let started = Instant::now();
        let (looped, drained) = std::thread::scope(|s| {
            let consumer = std::thread::Builder::new()
                .name("telemetry".into())
                .spawn_scoped(s, || {
                    let mut all: Vec<&mut dyn RecordSink> = Vec::with_capacity(sinks.len() + 3);
                    all.push(&mut fault_log);
                    all.push(&mut rec_sink);
                    if let Some(l) = live_sink.as_mut() {
                        all.push(l);
                    }
                    for x in sinks.iter_mut() {
                        all.push(&mut **x);
                    }
                    ring::drain(rx, &mut all)
                })
                .map_err(|cause| SessionError::Thread {
                    what: "telemetry",
                    cause,
                })?;
            let stop = &*stop;
            let looped = std::thread::Builder::new()
                .name("rt-loop".into())
                .spawn_scoped(s, move || {
                    let mut refused = Vec::new();
                    let qos = realtime.map(|r| {
                        refused = rt::apply_rt_options(r.fifo_priority, r.mlockall, r.cpu);
                        for w in &refused {
                            tracing::warn!("{w}; running without it");
                        }
                        // Held for the life of the loop, released when dropped below.
                        let qos = CpuDmaLatency::request(r.cpu_dma_latency_us);
                        if let QosOutcome::Refused { .. } = qos.outcome() {
                            tracing::warn!("{}; running without it", qos.outcome());
                        }
                        qos
                    });
                    let r = rt::run_loop(
                        &mut plant,
                        bus,
                        clock,
                        params,
                        stop,
                        Some(&mut tx),
                        hook,
                        link_end.as_mut(),
                    );
                    let dropped = tx.dropped();
                    // The consumer finishes once the producer is gone.
                    drop(tx);
                    (r, plant, dropped, qos.map(|q| q.outcome().clone()), refused)
                });
            let looped = match looped {
                Ok(l) => l.join().map_err(|_| SessionError::Panicked("rt-loop")),
                // The consumer ends when the ring's producer (moved into the closure) drops.
                Err(cause) => Err(SessionError::Thread {
                    what: "rt-loop",
                    cause,
                }),
            };
            let drained = consumer
                .join()
                .map_err(|_| SessionError::Panicked("telemetry"));
            Ok::<_, SessionError>((looped, drained))
        })?;
        let wall_s = started.elapsed().as_secs_f64();
        let (timing, plant, dropped, qos, rt_refused) = looped?;
        let sink_error = drained?.err();
        let ended = match &timing {
            Err(e) => Ended::Error(e.to_string()),
            Ok(_) if max_ticks.is_some_and(|m| plant.ticks() >= m) => Ended::Ticks,
            Ok(_) => Ended::Stopped,
        };
        let recording = recordings.take().map(|r| {
            let dir = r.dir().to_path_buf();
            let manifest = r.close(
                &ended.exit_reason(),
                timing.as_ref().ok(),
                plant.counters(),
                dropped,
                plant.ticks(),
            );
            ClosedRecording { dir, manifest }
        });
        // The endpoints stay up until the loop and the recording are done.
        drop(servers);
        Ok(SessionOutcome {
            plant,
            timing,
            ended,
            dropped,
            recording,
            sink_error,
            wall_s,
            qos,
            rt_refused,
        })
    }
}
