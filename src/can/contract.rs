//! The contract: the message/signal table that `hil-config/collector-hil.dbc`
//! describes (a test parses the DBC and compares every signal), value tables and ids.
//!
//! Layout: classical CAN, standard ids, 8-byte frames, little-endian (Intel)
//! signals. Signals are SI on the bus except where the contract names mm, mm/s
//! and km/h. Displacements, velocities and accelerations are positive downward.

/// How a signal's raw bits are read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignalType {
    /// Unsigned integer.
    Unsigned,
    /// Two's-complement signed integer.
    Signed,
    /// IEEE-754 single precision (32 bits).
    Float32,
}

/// One signal of a message: bit layout, scaling, range, unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Signal {
    /// DBC name.
    pub name: &'static str,
    /// Start bit (little-endian numbering).
    pub start: u8,
    /// Length in bits.
    pub len: u8,
    /// Raw interpretation.
    pub kind: SignalType,
    /// Physical = raw × factor + offset.
    pub factor: f64,
    /// Physical offset.
    pub offset: f64,
    /// Smallest physical value.
    pub min: f64,
    /// Largest physical value.
    pub max: f64,
    /// Unit string as in the DBC.
    pub unit: &'static str,
}

/// Who sends a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sender {
    /// The plant emulator.
    Plant,
    /// The controller under test.
    Controller,
    /// A vehicle model (speed source).
    Vehicle,
}

/// One message of the contract.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Message {
    /// DBC name.
    pub name: &'static str,
    /// Default id (the config may move it).
    pub default_id: u16,
    /// Sender.
    pub sender: Sender,
    /// Sent every this many plant ticks (0: event or controller-timed).
    pub every_ticks: u32,
    /// Signals.
    pub signals: &'static [Signal],
}

/// Table shorthand: one signal with zero offset.
#[allow(clippy::too_many_arguments)]
const fn sig(
    name: &'static str,
    start: u8,
    len: u8,
    kind: SignalType,
    factor: f64,
    min: f64,
    max: f64,
    unit: &'static str,
) -> Signal {
    Signal {
        name,
        start,
        len,
        kind,
        factor,
        offset: 0.0,
        min,
        max,
        unit,
    }
}

use SignalType::{Float32, Signed, Unsigned};

/// `PlantForces`: brush contact pressures (N) and the tick counter.
pub const PLANT_FORCES: Message = Message {
    name: "PlantForces",
    default_id: 0x100,
    sender: Sender::Plant,
    every_ticks: 1,
    signals: &[
        sig("BrushForceUpper", 0, 16, Signed, 0.1, -3276.8, 3276.7, "N"),
        sig("BrushForceLower", 16, 16, Signed, 0.1, -3276.8, 3276.7, "N"),
        sig("Tick", 32, 32, Unsigned, 1.0, 0.0, 4294967295.0, ""),
    ],
};

/// `PlantMotion`: collector displacement (mm), velocity (mm/s), acceleration (m/s²).
pub const PLANT_MOTION: Message = Message {
    name: "PlantMotion",
    default_id: 0x101,
    sender: Sender::Plant,
    every_ticks: 1,
    signals: &[
        sig(
            "CollectorDisp",
            0,
            16,
            Signed,
            0.005,
            -163.84,
            163.835,
            "mm",
        ),
        sig("CollectorVel", 16, 16, Signed, 0.1, -3276.8, 3276.7, "mm/s"),
        sig(
            "CollectorAcc",
            32,
            16,
            Signed,
            0.01,
            -327.68,
            327.67,
            "m/s^2",
        ),
    ],
};

/// `PlantRails`: rail displacement under the collector (mm), span position (0–1), speed (km/h).
pub const PLANT_RAILS: Message = Message {
    name: "PlantRails",
    default_id: 0x102,
    sender: Sender::Plant,
    every_ticks: 1,
    signals: &[
        sig("RailDispUpper", 0, 16, Signed, 0.001, -32.768, 32.767, "mm"),
        sig(
            "RailDispLower",
            16,
            16,
            Signed,
            0.001,
            -32.768,
            32.767,
            "mm",
        ),
        sig(
            "SpanPosition",
            32,
            16,
            Unsigned,
            1.0 / 65535.0,
            0.0,
            1.0,
            "",
        ),
        sig("Speed", 48, 16, Unsigned, 0.01, 0.0, 655.35, "km/h"),
    ],
};

