//! Classical and FD CAN frames as plain `Copy` values.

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
