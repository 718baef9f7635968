//! The non-real-time end of the loop's record ring: [`ring`] makes it before the loop
//! starts, and [`drain`], on an ordinary thread, hands each record, in push order, to a
//! list of [`RecordSink`]s (telemetry log, CSV, recorder, demo trace), which may block,
//! allocate and write files. The producer end and the records are
//! [`hil::rt::record`](crate::hil::rt::record).

use std::time::Duration;

use crate::hil::rt::record::{Record, RecordTx, TickRecord};

/// The shortest sleep of the consumer when the ring is empty. At 1 kHz and ~5 records a
/// tick, 2 ms is ~10 records per poll: far below any sensible capacity.
pub const POLL_INTERVAL: Duration = Duration::from_millis(2);

/// The longest: while a poll finds the ring under 1/32 full, the sleep doubles up to this
/// (each wake-up costs the host a context switch; at 1 kHz 500 a second were a quarter of
/// `run`'s CPU); over 1/8 full it halves back towards [`POLL_INTERVAL`]. 8192 records
/// (the default capacity) last 1.6 s at 1 kHz, 160 ms at 10 kHz.
pub const POLL_MAX: Duration = Duration::from_millis(20);

/// The consumer end, owned by a non-real-time thread.
pub struct RecordRx {
    consumer: rtrb::Consumer<Record>,
    capacity: usize,
}

/// A ring of `capacity` records (allocated here, once, before the loop starts).
pub fn ring(capacity: usize) -> (RecordTx, RecordRx) {
    let (mut producer, mut consumer) = rtrb::RingBuffer::new(capacity.max(1));
    // Write every slot once now: its pages are resident before the loop starts, so the
    // first pass of the tick through the ring takes no page fault.
    while producer.push(Record::Tick(TickRecord::default())).is_ok() {}
    while consumer.pop().is_ok() {}
    let capacity = consumer.buffer().capacity();
    (RecordTx::new(producer), RecordRx { consumer, capacity })
}

impl RecordRx {
    /// The next record, if one is waiting.
    pub fn pop(&mut self) -> Option<Record> {
        self.consumer.pop().ok()
    }

    /// The producer is gone (the loop ended and dropped its [`RecordTx`]).
    pub fn is_abandoned(&self) -> bool {
        self.consumer.is_abandoned()
    }
}

