//! The wait-free path out of the real-time loop: a single-producer single-consumer
//! ring ([`rtrb`]) of [`Record`]s — one per tick plus every frame the loop received
//! and sent — drained by a polling consumer thread.
//!
//! The producer side ([`RecordTx`]) is what the tick touches: `push` is a few
//! atomic loads and one store, never blocks, never allocates and never makes a
//! syscall (no futex: the consumer is not woken, it polls every
//! [`POLL_INTERVAL`]). When the ring is full the record is dropped and counted by
//! kind; the counts end up in the summary and the recording's manifest.
//!
//! The consumer side ([`RecordRx`], [`drain`]) runs on an ordinary thread and hands
//! each record, in push order, to a list of [`RecordSink`]s (telemetry log, CSV,
//! recorder, demo trace), which may block, allocate and write files.

use std::time::Duration;

use crate::can::Frame;
use crate::hil::rt::plant::Counters;
use crate::model::StepInputs;

/// How long the consumer sleeps when the ring is empty. At 1 kHz and ~5 records a
/// tick, 2 ms is ~10 records per poll: far below any sensible capacity.
pub const POLL_INTERVAL: Duration = Duration::from_millis(2);

/// Whether the loop received or sent a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Direction {
    /// Received by the plant (drained before the tick's step).
    #[serde(rename = "rx")]
    Rx,
    /// Sent by the plant after the tick's step.
    #[serde(rename = "tx")]
    Tx,
}

/// One frame the loop received or sent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameRecord {
    /// The tick that applied (rx) or produced (tx) it: the plant's tick count after
    /// that tick's step, the same number `PlantForces.Tick` carries.
    pub tick: u64,
    /// Loop clock when the loop handled it, ns (rx: the tick's wake-up; tx: after the sends).
    pub time_ns: u64,
    /// Received or sent.
    pub dir: Direction,
    /// `false` for a tx frame the bus would not take (queue full, counted in `tx_dropped`).
    pub sent: bool,
    /// The frame.
    pub frame: Frame,
}

/// One tick: timing, what the plant applied, what it computed, its counters.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TickRecord {
    /// Plant tick count after this tick's step (1 for the first tick).
    pub tick: u64,
    /// Loop clock at the wake-up, ns.
    pub wake_ns: u64,
    /// Wake-up latency, ns.
    pub latency_ns: u64,
    /// Compute time (read + step + write), ns.
    pub compute_ns: u64,
    /// Overruns so far (what the loop passed to `Plant::set_timing` after this tick).
    pub overruns: u64,
    /// Whether the overrun policy has tripped (the `fault` passed to `set_timing`).
    pub fault: bool,
    /// Commands stale (watchdog) after this tick.
    pub command_stale: bool,
    /// Force of the command in effect this tick, N (0 when passive, stale or in damping mode).
    pub commanded_force: f64,
    /// Active fault slots (bit mask; 0 without fault insertion).
    pub faults: u32,
    /// What the actuator applied: speed, damper force, brush damping.
    pub applied: StepInputs,
    /// Model outputs after the step.
    pub outputs: TickOutputs,
    /// The plant's counters after this tick.
    pub counters: Counters,
}

/// The model outputs a tick record carries (a copy of what `Outputs` has that
/// a reader of the per-tick table needs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TickOutputs {
    /// Collector displacement, m (positive down).
    pub collector_disp: f64,
    /// Collector velocity, m/s.
    pub collector_vel: f64,
    /// Collector acceleration, m/s².
    pub collector_acc: f64,
    /// Brush contact pressures (upper, lower), N.
    pub brush_pressure: [f64; 2],
    /// Rail displacement under the collector (upper, lower), m.
    pub rail_under: [f64; 2],
    /// Position within the span, 0..1.
    pub span_phase: f64,
    /// Vehicle position, m.
    pub position: f64,
}

impl From<&crate::model::Outputs> for TickOutputs {
    fn from(o: &crate::model::Outputs) -> TickOutputs {
        TickOutputs {
            collector_disp: o.collector_disp,
            collector_vel: o.collector_vel,
            collector_acc: o.collector_acc,
            brush_pressure: o.brush_pressure,
            rail_under: o.rail_under,
            span_phase: o.span_phase,
            position: o.position,
        }
    }
}

/// What travels through the ring.
// Unboxed on purpose: boxing the tick record would allocate in the tick. A slot is
// ~256 bytes, so the default 8192-slot ring is ~2 MiB, allocated once.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Record {
    /// A frame received or sent.
    Frame(FrameRecord),
    /// The end of a tick (after its frames).
    Tick(TickRecord),
}

/// Records dropped because the ring was full, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Dropped {
    /// Tick records.
    pub ticks: u64,
    /// Frame records.
    pub frames: u64,
}

impl Dropped {
    /// All dropped records.
    pub fn total(&self) -> u64 {
        self.ticks + self.frames
    }
}

/// The producer end, owned by the loop. `push` is wait-free and allocation-free.
pub struct RecordTx {
    producer: rtrb::Producer<Record>,
    dropped: Dropped,
}

/// The consumer end, owned by a non-real-time thread.
pub struct RecordRx {
    consumer: rtrb::Consumer<Record>,
}

/// A ring of `capacity` records (allocated here, once, before the loop starts).
pub fn ring(capacity: usize) -> (RecordTx, RecordRx) {
    let (mut producer, mut consumer) = rtrb::RingBuffer::new(capacity.max(1));
    // Write every slot once now: its pages are resident before the loop starts, so the
    // first pass of the tick through the ring takes no page fault.
    while producer.push(Record::Tick(TickRecord::default())).is_ok() {}
    while consumer.pop().is_ok() {}
    (
        RecordTx {
            producer,
            dropped: Dropped::default(),
        },
        RecordRx { consumer },
    )
}

