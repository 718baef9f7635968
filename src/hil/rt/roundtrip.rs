//! The command round trip where the plant can observe it: from the moment a tick's
//! `PlantForces` is out to the read, at a later tick, that takes the `DamperCommand`
//! answering it.
//!
//! The match is by `Counter`: a controller that echoes the low 8 bits of
//! `PlantForces.Tick` in its command's `Counter` (`collector-hil controller
//! --echo-tick`, the built-in controller of `run --controller reference`) names the tick
//! it answers. A command is matched to the latest sent tick with those low bits, so an
//! answer older than 256 ticks cannot be told from a newer one (at 1 kHz, 256 ms: by
//! then the watchdog has long fallen back). A controller whose counter runs on its own
//! gives a meaningless distribution: the figures are only read with an echoing one.
//!
//! Fixed arrays and histograms allocated before the loop; nothing here allocates, locks
//! or calls the OS.

use hdrhistogram::Histogram;

use super::clock::Nanos;

/// Sent `PlantForces` ticks by their low 8 bits, and the round trips measured.
#[derive(Clone, Debug)]
pub struct RoundTrip {
    /// (tick, time its frames were out) per low 8 bits of the tick; `u64::MAX`: none.
    sent: [(u64, Nanos); 256],
    /// The latest tick whose `PlantForces` went out.
    last: Option<u64>,
    /// From `PlantForces` out to its command taken, ns.
    pub nanos: Histogram<u64>,
    /// Ticks from the one that sent `PlantForces` to the one whose read took the answer
    /// (1: the next tick).
    pub ticks: Histogram<u64>,
    /// Commands taken whose counter matched no sent tick (no `PlantForces` sent yet, or
    /// the slot holds another tick: a dropped or delayed `PlantForces`).
    pub unmatched: u64,
}

impl RoundTrip {
    /// Empty (histograms allocated here, once, before a loop).
    pub(crate) fn new() -> RoundTrip {
        RoundTrip {
            sent: [(u64::MAX, 0); 256],
            last: None,
            // 1 ns .. 10 s, 3 significant digits.
            nanos: Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds"),
            ticks: Histogram::new_with_bounds(1, 1_000_000, 3).expect("static bounds"),
            unmatched: 0,
        }
    }

    /// `PlantForces` of `tick` (its `Tick` signal) was out at `at`.
    pub(crate) fn sent(&mut self, tick: u64, at: Nanos) {
        self.sent[(tick & 0xff) as usize] = (tick, at);
        self.last = Some(self.last.map_or(tick, |l| l.max(tick)));
    }

    /// A command with `counter` was taken at `at`, in the read of tick `reading` (the
    /// tick number its step will carry); records the round trip if it matches a sent tick.
    pub(crate) fn taken(&mut self, counter: u8, at: Nanos, reading: u64) {
        let Some(last) = self.last else {
            self.unmatched += 1;
            return;
        };
        let back = (last as u8).wrapping_sub(counter) as u64;
        let (tick, sent_at) = self.sent[counter as usize];
        if back > last || tick != last - back || at < sent_at || reading <= tick {
            self.unmatched += 1;
            return;
        }
        self.nanos.saturating_record((at - sent_at).max(1));
        self.ticks.saturating_record(reading - tick);
    }

    /// Commands matched.
    pub fn matched(&self) -> u64 {
        self.nanos.len()
    }

