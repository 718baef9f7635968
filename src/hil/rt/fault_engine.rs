//! The fault engine: the plant calls it inside its tick to apply the active faults.
//!
//! Allocation-free after construction: specs are `Copy`, the slots and the delay line
//! are fixed arrays, the noise generator is a seeded xoshiro256++ per fault (so a run is
//! repeatable bit for bit). The types, parser and timeline are in [`crate::hil::fault`].

use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};

use crate::can::{self, Frame, Ids};
use crate::hil::fault::PLANT_MESSAGES as TICK_FRAMES;
use crate::hil::fault::{
    Category, FaultKind, FaultSpec, FaultTimeline, MAX_DELAY_TICKS, MAX_FAULTS, MAX_TIMELINE,
    PlantMessage, SignalRef, SpeedFault,
};
use crate::model::{MAX_SPAN_CHANGES, RailDefect, SpanChange};

/// A slot in the engine: index `0..MAX_FAULTS`.
pub type FaultSlot = u8;

#[derive(Clone, Debug)]
struct Active {
    spec: FaultSpec,
    start: u64,
    end: Option<u64>,
    /// Whether it was live-started (live slots are freed when they end).
    live: bool,
    /// Running this tick.
    on: bool,
    rng: Xoshiro256PlusPlus,
    /// Frozen raw bits (freeze, stuck speed sensor).
    frozen: Option<u64>,
    /// Frames of the selection seen (drop every k-th).
    seen: u64,
}

/// Which actuator fault applies this tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActuatorFault {
    /// None.
    None,
    /// Hold the last force (or coefficient).
    Stuck,
    /// Cut: passive, no force.
    Passive,
}

/// Counts of what the faults did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct FaultCounters {
    /// Output frames dropped (drop, silence).
    pub tx_dropped: u64,
    /// Delayed frames discarded when their delay fault ended.
    pub tx_delay_discarded: u64,
    /// Received frames discarded (silence).
    pub rx_dropped: u64,
    /// Falsified signals the codec had to saturate.
    pub signal_saturations: u64,
    /// Fault starts (timeline and live).
    pub started: u64,
}

const DELAY_LEN: usize = MAX_DELAY_TICKS as usize + 1;

/// The fault engine: the plant calls it inside its tick. No allocation after `new`.
pub struct FaultEngine {
    ids: Ids,
    timeline: FaultTimeline,
    slots: [Option<Active>; MAX_FAULTS],
    active_slots: u32,
    active_kinds: u32,
    delay: [[Option<Frame>; TICK_FRAMES]; DELAY_LEN],
    /// Each output message's data before faults, last tick (for freeze).
    last: [Option<[u8; 8]>; TICK_FRAMES],
    counters: FaultCounters,
    rail_changed: bool,
}

impl FaultEngine {
    /// An engine with no faults for a plant sending under `ids`.
    pub fn new(ids: Ids) -> FaultEngine {
        FaultEngine {
            ids,
            timeline: FaultTimeline::default(),
            slots: [const { None }; MAX_FAULTS],
            active_slots: 0,
            active_kinds: 0,
            delay: [[None; TICK_FRAMES]; DELAY_LEN],
            last: [None; TICK_FRAMES],
            counters: FaultCounters::default(),
            rail_changed: false,
        }
    }

    /// Replace the timeline (before the run; its entries take slots `0..n`).
    pub fn set_timeline(&mut self, timeline: FaultTimeline) {
        for (i, r) in timeline.resolved.iter().enumerate() {
            self.slots[i] = Some(Active::new(r.spec, r.start, r.end, false));
        }
        for s in &mut self.slots[timeline.resolved.len()..MAX_TIMELINE] {
            *s = None;
        }
        self.timeline = timeline;
    }

    /// The timeline.
    pub fn timeline(&self) -> &FaultTimeline {
        &self.timeline
    }

