//! The daemon around the real-time loop: bus, threads, signals, systemd
//! notification, telemetry, logs, and the end-of-run summary. Also the reference
//! controller and the profile replayer, which run on their own deadline clocks.

use std::io::Write;
use std::os::unix::net::UnixDatagram;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use tracing::{info, warn};

use super::Setup as Config;
use crate::can::{Bus, InProcessBus, SocketCanBus};
use crate::can::{BusError, speed_command};
use crate::controller::SkyhookController;
use crate::hil::plant::Plant;
use crate::hil::recording::{ConfigSource, RecordError, Recorder, RunInfo, ScenarioSource};
use crate::hil::ring::{self, Record, RecordSink};
use crate::hil::rt::{self, Clock, LoopParams, MonotonicClock, TickHook, Timing};
use crate::model::SpeedProfile;

/// Why a daemon command failed.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The CAN interface could not be opened.
    #[error("cannot open CAN interface `{interface}`: {source}; for a virtual bus: {hint}")]
    Open {
        /// Interface name.
        interface: String,
        /// Commands that create it.
        hint: String,
        /// The OS error.
        source: BusError,
    },
    /// The bus failed while running.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The loop stopped with an error.
    #[error(transparent)]
    Loop(#[from] rt::LoopError),
    /// A file or thread could not be created or written.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The signal handler could not be installed.
    #[error("installing the SIGINT/SIGTERM handler: {0}")]
    Signal(#[from] ctrlc::Error),
    /// The recording could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A worker thread panicked.
    #[error("the {0} thread panicked")]
    Panicked(&'static str),
}

/// Result of a daemon command.
pub type Result<T, E = DaemonError> = std::result::Result<T, E>;

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> DaemonError {
    let what = what.into();
    move |source| DaemonError::Io { what, source }
}

/// Open the configured bus: a SocketCAN interface, or `inprocess`: a bus with no peer
/// (nothing is received; once its queue is full, sent frames are dropped and counted).
pub fn open_bus(interface: &str, fd: bool) -> Result<Box<dyn Bus>> {
    if interface == "inprocess" {
        let (a, b) = InProcessBus::pair(1 << 16);
        std::mem::forget(b);
        return Ok(Box::new(a));
    }
    let mtu = if fd {
        format!(" && sudo ip link set {interface} mtu 72")
    } else {
        String::new()
    };
    match SocketCanBus::open_with(interface, fd) {
        Ok(b) => Ok(Box::new(b)),
        Err(source) => Err(DaemonError::Open {
            interface: interface.to_string(),
            hint: format!(
                "sudo modprobe vcan && sudo ip link add dev {interface} type vcan{mtu} && sudo ip link set {interface} up"
            ),
            source,
        }),
    }
}

/// systemd's notification socket (`NOTIFY_SOCKET`), if the daemon runs under `Type=notify`.
pub struct Notifier {
    socket: UnixDatagram,
    addr: std::os::unix::net::SocketAddr,
}

impl Notifier {
    /// From the environment; `None` when not run by systemd.
    pub fn from_env() -> Option<Notifier> {
        let path = std::env::var_os("NOTIFY_SOCKET")?;
        let path = path.to_string_lossy().to_string();
        let addr = if let Some(name) = path.strip_prefix('@') {
            use std::os::linux::net::SocketAddrExt;
            std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes()).ok()?
        } else {
            std::os::unix::net::SocketAddr::from_pathname(&path).ok()?
        };
        let socket = UnixDatagram::unbound().ok()?;
        socket.set_nonblocking(true).ok()?;
        Some(Notifier { socket, addr })
    }

    /// A notifier for a socket at `path` (tests; systemd passes it in `NOTIFY_SOCKET`).
    pub fn to_path(path: &std::path::Path) -> std::io::Result<Notifier> {
        let socket = UnixDatagram::unbound()?;
        socket.set_nonblocking(true)?;
        Ok(Notifier {
            socket,
            addr: std::os::unix::net::SocketAddr::from_pathname(path)?,
        })
    }

    /// Send one notification (`READY=1`, `WATCHDOG=1`, `STATUS=…`); never blocks.
    pub fn notify(&self, msg: &str) {
        let _ = self.socket.send_to_addr(msg.as_bytes(), &self.addr);
    }
}

/// Watchdog pings tied to loop progress: a stuck loop stops pinging and systemd restarts it.
/// (STATUS lines are sent by the telemetry thread, so the tick never formats text.)
struct SystemdHook {
    notifier: Option<Notifier>,
    ping_every: u64,
}

impl TickHook for SystemdHook {
    fn after_tick(&mut self, tick: u64, _: &Timing) {
        if let Some(n) = &self.notifier
            && tick.is_multiple_of(self.ping_every)
        {
            n.notify("WATCHDOG=1");
        }
    }
}

/// What `run --record DIR` (or `test`) asks to record; the caller builds the config
/// part (it owns the config layer).
#[derive(Clone, Debug)]
pub struct RecordRequest {
    /// The recording folder.
    pub dir: std::path::PathBuf,
    /// The command that records (`run`, `test`).
    pub command: String,
    /// The configuration (file, text, overrides, resolved values).
    pub config: ConfigSource,
    /// The scenario, if any.
    pub scenario: Option<ScenarioSource>,
}

/// The telemetry consumer: periodic logs and systemd STATUS, and the `--telemetry` CSV.
struct TelemetryLog {
    csv: Option<(std::path::PathBuf, std::io::BufWriter<std::fs::File>)>,
    records: u64,
    window_max: u64,
    log_every: u64,
    rate: f64,
    status: Option<Notifier>,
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
            window_max: 0,
            log_every: ((5.0 * rate) as u64).max(1),
            rate,
            status: Notifier::from_env(),
        })
    }
}

