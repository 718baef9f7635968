//! The paced senders on their own deadline clocks: the reference controller and the
//! profile replayer, with bus recovery.

use super::{Result, controller_filter, open_bus};
use crate::can::Bus;
use crate::can::speed_command;
use crate::controller::SkyhookController;
use crate::hil::Setup;
use crate::hil::rt::{self, BusLink, Clock, MonotonicClock, Nanos, Pacer};
use crate::model::SpeedProfile;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// What a paced sender (the reference controller, the profile replayer) did.
#[derive(Clone, Debug, Default)]
pub struct SenderReport {
    /// Ticks run.
    pub ticks: u64,
    /// Frames sent.
    pub sent: u64,
    /// Frames the bus would not take (queue full) or that could not go out with the bus down.
    pub not_sent: u64,
    /// Missed deadlines, and the deadlines skipped by re-phasing.
    pub overruns: u64,
    /// Deadlines skipped.
    pub skipped: u64,
    /// Bus outages, reconnects, and the last OS error number (0: none).
    pub bus_outages: u64,
    /// Successful reopens.
    pub bus_reconnects: u64,
    /// OS error number of the last bus error.
    pub last_bus_errno: i32,
}

impl SenderReport {
    /// One line for the summary.
    pub fn summary(&self) -> String {
        let last = if self.last_bus_errno != 0 {
            format!(
                " (last error: {})",
                std::io::Error::from_raw_os_error(self.last_bus_errno)
            )
        } else {
            String::new()
        };
        format!(
            "{} ticks, {} frames sent, {} not sent; {} overruns, {} skipped ticks; bus: {} outage(s), {} reconnect(s){last}",
            self.ticks,
            self.sent,
            self.not_sent,
            self.overruns,
            self.skipped,
            self.bus_outages,
            self.bus_reconnects
        )
    }
}

/// One paced send loop with bus recovery: each tick, `on_frame` for every received frame,
/// then `next(tick)` gives the frame to send (`None` ends the loop). Bus errors do not
/// end it: it counts them, stops I/O, and reopens with backoff (the same [`rt::BusLink`] as
/// the plant's loop).
pub(super) fn paced_sender(
    bus: &mut dyn Bus,
    pacer: &mut Pacer,
    clock: &mut dyn Clock,
    stop: &AtomicBool,
    max_ticks: Option<u64>,
    mut on_frame: impl FnMut(&crate::can::Frame),
    mut next: impl FnMut(u64, Nanos) -> Option<crate::can::Frame>,
) -> SenderReport {
    let mut link = BusLink::default();
    let mut r = SenderReport::default();
    while !stop.load(Ordering::Relaxed) && max_ticks.is_none_or(|m| r.ticks < m) {
        let wake = pacer.wait(clock);
        if link.revive(bus, wake.at) {
            loop {
                match bus.try_recv() {
                    Ok(Some(f)) => on_frame(&f),
                    Ok(None) => break,
                    Err(e) => {
                        link.fail(&e, wake.at);
                        break;
                    }
                }
            }
        }
        let Some(frame) = next(r.ticks, wake.deadline) else {
            break;
        };
        if link.is_down() {
            r.not_sent += 1;
        } else {
            match bus.send(&frame) {
                Ok(true) => r.sent += 1,
                Ok(false) => r.not_sent += 1,
                Err(e) => {
                    r.not_sent += 1;
                    link.fail(&e, wake.at);
                }
            }
        }
        r.ticks += 1;
        pacer.advance(clock.now());
    }
    r.overruns = pacer.overruns();
    r.skipped = pacer.skipped();
    r.bus_outages = link.outages;
    r.bus_reconnects = link.reconnects;
    r.last_bus_errno = link.last_errno;
    r
}

