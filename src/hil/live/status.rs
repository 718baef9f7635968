//! The read-only replies: status, statistics and the fault lists.

use std::sync::atomic::Ordering;

use hdrhistogram::Histogram;
use serde_json::{Value, json};

use super::{Live, lock};
use crate::hil::rt::link::{self};

use crate::hil::faultlog::BookEntry;

impl Live {
    /// Active faults (by the loop's last published mask) as `{id, spec, start_tick, end_tick, live}`.
    pub fn active_faults(&self) -> Vec<Value> {
        let r = Ordering::Relaxed;
        let mask = self.stats.fault_slots.load(r) as u32;
        let tick = self.stats.ticks.load(r);
        self.faults
            .active(mask, tick)
            .into_iter()
            .map(|e| fault_json(&e))
            .collect()
    }

    /// `PlantStatus`'s fault bits of the last tick.
    pub fn fault_bits(&self) -> Value {
        let b = self.stats.fault_bits.load(Ordering::Relaxed);
        json!({
            "frames": b & 1 != 0,
            "signal": b & 2 != 0,
            "actuator": b & 4 != 0,
            "rail": b & 8 != 0,
        })
    }

    pub(super) fn faults_reply(&self) -> Value {
        let all: Vec<Value> = self.faults.entries().iter().map(fault_json).collect();
        json!({
            "active": self.active_faults(),
            "fault_bits": self.fault_bits(),
            "all": all,
        })
    }

    /// The `status` reply.
    pub fn status(&self) -> Value {
        let s = &*self.stats;
        let r = Ordering::Relaxed;
        let tick = s.ticks.load(r);
        let source = match s.speed_source.load(r) {
            0 => "config",
            1 => "bus",
            _ => "constant",
        };
        let overrides: Vec<String> = lock(&self.overrides)
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        json!({
            "running": s.running.load(r) == 1,
            "tick": tick,
            "time_s": tick as f64 / self.info.rate_hz,
            "rate_hz": self.info.rate_hz,
            "bus": self.info.bus,
            "config": self.info.config,
            "speed_m_per_s": s.speed(),
            "speed_km_per_h": s.speed() * 3.6,
            "speed_source": source,
            "state": if s.overrun_fault.load(r) == 1 { "fault" } else { "running" },
            "command_stale": s.command_stale.load(r) == 1,
            "overruns": s.overruns.load(r),
            "overrides": overrides,
            "recording": *lock(&self.recording),
            "faults": self.active_faults(),
            "fault_bits": self.fault_bits(),
        })
    }

    /// The `stats` reply.
    pub fn statistics(&self) -> Value {
        let s = &*self.stats;
        let r = Ordering::Relaxed;
        let per = |names: &[&str], v: &[std::sync::atomic::AtomicU64]| -> Value {
            names
                .iter()
                .zip(v)
                .map(|(n, a)| (n.to_string(), json!(a.load(r))))
                .collect::<serde_json::Map<_, _>>()
                .into()
        };
        let h = self.history();
        let pct = |h: &Histogram<u64>| {
            let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
            json!({"p50_us": us(0.5), "p99_us": us(0.99), "p999_us": us(0.999), "max_us": h.max() as f64 / 1e3, "count": h.len()})
        };
        let mut v = json!({
            "tick": s.ticks.load(r),
            "overruns": s.overruns.load(r),
            "skipped_ticks": s.skipped_ticks.load(r),
            "frames_sent": per(&link::TX_MESSAGES, &s.tx),
            "frames_dropped": per(&link::TX_MESSAGES, &s.tx_dropped),
            "frames_received": per(&link::RX_KINDS, &s.rx),
            "fault_frames_dropped": s.fault_tx_dropped.load(r),
            "fault_frames_discarded": s.fault_rx_dropped.load(r),
            "fault_starts": s.fault_starts.load(r),
            "latency": pct(&h.latency),
            "compute": pct(&h.compute),
            "telemetry_samples": h.seen,
        });
        if let Some(m) = v.as_object_mut() {
            m.extend(super::metrics::stats_counters(
                &s.counters(),
                self.info.rate_hz,
            ));
        }
        v
    }
}

fn fault_json(e: &BookEntry) -> Value {
    json!({
        "id": e.slot,
        "spec": e.text,
        "start_tick": e.start,
        "end_tick": e.end,
        "live": e.live,
    })
}