impl RecordSink for TelemetryLog {
    fn record(&mut self, r: &Record) -> std::io::Result<()> {
        let Record::Tick(r) = r else { return Ok(()) };
        self.records += 1;
        self.window_max = self.window_max.max(r.compute_ns);
        if let Some((_, w)) = self.csv.as_mut() {
            writeln!(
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
            )?;
        }
        if r.tick.is_multiple_of(self.log_every) {
            info!(
                tick = r.tick,
                overruns = r.overruns,
                compute_max_us = self.window_max as f64 / 1e3,
                latency_us = r.latency_ns as f64 / 1e3,
                "running"
            );
            if let Some(s) = &self.status {
                s.notify(&format!(
                    "STATUS=running at {:.0} Hz, tick {}, overruns {}",
                    self.rate, r.tick, r.overruns
                ));
            }
            self.window_max = 0;
        }
        Ok(())
    }

    fn finish(&mut self) -> std::io::Result<()> {
        if let Some((_, w)) = self.csv.as_mut() {
            w.flush()?;
        }
        Ok(())
    }
}

/// Run the plant on the configured bus until SIGINT/SIGTERM or `max_ticks`; print the summary.
/// With `record`, the run is recorded into a folder (`hil::recording`).
pub fn run(
    cfg: &Config,
    telemetry_csv: Option<&std::path::Path>,
    max_ticks: Option<u64>,
    record: Option<RecordRequest>,
) -> Result<()> {
    crate::dispatch_modes!(
        cfg.model.modes,
        run_n(cfg, telemetry_csv, max_ticks, record)
    )
}

