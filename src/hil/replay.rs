//! Replay: re-run the plant offline from a recording's inputs and compare its
//! output frames with the recorded ones.
//!
//! The inputs of tick n are exactly what the loop gave the plant: the frames it
//! received before the step (in order, from `frames.csv`), the speed it applied
//! (`ticks.csv`, fed through `SpeedOverride::Constant`, so a speed profile or bus
//! speed is reproduced bit for bit), the deadlines the loop skipped before it after an
//! overrun (from consecutive deadlines, `wall_ns - latency_ns`; `Plant::skip_ticks`, so
//! the watchdog counts the same wall time), and after the step the loop's overrun count
//! and fault flag (`Plant::set_timing`). The live requests of `events.csv` (faults,
//! speed source, parameter changes — the last re-validated against the config by a
//! [`SetValidator`]) are applied at the tick boundary where the loop applied them,
//! through the loop's own [`link::apply`]. Every frame the plant produces is then
//! compared byte for byte with the frame the loop recorded for that tick, and every
//! per-tick output of its `ticks.csv` row is recomputed and compared bit for bit
//! ([`rows`]); the first difference is reported by tick and message and signal, or
//! tick and column.
//!
//! With changed parameters the same inputs drive a different plant ("what if this
//! rail were stiffer"): the commands are the recorded ones, open loop — a
//! controller that would have reacted to the changed plant is not re-run.

use std::path::Path;

mod comparison;
pub mod rows;

pub use comparison::write_comparison;
pub use rows::RowDifference;

use crate::can::{self, Frame, Ids, MESSAGES, Message};
use crate::hil::fault::FaultTimeline;
use crate::hil::live;
use crate::hil::recording::{FrameRow, Recording, TickRow};
use crate::hil::rt::link::{self, Action};
use crate::hil::rt::plant::{Counters, LiveParams, Plant, SpeedOverride};
use crate::hil::rt::record::Direction;
use crate::model::stats::{ContactSummary, Running};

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
    /// Contact-force statistics (upper, lower).
    pub contact: [ContactSummary; 2],
    /// Largest |applied damper force|, N.
    pub max_abs_applied_force_n: f64,
}

