//! Prometheus metrics: `GET /metrics` in the OpenMetrics text format (prometheus-client),
//! served by [`super::http`] off the loop's thread. Each scrape reads the loop's atomics and
//! snapshots the telemetry histograms; nothing here touches the loop.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use hdrhistogram::Histogram;
use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, EncodeMetric};
use prometheus_client::metrics::MetricType;
use prometheus_client::metrics::counter::ConstCounter;
use prometheus_client::metrics::exemplar::Exemplar;
use prometheus_client::metrics::gauge::ConstGauge;
use prometheus_client::registry::Registry;

use super::Live;
use super::http::{Handler, HttpLimits, HttpServer, reply};
use crate::hil::rt::link::{RX_KINDS, TX_MESSAGES};
use crate::hil::rt::plant::{CounterInfo, Counters, Metric};
use hyper::StatusCode;

/// Histogram bucket upper bounds, seconds (1 µs … 100 ms, then +Inf).
pub const BUCKETS_S: [f64; 16] = [
    1e-6, 2e-6, 5e-6, 10e-6, 20e-6, 50e-6, 100e-6, 200e-6, 500e-6, 1e-3, 2e-3, 5e-3, 10e-3, 20e-3,
    50e-3, 100e-3,
];

/// The collector the registry calls on each scrape.
struct LiveCollector(Arc<Live>);

impl std::fmt::Debug for LiveCollector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("LiveCollector")
    }
}

fn counter(e: &mut DescriptorEncoder, name: &str, help: &str, v: u64) -> std::fmt::Result {
    let c = ConstCounter::new(v);
    c.encode(e.encode_descriptor(name, help, None, c.metric_type())?)
}

fn gauge(e: &mut DescriptorEncoder, name: &str, help: &str, v: f64) -> std::fmt::Result {
    let g = ConstGauge::new(v);
    g.encode(e.encode_descriptor(name, help, None, g.metric_type())?)
}

fn labelled(
    e: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    label: &str,
    names: &[&str],
    values: &[AtomicU64],
) -> std::fmt::Result {
    let mut fam = e.encode_descriptor(name, help, None, MetricType::Counter)?;
    for (n, v) in names.iter().zip(values) {
        let labels = [(label, *n)];
        ConstCounter::new(v.load(Ordering::Relaxed)).encode(fam.encode_family(&labels)?)?;
    }
    Ok(())
}

/// Every plant counter as its declaration says ([`Metric`]); a labelled family is
/// written once, at its first member, with all its series.
fn plant_counters(e: &mut DescriptorEncoder, c: &Counters, rate_hz: f64) -> std::fmt::Result {
    let values = c.values();
    for (k, &(info, v)) in values.iter().enumerate() {
        match info.metric {
            Metric::Counter(name) => counter(e, name, info.help, v)?,
            Metric::Gauge(name) => gauge(e, name, info.help, info.as_f64(v))?,
            Metric::TickSeconds(name) => {
                gauge(e, name, &format!("{}, s", info.help), v as f64 / rate_hz)?
            }
            Metric::Labelled {
                family,
                help,
                label,
                ..
            } => {
                let in_family = |i: &(&CounterInfo, u64)| i.0.metric.name() == family;
                if values[..k].iter().any(in_family) {
                    continue;
                }
                let mut fam = e.encode_descriptor(family, help, None, MetricType::Counter)?;
                for &(i, v) in values[k..].iter().filter(|i| in_family(i)) {
                    if let Metric::Labelled { value, .. } = i.metric {
                        let labels = [(label, value)];
                        ConstCounter::new(v).encode(fam.encode_family(&labels)?)?;
                    }
                }
            }
        }
    }
    Ok(())
}

/// The counters for the `stats` reply: every counter under its name, each labelled
/// family as an object by label value (`commands_rejected: {length, …}`), and the
/// tick counts shown as seconds also as `<name without _ticks>_s`.
pub fn stats_counters(c: &Counters, rate_hz: f64) -> serde_json::Map<String, serde_json::Value> {
    use serde_json::{Value, json};
    let mut m = match serde_json::to_value(c) {
        Ok(Value::Object(m)) => m,
        _ => serde_json::Map::new(),
    };
    for (info, v) in c.values() {
        match info.metric {
            Metric::Labelled { family, value, .. } => {
                let fam = m.entry(family).or_insert_with(|| json!({}));
                if let Some(fam) = fam.as_object_mut() {
                    fam.insert(value.into(), json!(v));
                }
            }
            Metric::TickSeconds(_) => {
                let name = info.name.strip_suffix("_ticks").unwrap_or(info.name);
                m.insert(format!("{name}_s"), json!(v as f64 / rate_hz));
            }
            Metric::Counter(_) | Metric::Gauge(_) => {}
        }
    }
    m
}

fn histogram(
    e: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    h: &Histogram<u64>,
) -> std::fmt::Result {
    let mut buckets = Vec::with_capacity(BUCKETS_S.len() + 1);
    let mut below = 0u64;
    for b in BUCKETS_S {
        let upto = h.count_between(0, (b * 1e9) as u64);
        buckets.push((b, upto - below));
        below = upto;
    }
    buckets.push((f64::INFINITY, h.len() - below));
    let sum = h.mean() * h.len() as f64 * 1e-9;
    let enc = e.encode_descriptor(name, help, None, MetricType::Histogram)?;
    let mut enc = enc;
    enc.encode_histogram::<Vec<(String, String)>>(
        sum,
        h.len(),
        &buckets,
        None::<&HashMap<usize, Exemplar<Vec<(String, String)>, f64>>>,
    )
}

