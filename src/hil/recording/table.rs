//! The per-tick table (`ticks.csv`) and the frame table (`frames.csv`) of a
//! recording: one serde struct per row, so writing and reading share one column
//! list. Floats are written in Rust's shortest round-trip form (ryu), so a value
//! read back is the same `f64` the loop had — replay depends on it.

use serde::{Deserialize, Serialize};

use crate::can::Frame;
use crate::hil::rt::plant::{COUNTER_COUNT, Counters, with_counters};
use crate::hil::rt::record::{Direction, FrameRecord, TickRecord};

/// Makes [`TickRow`] and [`TICK_COLUMNS`] from the fixed columns given here and the
/// counter columns of [`with_counters!`], which come last, in their declared order.
macro_rules! tick_row {
    (
        $( $(#[$m:meta])* $f:ident : $t:ty ),* $(,)? ;
        $( $c:ident : $ct:ty { help: $help:literal, $($rest:tt)* } ),* $(,)?
    ) => {
        /// One row of `ticks.csv`: SI units, the unit in each column name; then every plant
        /// counter so far (a column missing in an older recording reads as 0).
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
        pub struct TickRow {
            $( $(#[$m])* pub $f: $t, )*
            $(
                #[doc = concat!($help, ", so far.")]
                #[serde(default)]
                pub $c: $ct,
            )*
        }

        /// The column names of `ticks.csv`, in order.
        pub const TICK_COLUMNS: [&str; [$(stringify!($f)),* , $(stringify!($c)),*].len()] =
            [$(stringify!($f)),* , $(stringify!($c)),*];

        impl TickRow {
            /// The plant's counters of this row.
            pub fn counters(&self) -> Counters {
                Counters { $($c: self.$c),* }
            }

            /// The row with `c` in its counter columns.
            fn with_counters(self, c: &Counters) -> TickRow {
                TickRow { $($c: c.$c,)* ..self }
            }
        }
    };
}

with_counters!(tick_row! {
    /// Plant tick after the step (1 for the first tick).
    tick: u64,
    /// Plant time at the end of the tick, s (= tick × period).
    time_s: f64,
    /// Loop clock at the wake-up since the recording started, ns.
    wall_ns: u64,
    /// Wake-up latency, ns.
    latency_ns: u64,
    /// Compute time (read + step + write), ns.
    compute_ns: u64,
    /// Overruns so far.
    overruns: u64,
    /// Overrun policy tripped (plant passive, `State = Fault`).
    fault: bool,
    /// Commands stale: the watchdog holds the damper passive.
    command_stale: bool,
    /// Applied vehicle speed, m/s (an input of the tick; replay feeds it back).
    speed_m_per_s: f64,
    /// Force of the command in effect, N (0 when passive, stale or in damping mode).
    commanded_force_n: f64,
    /// Applied collector–vehicle damper force (actuator output), N.
    applied_force_n: f64,
    /// Applied collector–brush damping coefficient, N·s/m (empty: passive).
    brush_damping_n_s_per_m: Option<f64>,
    /// Collector displacement, m (positive down).
    collector_disp_m: f64,
    /// Collector velocity, m/s.
    collector_vel_m_per_s: f64,
    /// Collector acceleration, m/s².
    collector_acc_m_per_s2: f64,
    /// Upper brush contact pressure, N.
    brush_upper_n: f64,
    /// Lower brush contact pressure, N.
    brush_lower_n: f64,
    /// Upper rail displacement under the collector, m.
    rail_upper_m: f64,
    /// Lower rail displacement under the collector, m.
    rail_lower_m: f64,
    /// Position within the span, 0..1.
    span_phase: f64,
    /// Vehicle position, m.
    position_m: f64,
    /// Contact lost at either brush in this tick.
    contact_lost: bool,
    /// Contact lost at the upper brush (pressure at or below zero).
    #[serde(default)]
    contact_lost_upper: bool,
    /// Contact lost at the lower brush.
    #[serde(default)]
    contact_lost_lower: bool,
    /// Upper brush's distance off its rail, m (one-sided contact; zero while on).
    #[serde(default)]
    brush_upper_gap_m: f64,
    /// Lower brush's distance off its rail, m.
    #[serde(default)]
    brush_lower_gap_m: f64,
    /// Active fault slots (bit mask).
    faults: u32,
    /// Damper commands rejected so far (all reasons).
    rejected_commands: u64,
});

/// The columns before the counters' (timing, inputs, outputs, `rejected_commands`).
pub const FIXED_TICK_COLUMNS: usize = TICK_COLUMNS.len() - COUNTER_COUNT;

impl TickRow {
    /// The row for a tick record; `period_s` gives plant time, `origin_ns` the loop
    /// clock at the start of the recording.
    pub fn of(r: &TickRecord, period_s: f64, origin_ns: u64) -> TickRow {
        let o = &r.outputs;
        let c = &r.counters;
        TickRow {
            tick: r.tick,
            time_s: r.tick as f64 * period_s,
            wall_ns: r.wake_ns.saturating_sub(origin_ns),
            latency_ns: r.latency_ns,
            compute_ns: r.compute_ns,
            overruns: r.overruns,
            fault: r.fault,
            command_stale: r.command_stale,
            speed_m_per_s: r.applied.speed,
            commanded_force_n: r.commanded_force,
            applied_force_n: r.applied.damper_force,
            brush_damping_n_s_per_m: r.applied.brush_damping,
            collector_disp_m: o.collector_disp,
            collector_vel_m_per_s: o.collector_vel,
            collector_acc_m_per_s2: o.collector_acc,
            brush_upper_n: o.brush_pressure[0],
            brush_lower_n: o.brush_pressure[1],
            rail_upper_m: o.rail_under[0],
            rail_lower_m: o.rail_under[1],
            span_phase: o.span_phase,
            position_m: o.position,
            contact_lost: o.brush_pressure[0] <= 0.0 || o.brush_pressure[1] <= 0.0,
            contact_lost_upper: o.brush_pressure[0] <= 0.0,
            contact_lost_lower: o.brush_pressure[1] <= 0.0,
            brush_upper_gap_m: o.brush_gap[0],
            brush_lower_gap_m: o.brush_gap[1],
            faults: r.faults,
            rejected_commands: c.rejected_commands(),
            ..TickRow::default()
        }
        .with_counters(c)
    }
}

/// One row of `frames.csv`: every frame the loop received or sent, with its tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameRow {
    /// The tick that applied (rx) or produced (tx) the frame.
    pub tick: u64,
    /// Loop clock since the recording started, ns.
    pub time_ns: u64,
    /// `rx` or `tx`.
    pub dir: Direction,
    /// Standard id, hex without `0x` (as in candump).
    pub id: String,
    /// Data length, bytes.
    pub len: u8,
    /// Sent as CAN FD.
    pub fd: bool,
    /// `false`: a tx frame the bus would not take (dropped, counted).
    pub sent: bool,
    /// Payload, hex (at most the 8 bytes the loop keeps).
    pub data: String,
}

/// The column names of `frames.csv`, in order.
pub const FRAME_COLUMNS: [&str; 8] = ["tick", "time_ns", "dir", "id", "len", "fd", "sent", "data"];

/// Uppercase hex of `bytes`, no separators.
pub fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(2 * bytes.len());
    push_hex(&mut s, bytes);
    s
}

/// Append `bytes` as upper-case hex. By table, not `{:02X}`: the recorder writes every
/// frame's payload twice (frames.csv, bus.log) on the consumer thread, which bounds
/// how fast a lock-step run goes.
pub fn push_hex(out: &mut String, bytes: &[u8]) {
    const DIGITS: &[u8; 16] = b"0123456789ABCDEF";
    for &b in bytes {
        out.push(DIGITS[usize::from(b >> 4)] as char);
        out.push(DIGITS[usize::from(b & 0xF)] as char);
    }
}

/// Bytes from hex (even length, no separators).
pub fn unhex(s: &str) -> Option<Vec<u8>> {
    if !s.len().is_multiple_of(2) || !s.is_ascii() {
        return None;
    }
    (0..s.len())
        .step_by(2)
        .map(|k| u8::from_str_radix(&s[k..k + 2], 16).ok())
        .collect()
}

impl FrameRow {
    /// The row for a frame record (`fd`: the bus sends CAN FD).
    pub fn of(r: &FrameRecord, fd: bool, origin_ns: u64) -> FrameRow {
        FrameRow {
            tick: r.tick,
            time_ns: r.time_ns.saturating_sub(origin_ns),
            dir: r.dir,
            id: format!("{:03X}", r.frame.id),
            len: r.frame.len,
            fd: fd && r.dir == Direction::Tx,
            sent: r.sent,
            data: hex(r.frame.payload()),
        }
    }

    /// The frame back, or what is wrong with the row.
    pub fn frame(&self) -> Result<Frame, FrameRowError> {
        let id = u16::from_str_radix(&self.id, 16)
            .ok()
            .filter(|&i| i <= 0x7FF)
            .ok_or_else(|| FrameRowError::Id(self.id.clone()))?;
        let data = unhex(&self.data).ok_or_else(|| FrameRowError::NotHex(self.data.clone()))?;
        if data.len() > 8 || data.len() != (self.len as usize).min(8) {
            return Err(FrameRowError::Length(self.data.clone(), self.len));
        }
        let mut f = Frame::received(id as u32, &data);
        f.len = self.len;
        Ok(f)
    }
}

/// What is wrong with a `frames.csv` row.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameRowError {
    /// The id column.
    #[error("id `{0}` is not an 11-bit hex id")]
    Id(String),
    /// The data column.
    #[error("data `{0}` is not hex bytes")]
    NotHex(String),
    /// Data and len columns disagree.
    #[error("data `{0}` does not match len {1}")]
    Length(String, u8),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_is_upper_case_two_digits_a_byte_and_reads_back() {
        let all: Vec<u8> = (0..=255).collect();
        let expected: String = all.iter().map(|b| format!("{b:02X}")).collect();
        assert_eq!(hex(&all), expected);
        assert_eq!(unhex(&hex(&all)), Some(all));
    }

    #[test]
    fn the_column_list_is_the_serialised_header() {
        let mut w = csv::Writer::from_writer(vec![]);
        let r = TickRecord {
            tick: 3,
            wake_ns: 0,
            latency_ns: 1,
            compute_ns: 2,
            overruns: 0,
            fault: false,
            command_stale: true,
            commanded_force: 0.0,
            faults: 0,
            applied: crate::model::StepInputs::passive(0.1 + 0.2),
            outputs: Default::default(),
            counters: Default::default(),
        };
        w.serialize(TickRow::of(&r, 1e-3, 0)).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), TICK_COLUMNS.join(","));
        // Shortest round-trip floats: 0.1 + 0.2 comes back bit for bit.
        let mut rd = csv::Reader::from_reader(text.as_bytes());
        let back: TickRow = rd.deserialize().next().unwrap().unwrap();
        assert_eq!(back.speed_m_per_s.to_bits(), (0.1f64 + 0.2).to_bits());
        assert_eq!(back, TickRow::of(&r, 1e-3, 0));
    }

    #[test]
    fn frame_rows_round_trip() {
        let rec = FrameRecord {
            tick: 7,
            time_ns: 1500,
            dir: Direction::Rx,
            sent: true,
            frame: Frame::new(0x200, [1, 2, 3, 4, 5, 6, 7, 0xAB]),
        };
        let row = FrameRow::of(&rec, false, 500);
        assert_eq!(row.id, "200");
        assert_eq!(row.data, "01020304050607AB");
        assert_eq!(row.time_ns, 1000);
        assert_eq!(row.frame().unwrap(), rec.frame);
        let mut w = csv::Writer::from_writer(vec![]);
        w.serialize(&row).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), FRAME_COLUMNS.join(","));
    }
}