impl RecordTx {
    /// Push one record; `false` (and counted) when the ring is full. Never blocks.
    #[inline]
    pub fn push(&mut self, r: Record) -> bool {
        match self.producer.push(r) {
            Ok(()) => true,
            Err(rtrb::PushError::Full(r)) => {
                match r {
                    Record::Tick(_) => self.dropped.ticks += 1,
                    Record::Frame(_) => self.dropped.frames += 1,
                }
                false
            }
        }
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> Dropped {
        self.dropped
    }

    /// Ring capacity, records.
    pub fn capacity(&self) -> usize {
        self.producer.buffer().capacity()
    }
}

impl RecordRx {
    /// The next record, if one is waiting.
    pub fn pop(&mut self) -> Option<Record> {
        self.consumer.pop().ok()
    }

    /// The producer is gone (the loop ended and dropped its [`RecordTx`]).
    pub fn is_abandoned(&self) -> bool {
        self.consumer.is_abandoned()
    }
}

/// Something that takes records off the ring on the consumer thread.
pub trait RecordSink: Send {
    /// One record, in the order the loop pushed them.
    fn record(&mut self, r: &Record) -> std::io::Result<()>;
    /// Called after every poll of the ring (whether or not it found records), at
    /// least every [`POLL_INTERVAL`]: a chance to flush on a timer. Default: nothing.
    fn idle(&mut self) -> std::io::Result<()> {
        Ok(())
    }
    /// Called once when the producer is gone and the ring is empty.
    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Drain the ring into `sinks` until the producer is gone and the ring is empty,
/// sleeping [`POLL_INTERVAL`] whenever it is empty; returns the records taken.
/// A sink's error stops that sink (its error is returned at the end) but not the
/// drain, so a full disk never backs up into the loop.
pub fn drain(mut rx: RecordRx, sinks: &mut [&mut dyn RecordSink]) -> std::io::Result<u64> {
    let mut n = 0u64;
    let mut failed: Vec<Option<std::io::Error>> = sinks.iter().map(|_| None).collect();
    loop {
        let mut batch = 0u64;
        while let Some(r) = rx.pop() {
            batch += 1;
            for (s, f) in sinks.iter_mut().zip(failed.iter_mut()) {
                if f.is_none()
                    && let Err(e) = s.record(&r)
                {
                    *f = Some(e);
                }
            }
            // Bound a batch so `idle` (periodic flushes) still runs under a steady stream.
            if batch >= 4096 {
                break;
            }
        }
        n += batch;
        for (s, f) in sinks.iter_mut().zip(failed.iter_mut()) {
            if f.is_none()
                && let Err(e) = s.idle()
            {
                *f = Some(e);
            }
        }
        if batch == 0 {
            // Abandoned is checked before the final empty check: records pushed just
            // before the producer went away are still taken.
            if rx.is_abandoned() {
                while let Some(r) = rx.pop() {
                    n += 1;
                    for (s, f) in sinks.iter_mut().zip(failed.iter_mut()) {
                        if f.is_none()
                            && let Err(e) = s.record(&r)
                        {
                            *f = Some(e);
                        }
                    }
                }
                break;
            }
            std::thread::sleep(POLL_INTERVAL);
        }
    }
    for (s, f) in sinks.iter_mut().zip(failed.iter_mut()) {
        if f.is_none()
            && let Err(e) = s.finish()
        {
            *f = Some(e);
        }
    }
    match failed.into_iter().flatten().next() {
        Some(e) => Err(e),
        None => Ok(n),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(n: u64) -> Record {
        Record::Tick(TickRecord {
            tick: n,
            wake_ns: 0,
            latency_ns: 0,
            compute_ns: 0,
            overruns: 0,
            fault: false,
            command_stale: false,
            commanded_force: 0.0,
            faults: 0,
            applied: StepInputs::passive(0.0),
            outputs: TickOutputs::default(),
            counters: Counters::default(),
        })
    }

    struct Collect(Vec<u64>);
    impl RecordSink for Collect {
        fn record(&mut self, r: &Record) -> std::io::Result<()> {
            if let Record::Tick(t) = r {
                self.0.push(t.tick);
            }
            Ok(())
        }
    }

    #[test]
    fn a_full_ring_drops_and_counts_by_kind_without_blocking() {
        let (mut tx, rx) = ring(3);
        assert!(tx.push(tick(1)));
        assert!(tx.push(tick(2)));
        assert!(tx.push(tick(3)));
        assert!(!tx.push(tick(4)));
        let f = FrameRecord {
            tick: 4,
            time_ns: 0,
            dir: Direction::Tx,
            sent: true,
            frame: Frame::new(0x100, [0; 8]),
        };
        assert!(!tx.push(Record::Frame(f)));
        assert_eq!(
            tx.dropped(),
            Dropped {
                ticks: 1,
                frames: 1
            }
        );
        drop(tx);
        let mut c = Collect(vec![]);
        assert_eq!(drain(rx, &mut [&mut c]).unwrap(), 3);
        assert_eq!(c.0, vec![1, 2, 3]);
    }

    #[test]
    fn the_consumer_takes_everything_pushed_before_the_producer_left() {
        let (mut tx, rx) = ring(64);
        let t = std::thread::spawn(move || {
            let mut c = Collect(vec![]);
            drain(rx, &mut [&mut c]).unwrap();
            c.0
        });
        let mut pushed = vec![];
        for n in 1..=10_000 {
            if tx.push(tick(n)) {
                pushed.push(n);
            }
            if n % 50 == 0 {
                std::thread::yield_now();
            }
        }
        drop(tx);
        assert_eq!(t.join().unwrap(), pushed);
    }
}
