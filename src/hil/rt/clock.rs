//! Clocks for the loops: the real monotonic clock and simulated time for tests.

/// Monotonic time in nanoseconds since an arbitrary origin.
pub type Nanos = u64;

/// A monotonic clock that can sleep until an absolute time.
pub trait Clock {
    /// Now.
    fn now(&mut self) -> Nanos;
    /// Sleep until `deadline` (absolute); returns at once if it has passed.
    fn sleep_until(&mut self, deadline: Nanos);
}

/// `CLOCK_MONOTONIC` with `clock_nanosleep(TIMER_ABSTIME)`.
#[derive(Debug, Default)]
pub struct MonotonicClock;

fn timespec(ns: Nanos) -> libc::timespec {
    libc::timespec {
        tv_sec: (ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (ns % 1_000_000_000) as libc::c_long,
    }
}

impl Clock for MonotonicClock {
    fn now(&mut self) -> Nanos {
        let mut ts = timespec(0);
        // SAFETY: valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
        unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
        ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
    }

    fn sleep_until(&mut self, deadline: Nanos) {
        let ts = timespec(deadline);
        loop {
            // SAFETY: valid timespec; a null remainder is allowed with TIMER_ABSTIME.
            let r = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                )
            };
            if r != libc::EINTR {
                return;
            }
        }
    }
}

/// Simulated time for tests: sleeping jumps to the deadline, and the tick's work
/// takes `compute(tick)` ns — the first reading after a wake is the wake time,
/// later readings include the work.
pub struct SimClock {
    now: Nanos,
    ticks: u64,
    pending: Nanos,
    compute: Box<dyn FnMut(u64) -> Nanos + Send>,
}

impl SimClock {
    /// Start at `t = 0` with a compute-time model (ns per tick, by tick index).
    pub fn new(compute: impl FnMut(u64) -> Nanos + Send + 'static) -> SimClock {
        SimClock {
            now: 0,
            ticks: 0,
            pending: 0,
            compute: Box::new(compute),
        }
    }
}

impl Clock for SimClock {
    fn now(&mut self) -> Nanos {
        let t = self.now;
        self.now += std::mem::take(&mut self.pending);
        t
    }

    fn sleep_until(&mut self, deadline: Nanos) {
        self.now = self.now.max(deadline);
        self.pending = (self.compute)(self.ticks);
        self.ticks += 1;
    }
}
