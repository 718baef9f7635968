//! The real-time executive: `read → update → write` at absolute deadlines.
//!
//! The loop only moves data between the bus and the plant. Each tick: sleep to the
//! deadline, drain received frames (non-blocking), step the plant, send its
//! frames, record timing, push every received and sent frame and one tick record
//! into the wait-free ring (`hil::ring`; dropped and counted when it is full). `next += period`; a missed deadline is counted as an overrun
//! and the schedule re-phases to the next future tick, with no catch-up burst.
//! The clock is a trait so tests run the same loop on simulated time.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use hdrhistogram::Histogram;

use crate::can::{Bus, BusError};
use crate::hil::plant::Plant;
use crate::hil::ring::{Direction, FrameRecord, Record, RecordTx, TickOutputs, TickRecord};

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

/// Monotonic time in nanoseconds since an arbitrary origin.
pub type Nanos = u64;

/// A monotonic clock that can sleep until an absolute time.
pub trait Clock {
    /// Now.
    fn now(&mut self) -> Nanos;
    /// Sleep until `deadline` (absolute); returns at once if it has passed.
    fn sleep_until(&mut self, deadline: Nanos);
}

/// `CLOCK_MONOTONIC` with `clock_nanosleep(TIMER_ABSTIME)`.
#[derive(Debug, Default)]
pub struct MonotonicClock;

fn timespec(ns: Nanos) -> libc::timespec {
    libc::timespec {
        tv_sec: (ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (ns % 1_000_000_000) as libc::c_long,
    }
}

impl Clock for MonotonicClock {
    fn now(&mut self) -> Nanos {
        let mut ts = timespec(0);
        // SAFETY: valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
        unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
        ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
    }

    fn sleep_until(&mut self, deadline: Nanos) {
        let ts = timespec(deadline);
        loop {
            // SAFETY: valid timespec; a null remainder is allowed with TIMER_ABSTIME.
            let r = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                )
            };
            if r != libc::EINTR {
                return;
            }
        }
    }
}

/// Simulated time for tests: sleeping jumps to the deadline, and the tick's work
/// takes `compute(tick)` ns — the first reading after a wake is the wake time,
/// later readings include the work.
pub struct SimClock {
    now: Nanos,
    ticks: u64,
    pending: Nanos,
    compute: Box<dyn FnMut(u64) -> Nanos + Send>,
}

impl SimClock {
    /// Start at `t = 0` with a compute-time model (ns per tick, by tick index).
    pub fn new(compute: impl FnMut(u64) -> Nanos + Send + 'static) -> SimClock {
        SimClock {
            now: 0,
            ticks: 0,
            pending: 0,
            compute: Box::new(compute),
        }
    }
}

impl Clock for SimClock {
    fn now(&mut self) -> Nanos {
        let t = self.now;
        self.now += std::mem::take(&mut self.pending);
        t
    }

    fn sleep_until(&mut self, deadline: Nanos) {
        self.now = self.now.max(deadline);
        self.pending = (self.compute)(self.ticks);
        self.ticks += 1;
    }
}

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
    /// Frames received.
    pub rx_frames: u64,
}

impl Timing {
    fn new() -> Timing {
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
        }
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

/// Run the loop until `stop` is set or `max_ticks` ticks are done.
pub fn run_loop<const N: usize>(
    plant: &mut Plant<N>,
    bus: &mut dyn Bus,
    clock: &mut dyn Clock,
    params: LoopParams,
    stop: &AtomicBool,
    mut telemetry: Option<&mut RecordTx>,
    hook: &mut dyn TickHook,
) -> Result<Timing, LoopError> {
    let mut timing = Timing::new();
    let period = params.period_ns;
    let mut next = clock.now() + period;
    // Overrun times within the policy window (fixed capacity, no allocation in the loop).
    let mut recent: std::collections::VecDeque<u64> =
        std::collections::VecDeque::with_capacity(match params.overrun {
            OverrunPolicy::Fault { count, .. } => count as usize + 1,
            OverrunPolicy::Continue => 0,
        });
    let mut fault = false;
    while !stop.load(Ordering::Relaxed) && params.max_ticks.is_none_or(|m| plant.ticks() < m) {
        clock.sleep_until(next);
        let wake = clock.now();
        let latency = wake.saturating_sub(next);
        // read
        while let Some(f) = bus.try_recv()? {
            timing.rx_frames += 1;
            plant.on_frame(&f);
            if let Some(tx) = telemetry.as_deref_mut() {
                tx.push(Record::Frame(FrameRecord {
                    tick: plant.ticks() + 1,
                    time_ns: wake,
                    dir: Direction::Rx,
                    sent: true,
                    frame: f,
                }));
            }
        }
        // update
        let frames = plant.tick();
        // write
        let mut sent = [true; 4];
        for (f, ok) in frames.iter().zip(sent.iter_mut()) {
            if !bus.send(f)? {
                timing.tx_dropped += 1;
                *ok = false;
            }
        }
        let done = clock.now();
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
        let compute = done.saturating_sub(wake);
        timing.latency.saturating_record(latency.max(1));
        timing.compute.saturating_record(compute.max(1));
        next += period;
        if done > next {
            // Missed: count it and re-phase to the next future deadline, no catch-up burst.
            timing.overruns += 1;
            let behind = (done - next) / period + 1;
            timing.skipped_ticks += behind;
            next += behind * period;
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
        if let Some(tx) = telemetry.as_deref_mut() {
            tx.push(Record::Tick(TickRecord {
                tick: plant.ticks(),
                wake_ns: wake,
                latency_ns: latency,
                compute_ns: compute,
                overruns: timing.overruns,
                fault,
                command_stale: plant.command_stale(),
                commanded_force: plant.commanded_force(),
                faults: 0,
                applied: plant.applied(),
                outputs: TickOutputs::from(plant.outputs()),
                counters: *plant.counters(),
            }));
            timing.telemetry_dropped = tx.dropped().total();
        }
        hook.after_tick(plant.ticks(), &timing);
    }
    Ok(timing)
}

/// A stop flag set by SIGINT/SIGTERM.
pub fn stop_on_signal() -> Result<Arc<AtomicBool>, ctrlc::Error> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))?;
    Ok(stop)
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
