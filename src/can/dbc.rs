//! Writes the DBC description of the CAN contract from [`crate::can::MESSAGES`].
//!
//! `hil-config/collector-hil.dbc` is this text for the default ids and rate,
//! committed for outside tools (cantools, SavvyCAN, candump decoders);
//! `collector-hil dbc --config FILE` prints it for a configuration's ids, tick
//! rate and status interval, and a test checks the committed file is current and
//! parses with `can-dbc`.

use std::fmt::Write as _;

use super::contract::{DAMPER_COMMAND, Ids, MESSAGES, Message, PLANT_STATUS, Sender, SignalType};

fn node(s: Sender) -> &'static str {
    match s {
        Sender::Plant => "Plant",
        Sender::Controller => "Controller",
        Sender::Vehicle => "Vehicle",
    }
}

fn comment(name: &str) -> &'static str {
    match name {
        "PlantForces" => {
            "Brush-to-rail contact pressures (positive while pressing) and the plant tick, every tick."
        }
        "PlantMotion" => {
            "Collector body displacement, velocity, acceleration; positive downward, every tick."
        }
        "PlantRails" => {
            "Rail displacement under the collector, position within the span, vehicle speed, every tick."
        }
        "PlantStatus" => {
            "Plant state, fault bits and counters, every status interval (see the file comment); \
             the 16-bit counters Overruns, RejectedCommands and ContactLostTicks wrap modulo 65536."
        }
        "PlantContact" => {
            "Each brush on its rail (1) or off it, its distance off the rail, and the lift-offs so far \
             (wraps modulo 65536); every tick, sent only with one-sided contact (collector.contact = unilateral)."
        }
        "DamperCommand" => {
            "Active damper command from the controller under test; Counter must advance by 1 each frame."
        }
        "SpeedCommand" => {
            "Vehicle speed from a vehicle model, when the plant's speed source is the bus."
        }
        "VehicleMotion" => {
            "Vehicle heave at the collector attachment (positive downward), read when the window model takes heave from the bus (rail_model.heave_from_bus)."
        }
        _ => "",
    }
}

/// What a DBC depends on beyond the signal table: the ids, the tick rate, the status interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// Frame ids.
    pub ids: Ids,
    /// Plant tick rate, Hz.
    pub rate_hz: f64,
    /// `PlantStatus` every this many ticks.
    pub status_every: u32,
}

impl Default for Layout {
    /// The default contract: default ids, 1 kHz, status every 10 ticks.
    fn default() -> Layout {
        Layout {
            ids: Ids::default(),
            rate_hz: 1000.0,
            status_every: PLANT_STATUS.every_ticks,
        }
    }
}

impl Layout {
    /// The id of message `m` in this layout.
    pub fn id(&self, m: &Message) -> u16 {
        self.ids.of(m.name).unwrap_or(m.default_id)
    }

    /// Cycle time of `m` in whole ms as `GenMsgCycleTime` needs (0: event-driven),
    /// at least 1 ms for a periodic message.
    pub fn cycle_ms(&self, m: &Message) -> u64 {
        let ticks = if m.name == PLANT_STATUS.name {
            self.status_every
        } else {
            m.every_ticks
        };
        if ticks == 0 {
            return 0;
        }
        ((ticks as f64 * 1000.0 / self.rate_hz).round() as u64).max(1)
    }
}

/// The DBC text of the contract for `layout`.
pub fn dbc_text(layout: &Layout) -> String {
    let mut s = String::new();
    s.push_str("VERSION \"collector-hil 1\"\n\nNS_ :\n\tCM_\n\tBA_DEF_\n\tBA_\n\tVAL_\n\tBA_DEF_DEF_\n\tSIG_VALTYPE_\n\nBS_:\n\nBU_: Plant Controller Vehicle\n\n");
    for m in MESSAGES.iter() {
        let receiver = if m.sender == Sender::Plant {
            "Controller"
        } else {
            "Plant"
        };
        let _ = writeln!(s, "BO_ {} {}: 8 {}", layout.id(m), m.name, node(m.sender));
        for g in m.signals {
            let sign = if g.kind == SignalType::Signed {
                '-'
            } else {
                '+'
            };
            let _ = writeln!(
                s,
                " SG_ {} : {}|{}@1{} ({},{}) [{}|{}] \"{}\" {}",
                g.name, g.start, g.len, sign, g.factor, g.offset, g.min, g.max, g.unit, receiver
            );
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "CM_ \"collector-hil CAN contract at a {} Hz plant tick, PlantStatus every {} ticks; \
         GenMsgCycleTime is in whole ms (at least 1).\";",
        layout.rate_hz, layout.status_every
    );
    for m in MESSAGES.iter() {
        let _ = writeln!(s, "CM_ BO_ {} \"{}\";", layout.id(m), comment(m.name));
    }
    s.push_str(
        "BA_DEF_ BO_ \"GenMsgCycleTime\" INT 0 65535;\nBA_DEF_DEF_ \"GenMsgCycleTime\" 0;\n",
    );
    for m in MESSAGES.iter() {
        let _ = writeln!(
            s,
            "BA_ \"GenMsgCycleTime\" BO_ {} {};",
            layout.id(m),
            layout.cycle_ms(m)
        );
    }
    let _ = writeln!(
        s,
        "VAL_ {} Mode 0 \"Passive\" 1 \"Force\" 2 \"DampingCoefficient\" ;",
        layout.id(&DAMPER_COMMAND)
    );
    let _ = writeln!(
        s,
        "VAL_ {} State 0 \"Init\" 1 \"Running\" 2 \"Fault\" 3 \"BusDown\" ;",
        layout.id(&PLANT_STATUS)
    );
    for m in MESSAGES.iter() {
        for g in m.signals.iter().filter(|g| g.kind == SignalType::Float32) {
            let _ = writeln!(s, "SIG_VALTYPE_ {} {} : 1;", layout.id(m), g.name);
        }
    }
    s
}
