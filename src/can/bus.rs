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

impl BusError {
    /// What went wrong, without the interface's name (for messages that name it already).
    pub fn reason(&self) -> String {
        match self {
            BusError::Io { source, .. } => source.to_string(),
            other => other.to_string(),
        }
    }

    /// The OS error number behind it, if any (for counters and logs off the loop thread).
    pub fn errno(&self) -> i32 {
        match self {
            BusError::Io { source, .. } => source.raw_os_error().unwrap_or(-1),
            BusError::NotFd { .. } => libc::EINVAL,
            BusError::Disconnected => libc::ENOTCONN,
        }
    }
}

/// What a bus received but did not hand to the plant, and what the kernel dropped.
/// Every received frame is either returned by [`Bus::try_recv`] or counted here once.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct BusStats {
    /// Extended-id (29-bit) frames: not part of the contract.
    pub extended: u64,
    /// Remote (RTR) frames: not part of the contract.
    pub remote: u64,
    /// Error frames (bus errors the controller reports: bus-off, error passive, ...).
    pub error_frames: u64,
    /// Frames the kernel dropped because the socket's receive queue was full
    /// (the counter `SO_RXQ_OVFL` reports; read every few hundred ticks).
    pub kernel_drops: u64,
    /// Frames already queued when the kernel receive filter was set (they may carry ids
    /// the filter refuses): discarded unread.
    pub before_filter: u64,
}

/// A received frame as a bus sorts it: handed to the plant, or counted in [`BusStats`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Received {
    /// A standard-id data frame (classical or FD): the plant's to judge.
    Data(Frame),
    /// An extended-id (29-bit) frame.
    Extended,
    /// A remote (RTR) frame.
    Remote,
    /// An error frame.
    Error,
}

impl BusStats {
    /// Count `r` if it is not handed on; the frame if it is.
    pub fn count(&mut self, r: Received) -> Option<Frame> {
        match r {
            Received::Data(f) => return Some(f),
            Received::Extended => self.extended += 1,
            Received::Remote => self.remote += 1,
            Received::Error => self.error_frames += 1,
        }
        None
    }
}

/// A CAN bus as the real-time loop sees it: non-blocking send and receive.
pub trait Bus: Send {
    /// Queue a frame; `Ok(false)` if the transmit queue is full (dropped, caller counts).
    fn send(&mut self, frame: &Frame) -> Result<bool, BusError>;
    /// The next received frame, if any, without blocking.
    fn try_recv(&mut self) -> Result<Option<Frame>, BusError>;
    /// A description for logs.
    fn describe(&self) -> String;
    /// Received frames not handed on, and kernel drops, so far.
    fn stats(&self) -> BusStats {
        BusStats::default()
    }
    /// Refresh counters that need asking the OS (the kernel's drop count); called by the
    /// loop every few hundred ticks, not every tick.
    fn refresh_stats(&mut self) {}
    /// Let only these standard ids (and error frames) through, in the kernel where the
    /// bus can (SocketCAN `CAN_RAW_FILTER`), so foreign traffic costs the loop nothing.
    fn set_receive_filter(&mut self, _ids: &[u16]) -> Result<(), BusError> {
        Ok(())
    }
    /// Open the bus again after an error (same interface, same filter). Called by the
    /// loop with backoff while the bus is down; a bus that cannot be reopened says so.
    fn reopen(&mut self) -> Result<(), BusError> {
        Err(BusError::Disconnected)
    }
}
