//! The CAN side: frames, the contract (message/signal table, ids), the codec, the
//! bus trait with an in-process and a SocketCAN implementation, the bus-load
//! formula and the DBC writer.
//!
//! Its layer (what it may import, who imports it): ARCHITECTURE.md, "Layers".

mod bus;
mod codec;
mod contract;
pub mod dbc;
mod frame;
mod inprocess;
mod load;
mod socketcan;

pub use bus::{Bus, BusError, BusStats, Received};
pub use codec::{damper_command, decode, encode, encode_message, speed_command};
pub use contract::{
    DAMPER_COMMAND, Ids, MESSAGES, MODE_DAMPING, MODE_FORCE, MODE_PASSIVE, Message, PLANT_CONTACT,
    PLANT_FORCES, PLANT_MOTION, PLANT_RAILS, PLANT_STATUS, SPEED_COMMAND, STATE_BUS_DOWN,
    STATE_FAULT, STATE_RUNNING, Sender, Signal, SignalType, VEHICLE_MOTION, signal,
};
pub use frame::Frame;
pub use inprocess::InProcessBus;
pub use load::{
    BITS_PER_FRAME, BusLoadTooHigh, FD_DATA_BITS, FD_NOMINAL_BITS, MAX_BUS_LOAD, bus_load,
    describe_bitrate, frame_time,
};
pub use socketcan::{SocketCanBus, sort_received};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signals_round_trip_and_saturate_with_a_flag() {
        let mut d = [0u8; 8];
        for m in MESSAGES {
            for s in m.signals {
                let v = if s.kind == SignalType::Float32 {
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
        assert!(bus_load(1000.0, 1e6, None, 10, false, false) < 0.7);
        assert!(bus_load(10000.0, 1e6, None, 10, false, false) > 1.0);
        // One more frame a tick with one-sided contact.
        let more = bus_load(1000.0, 1e6, None, 10, false, true)
            - bus_load(1000.0, 1e6, None, 10, false, false);
        assert!((more - 0.135).abs() < 1e-12, "{more}");
    }

    #[test]
    fn can_fd_carries_2khz_where_classical_cannot() {
        let classical = bus_load(2000.0, 1e6, None, 10, false, false);
        let fd = bus_load(2000.0, 1e6, Some(5e6), 10, false, false);
        assert!(
            classical > 0.7 && fd < 0.7,
            "classical {classical}, FD {fd}"
        );
        // With the data phase at the nominal rate, FD costs more than classical (longer CRC).
        assert!(frame_time(1e6, Some(1e6)) > frame_time(1e6, None));
    }
}
