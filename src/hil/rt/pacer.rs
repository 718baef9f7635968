//! One deadline loop for everything that runs at a rate: the plant's executive, the
//! reference controller and the profile replayer all pace themselves with a [`Pacer`].
//!
//! Absolute deadlines (`next += period`, never "sleep for a period"), so jitter does not
//! accumulate. A deadline missed by the work is an overrun: the schedule re-phases to the
//! next future deadline and the ticks in between are skipped and counted, with no
//! catch-up burst. No allocation, no syscall other than the clock's.

use super::clock::{Clock, Nanos};

/// When a tick woke.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wake {
    /// The deadline it slept to.
    pub deadline: Nanos,
    /// When it woke.
    pub at: Nanos,
    /// `at - deadline` (0 if the clock woke early).
    pub latency: Nanos,
}

/// Absolute-deadline pacing at a fixed period, with overrun re-phasing.
#[derive(Clone, Debug)]
pub struct Pacer {
    period: Nanos,
    next: Nanos,
    ticks: u64,
    overruns: u64,
    skipped: u64,
}

impl Pacer {
    /// A pacer whose first deadline is `first` (e.g. `clock.now() + period`). `period` > 0.
    pub fn new(period: Nanos, first: Nanos) -> Pacer {
        Pacer {
            period: period.max(1),
            next: first,
            ticks: 0,
            overruns: 0,
            skipped: 0,
        }
    }

    /// Sleep to the next deadline and say when the tick woke.
    pub fn wait(&mut self, clock: &mut dyn Clock) -> Wake {
        let deadline = self.next;
        clock.sleep_until(deadline);
        let at = clock.now();
        Wake {
            deadline,
            at,
            latency: at.saturating_sub(deadline),
        }
    }

    /// The tick's work ended at `done`: move to the next deadline. If `done` is already
    /// past it, count an overrun, skip the deadlines that have passed and return how many
    /// were skipped.
    pub fn advance(&mut self, done: Nanos) -> Option<u64> {
        self.ticks += 1;
        self.next += self.period;
        if done <= self.next {
            return None;
        }
        let behind = (done - self.next) / self.period + 1;
        self.overruns += 1;
        self.skipped += behind;
        self.next += behind * self.period;
        Some(behind)
    }

    /// The next deadline.
    pub fn next_deadline(&self) -> Nanos {
        self.next
    }

    /// The period, ns.
    pub fn period(&self) -> Nanos {
        self.period
    }

    /// Ticks done (calls of [`Pacer::advance`]).
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Missed deadlines.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// Deadlines skipped by re-phasing.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hil::rt::clock::SimClock;

    #[test]
    fn deadlines_are_absolute_and_do_not_drift_with_work_time() {
        // Work of 300 ns per tick at a 1000 ns period: every wake is on its deadline.
        let mut clock = SimClock::new(|_| 300);
        let mut p = Pacer::new(1000, 1000);
        for k in 1..=100u64 {
            let w = p.wait(&mut clock);
            assert_eq!(w.deadline, k * 1000);
            assert_eq!(w.at, k * 1000);
            assert_eq!(w.latency, 0);
            let done = clock.now();
            assert_eq!(done, k * 1000 + 300);
            assert_eq!(p.advance(done), None);
        }
        assert_eq!((p.ticks(), p.overruns(), p.skipped()), (100, 0, 0));
    }

    #[test]
    fn an_overrun_rephases_to_the_next_future_deadline_without_a_burst() {
        // Tick 3 takes 3.5 periods: it ends at 3000 + 3500 = 6500, so the deadlines at
        // 4000, 5000 and 6000 are skipped and the next wake is at 7000.
        let mut clock = SimClock::new(|k| if k == 2 { 3500 } else { 10 });
        let mut p = Pacer::new(1000, 1000);
        let mut wakes = Vec::new();
        for _ in 0..5 {
            let w = p.wait(&mut clock);
            wakes.push(w.at);
            let done = clock.now();
            let r = p.advance(done);
            if w.at == 3000 {
                assert_eq!(r, Some(3));
            } else {
                assert_eq!(r, None);
            }
        }
        assert_eq!(wakes, vec![1000, 2000, 3000, 7000, 8000]);
        assert_eq!((p.overruns(), p.skipped()), (1, 3));
    }

    #[test]
    fn work_ending_exactly_on_the_next_deadline_is_not_an_overrun() {
        let mut clock = SimClock::new(|_| 1000);
        let mut p = Pacer::new(1000, 1000);
        let _ = p.wait(&mut clock);
        assert_eq!(p.advance(clock.now()), None);
        assert_eq!(p.next_deadline(), 2000);
    }

    #[test]
    fn a_late_wake_reports_its_latency() {
        struct Late(Nanos);
        impl Clock for Late {
            fn now(&mut self) -> Nanos {
                self.0
            }
            fn sleep_until(&mut self, d: Nanos) {
                self.0 = d + 42;
            }
        }
        let mut p = Pacer::new(1000, 5000);
        let w = p.wait(&mut Late(0));
        assert_eq!((w.deadline, w.at, w.latency), (5000, 5042, 42));
    }
}
