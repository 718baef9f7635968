//! `run`: the plant's real-time loop with telemetry, recording, live operation and faults,
//! and the end-of-run summary.

use super::{
    DaemonError, ProgressHook, RecordRequest, Result, counters_summary, frames_summary, io,
    open_bus, plant_filter, plant_time,
};
use crate::hil::Setup;
use crate::hil::fault::FaultTimeline;
use crate::hil::notify::{self, NotifyState, Progress, Watchdog};
use crate::hil::ring::RecordSink;
use crate::hil::rt::record::Record;
use crate::hil::rt::{self, MonotonicClock};
use crate::hil::session::{ClosedRecording, LiveOptions, RealTime, Session};
use crate::hil::signals;
use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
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

/// What `run` adds for measuring the loop: a built-in controller and the round trip.
#[derive(Clone, Copy, Debug, Default)]
pub struct RunExtras {
    /// Run the reference controller in this process, on its own thread at the bus's
    /// other end (a second socket, or the in-process bus's peer), answering each tick
    /// with its tick echoed ([`answer_on`](super::answer_on)); its skyhook coefficient, N·s/m.
    pub controller: Option<f64>,
    /// Print the command round trip's distribution at the end (`Timing::round_trip`).
    pub round_trip: bool,
}

/// The plant's bus and, with [`RunExtras::controller`], the built-in controller's thread
/// at its other end (stopped by the flag returned with it).
struct Buses {
    plant: Box<dyn crate::can::Bus>,
    controller: Option<std::thread::JoinHandle<super::sender::SenderReport>>,
    controller_stop: Arc<AtomicBool>,
}

impl Buses {
    fn open(cfg: &Setup, extras: &RunExtras) -> Result<Buses> {
        let h = &cfg.hil;
        let (mut plant, ctl_bus) = match extras.controller {
            Some(_) if h.interface == "inprocess" => {
                let (a, b) = crate::can::InProcessBus::pair(1 << 16);
                (
                    Box::new(a) as Box<dyn crate::can::Bus>,
                    Some(Box::new(b) as Box<dyn crate::can::Bus>),
                )
            }
            Some(_) => {
                let mut b = open_bus(h)?;
                b.set_receive_filter(&super::controller_filter(&h.plant.ids))?;
                (open_bus(h)?, Some(b))
            }
            None => (open_bus(h)?, None),
        };
        plant.set_receive_filter(&plant_filter(cfg))?;
        let controller_stop = Arc::new(AtomicBool::new(false));
        let period = rt::period_ns(h.plant.rate_hz);
        let controller = match (ctl_bus, extras.controller) {
            (Some(mut b), Some(c)) => {
                let (ids, max_force, stop) = (
                    h.plant.ids,
                    h.plant.actuator.max_force,
                    controller_stop.clone(),
                );
                let t = std::thread::Builder::new()
                    .name("controller".into())
                    .spawn(move || {
                        let mut ctl = crate::controller::SkyhookController::new(c, max_force);
                        super::answer_on(b.as_mut(), ids, &mut ctl, period, None, &stop)
                    })
                    .map_err(io("starting the controller thread"))?;
                Some(t)
            }
            _ => None,
        };
        Ok(Buses {
            plant,
            controller,
            controller_stop,
        })
    }

    /// Stop the built-in controller and take its report.
    fn join_controller(&mut self) -> Result<Option<super::sender::SenderReport>> {
        self.controller_stop.store(true, Ordering::Relaxed);
        self.controller
            .take()
            .map(|t| t.join().map_err(|_| DaemonError::Panicked("controller")))
            .transpose()
    }
}

