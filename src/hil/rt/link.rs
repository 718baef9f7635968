//! The loop's end of the live link: requests in, outcomes out, counters published.
//!
//! Two rtrb single-producer single-consumer rings join the loop to the non-real-time
//! side: [`Action`]s in, [`Outcome`]s out. The loop polls once per tick at the tick
//! boundary and never blocks: pops are wait-free, and an action is only taken when
//! the outcome ring has room for its answer, so an outcome (which may own the
//! replaced parameters) is never dropped — and so never freed — on the loop thread.
//! Counters leave through [`LiveStats`], plain atomics stored with `Relaxed` once
//! per tick; readers get each counter exact, the set of them at most one tick apart.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use super::fault_engine::FaultSlot;
pub use super::plant::LiveParams;
use super::plant::{COUNTER_COUNT, Counters, Plant, SpeedOverride};
use crate::hil::fault::{FaultSpec, status_bits};

/// Requests in flight between the non-real-time side and the loop.
pub const RING_CAPACITY: usize = 64;

/// Most actions applied in one tick (bounds the work a burst of requests adds to a tick).
pub const ACTIONS_PER_TICK: usize = 4;

/// One request for the loop, applied at a tick boundary.
#[derive(Debug)]
pub enum Action {
    /// Nothing: answers with the tick (marks, recording start/stop).
    Ping,
    /// Switch the speed source or set the speed.
    Speed(SpeedOverride),
    /// Swap in new (validated) parameters; the old ones come back in the outcome.
    Params(Box<LiveParams>),
    /// Start a (checked) fault from this tick, for this many ticks or until stopped.
    FaultStart {
        /// What it does.
        spec: FaultSpec,
        /// Ticks (`None`: until stopped or the run ends).
        duration_ticks: Option<u64>,
    },
    /// Stop the fault in this slot (`None`: every fault) from this tick.
    FaultStop(Option<FaultSlot>),
}

/// The loop's answer to one [`Action`].
#[derive(Debug)]
pub enum Outcome {
    /// Done; in effect from tick `tick + 1`.
    Applied {
        /// `Plant::ticks()` when applied.
        tick: u64,
    },
    /// Parameters swapped; `old` is dropped by the receiver, not by the loop.
    Swapped {
        /// `Plant::ticks()` when applied.
        tick: u64,
        /// The parameters that were in force.
        old: Box<LiveParams>,
    },
    /// A fault start taken (its slot) or refused (why).
    FaultStarted {
        /// `Plant::ticks()` when applied: the fault is active from this tick's step.
        tick: u64,
        /// The engine slot, or why no slot was given.
        slot: Result<FaultSlot, &'static str>,
    },
    /// A fault stop applied.
    FaultStopped {
        /// `Plant::ticks()` when applied.
        tick: u64,
        /// Whether there was a fault to stop (always `true` for all).
        stopped: bool,
    },
}

impl Outcome {
    /// The tick at which the action was applied.
    pub fn tick(&self) -> u64 {
        match self {
            Outcome::Applied { tick }
            | Outcome::Swapped { tick, .. }
            | Outcome::FaultStarted { tick, .. }
            | Outcome::FaultStopped { tick, .. } => *tick,
        }
    }
}

/// Apply one action to the plant (the loop calls it at a tick boundary; a replay calls it
/// before the recorded tick). No allocation: the old parameters move into the outcome.
pub fn apply(plant: &mut Plant, action: Action) -> Outcome {
    let tick = plant.ticks();
    match action {
        Action::Ping => Outcome::Applied { tick },
        Action::Speed(s) => {
            plant.set_speed_override(s);
            Outcome::Applied { tick }
        }
        Action::Params(mut p) => {
            plant.swap_live_params(&mut p);
            Outcome::Swapped { tick, old: p }
        }
        Action::FaultStart {
            spec,
            duration_ticks,
        } => Outcome::FaultStarted {
            tick,
            slot: plant.start_fault(spec, duration_ticks),
        },
        Action::FaultStop(Some(slot)) => Outcome::FaultStopped {
            tick,
            stopped: plant.stop_fault(slot),
        },
        Action::FaultStop(None) => {
            plant.stop_all_faults();
            Outcome::FaultStopped {
                tick,
                stopped: true,
            }
        }
    }
}