fn run_n<const N: usize>(
    cfg: &Config,
    telemetry_csv: Option<&std::path::Path>,
    max_ticks: Option<u64>,
    record: Option<RecordRequest>,
) -> Result<()> {
    let h = &cfg.hil;
    let mut bus = open_bus(&h.interface, h.data_bitrate.is_some())?;
    let stop = rt::stop_on_signal()?;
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
    let recorder = match record {
        Some(req) => {
            let (start_unix_ns, clock_origin_ns) = RunInfo::now_pair();
            Some(Recorder::create(
                &req.dir,
                RunInfo {
                    command: req.command,
                    interface: h.interface.clone(),
                    can_fd: h.data_bitrate.is_some(),
                    rate_hz: rate,
                    period_ns: period,
                    clock_origin_ns,
                    start_unix_ns,
                    config: req.config,
                    scenario: req.scenario,
                    ring_capacity: tx.capacity(),
                },
            )?)
        }
        None => None,
    };
    // Telemetry, periodic logs and the recording leave the loop through the ring, on this thread.
    let telemetry = std::thread::Builder::new()
        .name("telemetry".into())
        .spawn(
            move || -> (std::io::Result<u64>, TelemetryLog, Option<Recorder>) {
                let mut recorder = recorder;
                let n = match recorder.as_mut() {
                    Some(r) => ring::drain(rx, &mut [&mut log, r]),
                    None => ring::drain(rx, &mut [&mut log]),
                };
                (n, log, recorder)
            },
        )
        .map_err(io("starting the telemetry thread"))?;

    let mut plant = Plant::<N>::new(cfg.model.clone(), h.integration, h.plant.clone());
    let notifier = Notifier::from_env();
    let watchdog_us: Option<u64> = std::env::var("WATCHDOG_USEC")
        .ok()
        .and_then(|v| v.parse().ok());
    let ping_every = watchdog_us
        .map(|us| ((us as f64 / 2e6) * rate).max(1.0) as u64)
        .unwrap_or(u64::MAX);
    let mut hook = SystemdHook {
        notifier,
        ping_every,
    };
    let params = LoopParams {
        period_ns: period,
        overrun: h.overrun,
        max_ticks,
    };
    info!(bus = %bus.describe(), rate_hz = rate, substeps = h.integration.substeps, bus_load_pct = h.bus_load * 100.0, "plant ready");
    if let Some(n) = &hook.notifier {
        n.notify(&format!(
            "READY=1\nSTATUS=running at {rate:.0} Hz on {}",
            bus.describe()
        ));
    }
    let started = Instant::now();
    let loop_thread = {
        let stop = stop.clone();
        let (fifo, lock, cpu) = (h.fifo_priority, h.mlockall, h.cpu);
        std::thread::Builder::new()
            .name("rt-loop".into())
            .spawn(move || {
                for w in rt::apply_rt_options(fifo, lock, cpu) {
                    warn!("{w}; running without it");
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
                );
                let dropped = tx.dropped();
                drop(tx);
                if let Some(n) = &hook.notifier {
                    n.notify("STOPPING=1");
                }
                (r, plant, dropped)
            })
            .map_err(io("starting the real-time loop thread"))?
    };
    let (result, plant, dropped) = loop_thread
        .join()
        .map_err(|_| DaemonError::Panicked("real-time loop"))?;
    let (written, log, recorder) = telemetry
        .join()
        .map_err(|_| DaemonError::Panicked("telemetry"))?;
    let exit_reason = match &result {
        Err(e) => format!("bus error: {e}"),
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
    let c = plant.counters();
    let [up, lo] = plant.contact_summary();
    println!(
        "ran {} ticks in {:.1} s at {rate:.0} Hz",
        plant.ticks(),
        started.elapsed().as_secs_f64()
    );
    println!("timing: {}", timing.summary());
    println!(
        "commands: {} received, {} rejected (counter {}, range {}, not finite {}, length {}), {} watchdog fallbacks, {} actuator saturations, {} output saturations",
        c.commands_received,
        c.rejected_commands(),
        c.rejected_counter,
        c.rejected_range,
        c.rejected_not_finite,
        c.rejected_length,
        c.watchdog_fallbacks,
        c.actuator_saturations,
        c.encode_saturations
    );
    println!("upper brush: {up}");
    println!("lower brush: {lo}");
    if let Some((path, _)) = &log.csv {
        println!(
            "telemetry: {} records written to {}, {} ring records dropped",
            log.records,
            path.display(),
            timing.telemetry_dropped
        );
    } else if timing.telemetry_dropped > 0 {
        println!(
            "telemetry: {} ring records dropped",
            timing.telemetry_dropped
        );
    }
    Ok(())
}

/// The reference skyhook controller on a bus, at `rate_hz`, until SIGINT/SIGTERM or `max_ticks`.
pub fn controller(
    cfg: &Config,
    c: f64,
    max_ticks: Option<u64>,
    stop: Arc<AtomicBool>,
) -> Result<SkyhookController> {
    let ids = cfg.hil.plant.ids;
    let mut bus = open_bus(&cfg.hil.interface, cfg.hil.data_bitrate.is_some())?;
    let mut ctl = SkyhookController::new(c, cfg.hil.plant.actuator.max_force);
    let mut clock = MonotonicClock;
    let period = rt::period_ns(cfg.hil.plant.rate_hz);
    let mut next = clock.now() + period;
    let mut ticks = 0u64;
    while !stop.load(Ordering::Relaxed) && max_ticks.is_none_or(|m| ticks < m) {
        clock.sleep_until(next);
        next += period;
        while let Some(f) = bus.try_recv()? {
            ctl.on_frame(&ids, &f);
        }
        let cmd = ctl.command(&ids);
        bus.send(&cmd)?;
        ticks += 1;
    }
    Ok(ctl)
}

/// Play a speed profile as `SpeedCommand` frames at `rate_hz` on its own deadline clock.
pub fn replay_profile(
    cfg: &Config,
    profile: &SpeedProfile,
    rate_hz: f64,
    stop: Arc<AtomicBool>,
) -> Result<u64> {
    let id = cfg.hil.plant.ids.speed_command;
    let mut bus = open_bus(&cfg.hil.interface, cfg.hil.data_bitrate.is_some())?;
    let mut clock = MonotonicClock;
    let period = rt::period_ns(rate_hz);
    let start = clock.now();
    let mut next = start;
    let mut sent = 0u64;
    let end = (profile.end_time() * 1e9) as u64;
    while !stop.load(Ordering::Relaxed) && next - start <= end {
        clock.sleep_until(next);
        let t = (next - start) as f64 * 1e-9;
        bus.send(&speed_command(id, profile.speed_at(t), sent as u8))?;
        sent += 1;
        next += period;
    }
    Ok(sent)
}

/// `bench-loop`: the real loop on the in-process bus for `ticks` ticks, reported like cyclictest.
pub fn bench_loop(cfg: &Config, ticks: u64) -> Result<String> {
    crate::dispatch_modes!(cfg.model.modes, bench_loop_n(cfg, ticks))
}

fn bench_loop_n<const N: usize>(cfg: &Config, ticks: u64) -> Result<String> {
    let h = &cfg.hil;
    let (mut bus, _peer) = InProcessBus::pair(1 << 16);
    let mut plant = Plant::<N>::new(cfg.model.clone(), h.integration, h.plant.clone());
    for w in rt::apply_rt_options(h.fifo_priority, h.mlockall, h.cpu) {
        warn!("{w}; running without it");
    }
    let params = LoopParams {
        period_ns: rt::period_ns(h.plant.rate_hz),
        overrun: h.overrun,
        max_ticks: Some(ticks),
    };
    let t = rt::run_loop(
        &mut plant,
        &mut bus,
        &mut MonotonicClock,
        params,
        &AtomicBool::new(false),
        None,
        &mut (),
    )?;
    let us = |x: u64| x as f64 / 1e3;
    let row = |name: &str, hist: &hdrhistogram::Histogram<u64>| {
        format!(
            "{name:<8} min {:8.1}  avg {:8.1}  p50 {:8.1}  p90 {:8.1}  p99 {:8.1}  p99.9 {:8.1}  max {:8.1} µs",
            us(hist.min()),
            hist.mean() / 1e3,
            us(hist.value_at_quantile(0.5)),
            us(hist.value_at_quantile(0.9)),
            us(hist.value_at_quantile(0.99)),
            us(hist.value_at_quantile(0.999)),
            us(hist.max())
        )
    };
    Ok(format!(
        "bench-loop: {} ticks at {:.0} Hz, {} RK4 substep(s) per tick, {} rail mode(s)\n{}\n{}\noverruns {} ({:.3} %), skipped ticks {}\n",
        plant.ticks(),
        h.plant.rate_hz,
        h.integration.substeps,
        N,
        row("latency", &t.latency),
        row("compute", &t.compute),
        t.overruns,
        100.0 * t.overruns as f64 / plant.ticks().max(1) as f64,
        t.skipped_ticks
    ))
}

/// One demo run: (speed m/s, collector displacement m) per tick, contact statistics, timing.
struct DemoRun {
    trace: Vec<(f64, f64)>,
    contact: [crate::model::ContactSummary; 2],
    timing: Timing,
}

fn demo_run<const N: usize>(
    cfg: &Config,
    plant_bus: Box<dyn Bus>,
    controller_bus: Option<Box<dyn Bus>>,
    ticks: u64,
) -> Result<DemoRun> {
    let h = cfg.hil.clone();
    let (mut tx, rx) = ring::ring(h.telemetry_capacity);
    let stop = Arc::new(AtomicBool::new(false));
    /// (speed, collector displacement) per tick record.
    struct Trace(Vec<(f64, f64)>);
    impl RecordSink for Trace {
        fn record(&mut self, r: &Record) -> std::io::Result<()> {
            if let Record::Tick(t) = r {
                self.0.push((t.applied.speed, t.outputs.collector_disp));
            }
            Ok(())
        }
    }
    let collector = std::thread::spawn(move || {
        let mut t = Trace(Vec::new());
        ring::drain(rx, &mut [&mut t]).map(|_| t.0)
    });
    let ctl = controller_bus.map(|mut bus| {
        let stop = stop.clone();
        let ids = h.plant.ids;
        let (c, max_force, rate) = (2000.0, h.plant.actuator.max_force, h.plant.rate_hz);
        std::thread::spawn(move || -> Result<(), crate::can::BusError> {
            let mut ctl = SkyhookController::new(c, max_force);
            let mut clock = MonotonicClock;
            let period = rt::period_ns(rate);
            let mut next = clock.now() + period;
            while !stop.load(Ordering::Relaxed) {
                clock.sleep_until(next);
                next += period;
                while let Some(f) = bus.try_recv()? {
                    ctl.on_frame(&ids, &f);
                }
                bus.send(&ctl.command(&ids))?;
            }
            Ok(())
        })
    });
    let mut plant = Plant::<N>::new(cfg.model.clone(), h.integration, h.plant.clone());
    let params = LoopParams {
        period_ns: rt::period_ns(h.plant.rate_hz),
        overrun: h.overrun,
        max_ticks: Some(ticks),
    };
    let mut bus = plant_bus;
    let timing = rt::run_loop(
        &mut plant,
        bus.as_mut(),
        &mut MonotonicClock,
        params,
        &stop,
        Some(&mut tx),
        &mut (),
    )?;
    stop.store(true, Ordering::Relaxed);
    drop(tx);
    if let Some(t) = ctl {
        t.join()
            .map_err(|_| DaemonError::Panicked("controller"))??;
    }
    let trace = collector
        .join()
        .map_err(|_| DaemonError::Panicked("telemetry"))?
        .map_err(io("collecting the demo trace"))?;
    Ok(DemoRun {
        trace,
        contact: plant.contact_summary(),
        timing,
    })
}

/// The closed-loop demo: plant and reference controller at the configured rate through the
/// config's speed profile, passive then controlled; plot and statistics to `out`.
pub fn demo(cfg: &Config, out: &std::path::Path, seconds: f64) -> Result<()> {
    crate::dispatch_modes!(cfg.model.modes, demo_n(cfg, out, seconds))
}

fn demo_n<const N: usize>(cfg: &Config, out: &std::path::Path, seconds: f64) -> Result<()> {
    let ticks = (seconds * cfg.hil.plant.rate_hz).round() as u64;
    let vcan = SocketCanBus::open(&cfg.hil.interface).is_ok();
    println!(
        "closed-loop demo: {} ticks at {:.0} Hz on {} ({}), passive then skyhook",
        ticks,
        cfg.hil.plant.rate_hz,
        if vcan {
            cfg.hil.interface.as_str()
        } else {
            "the in-process bus"
        },
        if vcan { "SocketCAN" } else { "no vcan0 here" }
    );
    let buses = || -> Result<(Box<dyn Bus>, Box<dyn Bus>)> {
        if vcan {
            let fd = cfg.hil.data_bitrate.is_some();
            Ok((
                open_bus(&cfg.hil.interface, fd)?,
                open_bus(&cfg.hil.interface, fd)?,
            ))
        } else {
            let (a, b) = InProcessBus::pair(1 << 16);
            Ok((Box::new(a), Box::new(b)))
        }
    };
    // The passive run keeps the controller's end open but silent.
    let (p, silent) = buses()?;
    let passive_run = demo_run::<N>(cfg, p, None, ticks)?;
    drop(silent);
    let (p, c) = buses()?;
    let active_run = demo_run::<N>(cfg, p, Some(c), ticks)?;
    let (passive, active) = (&passive_run.trace, &active_run.trace);
    let inch = crate::units::INCH;
    let series = |name: &str, t: &[(f64, f64)]| crate::report::plot::Series {
        name: name.to_string(),
        points: t
            .iter()
            .step_by(10)
            .map(|&(v, y)| (crate::units::to_mph(v), y / inch))
            .collect(),
        markers: false,
    };
    let chart = crate::report::plot::Chart {
        title: format!(
            "Closed loop at {:.0} Hz: collector displacement through the speed profile",
            cfg.hil.plant.rate_hz
        ),
        x_label: "speed (mph)".into(),
        y_label: "collector displacement (in)".into(),
        log_y: false,
        series: vec![
            series("passive (no controller)", passive),
            series("skyhook controller over CAN", active),
        ],
        bands: vec![],
    };
    let amp = |t: &[(f64, f64)]| t.iter().map(|x| x.1.abs()).fold(0.0, f64::max) / inch;
    let summary = format!(
        "# Closed-loop demo\n\nbus: {}\n\n| run | largest collector displacement | upper brush | timing |\n|---|---|---|---|\n| passive | {:.3} in | {} | {} |\n| skyhook | {:.3} in | {} | {} |\n",
        if vcan {
            cfg.hil.interface.as_str()
        } else {
            "in-process"
        },
        amp(passive),
        passive_run.contact[0],
        passive_run.timing.summary(),
        amp(active),
        active_run.contact[0],
        active_run.timing.summary()
    );
    crate::report::output::write_atomically(&out.join("demo.svg"), |w| {
        w.write_all(chart.to_svg().as_bytes())
    })
    .map_err(io(format!("writing {}", out.join("demo.svg").display())))?;
    crate::report::output::write_atomically(&out.join("summary.md"), |w| {
        w.write_all(summary.as_bytes())
    })
    .map_err(io(format!("writing {}", out.join("summary.md").display())))?;
    println!("{summary}\nwrote {}/demo.svg and summary.md", out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn notifier_sends_datagrams_to_the_socket() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("notify");
        let server = UnixDatagram::bind(&path).unwrap();
        let n = Notifier::to_path(&path).unwrap();
        n.notify("READY=1");
        n.notify("WATCHDOG=1");
        let mut buf = [0u8; 64];
        let k = server.recv(&mut buf).unwrap();
        assert_eq!(&buf[..k], b"READY=1");
        let k = server.recv(&mut buf).unwrap();
        assert_eq!(&buf[..k], b"WATCHDOG=1");
    }
}
