//! The CAN contract: frames, the message/signal table that `hil-config/collector-hil.dbc`
//! describes (a test parses the DBC and compares every signal), the codec, and
//! the bus trait with an in-process and a SocketCAN implementation.
//!
//! Layout: classical CAN, standard ids, 8-byte frames, little-endian (Intel)
//! signals. Signals are SI on the bus except where the contract names mm, mm/s
//! and km/h. Displacements, velocities and accelerations are positive downward.

use std::fmt;

/// A classical CAN frame: id, length, up to 8 data bytes. `Copy`, no allocation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Frame {
    /// 11-bit standard identifier.
    pub id: u16,
    /// Data length in bytes: 0..=8, or up to 64 for a received CAN FD frame (only the
    /// first 8 are kept; no message of the contract is longer, so the plant rejects it).
    pub len: u8,
    /// Payload; bytes past `len` are zero.
    pub data: [u8; 8],
}

impl Frame {
    /// A full 8-byte frame.
    pub fn new(id: u16, data: [u8; 8]) -> Frame {
        Frame { id, len: 8, data }
    }

    /// A frame as received: `id`, the payload's true length, its first 8 bytes.
    pub fn received(id: u32, payload: &[u8]) -> Frame {
        let mut data = [0u8; 8];
        let kept = payload.len().min(8);
        data[..kept].copy_from_slice(&payload[..kept]);
        Frame {
            id: id as u16,
            len: payload.len() as u8,
            data,
        }
    }

    /// The payload (at most the 8 bytes kept).
    pub fn payload(&self) -> &[u8] {
        &self.data[..(self.len as usize).min(8)]
    }
}

impl fmt::Display for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:03X}#", self.id)?;
        for b in self.payload() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

/// How a signal's raw bits are read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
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
    pub kind: Kind,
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
    kind: Kind,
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

use Kind::{Float32, Signed, Unsigned};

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

/// Every message of the contract.
pub const MESSAGES: [Message; 6] = [
    PLANT_FORCES,
    PLANT_MOTION,
    PLANT_RAILS,
    PLANT_STATUS,
    DAMPER_COMMAND,
    SPEED_COMMAND,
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

fn raw_range(s: &Signal) -> (i64, i64) {
    match s.kind {
        Kind::Unsigned => (0, ((1u64 << s.len) - 1) as i64),
        Kind::Signed => (-(1i64 << (s.len - 1)), (1i64 << (s.len - 1)) - 1),
        Kind::Float32 => (0, u32::MAX as i64),
    }
}

fn put_bits(data: &mut [u8; 8], start: u8, len: u8, bits: u64) {
    let word = u64::from_le_bytes(*data);
    let mask = if len == 64 {
        u64::MAX
    } else {
        ((1u64 << len) - 1) << start
    };
    *data = ((word & !mask) | ((bits << start) & mask)).to_le_bytes();
}

fn get_bits(data: &[u8; 8], start: u8, len: u8) -> u64 {
    let word = u64::from_le_bytes(*data);
    let v = word >> start;
    if len == 64 {
        v
    } else {
        v & ((1u64 << len) - 1)
    }
}

/// Write `value` (physical units) into `data`; returns `true` if it had to be saturated.
pub fn encode(s: &Signal, value: f64, data: &mut [u8; 8]) -> bool {
    if s.kind == Kind::Float32 {
        put_bits(data, s.start, 32, (value as f32).to_bits() as u64);
        return false;
    }
    let (lo, hi) = raw_range(s);
    let raw = ((value - s.offset) / s.factor).round();
    let (raw, saturated) = if raw.is_nan() {
        (0, true)
    } else if raw < lo as f64 {
        (lo, true)
    } else if raw > hi as f64 {
        (hi, true)
    } else {
        (raw as i64, false)
    };
    put_bits(data, s.start, s.len, raw as u64);
    saturated
}

/// Read a signal's physical value from `data`.
pub fn decode(s: &Signal, data: &[u8; 8]) -> f64 {
    let bits = get_bits(data, s.start, s.len);
    let raw = match s.kind {
        Kind::Unsigned => bits as f64,
        Kind::Signed => {
            let shift = 64 - s.len as u32;
            (((bits << shift) as i64) >> shift) as f64
        }
        Kind::Float32 => return f32::from_bits(bits as u32) as f64,
    };
    raw * s.factor + s.offset
}

/// The frame ids in use (from the config).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ids {
    /// `PlantForces`.
    pub plant_forces: u16,
    /// `PlantMotion`.
    pub plant_motion: u16,
    /// `PlantRails`.
    pub plant_rails: u16,
    /// `PlantStatus`.
    pub plant_status: u16,
    /// `DamperCommand`.
    pub damper_command: u16,
    /// `SpeedCommand`.
    pub speed_command: u16,
}