/// Something that takes records off the ring on the consumer thread.
pub trait RecordSink: Send {
    /// One record, in the order the loop pushed them.
    fn record(&mut self, r: &Record) -> std::io::Result<()>;
    /// Called after every poll of the ring (whether or not it found records), at
    /// least every [`POLL_MAX`]: a chance to flush on a timer. Default: nothing.
    fn idle(&mut self) -> std::io::Result<()> {
        Ok(())
    }
    /// Called once when the producer is gone and the ring is empty.
    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Drain the ring into `sinks` until the producer is gone and the ring is empty,
/// sleeping between [`POLL_INTERVAL`] and [`POLL_MAX`] whenever it is empty (longer while
/// the polls find it nearly empty); returns the records taken.
/// A sink's error stops that sink (its error is returned at the end) but not the
/// drain, so a full disk never backs up into the loop.
pub fn drain(mut rx: RecordRx, sinks: &mut [&mut dyn RecordSink]) -> std::io::Result<u64> {
    let mut n = 0u64;
    let mut failed: Vec<Option<std::io::Error>> = sinks.iter().map(|_| None).collect();
    let mut sleep = POLL_INTERVAL;
    // Records taken since the last sleep: how full the ring got while the consumer slept.
    let mut since_sleep = 0u64;
    loop {
        let mut batch = 0u64;
        while let Some(r) = rx.pop() {
            batch += 1;
            for (s, f) in sinks.iter_mut().zip(failed.iter_mut()) {
                if f.is_none()
                    && let Err(e) = s.record(&r)
                {
                    *f = Some(e);
                }
            }
            // Bound a batch so `idle` (periodic flushes) still runs under a steady stream.
            if batch >= 4096 {
                break;
            }
        }
        n += batch;
        since_sleep += batch;
        for (s, f) in sinks.iter_mut().zip(failed.iter_mut()) {
            if f.is_none()
                && let Err(e) = s.idle()
            {
                *f = Some(e);
            }
        }
        if batch == 0 {
            // Abandoned is checked before the final empty check: records pushed just
            // before the producer went away are still taken.
            if rx.is_abandoned() {
                while let Some(r) = rx.pop() {
                    n += 1;
                    for (s, f) in sinks.iter_mut().zip(failed.iter_mut()) {
                        if f.is_none()
                            && let Err(e) = s.record(&r)
                        {
                            *f = Some(e);
                        }
                    }
                }
                break;
            }
            sleep = next_sleep(sleep, since_sleep, rx.capacity);
            since_sleep = 0;
            std::thread::sleep(sleep);
        }
    }
    for (s, f) in sinks.iter_mut().zip(failed.iter_mut()) {
        if f.is_none()
            && let Err(e) = s.finish()
        {
            *f = Some(e);
        }
    }
    match failed.into_iter().flatten().next() {
        Some(e) => Err(e),
        None => Ok(n),
    }
}

/// The next sleep of the consumer: longer while a sleep lets the ring fill under 1/32,
/// shorter once it fills over 1/8, within [`POLL_INTERVAL`]..=[`POLL_MAX`].
fn next_sleep(sleep: Duration, taken: u64, capacity: usize) -> Duration {
    let cap = capacity.max(1) as u64;
    if taken * 8 > cap {
        (sleep / 2).max(POLL_INTERVAL)
    } else if taken * 32 < cap {
        (sleep * 2).min(POLL_MAX)
    } else {
        sleep
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_consumer_sleeps_longer_on_a_nearly_empty_ring_and_shorter_on_a_filling_one() {
        let ms = Duration::from_millis;
        // 1 kHz, ~5 records a tick, default capacity: 2 ms is 10 records, far under 1/32.
        let mut s = POLL_INTERVAL;
        for _ in 0..10 {
            s = next_sleep(s, 5 * s.as_millis() as u64, 8192);
        }
        assert_eq!(s, POLL_MAX);
        // Over 1/8 full after a sleep: halve, never below the shortest.
        assert_eq!(next_sleep(ms(20), 2000, 8192), ms(10));
        assert_eq!(next_sleep(ms(2), 2000, 8192), POLL_INTERVAL);
        // Between 1/32 and 1/8: keep.
        assert_eq!(next_sleep(ms(8), 500, 8192), ms(8));
        // The smallest ring (16) at 1 kHz stays at the shortest sleep.
        assert_eq!(next_sleep(POLL_INTERVAL, 10, 16), POLL_INTERVAL);
    }
    use crate::can::Frame;
    use crate::hil::rt::plant::Counters;
    use crate::hil::rt::record::{Direction, Dropped, FrameRecord, TickOutputs};
    use crate::model::StepInputs;

    fn tick(n: u64) -> Record {
        Record::Tick(TickRecord {
            tick: n,
            wake_ns: 0,
            latency_ns: 0,
            compute_ns: 0,
            overruns: 0,
            fault: false,
            command_stale: false,
            commanded_force: 0.0,
            faults: 0,
            applied: StepInputs::passive(0.0),
            outputs: TickOutputs::default(),
            counters: Counters::default(),
        })
    }

    struct Collect(Vec<u64>);
    impl RecordSink for Collect {
        fn record(&mut self, r: &Record) -> std::io::Result<()> {
            if let Record::Tick(t) = r {
                self.0.push(t.tick);
            }
            Ok(())
        }
    }

    #[test]
    fn a_full_ring_drops_and_counts_by_kind_without_blocking() {
        let (mut tx, rx) = ring(3);
        assert!(tx.push(tick(1)));
        assert!(tx.push(tick(2)));
        assert!(tx.push(tick(3)));
        assert!(!tx.push(tick(4)));
        let f = FrameRecord {
            tick: 4,
            time_ns: 0,
            dir: Direction::Tx,
            sent: true,
            frame: Frame::new(0x100, [0; 8]),
        };
        assert!(!tx.push(Record::Frame(f)));
        assert_eq!(
            tx.dropped(),
            Dropped {
                ticks: 1,
                frames: 1
            }
        );
        drop(tx);
        let mut c = Collect(vec![]);
        assert_eq!(drain(rx, &mut [&mut c]).unwrap(), 3);
        assert_eq!(c.0, vec![1, 2, 3]);
    }

    #[test]
    fn the_consumer_takes_everything_pushed_before_the_producer_left() {
        let (mut tx, rx) = ring(64);
        let t = std::thread::spawn(move || {
            let mut c = Collect(vec![]);
            drain(rx, &mut [&mut c]).unwrap();
            c.0
        });
        let mut pushed = vec![];
        for n in 1..=10_000 {
            if tx.push(tick(n)) {
                pushed.push(n);
            }
            if n % 50 == 0 {
                std::thread::yield_now();
            }
        }
        drop(tx);
        assert_eq!(t.join().unwrap(), pushed);
    }
}
