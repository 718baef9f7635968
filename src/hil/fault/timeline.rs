//! A fault timeline resolved to ticks for one rate.

use super::{FaultDuration, FaultError, FaultKind, FaultSpec, MAX_TIMELINE, Start, TimedFault};
use crate::model::MAX_SPAN_CHANGES;

/// A fault resolved to ticks: active for ticks `start..end`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Resolved {
    pub(crate) start: u64,
    pub(crate) end: Option<u64>,
    pub(crate) spec: FaultSpec,
}

fn ticks_of(seconds: f64, rate_hz: f64) -> u64 {
    (seconds * rate_hz).round() as u64
}

/// A validated fault timeline for one tick rate.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct FaultTimeline {
    entries: Vec<TimedFault>,
    pub(crate) resolved: Vec<Resolved>,
}

impl FaultTimeline {
    /// Resolve `entries` to ticks at `rate_hz`, keeping their order (entry `i` is slot `i`).
    /// Refuses more than [`MAX_TIMELINE`] entries and two `delay`s that overlap.
    pub fn new(entries: Vec<TimedFault>, rate_hz: f64) -> Result<FaultTimeline, FaultError> {
        if entries.len() > MAX_TIMELINE {
            return Err(FaultError::new(
                "fault",
                entries.len(),
                format!("at most {MAX_TIMELINE} faults in a timeline"),
            ));
        }
        let resolved: Vec<Resolved> = entries
            .iter()
            .map(|e| {
                let start = match e.start {
                    Start::Tick(t) => t,
                    Start::Time(t) => ticks_of(t, rate_hz),
                };
                let end = e.duration.map(|d| {
                    start
                        + match d {
                            FaultDuration::Ticks(n) => n,
                            FaultDuration::Time(t) => ticks_of(t, rate_hz).max(1),
                        }
                });
                Resolved {
                    start,
                    end,
                    spec: e.spec,
                }
            })
            .collect();
        let span_faults = entries
            .iter()
            .filter(|e| {
                matches!(
                    e.spec.kind(),
                    FaultKind::RailSag | FaultKind::SupportStiffness
                )
            })
            .count();
        if span_faults > MAX_SPAN_CHANGES {
            return Err(FaultError::new(
                "fault",
                span_faults,
                format!(
                    "at most {MAX_SPAN_CHANGES} rail-sag/support-stiffness faults in a timeline"
                ),
            ));
        }
        let delays: Vec<(usize, &Resolved)> = resolved
            .iter()
            .enumerate()
            .filter(|(_, r)| r.spec.kind() == FaultKind::Delay)
            .collect();
        for (n, (i, a)) in delays.iter().enumerate() {
            for (j, b) in &delays[n + 1..] {
                let overlap =
                    a.start < b.end.unwrap_or(u64::MAX) && b.start < a.end.unwrap_or(u64::MAX);
                if overlap {
                    return Err(FaultError::new(
                        "fault",
                        format!("{} and {}", i + 1, j + 1),
                        "two delay faults overlap in time; one delay line at a time",
                    ));
                }
            }
        }
        Ok(FaultTimeline { entries, resolved })
    }

    /// The entries as given (for a recording's manifest).
    pub fn entries(&self) -> &[TimedFault] {
        &self.entries
    }

    /// Whether it has no entries.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Start tick and end tick (exclusive, `None`: open) of entry `i`.
    pub fn ticks(&self, i: usize) -> Option<(u64, Option<u64>)> {
        self.resolved.get(i).map(|r| (r.start, r.end))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlapping_delays_are_refused() {
        let a = TimedFault::parse("delay ticks=2 at_tick=0 for_ticks=10").unwrap();
        let b = TimedFault::parse("delay ticks=3 at_tick=5").unwrap();
        let c = TimedFault::parse("delay ticks=3 at_tick=10").unwrap();
        assert!(FaultTimeline::new(vec![a, b], 1000.0).is_err());
        assert!(FaultTimeline::new(vec![a, c], 1000.0).is_ok());
    }
}