impl Ids {
    /// The id of the message called `name`, if it is one of the contract's.
    pub fn of(&self, name: &str) -> Option<u16> {
        Some(match name {
            "PlantForces" => self.plant_forces,
            "PlantMotion" => self.plant_motion,
            "PlantRails" => self.plant_rails,
            "PlantStatus" => self.plant_status,
            "DamperCommand" => self.damper_command,
            "SpeedCommand" => self.speed_command,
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
            damper_command: DAMPER_COMMAND.default_id,
            speed_command: SPEED_COMMAND.default_id,
        }
    }
}

/// Encode a whole message from values in signal order; returns the frame and whether any saturated.
pub fn encode_message(m: &Message, id: u16, values: &[f64]) -> (Frame, bool) {
    debug_assert_eq!(values.len(), m.signals.len());
    let mut data = [0u8; 8];
    let mut saturated = false;
    for (s, &v) in m.signals.iter().zip(values) {
        saturated |= encode(s, v, &mut data);
    }
    (Frame::new(id, data), saturated)
}

/// A bus problem.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The OS said no.
    #[error("CAN interface {interface}")]
    Io {
        /// Interface name.
        interface: String,
        /// Cause.
        source: std::io::Error,
    },
    /// CAN FD asked of an interface that cannot carry it.
    #[error(
        "CAN interface {interface} has MTU {mtu}, not 72: it cannot carry CAN FD \
         (vcan: `ip link set {interface} mtu 72`; hardware: `ip link set {interface} type can ... fd on`)"
    )]
    NotFd {
        /// Interface name.
        interface: String,
        /// Its MTU.
        mtu: u32,
    },
    /// The peer of an in-process bus is gone.
    #[error("in-process bus: peer disconnected")]
    Disconnected,
}

/// A CAN bus as the real-time loop sees it: non-blocking send and receive.
pub trait Bus: Send {
    /// Queue a frame; `Ok(false)` if the transmit queue is full (dropped, caller counts).
    fn send(&mut self, frame: &Frame) -> Result<bool, BusError>;
    /// The next received frame, if any, without blocking.
    fn try_recv(&mut self) -> Result<Option<Frame>, BusError>;
    /// A description for logs.
    fn describe(&self) -> String;
}

/// One end of an in-process bus: what one end sends, the other receives.
pub struct InProcessBus {
    tx: crossbeam_channel::Sender<Frame>,
    rx: crossbeam_channel::Receiver<Frame>,
}

impl InProcessBus {
    /// Two connected ends, each queue bounded at `capacity` frames.
    pub fn pair(capacity: usize) -> (InProcessBus, InProcessBus) {
        let (a_tx, b_rx) = crossbeam_channel::bounded(capacity);
        let (b_tx, a_rx) = crossbeam_channel::bounded(capacity);
        (
            InProcessBus { tx: a_tx, rx: a_rx },
            InProcessBus { tx: b_tx, rx: b_rx },
        )
    }
}

impl Bus for InProcessBus {
    fn send(&mut self, frame: &Frame) -> Result<bool, BusError> {
        match self.tx.try_send(*frame) {
            Ok(()) => Ok(true),
            Err(crossbeam_channel::TrySendError::Full(_)) => Ok(false),
            Err(crossbeam_channel::TrySendError::Disconnected(_)) => Err(BusError::Disconnected),
        }
    }

    fn try_recv(&mut self) -> Result<Option<Frame>, BusError> {
        match self.rx.try_recv() {
            Ok(f) => Ok(Some(f)),
            Err(crossbeam_channel::TryRecvError::Empty) => Ok(None),
            Err(crossbeam_channel::TryRecvError::Disconnected) => Err(BusError::Disconnected),
        }
    }

    fn describe(&self) -> String {
        "in-process bus".into()
    }
}

/// A Linux SocketCAN raw socket (classical CAN), non-blocking.
pub struct SocketCanBus {
    socket: Socket,
    interface: String,
}