/// `PlantStatus`: state, fault bits and counters, every 10 ticks by default.
pub const PLANT_STATUS: Message = Message {
    name: "PlantStatus",
    default_id: 0x103,
    sender: Sender::Plant,
    every_ticks: 10,
    signals: &[
        sig("State", 0, 4, Unsigned, 1.0, 0.0, 15.0, ""),
        sig("ActiveMode", 4, 4, Unsigned, 1.0, 0.0, 15.0, ""),
        sig("CommandStale", 8, 1, Unsigned, 1.0, 0.0, 1.0, ""),
        sig("ContactLost", 9, 1, Unsigned, 1.0, 0.0, 1.0, ""),
        sig("FaultOverrun", 10, 1, Unsigned, 1.0, 0.0, 1.0, ""),
        sig("FaultSaturated", 11, 1, Unsigned, 1.0, 0.0, 1.0, ""),
        sig("Overruns", 16, 16, Unsigned, 1.0, 0.0, 65535.0, ""),
        sig("RejectedCommands", 32, 16, Unsigned, 1.0, 0.0, 65535.0, ""),
        sig("ContactLostTicks", 48, 16, Unsigned, 1.0, 0.0, 65535.0, ""),
        // Inserted faults active in this tick, by category (docs/faults.md); appended so
        // the signal indices above stay put.
        sig("FaultFrames", 12, 1, Unsigned, 1.0, 0.0, 1.0, ""),
        sig("FaultSignal", 13, 1, Unsigned, 1.0, 0.0, 1.0, ""),
        sig("FaultActuator", 14, 1, Unsigned, 1.0, 0.0, 1.0, ""),
        sig("FaultRail", 15, 1, Unsigned, 1.0, 0.0, 1.0, ""),
    ],
};

/// `PlantContact`: each brush on its rail or off it, and how far off (mm), with one-sided
/// contact (`collector.contact = "unilateral"`; not sent for the report's linear contact,
/// whose brushes never leave: its `PlantStatus.ContactLost` says where pressure is <= 0).
pub const PLANT_CONTACT: Message = Message {
    name: "PlantContact",
    default_id: 0x104,
    sender: Sender::Plant,
    every_ticks: 1,
    signals: &[
        sig("ContactUpper", 0, 1, Unsigned, 1.0, 0.0, 1.0, ""),
        sig("ContactLower", 1, 1, Unsigned, 1.0, 0.0, 1.0, ""),
        sig("GapUpper", 16, 16, Unsigned, 0.001, 0.0, 65.535, "mm"),
        sig("GapLower", 32, 16, Unsigned, 0.001, 0.0, 65.535, "mm"),
        sig("LiftOffs", 48, 16, Unsigned, 1.0, 0.0, 65535.0, ""),
    ],
};

/// `DamperCommand`: from the controller under test.
pub const DAMPER_COMMAND: Message = Message {
    name: "DamperCommand",
    default_id: 0x200,
    sender: Sender::Controller,
    every_ticks: 1,
    signals: &[
        sig("Mode", 0, 8, Unsigned, 1.0, 0.0, 2.0, ""),
        sig("Counter", 8, 8, Unsigned, 1.0, 0.0, 255.0, ""),
        sig("DamperCoeff", 16, 16, Unsigned, 1.0, 0.0, 65535.0, "N.s/m"),
        sig("DamperForce", 32, 32, Float32, 1.0, -1.0e6, 1.0e6, "N"),
    ],
};

/// `SpeedCommand`: vehicle speed from a vehicle model (optional speed source).
pub const SPEED_COMMAND: Message = Message {
    name: "SpeedCommand",
    default_id: 0x201,
    sender: Sender::Vehicle,
    every_ticks: 1,
    signals: &[
        sig("Speed", 0, 16, Unsigned, 0.01, 0.0, 655.35, "km/h"),
        sig("Counter", 16, 8, Unsigned, 1.0, 0.0, 255.0, ""),
    ],
};

/// `VehicleMotion`: the vehicle-side attachment's heave (mm, mm/s), from a vehicle model
/// on the bench; taken only when the config's window model reads heave from the bus.
pub const VEHICLE_MOTION: Message = Message {
    name: "VehicleMotion",
    default_id: 0x202,
    sender: Sender::Vehicle,
    every_ticks: 1,
    signals: &[
        sig("HeaveDisp", 0, 16, Signed, 0.01, -327.68, 327.67, "mm"),
        sig("HeaveVel", 16, 16, Signed, 0.1, -3276.8, 3276.7, "mm/s"),
        sig("Counter", 32, 8, Unsigned, 1.0, 0.0, 255.0, ""),
    ],
};