/// The skyhook controller's loop on `bus` at `rate_hz` until `stop` or `max_ticks`.
pub(super) fn controller_on(
    bus: &mut dyn Bus,
    ids: crate::can::Ids,
    ctl: &mut SkyhookController,
    rate_hz: f64,
    max_ticks: Option<u64>,
    stop: &AtomicBool,
) -> SenderReport {
    let mut clock = MonotonicClock;
    let period = rt::period_ns(rate_hz);
    let mut pacer = Pacer::new(period, clock.now() + period);
    // Split borrows: frames update the controller's view, then it writes the command.
    let ctl = std::cell::RefCell::new(ctl);
    paced_sender(
        bus,
        &mut pacer,
        &mut clock,
        stop,
        max_ticks,
        |f| ctl.borrow_mut().on_frame(&ids, f),
        |_, _| Some(ctl.borrow_mut().command(&ids)),
    )
}

/// The reference skyhook controller on a bus, at `rate_hz`, until SIGINT/SIGTERM or `max_ticks`.
pub fn controller(
    cfg: &Setup,
    c: f64,
    max_ticks: Option<u64>,
    stop: Arc<AtomicBool>,
) -> Result<(SkyhookController, SenderReport)> {
    let ids = cfg.hil.plant.ids;
    let mut bus = open_bus(&cfg.hil)?;
    bus.set_receive_filter(&controller_filter(&ids))?;
    let mut ctl = SkyhookController::new(c, cfg.hil.plant.actuator.max_force);
    let report = controller_on(
        bus.as_mut(),
        ids,
        &mut ctl,
        cfg.hil.plant.rate_hz,
        max_ticks,
        &stop,
    );
    Ok((ctl, report))
}

/// How long the answering controller sleeps between polls while it waits for a tick's
/// frames: its reaction time is at most this plus the OS's timer slack. The `Bus` trait
/// has no blocking receive, and a blocked reader would make the plant's loop wake it (a
/// futex call in the tick, on the in-process bus).
pub const ANSWER_POLL: std::time::Duration = std::time::Duration::from_micros(50);

/// The skyhook controller answering each `PlantMotion` frame at once, its `Counter` the
/// low 8 bits of that tick's `PlantForces.Tick` (the plant's round trip matches on it),
/// until `stop` or `max_answers` commands. `ticks` in the report counts answers.
///
/// After an answer it sleeps until three quarters of `period_ns` (the plant's period)
/// have passed, then polls every [`ANSWER_POLL`]: a tick's frames come a period apart,
/// so this costs the host a few wake-ups a tick instead of one per poll. A tick whose
/// frames come sooner (the previous one was late) is answered at that wake-up, still
/// before the plant's next read unless the previous tick was later than a period.
pub fn answer_on(
    bus: &mut dyn Bus,
    ids: crate::can::Ids,
    ctl: &mut SkyhookController,
    period_ns: Nanos,
    max_answers: Option<u64>,
    stop: &AtomicBool,
) -> SenderReport {
    use crate::can::{MODE_FORCE, damper_command, decode, signal};
    let mut clock = MonotonicClock;
    let mut link = BusLink::default();
    let mut r = SenderReport::default();
    let mut quiet_until: Nanos = 0;
    while !stop.load(Ordering::Relaxed) && max_answers.is_none_or(|m| r.ticks < m) {
        if !link.revive(bus, clock.now()) {
            std::thread::sleep(std::time::Duration::from_millis(1));
            continue;
        }
        let f = match bus.try_recv() {
            Ok(Some(f)) => f,
            Ok(None) => {
                let now = clock.now();
                if now < quiet_until {
                    // Relative, as every thread but the plant's loop sleeps (the futex
                    // test finds the loop thread by its absolute-deadline sleeps).
                    std::thread::sleep(std::time::Duration::from_nanos(quiet_until - now));
                } else {
                    std::thread::sleep(ANSWER_POLL);
                }
                continue;
            }
            Err(e) => {
                link.fail(&e, clock.now());
                continue;
            }
        };
        ctl.on_frame(&ids, &f);
        if f.id != ids.plant_motion {
            continue;
        }
        // The skyhook law as `command` writes it, with the echoed counter.
        let force = decode(signal::COMMAND_DAMPER_FORCE, &ctl.command(&ids).data);
        let echo = ctl.observed().tick as u8;
        let frame = damper_command(ids.damper_command, MODE_FORCE, echo, force, 0.0);
        r.ticks += 1;
        match bus.send(&frame) {
            Ok(true) => r.sent += 1,
            Ok(false) => r.not_sent += 1,
            Err(e) => {
                r.not_sent += 1;
                link.fail(&e, clock.now());
            }
        }
        quiet_until = clock.now() + period_ns / 4 * 3;
    }
    r.bus_outages = link.outages;
    r.bus_reconnects = link.reconnects;
    r.last_bus_errno = link.last_errno;
    r
}