/// A classical socket, or a CAN FD one that sends with bit-rate switching.
enum Socket {
    Classical(socketcan::CanSocket),
    Fd(socketcan::CanFdSocket),
}

/// Interface MTU of a CAN FD capable device (`struct canfd_frame`).
const CANFD_MTU: u32 = 72;

impl SocketCanBus {
    /// Open `interface` (e.g. `vcan0`, `can0`) non-blocking, classical CAN.
    pub fn open(interface: &str) -> Result<SocketCanBus, BusError> {
        Self::open_with(interface, false)
    }

    /// Open `interface` non-blocking for CAN FD: frames go out as FD frames with
    /// bit-rate switching; classical and FD frames are received.
    pub fn open_fd(interface: &str) -> Result<SocketCanBus, BusError> {
        Self::open_with(interface, true)
    }

    /// Open `interface` non-blocking, CAN FD when `fd` (the interface must have MTU 72).
    pub fn open_with(interface: &str, fd: bool) -> Result<SocketCanBus, BusError> {
        use socketcan::Socket as _;
        let io = |source| BusError::Io {
            interface: interface.to_string(),
            source,
        };
        let socket = if fd {
            let mtu = std::fs::read_to_string(format!("/sys/class/net/{interface}/mtu"))
                .map_err(io)?
                .trim()
                .parse::<u32>()
                .unwrap_or(0);
            if mtu < CANFD_MTU {
                return Err(BusError::NotFd {
                    interface: interface.to_string(),
                    mtu,
                });
            }
            let socket = socketcan::CanFdSocket::open(interface).map_err(io)?;
            socket.set_nonblocking(true).map_err(io)?;
            Socket::Fd(socket)
        } else {
            let socket = socketcan::CanSocket::open(interface).map_err(io)?;
            socket.set_nonblocking(true).map_err(io)?;
            Socket::Classical(socket)
        };
        Ok(SocketCanBus {
            socket,
            interface: interface.to_string(),
        })
    }

    /// Whether frames are sent as CAN FD.
    pub fn is_fd(&self) -> bool {
        matches!(self.socket, Socket::Fd(_))
    }

    fn io_error(&self, source: std::io::Error) -> BusError {
        BusError::Io {
            interface: self.interface.clone(),
            source,
        }
    }
}

impl Bus for SocketCanBus {
    fn send(&mut self, frame: &Frame) -> Result<bool, BusError> {
        use socketcan::{EmbeddedFrame, Socket as _, StandardId};
        let id = StandardId::new(frame.id).expect("ids are validated to 11 bits");
        let sent = match &self.socket {
            Socket::Classical(s) => {
                let f = socketcan::CanFrame::new(id, frame.payload())
                    .expect("payload is at most 8 bytes");
                s.write_frame(&f)
            }
            Socket::Fd(s) => {
                let f = socketcan::CanFdFrame::with_flags(
                    id,
                    frame.payload(),
                    socketcan::frame::FdFlags::BRS,
                )
                .expect("payload is at most 8 bytes");
                s.write_frame(&f)
            }
        };
        match sent {
            Ok(()) => Ok(true),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(false),
            Err(e) if e.raw_os_error() == Some(libc::ENOBUFS) => Ok(false),
            Err(source) => Err(self.io_error(source)),
        }
    }

    fn try_recv(&mut self) -> Result<Option<Frame>, BusError> {
        use socketcan::{CanAnyFrame, EmbeddedFrame, Frame as _, Socket as _};
        loop {
            // Remote, error and extended-id frames are not part of the contract: skipped.
            let read = match &self.socket {
                Socket::Classical(s) => s.read_frame().map(|f| {
                    (!(f.is_extended() || f.is_remote_frame() || f.is_error_frame()))
                        .then(|| Frame::received(f.raw_id(), f.data()))
                }),
                Socket::Fd(s) => s.read_frame().map(|f| match f {
                    CanAnyFrame::Normal(f) if !f.is_extended() => {
                        Some(Frame::received(f.raw_id(), f.data()))
                    }
                    CanAnyFrame::Fd(f) if !f.is_extended() => {
                        Some(Frame::received(f.raw_id(), f.data()))
                    }
                    _ => None,
                }),
            };
            match read {
                Ok(Some(frame)) => return Ok(Some(frame)),
                Ok(None) => continue,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(None),
                Err(source) => return Err(self.io_error(source)),
            }
        }
    }