/// Every message of the contract.
pub const MESSAGES: [Message; 8] = [
    PLANT_FORCES,
    PLANT_MOTION,
    PLANT_RAILS,
    PLANT_STATUS,
    PLANT_CONTACT,
    DAMPER_COMMAND,
    SPEED_COMMAND,
    VEHICLE_MOTION,
];

/// `DamperCommand.Mode` values.
pub const MODE_PASSIVE: u8 = 0;
/// Collector–vehicle force.
pub const MODE_FORCE: u8 = 1;
/// Collector–brush damping coefficient.
pub const MODE_DAMPING: u8 = 2;

/// `PlantStatus.State` values.
pub const STATE_RUNNING: u8 = 1;
/// Fault (overrun policy tripped).
pub const STATE_FAULT: u8 = 2;
/// The bus failed (error on send or receive): passive, reopening the interface with
/// backoff; back to `Running` once it is open again.
pub const STATE_BUS_DOWN: u8 = 3;

/// Signals by name, as typed constants (never `signals[k]` elsewhere).
pub mod signal {
    use super::*;

    /// `PlantForces.BrushForceUpper`.
    pub const BRUSH_FORCE_UPPER: &Signal = &PLANT_FORCES.signals[0];
    /// `PlantForces.BrushForceLower`.
    pub const BRUSH_FORCE_LOWER: &Signal = &PLANT_FORCES.signals[1];
    /// `PlantForces.Tick`.
    pub const TICK: &Signal = &PLANT_FORCES.signals[2];
    /// `PlantMotion.CollectorDisp`.
    pub const COLLECTOR_DISP: &Signal = &PLANT_MOTION.signals[0];
    /// `PlantMotion.CollectorVel`.
    pub const COLLECTOR_VEL: &Signal = &PLANT_MOTION.signals[1];
    /// `PlantMotion.CollectorAcc`.
    pub const COLLECTOR_ACC: &Signal = &PLANT_MOTION.signals[2];
    /// `PlantRails.RailDispUpper`.
    pub const RAIL_DISP_UPPER: &Signal = &PLANT_RAILS.signals[0];
    /// `PlantRails.RailDispLower`.
    pub const RAIL_DISP_LOWER: &Signal = &PLANT_RAILS.signals[1];
    /// `PlantRails.SpanPosition`.
    pub const SPAN_POSITION: &Signal = &PLANT_RAILS.signals[2];
    /// `PlantRails.Speed`.
    pub const RAILS_SPEED: &Signal = &PLANT_RAILS.signals[3];
    /// `PlantStatus.State`.
    pub const STATUS_STATE: &Signal = &PLANT_STATUS.signals[0];
    /// `PlantStatus.ActiveMode`.
    pub const STATUS_ACTIVE_MODE: &Signal = &PLANT_STATUS.signals[1];
    /// `PlantStatus.CommandStale`.
    pub const STATUS_COMMAND_STALE: &Signal = &PLANT_STATUS.signals[2];
    /// `PlantStatus.ContactLost`.
    pub const STATUS_CONTACT_LOST: &Signal = &PLANT_STATUS.signals[3];
    /// `PlantStatus.FaultOverrun`.
    pub const STATUS_FAULT_OVERRUN: &Signal = &PLANT_STATUS.signals[4];
    /// `PlantStatus.FaultSaturated`.
    pub const STATUS_FAULT_SATURATED: &Signal = &PLANT_STATUS.signals[5];
    /// `PlantStatus.Overruns`.
    pub const STATUS_OVERRUNS: &Signal = &PLANT_STATUS.signals[6];
    /// `PlantStatus.RejectedCommands`.
    pub const STATUS_REJECTED_COMMANDS: &Signal = &PLANT_STATUS.signals[7];
    /// `PlantStatus.ContactLostTicks`.
    pub const STATUS_CONTACT_LOST_TICKS: &Signal = &PLANT_STATUS.signals[8];
    /// `PlantStatus.FaultFrames`: output frames dropped, delayed, or the bus silenced.
    pub const STATUS_FAULT_FRAMES: &Signal = &PLANT_STATUS.signals[9];
    /// `PlantStatus.FaultSignal`: an output signal falsified.
    pub const STATUS_FAULT_SIGNAL: &Signal = &PLANT_STATUS.signals[10];
    /// `PlantStatus.FaultActuator`: the damper actuator stuck or cut.
    pub const STATUS_FAULT_ACTUATOR: &Signal = &PLANT_STATUS.signals[11];
    /// `PlantStatus.FaultRail`: a rail defect, sag or stiffness change.
    pub const STATUS_FAULT_RAIL: &Signal = &PLANT_STATUS.signals[12];
    /// `PlantContact.ContactUpper`: 1 while the upper brush is on its rail.
    pub const CONTACT_UPPER: &Signal = &PLANT_CONTACT.signals[0];
    /// `PlantContact.ContactLower`.
    pub const CONTACT_LOWER: &Signal = &PLANT_CONTACT.signals[1];
    /// `PlantContact.GapUpper`: the upper brush's distance off its rail, mm.
    pub const GAP_UPPER: &Signal = &PLANT_CONTACT.signals[2];
    /// `PlantContact.GapLower`.
    pub const GAP_LOWER: &Signal = &PLANT_CONTACT.signals[3];
    /// `PlantContact.LiftOffs`: lift-offs of both brushes so far (wraps at 2^16).
    pub const LIFT_OFFS: &Signal = &PLANT_CONTACT.signals[4];
    /// `DamperCommand.Mode`.
    pub const COMMAND_MODE: &Signal = &DAMPER_COMMAND.signals[0];
    /// `DamperCommand.Counter`.
    pub const COMMAND_COUNTER: &Signal = &DAMPER_COMMAND.signals[1];
    /// `DamperCommand.DamperCoeff`.
    pub const COMMAND_DAMPER_COEFF: &Signal = &DAMPER_COMMAND.signals[2];
    /// `DamperCommand.DamperForce`.
    pub const COMMAND_DAMPER_FORCE: &Signal = &DAMPER_COMMAND.signals[3];
    /// `SpeedCommand.Speed`.
    pub const SPEED_COMMAND_SPEED: &Signal = &SPEED_COMMAND.signals[0];
    /// `SpeedCommand.Counter`.
    pub const SPEED_COMMAND_COUNTER: &Signal = &SPEED_COMMAND.signals[1];
    /// `VehicleMotion.HeaveDisp`.
    pub const HEAVE_DISP: &Signal = &VEHICLE_MOTION.signals[0];
    /// `VehicleMotion.HeaveVel`.
    pub const HEAVE_VEL: &Signal = &VEHICLE_MOTION.signals[1];
    /// `VehicleMotion.Counter`.
    pub const HEAVE_COUNTER: &Signal = &VEHICLE_MOTION.signals[2];
}

