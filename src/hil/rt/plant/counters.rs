//! The plant's event counters.

/// Why commands were refused, and other events the status frame and summary report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// `DamperCommand` frames received.
    pub commands_received: u64,
    /// Rejected: length not 8.
    pub rejected_length: u64,
    /// Rejected: counter did not advance by one.
    pub rejected_counter: u64,
    /// Rejected: mode or value out of range.
    pub rejected_range: u64,
    /// Rejected: NaN or infinite force.
    pub rejected_not_finite: u64,
    /// Falls back to passive after the watchdog expired.
    pub watchdog_fallbacks: u64,
    /// Actuator force or coefficient saturations (ticks).
    pub actuator_saturations: u64,
    /// Output signals saturated by the codec's range (signals).
    pub encode_saturations: u64,
    /// Ticks with contact lost at either brush.
    pub contact_lost_ticks: u64,
    /// `SpeedCommand` frames taken.
    pub speed_commands: u64,
    /// `SpeedCommand` frames refused (length, range).
    pub speed_rejected: u64,
    /// `VehicleMotion` frames taken (window model reading heave from the bus).
    pub vehicle_motion: u64,
    /// `VehicleMotion` frames refused (length, range).
    pub vehicle_motion_rejected: u64,
    /// Times the heave from the bus went stale (no valid `VehicleMotion` for the watchdog
    /// time): its velocity is then taken as 0 and its displacement held.
    pub vehicle_motion_stale: u64,
    /// Frames with ids the plant does not read.
    pub unknown_frames: u64,
    /// The bus is down (the loop reopens it; the plant runs passive).
    pub bus_down: bool,
    /// Bus outages so far (as the loop counts them).
    pub bus_outages: u64,
    /// OS error number of the last bus error (0: none).
    pub last_bus_errno: i32,
}

impl Counters {
    /// All rejected damper commands.
    pub fn rejected_commands(&self) -> u64 {
        self.rejected_length
            + self.rejected_counter
            + self.rejected_range
            + self.rejected_not_finite
    }
}
