//! The bus trait the loop talks to, and its errors.

use super::frame::Frame;

/// A bus problem.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The OS said no.
    #[error("CAN interface {interface}")]
    Io {
        /// Interface name.
        interface: String,
        /// Cause.
        source: std::io::Error,
    },
    /// CAN FD asked of an interface that cannot carry it.
    #[error(
        "CAN interface {interface} has MTU {mtu}, not 72: it cannot carry CAN FD \
         (vcan: `ip link set {interface} mtu 72`; hardware: `ip link set {interface} type can ... fd on`)"
    )]
    NotFd {
        /// Interface name.
        interface: String,
        /// Its MTU.
        mtu: u32,
    },
    /// The peer of an in-process bus is gone.
    #[error("in-process bus: peer disconnected")]
    Disconnected,
}

/// A CAN bus as the real-time loop sees it: non-blocking send and receive.
pub trait Bus: Send {
    /// Queue a frame; `Ok(false)` if the transmit queue is full (dropped, caller counts).
    fn send(&mut self, frame: &Frame) -> Result<bool, BusError>;
    /// The next received frame, if any, without blocking.
    fn try_recv(&mut self) -> Result<Option<Frame>, BusError>;
    /// A description for logs.
    fn describe(&self) -> String;
}
