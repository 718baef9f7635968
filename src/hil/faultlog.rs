//! Which fault sits in which engine slot, for people and for the recording: the log lines
//! when faults start and end, the `faults` listing of the control socket and the
//! dashboard, and the fault timeline a recording's manifest carries.
//!
//! Non-real-time only. The loop publishes nothing but the active-slot mask (in every
//! tick record and in the live counters); the texts live here, written by whoever
//! started the fault (the timeline before the run, the control socket after the loop
//! answered) and read by the telemetry thread, which logs the changes it sees.

use std::sync::{Arc, Mutex, MutexGuard};

use tracing::info;

use crate::hil::fault::{FaultDuration, FaultSpec, FaultTimeline, Start, TimedFault};
use crate::hil::ring::RecordSink;
use crate::hil::rt::fault_engine::FaultSlot;
use crate::hil::rt::record::Record;

/// One fault the book knows: its slot, its ticks and its text form.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BookEntry {
    /// Engine slot (the id `ctl fault stop` takes).
    pub slot: FaultSlot,
    /// First tick it is active in (`Plant::ticks()` before that tick's step).
    pub start: u64,
    /// First tick it is no longer active in (`None`: until stopped or the run ends).
    pub end: Option<u64>,
    /// The text form with its ticks (`drop message=all every=1 at_tick=5 for_ticks=3`).
    pub text: String,
    /// Started over the control socket or the dashboard (else from the timeline).
    pub live: bool,
}

/// The text form of `spec` active from tick `start` to `end` (exclusive).
pub fn text_of(spec: FaultSpec, start: u64, end: Option<u64>) -> String {
    TimedFault {
        start: Start::Tick(start),
        duration: end.map(|e| FaultDuration::Ticks(e.saturating_sub(start))),
        spec,
    }
    .to_string()
}

/// The faults of one run, by slot and start tick (slots are reused after a live fault ends).
#[derive(Debug, Default)]
pub struct FaultBook {
    entries: Mutex<Vec<BookEntry>>,
}