/// Plant messages counted per message, in this order.
pub const TX_MESSAGES: [&str; 5] = [
    "PlantForces",
    "PlantMotion",
    "PlantRails",
    "PlantStatus",
    "PlantContact",
];
/// Received frames counted per kind, in this order.
pub const RX_KINDS: [&str; 4] = ["DamperCommand", "SpeedCommand", "VehicleMotion", "other"];

/// Counters and state the loop publishes once per tick (atomics: readers never lock).
#[derive(Debug, Default)]
pub struct LiveStats {
    /// Ticks done.
    pub ticks: AtomicU64,
    /// Missed deadlines.
    pub overruns: AtomicU64,
    /// Ticks skipped by re-phasing.
    pub skipped_ticks: AtomicU64,
    /// Frames sent per plant message ([`TX_MESSAGES`]).
    pub tx: [AtomicU64; 5],
    /// Frames the bus would not take, per plant message.
    pub tx_dropped: [AtomicU64; 5],
    /// Frames received per kind ([`RX_KINDS`]).
    pub rx: [AtomicU64; 4],
    /// Every plant counter, in [`super::plant::COUNTERS`] order (as [`Counters::values`] carries them).
    pub counters: [AtomicU64; COUNTER_COUNT],
    /// Commands stale: 1 while the plant runs passive for want of commands.
    pub command_stale: AtomicU64,
    /// Overrun policy tripped: 1 in the fault state.
    pub overrun_fault: AtomicU64,
    /// Speed of the last tick, m/s, as `f64::to_bits`.
    pub speed_bits: AtomicU64,
    /// Speed source: 0 config, 1 bus, 2 constant.
    pub speed_source: AtomicU64,
    /// Loop running: 1 from the first tick until the loop returns.
    pub running: AtomicU64,
    /// Active fault slots in the last tick (bit mask).
    pub fault_slots: AtomicU64,
    /// `PlantStatus` fault bits of the last tick: 1 frames, 2 signal, 4 actuator, 8 rail.
    pub fault_bits: AtomicU64,
    /// Output frames the faults dropped.
    pub fault_tx_dropped: AtomicU64,
    /// Received frames the faults discarded.
    pub fault_rx_dropped: AtomicU64,
    /// Fault starts (timeline and live).
    pub fault_starts: AtomicU64,
}

impl LiveStats {
    /// Last published speed, m/s.
    pub fn speed(&self) -> f64 {
        f64::from_bits(self.speed_bits.load(Ordering::Relaxed))
    }

    /// Store every plant counter (Relaxed, no lock, no allocation).
    pub fn store_counters(&self, c: &Counters) {
        for (a, (_, v)) in self.counters.iter().zip(c.values()) {
            a.store(v, Ordering::Relaxed);
        }
    }

    /// The last published plant counters.
    pub fn counters(&self) -> Counters {
        Counters::from_values(&self.counters.each_ref().map(|a| a.load(Ordering::Relaxed)))
    }
}

/// The loop's end: owned by the loop thread.
pub struct LoopLink {
    actions: rtrb::Consumer<(u64, Action)>,
    outcomes: rtrb::Producer<(u64, Outcome)>,
    stats: Arc<LiveStats>,
    tx: [u64; 5],
    tx_dropped: [u64; 5],
    rx: [u64; 4],
    /// The plant's message ids, in [`TX_MESSAGES`] order.
    tx_ids: [u16; 5],
    /// The ids received, in [`RX_KINDS`] order (but "other").
    rx_ids: [u16; 3],
}

/// The non-real-time end of the rings (wrapped by `Live`, one request in flight at a time).
pub struct LinkClient {
    actions: rtrb::Producer<(u64, Action)>,
    outcomes: rtrb::Consumer<(u64, Outcome)>,
    pub(crate) seq: u64,
}

impl LinkClient {
    /// Queue an action with a sequence number; gives it back when the ring is full.
    pub fn push(&mut self, seq: u64, a: Action) -> Result<(), Action> {
        self.actions
            .push((seq, a))
            .map_err(|rtrb::PushError::Full(x)| x.1)
    }

