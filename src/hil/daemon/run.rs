//! `run`: the plant's real-time loop with telemetry, recording, live operation and faults,
//! and the end-of-run summary.

use super::{
    DaemonError, ProgressHook, RecordRequest, Result, frames_summary, io, open_bus, plant_filter,
    plant_time,
};
use crate::hil::Setup;
use crate::hil::faultlog::{FaultBook, FaultLogSink};
use crate::hil::live;
use crate::hil::notify::{self, NotifyState, Progress, Watchdog};
use crate::hil::qos::{CpuDmaLatency, QosOutcome};
use crate::hil::recording::{ConfigSource, Recorder, RunInfo};
use crate::hil::ring::{self, Record, RecordSink};
use crate::hil::rt::{self, LoopParams, MonotonicClock};
use std::io::Write;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;
use tracing::{info, warn};

/// The telemetry consumer: periodic logs and systemd STATUS, and the `--telemetry` CSV.
/// A CSV write failure is logged at once and counted; the loop and the logs run on.
pub(super) struct TelemetryLog {
    csv: Option<(std::path::PathBuf, std::io::BufWriter<std::fs::File>)>,
    records: u64,
    written: u64,
    failed: Option<(u64, std::io::Error)>,
    window_max: u64,
    log_every: u64,
    rate: f64,
    bus_down: bool,
    bus_outages: u64,
}

impl TelemetryLog {
    fn new(csv_path: Option<&std::path::Path>, rate: f64) -> std::io::Result<TelemetryLog> {
        let csv = match csv_path {
            Some(p) => {
                let mut w = std::io::BufWriter::new(std::fs::File::create(p)?);
                writeln!(
                    w,
                    "tick,latency_ns,compute_ns,speed_m_per_s,damper_force_n,collector_disp_m,brush_upper_n,brush_lower_n"
                )?;
                Some((p.to_path_buf(), w))
            }
            None => None,
        };
        Ok(TelemetryLog {
            csv,
            records: 0,
            written: 0,
            failed: None,
            window_max: 0,
            log_every: ((5.0 * rate) as u64).max(1),
            rate,
            bus_down: false,
            bus_outages: 0,
        })
    }
}

impl RecordSink for TelemetryLog {
    fn record(&mut self, r: &Record) -> std::io::Result<()> {
        let Record::Tick(r) = r else { return Ok(()) };
        self.records += 1;
        self.window_max = self.window_max.max(r.compute_ns);
        if self.failed.is_none()
            && let Some((path, w)) = self.csv.as_mut()
        {
            match writeln!(
                w,
                "{},{},{},{:.4},{:.3},{:.6e},{:.2},{:.2}",
                r.tick,
                r.latency_ns,
                r.compute_ns,
                r.applied.speed,
                r.applied.damper_force,
                r.outputs.collector_disp,
                r.outputs.brush_pressure[0],
                r.outputs.brush_pressure[1]
            ) {
                Ok(()) => self.written += 1,
                Err(e) => {
                    warn!(file = %path.display(), tick = r.tick, error = %e, "telemetry write failed; the run goes on without telemetry");
                    self.failed = Some((r.tick, e));
                }
            }
        }
        let c = &r.counters;
        if c.bus_down != self.bus_down || c.bus_outages != self.bus_outages {
            if c.bus_down {
                let e = std::io::Error::from_raw_os_error(c.last_bus_errno);
                warn!(tick = r.tick, error = %e, "bus error: plant passive (State = BusDown), reopening the interface with backoff");
            } else {
                info!(
                    tick = r.tick,
                    "bus back: I/O resumed; active again once the controller resyncs"
                );
            }
            self.bus_down = c.bus_down;
            self.bus_outages = c.bus_outages;
        }
        if r.tick.is_multiple_of(self.log_every) {
            info!(
                tick = r.tick,
                overruns = r.overruns,
                compute_max_us = self.window_max as f64 / 1e3,
                latency_us = r.latency_ns as f64 / 1e3,
                "running"
            );
            notify::notify(&[NotifyState::Status(&format!(
                "running at {:.0} Hz, tick {}, overruns {}{}",
                self.rate,
                r.tick,
                r.overruns,
                if self.bus_down { ", BUS DOWN" } else { "" }
            ))]);
            self.window_max = 0;
        }
        Ok(())
    }

