//! The faults and live marks of a run in plant time, for the report and the run's facts.

use serde::Serialize;

use super::Scenario;
use super::criteria::fmt_num;
use crate::hil::faultlog::BookEntry;
use crate::hil::live::{LiveEvent, LiveEventKind};

/// A fault interval or a live mark of a run, in plant time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FaultSpan {
    /// The fault's text form with its ticks, or the mark's label.
    pub text: String,
    /// Start (a fault is active from here), s of plant time.
    pub from_s: f64,
    /// End (`None`: until the run's end; a mark: its time).
    pub to_s: Option<f64>,
    /// Started live (control socket, dashboard), not from the scenario's timeline.
    pub live: bool,
    /// A live mark (`ctl mark`), not a fault.
    pub mark: bool,
}

impl FaultSpan {
    /// The faults a run's book holds (timeline and live, with their actual ends) and its
    /// live marks, in start order.
    pub fn of_run(book: &[BookEntry], events: &[LiveEvent], rate_hz: f64) -> Vec<FaultSpan> {
        let t = |tick: u64| tick as f64 / rate_hz;
        let mut out: Vec<FaultSpan> = book
            .iter()
            .map(|e| FaultSpan {
                text: e.text.clone(),
                from_s: t(e.start),
                to_s: e.end.map(t),
                live: e.live,
                mark: false,
            })
            .collect();
        out.extend(events.iter().filter_map(|e| match &e.kind {
            LiveEventKind::Mark { label } => Some(FaultSpan {
                text: label.clone(),
                from_s: t(e.tick),
                to_s: Some(t(e.tick)),
                live: true,
                mark: true,
            }),
            _ => None,
        }));
        out.sort_by(|a, b| a.from_s.total_cmp(&b.from_s));
        out
    }

    /// The scenario's planned timeline (when the run's own list is not known).
    pub fn of_scenario(sc: &Scenario) -> Vec<FaultSpan> {
        let book = crate::hil::faultlog::FaultBook::from_timeline(&sc.faults);
        FaultSpan::of_run(&book.entries(), &[], sc.config.hil.plant.rate_hz)
    }

    /// The fault's kind (first word of its text form), or `mark`.
    pub(super) fn kind(&self) -> &str {
        if self.mark {
            "mark"
        } else {
            self.text.split_whitespace().next().unwrap_or("fault")
        }
    }

    /// `6–6.5 s`, `6 s – end`, `at 3.2 s`.
    pub(super) fn window(&self) -> String {
        match self.to_s {
            _ if self.mark => format!("at {} s", fmt_num(self.from_s)),
            Some(e) => format!("{}–{} s", fmt_num(self.from_s), fmt_num(e)),
            None => format!("{} s – end", fmt_num(self.from_s)),
        }
    }
}