/// The frame ids in use (from the config).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Ids {
    /// `PlantForces`.
    pub plant_forces: u16,
    /// `PlantMotion`.
    pub plant_motion: u16,
    /// `PlantRails`.
    pub plant_rails: u16,
    /// `PlantStatus`.
    pub plant_status: u16,
    /// `PlantContact`.
    pub plant_contact: u16,
    /// `DamperCommand`.
    pub damper_command: u16,
    /// `SpeedCommand`.
    pub speed_command: u16,
    /// `VehicleMotion`.
    pub vehicle_motion: u16,
}

impl Ids {
    /// The id of the message called `name`, if it is one of the contract's.
    pub fn of(&self, name: &str) -> Option<u16> {
        Some(match name {
            "PlantForces" => self.plant_forces,
            "PlantMotion" => self.plant_motion,
            "PlantRails" => self.plant_rails,
            "PlantStatus" => self.plant_status,
            "PlantContact" => self.plant_contact,
            "DamperCommand" => self.damper_command,
            "SpeedCommand" => self.speed_command,
            "VehicleMotion" => self.vehicle_motion,
            _ => return None,
        })
    }
}

impl Default for Ids {
    fn default() -> Ids {
        Ids {
            plant_forces: PLANT_FORCES.default_id,
            plant_motion: PLANT_MOTION.default_id,
            plant_rails: PLANT_RAILS.default_id,
            plant_status: PLANT_STATUS.default_id,
            plant_contact: PLANT_CONTACT.default_id,
            damper_command: DAMPER_COMMAND.default_id,
            speed_command: SPEED_COMMAND.default_id,
            vehicle_motion: VEHICLE_MOTION.default_id,
        }
    }
}
