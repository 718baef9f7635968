//! The candump log format, as `candump -L` writes and `canplayer` reads
//! (can-utils `lib.c`, `sprint_canframe`):
//!
//! ```text
//! (1702612345.123456) vcan0 100#E803D007000000C8     classical: ID#DATA
//! (1702612345.123457) vcan0 100##1E803D007000000C8   CAN FD: ID##<flags nibble><DATA>
//! ```
//!
//! Seconds are zero-padded to 10 digits, microseconds to 6; standard ids are three
//! uppercase hex digits; data is uppercase hex without separators. The FD flags
//! nibble is `CANFD_BRS` (1) | `CANFD_ESI` (2); the plant sends with BRS.

use std::fmt::Write as _;

use crate::can::Frame;

/// `CANFD_BRS` in the flags nibble.
pub const FD_BRS: u8 = 0x1;

/// Append one log line (with its `\n`) for `frame` seen at `unix_ns` on `iface`;
/// `fd_flags` is `Some(flags)` for a CAN FD frame.
pub fn write_line(
    out: &mut String,
    unix_ns: u64,
    iface: &str,
    frame: &Frame,
    fd_flags: Option<u8>,
) {
    let sec = unix_ns / 1_000_000_000;
    let usec = (unix_ns % 1_000_000_000) / 1_000;
    let _ = write!(out, "({sec:010}.{usec:06}) {iface} {:03X}#", frame.id);
    if let Some(flags) = fd_flags {
        let _ = write!(out, "#{:X}", flags & 0xF);
    }
    super::table::push_hex(out, frame.payload());
    out.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_as_candump_writes_them() {
        let mut s = String::new();
        let f = Frame::new(0x100, [0xE8, 0x03, 0xD0, 0x07, 0, 0, 0, 0xC8]);
        write_line(&mut s, 1_702_612_345_123_456_789, "vcan0", &f, None);
        write_line(&mut s, 5_000_001_000, "can0", &f, Some(FD_BRS));
        let short = Frame::received(0x7F, &[0xAB]);
        write_line(&mut s, 0, "vcan0", &short, None);
        assert_eq!(
            s,
            "(1702612345.123456) vcan0 100#E803D007000000C8\n\
             (0000000005.000001) can0 100##1E803D007000000C8\n\
             (0000000000.000000) vcan0 07F#AB\n"
        );
    }
}