impl Collector for LiveCollector {
    fn encode(&self, mut e: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        let live = &self.0;
        let s = live.stats();
        let r = Ordering::Relaxed;
        counter(&mut e, "ticks", "Plant ticks done", s.ticks.load(r))?;
        counter(
            &mut e,
            "overruns",
            "Missed loop deadlines",
            s.overruns.load(r),
        )?;
        counter(
            &mut e,
            "skipped_ticks",
            "Ticks skipped by re-phasing after overruns",
            s.skipped_ticks.load(r),
        )?;
        labelled(
            &mut e,
            "frames_sent",
            "Plant frames sent, per message",
            "message",
            &TX_MESSAGES,
            &s.tx,
        )?;
        labelled(
            &mut e,
            "frames_dropped",
            "Plant frames the bus would not take, per message",
            "message",
            &TX_MESSAGES,
            &s.tx_dropped,
        )?;
        labelled(
            &mut e,
            "frames_received",
            "Frames received, per message",
            "message",
            &RX_KINDS,
            &s.rx,
        )?;
        plant_counters(&mut e, &s.counters(), live.info().rate_hz)?;
        gauge(
            &mut e,
            "speed_meters_per_second",
            "Vehicle speed, m/s",
            s.speed(),
        )?;
        gauge(
            &mut e,
            "command_stale",
            "1 while the damper runs passive for want of valid commands",
            s.command_stale.load(r) as f64,
        )?;
        gauge(
            &mut e,
            "fault_state",
            "1 when the overrun policy put the plant in the fault state",
            s.overrun_fault.load(r) as f64,
        )?;
        gauge(
            &mut e,
            "active_faults",
            "Faults active in the last tick (timeline and live)",
            (s.fault_slots.load(r) as u32).count_ones() as f64,
        )?;
        {
            let bits = s.fault_bits.load(r);
            let mut fam = e.encode_descriptor(
                "fault_active",
                "PlantStatus fault bits of the last tick, per category",
                None,
                MetricType::Gauge,
            )?;
            for (i, c) in ["frames", "signal", "actuator", "rail"].iter().enumerate() {
                let labels = [("category", *c)];
                ConstGauge::new(((bits >> i) & 1) as f64).encode(fam.encode_family(&labels)?)?;
            }
        }
        counter(
            &mut e,
            "fault_frames_dropped",
            "Output frames dropped by faults (drop, silence)",
            s.fault_tx_dropped.load(r),
        )?;
        counter(
            &mut e,
            "fault_frames_discarded",
            "Received frames discarded by faults (silence)",
            s.fault_rx_dropped.load(r),
        )?;
        counter(
            &mut e,
            "fault_starts",
            "Fault starts (timeline and live)",
            s.fault_starts.load(r),
        )?;
        gauge(
            &mut e,
            "running",
            "1 while the loop runs",
            s.running.load(r) as f64,
        )?;
        gauge(
            &mut e,
            "speed_source",
            "Speed source: 0 config, 1 bus, 2 constant",
            s.speed_source.load(r) as f64,
        )?;
        let h = live.history();
        // Samples reach the telemetry side through a bounded ring (dropped when full), so
        // these histograms can miss a few ticks; the loop's own totals are in the summary.
        histogram(
            &mut e,
            "loop_latency_seconds",
            "Wake-up latency after the deadline",
            &h.latency,
        )?;
        histogram(
            &mut e,
            "loop_compute_seconds",
            "Compute time per tick (read, step, write)",
            &h.compute,
        )?;
        Ok(())
    }
}

/// The registry with every metric of `live` under the `collector_hil` prefix.
pub fn registry(live: Arc<Live>) -> Registry {
    let mut reg = Registry::with_prefix("collector_hil");
    reg.register_collector(Box::new(LiveCollector(live)));
    reg
}

/// One scrape's text.
pub fn scrape(reg: &Registry) -> String {
    let mut out = String::new();
    prometheus_client::encoding::text::encode(&mut out, reg).expect("writing to a String");
    out
}

/// Serve `GET /metrics` on `addr` (loopback unless `allow_remote`).
pub fn serve(
    addr: SocketAddr,
    allow_remote: bool,
    limits: &HttpLimits,
    live: Arc<Live>,
) -> Result<HttpServer, super::web::WebError> {
    let reg = Arc::new(registry(live));
    let handler: Handler = Arc::new(move |req, _stop| {
        let reg = reg.clone();
        Box::pin(async move {
            if req.uri().path() == "/metrics" {
                reply(
                    StatusCode::OK,
                    "application/openmetrics-text; version=1.0.0; charset=utf-8",
                    scrape(&reg),
                )
            } else {
                reply(
                    StatusCode::NOT_FOUND,
                    "text/plain; charset=utf-8",
                    "see /metrics\n",
                )
            }
        })
    });
    HttpServer::start(addr, allow_remote, "metrics", limits, handler)
}