/// [`answer_on`] on the configured bus: `collector-hil controller --echo-tick`.
pub fn answer_controller(
    cfg: &Setup,
    c: f64,
    max_answers: Option<u64>,
    stop: Arc<AtomicBool>,
) -> Result<(SkyhookController, SenderReport)> {
    let ids = cfg.hil.plant.ids;
    let mut bus = open_bus(&cfg.hil)?;
    bus.set_receive_filter(&controller_filter(&ids))?;
    let mut ctl = SkyhookController::new(c, cfg.hil.plant.actuator.max_force);
    let period = rt::period_ns(cfg.hil.plant.rate_hz);
    let report = answer_on(bus.as_mut(), ids, &mut ctl, period, max_answers, &stop);
    Ok((ctl, report))
}

/// Play a speed profile as `SpeedCommand` frames at `rate_hz` on its own deadline clock.
pub fn replay_profile(
    cfg: &Setup,
    profile: &SpeedProfile,
    rate_hz: f64,
    stop: Arc<AtomicBool>,
) -> Result<SenderReport> {
    let id = cfg.hil.plant.ids.speed_command;
    let mut bus = open_bus(&cfg.hil)?;
    // Nothing to read: a filter with no ids leaves only error frames.
    bus.set_receive_filter(&[])?;
    let mut clock = MonotonicClock;
    let period = rt::period_ns(rate_hz);
    let start = clock.now();
    // The first frame at t = 0; deadlines are profile time.
    let mut pacer = Pacer::new(period, start);
    let end = (profile.end_time() * 1e9) as u64;
    Ok(paced_sender(
        bus.as_mut(),
        &mut pacer,
        &mut clock,
        &stop,
        None,
        |_| {},
        |k, deadline| {
            let t = deadline - start;
            (t <= end).then(|| speed_command(id, profile.speed_at(t as f64 * 1e-9), k as u8))
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::{InProcessBus, PLANT_FORCES, PLANT_MOTION, decode, encode_message, signal};

    #[test]
    fn the_answering_controller_echoes_each_ticks_low_bits_and_answers_motion_only() {
        let ids = crate::can::Ids::default();
        let (mut plant, mut ctl_end) = InProcessBus::pair(64);
        for tick in [255u64, 256, 257] {
            let forces = encode_message(&PLANT_FORCES, ids.plant_forces, &[0.0, 0.0, tick as f64]);
            let motion = encode_message(&PLANT_MOTION, ids.plant_motion, &[0.0, -100.0, 0.0]);
            plant.send(&forces.0).unwrap();
            plant.send(&motion.0).unwrap();
        }
        let stop = AtomicBool::new(false);
        let mut ctl = SkyhookController::new(2000.0, 5000.0);
        // Period 0: no quiet time between answers (the three ticks are all queued).
        let r = answer_on(&mut ctl_end, ids, &mut ctl, 0, Some(3), &stop);
        assert_eq!((r.ticks, r.sent, r.not_sent), (3, 3, 0));
        let mut counters = Vec::new();
        while let Some(f) = plant.try_recv().unwrap() {
            assert_eq!(f.id, ids.damper_command);
            counters.push(decode(&crate::can::DAMPER_COMMAND.signals[1], &f.data) as u8);
            // −c · v = −2000 N·s/m × −0.1 m/s.
            let force = decode(signal::COMMAND_DAMPER_FORCE, &f.data);
            assert!((force - 200.0).abs() < 1.0, "{force}");
        }
        assert_eq!(counters, [255, 0, 1]);
    }
}