    fn finish(&mut self) -> std::io::Result<()> {
        if self.failed.is_none()
            && let Some((path, w)) = self.csv.as_mut()
            && let Err(e) = w.flush()
        {
            warn!(file = %path.display(), error = %e, "telemetry write failed at the final flush");
            self.failed = Some((u64::MAX, e));
        }
        Ok(())
    }
}

/// Live operation of a run: control socket, dashboard, metrics (each off when `None`).
#[derive(Default)]
pub struct LiveOptions {
    /// The control socket path.
    pub control_socket: Option<std::path::PathBuf>,
    /// The path was asked for explicitly: failing to serve it is an error (else a warning).
    pub control_socket_required: bool,
    /// Dashboard address.
    pub http: Option<std::net::SocketAddr>,
    /// Metrics address.
    pub metrics: Option<std::net::SocketAddr>,
    /// Serve non-loopback addresses (`hil.http_allow_remote`).
    pub allow_remote: bool,
    /// Host names and caps of the dashboard and metrics servers.
    pub http_limits: live::web::HttpLimits,
    /// Validates live parameter changes.
    pub validator: Option<live::Validator>,
    /// The config file, for the status.
    pub config_name: String,
    /// The fault timeline (`run --fault`), entry `i` in engine slot `i`.
    pub faults: crate::hil::fault::FaultTimeline,
    /// What a recording started live (`ctl record-start`) keeps of the config; `None`:
    /// live recording is refused.
    pub record_config: Option<ConfigSource>,
}

/// The run's recording slot: `--record` fills it at the start, `ctl record-start` /
/// `record-stop` fill and empty it while the loop runs; the consumer thread feeds
/// whatever recorder is in it (a lock on the consumer side only, never in the tick).
struct Recordings {
    slot: Mutex<Option<Recorder>>,
    /// `RunInfo` of a recording started now, and its event feed (`None`: refused).
    new: Option<Box<dyn Fn() -> (RunInfo, crate::hil::recording::EventSource) + Send + Sync>>,
    faults: Vec<String>,
}