impl FaultBook {
    /// A book holding `timeline` (entry `i` is slot `i`).
    pub fn from_timeline(timeline: &FaultTimeline) -> FaultBook {
        let entries = timeline
            .entries()
            .iter()
            .enumerate()
            .filter_map(|(i, e)| {
                let (start, end) = timeline.ticks(i)?;
                Some(BookEntry {
                    slot: i as FaultSlot,
                    start,
                    end,
                    text: text_of(e.spec, start, end),
                    live: false,
                })
            })
            .collect();
        FaultBook {
            entries: Mutex::new(entries),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Vec<BookEntry>> {
        // Plain data: a panicked holder leaves it usable.
        self.entries.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A fault started live.
    pub fn add(&self, e: BookEntry) {
        self.lock().push(e);
    }

    /// The fault in `slot` that was started at or before `tick` and ends after it (or
    /// is open), if any: the one a stop at `tick` ends. Its end becomes `tick` (not
    /// before its start) and its text follows.
    pub fn stop(&self, slot: FaultSlot, tick: u64) -> Option<BookEntry> {
        let mut all = self.lock();
        let e = all
            .iter_mut()
            .filter(|e| e.slot == slot && e.end.is_none_or(|end| end > tick))
            .max_by_key(|e| e.start)?;
        let end = tick.max(e.start);
        e.end = Some(end);
        if let Some(parsed) = TimedFault::parse(&e.text).ok().map(|t| t.spec) {
            e.text = text_of(parsed, e.start, e.end);
        }
        Some(e.clone())
    }

    /// The entry of `slot` that is in force at tick `tick` (latest start at or before it).
    pub fn at(&self, slot: FaultSlot, tick: u64) -> Option<BookEntry> {
        self.lock()
            .iter()
            .filter(|e| e.slot == slot && e.start <= tick)
            .max_by_key(|e| e.start)
            .cloned()
    }

    /// Every entry, in the order they were added.
    pub fn entries(&self) -> Vec<BookEntry> {
        self.lock().clone()
    }

    /// Entries active according to the loop's slot mask after tick `tick` (plant ticks).
    pub fn active(&self, mask: u32, tick: u64) -> Vec<BookEntry> {
        (0..32u8)
            .filter(|s| mask & (1 << s) != 0)
            .filter_map(|s| self.at(s, tick.saturating_sub(1)))
            .collect()
    }
}

/// One fault start or end as the telemetry side saw it.
#[derive(Clone, Debug, PartialEq)]
pub struct FaultChange {
    /// The plant tick (`Plant::ticks()` before the step) it took effect in.
    pub tick: u64,
    /// Slot.
    pub slot: FaultSlot,
    /// `true`: started; `false`: ended.
    pub started: bool,
    /// Its text form (`?` when the book never learnt it).
    pub text: String,
}

/// Records waited for a live fault's text before it is logged without one.
const PATIENCE: u32 = 10_000;

/// A [`RecordSink`] that logs every fault start and end (one `info` line each) from the
/// active-slot mask of the tick records, on the telemetry thread, never in the tick.
pub struct FaultLogSink {
    book: Arc<FaultBook>,
    prev: u32,
    starts: [u64; 32],
    /// Starts seen before their text was in the book: (slot, tick, records waited).
    pending: Vec<(FaultSlot, u64, u32)>,
    /// Every change logged, in order.
    pub changes: Vec<FaultChange>,
}

impl FaultLogSink {
    /// A sink reading texts from `book`.
    pub fn new(book: Arc<FaultBook>) -> FaultLogSink {
        FaultLogSink {
            book,
            prev: 0,
            starts: [0; 32],
            pending: Vec::new(),
            changes: Vec::new(),
        }
    }

    fn log(&mut self, tick: u64, slot: FaultSlot, started: bool, text: String) {
        if started {
            info!(slot, tick, fault = %text, "fault started");
        } else {
            info!(slot, tick, fault = %text, "fault ended");
        }
        self.changes.push(FaultChange {
            tick,
            slot,
            started,
            text,
        });
    }

    fn retry_pending(&mut self, force: bool) {
        let mut i = 0;
        while i < self.pending.len() {
            let (slot, tick, waited) = self.pending[i];
            let known = self.book.at(slot, tick).filter(|e| e.start == tick);
            if known.is_some() || force || waited >= PATIENCE {
                self.pending.remove(i);
                let text = known.map(|e| e.text).unwrap_or_else(|| "?".into());
                self.log(tick, slot, true, text);
            } else {
                self.pending[i].2 += 1;
                i += 1;
            }
        }
    }

    /// The active-slot mask after plant tick `tick` (a tick record's `tick` and `faults`).
    pub fn on_mask(&mut self, tick: u64, mask: u32) {
        let changed = mask ^ self.prev;
        // The record's tick counts the step it follows: the step itself is `tick - 1`.
        let step = tick.saturating_sub(1);
        for s in 0..32u8 {
            if changed & (1 << s) == 0 {
                continue;
            }
            if mask & (1 << s) != 0 {
                self.starts[s as usize] = step;
                self.pending.push((s, step, 0));
            } else {
                // A start still waiting for its text is logged first.
                if self.pending.iter().any(|p| p.0 == s) {
                    self.retry_pending(true);
                }
                let text = self
                    .book
                    .at(s, self.starts[s as usize])
                    .map(|e| e.text)
                    .unwrap_or_else(|| "?".into());
                self.log(step, s, false, text);
            }
        }
        self.prev = mask;
        if !self.pending.is_empty() {
            self.retry_pending(false);
        }
    }
}

impl RecordSink for FaultLogSink {
    fn record(&mut self, r: &Record) -> std::io::Result<()> {
        if let Record::Tick(t) = r {
            self.on_mask(t.tick, t.faults);
        }
        Ok(())
    }

    fn finish(&mut self) -> std::io::Result<()> {
        self.retry_pending(true);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hil::fault::FaultTimeline;

    fn timeline() -> FaultTimeline {
        let e = vec![
            TimedFault::parse("actuator-stuck at_tick=10 for_ticks=5").unwrap(),
            TimedFault::parse("silence at_tick=12").unwrap(),
        ];
        FaultTimeline::new(e, 1000.0).unwrap()
    }

    #[test]
    fn the_log_names_each_start_and_end_with_its_text_and_step() {
        let book = Arc::new(FaultBook::from_timeline(&timeline()));
        let mut sink = FaultLogSink::new(book.clone());
        // Record tick r follows step r - 1: slot 0 active in steps 10..15, slot 1 from 12.
        for r in 1..=20u64 {
            let step = r - 1;
            let mask = ((10..15).contains(&step) as u32) | (((step >= 12) as u32) << 1);
            sink.on_mask(r, mask);
        }
        let got: Vec<(u64, u8, bool)> = sink
            .changes
            .iter()
            .map(|c| (c.tick, c.slot, c.started))
            .collect();
        assert_eq!(
            got,
            [(10, 0, true), (12, 1, true), (15, 0, false)],
            "{:?}",
            sink.changes
        );
        assert_eq!(
            sink.changes[0].text,
            "actuator-stuck at_tick=10 for_ticks=5"
        );
        assert_eq!(sink.changes[1].text, "silence at_tick=12");
    }

    #[test]
    fn a_live_start_waits_for_its_text_and_a_reused_slot_keeps_them_apart() {
        let book = Arc::new(FaultBook::default());
        let mut sink = FaultLogSink::new(book.clone());
        let spec = TimedFault::parse("silence").unwrap().spec;
        // The loop took it at tick 3 (active in step 3, record 4) before the book knew.
        sink.on_mask(4, 1 << 24);
        assert!(sink.changes.is_empty());
        book.add(BookEntry {
            slot: 24,
            start: 3,
            end: None,
            text: text_of(spec, 3, None),
            live: true,
        });
        sink.on_mask(5, 1 << 24);
        let stopped = book.stop(24, 6).unwrap();
        assert_eq!(stopped.text, "silence at_tick=3 for_ticks=3");
        sink.on_mask(7, 0);
        // The slot is reused from step 8.
        book.add(BookEntry {
            slot: 24,
            start: 8,
            end: None,
            text: text_of(FaultSpec::ActuatorPassive, 8, None),
            live: true,
        });
        sink.on_mask(9, 1 << 24);
        let texts: Vec<&str> = sink.changes.iter().map(|c| c.text.as_str()).collect();
        assert_eq!(
            texts,
            [
                "silence at_tick=3",
                "silence at_tick=3 for_ticks=3",
                "actuator-passive at_tick=8"
            ]
        );
        assert_eq!(book.active(1 << 24, 9).len(), 1);
        assert_eq!(book.active(1 << 24, 9)[0].start, 8);
    }
}