/// Run the plant on the configured bus with `faults` until SIGINT/SIGTERM/SIGHUP or
/// `max_ticks`; print the summary. With `record`, the run is recorded into a folder
/// (`hil::recording`).
pub fn run(
    cfg: &Setup,
    telemetry_csv: Option<&std::path::Path>,
    max_ticks: Option<u64>,
    record: Option<RecordRequest>,
    opts: LiveOptions,
    faults: FaultTimeline,
    extras: RunExtras,
) -> Result<()> {
    let h = &cfg.hil;
    let stop = signals::stop_flag()?;
    let mut buses = Buses::open(cfg, &extras)?;
    let bus = &mut buses.plant;
    let rate = h.plant.rate_hz;
    let mut log = TelemetryLog::new(telemetry_csv, rate).map_err(io(format!(
        "creating the telemetry file {}",
        telemetry_csv
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    )))?;
    let (session, _hub) = Session::new(cfg, faults, stop)?
        .realtime(RealTime::of(cfg))
        .serve_live(opts, bus.describe())?;
    let session = match record {
        Some(req) => session.record(req)?,
        None => session,
    };
    let session = session.sink(&mut log);
    let progress = Arc::new(Progress::default());
    let mut hook = ProgressHook(progress.clone());
    info!(bus = %bus.describe(), rate_hz = rate, substeps = h.integration.substeps, bus_load_pct = h.bus_load * 100.0, rail_model = %cfg.describe_rail(), "plant ready");
    notify::notify(&[
        NotifyState::Ready,
        NotifyState::Status(&format!("running at {rate:.0} Hz on {}", bus.describe())),
    ]);
    let watchdog = Watchdog::start(progress);
    let out = session.run(bus.as_mut(), &mut MonotonicClock, max_ticks, &mut hook);
    let ctl = buses.join_controller()?;
    let out = out?;
    notify::notify(&[NotifyState::Stopping]);
    if let Some(w) = watchdog {
        w.finish();
    }
    let recording_error = print_recording(out.recording);
    let timing = out.timing?;
    print_summary(
        cfg,
        &out.plant,
        &timing,
        out.wall_s,
        out.qos.as_ref(),
        ctl.as_ref(),
        &extras,
    );
    print_telemetry(&log, timing.telemetry_dropped);
    // The summary is out first: a failed recording write still ends the run with an error.
    if let Some(e) = recording_error {
        return Err(e);
    }
    if let Some(e) = out.sink_error {
        return Err(DaemonError::Io {
            what: "writing the recording".into(),
            cause: e,
        });
    }
    Ok(())
}

/// How the recording closed; its error, if it did not close complete.
fn print_recording(recording: Option<ClosedRecording>) -> Option<DaemonError> {
    match recording {
        Some(ClosedRecording { dir, manifest }) => match manifest {
            Ok(m) => {
                println!(
                    "recording: {} ({} ticks, {} frames, {} records dropped)",
                    dir.display(),
                    m.records.ticks_written,
                    m.records.frames_written,
                    m.records.dropped.total()
                );
                if let Some(f) = &m.write_failure {
                    println!("warning: recording INCOMPLETE: {f}; it ends at the last whole row");
                }
                None
            }
            Err(e) => {
                println!("recording: {} NOT CLOSED COMPLETE: {e}", dir.display());
                Some(DaemonError::Record(e))
            }
        },
        None => None,
    }
}

/// The end-of-run summary: ticks, timing, frames, counters, faults, bus, brushes.
fn print_summary(
    cfg: &Setup,
    plant: &crate::hil::rt::plant::Plant,
    timing: &rt::Timing,
    wall: f64,
    qos: Option<&impl std::fmt::Display>,
    ctl: Option<&super::sender::SenderReport>,
    extras: &RunExtras,
) {
    let rate = cfg.hil.plant.rate_hz;
    let period = rt::period_ns(rate);
    let c = plant.counters();
    let [up, lo] = plant.contact_summary();
    println!("ran {} ticks in {wall:.1} s at {rate:.0} Hz", plant.ticks());
    println!("rail model: {}", cfg.describe_rail());
    println!("{}", plant_time(plant.ticks(), period, wall));
    if let Some(w) = timing.health_warning(plant.ticks()) {
        println!("{w}");
    }
    println!("timing: {}", timing.summary());
    if let Some(qos) = qos {
        println!("real-time: {qos}");
    }
    println!("{}", frames_summary(c, timing));
    println!("{}", counters_summary(c));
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
    if let Some(r) = ctl {
        println!(
            "built-in controller (answers each tick, Counter = Tick): {}",
            r.summary()
        );
    }
    if extras.round_trip {
        print!("{}", timing.round_trip.report(50, period / 1000));
    }
    println!("upper brush: {up}");
    println!("lower brush: {lo}");
}

/// What became of the `--telemetry` CSV.
fn print_telemetry(log: &TelemetryLog, ring_dropped: u64) {
    match (&log.csv, &log.failed) {
        (None, _) => println!(
            "telemetry: no file (--telemetry not given); {ring_dropped} ring records dropped"
        ),
        (Some((path, _)), None) => println!(
            "telemetry: {} records written to {}, {ring_dropped} ring records dropped",
            log.written,
            path.display(),
        ),
        (Some((path, _)), Some((tick, e))) => println!(
            "telemetry: WRITE FAILED on {} ({e}{}); {} of {} records written, {} not written, {ring_dropped} ring records dropped",
            path.display(),
            if *tick == u64::MAX {
                String::from(", at the final flush")
            } else {
                format!(", at tick {tick}")
            },
            log.written,
            log.records,
            log.records - log.written,
        ),
    }
}
