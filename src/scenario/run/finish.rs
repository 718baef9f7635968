//! The end of a scenario run: the loop driven to its last tick (lock-step or real time,
//! the built-in controller beside it), then the verdict with its notes and the run facts.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use super::controller::controller_loop;
use super::samples::Backpressure;
use super::{Controller, RunError, RunOutcome, ScenarioRunInfo, TestOptions, live_note};
use crate::can::{Bus, Frame};
use crate::controller::SkyhookController;
use crate::hil::faultlog::FaultBook;
use crate::hil::live::LiveEvent;
use crate::hil::recording::Manifest;
use crate::hil::rt::{MonotonicClock, SimClock, Timing};
use crate::hil::session::{ClosedRecording, Ended, Session, SessionOutcome};
use crate::scenario::Scenario;
use crate::scenario::judge::{TickSample, Verdict, judge};
use crate::scenario::lockstep::LockStepBus;

/// A scenario's loop run to its end, with what lock-step and the controller add.
pub(super) struct Driven {
    out: SessionOutcome,
    /// Lock-step ticks with no command within the timeout.
    misses: u64,
    /// Lock-step ticks released by their command.
    matched: u64,
    /// Lock-step: every frame the plant read, with the tick it was read before.
    rx_log: Vec<(u64, Frame)>,
    /// Bus outages the built-in controller's end saw.
    controller_outages: u64,
}

impl Driven {
    /// Drive `session` for `ticks`: in lock-step (with `lockstep` as the wait for each
    /// command, back-pressure from the consumer) or in real time; the built-in controller
    /// on a thread beside it when it has a bus of its own.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run(
        session: Session<'_>,
        plant_bus: &mut dyn Bus,
        controller_bus: Option<Box<dyn Bus>>,
        reference: Option<SkyhookController>,
        ids: crate::can::Ids,
        lockstep: Option<std::time::Duration>,
        ticks: u64,
        consumed: &AtomicU64,
    ) -> Result<Driven, RunError> {
        let controller_stop = AtomicBool::new(false);
        let (out, misses, matched, rx_log, ctl) = std::thread::scope(|s| {
            let controller = controller_bus.map(|mut bus| {
                let stop = &controller_stop;
                let spin = if lockstep.is_some() { 5000 } else { 20 };
                s.spawn(move || controller_loop(bus.as_mut(), ids, reference, stop, spin))
            });
            let run = if let Some(timeout) = lockstep {
                let mut bus = LockStepBus::new(plant_bus, ids.damper_command, timeout);
                let mut clock = SimClock::new(|_| 0);
                let mut hook = Backpressure { consumed };
                session
                    .run(&mut bus, &mut clock, Some(ticks), &mut hook)
                    .map(|o| (o, bus.misses, bus.matched, std::mem::take(&mut bus.log)))
            } else {
                let mut clock = MonotonicClock;
                session
                    .run(plant_bus, &mut clock, Some(ticks), &mut ())
                    .map(|o| (o, 0, 0, Vec::new()))
            };
            controller_stop.store(true, Ordering::Relaxed);
            let ctl = controller.map(|c| c.join().map_err(|_| RunError::Panicked("controller")));
            run.map(|(o, m, k, l)| (o, m, k, l, ctl))
        })?;
        Ok(Driven {
            out,
            misses,
            matched,
            rx_log,
            controller_outages: ctl.transpose()?.unwrap_or(0),
        })
    }
}