    fn describe(&self) -> String {
        let kind = if self.is_fd() { "CAN FD" } else { "CAN" };
        format!("SocketCAN {} ({kind})", self.interface)
    }
}

/// Worst-case bits on the wire for a classical 8-byte standard frame, with stuffing.
pub const BITS_PER_FRAME: f64 = 135.0;

/// Worst-case bits of an 8-byte CAN FD frame (11-bit id, bit-rate switch) sent at
/// the nominal rate: arbitration (17 bits, 4 stuff bits), then CRC delimiter, ACK,
/// EOF and intermission (13).
pub const FD_NOMINAL_BITS: f64 = 34.0;

/// Worst-case bits of the same frame at the data rate: ESI, DLC and 64 data bits
/// (69, 17 stuff bits), stuff count and CRC-17 (21, 6 fixed stuff bits).
pub const FD_DATA_BITS: f64 = 113.0;

/// Seconds on the wire per 8-byte frame: classical at `bitrate`, or CAN FD with the
/// data phase at `data_bitrate`.
pub fn frame_time(bitrate: f64, data_bitrate: Option<f64>) -> f64 {
    match data_bitrate {
        None => BITS_PER_FRAME / bitrate,
        Some(data) => FD_NOMINAL_BITS / bitrate + FD_DATA_BITS / data,
    }
}

/// Bus load (0..) for a plant at `rate_hz` on a bus of `bitrate` bit/s (CAN FD when
/// `data_bitrate` is given): plant frames, one `DamperCommand` per tick, and a
/// `SpeedCommand` per tick when that is the speed source.
pub fn bus_load(
    rate_hz: f64,
    bitrate: f64,
    data_bitrate: Option<f64>,
    status_every: u32,
    speed_frames: bool,
) -> f64 {
    let per_tick =
        3.0 + 1.0 / status_every.max(1) as f64 + 1.0 + if speed_frames { 1.0 } else { 0.0 };
    per_tick * rate_hz * frame_time(bitrate, data_bitrate)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signals_round_trip_and_saturate_with_a_flag() {
        let mut d = [0u8; 8];
        for m in MESSAGES {
            for s in m.signals {
                let v = if s.kind == Kind::Float32 {
                    -1234.5
                } else {
                    s.min + 0.37 * (s.max - s.min)
                };
                assert!(!encode(s, v, &mut d), "{}.{}", m.name, s.name);
                let back = decode(s, &d);
                assert!(
                    (back - v).abs() <= s.factor.abs() / 2.0 + 1e-9,
                    "{}.{}: {v} → {back}",
                    m.name,
                    s.name
                );
            }
        }
        let s = &PLANT_MOTION.signals[0];
        assert!(encode(s, 1000.0, &mut d));
        assert!((decode(s, &d) - s.max).abs() < 1e-9);
        assert!(encode(s, f64::NAN, &mut d));
    }

    #[test]
    fn signals_do_not_overlap_and_fit_in_8_bytes() {
        for m in MESSAGES {
            let mut used = 0u64;
            for s in m.signals {
                assert!(s.start as u32 + s.len as u32 <= 64, "{}.{}", m.name, s.name);
                let mask = if s.len == 64 {
                    u64::MAX
                } else {
                    ((1u64 << s.len) - 1) << s.start
                };
                assert_eq!(used & mask, 0, "{}.{} overlaps", m.name, s.name);
                used |= mask;
            }
        }
    }

    #[test]
    fn load_at_1khz_fits_and_10khz_does_not() {
        assert!(bus_load(1000.0, 1e6, None, 10, false) < 0.7);
        assert!(bus_load(10000.0, 1e6, None, 10, false) > 1.0);
    }

    #[test]
    fn can_fd_carries_2khz_where_classical_cannot() {
        let classical = bus_load(2000.0, 1e6, None, 10, false);
        let fd = bus_load(2000.0, 1e6, Some(5e6), 10, false);
        assert!(
            classical > 0.7 && fd < 0.7,
            "classical {classical}, FD {fd}"
        );
        // With the data phase at the nominal rate, FD costs more than classical (longer CRC).
        assert!(frame_time(1e6, Some(1e6)) > frame_time(1e6, None));
    }
}
