//! Writes the DBC description of the CAN contract from [`crate::can::MESSAGES`].
//!
//! `hil-config/collector-hil.dbc` is this text, committed for outside tools
//! (cantools, SavvyCAN, candump decoders); `collector-hil dbc` prints it and a
//! test checks the committed file is current and parses with `can-dbc`.

use std::fmt::Write as _;

use crate::can::{Kind, MESSAGES, Sender};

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
        "PlantStatus" => "Plant state, fault bits and counters, every 10 ticks.",
        "DamperCommand" => {
            "Active damper command from the controller under test; Counter must advance by 1 each frame."
        }
        "SpeedCommand" => {
            "Vehicle speed from a vehicle model, when the plant's speed source is the bus."
        }
        _ => "",
    }
}

/// The DBC text for the default 1 kHz tick rate.
pub fn dbc_text() -> String {
    let mut s = String::new();
    s.push_str("VERSION \"collector-hil 1\"\n\nNS_ :\n\tCM_\n\tBA_DEF_\n\tBA_\n\tVAL_\n\tBA_DEF_DEF_\n\tSIG_VALTYPE_\n\nBS_:\n\nBU_: Plant Controller Vehicle\n\n");
    for m in MESSAGES {
        let receiver = if m.sender == Sender::Plant {
            "Controller"
        } else {
            "Plant"
        };
        let _ = writeln!(s, "BO_ {} {}: 8 {}", m.default_id, m.name, node(m.sender));
        for g in m.signals {
            let sign = if g.kind == Kind::Signed { '-' } else { '+' };
            let _ = writeln!(
                s,
                " SG_ {} : {}|{}@1{} ({},{}) [{}|{}] \"{}\" {}",
                g.name, g.start, g.len, sign, g.factor, g.offset, g.min, g.max, g.unit, receiver
            );
        }
        s.push('\n');
    }
    for m in MESSAGES {
        let _ = writeln!(s, "CM_ BO_ {} \"{}\";", m.default_id, comment(m.name));
    }
    s.push_str(
        "BA_DEF_ BO_ \"GenMsgCycleTime\" INT 0 65535;\nBA_DEF_DEF_ \"GenMsgCycleTime\" 0;\n",
    );
    for m in MESSAGES {
        let _ = writeln!(
            s,
            "BA_ \"GenMsgCycleTime\" BO_ {} {};",
            m.default_id, m.every_ticks
        );
    }
    s.push_str("VAL_ 512 Mode 0 \"Passive\" 1 \"Force\" 2 \"DampingCoefficient\" ;\n");
    s.push_str("VAL_ 259 State 0 \"Init\" 1 \"Running\" 2 \"Fault\" ;\n");
    for m in MESSAGES {
        for g in m.signals.iter().filter(|g| g.kind == Kind::Float32) {
            let _ = writeln!(s, "SIG_VALTYPE_ {} {} : 1;", m.default_id, g.name);
        }
    }
    s
}
