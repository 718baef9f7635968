//! The reference skyhook controller, `DamperForce = −c · CollectorVel`: the device
//! under test for the demo, the `controller` command and the tests.

use crate::can::{Frame, Ids, MODE_FORCE, damper_command, decode, signal};
use crate::units::MM_PER_M;

/// Plant outputs decoded from its frames, as a controller sees them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Observed {
    /// `PlantMotion.CollectorVel`, m/s.
    pub collector_vel: f64,
    /// `PlantMotion.CollectorDisp`, m.
    pub collector_disp: f64,
    /// `PlantForces.Tick`.
    pub tick: u64,
    /// `PlantStatus.CommandStale`, if a status frame was seen.
    pub command_stale: Option<bool>,
    /// `PlantStatus.RejectedCommands`.
    pub rejected: Option<u64>,
}

impl Observed {
    /// Update from one plant frame.
    pub fn update(&mut self, ids: &Ids, f: &Frame) {
        if f.id == ids.plant_motion {
            self.collector_disp = decode(signal::COLLECTOR_DISP, &f.data) / MM_PER_M;
            self.collector_vel = decode(signal::COLLECTOR_VEL, &f.data) / MM_PER_M;
        } else if f.id == ids.plant_forces {
            self.tick = decode(signal::TICK, &f.data) as u64;
        } else if f.id == ids.plant_status {
            self.command_stale = Some(decode(signal::STATUS_COMMAND_STALE, &f.data) > 0.5);
            self.rejected = Some(decode(signal::STATUS_REJECTED_COMMANDS, &f.data) as u64);
        }
    }
}

/// The reference controller: skyhook damping on the collector velocity,
/// `DamperForce = −c · CollectorVel`, with an advancing counter.
#[derive(Clone, Debug)]
pub struct SkyhookController {
    /// Damping coefficient, N·s/m.
    pub c: f64,
    /// Force limit, N.
    pub max_force: f64,
    counter: u8,
    observed: Observed,
}

impl SkyhookController {
    /// A controller with coefficient `c` and force limit `max_force`.
    pub fn new(c: f64, max_force: f64) -> SkyhookController {
        SkyhookController {
            c,
            max_force,
            counter: 0,
            observed: Observed::default(),
        }
    }

    /// Take one plant frame.
    pub fn on_frame(&mut self, ids: &Ids, f: &Frame) {
        self.observed.update(ids, f);
    }

    /// What the controller has seen.
    pub fn observed(&self) -> &Observed {
        &self.observed
    }

    /// The next command frame.
    pub fn command(&mut self, ids: &Ids) -> Frame {
        let force = (-self.c * self.observed.collector_vel).clamp(-self.max_force, self.max_force);
        let f = damper_command(ids.damper_command, MODE_FORCE, self.counter, force, 0.0);
        self.counter = self.counter.wrapping_add(1);
        f
    }
}
