//! The built-in reference controller's loop on its end of the bus.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::can::{Bus, BusError, Ids};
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
