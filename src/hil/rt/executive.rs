//! The real-time executive: `read → update → write` at absolute deadlines.
//!
//! The loop only moves data between the bus and the plant. Each tick: sleep to the
//! deadline, drain received frames (non-blocking), step the plant, send its
//! frames, record timing, push every received and sent frame and one tick record
//! into the wait-free ring ([`record`](super::record); dropped and counted when it is full). `next += period`; a missed deadline is counted as an overrun
//! and the schedule re-phases to the next future tick, with no catch-up burst.
//! Pacing is the shared [`Pacer`]; the ticks skipped by re-phasing are handed to the
//! plant's watchdog (it measures wall time). The clock is a trait so tests run the same
//! loop on simulated time.
//!
//! A bus error does not end the run: the loop counts it, the plant goes passive
//! (`State = BusDown`) and keeps its state, and the bus is reopened with backoff
//! (100 ms doubling to 2 s) until it works; then I/O resumes. Only in that state does
//! the loop make calls other than the bus's send/receive and the clock (the reopen).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use hdrhistogram::Histogram;

use super::plant::Plant;
use crate::can::{Bus, BusError, BusStats};

use super::clock::{Clock, Nanos};
use super::pacer::Pacer;
use super::record::{Direction, FrameRecord, Record, RecordTx, TickOutputs, TickRecord};
use super::roundtrip::RoundTrip;

/// What to do when the loop misses deadlines.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum OverrunPolicy {
    /// Count and carry on.
    Continue,
    /// Fault (passive damper, `State = Fault`) after `count` overruns within `window_ticks`.
    Fault {
        /// Overruns that trip the fault.
        count: u32,
        /// Window, ticks.
        window_ticks: u64,
    },
}
use super::link::LoopLink;

/// Timing statistics of a run.
#[derive(Clone, Debug)]
pub struct Timing {
    /// Wake-up latency, ns.
    pub latency: Histogram<u64>,
    /// Compute time per tick, ns.
    pub compute: Histogram<u64>,
    /// Missed deadlines.
    pub overruns: u64,
    /// Ticks skipped by re-phasing after overruns.
    pub skipped_ticks: u64,
    /// Telemetry records (ticks and frames) dropped because the ring was full.
    pub telemetry_dropped: u64,
    /// Frames the bus would not take (queue full).
    pub tx_dropped: u64,
    /// Frames received and handed to the plant.
    pub rx_frames: u64,
    /// Frames the bus received but did not hand on (by kind), and kernel drops.
    pub bus: BusStats,
    /// Times the bus failed while up (each starts an outage).
    pub bus_outages: u64,
    /// Successful reopens after an outage.
    pub bus_reconnects: u64,
    /// Reopen attempts that failed.
    pub bus_reopen_failures: u64,
    /// Ticks run with the bus down (passive).
    pub bus_down_ticks: u64,
    /// Frames not sent because the bus was down.
    pub tx_bus_down: u64,
    /// OS error number of the last bus error (0: none).
    pub last_bus_errno: i32,
    /// `PlantForces` out to the `DamperCommand` echoing its tick taken (see [`RoundTrip`]).
    pub round_trip: RoundTrip,
}

/// Overruns or skipped ticks beyond this share of the ticks (0.1 %) make a run's
/// results not real-time faithful, and every summary says so.
pub const HEALTH_THRESHOLD: f64 = 1e-3;

impl Timing {
    /// Empty statistics (histograms allocated here, once, before a loop).
    pub(crate) fn new() -> Timing {
        // 1 ns .. 10 s, 3 significant digits: allocated once, before the loop.
        let h = || Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds");
        Timing {
            latency: h(),
            compute: h(),
            overruns: 0,
            skipped_ticks: 0,
            telemetry_dropped: 0,
            tx_dropped: 0,
            rx_frames: 0,
            bus: BusStats::default(),
            bus_outages: 0,
            bus_reconnects: 0,
            bus_reopen_failures: 0,
            bus_down_ticks: 0,
            tx_bus_down: 0,
            last_bus_errno: 0,
            round_trip: RoundTrip::new(),
        }
    }
    /// A warning when overruns or skipped ticks exceed [`HEALTH_THRESHOLD`] of `ticks`:
    /// the plant then ran slower than wall time and its results may not be real-time
    /// faithful.
    pub fn health_warning(&self, ticks: u64) -> Option<String> {
        let n = ticks.max(1) as f64;
        let (o, s) = (self.overruns as f64 / n, self.skipped_ticks as f64 / n);
        (o > HEALTH_THRESHOLD || s > HEALTH_THRESHOLD).then(|| {
            format!(
                "WARNING: {} overruns ({:.2} %) and {} skipped ticks ({:.2} %) in {ticks} ticks \
                 (threshold {:.1} %): the results may not be real-time faithful",
                self.overruns,
                100.0 * o,
                self.skipped_ticks,
                100.0 * s,
                100.0 * HEALTH_THRESHOLD
            )
        })
    }

