//! The judge's side of the ring: one sample per tick record, the progress reports, the
//! lock-step back-pressure; and the offline re-run of recorded frames.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use super::super::Scenario;
use super::super::judge::TickSample;
use crate::can::Frame;
use crate::hil::ring::RecordSink;
use crate::hil::rt::record::{Record, TickRecord};
use crate::hil::rt::{self, TickHook, Timing};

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

/// Lock-step: ticks the loop may run ahead of the consumer before it waits (a slot of the
/// ring per frame and per tick, about 6 per tick, so this keeps the ring under half full).
pub(super) const LOCKSTEP_AHEAD: u64 = 4096;

/// Lock-step back-pressure: on simulated time the loop may wait for the consumer, so no
/// record is dropped however slowly the consumer thread is scheduled.
pub(super) struct Backpressure<'a> {
    pub(super) consumed: &'a AtomicU64,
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
pub(super) struct SampleSink<'a> {
    pub(super) rate: f64,
    pub(super) ticks: u64,
    pub(super) name: String,
    pub(super) duration: f64,
    pub(super) started: Instant,
    pub(super) out: Vec<TickSample>,
    pub(super) max_disp: f64,
    pub(super) last_report: Instant,
    pub(super) progress: Option<ProgressFn<'a>>,
    pub(super) consumed: &'a AtomicU64,
}

impl<'a> SampleSink<'a> {
    /// The judge's sink for a run of `sc` at `rate`; stores the last tick taken in `consumed`.
    pub(super) fn new(
        sc: &crate::scenario::Scenario,
        rate: f64,
        progress: Option<ProgressFn<'a>>,
        consumed: &'a AtomicU64,
    ) -> SampleSink<'a> {
        let ticks = sc.ticks();
        SampleSink {
            rate,
            ticks,
            name: sc.name.clone(),
            duration: sc.duration,
            started: Instant::now(),
            out: Vec::with_capacity(ticks as usize),
            max_disp: 0.0,
            last_report: Instant::now(),
            progress,
            consumed,
        }
    }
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

/// Re-run the plant offline on recorded received frames (`rx_log` as a lock-step run
/// gives it) for `ticks` ticks: the samples a loop with no timing effects produces.
pub fn replay_frames(sc: &Scenario, rx_log: &[(u64, Frame)], ticks: u64) -> Vec<TickSample> {
    let h = &sc.config.hil;
    // Built and checked when the scenario ran, so it fits this plant.
    let Ok(mut plant) = sc.config.setup().plant() else {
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
