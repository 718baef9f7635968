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

mod comparison;
mod frames;
mod inputs;
mod result;
pub mod rows;

pub use comparison::write_comparison;
pub use inputs::SetValidator;
pub use result::{Difference, ReplayError, ReplayResult, RunStats, TracePoint};
pub use rows::RowDifference;

use crate::can::Frame;
use crate::hil::recording::{FrameRow, Recording, TickRow};
use crate::hil::rt::link::{self, Action};
use crate::hil::rt::plant::{Counters, Plant, SpeedOverride};
use crate::hil::rt::record::Direction;
use frames::difference;
use inputs::{LiveInput, recorded_inputs};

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
    let mut plant: Plant = setup.plant()?;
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
