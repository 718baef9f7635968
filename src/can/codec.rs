//! Signal encoding and decoding (saturation reported, never silent).

use super::contract::*;
use super::frame::Frame;
use crate::units::KMH_PER_M_PER_S;

fn raw_range(s: &Signal) -> (i64, i64) {
    match s.kind {
        SignalType::Unsigned => (0, ((1u64 << s.len) - 1) as i64),
        SignalType::Signed => (-(1i64 << (s.len - 1)), (1i64 << (s.len - 1)) - 1),
        SignalType::Float32 => (0, u32::MAX as i64),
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
    if s.kind == SignalType::Float32 {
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
        SignalType::Unsigned => bits as f64,
        SignalType::Signed => {
            let shift = 64 - s.len as u32;
            (((bits << shift) as i64) >> shift) as f64
        }
        SignalType::Float32 => return f32::from_bits(bits as u32) as f64,
    };
    raw * s.factor + s.offset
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

/// Build a `DamperCommand` frame (for controllers and tests).
pub fn damper_command(id: u16, mode: u8, counter: u8, force: f64, coefficient: f64) -> Frame {
    encode_message(
        &DAMPER_COMMAND,
        id,
        &[mode as f64, counter as f64, coefficient, force],
    )
    .0
}

/// Build a `SpeedCommand` frame, speed in m/s.
pub fn speed_command(id: u16, speed: f64, counter: u8) -> Frame {
    encode_message(
        &SPEED_COMMAND,
        id,
        &[speed * KMH_PER_M_PER_S, counter as f64],
    )
    .0
}