    /// The bus's story in one line: outages, reconnects, passive ticks, the last error.
    pub fn bus_summary(&self) -> String {
        let last = if self.last_bus_errno != 0 {
            format!(
                " (last error: {})",
                std::io::Error::from_raw_os_error(self.last_bus_errno)
            )
        } else {
            String::new()
        };
        format!(
            "bus: {} outage(s), {} reconnect(s), {} failed reopen(s), {} tick(s) passive with the bus down, \
             {} frame(s) not sent while down{last}",
            self.bus_outages,
            self.bus_reconnects,
            self.bus_reopen_failures,
            self.bus_down_ticks,
            self.tx_bus_down
        )
    }

    /// One line: percentiles in µs and counters.
    pub fn summary(&self) -> String {
        let us = |h: &Histogram<u64>, q: f64| h.value_at_quantile(q) as f64 / 1e3;
        format!(
            "latency p50 {:.1} µs p99 {:.1} µs max {:.1} µs; compute p50 {:.1} µs p99 {:.1} µs max {:.1} µs; \
             overruns {}, skipped ticks {}, telemetry dropped {}, tx dropped {}, rx frames {}",
            us(&self.latency, 0.5),
            us(&self.latency, 0.99),
            self.latency.max() as f64 / 1e3,
            us(&self.compute, 0.5),
            us(&self.compute, 0.99),
            self.compute.max() as f64 / 1e3,
            self.overruns,
            self.skipped_ticks,
            self.telemetry_dropped,
            self.tx_dropped,
            self.rx_frames
        )
    }
}

/// Why the loop stopped.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The model state went non-finite: the plant sent `State = Fault` and stopped.
    #[error(
        "the plant state went non-finite at tick {tick}: the loop stopped with PlantStatus.State = Fault (parameters outside what the model can integrate?)"
    )]
    Diverged {
        /// Plant tick.
        tick: u64,
    },
}

/// Loop settings.
#[derive(Clone, Copy, Debug)]
pub struct LoopParams {
    /// Tick period, ns.
    pub period_ns: u64,
    /// Overrun policy.
    pub overrun: OverrunPolicy,
    /// Stop after this many ticks (`None`: until `stop` is set).
    pub max_ticks: Option<u64>,
}

/// Called once per tick, after the plant's frames are sent (e.g. systemd watchdog pings,
/// tied to loop progress). Must not block.
pub trait TickHook {
    /// After tick `tick`.
    fn after_tick(&mut self, tick: u64, timing: &Timing);
}

impl TickHook for () {
    fn after_tick(&mut self, _: u64, _: &Timing) {}
}

/// First wait before reopening a failed bus, and the longest (the wait doubles).
const REOPEN_FIRST_NS: Nanos = 100_000_000;
const REOPEN_MAX_NS: Nanos = 2_000_000_000;
/// The kernel's drop count is read every this many ticks (a `getsockopt` on the bus).
const STATS_EVERY_TICKS: u64 = 256;

/// A bus as a loop tracks it: up, or down with the time of the next reopen; counts
/// outages, reconnects and failed reopens. Shared by the plant's loop, the reference
/// controller and the profile replayer.
#[derive(Clone, Debug)]
pub struct BusLink {
    down: bool,
    retry_at: Nanos,
    backoff: Nanos,
    /// Times the bus failed while up.
    pub outages: u64,
    /// Successful reopens.
    pub reconnects: u64,
    /// Failed reopens.
    pub reopen_failures: u64,
    /// OS error number of the last error (0: none).
    pub last_errno: i32,
}

impl Default for BusLink {
    fn default() -> BusLink {
        BusLink {
            down: false,
            retry_at: 0,
            backoff: REOPEN_FIRST_NS,
            outages: 0,
            reconnects: 0,
            reopen_failures: 0,
            last_errno: 0,
        }
    }
}

