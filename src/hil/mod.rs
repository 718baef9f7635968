//! The plant emulator around the model: the real-time path ([`rt`]: executive, plant,
//! fault engine, the loop's ends of the live and record rings) and, everywhere else in
//! `hil`, the non-real-time side that sets it up and listens to it: the run session,
//! the daemon's commands, fault parsing and logging, live control and dashboard,
//! recording and replay, systemd notification and signals. Only [`rt`] runs on the loop
//! thread; nothing else here is bound by its no-allocation, no-lock rules.
//!
//! May import: `model`, `can`, `controller`, `report`, `units`. Never `config`:
//! the values it needs arrive as [`HilParams`] and [`ModelParams`](crate::model::ModelParams).

pub mod daemon;
pub mod fault;
pub mod faultlog;
pub mod live;
pub mod notify;
pub mod qos;
pub mod recording;
pub mod replay;
pub mod ring;
pub mod rt;
pub mod session;
pub mod signals;

use crate::can;
use crate::model::rail::{RailError, RailSetup};
use crate::model::{IntegrationParameters, ModelParams};
use rt::OverrunPolicy;
use rt::plant::{self, PlantParams};

/// Validated real-time settings: the plant, the bus and the loop.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct HilParams {
    /// Plant parameters (rate, ids, watchdog, actuator, speed source).
    pub plant: PlantParams,
    /// The plant step: one tick, RK4 substeps so each is at most `integrator.step`.
    pub integration: IntegrationParameters,
    /// CAN interface name.
    pub interface: String,
    /// Bus bit rate (the nominal rate for CAN FD), bit/s.
    pub bitrate: f64,
    /// CAN FD with bit-rate switching at this data rate, bit/s; `None` is classical CAN.
    pub data_bitrate: Option<f64>,
    /// Bus load of the configuration (0..1).
    pub bus_load: f64,
    /// Overrun policy.
    pub overrun: OverrunPolicy,
    /// SCHED_FIFO priority for the loop thread, if asked.
    pub fifo_priority: Option<i32>,
    /// Lock memory (mlockall).
    pub mlockall: bool,
    /// Pin the loop thread to this CPU.
    pub cpu: Option<usize>,
    /// Telemetry channel capacity, records.
    pub telemetry_capacity: usize,
    /// PM QoS wake-up latency to hold for the loop's life, µs (`/dev/cpu_dma_latency`);
    /// `None`: no request.
    pub cpu_dma_latency_us: Option<u32>,
    /// The control socket.
    pub control_socket: live::control::SocketSetting,
    /// Serve the dashboard and metrics on non-loopback addresses.
    pub http_allow_remote: bool,
}

impl HilParams {
    /// Refuse a load over [`can::MAX_BUS_LOAD`] on a CAN interface; `inprocess` has no wire.
    pub fn check_bus_load(&self, interface: &str) -> Result<(), can::BusLoadTooHigh> {
        if interface == "inprocess" || self.bus_load <= can::MAX_BUS_LOAD {
            return Ok(());
        }
        Err(can::BusLoadTooHigh {
            interface: interface.to_string(),
            rate_hz: self.plant.rate_hz,
            load: self.bus_load,
            bitrate: self.bitrate,
            data_bitrate: self.data_bitrate,
        })
    }
}

/// What the daemon's commands need: the model and the real-time settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Setup {
    /// Physical model.
    pub model: ModelParams,
    /// Real-time settings.
    pub hil: HilParams,
    /// The window model (`[rail_model] kind = "window"`); `None`: the report model.
    pub rail: Option<RailSetup>,
}

impl Setup {
    /// The plant this setup describes, at tick 0: the report model, or the window model.
    pub fn plant(&self) -> Result<plant::Plant, RailError> {
        let (m, h) = (self.model.clone(), &self.hil);
        match &self.rail {
            None => Ok(plant::Plant::new(m, h.integration, h.plant.clone())),
            Some(r) => plant::Plant::with_window(m, h.integration, h.plant.clone(), r),
        }
    }

    /// The rail model in one line, for summaries and logs.
    pub fn describe_rail(&self) -> String {
        match &self.rail {
            None => "report (one span, rail modes reset at each support)".into(),
            Some(r) => r.describe(),
        }
    }

    /// Whether the plant reads `VehicleMotion` frames (window model, heave from the bus).
    pub fn reads_vehicle_motion(&self) -> bool {
        self.rail.as_ref().is_some_and(|r| r.heave_from_bus)
    }
}