impl Recordings {
    fn slot(&self) -> std::sync::MutexGuard<'_, Option<Recorder>> {
        self.slot.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl live::RecorderControl for Recordings {
    fn start(
        &self,
        dir: Option<&std::path::Path>,
        tick: u64,
    ) -> std::result::Result<PathBuf, String> {
        let mut slot = self.slot();
        if let Some(r) = slot.as_ref() {
            return Err(format!("already recording into {}", r.dir().display()));
        }
        let new = self
            .new
            .as_ref()
            .ok_or("this run cannot start recordings (no config source)")?;
        let dir = match dir {
            Some(d) => d.to_path_buf(),
            None => PathBuf::from(format!("recording-tick-{tick}")),
        };
        let (info, events) = new();
        let mut r = Recorder::create_new(&dir, info).map_err(|e| e.to_string())?;
        r.set_faults(self.faults.clone())
            .map_err(|e| e.to_string())?;
        r.add_event_source(events).map_err(|e| e.to_string())?;
        *slot = Some(r);
        Ok(dir)
    }

    fn stop(&self, tick: u64) -> std::result::Result<PathBuf, String> {
        let r = self.slot().take().ok_or("not recording")?;
        let dir = r.dir().to_path_buf();
        r.close_now(&format!("record-stop at tick {tick}"))
            .map_err(|e| e.to_string())?;
        Ok(dir)
    }
}

/// The consumer side of [`Recordings`].
struct RecordingsSink(Arc<Recordings>);

impl RecordSink for RecordingsSink {
    fn record(&mut self, r: &Record) -> std::io::Result<()> {
        match self.0.slot().as_mut() {
            Some(rec) => rec.record(r),
            None => Ok(()),
        }
    }
    fn idle(&mut self) -> std::io::Result<()> {
        match self.0.slot().as_mut() {
            Some(rec) => rec.idle(),
            None => Ok(()),
        }
    }
    fn finish(&mut self) -> std::io::Result<()> {
        match self.0.slot().as_mut() {
            Some(rec) => rec.finish(),
            None => Ok(()),
        }
    }
}

/// A live input as a row of the recording's `events.csv`.
pub fn event_row(e: &live::LiveEvent) -> crate::hil::recording::EventRow {
    use live::LiveEventKind as K;
    let (kind, value) = match &e.kind {
        K::Set { key, value } => ("set", format!("{key}={value}")),
        K::SpeedSource { source, speed } => (
            "speed",
            match speed {
                Some(v) => format!("{source} {v:?} m/s"),
                None => source.clone(),
            },
        ),
        K::Mark { label } => ("mark", label.clone()),
        K::RecordStart { dir } => ("record-start", dir.display().to_string()),
        K::RecordStop => ("record-stop", String::new()),
        K::FaultStart { fault, .. } => ("fault-start", fault.clone()),
        K::FaultStop { slot } => (
            "fault-stop",
            slot.map(|s| s.to_string()).unwrap_or_else(|| "all".into()),
        ),
    };
    crate::hil::recording::EventRow {
        tick: e.tick,
        kind: kind.into(),
        value,
    }
}

/// Run the plant on the configured bus until SIGINT/SIGTERM or `max_ticks`; print the summary.
/// With `record`, the run is recorded into a folder (`hil::recording`).
pub fn run(
    cfg: &Setup,
    telemetry_csv: Option<&std::path::Path>,
    max_ticks: Option<u64>,
    record: Option<RecordRequest>,
    opts: LiveOptions,
) -> Result<()> {
    crate::dispatch_modes!(
        cfg.model.modes,
        run_n(cfg, telemetry_csv, max_ticks, record, opts)
    )
}

/// Start the servers `opts` asks for on `live`; each prints its address on stderr.
pub fn serve_live(
    opts: &LiveOptions,
    live: &Arc<live::Live>,
) -> Result<(
    Option<live::control::ControlServer>,
    Option<live::web::HttpServer>,
    Option<live::web::HttpServer>,
)> {
    let control = match &opts.control_socket {
        None => None,
        Some(p) => match live::control::ControlServer::start(p, live.clone()) {
            Ok(s) => {
                info!(path = %p.display(), "control socket: {}", p.display());
                Some(s)
            }
            Err(e) if !opts.control_socket_required => {
                warn!("{e}; running without a control socket (set hil.control_socket)");
                None
            }
            Err(e) => return Err(e.into()),
        },
    };
    let web = match opts.http {
        None => None,
        Some(a) => {
            let s = live::web::serve(a, opts.allow_remote, &opts.http_limits, live.clone())?;
            info!(url = %format_args!("http://{}/", s.addr()), "dashboard: http://{}/", s.addr());
            Some(s)
        }
    };
    let metrics = match opts.metrics {
        None => None,
        Some(a) => {
            let s = live::metrics::serve(a, opts.allow_remote, &opts.http_limits, live.clone())?;
            info!(url = %format_args!("http://{}/metrics", s.addr()), "metrics: http://{}/metrics", s.addr());
            Some(s)
        }
    };
    Ok((control, web, metrics))
}

pub(super) fn run_n<const N: usize>(
    cfg: &Setup,
    telemetry_csv: Option<&std::path::Path>,
    max_ticks: Option<u64>,
    record: Option<RecordRequest>,
    mut opts: LiveOptions,
) -> Result<()> {
    let h = &cfg.hil;
    let stop = rt::stop_on_signal()?;
    let mut bus = open_bus(h)?;
    bus.set_receive_filter(&plant_filter(cfg))?;
    let (mut link_end, client, stats) = live::link(&h.plant.ids);
    let mut hub = live::Live::new(
        client,
        stats,
        live::RunInfo {
            rate_hz: h.plant.rate_hz,
            bus: bus.describe(),
            config: opts.config_name.clone(),
        },
    );
    if let Some(v) = opts.validator.take() {
        hub = hub.with_validator(v);
    }
    let mut plant = cfg.plant::<N>()?;
    plant.set_faults(opts.faults.clone())?;
    let book = Arc::new(FaultBook::from_timeline(&opts.faults));
    let check = {
        let (model, step, window) = (cfg.model.clone(), h.integration.h(), cfg.rail.is_some());
        move |s: &crate::hil::fault::FaultSpec| {
            s.check_against(&model, step, window)
                .map_err(|e| e.to_string())
        }
    };
    hub = hub.with_faults(book.clone(), Box::new(check));
    let hub = Arc::new(hub);
    let servers = serve_live(&opts, &hub)?;
    let mut sink = live::LiveSink(hub.clone());
    let mut fault_log = FaultLogSink::new(book.clone());
    // The ring: about five records a tick (one tick record, ~four frames).
    let (mut tx, rx) = ring::ring(h.telemetry_capacity);
    let rate = h.plant.rate_hz;
    let period = rt::period_ns(rate);
    let mut log = TelemetryLog::new(telemetry_csv, rate).map_err(io(format!(
        "creating the telemetry file {}",
        telemetry_csv
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    )))?;
    let info = |command: String, config: ConfigSource, scenario| {
        let (start_unix_ns, clock_origin_ns) = RunInfo::now_pair();
        RunInfo {
            command,
            interface: h.interface.clone(),
            can_fd: h.data_bitrate.is_some(),
            rate_hz: rate,
            period_ns: period,
            clock_origin_ns,
            start_unix_ns,
            config,
            scenario,
            ring_capacity: tx.capacity(),
        }
    };
    let events = |hub: &Arc<live::Live>| -> crate::hil::recording::EventSource {
        let events = hub.subscribe();
        Box::new(move || events.try_recv().ok().map(|e| event_row(&e)))
    };
    let faults: Vec<String> = book.entries().into_iter().map(|e| e.text).collect();
    let recorder = match record {
        Some(req) => {
            let mut r =
                Recorder::create_new(&req.dir, info(req.command, req.config, req.scenario))?;
            r.set_faults(faults.clone())?;
            r.add_event_source(events(&hub))?;
            Some(r)
        }
        None => None,
    };
    let new: Option<Box<dyn Fn() -> (RunInfo, crate::hil::recording::EventSource) + Send + Sync>> =
        opts.record_config.take().map(|config| {
            let made = info("run (ctl record-start)".into(), config, None);
            // The hub holds the recordings; a weak reference back avoids a cycle.
            let hub = Arc::downgrade(&hub);
            Box::new(move || {
                let (start_unix_ns, clock_origin_ns) = RunInfo::now_pair();
                let feed: crate::hil::recording::EventSource = match hub.upgrade() {
                    Some(h) => {
                        let rx = h.subscribe();
                        Box::new(move || rx.try_recv().ok().map(|e| event_row(&e)))
                    }
                    None => Box::new(|| None),
                };
                (
                    RunInfo {
                        start_unix_ns,
                        clock_origin_ns,
                        ..made.clone()
                    },
                    feed,
                )
            }) as Box<dyn Fn() -> _ + Send + Sync>
        });
    let recordings = Arc::new(Recordings {
        slot: Mutex::new(recorder),
        new,
        faults,
    });
    hub.set_recorder(recordings.clone());
    hub.note_recording(recordings.slot().as_ref().map(|r| r.dir().to_path_buf()));
    let mut rec_sink = RecordingsSink(recordings.clone());
    // Telemetry, periodic logs and the recording leave the loop through the ring, on this thread.
    let telemetry = std::thread::Builder::new()
        .name("telemetry".into())
        .spawn(move || -> (std::io::Result<u64>, TelemetryLog) {
            let n = ring::drain(
                rx,
                &mut [&mut log, &mut sink, &mut fault_log, &mut rec_sink],
            );
            (n, log)
        })
        .map_err(io("starting the telemetry thread"))?;

    let progress = Arc::new(Progress::default());
    let mut hook = ProgressHook(progress.clone());
    let params = LoopParams {
        period_ns: period,
        overrun: h.overrun,
        max_ticks,
    };
    info!(bus = %bus.describe(), rate_hz = rate, substeps = h.integration.substeps, bus_load_pct = h.bus_load * 100.0, rail_model = %cfg.describe_rail(), "plant ready");
    notify::notify(&[
        NotifyState::Ready,
        NotifyState::Status(&format!("running at {rate:.0} Hz on {}", bus.describe())),
    ]);
    let watchdog = Watchdog::start(progress);
    let started = Instant::now();
    let loop_thread = {
        let stop = stop.clone();
        let (fifo, lock, cpu, dma) = (h.fifo_priority, h.mlockall, h.cpu, h.cpu_dma_latency_us);
        std::thread::Builder::new()
            .name("rt-loop".into())
            .spawn(move || {
                for w in rt::apply_rt_options(fifo, lock, cpu) {
                    warn!("{w}; running without it");
                }
                // Held for the life of the loop, released when dropped below.
                let qos = CpuDmaLatency::request(dma);
                if let QosOutcome::Refused { .. } = qos.outcome() {
                    warn!("{}; running without it", qos.outcome());
                }
                let mut clock = MonotonicClock;
                let r = rt::run_loop(
                    &mut plant,
                    bus.as_mut(),
                    &mut clock,
                    params,
                    &stop,
                    Some(&mut tx),
                    &mut hook,
                    Some(&mut link_end),
                );
                let dropped = tx.dropped();
                drop(tx);
                notify::notify(&[NotifyState::Stopping]);
                let qos = qos.outcome().clone();
                (r, plant, dropped, qos)
            })
            .map_err(io("starting the real-time loop thread"))?
    };
    let (result, plant, dropped, qos) = loop_thread
        .join()
        .map_err(|_| DaemonError::Panicked("real-time loop"))?;
    let wall = started.elapsed().as_secs_f64();
    if let Some(w) = watchdog {
        w.finish();
    }
    let (written, log) = telemetry
        .join()
        .map_err(|_| DaemonError::Panicked("telemetry"))?;
    let recorder = recordings.slot().take();
    let exit_reason = match &result {
        Err(e) => format!("error: {e}"),
        Ok(_) if max_ticks.is_some_and(|m| plant.ticks() >= m) => "ticks".to_string(),
        Ok(_) => "signal".to_string(),
    };
    if let Some(r) = recorder {
        let dir = r.dir().to_path_buf();
        let m = r.close(
            &exit_reason,
            result.as_ref().ok(),
            plant.counters(),
            dropped,
            plant.ticks(),
        )?;
        println!(
            "recording: {} ({} ticks, {} frames, {} records dropped)",
            dir.display(),
            m.records.ticks_written,
            m.records.frames_written,
            m.records.dropped.total()
        );
    }
    written.map_err(io("writing telemetry"))?;
    let timing = result?;
    drop(servers);
    let c = plant.counters();
    let [up, lo] = plant.contact_summary();
    println!("ran {} ticks in {wall:.1} s at {rate:.0} Hz", plant.ticks());
    println!("rail model: {}", cfg.describe_rail());
    println!("{}", plant_time(plant.ticks(), period, wall));
    if let Some(w) = timing.health_warning(plant.ticks()) {
        println!("{w}");
    }
    println!("timing: {}", timing.summary());
    println!("real-time: {qos}");
    println!("{}", frames_summary(c, &timing));
    println!(
        "commands: {} watchdog fallbacks, {} actuator saturations, {} output saturations",
        c.watchdog_fallbacks, c.actuator_saturations, c.encode_saturations
    );
    if plant.reads_vehicle_motion() {
        println!(
            "heave: {} VehicleMotion frames taken, {} times stale (velocity set to 0, displacement held)",
            c.vehicle_motion, c.vehicle_motion_stale
        );
    }
    let f = plant.fault_counters();
    println!(
        "faults: {} started, {} frames dropped, {} delayed frames discarded, {} received frames discarded, {} falsified signals saturated",
        f.started, f.tx_dropped, f.tx_delay_discarded, f.rx_dropped, f.signal_saturations
    );
    println!("{}", timing.bus_summary());
    println!("upper brush: {up}");
    println!("lower brush: {lo}");
    match (&log.csv, &log.failed) {
        (None, _) => println!(
            "telemetry: no file (--telemetry not given); {} ring records dropped",
            timing.telemetry_dropped
        ),
        (Some((path, _)), None) => println!(
            "telemetry: {} records written to {}, {} ring records dropped",
            log.written,
            path.display(),
            timing.telemetry_dropped
        ),
        (Some((path, _)), Some((tick, e))) => println!(
            "telemetry: WRITE FAILED on {} ({e}{}); {} of {} records written, {} not written, {} ring records dropped",
            path.display(),
            if *tick == u64::MAX {
                String::from(", at the final flush")
            } else {
                format!(", at tick {tick}")
            },
            log.written,
            log.records,
            log.records - log.written,
            timing.telemetry_dropped
        ),
    }
    Ok(())
}
