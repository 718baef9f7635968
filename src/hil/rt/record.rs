//! What the real-time loop pushes out, and its end of the wait-free ring: one
//! [`Record`] per tick plus every frame the loop received and sent.
//!
//! [`RecordTx::push`] is what the tick touches: a few atomic loads and one store; it
//! never blocks, never allocates and never makes a syscall (no futex: the consumer is
//! not woken, it polls). When the ring is full the record is dropped and counted by
//! kind; the counts end up in the summary and the recording's manifest. The ring is
//! made, and drained, by `hil::ring` on the non-real-time side.

use crate::can::Frame;
use crate::hil::rt::plant::Counters;
use crate::model::StepInputs;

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
    /// How far each brush is off its rail (upper, lower), m; zero while on.
    pub brush_gap: [f64; 2],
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
            brush_gap: o.brush_gap,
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

impl RecordTx {
    /// The producer end of a ring `hil::ring::ring` made.
    pub(crate) fn new(producer: rtrb::Producer<Record>) -> RecordTx {
        RecordTx {
            producer,
            dropped: Dropped::default(),
        }
    }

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
