//! What a replay reports: the first difference, the traces and their statistics, the errors.

use super::RowDifference;
use crate::hil::recording::TickRow;
use crate::hil::rt::plant::Counters;
use crate::model::stats::{ContactSummary, EitherLost, Running};

/// Where a replay first differs from the recording.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Difference {
    /// Plant tick.
    pub tick: u64,
    /// Message name (or the id in hex when it is not one of the contract's).
    pub message: String,
    /// The first signal whose bits differ, when both frames are the same message.
    pub signal: Option<String>,
    /// The recorded value (physical, with unit), or the recorded frame.
    pub recorded: String,
    /// The replayed value, or the replayed frame.
    pub replayed: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.signal {
            Some(s) => write!(
                f,
                "tick {}: {}.{}: recorded {}, replayed {}",
                self.tick, self.message, s, self.recorded, self.replayed
            ),
            None => write!(
                f,
                "tick {}: {}: recorded {}, replayed {}",
                self.tick, self.message, self.recorded, self.replayed
            ),
        }
    }
}

/// One tick of a replayed (or recorded) run, for statistics and plots.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TracePoint {
    /// Plant time, s.
    pub time_s: f64,
    /// Applied speed, m/s.
    pub speed_m_per_s: f64,
    /// Collector displacement, m.
    pub collector_disp_m: f64,
    /// Brush pressures (upper, lower), N.
    pub brush_n: [f64; 2],
    /// Applied damper force, N.
    pub applied_force_n: f64,
}

impl TracePoint {
    /// From a recorded tick row.
    pub fn of_row(r: &TickRow) -> TracePoint {
        TracePoint {
            time_s: r.time_s,
            speed_m_per_s: r.speed_m_per_s,
            collector_disp_m: r.collector_disp_m,
            brush_n: [r.brush_upper_n, r.brush_lower_n],
            applied_force_n: r.applied_force_n,
        }
    }
}

/// Statistics of one run (recorded or replayed).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RunStats {
    /// Ticks.
    pub ticks: u64,
    /// Largest |collector displacement|, m.
    pub max_abs_collector_disp_m: f64,
    /// Half peak-to-peak of the collector displacement, m.
    pub collector_osc_m: f64,
    /// Contact-force statistics (upper, lower), each with its share of ticks with contact lost.
    pub contact: [ContactSummary; 2],
    /// Ticks with contact lost at either brush (one or both), %.
    pub contact_lost_either_percent: f64,
    /// Largest |applied damper force|, N.
    pub max_abs_applied_force_n: f64,
}

impl RunStats {
    /// Statistics of a trace.
    pub fn of(trace: &[TracePoint]) -> RunStats {
        let mut disp = Running::default();
        let mut brush = [Running::default(); 2];
        let mut either = EitherLost::default();
        let mut force = 0.0f64;
        for p in trace {
            disp.push(p.collector_disp_m);
            brush[0].push(p.brush_n[0]);
            brush[1].push(p.brush_n[1]);
            either.push(p.brush_n);
            force = force.max(p.applied_force_n.abs());
        }
        RunStats {
            ticks: trace.len() as u64,
            max_abs_collector_disp_m: if trace.is_empty() {
                0.0
            } else {
                disp.max().abs().max(disp.min().abs())
            },
            collector_osc_m: if trace.is_empty() {
                0.0
            } else {
                disp.half_range()
            },
            contact: [brush[0].contact_summary(), brush[1].contact_summary()],
            contact_lost_either_percent: either.percent(),
            max_abs_applied_force_n: force,
        }
    }
}

/// What a replay found.
#[derive(Clone, Debug)]
pub struct ReplayResult {
    /// Ticks replayed.
    pub ticks: u64,
    /// Recorded plant frames compared.
    pub frames_compared: u64,
    /// The first difference (`None`: every frame identical).
    pub first_difference: Option<Difference>,
    /// Ticks with at least one differing frame.
    pub ticks_differing: u64,
    /// `ticks.csv` rows whose outputs were recomputed and compared.
    pub rows_compared: u64,
    /// Where a recomputed per-tick output first differs from its `ticks.csv` row.
    pub first_row_difference: Option<RowDifference>,
    /// Rows with at least one differing column.
    pub rows_differing: u64,
    /// The replayed run, tick by tick.
    pub trace: Vec<TracePoint>,
    /// The replayed plant's counters at the end.
    pub counters: Counters,
    /// Things the reader should know (dropped records, a cut-short recording, …).
    pub warnings: Vec<String>,
}

impl ReplayResult {
    /// Every compared frame and every recomputed per-tick output identical.
    pub fn identical(&self) -> bool {
        self.first_difference.is_none() && self.first_row_difference.is_none()
    }

    /// What was compared, as one line.
    pub fn compared(&self) -> String {
        format!(
            "{} ticks, {} frames compared byte for byte, {} rows of ticks.csv recomputed column by column",
            self.ticks, self.frames_compared, self.rows_compared
        )
    }

    /// The first difference, frames before rows, as one line.
    pub fn describe_difference(&self) -> Option<String> {
        match (&self.first_difference, &self.first_row_difference) {
            (Some(d), Some(r)) if r.tick < d.tick => Some(r.to_string()),
            (Some(d), _) => Some(d.to_string()),
            (None, Some(r)) => Some(r.to_string()),
            (None, None) => None,
        }
    }
}

/// A recording that cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// A frame row does not parse (the loader checks them, so only a hand-edited table).
    #[error("{file}: frame row for tick {tick}: {problem}")]
    Frame {
        /// The file.
        file: String,
        /// Tick of the row.
        tick: u64,
        /// What is wrong.
        problem: crate::hil::recording::table::FrameRowError,
    },
    /// Nothing to replay.
    #[error("{0}: the recording has no ticks")]
    Empty(String),
    /// A recorded live input (`events.csv` row) cannot be applied.
    #[error("{file}: row at tick {tick}: {kind} `{value}`: {problem}")]
    Event {
        /// The file (`events.csv`).
        file: String,
        /// Tick of the row.
        tick: u64,
        /// Its kind (`set`, `speed`, …).
        kind: String,
        /// Its value as recorded.
        value: String,
        /// What is wrong.
        problem: String,
    },
    /// A recorded fault (manifest timeline or `events.csv` row) cannot be applied.
    #[error("{file}: fault `{fault}`: {problem}")]
    Fault {
        /// The file it is in.
        file: String,
        /// The fault as recorded.
        fault: String,
        /// What is wrong.
        problem: String,
    },
    /// The window model of the config could not be built.
    #[error("[rail_model]")]
    Rail(#[from] crate::model::rail::RailError),
}
