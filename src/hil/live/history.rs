//! The telemetry side: recent samples for the plots and the timing histograms.

use std::collections::VecDeque;
use std::sync::Arc;

use hdrhistogram::Histogram;
use serde::Serialize;

use super::Live;

/// Seconds of samples kept for the plots.
pub const HISTORY_SECONDS: f64 = 10.0;

/// Plot samples per second at most (the telemetry is decimated to this).
pub const HISTORY_RATE_HZ: f64 = 500.0;

/// One telemetry sample, as the dashboard plots it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Sample {
    /// Plant tick.
    pub tick: u64,
    /// Collector displacement, m.
    pub collector_disp: f64,
    /// Brush pressures (upper, lower), N.
    pub brush_pressure: [f64; 2],
    /// Damper force the last valid command asked for, N (0 when passive).
    pub commanded_force: f64,
    /// Damper force the actuator applied, N.
    pub applied_force: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// Wake-up latency, ns.
    pub latency_ns: u64,
    /// Compute time, ns.
    pub compute_ns: u64,
}

/// Feeds the dashboard history from the record ring (one sink on the telemetry thread).
pub struct LiveSink(pub Arc<Live>);

impl crate::hil::ring::RecordSink for LiveSink {
    fn record(&mut self, r: &crate::hil::rt::record::Record) -> std::io::Result<()> {
        if let crate::hil::rt::record::Record::Tick(t) = r {
            self.0.on_sample(&Sample {
                tick: t.tick,
                collector_disp: t.outputs.collector_disp,
                brush_pressure: t.outputs.brush_pressure,
                commanded_force: t.commanded_force,
                applied_force: t.applied.damper_force,
                speed: t.applied.speed,
                latency_ns: t.latency_ns,
                compute_ns: t.compute_ns,
            });
        }
        Ok(())
    }
}

/// What the telemetry side has seen: the recent samples and the timing histograms.
pub struct History {
    samples: VecDeque<Sample>,
    capacity: usize,
    every: u64,
    /// Wake-up latency over every sample seen, ns.
    pub latency: Histogram<u64>,
    /// Compute time over every sample seen, ns.
    pub compute: Histogram<u64>,
    /// Samples seen.
    pub seen: u64,
}

impl History {
    pub(super) fn new(rate_hz: f64) -> History {
        let every = (rate_hz / HISTORY_RATE_HZ).ceil().max(1.0) as u64;
        let capacity = (HISTORY_SECONDS * rate_hz / every as f64).ceil() as usize;
        let h = || Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds");
        History {
            samples: VecDeque::with_capacity(capacity),
            capacity,
            every,
            latency: h(),
            compute: h(),
            seen: 0,
        }
    }

    pub(super) fn push(&mut self, s: &Sample) {
        self.seen += 1;
        self.latency.saturating_record(s.latency_ns.max(1));
        self.compute.saturating_record(s.compute_ns.max(1));
        if s.tick.is_multiple_of(self.every) {
            if self.samples.len() == self.capacity {
                self.samples.pop_front();
            }
            self.samples.push_back(*s);
        }
    }

    /// Samples with a tick after `after`, oldest first.
    pub fn since(&self, after: u64) -> Vec<Sample> {
        let start = self.samples.partition_point(|s| s.tick <= after);
        self.samples.range(start..).copied().collect()
    }
}