    /// Start a fault at the next tick (`now` is the plant's tick count, [`Plant::ticks`](crate::hil::rt::plant::Plant::ticks)),
    /// for `duration_ticks` or until stopped. Call between ticks; does not allocate.
    pub fn start(
        &mut self,
        now: u64,
        spec: FaultSpec,
        duration_ticks: Option<u64>,
    ) -> Result<FaultSlot, &'static str> {
        if spec.kind() == FaultKind::Delay
            && self
                .slots
                .iter()
                .flatten()
                .any(|a| a.spec.kind() == FaultKind::Delay && a.end.is_none_or(|e| e > now))
        {
            return Err("a delay fault is already active or scheduled (one delay line at a time)");
        }
        if duration_ticks == Some(0) {
            return Err("duration must be at least one tick");
        }
        let free = (MAX_TIMELINE..MAX_FAULTS)
            .find(|&i| self.slots[i].is_none())
            .ok_or("all 8 live fault slots are in use")?;
        self.slots[free] = Some(Active::new(
            spec,
            now,
            duration_ticks.map(|d| now + d),
            true,
        ));
        Ok(free as FaultSlot)
    }

    /// Stop the fault in `slot` from the next tick (a timeline fault does not come back).
    /// Returns whether there was one.
    pub fn stop(&mut self, now: u64, slot: FaultSlot) -> bool {
        match self.slots.get_mut(slot as usize) {
            Some(Some(a)) if a.end.is_none_or(|e| e > now) => {
                a.end = Some(now.max(a.start));
                true
            }
            _ => false,
        }
    }

    /// Stop every fault from the next tick.
    pub fn stop_all(&mut self, now: u64) {
        for s in 0..MAX_FAULTS {
            self.stop(now, s as FaultSlot);
        }
    }

    /// Bit `i` set: slot `i` active in the last tick.
    pub fn active_slots(&self) -> u32 {
        self.active_slots
    }

    /// Bit `kind as u32` set: a fault of that kind active in the last tick.
    pub fn active_kinds(&self) -> u32 {
        self.active_kinds
    }

    /// The fault in `slot`, its start tick and end tick, if any.
    pub fn slot(&self, slot: FaultSlot) -> Option<(FaultSpec, u64, Option<u64>)> {
        self.slots
            .get(slot as usize)
            .and_then(|a| a.as_ref())
            .map(|a| (a.spec, a.start, a.end))
    }

    /// What the faults did so far.
    pub fn counters(&self) -> &FaultCounters {
        &self.counters
    }

    /// At the start of tick `tick`: switch faults on and off. Returns whether a rail fault
    /// changed (the plant then refreshes the model's hooks).
    pub fn begin_tick(&mut self, tick: u64) -> bool {
        let mut slots = 0u32;
        let mut kinds = 0u32;
        self.rail_changed = false;
        for i in 0..MAX_FAULTS {
            let Some(a) = self.slots[i].as_mut() else {
                continue;
            };
            let on = tick >= a.start && a.end.is_none_or(|e| tick < e);
            if on != a.on {
                a.on = on;
                if a.spec.kind().category() == Category::Rail {
                    self.rail_changed = true;
                }
                if on {
                    self.counters.started += 1;
                    a.restart();
                    if a.spec.kind() == FaultKind::Delay {
                        self.delay = [[None; TICK_FRAMES]; DELAY_LEN];
                    }
                } else if a.spec.kind() == FaultKind::Delay {
                    let left = self.delay.iter().flatten().flatten().count() as u64;
                    self.counters.tx_delay_discarded += left;
                    self.delay = [[None; TICK_FRAMES]; DELAY_LEN];
                }
            }
            if on {
                slots |= 1 << i;
                kinds |= a.spec.kind().bit();
            } else if a.live && a.end.is_some_and(|e| tick >= e) {
                self.slots[i] = None;
            }
        }
        self.active_slots = slots;
        self.active_kinds = kinds;
        self.rail_changed
    }

    fn running(&self) -> impl Iterator<Item = &Active> {
        self.slots.iter().flatten().filter(|a| a.on)
    }

    /// Whether a frame received before tick `tick` reaches the plant (not while the bus
    /// is silenced at that tick).
    pub fn admit_rx(&mut self, tick: u64) -> bool {
        let silent = self.slots.iter().flatten().any(|a| {
            a.spec.kind() == FaultKind::Silence && tick >= a.start && a.end.is_none_or(|e| tick < e)
        });
        if silent {
            self.counters.rx_dropped += 1;
        }
        !silent
    }

    /// The actuator fault this tick (passive wins over stuck).
    pub fn actuator(&self) -> ActuatorFault {
        if self.active_kinds & FaultKind::ActuatorPassive.bit() != 0 {
            ActuatorFault::Passive
        } else if self.active_kinds & FaultKind::ActuatorStuck.bit() != 0 {
            ActuatorFault::Stuck
        } else {
            ActuatorFault::None
        }
    }

    /// The active rail defect (the first by slot), if any.
    pub fn rail_defect(&self) -> Option<RailDefect> {
        self.running().find_map(|a| match a.spec {
            FaultSpec::RailDefect(d) => Some(d),
            _ => None,
        })
    }

    /// The active sag and stiffness faults as the model's span changes (at most
    /// [`MAX_SPAN_CHANGES`]; the count written into `out` is returned).
    pub fn span_changes(&self, out: &mut [SpanChange; MAX_SPAN_CHANGES]) -> usize {
        let mut n = 0;
        for a in self.running() {
            let change = match a.spec {
                FaultSpec::RailSag {
                    from_span,
                    to_span,
                    factor,
                } => SpanChange {
                    from: from_span,
                    to: to_span,
                    sag: factor,
                    stiffness: 1.0,
                },
                FaultSpec::SupportStiffness {
                    from_span,
                    to_span,
                    factor,
                } => SpanChange {
                    from: from_span,
                    to: to_span,
                    sag: 1.0,
                    stiffness: factor,
                },
                _ => continue,
            };
            if n < MAX_SPAN_CHANGES {
                out[n] = change;
                n += 1;
            }
        }
        n
    }

    /// Apply the output faults to this tick's frames (slot `k` holds message `k` or nothing):
    /// signals falsified, then drops, then the delay line, then silence.
    pub fn apply_tx(&mut self, tick: u64, frames: &mut [Option<Frame>; TICK_FRAMES]) {
        let ids = self.ids;
        // Remember each message's clean data (freeze holds the value before the fault).
        let mut clean: [Option<[u8; 8]>; TICK_FRAMES] = [None; TICK_FRAMES];
        for f in frames.iter().flatten() {
            if let Some(m) = PlantMessage::of_id(f.id, &ids) {
                clean[m as usize] = Some(f.data);
            }
        }
        if self.active_kinds == 0 {
            self.remember(&clean);
            return;
        }
        let last = self.last;
        let mut saturations = 0u64;
        let mut dropped = 0u64;
        for a in self.slots.iter_mut().flatten().filter(|a| a.on) {
            let (signal, op) = match a.spec {
                FaultSpec::Freeze { signal } => (signal, SignalOp::Freeze),
                FaultSpec::Offset { signal, value } => (signal, SignalOp::Add(value)),
                FaultSpec::Scale { signal, factor } => (signal, SignalOp::Mul(factor)),
                FaultSpec::Noise { signal, sigma, .. } => {
                    (signal, SignalOp::Add(sigma * gaussian(&mut a.rng)))
                }
                FaultSpec::SpeedSensor(m) => (
                    SignalRef::SPEED,
                    match m {
                        SpeedFault::Zero => SignalOp::Set(0.0),
                        SpeedFault::Stuck => SignalOp::Freeze,
                        SpeedFault::Scale(k) => SignalOp::Mul(k),
                        SpeedFault::Value(v) => SignalOp::Set(v),
                    },
                ),
                _ => continue,
            };
            let m = signal.message as usize;
            let Some(f) = frames
                .iter_mut()
                .flatten()
                .find(|f| f.id == signal.message.id(&ids))
            else {
                continue;
            };
            let s = signal.signal();
            match op {
                SignalOp::Freeze => {
                    let raw = *a
                        .frozen
                        .get_or_insert_with(|| raw_bits(s, &last[m].unwrap_or(f.data)));
                    set_raw(s, &mut f.data, raw);
                }
                SignalOp::Add(x) => {
                    saturations += can::encode(s, can::decode(s, &f.data) + x, &mut f.data) as u64
                }
                SignalOp::Mul(x) => {
                    saturations += can::encode(s, can::decode(s, &f.data) * x, &mut f.data) as u64
                }
                SignalOp::Set(x) => saturations += can::encode(s, x, &mut f.data) as u64,
            }
        }
        for a in self.slots.iter_mut().flatten().filter(|a| a.on) {
            if let FaultSpec::Drop { message, every } = a.spec {
                for slot in frames.iter_mut() {
                    let Some(f) = slot else { continue };
                    if message.is_some_and(|m| m.id(&ids) != f.id) {
                        continue;
                    }
                    a.seen += 1;
                    if a.seen.is_multiple_of(every as u64) {
                        *slot = None;
                        dropped += 1;
                    }
                }
            }
        }
        let delay = self.running().find_map(|a| match a.spec {
            FaultSpec::Delay { message, ticks } => Some((message, ticks)),
            _ => None,
        });
        if let Some((message, n)) = delay {
            let now = (tick % DELAY_LEN as u64) as usize;
            let then = ((tick + DELAY_LEN as u64 - n as u64) % DELAY_LEN as u64) as usize;
            for (k, slot) in frames.iter_mut().enumerate() {
                let selected = match message {
                    None => true,
                    Some(m) => m as usize == k,
                };
                if selected {
                    self.delay[now][k] = slot.take();
                    *slot = self.delay[then][k].take();
                }
            }
        }
        if self.active_kinds & FaultKind::Silence.bit() != 0 {
            for slot in frames.iter_mut() {
                dropped += slot.take().is_some() as u64;
            }
        }
        self.counters.signal_saturations += saturations;
        self.counters.tx_dropped += dropped;
        self.remember(&clean);
    }

    fn remember(&mut self, clean: &[Option<[u8; 8]>; TICK_FRAMES]) {
        for (l, c) in self.last.iter_mut().zip(clean) {
            if c.is_some() {
                *l = *c;
            }
        }
    }
}