impl RunStats {
    /// Statistics of a trace.
    pub fn of(trace: &[TracePoint]) -> RunStats {
        let mut disp = Running::default();
        let mut brush = [Running::default(); 2];
        let mut force = 0.0f64;
        for p in trace {
            disp.push(p.collector_disp_m);
            brush[0].push(p.brush_n[0]);
            brush[1].push(p.brush_n[1]);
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
        problem: String,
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

/// A recorded live input (`events.csv`), applied at the boundary before tick `tick + 1`
/// the way the loop applied it ([`link::apply`]).
enum LiveInput {
    /// `fault-start`: what, and for how many ticks.
    FaultStart(crate::hil::fault::FaultSpec, Option<u64>),
    /// `fault-stop`: a slot, or all.
    FaultStop(Option<u8>),
    /// `speed`: the speed source override.
    Speed(SpeedOverride),
    /// `set`: the live parameters the change gave (re-validated like the run did).
    Params(Box<LiveParams>),
}

/// Checks a recorded live `set` the way the run did (the CLI builds it from the
/// recording's config).
pub type SetValidator<'a> = &'a dyn live::ParamValidator;

/// A `speed` row's value as `event_row` writes it: `config`, `bus` or `constant V m/s`.
fn parse_speed(value: &str) -> Result<SpeedOverride, String> {
    let words: Vec<&str> = value.split_whitespace().collect();
    match words.as_slice() {
        ["config"] => Ok(SpeedOverride::Config),
        ["bus"] => Ok(SpeedOverride::Bus),
        ["constant", v, "m/s"] => match v.parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Ok(SpeedOverride::Constant(v)),
            _ => Err(format!(
                "`{v}` is not a speed in m/s (a finite number >= 0)"
            )),
        },
        _ => Err("expected `config`, `bus` or `constant <speed> m/s`".into()),
    }
}

/// The recording's fault timeline (manifest) and its live inputs (`events.csv`, in tick
/// order; rows of one tick in file order). `set` rows are re-validated by `validate` in
/// order, each on top of the ones before it, as the control socket did.
fn recorded_inputs(
    rec: &Recording,
    rate_hz: f64,
    validate: Option<SetValidator<'_>>,
) -> Result<(FaultTimeline, Vec<(u64, LiveInput)>), ReplayError> {
    use crate::hil::fault::{Duration, TimedFault};
    let manifest = rec.dir.join(crate::hil::recording::files::MANIFEST);
    let events_file = rec.dir.join(crate::hil::recording::files::EVENTS);
    let err = |file: &Path, fault: &str, problem: String| ReplayError::Fault {
        file: file.display().to_string(),
        fault: fault.to_string(),
        problem,
    };
    let entries = rec
        .manifest
        .faults
        .iter()
        .map(|t| TimedFault::parse(t).map_err(|e| err(&manifest, t, e.to_string())))
        .collect::<Result<Vec<_>, _>>()?;
    let timeline = FaultTimeline::new(entries, rate_hz)
        .map_err(|e| err(&manifest, "faults", e.to_string()))?;
    let mut events = Vec::new();
    let mut overrides: Vec<(String, String)> = Vec::new();
    for e in &rec.events {
        let bad = |problem: String| ReplayError::Event {
            file: events_file.display().to_string(),
            tick: e.tick,
            kind: e.kind.clone(),
            value: e.value.clone(),
            problem,
        };
        match e.kind.as_str() {
            "fault-start" => {
                let t = TimedFault::parse(&e.value)
                    .map_err(|x| err(&events_file, &e.value, x.to_string()))?;
                let ticks = match t.duration {
                    None => None,
                    Some(Duration::Ticks(n)) => Some(n),
                    Some(Duration::Time(s)) => Some(((s * rate_hz).round() as u64).max(1)),
                };
                events.push((e.tick, LiveInput::FaultStart(t.spec, ticks)));
            }
            "fault-stop" => {
                let slot = match e.value.as_str() {
                    "all" => None,
                    v => Some(v.parse::<u8>().map_err(|_| {
                        err(&events_file, v, "expected a fault id or `all`".into())
                    })?),
                };
                events.push((e.tick, LiveInput::FaultStop(slot)));
            }
            "speed" => events.push((
                e.tick,
                LiveInput::Speed(parse_speed(&e.value).map_err(bad)?),
            )),
            "set" => {
                let (key, value) = e
                    .value
                    .split_once('=')
                    .map(|(k, v)| (k.trim(), v))
                    .filter(|(k, _)| !k.is_empty())
                    .ok_or_else(|| bad("expected KEY=VALUE".into()))?;
                let v = validate.ok_or_else(|| {
                    bad("a live parameter change is re-validated against the recording's config: replay it with `collector-hil replay` (or give `replay_with` a validator)".into())
                })?;
                let all = live::overrides_with(&overrides, key, value);
                let params = v.validate(&all).map_err(|e| bad(e.to_string()))?;
                overrides = all;
                events.push((e.tick, LiveInput::Params(Box::new(params))));
            }
            // Marks and recording start/stop change nothing in the plant.
            "mark" | "record-start" | "record-stop" => {}
            other => {
                return Err(bad(format!(
                    "unknown event kind `{other}` (expected set, speed, fault-start, fault-stop, mark, record-start or record-stop)"
                )));
            }
        }
    }
    events.sort_by_key(|e| e.0);
    Ok((timeline, events))
}

fn message_of(ids: &Ids, id: u16) -> Option<&'static Message> {
    MESSAGES.iter().find(|m| ids.of(m.name) == Some(id))
}

fn show(v: f64, unit: &str) -> String {
    if unit.is_empty() {
        format!("{v}")
    } else {
        format!("{v} {unit}")
    }
}

/// Describe how `replayed` differs from `recorded` (same position in tick `tick`).
fn difference(
    ids: &Ids,
    tick: u64,
    recorded: Option<&Frame>,
    replayed: Option<&Frame>,
) -> Difference {
    let name = |f: &Frame| {
        message_of(ids, f.id)
            .map(|m| m.name.to_string())
            .unwrap_or_else(|| format!("0x{:03X}", f.id))
    };
    match (recorded, replayed) {
        (Some(a), Some(b)) if a.id == b.id => {
            let m = message_of(ids, a.id);
            let signal = m.and_then(|m| {
                m.signals.iter().find(|s| {
                    can::decode(s, &a.data).to_bits() != can::decode(s, &b.data).to_bits()
                })
            });
            match signal {
                Some(s) if a.len == b.len => Difference {
                    tick,
                    message: name(a),
                    signal: Some(s.name.to_string()),
                    recorded: show(can::decode(s, &a.data), s.unit),
                    replayed: show(can::decode(s, &b.data), s.unit),
                },
                _ => Difference {
                    tick,
                    message: name(a),
                    signal: None,
                    recorded: a.to_string(),
                    replayed: b.to_string(),
                },
            }
        }
        (a, b) => Difference {
            tick,
            message: a.or(b).map(name).unwrap_or_default(),
            signal: None,
            recorded: a
                .map(|f| f.to_string())
                .unwrap_or_else(|| "no frame".into()),
            replayed: b
                .map(|f| f.to_string())
                .unwrap_or_else(|| "no frame".into()),
        },
    }
}

/// Replay `rec` through the plant `setup` describes (the recording's own config, or a
/// changed one). A recording with a live `set` in its `events.csv` needs [`replay_with`]
/// and a validator.
pub fn replay(rec: &Recording, setup: &crate::hil::Setup) -> Result<ReplayResult, ReplayError> {
    replay_with(rec, setup, None)
}

/// [`replay`], re-applying the recorded live parameter changes (`set` rows of
/// `events.csv`) through `validate`, which loads the replayed config with the given
/// `key=value` overrides on top, as the run's control socket did.
pub fn replay_with(
    rec: &Recording,
    setup: &crate::hil::Setup,
    validate: Option<SetValidator<'_>>,
) -> Result<ReplayResult, ReplayError> {
    crate::dispatch_modes!(setup.model.modes, replay_n(rec, setup, validate))
}

fn replay_n<const N: usize>(
    rec: &Recording,
    setup: &crate::hil::Setup,
    validate: Option<SetValidator<'_>>,
) -> Result<ReplayResult, ReplayError> {
    let params = setup.hil.plant.clone();
    let frames_file = rec.dir.join(crate::hil::recording::files::FRAMES);
    let Some(last) = rec.ticks.last().map(|r| r.tick) else {
        return Err(ReplayError::Empty(rec.dir.display().to_string()));
    };
    let mut warnings = Vec::new();
    let m = &rec.manifest;
    if m.records.dropped.total() > 0 {
        warnings.push(format!(
            "the recording dropped {} tick and {} frame records (the writer fell behind): \
             a difference may come from an input that is not in the files",
            m.records.dropped.ticks, m.records.dropped.frames
        ));
    }
    if m.exit_reason == crate::hil::recording::manifest::RUNNING {
        warnings.push(
            "the run did not stop cleanly (killed?): replaying the ticks on disk".to_string(),
        );
    }
    let ids = params.ids;
    let (timeline, inputs) = recorded_inputs(rec, params.rate_hz, validate)?;
    let mut inputs = inputs.into_iter().peekable();
    // The speed source a live `speed` row set: the speed of a tick without a row in
    // ticks.csv (a tick with one gets its recorded speed, bit for bit).
    let mut speed_source = SpeedOverride::Config;
    let mut plant: Plant<N> = setup.plant()?;
    if !timeline.is_empty() {
        plant.set_faults(timeline).map_err(|e| ReplayError::Fault {
            file: rec
                .dir
                .join(crate::hil::recording::files::MANIFEST)
                .display()
                .to_string(),
            fault: "faults".into(),
            problem: e.to_string(),
        })?;
    }
    let mut frames = rec.frames.iter().peekable();
    let mut rows = rec.ticks.iter().peekable();
    let parse = |r: &FrameRow| {
        r.frame().map_err(|problem| ReplayError::Frame {
            file: frames_file.display().to_string(),
            tick: r.tick,
            problem,
        })
    };
    let mut result = ReplayResult {
        ticks: 0,
        frames_compared: 0,
        first_difference: None,
        ticks_differing: 0,
        rows_compared: 0,
        first_row_difference: None,
        rows_differing: 0,
        trace: Vec::with_capacity(rec.ticks.len()),
        counters: Counters::default(),
        warnings: Vec::new(),
    };
    let mut missing_rows = 0u64;
    let mut skipped = 0u64;
    let mut recorded_tx: Vec<Frame> = Vec::with_capacity(8);
    let period = m.period_ns.max(1);
    // As the recorder computes plant time.
    let period_s = m.period_ns as f64 * 1e-9;
    // The row of the tick before (for the deadlines the loop skipped).
    let mut prev_row: Option<&TickRow> = None;
    for n in 1..=last {
        while rows.peek().is_some_and(|r| r.tick < n) {
            rows.next();
        }
        let row = rows.peek().filter(|r| r.tick == n).copied();
        // Deadlines the loop skipped after tick n - 1 (re-phasing after an overrun): its
        // watchdog counted them as wall time (`Plant::skip_ticks`). A tick's deadline is
        // its wake-up less its latency; deadlines lie on the period grid.
        if let (Some(p), Some(r)) = (prev_row, row)
            && p.tick + 1 == r.tick
        {
            let (a, b) = (
                p.wall_ns.saturating_sub(p.latency_ns),
                r.wall_ns.saturating_sub(r.latency_ns),
            );
            let periods = (b.saturating_sub(a) + period / 2) / period;
            if periods > 1 {
                plant.skip_ticks(periods - 1);
                skipped += periods - 1;
            }
        }
        prev_row = row;
        // Live requests were applied at the boundary before this tick's frames, through
        // the same `live::apply` as the loop's. A refused fault start here was refused in
        // the run too (same engine, same state).
        while let Some((_, e)) = inputs.next_if(|(t, _)| *t < n) {
            let action = match e {
                LiveInput::FaultStart(spec, duration_ticks) => Action::FaultStart {
                    spec,
                    duration_ticks,
                },
                LiveInput::FaultStop(slot) => Action::FaultStop(slot),
                LiveInput::Speed(s) => {
                    speed_source = s;
                    Action::Speed(s)
                }
                LiveInput::Params(p) => Action::Params(p),
            };
            let _ = link::apply(&mut plant, action);
        }
        // Frames of earlier ticks (should not exist) are skipped.
        while frames.peek().is_some_and(|f| f.tick < n) {
            frames.next();
        }
        recorded_tx.clear();
        while let Some(f) = frames.peek().filter(|f| f.tick == n) {
            let frame = parse(f)?;
            match f.dir {
                Direction::Rx => plant.on_frame(&frame),
                Direction::Tx => recorded_tx.push(frame),
            }
            frames.next();
        }
        match row {
            Some(r) => {
                plant.set_speed_override(SpeedOverride::Constant(r.speed_m_per_s));
                // The loop's view of the bus for this tick: passive while it was down.
                plant.set_bus_state(r.bus_down, r.bus_outages, r.last_bus_errno);
            }
            None => {
                missing_rows += 1;
                plant.set_speed_override(speed_source);
            }
        }
        let produced = plant.tick();
        let produced: Vec<&Frame> = produced.iter().collect();
        // Tx frames were recorded after the tick record of the same tick could be dropped;
        // compare only where the recording has this tick's frames.
        if !recorded_tx.is_empty() || row.is_some() {
            let k = produced.len().max(recorded_tx.len());
            let mut differs = false;
            for i in 0..k {
                let a = recorded_tx.get(i);
                let b = produced.get(i).copied();
                if a.is_some() {
                    result.frames_compared += 1;
                }
                if a != b {
                    differs = true;
                    if result.first_difference.is_none() {
                        result.first_difference = Some(difference(&ids, n, a, b));
                    }
                }
            }
            result.ticks_differing += differs as u64;
        }
        if let Some(r) = row {
            plant.set_timing(r.overruns, r.fault);
            let mine = rows::replayed_row(&plant, r, period_s);
            result.rows_compared += 1;
            if let Some(d) = rows::difference(r, &mine) {
                result.rows_differing += 1;
                result.first_row_difference.get_or_insert(d);
            }
        }
        let o = plant.outputs();
        result.trace.push(TracePoint {
            time_s: n as f64 * setup.hil.integration.dt,
            speed_m_per_s: plant.applied().speed,
            collector_disp_m: o.collector_disp,
            brush_n: o.brush_pressure,
            applied_force_n: plant.applied().damper_force,
        });
        result.ticks = n;
    }
    if skipped > 0 {
        warnings.push(format!(
            "the loop skipped {skipped} deadline{} after overruns (re-phasing): the replayed watchdog counts them as the run's did",
            if skipped == 1 { "" } else { "s" }
        ));
    }
    if missing_rows > 0 {
        warnings.push(format!(
            "{missing_rows} ticks have no row in ticks.csv: their speed came from the speed source in force (the config's, or the last live `speed` change)"
        ));
    }
    result.counters = *plant.counters();
    result.warnings = warnings;
    Ok(result)
}

/// The recorded run's trace (from `ticks.csv`).
pub fn recorded_trace(rec: &Recording) -> Vec<TracePoint> {
    rec.ticks.iter().map(TracePoint::of_row).collect()
}
