//! Linux SocketCAN (classical, or CAN FD with bit-rate switching).

use super::bus::{Bus, BusError, BusStats, Received};
use super::frame::Frame;

/// Most ids a receive filter holds (the contract's controller-sent messages, with room).
const MAX_FILTER_IDS: usize = 8;

/// A Linux SocketCAN raw socket (classical CAN), non-blocking.
pub struct SocketCanBus {
    socket: Socket,
    interface: String,
    fd: bool,
    /// The kernel receive filter (standard ids); `None`: everything is received.
    filter: Option<([u16; MAX_FILTER_IDS], usize)>,
    stats: BusStats,
    /// The kernel's drop count when this socket was opened: drops of earlier sockets
    /// (before a reopen) are kept in `stats.kernel_drops`.
    drops_base: u64,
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
            fd,
            filter: None,
            stats: BusStats::default(),
            drops_base: 0,
        })
    }

    fn apply_filter(&self) -> std::io::Result<()> {
        use socketcan::{CanFilter, SocketOptions};
        let Some((ids, n)) = self.filter else {
            return Ok(());
        };
        // Standard data and remote frames with exactly these ids: the mask covers the
        // 11 id bits and the extended flag (so a 29-bit id never matches), not the RTR flag
        // (so a remote frame with a command id is received and counted as remote).
        let mask = libc::CAN_SFF_MASK | libc::CAN_EFF_FLAG;
        let filters: Vec<CanFilter> = ids[..n]
            .iter()
            .map(|&id| CanFilter::new(id as u32, mask))
            .collect();
        match &self.socket {
            Socket::Classical(s) => {
                s.set_filters(&filters)?;
                s.set_error_filter_accept_all()?;
            }
            Socket::Fd(s) => {
                s.set_filters(&filters)?;
                s.set_error_filter_accept_all()?;
            }
        }
        Ok(())
    }

    /// Drop what the socket received between opening and the filter (counted): the
    /// filter applies to frames arriving after it, not to those already queued.
    fn discard_queued(&mut self) -> Result<(), BusError> {
        use socketcan::Socket as _;
        if self.filter.is_none() {
            return Ok(());
        }
        loop {
            let read = match &self.socket {
                Socket::Classical(s) => s.read_frame().map(|_| ()),
                Socket::Fd(s) => s.read_frame().map(|_| ()),
            };
            match read {
                Ok(()) => self.stats.before_filter += 1,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(()),
                Err(source) => return Err(self.io_error(source)),
            }
        }
    }

    fn raw_fd(&self) -> std::os::fd::RawFd {
        use std::os::fd::AsRawFd;
        match &self.socket {
            Socket::Classical(s) => s.as_raw_fd(),
            Socket::Fd(s) => s.as_raw_fd(),
        }
    }

    /// The kernel's count of frames dropped on this socket (`sk_drops`, the counter
    /// `SO_RXQ_OVFL` reports with each frame), read with `getsockopt(SO_MEMINFO)`.
    fn kernel_drops(&self) -> Option<u64> {
        // <asm-generic/socket.h> (x86, arm, riscv); SK_MEMINFO_DROPS is the last of 9 u32s.
        const SO_MEMINFO: libc::c_int = 55;
        const SK_MEMINFO_VARS: usize = 9;
        const SK_MEMINFO_DROPS: usize = libc::SK_MEMINFO_DROPS as usize;
        let mut info = [0u32; SK_MEMINFO_VARS];
        let mut len = std::mem::size_of_val(&info) as libc::socklen_t;
        // SAFETY: getsockopt writes at most `len` bytes into `info`, a plain u32 array.
        let r = unsafe {
            libc::getsockopt(
                self.raw_fd(),
                libc::SOL_SOCKET,
                SO_MEMINFO,
                info.as_mut_ptr().cast(),
                &mut len,
            )
        };
        (r == 0 && len as usize > SK_MEMINFO_DROPS * 4).then(|| info[SK_MEMINFO_DROPS] as u64)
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
        use socketcan::{CanAnyFrame, Socket as _};
        loop {
            let read = match &self.socket {
                Socket::Classical(s) => s.read_frame().map(CanAnyFrame::from),
                Socket::Fd(s) => s.read_frame(),
            };
            match read {
                Ok(f) => {
                    if let Some(frame) = self.stats.count(sort_received(&f)) {
                        return Ok(Some(frame));
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(None),
                Err(source) => return Err(self.io_error(source)),
            }
        }
    }

    fn stats(&self) -> BusStats {
        self.stats
    }

    fn refresh_stats(&mut self) {
        if let Some(d) = self.kernel_drops() {
            self.stats.kernel_drops = self.drops_base + d;
        }
    }

    fn set_receive_filter(&mut self, ids: &[u16]) -> Result<(), BusError> {
        let mut f = [0u16; MAX_FILTER_IDS];
        let n = ids.len().min(MAX_FILTER_IDS);
        f[..n].copy_from_slice(&ids[..n]);
        self.filter = Some((f, n));
        self.apply_filter().map_err(|e| self.io_error(e))?;
        self.discard_queued()
    }

    fn reopen(&mut self) -> Result<(), BusError> {
        // Keep what the old socket counted: its drops become the new socket's base.
        self.refresh_stats();
        let fresh = SocketCanBus::open_with(&self.interface, self.fd)?;
        self.socket = fresh.socket;
        self.drops_base = self.stats.kernel_drops;
        self.apply_filter().map_err(|e| self.io_error(e))?;
        self.discard_queued()
    }

    fn describe(&self) -> String {
        let kind = if self.is_fd() { "CAN FD" } else { "CAN" };
        let filter = match self.filter {
            Some((ids, n)) => {
                let ids: Vec<String> = ids[..n].iter().map(|i| format!("0x{i:03X}")).collect();
                format!("kernel filter: ids {} + error frames", ids.join(", "))
            }
            None => "no kernel filter".to_string(),
        };
        format!("SocketCAN {} ({kind}, {filter})", self.interface)
    }
}

/// What a frame the kernel handed over is to the plant: remote, error and extended-id
/// frames are not part of the contract (counted by kind and skipped); a standard data
/// frame, classical or FD, is kept with its true length and first 8 bytes.
/// [`SocketCanBus::try_recv`] sorts every frame with this; public for the fuzz harness.
pub fn sort_received(f: &socketcan::CanAnyFrame) -> Received {
    use socketcan::{CanAnyFrame, EmbeddedFrame, Frame as _};
    match f {
        CanAnyFrame::Normal(f) if !f.is_extended() => {
            Received::Data(Frame::received(f.raw_id(), f.data()))
        }
        CanAnyFrame::Fd(f) if !f.is_extended() => {
            Received::Data(Frame::received(f.raw_id(), f.data()))
        }
        CanAnyFrame::Normal(_) | CanAnyFrame::Fd(_) => Received::Extended,
        CanAnyFrame::Remote(_) => Received::Remote,
        CanAnyFrame::Error(_) => Received::Error,
    }
}
