//! The frames one tick writes, and their encoding.

use super::Plant;
use crate::can::{
    self, Frame, PLANT_CONTACT, PLANT_FORCES, PLANT_MOTION, PLANT_RAILS, PLANT_STATUS,
    encode_message,
};
use crate::hil::fault::{PlantMessage, status_bits};
use crate::model::{LOWER, Outputs, UPPER};
use crate::units::{KMH_PER_M_PER_S, MM_PER_M};

/// Plant messages one tick may send: forces, motion, rails, status, contact.
pub const TICK_FRAMES: usize = crate::hil::fault::PLANT_MESSAGES;

/// Where `PlantStatus` sits in [`TickFrames`]: the one frame a diverged plant still sends.
pub(super) const STATUS_SLOT: usize = PlantMessage::Status as usize;

/// Frames one tick sends, at most [`TICK_FRAMES`]; a fixed array so the tick does not
/// allocate.
#[derive(Clone, Copy, Debug, Default)]
pub struct TickFrames {
    pub(super) frames: [Option<Frame>; TICK_FRAMES],
}

impl TickFrames {
    /// The frames in send order.
    pub fn iter(&self) -> impl Iterator<Item = &Frame> {
        self.frames.iter().flatten()
    }
}

impl Plant {
    /// Encode this tick's frames (`PlantStatus` every `status_every` ticks, or when diverged).
    pub(super) fn frames(&mut self, o: &Outputs, mode: u8) -> TickFrames {
        let ids = self.params.ids;
        let mut out = TickFrames::default();
        let mut sat = 0;
        let mut put = |k: usize, (f, s): (Frame, bool)| {
            out.frames[k] = Some(f);
            sat += s as u64;
        };
        put(
            0,
            encode_message(
                &PLANT_FORCES,
                ids.plant_forces,
                &[
                    o.brush_pressure[UPPER],
                    o.brush_pressure[LOWER],
                    (self.tick as u32) as f64,
                ],
            ),
        );
        put(
            1,
            encode_message(
                &PLANT_MOTION,
                ids.plant_motion,
                &[
                    o.collector_disp * MM_PER_M,
                    o.collector_vel * MM_PER_M,
                    o.collector_acc,
                ],
            ),
        );
        put(
            2,
            encode_message(
                &PLANT_RAILS,
                ids.plant_rails,
                &[
                    o.rail_under[UPPER] * MM_PER_M,
                    o.rail_under[LOWER] * MM_PER_M,
                    o.span_phase,
                    o.speed * KMH_PER_M_PER_S,
                ],
            ),
        );
        if self.tick.is_multiple_of(self.params.status_every as u64) || self.diverged_at.is_some() {
            let c = &self.counters;
            let state = if self.fault || self.diverged_at.is_some() {
                can::STATE_FAULT
            } else if self.bus_down || self.bus_recovering {
                can::STATE_BUS_DOWN
            } else {
                can::STATE_RUNNING
            };
            let lost = o.contact_lost(UPPER) || o.contact_lost(LOWER);
            // 16-bit counters wrap (the DBC says so): a reader takes differences mod 2^16.
            let capped = |x: u64| (x & u16::MAX as u64) as f64;
            let [frames, signal, actuator, rail] = status_bits(self.faults.active_kinds());
            put(
                3,
                encode_message(
                    &PLANT_STATUS,
                    ids.plant_status,
                    &[
                        state as f64,
                        mode as f64,
                        self.stale as u8 as f64,
                        lost as u8 as f64,
                        self.fault as u8 as f64,
                        (c.actuator_saturations + c.encode_saturations > 0) as u8 as f64,
                        capped(self.overruns),
                        capped(c.rejected_commands()),
                        capped(c.contact_lost_ticks),
                        frames as u8 as f64,
                        signal as u8 as f64,
                        actuator as u8 as f64,
                        rail as u8 as f64,
                    ],
                ),
            );
        }
        if self.contact_frames && self.diverged_at.is_none() {
            let lift_offs = self.model.lift_offs();
            put(
                4,
                encode_message(
                    &PLANT_CONTACT,
                    ids.plant_contact,
                    &[
                        !o.contact_lost(UPPER) as u8 as f64,
                        !o.contact_lost(LOWER) as u8 as f64,
                        o.brush_gap[UPPER] * MM_PER_M,
                        o.brush_gap[LOWER] * MM_PER_M,
                        // 16 bits wrap, as PlantStatus's counters do.
                        ((lift_offs[UPPER] + lift_offs[LOWER]) & u16::MAX as u64) as f64,
                    ],
                ),
            );
        }
        self.counters.encode_saturations += sat;
        out
    }
}