    /// The distribution as text: a percentile line, the count by ticks late (+1 to +8,
    /// then the rest), and the round trip in `bucket_us` wide bins up to 1.5 periods of
    /// `period_us`, then in wider ones (2, 3, 5, 10, 20, 50, 100 periods, more).
    pub fn report(&self, bucket_us: u64, period_us: u64) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let n = self.matched();
        let _ = writeln!(
            s,
            "round trip (PlantForces out → its DamperCommand taken; Counter echoes PlantForces.Tick): \
             {n} commands matched, {} unmatched",
            self.unmatched
        );
        if n == 0 {
            return s;
        }
        let share = |c: u64| 100.0 * c as f64 / n as f64;
        let us = |q: f64| self.nanos.value_at_quantile(q) as f64 / 1e3;
        let _ = writeln!(
            s,
            "  µs: min {:.1}  p10 {:.1}  p50 {:.1}  p90 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}  mean {:.1}",
            self.nanos.min() as f64 / 1e3,
            us(0.1),
            us(0.5),
            us(0.9),
            us(0.99),
            us(0.999),
            self.nanos.max() as f64 / 1e3,
            self.nanos.mean() / 1e3
        );
        let _ = write!(s, "  taken in tick +k:");
        let mut later = 0;
        for v in self.ticks.iter_recorded() {
            let (k, c) = (v.value_iterated_to(), v.count_at_value());
            if k <= 8 {
                let _ = write!(s, "  +{k}: {c} ({:.2} %)", share(c));
            } else {
                later += c;
            }
        }
        if later > 0 {
            let _ = write!(s, "  later: {later} ({:.2} %)", share(later));
        }
        let _ = writeln!(s);
        let (bucket, period) = (bucket_us.max(1), period_us.max(1));
        let mut edges: Vec<u64> = (1..)
            .map(|i| i * bucket)
            .take_while(|&e| e <= period * 3 / 2)
            .collect();
        let last = edges.last().copied().unwrap_or(0);
        edges.extend(
            [2, 3, 5, 10, 20, 50, 100]
                .map(|p| p * period)
                .into_iter()
                .filter(|&e| e > last),
        );
        let mut counts = vec![0u64; edges.len() + 1];
        for v in self.nanos.iter_recorded() {
            let x = self.nanos.lowest_equivalent(v.value_iterated_to()) / 1000;
            let i = edges.partition_point(|&e| e <= x);
            counts[i] += v.count_at_value();
        }
        let _ = writeln!(
            s,
            "  histogram: from µs, to µs, count, share (empty bins left out)"
        );
        for (i, &c) in counts.iter().enumerate().filter(|(_, c)| **c > 0) {
            let lo = if i == 0 { 0 } else { edges[i - 1] };
            let hi = edges.get(i).map_or("…".to_string(), |e| e.to_string());
            let _ = writeln!(s, "  {lo:>8}  {hi:>8}  {c:>8}  {:>6.2} %", share(c));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_echoed_counter_matches_the_tick_it_names() {
        let mut r = RoundTrip::new();
        for k in 1..=300u64 {
            r.sent(k, k * 1_000_000);
        }
        // Tick 300 (low bits 44) answered in the read of tick 301, 900 µs later.
        r.taken(44, 300_900_000, 301);
        // Tick 299 answered late, in the read of tick 301.
        r.taken(43, 301_000_000, 301);
        assert_eq!(r.matched(), 2);
        assert_eq!(r.unmatched, 0);
        assert!(r.nanos.equivalent(r.nanos.min(), 900_000));
        assert!(r.nanos.equivalent(r.nanos.max(), 2_000_000));
        assert_eq!(r.ticks.min(), 1);
        assert_eq!(r.ticks.max(), 2);
        let text = r.report(100, 1000);
        assert!(text.contains("2 commands matched, 0 unmatched"), "{text}");
        assert!(text.contains("+1: 1") && text.contains("+2: 1"), "{text}");
    }

    #[test]
    fn a_counter_with_no_sent_tick_is_unmatched() {
        let mut r = RoundTrip::new();
        r.taken(7, 10, 1);
        assert_eq!(r.unmatched, 1);
        r.sent(1, 100);
        // Counter 5 would name tick 1 - 252: never sent.
        r.taken(5, 200, 2);
        // A dropped PlantForces (tick 258) leaves its slot to an older tick (2).
        r.sent(2, 200);
        r.sent(259, 300);
        r.taken(2, 400, 260);
        assert_eq!(r.matched(), 0);
        assert_eq!(r.unmatched, 3);
        r.taken(3, 450, 260);
        assert_eq!(r.matched(), 1);
        assert_eq!(r.ticks.max(), 1);
    }
}
