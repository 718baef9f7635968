//! Received frames: command validation and resync, the speed and heave frames, and the
//! command watchdog.

use super::{Command, Plant};
use crate::can::{self, DAMPER_COMMAND, Frame, MODE_DAMPING};
use crate::model::rail::{MAX_HEAVE, VehicleHeave};
use crate::units::{KMH_PER_M_PER_S, MM_PER_M};

impl Plant {
    /// Take one received frame.
    pub fn on_frame(&mut self, f: &Frame) {
        if !self.faults.admit_rx(self.tick) {
            return;
        }
        let ids = self.params.ids;
        if f.id == ids.damper_command {
            self.on_command(f);
        } else if f.id == ids.speed_command {
            if f.len != 8 {
                self.counters.speed_rejected += 1;
                return;
            }
            let speed = can::decode(can::signal::SPEED_COMMAND_SPEED, &f.data) / KMH_PER_M_PER_S;
            // The 16-bit signal tops out at 655.35 km/h, below MAX_SPEED; the check
            // keeps the bound if the contract ever widens the signal.
            if !(0.0..=crate::units::MAX_SPEED).contains(&speed) {
                self.counters.speed_rejected += 1;
                return;
            }
            self.counters.speed_commands += 1;
            self.bus_speed = speed;
        } else if f.id == ids.vehicle_motion && self.reads_vehicle_motion() {
            let disp = can::decode(can::signal::HEAVE_DISP, &f.data) / MM_PER_M;
            let vel = can::decode(can::signal::HEAVE_VEL, &f.data) / MM_PER_M;
            if f.len != 8 || !(disp.abs() <= MAX_HEAVE && vel.is_finite()) {
                self.counters.vehicle_motion_rejected += 1;
                return;
            }
            self.counters.vehicle_motion += 1;
            self.bus_heave = VehicleHeave { disp, vel };
            self.last_heave_tick = Some(self.tick + self.skipped);
            self.heave_stale = false;
        } else {
            self.counters.unknown_frames += 1;
        }
    }

    fn on_command(&mut self, f: &Frame) {
        self.counters.commands_received += 1;
        if f.len != 8 {
            self.counters.rejected_length += 1;
            return;
        }
        let s = DAMPER_COMMAND.signals;
        let mode = can::decode(&s[0], &f.data) as u8;
        let counter = can::decode(&s[1], &f.data) as u8;
        let coefficient = can::decode(&s[2], &f.data);
        let force = can::decode(&s[3], &f.data);
        if !force.is_finite() {
            self.counters.rejected_not_finite += 1;
            return;
        }
        if mode > MODE_DAMPING || force.abs() > self.params.actuator.command_force_limit {
            self.counters.rejected_range += 1;
            return;
        }
        // While active, the counter must advance by exactly one; after a fallback any
        // counter starts a resync, and `resync_commands` in a row restore active mode.
        match self.last_counter {
            Some(c) if !self.stale && counter != c.wrapping_add(1) => {
                self.counters.rejected_counter += 1;
                return;
            }
            Some(c) if self.stale && self.streak > 0 && counter != c.wrapping_add(1) => {
                self.counters.rejected_counter += 1;
                self.streak = 0;
                self.last_counter = Some(counter);
                return;
            }
            _ => {}
        }
        self.last_counter = Some(counter);
        self.accepted = Some(counter);
        self.last_valid_tick = Some(self.tick + self.skipped);
        if self.stale {
            self.streak += 1;
            if self.streak >= self.params.resync_commands && !self.bus_down {
                self.stale = false;
                self.bus_recovering = false;
            }
        }
        self.latest = Some(Command {
            mode,
            force,
            coefficient,
        });
    }

    /// The `Counter` of the `DamperCommand` the last [`Plant::on_frame`] accepted, once:
    /// the loop matches it to the tick whose `PlantForces` it answers (its round trip).
    pub fn take_accepted(&mut self) -> Option<u8> {
        self.accepted.take()
    }

    /// The ids of the plant's frames.
    pub fn ids(&self) -> crate::can::Ids {
        self.params.ids
    }

    /// The command watchdog, once per tick at `now` (executed plus skipped ticks).
    pub(super) fn watch_commands(&mut self, now: u64) {
        // Watchdog: a valid command within the last `watchdog_periods` periods of wall time
        // (executed and skipped ticks) keeps active mode.
        let fresh = self
            .last_valid_tick
            .is_some_and(|t| now.saturating_sub(t) <= self.params.watchdog_periods as u64);
        if !fresh && !self.stale {
            self.stale = true;
            self.streak = 0;
            self.counters.watchdog_fallbacks += 1;
        }
    }
}