/// Judge the run and gather its facts.
pub(super) fn finish(
    sc: &Scenario,
    opts: &TestOptions,
    interface: String,
    driven: Driven,
    samples: Vec<TickSample>,
    live_events: Vec<LiveEvent>,
    book: &FaultBook,
) -> Result<RunOutcome, RunError> {
    let rate = sc.config.hil.plant.rate_hz;
    let lockstep = opts.lockstep;
    let timeout = opts.lockstep_timeout;
    let (out, misses, matched, rx_log) = (driven.out, driven.misses, driven.matched, driven.rx_log);
    let controller_outages = driven.controller_outages;
    let plant = out.plant;
    let (manifest, recording_problem) = recording_outcome(out.recording, out.sink_error.as_ref());
    let timing = out.timing?;
    let wall = out.wall_s;
    let sim = plant.ticks() as f64 / rate;
    let mut verdict = judge(sc, &samples, rate);
    verdict.set_timing(crate::scenario::RunTiming::of(
        &timing,
        plant.ticks(),
        lockstep,
        misses,
    ));
    let no_controller = matches!(opts.controller, Controller::External) && interface == "inprocess";
    let lockstep_misses = (lockstep && misses > 0).then_some((misses, plant.ticks(), timeout));
    add_notes(
        &mut verdict,
        &live_events,
        no_controller,
        lockstep_misses,
        &timing,
        controller_outages,
    );
    verdict.set_speed_commands(plant.counters().speed_commands);
    if let Some(p) = &recording_problem {
        verdict.set_evidence_incomplete(p.clone());
    }
    if out.ended == Ended::Stopped {
        verdict.set_aborted("a signal (SIGINT, SIGTERM or SIGHUP)");
    }
    let info = ScenarioRunInfo {
        scenario: sc.name.clone(),
        interface,
        controller: opts.controller.describe(),
        lockstep,
        rate_hz: rate,
        ticks: plant.ticks(),
        sim_seconds: sim,
        wall_seconds: wall,
        realtime_factor: if wall > 0.0 {
            sim / wall
        } else {
            f64::INFINITY
        },
        lockstep_misses: misses,
        lockstep_matched: matched,
        samples_dropped: out.dropped.ticks,
        timing: timing.summary(),
        counters: *plant.counters(),
        tx_dropped: timing.tx_dropped,
        recording: manifest.as_ref().and(opts.record_dir.clone()),
        faults: crate::scenario::fault_span::FaultSpan::of_run(&book.entries(), &live_events, rate),
    };
    Ok(RunOutcome {
        samples,
        info,
        verdict,
        rx_log,
        manifest,
        ended: out.ended,
        recording_problem,
        timing,
    })
}

/// The recording's final manifest, and why the evidence is incomplete: a failed write (the
/// first), a close that failed, or a write failure the manifest records.
fn recording_outcome(
    recording: Option<ClosedRecording>,
    sink_error: Option<&std::io::Error>,
) -> (Option<Manifest>, Option<String>) {
    let mut problem = sink_error.map(|e| format!("a write to the recording failed ({e})"));
    let manifest = match recording {
        Some(ClosedRecording { manifest, .. }) => match manifest {
            Ok(m) => Some(m),
            Err(e) => {
                problem.get_or_insert(format!("the recording could not be closed complete ({e})"));
                None
            }
        },
        None => None,
    };
    if let Some(f) = manifest.as_ref().and_then(|m| m.write_failure.as_ref()) {
        problem.get_or_insert(format!(
            "{f}; the recording ends at the last whole row before it"
        ));
    }
    (manifest, problem)
}

/// The verdict's notes beyond the criteria: live inputs, no controller on the bus,
/// lock-step misses (misses, ticks, timeout), bus outages.
fn add_notes(
    verdict: &mut Verdict,
    live_events: &[crate::hil::live::LiveEvent],
    no_controller: bool,
    lockstep_misses: Option<(u64, u64, std::time::Duration)>,
    timing: &Timing,
    controller_outages: u64,
) {
    if let Some(note) = live_note(live_events.iter().cloned()) {
        verdict.notes.push(note);
    }
    if no_controller {
        verdict.notes.insert(
            0,
            "no controller on the bus (--interface inprocess without --controller): the plant ran passive after its watchdog".into(),
        );
    }
    if let Some((misses, ticks, timeout)) = lockstep_misses {
        verdict.notes.push(format!(
            "lock-step: {misses} of {ticks} ticks got no command within {:.0} ms (counted as misses)",
            timeout.as_secs_f64() * 1e3
        ));
    }
    if timing.bus_outages > 0 || controller_outages > 0 {
        verdict.notes.push(format!(
            "the bus went down {} time{} during the run ({} ticks passive with the bus down, {} reopens){}; the outage is in the recording and `replay` reproduces it",
            timing.bus_outages,
            if timing.bus_outages == 1 { "" } else { "s" },
            timing.bus_down_ticks,
            timing.bus_reconnects,
            if controller_outages > 0 {
                format!("; the reference controller's end saw {controller_outages}")
            } else {
                String::new()
            }
        ));
    }
}
