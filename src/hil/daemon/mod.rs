//! The daemon around the real-time loop: bus, threads, signals, systemd
//! notification, telemetry, logs, and the end-of-run summary. Also the reference
//! controller and the profile replayer, which run on their own deadline clocks.
//!
//! `run` (the plant), `sender` (reference controller and profile replayer), `bench`
//! (`bench-loop`), `demo`; here what they share: errors, opening the bus, kernel
//! filters, the summary lines.

use std::sync::Arc;

use super::notify::Progress;
use crate::can::Bus;
use crate::can::BusError;
use crate::hil::recording::RecordError;
use crate::hil::rt::plant::Counters;
use crate::hil::rt::{self, TickHook, Timing};

/// Why a daemon command failed.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The bus would not open.
    #[error(transparent)]
    BusOpen(#[from] crate::hil::session::BusOpenError),
    /// The session could not be set up.
    #[error(transparent)]
    Session(#[from] crate::hil::session::SessionError),
    /// The bus failed while running.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The loop stopped with an error.
    #[error(transparent)]
    Loop(#[from] rt::LoopError),
    /// A file or thread could not be created or written.
    #[error("{what}: {cause}")]
    Io {
        /// What was being done.
        what: String,
        /// The OS error (not a `source`: printed once, here).
        cause: std::io::Error,
    },
    /// The window model could not be built (`[rail_model]`).
    #[error("[rail_model]")]
    Rail(#[from] crate::model::rail::RailError),
    /// The signal handler could not be installed.
    #[error("installing the SIGINT/SIGTERM handler")]
    Signal(#[from] ctrlc::Error),
    /// The recording could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A worker thread panicked.
    #[error("the {0} thread panicked")]
    Panicked(&'static str),
    /// The control socket could not be served.
    #[error(transparent)]
    Control(#[from] live::control::ControlError),
    /// The dashboard or metrics server could not start.
    #[error(transparent)]
    Web(#[from] live::web::WebError),
    /// A fault of the timeline does not fit the model.
    #[error("fault timeline")]
    Fault(#[from] crate::hil::fault::FaultError),
}

/// Result of a daemon command.
pub type Result<T, E = DaemonError> = std::result::Result<T, E>;

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> DaemonError {
    let what = what.into();
    move |source| DaemonError::Io {
        what,
        cause: source,
    }
}
use crate::hil::live;

/// Open the configured bus (`hil.interface`; see [`open_bus_on`]).
pub fn open_bus(h: &crate::hil::HilParams) -> Result<Box<dyn Bus>> {
    Ok(open_bus_on(h, &h.interface)?)
}

/// Loop progress for the watchdog thread (a relaxed store per tick; no syscall).
struct ProgressHook(Arc<Progress>);

impl TickHook for ProgressHook {
    fn after_tick(&mut self, tick: u64, _: &Timing) {
        self.0.tick(tick);
    }
}

/// The ids the reference controller reads.
fn controller_filter(ids: &crate::can::Ids) -> [u16; 3] {
    [ids.plant_forces, ids.plant_motion, ids.plant_status]
}

/// Every received frame in exactly one category (defect: some were counted but never
/// printed, extended and RTR frames not counted at all).
pub fn frames_summary(c: &Counters, t: &Timing) -> String {
    let b = &t.bus;
    let total = t.rx_frames + b.extended + b.remote + b.error_frames + b.before_filter;
    let valid = c.commands_received - c.rejected_commands();
    format!(
        "frames received: {total} = {valid} valid DamperCommand + {} rejected DamperCommand \
         (counter {}, range {}, not finite {}, length {}) + {} SpeedCommand + {} rejected SpeedCommand \
         + {} VehicleMotion + {} rejected VehicleMotion + {} unknown id + {} extended id + {} remote (RTR) + {} error frames \
         + {} queued before the kernel filter (discarded); \
         {} dropped by the kernel (receive queue full)",
        c.rejected_commands(),
        c.rejected_counter,
        c.rejected_range,
        c.rejected_not_finite,
        c.rejected_length,
        c.speed_commands,
        c.speed_rejected,
        c.vehicle_motion,
        c.vehicle_motion_rejected,
        c.unknown_frames,
        b.extended,
        b.remote,
        b.error_frames,
        b.before_filter,
        b.kernel_drops
    )
}

/// Every plant counter with its value, in declaration order, on one line
/// (`counters: commands_received 10, …`).
pub fn counters_summary(c: &Counters) -> String {
    let parts: Vec<String> = c
        .values()
        .iter()
        .map(|(i, v)| format!("{} {}", i.name, i.show(*v)))
        .collect();
    format!("counters: {}", parts.join(", "))
}

/// "plant time = ticks × period" with the wall time beside it.
pub fn plant_time(ticks: u64, period_ns: u64, wall_s: f64) -> String {
    format!(
        "plant time = ticks × period = {ticks} × {:.3} ms = {:.3} s (wall time {wall_s:.3} s)",
        period_ns as f64 / 1e6,
        ticks as f64 * period_ns as f64 * 1e-9
    )
}

mod bench;
mod demo;
mod run;
mod sender;

pub use crate::hil::session::{LiveOptions, RecordRequest, event_row, open_bus_on, plant_filter};
pub use bench::bench_loop;
pub use demo::demo;
pub use run::{RunExtras, run};
pub use sender::{
    ANSWER_POLL, SenderReport, answer_controller, answer_on, controller, replay_profile,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_received_frame_is_in_exactly_one_printed_category() {
        let c = Counters {
            commands_received: 10,
            rejected_length: 1,
            rejected_counter: 2,
            rejected_range: 1,
            rejected_not_finite: 1,
            speed_commands: 4,
            speed_rejected: 3,
            unknown_frames: 6,
            vehicle_motion: 13,
            vehicle_motion_rejected: 14,
            ..Counters::default()
        };
        let mut t = Timing::new();
        t.rx_frames = 10 + 4 + 3 + 6 + 13 + 14;
        t.bus.extended = 7;
        t.bus.remote = 8;
        t.bus.error_frames = 9;
        t.bus.kernel_drops = 11;
        t.bus.before_filter = 12;
        let s = frames_summary(&c, &t);
        assert!(
            s.starts_with("frames received: 86 = 5 valid DamperCommand + 5 rejected"),
            "{s}"
        );
        for part in [
            "(counter 2, range 1, not finite 1, length 1)",
            "+ 4 SpeedCommand + 3 rejected SpeedCommand",
            "+ 13 VehicleMotion + 14 rejected VehicleMotion",
            "+ 6 unknown id + 7 extended id + 8 remote (RTR) + 9 error frames",
            "+ 12 queued before the kernel filter (discarded)",
            "11 dropped by the kernel",
        ] {
            assert!(s.contains(part), "{part} not in {s}");
        }
    }

    #[test]
    fn the_counters_line_names_every_counter_with_its_value() {
        let c = Counters {
            watchdog_fallbacks: 7,
            bus_down: true,
            last_bus_errno: 19,
            ..Counters::default()
        };
        let s = counters_summary(&c);
        assert!(s.starts_with("counters: commands_received 0, "), "{s}");
        for part in ["watchdog_fallbacks 7", "bus_down true", "last_bus_errno 19"] {
            assert!(s.contains(part), "{part} not in {s}");
        }
        assert_eq!(
            s.matches(", ").count() + 1,
            crate::hil::rt::plant::COUNTER_COUNT
        );
    }

    #[test]
    fn plant_time_is_ticks_times_period() {
        let s = plant_time(12_000, 1_000_000, 12.3);
        assert_eq!(
            s,
            "plant time = ticks × period = 12000 × 1.000 ms = 12.000 s (wall time 12.300 s)"
        );
    }
}
