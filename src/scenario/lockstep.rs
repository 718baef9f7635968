//! Lock-step (software in the loop): the plant waits for the controller's answer to
//! each tick before stepping again, on a simulated clock.
//!
//! [`LockStepBus`] wraps the plant's bus. The executive is unchanged (`rt::run_loop`
//! with a `SimClock` whose sleeps return at once): after the plant's frames of tick k
//! are sent, the first receive of tick k + 1 blocks until a `DamperCommand` with the
//! expected `Counter` arrives, or a timeout, which counts as a miss. The expected
//! counter is one past the last matched one (any counter for the first), and advances
//! on a miss too, so a controller that answers every plant tick stays matched after a
//! late answer. Frames with other counters still reach the plant, which judges them as
//! always. After [`GIVE_UP_AFTER`] misses in a row the controller is taken as gone and
//! the bus stops waiting (until a matching command shows up again), so a run without a
//! controller finishes quickly and passive, as in real time.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use crate::can::{Bus, BusError, DAMPER_COMMAND, Frame};

/// Consecutive misses after which the bus stops waiting for a controller.
pub const GIVE_UP_AFTER: u32 = 20;

/// A bus that makes each tick wait for the controller's command.
pub struct LockStepBus<'a> {
    inner: &'a mut dyn Bus,
    command_id: u16,
    timeout: Duration,
    sent: bool,
    expected: Option<u8>,
    buffer: VecDeque<Frame>,
    /// Ticks whose command did not arrive within the timeout.
    pub misses: u64,
    consecutive: u32,
    /// Ticks released by their matching command.
    pub matched: u64,
    tick: u64,
    /// Every frame handed to the plant, with the tick (0-based, before the step) it was read in.
    pub log: Vec<(u64, Frame)>,
}

impl<'a> LockStepBus<'a> {
    /// Wrap `inner`; `command_id` is the `DamperCommand` id, `timeout` the wait per tick.
    pub fn new(inner: &'a mut dyn Bus, command_id: u16, timeout: Duration) -> LockStepBus<'a> {
        LockStepBus {
            inner,
            command_id,
            timeout,
            sent: false,
            expected: None,
            buffer: VecDeque::new(),
            misses: 0,
            consecutive: 0,
            matched: 0,
            tick: 0,
            log: Vec::new(),
        }
    }

    fn counter_of(&self, f: &Frame) -> Option<u8> {
        (f.id == self.command_id && f.len == 8)
            .then(|| crate::can::decode(&DAMPER_COMMAND.signals[1], &f.data) as u8)
    }

    /// Pull everything waiting into the buffer; true if the expected command is among it.
    fn pull(&mut self) -> Result<bool, BusError> {
        let mut found = false;
        while let Some(f) = self.inner.try_recv()? {
            if !found
                && let Some(c) = self.counter_of(&f)
                && self.expected.is_none_or(|e| e == c)
            {
                found = true;
                self.expected = Some(c.wrapping_add(1));
            }
            self.buffer.push_back(f);
        }
        Ok(found)
    }

    fn wait_for_command(&mut self) -> Result<(), BusError> {
        if self.pull()? {
            return self.hit();
        }
        if self.consecutive >= GIVE_UP_AFTER {
            self.misses += 1;
            return Ok(());
        }
        let deadline = Instant::now() + self.timeout;
        let mut polls = 0u32;
        loop {
            if self.pull()? {
                return self.hit();
            }
            if Instant::now() >= deadline {
                self.misses += 1;
                self.consecutive += 1;
                self.expected = self.expected.map(|e| e.wrapping_add(1));
                return Ok(());
            }
            // Spin briefly (the answer usually comes within microseconds), then sleep.
            polls += 1;
            if polls < 2000 {
                std::thread::yield_now();
            } else {
                std::thread::sleep(Duration::from_micros(20));
            }
        }
    }

    fn hit(&mut self) -> Result<(), BusError> {
        self.matched += 1;
        self.consecutive = 0;
        Ok(())
    }
}

impl Bus for LockStepBus<'_> {
    fn send(&mut self, frame: &Frame) -> Result<bool, BusError> {
        self.sent = true;
        self.inner.send(frame)
    }

    fn try_recv(&mut self) -> Result<Option<Frame>, BusError> {
        if self.sent {
            // First read of a new tick: the answer to the last one must be in.
            self.sent = false;
            self.tick += 1;
            self.wait_for_command()?;
        }
        let f = match self.buffer.pop_front() {
            Some(f) => Some(f),
            None => self.inner.try_recv()?,
        };
        if let Some(f) = f {
            self.log.push((self.tick, f));
        }
        Ok(f)
    }

    fn reopen(&mut self) -> Result<(), BusError> {
        self.inner.reopen()
    }
    fn refresh_stats(&mut self) {
        self.inner.refresh_stats()
    }
    fn describe(&self) -> String {
        format!("{} (lock-step)", self.inner.describe())
    }
}
