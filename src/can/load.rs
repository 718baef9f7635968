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
