//! A bus inside the process (tests, the in-process demo): a crossbeam channel pair.

use super::bus::{Bus, BusError};
use super::frame::Frame;

/// One end of an in-process bus: what one end sends, the other receives.
pub struct InProcessBus {
    tx: crossbeam_channel::Sender<Frame>,
    rx: crossbeam_channel::Receiver<Frame>,
}

impl InProcessBus {
    /// Two connected ends, each queue bounded at `capacity` frames.
    pub fn pair(capacity: usize) -> (InProcessBus, InProcessBus) {
        let (a_tx, b_rx) = crossbeam_channel::bounded(capacity);
        let (b_tx, a_rx) = crossbeam_channel::bounded(capacity);
        (
            InProcessBus { tx: a_tx, rx: a_rx },
            InProcessBus { tx: b_tx, rx: b_rx },
        )
    }
}

impl Bus for InProcessBus {
    fn send(&mut self, frame: &Frame) -> Result<bool, BusError> {
        match self.tx.try_send(*frame) {
            Ok(()) => Ok(true),
            Err(crossbeam_channel::TrySendError::Full(_)) => Ok(false),
            Err(crossbeam_channel::TrySendError::Disconnected(_)) => Err(BusError::Disconnected),
        }
    }

    fn try_recv(&mut self) -> Result<Option<Frame>, BusError> {
        match self.rx.try_recv() {
            Ok(f) => Ok(Some(f)),
            Err(crossbeam_channel::TryRecvError::Empty) => Ok(None),
            Err(crossbeam_channel::TryRecvError::Disconnected) => Err(BusError::Disconnected),
        }
    }

    fn describe(&self) -> String {
        "in-process bus".into()
    }
}