#[derive(Clone, Copy)]
enum SignalOp {
    Freeze,
    Add(f64),
    Mul(f64),
    Set(f64),
}

impl Active {
    fn new(spec: FaultSpec, start: u64, end: Option<u64>, live: bool) -> Active {
        let seed = match spec {
            FaultSpec::Noise { seed, .. } => seed,
            _ => 0,
        };
        Active {
            spec,
            start,
            end,
            live,
            on: false,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            frozen: None,
            seen: 0,
        }
    }

    /// Fresh per-run state when the fault switches on (a restarted fault repeats itself).
    fn restart(&mut self) {
        *self = Active {
            on: true,
            ..Active::new(self.spec, self.start, self.end, self.live)
        };
    }
}

/// One standard normal deviate (Box–Muller, one of the pair: two uniforms per draw keep
/// the stream position a function of the tick count alone).
fn gaussian(rng: &mut Xoshiro256PlusPlus) -> f64 {
    let unit = |x: u64| ((x >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64);
    let u1 = unit(rng.next_u64());
    let u2 = unit(rng.next_u64());
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn raw_bits(s: &can::Signal, data: &[u8; 8]) -> u64 {
    let word = u64::from_le_bytes(*data);
    (word >> s.start) & mask(s.len)
}

fn set_raw(s: &can::Signal, data: &mut [u8; 8], raw: u64) {
    let word = u64::from_le_bytes(*data);
    let m = mask(s.len) << s.start;
    *data = ((word & !m) | ((raw << s.start) & m)).to_le_bytes();
}

fn mask(len: u8) -> u64 {
    if len >= 64 {
        u64::MAX
    } else {
        (1u64 << len) - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_variance() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| gaussian(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.02, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
    }
}