impl BusLink {
    /// Whether the bus is down.
    pub fn is_down(&self) -> bool {
        self.down
    }

    /// The bus failed at `now`: down, next reopen after the backoff.
    pub fn fail(&mut self, e: &BusError, now: Nanos) {
        self.last_errno = e.errno();
        if !self.down {
            self.outages += 1;
            self.down = true;
            self.backoff = REOPEN_FIRST_NS;
        }
        self.retry_at = now + self.backoff;
        self.backoff = (self.backoff * 2).min(REOPEN_MAX_NS);
    }

    /// If the bus is down and its reopen is due, try it; `true` when the bus is up after.
    pub fn revive(&mut self, bus: &mut dyn Bus, now: Nanos) -> bool {
        if self.down && now >= self.retry_at {
            match bus.reopen() {
                Ok(()) => {
                    self.down = false;
                    self.reconnects += 1;
                }
                Err(e) => {
                    self.reopen_failures += 1;
                    self.fail(&e, now);
                }
            }
        }
        !self.down
    }

    fn copy_to(&self, t: &mut Timing) {
        t.bus_outages = self.outages;
        t.bus_reconnects = self.reconnects;
        t.bus_reopen_failures = self.reopen_failures;
        t.last_bus_errno = self.last_errno;
    }
}

