//! Opening the plant's bus: a SocketCAN interface or the in-process bus, the bus-load
//! limit checked first; and the ids the kernel filter lets through to the plant.

use crate::can::{Bus, BusError, InProcessBus, SocketCanBus};
use crate::hil::{HilParams, Setup};

/// Why a bus would not open.
#[derive(Debug, thiserror::Error)]
pub enum BusOpenError {
    /// The CAN interface could not be opened.
    #[error(
        "cannot open CAN interface `{interface}`: {}; for a virtual bus: {hint}; to run without a bus: --interface inprocess",
        cause.reason()
    )]
    Open {
        /// Interface name.
        interface: String,
        /// Commands that create it.
        hint: String,
        /// The OS error (not a `source`: printed once, here).
        cause: BusError,
    },
    /// The configuration's frames would not fit on the interface.
    #[error(transparent)]
    BusLoad(#[from] crate::can::BusLoadTooHigh),
}

/// Open `interface` (a SocketCAN interface, or `inprocess`: a bus with no peer, whose
/// sent frames are dropped and counted once its queue is full); the bus-load limit of
/// `h` is checked for it first.
pub fn open_bus_on(h: &HilParams, interface: &str) -> Result<Box<dyn Bus>, BusOpenError> {
    let fd = h.data_bitrate.is_some();
    h.check_bus_load(interface)?;
    if interface == "inprocess" {
        let (a, b) = InProcessBus::pair(1 << 16);
        std::mem::forget(b);
        return Ok(Box::new(a));
    }
    let mtu = if fd {
        format!(" && sudo ip link set {interface} mtu 72")
    } else {
        String::new()
    };
    match SocketCanBus::open_with(interface, fd) {
        Ok(b) => Ok(Box::new(b)),
        Err(cause) => Err(BusOpenError::Open {
            interface: interface.to_string(),
            hint: format!(
                "sudo modprobe vcan && sudo ip link add dev {interface} type vcan{mtu} && sudo ip link set {interface} up"
            ),
            cause,
        }),
    }
}

/// The standard ids the plant reads: the kernel filter lets only these through.
pub fn plant_filter(setup: &Setup) -> Vec<u16> {
    let ids = &setup.hil.plant.ids;
    let mut read = vec![ids.damper_command, ids.speed_command];
    if setup.reads_vehicle_motion() {
        read.push(ids.vehicle_motion);
    }
    read
}
