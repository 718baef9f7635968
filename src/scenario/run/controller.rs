//! The built-in reference controller's loop on its end of the bus.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::can::{Bus, BusError, Frame, Ids};
use crate::controller::SkyhookController;
use crate::hil::rt::{self, Clock, MonotonicClock};

/// The reference controller (or a silent listener) on its end of the bus: one command
/// per `PlantMotion` frame, so it answers every tick in real time and in lock-step alike.
/// A failed bus (a link down) is reopened with the loop's backoff, as the plant's is;
/// returns the outages it saw.
pub(super) fn controller_loop(
    bus: &mut dyn Bus,
    ids: Ids,
    mut ctl: Option<SkyhookController>,
    stop: &AtomicBool,
    spin: u32,
) -> u64 {
    let mut link = rt::BusLink::default();
    let mut clock = MonotonicClock;
    let mut idle = 0u32;
    while !stop.load(Ordering::Relaxed) {
        if !link.revive(bus, clock.now()) {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        }
        match bus.try_recv() {
            Ok(Some(f)) => {
                idle = 0;
                if let Some(c) = ctl.as_mut() {
                    c.on_frame(&ids, &f);
                    if f.id == ids.plant_motion {
                        match bus.send(&c.command(&ids)) {
                            Ok(_) => {}
                            Err(BusError::Disconnected) => break,
                            Err(e) => link.fail(&e, clock.now()),
                        }
                    }
                }
            }
            Ok(None) => {
                idle = idle.saturating_add(1);
                if idle < spin {
                    std::thread::yield_now();
                } else {
                    std::thread::sleep(Duration::from_micros(20));
                }
            }
            Err(BusError::Disconnected) => break,
            Err(e) => link.fail(&e, clock.now()),
        }
    }
    link.outages
}

/// Answers queued before the plant reads: one per `PlantMotion`, and the lock-step bus
/// drains them every tick, so the queue never grows past this.
const IN_TICK_QUEUE: usize = 8;

/// The built-in reference controller as a function call inside the tick (lock-step on the
/// in-process bus): the plant's frames reach it as they are sent, in order, and its command
/// for a `PlantMotion` waits for the plant's next read. It sees the same frames in the same
/// order as [`controller_loop`] on its end of an in-process bus, so the run is the same,
/// tick for tick, without a thread hand-off per tick.
pub(super) struct InTickController {
    ids: Ids,
    ctl: SkyhookController,
    answers: std::collections::VecDeque<Frame>,
}

impl InTickController {
    /// The controller `ctl` answering the plant whose frames use `ids`.
    pub(super) fn new(ids: Ids, ctl: SkyhookController) -> InTickController {
        InTickController {
            ids,
            ctl,
            answers: std::collections::VecDeque::with_capacity(IN_TICK_QUEUE),
        }
    }
}

impl Bus for InTickController {
    fn send(&mut self, frame: &Frame) -> Result<bool, BusError> {
        self.ctl.on_frame(&self.ids, frame);
        if frame.id == self.ids.plant_motion {
            self.answers.push_back(self.ctl.command(&self.ids));
        }
        Ok(true)
    }

    fn try_recv(&mut self) -> Result<Option<Frame>, BusError> {
        Ok(self.answers.pop_front())
    }

    fn describe(&self) -> String {
        // The same words as the in-process bus it replaces: recordings name the bus.
        "in-process bus".into()
    }
}