/// Run the loop until `stop` is set or `max_ticks` ticks are done.
// The loop's collaborators are passed one by one so each stays optional and visible at the call.
#[allow(clippy::too_many_arguments)]
pub fn run_loop(
    plant: &mut Plant,
    bus: &mut dyn Bus,
    clock: &mut dyn Clock,
    params: LoopParams,
    stop: &AtomicBool,
    mut telemetry: Option<&mut RecordTx>,
    hook: &mut dyn TickHook,
    mut live: Option<&mut LoopLink>,
) -> Result<Timing, LoopError> {
    let mut timing = Timing::new();
    let mut pacer = Pacer::new(params.period_ns, clock.now() + params.period_ns);
    // Overrun times within the policy window (fixed capacity, no allocation in the loop).
    let mut recent: std::collections::VecDeque<u64> =
        std::collections::VecDeque::with_capacity(match params.overrun {
            OverrunPolicy::Fault { count, .. } => count as usize + 1,
            OverrunPolicy::Continue => 0,
        });
    let mut fault = false;
    let mut bus_link = BusLink::default();
    let forces_id = plant.ids().plant_forces;
    while !stop.load(Ordering::Relaxed) && params.max_ticks.is_none_or(|m| plant.ticks() < m) {
        let wake = pacer.wait(clock);
        // Live requests take effect at the tick boundary.
        if let Some(l) = live.as_deref_mut() {
            l.poll(plant);
        }
        // read (a failed bus is first reopened, with backoff)
        if bus_link.revive(bus, wake.at) {
            loop {
                match bus.try_recv() {
                    Ok(Some(f)) => {
                        timing.rx_frames += 1;
                        if let Some(l) = live.as_deref_mut() {
                            l.on_received(f.id);
                        }
                        plant.on_frame(&f);
                        if let Some(c) = plant.take_accepted() {
                            timing.round_trip.taken(c, wake.at, plant.ticks() + 1);
                        }
                        if let Some(tx) = telemetry.as_deref_mut() {
                            tx.push(Record::Frame(FrameRecord {
                                tick: plant.ticks() + 1,
                                time_ns: wake.at,
                                dir: Direction::Rx,
                                sent: true,
                                frame: f,
                            }));
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        bus_link.fail(&e, wake.at);
                        break;
                    }
                }
            }
        }
        // update
        plant.set_bus_state(bus_link.is_down(), bus_link.outages, bus_link.last_errno);
        let frames = plant.tick();
        // write
        let mut sent = [false; super::plant::TICK_FRAMES];
        if bus_link.is_down() {
            timing.bus_down_ticks += 1;
            timing.tx_bus_down += frames.iter().count() as u64;
        } else {
            for (f, ok) in frames.iter().zip(sent.iter_mut()) {
                match bus.send(f) {
                    Ok(true) => *ok = true,
                    Ok(false) => timing.tx_dropped += 1,
                    Err(e) => {
                        bus_link.fail(&e, wake.at);
                        break;
                    }
                }
                if let Some(l) = live.as_deref_mut() {
                    l.on_sent(f.id, *ok);
                }
            }
        }
        bus_link.copy_to(&mut timing);
        if plant.ticks().is_multiple_of(STATS_EVERY_TICKS) {
            bus.refresh_stats();
        }
        let done = clock.now();
        for (f, ok) in frames.iter().zip(sent) {
            if ok && f.id == forces_id {
                let tick = crate::can::decode(crate::can::signal::TICK, &f.data) as u64;
                timing.round_trip.sent(tick, done);
            }
        }
        if let Some(tx) = telemetry.as_deref_mut() {
            for (f, ok) in frames.iter().zip(sent) {
                tx.push(Record::Frame(FrameRecord {
                    tick: plant.ticks(),
                    time_ns: done,
                    dir: Direction::Tx,
                    sent: ok,
                    frame: *f,
                }));
            }
        }
        let compute = done.saturating_sub(wake.at);
        timing.latency.saturating_record(wake.latency.max(1));
        timing.compute.saturating_record(compute.max(1));
        if let Some(behind) = pacer.advance(done) {
            // Missed: counted and re-phased by the pacer; the watchdog counts the gap.
            timing.overruns = pacer.overruns();
            timing.skipped_ticks = pacer.skipped();
            plant.skip_ticks(behind);
            if let OverrunPolicy::Fault {
                count,
                window_ticks,
            } = params.overrun
            {
                let t = plant.ticks();
                if recent.len() == count as usize {
                    recent.pop_front();
                }
                recent.push_back(t);
                if recent.len() == count as usize && t - recent[0] <= window_ticks {
                    fault = true;
                }
            }
        }
        plant.set_timing(timing.overruns, fault);
        if let Some(l) = live.as_deref_mut() {
            l.publish(plant, timing.overruns, timing.skipped_ticks, fault);
        }
        if let Some(tx) = telemetry.as_deref_mut() {
            tx.push(Record::Tick(TickRecord {
                tick: plant.ticks(),
                wake_ns: wake.at,
                latency_ns: wake.latency,
                compute_ns: compute,
                overruns: timing.overruns,
                fault,
                command_stale: plant.command_stale(),
                commanded_force: plant.commanded_force(),
                faults: plant.faults().active_slots(),
                applied: plant.applied(),
                outputs: TickOutputs::from(plant.outputs()),
                counters: *plant.counters(),
            }));
            timing.telemetry_dropped = tx.dropped().total();
        }
        hook.after_tick(plant.ticks(), &timing);
        if let Some(tick) = plant.diverged_at() {
            // Its status frame (State = Fault) is out and recorded; nothing more is sent.
            return Err(LoopError::Diverged { tick });
        }
    }
    bus.refresh_stats();
    timing.bus = bus.stats();
    bus_link.copy_to(&mut timing);
    if let Some(l) = live {
        l.finish();
    }
    Ok(timing)
}

/// Ask for SCHED_FIFO, mlockall and CPU affinity for the calling thread; returns one
/// warning per request the OS refused (the loop runs anyway).
pub fn apply_rt_options(
    fifo_priority: Option<i32>,
    mlockall: bool,
    cpu: Option<usize>,
) -> Vec<String> {
    let mut warnings = Vec::new();
    if mlockall {
        // SAFETY: plain syscall with flag constants.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            warnings.push(format!(
                "mlockall refused: {} (raise LimitMEMLOCK)",
                std::io::Error::last_os_error()
            ));
        }
    }
    if let Some(cpu) = cpu {
        // SAFETY: cpu_set_t is plain data; CPU_SET stays in bounds for cpu < CPU_SETSIZE.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            if cpu < libc::CPU_SETSIZE as usize {
                libc::CPU_SET(cpu, &mut set);
            }
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                warnings.push(format!(
                    "CPU affinity to {cpu} refused: {}",
                    std::io::Error::last_os_error()
                ));
            }
        }
    }
    if let Some(p) = fifo_priority {
        let param = libc::sched_param { sched_priority: p };
        // SAFETY: valid sched_param for the calling thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            warnings.push(format!(
                "SCHED_FIFO priority {p} refused: {} (needs CAP_SYS_NICE or LimitRTPRIO)",
                std::io::Error::last_os_error()
            ));
        }
    }
    warnings
}

/// A period in ns from a rate in Hz.
pub fn period_ns(rate_hz: f64) -> u64 {
    Duration::from_secs_f64(1.0 / rate_hz).as_nanos() as u64
}