    /// The next outcome, if the loop has answered.
    pub fn pop(&mut self) -> Option<(u64, Outcome)> {
        self.outcomes.pop().ok()
    }
}

/// A new link: the loop's end, the client end, and the shared counters.
pub fn link(ids: &crate::can::Ids) -> (LoopLink, LinkClient, Arc<LiveStats>) {
    let (ap, ac) = rtrb::RingBuffer::new(RING_CAPACITY);
    let (op, oc) = rtrb::RingBuffer::new(RING_CAPACITY);
    let stats = Arc::new(LiveStats::default());
    (
        LoopLink {
            actions: ac,
            outcomes: op,
            stats: stats.clone(),
            tx: [0; 5],
            tx_dropped: [0; 5],
            rx: [0; 4],
            tx_ids: [
                ids.plant_forces,
                ids.plant_motion,
                ids.plant_rails,
                ids.plant_status,
                ids.plant_contact,
            ],
            rx_ids: [ids.damper_command, ids.speed_command, ids.vehicle_motion],
        },
        LinkClient {
            actions: ap,
            outcomes: oc,
            seq: 0,
        },
        stats,
    )
}

impl LoopLink {
    /// At the tick boundary: apply up to [`ACTIONS_PER_TICK`] queued actions. Never blocks.
    pub fn poll(&mut self, plant: &mut Plant) {
        for _ in 0..ACTIONS_PER_TICK {
            // Take an action only when its answer has a slot (see the module docs).
            if self.outcomes.slots() == 0 {
                return;
            }
            let Ok((seq, action)) = self.actions.pop() else {
                return;
            };
            let outcome = apply(plant, action);
            // Cannot fail: a slot was free and this is the only producer.
            let _ = self.outcomes.push((seq, outcome));
        }
    }

    /// A frame was received.
    #[inline]
    pub fn on_received(&mut self, id: u16) {
        let k = if id == self.rx_ids[0] {
            0
        } else if id == self.rx_ids[1] {
            1
        } else if id == self.rx_ids[2] {
            2
        } else {
            3
        };
        self.rx[k] += 1;
    }

    /// A plant frame was offered to the bus; `sent` false when the bus would not take it.
    #[inline]
    pub fn on_sent(&mut self, id: u16, sent: bool) {
        if let Some(k) = self.tx_ids.iter().position(|&i| i == id) {
            if sent {
                self.tx[k] += 1;
            } else {
                self.tx_dropped[k] += 1;
            }
        }
    }

    /// After the tick: store the counters (Relaxed atomics, no lock).
    pub fn publish(
        &mut self,
        plant: &Plant,
        overruns: u64,
        skipped_ticks: u64,
        overrun_fault: bool,
    ) {
        let s = &*self.stats;
        let r = Ordering::Relaxed;
        let c = plant.counters();
        s.ticks.store(plant.ticks(), r);
        s.overruns.store(overruns, r);
        s.skipped_ticks.store(skipped_ticks, r);
        for k in 0..self.tx.len() {
            s.tx[k].store(self.tx[k], r);
            s.tx_dropped[k].store(self.tx_dropped[k], r);
        }
        for k in 0..4 {
            s.rx[k].store(self.rx[k], r);
        }
        s.store_counters(c);
        s.command_stale.store(plant.command_stale() as u64, r);
        s.overrun_fault.store(overrun_fault as u64, r);
        s.speed_bits.store(plant.applied().speed.to_bits(), r);
        s.speed_source.store(plant.speed_override().code(), r);
        s.running.store(1, r);
        let f = plant.faults();
        s.fault_slots.store(f.active_slots() as u64, r);
        let bits = status_bits(f.active_kinds());
        let code = bits
            .iter()
            .enumerate()
            .fold(0u64, |acc, (i, &b)| acc | ((b as u64) << i));
        s.fault_bits.store(code, r);
        let fc = f.counters();
        s.fault_tx_dropped.store(fc.tx_dropped, r);
        s.fault_rx_dropped.store(fc.rx_dropped, r);
        s.fault_starts.store(fc.started, r);
    }

    /// The loop returned.
    pub fn finish(&mut self) {
        self.stats.running.store(0, Ordering::Relaxed);
    }
}
