//! Bus load on the wire: worst-case bits per frame and the configuration's load.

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
/// `data_bitrate` is given): plant frames (`PlantContact` too with one-sided contact,
/// `contact_frames`), one `DamperCommand` per tick, and a `SpeedCommand` per tick when
/// that is the speed source.
pub fn bus_load(
    rate_hz: f64,
    bitrate: f64,
    data_bitrate: Option<f64>,
    status_every: u32,
    speed_frames: bool,
    contact_frames: bool,
) -> f64 {
    let per_tick = 3.0
        + 1.0 / status_every.max(1) as f64
        + 1.0
        + if speed_frames { 1.0 } else { 0.0 }
        + if contact_frames { 1.0 } else { 0.0 };
    per_tick * rate_hz * frame_time(bitrate, data_bitrate)
}

/// Largest bus load accepted on a CAN interface (the in-process bus has no limit).
pub const MAX_BUS_LOAD: f64 = 0.70;

/// `1000000 bit/s`, or `CAN FD 1000000/5000000 bit/s`.
pub fn describe_bitrate(bitrate: f64, data_bitrate: Option<f64>) -> String {
    match data_bitrate {
        None => format!("{bitrate} bit/s"),
        Some(d) => format!("CAN FD {bitrate}/{d} bit/s"),
    }
}

/// A configuration whose frames would not fit on a CAN interface.
#[derive(Debug, thiserror::Error)]
#[error(
    "hil.rate = {rate_hz} Hz: bus load {:.1} % on {} exceeds the {:.0} % limit by {:.1} points on CAN interface `{interface}`: lower hil.rate, raise hil.bitrate_bit_per_s, use CAN FD (hil.can_fd), send status less often, or run on `--interface inprocess` (no bus, no limit)",
    load * 100.0,
    describe_bitrate(*bitrate, *data_bitrate),
    MAX_BUS_LOAD * 100.0,
    (load - MAX_BUS_LOAD) * 100.0
)]
pub struct BusLoadTooHigh {
    /// The interface it was to run on.
    pub interface: String,
    /// Plant rate, Hz.
    pub rate_hz: f64,
    /// Load (0..).
    pub load: f64,
    /// Nominal bit rate, bit/s.
    pub bitrate: f64,
    /// CAN FD data bit rate, bit/s.
    pub data_bitrate: Option<f64>,
}
