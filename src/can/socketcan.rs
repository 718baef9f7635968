//! Linux SocketCAN (classical, or CAN FD with bit-rate switching).

use super::bus::{Bus, BusError};
use super::frame::Frame;

/// A Linux SocketCAN raw socket (classical CAN), non-blocking.
pub struct SocketCanBus {
    socket: Socket,
    interface: String,
}

/// A classical socket, or a CAN FD one that sends with bit-rate switching.
enum Socket {
    Classical(socketcan::CanSocket),
    Fd(socketcan::CanFdSocket),
}

/// Interface MTU of a CAN FD capable device (`struct canfd_frame`).
const CANFD_MTU: u32 = 72;

impl SocketCanBus {
    /// Open `interface` (e.g. `vcan0`, `can0`) non-blocking, classical CAN.
    pub fn open(interface: &str) -> Result<SocketCanBus, BusError> {
        Self::open_with(interface, false)
    }

    /// Open `interface` non-blocking for CAN FD: frames go out as FD frames with
    /// bit-rate switching; classical and FD frames are received.
    pub fn open_fd(interface: &str) -> Result<SocketCanBus, BusError> {
        Self::open_with(interface, true)
    }

    /// Open `interface` non-blocking, CAN FD when `fd` (the interface must have MTU 72).
    pub fn open_with(interface: &str, fd: bool) -> Result<SocketCanBus, BusError> {
        use socketcan::Socket as _;
        let io = |source| BusError::Io {
            interface: interface.to_string(),
            source,
        };
        let socket = if fd {
            let mtu = std::fs::read_to_string(format!("/sys/class/net/{interface}/mtu"))
                .map_err(io)?
                .trim()
                .parse::<u32>()
                .unwrap_or(0);
            if mtu < CANFD_MTU {
                return Err(BusError::NotFd {
                    interface: interface.to_string(),
                    mtu,
                });
            }
            let socket = socketcan::CanFdSocket::open(interface).map_err(io)?;
            socket.set_nonblocking(true).map_err(io)?;
            Socket::Fd(socket)
        } else {
            let socket = socketcan::CanSocket::open(interface).map_err(io)?;
            socket.set_nonblocking(true).map_err(io)?;
            Socket::Classical(socket)
        };
        Ok(SocketCanBus {
            socket,
            interface: interface.to_string(),
        })
    }

    /// Whether frames are sent as CAN FD.
    pub fn is_fd(&self) -> bool {
        matches!(self.socket, Socket::Fd(_))
    }

    fn io_error(&self, source: std::io::Error) -> BusError {
        BusError::Io {
            interface: self.interface.clone(),
            source,
        }
    }
}

impl Bus for SocketCanBus {
    fn send(&mut self, frame: &Frame) -> Result<bool, BusError> {
        use socketcan::{EmbeddedFrame, Socket as _, StandardId};
        let id = StandardId::new(frame.id).expect("ids are validated to 11 bits");
        let sent = match &self.socket {
            Socket::Classical(s) => {
                let f = socketcan::CanFrame::new(id, frame.payload())
                    .expect("payload is at most 8 bytes");
                s.write_frame(&f)
            }
            Socket::Fd(s) => {
                let f = socketcan::CanFdFrame::with_flags(
                    id,
                    frame.payload(),
                    socketcan::frame::FdFlags::BRS,
                )
                .expect("payload is at most 8 bytes");
                s.write_frame(&f)
            }
        };
        match sent {
            Ok(()) => Ok(true),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(false),
            Err(e) if e.raw_os_error() == Some(libc::ENOBUFS) => Ok(false),
            Err(source) => Err(self.io_error(source)),
        }
    }

    fn try_recv(&mut self) -> Result<Option<Frame>, BusError> {
        use socketcan::{CanAnyFrame, EmbeddedFrame, Frame as _, Socket as _};
        loop {
            // Remote, error and extended-id frames are not part of the contract: skipped.
            let read = match &self.socket {
                Socket::Classical(s) => s.read_frame().map(|f| {
                    (!(f.is_extended() || f.is_remote_frame() || f.is_error_frame()))
                        .then(|| Frame::received(f.raw_id(), f.data()))
                }),
                Socket::Fd(s) => s.read_frame().map(|f| match f {
                    CanAnyFrame::Normal(f) if !f.is_extended() => {
                        Some(Frame::received(f.raw_id(), f.data()))
                    }
                    CanAnyFrame::Fd(f) if !f.is_extended() => {
                        Some(Frame::received(f.raw_id(), f.data()))
                    }
                    _ => None,
                }),
            };
            match read {
                Ok(Some(frame)) => return Ok(Some(frame)),
                Ok(None) => continue,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(None),
                Err(source) => return Err(self.io_error(source)),
            }
        }
    }

    fn describe(&self) -> String {
        let kind = if self.is_fd() { "CAN FD" } else { "CAN" };
        format!("SocketCAN {} ({kind})", self.interface)
    }
}
